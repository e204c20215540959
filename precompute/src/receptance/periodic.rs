//! Exact receptances of the infinite periodic track by Floquet (Bloch) waves of the bay transfer matrix.
//!
//! The bay transfer matrix `T = S B(d)` maps the state `[w, theta, Q, M]`
//! just right of one sleeper to just right of the next (`B` the rail
//! segment, `S` the jump `[Q, M] += K_s [w, theta]` of a support). Its four
//! eigenvalues come in pairs `mu, 1/mu` (reciprocity, `det T = 1`); the two
//! Bloch waves with `|mu| < 1` decay towards `+x`, the other two towards
//! `-x`. A point force at `xi` is the jump `[0, 0, -F, -M0]` between a
//! combination of right waves and one of left waves: a 4×4 solve, no
//! truncation, exact periodicity.

use super::{ReceptanceSolver, SolveError};
use crate::model::beam::{Beam, mul};
use crate::model::support::SupportModel;
use crate::model::track::Track;
use nalgebra::{Matrix2, Matrix4, Matrix4x2, SVD, Vector2, Vector4};
use num_complex::Complex64;

/// The infinite periodic track, ready to be solved at any frequency.
#[derive(Debug, Clone)]
pub struct PeriodicTrack {
    beam: Beam,
    support: SupportModel,
    bay_m: f64,
}

/// The Bloch waves of the track at one frequency.
#[derive(Debug, Clone)]
pub struct BlochWaves {
    omega: f64,
    beam: Beam,
    bay_m: f64,
    /// Support dynamic stiffness `K_s(omega)` on `[w, theta]`.
    pub support_stiffness: Matrix2<Complex64>,
    /// States just right of sleeper 0 of the two waves decaying towards `+x`.
    right: Matrix4x2<Complex64>,
    /// Their Floquet multipliers per bay (`|mu| < 1`).
    mu_right: [Complex64; 2],
    /// States just right of sleeper 0 of the two waves decaying towards `-x`.
    left: Matrix4x2<Complex64>,
    /// Their multipliers (`|mu| > 1`).
    mu_left: [Complex64; 2],
}

/// The field of a point source: amplitudes of the right and left Bloch waves.
#[derive(Debug, Clone, Copy)]
pub struct PointSource {
    /// Source position reduced to the reference bay `[0, d)`, m.
    xi_m: f64,
    /// Whole bays removed by the reduction.
    shift_bays: f64,
    alpha: Vector2<Complex64>,
    beta: Vector2<Complex64>,
}

impl PeriodicTrack {
    /// The periodic track of `track` (assumed validated).
    pub fn new(track: &Track) -> Self {
        PeriodicTrack {
            beam: Beam::new(&track.rail),
            support: SupportModel::new(&track.support, track.rail.h),
            bay_m: track.support.d,
        }
    }

    /// Sleeper spacing `d`, m.
    pub fn bay_m(&self) -> f64 {
        self.bay_m
    }

    /// The rail as a beam.
    pub fn beam(&self) -> &Beam {
        &self.beam
    }

    /// Bloch waves at angular frequency `omega` (rad/s, `>= 0`).
    pub fn floquet(&self, omega: f64) -> Result<BlochWaves, SolveError> {
        let ks = super::support_stiffness(&self.support, omega)?;
        let b = self.beam.transfer(omega, self.bay_m);
        let mut s = Matrix4::<Complex64>::identity();
        s.fixed_view_mut::<2, 2>(2, 0).copy_from(&ks);
        let t = s * b;
        // Units that balance [w, theta, Q, M] (m, rad, N, N m) for the rail's bending length scale.
        let [l1, l2] = self.beam.wave_exponents(omega);
        let len = (1.0 / l1.norm().max(l2.norm())).min(self.bay_m);
        let ei = self.beam.bending.norm();
        let units = [1.0, 1.0 / len, ei / len.powi(3), ei / len.powi(2)];
        // Palindromic characteristic polynomial: nu = mu + 1/mu solves nu^2 - c1 nu + (c2 - 2) = 0.
        let c1 = t.trace();
        let c2 = (c1 * c1 - (t * t).trace()) / 2.0;
        let disc = (c1 * c1 - (c2 - 2.0) * 4.0).sqrt();
        let nus = [(c1 + disc) / 2.0, (c1 - disc) / 2.0];
        let mut right = Matrix4x2::zeros();
        let mut left = Matrix4x2::zeros();
        let mut mu_right = [Complex64::from(0.0); 2];
        let mut mu_left = [Complex64::from(0.0); 2];
        for (k, nu) in nus.into_iter().enumerate() {
            let root = (nu * nu - 4.0).sqrt();
            let big = if (nu + root).norm() >= (nu - root).norm() {
                (nu + root) / 2.0
            } else {
                (nu - root) / 2.0
            };
            let small = 1.0 / big;
            let v_small = null_vector(&t, small, &units)
                .ok_or_else(|| SolveError::at(omega, FLOQUET_FAILED))?;
            let v_big = null_vector(&t, big, &units)
                .ok_or_else(|| SolveError::at(omega, FLOQUET_FAILED))?;
            // Damped waves: |mu| < 1 decays to the right. Undamped (|mu| = 1): the one carrying energy to +x.
            let small_goes_right = if (small.norm() - 1.0).abs() > 1e-9 {
                true
            } else {
                power_flow(omega, &v_small) >= power_flow(omega, &v_big)
            };
            let (r, mr, l, ml) = if small_goes_right {
                (v_small, small, v_big, big)
            } else {
                (v_big, big, v_small, small)
            };
            right.set_column(k, &r);
            left.set_column(k, &l);
            mu_right[k] = mr;
            mu_left[k] = ml;
        }
        Ok(BlochWaves {
            omega,
            beam: self.beam,
            bay_m: self.bay_m,
            support_stiffness: ks,
            right,
            mu_right,
            left,
            mu_left,
        })
    }
}

impl BlochWaves {
    /// Angular frequency, rad/s.
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// Transfer matrix of a rail segment of length `len_m` at this frequency.
    pub fn transfer(&self, len_m: f64) -> Matrix4<Complex64> {
        self.beam.transfer(self.omega, len_m)
    }

    /// Floquet multipliers per bay of the two waves decaying towards `+x` (`|mu| < 1` with damping).
    pub fn multipliers(&self) -> [Complex64; 2] {
        self.mu_right
    }

    /// Bloch solution matrix `Y(x)` (4×2) of the right (`right = true`) or left waves, `x` in metres from sleeper 0.
    ///
    /// At a sleeper the state just right of it is returned (`w`, `theta` are continuous there).
    pub fn bloch(&self, x: f64, right: bool) -> Matrix4x2<Complex64> {
        let j = (x / self.bay_m).floor();
        let s = x - j * self.bay_m;
        let (modes, mu) = if right {
            (&self.right, &self.mu_right)
        } else {
            (&self.left, &self.mu_left)
        };
        let mut y = mul(&self.beam.transfer(self.omega, s), modes);
        for (k, m) in mu.iter().enumerate() {
            let scale = m.powi(j as i32);
            for z in y.column_mut(k).iter_mut() {
                *z *= scale;
            }
        }
        y
    }

    /// The field of a unit point force (`force_n`, N) and moment (`moment_nm`, N m) at `xi_m`.
    pub fn source(
        &self,
        xi_m: f64,
        force_n: f64,
        moment_nm: f64,
    ) -> Result<PointSource, SolveError> {
        let shift = (xi_m / self.bay_m).floor();
        let xi = xi_m - shift * self.bay_m;
        let mut src = self.source_in_bay(xi, &self.transfer(xi), force_n, moment_nm)?;
        src.shift_bays = shift;
        Ok(src)
    }

    /// [`BlochWaves::source`] for `xi_m` in `[0, d)` given the rail transfer matrix `B(xi)` (saves recomputing it).
    pub fn source_in_bay(
        &self,
        xi_m: f64,
        transfer_xi: &Matrix4<Complex64>,
        force_n: f64,
        moment_nm: f64,
    ) -> Result<PointSource, SolveError> {
        // Inside bay 0 the Bloch matrices are B(xi) times the wave states at sleeper 0.
        let yr = mul(transfer_xi, &self.right);
        let yl = mul(transfer_xi, &self.left);
        let mut m = Matrix4::<Complex64>::zeros();
        m.fixed_view_mut::<4, 2>(0, 0).copy_from(&yr);
        m.fixed_view_mut::<4, 2>(0, 2).copy_from(&(-yl));
        let jump = Vector4::new(
            0.0.into(),
            0.0.into(),
            Complex64::from(-force_n),
            Complex64::from(-moment_nm),
        );
        let c = m
            .lu()
            .solve(&jump)
            .ok_or_else(|| SolveError::at(
                self.omega,
                "source jump system is singular: the track carries no decaying wave at this \
                 frequency (an undamped track at a band edge: give `rail.eta` or `support.eta` > 0)",
            ))?;
        Ok(PointSource {
            xi_m,
            shift_bays: 0.0,
            alpha: Vector2::new(c[0], c[1]),
            beta: Vector2::new(c[2], c[3]),
        })
    }

    /// State `[w, theta, Q, M]` at `x_m` due to `src`.
    pub fn state(&self, src: &PointSource, x_m: f64) -> Vector4<Complex64> {
        let x = x_m - src.shift_bays * self.bay_m;
        if x >= src.xi_m {
            mul(&self.bloch(x, true), &src.alpha)
        } else {
            mul(&self.bloch(x, false), &src.beta)
        }
    }

    /// The right and left wave matrices at sleeper 0 (states just right of it) and their multipliers.
    pub fn waves(
        &self,
    ) -> (
        Matrix4x2<Complex64>,
        [Complex64; 2],
        Matrix4x2<Complex64>,
        [Complex64; 2],
    ) {
        (self.right, self.mu_right, self.left, self.mu_left)
    }
}

impl PointSource {
    /// Amplitudes of the right waves (used for `x >= xi`) and the left waves.
    pub fn amplitudes(&self) -> (Vector2<Complex64>, Vector2<Complex64>) {
        (self.alpha, self.beta)
    }

    /// Source position in the reference bay `[0, d)`, m.
    pub fn reduced_position_m(&self) -> f64 {
        self.xi_m
    }
}

/// Why the Bloch waves of a bay could not be found, and what to change.
const FLOQUET_FAILED: &str = "Floquet eigenvector not found: the transfer matrix over one bay \
     `support.d` is degenerate or overflows (an undamped track at a band edge: give `rail.eta` or \
     `support.eta` > 0)";

/// Vector spanning the null space of `t - mu I` (smallest singular vector, computed in balanced `units`).
fn null_vector(
    t: &Matrix4<Complex64>,
    mu: Complex64,
    units: &[f64; 4],
) -> Option<Vector4<Complex64>> {
    let a = Matrix4::from_fn(|i, j| {
        let d = if i == j { mu } else { Complex64::from(0.0) };
        (t[(i, j)] - d) * (units[j] / units[i])
    });
    // A non-finite transfer matrix (a bay so long that its waves overflow)
    // has no null vector, and an unconverged SVD would iterate forever.
    if !a.iter().all(|z| z.is_finite()) {
        return None;
    }
    let svd = SVD::try_new(a, false, true, f64::EPSILON, 10_000)?;
    let v_t = svd.v_t?;
    let k = svd.singular_values.imin();
    let v = Vector4::from_fn(|i, _| v_t[(k, i)].conj() * units[i]);
    let n = v[0].norm().max(v[1].norm() * units[0] / units[1]);
    (n > 0.0 && v.iter().all(|z| z.is_finite())).then(|| v / Complex64::from(n))
}

/// Time-averaged power carried towards `+x` by the state `y = [w, theta, Q, M]`, W.
fn power_flow(omega: f64, y: &Vector4<Complex64>) -> f64 {
    // The material left of a section pushes the right part with -Q and -M.
    let iw = Complex64::new(0.0, omega);
    -0.5 * (y[2] * (iw * y[0]).conj() + y[3] * (iw * y[1]).conj()).re
}

impl ReceptanceSolver for PeriodicTrack {
    fn responses(
        &self,
        omega: f64,
        xi_m: f64,
        xs_m: &[f64],
    ) -> Result<Vec<[Complex64; 2]>, SolveError> {
        let fl = self.floquet(omega)?;
        let src = fl.source(xi_m, 1.0, 0.0)?;
        Ok(xs_m
            .iter()
            .map(|&x| {
                let y = fl.state(&src, x);
                [y[0], y[1]]
            })
            .collect())
    }

    fn bay_m(&self) -> f64 {
        self.bay_m
    }
}
