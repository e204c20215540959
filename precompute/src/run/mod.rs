//! Running tables on the host: kernel runs of any shape, the demo's amplitude envelopes, wheel–rail coupled runs, the onboard estimator.

pub mod envelope;
pub mod estimate;
pub mod interact;
pub mod simulate;
pub mod speed;
