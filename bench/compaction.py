"""Benchmark of a whole compaction (not a test): the real driver, ``grancd.Simulation(cfg,
out).run()``, end to end with frames off, and where its time goes before jamming, over
Φ_J … Φ_J + 0.05 and beyond.

    python bench/compaction.py                                   # the paper preset (hours)
    python bench/compaction.py --preset quick --json quick.json
    python bench/compaction.py --preset paper --set packing.n=100 --set packing.phi0=0.74 \\
        --set packing.d_min=0.0192 --stop-phi 0.87 --save-state-at 0.86
    python bench/compaction.py --packing-json PACKING.json

``--packing-json`` runs a packing file in JSON (``box`` = [W, H], ``particles`` =
[[x, y, r], ...], ``setup`` = {E, nu, rho, friction, wall_friction, wall_speed, n_boundary,
n_triangles, theta, dt, stop_wall_displacement}) with its stored setup and 200 outputs over the
wall travel. ``--save-state-at`` writes, when Φ first passes each value, an npz with the native
state (``system.get_state()``) plus what rebuilds the system (``bench_config`` = the resolved
configuration TOML, ``bench_packing_*`` = the packing, ``bench_meta`` = JSON: Φ, output, step,
Φ_J so far); ``bench/contact_step.py --state FILE`` times steps from it.

Per-output counters come from ``system.totals()`` read by the ``on_output`` callback of
``Simulation.run``; on an older grancd without it the bench hooks ``Simulation._write_output``
instead (same readings, same driver). Jamming is :func:`grancd.analysis.jamming_point` on
min(top, bottom) σ_yy/E* with ``--jam-threshold`` (default 1e-4): the first output after which it
stays above. Each output's counters belong to the interval that ends at it: the "before" window
holds the intervals ending at or before the jamming output, "jamming" those ending at Φ_J < Φ <=
Φ_J + 0.05, "beyond" the rest. Wall times include the driver's measuring and writing.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import pathlib
import resource
import statistics
import sys
import tempfile
import time
from typing import Any

import numpy as np
import vector_width

import grancd
from grancd.analysis import jamming_point

STAGES = ["detection", "bulk", "factorisation", "free_velocity", "nlgs", "update"]
COUNTERS = ["steps", "rejections", "newton_iterations", "refactorisations", "nlgs_sweeps"]


def _extra_counters(totals: dict[str, float]) -> list[str]:
    """Counters of newer builds: rejections by cause, the contact solver's sweep time."""
    return [
        k
        for k in totals
        if k.startswith("rejected_")
        or k in ("time_nlgs_sweeps", "relinearisations", "unguarded", "rescued")
    ]


JAM_WINDOW = 0.05


class _StopBench(Exception):
    """Raised from the callback to end a run early (``--stop-after-states``)."""


def _parse_value(text: str) -> Any:
    """A ``--set`` value: TOML/JSON-like literals (numbers, true/false, lists), else a string."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    try:
        return json.loads(text)
    except ValueError:
        return text


def config_from_packing_json(path: str, base: grancd.Config) -> tuple[grancd.Config, dict]:
    """The packing file as a configuration: explicit particles in its box, its stored
    setup (every key of ``setup`` maps to a config key) and 200 outputs over the wall travel."""
    data = json.loads(pathlib.Path(path).read_text())
    s = data["setup"]
    travel = float(s["stop_wall_displacement"])
    overrides = {
        "packing.particles": [list(map(float, p)) for p in data["particles"]],
        "box.width": float(data["box"][0]),
        "box.height": float(data["box"][1]),
        "material.E": float(s["E"]),
        "material.nu": float(s["nu"]),
        "material.rho": float(s["rho"]),
        "contact.friction": float(s["friction"]),
        "contact.wall_friction": float(s["wall_friction"]),
        "loading.wall_speed": float(s["wall_speed"]),
        "loading.stop_wall_displacement": travel,
        "loading.stop_phi": None,
        "loading.stop_strain": None,
        "mesh.n_boundary": int(s["n_boundary"]),
        "mesh.n_triangles": int(s["n_triangles"]),
        "solver.theta": float(s["theta"]),
        "solver.dt": float(s["dt"]),
        "output.every": travel / 200,
    }
    known = {k.split(".")[1] for k in overrides} | {"stop_wall_displacement"}
    unmapped = sorted(set(s) - known)
    cfg = base.with_overrides(overrides)
    info = {
        "packing_json": os.path.abspath(path),
        "setup": s,
        "unmapped_setup_keys": unmapped,
        "nominal_dt_intervals": travel / float(s["wall_speed"]) / float(s["dt"]),
    }
    return cfg, info


def build_config(args: argparse.Namespace) -> tuple[grancd.Config, dict]:
    info: dict[str, Any] = {}
    if args.config:
        cfg = grancd.Config.from_toml(args.config)
        info["config_file"] = os.path.abspath(args.config)
    else:
        cfg = grancd.Config.preset(args.preset)
        info["preset"] = args.preset
    if args.packing_json:
        cfg, more = config_from_packing_json(args.packing_json, cfg)
        info.update(more)
    overrides: dict[str, Any] = {"output.frames": False}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected key=value")
        overrides[key.strip()] = _parse_value(value)
    if args.stop_phi is not None:
        overrides["loading.stop_phi"] = args.stop_phi
    if args.threads is not None:
        overrides["output.threads"] = args.threads
    cfg = cfg.with_overrides(overrides)
    info["overrides"] = {k: v for k, v in overrides.items()}
    return cfg, info


def _packing_arrays(packing: grancd.Packing) -> dict[str, np.ndarray]:
    return {
        "bench_packing_centers": np.asarray(packing.centers),
        "bench_packing_radii": np.asarray(packing.radii),
        "bench_packing_box": np.array(packing.box, dtype=float),
        "bench_packing_seed": np.array(packing.seed),
        # None (explicit particles) is stored as NaN
        "bench_packing_d_min": np.array(np.nan if packing.d_min is None else packing.d_min),
        "bench_packing_d_max": np.array(np.nan if packing.d_max is None else packing.d_max),
    }


class Recorder:
    """Reads the counters after every output; saves states when Φ first passes the targets."""

    def __init__(
        self,
        cfg: grancd.Config,
        out: pathlib.Path,
        save_at: list[float],
        save_above_jam: list[float],
        jam_threshold: float,
        stop_after_states: bool,
        t0: float,
    ) -> None:
        self.cfg = cfg
        self.out = out
        self.e_star = cfg.material().E_star
        self.save_at = sorted(save_at)
        self.save_above_jam = sorted(save_above_jam)
        self.jam_threshold = jam_threshold
        self.stop_after_states = stop_after_states
        self.t0 = t0
        self.rows: list[dict[str, Any]] = []
        self.saved: list[dict[str, Any]] = []
        self.overhead = 0.0
        self._run_start: int | None = None  # first output of the current run above threshold
        self.packing: grancd.Packing | None = None

    def __call__(self, system: Any, state: Any) -> None:
        now = time.perf_counter()
        tot = system.totals()
        load = min(state.sigma_yy_top, state.sigma_yy_bottom) / self.e_star
        row = {
            "output": len(self.rows),
            "wall_clock": now - self.t0,
            "phi": float(state.phi),
            "strain": float(state.strain),
            "load": float(load),
            "contacts": int(state.n_contacts),
            **{k: float(tot[k]) for k in COUNTERS},
            **{f"time_{s}": float(tot[f"time_{s}"]) for s in STAGES},
            "time_total": float(tot["time_total"]),
            **{k: float(tot[k]) for k in _extra_counters(tot)},
        }
        self.rows.append(row)
        # one line per output as it happens: a run cut short (a session ending) keeps its figures
        with open(self.out / "bench_rows.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")
        if load > self.jam_threshold:
            if self._run_start is None:
                self._run_start = row["output"]
        else:
            self._run_start = None
        self._maybe_save(system, row)
        self.overhead += time.perf_counter() - now
        if self.stop_after_states and self._all_saved():
            raise _StopBench

    def _all_saved(self) -> bool:
        return bool(self.saved) and not self.save_at and not self.save_above_jam

    def _maybe_save(self, system: Any, row: dict[str, Any]) -> None:
        phi = row["phi"]
        phi_j = self.rows[self._run_start]["phi"] if self._run_start is not None else None
        while self.save_at and phi >= self.save_at[0]:
            self._save(system, row, f"phi{self.save_at[0]:.4f}", phi_j)
            self.save_at.pop(0)
        while self.save_above_jam and phi_j is not None and phi >= phi_j + self.save_above_jam[0]:
            self._save(system, row, f"jam+{self.save_above_jam[0]:.4f}", phi_j)
            self.save_above_jam.pop(0)

    def _save(self, system: Any, row: dict[str, Any], tag: str, phi_j: float | None) -> None:
        states = self.out / "states"
        states.mkdir(exist_ok=True)
        n = system.n_particles
        path = states / f"state_n{n}_{tag}.npz"
        arrays = dict(system.get_state())
        clash = [k for k in arrays if k.startswith("bench_")]
        if clash:
            raise RuntimeError(f"native state keys clash with the bench's: {clash}")
        meta = {
            "phi": row["phi"],
            "output": row["output"],
            "step": int(system.step),
            "time": float(system.time),
            "n_particles": n,
            "phi_j_online": phi_j,
            "jam_threshold": self.jam_threshold,
            "tag": tag,
            "grancd_version": grancd.__version__,
        }
        arrays["bench_config"] = np.frombuffer(self.cfg.dumps().encode(), dtype=np.uint8)
        arrays["bench_meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        if self.packing is None:
            self.packing = _read_packing(self.out)
        arrays.update(_packing_arrays(self.packing))
        np.savez(path, **arrays)
        self.saved.append({"path": str(path), **meta})
        print(f"saved state {path} (phi {row['phi']:.4f}, step {system.step})", file=sys.stderr)


def _diff(a: dict[str, float] | None, b: dict[str, float]) -> dict[str, float]:
    keys = COUNTERS + [f"time_{s}" for s in STAGES] + ["time_total", "wall_clock"]
    keys += _extra_counters(b)
    return {k: b[k] - (a[k] if a is not None else 0.0) for k in keys}


def window_figures(rows: list[dict[str, Any]], n_particles: int) -> dict[str, Any]:
    """Sums over consecutive outputs: wall time, counters, per-step means, stage split."""
    if not rows:
        return {"outputs": 0}
    acc = {k: 0.0 for k in rows[0]["delta"]}
    for r in rows:
        for k, v in r["delta"].items():
            acc[k] += v
    steps = acc["steps"]
    stage_s = {s: acc[f"time_{s}"] for s in STAGES}
    native = acc["time_total"]
    return {
        "outputs": len(rows),
        "phi_range": [rows[0]["phi"], rows[-1]["phi"]],
        "wall_s": acc["wall_clock"],
        "native_s": native,
        "steps": int(steps),
        "rejected_steps": int(acc["rejections"]),
        "refactorisations": int(acc["refactorisations"]),
        "newton_iterations_per_step": acc["newton_iterations"] / steps if steps else None,
        "nlgs_sweeps_per_step": acc["nlgs_sweeps"] / steps if steps else None,
        "refactorisation_fraction": (
            acc["refactorisations"] / acc["newton_iterations"] / n_particles
            if acc["newton_iterations"]
            else None
        ),
        "step_ms": 1e3 * native / steps if steps else None,
        "stage_s": stage_s,
        "stage_fraction": {s: (v / native if native else None) for s, v in stage_s.items()},
        "nlgs_sweeps_s": acc.get("time_nlgs_sweeps"),
        "rejections_by_cause": {
            k[len("rejected_") :]: int(v) for k, v in acc.items() if k.startswith("rejected_") and v
        },
    }


def analyse(rec: Recorder, n_particles: int, jam_threshold: float) -> dict[str, Any]:
    rows = rec.rows
    prev = None
    for r in rows:
        r["delta"] = _diff(prev, r)
        prev = r
    # output 0 carries the setup (packing, meshes, build): reported apart
    setup_s = rows[0]["wall_clock"] if rows else None
    body = rows[1:]
    jp = jamming_point(
        [r["strain"] for r in rows],
        [r["phi"] for r in rows],
        [r["load"] for r in rows],
        jam_threshold,
    )
    if jp is None:
        windows = {"before": window_figures(body, n_particles), "jamming": None, "beyond": None}
        phi_j = None
    else:
        phi_j = jp.phi
        windows = {
            "before": window_figures([r for r in body if r["output"] <= jp.index], n_particles),
            "jamming": window_figures(
                [r for r in body if r["output"] > jp.index and r["phi"] <= phi_j + JAM_WINDOW],
                n_particles,
            ),
            "beyond": window_figures(
                [r for r in body if r["output"] > jp.index and r["phi"] > phi_j + JAM_WINDOW],
                n_particles,
            ),
        }
    return {
        "setup_s": setup_s,
        "phi_j": phi_j,
        "jamming_output": None if jp is None else jp.index,
        "jam_threshold": jam_threshold,
        "total": window_figures(body, n_particles),
        "windows": windows,
    }


def run_once(
    cfg: grancd.Config, out: pathlib.Path, args: argparse.Namespace, save: bool
) -> dict[str, Any]:
    sim = grancd.Simulation(cfg, out)
    load_before = os.getloadavg()
    cpu0 = _cpu_s()
    t0 = time.perf_counter()
    rec = Recorder(
        cfg,
        out,
        args.save_state_at if save else [],
        args.save_state_above_jam if save else [],
        args.jam_threshold,
        args.stop_after_states and save,
        t0,
    )
    has_callback = "on_output" in inspect.signature(sim.run).parameters

    def hook(system: Any, state: Any) -> None:
        rec(system, state)

    status = "finished"
    if has_callback:
        runner = lambda: sim.run(on_output=hook)  # noqa: E731
    else:  # older grancd: the same driver, observed through its output writer
        original = sim._write_output

        def write_output(system: Any, state: Any, *a: Any, **kw: Any) -> Any:
            result = original(system, state, *a, **kw)
            hook(system, state)
            return result

        sim._write_output = write_output  # type: ignore[method-assign]
        runner = sim.run
    # A run stopped by SIGINT/SIGTERM keeps its checkpoint; the bench still reports the
    # outputs it saw, so that a long run (the paper preset) can be measured part-way.
    interrupted = getattr(grancd.simulation, "Interrupted", KeyboardInterrupt)
    try:
        runner()
    except _StopBench:
        status = "stopped after the last state"
    except interrupted as err:
        status = f"interrupted ({err})"
    wall = time.perf_counter() - t0
    cpu = _cpu_s() - cpu0
    n = cfg.packing.n if cfg.packing.n is not None else len(cfg.packing.particles or ())
    figures = analyse(rec, n, args.jam_threshold)
    return {
        "out": str(out),
        "status": status,
        "hook": "on_output" if has_callback else "_write_output (no on_output in this grancd)",
        "wall_s": wall,
        # process CPU time (all threads): less sensitive than wall time to a shared machine
        "cpu_s": cpu,
        # 1-minute load average before and after: other work on the machine
        "loadavg_1min": [load_before[0], os.getloadavg()[0]],
        "bench_overhead_s": rec.overhead,
        "outputs": len(rec.rows),
        "phi_final": rec.rows[-1]["phi"] if rec.rows else None,
        "steps": int(rec.rows[-1]["steps"]) if rec.rows else 0,
        "rejected_steps": int(rec.rows[-1]["rejections"]) if rec.rows else 0,
        **figures,
        "saved_states": rec.saved,
        "per_output": [{k: v for k, v in r.items() if k != "delta"} for r in rec.rows]
        if args.per_output
        else None,
    }


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _read_packing(out: pathlib.Path) -> grancd.Packing:
    """The packing the driver wrote before its first output. An explicit-particles packing has
    d_min = d_max = None, which np.savez stores as object arrays: hence allow_pickle (the file
    is the driver's own)."""
    with np.load(out / "packing.npz", allow_pickle=True) as f:
        a = {k: f[k] for k in f.files}

    def opt(x: Any) -> float | None:
        v = x.item()
        return None if v is None else float(v)

    return grancd.Packing(
        centers=a["centers"],
        radii=a["radii"],
        box=(float(a["box"][0]), float(a["box"][1])),
        seed=int(a["seed"]),
        d_min=opt(a["d_min"]),
        d_max=opt(a["d_max"]),
    )


def _fmt(x: Any, spec: str = ".3g") -> str:
    return "-" if x is None else format(x, spec)


def print_summary(res: dict[str, Any], info: dict[str, Any]) -> None:
    print(f"run {res['out']}: {res['status']} ({res['hook']})")
    print(
        f"  wall {res['wall_s']:.1f} s, cpu {res['cpu_s']:.1f} s, load avg "
        f"{res['loadavg_1min'][0]:.1f}/{res['loadavg_1min'][1]:.1f} (setup "
        f"{_fmt(res['setup_s'], '.1f')} s, bench overhead "
        f"{res['bench_overhead_s']:.2f} s), {res['outputs']} outputs, {res['steps']} steps, "
        f"{res['rejected_steps']} rejected, phi_final {_fmt(res['phi_final'], '.4f')}"
    )
    if "nominal_dt_intervals" in info:
        print(f"  nominal dt intervals over the wall travel: {info['nominal_dt_intervals']:.1f}")
    print(
        f"  phi_J = {_fmt(res['phi_j'], '.4f')} (threshold {res['jam_threshold']:g} on "
        "min(top, bottom) sigma_yy/E*)"
    )
    head = (
        f"  {'window':<9}{'phi':>15}{'outs':>6}{'wall s':>9}{'steps':>7}{'rej':>5}{'refact':>8}"
        f"{'newton':>8}{'sweeps':>9}{'ms/step':>9}  stage split (% of native time)"
    )
    print(head)
    for name in ("before", "jamming", "beyond", "total"):
        w = res["windows"].get(name) if name != "total" else res["total"]
        if not w or not w.get("outputs"):
            print(f"  {name:<9} (none)")
            continue
        split = " ".join(
            f"{s[:5]}={100 * f:.0f}" for s, f in w["stage_fraction"].items() if f is not None
        )
        print(
            f"  {name:<9}{w['phi_range'][0]:>7.4f}-{w['phi_range'][1]:<7.4f}{w['outputs']:>6}"
            f"{w['wall_s']:>9.1f}{w['steps']:>7}{w['rejected_steps']:>5}"
            f"{w['refactorisations']:>8}{_fmt(w['newton_iterations_per_step'], '.2f'):>8}"
            f"{_fmt(w['nlgs_sweeps_per_step'], '.1f'):>9}{_fmt(w['step_ms'], '.1f'):>9}  {split}"
        )
    for name in ("before", "jamming", "beyond"):
        w = res["windows"].get(name)
        if w and w.get("rejections_by_cause"):
            causes = ", ".join(f"{k} {n}" for k, n in w["rejections_by_cause"].items())
            print(f"  rejected in {name}: {causes}")
    for s in res["saved_states"]:
        print(f"  state {s['path']} phi {s['phi']:.4f} step {s['step']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--preset", default="paper", help="preset to start from (default paper)")
    src.add_argument("--config", help="configuration TOML file instead of a preset")
    ap.add_argument("--packing-json", help="a packing file (JSON: box, particles, setup)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="dotted config override, e.g. --set packing.n=100 (repeatable)",
    )
    ap.add_argument("--stop-phi", type=float, help="stop at this packing fraction")
    ap.add_argument("--threads", type=int, help="output.threads (default: the config's)")
    vector_width.add_argument(ap)
    ap.add_argument("--out", help="run directory (default: a new one under the system tmp)")
    ap.add_argument("--save-state-at", type=float, nargs="+", default=[], metavar="PHI")
    ap.add_argument(
        "--save-state-above-jam",
        type=float,
        nargs="+",
        default=[],
        metavar="DPHI",
        help="save when phi first passes phi_J + DPHI (phi_J read online)",
    )
    ap.add_argument(
        "--stop-after-states",
        action="store_true",
        help="end the run once every requested state is saved",
    )
    ap.add_argument("--jam-threshold", type=float, default=1e-4)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--per-output", action="store_true", help="keep per-output rows in the JSON")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()
    width = vector_width.apply(args)

    cfg, info = build_config(args)
    if args.out:
        base = pathlib.Path(args.out)
    else:
        base = pathlib.Path(tempfile.mkdtemp(prefix="compaction-"))
    runs = []
    for k in range(args.repeat):
        out = base if args.repeat == 1 else base / f"run{k}"
        res = run_once(cfg, out, args, save=(k == 0))
        print_summary(res, info)
        runs.append(res)
    walls = [r["wall_s"] for r in runs]
    figures = {
        "grancd_version": grancd.__version__,
        "config_hash": cfg.hash(),
        "vector_width": width,
        "n_particles": cfg.packing.n or len(cfg.packing.particles or ()),
        **info,
        "wall_s_median": statistics.median(walls),
        "wall_s_all": walls,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "runs": runs,
    }
    if args.repeat > 1:
        print(
            f"wall time median over {args.repeat} runs: {figures['wall_s_median']:.1f} s "
            f"(all: {', '.join(f'{w:.1f}' for w in walls)})"
        )
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
