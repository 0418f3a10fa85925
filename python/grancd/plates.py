"""One meshed disk squeezed between rigid frictionless plates, and the plane-strain Hertz law it
is checked against (docs/verification.md#hertz). ``grancd demo``, the Hertz tests and
``bench/element_stiffness.py`` all load the disk through :func:`squeeze_between_plates`."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from .dynamics import ContactSystem, SolverParams, box_walls
from .errors import ConfigError
from .material import NeoHookean
from .mesh import disk_mesh

#: The plates start this far from the disk, so that the first contact is made by the loading.
PLATE_GAP = 1e-7


#: The largest Δ/D :func:`hertz_load` solves for (the law itself is a small-strain one).
HERTZ_MAX_DELTA_OVER_D = 0.35


def hertz_load(delta_over_d: float) -> float:
    """P/(E* R) of a disk between rigid plates at diameter change Δ/D (Johnson 1985, §5.6):
    Δ = 2 (P/πE*)(2 ln(4R/b) − 1), b = sqrt(4PR/πE*)."""
    from scipy.optimize import brentq

    if not 0 < delta_over_d <= HERTZ_MAX_DELTA_OVER_D:
        raise ConfigError(
            f"invalid value for `delta_over_d`: {delta_over_d!r} (allowed: "
            f"0 < delta_over_d <= {HERTZ_MAX_DELTA_OVER_D})"
        )

    def excess(p: float) -> float:
        b = np.sqrt(4 * p / np.pi)
        return (p / np.pi) * (2 * np.log(4 / b) - 1) - delta_over_d

    # P/(E* R) = 0.5 is Δ/D = 0.354: the bracket holds every allowed Δ/D; the tolerance is
    # relative, so that a tiny load is solved as precisely as a large one
    return float(brentq(excess, 1e-300, 0.5, xtol=1e-300, rtol=1e-14))


def squeeze_between_plates(
    material: NeoHookean,
    radius: float,
    n_boundary: int,
    to: float,
    *,
    n_triangles: int | None = None,
    element: str = "t3",
    predictor: str | None = None,
    density: float = 1180.0,
    speed: float = 0.004,
    dt: float = 2e-3,
) -> Iterator[tuple[ContactSystem, float, np.ndarray]]:
    """Move the top plate down at ``speed`` (θ = 1, slow enough to be quasi-static) until the
    diameter change Δ/D reaches ``to``. Yields after every step the system, Δ/D and the
    bottom and top plate loads P/(E* R); the last step yielded is the first with Δ/D ≥ ``to``.
    ``predictor`` is ``solver.predictor`` (default: the solver's)."""
    if not 0 < to < 1:
        raise ConfigError(f"invalid value for `to`: {to!r} (allowed: 0 < to < 1, a Δ/D)")
    for name, value in (("radius", radius), ("speed", speed)):
        if not (isinstance(value, (int, float)) and 0 < value < float("inf")):
            raise ConfigError(f"invalid value for `{name}`: {value!r} (allowed: > 0, finite)")
    mesh = disk_mesh(radius, n_boundary, n_triangles).translated((2 * radius, radius + PLATE_GAP))
    system = ContactSystem(
        [mesh],
        material,
        density,
        box_walls(4 * radius, 2 * radius + 2 * PLATE_GAP, top_velocity=speed),
        params=SolverParams(
            dt=dt, theta=1.0, **({} if predictor is None else {"predictor": predictor})
        ),
        element=element,
    )
    return _squeeze(system, material, radius, to)


def _squeeze(
    system: ContactSystem, material: NeoHookean, radius: float, to: float
) -> Iterator[tuple[ContactSystem, float, np.ndarray]]:
    while True:
        system.advance(1)
        walls = system.walls()
        dd = (2 * radius - (walls[1, 0, 1] - walls[0, 0, 1])) / (2 * radius)
        _, normal = system.wall_forces()
        yield system, float(dd), normal[:2] / (material.E_star * radius)
        if dd >= to:
            return
