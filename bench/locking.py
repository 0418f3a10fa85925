"""What plain T3 locking does to the master curve (a diagnostic, not a test): at μ_f = 0, the
offset of the ν = 0.495 curves σ_yy/E*(Φ) from those of the other ν, with T3 and with the
averaged-nodal-J element (the ``medium-anj`` or ``paper-claims-anj`` twins), and Φ_J of each.

    python bench/locking.py results/medium/points [runs/medium-anj/points]

The offset is log10 of the mean ν = 0.495 curve over the mean curve of the other ν, on
``--phi`` (default 0.85–0.945), interpolated per run and averaged over seeds; its median is
printed in decades and in per cent, with its seed-to-seed s.d. (seeds paired by packing).
Φ_J is read at ``--threshold`` (default: the noise rule of the study's scales,
:func:`grancd.reproduce.report_threshold`). Finished runs only, unless ``--part-way`` also
admits runs stopped or still running (a point that runs for days can be read as it goes): each
of those must reach the top of ``--phi``, which is refused otherwise.

``--collapse`` also tests the study's master-curve claim (σ_yy/E* against Φ collapses over ν, its
seed-calibrated tolerance and negative controls: :func:`grancd.analysis.claim_collapse`, on the
curves the report uses) twice: with T3 at every ν, and with the averaged-J runs in place of the
T3 ones at ν = 0.495 (same packings).
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

import grancd
from grancd import analysis, reproduce
from grancd.analysis import series_jamming_point


def runs_at(
    points: pathlib.Path, friction: float, part_way: bool = False
) -> dict[tuple[float, str, int], grancd.Run]:
    found = {}
    for path in sorted(p for p in points.iterdir() if (p / "config.toml").is_file()):
        run = grancd.load(path)
        c = run.config
        admitted = run.status == "finished" or (
            part_way and run.status in ("interrupted", "running")
        )
        if admitted and c.contact.friction == friction:
            found[(c.material.nu, c.material.element, c.packing.seed)] = run
    return found


def log_curve(run: grancd.Run, grid: np.ndarray) -> np.ndarray:
    s = run.series
    y = s["sigma_yy_top"] / run.config.material().E_star
    order = np.argsort(s["phi"])
    return np.log10(np.interp(grid, s["phi"][order], np.maximum(y[order], 1e-300)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points", type=pathlib.Path, nargs="+", help="directories of run directories")
    ap.add_argument("--phi", type=float, nargs=2, default=(0.85, 0.945))
    ap.add_argument("--friction", type=float, default=0.0)
    ap.add_argument("--threshold", type=float, default=None)
    ap.add_argument("--plot", type=pathlib.Path, help="also draw σ_yy/E*(Φ) of every run here")
    ap.add_argument("--collapse", action="store_true", help="also test the master-curve claim")
    ap.add_argument(
        "--part-way",
        action="store_true",
        help="also read runs stopped or still running, on a --phi range they have covered",
    )
    args = ap.parse_args()
    if args.part_way and args.collapse:
        ap.error("--collapse reads whole jammed branches: it needs finished runs, not --part-way")
    runs: dict[tuple[float, str, int], grancd.Run] = {}
    for folder in args.points:
        runs.update(runs_at(folder, args.friction, args.part_way))
    for run in runs.values():
        if run.status == "finished":
            continue
        reach = float(np.max(run.series["phi"]))
        if reach < args.phi[1]:
            ap.error(
                f"invalid value for --phi: {args.phi[1]} lies beyond the Φ {reach:.4f} that "
                f"{run.path} ({run.status}) has reached (allowed: at most {reach:.4f})"
            )
        print(f"part-way: {run.path} ({run.status}, Φ up to {reach:.4f})")
    grid = np.linspace(*args.phi, 60)
    if args.threshold is None:
        by_group: dict = {}
        for (nu, element, _), run in runs.items():
            by_group.setdefault((nu, element), []).append(run)
        sc = reproduce.SCALES["medium"]
        threshold, rule = reproduce.report_threshold(sc, by_group)
    else:
        threshold, rule = args.threshold, "given"
    print(
        f"μ_f = {args.friction}, Φ in [{args.phi[0]}, {args.phi[1]}], "
        f"s_J = {threshold:.3g} ({rule})"
    )
    seeds = sorted({seed for _, _, seed in runs})
    others = sorted({nu for nu, element, _ in runs if nu != 0.495 and element == "t3"})
    print(
        "| ν = 0.495 with | seeds | offset from ν ∈ " + str(others) + " (median, decades) | "
        "per cent | seed s.d. | Φ_J (mean ± s.d.) |"
    )
    print("|---|---|---|---|---|---|")
    for element in ("t3", "averaged_nodal_j"):
        offsets, phi_j = [], []
        for seed in seeds:
            mine = runs.get((0.495, element, seed))
            rest = [runs[(nu, "t3", seed)] for nu in others if (nu, "t3", seed) in runs]
            if mine is None or not rest:
                continue
            base = np.mean([log_curve(r, grid) for r in rest], axis=0)
            offsets.append(float(np.median(log_curve(mine, grid) - base)))
            jp = series_jamming_point(mine.series, mine.config.material().E_star, threshold)
            phi_j.append(jp.phi if jp else np.nan)
        if not offsets:
            print(f"| {element} | 0 | – | – | – | – |")
            continue
        mean = float(np.mean(offsets))
        sd = float(np.std(offsets, ddof=1)) if len(offsets) > 1 else float("nan")
        print(
            f"| {element} | {len(offsets)} | {mean:+.3f} | {10**mean - 1:+.1%} | {sd:.3f} | "
            f"{np.nanmean(phi_j):.4f} ± {np.nanstd(phi_j):.4f} |"
        )
    paired = [
        float(np.median(log_curve(anj, grid) - log_curve(runs[(0.495, "t3", seed)], grid)))
        for (nu, element, seed), anj in sorted(runs.items())
        if nu == 0.495 and element == "averaged_nodal_j" and (0.495, "t3", seed) in runs
    ]
    if paired:
        sd = float(np.std(paired, ddof=1)) if len(paired) > 1 else float("nan")
        print(
            f"averaged J minus T3 at ν = 0.495, same packing: {np.mean(paired):+.3f} decades "
            f"({10 ** np.mean(paired) - 1:+.1%}; seed s.d. {sd:.3f}; {len(paired)} seeds: "
            + ", ".join(f"{d:+.3f}" for d in paired)
            + ")"
        )
    if args.plot is not None:
        plot(runs, args.plot)
    if args.collapse:
        for element in ("t3", "averaged_nodal_j"):
            verdict = collapse(runs, element, threshold)
            print(f"master curve with {element} at ν = 0.495: {verdict}")
    for nu in others:
        jps = [
            series_jamming_point(r.series, r.config.material().E_star, threshold)
            for (n, e, _), r in runs.items()
            if n == nu and e == "t3"
        ]
        values = [jp.phi for jp in jps if jp is not None]
        print(
            f"Φ_J at ν = {nu} (T3): {np.mean(values):.4f} ± {np.std(values):.4f} "
            f"({len(values)} seeds)"
        )


def collapse(runs: dict[tuple[float, str, int], grancd.Run], element: str, threshold: float) -> str:
    """The report's verdict on "σ_yy/E* against Φ collapses over ν" with ``element`` at
    ν = 0.495 and T3 at the other ν, on the seeds every ν has."""
    curves: dict[float, dict[int, tuple[np.ndarray, np.ndarray]]] = {}
    control: dict[float, dict[int, tuple[np.ndarray, np.ndarray]]] = {}
    for (nu, e, seed), run in sorted(runs.items()):
        if e != (element if nu == 0.495 else "t3"):
            continue
        try:
            z = analysis.z_excess(run, threshold)
        except grancd.ConfigError:
            z = None
        curves.setdefault(nu, {})[seed], control.setdefault(nu, {})[seed] = (
            reproduce.jammed_stress_branch(run, z)
        )
    if 0.495 not in curves or len(curves) < 2:
        return "not tested: no finished run of every ν"
    try:
        v = reproduce.stress_collapse(curves, control)
    except grancd.ConfigError as err:
        return f"not tested: {err}"
    return f"{v.verdict}: {v.text}"


def plot(runs: dict[tuple[float, str, int], grancd.Run], path: pathlib.Path) -> None:
    """σ_yy/E* against Φ of every run: T3 one colour per ν, averaged J black dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = reproduce.NU_COLOURS
    fig, ax = plt.subplots(figsize=(5.5, 4))
    labelled = set()
    for (nu, element, _), run in sorted(runs.items()):
        s = run.series
        y = s["sigma_yy_top"] / run.config.material().E_star
        keep = y > 0
        label = f"ν={nu}, {'T3' if element == 't3' else 'averaged J'}"
        ax.semilogy(
            s["phi"][keep],
            y[keep],
            "-" if element == "t3" else "--",
            lw=0.8 if element == "t3" else 1.2,
            color=colours.get(nu, "k") if element == "t3" else "k",
            label=None if label in labelled else label,
        )
        labelled.add(label)
    ax.set_xlabel("Φ")
    ax.set_ylabel("σ_yy/E* (mobile wall)")
    ax.set_ylim(1e-4, None)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=150)


if __name__ == "__main__":
    main()
