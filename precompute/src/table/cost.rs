//! Up-front estimates of the memory (bytes) and time (s) a computation needs, checked against limits.
//!
//! The estimates count what dominates (per-frequency Bloch waves, spectra,
//! matrices, dense systems, output rows) with per-item costs measured on a
//! 2-core x86-64 workstation (2026-12-16); they are meant to be right to a
//! factor of about two, so that a request a thousand times too large is
//! refused before it allocates, with the estimate in the message.

/// Memory and time of one computation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Cost {
    /// Peak memory, bytes.
    pub bytes: f64,
    /// Wall time on the machine's threads, s.
    pub seconds: f64,
}

impl Cost {
    /// Both parts of two costs, as when one computation follows the other
    /// (memory: the larger peak; time: the sum).
    pub fn then(self, next: Cost) -> Cost {
        Cost {
            bytes: self.bytes.max(next.bytes),
            seconds: self.seconds + next.seconds,
        }
    }
}

/// The most a command may use; `f64::INFINITY` for no limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Peak memory, bytes.
    pub max_bytes: f64,
    /// Estimated wall time, s.
    pub max_seconds: f64,
}

impl Limits {
    /// No limit (the library default).
    pub const NONE: Limits = Limits {
        max_bytes: f64::INFINITY,
        max_seconds: f64::INFINITY,
    };

    /// `Ok` if `cost` of `what` fits; otherwise what it would need and how
    /// to get it (`hint`: the arguments that set its size).
    pub fn check(&self, what: &str, cost: Cost, hint: &str) -> Result<(), TooLarge> {
        // Written as "fits" so that a NaN estimate does not fit.
        let fits = |x: f64, max: f64| x <= max;
        if !fits(cost.bytes, self.max_bytes) || !fits(cost.seconds, self.max_seconds) {
            return Err(TooLarge {
                what: what.to_string(),
                cost,
                limits: *self,
                hint: hint.to_string(),
            });
        }
        Ok(())
    }
}

/// A computation refused because its estimate exceeds the limits.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{what} would need about {} of memory and {} (limits {} and {}, --max-memory and --max-time); {hint}",
    bytes_text(.cost.bytes),
    seconds_text(.cost.seconds),
    bytes_text(.limits.max_bytes),
    seconds_text(.limits.max_seconds)
)]
pub struct TooLarge {
    /// What was to be computed.
    pub what: String,
    /// Its estimate.
    pub cost: Cost,
    /// The limits it exceeds.
    pub limits: Limits,
    /// The arguments that set its size.
    pub hint: String,
}

/// `bytes` as B, kB, MB, GB or TB (decimal), `unlimited` for infinity.
///
/// ```
/// use railgreen_precompute::table::cost::bytes_text;
/// assert_eq!(bytes_text(1.5e9), "1.5 GB");
/// assert_eq!(bytes_text(1.134e300), "1.13e288 TB"); // short, not 289 digits
/// assert_eq!(bytes_text(f64::INFINITY), "unlimited");
/// ```
pub fn bytes_text(bytes: f64) -> String {
    if !bytes.is_finite() {
        return "unlimited".into();
    }
    let units = [(1e12, "TB"), (1e9, "GB"), (1e6, "MB"), (1e3, "kB")];
    match units.iter().find(|(u, _)| bytes >= *u) {
        // beyond a thousand TB: the short scientific form, not hundreds of digits
        Some((u, name)) if bytes / u >= 1e3 => format!("{} {name}", crate::model::short(bytes / u)),
        Some((u, name)) => format!("{:.1} {name}", bytes / u),
        None => format!("{bytes:.0} B"),
    }
}

/// `s` as seconds, minutes, hours or days, `unlimited` for infinity.
///
/// ```
/// use railgreen_precompute::table::cost::seconds_text;
/// assert_eq!(seconds_text(90.0), "90.0 s");
/// assert_eq!(seconds_text(3.0e5), "3 days");
/// assert_eq!(seconds_text(8.64e304), "1e300 days"); // short, not 301 digits
/// ```
pub fn seconds_text(s: f64) -> String {
    if !s.is_finite() {
        "unlimited".into()
    } else if s < 120.0 {
        format!("{s:.1} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 172_800.0 {
        format!("{:.0} h", s / 3600.0)
    } else if s < 86_400.0 * 1e4 {
        format!("{:.0} days", s / 86_400.0)
    } else {
        format!("{} days", crate::model::short(s / 86_400.0))
    }
}

/// Worker threads the estimates divide parallel work by.
fn threads() -> f64 {
    rayon::current_num_threads().max(1) as f64
}

/// Bytes of one frequency bin of a Green's-field solver with `points_per_bay` receivers per bay.
fn bin_bytes(points_per_bay: usize) -> f64 {
    // Bloch waves, transfer matrices (~1.5 kB) and the 64-byte offset-table row per grid point.
    1500.0 + 64.0 * points_per_bay as f64
}

/// CPU seconds per frequency bin of a solver's Bloch waves.
const BIN_SETUP_S: f64 = 3e-5;
/// CPU seconds per (receiver, frequency bin) of a Green's field (receptance, fold, FFT).
const FIELD_PAIR_S: f64 = 1.3e-8;

/// Green's fields of `sources` sources with `receivers` grid receivers each,
/// `bins` frequency bins (oversampling `q`), `points_per_bay` per bay.
pub fn green_fields(
    sources: f64,
    receivers: f64,
    bins: f64,
    q: f64,
    points_per_bay: usize,
) -> Cost {
    let tile = receivers.min(256.0);
    Cost {
        bytes: bins * bin_bytes(points_per_bay) + threads() * tile * bins / q.max(1.0) * 16.0,
        seconds: (bins * BIN_SETUP_S + sources * receivers * bins * FIELD_PAIR_S) / threads(),
    }
}

/// The memory probes of a table build: two sources, `receivers` fixed
/// receivers, observed over `observe_s` at step `dt_s` (clamped as the probes do).
pub fn memory_probes(observe_s: f64, dt_s: f64, receivers: f64) -> Cost {
    let probe_dt = dt_s.max(5e-5);
    let samples = observe_s / probe_dt;
    let bins = 1.1 * observe_s / probe_dt + 1.0;
    green_fields(2.0, receivers, bins, 1.0, 64).then(Cost {
        bytes: 2.0 * receivers * samples * 8.0 * 2.0,
        seconds: 0.0,
    })
}

/// The Green's matrices of a table build: `n_loads` loads at `speed_m_per_s`,
/// positions spanning `span_m`, `lags` lags of `dt_s`, `phases` stored
/// phases (twice as many computed), on a bay `bay_m` with `points_per_bay`.
#[allow(clippy::too_many_arguments)]
pub fn green_matrices(
    n_loads: usize,
    span_m: f64,
    speed_m_per_s: f64,
    dt_s: f64,
    lags: f64,
    phases: f64,
    bay_m: f64,
    points_per_bay: usize,
) -> Cost {
    let q = 2.0;
    let bins = crate::green::matrix::PERIOD_MEMORIES * lags * q / 2.0 * 1.05 + 1.0;
    let dy = bay_m / points_per_bay as f64;
    let receivers = (speed_m_per_s * dt_s * lags + 2.0 * span_m) / dy + 8.0;
    let n = n_loads as f64;
    let fields = green_fields(2.0 * phases, receivers, bins, q, points_per_bay);
    // The check on a grid twice as fine: one phase, twice the receivers.
    let fine = green_fields(1.0, 2.0 * receivers, bins, q, 2 * points_per_bay);
    let matrices = Cost {
        // Every computed phase (cached) and the table's copy, f64.
        bytes: 3.0 * 2.0 * phases * n * n * lags * 8.0,
        seconds: 0.0,
    };
    Cost {
        bytes: fields.bytes + fine.bytes + matrices.bytes,
        seconds: fields.seconds + fine.seconds,
    }
}

/// A receptance sweep: `frequencies` × `points` responses, by the periodic
/// solver or (`direct_bays`) the direct one with that many bays.
pub fn receptance_sweep(frequencies: f64, points: usize, direct_bays: Option<usize>) -> Cost {
    let rows = frequencies * points as f64;
    // Result (32 B) and CSV text (~100 B) per response, all held until written.
    let out = rows * 140.0;
    match direct_bays {
        None => Cost {
            bytes: out,
            seconds: (frequencies * 4e-5 + rows * 2e-6) / threads(),
        },
        Some(bays) => {
            let n = 2.0 * (bays as f64 + 1.0);
            // A dense complex system per frequency (one per thread), LU ~ n³ / 3 complex MACs.
            Cost {
                bytes: out + threads() * n * n * 16.0,
                seconds: frequencies * (n * n * n * 2e-9 + n * n * 0.25e-6) / threads(),
            }
        }
    }
}

/// A run of `steps` steps whose output holds `rows_per_step` CSV rows per step (~100 B each).
pub fn time_run(steps: f64, rows_per_step: f64, seconds_per_step: f64) -> Cost {
    Cost {
        bytes: steps * rows_per_step * 100.0,
        seconds: steps * seconds_per_step,
    }
}

/// A finite-element run: `elements` rail elements, `substeps` time steps in all.
pub fn fe_run(elements: f64, substeps: f64) -> Cost {
    // Banded factor, state vectors and per-element data; ~20 ns per element per step (measured).
    Cost {
        bytes: elements * 3000.0,
        seconds: elements * substeps * 2e-8,
    }
}

/// The direct f64 convolution: Green's matrices of `phases_per_bay` phases
/// of `lags` lags on its fine receiver grid (as [`green_matrices`]), then
/// `steps` steps of `N² lags` multiply-adds.
#[allow(clippy::too_many_arguments)]
pub fn direct_convolution(
    n_loads: usize,
    span_m: f64,
    speed_m_per_s: f64,
    dt_s: f64,
    lags: f64,
    phases_per_bay: f64,
    bay_m: f64,
    steps: f64,
) -> Cost {
    let n = n_loads as f64;
    // It computes the phases it needs, not twice as many as a table build.
    let matrices = green_matrices(
        n_loads,
        span_m,
        speed_m_per_s,
        dt_s,
        lags,
        0.5 * phases_per_bay,
        bay_m,
        crate::verify::convolution::DIRECT_POINTS_PER_BAY,
    );
    matrices.then(Cost {
        bytes: steps * n * 16.0,
        seconds: steps * n * n * lags * 1e-9,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_refuse_what_exceeds_either_part_and_say_so() {
        let limits = Limits {
            max_bytes: 4e9,
            max_seconds: 600.0,
        };
        let small = Cost {
            bytes: 1e8,
            seconds: 3.0,
        };
        assert!(limits.check("x", small, "").is_ok());
        let big = Cost {
            bytes: 7.8e9,
            seconds: 3.0,
        };
        let e = limits
            .check("a receptance sweep", big, "raise --df")
            .unwrap_err();
        let text = e.to_string();
        assert!(text.contains("7.8 GB") && text.contains("4.0 GB"), "{text}");
        assert!(text.contains("raise --df"), "{text}");
        let slow = Cost {
            bytes: 1.0,
            seconds: 4000.0,
        };
        assert!(limits.check("x", slow, "").is_err());
        // A NaN estimate is refused, not waved through.
        let nan = Cost {
            bytes: f64::NAN,
            seconds: 0.0,
        };
        assert!(limits.check("x", nan, "").is_err());
        assert!(Limits::NONE.check("x", big, "").is_ok());
    }

    #[test]
    fn the_paper_table_build_is_estimated_within_a_factor_of_a_few() {
        // Measured 2026-12-16 (V = 80, L = 5682, P = 32, 64 per bay): about
        // 10 s wall on 2 cores and 370 MB peak (probes included).
        let dt = 1.0 / (32.0 * 1067.0);
        let c = green_matrices(2, 1.8, 80.0, dt, 5682.0, 32.0, 0.6, 64)
            .then(memory_probes(1.0, dt, 6.0));
        let wall_2_cores = c.seconds * threads() / 2.0;
        assert!((3.0..30.0).contains(&wall_2_cores), "{c:?}");
        assert!((1e8..1.5e9).contains(&c.bytes), "{c:?}");
    }
}
