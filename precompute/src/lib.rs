//! Host-side half of railgreen: the track model, the frequency-domain full
//! solver (receptances of the infinite periodic track), space–time Green's
//! functions, Green's matrices of moving-load scenarios and the table
//! writer, plus an independent time-domain finite-element model.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod beam;
pub mod build;
pub mod convolution;
pub mod cost;
pub mod envelope;
pub mod fe;
pub mod green;
pub mod matrix;
pub mod receptance;
pub mod scenario;
pub mod simulate;
pub mod support;
pub mod table_writer;
pub mod tail;
pub mod track;
pub mod track_info;

pub use track::{ConfigError, Track};
