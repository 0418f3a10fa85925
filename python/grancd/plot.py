"""Figures of one run directory (``grancd plot DIR``): Φ(ε) with the Φ0·exp(ε) line, σ_yy/E*
against Φ and against ε, Z against Φ, and the deformed packing coloured by σ_yy."""

from __future__ import annotations

import os
import pathlib

import numpy as np


def plot_run(path: str | os.PathLike[str]) -> list[pathlib.Path]:
    """Write the PNG figures of the run in ``path`` into ``path/figures``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .simulation import _crash_point, load

    run = load(path)
    s = run.series
    out = run.path / "figures"
    out.mkdir(exist_ok=True)
    e_star = run.config.material().E_star
    written = []

    def save(fig, name: str) -> None:
        fig.tight_layout()
        target = out / name
        fig.savefig(target, dpi=120)
        plt.close(fig)
        written.append(target)
        _crash_point("figure")

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(s["strain"], s["phi"], ".", ms=3, label="grancd")
    ax.plot(s["strain"], s["phi"][0] * np.exp(s["strain"]), "-", label="Φ0 exp(ε)")
    ax.set_xlabel("cumulative strain ε")
    ax.set_ylabel("packing fraction Φ")
    ax.legend()
    save(fig, "phi_strain.png")

    for x, name, label in (("phi", "stress_phi.png", "Φ"), ("strain", "stress_strain.png", "ε")):
        fig, ax = plt.subplots(figsize=(5, 4))
        ax.semilogy(s[x], np.maximum(s["sigma_yy_top"] / e_star, 1e-9), ".", ms=3, label="top")
        ax.semilogy(
            s[x], np.maximum(s["sigma_yy_bottom"] / e_star, 1e-9), ".", ms=2, label="bottom"
        )
        ax.set_xlabel(label)
        ax.set_ylabel("⟨σ_yy⟩ / E*")
        ax.legend()
        save(fig, name)

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(s["phi"], s["z"], ".", ms=3, label="Z (particles)")
    ax.plot(s["phi"], s["z_no_rattlers"], ".", ms=3, label="Z (rattlers removed)")
    ax.set_xlabel("Φ")
    ax.set_ylabel("coordination number")
    ax.legend()
    save(fig, "z_phi.png")

    final = run.path / "final.vtu"
    if final.exists():
        import meshio
        from matplotlib.tri import Triangulation

        m = meshio.read(final)
        tri = Triangulation(m.points[:, 0], m.points[:, 1], m.cells_dict["triangle"])
        syy = -m.cell_data["cauchy"][0][:, 1] / e_star
        fig, ax = plt.subplots(figsize=(5, 6))
        pc = ax.tripcolor(tri, facecolors=syy, cmap="viridis", shading="flat")
        fig.colorbar(pc, ax=ax, label="−σ_yy / E*")
        ax.set_aspect("equal")
        ax.set_title(f"Φ = {s['phi'][-1]:.3f}")
        save(fig, "packing.png")
    return written
