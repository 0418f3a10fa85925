"""The shapes of the dicts a :class:`~grancd.ContactSystem` returns: its step report, interval
and run counters, contact arrays and checkpoint state.

They are :class:`typing.TypedDict` classes, so a type checker knows every key and its type;
at run time the values are plain dicts. The native module's type stub uses the same classes,
and the test suite checks that the dicts it returns have exactly these keys.
"""

from __future__ import annotations

from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Checkpoint",
    "Contacts",
    "EnergyBalance",
    "Interval",
    "NativeContacts",
    "StageTimes",
    "StepReport",
    "Totals",
]


class EnergyBalance(TypedDict):
    """Energy budget of a step or an interval, J per metre of thickness. ``residual`` is
    what the terms leave unexplained: wall and external work minus the kinetic and elastic
    change and every dissipation."""

    wall_work: float
    external_work: float
    kinetic_change: float
    elastic_change: float
    friction_dissipation: float
    normal_dissipation: float
    impact_dissipation: float
    numerical_dissipation: float
    residual: float


class StageTimes(TypedDict):
    """Wall-clock seconds spent in each stage of the step pipeline, and in all of it."""

    time_detection: float
    time_bulk: float
    time_factorisation: float
    time_free_velocity: float
    time_nlgs: float
    #: the part of ``time_nlgs`` spent in contact-solver sweeps
    time_nlgs_sweeps: float
    time_update: float
    time_total: float


class StepReport(StageTimes):
    """Counters of one accepted step (:meth:`~grancd.ContactSystem.last_report`). Times are
    wall-clock seconds per stage; ``newton_trace`` holds one (scaled velocity change, scaled
    residual, NLGS sweeps, refactorisations) tuple per Newton iteration."""

    step: int
    time: float
    dt: float
    rejections: int
    last_rejection: str | None
    newton_iterations: int
    newton_velocity_change: float
    newton_trace: list[tuple[float, float, int, int]]
    newton_residual: float
    halvings: int
    refactorisations: int
    compliance_updates: int
    shifted_factorisations: int
    nlgs_sweeps: int
    nlgs_solves: int
    law_residual: float
    contacts: int
    active_contacts: int
    max_penetration: float
    new_penetration: float
    unguarded: int
    #: 1 if the step was re-solved on a contact set re-detected on its end geometry
    relinearisations: int
    #: particles whose Newton loop started behind v_n (``solver.reversed_start``, or ``rescued``)
    reversed_starts: int
    #: the smallest step inverted an element and was solved on a last try from behind v_n
    rescued: bool
    energy: EnergyBalance


class Interval(TypedDict):
    """Counters of the steps since the previous :meth:`~grancd.ContactSystem.take_interval`:
    sums, except ``max_penetration`` and ``new_penetration`` (m, the worst step); the wall
    impulses are those of the particles on each wall, N·s/m."""

    steps: int
    duration: float
    rejections: int
    newton_iterations: int
    nlgs_sweeps: int
    refactorisations: int
    max_penetration: float
    new_penetration: float
    unguarded: int
    #: steps solved on a last try from behind v_n (see :class:`StepReport`)
    rescued: int
    energy: EnergyBalance
    wall_impulse: NDArray[np.float64]
    wall_normal_impulse: NDArray[np.float64]


class Totals(StageTimes):
    """Counters summed over the run (:meth:`~grancd.ContactSystem.totals`); counts are given
    as floats, times in wall-clock seconds, penetrations in m (the worst step)."""

    steps: float
    rejections: float
    newton_iterations: float
    refactorisations: float
    compliance_updates: float
    shifted_factorisations: float
    nlgs_sweeps: float
    nlgs_solves: float
    max_penetration: float
    new_penetration: float
    unguarded: float
    #: steps re-solved on a contact set re-detected on their end geometry (not rejections)
    relinearisations: float
    #: particle steps whose Newton loop started behind v_n (``solver.reversed_start``)
    reversed_starts: float
    #: steps solved on a last try from behind v_n after the smallest step inverted an element
    rescued: float
    #: rejected steps by the failure that cut them (together: ``rejections``)
    rejected_element_inverted: float
    rejected_factorisation_failed: float
    rejected_newton_not_converged: float
    rejected_contact_not_converged: float
    rejected_velocity_blow_up: float
    rejected_penetration_created: float
    rejected_compliance_poorly_conditioned: float


class NativeContacts(TypedDict):
    """Contacts of the last step as the native module gives them, one entry per contact:
    ``antagonist`` is −1 for a wall and ``wall`` −1 for a particle, ``segment`` and ``xi`` are
    −1 and NaN for a wall; impulses in N·s/m over the step; ``status`` 0 open, 1 stick,
    2 slide, 3 fallback."""

    candidate: NDArray[np.int64]
    node: NDArray[np.int64]
    antagonist: NDArray[np.int64]
    wall: NDArray[np.int64]
    segment: NDArray[np.int64]
    xi: NDArray[np.float64]
    normal: NDArray[np.float64]
    gap: NDArray[np.float64]
    impulse_t: NDArray[np.float64]
    impulse_n: NDArray[np.float64]
    status: NDArray[np.int8]


class Contacts(NativeContacts):
    """:class:`NativeContacts` plus the forces (impulse / dt, N/m)."""

    force_t: NDArray[np.float64]
    force_n: NDArray[np.float64]


class Checkpoint(TypedDict):
    """The complete state of a system (:meth:`~grancd.ContactSystem.get_state`), flat arrays
    ready for :func:`numpy.savez`: the checkpoint format version (``format``, one entry; a
    checkpoint of another version is refused), nodal positions and velocities of every
    particle (sliced by ``dof_offsets``), where each iteration matrix was assembled
    (``refresh_*``, sliced by ``refresh_offsets``), the last two accepted velocity increments
    of each particle (``increments``, newest first, sliced by ``increment_offsets``; what the
    adaptive predictor continues from), warm-start impulses by contact key
    (candidate, node, antagonist particle or −1, wall or −1), walls (point, normal, velocity,
    friction), clock (time, dt) and counters (step, good steps since the last cut)."""

    format: NDArray[np.int64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    dof_offsets: NDArray[np.int64]
    refresh_positions: NDArray[np.float64]
    refresh_offsets: NDArray[np.int64]
    refresh_h: NDArray[np.float64]
    refresh_theta: NDArray[np.float64]
    refresh_step: NDArray[np.int64]
    refresh_valid: NDArray[np.int8]
    increments: NDArray[np.float64]
    increment_offsets: NDArray[np.int64]
    warm_keys: NDArray[np.int64]
    warm_impulses: NDArray[np.float64]
    walls: NDArray[np.float64]
    clock: NDArray[np.float64]
    counters: NDArray[np.int64]
