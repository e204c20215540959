//! Only the differences of the initial load positions matter, modulo whole sleeper bays: any
//! finite positions build, and positions shifted by whole bays give the same kernel output.
//!
//! Negative positions (and positive ones such as 3.3 m at a phase of 0.3 m, whose source
//! position `phase + a_k` lands within 5e-13 m below a multiple of the bay in floating point)
//! failed with "internal: receiver outside its Green's-function grid".

use railgreen_precompute::Track;
use railgreen_tests::{build, harmonic, kernel, scenario};

/// Kernel output of a small table (V = 20 m/s, 16 steps per period, 2 ms memory, 4 phases)
/// for loads at `a`, under in-phase 1067 Hz loads.
fn run(a: &[f64]) -> Vec<Vec<f64>> {
    let mut s = scenario(20.0, a, 16.0, 0.002, 4);
    s.points_per_bay = 16;
    let built = build(&Track::paper(), &s);
    let dt = built.report.dt_s;
    kernel(built, 200, None, &harmonic(1067.0, dt)).0.w_m
}

fn worst_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    let scale = b.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn positions_shifted_by_whole_bays_give_the_same_output() {
    let d = 0.6;
    for (shifted, reference) in [
        (vec![-1.8, 0.0], vec![0.0, 1.8]),
        (vec![0.0, -1.8], vec![1.8, 0.0]),
        (vec![-0.9, 0.0], vec![0.3, 1.2]),
        (vec![0.0, 3.3], vec![-5.0 * d, 3.3 - 5.0 * d]),
        (vec![-1000.2, -998.4], vec![0.0, 1.8]),
    ] {
        let e = worst_difference(&run(&shifted), &run(&reference));
        assert!(e < 1e-6, "{shifted:?} vs {reference:?}: {e:e}");
    }
}
