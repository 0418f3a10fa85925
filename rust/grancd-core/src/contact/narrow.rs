//! Narrow phase: node-to-segment detection of the boundary nodes of a candidate particle against
//! the closed counter-clockwise boundary polyline of an antagonist particle
//! (docs/method.md#detection).
//!
//! For each candidate node `c` (position `x_c`, outward normal `n_c` = normalised mean of its two
//! adjacent segment normals) the closest antagonist feature is found (minimum Euclidean distance
//! to the segments, ties broken towards a segment interior, then the lower index), then:
//! - closest point inside segment `[a, b]` (rule 3; rule 5 at a concave vertex, where the closest
//!   of the two segments is the one with the smaller `|g|`): `n = n_s`, `g = (x_c - x_a) . n_s`,
//!   `xi = (x_c - x_a) . (x_b - x_a) / |x_b - x_a|^2`;
//! - closest point is a vertex `v`, or the node is within `1e-3 d_a` of one (rule 4): for a convex vertex with `|x_c - x_v| > 1e-3 d_a`,
//!   `n = (x_c - x_v) / |x_c - x_v|`, `g = |x_c - x_v|`; otherwise (node on the vertex, or in the
//!   inner cone of a concave vertex, i.e. penetrating) `n` = normalised mean of the two segment
//!   normals and `g = (x_c - x_v) . n`. The contact is recorded on segment `[v, v + 1]`, `xi = 0`;
//! - orientation (rule 1): accepted only if `n_c . n < -1e-3` (for segment contacts `n = n_s`);
//! - alert (rule 2): accepted only if `g <= d_a`.
//!
//! One contact per (candidate node, antagonist body) (rule 6 is applied by the caller, which runs
//! every overlapping pair), except that with a concave-vertex turn > 0 a node near a vertex
//! turning inward by at least that much is also held against the vertex's other segment
//! (docs/method.md#concave-vertices).

use super::broad::Aabb2;
use super::geom::{cross, dot, normalize, segment_normal, sub};
use super::record::{Antagonist, Contact, ContactKind};
use crate::error::{GrancdError, Result};

/// Orientation threshold of rule 1: `n_c . n < -ORIENTATION_TOL`, i.e. the candidate's outward
/// normal within 84° of the reversed contact normal. A threshold of 1e-3 (the first choice)
/// accepted a node on a flat face against a perpendicular face of a corner that had sunk into that
/// face, which then acted as a wall in front of a sliding block (test
/// `block_slides_on_meshed_slab_*`).
pub const ORIENTATION_TOL: f64 = 0.1;

/// Relative threshold (times the alert distance) below which a node is taken to sit on a vertex.
pub const VERTEX_TOL: f64 = 1e-3;

/// Geometry of one node-to-polyline contact, in the antagonist's boundary-local numbering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeGeometry {
    pub seg_start: usize,
    pub seg_end: usize,
    pub xi: f64,
    /// Unit normal from the antagonist toward the candidate.
    pub normal: [f64; 2],
    /// Signed gap (negative = penetration).
    pub gap: f64,
    pub kind: ContactKind,
}

/// Check a particle boundary: at least 3 nodes, finite coordinates, no zero-length segment.
pub fn validate_boundary(boundary: &[[f64; 2]], particle: usize) -> Result<()> {
    let n = boundary.len();
    if n < 3 {
        return Err(GrancdError::InvalidInput(format!(
            "particle {particle}: boundary polyline needs at least 3 nodes, got {n}"
        )));
    }
    for (k, x) in boundary.iter().enumerate() {
        if !(x[0].is_finite() && x[1].is_finite()) {
            return Err(GrancdError::InvalidInput(format!(
                "particle {particle}: boundary node {k} has a non-finite position {x:?}"
            )));
        }
        let d = sub(boundary[(k + 1) % n], *x);
        if dot(d, d) == 0.0 {
            return Err(GrancdError::InvalidInput(format!(
                "particle {particle}: boundary segment {k} has zero length"
            )));
        }
    }
    Ok(())
}

/// Outward normal of candidate node `k` of a CCW polyline: normalised mean of the normals of its
/// two adjacent segments (the next segment's normal if they cancel).
pub fn node_normal(boundary: &[[f64; 2]], k: usize) -> [f64; 2] {
    let n = boundary.len();
    let prev = boundary[(k + n - 1) % n];
    let x = boundary[k];
    let next = boundary[(k + 1) % n];
    let n1 = segment_normal(prev, x);
    let n2 = segment_normal(x, next);
    normalize([n1[0] + n2[0], n1[1] + n2[1]]).unwrap_or(n2)
}

/// Closest segment of a polyline to a point.
#[derive(Debug, Clone, Copy)]
struct Closest {
    seg: usize,
    /// Unclamped projection parameter.
    xi: f64,
    dist2: f64,
}

fn closest_segment(
    boundary: &[[f64; 2]],
    x: [f64; 2],
    segments: impl Iterator<Item = usize>,
) -> Option<Closest> {
    let n = boundary.len();
    let mut best: Option<Closest> = None;
    for k in segments {
        let a = boundary[k];
        let d = sub(boundary[(k + 1) % n], a);
        let r = sub(x, a);
        let xi = dot(r, d) / dot(d, d);
        let s = xi.clamp(0.0, 1.0);
        let e = [r[0] - s * d[0], r[1] - s * d[1]];
        let dist2 = dot(e, e);
        let interior = (0.0..=1.0).contains(&xi);
        let better = match best {
            None => true,
            Some(b) => {
                dist2 < b.dist2 || (dist2 == b.dist2 && interior && !(0.0..=1.0).contains(&b.xi))
            }
        };
        if better {
            best = Some(Closest { seg: k, xi, dist2 });
        }
    }
    best
}

/// Contact geometry for the closest feature (no orientation or alert filtering yet).
fn classify(boundary: &[[f64; 2]], x: [f64; 2], cl: Closest, alert: f64) -> NodeGeometry {
    let n = boundary.len();
    let k = cl.seg;
    let a = boundary[k];
    let b = boundary[(k + 1) % n];
    // a node on a vertex (within VERTEX_TOL d_a) is treated as node-to-vertex whatever xi is
    let near_end = if cl.xi < 0.5 { a } else { b };
    let r_end = sub(x, near_end);
    let on_vertex = dot(r_end, r_end).sqrt() <= VERTEX_TOL * alert;
    if (0.0..=1.0).contains(&cl.xi) && !on_vertex {
        let ns = segment_normal(a, b);
        let gap = dot(sub(x, a), ns);
        // Concave-vertex case (rule 5): the nearer end is a concave vertex and the node also
        // projects inside the other segment adjacent to it. The closest segment is the one with
        // the smaller |g| already.
        let (v, other) = if cl.xi < 0.5 {
            (k, (k + n - 1) % n)
        } else {
            ((k + 1) % n, (k + 1) % n)
        };
        let vp = boundary[(v + n - 1) % n];
        let vn = boundary[(v + 1) % n];
        let concave = cross(sub(boundary[v], vp), sub(vn, boundary[v])) < 0.0;
        let kind = if concave {
            let oa = boundary[other];
            let od = sub(boundary[(other + 1) % n], oa);
            let oxi = dot(sub(x, oa), od) / dot(od, od);
            if (0.0..=1.0).contains(&oxi) {
                ContactKind::ConcaveVertex
            } else {
                ContactKind::NodeSegment
            }
        } else {
            ContactKind::NodeSegment
        };
        return NodeGeometry {
            seg_start: k,
            seg_end: (k + 1) % n,
            xi: cl.xi,
            normal: ns,
            gap,
            kind,
        };
    }
    // closest point is a vertex
    let v = if cl.xi < 0.5 { k } else { (k + 1) % n };
    let xv = boundary[v];
    let xp = boundary[(v + n - 1) % n];
    let xn = boundary[(v + 1) % n];
    let n1 = segment_normal(xp, xv);
    let n2 = segment_normal(xv, xn);
    let mean = normalize([n1[0] + n2[0], n1[1] + n2[1]]).unwrap_or(n2);
    let convex = cross(sub(xv, xp), sub(xn, xv)) > 0.0;
    let r = sub(x, xv);
    let dist = dot(r, r).sqrt();
    let radial = [r[0] / dist, r[1] / dist];
    let (normal, gap, kind) = if convex && dist > VERTEX_TOL * alert && dot(radial, mean) > 0.0 {
        (radial, dist, ContactKind::NodeVertex)
    } else {
        let kind = if convex {
            ContactKind::NodeVertex
        } else {
            ContactKind::ConcaveVertex
        };
        (mean, dot(r, mean), kind)
    };
    NodeGeometry {
        seg_start: v,
        seg_end: (v + 1) % n,
        xi: 0.0,
        normal,
        gap,
        kind,
    }
}

fn accept(g: NodeGeometry, n_c: [f64; 2], alert: f64) -> Option<NodeGeometry> {
    (dot(n_c, g.normal) < -ORIENTATION_TOL && g.gap <= alert).then_some(g)
}

/// Detect candidate node `node` of the polyline `candidate` against the polyline `antagonist`
/// by a scan over all antagonist segments (reference implementation, also handy for tests).
/// Returns `None` if the node is rejected by the orientation or alert rules.
pub fn detect_node(
    candidate: &[[f64; 2]],
    node: usize,
    antagonist: &[[f64; 2]],
    alert: f64,
) -> Result<Option<NodeGeometry>> {
    validate_boundary(candidate, 0)?;
    validate_boundary(antagonist, 1)?;
    if node >= candidate.len() {
        return Err(GrancdError::InvalidInput(format!(
            "candidate node {node} out of range (boundary has {} nodes)",
            candidate.len()
        )));
    }
    if !(alert.is_finite() && alert > 0.0) {
        return Err(GrancdError::invalid_parameter(
            "alert distance",
            alert,
            "> 0",
        ));
    }
    let x = candidate[node];
    let cl = closest_segment(antagonist, x, 0..antagonist.len())
        .expect("validated boundary has segments");
    let g = classify(antagonist, x, cl, alert);
    Ok(accept(g, node_normal(candidate, node), alert))
}

/// Per-thread scratch of the pair detection.
#[derive(Default)]
pub(crate) struct PairScratch {
    near: Vec<usize>,
}

/// Counters of one pair detection.
#[derive(Default, Clone, Copy)]
pub(crate) struct PairCounters {
    pub nodes_tested: usize,
    pub full_scans: usize,
}

/// Detect all nodes of `cand` (particle `p`, inflated AABB `cand_box`) against the polyline `ant`
/// (particle `q`, inflated AABB `ant_box`); both boundaries validated by the caller.
///
/// Only nodes inside `ant_box` are tested. The closest segment is first searched among the
/// antagonist segments whose tight AABB meets `cand_box`: any other segment is farther than `d_a`
/// from every candidate node, so a best distance `<= d_a` there is the global best. If the best
/// near distance exceeds `d_a`, the node is rejected unless the near feature says the node is
/// inside (penetration deeper than `d_a`), in which case all segments are scanned.
#[allow(clippy::too_many_arguments)]
pub(crate) fn detect_pair(
    p: usize,
    cand: &[[f64; 2]],
    cand_box: &Aabb2,
    q: usize,
    ant: &[[f64; 2]],
    ant_box: &Aabb2,
    alert: f64,
    friction: f64,
    concave_turn: f64,
    scratch: &mut PairScratch,
    counters: &mut PairCounters,
    out: &mut Vec<(Contact, ContactKind)>,
) {
    let n = ant.len();
    scratch.near.clear();
    for k in 0..n {
        let a = ant[k];
        let b = ant[(k + 1) % n];
        let seg = Aabb2 {
            mins: [a[0].min(b[0]), a[1].min(b[1])],
            maxs: [a[0].max(b[0]), a[1].max(b[1])],
        };
        if seg.intersects(cand_box) {
            scratch.near.push(k);
        }
    }
    if scratch.near.is_empty() {
        return;
    }
    let alert2 = alert * alert;
    for (c, &x) in cand.iter().enumerate() {
        if !ant_box.contains_point(x) {
            continue;
        }
        counters.nodes_tested += 1;
        let Some(mut cl) = closest_segment(ant, x, scratch.near.iter().copied()) else {
            continue;
        };
        let mut geom = classify(ant, x, cl, alert);
        if cl.dist2 > alert2 {
            if geom.gap > alert {
                continue;
            }
            counters.full_scans += 1;
            cl = closest_segment(ant, x, 0..n).expect("non-empty polyline");
            geom = classify(ant, x, cl, alert);
        }
        let n_c = node_normal(cand, c);
        let Some(g) = accept(geom, n_c, alert) else {
            continue;
        };
        let second = (concave_turn > 0.0)
            .then(|| concave_second(ant, x, &g, alert, concave_turn))
            .flatten()
            .and_then(|g2| accept(g2, n_c, alert));
        for (g, is_second) in std::iter::once((g, false)).chain(second.map(|g2| (g2, true))) {
            let normal = g.normal;
            out.push((
                Contact {
                    candidate: p,
                    node: c,
                    antagonist: Antagonist::Particle {
                        particle: q,
                        seg_start: g.seg_start,
                        seg_end: g.seg_end,
                        xi: g.xi,
                    },
                    normal,
                    tangent: [normal[1], -normal[0]],
                    gap: g.gap,
                    friction,
                    second: is_second,
                },
                g.kind,
            ));
        }
    }
}

/// The contact of a node on the other segment of the concave vertex its segment contact `g` is
/// near (within `alert`), when the boundary turns inward there by at least `min_turn`: outside
/// a concave vertex is outside both segments' lines, so holding the node against one of them
/// lets a step carry it across the other unseen.
fn concave_second(
    ant: &[[f64; 2]],
    x: [f64; 2],
    g: &NodeGeometry,
    alert: f64,
    min_turn: f64,
) -> Option<NodeGeometry> {
    let n = ant.len();
    let k = g.seg_start;
    if g.normal != segment_normal(ant[k], ant[(k + 1) % n]) {
        return None; // a vertex contact
    }
    let (v, other) = if g.xi < 0.5 {
        (k, (k + n - 1) % n)
    } else {
        ((k + 1) % n, (k + 1) % n)
    };
    let xv = ant[v];
    let r = sub(x, xv);
    if dot(r, r) > alert * alert {
        return None;
    }
    let e1 = sub(xv, ant[(v + n - 1) % n]);
    let e2 = sub(ant[(v + 1) % n], xv);
    let sin_turn = cross(e1, e2) / (dot(e1, e1) * dot(e2, e2)).sqrt();
    if sin_turn > -min_turn.sin() {
        return None; // convex, or too flat to matter
    }
    let a = ant[other];
    let normal = segment_normal(a, ant[(other + 1) % n]);
    Some(NodeGeometry {
        seg_start: other,
        seg_end: (other + 1) % n,
        xi: if other == v { 0.0 } else { 1.0 },
        normal,
        gap: dot(sub(x, a), normal),
        kind: ContactKind::ConcaveVertex,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNIT_SQUARE: [[f64; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// Axis-aligned CCW square [x0, x1] x [y0, y1].
    fn square(x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<[f64; 2]> {
        vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    }

    /// CCW diamond with bottom vertex at `b` and half-diagonal `r` (node 0 = bottom vertex).
    fn diamond_bottom(b: [f64; 2], r: f64) -> Vec<[f64; 2]> {
        vec![
            b,
            [b[0] + r, b[1] + r],
            [b[0], b[1] + 2.0 * r],
            [b[0] - r, b[1] + r],
        ]
    }

    #[test]
    fn node_over_segment_separated_and_penetrating() {
        // candidate square above the top face (segment 2: (1,1) -> (0,1), n_s = (0, 1))
        for (y0, gap) in [(1.02, 0.02), (0.98, -0.02)] {
            let cand = square(0.2, 0.3, y0, y0 + 0.1);
            let g0 = detect_node(&cand, 0, &UNIT_SQUARE, 0.05).unwrap().unwrap();
            let g1 = detect_node(&cand, 1, &UNIT_SQUARE, 0.05).unwrap().unwrap();
            for (g, xi) in [(g0, 0.8), (g1, 0.7)] {
                assert_eq!((g.seg_start, g.seg_end), (2, 3));
                assert!(close(g.xi, xi, 1e-14), "xi {}", g.xi);
                assert!(close(g.gap, gap, 1e-14), "gap {}", g.gap);
                assert_eq!(g.normal, [0.0, 1.0]);
                assert_eq!(g.kind, ContactKind::NodeSegment);
            }
            // top nodes: g = gap + 0.1 > alert (and facing away)
            assert!(detect_node(&cand, 2, &UNIT_SQUARE, 0.05).unwrap().is_none());
            assert!(detect_node(&cand, 3, &UNIT_SQUARE, 0.05).unwrap().is_none());
        }
    }

    #[test]
    fn alert_distance_cutoff() {
        let d_a = 0.05;
        let below = square(0.4, 0.5, 1.0 + d_a * (1.0 - 1e-9), 1.2);
        let above = square(0.4, 0.5, 1.0 + d_a * (1.0 + 1e-9), 1.2);
        let g = detect_node(&below, 0, &UNIT_SQUARE, d_a).unwrap().unwrap();
        assert!(close(g.gap, d_a, 1e-9 * d_a + 1e-15));
        assert!(detect_node(&above, 0, &UNIT_SQUARE, d_a).unwrap().is_none());
    }

    #[test]
    fn node_to_convex_vertex() {
        // bottom vertex of a diamond at (1.03, 1.04): 0.05 from the corner (1, 1), radial normal
        let cand = diamond_bottom([1.03, 1.04], 0.1);
        let g = detect_node(&cand, 0, &UNIT_SQUARE, 0.06).unwrap().unwrap();
        assert_eq!(g.kind, ContactKind::NodeVertex);
        assert_eq!((g.seg_start, g.seg_end), (2, 3));
        assert_eq!(g.xi, 0.0);
        assert!(close(g.gap, 0.05, 1e-14), "gap {}", g.gap);
        assert!(close(g.normal[0], 0.6, 1e-12) && close(g.normal[1], 0.8, 1e-12));
        // out of range at a smaller alert distance
        assert!(detect_node(&cand, 0, &UNIT_SQUARE, 0.049)
            .unwrap()
            .is_none());
        // node exactly on the vertex: mean normal, zero gap
        let on = diamond_bottom([1.0, 1.0], 0.1);
        let g = detect_node(&on, 0, &UNIT_SQUARE, 0.06).unwrap().unwrap();
        let s = std::f64::consts::FRAC_1_SQRT_2;
        assert!(close(g.normal[0], s, 1e-15) && close(g.normal[1], s, 1e-15));
        assert_eq!(g.gap, 0.0);
    }

    /// Antagonist with a concave vertex at node 3 = (1, 0.5) (a V notch opening upward).
    const NOTCHED: [[f64; 2]; 5] = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 0.5], [0.0, 1.0]];

    #[test]
    fn concave_vertex_keeps_smaller_gap() {
        // (1.02, 0.6) projects inside both segments 2 and 3; |g_2| = 0.0805 < |g_3| = 0.0984
        let cand = diamond_bottom([1.02, 0.6], 0.1);
        let g = detect_node(&cand, 0, &NOTCHED, 0.12).unwrap().unwrap();
        let s5 = 5f64.sqrt();
        assert_eq!(g.kind, ContactKind::ConcaveVertex);
        assert_eq!((g.seg_start, g.seg_end), (2, 3));
        assert!(close(g.xi, 0.944, 1e-14), "xi {}", g.xi);
        assert!(close(g.gap, 0.18 / s5, 1e-14), "gap {}", g.gap);
        assert!(close(g.normal[0], -1.0 / s5, 1e-15) && close(g.normal[1], 2.0 / s5, 1e-15));
        // mirror position: the other segment is kept
        let cand = diamond_bottom([0.98, 0.6], 0.1);
        let g = detect_node(&cand, 0, &NOTCHED, 0.12).unwrap().unwrap();
        assert_eq!((g.seg_start, g.seg_end), (3, 4));
        assert!(close(g.xi, 0.056, 1e-14), "xi {}", g.xi);
        assert!(close(g.gap, 0.18 / s5, 1e-14));
        assert!(close(g.normal[0], 1.0 / s5, 1e-15) && close(g.normal[1], 2.0 / s5, 1e-15));
    }

    /// Contacts of node 0 of `cand` against `NOTCHED` as the pair detection finds them.
    fn node0_contacts(cand: &[[f64; 2]], alert: f64, concave_turn: f64) -> Vec<Contact> {
        let mut out = Vec::new();
        detect_pair(
            1,
            cand,
            &Aabb2::from_points(cand, alert).unwrap(),
            0,
            &NOTCHED,
            &Aabb2::from_points(&NOTCHED, alert).unwrap(),
            alert,
            0.0,
            concave_turn,
            &mut PairScratch::default(),
            &mut PairCounters::default(),
            &mut out,
        );
        out.into_iter()
            .map(|(c, _)| c)
            .filter(|c| c.node == 0)
            .collect()
    }

    #[test]
    fn a_node_near_a_concave_vertex_is_held_against_both_segments() {
        // NOTCHED turns inward at vertex 3 by asin(0.8) = 0.927 rad; the node (1.02, 0.6) is
        // 0.102 from it, nearer to segment 2 (g 0.18/√5) than to segment 3 (g 0.22/√5)
        let cand = diamond_bottom([1.02, 0.6], 0.1);
        let s5 = 5f64.sqrt();
        let off = node0_contacts(&cand, 0.12, 0.0);
        assert_eq!(off.len(), 1);
        let on = node0_contacts(&cand, 0.12, 0.9);
        assert_eq!(on.len(), 2);
        assert_eq!(on[0], off[0], "the nearer segment's contact is unchanged");
        let c = on[1];
        assert!(c.second && c.key().second && c.key() > on[0].key());
        match c.antagonist {
            Antagonist::Particle {
                particle,
                seg_start,
                seg_end,
                xi,
            } => assert_eq!((particle, seg_start, seg_end, xi), (0, 3, 4, 0.0)),
            Antagonist::Wall { .. } => panic!("a particle contact"),
        }
        assert!(close(c.normal[0], 1.0 / s5, 1e-15) && close(c.normal[1], 2.0 / s5, 1e-15));
        assert!(close(c.gap, 0.22 / s5, 1e-14), "gap {}", c.gap);
        // a vertex turning less than the threshold, or farther than the alert distance
        assert_eq!(node0_contacts(&cand, 0.12, 0.93).len(), 1);
        assert_eq!(node0_contacts(&cand, 0.1, 0.9).len(), 1);
        // on the other side of the notch the node is held against segment 2 too, at xi = 1
        let cand = diamond_bottom([0.97, 0.6], 0.1);
        let on = node0_contacts(&cand, 0.12, 0.9);
        assert_eq!(on.len(), 2);
        match on[1].antagonist {
            Antagonist::Particle { seg_start, xi, .. } => assert_eq!((seg_start, xi), (2, 1.0)),
            Antagonist::Wall { .. } => panic!("a particle contact"),
        }
        assert!(close(on[1].gap, 0.23 / s5, 1e-14), "gap {}", on[1].gap);
    }

    #[test]
    fn outside_a_concave_vertex_both_gaps_are_positive_and_inside_one_is_not() {
        // the pair of constraints is exact there: the outside is where both lines' gaps are >= 0
        for (dx, dy, outside) in [
            (-0.06, 0.08, true),
            (0.03, 0.05, true),
            (0.0, 0.01, true),
            (0.05, 0.0, false),
            (-0.05, 0.0, false),
            (0.01, -0.01, false),
        ] {
            let x = [1.0 + dx, 0.5 + dy];
            let on = node0_contacts(&diamond_bottom(x, 0.1), 0.12, 0.5);
            let gaps: Vec<f64> = on.iter().map(|c| c.gap).collect();
            if outside {
                assert_eq!(gaps.len(), 2, "{x:?}");
                assert!(gaps.iter().all(|&g| g >= 0.0), "{x:?}: {gaps:?}");
            } else {
                assert!(gaps.iter().any(|&g| g < 0.0), "{x:?}: {gaps:?}");
            }
        }
    }

    #[test]
    fn concave_vertex_inner_cone_penetration() {
        // (1, 0.45) lies 0.05 below the notch vertex, inside the body, outside both projections
        let cand = diamond_bottom([1.0, 0.45], 0.1);
        let g = detect_node(&cand, 0, &NOTCHED, 0.12).unwrap().unwrap();
        assert_eq!(g.kind, ContactKind::ConcaveVertex);
        assert_eq!((g.seg_start, g.xi), (3, 0.0));
        assert!(close(g.gap, -0.05, 1e-14), "gap {}", g.gap);
        assert!(close(g.normal[0], 0.0, 1e-15) && close(g.normal[1], 1.0, 1e-15));
    }

    #[test]
    fn orientation_rejects_far_side_nodes() {
        // candidate straddles the top face: its top nodes sit 0.01 above the face but face
        // upward (n_c . n_s = +0.707): rejected; its bottom nodes are inside (g = -0.1), facing
        // the face (n_c . n_s = -0.707): accepted
        let cand = square(0.4, 0.6, 0.9, 1.01);
        let mut found = Vec::new();
        for k in 0..4 {
            if let Some(g) = detect_node(&cand, k, &UNIT_SQUARE, 0.05).unwrap() {
                found.push((k, g));
            }
        }
        assert_eq!(found.len(), 2);
        assert_eq!((found[0].0, found[1].0), (0, 1));
        for ((_, g), xi) in found.iter().zip([0.6, 0.4]) {
            assert_eq!((g.seg_start, g.seg_end), (2, 3));
            assert!(close(g.gap, -0.1, 1e-14) && close(g.xi, xi, 1e-14));
        }
        // a node with g = 0.01 but facing away is rejected even though it is within alert
        let cand = square(0.4, 0.6, 0.9, 1.01);
        assert!(close(UNIT_SQUARE[2][1] + 0.01, cand[2][1], 1e-15));
        assert!(detect_node(&cand, 2, &UNIT_SQUARE, 0.05).unwrap().is_none());
    }

    #[test]
    fn invalid_input_is_an_error() {
        let cand = square(0.0, 1.0, 2.0, 3.0);
        assert!(detect_node(&cand, 4, &UNIT_SQUARE, 0.1).is_err());
        assert!(detect_node(&cand, 0, &UNIT_SQUARE, 0.0).is_err());
        assert!(detect_node(&cand[..2], 0, &UNIT_SQUARE, 0.1).is_err());
        let dup = [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(validate_boundary(&dup, 0).is_err());
        let nan = [[0.0, 0.0], [1.0, f64::NAN], [0.0, 1.0]];
        assert!(validate_boundary(&nan, 0).is_err());
    }
}
