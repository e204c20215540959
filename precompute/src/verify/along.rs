//! The direct convolution along a speed profile: loads moved by a travelled distance s(t), in f64, from hat fields on a fine grid of source positions.
//!
//! The displacement under load `k` at step `n`, for loads at `a_i + s_n`
//! (every load travels the same distance `s_n = s(t_n)`, m), is
//!
//! ```text
//! w_k(t_n) = Σ_i Σ_{l=0}^{min(n, L-1)} h(a_i + s_{n-l}, a_k + s_n, l dt) P_i(t_{n-l}),
//! ```
//!
//! with `h(x, ξ, t)` the hat-pulse response of the standing track at `x`
//! to a force at `ξ`. At constant speed this is the sum
//! [`super::convolution`] evaluates at the exact phase of every step, one
//! set of fields per *distinct* phase; along a varying speed every step has
//! its own phase, so this module computes the fields of a fixed grid of
//! `S` source positions per bay, `ξ_q = q d / S`, and interpolates between
//! them:
//!
//! - by reciprocity (`h(x, ξ, t) = h(ξ, x, t)`: the rail on its supports is
//!   a symmetric system; the constant-speed solver relies on it too) the
//!   field's source stands at the *receiver's* position `X = a_k + s_n` and
//!   is read at the loads' past positions, offset `y = a_i + s_{n-l} − X`,
//!   by the field's own 4-point interpolation in `y`
//!   ([`crate::green::HatField::interpolate`]); so the source stencil of a
//!   step depends on `(n, k)` only, not on the lag;
//! - the value at `X mod d` is the 4-point Lagrange interpolant over the
//!   grid sources around it, periodic in `ξ` (the field of `ξ + d` is that
//!   of `ξ` shifted by a bay). The grid sources lie on the receiver grid
//!   (`S` divides its points per bay).
//!
//! Its error against the exact-phase solver at constant speed is measured
//! in the tests (relative RMS ≤ 3.5e-5 at `S` = 128, ≤ 1.5e-4 at `S` = 64). The loads are piecewise
//! linear between the steps and zero before step 0, as in
//! [`super::convolution`]. Cost: `S` fields (independent of the run's
//! length and speeds), then `4 N² L` interpolations per step.

use super::convolution::{DirectRun, bad, sampled_loads};
use crate::Track;
use crate::green::matrix::{MatrixOptions, matrix_spectrum, merge};
use crate::green::{FieldRequest, FieldScratch, FieldSolver, Parallelism};
use crate::receptance::{PeriodicTrack, SolveError};
use rayon::prelude::*;
use std::time::Instant;

/// Source grid points per bay by default: every second receiver of
/// [`super::convolution::direct_options`] (256 per bay), 4.7 mm apart on the paper track.
pub const ALONG_SOURCES_PER_BAY: usize = 128;

/// The grid sources `(q, weight)` whose fields interpolate a source at `x_m` (any
/// position): 4-point Lagrange on `ξ_q = q d / S`, `q` taken mod `S`; one point with
/// weight 1 on a grid node.
fn source_stencil(x_m: f64, bay_m: f64, sources_per_bay: usize) -> Vec<(usize, f64)> {
    let s = sources_per_bay as i64;
    let u = x_m.rem_euclid(bay_m) / (bay_m / sources_per_bay as f64);
    let q0 = u.floor();
    let t = u - q0;
    let q0 = q0 as i64;
    let wrap = |q: i64| q.rem_euclid(s) as usize;
    if t == 0.0 {
        return vec![(wrap(q0), 1.0)];
    }
    vec![
        (wrap(q0 - 1), -t * (t - 1.0) * (t - 2.0) / 6.0),
        (wrap(q0), (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0),
        (wrap(q0 + 1), -(t + 1.0) * t * (t - 2.0) / 2.0),
        (wrap(q0 + 2), (t + 1.0) * t * (t - 1.0) / 6.0),
    ]
}

/// The direct convolution of loads at `positions_m` (initial positions `a_i`, m) that have
/// travelled `travelled_m[n]` (m) at step `n` of `dt` (s), with memory `memory_s` (s), for
/// several load histories `loads[j](i, n)` (N) at once. Returns one run per history,
/// `w[n][k]` (m); their `distinct_phases` is the number of grid sources computed and their
/// `elapsed_s` the wall time of the whole call.
///
/// `opts` are the receiver grid and band of the fields
/// ([`super::convolution::direct_options`] unless comparing like with like);
/// `sources_per_bay` (`S`, e.g. [`ALONG_SOURCES_PER_BAY`]) must divide `opts.points_per_bay`.
///
/// Errors: an invalid track, no or non-finite positions, a travelled distance that is
/// non-finite, decreasing or advances by a bay or more in one step, `dt` or the memory not
/// positive, a bad `S`, a non-finite load.
///
/// ```no_run
/// use railgreen_precompute::Track;
/// use railgreen_precompute::verify::along::{ALONG_SOURCES_PER_BAY, direct_convolution_along};
/// use railgreen_precompute::verify::convolution::direct_options;
/// // Two loads 1.8 m apart accelerating from 20 m/s at 1 m/s², 1000 steps of 30 µs.
/// let dt = 30e-6;
/// let s: Vec<f64> = (0..1000).map(|n| { let t = n as f64 * dt; 20.0 * t + 0.5 * t * t }).collect();
/// let unit = |_: usize, _: usize| 1.0;
/// let runs = direct_convolution_along(
///     &Track::paper(), &[0.0, 1.8], &s, dt, 0.02, &[&unit], &direct_options(), ALONG_SOURCES_PER_BAY,
/// )?;
/// assert_eq!(runs[0].w_m.len(), 1000);
/// # Ok::<(), railgreen_precompute::receptance::SolveError>(())
/// ```
#[allow(clippy::too_many_arguments)]
pub fn direct_convolution_along(
    track: &Track,
    positions_m: &[f64],
    travelled_m: &[f64],
    dt: f64,
    memory_s: f64,
    loads: &[&dyn Fn(usize, usize) -> f64],
    opts: &MatrixOptions,
    sources_per_bay: usize,
) -> Result<Vec<DirectRun>, SolveError> {
    let start = Instant::now();
    track.validate().map_err(|e| bad(&format!("track: {e}")))?;
    let d = track.support.d;
    let n_loads = positions_m.len();
    if n_loads == 0 || positions_m.iter().any(|a| !a.is_finite()) {
        return Err(bad("load positions must be finite, at least one"));
    }
    if let Some(n) = travelled_m.iter().position(|s| !s.is_finite()) {
        return Err(bad(&format!(
            "travelled distance at step {n} is not finite"
        )));
    }
    if let Some(n) = travelled_m
        .windows(2)
        .position(|w| !(w[1] >= w[0] && w[1] - w[0] < d))
    {
        return Err(bad(&format!(
            "travelled distance must not decrease nor advance a bay or more per step (step {})",
            n + 1
        )));
    }
    if !(dt.is_finite() && dt > 0.0 && memory_s.is_finite() && memory_s > 0.0) {
        return Err(bad("need dt > 0 and a memory > 0 s"));
    }
    let m_rx = opts.points_per_bay;
    if sources_per_bay == 0 || m_rx % sources_per_bay != 0 {
        return Err(bad(&format!(
            "{sources_per_bay} sources per bay must divide the {m_rx} receivers per bay"
        )));
    }
    let steps = travelled_m.len();
    let lags = ((memory_s / dt).ceil() as usize).max(2);
    let p = sampled_loads(loads, n_loads, steps)?;
    let s = travelled_m;
    // The farthest the loads travel within the memory: the receivers reach back so far.
    let travel = (0..steps)
        .map(|n| s[n] - s[n.saturating_sub(lags - 1)])
        .fold(0.0, f64::max);
    let dy = d / m_rx as f64;
    let receivers = merge(
        positions_m
            .iter()
            .flat_map(|&ak| {
                positions_m.iter().map(move |&ai| {
                    let hi = ai - ak;
                    let lo = hi - travel;
                    ((lo / dy).floor() as i64 - 3)..((hi / dy).ceil() as i64 + 4)
                })
            })
            .collect(),
    );
    // Which (step, receiver load, weight) every grid source serves.
    let mut users: Vec<Vec<(usize, usize, f64)>> = vec![Vec::new(); sources_per_bay];
    for (n, &sn) in s.iter().enumerate() {
        for (k, &ak) in positions_m.iter().enumerate() {
            for (q, weight) in source_stencil(ak + sn, d, sources_per_bay) {
                if let Some(list) = users.get_mut(q) {
                    list.push((n, k, weight));
                }
            }
        }
    }
    let spectrum = matrix_spectrum(dt, lags, opts.oversampling);
    let solver = FieldSolver::new(&PeriodicTrack::new(track), &spectrum, m_rx)?;
    let spacing = d / sources_per_bay as f64;
    let histories = loads.len();
    let cell = |j: usize, n: usize, k: usize| (j * steps + n) * n_loads + k;
    let empty = || vec![0.0; histories * steps * n_loads];
    // One field per grid source (on the calling thread: the sources are the parallel
    // unit), its contributions added to a per-thread sum, then dropped.
    let w = users
        .par_iter()
        .enumerate()
        .filter(|(_, list)| !list.is_empty())
        .try_fold(
            || (FieldScratch::default(), empty()),
            |(mut scratch, mut w), (q, list)| {
                let request = FieldRequest {
                    source_m: q as f64 * spacing,
                    receivers: receivers.clone(),
                    samples: lags,
                    paths: Vec::new(),
                };
                let field = solver.field_with(&request, &mut scratch, Parallelism::Sequential)?;
                let mut g = vec![0.0; lags];
                for &(n, k, weight) in list {
                    let span = lags.min(n + 1);
                    for (i, &ai) in positions_m.iter().enumerate() {
                        let offset = ai - positions_m[k];
                        for (l, gl) in g[..span].iter_mut().enumerate() {
                            *gl = field
                                .interpolate(offset - (s[n] - s[n - l]), l)
                                .ok_or_else(|| {
                                    SolveError::internal(
                                        "internal: receiver outside its Green's-function grid",
                                    )
                                })?;
                        }
                        for (j, pj) in p.iter().enumerate() {
                            let sum: f64 = g[..span]
                                .iter()
                                .zip(pj[i][..=n].iter().rev())
                                .map(|(g, p)| g * p)
                                .sum();
                            w[cell(j, n, k)] += weight * sum;
                        }
                    }
                }
                scratch.recycle(field);
                Ok((scratch, w))
            },
        )
        .map(|r: Result<(FieldScratch, Vec<f64>), SolveError>| r.map(|(_, w)| w))
        .try_reduce(empty, |mut a, b| {
            a.iter_mut().zip(&b).for_each(|(a, b)| *a += b);
            Ok(a)
        })?;
    let elapsed_s = start.elapsed().as_secs_f64();
    Ok((0..histories)
        .map(|j| DirectRun {
            w_m: (0..steps)
                .map(|n| (0..n_loads).map(|k| w[cell(j, n, k)]).collect())
                .collect(),
            lags,
            distinct_phases: sources_per_bay,
            elapsed_s,
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verify::convolution::{
        commensurate_dt, direct_convolution_many, direct_options, rel_rms,
    };
    use std::f64::consts::PI;

    /// The stencil's weights reproduce cubics exactly (so they sum to one), on a node, just
    /// off one, and across the bay's end where the indices wrap.
    #[test]
    fn source_stencil_is_exact_for_cubics_and_wraps() {
        let (d, s) = (0.6, 8usize);
        let h = d / s as f64;
        let cubic = |x: f64| 1.0 - 2.0 * x + 3.0 * x * x - 0.5 * x * x * x;
        for x in [0.0, 3.0 * h, 3.0 * h + 1e-12, 0.4321, d - 1e-9, 7.5 * h] {
            let st = source_stencil(x, d, s);
            assert!(st.iter().all(|&(q, _)| q < s), "{st:?}");
            // the node q stands for the position nearest x among q h + m d
            let near = |q: usize| {
                let xq = q as f64 * h;
                xq + ((x - xq) / d).round() * d
            };
            let value: f64 = st.iter().map(|&(q, w)| w * cubic(near(q))).sum();
            assert!(
                (value - cubic(x)).abs() < 1e-9,
                "x = {x}: {value} vs {}",
                cubic(x)
            );
        }
        assert_eq!(source_stencil(3.0 * h, d, s), vec![(3, 1.0)]);
        assert_eq!(source_stencil(d, d, s), vec![(0, 1.0)]);
    }

    /// At a constant speed the source grid's interpolation is the only difference from the
    /// exact-phase direct convolution: two loads at 0.1 and 1.9 m (off the source grid),
    /// V = 20 m/s with `V dt = d / 256` (256 exact phases), memory 0.01 s, harmonic 1067 Hz
    /// and seeded broadband loads. Measured ≤ 3.4e-5 (S = 128) and ≤ 1.44e-4 at S = 64 (the
    /// kinks of the field at the sleepers make the error second order in the spacing).
    #[test]
    fn constant_speed_agrees_with_the_exact_phase_solver() {
        let t = Track::paper();
        let a = [0.1, 1.9];
        let (dt, per_bay) = commensurate_dt(20.0, 1.0 / (8.0 * 1067.0), 0.6);
        assert_eq!(per_bay, 256);
        let steps = 400;
        let harmonic = |_: usize, n: usize| (2.0 * PI * 1067.0 * n as f64 * dt).cos();
        let broad = |k: usize, n: usize| ((0.37 + 0.2 * k as f64) * n as f64).sin() + 0.3;
        let loads: [&dyn Fn(usize, usize) -> f64; 2] = [&harmonic, &broad];
        let opts = direct_options();
        let exact = direct_convolution_many(&t, &a, 20.0, dt, 0.01, steps, &loads, &opts).unwrap();
        let s: Vec<f64> = (0..steps).map(|n| 20.0 * dt * n as f64).collect();
        for (sources, bound) in [(ALONG_SOURCES_PER_BAY, 1e-4), (64, 4e-4)] {
            let along =
                direct_convolution_along(&t, &a, &s, dt, 0.01, &loads, &opts, sources).unwrap();
            for (run, reference) in along.iter().zip(&exact) {
                assert_eq!(run.lags, reference.lags);
                for k in 0..2 {
                    let e = rel_rms(&run.w_m, &reference.w_m, k);
                    eprintln!("S = {sources}, load {k}: along vs exact phases {e:.2e}");
                    assert!(e < bound, "S = {sources}, load {k}: {e}");
                }
            }
        }
    }

    /// Bad input is refused with a message naming it.
    #[test]
    fn bad_input_is_refused() {
        let t = Track::paper();
        let unit = |_: usize, _: usize| 1.0;
        let nan = |_: usize, n: usize| if n == 3 { f64::NAN } else { 1.0 };
        let opts = direct_options();
        let run = |s: &[f64], sources: usize, load: &dyn Fn(usize, usize) -> f64| {
            direct_convolution_along(&t, &[0.0], s, 1e-4, 0.005, &[load], &opts, sources)
                .unwrap_err()
                .message
        };
        assert!(run(&[0.0, 0.002, 0.001], 128, &unit).contains("step 2"));
        assert!(run(&[0.0, 0.7], 128, &unit).contains("a bay or more"));
        assert!(run(&[0.0, f64::NAN], 128, &unit).contains("step 1"));
        assert!(run(&[0.0, 0.001], 100, &unit).contains("divide"));
        assert!(run(&[0.0, 0.001, 0.002, 0.003], 128, &nan).contains("load 0"));
    }
}
