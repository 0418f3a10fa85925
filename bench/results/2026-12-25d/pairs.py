"""How far apart whole compactions of one packing end up (not a test): run
``bench/compare_series.py`` on every pair of the series given and print one row per pair:
σ_yy/E*(Φ) past Φ_J + 0.01 (median |Δ|, signed median, largest), Z (median |Δ|) and ΔΦ_J.

    python bench/results/2026-12-25d/pairs.py --e-star 508819.5 ref=A/series.csv b=B/series.csv.gz

Series may be gzipped. Pairs are taken in the order given (the first of a pair is the reference).
"""

from __future__ import annotations

import argparse
import gzip
import itertools
import json
import pathlib
import shutil
import subprocess
import sys
import tempfile

COMPARE = pathlib.Path(__file__).resolve().parents[2] / "compare_series.py"


def _plain(path: pathlib.Path, tmp: pathlib.Path, name: str) -> pathlib.Path:
    out = tmp / f"{name}.csv"
    if path.suffix == ".gz":
        with gzip.open(path, "rb") as src, open(out, "wb") as dst:
            shutil.copyfileobj(src, dst)
    else:
        shutil.copyfile(path, out)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--e-star", type=float, required=True)
    ap.add_argument("series", nargs="+", metavar="NAME=PATH")
    args = ap.parse_args()
    named = [s.split("=", 1) for s in args.series]
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = pathlib.Path(tmp_name)
        plain = {name: _plain(pathlib.Path(p), tmp, name) for name, p in named}
        print("| reference | other | Φ range | σ median | σ signed | σ max | Z median | ΔΦ_J |")
        print("|---|---|---|---|---|---|---|---|")
        for a, b in itertools.combinations([n for n, _ in named], 2):
            out = tmp / f"{a}_{b}.json"
            subprocess.run(
                [
                    sys.executable,
                    str(COMPARE),
                    "--e-star",
                    str(args.e_star),
                    str(plain[a]),
                    str(plain[b]),
                    "--json",
                    str(out),
                ],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            d = json.loads(out.read_text())
            s, z = d["sigma_rel_diff"], d["z_rel_diff"]
            lo, hi = s["phi_range"]
            print(
                f"| {a} | {b} | {lo:.3f}–{hi:.3f} | {100 * s['median']:.2f} % | "
                f"{100 * s['signed_median']:+.2f} % | {100 * s['max']:.1f} % | "
                f"{100 * z['median']:.2f} % | {d['delta_phi_j']:+.1e} |"
            )


if __name__ == "__main__":
    main()
