"""``grancd reproduce``: the reference study with one command (Vu, Nezamabadi & Mora).

Runs the paper's grid (ν ∈ {0.05, 0.34, 0.495} × μ_f ∈ {0, 0.2, 0.4, 0.8} × seeds) at a chosen
scale as a sweep, then draws the figures that mirror the paper's Figs. 2–7 with a tidy CSV behind
every curve, and writes ``report.md`` with Φ_J per (ν, μ_f) and one line per claim of the paper:
statistic, tolerance and its rule, negative controls and verdict (:func:`claim_verdicts`, the
rules in :data:`RULES`).

Scales (``--scale``):

- ``smoke``: the ``smoke`` preset, ν ∈ {0.05, 0.495} × μ_f ∈ {0, 0.8}, one seed, to Φ = 0.80 —
  a minute; a test of the pipeline, not physics (16 disks).
- ``quick``: the ``quick`` preset (50 disks), the full ν × μ_f grid, one seed, to Φ = 0.90.
- ``medium``: 150 disks, n_boundary 32, the full grid × 3 seeds, to Φ = 0.95. Measured (CPU
  seconds of one core, seed means, ``bench/cost_table.py``): 290–490 s a point with friction,
  1 100–1 940 s without (ν 0.495, 0.34, 0.05: frictionless steps are cut where boundary nodes
  slide over the concave kinks of compressed neighbours, and ν = 0.05 needs ε ≈ 0.4). The 36
  points are 6.5 core-hours, about 3.3 h on 2 cores; `grancd reproduce` continues a stopped
  grid, and ``--resume-from`` an exported one (``--checkpoints``, :func:`export_checkpoints`,
  keeps the points still running too).
- ``medium-anj``: medium's ν = 0.495, μ_f = 0 points with the averaged-nodal-J element (plain
  T3 locks at ν = 0.495), to compare with the medium master curve.
- ``paper``: the ``paper`` preset (400 disks, 64 boundary nodes), the full grid × 3 seeds, to
  Φ = 0.97 (hours per point; use ``--scheduler`` on a cluster).
- ``paper-claims``: the six paper-size points the claims compare (ν ∈ {0.05, 0.34, 0.495} ×
  μ_f ∈ {0, 0.8}, seed 1); measured: ν 0.34, μ_f 0.8 took 2.8 core-hours. ``paper-claims-anj``:
  the averaged-nodal-J twins of its ν = 0.495 points. ``paper-claims-damped``: its three
  frictionless points with θ = 0.55, which damps the mesh-scale vibrations θ = ½ leaves ringing;
  ``paper-claims-anj-damped``: the averaged-nodal-J twin of its ν = 0.495 point.

The smaller scales cannot reach the paper's Φ targets (pdf at Φ = 0.86, map at Φ = 0.91), so each
scale has its own targets; the report states the ones used.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import pathlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import analysis, digest
from .config import Config
from .errors import ConfigError, GrancdError
from .simulation import QUASI_STATIC_KINETIC_RATIO, QUASI_STATIC_WALL_MISMATCH, Run, load
from .sweep import _failed_while_stepping, _read_record, _read_status

#: (ν, μ_f) → seed → a value or a curve: the same seed is the same packing at every (ν, μ_f).
BySeed = dict[tuple[float, float], dict[int, Any]]
#: ν → seed → curve (x, y), at μ_f = min.
Family = dict[float, dict[int, tuple[np.ndarray, np.ndarray]]]
#: (ν, μ_f, seed, Φ − Φ_J from which) → how quasi-static the run was from there on.
QuasiStaticBy = dict[tuple[float, float, int, float], analysis.QuasiStatic]

#: Tolerances with a single seed, where there is no scatter to calibrate from (declared; such
#: verdicts say "uncalibrated (1 seed)"): the spread of log10 ⟨σ_yy⟩/E*, the relative spread
#: of Z, and |Δε_J| between two ν.
STRESS_DEFAULT_TOLERANCE = 0.15
Z_DEFAULT_TOLERANCE = 0.15
EPS_J_DEFAULT_TOLERANCE = 0.005


@dataclass(frozen=True)
class _Measures:
    """What the report is written from, gathered while drawing the figures."""

    #: Φ_J read on the mobile wall (the default reading), and on min(top, bottom).
    phi_j: dict[tuple[float, float], list[float]]
    #: (ν, μ_f) → seed → ε_J, and the median strain between outputs (ε_J's resolution).
    phi_j_min: dict[tuple[float, float], list[float]]
    #: Φ from which the contact network has a backbone for good (analysis.backbone_point).
    phi_backbone: dict[tuple[float, float], list[float]]
    eps_j: BySeed
    strain_step: float
    #: The jammed branch at μ_f = min against the collapse variable and against the control.
    z_curves: Family
    z_control: Family
    stress_curves: Family
    stress_control: Family
    #: (ν, μ_f) → seed → (Φ, C_v) and → Φ_J + 0.01, where the decrease is tested from.
    cv_curves: BySeed
    cv_beyond: BySeed
    #: (ν, μ_f) → seed → ⟨u_na⟩/vδt series, and the strain it covers.
    u_na: BySeed
    u_na_strain: BySeed
    map_note: str
    #: The report's jamming threshold and how it was chosen.
    threshold: float
    threshold_rule: str
    #: Runs an analysis could not use, and why (each a line of the report).
    left_out: list[str] = field(default_factory=list)
    #: How quasi-static each run was past jamming (analysis.quasi_static).
    quasi_static: QuasiStaticBy = field(default_factory=dict)


#: Single-seed tolerances calibrated on a scale with several seeds: scale → claim → the
#: ``one_seed_tolerance`` of its report's calibration table (``data/calibration.csv``), for the
#: scales whose :attr:`Scale.borrow` names it. The event counts are not borrowed: they grow
#: with the number of particles and the length of the run, so another size's scatter does not
#: apply.
#:
#: ``medium`` is the 150-disk grid of ``results/medium`` (tests/test_results.py checks these
#: numbers against its table). Seed-to-seed scatter shrinks as the packing grows, so at 400
#: disks these tolerances are wider than that size's own would be. For the collapses and ε_J a
#: "does not hold" stays strong and a "holds" is the weaker statement; for C_v (which must fall
#: below the negative tolerance to hold) the borrowed value is the stricter one. The report
#: says where each came from.
BORROWED_CALIBRATIONS: dict[str, dict[str, float]] = {
    "medium": {
        "σ_yy/E* against Φ collapses over ν at μ_f = 0.0": 0.1359,
        "Z is a function of Φ − Φ_J alone at μ_f = 0.0": 0.07145,
        "ε_J independent of ν at μ_f = 0.0": 0.006542,
        "ε_J independent of ν at μ_f = 0.2": 0.01324,
        "ε_J independent of ν at μ_f = 0.4": 0.004232,
        "ε_J independent of ν at μ_f = 0.8": 0.004268,
        "C_v decreases beyond Φ_J + 0.01": -0.2096,
    },
}
#: How a borrowed tolerance names where it comes from, per scale.
BORROWED_SOURCES: dict[str, str] = {
    "medium": "the medium scale's 3 seeds at 150 disks",
}


@dataclass(frozen=True)
class Scale:
    preset: str
    overrides: dict[str, Any]
    nu: tuple[float, ...]
    friction: tuple[float, ...]
    seeds: tuple[int, ...]
    #: Φ of the stress pdf (paper: 0.86) and of the non-affine map (paper: 0.91).
    phi_pdf: float
    phi_map: float
    #: The scale whose calibration gives this one-seed scale its tolerances
    #: (:data:`BORROWED_CALIBRATIONS`), or None for the declared defaults.
    borrow: str | None = None
    #: The jamming threshold s_J the report reads Φ_J, ε_J and Z(Φ − Φ_J) at: a number,
    #: ``"noise"`` (:data:`NOISE_FACTOR` × the largest loose-state plate stress of the scale's
    #: runs, :func:`grancd.analysis.loose_stress`), or None for the runs'
    #: ``analysis.jamming_threshold``. It is read from the runs afterwards, so choosing it
    #: re-runs nothing.
    jamming_threshold: float | str | None = None


NU = (0.05, 0.34, 0.495)
MU = (0.0, 0.2, 0.4, 0.8)
#: The ``"noise"`` jamming threshold is this many times the largest plate stress of the
#: scale's runs while Z < 1 (the paper reads Φ_J where the stress rises above its fluctuations).
NOISE_FACTOR = 3.0

#: The ``medium`` scale's settings, shared with its averaged-J twin.
MEDIUM_OVERRIDES: dict[str, Any] = {
    "packing.n": 150,
    "packing.phi0": 0.76,
    "mesh.n_boundary": 32,
    "loading.stop_phi": 0.95,
    "output.frames": False,
}


def _paper_size(
    overrides: dict[str, Any], nu: tuple[float, ...], friction: tuple[float, ...]
) -> Scale:
    """A one-seed scale of paper-size points (the paper preset without frames, plus
    ``overrides``), with its tolerances borrowed from the medium scale."""
    return Scale(
        "paper",
        {"output.frames": False, **overrides},
        nu,
        friction,
        (1,),
        0.86,
        0.91,
        jamming_threshold="noise",
        borrow="medium",
    )


SCALES: dict[str, Scale] = {
    "smoke": Scale("smoke", {"output.frames": False}, (0.05, 0.495), (0.0, 0.8), (1,), 0.78, 0.78),
    "quick": Scale("quick", {"output.frames": False}, NU, MU, (1,), 0.86, 0.88),
    "medium": Scale(
        "quick",
        MEDIUM_OVERRIDES,
        NU,
        MU,
        (1, 2, 3),
        0.86,
        0.91,
        jamming_threshold="noise",
    ),
    # The medium ν = 0.495, μ_f = 0 points with the anti-locking element: whether plain T3's
    # locking is what keeps ν = 0.495 off the others' master curve (an hour of one core).
    "medium-anj": Scale(
        "quick",
        {**MEDIUM_OVERRIDES, "material.element": "averaged_nodal_j"},
        (0.495,),
        (0.0,),
        (1, 2, 3),
        0.86,
        0.91,
        jamming_threshold="noise",
    ),
    "paper": Scale("paper", {}, NU, MU, (1, 2, 3), 0.86, 0.91, jamming_threshold="noise"),
    # The pairs the paper's claims compare, at its size (400 disks, Φ0 = 0.81 → 0.97), one
    # seed: hours per point on 2 cores, so `grancd reproduce` resumes them across sittings.
    "paper-claims": _paper_size({}, NU, (0.0, 0.8)),
    # Their nearly incompressible points with the anti-locking element (plain T3 locks at
    # ν = 0.495: docs/verification.md), to show what locking does to the master curve and Φ_J.
    "paper-claims-anj": _paper_size({"material.element": "averaged_nodal_j"}, (0.495,), (0.0, 0.8)),
    # The frictionless points with the slightly dissipative θ = 0.55: under θ = ½ their
    # vibrations ring undamped past jamming (docs/method.md#ringing); θ = 0.55 damps the
    # mesh-scale modes among them, what that does to the observables is what these measure.
    "paper-claims-damped": _paper_size({"solver.theta": 0.55}, NU, (0.0,)),
    # The averaged-J twin of its nearly incompressible point: what locking does at μ_f = 0,
    # read against the damped T3 points (the θ = ½ twin in paper-claims-anj rings, and costs
    # about ten times the CPU).
    "paper-claims-anj-damped": _paper_size(
        {"solver.theta": 0.55, "material.element": "averaged_nodal_j"}, (0.495,), (0.0,)
    ),
}


def sweep_spec(scale: str, out: pathlib.Path):
    """The sweep of one scale (a :class:`grancd.sweep.SweepSpec`)."""
    from .sweep import SweepSpec

    if scale not in SCALES:
        raise ConfigError(f"invalid value for `--scale`: {scale!r} (allowed: {', '.join(SCALES)})")
    sc = SCALES[scale]
    overrides = dict(sc.overrides)
    overrides["analysis.nonaffine_map_phi"] = [sc.phi_map]
    return SweepSpec(
        base=Config.preset(sc.preset),
        out=out,
        grid=(
            ("material.nu", sc.nu),
            ("contact.friction", sc.friction),
            ("packing.seed", sc.seeds),
        ),
        overrides=tuple(overrides.items()),
    )


#: Significant digits of the figures' curve tables: far beyond what a run's accuracy resolves,
#: and the exported results of a study stay small enough to commit. Tables that other numbers
#: are read back from exactly (jamming, calibration, quasi-static) keep every bit.
CURVE_DIGITS = 9


def _write_csv(
    path: pathlib.Path, header: list[str], rows: list[list[Any]], digits: int | None = None
) -> None:
    """Write a table; with ``digits``, each float with that many significant digits."""
    if digits is not None:
        rows = [[_significant(v, digits) for v in row] for row in rows]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def _significant(value: Any, digits: int) -> Any:
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.{digits}g}"
    return value


def _closest(values: tuple[float, ...], target: float) -> float:
    """The value closest to ``target``; of two as close, the smaller (whatever their order)."""
    return min(values, key=lambda v: (abs(v - target), v))


#: The colour of each ν in the figures: three hues told apart at a glance in thin lines.
NU_COLOURS = {0.05: "tab:red", 0.34: "tab:green", 0.495: "tab:blue"}

#: The paper draws its non-affine map (Fig. 7's inset) at ν = 0.34, μ_f = 0.2.
MAP_NU, MAP_FRICTION = 0.34, 0.2


def _run_label(run: Run) -> str:
    """The point label of a finished run (``nu0.34_mu0.8_seed1``)."""
    cfg = run.config
    return point_label(
        {
            "material.nu": cfg.material.nu,
            "contact.friction": cfg.contact.friction,
            "packing.seed": cfg.packing.seed,
        }
    )


def map_group(nus: tuple[float, ...], frictions: tuple[float, ...]) -> tuple[float, float]:
    """The (ν, μ_f) whose lowest seed the report draws the non-affine map of: the closest to
    the paper's."""
    return _closest(nus, MAP_NU), _closest(frictions, MAP_FRICTION)


def reproduce(
    scale: str = "smoke",
    out: str | os.PathLike[str] = "runs/reproduce",
    scheduler: Any = None,
    workers: int | None = None,
    progress: bool = False,
    resume_from: str | os.PathLike[str] | Sequence[str | os.PathLike[str]] | None = None,
    run: bool = True,
    points: Sequence[str] | None = None,
    checkpoints: str | os.PathLike[str] | None = None,
) -> pathlib.Path:
    """Run the grid of ``scale`` into ``out/`` (skipping finished points, and first restoring
    those an export ``resume_from`` holds, or several exports in turn: :func:`restore_points`),
    then write
    ``out/figures/*.png``, ``out/data/*.csv`` and ``out/report.md``; returns the report path.
    With ``run=False`` nothing runs: the report is that of the points ``out`` has finished, and
    says which are missing (a first look at a grid still running; its verdicts are those of
    the points there are). ``points`` (labels such as ``nu0.34_mu0.8_seed1``) runs only those,
    started in that order (with ``workers=1`` one after the other, each on every core: a grid
    worked through point by point on a small machine); the report is then that of every point
    ``out`` has finished, as with ``run=False``. ``checkpoints`` (a directory such as
    ``checkpoints/SCALE``): at the end, also when the grid is stopped or nothing has finished,
    :func:`export_checkpoints` copies the points stopped part-way there; a directory it would
    refuse is refused before anything runs."""
    from .sweep import check_pool

    out = pathlib.Path(out)
    spec = sweep_spec(scale, out)
    check_pool(workers, scheduler)
    if not run and (workers is not None or scheduler is not None):
        raise ConfigError(
            "invalid value for `workers`/`scheduler`: run=False (--report-only) runs nothing "
            "(allowed: None)"
        )
    only = None
    if points is not None and not run:
        raise ConfigError(
            "invalid value for `points`: a selection of points to run, but run=False runs "
            "none (allowed: None)"
        )
    if points is not None:
        index = {point_label(p.values): p.index for p in spec.points()}
        unknown = [label for label in points if label not in index]
        if unknown or not points or len(set(points)) != len(points):
            raise ConfigError(
                f"invalid value for `--points`: {' '.join(points)!r} (allowed: distinct "
                f"points of the {scale!r} scale: {', '.join(index)})"
            )
        only = [index[label] for label in points]
    sources = (
        []
        if resume_from is None
        else [resume_from]
        if isinstance(resume_from, (str, os.PathLike))
        else list(resume_from)
    )
    for source in sources:
        restore_points(scale, source, out)
    if checkpoints is not None:
        check_checkpoints(scale, out, pathlib.Path(checkpoints))
    try:
        return _run_and_report(scale, out, spec, scheduler, workers, progress, run, only)
    finally:
        if checkpoints is not None:
            export_checkpoints(scale, out, checkpoints)


def _run_and_report(
    scale: str,
    out: pathlib.Path,
    spec: Any,
    scheduler: Any,
    workers: int | None,
    progress: bool,
    run: bool,
    only: list[int] | None,
) -> pathlib.Path:
    """The body of :func:`reproduce` once its input is checked and exports restored."""
    from .sweep import run_sweep

    sc = SCALES[scale]
    runs: dict[tuple[float, float], list[Run]] = {}
    unfinished: list[Any] = []
    missing: list[str] = []
    if run:
        results = run_sweep(spec, scheduler, workers, progress, only=only)
        unfinished = [r for r in results if r.status not in ("finished", "skipped")]
    # a point stopped by a signal is not finished, not failed: it is listed with the points
    # not run, by its status.json, and its error (which names this machine's checkpoint path)
    # stays out of a report that gets committed
    failed = [r for r in unfinished if r.status == "failed"]
    # every finished point, whether it ran now or before (with ``only``, also those left alone)
    for point in spec.points():
        path = out / "points" / point.hash
        status = _read_status(path)
        if any(r.hash == point.hash for r in failed):
            continue  # reported as failed
        if status == "finished":
            key = (float(point.values["material.nu"]), float(point.values["contact.friction"]))
            runs.setdefault(key, []).append(load(path))
        else:
            missing.append(f"{point_label(point.values)} ({status or 'not started'})")
    if not runs and not run:
        raise ConfigError(
            f"invalid value for `out`: {str(out)!r} has no finished point of the {scale!r} "
            "scale to report on (allowed: a reproduce directory with at least one, for "
            "--report-only)"
        )
    if not runs:  # e.g. every point run was stopped: nothing to analyse
        states = ", ".join(
            f"{point_label(r.values)} {r.status}" + (f" ({r.error})" if r.error else "")
            for r in unfinished
        )
        advice = []
        if any(r.status == "interrupted" for r in unfinished):
            advice.append("run the same command again to continue the interrupted points")
        if failed:
            advice.append("the failed points say why in their error.txt and log.txt")
        raise GrancdError(
            f"no point of the {scale!r} scale in {str(out)!r} has finished, so there is no "
            f"report yet: {states or 'none ran'}" + "".join(f"; {a}" for a in advice)
        )
    return _figures_and_report(sc, scale, out, runs, failed, missing)


#: What an export keeps of each finished point: small, tidy, and enough to check the point
#: against the code (its series), to run it again (its resolved configuration) and to
#: analyse it without results.h5 (its digest, :mod:`grancd.digest`). Tables are gzipped.
POINT_FILES = ("series.csv", "config.toml", "status.json", "timing.json", "metrics.json")
GZIPPED = ("series.csv", digest.OBSERVABLES, digest.PARTICLE_STRESS)


def _config_header(path: pathlib.Path) -> dict[str, str]:
    """The ``# key = value`` metadata lines grancd writes at the top of a run's config.toml."""
    meta = {}
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        key, sep, value = line[1:].partition(" = ")
        if sep:
            meta[key.strip()] = value.strip()
    return meta


def _point_key(values: dict[str, Any]) -> tuple[float, float, int]:
    """(ν, μ_f, seed) of a point's grid values (or of its summary row)."""
    return (
        float(values["material.nu"]),
        float(values["contact.friction"]),
        int(values["packing.seed"]),
    )


def point_label(values: dict[str, Any]) -> str:
    """The directory name of a point in an export: ``nu0.34_mu0.2_seed1``."""
    nu, mu = float(values["material.nu"]), float(values["contact.friction"])
    return f"nu{nu:g}_mu{mu:g}_seed{int(values['packing.seed'])}"


def _gzip_copy(src: pathlib.Path, dest: pathlib.Path) -> None:
    """``dest`` = gzip of ``src``, byte-identical for the same content (no time stamp)."""
    import gzip

    with open(src, "rb") as f, open(dest, "wb") as raw:
        with gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as z:
            z.write(f.read())


#: What an export adds for a point stopped part-way, so that it goes on elsewhere: the packing,
#: the log, and its last checkpoint (``checkpoint.npz``, compressed, with the digest's state).
PART_WAY_FILES = ("packing.npz", "log.txt", "point.json")
PART_WAY_CHECKPOINT = "checkpoint.npz"


def _points_of(out: pathlib.Path) -> list[tuple[pathlib.Path, dict[str, Any]]]:
    found = []
    for src in sorted((out / "points").glob("*/point.json")):
        found.append((src.parent, json.loads(src.read_text())["values"]))
    return found


def _grid_of(
    out: pathlib.Path, values: list[dict[str, Any]]
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The ν and μ_f of the grid in ``out``: from its summary.csv, which lists every point of
    the grid whether it ran or not, else from the points ``values`` found there."""
    if (out / "summary.csv").exists():
        with open(out / "summary.csv") as f:
            values = list(csv.DictReader(f))
    return (
        tuple(sorted({float(v["material.nu"]) for v in values})),
        tuple(sorted({float(v["contact.friction"]) for v in values})),
    )


def _export_finished(src: pathlib.Path, target: pathlib.Path, with_map: bool) -> None:
    import shutil

    if not digest.has_digest(src):
        digest.write(src)
    for name in POINT_FILES:
        if (src / name).exists() and name not in GZIPPED:
            shutil.copy2(src / name, target / name)
    for name in GZIPPED:
        _gzip_copy(src / name, target / f"{name}.gz")
    if with_map and (src / digest.NON_AFFINE_MAP).exists():  # a run may have made none
        _export_map(src / digest.NON_AFFINE_MAP, target / digest.NON_AFFINE_MAP)


#: The fields of a stored non-affine map that an export keeps in single precision.
MAP_ARRAYS = ("_positions", "_values")


def _export_map(src: pathlib.Path, target: pathlib.Path) -> None:
    """Copy the non-affine maps ``src`` to ``target`` with the nodal positions and values in
    single precision: the map is only drawn (fig7's scatter plot, where 7 significant digits
    are far below a pixel), and at 400 disks it is 2 MB in double precision, a tenth of the
    size budget of an export."""
    with np.load(src) as f:
        arrays = {k: f[k].astype(np.float32) if k.endswith(MAP_ARRAYS) else f[k] for k in f.files}
    np.savez_compressed(target, **arrays)


def _export_part_way(src: pathlib.Path, target: pathlib.Path, record: dict[str, Any]) -> int:
    """Export the point ``src`` as of its last checkpoint; returns that checkpoint's output.
    The checkpoint is read first: the files a running point writes after it only run ahead,
    and are cut back to it here (a checkpoint older than the digest's state is completed from
    results.h5). ``record`` is the point's status.json. A point that failed keeps its status,
    its reason and its error.txt, so that the export says why it stopped and a resume starts
    from the checkpoint before the failure (where the same code fails again within minutes, and
    a mended one goes on)."""
    import shutil

    from .simulation import CHECKPOINT, _truncate_csv

    with np.load(src / CHECKPOINT) as f:
        arrays = {k: f[k] for k in f.files}
    progress = json.loads(bytes(arrays["progress"]).decode())
    outputs = int(progress["output"])
    failed = record.get("status") == "failed"
    names = (*POINT_FILES, *PART_WAY_FILES, digest.OBSERVABLES, digest.NON_AFFINE_MAP)
    for name in (*names, "error.txt") if failed else names:
        if (src / name).exists():
            shutil.copy2(src / name, target / name)
    _truncate_csv(target / "series.csv", progress["rows"])
    if all(k in arrays for k in digest.STATE_KEYS):
        state = {k: arrays[k] for k in digest.STATE_KEYS}
        digest.Recorder.resume(target, state, outputs)
    else:
        arrays.update(digest.Recorder.replay(src / "results.h5", target, outputs).state())
    np.savez_compressed(target / PART_WAY_CHECKPOINT, **arrays)
    status: dict[str, Any] = {"status": "interrupted", "reason": "exported part-way"}
    if failed:
        status = {
            "status": "failed",
            "reason": record.get("reason", ""),
            "error": record.get("error", ""),
            "steps": int(arrays["counters"][0]),
            "checkpoint_outputs": outputs,
        }
    status["outputs"] = outputs
    (target / "status.json").write_text(json.dumps(status, indent=2))
    (target / "metrics.json").unlink(missing_ok=True)
    for name in GZIPPED:
        _gzip_copy(target / name, target / f"{name}.gz")
        (target / name).unlink()
    return outputs


def export_points(
    out: str | os.PathLike[str],
    dest: str | os.PathLike[str],
    part_way: bool = False,
    finished: bool = True,
    hashes: set[str] | None = None,
) -> list[str]:
    """Copy every finished point of the reproduce directory ``out`` into ``dest/points/<label>/``
    (:data:`POINT_FILES`, the digest, tables gzipped; the non-affine map only for the point the
    report draws, the lowest finished seed of the grid's :func:`map_group`, and none while that has
    no finished seed: a map is megabytes at 400 disks), writing a point's digest first if it has
    none. With ``part_way``, a point stopped, still running or failed while stepping with a
    checkpoint is exported too, as of that checkpoint, with what it needs to go on
    (:data:`PART_WAY_FILES`, its checkpoint, its digest so far; status ``interrupted``, or
    ``failed`` with its reason and error.txt), so that :func:`restore_points` continues it on
    another machine; ``finished=False`` exports only those, and ``hashes`` only the points of those
    configuration hashes. Other points are left out; a point already exported is replaced. Safe to
    call while the grid runs. Returns the labels exported."""
    import shutil

    from .simulation import CHECKPOINT

    out, dest = pathlib.Path(out), pathlib.Path(dest)
    found = _points_of(out)
    record_of = {src: _read_record(src) for src, _ in found}
    status_of = {src: record_of[src].get("status") for src, _ in found}
    # the map fig7 draws: that of the lowest finished seed of the grid's map_group (ν, μ_f);
    # none if that point has not finished
    finished_points = {_point_key(v) for src, v in found if status_of[src] == "finished"}
    nus, frictions = _grid_of(out, [v for _, v in found])
    group = map_group(nus, frictions) if nus else None
    drawn = min((k for k in finished_points if k[:2] == group), default=None)
    labels = []
    for src, values in found:
        status = status_of[src]
        done = status == "finished"
        stopped = (src / CHECKPOINT).exists() and (
            status in ("running", "interrupted") or _failed_while_stepping(record_of[src])
        )
        if not (done and finished or stopped and part_way):
            continue
        if hashes is not None and src.name not in hashes:
            continue
        label = point_label(values)
        target = dest / "points" / label
        # built aside, then swapped in: an export that fails leaves the previous one whole
        staging = target.with_name(f".{label}.tmp")
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        try:
            if done:
                _export_finished(src, staging, _point_key(values) == drawn)
            else:
                _export_part_way(src, staging, record_of[src])
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        shutil.rmtree(target, ignore_errors=True)
        staging.rename(target)
        labels.append(label)
    return labels


def export_checkpoints(
    scale: str, out: str | os.PathLike[str], dest: str | os.PathLike[str]
) -> list[str]:
    """Copy the points of ``scale`` that the reproduce directory ``out`` holds stopped part-way (or
    still running, or failed while stepping), with today's configuration, into
    ``dest/points/<label>/``, as of their last checkpoints (:func:`export_points` with
    ``part_way``, and no finished point), so that another machine continues them
    (``--resume-from results/SCALE dest``). ``dest`` then holds exactly those: a point it held
    that ``out`` has since finished leaves it (an export of the results keeps it), and ``dest``
    is removed when no point is left. Refused before anything is copied when that
    would drop a point of ``dest`` of today's configuration that ``out`` has neither finished nor
    taken as far (restore it first: ``--resume-from dest``). Returns the labels exported."""
    import shutil

    out, dest = pathlib.Path(out), pathlib.Path(dest)
    today = set(check_checkpoints(scale, out, dest).values())
    labels = export_points(out, dest, part_way=True, finished=False, hashes=today)
    for stale in (dest / "points").glob("*"):
        if stale.name not in labels and not stale.name.startswith("."):
            shutil.rmtree(stale)
    if not labels:
        for empty in (dest / "points", dest):
            if empty.is_dir() and not any(empty.iterdir()):
                empty.rmdir()
    return labels


def check_checkpoints(scale: str, out: pathlib.Path, dest: pathlib.Path) -> dict[str, str]:
    """Refuse ``dest`` for :func:`export_checkpoints` from ``out``: a directory with a report or
    finished points (an export of results), or one holding a point of today's configuration
    that ``out`` has neither finished nor taken as far. Returns the grid: label → hash."""
    held = {p.parent.name: p.parent for p in sorted((dest / "points").glob("*/status.json"))}
    if (dest / "report.md").exists() or any(_read_status(p) == "finished" for p in held.values()):
        raise ConfigError(
            f"invalid value for `checkpoints`: {str(dest)!r} holds finished points or a report "
            "(allowed: a directory of points stopped part-way; results go to --export)"
        )
    grid = {point_label(p.values): p.hash for p in sweep_spec(scale, out).points()}
    lost = []
    for label, there in held.items():
        if label not in grid:
            continue
        here = out / "points" / grid[label]
        if _read_status(here) == "finished" or _progress(here) >= _progress(there):
            continue
        if _same_configuration(there, grid[label]):
            lost.append(f"{label} ({_progress(there)} outputs there, {_progress(here)} here)")
    if lost:
        raise ConfigError(
            f"invalid value for `checkpoints`: {str(dest)!r} holds points that {str(out)!r} "
            f"has not taken as far: {', '.join(lost)} (allowed: a directory that has every "
            f"point of it at least as far along; first restore them, e.g. --resume-from "
            f"{str(dest)!r})"
        )
    return grid


def _progress(path: pathlib.Path) -> int:
    """How far the point ``path`` has gone: its status's outputs (-1 if it has none)."""
    return int(_read_record(path).get("outputs", -1))


def restore_points(scale: str, results: str | os.PathLike[str], out: str | os.PathLike[str]) -> int:
    """Copy the points of an export ``results`` (:func:`export_points`) back into the
    reproduce directory ``out`` of ``scale``: :func:`reproduce` skips the finished ones and
    analyses them from their digests, and resumes those exported part-way from their
    checkpoints (without results.h5: their digests carry them), so a grid continues from
    committed results on a new machine. A point ``out`` has finished, or taken further, is
    kept. Returns the number of points restored. An export that holds no point of ``scale``,
    or one of another configuration (another scale's point of the same label, or one made
    before the scale changed), is refused before anything is copied."""
    import gzip
    import shutil

    from .simulation import CHECKPOINT

    results, out = pathlib.Path(results), pathlib.Path(out)
    points = sweep_spec(scale, out).points()
    held = [p for p in points if (results / "points" / point_label(p.values)).is_dir()]
    if not held:
        raise ConfigError(
            f"invalid value for `resume_from`: {str(results)!r} holds no point of the "
            f"{scale!r} scale (allowed: an export of it, with points/<label>/ directories)"
        )
    for point in held:
        src = results / "points" / point_label(point.values)
        try:
            found = Config.from_toml(src / "config.toml").hash()
        except GrancdError as err:
            raise ConfigError(
                f"invalid value for `resume_from`: {str(src)!r} has no readable config.toml "
                f"({err}) (allowed: an export of the {scale!r} scale)"
            ) from err
        if found != point.hash:
            raise ConfigError(
                f"invalid value for `resume_from`: {str(src)!r} was run with another "
                f"configuration (hash {found}; the {scale!r} scale's {point_label(point.values)} "
                f"is {point.hash}) (allowed: an export of the {scale!r} scale as it is today)"
            )
    restored = 0
    for point in held:
        src = results / "points" / point_label(point.values)
        target = out / "points" / point.hash
        status = _read_status(src)
        part_way = status in ("interrupted", "failed") and (src / PART_WAY_CHECKPOINT).exists()
        if status != "finished" and not part_way:
            continue
        if _read_status(target) == "finished":
            continue
        if part_way and (target / CHECKPOINT).exists() and _progress(target) >= _progress(src):
            continue
        shutil.rmtree(target, ignore_errors=True)
        target.mkdir(parents=True)
        for f in src.iterdir():
            if f.suffix == ".gz":
                with gzip.open(f, "rb") as z:
                    (target / f.stem).write_bytes(z.read())
            elif f.name == PART_WAY_CHECKPOINT:
                (target / CHECKPOINT).parent.mkdir()
                shutil.copy2(f, target / CHECKPOINT)
            else:
                shutil.copy2(f, target / f.name)
        restored += 1
    return restored


def _jamming_by_point(path: pathlib.Path) -> dict[tuple[float, float, int], float]:
    """(ν, μ_f, seed) → the report's Φ_J, from its ``data/jamming.csv``."""
    with open(path, newline="", encoding="utf-8") as f:
        return {
            (float(r["nu"]), float(r["friction"]), int(r["seed"])): float(r["phi_j"])
            for r in csv.DictReader(f)
        }


def _finished_points_an_export_would_drop(out: pathlib.Path, dest: pathlib.Path) -> list[str]:
    """Labels of the finished points of the export ``dest`` that are points of the grid in
    ``out`` with the same configuration (not stale) but not finished in ``out``."""
    with open(out / "summary.csv") as f:
        grid = {point_label(row): row["hash"] for row in csv.DictReader(f)}
    lost = []
    for path in sorted((dest / "points").glob("*/status.json")):
        label, src = path.parent.name, path.parent
        if label not in grid or _read_status(src) != "finished":
            continue
        if _read_status(out / "points" / grid[label]) == "finished":
            continue
        if _same_configuration(src, grid[label]):
            lost.append(label)
    return lost


def _same_configuration(src: pathlib.Path, point_hash: str) -> bool:
    """Whether the exported point ``src`` was run with the configuration of hash
    ``point_hash`` (an unreadable one is not a point worth keeping)."""
    try:
        return Config.from_toml(src / "config.toml").hash() == point_hash
    except GrancdError:
        return False


def export_results(
    out: str | os.PathLike[str], dest: str | os.PathLike[str], command: str
) -> pathlib.Path:
    """Copy into ``dest`` what the reproduce directory ``out`` holds that is small enough to
    commit: ``report.md``, ``figures/*.png``, ``data/*.csv``, ``summary.csv``, and per point
    :func:`export_points` (no frames, no HDF5, no checkpoint); write ``dest/PROVENANCE.md``:
    ``command``, the version and source commit each point was run with (from its config.toml),
    and its wall and CPU time. ``dest``'s figures, data and points are replaced, and a partial
    report there (``partial/``, from ``--report-only``) is removed, so a re-export leaves nothing
    stale. An export that would drop a finished point of ``dest`` that is still one of the
    grid's (same configuration) but that ``out`` has not finished is refused before anything is
    copied: restore ``dest`` into ``out`` first (``--resume-from``). Returns ``dest``."""
    import datetime
    import shutil

    from .provenance import provenance

    out, dest = pathlib.Path(out), pathlib.Path(dest)
    if not all(
        (out / name).exists() for name in ("report.md", "summary.csv", f"data/{JAMMING_CSV}")
    ):
        raise ConfigError(
            f"invalid value for `out`: {str(out)!r} holds no report (allowed: a directory "
            "written by grancd reproduce)"
        )
    lost = _finished_points_an_export_would_drop(out, dest)
    if lost:
        raise ConfigError(
            f"invalid value for `dest`: {str(dest)!r} holds finished points that "
            f"{str(out)!r} has not finished: {', '.join(lost)} (allowed: an export of every "
            f"finished point; first restore them, e.g. --resume-from {str(dest)!r})"
        )
    dest.mkdir(parents=True, exist_ok=True)
    for sub in ("figures", "data", "points", "partial"):
        shutil.rmtree(dest / sub, ignore_errors=True)
    shutil.copytree(out / "figures", dest / "figures")
    shutil.copytree(out / "data", dest / "data")
    for name in ("report.md", "summary.csv"):
        shutil.copy2(out / name, dest / name)
    export_points(out, dest)
    with open(out / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    jamming = _jamming_by_point(out / "data" / JAMMING_CSV)
    table, totals = [], {"wall": 0.0, "cpu": 0.0}
    versions, commits = set(), set()
    for row in rows:
        src = out / "points" / row["hash"]
        label = point_label(row)
        meta = _config_header(src / "config.toml") if (src / "config.toml").exists() else {}
        version = meta.get("grancd_version", "?")
        commit = meta.get("source_commit", "not recorded")
        if meta:  # a point never started has made nothing
            versions.add(version)
            commits.add(commit)
        status = _read_record(src)
        if (src / "timing.json").exists():
            timing = json.loads((src / "timing.json").read_text())
            wall, cpu, sessions = timing["wall_seconds"], timing["cpu_seconds"], timing["sessions"]
        elif (src / "metrics.json").exists():  # runs that predate timing.json
            wall = json.loads((src / "metrics.json").read_text())["wall_time"]
            cpu, sessions = float("nan"), "?"
        else:
            wall, cpu, sessions = float("nan"), float("nan"), "?"
        totals["wall"] += wall if np.isfinite(wall) else 0.0
        totals["cpu"] += cpu if np.isfinite(cpu) else 0.0
        phi_j = jamming.get(_point_key(row), float("nan"))
        table.append(
            f"| {label} | {status.get('status', row['status'])} | "
            f"{'' if np.isnan(phi_j) else f'{phi_j:.4f}'} | "
            f"{row['phi_final']} | "
            f"{status.get('outputs', '?')} | {status.get('steps', '?')} | {wall:.0f} | "
            f"{cpu:.0f} | {sessions} | {meta.get('threads', '?')} | {meta.get('host', '?')} | "
            f"{commit} |"
        )
    now = provenance()
    lines = [
        "# Provenance",
        "",
        f"Made by `{command}` (grancd {', '.join(sorted(versions))}; source "
        f"commit{'s' if len(commits) > 1 else ''} {', '.join(sorted(commits))}).",
        f"Exported on {datetime.date.today().isoformat()} by grancd {now['grancd_version']} at "
        f"{now['source_commit']}.",
        "",
        "Per point: its status (`status.json`) and the report's Φ_J (at its threshold s_J, "
        f"`data/{JAMMING_CSV}`); wall and "
        "CPU seconds summed over the sessions that ran it (`timing.json`; a point without one "
        "gives the wall time of the call that finished it, and no CPU time); the native "
        "threads, host and commit from its `config.toml`.",
        "",
        "| point | status | Φ_J | Φ final | outputs | steps | wall s | CPU s | sessions | "
        "threads | host | commit |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        *table,
        "",
        f"Total: {totals['wall'] / 3600:.2f} h wall, {totals['cpu'] / 3600:.2f} h CPU.",
        "",
    ]
    (dest / "PROVENANCE.md").write_text("\n".join(lines))
    return dest


def _figures_and_report(
    sc: Scale,
    scale: str,
    out: pathlib.Path,
    runs: dict[tuple[float, float], list[Run]],
    failed: list[Any],
    missing: list[str] | None = None,
) -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = out / "figures"
    data = out / "data"
    figs.mkdir(parents=True, exist_ok=True)
    data.mkdir(parents=True, exist_ok=True)
    colours = NU_COLOURS
    mu_mid = _closest(sc.friction, MAP_FRICTION)
    mu_hi = max(sc.friction)
    mu_lo = min(sc.friction)
    left_out: list[str] = []

    def save(fig, name: str) -> None:
        fig.tight_layout()
        fig.savefig(figs / name, dpi=120)
        plt.close(fig)

    # Fig. 2: Φ(ε) at μ_f ≈ 0.2 with Φ0·exp(ε)
    fig, ax = plt.subplots(figsize=(5, 4))
    rows = []
    for nu in sc.nu:
        for k, run in enumerate(runs.get((nu, mu_mid), [])):
            s = run.series
            ax.plot(
                s["strain"],
                s["phi"],
                ".",
                ms=2,
                color=colours.get(nu),
                label=None if k else f"ν={nu}",
            )
            rows += [
                [nu, mu_mid, run.config.packing.seed, e, p]
                for e, p in zip(s["strain"], s["phi"], strict=True)
            ]
            if nu == sc.nu[-1] and k == 0:
                ax.plot(s["strain"], s["phi"][0] * np.exp(s["strain"]), "k-", label="Φ0 exp(ε)")
    ax.set_xlabel("ε")
    ax.set_ylabel("Φ")
    if _finished_at(runs, mu_mid):
        ax.set_title(f"μ_f = {mu_mid}")
        ax.legend()
    else:
        ax.set_title(f"μ_f = {mu_mid}: no finished run")
    save(fig, "fig2_phi_strain.png")
    _write_csv(
        data / "fig2_phi_strain.csv",
        ["nu", "friction", "seed", "strain", "phi"],
        rows,
        CURVE_DIGITS,
    )

    # Fig. 3: σ_yy/E* vs Φ at μ_f ≈ 0.2 and max, with ε insets (the paper's), and at the
    # lowest μ_f, where the master-curve claim is tested
    panels = tuple(dict.fromkeys((mu_lo, mu_mid, mu_hi)))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 4), squeeze=False)
    axes = axes[0]
    rows = []
    for ax, mu in zip(axes, panels, strict=True):
        # lower right: where the curves rising from Φ_J leave the panel empty
        inset = ax.inset_axes([0.62, 0.1, 0.35, 0.33])
        inset.tick_params(labelsize=6)
        for nu in sc.nu:
            for k, run in enumerate(runs.get((nu, mu), [])):
                s = run.series
                y = s["sigma_yy_top"] / run.config.material().E_star
                loaded = y > 0  # log axes: outputs without wall contact are left out
                ax.semilogy(
                    s["phi"][loaded],
                    y[loaded],
                    ".",
                    ms=2,
                    color=colours.get(nu),
                    label=None if k else f"ν={nu}",
                )
                inset.semilogy(s["strain"][loaded], y[loaded], "-", lw=0.8, color=colours.get(nu))
                rows += [
                    [nu, mu, run.config.packing.seed, p, e, v]
                    for p, e, v in zip(s["phi"], s["strain"], y, strict=True)
                ]
        ax.set_xlabel("Φ")
        ax.set_ylabel("⟨σ_yy⟩/E*")
        if _finished_at(runs, mu):
            ax.set_title(f"μ_f = {mu}")
            ax.legend(loc="upper left")
            inset.set_xlabel("ε", fontsize=7, labelpad=1)
        else:  # a partial report: say so rather than draw empty axes and an empty legend
            ax.set_title(f"μ_f = {mu}: no finished run")
            inset.remove()
    save(fig, "fig3_stress_phi.png")
    _write_csv(
        data / "fig3_stress_phi.csv",
        ["nu", "friction", "seed", "phi", "strain", "sigma_yy_over_E_star"],
        rows,
        CURVE_DIGITS,
    )

    # Fig. 4: pdf of σ^p_yy at Φ = phi_pdf, μ_f = min and max, pooled over seeds
    fig, ax = plt.subplots(figsize=(5, 4))
    rows = []
    for mu, marker in ((mu_lo, "o"), (mu_hi, "^")):  # as in figs 5 and 6
        for nu in sc.nu:
            samples, walls = [], []
            for run in runs.get((nu, mu), []):
                try:
                    s, info = analysis.particle_stress_samples(run, sc.phi_pdf, tolerance=0.02)
                except ConfigError as err:
                    left_out.append(f"{_run_label(run)} is not in fig 4: {err}")
                    continue
                samples.append(s)
                walls.append(info.wall_stress)
            if not samples:
                continue
            for norm in ("particle_mean", "wall"):
                c, d = analysis.stress_pdf(
                    samples, normaliser=norm, wall_stresses=walls, bins=25, range=(0.0, 4.0)
                )
                rows += [[nu, mu, norm, x, y] for x, y in zip(c, d, strict=True)]
                if norm == "particle_mean":
                    ax.plot(c, d, marker, ms=3, color=colours.get(nu), label=f"ν={nu}, μ_f={mu}")
    ax.set_xlabel("σ^p_yy / ⟨σ^p_yy⟩")
    ax.set_ylabel("pdf")
    ax.set_title(f"Φ = {sc.phi_pdf}")
    ax.legend(fontsize=7)
    save(fig, "fig4_stress_pdf.png")
    _write_csv(
        data / "fig4_stress_pdf.csv",
        ["nu", "friction", "normaliser", "x", "density"],
        rows,
        CURVE_DIGITS,
    )

    # Fig. 5: C_v vs Φ, Fig. 6: Z vs Φ − Φ_J, Fig. 7: ⟨u_na⟩/vδt vs Φ
    threshold, threshold_rule = report_threshold(sc, runs)
    fig5, ax5 = plt.subplots(figsize=(5, 4))
    fig6, ax6 = plt.subplots(figsize=(5, 4))
    # the non-affine map gets its own panel: as an inset it hid the μ_lo curves past Φ ≈ 0.9
    # one curve panel per friction drawn (a scale of one friction has one), then the map
    curve_mus = (mu_lo,) if mu_hi == mu_lo else (mu_lo, mu_hi)
    fig7, axes7 = plt.subplots(
        1,
        len(curve_mus) + 1,
        figsize=(4.4 * len(curve_mus) + 4.2, 4),
        width_ratios=(*([1] * len(curve_mus)), 0.9),
    )
    rows5, rows6, rows7, rows_jam = [], [], [], []
    phi_j: dict[tuple[float, float], list[float]] = {}
    phi_j_min: dict[tuple[float, float], list[float]] = {}
    phi_backbone: dict[tuple[float, float], list[float]] = {}
    eps_j: BySeed = {}
    strain_steps = []
    z_curves: Family = {}
    z_control: Family = {}
    stress_curves: Family = {}
    stress_control: Family = {}
    cv_curves: BySeed = {}
    cv_beyond: BySeed = {}
    u_na: BySeed = {}
    u_na_strain: BySeed = {}
    quasi: QuasiStaticBy = {}
    for (nu, mu), group in sorted(runs.items()):
        for run in group:
            s = run.series
            e_star = run.config.material().E_star
            seed = run.config.packing.seed
            try:
                z = analysis.z_excess(run, threshold)
            except ConfigError as err:
                left_out.append(f"{_run_label(run)} is not in Φ_J, ε_J and Z: {err}")
                z = None
            if z is not None:
                phi_j.setdefault((nu, mu), []).append(z["phi_j"])
                eps_j.setdefault((nu, mu), {})[seed] = z["strain_j"]
            strain_steps.append(float(np.median(np.diff(s["strain"]))))
            jp_min = analysis.series_jamming_point(s, e_star, threshold, wall="min")
            if jp_min is not None:
                phi_j_min.setdefault((nu, mu), []).append(jp_min.phi)
            rigid = analysis.backbone_point(s, run.config.packing.n)
            if rigid is not None:
                phi_backbone.setdefault((nu, mu), []).append(rigid.phi)
            rows_jam.append(
                [
                    nu,
                    mu,
                    seed,
                    z["phi_j"] if z is not None else np.nan,
                    z["strain_j"] if z is not None else np.nan,
                    jp_min.phi if jp_min is not None else np.nan,
                    rigid.phi if rigid is not None else np.nan,
                    threshold,
                ]
            )
            cvs = analysis.cv_series(run)
            na = analysis.non_affine_series(run)
            u_na.setdefault((nu, mu), {})[seed] = na["u_na"]
            u_na_strain.setdefault((nu, mu), {})[seed] = float(na["strain"][-1] - s["strain"][0])
            rows5 += [
                [nu, mu, seed, p, a, b]
                for p, a, b in zip(cvs["phi"], cvs["cv_paper"], cvs["cv_std"], strict=True)
            ]
            rows7 += [[nu, mu, seed, p, u] for p, u in zip(na["phi"], na["u_na"], strict=True)]
            if mu in (mu_lo, mu_hi):
                marker = "o" if mu == mu_lo else "^"
                # the jammed branch: below Φ_J a few touching particles give any C_v at all
                jammed = cvs["phi"] >= z["phi_j"] if z is not None else cvs["phi"] > np.inf
                ax5.plot(
                    cvs["phi"][jammed],
                    cvs["cv_paper"][jammed],
                    marker,
                    ms=2,
                    color=colours.get(nu),
                )
                axes7[curve_mus.index(mu)].plot(
                    na["phi"], na["u_na"], "-", lw=0.7, color=colours.get(nu), label=f"ν={nu}"
                )
                if z is not None:
                    ax6.plot(z["phi_minus_phi_j"], z["z"], marker, ms=2, color=colours.get(nu))
                    rows6 += [
                        [nu, mu, seed, x, y]
                        for x, y in zip(z["phi_minus_phi_j"], z["z"], strict=True)
                    ]
            if mu == mu_lo:
                against_phi, against_strain = jammed_stress_branch(run, z)
                stress_curves.setdefault(nu, {})[seed] = against_phi
                stress_control.setdefault(nu, {})[seed] = against_strain
                if z is not None:
                    after = z["phi_minus_phi_j"] >= 0
                    z_curves.setdefault(nu, {})[seed] = (z["phi_minus_phi_j"][after], z["z"][after])
                    excess_strain = s["strain"][after] - z["strain_j"]
                    z_control.setdefault(nu, {})[seed] = (excess_strain, z["z"][after])
            if z is not None:
                if cvs["phi"].size:
                    cv_curves.setdefault((nu, mu), {})[seed] = (cvs["phi"], cvs["cv_paper"])
                    cv_beyond.setdefault((nu, mu), {})[seed] = z["phi_j"] + 0.01
                for past in QUASI_STATIC_FROM:
                    q = analysis.quasi_static(s, z["phi_j"] + past)
                    if q is not None:
                        quasi[nu, mu, seed, past] = q
    ax5.set_xlabel("Φ")
    ax5.set_ylabel("C_v (variance/mean², paper's Eq. 4)")
    ax5.set_yscale("log")
    ax5.set_title("C_v past Φ_J", fontsize=9)
    _nu_mu_legend(ax5, sc.nu, mu_lo, mu_hi, colours, runs)
    save(fig5, "fig5_cv.png")
    ax6.set_xlabel("Φ − Φ_J")
    ax6.set_ylabel("Z")
    _nu_mu_legend(ax6, sc.nu, mu_lo, mu_hi, colours, runs)
    save(fig6, "fig6_z.png")
    for ax, mu in zip(axes7[:-1], curve_mus, strict=True):
        ax.set_xlabel("Φ")
        ax.set_ylabel("⟨u_na⟩ / vδt")
        ax.set_title(f"μ_f = {mu}" + ("" if _finished_at(runs, mu) else ": no finished run"))
        by_label = dict(zip(*reversed(ax.get_legend_handles_labels()), strict=True))
        if by_label:  # one entry per ν, not per seed
            ax.legend(by_label.values(), by_label.keys(), fontsize=7, loc="upper left")
    map_note = _map_panel(axes7[-1], runs, *map_group(sc.nu, sc.friction), sc.phi_map)
    save(fig7, "fig7_nonaffine.png")
    _write_csv(
        data / "fig5_cv.csv",
        ["nu", "friction", "seed", "phi", "cv_paper", "cv_std"],
        rows5,
        CURVE_DIGITS,
    )
    _write_csv(
        data / "fig6_z.csv", ["nu", "friction", "seed", "phi_minus_phi_j", "z"], rows6, CURVE_DIGITS
    )
    _write_csv(
        data / "fig7_nonaffine.csv", ["nu", "friction", "seed", "phi", "u_na"], rows7, CURVE_DIGITS
    )
    _write_csv(data / JAMMING_CSV, list(JAMMING_COLUMNS), rows_jam)

    measures = _Measures(
        phi_j,
        phi_j_min,
        phi_backbone,
        eps_j,
        float(np.median(strain_steps)) if strain_steps else 0.0,
        z_curves,
        z_control,
        stress_curves,
        stress_control,
        cv_curves,
        cv_beyond,
        u_na,
        u_na_strain,
        map_note,
        threshold,
        threshold_rule,
        left_out,
        quasi,
    )
    _write_csv(
        data / "quasi_static.csv",
        ["nu", "friction", "seed", "phi_minus_phi_j_from", *QUASI_STATIC_COLUMNS],
        [
            [*key, *(getattr(q, k) for k in QUASI_STATIC_COLUMNS)]
            for key, q in sorted(quasi.items())
        ],
    )
    verdicts = claim_verdicts(sc, measures, mu_lo, mu_hi)
    _write_csv(data / "calibration.csv", list(CALIBRATION_COLUMNS), calibration_rows(verdicts))
    report = _report(sc, scale, runs, failed, measures, mu_lo, mu_hi, verdicts, missing or [])
    path = out / "report.md"
    path.write_text(report)
    return path


def report_threshold(sc: Scale, runs: dict[tuple[float, float], list[Run]]) -> tuple[float, str]:
    """The jamming threshold s_J of a report on ``runs`` (:attr:`Scale.jamming_threshold`) and
    the rule that gave it, in words."""
    rule = sc.jamming_threshold
    if isinstance(rule, float):
        return rule, "set for this scale"
    if rule == "noise":
        floors = [
            analysis.loose_stress(r.series, r.config.material().E_star)
            for group in runs.values()
            for r in group
        ]
        floors = [f for f in floors if np.isfinite(f)]
        if not floors:
            raise ConfigError(
                f"invalid value for `jamming_threshold`: 'noise' for the {sc.preset!r} runs, "
                "none of which has an output with Z < 1 (allowed: a number, or runs that start "
                "loose)"
            )
        floor = max(floors)
        return NOISE_FACTOR * floor, (
            f"{NOISE_FACTOR:g} × {floor:.3g}, the largest mobile-wall stress of these "
            f"{len(floors)} runs while Z < 1"
        )
    values = {r.config.analysis.jamming_threshold for group in runs.values() for r in group}
    if len(values) != 1:
        raise ConfigError(
            f"invalid value for `runs`: analysis.jamming_threshold differs between runs "
            f"({sorted(values)}) (allowed: one threshold, or a scale that sets its own)"
        )
    return values.pop(), "analysis.jamming_threshold of the runs"


def _finished_at(runs: dict[tuple[float, float], list[Run]], mu: float) -> bool:
    """Whether ``runs`` has a finished run at friction ``mu`` (a partial report may have none)."""
    return any(group for (_, m), group in runs.items() if m == mu)


def _nu_mu_legend(
    ax,
    nus: tuple[float, ...],
    mu_lo: float,
    mu_hi: float,
    colours: dict[float, str],
    runs: dict[tuple[float, float], list[Run]],
) -> None:
    """A legend of the figures that tell ν by colour and μ_f (lowest ``o``, highest ``^``) by
    marker, with the ν and μ_f of which ``runs`` has a finished run (a partial report draws
    fewer)."""
    from matplotlib.lines import Line2D

    mus = (mu_lo,) if mu_hi == mu_lo else (mu_lo, mu_hi)
    drawn = {key for key, group in runs.items() if group and key[1] in mus}
    handles = [
        Line2D([], [], ls="", marker="s", color=colours.get(nu), label=f"ν={nu}")
        for nu in nus
        if any(k[0] == nu for k in drawn)
    ]
    handles += [
        Line2D([], [], ls="", marker=m, color="0.3", ms=4, label=f"μ_f={mu}")
        for m, mu in zip(("o", "^"), mus, strict=False)  # one marker when mu_lo == mu_hi
        if any(k[1] == mu for k in drawn)
    ]
    ax.legend(handles=handles, fontsize=7)


def _map_panel(ax, runs, nu: float, mu: float, phi_map: float) -> str:
    """Draw the nodal map |u_na|/vδt at Φ ≈ ``phi_map`` of the lowest seed at (``nu``, ``mu``)
    on ``ax``; returns the report's line about it."""
    ax.set_xticks([])
    ax.set_yticks([])
    group = runs.get((nu, mu), [])
    if not group:
        ax.set_title(f"no non-affine map (no run at ν={nu}, μ_f={mu})", fontsize=8)
        return f"- Non-affine map: no finished run at ν = {nu}, μ_f = {mu}."
    try:
        pos, val, phi = analysis.non_affine_map(
            min(group, key=lambda r: r.config.packing.seed), phi_map, tolerance=0.02
        )
    except ConfigError as err:
        ax.set_title("no non-affine map", fontsize=8)
        return f"- Non-affine map: not drawn ({err})."
    points = ax.scatter(pos[:, 0], pos[:, 1], c=val, s=1.0, cmap="Greys")
    ax.set_aspect("equal")
    ax.set_title(f"|u_na|/vδt at Φ={phi:.2f}, ν={nu}, μ_f={mu}", fontsize=9)
    ax.figure.colorbar(points, ax=ax, fraction=0.046, pad=0.02)
    return f"- Non-affine map (right panel of fig7): Φ = {phi:.3f}, ν = {nu}, μ_f = {mu}."


#: The report's jamming reading of every run (``data/jamming.csv``): Φ_J and ε_J at the
#: threshold s_J on the mobile wall, Φ_J on min(top, bottom), the Φ from which a rigid
#: backbone stays (nan where a run never reaches it), and s_J itself. The sweep's
#: ``summary.csv`` reads Φ_J at each run's own ``analysis.jamming_threshold`` instead.
JAMMING_CSV = "jamming.csv"
JAMMING_COLUMNS = (
    "nu",
    "friction",
    "seed",
    "phi_j",
    "strain_j",
    "phi_j_min_wall",
    "phi_backbone",
    "threshold",
)
QUASI_STATIC_COLUMNS = tuple(f.name for f in dataclasses.fields(analysis.QuasiStatic))
#: The report says how quasi-static each run was from these Φ − Φ_J on: just past jamming,
#: where the elastic energy is still small, and on the dense branch.
QUASI_STATIC_FROM = (0.01, 0.05)


def _quasi_static_table(quasi: QuasiStaticBy, thetas: set[float]) -> list[str]:
    """Markdown table, per (ν, μ_f) and start in Φ − Φ_J, of how quasi-static its runs were
    from there on: each column the least quasi-static seed's value. ``thetas``: the θ of the
    runs, which says what the scheme damps."""
    if not quasi:
        return []
    if thetas == {0.5}:
        damping = (
            "Under θ = ½ nothing is damped numerically, so the energy a rearrangement releases "
            "stays in vibrations until the contacts dissipate it"
        )
    else:
        damping = (
            f"Under θ = {', '.join(f'{t:g}' for t in sorted(thetas))} the scheme damps the "
            "particles' fastest (mesh-scale) vibrations and barely their slow ones, so part of the "
            "energy a rearrangement releases stays in motion until the contacts dissipate it"
        )
    lines = [
        "## How quasi-static the runs were",
        "",
        "From "
        + " and from ".join(f"Φ_J + {past:g}" for past in QUASI_STATIC_FROM)
        + " of each run on: its kinetic over elastic energy "
        "(median, and the largest with its Φ), the share of outputs where that exceeds "
        f"{QUASI_STATIC_KINETIC_RATIO:g} (where a run warns), and the median and largest "
        "|σ_top − σ_bottom|/σ_top of its wall stresses with the share of outputs where that "
        f"exceeds {QUASI_STATIC_WALL_MISMATCH:.0%} (where a run warns too). Each column gives "
        f"the least quasi-static seed's value. {damping} (`data/quasi_static.csv`, per seed).",
        "",
        "| ν | μ_f | from | seeds | KE/EE median | KE/EE largest (at Φ) | outputs above "
        f"{QUASI_STATIC_KINETIC_RATIO:g} | wall mismatch median | largest | outputs above "
        f"{QUASI_STATIC_WALL_MISMATCH:.0%} |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    # Rows by start first (QUASI_STATIC_FROM is ascending), then by (ν, μ_f); seeds pooled.
    by_row: dict[tuple[float, float, float], list[analysis.QuasiStatic]] = {}
    for (nu, mu, _, start), q in sorted(quasi.items(), key=lambda kv: (kv[0][3], kv[0])):
        by_row.setdefault((start, nu, mu), []).append(q)
    return [
        *lines,
        *(_quasi_static_row(nu, mu, start, qs) for (start, nu, mu), qs in by_row.items()),
        "",
    ]


def _quasi_static_row(nu: float, mu: float, past: float, qs: list[analysis.QuasiStatic]) -> str:
    worst = max(qs, key=lambda q: q.kinetic_ratio_max)
    return (
        f"| {nu} | {mu} | Φ_J + {past:g} | {len(qs)} | "
        f"{max(q.kinetic_ratio_median for q in qs):.1e} | "
        f"{worst.kinetic_ratio_max:.1e} ({worst.phi_at_max:.3f}) | "
        f"{max(q.share_dynamic for q in qs):.1%} | "
        f"{max(q.wall_mismatch_median for q in qs):.1%} | "
        f"{max(q.wall_mismatch_max for q in qs):.1%} | "
        f"{max(q.share_mismatched for q in qs):.1%} |"
    )


def _phi_j_table(sc: Scale, phi_j: dict[tuple[float, float], list[float]]) -> list[str]:
    """Markdown table of Φ_J per ν (rows) and μ_f (columns): the seed mean ± the seed s.d.
    (ddof 1, as every tolerance), or the one value with "(1 seed)"."""
    lines = [
        "| ν \\ μ_f | " + " | ".join(str(mu) for mu in sc.friction) + " |",
        "|---|" + "---|" * len(sc.friction),
    ]
    for nu in sc.nu:
        cells = []
        for mu in sc.friction:
            v = phi_j.get((nu, mu), [])
            if len(v) > 1:
                cells.append(f"{np.mean(v):.4f} ± {np.std(v, ddof=1):.4f}")
            else:
                cells.append(f"{v[0]:.4f} (1 seed)" if v else "—")
        lines.append(f"| {nu} | " + " | ".join(cells) + " |")
    return lines


RULES = (
    f"Each verdict is **{analysis.HOLDS}**, **{analysis.DOES_NOT_HOLD}** or "
    f"**{analysis.INCONCLUSIVE}**. Tolerance: k = {analysis.K_SEED:g} × the seed-to-seed "
    "scatter (the s.d. of a curve over seeds; the paired s.e. of a difference, same seed = same "
    "packing). With one seed: a declared default (the verdict says uncalibrated (1 seed)), or "
    "the one-seed tolerance of a scale with several seeds, named in the rule (borrowed from "
    "fewer particles, it is wider than this size's own scatter would give: a collapse or ε_J "
    "'holds' is then the weaker statement, a C_v 'holds' the stronger). A "
    "claim holds only if it meets its tolerance and every negative control fails clearly: "
    f"against ε the curves spread ≥ {analysis.CONTROL_FACTOR:g} × the tolerance, ν labels "
    f"shuffled within each seed do not collapse better (p ≥ {analysis.SHUFFLE_ALPHA:g}), ε_J "
    f"moves with μ_f by ≥ {analysis.CONTROL_FACTOR:g} × the tolerance, C_v falls faster than "
    f"in a shuffled order, the ν effect on events at the lowest μ_f is ≤ 1/"
    f"{analysis.CONTROL_FACTOR:g} of the one tested, at every event threshold "
    f"({', '.join(f'{f:g}σ' for f in analysis.EVENT_FACTORS)}). A claim missing its tolerance "
    "(C_v and events: beyond it on the other side of zero), or whose shuffled labels collapse "
    "better, does not hold; anything else is inconclusive."
)


def claim_line(claim: str, v: analysis.ClaimVerdict | str) -> str:
    """The report's line of one claim: verdict, calibration, then the verdict's numbers (or
    why the claim could not be tested)."""
    if isinstance(v, str):
        return f"- {claim}: **not tested** — {v}"
    return f"- {claim}: **{v.verdict}**, {v.calibration} — {v.text}"


def _attempt(
    claim: Callable[..., analysis.ClaimVerdict], *args: Any, **kwargs: Any
) -> analysis.ClaimVerdict | str:
    """``claim(*args, **kwargs)``, or the reason the data cannot be tested (e.g. curves that
    do not overlap)."""
    try:
        return claim(*args, **kwargs)
    except ConfigError as err:
        return str(err)


def _every(verdicts: dict[Any, analysis.ClaimVerdict], name: str) -> analysis.ClaimVerdict:
    """One verdict for a claim made for every (ν, μ_f): it does not hold if it fails for one,
    holds if it holds for all. Its numbers (and the one-seed scatter the calibration table
    takes from it) are those of the least favourable case: the lowest verdict, and among
    equal verdicts the one whose statistic lies least far inside its tolerance. Its one use,
    "C_v decreases", needs the statistic below the tolerance, so the margin is
    tolerance − statistic."""
    rank = {analysis.DOES_NOT_HOLD: 0, analysis.INCONCLUSIVE: 1, analysis.HOLDS: 2}
    key, worst = min(
        verdicts.items(), key=lambda kv: (rank[kv[1].verdict], kv[1].tolerance - kv[1].statistic)
    )
    counts = ", ".join(
        f"{sum(v.verdict == label for v in verdicts.values())} {label}"
        for label in analysis.VERDICTS
    )
    return analysis.ClaimVerdict(
        worst.verdict,
        worst.statistic,
        worst.tolerance,
        worst.tolerance_rule,
        min(v.n_seeds for v in verdicts.values()),
        worst.control,
        worst.control_rule,
        worst.reason,
        f"{counts} of {len(verdicts)} {name}; least favourable {key}: {worst.text}",
        worst.details,
    )


def jammed_stress_branch(
    run: Run, z: dict[str, Any] | None
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """σ_yy/E* on the mobile wall from the jamming output on (``z`` = :func:`analysis.z_excess`
    of the run; all positive outputs if it has none), against Φ and against ε: the curves the
    master-curve claim compares, and its control. Before Φ_J the plate stress is impact noise."""
    s = run.series
    y = s["sigma_yy_top"] / run.config.material().E_star
    keep = (np.arange(len(y)) >= z["jamming_index"]) & (y > 0) if z else y > 0
    return (s["phi"][keep], y[keep]), (s["strain"][keep], y[keep])


def stress_collapse(
    curves: Family,
    control: Family,
    default_tolerance: analysis.DefaultTolerance = STRESS_DEFAULT_TOLERANCE,
) -> analysis.ClaimVerdict:
    """The master-curve claim (log10 σ_yy/E* against Φ collapses over ν; the control is the
    same curves against ε) on ν → seed → curves of :func:`jammed_stress_branch`."""
    return analysis.claim_collapse(
        curves,
        control,
        default_tolerance=default_tolerance,
        log=True,
        what="log10 σ_yy/E* vs Φ",
        control_what="ε",
    )


def claim_verdicts(
    sc: Scale, m: _Measures, mu_lo: float, mu_hi: float
) -> list[tuple[str, analysis.ClaimVerdict | str]]:
    """The paper's claims with their verdicts (or why one could not be tested), in report
    order."""
    out: list[tuple[str, analysis.ClaimVerdict | str]] = []

    def default(claim: str, declared: float) -> analysis.DefaultTolerance:
        """The claim's single-seed tolerance: borrowed from the calibration table of
        ``sc.borrow`` if the scale names one and the table has the claim, else declared."""
        table = BORROWED_CALIBRATIONS.get(sc.borrow or "", {})
        if claim in table:
            return analysis.BorrowedTolerance(table[claim], BORROWED_SOURCES[sc.borrow])
        return declared

    if len(m.stress_curves) > 1:
        claim = f"σ_yy/E* against Φ collapses over ν at μ_f = {mu_lo}"
        v = _attempt(
            stress_collapse,
            m.stress_curves,
            m.stress_control,
            default(claim, STRESS_DEFAULT_TOLERANCE),
        )
        out.append((claim, v))
    if len(m.z_curves) > 1:
        claim = f"Z is a function of Φ − Φ_J alone at μ_f = {mu_lo}"
        v = _attempt(
            analysis.claim_collapse,
            m.z_curves,
            m.z_control,
            default_tolerance=default(claim, Z_DEFAULT_TOLERANCE),
            what="Z vs Φ − Φ_J",
            control_what="ε − ε_J",
        )
        out.append((claim, v))
    for mu in sc.friction:
        groups = {nu: m.eps_j[(nu, mu)] for nu in sc.nu if (nu, mu) in m.eps_j}
        if len(groups) < 2:
            continue
        # the control: the friction farthest from mu, where ε_J should differ
        far = max(sc.friction, key=lambda f: abs(f - mu))
        shifted = {nu: m.eps_j[(nu, far)] for nu in groups if (nu, far) in m.eps_j}
        claim = f"ε_J independent of ν at μ_f = {mu}"
        v = _attempt(
            analysis.claim_independent,
            groups,
            shifted if far != mu and shifted else None,
            default_tolerance=default(claim, EPS_J_DEFAULT_TOLERANCE),
            resolution=m.strain_step,
            what="ε_J",
            control_what=f"μ_f = {far}",
        )
        out.append((claim, v))
    if m.cv_curves:
        per_point = {}
        for (nu, mu), curves in sorted(m.cv_curves.items()):
            w = _attempt(
                analysis.claim_decreasing,
                curves,
                m.cv_beyond[(nu, mu)],
                default_tolerance=default("C_v decreases beyond Φ_J + 0.01", 0.0),
                what="C_v",
            )
            if isinstance(w, str):
                out.append((f"C_v decreases beyond Φ_J + 0.01 at ν = {nu}, μ_f = {mu}", w))
            else:
                per_point[f"ν = {nu}, μ_f = {mu}"] = w
        if per_point:
            out.append(("C_v decreases beyond Φ_J + 0.01", _every(per_point, "(ν, μ_f)")))
    keys = [(min(sc.nu), mu_hi), (max(sc.nu), mu_hi), (min(sc.nu), mu_lo), (max(sc.nu), mu_lo)]
    claim = f"More non-affine events for compressible particles at μ_f = {mu_hi}"
    absent = [k for k in keys if k not in m.u_na]
    if mu_hi != mu_lo and not absent:
        v = _attempt(
            analysis.claim_more_events,
            *(m.u_na[k] for k in keys),
            strain_more=m.u_na_strain[keys[0]],
            strain_fewer=m.u_na_strain[keys[1]],
            what=f"ν = {min(sc.nu)} minus ν = {max(sc.nu)}",
            control_what=f"μ_f = {mu_lo}",
        )
        out.append((claim, v))
    elif mu_hi != mu_lo:
        where = ", ".join(f"ν = {nu}, μ_f = {mu}" for nu, mu in absent)
        out.append((claim, f"no finished run at {where}"))
    return out


#: Columns of data/calibration.csv, one row per tested claim.
CALIBRATION_COLUMNS = (
    "claim",
    "n_seeds",
    "tolerance",
    "tolerance_rule",
    "one_seed_scatter",
    "one_seed_factor",
    "one_seed_tolerance",
)


def calibration_rows(verdicts: list[tuple[str, analysis.ClaimVerdict | str]]) -> list[list[Any]]:
    """Per tested claim: the seeds, the tolerance it was judged with and its rule, the
    seed-to-seed scatter of what one seed contributes, the factor a single seed's statistic
    needs to stay within that scatter 95 % of the time when the claim is true
    (:func:`grancd.analysis.null_factor`), and their product: the tolerance a single-seed run
    of the same setup is to be judged against (below zero for a "decreases" claim, whose
    statistic must fall below it). Without two seeds the scatter is nan."""
    rows = []
    for claim, v in verdicts:
        if isinstance(v, str):
            continue
        scatter, factor = v.details["one_seed_scatter"], v.details["one_seed_factor"]
        one_seed = factor * scatter * (-1.0 if v.tolerance < 0 else 1.0)
        rows.append([claim, v.n_seeds, v.tolerance, v.tolerance_rule, scatter, factor, one_seed])
    return rows


def _calibration_table(verdicts: list[tuple[str, analysis.ClaimVerdict | str]]) -> list[str]:
    lines = [
        "| claim | seeds | tolerance (rule) | one seed's scatter | factor | one-seed tolerance |",
        "|---|---|---|---|---|---|",
    ]
    for claim, n, tol, rule, scatter, factor, one_seed in calibration_rows(verdicts):
        lines.append(
            f"| {claim} | {n} | {tol:.3g} ({rule}) | {scatter:.3g} | {factor:.3g} | "
            f"{one_seed:.3g} |"
        )
    return lines


def _report(
    sc: Scale,
    scale: str,
    runs: dict[tuple[float, float], list[Run]],
    failed: list[Any],
    m: _Measures,
    mu_lo: float,
    mu_hi: float,
    verdicts: list[tuple[str, analysis.ClaimVerdict | str]] | None = None,
    missing: list[str] | None = None,
) -> str:
    lines = [f"# grancd reproduce --scale {scale}", ""]
    n_runs = sum(len(v) for v in runs.values())
    if missing:
        lines += [
            f"**Partial report: {n_runs} of {n_runs + len(missing) + len(failed)} points "
            "finished; its "
            "verdicts are those of the points there are.** Not finished: "
            + ", ".join(missing)
            + "."
            + (
                " The jamming threshold below is drawn from the finished runs, so it, and every "
                "Φ_J and ε_J read at it, may move when the others finish."
                if sc.jamming_threshold == "noise"
                else ""
            ),
            "",
        ]
    lines += [
        f"{n_runs} runs analysed, {len(failed)} failed. Targets: stress pdf at Φ = {sc.phi_pdf}, "
        f"non-affine map at Φ = {sc.phi_map}. Jamming: ⟨σ_yy⟩/E* above s_J = {m.threshold:.3g} "
        f"({m.threshold_rule}) for good, read "
        "as the paper does on the mobile (top) wall's stress averaged over each output interval; "
        "Φ_J, Z(Φ − Φ_J) and the verdicts use this reading. The second table reads it on "
        "min(top, bottom), where the load must have crossed the packing.",
        "",
    ]
    if scale == "smoke":
        lines += ["**Smoke scale: a test of the pipeline on 16 disks, not a physics result.**", ""]
    for r in failed:
        lines.append(f"- failed point {r.values}: {r.error}")
    lines += ["## Jamming point Φ_J on the mobile wall (mean ± s.d. over seeds)", ""]
    lines += _phi_j_table(sc, m.phi_j)
    lines += ["", "Φ_J read on min(top, bottom) plate stress:", ""]
    lines += _phi_j_table(sc, m.phi_j_min)
    lines += [
        "",
        "Φ from which some particles are not rattlers (after rattler removal they keep "
        "3 force-bearing contacts without friction, 2 with) at every later output. Without "
        "friction this is the first sign of a rigid network, which the wall-stress reading "
        "above does not require (docs/method.md#analyses); with friction force chains meet "
        "the two-contact rule long before jamming:",
        "",
    ]
    lines += _phi_j_table(sc, m.phi_backbone)
    thetas = {float(r.config.solver.theta) for group in runs.values() for r in group}
    lines += ["", *_quasi_static_table(m.quasi_static, thetas)]
    lines += ["## The paper's claims", "", RULES, ""]
    if verdicts is None:
        verdicts = claim_verdicts(sc, m, mu_lo, mu_hi)
    for claim, v in verdicts:
        lines.append(claim_line(claim, v))
    lines.append(m.map_note)
    lines += [f"- Left out: {' '.join(note.split())}." for note in m.left_out]
    lines += [
        "",
        "## Calibration",
        "",
        f"Each tolerance is k = {analysis.K_SEED:g} × the scatter between seeds. The last "
        "three columns are the seed-to-seed s.d. of what one seed contributes (a curve, a "
        "paired difference, a rank correlation), the factor within which a single seed's "
        f"statistic stays {analysis.NULL_COVERAGE:.0%} of the time when the claim is true and "
        "seed scatter alone moves it (Gaussian), and their product: the tolerance a "
        "single-seed run of the same setup is to be judged against. nan with one seed "
        "(`data/calibration.csv`).",
        "",
        *_calibration_table(verdicts),
    ]
    lines += ["", "Figures: `figures/`; the data behind every curve: `data/`.", ""]
    return "\n".join(lines)
