//! Receptances `G(x, xi, omega)` of the infinite periodic track: exact Floquet method and direct method.

pub mod direct;
pub mod periodic;

use num_complex::Complex64;
use rayon::prelude::*;

pub use direct::DirectTrack;
pub use periodic::{BlochWaves, PeriodicTrack, PointSource};

/// Whose fault a [`SolveError`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveErrorKind {
    /// The track or scenario asks for something the solver cannot do (a
    /// singular system at a frequency, a memory longer than the transform).
    Input,
    /// A broken invariant of the solver itself: not the input's fault.
    Internal,
}

/// A frequency at which a solver could not produce a receptance.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.describe())]
pub struct SolveError {
    /// Angular frequency, rad/s (NaN for a failure at no particular frequency).
    pub omega: f64,
    /// What failed.
    pub message: String,
    /// Whether the input or the solver is at fault.
    pub kind: SolveErrorKind,
}

impl SolveError {
    /// A failure caused by the input at angular frequency `omega`.
    pub fn at(omega: f64, message: &str) -> Self {
        SolveError {
            omega,
            message: message.into(),
            kind: SolveErrorKind::Input,
        }
    }

    /// A failure caused by the input that belongs to no frequency (`omega` is NaN).
    pub fn general(message: &str) -> Self {
        SolveError::at(f64::NAN, message)
    }

    /// A broken invariant of the solver at angular frequency `omega` (NaN
    /// for none): [`SolveErrorKind::Internal`].
    pub fn internal_at(omega: f64, message: &str) -> Self {
        SolveError {
            kind: SolveErrorKind::Internal,
            ..SolveError::at(omega, message)
        }
    }

    /// A broken invariant of the solver at no particular frequency.
    pub fn internal(message: &str) -> Self {
        SolveError::internal_at(f64::NAN, message)
    }

    /// True for a failure of the solver itself, false for bad input.
    pub fn is_internal(&self) -> bool {
        self.kind == SolveErrorKind::Internal
    }
}

impl SolveError {
    /// `at F Hz: message`, or the message alone for a failure at no frequency.
    fn describe(&self) -> String {
        if self.omega.is_nan() {
            self.message.clone()
        } else {
            format!(
                "at {:.6} Hz: {}",
                self.omega / (2.0 * std::f64::consts::PI),
                self.message
            )
        }
    }
}

/// Anything that gives the rail's response to a unit vertical harmonic force.
pub trait ReceptanceSolver: Sync {
    /// `[w, theta]` (m/N, rad/N) at every `xs_m` for a unit force at `xi_m`, angular frequency `omega` (rad/s).
    fn responses(
        &self,
        omega: f64,
        xi_m: f64,
        xs_m: &[f64],
    ) -> Result<Vec<[Complex64; 2]>, SolveError>;

    /// Sleeper spacing `d`, m.
    fn bay_m(&self) -> f64;

    /// Point receptance `G^w(x, x, omega)`, m/N.
    fn point(&self, omega: f64, x_m: f64) -> Result<Complex64, SolveError> {
        Ok(self.responses(omega, x_m, &[x_m])?[0][0])
    }
}

/// Which full solver to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Exact Floquet solution of the infinite periodic track (default).
    Periodic,
    /// Free rail plus `bays` bays of discrete supports (the paper's method).
    Direct {
        /// Number of bays (the track has `bays + 1` supports centred on sleeper 0).
        bays: usize,
    },
}

/// The support's dynamic stiffness `K_s(omega)` on `[w, theta]`, or why it has none.
fn support_stiffness(
    support: &crate::model::support::SupportModel,
    omega: f64,
) -> Result<nalgebra::Matrix2<num_complex::Complex64>, SolveError> {
    support.stiffness(omega).ok_or_else(|| {
        SolveError::at(
            omega,
            "support dynamic stiffness is singular: an undamped resonance of the sleeper and \
             ballast masses on their springs at this frequency (give the layers damping: \
             `support.eta`, a layer's `eta` or its dashpots)",
        )
    })
}

/// The solver of `track` by `method`.
pub fn solver(track: &crate::Track, method: Method) -> Box<dyn ReceptanceSolver> {
    match method {
        Method::Periodic => Box::new(PeriodicTrack::new(track)),
        Method::Direct { bays } => Box::new(DirectTrack::new(track, bays)),
    }
}

/// Responses at `xs_m` to a unit force at `xi_m` for every frequency of `freqs_hz`, in parallel.
///
/// `result[f][j]` is `[w, theta]` at `xs_m[j]` for `freqs_hz[f]`.
pub fn sweep(
    solver: &dyn ReceptanceSolver,
    freqs_hz: &[f64],
    xi_m: f64,
    xs_m: &[f64],
) -> Result<Vec<Vec<[Complex64; 2]>>, SolveError> {
    freqs_hz
        .par_iter()
        .map(|&f| solver.responses(2.0 * std::f64::consts::PI * f, xi_m, xs_m))
        .collect()
}

/// `n` frequencies from `f_min` to `f_max` inclusive with step `df` (Hz).
pub fn frequency_grid(f_min: f64, f_max: f64, df: f64) -> Vec<f64> {
    let n = ((f_max - f_min) / df + 1e-9).floor() as usize + 1;
    (0..n).map(|k| f_min + k as f64 * df).collect()
}

#[cfg(test)]
mod tests;
