//! Host-side half of railgreen, laid out by stage of the pipeline:
//!
//! | stage | module |
//! |---|---|
//! | track model: rail, supports, derived data | [`model`] |
//! | receptances of the infinite periodic track (and the direct method) | [`receptance`] |
//! | space–time Green's functions and the Green's matrices of a scenario | [`green`] |
//! | the table: scenario, build, modal tail, cost estimates, writer | [`table`] |
//! | running a table on the host (kernel runs, envelopes) | [`run`] |
//! | independent references: direct convolution, finite elements | [`verify`] |
//! | files: opening tables ([`table::file`]), writing outputs whole ([`io`]) | [`io`] |

pub mod green;
pub mod io;
pub mod model;
pub mod receptance;
pub mod run;
pub mod table;
pub mod verify;

pub use model::track::{ConfigError, Track};
