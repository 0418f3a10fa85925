"""Initial packings: polydisperse, non-overlapping disks in a rectangular box.

Diameters are uniform by area fraction (number density ∝ d⁻² on [d_min, d_max], DESIGN.md §2
"Geometry", ALGORITHMS.md §0 correction 1) and are scaled so that the packing fraction equals the
requested Φ0 exactly. Positions come from the growth protocol of ALGORITHMS.md §5.1: disks start at
random positions with shrunken radii, and the radii are grown to full size in steps, each followed
by a FIRE minimisation of a frictionless harmonic overlap energy (disk–disk and disk–wall) until the
largest overlap is below 1e-6 d_min. The relaxation uses radii inflated by a factor (1 + 1e-4), and
the true radii are returned, so every disk–disk and disk–wall gap is at least about 1e-4 r.

If the packing jams before Φ0 is reached (Φ0 at or above the jamming fraction of the distribution,
≈ 0.84 for many disks, lower in small boxes: DESIGN.md §2 "Small boxes jam early") a
:class:`~grancd.errors.ConfigError` says so; an overlapping packing is never returned.
"""

from __future__ import annotations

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

__all__ = ["PAPER_ASPECT", "PAPER_BOX", "Packing", "sample_diameters", "size_distribution_cdf"]

#: Box of the paper (width along x, height along y), m.
PAPER_BOX: tuple[float, float] = (0.42, 0.51)
#: Width / height of the paper's box.
PAPER_ASPECT: float = PAPER_BOX[0] / PAPER_BOX[1]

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


@dataclass(frozen=True, eq=False)
class Packing:
    """Disks in the box [0, width] × [0, height].

    ``centers`` (N, 2) and ``radii`` (N,) in m, ``box`` = (width, height) in m, ``seed`` the seed
    that generated it (``None`` for user-supplied particles), ``d_min``/``d_max`` the bounds of the
    diameter distribution it was sampled from (``None`` if unknown). Arrays are read-only.
    Build with :meth:`generate` or :meth:`from_particles`.
    """

    centers: FloatArray
    radii: FloatArray
    box: tuple[float, float]
    seed: int | None = None
    d_min: float | None = None
    d_max: float | None = None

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
        """Packing fraction Σ π r² / (width · height)."""
        return float(math.pi * np.sum(self.radii**2) / (self.box[0] * self.box[1]))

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
        has slightly less area than the disk and never overlaps a neighbour."""
        template = disk_mesh(1.0, n_boundary, n_triangles)
        rng = np.random.default_rng(self.seed if seed is None else seed)
        angles = rng.uniform(0.0, 2.0 * np.pi, self.n)
        return [
            template.scaled(float(r)).rotated(float(a)).translated(c)
            for c, r, a in zip(self.centers, self.radii, angles, strict=True)
        ]

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_particles(
        cls, particles: ArrayLike | Iterable[Sequence[float]], box: tuple[float, float]
    ) -> Packing:
        """A packing from user-supplied disks, rows [x, y, r], in the box [0, W] × [0, H].

        Raises :class:`ConfigError` naming the offending particle indices if a disk is not inside
        the box or two disks overlap (touching is allowed)."""
        box = _check_box(box)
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
        out = p.outside()
        if out.size:
            i = int(out[0])
            x, y, r = arr[i]
            idx = ", ".join(str(int(k)) for k in out[:5]) + (
                f" and {out.size - 5} more" if out.size > 5 else ""
            )
            raise ConfigError(
                f"invalid value for `particles`: particle(s) {idx} not inside the box "
                f"(particle {i}: x={x:g}, y={y:g}, r={r:g}; allowed: r <= x <= {box[0]:g} - r "
                f"and r <= y <= {box[1]:g} - r)"
            )
        ov = p.overlaps()
        if ov.size:
            raise ConfigError(
                f"invalid value for `particles`: overlapping particle pairs {_format_indices(ov)} "
                "(allowed: |c_i - c_j| >= r_i + r_j for every pair)"
            )
        return p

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
    ) -> Packing:
        """``n`` non-overlapping disks at packing fraction ``phi0`` (exact to rounding).

        Diameters are uniform by area fraction with d_max/d_min = ``size_ratio`` (default 1.5).
        Two modes:

        * ``box=(W, H)`` given (default: the paper's 0.42 × 0.51 m box when neither ``box`` nor
          diameters are given): the diameters are scaled so that Σ π r² = ``phi0`` · W · H; the
          sampled minimum d_min ≈ sqrt(4 Φ0 W H / (size_ratio π n)).
        * ``d_min`` and/or ``d_max`` given (the other from ``size_ratio``): the box is derived,
          with width / height = ``aspect`` (default the paper's 0.42 / 0.51) and area
          Σ π r² / ``phi0``.

        Positions follow the growth protocol of ALGORITHMS.md §5.1 (see the module docstring);
        the result is deterministic for a given ``seed``. Raises :class:`ConfigError` for invalid
        input or if the packing jams below ``phi0`` (the message gives the best fraction reached),
        :class:`SolverError` if ``max_time`` seconds are exceeded. A :class:`ConfigError` for a
        jammed packing carries the best reached fraction as its ``best_phi`` attribute.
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
            area = math.pi / 4.0 * float(np.sum(diam**2)) / phi0
            width = math.sqrt(area * asp)
            box_t = (width, area / width)
        else:
            box_t = PAPER_BOX if box is None else _check_box(box)
            ratio = 1.5 if size_ratio is None else size_ratio
            unit = sample_diameters(n, 1.0, ratio, rng)
            scale = math.sqrt(phi0 * box_t[0] * box_t[1] / (math.pi / 4.0 * float(np.sum(unit**2))))
            diam = scale * unit
            d_min, d_max = scale, scale * ratio
        radii = 0.5 * diam

        centers = _grow(
            radii,
            box_t,
            phi0,
            d_min,
            rng,
            time.perf_counter() + max_time,
            size_ratio=d_max / d_min,
            max_time=max_time,
        )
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
                    raise _Timeout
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


class _Timeout(Exception):
    pass


def _grow(
    radii: FloatArray,
    box: tuple[float, float],
    phi0: float,
    d_min: float,
    rng: np.random.Generator,
    deadline: float,
    *,
    size_ratio: float,
    max_time: float,
) -> FloatArray:
    """Positions (m) of disks of the given radii, non-overlapping in ``box``, by growth and
    relaxation from random positions (ALGORITHMS.md §5.1)."""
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
                    best = phi_good / (1.0 + _INFLATE) ** 2
                    err = ConfigError(
                        f"invalid value for `phi0`: {phi0:g} cannot be reached for n={n} disks "
                        f"(size_ratio={size_ratio:g}) in a {box[0]:g} x {box[1]:g} box: the "
                        f"packing jams, best overlap-free packing fraction reached = {best:.4f} "
                        "(allowed: phi0 below the jamming fraction of the distribution, about "
                        "0.84 for large n; small boxes jam early, so few disks need a lower "
                        "phi0, about 0.75)"
                    )
                    err.best_phi = best  # type: ignore[attr-defined]
                    raise err
                dphi = max(0.5 * (phi_try - phi_good), _DPHI_MIN)
    except _Timeout:
        raise SolverError(
            f"packing generation: max_time={max_time:g} s exceeded for n={n}, phi0={phi0:g} "
            f"(best overlap-free packing fraction reached = "
            f"{phi_good / (1.0 + _INFLATE) ** 2:.4f}); raise max_time or lower phi0"
        ) from None
    return x_good * d_min
