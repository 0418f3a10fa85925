"""Files a run writes: VTU frames of the deformed particles (through meshio) and the ParaView
``.pvd`` index that strings them into a time series."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import NDArray

from .dynamics import ContactSystem


def frame_arrays(system: ContactSystem) -> dict[str, NDArray]:
    """All particles of ``system`` as one triangle mesh with its fields: points (n, 2),
    triangles (m, 3) and per-node displacement and particle id, per-element Cauchy stress
    (xx, yy, xy, zz), J and particle id."""
    points, triangles, displacement, node_particle = [], [], [], []
    stress, jac, cell_particle = [], [], []
    offset = 0
    for p, mesh in enumerate(system.meshes):
        x = system.positions(p)
        points.append(x)
        triangles.append(mesh.triangles + offset)
        displacement.append(x - mesh.nodes)
        node_particle.append(np.full(mesh.n_nodes, p, dtype=np.int64))
        fields = system.element_fields(p)
        s = fields["cauchy"]
        stress.append(np.column_stack([s[:, 0, 0], s[:, 1, 1], s[:, 0, 1], fields["cauchy_zz"]]))
        jac.append(fields["J"])
        cell_particle.append(np.full(mesh.n_triangles, p, dtype=np.int64))
        offset += mesh.n_nodes
    return {
        "points": np.concatenate(points),
        "triangles": np.concatenate(triangles),
        "displacement": np.concatenate(displacement),
        "node_particle": np.concatenate(node_particle),
        "cauchy": np.concatenate(stress),
        "J": np.concatenate(jac),
        "cell_particle": np.concatenate(cell_particle),
    }


def write_frame(path: str | os.PathLike[str], system: ContactSystem) -> None:
    """Write the deformed particles of ``system`` to a VTU file (fields: ``displacement``,
    ``particle`` on nodes; ``cauchy`` = (σxx, σyy, σxy, σzz), ``J``, ``particle`` on cells).

    Binary and zlib-compressed, with the node positions in double precision and the fields in
    single precision (7 significant digits, for viewing) and 32-bit ids. Measured on final
    states: 100 disks of the paper's resolution, 1.94 MB (3.25 MB in double precision with
    64-bit ids, zlib too; 6.43 MB uncompressed); the quick preset, 163 kB (268 kB; 522 kB)."""
    import meshio

    a = frame_arrays(system)
    pts = np.zeros((len(a["points"]), 3))
    pts[:, :2] = a["points"]
    disp = np.zeros_like(pts, dtype=np.float32)
    disp[:, :2] = a["displacement"]
    mesh = meshio.Mesh(
        pts,
        [("triangle", a["triangles"].astype(np.int32))],
        point_data={"displacement": disp, "particle": a["node_particle"].astype(np.int32)},
        cell_data={
            "cauchy": [a["cauchy"].astype(np.float32)],
            "J": [a["J"].astype(np.float32)],
            "particle": [a["cell_particle"].astype(np.int32)],
        },
    )
    meshio.vtu.write(os.fspath(path), mesh, binary=True, compression="zlib")


def write_pvd(path: str | os.PathLike[str], entries: Sequence[tuple[float, str]]) -> None:
    """Write a ParaView collection: ``entries`` are (time, file path relative to the .pvd)."""
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for t, name in entries:
        lines.append(f'    <DataSet timestep="{t:.12g}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    target = pathlib.Path(path)
    tmp = target.with_suffix(target.suffix + ".tmp")
    tmp.write_text("\n".join(lines))
    tmp.replace(target)
