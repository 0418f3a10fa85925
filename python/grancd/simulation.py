"""The compaction driver: a configuration in, a run directory out (docs/method.md#outputs).

``Simulation(cfg, out).run()`` generates and meshes the packing, advances the native system
from output to output (one output every ``Config.steps_per_output()`` whole time steps, the
nearest to ``output.every`` metres of wall travel), measures the observables, and writes as it
goes: ``series.csv``,
``results.h5`` (flushed at every output), VTU frames with ``frames.pvd``, ``log.txt`` and an
atomic checkpoint. ``grancd.resume(dir)`` continues an interrupted run; the series it ends with is
the one an uninterrupted run writes, number for number.

How a run ends, in ``status.json`` and ``log.txt``:

* ``finished``: a stop criterion is met. The checkpoint of that output is written before the run
  is recorded as finished, and a resumed run checks the stop criteria before stepping, so a run
  killed in between is finished by ``resume`` without a further output.
* ``failed``: any exception (a :class:`~grancd.SolverError` naming the particle and element
  or contact, a :class:`~grancd.ConfigError` found once the packing is meshed, such as
  ``loading.stop_phi`` at or below the initial Φ, or anything else), with the reason; or
  ``loading.max_strain`` reached before the stop criteria (:class:`StopNotReached`). The last
  checkpoint and every output written are kept.
* ``interrupted``: SIGINT or SIGTERM (after the checkpoint of the current output) or a
  KeyboardInterrupt during set-up; ``resume`` continues it.
"""

from __future__ import annotations

import collections
import csv
import gzip
import json
import os
import pathlib
import re
import signal
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from . import digest
from ._core import __version__
from .config import Config, _toml
from .dynamics import ContactSystem
from .errors import ConfigError, GrancdError
from .io import write_frame, write_pvd
from .observe import State, measure, non_affine_mean
from .packing import Packing
from .provenance import provenance

#: Columns of series.csv, in order (SI units, stresses positive in compression).
#: Version of the meaning of the series columns. 2: an output every whole number of steps; the
#: wall stresses are the wall impulses over the output interval divided by its duration;
#: ``newton_iterations`` and ``nlgs_sweeps`` are sums and ``max_penetration`` the maximum over
#: the interval's steps (1: those of the output's last step, which landed the output exactly).
#: 3: ``max_penetration`` is measured on the end-of-step geometry, re-detected (2: linearised
#: on the step's detection geometry); new columns ``new_penetration`` (the deepest increase in
#: one step), ``rejected_steps``, ``unguarded_steps`` and the energy budget of the interval
#: (``wall_work`` … ``energy_residual``, J/m; see :data:`ENERGY_COLUMNS`).
SERIES_FORMAT = 3

#: Past jamming a run is taken as quasi-static while its kinetic energy stays below this
#: fraction of its elastic energy, and while its top and bottom wall stresses agree within
#: ``QUASI_STATIC_WALL_MISMATCH``: it warns when either is first exceeded, and the study's
#: reports count the outputs beyond (:func:`grancd.analysis.quasi_static`).
QUASI_STATIC_KINETIC_RATIO = 1e-3
QUASI_STATIC_WALL_MISMATCH = 0.05

#: Energy budget columns of series.csv: sums over the output interval (J per metre of
#: thickness): wall_work + external_work = ΔE_kin + ΔE_el + the four dissipations + the
#: residual (what Newton left unsolved), with ΔE the change of ``kinetic_energy`` and
#: ``elastic_energy`` since the previous output.
ENERGY_COLUMNS = [
    "wall_work",
    "external_work",
    "friction_dissipation",
    "normal_dissipation",
    "impact_dissipation",
    "numerical_dissipation",
    "energy_residual",
]

SERIES_COLUMNS = [
    "output",
    "step",
    "time",
    "dt",
    "wall_displacement",
    "strain",
    "phi",
    "sigma_yy_top",
    "sigma_yy_bottom",
    "sigma_xx_left",
    "sigma_xx_right",
    "z",
    "z_walls",
    "z_no_rattlers",
    "n_rattlers",
    "n_contacts",
    "newton_iterations",
    "nlgs_sweeps",
    "max_penetration",
    "new_penetration",
    "rejected_steps",
    "unguarded_steps",
    "kinetic_energy",
    "elastic_energy",
    "stress_balance",
    "love_weber_error",
    "non_affine",
    *ENERGY_COLUMNS,
]

CHECKPOINT = "checkpoint/state.npz"
#: Compute time spent on a run, summed over the sessions that made it (see :class:`_RunClock`).
TIMING = "timing.json"

#: ``on_output(system, state)`` of :meth:`Simulation.run`: called after each output is written.
OnOutput = Callable[[ContactSystem, State], None]


class _RunClock:
    """Wall and CPU seconds a run has cost, summed over its sessions (a resumed run adds to
    them), written to ``timing.json`` with every checkpoint and at the end. Work done after the
    last checkpoint of a stopped session is redone on resume and counted once; a paused process
    (SIGSTOP) adds wall time but no CPU time. Not part of the run's results: it alone differs
    between a resumed and an uninterrupted run."""

    def __init__(self, out: pathlib.Path, resumed: bool) -> None:
        self.path = out / TIMING
        base: dict[str, Any] = {}
        if resumed and self.path.exists():
            try:
                base = json.loads(self.path.read_text())
            except ValueError:
                base = {}
        self.wall = float(base.get("wall_seconds", 0.0))
        self.cpu = float(base.get("cpu_seconds", 0.0))
        self.sessions = int(base.get("sessions", 0)) + 1
        self.t0_wall, self.t0_cpu = time.perf_counter(), time.process_time()

    def write(self, outputs: int) -> None:
        payload = {
            "wall_seconds": self.wall + time.perf_counter() - self.t0_wall,
            "cpu_seconds": self.cpu + time.process_time() - self.t0_cpu,
            "sessions": self.sessions,
            "outputs": outputs,
        }
        tmp = self.path.with_name(TIMING + ".tmp")
        tmp.write_text(json.dumps(payload, indent=2))
        tmp.replace(self.path)


class Interrupted(GrancdError):
    """The run was stopped by a signal; its checkpoint is complete and it can be resumed."""


class StopNotReached(GrancdError):
    """The run reached ``loading.max_strain`` without meeting its stop criteria; it is recorded
    as ``failed`` with its outputs and the checkpoint of its last output."""


#: Private test hook: ``GRANCD_CRASH_AT="name:k"`` kills the process (SIGKILL) the k-th time it
#: passes the crash point ``name``, or with ``"*:k"`` the k-th crash point of any name. The points
#: sit between the writes of a run (config, packing, series, results, digest, frame, checkpoint,
#: status,
#: final_frame, figure), so a test can kill a run at each phase of its input/output,
#: deterministically.
_CRASH_AT = "GRANCD_CRASH_AT"
_crash_counts: collections.Counter[str] = collections.Counter()


def _crash_point(name: str) -> None:
    spec = os.environ.get(_CRASH_AT)
    if not spec:
        return
    target, _, k = spec.rpartition(":")
    _crash_counts[name] += 1
    _crash_counts["*"] += 1
    if target in (name, "*") and _crash_counts[target] == int(k):
        os.kill(os.getpid(), signal.SIGKILL)


@dataclass
class Run:
    """A finished (or stopped) run: its directory, configuration and per-output series."""

    path: pathlib.Path
    config: Config
    series: dict[str, NDArray[np.float64]]
    status: str

    def __len__(self) -> int:
        return len(self.series["time"])


def load(path: str | os.PathLike[str]) -> Run:
    """Read a run directory written by :class:`Simulation`."""
    path = pathlib.Path(path)
    cfg = Config.from_toml(path / "config.toml")
    status = json.loads((path / "status.json").read_text())["status"]
    return Run(path, cfg, read_series(path / "series.csv"), status)


#: Seconds a run, or a reader, waits for results.h5 while another process holds its lock.
RESULTS_LOCK_WAIT = 120.0


def open_results(path: str | os.PathLike[str], mode: str = "r", wait: float | None = None) -> Any:
    """The HDF5 file ``path`` opened in ``mode``, waiting up to ``wait`` seconds (default
    :data:`RESULTS_LOCK_WAIT`) while another process holds its lock: a run appends to its
    results.h5 at every output, and analyses, plots and exports read it meanwhile; neither may
    make the other fail."""
    import h5py

    deadline = time.monotonic() + (RESULTS_LOCK_WAIT if wait is None else wait)
    while True:
        try:
            return h5py.File(path, mode)
        except BlockingIOError:
            if time.monotonic() >= deadline:
                raise
            time.sleep(0.25)


def csv_file(path: str | os.PathLike[str]) -> pathlib.Path | None:
    """``path``, or else its gzipped copy ``path.gz`` (as an export keeps it), or ``None``."""
    path = pathlib.Path(path)
    for candidate in (path, path.with_name(path.name + ".gz")):
        if candidate.is_file():
            return candidate
    return None


def open_csv(path: str | os.PathLike[str]) -> IO[str]:
    """Open the CSV file ``path`` (or its ``.gz``, see :func:`csv_file`) for reading."""
    found = csv_file(path)
    if found is None:
        raise FileNotFoundError(f"{path} (nor {path}.gz)")
    if found.suffix == ".gz":
        return gzip.open(found, "rt", newline="")
    return open(found, newline="")


def read_series(path: pathlib.Path) -> dict[str, NDArray[np.float64]]:
    with open_csv(path) as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    data = np.array(body, dtype=np.float64).reshape(len(body), len(header))
    return {name: data[:, k] for k, name in enumerate(header)}


def _format_row(values: list[float]) -> str:
    return ",".join(repr(float(v)) for v in values) + "\n"


class _SignalGuard:
    """Turns SIGINT and SIGTERM into a flag checked between outputs (the native step finishes
    first), so the run can write its checkpoint before stopping."""

    def __init__(self) -> None:
        self.received: int | None = None

    @contextmanager
    def installed(self) -> Iterator[_SignalGuard]:
        previous = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, self._handle)
        except ValueError:  # not the main thread: signals stay with the caller
            previous = {}
        try:
            yield self
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def _handle(self, signum: int, frame: Any) -> None:
        self.received = signum


class Simulation:
    """A compaction run of configuration ``cfg`` writing into directory ``out``."""

    def __init__(
        self, cfg: Config, out: str | os.PathLike[str], *, progress_log_every: float = 300.0
    ) -> None:
        self.cfg = cfg
        self.out = pathlib.Path(out)
        #: Seconds between the progress lines of log.txt.
        self.progress_log_every = progress_log_every
        self._maps_done: set[float] = set()
        # What a failure record names: the system, the outputs written, the last checkpoint.
        self._system: ContactSystem | None = None
        self._outputs = 0
        self._checkpointed = 0
        self._digest: digest.Recorder | None = None
        # False once a run continues without the results.h5 of its earlier outputs (restored
        # from an export): it then keeps its digest alone, rather than a partial results.h5.
        self._keep_results = True

    # -- setup ----------------------------------------------------------------------------
    def _build(self, packing: Packing) -> ContactSystem:
        return self.cfg.build_system(packing)

    def _log(self, message: str) -> None:
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        with open(self.out / "log.txt", "a") as f:
            f.write(f"{stamp} {message}\n")

    def _set_status(self, status: str, **extra: Any) -> None:
        payload = {"status": status, **extra}
        tmp = self.out / "status.json.tmp"
        tmp.write_text(json.dumps(payload, indent=2))
        tmp.replace(self.out / "status.json")
        _crash_point("status")

    @contextmanager
    def _end_recorded(self) -> Iterator[None]:
        """Record in status.json and log.txt an end that escapes the loop: ``interrupted`` for
        a KeyboardInterrupt, ``failed`` with the reason for any other exception."""
        try:
            yield
        except (Interrupted, StopNotReached):
            raise  # recorded where they are raised
        except KeyboardInterrupt:
            self._log("stopped by KeyboardInterrupt")
            self._set_status("interrupted", reason="KeyboardInterrupt", outputs=self._outputs)
            raise
        except BaseException as err:
            self._record_failure(err)
            raise

    def _min_contacts(self) -> int:
        return self.cfg.rattler_min_contacts

    # -- running --------------------------------------------------------------------------
    def run(self, progress: bool = False, on_output: OnOutput | None = None) -> Run:
        """Run from the initial packing. The output directory must not hold a run already
        (use :func:`resume` to continue one). ``on_output(system, state)``, if given, is called
        after each output is written (benchmarks read ``system.totals()`` there)."""
        if (self.out / "series.csv").exists():
            raise ConfigError(
                f"invalid value for `out`: {str(self.out)!r} already holds a run "
                "(allowed: a new or empty directory; use `grancd resume` to continue it)"
            )
        self.out.mkdir(parents=True, exist_ok=True)
        self._clock = _RunClock(self.out, resumed=False)
        if self.cfg.output.frames:
            (self.out / "frames").mkdir(exist_ok=True)
        (self.out / "checkpoint").mkdir(exist_ok=True)
        with self._end_recorded():
            threads = self._init_threads()
            self._resolved_config(threads)
            packing = self.cfg.make_packing()
            np.savez(self.out / "packing.npz", **_packing_arrays(packing))
            _crash_point("packing")
            system = self._build(packing)
            width, height = packing.box
            mesh_phi = float(system.particle_areas().sum()) / (width * height)
            self._log(
                f"grancd {__version__}: {packing.n} particles, phi0 = {mesh_phi:.6f} (meshes; "
                f"the disks' phi = {packing.phi:.6f}), box {width:.6g} x {height:.6g} m, config "
                f"hash {self.cfg.hash()}"
            )
            if packing.cleaning is not None:
                self._log(f"particles cleaned: {packing.cleaning.describe()}")
            with open(self.out / "series.csv", "w") as f:
                f.write(",".join(SERIES_COLUMNS) + "\n")
            self._digest = digest.Recorder.start(self.out)
            progress_state = {"output": 0, "frames": [], "rows": 0, "previous_displacement": 0.0}
            return self._loop(system, packing, progress_state, None, progress, on_output)

    def resume(self, progress: bool = False) -> Run:
        """Continue the run in ``out`` from its last checkpoint (a run stopped before its first
        checkpoint, during its set-up, has nothing to continue: it is started again)."""
        ckpt = self.out / CHECKPOINT
        if not ckpt.exists():
            if not (self.out / "config.toml").exists():
                raise ConfigError(
                    f"invalid value for `dir`: {str(self.out)!r} has no checkpoint "
                    "(allowed: a run directory written by grancd run)"
                )
            self._log("resumed without a checkpoint (stopped during its set-up): starting again")
            for name in ("series.csv", "results.h5", *digest.FILES):
                (self.out / name).unlink(missing_ok=True)
            return self.run(progress)
        self._clock = _RunClock(self.out, resumed=True)
        with self._end_recorded():
            # Before anything native runs: the pool can be sized once per process.
            threads = self._init_threads()
            with np.load(self.out / "packing.npz") as f:
                packing = _packing_from_arrays(dict(f))
            system = self._build(packing)
            with np.load(ckpt) as f:
                arrays = dict(f)
            progress_state = json.loads(bytes(arrays.pop("progress")).decode())
            self._outputs = self._checkpointed = int(progress_state["output"])
            previous = arrays.pop("previous_positions")
            recorder_state = {k: arrays.pop(k) for k in digest.STATE_KEYS if k in arrays}
            self._maps_done = set(progress_state.get("maps_done", []))
            outputs = int(progress_state["output"])
            # before the digest: a checkpoint without it replays results.h5, which must be whole
            self._truncate_results(outputs)
            self._resume_digest(recorder_state, outputs)
            system.set_state_all(arrays)
            _truncate_csv(self.out / "series.csv", progress_state["rows"])
            # a point may go on with another build than the one that started it (config.toml
            # records only that one), so each session names the code that continued it
            now = provenance()
            self._log(
                f"resumed at output {progress_state['output']} (step {system.step}) on "
                f"{threads} native threads, grancd {now['grancd_version']} at "
                f"{now['source_commit']}"
            )
            return self._loop(system, packing, progress_state, previous, progress)

    def _resume_digest(self, state: dict[str, NDArray[Any]], outputs: int) -> None:
        """Take up the digest where the checkpoint left it (one written before checkpoints
        kept it is rebuilt from results.h5); without results.h5, go on with the digest alone."""
        results = self.out / "results.h5"
        if state:
            self._digest = digest.Recorder.resume(self.out, state, outputs)
        elif results.exists():  # replay reads outputs < `outputs` only; resume truncates
            self._digest = digest.Recorder.replay(results, self.out, outputs)
        else:
            raise ConfigError(
                f"invalid value for `dir`: {str(self.out)!r} has neither results.h5 nor a "
                "checkpoint that keeps the digest (allowed: a run directory written by grancd "
                "run, or restored from an export)"
            )
        if not results.exists() and self._keep_results:
            self._keep_results = False
            self._log(
                f"results.h5 holds none of outputs 0-{outputs - 1} (restored from an export): "
                "going on with the digest alone, without results.h5"
            )

    def _init_threads(self) -> int:
        """Size the native thread pool from ``output.threads``; say so if it already ran with
        another size (it can be sized once per process)."""
        from . import _core

        requested = self.cfg.output.threads
        actual = _core.init_threads(requested)
        if requested > 0 and actual != requested:
            self._log(
                f"warning: output.threads = {requested} requested, but this process already "
                f"runs {actual} native threads (set RAYON_NUM_THREADS before the first run)"
            )
        return actual

    def _resolved_config(self, threads: int) -> None:
        meta = {
            **provenance(),
            "threads": threads,
            "config_hash": self.cfg.hash(),
            "series_format": SERIES_FORMAT,
        }
        text = "# resolved configuration written by grancd\n"
        text += "".join(f"# {k} = {v}\n" for k, v in meta.items())
        text += self.cfg.dumps()
        tmp = self.out / "config.toml.tmp"
        tmp.write_text(text)
        tmp.replace(self.out / "config.toml")
        _crash_point("config")

    def _end_reason(self, state: State) -> tuple[str, str] | None:
        """``("finished", why)`` if a stop criterion is met, ``("failed", why)`` if the strain
        reached ``loading.max_strain`` first, else ``None``."""
        stop = self._stop_reason(state)
        if stop is not None:
            return "finished", stop
        loading = self.cfg.loading
        if state.strain >= loading.max_strain:
            return "failed", (
                f"stop_phi not reached by max_strain: phi {state.phi:.6f} < stop_phi "
                f"{loading.stop_phi} at strain {state.strain:.6f} >= max_strain "
                f"{loading.max_strain}"
            )
        return None

    def _stop_reason(self, state: State) -> str | None:
        loading = self.cfg.loading
        if loading.stop_phi is not None and state.phi >= loading.stop_phi:
            return f"phi {state.phi:.6f} >= stop_phi {loading.stop_phi}"
        if loading.stop_strain is not None and state.strain >= loading.stop_strain:
            return f"strain {state.strain:.6f} >= stop_strain {loading.stop_strain}"
        if (
            loading.stop_wall_displacement is not None
            and state.wall_displacement >= loading.stop_wall_displacement * (1 - 1e-12)
        ):
            return f"wall displacement >= stop_wall_displacement {loading.stop_wall_displacement}"
        return None

    def _loop(
        self,
        system: ContactSystem,
        packing: Packing,
        progress_state: dict[str, Any],
        previous: NDArray[np.float64] | None,
        progress: bool,
        on_output: OnOutput | None = None,
    ) -> Run:
        cfg = self.cfg
        height0 = packing.box[1]
        e_star = cfg.material().E_star
        steps_per_output = cfg.steps_per_output()
        guard = _SignalGuard()
        output = int(progress_state["output"])
        self._system, self._outputs, self._checkpointed = system, output, output
        frames: list[tuple[float, str]] = [tuple(x) for x in progress_state["frames"]]
        if previous is None or previous.size == 0:
            previous = _all_positions(system)
        previous_displacement = float(progress_state.get("previous_displacement", 0.0))
        jammed_warned = kinetic_warned = False
        bar = _Progress(cfg, self._log, terminal=progress, log_every=self.progress_log_every)
        end: tuple[str, str] | None = None
        with guard.installed(), bar:
            system.take_interval()  # outputs stand for the steps since the previous one
            if output == 0:
                state = measure(system, height0, self._min_contacts())
                cfg.loading.check_stop_phi(state.phi)
                self._write_output(system, state, output, previous, 0.0, frames, None, None)
                if on_output is not None:
                    on_output(system, state)
                previous = _all_positions(system)
                previous_displacement = state.wall_displacement
                progress_state = self._checkpoint(
                    system, output + 1, frames, previous, previous_displacement
                )
                output += 1
            else:  # resumed: the checkpoint may be that of a run that ended but was not recorded
                end = self._end_reason(measure(system, height0, self._min_contacts()))
            while end is None:
                system.advance(steps_per_output)
                interval = system.take_interval()
                state = measure(system, height0, self._min_contacts(), interval)
                report = system.last_report()
                increment = state.wall_displacement - previous_displacement
                self._write_output(
                    system, state, output, previous, increment, frames, report, interval
                )
                if on_output is not None:
                    on_output(system, state)
                previous = _all_positions(system)
                previous_displacement = state.wall_displacement
                end = self._end_reason(state)
                if output % cfg.output.checkpoint_every == 0 or end or guard.received:
                    progress_state = self._checkpoint(
                        system, output + 1, frames, previous, previous_displacement
                    )
                # jammed: the load crosses the packing (an impact on the top wall alone is not)
                jammed = (
                    min(state.sigma_yy_top, state.sigma_yy_bottom) / e_star
                    > cfg.analysis.jamming_threshold
                )
                if jammed and not jammed_warned:
                    mismatch = abs(state.sigma_yy_top - state.sigma_yy_bottom) / state.sigma_yy_top
                    if mismatch > QUASI_STATIC_WALL_MISMATCH:
                        self._log(
                            f"warning: not quasi-static at output {output}: top and bottom wall "
                            f"stresses differ by {mismatch:.1%}"
                        )
                        jammed_warned = True
                if jammed and not kinetic_warned and state.elastic_energy > 0:
                    ratio = state.kinetic_energy / state.elastic_energy
                    if ratio > QUASI_STATIC_KINETIC_RATIO:
                        self._log(
                            f"warning: not quasi-static at output {output}: kinetic/elastic "
                            f"energy {ratio:.2e}"
                        )
                        kinetic_warned = True
                bar.update(state, report, output)
                output += 1
                if end is None and guard.received:
                    name = signal.Signals(guard.received).name
                    self._log(
                        f"stopped by {name} at output {output - 1}; resume with "
                        f"`grancd resume {self.out}`"
                    )
                    self._set_status("interrupted", reason=name, outputs=output)
                    raise Interrupted(f"run stopped by {name}; checkpoint written in {self.out}")
        return self._finish(system, end, output)

    def _finish(self, system: ContactSystem, end: tuple[str, str], outputs: int) -> Run:
        """Record the end of a run whose last output and checkpoint are written."""
        status, reason = end
        if status == "failed":
            self._log(f"failed: {reason} at output {outputs - 1}, step {system.step}")
            self._set_status("failed", reason=reason, outputs=outputs, steps=system.step)
            raise StopNotReached(f"{reason}; outputs and checkpoint kept in {self.out}")
        write_frame(self.out / "final.vtu", system)
        _crash_point("final_frame")
        assert self._digest is not None
        self._digest.flush()
        self._clock.write(outputs)
        self._log(f"finished: {reason} at output {outputs - 1}, step {system.step}")
        self._set_status("finished", reason=reason, outputs=outputs, steps=system.step)
        return load(self.out)

    def _write_output(
        self,
        system: ContactSystem,
        state: State,
        output: int,
        previous: NDArray[np.float64],
        increment: float,
        frames: list[tuple[float, str]],
        report: dict[str, Any] | None,
        interval: dict[str, Any] | None,
    ) -> float:
        """Append output ``output``; ``increment`` is the wall travel since the previous one,
        ``interval`` the solver counters of the steps in between."""
        cfg = self.cfg
        now = _all_positions(system)
        if output > 0 and increment > 0:
            na, na_nodes = non_affine_mean(previous, now, increment, state.height + increment)
        else:
            na, na_nodes = 0.0, np.zeros(len(now))
        maps = [
            phi
            for phi in cfg.analysis.nonaffine_map_phi
            if state.phi >= phi and phi not in self._maps_done and output > 0
        ]
        self._maps_done.update(maps)
        lw = _love_weber_error(state)
        c = state.coordination
        row = [
            output,
            system.step,
            state.time,
            report["dt"] if report else 0.0,
            state.wall_displacement,
            state.strain,
            state.phi,
            state.sigma_yy_top,
            state.sigma_yy_bottom,
            state.sigma_xx_left,
            state.sigma_xx_right,
            c.z,
            c.z_walls,
            c.z_no_rattlers,
            c.n_rattlers,
            state.n_contacts,
            interval["newton_iterations"] if interval else 0,
            interval["nlgs_sweeps"] if interval else 0,
            interval["max_penetration"] if interval else 0.0,
            interval["new_penetration"] if interval else 0.0,
            interval["rejections"] if interval else 0,
            interval["unguarded"] if interval else 0,
            state.kinetic_energy,
            state.elastic_energy,
            state.stress_balance,
            lw,
            na,
            *_energy_row(interval),
        ]
        if interval and interval["unguarded"]:
            self._log(
                f"warning: at output {output}, {interval['unguarded']} step(s) at the smallest "
                f"step size still pushed a node {interval['new_penetration']:.3e} m deeper "
                "than solver.penetration_guard allows"
            )
        if interval and interval["rescued"]:
            self._log(
                f"warning: at output {output}, {interval['rescued']} step(s) at the smallest "
                "step size inverted an element and were solved from behind v_n "
                "(a mesh-scale mode ringing; see solver.reversed_start)"
            )
        with open(self.out / "series.csv", "a") as f:
            f.write(_format_row(row))
        self._outputs = output + 1
        _crash_point("series")
        if self._keep_results:
            self._append_results(output, state, na, na_nodes if maps else None, now, maps)
            _crash_point("results")
        assert self._digest is not None
        new_map = None
        if maps:
            targets = np.atleast_1d(np.asarray(maps, float))
            new_map = {"targets": targets, "positions": now, "values": na_nodes}
        stress_yy = np.asarray(state.particle_stress, dtype=float)[:, 1, 1]
        self._digest.add(output, state.time, state.strain, state.phi, stress_yy, na, new_map)
        _crash_point("digest")
        if cfg.output.frames and output % cfg.output.frames_every == 0:
            name = f"frames/frame_{output:06d}.vtu"
            write_frame(self.out / name, system)
            frames.append((state.time, name))
            write_pvd(self.out / "frames.pvd", frames)
            _crash_point("frame")
        return na

    def _append_results(
        self,
        output: int,
        state: State,
        non_affine: float,
        non_affine_nodes: NDArray[np.float64] | None,
        positions: NDArray[np.float64],
        map_targets: list[float],
    ) -> None:
        with open_results(self.out / "results.h5", "a") as h5:
            name = f"output_{output:06d}"
            if name in h5:
                del h5[name]
            g = h5.create_group(name)
            g.attrs["time"] = state.time
            g.attrs["strain"] = state.strain
            g.attrs["phi"] = state.phi
            g.attrs["non_affine_mean"] = non_affine
            g["particle_area"] = state.particle_areas
            g["particle_stress"] = state.particle_stress
            g["love_weber_stress"] = state.love_weber
            if non_affine_nodes is not None:
                # nodal map |u_na| / (v δt) of the increment ending here (docs/method.md#analyses)
                g["non_affine_nodes"] = non_affine_nodes
                g["positions"] = positions
                g.attrs["non_affine_map_phi"] = np.array(map_targets)
            c = state.contacts
            cg = g.create_group("contacts")
            for key in ("candidate", "node", "antagonist", "wall", "force_t", "force_n", "status"):
                cg[key] = c[key]
            h5.flush()

    def _truncate_results(self, outputs: int) -> None:
        """Drop the groups of outputs >= ``outputs`` (written after the checkpoint) from
        results.h5. A kill in the middle of an HDF5 write can leave the file's superblock behind
        its metadata, so that the groups before the checkpoint read but the newer ones do not:
        then the file is rebuilt from the groups the checkpoint covers."""
        path = self.out / "results.h5"
        if not path.exists():
            return
        try:
            with open_results(path, "a") as h5:
                for name in list(h5):
                    if int(name.split("_")[1]) >= outputs:
                        del h5[name]
        except BlockingIOError:
            raise
        except (OSError, KeyError, RuntimeError, ValueError) as error:
            self._rebuild_results(path, outputs, error)

    def _rebuild_results(self, path: pathlib.Path, outputs: int, error: Exception) -> None:
        """Copy the groups of outputs 0 .. ``outputs`` - 1 out of the damaged ``path`` into a
        new results.h5. If any of them cannot be read, the damaged file is kept aside as
        results.damaged.h5 and the run goes on with its digest alone (which the checkpoint
        holds), never with a results.h5 that misses outputs."""
        import h5py

        tmp = path.with_name("results.tmp.h5")
        lost: list[int] = []
        try:
            src = open_results(path, "r")
        except BlockingIOError:
            raise
        except OSError:  # damaged past opening
            src = None
            lost = list(range(outputs))
        if src is not None:
            with src, h5py.File(tmp, "w") as dst:
                for k in range(outputs):
                    name = f"output_{k:06d}"
                    try:
                        src.copy(src[name], dst, name)
                    except (OSError, KeyError, RuntimeError, ValueError):
                        lost.append(k)
        why = f"results.h5 was left damaged by the interruption ({error})"
        if not lost:
            tmp.replace(path)
            self._log(f"{why}: rebuilt from its outputs 0-{outputs - 1}")
            return
        tmp.unlink(missing_ok=True)
        path.replace(path.with_name("results.damaged.h5"))
        self._keep_results = False
        self._log(
            f"warning: {why}, and {len(lost)} of its outputs 0-{outputs - 1} cannot be read "
            f"(first: {lost[0]}): kept aside as results.damaged.h5; going on with the digest "
            "alone, without results.h5"
        )

    def _checkpoint(
        self,
        system: ContactSystem,
        next_output: int,
        frames: list[tuple[float, str]],
        previous: NDArray[np.float64],
        previous_displacement: float,
    ) -> dict[str, Any]:
        rows = sum(1 for _ in open(self.out / "series.csv")) - 1
        progress_state = {
            "output": next_output,
            "frames": frames,
            "rows": rows,
            "maps_done": sorted(self._maps_done),
            "previous_displacement": previous_displacement,
        }
        arrays = system.get_state()
        arrays["progress"] = np.frombuffer(json.dumps(progress_state).encode(), dtype=np.uint8)
        arrays["previous_positions"] = previous
        assert self._digest is not None
        arrays.update(self._digest.state())
        target = self.out / CHECKPOINT
        tmp = target.with_name("state.tmp.npz")
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(target)
        self._checkpointed = next_output
        _crash_point("checkpoint")
        self._digest.flush()
        self._clock.write(next_output)
        self._set_status("running", outputs=next_output, steps=system.step)
        return progress_state

    def _record_failure(self, err: BaseException) -> None:
        """Log and record ``err`` as the end of the run (the outputs written and the last
        checkpoint stay); the state at the failure goes to checkpoint/failure_state.npz."""
        system = self._system
        steps = None if system is None else system.step
        where = "during set-up" if system is None else f"after step {steps}"
        last = f"output {self._checkpointed - 1}" if self._checkpointed else "none"
        self._log(
            f"failed {where}, {self._outputs} outputs written, last checkpoint: {last}: "
            f"{type(err).__name__}: {err}"
        )
        if system is not None:
            try:
                np.savez(self.out / "checkpoint" / "failure_state.npz", **system.get_state())
            except Exception as save_err:  # the failure is recorded either way
                self._log(f"the state at the failure could not be saved: {save_err!r}")
        self._set_status(
            "failed",
            reason=str(err),
            error=type(err).__name__,
            outputs=self._outputs,
            checkpoint_outputs=self._checkpointed,
            steps=steps,
        )


def resume(path: str | os.PathLike[str], progress: bool = False) -> Run:
    """Continue the run in ``path`` from its last checkpoint."""
    path = pathlib.Path(path)
    if not (path / "config.toml").exists():
        raise ConfigError(
            f"invalid value for `dir`: {str(path)!r} holds no run (allowed: a run directory "
            "written by grancd run)"
        )
    cfg = Config.from_toml(path / "config.toml")
    legacy = _legacy_predictor(path / "config.toml")
    if legacy is not None:
        cfg = cfg.replace("solver.predictor", legacy)
    sim = Simulation(cfg, path)
    if legacy is not None:
        sim._log(
            "config.toml predates solver.predictor: resumed with predictor = "
            f"{legacy!r}, as the run was made"
        )
    return sim.resume(progress)


def _legacy_predictor(config_toml: pathlib.Path) -> str | None:
    """``"constant"`` for a run written before ``solver.predictor`` existed: it ran with the
    constant predictor, and its resolved configuration (which names every other solver key)
    does not say so; resuming it with today's default would change its remaining steps."""
    with open(config_toml, "rb") as f:
        raw = _toml.load(f)
    solver = raw.get("solver")
    if isinstance(solver, dict) and solver and "predictor" not in solver:
        return "constant"
    return None


def _energy_row(interval: dict[str, Any] | None) -> list[float]:
    """The interval's energy budget in :data:`ENERGY_COLUMNS` order (zeros at output 0)."""
    if not interval:
        return [0.0] * len(ENERGY_COLUMNS)
    e = interval["energy"]
    return [
        e["wall_work"],
        e["external_work"],
        e["friction_dissipation"],
        e["normal_dissipation"],
        e["impact_dissipation"],
        e["numerical_dissipation"],
        e["residual"],
    ]


def _all_positions(system: ContactSystem) -> NDArray[np.float64]:
    return np.concatenate([system.positions(p) for p in range(system.n_particles)])


def _love_weber_error(state: State) -> float:
    """Relative difference between the mean particle stress and its Love–Weber estimate, over
    the loaded particles (meaningful at quasi-static equilibrium)."""
    s = state.particle_stress[:, 1, 1]
    lw = state.love_weber[:, 1, 1]
    weight = np.abs(s).sum()
    if weight == 0:
        return 0.0
    return float(np.abs(s - lw).sum() / weight)


def _truncate_csv(path: pathlib.Path, rows: int) -> None:
    """Keep the header and ``rows`` rows, atomically (a resume killed here loses nothing)."""
    with open(path) as f:
        lines = f.readlines()
    if len(lines) == rows + 1:
        return
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(lines[: rows + 1]))
    tmp.replace(path)


def _packing_arrays(p: Packing) -> dict[str, NDArray[Any]]:
    """Plain numeric arrays (``np.load`` without pickles reads them): absent bounds are NaN, an
    absent seed is -1 (user-supplied particles have neither)."""
    return {
        "centers": p.centers,
        "radii": p.radii,
        "box": np.array(p.box),
        "seed": np.array(-1 if p.seed is None else p.seed, dtype=np.int64),
        "d_min": np.array(np.nan if p.d_min is None else p.d_min, dtype=float),
        "d_max": np.array(np.nan if p.d_max is None else p.d_max, dtype=float),
    }


def _packing_from_arrays(a: dict[str, NDArray[Any]]) -> Packing:
    def bound(x: NDArray[Any]) -> float | None:
        value = float(x)
        return None if np.isnan(value) else value

    seed = int(a["seed"])
    return Packing(
        centers=a["centers"],
        radii=a["radii"],
        box=(float(a["box"][0]), float(a["box"][1])),
        seed=None if seed < 0 else seed,
        d_min=bound(a["d_min"]),
        d_max=bound(a["d_max"]),
    )


#: A progress line of log.txt (:class:`_Progress`): time stamp, output, per cent of the way to
#: the stop, and ``key=value`` fields.
_PROGRESS_LINE = re.compile(
    r"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d) progress: output (\d+), ([\d.]+)% of the way to "
    r"the stop; (.*)$"
)

#: How far back :func:`progress_of` looks for the pace of a run (seconds of its log).
PACE_WINDOW = 3600.0


def progress_of(path: str | os.PathLike[str]) -> dict[str, Any]:
    """How far the run in ``path`` has gone, read from its ``status.json``, ``timing.json`` and
    the progress lines of its ``log.txt`` (cheap, and safe while it runs): ``status``,
    ``outputs`` (written), ``cpu_hours`` (over every session, as of the last checkpoint; ``None``
    without a timing record), and from the last progress line ``output``, ``done`` (fraction of
    the way to the first stop criterion) and its fields (``eps``, ``phi``, ...). ``pace`` is the
    fraction of the way per hour over the last :data:`PACE_WINDOW` of logged progress since the
    run last started or resumed, and ``hours_left`` the time to the stop at that pace (both
    ``None`` for a finished run, or without two progress lines in that stretch; for a run that
    slows as it densifies, ``hours_left`` is a lower bound)."""
    path = pathlib.Path(path)
    try:
        record = json.loads((path / "status.json").read_text())
    except (OSError, ValueError) as err:
        raise ConfigError(
            f"invalid value for `path`: {str(path)!r} has no readable status.json ({err}) "
            "(allowed: a run directory)"
        ) from err
    out: dict[str, Any] = {
        "status": record.get("status"),
        "outputs": record.get("outputs"),
        "cpu_hours": None,
        "output": None,
        "done": None,
        "pace": None,
        "hours_left": None,
    }
    try:
        out["cpu_hours"] = float(json.loads((path / TIMING).read_text())["cpu_seconds"]) / 3600
    except (OSError, ValueError, KeyError, TypeError):
        pass  # a run that has not checkpointed yet, or one from before timing.json
    stretch: list[tuple[float, float]] = []  # (time, fraction) since the last (re)start
    try:
        lines = (path / "log.txt").read_text().splitlines()
    except OSError:
        lines = []
    for line in lines:
        if " resumed at output " in line or re.match(r"^\S+ \S+ grancd \S+: ", line):
            stretch = []
        m = _PROGRESS_LINE.match(line)
        if m is None:
            continue
        stamp = time.mktime(time.strptime(m[1], "%Y-%m-%d %H:%M:%S"))
        done = float(m[3]) / 100.0
        stretch.append((stamp, done))
        out["output"], out["done"] = int(m[2]), done
        for field in m[4].split():
            key, _, value = field.partition("=")
            try:
                out[key] = float(value)
            except ValueError:
                out[key] = value
    if out["status"] == "finished":
        out["done"] = 1.0
    elif len(stretch) >= 2:
        t_last, f_last = stretch[-1]
        t_first, f_first = next((t, f) for t, f in stretch if t >= t_last - PACE_WINDOW)
        if t_last > t_first and f_last > f_first:
            out["pace"] = (f_last - f_first) / ((t_last - t_first) / 3600.0)
            out["hours_left"] = (1.0 - f_last) / out["pace"]
    return out


class _Progress:
    """Progress toward the stop criterion: a tqdm bar if ``terminal`` is set and ``stream``
    (default standard error) is a terminal, and a line in log.txt (through ``log``) at most
    every ``log_every`` seconds. On a file or a pipe a bar would write a line per update, tens
    of thousands in a long run's log."""

    def __init__(
        self,
        cfg: Config,
        log: Callable[[str], None],
        *,
        terminal: bool,
        log_every: float,
        stream: IO[str] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.cfg = cfg
        self.e_star = cfg.material().E_star
        self.phi_initial = cfg.initial_phi()
        self.log = log
        self.log_every = log_every
        self.clock = clock
        self.last_log = clock()
        stream = sys.stderr if stream is None else stream
        self.bar = None
        if terminal and _is_terminal(stream):
            from tqdm import tqdm

            self.bar = tqdm(
                file=stream,
                mininterval=1.0,
                total=1.0,
                unit="",
                bar_format="{l_bar}{bar}| {elapsed}<{remaining} {postfix}",
            )

    def __enter__(self) -> _Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()

    def fraction(self, state: State) -> float:
        """How far the run is toward its first stop criterion, 0 to 1."""
        loading = self.cfg.loading
        fractions = []
        if loading.stop_phi is not None:  # stop_phi > phi_initial (Config checks it)
            phi0 = self.phi_initial
            fractions.append(np.log(state.phi / phi0) / np.log(loading.stop_phi / phi0))
        if loading.stop_strain is not None:
            fractions.append(state.strain / loading.stop_strain)
        if loading.stop_wall_displacement is not None:
            fractions.append(state.wall_displacement / loading.stop_wall_displacement)
        return float(np.clip(max(fractions) if fractions else 0.0, 0.0, 1.0))

    def update(self, state: State, report: dict[str, Any], output: int) -> None:
        done = self.fraction(state)
        text = (
            f"eps={state.strain:.4f} phi={state.phi:.4f} "
            f"syy/E*={state.sigma_yy_top / self.e_star:.2e} Z={state.coordination.z:.2f} "
            f"newton={report['newton_iterations']} sweeps={report['nlgs_sweeps']}"
        )
        if self.bar is not None:
            self.bar.n = done
            self.bar.set_postfix_str(text)  # redraws
        now = self.clock()
        if now - self.last_log >= self.log_every:
            self.last_log = now
            self.log(f"progress: output {output}, {done:.1%} of the way to the stop; {text}")


def _is_terminal(stream: IO[str]) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty is not None and isatty())


__all__ = [
    "QUASI_STATIC_KINETIC_RATIO",
    "QUASI_STATIC_WALL_MISMATCH",
    "SERIES_COLUMNS",
    "Interrupted",
    "Run",
    "Simulation",
    "StopNotReached",
    "load",
    "read_series",
    "resume",
]
