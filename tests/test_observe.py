"""The network and stress statistics of grancd.observe on synthetic data with known answers."""

from __future__ import annotations

import numpy as np
import pytest

import grancd
from grancd.observe import (
    coordination,
    force_bearing,
    love_weber_stress,
    measure,
    neighbour_pairs,
    nodal_contact_forces,
    non_affine_mean,
    rattlers,
    wall_neighbours,
)

NO_WALL = -1
NO_PARTICLE = -1


def contact_arrays(particle_contacts, wall_contacts, open_contacts=()):
    """(candidate, antagonist, wall, impulse_n) of a contact list: ``particle_contacts`` and
    ``open_contacts`` are (candidate, antagonist) pairs, ``wall_contacts`` (candidate, wall)
    pairs; the closed contacts carry impulses 1, 2, 3, …, the open ones exactly 0."""
    cand = [c for c, _ in particle_contacts] + [c for c, _ in wall_contacts]
    ant = [a for _, a in particle_contacts] + [NO_PARTICLE] * len(wall_contacts)
    wall = [NO_WALL] * len(particle_contacts) + [w for _, w in wall_contacts]
    impulse = list(np.arange(1.0, len(cand) + 1.0))
    for c, a in open_contacts:
        cand.append(c)
        ant.append(a)
        wall.append(NO_WALL)
        impulse.append(0.0)
    as_int = lambda x: np.array(x, dtype=np.int64)  # noqa: E731
    return as_int(cand), as_int(ant), as_int(wall), np.array(impulse)


# ------------------------------------------------------------------------------ contact network


def test_several_contact_nodes_between_one_pair_count_once() -> None:
    # pair (0, 1) touches at three nodes, two from 0 onto 1 and one from 1 onto 0; pair (1, 2)
    # at one node each way; (0, 2) is an open contact (zero impulse) and does not count
    cand, ant, wall, impulse = contact_arrays(
        [(0, 1), (0, 1), (1, 0), (2, 1), (1, 2)], [], open_contacts=[(0, 2)]
    )
    bearing = force_bearing(impulse)
    np.testing.assert_array_equal(bearing, [True] * 5 + [False])
    np.testing.assert_array_equal(neighbour_pairs(cand, ant, bearing), [[0, 1], [1, 2]])
    c = coordination(3, cand, ant, wall, impulse, min_contacts=0)
    assert (c.n_pairs, c.n_wall_pairs, c.n_rattlers) == (2, 0, 0)
    assert c.z == c.z_walls == c.z_no_rattlers == pytest.approx(4 / 3, rel=1e-15)


def test_round_off_impulses_are_not_force_bearing() -> None:
    impulse = np.array([1.0, 2.0, 3.0, 1e-7, 0.0])  # threshold: 1e-6 × mean positive (1.5)
    np.testing.assert_array_equal(force_bearing(impulse), [True, True, True, False, False])
    assert not force_bearing(np.zeros(3)).any()


def test_rattler_cascade() -> None:
    # 0–3: a complete graph K4 (three neighbours each); 4 touches 0, 1 and 5; 5 touches 4 only.
    # With min_contacts = 3: round 1 drops 5 (one neighbour), which leaves 4 with two, so
    # round 2 drops 4; K4 stays.
    k4 = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    cand, ant, wall, impulse = contact_arrays(k4 + [(4, 0), (1, 4), (5, 4)], [])
    pairs = neighbour_pairs(cand, ant, force_bearing(impulse))
    no_walls = np.zeros((0, 2), dtype=np.int64)
    np.testing.assert_array_equal(rattlers(6, pairs, no_walls, 3), [0, 0, 0, 0, 1, 1])
    np.testing.assert_array_equal(rattlers(6, pairs, no_walls, 2), [0, 0, 0, 0, 0, 1])
    assert not rattlers(6, pairs, no_walls, 0).any()
    assert rattlers(6, pairs, no_walls, 4).all()  # nobody has four neighbours
    c = coordination(6, cand, ant, wall, impulse, min_contacts=3)
    assert (c.n_pairs, c.n_rattlers) == (9, 2)
    assert c.z == pytest.approx(2 * 9 / 6, rel=1e-15)
    assert c.z_no_rattlers == pytest.approx(2 * 6 / 4, rel=1e-15)  # the K4 alone


def test_wall_contacts_count_toward_stability_not_toward_z() -> None:
    # 0–3: K4 again. 4 sits in a corner: the bottom (0) and left (2) walls and particle 0.
    # 5 touches particles 1 and 2 and the bottom wall at two nodes: one wall, so two particles
    # plus one wall = three contacts. 6 touches particle 3 and the right wall (3) at three
    # nodes: two contacts, a rattler for min_contacts = 3.
    k4 = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    cand, ant, wall, impulse = contact_arrays(
        k4 + [(4, 0), (5, 1), (2, 5), (6, 3)],
        [(4, 0), (4, 2), (5, 0), (5, 0), (6, 3), (6, 3), (6, 3)],
    )
    bearing = force_bearing(impulse)
    walls = wall_neighbours(cand, wall, bearing)
    np.testing.assert_array_equal(walls, [[4, 0], [4, 2], [5, 0], [6, 3]])
    pairs = neighbour_pairs(cand, ant, bearing)
    np.testing.assert_array_equal(rattlers(7, pairs, walls, 3), [0, 0, 0, 0, 0, 0, 1])
    # without its walls 4 (one neighbour) and 5 (two) would be rattlers
    np.testing.assert_array_equal(
        rattlers(7, pairs, np.zeros((0, 2), dtype=np.int64), 3), [0, 0, 0, 0, 1, 1, 1]
    )
    c = coordination(7, cand, ant, wall, impulse, min_contacts=3)
    assert (c.n_pairs, c.n_wall_pairs, c.n_rattlers) == (10, 4, 1)
    assert c.z == pytest.approx(2 * 10 / 7, rel=1e-15)  # particle pairs only
    assert c.z_walls == pytest.approx((2 * 10 + 4) / 7, rel=1e-15)
    # six kept particles, nine pairs among them (6–3 left with 6): walls not counted in Z*
    assert c.z_no_rattlers == pytest.approx(2 * 9 / 6, rel=1e-15)


# ------------------------------------------------------------------------------ forces, stress


def test_nodal_contact_forces_split_over_the_antagonist_segment() -> None:
    # particle 0 (3 boundary nodes), particle 1 (5). Contact A: node 2 of 0 on segment (3, 4) of
    # 1 at ξ = 0.25, normal (0, 1), F_n = 2, F_t = 0.5 (tangent (n_y, −n_x) = (1, 0)): force
    # (0.5, 2) on node 2 of 0, −0.75 and −0.25 of it on nodes 3 and 4 of 1. Contact B: node 0 of
    # 1 on a wall, normal (1, 0), F_n = 3, F_t = −1 (tangent (0, −1)): force (3, 1), on that
    # node only. Contact C: node 0 of 1 again, on another wall: forces on one node add up.
    contacts = {
        "candidate": np.array([0, 1, 1]),
        "node": np.array([2, 0, 0]),
        "antagonist": np.array([1, NO_PARTICLE, NO_PARTICLE]),
        "segment": np.array([[3, 4], [0, 0], [0, 0]]),
        "xi": np.array([0.25, 0.0, 0.0]),
        "normal": np.array([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0]]),
        "force_n": np.array([2.0, 3.0, 1.0]),
        "force_t": np.array([0.5, -1.0, 0.0]),
    }
    f0, f1 = nodal_contact_forces(contacts, [3, 5])
    np.testing.assert_allclose(f0, [[0, 0], [0, 0], [0.5, 2.0]], rtol=0, atol=1e-15)
    expected = [[3.0, 0.0], [0, 0], [0, 0], [-0.375, -1.5], [-0.125, -0.5]]
    np.testing.assert_allclose(f1, expected, rtol=0, atol=1e-15)


def polygon_under_uniform_stress(sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Boundary nodes of a convex irregular 12-gon, the nodal forces of the uniform stress
    ``sigma`` on it (each edge's traction σ n L shared equally by its two nodes, exact for a
    constant traction) and its area."""
    rng = np.random.default_rng(7)
    angle = np.sort(rng.uniform(0, 2 * np.pi, 12))
    radius = 0.01 * (1 + 0.1 * rng.uniform(-1, 1, 12))
    x = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)]) + [0.3, 0.2]
    edge = np.roll(x, -1, axis=0) - x
    outward_times_length = np.column_stack([edge[:, 1], -edge[:, 0]])  # counter-clockwise
    edge_force = outward_times_length @ sigma.T
    forces = 0.5 * (edge_force + np.roll(edge_force, 1, axis=0))
    area = 0.5 * float(np.sum(x[:, 0] * edge[:, 1] - x[:, 1] * edge[:, 0]))
    return x, forces, area


def test_love_weber_stress_of_a_uniform_stress() -> None:
    # ∮ x ⊗ σ n ds = A σ for a symmetric uniform σ (divergence theorem)
    sigma = np.array([[-3.0e3, 1.2e3], [1.2e3, -7.0e3]])
    x, forces, area = polygon_under_uniform_stress(sigma)
    assert np.abs(forces.sum(axis=0)).max() < 1e-12 * np.abs(sigma).max()
    np.testing.assert_allclose(love_weber_stress(x, forces, area), sigma, rtol=1e-12)
    # the same forces delivered as wall contacts on the particle's nodes: (F_n, F_t) on an
    # arbitrary unit normal per node, recomposed by nodal_contact_forces
    rng = np.random.default_rng(8)
    theta = rng.uniform(0, 2 * np.pi, len(x))
    normal = np.column_stack([np.cos(theta), np.sin(theta)])
    tangent = np.column_stack([normal[:, 1], -normal[:, 0]])
    contacts = {
        "candidate": np.zeros(len(x), dtype=np.int64),
        "node": np.arange(len(x)),
        "antagonist": np.full(len(x), NO_PARTICLE),
        "segment": np.zeros((len(x), 2), dtype=np.int64),
        "xi": np.zeros(len(x)),
        "normal": normal,
        "force_n": np.einsum("ki,ki->k", forces, normal),
        "force_t": np.einsum("ki,ki->k", forces, tangent),
    }
    (nodal,) = nodal_contact_forces(contacts, [len(x)])
    np.testing.assert_allclose(nodal, forces, rtol=0, atol=1e-12 * np.abs(forces).max())
    np.testing.assert_allclose(love_weber_stress(x, nodal, area), sigma, rtol=1e-12)


# ------------------------------------------------------------------------------ non-affine


def test_non_affine_displacement_of_affine_and_translated_fields() -> None:
    # Δ is the wall travel of the increment (the top wall moves down by Δ, the bottom wall stays
    # at y = 0) and H the box height at the start of it; the affine field is (0, −Δ y / H)
    rng = np.random.default_rng(9)
    height, delta = 0.1, 1.14e-4
    before = rng.uniform([0.0, 0.0], [0.08, height], size=(200, 2))
    affine = before + np.column_stack([np.zeros(200), -delta * before[:, 1] / height])
    mean, per_node = non_affine_mean(before, affine, delta, height)
    assert mean < 1e-9 and per_node.shape == (200,) and per_node.max() < 1e-9
    t = np.array([3e-5, -4e-5])  # |t| = 5e-5
    mean, per_node = non_affine_mean(before, affine + t, delta, height)
    np.testing.assert_allclose(per_node, 5e-5 / delta, rtol=1e-9)
    assert mean == pytest.approx(5e-5 / delta, rel=1e-9)


# ------------------------------------------------------------------------------ measured state


def lumped_masses(system: grancd.ContactSystem, p: int) -> np.ndarray:
    """Nodal masses of particle ``p``: a third of ρ × the reference area of each triangle."""
    fields = system.element_fields(p)
    mass = np.zeros(len(system.meshes[p].nodes))
    np.add.at(mass, system.meshes[p].triangles, (system.rho * fields["area0"] / 3)[:, None])
    return mass


def test_love_weber_is_the_mean_stress_plus_the_inertial_virial() -> None:
    # A squeezed frictional assembly (smoke preset, θ = 1: the internal forces of a step are those
    # of its end state). Every particle balances f_contact = f_int + M a over the last step and
    # Σ (x − x̄) ⊗ f_int = A σ̄ for linear triangles, so the Love–Weber stress of the contact
    # forces equals the mean stress plus (1/A) Σ (x − x̄) ⊗ M a (x̄: the boundary-node mean that
    # love_weber_stress takes): the two agree exactly in static equilibrium, and the measured
    # difference is the inertia of the step, nothing else.
    cfg = grancd.Config.preset("smoke").with_overrides({"solver.theta": 1.0, "solver.dt": 5e-4})
    packing = cfg.make_packing()
    system = cfg.build_system(packing)
    system.advance(750)  # σ_yy/E* ≈ 2e-3 on both plates
    before = [system.velocities(p).reshape(-1, 2) for p in range(system.n_particles)]
    system.advance(1)
    state = measure(system, packing.box[1], cfg.rattler_min_contacts)
    assert min(state.sigma_yy_top, state.sigma_yy_bottom) / cfg.material().E_star > 1e-3
    assert state.coordination.n_pairs > 10 and state.coordination.n_wall_pairs > 4
    h = system.last_report()["dt"]
    scale = np.abs(state.particle_stress).max()
    for p in range(system.n_particles):
        x = system.positions(p).reshape(-1, 2)
        inertia = (
            lumped_masses(system, p)[:, None]
            * (system.velocities(p).reshape(-1, 2) - before[p])
            / h
        )
        arm = x - x[system.meshes[p].boundary].mean(axis=0)
        virial = np.einsum("ki,kj->ij", arm, inertia) / state.particle_areas[p]
        expected = state.particle_stress[p] + 0.5 * (virial + virial.T)
        # measured: 1.6e-9 of the largest stress (Newton and NLGS tolerances); without the
        # inertial virial (up to 7e-3 of it) the difference would be 1.4e-3
        np.testing.assert_allclose(state.love_weber[p], expected, rtol=0, atol=1e-6 * scale)
