"""Triangle (T3) meshes of the particles: the :class:`Mesh` container and the generators
:func:`disk_mesh` (graded disk, docs/method.md#elements) and :func:`square_mesh` (structured or
perturbed rectangles for FEM tests).

Conventions
-----------
* ``nodes`` is an ``(n, 2)`` C-contiguous ``float64`` array, ``triangles`` an ``(m, 3)``
  ``int64`` array of node ids, every triangle counter-clockwise (positive signed area).
* ``boundary`` lists the node ids of the single closed boundary polyline in counter-clockwise
  order (the domain is on the left); segment ``k`` goes from ``boundary[k]`` to
  ``boundary[(k + 1) % n_b]`` and its outward normal is ``(t_y, -t_x)`` with ``t`` the unit
  tangent.
* Meshes are immutable: the arrays are read-only, and the transformations (:meth:`Mesh.scaled`,
  :meth:`Mesh.rotated`, :meth:`Mesh.translated`) return new meshes.

Disk meshes
-----------
:func:`disk_mesh` puts ``n_boundary`` nodes exactly on the circle and fills the inscribed polygon
with ``n_i = (n_triangles - n_boundary + 2) / 2`` interior nodes (Euler's formula for a
triangulated polygon, ``n_T = 2 n_i + n_b - 2``), so the triangle count is exact whenever
``n_triangles - n_boundary`` is even (one more otherwise). The interior nodes start on concentric
rings spaced by a size function that grows linearly from the boundary segment length ``h_b`` at
the circle to ``g h_b`` at the centre; the grading ``g`` is the one for which the size function
predicts the requested count. They are then relaxed by the spring smoothing of Persson & Strang
(DistMesh, SIAM Review 46, 2004) with the boundary nodes fixed, re-triangulating by Delaunay
whenever nodes have moved by more than a tenth of ``h_b``. The disk is convex and its boundary
nodes are on the convex hull, so the Delaunay triangulation of all nodes covers exactly the
boundary polygon. Everything is deterministic (no random numbers).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from grancd.errors import ConfigError, check_int, check_range

__all__ = [
    "DEFAULT_GRADING",
    "QUALITY_FLOOR",
    "Mesh",
    "default_triangles",
    "disk_mesh",
    "square_mesh",
]

#: Nominal ratio of the element size at the centre of a disk to the boundary segment length used
#: by :func:`default_triangles` (docs/method.md#elements: "about 3x the boundary size").
DEFAULT_GRADING = 3.0

#: Smallest angle (degrees) that :func:`disk_mesh` accepts in the meshes it returns.
QUALITY_FLOOR = 25.0

# Calibration of the triangle-count model n_T(g) = C (8 pi / sqrt 3) (R / h_b)^2 I(g - 1) (see
# `_predicted_triangles`): the smoothed meshes have slightly shorter edges than the size function
# so that the boundary elements come out with edges ~h_b; C is set so that the default disk
# (n_b = 64, grading 3) has exactly 400 triangles, the value of docs/method.md#elements.
_COUNT_CALIBRATION = 1.179

# Allowed grading range: below 1/2 the interior is much finer than the boundary (flat boundary
# elements); the upper limit keeps the size gradient |dh/dr| = (g - 1) h_b / R below 0.5.
_GRADING_MIN = 0.5
_MAX_SIZE_GRADIENT = 0.5

_BOUNDARY_KEY = "grancd_boundary"
_PATTERNS = ("crossed", "alternating", "right", "irregular")


# --------------------------------------------------------------------------------------------
# Mesh container
# --------------------------------------------------------------------------------------------


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _signed_areas(nodes: NDArray[np.float64], triangles: NDArray[np.int64]) -> NDArray[np.float64]:
    p0 = nodes[triangles[:, 0]]
    p1 = nodes[triangles[:, 1]]
    p2 = nodes[triangles[:, 2]]
    return 0.5 * (
        (p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1])
        - (p1[:, 1] - p0[:, 1]) * (p2[:, 0] - p0[:, 0])
    )


def _as_index_array(name: str, value: ArrayLike, ndim: int) -> NDArray[np.int64]:
    """``value`` as a C-contiguous int64 array of dimension ``ndim``, else ConfigError."""
    arr = np.asarray(value)
    if arr.size and (arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer)):
        raise ConfigError(
            f"invalid value for `{name}`: array of dtype {arr.dtype} (allowed: integer node ids)"
        )
    if arr.ndim != ndim:
        shape = "(m, 3)" if ndim == 2 else "(k,)"
        raise ConfigError(
            f"invalid value for `{name}`: array of shape {arr.shape} (allowed: shape {shape})"
        )
    return np.ascontiguousarray(arr, dtype=np.int64)


def _boundary_from_triangles(triangles: NDArray[np.int64], n_nodes: int) -> NDArray[np.int64]:
    """Chain the boundary edges (directed edges without a reverse) into one ccw loop."""
    directed = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    code = directed[:, 0] * n_nodes + directed[:, 1]
    rev = directed[:, 1] * n_nodes + directed[:, 0]
    bd = directed[~np.isin(code, rev)]
    if len(bd) == 0:
        raise ConfigError("invalid value for `triangles`: the mesh has no boundary edge")
    succ: dict[int, int] = {}
    for a, b in bd.tolist():
        if a in succ:
            raise ConfigError(
                f"invalid value for `triangles`: boundary node {a} has two outgoing boundary "
                "edges (allowed: a single closed boundary loop)"
            )
        succ[a] = b
    start = int(bd[:, 0].min())
    loop = [start]
    node = succ[start]
    while node != start and len(loop) <= len(bd):
        loop.append(node)
        node = succ.get(node, start)
    if len(loop) != len(bd):
        raise ConfigError(
            f"invalid value for `triangles`: the boundary has {len(bd)} edges but the loop "
            f"through node {start} has {len(loop)} (allowed: a single closed boundary loop)"
        )
    return np.asarray(loop, dtype=np.int64)


class Mesh:
    """An immutable 2D T3 mesh with one closed counter-clockwise boundary polyline.

    Parameters
    ----------
    nodes : array_like, shape (n, 2)
        Node coordinates (finite).
    triangles : array_like of int, shape (m, 3)
        Node ids of each triangle, counter-clockwise (positive signed area).
    boundary : array_like of int, shape (k,), optional
        Node ids of the closed boundary polyline in counter-clockwise order, without repeating
        the first node. If omitted it is derived from ``triangles`` and starts at the smallest
        boundary node id.

    Raises
    ------
    ConfigError
        If an array has the wrong shape or type, a coordinate is not finite, a node id is out of
        range, a triangle is not counter-clockwise (or degenerate), a node is used by no
        triangle, the triangulation is not an oriented manifold with a single boundary loop, or
        ``boundary`` does not match the boundary edges of the triangulation.
    """

    __slots__ = ("_boundary", "_nodes", "_triangles")

    def __init__(
        self, nodes: ArrayLike, triangles: ArrayLike, boundary: ArrayLike | None = None
    ) -> None:
        p = np.asarray(nodes)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
            raise ConfigError(
                f"invalid value for `nodes`: array of shape {p.shape} (allowed: shape (n, 2) "
                "with n >= 3)"
            )
        if not (np.issubdtype(p.dtype, np.floating) or np.issubdtype(p.dtype, np.integer)):
            raise ConfigError(
                f"invalid value for `nodes`: array of dtype {p.dtype} (allowed: real numbers)"
            )
        p = np.array(p, dtype=np.float64, order="C", copy=True)
        bad = ~np.isfinite(p).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ConfigError(
                f"invalid value for `nodes`: node {i} at {p[i].tolist()} is not finite "
                f"({int(bad.sum())} such nodes; allowed: finite coordinates)"
            )
        n = p.shape[0]

        t = _as_index_array("triangles", triangles, 2)
        if t.shape[1] != 3 or t.shape[0] < 1:
            raise ConfigError(
                f"invalid value for `triangles`: array of shape {t.shape} (allowed: shape (m, 3) "
                "with m >= 1)"
            )
        t = t.copy()
        out = (t < 0) | (t >= n)
        if out.any():
            e, c = (int(v) for v in np.argwhere(out)[0])
            raise ConfigError(
                f"invalid value for `triangles`: triangle {e} has node id {int(t[e, c])} "
                f"(allowed: 0 <= id < n_nodes = {n})"
            )
        areas = _signed_areas(p, t)
        pt = p[t]
        edge2 = np.max(np.sum((pt - np.roll(pt, 1, axis=1)) ** 2, axis=2), axis=1)
        bad = ~(areas > 1e-12 * edge2)  # clockwise, or flat relative to its own size
        if bad.any():
            e = int(np.flatnonzero(bad)[0])
            kind = "clockwise" if areas[e] < 0 else "degenerate"
            raise ConfigError(
                f"invalid value for `triangles`: triangle {e} = {t[e].tolist()} is {kind} "
                f"(signed area {areas[e]:.6g}; {int(bad.sum())} such triangles; allowed: "
                "counter-clockwise triangles with positive area)"
            )
        used = np.zeros(n, dtype=bool)
        used[t.ravel()] = True
        if not used.all():
            i = int(np.flatnonzero(~used)[0])
            raise ConfigError(
                f"invalid value for `nodes`: node {i} is used by no triangle "
                f"({int((~used).sum())} such nodes; allowed: every node in some triangle)"
            )
        directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        code = directed[:, 0] * n + directed[:, 1]
        uniq, counts = np.unique(code, return_counts=True)
        if (counts > 1).any():
            c = int(uniq[counts > 1][0])
            raise ConfigError(
                f"invalid value for `triangles`: directed edge ({c // n}, {c % n}) occurs in "
                "more than one triangle (allowed: a consistently oriented manifold mesh)"
            )

        if boundary is None:
            b = _boundary_from_triangles(t, n)
        else:
            b = _as_index_array("boundary", boundary, 1).copy()
            if len(b) < 3:
                raise ConfigError(
                    f"invalid value for `boundary`: {len(b)} node ids (allowed: at least 3)"
                )
            if ((b < 0) | (b >= n)).any():
                k = int(np.flatnonzero((b < 0) | (b >= n))[0])
                raise ConfigError(
                    f"invalid value for `boundary`: entry {k} is node id {int(b[k])} "
                    f"(allowed: 0 <= id < n_nodes = {n})"
                )
            if len(np.unique(b)) != len(b):
                raise ConfigError(
                    "invalid value for `boundary`: repeated node ids (allowed: each boundary "
                    "node once, without closing the loop)"
                )
            rev = directed[:, 1] * n + directed[:, 0]
            bd_codes = np.sort(code[~np.isin(code, rev)])
            loop_codes = b * n + np.roll(b, -1)
            if len(bd_codes) != len(b) or not np.array_equal(np.sort(loop_codes), bd_codes):
                reversed_codes = np.roll(b, -1) * n + b
                if len(bd_codes) == len(b) and np.array_equal(np.sort(reversed_codes), bd_codes):
                    raise ConfigError(
                        "invalid value for `boundary`: the polyline is clockwise "
                        "(allowed: counter-clockwise order, domain on the left)"
                    )
                raise ConfigError(
                    f"invalid value for `boundary`: {len(b)} node ids do not match the "
                    f"{len(bd_codes)} boundary edges of the triangulation (allowed: the "
                    "counter-clockwise boundary loop of `triangles`)"
                )
        self._nodes = _readonly(p)
        self._triangles = _readonly(t)
        self._boundary = _readonly(b)

    # -- basic data ---------------------------------------------------------------------------

    @property
    def nodes(self) -> NDArray[np.float64]:
        """Node coordinates, shape (n, 2), read-only."""
        return self._nodes

    @property
    def triangles(self) -> NDArray[np.int64]:
        """Counter-clockwise node ids of each triangle, shape (m, 3), read-only."""
        return self._triangles

    @property
    def boundary(self) -> NDArray[np.int64]:
        """Counter-clockwise node ids of the closed boundary polyline, read-only."""
        return self._boundary

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return int(self._nodes.shape[0])

    @property
    def n_triangles(self) -> int:
        """Number of triangles."""
        return int(self._triangles.shape[0])

    @property
    def n_boundary(self) -> int:
        """Number of boundary nodes (= number of boundary segments)."""
        return int(self._boundary.shape[0])

    def __repr__(self) -> str:
        return (
            f"Mesh(n_nodes={self.n_nodes}, n_triangles={self.n_triangles}, "
            f"n_boundary={self.n_boundary})"
        )

    # -- geometry -----------------------------------------------------------------------------

    def areas(self) -> NDArray[np.float64]:
        """Signed triangle areas, shape (m,); all positive for a valid mesh."""
        return _signed_areas(self._nodes, self._triangles)

    def area(self) -> float:
        """Total area of the mesh."""
        return float(self.areas().sum())

    def centroid(self) -> NDArray[np.float64]:
        """Area-weighted centroid of the mesh, shape (2,)."""
        a = self.areas()
        c = self._nodes[self._triangles].mean(axis=1)
        return (a[:, None] * c).sum(axis=0) / a.sum()

    def radius(self, about: ArrayLike | None = None) -> float:
        """Largest distance from ``about`` (default: the centroid) to a boundary node; the disk
        radius for :func:`disk_mesh` meshes."""
        c = self.centroid() if about is None else _point("about", about)
        return float(np.hypot(*(self._nodes[self._boundary] - c).T).max())

    def edges(self) -> NDArray[np.int64]:
        """Unique undirected edges as sorted node-id pairs, shape (k, 2)."""
        t = self._triangles
        e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        return np.unique(e, axis=0)

    def edge_lengths(self) -> NDArray[np.float64]:
        """Lengths of :meth:`edges`."""
        e = self.edges()
        d = self._nodes[e[:, 1]] - self._nodes[e[:, 0]]
        return np.hypot(d[:, 0], d[:, 1])

    def angles(self) -> NDArray[np.float64]:
        """Interior angles in degrees, shape (m, 3); column ``i`` is the angle at the ``i``-th
        node of each triangle."""
        p = self._nodes[self._triangles]
        out = np.empty(self._triangles.shape)
        for i in range(3):
            u = p[:, (i + 1) % 3] - p[:, i]
            v = p[:, (i + 2) % 3] - p[:, i]
            out[:, i] = np.degrees(
                np.arctan2(np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]), (u * v).sum(axis=1))
            )
        return out

    def min_angle(self) -> float:
        """Smallest interior angle of all triangles, degrees."""
        return float(self.angles().min())

    def max_angle(self) -> float:
        """Largest interior angle of all triangles, degrees."""
        return float(self.angles().max())

    def element_sizes(self) -> NDArray[np.float64]:
        """Size of each triangle as the edge of the equilateral triangle of the same area,
        ``sqrt(4 A / sqrt(3))``, shape (m,)."""
        return np.sqrt(4.0 * self.areas() / math.sqrt(3.0))

    def boundary_lengths(self) -> NDArray[np.float64]:
        """Length of each boundary segment ``boundary[k] -> boundary[k + 1]``, shape (n_b,)."""
        p = self._nodes[self._boundary]
        d = np.roll(p, -1, axis=0) - p
        return np.hypot(d[:, 0], d[:, 1])

    def boundary_normals(self) -> NDArray[np.float64]:
        """Outward unit normal ``(t_y, -t_x)`` of each boundary segment, shape (n_b, 2)."""
        p = self._nodes[self._boundary]
        d = np.roll(p, -1, axis=0) - p
        t = d / np.hypot(d[:, 0], d[:, 1])[:, None]
        return np.stack([t[:, 1], -t[:, 0]], axis=1)

    def quality(self) -> dict[str, float | int]:
        """Summary of the mesh quality.

        Returns
        -------
        dict
            ``min_angle``, ``max_angle`` (degrees), ``min_edge``, ``max_edge``,
            ``min_boundary_edge``, ``max_boundary_edge``, ``min_area``, ``max_area``, ``area``,
            ``n_nodes``, ``n_triangles``, ``n_boundary``, ``n_interior``, ``n_edges``.
        """
        ang = self.angles()
        el = self.edge_lengths()
        bl = self.boundary_lengths()
        a = self.areas()
        return {
            "min_angle": float(ang.min()),
            "max_angle": float(ang.max()),
            "min_edge": float(el.min()),
            "max_edge": float(el.max()),
            "min_boundary_edge": float(bl.min()),
            "max_boundary_edge": float(bl.max()),
            "min_area": float(a.min()),
            "max_area": float(a.max()),
            "area": float(a.sum()),
            "n_nodes": self.n_nodes,
            "n_triangles": self.n_triangles,
            "n_boundary": self.n_boundary,
            "n_interior": self.n_nodes - self.n_boundary,
            "n_edges": len(el),
        }

    # -- transformations ----------------------------------------------------------------------

    def _with_nodes(self, nodes: NDArray[np.float64]) -> Mesh:
        m = object.__new__(Mesh)
        m._nodes = _readonly(np.ascontiguousarray(nodes, dtype=np.float64))
        m._triangles = self._triangles
        m._boundary = self._boundary
        return m

    def scaled(
        self,
        factor: float | None = None,
        *,
        radius: float | None = None,
        about: ArrayLike | None = None,
    ) -> Mesh:
        """Return a copy scaled about ``about`` (default: the centroid).

        Parameters
        ----------
        factor : float, optional
            Scale factor (> 0).
        radius : float, optional
            Instead of ``factor``: the wanted :meth:`radius` (> 0) about ``about``.
        about : array_like, shape (2,), optional
            Fixed point of the scaling; default the centroid.

        Returns
        -------
        Mesh
            The scaled mesh (same connectivity and boundary).
        """
        if (factor is None) == (radius is None):
            raise ConfigError(
                f"invalid value for `factor`/`radius`: factor={factor!r}, radius={radius!r} "
                "(allowed: exactly one of them)"
            )
        c = self.centroid() if about is None else _point("about", about)
        if radius is not None:
            r = check_range("radius", radius, low=0.0)
            f = r / self.radius(c)
        else:
            f = check_range("factor", factor, low=0.0)  # type: ignore[arg-type]
        return self._with_nodes(c + f * (self._nodes - c))

    def rotated(self, angle: float, *, about: ArrayLike | None = None) -> Mesh:
        """Return a copy rotated counter-clockwise by ``angle`` radians about ``about``
        (default: the centroid). Orientation and boundary order are preserved."""
        a = check_range("angle", angle)
        c = self.centroid() if about is None else _point("about", about)
        cs, sn = math.cos(a), math.sin(a)
        d = self._nodes - c
        return self._with_nodes(
            c + np.stack([cs * d[:, 0] - sn * d[:, 1], sn * d[:, 0] + cs * d[:, 1]], axis=1)
        )

    def translated(self, offset: ArrayLike) -> Mesh:
        """Return a copy translated by ``offset`` (shape (2,))."""
        return self._with_nodes(self._nodes + _point("offset", offset))

    # -- input / output -----------------------------------------------------------------------

    def to_meshio(
        self,
        point_data: Mapping[str, ArrayLike] | None = None,
        cell_data: Mapping[str, ArrayLike] | None = None,
    ) -> Any:
        """Return a :class:`meshio.Mesh` (3D points with z = 0, one ``triangle`` block).

        The boundary order is stored as the integer point field ``grancd_boundary`` (position
        in :attr:`boundary`, -1 for interior nodes). Fields with 2 components per point or cell
        are padded to 3 components (z = 0) so that ParaView treats them as vectors.
        """
        import meshio

        pts = np.zeros((self.n_nodes, 3))
        pts[:, :2] = self._nodes
        pd: dict[str, NDArray[Any]] = {}
        for key, value in (point_data or {}).items():
            pd[key] = _field("point_data", key, value, self.n_nodes)
        if _BOUNDARY_KEY in pd:
            raise ConfigError(
                f"invalid value for `point_data`: key {_BOUNDARY_KEY!r} is reserved "
                "(allowed: any other name)"
            )
        bidx = np.full(self.n_nodes, -1, dtype=np.int64)
        bidx[self._boundary] = np.arange(self.n_boundary)
        pd[_BOUNDARY_KEY] = bidx
        cd = {
            key: [_field("cell_data", key, value, self.n_triangles)]
            for key, value in (cell_data or {}).items()
        }
        return meshio.Mesh(
            pts, [("triangle", np.asarray(self._triangles))], point_data=pd, cell_data=cd
        )

    def write(
        self,
        path: str | os.PathLike[str],
        point_data: Mapping[str, ArrayLike] | None = None,
        cell_data: Mapping[str, ArrayLike] | None = None,
    ) -> None:
        """Write the mesh with optional fields through meshio (format from the extension; use
        ``.vtu`` for ParaView).

        Parameters
        ----------
        path : str or os.PathLike
            Output file.
        point_data : mapping of str to array_like, optional
            Nodal fields, each of shape (n,) or (n, k).
        cell_data : mapping of str to array_like, optional
            Element fields, each of shape (m,) or (m, k).
        """
        self.to_meshio(point_data, cell_data).write(os.fspath(path))

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> Mesh:
        """Read a mesh written by :meth:`write` (or any meshio-readable 2D triangle mesh).

        Nodes must have z = 0; all ``triangle`` cell blocks are used; other cell types are
        ignored. The boundary order comes from the ``grancd_boundary`` point field when present,
        else from the triangulation. Triangles are re-oriented counter-clockwise if needed.
        """
        import meshio

        m = meshio.read(os.fspath(path))
        pts = np.asarray(m.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3):
            raise ConfigError(
                f"invalid value for `path`: {os.fspath(path)!r} has points of shape {pts.shape} "
                "(allowed: 2D points)"
            )
        if pts.shape[1] == 3 and np.any(pts[:, 2] != 0.0):
            raise ConfigError(
                f"invalid value for `path`: {os.fspath(path)!r} has points with z != 0 "
                "(allowed: planar meshes in the z = 0 plane)"
            )
        blocks = [np.asarray(c.data) for c in m.cells if c.type == "triangle"]
        if not blocks:
            raise ConfigError(
                f"invalid value for `path`: {os.fspath(path)!r} has no triangle cells "
                "(allowed: a T3 mesh)"
            )
        tri = np.concatenate(blocks).astype(np.int64)
        nodes = np.ascontiguousarray(pts[:, :2])
        if tri.min() >= 0 and tri.max() < len(nodes):
            neg = _signed_areas(nodes, tri) < 0
            tri[neg] = tri[neg][:, [0, 2, 1]]
        boundary = None
        if _BOUNDARY_KEY in m.point_data:
            bidx = np.asarray(m.point_data[_BOUNDARY_KEY]).astype(np.int64).ravel()
            ids = np.flatnonzero(bidx >= 0)
            boundary = ids[np.argsort(bidx[ids], kind="stable")]
        return cls(nodes, tri, boundary)


def _point(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(
            f"invalid value for `{name}`: {value!r} (allowed: two finite numbers)"
        ) from None
    if a.shape != (2,) or not np.isfinite(a).all():
        raise ConfigError(f"invalid value for `{name}`: {value!r} (allowed: two finite numbers)")
    return a


def _field(kind: str, key: str, value: ArrayLike, n: int) -> NDArray[Any]:
    a = np.asarray(value)
    if a.ndim not in (1, 2) or a.shape[0] != n:
        raise ConfigError(
            f"invalid value for `{kind}`[{key!r}]: array of shape {a.shape} "
            f"(allowed: shape ({n},) or ({n}, k))"
        )
    if a.ndim == 2 and a.shape[1] == 2:
        a = np.concatenate([a, np.zeros((n, 1), dtype=a.dtype)], axis=1)
    return np.ascontiguousarray(a)


# --------------------------------------------------------------------------------------------
# Disk meshes
# --------------------------------------------------------------------------------------------


def _grading_integral(a: float) -> float:
    """I(a) = int_0^1 (1 - t) / (1 + a t)^2 dt, the size-function integral of the count model."""
    if abs(a) < 1e-4:
        return 0.5 - 2.0 * a / 3.0 + 0.75 * a * a
    return (a - math.log1p(a)) / (a * a)


def _predicted_triangles(n_boundary: int, grading: float) -> float:
    """Triangle count predicted for a unit disk whose element size grows linearly from the
    boundary chord h_b at r = 1 to ``grading * h_b`` at r = 0: the disk area divided by the
    area of an equilateral triangle of the local size, times a calibration constant."""
    hb = 2.0 * math.sin(math.pi / n_boundary)
    return (
        _COUNT_CALIBRATION
        * (8.0 * math.pi / math.sqrt(3.0))
        * _grading_integral(grading - 1.0)
        / (hb * hb)
    )


def _grading_for(n_boundary: int, n_triangles: float) -> float:
    """Invert :func:`_predicted_triangles` (monotonically decreasing in the grading)."""
    lo, hi = 0.05, 1.0e4
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if _predicted_triangles(n_boundary, mid) > n_triangles:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def _grading_limits(n_boundary: int) -> tuple[float, float]:
    hb = 2.0 * math.sin(math.pi / n_boundary)
    return _GRADING_MIN, 1.0 + _MAX_SIZE_GRADIENT / hb


def _triangle_range(n_boundary: int) -> tuple[int, int]:
    """Range of triangle counts accepted by :func:`disk_mesh` for ``n_boundary``."""
    g_lo, g_hi = _grading_limits(n_boundary)
    lo = max(n_boundary, math.ceil(_predicted_triangles(n_boundary, g_hi)))
    hi = math.floor(_predicted_triangles(n_boundary, g_lo))
    return lo, hi


def default_triangles(n_boundary: int) -> int:
    """Default triangle count of :func:`disk_mesh` for ``n_boundary`` boundary nodes.

    It is the count predicted for a size function growing linearly from the boundary segment
    length ``h_b`` to ``DEFAULT_GRADING * h_b`` (3x) at the centre, rounded so that
    ``n_triangles - n_boundary`` is even (then :func:`disk_mesh` hits it exactly). For coarse
    boundaries the grading is reduced so that the size gradient ``(g - 1) h_b / R`` stays below
    0.2 (``g`` = 1.51 for n_b = 16, 2.02 for n_b = 32, 3 from n_b = 64 on).

    Examples: 8 -> 12, 16 -> 42, 32 -> 136, 64 -> 400, 128 -> 1600, 256 -> 6400,
    512 -> 25600 (about 0.0977 n_b^2 for n_b >= 64).

    Parameters
    ----------
    n_boundary : int
        Number of boundary nodes (>= 8).

    Returns
    -------
    int
        The default number of triangles.
    """
    nb = check_int("n_boundary", n_boundary, low=8)
    hb = 2.0 * math.sin(math.pi / nb)
    g = min(DEFAULT_GRADING, 1.0 + 0.2 / hb)
    n = _predicted_triangles(nb, g)
    k = max(1, round((n - nb + 2) / 2.0))
    return int(2 * k + nb - 2)


def _ring_points(n_boundary: int, n_interior: int, grading: float) -> NDArray[np.float64]:
    """Initial interior nodes of the unit disk: a centre node and concentric rings spaced by the
    size function, with ``n_interior`` nodes in total distributed over the rings in proportion
    to circumference / size."""
    hb = 2.0 * math.sin(math.pi / n_boundary)

    def size(r: float) -> float:
        return hb * (1.0 + (grading - 1.0) * (1.0 - r))

    radii: list[float] = []
    r = 1.0
    while True:
        rn = r - 0.5 * math.sqrt(3.0) * size(r)
        rn = r - 0.5 * math.sqrt(3.0) * size(0.5 * (r + rn))
        if rn < 0.5 * size(max(rn, 0.0)):
            break
        radii.append(rn)
        r = rn
    pts = [np.zeros((1, 2))]
    rest = n_interior - 1
    if rest > 0:
        if not radii:
            radii = [0.5]
        rr = np.asarray(radii)
        w = rr / np.array([size(x) for x in rr])
        q = rest * w / w.sum()
        counts = np.floor(q).astype(np.int64)
        order = np.argsort(-(q - counts), kind="stable")
        counts[order[: rest - int(counts.sum())]] += 1
        for j, (rj, nj) in enumerate(zip(rr, counts, strict=True)):
            if nj == 0:
                continue
            phase = 0.5 * (j % 2) + 0.25
            a = 2.0 * math.pi * (np.arange(nj) + phase) / nj
            pts.append(np.stack([rj * np.cos(a), rj * np.sin(a)], axis=1))
    return np.concatenate(pts)


def _accumulate(
    idx0: NDArray[np.int64], idx1: NDArray[np.int64], f: NDArray[np.float64], n: int
) -> NDArray[np.float64]:
    out = np.empty((n, 2))
    for c in range(2):
        out[:, c] = np.bincount(idx0, f[:, c], n) - np.bincount(idx1, f[:, c], n)
    return out


def _smooth(
    p: NDArray[np.float64], n_boundary: int, grading: float, max_iter: int
) -> NDArray[np.float64]:
    """DistMesh spring smoothing of the interior nodes of ``p`` (boundary nodes ``[:n_b]`` fixed),
    with Delaunay re-triangulation after moves larger than 0.1 h_b."""
    from scipy.spatial import Delaunay

    hb = 2.0 * math.sin(math.pi / n_boundary)
    r_max = math.cos(math.pi / n_boundary) - 0.3 * hb
    n = len(p)
    p = p.copy()
    p_old = np.full_like(p, np.inf)
    edges = np.zeros((0, 2), dtype=np.int64)
    f_scale, dt = 1.2, 0.2
    for _ in range(max_iter):
        if np.max(np.sum((p - p_old) ** 2, axis=1)) > (0.1 * hb) ** 2:
            p_old = p.copy()
            t = Delaunay(p).simplices
            e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
            code = np.unique(e[:, 0] * n + e[:, 1])
            edges = np.stack([code // n, code % n], axis=1)
        bar = p[edges[:, 0]] - p[edges[:, 1]]
        length = np.hypot(bar[:, 0], bar[:, 1])
        mid = 0.5 * (p[edges[:, 0]] + p[edges[:, 1]])
        h = 1.0 + (grading - 1.0) * (1.0 - np.hypot(mid[:, 0], mid[:, 1]))
        l0 = h * f_scale * math.sqrt(np.sum(length**2) / np.sum(h**2))
        force = np.maximum(l0 - length, 0.0) / length
        total = _accumulate(edges[:, 0], edges[:, 1], force[:, None] * bar, n)
        total[:n_boundary] = 0.0
        step = dt * total
        p += step
        rad = np.hypot(p[n_boundary:, 0], p[n_boundary:, 1])
        out = rad > r_max
        if out.any():
            p[n_boundary:][out] *= (r_max / rad[out])[:, None]
        if np.max(np.sum(step**2, axis=1)) < (1e-3 * hb) ** 2:
            break
    return p


def _canonical_triangles(t: NDArray[np.int64]) -> NDArray[np.int64]:
    """Rotate each (ccw) triangle to start at its smallest id and sort the rows."""
    k = np.argmin(t, axis=1)
    rows = np.arange(len(t))[:, None]
    t = t[rows, (k[:, None] + np.arange(3)) % 3]
    order = np.lexsort((t[:, 2], t[:, 1], t[:, 0]))
    return np.ascontiguousarray(t[order], dtype=np.int64)


def disk_mesh(
    radius: float = 0.01,
    n_boundary: int = 64,
    n_triangles: int | None = None,
    center: ArrayLike = (0.0, 0.0),
    *,
    quality_floor: float = QUALITY_FLOOR,
    max_iter: int = 200,
) -> Mesh:
    """Graded T3 mesh of a disk (docs/method.md#elements).

    Parameters
    ----------
    radius : float
        Disk radius R (> 0).
    n_boundary : int
        Number of boundary nodes n_b (>= 8 and <= 1024). Node ``k < n_b`` is the boundary node
        at ``center + R (cos 2 pi k / n_b, sin 2 pi k / n_b)``; the boundary polyline is
        ``0, 1, ..., n_b - 1`` (counter-clockwise) and its segments have length
        ``2 R sin(pi / n_b)``.
    n_triangles : int, optional
        Requested number of triangles (>= n_b - 2); default :func:`default_triangles` (400 for
        n_b = 64). The mesh has ``(n_triangles - n_b + 2) // 2`` interior nodes (rounded half
        up), hence exactly ``n_triangles`` triangles when ``n_triangles - n_b`` is even and
        ``n_triangles + 1`` otherwise.
    center : array_like, shape (2,)
        Centre of the disk.
    quality_floor : float
        Smallest acceptable interior angle in degrees (default 25).
    max_iter : int
        Iteration cap of the smoothing (>= 0).

    Returns
    -------
    Mesh
        The mesh; its area equals that of the inscribed n_b-gon.

    Raises
    ------
    ConfigError
        For a bad parameter, for a triangle count outside the range reachable with good quality
        for this ``n_boundary`` (the message gives that range), or if the smoothed mesh has an
        angle below ``quality_floor``.

    Notes
    -----
    The element size grows linearly from the boundary segment length ``h_b`` at the circle to
    ``g h_b`` at the centre, with ``g`` fixed by the requested count (``g`` = 3 for the default
    count; the measured ratio of the mean size of the elements around the centre node to that of
    the boundary elements is 2.5-2.8 for n_b = 64-512, because the smoothing normalises the
    sizes). Accepted counts
    correspond to ``0.5 <= g <= 1 + 0.5 R / h_b`` (a size gradient of at most 0.5).
    """
    r = check_range("radius", radius, low=0.0)
    nb = check_int("n_boundary", n_boundary, low=8, high=1024)
    nt = (
        default_triangles(nb)
        if n_triangles is None
        else check_int("n_triangles", n_triangles, low=nb - 2)
    )
    c = _point("center", center)
    floor = check_range("quality_floor", quality_floor, low=0.0, high=60.0, low_inclusive=True)
    iters = check_int("max_iter", max_iter, low=0)

    lo, hi = _triangle_range(nb)
    if not lo <= nt <= hi:
        raise ConfigError(
            f"invalid value for `n_triangles`: {n_triangles!r} is unreachable with good quality "
            f"for n_boundary = {nb} (allowed: {lo} <= n_triangles <= {hi}; default "
            f"{default_triangles(nb)})"
        )
    n_interior = (nt - nb + 3) // 2
    grading = _grading_for(nb, 2 * n_interior + nb - 2)

    k = np.arange(nb)
    theta = 2.0 * np.pi * k / nb
    boundary_unit = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    p = np.concatenate([boundary_unit, _ring_points(nb, n_interior, grading)])
    p = _smooth(p, nb, grading, iters)

    from scipy.spatial import Delaunay

    rad = np.hypot(p[nb:, 0], p[nb:, 1])
    if rad.max() >= math.cos(math.pi / nb):  # cannot happen: the smoothing clamps the radius
        raise RuntimeError("disk_mesh: an interior node left the boundary polygon")
    t = np.asarray(Delaunay(p).simplices, dtype=np.int64)
    a = _signed_areas(p, t)
    t[a < 0] = t[a < 0][:, [0, 2, 1]]
    a = np.abs(a)
    hb = 2.0 * math.sin(math.pi / nb)
    t = t[a > 1e-10 * hb * hb]  # drop zero-area slivers (none expected)
    t = _canonical_triangles(t)

    nodes = np.empty_like(p)
    nodes[:nb, 0] = c[0] + r * np.cos(theta)
    nodes[:nb, 1] = c[1] + r * np.sin(theta)
    nodes[nb:] = c + r * p[nb:]
    mesh = Mesh(nodes, t, k)
    worst = mesh.min_angle()
    if worst < floor:
        raise ConfigError(
            f"invalid value for `n_triangles`: {n_triangles!r} is unreachable with good quality "
            f"for n_boundary = {nb}: the smallest angle is {worst:.1f} deg (allowed: meshes "
            f"with all angles >= quality_floor = {floor:g} deg; try n_triangles near "
            f"{default_triangles(nb)})"
        )
    return mesh


# --------------------------------------------------------------------------------------------
# Rectangles
# --------------------------------------------------------------------------------------------


def square_mesh(
    width: float = 1.0,
    height: float = 1.0,
    nx: int = 4,
    ny: int = 4,
    pattern: str = "crossed",
    seed: int = 0,
    *,
    origin: ArrayLike = (0.0, 0.0),
    jitter: float = 0.2,
) -> Mesh:
    """Structured (or perturbed) T3 mesh of the rectangle ``origin + [0, width] x [0, height]``.

    Parameters
    ----------
    width, height : float
        Side lengths (> 0).
    nx, ny : int
        Number of cells along x and y (>= 1).
    pattern : {"crossed", "alternating", "right", "irregular"}
        ``"crossed"``: each cell split into 4 triangles by its centre node
        ((nx+1)(ny+1) + nx ny nodes, 4 nx ny triangles). ``"alternating"``: one diagonal per
        cell, its direction alternating like a checkerboard (2 nx ny triangles). ``"right"``:
        all diagonals from bottom-left to top-right. ``"irregular"``: the ``"alternating"`` mesh
        with every interior grid node moved by a deterministic pseudo-random offset of at most
        ``jitter * min(dx, dy)`` per coordinate, drawn from ``numpy.random.default_rng(seed)``.
    seed : int
        Seed of the ``"irregular"`` perturbation (>= 0); ignored by the other patterns.
    origin : array_like, shape (2,)
        Lower-left corner.
    jitter : float
        Perturbation amplitude of ``"irregular"`` as a fraction of ``min(dx, dy)``
        (0 <= jitter < 0.25, which keeps every triangle counter-clockwise).

    Returns
    -------
    Mesh
        Grid node ``(i, j)`` has id ``j (nx + 1) + i`` (node 0 is the lower-left corner); the
        boundary runs counter-clockwise from node 0.
    """
    w = check_range("width", width, low=0.0)
    h = check_range("height", height, low=0.0)
    nx = check_int("nx", nx, low=1)
    ny = check_int("ny", ny, low=1)
    if not isinstance(pattern, str) or pattern not in _PATTERNS:
        raise ConfigError(
            f"invalid value for `pattern`: {pattern!r} (allowed: one of "
            f"{', '.join(repr(s) for s in _PATTERNS)})"
        )
    sd = check_int("seed", seed, low=0)
    o = _point("origin", origin)
    jit = check_range("jitter", jitter, low=0.0, high=0.25, low_inclusive=True)

    xs = np.linspace(0.0, w, nx + 1)
    ys = np.linspace(0.0, h, ny + 1)
    gx, gy = np.meshgrid(xs, ys)
    nodes = np.stack([gx.ravel(), gy.ravel()], axis=1)
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny))
    ii, jj = ii.ravel(), jj.ravel()
    n00 = jj * (nx + 1) + ii
    n10, n01, n11 = n00 + 1, n00 + nx + 1, n00 + nx + 2

    if pattern == "crossed":
        cen = nodes[n00] + 0.5 * np.array([w / nx, h / ny])
        nc = (nx + 1) * (ny + 1) + np.arange(nx * ny)
        nodes = np.concatenate([nodes, cen])
        tri = np.concatenate(
            [
                np.stack([n00, n10, nc], axis=1),
                np.stack([n10, n11, nc], axis=1),
                np.stack([n11, n01, nc], axis=1),
                np.stack([n01, n00, nc], axis=1),
            ]
        )
    else:
        if pattern == "right":
            flip = np.zeros(nx * ny, dtype=bool)
        else:
            flip = (ii + jj) % 2 == 1
        a = np.where(
            flip[:, None], np.stack([n00, n10, n01], axis=1), np.stack([n00, n10, n11], axis=1)
        )
        b = np.where(
            flip[:, None], np.stack([n10, n11, n01], axis=1), np.stack([n00, n11, n01], axis=1)
        )
        tri = np.concatenate([a, b])
        if pattern == "irregular" and nx > 1 and ny > 1:
            rng = np.random.default_rng(sd)
            amp = jit * min(w / nx, h / ny)
            gi, gj = np.meshgrid(np.arange(1, nx), np.arange(1, ny))
            inner = (gj * (nx + 1) + gi).ravel()
            nodes[inner] += rng.uniform(-amp, amp, size=(len(inner), 2))

    bottom = np.arange(nx + 1)
    right = np.arange(1, ny + 1) * (nx + 1) + nx
    top = ny * (nx + 1) + np.arange(nx - 1, -1, -1)
    left = np.arange(ny - 1, 0, -1) * (nx + 1)
    boundary = np.concatenate([bottom, right, top, left])
    return Mesh(o + nodes, tri, boundary)
