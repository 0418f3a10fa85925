"""Where a finished grid's CPU went, per (ν, μ_f) (a diagnostic, not a test): from each point's
``timing.json`` and series, the CPU seconds, steps, rejected steps, median step length, Newton
iterations and NLGS sweeps per step, averaged over seeds, and each group's share of the grid.

    python bench/cost_table.py results/medium/points

Reads exported points (``series.csv.gz``) or run directories alike; finished points only.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

import grancd


def point_costs(path: pathlib.Path) -> dict[str, float]:
    run = grancd.load(path)
    s = run.series
    steps = float(s["step"][-1])
    timing = json.loads((path / "timing.json").read_text())
    return {
        "cpu_s": float(timing["cpu_seconds"]),
        "steps": steps,
        "rejected_pct": 100.0 * float(np.sum(s["rejected_steps"])) / steps,
        "median_dt_over_h": float(np.median(s["dt"][1:])) / run.config.solver.dt,
        "final_strain": float(s["strain"][-1]),
        "newton_per_step": float(np.sum(s["newton_iterations"])) / steps,
        "sweeps_per_step": float(np.sum(s["nlgs_sweeps"])) / steps,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points", type=pathlib.Path, help="a directory of point directories")
    args = ap.parse_args()
    groups: dict[tuple[float, float], list[dict[str, float]]] = {}
    for path in sorted(p for p in args.points.iterdir() if (p / "timing.json").is_file()):
        run = grancd.load(path)
        if run.status != "finished":
            continue
        key = (run.config.material.nu, run.config.contact.friction)
        groups.setdefault(key, []).append(point_costs(path))
    if not groups:
        ap.error(f"{args.points} holds no finished point with a timing.json")
    total = sum(c["cpu_s"] for costs in groups.values() for c in costs)
    columns = list(next(iter(groups.values()))[0])
    print("| ν | μ_f | seeds | " + " | ".join(columns) + " | share of CPU |")
    print("|---" * (len(columns) + 4) + "|")
    for (nu, mu), costs in sorted(groups.items()):
        means = [np.mean([c[k] for c in costs]) for k in columns]
        share = sum(c["cpu_s"] for c in costs) / total
        cells = " | ".join(f"{m:.3g}" for m in means)
        print(f"| {nu} | {mu} | {len(costs)} | {cells} | {share:.1%} |")
    print(f"\n{sum(map(len, groups.values()))} points, {total / 3600:.2f} h CPU in all")


if __name__ == "__main__":
    main()
