//! Uniform-grid tables with four-point (cubic Lagrange) interpolation.

/// A smooth function of one variable tabulated on a uniform grid and
/// interpolated by the cubic through the four nearest nodes (error O(h^4)).
///
/// Each interval stores the monomial coefficients of its cubic, so that a
/// lookup is one truncation, one load of four numbers and a Horner step.
#[derive(Debug, Clone, PartialEq)]
pub struct UniformTable {
    x0: f64,
    h: f64,
    inv_h: f64,
    nodes: usize,
    coeffs: Vec<[f64; 4]>,
}

impl UniformTable {
    /// Tabulates `f` at `n >= 4` equally spaced nodes from `a` to `b` inclusive.
    pub fn build(a: f64, b: f64, n: usize, mut f: impl FnMut(f64) -> f64) -> Self {
        assert!(
            n >= 4 && b > a,
            "a table needs four nodes and a positive span"
        );
        let h = (b - a) / (n - 1) as f64;
        let v: Vec<f64> = (0..n).map(|i| f(a + h * i as f64)).collect();
        let coeffs = (0..n - 1)
            .map(|i| {
                // Stencil of four nodes j..j+3 around interval i, clamped at the ends.
                let j = i.saturating_sub(1).min(n - 4);
                let o = (i - j) as f64;
                let (v0, v1, v2, v3) = (v[j], v[j + 1], v[j + 2], v[j + 3]);
                // Cubic through (0, v0), (1, v1), (2, v2), (3, v3) in monomials of w.
                let a3 = (-v0 + 3.0 * v1 - 3.0 * v2 + v3) / 6.0;
                let a2 = (2.0 * v0 - 5.0 * v1 + 4.0 * v2 - v3) / 2.0;
                let a1 = (-11.0 * v0 + 18.0 * v1 - 9.0 * v2 + 2.0 * v3) / 6.0;
                let a0 = v0;
                // Shift to the interval's own variable u = w - o.
                [
                    a0 + o * (a1 + o * (a2 + o * a3)),
                    a1 + o * (2.0 * a2 + 3.0 * a3 * o),
                    a2 + 3.0 * a3 * o,
                    a3,
                ]
            })
            .collect();
        UniformTable {
            x0: a,
            h,
            inv_h: 1.0 / h,
            nodes: n,
            coeffs,
        }
    }

    /// The tabulated span (first node, last node).
    pub fn span(&self) -> (f64, f64) {
        (self.x0, self.x0 + self.h * (self.nodes - 1) as f64)
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes
    }

    /// Whether the table has no nodes (never true for a built table).
    pub fn is_empty(&self) -> bool {
        self.nodes == 0
    }

    /// Interpolated value at x (the end cubics extrapolate outside the span).
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let t = (x - self.x0) * self.inv_h;
        // Truncation (not floor, a library call on baseline x86-64) is exact
        // for t >= 0, and t < 0 clamps to interval 0 either way.
        let i = (t as isize).clamp(0, self.coeffs.len() as isize - 1) as usize;
        let u = t - i as f64;
        let c = &self.coeffs[i];
        c[0] + u * (c[1] + u * (c[2] + u * c[3]))
    }

    /// First node, 1 / spacing and the per-interval cubic coefficients (for
    /// vectorised lookups that must equal [`UniformTable::eval_by`]).
    pub fn raw(&self) -> (f64, f64, &[[f64; 4]]) {
        (self.x0, self.inv_h, &self.coeffs)
    }

    /// [`UniformTable::eval`] with the Horner steps done by `A`.
    #[inline(always)]
    pub fn eval_by<A: crate::fastmath::MulAdd>(&self, x: f64) -> f64 {
        let t = (x - self.x0) * self.inv_h;
        let i = (t as isize).clamp(0, self.coeffs.len() as isize - 1) as usize;
        let u = t - i as f64;
        let c = &self.coeffs[i];
        A::mul_add(A::mul_add(A::mul_add(c[3], u, c[2]), u, c[1]), u, c[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_cubics_exactly() {
        let t = UniformTable::build(-1.0, 2.0, 7, |x| 1.0 + x - 2.0 * x * x + 0.5 * x * x * x);
        for k in 0..=100 {
            let x = -1.0 + 3.0 * k as f64 / 100.0;
            let exact = 1.0 + x - 2.0 * x * x + 0.5 * x * x * x;
            assert!((t.eval(x) - exact).abs() < 1e-12, "{x}");
        }
    }

    #[test]
    fn fourth_order_convergence() {
        let err = |n| {
            let t = UniformTable::build(0.0, 1.0, n, f64::exp);
            (0..1000)
                .map(|k| {
                    let x = (k as f64 + 0.37) / 1000.0;
                    (t.eval(x) - x.exp()).abs()
                })
                .fold(0.0, f64::max)
        };
        let ratio = err(33) / err(65);
        assert!(ratio > 12.0 && ratio < 20.0, "ratio {ratio}");
    }
}
