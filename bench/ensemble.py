"""Judge a change that alters steps over several packings (not a test): two sweeps over the same
grid (e.g. ``packing.seed``), one with each setting, compared pair by pair and as ensembles.

    python bench/ensemble.py REF_SWEEP_OUT OTHER_SWEEP_OUT [--json OUT.json] [--plot OUT.png]

One packing's σ_yy/E*(Φ) past jamming moves by a few per cent with any change of the solver
path (a rearrangement comes a little earlier or later), so a change cannot be judged on one
packing against the default. Here each grid point of ``REF`` is paired with the point of
``OTHER`` that has the same grid values (the sweeps' ``point.json``); for each pair
:func:`compare_series.compare` gives the signed median difference of σ (and of Z) past the later
Φ_J + ``--past-jam`` and the shift of Φ_J. The change's effect is the mean of the paired signed
differences over the packings with its standard error (sd/√n): a shift is resolved when it is
more than twice its standard error. For scale, the packing-to-packing scatter is the standard
deviation over the reference's packings of log σ at fixed Φ (median over Φ), and of Φ_J.
The ensemble-mean curves ⟨σ⟩(Φ) of both sweeps (over the packings that cover each Φ) are
compared too: that is the observable a study reports. Counters per run come from the series:
steps, rejected steps, Newton iterations and NLGS sweeps per step, and the sweep summary's wall
time. Only pairs whose two runs finished enter the summary (an interrupted one is listed).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import pathlib
import statistics

import numpy as np
from compare_series import Curve, compare


def _points(sweep_out: pathlib.Path) -> dict[tuple, pathlib.Path]:
    """Grid values → point directory, for the points that have a series."""
    found = {}
    for point in sorted((sweep_out / "points").glob("*/point.json")):
        values = json.loads(point.read_text())["values"]
        if (point.parent / "series.csv").exists():
            found[tuple(sorted(values.items()))] = point.parent
    return found


def _wall_times(sweep_out: pathlib.Path) -> dict[str, float]:
    path = sweep_out / "summary.csv"
    if not path.exists():
        return {}
    with open(path, newline="") as f:
        return {
            row["hash"]: float(row["wall_time"])
            for row in csv.DictReader(f)
            if row.get("hash") and row.get("wall_time") not in (None, "", "nan")
        }


def _counters(curve: Curve, status: str) -> dict:
    s = curve.series
    steps = float(s["step"][-1])
    return {
        "status": status,
        "steps": int(steps),
        "rejected_steps": int(s["rejected_steps"].sum()),
        "newton_per_step": float(s["newton_iterations"].sum() / max(steps, 1.0)),
        "sweeps_per_step": float(s["nlgs_sweeps"].sum() / max(steps, 1.0)),
        "phi_final": float(curve.phi[-1]),
        "phi_j": curve.phi_j,
    }


def _mean_se(values: list[float]) -> dict:
    n = len(values)
    mean = statistics.fmean(values) if n else 0.0
    se = statistics.stdev(values) / math.sqrt(n) if n > 1 else None
    return {
        "n": n,
        "mean": mean if n else None,
        "standard_error": se,
        "resolved": se is not None and abs(mean) > 2.0 * se,
    }


def _on_grid(curves: list[Curve], grid: np.ndarray) -> np.ndarray:
    """log σ of each curve on ``grid`` (NaN outside the part past its Φ_J where σ > 0)."""
    return np.array([c.log_sigma_on(grid, c.phi_j or np.inf) for c in curves])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference", help="out directory of the reference sweep")
    ap.add_argument("other", help="out directory of the sweep with the change")
    ap.add_argument("--threshold", type=float, default=1e-4)
    ap.add_argument("--past-jam", type=float, default=0.01)
    ap.add_argument(
        "--from-phi",
        type=float,
        default=0.0,
        help="compare only from this packing fraction on (e.g. the dense end of the curve)",
    )
    ap.add_argument("--json", help="also write the figures here")
    ap.add_argument("--plot", help="PNG: paired σ ratios and the ensemble-mean curves")
    args = ap.parse_args()

    ref_dir, other_dir = pathlib.Path(args.reference), pathlib.Path(args.other)
    ref_points, other_points = _points(ref_dir), _points(other_dir)
    times = {**_wall_times(ref_dir), **_wall_times(other_dir)}
    pairs, ref_curves, other_curves = [], [], []
    for key in sorted(ref_points):
        if key not in other_points:
            continue
        row: dict = {"grid": dict(key)}
        curves = []
        for name, point in (("reference", ref_points[key]), ("other", other_points[key])):
            curve = Curve.read(point / "series.csv", args.threshold)
            status = json.loads((point / "status.json").read_text())["status"]
            row[name] = {**_counters(curve, status), "wall_time": times.get(point.name)}
            curves.append(curve)
        # Compare only what both runs covered, so that an unfinished run is a shorter pair.
        row.update(compare(*curves, args.past_jam, args.from_phi))
        pairs.append(row)
        ref_curves.append(curves[0])
        other_curves.append(curves[1])

    # Only pairs whose two runs both finished enter the summary: an interrupted run is listed
    # but would compare a shorter stretch and count fewer steps.
    done = [
        i
        for i, r in enumerate(pairs)
        if r["reference"]["status"] == "finished" and r["other"]["status"] == "finished"
    ]
    ref_curves = [ref_curves[i] for i in done]
    other_curves = [other_curves[i] for i in done]
    finished = [pairs[i] for i in done]

    def paired(path: tuple[str, ...]) -> list[float]:
        out = []
        for row in finished:
            v = row
            for k in path:
                v = v.get(k) if isinstance(v, dict) else None
            if v is not None:
                out.append(float(v))
        return out

    summary: dict = {
        "pairs": len(pairs),
        "pairs_finished": len(finished),
        "sigma_signed_median": _mean_se(paired(("sigma_rel_diff", "signed_median"))),
        "sigma_abs_median": _mean_se(paired(("sigma_rel_diff", "median"))),
        "z_signed_median": _mean_se(paired(("z_rel_diff", "signed_median"))),
        "delta_phi_j": _mean_se(paired(("delta_phi_j",))),
    }
    for name in ("newton_per_step", "sweeps_per_step", "rejected_steps", "steps", "wall_time"):
        for side in ("reference", "other"):
            vals = [r[side][name] for r in finished if r[side].get(name) is not None]
            summary[f"{side}_{name}_mean"] = statistics.fmean(vals) if vals else None

    # Packing-to-packing scatter and the ensemble-mean curves, on a common Φ grid.
    if ref_curves:
        lo = max(c.phi_j or np.inf for c in ref_curves + other_curves) + args.past_jam
        lo = max(lo, args.from_phi)
        hi = min(float(c.phi[-1]) for c in ref_curves + other_curves)
        grid = np.linspace(lo, hi, 200) if hi > lo else np.array([])
        if grid.size:
            log_ref, log_other = _on_grid(ref_curves, grid), _on_grid(other_curves, grid)
            scatter = np.nanstd(log_ref, axis=0, ddof=1) if len(ref_curves) > 1 else None
            mean_ref = np.log(np.nanmean(np.exp(log_ref), axis=0))
            mean_other = np.log(np.nanmean(np.exp(log_other), axis=0))
            ratio = np.exp(mean_other - mean_ref) - 1.0
            summary["common_phi_range"] = [float(lo), float(hi)]
            summary["ensemble_mean_sigma_rel_diff"] = {
                "signed_median": float(np.median(ratio)),
                "median": float(np.median(np.abs(ratio))),
                "max": float(np.abs(ratio).max()),
            }
            if scatter is not None:
                summary["packing_scatter_log_sigma_median"] = float(np.median(scatter))
                # The standard error of an n-packing mean, for comparison with the shift.
                summary["packing_scatter_of_the_mean"] = float(
                    np.median(scatter) / math.sqrt(len(ref_curves))
                )
            jams = [c.phi_j for c in ref_curves if c.phi_j is not None]
            if len(jams) > 1:
                summary["packing_scatter_phi_j"] = statistics.stdev(jams)
            if args.plot:
                _plot(args.plot, ref_curves, other_curves, grid, mean_ref, mean_other, finished)

    out = {"reference": str(ref_dir), "other": str(other_dir), "summary": summary, "pairs": pairs}
    print(json.dumps(summary, indent=2))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(out, indent=2))


def _plot(path, ref_curves, other_curves, grid, mean_ref, mean_other, pairs) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for row, a, b in zip(pairs, ref_curves, other_curves, strict=True):
        label = ", ".join(f"{k}={v}" for k, v in row["grid"].items())
        line = ax1.semilogy(a.phi, a.sigma, lw=0.8, label=label)[0]
        ax1.semilogy(b.phi, b.sigma, lw=0.8, ls="--", color=line.get_color())
        g = _on_grid([a, b], grid)
        ax2.plot(grid, np.exp(g[1] - g[0]) - 1.0, lw=0.8, color=line.get_color(), label=label)
    ax2.plot(grid, np.exp(mean_other - mean_ref) - 1.0, lw=2.2, color="k", label="ensemble means")
    ax2.axhline(0.0, color="0.5", lw=0.6)
    ax1.set_xlabel("Φ")
    ax1.set_ylabel("σ_yy/E*  (solid: reference, dashed: other)")
    ax1.set_ylim(bottom=1e-5)
    ax2.set_xlabel("Φ")
    ax2.set_ylabel("σ_other/σ_reference − 1")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
