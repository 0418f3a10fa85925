"""Figures of one run directory (``grancd plot DIR``): Φ(ε) with the Φ0·exp(ε) line, σ_yy/E*
against Φ and against ε, Z against Φ, the deformed packing coloured by σ_yy, and the
contact-force network (one segment per force-bearing contact, line width ∝ normal force).

The packing and the latest force network are drawn from the run's checkpoint, so a run that is
still going or was interrupted has them too. A force network at another packing fraction needs
the node positions of that output: a VTU frame (``output.frames``), a nodal map of results.h5 or
the checkpoint; the contacts of every output are in results.h5."""

from __future__ import annotations

import json
import os
import pathlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError
from .observe import force_bearing

if TYPE_CHECKING:
    from matplotlib.colorbar import Colorbar
    from matplotlib.figure import Figure

    from .config import Config
    from .dynamics import ContactSystem
    from .simulation import Run

#: Default packing fraction of the extra force network: this far above the jamming point.
NETWORK_ABOVE_JAMMING = 0.05
#: A force network is drawn at the output with node positions nearest the requested Φ, if it is
#: this close; otherwise it is skipped with a note.
NETWORK_PHI_TOLERANCE = 0.01
#: Line width (points) of the largest normal force of a force network.
NETWORK_MAX_WIDTH = 4.0


def caption(cfg: Config) -> str:
    """The run's key parameters, with units, for a figure's title."""
    m, c = cfg.material, cfg.contact
    return (
        f"N = {cfg.packing.n} disks, n_b = {cfg.mesh.n_boundary}, E = {m.E:.3g} Pa, "
        f"ν = {m.nu:g}, μ_f = {c.friction:g} (walls {c.wall_friction:g}), "
        f"v = {cfg.loading.wall_speed:g} m/s"
    )


def positive_or_nan(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """``values`` with the zeros and negatives as NaN: a log axis leaves them out (a floor such
    as 1e-9 would draw a band of made-up points)."""
    values = np.asarray(values, dtype=float)
    return np.where(values > 0, values, np.nan)


def stress_figure(
    series: dict[str, NDArray[np.float64]], x: str, e_star: float, title: str
) -> Figure:
    """⟨σ_yy⟩/E* of the top and bottom walls against the column ``x`` (``"phi"`` or
    ``"strain"``) on a log axis; outputs at zero stress are left out, and counted in the
    legend."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for wall, size in (("top", 3), ("bottom", 2)):
        y = positive_or_nan(series[f"sigma_yy_{wall}"] / e_star)
        zero = int(np.isnan(y).sum())
        ax.semilogy(series[x], y, ".", ms=size, label=f"{wall} wall ({zero} outputs at 0 left out)")
    ax.set_xlabel("packing fraction Φ (–)" if x == "phi" else "cumulative strain ε (–)")
    ax.set_ylabel("⟨σ_yy⟩ / E* (–)")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=8)
    return fig


def _draw_walls(ax: Any, width: float, height: float) -> None:
    """The four walls of the box [0, width] × [0, height] (the bottom and left walls at 0)."""
    ax.plot([0, width, width, 0, 0], [0, 0, height, height, 0], "-", color="black", lw=2.0)
    margin = 0.02 * max(width, height)
    ax.set_xlim(-margin, width + margin)
    ax.set_ylim(-margin, height + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def packing_figure(
    frame: dict[str, NDArray[Any]], width: float, height: float, e_star: float, title: str
) -> tuple[Figure, Colorbar]:
    """The deformed particles of ``frame`` (:func:`grancd.io.frame_arrays`) coloured by
    −σ_yy/E* per element, the walls of the box ``width`` × ``height`` (m), and a colour bar
    exactly as tall as the box."""
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    points = frame["points"]
    tri = Triangulation(points[:, 0], points[:, 1], frame["triangles"])
    fig, ax = plt.subplots(figsize=(5.5, 6))
    pc = ax.tripcolor(tri, facecolors=-frame["cauchy"][:, 1] / e_star, cmap="viridis")
    _draw_walls(ax, width, height)
    # in data coordinates, so that it stays as tall as the box whatever the aspect does
    bar_ax = ax.inset_axes([1.06 * width, 0.0, 0.05 * width, height], transform=ax.transData)
    bar = fig.colorbar(pc, cax=bar_ax, label="−σ_yy / E* (–)")
    ax.set_title(title, fontsize=8)
    return fig, bar


@dataclass
class Snapshot:
    """The contact network of one output: deformed boundary of every particle, the box and the
    contacts of results.h5 (``candidate``, ``node``, ``antagonist``, ``wall``, ``force_n``)."""

    output: int
    phi: float
    width: float
    height: float
    boundaries: list[NDArray[np.float64]]
    contacts: dict[str, NDArray[Any]]


def contact_network(snap: Snapshot) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Segments (k, 2, 2) and normal forces (k,) N/m of the force-bearing contacts of ``snap``:
    between the centres of two particles in contact, or from a particle's centre to the mean
    of its contact nodes on a wall; a pair's force is the sum over its contact nodes."""
    c = snap.contacts
    force = np.asarray(c["force_n"], dtype=float)
    bearing = force_bearing(force)
    cand = np.asarray(c["candidate"], dtype=np.int64)
    ant = np.asarray(c["antagonist"], dtype=np.int64)
    wall = np.asarray(c["wall"], dtype=np.int64)
    centres = np.array([b.mean(axis=0) for b in snap.boundaries])
    nodes = np.array([snap.boundaries[p][k] for p, k in zip(cand, c["node"], strict=True)])
    nodes = nodes.reshape(-1, 2)
    segments, forces = [], []
    between = bearing & (ant >= 0)
    if between.any():
        pairs = np.column_stack([np.minimum(cand, ant), np.maximum(cand, ant)])[between]
        unique, which = np.unique(pairs, axis=0, return_inverse=True)
        forces.append(np.bincount(which.ravel(), weights=force[between]))
        segments.append(np.stack([centres[unique[:, 0]], centres[unique[:, 1]]], axis=1))
    on_wall = bearing & (wall >= 0)
    if on_wall.any():
        pairs = np.column_stack([cand, wall])[on_wall]
        unique, which = np.unique(pairs, axis=0, return_inverse=True)
        which = which.ravel()
        count = np.bincount(which)
        touch = np.column_stack(
            [np.bincount(which, weights=nodes[on_wall, d]) / count for d in (0, 1)]
        )
        forces.append(np.bincount(which, weights=force[on_wall]))
        segments.append(np.stack([centres[unique[:, 0]], touch], axis=1))
    if not forces:
        return np.zeros((0, 2, 2)), np.zeros(0)
    return np.concatenate(segments), np.concatenate(forces)


def force_network_figure(snap: Snapshot, title: str) -> Figure:
    """Particle outlines, walls and the :func:`contact_network` of ``snap``, line width ∝
    normal force (:data:`NETWORK_MAX_WIDTH` points for the largest)."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PolyCollection

    segments, forces = contact_network(snap)
    fig, ax = plt.subplots(figsize=(5.5, 6))
    ax.add_collection(
        PolyCollection(snap.boundaries, facecolors="0.93", edgecolors="0.55", linewidths=0.5)
    )
    peak = forces.max() if len(forces) else 0.0
    widths = NETWORK_MAX_WIDTH * forces / peak if peak > 0 else forces
    ax.add_collection(LineCollection(segments, linewidths=widths, colors="firebrick"))
    _draw_walls(ax, snap.width, snap.height)
    ax.set_title(
        f"contact forces at Φ = {snap.phi:.3f} (output {snap.output}): {len(forces)} "
        f"force-bearing pairs,\nline width ∝ normal force, widest {peak:.3g} N/m\n{title}",
        fontsize=8,
    )
    return fig


class _RunStates:
    """The node positions a run directory holds, by output: its VTU frames, the nodal maps of
    results.h5 and its checkpoint; the particle meshes come from rebuilding its system."""

    def __init__(self, run: Run) -> None:
        from .simulation import CHECKPOINT, _packing_from_arrays

        self.run = run
        with np.load(run.path / "packing.npz") as f:
            packing = _packing_from_arrays(dict(f))
        self.box = packing.box
        self.system: ContactSystem = run.config.build_system(packing)
        self.latest: int | None = None
        checkpoint = run.path / CHECKPOINT
        if checkpoint.exists():
            with np.load(checkpoint) as f:
                arrays = dict(f)
            progress = json.loads(bytes(arrays.pop("progress")).decode())
            arrays.pop("previous_positions")
            self.system.set_state_all(arrays)
            self.latest = int(progress["output"]) - 1

    def outputs_with_positions(self) -> list[int]:
        found = set() if self.latest is None else {self.latest}
        found.update(int(f.stem.split("_")[1]) for f in (self.run.path / "frames").glob("*.vtu"))
        with _open_results(self.run.path) as h5:
            found.update(int(name.split("_")[1]) for name in h5 if "positions" in h5[name])
        return sorted(k for k in found if k < len(self.run))

    def height(self, output: int) -> float:
        return self.box[1] - float(self.run.series["wall_displacement"][output])

    def positions(self, output: int) -> NDArray[np.float64]:
        """All nodes, particle after particle, at ``output``."""
        if output == self.latest:
            from .simulation import _all_positions

            return _all_positions(self.system)
        frame = self.run.path / "frames" / f"frame_{output:06d}.vtu"
        if frame.exists():
            import meshio

            return np.asarray(meshio.read(frame).points[:, :2], dtype=float)
        with _open_results(self.run.path) as h5:
            return np.asarray(h5[f"output_{output:06d}/positions"])

    def snapshot(self, output: int) -> Snapshot:
        x = self.positions(output)
        boundaries, offset = [], 0
        for mesh in self.system.meshes:
            boundaries.append(x[offset + mesh.boundary])
            offset += mesh.n_nodes
        with _open_results(self.run.path) as h5:
            g = h5[f"output_{output:06d}/contacts"]
            contacts = {k: np.asarray(g[k]) for k in ("candidate", "node", "antagonist", "wall")}
            contacts["force_n"] = np.asarray(g["force_n"])
        phi = float(self.run.series["phi"][output])
        return Snapshot(output, phi, self.box[0], self.height(output), boundaries, contacts)


def _open_results(path: pathlib.Path) -> Any:
    """results.h5 for reading; a running run holds it open for a moment at every output."""
    from .simulation import open_results

    return open_results(path / "results.h5")


def network_targets(run: Run, requested: Sequence[float] | None) -> list[float]:
    """The packing fractions of the extra force networks: ``requested``, or by default
    Φ_J + :data:`NETWORK_ABOVE_JAMMING` if the run jammed."""
    if requested is not None:
        for phi in requested:
            if not 0.0 < phi < 1.0:
                raise ConfigError(f"invalid value for `network_phi`: {phi!r} (allowed: 0 < Φ < 1)")
        return list(requested)
    from .analysis import series_jamming_point

    cfg = run.config
    jam = series_jamming_point(run.series, cfg.material().E_star, cfg.analysis.jamming_threshold)
    return [] if jam is None else [jam.phi + NETWORK_ABOVE_JAMMING]


def backbone_z(series: dict[str, np.ndarray], n_particles: int) -> tuple[np.ndarray, np.ndarray]:
    """Φ and Z* at the outputs that have a backbone: while every particle is a rattler Z* is
    undefined (the series stores 0 there)."""
    from .analysis import has_backbone

    backbone = has_backbone(series["n_rattlers"], n_particles)
    return series["phi"][backbone], series["z_no_rattlers"][backbone]


def plot_run(
    path: str | os.PathLike[str],
    network_phi: Sequence[float] | None = None,
    note: Callable[[str], None] | None = None,
) -> list[pathlib.Path]:
    """Write the PNG figures of the run in ``path`` into ``path/figures``; returns their paths.
    ``network_phi``: packing fractions of the force networks drawn besides the latest state's
    (default: see :func:`network_targets`); ``note(text)`` hears why a figure was left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import frame_arrays
    from .simulation import _crash_point, load

    run = load(path)
    targets = network_targets(run, network_phi)
    say = note or (lambda text: None)
    s = run.series
    out = run.path / "figures"
    out.mkdir(exist_ok=True)
    e_star = run.config.material().E_star
    title = caption(run.config)
    written = []

    def save(fig: Figure, name: str) -> None:
        target = out / name
        fig.savefig(target, dpi=120, bbox_inches="tight")
        plt.close(fig)
        written.append(target)
        _crash_point("figure")

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ax.plot(s["strain"], s["phi"], ".", ms=3, label="grancd")
    ax.plot(s["strain"], s["phi"][0] * np.exp(s["strain"]), "-", label="Φ0 exp(ε)")
    ax.set_xlabel("cumulative strain ε (–)")
    ax.set_ylabel("packing fraction Φ (–)")
    ax.legend()
    ax.set_title(title, fontsize=8)
    save(fig, "phi_strain.png")

    for x in ("phi", "strain"):
        save(stress_figure(s, x, e_star, title), f"stress_{x}.png")

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ax.plot(s["phi"], s["z"], ".", ms=3, label="Z (particles)")
    ax.plot(*backbone_z(s, run.config.packing.n), ".", ms=3, label="Z (rattlers removed)")
    ax.set_xlabel("packing fraction Φ (–)")
    ax.set_ylabel("coordination number (contacts per particle)")
    ax.legend()
    ax.set_title(title, fontsize=8)
    save(fig, "z_phi.png")

    states = _RunStates(run)
    if states.latest is None:
        say("no packing picture: the run has no checkpoint yet")
        return written
    k = states.latest
    fig, _ = packing_figure(
        frame_arrays(states.system),
        states.box[0],
        states.height(k),
        e_star,
        f"Φ = {s['phi'][k]:.3f}, ε = {s['strain'][k]:.3f} (output {k}, run {run.status})\n{title}",
    )
    save(fig, "packing.png")
    if not (run.path / "results.h5").exists():
        say("no force network: the run has no results.h5 (it went on from an export's digest)")
        return written
    save(force_network_figure(states.snapshot(k), title), "force_network.png")

    available = np.array(states.outputs_with_positions())
    for phi in targets:
        nearest = int(available[np.argmin(np.abs(s["phi"][available] - phi))])
        if abs(s["phi"][nearest] - phi) > NETWORK_PHI_TOLERANCE:
            say(
                f"no force network at Φ = {phi:.3f}: the nearest output with node positions "
                f"(frames, nodal maps, checkpoint) is at Φ = {s['phi'][nearest]:.3f}"
            )
            continue
        save(force_network_figure(states.snapshot(nearest), title), f"force_network_{phi:.3f}.png")
    return written
