//! The table of a scenario: what it asks for, what it costs, how it is built, compressed and written.

pub mod build;
pub mod cost;
pub mod describe;
pub mod file;
pub mod scenario;
pub mod set;
pub mod tail;
pub mod writer;
