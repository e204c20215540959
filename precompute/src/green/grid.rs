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
/// states at sleeper 0, lanes `[right_0, right_1, left_0, left_1]`. The
/// receptance at `bay d + s_m` is then two products with the waves'
/// amplitudes there.
///
/// Stored lane by lane, real parts then imaginary ones (see [`lane`]): the
/// receptances of consecutive receivers are then loops over contiguous
/// `f64`s, which the compiler vectorises.
pub(super) fn offset_table(
    fl: &BlochWaves,
    b_e: &Matrix4<Complex64>,
    step: &Matrix4<Complex64>,
    per_bay: usize,
) -> Vec<f64> {
    let (right, _, left, _) = fl.waves();
    let mut r = b_e.row(0).into_owned();
    let mut table = vec![0.0; TABLE_LANES * 2 * per_bay];
    for m in 0..per_bay {
        let a = mul(&r, &right);
        let b = mul(&r, &left);
        r = mul(&r, step);
        for (l, z) in [a[0], a[1], b[0], b[1]].into_iter().enumerate() {
            table[(2 * l) * per_bay + m] = z.re;
            table[(2 * l + 1) * per_bay + m] = z.im;
        }
    }
    table
}

/// Lanes of an [`offset_table`]: the right waves' two, then the left waves'.
pub(super) const TABLE_LANES: usize = 4;

/// The real and imaginary parts of lane `l` of an [`offset_table`] of `per_bay` offsets.
pub(super) fn lane(table: &[f64], per_bay: usize, l: usize) -> (&[f64], &[f64]) {
    let re = table.get(2 * l * per_bay..(2 * l + 1) * per_bay);
    let im = table.get((2 * l + 1) * per_bay..(2 * l + 2) * per_bay);
    (re.unwrap_or(&[]), im.unwrap_or(&[]))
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
/// at the run's `i`-th receiver is `t0[i] c0 + t1[i] c1` (the two lanes of
/// its side, real and imaginary parts apart), conjugated and/or reduced to
/// its real part as the fold asks, times the bin weight.
pub(super) struct RunTerm<'a> {
    pub(super) re: [&'a [f64]; 2],
    pub(super) im: [&'a [f64]; 2],
    pub(super) c0: Complex64,
    pub(super) c1: Complex64,
    pub(super) conjugate: bool,
    pub(super) real: bool,
}

impl<'a> RunTerm<'a> {
    /// The term of `bin` (wave amplitudes `amp`, offset table `table` of
    /// `per_bay` offsets) on `run`, weighted by `weight`.
    pub(super) fn new(
        fl: &BlochWaves,
        table: &'a [f64],
        per_bay: usize,
        amp: &Amplitudes,
        run: &GridRun,
        weight: f64,
        alias: (bool, bool),
    ) -> Result<Self, SolveError> {
        let (conjugate, real) = alias;
        let (alpha, beta) = amp;
        let (_, mu_r, _, mu_l) = fl.waves();
        let (c0, c1, first_lane) = if run.right {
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
        let cut = |part: &'a [f64]| part.get(run.offset..run.offset + run.len);
        let lanes = [
            lane(table, per_bay, first_lane),
            lane(table, per_bay, first_lane + 1),
        ];
        let (Some(re0), Some(im0), Some(re1), Some(im1)) = (
            cut(lanes[0].0),
            cut(lanes[0].1),
            cut(lanes[1].0),
            cut(lanes[1].1),
        ) else {
            return Err(SolveError::internal_at(
                fl.omega(),
                "internal: receiver run outside the bay",
            ));
        };
        // conj(t c) = conj(t) conj(c): the amplitudes are conjugated once here.
        let (c0, c1) = if conjugate && !real {
            (c0.conj(), c1.conj())
        } else {
            (c0, c1)
        };
        Ok(RunTerm {
            re: [re0, re1],
            im: [im0, im1],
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

    /// The lane entries of the `i`-th receiver of its run, conjugated as the term asks.
    #[inline(always)]
    fn entries(&self, i: usize) -> (Complex64, Complex64) {
        let a = Complex64::new(self.re[0][i], self.im[0][i]);
        let b = Complex64::new(self.re[1][i], self.im[1][i]);
        if self.conjugate {
            (a.conj(), b.conj())
        } else {
            (a, b)
        }
    }

    /// The term at the `i`-th receiver of its run.
    #[inline(always)]
    pub(super) fn at(&self, i: usize) -> Complex64 {
        let (a, b) = self.entries(i);
        let g = a * self.c0 + b * self.c1;
        if self.real {
            Complex64::new(g.re, 0.0)
        } else {
            g
        }
    }
}

/// `out = a + b` at the receivers `from..from + out_re.len()` of a run, for a
/// plain term `a` and a conjugated one `b` (the two aliases of every bin but
/// the first and the last at `q = 2`), into real parts `out_re` and
/// imaginary parts `out_im`.
///
/// The arithmetic is [`RunTerm::at`]'s, operation for operation (complex
/// products as `num_complex` forms them), so the sums are the same bits;
/// written on split `f64` slices it vectorises (inlined into a caller
/// compiled for wide vectors, see [`pulp::Arch::dispatch`]).
#[inline(always)]
pub(super) fn plain_plus_conjugate(
    a: &RunTerm<'_>,
    b: &RunTerm<'_>,
    from: usize,
    out_re: &mut [f64],
    out_im: &mut [f64],
) {
    let n = out_re.len().min(out_im.len());
    fn part(x: &[f64], from: usize, n: usize) -> &[f64] {
        x.get(from..from + n).unwrap_or(&[])
    }
    let cut = |x| part(x, from, n);
    let (ar0, ar1, ai0, ai1) = (cut(a.re[0]), cut(a.re[1]), cut(a.im[0]), cut(a.im[1]));
    let (br0, br1, bi0, bi1) = (cut(b.re[0]), cut(b.re[1]), cut(b.im[0]), cut(b.im[1]));
    let n = [ar0, ar1, ai0, ai1, br0, br1, bi0, bi1]
        .iter()
        .fold(n, |n, x| n.min(x.len()));
    let (out_re, out_im) = (&mut out_re[..n], &mut out_im[..n]);
    let (p0, p1, q0, q1) = (a.c0, a.c1, b.c0, b.c1);
    for i in 0..n {
        // a.t0 p0 + a.t1 p1
        let x_re = (ar0[i] * p0.re - ai0[i] * p0.im) + (ar1[i] * p1.re - ai1[i] * p1.im);
        let x_im = (ar0[i] * p0.im + ai0[i] * p0.re) + (ar1[i] * p1.im + ai1[i] * p1.re);
        // conj(b.t0) q0 + conj(b.t1) q1
        let (ni0, ni1) = (-bi0[i], -bi1[i]);
        let y_re = (br0[i] * q0.re - ni0 * q0.im) + (br1[i] * q1.re - ni1 * q1.im);
        let y_im = (br0[i] * q0.im + ni0 * q0.re) + (br1[i] * q1.im + ni1 * q1.re);
        out_re[i] = x_re + y_re;
        out_im[i] = x_im + y_im;
    }
}

/// `G(xi + j dy, xi, omega)` at the grid receivers `ranges` of a source at
/// grid index `j0` with wave amplitudes `amp` (`offsets` from [`offset_table`]
/// for its in-grid fraction), in receiver order.
#[cfg(test)]
pub(super) fn receptance_on_grid(
    fl: &BlochWaves,
    offsets: &[f64],
    j0: i64,
    amp: &Amplitudes,
    ranges: &[Range<i64>],
) -> Result<Vec<Complex64>, SolveError> {
    let mut out = Vec::new();
    let per_bay = offsets.len() / (2 * TABLE_LANES);
    for run in grid_runs(j0, per_bay as i64, ranges) {
        let term = RunTerm::new(fl, offsets, per_bay, amp, &run, 1.0, (false, false))?;
        out.extend((0..run.len).map(|i| term.at(i)));
    }
    Ok(out)
}
