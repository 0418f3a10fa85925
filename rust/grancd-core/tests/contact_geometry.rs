//! Contact geometry tests (docs/verification.md#contact-geometry): detection on discretised
//! circles, Bvh against brute force, virtual power on detected contacts, warm start under rotation,
//! walls.

use std::collections::HashSet;
use std::f64::consts::PI;

use grancd_core::contact::{
    box_walls, brute_force_pairs, detect_node, Aabb2, Antagonist, BroadPhase, Contact, ContactKey,
    ContactKind, DetectionParams, Detector, Wall, WarmStart,
};

/// Small deterministic generator (SplitMix64), uniform in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

/// CCW regular `n`-gon inscribed in the circle (centre `c`, radius `r`), node k at angle
/// `phase + 2 pi k / n`.
fn ngon(c: [f64; 2], r: f64, n: usize, phase: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| {
            let a = phase + 2.0 * PI * k as f64 / n as f64;
            [c[0] + r * a.cos(), c[1] + r * a.sin()]
        })
        .collect()
}

fn norm(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

const R: f64 = 0.01;
const NB: usize = 64;

fn segment_length() -> f64 {
    2.0 * R * (PI / NB as f64).sin()
}

fn sagitta() -> f64 {
    R * (1.0 - (PI / NB as f64).cos())
}

/// Antagonist contact point `(1 - xi) x_a + xi x_b`.
fn antagonist_point(c: &Contact, boundaries: &[Vec<[f64; 2]>]) -> [f64; 2] {
    match c.antagonist {
        Antagonist::Particle {
            particle,
            seg_start,
            seg_end,
            xi,
        } => {
            let a = boundaries[particle][seg_start];
            let b = boundaries[particle][seg_end];
            [(1.0 - xi) * a[0] + xi * b[0], (1.0 - xi) * a[1] + xi * b[1]]
        }
        Antagonist::Wall { .. } => panic!("not a particle contact"),
    }
}

/// Two 64-gons of radius R at centre distance 2R - delta: contacts only near the contact line,
/// gaps within one sagitta of the analytic (circle) gap, normals within half a segment angle of
/// the analytic normal, and every node whose analytic gap is below d_a - sagitta is found.
#[test]
fn two_circles_contact_line() {
    let delta = 5e-5;
    let d = 2.0 * R - delta;
    let step = 2.0 * PI / NB as f64;
    let cq = [0.0, 0.0];
    let cp = [d, 0.0];
    let boundaries = vec![ngon(cq, R, NB, 0.1 * step), ngon(cp, R, NB, 0.3 * step)];
    let d_a = 0.25 * segment_length();
    let s = sagitta();
    let mut det = Detector::new();
    let contacts = det
        .detect(&boundaries, &[], &DetectionParams::new(d_a, 0.3))
        .unwrap();
    assert_eq!(det.stats().broad_pairs, 1);
    assert_eq!(det.stats().contacts, contacts.len());
    assert!(
        contacts.len() >= 3 && contacts.len() <= 6,
        "{} contacts",
        contacts.len()
    );
    let mut found = HashSet::new();
    let mut min_gap = f64::INFINITY;
    for c in &contacts {
        // non-symmetric default: candidate = higher index
        assert_eq!(c.candidate, 1);
        assert_eq!(c.antagonist_particle(), Some(0));
        assert_eq!(c.friction, 0.3);
        let x = boundaries[1][c.node];
        let r = [x[0] - cq[0], x[1] - cq[1]];
        let g_an = norm(r) - R;
        assert!(
            c.gap >= g_an - 1e-15 && c.gap <= g_an + s + 1e-15,
            "node {}: gap {} vs analytic {} (sagitta {})",
            c.node,
            c.gap,
            g_an,
            s
        );
        assert!(c.gap <= d_a);
        let n_an = [r[0] / norm(r), r[1] / norm(r)];
        let angle = dot(c.normal, n_an).clamp(-1.0, 1.0).acos();
        assert!(angle <= 0.5 * step * 1.01, "normal off by {angle} rad");
        assert!((norm(c.normal) - 1.0).abs() < 1e-14);
        assert_eq!(c.tangent, [c.normal[1], -c.normal[0]]);
        // near the contact line x = d / 2
        assert!(x[1].abs() < 2.0 * segment_length(), "node at y = {}", x[1]);
        assert!((x[0] - 0.5 * d).abs() < 2.0 * d_a);
        // the antagonist point lies on q's boundary segment, xi in [0, 1]
        if let Antagonist::Particle { xi, .. } = c.antagonist {
            assert!((0.0..=1.0).contains(&xi));
        }
        found.insert(c.node);
        min_gap = min_gap.min(c.gap);
    }
    // the overlap is delta: the deepest node penetrates by about delta (minus its offset)
    assert!(min_gap < 0.0 && min_gap > -delta, "min gap {min_gap}");
    // completeness
    for (k, x) in boundaries[1].iter().enumerate() {
        let g_an = norm([x[0] - cq[0], x[1] - cq[1]]) - R;
        if g_an <= d_a - s {
            assert!(
                found.contains(&k),
                "node {k} with analytic gap {g_an} missed"
            );
        }
        if g_an > d_a {
            assert!(!found.contains(&k));
        }
    }
}

/// Symmetric detection on an exactly mirror-symmetric pair: the contacts of p's nodes on q are
/// the mirror images of those of q's nodes on p (node k <-> (n_b - k) mod n_b, x -> d - x).
#[test]
fn symmetric_detection_gives_mirror_set() {
    let delta = 3e-5;
    let d = 2.0 * R - delta;
    let step = 2.0 * PI / NB as f64;
    let q = ngon([0.0, 0.0], R, NB, 0.37 * step);
    let mirror = |k: usize| (NB - k) % NB;
    let p: Vec<[f64; 2]> = (0..NB)
        .map(|j| {
            let m = q[mirror(j)];
            [d - m[0], m[1]]
        })
        .collect();
    let boundaries = vec![q, p];
    let d_a = 0.25 * segment_length();
    let mut params = DetectionParams::new(d_a, 0.0);
    params.symmetric = true;
    let all = Detector::new().detect(&boundaries, &[], &params).unwrap();
    let on_q: Vec<&Contact> = all.iter().filter(|c| c.candidate == 1).collect();
    let on_p: Vec<&Contact> = all.iter().filter(|c| c.candidate == 0).collect();
    assert!(on_q.len() >= 3);
    assert_eq!(on_q.len(), on_p.len());
    assert_eq!(on_q.len() + on_p.len(), all.len());
    // non-symmetric gives exactly the candidate-1 half
    params.symmetric = false;
    let half = Detector::new().detect(&boundaries, &[], &params).unwrap();
    assert_eq!(half.len(), on_q.len());
    for (a, b) in half.iter().zip(&on_q) {
        assert_eq!(a, *b);
    }
    for c in &on_p {
        let m = on_q
            .iter()
            .find(|o| o.node == mirror(c.node))
            .unwrap_or_else(|| panic!("no mirror contact for node {}", c.node));
        assert!((c.gap - m.gap).abs() < 1e-15, "{} vs {}", c.gap, m.gap);
        assert!((c.normal[0] + m.normal[0]).abs() < 1e-12);
        assert!((c.normal[1] - m.normal[1]).abs() < 1e-12);
        let xa = antagonist_point(c, &boundaries);
        let xb = antagonist_point(m, &boundaries);
        assert!((xa[0] - (d - xb[0])).abs() < 1e-15 && (xa[1] - xb[1]).abs() < 1e-15);
    }
}

fn random_boxes(rng: &mut Rng, n: usize) -> Vec<Aabb2> {
    (0..n)
        .map(|_| {
            let c = [rng.next(), rng.next()];
            let h = [rng.range(0.005, 0.04), rng.range(0.005, 0.04)];
            Aabb2 {
                mins: [c[0] - h[0], c[1] - h[1]],
                maxs: [c[0] + h[0], c[1] + h[1]],
            }
        })
        .collect()
}

/// The Bvh pair set equals the O(N^2) pair set on 300 random boxes, after the first build, after
/// many refits of moving boxes (crossing the periodic rebuild), and after a change of count.
#[test]
fn bvh_pairs_equal_brute_force() {
    let mut rng = Rng(12345);
    let mut boxes = random_boxes(&mut rng, 300);
    let mut bp = BroadPhase::new();
    let mut pairs = Vec::new();
    let mut total = 0;
    for round in 0..80 {
        bp.pairs(&boxes, &mut pairs).unwrap();
        let reference = brute_force_pairs(&boxes);
        assert_eq!(pairs, reference, "round {round}");
        assert!(pairs.windows(2).all(|w| w[0] < w[1]));
        assert!(pairs.iter().all(|&(p, q)| p < q));
        total += reference.len();
        for b in boxes.iter_mut() {
            let v = [rng.range(-0.01, 0.01), rng.range(-0.01, 0.01)];
            for (dim, vd) in v.iter().enumerate() {
                b.mins[dim] += vd;
                b.maxs[dim] += vd;
            }
        }
    }
    assert!(total > 80 * 50, "too few pairs to be a test: {total}");
    let fewer = random_boxes(&mut rng, 257);
    bp.pairs(&fewer, &mut pairs).unwrap();
    assert_eq!(pairs, brute_force_pairs(&fewer));
}

/// Six 64-gons in a box with a moving top wall, in contact with each other and the walls.
fn packed_config(rng: &mut Rng) -> (Vec<Vec<[f64; 2]>>, Vec<Wall>) {
    let step = 2.0 * PI / NB as f64;
    let pitch = 2.0 * R - 5e-5;
    let mut boundaries = Vec::new();
    for j in 0..2 {
        for i in 0..3 {
            let c = [R + i as f64 * pitch, R + j as f64 * pitch];
            boundaries.push(ngon(c, R, NB, rng.next() * step));
        }
    }
    let width = 2.0 * pitch + 2.0 * R + 4e-5;
    let height = pitch + 2.0 * R - 2e-5;
    let walls = box_walls(width, height, [0.0, -0.035]).unwrap();
    (boundaries, walls)
}

/// U . P = v . (H^T P) on contacts produced by detection (particle and wall contacts), with
/// random boundary velocities v and random local impulses P; for wall contacts U contains -v_w,
/// which appears on the right as the wall's power -v_w . (P_t t + P_n n).
#[test]
fn virtual_power_on_detected_contacts() {
    let mut rng = Rng(7);
    let (boundaries, walls) = packed_config(&mut rng);
    let d_a = 0.25 * segment_length();
    let mut det = Detector::new();
    let contacts = det
        .detect(&boundaries, &walls, &DetectionParams::new(d_a, 0.4))
        .unwrap();
    let st = *det.stats();
    assert!(st.node_segment + st.node_vertex >= 10, "{st:?}");
    assert!(st.wall_contacts >= 6, "{st:?}");
    assert_eq!(
        st.contacts,
        st.node_segment + st.node_vertex + st.concave_vertex + st.wall_contacts
    );
    assert_eq!(det.kinds().len(), contacts.len());
    // sorted by key, keys unique
    assert!(contacts.windows(2).all(|w| w[0].key() < w[1].key()));
    // the top wall is penetrated by 2e-5 (minus the sagitta at most)
    let top: Vec<&Contact> = contacts
        .iter()
        .filter(|c| matches!(c.antagonist, Antagonist::Wall { wall: 1, .. }))
        .collect();
    assert!(!top.is_empty());
    let min_top = top.iter().map(|c| c.gap).fold(f64::INFINITY, f64::min);
    assert!(
        min_top <= -2e-5 + sagitta() && min_top >= -2e-5 - 1e-12,
        "{min_top}"
    );

    let v: Vec<Vec<f64>> = boundaries
        .iter()
        .map(|b| (0..2 * b.len()).map(|_| rng.range(-1.0, 1.0)).collect())
        .collect();
    let mut r: Vec<Vec<f64>> = boundaries.iter().map(|b| vec![0.0; 2 * b.len()]).collect();
    let mut lhs = 0.0;
    let mut wall_power = 0.0;
    let mut scale = 0.0;
    for c in &contacts {
        let p = [rng.range(-1.0, 1.0), rng.range(0.0, 2.0)];
        let (u, ant) = match c.antagonist_particle() {
            Some(q) => (c.local_velocity(&v[c.candidate], &v[q]), Some(q)),
            None => (c.local_velocity(&v[c.candidate], &[]), None),
        };
        lhs += u[0] * p[0] + u[1] * p[1];
        scale += (u[0] * p[0]).abs() + (u[1] * p[1]).abs();
        match ant {
            Some(q) => {
                let (a, b) = if c.candidate < q {
                    let (lo, hi) = r.split_at_mut(q);
                    (&mut lo[c.candidate], &mut hi[0])
                } else {
                    let (lo, hi) = r.split_at_mut(c.candidate);
                    (&mut hi[0], &mut lo[q])
                };
                c.scatter_impulse(p, a, b);
            }
            None => {
                let mut none: [f64; 0] = [];
                c.scatter_impulse(p, &mut r[c.candidate], &mut none);
                if let Antagonist::Wall { wall_velocity, .. } = c.antagonist {
                    wall_power -= dot(wall_velocity, c.global_impulse(p));
                }
            }
        }
    }
    let rhs: f64 = v
        .iter()
        .zip(&r)
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>())
        .sum::<f64>()
        + wall_power;
    assert!(wall_power.abs() > 0.0);
    assert!(
        (lhs - rhs).abs() <= 1e-13 * scale,
        "{lhs} vs {rhs} (scale {scale})"
    );
}

/// The near-segment pre-filter of the detector gives exactly the contacts of a full scan over
/// all antagonist segments (detect_node) for every candidate node, on a packing of noisy,
/// partly non-convex polygons with overlaps up to a few alert distances.
#[test]
fn detector_matches_full_scan_reference() {
    let mut rng = Rng(99);
    let d_a = 0.25 * segment_length();
    let mut boundaries = Vec::new();
    for j in 0..4 {
        for i in 0..4 {
            let c = [
                i as f64 * (2.0 * R) + rng.range(-3.0, 1.5) * d_a,
                j as f64 * (2.0 * R) + rng.range(-3.0, 1.5) * d_a,
            ];
            let phase = rng.next();
            let b: Vec<[f64; 2]> = (0..NB)
                .map(|k| {
                    let a = phase + 2.0 * PI * k as f64 / NB as f64;
                    let rr = R * (1.0 + 0.004 * rng.range(-1.0, 1.0));
                    [c[0] + rr * a.cos(), c[1] + rr * a.sin()]
                })
                .collect();
            boundaries.push(b);
        }
    }
    // plus a vertex-to-vertex pair (node-to-convex-vertex contact, gap 1e-4)
    boundaries.push(ngon([10.0 * R, 0.0], R, NB, 0.0));
    boundaries.push(ngon([12.0 * R + 1e-4, 0.0], R, NB, PI));
    for symmetric in [false, true] {
        let mut params = DetectionParams::new(d_a, 0.2);
        params.symmetric = symmetric;
        let mut det = Detector::new();
        let contacts = det.detect(&boundaries, &[], &params).unwrap();
        let mut reference = Vec::new();
        for p in 0..boundaries.len() {
            for q in 0..boundaries.len() {
                if p == q || (!symmetric && p < q) {
                    continue;
                }
                for k in 0..NB {
                    if let Some(g) = detect_node(&boundaries[p], k, &boundaries[q], d_a).unwrap() {
                        reference.push((
                            ContactKey {
                                candidate: p,
                                node: k,
                                antagonist_particle: Some(q),
                                wall: None,
                                second: false,
                            },
                            g,
                        ));
                    }
                }
            }
        }
        reference.sort_by_key(|(k, _)| *k);
        assert!(
            reference.len() > 60,
            "{} reference contacts",
            reference.len()
        );
        assert!(reference.iter().any(|(_, g)| g.gap < -d_a), "no deep node");
        let vertex: Vec<_> = reference
            .iter()
            .filter(|(_, g)| g.kind == ContactKind::NodeVertex)
            .collect();
        assert!(!vertex.is_empty());
        let (key, g) = reference
            .iter()
            .find(|(k, _)| k.candidate == 17 && k.node == 0)
            .expect("vertex-to-vertex contact");
        assert_eq!(key.antagonist_particle, Some(16));
        assert_eq!(g.kind, ContactKind::NodeVertex);
        assert_eq!((g.seg_start, g.xi), (0, 0.0));
        assert!((g.gap - 1e-4).abs() < 1e-15 && (g.normal[0] - 1.0).abs() < 1e-15);
        assert_eq!(contacts.len(), reference.len());
        for (c, (key, g)) in contacts.iter().zip(&reference) {
            assert_eq!(c.key(), *key);
            assert_eq!(c.gap, g.gap);
            assert_eq!(c.normal, g.normal);
            assert_eq!(
                c.antagonist,
                Antagonist::Particle {
                    particle: key.antagonist_particle.unwrap(),
                    seg_start: g.seg_start,
                    seg_end: g.seg_end,
                    xi: g.xi
                }
            );
        }
        assert!(det.stats().nodes_tested < 18 * NB * 8);
    }
}

/// Warm start: store impulses, rotate the whole configuration by beta, re-detect (same keys,
/// frames rotated by beta), fetch: (P_t cos b + P_n sin b, -P_t sin b + P_n cos b).
#[test]
fn warm_start_projects_onto_rotated_frames() {
    let delta = 2e-5;
    let step = 2.0 * PI / NB as f64;
    let boundaries = vec![
        ngon([0.0, 0.0], R, NB, 0.1 * step),
        ngon([2.0 * R - delta, 0.001], R, NB, 0.3 * step),
    ];
    let d_a = 0.25 * segment_length();
    let params = DetectionParams::new(d_a, 0.3);
    let mut det = Detector::new();
    let before = det.detect(&boundaries, &[], &params).unwrap();
    assert!(before.len() >= 3);
    let impulses: Vec<[f64; 2]> = (0..before.len())
        .map(|i| [0.1 * i as f64 - 0.15, 1.0 + 0.5 * i as f64])
        .collect();
    let mut ws = WarmStart::new();
    ws.store(&before, &impulses).unwrap();
    assert_eq!(ws.len(), before.len());

    let beta: f64 = 2e-3;
    let (sb, cb) = beta.sin_cos();
    let rot = |x: [f64; 2]| [cb * x[0] - sb * x[1], sb * x[0] + cb * x[1]];
    let rotated: Vec<Vec<[f64; 2]>> = boundaries
        .iter()
        .map(|b| b.iter().map(|&x| rot(x)).collect())
        .collect();
    let after = det.detect(&rotated, &[], &params).unwrap();
    let keys_before: Vec<ContactKey> = before.iter().map(|c| c.key()).collect();
    let keys_after: Vec<ContactKey> = after.iter().map(|c| c.key()).collect();
    assert_eq!(keys_before, keys_after);
    let fetched = ws.fetch(&after);
    for ((c0, c1), (p, f)) in before.iter().zip(&after).zip(impulses.iter().zip(&fetched)) {
        let n_rot = rot(c0.normal);
        assert!((c1.normal[0] - n_rot[0]).abs() < 1e-12 && (c1.normal[1] - n_rot[1]).abs() < 1e-12);
        let expect = [p[0] * cb + p[1] * sb, -p[0] * sb + p[1] * cb];
        assert!(
            (f[0] - expect[0]).abs() < 1e-12 && (f[1] - expect[1]).abs() < 1e-12,
            "{f:?} vs {expect:?}"
        );
        // the projection is not the identity: P_t changed by about P_n beta
        assert!((f[0] - p[0]).abs() > 0.5 * beta * p[1]);
    }
    // a contact that did not exist gets zero
    let mut new = after[0];
    new.node = (new.node + 20) % NB;
    assert_eq!(ws.fetch(&[new]), vec![[0.0, 0.0]]);
}

/// Node-to-wall with the moving top wall through the detector: gaps, frame, U = H v - v_w.
#[test]
fn moving_top_wall_contacts() {
    let mut walls = box_walls(1.0, 1.0, [0.0, -0.035]).unwrap();
    let block = vec![[0.4, 0.8], [0.6, 0.8], [0.6, 1.0 - 1e-4], [0.4, 1.0 - 1e-4]];
    let params = DetectionParams::new(1e-3, 0.5);
    let mut det = Detector::new();
    let contacts = det
        .detect(std::slice::from_ref(&block), &walls, &params)
        .unwrap();
    assert_eq!(det.wall_candidates(), &[(0, 1)]);
    assert_eq!(contacts.len(), 2);
    let mut v = vec![0.0; 8];
    v[4] = 0.1;
    v[5] = 0.2;
    for (c, node) in contacts.iter().zip([2, 3]) {
        assert_eq!(c.node, node);
        assert_eq!(c.key().wall, Some(1));
        assert!((c.gap - 1e-4).abs() < 1e-15);
        assert_eq!(c.normal, [0.0, -1.0]);
        assert_eq!(c.tangent, [-1.0, 0.0]);
        assert_eq!(c.friction, 0.0); // walls frictionless by default
    }
    // node 2 moves at (0.1, 0.2), the wall at (0, -0.035): U = (-0.1, -0.235)
    let u = contacts[0].local_velocity(&v, &[]);
    assert!(
        (u[0] + 0.1).abs() < 1e-15 && (u[1] + 0.235).abs() < 1e-15,
        "{u:?}"
    );
    // node 3 at rest: U_n = -0.035 (the wall approaches)
    let u = contacts[1].local_velocity(&v, &[]);
    assert!(u[0].abs() < 1e-15 && (u[1] + 0.035).abs() < 1e-15);
    // after moving the wall by h v_w the gap shrinks by 0.035 h
    let h = 1e-3;
    walls[1].advance(h);
    let contacts = det
        .detect(std::slice::from_ref(&block), &walls, &params)
        .unwrap();
    assert!((contacts[0].gap - (1e-4 - 0.035 * h)).abs() < 1e-15);
    // alert cutoff for walls
    let far = DetectionParams::new(0.99e-4, 0.5);
    walls[1].point[1] = 1.0;
    assert!(det.detect(&[block], &walls, &far).unwrap().is_empty());
}

/// A frictional inclined plane (arbitrary normal, per-wall friction): a square resting on it.
#[test]
fn inclined_frictional_wall() {
    let alpha: f64 = 30f64.to_radians();
    let (sa, ca) = alpha.sin_cos();
    let plane = Wall::new([0.0, 0.0], [-sa, ca], [0.0, 0.0])
        .unwrap()
        .with_friction(0.4)
        .unwrap();
    // square of side 0.02 with its base on the plane, lifted by 1e-6 along the normal
    let t = [ca, sa];
    let n = [-sa, ca];
    let lift = 1e-6;
    let at = |s: f64, h: f64| [s * t[0] + h * n[0], s * t[1] + h * n[1]];
    let block = vec![
        at(0.01, lift),
        at(0.03, lift),
        at(0.03, lift + 0.02),
        at(0.01, lift + 0.02),
    ];
    let contacts = Detector::new()
        .detect(&[block], &[plane], &DetectionParams::new(1e-5, 0.0))
        .unwrap();
    assert_eq!(contacts.len(), 2);
    for c in &contacts {
        assert!((c.gap - lift).abs() < 1e-16, "{}", c.gap);
        assert_eq!(c.friction, 0.4);
        assert!((c.normal[0] + sa).abs() < 1e-15 && (c.normal[1] - ca).abs() < 1e-15);
        // tangent (n_y, -n_x) points up the slope
        assert!((c.tangent[0] - ca).abs() < 1e-15 && (c.tangent[1] - sa).abs() < 1e-15);
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let ok = vec![ngon([0.0, 0.0], R, 8, 0.0)];
    let mut det = Detector::new();
    let p = DetectionParams::new(1e-4, 0.0);
    assert!(det.detect(&ok, &[], &p).is_ok());
    assert!(det
        .detect(&ok, &[], &DetectionParams::new(0.0, 0.0))
        .is_err());
    assert!(det
        .detect(&ok, &[], &DetectionParams::new(1e-4, -1.0))
        .is_err());
    let two = vec![vec![[0.0, 0.0], [1.0, 0.0]]];
    assert!(det.detect(&two, &[], &p).is_err());
    let nan = vec![vec![[0.0, 0.0], [1.0, 0.0], [f64::NAN, 1.0]]];
    assert!(det.detect(&nan, &[], &p).is_err());
    let mut w = box_walls(1.0, 1.0, [0.0; 2]).unwrap();
    w[0].normal = [0.0, 2.0];
    assert!(det.detect(&ok, &w, &p).is_err());
    let empty: Vec<Vec<[f64; 2]>> = Vec::new();
    assert!(det.detect(&empty, &[], &p).unwrap().is_empty());
}

/// Timing of one detection on 400 touching 64-gons (run with `--ignored --nocapture`).
#[test]
#[ignore]
fn detection_timing_400_particles() {
    let mut rng = Rng(3);
    let d_a = 0.25 * segment_length();
    let mut boundaries = Vec::new();
    for j in 0..20 {
        for i in 0..20 {
            let c = [
                i as f64 * (2.0 * R - 2e-5) + rng.range(-1.0, 1.0) * 1e-5,
                j as f64 * (2.0 * R - 2e-5) + rng.range(-1.0, 1.0) * 1e-5,
            ];
            boundaries.push(ngon(c, R, NB, rng.next()));
        }
    }
    let walls = box_walls(0.4, 0.4, [0.0, -0.035]).unwrap();
    let mut det = Detector::new();
    let params = DetectionParams::new(d_a, 0.3);
    let mut best = f64::INFINITY;
    for _ in 0..20 {
        let c = det.detect(&boundaries, &walls, &params).unwrap();
        assert!(c.len() > 1000);
        best = best.min(det.stats().total_seconds);
    }
    println!("{:?}\nbest total {:.3} ms", det.stats(), best * 1e3);
}
