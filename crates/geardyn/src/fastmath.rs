//! Small-argument series for the hot loop. The supports deflect by micrometres
//! on a centre distance of about 0.2 m, so the angles that change (beta, and
//! alpha and psi relative to their nominal values) stay below 1e-3 rad. Each
//! function uses its series below [`SMALL`], where the first omitted term is
//! below 4e-20 of the result (about 1/5000 of an ulp), and the library function
//! otherwise.

// The library functions beyond the series' range, out of line: inlined, the
// compiler may evaluate them speculatively on every call (they have no side
// effects) and select, which costs a library call where the series applies.
#[cold]
#[inline(never)]
fn library_sin_cos(d: f64) -> (f64, f64) {
    d.sin_cos()
}
#[cold]
#[inline(never)]
fn library_atan(t: f64) -> f64 {
    t.atan()
}
#[cold]
#[inline(never)]
fn library_asin(x: f64) -> f64 {
    x.asin()
}

/// Largest argument for the series.
pub const SMALL: f64 = 5e-3;

/// atan(t): t - t^3/3 + t^5/5 - t^7/7 for |t| < SMALL (omitted: t^9/9).
#[inline]
pub fn atan(t: f64) -> f64 {
    if t.abs() < SMALL {
        let t2 = t * t;
        t * (1.0 - t2 * (1.0 / 3.0 - t2 * (1.0 / 5.0 - t2 * (1.0 / 7.0))))
    } else {
        library_atan(t)
    }
}

/// asin(x): x + x^3/6 + 3x^5/40 + 5x^7/112 for |x| < SMALL (omitted: 35 x^9/1152).
#[inline]
pub fn asin(x: f64) -> f64 {
    if x.abs() < SMALL {
        let x2 = x * x;
        x * (1.0 + x2 * (1.0 / 6.0 + x2 * (3.0 / 40.0 + x2 * (5.0 / 112.0))))
    } else {
        library_asin(x)
    }
}

/// (sin d, cos d) by Taylor to d^8 for |d| < SMALL (omitted: d^9/9!).
#[inline]
pub fn sin_cos(d: f64) -> (f64, f64) {
    if d.abs() < SMALL {
        let d2 = d * d;
        let s = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))));
        let c = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0 - d2 * (1.0 / 40320.0))));
        (s, c)
    } else {
        library_sin_cos(d)
    }
}

/// a * b + c as the hot loop computes it: fused into one FMA instruction
/// (one rounding) or as a multiply and an add.
pub trait MulAdd {
    /// Whether a * b + c is rounded once (fused).
    const FUSED: bool;
    /// a * b + c.
    fn mul_add(a: f64, b: f64, c: f64) -> f64;
}

/// Fused multiply-add. Only for code compiled with the `fma` target feature:
/// elsewhere `f64::mul_add` is a library call.
#[derive(Debug, Clone, Copy)]
pub struct Fused;

/// A multiply, then an add (two roundings).
#[derive(Debug, Clone, Copy)]
pub struct Separate;

impl MulAdd for Fused {
    const FUSED: bool = true;
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

impl MulAdd for Separate {
    const FUSED: bool = false;
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// [`atan`] with the series' multiply-adds done by `A`.
#[inline(always)]
pub fn atan_by<A: MulAdd>(t: f64) -> f64 {
    if t.abs() < SMALL {
        let t2 = t * t;
        let p = A::mul_add(-t2, 1.0 / 7.0, 1.0 / 5.0);
        let p = A::mul_add(-t2, p, 1.0 / 3.0);
        let p = A::mul_add(-t2, p, 1.0);
        t * p
    } else {
        library_atan(t)
    }
}

/// [`sin_cos`] with the series' multiply-adds done by `A`.
#[inline(always)]
pub fn sin_cos_by<A: MulAdd>(d: f64) -> (f64, f64) {
    if d.abs() < SMALL {
        let d2 = d * d;
        let s = A::mul_add(-d2, 1.0 / 5040.0, 1.0 / 120.0);
        let s = A::mul_add(-d2, s, 1.0 / 6.0);
        let s = A::mul_add(-d2, s, 1.0);
        let c = A::mul_add(-d2, 1.0 / 40320.0, 1.0 / 720.0);
        let c = A::mul_add(-d2, c, 1.0 / 24.0);
        let c = A::mul_add(-d2, c, 0.5);
        let c = A::mul_add(-d2, c, 1.0);
        (d * s, c)
    } else {
        library_sin_cos(d)
    }
}

/// Largest argument for the short series of [`sin_cos_small_by`].
pub const SHORT: f64 = 1e-3;

/// [`sin_cos_by`] with a shorter series for |d| < [`SHORT`] (the rotation
/// deviations of the shafts, about 1.5e-4 rad for the paper's pinion):
/// d - d^3/6 + d^5/120 and 1 - d^2/2 + d^4/24, the first omitted terms
/// (d^7/5040 and d^6/720) below 2e-22 and 1.4e-21 of the result, within the
/// module's bound of 4e-20.
#[inline(always)]
pub fn sin_cos_small_by<A: MulAdd>(d: f64) -> (f64, f64) {
    if d.abs() < SHORT {
        let d2 = d * d;
        let s = A::mul_add(-d2, 1.0 / 120.0, 1.0 / 6.0);
        let s = A::mul_add(-d2, s, 1.0);
        let c = A::mul_add(-d2, 1.0 / 24.0, 0.5);
        let c = A::mul_add(-d2, c, 1.0);
        (d * s, c)
    } else {
        sin_cos_by::<A>(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(f64::MIN_POSITIVE)
    }

    #[test]
    fn series_agree_with_the_library_to_a_few_ulp() {
        let mut x = 1e-9;
        while x < 0.02 {
            for v in [x, -x] {
                assert!(close(atan(v), v.atan()), "atan {v}");
                assert!(close(asin(v), v.asin()), "asin {v}");
                let (s, c) = sin_cos(v);
                assert!(close(s, v.sin()) && close(c, v.cos()), "sin_cos {v}");
                assert!(close(atan_by::<Separate>(v), v.atan()), "atan_by {v}");
                let (s, c) = sin_cos_by::<Separate>(v);
                assert!(close(s, v.sin()) && close(c, v.cos()), "sin_cos_by {v}");
                let (s, c) = sin_cos_small_by::<Separate>(v);
                assert!(
                    close(s, v.sin()) && close(c, v.cos()),
                    "sin_cos_small_by {v}"
                );
            }
            x *= 1.013;
        }
    }
}
