//! Green's-function pipeline (table kernel) vs the independent time-domain FE model, same scenario.
//!
//! Paper track, loads at 20 m/s starting above a sleeper of the FE measuring zone (so the
//! kernel's phase and the FE positions agree), unit harmonic in-phase loads. The FE gets the
//! kernel's own load history (the piecewise-linear interpolant of the sampled cosine), so both
//! solve the same problem. The FE starts at rest in static equilibrium, the kernel on an
//! unloaded track: they are compared after both have forgotten the start (after the kernel
//! memory plus a ring-down allowance), by the relative RMS of `w(t)` under each load over the
//! comparison window (amplitude and phase together).

use railgreen_precompute::Track;
use railgreen_precompute::verify::fe::{FeConfig, FeModel};
use railgreen_tests::{Built, build, kernel, positions, scenario};
use std::f64::consts::PI;
use std::time::Instant;

struct Comparison {
    /// Relative RMS of kernel - FE per load over the window.
    err: Vec<f64>,
    /// RMS amplitude ratio kernel / FE - 1 per load.
    amp: Vec<f64>,
    kernel_s: f64,
    fe_s: f64,
    fe_dofs: usize,
}

/// Kernel `built` (its dt) vs FE with `epb` elements per bay and time step dt / `r`, window
/// `[t0, t0 + window]` s.
fn compare(built: &Built, f_hz: f64, epb: usize, r: usize, t0: f64, window: f64) -> Comparison {
    let t = Track::paper();
    let d = 0.6;
    let dt = built.report.dt_s;
    let speed = built.report.speed_m_per_s;
    let table = built.bytes.table().unwrap();
    let a: Vec<f64> = table.load_positions_m().collect();
    let n_loads = a.len();
    let steps = ((t0 + window) / dt).ceil() as usize;
    let n0 = (t0 / dt).ceil() as usize;
    let c = move |n: usize| (2.0 * PI * f_hz * n as f64 * dt).cos();
    let (kr, kernel_s) = kernel(built, steps, None, &|_, n| c(n));
    let run_m = a.iter().fold(0.0f64, |m, x| m.max(*x)) + speed * steps as f64 * dt + d;
    let cfg = FeConfig::new(FeConfig::bays_for_run(run_m, d), epb, dt / r as f64);
    let t1 = Instant::now();
    let model = FeModel::new(&t, &cfg).unwrap();
    let x0 = model.measuring_zone_m().0;
    let xs: Vec<f64> = a.iter().map(|ai| x0 + ai).collect();
    let fe = model
        .run_moving_loads(
            speed,
            &xs,
            |_, time| {
                let u = time / dt;
                let n = u.floor().max(0.0);
                let frac = u - n;
                (1.0 - frac) * c(n as usize) + frac * c(n as usize + 1)
            },
            steps * r,
        )
        .unwrap();
    let fe_s = t1.elapsed().as_secs_f64();
    let mut err = Vec::new();
    let mut amp = Vec::new();
    for k in 0..n_loads {
        let (mut num, mut den, mut kk) = (0.0, 0.0, 0.0);
        for n in n0..steps {
            let wf = fe.w_m[n * r][k];
            let wk = kr.w_m[n][k];
            num += (wk - wf).powi(2);
            den += wf * wf;
            kk += wk * wk;
        }
        err.push((num / den).sqrt());
        amp.push((kk / den).sqrt() - 1.0);
    }
    Comparison {
        err,
        amp,
        kernel_s,
        fe_s,
        fe_dofs: model.n_dofs(),
    }
}

fn report(tag: &str, built: &Built, c: &Comparison) {
    eprintln!(
        "{tag}: kernel vs FE rel RMS {:?}, amplitude {:?}; kernel {:.4} s (table build {:.2} s, {}), FE {:.2} s ({} dofs)",
        c.err.iter().map(|e| format!("{e:.3e}")).collect::<Vec<_>>(),
        c.amp
            .iter()
            .map(|e| format!("{e:+.3e}"))
            .collect::<Vec<_>>(),
        c.kernel_s,
        built.build_s,
        built.report,
        c.fe_s,
        c.fe_dofs
    );
}

/// Table for loads `a` at 20 m/s, reference frequency `f_hz`, memory `memory` (s), 32 phases,
/// dt = 1 / (16 x 1067 Hz).
fn table(a: &[f64], f_hz: f64, memory: f64) -> &'static Built {
    let mut s = scenario(20.0, a, 16.0, memory, 32);
    s.frequency_hz = Some(f_hz);
    s.dt_s = Some(1.0 / (16.0 * 1067.0));
    build(&Track::paper(), &s)
}

/// CI size: the paper's two loads at 20 m/s, 500 Hz (34 kernel steps per period; away from the
/// slowly decaying pinned-pinned band), memory 0.09 s, 32 phases; FE 5 elements per bay at the
/// kernel's dt, then 10 elements per bay at dt / 2; window 0.10 .. 0.12 s. Measured: 0.73 % /
/// 0.63 % (trailing / leading load), then 0.20 % / 0.14 %; 20 el/bay at dt / 4 gives 0.12 % /
/// 0.03 % and with a 0.12 s memory 0.03 % / 0.02 % (with 0.06 s the trailing load stalls at
/// 1 %: the leading load's waves reach it late, the truncated tail). Asserted: below 2 % and
/// 0.5 %, and the refined FE at least twice closer.
#[test]
fn kernel_vs_fe_n2_v20_500hz_mem90ms_fe5_10_el_per_bay() {
    let built = table(&positions(2), 500.0, 0.09);
    let coarse = compare(built, 500.0, 5, 1, 0.10, 0.02);
    report("500 Hz, 5 el/bay, dt", built, &coarse);
    let fine = compare(built, 500.0, 10, 2, 0.10, 0.02);
    report("500 Hz, 10 el/bay, dt/2", built, &fine);
    for k in 0..2 {
        assert!(coarse.err[k] < 0.02, "{:?}", coarse.err);
        assert!(fine.err[k] < 0.005, "{:?}", fine.err);
        assert!(
            fine.err[k] < coarse.err[k] / 2.0,
            "{:?} vs {:?}",
            fine.err,
            coarse.err
        );
    }
}

/// Full size (~15 s): the paper's scenario, two loads at 20 m/s and 1067 Hz (inside the
/// pinned-pinned band), memory 0.09 s (1 % tail), 32 phases, dt = 1 / (16 x 1067 Hz); FE 5, 10,
/// 20 elements per bay at dt, dt / 2, dt / 4 (64 steps per period, the documented ~2 % FE
/// point); window 0.10 .. 0.13 s. Measured (trailing / leading load): 8.3 % / 6.4 %, 2.0 % /
/// 1.8 %, 0.64 % / 0.51 % (amplitude +7.0 % / +4.4 %, +1.6 % / +1.3 %, +0.37 % / +0.35 %):
/// about second order in (h, dt) towards the kernel. Asserted: each refinement 1.5 times
/// better, the finest within 4 %.
#[test]
#[ignore = "full size: ~15 s"]
fn kernel_vs_fe_n2_v20_1067hz_mem90ms_fe5_10_20_el_per_bay_full_size() {
    let built = table(&positions(2), 1067.0, 0.09);
    let mut last: Option<Vec<f64>> = None;
    for (epb, r) in [(5, 1), (10, 2), (20, 4)] {
        let c = compare(built, 1067.0, epb, r, 0.10, 0.03);
        report(&format!("1067 Hz, {epb} el/bay, dt/{r}"), built, &c);
        if let Some(prev) = &last {
            for k in 0..2 {
                assert!(c.err[k] < prev[k] / 1.5, "{:?} vs {prev:?}", c.err);
            }
        }
        last = Some(c.err);
    }
    let fin = last.unwrap();
    assert!(fin.iter().all(|e| *e < 0.04), "{fin:?}");
}
