//! Small 2D vector helpers shared by the contact modules.

#[inline]
pub(crate) fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

#[inline]
pub(crate) fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline]
pub(crate) fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// `v / |v|`, or `None` if `|v|` is zero or not finite.
#[inline]
pub(crate) fn normalize(v: [f64; 2]) -> Option<[f64; 2]> {
    let l = dot(v, v).sqrt();
    (l > 0.0 && l.is_finite()).then(|| [v[0] / l, v[1] / l])
}

/// Outward unit normal of the segment `a -> b` of a counter-clockwise polyline:
/// `(d_y, -d_x) / |d|` with `d = b - a`. Segments are validated non-degenerate upstream.
#[inline]
pub(crate) fn segment_normal(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let d = sub(b, a);
    let l = dot(d, d).sqrt();
    [d[1] / l, -d[0] / l]
}
