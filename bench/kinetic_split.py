"""Where a state's kinetic energy is (a diagnostic, not a test): in the rattlers, in the
rigid-body motion of the loaded particles, or in their internal vibrations.

    python bench/kinetic_split.py RUN_OR_STATE [RUN_OR_STATE ...]

Each argument is what ``bench/contact_step.py --state`` takes (a run directory with a checkpoint,
or a state file). The system is rebuilt from it and advanced one step, so that its contacts are
those of a solved step; rattlers follow the study's rule (:func:`grancd.observe.rattlers`, with
the rule of the configuration, ``Config.rattler_min_contacts``).

Nodal masses are taken uniform within a particle (its mass ρ·A over its nodes): the printed
``approximate/exact`` compares that estimate of the total kinetic energy with the system's.
"""

from __future__ import annotations

import argparse

import numpy as np
from contact_step import build_from_state

from grancd import observe


def kinetic_split(path: str) -> dict[str, float]:
    system, _, cfg = build_from_state(path, [])
    system.advance(1)
    state = system.get_state()
    offsets, v = state["dof_offsets"], state["velocities"]
    n = system.n_particles
    mass = cfg.material.rho * system.particle_areas()
    total = np.zeros(n)
    rigid = np.zeros(n)
    for p in range(n):
        vp = v[offsets[p] : offsets[p + 1]].reshape(-1, 2)
        total[p] = 0.5 * mass[p] * float((vp**2).sum(axis=1).mean())
        rigid[p] = 0.5 * mass[p] * float((vp.mean(axis=0) ** 2).sum())
    c = system.contacts()
    bearing = observe.force_bearing(c["impulse_n"])
    pairs = observe.neighbour_pairs(c["candidate"], c["antagonist"], bearing)
    walls = observe.wall_neighbours(c["candidate"], c["wall"], bearing)
    rattler = observe.rattlers(n, pairs, walls, cfg.rattler_min_contacts)
    kinetic, elastic = system.energies()
    loaded = ~rattler
    return {
        "kinetic_over_elastic": kinetic / elastic,
        "approximate_over_exact": float(total.sum()) / kinetic,
        "rattlers": int(rattler.sum()),
        "particles": n,
        "share_rattlers": float(total[rattler].sum() / total.sum()),
        "share_rigid_loaded": float(rigid[loaded].sum() / total.sum()),
        "share_internal_loaded": float((total[loaded] - rigid[loaded]).sum() / total.sum()),
        "rms_speed_loaded": float(np.sqrt(2 * total[loaded].sum() / mass[loaded].sum())),
        "wall_speed": float(cfg.loading.wall_speed),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("states", nargs="+", help="run directories or state files")
    args = ap.parse_args()
    for path in args.states:
        s = kinetic_split(path)
        print(
            f"{path}: KE/EE {s['kinetic_over_elastic']:.2e} "
            f"(approximate/exact {s['approximate_over_exact']:.2f}); "
            f"rattlers {s['rattlers']} of {s['particles']} hold {s['share_rattlers']:.0%}; "
            f"loaded particles: rigid-body {s['share_rigid_loaded']:.0%}, "
            f"internal {s['share_internal_loaded']:.0%}; "
            f"their rms speed {s['rms_speed_loaded']:.3f} m/s against the wall's "
            f"{s['wall_speed']:.3f}"
        )


if __name__ == "__main__":
    main()
