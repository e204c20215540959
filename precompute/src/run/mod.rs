//! Running tables on the host: kernel runs of any shape and the demo's amplitude envelopes.

pub mod envelope;
pub mod simulate;
