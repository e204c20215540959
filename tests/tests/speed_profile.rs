//! Speed-scheduled kernel on a table set against the FE model and the direct convolution along the same speed profile V(t).
//!
//! The FE model and the direct convolution
//! ([`direct_convolution_along`]: f64, hat fields of the standing track on
//! a fine grid of source positions, a memory longer than the tables') move
//! the loads by the profile's exact travelled distance; the kernel gets the
//! same distance per tick (odometry) and takes its output from the set's
//! tables around the current speed (interpolated, nearest, and the full
//! linear reference blend). The
//! difference measures the quasi-static use of nearby speeds' tables plus
//! the tables' own errors (and the FE's mesh error against FE), which the
//! constant-speed comparison at the first speed shows alone.

use railgreen_core::{SpeedBlend, Storage, TableSet};
use railgreen_precompute::Track;
use railgreen_precompute::run::simulate::AlignedBytes;
use railgreen_precompute::run::speed::{SpeedOptions, SpeedProfile, run_speed_kernel};
use railgreen_precompute::table::scenario::Scenario;
use railgreen_precompute::table::set::encode_table_set;
use railgreen_precompute::verify::along::direct_convolution_along;
use railgreen_precompute::verify::convolution::direct_options;
use railgreen_precompute::verify::fe::{FeConfig, FeModel};
use railgreen_tests::{build, positions};
use std::f64::consts::PI;
use std::time::Instant;

/// A set of the paper track, N = 2 loads, at `speeds`, time step 1/(spp·1067 Hz),
/// accuracy 1e-2 at `f_hz`, modal tails. At 1067 Hz its tables are those of
/// `precompute --accuracy 1e-2 --samples-per-period SPP` (shared with the
/// other tests that build them).
fn set_of(speeds: &[f64], f_hz: f64, spp: f64) -> AlignedBytes {
    set_stored(speeds, f_hz, spp, Storage::F32)
}

/// [`set_of`] with the head weights stored as `storage`.
fn set_stored(speeds: &[f64], f_hz: f64, spp: f64, storage: Storage) -> AlignedBytes {
    let t0 = Instant::now();
    let tables: Vec<Vec<u8>> = speeds
        .iter()
        .map(|&v| {
            let mut s = Scenario::paper(v);
            s.load_positions_m = positions(2);
            // At the paper's own reference frequency the step is its
            // samples per period (the scenario other tests build); at
            // another one the same dt is given directly.
            if s.frequency_hz != Some(f_hz) {
                s.frequency_hz = Some(f_hz);
                s.samples_per_period = None;
                s.dt_s = Some(1.0 / (spp * 1067.0));
            } else {
                s.samples_per_period = Some(spp);
            }
            s.accuracy = 1e-2;
            s.storage = storage;
            build(&Track::paper(), &s).bytes.bytes().to_vec()
        })
        .collect();
    let set = encode_table_set(&tables).expect("set");
    eprintln!(
        "set of {speeds:?} m/s: {} bytes in {:.1} s",
        set.len(),
        t0.elapsed().as_secs_f64()
    );
    AlignedBytes::new(&set)
}

/// Unit harmonic loads at `f_hz` on both loads (in phase), per step of `dt_s`.
fn harmonic(f_hz: f64, dt_s: f64) -> impl Fn(usize, usize) -> f64 {
    move |_, n| (2.0 * PI * f_hz * n as f64 * dt_s).cos()
}

/// Seeded random loads, independent per load: 40 lines of random frequency
/// in 50..1200 Hz and random phase (a broadband load within the band the
/// table's accuracy and the FE mesh resolve; white noise up to the Nyquist
/// frequency would measure the FE's mesh error instead).
fn random_band(dt_s: f64, seed: u64) -> impl Fn(usize, usize) -> f64 {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let lines: Vec<Vec<(f64, f64)>> = (0..2)
        .map(|_| {
            (0..40)
                .map(|_| {
                    (
                        rng.random_range(50.0..1200.0),
                        rng.random_range(0.0..2.0 * PI),
                    )
                })
                .collect()
        })
        .collect();
    move |k, n| {
        let t = n as f64 * dt_s;
        lines[k]
            .iter()
            .map(|(f, p)| (2.0 * PI * f * t + p).cos())
            .sum::<f64>()
            / 40.0
    }
}

/// Every output of the speed-scheduled kernel, as the comparisons run them:
/// the two a user chooses from and the tests' reference.
const BLENDS: [SpeedBlend; 3] = [
    SpeedBlend::Interpolated,
    SpeedBlend::Nearest,
    SpeedBlend::Reference,
];

/// Relative RMS error of the kernel (blend) against FE (`epb` elements per
/// bay, `r` substeps per kernel step) along `profile`, over `[t0, t1]` s,
/// for the loads `load(k, n)` (N at step n, linear between the steps). Per load.
fn against_fe(
    set: &AlignedBytes,
    profile: &SpeedProfile,
    load: &dyn Fn(usize, usize) -> f64,
    epb: usize,
    r: usize,
    window: (f64, f64),
) -> Vec<(SpeedBlend, Vec<f64>)> {
    against_fe_warming(set, profile, load, (epb, r), window, None)
}

/// [`against_fe`] (elements per bay and substeps in `fe`) with entering
/// tails used after `tail_warmup` of their memory.
fn against_fe_warming(
    set: &AlignedBytes,
    profile: &SpeedProfile,
    load: &dyn Fn(usize, usize) -> f64,
    (epb, r): (usize, usize),
    (t0, t1): (f64, f64),
    tail_warmup: Option<f32>,
) -> Vec<(SpeedBlend, Vec<f64>)> {
    let set = TableSet::from_bytes(set.bytes()).expect("set reads back");
    let dt = set.dt_s();
    let steps = (t1 / dt).ceil() as usize;
    let n0 = (t0 / dt).ceil() as usize;
    let a = positions(2);
    let run_m = 1.8 + profile.distance_m(t1) + 0.6;
    let cfg = FeConfig::new(FeConfig::bays_for_run(run_m, 0.6), epb, dt / r as f64);
    let t_fe = Instant::now();
    let model = FeModel::new(&Track::paper(), &cfg).expect("FE model");
    let x0 = model.measuring_zone_m().0;
    let xs: Vec<f64> = a.iter().map(|ai| x0 + ai).collect();
    let fe = model
        .run_moving_loads_along(
            &|t| profile.distance_m(t),
            &xs,
            |k, time| {
                let u = time / dt;
                let n = u.floor().max(0.0);
                let frac = u - n;
                (1.0 - frac) * load(k, n as usize) + frac * load(k, (n as usize + 1).min(steps))
            },
            steps * r,
        )
        .expect("FE run");
    eprintln!(
        "FE {epb} el/bay, dt/{r}: {:.1} s",
        t_fe.elapsed().as_secs_f64()
    );
    let fe_at_steps: Vec<Vec<f64>> = fe.w_m.iter().step_by(r).take(steps).cloned().collect();
    every_blend_against(&set, profile, load, steps, (&fe_at_steps, n0), tail_warmup)
}

/// Every blend's kernel run on `set` along `profile` for `steps` steps of
/// load `load`, its error per load against `reference` from step `n0` on.
fn every_blend_against(
    set: &TableSet<'_>,
    profile: &SpeedProfile,
    load: &dyn Fn(usize, usize) -> f64,
    steps: usize,
    (reference, n0): (&[Vec<f64>], usize),
    tail_warmup: Option<f32>,
) -> Vec<(SpeedBlend, Vec<f64>)> {
    BLENDS
        .into_iter()
        .map(|blend| {
            let options = SpeedOptions {
                tail_warmup,
                ..SpeedOptions::new(blend)
            };
            let run = run_speed_kernel(set, &options, profile, steps, load).expect("kernel run");
            (blend, rel_rms_window(&run.run.w_m, reference, n0))
        })
        .collect()
}

/// Relative RMS per load over `[t0, t1]` s of `w[n][k]` against `reference[n][k]`.
fn rel_rms_window(w: &[Vec<f64>], reference: &[Vec<f64>], n0: usize) -> Vec<f64> {
    (0..2)
        .map(|k| {
            let (mut num, mut den) = (0.0, 0.0);
            for (wk, rk) in w.iter().zip(reference).skip(n0) {
                num += (wk[k] - rk[k]).powi(2);
                den += rk[k] * rk[k];
            }
            (num / den).sqrt()
        })
        .collect()
}

/// The direct convolution along `profile` (memory `memory_s`, `sources_per_bay` grid
/// sources) for every load history, over `steps` steps of the set's dt.
fn direct_along(
    set: &TableSet<'_>,
    profile: &SpeedProfile,
    loads: &[&dyn Fn(usize, usize) -> f64],
    memory_s: f64,
    sources_per_bay: usize,
    steps: usize,
) -> Vec<Vec<Vec<f64>>> {
    let dt = set.dt_s();
    let s: Vec<f64> = (0..steps)
        .map(|n| profile.distance_m(n as f64 * dt))
        .collect();
    let runs = direct_convolution_along(
        &Track::paper(),
        &positions(2),
        &s,
        dt,
        memory_s,
        loads,
        &direct_options(),
        sources_per_bay,
    )
    .expect("direct convolution along the profile");
    eprintln!(
        "direct along the profile: {memory_s} s memory, {sources_per_bay} sources per bay, {:.1} s",
        runs[0].elapsed_s
    );
    runs.into_iter().map(|r| r.w_m).collect()
}

/// The kernel (every blend) against the direct convolution along `profile` over
/// `[t0, t1]` s, for every load history: `[history][blend] -> (blend, error per load)`.
fn against_direct(
    set: &AlignedBytes,
    profile: &SpeedProfile,
    loads: &[&dyn Fn(usize, usize) -> f64],
    memory_s: f64,
    sources_per_bay: usize,
    window: (f64, f64),
) -> Vec<Vec<(SpeedBlend, Vec<f64>)>> {
    let direct = (memory_s, sources_per_bay);
    against_direct_warming(set, profile, loads, direct, window, None)
}

/// [`against_direct`] (reference memory and sources per bay in `direct`)
/// with entering tails used after `tail_warmup` of their memory.
fn against_direct_warming(
    set: &AlignedBytes,
    profile: &SpeedProfile,
    loads: &[&dyn Fn(usize, usize) -> f64],
    (memory_s, sources_per_bay): (f64, usize),
    (t0, t1): (f64, f64),
    tail_warmup: Option<f32>,
) -> Vec<Vec<(SpeedBlend, Vec<f64>)>> {
    let table_set = TableSet::from_bytes(set.bytes()).expect("set reads back");
    let dt = table_set.dt_s();
    let steps = (t1 / dt).ceil() as usize;
    let n0 = (t0 / dt).ceil() as usize;
    let direct = direct_along(&table_set, profile, loads, memory_s, sources_per_bay, steps);
    loads
        .iter()
        .zip(&direct)
        .map(|(load, reference)| {
            every_blend_against(
                &table_set,
                profile,
                *load,
                steps,
                (reference, n0),
                tail_warmup,
            )
        })
        .collect()
}

fn report(tag: &str, errors: &[(SpeedBlend, Vec<f64>)]) {
    for (blend, e) in errors {
        eprintln!(
            "{tag}: {blend:?} rel RMS {:?}",
            e.iter().map(|x| format!("{x:.3e}")).collect::<Vec<_>>()
        );
    }
}

/// 500 Hz (clear of the pinned-pinned band, where 10 elements per bay and
/// dt/2 already agree with the kernel to 0.5 %): a steep acceleration
/// 20 → 30 m/s in 0.5 s over a set of 20, 25, 30 m/s, against the same
/// comparison at a constant 20 m/s.
#[test]
fn ramp_20_to_30_in_half_a_second_500hz_n2_against_fe() {
    let set = set_of(&[20.0, 25.0, 30.0], 500.0, 16.0);
    let dt = 1.0 / (16.0 * 1067.0);
    let window = (0.15, 0.6);
    let constant = against_fe(
        &set,
        &SpeedProfile::Points(vec![(0.0, 20.0)]),
        &harmonic(500.0, dt),
        10,
        2,
        window,
    );
    report("constant 20 m/s vs FE", &constant);
    let ramp = SpeedProfile::Ramp {
        from: 20.0,
        to: 30.0,
        accel: 20.0,
    };
    let ramped = against_fe(&set, &ramp, &harmonic(500.0, dt), 10, 2, window);
    report("ramp 20 -> 30 m/s at 20 m/s^2 vs FE", &ramped);
    for ((_, base), (blend, e)) in constant.iter().zip(&ramped) {
        for k in 0..2 {
            assert!(base[k] < 5e-3, "constant speed: {base:?}");
            // 1 % along the ramp
            assert!(e[k] < 1e-2, "{blend:?}: {e:?}");
        }
    }
    // seeded random broadband loads, at constant speed and on the same ramp
    let random = random_band(dt, 7);
    let base = against_fe(
        &set,
        &SpeedProfile::Points(vec![(0.0, 20.0)]),
        &random,
        10,
        2,
        window,
    );
    report("constant 20 m/s, random loads 50..1200 Hz vs FE", &base);
    let ramped_random = against_fe(&set, &ramp, &random, 10, 2, window);
    report(
        "ramp 20 -> 30 m/s, random loads 50..1200 Hz vs FE",
        &ramped_random,
    );
    // At constant speed this comparison already differs by 1.4-1.5 % (the
    // band reaches the pinned-pinned frequency, where 10 elements per bay
    // are coarse and the table's accuracy was set at 500 Hz): not the speed
    // schedule's error. What the ramp adds must stay below 0.3 %.
    for ((_, b), (blend, e)) in base.iter().zip(&ramped_random) {
        for k in 0..2 {
            assert!(
                e[k] < b[k] + 3e-3,
                "{blend:?}: {e:?} vs constant speed {b:?}"
            );
        }
    }
}

/// The paper's frequency, 1067 Hz (pinned-pinned), against the direct
/// convolution along the steep acceleration 20 -> 30 m/s in 0.5 s (set of
/// 20, 25, 30 m/s, 16 steps per period; reference memory 0.25 s, 32 grid
/// sources per bay), harmonic and seeded random loads (50..1200 Hz). The
/// direct convolution has no mesh error, so unlike the FE comparisons this
/// one reaches the random loads (with 64 sources per bay the errors move by
/// less than 1.5e-4: the grid's share is small). At a constant 20 m/s the
/// same comparison is within 2.3e-3, so the ramp adds the quasi-static use
/// of the nearby speeds' tables. The interpolated and reference blends meet
/// 1 %; nearest misses it by about 2 % of itself on the trailing load and
/// is held to 1.2 %.
#[test]
fn steep_ramp_20_to_30_1067hz_n2_against_direct() {
    steep_ramp_against_direct(20.0, 30.0);
}

/// The set of 20, 25, 30 m/s at 16 steps per period of 1067 Hz, built once
/// for the tests that share it.
fn set_20_to_30() -> &'static AlignedBytes {
    static SET: std::sync::OnceLock<AlignedBytes> = std::sync::OnceLock::new();
    SET.get_or_init(|| set_of(&[20.0, 25.0, 30.0], 1067.0, 16.0))
}

/// The kernel on [`set_20_to_30`] from `from` to `to` m/s in 0.5 s against
/// the direct convolution (reference memory 0.25 s, 32 grid sources per
/// bay), harmonic 1067 Hz and seeded random 50–1200 Hz loads; the
/// interpolated and reference blends held to 1 %, nearest to 1.2 %.
fn steep_ramp_against_direct(from: f64, to: f64) {
    let set = set_20_to_30();
    let dt = 1.0 / (16.0 * 1067.0);
    let (h, random) = (harmonic(1067.0, dt), random_band(dt, 7));
    let loads: [&dyn Fn(usize, usize) -> f64; 2] = [&h, &random];
    let ramped = against_direct(set, &ramp(from, to, 20.0), &loads, 0.25, 32, (0.1, 0.6));
    for (name, errors) in ["harmonic 1067 Hz", "random 50..1200 Hz"]
        .iter()
        .zip(&ramped)
    {
        report(
            &format!("{name}, {from} -> {to} m/s in 0.5 s, vs direct"),
            errors,
        );
        for (blend, e) in errors {
            let bound = match blend {
                SpeedBlend::Nearest => 1.2e-2,
                _ => 1e-2,
            };
            assert!(e.iter().all(|&x| x < bound), "{name}, {blend:?}: {e:?}");
        }
    }
}

/// [`steep_ramp_20_to_30_1067hz_n2_against_direct`] braking, 30 → 20 m/s
/// in 0.5 s on the same set of 20, 25, 30 m/s (built once for both).
#[test]
fn steep_braking_30_to_20_1067hz_n2_against_direct() {
    steep_ramp_against_direct(30.0, 20.0);
}

/// The paper's frequency, 1067 Hz (pinned-pinned), on a realistic and a
/// steep ramp: 20 elements per bay, dt/2. `--ignored` (several minutes).
#[test]
#[ignore]
fn full_size_ramps_1067hz_n2_against_fe() {
    let set = set_of(&[20.0, 25.0, 30.0], 1067.0, 32.0);
    let dt = 1.0 / (32.0 * 1067.0);
    let constant = against_fe(
        &set,
        &SpeedProfile::Points(vec![(0.0, 20.0)]),
        &harmonic(1067.0, dt),
        20,
        2,
        (0.2, 0.6),
    );
    report("1067 Hz constant 20 m/s vs FE", &constant);
    let realistic = SpeedProfile::Ramp {
        from: 20.0,
        to: 30.0,
        accel: 1.0,
    };
    let r = against_fe(&set, &realistic, &harmonic(1067.0, dt), 20, 2, (0.2, 1.2));
    report("1067 Hz ramp 20 m/s + 1 m/s^2 vs FE", &r);
    let steep = SpeedProfile::Ramp {
        from: 20.0,
        to: 30.0,
        accel: 20.0,
    };
    let s = against_fe(&set, &steep, &harmonic(1067.0, dt), 20, 2, (0.2, 0.6));
    report("1067 Hz ramp 20 -> 30 m/s in 0.5 s vs FE", &s);
    for (_, e) in r.iter().chain(&s) {
        assert!(e.iter().all(|x| x.is_finite()));
    }
}

/// Braking at the paper's frequency: 80 m/s at 1.5 m/s² (realistic) and
/// 80 → 60 m/s in 0.5 s (steep), a set of 60, 70, 80 m/s, 20 elements per
/// bay, dt/2. `--ignored` (about 100 s: the FE rail is 100 m long).
#[test]
#[ignore]
fn full_size_braking_1067hz_n2_against_fe() {
    let set = set_of(&[60.0, 70.0, 80.0], 1067.0, 32.0);
    let dt = 1.0 / (32.0 * 1067.0);
    let constant = against_fe(
        &set,
        &SpeedProfile::Points(vec![(0.0, 80.0)]),
        &harmonic(1067.0, dt),
        20,
        2,
        (0.2, 0.6),
    );
    report("1067 Hz constant 80 m/s vs FE", &constant);
    let realistic = SpeedProfile::Ramp {
        from: 80.0,
        to: 60.0,
        accel: 1.5,
    };
    let r = against_fe(&set, &realistic, &harmonic(1067.0, dt), 20, 2, (0.2, 1.2));
    report("1067 Hz braking 80 m/s - 1.5 m/s^2 vs FE", &r);
    let steep = SpeedProfile::Ramp {
        from: 80.0,
        to: 60.0,
        accel: 40.0,
    };
    let s = against_fe(&set, &steep, &harmonic(1067.0, dt), 20, 2, (0.2, 0.6));
    report("1067 Hz braking 80 -> 60 m/s in 0.5 s vs FE", &s);
    for (_, e) in r.iter().chain(&s) {
        assert!(e.iter().all(|x| x.is_finite()));
    }
}

/// Four ramps, realistic and steep, accelerating and braking: from, to
/// (m/s), |acceleration| (m/s²), end of the compared window (s), name.
const FOUR_RAMPS: [(f64, f64, f64, f64, &str); 4] = [
    (20.0, 30.0, 1.0, 1.2, "20 m/s + 1 m/s^2"),
    (20.0, 30.0, 20.0, 0.6, "20 -> 30 m/s in 0.5 s"),
    (80.0, 60.0, 1.5, 1.2, "80 m/s - 1.5 m/s^2"),
    (80.0, 60.0, 40.0, 0.6, "80 -> 60 m/s in 0.5 s"),
];

/// The nodes of `nodes` whose tables a run over `lo..=hi` m/s uses: from
/// the last node ≤ `lo` to the first ≥ `hi`.
fn bracketing(nodes: &[f64], lo: f64, hi: f64) -> Vec<f64> {
    let first = nodes.iter().rposition(|&v| v <= lo).unwrap_or(0);
    let last = nodes
        .iter()
        .position(|&v| v >= hi)
        .unwrap_or(nodes.len() - 1);
    nodes[first..=last].to_vec()
}

/// The [`FOUR_RAMPS`] against the FE model (20 elements per bay, dt/2) on
/// the tables of the [`SET_NODES_I16`] set each ramp needs (`bracketing`,
/// which is what the kernel reads of the whole set), with entering tails
/// used after a quarter of their memory (for `Nearest` and `Reference`),
/// harmonic 1067 Hz and seeded random 50–1200 Hz loads: the quasi-static
/// use of the set's node spacing. `Interpolated` held to 1 % (the FE
/// model's own error at constant speed is 4–5e-3 at 1067 Hz). `--ignored`
/// (minutes).
#[test]
#[ignore]
fn set_ramps_1067hz_n2_against_fe() {
    let dt = 1.0 / (32.0 * 1067.0);
    let (h, random) = (harmonic(1067.0, dt), random_band(dt, 7));
    for (from, to, accel, t1, tag) in FOUR_RAMPS {
        let nodes = bracketing(&SET_NODES_I16, from.min(to), from.max(to));
        let set = set_stored(&nodes, 1067.0, 32.0, Storage::I16);
        let profile = ramp(from, to, accel);
        for (name, load) in [
            ("1067 Hz", &h as &dyn Fn(usize, usize) -> f64),
            ("random", &random),
        ] {
            let e = against_fe_warming(&set, &profile, load, (20, 2), (0.2, t1), Some(0.25));
            report(&format!("set {nodes:?} (I16), {name}, {tag} vs FE"), &e);
            for (blend, x) in &e {
                assert!(x.iter().all(|v| v.is_finite()));
                if *blend == SpeedBlend::Interpolated {
                    assert!(x.iter().all(|&v| v < 1e-2), "{tag} {name}: {x:?}");
                }
            }
        }
    }
}

/// Nodes of a 10..90 m/s set for `SpeedBlend::Interpolated` under
/// independent random loads at `--accuracy 1e-2`: ≤ 7.13 m/s apart, where
/// the speed-step report's broadband estimate for independent loads is
/// ≤ 8.9e-3 midway; 13 tables with i16 heads, 1,687,524 bytes. Chosen so
/// that every table's tail fit has 61 or 62 modes (the fit's count is
/// erratic in speed: 24.5 m/s fits with 82, 46.4 m/s with 124), so that
/// every bracket costs the same.
const SET_NODES_I16: [f64; 13] = [
    10.0, 16.67, 23.8, 30.0, 36.67, 43.0, 50.0, 56.67, 63.33, 70.0, 76.67, 83.33, 90.0,
];

/// The [`FOUR_RAMPS`] on the tables of the [`SET_NODES_I16`] set each needs
/// against the direct convolution along the same V(t), harmonic 1067 Hz and
/// seeded random 50–1200 Hz loads; `Interpolated` and `Reference` (entering
/// tails used after a quarter of their memory: with the whole memory a node
/// crossed about once a memory, as on the steep braking, would never be
/// used) held to 1 %. `--ignored` (about 25 minutes).
#[test]
#[ignore]
fn set_ramps_1067hz_n2_against_direct() {
    let over = ramps_against_direct(
        &SET_NODES_I16,
        Storage::I16,
        &[SpeedBlend::Reference, SpeedBlend::Interpolated],
        Some(0.25),
    );
    assert!(over.is_empty(), "over 1 %: {over:?}");
}

/// The [`FOUR_RAMPS`] on the tables of a set of `nodes` (those each
/// ramp needs, `bracketing`) against the direct convolution along the same
/// V(t), harmonic 1067 Hz and seeded random 50–1200 Hz loads (32 steps per
/// period, reference memory 0.25 s, 32 sources per bay); every case reported,
/// then the cases where a blend of `held` is over 1 %.
fn ramps_against_direct(
    nodes: &[f64],
    storage: Storage,
    held: &[SpeedBlend],
    tail_warmup: Option<f32>,
) -> Vec<String> {
    let dt = 1.0 / (32.0 * 1067.0);
    let (h, random) = (harmonic(1067.0, dt), random_band(dt, 7));
    let loads: [&dyn Fn(usize, usize) -> f64; 2] = [&h, &random];
    let names = ["harmonic 1067 Hz", "random 50..1200 Hz"];
    let mut over = Vec::new();
    for (from, to, accel, t1, tag) in FOUR_RAMPS {
        let nodes = bracketing(nodes, from.min(to), from.max(to));
        let set = set_stored(&nodes, 1067.0, 32.0, storage);
        let profile = ramp(from, to, accel);
        let errors =
            against_direct_warming(&set, &profile, &loads, (0.25, 32), (0.2, t1), tail_warmup);
        for (name, e) in names.iter().zip(&errors) {
            report(
                &format!("set {nodes:?} ({storage:?}), {name}, {tag}, vs direct"),
                e,
            );
            for (blend, x) in e {
                assert!(x.iter().all(|v| v.is_finite()), "{tag} {blend:?}: {x:?}");
                if held.contains(blend) && x.iter().any(|&v| v > 1e-2) {
                    over.push(format!("{tag}, {name}, {blend:?}: {x:?}"));
                }
            }
        }
    }
    over
}

/// Every blend on `set` at a constant `v` m/s under the seeded random
/// 50–1200 Hz loads against the direct convolution (reference memory
/// 0.25 s, 32 sources per bay) over `window` s, reported with `tag`.
fn random_loads_at(
    set: &AlignedBytes,
    v: f64,
    window: (f64, f64),
    tag: &str,
) -> Vec<(SpeedBlend, Vec<f64>)> {
    let random = random_band(1.0 / (32.0 * 1067.0), 7);
    let loads: [&dyn Fn(usize, usize) -> f64; 1] = [&random];
    let at = SpeedProfile::Points(vec![(0.0, v)]);
    let mut e = against_direct(set, &at, &loads, 0.25, 32, window);
    let e = e.swap_remove(0);
    report(
        &format!("constant {v} m/s {tag}, random 50..1200 Hz, vs direct"),
        &e,
    );
    e
}

/// `Interpolated`'s worst place for its nearer-phase reading: a ramp
/// through a 60.9 / 68.2 m/s bracket (20 m/s²
/// from 61.2 m/s) that holds at 67.9 m/s, near the upper node, where the
/// lower table still runs its whole tail and the upper one carries almost
/// all of the low modes, read at the nearer stored phase (the speed-step
/// report's `low_phase_error`, 2.5e-3 for random loads, is this share's
/// bound). Random 50–1200 Hz loads, measured over the hold, against the
/// direct convolution; `Interpolated` held to 1 %. `--ignored` (minutes).
#[test]
#[ignore]
fn interpolated_near_a_node_with_the_farther_table_full_against_direct() {
    let set = set_stored(&[60.9, 68.2], 1067.0, 32.0, Storage::I16);
    let random = random_band(1.0 / (32.0 * 1067.0), 7);
    let loads: [&dyn Fn(usize, usize) -> f64; 1] = [&random];
    let profile = ramp(61.2, 67.9, 20.0); // at 67.9 m/s from 0.335 s
    let mut e = against_direct(&set, &profile, &loads, 0.25, 32, (0.45, 0.85));
    let e = e.swap_remove(0);
    report(
        "61.2 -> 67.9 m/s at 20 m/s^2, held (60.9/68.2), random 50..1200 Hz, vs direct",
        &e,
    );
    for (blend, x) in &e {
        assert!(x.iter().all(|v| v.is_finite()), "{blend:?}: {x:?}");
        if *blend == SpeedBlend::Interpolated {
            assert!(x.iter().all(|&v| v < 1e-2), "{blend:?}: {x:?}");
        }
    }
}

/// Full size against the direct convolution (32 steps per period, reference
/// memory 0.3 s, 128 grid sources per bay) at 1067 Hz, harmonic and seeded
/// random loads, for each `(set, tag, profile, end of the window in s)`.
fn full_size_against_direct(cases: &[(&[f64], &str, SpeedProfile, f64)]) {
    let dt = 1.0 / (32.0 * 1067.0);
    let (h, random) = (harmonic(1067.0, dt), random_band(dt, 7));
    let loads: [&dyn Fn(usize, usize) -> f64; 2] = [&h, &random];
    let names = ["harmonic 1067 Hz", "random 50..1200 Hz"];
    let mut sets: Vec<(&[f64], AlignedBytes)> = Vec::new();
    for (speeds, tag, profile, t1) in cases {
        if !sets.iter().any(|(s, _)| s == speeds) {
            sets.push((speeds, set_of(speeds, 1067.0, 32.0)));
        }
        let set = &sets.iter().find(|(s, _)| s == speeds).expect("built").1;
        let errors = against_direct(set, profile, &loads, 0.3, 128, (0.1, *t1));
        for (name, e) in names.iter().zip(&errors) {
            report(&format!("full size, {name}, {tag}, vs direct"), e);
            for (blend, x) in e {
                assert!(x.iter().all(|v| v.is_finite()), "{tag} {blend:?}: {x:?}");
            }
        }
    }
}

/// A constant-acceleration ramp from `from` to `to` m/s at `accel` m/s².
fn ramp(from: f64, to: f64, accel: f64) -> SpeedProfile {
    SpeedProfile::Ramp { from, to, accel }
}

/// [`full_size_against_direct`] accelerating from 20 m/s (set 20, 25,
/// 30 m/s): the constant-speed baseline, 1 m/s² over 1.2 s, 20 → 30 m/s in
/// 0.5 s. `--ignored` (hours: these cases took two hours on a core shared
/// with CI).
#[test]
#[ignore = "full size against the direct convolution along the profiles: hours"]
fn full_size_ramps_1067hz_n2_against_direct() {
    full_size_against_direct(&[
        (
            &[20.0, 25.0, 30.0],
            "constant 20 m/s",
            SpeedProfile::Points(vec![(0.0, 20.0)]),
            0.6,
        ),
        (
            &[20.0, 25.0, 30.0],
            "20 m/s + 1 m/s^2",
            ramp(20.0, 30.0, 1.0),
            1.2,
        ),
        (
            &[20.0, 25.0, 30.0],
            "20 -> 30 m/s in 0.5 s",
            ramp(20.0, 30.0, 20.0),
            0.6,
        ),
    ]);
}

/// [`full_size_against_direct`] braking from 80 m/s (set 60, 70, 80 m/s):
/// the constant-speed baseline, 1.5 m/s² over 1.2 s, 80 → 60 m/s in 0.5 s.
/// `--ignored` (tens of minutes to hours).
#[test]
#[ignore = "full size against the direct convolution along the profiles: hours"]
fn full_size_braking_1067hz_n2_against_direct() {
    full_size_against_direct(&[
        (
            &[60.0, 70.0, 80.0],
            "constant 80 m/s",
            SpeedProfile::Points(vec![(0.0, 80.0)]),
            0.6,
        ),
        (
            &[60.0, 70.0, 80.0],
            "80 m/s - 1.5 m/s^2",
            ramp(80.0, 60.0, 1.5),
            1.2,
        ),
        (
            &[60.0, 70.0, 80.0],
            "80 -> 60 m/s in 0.5 s",
            ramp(80.0, 60.0, 40.0),
            0.6,
        ),
    ]);
}

/// The brackets (7.3 m/s apart) around a 124-mode 46.4 m/s table, at their
/// midway speeds 42.75 and 50 m/s, random 50–1200 Hz loads against the
/// direct convolution: `Interpolated` held to 1 %. That table's tail
/// has a 17 kHz and a 0 Hz mode of 0.19 of the response each that cancel;
/// split by frequency alone the blend broke them apart (the speed-step
/// report's estimate 1.9e-1; with the fast modes blended as low ones,
/// 6.5e-3). `--ignored` (minutes).
#[test]
#[ignore]
fn brackets_of_a_many_mode_table_random_loads_against_direct() {
    for (lo, hi) in [(39.1, 46.4), (46.4, 53.6)] {
        let set = set_stored(&[lo, hi], 1067.0, 32.0, Storage::I16);
        let v = 0.5 * (lo + hi);
        let e = random_loads_at(&set, v, (0.2, 0.6), &format!("(midway {lo}/{hi})"));
        for (blend, x) in &e {
            assert!(x.iter().all(|v| v.is_finite()), "{blend:?}: {x:?}");
            if *blend == SpeedBlend::Interpolated {
                assert!(x.iter().all(|&v| v < 1e-2), "{v} m/s, {blend:?}: {x:?}");
            }
        }
    }
}
