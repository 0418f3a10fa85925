"""Initial packings (grancd.packing): exact Φ0 (of the disks, or of their meshes, which every
preset starts from), no overlaps, the by-area-uniform size distribution, determinism, the jamming
error for small boxes, packings from other codes (touching to printed precision, cleaned) and
input errors."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy import stats

from grancd.config import PRESETS, Config
from grancd.errors import ConfigError
from grancd.mesh import disk_mesh
from grancd.observe import measure
from grancd.packing import (
    MAX_OVERLAP_TOL,
    PAPER_ASPECT,
    PAPER_BOX,
    Packing,
    mesh_area_factor,
    sample_diameters,
    size_distribution_cdf,
)


def brute_force_min_gap(p: Packing) -> float:
    """Minimum gap over all pairs and all walls from the full distance matrix."""
    c, r = p.centers, p.radii
    d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=-1) - r[:, None] - r[None, :]
    d[np.diag_indices(p.n)] = np.inf
    w, h = p.box
    walls = np.concatenate([c[:, 0] - r, w - c[:, 0] - r, c[:, 1] - r, h - c[:, 1] - r])
    return float(min(d.min(), walls.min()))


def check_valid(p: Packing) -> None:
    """No overlaps, every disk inside the box, gaps of at least ~1e-4 r (docs/method.md#packing)."""
    gap = p.min_gap()
    assert gap == pytest.approx(brute_force_min_gap(p), rel=1e-9, abs=1e-15)
    # relaxed with radii × (1 + 1e-4) to overlaps < 1e-6 d_min: gaps >= 1e-4 r − 2e-6 r_min
    assert gap > 0.9e-4 * p.radii.min()
    assert p.overlaps().shape == (0, 2)
    assert p.outside().size == 0
    w, h = p.box
    assert np.all(p.centers[:, 0] - p.radii >= 0) and np.all(p.centers[:, 0] + p.radii <= w)
    assert np.all(p.centers[:, 1] - p.radii >= 0) and np.all(p.centers[:, 1] + p.radii <= h)


@pytest.mark.parametrize(
    ("n", "phi0", "box"),
    [
        (400, 0.81, PAPER_BOX),  # the paper preset
        (30, 0.75, PAPER_BOX),
        (100, 0.6, (1.0, 2.0)),
        (50, 0.78, (0.3, 0.3)),
    ],
)
def test_generate_with_box_hits_phi0_exactly(n: int, phi0: float, box: tuple[float, float]) -> None:
    p = Packing.generate(n=n, phi0=phi0, size_ratio=1.5, box=box, seed=1)
    assert p.n == n and p.box == box and p.seed == 1
    assert p.phi == pytest.approx(phi0, rel=1e-12)
    area = math.pi * np.sum(p.to_array()[:, 2] ** 2)
    assert area / (box[0] * box[1]) == pytest.approx(phi0, rel=1e-12)
    assert p.d_min is not None and p.d_max is not None
    assert p.d_max / p.d_min == pytest.approx(1.5, rel=1e-14)
    assert np.all(p.diameters >= p.d_min * (1 - 1e-14))
    assert np.all(p.diameters <= p.d_max * (1 + 1e-14))
    check_valid(p)


def test_paper_preset_d_min() -> None:
    """d_min ≈ sqrt(4 Φ0 W L / (1.5 π N)) = 0.0192 m (the mean-field value; the sampled areas make
    Φ0 exact, so the realised d_min differs by a few per cent at most)."""
    p = Packing.generate(n=400, phi0=0.81, box=PAPER_BOX, seed=2)
    expected = math.sqrt(4 * 0.81 * 0.42 * 0.51 / (1.5 * math.pi * 400))
    assert expected == pytest.approx(0.0192, abs=5e-5)
    assert p.d_min == pytest.approx(expected, rel=0.03)


def test_generate_from_diameters_derives_box() -> None:
    p = Packing.generate(n=60, phi0=0.7, d_min=0.01, d_max=0.015, aspect=1.25, seed=4)
    w, h = p.box
    assert w / h == pytest.approx(1.25, rel=1e-12)
    assert p.phi == pytest.approx(0.7, rel=1e-12)
    assert p.d_min == 0.01 and p.d_max == 0.015
    assert p.diameters.min() >= 0.01 and p.diameters.max() <= 0.015
    check_valid(p)
    # default aspect is the paper's, d_max from size_ratio
    q = Packing.generate(n=40, phi0=0.7, d_min=0.02, size_ratio=2.0, seed=4)
    assert q.box[0] / q.box[1] == pytest.approx(PAPER_ASPECT, rel=1e-12)
    assert q.d_max == pytest.approx(0.04, rel=1e-15)
    assert q.phi == pytest.approx(0.7, rel=1e-12)


def test_size_distribution_is_uniform_by_area() -> None:
    d_min, d_max = 0.01, 0.015
    d = 2 * Packing.radii_from_distribution(2000, d_min, d_max, seed=7)
    assert d.min() >= d_min and d.max() <= d_max
    assert 1.45 < d.max() / d.min() <= 1.5  # 2000 samples reach close to both bounds

    def cdf(x: np.ndarray) -> np.ndarray:
        return size_distribution_cdf(x, d_min, d_max)

    assert stats.kstest(d, cdf).pvalue > 0.01
    # the same test rejects diameters uniform in d (KS distance ≈ 0.1 ≫ 1.63/sqrt(2000))
    wrong = np.random.default_rng(7).uniform(d_min, d_max, 2000)
    assert stats.kstest(wrong, cdf).pvalue < 0.01
    # uniform by area: the area fraction carried by d < d_mid is (d_mid − d_min)/(d_max − d_min)
    d_mid = 0.0125
    assert np.sum(d[d < d_mid] ** 2) / np.sum(d**2) == pytest.approx(0.5, abs=0.03)


def test_size_distribution_cdf_values() -> None:
    # F(d) = (1/d_min − 1/d) / (1/d_min − 1/d_max); on [1, 1.5]: F = 3 (1 − 1/d)
    np.testing.assert_allclose(
        size_distribution_cdf([0.5, 1.0, 1.2, 1.5, 2.0], 1.0, 1.5), [0, 0, 0.5, 1, 1], atol=1e-15
    )
    np.testing.assert_allclose(sample_diameters(5, 2.0, 2.0, 0), 2.0)


def test_generated_sizes_follow_the_distribution() -> None:
    p = Packing.generate(n=400, phi0=0.81, box=PAPER_BOX, seed=3)
    assert p.d_min is not None and p.d_max is not None
    d_min, d_max = p.d_min, p.d_max
    res = stats.kstest(p.diameters, lambda x: size_distribution_cdf(x, d_min, d_max))
    assert res.pvalue > 0.01


def test_same_seed_same_packing_different_seed_different() -> None:
    a = Packing.generate(n=30, phi0=0.75, box=PAPER_BOX, seed=11)
    b = Packing.generate(n=30, phi0=0.75, box=PAPER_BOX, seed=11)
    c = Packing.generate(n=30, phi0=0.75, box=PAPER_BOX, seed=12)
    np.testing.assert_array_equal(a.to_array(), b.to_array())
    assert a == b
    assert not np.array_equal(a.to_array(), c.to_array())
    assert a != c


def test_small_box_fast() -> None:
    t0 = time.perf_counter()
    Packing.generate(n=30, phi0=0.75, box=PAPER_BOX, seed=5)
    assert time.perf_counter() - t0 < 1.0


def test_unreachable_phi0_raises_with_best_reached() -> None:
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        Packing.generate(n=25, phi0=0.86, box=PAPER_BOX, seed=1)
    assert time.perf_counter() - t0 < 10.0
    msg = str(info.value)
    best = info.value.best_phi  # type: ignore[attr-defined]
    assert 0.6 < best < 0.84  # 25 disks in the paper's box jam well below 0.84
    assert "phi0" in msg and "0.86" in msg and f"{best:.4f}" in msg
    assert "small boxes jam early" in msg and "0.75" in msg
    # the best reached fraction is reachable
    ok = Packing.generate(n=25, phi0=best - 0.005, box=PAPER_BOX, seed=1)
    check_valid(ok)


def test_disk_larger_than_box_raises() -> None:
    # one disk of area 0.9 in a unit square has diameter 1.07: at most π/4 is reachable
    with pytest.raises(ConfigError, match="phi0") as info:
        Packing.generate(n=1, phi0=0.9, box=(1.0, 1.0))
    assert info.value.best_phi == pytest.approx(math.pi / 4, abs=2e-3)  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"n": 0}, "`n`: 0"),
        ({"n": -3}, "`n`: -3"),
        ({"n": 2.5}, "`n`: 2.5"),
        ({"phi0": 0.0}, "`phi0`: 0.0"),
        ({"phi0": -0.1}, "`phi0`: -0.1"),
        ({"phi0": 1.0}, "`phi0`: 1.0"),
        ({"phi0": 1.2}, "`phi0`: 1.2"),
        ({"phi0": float("nan")}, "`phi0`: nan"),
        ({"size_ratio": 0.9}, "`size_ratio`: 0.9"),
        ({"box": (-0.42, 0.51)}, "`box[0] (width)`: -0.42"),
        ({"box": (0.42, 0.0)}, "`box[1] (height)`: 0.0"),
        ({"box": (0.42,)}, "`box`"),
        ({"box": (0.42, 0.51), "d_min": 0.01}, "d_min=0.01"),
        ({"box": (0.42, 0.51), "aspect": 1.0}, "aspect=1.0"),
        ({"box": None, "d_min": 0.02, "d_max": 0.01}, "`d_max`: 0.01"),
        ({"box": None, "d_min": 0.01, "d_max": 0.02, "size_ratio": 1.5}, "`size_ratio`: 1.5"),
        ({"box": None, "d_min": -0.01}, "`d_min`: -0.01"),
        ({"box": None, "d_min": 0.01, "aspect": 0.0}, "`aspect`: 0.0"),
        ({"seed": -1}, "`seed`: -1"),
        ({"max_time": 0.0}, "`max_time`: 0.0"),
    ],
)
def test_bad_generate_inputs(kwargs: dict[str, object], needle: str) -> None:
    args: dict[str, object] = {"n": 30, "phi0": 0.75, "box": PAPER_BOX}
    args.update(kwargs)
    with pytest.raises(ConfigError) as info:
        Packing.generate(**args)  # type: ignore[arg-type]
    assert needle in str(info.value)
    assert "allowed" in str(info.value)


def test_from_particles_round_trip() -> None:
    p = Packing.generate(n=30, phi0=0.75, box=PAPER_BOX, seed=1)
    q = Packing.from_particles(p.to_array(), p.box)
    np.testing.assert_array_equal(q.to_array(), p.to_array())
    assert q.seed is None and q.phi == pytest.approx(0.75, rel=1e-12) and q.cleaning is None
    # touching disks are accepted as they are
    t = Packing.from_particles([[1.5, 1.0, 0.5], [2.5, 1.0, 0.5]], (4.0, 2.0))
    assert t.min_gap() == 0.0 and t.cleaning is None
    assert t.phi == pytest.approx(2 * math.pi / 32, rel=1e-15)
    # disks touching a wall are moved strictly inside by shrinking them by 1e-9 r
    t = Packing.from_particles([[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]], (4.0, 2.0))
    assert t.cleaning is not None and t.cleaning.n_walls == 2 and t.cleaning.n_pairs == 0
    np.testing.assert_allclose(t.radii, 1.0 - 1e-9, rtol=1e-15)
    assert 0.0 < t.min_gap() < 3e-9


def test_from_particles_overlap_names_indices() -> None:
    parts = [[1.0, 1.0, 0.5], [3.0, 1.0, 0.5], [2.0, 1.0, 0.6]]
    with pytest.raises(ConfigError, match=r"overlapping particle pairs \(0, 2\), \(1, 2\)"):
        Packing.from_particles(parts, (4.0, 2.0))


def touching_rows(pair_overlap: float, wall_gap: float) -> tuple[np.ndarray, tuple[float, float]]:
    """Four disks as another code saves them: 0-1-2 in a row along y = H/2, disk 0 crossing the
    left wall by ``-wall_gap`` m, neighbours overlapping by ``pair_overlap`` of the smaller
    radius, disk 2 touching the right wall exactly; disk 3 free."""
    r = np.array([0.005, 0.006, 0.0055, 0.004])
    x0 = r[0] + wall_gap
    x1 = x0 + r[0] + r[1] - pair_overlap * min(r[0], r[1])
    x2 = x1 + r[1] + r[2] - pair_overlap * min(r[1], r[2])
    box = (x2 + r[2], 0.04)
    rows = np.column_stack([[x0, x1, x2, 0.02], [0.02, 0.02, 0.02, 0.034], r])
    return rows, box


def test_packing_touching_to_printed_precision_is_cleaned() -> None:
    """A wall gap of -1.2e-10 m and pair overlaps of 2e-7 r (a packing saved by another code)
    are accepted; the cleaned packing has no overlap, every disk strictly inside the box and
    every mesh node inside it, and changes no radius by more than 1e-6 r and no centre."""
    rows, box = touching_rows(2e-7, -1.2e-10)
    before = Packing(centers=rows[:, :2], radii=rows[:, 2], box=box)
    assert len(before.overlaps()) == 2 and before.outside(1e-15).tolist() == [0]
    p = Packing.from_particles(rows, box)
    c = p.cleaning
    assert c is not None
    assert (c.n_pairs, c.n_walls, c.n_shrunk) == (2, 2, 3)
    assert c.max_pair_overlap == pytest.approx(2e-7, rel=1e-6)
    assert c.max_wall_overlap == pytest.approx(1.2e-10, rel=1e-5)
    assert c.max_wall_overlap_rel == pytest.approx(1.2e-10 / 0.005, rel=1e-5)
    assert brute_force_min_gap(p) >= 0.0 and p.min_gap() >= 0.0
    assert p.overlaps().shape == (0, 2) and p.outside().size == 0
    x, y, r = p.centers[:, 0], p.centers[:, 1], p.radii
    assert np.all(x - r > 0) and np.all(x + r < box[0])
    assert np.all(y - r > 0) and np.all(y + r < box[1])
    np.testing.assert_array_equal(p.centers, rows[:, :2])
    shrink = (rows[:, 2] - r) / rows[:, 2]
    assert np.all(shrink[:3] > 0) and shrink[3] == 0.0
    assert shrink.max() <= 1e-6 and shrink.max() == pytest.approx(c.max_shrink, rel=1e-12)
    # shrinking each disk of a pair by half the overlap (+ 1e-9 r) is the whole change
    assert shrink.max() == pytest.approx(1e-7 + 1e-9, rel=1e-4)
    nodes = np.concatenate([m.nodes for m in p.meshes(72, seed=0)])
    assert nodes[:, 0].min() > 0 and nodes[:, 0].max() < box[0]
    assert nodes[:, 1].min() > 0 and nodes[:, 1].max() < box[1]
    line = c.describe()
    assert "2 overlapping pairs" in line and "2 disks crossing or touching a wall" in line
    assert "radii of 3 disks shrunk" in line and "centres unchanged" in line


def test_overlaps_beyond_the_tolerance_are_refused() -> None:
    rows, box = touching_rows(1e-4, 0.0)
    with pytest.raises(ConfigError, match=r"overlapping particle pairs \(0, 1\), \(1, 2\)") as e:
        Packing.from_particles(rows, box)
    assert "overlap_tol = 1e-06" in str(e.value)
    # within a tolerance raised to 1e-3 they are cleaned
    p = Packing.from_particles(rows, box, overlap_tol=1e-3)
    assert p.cleaning is not None and p.cleaning.max_pair_overlap == pytest.approx(1e-4, rel=1e-6)
    assert p.min_gap() >= 0.0
    rows, box = touching_rows(0.0, -1e-4 * 0.005)  # disk 0 crosses the left wall by 1e-4 r
    with pytest.raises(ConfigError, match=r"particle\(s\) 0 not inside the box"):
        Packing.from_particles(rows, box)
    # overlap_tol = 0: nothing may overlap, not even by 2e-7 r
    rows, box = touching_rows(2e-7, 0.0)
    box = (box[0] * (1 + 1e-12), box[1])  # disk 2 clear of the right wall's rounding
    with pytest.raises(ConfigError, match=r"overlapping particle pairs \(0, 1\), \(1, 2\)"):
        Packing.from_particles(rows, box, overlap_tol=0.0)


@pytest.mark.parametrize("tol", [-1e-6, float("nan"), float("inf"), 2 * MAX_OVERLAP_TOL])
def test_overlap_tol_is_validated(tol: float) -> None:
    rows, box = touching_rows(2e-7, 0.0)
    with pytest.raises(ConfigError) as info:
        Packing.from_particles(rows, box, overlap_tol=tol)
    msg = str(info.value)
    assert f"`overlap_tol`: {tol!r}" in msg, msg
    assert "allowed: 0 <= overlap_tol and overlap_tol <= 0.01" in msg, msg


def test_from_particles_outside_names_index() -> None:
    parts = [[1.0, 1.0, 0.5], [3.8, 1.0, 0.5]]
    with pytest.raises(ConfigError, match=r"particle\(s\) 1 not inside the box") as info:
        Packing.from_particles(parts, (4.0, 2.0))
    assert "x=3.8" in str(info.value)


@pytest.mark.parametrize(
    ("particles", "box", "needle"),
    [
        ([[1.0, 1.0]], (4.0, 2.0), "`particles`"),
        ([[1.0, 1.0, -0.5]], (4.0, 2.0), "`radii[0]`: -0.5"),
        ([[1.0, 1.0, 0.5]], (-4.0, 2.0), "`box[0] (width)`: -4.0"),
        ([], (4.0, 2.0), "`particles`"),
    ],
)
def test_from_particles_bad_input(
    particles: list[list[float]], box: tuple[float, float], needle: str
) -> None:
    with pytest.raises(ConfigError) as info:
        Packing.from_particles(particles, box)
    assert needle in str(info.value)


def test_min_gap_against_brute_force_on_user_packing() -> None:
    rng = np.random.default_rng(0)
    c = rng.uniform(0.1, 0.9, (40, 2))
    p = Packing(centers=c, radii=np.full(40, 0.01), box=(1.0, 1.0))
    assert p.min_gap() == pytest.approx(brute_force_min_gap(p), rel=1e-12)
    assert p.centers.flags.writeable is False


# ------------------------------------------------------------------------------ Φ0 of the meshes


@pytest.mark.parametrize("n_boundary", [12, 20, 64])
def test_mesh_area_factor_is_the_inscribed_polygon(n_boundary: int) -> None:
    """The meshes' boundary nodes are on the circle: a real mesh covers (n_b / 2π) sin(2π / n_b)
    of its disk, about 1 − (2π / n_b)² / 6."""
    polygon = n_boundary / (2 * math.pi) * math.sin(2 * math.pi / n_boundary)
    assert mesh_area_factor(n_boundary) == polygon
    measured = disk_mesh(1.0, n_boundary).area() / math.pi
    assert measured == pytest.approx(mesh_area_factor(n_boundary), rel=1e-13)
    assert mesh_area_factor(n_boundary) == pytest.approx(
        1 - (2 * math.pi / n_boundary) ** 2 / 6, abs=(2 * math.pi / n_boundary) ** 4 / 100
    )


@pytest.mark.parametrize("mode", ["box", "derived_box"])
def test_generate_for_meshes_hits_phi0_with_the_meshes(mode: str) -> None:
    kwargs: dict[str, object] = (
        {"box": (0.3, 0.3)} if mode == "box" else {"d_min": 0.02, "aspect": 1.25}
    )
    p = Packing.generate(n=40, phi0=0.72, seed=2, n_boundary=16, **kwargs)  # type: ignore[arg-type]
    factor = mesh_area_factor(16)
    assert p.mesh_phi(16) == pytest.approx(0.72, rel=1e-12)
    area = sum(m.area() for m in p.meshes(16))
    assert area / (p.box[0] * p.box[1]) == pytest.approx(0.72, rel=1e-12)
    assert p.phi == pytest.approx(0.72 / factor, rel=1e-12)  # the disks are denser: 0.7388
    check_valid(p)
    with pytest.raises(ConfigError, match="n_triangles=30 without `n_boundary`"):
        Packing.generate(n=40, phi0=0.75, n_triangles=30, **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_starts_at_its_phi0(name: str) -> None:
    """Φ at t = 0 as the run measures it (the deformed particle areas of the native system over
    the box, the first ``phi`` of series.csv) is the preset's Φ0, not Φ0 times the meshes' area
    factor (0.709 for the quick preset's 0.72 before); the mesh nodes are on or inside the
    circles, so the generated gaps (>= ~1e-4 r) stay open. The paper preset takes ~1.5 s."""
    cfg = Config.preset(name)
    p = cfg.make_packing()
    system = cfg.build_system(p)
    state = measure(system, p.box[1], cfg.rattler_min_contacts)
    assert state.phi == pytest.approx(cfg.packing.phi0, abs=1e-10)
    assert p.mesh_phi(cfg.mesh.n_boundary, cfg.mesh.n_triangles) == pytest.approx(
        cfg.packing.phi0, rel=1e-12
    )
    assert p.phi > cfg.packing.phi0 + 1e-3
    check_valid(p)
    for k, mesh in enumerate(system.meshes):
        dist = np.hypot(*(mesh.nodes - p.centers[k]).T)
        assert dist.max() <= p.radii[k] * (1 + 1e-12)
