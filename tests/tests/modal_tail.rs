//! The modal-tail table (format v2: full-rate head + recursive tail) against
//! the direct convolution with a *longer* memory than the table's: the
//! reference includes what the table's fitted memory cuts off, so the
//! measured error is the table's whole error (head, tail fit, tail beyond
//! the fitted memory, phase interpolation, receiver grid, f32).
//!
//! Every case checks (a) the paper's 1 % target and (b) that the table's
//! `estimated_error` bounds the measured relative RMS: harmonic in-phase
//! loads at 1067 Hz (pinned-pinned) and 120 Hz (near the track resonance),
//! and a seeded white random (broadband) load.
//!
//! CI size: N = 1 and 4 at V = 20 m/s, N = 2 at 80 m/s, 16 steps per period of 1067 Hz, 16 phases,
//! `--accuracy 1e-2` (memory and modes chosen by the build), steps = the
//! table's memory plus two bays of travel; the reference is the same
//! scenario at full rate (`--tail none`) with a 0.25 s memory (the direct
//! solver at that memory takes ~6 min here: measured once, kernel vs direct
//! 4.7e-3 / 8.6e-3 at 1067 Hz, 3.4e-4 / 4.0e-4 at 120 Hz, 3.8e-3 / 4.2e-3
//! white, estimate 1.42e-2), so CI isolates the tail: head, fit and what
//! the fitted memory cuts off. Full size (`#[ignore]`): N = 1, 2, 4 at
//! V = 20 and 80 m/s, 32 steps per period, phases chosen by the build (one test each),
//! against a direct convolution with a 0.3 s memory (exact phases at 80 m/s,
//! the source-grid solver at 20 m/s).

use railgreen_precompute::Track;
use railgreen_precompute::table::scenario::{Scenario, TailKind};
use railgreen_precompute::verify::along::{ALONG_SOURCES_PER_BAY, direct_convolution_along};
use railgreen_precompute::verify::convolution::{
    commensurate_dt, direct_convolution_many, direct_options,
};
use railgreen_tests::{build, harmonic, kernel, positions, rel_rms};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type LoadFn<'a> = &'a dyn Fn(usize, usize) -> f64;

/// What the modal table is compared with.
enum Reference {
    /// The direct convolution (exact phases, f64) with this memory, s.
    Direct(f64),
    /// The direct convolution from hat fields on a grid of
    /// [`ALONG_SOURCES_PER_BAY`] source positions per bay (f64, 4-point
    /// interpolation between them: 3.4e-5 from the exact phases, measured in
    /// `precompute::verify::along`) with this memory, s: 128 fields where
    /// the exact phases need d/(V·dt) = 1024 at 20 m/s.
    Along(f64),
    /// The same table at full rate (no tail, same phases) with this memory, s.
    FullRate(f64),
}

fn modal_vs_long_reference(
    n: usize,
    speed: f64,
    spp: f64,
    phases: Option<usize>,
    reference: Reference,
) {
    let t = Track::paper();
    let a = positions(n);
    let (dt, per_bay) = commensurate_dt(speed, 1.0 / (spp * 1067.0), 0.6);
    let mut s = Scenario::paper(speed);
    s.load_positions_m = a.clone();
    s.dt_s = Some(dt);
    s.samples_per_period = None;
    s.accuracy = 1e-2;
    s.phases = phases;
    s.tail = TailKind::Modal;
    let built = build(&t, &s);
    let r = &built.report;
    assert!(r.modes > 0, "the build must choose a modal tail: {r}");
    let est = r.estimated_error;
    let steps = r.lags + 2 * per_bay;
    let mut rng = ChaCha8Rng::seed_from_u64(42 + n as u64);
    let white: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..steps).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let (h1067, h120) = (harmonic(1067.0, dt), harmonic(120.0, dt));
    let white_load = |k: usize, j: usize| white[k][j];
    let loads: [(&str, LoadFn); 3] = [
        ("harmonic 1067 Hz", &h1067),
        ("harmonic 120 Hz", &h120),
        ("white random", &white_load),
    ];
    let fns: Vec<LoadFn> = loads.iter().map(|(_, f)| *f).collect();
    // Against the full-rate table only the tail differs: its share of the estimate bounds it.
    let bound = match reference {
        Reference::Direct(_) | Reference::Along(_) => est,
        Reference::FullRate(_) => r.memory_error + r.tail_fit_error + r.tail_beyond_memory,
    };
    let (label, reference_runs): (String, Vec<Vec<Vec<f64>>>) = match reference {
        Reference::Direct(memory_s) => {
            let runs = direct_convolution_many(
                &t,
                &a,
                speed,
                dt,
                memory_s,
                steps,
                &fns,
                &direct_options(),
            )
            .expect("direct convolution");
            let label = format!("direct ({memory_s} s, {:.1} s)", runs[0].elapsed_s);
            (label, runs.into_iter().map(|r| r.w_m).collect())
        }
        Reference::Along(memory_s) => {
            let travelled: Vec<f64> = (0..steps).map(|n| speed * dt * n as f64).collect();
            let runs = direct_convolution_along(
                &t,
                &a,
                &travelled,
                dt,
                memory_s,
                &fns,
                &direct_options(),
                ALONG_SOURCES_PER_BAY,
            )
            .expect("direct convolution on the source grid");
            let label = format!(
                "direct on {ALONG_SOURCES_PER_BAY} sources per bay ({memory_s} s, {:.1} s)",
                runs[0].elapsed_s
            );
            (label, runs.into_iter().map(|r| r.w_m).collect())
        }
        Reference::FullRate(memory_s) => {
            let mut full = s.clone();
            full.tail = TailKind::None;
            full.memory_s = Some(memory_s);
            full.phases = Some(r.phases);
            let long = build(&t, &full);
            let runs = fns
                .iter()
                .map(|f| kernel(long, steps, None, *f).0.w_m)
                .collect();
            (
                format!("full rate {memory_s} s ({} B)", long.report.bytes),
                runs,
            )
        }
    };
    eprintln!("N={n} V={speed}: {r}; reference {label}, {steps} steps");
    for ((name, load), reference_w) in loads.iter().zip(&reference_runs) {
        let (kr, _) = kernel(built, steps, None, *load);
        for k in 0..n {
            let e = rel_rms(&kr.w_m, reference_w, k, 0..steps);
            eprintln!(
                "N={n} V={speed} {name:17} load {k}: kernel vs {label}: {e:.3e} ({:.2} x estimated {est:.3e})",
                e / est
            );
            assert!(e <= 1e-2, "N={n} V={speed} {name} load {k}: {e} > 1 %");
            assert!(
                e <= bound,
                "N={n} V={speed} {name} load {k}: {e} > bound {bound}"
            );
        }
    }
}

#[test]
fn n1_v20_spp16_p16_accuracy_1e2_vs_250ms() {
    modal_vs_long_reference(1, 20.0, 16.0, Some(16), Reference::FullRate(0.25));
}

#[test]
fn n4_v20_spp16_p16_accuracy_1e2_vs_250ms() {
    modal_vs_long_reference(4, 20.0, 16.0, Some(16), Reference::FullRate(0.25));
}

#[test]
fn n2_v80_spp16_p16_accuracy_1e2_vs_250ms() {
    modal_vs_long_reference(2, 80.0, 16.0, Some(16), Reference::FullRate(0.25));
}

/// Full size (the paper's dt, phases chosen by the build) against a direct
/// convolution with a 0.3 s memory; one test per case so that one can be
/// run alone (`cargo test --release --workspace --test integration --
/// --ignored modal_tail::full_size_n2_v80`). The exact-phase solver needs
/// d/(V·dt) phases: 256 at 80 m/s (tens of minutes); at 20 m/s its 1024
/// took hours (one run stopped unfinished after 1 h 39 min), so the 20 m/s
/// cases use the source-grid solver (128 fields, minutes).
macro_rules! full_size {
    ($($name:ident: $n:expr, $v:expr, $reference:expr;)*) => {$(
        #[test]
        #[ignore = "full size against a direct convolution with a 0.3 s memory: minutes to tens of minutes"]
        fn $name() {
            modal_vs_long_reference($n, $v, 32.0, None, $reference);
        }
    )*};
}

full_size! {
    full_size_n1_v80: 1, 80.0, Reference::Direct(0.3);
    full_size_n2_v80: 2, 80.0, Reference::Direct(0.3);
    full_size_n4_v80: 4, 80.0, Reference::Direct(0.3);
    full_size_n1_v20: 1, 20.0, Reference::Along(0.3);
    full_size_n2_v20: 2, 20.0, Reference::Along(0.3);
    full_size_n4_v20: 4, 20.0, Reference::Along(0.3);
}

/// The tail's lightly damped modes (decay < 50 /s) are the pinned-pinned
/// waves and their spatial harmonics as the moving loads see them: between
/// the paper tables at 20 and 80 m/s (`--accuracy 1e-2`, the builds the
/// firmware and C-ABI tests share) each of them below 7 kHz has moved by
/// n·ΔV/(2d) for a whole n, 1 ≤ |n| ≤ 4, within 2 Hz, to a mode of its own
/// (one-to-one) at the same decay within 25 %. This is what a tail recursion whose poles follow the
/// odometry would rest on (BENCHMARKS §11); a fit that drifted from the
/// track's waves would fail it.
#[test]
fn light_tail_modes_move_by_doppler_harmonics_between_20_and_80_m_per_s() {
    use railgreen_precompute::table::describe::{TailMode, tail_modes};
    let light = |speed: f64, decay_below_per_s: f64| -> (Vec<TailMode>, f64) {
        let mut s = Scenario::paper(speed);
        s.accuracy = 1e-2;
        let built = build(&Track::paper(), &s);
        let table = built.bytes.table().expect("table reads back");
        let modes = tail_modes(&table)
            .into_iter()
            .filter(|m| m.decay_per_s < decay_below_per_s)
            .collect();
        (modes, table.header().sleeper_bay_m)
    };
    // a looser cut at 80 m/s: a partner just above 50 /s is still a match
    let ((slow, bay_m), (fast, _)) = (light(20.0, 50.0), light(80.0, 100.0));
    let harmonic_hz = (80.0 - 20.0) / (2.0 * bay_m);
    let mut taken = vec![false; fast.len()];
    let mut matched = 0;
    for m in slow.iter().filter(|m| m.frequency_hz < 7000.0) {
        let (miss_hz, n, decay, j) = fast
            .iter()
            .enumerate()
            .filter(|&(j, _)| !taken[j])
            .filter_map(|(j, o)| {
                let shift = o.frequency_hz - m.frequency_hz;
                let n = (shift / harmonic_hz).round();
                (1.0..=4.0).contains(&n.abs()).then_some((
                    (shift - n * harmonic_hz).abs(),
                    n,
                    o.decay_per_s,
                    j,
                ))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap_or_else(|| {
                panic!(
                    "{:.1} Hz at 20 m/s: no free 80 m/s mode 1 to 4 harmonic steps away",
                    m.frequency_hz
                )
            });
        taken[j] = true;
        eprintln!(
            "{:.1} Hz ({:.0}/s) at 20 m/s -> n = {n:+}, {miss_hz:.2} Hz off, decay {decay:.0}/s",
            m.frequency_hz, m.decay_per_s
        );
        assert!(
            miss_hz < 2.0 && (decay / m.decay_per_s - 1.0).abs() < 0.25,
            "{:.1} Hz ({:.0}/s) at 20 m/s: the nearest 80 m/s mode is {miss_hz:.1} Hz off \
             n·ΔV/(2d) (n = {n}) at {decay:.0}/s",
            m.frequency_hz,
            m.decay_per_s
        );
        matched += 1;
    }
    assert!(
        matched >= 8,
        "only {matched} lightly damped modes below 7 kHz at 20 m/s"
    );
}
