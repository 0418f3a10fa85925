"""Why steps are rejected (a diagnostic, not a test): steps a configuration one accepted step at a
time and prints, for every step that needed a cut, the failure that cut it (the native error
message: for the penetration guard, the node, the segment, its local coordinate ξ and the depth),
then how often each kind occurred and where on their segments the guard's nodes were.

    python bench/rejections.py --packing-json PACKING.json --steps 1100
    python bench/rejections.py --preset paper --set solver.dt=2.0358e-4 --steps 3000
    python bench/rejections.py --from-run runs/medium/points/HASH --steps 300

``--from-run`` starts from the last checkpoint of a run directory (its resolved configuration,
with ``--set`` applied). For a guard trip against a particle's segment, the turn of that
particle's boundary at the segment's end nearer the node is printed too (negative: concave).

Only the last failure before each accepted step is seen (``last_report()["last_rejection"]``);
``totals()`` counts all of them by cause.
"""

from __future__ import annotations

import argparse
import collections
import pathlib
import re
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from compaction import build_config  # noqa: E402
from contact_step import from_checkpoint, parse_override  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--preset", default="paper")
    src.add_argument("--config", help="configuration TOML file instead of a preset")
    src.add_argument("--from-run", type=pathlib.Path, help="a run directory's last checkpoint")
    ap.add_argument("--packing-json", help="a packing file (JSON: box, particles, setup)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--steps", type=int, default=1000, help="accepted steps to take")
    ap.add_argument("--show", type=int, default=10, help="messages to print")
    args = ap.parse_args()
    if args.from_run is not None and args.packing_json is not None:
        ap.error("--packing-json builds a run; --from-run continues one (give one of them)")

    if args.from_run is not None:
        system, meshes, cfg = from_checkpoint(args.from_run, dict(map(parse_override, args.set)))
    else:
        args.stop_phi, args.threads = None, None
        cfg, _ = build_config(args)
        packing = cfg.make_packing()
        system = cfg.build_system(packing)
        meshes = packing.meshes(cfg.mesh.n_boundary)
    start = system.step
    if cfg.solver.dt_regrow_after == 0:
        raise SystemExit(
            "solver.dt_regrow_after = 0 completes a cut interval in sub-steps, and the step "
            "that reports the cut is not the last one: run with dt_regrow_after >= 1"
        )

    messages: list[tuple[int, str]] = []
    for _ in range(args.steps):
        system.advance(1)
        r = system.last_report()
        if r["rejections"] and r["last_rejection"]:
            message = r["last_rejection"]
            turn = kink_turn(system, meshes, message)
            if turn is not None:
                message += f" [the antagonist's boundary turns {turn:+.1f}° at the nearer end]"
            messages.append((system.step, message))
    totals = system.totals()
    print(
        f"{system.step - start} steps, {int(totals['rejections'])} rejected, "
        f"{int(totals['relinearisations'])} re-solved on their end geometry, "
        f"{totals['newton_iterations'] / max(system.step - start, 1):.2f} Newton iterations per "
        "step; by cause: "
        + ", ".join(
            f"{k[len('rejected_') :]} {int(v)}"
            for k, v in totals.items()
            if k.startswith("rejected_") and v
        )
    )
    for step, m in messages[: args.show]:
        print(f"  step {step}: {m}")
    xi = [float(x.group(1)) for _, m in messages if (x := re.search(r"xi = ([-0-9.e]+)", m))]
    if xi:
        q = np.quantile(xi, [0.0, 0.1, 0.5, 0.9, 1.0])
        print(f"  guard nodes' xi on their segments (0, 10, 50, 90, 100 %): {np.round(q, 3)}")
    number = r"-?\d[\d.]*(?:e[-+]?\d+)?"
    kinds = collections.Counter(re.sub(number, "#", m)[:60] for _, m in messages)
    for kind, n in kinds.most_common():
        print(f"  {n:5d} x {kind}…")


def kink_turn(system, meshes, message: str) -> float | None:
    """Turn (degrees, CCW positive) of the antagonist's boundary at the end of the tripping
    segment nearer the node, read from a guard message; None for other failures."""
    m = re.search(r"against particle (\d+) segment (\d+)-(\d+) \(xi = ([-0-9.e]+)\)", message)
    if m is None:
        return None
    q, a, b, xi = int(m[1]), int(m[2]), int(m[3]), float(m[4])
    points = system.positions(q).reshape(-1, 2)[np.asarray(meshes[q].boundary)]
    n = len(points)
    v = a if xi < 0.5 else b
    e1, e2 = points[v] - points[v - 1], points[(v + 1) % n] - points[v]
    cross = e1[0] * e2[1] - e1[1] * e2[0]
    return float(np.degrees(np.arctan2(cross, e1 @ e2)))


if __name__ == "__main__":
    main()
