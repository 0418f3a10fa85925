//! Reductions shared by the solvers. Every one propagates NaN: a convergence test or a guard fed
//! a NaN must see NaN (and fail), never a finite maximum that reads as converged.

/// max(a, b), NaN if either is NaN (`f64::max` returns the other operand instead).
#[inline]
pub fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// `x > limit`, or `x` is NaN: a quantity that fails its test.
#[inline]
pub fn above(x: f64, limit: f64) -> bool {
    x > limit || x.is_nan()
}

/// ‖x‖∞, NaN if any entry is NaN; 0 for an empty slice.
pub fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| nan_max(m, v.abs()))
}

/// ‖a − b‖∞ over the common length, NaN if any difference is NaN.
pub fn max_abs_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0, |m, (x, y)| nan_max(m, (x - y).abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_is_never_folded_away() {
        assert_eq!(max_abs(&[1.0, -3.0, 2.0]), 3.0);
        assert_eq!(max_abs(&[]), 0.0);
        assert!(max_abs(&[1.0, f64::NAN, 2.0]).is_nan());
        assert!(max_abs(&[f64::NAN, 5.0]).is_nan());
        assert!(max_abs(&[5.0, f64::NAN]).is_nan());
        assert!(nan_max(f64::NAN, 1.0).is_nan());
        assert!(nan_max(1.0, f64::NAN).is_nan());
        assert_eq!(max_abs_difference(&[1.0, 2.0], &[1.5, -1.0]), 3.0);
        assert!(max_abs_difference(&[1.0, f64::NAN], &[1.0, 0.0]).is_nan());
        assert_eq!(max_abs(&[f64::INFINITY, 1.0]), f64::INFINITY);
        assert!(above(2.0, 1.0) && !above(1.0, 1.0) && above(f64::NAN, 1.0));
    }
}
