//! The run shared by the firmware and the host test
//! (`tests/tests/firmware.rs` includes this file): the deterministic loads
//! of each step (the shape and step count come from the embedded table, see
//! `build.rs`).

use railgreen_core::{Constant, Harmonic, LoadSource};

/// Load sources (repeated cyclically for tables with more loads).
pub const N: usize = 2;
/// Static wheel load (N), prefilled as if acting forever.
pub const STATIC_N: f32 = 75e3;

/// Per-load source: static load plus a harmonic (1067 Hz and 430 Hz).
pub const SOURCES: [(Constant, Harmonic); N] = [
    (
        Constant { value_n: STATIC_N },
        Harmonic {
            amplitude_n: 5e3,
            frequency_hz: 1067.0,
            phase_rad: 0.0,
        },
    ),
    (
        Constant { value_n: STATIC_N },
        Harmonic {
            amplitude_n: 3e3,
            frequency_hz: 430.0,
            phase_rad: 1.0,
        },
    ),
];

/// The loads of step `n` (N) for `K` loads (sources repeat cyclically).
pub fn loads<const K: usize>(n: u64, dt_s: f64) -> [f32; K] {
    let mut p = [0.0; K];
    for (p, s) in p.iter_mut().zip(SOURCES.iter().cycle()) {
        *p = s.load_n(n, dt_s);
    }
    p
}
