"""Penetration-guard trips at a fixed step size, from a run directory's last checkpoint: for
each h, ``solver.dt = h`` and ``solver.dt_min_factor = 1``, so that a step tripping the guard is
accepted and counted (``unguarded``) instead of cut, and the same simulated time is covered.

    python bench/results/2026-12-24d/fixed_step_trips.py RUN 0.01 2e-4 1e-4 5e-5 2.5e-5 1.25e-5

An accepted trip leaves its node deeper than the guard's bound in all, so at a step size that
trips often, every later step that deepens it counts too: read the counts at large h as "trips
nearly every step", not as a rate.
"""

from __future__ import annotations

import pathlib
import sys
import time

import numpy as np

import grancd
from grancd.simulation import CHECKPOINT, _packing_from_arrays


def main() -> None:
    run, simulated = pathlib.Path(sys.argv[1]), float(sys.argv[2])
    for h in map(float, sys.argv[3:]):
        overrides = {"solver.dt": h, "solver.dt_min_factor": 1.0}
        cfg = grancd.Config.from_toml(run / "config.toml").with_overrides(overrides)
        with np.load(run / "packing.npz") as f:
            system = cfg.build_system(_packing_from_arrays(dict(f)))
        with np.load(run / CHECKPOINT) as f:
            arrays = {k: f[k] for k in f.files if k not in ("progress", "previous_positions")}
        arrays["clock"] = np.array([arrays["clock"][0], h])  # (time, current step)
        system.set_state_all(arrays)
        steps = int(round(simulated / h))
        t0 = time.process_time()
        system.advance(steps)
        cpu = time.process_time() - t0
        tot = system.totals()
        print(
            f"h = {h:.3e} s: {steps} steps, {cpu:.1f} CPU s, unguarded {tot['unguarded']:.0f}, "
            f"Newton {tot['newton_iterations'] / steps:.2f} and sweeps "
            f"{tot['nlgs_sweeps'] / steps:.1f} per step",
            flush=True,
        )


if __name__ == "__main__":
    main()
