//! Receptances on the receiver grid of a source, as sums of its Bloch waves run by run over the bays.

use crate::model::beam::mul;
use crate::receptance::{BlochWaves, SolveError};
use nalgebra::{Matrix4, Vector2};
use num_complex::Complex64;
use std::ops::Range;

/// Amplitudes of a source's right and left Bloch waves at one bin.
pub(super) type Amplitudes = (Vector2<Complex64>, Vector2<Complex64>);

/// Where a source sits on the receiver grid: `xi = j0 d / M + e`, `0 <= e < d / M`.
pub(super) struct GridSource {
    /// Grid index `j0` of the point at or just left of the source.
    pub(super) index: i64,
    /// `e`, or `None` when the source is on a grid point (to 1e-9 of a step).
    pub(super) fraction_m: Option<f64>,
}

impl GridSource {
    pub(super) fn of(xi_m: f64, bay_m: f64, per_bay: usize) -> Self {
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
pub(super) fn offset_table(
    fl: &BlochWaves,
    b_e: &Matrix4<Complex64>,
    step: &Matrix4<Complex64>,
    per_bay: usize,
) -> Vec<[Complex64; 4]> {
    let (right, _, left, _) = fl.waves();
    let mut r = b_e.row(0).into_owned();
    (0..per_bay)
        .map(|_| {
            let a = mul(&r, &right);
            let b = mul(&r, &left);
            r = mul(&r, step);
            [a[0], a[1], b[0], b[1]]
        })
        .collect()
}

/// Receivers of one bay on one side of a source: they share the waves'
/// amplitudes there (right waves for `j >= 0`, left ones below).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct GridRun {
    /// Bay of the receivers, counted from the reference bay.
    pub(super) bay: i32,
    /// In-bay grid offset of the first receiver.
    pub(super) offset: usize,
    /// Number of receivers.
    pub(super) len: usize,
    /// Right of the source (or at it).
    pub(super) right: bool,
}

/// The receivers `ranges` of a source at grid index `j0` (`per` points per
/// bay) as [`GridRun`]s, in receiver order.
pub(super) fn grid_runs(j0: i64, per: i64, ranges: &[Range<i64>]) -> Vec<GridRun> {
    let mut runs = Vec::new();
    for range in ranges {
        let mut j = range.start;
        while j < range.end {
            let g = j0 + j;
            let m = g.rem_euclid(per);
            let mut stop = (j + per - m).min(range.end);
            if j < 0 {
                stop = stop.min(0);
            }
            runs.push(GridRun {
                bay: g.div_euclid(per) as i32,
                offset: m as usize,
                len: (stop - j) as usize,
                right: j >= 0,
            });
            j = stop;
        }
    }
    runs
}

/// One bin's share of a folded spectrum on one [`GridRun`]: the receptance
/// at in-bay offset `m` is `t[m][lane] c0 + t[m][lane + 1] c1`, conjugated
/// and/or reduced to its real part as the fold asks, times the bin weight.
pub(super) struct RunTerm<'a> {
    pub(super) table: &'a [[Complex64; 4]],
    pub(super) lane: usize,
    pub(super) c0: Complex64,
    pub(super) c1: Complex64,
    pub(super) conjugate: bool,
    pub(super) real: bool,
}

impl<'a> RunTerm<'a> {
    /// The term of `bin` (wave amplitudes `amp`, offset table `table`) on `run`, weighted by `weight`.
    pub(super) fn new(
        fl: &BlochWaves,
        table: &'a [[Complex64; 4]],
        amp: &Amplitudes,
        run: &GridRun,
        weight: f64,
        alias: (bool, bool),
    ) -> Result<Self, SolveError> {
        let (conjugate, real) = alias;
        let (alpha, beta) = amp;
        let (_, mu_r, _, mu_l) = fl.waves();
        let (c0, c1, lane) = if run.right {
            (
                mu_r[0].powi(run.bay) * alpha[0],
                mu_r[1].powi(run.bay) * alpha[1],
                0,
            )
        } else {
            (
                mu_l[0].powi(run.bay) * beta[0],
                mu_l[1].powi(run.bay) * beta[1],
                2,
            )
        };
        let table = table.get(run.offset..run.offset + run.len).ok_or_else(|| {
            SolveError::internal_at(fl.omega(), "internal: receiver run outside the bay")
        })?;
        // conj(t c) = conj(t) conj(c): the amplitudes are conjugated once here.
        let (c0, c1) = if conjugate && !real {
            (c0.conj(), c1.conj())
        } else {
            (c0, c1)
        };
        Ok(RunTerm {
            table,
            lane,
            c0: c0 * weight,
            c1: c1 * weight,
            conjugate: conjugate && !real,
            real,
        })
    }

    /// Neither conjugated nor reduced to its real part.
    pub(super) fn is_plain(&self) -> bool {
        !self.conjugate && !self.real
    }

    /// Conjugated (and not reduced to its real part).
    pub(super) fn is_conjugate(&self) -> bool {
        self.conjugate
    }

    /// The term at the `i`-th receiver of its run.
    #[inline(always)]
    pub(super) fn at(&self, i: usize) -> Complex64 {
        let t = &self.table[i];
        let (a, b) = (t[self.lane], t[self.lane + 1]);
        let (a, b) = if self.conjugate {
            (a.conj(), b.conj())
        } else {
            (a, b)
        };
        let g = a * self.c0 + b * self.c1;
        if self.real {
            Complex64::new(g.re, 0.0)
        } else {
            g
        }
    }
}

/// `G(xi + j dy, xi, omega)` at the grid receivers `ranges` of a source at
/// grid index `j0` with wave amplitudes `amp` (`offsets` from [`offset_table`]
/// for its in-grid fraction), in receiver order.
#[cfg(test)]
pub(super) fn receptance_on_grid(
    fl: &BlochWaves,
    offsets: &[[Complex64; 4]],
    j0: i64,
    amp: &Amplitudes,
    ranges: &[Range<i64>],
) -> Result<Vec<Complex64>, SolveError> {
    let mut out = Vec::new();
    for run in grid_runs(j0, offsets.len() as i64, ranges) {
        let term = RunTerm::new(fl, offsets, amp, &run, 1.0, (false, false))?;
        out.extend((0..run.len).map(|i| term.at(i)));
    }
    Ok(out)
}
