"""Initial packings: polydisperse, non-overlapping disks in a rectangular box.

Diameters are uniform by area fraction (number density ∝ d⁻² on [d_min, d_max]) and are scaled
so that the packing fraction equals the requested Φ0 exactly. With ``n_boundary`` given, Φ0 is
the packing fraction of the meshed disks (:meth:`Packing.meshes`), whose boundary polygons are
inscribed in the circles and so cover a known fraction :func:`mesh_area_factor` of each disk: the
disks themselves are then grown to Φ0 / that fraction (:attr:`Packing.phi` is always the disks'
packing fraction, :meth:`Packing.mesh_phi` the meshes'). Positions come from a growth protocol:
disks start at random positions with shrunken radii, and the radii are grown to full size in
steps, each followed by a FIRE minimisation of a frictionless harmonic overlap energy (disk–disk
and disk–wall) until the largest overlap is below 1e-6 d_min. The relaxation uses radii inflated
by a factor (1 + 1e-4), and the true radii are returned, so every disk–disk and disk–wall gap is
at least about 1e-4 r.

If the packing jams before Φ0 is reached (Φ0 at or above the jamming fraction of the
distribution, ≈ 0.84 for many disks, lower in small boxes) a
:class:`~grancd.errors.ConfigError` says so; an overlapping packing is never returned.

Packings from elsewhere (:meth:`Packing.from_particles`) may have disks that touch the walls and
each other only to the printed precision; overlaps up to ``overlap_tol`` of the smaller radius
are removed by shrinking the radii involved, and the change is reported in
:attr:`Packing.cleaning`.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .errors import ConfigError, SolverError, check_int, check_range
from .mesh import Mesh, disk_mesh

__all__ = [
    "DEFAULT_OVERLAP_TOL",
    "MAX_OVERLAP_TOL",
    "PAPER_ASPECT",
    "PAPER_BOX",
    "Cleaning",
    "Packing",
    "box_for_diameters",
    "mesh_area_factor",
    "sample_diameters",
    "size_distribution_cdf",
]

#: Box of the paper (width along x, height along y), m.
PAPER_BOX: tuple[float, float] = (0.42, 0.51)
#: Width / height of the paper's box.
PAPER_ASPECT: float = PAPER_BOX[0] / PAPER_BOX[1]

#: Default of ``overlap_tol`` of :meth:`Packing.from_particles`: overlaps up to this fraction of
#: the smaller radius (of the radius, against a wall) are taken as touching to printed precision.
DEFAULT_OVERLAP_TOL: float = 1e-6
#: Largest ``overlap_tol`` accepted: cleaning shrinks radii by up to ``overlap_tol`` r, which
#: changes Φ by up to 2 ``overlap_tol``; larger overlaps are not round-off of a touching packing.
MAX_OVERLAP_TOL: float = 1e-2
# Cleaned disks end at least this fraction of their radius away from what they overlapped (a
# wall or the other disk's shrunken circle): far above the rounding of |c_i - c_j| and x ± r for
# boxes up to ~1e6 radii wide, so the cleaned gaps stay positive in floating point.
_CLEAN_MARGIN = 1e-9

_INFLATE = 1e-4  # relative radius inflation used during the relaxation
_OVERLAP_TOL = 1e-6  # largest overlap accepted at the end of a relaxation, in units of d_min
_PHI_START = 0.6  # packing fraction of the first relaxation (from random positions)
_DPHI_FIRST = 0.03  # growth step after the first relaxation
_DPHI_MAX = 0.05
_PHI_SLOW = 0.75  # above this fraction the growth steps are at most _DPHI_SLOW
_DPHI_SLOW = 0.01
_DPHI_MIN = 1e-3  # a step that fails at this size means the packing is jammed
_MAX_ITER = 20_000  # FIRE iterations per growth step
_JAM_FORCE_REL = 1e-6  # residual force / mean contact force below which an overlapping state is
#                        a jammed (mechanically stable) minimum

FloatArray = NDArray[np.float64]


def size_distribution_cdf(d: ArrayLike, d_min: float, d_max: float) -> FloatArray:
    """Cumulative distribution (by number) of diameters uniform by area fraction on
    ``[d_min, d_max]``: number density ∝ d⁻², so F(d) = (1/d_min − 1/d) / (1/d_min − 1/d_max),
    clipped to [0, 1]. For ``d_min == d_max`` this is the step at ``d_min``."""
    d = np.asarray(d, dtype=float)
    if d_max == d_min:
        return np.where(d >= d_min, 1.0, 0.0)
    with np.errstate(divide="ignore"):
        f = (1.0 / d_min - 1.0 / d) / (1.0 / d_min - 1.0 / d_max)
    return np.clip(np.where(d <= d_min, 0.0, f), 0.0, 1.0)


def sample_diameters(
    n: int, d_min: float, d_max: float, rng: np.random.Generator | int = 0
) -> FloatArray:
    """``n`` diameters uniform by area fraction on ``[d_min, d_max]`` by inverse-CDF sampling,
    d = d_min d_max / (d_max − u (d_max − d_min)) with u uniform on [0, 1)."""
    n = check_int("n", n, low=1)
    d_min = check_range("d_min", d_min, low=0.0)
    d_max = check_range("d_max", d_max, low=d_min, low_inclusive=True)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(_check_seed(rng))
    u = gen.random(n)
    return d_min * d_max / (d_max - u * (d_max - d_min))


def _check_seed(seed: Any) -> int:
    return check_int("seed", seed, low=0)


def _check_box(box: Any, name: str = "box") -> tuple[float, float]:
    try:
        w, h = box
    except (TypeError, ValueError):
        raise ConfigError(
            f"invalid value for `{name}`: {box!r} (allowed: a pair (width, height) of positive "
            "lengths)"
        ) from None
    return (
        check_range(f"{name}[0] (width)", w, low=0.0),
        check_range(f"{name}[1] (height)", h, low=0.0),
    )


def _format_indices(pairs: NDArray[np.int64], limit: int = 5) -> str:
    items = [f"({int(i)}, {int(j)})" for i, j in pairs[:limit]]
    more = f" and {len(pairs) - limit} more" if len(pairs) > limit else ""
    return ", ".join(items) + more


def _pair_gaps(
    centers: FloatArray, radii: FloatArray, cutoff_gap: float
) -> tuple[NDArray[np.int64], FloatArray]:
    """All pairs (i < j) with gap |c_i − c_j| − r_i − r_j < ``cutoff_gap`` (and possibly more),
    with their gaps."""
    n = len(radii)
    if n < 2:
        return np.empty((0, 2), dtype=np.int64), np.empty(0)
    tree = cKDTree(centers)
    pairs = tree.query_pairs(
        2.0 * float(radii.max()) + max(cutoff_gap, 0.0), output_type="ndarray"
    ).astype(np.int64)
    pairs = pairs.reshape(-1, 2)
    dist = np.linalg.norm(centers[pairs[:, 1]] - centers[pairs[:, 0]], axis=1)
    return pairs, dist - radii[pairs[:, 0]] - radii[pairs[:, 1]]


def _wall_gaps(centers: FloatArray, radii: FloatArray, box: tuple[float, float]) -> FloatArray:
    """Gap of each disk to the nearest of the four walls, shape (N,)."""
    w, h = box
    x, y = centers[:, 0], centers[:, 1]
    return np.minimum.reduce([x - radii, w - x - radii, y - radii, h - y - radii])


def _unit_disk_mesh(n_boundary: int, n_triangles: int | None) -> Mesh:
    """The mesh of the unit disk that every particle mesh is a scaled copy of (meshes are
    immutable, so one copy serves every packing). :func:`disk_mesh` checks the ranges."""
    nb = check_int("n_boundary", n_boundary, low=1)
    nt = None if n_triangles is None else check_int("n_triangles", n_triangles, low=1)
    return _cached_unit_disk_mesh(nb, nt)


@functools.lru_cache(maxsize=16)
def _cached_unit_disk_mesh(n_boundary: int, n_triangles: int | None) -> Mesh:
    return disk_mesh(1.0, n_boundary, n_triangles)


def mesh_area_factor(n_boundary: int, n_triangles: int | None = None) -> float:
    """Area of a meshed disk over the disk's area π r², the same for every radius (the meshes
    are one template scaled, :meth:`Packing.meshes`). The boundary nodes lie on the circle, so
    a mesh covers the inscribed n_b-gon, (n_b / 2π) sin(2π / n_b) ≈ 1 − (2π / n_b)² / 6, e.g.
    0.95493 for n_b = 12, 0.98363 for 20, 0.99839 for 64, whatever ``n_triangles`` (a test
    checks this against real meshes). Closed form, so that validating a configuration never
    has to mesh a disk."""
    nb = check_int("n_boundary", n_boundary, low=3)
    if n_triangles is not None:
        check_int("n_triangles", n_triangles, low=1)
    return nb / (2.0 * math.pi) * math.sin(2.0 * math.pi / nb)


def box_for_diameters(
    diameters: ArrayLike, phi0: float, aspect: float, area_factor: float = 1.0
) -> tuple[float, float]:
    """(width, height) of the box of width / height = ``aspect`` in which particles of area
    ``area_factor`` · π d² / 4 fill the fraction ``phi0``: the box :meth:`Packing.generate`
    derives when the diameters are fixed."""
    d = np.asarray(diameters, dtype=float)
    area = area_factor * math.pi / 4.0 * float(np.sum(d**2)) / phi0
    width = math.sqrt(area * aspect)
    return (width, area / width if width > 0.0 else 0.0)  # 0: diameters that underflow


@dataclass(frozen=True)
class Cleaning:
    """What :meth:`Packing.from_particles` changed to accept disks that overlap each other or a
    wall by at most ``overlap_tol`` (relative overlaps: of the smaller radius of a pair, of the
    radius against a wall). Only radii are changed; the centres are the given ones."""

    #: The tolerance the overlaps were accepted under.
    overlap_tol: float
    #: Overlapping pairs (gap < 0) and the largest overlap over the smaller radius.
    n_pairs: int
    max_pair_overlap: float
    #: Disks crossing or touching a wall (gap <= 0) and the largest crossing, m and over r.
    n_walls: int
    max_wall_overlap: float
    max_wall_overlap_rel: float
    #: Disks whose radius was reduced and the largest reduction over the radius.
    n_shrunk: int
    max_shrink: float

    def describe(self) -> str:
        """One line for log.txt."""
        return (
            f"{self.n_pairs} overlapping pairs (largest overlap {self.max_pair_overlap:.3g} of "
            f"the smaller radius) and {self.n_walls} disks crossing or touching a wall (largest "
            f"{self.max_wall_overlap:.3g} m = {self.max_wall_overlap_rel:.3g} r), within "
            f"overlap_tol = {self.overlap_tol:g}: radii of {self.n_shrunk} disks shrunk by at "
            f"most {self.max_shrink:.3g} r, centres unchanged"
        )


def _shrink_to_clear(
    radii: FloatArray,
    pairs: NDArray[np.int64],
    pair_overlaps: FloatArray,
    wall_overlaps: FloatArray,
    touching_wall: NDArray[np.bool_],
) -> FloatArray:
    """Radii that clear the given overlaps: each disk of an overlapping pair shrinks by half the
    pair's overlap, a disk at a wall by its crossing, each plus ``_CLEAN_MARGIN`` of its radius
    (the largest of these for a disk in several).

    Shrinking is used rather than moving centres because it never closes another gap, so one
    pass is provably enough: a pair's gap grows by the two shrinks, δ/2 + δ/2 + margin
    (r_i + r_j) > δ, a wall gap by the crossing plus margin r, and every other gap only grows."""
    half = np.zeros_like(radii)
    np.maximum.at(half, pairs[:, 0], 0.5 * pair_overlaps)
    np.maximum.at(half, pairs[:, 1], 0.5 * pair_overlaps)
    shrink = np.maximum(half, np.where(touching_wall, wall_overlaps, 0.0))
    involved = touching_wall.copy()
    involved[pairs.ravel()] = True
    return np.where(involved, radii - shrink - _CLEAN_MARGIN * radii, radii)


@dataclass(frozen=True, eq=False)
class Packing:
    """Disks in the box [0, width] × [0, height].

    ``centers`` (N, 2) and ``radii`` (N,) in m, ``box`` = (width, height) in m, ``seed`` the seed
    that generated it (``None`` for user-supplied particles), ``d_min``/``d_max`` the bounds of the
    diameter distribution it was sampled from (``None`` if unknown), ``cleaning`` what
    :meth:`from_particles` changed in the given disks (``None`` if nothing; not part of
    equality). Arrays are read-only. Build with :meth:`generate` or :meth:`from_particles`.
    """

    centers: FloatArray
    radii: FloatArray
    box: tuple[float, float]
    seed: int | None = None
    d_min: float | None = None
    d_max: float | None = None
    cleaning: Cleaning | None = None

    def __post_init__(self) -> None:
        c = np.array(self.centers, dtype=float, copy=True)
        r = np.array(self.radii, dtype=float, copy=True)
        if c.ndim != 2 or c.shape[1] != 2:
            raise ConfigError(f"invalid shape for `centers`: {c.shape} (allowed: (N, 2))")
        if r.shape != (c.shape[0],):
            raise ConfigError(
                f"invalid shape for `radii`: {r.shape} (allowed: ({c.shape[0]},), one per center)"
            )
        if not np.all(np.isfinite(c)):
            raise ConfigError("invalid value for `centers`: not all finite (allowed: finite)")
        bad = np.flatnonzero(~(np.isfinite(r) & (r > 0)))
        if bad.size:
            i = int(bad[0])
            raise ConfigError(
                f"invalid value for `radii[{i}]`: {float(r[i])!r} (allowed: 0 < radius)"
            )
        c.setflags(write=False)
        r.setflags(write=False)
        object.__setattr__(self, "centers", c)
        object.__setattr__(self, "radii", r)
        object.__setattr__(self, "box", _check_box(self.box))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Packing):
            return NotImplemented
        return (
            self.box == other.box
            and self.seed == other.seed
            and np.array_equal(self.centers, other.centers)
            and np.array_equal(self.radii, other.radii)
        )

    __hash__ = None  # type: ignore[assignment]

    # ------------------------------------------------------------------ properties

    @property
    def n(self) -> int:
        """Number of disks."""
        return int(self.radii.shape[0])

    @property
    def diameters(self) -> FloatArray:
        """Diameters 2r, shape (N,)."""
        return 2.0 * self.radii

    @property
    def phi(self) -> float:
        """Packing fraction of the disks (circles), Σ π r² / (width · height). The meshed disks
        cover slightly less: see :meth:`mesh_phi`."""
        return float(math.pi * np.sum(self.radii**2) / (self.box[0] * self.box[1]))

    def mesh_phi(self, n_boundary: int = 64, n_triangles: int | None = None) -> float:
        """Packing fraction of the meshes of :meth:`meshes` with these arguments (the Φ a run
        starts from): :attr:`phi` times :func:`mesh_area_factor`."""
        return self.phi * mesh_area_factor(n_boundary, n_triangles)

    def min_gap(self) -> float:
        """Smallest gap: min over pairs of |c_i − c_j| − r_i − r_j and over disks of the distance
        to each wall minus the radius (m). Negative means an overlap or a disk crossing a wall."""
        g_wall = float(_wall_gaps(self.centers, self.radii, self.box).min())
        if self.n < 2:
            return g_wall
        # nearest-centre gaps bound the answer; every pair that can beat them is within the cutoff
        dist, idx = cKDTree(self.centers).query(self.centers, k=2)
        g_nn = float(np.min(dist[:, 1] - self.radii - self.radii[idx[:, 1]]))
        _, gaps = _pair_gaps(self.centers, self.radii, g_nn)
        return min(g_wall, g_nn, float(gaps.min()) if gaps.size else g_nn)

    def overlaps(self, tol: float = 0.0) -> NDArray[np.int64]:
        """Index pairs (i, j), i < j, of overlapping disks (gap < −``tol``), shape (k, 2)."""
        pairs, gaps = _pair_gaps(self.centers, self.radii, 0.0)
        pairs = pairs[gaps < -tol]
        return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]

    def outside(self, tol: float = 0.0) -> NDArray[np.int64]:
        """Indices of disks that cross a wall by more than ``tol``."""
        return np.flatnonzero(_wall_gaps(self.centers, self.radii, self.box) < -tol)

    def to_array(self) -> FloatArray:
        """The disks as an (N, 3) array of rows [x, y, r]."""
        return np.column_stack([self.centers, self.radii])

    def meshes(
        self, n_boundary: int = 64, n_triangles: int | None = None, *, seed: int | None = None
    ) -> list[Mesh]:
        """One mesh per disk: a graded template of the unit disk (:func:`~grancd.disk_mesh`),
        scaled to each radius, turned by a random angle (no mesh-orientation bias; seeded by
        ``seed``, default the packing's seed) and moved to the disk's centre. All meshes share
        one connectivity. The boundary polygons are inscribed in the circles, so a meshed disk
        has slightly less area than the disk (:func:`mesh_area_factor`) and never overlaps a
        neighbour."""
        template = _unit_disk_mesh(n_boundary, n_triangles)
        rng = np.random.default_rng(self.seed if seed is None else seed)
        angles = rng.uniform(0.0, 2.0 * np.pi, self.n)
        return [
            template.scaled(float(r)).rotated(float(a)).translated(c)
            for c, r, a in zip(self.centers, self.radii, angles, strict=True)
        ]

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_particles(
        cls,
        particles: ArrayLike | Iterable[Sequence[float]],
        box: tuple[float, float],
        *,
        overlap_tol: float = DEFAULT_OVERLAP_TOL,
    ) -> Packing:
        """A packing from user-supplied disks, rows [x, y, r], in the box [0, W] × [0, H].

        A packing saved by another code or measured has disks that touch the walls and each
        other only to the printed precision. Overlaps up to ``overlap_tol`` (0 <= overlap_tol
        <= :data:`MAX_OVERLAP_TOL`, default 1e-6) of the smaller radius of a pair, or of the
        radius against a wall, are cleaned: the radii involved shrink just enough that no disk
        overlaps another and every disk is strictly inside the box (the meshes' boundary nodes
        are on the circles, so the contact does not start penetrated); the centres are kept.
        :attr:`cleaning` reports what changed. Disks that touch exactly (gap 0) are kept.

        Raises :class:`ConfigError` naming the offending particle indices if a disk crosses a
        wall or two disks overlap by more than ``overlap_tol``."""
        box = _check_box(box)
        tol = check_range(
            "overlap_tol",
            overlap_tol,
            low=0.0,
            high=MAX_OVERLAP_TOL,
            low_inclusive=True,
            high_inclusive=True,
        )
        try:
            arr = np.asarray(particles, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(
                f"invalid value for `particles`: {particles!r} (allowed: rows [x, y, r])"
            ) from None
        if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
            raise ConfigError(
                f"invalid shape for `particles`: {arr.shape} (allowed: (N, 3) rows [x, y, r], "
                "N >= 1)"
            )
        p = cls(centers=arr[:, :2], radii=arr[:, 2], box=box)
        r = p.radii
        wall_gaps = _wall_gaps(p.centers, r, box)
        out = np.flatnonzero(wall_gaps < -tol * r)
        if out.size:
            i = int(out[0])
            x, y, ri = arr[i]
            idx = ", ".join(str(int(k)) for k in out[:5]) + (
                f" and {out.size - 5} more" if out.size > 5 else ""
            )
            raise ConfigError(
                f"invalid value for `particles`: particle(s) {idx} not inside the box "
                f"(particle {i}: x={x:g}, y={y:g}, r={ri:g}; allowed: r <= x <= {box[0]:g} - r "
                f"and r <= y <= {box[1]:g} - r, to within overlap_tol = {tol:g} of r)"
            )
        pairs, gaps = _pair_gaps(p.centers, r, 0.0)
        overlapping = gaps < 0.0
        pairs, overlaps = pairs[overlapping], -gaps[overlapping]
        rel = overlaps / np.minimum(r[pairs[:, 0]], r[pairs[:, 1]])
        beyond = pairs[rel > tol]
        if beyond.size:
            beyond = beyond[np.lexsort((beyond[:, 1], beyond[:, 0]))]
            raise ConfigError(
                f"invalid value for `particles`: overlapping particle pairs "
                f"{_format_indices(beyond)} (allowed: |c_i - c_j| >= r_i + r_j - overlap_tol * "
                f"min(r_i, r_j) for every pair, overlap_tol = {tol:g})"
            )
        at_wall = wall_gaps <= 0.0
        if not (pairs.size or at_wall.any()):
            return p
        wall_overlaps = np.maximum(-wall_gaps, 0.0)
        radii = _shrink_to_clear(r, pairs, overlaps, wall_overlaps, at_wall)
        shrink = (r - radii) / r
        cleaning = Cleaning(
            overlap_tol=tol,
            n_pairs=len(pairs),
            max_pair_overlap=float(rel.max()) if rel.size else 0.0,
            n_walls=int(at_wall.sum()),
            max_wall_overlap=float(wall_overlaps.max()),
            max_wall_overlap_rel=float((wall_overlaps / r).max()),
            n_shrunk=int(np.count_nonzero(shrink > 0.0)),
            max_shrink=float(shrink.max()),
        )
        cleaned = cls(centers=p.centers, radii=radii, box=box, cleaning=cleaning)
        gap = cleaned.min_gap()
        wall_gap = float(_wall_gaps(cleaned.centers, radii, box).min())
        if not (gap >= 0.0 and wall_gap > 0.0):  # cannot happen: see _shrink_to_clear
            raise SolverError(
                f"cleaning the particles left a gap of {gap:g} m, {wall_gap:g} m to a wall "
                "(expected >= 0 and > 0)"
            )
        return cleaned

    @staticmethod
    def radii_from_distribution(
        n: int, d_min: float, d_max: float, seed: int | np.random.Generator = 0
    ) -> FloatArray:
        """``n`` radii whose diameters are uniform by area fraction on ``[d_min, d_max]``
        (see :func:`sample_diameters`)."""
        return 0.5 * sample_diameters(n, d_min, d_max, seed)

    @classmethod
    def generate(
        cls,
        n: int,
        phi0: float,
        size_ratio: float | None = None,
        box: tuple[float, float] | None = None,
        d_min: float | None = None,
        d_max: float | None = None,
        aspect: float | None = None,
        seed: int = 0,
        max_time: float = 300.0,
        *,
        n_boundary: int | None = None,
        n_triangles: int | None = None,
    ) -> Packing:
        """``n`` non-overlapping disks at packing fraction ``phi0`` (exact to rounding).

        ``phi0`` is the packing fraction of the disks (:attr:`phi`), or, with ``n_boundary``
        (and optionally ``n_triangles``) given, that of their meshes (:meth:`mesh_phi` with the
        same arguments, the Φ a run starts from): then the disks are grown to
        ``phi0 / mesh_area_factor(n_boundary, n_triangles)``, a denser disk packing whose
        inscribed polygons fill ``phi0``. Let A = π r² for disks, A = π r² · that factor for
        meshes. Diameters are uniform by area fraction with d_max/d_min = ``size_ratio``
        (default 1.5). Two modes:

        * ``box=(W, H)`` given (default: the paper's 0.42 × 0.51 m box when neither ``box`` nor
          diameters are given): the diameters are scaled so that Σ A = ``phi0`` · W · H; the
          sampled minimum d_min ≈ sqrt(4 Φ0 W H / (size_ratio π n)).
        * ``d_min`` and/or ``d_max`` given (the other from ``size_ratio``): the box is derived,
          with width / height = ``aspect`` (default the paper's 0.42 / 0.51) and area
          Σ A / ``phi0`` (:func:`box_for_diameters`).

        Positions follow the growth protocol of the module docstring; the result is
        deterministic for a given ``seed``. Raises :class:`ConfigError` for invalid input or if
        the packing jams below ``phi0`` (the message gives the best fraction reached, of the
        same kind as ``phi0``), :class:`SolverError` if ``max_time`` seconds are exceeded. A
        :class:`ConfigError` for a jammed packing carries the best reached fraction as its
        ``best_phi`` attribute.
        """
        n = check_int("n", n, low=1)
        phi0 = check_range("phi0", phi0, low=0.0, high=1.0)
        seed = _check_seed(seed)
        max_time = check_range("max_time", max_time, low=0.0)
        if size_ratio is not None:
            size_ratio = check_range("size_ratio", size_ratio, low=1.0, low_inclusive=True)
        if d_min is not None:
            d_min = check_range("d_min", d_min, low=0.0)
        if d_max is not None:
            d_max = check_range("d_max", d_max, low=0.0)
        diameters_given = d_min is not None or d_max is not None
        if box is not None and diameters_given:
            raise ConfigError(
                f"invalid combination: box={box!r} and d_min={d_min!r}, d_max={d_max!r} "
                "(allowed: either `box` (diameters derived from phi0) or `d_min`/`d_max` (box "
                "derived), not both)"
            )
        if box is not None and aspect is not None:
            raise ConfigError(
                f"invalid combination: box={box!r} and aspect={aspect!r} (allowed: `aspect` only "
                "when the box is derived from `d_min`/`d_max`)"
            )
        if n_boundary is None and n_triangles is not None:
            raise ConfigError(
                f"invalid combination: n_triangles={n_triangles!r} without `n_boundary` "
                "(allowed: `n_triangles` only with `n_boundary`, for Φ0 of the meshes)"
            )
        factor = 1.0 if n_boundary is None else mesh_area_factor(n_boundary, n_triangles)

        rng = np.random.default_rng(seed)
        if diameters_given:
            if d_min is not None and d_max is not None:
                if d_max < d_min:
                    raise ConfigError(
                        f"invalid value for `d_max`: {d_max!r} (allowed: d_max >= d_min = "
                        f"{d_min:g})"
                    )
                if size_ratio is not None and not math.isclose(
                    d_max / d_min, size_ratio, rel_tol=1e-12
                ):
                    raise ConfigError(
                        f"invalid value for `size_ratio`: {size_ratio!r} (allowed: d_max/d_min = "
                        f"{d_max / d_min:g} when both d_min and d_max are given, or omit it)"
                    )
            elif d_min is not None:
                d_max = d_min * (1.5 if size_ratio is None else size_ratio)
            else:
                assert d_max is not None
                d_min = d_max / (1.5 if size_ratio is None else size_ratio)
            assert d_min is not None and d_max is not None
            asp = PAPER_ASPECT if aspect is None else check_range("aspect", aspect, low=0.0)
            diam = sample_diameters(n, d_min, d_max, rng)
            box_t = box_for_diameters(diam, phi0, asp, factor)
        else:
            box_t = PAPER_BOX if box is None else _check_box(box)
            ratio = 1.5 if size_ratio is None else size_ratio
            unit = sample_diameters(n, 1.0, ratio, rng)
            unit_area = factor * math.pi / 4.0 * float(np.sum(unit**2))
            scale = math.sqrt(phi0 * box_t[0] * box_t[1] / unit_area)
            diam = scale * unit
            d_min, d_max = scale, scale * ratio
        radii = 0.5 * diam

        try:
            centers = _grow(radii, box_t, phi0 / factor, d_min, rng, time.perf_counter() + max_time)
        except _Jammed as jam:
            best = jam.best_phi * factor
            what = "" if n_boundary is None else " (of the meshes)"
            err = ConfigError(
                f"invalid value for `phi0`: {phi0:g} cannot be reached for n={n} disks "
                f"(size_ratio={d_max / d_min:g}) in a {box_t[0]:g} x {box_t[1]:g} box: the "
                f"packing jams, best overlap-free packing fraction reached{what} = {best:.4f} "
                "(allowed: phi0 below the jamming fraction of the distribution, about "
                "0.84 for large n; small boxes jam early, so few disks need a lower "
                "phi0, about 0.75)"
            )
            err.best_phi = best  # type: ignore[attr-defined]
            raise err from None
        except _Timeout as late:
            raise SolverError(
                f"packing generation: max_time={max_time:g} s exceeded for n={n}, phi0={phi0:g} "
                f"(best overlap-free packing fraction reached = {late.best_phi * factor:.4f}); "
                "raise max_time or lower phi0"
            ) from None
        packing = cls(centers=centers, radii=radii, box=box_t, seed=seed, d_min=d_min, d_max=d_max)
        gap = packing.min_gap()
        if not gap > 0.0:  # cannot happen after a converged relaxation; never return overlaps
            raise SolverError(
                f"packing generation: minimum gap {gap:g} m after relaxation (expected > 0)"
            )
        return packing


# ---------------------------------------------------------------------- relaxation


class _Relaxer:
    """FIRE minimisation of E = ½ Σ overlap² (pairs and walls) in units of d_min, with a Verlet
    neighbour list (cKDTree) rebuilt when a disk has moved more than half the skin."""

    skin = 0.4

    def __init__(self, width: float, height: float) -> None:
        self.w = width
        self.h = height
        self.pi = np.empty(0, dtype=np.int64)
        self.pj = np.empty(0, dtype=np.int64)
        self.x_build: FloatArray | None = None

    def build(self, x: FloatArray, rad: FloatArray) -> None:
        if len(rad) > 1:
            cutoff = 2.0 * float(rad.max()) + self.skin
            pairs = cKDTree(x).query_pairs(cutoff, output_type="ndarray").reshape(-1, 2)
            self.pi = np.ascontiguousarray(pairs[:, 0], dtype=np.int64)
            self.pj = np.ascontiguousarray(pairs[:, 1], dtype=np.int64)
        self.x_build = x.copy()

    def forces(self, x: FloatArray, rad: FloatArray) -> tuple[FloatArray, float, float]:
        """Forces −∇E (N, 2), the largest overlap and the mean contact force."""
        n = len(rad)
        fx = np.zeros(n)
        fy = np.zeros(n)
        max_ov = 0.0
        sum_ov = 0.0
        n_ov = 0
        if self.pi.size:
            pi, pj = self.pi, self.pj
            dx = x[pj, 0] - x[pi, 0]
            dy = x[pj, 1] - x[pi, 1]
            dist = np.sqrt(dx * dx + dy * dy)
            ov = rad[pi] + rad[pj] - dist
            m = ov > 0.0
            if m.any():
                ovm = ov[m]
                s = ovm / np.maximum(dist[m], 1e-300)
                gx = dx[m] * s
                gy = dy[m] * s
                i, j = pi[m], pj[m]
                fx += np.bincount(j, gx, n) - np.bincount(i, gx, n)
                fy += np.bincount(j, gy, n) - np.bincount(i, gy, n)
                max_ov = float(ovm.max())
                sum_ov = float(ovm.sum())
                n_ov = int(ovm.size)
        for coord, lim, f in ((0, self.w, fx), (1, self.h, fy)):
            lo = np.maximum(rad - x[:, coord], 0.0)
            hi = np.maximum(x[:, coord] + rad - lim, 0.0)
            f += lo - hi
            max_ov = max(max_ov, float(lo.max()), float(hi.max()))
            sum_ov += float(lo.sum() + hi.sum())
            n_ov += int(np.count_nonzero(lo) + np.count_nonzero(hi))
        mean_f = sum_ov / n_ov if n_ov else 0.0
        return np.column_stack([fx, fy]), max_ov, mean_f

    def relax(self, x: FloatArray, rad: FloatArray, tol: float, deadline: float) -> bool:
        """Minimise in place from ``x``; True if the largest overlap fell below ``tol``, False if
        the state is jammed (stable with overlaps) or the iteration budget ran out."""
        dt_max, dt = 0.5, 0.05
        alpha0, alpha = 0.1, 0.1
        n_pos = 0
        v = np.zeros_like(x)
        self.build(x, rad)
        for it in range(_MAX_ITER):
            assert self.x_build is not None
            if 2.0 * float(np.max(np.abs(x - self.x_build))) * math.sqrt(2.0) > self.skin:
                self.build(x, rad)
            f, max_ov, mean_f = self.forces(x, rad)
            if max_ov < tol:
                return True
            if it % 50 == 0:
                f_res = float(np.sqrt(np.max(np.sum(f * f, axis=1))))
                if f_res < _JAM_FORCE_REL * mean_f:
                    return False
                if time.perf_counter() > deadline:
                    raise _DeadlinePassed
            p = float(np.vdot(f, v))
            if p > 0.0:
                n_pos += 1
                if n_pos > 5:
                    dt = min(dt * 1.1, dt_max)
                    alpha *= 0.99
            else:
                n_pos = 0
                dt = max(dt * 0.5, 1e-3)
                alpha = alpha0
                x -= 0.5 * dt * v
                v[:] = 0.0
            v += dt * f
            vn = math.sqrt(float(np.vdot(v, v)))
            fn = math.sqrt(float(np.vdot(f, f)))
            if fn > 0.0:
                v *= 1.0 - alpha
                v += (alpha * vn / fn) * f
            x += dt * v
        return False


class _DeadlinePassed(Exception):
    """Raised by :meth:`_Relaxer.relax` when the generation's deadline has passed."""


class _GrowthStopped(Exception):
    """The growth stopped before the target; ``best_phi`` is the best overlap-free disk
    fraction reached."""

    def __init__(self, best_phi: float) -> None:
        super().__init__(best_phi)
        self.best_phi = best_phi


class _Jammed(_GrowthStopped):
    pass


class _Timeout(_GrowthStopped):
    pass


def _grow(
    radii: FloatArray,
    box: tuple[float, float],
    phi0: float,
    d_min: float,
    rng: np.random.Generator,
    deadline: float,
) -> FloatArray:
    """Positions (m) of disks of the given radii (packing fraction ``phi0``), non-overlapping
    in ``box``, by growth and relaxation from random positions (module docstring). Raises
    :class:`_Jammed` or :class:`_Timeout` with the best fraction reached."""
    n = len(radii)
    w, h = box[0] / d_min, box[1] / d_min
    rad_full = radii / d_min * (1.0 + _INFLATE)
    phi_full = phi0 * (1.0 + _INFLATE) ** 2

    def rad_at(phi: float) -> FloatArray:
        return rad_full * math.sqrt(phi / phi_full)

    phi_first = min(phi_full, _PHI_START)
    r0 = rad_at(phi_first)
    lo_x, hi_x = np.minimum(r0, w / 2), np.maximum(w - r0, w / 2)
    lo_y, hi_y = np.minimum(r0, h / 2), np.maximum(h - r0, h / 2)
    u = rng.random((n, 2))
    x_good = np.column_stack([lo_x + u[:, 0] * (hi_x - lo_x), lo_y + u[:, 1] * (hi_y - lo_y)])
    phi_good = 0.0
    dphi = phi_first
    relaxer = _Relaxer(w, h)
    try:
        while phi_good < phi_full:
            phi_try = min(phi_full, phi_good + dphi)
            x = x_good.copy()
            if relaxer.relax(x, rad_at(phi_try), _OVERLAP_TOL, deadline):
                dphi = _DPHI_FIRST if phi_good == 0.0 else 1.5 * dphi
                dphi = min(dphi, _DPHI_MAX if phi_try < _PHI_SLOW else _DPHI_SLOW)
                phi_good, x_good = phi_try, x
            else:
                if phi_try - phi_good <= _DPHI_MIN * (1.0 + 1e-9):
                    raise _Jammed(phi_good / (1.0 + _INFLATE) ** 2)
                dphi = max(0.5 * (phi_try - phi_good), _DPHI_MIN)
    except _DeadlinePassed:
        raise _Timeout(phi_good / (1.0 + _INFLATE) ** 2) from None
    return x_good * d_min
