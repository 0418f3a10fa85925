"""grancd: soft granular materials with finite-strain neo-Hookean disks in frictional contact,
solved by nonsmooth contact dynamics (FEM + Moreau–Jean + NLGS), with a Rust core.
"""

from __future__ import annotations

from . import _core
from .config import Config
from .dynamics import ContactSystem, SolverParams, WallSpec, box_walls
from .errors import ConfigError, GrancdError, SolverError
from .material import NeoHookean
from .mesh import Mesh, disk_mesh, square_mesh
from .packing import Packing
from .simulation import Run, Simulation, load, resume

__version__: str = _core.__version__

__all__ = [
    "Config",
    "ConfigError",
    "ContactSystem",
    "GrancdError",
    "Mesh",
    "NeoHookean",
    "Packing",
    "Run",
    "Simulation",
    "SolverError",
    "SolverParams",
    "WallSpec",
    "__version__",
    "box_walls",
    "disk_mesh",
    "load",
    "resume",
    "square_mesh",
]
