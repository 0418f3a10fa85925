"""Φ_J of every run of a directory against the jamming threshold (a diagnostic, not a test):
where ⟨σ_yy⟩/E* on the mobile wall (or, with ``--wall min``, on both plates) rises above s_J
for good, for several s_J, as a Markdown table. A Φ_J equal to the first output's Φ means the
threshold is below the wall's start-up stress. With ``--scatter``: per (ν, μ_f) the mean over
seeds, and per threshold the pooled seed-to-seed standard deviation, which is what a claim
tolerance built on Φ_J must exceed, and the friction shift Φ_J(μ_f min) − Φ_J(μ_f max) at each
ν in units of it. Finished runs only.

    python bench/jamming_threshold.py results/medium/points
    python bench/jamming_threshold.py results/medium/points --wall min --scatter
"""

from __future__ import annotations

import argparse
import collections
import pathlib

import numpy as np

import grancd
from grancd.analysis import series_jamming_point

THRESHOLDS = (1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2)


def _phi_j(run: grancd.Run, threshold: float, wall: str) -> float:
    jp = series_jamming_point(run.series, run.config.material().E_star, threshold, wall=wall)
    return float("nan") if jp is None else jp.phi


def per_run(runs: dict[str, grancd.Run], wall: str) -> list[str]:
    lines = ["| run | " + " | ".join(f"{t:g}" for t in THRESHOLDS) + " |"]
    lines.append("|---|" + "---|" * len(THRESHOLDS))
    for name, run in runs.items():
        first = float(run.series["phi"][1])
        cells = []
        for t in THRESHOLDS:
            phi = _phi_j(run, t, wall)
            if not np.isfinite(phi):
                cells.append("–")
            else:
                cells.append(f"**{phi:.4f}**" if phi <= first else f"{phi:.4f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def scatter(runs: dict[str, grancd.Run], wall: str) -> list[str]:
    groups: dict[tuple[float, float], list[grancd.Run]] = collections.defaultdict(list)
    for run in runs.values():
        groups[(run.config.material.nu, run.config.contact.friction)].append(run)
    keys = sorted(groups)
    lines = [
        "| s_J | "
        + " | ".join(f"ν {nu:g}, μ_f {mu:g} (n={len(groups[(nu, mu)])})" for nu, mu in keys)
        + " | pooled seed s.d. | friction shift / s.d. |",
        "|---|" + "---|" * (len(keys) + 2),
    ]
    for t in THRESHOLDS:
        means, variances = {}, []
        for key in keys:
            values = np.array([_phi_j(r, t, wall) for r in groups[key]])
            means[key] = float(values.mean())
            if values.size > 1:
                variances.append(float(values.var(ddof=1)))
        sd = float(np.sqrt(np.mean(variances))) if variances else float("nan")
        shifts = []
        for nu in sorted({nu for nu, _ in keys}):
            mus = sorted(mu for n, mu in keys if n == nu)
            if len(mus) > 1:
                shift = means[(nu, mus[0])] - means[(nu, mus[-1])]
                shifts.append(f"ν {nu:g}: {shift / sd:+.1f}")
        lines.append(
            f"| {t:g} | "
            + " | ".join(f"{means[k]:.4f}" for k in keys)
            + f" | {sd:.4f} | {', '.join(shifts) or '–'} |"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points", type=pathlib.Path, help="a directory of run directories")
    ap.add_argument("--wall", default="mobile", choices=("mobile", "min"))
    ap.add_argument("--scatter", action="store_true", help="seed means and pooled s.d.")
    args = ap.parse_args()
    runs = {}
    for path in sorted(p for p in args.points.iterdir() if (p / "config.toml").is_file()):
        run = grancd.load(path)
        if run.status == "finished":
            runs[path.name] = run
    lines = scatter(runs, args.wall) if args.scatter else per_run(runs, args.wall)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
