//! Space–time Green's functions: the rail's response to a unit hat pulse, by inverse real FFT of the receptances.
//!
//! The tabulated quantity is `h(x, xi, t)`, the displacement at `x` and time
//! `t` due to a force at `xi` shaped as a unit hat (triangle) of half-width
//! `dt` centred on `t = 0`. Its spectrum `G(x, xi, omega) dt sinc^2(omega
//! dt / 2)` is band-limited, and a load that is piecewise linear between the
//! steps `t_n = n dt` is exactly a sum of such hats, so `w(t_n) = sum_l h(l
//! dt) P(t_{n-l})` holds without further approximation (for a fixed source).
//!
//! One [`HatField`] holds `h(xi + y_j, xi, t_m)` for a source `xi` in the
//! reference bay on a grid of receivers `y_j = j d / M` (`M` points per bay)
//! and times `t_m = m dt`. The frequency integral is the trapezoid rule on
//! `f_k = k / T_p`, `0 <= f_k <= q / (2 dt)`: its time signal is periodic with
//! period `T_p`, so `T_p` is chosen at least twice the memory and the
//! truncated band is checked by the caller against a wider one.

use crate::receptance::{Floquet, PeriodicTrack, SolveError};
use nalgebra::{Matrix4, Vector2};
use num_complex::Complex64;
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner};
use std::f64::consts::PI;
use std::ops::Range;
use std::sync::Arc;

/// How the frequency integral is discretised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spectrum {
    /// Time step of the output samples (and half-width of the hat), s.
    pub dt_s: f64,
    /// Period of the discrete inverse transform `T_p` (= 1 / frequency step), s.
    pub period_s: f64,
    /// Oversampling: the band is `0 ..= q / (2 dt)` and the FFT returns `q` samples per `dt`.
    pub oversampling: usize,
}

impl Spectrum {
    /// FFT length (even; at least `q T_p / dt`, rounded up to a fast size).
    pub fn fft_len(&self) -> usize {
        let n = (self.period_s / self.dt_s).ceil() as usize;
        // Even, so that the transform of the kept samples has a Nyquist bin.
        let n = 2 * fast_len(n.div_ceil(2).max(1));
        n * self.oversampling
    }

    /// Effective period after rounding the FFT length, s.
    pub fn effective_period_s(&self) -> f64 {
        self.fft_len() as f64 * self.dt_s / self.oversampling as f64
    }

    /// Frequencies of the spectrum bins, Hz (`fft_len / 2 + 1` of them).
    pub fn frequencies_hz(&self) -> Vec<f64> {
        let df = 1.0 / self.effective_period_s();
        (0..=self.fft_len() / 2).map(|k| k as f64 * df).collect()
    }

    /// Spectrum of the unit hat of half-width `dt`: `dt sinc^2(omega dt / 2)`.
    pub fn hat(&self, f_hz: f64) -> f64 {
        let x = PI * f_hz * self.dt_s;
        let s = if x.abs() < 1e-8 { 1.0 } else { x.sin() / x };
        self.dt_s * s * s
    }
}

/// Smallest `2^a 3^b 5^c >= n` (sizes rustfft handles fastest).
fn fast_len(n: usize) -> usize {
    let mut best = n.next_power_of_two();
    let mut p5 = 1;
    while p5 < 2 * n {
        let mut p3 = p5;
        while p3 < 2 * n {
            let mut p = p3;
            while p < n {
                p *= 2;
            }
            best = best.min(p);
            p3 *= 3;
        }
        p5 *= 5;
    }
    best
}

/// Where the receivers are, relative to one source.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldRequest {
    /// Source position in the reference bay `[0, d)`, m.
    pub source_m: f64,
    /// Receiver grid index ranges `j` (receiver at `source + j d / M`), disjoint, increasing.
    pub receivers: Vec<Range<i64>>,
    /// Number of time samples `t_m = m dt` wanted, `m = 0 .. samples`.
    pub samples: usize,
}

/// `h(xi + y_j, xi, t_m)` on a receiver grid for one source.
#[derive(Debug, Clone)]
pub struct HatField {
    /// The request this answers.
    pub request: FieldRequest,
    /// Receiver spacing `d / M`, m.
    pub spacing_m: f64,
    /// Sleeper bay d, m (sleepers at multiples of it).
    pub bay_m: f64,
    /// Time step, s.
    pub dt_s: f64,
    /// Values, m/N: row per receiver (in the order of the ranges), `samples` per row.
    values: Vec<f64>,
    /// Start offset in `values` rows of each range.
    range_rows: Vec<usize>,
}

impl HatField {
    /// `h` at grid receiver `j` and sample `m`, or `None` off the grid.
    pub fn at(&self, j: i64, m: usize) -> Option<f64> {
        let n = self.request.samples;
        if m >= n {
            return None;
        }
        self.request
            .receivers
            .iter()
            .zip(&self.range_rows)
            .find(|(r, _)| r.contains(&j))
            .map(|(r, &row0)| self.values[(row0 + (j - r.start) as usize) * n + m])
    }

    /// `h` at receiver offset `y_m` from the source and sample `m`, by 4-point
    /// Lagrange interpolation on the grid. The stencil stays on one side of
    /// every point force — the source (`y = 0`) and the sleepers — where the
    /// Timoshenko rail's slope has a kink (a shear-force jump); where two of
    /// them are closer than three grid steps it uses three or two points.
    pub fn interpolate(&self, y_m: f64, m: usize) -> Option<f64> {
        let u = y_m / self.spacing_m;
        let j0 = u.floor() as i64;
        let frac = u - j0 as f64;
        if frac == 0.0 {
            // Exactly on a grid point: no interpolation error at all.
            return self.at(j0, m);
        }
        // Kinks near the receiver, in grid units from the source.
        let xi = self.request.source_m;
        let n = ((xi + y_m) / self.bay_m).floor();
        let sleeper = |k: f64| ((n + k) * self.bay_m - xi) / self.spacing_m;
        let kinks = [0.0, sleeper(-1.0), sleeper(0.0), sleeper(1.0), sleeper(2.0)];
        // A kink within 1e-9 of a node is at the node: it may bound a stencil.
        let clear = |start: i64, points: i64| {
            let (lo, hi) = (start as f64 + 1e-9, (start + points - 1) as f64 - 1e-9);
            kinks.iter().all(|&k| k <= lo || k >= hi)
        };
        // Four points, centred if possible; else three; else the two around u.
        let (start, points) = [(j0 - 1, 4), (j0, 4), (j0 - 2, 4), (j0, 3), (j0 - 1, 3)]
            .into_iter()
            .find(|&(s, p)| clear(s, p))
            .unwrap_or((j0, 2));
        let t = u - start as f64;
        let mut acc = 0.0;
        for a in 0..points {
            let mut l = 1.0;
            for b in 0..points {
                if a != b {
                    l *= (t - b as f64) / (a as f64 - b as f64);
                }
            }
            acc += l * self.at(start + a, m)?;
        }
        Some(acc)
    }
}

/// Frequencies per block of the spectra: a block of all receivers of one
/// source is computed by one task and stays in L2; the FFT inputs gather
/// contiguous runs of this length from each block.
const BLOCK_BINS: usize = 32;

/// Receivers per tile of one source: the tile's spectra (rows × bins × 16 B,
/// 44 MB at 10,801 bins) are what a thread holds, instead of all its rows.
const TILE_ROWS: usize = 256;

/// Amplitudes of a source's right and left Bloch waves at one bin.
type Amplitudes = (Vector2<Complex64>, Vector2<Complex64>);

/// What every source shares at one frequency bin.
struct Bin {
    fl: Floquet,
    /// Rail transfer matrix over one grid step `d / M`.
    step: Matrix4<Complex64>,
    /// [`offset_table`] of the grid offsets `m d / M` (sources on the grid use it as is).
    grid: Vec<[Complex64; 4]>,
    /// Hat spectrum times the frequency step (the trapezoid weight).
    weight: f64,
}

impl Bin {
    /// The offset table of `source`: the shared grid table, or its own in `own`.
    fn offsets<'a>(
        &'a self,
        source: &GridSource,
        per_bay: usize,
        own: &'a mut Vec<[Complex64; 4]>,
    ) -> &'a [[Complex64; 4]] {
        match source.fraction_m {
            None => &self.grid,
            Some(e) => {
                *own = offset_table(&self.fl, &self.fl.transfer(e), &self.step, per_bay);
                own
            }
        }
    }
}

/// Whether a computation may spread over rayon's threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parallelism {
    /// On the calling thread only (the caller parallelises at a coarser level).
    Sequential,
    /// On rayon's global pool.
    Rayon,
}

/// Zero the imaginary parts of the first and last bins of a real signal's half spectrum.
fn real_ends(half: &mut [Complex64]) {
    if let Some(first) = half.first_mut() {
        first.im = 0.0;
    }
    if let Some(last) = half.last_mut() {
        last.im = 0.0;
    }
}

/// Working memory of [`FieldSolver::field_with`]: one tile's spectra, and
/// the value buffer of a field handed back with [`FieldScratch::recycle`].
#[derive(Debug, Default)]
pub struct FieldScratch {
    spectra: Vec<Complex64>,
    values: Vec<f64>,
}

impl FieldScratch {
    /// Keep the memory of a field that is no longer needed for the next one.
    pub fn recycle(&mut self, field: HatField) {
        self.values = field.values;
    }
}

/// Hat fields of any number of sources on one periodic track and spectrum.
///
/// Construction solves the Bloch waves once per frequency bin (in parallel);
/// [`FieldSolver::field`] then costs only the receptances on the receiver
/// grid and one inverse real FFT per receiver, so sources computed one by one
/// share that work and only one source's spectra are held at a time.
pub struct FieldSolver {
    spectrum: Spectrum,
    points_per_bay: usize,
    bay_m: f64,
    bins: Vec<Bin>,
    /// For every bin of the `q` times shorter transform, the bins folded onto it.
    fold: Vec<Vec<Alias>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
}

impl FieldSolver {
    /// Bloch waves of `track` at every bin of `spectrum`, receivers `points_per_bay` per bay.
    pub fn new(
        track: &PeriodicTrack,
        spectrum: &Spectrum,
        points_per_bay: usize,
    ) -> Result<Self, SolveError> {
        let d = track.bay_m();
        let dy = d / points_per_bay as f64;
        let df = 1.0 / spectrum.effective_period_s();
        let bins = spectrum
            .frequencies_hz()
            .par_iter()
            .map(|&f| {
                let fl = track.floquet(2.0 * PI * f)?;
                let step = fl.transfer(dy);
                Ok(Bin {
                    grid: offset_table(&fl, &Matrix4::identity(), &step, points_per_bay),
                    step,
                    weight: spectrum.hat(f) * df,
                    fl,
                })
            })
            .collect::<Result<Vec<_>, SolveError>>()?;
        let short_len = spectrum.fft_len() / spectrum.oversampling.max(1);
        let c2r = RealFftPlanner::<f64>::new().plan_fft_inverse(short_len);
        Ok(FieldSolver {
            spectrum: *spectrum,
            points_per_bay,
            bay_m: d,
            fold: fold_map(bins.len(), spectrum.oversampling, short_len / 2 + 1),
            bins,
            c2r,
        })
    }

    /// The spectrum this solver integrates.
    pub fn spectrum(&self) -> &Spectrum {
        &self.spectrum
    }

    /// Sleeper bay d, m.
    pub fn bay_m(&self) -> f64 {
        self.bay_m
    }

    /// Receiver grid points per bay M.
    pub fn points_per_bay(&self) -> usize {
        self.points_per_bay
    }

    /// The hat field of one source (parallel over frequency blocks, then receivers).
    ///
    /// Fails if `request.samples * dt` exceeds half the transform period (the
    /// response would wrap around) or if a source system is singular.
    pub fn field(&self, request: &FieldRequest) -> Result<HatField, SolveError> {
        self.field_with(request, &mut FieldScratch::default(), Parallelism::Rayon)
    }

    /// [`FieldSolver::field`] with the spectra held in `scratch`, which keeps
    /// its memory for the next source (no fresh pages to fault in per source),
    /// on rayon's threads or on the caller's only.
    pub fn field_with(
        &self,
        request: &FieldRequest,
        scratch: &mut FieldScratch,
        par: Parallelism,
    ) -> Result<HatField, SolveError> {
        let dt = self.spectrum.dt_s;
        if request.samples as f64 * dt > 0.5 * self.spectrum.effective_period_s() {
            return Err(SolveError::at(
                0.0,
                "memory longer than half the transform period (would wrap around)",
            ));
        }
        let rows = receiver_count(&request.receivers);
        if rows == 0 {
            return Err(SolveError::at(
                0.0,
                "internal: a Green's-function request without receivers",
            ));
        }
        let xi = request.source_m;
        let source = GridSource::of(xi, self.bay_m, self.points_per_bay);
        // The source's wave amplitudes at every bin, shared by its row tiles.
        let amplitude = |bin: &Bin| {
            bin.fl
                .source_in_bay(xi, &bin.fl.transfer(xi), 1.0, 0.0)
                .map(|s| s.amplitudes())
        };
        let amplitudes: Vec<Amplitudes> = match par {
            Parallelism::Rayon => self
                .bins
                .par_iter()
                .map(amplitude)
                .collect::<Result<_, _>>(),
            Parallelism::Sequential => self.bins.iter().map(amplitude).collect::<Result<_, _>>(),
        }?;
        let samples = request.samples;
        // Every value is written by its tile: a recycled buffer needs no clearing.
        let mut values = std::mem::take(&mut scratch.values);
        values.resize(rows * samples, 0.0);
        let mut first = 0;
        for tile in row_tiles(&request.receivers, TILE_ROWS) {
            let tile_rows = receiver_count(&tile);
            let out = &mut values[first * samples..(first + tile_rows) * samples];
            self.tile(
                &source,
                &amplitudes,
                &tile,
                tile_rows,
                samples,
                &mut scratch.spectra,
                out,
                par,
            )?;
            first += tile_rows;
        }
        let range_rows = request
            .receivers
            .iter()
            .scan(0, |row, r| {
                let first = *row;
                *row += receiver_count(std::slice::from_ref(r));
                Some(first)
            })
            .collect();
        Ok(HatField {
            request: request.clone(),
            spacing_m: self.bay_m / self.points_per_bay as f64,
            bay_m: self.bay_m,
            dt_s: dt,
            values,
            range_rows,
        })
    }
}

impl FieldSolver {
    /// Hat responses of the receivers `ranges` (`rows` of them) of one source
    /// into `out` (`rows * samples`), through the block-major `spectra`.
    #[allow(clippy::too_many_arguments)]
    fn tile(
        &self,
        source: &GridSource,
        amplitudes: &[Amplitudes],
        ranges: &[Range<i64>],
        rows: usize,
        samples: usize,
        spectra: &mut Vec<Complex64>,
        out: &mut [f64],
        par: Parallelism,
    ) -> Result<(), SolveError> {
        // Block-major spectra of the folded (q times shorter) transform:
        // block b holds, receiver by receiver, its BLOCK_BINS folded bins.
        // Every entry read below is written first, so the buffer is only
        // grown, never cleared.
        let n_folded = self.fold.len();
        let len = rows * n_folded.next_multiple_of(BLOCK_BINS);
        if spectra.len() < len {
            spectra.resize(len, Complex64::new(0.0, 0.0));
        }
        let blocks = &mut spectra[..len];
        let block_len = rows * BLOCK_BINS;
        let last_bin = self.bins.len() - 1;
        // Folding here rather than per row afterwards: the spectra of one
        // tile are q times smaller and are read once.
        let fill_block =
            |(column, own): &mut (Vec<Complex64>, Vec<[Complex64; 4]>),
             (block, folded): (&mut [Complex64], &[Vec<Alias>])| {
                for (f, aliases) in folded.iter().enumerate() {
                    for (a, alias) in aliases.iter().enumerate() {
                        let (bin, amp) = match (self.bins.get(alias.bin), amplitudes.get(alias.bin))
                        {
                            (Some(b), Some(a)) => (b, a),
                            _ => {
                                return Err(SolveError::at(
                                    0.0,
                                    "internal: alias outside the band",
                                ));
                            }
                        };
                        column.clear();
                        let offsets = bin.offsets(source, self.points_per_bay, own);
                        receptance_on_grid(&bin.fl, offsets, source.index, amp, ranges, column)?;
                        // DC and Nyquist bins of a real signal are real.
                        let real = alias.bin == 0 || alias.bin == last_bin;
                        for (run, g) in block.chunks_exact_mut(BLOCK_BINS).zip(column.iter()) {
                            let g = if real {
                                Complex64::new(g.re, 0.0)
                            } else if alias.conjugate {
                                g.conj()
                            } else {
                                *g
                            } * bin.weight;
                            run[f] = if a == 0 { g } else { run[f] + g };
                        }
                    }
                }
                Ok::<(), SolveError>(())
            };
        let block_state = || (Vec::with_capacity(rows), Vec::new());
        match par {
            Parallelism::Rayon => blocks
                .par_chunks_mut(block_len)
                .zip(self.fold.par_chunks(BLOCK_BINS))
                .try_for_each_init(block_state, fill_block)?,
            Parallelism::Sequential => {
                let mut state = block_state();
                blocks
                    .chunks_mut(block_len)
                    .zip(self.fold.chunks(BLOCK_BINS))
                    .try_for_each(|job| fill_block(&mut state, job))?
            }
        }
        let blocks = &*blocks;
        let row_state = || {
            (
                self.c2r.make_input_vec(),
                self.c2r.make_output_vec(),
                self.c2r.make_scratch_vec(),
            )
        };
        let transform_row =
            |(input, output, scratch): &mut (Vec<Complex64>, Vec<f64>, Vec<Complex64>),
             (row, out): (usize, &mut [f64])| {
                let runs = blocks
                    .chunks_exact(block_len)
                    .map(|b| &b[row * BLOCK_BINS..(row + 1) * BLOCK_BINS]);
                for (dst, run) in input.chunks_mut(BLOCK_BINS).zip(runs) {
                    dst.copy_from_slice(&run[..dst.len()]);
                }
                real_ends(input);
                // Lengths come from the plan itself: process cannot fail.
                let _ = self.c2r.process_with_scratch(input, output, scratch);
                for (o, v) in out.iter_mut().zip(output.iter()) {
                    *o = *v;
                }
            };
        match par {
            Parallelism::Rayon => out
                .par_chunks_mut(samples.max(1))
                .enumerate()
                .for_each_init(row_state, transform_row),
            Parallelism::Sequential => {
                let mut state = row_state();
                out.chunks_mut(samples.max(1))
                    .enumerate()
                    .for_each(|job| transform_row(&mut state, job))
            }
        }
        Ok(())
    }
}

/// Number of grid receivers in `ranges`.
fn receiver_count(ranges: &[Range<i64>]) -> usize {
    ranges.iter().map(|r| (r.end - r.start) as usize).sum()
}

/// `ranges` cut into consecutive tiles of at most `max_rows` receivers.
fn row_tiles(ranges: &[Range<i64>], max_rows: usize) -> Vec<Vec<Range<i64>>> {
    let mut tiles = vec![Vec::new()];
    let mut room = max_rows as i64;
    for r in ranges {
        let mut start = r.start;
        while start < r.end {
            if room == 0 {
                tiles.push(Vec::new());
                room = max_rows as i64;
            }
            let end = r.end.min(start + room);
            if let Some(t) = tiles.last_mut() {
                t.push(start..end);
            }
            room -= end - start;
            start = end;
        }
    }
    tiles
}

/// Compute the hat fields of all `requests` on the periodic track (see [`FieldSolver`]).
///
/// `points_per_bay` is `M`; every request's samples must satisfy
/// `samples * dt < effective_period / 2` (checked).
pub fn hat_fields(
    track: &PeriodicTrack,
    spectrum: &Spectrum,
    points_per_bay: usize,
    requests: &[FieldRequest],
) -> Result<Vec<HatField>, SolveError> {
    let solver = FieldSolver::new(track, spectrum, points_per_bay)?;
    requests.iter().map(|r| solver.field(r)).collect()
}

/// One bin of the full half spectrum that lands on a bin of the folded one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Alias {
    /// Bin of the full half spectrum.
    bin: usize,
    /// It lands as its complex conjugate (it stands for a bin above `N/2`).
    conjugate: bool,
}

/// Which bins of the half spectrum of a real signal (`full_len = N/2 + 1`,
/// N even, `N = q n`) sum to each bin of the half spectrum of its every
/// `q`-th sample (`out_len = n/2 + 1`), for unnormalised inverse transforms:
/// `Y[k] = sum_r X[k + r n]`, with `X[N - k] = conj(X[k])` above `N/2`.
fn fold_map(full_len: usize, q: usize, out_len: usize) -> Vec<Vec<Alias>> {
    let big = 2 * (full_len - 1);
    let n = big / q.max(1);
    (0..out_len)
        .map(|k| {
            (0..q.max(1))
                .map(|r| k + r * n)
                .filter(|&idx| idx < big)
                .map(|idx| {
                    if idx < full_len {
                        Alias {
                            bin: idx,
                            conjugate: false,
                        }
                    } else {
                        Alias {
                            bin: big - idx,
                            conjugate: true,
                        }
                    }
                })
                .collect()
        })
        .collect()
}

/// Where a source sits on the receiver grid: `xi = j0 d / M + e`, `0 <= e < d / M`.
struct GridSource {
    /// Grid index `j0` of the point at or just left of the source.
    index: i64,
    /// `e`, or `None` when the source is on a grid point (to 1e-9 of a step).
    fraction_m: Option<f64>,
}

impl GridSource {
    fn of(xi_m: f64, bay_m: f64, per_bay: usize) -> Self {
        let u = xi_m / (bay_m / per_bay as f64);
        let nearest = u.round();
        if (u - nearest).abs() < 1e-9 {
            GridSource {
                index: nearest as i64,
                fraction_m: None,
            }
        } else {
            GridSource {
                index: u.floor() as i64,
                fraction_m: Some((u - u.floor()) * bay_m / per_bay as f64),
            }
        }
    }
}

/// For the `M` in-bay offsets `s_m = e + m d / M` (`b_e = B(e)`, `step =
/// B(d / M)`): row 0 of `B(s_m)` times the right waves' and the left waves'
/// states at sleeper 0, `[right_0, right_1, left_0, left_1]`. The receptance
/// at `bay d + s_m` is then two products with the waves' amplitudes there.
fn offset_table(
    fl: &Floquet,
    b_e: &Matrix4<Complex64>,
    step: &Matrix4<Complex64>,
    per_bay: usize,
) -> Vec<[Complex64; 4]> {
    let (right, _, left, _) = fl.waves();
    let mut r = b_e.row(0).into_owned();
    (0..per_bay)
        .map(|_| {
            let a = r * right;
            let b = r * left;
            r *= step;
            [a[0], a[1], b[0], b[1]]
        })
        .collect()
}

/// `G(xi + j dy, xi, omega)` at the grid receivers `ranges` of a source at
/// grid index `j0` with wave amplitudes `amp` (`offsets` from [`offset_table`]
/// for its in-grid fraction), appended to `out`.
fn receptance_on_grid(
    fl: &Floquet,
    offsets: &[[Complex64; 4]],
    j0: i64,
    amp: &Amplitudes,
    ranges: &[Range<i64>],
    out: &mut Vec<Complex64>,
) -> Result<(), SolveError> {
    let (alpha, beta) = amp;
    let (_, mu_r, _, mu_l) = fl.waves();
    let per = offsets.len() as i64;
    for range in ranges {
        let mut j = range.start;
        // Runs of receivers in one bay on one side of the source share the
        // waves' amplitudes there: right waves for j >= 0, left ones below.
        while j < range.end {
            let g = j0 + j;
            let bay = g.div_euclid(per) as i32;
            let m = g.rem_euclid(per);
            let mut stop = (j + per - m).min(range.end);
            if j < 0 {
                stop = stop.min(0);
            }
            let (c0, c1, lane) = if j >= 0 {
                (
                    mu_r[0].powi(bay) * alpha[0],
                    mu_r[1].powi(bay) * alpha[1],
                    0,
                )
            } else {
                (mu_l[0].powi(bay) * beta[0], mu_l[1].powi(bay) * beta[1], 2)
            };
            let run = offsets
                .get(m as usize..(m + stop - j) as usize)
                .ok_or_else(|| {
                    SolveError::at(fl.omega(), "internal: receiver run outside the bay")
                })?;
            out.extend(run.iter().map(|t| t[lane] * c0 + t[lane + 1] * c1));
            j = stop;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Track;
    use crate::receptance::ReceptanceSolver;

    #[test]
    fn folded_spectrum_gives_every_qth_sample() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut planner = RealFftPlanner::<f64>::new();
        // Even and odd short lengths n, q = 1 ..= 4.
        for (n, q) in [(10, 1), (12, 2), (15, 2), (8, 3), (9, 4), (6480, 2)] {
            let big = planner.plan_fft_inverse(n * q);
            let small = planner.plan_fft_inverse(n);
            let mut x = big.make_input_vec();
            for v in x.iter_mut() {
                *v = Complex64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            }
            x[0].im = 0.0;
            let last = x.len() - 1;
            x[last].im = 0.0;
            let mut y = small.make_input_vec();
            let map = fold_map(x.len(), q, y.len());
            for (y, aliases) in y.iter_mut().zip(&map) {
                *y = aliases
                    .iter()
                    .map(|a| {
                        if a.conjugate {
                            x[a.bin].conj()
                        } else {
                            x[a.bin]
                        }
                    })
                    .sum();
            }
            y[0].im = 0.0;
            if n % 2 == 0 {
                let last = y.len() - 1;
                y[last].im = 0.0;
            }
            let mut full = big.make_output_vec();
            big.process(&mut x.clone(), &mut full).unwrap();
            let mut dec = small.make_output_vec();
            small.process(&mut y, &mut dec).unwrap();
            for (m, v) in dec.iter().enumerate() {
                let e = full[m * q];
                assert!(
                    (v - e).abs() < 1e-9 * (n * q) as f64,
                    "n={n} q={q} m={m}: {v} vs {e}"
                );
            }
        }
    }

    #[test]
    fn fast_lengths() {
        assert_eq!(fast_len(1000), 1000);
        assert_eq!(fast_len(1001), 1024);
        assert_eq!(fast_len(6827), 6912);
    }

    #[test]
    fn grid_receptance_matches_the_solver() {
        let t = Track::paper();
        let p = PeriodicTrack::new(&t);
        let req = FieldRequest {
            source_m: 0.17,
            receivers: vec![-150..-140, -5..7, 200..203],
            samples: 1,
        };
        // Off the grid (0.17 m: its own offset table) and on it (shared table).
        for xi in [0.17, 10.0 * 0.6 / 64.0, 0.0] {
            let req = FieldRequest {
                source_m: xi,
                ..req.clone()
            };
            let grid_source = GridSource::of(xi, 0.6, 64);
            assert_eq!(grid_source.fraction_m.is_none(), xi != 0.17);
            for f in [0.0, 90.0, 1070.0, 9000.0] {
                let fl = p.floquet(2.0 * PI * f).unwrap();
                let step = fl.transfer(0.6 / 64.0);
                let bin = Bin {
                    grid: offset_table(&fl, &Matrix4::identity(), &step, 64),
                    step,
                    weight: 1.0,
                    fl,
                };
                let mut own = Vec::new();
                let offsets = bin.offsets(&grid_source, 64, &mut own);
                let mut out = Vec::new();
                let amp = bin.fl.source(xi, 1.0, 0.0).unwrap().amplitudes();
                let ranges = &req.receivers;
                receptance_on_grid(&bin.fl, offsets, grid_source.index, &amp, ranges, &mut out)
                    .unwrap();
                let js: Vec<i64> = req.receivers.iter().flat_map(|r| r.clone()).collect();
                assert_eq!(js.len(), out.len());
                let src = bin.fl.source(xi, 1.0, 0.0).unwrap();
                for (j, g) in js.iter().zip(&out) {
                    let exact = bin.fl.state(&src, xi + *j as f64 * 0.6 / 64.0)[0];
                    assert!(
                        (g - exact).norm() <= 1e-9 * exact.norm() + 1e-22,
                        "xi={xi} f={f} j={j}: {g} vs {exact}"
                    );
                }
            }
        }
    }

    #[test]
    fn static_response_is_the_area_under_the_hat_response() {
        // sum_m h(t_m) = static receptance (a constant load is a train of hats).
        let t = Track::paper();
        let p = PeriodicTrack::new(&t);
        let spec = Spectrum {
            dt_s: 1e-4,
            period_s: 2.0,
            oversampling: 2,
        };
        let req = FieldRequest {
            source_m: 0.3,
            receivers: vec![0..1, 96..97],
            samples: 9000,
        };
        let f = hat_fields(&p, &spec, 64, &[req]).unwrap();
        for (j, x) in [(0, 0.3), (96, 0.3 + 0.9)] {
            let sum: f64 = (0..9000).map(|m| f[0].at(j, m).unwrap()).sum();
            let g0 = p.responses(0.0, 0.3, &[x]).unwrap()[0][0].re;
            assert!(
                (sum - g0).abs() < 2e-3 * g0.abs(),
                "j={j}: {sum:e} vs {g0:e}"
            );
        }
    }
}
