"""grancd: soft granular materials with finite-strain neo-Hookean disks in frictional contact,
solved by nonsmooth contact dynamics (FEM + Moreau–Jean + NLGS), with a Rust core.
"""

from __future__ import annotations

from . import _core
from .dynamics import ContactSystem, SolverParams, WallSpec, box_walls
from .errors import ConfigError, GrancdError, SolverError
from .material import NeoHookean
from .mesh import Mesh, disk_mesh, square_mesh
from .packing import Packing

__version__: str = _core.__version__

__all__ = [
    "ConfigError",
    "ContactSystem",
    "GrancdError",
    "Mesh",
    "NeoHookean",
    "Packing",
    "SolverError",
    "SolverParams",
    "WallSpec",
    "__version__",
    "box_walls",
    "disk_mesh",
    "square_mesh",
]
