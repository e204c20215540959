//! Green's matrices `W_{k,i}(phase, lag)` of N loads moving together, their memory length and compaction errors.
//!
//! At step `n` load `k` stands at `X_k = a_k + V t_n` and load `i` stood at
//! `xi_i(l) = a_i + V t_{n-l}` `l` steps earlier, so `W_{k,i}(phase, l) =
//! h(X_k, xi_i(l), l dt)` with `phase = V t_n mod d`. By reciprocity this is
//! the hat response at the *moving* point `xi_i(l)` to a source at the
//! *fixed* point `X_k`: one Green's-function source per (phase, receiver
//! load) — reduced to the reference bay by periodicity — with receivers on
//! the segments `y = a_i - a_k - V l dt` of its grid.

use crate::green::{
    FieldRequest, FieldScratch, FieldSolver, Parallelism, ReceiverPath, Spectrum, hat_fields,
};
use crate::receptance::{PeriodicTrack, SolveError};
use num_complex::Complex64;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::ops::Range;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Green's matrices of one scenario at a set of phases.
#[derive(Debug, Clone)]
pub struct GreenMatrices {
    /// Initial load positions `a_i`, m.
    pub positions_m: Vec<f64>,
    /// Speed, m/s.
    pub speed_m_per_s: f64,
    /// Time step, s.
    pub dt_s: f64,
    /// Sleeper bay, m.
    pub bay_m: f64,
    /// Lags per row.
    pub lags: usize,
    /// The phases (m, in `[0, d)`) and their matrices, `[k][i][l]` flattened.
    pub phases: Vec<(f64, Vec<f64>)>,
}

impl GreenMatrices {
    /// Number of loads.
    pub fn n_loads(&self) -> usize {
        self.positions_m.len()
    }

    /// Row `W_{k,i}(phase index p, ·)`.
    pub fn row(&self, p: usize, k: usize, i: usize) -> &[f64] {
        let n = self.n_loads();
        let l = self.lags;
        &self.phases[p].1[(k * n + i) * l..(k * n + i + 1) * l]
    }

    /// All weights in table order `[p][k][i][l]`.
    pub fn flat(&self) -> Vec<f64> {
        self.phases
            .iter()
            .flat_map(|(_, w)| w.iter().copied())
            .collect()
    }
}

/// Options of a Green's-matrix computation.
#[derive(Debug, Clone, Copy)]
pub struct MatrixOptions {
    /// Receiver grid points per bay of the hat fields.
    pub points_per_bay: usize,
    /// Band oversampling `q` (band up to `q / (2 dt)`). The hat responses
    /// converge with `q` as the aliases of the hat spectrum above the table's
    /// Nyquist frequency are included: measured on the paper track at 32 steps
    /// per period of 1067 Hz, the harmonic response at 1067 Hz is off by
    /// 2.5e-4 (q = 1), 4.7e-5 (q = 2, default) and 4.6e-6 (q = 4).
    pub oversampling: usize,
}

impl Default for MatrixOptions {
    fn default() -> Self {
        MatrixOptions {
            points_per_bay: 64,
            oversampling: 2,
        }
    }
}

/// Period of the Green's-matrix transforms in memories: the sampled rows
/// carry the response `PERIOD_MEMORIES` memories later as an alias (its
/// size is [`MemoryChoice::periodization_error`]).
pub const PERIOD_MEMORIES: f64 = 2.0;

/// The transform used for a memory of `lags` steps of `dt_s`: period [`PERIOD_MEMORIES`] memories (at least 64 steps).
pub fn matrix_spectrum(dt_s: f64, lags: usize, oversampling: usize) -> Spectrum {
    Spectrum {
        dt_s,
        period_s: (PERIOD_MEMORIES * lags as f64 * dt_s).max(64.0 * dt_s),
        oversampling,
    }
}

/// Green's matrices at the given phases (m) for loads at `positions_m` moving at `speed` with step `dt`.
///
/// `progress(done, total)` is called after each source.
#[allow(clippy::too_many_arguments)]
pub fn green_matrices(
    track: &PeriodicTrack,
    positions_m: &[f64],
    speed_m_per_s: f64,
    dt_s: f64,
    lags: usize,
    phases_m: &[f64],
    opts: &MatrixOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<GreenMatrices, SolveError> {
    let spectrum = matrix_spectrum(dt_s, lags, opts.oversampling);
    let solver = FieldSolver::new(track, &spectrum, opts.points_per_bay)?;
    green_matrices_with(
        &solver,
        positions_m,
        speed_m_per_s,
        lags,
        phases_m,
        progress,
    )
}

/// [`green_matrices`] on a prepared `solver` (its spectrum must be
/// [`matrix_spectrum`] of this `lags`), so that several phase sets of one
/// scenario share its Bloch waves.
pub fn green_matrices_with(
    solver: &FieldSolver,
    positions_m: &[f64],
    speed_m_per_s: f64,
    lags: usize,
    phases_m: &[f64],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<GreenMatrices, SolveError> {
    let d = solver.bay_m();
    let dt_s = solver.spectrum().dt_s;
    let n = positions_m.len();
    let dy = d / solver.points_per_bay() as f64;
    // Distinct sources: (phase + a_k) mod d, rounded to 1e-12 m. A position
    // within 5e-13 m below d (phase + a_k = -1.8 or 3.6 m in floating point)
    // rounds to d: wrapped to 0, the key of the source it is, so that the
    // request's source (k 1e-12 m) keys back to the same source.
    let per_bay = (d * 1e12).round() as i64;
    let key = |x: f64| ((x.rem_euclid(d) * 1e12).round() as i64).rem_euclid(per_bay);
    let mut sources: BTreeMap<i64, (Vec<Range<i64>>, Vec<ReceiverPath>)> = BTreeMap::new();
    let step_m = speed_m_per_s * dt_s;
    let travel = step_m * (lags.saturating_sub(1)) as f64;
    for &phi in phases_m {
        for &ak in positions_m {
            let (ranges, paths) = sources.entry(key(phi + ak)).or_default();
            for &ai in positions_m {
                let hi = ai - ak;
                let lo = hi - travel;
                ranges.push(((lo / dy).floor() as i64 - 3)..((hi / dy).ceil() as i64 + 4));
                // The field is read only along the moving receivers.
                let path = ReceiverPath {
                    start_m: hi,
                    step_m,
                };
                if !paths.contains(&path) {
                    paths.push(path);
                }
            }
        }
    }
    let mut requests: Vec<FieldRequest> = sources
        .iter()
        .map(|(&k, (ranges, paths))| FieldRequest {
            source_m: k as f64 * 1e-12,
            receivers: merge(ranges.clone()),
            samples: lags,
            paths: paths.clone(),
        })
        .collect();
    // Sources of one in-grid fraction side by side: consecutive ones share
    // the offset tables a scratch keeps.
    let fraction = |r: &FieldRequest| solver.grid_fraction_m(r.source_m).map(f64::to_bits);
    requests.sort_by_key(fraction);
    // Each source's field fills every (phase, receiver load) row it serves
    // and is dropped: memory stays at one source's spectra per thread.
    let fill = |request: &FieldRequest,
                scratch: &mut FieldScratch,
                par: Parallelism|
     -> Result<Vec<(usize, usize, Vec<f64>)>, SolveError> {
        let field = solver.field_with(request, scratch, par)?;
        let source = key(request.source_m);
        let mut rows = Vec::new();
        for (p, &phi) in phases_m.iter().enumerate() {
            for (k, &ak) in positions_m.iter().enumerate() {
                if key(phi + ak) != source {
                    continue;
                }
                let mut w = vec![0.0; n * lags];
                for (row, &ai) in w.chunks_exact_mut(lags).zip(positions_m) {
                    for (l, v) in row.iter_mut().enumerate() {
                        let y = ai - ak - speed_m_per_s * dt_s * l as f64;
                        *v = field.interpolate(y, l).ok_or_else(|| {
                            SolveError::internal(
                                "internal: receiver outside its Green's-function grid",
                            )
                        })?;
                    }
                }
                rows.push((p, k, w));
            }
        }
        scratch.recycle(field);
        Ok(rows)
    };
    let total = requests.len();
    let done = AtomicUsize::new(0);
    let tick = || progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
    // Enough sources to keep every thread busy: one source per thread;
    // otherwise each source uses all threads.
    let filled: Vec<Vec<(usize, usize, Vec<f64>)>> = if total >= rayon::current_num_threads() {
        // One scratch per thread at a time, kept across sources (a fresh
        // one per rayon job would fault in its pages every time).
        // A scratch that keeps the request's offset tables if there is one.
        let pool = Mutex::new(Vec::<FieldScratch>::new());
        let take = |r: &FieldRequest| {
            pool.lock()
                .ok()
                .and_then(|mut p| {
                    let i = p.iter().rposition(|s| s.serves(solver, r.source_m));
                    match i {
                        Some(i) => Some(p.swap_remove(i)),
                        None => p.pop(),
                    }
                })
                .unwrap_or_default()
        };
        requests
            .par_iter()
            .map(|r| {
                let mut scratch = take(r);
                let rows = fill(r, &mut scratch, Parallelism::Sequential);
                if let Ok(mut p) = pool.lock() {
                    p.push(scratch);
                }
                tick();
                rows
            })
            .collect::<Result<_, _>>()?
    } else {
        let mut scratch = FieldScratch::default();
        requests
            .iter()
            .map(|r| {
                let rows = fill(r, &mut scratch, Parallelism::Rayon);
                tick();
                rows
            })
            .collect::<Result<_, _>>()?
    };
    let mut phases: Vec<(f64, Vec<f64>)> = phases_m
        .iter()
        .map(|&phi| (phi.rem_euclid(d), vec![0.0; n * n * lags]))
        .collect();
    for (p, k, w) in filled.into_iter().flatten() {
        phases[p].1[k * n * lags..(k + 1) * n * lags].copy_from_slice(&w);
    }
    Ok(GreenMatrices {
        positions_m: positions_m.to_vec(),
        speed_m_per_s,
        dt_s,
        bay_m: d,
        lags,
        phases,
    })
}

/// Sorted ranges, overlapping or touching ones merged.
pub(crate) fn merge(mut ranges: Vec<Range<i64>>) -> Vec<Range<i64>> {
    ranges.sort_by_key(|r| r.start);
    let mut out: Vec<Range<i64>> = Vec::new();
    for r in ranges {
        match out.last_mut() {
            Some(last) if r.start <= last.end => last.end = last.end.max(r.end),
            _ => out.push(r),
        }
    }
    out
}

/// The memory length chosen from the decay of the hat responses.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct MemoryChoice {
    /// Memory `T`, s.
    pub memory_s: f64,
    /// Relative RMS of the response beyond `T` (worst source/receiver pair): the truncation error.
    pub tail_error: f64,
    /// Relative RMS of the response beyond [`PERIOD_MEMORIES`] `T` (worst
    /// pair): a bound of the alias the periodic transform adds to the
    /// sampled rows (the response one period later); `tail_error` where the
    /// probes do not reach that far.
    pub periodization_error: f64,
}

/// The distances `|a_k − a_i|` (m) of every ordered pair of load positions,
/// self-pairs included: where the memory probes listen.
pub fn load_distances(positions_m: &[f64]) -> Vec<f64> {
    positions_m
        .iter()
        .flat_map(|a| positions_m.iter().map(move |b| (a - b).abs()))
        .collect()
}

/// Distance from the rearmost to the foremost load position, m (0 for one load).
pub fn load_span_m(positions_m: &[f64]) -> f64 {
    let hi = positions_m.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x));
    let lo = positions_m.iter().fold(f64::INFINITY, |m, &x| m.min(x));
    (hi - lo).max(0.0)
}

/// Shortest `T` such that the part of the response beyond `T` carries at most `tolerance²` of its energy.
///
/// Probed on the fixed source/receiver pairs of the scenario (sources at
/// mid-span and above a sleeper, receivers at every load distance `|a_k -
/// a_i|`), which decay no faster than the moving ones.
pub fn choose_memory(
    track: &PeriodicTrack,
    distances_m: &[f64],
    dt_s: f64,
    tolerance: f64,
    max_memory_s: f64,
) -> Result<MemoryChoice, SolveError> {
    memory_tail(
        track,
        distances_m,
        dt_s,
        Memory::Tolerance(tolerance),
        max_memory_s,
    )
}

/// The relative RMS tail of the same probe responses beyond a given memory
/// `memory_s` (s), observed over `max(max_memory_s, 2·memory_s)`: what a
/// table cut at `memory_s` leaves out (a given `--memory` too).
pub fn tail_beyond_memory(
    track: &PeriodicTrack,
    distances_m: &[f64],
    dt_s: f64,
    memory_s: f64,
    max_memory_s: f64,
) -> Result<MemoryChoice, SolveError> {
    memory_tail(
        track,
        distances_m,
        dt_s,
        Memory::Given(memory_s),
        max_memory_s.max(2.0 * memory_s),
    )
}

/// What sets the memory: a tail tolerance, or a given length (s).
#[derive(Clone, Copy)]
enum Memory {
    Tolerance(f64),
    Given(f64),
}

fn memory_tail(
    track: &PeriodicTrack,
    distances_m: &[f64],
    dt_s: f64,
    memory: Memory,
    max_memory_s: f64,
) -> Result<MemoryChoice, SolveError> {
    let d = track.bay_m();
    let probe_dt = dt_s.max(5e-5);
    let samples = (max_memory_s / probe_dt).ceil() as usize;
    let spectrum = Spectrum {
        dt_s: probe_dt,
        period_s: 2.2 * max_memory_s,
        oversampling: 1,
    };
    let points = 64usize;
    let dy = d / points as f64;
    let mut js: Vec<i64> = distances_m
        .iter()
        .flat_map(|&x| {
            let j = (x.abs() / dy).round() as i64;
            [j, -j]
        })
        .collect();
    js.sort_unstable();
    js.dedup();
    let requests: Vec<FieldRequest> = [0.0, d / 2.0]
        .iter()
        .map(|&s| FieldRequest {
            source_m: s,
            receivers: merge(js.iter().map(|&j| j..j + 1).collect()),
            samples,
            paths: Vec::new(),
        })
        .collect();
    let fields = hat_fields(track, &spectrum, points, &requests)?;
    let responses: Vec<Vec<f64>> = fields
        .iter()
        .flat_map(|f| {
            js.iter()
                .map(move |&j| (0..samples).map(|m| f.at(j, m).unwrap_or(0.0)).collect())
        })
        .collect();
    // Relative RMS of `h` from sample `from` on.
    let beyond = |h: &[f64], from: usize| {
        let total: f64 = h.iter().map(|v| v * v).sum();
        let tail: f64 = h.iter().skip(from).map(|v| v * v).sum();
        if total > 0.0 {
            (tail / total).sqrt()
        } else {
            0.0
        }
    };
    let mut memory_s: f64 = probe_dt;
    for h in &responses {
        let total: f64 = h.iter().map(|v| v * v).sum();
        if total == 0.0 {
            continue;
        }
        // Tail energy from the end backwards.
        let mut tail = 0.0;
        let mut cut = samples;
        for (m, v) in h.iter().enumerate().rev() {
            let keep = match memory {
                Memory::Tolerance(tolerance) => ((tail + v * v) / total).sqrt() > tolerance,
                Memory::Given(t) => (m as f64) * probe_dt < t,
            };
            if keep {
                break;
            }
            tail += v * v;
            cut = m;
        }
        memory_s = memory_s.max(cut as f64 * probe_dt);
    }
    let cut = (memory_s / probe_dt).round() as usize;
    let worst = |from: usize| {
        responses
            .iter()
            .map(|h| beyond(h, from))
            .fold(0.0, f64::max)
    };
    let tail_error = worst(cut);
    let alias_from = (PERIOD_MEMORIES * memory_s / probe_dt).round() as usize;
    let periodization_error = if alias_from < samples {
        worst(alias_from)
    } else {
        tail_error
    };
    Ok(MemoryChoice {
        memory_s,
        tail_error,
        periodization_error,
    })
}

/// Relative errors of a compaction, against the un-compacted matrices.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct PhaseInterpolationEstimate {
    /// Harmonic response error at the reference frequency for in-phase unit
    /// loads, relative RMS over the interpolated phases (worst load): the
    /// relative RMS error of the kernel's output as the loads cross a bay.
    pub harmonic: f64,
    /// The same at the single worst phase relative to the local response there
    /// (large where the response itself is small, e.g. above a sleeper near the pinned-pinned frequency).
    pub harmonic_worst_local: f64,
    /// Relative L2 error of the interpolated rows over all lags (broadband bound).
    pub broadband: f64,
}

/// Error of linear phase interpolation: `exact` holds 2P phases `j d / 2P`; the even ones form the P-phase table.
pub fn phase_interpolation_error(
    exact: &GreenMatrices,
    f_ref_hz: f64,
) -> PhaseInterpolationEstimate {
    let n = exact.n_loads();
    let two_p = exact.phases.len();
    let mut e = PhaseInterpolationEstimate::default();
    let mut num_h = vec![0.0; n];
    let mut den_h = vec![0.0; n];
    for odd in (1..two_p).step_by(2) {
        let a = &exact.phases[odd - 1].1;
        let b = &exact.phases[(odd + 1) % two_p].1;
        let mid = &exact.phases[odd].1;
        let interp: Vec<f64> = a.iter().zip(b).map(|(x, y)| 0.5 * (x + y)).collect();
        for k in 0..n {
            let span = k * n * exact.lags..(k + 1) * n * exact.lags;
            let h_exact = harmonic_sum(&mid[span.clone()], exact.lags, exact.dt_s, f_ref_hz);
            let h_interp = harmonic_sum(&interp[span.clone()], exact.lags, exact.dt_s, f_ref_hz);
            e.harmonic_worst_local = e
                .harmonic_worst_local
                .max((h_interp - h_exact).norm() / h_exact.norm());
            num_h[k] += (h_interp - h_exact).norm_sqr();
            den_h[k] += h_exact.norm_sqr();
            let num: f64 = interp[span.clone()]
                .iter()
                .zip(&mid[span.clone()])
                .map(|(x, y)| (x - y) * (x - y))
                .sum();
            let den: f64 = mid[span].iter().map(|y| y * y).sum();
            e.broadband = e.broadband.max((num / den).sqrt());
        }
    }
    e.harmonic = num_h
        .iter()
        .zip(&den_h)
        .map(|(a, b)| (a / b).sqrt())
        .fold(0.0, f64::max);
    e
}

/// Worst relative difference over the loads k of the harmonic response at
/// `f_hz` (in-phase unit loads) between phase `pa` of `a` and phase `pb` of
/// the reference `b` (same scenario and lags).
pub fn harmonic_difference(
    a: &GreenMatrices,
    pa: usize,
    b: &GreenMatrices,
    pb: usize,
    f_hz: f64,
) -> f64 {
    let n = a.n_loads();
    let span = |k: usize| k * n * a.lags..(k + 1) * n * a.lags;
    (0..n)
        .map(|k| {
            let ha = harmonic_sum(&a.phases[pa].1[span(k)], a.lags, a.dt_s, f_hz);
            let hb = harmonic_sum(&b.phases[pb].1[span(k)], b.lags, b.dt_s, f_hz);
            (ha - hb).norm() / hb.norm()
        })
        .fold(0.0, f64::max)
}

/// `sum_i sum_l W_{k,i}(l) e^{-i omega l dt}` over the N rows of one receiver (in-phase unit loads).
pub fn harmonic_sum(rows: &[f64], lags: usize, dt_s: f64, f_hz: f64) -> Complex64 {
    let w = 2.0 * PI * f_hz * dt_s;
    rows.chunks(lags)
        .flat_map(|r| r.iter().enumerate())
        .map(|(l, v)| Complex64::from_polar(*v, -w * l as f64))
        .sum()
}

/// Relative L2 error of 16-bit quantisation with one scale per row (worst receiver).
pub fn quantization_error(m: &GreenMatrices) -> f64 {
    let n = m.n_loads();
    let mut worst: f64 = 0.0;
    for (_, w) in &m.phases {
        for k in 0..n {
            let (mut num, mut den) = (0.0, 0.0);
            for row in w[k * n * m.lags..(k + 1) * n * m.lags].chunks(m.lags) {
                let max = row.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let scale = if max > 0.0 { max / 32767.0 } else { 1.0 };
                for v in row {
                    let q = (v / scale).round() * scale;
                    num += (q - v) * (q - v);
                    den += v * v;
                }
            }
            if den > 0.0 {
                worst = worst.max((num / den).sqrt());
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn load_span_is_rearmost_to_foremost_whatever_the_order() {
        assert_eq!(load_span_m(&[0.0]), 0.0);
        assert_eq!(load_span_m(&[1.8, -0.9, 0.0]), 2.7);
    }
    use crate::Track;
    use crate::receptance::ReceptanceSolver;

    #[test]
    fn slow_single_load_sees_the_point_receptance() {
        // At very low speed the moving receptance is the fixed point receptance.
        let t = Track::paper();
        let p = PeriodicTrack::new(&t);
        let dt = 1.0 / (32.0 * 1067.0);
        let lags = 3000;
        let m = green_matrices(
            &p,
            &[0.0],
            0.01,
            dt,
            lags,
            &[0.3],
            &MatrixOptions::default(),
            &|_, _| {},
        )
        .unwrap();
        for f in [200.0, 1067.0] {
            let h = harmonic_sum(m.row(0, 0, 0), lags, dt, f);
            let g = p.point(2.0 * PI * f, 0.3).unwrap();
            // The hat's own spectrum and the piecewise-linear sampling: sinc^2 and aliasing.
            let x = PI * f * dt;
            let hat = (x.sin() / x).powi(2);
            let e = (h - g * hat).norm() / g.norm();
            eprintln!("f={f}: table {h} vs receptance {g} (rel {e:e})");
            assert!(e < 2e-2, "f={f}: {e}");
        }
    }

    #[test]
    fn receiver_grid_converges_next_to_a_sleeper() {
        // One grid step after a sleeper the source and the sleeper (both
        // slope kinks of the Timoshenko rail) are one grid step apart: the
        // stencils must not straddle either. Measured at 64 vs 256 points per
        // bay (harmonic response at 1067 Hz, 90 ms memory): 7.5e-3 with
        // stencils that only avoided the source, 4.9e-4 now; a quarter bay in
        // 2e-5 either way.
        let t = Track::paper();
        let p = PeriodicTrack::new(&t);
        let dt = 1.0 / (32.0 * 1067.0);
        let lags = 1200;
        let run = |m: usize, phase: f64| {
            let o = MatrixOptions {
                points_per_bay: m,
                ..MatrixOptions::default()
            };
            green_matrices(&p, &[0.0, 1.8], 20.0, dt, lags, &[phase], &o, &|_, _| {}).unwrap()
        };
        for (phase, tol) in [(0.6 / 64.0, 1e-3), (0.15, 1e-4)] {
            let e = harmonic_difference(&run(64, phase), 0, &run(256, phase), 0, 1067.0);
            eprintln!("phase {phase}: 64 vs 256 points per bay {e:.2e}");
            assert!(e < tol, "phase {phase}: {e}");
        }
    }

    #[test]
    fn merge_ranges() {
        assert_eq!(merge(vec![5..9, 0..3, 2..4, 9..10]), vec![0..4, 5..10]);
    }
}
