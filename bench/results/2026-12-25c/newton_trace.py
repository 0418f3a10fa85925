"""Newton iterations of each step from a saved state (a diagnostic, not a test).

    python bench/results/2026-12-25c/newton_trace.py RUN STEPS [KEY=VALUE ...]

RUN is a run directory (its last checkpoint) or a state of ``bench/compaction.py``; the
overrides are dotted configuration keys, as ``bench/contact_step.py --set`` takes them. Prints,
per step, its size, its number of iterations and, per iteration, the scaled velocity change,
the scaled residual, the contact sweeps and the refactorisations (``newton_trace`` of the
step's report). One native thread.
"""

from __future__ import annotations

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))

from contact_step import build_from_state, parse_override  # noqa: E402

import grancd  # noqa: E402


def main() -> None:
    grancd._core.init_threads(1)
    state, steps = sys.argv[1], int(sys.argv[2])
    overrides = dict(parse_override(a) for a in sys.argv[3:])
    system, _, _ = build_from_state(state, overrides)
    for k in range(steps):
        system.advance(1)
        report = system.last_report()
        trace = report["newton_trace"]
        cells = " ".join(f"{t[0]:.1e}/{t[1]:.0e}/{t[2]}/{t[3]}" for t in trace)
        print(k, report["dt"], len(trace), cells)


if __name__ == "__main__":
    main()
