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
/// odometry would rest on; a fit that drifted from the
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

/// Which tail poles follow the speed by the Doppler law? The poles of the
/// 50 m/s paper table (`--accuracy 1e-2`) whose harmonic n (|n| ≤ 8) pairs
/// them with a pole of both the 40 and the 60 m/s tables' own fits (within
/// 1 Hz, decay within 25 %), and the unpaired ones within 15 Hz of a paired
/// one (its broader companion at the same line), moved to V by
/// z(V) = z(50)·exp(iπ n (V − 50) dt / d), together with the other modes of
/// V's own fit, carry the tail of every table of 10…90 m/s within the
/// build's tail target (coefficients by least squares at each speed); the
/// other modes, the quasi-static basin's among them, do not follow the law:
/// moving all 50 m/s poles, or none, misses the target (reported).
/// `--ignored` (nine paper builds' matrices, two minutes).
#[test]
#[ignore = "the stored matrices of nine paper tables: minutes"]
fn doppler_modes_of_one_speed_carry_the_light_tail_of_10_to_90_m_per_s() {
    use railgreen_precompute::table::describe::TailMode;
    use railgreen_precompute::table::tail::fit_tail_on_poles;
    let speeds: Vec<f64> = (1..=9).map(|k| 10.0 * f64::from(k)).collect();
    let fits: Vec<_> = speeds.iter().map(|&v| paper_tail(v, None)).collect();
    let r = 4; // 50 m/s
    let (dt_s, bay_m) = (fits[r].0.matrices.dt_s, fits[r].0.matrices.bay_m);
    let modes = |poles: &[[f32; 2]]| -> Vec<TailMode> {
        poles.iter().map(|&p| TailMode::of_pole(p, dt_s)).collect()
    };
    let reference = &fits[r].1.modes.poles;
    let reference_modes = modes(reference);
    let harmonics = doppler_harmonics(
        &reference_modes,
        &modes(&fits[r - 1].1.modes.poles),
        &modes(&fits[r + 1].1.modes.poles),
        bay_m,
    );
    for (m, n) in reference_modes.iter().zip(&harmonics) {
        eprintln!(
            "50 m/s mode {:8.1} Hz {:7.0}/s: harmonic {n:?}",
            m.frequency_hz, m.decay_per_s
        );
    }
    // every reference pole moved to `v` (unpaired ones by n = 0), and the paired ones alone
    let moved = |v: f64| -> Vec<([f32; 2], bool)> {
        reference
            .iter()
            .zip(&harmonics)
            .map(|(&p, n)| {
                let moved = doppler_moved(p, n.unwrap_or(0), v - 50.0, dt_s, bay_m);
                (moved, n.is_some())
            })
            .collect()
    };
    let mut worst_mixed: f64 = 0.0;
    for ((m, own), &v) in fits.iter().zip(&speeds) {
        let fit = |poles| {
            fit_tail_on_poles(&m.matrices, m.tail_options.head_lags, poles, m.reference_hz)
                .expect("fit on given poles")
        };
        let moved_v = moved(v);
        let all_moved: Vec<[f32; 2]> = moved_v.iter().map(|&(p, _)| p).collect();
        let doppler: Vec<[f32; 2]> = moved_v
            .iter()
            .filter_map(|&(p, doppler)| doppler.then_some(p))
            .collect();
        let doppler_modes = modes(&doppler);
        let mut mixed = doppler.clone();
        mixed.extend(own.modes.poles.iter().filter(|&&p| {
            let o = TailMode::of_pole(p, dt_s);
            doppler_modes
                .iter()
                .all(|d| (d.frequency_hz - o.frequency_hz).abs() > 2.0)
        }));
        let counts = (doppler.len(), mixed.len() - doppler.len());
        let (unmoved, all_moved, mixed) = (fit(reference.clone()), fit(all_moved), fit(mixed));
        eprintln!(
            "{v:4.0} m/s, broadband fit / harmonic error, target {:.1e}: own ({} modes) {:.2e} / \
             {:.2e}; 50 m/s poles unmoved {:.2e} / {:.2e}, all moved {:.2e} / {:.2e}; \
             {} Doppler-moved + {} own {:.2e} / {:.2e}",
            m.tail_target,
            own.modes.poles.len(),
            own.fit_error,
            own.harmonic_error,
            unmoved.fit_error,
            unmoved.harmonic_error,
            all_moved.fit_error,
            all_moved.harmonic_error,
            counts.0,
            counts.1,
            mixed.fit_error,
            mixed.harmonic_error,
        );
        worst_mixed = worst_mixed.max(mixed.fit_error / m.tail_target);
    }
    assert!(
        worst_mixed <= 1.0,
        "Doppler-moved + own modes: worst fit {worst_mixed:.2} of the target"
    );
}

/// Can one recursion follow the tail across a speed set? The 61 poles of
/// the 50 m/s paper table (`--accuracy 1e-2`, 32 phases at every speed)
/// continued in 5 m/s steps to 10 and 90 m/s — the Doppler modes of
/// [`doppler_modes_of_one_speed_carry_the_light_tail_of_10_to_90_m_per_s`]
/// moved by their law, the others refined from the previous speed's
/// (`refine_poles`, 30 iterations) — so that mode m is the same line at
/// every speed: each speed's tail on them is within twice the build's tail
/// target broadband (1.48× at worst, 30 m/s; within it at 15 of the 17
/// speeds) and within it at 1067 Hz. Midway between 10 m/s nodes it reports
/// the chord of the nodes' poles with least-squares coefficients, and with
/// the nodes' coefficients blended (ill-conditioned).
/// `--ignored` (17 paper builds' matrices and the continuation, 9 minutes).
#[test]
#[ignore = "the stored matrices of 17 paper tables and a pole continuation: minutes"]
fn continued_poles_follow_the_tail_from_10_to_90_m_per_s() {
    use railgreen_precompute::table::describe::TailMode;
    use railgreen_precompute::table::tail::{fit_tail_on_poles, refine_poles};
    let speeds: Vec<f64> = (2..=18).map(|k| 5.0 * f64::from(k)).collect();
    let (stored, own): (Vec<_>, Vec<_>) = speeds.iter().map(|&v| paper_tail(v, Some(32))).unzip();
    let at = |v: f64| {
        speeds
            .iter()
            .position(|&s| s == v)
            .expect("a speed of the set")
    };
    let r = at(50.0);
    let (dt_s, bay_m) = (stored[r].matrices.dt_s, stored[r].matrices.bay_m);
    let modes = |poles: &[[f32; 2]]| -> Vec<TailMode> {
        poles.iter().map(|&p| TailMode::of_pole(p, dt_s)).collect()
    };
    let harmonics = doppler_harmonics(
        &modes(&own[r].modes.poles),
        &modes(&own[at(40.0)].modes.poles),
        &modes(&own[at(60.0)].modes.poles),
        bay_m,
    );
    let reference = own[r].modes.poles.clone();
    let free: Vec<bool> = harmonics.iter().map(Option::is_none).collect();
    let law = |v: f64, start: &[[f32; 2]]| -> Vec<[f32; 2]> {
        reference
            .iter()
            .zip(&harmonics)
            .zip(start)
            .map(|((&p, n), &s)| match n {
                Some(n) => doppler_moved(p, *n, v - 50.0, dt_s, bay_m),
                None => s,
            })
            .collect()
    };
    let head = stored[r].tail_options.head_lags;
    let mut continued: Vec<Option<Vec<[f32; 2]>>> = vec![None; speeds.len()];
    continued[r] =
        Some(refine_poles(&stored[r].matrices, head, &reference, &free, 30).expect("refined"));
    let order: Vec<(usize, usize)> = (r + 1..speeds.len())
        .map(|k| (k, k - 1))
        .chain((0..r).rev().map(|k| (k, k + 1)))
        .chain([(r, r)])
        .collect();
    let mut worst: f64 = 0.0;
    for (k, from) in order {
        let m = &stored[k];
        let start = if k == from {
            continued[k].clone().expect("refined")
        } else {
            let s = law(speeds[k], continued[from].as_ref().expect("continued"));
            refine_poles(&m.matrices, head, &s, &free, 30).expect("refined")
        };
        let fit = fit_tail_on_poles(&m.matrices, head, start.clone(), m.reference_hz).expect("fit");
        eprintln!(
            "{:4.0} m/s: {} continued poles {:.2e} / {:.2e}; own {} modes {:.2e} / {:.2e} (target {:.1e})",
            speeds[k],
            start.len(),
            fit.fit_error,
            fit.harmonic_error,
            own[k].modes.poles.len(),
            own[k].fit_error,
            own[k].harmonic_error,
            m.tail_target
        );
        worst = worst.max(fit.fit_error / m.tail_target);
        assert!(
            fit.fit_error <= 2.0 * m.tail_target && fit.harmonic_error <= m.tail_target,
            "{} m/s: continued tail {:.2e} / {:.2e}",
            speeds[k],
            fit.fit_error,
            fit.harmonic_error
        );
        continued[k] = Some(start);
    }
    eprintln!("worst continued fit / target: {worst:.2}");
    // midway between 10 m/s nodes: the chord of the nodes' poles, with least
    // squares coefficients, and with the nodes' coefficients blended
    let continued: Vec<Vec<[f32; 2]>> = continued
        .into_iter()
        .map(|c| c.expect("every speed"))
        .collect();
    for k in (1..speeds.len() - 1).step_by(2) {
        let (m, lo, hi) = (&stored[k], &stored[k - 1], &stored[k + 1]);
        let node = |n: &railgreen_precompute::table::build::StoredMatrices, poles: &[[f32; 2]]| {
            fit_tail_on_poles(&n.matrices, head, poles.to_vec(), n.reference_hz).expect("fit")
        };
        let (fit_lo, fit_hi) = (node(lo, &continued[k - 1]), node(hi, &continued[k + 1]));
        let chord: Vec<[f32; 2]> = continued[k - 1]
            .iter()
            .zip(&continued[k + 1])
            .map(|(a, b)| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])])
            .collect();
        let ls = node(m, &chord);
        let blended = railgreen_precompute::table::writer::TailModes {
            poles: chord,
            coefficients: fit_lo
                .modes
                .coefficients
                .iter()
                .zip(&fit_hi.modes.coefficients)
                .map(|(a, b)| 0.5 * (a + b))
                .collect(),
        };
        let blend = railgreen_precompute::table::tail::tail_errors(
            &m.matrices,
            head,
            blended,
            m.reference_hz,
        )
        .expect("errors");
        eprintln!(
            "{:4.0} m/s midway: chord poles, least squares {:.2e} / {:.2e}; chord poles, blended \
             coefficients {:.2e} / {:.2e}",
            speeds[k], ls.fit_error, ls.harmonic_error, blend.fit_error, blend.harmonic_error
        );
    }
}

/// The Doppler harmonic n of each of `reference`'s modes (a table at V):
/// the n (1 ≤ |n| ≤ 8) that pairs it, at n·(±10 m/s)/(2d), with a mode of
/// both `below` (V − 10 m/s) and `above` (V + 10 m/s) within 1 Hz and at a
/// decay within 25 %; an unpaired mode within 15 Hz of a paired one (its
/// broader companion at the same line) takes that one's n; `None` for the rest.
fn doppler_harmonics(
    reference: &[railgreen_precompute::table::describe::TailMode],
    below: &[railgreen_precompute::table::describe::TailMode],
    above: &[railgreen_precompute::table::describe::TailMode],
    bay_m: f64,
) -> Vec<Option<i32>> {
    use railgreen_precompute::table::describe::TailMode;
    let pair = |other: &[TailMode], dv: f64| -> Vec<Option<i32>> {
        reference
            .iter()
            .map(|m| {
                (-8..=8)
                    .filter_map(|n: i32| {
                        let f = (m.frequency_hz + f64::from(n) * dv / (2.0 * bay_m)).abs();
                        other
                            .iter()
                            .filter(|o| (o.decay_per_s / m.decay_per_s - 1.0).abs() < 0.25)
                            .map(|o| ((o.frequency_hz - f).abs(), n))
                            .min_by(|a, b| a.0.total_cmp(&b.0))
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .filter(|&(miss_hz, n)| miss_hz < 1.0 && n != 0)
                    .map(|(_, n)| n)
            })
            .collect()
    };
    let paired: Vec<Option<i32>> = pair(below, -10.0)
        .into_iter()
        .zip(pair(above, 10.0))
        .map(|(a, b)| a.filter(|_| a == b))
        .collect();
    reference
        .iter()
        .zip(&paired)
        .map(|(m, n)| {
            n.or_else(|| {
                reference
                    .iter()
                    .zip(&paired)
                    .filter_map(|(o, n)| Some(((o.frequency_hz - m.frequency_hz).abs(), (*n)?)))
                    .filter(|&(df, _)| df < 15.0)
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(_, n)| n)
            })
        })
        .collect()
}

/// The stored matrices of the paper table at `v` m/s (`--accuracy 1e-2`,
/// `phases` if given) and its own tail fit.
fn paper_tail(
    v: f64,
    phases: Option<usize>,
) -> (
    railgreen_precompute::table::build::StoredMatrices,
    railgreen_precompute::table::tail::TailFit,
) {
    let mut s = Scenario::paper(v);
    s.accuracy = 1e-2;
    s.phases = phases;
    let m = railgreen_precompute::table::build::stored_matrices(&Track::paper(), &s, &|_, _, _| {})
        .expect("stored matrices");
    let own = railgreen_precompute::table::tail::fit_tail(
        &m.matrices,
        &m.tail_options,
        m.tail_target,
        m.reference_hz,
    )
    .expect("own fit");
    (m, own)
}

/// `pole` of a table at V moved to V + `dv_m_per_s` by the Doppler law of
/// harmonic `n`: z·exp(iπ n dv dt / d).
fn doppler_moved(pole: [f32; 2], n: i32, dv_m_per_s: f64, dt_s: f64, bay_m: f64) -> [f32; 2] {
    let turn = std::f64::consts::PI * f64::from(n) * dv_m_per_s * dt_s / bay_m;
    let z = num_complex::Complex64::new(f64::from(pole[0]), f64::from(pole[1]))
        * num_complex::Complex64::from_polar(1.0, turn);
    [z.re as f32, z.im as f32]
}

/// Coefficients that blend: the 50 and 60 m/s paper tables' tails on poles
/// continued from 50 to 60 m/s (as in
/// [`continued_poles_follow_the_tail_from_10_to_90_m_per_s`]), their
/// coefficients fitted jointly with the 55 m/s table's tail on the chord of
/// the poles (`fit_tails_jointly`); the blend of poles and coefficients
/// assessed at 52.5, 55 and 57.5 m/s against each speed's own rows, beside
/// the nodes' own least-squares coefficients blended. `--ignored` (minutes).
#[test]
#[ignore = "the stored matrices of six paper tables and a pole continuation: minutes"]
fn jointly_fitted_tails_blend_between_nodes() {
    use railgreen_precompute::table::describe::TailMode;
    use railgreen_precompute::table::tail::{
        BetweenNodes, chord_poles, fit_tail_on_poles, fit_tails_jointly, refine_poles, tail_errors,
    };
    use railgreen_precompute::table::writer::TailModes;
    let speeds = [40.0, 50.0, 52.5, 55.0, 57.5, 60.0];
    let (stored, own): (Vec<_>, Vec<_>) = speeds.iter().map(|&v| paper_tail(v, Some(32))).unzip();
    let (dt_s, bay_m) = (stored[1].matrices.dt_s, stored[1].matrices.bay_m);
    let head = stored[1].tail_options.head_lags;
    let modes = |poles: &[[f32; 2]]| -> Vec<TailMode> {
        poles.iter().map(|&p| TailMode::of_pole(p, dt_s)).collect()
    };
    let harmonics = doppler_harmonics(
        &modes(&own[1].modes.poles),
        &modes(&own[0].modes.poles),
        &modes(&own[5].modes.poles),
        bay_m,
    );
    let free: Vec<bool> = harmonics.iter().map(Option::is_none).collect();
    let law = |dv: f64, start: &[[f32; 2]]| -> Vec<[f32; 2]> {
        start
            .iter()
            .zip(&harmonics)
            .map(|(&p, n)| match n {
                Some(n) => doppler_moved(p, *n, dv, dt_s, bay_m),
                None => p,
            })
            .collect()
    };
    let refine = |k: usize, start: &[[f32; 2]]| {
        refine_poles(&stored[k].matrices, head, start, &free, 30).expect("refined")
    };
    let c50 = refine(1, &own[1].modes.poles);
    let c55 = refine(3, &law(5.0, &c50));
    let c60 = refine(5, &law(5.0, &c55));
    let ls = |k: usize, poles: &[[f32; 2]]| {
        fit_tail_on_poles(
            &stored[k].matrices,
            head,
            poles.to_vec(),
            stored[k].reference_hz,
        )
        .expect("fit")
        .modes
    };
    let mut worst: f64 = 0.0;
    // (node below, node above, the table between fitted jointly): 10 and 5 m/s apart
    for (lo, hi, mid, c_lo, c_hi) in [(1, 5, 3, &c50, &c60), (1, 3, 2, &c50, &c55)] {
        let (ls_lo, ls_hi) = (ls(lo, c_lo), ls(hi, c_hi));
        let joint = fit_tails_jointly(
            &[
                (&stored[lo].matrices, c_lo.clone()),
                (&stored[hi].matrices, c_hi.clone()),
            ],
            &[BetweenNodes {
                matrices: &stored[mid].matrices,
                left: 0,
                weight: 0.5,
            }],
            head,
        )
        .expect("joint fit");
        let blend = |a: &TailModes, b: &TailModes, g: f64| TailModes {
            poles: chord_poles(c_lo, c_hi, g),
            coefficients: a
                .coefficients
                .iter()
                .zip(&b.coefficients)
                .map(|(a, b)| (1.0 - g) * a + g * b)
                .collect(),
        };
        for k in lo..=hi {
            let g = (speeds[k] - speeds[lo]) / (speeds[hi] - speeds[lo]);
            let assess = |t: TailModes| {
                tail_errors(&stored[k].matrices, head, t, stored[k].reference_hz).expect("errors")
            };
            let (j, l) = (
                assess(blend(&joint[0], &joint[1], g)),
                assess(blend(&ls_lo, &ls_hi, g)),
            );
            eprintln!(
                "nodes {} / {} m/s, {:4.1} m/s (g = {g:.2}): joint coefficients blended {:.2e} / \
                 {:.2e}; least squares blended {:.2e} / {:.2e}; own fit ({} modes) {:.2e} / {:.2e} \
                 (target {:.1e})",
                speeds[lo],
                speeds[hi],
                speeds[k],
                j.fit_error,
                j.harmonic_error,
                l.fit_error,
                l.harmonic_error,
                own[k].modes.poles.len(),
                own[k].fit_error,
                own[k].harmonic_error,
                stored[k].tail_target
            );
            worst = worst.max(j.fit_error / stored[k].tail_target);
        }
    }
    eprintln!("worst jointly fitted blend / target: {worst:.2}");
    assert!(worst.is_finite());
}
