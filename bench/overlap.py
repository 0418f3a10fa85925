"""How deep boundary nodes sit inside other particles, both ways (a diagnostic, not a test).

Non-symmetric detection (the default) constrains the nodes of the candidate particle only, the
one of higher index in a pair; the antagonist's nodes may enter the candidate unseen, and the
penetration guard, which re-detects with the step's rules, does not see them either. This reads a
run directory's last checkpoint and measures every boundary node that lies inside another
particle's boundary polygon: its distance to that polygon, in units of the median boundary
segment. It also counts the sharp concave vertices of the boundaries (turning by less than
``--concave`` degrees), where such nodes leave notches.

    python bench/overlap.py RUN [RUN ...]
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np
from matplotlib.path import Path

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from contact_step import from_checkpoint  # noqa: E402


def segments(polygon: np.ndarray) -> np.ndarray:
    """Edge vectors of a closed polygon: vertex k to vertex k + 1."""
    return np.roll(polygon, -1, 0) - polygon


def distance_to_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    a, d = polygon, segments(polygon)
    r = points[:, None, :] - a[None]
    t = np.clip((r * d[None]).sum(2) / (d * d).sum(1)[None], 0.0, 1.0)
    e = r - t[..., None] * d[None]
    return np.sqrt((e**2).sum(2)).min(1)


def turning_degrees(boundary: np.ndarray) -> np.ndarray:
    after = segments(boundary)
    before = np.roll(after, 1, 0)
    cross = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
    return np.degrees(np.arctan2(cross, (before * after).sum(1)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=pathlib.Path, nargs="+", help="run directories with a checkpoint")
    ap.add_argument("--concave", type=float, default=-15.0, help="sharp-vertex threshold (deg)")
    ap.add_argument("--deepest", type=int, default=4, help="list this many of the deepest nodes")
    args = ap.parse_args()
    for run in args.runs:
        system, meshes, cfg = from_checkpoint(run, {})
        boundaries = [
            np.asarray(system.positions(p)).reshape(-1, 2)[np.asarray(meshes[p].boundary)]
            for p in range(system.n_particles)
        ]
        segment = float(np.median([np.linalg.norm(segments(b), axis=1) for b in boundaries]))
        centres = np.array([b.mean(0) for b in boundaries])
        reach = np.array([np.linalg.norm(b - b.mean(0), axis=1).max() for b in boundaries])
        found: list[tuple[float, int, int, int, bool]] = []
        for p, bp in enumerate(boundaries):
            for q, bq in enumerate(boundaries):
                if p == q or np.linalg.norm(centres[p] - centres[q]) > reach[p] + reach[q]:
                    continue
                inside = Path(bq).contains_points(bp)
                if inside.any():
                    depth = distance_to_polygon(bp[inside], bq) / segment
                    for node, d in zip(np.flatnonzero(inside), depth, strict=True):
                        found.append((float(d), p, int(node), q, p > q))
        found.sort(reverse=True)
        depth = np.array([f[0] for f in found]) if found else np.zeros(1)
        unseen = np.array([f[0] for f in found if not f[4]]) if found else np.zeros(1)
        turns = [turning_degrees(b) for b in boundaries]
        sharp = [int(np.sum(t < args.concave)) for t in turns]
        print(
            f"{run}: {cfg.material.element}, ν {cfg.material.nu}, μ_f {cfg.contact.friction}, "
            f"{'symmetric' if cfg.solver.symmetric_detection else 'non-symmetric'} detection, "
            f"step {system.step}"
        )
        print(
            f"  nodes inside another particle: {len(found)}; depth in segments (median "
            f"segment {segment:.3e} m): p50 {np.median(depth):.4f}, p99 "
            f"{np.percentile(depth, 99):.4f}, max {depth.max():.4f}; deeper than 0.01: "
            f"{int(np.sum(depth > 0.01))}, than 0.1: {int(np.sum(depth > 0.1))}"
        )
        print(
            f"  of them antagonist nodes (unseen by non-symmetric detection): "
            f"{int(np.sum(unseen > 0))}, max {unseen.max():.4f}; vertices turning below "
            f"{args.concave:g}°: {sum(sharp)}, on {sum(s > 0 for s in sharp)} particles"
        )
        # each node inside spans a triangle over its two segments: about depth × segment
        lens = float(np.sum(depth)) * segment**2
        area = float(np.sum(system.particle_areas()))
        print(f"  overlap area (Σ depth × segment²) over the particles' area: {lens / area:.2e}")
        for d, p, node, q, _ in found[: args.deepest]:
            print(f"    particle {p} node {node} inside particle {q}: {d:.3f} segments")


if __name__ == "__main__":
    main()
