//! The linearised system: constant mesh stiffness, drive-flank contact, small
//! motion about a state; natural frequencies and mode shapes.

use super::{GearPairModel, Mat6, Vec6, NDOF};
use nalgebra::{Matrix6, SymmetricEigen};

/// Mass, damping and stiffness matrices of the linearised system.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSystem {
    /// Mass matrix (kg, kg m^2).
    pub mass: Mat6,
    /// Damping matrix.
    pub damping: Mat6,
    /// Stiffness matrix.
    pub stiffness: Mat6,
}

/// Natural frequencies (rad/s, ascending; the rigid-body rotation first, at 0)
/// and mass-normalised mode shapes (columns).
#[derive(Debug, Clone, PartialEq)]
pub struct Modes {
    /// Undamped natural frequencies (rad/s).
    pub frequencies: Vec6,
    /// Mode shapes: `shapes[k]` is mode k over the degrees of freedom.
    pub shapes: [Vec6; NDOF],
}

impl GearPairModel {
    /// Linearisation about state `u0` at t = 0 with mesh stiffness `k` in drive contact:
    /// M without unbalance coupling, K = K_s + k g g^T, C = C_s + c_m(k) g g^T,
    /// g = dh/du at `u0`. The geometric stiffness F_0 d^2h/du^2 is left out: it is
    /// exact for an unloaded mesh (F_0 = 0) and of relative size F_0/(k d) otherwise.
    pub fn linearise(&self, u0: &Vec6, k: f64) -> LinearSystem {
        let zero = [0.0; NDOF];
        let ms = self.mesh_state(0.0, u0, &zero, Some(k));
        let g = ms.grad;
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
                    stiffness[i][j] += k * g[i] * g[j];
                    damping[i][j] += c * g[i] * g[j];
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

impl LinearSystem {
    /// Undamped modes from K_s phi = w^2 M phi, with K_s the symmetric part of K
    /// (K is symmetric for the exact mesh law) and M diagonal.
    pub fn modes(&self) -> Modes {
        let s: Vec<f64> = (0..NDOF).map(|i| 1.0 / self.mass[i][i].sqrt()).collect();
        let a = Matrix6::from_fn(|i, j| {
            s[i] * 0.5 * (self.stiffness[i][j] + self.stiffness[j][i]) * s[j]
        });
        let eig = SymmetricEigen::new(a);
        let mut order: Vec<usize> = (0..NDOF).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let mut frequencies = [0.0; NDOF];
        let mut shapes = [[0.0; NDOF]; NDOF];
        for (k, &i) in order.iter().enumerate() {
            frequencies[k] = eig.eigenvalues[i].max(0.0).sqrt();
            for d in 0..NDOF {
                shapes[k][d] = s[d] * eig.eigenvectors[(d, i)];
            }
        }
        Modes {
            frequencies,
            shapes,
        }
    }
}
