"""Tests of grancd.mesh: the Mesh container, disk_mesh (docs/method.md#elements) and square_mesh."""

from __future__ import annotations

import itertools
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from grancd.errors import ConfigError
from grancd.mesh import Mesh, default_triangles, disk_mesh, square_mesh

R = 0.01
BOUNDARY_COUNTS = (16, 32, 64, 128, 256)


@cache
def _disk_cached(n_boundary: int, n_triangles: int | None, center: tuple[float, float]) -> Mesh:
    return disk_mesh(R, n_boundary, n_triangles, center)


def _disk(n_boundary: int, n_triangles: int | None = None, center: tuple = (0.0, 0.0)) -> Mesh:
    """disk_mesh(R, ...), built once per argument set (the meshes are immutable)."""
    return _disk_cached(n_boundary, n_triangles, (float(center[0]), float(center[1])))


def _radial_size_profile(mesh: Mesh, radius: float) -> tuple[NDArray, NDArray]:
    r = np.hypot(*mesh.nodes[mesh.triangles].mean(axis=1).T) / radius
    return r, mesh.element_sizes()


def _grading(mesh: Mesh) -> float:
    """Mean size of the elements around the node nearest the centre over the mean size of the
    elements with a boundary edge."""
    centre = mesh.nodes.mean(axis=0)
    k = int(np.argmin(np.hypot(*(mesh.nodes - centre).T)))
    around = np.any(mesh.triangles == k, axis=1)
    on_boundary = np.isin(mesh.triangles, mesh.boundary).sum(axis=1) == 2
    s = mesh.element_sizes()
    return float(s[around].mean() / s[on_boundary].mean())


# --------------------------------------------------------------------------------------------
# disk_mesh: counts and quality
# --------------------------------------------------------------------------------------------


def test_default_triangles_values() -> None:
    # 400 for the production mesh (docs/method.md#elements), ~0.0977 n_b^2 beyond.
    assert default_triangles(64) == 400
    expected = {8: 12, 16: 42, 32: 136, 64: 400, 128: 1600, 256: 6400, 512: 25600}
    for nb, nt in expected.items():
        assert default_triangles(nb) == nt
        assert (nt - nb) % 2 == 0  # reachable exactly
    counts = [default_triangles(nb) for nb in range(8, 300, 7)]
    assert all(a < b for a, b in itertools.pairwise(counts))


@pytest.mark.parametrize("n_boundary", BOUNDARY_COUNTS)
def test_disk_default_count_and_quality(n_boundary: int) -> None:
    m = _disk(n_boundary)
    nt = default_triangles(n_boundary)
    assert m.n_triangles == nt  # exact (n_T - n_b even)
    assert m.n_boundary == n_boundary
    n_interior = m.n_nodes - n_boundary
    assert m.n_triangles == 2 * n_interior + n_boundary - 2  # Euler, polygon triangulation
    assert m.min_angle() >= 28.0
    assert m.max_angle() <= 110.0
    assert np.all(m.areas() > 0.0)
    angles = m.angles()
    np.testing.assert_allclose(angles.sum(axis=1), 180.0, atol=1e-9)


def test_disk_production_mesh() -> None:
    m = _disk(64, 400)
    assert abs(m.n_triangles - 400) <= 12  # aim +-3 %; it is exact
    assert m.n_triangles == 400
    assert m.n_nodes == 233  # 64 boundary + 169 interior (docs/method.md#elements)
    assert m.min_angle() >= 28.0
    q = m.quality()
    assert q["n_triangles"] == 400 and q["n_boundary"] == 64 and q["n_interior"] == 169
    assert q["min_angle"] == pytest.approx(m.min_angle())
    assert q["max_angle"] == pytest.approx(m.max_angle())
    assert 0.0 < q["min_edge"] <= q["min_boundary_edge"] <= q["max_boundary_edge"] <= q["max_edge"]
    assert q["n_edges"] == len(m.edges()) == m.n_nodes + m.n_triangles - 1  # Euler V - E + F = 1
    assert 2.0 <= _grading(m) <= 4.0


@pytest.mark.parametrize(
    ("n_boundary", "n_triangles"),
    [(8, 12), (16, 60), (32, 200), (64, 300), (64, 700), (128, 1000), (256, 4000)],
)
def test_disk_requested_counts(n_boundary: int, n_triangles: int) -> None:
    m = disk_mesh(R, n_boundary, n_triangles)
    assert m.n_triangles == n_triangles  # all even differences: exact
    assert m.min_angle() >= 25.0
    assert np.all(m.areas() > 0.0)


def test_disk_odd_request_rounds_up_by_one() -> None:
    m = disk_mesh(R, 64, 401)
    assert m.n_triangles == 402
    assert m.min_angle() >= 25.0


@pytest.mark.parametrize("n_boundary", BOUNDARY_COUNTS)
def test_disk_grading(n_boundary: int) -> None:
    m = _disk(n_boundary)
    r, s = _radial_size_profile(m, R)
    hb = 2 * R * math.sin(math.pi / n_boundary)
    on_boundary = np.isin(m.triangles, m.boundary).sum(axis=1) == 2
    # boundary elements have the boundary segment size (within 10 %)
    assert s[on_boundary].mean() == pytest.approx(hb, rel=0.10)
    if n_boundary >= 64:  # 3x nominal grading (2.5-2.7 measured)
        assert 2.0 <= _grading(m) <= 4.0
        bins = [s[(r >= lo) & (r < lo + 0.25)].mean() for lo in (0.0, 0.25, 0.5, 0.75)]
        assert all(a > b for a, b in itertools.pairwise(bins))  # coarser inwards
    else:  # coarse boundaries: reduced grading, still >= 1
        assert 1.0 <= _grading(m) <= 2.5


# --------------------------------------------------------------------------------------------
# disk_mesh: geometry of the boundary
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("n_boundary", "center"),
    [(nb, (0.0, 0.0)) for nb in BOUNDARY_COUNTS] + [(16, (0.3, -0.2)), (64, (0.3, -0.2))],
)
def test_disk_boundary_on_circle_and_ccw(n_boundary: int, center: tuple) -> None:
    m = _disk(n_boundary, None, center)
    k = np.arange(n_boundary)
    assert np.array_equal(m.boundary, k)
    th = 2 * np.pi * k / n_boundary
    expected = np.stack([center[0] + R * np.cos(th), center[1] + R * np.sin(th)], axis=1)
    assert np.max(np.abs(m.nodes[:n_boundary] - expected)) <= 1e-14 * R
    d = m.nodes[m.boundary] - np.asarray(center)
    assert np.max(np.abs(np.hypot(d[:, 0], d[:, 1]) - R)) <= 1e-14 * R
    # counter-clockwise: positive shoelace area, outward normals
    x, y = d[:, 0], d[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
    mid = 0.5 * (d + np.roll(d, -1, axis=0))
    assert np.all(
        np.sum(m.boundary_normals() * mid, axis=1) > 0.99 * R * math.cos(math.pi / n_boundary)
    )
    # uniform segment lengths 2 R sin(pi / n_b)
    np.testing.assert_allclose(
        m.boundary_lengths(), 2 * R * math.sin(math.pi / n_boundary), rtol=1e-12
    )
    # interior nodes strictly inside the polygon
    di = m.nodes[n_boundary:] - np.asarray(center)
    assert np.hypot(di[:, 0], di[:, 1]).max() < R * math.cos(math.pi / n_boundary)


@pytest.mark.parametrize("n_boundary", BOUNDARY_COUNTS)
def test_disk_area_is_inscribed_polygon(n_boundary: int) -> None:
    m = _disk(n_boundary)
    polygon = 0.5 * n_boundary * R * R * math.sin(2 * math.pi / n_boundary)
    assert abs(m.area() - polygon) <= 1e-12 * polygon


def test_disk_deterministic() -> None:
    a = disk_mesh(R, 64, 400)
    b = disk_mesh(R, 64, 400)
    assert np.array_equal(a.nodes, b.nodes)
    assert np.array_equal(a.triangles, b.triangles)
    assert np.array_equal(a.boundary, b.boundary)


def test_disk_arrays_layout() -> None:
    m = _disk(32)
    assert m.nodes.dtype == np.float64 and m.nodes.flags.c_contiguous
    assert m.nodes.shape == (m.n_nodes, 2)
    assert m.triangles.dtype == np.int64 and m.triangles.shape == (m.n_triangles, 3)
    assert m.boundary.dtype == np.int64
    with pytest.raises(ValueError):
        m.nodes[0, 0] = 1.0  # read-only
    # the boundary derived from the connectivity is the stored one
    assert np.array_equal(Mesh(m.nodes, m.triangles).boundary, m.boundary)


# --------------------------------------------------------------------------------------------
# disk_mesh: bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "needles"),
    [
        ({"radius": 0.0}, ("`radius`", "0.0", "0 < radius")),
        ({"radius": -0.01}, ("`radius`", "-0.01")),
        ({"radius": float("nan")}, ("`radius`", "nan")),
        ({"radius": float("inf")}, ("`radius`", "inf")),
        ({"radius": "big"}, ("`radius`", "'big'")),
        ({"n_boundary": 2}, ("`n_boundary`", ": 2 ", "integer n_boundary >= 8")),
        ({"n_boundary": 7}, ("`n_boundary`", ": 7 ")),
        ({"n_boundary": 16.0}, ("`n_boundary`", "16.0")),
        ({"n_boundary": "64"}, ("`n_boundary`", "'64'")),
        ({"n_boundary": True}, ("`n_boundary`", "True")),
        ({"n_boundary": 16, "n_triangles": 13}, ("`n_triangles`", ": 13 ", "n_triangles >= 14")),
        ({"n_boundary": 16, "n_triangles": 60.0}, ("`n_triangles`", "60.0")),
        ({"n_boundary": 64, "n_triangles": 100}, ("`n_triangles`", "100", "unreachable", "<=")),
        ({"n_boundary": 64, "n_triangles": 5000}, ("`n_triangles`", "5000", "unreachable")),
        ({"center": (float("nan"), 0.0)}, ("`center`", "nan")),
        ({"center": (1.0, 2.0, 3.0)}, ("`center`", "(1.0, 2.0, 3.0)")),
        ({"quality_floor": 70.0}, ("`quality_floor`", "70.0")),
    ],
)
def test_disk_bad_input(kwargs: dict, needles: tuple) -> None:
    with pytest.raises(ConfigError) as info:
        disk_mesh(**kwargs)
    msg = str(info.value)
    for needle in needles:
        assert needle in msg, msg


def test_disk_quality_floor_not_met() -> None:
    with pytest.raises(ConfigError) as info:
        disk_mesh(R, 16, 42, quality_floor=55.0)
    msg = str(info.value)
    assert "`n_triangles`" in msg and "42" in msg and "smallest angle" in msg


def test_default_triangles_bad_input() -> None:
    with pytest.raises(ConfigError, match="n_boundary"):
        default_triangles(4)


# --------------------------------------------------------------------------------------------
# Mesh: transformations
# --------------------------------------------------------------------------------------------


def test_scaled() -> None:
    m = _disk(64)
    big = m.scaled(2.5)
    np.testing.assert_allclose(big.area(), 2.5**2 * m.area(), rtol=1e-12)
    assert big.min_angle() == pytest.approx(m.min_angle(), abs=1e-9)
    assert big.triangles is m.triangles and big.boundary is m.boundary
    assert np.max(np.abs(big.nodes - 2.5 * m.nodes)) <= 1e-15
    r2 = m.scaled(radius=0.024)
    assert r2.radius() == pytest.approx(0.024, rel=1e-14)
    d = np.hypot(*r2.nodes[r2.boundary].T)
    assert np.max(np.abs(d - 0.024)) <= 1e-14 * 0.024
    # about a point other than the centroid
    moved = m.scaled(2.0, about=(R, 0.0))
    np.testing.assert_allclose(moved.nodes[0], (R, 0.0), atol=1e-18)  # node 0 is at (R, 0)
    assert m.nodes[0, 0] == R  # original untouched


@pytest.mark.parametrize(
    ("kwargs", "needles"),
    [
        ({"factor": 0.0}, ("`factor`", "0.0")),
        ({"factor": -2.0}, ("`factor`", "-2.0")),
        ({"factor": float("nan")}, ("`factor`", "nan")),
        ({"radius": -1.0}, ("`radius`", "-1.0")),
        ({}, ("`factor`/`radius`", "None")),
        ({"factor": 2.0, "radius": 1.0}, ("`factor`/`radius`", "2.0")),
    ],
)
def test_scaled_bad_input(kwargs: dict, needles: tuple) -> None:
    with pytest.raises(ConfigError) as info:
        _disk(16).scaled(**kwargs)
    for needle in needles:
        assert needle in str(info.value)


def test_rotated() -> None:
    m = _disk(64)
    angle = math.pi / 3
    rot = m.rotated(angle)
    np.testing.assert_allclose(rot.areas(), m.areas(), rtol=1e-12)
    np.testing.assert_allclose(rot.angles(), m.angles(), atol=1e-9)
    th = np.arctan2(rot.nodes[:64, 1], rot.nodes[:64, 0])
    expected = np.angle(np.exp(1j * (2 * np.pi * np.arange(64) / 64 + angle)))
    np.testing.assert_allclose(th, expected, atol=1e-13)
    assert np.max(np.abs(np.hypot(*rot.nodes[rot.boundary].T) - R)) <= 1e-14 * R
    full = m.rotated(2 * math.pi)
    assert np.max(np.abs(full.nodes - m.nodes)) <= 1e-15
    about = m.rotated(math.pi, about=(R, 0.0))
    np.testing.assert_allclose(about.nodes[0], (R, 0.0), atol=1e-18)
    np.testing.assert_allclose(about.centroid(), (2 * R, 0.0), atol=1e-17)
    with pytest.raises(ConfigError, match=r"`angle`.*nan"):
        m.rotated(float("nan"))


def test_translated() -> None:
    m = _disk(32)
    t = m.translated((0.1, -0.05))
    assert np.array_equal(t.nodes, m.nodes + np.array([0.1, -0.05]))
    np.testing.assert_allclose(t.centroid(), (0.1, -0.05), atol=1e-15)
    with pytest.raises(ConfigError, match=r"`offset`.*\[1.0, 2.0, 3.0\]"):
        m.translated([1.0, 2.0, 3.0])


# --------------------------------------------------------------------------------------------
# Mesh: input / output
# --------------------------------------------------------------------------------------------


def test_vtu_round_trip(tmp_path: Path) -> None:
    meshio = pytest.importorskip("meshio")
    m = _disk(32).rotated(0.3).translated((0.2, 0.1))
    path = tmp_path / "disk.vtu"
    u = m.nodes - m.centroid()
    m.write(
        path,
        point_data={"r": np.hypot(u[:, 0], u[:, 1]), "u": u},
        cell_data={"area": m.areas(), "id": np.arange(m.n_triangles)},
    )
    back = Mesh.read(path)
    assert np.array_equal(back.nodes, m.nodes)  # binary float64: exact
    assert np.array_equal(back.triangles, m.triangles)
    assert np.array_equal(back.boundary, m.boundary)
    raw = meshio.read(path)
    assert raw.point_data["u"].shape == (m.n_nodes, 3)  # 2-vectors padded to 3D
    np.testing.assert_array_equal(raw.point_data["u"][:, :2], u)
    np.testing.assert_array_equal(raw.cell_data["area"][0], m.areas())
    np.testing.assert_array_equal(raw.cell_data["id"][0], np.arange(m.n_triangles))


def test_read_foreign_file_derives_boundary(tmp_path: Path) -> None:
    meshio = pytest.importorskip("meshio")
    sq = square_mesh(2.0, 1.0, 3, 2, "alternating")
    path = tmp_path / "plain.vtu"
    cw = sq.triangles[:, [0, 2, 1]]  # clockwise on disk: read() re-orients
    meshio.write(path, meshio.Mesh(np.c_[sq.nodes, np.zeros(sq.n_nodes)], [("triangle", cw)]))
    back = Mesh.read(path)
    assert np.all(back.areas() > 0)
    assert np.array_equal(back.boundary, sq.boundary)


def test_write_bad_fields(tmp_path: Path) -> None:
    m = _disk(16)
    with pytest.raises(ConfigError, match=r"`point_data`\['s'\].*\(3,\)"):
        m.write(tmp_path / "x.vtu", point_data={"s": np.zeros(3)})
    with pytest.raises(ConfigError, match=r"`cell_data`\['c'\]"):
        m.write(tmp_path / "x.vtu", cell_data={"c": np.zeros(m.n_nodes)})


# --------------------------------------------------------------------------------------------
# Mesh: validation
# --------------------------------------------------------------------------------------------

_SQ_NODES = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
_SQ_TRI = np.array([[0, 1, 2], [0, 2, 3]])


def test_mesh_valid_square_and_copies_input() -> None:
    nodes = _SQ_NODES.copy()
    m = Mesh(nodes, _SQ_TRI)
    nodes[0, 0] = 5.0
    assert m.nodes[0, 0] == 0.0
    assert np.array_equal(m.boundary, [0, 1, 2, 3])
    assert m.area() == pytest.approx(1.0, rel=1e-15)
    assert m.min_angle() == pytest.approx(45.0, abs=1e-12)
    assert m.max_angle() == pytest.approx(90.0, abs=1e-12)
    assert repr(m) == "Mesh(n_nodes=4, n_triangles=2, n_boundary=4)"


@pytest.mark.parametrize(
    ("nodes", "triangles", "boundary", "needles"),
    [
        (np.zeros((4, 3)), _SQ_TRI, None, ("`nodes`", "(4, 3)", "(n, 2)")),
        (np.zeros(8), _SQ_TRI, None, ("`nodes`", "(8,)")),
        (
            np.array([[0, 0], [1, 0], [1, np.nan], [0, 1]]),
            _SQ_TRI,
            None,
            ("`nodes`", "node 2", "nan"),
        ),
        (_SQ_NODES, np.array([[0, 1, 2, 3]]), None, ("`triangles`", "(1, 4)", "(m, 3)")),
        (_SQ_NODES, _SQ_TRI.astype(float), None, ("`triangles`", "float64")),
        (
            _SQ_NODES,
            np.array([[0, 1, 4], [0, 2, 3]]),
            None,
            ("`triangles`", "node id 4", "< n_nodes = 4"),
        ),
        (_SQ_NODES, np.array([[0, 1, 2], [-1, 2, 3]]), None, ("`triangles`", "node id -1")),
        (
            _SQ_NODES,
            np.array([[0, 2, 1], [0, 2, 3]]),
            None,
            ("`triangles`", "triangle 0", "[0, 2, 1]", "clockwise", "-0.5"),
        ),
        (
            _SQ_NODES,
            np.array([[0, 1, 1], [0, 2, 3]]),
            None,
            ("`triangles`", "[0, 1, 1]", "degenerate"),
        ),
        (np.vstack([_SQ_NODES, [[2.0, 2.0]]]), _SQ_TRI, None, ("`nodes`", "node 4", "no triangle")),
        (_SQ_NODES, _SQ_TRI, [0, 3, 2, 1], ("`boundary`", "clockwise")),
        (_SQ_NODES, _SQ_TRI, [0, 1, 2], ("`boundary`", "3 node ids", "4 boundary edges")),
        (_SQ_NODES, _SQ_TRI, [0, 1, 1, 3], ("`boundary`", "repeated")),
        (_SQ_NODES, _SQ_TRI, [0, 1, 2, 7], ("`boundary`", "node id 7")),
    ],
)
def test_mesh_bad_input(
    nodes: np.ndarray, triangles: np.ndarray, boundary: list | None, needles: tuple
) -> None:
    with pytest.raises(ConfigError) as info:
        Mesh(nodes, triangles, boundary)
    msg = str(info.value)
    for needle in needles:
        assert needle in msg, msg


def test_mesh_two_boundary_loops_rejected() -> None:
    nodes = np.vstack([_SQ_NODES, _SQ_NODES + 3.0])
    tri = np.vstack([_SQ_TRI, _SQ_TRI + 4])
    with pytest.raises(ConfigError, match="single closed boundary loop"):
        Mesh(nodes, tri)


# --------------------------------------------------------------------------------------------
# square_mesh
# --------------------------------------------------------------------------------------------


_ATAN_HALF = math.degrees(math.atan(0.5))  # smallest angle of all patterns on 1:2 cells


@pytest.mark.parametrize(
    ("pattern", "n_nodes", "n_triangles", "min_angle"),
    [
        ("crossed", 12 + 6, 24, _ATAN_HALF),
        ("alternating", 12, 12, _ATAN_HALF),
        ("right", 12, 12, _ATAN_HALF),
        ("irregular", 12, 12, None),
    ],
)
def test_square_mesh_patterns(
    pattern: str, n_nodes: int, n_triangles: int, min_angle: float | None
) -> None:
    nx, ny = 3, 2
    m = square_mesh(0.3, 0.4, nx, ny, pattern, seed=3)  # dx = 0.1, dy = 0.2
    assert (m.n_nodes, m.n_triangles) == (n_nodes, n_triangles)
    assert m.area() == pytest.approx(0.3 * 0.4, rel=1e-13)
    assert np.all(m.areas() > 0)
    assert m.boundary[0] == 0 and m.n_boundary == 2 * (nx + ny)
    assert m.boundary_lengths().sum() == pytest.approx(2 * (0.3 + 0.4), rel=1e-13)
    assert np.array_equal(Mesh(m.nodes, m.triangles).boundary, m.boundary)
    normals = m.boundary_normals()
    np.testing.assert_allclose(normals[0], (0.0, -1.0), atol=1e-15)  # bottom edge: outward -y
    np.testing.assert_allclose(normals[nx], (1.0, 0.0), atol=1e-15)  # right edge: outward +x
    if min_angle is not None:
        assert m.min_angle() == pytest.approx(min_angle, abs=1e-9)
        assert m.max_angle() == pytest.approx(
            90.0 if pattern != "crossed" else 126.8698976, abs=1e-6
        )


def test_square_mesh_irregular_deterministic_and_bounded() -> None:
    a = square_mesh(1.0, 1.0, 6, 5, "irregular", seed=7)
    b = square_mesh(1.0, 1.0, 6, 5, "irregular", seed=7)
    c = square_mesh(1.0, 1.0, 6, 5, "irregular", seed=8)
    ref = square_mesh(1.0, 1.0, 6, 5, "alternating")
    assert np.array_equal(a.nodes, b.nodes)
    assert not np.array_equal(a.nodes, c.nodes)
    assert np.array_equal(a.triangles, ref.triangles)
    assert np.array_equal(a.nodes[a.boundary], ref.nodes[ref.boundary])  # boundary not moved
    d = np.abs(a.nodes - ref.nodes)
    assert 0 < d.max() <= 0.2 * (1.0 / 6) + 1e-15
    for seed in range(20):  # worst-case jitter keeps every triangle ccw
        m = square_mesh(1.0, 0.5, 5, 4, "irregular", seed=seed, jitter=0.245, origin=(-1.0, 2.0))
        assert np.all(m.areas() > 0) and m.area() == pytest.approx(0.5, rel=1e-12)
        assert np.array_equal(m.nodes[0], (-1.0, 2.0))


@pytest.mark.parametrize(
    ("kwargs", "needles"),
    [
        ({"width": 0.0}, ("`width`", "0.0")),
        ({"height": float("nan")}, ("`height`", "nan")),
        ({"nx": 0}, ("`nx`", ": 0 ")),
        ({"ny": 2.5}, ("`ny`", "2.5")),
        ({"pattern": "diagonal"}, ("`pattern`", "'diagonal'", "'crossed'")),
        ({"seed": -1}, ("`seed`", "-1")),
        ({"jitter": 0.25}, ("`jitter`", "0.25")),
        ({"origin": (0.0,)}, ("`origin`", "(0.0,)")),
    ],
)
def test_square_mesh_bad_input(kwargs: dict, needles: tuple) -> None:
    with pytest.raises(ConfigError) as info:
        square_mesh(**kwargs)
    for needle in needles:
        assert needle in str(info.value)
