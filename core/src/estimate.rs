//! Onboard estimation of the contact force, the rail displacement and the roughness under each wheel from axle-box accelerations.
//!
//! Per step and wheel k the inputs are the measured vertical wheel (axle-box)
//! acceleration `a_k` (m/s², downward) and, optionally, the measured primary
//! suspension force `F_k` (N, downward on the wheel; else the static load
//! Q_k). Positive is downward throughout, as in [`contact`](crate::contact).
//!
//! ```text
//! P̂_k   = max(0, F_k − m_k·(a_k − b̄_k))  contact force: the wheel's equation m z'' = F − P
//! ŵ     = history + A·P̂                  rail under the wheels: the table kernel
//! δ̂_k   = (P̂_k / C_k)^{2/3}              Hertz compression
//! r̂_k   = G·(a_k − b_k) − H·(ŵ_k + δ̂_k)  roughness, r = z − w − δ, high-passed
//! b_k'  = ω_c³ · r̂_k                      the bias loop: the integral of the roughness's DC
//! b̄_k   = L_k·L_k·b_k                     the force's bias: b_k smoothed twice
//! ```
//!
//! G = 1/(s² + 2ω_c s + 2ω_c²) is a drift-free double integration (the
//! wheel displacement above ω_c) and H = s²·G the matching high-pass, so that
//! `G·z'' = H·z` and the static and slow parts of z, w and δ cancel instead of
//! drifting. A constant accelerometer bias b would leave `b/(2ω_c²)` in r̂;
//! the roughness has no DC, so the bias is the integral of r̂'s DC. Closed,
//! the loop makes the roughness the third-order Butterworth high-pass
//! `s³/(s³ + 2ω_c s² + 2ω_c² s + ω_c³)` of z − ŵ − δ̂ and rejects a constant
//! (or slowly drifting) bias; b_k is then the third-order Butterworth
//! low-pass at ω_c of `a_k − (ŵ_k + δ̂_k)''`, the wheel's acceleration
//! relative to the rail (the roughness's second derivative, which has no
//! DC), with no `Δv/t` term from the wheel's own motion.
//!
//! What is left of the roughness's acceleration in b_k near ω_c would be a
//! force error, and a fast bias in the force would move the rail and close a
//! second loop through the kernel (unstable once ω_c passes the wheel's
//! resonance on the track). So the force takes `b̄_k`: b_k through the
//! first-order low-pass `L_k = 1/(1 + s τ_k)` twice, with
//! `τ_k = max(4/ω_c, 2/ω_t)` and `ω_t = √(Q_k / (m_k (w_k + 2δ_k/3)))` the
//! wheel on the static stiffness of the table's rail (w_k, its static
//! deflection) in series with the contact's. The filters are one damped
//! oscillator and one integrator per wheel by the trapezoidal rule — the
//! coupling's and the FE's wheels' rule, so for their outputs `G·a = H·z`
//! holds exactly — and the two smoothing stages by Euler steps.
//!
//! **Start-up and validity.** The bias loop and the force's bias start at 0,
//! the filters at rest. What the estimator does not know at the start — the
//! bias, and the high-pass's state of a wheel already moving — leaves
//! transients: the bias error, so the force error `m·(b − b̄)`, at most the
//! initial one; the roughness error it causes (at most 0.40·b/ω_c²); and the
//! response to an unknown initial roughness state. All stay below 1 % of
//! their initial size (or peak) after `7.5·τ + 4/ω_c` (τ the largest τ_k;
//! 34/ω_c = 5.4/f_c where τ = 4/ω_c, so 5.4 high-pass wavelengths of travel)
//! ([`Estimator::settling_time_s`]); from that step on,
//! [`EstimateStep::settled`] is true ([`Estimator::settling_steps`]). The
//! roughness alone settles in 12/ω_c.

//! **Assumptions and band.** The wheel is a rigid unsprung mass in point
//! contact (no contact filter, no wheel modes: below ~1 kHz for a solid
//! wheel's first bending modes), the suspension force is measured or
//! constant (then its dynamic part is an error: the primary suspension
//! passes little above ~20 Hz), and the track is the table's. The roughness
//! is estimated for wavelengths shorter than about a third of the high-pass
//! wavelength `V/f_c` (within 0.01 dB of the high-pass)
//! and longer than 4·V·dt; measurement noise sets the practical
//! short-wavelength end (`tests/tests/estimator.rs` measures it). The force
//! takes the wheel's acceleration relative to the rail below about f_c (the
//! acceleration from roughness longer than the high-pass wavelength) for
//! bias. The sign of `r̂` is that of the coupling: positive is a dip. Out of
//! contact (`P̂ = 0`) the roughness is not observable and `in_contact` is
//! false.
//!
//! Fixed cost per step: one kernel step (N loads) plus O(N) work, with the
//! cube roots done in a fixed number of f32 operations; no allocation, no
//! panic, no f64 (software on the M4F/M7).
//!
//! ```
//! # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
//! use railgreen_core::{Estimator, EstimatorConfig, Kernel, State, Table, Wheel};
//! // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
//! let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
//! let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
//! let mut storage = State::<3, 10, 0>::new(&kernel)?;
//! let config = EstimatorConfig { highpass_hz: 20.0 };
//! let mut e = Estimator::new(kernel, storage.view(), [wheel; 3], config, ())?;
//! // a wheel at rest, no suspension force measured: P̂ = Q
//! let s = e.step([0.0; 3], None, ())?;
//! assert_eq!(s.contact_force_n, [75e3; 3]);
//! assert_eq!(s.in_contact, [true; 3]);
//! // with the measured suspension force F: P̂ = F − m·ã
//! let s = e.step([0.0; 3], Some([80e3, 75e3, 70e3]), ())?;
//! assert_eq!(s.contact_force_n, [80e3, 75e3, 70e3]);
//! // valid after 34/ω_c = 0.27 s (τ = 4/ω_c): 2706 steps of 0.1 ms
//! assert_eq!((e.settling_steps(), s.settled), (2706, false));
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

use crate::contact::Wheel;
use crate::convolution::Convolution;
use crate::error::EstimateError;

/// Settings of an [`Estimator`].
///
/// ```
/// use railgreen_core::EstimatorConfig;
/// // a 1 m high-pass wavelength at 20 m/s: f_c = 20 Hz
/// let config = EstimatorConfig { highpass_hz: 20.0 };
/// assert_eq!(config, EstimatorConfig::for_speed(20.0, 1.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// High-pass (drift-free integration) corner f_c (Hz), finite and > 0,
    /// below a fifth of the Nyquist frequency. It also sets the bias loop,
    /// so the start-up time ([`Estimator::settling_time_s`]).
    pub highpass_hz: f32,
}

/// The bias loop's part of the start-up time, in radians of the corner: after the force's
/// bias has fallen by `ln 100` time constants, `LOOP_SETTLING_RAD / ω_c` more (module docs;
/// the unit tests measure it).
const LOOP_SETTLING_RAD: f32 = 4.0;

/// The force's bias filter's part of the start-up time, in its time constants.
const FORCE_SETTLING_TAUS: f32 = 7.5;

impl EstimatorConfig {
    /// The corner for a high-pass wavelength `wavelength_m` at `speed_m_per_s`
    /// (f_c = V/λ): the documented default is λ = 1 m (the roughness is then
    /// estimated below about 33 cm).
    ///
    /// ```
    /// let c = railgreen_core::estimate::EstimatorConfig::for_speed(20.0, 1.0);
    /// assert_eq!(c.highpass_hz, 20.0);
    /// ```
    pub fn for_speed(speed_m_per_s: f32, wavelength_m: f32) -> Self {
        Self {
            highpass_hz: speed_m_per_s / wavelength_m,
        }
    }
}

/// A damped oscillator `g'' + c g' + k g = u` integrated by the trapezoidal rule.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Oscillator {
    g: f32,
    v: f32,
    acc: f32,
}

/// The filters' constants: `c = 2ω_c`, `k = 2ω_c²`, step h, `inv = 1/(1 + ch/2 + kh²/4)`,
/// and the bias loop's `β = inv·h²/4` (how the wheel filter's g moves with its input in a
/// step), `γρ` with `γ = ω_c³·h/2` (the trapezoidal integral) and `ρ = 1/(1 + γβ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct OscillatorConstants {
    c: f32,
    k: f32,
    h: f32,
    inv: f32,
    beta: f32,
    gamma_rho: f32,
}

impl OscillatorConstants {
    /// The constants of the corner `highpass_hz` on the step `h`.
    fn new(highpass_hz: f32, h: f32) -> Self {
        let omega = core::f32::consts::TAU * highpass_hz;
        let (c, k) = (2.0 * omega, 2.0 * omega * omega);
        let inv = 1.0 / (1.0 + 0.5 * c * h + 0.25 * k * h * h);
        let beta = 0.25 * h * h * inv;
        let gamma = 0.5 * omega * omega * omega * h;
        Self {
            c,
            k,
            h,
            inv,
            beta,
            gamma_rho: gamma / (1.0 + gamma * beta),
        }
    }
}

impl Oscillator {
    /// At rest under a constant input `u`: `g = u/k`.
    fn at_rest(u: f32, o: &OscillatorConstants) -> Self {
        Self {
            g: u / o.k,
            v: 0.0,
            acc: 0.0,
        }
    }

    /// One step with input `u`: returns `(g, g'')`.
    #[inline]
    fn step(&mut self, u: f32, o: &OscillatorConstants) -> (f32, f32) {
        let (h, c, k) = (o.h, o.c, o.k);
        let v_pred = self.v + 0.5 * h * self.acc;
        let g_pred = self.g + h * self.v + 0.25 * h * h * self.acc;
        let acc = (u - c * v_pred - k * g_pred) * o.inv;
        self.v = v_pred + 0.5 * h * acc;
        self.g = g_pred + 0.25 * h * h * acc;
        self.acc = acc;
        (self.g, acc)
    }
}

/// A wheel's filter: the oscillator `g'' + c g' + k g = a − b` on the
/// measured acceleration a and the bias integrator `b' = ω_c³·(g − x)`, x the
/// rail filter's output (so `g − x` is the roughness), one trapezoidal step
/// for both.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct WheelFilter {
    osc: Oscillator,
    bias: f32,
    roughness: f32,
}

impl WheelFilter {
    /// One step with the measured acceleration `a` and the rail filter's
    /// output `x` of the same step: returns the roughness `g − x`.
    #[inline]
    fn step(&mut self, a: f32, x: f32, o: &OscillatorConstants) -> f32 {
        let (h, c, k) = (o.h, o.c, o.k);
        let s = &mut self.osc;
        let v_pred = s.v + 0.5 * h * s.acc;
        let g_pred = s.g + h * s.v + 0.25 * h * h * s.acc;
        // g'' without input; the step's g is then `g_pred + h²/4·g''` with `g'' = free + inv·(a − b)`
        let free = -(c * v_pred + k * g_pred) * o.inv;
        let g_free = g_pred + 0.25 * h * h * free;
        // the trapezoidal `b_(n+1) = b_n + γ(r_n + r_(n+1))` with r_(n+1) = g_free + β(a − b_(n+1)) − x,
        // solved for b_(n+1)
        let bias =
            self.bias + o.gamma_rho * (self.roughness + g_free + o.beta * (a - self.bias) - x);
        let acc = free + (a - bias) * o.inv;
        s.v = v_pred + 0.5 * h * acc;
        s.g = g_pred + 0.25 * h * h * acc;
        s.acc = acc;
        self.bias = bias;
        self.roughness = s.g - x;
        self.roughness
    }
}

/// `∛u` for `u ≥ 0` in f32 with a fixed cost: an exponent-thirding first
/// guess (within 4 %) and three Newton steps `x ← (2x + u/x²)/3` (quadratic:
/// 4e-2 → 2e-3 → 4e-6 → round-off). `libm::cbrtf` works in f64, which is
/// software on the Cortex-M4F/M7 single-precision FPU and data-dependent.
#[inline]
fn cube_root(u: f32) -> f32 {
    // below the normal range (and NaN) the exponent trick fails; δ < 1e-12 m there anyway
    if u >= f32::MIN_POSITIVE {
        let mut x = f32::from_bits(u.to_bits() / 3 + 709_921_077);
        for _ in 0..3 {
            x = (2.0 * x + u / (x * x)) * (1.0 / 3.0);
        }
        x
    } else {
        0.0
    }
}

/// The start-up steps on the step `dt_s` with the force's slowest bias
/// time constant `tau_s`: `ln(100)·τ_F + 4/ω_c` (module docs), the `4/ω_c`
/// counted on the trapezoidal rule's slowest poles `ω_c(−1 ± i√3)/2`, which
/// decay per step by `|z|² = (1 − u + u²)/(1 + u + u²)`, `u = ω_c·dt/2`
/// (→ `e^{−ω_c dt}` as dt → 0), a little slower than `e^{−ω_c t/2}`.
fn settling_steps(highpass_hz: f32, tau_s: f32, dt_s: f32) -> u32 {
    let u = core::f32::consts::PI * highpass_hz * dt_s;
    let decay = libm::log1pf(2.0 * u / (1.0 - u + u * u));
    // `as` saturates (and is 0 for NaN); the configuration checks keep u in (0, π/10)
    libm::ceilf(FORCE_SETTLING_TAUS * tau_s / dt_s + LOOP_SETTLING_RAD / decay) as u32
}

/// What an estimator step gives for each wheel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimateStep<const N: usize> {
    /// Estimated contact force P̂_k (N, ≥ 0).
    pub contact_force_n: [f32; N],
    /// Rail displacement under the wheel from the kernel, ŵ_k (m, downward).
    pub rail_m: [f32; N],
    /// Effective (wheel + rail) roughness r̂_k, high-passed (m, positive = dip).
    pub roughness_m: [f32; N],
    /// Whether P̂_k > 0 (the roughness is observable).
    pub in_contact: [bool; N],
    /// Whether the start-up is over: this is step [`Estimator::settling_steps`]
    /// or later, and the start-up transients are below 1 % of their initial size.
    pub settled: bool,
}

/// The onboard estimator of N wheels on a [`Convolution`] (module docs): a
/// table's kernel, or a table set's along a speed profile, and the wheels
/// (configuration) with the filter states, running on a convolution state
/// the caller owns and lends as a size-erased view.
///
/// ```
/// use railgreen_core::estimate::{Estimator, EstimatorConfig};
/// use railgreen_core::{Kernel, State, Table, Wheel};
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// let table = Table::from_bytes(table_bytes)?;
/// let kernel = Kernel::new(&table);
/// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
/// let mut storage = State::<3, 10, 0>::new(&kernel)?;
/// // f_c = 2 Hz: well below the 33 Hz at which this table's rail moves under
/// // the wheels (a wheel held still sees that as roughness)
/// let config = EstimatorConfig { highpass_hz: 2.0 };
/// let mut e = Estimator::new(kernel, storage.view(), [wheel; 3], config, ())?;
/// // an accelerometer offset of 0.5 m/s² on wheel 0, the wheels at rest: the bias loop
/// // starts at 0 and has it within 1 % once settled (34/ω_c: 27057 steps of 0.1 ms)
/// let mut s = e.step([0.5, 0.0, 0.0], None, ())?;
/// assert_eq!(s.contact_force_n[0], 75e3 - 600.0 * 0.5);
/// while !s.settled {
///     s = e.step([0.5, 0.0, 0.0], None, ())?;
/// }
/// assert_eq!(e.steps(), 27057);
/// assert!((e.bias_m_per_s2()[0] - 0.5).abs() < 5e-3);
/// assert!((s.contact_force_n[0] - 75e3).abs() < 3.0); // a constant offset is no force
/// // wheel 0 accelerating downward at 200 m/s²: m·a > Q, so it has left the rail
/// let s = e.step([200.5, 0.0, 0.0], None, ())?;
/// assert_eq!((s.contact_force_n[0], s.in_contact[0]), (0.0, false));
/// assert_eq!(s.in_contact[1..], [true, true]);
/// assert!(s.rail_m.iter().chain(&s.roughness_m).all(|x| x.is_finite()));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Estimator<'s, C: Convolution, const N: usize> {
    convolution: C,
    state: C::State<'s>,
    wheels: [Wheel; N],
    osc: OscillatorConstants,
    wheel_filter: [WheelFilter; N],
    rail_filter: [Oscillator; N],
    force_bias_m_per_s2: [[f32; 2]; N],
    force_weight: [f32; N],
    steps: u32,
    settling_steps: u32,
}

impl<'s, C: Convolution, const N: usize> Estimator<'s, C, N> {
    /// Starts in static equilibrium at the motion `motion` (the state
    /// prefilled with the static loads, [`Convolution::prefill`]; bias 0,
    /// filters at rest). `motion` is `()` on a table and the distance
    /// travelled in a tick (m) on a table set.
    ///
    /// Errors: [`EstimateError::Config`] for a bad wheel or setting,
    /// [`EstimateError::Kernel`] if `state` does not fit the table or N.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// use railgreen_core::{EstimateError, Estimator, EstimatorConfig};
    /// use railgreen_core::{Kernel, State, Table, Wheel};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// let config = EstimatorConfig::for_speed(20.0, 1.0); // f_c = 20 Hz
    /// let e = Estimator::new(kernel, storage.view(), [wheel; 3], config, ())?;
    /// assert_eq!((e.steps(), e.bias_m_per_s2()), (0, [0.0; 3]));
    /// let massless = Wheel { unsprung_mass_kg: 0.0, ..wheel };
    /// let bad = Estimator::new(kernel, storage.view(), [wheel, massless, wheel], config, ()).err();
    /// assert!(matches!(bad, Some(EstimateError::Config { field: "wheel", .. })));
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn new(
        convolution: C,
        mut state: C::State<'s>,
        wheels: [Wheel; N],
        config: EstimatorConfig,
        motion: C::Motion,
    ) -> Result<Self, EstimateError> {
        let dt = convolution.dt_s() as f32;
        let nyquist = 0.5 / dt;
        let bad = |field, requirement| Err(EstimateError::Config { field, requirement });
        if !(config.highpass_hz.is_finite()
            && config.highpass_hz > 0.0
            && config.highpass_hz < 0.2 * nyquist)
        {
            return bad(
                "highpass_hz",
                "must be finite, > 0 and below a fifth of the Nyquist frequency",
            );
        }
        for w in &wheels {
            for v in [w.unsprung_mass_kg, w.static_load_n, w.hertz_n_per_m1_5] {
                if !(v.is_finite() && v > 0.0) {
                    return bad(
                        "wheel",
                        "unsprung_mass_kg, static_load_n and hertz_n_per_m1_5 must be finite and > 0",
                    );
                }
            }
        }
        let osc = OscillatorConstants::new(config.highpass_hz, dt);
        let q = wheels.map(|w| w.static_load_n);
        convolution.prefill(&mut state, &q, motion)?;
        let mut w0 = [0.0f32; N];
        let mut a = [[0.0f32; N]; N];
        convolution.rail_terms(&mut state, motion, &mut w0, a.as_flattened_mut())?;
        let mut rail_filter = [Oscillator::default(); N];
        let mut force_weight = [0.0f32; N];
        let omega = core::f32::consts::TAU * config.highpass_hz;
        let mut slowest_s = 0.0f32;
        for ((((f, fw), row), w0), wheel) in rail_filter
            .iter_mut()
            .zip(force_weight.iter_mut())
            .zip(&a)
            .zip(w0)
            .zip(&wheels)
        {
            let w = w0 + row.iter().zip(&q).map(|(a, q)| a * q).sum::<f32>();
            let delta = wheel.static_compression_m();
            *f = Oscillator::at_rest(w + delta, &osc);
            // the wheel on the rail's static stiffness and the contact's (dδ/dP = 2δ/3Q):
            // 1/ω_wt = √(m·(w + 2δ/3)/Q)
            let compliance = (w + 2.0 / 3.0 * delta) / wheel.static_load_n;
            let inv_omega_wt = libm::sqrtf(wheel.unsprung_mass_kg * compliance.max(0.0));
            let tau = (4.0 / omega).max(2.0 * inv_omega_wt);
            *fw = dt / tau;
            slowest_s = slowest_s.max(tau);
        }
        Ok(Self {
            convolution,
            state,
            wheels,
            osc,
            wheel_filter: [WheelFilter::default(); N],
            rail_filter,
            force_bias_m_per_s2: [[0.0; 2]; N],
            force_weight,
            steps: 0,
            settling_steps: settling_steps(config.highpass_hz, slowest_s, dt),
        })
    }

    /// The current bias estimate of each accelerometer (m/s²).
    pub fn bias_m_per_s2(&self) -> [f32; N] {
        self.force_bias_m_per_s2.map(|[_, b]| b)
    }

    /// The step from which the estimates are valid (counted from 1, as
    /// [`steps`](Self::steps)): the first after the start-up's
    /// `7.5·τ + 4/ω_c` (module docs), the `4/ω_c` counted on the trapezoidal
    /// rule's poles (their decay per step `|z|² = (1 − u + u²)/(1 + u + u²)`,
    /// `u = ω_c·dt/2`).
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// # use railgreen_core::{Estimator, EstimatorConfig, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// // tests/data/tiny_i16.rgt: dt = 0.1 ms; f_c = 100 Hz: 34/ω_c = 54.1 ms (τ = 4/ω_c)
    /// let config = EstimatorConfig { highpass_hz: 100.0 };
    /// let mut e = Estimator::new(kernel, storage.view(), [wheel; 3], config, ())?;
    /// let n = e.settling_steps();
    /// assert_eq!(n, 542);
    /// for _ in 1..n {
    ///     assert!(!e.step([0.0; 3], None, ())?.settled);
    /// }
    /// assert!(e.step([0.0; 3], None, ())?.settled);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn settling_steps(&self) -> u32 {
        self.settling_steps
    }

    /// The start-up time (s): [`settling_steps`](Self::settling_steps) of
    /// the time step, so the time of the first valid step after the static
    /// start `t_0`.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// # use railgreen_core::{Estimator, EstimatorConfig, Kernel, State, Table, Wheel};
    /// # let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// // tests/data/tiny_i16.rgt: dt = 0.1 ms
    /// let config = EstimatorConfig::for_speed(20.0, 1.0); // f_c = 20 Hz
    /// let e = Estimator::new(kernel, storage.view(), [wheel; 3], config, ())?;
    /// // 34/ω_c = 0.27 s where τ = 4/ω_c
    /// assert!((e.settling_time_s() - 34.0 / (std::f32::consts::TAU * 20.0)).abs() < 1e-3);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn settling_time_s(&self) -> f32 {
        self.settling_steps as f32 * self.osc.h
    }

    /// Steps taken since [`new`](Self::new).
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// One step with the measured wheel accelerations `accel_m_per_s2` and,
    /// if measured, the suspension forces `suspension_force_n` (else the
    /// static loads), moving on by `motion` (`()` on a table, the distance
    /// travelled in the tick (m) on a table set).
    ///
    /// Errors, each leaving the state unchanged:
    /// [`EstimateError::NonFiniteInput`] for a NaN or infinite input.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// # use railgreen_core::{Estimator, EstimatorConfig, Kernel, State, Table, Wheel};
    /// use railgreen_core::EstimateError;
    /// # let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// # let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
    /// # let mut storage = State::<3, 10, 0>::new(&kernel)?;
    /// # let config = EstimatorConfig { highpass_hz: 20.0 };
    /// # let mut e = Estimator::new(kernel, storage.view(), [wheel; 3], config, ())?;
    /// // `e`: three wheels (600 kg, 75 kN) on tests/data/tiny_i16.rgt, f_c = 20 Hz
    /// e.step([0.0; 3], None, ())?; // at rest: bias 0
    /// // measured suspension forces (N) and no wheel acceleration: P̂ = F
    /// let s = e.step([0.0; 3], Some([76e3, 75e3, 74e3]), ())?;
    /// assert_eq!(s.contact_force_n, [76e3, 75e3, 74e3]);
    /// let bad = e.step([0.0; 3], Some([75e3, f32::NAN, 75e3]), ()).err();
    /// assert_eq!(bad, Some(EstimateError::NonFiniteInput { wheel: 1 }));
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn step(
        &mut self,
        accel_m_per_s2: [f32; N],
        suspension_force_n: Option<[f32; N]>,
        motion: C::Motion,
    ) -> Result<EstimateStep<N>, EstimateError> {
        if let Some(wheel) = accel_m_per_s2.iter().position(|a| !a.is_finite()) {
            return Err(EstimateError::NonFiniteInput { wheel });
        }
        let force_in = suspension_force_n.unwrap_or(self.wheels.map(|w| w.static_load_n));
        if let Some(wheel) = force_in.iter().position(|f| !f.is_finite()) {
            return Err(EstimateError::NonFiniteInput { wheel });
        }
        let n = self.steps.saturating_add(1);
        let mut force = [0.0f32; N];
        for ((p, (&meas, &f)), (w, &b)) in force
            .iter_mut()
            .zip(accel_m_per_s2.iter().zip(&force_in))
            .zip(self.wheels.iter().zip(&self.force_bias_m_per_s2))
        {
            let p_k = f - w.unsprung_mass_kg * (meas - b[1]);
            *p = if p_k > 0.0 { p_k } else { 0.0 };
        }
        let mut rail = [0.0f32; N];
        self.convolution
            .step(&mut self.state, &force, motion, &mut rail)?;
        let mut roughness = [0.0f32; N];
        let mut in_contact = [false; N];
        for (((((r, c), (&a, &p)), w), (wf, rf)), &rail_k) in roughness
            .iter_mut()
            .zip(in_contact.iter_mut())
            .zip(accel_m_per_s2.iter().zip(&force))
            .zip(&self.wheels)
            .zip(
                self.wheel_filter
                    .iter_mut()
                    .zip(self.rail_filter.iter_mut()),
            )
            .zip(&rail)
        {
            let delta = cube_root((p / w.hertz_n_per_m1_5) * (p / w.hertz_n_per_m1_5));
            let (_, x_hp) = rf.step(rail_k + delta, &self.osc);
            *r = wf.step(a, x_hp, &self.osc);
            *c = p > 0.0;
        }
        for ((b, &weight), wf) in self
            .force_bias_m_per_s2
            .iter_mut()
            .zip(&self.force_weight)
            .zip(&self.wheel_filter)
        {
            b[0] += weight * (wf.bias - b[0]);
            b[1] += weight * (b[0] - b[1]);
        }
        self.steps = n;
        Ok(EstimateStep {
            contact_force_n: force,
            rail_m: rail,
            roughness_m: roughness,
            in_contact,
            settled: n >= self.settling_steps,
        })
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

    fn constants(f_c: f32, dt: f32) -> OscillatorConstants {
        OscillatorConstants::new(f_c, dt)
    }

    #[test]
    fn cube_root_is_correct_to_round_off_over_the_range() {
        let mut worst = 0.0f64;
        for e in -37..20 {
            for m in [1.0f32, 1.3, 1.7, 2.2, 3.1, 5.9, 7.7] {
                let u = m * 10f32.powi(e) / 10.0;
                if u < f32::MIN_POSITIVE {
                    assert_eq!(cube_root(u), 0.0);
                    continue;
                }
                let exact = f64::from(u).cbrt();
                worst = worst.max((f64::from(cube_root(u)) - exact).abs() / exact);
            }
        }
        assert!(worst < 4.0 * f64::from(f32::EPSILON), "{worst:e}");
        assert_eq!(
            (cube_root(0.0), cube_root(-1.0), cube_root(f32::NAN)),
            (0.0, 0.0, 0.0)
        );
    }

    /// G on the trapezoidal second derivative of z equals H on z, and above
    /// the corner both are z; a constant input drifts nowhere.
    #[test]
    fn integration_is_drift_free_and_matches_the_high_pass() {
        let (dt, f_c) = (1e-4f32, 20.0f32);
        let o = constants(f_c, dt);
        // z(t) = 1 µm sin(2π 200 t) + 1 mm (a static offset)
        let z = |n: usize| 1e-6 * (core::f64::consts::TAU * 200.0 * n as f64 * 1e-4).sin() + 1e-3;
        let acc = |n: usize| {
            -(core::f64::consts::TAU * 200.0).powi(2)
                * 1e-6
                * (core::f64::consts::TAU * 200.0 * n as f64 * 1e-4).sin()
        };
        let (mut g, mut h) = (Oscillator::default(), Oscillator::at_rest(1e-3, &o));
        let (mut worst, mut peak, mut bias_g) = (0.0f64, 0.0f64, Oscillator::default());
        for n in 1..20_000 {
            let (z_from_a, _) = g.step(acc(n) as f32, &o);
            let (_, z_hp) = h.step(z(n) as f32, &o);
            let (drift, _) = bias_g.step(1.0, &o);
            if n > 10_000 {
                // G on z'' is H on z (up to the trapezoidal rule's O((ω dt)²) = 1.3e-3)
                worst = worst.max(f64::from(z_from_a - z_hp).abs() / 1e-6);
                // 200 Hz is 10 f_c: the high-pass keeps the amplitude (1 − 5e-5), not the 1 mm;
                // 50 samples per period see the peak to cos(π/50) = 1 − 2e-3
                peak = peak.max(f64::from(z_hp).abs());
                // a constant 1 m/s² bias settles at 1/ω_c² and stays there
                assert!((f64::from(drift) - 1.0 / f64::from(o.k)).abs() < 1e-3 / f64::from(o.k));
            }
        }
        assert!(worst < 1e-2, "{worst:e}");
        assert!((peak / 1e-6 - 1.0).abs() < 3e-3, "{peak:e}");
    }

    /// The bias loop's start-up transients — of a constant bias, and of an
    /// unknown initial wheel-filter state (offset, velocity) — are within 1 %
    /// of their initial size (or peak) from 12/ω_c on, from slow
    /// corners to the fastest one allowed (a fifth of Nyquist); and the
    /// roughness a bias leaves is at most 0.41·b/ω_c² on the way.
    #[test]
    fn the_loops_start_up_transients_settle_within_12_over_omega_c() {
        for fc_dt in [1e-4f32, 1e-3, 1e-2, 0.05, 0.0999] {
            let dt = 1e-4f32;
            let f_c = fc_dt / dt;
            let o = constants(f_c, dt);
            let omega2 = (core::f32::consts::TAU * f_c).powi(2);
            // the roughness's 12/ω_c: three times the loop's part of the start-up, counted on
            // the trapezoidal rule's poles, which only slow them: as many steps as the time, or more
            let n_s = 3 * settling_steps(f_c, 0.0, dt) as usize;
            let stated = 12.0 / (core::f32::consts::TAU * f_c * dt);
            assert!(
                n_s as f32 >= stated && (n_s as f32) < 1.05 * stated + 3.0,
                "{n_s} {stated}"
            );
            // a wheel filter already moving: its state off by `osc`
            let moving = |osc| WheelFilter {
                osc,
                ..WheelFilter::default()
            };
            let starts = [
                ("bias", 1.0f32, WheelFilter::default()),
                (
                    "offset",
                    0.0,
                    moving(Oscillator {
                        g: 1.0,
                        v: 0.0,
                        acc: 0.0,
                    }),
                ),
                (
                    "velocity",
                    0.0,
                    moving(Oscillator {
                        g: 0.0,
                        v: 1.0,
                        acc: 0.0,
                    }),
                ),
            ];
            for (what, a, start) in starts {
                let mut f = start;
                // (bias error, roughness) per step n = 1, 2, ..
                let run: std::vec::Vec<(f32, f32)> = (0..4 * n_s)
                    .map(|_| {
                        let r = f.step(a, 0.0, &o);
                        (a - f.bias, r)
                    })
                    .collect();
                let peak = |j: usize| {
                    run.iter()
                        .map(|e| if j == 0 { e.0.abs() } else { e.1.abs() })
                        .fold(0.0f32, f32::max)
                        .max(if j == 0 {
                            a.abs()
                        } else {
                            start.roughness.abs()
                        })
                };
                let (pb, pr) = (peak(0), peak(1));
                if what == "bias" {
                    assert!(
                        pr * omega2 < 0.41,
                        "{fc_dt}: roughness peak {} b/ω²",
                        pr * omega2
                    );
                }
                for (n, e) in run.iter().enumerate().skip(n_s - 1) {
                    assert!(
                        e.0.abs() <= 0.01 * pb && e.1.abs() <= 0.01 * pr,
                        "{what}, f_c·dt = {fc_dt}: step {} of {n_s}: {e:?} against {pb}, {pr}",
                        n + 1
                    );
                }
            }
        }
    }

    /// Closed, the loop is the third-order Butterworth high-pass of the
    /// roughness: a rail input x gives `r̂ = −H₃·x` (the roughness is z − x,
    /// and z = 0 here), |H₃| = 1/√(1 + (f_c/f)⁶); a constant x gives nothing.
    #[test]
    fn the_loop_is_a_third_order_butterworth_high_pass() {
        let (dt, f_c) = (1e-4f32, 20.0f32);
        let o = constants(f_c, dt);
        for ratio in [1.0f64, 3.0, 10.0] {
            let f = ratio * f64::from(f_c);
            let x = |n: usize| 1e-5 * (core::f64::consts::TAU * f * n as f64 * 1e-4).sin() + 1e-3;
            let (mut wf, mut rf) = (WheelFilter::default(), Oscillator::at_rest(x(0) as f32, &o));
            let mut peak = 0.0f64;
            let periods = (1.0 / (f * 1e-4)).round() as usize;
            let steps = 60 * periods.max(500);
            for n in 1..steps {
                let (_, x_hp) = rf.step(x(n) as f32, &o);
                let r = wf.step(0.0, x_hp, &o);
                if n > steps - 5 * periods {
                    peak = peak.max(f64::from(r).abs() / 1e-5);
                }
            }
            let want = 1.0 / (1.0 + ratio.powi(-6)).sqrt();
            // sampled peaks: within cos(π/periods) of the amplitude; the trapezoidal rule's warp
            let sampling = 1.0 - (core::f64::consts::PI / periods as f64).cos();
            assert!(
                (peak - want).abs() < 2e-3 + sampling,
                "{ratio}: {peak} vs {want}"
            );
        }
    }
}
