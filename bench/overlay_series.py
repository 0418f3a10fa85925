"""Overlay compaction series (not a test): σ_yy/E*(Φ) of each run, and its ratio to the first
run's curve on the first run's Φ grid, so that differences of a few per cent are visible.

    python bench/overlay_series.py --out fig.png --e-star 506000 REF.csv:label OTHER.csv:label ...

The stress is min(top, bottom) σ_yy / E* (as Φ_J is defined on); the ratio uses linear
interpolation of log σ in Φ, from the later Φ_J + ``--past-jam`` on.
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

from grancd.analysis import jamming_load, jamming_point
from grancd.simulation import read_series


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="SERIES.csv:label (the first is the reference)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--e-star", type=float, required=True, help="E* (Pa) of every run")
    ap.add_argument("--threshold", type=float, default=1e-4)
    ap.add_argument("--past-jam", type=float, default=0.01)
    ap.add_argument("--title", default="")
    args = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = []
    for item in args.runs:
        path, _, label = item.partition(":")
        s = read_series(pathlib.Path(path))
        load = jamming_load(s, wall="min") / args.e_star
        jp = jamming_point(s["strain"], s["phi"], load, args.threshold)
        curves.append((label or path, s["phi"], load, None if jp is None else jp.phi))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    ref_label, ref_phi, ref_load, ref_j = curves[0]
    lo = max(c[3] for c in curves if c[3] is not None) + args.past_jam
    grid = ref_phi[(ref_phi >= lo) & (ref_load > 0)]
    ref = ref_load[np.isin(ref_phi, grid)]
    for k, (label, phi, load, _) in enumerate(curves):
        style = "-" if k < 10 else "--"
        ok = load > 0
        top.semilogy(phi[ok], load[ok], style, lw=1.0, label=label)
        order = np.argsort(phi)
        keep = load[order] > 0
        other = np.exp(np.interp(grid, phi[order][keep], np.log(load[order][keep])))
        bottom.plot(grid, other / ref, style, lw=1.0, label=label)
    top.set_ylabel("min(top, bottom) σ_yy / E*")
    top.legend(fontsize=8)
    bottom.axhline(1.0, color="k", lw=0.5)
    bottom.set_ylabel(f"ratio to {ref_label}")
    bottom.set_xlabel("Φ (deformed areas / box)")
    if args.title:
        top.set_title(args.title, fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
