"""Benchmark of one contact-dynamics step (not a test): time per step and per stage, Newton
iterations, NLGS sweeps and the refactorisation fraction, for a packing compressed just past
jamming, plus the projected time of the paper's whole compaction.

    python bench/contact_step.py --n 30 --n-boundary 16
    python bench/contact_step.py --n 400 --n-boundary 64 --phi0 0.81
    python bench/contact_step.py --state states/state_n100_phi0.8600.npz
    python bench/contact_step.py --state runs/paper-claims/points/HASH --threads 1


The packing starts at ``phi0`` in a box of the paper's aspect ratio and is compressed at the
paper's wall speed until the top-wall stress exceeds ``--jam`` × E* (the jamming threshold),
then ``--blocks`` blocks of ``--steps`` steps are timed. Figures are medians over the blocks.

With ``--state FILE`` (an npz written by ``bench/compaction.py --save-state-at``) the system is
rebuilt from the configuration and packing stored in the file, given the stored native state
(``set_state_all``) and timed from there, with no approach phase; given a run directory instead
(a point of a sweep), it starts from that run's last checkpoint. ``--threads`` (default 2) sizes
the native pool.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import resource
import statistics
import time
from typing import Any

import numpy as np
import vector_width

import grancd
from grancd.packing import PAPER_BOX

STAGES = ["detection", "bulk", "factorisation", "free_velocity", "nlgs", "update"]
SUBSTAGES = ["nlgs_sweeps"]


def build(args: argparse.Namespace) -> tuple[grancd.ContactSystem, float, float]:
    if args.n == 400:
        packing = grancd.Packing.generate(n=400, phi0=args.phi0, box=PAPER_BOX, seed=args.seed)
    else:
        packing = grancd.Packing.generate(
            n=args.n, phi0=args.phi0, d_min=0.0192, size_ratio=1.5, seed=args.seed
        )
    width, height = packing.box
    mat = grancd.NeoHookean(E=0.45e6, nu=args.nu)
    system = grancd.ContactSystem(
        packing.meshes(args.n_boundary),
        mat,
        1180.0,
        grancd.box_walls(width, height, top_velocity=0.035),
        friction=args.friction,
        params=grancd.SolverParams(dt=args.dt, nlgs_parallel=bool(args.parallel)),
    )
    return system, width, mat.E_star


def from_checkpoint(run: pathlib.Path, overrides: dict) -> tuple:
    """The system of the run directory ``run`` at its last checkpoint (its resolved
    configuration with ``overrides`` of dotted keys applied), the meshes of its particles and
    the configuration."""
    from grancd.simulation import CHECKPOINT, _packing_from_arrays

    cfg = grancd.Config.from_toml(run / "config.toml").with_overrides(overrides)
    with np.load(run / "packing.npz") as f:
        packing = _packing_from_arrays(dict(f))
    system = cfg.build_system(packing)
    with np.load(run / CHECKPOINT) as f:
        arrays = {k: f[k] for k in f.files if k not in ("progress", "previous_positions")}
    system.set_state_all(arrays)
    return system, packing.meshes(cfg.mesh.n_boundary), cfg


def build_from_state(
    path: str, overrides: dict[str, Any] | None = None
) -> tuple[grancd.ContactSystem, dict[str, Any], grancd.Config]:
    """The system saved by ``bench/compaction.py``: built as the driver builds it (the stored
    configuration, with ``overrides`` of dotted keys applied, and packing), then given the
    stored native state. ``path`` may also be a run directory (a point of a sweep): its last
    checkpoint."""
    if pathlib.Path(path).is_dir():
        from grancd.simulation import CHECKPOINT

        system, _, cfg = from_checkpoint(pathlib.Path(path), overrides or {})
        with np.load(pathlib.Path(path) / CHECKPOINT) as f:
            progress = json.loads(bytes(f["progress"]).decode())
        return system, {"run": str(path), "output": progress["output"]}, cfg
    with np.load(path) as f:
        arrays = dict(f)
    cfg = grancd.Config.loads(bytes(arrays.pop("bench_config")).decode())
    if overrides:
        cfg = cfg.with_overrides(overrides)
    meta = json.loads(bytes(arrays.pop("bench_meta")).decode())
    pk = {
        k[len("bench_packing_") :]: arrays.pop(k)
        for k in list(arrays)
        if k.startswith("bench_packing_")
    }
    packing = grancd.Packing(
        centers=pk["centers"],
        radii=pk["radii"],
        box=(float(pk["box"][0]), float(pk["box"][1])),
        seed=int(pk["seed"]),
        d_min=None if np.isnan(pk["d_min"]) else float(pk["d_min"]),
        d_max=None if np.isnan(pk["d_max"]) else float(pk["d_max"]),
    )
    system = cfg.build_system(packing)
    system.set_state_all(arrays)
    meta["box"] = list(packing.box)
    return system, meta, cfg


def parse_override(item: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--set``: VALUE as a JSON literal (numbers, true/false), else a string."""
    key, sep, text = item.partition("=")
    if not sep:
        raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
    try:
        return key, json.loads(text)
    except ValueError:
        return key, text


def time_blocks(system: grancd.ContactSystem, blocks: int, steps: int) -> dict[str, Any]:
    """Medians over ``blocks`` blocks of ``steps`` accepted steps."""
    # the sweeps' share of the contact stage (not in builds before it was counted)
    timed = STAGES + [s for s in SUBSTAGES if f"time_{s}" in system.totals()]
    per_step, stages, newton, sweeps, refact, contacts = [], {s: [] for s in timed}, [], [], [], []
    rejections = 0
    for _ in range(blocks):
        t_block = time.perf_counter()
        before = system.totals()
        system.advance(steps)
        after = system.totals()
        per_step.append((time.perf_counter() - t_block) / steps)
        for s in timed:
            stages[s].append((after[f"time_{s}"] - before[f"time_{s}"]) / steps)
        newton.append((after["newton_iterations"] - before["newton_iterations"]) / steps)
        sweeps.append((after["nlgs_sweeps"] - before["nlgs_sweeps"]) / steps)
        refact.append(
            (after["refactorisations"] - before["refactorisations"])
            / (after["newton_iterations"] - before["newton_iterations"])
            / system.n_particles
        )
        rejections += int(after["rejections"] - before["rejections"])
        contacts.append(system.last_report()["contacts"])
    med = statistics.median
    return {
        "contacts": int(med(contacts)),
        "step_ms_median": 1e3 * med(per_step),
        "step_ms_blocks": [1e3 * x for x in per_step],
        "stage_ms_median": {s: 1e3 * med(v) for s, v in stages.items()},
        "newton_iterations_per_step": med(newton),
        "nlgs_sweeps_per_step": med(sweeps),
        "refactorisation_fraction": med(refact),
        "rejected_steps": rejections,
    }


def phi_now(system: grancd.ContactSystem) -> float:
    walls = system.walls()
    width = walls[3, 0, 0] - walls[2, 0, 0]
    return float(system.particle_areas().sum() / (width * (walls[1, 0, 1] - walls[0, 0, 1])))


def main_state(args: argparse.Namespace) -> None:
    threads = grancd._core.init_threads(args.threads)
    width = vector_width.apply(args)
    t0 = time.perf_counter()
    overrides = dict(parse_override(item) for item in args.set)
    system, meta, cfg = build_from_state(args.state, overrides)
    setup = time.perf_counter() - t0
    phi0 = phi_now(system)
    timing = time_blocks(system, args.blocks, args.steps)
    figures = {
        "state": args.state,
        "grancd_version": grancd.__version__,
        "threads": threads,
        "vector_width": width,
        "n_particles": system.n_particles,
        "n_boundary": cfg.mesh.n_boundary,
        "n_triangles": cfg.mesh.resolved_n_triangles,
        "dofs": int(sum(2 * m.n_nodes for m in system.meshes)),
        "dt": cfg.solver.dt,
        "state_meta": meta,
        "overrides": overrides,
        "setup_s": setup,
        "phi_at_start": phi0,
        "phi_at_end": phi_now(system),
        "blocks": args.blocks,
        "steps_per_block": args.steps,
        **timing,
        # peak resident memory of the whole process (Linux reports KiB)
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        # 1-minute load average at the end: other work on the (shared) machine
        "loadavg_1min": os.getloadavg()[0],
    }
    print(json.dumps(figures, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--n-boundary", type=int, default=16)
    ap.add_argument("--phi0", type=float, default=0.74)
    ap.add_argument("--nu", type=float, default=0.34)
    ap.add_argument("--friction", type=float, default=0.2)
    ap.add_argument("--dt", type=float, default=1.0179e-4)
    ap.add_argument("--jam", type=float, default=1e-4, help="σ_yy/E* at which timing starts")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--blocks", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--parallel", type=int, default=1)
    ap.add_argument("--json", type=str, default=None, help="also write the figures here")
    ap.add_argument(
        "--state",
        type=str,
        default=None,
        help="time steps from this state (npz of bench/compaction.py, or a run directory)",
    )
    ap.add_argument("--threads", type=int, default=2, help="native threads (default 2)")
    vector_width.add_argument(ap)
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="with --state: dotted config override, e.g. --set solver.newton_tol_v=1e-6",
    )
    args = ap.parse_args()
    if args.state:
        built = ["n", "n_boundary", "phi0", "nu", "friction", "dt", "jam", "seed", "parallel"]
        given = [f"--{k.replace('_', '-')}" for k in built if getattr(args, k) != ap.get_default(k)]
        if given:
            ap.error(f"{' '.join(given)} build a packing; --state times a saved one (use --set)")
        main_state(args)
        return
    threads = grancd._core.init_threads(args.threads)
    vector = vector_width.apply(args)

    t0 = time.perf_counter()
    system, width, e_star = build(args)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    approach_steps = 0
    pre_jam_step_times = []
    while True:
        t1 = time.perf_counter()
        system.advance(50)
        pre_jam_step_times.append((time.perf_counter() - t1) / 50)
        approach_steps += 50
        _, normal = system.wall_forces()
        # jammed: the load reaches the bottom wall through the packing, not just an impact
        if min(normal[0], normal[1]) / width / e_star > args.jam:
            break
    approach = time.perf_counter() - t0

    timing = time_blocks(system, args.blocks, args.steps)

    med = statistics.median
    walls = system.walls()
    phi = system.particle_areas().sum() / (width * (walls[1, 0, 1] - walls[0, 0, 1]))
    figures = {
        "threads": threads,
        "vector_width": vector,
        "n_particles": system.n_particles,
        "n_boundary": args.n_boundary,
        "dofs": int(sum(2 * m.n_nodes for m in system.meshes)),
        "dt": args.dt,
        "setup_s": setup,
        "approach_steps": approach_steps,
        "approach_s": approach,
        "pre_jamming_step_ms_median": 1e3 * med(pre_jam_step_times),
        "phi_at_timing": float(phi),
        **timing,
        # peak resident memory of the whole process (Linux reports KiB)
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    # Paper compaction (docs/method.md#reference-setup): ν = 0.495 needs 23 600 steps at the default
    # h, about 20 % of them before jamming; compressible particles up to 2× more.
    steps = 23_600 * 1.0179e-4 / args.dt
    figures["projected_paper_run_h"] = (
        0.2 * steps * med(pre_jam_step_times) + 0.8 * steps * timing["step_ms_median"] / 1e3
    ) / 3600
    print(json.dumps(figures, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)
    np.seterr(all="ignore")


if __name__ == "__main__":
    main()
