//! Wheel–rail coupling: the table kernel's (`railgreen interact`) against the FE track with the same wheels, Hertz contact and roughness.
//!
//! Paper track, the paper's two wheels 1.8 m apart, default wheels (600 kg,
//! 75 kN, C = 9.43e10 N/m^1.5), a table built as `precompute` builds it
//! (accuracy 1e-2, modal tail, dt = 1/(16·1067 Hz)). Both start with the
//! wheels at rest, the FE track in static equilibrium, the kernel's in the
//! moving steady state of the static loads; neither is the periodic steady
//! state of wheels rolling over sleepers (at 80 m/s the sleeper passing
//! makes ±3 kN), so both ring at first, differently: the comparison starts
//! after [`SETTLE_S`], and the roughness's features lie beyond. The measure is the
//! RMS of the contact-force difference over the RMS of the FE force's
//! dynamic part (force minus its mean) — the static load alone would make
//! any two models agree.

use railgreen_precompute::Track;
use railgreen_precompute::model::roughness::Roughness;
use railgreen_precompute::model::wheel::default_wheel;
use railgreen_precompute::run::interact::run_coupled;
use railgreen_precompute::table::scenario::Scenario;
use railgreen_precompute::verify::fe::{FeConfig, FeModel};
use railgreen_tests::{Built, build, order};

/// Table of the paper's two loads at `speed`, as `precompute --accuracy 1e-2 --samples-per-period SPP`.
fn table_spp(speed: f64, spp: f64) -> &'static Built {
    let mut s = Scenario::paper(speed);
    s.accuracy = 1e-2;
    s.samples_per_period = Some(spp);
    build(&Track::paper(), &s)
}

/// The CI size: 16 steps per period of 1067 Hz.
fn table(speed: f64) -> &'static Built {
    table_spp(speed, 16.0)
}

/// Start of the comparison window, s: the start transients (wheels bouncing on the track
/// at about 70 Hz) have died out.
const SETTLE_S: f64 = 0.1;

/// Kernel vs FE contact forces over `[SETTLE_S, duration]`.
struct Outcome {
    /// RMS(P_kernel − P_FE) / RMS(P_FE − mean) per wheel.
    err: Vec<f64>,
    /// RMS of the FE force's dynamic part per wheel, N.
    dynamic_n: Vec<f64>,
    /// Steps out of contact per wheel: kernel, FE.
    lost: Vec<(usize, usize)>,
    /// The FE's contact forces over the window per wheel, N.
    fe_n: Vec<Vec<f64>>,
    /// The kernel's contact forces over the window per wheel, N.
    kernel_n: Vec<Vec<f64>>,
}

fn compare(built: &Built, rough: &Roughness, epb: usize, r: usize, duration: f64) -> Outcome {
    let table = built.bytes.table().unwrap();
    let (dt, v) = (table.dt_s(), table.speed_m_per_s());
    let a: Vec<f64> = table.load_positions_m().collect();
    let steps = (duration / dt).round() as usize;
    let wheels = vec![default_wheel(); a.len()];
    let kernel = run_coupled(&table, &wheels, &|x| rough.at_m(x), steps).unwrap();
    let run_m = a[a.len() - 1] + v * duration + 0.6;
    let cfg = FeConfig::new(FeConfig::bays_for_run(run_m, 0.6), epb, dt / r as f64);
    let model = FeModel::new(&Track::paper(), &cfg).unwrap();
    let x0 = model.measuring_zone_m().0;
    let xs: Vec<f64> = a.iter().map(|ai| x0 + ai).collect();
    let fe = model
        .run_coupled(v, &xs, &wheels, &|x| rough.at_m(x - x0), steps * r)
        .unwrap();
    let n0 = (SETTLE_S / dt).round() as usize;
    let mut out = Outcome {
        err: vec![],
        dynamic_n: vec![],
        lost: vec![],
        fe_n: vec![],
        kernel_n: vec![],
    };
    for k in 0..a.len() {
        let pf: Vec<f64> = (n0..=steps).map(|n| fe.force_n[n * r][k]).collect();
        let pk: Vec<f64> = (n0..=steps)
            .map(|n| kernel.samples[n][k].contact_force_n)
            .collect();
        let mean = pf.iter().sum::<f64>() / pf.len() as f64;
        let dynamic = (pf.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / pf.len() as f64).sqrt();
        let diff = (pf
            .iter()
            .zip(&pk)
            .map(|(f, k)| (f - k).powi(2))
            .sum::<f64>()
            / pf.len() as f64)
            .sqrt();
        out.err.push(diff / dynamic);
        out.dynamic_n.push(dynamic);
        out.lost.push((
            pk.iter().filter(|p| **p == 0.0).count(),
            pf.iter().filter(|p| **p == 0.0).count(),
        ));
        out.fe_n.push(pf);
        out.kernel_n.push(pk);
    }
    eprintln!(
        "  {epb} el/bay, dt/{r}: err {:?}, dynamic RMS {:?} N, steps out of contact (kernel, FE) {:?}",
        out.err
            .iter()
            .map(|e| format!("{e:.3e}"))
            .collect::<Vec<_>>(),
        out.dynamic_n
            .iter()
            .map(|e| format!("{e:.0}"))
            .collect::<Vec<_>>(),
        out.lost
    );
    out
}

/// RMS of `a − b`.
fn rms_diff(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

/// The FE at each (elements per bay, dt divisor) of `levels`, each twice as fine as the last:
/// returns the finest outcome. A refinement may not move the FE away from the kernel by more
/// than 10 % (once the FE has converged the difference is the kernel's own error and stays
/// flat); with three levels or more the FE's own convergence order (from the differences
/// between successive levels) is printed beside the kernel−FE one.
fn converging_over(
    built: &Built,
    rough: &Roughness,
    duration: f64,
    levels: &[(usize, usize)],
) -> Outcome {
    let mut runs: Vec<Outcome> = Vec::new();
    for &(epb, r) in levels {
        let next = compare(built, rough, epb, r, duration);
        if let Some(prev) = runs.last() {
            for k in 0..next.err.len() {
                eprintln!(
                    "  wheel {k}: observed order of kernel − FE {:.2}",
                    order(prev.err[k], next.err[k], 2.0)
                );
                assert!(
                    next.err[k] < 1.1 * prev.err[k],
                    "{:?} vs {:?}",
                    next.err,
                    prev.err
                );
            }
        }
        runs.push(next);
    }
    for w in runs.windows(3) {
        for k in 0..w[0].err.len() {
            let (d1, d2) = (
                rms_diff(&w[0].fe_n[k], &w[1].fe_n[k]),
                rms_diff(&w[1].fe_n[k], &w[2].fe_n[k]),
            );
            // Richardson: FE_∞ ≈ FE_fine + (FE_fine − FE_mid)/(2^p − 1), p the FE's order.
            let p = order(d1, d2, 2.0).clamp(0.5, 2.0);
            let extrapolated: Vec<f64> = w[2].fe_n[k]
                .iter()
                .zip(&w[1].fe_n[k])
                .map(|(f, m)| f + (f - m) / (2f64.powf(p) - 1.0))
                .collect();
            eprintln!(
                "  wheel {k}: FE self-convergence: level changes {:.3e}, {:.3e} of the dynamic \
                 part, order {:.2}; kernel vs the extrapolated FE {:.3e}",
                d1 / w[2].dynamic_n[k],
                d2 / w[2].dynamic_n[k],
                order(d1, d2, 2.0),
                rms_diff(&w[2].kernel_n[k], &extrapolated) / w[2].dynamic_n[k]
            );
        }
    }
    runs.pop().unwrap()
}

/// The CI levels: (5 el/bay, dt), (10 el/bay, dt/2).
fn converging(built: &Built, rough: &Roughness, duration: f64) -> Outcome {
    converging_over(built, rough, duration, &[(5, 1), (10, 2)])
}

/// The ISO 3095 random profile of `seed` without the bands shorter than 4 steps of travel.
fn random(seed: u64, built: &Built) -> Roughness {
    let Roughness::Random(mut p) =
        Roughness::parse(&format!("random:spectrum=iso3095,seed={seed}")).unwrap()
    else {
        unreachable!()
    };
    p.keep_longer_than(4.0 * built.report.speed_m_per_s * built.report.dt_s);
    Roughness::Random(p)
}

fn dip(depth_m: f64, at_m: f64) -> Roughness {
    Roughness::Dip {
        depth_m,
        length_m: 0.3,
        at_m,
    }
}

#[test]
fn dip_at_20_and_80_m_per_s() {
    for (v, at, duration) in [(20.0, 4.0, 0.26), (80.0, 10.0, 0.16)] {
        let built = table(v);
        eprintln!("0.2 mm × 0.3 m dip at {at} m, {v} m/s ({})", built.report);
        let fine = converging(built, &dip(2e-4, at), duration);
        for e in &fine.err {
            assert!(*e < 0.05, "{:?}", fine.err);
        }
    }
}

#[test]
fn random_roughness_at_20_m_per_s() {
    let built = table(20.0);
    eprintln!(
        "ISO 3095 random roughness, seed 1, 20 m/s ({})",
        built.report
    );
    let fine = converging(built, &random(1, built), 0.2);
    for e in &fine.err {
        assert!(*e < 0.05, "{:?}", fine.err);
    }
}

#[test]
fn loss_of_contact_at_80_m_per_s() {
    let built = table(80.0);
    eprintln!("1 mm × 0.3 m dip at 10 m, 80 m/s ({})", built.report);
    let fine = converging(built, &dip(1e-3, 10.0), 0.16);
    for (k, (lk, lf)) in fine.lost.iter().enumerate() {
        assert!(
            *lk > 0 && *lf > 0,
            "wheel {k} must leave the rail: {:?}",
            fine.lost
        );
        assert!(lk.abs_diff(*lf) <= 2 + lf / 20, "{:?}", fine.lost);
    }
    for e in &fine.err {
        assert!(*e < 0.05, "{:?}", fine.err);
    }
}

/// Full size: the paper's dt (32 steps per period of 1067 Hz), FE at 5, 10 and 20 elements per
/// bay with dt, dt/2 and dt/4; the finest within 2 % of the force's dynamic part.
macro_rules! full_size {
    ($($name:ident: $v:expr, $rough:expr, $duration:expr;)*) => {$(
        #[test]
        #[ignore = "full size: FE up to 20 elements per bay at dt/4, minutes"]
        fn $name() {
            let built = table_spp($v, 32.0);
            let rough: Roughness = $rough(&built);
            eprintln!("{} at {} m/s ({})", stringify!($name), $v, built.report);
            let fine = converging_over(&built, &rough, $duration, &[(5, 1), (10, 2), (20, 4)]);
            for e in &fine.err {
                assert!(*e < 0.02, "{:?}", fine.err);
            }
        }
    )*};
}

full_size! {
    full_size_dip_v20: 20.0, |_: &Built| dip(2e-4, 4.0), 0.26;
    full_size_dip_v80: 80.0, |_: &Built| dip(2e-4, 10.0), 0.16;
    full_size_random_v20: 20.0, |b: &Built| random(1, b), 0.2;
    full_size_random_v80: 80.0, |b: &Built| random(1, b), 0.16;
    full_size_loss_of_contact_v80: 80.0, |_: &Built| dip(1e-3, 10.0), 0.16;
}

/// Complex amplitude at `f_hz` of `p` (sampled every `dt` from step `n0`) minus its mean.
fn amplitude_at(p: &[f64], n0: usize, dt: f64, f_hz: f64) -> num_complex::Complex64 {
    let mean = p[n0..].iter().sum::<f64>() / (p.len() - n0) as f64;
    let sum: num_complex::Complex64 = p[n0..]
        .iter()
        .enumerate()
        .map(|(j, x)| {
            let t = (n0 + j) as f64 * dt;
            (x - mean)
                * num_complex::Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * f_hz * t)
        })
        .sum();
    sum * (2.0 / (p.len() - n0) as f64)
}

/// Linear limit: one wheel over a 1 µm harmonic roughness (δ0 ≈ 86 µm, so the contact is
/// linear), 20 m/s, 100, 300 and 700 Hz. The roughness's part of the force (the run minus the
/// run on a smooth rail) at f = V/λ must be the linear prediction
/// `P̃ = −r̃ / (α_wheel + α_contact + ᾱ_rail)` with `α_wheel = −1/(m ω²)`, `α_contact = 1/k_H`
/// and `ᾱ_rail` the periodic solver's point receptance averaged over the bay, for the kernel's
/// coupling and for the FE's (10 el/bay, dt/2), up to the second-order term the bay mean
/// leaves out (the receptance varies over the bay by the printed spread).
#[test]
fn small_roughness_follows_the_linear_receptance_prediction() {
    use railgreen_precompute::receptance::{Method, solver};
    let mut s = Scenario::paper(20.0);
    s.load_positions_m = vec![0.0];
    s.accuracy = 1e-2;
    s.samples_per_period = Some(16.0);
    let built = build(&Track::paper(), &s);
    let table = built.bytes.table().unwrap();
    let (dt, v) = (table.dt_s(), table.speed_m_per_s());
    let wheel = default_wheel();
    let (m, k_h) = (
        f64::from(wheel.unsprung_mass_kg),
        f64::from(wheel.contact_stiffness_n_per_m()),
    );
    let rail = solver(&Track::paper(), Method::Periodic);
    let (amp, duration, n0) = (1e-6, 0.4, (0.1 / dt) as usize);
    let steps = (duration / dt) as usize;
    let cfg = FeConfig::new(
        FeConfig::bays_for_run(v * duration + 0.6, 0.6),
        10,
        dt / 2.0,
    );
    let model = FeModel::new(&Track::paper(), &cfg).unwrap();
    let x0 = model.measuring_zone_m().0;
    let kernel_force = |r: &dyn Fn(f64) -> f64| -> Vec<f64> {
        let run = run_coupled(&table, &[wheel], r, steps).unwrap();
        run.samples.iter().map(|s| s[0].contact_force_n).collect()
    };
    let fe_force = |r: &dyn Fn(f64) -> f64| -> Vec<f64> {
        let run = model
            .run_coupled(v, &[x0], &[wheel], &|x| r(x - x0), 2 * steps)
            .unwrap();
        run.force_n.iter().map(|p| p[0]).collect()
    };
    let minus =
        |a: Vec<f64>, b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(a, b)| a - b).collect() };
    // The runs on a smooth rail, which every frequency's force is taken against.
    let smooth = |_: f64| 0.0;
    let (smooth_k, smooth_f) = (kernel_force(&smooth), fe_force(&smooth));
    for f in [100.0, 300.0, 700.0] {
        let omega = 2.0 * std::f64::consts::PI * f;
        let rough = Roughness::Harmonic {
            wavelength_m: v / f,
            amplitude_m: amp,
        };
        let bay_mean = (0..16)
            .map(|j| rail.point(omega, 0.6 * (j as f64 + 0.5) / 16.0).unwrap())
            .sum::<num_complex::Complex64>()
            / 16.0;
        // r(t) = A sin(ωt) = Re(−iA e^{iωt})
        let r_hat = num_complex::Complex64::new(0.0, -amp);
        let predicted = -r_hat / (-1.0 / (m * omega * omega) + 1.0 / k_h + bay_mean);
        // The roughness's part of the force: minus the run on a smooth rail (the static
        // load's sleeper-passing harmonics, exactly, as the contact is linear here).
        let pk = minus(kernel_force(&|x| rough.at_m(x)), &smooth_k);
        let pf = minus(fe_force(&|x| rough.at_m(x)), &smooth_f);
        let spread = (0..16)
            .map(|j| (rail.point(omega, 0.6 * (j as f64 + 0.5) / 16.0).unwrap() - bay_mean).norm())
            .fold(0.0, f64::max)
            / bay_mean.norm();
        eprintln!("  point receptance over the bay: ±{spread:.1e} of its mean");
        let got_k = amplitude_at(&pk, n0, dt, f);
        let got_f = amplitude_at(&pf, 2 * n0, dt / 2.0, f);
        let (ek, ef) = (
            (got_k - predicted).norm() / predicted.norm(),
            (got_f - predicted).norm() / predicted.norm(),
        );
        eprintln!(
            "{f} Hz: |P̃| predicted {:.2} N, kernel {:.2} N (rel. {ek:.2e}), FE {:.2} N (rel. {ef:.2e})",
            predicted.norm(),
            got_k.norm(),
            got_f.norm()
        );
        // The bay-mean prediction leaves out the receptance's variation over the bay, a
        // second-order term: ~spread².
        let bound = 0.01 + spread * spread;
        assert!(
            ek < bound && ef < bound,
            "{f} Hz: {ek:e}, {ef:e} (bound {bound:e})"
        );
        // the two couplings agree with each other far closer than with the approximate theory
        let between = (got_k - got_f).norm() / got_f.norm();
        assert!(between < 5e-3, "{f} Hz: kernel vs FE {between:e}");
    }
}
