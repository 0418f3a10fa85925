"""Run configuration: one frozen dataclass per TOML section and the top-level :class:`Config`.

A configuration file (docs/configuration.md) has the sections ``[packing]``, ``[box]``,
``[material]``, ``[mesh]``, ``[contact]``, ``[loading]``, ``[solver]``, ``[output]`` and
``[analysis]``; an optional top-level ``preset = "quick"`` means "start from this preset and
override the keys given". Everything is validated when a :class:`Config` is built
(docs/configuration.md): unknown sections and keys, every range, and the cross-checks that need no
packing generation. Every message names the key as written in TOML (``material.nu``), the value and
the allowed range.

Reading and writing::

    cfg = Config.preset("quick")
    cfg = Config.from_toml("run.toml")          # also Config.loads(text), Config.from_dict(d)
    cfg.to_toml("run.toml")                     # also cfg.dumps(), cfg.to_dict()
    cfg2 = cfg.with_overrides({"material.nu": 0.05, "contact.friction": 0.8})
    cfg.get("material.nu"), cfg.hash()

Layering rules (files, :meth:`Config.from_dict` and :meth:`Config.with_overrides`): keys are
merged one by one over the base (the preset, or the section defaults when no preset is named),
with one exception for the packing mode: giving ``packing.particles`` drops ``n``, ``phi0``,
``d_min`` and ``d_max`` of the base, and giving ``packing.n`` or ``packing.phi0`` drops the base's
``particles``. Optional keys are ``None`` when unset; ``None`` values are omitted on write (TOML
has no null), and with :meth:`Config.with_overrides` a ``None`` value unsets a key.

Packing modes (``[packing]``):

* ``n`` and ``phi0`` with neither ``d_min`` nor ``d_max``: the box is ``[box]``, diameters are
  scaled so that the meshed disks fill ``phi0`` of it (the paper's setup);
* ``n``, ``phi0`` and ``d_min`` and/or ``d_max``: the diameters are fixed and the box is derived
  (area: the meshes' Σ A / Φ0) at the aspect ratio ``box.width / box.height``;
  :meth:`Config.resolved_box` gives it without generating the packing;
* ``particles = [[x, y, r], ...]``: explicit disks in the ``[box]``, checked for overlaps and for
  leaving the box; overlaps up to ``packing.overlap_tol`` (default 1e-6) of the smaller radius
  are taken as touching and cleaned (:meth:`Packing.from_particles`).

``phi0`` is the packing fraction of the meshes (the Φ the run starts from, the first ``phi`` of
the series): the meshes' boundary polygons are inscribed in the circles, so the disks are
generated at the slightly higher fraction Φ0 / :func:`~grancd.packing.mesh_area_factor`.

Whether Φ0 can be reached is only known by running the generator (:meth:`Config.make_packing`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import numbers
import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from . import _core
from .dynamics import ContactSystem, SolverParams, WallSpec, box_walls, schema_fields
from .errors import ConfigError, check_range
from .material import NeoHookean
from .mesh import _triangle_range, default_triangles
from .packing import (
    DEFAULT_OVERLAP_TOL,
    MAX_OVERLAP_TOL,
    Packing,
    box_for_diameters,
    mesh_area_factor,
    sample_diameters,
)

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef,import-not-found]

__all__ = [
    "PAPER_FAST_SOLVER",
    "PRESETS",
    "SECTIONS",
    "AnalysisConfig",
    "BoxConfig",
    "Config",
    "ContactConfig",
    "LoadingConfig",
    "MaterialConfig",
    "MeshConfig",
    "OutputConfig",
    "PackingConfig",
]

#: Paper's output cadence: wall travel v·δt between outputs (m), docs/method.md#analyses.
PAPER_OUTPUT_EVERY = 1.14e-4

# ------------------------------------------------------------------------------ upper bounds
# Every count has an upper bound, so that a slip (three zeros too many, a value in the wrong
# unit) is a ConfigError naming the key, not an allocation that fails or a run that never ends.

#: Mesh nodes of all the disks together: the native system holds about 3.5 kB per node
#: (measured: 330 MB for the paper preset's 400 × 233 nodes), so 10^7 nodes need about 35 GB.
MAX_NODES = 10_000_000
#: Outputs of one run: each is a series.csv row and a results.h5 group of about 0.65 kB per disk
#: (the paper preset writes about 10^3); 10^6 outputs of 400 disks would be about 260 GB.
MAX_OUTPUTS = 1_000_000
#: Whole time steps between two outputs (the paper: 32). More is hours of computing per output
#: even for a few disks, most likely output.every, loading.wall_speed and solver.dt in
#: mismatched units.
MAX_STEPS_PER_OUTPUT = 1_000_000

_OUTPUTS_WHY = f"a run writes at most {MAX_OUTPUTS} outputs (grancd.config.MAX_OUTPUTS)"

#: Upper bound and its reason of every integer key, by dotted key (the lower bounds are given
#: where each key is checked).
COUNTS: dict[str, tuple[int, str]] = {
    "packing.n": (
        MAX_NODES // 10,
        f"a disk has >= 10 mesh nodes (8 boundary nodes, 11 triangles), and more than "
        f"{MAX_NODES} nodes need more than 35 GB (grancd.config.MAX_NODES)",
    ),
    "packing.particles": (MAX_NODES // 10, "as packing.n"),
    "packing.seed": (2**63 - 1, "packing.npz stores the seed as a 64-bit signed integer"),
    "mesh.n_boundary": (1024, "1024 boundary nodes already make about 10^5 triangles per disk"),
    "mesh.n_triangles": (
        _triangle_range(1024)[1],
        "the most triangles of good quality for 1024 boundary nodes",
    ),
    "output.frames_every": (MAX_OUTPUTS, _OUTPUTS_WHY),
    "output.checkpoint_every": (MAX_OUTPUTS, _OUTPUTS_WHY),
    "output.threads": (1024, "operating-system threads; beyond the cores they only contend"),
    "analysis.rattler_min_contacts": (
        100,
        "a disk can touch at most π/asin(1/(1 + d_max/d_min)) others: 100 needs d_max/d_min > 30",
    ),
    "analysis.nonaffine_map_phi": (1000, "each entry stores a nodal map in results.h5"),
    # the solver's counts carry their bounds in the native schema
    **{
        f"solver.{spec['name']}": (spec["max"], spec["max_reason"])
        for spec in _core.solver_param_schema()
        if spec["max"] is not None and spec["max_reason"] is not None
    },
}

# ------------------------------------------------------------------------------ value checks


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _num(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = False,
    high_inclusive: bool = False,
) -> float:
    """A finite real number (int or float, not bool or str) in range, as a float."""
    if not _is_number(value):
        parts = []
        if low is not None:
            parts.append(f"{low:g} {'<=' if low_inclusive else '<'} {name}")
        if high is not None:
            parts.append(f"{name} {'<=' if high_inclusive else '<'} {high:g}")
        allowed = "a number" + (": " + " and ".join(parts) if parts else "")
        raise ConfigError(f"invalid value for `{name}`: {value!r} (allowed: {allowed})")
    return check_range(
        name,
        value,
        low=low,
        high=high,
        low_inclusive=low_inclusive,
        high_inclusive=high_inclusive,
    )


def _opt_num(name: str, value: Any, **kw: Any) -> float | None:
    return None if value is None else _num(name, value, **kw)


def _int(name: str, value: Any, *, low: int) -> int:
    """An integer in ``[low, COUNTS[name]]``; the message gives the bound's reason."""
    high, why = COUNTS[name]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        ok = False
    else:
        value = int(value)
        ok = low <= value <= high
    if not ok:
        raise ConfigError(
            f"invalid value for `{name}`: {value!r} (allowed: integer {low} <= {name} <= "
            f"{high}; the upper bound: {why})"
        )
    return int(value)


def _opt_int(name: str, value: Any, *, low: int) -> int | None:
    return None if value is None else _int(name, value, low=low)


def _bool(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"invalid value for `{name}`: {value!r} (allowed: true or false)")
    return bool(value)


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        allowed = " or ".join(f'"{c}"' for c in choices)
        raise ConfigError(f"invalid value for `{name}`: {value!r} (allowed: {allowed})")
    return value


def _plain(value: Any) -> Any:
    """numpy arrays and scalars as plain Python values."""
    return value.tolist() if hasattr(value, "tolist") else value


def _declared(default: Any, unit: str, doc: str) -> Any:
    """A key of a section: its default, SI unit ("—" when dimensionless) and one-line meaning,
    declared once, here (the configuration reference is generated from them; its allowed
    values are what the section's checks accept)."""
    return field(default=default, metadata={"unit": unit, "doc": doc})


class _Section:
    """Mixin of the section dataclasses: validated, coerced fields (``_check``)."""

    _name: ClassVar[str]

    def _set(self, key: str, value: Any) -> None:
        object.__setattr__(self, key, value)

    def _key(self, key: str) -> str:
        return f"{self._name}.{key}"

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        """``{key: value}`` of every field (``None`` for unset optional keys), plain types."""
        return {k: _to_plain(getattr(self, k)) for k in self.keys()}


def _to_plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_to_plain(v) for v in value]
    return value


# ------------------------------------------------------------------------------ sections


@dataclass(frozen=True)
class PackingConfig(_Section):
    """``[packing]``: ``n`` disks whose meshes fill the fraction ``phi0`` (diameters uniform by
    area with d_max/d_min = ``size_ratio``, default 1.5), generated with ``seed``; or explicit
    ``particles`` rows ``[x, y, r]``, whose overlaps up to ``overlap_tol`` of the smaller
    radius are cleaned. See the module docstring for the three modes."""

    _name: ClassVar[str] = "packing"

    n: int | None = _declared(None, "—", "number of disks (with `phi0`; not with `particles`)")
    phi0: float | None = _declared(None, "—", "initial packing fraction Φ0 of the meshed disks")
    size_ratio: float | None = _declared(
        None, "—", "d_max/d_min of the diameters (uniform by area); unset: 1.5"
    )
    seed: int = _declared(1, "—", "seed of the packing generator and of the mesh rotations")
    d_min: float | None = _declared(
        None, "m", "smallest diameter; given, the box is derived from Φ0"
    )
    d_max: float | None = _declared(
        None, "m", "largest diameter; given, the box is derived from Φ0"
    )
    particles: tuple[tuple[float, float, float], ...] | None = _declared(
        None, "m", "explicit disks, rows `[x, y, r]` inside `[box]`"
    )
    overlap_tol: float = _declared(
        DEFAULT_OVERLAP_TOL,
        "—",
        "explicit disks overlapping each other or a wall by at most this × r are cleaned",
    )

    def __post_init__(self) -> None:
        k = self._key
        self._set(
            "overlap_tol",
            _num(
                k("overlap_tol"),
                _plain(self.overlap_tol),
                low=0.0,
                high=MAX_OVERLAP_TOL,
                low_inclusive=True,
                high_inclusive=True,
            ),
        )
        self._set("n", _opt_int(k("n"), _plain(self.n), low=1))
        self._set("phi0", _opt_num(k("phi0"), _plain(self.phi0), low=0.0, high=1.0))
        self._set(
            "size_ratio",
            _opt_num(k("size_ratio"), _plain(self.size_ratio), low=1.0, low_inclusive=True),
        )
        self._set("seed", _int(k("seed"), _plain(self.seed), low=0))
        self._set("d_min", _opt_num(k("d_min"), _plain(self.d_min), low=0.0))
        self._set("d_max", _opt_num(k("d_max"), _plain(self.d_max), low=0.0))
        if self.particles is not None:
            self._set("particles", _check_particles(k("particles"), self.particles))
            for key in ("n", "phi0", "d_min", "d_max"):
                if getattr(self, key) is not None:
                    raise ConfigError(
                        f"invalid value for `{k(key)}`: {getattr(self, key)!r} (allowed: omitted "
                        f"when `{k('particles')}` is given: explicit particles fix the count, "
                        "the sizes and the packing fraction)"
                    )
            return
        for key, allowed in (("n", "integer packing.n >= 1"), ("phi0", "0 < packing.phi0 < 1")):
            if getattr(self, key) is None:
                raise ConfigError(
                    f"missing value for `{k(key)}`: None (allowed: {allowed}; required unless "
                    f"`{k('particles')}` is given)"
                )
        if self.d_min is not None and self.d_max is not None:
            if self.d_max < self.d_min:
                raise ConfigError(
                    f"invalid value for `{k('d_max')}`: {self.d_max!r} (allowed: packing.d_max "
                    f">= packing.d_min = {self.d_min:g})"
                )
            if self.size_ratio is not None and not math.isclose(
                self.d_max / self.d_min, self.size_ratio, rel_tol=1e-12
            ):
                raise ConfigError(
                    f"invalid value for `{k('size_ratio')}`: {self.size_ratio!r} (allowed: "
                    f"packing.d_max / packing.d_min = {self.d_max / self.d_min:g} when both are "
                    "given, or omit it)"
                )

    @property
    def mode(self) -> str:
        """``"particles"`` (explicit disks), ``"derived_box"`` (d_min/d_max given, box derived)
        or ``"box"`` (diameters scaled to fill Φ0 of the ``[box]``)."""
        if self.particles is not None:
            return "particles"
        if self.d_min is not None or self.d_max is not None:
            return "derived_box"
        return "box"

    @property
    def resolved_size_ratio(self) -> float:
        """d_max/d_min of the distribution: ``size_ratio``, or d_max/d_min when both diameters
        are given, else 1.5."""
        if self.size_ratio is not None:
            return self.size_ratio
        if self.d_min is not None and self.d_max is not None:
            return self.d_max / self.d_min
        return 1.5


def _check_particles(name: str, value: Any) -> tuple[tuple[float, float, float], ...]:
    value = _plain(value)
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) == 0:
        raise ConfigError(
            f"invalid value for `{name}`: {value!r} (allowed: a non-empty list of rows [x, y, r])"
        )
    high, why = COUNTS[name]
    if len(value) > high:
        raise ConfigError(
            f"invalid value for `{name}`: {len(value)} rows (allowed: at most {high} rows; the "
            f"upper bound: {why})"
        )
    rows = []
    for i, row in enumerate(value):
        row = _plain(row)
        if (
            isinstance(row, (str, bytes))
            or not hasattr(row, "__len__")
            or len(row) != 3
            or not all(_is_number(v) and math.isfinite(v) for v in row)
        ):
            raise ConfigError(
                f"invalid value for `{name}[{i}]`: {row!r} (allowed: a row [x, y, r] of three "
                "finite numbers)"
            )
        x, y, r = (float(v) for v in row)
        if not r > 0.0:
            raise ConfigError(
                f"invalid value for `{name}[{i}]`: {row!r} (allowed: radius r > 0 in [x, y, r])"
            )
        rows.append((x, y, r))
    return tuple(rows)


@dataclass(frozen=True)
class BoxConfig(_Section):
    """``[box]``: the box [0, width] × [0, height] (m). When the packing derives its box
    (``packing.d_min``/``d_max`` given) only the aspect ratio width/height is used."""

    _name: ClassVar[str] = "box"

    width: float = _declared(
        0.42, "m", "box width (only its ratio to `height` when the box is derived)"
    )
    height: float = _declared(
        0.51, "m", "box height (only the aspect ratio when the box is derived)"
    )

    def __post_init__(self) -> None:
        self._set("width", _num(self._key("width"), _plain(self.width), low=0.0))
        self._set("height", _num(self._key("height"), _plain(self.height), low=0.0))

    @property
    def aspect(self) -> float:
        return self.width / self.height


@dataclass(frozen=True)
class MaterialConfig(_Section):
    """``[material]``: neo-Hookean ``E`` (Pa), ``nu``, density ``rho`` (kg/m³), ``element``
    (``"t3"`` or ``"averaged_nodal_j"``) and ``mass`` (``"lumped"`` or ``"consistent"``).

    Calling the section returns the material: ``cfg.material()`` → :class:`NeoHookean`."""

    _name: ClassVar[str] = "material"
    ELEMENTS: ClassVar[tuple[str, ...]] = ("t3", "averaged_nodal_j")
    MASSES: ClassVar[tuple[str, ...]] = ("lumped", "consistent")

    E: float = _declared(0.45e6, "Pa", "Young's modulus of the neo-Hookean law")
    nu: float = _declared(0.34, "—", "Poisson's ratio (3D value, plane strain)")
    rho: float = _declared(1180.0, "kg/m³", "mass density")
    element: str = _declared("t3", "—", "finite element: plain T3 or the averaged-nodal-J T3")
    mass: str = _declared("lumped", "—", "mass matrix: row-sum lumped or consistent")

    def __post_init__(self) -> None:
        k = self._key
        self._set("E", _num(k("E"), _plain(self.E), low=0.0))
        self._set("nu", _num(k("nu"), _plain(self.nu), low=-1.0, high=0.5))
        self._set("rho", _num(k("rho"), _plain(self.rho), low=0.0))
        self._set("element", _choice(k("element"), self.element, self.ELEMENTS))
        self._set("mass", _choice(k("mass"), self.mass, self.MASSES))

    def neo_hookean(self) -> NeoHookean:
        return NeoHookean(E=self.E, nu=self.nu)

    def __call__(self) -> NeoHookean:
        return self.neo_hookean()

    @property
    def E_star(self) -> float:
        """Plane-strain modulus E/(1 − ν²)."""
        return self.E / (1.0 - self.nu**2)


@dataclass(frozen=True)
class MeshConfig(_Section):
    """``[mesh]``: boundary nodes per disk and triangles per disk (default
    :func:`~grancd.mesh.default_triangles`)."""

    _name: ClassVar[str] = "mesh"

    n_boundary: int = _declared(64, "—", "boundary nodes per disk")
    n_triangles: int | None = _declared(
        None, "—", "triangles per disk; unset: the mesher's default for n_boundary"
    )

    def __post_init__(self) -> None:
        k = self._key
        nb = _int(k("n_boundary"), _plain(self.n_boundary), low=8)
        self._set("n_boundary", nb)
        nt = _opt_int(k("n_triangles"), _plain(self.n_triangles), low=1)
        if nt is not None:
            lo, hi = _triangle_range(nb)
            if not lo <= nt <= hi:
                raise ConfigError(
                    f"invalid value for `{k('n_triangles')}`: {nt!r} (allowed: {lo} <= "
                    f"mesh.n_triangles <= {hi} for mesh.n_boundary = {nb}, the counts reachable "
                    f"with good quality; default {default_triangles(nb)})"
                )
        self._set("n_triangles", nt)

    @property
    def resolved_n_triangles(self) -> int:
        return default_triangles(self.n_boundary) if self.n_triangles is None else self.n_triangles

    @property
    def area_fraction(self) -> float:
        """Area of a meshed disk over the disk's (:func:`~grancd.packing.mesh_area_factor`: the
        inscribed polygon of the boundary nodes)."""
        return mesh_area_factor(self.n_boundary)

    @property
    def nodes_per_disk(self) -> int:
        """Nodes of one disk mesh: the boundary ones and (n_triangles − n_boundary + 2) / 2
        interior ones (one more if that is odd), by Euler's formula."""
        nb = self.n_boundary
        return nb + (self.resolved_n_triangles - nb + 3) // 2


def _contact_config_class() -> type:
    """``ContactConfig`` from the native schema (``_core.contact_param_schema``): its keys,
    defaults, units and ranges are the core's, where they are declared once."""
    fields, block = schema_fields(_core.contact_param_schema())

    def __post_init__(self: Any) -> None:
        for f in dataclasses.fields(self):
            key = self._key(f.name)
            self._set(f.name, _coerce_value(key, f.default, _plain(getattr(self, f.name))))
        _core.check_contact_params(self.to_dict())

    doc = (
        "``[contact]``: the Coulomb coefficients between particles and against the walls of "
        "the box (walls are frictionless in the paper), generated from the native schema "
        "(the core checks the ranges).\n\n" + block
    )
    cls = dataclasses.make_dataclass(
        "ContactConfig",
        fields,
        bases=(_Section,),
        frozen=True,
        namespace={"_name": "contact", "__post_init__": __post_init__, "__doc__": doc},
    )
    cls.__module__ = __name__
    return cls


if TYPE_CHECKING:
    from ._param_types import ContactConfig
else:
    ContactConfig = _contact_config_class()


@dataclass(frozen=True)
class LoadingConfig(_Section):
    """``[loading]``: the top wall moves down at ``wall_speed`` (m/s) until the first of the
    given stop criteria is met: ``stop_phi`` (packing fraction from deformed areas),
    ``stop_strain`` (ε = −ln(1 − ΔL/L)) or ``stop_wall_displacement`` (ΔL, m). At least one is
    required. ``max_strain`` is a guard: a run that reaches ε = ``max_strain`` without meeting
    its stop criteria ends with status ``failed`` (:class:`~grancd.simulation.StopNotReached`).

    Why the default ε = 1 (the box at e⁻¹ ≈ 37 % of its height): the box keeps its width, so
    Φ = Φ0 e^ε ⟨J⟩ exactly, ⟨J⟩ being the particles' area over their initial area. A preset
    reaches its stop_phi before ε = 1 unless ⟨J⟩ < stop_phi / (Φ0 e), i.e. unless its particles
    lost more than half their area (0.44 paper and smoke, 0.47 quick): far past inverted
    elements. The presets stop at ε = 0.19 (smoke) and 0.33 (quick); the paper preset is at
    Φ = 0.885 by ε = 0.12."""

    _name: ClassVar[str] = "loading"
    STOPS: ClassVar[tuple[str, ...]] = ("stop_phi", "stop_strain", "stop_wall_displacement")

    wall_speed: float = _declared(0.035, "m/s", "speed of the top wall (moving down)")
    stop_phi: float | None = _declared(None, "—", "stop when Φ reaches this")
    stop_strain: float | None = _declared(
        None, "—", "stop when the cumulative strain −ln(H/H0) reaches this"
    )
    stop_wall_displacement: float | None = _declared(
        None, "m", "stop when the top wall has moved this far"
    )
    max_strain: float = _declared(
        1.0, "—", "a run still short of its stop criteria at this strain fails"
    )

    def __post_init__(self) -> None:
        k = self._key
        self._set("wall_speed", _num(k("wall_speed"), _plain(self.wall_speed), low=0.0))
        self._set("stop_phi", _opt_num(k("stop_phi"), _plain(self.stop_phi), low=0.0, high=1.0))
        self._set("stop_strain", _opt_num(k("stop_strain"), _plain(self.stop_strain), low=0.0))
        self._set(
            "stop_wall_displacement",
            _opt_num(k("stop_wall_displacement"), _plain(self.stop_wall_displacement), low=0.0),
        )
        self._set("max_strain", _num(k("max_strain"), _plain(self.max_strain), low=0.0))
        if all(getattr(self, s) is None for s in self.STOPS):
            raise ConfigError(
                "missing stop criterion in [loading]: `loading.stop_phi`, `loading.stop_strain` "
                "and `loading.stop_wall_displacement` are all None (allowed: at least one of "
                "them, e.g. loading.stop_phi = 0.97)"
            )

    def check_stop_phi(self, phi_initial: float) -> None:
        """Raise :class:`ConfigError` unless ``stop_phi`` (if set) is above ``phi_initial``, the
        packing fraction of the meshed disks at the start (a run would end at its first output)."""
        if self.stop_phi is not None and not self.stop_phi > phi_initial:
            raise ConfigError(
                f"invalid value for `loading.stop_phi`: {self.stop_phi!r} (allowed: "
                f"loading.stop_phi > {phi_initial:.6f}, the initial packing fraction of the "
                "meshed disks)"
            )


@dataclass(frozen=True)
class OutputConfig(_Section):
    """``[output]``: an output every ``every`` m of wall travel (the paper's 1.14e-4 m; taken as
    the nearest whole number of time steps, see :meth:`Config.steps_per_output`), VTU
    ``frames`` every ``frames_every`` outputs, a checkpoint every ``checkpoint_every`` outputs,
    ``threads`` worker threads (0 = all cores)."""

    _name: ClassVar[str] = "output"

    every: float = _declared(
        PAPER_OUTPUT_EVERY, "m", "wall travel between outputs (rounded to whole steps)"
    )
    frames: bool = _declared(True, "—", "write VTU frames and frames.pvd")
    frames_every: int = _declared(1, "outputs", "a frame every this many outputs")
    checkpoint_every: int = _declared(10, "outputs", "a checkpoint every this many outputs")
    threads: int = _declared(0, "—", "native worker threads; 0: all cores")

    def __post_init__(self) -> None:
        k = self._key
        self._set("every", _num(k("every"), _plain(self.every), low=0.0))
        self._set("frames", _bool(k("frames"), self.frames))
        self._set("frames_every", _int(k("frames_every"), _plain(self.frames_every), low=1))
        self._set(
            "checkpoint_every", _int(k("checkpoint_every"), _plain(self.checkpoint_every), low=1)
        )
        self._set("threads", _int(k("threads"), _plain(self.threads), low=0))


@dataclass(frozen=True)
class AnalysisConfig(_Section):
    """``[analysis]``: jamming threshold s_J on ⟨σ_yy⟩/E* and the rattler rule for Z*:
    particles with fewer than ``rattler_min_contacts`` force-bearing contacts with non-rattler
    particles and walls are removed iteratively (:func:`grancd.observe.rattlers`); ``None``
    means 3 if ``contact.friction == 0`` else 2."""

    _name: ClassVar[str] = "analysis"

    jamming_threshold: float = _declared(
        1e-5, "—", "s_J on ⟨σ_yy⟩/E* that defines the jamming point"
    )
    rattler_min_contacts: int | None = _declared(
        None, "—", "rattler rule for Z*; unset: 3 if μ_f = 0 else 2"
    )
    #: Packing fractions at which the nodal map of the non-affine displacement is stored
    #: (results.h5, the first output at or beyond each).
    nonaffine_map_phi: tuple[float, ...] = _declared(
        (0.91,), "—", "Φ at which the nodal non-affine map is stored"
    )

    def __post_init__(self) -> None:
        k = self._key
        self._set(
            "jamming_threshold",
            _num(k("jamming_threshold"), _plain(self.jamming_threshold), low=0.0),
        )
        self._set(
            "rattler_min_contacts",
            _opt_int(k("rattler_min_contacts"), _plain(self.rattler_min_contacts), low=0),
        )
        raw = self.nonaffine_map_phi
        if not isinstance(raw, (list, tuple)):
            raise ConfigError(
                f"invalid value for `{k('nonaffine_map_phi')}`: {raw!r} "
                "(allowed: a list of packing fractions in (0, 1))"
            )
        high, why = COUNTS[k("nonaffine_map_phi")]
        if len(raw) > high:
            raise ConfigError(
                f"invalid value for `{k('nonaffine_map_phi')}`: a list of {len(raw)} (allowed: "
                f"at most {high} packing fractions; the upper bound: {why})"
            )
        self._set(
            "nonaffine_map_phi",
            tuple(_num(k("nonaffine_map_phi"), _plain(x), low=0.0, high=1.0) for x in raw),
        )


# ------------------------------------------------------------------------------ solver section


def _coerce_solver(params: SolverParams | Mapping[str, Any]) -> SolverParams:
    """Type-check and coerce the ``[solver]`` values by the type of each field's default (int
    values of float fields become floats, so TOML ``dt = 1`` equals ``dt = 1.0``); unknown keys
    are errors. Ranges are checked by the native core (:func:`_native_check`)."""
    fields = {f.name: f for f in dataclasses.fields(SolverParams)}
    if isinstance(params, SolverParams):
        values = {name: getattr(params, name) for name in fields}
    else:
        values = dict(params)
        for key, value in values.items():
            if key not in fields:
                raise _unknown_key("solver", key, value, tuple(fields))
    return SolverParams(
        **{
            # every SolverParams field has a plain default
            name: _coerce_value(f"solver.{name}", fields[name].default, _plain(value))
            for name, value in values.items()
        }
    )


def _coerce_value(key: str, default: Any, value: Any) -> Any:
    """Type-check ``value`` of ``key`` by the type of its default (an int for a float key
    becomes a float)."""
    if isinstance(default, bool):
        return _bool(key, value)
    if isinstance(default, int):
        return _int(key, value, low=0)
    if isinstance(default, float):
        return _num(key, value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"invalid value for `{key}`: {value!r} (allowed: a string)")
        return value
    if isinstance(default, tuple):
        if (
            isinstance(value, (str, bytes))
            or not hasattr(value, "__len__")
            or len(value) != len(default)
            or not all(_is_number(v) and math.isfinite(v) for v in value)
        ):
            raise ConfigError(
                f"invalid value for `{key}`: {value!r} (allowed: a list of {len(default)} "
                "finite numbers)"
            )
        return tuple(float(v) for v in value)
    return value  # pragma: no cover - a new kind in the native schema


@functools.lru_cache(maxsize=256)
def _native_check(params: SolverParams) -> None:
    """Validate the solver parameters with the native core (the single source of their kinds,
    spellings and ranges); raises the core's :class:`ConfigError`, which names the key as
    ``solver.<name>``. No simulation is built."""
    from . import _core

    _core.check_solver_params(params.to_dict())


# ------------------------------------------------------------------------------ TOML writing

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def _toml_value(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        x = float(value)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)  # shortest repr: round-trips exactly, always has "." or "e"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # JSON escapes are valid TOML escapes
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, (list, tuple)) for v in value):
            rows = "".join(f"    {_toml_value(v)},\n" for v in value)
            return f"[\n{rows}]"
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} ({type(value).__name__}) as TOML")


#: Keys added after runs were made and kept, with the value that reproduces those runs: a
#: configuration with that value hashes as if the key did not exist (:meth:`Config.hash`).
HASH_OMITS_AT: dict[str, Any] = {
    "solver.reversed_start": False,
    "solver.dt_regrow": "steps",
    "solver.concave_vertex_turn": 0.0,
}

#: First line of a configuration written by grancd.
_HEADER = "# grancd configuration\n"


def _dump_tables(data: Mapping[str, Mapping[str, Any]], header: str = "") -> str:
    out = [header] if header else []
    for section, table in data.items():
        out.append(f"[{_toml_key(section)}]")
        out.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items() if v is not None)
        out.append("")
    return "\n".join(out)


# ------------------------------------------------------------------------------ Config

_SECTION_TYPES: dict[str, type[_Section]] = {
    "packing": PackingConfig,
    "box": BoxConfig,
    "material": MaterialConfig,
    "mesh": MeshConfig,
    "contact": ContactConfig,
    "loading": LoadingConfig,
    "output": OutputConfig,
    "analysis": AnalysisConfig,
}

#: Section names in file order.
SECTIONS: tuple[str, ...] = (
    "packing",
    "box",
    "material",
    "mesh",
    "contact",
    "loading",
    "solver",
    "output",
    "analysis",
)

_PACKING_SIZE_KEYS = ("n", "phi0", "d_min", "d_max")


def _section_keys(section: str) -> tuple[str, ...]:
    if section == "solver":
        return tuple(f.name for f in dataclasses.fields(SolverParams))
    return _SECTION_TYPES[section].keys()


def _unknown_key(section: str, key: str, value: Any, allowed: tuple[str, ...]) -> ConfigError:
    return ConfigError(
        f"unknown key `{section}.{key}` = {value!r} (allowed keys in [{section}]: "
        f"{', '.join(allowed)})"
    )


def _unknown_section(name: str, value: Any) -> ConfigError:
    what = "section" if isinstance(value, Mapping) else "key"
    return ConfigError(
        f"unknown {what} `{name}` = {value!r} (allowed: the sections {', '.join(SECTIONS)} and "
        "the top-level key `preset`)"
    )


def _overlay(
    base: dict[str, dict[str, Any]], overlay: Mapping[str, Any]
) -> dict[str, dict[str, Any]]:
    """Merge ``overlay`` ({section: {key: value}}) into a copy of ``base`` key by key, checking
    section and key names; applies the packing-mode rule of the module docstring."""
    merged = {s: dict(t) for s, t in base.items()}
    for section, table in overlay.items():
        if section not in SECTIONS or not isinstance(table, Mapping):
            if section in SECTIONS:
                raise ConfigError(
                    f"invalid value for `{section}`: {table!r} (allowed: a table [{section}] of "
                    f"keys {', '.join(_section_keys(section))})"
                )
            raise _unknown_section(section, table)
        allowed = _section_keys(section)
        for key, value in table.items():
            if key not in allowed:
                raise _unknown_key(section, key, value, allowed)
        target = merged.setdefault(section, {})
        if section == "packing":
            if table.get("particles") is not None:
                for key in _PACKING_SIZE_KEYS:
                    if key not in table:
                        target[key] = None
            elif any(table.get(key) is not None for key in ("n", "phi0")):
                if "particles" not in table:
                    target["particles"] = None
        target.update(table)
    return merged


def _rename_packing_keys(err: ConfigError) -> ConfigError:
    """Re-key messages of :class:`Packing` (``phi0``, ``particles``…) as TOML keys."""
    msg = str(err)
    for key in ("n", "phi0", "size_ratio", "d_min", "d_max", "seed", "particles", "overlap_tol"):
        msg = msg.replace(f"`{key}`", f"`packing.{key}`")
    new = ConfigError(msg)
    for attr, value in vars(err).items():
        setattr(new, attr, value)
    return new


@dataclass(frozen=True)
class Config:
    """A complete, validated run configuration (docs/configuration.md).

    Sections: :attr:`packing`, :attr:`box`, :attr:`material` (callable: ``cfg.material()`` is
    the :class:`NeoHookean`), :attr:`mesh`, :attr:`contact`, :attr:`loading`, :attr:`solver`
    (a :class:`~grancd.SolverParams`), :attr:`output`, :attr:`analysis`. Sections may be given
    as dicts. ``Config()`` alone is invalid (``[packing]`` needs ``n`` and ``phi0`` or
    ``particles``, ``[loading]`` a stop criterion); start from :meth:`preset`.
    """

    packing: PackingConfig = field(default_factory=PackingConfig)
    box: BoxConfig = field(default_factory=BoxConfig)
    material: MaterialConfig = field(default_factory=MaterialConfig)
    mesh: MeshConfig = field(default_factory=MeshConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    loading: LoadingConfig = field(default_factory=LoadingConfig)
    solver: SolverParams = field(default_factory=SolverParams)
    output: OutputConfig = field(default_factory=OutputConfig)
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)

    def __post_init__(self) -> None:
        for name, cls in _SECTION_TYPES.items():
            value = getattr(self, name)
            if isinstance(value, Mapping):
                object.__setattr__(self, name, _section_from_mapping(name, value))
            elif not isinstance(value, cls):
                raise ConfigError(
                    f"invalid value for `{name}`: {value!r} (allowed: a {cls.__name__} or a "
                    "mapping of its keys)"
                )
        solver = self.solver
        if not isinstance(solver, (SolverParams, Mapping)):
            raise ConfigError(
                f"invalid value for `solver`: {solver!r} (allowed: a SolverParams or a mapping "
                "of its keys)"
            )
        object.__setattr__(self, "solver", _coerce_solver(solver))
        self.validate()

    # ------------------------------------------------------------------ validation

    def validate(self) -> Config:
        """Cross-section checks (the sections check themselves when built) and the native check
        of ``[solver]``; returns ``self``. Run on construction."""
        _native_check(self.solver)
        explicit = self._explicit_packing() if self.packing.mode == "particles" else None
        n = self.packing.n if explicit is None else explicit.n
        assert n is not None
        height = self._checked_box()[1]
        self._check_mesh_size(n)
        self.loading.check_stop_phi(self.initial_phi())
        self._check_stops(height)
        self._check_output_counts(height)
        return self

    def initial_phi(self) -> float:
        """Packing fraction of the meshed initial packing, what output 0 measures: ``packing.phi0``
        for a generated packing (Φ0 is the meshes' Φ), and for explicit particles their disks' Φ
        times the meshed share of a disk's area (:attr:`MeshConfig.area_fraction`)."""
        p = self.packing
        if p.particles is None:
            assert p.phi0 is not None
            return p.phi0
        r = np.array([row[2] for row in p.particles])
        phi_disks = float(np.pi * np.sum(r**2) / (self.box.width * self.box.height))
        return phi_disks * self.mesh.area_fraction

    def _checked_box(self) -> tuple[float, float]:
        width, height = self.resolved_box()
        if not (0.0 < width < math.inf and 0.0 < height < math.inf):
            p = self.packing
            raise ConfigError(
                f"invalid derived box {width!r} x {height!r} m from `packing.d_min` = "
                f"{p.d_min!r}, `packing.d_max` = {p.d_max!r} and `box.width` / `box.height` = "
                f"{self.box.width!r} / {self.box.height!r} (allowed: diameters and an aspect "
                "ratio that give a box of finite, positive size)"
            )
        return width, height

    def _check_mesh_size(self, n: int) -> None:
        nodes = n * self.mesh.nodes_per_disk
        if nodes > MAX_NODES:
            key = "packing.particles" if self.packing.mode == "particles" else "packing.n"
            raise ConfigError(
                f"invalid value for `{key}`: {n} disks (allowed: at most "
                f"{MAX_NODES // self.mesh.nodes_per_disk} disks of {self.mesh.nodes_per_disk} "
                f"mesh nodes (mesh.n_boundary = {self.mesh.n_boundary}, mesh.n_triangles = "
                f"{self.mesh.resolved_n_triangles}): at most {MAX_NODES} nodes, about 35 GB)"
            )

    def _check_stops(self, height: float) -> None:
        """stop_wall_displacement inside the box; without stop_phi, a strain criterion that
        max_strain lets the run reach."""
        loading = self.loading
        stop_phi, swd = loading.stop_phi, loading.stop_wall_displacement
        if swd is not None and not swd < height:
            where = "derived box height" if self.box_is_derived else "box.height"
            raise ConfigError(
                f"invalid value for `loading.stop_wall_displacement`: {swd!r} (allowed: 0 < "
                f"loading.stop_wall_displacement < {height:g} = {where})"
            )
        strains = [loading.stop_strain, None if swd is None else -math.log1p(-swd / height)]
        first = min(s for s in strains if s is not None) if stop_phi is None else 0.0
        if first > loading.max_strain:
            raise ConfigError(
                f"invalid value for `loading.max_strain`: {loading.max_strain!r} (allowed: "
                f"loading.max_strain >= {first:g}, the strain of the first stop criterion; the "
                "run would end at max_strain before meeting it)"
            )

    def _check_output_counts(self, height: float) -> None:
        """At most MAX_STEPS_PER_OUTPUT steps between outputs and MAX_OUTPUTS outputs up to
        the first strain limit (stop_strain, stop_wall_displacement or max_strain)."""
        every = self.output.every
        step_travel = self.loading.wall_speed * self.solver.dt
        if not every / step_travel <= MAX_STEPS_PER_OUTPUT:
            raise ConfigError(
                f"invalid value for `output.every`: {every!r} (allowed: output.every <= "
                f"{MAX_STEPS_PER_OUTPUT * step_travel:g} m, {MAX_STEPS_PER_OUTPUT} time steps of "
                f"loading.wall_speed × solver.dt = {step_travel:g} m)"
            )
        loading = self.loading
        strain = min(s for s in (loading.stop_strain, loading.max_strain) if s is not None)
        travel = -height * math.expm1(-strain)
        if loading.stop_wall_displacement is not None:
            travel = min(travel, loading.stop_wall_displacement)
        per_output = self.steps_per_output() * step_travel
        if travel / per_output > MAX_OUTPUTS:
            raise ConfigError(
                f"invalid value for `output.every`: {every!r} (allowed: output.every >= "
                f"{travel / MAX_OUTPUTS:g} m: at most {MAX_OUTPUTS} outputs over the run's "
                f"{travel:g} m of wall travel, to loading.max_strain or the stop criteria)"
            )

    def _explicit_packing(self) -> Packing:
        assert self.packing.particles is not None
        try:
            p = Packing.from_particles(
                self.packing.particles,
                (self.box.width, self.box.height),
                overlap_tol=self.packing.overlap_tol,
            )
        except ConfigError as err:
            raise _rename_packing_keys(err) from None
        return dataclasses.replace(p, seed=self.packing.seed)

    # ------------------------------------------------------------------ presets

    @classmethod
    def presets(cls) -> tuple[str, ...]:
        """Names accepted by :meth:`preset`."""
        return tuple(PRESETS)

    @classmethod
    def preset(cls, name: str) -> Config:
        """A named configuration: ``"paper"`` (the study's setup), ``"paper-fast"`` (the same
        with θ = 0.55 and twice the step, validated against it), ``"quick"`` (≈ 50 disks,
        minutes on a laptop) or ``"smoke"`` (16 disks, seconds; end-to-end tests)."""
        try:
            factory = PRESETS[name]
        except (KeyError, TypeError):
            raise ConfigError(
                f"unknown preset `preset` = {name!r} (allowed: {', '.join(PRESETS)})"
            ) from None
        return factory()

    # ------------------------------------------------------------------ reading

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Config:
        """From ``{section: {key: value}}`` (as read from TOML), optionally with a top-level
        ``preset`` to start from; otherwise missing keys take the section defaults."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"invalid configuration: {data!r} (allowed: a mapping of sections)")
        data = dict(data)
        preset = data.pop("preset", None)
        if preset is not None:
            if not isinstance(preset, str):
                raise ConfigError(
                    f"invalid value for `preset`: {preset!r} (allowed: {', '.join(PRESETS)})"
                )
            base = _preset_tables(preset)
        else:
            base = {s: {} for s in SECTIONS}
        return cls._from_full_dict(_overlay(base, data))

    @classmethod
    def loads(cls, text: str) -> Config:
        """From TOML text."""
        try:
            data = _toml.loads(text)
        except _toml.TOMLDecodeError as err:
            raise ConfigError(f"invalid TOML: {err}") from None
        return cls.from_dict(data)

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Config:
        """From a TOML file (a file that cannot be read is a :class:`ConfigError` too)."""
        try:
            with open(path, "rb") as fh:
                raw = fh.read()
        except OSError as err:
            raise ConfigError(
                f"invalid configuration file {os.fspath(path)!r}: {err.strerror or err} "
                "(allowed: a readable TOML file)"
            ) from None
        try:
            data = _toml.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, _toml.TOMLDecodeError) as err:
            raise ConfigError(f"invalid TOML in {os.fspath(path)}: {err}") from None
        return cls.from_dict(data)

    @classmethod
    def _from_full_dict(cls, d: Mapping[str, Mapping[str, Any]]) -> Config:
        kwargs: dict[str, Any] = {}
        for section in SECTIONS:
            table = dict(d.get(section, {}))
            if section == "solver":
                kwargs[section] = _coerce_solver(table)
            else:
                kwargs[section] = _SECTION_TYPES[section](**table)
        return cls(**kwargs)

    # ------------------------------------------------------------------ writing

    def _full_dict(self) -> dict[str, dict[str, Any]]:
        d: dict[str, dict[str, Any]] = {}
        for section in SECTIONS:
            obj = getattr(self, section)
            if section == "solver":
                d[section] = {k: _to_plain(v) for k, v in obj.to_dict().items()}
            else:
                d[section] = obj.to_dict()
        return d

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """``{section: {key: value}}`` with plain Python values, unset (``None``) keys omitted;
        ``Config.from_dict(cfg.to_dict()) == cfg``."""
        return {
            s: {k: v for k, v in t.items() if v is not None} for s, t in self._full_dict().items()
        }

    def dumps(self) -> str:
        """Canonical TOML text (fixed section and key order, floats by ``repr`` so they
        round-trip exactly); ``Config.loads(cfg.dumps()) == cfg``."""
        return _dump_tables(self._full_dict(), _HEADER)

    def to_toml(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`dumps` to ``path``."""
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(self.dumps())

    # ------------------------------------------------------------------ access and overrides

    def get(self, key: str) -> Any:
        """The value of a dotted key, e.g. ``cfg.get("material.nu")``, or a whole section
        (``cfg.get("solver")``)."""
        section, _, name = key.partition(".")
        if section not in SECTIONS:
            raise _unknown_section(section, None)
        obj = getattr(self, section)
        if not name:
            return obj
        if name not in _section_keys(section):
            raise _unknown_key(section, name, None, _section_keys(section))
        return getattr(obj, name)

    def with_overrides(self, overrides: Mapping[str, Any]) -> Config:
        """A new, validated Config with dotted keys replaced, e.g.
        ``{"material.nu": 0.05, "contact.friction": 0.8}``; a ``None`` value unsets an optional
        key. Section-level values (``{"solver": {...}}``) are merged key by key."""
        overlay: dict[str, Any] = {}
        for key, value in overrides.items():
            if not isinstance(key, str):
                raise ConfigError(f"invalid override key {key!r} (allowed: `section.key`)")
            section, _, name = key.partition(".")
            if not name:
                if not isinstance(value, Mapping):
                    raise ConfigError(
                        f"invalid override `{key}` = {value!r} (allowed: dotted keys "
                        "`section.key`, or a section with a mapping of keys)"
                    )
                overlay.setdefault(section, {}).update(value)
                continue
            if section in SECTIONS and "." in name:
                raise _unknown_key(section, name, value, _section_keys(section))
            overlay.setdefault(section, {})[name] = value
        return self._from_full_dict(_overlay(self._full_dict(), overlay))

    def replace(self, key: str, value: Any) -> Config:
        """``self.with_overrides({key: value})``."""
        return self.with_overrides({key: value})

    # ------------------------------------------------------------------ derived values

    def build_system(self, packing: Packing) -> ContactSystem:
        """The native contact system of this configuration for ``packing`` (meshed disks, material,
        walls, friction, solver parameters), at rest in its initial state."""
        return ContactSystem(
            packing.meshes(self.mesh.n_boundary, self.mesh.n_triangles),
            self.material(),
            self.material.rho,
            self.walls(packing.box),
            self.contact.friction,
            self.solver,
            element=self.material.element,
            mass=self.material.mass,
        )

    def steps_per_output(self) -> int:
        """Whole time steps between outputs: ``round(output.every / (wall_speed · dt))``, at
        least 1. Outputs never shorten a step (a shortened step would need its own iteration
        matrices and would be an atypical sample); the wall travel actually reached is what the
        series records."""
        steps = self.output.every / (self.loading.wall_speed * self.solver.dt)
        return max(1, round(steps))

    def resolved(self) -> Config:
        """The same run with every default made explicit (``mesh.n_triangles``,
        ``packing.size_ratio``, ``analysis.rattler_min_contacts``): what a run directory
        records. Equal configurations resolve to equal configs."""
        over: dict[str, Any] = {
            "mesh.n_triangles": self.mesh.resolved_n_triangles,
            "analysis.rattler_min_contacts": self.rattler_min_contacts,
        }
        if self.packing.mode != "particles":
            both = self.packing.d_min is not None and self.packing.d_max is not None
            if not both:
                over["packing.size_ratio"] = self.packing.resolved_size_ratio
        return self.with_overrides(over)

    def hash(self) -> str:
        """First 16 hex digits of the sha256 of the canonical TOML of :meth:`resolved`, without
        the keys of :data:`HASH_OMITS_AT` that have their listed value: a key added later, at
        the value that reproduces the runs made before it, leaves their hashes (the names of
        their points and checkpoints) as they were."""
        table = self.resolved()._full_dict()
        for key, value in HASH_OMITS_AT.items():
            section, _, name = key.partition(".")
            if table[section].get(name) == value:
                del table[section][name]
        text = _dump_tables(table, _HEADER)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]

    @property
    def rattler_min_contacts(self) -> int:
        """The rattler rule in effect: ``analysis.rattler_min_contacts``, else 3 for
        frictionless particles and 2 otherwise (contacts with walls included)."""
        k = self.analysis.rattler_min_contacts
        if k is not None:
            return k
        return 3 if self.contact.friction == 0.0 else 2

    @property
    def box_is_derived(self) -> bool:
        """True if the box is derived from fixed diameters (``packing.d_min``/``d_max``)."""
        return self.packing.mode == "derived_box"

    def resolved_box(self) -> tuple[float, float]:
        """(width, height) of the box the packing will have, m. For a derived box it repeats
        the computation of :meth:`Packing.generate` (same random diameters, area of the meshes
        over Φ0, aspect ``box.width / box.height``) without placing the disks."""
        p = self.packing
        if p.mode != "derived_box":
            return (self.box.width, self.box.height)
        assert p.n is not None and p.phi0 is not None
        d_min, d_max = p.d_min, p.d_max
        if d_min is None:
            assert d_max is not None
            d_min = d_max / p.resolved_size_ratio
        elif d_max is None:
            d_max = d_min * p.resolved_size_ratio
        rng = np.random.default_rng(p.seed)
        diam = sample_diameters(p.n, d_min, d_max, rng)
        factor = mesh_area_factor(self.mesh.n_boundary, self.mesh.n_triangles)
        return box_for_diameters(diam, p.phi0, self.box.aspect, factor)

    def make_packing(self, max_time: float = 300.0) -> Packing:
        """The initial packing: generated (:meth:`Packing.generate` with Φ0 for the meshes of
        ``[mesh]``; it raises :class:`ConfigError` if Φ0 cannot be reached) or the explicit
        particles, cleaned within ``packing.overlap_tol`` (with ``packing.seed`` for the mesh
        rotations)."""
        p = self.packing
        if p.mode == "particles":
            return self._explicit_packing()
        assert p.n is not None and p.phi0 is not None
        both = p.d_min is not None and p.d_max is not None
        kwargs: dict[str, Any] = {
            "n": p.n,
            "phi0": p.phi0,
            "size_ratio": None if both else p.resolved_size_ratio,
            "seed": p.seed,
            "max_time": max_time,
            "n_boundary": self.mesh.n_boundary,
            "n_triangles": self.mesh.n_triangles,
        }
        if p.mode == "derived_box":
            kwargs.update(d_min=p.d_min, d_max=p.d_max, aspect=self.box.aspect)
        else:
            kwargs["box"] = (self.box.width, self.box.height)
        try:
            return Packing.generate(**kwargs)
        except ConfigError as err:
            raise _rename_packing_keys(err) from None

    def walls(self, box: tuple[float, float] | None = None) -> list[WallSpec]:
        """The four walls (bottom, top moving down at ``loading.wall_speed``, left, right) of
        ``box`` (default :meth:`resolved_box`) with ``contact.wall_friction``."""
        w, h = self.resolved_box() if box is None else box
        return box_walls(w, h, self.loading.wall_speed, self.contact.wall_friction)


@functools.lru_cache(maxsize=8)
def _preset_tables(name: str) -> dict[str, dict[str, Any]]:
    """``Config.preset(name)._full_dict()``, built once (``_overlay`` copies the tables)."""
    return Config.preset(name)._full_dict()


def _section_from_mapping(name: str, table: Mapping[str, Any]) -> _Section:
    cls = _SECTION_TYPES[name]
    for key, value in table.items():
        if key not in cls.keys():
            raise _unknown_key(name, key, value, cls.keys())
    return cls(**table)


# ------------------------------------------------------------------------------ presets


def _paper() -> Config:
    """The study's setup (docs/method.md#reference-setup, docs/configuration.md#solver; geometry
    corrected per docs/method.md#reference-setup): 400 disks, d_max/d_min = 1.5, Φ0 = 0.81 in the
    0.42 × 0.51 m box (d_min derived ≈ 0.0192 m), 64 boundary nodes and 400 T3 per disk, h =
    1.0179e-4 s (32 steps per output)."""
    return Config(
        packing=PackingConfig(n=400, phi0=0.81, size_ratio=1.5, seed=1),
        box=BoxConfig(width=0.42, height=0.51),
        material=MaterialConfig(E=0.45e6, nu=0.34, rho=1180.0),
        mesh=MeshConfig(n_boundary=64, n_triangles=400),
        contact=ContactConfig(friction=0.2, wall_friction=0.0),
        loading=LoadingConfig(wall_speed=0.035, stop_phi=0.97),
        solver=SolverParams(dt=1.0179e-4, theta=0.5),
        output=OutputConfig(every=PAPER_OUTPUT_EVERY, frames=True, frames_every=10),
        analysis=AnalysisConfig(jamming_threshold=1e-5),
    )


#: What the ``paper-fast`` preset changes in the paper preset: the slightly dissipative θ = 0.55
#: (it damps the mesh-scale vibrations that θ = ½ leaves ringing past jamming) and twice the
#: paper's step. docs/method.md#fast-paper-preset gives the runs that validate it against the
#: paper preset on the same packings, and where it is not validated.
PAPER_FAST_SOLVER: dict[str, Any] = {"solver.theta": 0.55, "solver.dt": 2.0358e-4}


def _paper_fast() -> Config:
    """The paper preset with :data:`PAPER_FAST_SOLVER`: the same packing, meshes, material,
    loading and outputs (an output is 16 steps instead of 32, at the same wall travel). It takes
    about half the Newton iterations and contact sweeps, and on the packings it was checked on
    σ_yy/E*(Φ), Z(Φ) and Φ_J stay within the speed criteria of the paper preset
    (docs/method.md#fast-paper-preset)."""
    return _paper().with_overrides(PAPER_FAST_SOLVER)


def _quick() -> Config:
    """≈ 50 disks (d_min = 0.02 m, box derived at the paper's aspect ratio, ≈ 0.165 × 0.20 m),
    Φ0 = 0.72 (few disks jam early: 25 disks at Φ ≈ 0.74–0.77, 100 at 0.78–0.80), 20 boundary
    nodes and the default 62 triangles per disk, to Φ = 0.90."""
    return Config(
        packing=PackingConfig(n=50, phi0=0.72, size_ratio=1.5, seed=1, d_min=0.02),
        box=BoxConfig(width=0.42, height=0.51),  # aspect ratio only: the box is derived
        material=MaterialConfig(E=0.45e6, nu=0.34, rho=1180.0),
        mesh=MeshConfig(n_boundary=20),
        contact=ContactConfig(friction=0.2),
        loading=LoadingConfig(wall_speed=0.035, stop_phi=0.90),
        # Coarser than the paper (h = 1.0179e-4 s): twice the step, same θ.
        solver=SolverParams(dt=2e-4, theta=0.5),
        # 3 × the paper's 1.14e-4 m: ≈ 40 mm of wall travel gives ≈ 120–150 outputs.
        output=OutputConfig(every=3.42e-4, frames=True, frames_every=1, checkpoint_every=10),
    )


def _smoke() -> Config:
    """16 disks with 12-node meshes (26 triangles), Φ0 = 0.70 to 0.80: end-to-end tests that
    finish in seconds. Not physics."""
    return Config(
        packing=PackingConfig(n=16, phi0=0.70, size_ratio=1.5, seed=1, d_min=0.02),
        box=BoxConfig(width=0.42, height=0.51),  # aspect ratio only: the box is derived
        material=MaterialConfig(E=0.45e6, nu=0.34, rho=1180.0),
        mesh=MeshConfig(n_boundary=12),
        contact=ContactConfig(friction=0.2),
        loading=LoadingConfig(wall_speed=0.035, stop_phi=0.80),
        # Coarser than the paper (h = 1.0179e-4 s).
        solver=SolverParams(dt=2e-4, theta=0.5),
        output=OutputConfig(every=3.42e-4, frames=True, frames_every=5, checkpoint_every=5),
    )


#: Preset factories by name (see :meth:`Config.preset`).
PRESETS: dict[str, Callable[[], Config]] = {
    "quick": _quick,
    "paper": _paper,
    "paper-fast": _paper_fast,
    "smoke": _smoke,
}
