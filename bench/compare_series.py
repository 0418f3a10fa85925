"""Compare two compaction series (not a test): Φ_J and σ_yy/E*(Φ) after jamming, e.g. a run of
today's code against a baseline series kept outside the repository.

    python bench/compare_series.py BASE/series.csv NEW/series.csv

Φ_J is :func:`grancd.analysis.jamming_point` on min(top, bottom) σ_yy/E* (``--threshold``,
default 1e-4); E* is read from each run's config.toml when it sits beside the series (else
``--e-star``). The stresses are compared on the Φ grid of the first series from the later Φ_J
+ ``--past-jam`` (default 0.01) on (linear interpolation of log σ in Φ): median, signed median
(a bias) and largest relative difference; the coordination number Z likewise (linear
interpolation, differences relative to the reference's Z). The solver counters (steps,
Newton iterations, sweeps, rejected steps) are summed per Φ window of the reference's Φ_J up to
the Φ both runs reached, with their ratios: what a changed step costs on the same packing.
"""

from __future__ import annotations

import argparse
import json
import pathlib
from dataclasses import dataclass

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


@dataclass
class Curve:
    """One run's observables after its series: Φ, σ_yy/E* (min of the two walls), Z and Φ_J."""

    path: pathlib.Path
    series: dict
    phi: np.ndarray
    sigma: np.ndarray
    z: np.ndarray
    phi_j: float | None

    @classmethod
    def read(cls, path: pathlib.Path, threshold: float, e_star: float | None = None) -> Curve:
        s = read_series(path)
        load = jamming_load(s, wall="min") / _e_star(path, e_star)
        jp = jamming_point(s["strain"], s["phi"], load, threshold)
        return cls(path, s, s["phi"], load, s["z"], None if jp is None else jp.phi)

    def log_sigma_on(self, grid: np.ndarray, phi_from: float = -np.inf) -> np.ndarray:
        """log σ on ``grid``, linear in Φ between the points with σ > 0 and Φ ≥ ``phi_from``
        (NaN outside their range)."""
        order = np.argsort(self.phi)
        phi, sig = self.phi[order], self.sigma[order]
        ok = (sig > 0) & (phi >= phi_from)
        out = np.full(grid.size, np.nan)
        if ok.sum() >= 2:
            inside = (grid >= phi[ok][0]) & (grid <= phi[ok][-1])
            out[inside] = np.interp(grid[inside], phi[ok], np.log(sig[ok]))
        return out

    def summary(self) -> dict:
        return {
            "path": str(self.path),
            "outputs": len(self.phi),
            "steps": int(self.series["step"][-1]),
            "phi_final": float(self.phi[-1]),
            "phi_j": self.phi_j,
        }


def _differences(signed: np.ndarray) -> dict:
    rel = np.abs(signed)
    return {
        "median": float(np.median(rel)),
        "signed_median": float(np.median(signed)),
        "max": float(rel.max()),
    }


def compare(ref: Curve, other: Curve, past_jam: float, from_phi: float = 0.0) -> dict:
    """Φ_J shift and the relative differences of σ and Z past the later Φ_J + ``past_jam`` (and
    from ``from_phi`` on), on the reference's Φ grid (no entries for what cannot be compared)."""
    out: dict = {}
    if ref.phi_j is None or other.phi_j is None:
        return out
    out["delta_phi_j"] = other.phi_j - ref.phi_j
    lo = max(max(ref.phi_j, other.phi_j) + past_jam, from_phi)
    hi = min(ref.phi[-1], other.phi[-1])
    keep = (ref.phi >= lo) & (ref.phi <= hi) & (ref.sigma > 0)
    log_sigma = other.log_sigma_on(ref.phi)
    keep &= np.isfinite(log_sigma)
    grid = ref.phi[keep]
    if grid.size:
        sigma = np.exp(log_sigma[keep])
        order = np.argsort(other.phi)
        out["sigma_rel_diff"] = {
            "phi_range": [float(grid[0]), float(grid[-1])],
            "points": int(grid.size),
            **_differences(sigma / ref.sigma[keep] - 1.0),
        }
        z = np.interp(grid, other.phi[order], other.z[order])
        out["z_rel_diff"] = _differences(z / ref.z[keep] - 1.0)
    return out


#: Solver counters of series.csv summed per window (each output's counters belong to the
#: interval that ends at it).
COUNTERS = ("newton_iterations", "nlgs_sweeps", "rejected_steps")


def counters(ref: Curve, other: Curve, width: float = 0.05) -> dict:
    """Steps, Newton iterations, sweeps and rejected steps of each run per Φ window of the
    reference's Φ_J (before it, Φ_J … Φ_J + ``width``, beyond), up to the Φ both reached, and
    their ratios other / reference: what a changed step costs on the same packing."""
    if ref.phi_j is None:
        return {}
    end = min(ref.phi[-1], other.phi[-1])
    edges = {
        "before": (-np.inf, ref.phi_j),
        "jamming": (ref.phi_j, ref.phi_j + width),
        "beyond": (ref.phi_j + width, np.inf),
    }
    out: dict = {"phi_end": float(end)}
    for name, (lo, hi) in edges.items():
        row: dict = {}
        for label, c in (("reference", ref), ("other", other)):
            s = c.series
            # an interval belongs to the window its output lands in, until either run stops
            done = np.maximum.accumulate(c.phi) <= end
            inside = (c.phi >= lo) & (c.phi < hi) & done
            steps = np.diff(np.concatenate(([0.0], s["step"])))
            row[label] = {"outputs": int(inside.sum()), "steps": float(steps[inside].sum())}
            row[label] |= {k: float(s[k][inside].sum()) for k in COUNTERS}
        row["ratio"] = {
            k: row["other"][k] / row["reference"][k] if row["reference"][k] else None
            for k in ("steps", *COUNTERS)
        }
        out[name] = row
    return out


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

    ref, other = (
        Curve.read(pathlib.Path(p), args.threshold, args.e_star)
        for p in (args.reference, args.other)
    )
    out: dict = {"threshold": args.threshold, "reference": ref.summary(), "other": other.summary()}
    out.update(compare(ref, other, args.past_jam))
    out["counters"] = counters(ref, other)
    print(json.dumps(out, indent=2))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
