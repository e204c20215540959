//! The wheels: their parameters, the Hertz law and the Newmark rule that
//! moves them between ticks.

use nalgebra::{SMatrix, SVector};

use super::{ContactStep, MAX_NEWTON_ITERATIONS, MAX_STEP_HALVINGS, RailTerms};
use crate::error::ContactError;

/// Parameters of one wheel.
///
/// ```
/// use railgreen_core::Wheel;
/// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
/// // the Hertz law P = C·δ^1.5 gives the static load at the static compression
/// let p = wheel.hertz_n_per_m1_5 * wheel.static_compression_m().powf(1.5);
/// assert!((p - wheel.static_load_n).abs() < 1e-4 * wheel.static_load_n);
/// ```
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wheel {
    /// Unsprung mass m (kg), finite and > 0.
    pub unsprung_mass_kg: f32,
    /// Static load Q (N), finite and > 0.
    pub static_load_n: f32,
    /// Hertz constant C (N/m^1.5), finite and > 0.
    pub hertz_n_per_m1_5: f32,
}

impl Wheel {
    /// Static Hertz compression δ0 = (Q/C)^{2/3} (m).
    ///
    /// ```
    /// use railgreen_core::Wheel;
    /// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// let d0 = wheel.static_compression_m(); // (75e3 / 9.4e10)^(2/3) ≈ 86 µm
    /// assert!((d0 - 8.6e-5).abs() < 1e-6);
    /// ```
    pub fn static_compression_m(&self) -> f32 {
        libm::powf(self.static_load_n / self.hertz_n_per_m1_5, 2.0 / 3.0)
    }

    /// Linearised contact stiffness at the static load,
    /// k_H = 3/2·C^{2/3}·Q^{1/3} (N/m).
    ///
    /// ```
    /// use railgreen_core::Wheel;
    /// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// // dP/dδ of P = C·δ^1.5 at δ0 is 3/2·Q/δ0 (about 1.3 GN/m here)
    /// let k = wheel.contact_stiffness_n_per_m();
    /// let want = 1.5 * wheel.static_load_n / wheel.static_compression_m();
    /// assert!((k - want).abs() < 1e-5 * want);
    /// ```
    pub fn contact_stiffness_n_per_m(&self) -> f32 {
        1.5 * libm::powf(self.hertz_n_per_m1_5, 2.0 / 3.0) * libm::cbrtf(self.static_load_n)
    }

    pub(super) fn validate(&self, wheel: usize) -> Result<(), ContactError> {
        for (value, field) in [
            (self.unsprung_mass_kg, "unsprung_mass_kg"),
            (self.static_load_n, "static_load_n"),
            (self.hertz_n_per_m1_5, "hertz_n_per_m1_5"),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ContactError::OutOfRange {
                    wheel,
                    field,
                    requirement: "must be finite and > 0",
                });
            }
        }
        Ok(())
    }
}

/// The wheels on their Hertz springs (Newmark average acceleration): the
/// configuration (wheels, dt) with the wheels' state (displacement,
/// velocity, acceleration, last forces and rail displacements).
#[derive(Clone, Copy, Debug)]
pub(super) struct WheelDynamics<const N: usize> {
    pub(super) wheels: [Wheel; N],
    pub(super) dt_s: f32,
    /// Newmark wheel compliance per step β = dt²/(4m) (m/N).
    pub(super) beta: SVector<f32, N>,
    pub(super) hertz: SVector<f32, N>,
    pub(super) static_load: SVector<f32, N>,
    pub(super) z: SVector<f32, N>,
    pub(super) v: SVector<f32, N>,
    pub(super) a: SVector<f32, N>,
    pub(super) force: SVector<f32, N>,
    pub(super) rail: SVector<f32, N>,
}

impl<const N: usize> WheelDynamics<N> {
    /// Wheels at rest in static equilibrium on a rail prefilled with their
    /// static loads, whose rail terms are `(history, A)`: each wheel at
    /// `w0_k + r0_k + δ0_k` with `w0 = history + A·Q`.
    pub(super) fn at_rest(
        wheels: [Wheel; N],
        dt_s: f32,
        (history, a_mat): RailTerms<N>,
        roughness_m: [f32; N],
    ) -> Self {
        let static_load = SVector::<f32, N>::from(wheels.map(|w| w.static_load_n));
        let w0 = history + a_mat * static_load;
        let delta0 = SVector::<f32, N>::from(wheels.map(|w| w.static_compression_m()));
        Self {
            wheels,
            dt_s,
            beta: SVector::<f32, N>::from(wheels.map(|w| dt_s * dt_s / (4.0 * w.unsprung_mass_kg))),
            hertz: SVector::<f32, N>::from(wheels.map(|w| w.hertz_n_per_m1_5)),
            static_load,
            z: w0 + SVector::from(roughness_m) + delta0,
            v: SVector::zeros(),
            a: SVector::zeros(),
            force: static_load,
            rail: w0,
        }
    }

    /// One step's contact forces for the rail terms `(history, A)` of this
    /// tick (`w = history + A·P`) and the roughness under each wheel: the
    /// step and the wheels' next state (the caller commits it once the
    /// forces are pushed to its kernel).
    pub(super) fn solve(
        &self,
        (history, a_mat): RailTerms<N>,
        roughness_m: [f32; N],
    ) -> Result<(ContactStep<N>, Self), ContactError> {
        let dt = self.dt_s;
        let m_mat = a_mat + SMatrix::from_diagonal(&self.beta);
        let z_pred = self.z
            + self.v * dt
            + self.a * (0.25 * dt * dt)
            + self.beta.component_mul(&self.static_load);
        let s = z_pred - history - SVector::from(roughness_m);

        // Start from the compressions that the last forces would give now.
        let mut delta = s - m_mat * self.force;
        let residual = |delta: &SVector<f32, N>| {
            let (p, dp) = hertz(&self.hertz, delta);
            let mp = m_mat * p;
            let g = delta - s + mp;
            // round-off level of G: a few ulps of its largest term
            let tol = 32.0 * f32::EPSILON * (s.amax() + delta.amax() + mp.amax());
            (g, dp, tol)
        };
        let (mut g, mut dp, mut tol) = residual(&delta);
        let mut iterations = 0u8;
        let mut converged = g.amax() <= tol;
        while !converged && usize::from(iterations) < MAX_NEWTON_ITERATIONS {
            iterations += 1;
            let jac = SMatrix::<f32, N, N>::identity() + m_mat * SMatrix::from_diagonal(&dp);
            let step = match jac.try_inverse() {
                Some(inv) => -(inv * g),
                // J = I + M·diag(dP/dδ) is singular only for a pathological
                // table; fall back to the diagonal (Jacobi) step.
                None => -g.zip_map(&(m_mat.diagonal().component_mul(&dp)), |g, j| g / (1.0 + j)),
            };
            let norm = g.amax();
            let mut lambda = 1.0f32;
            let mut trial = delta + step;
            let mut next = residual(&trial);
            for _ in 0..MAX_STEP_HALVINGS {
                if next.0.amax() < norm {
                    break;
                }
                lambda *= 0.5;
                trial = delta + step * lambda;
                next = residual(&trial);
            }
            delta = trial;
            (g, dp, tol) = next;
            converged = g.amax() <= tol;
        }

        let (force, _) = hertz(&self.hertz, &delta);
        let rail = history + a_mat * force;
        let z = z_pred - self.beta.component_mul(&force);
        let a = (self.static_load - force)
            .component_div(&SVector::from(self.wheels.map(|w| w.unsprung_mass_kg)));
        let v = self.v + (self.a + a) * (0.5 * dt);
        let bad = |x: &SVector<f32, N>| x.iter().position(|x| !x.is_finite());
        if let Some(wheel) = bad(&force).or(bad(&z)).or(bad(&v)).or(bad(&rail)) {
            return Err(ContactError::NonFiniteForce { wheel });
        }
        let step = ContactStep {
            force_n: force.into(),
            rail_m: rail.into(),
            wheel_m: z.into(),
            wheel_acceleration_m_per_s2: a.into(),
            compression_m: (z - rail - SVector::from(roughness_m)).into(),
            iterations,
            converged,
        };
        let next = Self {
            z,
            v,
            a,
            force,
            rail,
            ..*self
        };
        Ok((step, next))
    }
}

/// Hertz law and its derivative: (P, dP/dδ) for compressions δ (N, N/m).
fn hertz<const N: usize>(
    c: &SVector<f32, N>,
    delta: &SVector<f32, N>,
) -> (SVector<f32, N>, SVector<f32, N>) {
    // `if` rather than `f32::max`, which is a libcall (fmaxf) on thumbv7em
    let pos = delta.map(|d| if d > 0.0 { d } else { 0.0 });
    let root = pos.map(libm::sqrtf);
    let p = pos.zip_zip_map(&root, c, |d, r, c| c * d * r);
    let dp = root.zip_map(c, |r, c| 1.5 * c * r);
    (p, dp)
}
