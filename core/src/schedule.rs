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

use crate::error::KernelError;
use crate::kernel::{Cursor, Kernel, Parts, fit_shape};
use crate::table::PHASE_ONE_F32;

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
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
/// use railgreen_core::{Kernel, SpeedKernel, SpeedState, TableSet};
/// // tests/data/speeds_f32.rgs: N = 1, H = 2, M = 1 at 10 and 20 m/s, dt = 0.1 ms
/// let set = TableSet::from_bytes(&SET.0)?;
/// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
/// let schedule = SpeedKernel::new(&kernels)?;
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
    kernels: &'k [Kernel<'t>],
    n: usize,
    lags: usize,
    max_modes: usize,
    /// Phase advance per bay unit of distance: 2^32 / d (1/m).
    q_per_m: f32,
    /// Steps whose phase advance is below this are a standstill.
    standstill_q: u32,
    /// Share of a table's memory beyond its head that a tail entering the
    /// bracket runs before it counts as warm, in 1/65536 (65536: all of it).
    warmup_q16: u32,
    /// [`SpeedBlend::Interpolated`]' split frequency (Hz) and its pole
    /// angle θ = 2π·f·dt as `(cos θ, sin θ)`.
    split_hz: f32,
    split_angle: (f32, f32),
    /// |z|² of a mode decaying at [`FAST_MODE_DECAY_PER_S`]: modes at or
    /// inside it are blended too.
    fast_modulus2: f32,
    blend: SpeedBlend,
    /// Stored phases P (the same in every table).
    phases: usize,
    /// Head weights the [`SpeedBlend::Interpolated`] blender writes per
    /// moving step (1 ..= P·N·N·H).
    head_chunk: usize,
    /// Phase advances per step accepted as moving: the set's lowest and
    /// highest, widened by 1e-5 of themselves for the rounding of odometry.
    q_range: (u32, u32),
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

/// Where a speed-scheduled state stands: the kernel cursor (ring position,
/// phase, steps) and which tables the two tail slots hold.
///
/// ```
/// use railgreen_core::SpeedCursor;
/// let c = SpeedCursor::default();
/// assert_eq!((c.cursor().steps(), c.slot_tables()), (0, [None, None]));
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SpeedCursor {
    cursor: Cursor,
    tables: [Option<u16>; 2],
    /// Steps each slot's tail still has to run before it has seen its
    /// table's whole memory (0: warm).
    cold_steps: [u32; 2],
    /// Low modes (fast, or at or below the split frequency) of each slot's
    /// table ([`SpeedBlend::Interpolated`]).
    low_modes: [u16; 2],
    /// The slot whose table runs its whole tail ([`SpeedBlend::Interpolated`]).
    full_slot: u8,
    /// Set by [`SpeedKernel::prefill`]: the ring holds a history from before
    /// step 0, so a table entering the bracket early has not seen it.
    prefilled: bool,
    /// Whether the [`SpeedBlend::Interpolated`] cache has been blended in full.
    heads_primed: bool,
    /// Next weight the round-robin blender writes (index into the cache).
    head_offset: usize,
    /// Head weights blended since construction (tests count the work).
    #[cfg(test)]
    heads_blended: u64,
}

impl SpeedCursor {
    /// The ring position, phase accumulator and step count.
    ///
    /// ```
    /// let c = railgreen_core::SpeedCursor::default();
    /// assert_eq!(c.cursor().phase_q32(), 0);
    /// ```
    pub fn cursor(&self) -> &Cursor {
        &self.cursor
    }

    /// Speed indices of the tables whose tails the two slots hold.
    ///
    /// ```
    /// let c = railgreen_core::SpeedCursor::default();
    /// assert_eq!(c.slot_tables(), [None, None]); // a fresh state holds none
    /// ```
    pub fn slot_tables(&self) -> [Option<usize>; 2] {
        self.tables.map(|t| t.map(usize::from))
    }

    /// Whether the [`SpeedBlend::Interpolated`] head cache holds a full blend
    /// (false after construction, a reset or a prefill until the next
    /// moving step or [`SpeedKernel::prime_heads`]).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedBlend, SpeedState, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // P = 2 phases, N = 1, H = 2
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?.with_blend(SpeedBlend::Interpolated);
    /// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
    /// assert!(!state.cursor().heads_primed());
    /// schedule.prime_heads(&mut state.view(), 1.5e-3)?;
    /// assert!(state.cursor().heads_primed());
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn heads_primed(&self) -> bool {
        self.heads_primed
    }

    /// The next weight (index ((p·N + k)·N + i)·H + l) the head blender
    /// writes: it moves on by a fixed count every moving step
    /// ([`SpeedBlend::Interpolated`]), wrapping at P·N·N·H.
    ///
    /// ```
    /// assert_eq!(railgreen_core::SpeedCursor::default().head_offset(), 0);
    /// ```
    pub fn head_offset(&self) -> usize {
        self.head_offset
    }
}

/// Size-erased view of a speed-scheduled state in caller storage: N rings of
/// `ring_len` samples, two tail slots of N·2·`mode_capacity` values each,
/// and a [`SpeedCursor`].
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
/// use railgreen_core::{Kernel, SpeedBlend, SpeedCursor, SpeedKernel, SpeedStateView, TableSet};
/// let set = TableSet::from_bytes(&SET.0)?; // N = 1, H = 2, M = 1
/// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
/// // the nearer table's output needs no head cache
/// let schedule = SpeedKernel::new(&kernels)?.with_blend(SpeedBlend::Nearest);
/// let (mut ring, mut tails, mut cursor) = ([0.0f32; 4], [0.0f32; 4], SpeedCursor::default());
/// let mut view = SpeedStateView::new(&mut ring, &mut tails, &mut cursor, 1, 4, 1).ok_or("sizes")?;
/// let mut w = [0.0f32];
/// schedule.step(&mut view, &[1e5], 2e-3, &mut w)?; // 20 m/s
/// assert!((w[0] - 4e-4).abs() < 1e-9);
/// assert_eq!(cursor.cursor().steps(), 1);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct SpeedStateView<'s> {
    ring: &'s mut [f32],
    tails: &'s mut [f32],
    cursor: &'s mut SpeedCursor,
    loads: usize,
    ring_len: usize,
    mode_capacity: usize,
    /// The [`SpeedBlend::Interpolated`] cache: three slots of N·N·H (or empty).
    heads: &'s mut [f32],
}

impl<'s> SpeedStateView<'s> {
    /// A view of caller storage: `ring` of `loads·ring_len`, `tails` of
    /// `2·loads·2·mode_capacity` values. `None` if the lengths disagree.
    ///
    /// ```
    /// use railgreen_core::{SpeedCursor, SpeedStateView};
    /// let (mut ring, mut tails, mut c) = ([0.0f32; 8], [0.0f32; 8], SpeedCursor::default());
    /// assert!(SpeedStateView::new(&mut ring, &mut tails, &mut c, 2, 4, 1).is_some());
    /// assert!(SpeedStateView::new(&mut ring, &mut tails, &mut c, 2, 4, 2).is_none());
    /// ```
    pub fn new(
        ring: &'s mut [f32],
        tails: &'s mut [f32],
        cursor: &'s mut SpeedCursor,
        loads: usize,
        ring_len: usize,
        mode_capacity: usize,
    ) -> Option<Self> {
        let slot = loads.checked_mul(mode_capacity)?.checked_mul(2)?;
        let fits = loads.checked_mul(ring_len) == Some(ring.len())
            && slot.checked_mul(2) == Some(tails.len());
        fits.then_some(Self {
            ring,
            tails,
            cursor,
            loads,
            ring_len,
            mode_capacity,
            heads: Default::default(),
        })
    }

    /// The same view with `cache` as the head cache that
    /// [`SpeedBlend::Interpolated`] needs: P·N·N·H values, the blended head of
    /// every stored phase ([`SpeedKernel::head_cache_len`]). `None` unless
    /// the length is a non-zero multiple of N·N (a step checks that it is
    /// the schedule's).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, KernelError, SpeedBlend, SpeedCursor, SpeedKernel, SpeedStateView, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // N = 1, P = 2, H = 2, M = 1
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?.with_blend(SpeedBlend::Interpolated);
    /// let (mut ring, mut tails, mut cursor) = ([0.0f32; 4], [0.0f32; 4], SpeedCursor::default());
    /// let mut view = SpeedStateView::new(&mut ring, &mut tails, &mut cursor, 1, 4, 1).ok_or("sizes")?;
    /// let mut w = [0.0f32];
    /// let e = schedule.step(&mut view, &[1e5], 1.5e-3, &mut w).err(); // no cache
    /// assert_eq!(e, Some(KernelError::HeadCacheMismatch { needed: 4, len: 0 }));
    /// let mut cache = [0.0f32; 2 * 1 * 1 * 2]; // P·N·N·H
    /// let mut view = view.with_head_cache(&mut cache).ok_or("cache size")?;
    /// schedule.step(&mut view, &[1e5], 1.5e-3, &mut w)?; // 15 m/s: lag 0 half way, 3e-9 m/N
    /// assert!((w[0] - 3e-4).abs() < 1e-9);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn with_head_cache(self, cache: &'s mut [f32]) -> Option<Self> {
        let rows = self.loads.checked_mul(self.loads)?;
        let fits = !cache.is_empty() && cache.len().checked_rem(rows) == Some(0);
        fits.then_some(Self {
            heads: cache,
            ..self
        })
    }

    /// The state's cursor.
    ///
    /// ```
    /// use railgreen_core::{SpeedCursor, SpeedStateView};
    /// let (mut ring, mut tails, mut c) = ([0.0f32; 4], [0.0f32; 4], SpeedCursor::default());
    /// let view = SpeedStateView::new(&mut ring, &mut tails, &mut c, 1, 4, 1).ok_or("sizes")?;
    /// assert_eq!(view.cursor().cursor().steps(), 0);
    /// # Ok::<(), &str>(())
    /// ```
    pub fn cursor(&self) -> &SpeedCursor {
        self.cursor
    }

    /// Back to an unloaded track at phase 0 with no tables in the slots.
    ///
    /// ```
    /// use railgreen_core::{SpeedCursor, SpeedStateView};
    /// let (mut ring, mut tails, mut c) = ([1.0f32; 4], [1.0f32; 4], SpeedCursor::default());
    /// let mut view = SpeedStateView::new(&mut ring, &mut tails, &mut c, 1, 4, 1).ok_or("sizes")?;
    /// view.reset();
    /// assert_eq!(ring, [0.0; 4]);
    /// # Ok::<(), &str>(())
    /// ```
    pub fn reset(&mut self) {
        self.ring.fill(0.0);
        self.tails.fill(0.0);
        self.heads.fill(0.0);
        *self.cursor = SpeedCursor::default();
    }

    /// The cached head rows of stored phase `p` (`len` = N·N·H weights, row
    /// k·N + i, lag 0 first); empty unless the cache is primed.
    fn phase_heads(&self, p: usize, len: usize) -> &[f32] {
        if self.cursor.heads_primed {
            self.heads.get(p * len..(p + 1) * len).unwrap_or(&[])
        } else {
            &[]
        }
    }

    /// Length of one slot's tail storage.
    fn slot_len(&self) -> usize {
        self.loads * 2 * self.mode_capacity
    }

    /// The parts a kernel reads for slot `j`.
    fn parts(&self, j: usize) -> Parts<'_> {
        let len = self.slot_len();
        Parts {
            ring: self.ring,
            ring_len: self.ring_len,
            modes: self.tails.get(j * len..(j + 1) * len).unwrap_or(&[]),
            mode_capacity: self.mode_capacity,
            cursor: self.cursor.cursor,
        }
    }
}

/// The const-generic storage of a speed-scheduled state: `N` loads, rings of
/// `R ≥ 2·H` samples, two tail slots of room for `M ≥` the largest table's
/// modes, and `C` values of head cache: P·N·N·H for
/// [`SpeedBlend::Interpolated`] ([`SpeedKernel::head_cache_len`]), any
/// (0 saves the room) for the other blends. `N·(R + 4M)·4 + 4·C` bytes plus
/// a few words; no allocation (at N = 2, P = 32, H = 256 the cache is
/// 128 KiB: put the state in a `static`, not on a small stack).
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
/// use railgreen_core::{Kernel, SpeedKernel, SpeedState, TableSet};
/// let set = TableSet::from_bytes(&SET.0)?; // N = 1, P = 2, H = 2, M = 1: C = 2·1·1·2
/// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
/// let schedule = SpeedKernel::new(&kernels)?;
/// assert!(SpeedState::<1, 3, 1, 4>::new(&schedule).is_err()); // R = 3 < 2·H = 4
/// assert!(SpeedState::<1, 4, 1, 6>::new(&schedule).is_err()); // C ≠ 4
/// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
/// let (w, _) = state.step(&schedule, [1.0], 1.5e-3)?; // 15 m/s
/// assert!((w[0] - 3e-9).abs() < 1e-14); // lag 0 half way between 2e-9 and 4e-9 m/N
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct SpeedState<const N: usize, const R: usize, const M: usize, const C: usize> {
    ring: [[f32; R]; N],
    tails: [[[[f32; M]; 2]; N]; 2],
    heads: [f32; C],
    cursor: SpeedCursor,
}

impl<const N: usize, const R: usize, const M: usize, const C: usize> SpeedState<N, R, M, C> {
    /// An unloaded track at phase 0 with an empty head cache, checked
    /// against the schedule's shape.
    ///
    /// Errors: [`KernelError::ShapeMismatch`] if `N`, `R` or `M` does not
    /// fit, [`KernelError::HeadCacheMismatch`] if the schedule's blend keeps
    /// a head cache and `C ≠ P·N·N·H`.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, KernelError, SpeedBlend, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// assert!(SpeedState::<2, 4, 1, 4>::new(&schedule).is_err()); // the set has N = 1
    /// let e = SpeedState::<1, 4, 1, 8>::new(&schedule).err();
    /// assert_eq!(e, Some(KernelError::HeadCacheMismatch { needed: 4, len: 8 }));
    /// // the nearest table's output needs no cache
    /// let nearest = schedule.with_blend(SpeedBlend::Nearest);
    /// assert!(SpeedState::<1, 4, 1, 0>::new(&nearest).is_ok());
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn new(schedule: &SpeedKernel<'_, '_>) -> Result<Self, KernelError> {
        schedule.shape(N, R, M)?;
        schedule.check_cache_len(C)?;
        Ok(Self {
            ring: [[0.0; R]; N],
            tails: [[[[0.0; M]; 2]; N]; 2],
            heads: [0.0; C],
            cursor: SpeedCursor::default(),
        })
    }

    /// The size-erased view of this storage.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
    /// let mut w = [0.0f32];
    /// schedule.step(&mut state.view(), &[0.0], 1e-3, &mut w)?;
    /// assert_eq!(state.cursor().cursor().steps(), 1);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    #[inline(always)]
    pub fn view(&mut self) -> SpeedStateView<'_> {
        SpeedStateView {
            ring: self.ring.as_flattened_mut(),
            tails: self
                .tails
                .as_flattened_mut()
                .as_flattened_mut()
                .as_flattened_mut(),
            cursor: &mut self.cursor,
            loads: N,
            ring_len: R,
            mode_capacity: M,
            heads: &mut self.heads,
        }
    }

    /// The state's cursor.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let state = SpeedState::<1, 4, 1, 4>::new(&SpeedKernel::new(&kernels)?)?;
    /// assert_eq!(state.cursor().slot_tables(), [None, None]);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn cursor(&self) -> &SpeedCursor {
        &self.cursor
    }

    /// One step ([`SpeedKernel::step`]) with array loads and outputs.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, KernelError, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // 10 and 20 m/s, dt = 0.1 ms
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
    /// let e = state.step(&schedule, [1e5], 3e-3).err(); // 30 m/s: beyond the set
    /// assert!(matches!(e, Some(KernelError::SpeedOutOfRange { speed_mm_per_s: 30_000, .. })));
    /// assert_eq!(state.cursor().cursor().steps(), 0); // state kept
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    #[inline(always)]
    pub fn step(
        &mut self,
        schedule: &SpeedKernel<'_, '_>,
        loads: [f32; N],
        travelled_m: f32,
    ) -> Result<([f32; N], SpeedStep), KernelError> {
        let mut out = [0.0; N];
        let step = schedule.step(&mut self.view(), &loads, travelled_m, &mut out)?;
        Ok((out, step))
    }
}

/// A speed-scheduled state sized at run time (feature `std`): the host's
/// storage for any schedule, no const generics.
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
/// use railgreen_core::{HeapSpeedState, Kernel, SpeedKernel, TableSet};
/// let set = TableSet::from_bytes(&SET.0)?;
/// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
/// let schedule = SpeedKernel::new(&kernels)?;
/// let mut state = HeapSpeedState::new(&schedule);
/// let mut w = [0.0f32];
/// schedule.step(&mut state.view(), &[1e5], 1.5e-3, &mut w)?;
/// assert!(w[0] > 0.0);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[cfg(feature = "std")]
#[derive(Clone, Debug)]
pub struct HeapSpeedState {
    ring: std::vec::Vec<f32>,
    tails: std::vec::Vec<f32>,
    heads: std::vec::Vec<f32>,
    cursor: SpeedCursor,
    loads: usize,
    ring_len: usize,
    mode_capacity: usize,
}

#[cfg(feature = "std")]
impl HeapSpeedState {
    /// An unloaded track at phase 0, sized for `schedule`: rings of 2·H,
    /// slots for its largest table's modes, and for a
    /// [`SpeedBlend::Interpolated`] schedule its head cache (P·N·N·H values;
    /// none for the other blends).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{HeapSpeedState, Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let state = HeapSpeedState::new(&SpeedKernel::new(&kernels)?);
    /// assert_eq!(state.cursor().cursor().steps(), 0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn new(schedule: &SpeedKernel<'_, '_>) -> Self {
        let (n, h, m) = (schedule.n, schedule.lags, schedule.max_modes);
        Self {
            ring: std::vec![0.0; n * 2 * h],
            tails: std::vec![0.0; 2 * n * 2 * m],
            heads: if schedule.blend.uses_head_cache() {
                std::vec![0.0; schedule.head_cache_len()]
            } else {
                std::vec::Vec::new()
            },
            cursor: SpeedCursor::default(),
            loads: n,
            ring_len: 2 * h,
            mode_capacity: m,
        }
    }

    /// The size-erased view of this storage.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{HeapSpeedState, Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let mut state = HeapSpeedState::new(&SpeedKernel::new(&kernels)?);
    /// assert_eq!(state.view().cursor().slot_tables(), [None, None]);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn view(&mut self) -> SpeedStateView<'_> {
        SpeedStateView {
            ring: &mut self.ring,
            tails: &mut self.tails,
            cursor: &mut self.cursor,
            loads: self.loads,
            ring_len: self.ring_len,
            mode_capacity: self.mode_capacity,
            heads: &mut self.heads,
        }
    }

    /// The state's cursor.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{HeapSpeedState, Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let state = HeapSpeedState::new(&SpeedKernel::new(&kernels)?);
    /// assert_eq!(state.cursor().cursor().phase_q32(), 0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn cursor(&self) -> &SpeedCursor {
        &self.cursor
    }
}

impl<'k, 't> SpeedKernel<'k, 't> {
    /// The schedule of `kernels` (increasing speed; same N, P, H, dt and bay),
    /// nearest-speed output, standstill only at zero travelled distance.
    ///
    /// Errors: [`KernelError::ScheduleMismatch`] naming the first kernel that
    /// does not fit (or 0 for an empty slice).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, KernelError, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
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
            standstill_q: 1,
            warmup_q16: WARMUP_ONE,
            split_hz: 0.0,
            split_angle: (1.0, 0.0),
            fast_modulus2: fast_modulus2(t0.dt_s()),
            blend: SpeedBlend::Interpolated,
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
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedBlend, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // lag 0: 2e-9 m/N at 10 m/s, 4e-9 at 20 m/s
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
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedBlend, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// assert_eq!(SpeedKernel::new(&kernels)?.blend(), SpeedBlend::Interpolated);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn blend(&self) -> SpeedBlend {
        self.blend
    }

    /// The same schedule with the [`SpeedBlend::Interpolated`] cache re-blended
    /// in full within `steps` moving steps (at least 1): with P·N·N rows of
    /// H weights, ⌈H / ⌊steps / (P·N·N)⌋⌉ weights a step from one row (a
    /// row's last run may be shorter; [`Self::head_refresh_steps`] gives the
    /// period that makes), or whole rows a step when `steps` < P·N·N. Fewer
    /// steps follow a faster change of speed more closely and cost more per
    /// step; the default is the steps of 60 ms.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // P = 2, N = 1, H = 2, dt = 0.1 ms
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// assert_eq!(schedule.head_weights_per_step(), 1); // 4 weights in 400 steps: ⌈4/400⌉
    /// assert_eq!(schedule.with_head_refresh_steps(1).head_weights_per_step(), 4);
    /// assert_eq!(schedule.with_head_refresh_steps(3).head_weights_per_step(), 2);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn with_head_refresh_steps(self, steps: u32) -> Self {
        Self {
            head_chunk: self.chunk_for(steps),
            ..self
        }
    }

    /// The same schedule with the [`SpeedBlend::Interpolated`] cache re-blended
    /// in full every `period_s` seconds of steps: the steps of the tables'
    /// dt nearest to it, at least 1 (so a period up to one step, or one
    /// that is not a positive number, re-blends every step); see
    /// [`Self::with_head_refresh_steps`]. The default is 0.06 s: at
    /// 1.5 m/s² the weights' speed then lags the train's by ≤ 0.09 m/s.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // P·N·N·H = 4 weights, dt = 0.1 ms
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// assert_eq!(schedule.with_head_refresh_s(0.2e-3).head_weights_per_step(), 2); // 2 steps
    /// assert_eq!(schedule.with_head_refresh_s(0.0).head_weights_per_step(), 4); // every step
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn with_head_refresh_s(self, period_s: f64) -> Self {
        let dt = self.kernels.first().map_or(0.0, |k| k.table().dt_s());
        // rounded; `as` saturates (NaN to 0) and chunk_for takes at least one step
        let steps = (period_s / dt + 0.5) as u32;
        self.with_head_refresh_steps(steps)
    }

    /// Weights per step for a full re-blend in at most `steps` steps: less
    /// than a row of H weights, so that each step blends one run within a
    /// row (one pair of i16 row scales, never the cache's end: the same
    /// work every step), or whole rows when a step must blend more.
    fn chunk_for(&self, steps: u32) -> usize {
        let (rows, h) = (self.head_rows(), self.lags.max(1));
        let steps = usize::try_from(steps.max(1)).unwrap_or(usize::MAX);
        if steps >= rows {
            // ⌈H / chunk⌉ ≤ ⌊steps / rows⌋ steps a row
            h.div_ceil(steps / rows)
        } else {
            rows.div_ceil(steps) * h
        }
    }

    /// Rows of H weights in the head cache: P·N·N (at least 1).
    fn head_rows(&self) -> usize {
        (self.phases * self.n * self.n).max(1)
    }

    /// Moving steps in which the [`SpeedBlend::Interpolated`] blender
    /// re-blends the whole head cache (so the most steps any cached weight
    /// is old): a chunk shorter than a row blends ⌈H / chunk⌉ steps a row.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // P = 2, N = 1, H = 2
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// assert_eq!(schedule.with_head_refresh_steps(3).head_refresh_steps(), 2);
    /// assert_eq!(schedule.with_head_refresh_steps(5).head_refresh_steps(), 4);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn head_refresh_steps(&self) -> usize {
        let (rows, h, chunk) = (self.head_rows(), self.lags.max(1), self.head_chunk.max(1));
        if chunk < h {
            rows * h.div_ceil(chunk)
        } else {
            (rows * h).div_ceil(chunk)
        }
    }

    /// Head weights the [`SpeedBlend::Interpolated`] blender writes per moving
    /// step ([`Self::with_head_refresh_steps`]; the last run of a row may be
    /// shorter).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // P = 2, N = 1, H = 2
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// assert_eq!(SpeedKernel::new(&kernels)?.head_weights_per_step(), 1);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn head_weights_per_step(&self) -> usize {
        self.head_chunk
    }

    /// Values of the [`SpeedBlend::Interpolated`] head cache: P·N·N·H.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // P = 2, N = 1, H = 2
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// assert_eq!(SpeedKernel::new(&kernels)?.head_cache_len(), 4);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn head_cache_len(&self) -> usize {
        self.phases * self.n * self.n * self.lags
    }

    /// Blends the head cache in full for the phase and the speed of
    /// `travelled_m` (m per tick), as the first moving step would
    /// (P·N·N·H weights): call it before a timed loop so that every step of
    /// the loop costs the same. At a standstill it blends the lowest table's
    /// rows. Like a step it may put the bracket's tables in the tail slots;
    /// the history and phase are unchanged. Does nothing for the other blends.
    ///
    /// Errors (state unchanged): [`KernelError::HeadCacheMismatch`],
    /// [`KernelError::ShapeMismatch`], [`KernelError::BadTravelledDistance`],
    /// [`KernelError::SpeedOutOfRange`].
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedBlend, SpeedState, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // N = 1, P = 2, H = 2, M = 1
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?.with_blend(SpeedBlend::Interpolated);
    /// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
    /// let mut view = state.view();
    /// schedule.prefill(&mut view, &[1e5], 1.5e-3)?;
    /// schedule.prime_heads(&mut view, 1.5e-3)?; // the one-time blend, outside the loop
    /// let mut w = [0.0f32];
    /// for _ in 0..1001 {
    ///     schedule.step(&mut view, &[1e5], 1.5e-3, &mut w)?; // one weight a step
    /// }
    /// assert_eq!(view.cursor().head_offset(), 1001 % 4); // round-robin over P·N·N·H = 4
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn prime_heads(
        &self,
        state: &mut SpeedStateView<'_>,
        travelled_m: f32,
    ) -> Result<(), KernelError> {
        if !self.blend.uses_head_cache() {
            return Ok(());
        }
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.check_heads(state)?;
        let plan = self.plan(state, travelled_m)?;
        self.prime(state, &plan);
        Ok(())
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
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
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
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// assert_eq!(SpeedKernel::new(&kernels)?.with_tail_warmup(-1.0).tail_warmup(), 0.0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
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
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // dt = 0.1 ms: Nyquist 5 kHz
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// assert_eq!(schedule.tail_split_hz(), 1500.0);
    /// assert_eq!(schedule.with_tail_split_hz(1e9).tail_split_hz(), 5000.0);
    /// assert_eq!(schedule.with_tail_split_hz(-1.0).tail_split_hz(), 0.0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn with_tail_split_hz(mut self, frequency_hz: f32) -> Self {
        let dt = self.kernels.first().map_or(0.0, |k| k.dt_s() as f32);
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
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// assert_eq!(SpeedKernel::new(&kernels)?.with_tail_split_hz(800.0).tail_split_hz(), 800.0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn tail_split_hz(&self) -> f32 {
        self.split_hz
    }

    /// The same schedule with steps slower than `speed_m_per_s` taken as a
    /// standstill (static response) instead of refused as out of range:
    /// e.g. the set's lowest speed, to run through the crawl of a start.
    /// Non-finite or negative values keep only exact zero as standstill.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?; // 10 and 20 m/s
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
        let t0 = self.kernels.first().map(|k| k.table());
        let q = t0.map_or(0.0, |t| {
            speed_m_per_s as f64 * t.dt_s() / t.sleeper_bay_m() * crate::table::PHASE_ONE
        });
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
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// assert_eq!(SpeedKernel::new(&kernels)?.kernels().len(), 2);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn kernels(&self) -> &'k [Kernel<'t>] {
        self.kernels
    }

    fn shape(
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

    fn phase_step(&self, s: usize) -> u32 {
        self.kernels.get(s).map_or(0, |k| k.table().phase_step())
    }

    /// Speed in mm/s of a phase advance `q` per step.
    fn speed_mm_per_s(&self, q: u32) -> i64 {
        let t = self.kernels.first().map(|k| k.table());
        t.map_or(0, |t| {
            libm::round(q as f64 / crate::table::PHASE_ONE * t.sleeper_bay_m() / t.dt_s() * 1e3)
                as i64
        })
    }

    /// One tick: the displacement under each load (m) into `out` (N), with
    /// the loads `loads` (N) of this tick acting now and the train having
    /// moved `travelled_m` (m, ≥ 0) during it. Then pushes the loads and
    /// advances the phase by `travelled_m`. Fixed cost: one (or, blended,
    /// two) constant-speed dot products, two tail updates, a binary search
    /// over the S speeds.
    ///
    /// [`SpeedBlend::Interpolated`]: one dot product on the cached head rows
    /// plus a fixed-size blend ahead (the first moving step after a reset
    /// or prefill also blends the whole cache, once).
    ///
    /// Errors (state unchanged): [`KernelError::ShapeMismatch`],
    /// [`KernelError::NonFiniteLoad`], [`KernelError::BadTravelledDistance`],
    /// [`KernelError::SpeedOutOfRange`], and for [`SpeedBlend::Interpolated`]
    /// [`KernelError::HeadCacheMismatch`].
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, KernelError, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
    /// // a standing load: the static response, the whole memory summed:
    /// // 10 m/s table, 2e-9 + 1e-9 + 1e-9/(1 − 0.5) = 5e-9 m/N
    /// let (w, step) = state.step(&schedule, [1e5], 0.0)?;
    /// assert!(step.standstill && (w[0] - 5e-4).abs() < 1e-9);
    /// let e = state.step(&schedule, [1e5], f32::NAN).err();
    /// assert_eq!(e, Some(KernelError::BadTravelledDistance));
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    // Inlined (with its parts) into the const-generic states' `step`, where
    // the shapes N, R, M are constants: about 140 instructions fewer a step
    // on the M7.
    #[inline(always)]
    pub fn step(
        &self,
        state: &mut SpeedStateView<'_>,
        loads: &[f32],
        travelled_m: f32,
        out: &mut [f32],
    ) -> Result<SpeedStep, KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        // the loads and outputs N each (the error names the length that does not fit)
        for len in [loads.len(), out.len()] {
            if len != state.loads {
                self.shape(len, state.ring_len, state.mode_capacity)?;
            }
        }
        self.check_heads(state)?;
        Kernel::check(loads)?;
        let plan = self.plan(state, travelled_m)?;
        self.ensure_heads(state, &plan);
        let step = self.output(state, loads, &plan, out);
        self.advance_with(state, loads, &plan);
        Ok(step)
    }

    /// The two parts of the output of a tick in which the train moves
    /// `travelled_m` (m): into `history` (N, m) the displacement under each
    /// load due to the past loads, into `instant` (N·N, row-major, m/N) the
    /// weights of the current loads, from the table(s) [`Self::step`] would
    /// use, so that its output is `history + instant · loads` (up to
    /// rounding; at standstill the history is 0 and `instant` the static
    /// compliance). For a coupled step ([`SpeedCoupling`](crate::SpeedCoupling)):
    /// solve for the loads, then [`Self::advance`] with them. Like a step it
    /// may put the bracket's tables in the tail slots; the history and phase
    /// are unchanged.
    ///
    /// Errors (state unchanged): [`KernelError::ShapeMismatch`] (also for
    /// `history.len() ≠ N` or `instant.len() ≠ N²`),
    /// [`KernelError::BadTravelledDistance`], [`KernelError::SpeedOutOfRange`],
    /// and those of the head cache ([`Self::step`]).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, SpeedState, TableSet};
    /// // tests/data/speeds_f32.rgs: N = 1, H = 2, M = 1 at 10 and 20 m/s, dt = 0.1 ms
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
    /// let mut view = state.view();
    /// let (mut h, mut a) = ([0.0f32; 1], [0.0f32; 1]);
    /// schedule.rail_terms(&mut view, 1.2e-3, &mut h, &mut a)?; // 12 m/s
    /// // unloaded; lag 0 interpolated between 2e-9 (10 m/s) and 4e-9 m/N (20 m/s)
    /// assert_eq!(h[0], 0.0);
    /// assert!((a[0] - 2.4e-9).abs() < 1e-15);
    /// schedule.advance(&mut view, &[1e5], 1.2e-3)?;
    /// schedule.rail_terms(&mut view, 1.2e-3, &mut h, &mut a)?;
    /// let w = h[0] + a[0] * 5e4; // what a step with 50 kN outputs:
    /// let (w_step, _) = state.clone().step(&schedule, [5e4], 1.2e-3)?;
    /// assert!((w - w_step[0]).abs() <= 1e-6 * w_step[0].abs());
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn rail_terms(
        &self,
        state: &mut SpeedStateView<'_>,
        travelled_m: f32,
        history: &mut [f32],
        instant: &mut [f32],
    ) -> Result<SpeedStep, KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(history.len(), state.ring_len, state.mode_capacity)?;
        if instant.len() != self.n * self.n {
            return Err(KernelError::ShapeMismatch {
                table_loads: self.n,
                table_lags: self.lags,
                table_modes: self.max_modes,
                state_loads: instant.len(),
                ring_len: state.ring_len,
                mode_capacity: state.mode_capacity,
            });
        }
        self.check_heads(state)?;
        let plan = self.plan(state, travelled_m)?;
        self.ensure_heads(state, &plan);
        if plan.standstill {
            history.fill(0.0);
            if let Some(k0) = self.kernels.first() {
                k0.static_instant_into(state.cursor.cursor.phase, instant);
            }
            return Ok(STANDSTILL);
        }
        let choice = self.choose(state, &plan);
        if let Some(split) = self.split_choice(state, &plan) {
            let rows = split.full.phase_rows(state.cursor.cursor.phase);
            self.split_history_into(state, &split, rows, history);
            self.cached_instant_into(self.cached_heads(state, rows), rows, instant);
            return Ok(choice.step);
        }
        if let Some((kernel, slot)) = choice.first {
            let parts = state.parts(slot);
            kernel.history_into(&parts, history);
            kernel.instant_into(&parts.cursor, instant);
        }
        if let Some((kernel, slot, g)) = choice.second {
            let parts = state.parts(slot);
            let rows = kernel.phase_rows(parts.cursor.phase);
            for (k, h) in history.iter_mut().enumerate() {
                *h = (1.0 - g) * *h + g * kernel.history_at(&parts, rows, k);
            }
            let (p0, p1, f) = rows;
            for (r, a) in instant.iter_mut().enumerate() {
                let (k, i) = (r / self.n.max(1), r % self.n.max(1));
                let a2 = (1.0 - f) * kernel.lag0(p0, k, i) + f * kernel.lag0(p1, k, i);
                *a = (1.0 - g) * *a + g * a2;
            }
        }
        Ok(choice.step)
    }

    /// The second half of a coupled tick (after [`Self::rail_terms`] with the
    /// same `travelled_m`): pushes the tick's `loads` (N), feeds the bracket
    /// tables' tails, advances the phase by `travelled_m` (m).
    ///
    /// Errors (state unchanged): those of [`Self::step`].
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, KernelError, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
    /// let mut view = state.view();
    /// schedule.advance(&mut view, &[1e5], 1.2e-3)?;
    /// assert_eq!(view.cursor().cursor().steps(), 1);
    /// let e = schedule.advance(&mut view, &[f32::NAN], 1.2e-3).err();
    /// assert_eq!(e, Some(KernelError::NonFiniteLoad { load: 0 }));
    /// assert_eq!(view.cursor().cursor().steps(), 1);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn advance(
        &self,
        state: &mut SpeedStateView<'_>,
        loads: &[f32],
        travelled_m: f32,
    ) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        self.check_heads(state)?;
        Kernel::check(loads)?;
        let plan = self.plan(state, travelled_m)?;
        self.ensure_heads(state, &plan);
        self.advance_with(state, loads, &plan);
        Ok(())
    }

    /// Resets `state` to the steady state of the constant `loads` (N) acting
    /// forever at the speed of `travelled_m` (m per tick): every ring sample
    /// is `loads`, and the tails of the bracket's two tables are in their
    /// steady state (warm). Step count and phase start at 0; the head cache
    /// of [`SpeedBlend::Interpolated`] is emptied (the next moving step, or
    /// [`Self::prime_heads`], blends it in full).
    ///
    /// Errors (state unchanged): those of [`Self::step`].
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static SET: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/speeds_f32.rgs")));
    /// use railgreen_core::{Kernel, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(&SET.0)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?;
    /// let mut state = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
    /// let mut view = state.view();
    /// schedule.prefill(&mut view, &[1e5], 1.0e-3)?; // 100 kN forever at 10 m/s
    /// let (mut h, mut a) = ([0.0f32; 1], [0.0f32; 1]);
    /// schedule.rail_terms(&mut view, 1.0e-3, &mut h, &mut a)?;
    /// // lags ≥ 1 of the 10 m/s table: 1e-9 + 1e-9/(1 − 0.5) m/N, times 100 kN
    /// assert!((h[0] - 3e-4).abs() < 1e-10);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn prefill(
        &self,
        state: &mut SpeedStateView<'_>,
        loads: &[f32],
        travelled_m: f32,
    ) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        self.check_heads(state)?;
        Kernel::check(loads)?;
        // Checked on a fresh cursor first, so that a refusal leaves the state as it was.
        self.check_speed(travelled_m)?;
        state.reset();
        state.cursor.prefilled = true;
        let plan = self.plan(state, travelled_m)?;
        for (i, &x) in loads.iter().enumerate() {
            if let Some(ring) = state
                .ring
                .get_mut(i * state.ring_len..(i + 1) * state.ring_len)
            {
                ring.fill(x);
            }
        }
        let len = state.slot_len();
        for (&j, t) in plan.slots.iter().zip([plan.lo, plan.hi]) {
            if let (Some(kernel), Some(slot)) = (
                self.kernels.get(t),
                state.tails.get_mut(j * len..(j + 1) * len),
            ) {
                kernel.prefill_tails(slot, state.mode_capacity, loads);
            }
            // a steady-state tail has seen its whole memory
            if let Some(cold) = state.cursor.cold_steps.get_mut(j) {
                *cold = 0;
            }
        }
        // the split blend's low modes carry their table's speed weight
        if let Some((full, w)) = self.split_weight(state, &plan) {
            self.scale_modes(state, full, w, 1.0);
            self.scale_modes(state, 1 - full, 1.0 - w, 0.0);
        }
        Ok(())
    }

    /// The phase advance of `travelled_m` and whether it is a standstill;
    /// refuses a bad distance or a speed outside the set.
    fn check_speed(&self, travelled_m: f32) -> Result<(u32, bool), KernelError> {
        // finite and ≥ 0 in two comparisons (NaN is in no range)
        if !(0.0..=f32::MAX).contains(&travelled_m) {
            return Err(KernelError::BadTravelledDistance);
        }
        let q = self.phase_advance(travelled_m);
        let standstill = q < self.standstill_q;
        let (q_min, q_max) = self.q_range;
        if !standstill && (q < q_min || q > q_max) {
            let last = self.kernels.len().saturating_sub(1);
            return Err(KernelError::SpeedOutOfRange {
                speed_mm_per_s: self.speed_mm_per_s(q),
                min_mm_per_s: self.speed_mm_per_s(self.phase_step(0)),
                max_mm_per_s: self.speed_mm_per_s(self.phase_step(last)),
            });
        }
        Ok((q, standstill))
    }

    /// A tick's phase advance and bracket, its tables put in the tail slots.
    #[inline(always)]
    fn plan(&self, state: &mut SpeedStateView<'_>, travelled_m: f32) -> Result<Plan, KernelError> {
        let (q, standstill) = self.check_speed(travelled_m)?;
        let last = self.kernels.len().saturating_sub(1);
        // The bracket V_lo ≤ v ≤ V_hi (standstill: the lowest one).
        let above = self
            .kernels
            .partition_point(|k| k.table().phase_step() <= q);
        let lo = above.saturating_sub(1).min(last.saturating_sub(1));
        let hi = (lo + 1).min(last);
        let slots = self.assign_slots(state, lo, hi);
        Ok(Plan {
            q,
            standstill,
            lo,
            hi,
            slots,
            g: self.bracket_weight(q, lo, hi),
        })
    }

    /// Pushes the loads once, feeds both slots' tails, advances by odometry.
    #[inline(always)]
    fn advance_with(&self, state: &mut SpeedStateView<'_>, loads: &[f32], plan: &Plan) {
        let pos = Kernel::push_ring(
            self.lags,
            state.ring,
            state.ring_len,
            &mut state.cursor.cursor.pos,
            loads,
        );
        let len = state.slot_len();
        let split = self.split_weight(state, plan);
        for (j, chunk) in state.tails.chunks_exact_mut(len.max(1)).enumerate().take(2) {
            let table = state.cursor.tables.get(j).copied().flatten();
            let low = state
                .cursor
                .low_modes
                .get(j)
                .copied()
                .map_or(0, usize::from);
            if let Some(k) = table.and_then(|t| self.kernels.get(usize::from(t))) {
                let (ring, ring_len, cap) = (&*state.ring, state.ring_len, state.mode_capacity);
                // The split blend: the low modes take the sample times their
                // table's speed weight; the second table runs no others.
                // (One call per case, so that each range's start is a constant.)
                match split {
                    Some((full, w)) if j == full => {
                        k.push_tails(ring, ring_len, pos, (&mut *chunk, cap), 0..low, w);
                        let high = low..usize::MAX;
                        k.push_tails(ring, ring_len, pos, (&mut *chunk, cap), high, 1.0);
                    }
                    Some((_, w)) => {
                        k.push_tails(ring, ring_len, pos, (&mut *chunk, cap), 0..low, 1.0 - w);
                    }
                    None => {
                        let all = 0..usize::MAX;
                        k.push_tails(ring, ring_len, pos, (&mut *chunk, cap), all, 1.0);
                    }
                }
            }
            if let Some(w) = state.cursor.cold_steps.get_mut(j) {
                *w = w.saturating_sub(1);
            }
        }
        if self.blend.uses_head_cache() && !plan.standstill {
            self.blend_ahead(state, plan);
        }
        let c = &mut state.cursor.cursor;
        c.phase = c.phase.wrapping_add(plan.q);
        c.steps = c.steps.wrapping_add(1);
    }

    /// Refuses an [`SpeedBlend::Interpolated`] step on a state without its cache.
    fn check_heads(&self, state: &SpeedStateView<'_>) -> Result<(), KernelError> {
        self.check_cache_len(state.heads.len())
    }

    /// Refuses a head cache of `len` values if the blend keeps one and it
    /// is not P·N·N·H long.
    pub(crate) fn check_cache_len(&self, len: usize) -> Result<(), KernelError> {
        let needed = self.head_cache_len();
        if self.blend.uses_head_cache() && len != needed {
            return Err(KernelError::HeadCacheMismatch { needed, len });
        }
        Ok(())
    }

    /// The speed weight g = (q − q_lo)/(q_hi − q_lo) of a tick in its bracket (0 ≤ g ≤ 1).
    fn bracket_weight(&self, q: u32, lo: usize, hi: usize) -> f32 {
        let (q_lo, q_hi) = (self.phase_step(lo), self.phase_step(hi));
        if q_hi > q_lo {
            let g = q.saturating_sub(q_lo) as f32 / (q_hi - q_lo) as f32;
            // a comparison, not `f32::min` (a libm call on the M7)
            if g > 1.0 { 1.0 } else { g }
        } else {
            0.0
        }
    }

    /// The cached head rows of stored phases p0 and p1 (empty slices if the
    /// cache is not primed: never after [`Self::ensure_heads`]).
    fn cached_heads<'a>(
        &self,
        state: &'a SpeedStateView<'_>,
        (p0, p1, _): (usize, usize, f32),
    ) -> (&'a [f32], &'a [f32]) {
        let len = self.n * self.n * self.lags;
        (state.phase_heads(p0, len), state.phase_heads(p1, len))
    }

    /// Before a moving [`SpeedBlend::Interpolated`] output: blends the whole
    /// cache if it is not primed (after construction, a reset or a prefill).
    fn ensure_heads(&self, state: &mut SpeedStateView<'_>, plan: &Plan) {
        if self.blend.uses_head_cache() && !plan.standstill && !state.cursor.heads_primed {
            self.prime(state, plan);
        }
    }

    /// Blends the whole cache at the tick's speed.
    fn prime(&self, state: &mut SpeedStateView<'_>, plan: &Plan) {
        self.blend_heads(state, plan, 0, state.heads.len());
        state.cursor.heads_primed = true;
        state.cursor.head_offset = 0;
    }

    /// After a moving [`SpeedBlend::Interpolated`] output (the cache primed by
    /// [`Self::ensure_heads`]): re-blends the next chunk of the cache,
    /// round-robin, at the tick's speed (a chunk shorter than a row ends
    /// at most at the row's end, so no step blends more than one run).
    #[inline(always)]
    fn blend_ahead(&self, state: &mut SpeedStateView<'_>, plan: &Plan) {
        let (len, h) = (state.heads.len(), self.lags.max(1));
        let mut left = self.head_chunk.min(len);
        while left > 0 {
            let start = state.cursor.head_offset.min(len);
            // a chunk shorter than a row stops at the row's end
            let n = if self.head_chunk < h {
                left.min(h - start % h)
            } else {
                left.min(len - start)
            };
            self.blend_heads(state, plan, start, n);
            left = if self.head_chunk < h { 0 } else { left - n };
            let next = start + n;
            state.cursor.head_offset = if next >= len { 0 } else { next };
        }
    }

    /// Blends cache weights `start..start + n` (index ((p·N + k)·N + i)·H + l,
    /// the tables' own order) at the speed weight of the tick's bracket.
    #[inline(always)]
    fn blend_heads(&self, state: &mut SpeedStateView<'_>, plan: &Plan, start: usize, n: usize) {
        if let (Some(a), Some(b), Some(out)) = (
            self.kernels.get(plan.lo),
            self.kernels.get(plan.hi),
            state.heads.get_mut(start..start.saturating_add(n)),
        ) {
            Kernel::blend_head_into(a, b, plan.g, start, out);
        }
        #[cfg(test)]
        {
            state.cursor.heads_blended += n as u64;
        }
    }

    /// Phase advance of `travelled_m` in Q0.32 bays (whole bays dropped).
    fn phase_advance(&self, travelled_m: f32) -> u32 {
        let bays = travelled_m * (self.q_per_m / PHASE_ONE_F32);
        let fraction = if bays >= 1.0 {
            bays - (bays as u32) as f32
        } else {
            bays
        };
        (fraction * PHASE_ONE_F32) as u32
    }

    /// Puts tables `lo` and `hi` in the two tail slots (a table new to a
    /// slot starts with an empty tail); returns the slot of each.
    fn assign_slots(&self, state: &mut SpeedStateView<'_>, lo: usize, hi: usize) -> [usize; 2] {
        let held = state.cursor.tables.map(|t| t.map(usize::from));
        // the common case: the bracket is where it was
        if lo != hi && held == [Some(lo), Some(hi)] {
            return [0, 1];
        }
        if lo != hi && held == [Some(hi), Some(lo)] {
            return [1, 0];
        }
        let found = self.fill_slots(state, lo, hi);
        self.keep_full_slot(state, held, found);
        found
    }

    /// The full slot of [`SpeedBlend::Interpolated`] after the bracket
    /// moved to the tables in slots `found` (`held`: the tables before): the
    /// same while its table stays in the bracket, else a slot whose table
    /// stayed (its modes above the split start empty), else the lower one's.
    fn keep_full_slot(
        &self,
        state: &mut SpeedStateView<'_>,
        held: [Option<usize>; 2],
        found: [usize; 2],
    ) {
        let cursor = &mut *state.cursor;
        let full = usize::from(cursor.full_slot);
        let now = cursor.tables.map(|t| t.map(usize::from));
        let kept = |j: usize| now.get(j).copied().flatten().is_some() && now.get(j) == held.get(j);
        if found.contains(&full) && kept(full) {
            return;
        }
        let [slot_lo, slot_hi] = found;
        let next = if kept(slot_lo) {
            slot_lo
        } else if kept(slot_hi) {
            slot_hi
        } else {
            slot_lo
        };
        cursor.full_slot = u8::try_from(next).unwrap_or(0);
        // a table that ran its low modes only: the others start empty
        self.scale_modes(state, next, 1.0, 0.0);
    }

    /// Multiplies the tail states of slot `j`'s table below its split by
    /// `low` and those above it by `high`.
    fn scale_modes(&self, state: &mut SpeedStateView<'_>, j: usize, low: f32, high: f32) {
        let table = state.cursor.tables.get(j).copied().flatten();
        let split = state
            .cursor
            .low_modes
            .get(j)
            .copied()
            .map_or(0, usize::from);
        let Some(kernel) = table.and_then(|t| self.kernels.get(usize::from(t))) else {
            return;
        };
        let (len, m) = (state.slot_len(), kernel.n_modes());
        let split = split.min(m);
        let slot = state
            .tails
            .get_mut(j * len..(j + 1) * len)
            .unwrap_or(&mut []);
        for load in slot.chunks_exact_mut((2 * state.mode_capacity).max(1)) {
            let (re, im) = load.split_at_mut(m.min(load.len()));
            for states in [re, im] {
                let (below, above) = states.split_at_mut(split.min(states.len()));
                below.iter_mut().for_each(|s| *s *= low);
                above.iter_mut().take(m - split).for_each(|s| *s *= high);
            }
        }
    }

    /// Puts the bracket tables not yet in a slot into the free one(s),
    /// empty; returns the slot of each of `lo`, `hi`.
    fn fill_slots(&self, state: &mut SpeedStateView<'_>, lo: usize, hi: usize) -> [usize; 2] {
        let len = state.slot_len();
        let steps = state.cursor.cursor.steps;
        let mut found = [usize::MAX; 2];
        for (f, t) in found.iter_mut().zip([lo, hi]) {
            if let Some(j) = state
                .cursor
                .tables
                .iter()
                .position(|&s| s.map(usize::from) == Some(t))
            {
                *f = j;
            }
        }
        for (n, t) in [lo, hi].into_iter().enumerate() {
            if found.get(n).copied() != Some(usize::MAX) {
                continue;
            }
            let taken = found.iter().copied().filter(|&j| j != usize::MAX);
            let free = (0..2).find(|j| taken.clone().all(|f| f != *j)).unwrap_or(0);
            if let Some(f) = found.get_mut(n) {
                *f = free;
            }
            if let Some(slot) = state.tails.get_mut(free * len..(free + 1) * len) {
                slot.fill(0.0);
            }
            if let (Some(table), Some(cold)) = (
                state.cursor.tables.get_mut(free),
                state.cursor.cold_steps.get_mut(free),
            ) {
                *table = u16::try_from(t).ok();
                if let (Some(low), Some(kernel)) =
                    (state.cursor.low_modes.get_mut(free), self.kernels.get(t))
                {
                    let count = kernel.modes_below(self.split_angle, self.fast_modulus2);
                    *low = u16::try_from(count).unwrap_or(u16::MAX);
                }
                // Before any load has reached the tail an empty tail is exact.
                let untouched =
                    !state.cursor.prefilled && steps.saturating_add(1) < self.lags as u64;
                *cold = if untouched { 0 } else { self.warmup_steps(t) };
            }
        }
        found
    }

    /// Steps a tail entering a slot runs before it is warm: the share
    /// [`Self::with_tail_warmup`] of table `table`'s memory beyond its head
    /// (rounded up).
    fn warmup_steps(&self, table: usize) -> u32 {
        self.kernels.get(table).map_or(0, |k| {
            let lags = k.table().memory_lags().saturating_sub(k.n_lags()) as u64;
            let share = (lags * u64::from(self.warmup_q16)).div_ceil(u64::from(WARMUP_ONE));
            u32::try_from(share).unwrap_or(u32::MAX)
        })
    }

    /// Whether the tail in slot `j` has seen its table's whole memory.
    fn warm(&self, state: &SpeedStateView<'_>, j: usize) -> bool {
        state.cursor.cold_steps.get(j) == Some(&0)
    }

    /// The tables a (moving) tick's output comes from: the first with its
    /// slot, and the second with its slot and weight when blending.
    fn choose(&self, state: &SpeedStateView<'_>, plan: &Plan) -> Choice<'k, 't> {
        let (lo, hi) = (plan.lo, plan.hi);
        let [slot_lo, slot_hi] = plan.slots;
        let g = plan.g;
        let (warm_lo, warm_hi) = (self.warm(state, slot_lo), self.warm(state, slot_hi));
        let nearer_hi = g > 0.5;
        // A cold table is used only if the other one is no better off.
        let use_hi = if warm_lo == warm_hi {
            nearer_hi
        } else {
            warm_hi
        };
        let kernels: &'k [Kernel<'t>] = self.kernels;
        let (k_lo, k_hi) = (kernels.get(lo), kernels.get(hi));
        let blend = self.blend == SpeedBlend::Reference && warm_lo && warm_hi && hi != lo;
        // One kernel's loop over the outputs, as the constant-speed step runs it.
        let first = if use_hi && !blend {
            k_hi.map(|k| (k, slot_hi))
        } else {
            k_lo.map(|k| (k, slot_lo))
        };
        let second = if blend {
            k_hi.map(|k| (k, slot_hi, g))
        } else {
            None
        };
        Choice {
            first,
            second,
            step: SpeedStep {
                table_index: if use_hi { hi } else { lo },
                tail_warm: if use_hi { warm_hi } else { warm_lo },
                standstill: false,
            },
        }
    }

    /// Lag 0 of the cached heads of phase rows `rows`, interpolated in
    /// phase, into `instant` (N·N, m/N).
    fn cached_instant_into(
        &self,
        heads: (&[f32], &[f32]),
        (_, _, f): (usize, usize, f32),
        instant: &mut [f32],
    ) {
        for (j, a) in instant.iter_mut().enumerate() {
            let (a0, a1) = Kernel::cached_lag0(heads, self.lags, j);
            *a = (1.0 - f) * a0 + f * a1;
        }
    }

    /// The full slot of a [`SpeedBlend::Interpolated`] tick and the
    /// speed weight of its table's low modes (the other table's take the
    /// rest); `None` for any other blend.
    #[inline(always)]
    fn split_weight(&self, state: &SpeedStateView<'_>, plan: &Plan) -> Option<(usize, f32)> {
        if self.blend != SpeedBlend::Interpolated {
            return None;
        }
        let full = usize::from(state.cursor.full_slot).min(1);
        let table = state.cursor.tables.get(full).copied().flatten();
        let w = if plan.lo == plan.hi {
            1.0
        } else if table.map(usize::from) == Some(plan.hi) {
            plan.g
        } else {
            1.0 - plan.g
        };
        Some((full, w))
    }

    /// The tables of a moving [`SpeedBlend::Interpolated`] output (`None`
    /// for any other blend): the full slot's and the other bracket table's
    /// with its modes below the split.
    #[inline(always)]
    fn split_choice(&self, state: &SpeedStateView<'_>, plan: &Plan) -> Option<Split<'k, 't>> {
        let (jf, _) = self.split_weight(state, plan)?;
        let c = &state.cursor;
        let slot_of = |j: usize| c.tables.get(j).copied().flatten().map(usize::from);
        let tf = slot_of(jf)?;
        let full = self.kernels.get(tf)?;
        let jo = 1 - jf;
        let low = c.low_modes.get(jo).copied().map_or(0, usize::from);
        let other = slot_of(jo)
            .filter(|&t| t != tf && (t == plan.lo || t == plan.hi))
            .and_then(|t| self.kernels.get(t))
            .map(|k| (k, jo, low));
        Some(Split {
            full,
            full_slot: jf,
            other,
        })
    }

    /// The history under each load of a [`SpeedBlend::Interpolated`]
    /// output at phase rows `rows` into `history` (N, m): the cached head
    /// and the full table's whole tail (its low modes weighted already),
    /// plus the other table's low modes at the nearer phase row.
    #[inline(always)]
    fn split_history_into(
        &self,
        state: &SpeedStateView<'_>,
        split: &Split<'_, '_>,
        rows: (usize, usize, f32),
        history: &mut [f32],
    ) {
        let parts = state.parts(split.full_slot);
        let heads = self.cached_heads(state, rows);
        for (k, h) in history.iter_mut().enumerate() {
            *h = split.full.cached_history_at(&parts, rows, heads, k);
        }
        if let Some((kernel, slot, low)) = split.other {
            let (p0, p1, f) = rows;
            let nearer = if f < 0.5 { p0 } else { p1 };
            kernel.add_low_tail_history(&state.parts(slot), nearer, low, history);
        }
    }

    #[inline(always)]
    fn output(
        &self,
        state: &SpeedStateView<'_>,
        loads: &[f32],
        plan: &Plan,
        out: &mut [f32],
    ) -> SpeedStep {
        if plan.standstill {
            if let Some(k0) = self.kernels.first() {
                for (k, w_k) in out.iter_mut().enumerate() {
                    *w_k = k0.static_response_at(state.cursor.cursor.phase, loads, k);
                }
            }
            return STANDSTILL;
        }
        let choice = self.choose(state, plan);
        if let Some(split) = self.split_choice(state, plan) {
            let rows = split.full.phase_rows(state.cursor.cursor.phase);
            self.split_history_into(state, &split, rows, out);
            let heads = self.cached_heads(state, rows);
            for (k, w_k) in out.iter_mut().enumerate() {
                *w_k += split.full.cached_instant_at(rows, heads, loads, k);
            }
            return choice.step;
        }
        if let Some((kernel, slot)) = choice.first {
            kernel.response_into(&state.parts(slot), loads, out);
        }
        if let Some((kernel, slot, g)) = choice.second {
            let parts = state.parts(slot);
            let rows = kernel.phase_rows(parts.cursor.phase);
            for (k, w_k) in out.iter_mut().enumerate() {
                *w_k = (1.0 - g) * *w_k + g * kernel.response_at(&parts, rows, loads, k);
            }
        }
        choice.step
    }
}

/// What a tick does before its output: the phase advance, whether it is a
/// standstill, the bracket and the tail slot of each of its tables.
#[derive(Clone, Copy, Debug)]
struct Plan {
    q: u32,
    standstill: bool,
    lo: usize,
    hi: usize,
    slots: [usize; 2],
    /// The speed weight of `hi` in the bracket, g = (q − q_lo)/(q_hi − q_lo).
    g: f32,
}

/// The two tables of a [`SpeedBlend::Interpolated`] output.
struct Split<'k, 't> {
    /// The table that runs its whole tail and its slot.
    full: &'k Kernel<'t>,
    full_slot: usize,
    /// The other bracket table, its slot and its modes below the split.
    other: Option<(&'k Kernel<'t>, usize, usize)>,
}

/// The table(s) a moving tick's output comes from.
struct Choice<'k, 't> {
    first: Option<(&'k Kernel<'t>, usize)>,
    second: Option<(&'k Kernel<'t>, usize, f32)>,
    step: SpeedStep,
}

/// [`SpeedKernel::with_tail_warmup`]'s whole memory, in 1/65536.
const WARMUP_ONE: u32 = 1 << 16;

/// The default period of a full re-blend of the [`SpeedBlend::Interpolated`]
/// cache, s: at 1.5 m/s² the weights' speed lags by ≤ 0.09 m/s (1.2 % of
/// a 7.3 m/s bracket), and the re-blend keeps an interpolated step within
/// 1.2× of a constant-speed one on the M7 (docs/PERFORMANCE.md).
///
/// ```
/// assert_eq!(railgreen_core::schedule::DEFAULT_HEAD_REFRESH_S, 0.06);
/// ```
pub const DEFAULT_HEAD_REFRESH_S: f64 = 0.06;

/// The default split frequency of [`SpeedBlend::Interpolated`], Hz: above
/// the pinned-pinned lines and their Doppler pairs (± V/(2d), 75 Hz at
/// 90 m/s), above which the tails of tables 15.6 m/s apart make the same
/// response to 50–1200 Hz loads.
///
/// ```
/// assert_eq!(railgreen_core::schedule::DEFAULT_TAIL_SPLIT_HZ, 1500.0);
/// ```
pub const DEFAULT_TAIL_SPLIT_HZ: f32 = 1500.0;

/// Tail modes decaying faster than this (1/s: gone within about a
/// millisecond) are blended by [`SpeedBlend::Interpolated`] whatever their
/// frequency: they shape the first lags after the head, and a fit may build
/// that shape from terms of any frequency that cancel each other (a
/// 17 kHz and a 0 Hz one of 0.19 of the response each), which only stay
/// cancelled if blended together.
///
/// ```
/// assert_eq!(railgreen_core::schedule::FAST_MODE_DECAY_PER_S, 2000.0);
/// ```
pub const FAST_MODE_DECAY_PER_S: f64 = 2000.0;

/// The pole angle θ = 2π·f·dt of a split at `frequency_hz` (0 ≤ f ≤ the
/// Nyquist frequency) as `(cos θ, sin θ)`.
pub(crate) fn split_angle(frequency_hz: f32, dt_s: f32) -> (f32, f32) {
    let theta = 2.0 * core::f32::consts::PI * frequency_hz * dt_s;
    // θ ≤ π; at the Nyquist frequency f32 rounding may put sin θ below 0
    let sin = libm::sinf(theta);
    (libm::cosf(theta), if sin > 0.0 { sin } else { 0.0 })
}

/// |z|² of a mode decaying at [`FAST_MODE_DECAY_PER_S`] over a step of `dt_s`.
pub(crate) fn fast_modulus2(dt_s: f64) -> f32 {
    libm::exp(-2.0 * FAST_MODE_DECAY_PER_S * dt_s) as f32
}

/// The [`SpeedStep`] of a standstill tick (the lowest table's static response).
const STANDSTILL: SpeedStep = SpeedStep {
    table_index: 0,
    tail_warm: true,
    standstill: true,
};

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::needless_range_loop
)]
mod tests {
    use super::*;
    use crate::kernel::State;
    use crate::table::{PHASE_ONE, Storage, Table};
    use crate::test_table::{AlignedBuf, Spec, encode};
    use std::vec::Vec;

    /// A random-ish table: N = 2, P = 4, H = 6, two poles, at `speed` (dt = 1e-4 s).
    fn table(speed: f64, seed: f64) -> Vec<u8> {
        table_with_tail(speed, seed, true)
    }

    /// The head weights of [`table`] (P·N·N·H, row (p·N + k)·N + i, lag 0 first).
    fn head_weights(seed: f64) -> Vec<f64> {
        (0..4 * 2 * 2 * 6)
            .map(|j| 1e-9 * (0.3 + (j as f64 * 0.7 * seed).cos()))
            .collect()
    }

    /// [`table`], or its head alone (M = 0, a version-1 table) if `!tail`.
    fn table_with_tail(speed: f64, seed: f64, tail: bool) -> Vec<u8> {
        let spec = Spec {
            n: 2,
            p: 4,
            l: 6,
            speed,
            storage: Storage::F32,
            modes: tail.then(|| {
                (
                    std::vec![[0.9, 0.2], [0.5, 0.0]],
                    (0..4 * 2 * 2 * 4)
                        .map(|j| 1e-10 * ((j as f64 * seed).sin()))
                        .collect(),
                )
            }),
            ..Spec::default()
        };
        encode(&spec, &head_weights(seed))
    }

    /// The seeds of [`three_tables`].
    const SEEDS: [f64; 3] = [1.0, 1.3, 1.7];

    /// Head-only tables (M = 0) at `speeds` with the seeds of [`three_tables`].
    fn tables_without_tails(speeds: [f64; 3]) -> Vec<AlignedBuf> {
        speeds
            .iter()
            .zip(SEEDS)
            .map(|(&v, seed)| AlignedBuf::new(&table_with_tail(v, seed, false)))
            .collect()
    }

    /// Head cache length of the test tables: P·N·N·H = 4·2·2·6.
    const C: usize = 96;

    /// Tables at 10, 20 and 30 m/s with different weights.
    fn three_tables() -> Vec<AlignedBuf> {
        [10.0, 20.0, 30.0]
            .iter()
            .zip(SEEDS)
            .map(|(&v, seed)| AlignedBuf::new(&table(v, seed)))
            .collect()
    }

    fn views(bytes: &[AlignedBuf]) -> Vec<Table<'_>> {
        bytes
            .iter()
            .map(|t| Table::from_bytes(t.as_slice()).unwrap())
            .collect()
    }

    /// Distance per step that the schedule turns into exactly `q`.
    fn travelled_for(schedule: &SpeedKernel<'_, '_>, q: u32) -> f32 {
        let d = 0.6f64;
        let mut x = (q as f64 / PHASE_ONE * d) as f32;
        for _ in 0..64 {
            let got = schedule.phase_advance(x);
            if got == q {
                return x;
            }
            x = if got < q { x.next_up() } else { x.next_down() };
        }
        panic!("no f32 distance gives q = {q}")
    }

    /// Wheels on a speed kernel at a table's own speed are that table's
    /// [`Coupling`](crate::Coupling) bit for bit (same prefill, same rail terms).
    #[test]
    fn coupled_at_a_table_speed_it_is_that_tables_coupling_bit_for_bit() {
        use crate::{Coupling, SpeedCoupling, Wheel};
        let bytes = three_tables();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let schedule = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Nearest);
        let wheel = Wheel {
            unsprung_mass_kg: 600.0,
            static_load_n: 75e3,
            hertz_n_per_m1_5: 9.4e10,
        };
        let rough = |n: usize, k: usize| 2e-5 * ((n as f32) * 0.05 + k as f32).sin();
        for kernel in &kernels {
            let travelled = travelled_for(&schedule, kernel.table().phase_step());
            let mut fixed = State::<2, 12, 2>::new(kernel).unwrap();
            let mut moving = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
            let mut c = Coupling::new(*kernel, fixed.view(), [wheel; 2], [0.0; 2]).unwrap();
            let mut sc =
                SpeedCoupling::new(schedule, moving.view(), [wheel; 2], [0.0; 2], travelled)
                    .unwrap();
            assert_eq!(c.wheel_displacement_m(), sc.wheel_displacement_m());
            for n in 0..200 {
                let r = [rough(n, 0), rough(n, 1)];
                let a = c.step(r).unwrap();
                let (b, _) = sc.step(r, travelled).unwrap();
                assert_eq!(a, b, "step {n}");
            }
        }
    }

    /// Along a varying speed, `rail_terms` then `advance` is `step`: the
    /// output `history + instant · P` equals the step's (to f32 rounding),
    /// with every blend, and the two states stay identical.
    #[test]
    fn rail_terms_and_advance_are_a_step_along_a_ramp() {
        let bytes = three_tables();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        for blend in [
            SpeedBlend::Nearest,
            SpeedBlend::Reference,
            SpeedBlend::Interpolated,
        ] {
            let schedule = SpeedKernel::new(&kernels).unwrap().with_blend(blend);
            let mut stepped = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
            let mut split = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
            for n in 0..300 {
                // 10 -> 30 m/s over the run, 0.1 ms ticks; a standstill tick at n = 50
                let v = if n == 50 {
                    0.0
                } else {
                    10.0 + 20.0 * n as f32 / 300.0
                };
                let travelled = v * 1e-4;
                let loads = [(n as f32 * 0.37).sin() * 1e4, 5e3];
                let (w, _) = stepped.step(&schedule, loads, travelled).unwrap();
                let mut view = split.view();
                let (mut h, mut a) = ([0.0f32; 2], [0.0f32; 4]);
                schedule
                    .rail_terms(&mut view, travelled, &mut h, &mut a)
                    .unwrap();
                for k in 0..2 {
                    let wk = h[k] + a[2 * k] * loads[0] + a[2 * k + 1] * loads[1];
                    let scale = w[k].abs().max(1e-6);
                    assert!(
                        (wk - w[k]).abs() <= 1e-5 * scale,
                        "{blend:?} step {n}, load {k}: {wk} vs {}",
                        w[k]
                    );
                }
                schedule.advance(&mut view, &loads, travelled).unwrap();
                assert_eq!(split.cursor(), stepped.cursor(), "step {n}");
                assert_eq!(split.heads, stepped.heads, "step {n}");
            }
        }
    }

    /// A prefilled state is the steady state: both bracket tails are warm
    /// from the first step, so `Reference` blends at once, and the output of a
    /// constant load stays what it was.
    #[test]
    fn prefilled_tails_are_warm_from_the_first_step() {
        let bytes = three_tables();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let schedule = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Reference);
        let mut state = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
        let loads = [1e4, 2e4];
        schedule.prefill(&mut state.view(), &loads, 1.5e-3).unwrap();
        let (w0, step) = state.step(&schedule, loads, 1.5e-3).unwrap();
        assert!(step.tail_warm && !step.standstill, "{step:?}");
        for _ in 0..50 {
            let (w, step) = state.step(&schedule, loads, 1.5e-3).unwrap();
            assert!(step.tail_warm);
            for (a, b) in w.iter().zip(&w0) {
                // the phase moves on, the static deflection of a constant load hardly
                assert!((a - b).abs() <= 0.5 * b.abs(), "{w:?} vs {w0:?}");
            }
        }
    }

    /// `prefill` refuses what `step` refuses and then leaves the state as it was.
    #[test]
    fn prefill_refusals_leave_the_state() {
        let bytes = three_tables();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let schedule = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Nearest);
        let mut state = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
        state.step(&schedule, [1e4, 1e4], 1.5e-3).unwrap();
        let before = state.clone();
        let mut view = state.view();
        for (loads, travelled) in [
            ([f32::NAN, 0.0], 1.5e-3),
            ([1.0, 1.0], 5e-3),
            ([1.0, 1.0], -1.0),
        ] {
            assert!(schedule.prefill(&mut view, &loads, travelled).is_err());
        }
        assert_eq!(state.cursor(), before.cursor());
    }

    #[test]
    fn at_a_table_speed_it_is_that_tables_kernel_bit_for_bit() {
        let bytes = three_tables();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let schedule = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Nearest);
        for (s, kernel) in kernels.iter().enumerate() {
            let travelled = travelled_for(&schedule, kernel.table().phase_step());
            let mut fixed = State::<2, 12, 2>::new(kernel).unwrap();
            let mut moving = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
            for n in 0..200 {
                let loads = [
                    (n as f32 * 0.37).sin() * 1e4,
                    5e3 + (n as f32 * 0.11).cos() * 1e3,
                ];
                let w_fixed = fixed.step(kernel, loads).unwrap();
                let (w, step) = moving.step(&schedule, loads, travelled).unwrap();
                assert_eq!(step.table_index, s);
                assert_eq!(w, w_fixed, "speed {s}, step {n}");
            }
        }
    }

    #[test]
    fn blended_halfway_is_the_mean_and_switching_warms_up() {
        let bytes = three_tables();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let schedule = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Nearest);
        let linear = schedule.with_blend(SpeedBlend::Reference);
        let mut s = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
        let mut l = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
        // 12 m/s: near 10; both bracket tables warm from the start
        let x12 = 1.2e-3;
        let memory = tables[2].memory_lags() - tables[2].n_lags();
        for _ in 0..memory + 10 {
            let (_, step) = s.step(&schedule, [1e4, 2e4], x12).unwrap();
            assert_eq!(
                step,
                SpeedStep {
                    table_index: 0,
                    tail_warm: true,
                    standstill: false
                }
            );
            l.step(&linear, [1e4, 2e4], x12).unwrap();
        }
        // 28 m/s: bracket (20, 30); table 2 enters cold, so table 1 is used until it warms
        let x28 = 2.8e-3;
        let (_, step) = s.step(&schedule, [1e4, 2e4], x28).unwrap();
        assert_eq!((step.table_index, step.tail_warm), (1, true));
        assert_eq!(s.cursor().slot_tables().iter().flatten().count(), 2);
        let mut switched_at = None;
        for n in 1..memory + 5 {
            let (_, step) = s.step(&schedule, [1e4, 2e4], x28).unwrap();
            if step.table_index == 2 {
                switched_at.get_or_insert(n);
                assert!(step.tail_warm);
            }
        }
        assert_eq!(switched_at, Some(memory)); // after the table's own memory, not before
        // the linear blend halfway between two tables with equal histories is their mean
        let x15 = 1.5e-3;
        let mut l2 = l.clone();
        let (w, _) = l2.step(&linear, [1e4, 2e4], x15).unwrap();
        let x10 = travelled_for(&schedule, kernels[0].table().phase_step());
        let x20 = travelled_for(&schedule, kernels[1].table().phase_step());
        let (w10, _) = l.clone().step(&schedule, [1e4, 2e4], x10).unwrap();
        let (w20, _) = l.clone().step(&schedule, [1e4, 2e4], x20).unwrap();
        for k in 0..2 {
            let mean = 0.5 * (w10[k] + w20[k]);
            assert!(
                (w[k] - mean).abs() <= 1e-5 * mean.abs(),
                "{} vs {mean}",
                w[k]
            );
        }
    }

    /// With `with_tail_warmup(f)` a tail entering the bracket is used once
    /// it has run ⌈f·memory⌉ steps, and `Reference` blends from then on.
    #[test]
    fn a_shorter_warmup_uses_the_entering_tail_sooner() {
        let bytes = three_tables();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let memory = tables[2].memory_lags() - tables[2].n_lags();
        for fraction in [1.0f32, 0.5, 0.25, 0.0] {
            let schedule = SpeedKernel::new(&kernels)
                .unwrap()
                .with_tail_warmup(fraction);
            let expected = (memory as f64 * f64::from(fraction)).ceil() as usize;
            let mut s = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
            for _ in 0..memory + 10 {
                s.step(&schedule, [1e4, 2e4], 1.2e-3).unwrap();
            }
            // 28 m/s: table 2 enters the bracket (20, 30) with an empty tail
            let mut switched_at = None;
            for n in 0..memory + 5 {
                let (_, step) = s.step(&schedule, [1e4, 2e4], 2.8e-3).unwrap();
                if step.table_index == 2 {
                    switched_at.get_or_insert(n);
                }
            }
            assert_eq!(switched_at, Some(expected), "fraction {fraction}");
        }
    }

    #[test]
    fn errors_leave_the_state_unchanged_and_standstill_is_static() {
        let (a, b) = (
            AlignedBuf::new(&table(10.0, 1.0)),
            AlignedBuf::new(&table(20.0, 1.3)),
        );
        let tables: Vec<Table> = [&a, &b]
            .iter()
            .map(|t| Table::from_bytes(t.as_slice()).unwrap())
            .collect();
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let schedule = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Nearest);
        let mut s = SpeedState::<2, 12, 2, C>::new(&schedule).unwrap();
        for _ in 0..50 {
            s.step(&schedule, [1e4, 2e4], 1.5e-3).unwrap();
        }
        let before = s.clone();
        for (loads, x) in [
            ([f32::NAN, 0.0], 1.5e-3),
            ([1.0, 0.0], -1e-3),
            ([1.0, 0.0], f32::INFINITY),
            ([1.0, 0.0], 0.5e-3),
            ([1.0, 0.0], 2.1e-3),
        ] {
            assert!(s.step(&schedule, loads, x).is_err());
            assert_eq!(s.cursor(), before.cursor());
            assert_eq!(s.ring, before.ring);
            assert_eq!(s.tails, before.tails);
        }
        let e = s.step(&schedule, [1.0, 0.0], 2.1e-3).err();
        assert_eq!(
            e,
            Some(KernelError::SpeedOutOfRange {
                speed_mm_per_s: 21_000,
                min_mm_per_s: 10_000,
                max_mm_per_s: 20_000
            })
        );
        // A stopped train: the static response of the lowest-speed table,
        // constant while it stands (phase kept), the history still running.
        let k0 = &kernels[0];
        let phase = s.cursor().cursor().phase_q32();
        let (w1, step) = s.step(&schedule, [1e4, 2e4], 0.0).unwrap();
        assert!(step.standstill);
        let (w2, _) = s.step(&schedule, [1e4, 2e4], 0.0).unwrap();
        assert_eq!(w1, w2);
        assert_eq!(s.cursor().cursor().phase_q32(), phase);
        for k in 0..2 {
            assert_eq!(w1[k], k0.static_response_at(phase, &[1e4, 2e4], k));
        }
        // the static response is the limit of a long constant load on a fixed-phase kernel
        let mut fixed = State::<2, 12, 2>::new(k0).unwrap();
        fixed.prefill(k0, [1e4, 2e4]).unwrap();
        let h = fixed.history(k0).unwrap();
        let lag0 = fixed.instant(k0).unwrap();
        for k in 0..2 {
            let expected = h[k] + lag0[k][0] * 1e4 + lag0[k][1] * 2e4;
            let got = k0.static_response_at(0, &[1e4, 2e4], k);
            assert!(
                (got - expected).abs() <= 1e-5 * expected.abs(),
                "{got} vs {expected}"
            );
        }
    }

    /// At a table's own speed in the bracket above it (g = 0, the table the
    /// full one) the cached heads are that table's rows copied exactly, its
    /// tail is the one `Nearest` uses and the other table's low modes hold
    /// zeros: the same output bit for bit.
    #[test]
    fn interpolated_at_a_table_speed_is_nearest_bit_for_bit() {
        let bytes = three_tables();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let nearest = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Nearest);
        let head = nearest.with_blend(SpeedBlend::Interpolated);
        // the top table (30 m/s) is the upper one of its bracket: not the full one
        for (s, kernel) in kernels.iter().enumerate().take(2) {
            let travelled = travelled_for(&nearest, kernel.table().phase_step());
            let mut a = SpeedState::<2, 12, 2, C>::new(&nearest).unwrap();
            let mut b = SpeedState::<2, 12, 2, C>::new(&head).unwrap();
            if s == 1 {
                // also from a prefilled history (the cache is primed at the first step)
                nearest
                    .prefill(&mut a.view(), &[3e4, 1e4], travelled)
                    .unwrap();
                head.prefill(&mut b.view(), &[3e4, 1e4], travelled).unwrap();
            }
            // 1200 steps: more than two turns of the P = 4 phases at 10 m/s
            for n in 0..1200 {
                let loads = [
                    (n as f32 * 0.37).sin() * 1e4,
                    5e3 + (n as f32 * 0.11).cos() * 1e3,
                ];
                let (w_a, step_a) = a.step(&nearest, loads, travelled).unwrap();
                let (w_b, step_b) = b.step(&head, loads, travelled).unwrap();
                assert_eq!(step_a, step_b, "speed {s}, step {n}");
                assert_eq!(step_b.table_index, s);
                assert_eq!(w_a, w_b, "speed {s}, step {n}");
            }
        }
    }

    /// Tables at 10, 20, 30 m/s with three modes in increasing frequency
    /// (arg z = 0, 0.22, 0.86 rad: 0, 348 and 1372 Hz at dt = 0.1 ms), the
    /// same poles in each; the two low modes' coefficients differ between
    /// the tables, the high mode's only if `high_differs`; no coefficient
    /// depends on the phase (so the split blend's nearer phase row for the
    /// other table is exact).
    fn split_tables(high_differs: bool) -> Vec<AlignedBuf> {
        let poles = std::vec![[0.5, 0.0], [0.9, 0.2], [0.6, 0.7]];
        [10.0, 20.0, 30.0]
            .iter()
            .zip(SEEDS)
            .map(|(&v, seed)| {
                let rows = 4 * 2 * 2;
                let coefficients = (0..rows * 6)
                    .map(|j| {
                        let (r, c) = ((j / 6) % 4, j % 6);
                        // column c: a_0, a_1, a_2, b_0, b_1, b_2
                        let s = if c % 3 == 2 && !high_differs {
                            1.0
                        } else {
                            seed
                        };
                        1e-10 * ((r as f64 + 0.3 * c as f64 + 1.0) * s).sin()
                    })
                    .collect();
                let spec = Spec {
                    n: 2,
                    p: 4,
                    l: 6,
                    speed: v,
                    storage: Storage::F32,
                    modes: Some((poles.clone(), coefficients)),
                    ..Spec::default()
                };
                AlignedBuf::new(&encode(&spec, &head_weights(seed)))
            })
            .collect()
    }

    /// Split between the second and third mode (800 Hz): the other table
    /// runs two modes; with the high mode the same in every table the split
    /// output is `Reference`'s (to rounding), with it different it is
    /// not; with the split at the Nyquist frequency it is `Reference`'s
    /// whatever the high mode; at 0 Hz only the real mode is blended.
    #[test]
    fn interpolated_blends_the_modes_below_the_split() {
        let run = |high_differs: bool, split_hz: f32, other: SpeedBlend| {
            let bytes = split_tables(high_differs);
            let tables = views(&bytes);
            let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
            let base = SpeedKernel::new(&kernels)
                .unwrap()
                .with_blend(SpeedBlend::Nearest);
            let low = base
                .with_blend(SpeedBlend::Interpolated)
                .with_tail_split_hz(split_hz);
            let reference = base.with_blend(other);
            let mut a = SpeedState::<2, 12, 3, C>::new(&low).unwrap();
            let mut b = SpeedState::<2, 12, 3, C>::new(&reference).unwrap();
            let (mut worst, mut size) = (0.0f32, 0.0f32);
            for n in 0..600 {
                let loads = [(n as f32 * 0.37).sin() * 1e4, 5e3];
                let (w_a, _) = a.step(&low, loads, 1.4e-3).unwrap();
                let (w_b, _) = b.step(&reference, loads, 1.4e-3).unwrap();
                for k in 0..2 {
                    size = size.max(w_b[k].abs());
                    worst = worst.max((w_a[k] - w_b[k]).abs());
                }
            }
            let c = a.cursor();
            let (full, other_slot) = (usize::from(c.full_slot), 1 - usize::from(c.full_slot));
            assert_eq!(
                c.slot_tables()[full],
                Some(0),
                "the lower table is the full one"
            );
            // the other table's modes above the split never ran
            let (m, slot) = (3, &a.tails[other_slot]);
            let ran = |mode: usize| (0..2).any(|i| slot[i][0][mode] != 0.0);
            let low_modes = usize::from(c.low_modes[other_slot]);
            assert!(
                (0..low_modes).all(ran) && !(low_modes..m).any(ran),
                "{slot:?}"
            );
            (worst / size, low_modes)
        };
        let (same, low) = run(false, 800.0, SpeedBlend::Reference);
        assert_eq!(low, 2);
        assert!(same < 1e-5, "high mode shared: {same:e}");
        let (differs, _) = run(true, 800.0, SpeedBlend::Reference);
        assert!(differs > 1e-4, "high mode differs: {differs:e}");
        let (all, low) = run(true, 1e9, SpeedBlend::Reference);
        assert_eq!(low, 3);
        assert!(all < 1e-5, "split at Nyquist: {all:e}");
        let (none, low) = run(true, 0.0, SpeedBlend::Interpolated);
        assert_eq!(low, 1, "arg z = 0 is at the split of 0 Hz");
        assert!(none > 0.0, "the real mode still blends");
    }

    /// The split blend on `kernels` with the split at 800 Hz (between the
    /// second and third pole of [`split_tables`]).
    fn split_at_800_hz<'k, 't>(kernels: &'k [Kernel<'t>]) -> SpeedKernel<'k, 't> {
        SpeedKernel::new(kernels)
            .unwrap()
            .with_blend(SpeedBlend::Interpolated)
            .with_tail_split_hz(800.0)
    }

    /// Along a ramp inside one bracket each sample enters the low modes with
    /// the weights of the speed at that step, and the other table's low
    /// modes are read at the nearer phase row: tables with the same heads
    /// (phase-independent), the same poles and the same high mode, the tail
    /// coefficients varying with the phase. With S¹ = Σ_t z^{n−1−t} x_t and
    /// Sᵍ = Σ_t z^{n−1−t} g_t x_t per load and mode (g_t the upper table's
    /// speed weight at step t, x_t the sample leaving the head), the split
    /// output less the lower (full) table's constant-speed one is
    /// `Σ_low [c_A(φ)·(S¹ − Sᵍ) + c_B(p_near)·Sᵍ] + Σ_high c_A(φ)·S¹ − Σ c_A(φ_c)·S¹`,
    /// c_A(φ) interpolated in phase, φ_c the constant kernel's phase —
    /// summed here directly, in f64. Weighting the outputs instead, or
    /// interpolating the other table's rows in phase, is measurably different.
    #[test]
    fn interpolated_weights_each_sample_by_the_speed_it_entered_at() {
        let poles = [[0.5f32, 0.0], [0.9, 0.2], [0.6, 0.7]];
        let (n, h, p) = (2usize, 6usize, 4usize);
        // column c of row (ph, k, i): a_0, a_1, a_2, b_0, b_1, b_2; mode 2 the same in both
        let coefficient = |seed: f64, ph: usize, k: usize, i: usize, c: usize| {
            let s = if c % 3 == 2 { 1.0 } else { seed };
            1e-10 * ((2 * k + i) as f64 + 0.7 * c as f64 + s + 0.9 * ph as f64).sin()
        };
        let heads: Vec<f64> = (0..p * n * n * h)
            .map(|j| 1e-9 * (0.4 + 0.1 * ((j % (n * n * h)) as f64).cos()))
            .collect();
        let seeds = [1.0, 2.6];
        let bytes: Vec<AlignedBuf> = [10.0, 20.0]
            .iter()
            .zip(seeds)
            .map(|(&speed, seed)| {
                let rows = (0..p * n * n).flat_map(|r| {
                    let (ph, k, i) = (r / (n * n), (r / n) % n, r % n);
                    (0..6).map(move |c| coefficient(seed, ph, k, i, c))
                });
                let spec = Spec {
                    n,
                    p,
                    l: h,
                    speed,
                    storage: Storage::F32,
                    modes: Some((poles.to_vec(), rows.collect())),
                    ..Spec::default()
                };
                AlignedBuf::new(&encode(&spec, &heads))
            })
            .collect();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let schedule = split_at_800_hz(&kernels);
        let mut split = SpeedState::<2, 12, 3, C>::new(&schedule).unwrap();
        let mut constant = State::<2, 12, 3>::new(&kernels[0]).unwrap();
        let steps = 300;
        let loads = |t: usize| {
            [
                (t as f64 * 0.37).sin() * 1e4,
                5e3 + 2e3 * (t as f64 * 0.11).cos(),
            ]
        };
        let z = poles.map(|[re, im]| (f64::from(re), f64::from(im)));
        // table `seed`'s term (a·Re s + b·Im s) of mode m, rows (k, i) at phase q
        let interpolated =
            |seed: f64, q: u32, k: usize, i: usize, m: usize, (sr, si): (f64, f64)| {
                let x = f64::from(q) / 2f64.powi(32) * p as f64;
                let (p0, f) = (x.floor() as usize, x.fract());
                let c = |ph: usize, col: usize| coefficient(seed, ph % p, k, i, col);
                let term = |ph: usize| c(ph, m) * sr + c(ph, m + 3) * si;
                (
                    (1.0 - f) * term(p0) + f * term(p0 + 1),
                    term(if f < 0.5 { p0 } else { p0 + 1 }),
                )
            };
        // S¹ and Sᵍ per load and mode
        let (mut plain, mut weighted) = ([[(0.0f64, 0.0f64); 3]; 2], [[(0.0f64, 0.0f64); 3]; 2]);
        let (mut worst, mut size, mut apart, mut rows_apart) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for t in 0..steps {
            let v = 11.0 + 8.0 * t as f64 / steps as f64;
            let g = (v - 10.0) / 10.0;
            let p_t = loads(t);
            let (q, q_c) = (split.cursor().cursor().phase_q32(), constant.phase_q32());
            let (w_split, _) = split
                .step(&schedule, p_t.map(|x| x as f32), (v * 1e-4) as f32)
                .unwrap();
            let w_constant = constant.step(&kernels[0], p_t.map(|x| x as f32)).unwrap();
            for k in 0..n {
                let (mut expected, mut output, mut both) = (0.0, 0.0, 0.0);
                for i in 0..n {
                    for m in 0..3 {
                        let (s1, sg) = (plain[i][m], weighted[i][m]);
                        let a = |s| interpolated(seeds[0], q, k, i, m, s).0;
                        let (b_interp, b_near) = interpolated(seeds[1], q, k, i, m, sg);
                        let a_c = interpolated(seeds[0], q_c, k, i, m, s1).0;
                        if m < 2 {
                            let full = a(s1) - a(sg);
                            expected += full + b_near;
                            both += full + b_interp;
                            let b_plain = interpolated(seeds[1], q, k, i, m, s1).1;
                            output += (1.0 - g) * a(s1) + g * b_plain;
                        } else {
                            expected += a(s1);
                            both += a(s1);
                            output += a(s1);
                        }
                        expected -= a_c;
                        both -= a_c;
                        output -= a_c;
                    }
                }
                let found = f64::from(w_split[k]) - f64::from(w_constant[k]);
                worst = worst.max((found - expected).abs());
                apart = apart.max((output - expected).abs());
                rows_apart = rows_apart.max((both - expected).abs());
                size = size.max(f64::from(w_constant[k]).abs());
            }
            // the sample leaving the head at step t: the load of step t − (H − 1)
            let x = if t + 1 >= h {
                loads(t + 1 - h)
            } else {
                [0.0; 2]
            };
            for i in 0..n {
                for (m, &(zr, zi)) in z.iter().enumerate() {
                    for (s, w) in [(&mut weighted[i][m], g), (&mut plain[i][m], 1.0)] {
                        *s = (zr * s.0 - zi * s.1 + w * x[i], zr * s.1 + zi * s.0);
                    }
                }
            }
        }
        // measured: 6.2e-12 of 3.9e-5; output weighting 2.0e-7, interpolated rows 1.5e-6 off
        assert!(worst <= 1e-5 * size, "split blend: {worst:e} of {size:e}");
        assert!(
            apart >= 1e-3 * size,
            "output weighting differs by {apart:e} only"
        );
        assert!(
            rows_apart >= 1e-3 * size,
            "interpolated rows differ by {rows_apart:e} only"
        );
    }

    /// A prefill puts the split blend's low modes in their steady state
    /// times their table's speed weight (the full table's w, the other's
    /// 1 − w; the other's high modes empty): with the high mode shared by
    /// the tables its steady output is `Reference`'s.
    #[test]
    fn prefilled_split_tails_carry_their_speed_weights() {
        let bytes = split_tables(false);
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let split = split_at_800_hz(&kernels);
        let cached = split.with_blend(SpeedBlend::Reference);
        let (loads, x14) = ([1e4, 2e4], 1.4e-3); // 14 m/s: g = 0.4 in (10, 20)
        let mut a = SpeedState::<2, 12, 3, C>::new(&split).unwrap();
        let mut b = SpeedState::<2, 12, 3, C>::new(&cached).unwrap();
        split.prefill(&mut a.view(), &loads, x14).unwrap();
        cached.prefill(&mut b.view(), &loads, x14).unwrap();
        let c = a.cursor();
        let full = usize::from(c.full_slot);
        assert_eq!(c.slot_tables()[full], Some(0));
        for (slot, table, w) in [(full, 0, 0.6f32), (1 - full, 1, 0.4)] {
            let mut steady = [0.0f32; 2 * 2 * 3]; // per load [Re s | Im s], 3 modes
            kernels[table].prefill_tails(&mut steady, 3, &loads);
            let low = usize::from(c.low_modes[slot]);
            assert_eq!(low, 2);
            for (load, steady) in a.tails[slot].iter().zip(steady.chunks_exact(6)) {
                for (part, steady) in load.iter().zip(steady.chunks_exact(3)) {
                    for (m, (&s, &e)) in part.iter().zip(steady).enumerate() {
                        let expected = match (m < low, slot == full) {
                            (true, _) => w * e,
                            (false, true) => e,
                            (false, false) => 0.0,
                        };
                        let tolerance = 1e-6 * e.abs();
                        assert!(
                            (s - expected).abs() <= tolerance,
                            "slot {slot} mode {m}: {s} vs {expected}"
                        );
                    }
                }
            }
        }
        for n in 0..20 {
            let (w_a, _) = a.step(&split, loads, x14).unwrap();
            let (w_b, _) = b.step(&cached, loads, x14).unwrap();
            for (x, y) in w_a.iter().zip(&w_b) {
                assert!(
                    (x - y).abs() <= 1e-5 * y.abs(),
                    "step {n}: {w_a:?} vs {w_b:?}"
                );
            }
        }
    }

    /// Through a node the full table stays while it is in the bracket; when
    /// the bracket moves past it the other table becomes the full one, its
    /// modes above the split empty at that step.
    #[test]
    fn interpolated_hands_the_full_tail_on_at_a_node() {
        let bytes = split_tables(true);
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let schedule = split_at_800_hz(&kernels);
        let mut state = SpeedState::<2, 12, 3, C>::new(&schedule).unwrap();
        let full_table = |s: &SpeedState<2, 12, 3, C>| {
            let c = s.cursor();
            c.slot_tables()[usize::from(c.full_slot)]
        };
        let mut handed = 0;
        for n in 0..400 {
            // 12 -> 28 m/s: the bracket moves from (10, 20) to (20, 30) at 20 m/s
            let v = 12.0 + 16.0 * n as f32 / 400.0;
            let before = state.cursor().slot_tables();
            let loads = [(n as f32 * 0.37).sin() * 1e4, 5e3];
            let mut view = state.view();
            let (mut h, mut a) = ([0.0f32; 2], [0.0f32; 4]);
            schedule
                .rail_terms(&mut view, v * 1e-4, &mut h, &mut a)
                .unwrap();
            let now = state.cursor().slot_tables();
            let full = usize::from(state.cursor().full_slot);
            if !now.contains(&Some(2)) {
                assert!(v < 20.1, "step {n}");
                assert_eq!(full_table(&state), Some(0), "step {n}");
            } else {
                assert!(v > 19.9, "step {n}");
                assert_eq!(full_table(&state), Some(1), "step {n}");
                if before != now {
                    handed += 1;
                    // handed on: table 1 ran its low modes only until now
                    let slot = &state.tails[full];
                    assert!((0..2).all(|i| slot[i][0][2] == 0.0 && slot[i][1][2] == 0.0));
                    assert!((0..2).any(|i| slot[i][0][0] != 0.0));
                }
            }
            schedule
                .advance(&mut state.view(), &loads, v * 1e-4)
                .unwrap();
        }
        assert_eq!(handed, 1, "one hand-over at 20 m/s");
    }

    /// Without tails (M = 0) `Interpolated` differs from `Reference` only by the
    /// age of its cached weights and by rounding. Each weight is re-blended
    /// once every `head_refresh_steps` steps, so it is at most that (+ 1 step)
    /// old; along a ramp of a m/s per step its speed lags by at most a·age,
    /// and each weight is off by at most that times its slope
    /// |W_{s+1} − W_s| / (V_{s+1} − V_s).
    #[test]
    fn interpolated_follows_linear_within_the_freshness_of_its_rows() {
        let bytes = tables_without_tails([10.0, 20.0, 30.0]);
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let linear = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Reference);
        let head = linear.with_blend(SpeedBlend::Interpolated);
        let (n_steps, v0, v1) = (3000, 10.0f64, 30.0f64);
        let accel_per_step = (v1 - v0) / n_steps as f64;
        let chunk = head.head_weights_per_step();
        assert_eq!(chunk, 1); // 96 weights, 60 ms = 600 steps of 0.1 ms
        assert_eq!(head.head_refresh_steps(), C); // H = 6 steps a row
        let dv_max = accel_per_step * (head.head_refresh_steps() as f64 + 1.0);
        let dt = 1e-4;
        // slope[p][k][i][l]: the largest |ΔW|/ΔV over the two brackets (s/m·m/N)
        let w: Vec<Vec<f64>> = SEEDS
            .iter()
            .map(|&seed| {
                head_weights(seed)
                    .iter()
                    .map(|&x| x as f32 as f64)
                    .collect()
            })
            .collect();
        let slope: Vec<f64> = (0..w[0].len())
            .map(|j| ((w[1][j] - w[0][j]).abs().max((w[2][j] - w[1][j]).abs())) / 10.0)
            .collect();
        let mut a = SpeedState::<2, 12, 0, C>::new(&linear).unwrap();
        let mut b = SpeedState::<2, 12, 0, C>::new(&head).unwrap();
        let mut past: Vec<[f32; 2]> = Vec::new(); // newest first
        let (mut worst, mut seen) = (0.0f64, 0.0f64);
        for n in 0..n_steps {
            let v = v0 + accel_per_step * n as f64;
            let travelled = (v * dt) as f32;
            let loads = [(n as f32 * 0.37).sin() * 1e4, 5e3];
            past.insert(0, loads);
            past.truncate(6);
            let (p0, p1, _) = kernels[0].phase_rows(a.cursor().cursor().phase_q32());
            let (w_a, _) = a.step(&linear, loads, travelled).unwrap();
            let (w_b, _) = b.step(&head, loads, travelled).unwrap();
            for k in 0..2 {
                // Σ_i Σ_l slope·|x| over both stored phases, and Σ|W||x| for rounding
                let (mut lag, mut size) = (0.0, 0.0);
                for (l, x) in past.iter().enumerate() {
                    for i in 0..2 {
                        let x = x[i].abs() as f64;
                        let j = |p: usize| ((p * 2 + k) * 2 + i) * 6 + l;
                        lag += slope[j(p0)].max(slope[j(p1)]) * x;
                        size += w
                            .iter()
                            .map(|w| w[j(p0)].abs().max(w[j(p1)].abs()))
                            .fold(0.0, f64::max)
                            * x;
                    }
                }
                let bound = dv_max * lag + 1e-5 * size;
                let err = (w_a[k] as f64 - w_b[k] as f64).abs();
                assert!(err <= bound, "step {n}, load {k}: {err:e} > {bound:e}");
                worst = worst.max(err / bound);
                seen = seen.max(err);
            }
        }
        // the rows do lag: far above rounding, yet inside the bound
        assert!(seen > 1e-9, "largest difference {seen:e}");
        std::println!("Interpolated vs Reference: worst err/bound {worst:.3}, largest {seen:e} m");
    }

    /// Every moving step re-blends exactly `head_weights_per_step` weights
    /// (the offset moves on by that, mod P·N·N·H), through jumps of speed
    /// within the set; a first step (fresh, after `reset`, or after another
    /// blend ran on the same storage) blends the whole cache once, after
    /// which the output is `Reference`'s to rounding (M = 0: no tail to differ);
    /// a standstill blends nothing and moving off does not prime again.
    #[test]
    fn interpolated_blends_a_fixed_chunk_per_step_and_primes_once() {
        let bytes = tables_without_tails([100.0, 200.0, 300.0]);
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let linear = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Reference);
        let head = linear
            .with_blend(SpeedBlend::Interpolated)
            .with_head_refresh_steps(16);
        let chunk = head.head_weights_per_step();
        assert_eq!(chunk, 6); // ⌈96 / 16⌉
        let mut b = SpeedState::<2, 12, 0, C>::new(&head).unwrap();
        let mut a = SpeedState::<2, 12, 0, C>::new(&linear).unwrap();
        // left at an arbitrary phase by another blend on the same storage
        for n in 0..37 {
            let loads = [(n as f32).sin() * 1e4, 5e3];
            a.step(&linear, loads, 1.7e-2).unwrap();
            b.step(&linear, loads, 1.7e-2).unwrap();
        }
        assert_eq!(b.cursor().heads_blended, 0);
        let speeds = |n: usize| match (n / 50) % 4 {
            0 => 3.0e-2, // 300 m/s (the top), then jumps
            1 => 1.0e-2,
            2 => 2.45e-2,
            _ => 1.5e-2,
        };
        for round in 0..2 {
            let mut offset = 0;
            for n in 0..400 {
                let travelled = speeds(n);
                let loads = [(n as f32 * 0.37).sin() * 1e4, 5e3];
                let before = *b.cursor();
                let (w_a, _) = a.step(&linear, loads, travelled).unwrap();
                let (w_b, _) = b.step(&head, loads, travelled).unwrap();
                let blended = b.cursor().heads_blended - before.heads_blended;
                assert!(b.cursor().heads_primed());
                offset = (offset + chunk) % C;
                assert_eq!(b.cursor().head_offset(), offset, "step {n}");
                if n == 0 {
                    // the prime, then the step's own chunk
                    assert_eq!(blended, (C + chunk) as u64, "round {round}");
                    for k in 0..2 {
                        let scale = w_a[k].abs().max(1e-6);
                        assert!(
                            (w_a[k] - w_b[k]).abs() <= 1e-5 * scale,
                            "{w_a:?} vs {w_b:?}"
                        );
                    }
                } else {
                    assert_eq!(blended, chunk as u64, "round {round}, step {n}");
                }
            }
            // back to an unloaded track at phase 0: the next step primes again
            b.view().reset();
            a.view().reset();
            assert!(!b.cursor().heads_primed());
        }
        // a stop (a crawl taken as standstill) blends nothing; moving off
        // goes on with the chunk
        let crawl = head.with_standstill_below(50.0);
        b.step(&crawl, [1e4, 5e3], 1.5e-2).unwrap(); // primes after the reset
        let before = b.cursor().heads_blended;
        for _ in 0..100 {
            b.step(&crawl, [1e4, 5e3], 4e-3).unwrap(); // 40 m/s: a standstill here
        }
        assert_eq!(b.cursor().heads_blended, before);
        b.step(&crawl, [1e4, 5e3], 1.5e-2).unwrap();
        assert_eq!(b.cursor().heads_blended - before, chunk as u64);
    }

    /// A chunk shorter than a row of the head cache ends at most at the
    /// row's end, so a step never blends across two rows' i16 scales: with
    /// H = 7 lags and 4 weights a step each row takes a run of 4 and one of
    /// 3, and the cache renews in 2·P·N·N steps.
    #[test]
    fn a_short_chunk_stays_within_its_row() {
        let (n, p, h) = (2, 2, 7);
        let bytes: Vec<AlignedBuf> = [10.0, 20.0]
            .iter()
            .zip(SEEDS)
            .map(|(&speed, seed)| {
                let heads: Vec<f64> = (0..p * n * n * h)
                    .map(|j| 1e-9 * (0.3 + (j as f64 * 0.7 * seed).cos()))
                    .collect();
                let spec = Spec {
                    n,
                    p,
                    l: h,
                    speed,
                    storage: Storage::I16,
                    ..Spec::default()
                };
                AlignedBuf::new(&encode(&spec, &heads))
            })
            .collect();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let rows = p * n * n;
        let head = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Interpolated)
            .with_head_refresh_steps(2 * rows as u32);
        assert_eq!(head.head_weights_per_step(), 4);
        assert_eq!(head.head_refresh_steps(), 2 * rows);
        let mut state = SpeedState::<2, 14, 0, 56>::new(&head).unwrap();
        state.step(&head, [1e4, 5e3], 1.5e-3).unwrap(); // primes, then one chunk
        let mut offset = 4;
        assert_eq!(state.cursor().head_offset(), offset);
        for step in 0..4 * rows {
            let before = state.cursor().heads_blended;
            state.step(&head, [1e4, 5e3], 1.5e-3).unwrap();
            let blended = (state.cursor().heads_blended - before) as usize;
            let run = 4.min(h - offset % h);
            assert_eq!(blended, run, "step {step} at {offset}");
            offset = (offset + run) % (rows * h);
            assert_eq!(state.cursor().head_offset(), offset, "step {step}");
        }
    }

    /// `Interpolated` without a head cache (or with one of another length) is
    /// refused and the state kept.
    #[test]
    fn interpolated_refuses_a_missing_cache() {
        let bytes = three_tables();
        let tables = views(&bytes);
        let kernels: Vec<Kernel> = tables.iter().map(Kernel::new).collect();
        let head = SpeedKernel::new(&kernels)
            .unwrap()
            .with_blend(SpeedBlend::Interpolated);
        // storage without a cache (sized for a blend that needs none)
        let nearest = head.with_blend(SpeedBlend::Nearest);
        let mut s = SpeedState::<2, 12, 2, 0>::new(&nearest).unwrap();
        let before = s.clone();
        let missing = Some(KernelError::HeadCacheMismatch { needed: C, len: 0 });
        let mut out = [0.0f32; 2];
        let (mut h, mut inst) = ([0.0f32; 2], [0.0f32; 4]);
        let mut view = s.view();
        assert_eq!(
            head.step(&mut view, &[1e4, 0.0], 1.5e-3, &mut out).err(),
            missing
        );
        assert_eq!(
            head.rail_terms(&mut view, 1.5e-3, &mut h, &mut inst).err(),
            missing
        );
        assert_eq!(head.advance(&mut view, &[1e4, 0.0], 1.5e-3).err(), missing);
        assert_eq!(head.prefill(&mut view, &[1e4, 0.0], 1.5e-3).err(), missing);
        assert_eq!(head.prime_heads(&mut view, 1.5e-3).err(), missing);
        assert_eq!(s.cursor(), before.cursor());
        assert_eq!((s.ring, s.tails), (before.ring, before.tails));
        // a cache for H = 3 (not the set's 6) fits the view, not the schedule
        let mut small = [0.0f32; 4 * 2 * 2 * 3];
        let mut view = s.view().with_head_cache(&mut small).unwrap();
        let e = head.step(&mut view, &[1e4, 0.0], 1.5e-3, &mut out).err();
        assert_eq!(
            e,
            Some(KernelError::HeadCacheMismatch { needed: C, len: 48 })
        );
        assert!(s.view().with_head_cache(&mut [0.0; 95]).is_none());
        assert!(s.view().with_head_cache(&mut []).is_none());
        assert_eq!(s.cursor(), before.cursor());
        // Nearest and Reference need no cache
        let mut view = s.view();
        nearest
            .step(&mut view, &[1e4, 0.0], 1.5e-3, &mut out)
            .unwrap();
    }

    #[test]
    fn mismatched_kernels_are_refused() {
        let (a, b) = (
            AlignedBuf::new(&table(10.0, 1.0)),
            AlignedBuf::new(&table(20.0, 1.3)),
        );
        let other = AlignedBuf::new(&encode(
            &Spec {
                n: 2,
                p: 4,
                l: 5,
                speed: 30.0,
                ..Spec::default()
            },
            &[1e-9; 80],
        ));
        let t: Vec<Table> = [&a, &b, &other]
            .iter()
            .map(|t| Table::from_bytes(t.as_slice()).unwrap())
            .collect();
        let k: Vec<Kernel> = t.iter().map(Kernel::new).collect();
        assert_eq!(
            SpeedKernel::new(&k).err(),
            Some(KernelError::ScheduleMismatch { index: 2 })
        );
        assert_eq!(
            SpeedKernel::new(&[k[1], k[0]]).err(),
            Some(KernelError::ScheduleMismatch { index: 1 })
        );
        assert_eq!(
            SpeedKernel::new(&[k[0], k[0]]).err(),
            Some(KernelError::ScheduleMismatch { index: 1 })
        );
    }
}
