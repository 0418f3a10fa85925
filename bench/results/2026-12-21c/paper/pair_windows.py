"""Per-window counters and sampled wall times of two paper-preset runs stopped part-way (not a
test). ``progress.csv`` rows: epoch, run label, last output, last step, last Φ (one per run
every 20 s); the pause of the quiet measurements (``--pause START END``, epochs) is taken out.

    python pair_windows.py progress.csv old_series.csv new_series.csv --pause 1797902152 1797902320
"""

from __future__ import annotations

import argparse
import csv
import json
import pathlib

import numpy as np

from grancd.simulation import read_series

EDGES = [0.835, 0.85, 0.865, 0.875]


def sampled_times(path: str, pause: tuple[float, float]) -> dict[str, np.ndarray]:
    """Run label → array of (wall time without the pause, output)."""
    start, end = pause
    found: dict[str, list[tuple[float, float]]] = {}
    with open(path, newline="") as f:
        for row in csv.reader(f):
            t = float(row[0])
            if t > start:
                t -= min(t, end) - start
            found.setdefault(row[1], []).append((t, float(row[2])))
    return {k: np.array(v) for k, v in found.items()}


def windows(series: dict[str, np.ndarray], times: np.ndarray) -> list[dict]:
    rows = []
    for a, b in zip(EDGES[:-1], EDGES[1:], strict=False):
        oa = np.interp(a, series["phi"], series["output"])
        ob = np.interp(b, series["phi"], series["output"])
        ta = np.interp(oa, times[:, 1], times[:, 0])
        tb = np.interp(ob, times[:, 1], times[:, 0])
        m = (series["output"] > oa) & (series["output"] <= ob)
        steps = series["step"][m].max() - series["step"][m].min() + 32
        rows.append(
            {
                "phi": f"{a}-{b}",
                "wall_s": round(float(tb - ta)),
                "steps": int(steps),
                "ms_per_step": round(1e3 * float(tb - ta) / steps, 1),
                "newton": round(float(series["newton_iterations"][m].sum()) / steps, 2),
                "sweeps": round(float(series["nlgs_sweeps"][m].sum()) / steps, 1),
                "rejected": int(series["rejected_steps"][m].sum()),
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("progress")
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--pause", type=float, nargs=2, default=(0.0, 0.0))
    args = ap.parse_args()
    times = sampled_times(args.progress, tuple(args.pause))
    out = {}
    for label, path in (("old", args.old), ("new", args.new)):
        s = read_series(pathlib.Path(path))
        steps = float(s["step"][-1])
        out[label] = {
            "outputs": int(s["output"][-1]),
            "phi_last": round(float(s["phi"][-1]), 4),
            "steps": int(steps),
            "rejected_total": int(s["rejected_steps"].sum()),
            "newton_per_step_total": round(float(s["newton_iterations"].sum()) / steps, 2),
            "sweeps_per_step_total": round(float(s["nlgs_sweeps"].sum()) / steps, 1),
            "windows": windows(s, times[label]),
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
