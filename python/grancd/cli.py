"""Command line: ``grancd run``, ``resume``, ``check``, ``status``, ``plot``, ``sweep``,
``reproduce``, ``demo``. Exit codes: 0 done, 2 an error (bad input or a failed run; the message
on standard error, no traceback), 130 interrupted (resumable), 1 a sweep or reproduce with failed
or interrupted points (the report of the others is still written)."""

from __future__ import annotations

import argparse
import csv
import json
import pathlib
import shlex
import sys
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ._core import __version__
from .errors import GrancdError

if TYPE_CHECKING:
    from .config import Config


def demo(out: pathlib.Path, n_boundary: int = 64, nu: float = 0.34, strain: float = 0.05) -> dict:
    """Squeeze one meshed neo-Hookean disk between rigid frictionless plates to Δ/D = ``strain``
    (θ = 1, quasi-static) and write: ``hertz.csv`` (Δ/D, plate loads, Hertz), VTU frames with
    ``frames.pvd``, ``hertz.png`` and ``summary.json``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import write_frame, write_pvd
    from .material import NeoHookean
    from .plates import hertz_load, squeeze_between_plates
    from .provenance import provenance

    out.mkdir(parents=True, exist_ok=True)
    (out / "frames").mkdir(exist_ok=True)
    radius = 0.00625
    mat = NeoHookean(E=0.45e6, nu=nu)
    rows, frames = [], []
    t0 = time.perf_counter()
    for system, dd, load in squeeze_between_plates(mat, radius, n_boundary, strain):
        rows.append((dd, load[0], load[1], hertz_load(dd) if dd > 0 else 0.0))
        if system.step % 5 == 0 or dd >= strain:
            name = f"frames/frame_{len(frames):04d}.vtu"
            write_frame(out / name, system)
            frames.append((system.time, name))
    write_pvd(out / "frames.pvd", frames)
    data = np.array(rows)
    np.savetxt(
        out / "hertz.csv",
        data,
        delimiter=",",
        header="delta_over_d,load_bottom_over_EstarR,load_top_over_EstarR,hertz_over_EstarR",
        comments="",
    )
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(data[:, 0], data[:, 1], "o", ms=3, label=f"grancd, n_b = {n_boundary}, ν = {nu}")
    ax.plot(data[:, 0], data[:, 3], "-", label="2D Hertz (Johnson)")
    ax.set_xlabel("Δ/D")
    ax.set_ylabel("P / (E* R)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "hertz.png", dpi=120)
    plt.close(fig)
    at = [0.01, 0.02]
    measured = np.interp(at, data[:, 0], data[:, 1])
    summary = {
        **provenance(),
        "n_boundary": n_boundary,
        "nu": nu,
        "steps": system.step,
        "wall_time_s": time.perf_counter() - t0,
        "relative_error_vs_hertz": {
            str(a): float(m / hertz_load(a) - 1) for a, m in zip(at, measured, strict=True)
        },
        "max_penetration_m": system.totals()["max_penetration"],
        "frames": len(frames),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def check(cfg: Config) -> str:
    """What ``grancd check`` prints for a valid configuration: the values derived from it as
    comments, then the resolved configuration (preset expanded, every default explicit) as
    TOML that ``grancd run`` accepts. Runs nothing: no packing is generated."""
    width, height = cfg.resolved_box()
    n = cfg.packing.n if cfg.packing.particles is None else len(cfg.packing.particles)
    assert n is not None
    where = "derived from the diameters" if cfg.box_is_derived else "[box]"
    lines = [
        "# valid: the resolved configuration (preset expanded, every default explicit)",
        f"# box {width:.6g} x {height:.6g} m ({where})",
        f"# {n} disks of {cfg.mesh.nodes_per_disk} mesh nodes, {n * cfg.mesh.nodes_per_disk} "
        "nodes in all",
        f"# initial packing fraction of the meshed disks {cfg.initial_phi():.6f}",
        f"# an output every {cfg.steps_per_output()} time steps of {cfg.solver.dt:g} s",
        f"# config hash {cfg.hash()}",
    ]
    return "\n".join(lines) + "\n" + cfg.resolved().dumps()


def main(argv: list[str] | None = None) -> int:
    from .config import PRESETS

    parser = argparse.ArgumentParser(
        prog="grancd",
        description="Soft granular materials: FEM + nonsmooth contact dynamics.",
    )
    parser.add_argument("--version", action="version", version=f"grancd {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="run a compaction from a TOML file or a preset")
    p_run.add_argument("config", nargs="?", type=pathlib.Path, help="configuration (TOML)")
    p_run.add_argument("--preset", help=f"built-in configuration: {', '.join(PRESETS)}")
    p_run.add_argument("--out", type=pathlib.Path, required=True, help="run directory")
    p_run.add_argument("--no-plot", action="store_true", help="do not write figures at the end")
    p_run.add_argument("--quiet", action="store_true", help="no progress bar")
    p_resume = sub.add_parser("resume", help="continue an interrupted run from its checkpoint")
    p_resume.add_argument("dir", type=pathlib.Path)
    p_resume.add_argument("--no-plot", action="store_true", help="do not write figures at the end")
    p_resume.add_argument("--quiet", action="store_true")
    p_check = sub.add_parser(
        "check", help="validate a configuration and print it resolved; runs nothing"
    )
    p_check.add_argument("config", type=pathlib.Path, help="configuration (TOML)")
    p_status = sub.add_parser(
        "status",
        help="how far runs have gone and their pace, from their status and log (safe while "
        "they run); a sweep or reproduce directory lists each of its points",
    )
    p_status.add_argument("dir", type=pathlib.Path, nargs="+")
    p_plot = sub.add_parser("plot", help="write the figures of a run into DIR/figures")
    p_plot.add_argument("dir", type=pathlib.Path)
    p_plot.add_argument(
        "--network-phi",
        type=float,
        nargs="+",
        metavar="PHI",
        help="packing fractions of the force-network figures besides the latest state's "
        "(default: the jamming point + 0.05)",
    )
    p_demo = sub.add_parser(
        "demo", help="squeeze a meshed disk between plates and compare with 2D Hertz"
    )
    p_demo.add_argument("--out", type=pathlib.Path, required=True, help="output directory")
    p_demo.add_argument("--n-boundary", type=int, default=64)
    p_demo.add_argument("--nu", type=float, default=0.34)
    p_sweep = sub.add_parser(
        "sweep", help="run a grid of configurations on a local process pool or a Dask cluster"
    )
    p_sweep.add_argument("sweep", type=pathlib.Path, help="sweep file (TOML)")
    p_sweep.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="address of a Dask scheduler (default: a local process pool)",
    )
    p_sweep.add_argument(
        "--workers", type=int, help="processes of the local pool (default: one per core)"
    )
    p_sweep.add_argument("--quiet", action="store_true", help="no line per point")
    p_rep = sub.add_parser(
        "reproduce", help="the reference study: its grid, figures (Figs. 2-7) and report.md"
    )
    p_rep.add_argument(
        "--scale",
        default="smoke",
        help="smoke, quick, medium, medium-anj (medium's nu = 0.495, mu_f = 0 points with the "
        "averaged-J element), paper, or paper-claims, paper-claims-anj, paper-claims-damped and "
        "paper-claims-anj-damped (the six paper-size points the claims compare, their "
        "averaged-J twins at nu = 0.495, their frictionless points with theta = 0.55, and the "
        "averaged-J twin of the nu = 0.495 one of those)",
    )
    p_rep.add_argument(
        "--out", type=pathlib.Path, default=None, help="default runs/reproduce-SCALE"
    )
    p_rep.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a Dask scheduler")
    p_rep.add_argument("--workers", type=int, help="processes of the local pool")
    p_rep.add_argument("--quiet", action="store_true")
    p_rep.add_argument(
        "--export",
        type=pathlib.Path,
        metavar="DEST",
        help="also copy the report, figures, tidy data and each point's series into DEST, "
        "with PROVENANCE.md (command, version, commit, time per point): the part to commit",
    )
    p_rep.add_argument(
        "--checkpoints",
        type=pathlib.Path,
        metavar="DEST",
        help="at the end, also when the command is stopped or nothing has finished, copy the "
        "points of OUT stopped part-way into DEST with their last checkpoints (e.g. "
        "checkpoints/SCALE; DEST then holds exactly those), so that --resume-from RESULTS "
        "DEST continues them on another machine",
    )
    p_rep.add_argument(
        "--resume-from",
        type=pathlib.Path,
        nargs="+",
        metavar="RESULTS",
        help="first copy the points of one or more exports RESULTS into OUT: finished ones are "
        "not run again, part-way ones go on from their checkpoints (a grid continues from "
        "committed results on another machine; e.g. results/SCALE checkpoints/SCALE)",
    )
    p_rep.add_argument(
        "--points",
        nargs="+",
        metavar="LABEL",
        help="run only these points (e.g. nu0.34_mu0.8_seed1); with --workers 1 one after the "
        "other in this order, each on every core. The report is that of every point finished "
        "so far",
    )
    p_rep.add_argument(
        "--report-only",
        action="store_true",
        help="run nothing: write the report and figures of the points OUT has finished, and "
        "list the others (a first look at a grid still running)",
    )
    args = parser.parse_args(argv)
    from .config import Config
    from .plot import plot_run
    from .simulation import Interrupted, Simulation, resume

    try:
        if args.command == "run":
            if (args.config is None) == (args.preset is None):
                parser.error("give either a CONFIG file or --preset NAME")
            cfg = Config.from_toml(args.config) if args.config else Config.preset(args.preset)
            run = Simulation(cfg, args.out).run(progress=not args.quiet)
            print(_run_summary(run))
            if not args.no_plot:
                for f in plot_run(args.out):
                    print(f"wrote {f}")
        elif args.command == "resume":
            run = resume(args.dir, progress=not args.quiet)
            print(_run_summary(run))
            if not args.no_plot:
                for f in plot_run(args.dir):
                    print(f"wrote {f}")
        elif args.command == "check":
            print(check(Config.from_toml(args.config)), end="")
        elif args.command == "status":
            print(status_table(args.dir), end="")
        elif args.command == "plot":
            written = plot_run(
                args.dir, network_phi=args.network_phi, note=lambda text: print(f"note: {text}")
            )
            for f in written:
                print(f"wrote {f}")
        elif args.command == "demo":
            summary = demo(args.out, n_boundary=args.n_boundary, nu=args.nu)
            errs = ", ".join(
                f"Δ/D={k}: {v:+.2%}" for k, v in summary["relative_error_vs_hertz"].items()
            )
            print(f"wrote {args.out} ({summary['steps']} steps); force vs Hertz: {errs}")
        elif args.command == "sweep":
            from .sweep import SweepSpec, describe, run_sweep

            spec = SweepSpec.from_toml(args.sweep)
            results = run_sweep(
                spec, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet
            )
            print(describe(results, spec.out))
            if any(r.status in ("failed", "interrupted") for r in results):
                return 1
        elif args.command == "reproduce":
            from .reproduce import reproduce

            if args.export is not None and args.report_only:
                parser.error("--export copies what a run made; --report-only runs nothing")
            if args.report_only and (args.points, args.workers, args.scheduler) != (None,) * 3:
                parser.error("--points, --workers and --scheduler run points; --report-only none")
            out = args.out or pathlib.Path(f"runs/reproduce-{args.scale}")
            report = reproduce(
                args.scale,
                out,
                scheduler=args.scheduler,
                workers=args.workers,
                progress=not args.quiet,
                resume_from=args.resume_from,
                run=not args.report_only,
                points=args.points,
                checkpoints=args.checkpoints,
            )
            _say_checkpoints(args)
            print(f"wrote {report} and the figures in {report.parent / 'figures'}")
            if args.export is not None:
                from .reproduce import export_results

                command = shlex.join(["grancd", *(sys.argv[1:] if argv is None else argv)])
                print(f"exported to {export_results(out, args.export, command)}")
            if not args.report_only and _points_left_unfinished(out, args.points):
                return 1
    except Interrupted as err:
        _say_checkpoints(args)
        print(f"grancd: {err}", file=sys.stderr)
        return 130
    except GrancdError as err:
        print(f"grancd: error: {err}", file=sys.stderr)
        return 2
    return 0


def status_table(dirs: list[pathlib.Path]) -> str:
    """The table ``grancd status`` prints: one row per run directory of ``dirs``, or per point
    of a sweep or reproduce directory (``points/*/``, named by their values)."""
    from .simulation import progress_of

    runs: list[tuple[str, pathlib.Path]] = []
    for d in dirs:
        if (d / "status.json").exists():
            runs.append((str(d), d))
        elif (d / "points").is_dir():
            prefix = f"{d}: " if len(dirs) > 1 else ""
            for p in sorted((d / "points").glob("*/status.json")):
                runs.append((prefix + _point_name(p.parent), p.parent))
        else:
            raise GrancdError(
                f"invalid value for `dir`: {str(d)!r} is neither a run directory (status.json) "
                "nor a sweep or reproduce directory (points/) (allowed: one of those)"
            )
    if not runs:
        return "no runs\n"

    def cell(value: Any, fmt: str) -> str:
        return "—" if value is None else format(value, fmt)

    rows = [["run", "status", "outputs", "Φ", "ε", "done", "CPU h", "pace %/h", "hours left"]]
    for name, path in runs:
        s = progress_of(path)
        rows.append(
            [
                name,
                str(s["status"]),
                cell(s["outputs"], "d"),
                cell(s.get("phi"), ".4f"),
                cell(s.get("eps"), ".4f"),
                cell(None if s["done"] is None else 100 * s["done"], ".1f"),
                cell(s["cpu_hours"], ".2f"),
                cell(None if s["pace"] is None else 100 * s["pace"], ".2f"),
                cell(s["hours_left"], ".1f"),
            ]
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "".join(
        "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ).rstrip()
        + "\n"
        for r in rows
    )


def _point_name(path: pathlib.Path) -> str:
    """A point's label from its point.json (its directory name if it has none)."""
    from .reproduce import point_label

    try:
        return point_label(json.loads((path / "point.json").read_text())["values"])
    except (OSError, ValueError, KeyError):
        return path.name


def _say_checkpoints(args: argparse.Namespace) -> None:
    """Name the points a reproduce command with --checkpoints left part-way there."""
    dest = getattr(args, "checkpoints", None)
    if dest is not None:
        held = sorted(p.name for p in (dest / "points").glob("*"))
        print(f"points part-way in {dest}: {' '.join(held) or 'none'}")


def _points_left_unfinished(out: pathlib.Path, labels: list[str] | None) -> bool:
    """Whether a point this command ran (those of ``labels``, else the whole grid) failed or
    was stopped, as ``out/summary.csv`` records it (a partial report is still written)."""
    from .reproduce import point_label

    with open(out / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    return any(
        row["status"] in ("failed", "interrupted")
        for row in rows
        if labels is None or point_label(row) in labels
    )


def _run_summary(run) -> str:
    s = run.series
    e_star = run.config.material().E_star
    return (
        f"{run.status}: {len(run)} outputs in {run.path}; final phi = {s['phi'][-1]:.4f}, "
        f"strain = {s['strain'][-1]:.4f}, sigma_yy/E* = {s['sigma_yy_top'][-1] / e_star:.3e}, "
        f"Z = {s['z'][-1]:.2f}"
    )


if __name__ == "__main__":
    sys.exit(main())
