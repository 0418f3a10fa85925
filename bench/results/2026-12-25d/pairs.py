"""How far apart whole compactions of one packing end up (not a test): compare every pair of
the series given as ``bench/compare_series.py`` compares two, and print one row per pair:
σ_yy/E*(Φ) past Φ_J + 0.01 (median |Δ|, signed median, largest), Z (median |Δ|) and ΔΦ_J.

    python bench/results/2026-12-25d/pairs.py --e-star 508819.5 ref=A/series.csv b=B/series.csv.gz

Series may be gzipped. E* is read from a config.toml beside a series, else ``--e-star``. Pairs
are taken in the order given (the first of a pair is the reference).
"""

from __future__ import annotations

import argparse
import itertools
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
from compare_series import Curve, compare  # noqa: E402

#: compare_series.py's defaults: the Φ_J threshold and the speed issue's past-jamming margin.
THRESHOLD = 1e-4
PAST_JAM = 0.01


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--e-star", type=float, required=True)
    ap.add_argument("series", nargs="+", metavar="NAME=PATH")
    args = ap.parse_args()
    curves = {
        name: Curve.read(pathlib.Path(path), THRESHOLD, args.e_star)
        for name, path in (s.split("=", 1) for s in args.series)
    }
    print("| reference | other | Φ range | σ median | σ signed | σ max | Z median | ΔΦ_J |")
    print("|---|---|---|---|---|---|---|---|")
    for a, b in itertools.combinations(curves, 2):
        d = compare(curves[a], curves[b], PAST_JAM)
        s, z = d["sigma_rel_diff"], d["z_rel_diff"]
        lo, hi = s["phi_range"]
        print(
            f"| {a} | {b} | {lo:.3f}–{hi:.3f} | {100 * s['median']:.2f} % | "
            f"{100 * s['signed_median']:+.2f} % | {100 * s['max']:.1f} % | "
            f"{100 * z['median']:.2f} % | {d['delta_phi_j']:+.1e} |"
        )


if __name__ == "__main__":
    main()
