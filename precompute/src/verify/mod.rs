//! Independent references for the table kernel: the direct f64 convolution and the finite-element model.

pub mod along;
pub mod convolution;
pub mod fe;
