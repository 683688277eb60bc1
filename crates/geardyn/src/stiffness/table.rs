//! Uniform-grid tables with four-point (cubic Lagrange) interpolation.

/// A smooth function of one variable tabulated on a uniform grid and
/// interpolated by the cubic through the four nearest nodes (error O(h^4)).
#[derive(Debug, Clone, PartialEq)]
pub struct UniformTable {
    x0: f64,
    h: f64,
    inv_h: f64,
    values: Vec<f64>,
}

impl UniformTable {
    /// Tabulates `f` at `n >= 4` equally spaced nodes from `a` to `b` inclusive.
    pub fn build(a: f64, b: f64, n: usize, mut f: impl FnMut(f64) -> f64) -> Self {
        assert!(
            n >= 4 && b > a,
            "a table needs four nodes and a positive span"
        );
        let h = (b - a) / (n - 1) as f64;
        let values = (0..n).map(|i| f(a + h * i as f64)).collect();
        UniformTable {
            x0: a,
            h,
            inv_h: 1.0 / h,
            values,
        }
    }

    /// The tabulated span (first node, last node).
    pub fn span(&self) -> (f64, f64) {
        (self.x0, self.x0 + self.h * (self.values.len() - 1) as f64)
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether the table has no nodes (never true for a built table).
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Interpolated value at x (the end cubics extrapolate outside the span).
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let n = self.values.len();
        let t = (x - self.x0) * self.inv_h;
        // Index of the second of the four nodes, clamped so that all four exist.
        let i = (t.floor() as isize).clamp(1, n as isize - 3) as usize;
        let u = t - i as f64; // position relative to node i, in [0, 1) inside
        let v = &self.values[i - 1..i + 3];
        // Lagrange basis on nodes -1, 0, 1, 2.
        let um1 = u + 1.0;
        let u1 = u - 1.0;
        let u2 = u - 2.0;
        let l0 = -u * u1 * u2 / 6.0;
        let l1 = um1 * u1 * u2 / 2.0;
        let l2 = -um1 * u * u2 / 2.0;
        let l3 = um1 * u * u1 / 6.0;
        v[0] * l0 + v[1] * l1 + v[2] * l2 + v[3] * l3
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
