//! The estimated error stored in a table bounds the error the table's own
//! memory choices make, a given `--memory` included (its memory term is
//! not 0): property test over random scenarios.
//!
//! Each case builds a table with a random speed, one or two loads at random
//! (also negative) positions, a random given memory 5–40 ms and a random
//! tail kind (modal or none), and the same scenario at full rate with a
//! 0.15 s memory and the same phases as the reference. Both tables share dt,
//! phases and receiver grid, so their difference is what the short table's
//! memory (and tail) leaves out; the relative RMS of that difference over a
//! run with unit harmonic loads at 120 Hz, and with seeded white random
//! loads, must not exceed the short table's estimated error.
//!
//! The input the random runs once found below 5 ms is kept as its own test:
//! at a 2.6 ms memory and 90 m/s the truncation cuts ~40 % of the response,
//! and the estimate without its periodization term (the transforms' alias of
//! the response one period later, which such a short period lets in) was
//! below the measured white-load error (0.408 measured, 0.377 estimated);
//! with it, 0.344 measured against 0.656 estimated (2026-12-16). The cases
//! run in CI use a fixed seed.

use proptest::prelude::*;
use railgreen_precompute::Track;
use railgreen_precompute::table::scenario::{Scenario, TailKind};
use railgreen_tests::{build, harmonic, kernel, rel_rms};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One case: builds both tables, returns (measured, estimated) per load and load kind.
fn measured_and_estimated(
    speed: f64,
    loads: &[f64],
    memory_s: f64,
    tail: TailKind,
    seed: u64,
) -> Vec<(String, f64, f64)> {
    let t = Track::paper();
    let short = build(&t, &scenario(speed, loads, memory_s, tail));
    let long = build(&t, &scenario(speed, loads, 0.15, TailKind::None));
    let est = short.report.estimated_error;
    let dt = short.report.dt_s;
    let steps = long.report.lags + (0.6 / speed / dt) as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let white: Vec<Vec<f64>> = (0..loads.len())
        .map(|_| (0..steps).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let white_load = |k: usize, j: usize| white[k][j];
    let h120 = harmonic(120.0, dt);
    let mut out = Vec::new();
    for (name, load) in [
        ("120 Hz", &h120 as &dyn Fn(usize, usize) -> f64),
        ("white", &white_load),
    ] {
        let (a, _) = kernel(short, steps, None, load);
        let (b, _) = kernel(long, steps, None, load);
        for k in 0..loads.len() {
            let e = rel_rms(&a.w_m, &b.w_m, k, 0..steps);
            eprintln!(
                "V={speed:.1} loads={loads:.2?} T={memory_s:.4} {tail:?} {name} load {k}: {e:.3e} vs estimate {est:.3e} (memory term {:.3e})",
                short.report.memory_error
            );
            out.push((format!("{name} load {k}: {}", short.report), e, est));
        }
    }
    out
}

/// The input that once failed the property test over 2–40 ms (see the module doc).
#[test]
fn estimate_bounds_the_error_at_a_2_6_ms_memory_and_90_m_per_s() {
    for (what, e, est) in measured_and_estimated(
        89.93,
        &[1.1388],
        0.002635,
        TailKind::None,
        16896370964240170582,
    ) {
        assert!(e <= est, "{what}: measured {e} > estimated {est}");
    }
}

fn scenario(speed: f64, loads: &[f64], memory_s: f64, tail: TailKind) -> Scenario {
    let mut s = Scenario::paper(speed);
    s.load_positions_m = loads.to_vec();
    s.samples_per_period = Some(16.0);
    s.phases = Some(8);
    s.points_per_bay = 32;
    s.memory_s = Some(memory_s);
    s.tail = tail;
    s
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 6,
        max_shrink_iters: 0,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261216),
        ..ProptestConfig::default()
    })]
    #[test]
    fn estimate_bounds_the_error_against_a_long_memory(
        speed in 10.0f64..90.0,
        a0 in -2.0f64..2.0,
        gap in prop::option::of(0.5f64..3.0),
        memory_s in 0.005f64..0.04,
        modal in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let loads: Vec<f64> = std::iter::once(a0).chain(gap.map(|g| a0 + g)).collect();
        let tail = if modal { TailKind::Modal } else { TailKind::None };
        for (what, e, est) in measured_and_estimated(speed, &loads, memory_s, tail, seed) {
            prop_assert!(e <= est, "{what}: measured {e} > estimated {est}");
        }
    }
}
