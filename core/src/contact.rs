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
//! # #[repr(C, align(4))]
//! # struct Aligned<B: ?Sized>(B);
//! # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
//! #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
//! use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
//! // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
//! let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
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

/// Maximum number of Newton iterations per step (fixed bound on the cost).
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
/// use railgreen_core::contact::MAX_NEWTON_ITERATIONS;
/// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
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

    fn validate(&self, wheel: usize) -> Result<(), ContactError> {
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

/// Result of one coupled step.
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
/// use railgreen_core::contact::MAX_NEWTON_ITERATIONS;
/// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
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
/// #[repr(C, align(4))]
/// struct Aligned<B: ?Sized>(B);
/// static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
///     env!("CARGO_MANIFEST_DIR"),
///     "/tests/data/tiny_i16.rgt" // N = 3, H = 5, no tail
/// )));
/// let table = Table::from_bytes(&TABLE.0)?;
/// let kernel = Kernel::new(&table);
/// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
/// let mut storage = State::<3, 10, 0>::new(&kernel)?;
/// let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
/// let s = c.step([1e-5, 0.0, 0.0], ())?; // a 10 µm dip under wheel 0
/// assert!(s.converged && s.force_n[0] < 75e3);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
///
/// On a table set along a speed profile:
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
/// use railgreen_core::{Coupling, Kernel, SpeedKernel, SpeedState, TableSet, Wheel};
/// // tests/data/speeds_f32.rgs: N = 1, H = 2, M = 1 at 10 and 20 m/s, dt = 0.1 ms
/// let set = TableSet::from_bytes(&SET.0)?;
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

/// The wheels on their Hertz springs (Newmark average acceleration): the
/// configuration (wheels, dt) with the wheels' state (displacement,
/// velocity, acceleration, last forces and rail displacements).
#[derive(Clone, Copy, Debug)]
struct WheelDynamics<const N: usize> {
    wheels: [Wheel; N],
    dt_s: f32,
    /// Newmark wheel compliance per step β = dt²/(4m) (m/N).
    beta: SVector<f32, N>,
    hertz: SVector<f32, N>,
    static_load: SVector<f32, N>,
    z: SVector<f32, N>,
    v: SVector<f32, N>,
    a: SVector<f32, N>,
    force: SVector<f32, N>,
    rail: SVector<f32, N>,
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
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::kernel::{Cursor, StateView};
    /// use railgreen_core::{ContactError, Coupling, Kernel, KernelError, State, Table, Wheel};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// let c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// assert_eq!(c.forces_n(), [75e3; 3]); // in static equilibrium
    /// assert_eq!(c.wheel_velocity_m_per_s(), [0.0; 3]); // at rest
    /// // caller storage with rings of 8 < 2·H samples does not fit the table
    /// let (mut ring, mut modes, mut cursor) = ([0.0f32; 3 * 8], [0.0f32; 0], Cursor::default());
    /// let short = StateView::new(&mut ring, &mut modes, &mut cursor, 3, 8, 0).ok_or("sizes")?;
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
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
    /// assert_eq!(c.convolution().n_loads(), 3);
    /// assert_eq!(c.convolution().dt_s(), 1e-4);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn convolution(&self) -> &C {
        &self.convolution
    }

    /// What the convolution reported of the last step (on a table set the
    /// table it used); that of the static start before the first.
    ///
    /// See [`Coupling`] for an example.
    pub fn report(&self) -> C::Report {
        self.report
    }

    /// The convolution state (rail history, phase, step count).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
    /// c.step([0.0; 3], ())?;
    /// assert_eq!(c.state().cursor().steps(), c.steps());
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn state(&self) -> &C::State<'s> {
        &self.state
    }

    /// Number of steps pushed to the kernel state: t_0 (the equilibrium
    /// instant set up by [`new`](Self::new)) counts as one.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
    /// assert_eq!(c.steps(), 1); // t_0
    /// c.step([0.0; 3], ())?; // t_1
    /// assert_eq!(c.steps(), 2);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn steps(&self) -> u64 {
        C::steps(&self.state)
    }

    /// The wheels.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
    /// assert_eq!(c.wheels()[2].static_load_n, 75e3);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn wheels(&self) -> &[Wheel; N] {
        &self.dynamics.wheels
    }

    /// Contact forces of the last step (N); the static loads before the first.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
    /// assert_eq!(c.forces_n(), [75e3; 3]);
    /// let s = c.step([1e-5, 0.0, 0.0], ())?;
    /// assert_eq!(c.forces_n(), s.force_n);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn forces_n(&self) -> [f32; N] {
        self.dynamics.force.into()
    }

    /// Wheel displacements z_k (m, downward).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
    /// // at rest at w0 + r0 + δ0: above the rail by the static compression
    /// let (z, w) = (c.wheel_displacement_m(), c.rail_displacement_m());
    /// assert!((z[0] - w[0] - wheel.static_compression_m()).abs() < 1e-9);
    /// let s = c.step([0.0; 3], ())?;
    /// assert_eq!(c.wheel_displacement_m(), s.wheel_m);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn wheel_displacement_m(&self) -> [f32; N] {
        self.dynamics.z.into()
    }

    /// Rail displacements under the wheels w_k of the last step (m, downward);
    /// the static deflection before the first.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// let mut storage = State::<1, 4, 1>::new(&kernel)?;
    /// let mut c = Coupling::new(kernel, storage.view(), [wheel], [0.0], ())?;
    /// // the static deflection Q·Σ_l W(φ_0, l) = 75 kN · (4e-9 + 2e-9 + 1e-9/(1 − 0.5)) m/N
    /// assert!((c.rail_displacement_m()[0] - 6e-4).abs() < 1e-8);
    /// let s = c.step([0.0], ())?;
    /// assert_eq!(c.rail_displacement_m(), s.rail_m);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn rail_displacement_m(&self) -> [f32; N] {
        self.dynamics.rail.into()
    }

    /// Wheel accelerations z_k'' of the last step (m/s², downward); 0 before the first.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
    /// assert_eq!(c.wheel_acceleration_m_per_s2(), [0.0; 3]);
    /// let s = c.step([1e-5, 0.0, 0.0], ())?; // a dip: wheel 0 is unloaded and falls
    /// assert_eq!(c.wheel_acceleration_m_per_s2(), s.wheel_acceleration_m_per_s2);
    /// assert!(s.wheel_acceleration_m_per_s2[0] > 0.0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn wheel_acceleration_m_per_s2(&self) -> [f32; N] {
        self.dynamics.a.into()
    }

    /// Wheel velocities z_k' (m/s, downward).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let mut c = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0; 3], ())?;
    /// // `c`: three wheels (600 kg, 75 kN) in static equilibrium on tests/data/tiny_i16.rgt
    /// assert_eq!(c.wheel_velocity_m_per_s(), [0.0; 3]); // at rest
    /// c.step([1e-5, 0.0, 0.0], ())?; // a dip: wheel 0 is unloaded and falls
    /// assert!(c.wheel_velocity_m_per_s()[0] > 0.0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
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
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// # use railgreen_core::{Coupling, Kernel, State, Table, Wheel};
    /// use railgreen_core::ContactError;
    /// # let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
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

impl<const N: usize> WheelDynamics<N> {
    /// Wheels at rest in static equilibrium on a rail prefilled with their
    /// static loads, whose rail terms are `(history, A)`: each wheel at
    /// `w0_k + r0_k + δ0_k` with `w0 = history + A·Q`.
    fn at_rest(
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
    fn solve(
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

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]
mod tests {
    use super::*;
    use crate::kernel::{Kernel, State};
    use crate::table::Table;
    use crate::test_table::{AlignedBuf, Spec, encode};
    use core::f64::consts::TAU;
    use num_complex::Complex64;
    use std::vec::Vec;

    const DT: f64 = 1e-4;
    const L: usize = 1024;

    /// Displacement impulse response of a single-mode rail (m/(N·s)):
    /// mass 200 kg, stiffness 100 MN/m, damping ratio 0.3.
    fn sdof(t: f64) -> f64 {
        let (m, k, zeta) = (200.0f64, 1e8f64, 0.3f64);
        let wn = (k / m).sqrt();
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        if t < 0.0 {
            0.0
        } else {
            (-zeta * wn * t).exp() * (wd * t).sin() / (m * wd)
        }
    }

    /// Hat-pulse weights W_l = ∫ h(l·dt − s) Λ(s/dt) ds (Simpson, 64 panels
    /// per half hat; exact enough, and the tests use the table's own
    /// receptance anyway).
    fn hat_weights() -> Vec<f64> {
        let simpson = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| {
            let n = 64;
            let h = (b - a) / n as f64;
            (0..=n)
                .map(|j| {
                    let c = if j == 0 || j == n {
                        1.0
                    } else if j % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    c * f(a + j as f64 * h)
                })
                .sum::<f64>()
                * h
                / 3.0
        };
        (0..L)
            .map(|l| {
                let t = l as f64 * DT;
                let rising = simpson(&|s| sdof(t - s) * (1.0 + s / DT), -DT, 0.0);
                let falling = if l == 0 {
                    0.0
                } else {
                    simpson(&|s| sdof(t - s) * (1.0 - s / DT), 0.0, DT)
                };
                rising + falling
            })
            .collect()
    }

    /// Phase-independent table: W_kk = SDOF, W_ki = `cross`·SDOF (k ≠ i).
    fn table_bytes(n: usize, cross: f64) -> AlignedBuf {
        let h = hat_weights();
        let spec = Spec {
            n,
            p: 2,
            l: L,
            dt_s: DT,
            ..Spec::default()
        };
        let mut w = Vec::new();
        for _p in 0..2 {
            for k in 0..n {
                for i in 0..n {
                    let c = if k == i { 1.0 } else { cross };
                    w.extend(h.iter().map(|x| c * x));
                }
            }
        }
        AlignedBuf::new(&encode(&spec, &w))
    }

    fn wheel(q: f32) -> Wheel {
        Wheel {
            unsprung_mass_kg: 600.0,
            static_load_n: q,
            hertz_n_per_m1_5: 9.0e10,
        }
    }

    #[test]
    fn zero_roughness_keeps_the_static_load() {
        let bytes = table_bytes(2, 0.3);
        let t = Table::from_bytes(bytes.as_slice()).unwrap();
        let q = [75e3f32, 80e3];
        let k = Kernel::new(&t);
        let mut storage = State::<2, { 2 * L }, 0>::new(&k).unwrap();
        let mut c =
            Coupling::new(k, storage.view(), [wheel(q[0]), wheel(q[1])], [0.0; 2], ()).unwrap();
        let mut max_rel = 0.0f64;
        let mut max_by_block = [0.0f64; 10];
        let mut mean = 0.0f64;
        for n in 0..20_000 {
            let s = c.step([0.0; 2], ()).unwrap();
            assert!(s.converged);
            for (p, q) in s.force_n.iter().zip(q) {
                max_rel = max_rel.max(f64::from((p - q).abs() / q));
                max_by_block[n / 2000] = max_by_block[n / 2000].max(f64::from((p - q).abs() / q));
            }
            mean += f64::from(s.force_n[0] - q[0]) / 20_000.0;
        }
        std::println!(
            "max |P − Q|/Q per 2000-step block: {:?}; mean P − Q (wheel 0) = {mean:.3} N",
            max_by_block.map(|x| (x * 1e7).round() / 1e7)
        );
        // no drift: the last blocks are no worse than the first ones
        assert!(
            max_by_block[5..].iter().fold(0.0f64, |m, x| m.max(*x))
                < 2.0 * max_by_block[..5].iter().fold(0.0f64, |m, x| m.max(*x))
        );
        std::println!("zero roughness, 20000 steps: max |P − Q|/Q = {max_rel:.2e}");
        // f32 round-off noise floor: the history sum of L = 1024 positive
        // terms w ≈ 1 mm is resolved to ≈ u·√L·|w| ≈ 2e-9 m (random-walk of
        // the lane roundings), which the contact stiffness k_H ≈ 1.3e9 N/m
        // turns into ≈ 2.5 N ≈ 3e-5·Q; z and s add ≈ ε·|z|·k_H ≈ 0.15 N.
        assert!(max_rel < 5e-5, "{max_rel:e}");
    }

    #[test]
    fn small_harmonic_roughness_follows_linear_theory() {
        let bytes = table_bytes(1, 0.0);
        let t = Table::from_bytes(bytes.as_slice()).unwrap();
        let w = wheel(75e3);
        let r_hat = 2e-6;
        for f in [40.0f64, 200.0, 700.0] {
            let omega = TAU * f;
            let k = Kernel::new(&t);
            let mut storage = State::<1, { 2 * L }, 0>::new(&k).unwrap();
            let mut c = Coupling::new(k, storage.view(), [w], [r_hat as f32], ()).unwrap();
            let roughness = |n: usize| (r_hat * (omega * n as f64 * DT).cos()) as f32;
            // settle 0.5 s, then project onto cos/sin over whole periods
            let settle = 5000;
            let periods = (0.5 * f).round();
            let samples = (periods / f / DT).round() as usize;
            let (mut re, mut im) = (0.0, 0.0);
            for n in 1..=settle + samples {
                let s = c.step([roughness(n)], ()).unwrap();
                assert!(s.converged);
                if n > settle {
                    let x = f64::from(s.force_n[0]) - 75e3;
                    let th = omega * n as f64 * DT;
                    re += x * th.cos();
                    im -= x * th.sin();
                }
            }
            let measured = Complex64::new(re, im) * (2.0 / samples as f64);
            // Linear theory of the discrete system: P̃ = −r̃ / (α_w + α_c + α_r).
            let wdt = omega * DT;
            let alpha_w = Complex64::from(
                -DT * DT / (4.0 * f64::from(w.unsprung_mass_kg) * (wdt / 2.0).tan().powi(2)),
            );
            let alpha_w_continuous = -1.0 / (f64::from(w.unsprung_mass_kg) * omega * omega);
            let k_h = 1.5 * 9.0e10f64.powf(2.0 / 3.0) * 75e3f64.cbrt();
            let alpha_c = Complex64::from(1.0 / k_h);
            let alpha_r: Complex64 = (0..L)
                .map(|l| {
                    f64::from(t.row(0, 0, 0).unwrap().weight(l).unwrap())
                        * Complex64::from_polar(1.0, -wdt * l as f64)
                })
                .sum();
            let theory = -r_hat / (alpha_w + alpha_c + alpha_r);
            let rel = (measured - theory).norm() / theory.norm();
            std::println!(
                "f = {f} Hz: |P̃| measured {:.2} N, theory {:.2} N, complex rel. error {rel:.2e} \
                 (α_w discrete {:.4e}, continuous {alpha_w_continuous:.4e} m/N)",
                measured.norm(),
                theory.norm(),
                alpha_w.re
            );
            assert!(rel < 0.01, "f = {f}: rel error {rel}");
            assert!(
                measured.norm() > 10.0 * 75e3 * 1e-6,
                "amplitude must be well above round-off"
            );
        }
    }

    #[test]
    fn large_roughness_loses_and_regains_contact_without_nan() {
        let bytes = table_bytes(2, 0.3);
        let t = Table::from_bytes(bytes.as_slice()).unwrap();
        let k = Kernel::new(&t);
        let mut storage = State::<2, { 2 * L }, 0>::new(&k).unwrap();
        let mut c =
            Coupling::new(k, storage.view(), [wheel(75e3), wheel(75e3)], [0.0; 2], ()).unwrap();
        let (mut lost, mut landed, mut in_flight, mut max_p, mut unconverged) =
            (0usize, 0usize, false, 0.0f32, 0usize);
        for n in 0..20_000 {
            // 1 mm at 100 Hz under wheel 0, 0.5 mm at 73 Hz under wheel 1
            let tt = n as f64 * DT;
            let r = [
                (1e-3 * (TAU * 100.0 * tt).sin()) as f32,
                (0.5e-3 * (TAU * 73.0 * tt).sin()) as f32,
            ];
            let s = c.step(r, ()).unwrap();
            unconverged += usize::from(!s.converged);
            for (k, p) in s.force_n.iter().enumerate() {
                assert!(p.is_finite() && *p >= 0.0, "step {n}");
                assert!(s.wheel_m[k].is_finite() && s.rail_m[k].is_finite());
                max_p = max_p.max(*p);
            }
            let flying = s.force_n[0] == 0.0;
            if flying {
                assert!(
                    s.compression_m[0] <= 1e-9,
                    "no force only without compression"
                );
            }
            lost += usize::from(flying && !in_flight);
            landed += usize::from(!flying && in_flight);
            in_flight = flying;
        }
        std::println!(
            "large roughness: {lost} losses of contact, {landed} landings, max P = {max_p:.0} N, {unconverged} unconverged steps"
        );
        assert!(lost >= 10 && landed >= 10);
        assert!(max_p < 20.0 * 75e3);
        assert_eq!(unconverged, 0);
    }

    #[test]
    fn bad_inputs_are_rejected_and_keep_the_state() {
        let bytes = table_bytes(1, 0.0);
        let t = Table::from_bytes(bytes.as_slice()).unwrap();
        let k = Kernel::new(&t);
        let mut storage = State::<1, { 2 * L }, 0>::new(&k).unwrap();
        for (bad, field) in [
            (
                Wheel {
                    unsprung_mass_kg: 0.0,
                    ..wheel(1e4)
                },
                "unsprung_mass_kg",
            ),
            (
                Wheel {
                    static_load_n: f32::NAN,
                    ..wheel(1e4)
                },
                "static_load_n",
            ),
            (
                Wheel {
                    hertz_n_per_m1_5: -1.0,
                    ..wheel(1e4)
                },
                "hertz_n_per_m1_5",
            ),
        ] {
            assert!(
                matches!(Coupling::new(k, storage.view(), [bad], [0.0], ()), Err(ContactError::OutOfRange { wheel: 0, field: f, .. }) if f == field)
            );
        }
        assert_eq!(
            Coupling::new(k, storage.view(), [wheel(1e4)], [f32::NAN], ()).unwrap_err(),
            ContactError::NonFiniteRoughness { wheel: 0 }
        );
        let mut c = Coupling::new(k, storage.view(), [wheel(1e4)], [0.0], ()).unwrap();
        c.step([1e-6], ()).unwrap();
        let before = (
            c.forces_n(),
            c.wheel_displacement_m(),
            c.wheel_velocity_m_per_s(),
            c.steps(),
        );
        assert_eq!(
            c.step([f32::INFINITY], ()),
            Err(ContactError::NonFiniteRoughness { wheel: 0 })
        );
        assert_eq!(
            before,
            (
                c.forces_n(),
                c.wheel_displacement_m(),
                c.wheel_velocity_m_per_s(),
                c.steps()
            )
        );
        // the static state: at rest on δ0 above the static deflection
        let w = wheel(1e4);
        let d0 = f64::from(w.static_compression_m());
        assert!((9.0e10 * d0.powf(1.5) - 1e4).abs() < 1e4 * 1e-5);
        assert!((f64::from(w.contact_stiffness_n_per_m()) - 1.5 * 9.0e10 * d0.sqrt()).abs() < 1e3);
    }
}
