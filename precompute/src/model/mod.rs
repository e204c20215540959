//! The track: Timoshenko rail, discrete 5-DOF supports, their parameters and derived data.

pub mod beam;
pub mod support;
pub mod track;
pub mod track_info;
