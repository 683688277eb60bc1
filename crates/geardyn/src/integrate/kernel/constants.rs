//! The per-simulation constants of the kernel, in one type for one simulation
//! (`Constants<f64>`, held by [`super::Sim`]) and for the lanes of a batch side
//! by side (`Constants<L>`, built by [`Constants::gather`]).

use crate::integrate::lane::Lane;
use crate::model::NDOF;

/// A field of [`Constants`] gathered from the fields of single simulations,
/// lane l from the l-th.
trait Gather<S> {
    fn gather<'s>(fields: impl Iterator<Item = &'s S>) -> Self
    where
        S: 's;
}

impl<L: Lane> Gather<f64> for L {
    fn gather<'s>(fields: impl Iterator<Item = &'s f64>) -> Self {
        let mut x = L::splat(0.0);
        for (l, f) in fields.enumerate() {
            x.put(l, *f);
        }
        x
    }
}

impl<L: Lane, const N: usize> Gather<[f64; N]> for [L; N] {
    fn gather<'s>(fields: impl Iterator<Item = &'s [f64; N]>) -> Self {
        let mut x = [L::splat(0.0); N];
        for (l, f) in fields.enumerate() {
            for i in 0..N {
                x[i].put(l, f[i]);
            }
        }
        x
    }
}

/// Declares [`Constants`] from its fields (types in `T`) and their gathering
/// lane by lane: the field list is written once.
macro_rules! constants {
    ($($(#[doc = $doc:literal])+ $name:ident: $ty:ty,)+) => {
        /// The constants of one simulation (`T = f64`) or of several, one per lane.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub(super) struct Constants<T> {
            $($(#[doc = $doc])+ pub(super) $name: $ty,)+
        }

        impl<L: Lane> Constants<L> {
            /// The constants of `sims` side by side, lane l holding the l-th
            /// (lanes beyond the last zero).
            pub(super) fn gather<'c>(
                sims: impl Iterator<Item = &'c Constants<f64>> + Clone,
            ) -> Self {
                Constants {
                    $($name: Gather::gather(sims.clone().map(|c| &c.$name)),)+
                }
            }
        }
    };
}

constants! {
    /// 1 / d_0 (1/m), d_0 the nominal centre distance.
    inv_d0: T,
    /// Base radii r_bp, r_bg (m).
    rb: [T; 2],
    /// Half backlash b_0 (m).
    half_backlash: T,
    /// r_bp Omega_p + r_bg Omega_g (m/s): the nominal rotations' share of h'.
    rot_rate_offset: T,
    /// Nominal speeds Omega_p, Omega_g (rad/s).
    speeds: [T; 2],
    /// f^2, f the mesh damping factor of c_m = f sqrt(k_m) (kg).
    damping_sq: T,
    /// d_0 sin alpha_0 (m): the line of action's length at the nominal centres.
    line0: T,
    /// The mass matrix's diagonal: m, m, J + m e^2 of each gear (kg, kg m^2).
    mass: [T; NDOF],
    /// Support stiffness diagonal (N/m; zero for rotations).
    ks: [T; NDOF],
    /// Support damping diagonal (N s/m; zero for rotations).
    cs: [T; NDOF],
    /// External forces: gravity on the translations, the torques (N, N m).
    fext: [T; NDOF],
    /// 1 / (M + gamma dt C + beta dt^2 K): the inverse diagonal of the tangent.
    dinv: [T; NDOF],
    /// Newton stops where |x_i| x_weights_i <= 1 for every i.
    x_weights: [T; NDOF],
    /// Unbalance moments m e (kg m).
    me: [T; 2],
    /// Gravity (m/s^2).
    gravity: [T; 2],
    /// Per gear, 1 / (d_th - me^2 / d_x) where the x and y diagonal terms are
    /// equal (the arrow block's Schur complement is then a constant), else 0.
    schur_const: [T; 2],
}
