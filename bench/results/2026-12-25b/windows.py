"""Solver counters of several compaction series over the same Φ windows (not a test).

    python bench/results/2026-12-25b/windows.py LABEL=SERIES.csv[.gz] ... [--edges 0.81 0.8137 ...]

Each row sums, over the outputs whose Φ falls in the window (lo, hi], the Newton iterations,
NLGS sweeps and rejected steps of a series, and counts the outputs at less than the series'
largest step (the step was cut or is regrowing). A window past the shortest series' last Φ is
left out, so every row compares the same stretch of the compaction.
"""

from __future__ import annotations

import argparse

import pandas as pd


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("series", nargs="+", help="LABEL=PATH")
    ap.add_argument(
        "--edges",
        type=float,
        nargs="+",
        default=[0.81, 0.8137, 0.8637, 0.90, 0.93, 0.95, 0.96, 0.97],
        help="window edges in Φ (default: start, Φ_J of the paper preset, Φ_J + 0.05, ...)",
    )
    args = ap.parse_args()
    runs = {}
    for item in args.series:
        label, _, path = item.partition("=")
        runs[label] = pd.read_csv(path)
    end = min(float(d.phi.iloc[-1]) for d in runs.values())
    edges = [e for e in args.edges if e < end - 1e-4] + [end]  # no sliver of a window
    print("| Φ window | " + " | ".join(f"{k}: Newton / sweeps / cut / short" for k in runs) + " |")
    print("|---|" + "---|" * len(runs))
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        cells = []
        for d in runs.values():
            m = (d.phi > lo) & (d.phi <= hi)
            full = d.dt.max()
            short = int((d.dt[m] < 0.999 * full).sum())
            cells.append(
                f"{d.newton_iterations[m].sum():.0f} / {d.nlgs_sweeps[m].sum():.0f} / "
                f"{d.rejected_steps[m].sum():.0f} / {short} of {int(m.sum())}"
            )
        print(f"| {lo:.4f}–{hi:.4f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
