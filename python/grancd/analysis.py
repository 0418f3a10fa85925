"""Analyses of compaction runs (docs/method.md#analyses): the jamming point and its sensitivity to
the stress threshold, particle-stress statistics (pdf, coefficient of variation), coordination
against Φ − Φ_J, non-affine displacement series, maps and events, collapse measures of curve
families with bootstrap intervals, and verdicts on the paper's claims.

Pure functions work on arrays; the readers (``particle_stress_samples``, ``cv_series``,
``z_excess``, ``non_affine_series``, ``non_affine_map``) take a :class:`~grancd.Run` or a run
directory. Every invalid input raises :class:`~grancd.errors.ConfigError` naming the parameter,
its value and the allowed range.
"""

from __future__ import annotations

import itertools
import math
import os
import pathlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ConfigError, check_int, check_range
from .simulation import (
    QUASI_STATIC_KINETIC_RATIO,
    QUASI_STATIC_WALL_MISMATCH,
    Run,
    csv_file,
    load,
    open_results,
)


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
    start = _first_for_good(s > threshold)
    if start is None:
        return None
    return JammingPoint(start, float(eps[start]), float(ph[start]), threshold)


def _first_for_good(holds: NDArray[np.bool_]) -> int | None:
    """The first index from which ``holds`` is true at every later index, or None."""
    fails = np.flatnonzero(~holds)
    start = 0 if fails.size == 0 else int(fails[-1]) + 1
    return None if start >= len(holds) else start


def has_backbone(n_rattlers: ArrayLike, n_particles: int) -> NDArray[np.bool_]:
    """Per output, whether some particle is not a rattler (the contact network has a
    backbone, and Z* of the series is defined there)."""
    n_particles = check_int("n_particles", n_particles, low=1)
    return _vector("n_rattlers", n_rattlers) < n_particles


def backbone_point(series: Mapping[str, ArrayLike], n_particles: int) -> JammingPoint | None:
    """The first output from which the packing has a backbone (not every particle a rattler,
    :func:`grancd.observe.rattlers`) at every later output. Without friction (three contacts
    to stay) it marks a rigid network, which the wall-stress reading of :func:`jamming_point`
    does not require; with friction the two-contact rule is met by force chains long before
    jamming. ``threshold`` of the result is nan; ``None`` if the series never has one for
    good."""
    start = _first_for_good(has_backbone(series["n_rattlers"], n_particles))
    if start is None:
        return None
    eps, ph = np.asarray(series["strain"], float), np.asarray(series["phi"], float)
    return JammingPoint(start, float(eps[start]), float(ph[start]), float("nan"))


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
    if csv_file(path / "series.csv") is None or not (path / "config.toml").is_file():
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


def _stress_outputs(
    run: Run, phi_target: float
) -> tuple[NDArray[Any], FloatArray, FloatArray, Callable[[int], FloatArray]]:
    """Output indices, Φ and ε of the outputs whose particle stresses are stored, and a reader
    of σ^p_yy at one of them: every output of results.h5, or the digest's grid outputs (which
    answer only a target on its Φ grid: another output could be the closer one)."""
    from . import digest

    if not digest.answers_for(run.path):
        with open_results(_results_path(run)) as h5:
            groups = _output_groups(h5)
            phis = np.array([float(h5[name].attrs["phi"]) for _, name in groups])
            strains = np.array([float(h5[name].attrs["strain"]) for _, name in groups])
        names = dict(groups)

        def read(index: int) -> FloatArray:
            with open_results(_results_path(run)) as h5:
                return np.asarray(h5[names[index]]["particle_stress"], dtype=float)[:, 1, 1]

        return np.array([i for i, _ in groups], dtype=int), phis, strains, read
    if not digest.on_grid(phi_target):
        raise ConfigError(
            f"invalid value for `phi_target`: {phi_target:g} — {str(run.path)!r} has no "
            f"results.h5 and its digest keeps particle stresses at Φ = {digest.PHI_STEP:g} k "
            "only (allowed: a multiple of 0.01, or a run directory with results.h5)"
        )
    obs = digest.read_observables(run.path)
    stored = digest.read_particle_stress(run.path)
    keep = np.isin(obs["output"].astype(int), list(stored))
    return (
        obs["output"][keep].astype(int),
        obs["phi"][keep],
        obs["strain"][keep],
        lambda index: stored[index],
    )


def particle_stress_samples(
    run_or_dir: RunLike, phi_target: float, tolerance: float = 5e-3
) -> tuple[FloatArray, StressSamples]:
    """The compressive stress s_p = −σ^p_yy of every particle at the output whose Φ is closest
    to ``phi_target`` (docs/method.md#analyses).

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
    phi_target = check_range("phi_target", phi_target, low=0.0, high=1.0)
    tolerance = check_range("tolerance", tolerance, low=0.0)
    run = _as_run(run_or_dir)
    indices, phis, strains, stress_yy = _stress_outputs(run, phi_target)
    if not indices.size:
        raise ConfigError(
            f"invalid value for `run_or_dir`: {str(run.path)!r} has no outputs in "
            "results.h5 (allowed: a run with at least one output)"
        )
    k = int(np.argmin(np.abs(phis - phi_target)))
    if abs(phis[k] - phi_target) > tolerance:
        raise ConfigError(
            f"invalid value for `phi_target`: {phi_target:g} — the run {str(run.path)!r} "
            f"covers Φ in [{phis.min():.6g}, {phis.max():.6g}], closest output Φ = "
            f"{phis[k]:.6g} (allowed: within tolerance {tolerance:g} of an output's Φ)"
        )
    index, strain = int(indices[k]), float(strains[k])
    samples = -stress_yy(index)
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
    """Probability density of s_p / ⟨s⟩ pooled over seeds (docs/method.md#analyses).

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
        Number of histogram bins (25–40 resolve the peak and the tails of a few hundred particles
        per state without empty bins).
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
    """Coefficient of variation of particle stresses (docs/method.md#analyses,
    docs/method.md#reference-setup).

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
    from . import digest

    run = _as_run(run_or_dir)
    if digest.answers_for(run.path):
        obs = digest.read_observables(run.path)
        keep = obs["particle_stress_mean"] > 0
        return {
            "output": obs["output"][keep],
            "phi": obs["phi"][keep],
            "strain": obs["strain"][keep],
            "cv_paper": obs["cv_paper"][keep],
            "cv_std": obs["cv_std"][keep],
            "mean": obs["particle_stress_mean"][keep],
        }
    cols: dict[str, list[float]] = {
        k: [] for k in ("output", "phi", "strain", "cv_paper", "cv_std", "mean")
    }
    with open_results(_results_path(run)) as h5:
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


def loose_stress(
    series: Mapping[str, ArrayLike], e_star: float, wall: str = "mobile", z_below: float = 1.0
) -> float:
    """The largest :func:`jamming_load` ``/ e_star`` over the outputs after the first whose
    coordination number Z is below ``z_below``: what the plates carry while the packing has
    fewer than one contact per particle and no load path across it (the impacts of loose
    particles on a moving plate). It is the fluctuation floor a jamming threshold must clear.
    NaN if no output is that loose."""
    e_star = check_range("e_star", e_star, low=0.0)
    _require_columns(series, ("z",))
    load = jamming_load(series, wall) / e_star
    z = np.asarray(series["z"], dtype=float)
    loose = np.flatnonzero(z < z_below)
    loose = loose[loose > 0]
    return float(load[loose].max()) if loose.size else float("nan")


def series_jamming_point(
    series: Mapping[str, ArrayLike], e_star: float, threshold: float = 1e-5, wall: str = "mobile"
) -> JammingPoint | None:
    """:func:`jamming_point` of a series (columns ``strain``, ``phi`` and the wall stresses) on
    :func:`jamming_load` ``(series, wall)`` / ``e_star``."""
    e_star = check_range("e_star", e_star, low=0.0)
    _require_columns(series, ("strain", "phi"))
    load = jamming_load(series, wall) / e_star
    return jamming_point(series["strain"], series["phi"], load, threshold)


@dataclass(frozen=True)
class QuasiStatic:
    """How far a run stayed quasi-static from some Φ on (:func:`quasi_static`)."""

    #: Outputs at or past ``phi_from``.
    outputs: int
    #: Kinetic over elastic energy at those outputs: median, largest, and the Φ of the largest.
    kinetic_ratio_median: float
    kinetic_ratio_max: float
    phi_at_max: float
    #: Share of those outputs whose ratio exceeds ``QUASI_STATIC_KINETIC_RATIO``.
    share_dynamic: float
    #: Median and largest ``|σ_top − σ_bottom| / σ_top`` of the wall stresses there, and the
    #: share of those outputs where it exceeds ``QUASI_STATIC_WALL_MISMATCH``.
    wall_mismatch_median: float
    wall_mismatch_max: float
    share_mismatched: float


def quasi_static(series: Mapping[str, ArrayLike], phi_from: float) -> QuasiStatic | None:
    """Kinetic over elastic energy and top/bottom wall-stress mismatch of a series at the
    outputs with Φ ≥ ``phi_from`` (None if there are none). Under θ = ½ the integrator damps
    nothing, so the elastic energy a rearrangement releases stays in vibrations until the
    contacts dissipate it: these numbers say which parts of a curve were read out of
    equilibrium.

    >>> s = {"phi": [0.80, 0.85, 0.90], "kinetic_energy": [5.0, 0.01, 1.0],
    ...      "elastic_energy": [1.0, 100.0, 200.0], "sigma_yy_top": [1.0, 10.0, 20.0],
    ...      "sigma_yy_bottom": [0.0, 9.0, 20.0]}
    >>> q = quasi_static(s, 0.85)
    >>> (q.outputs, q.kinetic_ratio_max, q.phi_at_max, q.share_dynamic, q.wall_mismatch_max)
    (2, 0.005, 0.9, 0.5, 0.1)
    >>> q.share_mismatched  # 10 % and 0 % against the 5 % a run warns at
    0.5
    """
    need = ("phi", "kinetic_energy", "elastic_energy", "sigma_yy_top", "sigma_yy_bottom")
    _require_columns(series, need)
    c = {k: np.asarray(series[k], dtype=float) for k in need}
    at = (c["phi"] >= phi_from) & (c["elastic_energy"] > 0) & (c["sigma_yy_top"] > 0)
    if not at.any():
        return None
    ratio = c["kinetic_energy"][at] / c["elastic_energy"][at]
    top, bottom = c["sigma_yy_top"][at], c["sigma_yy_bottom"][at]
    mismatch = np.abs(top - bottom) / top
    i = int(np.argmax(ratio))
    return QuasiStatic(
        outputs=int(at.sum()),
        kinetic_ratio_median=float(np.median(ratio)),
        kinetic_ratio_max=float(ratio[i]),
        phi_at_max=float(c["phi"][at][i]),
        share_dynamic=float(np.mean(ratio > QUASI_STATIC_KINETIC_RATIO)),
        wall_mismatch_median=float(np.median(mismatch)),
        wall_mismatch_max=float(np.max(mismatch)),
        share_mismatched=float(np.mean(mismatch > QUASI_STATIC_WALL_MISMATCH)),
    )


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
    results.h5 (docs/method.md#analyses).

    Returns
    -------
    dict
        ``output``, ``phi``, ``strain`` and ``u_na`` arrays; ``phi`` is Φ at the end of the
        increment.
    """
    from . import digest

    run = _as_run(run_or_dir)
    if digest.answers_for(run.path):
        obs = digest.read_observables(run.path)
        keep = obs["output"] != 0
        return {
            "output": obs["output"][keep],
            "phi": obs["phi"][keep],
            "strain": obs["strain"][keep],
            "u_na": obs["non_affine_mean"][keep],
        }
    out: dict[str, list[float]] = {"output": [], "phi": [], "strain": [], "u_na": []}
    with open_results(_results_path(run)) as h5:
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
    phi = check_range("phi", phi, low=0.0, high=1.0)
    tolerance = check_range("tolerance", tolerance, low=0.0)
    run = _as_run(run_or_dir)
    maps = _stored_maps(run)
    chosen = next((m for m in maps if np.any(np.abs(m["targets"] - phi) <= 1e-12)), None)
    if chosen is None and maps:
        k = int(np.argmin([abs(m["phi"] - phi) for m in maps]))
        if abs(maps[k]["phi"] - phi) <= tolerance:
            chosen = maps[k]
    if chosen is None:
        stored = ", ".join(f"{m['phi']:.4f}" for m in maps) or "none"
        raise ConfigError(
            f"invalid value for `phi`: {phi:g} — no non-affine map stored within tolerance "
            f"{tolerance:g} in {str(run.path)!r} (allowed: Φ of a stored map: {stored}; "
            "set analysis.nonaffine_map_phi before the run)"
        )
    return chosen["positions"], chosen["values"], chosen["phi"]


def _stored_maps(run: Run) -> list[dict[str, Any]]:
    """The nodal non-affine maps a run stored, in output order (as
    :func:`grancd.digest.read_maps` gives them), from results.h5 or else from the digest."""
    from . import digest

    if digest.answers_for(run.path):
        return digest.read_maps(run.path)
    with open_results(_results_path(run)) as h5:
        return [
            {
                "output": index,
                "phi": float(h5[name].attrs["phi"]),
                "targets": np.atleast_1d(
                    np.asarray(h5[name].attrs.get("non_affine_map_phi", []), dtype=float)
                ),
                "positions": np.asarray(h5[name]["positions"], dtype=float),
                "values": np.asarray(h5[name]["non_affine_nodes"], dtype=float),
            }
            for index, name in _output_groups(h5)
            if "non_affine_nodes" in h5[name]
        ]


def _running_median(u: FloatArray, window: int) -> FloatArray:
    half = window // 2
    padded = np.pad(u, half, mode="reflect") if u.size > half else np.pad(u, half, mode="edge")
    view = np.lib.stride_tricks.sliding_window_view(padded, window)
    return np.median(view, axis=1)


def find_events(
    u_na: ArrayLike, factor: float = 5.0, window: int | None = None, release: float = 1.0
) -> NDArray[Any]:
    """Indices of the peaks of ``u_na`` above a robust baseline: the series' median (or its
    running median over ``window`` samples, for a drifting baseline) plus ``factor`` × the
    scaled median absolute deviation of the residual (1.4826·MAD, σ for Gaussian noise).

    An event starts where the residual exceeds ``factor`` robust standard deviations and lasts
    until it falls back below ``release`` of them (a trigger with hysteresis): each maximal run
    of samples above the release level that reaches the threshold is one event, and its index
    is that of the run's largest sample. So an episode whose samples alternate about the
    threshold from one output to the next (an oscillating rearrangement) is one event, not one
    per excursion.

    Parameters
    ----------
    u_na
        1D series, e.g. ``non_affine_series(run)["u_na"]``.
    factor
        Threshold in robust standard deviations (> 0).
    window
        Odd number ≥ 3 of samples of the running median; ``None`` for a constant baseline.
    release
        Level, in robust standard deviations (0 ≤ release ≤ ``factor``), below which an event
        ends; ``release = factor`` counts every excursion above the threshold separately.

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
    release = check_range(
        "release", release, low=0.0, high=factor, low_inclusive=True, high_inclusive=True
    )
    r = u - baseline
    mad = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    above = r > max(factor * mad, 0.0)
    if not above.any():
        return np.zeros(0, dtype=int)
    held = r > max(release * mad, 0.0)
    edges = np.diff(np.concatenate(([0], held.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return np.array(
        [s + int(np.argmax(u[s:e])) for s, e in zip(starts, ends, strict=True) if above[s:e].any()],
        dtype=int,
    )


def count_events(
    u_na: ArrayLike, factor: float = 5.0, window: int | None = None, release: float = 1.0
) -> int:
    """Number of non-affine events: ``len(find_events(u_na, factor, window, release))``."""
    return int(find_events(u_na, factor, window, release).size)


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


def _spread_units(ys: FloatArray, grid: FloatArray, log: bool) -> tuple[FloatArray, FloatArray]:
    """``ys`` (…, n_grid) in the units a spread is measured in: (log10 y, 1) if ``log``, else
    (y, mean y over every curve at each grid point), so that a difference of the first divided
    by the second is the spread (decades, or relative)."""
    if log:
        if np.any(ys <= 0):
            flat = ys.reshape(-1, ys.shape[-1])
            j = int(np.flatnonzero(np.any(flat <= 0, axis=0))[0])
            raise ConfigError(
                f"invalid value for `curves`: y ≤ 0 at x = {grid[j]:g} (allowed: positive y for "
                "log=True; restrict x_range)"
            )
        return np.log10(ys), np.ones(ys.shape[-1])
    mean = ys.reshape(-1, ys.shape[-1]).mean(axis=0)
    if np.any(mean <= 0):
        j = int(np.flatnonzero(mean <= 0)[0])
        raise ConfigError(
            f"invalid value for `curves`: mean y = {mean[j]:g} ≤ 0 at x = {grid[j]:g} (allowed: "
            "a positive mean on the common x range; restrict x_range)"
        )
    return ys, mean


def _pointwise_spread(ys: FloatArray, grid: FloatArray, log: bool) -> FloatArray:
    """Spread across the rows of ``ys`` (n_curves, n_grid) at each grid point."""
    t, scale = _spread_units(ys, grid, log)
    return np.asarray((t.max(axis=0) - t.min(axis=0)) / scale, dtype=float)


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

HOLDS = "holds"
DOES_NOT_HOLD = "does not hold"
INCONCLUSIVE = "inconclusive"
#: The verdicts a claim can receive.
VERDICTS = (HOLDS, DOES_NOT_HOLD, INCONCLUSIVE)

#: A calibrated tolerance is K_SEED × the seed-to-seed standard deviation of what the claim
#: compares (the paper's error bars are that scatter). A first guess: three seed-averaged
#: curves that differ by seed scatter alone spread by about one seed s.d.
K_SEED = 2.0
#: A negative control must miss the claim's tolerance by at least this factor for the claim to
#: hold: a test its control passes as well cannot tell the claim from its negation.
CONTROL_FACTOR = 3.0
#: Significance level of the shuffle controls (group labels within each seed, order of a
#: series).
SHUFFLE_ALPHA = 0.05
#: Largest number of label assignments the label shuffle enumerates; beyond, a seeded sample.
MAX_SHUFFLES = 4096
#: Event thresholds (robust standard deviations above the baseline, see :func:`find_events`)
#: the events claim must agree at; the middle one is the one reported.
EVENT_FACTORS = (3.0, 5.0, 8.0)


#: Coverage of the single-seed tolerances of :func:`null_factor`: a claim that is true in fact
#: passes its test this often when the statistic varies by seed scatter alone.
NULL_COVERAGE = 0.95


def range_quantile(groups: int, coverage: float = NULL_COVERAGE) -> float:
    """The ``coverage`` quantile of the range (max − min) of ``groups`` independent standard
    normal values: P(R ≤ r) = G ∫ φ(x) [Φ(x + r) − Φ(x)]^(G−1) dx, solved for r.

    A collapse of G single-seed curves that differ by seed scatter σ alone spreads by about
    this × σ (exactly, for curves offset by a constant): 2.77 for 2 groups, 3.31 for 3."""
    from scipy import integrate, optimize, stats

    groups = check_int("groups", groups, low=2)
    coverage = check_range("coverage", coverage, low=0.0, high=1.0)

    def below(r: float) -> float:
        def f(x: float) -> float:
            return stats.norm.pdf(x) * (stats.norm.cdf(x + r) - stats.norm.cdf(x)) ** (groups - 1)

        return groups * integrate.quad(f, -10.0, 10.0, epsabs=1e-12)[0] - coverage

    return float(optimize.brentq(below, 1e-6, 20.0, xtol=1e-10))


def null_factor(kind: str, groups: int = 2, coverage: float = NULL_COVERAGE) -> float:
    """The factor f such that a single-seed statistic stays within f × its seed scatter with
    probability ``coverage`` when the claim is true and only seed scatter moves it (Gaussian
    scatter): ``"collapse"`` (the range of ``groups`` curves, :func:`range_quantile`),
    ``"difference"`` (two-sided, |d| of one paired difference) or ``"one_sided"`` (a trend or
    an excess that must clear zero)."""
    from scipy import stats

    if kind == "collapse":
        return range_quantile(groups, coverage)
    if kind == "difference":
        return float(stats.norm.ppf(0.5 + coverage / 2))
    if kind == "one_sided":
        return float(stats.norm.ppf(coverage))
    raise ConfigError(
        f"invalid value for `kind`: {kind!r} (allowed: collapse, difference, one_sided)"
    )


@dataclass(frozen=True)
class ClaimVerdict:
    """A verdict on one of the paper's claims and the numbers it rests on.

    The rules, shared by every claim: it "does not hold" if its statistic misses the tolerance
    (for a directional claim, "decreases" or "more": if it lies beyond the tolerance mirrored
    to the other side of zero), or a shuffle control shows the dependence the claim denies; it
    "holds" if the statistic is within tolerance and every negative control is available and
    clearly fails the same test; otherwise it is "inconclusive". With fewer than two seeds the
    tolerance is a declared default and :attr:`calibration` says "uncalibrated (1 seed)"."""

    #: One of :data:`VERDICTS`.
    verdict: str
    statistic: float
    tolerance: float
    #: How the tolerance was obtained, e.g. "2 × seed s.d. 0.012" or "declared default 0.15".
    tolerance_rule: str
    #: Seeds the statistic is computed from (those common to every group).
    n_seeds: int
    #: The negative-control statistic (nan when unavailable) and the rule it must pass.
    control: float
    control_rule: str
    reason: str
    #: One line: statistic, tolerance and its rule, controls, reason.
    text: str
    #: The claim's numbers. Every claim gives ``one_seed_scatter``: the seed-to-seed s.d. of what
    #: one seed contributes (a curve; a paired difference; a rank correlation; nan with one
    #: seed), and ``one_seed_factor`` (:func:`null_factor`): a single-seed run of the same setup
    #: is judged against one_seed_factor × one_seed_scatter.
    details: dict[str, float] = field(default_factory=dict)

    @property
    def holds(self) -> bool:
        return self.verdict == HOLDS

    @property
    def calibration(self) -> str:
        if self.n_seeds < 2:
            if " borrowed from " in self.tolerance_rule:
                return f"borrowed calibration ({self.n_seeds} seed)"
            return f"uncalibrated ({self.n_seeds} seed)"
        return f"calibrated on {self.n_seeds} seeds"


@dataclass(frozen=True)
class _Check:
    """A negative control: passed (True), failed (False) or unavailable (None). A failed check
    that ``refutes`` shows the effect the claim denies; any other failure leaves the claim
    untested."""

    passed: bool | None
    note: str
    refutes: bool = False


def _decide(
    within: bool, miss_note: str, checks: Sequence[_Check], refuted: bool | None = None
) -> tuple[str, str]:
    """The verdict and its reason under the rules of :class:`ClaimVerdict`. ``refuted``
    (default: ``not within``) is whether the statistic shows the opposite of the claim; a
    directional claim ("decreases", "more") whose statistic is neither within its tolerance
    nor refuted is unresolved, hence inconclusive."""
    if not within:
        return (DOES_NOT_HOLD if refuted is None or refuted else INCONCLUSIVE), miss_note
    for c in checks:
        if c.refutes and c.passed is False:
            return DOES_NOT_HOLD, c.note
    for c in checks:
        if c.passed is not True:
            return INCONCLUSIVE, c.note
    return HOLDS, "meets its tolerance, and every control fails clearly"


@dataclass(frozen=True)
class BorrowedTolerance:
    """A single-seed tolerance calibrated elsewhere: ``value`` = the null factor × the scatter
    one seed contributes in the runs named by ``source`` (e.g. the medium scale's three seeds),
    for claims tested on one seed, which has no scatter of its own."""

    value: float
    source: str


#: A claim's tolerance with a single seed: a declared number, or one borrowed from a
#: calibration on several seeds.
DefaultTolerance = float | BorrowedTolerance


def _default_tolerance(
    value: DefaultTolerance,
    low: float = 0.0,
    high: float | None = None,
    low_inclusive: bool = True,
) -> DefaultTolerance:
    """Check ``default_tolerance`` (a number, or a :class:`BorrowedTolerance`'s value)."""
    bounds: dict[str, Any] = {"low": low, "high": high, "low_inclusive": low_inclusive}
    if isinstance(value, BorrowedTolerance):
        check_range("default_tolerance.value", value.value, **bounds)
        return value
    return check_range("default_tolerance", value, **bounds)


def _one_seed_rule(default: DefaultTolerance) -> tuple[float, str]:
    if isinstance(default, BorrowedTolerance):
        return default.value, f"{default.value:.3g} borrowed from {default.source} (1 seed)"
    return default, f"declared default {default:.3g}, uncalibrated (1 seed)"


def _seed_tolerance(
    seed_sd: float,
    n_seeds: int,
    k: float,
    default: DefaultTolerance,
    resolution: float = 0.0,
    scatter: str = "seed s.d.",
) -> tuple[float, str]:
    """k × ``seed_sd`` (at least ``resolution``) with two seeds or more, else ``default``;
    ``scatter`` names what ``seed_sd`` is in the rule's text."""
    if n_seeds < 2:
        tol, rule = _one_seed_rule(default)
    else:
        tol, rule = k * seed_sd, f"{k:g} × {scatter} {seed_sd:.3g}"
    if resolution > tol:
        return resolution, f"{rule}, raised to the resolution {resolution:.3g}"
    return tol, rule


def _seeds(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def _times(value: float, tolerance: float) -> float:
    """``value`` in units of ``tolerance`` (inf for a positive value against zero)."""
    if tolerance > 0:
        return value / tolerance
    return 0.0 if value == 0 else float("inf")


def _seed_families(name: str, families: Any) -> tuple[list[Any], list[Any], list[list[Any]]]:
    """Group labels, the seeds present in every group (the first group's order) and the values
    ``families[g][s]`` of a mapping group → seed → value. Only common seeds are kept: the same
    seed is the same initial packing in every group, so a seed missing from one group would
    bias the comparison by its packing."""
    if not isinstance(families, Mapping) or len(families) < 2:
        shown = len(families) if isinstance(families, Mapping) else type(families).__name__
        raise ConfigError(
            f"invalid value for `{name}`: {shown!r} (allowed: a mapping of at least 2 group "
            "labels to mappings seed → value)"
        )
    for label, family in families.items():
        if not isinstance(family, Mapping) or not family:
            raise ConfigError(
                f"invalid value for `{name}[{label!r}]`: {family!r} (allowed: a non-empty "
                "mapping seed → value)"
            )
    first = next(iter(families.values()))
    seeds = [s for s in first if all(s in f for f in families.values())]
    if not seeds:
        shown = {label: list(f) for label, f in families.items()}
        raise ConfigError(
            f"invalid value for `{name}`: no seed common to every group (seeds: {shown}) "
            "(allowed: groups sharing at least one seed)"
        )
    labels = list(families)
    return labels, seeds, [[families[g][s] for s in seeds] for g in labels]


@dataclass(frozen=True)
class _Family:
    """Curves group → seed on their common grid, in spread units (see :func:`_spread_units`)."""

    labels: list[Any]
    seeds: list[Any]
    grid: FloatArray
    #: (groups, seeds, grid): log10 y, or y.
    values: FloatArray
    #: (grid,): 1, or the mean y over every curve.
    scale: FloatArray

    def spread_of(self, values: FloatArray) -> float:
        """Grid mean of the range over groups of the seed-averaged ``values``, scaled."""
        means = values.mean(axis=1)
        return float(((means.max(axis=0) - means.min(axis=0)) / self.scale).mean())

    @property
    def spread(self) -> float:
        return self.spread_of(self.values)

    @property
    def seed_sd(self) -> float:
        """Grid mean of the pooled within-group standard deviation over seeds, scaled (nan
        with one seed)."""
        n_groups, n_seeds, _ = self.values.shape
        if n_seeds < 2:
            return float("nan")
        resid = self.values - self.values.mean(axis=1, keepdims=True)
        var = (resid**2).sum(axis=(0, 1)) / (n_groups * (n_seeds - 1))
        return float((np.sqrt(var) / self.scale).mean())


def _family(
    name: str, families: Any, log: bool, n_grid: int, x_range: tuple[float, float] | None
) -> _Family:
    labels, seeds, raw = _seed_families(name, families)
    curves = [
        [_curve(f"{name}[{g!r}][{s!r}]", c) for s, c in zip(seeds, row, strict=True)]
        for g, row in zip(labels, raw, strict=True)
    ]
    grid = _common_grid([c for row in curves for c in row], n_grid, x_range)
    ys = np.array([[np.interp(grid, x, y) for x, y in row] for row in curves])
    values, scale = _spread_units(ys, grid, log)
    return _Family(labels, seeds, grid, values, scale)


def _label_assignments(
    n_groups: int, n_seeds: int, max_shuffles: int, seed: int
) -> tuple[NDArray[np.intp], int]:
    """Index arrays (assignments, groups, seeds) that relabel the groups within each seed, the
    first the identity, and the number of distinct assignments. Seed 0 keeps its labels: a
    relabelling common to every seed leaves the spread unchanged."""
    n_total = math.factorial(n_groups) ** (n_seeds - 1)
    base = np.arange(n_groups)
    if n_total <= max_shuffles:
        perms = list(itertools.permutations(range(n_groups)))
        rows = [
            np.column_stack([base, *(perms[i] for i in combo)])
            for combo in itertools.product(range(len(perms)), repeat=n_seeds - 1)
        ]
    else:
        rng = np.random.default_rng(seed)
        rows = [np.tile(base[:, None], (1, n_seeds))]
        for _ in range(max_shuffles - 1):
            rows.append(
                np.column_stack([base, *(rng.permutation(n_groups) for _ in range(n_seeds - 1))])
            )
    return np.array(rows, dtype=np.intp), n_total


def _label_shuffle(
    fam: _Family, alpha: float, max_shuffles: int, seed: int
) -> tuple[_Check, dict[str, float]]:
    """The shuffle control: relabel the groups within each seed (the same packing under each
    label) and count how often the shuffled labels spread at least as much as the true ones.
    If the labels did not matter, the true spread would be a typical one; a fraction below
    ``alpha`` says the curves depend on the label."""
    n_groups, n_seeds, _ = fam.values.shape
    if n_seeds < 2:
        note = "label shuffle needs 2 seeds or more"
        return _Check(None, note, refutes=True), {}
    index, n_total = _label_assignments(n_groups, n_seeds, max_shuffles, seed)
    if 1.0 / len(index) > alpha:
        note = (
            f"label shuffle has only {len(index)} assignments ({n_total} distinct for "
            f"{n_groups} groups × {_seeds(n_seeds)}): its smallest p, 1/{len(index)}, cannot "
            f"reach {alpha:g}"
        )
        return _Check(None, note, refutes=True), {"shuffle_assignments": float(len(index))}
    cols = np.arange(n_seeds)[None, :]
    spreads = np.array([fam.spread_of(fam.values[idx, cols]) for idx in index])
    actual = spreads[0]
    p = float(np.mean(spreads >= actual - 1e-12 * max(abs(actual), 1.0)))
    details = {
        "shuffle_p": p,
        "shuffle_median_spread": float(np.median(spreads)),
        "shuffle_assignments": float(len(index)),
    }
    if p < alpha:
        note = (
            f"shuffled labels collapse better (p = {p:.3f} < {alpha:g}): the curves depend on "
            "the label"
        )
        return _Check(False, note, refutes=True), details
    return _Check(True, f"label shuffle p = {p:.3f} ≥ {alpha:g}", refutes=True), details


def claim_collapse(
    curves: Mapping[Any, Mapping[Any, Curve]],
    control: Mapping[Any, Mapping[Any, Curve]],
    *,
    default_tolerance: DefaultTolerance,
    k: float = K_SEED,
    factor: float = CONTROL_FACTOR,
    alpha: float = SHUFFLE_ALPHA,
    log: bool = False,
    n_grid: int = 100,
    x_range: tuple[float, float] | None = None,
    control_x_range: tuple[float, float] | None = None,
    what: str = "curves",
    control_what: str = "the control variable",
    max_shuffles: int = MAX_SHUFFLES,
    seed: int = 0,
) -> ClaimVerdict:
    """Claim "the curves of every group collapse onto one" (e.g. ⟨σ_yy⟩/E* against Φ for
    every ν), tested against seed scatter and two negative controls.

    The statistic is the spread of the seed-averaged curves (as :func:`collapse`: relative, or
    decades if ``log``); the tolerance is ``k`` × the seed s.d. of a curve (pooled within
    groups, in the same units), or ``default_tolerance`` with one seed. Controls:

    - the same curves against the control variable (e.g. ε instead of Φ) must spread at least
      ``factor`` × the tolerance — otherwise the test cannot tell a collapse from no collapse
      and the verdict is "inconclusive";
    - group labels shuffled within each seed must not collapse better: if fewer than ``alpha``
      of the assignments spread as much as the true labels, the curves depend on the label
      and the claim "does not hold". Needs enough seeds for 1/assignments ≤ ``alpha``
      (3 groups × 3 seeds: 36), else "inconclusive".

    Parameters
    ----------
    curves, control
        Group label (e.g. ν) → seed → curve ``(x, y)``, against the collapse variable and the
        control variable. The same seed is the same packing in every group; only seeds common
        to every group are used.
    default_tolerance
        Tolerance with a single seed (declared; the verdict is then uncalibrated).
    k, factor, alpha
        The rule's constants (:data:`K_SEED`, :data:`CONTROL_FACTOR`, :data:`SHUFFLE_ALPHA`).
    log, n_grid
        As in :func:`collapse`.
    x_range, control_x_range
        Optional restriction of the common x range of ``curves`` and of ``control``.
    what, control_what
        Names of the curves and of the control variable in the verdict's text.
    max_shuffles, seed
        Assignments beyond ``max_shuffles`` are sampled with this seed (numpy PCG64).

    Returns
    -------
    ClaimVerdict
        ``statistic`` = spread, ``control`` = spread against the control variable; ``details``
        holds ``seed_sd``, ``x_low``, ``x_high`` and, when available, ``shuffle_p``,
        ``shuffle_median_spread`` and ``shuffle_assignments``.
    """
    default_tolerance = _default_tolerance(default_tolerance)
    k = check_range("k", k, low=0.0)
    factor = check_range("factor", factor, low=1.0, low_inclusive=True)
    alpha = check_range("alpha", alpha, low=0.0, high=1.0)
    n_grid = check_int("n_grid", n_grid, low=2)
    max_shuffles = check_int("max_shuffles", max_shuffles, low=2)
    seed = check_int("seed", seed, low=0)
    fam = _family("curves", curves, log, n_grid, x_range)
    ctrl = _family("control", control, log, n_grid, control_x_range)
    n_seeds = len(fam.seeds)
    spread, seed_sd = fam.spread, fam.seed_sd
    tol, rule = _seed_tolerance(seed_sd, n_seeds, k, default_tolerance)
    c_times = _times(ctrl.spread, tol)
    against = _Check(
        c_times >= factor,
        f"against {control_what} the curves spread {c_times:.2f}× the tolerance (needs ≥ "
        f"{factor:g}×): the test does not tell a collapse from no collapse",
    )
    shuffle, shuffle_details = _label_shuffle(fam, alpha, max_shuffles, seed)
    unit = " decades" if log else ""
    verdict, reason = _decide(
        spread <= tol,
        f"spread {spread:.3g}{unit} > tolerance {tol:.3g}{unit}",
        (shuffle, against),
    )
    p = shuffle_details.get("shuffle_p")
    shuffled = f"p = {p:.3f} (needs ≥ {alpha:g})" if p is not None else "unavailable"
    text = (
        f"{what}: spread {spread:.3g}{unit} over {len(fam.labels)} groups × {_seeds(n_seeds)} on "
        f"x ∈ [{fam.grid[0]:.4g}, {fam.grid[-1]:.4g}], tolerance {tol:.3g} ({rule}); controls: "
        f"against {control_what} {ctrl.spread:.3g}{unit} = {c_times:.2f}× tolerance (needs ≥ "
        f"{factor:g}×), label shuffle {shuffled}; {reason}"
    )
    details = {
        "seed_sd": seed_sd,
        "one_seed_scatter": seed_sd if n_seeds > 1 else float("nan"),
        "one_seed_factor": null_factor("collapse", len(fam.labels)),
        "x_low": float(fam.grid[0]),
        "x_high": float(fam.grid[-1]),
    }
    details.update(shuffle_details)
    return ClaimVerdict(
        verdict,
        spread,
        tol,
        rule,
        n_seeds,
        ctrl.spread,
        f"spread against {control_what} ≥ {factor:g} × tolerance; label shuffle p ≥ {alpha:g}",
        reason,
        text,
        details,
    )


@dataclass(frozen=True)
class PairedDifference:
    """Mean of a[s] − b[s] over the seeds in both, and its standard error from the paired
    differences (nan with one seed)."""

    mean: float
    se: float
    n: int


def paired_difference(
    a: Mapping[Any, float], b: Mapping[Any, float], *, name: str = "values"
) -> PairedDifference:
    """:class:`PairedDifference` of two mappings seed → value. The same seed is the same
    packing in both, so the packing's share of the scatter cancels in a[s] − b[s]."""
    labels, _, (va, vb) = _seed_families(name, {"a": a, "b": b})
    d = _vector(f"{name}.a − {name}.b", np.asarray(va, dtype=float) - np.asarray(vb, dtype=float))
    se = float(d.std(ddof=1) / np.sqrt(d.size)) if d.size > 1 else float("nan")
    return PairedDifference(float(d.mean()), se, int(d.size))


def claim_independent(
    values_by_group: Mapping[Any, Mapping[Any, float]],
    control_by_group: Mapping[Any, Mapping[Any, float]] | None = None,
    *,
    default_tolerance: DefaultTolerance,
    k: float = K_SEED,
    factor: float = CONTROL_FACTOR,
    resolution: float = 0.0,
    what: str = "value",
    control_what: str = "the control condition",
) -> ClaimVerdict:
    """Claim "the value does not depend on the group" (e.g. ε_J independent of ν), from paired
    per-seed differences.

    For every pair of groups (a, b), the differences ``d_s = v[a][s] − v[b][s]`` over the common
    seeds give a mean d̄ and its standard error; the pair passes if |d̄| ≤ tolerance =
    max(``k`` × s.e., ``resolution``) (``default_tolerance`` with one seed). The statistic is
    |d̄| of the pair furthest out in tolerance units.

    Control: the same value under ``control_by_group`` (same groups and seeds, a condition the
    value is expected to depend on, e.g. ε_J at another μ_f) must differ from it, paired per
    (group, seed), by at least ``factor`` × the widest pair tolerance; otherwise (or without a
    control) the verdict is "inconclusive".

    Parameters
    ----------
    values_by_group, control_by_group
        Group label → seed → value.
    default_tolerance
        Tolerance on |d̄| with a single seed (declared; the verdict is then uncalibrated).
    k, factor
        The rule's constants (:data:`K_SEED`, :data:`CONTROL_FACTOR`).
    resolution
        Smallest difference the measurement resolves (e.g. the strain between two outputs):
        the tolerance is never below it.
    what, control_what
        Names in the verdict's text.

    Returns
    -------
    ClaimVerdict
        ``statistic`` = |d̄| and ``tolerance`` of the worst pair, ``control`` = |mean paired
        shift| under the control condition; ``details`` holds ``mean_difference``,
        ``difference_se``, ``widest_tolerance`` and ``control_se``.
    """
    default_tolerance = _default_tolerance(default_tolerance)
    k = check_range("k", k, low=0.0)
    factor = check_range("factor", factor, low=1.0, low_inclusive=True)
    resolution = check_range("resolution", resolution, low=0.0, low_inclusive=True)
    labels, seeds, _ = _seed_families("values_by_group", values_by_group)
    common = {g: {s: values_by_group[g][s] for s in seeds} for g in labels}
    worst: tuple[float, Any, Any, PairedDifference, float, str] | None = None
    widest = 0.0
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            d = paired_difference(common[a], common[b], name=f"values_by_group[{a!r}, {b!r}]")
            tol, rule = _seed_tolerance(
                d.se, d.n, k, default_tolerance, resolution, scatter="paired s.e."
            )
            widest = max(widest, tol)
            out = _times(abs(d.mean), tol)
            if worst is None or out > worst[0]:
                worst = (out, a, b, d, tol, rule)
    assert worst is not None  # at least two groups
    _, a, b, d, tol, rule = worst
    control, control_check, control_se = _independence_control(
        common, control_by_group, factor * widest, control_what
    )
    verdict, reason = _decide(
        abs(d.mean) <= tol, f"|Δ| {abs(d.mean):.3g} > tolerance {tol:.3g}", (control_check,)
    )
    se = f" ± {d.se:.2g} (paired s.e.)" if d.n > 1 else ""
    shown = "unavailable" if np.isnan(control) else f"|Δ| = {control:.3g}"
    text = (
        f"{what}: worst pair {a} vs {b}: Δ = {d.mean:.3g}{se} over {_seeds(d.n)}, tolerance "
        f"{tol:.3g} ({rule}); control ({control_what}): {shown} (needs ≥ {factor:g} × the "
        f"widest pair tolerance {widest:.3g}); {reason}"
    )
    details = {
        "mean_difference": d.mean,
        "difference_se": d.se,
        "one_seed_scatter": d.se * np.sqrt(d.n) if d.n > 1 else float("nan"),
        "one_seed_factor": null_factor("difference"),
        "widest_tolerance": widest,
        "control_se": control_se,
    }
    return ClaimVerdict(
        verdict,
        abs(d.mean),
        tol,
        rule,
        len(seeds),
        control,
        f"|paired shift under {control_what}| ≥ {factor:g} × widest pair tolerance",
        reason,
        text,
        details,
    )


def _independence_control(
    values: Mapping[Any, Mapping[Any, float]],
    control: Mapping[Any, Mapping[Any, float]] | None,
    needed: float,
    control_what: str,
) -> tuple[float, _Check, float]:
    """|mean paired shift| from ``values`` to ``control`` over every (group, seed) in both,
    its check against ``needed`` and its standard error."""
    if control is None:
        return float("nan"), _Check(None, f"no control ({control_what}) to test against"), np.nan
    if not isinstance(control, Mapping):
        raise ConfigError(
            f"invalid value for `control_by_group`: {type(control).__name__} (allowed: a "
            "mapping group → seed → value)"
        )
    shifts = [
        float(control[g][s]) - float(v)
        for g, family in values.items()
        if isinstance(control.get(g), Mapping)
        for s, v in family.items()
        if s in control[g]
    ]
    if not shifts:
        raise ConfigError(
            "invalid value for `control_by_group`: no (group, seed) in common with "
            "values_by_group (allowed: the same groups and seeds under the control condition)"
        )
    c = _vector("control_by_group", shifts)
    shift = abs(float(c.mean()))
    se = float(c.std(ddof=1) / np.sqrt(c.size)) if c.size > 1 else float("nan")
    ok = shift >= needed
    note = f"control ({control_what}) |Δ| = {shift:.3g} {'≥' if ok else '<'} {needed:.3g}" + (
        "" if ok else ": the test does not tell independence from dependence"
    )
    return shift, _Check(ok, note), se


def _rank_correlations(rx: FloatArray, ry: FloatArray) -> FloatArray:
    """Pearson correlation of the rank vector ``rx`` (n,) with each row of ``ry`` (m, n):
    Spearman's ρ when both are ranks (0 for a constant row)."""
    cx = rx - rx.mean()
    cy = ry - ry.mean(axis=-1, keepdims=True)
    den = np.sqrt((cx**2).sum() * (cy**2).sum(axis=-1))
    num = (cy * cx).sum(axis=-1)
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def claim_decreasing(
    curves: Mapping[Any, Curve],
    beyond: float | Mapping[Any, float],
    *,
    default_tolerance: DefaultTolerance = 0.0,
    k: float = K_SEED,
    alpha: float = SHUFFLE_ALPHA,
    n_shuffle: int = 999,
    seed: int = 0,
    what: str = "y",
) -> ClaimVerdict:
    """Claim "y decreases with x beyond ``beyond``" (e.g. C_v beyond Φ_J), over seeds.

    Each seed's Spearman ρ of (x, y) over x > its ``beyond``; the statistic is their mean ρ̄,
    which must lie below the tolerance −``k`` × its standard error (seed scatter), or below
    ``default_tolerance`` with one seed. Control: the same series with y shuffled over the x
    points (``n_shuffle`` times, seeded) — ρ̄ must be below the ``alpha`` quantile of the
    shuffled ρ̄, else a random order decreases as much and the verdict is "inconclusive".

    Parameters
    ----------
    curves
        Seed → curve ``(x, y)``.
    beyond
        Only points with x > ``beyond`` count (at least 3 per seed); one value, or seed →
        value (e.g. each seed's Φ_J + 0.01).
    default_tolerance
        Upper bound on ρ̄ with a single seed (declared: 0, any downward trend).
    k, alpha
        The rule's constants (:data:`K_SEED`, :data:`SHUFFLE_ALPHA`).
    n_shuffle, seed
        Shuffles of the control and the seed of their generator (numpy PCG64).
    what
        Name of the curve in the verdict's text.

    Returns
    -------
    ClaimVerdict
        ``statistic`` = ρ̄, ``control`` = the ``alpha`` quantile of the shuffled ρ̄;
        ``details`` holds ``rho_se``, ``n_points`` (fewest points of a seed) and
        ``negative_slope_fraction`` (of consecutive steps, pooled over seeds).
    """
    from scipy.stats import rankdata

    default_tolerance = _default_tolerance(
        default_tolerance, low=-1.0, high=1.0, low_inclusive=False
    )
    k = check_range("k", k, low=0.0)
    alpha = check_range("alpha", alpha, low=0.0, high=1.0)
    n_shuffle = check_int("n_shuffle", n_shuffle, low=1)
    seed = check_int("seed", seed, low=0)
    if not isinstance(curves, Mapping) or not curves:
        raise ConfigError(
            f"invalid value for `curves`: {curves!r} (allowed: a non-empty mapping seed → (x, y))"
        )
    rng = np.random.default_rng(seed)
    rhos, shuffled, counts, downs = [], np.zeros(n_shuffle), [], []
    for s, curve in curves.items():
        x, y = _curve(f"curves[{s!r}]", curve)
        cut = beyond[s] if isinstance(beyond, Mapping) else beyond
        cut = check_range(f"beyond[{s!r}]" if isinstance(beyond, Mapping) else "beyond", cut)
        keep = x > cut
        n = int(np.count_nonzero(keep))
        if n < 3:
            raise ConfigError(
                f"invalid value for `beyond`: {cut:g} leaves {n} points of seed {s!r} (allowed: "
                f"at least 3 points with x > beyond; x spans [{x[0]:.4g}, {x[-1]:.4g}])"
            )
        rx, ry = rankdata(x[keep]), rankdata(y[keep])
        rhos.append(float(_rank_correlations(rx, ry[None, :])[0]))
        shuffled += _rank_correlations(rx, rng.permuted(np.tile(ry, (n_shuffle, 1)), axis=1))
        counts.append(n)
        downs.append(np.diff(y[keep]) < 0)
    rho = float(np.mean(rhos))
    points = f"{min(counts)}" if min(counts) == max(counts) else f"{min(counts)}–{max(counts)}"
    n_seeds = len(rhos)
    se = float(np.std(rhos, ddof=1) / np.sqrt(n_seeds)) if n_seeds > 1 else float("nan")
    if n_seeds > 1:
        tol, rule = 0.0 - k * se, f"−{k:g} × s.e. {se:.3g} of ρ̄ over seeds"
    else:
        tol, rule = _one_seed_rule(default_tolerance)
    q = float(np.quantile(shuffled / n_seeds, alpha))
    shuffle = _Check(
        rho < q,
        f"a shuffled order reaches ρ̄ ≤ {q:.3f} in {alpha:g} of cases"
        + ("" if rho < q else ": the trend is not distinguishable from a random order"),
    )
    # the mirrored bound: ρ̄ that far above zero shows y not decreasing
    mirror = 0.0 - tol
    refuted = rho >= mirror
    miss = (
        f"ρ̄ = {rho:.3f} ≥ {mirror:.3g}: {what} does not decrease"
        if refuted
        else f"ρ̄ = {rho:.3f} is not below {tol:.3g}: the decrease is not resolved"
    )
    verdict, reason = _decide(rho < tol, miss, (shuffle,), refuted)
    text = (
        f"{what}: Spearman ρ̄ = {rho:.3f} over {_seeds(n_seeds)} ({points} points each), "
        f"needs < {tol:.3g} ({rule}), ≥ {mirror:.3g} refutes; control: shuffled order, "
        f"{alpha:g} quantile {q:.3f} (ρ̄ must be below); {reason}"
    )
    frac = float(np.mean(np.concatenate(downs)))
    return ClaimVerdict(
        verdict,
        rho,
        tol,
        rule,
        n_seeds,
        q,
        f"ρ̄ below the {alpha:g} quantile of shuffled orders",
        reason,
        text,
        {
            "rho_se": se,
            "one_seed_scatter": se * np.sqrt(n_seeds),
            "one_seed_factor": null_factor("one_sided"),
            "n_points": float(min(counts)),
            "negative_slope_fraction": frac,
        },
    )


def _events_per_strain(
    counts: Mapping[Any, float], strain: Mapping[Any, float], name: str
) -> dict[Any, float]:
    """Seed → events per 0.1 of the strain its series covers, for the seeds of ``counts``."""
    missing = [s for s in counts if s not in strain]
    bad = {s: e for s, e in strain.items() if not (np.isfinite(e) and e > 0)}
    if missing or bad:
        raise ConfigError(
            f"invalid value for `{name}`: {dict(strain)!r} (allowed: seed → a positive strain, "
            f"for every seed of the counts: {sorted(counts)})"
        )
    return {s: 0.1 * n / strain[s] for s, n in counts.items()}


def claim_more_events(
    more: Mapping[Any, ArrayLike],
    fewer: Mapping[Any, ArrayLike],
    control_more: Mapping[Any, ArrayLike],
    control_fewer: Mapping[Any, ArrayLike],
    *,
    factors: Sequence[float] = EVENT_FACTORS,
    window: int | None = None,
    release: float = 1.0,
    default_tolerance: DefaultTolerance = 0.0,
    k: float = K_SEED,
    factor: float = CONTROL_FACTOR,
    what: str = "events",
    control_what: str = "the control condition",
    strain_more: Mapping[Any, float] | None = None,
    strain_fewer: Mapping[Any, float] | None = None,
) -> ClaimVerdict:
    """Claim "``more`` has more non-affine events than ``fewer``" (e.g. ν = 0.05 against
    ν = 0.495 at μ_f = 0.8), from paired per-seed differences of event counts.

    At each detection threshold f of ``factors`` (:func:`count_events` with ``factor=f``):
    d̄ = mean over seeds of count(more) − count(fewer) must exceed the tolerance ``k`` × its
    paired standard error (``default_tolerance`` with one seed); control: the same difference
    under the control condition (e.g. μ_f = 0, where the paper sees no ν effect) must be at
    most 1/``factor`` of d̄ in size. The claim holds (does not hold) only if it does so at
    every threshold; a threshold-dependent answer is "inconclusive".

    Parameters
    ----------
    more, fewer, control_more, control_fewer
        Seed → ⟨u_na⟩/vδt series (:func:`non_affine_series`).
    factors
        Detection thresholds in robust standard deviations; the middle one is reported.
    window, release
        Running-median window (``None``: constant baseline) and release level of
        :func:`find_events`.
    default_tolerance
        Tolerance on d̄ with a single seed (declared: 0, at least one more event).
    k, factor
        The rule's constants (:data:`K_SEED`, :data:`CONTROL_FACTOR`).
    what, control_what
        Names in the verdict's text.
    strain_more, strain_fewer
        Seed → the strain each run's series covers. Given both, the text also reports (not
        judged) the difference of events per 0.1 of strain: a more compressible packing needs
        more strain to reach the same Φ, so it has more to find events in. (Per strain, not per
        output: an output is a fixed number of steps, so where steps are cut it covers less
        strain and the outputs are denser.)

    Returns
    -------
    ClaimVerdict
        At the middle threshold: ``statistic`` = d̄, ``control`` = |d̄| under the control;
        ``details`` holds ``difference_at_<f>`` and ``control_at_<f>`` for every f.
    """
    default_tolerance = _default_tolerance(default_tolerance)
    k = check_range("k", k, low=0.0)
    factor = check_range("factor", factor, low=1.0, low_inclusive=True)
    fs = [check_range("factors", f, low=0.0) for f in factors]
    if not fs:
        raise ConfigError("invalid value for `factors`: [] (allowed: at least one threshold)")
    series = {
        "more": more,
        "fewer": fewer,
        "control_more": control_more,
        "control_fewer": control_fewer,
    }

    counted: dict[tuple[str, float], dict[Any, float]] = {}

    def counts(name: str, f: float) -> dict[Any, float]:
        if (name, f) in counted:
            return counted[name, f]
        m = series[name]
        if not isinstance(m, Mapping) or not m:
            raise ConfigError(
                f"invalid value for `{name}`: {m!r} (allowed: a non-empty mapping seed → series)"
            )
        counted[name, f] = {
            s: float(count_events(u, f, window, min(release, f))) for s, u in m.items()
        }
        return counted[name, f]

    per_f = []
    details: dict[str, float] = {}
    for f in fs:
        d = paired_difference(counts("more", f), counts("fewer", f), name="more, fewer")
        c = paired_difference(
            counts("control_more", f), counts("control_fewer", f), name="control_more, fewer"
        )
        tol, rule = _seed_tolerance(d.se, d.n, k, default_tolerance, scatter="paired s.e.")
        ok = d.mean > 0 and abs(c.mean) * factor <= d.mean
        check = _Check(
            ok,
            f"control ({control_what}) Δ = {c.mean:.3g}"
            + ("" if ok else f", not ≤ 1/{factor:g} of Δ = {d.mean:.3g}"),
        )
        # the mirrored bound: Δ that far below zero (or a precise Δ = 0) refutes the claim
        refuted = d.mean <= 0.0 - tol
        miss = (
            f"Δ = {d.mean:.3g} ≤ {0.0 - tol:.3g}: no more events"
            if refuted
            else f"Δ = {d.mean:.3g} is not above {tol:.3g}: the excess is not resolved"
        )
        verdict, reason = _decide(d.mean > tol, miss, (check,), refuted)
        per_f.append((f, d, c, tol, rule, verdict, reason))
        details[f"difference_at_{f:g}"] = d.mean
        details[f"control_at_{f:g}"] = c.mean
    f, d, c, tol, rule, _, reason = per_f[len(per_f) // 2]
    rate_text = ""
    if strain_more is not None and strain_fewer is not None:
        rate = paired_difference(
            _events_per_strain(counts("more", f), strain_more, "strain_more"),
            _events_per_strain(counts("fewer", f), strain_fewer, "strain_fewer"),
            name="more, fewer",
        )
        details["rate_difference_per_0.1_strain"] = rate.mean
        details["strain_more"] = float(np.mean(list(strain_more.values())))
        details["strain_fewer"] = float(np.mean(list(strain_fewer.values())))
        rate_text = (
            f" Per 0.1 of strain (not judged): Δ = {rate.mean:.3g}"
            + (f" ± {rate.se:.2g}" if rate.n > 1 else "")
            + f", from ε = {details['strain_more']:.3g} against {details['strain_fewer']:.3g} "
            "per run"
        )
    details["one_seed_scatter"] = d.se * np.sqrt(d.n) if d.n > 1 else float("nan")
    details["one_seed_factor"] = null_factor("one_sided")
    verdicts = {v for *_, v, _ in per_f}
    if len(verdicts) == 1:
        verdict = verdicts.pop()
    else:
        verdict = INCONCLUSIVE
        reason = "the verdict depends on the threshold: " + ", ".join(
            f"{g:g}σ {v}" for g, *_, v, _ in per_f
        )
    se = f" ± {d.se:.2g} (paired s.e.)" if d.n > 1 else ""
    others = ", ".join(f"{g:g}σ: {e.mean:.3g}" for g, e, *_ in per_f if g != f)
    text = (
        f"{what}: Δ = {d.mean:.3g}{se} events per run over {_seeds(d.n)} at {f:g}σ "
        f"({others or 'one threshold'}), needs > {tol:.3g} ({rule}), ≤ {0.0 - tol:.3g} "
        f"refutes; control ({control_what}): "
        f"Δ = {c.mean:.3g} (needs |Δ| ≤ Δ/{factor:g}); {reason}." + rate_text
    )
    return ClaimVerdict(
        verdict,
        d.mean,
        tol,
        rule,
        d.n,
        abs(c.mean),
        f"|Δ under {control_what}| ≤ Δ/{factor:g} at every threshold",
        reason,
        text,
        details,
    )
