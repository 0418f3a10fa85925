"""Does a full step fail more often right after half steps than after full steps? (a
diagnostic of the backoff regrowth, not a test)

    python bench/results/2026-12-25/probe.py RUN half 16   # 2 half steps, then try dt; undo
    python bench/results/2026-12-25/probe.py RUN full 32   # try dt in every step

From the last checkpoint of the run directory RUN. In ``half`` mode each try is made from the
state two half steps on, and the state is put back after it, so the tries sample the
half-step trajectory; in ``full`` mode the run goes on at dt (halved only for the step that was
cut). Prints each try's outcome and the guard's message.
"""

from __future__ import annotations

import pathlib
import re
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
from contact_step import from_checkpoint  # noqa: E402

import grancd  # noqa: E402


def main() -> None:
    run, mode, n = pathlib.Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
    grancd._core.init_threads(1)
    # the step never regrows by itself: every size is set before the step
    system, _, cfg = from_checkpoint(
        run, {"solver.dt_regrow": "steps", "solver.dt_regrow_after": 10**9}
    )
    dt = cfg.solver.dt

    def one(h: float):
        system._native.set_clock(system.time, system.step, h)
        before = system.totals()["rejections"]
        system.advance(1)
        return int(system.totals()["rejections"] - before), system.last_report()

    fails = 0
    for i in range(n):
        if mode == "half":
            one(0.5 * dt)
            one(0.5 * dt)
            state = system.get_state()
            rejected, r = one(dt)
            system.set_state_all(state)
        else:
            rejected, r = one(dt)
        fails += rejected > 0
        m = re.search(r"([\d.e-]+) m deeper, to ([\d.e-]+) m", r["last_rejection"] or "")
        why = f"deeper {m.group(1)} to {m.group(2)}" if m else (r["last_rejection"] or "")[:120]
        print(
            f"{i} {mode} rej={rejected} h/dt={r['dt'] / dt:.3f} "
            f"maxpen={r['max_penetration']:.2e} {why if rejected else ''}",
            flush=True,
        )
    print(f"{mode}: {fails} of {n} full-step tries rejected")


if __name__ == "__main__":
    main()
