"""Φ_J of every run of a directory against the jamming threshold (a diagnostic, not a test):
where ⟨σ_yy⟩/E* on the mobile wall rises above s_J for good, for several s_J, as a Markdown
table. A Φ_J equal to the first output's Φ means the threshold is below the wall's start-up
stress.

    python bench/jamming_threshold.py results/medium/points
"""

from __future__ import annotations

import argparse
import pathlib

import grancd
from grancd.analysis import series_jamming_point

THRESHOLDS = (1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points", type=pathlib.Path, help="a directory of run directories")
    ap.add_argument("--wall", default="mobile", choices=("mobile", "min"))
    args = ap.parse_args()
    print("| run | " + " | ".join(f"{t:g}" for t in THRESHOLDS) + " |")
    print("|---|" + "---|" * len(THRESHOLDS))
    for path in sorted(p for p in args.points.iterdir() if (p / "config.toml").is_file()):
        run = grancd.load(path)
        e_star = run.config.material().E_star
        first = float(run.series["phi"][1])
        cells = []
        for t in THRESHOLDS:
            jp = series_jamming_point(run.series, e_star, t, wall=args.wall)
            if jp is None:
                cells.append("–")
            else:
                cells.append(f"**{jp.phi:.4f}**" if jp.phi <= first else f"{jp.phi:.4f}")
        print(f"| {path.name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
