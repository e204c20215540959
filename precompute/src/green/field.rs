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

use super::grid::{
    Amplitudes, GridSource, RunTerm, TABLE_LANES, grid_runs, offset_table, plain_plus_conjugate,
};
use super::path::{FieldRequest, Span, kept_samples};
use super::spectrum::{Alias, Spectrum, fold_map};
use crate::receptance::{BlochWaves, PeriodicTrack, SolveError};
use nalgebra::Matrix4;
use num_complex::Complex64;
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner};
use std::f64::consts::PI;
use std::ops::Range;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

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
    /// Values, m/N: the kept samples of each receiver (in the order of the ranges).
    values: Vec<f64>,
    /// Kept samples of every row, row by row.
    spans: Vec<Span>,
    /// Row `r`'s spans are `spans[row_spans[r]..row_spans[r + 1]]`.
    row_spans: Vec<usize>,
    /// First row of each range.
    range_rows: Vec<usize>,
}

impl HatField {
    /// `h` at grid receiver `j` and sample `m`, or `None` off the grid (or
    /// off the samples the request's paths keep).
    pub fn at(&self, j: i64, m: usize) -> Option<f64> {
        let row = self
            .request
            .receivers
            .iter()
            .zip(&self.range_rows)
            .find(|(r, _)| r.contains(&j))
            .map(|(r, &row0)| row0 + (j - r.start) as usize)?;
        let spans = self
            .spans
            .get(*self.row_spans.get(row)?..*self.row_spans.get(row + 1)?)?;
        let span = spans.iter().find(|s| s.samples.contains(&m))?;
        self.values
            .get(span.offset + m - span.samples.start)
            .copied()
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

/// Receivers whose spectra are gathered and transformed together.
const ROW_GROUP: usize = 8;

/// Largest band oversampling `q` a [`FieldSolver`] takes (each folded bin
/// sums at most `q` bins, held on the stack).
pub const MAX_OVERSAMPLING: usize = 4;

/// Receivers per tile of one source: the tile's spectra (rows × bins × 16 B,
/// 44 MB at 10,801 bins) are what a thread holds, instead of all its rows.
const TILE_ROWS: usize = 256;

/// What every source shares at one frequency bin.
struct Bin {
    fl: BlochWaves,
    /// Rail transfer matrix over one grid step `d / M`.
    step: Matrix4<Complex64>,
    /// [`offset_table`] of the grid offsets `m d / M` (sources on the grid use it as is).
    grid: Vec<f64>,
    /// Hat spectrum times the frequency step (the trapezoid weight).
    weight: f64,
}

/// The offset tables of every bin for the sources at one in-grid fraction
/// `e` off the grid. Every source at that fraction needs the same ones, so a
/// [`FieldScratch`] keeps the last computed for its next source and every
/// row tile (recomputing them per tile was half the cost of an off-grid
/// source).
#[derive(Debug)]
struct FractionTables {
    /// The solver they belong to ([`FieldSolver::id`]).
    solver: u64,
    /// `e.to_bits()`: exact, so a cached table is the one a recomputation would give.
    fraction_bits: u64,
    /// Bin `b`'s table is the `b`-th of `bins` consecutive [`offset_table`]s.
    tables: Vec<f64>,
}

/// Where a source's offset tables are.
#[derive(Clone, Copy)]
enum Offsets<'a> {
    /// On the grid: the solver's shared [`Bin::grid`] tables.
    Grid,
    /// Off it: the [`FractionTables`] of its fraction.
    Fraction(&'a [f64]),
}

impl Offsets<'_> {
    /// The offset table of bin `b` (`bin` is `bins[b]`, `per_bay` points per bay).
    fn of<'a>(&'a self, bin: &'a Bin, b: usize, per_bay: usize) -> &'a [f64] {
        let len = 2 * TABLE_LANES * per_bay;
        match self {
            Offsets::Grid => &bin.grid,
            Offsets::Fraction(t) => t.get(b * len..(b + 1) * len).unwrap_or(&[]),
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
    spectra: Vec<f64>,
    values: Vec<f64>,
    /// The offset tables of the last off-grid source's fraction.
    fraction: Option<FractionTables>,
}

impl FieldScratch {
    /// Keep the memory of a field that is no longer needed for the next one.
    pub fn recycle(&mut self, field: HatField) {
        self.values = field.values;
    }

    /// Whether the offset tables it keeps are those a source at `source_m`
    /// on `solver` needs (always for a source on the grid, which needs none
    /// of its own): such a source costs no recomputation of them.
    pub fn serves(&self, solver: &FieldSolver, source_m: f64) -> bool {
        match solver.grid_source(source_m).fraction_m {
            None => true,
            Some(e) => self
                .fraction
                .as_ref()
                .is_some_and(|t| t.solver == solver.id && t.fraction_bits == e.to_bits()),
        }
    }
}

/// Hat fields of any number of sources on one periodic track and spectrum.
///
/// Construction solves the Bloch waves once per frequency bin (in parallel);
/// [`FieldSolver::field`] then costs only the receptances on the receiver
/// grid and one inverse real FFT per receiver, so sources computed one by one
/// share that work and only one source's spectra are held at a time.
pub struct FieldSolver {
    /// Unique among the solvers of the process: what a [`FieldScratch`]'s
    /// cached tables are keyed by.
    id: u64,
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
        if !(1..=MAX_OVERSAMPLING).contains(&spectrum.oversampling) {
            return Err(SolveError::internal(
                "internal: band oversampling outside 1 ..= MAX_OVERSAMPLING",
            ));
        }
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
        static NEXT_ID: AtomicU64 = AtomicU64::new(0);
        Ok(FieldSolver {
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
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

    /// The in-grid fraction `e` of a source at `source_m` (m): sources of
    /// one fraction share their offset tables (`None`: on the grid).
    pub fn grid_fraction_m(&self, source_m: f64) -> Option<f64> {
        self.grid_source(source_m).fraction_m
    }

    fn grid_source(&self, source_m: f64) -> GridSource {
        GridSource::of(source_m, self.bay_m, self.points_per_bay)
    }

    /// The offset tables of `source` (the fraction's, cached in `cache`).
    fn offsets<'a>(
        &self,
        source: &GridSource,
        cache: &'a mut Option<FractionTables>,
        par: Parallelism,
    ) -> Offsets<'a> {
        let Some(e) = source.fraction_m else {
            return Offsets::Grid;
        };
        let fresh = |t: &FractionTables| t.solver == self.id && t.fraction_bits == e.to_bits();
        if !cache.as_ref().is_some_and(fresh) {
            let per_bay = self.points_per_bay;
            let table = |bin: &Bin| offset_table(&bin.fl, &bin.fl.transfer(e), &bin.step, per_bay);
            // The old tables' memory is reused.
            let mut tables = cache.take().map(|t| t.tables).unwrap_or_default();
            tables.clear();
            match par {
                Parallelism::Rayon => {
                    let per_bin: Vec<_> = self.bins.par_iter().map(table).collect();
                    tables.extend(per_bin.into_iter().flatten());
                }
                Parallelism::Sequential => tables.extend(self.bins.iter().flat_map(table)),
            }
            *cache = Some(FractionTables {
                solver: self.id,
                fraction_bits: e.to_bits(),
                tables,
            });
        }
        match cache {
            Some(t) => Offsets::Fraction(&t.tables),
            None => Offsets::Grid,
        }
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
            return Err(SolveError::general(
                "memory longer than half the transform period (would wrap around)",
            ));
        }
        let rows = receiver_count(&request.receivers);
        if rows == 0 {
            return Err(SolveError::internal(
                "internal: a Green's-function request without receivers",
            ));
        }
        let xi = request.source_m;
        let source = self.grid_source(xi);
        let offsets = self.offsets(&source, &mut scratch.fraction, par);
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
        // The samples every row keeps, and where they go.
        let dy = self.bay_m / self.points_per_bay as f64;
        let mut spans = Vec::new();
        let mut row_spans = vec![0];
        let mut kept = 0;
        for j in request.receivers.iter().flat_map(|r| r.clone()) {
            for samples in kept_samples(request, j, dy) {
                let len = samples.len();
                spans.push(Span {
                    samples,
                    offset: kept,
                });
                kept += len;
            }
            row_spans.push(spans.len());
        }
        // Every value is written by its tile: a recycled buffer needs no clearing.
        let mut values = std::mem::take(&mut scratch.values);
        values.resize(kept, 0.0);
        let mut first = 0;
        for tile in row_tiles(&request.receivers, TILE_ROWS) {
            let tile_rows = receiver_count(&tile);
            let rows = &row_spans[first..=first + tile_rows];
            let (start, end) = (spans[rows[0]..].first(), spans[..rows[tile_rows]].last());
            let values_range = match (start, end) {
                (Some(s), Some(e)) if rows[0] < rows[tile_rows] => {
                    s.offset..e.offset + e.samples.len()
                }
                _ => 0..0,
            };
            self.tile(
                &source,
                offsets,
                &amplitudes,
                &tile,
                TileRows {
                    spans: &spans,
                    row_spans: rows,
                },
                &mut scratch.spectra,
                &mut values[values_range],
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
            spacing_m: dy,
            bay_m: self.bay_m,
            dt_s: dt,
            values,
            spans,
            row_spans,
            range_rows,
        })
    }
}

/// The rows of one tile: row `r` keeps `spans[row_spans[r]..row_spans[r + 1]]`.
#[derive(Clone, Copy)]
struct TileRows<'a> {
    spans: &'a [Span],
    row_spans: &'a [usize],
}

impl TileRows<'_> {
    fn count(&self) -> usize {
        self.row_spans.len().saturating_sub(1)
    }

    /// The spans of row `r` of the tile.
    fn of(&self, r: usize) -> &[Span] {
        match (self.row_spans.get(r), self.row_spans.get(r + 1)) {
            (Some(&a), Some(&b)) => self.spans.get(a..b).unwrap_or(&[]),
            _ => &[],
        }
    }
}

/// Entries of one row group in one block of the spectra: for each of the
/// block's bins, the group's real parts, then its imaginary parts.
const GROUP_BLOCK_LEN: usize = BLOCK_BINS * 2 * ROW_GROUP;

/// Where the receivers `rows` of a tile keep bin `bin` of one block of the
/// spectra: receiver `r` in group `r / ROW_GROUP`, at `r % ROW_GROUP` of the
/// group's real parts (then imaginary parts) of the bin.
struct SpectraSlots<'a> {
    block: &'a mut [f64],
    bin: usize,
    rows: Range<usize>,
}

impl SpectraSlots<'_> {
    /// The slots of the rows as runs within one group each: `(i, re, im)`
    /// for the rows from `rows.start + i` on.
    #[inline(always)]
    fn for_each_part(self, mut part: impl FnMut(usize, &mut [f64], &mut [f64])) {
        let mut row = self.rows.start;
        while row < self.rows.end {
            let (group, within) = (row / ROW_GROUP, row % ROW_GROUP);
            let take = (ROW_GROUP - within).min(self.rows.end - row);
            let at = group * GROUP_BLOCK_LEN + self.bin * 2 * ROW_GROUP;
            let Some(bin) = self.block.get_mut(at..at + 2 * ROW_GROUP) else {
                return;
            };
            let (re, im) = bin.split_at_mut(ROW_GROUP);
            part(
                row - self.rows.start,
                &mut re[within..within + take],
                &mut im[within..within + take],
            );
            row += take;
        }
    }

    /// Every slot set to `value(i)` for its row `rows.start + i`.
    fn fill(self, value: impl Fn(usize) -> Complex64) {
        self.for_each_part(|from, re, im| {
            for (i, (re, im)) in re.iter_mut().zip(im).enumerate() {
                let v = value(from + i);
                (*re, *im) = (v.re, v.im);
            }
        });
    }
}

/// The receptances of a run where a plain and a conjugated alias meet
/// ([`plain_plus_conjugate`]), as a [`pulp::WithSimd`] operation: inlined
/// into pulp's function compiled for the processor's widest vectors (the
/// default target has SSE2's two lanes only).
struct PlainPlusConjugate<'t, 'o> {
    a: &'t RunTerm<'t>,
    b: &'t RunTerm<'t>,
    slots: SpectraSlots<'o>,
}

impl pulp::WithSimd for PlainPlusConjugate<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let (a, b) = (self.a, self.b);
        self.slots
            .for_each_part(|from, re, im| plain_plus_conjugate(a, b, from, re, im));
    }
}

impl FieldSolver {
    /// Hat responses of the receivers `ranges` of one source, the samples
    /// `kept` of each, into `out` (row by row), through the block-major `spectra`.
    #[allow(clippy::too_many_arguments)]
    fn tile(
        &self,
        source: &GridSource,
        offsets: Offsets<'_>,
        amplitudes: &[Amplitudes],
        ranges: &[Range<i64>],
        kept: TileRows<'_>,
        spectra: &mut Vec<f64>,
        out: &mut [f64],
        par: Parallelism,
    ) -> Result<(), SolveError> {
        let rows = kept.count();
        // Block-major spectra of the folded (q times shorter) transform:
        // block b holds its BLOCK_BINS folded bins of every receiver, group
        // by group of ROW_GROUP receivers (see `SpectraSlot`), so that a
        // run's receptances are contiguous and a group's FFT inputs gather
        // contiguous memory. Every entry read below is written first, so the
        // buffer is only grown, never cleared.
        let n_folded = self.fold.len();
        let groups = rows.div_ceil(ROW_GROUP);
        let block_len = groups * GROUP_BLOCK_LEN;
        let len = block_len * n_folded.div_ceil(BLOCK_BINS);
        if spectra.len() < len {
            spectra.resize(len, 0.0);
        }
        let blocks = &mut spectra[..len];
        let last_bin = self.bins.len() - 1;
        let per_bay = self.points_per_bay;
        let runs = grid_runs(source.index, per_bay as i64, ranges);
        // The widest SIMD the processor has for the receptance loops.
        let arch = pulp::Arch::new();
        // Folding here rather than per row afterwards: the spectra of one
        // tile are q times smaller, and each entry is written once.
        let fill_block = |(block, folded): (&mut [f64], &[Vec<Alias>])| {
            for (f, aliases) in folded.iter().enumerate() {
                // Each alias's bin and offset table.
                let mut tables = heapless::Vec::<_, MAX_OVERSAMPLING>::new();
                for alias in aliases {
                    let (Some(bin), Some(amp)) =
                        (self.bins.get(alias.bin), amplitudes.get(alias.bin))
                    else {
                        return Err(SolveError::internal("internal: alias outside the band"));
                    };
                    // DC and Nyquist bins of a real signal are real.
                    let real = alias.bin == 0 || alias.bin == last_bin;
                    let table = offsets.of(bin, alias.bin, per_bay);
                    let _ = tables.push((bin, amp, table, (alias.conjugate, real)));
                }
                let mut first = 0;
                for run in &runs {
                    let mut terms = heapless::Vec::<_, MAX_OVERSAMPLING>::new();
                    for &(bin, amp, table, mode) in &tables {
                        let term =
                            RunTerm::new(&bin.fl, table, per_bay, amp, run, bin.weight, mode)?;
                        let _ = terms.push(term);
                    }
                    let slots = SpectraSlots {
                        block: &mut *block,
                        bin: f,
                        rows: first..first + run.len,
                    };
                    // Two aliases (q = 2) are the common case: one vectorised loop.
                    match terms.as_slice() {
                        [a, b] if a.is_plain() && b.is_conjugate() => {
                            arch.dispatch(PlainPlusConjugate { a, b, slots })
                        }
                        terms => slots.fill(|i| {
                            terms
                                .iter()
                                .fold(Complex64::new(0.0, 0.0), |acc, t| acc + t.at(i))
                        }),
                    }
                    first += run.len;
                }
            }
            Ok::<(), SolveError>(())
        };
        match par {
            Parallelism::Rayon => blocks
                .par_chunks_mut(block_len)
                .zip(self.fold.par_chunks(BLOCK_BINS))
                .try_for_each(fill_block)?,
            Parallelism::Sequential => blocks
                .chunks_mut(block_len)
                .zip(self.fold.chunks(BLOCK_BINS))
                .try_for_each(fill_block)?,
        }
        let blocks = &*blocks;
        // Rows are transformed ROW_GROUP at a time: their runs lie side by
        // side in every block, so the gather reads contiguous memory.
        let row_state = || {
            (
                vec![self.c2r.make_input_vec(); ROW_GROUP],
                self.c2r.make_output_vec(),
                self.c2r.make_scratch_vec(),
            )
        };
        // Each row's share of `out`: its kept samples, one span after another.
        let mut row_outs: Vec<(usize, &mut [f64])> = Vec::with_capacity(rows);
        let mut rest = out;
        for r in 0..rows {
            let len: usize = kept.of(r).iter().map(|s| s.samples.len()).sum();
            let len = len.min(rest.len());
            let (mine, tail) = std::mem::take(&mut rest).split_at_mut(len);
            row_outs.push((r, mine));
            rest = tail;
        }
        let transform_rows =
            |(inputs, output, scratch): &mut (Vec<Vec<Complex64>>, Vec<f64>, Vec<Complex64>),
             group: &mut [(usize, &mut [f64])]| {
                let Some(&(first, _)) = group.first() else {
                    return;
                };
                // The group's share of every block: its bins, one after another.
                let at = first / ROW_GROUP * GROUP_BLOCK_LEN;
                for (b, block) in blocks.chunks_exact(block_len).enumerate() {
                    let Some(mine) = block.get(at..at + GROUP_BLOCK_LEN) else {
                        continue;
                    };
                    let start = b * BLOCK_BINS;
                    for (f, bin) in mine.chunks_exact(2 * ROW_GROUP).enumerate() {
                        let (re, im) = bin.split_at(ROW_GROUP);
                        for ((input, &re), &im) in inputs.iter_mut().zip(re).zip(im) {
                            if let Some(slot) = input.get_mut(start + f) {
                                *slot = Complex64::new(re, im);
                            }
                        }
                    }
                }
                for (input, (r, out)) in inputs.iter_mut().zip(group.iter_mut()) {
                    real_ends(input);
                    // Lengths come from the plan itself: process cannot fail.
                    let _ = self.c2r.process_with_scratch(input, output, scratch);
                    let mut out = out.iter_mut();
                    for span in kept.of(*r) {
                        let wanted = output.get(span.samples.clone()).unwrap_or(&[]);
                        // `wanted` first: zip must not take an extra slot from `out`.
                        for (v, o) in wanted.iter().zip(out.by_ref()) {
                            *o = *v;
                        }
                    }
                }
            };
        match par {
            Parallelism::Rayon => row_outs
                .par_chunks_mut(ROW_GROUP)
                .for_each_init(row_state, transform_rows),
            Parallelism::Sequential => {
                let mut state = row_state();
                row_outs
                    .chunks_mut(ROW_GROUP)
                    .for_each(|group| transform_rows(&mut state, group))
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

#[cfg(test)]
mod tests {
    use super::super::grid::receptance_on_grid;
    use super::super::path::ReceiverPath;
    use super::super::spectrum::fast_len;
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
            paths: Vec::new(),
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
                let own;
                let offsets = match grid_source.fraction_m {
                    None => &bin.grid,
                    Some(e) => {
                        own = offset_table(&bin.fl, &bin.fl.transfer(e), &bin.step, 64);
                        &own
                    }
                };
                let mut out = Vec::new();
                let amp = bin.fl.source(xi, 1.0, 0.0).unwrap().amplitudes();
                let ranges = &req.receivers;
                out.extend(
                    receptance_on_grid(&bin.fl, offsets, grid_source.index, &amp, ranges).unwrap(),
                );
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
            paths: Vec::new(),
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

    #[test]
    fn fields_kept_along_paths_equal_the_full_field_there() {
        // More rows than a tile (TILE_ROWS) in two ranges, so that tile and
        // row-group edges fall inside rows that keep several sample spans.
        let t = Track::paper();
        let p = PeriodicTrack::new(&t);
        let spec = Spectrum {
            dt_s: 1e-4,
            period_s: 0.2,
            oversampling: 2,
        };
        let solver = FieldSolver::new(&p, &spec, 16).unwrap();
        let paths = vec![
            ReceiverPath {
                start_m: 0.0,
                step_m: 0.004,
            },
            ReceiverPath {
                start_m: 0.9,
                step_m: 0.004,
            },
        ];
        let full = FieldRequest {
            source_m: 0.15,
            receivers: vec![-300..-20, -10..30],
            samples: 700,
            paths: Vec::new(),
        };
        let kept = FieldRequest {
            paths: paths.clone(),
            ..full.clone()
        };
        let a = solver.field(&full).unwrap();
        let b = solver.field(&kept).unwrap();
        assert!(
            b.values.len() * 10 < a.values.len(),
            "{} of {}",
            b.values.len(),
            a.values.len()
        );
        let mut checked = 0;
        for path in &paths {
            for m in 0..700 {
                let y = path.start_m - path.step_m * m as f64;
                match (a.interpolate(y, m), b.interpolate(y, m)) {
                    (Some(x), Some(z)) => {
                        assert_eq!(x, z, "y={y} m={m}");
                        checked += 1;
                    }
                    (None, None) => {}
                    other => panic!("y={y} m={m}: {other:?}"),
                }
            }
        }
        assert!(checked > 1000, "{checked}");
        // Off the paths the kept field has nothing.
        assert_eq!(b.at(-300, 0), None);
        assert!(a.at(-300, 0).is_some());
    }
}
