"""Parameter sweeps: a Cartesian grid over configuration keys, one run directory per point
(docs/tutorials/sweep.md), on a local process pool or a Dask cluster.

A sweep file::

    base = "base.toml"            # a configuration file, relative to the sweep file
                                  # (or: preset = "quick")
    out = "runs/sweep"            # relative to the sweep file unless absolute
    [grid]                        # every combination, in this order (the last key varies fastest)
    "material.nu" = [0.05, 0.34, 0.495]
    "contact.friction" = [0.0, 0.2, 0.4, 0.8]
    "packing.seed" = [1, 2, 3]
    [overrides]                   # optional: applied to every point
    "loading.stop_phi" = 0.95

From Python::

    spec = SweepSpec.from_toml("sweep.toml")
    results = run_sweep(spec)                       # local process pool, all cores
    results = run_sweep(spec, scheduler="tcp://10.0.0.5:8786")   # a Dask cluster

Each point runs in ``OUT/points/<hash>`` (``hash`` = :meth:`Config.hash` of its resolved
configuration) with ``point.json`` (its index and grid values). A point whose ``status.json``
says ``finished`` is skipped, so calling the sweep again only runs what is missing (one that
cannot be read back, or holds another configuration, is reported ``failed`` and kept as it is,
never deleted); a point
stopped midway (``status.json`` ``running`` or ``interrupted``, with a checkpoint) is resumed
from its checkpoint; anything else is started afresh. A point that fails has its error (type,
message, traceback) written to ``OUT/points/<hash>/error.txt`` and is retried once: from its last
checkpoint if it failed while stepping (runs are deterministic, so starting again would only
redo the same outputs, hours of them for a paper-size point), else from a clean directory; if
the retry fails too it is reported ``failed`` with its error. ``OUT/summary.csv``
has one row per point in grid order (rewritten as points complete; rows not done yet say
``pending``): ``index``, one column per grid key, ``hash``, ``status``, ``attempts``, ``phi_J``,
``eps_J``, ``phi_final``, ``sigma_yy_over_E_final``, ``wall_time``, ``error``. ``wall_time`` is
the time spent on the point by this call (≈ 0 for a skipped point); ``attempts`` of a skipped
point are those of the call that ran it.

The local pool uses the ``spawn`` start method with one process per core (or ``workers``); each
worker sizes its native thread pool to ``max(1, cores // workers)``. On Dask each worker process
sizes it to its host's cores divided by the Dask threads on that host. Results do not depend on
the executor or the thread count: the summaries of two executors differ only in ``wall_time``
and ``skipped`` versus ``finished`` (:func:`comparable`). Scripts that call :func:`run_sweep`
with the local pool need the usual ``if __name__ == "__main__":`` guard of ``spawn``.

Running on a cluster
--------------------

``grancd sweep`` runs the same sweep on any Dask distributed cluster: start one, then point the
sweep at its scheduler. Install the extra ``pip install "grancd[cluster]"`` (``distributed`` and
``dask-jobqueue``) in an environment that the compute nodes see, and put ``out`` on a file
system shared by the nodes (the workers write the run directories; the summary is written by
the machine that runs ``grancd sweep``).

On a Slurm machine, keep this script running (e.g. ``python cluster.py`` in ``tmux`` on the
login node, or in a small job of its own)::

    # cluster.py
    from dask_jobqueue import SLURMCluster

    cluster = SLURMCluster(
        cores=32,            # cores per job (one node, say)
        memory="64GB",       # memory per job
        processes=32,        # Dask worker processes per job: one point per core
        walltime="04:00:00",
        # queue="compute", account="myproject", interface="ib0",   # site-specific
    )
    cluster.scale(jobs=4)    # 4 jobs = 128 points at a time
    print(cluster.scheduler_address, flush=True)   # e.g. tcp://10.1.2.3:41234
    input("Enter stops the cluster. ")

then, from the same machine::

    grancd sweep sweep.toml --scheduler tcp://10.1.2.3:41234

On a PBS machine use ``PBSCluster`` likewise (``from dask_jobqueue import PBSCluster``;
``PBSCluster(cores=24, memory="100GB", processes=24, walltime="04:00:00", queue="workq")``,
``cluster.scale(jobs=4)``; ``resource_spec="select=1:ncpus=24:mem=100GB"`` if the site needs
it). ``processes`` equal to ``cores`` gives each point one core; with fewer processes each
worker runs ``cores // processes`` points at a time and every point still gets one core's worth
of native threads. A sweep stopped halfway is continued by running the same command again:
finished points are skipped and interrupted ones resume from their checkpoints. (Ctrl-C on
``grancd sweep`` cancels the points not started yet; points already running on the cluster run
to their end. A worker lost to its job's walltime has its point rescheduled by Dask on another
worker, which resumes it from its last checkpoint.)
"""

from __future__ import annotations

import csv
import inspect
import io
import itertools
import json
import math
import os
import pathlib
import shutil
import signal
import sys
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import CancelledError
from dataclasses import dataclass
from typing import Any

from .config import Config
from .errors import ConfigError, GrancdError

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef,import-not-found]

__all__ = [
    "METRIC_COLUMNS",
    "Point",
    "PointResult",
    "SweepSpec",
    "comparable",
    "describe",
    "points",
    "read_summary",
    "run_point",
    "run_sweep",
    "summary_columns",
    "write_summary",
]

#: Columns of summary.csv after ``index`` and the grid keys.
METRIC_COLUMNS = [
    "hash",
    "status",
    "attempts",
    "phi_J",
    "eps_J",
    "phi_final",
    "sigma_yy_over_E_final",
    "wall_time",
    "error",
]

_SWEEP_KEYS = ("base", "preset", "out", "grid", "overrides")
_FINISHED = "finished"


# ------------------------------------------------------------------------------ the sweep file


def _flatten(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``{"material": {"nu": [...]}}`` (unquoted dotted TOML keys) as ``{"material.nu": [...]}``;
    quoted keys (``"material.nu" = ...``) are kept as they are."""
    flat: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            for sub, v in value.items():
                if isinstance(v, Mapping):
                    raise ConfigError(
                        f'invalid key `{where}."{key}.{sub}"` (allowed: `section.key` of the '
                        "configuration)"
                    )
                flat[f"{key}.{sub}"] = v
        else:
            flat[key] = value
    return flat


def _check_key(base: Config, key: Any, where: str) -> str:
    if not isinstance(key, str) or key.count(".") != 1:
        raise ConfigError(
            f'invalid key `{where}."{key}"` (allowed: a configuration key `section.key`, '
            'e.g. "material.nu")'
        )
    try:
        base.get(key)
    except ConfigError as err:
        raise ConfigError(f'unknown key `{where}."{key}"`: {err}') from None
    return key


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: ``base`` configuration, output directory ``out``, the ordered
    ``grid`` (``((key, (values...)), ...)``; a mapping is accepted) and ``overrides`` applied
    to every point (``((key, value), ...)``; a mapping is accepted).

    Every key is checked against the configuration and every grid value by applying it alone to
    the base; combinations are checked by :func:`points`. Errors are :class:`ConfigError`
    naming the key as ``grid."material.nu"`` or ``overrides."loading.stop_phi"``."""

    base: Config
    out: pathlib.Path
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    overrides: tuple[tuple[str, Any], ...] = ()
    source: pathlib.Path | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.base, Config):
            raise ConfigError(f"invalid value for `base`: {self.base!r} (allowed: a Config)")
        if isinstance(self.out, (str, os.PathLike)) and os.fspath(self.out):
            object.__setattr__(self, "out", pathlib.Path(self.out))
        else:
            raise ConfigError(f"invalid value for `out`: {self.out!r} (allowed: a directory)")
        overrides = self.overrides
        if isinstance(overrides, Mapping):
            overrides = tuple(_flatten(overrides, "overrides").items())
        checked_over = []
        for key, value in overrides:
            key = _check_key(self.base, key, "overrides")
            checked_over.append((key, value))
        base = self.base
        if checked_over:
            try:
                base = base.with_overrides(dict(checked_over))
            except ConfigError as err:
                keys = ", ".join(f'`overrides."{k}"`' for k, _ in checked_over)
                raise ConfigError(f"invalid value in {keys}: {err}") from None
        grid = self.grid
        if isinstance(grid, Mapping):
            grid = tuple(_flatten(grid, "grid").items())
        if not grid:
            raise ConfigError(
                "missing value for `grid`: an empty grid (allowed: a table [grid] of "
                'configuration keys and lists of values, e.g. "material.nu" = [0.05, 0.34])'
            )
        seen: set[str] = set()
        checked_grid = []
        for key, values in grid:
            key = _check_key(base, key, "grid")
            if key in seen:
                raise ConfigError(f'invalid key `grid."{key}"`: given twice')
            if key in dict(checked_over):
                raise ConfigError(
                    f'invalid key `grid."{key}"`: also in [overrides] (allowed: a key in one '
                    "of the two tables)"
                )
            seen.add(key)
            if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Sequence):
                raise ConfigError(
                    f'invalid value for `grid."{key}"`: {values!r} (allowed: a non-empty list '
                    "of values)"
                )
            values = tuple(values)
            if not values:
                raise ConfigError(
                    f'invalid value for `grid."{key}"`: [] (allowed: a non-empty list of values)'
                )
            for i, value in enumerate(values):
                if value in values[:i]:
                    raise ConfigError(f'invalid value for `grid."{key}"`: {value!r} is given twice')
                try:
                    base.with_overrides({key: value})
                except ConfigError as err:
                    raise ConfigError(
                        f'invalid value for `grid."{key}"`: {value!r}: {err}'
                    ) from None
            checked_grid.append((key, values))
        object.__setattr__(self, "grid", tuple(checked_grid))
        object.__setattr__(self, "overrides", tuple(checked_over))

    # ------------------------------------------------------------------ reading

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> SweepSpec:
        """From a sweep file; ``base`` and ``out`` are relative to the file's directory."""
        path = pathlib.Path(path)
        try:
            with open(path, "rb") as fh:
                data = _toml.load(fh)
        except FileNotFoundError:
            raise ConfigError(
                f"invalid value for `sweep`: {str(path)!r} does not exist (allowed: a sweep file)"
            ) from None
        except _toml.TOMLDecodeError as err:
            raise ConfigError(f"invalid TOML in {path}: {err}") from None
        return cls.from_dict(data, root=path.resolve().parent, source=path.resolve())

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        root: str | os.PathLike[str] = ".",
        source: pathlib.Path | None = None,
    ) -> SweepSpec:
        """From the tables of a sweep file; relative paths are taken from ``root``."""
        root = pathlib.Path(root)
        for key, value in data.items():
            if key not in _SWEEP_KEYS:
                raise ConfigError(
                    f"unknown key `{key}` = {value!r} in the sweep file (allowed: "
                    f"{', '.join(_SWEEP_KEYS)})"
                )
        base_file, preset = data.get("base"), data.get("preset")
        if (base_file is None) == (preset is None):
            raise ConfigError(
                "invalid sweep file: give exactly one of `base` (a configuration file) and "
                f"`preset` (one of {', '.join(Config.presets())}); got "
                + ("neither" if base_file is None else "both")
            )
        if base_file is not None:
            if not isinstance(base_file, str) or not base_file:
                raise ConfigError(
                    f"invalid value for `base`: {base_file!r} (allowed: a configuration file)"
                )
            base_path = root / base_file
            if not base_path.is_file():
                raise ConfigError(
                    f"invalid value for `base`: {base_file!r}: {str(base_path)!r} does not "
                    "exist (allowed: a configuration file, relative to the sweep file)"
                )
            base = Config.from_toml(base_path)
        else:
            if not isinstance(preset, str):
                raise ConfigError(
                    f"invalid value for `preset`: {preset!r} (allowed: "
                    f"{', '.join(Config.presets())})"
                )
            base = Config.preset(preset)
        out = data.get("out")
        if not isinstance(out, str) or not out:
            raise ConfigError(
                f"missing value for `out`: {out!r} (allowed: the sweep's output directory, "
                "relative to the sweep file)"
            )
        grid = data.get("grid")
        if not isinstance(grid, Mapping):
            raise ConfigError(
                f"missing value for `grid`: {grid!r} (allowed: a table [grid] of configuration "
                'keys and lists of values, e.g. "material.nu" = [0.05, 0.34])'
            )
        overrides = data.get("overrides", {})
        if not isinstance(overrides, Mapping):
            raise ConfigError(
                f"invalid value for `overrides`: {overrides!r} (allowed: a table [overrides] of "
                "configuration keys and values)"
            )
        return cls(
            base=base,
            out=(root / out).resolve(),
            grid=grid,  # type: ignore[arg-type]  # normalised in __post_init__
            overrides=overrides,  # type: ignore[arg-type]
            source=source,
        )

    # ------------------------------------------------------------------ derived

    @property
    def keys(self) -> tuple[str, ...]:
        """The grid keys, in order."""
        return tuple(k for k, _ in self.grid)

    @property
    def size(self) -> int:
        """The number of points."""
        return math.prod(len(v) for _, v in self.grid)

    def points(self) -> list[Point]:
        """See :func:`points`."""
        return points(self)


@dataclass(frozen=True)
class Point:
    """One grid point: its index in grid order, grid values, configuration and its hash;
    unpacks as ``index, values, config, hash = point``."""

    index: int
    values: dict[str, Any]
    config: Config
    hash: str

    def __iter__(self) -> Iterator[Any]:
        return iter((self.index, self.values, self.config, self.hash))


def points(spec: SweepSpec) -> list[Point]:
    """Every combination of the grid values, in grid order (the first key varies slowest);
    raises :class:`ConfigError` naming the point if a combination is invalid or two points are
    the same configuration."""
    base = spec.base.with_overrides(dict(spec.overrides)) if spec.overrides else spec.base
    out: list[Point] = []
    by_hash: dict[str, dict[str, Any]] = {}
    for index, combo in enumerate(itertools.product(*(v for _, v in spec.grid))):
        values = dict(zip(spec.keys, combo, strict=True))
        try:
            cfg = base.with_overrides(values)
        except ConfigError as err:
            raise ConfigError(f"invalid grid point {_describe_values(values)}: {err}") from None
        h = cfg.hash()
        if h in by_hash:
            raise ConfigError(
                f"invalid grid: the points {_describe_values(by_hash[h])} and "
                f"{_describe_values(values)} are the same configuration (hash {h})"
            )
        by_hash[h] = values
        out.append(Point(index, values, cfg, h))
    return out


def _describe_values(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in values.items())


# ------------------------------------------------------------------------------ results


@dataclass(frozen=True)
class PointResult:
    """The outcome of one point. ``status`` is ``finished`` (ran now), ``skipped`` (finished
    before), ``failed`` (both attempts failed; ``error`` is ``"Type: message"`` of the last) or
    ``interrupted`` (stopped by a signal; resumable). ``note`` says if the point resumed from a
    checkpoint or recovered from a failed first attempt. Metrics are ``None`` when unknown
    (failed point, or no jamming)."""

    index: int
    values: dict[str, Any]
    hash: str
    status: str
    attempts: int
    phi_J: float | None
    eps_J: float | None
    phi_final: float | None
    sigma_yy_over_E_final: float | None
    wall_time: float
    error: str
    path: pathlib.Path
    note: str = ""

    def row(self) -> dict[str, Any]:
        """The summary.csv row (plain values)."""
        return {
            "index": self.index,
            **self.values,
            **{c: getattr(self, c) for c in METRIC_COLUMNS},
        }


def summary_columns(keys: Iterable[str]) -> list[str]:
    """``index``, the grid keys, then :data:`METRIC_COLUMNS`."""
    return ["index", *keys, *METRIC_COLUMNS]


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, str):
        return value
    return json.dumps(value)


def write_summary(
    results: Sequence[PointResult | Point], path: str | os.PathLike[str], keys: Sequence[str]
) -> pathlib.Path:
    """Write ``summary.csv`` (atomically): one row per result, in the order given; a
    :class:`Point` without a result yet is written as ``pending``."""
    path = pathlib.Path(path)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(summary_columns(keys))
    for r in results:
        if isinstance(r, PointResult):
            row = r.row()
        else:
            row = {"index": r.index, **r.values, "hash": r.hash, "status": "pending"}
        writer.writerow([_fmt(row.get(c)) for c in summary_columns(keys)])
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(buf.getvalue())
    tmp.replace(path)
    return path


def read_summary(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of a summary.csv, as strings."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def comparable(
    summary: str | os.PathLike[str] | Sequence[PointResult] | Sequence[Mapping[str, Any]],
) -> list[dict[str, str]]:
    """A summary (a summary.csv path, its rows, or :func:`run_sweep` results) without what
    depends on the executor and the history: ``wall_time`` is dropped and ``skipped`` reads
    ``finished``. Two sweeps of the same grid give equal ``comparable`` summaries."""
    if isinstance(summary, (str, os.PathLike)):
        rows: Sequence[Mapping[str, Any]] = read_summary(summary)
    else:
        rows = [r.row() if isinstance(r, PointResult) else r for r in summary]
    out = []
    for row in rows:
        clean = {k: _fmt(v) if not isinstance(v, str) else v for k, v in row.items()}
        clean.pop("wall_time", None)
        if clean.get("status") == "skipped":
            clean["status"] = _FINISHED
        out.append(clean)
    return out


def describe(results: Sequence[PointResult], out: str | os.PathLike[str] | None = None) -> str:
    """A few lines for the terminal: counts by status, the summary file and each failure."""
    counts: dict[str, int] = {}
    for r in results:
        counts[r.status] = counts.get(r.status, 0) + 1
    parts = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    lines = [f"sweep: {len(results)} points ({parts})"]
    if out is not None:
        lines[0] += f"; summary in {pathlib.Path(out) / 'summary.csv'}"
    for r in results:
        if r.status == "failed":
            lines.append(f"  failed point {r.index} ({_describe_values(r.values)}): {r.error}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------ the worker

_THREADS: int | None = None


def _cores() -> int:
    """Cores this process may use (the affinity mask: a Slurm or PBS allocation)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _set_threads(n: int | None) -> int | None:
    """Size this process's native thread pool to ``n`` (once per process)."""
    global _THREADS
    if n is None or n < 1:
        return _THREADS
    if _THREADS is None:
        os.environ["RAYON_NUM_THREADS"] = str(n)
        from . import _core

        _THREADS = int(_core.init_threads(n))
    return _THREADS


#: In a process of the local pool: set by SIGINT (Ctrl-C reaches the whole process group) or
#: by a run it interrupted; the points not started yet then return at once.
_STOP = False
_IN_POOL = False


def _on_sigint(signum: int, frame: Any) -> None:
    global _STOP
    _STOP = True


def _init_pool_worker(threads: int) -> None:
    """Initializer of the local pool's processes: native threads, and SIGINT as a flag (a run
    in progress installs its own handler, which checkpoints and stops it)."""
    global _IN_POOL
    _IN_POOL = True
    signal.signal(signal.SIGINT, _on_sigint)
    _set_threads(threads)


def _dask_threads(hosts: Mapping[str, int]) -> int | None:
    """On a Dask worker: this host's cores over the Dask threads running on it."""
    try:
        from distributed import get_worker
        from distributed.comm import get_address_host

        worker = get_worker()
    except (ImportError, ValueError):
        return None
    busy = hosts.get(get_address_host(worker.address))
    if not busy:
        state = getattr(worker, "state", None)
        busy = getattr(worker, "nthreads", None) or getattr(state, "nthreads", None) or 1
    return max(1, _cores() // int(busy))


def _read_record(path: pathlib.Path) -> dict[str, Any]:
    """The point's status.json ({} if absent or unreadable)."""
    try:
        record = json.loads((path / "status.json").read_text())
    except (OSError, ValueError):
        return {}
    return record if isinstance(record, dict) else {}


def _read_status(path: pathlib.Path) -> str | None:
    status = _read_record(path).get("status")
    return None if status is None else str(status)


def _resumable(path: pathlib.Path, record: Mapping[str, Any]) -> bool:
    """Whether the run in ``path`` (its status record ``record``) resumes from its checkpoint:
    if it was running or interrupted, or if it failed after it started stepping (not during its
    set-up or while reading its checkpoint: ``steps`` is then unknown, and the retry starts from
    a clean directory). A run that failed while stepping is resumed in a later sweep too, not
    started again: the code is deterministic, so from the start it would only fail at the same
    step hours later, while a mended code goes on from the checkpoint (its log names the code
    each part was run with)."""
    from .simulation import CHECKPOINT

    if not ((path / "series.csv").exists() and (path / CHECKPOINT).exists()):
        return False
    return record.get("status") in ("running", "interrupted") or _failed_while_stepping(record)


def _failed_while_stepping(record: Mapping[str, Any]) -> bool:
    """Whether a point's status record says it failed after it started stepping, with a
    checkpoint written before the failure."""
    return (
        record.get("status") == "failed"
        and record.get("steps") is not None
        and int(record.get("checkpoint_outputs", 1)) > 0
    )


def _metrics(run: Any) -> dict[str, float | None]:
    """Φ_J and ε_J (:func:`~grancd.analysis.series_jamming_point`: read on the mobile wall, at
    ``analysis.jamming_threshold``), and the final Φ and top-plate σ_yy/E*."""
    from .analysis import series_jamming_point

    cfg = run.config
    s = run.series
    e_star = cfg.material.E_star
    stress = s["sigma_yy_top"] / e_star
    jp = series_jamming_point(s, e_star, cfg.analysis.jamming_threshold)
    return {
        "phi_J": None if jp is None else jp.phi,
        "eps_J": None if jp is None else jp.strain,
        "phi_final": float(s["phi"][-1]),
        "sigma_yy_over_E_final": float(stress[-1]),
    }


def _point_json(info: Mapping[str, Any]) -> str:
    """The point.json of a point's directory: its index, hash and grid values."""
    return json.dumps(
        {"index": info["index"], "hash": str(info["hash"]), "values": info["values"]}, indent=2
    )


def _write_if_changed(path: pathlib.Path, text: str) -> None:
    try:
        if path.read_text() == text:
            return
    except OSError:
        pass
    path.write_text(text)


def run_point(
    cfg_text: str,
    point_dir: str,
    info: Mapping[str, Any],
    attempt: int = 1,
    threads: int | Mapping[str, int] | None = None,
) -> dict[str, Any]:
    """Run (or skip, or resume) one point in ``point_dir``; never raises for a failed run.

    A pure function of plain values, so it pickles to a process pool or a Dask worker:
    ``cfg_text`` is the configuration as TOML, ``info`` holds ``index``, ``hash`` and
    ``values`` (written to ``point.json``), ``attempt`` is 1 or 2 (2 resumes from the last
    checkpoint of a run that failed while stepping, else starts from a clean directory),
    ``threads`` the native thread count (an int, or on Dask ``{host: Dask threads
    on it}``). Returns a dict with ``status`` (``skipped``, ``finished``, ``failed`` or
    ``interrupted``), ``attempts``, the metrics, ``wall_time``, ``error`` and ``note``."""
    global _STOP
    t0 = time.perf_counter()
    if _STOP:
        return {
            **_empty_metrics(),
            "status": "interrupted",
            "attempts": attempt,
            "error": "not started: the sweep was interrupted",
            "note": "",
            "wall_time": 0.0,
        }
    _set_threads(_dask_threads(threads) if isinstance(threads, Mapping) else threads)
    from . import simulation

    path = pathlib.Path(point_dir)
    expected = str(info["hash"])
    point_json = _point_json(info)
    result: dict[str, Any] = {"attempts": attempt, "error": "", "note": ""}
    record = _read_record(path)
    status = record.get("status")
    if status == _FINISHED:  # never deleted: hours of results are not thrown away unasked
        try:
            finished = _finished_metrics(path, expected)
        except ConfigError as err:
            return {
                **result,
                **_empty_metrics(),
                "status": "failed",
                "error": _one_line(str(err)),
                "wall_time": time.perf_counter() - t0,
            }
        _write_if_changed(path / "point.json", point_json)
        return {**result, **finished, "wall_time": time.perf_counter() - t0}
    resumable = _resumable(path, record)
    previous_error = ""
    if not resumable and path.exists():
        if attempt > 1 and (path / "error.txt").exists():
            previous_error = (path / "error.txt").read_text()
        shutil.rmtree(path)
    path.mkdir(parents=True, exist_ok=True)
    _write_if_changed(path / "point.json", point_json)
    if previous_error:
        (path / "error.txt").write_text(previous_error)
    try:
        cfg = Config.loads(cfg_text)
        if resumable:
            progress = record.get("checkpoint_outputs", record.get("outputs", "?"))
            result["note"] = f"resumed from its checkpoint at output {progress}"
            run = simulation.resume(path)
        else:
            run = simulation.Simulation(cfg, path).run()
        metrics = _metrics(run)
    except simulation.Interrupted as err:
        _STOP = _STOP or _IN_POOL
        wall = time.perf_counter() - t0
        return {
            **result,
            **_empty_metrics(),
            "status": "interrupted",
            "error": str(err),
            "wall_time": wall,
        }
    except Exception as err:  # any failure of the run is recorded, not raised
        message = _one_line(f"{type(err).__name__}: {err}")
        with open(path / "error.txt", "a") as f:
            f.write(f"attempt {attempt}: {message}\n")
            f.write("".join(traceback.format_exception(err)) + "\n")
        wall = time.perf_counter() - t0
        return {
            **result,
            **_empty_metrics(),
            "status": "failed",
            "error": message,
            "wall_time": wall,
        }
    wall = time.perf_counter() - t0
    (path / "metrics.json").write_text(
        json.dumps({**metrics, "attempts": attempt, "wall_time": wall, "note": result["note"]})
    )
    return {**result, **metrics, "status": _FINISHED, "wall_time": wall}


def _finished_metrics(path: pathlib.Path, expected: str) -> dict[str, Any]:
    """The summary fields of the finished run in ``path`` (status ``skipped``, its attempts
    and metrics); a ConfigError saying why if it is not a usable finished run of the
    configuration hash ``expected``."""
    from . import simulation

    try:
        run = simulation.load(path)
        if run.config.hash() != expected:
            raise ConfigError(f"it holds another configuration (hash {run.config.hash()})")
        metrics_file = path / "metrics.json"  # absent if run by `grancd run`
        stored = json.loads(metrics_file.read_text()) if metrics_file.exists() else {}
        return {**_metrics(run), "status": "skipped", "attempts": int(stored.get("attempts", 1))}
    except (OSError, ValueError, GrancdError) as err:
        raise ConfigError(
            f"the finished run in {str(path)!r} cannot be used ({_one_line(str(err))}); it is "
            "kept: move it away to run the point again"
        ) from err


def _left_as_is(path: pathlib.Path, info: Mapping[str, Any]) -> dict[str, Any] | None:
    """The summary fields of a point a sweep with ``only`` does not run: a usable finished run
    is ``skipped`` with its metrics (and gets its point.json, as a skipped point does), an
    unusable one ``failed``; one stopped (or left ``running`` by a process that died) is
    ``interrupted``, one that failed ``failed``, with the reason its status gives; ``None``
    (``pending``) if it never started."""
    record = _read_record(path)
    status = record.get("status")
    if status == _FINISHED:
        try:
            finished = _finished_metrics(path, str(info["hash"]))
        except ConfigError as err:
            return {**_empty_metrics(), "status": "failed", "attempts": 0, "error": str(err)}
        _write_if_changed(path / "point.json", _point_json(info))
        return finished
    if status not in ("running", "interrupted", "failed"):
        return None
    return {
        **_empty_metrics(),
        "status": "failed" if status == "failed" else "interrupted",
        "attempts": 0,
        "error": _one_line(str(record.get("reason", ""))),
    }


def _empty_metrics() -> dict[str, None]:
    return dict.fromkeys(("phi_J", "eps_J", "phi_final", "sigma_yy_over_E_final"))


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _shorten(text: str, width: int = 160) -> str:
    return text if len(text) <= width else text[: width - 1] + "…"


# ------------------------------------------------------------------------------ executors


class _Pool:
    """The local process pool (spawn), recreated if a worker dies."""

    def __init__(self, workers: int, threads: int) -> None:
        self.workers, self.threads = workers, threads
        self.executor = self._make()

    def _make(self) -> Any:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_pool_worker,
            initargs=(self.threads,),
        )

    def submit(self, fn: Callable[..., Any], *args: Any, key: str) -> Any:
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self.executor.submit(fn, *args, self.threads)
        except BrokenProcessPool:
            self.executor.shutdown(wait=False, cancel_futures=True)
            self.executor = self._make()
            return self.executor.submit(fn, *args, self.threads)

    def wait(self, futures: Iterable[Any]) -> set[Any]:
        from concurrent.futures import FIRST_COMPLETED, wait

        return set(wait(futures, return_when=FIRST_COMPLETED).done)

    def interrupt(self, pending: Iterable[Any]) -> bool:
        """Ctrl-C: cancel what has not started and pass SIGINT on to the workers (their runs
        checkpoint and return within an output); True: the pending futures will complete."""
        for fut in pending:
            fut.cancel()
        for proc in list(getattr(self.executor, "_processes", {}).values()):
            try:
                os.kill(proc.pid, signal.SIGINT)
            except (OSError, AttributeError, TypeError):
                pass
        return True

    def close(self, cancel: bool = False, pending: Iterable[Any] = ()) -> None:
        self.executor.shutdown(wait=not cancel, cancel_futures=cancel)


class _Dask:
    """A Dask distributed client (made from an address or a cluster, or given)."""

    def __init__(self, scheduler: Any) -> None:
        try:
            import distributed
        except ImportError:
            raise GrancdError(
                f"--scheduler {scheduler!r} needs Dask distributed: pip install "
                '"grancd[cluster]" (or pip install distributed)'
            ) from None
        self.distributed = distributed
        if isinstance(scheduler, distributed.Client):
            self.client, self.owned = scheduler, False
        else:
            address = getattr(scheduler, "scheduler_address", scheduler)
            if not isinstance(address, str) or "://" not in address:
                raise ConfigError(
                    f"invalid value for `--scheduler`: {scheduler!r} (allowed: a Dask scheduler "
                    "address tcp://HOST:PORT, a distributed.Client or a cluster)"
                )
            try:
                self.client = distributed.Client(address, timeout="30s")
            except OSError as err:
                raise GrancdError(f"cannot reach the Dask scheduler at {address}: {err}") from None
            self.owned = True
        self.hosts = self._hosts()

    def _hosts(self) -> dict[str, int]:
        """Dask threads per host, for the native thread count of each worker."""
        from distributed.comm import get_address_host

        sig = inspect.signature(self.client.scheduler_info).parameters
        kw = {"n_workers": -1} if "n_workers" in sig else {}
        hosts: dict[str, int] = {}
        for address, w in self.client.scheduler_info(**kw)["workers"].items():
            host = get_address_host(address)
            hosts[host] = hosts.get(host, 0) + int(w.get("nthreads", 1))
        return hosts

    def submit(self, fn: Callable[..., Any], *args: Any, key: str) -> Any:
        return self.client.submit(fn, *args, self.hosts, key=key, pure=False, retries=0)

    def wait(self, futures: Iterable[Any]) -> set[Any]:
        return set(self.distributed.wait(list(futures), return_when="FIRST_COMPLETED").done)

    def interrupt(self, pending: Iterable[Any]) -> bool:
        """Ctrl-C: cancel the points not finished (a point already running on a worker runs
        to its end there; a later sweep skips it)."""
        self.client.cancel(list(pending))
        return False

    def close(self, cancel: bool = False, pending: Iterable[Any] = ()) -> None:
        if cancel and pending:
            self.client.cancel(list(pending))
        if self.owned:
            self.client.close()


def check_pool(workers: int | None, scheduler: Any) -> None:
    """Refuse a local pool size that is not a positive integer, or one given with a Dask
    cluster (which has its own workers)."""
    bad = isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    if workers is not None and bad:
        raise ConfigError(f"invalid value for `--workers`: {workers!r} (allowed: integer >= 1)")
    if workers is not None and scheduler is not None:
        raise ConfigError(
            "invalid value for `--workers`: it sizes the local process pool; a Dask cluster "
            "(`--scheduler`) has its own workers"
        )


def run_sweep(
    spec: SweepSpec,
    scheduler: Any = None,
    workers: int | None = None,
    progress: bool = False,
    only: Sequence[int] | None = None,
) -> list[PointResult]:
    """Run every point of ``spec`` not finished yet and write ``OUT/summary.csv``; returns the
    results in grid order.

    ``only`` (grid indices) runs just those points, submitted in that order (on the local pool
    with one worker, one after the other in that order; a retry goes to the back of the queue);
    only they are returned. The others are not run, and summary.csv lists them as they were
    left: ``skipped`` if finished, ``interrupted`` or ``failed`` as their status says, else
    ``pending``.

    ``scheduler`` ``None`` runs on a local process pool (spawn) of ``workers`` processes
    (default: the cores, at most one per point to run), each with ``max(1, cores // workers)``
    native threads; ``"tcp://HOST:PORT"`` (or a ``distributed.Client``, or a cluster object
    with ``scheduler_address``) runs on that Dask cluster. A failed point is retried once, from
    its last checkpoint if it failed while stepping, else from a clean directory.
    ``progress`` prints a line per point to stderr. Ctrl-C stops the sweep
    (:class:`~grancd.simulation.Interrupted`); running it again continues it."""
    from .simulation import Interrupted

    check_pool(workers, scheduler)
    pts = points(spec)
    if only is not None:
        unknown = [i for i in only if not 0 <= i < len(pts)]
        if unknown or len(set(only)) != len(only):
            raise ConfigError(
                f"invalid value for `only`: {list(only)!r} (allowed: distinct grid indices "
                f"0 to {len(pts) - 1})"
            )
    keys = spec.keys
    out_dir = spec.out.resolve()  # workers elsewhere need absolute paths
    root = out_dir / "points"
    root.mkdir(parents=True, exist_ok=True)
    summary = out_dir / "summary.csv"
    slots: list[PointResult | Point] = list(pts)
    wall: dict[int, float] = {}
    done = 0

    def job(p: Point) -> tuple[str, str, dict[str, Any]]:
        info = {"index": p.index, "hash": p.hash, "values": p.values}
        return p.config.dumps(), str(root / p.hash), info

    def result_of(p: Point, out: dict[str, Any], wall_time: float) -> PointResult:
        return PointResult(
            index=p.index,
            values=p.values,
            hash=p.hash,
            status=out["status"],
            attempts=int(out["attempts"]),
            phi_J=out.get("phi_J"),
            eps_J=out.get("eps_J"),
            phi_final=out.get("phi_final"),
            sigma_yy_over_E_final=out.get("sigma_yy_over_E_final"),
            wall_time=wall_time,
            error=out.get("error", ""),
            path=root / p.hash,
            note=out.get("note", ""),
        )

    def record(p: Point, out: dict[str, Any]) -> None:
        nonlocal done
        wall[p.index] = wall.get(p.index, 0.0) + float(out.get("wall_time", 0.0))
        result = result_of(p, out, wall[p.index])
        slots[p.index] = result
        done += 1
        if progress:
            extra = f": {_shorten(result.error)}" if result.error else ""
            extra += f" ({_shorten(result.note)})" if result.note and not result.error else ""
            print(
                f"[{done}/{len(selected)}] point {p.index} {result.status} "
                f"({_describe_values(p.values)}) in {result.wall_time:.1f} s{extra}",
                file=sys.stderr,
                flush=True,
            )

    todo = []
    selected = pts if only is None else [pts[i] for i in only]
    for p in selected:  # finished points are skipped here, without starting any executor
        if _read_status(root / p.hash) == _FINISHED:
            out = run_point(*job(p))
            if out["status"] == "skipped":
                record(p, out)
                continue
        todo.append(p)
    if only is not None:  # the others are not run; summary.csv says how they were left
        for p in pts:
            if p.index not in only:
                left = _left_as_is(root / p.hash, job(p)[2])
                if left is not None:
                    slots[p.index] = result_of(p, left, 0.0)
    write_summary(slots, summary, keys)
    if todo:
        if scheduler is None:
            n = min(workers or _cores(), len(todo))
            executor: _Pool | _Dask = _Pool(n, max(1, _cores() // n))
        else:
            executor = _Dask(scheduler)
        pending: dict[Any, tuple[Point, int]] = {}
        notes: dict[int, str] = {}

        def submit(p: Point, attempt: int) -> None:
            key = f"grancd-point-{p.index}-{p.hash}-a{attempt}-{uuid.uuid4().hex[:8]}"
            pending[executor.submit(run_point, *job(p), attempt, key=key)] = (p, attempt)

        def collect(fut: Any, attempt: int) -> dict[str, Any]:
            try:
                return dict(fut.result())
            except CancelledError:
                error = "not started: the sweep was interrupted"
                status = "interrupted"
            except Exception as err:  # the worker died or the task was lost
                error = _one_line(f"{type(err).__name__}: {err}")
                status = "failed"
            return {**_empty_metrics(), "status": status, "attempts": attempt, "error": error}

        try:
            for p in todo:
                submit(p, 1)
            while pending:
                for fut in executor.wait(pending):
                    p, attempt = pending.pop(fut)
                    out = collect(fut, attempt)
                    if out["status"] == "failed" and attempt == 1:
                        wall[p.index] = wall.get(p.index, 0.0) + float(out.get("wall_time", 0))
                        notes[p.index] = f"attempt 1 failed: {out['error']}"
                        if progress:
                            print(
                                f"point {p.index} ({_describe_values(p.values)}) failed, "
                                f"retrying: {_shorten(out['error'])}",
                                file=sys.stderr,
                                flush=True,
                            )
                        submit(p, 2)
                        continue
                    if p.index in notes and out["status"] == _FINISHED and not out.get("note"):
                        out = {**out, "note": notes[p.index]}
                    record(p, out)
                    write_summary(slots, summary, keys)
        except KeyboardInterrupt:
            interrupted = True
            if executor.interrupt(pending):
                try:  # the runs in progress checkpoint and stop within an output
                    for fut, (p, attempt) in list(pending.items()):
                        out = collect(fut, attempt)
                        del pending[fut]
                        record(p, out)
                except KeyboardInterrupt:
                    pass
        else:
            interrupted = False
        finally:  # also on an error of the executor itself: stop what is still queued
            executor.close(cancel=bool(pending), pending=list(pending))
        if interrupted:
            write_summary(slots, summary, keys)
            complete = sum(
                isinstance(r, PointResult) and r.status in (_FINISHED, "skipped") for r in slots
            )
            raise Interrupted(
                f"sweep stopped; {complete} of {len(pts)} points complete. Run it again to "
                "continue (finished points are skipped, interrupted ones resume)"
            )
    write_summary(slots, summary, keys)
    results = [r for r in slots if isinstance(r, PointResult)]
    if only is None:
        assert len(results) == len(pts)
        return results
    return [r for r in results if r.index in only]
