//! The linearised system: constant mesh stiffness, drive-flank contact, small
//! motion about a state; natural frequencies and mode shapes.

use super::{GearPairModel, Mat6, Vec6, NDOF};
use nalgebra::{Cholesky, Complex, ComplexField, DMatrix, Matrix6, SMatrix, Schur, Vector6, SVD};

/// Mass, damping and stiffness matrices of the linearised system.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSystem {
    /// Mass matrix (kg, kg m^2).
    pub mass: Mat6,
    /// Damping matrix.
    pub damping: Mat6,
    /// Stiffness matrix (not symmetric in the paper form of the mesh law).
    pub stiffness: Mat6,
}

/// Undamped modes of M q'' + K q = 0 with a stiffness matrix K that need not be
/// symmetric: the eigenvalues lambda of M^-1 K, ascending in frequency (the
/// rigid-body rotation first, at 0).
///
/// A mode moves as exp(s t) with s^2 = -lambda. A real lambda > 0 is an
/// oscillation at sqrt(lambda). A non-symmetric K can also give a complex pair
/// lambda = a +/- i b (flutter): each of the pair is reported with frequency
/// Re sqrt(lambda) and growth rate |Im sqrt(lambda)| > 0, one of its two
/// solutions growing as exp(growth t). A real lambda < 0 (divergence) has
/// frequency 0 and growth rate sqrt(-lambda). Eigenvalues within
/// [`ZERO_EIGENVALUE`] of the largest |lambda| are rigid-body motion: frequency
/// and growth rate 0. Every field is NaN when the eigenvalue iteration fails
/// (M not positive definite, or no convergence).
#[derive(Debug, Clone, PartialEq)]
pub struct Modes {
    /// Undamped natural frequencies Re sqrt(lambda) (rad/s).
    pub frequencies: Vec6,
    /// Growth rates |Im sqrt(lambda)| (1/s): 0 for an oscillation, > 0 for a
    /// flutter pair or a divergent mode.
    pub growth_rates: Vec6,
    /// Mode shapes (right eigenvectors of M^-1 K), mass-normalised
    /// (phi^T M phi = 1, largest component positive): `shapes[k]` is mode k
    /// over the degrees of freedom. For a flutter pair, the real part of the
    /// complex shape with its largest component real.
    pub shapes: [Vec6; NDOF],
    /// Modal projections (left eigenvectors of M^-1 K) with
    /// `projections[k] . shapes[j]` = 1 for j = k and 0 otherwise: the modal
    /// coordinate q_k = `projections[k]` . (u - u_0) of a free vibration obeys
    /// q_k'' + lambda_k q_k = 0. M phi_k for a symmetric K. For a flutter
    /// pair, the real part of the complex vector with the shape's phase (the
    /// relations hold for the complex vectors only).
    pub projections: [Vec6; NDOF],
}

/// Eigenvalues of M^-1 K with |lambda| below this share of the largest |lambda|
/// are taken as 0 (rigid-body motion); eigenvalues closer than this share are
/// taken as one repeated eigenvalue, and an imaginary part below it as 0.
/// The numerical linearisation is exact to about 1e-9 relative.
pub const ZERO_EIGENVALUE: f64 = 1e-8;

/// Eigenvalues of the first-order form of M q'' + C q' + K q = 0: the roots s
/// of det(s^2 M + s C + K) = 0, with s = -zeta w +/- i w sqrt(1 - zeta^2) for
/// an underdamped mode.
#[derive(Debug, Clone, PartialEq)]
pub struct DampedModes {
    /// The 12 eigenvalues s (1/s), ordered by |Im s|, then Re s.
    pub eigenvalues: [Complex<f64>; 2 * NDOF],
}

impl DampedModes {
    /// Undamped natural frequency |s| (rad/s) of eigenvalue `i`.
    pub fn natural_frequency(&self, i: usize) -> f64 {
        self.eigenvalues[i].norm()
    }

    /// Damped frequency |Im s| (rad/s) of eigenvalue `i`.
    pub fn damped_frequency(&self, i: usize) -> f64 {
        self.eigenvalues[i].im.abs()
    }

    /// Damping ratio -Re s / |s| of eigenvalue `i` (0 for s = 0).
    pub fn damping_ratio(&self, i: usize) -> f64 {
        let n = self.eigenvalues[i].norm();
        if n > 0.0 {
            -self.eigenvalues[i].re / n
        } else {
            0.0
        }
    }
}

impl GearPairModel {
    /// Mean of the mesh stiffness model over one mesh period at the centre
    /// distance of the displacements `u` (N/m): the constant stiffness of the
    /// linearisation about a loaded state.
    pub fn mean_mesh_stiffness(&self, u: &Vec6) -> f64 {
        let d = self
            .mesh_state(0.0, u, &[0.0; NDOF], Some(0.0))
            .centre_distance;
        self.params.stiffness.extremes(d, 4096).2
    }

    /// Linearisation about state `u0` at t = 0 with mesh stiffness `k` in drive contact:
    /// M without unbalance coupling, K = K_s + k g g_h^T, C = C_s + c_m(k) g g_h^T,
    /// with g the direction of the mesh force and g_h = dh/du at `u0` (equal in the
    /// exact form; in the paper form g_h adds the backlash change, so K is not
    /// symmetric). The geometric stiffness F_0 dg/du is left out: it is exact for an
    /// unloaded mesh (F_0 = 0) and of relative size F_0/(k d tan alpha) otherwise
    /// (about 4e-4 for the paper's pair under its 300 N m).
    pub fn linearise(&self, u0: &Vec6, k: f64) -> LinearSystem {
        let zero = [0.0; NDOF];
        let ms = self.mesh_state(0.0, u0, &zero, Some(k));
        let (g, gh) = (ms.grad, ms.grad_h);
        let (ks, cs) = self.support_matrices();
        let c = self.mesh_damping(k);
        let masses = self.masses();
        let inertias = self.inertias();
        let mdiag = [
            masses[0],
            masses[0],
            inertias[0],
            masses[1],
            masses[1],
            inertias[1],
        ];
        let mut mass = [[0.0; NDOF]; NDOF];
        let mut damping = [[0.0; NDOF]; NDOF];
        let mut stiffness = [[0.0; NDOF]; NDOF];
        let mesh = self.params.mesh_enabled;
        for i in 0..NDOF {
            mass[i][i] = mdiag[i];
            stiffness[i][i] = ks[i];
            damping[i][i] = cs[i];
            if mesh {
                for j in 0..NDOF {
                    stiffness[i][j] += k * g[i] * gh[j];
                    damping[i][j] += c * g[i] * gh[j];
                }
            }
        }
        LinearSystem {
            mass,
            damping,
            stiffness,
        }
    }
}

impl GearPairModel {
    /// Linearisation about the state `u0` (zero velocity perturbation) at time
    /// `t` with the mesh stiffness held at `k`, by central finite differences of
    /// the residual: includes the geometric stiffness of a loaded mesh and the
    /// state dependence of the contact geometry exactly (to the differencing error,
    /// about 1e-9 relative). Unbalance and transmission error are left out.
    /// `u0` must be away from a contact switch.
    pub fn linearise_numeric(&self, t: f64, u0: &Vec6, k: f64) -> LinearSystem {
        let quiet = self.without_excitation();
        let rb = self.base_radii();
        let steps = [1e-9, 1e-9, 1e-9 / rb[0], 1e-9, 1e-9, 1e-9 / rb[1]];
        let zero = [0.0; NDOF];
        let mut stiffness = [[0.0; NDOF]; NDOF];
        let mut damping = [[0.0; NDOF]; NDOF];
        let (mut rp, mut rm) = ([0.0; NDOF], [0.0; NDOF]);
        for j in 0..NDOF {
            let (mut up, mut um) = (*u0, *u0);
            up[j] += steps[j];
            um[j] -= steps[j];
            quiet.residual(t, &up, &zero, &zero, Some(k), &mut rp);
            quiet.residual(t, &um, &zero, &zero, Some(k), &mut rm);
            for i in 0..NDOF {
                stiffness[i][j] = (rp[i] - rm[i]) / (2.0 * steps[j]);
            }
            let hv = steps[j] * 1e3;
            let (mut vp, mut vm) = (zero, zero);
            vp[j] = hv;
            vm[j] = -hv;
            quiet.residual(t, u0, &vp, &zero, Some(k), &mut rp);
            quiet.residual(t, u0, &vm, &zero, Some(k), &mut rm);
            for i in 0..NDOF {
                damping[i][j] = (rp[i] - rm[i]) / (2.0 * hv);
            }
        }
        LinearSystem {
            mass: quiet.mass_matrix(t, u0),
            damping,
            stiffness,
        }
    }
}

/// Eigenvalues of a real quasi-triangular (real Schur) matrix of size n, with
/// entry (i, j) from `t`: the 1 x 1 blocks and the roots of each 2 x 2 block.
fn quasi_triangular_eigenvalues(n: usize, t: impl Fn(usize, usize) -> f64) -> Vec<Complex<f64>> {
    let mut out = Vec::with_capacity(n);
    let mut m = 0;
    while m < n {
        if m + 1 == n || t(m + 1, m) == 0.0 {
            out.push(Complex::new(t(m, m), 0.0));
            m += 1;
            continue;
        }
        let (a, b, c, d) = (t(m, m), t(m, m + 1), t(m + 1, m), t(m + 1, m + 1));
        let half_trace = 0.5 * (a + d);
        let half_diff = 0.5 * (a - d);
        let disc = half_diff * half_diff + b * c;
        if disc >= 0.0 {
            // Real roots, the larger in magnitude first, the other from the determinant.
            let r = half_trace + half_trace.signum() * disc.sqrt();
            let det = a * d - b * c;
            let other = if r != 0.0 { det / r } else { 0.0 };
            out.push(Complex::new(r, 0.0));
            out.push(Complex::new(other, 0.0));
        } else {
            let im = (-disc).sqrt();
            out.push(Complex::new(half_trace, im));
            out.push(Complex::new(half_trace, -im));
        }
        m += 2;
    }
    out
}

/// Null vectors of the n x n matrix `a` for its `g` smallest singular values:
/// the right singular vectors y_k (columns of V), so that a y_k is small.
/// None if the SVD fails.
fn null_vectors<T: ComplexField<RealField = f64>>(a: DMatrix<T>, g: usize) -> Option<Vec<Vec<T>>> {
    let n = a.nrows();
    let svd = SVD::try_new(a, false, true, f64::EPSILON, 10_000)?;
    let v_t = svd.v_t?;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]));
    Some(
        order[..g]
            .iter()
            .map(|&k| (0..n).map(|d| v_t[(k, d)].clone().conjugate()).collect())
            .collect(),
    )
}

/// Right null vectors y_k (a y_k small) and left null vectors z_k (z_k^T a
/// small, the right null vectors of a^T) of `a` for its `g` smallest singular
/// values. Each comes from the V of its own SVD: the U of nalgebra's SVD is
/// not accurate enough for a null vector.
#[allow(clippy::type_complexity)]
fn null_spaces<T: ComplexField<RealField = f64>>(
    a: DMatrix<T>,
    g: usize,
) -> Option<(Vec<Vec<T>>, Vec<Vec<T>>)> {
    let left = null_vectors(a.transpose(), g)?;
    Some((null_vectors(a, g)?, left))
}

impl LinearSystem {
    /// Undamped modes of M q'' + K q = 0 from the full (non-symmetric)
    /// eigenproblem M^-1 K phi = lambda phi (see [`Modes`]). It is solved as
    /// the similar problem L^-1 K L^-T y = lambda y, M = L L^T, by a real Schur
    /// decomposition; the shapes and projections are the null vectors of
    /// L^-1 K L^-T - lambda I (a singular value decomposition per distinct
    /// eigenvalue), so a repeated eigenvalue gets independent shapes.
    pub fn modes(&self) -> Modes {
        self.try_modes().unwrap_or(Modes {
            frequencies: [f64::NAN; NDOF],
            growth_rates: [f64::NAN; NDOF],
            shapes: [[f64::NAN; NDOF]; NDOF],
            projections: [[f64::NAN; NDOF]; NDOF],
        })
    }

    fn try_modes(&self) -> Option<Modes> {
        let m = Matrix6::from_fn(|i, j| self.mass[i][j]);
        let k = Matrix6::from_fn(|i, j| self.stiffness[i][j]);
        if !(m.iter().chain(k.iter()).all(|x| x.is_finite())) {
            return None;
        }
        let l = Cholesky::new(m)?.l();
        // B = L^-1 K L^-T = (L^-1 (L^-1 K)^T)^T.
        let x = l.solve_lower_triangular(&k)?;
        let b = l.solve_lower_triangular(&x.transpose())?.transpose();
        let schur = Schur::try_new(b, f64::EPSILON, 10_000 * NDOF)?;
        let (_, t) = schur.unpack();
        let mut lambda = quasi_triangular_eigenvalues(NDOF, |i, j| t[(i, j)]);
        let scale = lambda.iter().map(|z| z.norm()).fold(0.0, f64::max);
        if !scale.is_finite() {
            return None;
        }
        let tol = ZERO_EIGENVALUE * scale;
        for z in &mut lambda {
            if z.im.abs() <= tol {
                z.im = 0.0;
            }
            if z.norm() <= tol {
                *z = Complex::new(0.0, 0.0);
            }
        }
        // Groups of equal eigenvalues, each with its null vectors.
        let mut shapes = Vec::with_capacity(NDOF);
        let mut projections = Vec::with_capacity(NDOF);
        let mut values = Vec::with_capacity(NDOF);
        let mut done = [false; NDOF];
        for i in 0..NDOF {
            if done[i] {
                continue;
            }
            let group: Vec<usize> = (i..NDOF)
                .filter(|&j| !done[j] && (lambda[j] - lambda[i]).norm() <= tol)
                .collect();
            let g = group.len();
            let mean = group.iter().map(|&j| lambda[j]).sum::<Complex<f64>>() / g as f64;
            for &j in &group {
                done[j] = true;
            }
            let (ys, zs) = if mean.im == 0.0 {
                let a = DMatrix::from_fn(NDOF, NDOF, |r, c| {
                    b[(r, c)] - if r == c { mean.re } else { 0.0 }
                });
                let (ys, zs) = null_spaces(a, g)?;
                let c = |v: Vec<Vec<f64>>| -> Vec<Vec<Complex<f64>>> {
                    v.into_iter()
                        .map(|x| x.into_iter().map(|r| Complex::new(r, 0.0)).collect())
                        .collect()
                };
                (c(ys), c(zs))
            } else {
                let a = DMatrix::from_fn(NDOF, NDOF, |r, c| {
                    Complex::new(b[(r, c)], 0.0) - if r == c { mean } else { 0.0.into() }
                });
                null_spaces(a, g)?
            };
            // Biorthonormal left vectors: Z' = Z (Y^T Z)^-1.
            let ytz = DMatrix::from_fn(g, g, |r, c| {
                (0..NDOF).map(|d| ys[r][d] * zs[c][d]).sum::<Complex<f64>>()
            });
            let inv = ytz.try_inverse()?;
            for (a, y) in ys.iter().enumerate() {
                let z: Vec<Complex<f64>> = (0..NDOF)
                    .map(|d| (0..g).map(|c| zs[c][d] * inv[(c, a)]).sum())
                    .collect();
                // Phase: the largest component of y real.
                let big = (0..NDOF)
                    .max_by(|&p, &q| y[p].norm().total_cmp(&y[q].norm()))
                    .unwrap_or(0);
                let rot = y[big].conj() / y[big].norm();
                let y6 = Vector6::from_fn(|d, _| (y[d] * rot).re);
                let z6 = Vector6::from_fn(|d, _| (z[d] / rot).re);
                // phi = L^-T y, w = L z; the sign: the largest component of phi positive.
                let phi = l.transpose().solve_upper_triangular(&y6)?;
                let w = l * z6;
                let sign = if phi[phi.iamax()] < 0.0 { -1.0 } else { 1.0 };
                shapes.push(phi * sign);
                projections.push(w * sign);
                values.push(mean);
            }
        }
        let roots: Vec<Complex<f64>> = values.iter().map(|z| z.sqrt()).collect();
        let mut order: Vec<usize> = (0..NDOF).collect();
        order.sort_by(|&i, &j| {
            (roots[i].re.abs(), roots[i].im.abs())
                .partial_cmp(&(roots[j].re.abs(), roots[j].im.abs()))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let mut out = Modes {
            frequencies: [0.0; NDOF],
            growth_rates: [0.0; NDOF],
            shapes: [[0.0; NDOF]; NDOF],
            projections: [[0.0; NDOF]; NDOF],
        };
        for (n, &i) in order.iter().enumerate() {
            out.frequencies[n] = roots[i].re.abs();
            out.growth_rates[n] = roots[i].im.abs();
            for d in 0..NDOF {
                out.shapes[n][d] = shapes[i][d];
                out.projections[n][d] = projections[i][d];
            }
        }
        Some(out)
    }

    /// Eigenvalues of the damped system M q'' + C q' + K q = 0 from its
    /// first-order form [[0, I], [-M^-1 K, -M^-1 C]] (real Schur
    /// decomposition); None if M is singular or the iteration fails.
    pub fn damped_modes(&self) -> Option<DampedModes> {
        let m = Matrix6::from_fn(|i, j| self.mass[i][j]);
        let k = Matrix6::from_fn(|i, j| self.stiffness[i][j]);
        let c = Matrix6::from_fn(|i, j| self.damping[i][j]);
        let lu = m.lu();
        let mk = lu.solve(&k)?;
        let mc = lu.solve(&c)?;
        let mut a = SMatrix::<f64, 12, 12>::zeros();
        for i in 0..NDOF {
            a[(i, NDOF + i)] = 1.0;
            for j in 0..NDOF {
                a[(NDOF + i, j)] = -mk[(i, j)];
                a[(NDOF + i, NDOF + j)] = -mc[(i, j)];
            }
        }
        if !a.iter().all(|x| x.is_finite()) {
            return None;
        }
        let schur = Schur::try_new(a, f64::EPSILON, 10_000 * 2 * NDOF)?;
        let (_, t) = schur.unpack();
        let mut s = quasi_triangular_eigenvalues(2 * NDOF, |i, j| t[(i, j)]);
        s.sort_by(|p, q| {
            (p.im.abs(), p.re)
                .partial_cmp(&(q.im.abs(), q.re))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let mut eigenvalues = [Complex::new(0.0, 0.0); 2 * NDOF];
        eigenvalues.copy_from_slice(&s);
        Some(DampedModes { eigenvalues })
    }
}
