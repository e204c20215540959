//! Constant loads on a prefilled kernel vs the static (0 Hz) deflection of the frequency-domain
//! solver, superposed over the loads, at the table's stored phases.
//!
//! A prefilled kernel under constant loads gives the *moving*-load steady state truncated at
//! the memory T: `sum_l W(phase, l) Q`. It equals the static deflection only in the limit
//! V -> 0. The paper track's viscous support damping (pads, ballast, the subgrade's Maxwell
//! element) makes the deflection bowl lag behind a moving load, a first-order-in-V effect:
//! measured for the paper's two loads 0.06 %, 0.26 %, 0.47 % and 5.1 % at 0.25, 1, 2 and 20 m/s
//! (about 0.26 % per m/s; 2.2 % for one load at 20 m/s), independent of T beyond 0.1 s. So the static check is made at low speed, where the speed
//! effect is below the tolerance and first order in V is verified, and the 20 m/s
//! quasi-static deviation is checked against the independent FE model instead (which has the
//! same damping and must agree, while the static solution must not).

use railgreen_precompute::Track;
use railgreen_precompute::receptance::{PeriodicTrack, ReceptanceSolver};
use railgreen_precompute::verify::fe::{FeConfig, FeModel};
use railgreen_tests::{Built, build, kernel, positions, scenario};

/// Constant loads: 100 kN, 110 kN, ...
fn q(n: usize) -> Vec<f64> {
    (0..n).map(|i| 1e5 * (1.0 + 0.1 * i as f64)).collect()
}

/// Time step of every static table, s: 1 / 4267 (the loads at 20 m/s reach the next of 8 stored
/// phases every 16 steps). A much coarser dt (tens of ms, as a fixed steps-per-phase would give
/// at walking speed) costs the hat-pulse sum its exactness (band cut at 1 / dt, measured 1.7 %).
const DT: f64 = 0.6 / (8.0 * 16.0 * 20.0);

/// Steps between stored phases at `speed` with 8 phases and [`DT`].
fn per(speed: f64) -> usize {
    (0.6 / 8.0 / speed / DT).round() as usize
}

/// Table for `n` loads at `speed` (a divisor of 320 m/s so that the loads land on the 8 stored
/// phases exactly) and memory `memory` (s), dt = [`DT`].
fn table(n: usize, speed: f64, memory: f64, phases: usize) -> &'static Built {
    let dt = DT;
    let mut s = scenario(speed, &positions(n), 16.0, memory, phases);
    s.dt_s = Some(dt);
    build(&Track::paper(), &s)
}

/// Worst relative error of the prefilled kernel against the superposed static deflection over
/// the stored phases of one bay (every `per` steps).
fn static_error(built: &Built, per: usize) -> f64 {
    let t = Track::paper();
    let r = &built.report;
    let a = positions(r.n_loads);
    let q = q(r.n_loads);
    let steps = per * r.phases + 1;
    let (kr, _) = kernel(built, steps, Some(&q), &|k, _| q[k]);
    let p = PeriodicTrack::new(&t);
    let mut worst: f64 = 0.0;
    for step in (0..steps).step_by(per) {
        let phi = r.speed_m_per_s * step as f64 * r.dt_s;
        for (k, ak) in a.iter().enumerate() {
            let w_static: f64 = (0..a.len())
                .map(|i| q[i] * p.responses(0.0, a[i] + phi, &[ak + phi]).unwrap()[0][0].re)
                .sum();
            worst = worst.max((kr.w_m[step][k] - w_static).abs() / w_static.abs());
        }
    }
    eprintln!(
        "N={} V={} T={:.3} P={}: worst static error {worst:.3e}",
        r.n_loads, r.speed_m_per_s, r.memory_s, r.phases
    );
    worst
}

/// N = 1, 2, 4 loads at 0.25 m/s, T = 0.1 s, 8 phases: within 0.2 % (measured 0.048 %, 0.10 %,
/// 0.10 %). Budget: the memory truncation of the static sum at T = 0.1 s (0.04 %, the change
/// to T = 0.2 s), the speed effect at 0.25 m/s (0.06 %), the hat-sum quadrature; 2x margin.
#[test]
fn static_deflection_v025_t100ms_p8() {
    for n in [1, 2, 4] {
        let e = static_error(table(n, 0.25, 0.1, 8), per(0.25));
        assert!(e < 2e-3, "N={n}: {e}");
    }
}

/// The deviation from the static deflection is first order in V (viscous lag): halving the
/// speed 2 -> 1 m/s halves it (measured 0.47 % -> 0.26 %, ratio 1.83; asserted 1.6 .. 2.5; the
/// 0.04 % memory truncation at T = 0.1 s keeps it below 2), N = 2, T = 0.1 s, 8 phases.
#[test]
fn quasi_static_error_is_first_order_in_speed_n2_v2_v1() {
    let e1 = static_error(table(2, 2.0, 0.1, 8), per(2.0));
    let e05 = static_error(table(2, 1.0, 0.1, 8), per(1.0));
    let ratio = e1 / e05;
    eprintln!("V 2 -> 1 m/s: ratio {ratio:.2}");
    assert!((1.6..2.5).contains(&ratio), "{ratio}");
}

/// The memory truncation of the static sum shrinks with T: at 0.25 m/s (N = 2) measured 1.29 %,
/// 0.10 %, 0.06 % for T = 0.05, 0.1, 0.2 s (the last is the 0.06 % speed effect).
#[test]
fn static_truncation_shrinks_with_memory_n2_v025_t50_100_200ms() {
    let e: Vec<f64> = [0.05, 0.1, 0.2]
        .iter()
        .map(|&t| static_error(table(2, 0.25, t, 8), per(0.25)))
        .collect();
    assert!(e[0] > e[1] && e[1] > e[2] && e[2] < 1e-3, "{e:?}");
    assert!(e[1] - e[2] < (e[0] - e[2]) / 5.0, "{e:?}");
}

/// At 20 m/s (N = 2, T = 0.1 s, 8 phases, dt = 0.234 ms) the prefilled kernel under constant
/// loads is several per cent off the static deflection, and the FE model (10 elements per bay,
/// same dt, constant loads moving at 20 m/s, compared after 0.08 s when its static start has
/// relaxed) agrees with the kernel within 1 %: the deviation is the physical quasi-static lag,
/// not an error of the table.
#[test]
fn moving_constant_load_v20_matches_fe_not_static_n2_t100ms() {
    let built = table(2, 20.0, 0.1, 8);
    let e_static = static_error(built, per(20.0));
    let r = &built.report;
    let a = positions(2);
    let q = q(2);
    let dt = r.dt_s;
    let steps = (0.15 / dt).ceil() as usize;
    let n0 = (0.08 / dt).ceil() as usize;
    let (kr, _) = kernel(built, steps, Some(&q), &|k, _| q[k]);
    let run_m = 1.8 + 20.0 * steps as f64 * dt + 0.6;
    let cfg = FeConfig::new(FeConfig::bays_for_run(run_m, 0.6), 10, dt);
    let model = FeModel::new(&Track::paper(), &cfg).unwrap();
    let x0 = model.measuring_zone_m().0;
    let xs: Vec<f64> = a.iter().map(|ai| x0 + ai).collect();
    let fe = model
        .run_moving_loads(20.0, &xs, |i, _| q[i], steps)
        .unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..2 {
        let (mut num, mut den) = (0.0, 0.0);
        for n in n0..steps {
            num += (kr.w_m[n][k] - fe.w_m[n][k]).powi(2);
            den += fe.w_m[n][k].powi(2);
        }
        worst = worst.max((num / den).sqrt());
    }
    eprintln!("V=20: kernel vs FE {worst:.3e}, kernel vs static {e_static:.3e}");
    assert!(e_static > 0.02, "{e_static}");
    assert!(
        worst < 0.01 && worst < e_static / 3.0,
        "{worst} vs {e_static}"
    );
}
