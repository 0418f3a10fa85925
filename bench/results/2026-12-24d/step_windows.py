"""Step control per Φ window of committed points: outputs, steps, rejected steps (per accepted
step), the median and smallest step as a fraction of dt, and the steps accepted unguarded at the
smallest step. An output is a fixed number of accepted steps, so where steps are cut an output
covers less wall travel and a Φ window takes more outputs.

    python bench/results/2026-12-24d/step_windows.py results/medium-anj/points/nu0.495_mu0_seed1 \
        results/medium/points/nu0.495_mu0_seed1
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np
import pandas as pd

import grancd

WINDOWS = ((0.76, 0.84), (0.84, 0.88), (0.88, 0.92), (0.92, 0.95))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points", nargs="+", type=pathlib.Path)
    args = ap.parse_args()
    print(
        "| point | element | Φ | outputs | steps | rejected | per step | median h/dt | smallest "
        "| unguarded |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for point in args.points:
        cfg = grancd.Config.from_toml(point / "config.toml")
        dt = cfg.solver.dt
        s = pd.read_csv(point / "series.csv.gz")
        steps = s["step"].diff().fillna(0.0)
        for lo, hi in WINDOWS:
            w = (s["phi"] > lo) & (s["phi"] <= hi) & (s["output"] > 0)  # output 0 has no step
            n_steps, rejected = steps[w].sum(), s["rejected_steps"][w].sum()
            h = s["dt"][w] / dt
            print(
                f"| {point.name} | {cfg.material.element} | {lo}–{hi} | {w.sum()} | "
                f"{n_steps:.0f} | {rejected:.0f} | {rejected / n_steps:.1%} | "
                f"{np.median(h):.3f} | {h.min():.4f} | {s['unguarded_steps'][w].sum():.0f} |"
            )


if __name__ == "__main__":
    main()
