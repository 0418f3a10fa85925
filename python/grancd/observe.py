"""Quantities measured on a state of a compaction: packing fraction, strain,
wall stresses, per-particle stresses (with the Love–Weber cross-check), contact network and
coordination numbers, non-affine displacement.

The functions take plain arrays, so that they can be tested on synthetic data with known
answers; :func:`measure` gathers them for a :class:`~grancd.ContactSystem`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .dynamics import BOTTOM, LEFT, RIGHT, TOP, ContactSystem

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def cumulative_strain(height: float, initial_height: float) -> float:
    """ε = −ln(1 − ΔL/L) = −ln(H/L)."""
    return float(-np.log(height / initial_height))


def force_bearing(impulse_n: FloatArray, relative_threshold: float = 1e-6) -> NDArray[np.bool_]:
    """Contacts with P_n above ``relative_threshold`` × the mean positive P_n (the solver
    returns exact zeros for open contacts; the threshold only filters round-off)."""
    positive = impulse_n[impulse_n > 0]
    if positive.size == 0:
        return np.zeros(impulse_n.shape, dtype=bool)
    return impulse_n > relative_threshold * positive.mean()


def neighbour_pairs(
    candidate: IntArray, antagonist: IntArray, bearing: NDArray[np.bool_]
) -> IntArray:
    """Distinct particle pairs (p < q) joined by at least one force-bearing contact, in either
    direction, whatever the number of contact nodes; (k, 2)."""
    sel = bearing & (antagonist >= 0)
    if not np.any(sel):
        return np.zeros((0, 2), dtype=np.int64)
    a, b = candidate[sel], antagonist[sel]
    pairs = np.column_stack([np.minimum(a, b), np.maximum(a, b)])
    return np.unique(pairs, axis=0)


def wall_neighbours(candidate: IntArray, wall: IntArray, bearing: NDArray[np.bool_]) -> IntArray:
    """Distinct (particle, wall) pairs with a force-bearing contact; (k, 2)."""
    sel = bearing & (wall >= 0)
    if not np.any(sel):
        return np.zeros((0, 2), dtype=np.int64)
    return np.unique(np.column_stack([candidate[sel], wall[sel]]), axis=0)


def rattlers(
    n_particles: int, pairs: IntArray, wall_pairs: IntArray, min_contacts: int
) -> NDArray[np.bool_]:
    """Rattlers: particles that cannot carry load. A particle is stable if it has at least
    ``min_contacts`` force-bearing contacts with distinct non-rattler particles and distinct
    walls (a wall is never a rattler, so a particle held by a wall and two neighbours is
    stable); the others are removed one round at a time, since removing one can leave its
    neighbours short, until none is left short. ``pairs`` are the particle pairs of
    :func:`neighbour_pairs`, ``wall_pairs`` the (particle, wall) pairs of
    :func:`wall_neighbours`. Walls count for stability only: Z* counts particle pairs."""
    on_walls = np.bincount(wall_pairs[:, 0], minlength=n_particles) if len(wall_pairs) else 0
    alive = np.ones(n_particles, dtype=bool)
    while True:
        keep = alive[pairs[:, 0]] & alive[pairs[:, 1]] if len(pairs) else np.zeros(0, bool)
        degree = np.bincount(pairs[keep].ravel(), minlength=n_particles) + on_walls
        drop = alive & (degree < min_contacts)
        if not np.any(drop):
            return ~alive
        alive &= ~drop


@dataclass(frozen=True)
class Coordination:
    """Coordination numbers of one state."""

    #: 2 N_pairs / N, particles only (the paper's Z).
    z: float
    #: (2 N_pp + N_pw) / N, wall contacts counted.
    z_walls: float
    #: 2 N_pairs / N' over the N' particles left after removing the :func:`rattlers`, pairs
    #: between two of them only (wall contacts keep a particle in, but are not counted).
    z_no_rattlers: float
    n_rattlers: int
    n_pairs: int
    n_wall_pairs: int


def coordination(
    n_particles: int,
    candidate: IntArray,
    antagonist: IntArray,
    wall: IntArray,
    impulse_n: FloatArray,
    min_contacts: int,
) -> Coordination:
    """Coordination numbers from the contact arrays of :meth:`ContactSystem.contacts`: a pair
    of particles (or a particle and a wall) counts once whatever its number of force-bearing
    contact nodes; ``min_contacts`` is the rattler rule of :func:`rattlers`."""
    bearing = force_bearing(impulse_n)
    pairs = neighbour_pairs(candidate, antagonist, bearing)
    walls = wall_neighbours(candidate, wall, bearing)
    rat = rattlers(n_particles, pairs, walls, min_contacts)
    kept = ~rat
    inner = kept[pairs[:, 0]] & kept[pairs[:, 1]] if len(pairs) else np.zeros(0, bool)
    n_kept = int(kept.sum())
    return Coordination(
        z=2.0 * len(pairs) / n_particles,
        z_walls=(2.0 * len(pairs) + len(walls)) / n_particles,
        z_no_rattlers=2.0 * int(inner.sum()) / n_kept if n_kept else 0.0,
        n_rattlers=int(rat.sum()),
        n_pairs=len(pairs),
        n_wall_pairs=len(walls),
    )


def nodal_contact_forces(
    contacts: dict[str, NDArray[Any]], n_boundary: list[int]
) -> list[FloatArray]:
    """Contact force on every boundary node of every particle, (n_b, 2) each, from the contact
    list of :meth:`ContactSystem.contacts` (candidate node +F, antagonist segment nodes
    −(1−ξ)F and −ξF)."""
    offsets = np.concatenate([[0], np.cumsum(n_boundary)]).astype(np.int64)
    flat = np.zeros((int(offsets[-1]), 2))
    n = contacts["normal"]
    t = np.column_stack([n[:, 1], -n[:, 0]])
    f = contacts["force_t"][:, None] * t + contacts["force_n"][:, None] * n
    cand = offsets[np.asarray(contacts["candidate"], dtype=np.int64)] + contacts["node"]
    np.add.at(flat, cand, f)
    ant = np.asarray(contacts["antagonist"], dtype=np.int64)
    on = ant >= 0
    if on.any():
        seg = np.asarray(contacts["segment"], dtype=np.int64)[on]
        xi = np.asarray(contacts["xi"])[on][:, None]
        base = offsets[ant[on]]
        np.add.at(flat, base + seg[:, 0], -(1 - xi) * f[on])
        np.add.at(flat, base + seg[:, 1], -xi * f[on])
    return [flat[offsets[p] : offsets[p + 1]].copy() for p in range(len(n_boundary))]


def love_weber_stress(
    boundary_positions: FloatArray, forces: FloatArray, area: float
) -> FloatArray:
    """σ = (1/A) Σ_i (x_i − x̄) ⊗ f_i over the contact nodes of one particle (exact for a body in
    static equilibrium without body force), symmetrised."""
    arm = boundary_positions - boundary_positions.mean(axis=0)
    s = np.einsum("ki,kj->ij", arm, forces) / area
    return 0.5 * (s + s.T)


def non_affine_mean(
    before: FloatArray, after: FloatArray, wall_increment: float, height: float
) -> tuple[float, FloatArray]:
    """Non-affine part of the nodal increments between two outputs (Maloney & Lemaître): the
    affine field of the uniaxial compaction with the bottom wall at y = 0 is
    Δx_aff = (0, −Δ y / H). Returns (⟨|u_na|⟩ / Δ, |u_na| / Δ per node), Δ = wall travel."""
    du = after - before
    du_aff = np.zeros_like(du)
    du_aff[:, 1] = -wall_increment * before[:, 1] / height
    mag = np.linalg.norm(du - du_aff, axis=1) / wall_increment
    return float(mag.mean()), mag


@dataclass
class State:
    """Everything measured at one output."""

    time: float
    wall_displacement: float
    strain: float
    phi: float
    width: float
    height: float
    sigma_yy_top: float
    sigma_yy_bottom: float
    sigma_xx_left: float
    sigma_xx_right: float
    coordination: Coordination
    n_contacts: int
    kinetic_energy: float
    elastic_energy: float
    particle_areas: FloatArray
    #: Area-weighted mean Cauchy stress per particle, (N, 2, 2).
    particle_stress: FloatArray
    #: Love–Weber stress per particle, (N, 2, 2).
    love_weber: FloatArray
    #: Relative difference of Σ A_p σ^p_yy / (W H) and the mean of the top and bottom wall
    #: stresses.
    stress_balance: float
    contacts: dict[str, NDArray[Any]]


def measure(
    system: ContactSystem,
    initial_height: float,
    min_contacts: int,
    interval: dict[str, Any] | None = None,
) -> State:
    """Measure the current state of a compaction in a box (walls 0–3 = bottom, top, left,
    right). Stresses are positive in compression. With ``interval`` (the counters of
    :meth:`ContactSystem.take_interval` over the steps since the previous output) the wall
    stresses are the wall impulses of the interval over its duration; without it, those of the
    last step. Everything else is the state at the end of the last step."""
    walls = system.walls()
    width = float(walls[RIGHT, 0, 0] - walls[LEFT, 0, 0])
    height = float(walls[TOP, 0, 1] - walls[BOTTOM, 0, 1])
    areas = system.particle_areas()
    _, last_step = system.wall_forces()
    if interval is not None and interval["duration"] > 0:
        normal = np.asarray(interval["wall_normal_impulse"]) / interval["duration"]
    else:
        normal = last_step
    contacts = system.contacts()
    n = system.n_particles
    stress = np.array([system.particle_stress(p) for p in range(n)])
    meshes = system.meshes
    forces = nodal_contact_forces(contacts, [m.n_boundary for m in meshes])
    love = np.array(
        [
            love_weber_stress(system.positions(p)[meshes[p].boundary], forces[p], areas[p])
            for p in range(n)
        ]
    )
    kinetic, elastic = system.energies()
    top = float(normal[TOP] / width)
    bottom = float(normal[BOTTOM] / width)
    # Σ A_p σ^p_yy / (W H) against the mean of the two plate stresses: equal at equilibrium, and
    # the mean cancels the first-order inertial term of a packing that is still moving. Both are
    # taken at the same instant (the particle stresses are those of the end of the last step).
    mean_yy = float(-(areas * stress[:, 1, 1]).sum() / (width * height))
    plates = 0.5 * float(last_step[TOP] + last_step[BOTTOM]) / width
    balance = abs(mean_yy / plates - 1.0) if plates > 0 else float("nan")
    return State(
        time=system.time,
        wall_displacement=float(initial_height - height),
        strain=cumulative_strain(height, initial_height),
        phi=float(areas.sum() / (width * height)),
        width=width,
        height=height,
        sigma_yy_top=top,
        sigma_yy_bottom=bottom,
        sigma_xx_left=float(normal[LEFT] / height),
        sigma_xx_right=float(normal[RIGHT] / height),
        coordination=coordination(
            n,
            contacts["candidate"],
            contacts["antagonist"],
            contacts["wall"],
            contacts["impulse_n"],
            min_contacts,
        ),
        n_contacts=int(np.count_nonzero(contacts["impulse_n"] > 0)),
        kinetic_energy=kinetic,
        elastic_energy=elastic,
        particle_areas=areas,
        particle_stress=stress,
        love_weber=love,
        stress_balance=balance,
        contacts=contacts,
    )
