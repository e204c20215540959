//! The onboard estimator in a closed loop: `interact` with a known roughness → wheel accelerations + sensor noise and bias → `estimate` → against the truth.
//!
//! Paper track, two default wheels 1.8 m apart, ISO 3095 random roughness
//! (seed 2, bands down to 4·V·dt), the table as `precompute --accuracy 1e-2`
//! builds it. The accelerometers get white Gaussian noise at 40 dB SNR (RMS
//! 1 % of each wheel's acceleration RMS; seeded) and a constant bias
//! (+0.5 and −0.3 m/s²). Measured over the run after 0.2 s: the contact
//! force error against the force's dynamic part (the force minus its mean)
//! and the roughness's one-third-octave band levels against the truth's.
//! Measured from the start, per step: the force error and the roughness
//! error against the estimator's high-pass run on the true roughness from
//! 1 s before the start (the state a wheel already rolling would have, which
//! the estimator, started at rest, does not know); on the kernel's truth the
//! start-up must be over by the estimator's stated start-up time.

use railgreen_core::EstimatorConfig;
use railgreen_precompute::Track;
use railgreen_precompute::model::roughness::{Roughness, third_octave_levels};
use railgreen_precompute::model::wheel::default_wheel;
use railgreen_precompute::run::estimate::run_estimator;
use railgreen_precompute::run::interact::run_coupled;
use railgreen_precompute::table::scenario::Scenario;
use railgreen_tests::build;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr_free::gaussian;

/// A standard normal sample from two uniform ones (Box–Muller), so no extra crate is needed.
mod rand_distr_free {
    use rand::Rng;
    pub fn gaussian(rng: &mut impl Rng) -> f64 {
        let u: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
        let v: f64 = rng.random::<f64>();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Errors of one closed loop.
struct Loop {
    /// RMS(P̂ − P) / RMS(P − mean P) per wheel.
    force: Vec<f64>,
    /// `(band centre m, estimated − true level dB)` per wheel.
    bands: Vec<Vec<(f64, f64)>>,
    /// Per step and wheel: P̂ − P (N) and r̂ − H·r (m), H the estimator's high-pass run on the
    /// true roughness from 1 s before t_0.
    startup: Vec<[[f64; 2]; 2]>,
    /// Time step, s.
    dt_s: f64,
    /// The estimator's first valid row (`EstimateRun::settled_from_row`).
    settled_from_row: usize,
}

/// `b(z)/a(z)` of the bilinear transform (s = 2/h·(1 − z⁻¹)/(1 + z⁻¹)) of the high-pass
/// `s²/(s² + c s + k)`.
fn bilinear_highpass2(c: f64, k: f64, h: f64) -> ([f64; 3], [f64; 3]) {
    let q = 2.0 / h;
    let a0 = q * q + c * q + k;
    (
        [q * q / a0, -2.0 * q * q / a0, q * q / a0],
        [1.0, (2.0 * k - 2.0 * q * q) / a0, (q * q - c * q + k) / a0],
    )
}

/// `x` through the direct-form filter `b/a`.
fn filtered(x: &[f64], (b, a): ([f64; 3], [f64; 3])) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    for n in 0..x.len() {
        let at = |v: &[f64], j: usize| if n >= j { v[n - j] } else { 0.0 };
        y[n] =
            b[0] * x[n] + b[1] * at(x, 1) + b[2] * at(x, 2) - a[1] * at(&y, 1) - a[2] * at(&y, 2);
    }
    y
}

/// `b(z)/a(z)` of the bilinear transform of the first-order high-pass `s/(s + ω)` (as a
/// second-order section).
fn bilinear_highpass1(w: f64, h: f64) -> ([f64; 3], [f64; 3]) {
    let q = 2.0 / h;
    (
        [q / (q + w), -q / (q + w), 0.0],
        [1.0, (w - q) / (q + w), 0.0],
    )
}

/// The estimator's roughness high-pass at `f_c` Hz on `x` sampled every `h` s: the third-order
/// Butterworth `s³/((s + ω)(s² + ω s + ω²))`.
fn roughness_highpass(x: &[f64], f_c: f64, h: f64) -> Vec<f64> {
    let w = std::f64::consts::TAU * f_c;
    let first = filtered(x, bilinear_highpass1(w, h));
    filtered(&first, bilinear_highpass2(w, w * w, h))
}

/// Where the truth comes from: the table kernel's coupling (`interact`), or the FE track with
/// the same wheels in Hertz contact (`FeModel::run_coupled`, 10 el/bay at dt/2): then the
/// estimator's track model (the table) is not the truth's.
#[derive(Clone, Copy, PartialEq)]
enum Truth {
    Kernel,
    Fe,
}

/// Per step from t_0 (the static start, the estimator's first step at the table's phase 0):
/// wheel accelerations, contact forces and roughness under each wheel.
type Record = (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<[f64; 2]>);

fn truth_fe(speed: f64, dt: f64, a: &[f64], rough: &Roughness, steps: usize) -> Record {
    use railgreen_precompute::verify::fe::{FeConfig, FeModel};
    let r = 2;
    let run_m = a[a.len() - 1] + speed * steps as f64 * dt + 1.2;
    let cfg = FeConfig::new(FeConfig::bays_for_run(run_m, 0.6), 10, dt / r as f64);
    let model = FeModel::new(&Track::paper(), &cfg).unwrap();
    let x0 = model.measuring_zone_m().0;
    let xs: Vec<f64> = a.iter().map(|ai| x0 + ai).collect();
    let wheels = vec![default_wheel(); 2];
    let fe = model
        .run_coupled(speed, &xs, &wheels, &|x| rough.at_m(x - x0), steps * r)
        .unwrap();
    let at = |n: usize, v: &Vec<Vec<f64>>| [v[n * r][0], v[n * r][1]];
    let x = |n: usize, k: usize| a[k] + speed * n as f64 * dt;
    // the FE run's record n·r is t_n, from the static start t_0: the
    // estimator's row n (its first step stands at t_0)
    (
        (0..steps)
            .map(|n| at(n, &fe.wheel_acceleration_m_per_s2))
            .collect(),
        (0..steps).map(|n| at(n, &fe.force_n)).collect(),
        (0..steps)
            .map(|n| [rough.at_m(x(n, 0)), rough.at_m(x(n, 1))])
            .collect(),
    )
}

fn closed_loop(speed: f64, spp: f64, duration: f64, source: Truth) -> Loop {
    let mut s = Scenario::paper(speed);
    s.accuracy = 1e-2;
    s.samples_per_period = Some(spp);
    let built = build(&Track::paper(), &s);
    let table = built.bytes.table().unwrap();
    let dt = table.dt_s();
    let Roughness::Random(mut p) = Roughness::parse("random:spectrum=iso3095,seed=2").unwrap()
    else {
        unreachable!()
    };
    p.keep_longer_than(4.0 * speed * dt);
    let rough = Roughness::Random(p);
    let wheels = vec![default_wheel(); 2];
    let steps = (duration / dt).round() as usize;
    let (accel, force, roughness): Record = match source {
        Truth::Kernel => {
            let run = run_coupled(&table, &wheels, &|x| rough.at_m(x), steps).unwrap();
            let two = |f: &dyn Fn(&railgreen_precompute::run::interact::WheelSample) -> f64| {
                run.samples
                    .iter()
                    .map(|r| [f(&r[0]), f(&r[1])])
                    .collect::<Vec<_>>()
            };
            (
                two(&|s| s.wheel_acceleration_m_per_s2),
                two(&|s| s.contact_force_n),
                two(&|s| s.roughness_m),
            )
        }
        Truth::Fe => {
            let a: Vec<f64> = table.load_positions_m().collect();
            truth_fe(speed, dt, &a, &rough, steps)
        }
    };

    let mut rng = ChaCha8Rng::seed_from_u64(40);
    let bias = [0.5, -0.3];
    let rms =
        |k: usize| (accel.iter().map(|r| r[k].powi(2)).sum::<f64>() / accel.len() as f64).sqrt();
    let sigma = [0.01 * rms(0), 0.01 * rms(1)];
    let measured: Vec<Vec<f64>> = accel
        .iter()
        .map(|r| {
            (0..2)
                .map(|k| r[k] + bias[k] + sigma[k] * gaussian(&mut rng))
                .collect()
        })
        .collect();
    let config = EstimatorConfig::for_speed(speed as f32, 1.0);
    let est = run_estimator(&table, &wheels, config, &measured, None).unwrap();

    let n0 = (0.2 / dt) as usize;
    let a: Vec<f64> = table.load_positions_m().collect();
    let pre = (1.0 / dt).round() as usize;
    let reference: Vec<Vec<f64>> = (0..2)
        .map(|k| {
            let x: Vec<f64> = (0..pre + steps)
                .map(|i| rough.at_m(a[k] + speed * (i as f64 - pre as f64) * dt))
                .collect();
            let off = (0..steps)
                .map(|n| (x[pre + n] - roughness[n][k]).abs())
                .fold(0.0, f64::max);
            // the reference's row n is the truth's (and the estimator's) t_n
            assert!(
                off < 1e-9,
                "wheel {k}: the reference is {off:e} m off the truth"
            );
            roughness_highpass(&x, f64::from(config.highpass_hz), dt)[pre..].to_vec()
        })
        .collect();
    let startup = (0..steps)
        .map(|n| {
            let e = |k: usize| {
                [
                    est.contact_force_n[n][k] - force[n][k],
                    est.roughness_m[n][k] - reference[k][n],
                ]
            };
            [e(0), e(1)]
        })
        .collect();
    let mut out = Loop {
        force: vec![],
        bands: vec![],
        startup,
        dt_s: dt,
        settled_from_row: est.settled_from_row,
    };
    for k in 0..2 {
        let p: Vec<f64> = force[n0..].iter().map(|r| r[k]).collect();
        let p_hat: Vec<f64> = est.contact_force_n[n0..].iter().map(|r| r[k]).collect();
        let mean = p.iter().sum::<f64>() / p.len() as f64;
        let dynamic = (p.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / p.len() as f64).sqrt();
        let err = (p
            .iter()
            .zip(&p_hat)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / p.len() as f64)
            .sqrt();
        out.force.push(err / dynamic);
        let r: Vec<f64> = roughness[n0..].iter().map(|r| r[k]).collect();
        let r_hat: Vec<f64> = est.roughness_m[n0..].iter().map(|r| r[k]).collect();
        let spacing = speed * dt;
        // bands 50 cm (b = 3) .. 1 cm (b = 20)
        let (lt, le) = (
            third_octave_levels(&r, spacing, 3, 20),
            third_octave_levels(&r_hat, spacing, 3, 20),
        );
        out.bands
            .push(lt.iter().zip(&le).map(|(t, e)| (t.0, e.1 - t.1)).collect());
        eprintln!(
            "{speed} m/s, truth {}, wheel {k}: force error {:.3e} of the dynamic part ({dynamic:.0} N RMS), \
             band levels by wavelength:",
            if source == Truth::Fe { "FE" } else { "kernel" },
            err / dynamic
        );
        for (t, e) in lt.iter().zip(&le) {
            eprintln!(
                "    {:6.2} cm: true {:6.2} dB, estimated {:6.2} dB, {:+.2} dB",
                t.0 * 100.0,
                t.1,
                e.1,
                e.1 - t.1
            );
        }
    }
    out
}

/// Prints the start-up errors per window of time and the times after which the force error stays
/// within `force_n` and the roughness error within `rough_m`; returns those times (s) per wheel.
fn report_startup(l: &Loop, force_n: f64, rough_m: f64) -> Vec<(f64, f64)> {
    let marks_ms = [
        1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 50.0, 100.0, 150.0, 200.0, 300.0,
    ];
    let mut out = vec![];
    for k in 0..2 {
        let mut from = 0;
        for t in marks_ms {
            let to = ((t * 1e-3 / l.dt_s).round() as usize).min(l.startup.len());
            if to <= from {
                continue;
            }
            let w = &l.startup[from..to];
            let max = |j: usize| w.iter().map(|e| e[k][j].abs()).fold(0.0, f64::max);
            let rms =
                |j: usize| (w.iter().map(|e| e[k][j].powi(2)).sum::<f64>() / w.len() as f64).sqrt();
            eprintln!(
                "    wheel {k}, {:6.1} .. {t:5.0} ms: force error max {:8.1} N RMS {:8.1} N, roughness error max {:6.2} µm RMS {:6.2} µm",
                from as f64 * l.dt_s * 1e3,
                max(0),
                rms(0),
                max(1) * 1e6,
                rms(1) * 1e6
            );
            from = to;
        }
        let last = |j: usize, limit: f64| {
            l.startup
                .iter()
                .rposition(|e| e[k][j].abs() > limit)
                .map_or(0.0, |n| (n + 1) as f64 * l.dt_s)
        };
        let (tf, tr) = (last(0, force_n), last(1, rough_m));
        eprintln!(
            "    wheel {k}: force error within {force_n:.0} N from {:.1} ms, roughness error within {:.1} µm from {:.1} ms",
            tf * 1e3,
            rough_m * 1e6,
            tr * 1e3
        );
        out.push((tf, tr));
    }
    out
}

/// Asserts that the start-up is over by the estimator's own start-up time: from its first valid
/// row on, the force error stays within 1 % of the static load and the roughness error within
/// 1 µm (the noise keeps it within about 0.6 µm after the start).
fn check_settling(l: &Loop) {
    let q = f64::from(default_wheel().static_load_n);
    let stated = l.settled_from_row as f64 * l.dt_s;
    for (k, (force, rough)) in report_startup(l, 0.01 * q, 1e-6).into_iter().enumerate() {
        eprintln!(
            "    wheel {k}: the estimator's stated start-up {:.1} ms",
            stated * 1e3
        );
        assert!(
            force <= stated && rough <= stated,
            "wheel {k}: settled at {force} s (force), {rough} s (roughness), stated {stated} s"
        );
    }
}

/// Asserts the targets: force within 3 %, band levels within 1 dB over `band_m` (shortest, longest).
fn check(l: &Loop, band_m: (f64, f64)) {
    for (k, f) in l.force.iter().enumerate() {
        assert!(*f < 0.03, "wheel {k}: force error {f:e}");
    }
    for (k, bands) in l.bands.iter().enumerate() {
        for &(centre, d) in bands {
            if centre >= band_m.0 * 0.99 && centre <= band_m.1 * 1.01 {
                assert!(
                    d.abs() < 1.0,
                    "wheel {k}, {:.2} cm: {d:+.2} dB",
                    centre * 100.0
                );
            }
        }
    }
}

#[test]
fn closed_loop_20_m_per_s() {
    let l = closed_loop(20.0, 16.0, 2.0, Truth::Kernel);
    check_settling(&l);
    check(&l, (0.02, 0.25));
}

#[test]
fn closed_loop_80_m_per_s() {
    let l = closed_loop(80.0, 16.0, 1.0, Truth::Kernel);
    check_settling(&l);
    check(&l, (0.02, 0.25));
}

/// The truth from the FE track, the estimator on the table: the track model differs (the
/// table's 1 % and the FE's discretization), as it would on a real track.
#[test]
fn closed_loop_20_m_per_s_fe_truth() {
    let l = closed_loop(20.0, 16.0, 0.7, Truth::Fe);
    report_startup(&l, 750.0, 1e-6);
    check(&l, (0.02, 0.25));
}

#[test]
fn closed_loop_80_m_per_s_fe_truth() {
    let l = closed_loop(80.0, 16.0, 0.4, Truth::Fe);
    report_startup(&l, 750.0, 1e-6);
    check(&l, (0.02, 0.25));
}
