//! Space–time Green's functions of the track (hat fields) and the Green's matrices of a moving-load scenario.

mod field;
pub mod matrix;

pub use field::*;
