//! Shared helpers of the railgreen integration tests: scenarios, table builds, kernel runs, error measures.

pub mod qemu;

use railgreen_precompute::Track;
use railgreen_precompute::run::simulate::{AlignedBytes, KernelRun, run_kernel};
use railgreen_precompute::table::build::{BuildReport, build_table};
use railgreen_precompute::table::scenario::{Scenario, TailKind};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

/// Initial positions of `n` loads: one wheel at 0, a bogie pair 1.8 m apart (the paper's), two bogies
/// `[0, 1.8, 6.0, 7.8]` m.
pub fn positions(n: usize) -> Vec<f64> {
    match n {
        1 => vec![0.0],
        2 => vec![0.0, 1.8],
        4 => vec![0.0, 1.8, 6.0, 7.8],
        _ => (0..n).map(|i| 1.8 * i as f64).collect(),
    }
}

/// Paper track scenario: `loads`, speed `speed`, `spp` steps per period of 1067 Hz, fixed memory
/// and phase count (no automatic choice, so that tests are fast and reproducible) and no modal
/// tail (the memory ends at `memory_s`, as the direct solver's does).
pub fn scenario(speed: f64, loads: &[f64], spp: f64, memory_s: f64, phases: usize) -> Scenario {
    let mut s = Scenario::paper(speed);
    s.load_positions_m = loads.to_vec();
    s.samples_per_period = Some(spp);
    s.memory_s = Some(memory_s);
    s.phases = Some(phases);
    s.tail = TailKind::None;
    s
}

/// A built table: aligned bytes, the build report and the build wall time (s).
pub struct Built {
    /// The table bytes, 4-byte aligned.
    pub bytes: AlignedBytes,
    /// What the build reported.
    pub report: BuildReport,
    /// Wall time of the build, s.
    pub build_s: f64,
}

/// The table of `s` on `track`, built once per test binary: tests that need
/// the same table (the contact and estimator tests at 20 and 80 m/s) share
/// it, and a test asking while another builds it waits for that build.
/// `build_s` is the wall time of the one build.
pub fn build(track: &Track, s: &Scenario) -> &'static Built {
    type Cache = Mutex<HashMap<String, &'static OnceLock<Built>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    // Debug prints every f64 exactly (shortest round trip), so equal keys are equal inputs.
    let key = format!("{track:?}|{s:?}");
    let cell = {
        let mut cache = CACHE
            .get_or_init(Cache::default)
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        *cache
            .entry(key)
            .or_insert_with(|| Box::leak(Box::new(OnceLock::new())))
    };
    cell.get_or_init(|| {
        let t0 = Instant::now();
        let (bytes, report) = build_table(track, s, &|_, _, _| {}).expect("table build");
        Built {
            bytes: AlignedBytes::new(&bytes),
            report,
            build_s: t0.elapsed().as_secs_f64(),
        }
    })
}

/// Run the table kernel for `steps` steps; returns the run and its wall time (s).
pub fn kernel(
    built: &Built,
    steps: usize,
    prefill: Option<&[f64]>,
    load: &dyn Fn(usize, usize) -> f64,
) -> (KernelRun, f64) {
    let t0 = Instant::now();
    let table = built.bytes.table().expect("table reads back");
    let run = run_kernel(&table, steps, prefill, load).expect("kernel run");
    (run, t0.elapsed().as_secs_f64())
}

/// Relative RMS difference of column `k` of `a` against the reference `b`, over rows `rows`.
pub fn rel_rms(a: &[Vec<f64>], b: &[Vec<f64>], k: usize, rows: std::ops::Range<usize>) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for n in rows {
        num += (a[n][k] - b[n][k]).powi(2);
        den += b[n][k].powi(2);
    }
    (num / den).sqrt()
}

/// `cos(2 pi f n dt)` on every load (in phase): unit harmonic loads.
pub fn harmonic(f_hz: f64, dt_s: f64) -> impl Fn(usize, usize) -> f64 {
    move |_, n| (2.0 * PI * f_hz * n as f64 * dt_s).cos()
}

/// Observed convergence order from errors `e1` at step `h` and `e2` at step `h / ratio`.
pub fn order(e1: f64, e2: f64, ratio: f64) -> f64 {
    (e1 / e2).ln() / ratio.ln()
}
