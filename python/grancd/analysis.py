"""Analyses of compaction runs (ALGORITHMS.md §7): the jamming point and its sensitivity to the
stress threshold, particle-stress statistics (pdf, coefficient of variation), coordination
against Φ − Φ_J, non-affine displacement series, maps and events, collapse measures of curve
families with bootstrap intervals, and verdicts on the paper's claims.

Pure functions work on arrays; the readers (``particle_stress_samples``, ``cv_series``,
``z_excess``, ``non_affine_series``, ``non_affine_map``) take a :class:`~grancd.Run` or a run
directory. Every invalid input raises :class:`~grancd.errors.ConfigError` naming the parameter,
its value and the allowed range.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ConfigError, check_int, check_range
from .simulation import Run, load


@dataclass(frozen=True)
class JammingPoint:
    """ε_J, Φ_J and the output index at which ⟨σ_yy⟩/E* rises above the threshold for good."""

    index: int
    strain: float
    phi: float
    threshold: float


def jamming_point(
    strain: ArrayLike, phi: ArrayLike, stress_over_e_star: ArrayLike, threshold: float = 1e-5
) -> JammingPoint | None:
    """The first output after which ``stress_over_e_star`` stays above ``threshold`` for every
    later output (a transient impact that relaxes does not count); ``None`` if the series never
    jams."""
    threshold = check_range("analysis.jamming_threshold", threshold, low=0.0)
    eps = np.asarray(strain, dtype=float)
    ph = np.asarray(phi, dtype=float)
    s = np.asarray(stress_over_e_star, dtype=float)
    if not (eps.shape == ph.shape == s.shape) or eps.ndim != 1:
        raise ConfigError(
            f"invalid value for `series`: arrays of shapes {eps.shape}, {ph.shape}, {s.shape} "
            "(allowed: three 1D arrays of the same length)"
        )
    below = np.flatnonzero(~(s > threshold))
    start = 0 if below.size == 0 else int(below[-1]) + 1
    if start >= len(s):
        return None
    return JammingPoint(start, float(eps[start]), float(ph[start]), threshold)


def jamming_sensitivity(
    strain: ArrayLike,
    phi: ArrayLike,
    stress_over_e_star: ArrayLike,
    thresholds: tuple[float, ...] = (3e-6, 1e-5, 3e-5),
) -> dict[float, JammingPoint | None]:
    """:func:`jamming_point` for each threshold."""
    return {t: jamming_point(strain, phi, stress_over_e_star, t) for t in thresholds}


# ------------------------------------------------------------------------------ common helpers

RunLike = Union[Run, str, "os.PathLike[str]"]
#: A curve ``(x, y)``: two 1D arrays of the same length.
Curve = tuple[ArrayLike, ArrayLike]
FloatArray = NDArray[np.float64]


def _as_run(run_or_dir: RunLike) -> Run:
    """``run_or_dir`` itself if it is a :class:`~grancd.Run`, else the run loaded from that
    directory."""
    if isinstance(run_or_dir, Run):
        return run_or_dir
    path = pathlib.Path(run_or_dir)
    if not (path / "series.csv").is_file() or not (path / "config.toml").is_file():
        raise ConfigError(
            f"invalid value for `run_or_dir`: {str(path)!r} "
            "(allowed: a Run or a run directory with series.csv and config.toml)"
        )
    return load(path)


def _results_path(run: Run) -> pathlib.Path:
    path = run.path / "results.h5"
    if not path.is_file():
        raise ConfigError(
            f"invalid value for `run_or_dir`: {str(run.path)!r} has no results.h5 "
            "(allowed: a run directory written by grancd run)"
        )
    return path


def _output_groups(h5: Any) -> list[tuple[int, str]]:
    """(output index, group name) of every ``output_%06d`` group, in output order."""
    groups = []
    for name in h5:
        head, _, tail = name.partition("_")
        if head == "output" and tail.isdigit():
            groups.append((int(tail), name))
    return sorted(groups)


def _vector(name: str, values: ArrayLike, *, min_size: int = 1) -> FloatArray:
    """``values`` as a finite 1D float array of at least ``min_size`` entries."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(
            f"invalid value for `{name}`: {values!r} (allowed: a 1D array of numbers)"
        ) from None
    if a.ndim != 1 or a.size < min_size or not np.all(np.isfinite(a)):
        shown = a.shape if a.ndim != 1 or a.size > 8 else a.tolist()
        raise ConfigError(
            f"invalid value for `{name}`: {shown} "
            f"(allowed: a 1D array of at least {min_size} finite numbers)"
        )
    return a


def _curve(name: str, curve: Curve) -> tuple[FloatArray, FloatArray]:
    """A curve as (x, y) sorted by x, with at least two distinct x."""
    try:
        x_raw, y_raw = curve
    except (TypeError, ValueError):
        raise ConfigError(
            f"invalid value for `{name}`: {type(curve).__name__} "
            "(allowed: a pair (x, y) of 1D arrays of the same length)"
        ) from None
    x = _vector(name + ".x", x_raw, min_size=2)
    y = _vector(name + ".y", y_raw, min_size=2)
    if x.shape != y.shape:
        raise ConfigError(
            f"invalid value for `{name}`: x of length {x.size}, y of length {y.size} "
            "(allowed: x and y of the same length)"
        )
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    if x[-1] <= x[0]:
        raise ConfigError(
            f"invalid value for `{name}`: all x equal to {x[0]:g} (allowed: an x range of "
            "positive width)"
        )
    return x, y


# ------------------------------------------------------------------------------ particle stress


@dataclass(frozen=True)
class StressSamples:
    """Where the particle stresses of :func:`particle_stress_samples` were taken."""

    #: Output index (``output_%06d`` group of results.h5, ``output`` column of series.csv).
    output: int
    #: Packing fraction at that output, and the target it is the closest output to.
    phi: float
    phi_target: float
    strain: float
    #: Top-wall stress ⟨σ_yy⟩ at that output (Pa, compression positive): the "wall" normaliser.
    wall_stress: float
    #: Mean of the samples ⟨s_p⟩ over all particles, rattlers included (Pa).
    particle_mean: float


def particle_stress_samples(
    run_or_dir: RunLike, phi_target: float, tolerance: float = 5e-3
) -> tuple[FloatArray, StressSamples]:
    """The compressive stress s_p = −σ^p_yy of every particle at the output whose Φ is closest
    to ``phi_target`` (ALGORITHMS.md §7.4–7.5).

    Parameters
    ----------
    run_or_dir
        A :class:`~grancd.Run` or its directory (needs results.h5).
    phi_target
        Packing fraction in (0, 1).
    tolerance
        Largest accepted |Φ(output) − ``phi_target``|.

    Returns
    -------
    samples, info
        ``samples`` has shape (N,) in Pa, compression positive (σ^p is the area-weighted mean
        Cauchy stress of particle p, tension positive, hence the sign); ``info`` records the
        chosen output, its Φ and the wall stress there.

    Raises
    ------
    ConfigError
        If ``phi_target`` or ``tolerance`` is out of range, or no output lies within
        ``tolerance`` of ``phi_target`` (the message gives the Φ range the run covers).
    """
    import h5py

    phi_target = check_range("phi_target", phi_target, low=0.0, high=1.0)
    tolerance = check_range("tolerance", tolerance, low=0.0)
    run = _as_run(run_or_dir)
    with h5py.File(_results_path(run), "r") as h5:
        groups = _output_groups(h5)
        if not groups:
            raise ConfigError(
                f"invalid value for `run_or_dir`: {str(run.path)!r} has no outputs in "
                "results.h5 (allowed: a run with at least one output)"
            )
        phis = np.array([float(h5[name].attrs["phi"]) for _, name in groups])
        k = int(np.argmin(np.abs(phis - phi_target)))
        if abs(phis[k] - phi_target) > tolerance:
            raise ConfigError(
                f"invalid value for `phi_target`: {phi_target:g} — the run {str(run.path)!r} "
                f"covers Φ in [{phis.min():.6g}, {phis.max():.6g}], closest output Φ = "
                f"{phis[k]:.6g} (allowed: within tolerance {tolerance:g} of an output's Φ)"
            )
        index, name = groups[k]
        g = h5[name]
        stress = np.asarray(g["particle_stress"], dtype=float)
        strain = float(g.attrs["strain"])
    samples = -stress[:, 1, 1]
    rows = np.flatnonzero(run.series["output"] == index)
    wall = float(run.series["sigma_yy_top"][rows[0]]) if rows.size else float("nan")
    info = StressSamples(
        output=index,
        phi=float(phis[k]),
        phi_target=phi_target,
        strain=strain,
        wall_stress=wall,
        particle_mean=float(samples.mean()),
    )
    return samples, info


NORMALISERS = ("particle_mean", "wall")


def stress_pdf(
    samples_list: Sequence[ArrayLike] | NDArray[np.float64],
    normaliser: str = "particle_mean",
    wall_stresses: Sequence[float] | None = None,
    bins: int = 30,
    range: tuple[float, float] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Probability density of s_p / ⟨s⟩ pooled over seeds (ALGORITHMS.md §7.5).

    Parameters
    ----------
    samples_list
        One array of particle stresses s_p per seed (a single 1D array is one seed).
    normaliser
        ``"particle_mean"``: each seed's samples are divided by their own mean ⟨s_p⟩ (over
        all particles, rattlers included; the paper's text). ``"wall"``: by that seed's wall
        stress ⟨σ_yy⟩ from ``wall_stresses`` (the paper's figure axis).
    wall_stresses
        One positive wall stress per seed, same units as the samples; required for
        ``normaliser="wall"``, ignored otherwise.
    bins
        Number of histogram bins (ALGORITHMS.md suggests 25–40).
    range
        (low, high) of the histogram in normalised units; default the pooled min and max.
        Samples outside are left out, and the density integrates to one over ``range``.

    Returns
    -------
    centres, density
        Bin centres and the density, Σ density·width = 1.

    Raises
    ------
    ConfigError
        On an unknown ``normaliser``, a missing or non-positive normaliser value, empty
        samples, ``bins`` < 1, or an invalid ``range``.
    """
    if normaliser not in NORMALISERS:
        raise ConfigError(
            f"invalid value for `normaliser`: {normaliser!r} (allowed: {', '.join(NORMALISERS)})"
        )
    bins = check_int("bins", bins, low=1)
    seeds = _sample_list(samples_list)
    if normaliser == "wall":
        if wall_stresses is None:
            raise ConfigError(
                "invalid value for `wall_stresses`: None (allowed: one positive wall stress per "
                "seed when normaliser='wall')"
            )
        walls = _vector("wall_stresses", wall_stresses)
        if walls.size != len(seeds) or np.any(walls <= 0):
            raise ConfigError(
                f"invalid value for `wall_stresses`: {walls.tolist()} (allowed: {len(seeds)} "
                "positive values, one per seed)"
            )
        scales = walls
    else:
        scales = np.array([s.mean() for s in seeds])
        if np.any(scales <= 0):
            bad = int(np.flatnonzero(scales <= 0)[0])
            raise ConfigError(
                f"invalid value for `samples_list[{bad}]`: mean {scales[bad]:g} "
                "(allowed: samples with a positive mean, i.e. a compressed packing)"
            )
    pooled = np.concatenate([s / c for s, c in zip(seeds, scales, strict=True)])
    if range is None:
        lo, hi = float(pooled.min()), float(pooled.max())
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
    else:
        try:
            lo, hi = (float(v) for v in range)
        except (TypeError, ValueError):
            raise ConfigError(
                f"invalid value for `range`: {range!r} (allowed: (low, high) with low < high)"
            ) from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ConfigError(
                f"invalid value for `range`: {range!r} (allowed: (low, high) with low < high)"
            )
        inside = np.count_nonzero((pooled >= lo) & (pooled <= hi))
        if inside == 0:
            raise ConfigError(
                f"invalid value for `range`: {range!r} holds none of the {pooled.size} samples "
                f"spanning [{pooled.min():.4g}, {pooled.max():.4g}] (allowed: a range holding "
                "samples)"
            )
    density, edges = np.histogram(pooled, bins=bins, range=(lo, hi), density=True)
    return 0.5 * (edges[1:] + edges[:-1]), density


def _sample_list(samples_list: Sequence[ArrayLike] | NDArray[np.float64]) -> list[FloatArray]:
    if isinstance(samples_list, np.ndarray) and samples_list.ndim == 1:
        samples_list = [samples_list]
    try:
        items = list(samples_list)
    except TypeError:
        raise ConfigError(
            f"invalid value for `samples_list`: {type(samples_list).__name__} "
            "(allowed: a list of 1D sample arrays, one per seed)"
        ) from None
    if not items:
        raise ConfigError(
            "invalid value for `samples_list`: [] (allowed: a list of 1D sample arrays, one per "
            "seed)"
        )
    return [_vector(f"samples_list[{i}]", s) for i, s in enumerate(items)]


# ------------------------------------------------------------------------------ coefficient of
# variation


def cv(samples: ArrayLike) -> tuple[float, float]:
    """Coefficient of variation of particle stresses (ALGORITHMS.md §7.6, DESIGN.md §2).

    Parameters
    ----------
    samples
        1D array of s_p with a positive mean.

    Returns
    -------
    cv_paper, cv_std
        ``cv_paper`` = (⟨s²⟩ − ⟨s⟩²)/⟨s⟩² (the paper's Eq. 4 as printed: variance over mean
        squared) and ``cv_std`` = √var/⟨s⟩ (the usual coefficient of variation), with the
        population variance (ddof = 0), so ``cv_paper == cv_std**2``.
    """
    s = _vector("samples", samples)
    mean = float(s.mean())
    if not mean > 0:
        raise ConfigError(
            f"invalid value for `samples`: mean {mean:g} (allowed: samples with a positive mean)"
        )
    var = float(np.mean((s - mean) ** 2))
    return var / mean**2, float(np.sqrt(var)) / mean


def cv_series(run_or_dir: RunLike) -> dict[str, FloatArray]:
    """:func:`cv` of s_p = −σ^p_yy at every output whose mean particle stress is positive.

    Returns
    -------
    dict
        ``output`` (indices), ``phi``, ``strain``, ``cv_paper``, ``cv_std`` and ``mean``
        (⟨s_p⟩ in Pa), arrays in output order.
    """
    import h5py

    run = _as_run(run_or_dir)
    cols: dict[str, list[float]] = {
        k: [] for k in ("output", "phi", "strain", "cv_paper", "cv_std", "mean")
    }
    with h5py.File(_results_path(run), "r") as h5:
        for index, name in _output_groups(h5):
            g = h5[name]
            s = -np.asarray(g["particle_stress"], dtype=float)[:, 1, 1]
            if s.size == 0 or not s.mean() > 0:
                continue
            cp, cs = cv(s)
            cols["output"].append(index)
            cols["phi"].append(float(g.attrs["phi"]))
            cols["strain"].append(float(g.attrs["strain"]))
            cols["cv_paper"].append(cp)
            cols["cv_std"].append(cs)
            cols["mean"].append(float(s.mean()))
    return {k: np.asarray(v, dtype=float) for k, v in cols.items()}


# ------------------------------------------------------------------------------ coordination


#: Series column of the mobile wall's stress: the top wall moves down at ``loading.wall_speed``
#: (:meth:`grancd.Config.walls`), the bottom one stays put.
MOBILE_WALL_STRESS = "sigma_yy_top"
_PLATES = (MOBILE_WALL_STRESS, "sigma_yy_bottom")
#: Readings of the jamming load (:func:`jamming_load`).
JAMMING_WALLS = ("mobile", "min")


def _require_columns(series: Mapping[str, ArrayLike], need: Sequence[str], why: str = "") -> None:
    missing = [k for k in need if k not in series]
    if missing:
        raise ConfigError(
            f"invalid value for `series`: missing columns {missing} (allowed: a series with "
            f"columns {', '.join(need)}{why})"
        )


def _check_jamming_wall(wall: str) -> str:
    if not isinstance(wall, str) or wall not in JAMMING_WALLS:
        raise ConfigError(
            f"invalid value for `wall`: {wall!r} (allowed: {', '.join(map(repr, JAMMING_WALLS))})"
        )
    return wall


def jamming_load(series: Mapping[str, ArrayLike], wall: str = "mobile") -> NDArray[np.float64]:
    """The stress the jamming point is read from, per output. The series' wall stresses are
    interval averages (the wall impulse over the output interval divided by its duration).

    ``wall="mobile"`` (the default, the paper's reading): the stress on the mobile (top) wall.
    ``wall="min"``: the smaller of the top and bottom plate stresses, a stricter reading in
    which the load must cross the packing (an impact of a few particles on the moving plate
    alone is not jamming). Raises :class:`~grancd.errors.ConfigError` for another ``wall`` or a
    series without the columns the reading needs."""
    need = (MOBILE_WALL_STRESS,) if _check_jamming_wall(wall) == "mobile" else _PLATES
    _require_columns(series, need, f" for wall={wall!r}")
    top = np.asarray(series[MOBILE_WALL_STRESS], dtype=float)
    if wall == "mobile":
        return top
    return np.minimum(top, np.asarray(series["sigma_yy_bottom"], dtype=float))


def series_jamming_point(
    series: Mapping[str, ArrayLike], e_star: float, threshold: float = 1e-5, wall: str = "mobile"
) -> JammingPoint | None:
    """:func:`jamming_point` of a series (columns ``strain``, ``phi`` and the wall stresses) on
    :func:`jamming_load` ``(series, wall)`` / ``e_star``."""
    e_star = check_range("e_star", e_star, low=0.0)
    _require_columns(series, ("strain", "phi"))
    load = jamming_load(series, wall) / e_star
    return jamming_point(series["strain"], series["phi"], load, threshold)


def z_excess_from_series(
    series: Mapping[str, ArrayLike], e_star: float, threshold: float = 1e-5, wall: str = "mobile"
) -> dict[str, Any]:
    """Coordination numbers against Φ − Φ_J, Φ_J from :func:`series_jamming_point`.

    Parameters
    ----------
    series
        Columns ``strain``, ``phi``, ``z``, ``z_no_rattlers``, ``z_walls`` and the wall
        stresses ``wall`` reads (:func:`jamming_load`).
    e_star
        Plane-strain modulus E* (Pa).
    threshold
        Jamming threshold s_J on ⟨σ_yy⟩/E*.
    wall
        ``"mobile"`` (default) or ``"min"``: the reading of :func:`jamming_load`.

    Returns
    -------
    dict
        Arrays ``phi_minus_phi_j``, ``phi``, ``z``, ``z_no_rattlers``, ``z_walls`` (every
        output), and floats ``phi_j``, ``strain_j``, ``z_at_jamming``,
        ``z_no_rattlers_at_jamming``, ``z_walls_at_jamming``, int ``jamming_index`` and str
        ``wall``.

    Raises
    ------
    ConfigError
        If a column is missing, ``e_star`` ≤ 0, ``wall`` is not a reading, or the series never
        jams.
    """
    e_star = check_range("e_star", e_star, low=0.0)
    _check_jamming_wall(wall)
    need = ("strain", "phi", "z", "z_no_rattlers", "z_walls")
    _require_columns(series, need)
    cols = {k: np.asarray(series[k], dtype=float) for k in need}
    jp = series_jamming_point(series, e_star, threshold, wall)
    if jp is None:
        load = jamming_load(series, wall) / e_star
        peak = float(np.max(load)) if load.size else 0.0
        raise ConfigError(
            f"invalid value for `series`: never jams (last ⟨σ_yy⟩/E* on wall={wall!r} ≤ "
            f"threshold {threshold:g}, peak {peak:.3g}) (allowed: a series that ends jammed)"
        )
    i = jp.index
    return {
        "phi_minus_phi_j": cols["phi"] - jp.phi,
        "phi": cols["phi"],
        "z": cols["z"],
        "z_no_rattlers": cols["z_no_rattlers"],
        "z_walls": cols["z_walls"],
        "phi_j": jp.phi,
        "strain_j": jp.strain,
        "jamming_index": i,
        "z_at_jamming": float(cols["z"][i]),
        "z_no_rattlers_at_jamming": float(cols["z_no_rattlers"][i]),
        "z_walls_at_jamming": float(cols["z_walls"][i]),
        "wall": wall,
    }


def z_excess(
    run_or_dir: RunLike, threshold: float | None = None, wall: str = "mobile"
) -> dict[str, Any]:
    """:func:`z_excess_from_series` of a run, with its E* and (default) its configured
    ``analysis.jamming_threshold`` (1e-5 unless changed)."""
    _check_jamming_wall(wall)
    run = _as_run(run_or_dir)
    if threshold is None:
        threshold = run.config.analysis.jamming_threshold
    return z_excess_from_series(run.series, run.config.material().E_star, threshold, wall)


# ------------------------------------------------------------------------------ non-affine


def non_affine_series(run_or_dir: RunLike) -> dict[str, FloatArray]:
    """⟨|u_na|⟩/(vδt) of every increment (outputs 1, 2, …; output 0 has no increment), from
    results.h5 (ALGORITHMS.md §7.9).

    Returns
    -------
    dict
        ``output``, ``phi``, ``strain`` and ``u_na`` arrays; ``phi`` is Φ at the end of the
        increment.
    """
    import h5py

    run = _as_run(run_or_dir)
    out: dict[str, list[float]] = {"output": [], "phi": [], "strain": [], "u_na": []}
    with h5py.File(_results_path(run), "r") as h5:
        for index, name in _output_groups(h5):
            if index == 0:
                continue
            a = h5[name].attrs
            out["output"].append(index)
            out["phi"].append(float(a["phi"]))
            out["strain"].append(float(a["strain"]))
            out["u_na"].append(float(a["non_affine_mean"]))
    return {k: np.asarray(v, dtype=float) for k, v in out.items()}


def non_affine_map(
    run_or_dir: RunLike, phi: float, tolerance: float = 0.01
) -> tuple[FloatArray, FloatArray, float]:
    """The stored nodal map |u_na|/(vδt) closest to ``phi`` (results.h5 keeps one for each
    ``analysis.nonaffine_map_phi`` target, at the first output at or beyond it).

    Parameters
    ----------
    run_or_dir
        A :class:`~grancd.Run` or its directory.
    phi
        One of the configured targets, or any Φ within ``tolerance`` of a stored map's Φ.
    tolerance
        Largest accepted |Φ(map) − ``phi``| when ``phi`` is not a configured target.

    Returns
    -------
    positions, values, phi_actual
        Node positions (n_nodes, 2) at the end of the increment, |u_na|/(vδt) per node
        (n_nodes,), and Φ of that output.
    """
    import h5py

    phi = check_range("phi", phi, low=0.0, high=1.0)
    tolerance = check_range("tolerance", tolerance, low=0.0)
    run = _as_run(run_or_dir)
    with h5py.File(_results_path(run), "r") as h5:
        maps = [
            (name, float(h5[name].attrs["phi"]))
            for _, name in _output_groups(h5)
            if "non_affine_nodes" in h5[name]
        ]
        chosen = None
        for name, _ in maps:
            targets = np.atleast_1d(h5[name].attrs.get("non_affine_map_phi", []))
            if np.any(np.abs(targets - phi) <= 1e-12):
                chosen = name
                break
        if chosen is None and maps:
            k = int(np.argmin([abs(p - phi) for _, p in maps]))
            if abs(maps[k][1] - phi) <= tolerance:
                chosen = maps[k][0]
        if chosen is None:
            stored = ", ".join(f"{p:.4f}" for _, p in maps) or "none"
            raise ConfigError(
                f"invalid value for `phi`: {phi:g} — no non-affine map stored within tolerance "
                f"{tolerance:g} in {str(run.path)!r} (allowed: Φ of a stored map: {stored}; "
                "set analysis.nonaffine_map_phi before the run)"
            )
        g = h5[chosen]
        positions = np.asarray(g["positions"], dtype=float)
        values = np.asarray(g["non_affine_nodes"], dtype=float)
        phi_actual = float(g.attrs["phi"])
    return positions, values, phi_actual


def _running_median(u: FloatArray, window: int) -> FloatArray:
    half = window // 2
    padded = np.pad(u, half, mode="reflect") if u.size > half else np.pad(u, half, mode="edge")
    view = np.lib.stride_tricks.sliding_window_view(padded, window)
    return np.median(view, axis=1)


def find_events(u_na: ArrayLike, factor: float = 5.0, window: int | None = None) -> NDArray[Any]:
    """Indices of the peaks of ``u_na`` above a robust baseline: the series' median (or its
    running median over ``window`` samples, for a drifting baseline) plus ``factor`` × the
    scaled median absolute deviation of the residual (1.4826·MAD, σ for Gaussian noise).

    Each maximal run of consecutive samples above the threshold is one event; its index is
    that of the run's largest sample.

    Parameters
    ----------
    u_na
        1D series, e.g. ``non_affine_series(run)["u_na"]``.
    factor
        Threshold in robust standard deviations (> 0).
    window
        Odd number ≥ 3 of samples of the running median; ``None`` for a constant baseline.

    Returns
    -------
    ndarray of int
        Indices into ``u_na``, increasing.
    """
    u = _vector("u_na", u_na)
    factor = check_range("factor", factor, low=0.0)
    if window is None:
        baseline: FloatArray | float = float(np.median(u))
    else:
        window = check_int("window", window, low=3)
        if window % 2 == 0:
            raise ConfigError(f"invalid value for `window`: {window} (allowed: odd integer >= 3)")
        baseline = _running_median(u, window)
    r = u - baseline
    mad = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    above = r > max(factor * mad, 0.0)
    if not above.any():
        return np.zeros(0, dtype=int)
    edges = np.diff(np.concatenate(([0], above.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return np.array(
        [s + int(np.argmax(u[s:e])) for s, e in zip(starts, ends, strict=True)], dtype=int
    )


def count_events(u_na: ArrayLike, factor: float = 5.0, window: int | None = None) -> int:
    """Number of non-affine events: ``len(find_events(u_na, factor, window))``."""
    return int(find_events(u_na, factor, window).size)


# ------------------------------------------------------------------------------ collapse


@dataclass(frozen=True)
class CollapseResult:
    """How far a family of curves is from one master curve.

    ``spread`` is the mean over ``grid`` of ``pointwise``: (max_i y_i − min_i y_i)/mean_i y_i,
    or max_i log10 y_i − min_i log10 y_i for a log collapse."""

    spread: float
    x_range: tuple[float, float]
    grid: FloatArray
    pointwise: FloatArray


def _common_grid(
    curves: list[tuple[FloatArray, FloatArray]],
    n_grid: int,
    x_range: tuple[float, float] | None,
) -> FloatArray:
    lo = max(float(x[0]) for x, _ in curves)
    hi = min(float(x[-1]) for x, _ in curves)
    if x_range is not None:
        try:
            a, b = (float(v) for v in x_range)
        except (TypeError, ValueError):
            raise ConfigError(
                f"invalid value for `x_range`: {x_range!r} (allowed: (low, high), low < high)"
            ) from None
        if not (a < b):
            raise ConfigError(
                f"invalid value for `x_range`: {x_range!r} (allowed: (low, high), low < high)"
            )
        lo, hi = max(lo, a), min(hi, b)
    if not lo < hi:
        raise ConfigError(
            f"invalid value for `curves`: their x ranges (clipped to x_range = {x_range}) do "
            f"not overlap (common range [{lo:g}, {hi:g}]) (allowed: curves sharing an x range "
            "of positive width)"
        )
    return np.linspace(lo, hi, n_grid)


def _pointwise_spread(ys: FloatArray, grid: FloatArray, log: bool) -> FloatArray:
    """Spread across the rows of ``ys`` (n_curves, n_grid) at each grid point."""
    if log:
        if np.any(ys <= 0):
            j = int(np.flatnonzero(np.any(ys <= 0, axis=0))[0])
            raise ConfigError(
                f"invalid value for `curves`: y ≤ 0 at x = {grid[j]:g} (allowed: positive y for "
                "log=True; restrict x_range)"
            )
        ly = np.log10(ys)
        return np.asarray(ly.max(axis=0) - ly.min(axis=0), dtype=float)
    mean = ys.mean(axis=0)
    if np.any(mean <= 0):
        j = int(np.flatnonzero(mean <= 0)[0])
        raise ConfigError(
            f"invalid value for `curves`: mean y = {mean[j]:g} ≤ 0 at x = {grid[j]:g} (allowed: "
            "a positive mean on the common x range; restrict x_range)"
        )
    return np.asarray((ys.max(axis=0) - ys.min(axis=0)) / mean, dtype=float)


def collapse(
    curves: Sequence[Curve],
    log: bool = False,
    n_grid: int = 100,
    x_range: tuple[float, float] | None = None,
) -> CollapseResult:
    """Spread of a family of curves y_i(x) about their collapse (e.g. ⟨σ_yy⟩/E* against Φ for
    several ν, or Z against Φ − Φ_J).

    Parameters
    ----------
    curves
        At least two curves ``(x, y)``; each is sorted by x and linearly interpolated.
    log
        Measure the spread of log10 y (absolute, in decades) instead of the relative spread.
    n_grid
        Number of evenly spaced points of the common grid (≥ 2).
    x_range
        Optional (low, high) further restricting the common x range (the intersection of the
        curves' ranges), e.g. to the jammed branch.

    Returns
    -------
    CollapseResult
        ``spread`` = mean over the grid of (max_i y_i − min_i y_i)/mean_i y_i (0 for identical
        curves; 2(c−1)/(c+1) for two curves differing by a factor c), or of
        max_i log10 y_i − min_i log10 y_i (log10 c) if ``log``.
    """
    n_grid = check_int("n_grid", n_grid, low=2)
    parsed = _curve_list("curves", curves)
    grid = _common_grid(parsed, n_grid, x_range)
    ys = np.array([np.interp(grid, x, y) for x, y in parsed])
    pointwise = _pointwise_spread(ys, grid, log)
    return CollapseResult(
        float(pointwise.mean()), (float(grid[0]), float(grid[-1])), grid, pointwise
    )


def _curve_list(name: str, curves: Sequence[Curve]) -> list[tuple[FloatArray, FloatArray]]:
    try:
        items = list(curves)
    except TypeError:
        raise ConfigError(
            f"invalid value for `{name}`: {type(curves).__name__} (allowed: a list of (x, y))"
        ) from None
    if len(items) < 2 and name == "curves":
        raise ConfigError(
            f"invalid value for `{name}`: {len(items)} curve(s) (allowed: at least 2 curves)"
        )
    if not items:
        raise ConfigError(f"invalid value for `{name}`: no curves (allowed: at least 1 curve)")
    return [_curve(f"{name}[{i}]", c) for i, c in enumerate(items)]


def collapse_bootstrap(
    curves_by_group: Mapping[Any, Sequence[Curve]],
    n_boot: int = 200,
    seed: int = 0,
    log: bool = False,
    n_grid: int = 100,
    x_range: tuple[float, float] | None = None,
    ci: float = 0.95,
) -> tuple[float, float, float]:
    """:func:`collapse` of the seed-averaged curves of each group, with a bootstrap confidence
    interval from resampling seeds within each group.

    All curves are interpolated onto one grid (the intersection of every seed's x range,
    clipped to ``x_range``); a group's curve is the mean of its seeds' curves there.

    Parameters
    ----------
    curves_by_group
        Group label (e.g. ν) → one curve ``(x, y)`` per seed; at least two groups.
    n_boot
        Number of bootstrap replicates; each draws, in every group, as many seeds as it has
        with replacement, averages them, and computes the spread.
    seed
        Seed of the random generator (numpy PCG64): equal inputs give equal results.
    log, n_grid, x_range
        As in :func:`collapse`.
    ci
        Confidence level of the percentile interval, in (0, 1).

    Returns
    -------
    spread, ci_low, ci_high
        Spread of the group means over all seeds, and the ``ci`` percentile interval of the
        replicates.
    """
    n_boot = check_int("n_boot", n_boot, low=1)
    n_grid = check_int("n_grid", n_grid, low=2)
    seed = check_int("seed", seed, low=0)
    ci = check_range("ci", ci, low=0.0, high=1.0)
    groups = _curve_groups(curves_by_group)
    grid = _common_grid([c for cs in groups.values() for c in cs], n_grid, x_range)
    stacks = [np.array([np.interp(grid, x, y) for x, y in cs]) for cs in groups.values()]
    spread = float(_pointwise_spread(np.array([s.mean(axis=0) for s in stacks]), grid, log).mean())
    rng = np.random.default_rng(seed)
    reps = np.empty(n_boot)
    for b in np.arange(n_boot):
        means = np.array([s[rng.integers(0, len(s), len(s))].mean(axis=0) for s in stacks])
        reps[b] = _pointwise_spread(means, grid, log).mean()
    lo, hi = np.quantile(reps, [(1 - ci) / 2, (1 + ci) / 2])
    return spread, float(lo), float(hi)


def _curve_groups(
    curves_by_group: Mapping[Any, Sequence[Curve]],
) -> dict[Any, list[tuple[FloatArray, FloatArray]]]:
    if not isinstance(curves_by_group, Mapping) or len(curves_by_group) < 2:
        shown = len(curves_by_group) if isinstance(curves_by_group, Mapping) else curves_by_group
        raise ConfigError(
            f"invalid value for `curves_by_group`: {shown!r} (allowed: a mapping of at least 2 "
            "group labels to lists of (x, y) curves, one per seed)"
        )
    return {
        label: _curve_list(f"curves_by_group[{label!r}]", cs)
        for label, cs in curves_by_group.items()
    }


# ------------------------------------------------------------------------------ claims


@dataclass(frozen=True)
class ClaimVerdict:
    """Whether a claim of the paper holds in our data, the number it rests on, and why.

    ``holds`` is ``value <= threshold`` for :func:`claim_collapse` and
    :func:`claim_independent`, and ``value < threshold`` for :func:`claim_decreasing`."""

    holds: bool
    value: float
    threshold: float
    text: str
    details: dict[str, float] = field(default_factory=dict)


def claim_collapse(
    curves_by_group: Mapping[Any, Sequence[Curve]],
    tolerance: float,
    *,
    what: str = "curves",
    log: bool = False,
    n_grid: int = 100,
    x_range: tuple[float, float] | None = None,
    n_boot: int = 200,
    seed: int = 0,
) -> ClaimVerdict:
    """Claim "the curves of all groups collapse": the spread (:func:`collapse_bootstrap`) of the
    seed-averaged curves is at most ``tolerance``.

    Parameters
    ----------
    curves_by_group
        Group label → one curve per seed (a group with a single seed is allowed).
    tolerance
        Largest spread accepted as a collapse (relative, or decades if ``log``).
    what
        Name of the curves in the verdict's text, e.g. ``"σ_yy/E* vs Φ"``.

    Returns
    -------
    ClaimVerdict
        ``value`` = spread; ``details`` holds ``ci_low``, ``ci_high``, ``x_low``, ``x_high``.
    """
    tolerance = check_range("tolerance", tolerance, low=0.0, low_inclusive=True)
    spread, lo, hi = collapse_bootstrap(
        curves_by_group, n_boot=n_boot, seed=seed, log=log, n_grid=n_grid, x_range=x_range
    )
    groups = _curve_groups(curves_by_group)
    grid = _common_grid([c for cs in groups.values() for c in cs], n_grid, x_range)
    holds = spread <= tolerance
    unit = " decades" if log else ""
    text = (
        f"{what} {'collapse' if holds else 'do not collapse'} over {len(groups)} groups: "
        f"spread {spread:.3g}{unit} (95% CI {lo:.3g}–{hi:.3g}) "
        f"{'≤' if holds else '>'} {tolerance:.3g} on x ∈ [{grid[0]:.4g}, {grid[-1]:.4g}]"
    )
    details = {"ci_low": lo, "ci_high": hi, "x_low": float(grid[0]), "x_high": float(grid[-1])}
    return ClaimVerdict(bool(holds), spread, tolerance, text, details)


def claim_independent(
    values_by_group: Mapping[Any, ArrayLike | float],
    scatter_by_group: Mapping[Any, float] | None = None,
    k: float = 2.0,
    *,
    what: str = "value",
) -> ClaimVerdict:
    """Claim "the value does not depend on the group" (e.g. ε_J independent of ν): for every
    pair of groups, |m_a − m_b| ≤ k·√(se_a² + se_b²).

    Parameters
    ----------
    values_by_group
        Group label → per-seed values (or a single group mean). m_g is their mean.
    scatter_by_group
        Group label → standard error of m_g. Default: std(ddof=1)/√n of that group's values
        (needs at least two values per group).
    k
        Number of combined standard errors a difference may reach (> 0).
    what
        Name of the value in the verdict's text.

    Returns
    -------
    ClaimVerdict
        ``value`` = max over pairs of |m_a − m_b| / √(se_a² + se_b²) (``inf`` if a difference
        meets zero scatter), ``threshold`` = k; ``details`` holds ``max_difference`` and
        ``combined_se`` of that pair.
    """
    k = check_range("k", k, low=0.0)
    if not isinstance(values_by_group, Mapping) or len(values_by_group) < 2:
        raise ConfigError(
            f"invalid value for `values_by_group`: {values_by_group!r} (allowed: a mapping of at "
            "least 2 group labels to values)"
        )
    means: dict[Any, float] = {}
    errors: dict[Any, float] = {}
    for label, raw in values_by_group.items():
        v = _vector(f"values_by_group[{label!r}]", np.atleast_1d(np.asarray(raw, dtype=float)))
        means[label] = float(v.mean())
        if scatter_by_group is not None:
            if label not in scatter_by_group:
                raise ConfigError(
                    f"invalid value for `scatter_by_group`: no entry for group {label!r} "
                    f"(allowed: a standard error for each of {list(values_by_group)})"
                )
            errors[label] = check_range(
                f"scatter_by_group[{label!r}]",
                scatter_by_group[label],
                low=0.0,
                low_inclusive=True,
            )
        elif v.size < 2:
            raise ConfigError(
                f"invalid value for `values_by_group[{label!r}]`: {v.size} value (allowed: at "
                "least 2 per-seed values, or pass scatter_by_group)"
            )
        else:
            errors[label] = float(v.std(ddof=1) / np.sqrt(v.size))
    labels = list(means)
    worst, diff_w, se_w = 0.0, 0.0, 0.0
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            diff = abs(means[a] - means[b])
            se = float(np.hypot(errors[a], errors[b]))
            z = diff / se if se > 0 else (0.0 if diff == 0 else float("inf"))
            if z >= worst:
                worst, diff_w, se_w = z, diff, se
    holds = worst <= k
    shown = ", ".join(f"{lab}: {means[lab]:.4g}±{errors[lab]:.2g}" for lab in labels)
    text = (
        f"{what} {'independent of' if holds else 'depends on'} the group: largest difference "
        f"{diff_w:.3g} = {worst:.2f} combined s.e. {'≤' if holds else '>'} {k:g} ({shown})"
    )
    return ClaimVerdict(
        bool(holds), worst, k, text, {"max_difference": diff_w, "combined_se": se_w}
    )


def claim_decreasing(
    x: ArrayLike,
    y: ArrayLike,
    beyond: float,
    max_rho: float = 0.0,
    *,
    what: str = "y",
) -> ClaimVerdict:
    """Claim "y decreases with x beyond ``beyond``" (e.g. C_v beyond Φ_J): the Spearman
    rank correlation of (x, y) over x > ``beyond`` is below ``max_rho``.

    Parameters
    ----------
    x, y
        1D arrays of the same length.
    beyond
        Only points with x > ``beyond`` count (at least 3 must).
    max_rho
        The claim holds if ρ < ``max_rho``, in (−1, 1]; 0 asks only for a negative trend,
        e.g. −0.5 for a clear one.
    what
        Name of the curve in the verdict's text.

    Returns
    -------
    ClaimVerdict
        ``value`` = Spearman ρ; ``details`` holds ``negative_slope_fraction`` (fraction of
        consecutive increments, in x order, with y decreasing) and ``n_points``.
    """
    from scipy.stats import spearmanr

    xs = _vector("x", x)
    ys = _vector("y", y)
    if xs.shape != ys.shape:
        raise ConfigError(
            f"invalid value for `y`: length {ys.size} (allowed: the length of x, {xs.size})"
        )
    beyond = check_range("beyond", beyond)
    max_rho = check_range("max_rho", max_rho, low=-1.0, high=1.0, high_inclusive=True)
    keep = xs > beyond
    n = int(np.count_nonzero(keep))
    if n < 3:
        raise ConfigError(
            f"invalid value for `beyond`: {beyond:g} leaves {n} points (allowed: at least 3 "
            f"points with x > beyond; x spans [{xs.min():.4g}, {xs.max():.4g}])"
        )
    xk, yk = xs[keep], ys[keep]
    order = np.argsort(xk, kind="stable")
    xk, yk = xk[order], yk[order]
    if np.all(yk == yk[0]) or np.all(xk == xk[0]):
        rho = 0.0
    else:
        rho = float(spearmanr(xk, yk).statistic)
    frac = float(np.mean(np.diff(yk) < 0))
    holds = rho < max_rho
    text = (
        f"{what} {'decreases' if holds else 'does not decrease'} beyond {beyond:.4g}: Spearman "
        f"ρ = {rho:.3f} {'<' if holds else '≥'} {max_rho:g} over {n} points "
        f"({frac:.0%} of steps down)"
    )
    return ClaimVerdict(
        bool(holds), rho, max_rho, text, {"negative_slope_fraction": frac, "n_points": float(n)}
    )
