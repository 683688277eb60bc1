//! The linear modes of a model about its static state.

use crate::error::{Error, Result};
use crate::model::linear::Modes;
use crate::model::{GearPairModel, Vec6};

/// Undamped linear modes about the static state, with the mesh stiffness held at
/// its mean over a mesh period at the static state's centre distance
/// ([`GearPairModel::mean_mesh_stiffness`]): the full, non-symmetric eigenproblem
/// of the numerical linearisation ([`crate::model::linear::LinearSystem::modes`]).
pub fn natural_modes(model: &GearPairModel) -> Result<Modes> {
    let u0 = crate::integrate::static_equilibrium(model)?;
    let k_mean = model.mean_mesh_stiffness(&u0);
    let modes = model.linearise_numeric(0.0, &u0, k_mean).modes();
    if !modes.frequencies.iter().all(|w| w.is_finite()) {
        return Err(Error::invalid(
            "natural_frequencies",
            "NaN",
            "the eigenvalue iteration of the linearised system failed",
            "a positive definite mass matrix and finite stiffness",
        ));
    }
    Ok(modes)
}

/// Linear natural frequencies (rad/s, ascending, the rigid-body rotation first
/// at 0) of [`natural_modes`]. A flutter pair (complex eigenvalues, see
/// [`Modes`]) shows as two equal frequencies; its growth rates are in
/// [`natural_modes`].
pub fn natural_frequencies(model: &GearPairModel) -> Result<Vec6> {
    Ok(natural_modes(model)?.frequencies)
}
