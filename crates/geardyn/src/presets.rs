//! Ready-made inputs: the founding paper's gear pair and a cross-check pair.

use crate::geometry::{BasicRack, GearSpec, Material, PairSpec};

/// Bore radius assumed for the paper's pinion (m) (the paper gives none;
/// it only enters the fillet-foundation term).
pub const PAPER_PINION_BORE_RADIUS: f64 = 0.015;
/// Bore radius assumed for the paper's gear (m) (not given by the paper).
pub const PAPER_GEAR_BORE_RADIUS: f64 = 0.030;

/// The gear pair of the founding paper (Table 1): m = 5 mm, z = 21/55,
/// 20 deg, b = 40 mm, steel (206 GPa, 0.3, 7850 kg/m^3), standard ISO 53
/// rack, no profile shift, centre distance 190 mm. Bores are assumptions.
pub fn paper_pair() -> PairSpec {
    let gear = |teeth, bore_radius| GearSpec {
        teeth,
        profile_shift: 0.0,
        addendum_coeff: None,
        bore_radius,
        material: Material::steel(),
        mass: None,
        inertia: None,
    };
    PairSpec {
        module: 5e-3,
        rack: BasicRack::standard(20f64.to_radians()),
        face_width: 0.040,
        pinion: gear(21, PAPER_PINION_BORE_RADIUS),
        gear: gear(55, PAPER_GEAR_BORE_RADIUS),
        centre_distance: Some(0.190),
    }
}

/// The pair of ROSS's gear-element test data (m = 2 mm, z = 62/62, b = 20 mm,
/// bore radius 35 mm, E = 206 GPa, nu = 0.3, 20 deg).
pub fn ross_pair() -> PairSpec {
    let gear = GearSpec {
        teeth: 62,
        profile_shift: 0.0,
        addendum_coeff: None,
        bore_radius: 0.035,
        material: Material::steel(),
        mass: None,
        inertia: None,
    };
    PairSpec {
        module: 2e-3,
        rack: BasicRack::standard(20f64.to_radians()),
        face_width: 0.020,
        pinion: gear,
        gear,
        centre_distance: None,
    }
}
