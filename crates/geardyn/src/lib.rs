//! # geardyn
//!
//! Nonlinear vibration of spur gear pairs on flexible shafts and supports.
//!
//! This crate holds the physics and numerics: gear and pair geometry
//! ([`geometry`]), the time-varying mesh stiffness by the potential energy
//! method and simpler models ([`stiffness`]). All quantities are SI (m, kg,
//! s, rad, N, Pa) unless a name says otherwise.
//!
//! ```
//! use geardyn::geometry::{BasicRack, GearPair, GearSpec, Material, PairSpec};
//! let g = |teeth| GearSpec { teeth, profile_shift: 0.0, addendum_coeff: None, bore_radius: 0.02,
//!     material: Material::steel(), mass: None, inertia: None };
//! let pair = GearPair::new(&PairSpec { module: 5e-3, rack: BasicRack::standard(20f64.to_radians()),
//!     face_width: 0.04, pinion: g(21), gear: g(55), centre_distance: None }).unwrap();
//! assert!((pair.contact_ratio() - 1.670).abs() < 1e-3);
//! ```

pub mod analysis;
#[cfg(feature = "config")]
pub mod config;
pub mod error;
pub mod fastmath;
pub mod geometry;
pub mod integrate;
pub mod linalg;
pub mod model;
pub mod presets;
pub mod quadrature;
pub mod stiffness;

pub use error::{Error, Result};
