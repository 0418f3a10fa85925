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
from grancd.plates import squeeze_between_plates

E, R = 0.45e6, 0.01


def squeeze(nu: float, n_boundary: int, n_triangles: int | None, element: str, to: float):
    mat = grancd.NeoHookean(E=E, nu=nu)
    dd, load = [0.0], [0.0]
    for _, d, p in squeeze_between_plates(
        mat, R, n_boundary, to, n_triangles=n_triangles, element=element
    ):
        dd.append(d)
        load.append(p[0])
    return np.array(dd), np.array(load)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nu", type=float, nargs="+", default=[0.05, 0.34, 0.495])
    ap.add_argument("--meshes", nargs="+", default=["32", "64:400"], help="n_b or n_b:triangles")
    ap.add_argument("--reference", type=int, default=128, help="n_b of the averaged-J reference")
    ap.add_argument("--to", type=float, default=0.2, help="final Δ/D")
    ap.add_argument("--at", type=float, nargs="+", default=[0.02, 0.05, 0.1, 0.15, 0.2])
    args = ap.parse_args()
    if max(args.at) > args.to:  # np.interp would repeat the last load there
        ap.error(f"--at {max(args.at)} is beyond --to {args.to} (allowed: every --at <= --to)")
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
