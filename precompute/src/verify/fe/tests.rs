//! Validation of the FE model against the exact periodic receptances (static, harmonic, pinned-pinned, reflections, moving loads).

use super::*;
use crate::model::track::Track;
use crate::receptance::{PeriodicTrack, ReceptanceSolver};
use num_complex::Complex64;
use std::f64::consts::PI;

const D: f64 = 0.6;

fn rel(a: Complex64, b: Complex64) -> f64 {
    (a - b).norm() / b.norm()
}

/// The frequency whose semi-discrete response Newmark's steady state at `omega` reproduces.
fn warped(omega: f64, dt: f64) -> f64 {
    2.0 / dt * (omega * dt / 2.0).tan()
}

fn model(n_bays: usize, epb: usize, dt: f64) -> FeModel {
    FeModel::new(&Track::paper(), &FeConfig::new(n_bays, epb, dt)).unwrap()
}

/// Mid-span of the middle bay of an `n_bays` track.
fn mid_span(n_bays: usize) -> f64 {
    (n_bays / 2) as f64 * D + 0.5 * D
}

#[test]
fn static_deflection_matches_the_periodic_track() {
    let t = Track::paper();
    let p = PeriodicTrack::new(&t);
    let nb = 40;
    let sleeper = (nb / 2) as f64 * D;
    let mid = sleeper + 0.5 * D;
    let cases = [(mid, mid), (sleeper, sleeper), (mid, sleeper + 1.4)];
    let exact: Vec<f64> = cases
        .iter()
        .map(|&(xl, xr)| p.responses(0.0, xl, &[xr]).unwrap()[0][0].re)
        .collect();
    eprintln!(
        "static deflection, FE vs periodic (relative error); mid-span without / with the local correction:"
    );
    eprintln!(" el/bay   mid-span (raw)  mid-span     sleeper      cross (1.4 m)");
    let mut raw_errors = Vec::new();
    for epb in [1, 2, 3, 5, 9, 15, 21] {
        let mut cfg = FeConfig::new(nb, epb, 1e-4);
        let m = FeModel::new(&t, &cfg).unwrap();
        cfg.local_correction = false;
        let raw = FeModel::new(&t, &cfg).unwrap();
        let err = |m: &FeModel, (xl, xr): (f64, f64), g: f64| {
            (m.static_deflection(xl, xr).unwrap() - g).abs() / g.abs()
        };
        let e: Vec<f64> = cases
            .iter()
            .zip(&exact)
            .map(|(&c, &g)| err(&m, c, g))
            .collect();
        let e_raw = err(&raw, cases[0], exact[0]);
        eprintln!(
            " {epb:6} {e_raw:14.3e} {:11.3e} {:11.3e} {:11.3e}",
            e[0], e[1], e[2]
        );
        // With the local correction the static field is exact wherever the load stands.
        assert!(e.iter().all(|&e| e < 1e-9), "{epb} el/bay: {e:?}");
        if epb % 2 == 0 {
            assert!(e_raw < 1e-9, "mid-span on a node, {epb}: {e_raw}");
        } else {
            raw_errors.push(e_raw);
        }
    }
    // Without it, a load inside an element misses the shear kink: O(h), decreasing.
    assert!(raw_errors.windows(2).all(|w| w[1] < w[0]), "{raw_errors:?}");
    assert!(*raw_errors.last().unwrap() < 3e-3, "{raw_errors:?}");
}

#[test]
fn static_deflection_of_a_pad_only_track() {
    // Another support topology (no sleeper DOFs) gives the same agreement.
    let t = Track::one_layer();
    let p = PeriodicTrack::new(&t);
    let m = FeModel::new(&t, &FeConfig::new(40, 4, 1e-4)).unwrap();
    for x in [12.0, 12.3, 12.15] {
        let g = p.point(0.0, x).unwrap().re;
        let w = m.static_deflection(x, x).unwrap();
        assert!((w - g).abs() < 1e-9 * g.abs(), "x = {x}: {w} vs {g}");
    }
}

#[test]
fn static_deflection_of_a_sleeper_on_rigid_ground() {
    // No ballast: the ground holds the sleeper, in the FE as in the periodic solver.
    let mut t = Track::paper();
    t.support.ballast = None;
    t.support.subgrade = None;
    let p = PeriodicTrack::new(&t);
    let m = FeModel::new(&t, &FeConfig::new(40, 4, 1e-4)).unwrap();
    for x in [12.0, 12.3] {
        let g = p.point(0.0, x).unwrap().re;
        let w = m.static_deflection(x, x).unwrap();
        assert!((w - g).abs() < 1e-9 * g.abs(), "x = {x}: {w} vs {g}");
    }
}

/// Mesh and time-step convergence of the steady harmonic point receptance at mid-span.
///
/// Newmark's harmonic steady state equals the FE frequency response at the
/// warped frequency exactly (checked by time stepping in
/// `harmonic_steady_state_by_time_stepping`), so the whole mesh × dt table
/// is computed in the frequency domain, on a 140-bay track (pinned-pinned
/// reflection 8e-4).
#[test]
fn harmonic_convergence_table() {
    let t = Track::paper();
    let p = PeriodicTrack::new(&t);
    let nb = 140;
    let x = mid_span(nb);
    let meshes = [6, 12, 20, 40, 80];
    let steps = [40.0, 64.0, 128.0, 256.0, f64::INFINITY];
    for f in [100.0, 500.0, 1067.0] {
        let w = 2.0 * PI * f;
        let g = p.point(w, x).unwrap();
        let time_only: Vec<f64> = steps[..4]
            .iter()
            .map(|&spp| rel(p.point(warped(w, 1.0 / (f * spp)), x).unwrap(), g))
            .collect();
        eprintln!(
            "\n{f} Hz: |G| = {:.4e} m/N, arg G = {:+.4} rad",
            g.norm(),
            g.arg()
        );
        eprintln!(
            " time step only (exact track at the warped frequency): {}",
            time_only
                .iter()
                .map(|e| format!("{e:.2e}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
        eprintln!(" FE steady state vs G; rows el/bay, columns steps/period {steps:?}");
        let mut table = Vec::new();
        for &epb in &meshes {
            let m = model(nb, epb, 1.0);
            let row: Vec<f64> = steps
                .iter()
                .map(|&spp| {
                    let omega = if spp.is_finite() {
                        warped(w, 1.0 / (f * spp))
                    } else {
                        w
                    };
                    rel(m.harmonic_response(omega, x, &[x]).unwrap()[0], g)
                })
                .collect();
            eprintln!(
                " {epb:6} | {}",
                row.iter()
                    .map(|e| format!("{e:9.2e}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            );
            table.push(row);
        }
        // Floor: the remaining end reflection of the 140-bay track (pinned-pinned band only).
        let floor = if f > 1000.0 { 2e-3 } else { 1e-6 };
        let falls = |v: &[f64]| v.windows(2).all(|w| w[1] < w[0] || w[1] < floor);
        // Pure time-step error: like dt^2.
        assert!(
            time_only.windows(2).all(|w| w[1] < 0.45 * w[0]),
            "{f} Hz: {time_only:?}"
        );
        // Mesh convergence at exact time.
        let mesh_col: Vec<f64> = table.iter().map(|r| r[4]).collect();
        assert!(falls(&mesh_col), "{f} Hz mesh: {mesh_col:?}");
        // Refining both together (the diagonal) converges; mesh and time errors can
        // have opposite signs, so single rows need not be monotone.
        let diag: Vec<f64> = (0..5).map(|k| table[k][k]).collect();
        assert!(falls(&diag), "{f} Hz diagonal: {diag:?}");
        let fine = table[3][3];
        let tol = if f > 1000.0 { 0.01 } else { 2e-4 };
        assert!(fine < tol, "{f} Hz: 40 el/bay, 256 steps/T error {fine:e}");
        if f > 1000.0 {
            // Near pinned-pinned coarse discretisations are visibly wrong.
            assert!(table[1][0] > 0.03 && table[0][4] > 0.1, "{:e}", table[1][0]);
        }
    }
}

/// The time-domain runs themselves: ramped stationary cosine load, run to steady state, fit.
#[test]
fn harmonic_steady_state_by_time_stepping() {
    let t = Track::paper();
    let p = PeriodicTrack::new(&t);
    eprintln!("\ntime-stepped harmonic steady state at mid-span (relative errors)");
    eprintln!("   f Hz  el/bay steps/T  bays  steps   drift    vs FE(Omega)  vs G(omega)");
    // (f, el/bay, steps per period, bays, ramp s, duration s)
    let runs = [
        (100.0, 12, 64.0, 60, 0.01, 0.12, 4),
        (500.0, 12, 64.0, 60, 0.01, 0.07, 10),
        (1067.0, 12, 40.0, 100, 0.02, 0.2, 10),
        (1067.0, 20, 64.0, 100, 0.02, 0.2, 10),
    ];
    let mut errs = Vec::new();
    for (f, epb, spp, nb, ramp, dur, periods) in runs {
        let dt = 1.0 / (f * spp);
        let m = model(nb, epb, dt);
        let x = mid_span(nb);
        let fit = m
            .harmonic_steady_state(x, f, &[x], ramp, dur, periods)
            .unwrap();
        let w = 2.0 * PI * f;
        let fe = m.harmonic_response(warped(w, dt), x, &[x]).unwrap()[0];
        let g = p.point(w, x).unwrap();
        let a = fit.amplitude[0];
        let (e_fe, e_g) = (rel(a, fe), rel(a, g));
        eprintln!(
            " {f:6} {epb:6} {spp:7} {nb:5} {:6} {:9.1e} {:12.2e} {:12.2e}   (phase {:+.4} vs {:+.4} rad)",
            fit.steps,
            fit.drift,
            e_fe,
            e_g,
            a.arg(),
            g.arg()
        );
        // Steady state reached and equal to the semi-discrete response at the warped frequency.
        assert!(
            fit.drift < 2e-3 && e_fe < 2e-3,
            "{f} Hz: drift {} vs FE {e_fe}",
            fit.drift
        );
        errs.push(e_g);
    }
    assert!(errs[0] < 2e-3 && errs[1] < 4e-3, "{errs:?}");
    // 1067 Hz: coarse is visibly wrong, refining helps.
    assert!(errs[2] > 0.03 && errs[3] < 0.6 * errs[2], "{errs:?}");
}

/// The finest time-stepped run at 1067 Hz (slow: ~55k steps on 9000 DOFs).
#[test]
#[ignore]
fn harmonic_steady_state_1067_fine() {
    let t = Track::paper();
    let p = PeriodicTrack::new(&t);
    let (f, nb) = (1067.0, 140);
    let x = mid_span(nb);
    let g = p.point(2.0 * PI * f, x).unwrap();
    for (epb, spp) in [(20, 128.0), (40, 128.0), (40, 256.0)] {
        let dt = 1.0 / (f * spp);
        let m = model(nb, epb, dt);
        let fit = m.harmonic_steady_state(x, f, &[x], 0.02, 0.2, 10).unwrap();
        let e = rel(fit.amplitude[0], g);
        eprintln!(
            "1067 Hz, {epb} el/bay, {spp} steps/T: drift {:.1e}, error {e:.2e}",
            fit.drift
        );
        if epb == 40 && spp > 200.0 {
            assert!(e < 0.01, "{e}");
        }
    }
}

/// First pinned-pinned frequency of one simply supported span of FE elements (dense eigenproblem).
fn fe_pinned_span_hz(t: &Track, epb: usize) -> f64 {
    let r = &t.rail;
    let e = element::TimoshenkoElement {
        len_m: t.support.d / epb as f64,
        bending: r.e * r.i,
        shear: r.kappa * r.mu * r.s,
        mass: r.m,
        rotary: r.rho * r.i,
    };
    let n = 2 * (epb + 1);
    let mut k = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut m = k.clone();
    let (ke, me) = (e.stiffness(), e.mass_matrix());
    for el in 0..epb {
        for i in 0..4 {
            for j in 0..4 {
                k[(2 * el + i, 2 * el + j)] += ke[i][j];
                m[(2 * el + i, 2 * el + j)] += me[i][j];
            }
        }
    }
    let keep: Vec<usize> = (0..n).filter(|&i| i != 0 && i != n - 2).collect();
    let k = k.select_rows(&keep).select_columns(&keep);
    let m = m.select_rows(&keep).select_columns(&keep);
    let li = m.cholesky().unwrap().l().try_inverse().unwrap();
    let a = &li * k * li.transpose();
    let a = (&a + a.transpose()) * 0.5;
    a.symmetric_eigenvalues().min().sqrt() / (2.0 * PI)
}

/// Frequency of the largest `|G|` in `[f0, f1]` (grid + parabolic refinement), Hz.
fn peak_hz(g: impl Fn(f64) -> f64, f0: f64, f1: f64, n: usize) -> f64 {
    let fs: Vec<f64> = (0..=n)
        .map(|k| f0 + (f1 - f0) * k as f64 / n as f64)
        .collect();
    let v: Vec<f64> = fs.iter().map(|&f| g(f)).collect();
    let k = (1..n).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
    let h = fs[1] - fs[0];
    let den = v[k - 1] - 2.0 * v[k] + v[k + 1];
    fs[k] + 0.5 * h * (v[k - 1] - v[k + 1]) / den
}

#[test]
fn pinned_pinned_mesh_convergence() {
    let t = Track::paper();
    let exact = crate::model::beam::Beam::new(&t.rail).pinned_pinned_span_hz(D);
    eprintln!("\npinned-pinned span {D} m: exact Timoshenko {exact:.3} Hz");
    eprintln!(" el/bay  span f Hz  rel error | track peak of |G(mid-span)| Hz");
    let p = PeriodicTrack::new(&t);
    let nb = 140;
    let x = mid_span(nb);
    // Peak of the point receptance at mid-span on the infinite track.
    let peak_exact = peak_hz(
        |f| p.point(2.0 * PI * f, x).unwrap().norm(),
        1055.0,
        1095.0,
        40,
    );
    eprintln!(" periodic (exact) track peak: {peak_exact:.3} Hz");
    let mut span_err = Vec::new();
    let mut peak_err = Vec::new();
    for epb in [4, 8, 12, 20, 40] {
        let fs = fe_pinned_span_hz(&t, epb);
        let m = model(nb, epb, 1.0);
        let pk = peak_hz(
            |f| m.harmonic_response(2.0 * PI * f, x, &[x]).unwrap()[0].norm(),
            1055.0,
            1095.0,
            40,
        );
        eprintln!(
            " {epb:6} {fs:10.3} {:10.2e} | {pk:9.3} ({:+.3} Hz)",
            fs / exact - 1.0,
            pk - peak_exact
        );
        span_err.push(fs / exact - 1.0);
        peak_err.push((pk - peak_exact).abs());
    }
    // The element is stiff (errors > 0) and converges like h^2 (constant shear strain per element).
    for w in span_err.windows(2) {
        assert!(w[0] > 0.0 && w[1] < w[0], "{span_err:?}");
    }
    let order = (span_err[3] / span_err[4]).log2();
    assert!((1.8..2.3).contains(&order), "order {order}");
    assert!(
        peak_err.windows(2).all(|w| w[1] < w[0] || w[1] < 0.05),
        "{peak_err:?}"
    );
    assert!(peak_err[4] < 0.2, "{peak_err:?}");
}

#[test]
fn end_reflections_are_negligible_in_the_measuring_zone() {
    // Frequency domain: the response along the measuring zone on 100 and on 180 bays.
    let probe = |nb: usize, f: f64| -> Vec<Complex64> {
        let m = model(nb, 12, 1.0);
        let x0 = mid_span(nb);
        let xs: Vec<f64> = (0..10).map(|k| x0 - 2.7 + 0.6 * k as f64).collect();
        m.harmonic_response(2.0 * PI * f, x0, &xs).unwrap()
    };
    eprintln!(
        "\nreflection (100 vs 180 bays, max over 6 m of the zone, relative to the point response):"
    );
    for f in [
        50.0, 300.0, 900.0, 1040.0, 1067.0, 1074.0, 1100.0, 1500.0, 3000.0,
    ] {
        let (a, b) = (probe(100, f), probe(180, f));
        let e = a
            .iter()
            .zip(&b)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max)
            / b[4].norm();
        eprintln!(" {f:6} Hz: {e:.2e}");
        let tol = if (1000.0..1090.0).contains(&f) {
            0.012
        } else {
            1e-3
        };
        assert!(e < tol, "{f} Hz: {e}");
    }
    // Time domain: two 1067 Hz loads 1.8 m apart moving at 20 m/s (the paper's scenario).
    let f = 1067.0;
    let dt = 1.0 / (f * 40.0);
    // Long enough for waves to reach the ends and come back (slow near pinned-pinned).
    let n_steps = (0.2 / dt) as usize;
    let run = |nb: usize| {
        let m = model(nb, 12, dt);
        let a = m.measuring_zone_m().0 + 0.1;
        m.run_moving_loads(
            20.0,
            &[a + 1.8, a],
            |_, t| (2.0 * PI * f * t).cos(),
            n_steps,
        )
        .unwrap()
    };
    let (short, long) = (run(110), run(150));
    let peak = long
        .w_m
        .iter()
        .flatten()
        .fold(0.0_f64, |m, w| m.max(w.abs()));
    let diff = short
        .w_m
        .iter()
        .zip(&long.w_m)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(a, b)| (a - b).abs()))
        .fold(0.0, f64::max);
    eprintln!(
        " moving loads at 1067 Hz, 110 vs 150 bays: max |dw| / max |w| = {:.2e}",
        diff / peak
    );
    assert!(diff < 0.01 * peak, "{diff} vs {peak}");
}

#[test]
fn slow_moving_constant_load_follows_the_static_deflection() {
    let t = Track::paper();
    let p = PeriodicTrack::new(&t);
    let dt = 2e-5;
    let mut cfg = FeConfig::new(60, 10, dt);
    cfg.margin_bays = 20;
    let m = FeModel::new(&t, &cfg).unwrap();
    let a = 30.0 * D;
    let v = 5.0;
    let n_steps = (2.0 * D / v / dt) as usize;
    let q = 50e3;
    let run = m.run_moving_loads(v, &[a], |_, _| q, n_steps).unwrap();
    let mut worst: f64 = 0.0;
    for (k, (x, w)) in run.x_m.iter().zip(&run.w_m).enumerate().step_by(500) {
        let g = p.point(0.0, x[0]).unwrap().re * q;
        worst = worst.max((w[0] - g).abs() / g.abs());
        assert!((run.t_s[k] - k as f64 * dt).abs() < 1e-12);
    }
    eprintln!("moving 50 kN at {v} m/s: max deviation from static {worst:.2e}");
    assert!(worst < 5e-3, "{worst}");
    // The deflection varies with the position in the bay (stiffer above sleepers).
    let ws: Vec<f64> = run.w_m.iter().map(|w| w[0]).collect();
    let (lo, hi) = ws
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &w| (l.min(w), h.max(w)));
    assert!(hi > lo * 1.01, "{lo} {hi}");
}

#[test]
fn bad_settings_and_inputs_are_errors() {
    let t = Track::paper();
    let field = |c: FeConfig| match FeModel::new(&t, &c) {
        Err(FeError::Config { field, .. }) => field,
        other => panic!("{other:?}"),
    };
    assert_eq!(field(FeConfig::new(40, 10, 0.0)), "dt_s");
    assert_eq!(field(FeConfig::new(40, 10, -1e-5)), "dt_s");
    assert_eq!(field(FeConfig::new(40, 10, f64::NAN)), "dt_s");
    assert_eq!(field(FeConfig::new(40, 0, 1e-5)), "elements_per_bay");
    assert_eq!(field(FeConfig::new(0, 10, 1e-5)), "n_bays");
    let mut c = FeConfig::new(40, 10, 1e-5);
    c.margin_bays = 20;
    assert_eq!(field(c.clone()), "margin_bays");
    c.margin_bays = 5;
    c.absorber_rate_per_s = f64::INFINITY;
    assert_eq!(field(c), "absorber_rate_per_s");

    let mut lossy = Track::paper();
    lossy.support.eta = 0.1;
    assert!(matches!(
        FeModel::new(&lossy, &FeConfig::new(40, 4, 1e-5)),
        Err(FeError::Unsupported(_))
    ));
    let mut lossy_pad = Track::paper();
    lossy_pad.support.pad.eta = Some(0.25);
    assert!(matches!(
        FeModel::new(&lossy_pad, &FeConfig::new(40, 4, 1e-5)),
        Err(FeError::Unsupported(_))
    ));
    let mut bad = Track::paper();
    bad.support.pad.kr = -1.0;
    assert!(matches!(
        FeModel::new(&bad, &FeConfig::new(40, 4, 1e-5)),
        Err(FeError::Track(_))
    ));

    let m = model(40, 4, 1e-4);
    let (z0, z1) = m.measuring_zone_m();
    assert!(z0 > 0.0 && z1 < m.length_m());
    // A load that would leave the measuring zone during the run.
    let e = m
        .run_moving_loads(80.0, &[z1 - 0.1], |_, _| 1.0, 1000)
        .unwrap_err();
    assert!(
        matches!(e, FeError::OutsideMeasuringZone { load: 0, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("measuring zone"));
    let e = m
        .run_moving_loads(0.0, &[z0 - 0.1], |_, _| 1.0, 10)
        .unwrap_err();
    assert!(matches!(e, FeError::OutsideMeasuringZone { .. }));
    assert!(matches!(
        m.run_moving_loads(f64::NAN, &[z0 + 1.0], |_, _| 1.0, 10),
        Err(FeError::BadInput(_))
    ));
    assert!(matches!(
        m.run_moving_loads(
            1.0,
            &[z0 + 1.0],
            |_, t| if t > 3e-4 { f64::NAN } else { 1.0 },
            10
        ),
        Err(FeError::BadInput(_))
    ));
    assert!(matches!(
        m.static_deflection(-1.0, 3.0),
        Err(FeError::OffRail { .. })
    ));
    assert!(matches!(
        m.harmonic_response(1.0, 3.0, &[1e9]),
        Err(FeError::OffRail { .. })
    ));
    assert!(
        m.harmonic_steady_state(12.0, -5.0, &[12.0], 0.0, 0.1, 10)
            .is_err()
    );
}

#[test]
fn run_records_every_step() {
    let m = model(40, 4, 1e-4);
    let a = m.measuring_zone_m().0 + 0.1;
    let run = m
        .run_moving_loads(
            10.0,
            &[a, a + 1.0],
            |i, t| 1e3 * (i + 1) as f64 * (1.0 + t),
            20,
        )
        .unwrap();
    assert_eq!(run.t_s.len(), 21);
    assert_eq!(
        run.x_m[20],
        vec![a + 10.0 * 20.0 * 1e-4, a + 1.0 + 10.0 * 20.0 * 1e-4]
    );
    assert_eq!(run.force_n[0], vec![1e3, 2e3]);
    // Static start: w at t = 0 is the static deflection under both loads.
    let w0 =
        1e3 * m.static_deflection(a, a).unwrap() + 2e3 * m.static_deflection(a + 1.0, a).unwrap();
    assert!(
        (run.w_m[0][0] - w0).abs() < 1e-9 * w0.abs(),
        "{} vs {w0}",
        run.w_m[0][0]
    );
}

/// Cost of a paper-track moving-load run (release: `cargo test --release -p railgreen-precompute fe_run_time -- --ignored --nocapture`).
#[test]
#[ignore]
fn fe_run_time_per_simulated_second() {
    let t = Track::paper();
    let f = 1067.0;
    let dt = 1.0 / (f * 64.0);
    for (nb, epb) in [(60, 20), (110, 20), (110, 40)] {
        let mut cfg = FeConfig::new(nb, epb, dt);
        cfg.margin_bays = cfg.margin_bays.min(nb / 2 - 5);
        let t0 = std::time::Instant::now();
        let m = FeModel::new(&t, &cfg).unwrap();
        let build = t0.elapsed().as_secs_f64();
        let a = m.measuring_zone_m().0 + 0.1;
        let n_steps = 10_000;
        let t0 = std::time::Instant::now();
        let run = m
            .run_moving_loads(
                20.0,
                &[a + 1.8, a],
                |_, t| (2.0 * PI * f * t).cos(),
                n_steps,
            )
            .unwrap();
        let el = t0.elapsed().as_secs_f64();
        let (l, mc) = m.sparsity();
        eprintln!(
            "{nb} bays x {epb} el/bay: {} DOFs, nnz(L) {l}, nnz([M,C]) {mc}; build {build:.3} s; \
             {:.1} us/step, {:.2} s per simulated second (dt = {dt:.3e} s); w0 = {:.3e}",
            m.n_dofs(),
            el / n_steps as f64 * 1e6,
            el / (n_steps as f64 * dt),
            run.w_m[n_steps][0]
        );
    }
}
