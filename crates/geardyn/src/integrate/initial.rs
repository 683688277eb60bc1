//! The start of a run: the static equilibrium under the mean load and the
//! initial state.

use super::reference::Stepper;
use crate::error::{num, Error, Result};
use crate::linalg::solve_in_place;
use crate::model::{Contact, GearPairModel, Vec6, NDOF};

/// How to start.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum InitialCondition {
    /// Static equilibrium under the mean load (mean mesh stiffness, torques,
    /// gravity; no unbalance or transmission error), solved by Newton; zero
    /// velocities relative to the nominal speeds.
    #[default]
    StaticEquilibrium,
    /// All displacements and velocity perturbations zero.
    Zero,
    /// Given displacements and velocity perturbations.
    Given {
        /// Displacements.
        u: Vec6,
        /// Velocity perturbations.
        v: Vec6,
    },
}

pub(super) fn rotation_weights(model: &GearPairModel) -> Vec6 {
    let rb = model.base_radii();
    [1.0, 1.0, rb[0], 1.0, 1.0, rb[1]]
}

/// Static equilibrium under the mean load: supports, gravity, torques and the
/// drive-flank mesh force with the mean mesh stiffness at the equilibrium's
/// own (loaded) centre distance, the contact window the model uses there; the
/// pinion angle is the reference (phi_p = 0). Errors if the torques do not
/// balance through the ratio.
pub fn static_equilibrium(model: &GearPairModel) -> Result<Vec6> {
    let p = &model.params;
    let rb = model.base_radii();
    let quiet = model.without_excitation();
    let zero = [0.0; NDOF];
    let (ks, _) = model.support_matrices();
    let (mut k_mean, balance_torque) = if p.mesh_enabled {
        let (_, _, k_mean) = p.stiffness.extremes(p.pair.centre_distance, 4096);
        (k_mean, p.drive_torque * rb[1] / rb[0])
    } else {
        (0.0, 0.0)
    };
    let tol_t = 1e-9 * (p.load_torque.abs() + balance_torque.abs()).max(1e-12);
    if (p.load_torque - balance_torque).abs() > tol_t || (!p.mesh_enabled && p.drive_torque != 0.0)
    {
        return Err(Error::invalid(
            "load_torque",
            p.load_torque,
            "the torques do not balance through the gear ratio, so there is no static equilibrium",
            format!("T_g = T_p r_bg / r_bp = {balance_torque:.6} N m"),
        ));
    }
    if p.mesh_enabled && p.speed_profile.is_some() {
        // Along a profile the mesh carries T_p + (J_eq - J_p') Omega_p'(0) per
        // r_bp at t = 0 (docs/theory/runup.md); a deceleration that turns it
        // against the drive torque leaves no static state on the drive flanks.
        let (_, _, accel) = model.nominal(0, 0.0);
        let j_gear = model.drive_inertia() - model.inertias()[0] - model.unbalance_inertias()[0];
        let carried = p.drive_torque + j_gear * accel;
        if p.drive_torque != 0.0 && carried * p.drive_torque <= 0.0 {
            let limit = -p.drive_torque / j_gear;
            return Err(Error::invalid(
                "operating.speed_profile",
                format!("{} rad/s^2 at t = 0", num(accel)),
                format!(
                    "the profile decelerates the pinion faster than the load torque decelerates \
                     the gear: the mesh would carry {:.4e} N at t = 0, against the drive \
                     torque's sense, so there is no static state on the drive flanks to start \
                     from",
                    carried / rb[0]
                ),
                format!(
                    "an acceleration at t = 0 beyond {limit:.4e} rad/s^2 (a gentler \
                     deceleration), or integrator.initial = \"zero\""
                ),
            ));
        }
    }
    let mut u = [0.0; NDOF];
    for i in [0usize, 1, 3, 4] {
        let m = model.masses()[i / 3];
        let g = p.gravity[i % 3];
        if ks[i] > 0.0 {
            u[i] = m * g / ks[i];
        } else if g != 0.0 {
            return Err(Error::invalid(
                "supports",
                0.0,
                format!(
                    "{} has no support stiffness against gravity",
                    crate::model::DOF_NAMES[i]
                ),
                "a support stiffness > 0 in every direction gravity acts",
            ));
        }
    }
    if !p.mesh_enabled {
        return Ok(u);
    }
    // Start in drive contact: the rotation takes up the backlash and the mean deflection.
    u[5] = (p.half_backlash + p.drive_torque.abs() / rb[0] / k_mean) / rb[1];
    let weights = rotation_weights(model);
    let unknowns = [0usize, 1, 3, 4, 5];
    let f_mean = p.drive_torque / rb[0];
    let mut k_distance = p.pair.centre_distance;
    for _iter in 0..100 {
        let mut r = [0.0; NDOF];
        let mut ms = quiet.residual(0.0, &u, &zero, &zero, Some(k_mean), &mut r);
        if ms.centre_distance != k_distance {
            // The mean stiffness of the window at this iterate's centre distance.
            k_distance = ms.centre_distance;
            k_mean = p.stiffness.extremes(k_distance, 4096).2;
            if !(k_mean.is_finite() && k_mean > 0.0) {
                return Err(Error::StaticEquilibrium {
                    reason: format!(
                        "no mean mesh stiffness at the centre distance {k_distance:e} m"
                    ),
                    state: u,
                });
            }
            ms = quiet.residual(0.0, &u, &zero, &zero, Some(k_mean), &mut r);
        }
        if ms.contact != Contact::Drive {
            // A step left drive contact: turn the gear back into it.
            u[5] += (ms.backlash + f_mean / k_mean - ms.dte) / rb[1];
            ms = quiet.residual(0.0, &u, &zero, &zero, Some(k_mean), &mut r);
        }
        let mut jac = [[0.0; 5]; 5];
        let mut rhs = [0.0; 5];
        for (a, &i) in unknowns.iter().enumerate() {
            rhs[a] = -r[i];
            for (b, &j) in unknowns.iter().enumerate() {
                let mut kij = if i == j { ks[i] } else { 0.0 };
                if ms.contact != Contact::Separated {
                    kij += k_mean * ms.grad[i] * ms.grad_h[j];
                }
                jac[a][b] = kij;
            }
        }
        if !solve_in_place(&mut jac, &mut rhs) {
            return Err(Error::invalid(
                "supports",
                0.0,
                "the static stiffness is singular (a translation without support, or no mesh contact)",
                "support stiffness > 0",
            ));
        }
        let mut corr: f64 = 0.0;
        for (a, &i) in unknowns.iter().enumerate() {
            u[i] += rhs[a];
            corr = corr.max((rhs[a] * weights[i]).abs());
        }
        if corr < 1e-16 {
            return Ok(u);
        }
    }
    Err(Error::StaticEquilibrium {
        reason: "no convergence in 100 Newton iterations".into(),
        state: u,
    })
}

/// The initial displacements and velocity perturbations.
pub fn initial_state(model: &GearPairModel, ic: &InitialCondition) -> Result<(Vec6, Vec6)> {
    match ic {
        InitialCondition::StaticEquilibrium => Ok((static_equilibrium(model)?, [0.0; NDOF])),
        InitialCondition::Zero => Ok(([0.0; NDOF], [0.0; NDOF])),
        InitialCondition::Given { u, v } => {
            if u.iter().chain(v.iter()).any(|x| !x.is_finite()) {
                return Err(Error::invalid(
                    "initial",
                    format!("{u:?} {v:?}"),
                    "non-finite initial state",
                    "finite values",
                ));
            }
            Ok((*u, *v))
        }
    }
}

/// The state (u, v, a) at t = 0 and its contact: the initial condition and
/// the acceleration from M a = -f(u, v, 0).
pub(super) fn start(
    model: &GearPairModel,
    stepper: &Stepper,
    ic: &InitialCondition,
) -> Result<(super::kernel::State, Contact)> {
    let (u, v) = initial_state(model, ic)?;
    let a = stepper.acceleration(0.0, &u, &v, 0)?;
    Ok(((u, v, a), model.mesh_state(0.0, &u, &v, None).contact))
}
