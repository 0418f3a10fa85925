"""What the step-regrowth policy costs where the guard trips often (a diagnostic, not a test):
from a run's last checkpoint, advance the same wall travel (``--outputs`` output intervals) once
per policy and print, for each, the CPU seconds, the steps taken, the rejected and re-solved
steps, and the state reached (top-plate σ_yy/E* of the last step, Φ). A policy is a value of
``solver.dt_regrow_after`` (``solver.dt_regrow = "steps"``), or ``backoff:N``
(``solver.dt_regrow = "backoff"`` with the longest wait ``dt_regrow_after = N``; ``backoff`` is
``backoff:20``).

    python bench/regrow.py runs/medium/points/HASH --outputs 10 --values 20 5 2 0 backoff
    python bench/regrow.py runs/medium/points/HASH --values 20 --set solver.penetration_guard=0.02

Each policy starts from the same checkpoint, so the rows differ only by the policy; one window
says what a policy costs, not whether it changes the physics (that takes whole runs).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from contact_step import from_checkpoint, parse_override  # noqa: E402

import grancd  # noqa: E402
from grancd.observe import measure  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=pathlib.Path, help="a run directory with a checkpoint")
    ap.add_argument("--outputs", type=int, default=10, help="output intervals to advance")
    ap.add_argument("--values", nargs="+", default=["20", "5", "2", "0", "backoff"])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    extra = dict(map(parse_override, args.set))
    # the pool is sized once per process; the configuration's threads are not read here
    threads = grancd._core.init_threads(args.threads)
    if threads != args.threads:
        raise SystemExit(f"--threads {args.threads}: the native pool already runs {threads}")

    print(
        "policy           CPU s  steps  rejected  re-solved  steps/dt  Newton/step  "
        "sweeps/step  max pen. m  sigma_yy/E*  phi"
    )
    for value in args.values:
        backoff = value.startswith("backoff")
        if backoff:
            cap = int(value.partition(":")[2] or 20)
            overrides = {**extra, "solver.dt_regrow": "backoff", "solver.dt_regrow_after": cap}
        else:
            overrides = {**extra, "solver.dt_regrow": "steps", "solver.dt_regrow_after": int(value)}
        system, _, cfg = from_checkpoint(args.run, overrides)
        intervals = args.outputs * cfg.steps_per_output()
        t_end = system.time + intervals * cfg.solver.dt
        start_step = system.step
        system.take_interval()  # the counters from here on
        c0 = time.process_time()
        if backoff or value == "0":
            system.advance(intervals)  # whole intervals, as a run advances
        else:
            system.advance_to(t_end)
        cpu = time.process_time() - c0
        interval = system.take_interval()
        state = measure(system, 1.0, cfg.rattler_min_contacts, interval)
        totals = system.totals()
        steps = system.step - start_step
        print(
            f"{value:>15}  {cpu:5.1f}  {steps:5d}  {int(interval['rejections']):8d}  "
            f"{int(totals['relinearisations']):9d}  {steps / intervals:8.2f}  "
            f"{interval['newton_iterations'] / steps:11.2f}  "
            f"{interval['nlgs_sweeps'] / steps:11.1f}  "
            f"{interval['max_penetration']:10.3e}  "
            f"{state.sigma_yy_top / cfg.material().E_star:11.5e}  {state.phi:.5f}"
        )
        causes = {
            k.removeprefix("rejected_"): int(v)
            for k, v in totals.items()
            if k.startswith("rejected_") and v
        }
        if causes:
            print(f"{'':>15}  rejected by cause: {causes}")


if __name__ == "__main__":
    main()
