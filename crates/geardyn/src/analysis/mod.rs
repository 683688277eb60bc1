//! Analyses of recorded responses.

pub mod spectrum;
