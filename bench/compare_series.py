"""Compare two compaction series (not a test): Φ_J and σ_yy/E*(Φ) after jamming, e.g. a run of
today's code against a baseline series kept in /work/cache.

    python bench/compare_series.py /work/cache/base_disks100/series.csv NEW/series.csv

Φ_J is :func:`grancd.analysis.jamming_point` on min(top, bottom) σ_yy/E* (``--threshold``,
default 1e-4); E* is read from each run's config.toml when it sits beside the series (else
``--e-star``). The stresses are compared on the Φ grid of the first series from the later Φ_J
+ ``--past-jam`` (default 0.01) on (linear interpolation of log σ in Φ): median, signed median
(a bias) and largest relative difference.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

import grancd
from grancd.analysis import jamming_load, jamming_point
from grancd.simulation import read_series


def _e_star(series_path: pathlib.Path, fallback: float | None) -> float:
    cfg = series_path.parent / "config.toml"
    if cfg.exists():
        return grancd.Config.from_toml(cfg).material().E_star
    if fallback is None:
        raise SystemExit(f"no config.toml beside {series_path}: give --e-star")
    return fallback


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference")
    ap.add_argument("other")
    ap.add_argument("--threshold", type=float, default=1e-4)
    ap.add_argument("--e-star", type=float, default=None)
    ap.add_argument(
        "--past-jam",
        type=float,
        default=0.01,
        help="compare stresses for phi >= phi_J + this (default 0.01, the speed issue's rule)",
    )
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()

    out: dict = {"threshold": args.threshold}
    curves = []
    for name, path in (("reference", args.reference), ("other", args.other)):
        p = pathlib.Path(path)
        s = read_series(p)
        load = jamming_load(s, wall="min") / _e_star(p, args.e_star)
        jp = jamming_point(s["strain"], s["phi"], load, args.threshold)
        out[name] = {
            "path": str(p),
            "outputs": len(s["phi"]),
            "steps": int(s["step"][-1]),
            "phi_final": float(s["phi"][-1]),
            "phi_j": None if jp is None else jp.phi,
        }
        curves.append((s["phi"], load, None if jp is None else jp.phi))
    (phi_a, sa, ja), (phi_b, sb, jb) = curves
    if ja is not None and jb is not None:
        out["delta_phi_j"] = jb - ja
        lo, hi = max(ja, jb) + args.past_jam, min(phi_a[-1], phi_b[-1])
        grid = phi_a[(phi_a >= lo) & (phi_a <= hi) & (sa > 0)]
        order = np.argsort(phi_b)
        ok = sb[order] > 0
        if grid.size and ok.sum() >= 2:
            other = np.exp(np.interp(grid, phi_b[order][ok], np.log(sb[order][ok])))
            ref = sa[np.isin(phi_a, grid)]
            signed = other / ref - 1.0
            rel = np.abs(signed)
            out["sigma_rel_diff"] = {
                "phi_range": [float(grid[0]), float(grid[-1])],
                "points": int(grid.size),
                "median": float(np.median(rel)),
                "signed_median": float(np.median(signed)),
                "max": float(rel.max()),
            }
    print(json.dumps(out, indent=2))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
