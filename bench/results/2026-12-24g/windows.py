"""Per-Φ-window counters of two runs of the same packing (a diagnostic): outputs, steps, rejected
steps, Newton iterations and sweeps on the windows of Φ that both runs cover, from their
``series.csv`` (cumulative ``step``, per-output counters).

    python bench/results/2026-12-24g/windows.py A/series.csv.gz B/series.csv
"""

from __future__ import annotations

import csv
import gzip
import sys

EDGES = [0.80, 0.864, 0.90, 0.93, 0.95, 0.96, 0.966, 0.971]


def load(path: str) -> list[dict[str, str]]:
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        return list(csv.DictReader(f))


def window(rows: list[dict[str, str]], lo: float, hi: float) -> tuple[float, ...] | None:
    """(outputs, steps, rejected, Newton iterations, sweeps) of the outputs with lo ≤ Φ < hi."""
    picked = [i for i, r in enumerate(rows) if lo <= float(r["phi"]) < hi]
    if not picked:
        return None
    first, last = picked[0], picked[-1]
    steps_before = float(rows[first - 1]["step"]) if first > 0 else 0.0
    sel = rows[first : last + 1]
    return (
        len(sel),
        float(rows[last]["step"]) - steps_before,
        sum(float(r["rejected_steps"]) for r in sel),
        sum(float(r["newton_iterations"]) for r in sel),
        sum(float(r["nlgs_sweeps"]) for r in sel),
    )


def main() -> None:
    a, b = load(sys.argv[1]), load(sys.argv[2])
    phi_max = min(float(a[-1]["phi"]), float(b[-1]["phi"]))
    edges = [e for e in EDGES if e < phi_max] + [phi_max]
    print(f"common Φ up to {phi_max:.4f}")
    print("Φ window | outputs | steps | rejected | Newton | sweeps   (A / B)")
    for lo, hi in zip(edges, edges[1:], strict=False):
        wa, wb = window(a, lo, hi), window(b, lo, hi)
        if wa is None or wb is None:
            continue
        cells = " | ".join(f"{x:.0f} / {y:.0f}" for x, y in zip(wa, wb, strict=True))
        print(f"{lo:.3f}-{hi:.3f} | {cells}")


if __name__ == "__main__":
    main()
