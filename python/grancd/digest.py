"""A run's digest: the few small files from which the study's analyses are read when a run
directory has no ``results.h5`` (docs/method.md#the-digest-of-a-run).

``results.h5`` keeps every output's particle stresses and contacts, tens of kB per output, too
much to commit or to move around for a whole sweep. A run also writes, as it goes
(:class:`Recorder`; its state is part of every checkpoint),

- ``observables.csv``: per output, Φ, ε, the mean particle stress ⟨s_p⟩ (s_p = −σ^p_yy), its
  coefficient of variation (``cv_paper``, ``cv_std``; empty where ⟨s_p⟩ ≤ 0) and the mean
  non-affine displacement ``non_affine_mean`` (empty at output 0);
- ``particle_stress.csv``: σ^p_yy of every particle at the output closest to each Φ = 0.01 k the
  run covers;
- ``non_affine_map.npz``: the stored nodal non-affine maps (``analysis.nonaffine_map_phi``).

An export (:func:`grancd.reproduce.export_results`) keeps the tables gzipped (``*.csv.gz``);
every reader here and :func:`grancd.load` read either form.

:func:`grancd.analysis.cv_series`, :func:`~grancd.analysis.non_affine_series`,
:func:`~grancd.analysis.particle_stress_samples` (at Φ on that 0.01 grid) and
:func:`~grancd.analysis.non_affine_map` give the same numbers from the digest as from
``results.h5`` (values are written with full precision); off the grid they say that the digest
cannot answer instead of picking another output.
"""

from __future__ import annotations

import csv
import os
import pathlib
from typing import Any

import numpy as np

OBSERVABLES = "observables.csv"
PARTICLE_STRESS = "particle_stress.csv"
NON_AFFINE_MAP = "non_affine_map.npz"
#: Every file of a digest, in the order :func:`write` writes them.
FILES = (OBSERVABLES, PARTICLE_STRESS, NON_AFFINE_MAP)
#: Spacing of the Φ grid at which the digest keeps particle stresses.
PHI_STEP = 0.01

OBSERVABLE_COLUMNS = (
    "output",
    "time",
    "strain",
    "phi",
    "particle_stress_mean",
    "cv_paper",
    "cv_std",
    "non_affine_mean",
)


def has_results(path: str | os.PathLike[str]) -> bool:
    """Whether the run directory ``path`` holds its full ``results.h5``."""
    return (pathlib.Path(path) / "results.h5").is_file()


def has_digest(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` holds the digest's tables (its map may be left out of an export:
    :func:`read_maps` then says so)."""
    from .simulation import csv_file

    return all(csv_file(pathlib.Path(path) / name) for name in (OBSERVABLES, PARTICLE_STRESS))


def answers_for(path: str | os.PathLike[str]) -> bool:
    """Whether the readers of :mod:`grancd.analysis` read the run directory ``path`` from its
    digest: it has a digest and no ``results.h5`` (which, when present, is always preferred)."""
    return not has_results(path) and has_digest(path)


def on_grid(phi: float) -> bool:
    """Whether ``phi`` is one of the Φ = 0.01 k at which the digest keeps particle stresses."""
    return abs(phi / PHI_STEP - round(phi / PHI_STEP)) < 1e-9


def _cell(value: float) -> str:
    return repr(float(value)) if np.isfinite(value) else ""


def _grid_outputs(phis: np.ndarray) -> list[int]:
    """Positions in ``phis`` of the output closest to each grid Φ within half a step of the
    covered range, as :func:`grancd.analysis.particle_stress_samples` would choose them."""
    if phis.size == 0:
        return []
    lo = int(np.ceil((phis.min() - PHI_STEP / 2) / PHI_STEP))
    hi = int(np.floor((phis.max() + PHI_STEP / 2) / PHI_STEP))
    chosen = {int(np.argmin(np.abs(phis - k * PHI_STEP))) for k in range(lo, hi + 1)}
    return sorted(chosen)


#: Names of the recorder's state in a run's checkpoint (:meth:`Recorder.state`).
STATE_KEYS = ("digest_output", "digest_phi", "digest_stress")


class Recorder:
    """Writes the digest of a run as it goes, one output at a time, so that a run stopped
    part-way has the digest of the outputs it wrote and needs no ``results.h5`` to finish it.

    ``observables.csv`` gets a row per output; a new non-affine map rewrites
    ``non_affine_map.npz``; ``particle_stress.csv`` is rewritten by :meth:`flush` (at every
    checkpoint and at the end). To choose the output closest to each grid Φ without keeping
    every output's stresses, the recorder keeps the current choice for every grid Φ of the
    covered range and the outputs of the smallest and largest Φ: a grid Φ that enters the range
    lies beyond every earlier output, so the closest of them is an extreme one. The choice is
    then that of :func:`_grid_outputs` over all outputs, ties included (the first output wins).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = pathlib.Path(path)
        self._outputs: list[int] = []
        self._phis: list[float] = []
        self._stresses: list[np.ndarray] = []
        self._maps: list[dict[str, Any]] = []

    @classmethod
    def start(cls, path: str | os.PathLike[str]) -> Recorder:
        """A recorder for a new run in ``path``: writes the header of ``observables.csv``."""
        rec = cls(path)
        with open(rec.path / OBSERVABLES, "w", newline="") as f:
            csv.writer(f, lineterminator="\n").writerow(OBSERVABLE_COLUMNS)
        rec._write_maps()
        return rec

    @classmethod
    def resume(
        cls, path: str | os.PathLike[str], state: dict[str, np.ndarray], outputs: int
    ) -> Recorder:
        """The recorder of a run resumed at output ``outputs`` from its checkpoint ``state``:
        rows and maps of later outputs (written after that checkpoint) are dropped."""
        from .simulation import _truncate_csv

        rec = cls(path)
        rec._outputs = [int(v) for v in state["digest_output"]]
        rec._phis = [float(v) for v in state["digest_phi"]]
        rec._stresses = [np.asarray(v, dtype=float) for v in state["digest_stress"]]
        _truncate_csv(rec.path / OBSERVABLES, outputs)
        if (rec.path / NON_AFFINE_MAP).is_file():
            rec._maps = [m for m in read_maps(rec.path) if m["output"] < outputs]
        rec._write_maps()
        rec.flush()
        return rec

    @classmethod
    def replay(
        cls,
        results: str | os.PathLike[str],
        dest: str | os.PathLike[str],
        outputs: int | None = None,
    ) -> Recorder:
        """The recorder of ``dest`` after the outputs ``0 … outputs − 1`` (all if ``None``) of
        the ``results.h5`` file ``results``, written into ``dest`` as the run would have."""
        from .simulation import open_results

        rec = cls.start(dest)
        with open_results(results) as h5:
            groups = sorted(
                (int(name.partition("_")[2]), name) for name in h5 if name.startswith("output_")
            )
            for index, name in groups:
                if outputs is not None and index >= outputs:
                    break
                g = h5[name]
                a = g.attrs
                new_map = None
                if "non_affine_nodes" in g:
                    new_map = {
                        "targets": np.atleast_1d(
                            np.asarray(a.get("non_affine_map_phi", []), float)
                        ),
                        "positions": np.asarray(g["positions"], dtype=float),
                        "values": np.asarray(g["non_affine_nodes"], dtype=float),
                    }
                rec.add(
                    index,
                    float(a["time"]),
                    float(a["strain"]),
                    float(a["phi"]),
                    np.asarray(g["particle_stress"], dtype=float)[:, 1, 1],
                    float(a["non_affine_mean"]),
                    new_map,
                )
        rec.flush()
        return rec

    def add(
        self,
        output: int,
        time: float,
        strain: float,
        phi: float,
        stress_yy: np.ndarray,
        non_affine: float,
        new_map: dict[str, np.ndarray] | None = None,
    ) -> None:
        """Record output ``output``: Φ, ε, σ^p_yy of every particle, the mean non-affine
        displacement of the increment ending here (ignored at output 0) and, if the run made
        one here, the non-affine map (``targets``, ``positions``, ``values``)."""
        from .analysis import cv

        stress_yy = np.array(stress_yy, dtype=float)
        s = -stress_yy
        mean = float(s.mean()) if s.size else float("nan")
        cp, cs = cv(s) if s.size and mean > 0 else (float("nan"), float("nan"))
        na = float(non_affine) if output > 0 else float("nan")
        with open(self.path / OBSERVABLES, "a", newline="") as f:
            row = [time, strain, phi, mean, cp, cs, na]
            csv.writer(f, lineterminator="\n").writerow([output, *(_cell(v) for v in row)])
        self._outputs.append(output)
        self._phis.append(float(phi))
        self._stresses.append(stress_yy)
        phis = np.array(self._phis)
        keep = set(_grid_outputs(phis)) | {int(np.argmin(phis)), int(np.argmax(phis))}
        for name in ("_outputs", "_phis", "_stresses"):
            values = getattr(self, name)
            setattr(self, name, [values[k] for k in sorted(keep)])
        if new_map is not None:
            self._maps.append({"output": output, "phi": float(phi), **new_map})
            self._write_maps()

    def state(self) -> dict[str, np.ndarray]:
        """What a checkpoint stores to resume the recorder (:data:`STATE_KEYS`)."""
        n = self._stresses[0].size if self._stresses else 0
        return {
            "digest_output": np.array(self._outputs, dtype=np.int64),
            "digest_phi": np.array(self._phis, dtype=float),
            "digest_stress": np.array(self._stresses, dtype=float).reshape(len(self._phis), n),
        }

    def flush(self) -> None:
        """Rewrite ``particle_stress.csv`` for the outputs recorded so far (atomically: an
        export may copy it while the run goes on)."""
        tmp = self.path / f"{PARTICLE_STRESS}.tmp"
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["output", "particle", "sigma_yy"])
            for k in _grid_outputs(np.array(self._phis)):
                for p, value in enumerate(self._stresses[k]):
                    w.writerow([self._outputs[k], p, repr(float(value))])
        tmp.replace(self.path / PARTICLE_STRESS)

    def _write_maps(self) -> None:
        arrays: dict[str, Any] = {"maps": np.array([f"map{k}" for k in range(len(self._maps))])}
        for k, m in enumerate(self._maps):
            for field, value in m.items():
                arrays[f"map{k}_{field}"] = np.asarray(value)
        tmp = self.path / "non_affine_map.tmp.npz"
        np.savez_compressed(tmp, **arrays)
        tmp.replace(self.path / NON_AFFINE_MAP)


def write(path: str | os.PathLike[str]) -> list[pathlib.Path]:
    """Write the digest of the run directory ``path`` from its ``results.h5`` (runs write it
    as they go; this is for runs made before they did); returns the files written."""
    from .errors import ConfigError

    path = pathlib.Path(path)
    if not has_results(path):
        raise ConfigError(
            f"invalid value for `path`: {str(path)!r} has no results.h5 (allowed: a run "
            "directory written by grancd run)"
        )
    Recorder.replay(path / "results.h5", path)
    return [path / name for name in FILES]


def _missing(path: pathlib.Path, name: str) -> Exception:
    from .errors import ConfigError

    return ConfigError(
        f"invalid value for `run_or_dir`: {str(path)!r} has neither results.h5 nor its digest's "
        f"{name} (allowed: a run directory written by grancd run, or one exported with its "
        "digest)"
    )


def read_observables(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """``observables.csv`` as arrays (empty cells are NaN)."""
    from .simulation import csv_file, open_csv

    path = pathlib.Path(path)
    if csv_file(path / OBSERVABLES) is None:
        raise _missing(path, OBSERVABLES)
    with open_csv(path / OBSERVABLES) as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    data = np.array(
        [[float(v) if v else np.nan for v in row] for row in body], dtype=float
    ).reshape(len(body), len(header))
    return {name: data[:, k] for k, name in enumerate(header)}


def read_particle_stress(path: str | os.PathLike[str]) -> dict[int, np.ndarray]:
    """σ^p_yy of every particle by output index, for the outputs the digest keeps."""
    from .simulation import csv_file, open_csv

    path = pathlib.Path(path)
    if csv_file(path / PARTICLE_STRESS) is None:
        raise _missing(path, PARTICLE_STRESS)
    by_output: dict[int, list[float]] = {}
    with open_csv(path / PARTICLE_STRESS) as f:
        for row in csv.DictReader(f):
            by_output.setdefault(int(row["output"]), []).append(float(row["sigma_yy"]))
    return {k: np.asarray(v, dtype=float) for k, v in by_output.items()}


def read_maps(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The stored non-affine maps, in output order: ``output``, ``phi``, ``targets``,
    ``positions``, ``values``."""
    path = pathlib.Path(path)
    if not (path / NON_AFFINE_MAP).is_file():
        raise _missing(path, NON_AFFINE_MAP)
    with np.load(path / NON_AFFINE_MAP) as f:
        maps = [
            {
                "output": int(f[f"{key}_output"]),
                "phi": float(f[f"{key}_phi"]),
                "targets": np.asarray(f[f"{key}_targets"], dtype=float),
                "positions": np.asarray(f[f"{key}_positions"], dtype=float),
                "values": np.asarray(f[f"{key}_values"], dtype=float),
            }
            for key in f["maps"]
        ]
    return sorted(maps, key=lambda m: m["output"])
