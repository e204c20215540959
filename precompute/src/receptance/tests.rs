use super::*;
use crate::Track;
use crate::model::beam::Beam;
use std::f64::consts::PI;

fn omega(f_hz: f64) -> f64 {
    2.0 * PI * f_hz
}

fn rel(a: Complex64, b: Complex64) -> f64 {
    (a - b).norm() / b.norm()
}

const FREQS: [f64; 9] = [
    5.0, 50.0, 200.0, 500.0, 1000.0, 1074.0, 1300.0, 2000.0, 3000.0,
];

#[test]
fn periodic_is_reciprocal() {
    let p = PeriodicTrack::new(&Track::paper());
    for f in FREQS {
        for (x, xi) in [(0.1, 0.45), (0.0, 1.9), (-0.7, 0.3), (2.5, 0.05)] {
            let a = p.responses(omega(f), xi, &[x]).unwrap()[0][0];
            let b = p.responses(omega(f), x, &[xi]).unwrap()[0][0];
            assert!(rel(a, b) < 1e-8, "f={f} x={x} xi={xi}: {a} vs {b}");
        }
    }
}

#[test]
fn periodic_field_obeys_the_support_jump() {
    // Just left and right of a sleeper: w, theta continuous, [Q, M] jump by K_s [w, theta].
    let p = PeriodicTrack::new(&Track::paper());
    for f in [30.0, 700.0, 1074.0, 2500.0] {
        let fl = p.floquet(omega(f)).unwrap();
        let src = fl.source(0.27, 1.0, 0.0).unwrap();
        for s in [1.2, -0.6] {
            let e = 1e-9;
            let (l, r) = (fl.state(&src, s - e), fl.state(&src, s + e));
            let u = nalgebra::Vector2::new(r[0], r[1]);
            let ku = fl.support_stiffness * u;
            assert!(rel(l[0], r[0]) < 1e-6, "w continuity f={f} s={s}");
            assert!(
                (r[2] - l[2] - ku[0]).norm() < 1e-5 * ku[0].norm(),
                "Q jump f={f} s={s}"
            );
            assert!((r[3] - l[3] - ku[1]).norm() < 1e-5 * ku[1].norm() + 1e-9);
        }
        // and the unit force jump at the source itself
        let (l, r) = (fl.state(&src, 0.27 - 1e-9), fl.state(&src, 0.27 + 1e-9));
        assert!((r[2] - l[2] + 1.0).norm() < 1e-5, "source jump f={f}");
    }
}

#[test]
fn direct_method_converges_to_the_periodic_one() {
    // The direct method truncates the track to B bays; near the pinned-pinned
    // frequency the rail's waves decay slowly and many bays are needed.
    let t = Track::paper();
    let p = PeriodicTrack::new(&t);
    let xs = [0.3, 0.0, 0.9, 1.5, 2.4];
    let worst = |bays: usize, freqs: &[f64]| {
        let d = DirectTrack::new(&t, bays);
        let mut worst: f64 = 0.0;
        for &f in freqs {
            let a = p.responses(omega(f), 0.3, &xs).unwrap();
            let b = d.responses(omega(f), 0.3, &xs).unwrap();
            for (u, v) in a.iter().zip(&b) {
                worst = worst.max(rel(v[0], u[0]));
            }
        }
        worst
    };
    let errs: Vec<f64> = [20, 50, 100, 200]
        .iter()
        .map(|&b| worst(b, &FREQS))
        .collect();
    eprintln!("direct vs periodic, worst relative difference for 20/50/100/200 bays: {errs:?}");
    assert!(errs.windows(2).all(|w| w[1] < w[0]), "{errs:?}");
    assert!(errs[3] < 2e-3, "{errs:?}");
    // Away from the pinned-pinned band the waves decay fast: 50 bays are exact to rounding.
    let low = worst(50, &[5.0, 50.0, 200.0, 500.0]);
    assert!(low < 1e-8, "{low:e}");
}

#[test]
fn static_limit_is_continuous() {
    let t = Track::paper();
    let p = PeriodicTrack::new(&t);
    for x in [0.0, 0.3] {
        let g0 = p.point(0.0, x).unwrap();
        let g1 = p.point(1e-6, x).unwrap();
        assert!(g0.im.abs() < 1e-10 * g0.re && g0.re > 0.0, "{g0}");
        assert!(rel(g1, g0) < 1e-6, "x={x}: {g0} vs {g1}");
        // The free rail has no static solution: the direct method is taken at 0.01 rad/s,
        // where the dashpots add an imaginary part of order omega c / k.
        let gd = DirectTrack::new(&t, 200).point(1e-2, x).unwrap();
        assert!(
            (gd.re - g0.re).abs() < 1e-6 * g0.re,
            "x={x}: {g0} vs direct {gd}"
        );
    }
}

#[test]
fn stiff_pads_on_rigid_ground_give_the_pinned_pinned_span() {
    // Pinned supports: w held, theta free (no rotational or longitudinal pad stiffness).
    let mut t = Track::one_layer();
    t.support.pad.kr = 1e13;
    t.support.pad.cr = 1e3;
    t.support.pad.kx = 0.0;
    t.support.pad.cx = 0.0;
    let p = PeriodicTrack::new(&t);
    let expected = Beam::new(&t.rail).pinned_pinned_span_hz(t.support.d);
    let freqs = frequency_grid(expected - 40.0, expected + 40.0, 0.05);
    let (f_peak, _) = freqs
        .iter()
        .map(|&f| (f, p.point(omega(f), t.support.d / 2.0).unwrap().norm()))
        .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    assert!(
        (f_peak - expected).abs() < 1e-3 * expected,
        "peak {f_peak} Hz, closed form {expected} Hz"
    );
}

#[test]
fn smeared_supports_give_the_continuously_supported_beam() {
    // Many closely spaced pads with the same stiffness per metre behave like a
    // Winkler foundation: the Timoshenko beam with m omega^2 -> m omega^2 - k_f.
    let mut t = Track::one_layer();
    t.support.d = 0.02;
    t.support.pad.kr *= 0.02 / 0.6;
    t.support.pad.cr = 0.0;
    t.support.pad.kx = 0.0;
    t.support.pad.cx = 0.0;
    let kf = t.support.pad.kr / t.support.d;
    let p = PeriodicTrack::new(&t);
    for f in [2.0, 20.0, 60.0] {
        let w = omega(f);
        let mut winkler = Beam::new(&t.rail);
        winkler.mass -= kf / (w * w);
        for x in [0.0, 0.01, 0.25] {
            let g = p.responses(w, 0.0, &[x]).unwrap()[0][0];
            let c = winkler.green(w, x).unwrap()[(0, 0)];
            assert!(rel(g, c) < 2e-3, "f={f} x={x}: discrete {g} vs smeared {c}");
        }
    }
}

#[test]
fn periodicity_of_the_direct_method_far_from_its_ends() {
    let t = Track::paper();
    let d = DirectTrack::new(&t, 200);
    for f in [80.0, 900.0] {
        let a = d.responses(omega(f), 0.2, &[0.5]).unwrap()[0][0];
        let b = d.responses(omega(f), 0.8, &[1.1]).unwrap()[0][0];
        assert!(rel(a, b) < 1e-4, "f={f}: {a} vs {b}");
    }
    let p = PeriodicTrack::new(&t);
    let a = p.responses(omega(900.0), 0.2, &[0.5]).unwrap()[0][0];
    let b = p.responses(omega(900.0), 0.2 + 3.0, &[0.5 + 3.0]).unwrap()[0][0];
    assert!(rel(a, b) < 1e-10);
}

#[test]
fn a_failure_at_no_frequency_does_not_claim_one() {
    assert_eq!(
        SolveError::general("internal: x").to_string(),
        "internal: x"
    );
    let at = SolveError::at(2.0 * std::f64::consts::PI * 50.0, "y").to_string();
    assert_eq!(at, "at 50.000000 Hz: y");
}

#[test]
fn solve_errors_carry_their_kind() {
    assert_eq!(SolveError::general("x").kind, super::SolveErrorKind::Input);
    assert_eq!(SolveError::at(1.0, "x").kind, super::SolveErrorKind::Input);
    assert!(SolveError::internal("x").is_internal());
    let e = SolveError::internal_at(2.0 * std::f64::consts::PI * 50.0, "y");
    assert!(e.is_internal());
    assert_eq!(e.to_string(), "at 50.000000 Hz: y");
}
