//! Recursive (modal) tail of the Green's matrices: poles shared by every row (ESPRIT), coefficients by least squares.
//!
//! Beyond the first few milliseconds every row `W_{k,i}(φ_p, l)` of the
//! paper track is a sum of lightly damped lines: the pinned-pinned bands of
//! the rail between sleepers, each split by the Doppler shift `± j V/(2d)`,
//! and the quasi-static basin modulated by the sleeper passing. The lines
//! are properties of the track and the speed, so all rows share them:
//!
//! ```text
//! W_r(H + j) ≈ Σ_m a_{r,m} Re(z_m^j) + b_{r,m} Im(z_m^j),   j ≥ 0
//! ```
//!
//! The poles z_m come from the shift invariance of the rows' common signal
//! subspace (ESPRIT on a block Hankel matrix of the rows' principal
//! components); the coefficients of every row from one least-squares solve
//! against the rows' own samples. The kernel then runs the tail as a
//! recursion per source, O(M) per step however long the track rings.

use crate::green::matrix::GreenMatrices;
use crate::table::writer::TailModes;
use faer::prelude::*;
use faer::{Mat, Side};
use num_complex::Complex64;
use std::f64::consts::TAU;

/// How the tail is fitted.
#[derive(Debug, Clone, Copy)]
pub struct TailOptions {
    /// Full-rate lags H kept exactly (the broadband head of the memory).
    pub head_lags: usize,
    /// Model orders (ESPRIT signal-subspace sizes, conjugate pairs counted
    /// twice) tried in increasing order; the first that meets the target wins.
    pub orders: &'static [usize],
    /// Hankel window length K + 1 (frequency resolution ≈ 1/(K dt)): must
    /// resolve the Doppler pairs V/d apart, 34 Hz at 20 m/s.
    pub pencil: usize,
    /// Principal components of the rows used for the poles.
    pub components: usize,
    /// Hankel snapshots every `stride` lags.
    pub stride: usize,
}

impl Default for TailOptions {
    fn default() -> Self {
        TailOptions {
            head_lags: 256,
            orders: &[40, 80, 120, 160, 200, 240],
            pencil: 1500,
            components: 16,
            stride: 8,
        }
    }
}

/// A fitted tail and what it costs in accuracy.
#[derive(Debug, Clone)]
pub struct TailFit {
    /// Full-rate lags H.
    pub head_lags: usize,
    /// Poles and coefficients, in the table's order.
    pub modes: TailModes,
    /// Residual of the fit over lags H..L, relative L2 against the whole
    /// row set of a receiver (all sources, all lags), worst phase and receiver:
    /// the broadband error of the kernel's output.
    pub fit_error: f64,
    /// The same at the reference frequency for in-phase unit loads,
    /// relative RMS over the stored phases, worst receiver.
    pub harmonic_error: f64,
    /// The model's own energy beyond the fitted lags (relative L2, worst
    /// phase and receiver): bounds what it adds where no sample was fitted.
    pub beyond_memory: f64,
}

/// Why a fit failed (a numerical breakdown of an eigen-solver).
#[derive(Debug, Clone, thiserror::Error)]
#[error("modal tail fit failed: {0}")]
pub struct TailFitError(pub String);

/// The rows of all stored phases in table order `[p][k][i]`.
fn rows(m: &GreenMatrices) -> Vec<&[f64]> {
    let n = m.n_loads();
    (0..m.phases.len())
        .flat_map(|p| (0..n).flat_map(move |k| (0..n).map(move |i| (p, k, i))))
        .map(|(p, k, i)| m.row(p, k, i))
        .collect()
}

/// Poles of the common signal subspace of `signals` (each of length T) for
/// every order in `orders`, from one eigen-decomposition of the Hankel Gram.
fn esprit(
    signals: &Mat<f64>,
    orders: &[usize],
    pencil: usize,
    stride: usize,
) -> Result<Vec<Vec<Complex64>>, TailFitError> {
    let t = signals.ncols();
    let k1 = pencil.min(t / 2).max(2);
    let windows: Vec<usize> = (0..=t - k1).step_by(stride.max(1)).collect();
    let snapshots = Mat::<f64>::from_fn(signals.nrows() * windows.len(), k1, |r, j| {
        let (c, w) = (r / windows.len(), r % windows.len());
        signals[(c, windows[w] + j)]
    });
    let gram = snapshots.transpose() * &snapshots;
    let eig = gram
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| TailFitError(format!("Hankel eigen-decomposition: {e:?}")))?;
    let u = eig.U();
    let mut out = Vec::new();
    for &order in orders {
        let q = order.min(k1 - 1);
        // Eigenvalues ascending: the signal subspace is the last q columns.
        let us = u.submatrix(0, k1 - q, k1, q);
        let (top, bottom) = (us.submatrix(0, 0, k1 - 1, q), us.submatrix(1, 0, k1 - 1, q));
        let phi = top.qr().solve_lstsq(bottom);
        let z = phi
            .eigenvalues()
            .map_err(|e| TailFitError(format!("ESPRIT eigenvalues: {e:?}")))?;
        out.push(z.into_iter().map(|z| Complex64::new(z.re, z.im)).collect());
    }
    Ok(out)
}

/// One pole per conjugate pair (Im ≥ 0), rounded to the kernel's f32,
/// strictly stable (|z| < 1 in f32, with a margin so the recursion decays):
/// first those decaying faster than the speed kernel's
/// `FAST_MODE_DECAY_PER_S` at `dt_s`, then the others, each in increasing
/// frequency arg z (then modulus), so that the modes a split blend
/// (`SpeedBlend::Interpolated`) takes as low lead.
fn kernel_poles(z: &[Complex64], dt_s: f64) -> Vec<[f32; 2]> {
    let mut out: Vec<[f32; 2]> = z
        .iter()
        .filter(|z| z.im >= -1e-12)
        .map(|z| [z.re as f32, z.im.max(0.0) as f32])
        .filter(|&[re, im]| {
            let r2 = f64::from(re).powi(2) + f64::from(im).powi(2);
            r2 < 1.0 - 1e-7 && r2 > 1e-12
        })
        .collect();
    let angle = |p: &[f32; 2]| f64::from(p[1]).atan2(f64::from(p[0]));
    let modulus = |p: &[f32; 2]| f64::from(p[0]).hypot(f64::from(p[1]));
    let fast = (-railgreen_core::table::FAST_MODE_DECAY_PER_S * dt_s).exp();
    let slow = |p: &[f32; 2]| modulus(p) > fast;
    out.sort_by(|a, b| {
        slow(a)
            .cmp(&slow(b))
            .then(angle(a).total_cmp(&angle(b)))
            .then(modulus(a).total_cmp(&modulus(b)))
    });
    out.dedup();
    out
}

/// A kernel pole `[re, im]` (f32) in f64.
pub(crate) fn pole_of([re, im]: [f32; 2]) -> Complex64 {
    Complex64::new(f64::from(re), f64::from(im))
}

/// The columns `Re z^j`, `Im z^j` (j = 0..t) of the kernel's poles, and
/// which of them exist (`Im z^j` is zero for a real pole).
fn design(poles: &[[f32; 2]], t: usize) -> (Mat<f64>, Vec<(usize, bool)>) {
    let z: Vec<Complex64> = poles.iter().map(|&p| pole_of(p)).collect();
    design_of(&z, t)
}

/// [`design`] of poles in f64.
fn design_of(poles: &[Complex64], t: usize) -> (Mat<f64>, Vec<(usize, bool)>) {
    let mut cols: Vec<(usize, bool)> = Vec::new();
    for (m, z) in poles.iter().enumerate() {
        cols.push((m, false));
        if z.im != 0.0 {
            cols.push((m, true));
        }
    }
    let mut a = Mat::<f64>::zeros(t, cols.len());
    for (c, &(m, imag)) in cols.iter().enumerate() {
        let mut zj = Complex64::new(1.0, 0.0);
        for j in 0..t {
            a[(j, c)] = if imag { zj.im } else { zj.re };
            zj *= poles[m];
        }
    }
    (a, cols)
}

/// Σ_{j ≥ t} (Re Σ_m c_m z_m^j)² in closed form, c = a − i b.
fn energy_beyond(poles: &[Complex64], c: &[Complex64], t: usize) -> f64 {
    let (mut uu, mut uv) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
    for (zm, cm) in poles.iter().zip(c) {
        for (zn, cn) in poles.iter().zip(c) {
            let p = zm * zn;
            uu += cm * cn * p.powu(t as u32) / (1.0 - p);
            let q = zm * zn.conj();
            uv += cm * cn.conj() * q.powu(t as u32) / (1.0 - q);
        }
    }
    // (Re u)² = (u² + ū² + 2|u|²)/4
    ((uu + uu.conj()).re + 2.0 * uv.re) / 4.0
}

/// The samples a tail is fitted to: every stored row of a table's matrices
/// beyond the head, with what the errors are measured against.
struct TailSamples<'a> {
    /// Full-rate lags H (the head).
    head_lags: usize,
    /// Fitted lags beyond the head, T.
    t: usize,
    /// Loads N: rows come in blocks of N sources per (phase, receiver).
    n: usize,
    /// The tails, one row per table row, T columns.
    y: Mat<f64>,
    /// Each table row's whole energy (head and tail).
    row_energy: Vec<f64>,
    /// Each table row's whole response to a unit harmonic at the reference frequency.
    full_harmonic: Vec<Complex64>,
    /// The reference frequency times dt, rad.
    omega_dt: f64,
    /// The table rows, order `[p][k][i]`.
    rows: Vec<&'a [f64]>,
}

impl<'a> TailSamples<'a> {
    fn new(m: &'a GreenMatrices, head_lags: usize, f_ref_hz: f64) -> Result<Self, TailFitError> {
        let h = head_lags.min(m.lags);
        let t = m.lags - h;
        if t < 8 {
            return Err(TailFitError(format!(
                "{} lags leave no tail beyond a head of {h}",
                m.lags
            )));
        }
        let rows = rows(m);
        let y = Mat::<f64>::from_fn(rows.len(), t, |r, j| rows[r][h + j]);
        let omega_dt = TAU * f_ref_hz * m.dt_s;
        let mut samples = TailSamples {
            head_lags: h,
            t,
            n: m.n_loads(),
            y,
            row_energy: rows.iter().map(|r| r.iter().map(|v| v * v).sum()).collect(),
            full_harmonic: Vec::new(),
            omega_dt,
            rows,
        };
        samples.full_harmonic = samples
            .rows
            .iter()
            .map(|r| samples.harmonic(r, 0))
            .collect();
        Ok(samples)
    }

    /// Σ_j r_j e^{-iω(offset + j)dt}: a row's response to a unit harmonic.
    fn harmonic(&self, r: &[f64], offset: usize) -> Complex64 {
        r.iter()
            .enumerate()
            .map(|(j, &v)| v * Complex64::from_polar(1.0, -self.omega_dt * (offset + j) as f64))
            .sum()
    }

    /// The least-squares coefficients of every row for `poles`, and the fit's errors.
    fn fit(&self, poles: Vec<[f32; 2]>) -> TailFit {
        let (a, cols) = design(&poles, self.t);
        let coef = a.qr().solve_lstsq(self.y.transpose());
        let mp = poles.len();
        let mut coefficients = vec![0.0; self.rows.len() * 2 * mp];
        for r in 0..self.rows.len() {
            for (ci, &(pm, imag)) in cols.iter().enumerate() {
                coefficients[r * 2 * mp + pm + if imag { mp } else { 0 }] = coef[(ci, r)];
            }
        }
        self.assess_on(
            TailModes {
                poles,
                coefficients,
            },
            (a, cols),
        )
    }

    /// The errors of the tail `modes` against these samples.
    fn assess(&self, modes: TailModes) -> TailFit {
        let design = design(&modes.poles, self.t);
        self.assess_on(modes, design)
    }

    /// [`Self::assess`] with the design of `modes.poles` already built.
    fn assess_on(&self, modes: TailModes, (a, cols): (Mat<f64>, Vec<(usize, bool)>)) -> TailFit {
        let (h, t, n) = (self.head_lags, self.t, self.n);
        let TailModes {
            poles,
            coefficients,
        } = modes;
        let mp = poles.len();
        let n_rows = self.rows.len();
        let coef = Mat::<f64>::from_fn(cols.len(), n_rows, |ci, r| {
            let (pm, imag) = cols[ci];
            coefficients[r * 2 * mp + pm + if imag { mp } else { 0 }]
        });
        let fitted = &a * &coef;
        let zc: Vec<Complex64> = poles.iter().map(|&p| pole_of(p)).collect();
        // errors per (phase, receiver): sums over the sources
        let (mut fit_error, mut beyond_memory) = (0.0f64, 0.0f64);
        let mut harm_num = vec![0.0; n];
        let mut harm_den = vec![0.0; n];
        // rows (p, k, ·) are consecutive: one block of n sources per (p, k)
        for (pk, first) in (0..n_rows).step_by(n).enumerate() {
            let k = pk % n;
            let (mut res, mut total, mut beyond) = (0.0, 0.0, 0.0);
            let (mut h_err, mut h_full) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
            for r in first..first + n {
                let resid: Vec<f64> = (0..t).map(|j| self.y[(r, j)] - fitted[(j, r)]).collect();
                res += resid.iter().map(|v| v * v).sum::<f64>();
                total += self.row_energy[r];
                h_err += self.harmonic(&resid, h);
                h_full += self.full_harmonic[r];
                let cr: Vec<Complex64> = (0..mp)
                    .map(|q| {
                        Complex64::new(
                            coefficients[r * 2 * mp + q],
                            -coefficients[r * 2 * mp + mp + q],
                        )
                    })
                    .collect();
                beyond += energy_beyond(&zc, &cr, t).max(0.0);
            }
            if total > 0.0 {
                fit_error = worst(fit_error, (res / total).sqrt());
                beyond_memory = worst(beyond_memory, (beyond / total).sqrt());
            }
            harm_num[k] += h_err.norm_sqr();
            harm_den[k] += h_full.norm_sqr();
        }
        let harmonic_error = harm_num
            .iter()
            .zip(&harm_den)
            .map(|(a, b)| if *b > 0.0 { (a / b).sqrt() } else { 0.0 })
            .fold(0.0, worst);
        TailFit {
            head_lags: h,
            modes: TailModes {
                poles,
                coefficients,
            },
            fit_error,
            harmonic_error,
            beyond_memory,
        }
    }
}

/// The larger of two errors, NaN if either is (`f64::max` would drop a NaN
/// and report a broken tail as exact).
fn worst(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Fits the tail of every stored row of `m` beyond `options.head_lags`:
/// the lowest order whose broadband fit error is ≤ `target`, else the
/// best one tried. `f_ref_hz`: where the harmonic error is measured.
pub fn fit_tail(
    m: &GreenMatrices,
    options: &TailOptions,
    target: f64,
    f_ref_hz: f64,
) -> Result<TailFit, TailFitError> {
    let samples = TailSamples::new(m, options.head_lags, f_ref_hz)?;
    let rows = &samples.rows;
    // Principal components of the rows (the lines are common to all).
    let gram = &samples.y * samples.y.transpose();
    let eig = gram
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| TailFitError(format!("row eigen-decomposition: {e:?}")))?;
    let c = options.components.min(rows.len());
    let u = eig.U().submatrix(0, rows.len() - c, rows.len(), c);
    let signals = u.transpose() * &samples.y;
    let candidates = esprit(&signals, options.orders, options.pencil, options.stride)?;
    let mut best: Option<TailFit> = None;
    for z in &candidates {
        let fit = samples.fit(kernel_poles(z, m.dt_s));
        let done = fit.fit_error <= target; // false for NaN
        if best
            .as_ref()
            // total_cmp: a NaN error (a broken fit) ranks above every number
            .is_none_or(|b| {
                (fit.fit_error + fit.beyond_memory)
                    .total_cmp(&(b.fit_error + b.beyond_memory))
                    .is_lt()
            })
            || done
        {
            best = Some(fit);
        }
        if done {
            break;
        }
    }
    best.ok_or_else(|| TailFitError("no model order to try".into()))
}

/// The tail of every stored row of `m` beyond `head_lags` on given poles
/// (`[re, im]`, Im ≥ 0 for one of a conjugate pair): coefficients by least
/// squares, errors as [`fit_tail`] reports them. For poles shared by the
/// tables of a set, each fitted to its own speed's rows.
pub fn fit_tail_on_poles(
    m: &GreenMatrices,
    head_lags: usize,
    poles: Vec<[f32; 2]>,
    f_ref_hz: f64,
) -> Result<TailFit, TailFitError> {
    Ok(TailSamples::new(m, head_lags, f_ref_hz)?.fit(poles))
}

/// The errors of a given tail `modes` (coefficients in the table's layout)
/// against every stored row of `m` beyond `head_lags`, as [`fit_tail`]
/// reports them: e.g. of two tables' tails blended at a speed between them.
pub fn tail_errors(
    m: &GreenMatrices,
    head_lags: usize,
    modes: TailModes,
    f_ref_hz: f64,
) -> Result<TailFit, TailFitError> {
    let samples = TailSamples::new(m, head_lags, f_ref_hz)?;
    let expected = samples.rows.len() * 2 * modes.poles.len();
    if modes.coefficients.len() != expected {
        return Err(TailFitError(format!(
            "{} tail coefficients for {} rows of {} modes",
            modes.coefficients.len(),
            samples.rows.len(),
            modes.poles.len()
        )));
    }
    Ok(samples.assess(modes))
}

/// A table between two nodes of a [`fit_tails_jointly`] set: the kernel's
/// tail there is the chord of the nodes' (continued) poles and the blend
/// `(1 − g)·C_left + g·C_left+1` of their coefficients.
#[derive(Debug, Clone, Copy)]
pub struct BetweenNodes<'a> {
    /// The stored matrices at that speed.
    pub matrices: &'a GreenMatrices,
    /// Index of the node below.
    pub left: usize,
    /// Weight g of the node above, 0 < g < 1.
    pub weight: f64,
}

/// One table of a joint fit: its samples, the poles its tail is fitted on,
/// and the nodes `(index, weight)` whose coefficients make it up.
type JointPart<'a> = (TailSamples<'a>, Vec<[f32; 2]>, Vec<(usize, f64)>);

/// Poles `(1 − g)·a + g·b` of two continued pole sets, mode by mode.
pub fn chord_poles(a: &[[f32; 2]], b: &[[f32; 2]], g: f64) -> Vec<[f32; 2]> {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let mix = |p: f32, q: f32| ((1.0 - g) * f64::from(p) + g * f64::from(q)) as f32;
            [mix(x[0], y[0]), mix(x[1], y[1])]
        })
        .collect()
}

/// The tails of a set of tables (`nodes`: matrices and continued poles, the
/// same M modes in one-to-one order) with coefficients fitted jointly, so
/// that blended linearly in speed they also fit the tables `between` the
/// nodes: one least-squares problem per table row over every node's and
/// every in-between table's tail samples (the in-between ones on the chord
/// of their nodes' poles). A ridge of `1e-9` of the largest column keeps the
/// columns of real poles' (absent) imaginary parts at zero. Returns each
/// node's tail; [`tail_errors`] assesses it, or any blend of two.
pub fn fit_tails_jointly(
    nodes: &[(&GreenMatrices, Vec<[f32; 2]>)],
    between: &[BetweenNodes<'_>],
    head_lags: usize,
) -> Result<Vec<TailModes>, TailFitError> {
    let m = nodes.first().map_or(0, |(_, p)| p.len());
    if nodes.iter().any(|(_, p)| p.len() != m) {
        return Err(TailFitError("nodes with different mode counts".into()));
    }
    if let Some(b) = between.iter().find(|b| b.left + 1 >= nodes.len()) {
        return Err(TailFitError(format!("no node above node {}", b.left)));
    }
    let width = 2 * m;
    let cols = nodes.len() * width;
    let mut parts: Vec<JointPart<'_>> = Vec::new();
    for (s, (matrices, poles)) in nodes.iter().enumerate() {
        parts.push((
            TailSamples::new(matrices, head_lags, 0.0)?,
            poles.clone(),
            vec![(s, 1.0)],
        ));
    }
    for b in between {
        let poles = chord_poles(&nodes[b.left].1, &nodes[b.left + 1].1, b.weight);
        let weights = vec![(b.left, 1.0 - b.weight), (b.left + 1, b.weight)];
        parts.push((
            TailSamples::new(b.matrices, head_lags, 0.0)?,
            poles,
            weights,
        ));
    }
    let n_rows = parts[0].0.rows.len();
    if parts.iter().any(|(p, _, _)| p.rows.len() != n_rows) {
        return Err(TailFitError("tables with different row counts".into()));
    }
    let total: usize = parts.iter().map(|(p, _, _)| p.t).sum::<usize>() + cols;
    let mut a = Mat::<f64>::zeros(total, cols);
    let mut y = Mat::<f64>::zeros(total, n_rows);
    let mut at = 0;
    for (samples, poles, weights) in &parts {
        let (d, dcols) = design(poles, samples.t);
        for &(node, w) in weights {
            for (ci, &(pm, imag)) in dcols.iter().enumerate() {
                let c = node * width + pm + if imag { m } else { 0 };
                for j in 0..samples.t {
                    a[(at + j, c)] += w * d[(j, ci)];
                }
            }
        }
        for j in 0..samples.t {
            for r in 0..n_rows {
                y[(at + j, r)] = samples.y[(r, j)];
            }
        }
        at += samples.t;
    }
    let largest = (0..cols)
        .map(|c| (0..at).map(|j| a[(j, c)] * a[(j, c)]).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    for c in 0..cols {
        a[(at + c, c)] = 1e-9 * largest;
    }
    let coef = a.qr().solve_lstsq(&y);
    Ok(nodes
        .iter()
        .enumerate()
        .map(|(s, (_, poles))| TailModes {
            poles: poles.clone(),
            coefficients: (0..n_rows)
                .flat_map(|r| (0..width).map(move |c| (r, c)))
                .map(|(r, c)| coef[(s * width + c, r)])
                .collect(),
        })
        .collect())
}

/// `poles` refined where `free` (complex poles only) to fit the tail of
/// every stored row of `m` beyond `head_lags` better: the coefficients by
/// least squares at each trial (variable projection), the poles' logarithms
/// by Gauss–Newton steps with Kaufman's Jacobian and Levenberg–Marquardt
/// damping, `iterations` of them (each tries up to 20 dampings, ×4 apart,
/// before it gives up: near a speed's own lines the first useful steps are
/// short; with 6 the refinement stalled at 4× the target). Continuing the poles of one table to a
/// table at a nearby speed keeps its modes one to one, so that a kernel can
/// blend the two tables' poles and share one recursion.
pub fn refine_poles(
    m: &GreenMatrices,
    head_lags: usize,
    poles: &[[f32; 2]],
    free: &[bool],
    iterations: usize,
) -> Result<Vec<[f32; 2]>, TailFitError> {
    let samples = TailSamples::new(m, head_lags, 0.0)?;
    let (t, y) = (samples.t, samples.y.transpose());
    let mut z: Vec<Complex64> = poles.iter().map(|&p| pole_of(p)).collect();
    let varied: Vec<usize> = (0..z.len())
        .filter(|&q| free.get(q).copied().unwrap_or(false) && z[q].im != 0.0)
        .collect();
    // residual, coefficients and columns of the poles `z`
    let solve = |z: &[Complex64]| {
        let (a, cols) = design_of(z, t);
        let qr = a.qr();
        let c = qr.solve_lstsq(y);
        let e = y - &a * &c;
        let cost = e.squared_norm_l2();
        (a, qr, cols, c, e, cost)
    };
    let (mut a, mut qr, mut cols, mut c, mut e, mut cost) = solve(&z);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let f = varied.len();
        if f == 0 {
            break;
        }
        // ∂/∂(ln|z|) and ∂/∂(arg z) of the columns (Re z^j, Im z^j): j z^j and i j z^j
        let u = Mat::<f64>::from_fn(t, 4 * f, |j, col| {
            let q = varied[col / 4];
            let zj = z[q].powu(j as u32) * j as f64;
            match col % 4 {
                0 => zj.re,
                1 => zj.im,
                2 => -zj.im,
                _ => zj.re,
            }
        });
        let u_perp = &u - &a * qr.solve_lstsq(&u);
        let g_cols = u_perp.transpose() * &u_perp;
        let ute = u.transpose() * &e;
        // the coefficient rows (Re, Im) of each varied mode
        let rows_of = |q: usize| -> [usize; 2] {
            let re = cols.iter().position(|&cq| cq == (q, false)).unwrap_or(0);
            let im = cols.iter().position(|&cq| cq == (q, true)).unwrap_or(re);
            [re, im]
        };
        let crows: Vec<[usize; 2]> = varied.iter().map(|&q| rows_of(q)).collect();
        let n_rows = y.ncols();
        let dot_rows =
            |r1: usize, r2: usize| -> f64 { (0..n_rows).map(|r| c[(r1, r)] * c[(r2, r)]).sum() };
        let mut jtj = Mat::<f64>::zeros(2 * f, 2 * f);
        let mut grad = Mat::<f64>::zeros(2 * f, 1);
        for (i, ri) in crows.iter().enumerate() {
            for (k, rk) in crows.iter().enumerate() {
                let s = [
                    [dot_rows(ri[0], rk[0]), dot_rows(ri[0], rk[1])],
                    [dot_rows(ri[1], rk[0]), dot_rows(ri[1], rk[1])],
                ];
                for pi in 0..2 {
                    for pk in 0..2 {
                        let mut v = 0.0;
                        for (al, s_al) in s.iter().enumerate() {
                            for (be, s_ab) in s_al.iter().enumerate() {
                                v += g_cols[(4 * i + 2 * pi + al, 4 * k + 2 * pk + be)] * s_ab;
                            }
                        }
                        jtj[(2 * i + pi, 2 * k + pk)] = v;
                    }
                }
            }
            for pi in 0..2 {
                let mut v = 0.0;
                for (al, &row) in ri.iter().enumerate() {
                    for r in 0..n_rows {
                        v += ute[(4 * i + 2 * pi + al, r)] * c[(row, r)];
                    }
                }
                grad[(2 * i + pi, 0)] = v;
            }
        }
        let mut improved = false;
        for _ in 0..20 {
            let mut damped = jtj.clone();
            for d in 0..2 * f {
                damped[(d, d)] += lambda * jtj[(d, d)].max(1e-300);
            }
            let step = damped.qr().solve_lstsq(&grad);
            let mut trial = z.clone();
            for (i, &q) in varied.iter().enumerate() {
                let ln = trial[q].ln() + Complex64::new(step[(2 * i, 0)], step[(2 * i + 1, 0)]);
                // stay strictly stable
                trial[q] = Complex64::from_polar(ln.re.exp().min(1.0 - 1e-7), ln.im);
            }
            let next = solve(&trial);
            if next.5 < cost {
                (z, (a, qr, cols, c, e, cost)) = (trial, next);
                lambda = (lambda / 3.0).max(1e-9);
                improved = true;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    Ok(z.iter().map(|z| [z.re as f32, z.im as f32]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three damped lines (radius, angle) in the rows of the matrices of `exact_rows`.
    const LINES: [(f64, f64); 3] = [(0.999, 0.3), (0.998, 1.1), (0.9995, 2.2)];

    /// Rows (N = 2, 3 phases, 1200 lags) whose tail beyond 40 lags is an
    /// exact sum of [`LINES`] (shared poles, row- and phase-dependent
    /// amplitudes), with a broadband head.
    fn exact_rows() -> (GreenMatrices, usize) {
        exact_rows_shifted(0.0)
    }

    /// [`exact_rows`] with every line's amplitude changed by `shift` times
    /// a row- and line-dependent pattern (the tails linear in `shift`).
    fn exact_rows_shifted(shift: f64) -> (GreenMatrices, usize) {
        let (n, lags, h) = (2usize, 1200usize, 40usize);
        let lines = LINES;
        let phases: Vec<(f64, Vec<f64>)> = (0..3)
            .map(|p| {
                let mut w = Vec::new();
                for r in 0..n * n {
                    for l in 0..lags {
                        let mut v = if l < h {
                            ((l * 7 + r) as f64).sin() * 1e-9
                        } else {
                            0.0
                        };
                        if l >= h {
                            for (q, &(rad, ang)) in lines.iter().enumerate() {
                                let pattern = ((r + 2 * q + p) as f64 * 0.3).cos();
                                let amp =
                                    1e-10 * (1.0 + (p * 3 + r + q) as f64 * 0.17 + shift * pattern);
                                v += amp
                                    * rad.powi((l - h) as i32)
                                    * (ang * (l - h) as f64 + q as f64).cos();
                            }
                        }
                        w.push(v);
                    }
                }
                (0.2 * p as f64, w)
            })
            .collect();
        let m = GreenMatrices {
            positions_m: vec![0.0, 1.8],
            speed_m_per_s: 20.0,
            dt_s: 3e-5,
            bay_m: 0.6,
            lags,
            phases,
        };
        (m, h)
    }

    /// Tails linear in a parameter on fixed poles: the joint fit of the two
    /// ends and the middle returns coefficients whose blends are exact at
    /// the middle and at a quarter, which was not fitted.
    #[test]
    fn jointly_fitted_tails_blend_exactly_where_the_tails_are_linear() {
        let h = 40;
        let poles: Vec<[f32; 2]> = LINES
            .iter()
            .map(|&(r, a)| [(r * f64::cos(a)) as f32, (r * f64::sin(a)) as f32])
            .collect();
        let (lo, hi, mid, quarter) = (
            exact_rows_shifted(0.0).0,
            exact_rows_shifted(1.0).0,
            exact_rows_shifted(0.5).0,
            exact_rows_shifted(0.25).0,
        );
        let joint = fit_tails_jointly(
            &[(&lo, poles.clone()), (&hi, poles.clone())],
            &[BetweenNodes {
                matrices: &mid,
                left: 0,
                weight: 0.5,
            }],
            h,
        )
        .unwrap();
        for (m, g) in [(&lo, 0.0), (&mid, 0.5), (&quarter, 0.25), (&hi, 1.0)] {
            let blended = TailModes {
                poles: chord_poles(&poles, &poles, g),
                coefficients: joint[0]
                    .coefficients
                    .iter()
                    .zip(&joint[1].coefficients)
                    .map(|(a, b)| (1.0 - g) * a + g * b)
                    .collect(),
            };
            let e = tail_errors(m, h, blended, 0.0).unwrap();
            // f32 poles of the lines: the rows are exact on them to ≈ 1e-6
            assert!(e.fit_error < 1e-5, "g = {g}: {}", e.fit_error);
        }
        // a node above the last is refused
        let beyond = BetweenNodes {
            matrices: &mid,
            left: 1,
            weight: 0.5,
        };
        assert!(fit_tails_jointly(&[(&lo, poles.clone()), (&hi, poles)], &[beyond], h).is_err());
    }

    /// Exact modal rows are recovered to round-off.
    #[test]
    fn exact_modal_rows_are_recovered() {
        let ((m, h), lines, lags) = (exact_rows(), LINES, 1200);
        let options = TailOptions {
            head_lags: h,
            orders: &[2, 6],
            pencil: 200,
            components: 4,
            stride: 4,
        };
        let fit = fit_tail(&m, &options, 1e-9, 1067.0).unwrap();
        assert_eq!(fit.modes.poles.len(), 3, "{:?}", fit.modes.poles);
        // The floor is the kernel's f32 poles: |δz| ≤ 2^-24 moves z^j by
        // ≤ j·|δz| ≈ 7e-5 at the last of the 1160 fitted lags.
        let floor = (lags - h) as f64 * f64::from(f32::EPSILON) / 2.0;
        assert!(fit.fit_error < floor, "{} vs {floor}", fit.fit_error);
        assert!(fit.harmonic_error < floor, "{}", fit.harmonic_error);
        for &(rad, ang) in &lines {
            let found = fit.modes.poles.iter().any(|p| {
                let z = pole_of(*p);
                (z - Complex64::from_polar(rad, ang)).norm() < 1e-6
            });
            assert!(found, "pole {rad}∠{ang} missing: {:?}", fit.modes.poles);
        }
        // beyond the fitted lags the model keeps ringing: its energy there is reported
        assert!(fit.beyond_memory > 0.0);
        // an order too small for the data cannot meet a tight target
        let low = TailOptions {
            orders: &[2],
            ..options
        };
        assert!(fit_tail(&m, &low, 1e-9, 1067.0).unwrap().fit_error > 1e-3);
    }

    /// Poles 1 % off in decay and 0.2 % in frequency are refined back onto
    /// the lines of exact modal rows; a pole not set free stays as given
    /// (the others then fit only somewhat better: its misfit leaks into them).
    #[test]
    fn refined_poles_return_to_the_lines() {
        let (m, h) = exact_rows();
        let off = |(rad, ang): (f64, f64)| -> [f32; 2] {
            let z = Complex64::from_polar(rad.powf(1.01), ang * 1.002);
            [z.re as f32, z.im as f32]
        };
        let start: Vec<[f32; 2]> = LINES.iter().map(|&l| off(l)).collect();
        let before = fit_tail_on_poles(&m, h, start.clone(), 1067.0).unwrap();
        let refined = refine_poles(&m, h, &start, &[true; 3], 30).unwrap();
        for (&(rad, ang), p) in LINES.iter().zip(&refined) {
            let z = pole_of(*p);
            assert!(
                (z - Complex64::from_polar(rad, ang)).norm() < 1e-6,
                "{z} vs {rad}∠{ang}"
            );
        }
        let after = fit_tail_on_poles(&m, h, refined, 1067.0).unwrap();
        assert!(
            after.fit_error < 1e-4 * before.fit_error,
            "{} vs {}",
            after.fit_error,
            before.fit_error
        );
        let partly = refine_poles(&m, h, &start, &[true, true, false], 30).unwrap();
        assert_eq!(partly[2], start[2]);
        let partly = fit_tail_on_poles(&m, h, partly, 1067.0).unwrap();
        assert!(
            partly.fit_error < before.fit_error,
            "{} vs {}",
            partly.fit_error,
            before.fit_error
        );
    }

    /// A tail with a non-finite coefficient is reported with a NaN error,
    /// not as exact (`f64::max` would drop the NaN).
    #[test]
    fn a_broken_tail_is_not_reported_exact() {
        let (m, h) = exact_rows();
        let poles: Vec<[f32; 2]> = LINES
            .iter()
            .map(|&(rad, ang)| {
                let z = Complex64::from_polar(rad, ang);
                [z.re as f32, z.im as f32]
            })
            .collect();
        let mut modes = fit_tail_on_poles(&m, h, poles, 1067.0).unwrap().modes;
        assert!(tail_errors(&m, h, modes.clone(), 1067.0).unwrap().fit_error < 1e-3);
        modes.coefficients[0] = f64::NAN;
        let broken = tail_errors(&m, h, modes, 1067.0).unwrap();
        assert!(
            broken.fit_error.is_nan() && broken.harmonic_error.is_nan(),
            "{broken:?}"
        );
    }
}
