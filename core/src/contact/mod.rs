//! Wheel–rail coupling: N wheels on Hertz springs riding on the kernel.
//!
//! Each wheel k has an unsprung mass m_k (kg), a static load Q_k (N) (the
//! share of the vehicle weight and suspension preload, constant) and a Hertz
//! constant C_k (N/m^1.5). With z_k the wheel displacement, w_k the rail
//! displacement under the wheel and r_k the roughness (all in m, positive
//! downward; r_k > 0 is a dip in the running surface):
//!
//! ```text
//! δ_k = z_k − w_k − r_k                  contact compression (m)
//! P_k = C_k · max(0, δ_k)^{3/2}          contact force (N), ≥ 0
//! m_k z_k'' = Q_k − P_k                  wheel
//! w   = history + A · P                  kernel: past loads + lag-0 N×N part
//! ```
//!
//! The wheel is integrated by Newmark's average-acceleration rule
//! (β = 1/4, γ = 1/2; unconditionally stable, no numerical damping):
//! z_{n+1} = z*_k − β_k P_k with the predictor
//! z*_k = z_n + dt·v_n + dt²/4·a_n + β_k Q_k and β_k = dt²/(4 m_k) (m/N).
//! Hence, per step, the compressions δ solve the N coupled equations
//!
//! ```text
//! G(δ) = δ − s + M · P(δ) = 0,   s = z* − history − r,   M = A + diag(β)
//! ```
//!
//! solved by at most [`MAX_NEWTON_ITERATIONS`] Newton iterations with the
//! Jacobian `J = I + M · diag(dP/dδ)`, `dP/dδ = 3/2·C·max(0, δ)^{1/2}`, and a
//! step-halving line search on ‖G‖∞ (the non-smooth kink at δ = 0 makes full
//! steps overshoot when a wheel lands). Out of contact (δ ≤ 0) the row of J
//! is the identity, P = 0 and the wheel is in free flight; nothing divides by
//! the compression, so loss of contact cannot produce NaN.
//!
//! The coupling starts from static equilibrium: the kernel is prefilled with
//! the static loads Q, the wheels stand at the static rail deflection plus
//! the static Hertz compression δ0 = (Q/C)^{2/3}, at rest.
//!
//! ```
//! # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
//! use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
//! // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
//! let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
//! let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
//! let mut storage = State::<3, 10, 0>::new(&kernel)?;
//! let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
//! assert_eq!(c.forces_n(), [75e3; 3]); // static equilibrium
//! let s = c.step([1e-3, 0.0, 0.0], ())?; // a 1 mm deep dip under wheel 0
//! assert_eq!(s.force_n[0], 0.0); // wheel 0 loses contact,
//! assert!(s.compression_m[0] < 0.0); // lifts off the rail
//! assert!((s.wheel_acceleration_m_per_s2[0] - 125.0).abs() < 1e-3); // and falls: Q/m
//! assert!(s.force_n[1..].iter().all(|p| p.is_finite() && *p > 0.0));
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

use nalgebra::{SMatrix, SVector};

use crate::convolution::Convolution;
use crate::error::ContactError;

#[cfg(test)]
mod tests;
mod wheel;

pub use wheel::Wheel;
use wheel::WheelDynamics;

/// Maximum number of Newton iterations per step (fixed bound on the cost).
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
/// use railgreen_core::contact::MAX_NEWTON_ITERATIONS;
/// # let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
/// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
/// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
/// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
/// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
/// let s = c.step([2e-5, 0.0, 0.0], ())?; // a 20 µm dip under wheel 0
/// assert!(usize::from(s.iterations) <= MAX_NEWTON_ITERATIONS);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
pub const MAX_NEWTON_ITERATIONS: usize = 12;

/// Maximum number of step halvings in the line search of one iteration.
///
/// With [`MAX_NEWTON_ITERATIONS`], it bounds the work of a step whatever the
/// data: one residual (Hertz law and N×N product) to start, then per
/// iteration one full step and at most this many halved ones.
///
/// ```
/// use railgreen_core::contact::{MAX_NEWTON_ITERATIONS, MAX_STEP_HALVINGS};
/// let max_residuals = 1 + MAX_NEWTON_ITERATIONS * (1 + MAX_STEP_HALVINGS);
/// assert_eq!(max_residuals, 85);
/// assert_eq!(0.5f32.powi(MAX_STEP_HALVINGS as i32), 1.0 / 64.0); // the shortest step
/// ```
pub const MAX_STEP_HALVINGS: usize = 6;

/// Result of one coupled step.
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
/// use railgreen_core::contact::MAX_NEWTON_ITERATIONS;
/// # let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
/// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
/// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
/// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
/// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
/// let s = c.step([1e-5, 0.0, 0.0], ())?; // a 10 µm dip under wheel 0
/// assert!(s.converged && usize::from(s.iterations) <= MAX_NEWTON_ITERATIONS);
/// assert!(s.force_n.iter().all(|&p| p >= 0.0) && s.force_n[0] < 75e3);
/// // δ = z − w − r and m·z'' = Q − P, for each wheel
/// assert!((s.compression_m[0] - (s.wheel_m[0] - s.rail_m[0] - 1e-5)).abs() < 1e-9);
/// let a = (75e3 - s.force_n[1]) / 600.0;
/// assert!((s.wheel_acceleration_m_per_s2[1] - a).abs() < 1e-3);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactStep<const N: usize> {
    /// Contact force under each wheel P_k ≥ 0 (N).
    pub force_n: [f32; N],
    /// Rail displacement under each wheel w_k (m, downward).
    pub rail_m: [f32; N],
    /// Wheel displacement z_k (m, downward).
    pub wheel_m: [f32; N],
    /// Wheel acceleration z_k'' = (Q_k − P_k)/m_k (m/s², downward): what an
    /// axle-box accelerometer measures.
    pub wheel_acceleration_m_per_s2: [f32; N],
    /// Contact compression δ_k = z_k − w_k − r_k (m); ≤ 0 means no contact.
    pub compression_m: [f32; N],
    /// Newton iterations used (≤ [`MAX_NEWTON_ITERATIONS`]).
    pub iterations: u8,
    /// Whether ‖G‖∞ reached the round-off level within the iteration bound.
    pub converged: bool,
}

/// N wheels on Hertz springs coupled to a [`Convolution`]: the
/// configuration (a table's [`Kernel`](crate::Kernel), or a table set's
/// [`SpeedKernel`](crate::SpeedKernel) for a train that brakes or
/// accelerates, and the wheels) with the wheels' state (displacement,
/// velocity, acceleration, last forces), running on a convolution state the
/// caller owns and lends as a size-erased view — a const-generic
/// [`State`](crate::State) or [`SpeedState`](crate::SpeedState) on
/// firmware, a `HeapState` or `HeapSpeedState` (feature `std`) on the host;
/// N is a type parameter (the fixed-size Newton system). Each step is given,
/// with the roughness under each wheel, the convolution's motion: `()` on a
/// table, the distance travelled during the tick (m, odometry) on a table
/// set, whose rail terms then come from the tables around the current
/// speed; at a table's own speed that is the table's coupling bit for bit.
///
/// ```
/// use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// let table = Table::from_bytes(table_bytes)?;
/// let kernel = Kernel::new(&table);
/// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
/// let mut storage = State::<3, 10, 0>::new(&kernel)?;
/// let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
/// // static equilibrium at t_0: the static loads, the wheels at rest, each
/// // above the static rail deflection by the static Hertz compression
/// assert_eq!((c.forces_n(), c.wheel_velocity_m_per_s(), c.steps()), ([75e3; 3], [0.0; 3], 1));
/// let (z, w) = (c.wheel_displacement_m(), c.rail_displacement_m());
/// assert!((z[0] - w[0] - wheel.static_compression_m()).abs() < 1e-9);
/// let s = c.step([1e-5, 0.0, 0.0], ())?; // t_1: a 10 µm dip under wheel 0
/// assert!(s.converged && s.force_n[0] < 75e3);
/// // the accessors give the last step's values
/// assert_eq!((c.forces_n(), c.rail_displacement_m(), c.wheel_displacement_m()), (s.force_n, s.rail_m, s.wheel_m));
/// assert_eq!(c.wheel_acceleration_m_per_s2(), s.wheel_acceleration_m_per_s2);
/// assert!(c.wheel_velocity_m_per_s()[0] > 0.0); // wheel 0, less loaded, moves down
/// assert_eq!((c.steps(), c.state().cursor().steps()), (2, 2));
/// assert_eq!((c.wheels()[2].static_load_n, c.convolution().n_lags()), (75e3, 5));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
///
/// On a table set along a speed profile:
///
/// ```
/// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
/// use railgreen_core::{Coupling, Kernel, SpeedKernel, SpeedState, TableSet, Wheel};
/// // tests/data/speeds_f32.rgs: N = 1, H = 2, M = 1 at 10 and 20 m/s, dt = 0.1 ms
/// let set = TableSet::from_bytes(set_bytes)?;
/// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
/// let schedule = SpeedKernel::new(&kernels)?;
/// let mut storage = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
/// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
/// // in static equilibrium at 12 m/s (1.2 mm per tick)
/// let mut c = Coupling::new(schedule, storage.view(), [wheel], [0.0], 1.2e-3)?;
/// assert_eq!(c.forces_n(), [75e3]);
/// let s = c.step([1e-5], 1.3e-3)?; // a 10 µm dip, at 13 m/s
/// assert!(s.converged && s.force_n[0] < 75e3 && c.report().table_index == 0);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Coupling<'s, C: Convolution, const N: usize> {
    convolution: C,
    state: C::State<'s>,
    dynamics: WheelDynamics<N>,
    report: C::Report,
}

/// The rail terms of a tick: under each wheel the displacement from the
/// past forces (m) and the lag-0 matrix A (m/N), `w = h + A·P`.
type RailTerms<const N: usize> = (SVector<f32, N>, SMatrix<f32, N, N>);

/// The rail terms of the tick that moves by `motion`, and its report.
fn rail_terms<C: Convolution, const N: usize>(
    convolution: &C,
    state: &mut C::State<'_>,
    motion: C::Motion,
) -> Result<(RailTerms<N>, C::Report), ContactError> {
    let mut history = SVector::<f32, N>::zeros();
    let mut rows = [[0.0f32; N]; N];
    let report = convolution.rail_terms(
        state,
        motion,
        history.as_mut_slice(),
        rows.as_flattened_mut(),
    )?;
    // `rows[k][i]` is row-major; nalgebra reads arrays by columns
    Ok((
        (history, SMatrix::<f32, N, N>::from(rows).transpose()),
        report,
    ))
}

impl<'s, C: Convolution, const N: usize> Coupling<'s, C, N> {
    /// Couples `wheels` to `convolution` in static equilibrium at the motion
    /// `motion`: prefills `state` with the static loads (phase 0,
    /// [`Convolution::prefill`]), then puts each wheel at rest at
    /// `w0_k + r0_k + δ0_k`, where w0 is the static rail deflection of the
    /// prefilled state and `roughness_m` the roughness r0 under each wheel at
    /// the start (m); t_0 is pushed.
    ///
    /// Errors: [`ContactError::OutOfRange`] for a bad wheel,
    /// [`ContactError::NonFiniteRoughness`], and [`ContactError::Kernel`]
    /// with [`KernelError::ShapeMismatch`](crate::KernelError::ShapeMismatch)
    /// if `state` does not fit the table or N (on a table set also a bad
    /// distance or a speed outside the set).
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// use railgreen_core::kernel::{Cursor, StateView};
    /// use railgreen_core::{ContactError, Coupling, Kernel, KernelError, State, Table, Wheel};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// let c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// assert_eq!(c.forces_n(), [75e3; 3]); // in static equilibrium
    /// assert_eq!(c.wheel_velocity_m_per_s(), [0.0; 3]); // at rest
    /// // caller storage with rings of 8 < 2·H samples does not fit the table
    /// let (mut ring, mut quanta, mut modes) = ([0.0f32; 3 * 8], [0i16; 3 * 8], [0.0f32; 0]);
    /// let mut cursor = Cursor::default();
    /// let short = StateView::new(&mut ring, &mut quanta, &mut modes, &mut cursor, 3, 8, 0)
    ///     .ok_or("sizes")?;
    /// let e = Coupling::new(kernel, short, [wheel; 3], [0.0; 3], ()).err();
    /// let shape = KernelError::ShapeMismatch {
    ///     table_loads: 3, table_lags: 5, table_modes: 0,
    ///     state_loads: 3, ring_len: 8, mode_capacity: 0,
    /// };
    /// assert_eq!(e, Some(ContactError::Kernel(shape)));
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn new(
        convolution: C,
        mut state: C::State<'s>,
        wheels: [Wheel; N],
        roughness_m: [f32; N],
        motion: C::Motion,
    ) -> Result<Self, ContactError> {
        for (k, w) in wheels.iter().enumerate() {
            w.validate(k)?;
        }
        check_roughness(&roughness_m)?;
        let static_load = wheels.map(|w| w.static_load_n);
        convolution.prefill(&mut state, &static_load, motion)?;
        let (terms, report) = rail_terms(&convolution, &mut state, motion)?;
        let dt_s = convolution.dt_s() as f32;
        let dynamics = WheelDynamics::at_rest(wheels, dt_s, terms, roughness_m);
        // t_0 is the equilibrium instant with P = Q: record it, so that the
        // first step computes t_1.
        convolution.advance(&mut state, &static_load, motion)?;
        Ok(Self {
            convolution,
            state,
            dynamics,
            report,
        })
    }

    /// The convolution's configuration (the table, or the table set).
    pub fn convolution(&self) -> &C {
        &self.convolution
    }

    /// What the convolution reported of the last step (on a table set the
    /// table it used); that of the static start before the first.
    pub fn report(&self) -> C::Report {
        self.report
    }

    /// The convolution state (rail history, phase, step count).
    pub fn state(&self) -> &C::State<'s> {
        &self.state
    }

    /// Number of steps pushed to the kernel state: t_0 (the equilibrium
    /// instant set up by [`new`](Self::new)) counts as one.
    pub fn steps(&self) -> u64 {
        C::steps(&self.state)
    }

    /// The wheels.
    pub fn wheels(&self) -> &[Wheel; N] {
        &self.dynamics.wheels
    }

    /// Contact forces of the last step (N); the static loads before the first.
    pub fn forces_n(&self) -> [f32; N] {
        self.dynamics.force.into()
    }

    /// Wheel displacements z_k (m, downward).
    pub fn wheel_displacement_m(&self) -> [f32; N] {
        self.dynamics.z.into()
    }

    /// Rail displacements under the wheels w_k of the last step (m, downward);
    /// the static deflection before the first.
    pub fn rail_displacement_m(&self) -> [f32; N] {
        self.dynamics.rail.into()
    }

    /// Wheel accelerations z_k'' of the last step (m/s², downward); 0 before the first.
    pub fn wheel_acceleration_m_per_s2(&self) -> [f32; N] {
        self.dynamics.a.into()
    }

    /// Wheel velocities z_k' (m/s, downward).
    pub fn wheel_velocity_m_per_s(&self) -> [f32; N] {
        self.dynamics.v.into()
    }

    /// Advances one time step, to t_n = n·dt with n = `state().steps()`
    /// before the call (n = 1 for the first step after [`new`](Self::new),
    /// which set up t_0), given the roughness `roughness_m` under each wheel
    /// at t_n (m, positive = dip). Cost: one kernel history and at most
    /// [`MAX_NEWTON_ITERATIONS`] N×N solves, whatever the data.
    ///
    /// Errors, each leaving the state unchanged:
    /// [`ContactError::NonFiniteRoughness`], [`ContactError::NonFiniteForce`].
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// use railgreen_core::ContactError;
    /// # let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
    /// let s = c.step([1e-5, 0.0, 0.0], ())?; // roughness at t_1 (m, a 10 µm dip under wheel 0)
    /// assert!(s.converged && s.force_n[0] < 75e3);
    /// let e = c.step([0.0, f32::NAN, 0.0], ()).err();
    /// assert_eq!(e, Some(ContactError::NonFiniteRoughness { wheel: 1 }));
    /// assert_eq!(c.steps(), 2); // t_0 and t_1: the refused step left no trace
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn step(
        &mut self,
        roughness_m: [f32; N],
        motion: C::Motion,
    ) -> Result<ContactStep<N>, ContactError> {
        check_roughness(&roughness_m)?;
        let (terms, report) = rail_terms(&self.convolution, &mut self.state, motion)?;
        let (step, next) = self.dynamics.solve(terms, roughness_m)?;
        self.convolution
            .advance(&mut self.state, &step.force_n, motion)?;
        self.dynamics = next;
        self.report = report;
        Ok(step)
    }
}

fn check_roughness<const N: usize>(roughness_m: &[f32; N]) -> Result<(), ContactError> {
    match roughness_m.iter().position(|r| !r.is_finite()) {
        Some(wheel) => Err(ContactError::NonFiniteRoughness { wheel }),
        None => Ok(()),
    }
}
