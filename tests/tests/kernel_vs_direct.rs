//! Table kernel vs the direct convolution (f64, Green's matrices at the exact phase of every step,
//! no phase interpolation, no f32), on the paper track.
//!
//! CI sizes: 16 steps per period of 1067 Hz (dt made commensurate with the bay, so V = 80 m/s
//! visits 128 phases and V = 20 m/s 512), memory 0.01 s (L = 171) for table and direct solver
//! alike (so the memory truncation is the same on both sides and the comparison isolates the
//! phase interpolation, the table's 64-point receiver grid and f32), 16 stored phases, 256 steps.
//! The table's `estimated_error` is then its phase-interpolation error at 1067 Hz for in-phase
//! unit loads (worst load, worst phase): a bound for the RMS over the run.

use railgreen_precompute::Track;
use railgreen_precompute::green::matrix::MatrixOptions;
use railgreen_precompute::verify::convolution::{
    commensurate_dt, direct_convolution, direct_convolution_many, direct_options,
};
use railgreen_tests::{build, harmonic, kernel, order, positions, rel_rms, scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A load history `load(k, n)`, N.
type LoadFn<'a> = &'a dyn Fn(usize, usize) -> f64;

/// Seeded random loads, one value per step and load, uniform in `lo..hi` (piecewise linear between steps).
fn random_loads(n_loads: usize, steps: usize, seed: u64, lo: f64, hi: f64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n_loads)
        .map(|_| (0..steps).map(|_| rng.random_range(lo..hi)).collect())
        .collect()
}

/// N loads at `speed`, CI sizes of the module doc; harmonic 1067 Hz, white random (zero mean)
/// and random around a static load (1 ± 0.5) histories; every relative RMS error within the
/// table's estimated error. Measured over N = 1, 2, 4 and V = 20, 80 m/s: harmonic 0.39–0.72 %
/// (0.05–0.15 x the estimate of 3.6–8.7 %, which is a worst-phase steady-state figure), white
/// random 0.21–0.45 %, random around a static load 0.025–0.034 %.
fn kernel_matches_direct(n: usize, speed: f64) {
    let t = Track::paper();
    let a = positions(n);
    let memory = 0.01;
    let (dt, m) = commensurate_dt(speed, 1.0 / (16.0 * 1067.0), 0.6);
    let mut s = scenario(speed, &a, 16.0, memory, 16);
    s.dt_s = Some(dt);
    let built = build(&t, &s);
    let est = built.report.estimated_error;
    let steps = 256;
    let white = random_loads(n, steps, 7 + n as u64, -1.0, 1.0);
    let around = random_loads(n, steps, 11 + n as u64, 0.5, 1.5);
    let harm = harmonic(1067.0, dt);
    let white_load = |k: usize, j: usize| white[k][j];
    let around_load = |k: usize, j: usize| around[k][j];
    let loads: [(&str, LoadFn); 3] = [
        ("harmonic 1067 Hz", &harm),
        ("white random", &white_load),
        ("random 1 +- 0.5", &around_load),
    ];
    let fns: Vec<LoadFn> = loads.iter().map(|(_, f)| *f).collect();
    let direct =
        direct_convolution_many(&t, &a, speed, dt, memory, steps, &fns, &direct_options()).unwrap();
    eprintln!(
        "N={n} V={speed}: {} (d/(V dt) = {m}); direct: {} phases, {:.2} s for 3 histories",
        built.report, direct[0].distinct_phases, direct[0].elapsed_s
    );
    for ((name, load), dr) in loads.iter().zip(&direct) {
        let (kr, kt) = kernel(built, steps, None, *load);
        for k in 0..n {
            let e = rel_rms(&kr.w_m, &dr.w_m, k, 0..steps);
            eprintln!(
                "N={n} V={speed} {name:17} load {k}: kernel vs direct rel RMS {e:.3e} = {:.2} x estimated {est:.3e} (kernel {kt:.4} s)",
                e / est
            );
            assert!(e <= est, "N={n} V={speed} {name} load {k}: {e} > {est}");
        }
    }
}

#[test]
fn n1_v20_spp16_mem10ms_p16() {
    kernel_matches_direct(1, 20.0);
}

#[test]
fn n1_v80_spp16_mem10ms_p16() {
    kernel_matches_direct(1, 80.0);
}

#[test]
fn n2_v20_spp16_mem10ms_p16() {
    kernel_matches_direct(2, 20.0);
}

#[test]
fn n2_v80_spp16_mem10ms_p16() {
    kernel_matches_direct(2, 80.0);
}

#[test]
fn n4_v20_spp16_mem10ms_p16() {
    kernel_matches_direct(4, 20.0);
}

#[test]
fn n4_v80_spp16_mem10ms_p16() {
    kernel_matches_direct(4, 80.0);
}

/// Phase convergence: N = 2, V = 80 m/s, 16 steps per period, memory 0.01 s, 256 steps,
/// harmonic 1067 Hz; tables of 8, 16, 32 phases against the direct convolution on the same
/// 64-point receiver grid (so only phase interpolation and f32 differ). Linear interpolation
/// is second order: each doubling must at least halve the error. Measured 2.35e-2, 6.77e-3,
/// 1.80e-3: orders 1.79 and 1.92.
#[test]
fn error_shrinks_as_phases_double_n2_v80_p8_16_32() {
    let t = Track::paper();
    let a = positions(2);
    let speed = 80.0;
    let memory = 0.01;
    let (dt, _) = commensurate_dt(speed, 1.0 / (16.0 * 1067.0), 0.6);
    let steps = 256;
    let load = harmonic(1067.0, dt);
    let direct = direct_convolution(
        &t,
        &a,
        speed,
        dt,
        memory,
        steps,
        &load,
        &MatrixOptions::default(),
    )
    .unwrap();
    let mut errs = Vec::new();
    for p in [8, 16, 32] {
        let mut s = scenario(speed, &a, 16.0, memory, p);
        s.dt_s = Some(dt);
        let built = build(&t, &s);
        let (kr, _) = kernel(built, steps, None, &load);
        let e = (0..2)
            .map(|k| rel_rms(&kr.w_m, &direct.w_m, k, 0..steps))
            .fold(0.0, f64::max);
        eprintln!(
            "P={p}: kernel vs direct {e:.3e} (estimated {:.3e})",
            built.report.estimated_error
        );
        errs.push(e);
    }
    for w in errs.windows(2) {
        eprintln!("observed phase order {:.2}", order(w[0], w[1], 2.0));
    }
    assert!(
        errs[1] < 0.5 * errs[0] && errs[2] < 0.5 * errs[1],
        "{errs:?}"
    );
}

/// Time-step convergence: N = 1, V = 80 m/s, harmonic 1067 Hz, kernel (32 phases) at 8 and 16
/// steps per period against the direct convolution at 32 steps per period (256 phases, the
/// reference), compared at common times after the memory (0.01 s; the lags are matched so
/// that every run truncates at the same lag time). The error is that of representing the
/// cosine by a piecewise-linear load (second order) plus the table's phase error. Measured
/// 5.96e-2 and 1.44e-2: order 2.05.
#[test]
fn error_shrinks_as_dt_halves_n1_v80_spp8_16_vs_32() {
    let t = Track::paper();
    let a = positions(1);
    let speed = 80.0;
    let dt_ref = 0.6 / (speed * 256.0);
    let l8 = 86usize;
    let steps8 = 2 * l8;
    let f = 1067.0;
    let refdt = |r: usize| dt_ref * r as f64;
    let lags_at = |r: usize| (l8 - 1) * 4 / r + 1; // (L - 1) dt equal for every dt
    let mem_at = |r: usize| (lags_at(r) as f64 - 0.5) * refdt(r);
    let direct = direct_convolution(
        &t,
        &a,
        speed,
        refdt(1),
        mem_at(1),
        4 * steps8,
        &harmonic(f, refdt(1)),
        &direct_options(),
    )
    .unwrap();
    assert_eq!(direct.lags, lags_at(1));
    let mut errs = Vec::new();
    for r in [4usize, 2] {
        let dt = refdt(r);
        let mut s = scenario(speed, &a, 1.0 / (dt * f), mem_at(r), 32);
        s.dt_s = Some(dt);
        let built = build(&t, &s);
        assert_eq!(built.report.lags, lags_at(r));
        let steps = steps8 * 4 / r;
        let (kr, _) = kernel(built, steps, None, &harmonic(f, dt));
        let stride = r;
        let num: f64 = (lags_at(r)..steps)
            .map(|n| (kr.w_m[n][0] - direct.w_m[n * stride][0]).powi(2))
            .sum();
        let den: f64 = (lags_at(r)..steps)
            .map(|n| direct.w_m[n * stride][0].powi(2))
            .sum();
        let e = (num / den).sqrt();
        eprintln!(
            "{} steps/period: kernel vs direct(32 steps/period) {e:.3e}",
            1.0 / (dt * f)
        );
        errs.push(e);
    }
    eprintln!("observed dt order {:.2}", order(errs[0], errs[1], 2.0));
    assert!(errs[1] < 0.5 * errs[0], "{errs:?}");
}

/// Full size (~20 min): N = 2, V = 20 and 80 m/s, 32 steps per period, memory 0.09 s (the
/// 1 % tail), 64 phases, harmonic 1067 Hz, run for the memory plus one bay of travel. The
/// table's estimated error is that of the *steady* harmonic response, so it is checked on the
/// last bay (after the memory); the whole run, start-up transient included, is checked against
/// the broadband row error. Before the Green's-field stencils avoided the sleepers this failed
/// (V = 20, load 1: 5.27e-4 on the last bay against 4.72e-4, which had no receiver-grid term);
/// measured after (V = 20): last bay 4.3e-4 / 5.8e-4 (loads 0 / 1) against 9.6e-4, whole run
/// 4.1e-4 / 5.4e-4 against 1.7e-3; direct solver 961 s, kernel 0.02 s. V = 80: 3.1e-4 /
/// 5.9e-4 against 2.0e-3, whole run 3.1e-4 / 5.8e-4 against 2.6e-3; direct 102 s.
#[test]
#[ignore = "full size: ~20 min"]
fn n2_v20_v80_spp32_mem90ms_p64_full_size() {
    let t = Track::paper();
    let a = positions(2);
    for speed in [20.0, 80.0] {
        let (dt, steps_per_bay) = commensurate_dt(speed, 1.0 / (32.0 * 1067.0), 0.6);
        let mut s = scenario(speed, &a, 32.0, 0.09, 64);
        s.dt_s = Some(dt);
        let built = build(&t, &s);
        let est = built.report.estimated_error;
        let broadband = built.report.phase_error.broadband + built.report.grid_error;
        let lags = built.report.lags;
        let steps = lags + steps_per_bay;
        let load = harmonic(1067.0, dt);
        let opts = direct_options();
        let dr = direct_convolution(&t, &a, speed, dt, 0.09, steps, &load, &opts).unwrap();
        let (kr, kt) = kernel(built, steps, None, &load);
        for k in 0..2 {
            let steady = rel_rms(&kr.w_m, &dr.w_m, k, lags..steps);
            let whole = rel_rms(&kr.w_m, &dr.w_m, k, 0..steps);
            eprintln!(
                "V={speed} load {k}: last bay {steady:.3e} vs estimated {est:.3e}; whole run {whole:.3e} vs broadband {broadband:.3e}; build {:.1} s, kernel {kt:.3} s, direct {:.1} s ({} phases)",
                built.build_s, dr.elapsed_s, dr.distinct_phases
            );
            assert!(steady <= est, "V={speed} load {k}: {steady} > {est}");
            assert!(
                whole <= broadband,
                "V={speed} load {k}: {whole} > {broadband}"
            );
        }
    }
}
