"""How stiff each element makes a disk at large squeeze (a diagnostic, not a test): one disk
between frictionless plates, loaded quasi-statically (θ = 1) to Δ/D = ``--to``, for each ν,
element and mesh; prints P/(E*R) at a few Δ/D, and each against a refined averaged-J disk
(``--reference`` boundary nodes) of the same ν. It says whether plain T3 is accurate at the
compressible ν of a packing, where a packing's disks are squeezed far beyond the Hertz range.

    python bench/element_stiffness.py --meshes 32 64:400 --reference 128
"""

from __future__ import annotations

import argparse

import numpy as np

import grancd

E, R = 0.45e6, 0.01


def squeeze(nu: float, n_boundary: int, n_triangles: int | None, element: str, to: float):
    gap = 1e-7
    mesh = grancd.disk_mesh(R, n_boundary, n_triangles).translated((2 * R, R + gap))
    mat = grancd.NeoHookean(E=E, nu=nu)
    speed, dt = 0.004, 2e-3
    system = grancd.ContactSystem(
        [mesh],
        mat,
        1180.0,
        grancd.box_walls(4 * R, 2 * R + 2 * gap, top_velocity=speed),
        params=grancd.SolverParams(dt=dt, theta=1.0),
        element=element,
    )
    dd, load = [0.0], [0.0]
    while dd[-1] < to:
        system.advance(1)
        walls = system.walls()
        dd.append((2 * R - (walls[1, 0, 1] - walls[0, 0, 1])) / (2 * R))
        load.append(system.wall_forces()[1][0] / (mat.E_star * R))
    return np.array(dd), np.array(load)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nu", type=float, nargs="+", default=[0.05, 0.34, 0.495])
    ap.add_argument("--meshes", nargs="+", default=["32", "64:400"], help="n_b or n_b:triangles")
    ap.add_argument("--reference", type=int, default=128, help="n_b of the averaged-J reference")
    ap.add_argument("--to", type=float, default=0.2, help="final Δ/D")
    ap.add_argument("--at", type=float, nargs="+", default=[0.02, 0.05, 0.1, 0.15, 0.2])
    args = ap.parse_args()
    at = np.array(args.at)
    print("P/(E*R) at Δ/D = " + ", ".join(f"{a:g}" for a in at) + " (ratio to the reference)")
    for nu in args.nu:
        ref = np.interp(at, *squeeze(nu, args.reference, None, "averaged_nodal_j", args.to))
        print(
            f"ν = {nu}, reference (averaged J, n_b = {args.reference}): "
            + " ".join(f"{x:.4g}" for x in ref)
        )
        for spec in args.meshes:
            nb, _, nt = spec.partition(":")
            for element in ("t3", "averaged_nodal_j"):
                p = np.interp(at, *squeeze(nu, int(nb), int(nt) if nt else None, element, args.to))
                print(
                    f"  {element:17s} n_b = {spec:7s} "
                    + " ".join(f"{x:.4g}" for x in p)
                    + "   ratio "
                    + " ".join(f"{x:.3f}" for x in p / ref)
                )


if __name__ == "__main__":
    main()
