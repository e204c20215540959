//! Speed-scheduled convolution: the phase follows odometry and the tables of the two nearest speeds are kept live.
//!
//! A train that brakes or accelerates keeps one load history (the ring of
//! past loads is the same whatever the speed) but needs the Green's
//! matrices of its current speed. A [`SpeedKernel`] holds the kernels of a
//! [`TableSet`](crate::TableSet) (same loads N, head lags H, time step dt,
//! bay d; speeds V_0 < … < V_{S−1}). Each step is given the distance the
//! train travelled during that tick (odometry), which
//!
//! * advances the phase φ (instead of a table's constant `phase_step`), and
//! * gives the step's speed v = distance / dt, which picks the bracket
//!   V_b ≤ v ≤ V_{b+1}.
//!
//! The state keeps the tail recursions of the two bracket tables up to date
//! (their poles differ, so each table has its own). The output is
//! interpolated in v between them ([`SpeedBlend::Interpolated`], the
//! default, at about the cost of one table's step) or taken from the table
//! nearest to v ([`SpeedBlend::Nearest`], the cheapest); a third blend,
//! [`SpeedBlend::Reference`], blends both tables' whole outputs at twice
//! the cost and serves the tests as the reference. A table that enters the
//! bracket mid-run starts with an empty tail; `Nearest` and `Reference`
//! use it only once it has seen its memory, unless the other bracket table
//! is no better off ([`SpeedStep::tail_warm`] says so).
//!
//! Range ends: a speed outside `[V_0, V_{S−1}]` (widened by 1e-5 of each
//! end for the rounding of odometry) is refused with
//! [`KernelError::SpeedOutOfRange`], state kept; a speed below the
//! standstill threshold (default: exactly zero travelled distance) gives the
//! *static* response (every row summed over its whole memory, the deflection
//! of a standing load set, from the lowest-speed table) and keeps the
//! history running, so that the train can move off again.

use crate::proven::Proven;

mod blend;
mod bracket;
mod heads;
mod state;
#[cfg(test)]
mod tests;

pub use crate::table::FAST_MODE_DECAY_PER_S;
pub use heads::DEFAULT_HEAD_REFRESH_S;
#[cfg(feature = "std")]
pub use state::HeapSpeedState;
pub use state::{SpeedCursor, SpeedState, SpeedStateView};

use crate::error::KernelError;
use crate::kernel::{Kernel, fit_shape, split_angle};
use crate::table::PHASE_ONE_F32;
use crate::table::fast_modulus2;

/// How the output is taken from the two tables whose speeds bracket the
/// train's.
///
/// ```
/// use railgreen_core::SpeedBlend;
/// assert_eq!(SpeedBlend::default(), SpeedBlend::Interpolated);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum SpeedBlend {
    /// Linear in speed between the two tables, at about the cost of one
    /// table's step: the accurate choice.
    ///
    /// The heads come from a cache in the state of the blended weights
    /// `(1 − g)·W_lo + g·W_hi` (g = (v − V_lo)/(V_hi − V_lo)) of every
    /// stored phase, P·N·N·H `f32` ([`SpeedKernel::head_cache_len`]). Every
    /// moving step re-blends a fixed number of them, round-robin, at that
    /// step's speed, so each weight is renewed once per refresh period T
    /// ([`SpeedKernel::with_head_refresh_steps`], by default
    /// [`DEFAULT_HEAD_REFRESH_S`]) and a step costs the same whatever the
    /// speed; the speed a weight was blended at lags the train's by at most
    /// a·T.
    ///
    /// Between neighbouring speeds a tail changes in its low lines (the
    /// pinned-pinned waves, Doppler-shifted by ±V/(2d)); the lines above
    /// hardly change. So one bracket table, the *full* one, runs its whole
    /// tail, and the other only its modes at or below a split frequency
    /// ([`SpeedKernel::with_tail_split_hz`], by default
    /// [`DEFAULT_TAIL_SPLIT_HZ`]) or decaying faster than
    /// [`FAST_MODE_DECAY_PER_S`]. Each sample enters the low modes weighted
    /// by the speed of the step it entered at (the full table's by its
    /// weight w, the other's by 1 − w), so the full table's tail is one dot
    /// product as at constant speed, the other's low modes one short one at
    /// the nearer stored phase, and a table entering the bracket needs no
    /// warm-up. When the bracket moves past the full table, the other one
    /// becomes full and its modes above the split start empty.
    #[default]
    Interpolated,
    /// The table whose speed is nearer to the step's: the cost of a
    /// constant-speed step plus a second tail update, the cheapest choice.
    Nearest,
    /// Both tables' whole outputs linear in speed (twice the work of a
    /// constant-speed step): the reference that [`Self::Interpolated`] is
    /// tested against, not meant for a controller.
    Reference,
}

impl SpeedBlend {
    /// Whether the state keeps the blended head cache (P·N·N·H `f32`).
    ///
    /// ```
    /// use railgreen_core::SpeedBlend;
    /// assert!(SpeedBlend::Interpolated.uses_head_cache());
    /// assert!(!SpeedBlend::Nearest.uses_head_cache());
    /// ```
    pub const fn uses_head_cache(self) -> bool {
        matches!(self, SpeedBlend::Interpolated)
    }
}

/// The read-only configuration of a speed schedule: the kernels of the
/// tables of one scenario in increasing speed, shared by any number of states.
///
/// ```
/// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
/// use railgreen_core::schedule::DEFAULT_TAIL_SPLIT_HZ;
/// use railgreen_core::{Kernel, SpeedBlend, SpeedKernel, SpeedState, TableSet};
/// // tests/data/speeds_f32.rgs: N = 1, H = 2, M = 1 at 10 and 20 m/s, dt = 0.1 ms
/// let set = TableSet::from_bytes(set_bytes)?;
/// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
/// let schedule = SpeedKernel::new(&kernels)?; // the defaults, derived from the tables:
/// assert_eq!((schedule.blend(), schedule.kernels().len()), (SpeedBlend::Interpolated, 2));
/// assert_eq!((schedule.tail_split_hz(), schedule.tail_warmup()), (DEFAULT_TAIL_SPLIT_HZ, 1.0));
/// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
/// // 12 m/s: 1.2 mm per 0.1 ms tick, nearer to the 10 m/s table
/// let (w, step) = state.step(&schedule, [1e5], 1.2e-3)?;
/// assert_eq!(step.table_index, 0);
/// // lag 0 interpolated: 2e-9 + 0.2·(4e-9 − 2e-9) m/N
/// assert!((w[0] - 2.4e-4).abs() < 1e-9);
/// // 19 m/s: the 20 m/s table (its tail is warm: the history is only one step old)
/// let (_, step) = state.step(&schedule, [1e5], 1.9e-3)?;
/// assert_eq!((step.table_index, step.tail_warm), (1, true));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct SpeedKernel<'k, 't> {
    pub(super) kernels: &'k [Kernel<'t>],
    pub(super) n: usize,
    pub(super) lags: usize,
    pub(super) max_modes: usize,
    /// Phase advance per bay unit of distance: 2^32 / d (1/m).
    pub(super) q_per_m: f32,
    /// Time step dt (s) and bay d (m), the same in every table.
    pub(super) dt_s: f64,
    pub(super) bay_m: f64,
    /// Steps whose phase advance is below this are a standstill.
    pub(super) standstill_q: u32,
    /// Share of a table's memory beyond its head that a tail entering the
    /// bracket runs before it counts as warm, in 1/65536 (65536: all of it).
    warmup_q16: u32,
    /// [`SpeedBlend::Interpolated`]' split frequency (Hz) and its pole
    /// angle θ = 2π·f·dt as `(cos θ, sin θ)`.
    pub(super) split_hz: f32,
    pub(super) split_angle: (f32, f32),
    /// |z|² of a mode decaying at [`FAST_MODE_DECAY_PER_S`]: modes at or
    /// inside it are blended too.
    fast_modulus2: f32,
    pub(super) blend: SpeedBlend,
    /// Whether a table's head reads the ring's load quanta (an i16 table):
    /// loads beyond the full scale are refused.
    pub(super) quantized: bool,
    /// Stored phases P (the same in every table).
    pub(super) phases: usize,
    /// Head weights the [`SpeedBlend::Interpolated`] blender writes per
    /// moving step (1 ..= P·N·N·H).
    pub(super) head_chunk: usize,
    /// Phase advances per step accepted as moving: the set's lowest and
    /// highest, widened by 1e-5 of themselves for the rounding of odometry.
    pub(super) q_range: (u32, u32),
}

/// What a step of a [`SpeedKernel`] used.
///
/// ```
/// use railgreen_core::SpeedStep;
/// let s = SpeedStep::default();
/// assert_eq!((s.table_index, s.tail_warm, s.standstill), (0, false, false));
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SpeedStep {
    /// Speed index of the table the output came from (the nearer one when blended).
    pub table_index: usize,
    /// Whether that table's tail had seen its whole memory (else it started
    /// empty when the table entered the bracket, and misses older loads).
    pub tail_warm: bool,
    /// Whether the step was a standstill (static response).
    pub standstill: bool,
}

impl<'k, 't> SpeedKernel<'k, 't> {
    /// The schedule of `kernels` (increasing speed; same N, P, H, dt and bay),
    /// nearest-speed output, standstill only at zero travelled distance.
    ///
    /// Errors: [`KernelError::ScheduleMismatch`] naming the first kernel that
    /// does not fit (or 0 for an empty slice).
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Kernel, KernelError, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?;
    /// let (slow, fast) = (set.kernel(0).ok_or("0")?, set.kernel(1).ok_or("1")?);
    /// assert!(SpeedKernel::new(&[slow, fast]).is_ok());
    /// let e = SpeedKernel::new(&[fast, slow]).err(); // not increasing
    /// assert_eq!(e, Some(KernelError::ScheduleMismatch { index: 1 }));
    /// assert!(SpeedKernel::new(&[]).is_err());
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn new(kernels: &'k [Kernel<'t>]) -> Result<Self, KernelError> {
        let first = kernels
            .first()
            .ok_or(KernelError::ScheduleMismatch { index: 0 })?;
        let t0 = first.table();
        let mut max_modes = 0;
        let mut previous_step = 0;
        for (index, k) in kernels.iter().enumerate() {
            let t = k.table();
            let fits = k.n_loads() == first.n_loads()
                && k.n_lags() == first.n_lags()
                && t.n_phases() == t0.n_phases()
                && t.dt_s().to_bits() == t0.dt_s().to_bits()
                && t.sleeper_bay_m().to_bits() == t0.sleeper_bay_m().to_bits()
                && (index == 0 || t.phase_step() > previous_step);
            if !fits {
                return Err(KernelError::ScheduleMismatch { index });
            }
            previous_step = t.phase_step();
            max_modes = max_modes.max(k.n_modes());
        }
        let mut schedule = Self {
            kernels,
            n: first.n_loads(),
            lags: first.n_lags(),
            max_modes,
            q_per_m: PHASE_ONE_F32 / t0.sleeper_bay_m() as f32,
            dt_s: t0.dt_s(),
            bay_m: t0.sleeper_bay_m(),
            standstill_q: 1,
            warmup_q16: WARMUP_ONE,
            split_hz: 0.0,
            split_angle: (1.0, 0.0),
            fast_modulus2: fast_modulus2(t0.dt_s()),
            blend: SpeedBlend::Interpolated,
            quantized: kernels.iter().any(Kernel::quantized),
            phases: t0.n_phases(),
            head_chunk: 1,
            q_range: (0, 0),
        };
        let (q_min, q_max) = (t0.phase_step(), previous_step);
        schedule.q_range = (
            q_min - q_min / 100_000,
            q_max.saturating_add(q_max / 100_000),
        );
        // A whole re-blend of the head cache every 60 ms by default.
        Ok(schedule
            .with_head_refresh_s(DEFAULT_HEAD_REFRESH_S)
            .with_tail_split_hz(DEFAULT_TAIL_SPLIT_HZ))
    }

    /// The same schedule with output `blend`.
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Kernel, SpeedBlend, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?; // lag 0: 2e-9 m/N at 10 m/s, 4e-9 at 20 m/s
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?.with_blend(SpeedBlend::Reference);
    /// let mut state = SpeedState::<1, 4, 1, 0>::new(&schedule)?;
    /// let (w, _) = state.step(&schedule, [1.0], 1.5e-3)?; // 15 m/s: half way
    /// assert!((w[0] - 3e-9).abs() < 1e-14);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn with_blend(self, blend: SpeedBlend) -> Self {
        Self { blend, ..self }
    }

    /// The output blend.
    pub fn blend(&self) -> SpeedBlend {
        self.blend
    }

    /// The same schedule with a tail that enters the bracket counted warm
    /// by [`SpeedBlend::Nearest`] and [`SpeedBlend::Reference`] once it has
    /// run `fraction` of its table's memory beyond the head, instead of all
    /// of it (the default, 1: the tail is then exact). What a tail misses
    /// before that is the table's weights beyond that lag, which have mostly
    /// decayed, so a share below 1 lets a bracket crossed about once a
    /// memory use its entering table sooner. [`SpeedBlend::Interpolated`]
    /// needs no warm-up. Clamped to 0..=1; NaN is 1.
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// assert_eq!(schedule.tail_warmup(), 1.0);
    /// assert_eq!(schedule.with_tail_warmup(0.25).tail_warmup(), 0.25);
    /// assert_eq!(schedule.with_tail_warmup(f32::NAN).tail_warmup(), 1.0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn with_tail_warmup(mut self, fraction: f32) -> Self {
        self.warmup_q16 = if (0.0..=1.0).contains(&fraction) {
            // in range: the product is in 0..=65536
            (fraction * WARMUP_ONE as f32) as u32
        } else if fraction > 1.0 || fraction.is_nan() {
            WARMUP_ONE
        } else {
            0
        };
        self
    }

    /// The share of a table's memory beyond its head an entering tail runs
    /// before it counts as warm ([`Self::with_tail_warmup`]).
    pub fn tail_warmup(&self) -> f32 {
        self.warmup_q16 as f32 / WARMUP_ONE as f32
    }

    /// The same schedule with [`SpeedBlend::Interpolated`]' split at
    /// `frequency_hz`: the tails' modes at or below it (and those decaying
    /// faster than [`FAST_MODE_DECAY_PER_S`]) are blended in speed.
    /// 0 blends none (the tail of the full table alone); the Nyquist
    /// frequency 1/(2·dt) or more blends all (at a constant speed,
    /// [`SpeedBlend::Reference`]'s output). Clamped to that range; NaN is the default, 1.5 kHz.
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?; // dt = 0.1 ms: Nyquist 5 kHz
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// assert_eq!(schedule.tail_split_hz(), 1500.0);
    /// assert_eq!(schedule.with_tail_split_hz(1e9).tail_split_hz(), 5000.0);
    /// assert_eq!(schedule.with_tail_split_hz(-1.0).tail_split_hz(), 0.0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn with_tail_split_hz(mut self, frequency_hz: f32) -> Self {
        let dt = self.dt_s as f32;
        let nyquist = if dt > 0.0 { 0.5 / dt } else { 0.0 };
        let f = if frequency_hz.is_nan() {
            DEFAULT_TAIL_SPLIT_HZ
        } else {
            frequency_hz
        };
        // a comparison, not `f32::clamp` (which panics on a NaN bound)
        let f = if f > nyquist {
            nyquist
        } else if f > 0.0 {
            f
        } else {
            0.0
        };
        self.split_hz = f;
        self.split_angle = split_angle(f, dt);
        self
    }

    /// [`SpeedBlend::Interpolated`]' split frequency, Hz
    /// ([`Self::with_tail_split_hz`]).
    pub fn tail_split_hz(&self) -> f32 {
        self.split_hz
    }

    /// The same schedule with steps slower than `speed_m_per_s` taken as a
    /// standstill (static response) instead of refused as out of range:
    /// e.g. the set's lowest speed, to run through the crawl of a start.
    /// Non-finite or negative values keep only exact zero as standstill.
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Kernel, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?; // 10 and 20 m/s
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let strict = SpeedKernel::new(&kernels)?;
    /// let crawl = strict.with_standstill_below(10.0);
    /// let mut state = SpeedState::<1, 4, 1, 4>::new(&strict)?;
    /// assert!(state.step(&strict, [1.0], 0.5e-3).is_err()); // 5 m/s: out of range
    /// let (_, step) = state.step(&crawl, [1.0], 0.5e-3)?;
    /// assert!(step.standstill);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn with_standstill_below(self, speed_m_per_s: f32) -> Self {
        let q = speed_m_per_s as f64 * self.dt_s / self.bay_m * crate::table::PHASE_ONE;
        let standstill_q = if q.is_finite() && q > 1.0 {
            q.min(u32::MAX as f64) as u32
        } else {
            1
        };
        Self {
            standstill_q,
            ..self
        }
    }

    /// The kernels, in increasing speed.
    pub fn kernels(&self) -> &'k [Kernel<'t>] {
        self.kernels
    }

    pub(super) fn shape(
        &self,
        loads: usize,
        ring_len: usize,
        mode_capacity: usize,
    ) -> Result<(), KernelError> {
        fit_shape(
            [self.n, self.lags, self.max_modes],
            loads,
            ring_len,
            mode_capacity,
        )
    }

    pub(super) fn phase_step(&self, s: usize) -> u32 {
        self.kernels.get(s).map(|k| k.table().phase_step()).proven()
    }

    /// Speed in mm/s of a phase advance `q` per step.
    pub(super) fn speed_mm_per_s(&self, q: u32) -> i64 {
        libm::round(q as f64 / crate::table::PHASE_ONE * self.bay_m / self.dt_s * 1e3) as i64
    }
}

/// [`SpeedKernel::with_tail_warmup`]'s whole memory, in 1/65536.
const WARMUP_ONE: u32 = 1 << 16;

/// The default split frequency of [`SpeedBlend::Interpolated`], Hz: above
/// the pinned-pinned lines and their Doppler pairs (± V/(2d), 75 Hz at
/// 90 m/s), above which the tails of tables 15.6 m/s apart make the same
/// response to 50–1200 Hz loads.
///
/// ```
/// assert_eq!(railgreen_core::schedule::DEFAULT_TAIL_SPLIT_HZ, 1500.0);
/// ```
pub const DEFAULT_TAIL_SPLIT_HZ: f32 = 1500.0;

/// The [`SpeedStep`] of a standstill tick (the lowest table's static response).
const STANDSTILL: SpeedStep = SpeedStep {
    table_index: 0,
    tail_warm: true,
    standstill: true,
};
