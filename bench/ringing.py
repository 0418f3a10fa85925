"""Follow a ringing element (a diagnostic, not a test): from the last checkpoint of a run
directory, step one accepted step at a time and print, every ``--every`` steps, the step size,
rejections, rescued steps, the fastest nodal speed, the kinetic and elastic energy, the scheme's
numerical dissipation summed so far, and J = det F of one element of one particle (the one a
failure named). Written for the frictionless 400-disk compaction that ended on an element
inverted at the smallest step; ``--set solver.theta=0.55`` follows the same state under the
damped scheme.

    python bench/ringing.py RUN --particle 31 --element 52 --steps 650 --json OUT.json
    python bench/ringing.py RUN --particle 31 --element 52 --steps 650 --set solver.theta=0.55

The run directory needs its config.toml, packing.npz and checkpoint/state.npz (a point of a
sweep, or a part-way export restored by ``grancd reproduce --resume-from``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from contact_step import from_checkpoint, parse_override  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=pathlib.Path)
    ap.add_argument("--particle", type=int, required=True)
    ap.add_argument("--element", type=int, required=True)
    ap.add_argument("--steps", type=int, default=650)
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", type=pathlib.Path, help="also write every printed row here")
    args = ap.parse_args(argv)
    overrides = dict(parse_override(s) for s in args.set)
    system, _, cfg = from_checkpoint(args.run, overrides)
    n = system.n_particles
    rows = []
    numerical = 0.0
    t0 = time.process_time()
    error = ""
    print(f"from step {system.step}, theta {cfg.solver.theta}, dt {system.dt:.4g} s")
    try:
        for i in range(args.steps):
            system.advance(1)
            report = system.last_report()
            numerical += report["energy"]["numerical_dissipation"]
            if i % args.every and i != args.steps - 1 and not report["rescued"]:
                continue
            kinetic, elastic = system.energies()
            fastest = max(
                float(np.linalg.norm(system.velocities(p).reshape(-1, 2), axis=1).max())
                for p in range(n)
            )
            jac = float(system.element_fields(args.particle)["J"][args.element])
            row = {
                "step": system.step,
                "dt": report["dt"],
                "rejections": report["rejections"],
                "rescued": report["rescued"],
                "newton": report["newton_iterations"],
                "fastest_node": fastest,
                "kinetic": kinetic,
                "elastic": elastic,
                "numerical_dissipation_sum": numerical,
                "J": jac,
            }
            rows.append(row)
            print(
                f"step {row['step']} dt {row['dt']:.3g} rej {row['rejections']} "
                f"rescued {int(row['rescued'])} newton {row['newton']} "
                f"fastest {fastest:.3g} m/s KE {kinetic:.4g} EE {elastic:.5g} "
                f"num.diss {numerical:.3g} J {jac:.3f}",
                flush=True,
            )
    except Exception as err:  # the point of the tool is to see where it stops
        error = f"{type(err).__name__}: {err}"
        print(f"stopped: {error}")
    totals = system.totals()
    summary = {
        "run": str(args.run),
        "overrides": overrides,
        "cpu_s": time.process_time() - t0,
        "steps": int(totals["steps"]),
        "rejections": int(totals["rejections"]),
        "rescued": int(totals["rescued"]),
        "error": error,
        "rows": rows,
    }
    print(json.dumps({k: v for k, v in summary.items() if k != "rows"}))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
