"""Benchmark of how the cost of a step grows with the number of disks (not a test): step time
at N = 25, 100, 400 at the same distance past jamming (Φ − Φ_J = ``--dphi``, default 0.03), from
states made by ``bench/compaction.py``, and the exponent a of a log-log fit cost ∝ N^a.

    python bench/scaling.py --make --states-dir STATES     # make, then time
    python bench/scaling.py --states-dir STATES            # time existing
    python bench/scaling.py --state 25=a.npz --state 100=b.npz --state 400=c.npz

``--make`` runs, for every N missing a state, the paper setup (64 boundary nodes, 400 triangles,
h = 1.0179e-4 s, μ = 0.2, ν = 0.34) with N disks of the paper's sizes (d_min = 0.0192 m, box
derived at the paper's aspect ratio, Φ0 = 0.74) — the paper preset itself for N = 400 — until Φ
first passes Φ_J + dphi (Φ_J read online: the first output of the run of outputs with
min(top, bottom) σ_yy/E* above 1e-4), saving the state there (``state_n{N}_jam+{dphi}.npz``).
Each state is timed by ``bench/contact_step.py --state`` in its own process (its own peak
memory). The 400-disk state takes about half an hour to make on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
STAGES = ["detection", "bulk", "factorisation", "free_velocity", "nlgs", "update"]


def state_name(n: int, dphi: float) -> str:
    return f"state_n{n}_jam+{dphi:.4f}.npz"


def make_state(n: int, args: argparse.Namespace, states: pathlib.Path) -> pathlib.Path:
    cmd = [sys.executable, str(HERE / "compaction.py"), "--preset", "paper"]
    if n != 400:
        cmd += [
            "--set",
            f"packing.n={n}",
            "--set",
            f"packing.phi0={args.phi0}",
            "--set",
            "packing.d_min=0.0192",
        ]
    out = pathlib.Path(tempfile.mkdtemp(prefix=f"scaling-n{n}-", dir=states))
    cmd += [
        "--save-state-above-jam",
        str(args.dphi),
        "--stop-after-states",
        "--out",
        str(out),
        "--json",
        str(out / "compaction.json"),
    ]
    print("+", " ".join(cmd), file=sys.stderr, flush=True)
    subprocess.run(cmd, check=True)
    made = out / "states" / state_name(n, args.dphi)
    target = states / state_name(n, args.dphi)
    made.replace(target)
    return target


def time_state(path: pathlib.Path, args: argparse.Namespace) -> dict:
    with tempfile.NamedTemporaryFile(suffix=".json") as tmp:
        cmd = [
            sys.executable,
            str(HERE / "contact_step.py"),
            "--state",
            str(path),
            "--blocks",
            str(args.blocks),
            "--steps",
            str(args.steps),
            "--threads",
            str(args.threads),
            "--json",
            tmp.name,
        ]
        print("+", " ".join(cmd), file=sys.stderr, flush=True)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        return json.loads(pathlib.Path(tmp.name).read_text())


def fit(ns: list[int], ys: list[float]) -> float | None:
    if len(ns) < 2 or min(ys) <= 0:
        return None
    return float(np.polyfit(np.log(ns), np.log(ys), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[25, 100, 400])
    ap.add_argument("--dphi", type=float, default=0.03, help="Φ − Φ_J of the states")
    ap.add_argument("--phi0", type=float, default=0.74, help="Φ0 of the N != 400 packings")
    ap.add_argument(
        "--states-dir",
        default=str(pathlib.Path.home() / ".cache" / "grancd-bench" / "scaling"),
        help="where the states are kept (default ~/.cache/grancd-bench/scaling)",
    )
    ap.add_argument("--state", action="append", default=[], metavar="N=FILE")
    ap.add_argument("--make", action="store_true", help="make the missing states first")
    ap.add_argument("--blocks", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()

    states = pathlib.Path(args.states_dir)
    paths: dict[int, pathlib.Path] = {}
    for item in args.state:
        n, _, f = item.partition("=")
        paths[int(n)] = pathlib.Path(f)
    if not args.state:
        for n in args.n:
            p = states / state_name(n, args.dphi)
            if not p.exists() and args.make:
                states.mkdir(parents=True, exist_ok=True)
                p = make_state(n, args, states)
            if p.exists():
                paths[n] = p
            else:
                print(f"no state for N = {n} ({p}); use --make", file=sys.stderr)
    rows = []
    for n in sorted(paths):
        r = time_state(paths[n], args)
        meta = r["state_meta"]
        phi_j = meta.get("phi_j_online")
        rows.append(
            {
                "n": r["n_particles"],
                "state": str(paths[n]),
                "phi": r["phi_at_start"],
                "phi_j": phi_j,
                "phi_minus_phi_j": None if phi_j is None else r["phi_at_start"] - phi_j,
                "dofs": r["dofs"],
                "contacts": r["contacts"],
                "step_ms": r["step_ms_median"],
                "stage_ms": r["stage_ms_median"],
                "newton": r["newton_iterations_per_step"],
                "sweeps": r["nlgs_sweeps_per_step"],
                "refactorisation_fraction": r["refactorisation_fraction"],
                "peak_rss_mb": r["peak_rss_mb"],
            }
        )
    ns = [r["n"] for r in rows]
    result = {
        "dphi": args.dphi,
        "rows": rows,
        "exponent_step": fit(ns, [r["step_ms"] for r in rows]),
        "exponent_stage": {s: fit(ns, [r["stage_ms"][s] for r in rows]) for s in STAGES},
        "exponent_sweeps": fit(ns, [r["sweeps"] for r in rows]),
    }
    print(
        f"{'N':>5}{'phi':>8}{'phi-phiJ':>10}{'contacts':>9}{'ms/step':>10}{'newton':>8}"
        f"{'sweeps':>8}{'refact':>8}{'RSS MB':>8}"
    )
    for r in rows:
        d = r["phi_minus_phi_j"]
        print(
            f"{r['n']:>5}{r['phi']:>8.4f}{'-' if d is None else format(d, '.4f'):>10}"
            f"{r['contacts']:>9}{r['step_ms']:>10.2f}{r['newton']:>8.2f}{r['sweeps']:>8.1f}"
            f"{r['refactorisation_fraction']:>8.3f}{r['peak_rss_mb']:>8.0f}"
        )
    a = result["exponent_step"]
    print(f"cost per step ∝ N^a: a = {'-' if a is None else format(a, '.2f')}")
    print(
        "per stage: "
        + ", ".join(
            f"{s} {'-' if v is None else format(v, '.2f')}"
            for s, v in result["exponent_stage"].items()
        )
    )
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
