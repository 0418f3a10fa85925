"""A run's digest: the few small files from which the study's analyses are read when a run
directory has no ``results.h5`` (docs/method.md#the-digest-of-a-run).

``results.h5`` keeps every output's particle stresses and contacts, tens of kB per output, too
much to commit or to move around for a whole sweep. A finished run also writes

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


def write(path: str | os.PathLike[str]) -> list[pathlib.Path]:
    """Write the digest of the run directory ``path`` from its ``results.h5``; returns the files
    written."""
    import h5py

    from .analysis import cv
    from .errors import ConfigError

    path = pathlib.Path(path)
    if not has_results(path):
        raise ConfigError(
            f"invalid value for `path`: {str(path)!r} has no results.h5 (allowed: a run "
            "directory written by grancd run)"
        )
    rows, stresses, maps = [], [], {}
    with h5py.File(path / "results.h5", "r") as h5:
        groups = sorted(
            (int(name.partition("_")[2]), name) for name in h5 if name.startswith("output_")
        )
        for index, name in groups:
            g = h5[name]
            a = g.attrs
            stress_yy = np.asarray(g["particle_stress"], dtype=float)[:, 1, 1]
            s = -stress_yy
            mean = float(s.mean()) if s.size else float("nan")
            cp, cs = cv(s) if s.size and mean > 0 else (float("nan"), float("nan"))
            na = float(a["non_affine_mean"]) if index > 0 else float("nan")
            rows.append(
                [index, float(a["time"]), float(a["strain"]), float(a["phi"]), mean, cp, cs, na]
            )
            stresses.append(stress_yy)
            if "non_affine_nodes" in g:
                maps[f"map{len(maps)}"] = {
                    "output": index,
                    "phi": float(a["phi"]),
                    "targets": np.atleast_1d(np.asarray(a.get("non_affine_map_phi", []), float)),
                    "positions": np.asarray(g["positions"], dtype=float),
                    "values": np.asarray(g["non_affine_nodes"], dtype=float),
                }
    with open(path / OBSERVABLES, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(OBSERVABLE_COLUMNS)
        for r in rows:
            w.writerow([r[0], *(_cell(v) for v in r[1:])])
    phis = np.array([r[3] for r in rows], dtype=float)
    with open(path / PARTICLE_STRESS, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["output", "particle", "sigma_yy"])
        for k in _grid_outputs(phis):
            for p, value in enumerate(stresses[k]):
                w.writerow([rows[k][0], p, repr(float(value))])
    arrays: dict[str, Any] = {"maps": np.array(sorted(maps))}
    for key, m in maps.items():
        for field, value in m.items():
            arrays[f"{key}_{field}"] = np.asarray(value)
    np.savez_compressed(path / NON_AFFINE_MAP, **arrays)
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
