//! The direct convolution: the moving-load response in f64 from Green's functions at the exact positions.
//!
//! This is the "full solver" of DESIGN.md §9 on the Green's-function side:
//! the displacement under load `k` at step `n`,
//!
//! ```text
//! w_k(t_n) = Σ_i Σ_{l=0}^{min(n, L-1)} W_{k,i}(φ_n, l) P_i(t_{n-l}),   φ_n = (V n dt) mod d,
//! ```
//!
//! evaluated in f64 with the Green's matrices computed by
//! [`green_matrices`] at the *exact* phase `φ_n` of every step: no periodic
//! table, no phase interpolation, no f32 storage, and no truncation other
//! than the memory `T = L dt` the caller chooses (generous, e.g. a few times
//! the table's). The receiver grid of the Green's functions is finer than
//! the table builder's ([`DIRECT_POINTS_PER_BAY`] points per bay, cubic
//! interpolation along the moving path), so its interpolation error is
//! negligible. The loads are piecewise linear between the steps (hat pulses
//! of half-width dt) and zero before step 0 (an unloaded track, like a fresh
//! kernel).
//!
//! # Cost
//!
//! The cost is proportional to the number of *distinct* phases among the
//! steps: each distinct phase needs N Green's-function sources (one per
//! receiver load), each an inverse FFT over the band for every receiver of
//! its grid. Steps are grouped by phase (to 1e-10 m), so when `V dt` divides
//! `d` (commensurate: `d / (V dt) = M` an integer) there are only `M`
//! distinct phases however long the run; otherwise every step has its own.
//! [`commensurate_dt`] adjusts `dt` slightly to make `M` an integer.

use crate::Track;
use crate::green::matrix::{MatrixOptions, green_matrices};
use crate::receptance::{PeriodicTrack, SolveError};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::time::Instant;

/// Receiver grid points per bay of the direct solver's Green's functions (the table default is 64).
pub const DIRECT_POINTS_PER_BAY: usize = 256;

/// Distinct phases whose Green's matrices are held in memory at once.
const PHASE_CHUNK: usize = 32;

/// Phase grouping resolution: phases closer than this (m) share their Green's matrices.
const PHASE_KEY_M: f64 = 1e-10;

/// Matrix options of the direct solver: [`DIRECT_POINTS_PER_BAY`] receivers per bay, band
/// oversampling 2 (sources are solved one at a time: memory ~ receivers × frequencies × 16 bytes).
pub fn direct_options() -> MatrixOptions {
    MatrixOptions {
        points_per_bay: DIRECT_POINTS_PER_BAY,
        oversampling: 2,
    }
}

/// A direct-convolution run.
#[derive(Debug, Clone)]
pub struct DirectRun {
    /// `w[n][k]`: displacement under load `k` at step `n`, m.
    pub w_m: Vec<Vec<f64>>,
    /// Lags `L = ceil(T / dt)` of the convolution.
    pub lags: usize,
    /// Number of distinct phases (Green's-matrix evaluations) the run needed.
    pub distinct_phases: usize,
    /// Wall time, s.
    pub elapsed_s: f64,
}

/// The phase `(V n dt) mod d` of step `n`, m.
pub fn exact_phase_m(speed_m_per_s: f64, dt_s: f64, bay_m: f64, n: usize) -> f64 {
    let phi = (speed_m_per_s * (n as f64 * dt_s)).rem_euclid(bay_m);
    // rem_euclid may return d itself for tiny negative rounding; fold it back.
    if phi >= bay_m { 0.0 } else { phi }
}

fn phase_key(phi: f64, bay_m: f64) -> i64 {
    let k = (phi / PHASE_KEY_M).round() as i64;
    if k >= (bay_m / PHASE_KEY_M).round() as i64 {
        0
    } else {
        k
    }
}

/// Number of distinct phases among steps `0..steps` (the cost unit of [`direct_convolution`]).
pub fn distinct_phases(speed_m_per_s: f64, dt_s: f64, bay_m: f64, steps: usize) -> usize {
    let mut keys: Vec<i64> = (0..steps)
        .map(|n| phase_key(exact_phase_m(speed_m_per_s, dt_s, bay_m, n), bay_m))
        .collect();
    keys.sort_unstable();
    keys.dedup();
    keys.len()
}

/// The time step nearest `dt_s` that makes `V dt` divide the bay `d`: returns `(dt', M)` with
/// `M = d / (V dt')` a positive integer (`M = round(d / (V dt))`), so a run of any length
/// visits only `M` phases.
pub fn commensurate_dt(speed_m_per_s: f64, dt_s: f64, bay_m: f64) -> (f64, usize) {
    let m = (bay_m / (speed_m_per_s * dt_s)).round().max(1.0);
    (bay_m / (speed_m_per_s * m), m as usize)
}

/// The load histories sampled, `[history j][load i][step n]` (N); an error names a non-finite one.
pub(super) fn sampled_loads(
    loads: &[&dyn Fn(usize, usize) -> f64],
    n_loads: usize,
    steps: usize,
) -> Result<Vec<Vec<Vec<f64>>>, SolveError> {
    let mut p = vec![vec![vec![0.0; steps]; n_loads]; loads.len()];
    for (pj, load) in p.iter_mut().zip(loads) {
        for (i, row) in pj.iter_mut().enumerate() {
            for (n, v) in row.iter_mut().enumerate() {
                *v = load(i, n);
                if !v.is_finite() {
                    return Err(bad(&format!("load {i} is {v} at step {n}")));
                }
            }
        }
    }
    Ok(p)
}

/// Relative RMS of `a[n][k]` against `b[n][k]` over all steps (tests).
#[cfg(test)]
pub(super) fn rel_rms(a: &[Vec<f64>], b: &[Vec<f64>], k: usize) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x[k] - y[k]).powi(2)).sum();
    let den: f64 = b.iter().map(|y| y[k] * y[k]).sum();
    (num / den).sqrt()
}

pub(super) fn bad(message: &str) -> SolveError {
    SolveError::general(message)
}

/// Direct convolution of `steps` steps for loads at `positions_m` (initial positions `a_i`, m)
/// moving at `speed` (m/s) with step `dt` (s) and memory `memory_s` (s); `load(k, n)` is the
/// force on load `k` at step `n` (N). Returns `w[n][k]` (m).
///
/// Use [`direct_options`] for `opts` unless comparing like with like against a table built
/// with another receiver grid.
#[allow(clippy::too_many_arguments)]
pub fn direct_convolution(
    track: &Track,
    positions_m: &[f64],
    speed: f64,
    dt: f64,
    memory_s: f64,
    steps: usize,
    load: &dyn Fn(usize, usize) -> f64,
    opts: &MatrixOptions,
) -> Result<DirectRun, SolveError> {
    let mut runs = direct_convolution_many(
        track,
        positions_m,
        speed,
        dt,
        memory_s,
        steps,
        &[load],
        opts,
    )?;
    Ok(runs.remove(0))
}

/// [`direct_convolution`] for several load histories at once: the Green's matrices (the cost)
/// are computed once and applied to every `loads[j]`. Returns one run per load history; their
/// `elapsed_s` is the wall time of the whole call.
#[allow(clippy::too_many_arguments)]
pub fn direct_convolution_many(
    track: &Track,
    positions_m: &[f64],
    speed: f64,
    dt: f64,
    memory_s: f64,
    steps: usize,
    loads: &[&dyn Fn(usize, usize) -> f64],
    opts: &MatrixOptions,
) -> Result<Vec<DirectRun>, SolveError> {
    let start = Instant::now();
    track.validate().map_err(|e| bad(&format!("track: {e}")))?;
    let d = track.support.d;
    if positions_m.is_empty() || positions_m.iter().any(|a| !a.is_finite()) {
        return Err(bad("load positions must be finite, at least one"));
    }
    if !(speed.is_finite() && speed > 0.0 && dt.is_finite() && dt > 0.0 && speed * dt < d) {
        return Err(bad("need speed > 0, dt > 0 and V dt < d"));
    }
    if !(memory_s.is_finite() && memory_s > 0.0) {
        return Err(bad("memory must be > 0 s"));
    }
    let n_loads = positions_m.len();
    let lags = ((memory_s / dt).ceil() as usize).max(2);
    let p = sampled_loads(loads, n_loads, steps)?;
    // Steps grouped by phase.
    let mut groups: BTreeMap<i64, (f64, Vec<usize>)> = BTreeMap::new();
    for n in 0..steps {
        let phi = exact_phase_m(speed, dt, d, n);
        groups
            .entry(phase_key(phi, d))
            .or_insert_with(|| (phi, Vec::new()))
            .1
            .push(n);
    }
    let groups: Vec<(f64, Vec<usize>)> = groups.into_values().collect();
    let periodic = PeriodicTrack::new(track);
    let mut w = vec![vec![vec![0.0; n_loads]; steps]; loads.len()];
    for chunk in groups.chunks(PHASE_CHUNK) {
        let phases: Vec<f64> = chunk.iter().map(|(phi, _)| *phi).collect();
        let m = green_matrices(
            &periodic,
            positions_m,
            speed,
            dt,
            lags,
            &phases,
            opts,
            &|_, _| {},
        )?;
        let m = &m;
        let p = &p;
        let results: Vec<(usize, Vec<Vec<f64>>)> = chunk
            .par_iter()
            .enumerate()
            .flat_map_iter(|(pi, (_, ns))| {
                ns.iter().map(move |&n| {
                    let span = lags.min(n + 1);
                    let per_load: Vec<Vec<f64>> = p
                        .iter()
                        .map(|pj| {
                            (0..n_loads)
                                .map(|k| {
                                    (0..n_loads)
                                        .map(|i| {
                                            m.row(pi, k, i)[..span]
                                                .iter()
                                                .enumerate()
                                                .map(|(l, wv)| wv * pj[i][n - l])
                                                .sum::<f64>()
                                        })
                                        .sum()
                                })
                                .collect()
                        })
                        .collect();
                    (n, per_load)
                })
            })
            .collect();
        for (n, per_load) in results {
            for (wj, wk) in w.iter_mut().zip(per_load) {
                wj[n] = wk;
            }
        }
    }
    let elapsed_s = start.elapsed().as_secs_f64();
    Ok(w.into_iter()
        .map(|w_m| DirectRun {
            w_m,
            lags,
            distinct_phases: groups.len(),
            elapsed_s,
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::simulate::{AlignedBytes, run_kernel};
    use crate::table::build::build_table;
    use crate::table::scenario::Scenario;
    use std::f64::consts::PI;

    fn harmonic(dt: f64) -> impl Fn(usize, usize) -> f64 {
        move |_, n| (2.0 * PI * 1067.0 * n as f64 * dt).cos()
    }

    #[test]
    fn commensurate_helper() {
        let (dt, m) = commensurate_dt(20.0, 1.0 / (16.0 * 1067.0), 0.6);
        assert_eq!(m, 512);
        assert!((20.0 * dt * 512.0 - 0.6).abs() < 1e-12);
        assert_eq!(distinct_phases(20.0, dt, 0.6, 2000), 512);
        assert_eq!(distinct_phases(20.0, dt, 0.6, 100), 100);
    }

    /// Two loads, V = 40 m/s, V dt = d / 8 exactly, table of P = 8 phases, memory 0.01 s (L = 75):
    /// every step lands on a stored phase, so the kernel's phase interpolation does nothing and
    /// (same receiver grid, same memory) the kernel equals the direct convolution up to f32.
    #[test]
    fn agrees_with_the_kernel_where_phase_interpolation_is_void() {
        let t = Track::paper();
        let speed = 40.0;
        let dt = 0.6 / 8.0 / speed;
        let mut s = Scenario::paper(speed);
        s.dt_s = Some(dt);
        // 1067 Hz is above this dt's Nyquist frequency (267 Hz); the reference
        // frequency only sets where the estimate is measured, not the table.
        s.frequency_hz = Some(100.0);
        s.memory_s = Some(0.01);
        s.phases = Some(8);
        let (bytes, report) = build_table(&t, &s, &|_, _, _| {}).unwrap();
        let a = AlignedBytes::new(&bytes);
        let table = a.table().unwrap();
        let steps = 2 * report.lags;
        let load = |k: usize, n: usize| (0.37 * n as f64 + k as f64).sin() + 1.0;
        let kern = run_kernel(&table, steps, None, &load).unwrap();
        let opts = MatrixOptions::default();
        let direct = direct_convolution(
            &t,
            &s.load_positions_m,
            speed,
            dt,
            0.01,
            steps,
            &load,
            &opts,
        )
        .unwrap();
        assert_eq!(direct.lags, report.lags);
        assert_eq!(direct.distinct_phases, 8);
        for k in 0..2 {
            let e = rel_rms(&kern.w_m, &direct.w_m, k);
            eprintln!("load {k}: kernel vs direct {e:e}");
            assert!(e < 2e-6, "load {k}: {e}");
        }
    }

    /// Two loads, V = 40 m/s, 16 steps per period of 1067 Hz (not commensurate with the
    /// stored phases), memory 0.01 s: the kernel's error against the direct convolution (same
    /// memory and receiver grid) shrinks when the table's phases double 8 -> 16.
    #[test]
    fn kernel_error_shrinks_as_phases_double() {
        let t = Track::paper();
        let speed = 40.0;
        let mut errs = Vec::new();
        let mut s = Scenario::paper(speed);
        s.samples_per_period = Some(16.0);
        s.memory_s = Some(0.01);
        let dt = s.dt_s().unwrap();
        let lags = (0.01 / dt).ceil() as usize;
        let steps = 2 * lags;
        let direct = direct_convolution(
            &t,
            &s.load_positions_m,
            speed,
            dt,
            0.01,
            steps,
            &harmonic(dt),
            &MatrixOptions::default(),
        )
        .unwrap();
        for p in [8, 16] {
            s.phases = Some(p);
            let (bytes, _) = build_table(&t, &s, &|_, _, _| {}).unwrap();
            let a = AlignedBytes::new(&bytes);
            let kern = run_kernel(&a.table().unwrap(), steps, None, &harmonic(dt)).unwrap();
            let e = (0..2)
                .map(|k| rel_rms(&kern.w_m, &direct.w_m, k))
                .fold(0.0, f64::max);
            eprintln!("P={p}: kernel vs direct {e:e}");
            errs.push(e);
        }
        assert!(errs[1] < 0.5 * errs[0], "{errs:?}");
    }
}
