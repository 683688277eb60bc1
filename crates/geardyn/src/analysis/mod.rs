//! Analyses of recorded responses.

pub mod doe;
pub mod paper;
pub mod spectrum;
