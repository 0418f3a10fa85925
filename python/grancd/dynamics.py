"""Contact dynamics of meshed particles in a box: the Python twin of the native parameters and
the handle that advances a system step by step.

A step (Moreau–Jean θ-scheme) is a pipeline run in Rust with the interpreter released: broad
phase → node-to-segment detection → Newton loop {bulk forces and iteration matrices → free
velocity → NLGS on the condensed compliance → update}. Python reads the state and the counters
between chunks of steps.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from .errors import ConfigError, check_range
from .material import NeoHookean
from .mesh import Mesh
from .reports import Checkpoint, Contacts, Interval, StepReport, Totals

#: Wall indices of a box: bottom, top, left, right.
BOTTOM, TOP, LEFT, RIGHT = 0, 1, 2, 3

#: Status codes of :meth:`ContactSystem.contacts` (the core's).
OPEN, STICK, SLIDE, FALLBACK = (
    _core.CONTACT_STATUS[name] for name in ("open", "stick", "slide", "fallback")
)


#: Python type of each kind of the native schema.
_KIND_TYPES: dict[str, Any] = {
    "float": float,
    "count": int,
    "flag": bool,
    "choice": str,
    "vector2": tuple[float, float],
}


def schema_fields(schema: Sequence[Mapping[str, Any]]) -> tuple[list[Any], str]:
    """Dataclass fields ``(name, type, field(default))`` of the knobs of a native schema
    (``_core.solver_param_schema()``, ``_core.contact_param_schema()``), with the core's
    defaults, and the ``Fields::`` block of the docstring (value, unit, meaning, spellings)."""
    fields = []
    lines = []
    for spec in schema:
        default = spec["default"]
        if spec["kind"] == "vector2":
            default = tuple(float(x) for x in default)
        fields.append((spec["name"], _KIND_TYPES[spec["kind"]], field(default=default)))
        allowed = f" ({', '.join(repr(c) for c in spec['choices'])})" if spec["choices"] else ""
        unit = "" if spec["unit"] == "—" else f" [{spec['unit']}]"
        lines.append(f"    {spec['name']} = {default!r}{unit}: {spec['doc']}{allowed}")
    return fields, "Fields::\n\n" + "\n".join(lines) + "\n"


def _solver_params_class() -> type:
    """``SolverParams`` from the native schema (``_core.solver_param_schema``): one frozen
    dataclass field per knob, with the core's default; the schema is the only declaration."""
    fields, block = schema_fields(_core.solver_param_schema())

    def to_dict(self: Any) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["gravity"] = tuple(float(g) for g in self.gravity)
        return d

    def replace(self: Any, **changes: Any) -> Any:
        return dataclasses.replace(self, **changes)

    doc = (
        "Every knob of the integrator, detection and contact solver "
        "(docs/configuration.md#solver), generated from the native schema: the fields, their "
        "defaults and meanings are the core's, and the core validates the values (an error names "
        "the key as ``solver.<name>``).\n\n" + block
    )
    cls = dataclasses.make_dataclass(
        "SolverParams",
        fields,
        frozen=True,
        namespace={"to_dict": to_dict, "replace": replace, "__doc__": doc},
    )
    cls.__module__ = __name__  # pickling and the API reference find it here
    return cls


if TYPE_CHECKING:
    from ._param_types import SolverParams
else:
    SolverParams = _solver_params_class()


@dataclass(frozen=True)
class WallSpec:
    """A rigid half-plane: a point on it, its inward unit normal, its velocity and friction."""

    point: tuple[float, float]
    normal: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    friction: float = 0.0


def box_walls(
    width: float, height: float, top_velocity: float = 0.0, friction: float = 0.0
) -> list[WallSpec]:
    """The four walls of the box [0, width] × [0, height]: bottom, top (moving down at
    ``top_velocity`` m/s), left, right."""
    width = check_range("box.width", width, low=0.0)
    height = check_range("box.height", height, low=0.0)
    return [
        WallSpec((0.0, 0.0), (0.0, 1.0), (0.0, 0.0), friction),
        WallSpec((0.0, height), (0.0, -1.0), (0.0, -float(top_velocity)), friction),
        WallSpec((0.0, 0.0), (1.0, 0.0), (0.0, 0.0), friction),
        WallSpec((width, 0.0), (-1.0, 0.0), (0.0, 0.0), friction),
    ]


@dataclass
class _Templates:
    """Distinct connectivities among the meshes (so bodies share their symbolic analysis)."""

    keys: dict[bytes, int] = field(default_factory=dict)
    arrays: list[tuple[NDArray[np.int64], NDArray[np.int64]]] = field(default_factory=list)

    def index(self, mesh: Mesh) -> int:
        key = mesh.triangles.tobytes() + b"|" + mesh.boundary.tobytes()
        if key not in self.keys:
            self.keys[key] = len(self.arrays)
            self.arrays.append(
                (np.ascontiguousarray(mesh.triangles), np.ascontiguousarray(mesh.boundary))
            )
        return self.keys[key]


class ContactSystem:
    """Deformable particles (one :class:`~grancd.Mesh` each, already placed) between rigid walls.

    Parameters
    ----------
    meshes
        Reference meshes of the particles, in their initial positions.
    material
        Neo-Hookean material shared by every particle.
    rho
        Mass density (kg/m³).
    walls
        Rigid walls (:func:`box_walls` for a compaction box).
    friction
        Coulomb coefficient between particles (walls carry their own).
    params
        Solver parameters.
    element
        ``"t3"`` (plain linear triangles, as in the paper) or ``"averaged_nodal_j"`` (anti-locking
        for nearly incompressible particles).
    mass
        ``"lumped"`` (default) or ``"consistent"``.
    """

    def __init__(
        self,
        meshes: Sequence[Mesh],
        material: NeoHookean,
        rho: float,
        walls: Sequence[WallSpec],
        friction: float = 0.0,
        params: SolverParams | None = None,
        *,
        element: str = "t3",
        mass: str = "lumped",
    ) -> None:
        if len(meshes) == 0:
            raise ConfigError("invalid value for `meshes`: [] (allowed: at least one particle)")
        rho = check_range("material.rho", rho, low=0.0)
        self.params = params if params is not None else SolverParams()
        self.material = material
        self.rho = rho
        # a number here; its range is the core's (one rule for particles, walls and config)
        self.friction = check_range("contact.friction", friction)
        templates = _Templates()
        particles = [(templates.index(m), np.ascontiguousarray(m.nodes)) for m in meshes]
        self._meshes = list(meshes)
        self._native = _core.ContactSystem(
            templates.arrays,
            particles,
            material.E,
            material.nu,
            rho,
            [(w.point, w.normal, w.velocity, w.friction) for w in walls],
            friction,
            self.params.to_dict(),
            element,
            mass,
        )

    # -- driving --------------------------------------------------------------------------
    def advance(self, n: int = 1) -> None:
        """Advance ``n`` accepted steps."""
        self._native.advance(int(n))

    def advance_to(self, time: float, max_steps: int | None = None) -> int:
        """Advance until ``time`` (the last step lands on it exactly); returns the steps taken."""
        if not math.isfinite(float(time)):
            # the native loop runs with the interpreter released: it could not be interrupted
            raise ConfigError(f"invalid value for `time`: {time!r} (allowed: a finite time, s)")
        if max_steps is None:
            return int(self._native.advance_to(float(time)))
        return int(self._native.advance_to(float(time), int(max_steps)))

    # -- state ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self._native.time)

    @property
    def step(self) -> int:
        return int(self._native.step)

    @property
    def dt(self) -> float:
        """Current time step (smaller than ``params.dt`` after a cut)."""
        return float(self._native.dt)

    @property
    def alert_distance(self) -> float:
        return float(self._native.alert_distance)

    @property
    def n_particles(self) -> int:
        return int(self._native.n_particles)

    @property
    def meshes(self) -> list[Mesh]:
        """Reference meshes of the particles."""
        return list(self._meshes)

    def positions(self, p: int) -> NDArray[np.float64]:
        return self._native.positions(int(p))

    def velocities(self, p: int) -> NDArray[np.float64]:
        return self._native.velocities(int(p))

    def set_state(self, p: int, positions: ArrayLike, velocities: ArrayLike) -> None:
        q = np.ascontiguousarray(positions, dtype=np.float64)
        v = np.ascontiguousarray(velocities, dtype=np.float64)
        self._native.set_state(int(p), q, v)

    def walls(self) -> NDArray[np.float64]:
        """(n_walls, 3, 2): point, inward normal and velocity of every wall, now."""
        return self._native.walls().reshape(-1, 3, 2)

    def particle_areas(self) -> NDArray[np.float64]:
        """Deformed area of every particle (Σ_e J_e A0_e), m² per unit thickness."""
        return self._native.particle_areas()

    def element_fields(self, p: int) -> dict[str, NDArray[np.float64]]:
        """Per-element fields of particle ``p``: Cauchy stress (m, 2, 2), σ33, J, reference area."""
        s, zz, j, a0 = self._native.element_fields(int(p))
        return {"cauchy": s.reshape(-1, 2, 2), "cauchy_zz": zz, "J": j, "area0": a0}

    def particle_stress(self, p: int) -> NDArray[np.float64]:
        """Area-weighted mean Cauchy stress of particle ``p`` over its deformed area (2, 2)."""
        f = self.element_fields(p)
        a = f["J"] * f["area0"]
        return np.einsum("e,eij->ij", a, f["cauchy"]) / a.sum()

    def energies(self) -> tuple[float, float]:
        """(kinetic, elastic) energy, J per metre of thickness."""
        k, e = self._native.energies()
        return float(k), float(e)

    def contacts(self) -> Contacts:
        """Contacts of the last step: ``candidate``, ``node`` (boundary-local), ``antagonist``
        (particle, −1 for a wall), ``wall`` (−1 for a particle), ``segment`` (n, 2), ``xi``,
        ``normal`` (n, 2), ``gap``, ``impulse_t``, ``impulse_n`` (N·s/m over the step),
        ``force_t``, ``force_n`` (impulse / dt, N/m) and ``status`` (0 open, 1 stick, 2 slide)."""
        c = self._native.contacts()
        h = float(self.last_report()["dt"]) if self.step > 0 else float("nan")
        return Contacts(**c, force_t=c["impulse_t"] / h, force_n=c["impulse_n"] / h)

    def wall_forces(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Force of the particles on every wall over the last step: vectors (n_walls, 2) and
        normal (compressive) magnitudes (n_walls,), N per metre of thickness."""
        return self._native.wall_forces()

    def last_report(self) -> StepReport:
        """Counters of the last accepted step (Newton iterations, NLGS sweeps, residuals,
        penetration, time per stage, …)."""
        return self._native.last_report()

    def get_state(self) -> Checkpoint:
        """The complete state (positions, velocities, where each iteration matrix was
        assembled, warm-start impulses, walls, clock) as a flat dict of arrays; a system built
        from the same inputs and given it with :meth:`set_state_all` continues bit for bit."""
        return self._native.get_state()

    def set_state_all(self, state: Mapping[str, ArrayLike]) -> None:
        """Continue from a state returned by :meth:`get_state` (for example loaded from an
        ``.npz`` checkpoint)."""
        arrays = {k: np.ascontiguousarray(v) for k, v in state.items()}
        self._native.set_state_all(cast(Checkpoint, arrays))

    def totals(self) -> Totals:
        """Counters summed over the run."""
        return self._native.totals()

    def take_interval(self) -> Interval:
        """Counters of the steps since the previous call (or since the system was built or its
        state set), and start a new interval: ``steps``, ``duration`` (s), ``rejections``,
        ``newton_iterations``, ``nlgs_sweeps``, ``refactorisations`` (sums),
        ``max_penetration`` (m, the worst step), ``wall_impulse`` (n_walls, 2) and
        ``wall_normal_impulse`` (n_walls,) (N·s/m, impulse of the particles on each wall)."""
        return self._native.take_interval()
