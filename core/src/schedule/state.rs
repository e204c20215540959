//! The state a speed schedule runs on: the cursor (ring, phase, the tables
//! in the two tail slots), a size-erased view of caller storage with its
//! head cache, const-generic storage for firmware and heap storage for the host.

use super::{SpeedKernel, SpeedStep};
use crate::convolution::Convolution;
use crate::error::KernelError;
use crate::kernel::{Cursor, Parts};
use crate::proven::Proven;

/// Where a speed-scheduled state stands: the kernel cursor (ring position,
/// phase, steps) and which tables the two tail slots hold.
///
/// ```
/// use railgreen_core::SpeedCursor;
/// let c = SpeedCursor::default(); // a fresh state: no table in either tail slot
/// assert_eq!((c.cursor().steps(), c.cursor().phase_q32()), (0, 0));
/// assert_eq!((c.slot_tables(), c.head_offset()), ([None, None], 0));
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SpeedCursor {
    pub(super) cursor: Cursor,
    pub(super) tables: [Option<u16>; 2],
    /// Steps each slot's tail still has to run before it has seen its
    /// table's whole memory (0: warm).
    pub(super) cold_steps: [u32; 2],
    /// Low modes (fast, or at or below the split frequency) of each slot's
    /// table ([`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated)).
    pub(super) low_modes: [u16; 2],
    /// The slot whose table runs its whole tail ([`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated)).
    pub(super) full_slot: u8,
    /// Set by [`prefill`](crate::Convolution::prefill): the ring holds a history from before
    /// step 0, so a table entering the bracket early has not seen it.
    pub(super) prefilled: bool,
    /// Whether the [`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated) cache has been blended in full.
    pub(super) heads_primed: bool,
    /// Next weight the round-robin blender writes (index into the cache).
    pub(super) head_offset: usize,
    /// Head weights blended since construction (tests count the work).
    #[cfg(test)]
    pub(super) heads_blended: u64,
}

impl SpeedCursor {
    /// The ring position, phase accumulator and step count.
    pub fn cursor(&self) -> &Cursor {
        &self.cursor
    }

    /// Speed indices of the tables whose tails the two slots hold.
    pub fn slot_tables(&self) -> [Option<usize>; 2] {
        self.tables.map(|t| t.map(usize::from))
    }

    /// Whether the [`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated) head cache holds a full blend
    /// (false after construction, a reset or a prefill until the next
    /// moving step or [`SpeedKernel::prime_heads`]).
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Kernel, SpeedBlend, SpeedState, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?; // P = 2 phases, N = 1, H = 2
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
    /// ([`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated)), wrapping at P·N·N·H.
    pub fn head_offset(&self) -> usize {
        self.head_offset
    }
}

/// Size-erased view of a speed-scheduled state in caller storage: N rings of
/// `ring_len` samples, two tail slots of N·2·`mode_capacity` values each,
/// and a [`SpeedCursor`].
///
/// ```
/// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
/// use railgreen_core::{Convolution, Kernel, SpeedBlend, SpeedCursor, SpeedKernel, SpeedStateView, TableSet};
/// let set = TableSet::from_bytes(set_bytes)?; // N = 1, H = 2, M = 1
/// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
/// // the nearer table's output needs no head cache
/// let schedule = SpeedKernel::new(&kernels)?.with_blend(SpeedBlend::Nearest);
/// let (mut ring, mut quanta, mut tails) = ([0.0f32; 4], [0i16; 4], [0.0f32; 4]);
/// let mut cursor = SpeedCursor::default();
/// let mut view = SpeedStateView::new(&mut ring, &mut quanta, &mut tails, &mut cursor, 1, 4, 1)
///     .ok_or("sizes")?;
/// let mut w = [0.0f32];
/// schedule.step(&mut view, &[1e5], 2e-3, &mut w)?; // 20 m/s
/// assert!((w[0] - 4e-4).abs() < 1e-9);
/// assert_eq!(cursor.cursor().steps(), 1);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct SpeedStateView<'s> {
    pub(super) ring: &'s mut [f32],
    pub(super) quanta: &'s mut [i16],
    pub(super) tails: &'s mut [f32],
    pub(super) cursor: &'s mut SpeedCursor,
    pub(super) loads: usize,
    pub(super) ring_len: usize,
    pub(super) mode_capacity: usize,
    /// The [`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated) cache: three slots of N·N·H (or empty).
    pub(super) heads: &'s mut [f32],
}

impl<'s> SpeedStateView<'s> {
    /// A view of caller storage: `ring` and `quanta` of `loads·ring_len`
    /// values each, `tails` of `2·loads·2·mode_capacity`. `None` if the
    /// lengths disagree.
    ///
    /// ```
    /// use railgreen_core::{SpeedCursor, SpeedStateView};
    /// let (mut ring, mut quanta, mut tails) = ([0.0f32; 8], [0i16; 8], [0.0f32; 8]);
    /// let mut c = SpeedCursor::default();
    /// assert!(SpeedStateView::new(&mut ring, &mut quanta, &mut tails, &mut c, 2, 4, 1).is_some());
    /// assert!(SpeedStateView::new(&mut ring, &mut quanta, &mut tails, &mut c, 2, 4, 2).is_none());
    /// ```
    pub fn new(
        ring: &'s mut [f32],
        quanta: &'s mut [i16],
        tails: &'s mut [f32],
        cursor: &'s mut SpeedCursor,
        loads: usize,
        ring_len: usize,
        mode_capacity: usize,
    ) -> Option<Self> {
        let slot = loads.checked_mul(mode_capacity)?.checked_mul(2)?;
        let fits = loads.checked_mul(ring_len) == Some(ring.len())
            && quanta.len() == ring.len()
            && slot.checked_mul(2) == Some(tails.len());
        fits.then_some(Self {
            ring,
            quanta,
            tails,
            cursor,
            loads,
            ring_len,
            mode_capacity,
            heads: Default::default(),
        })
    }

    /// The same view with `cache` as the head cache that
    /// [`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated) needs: P·N·N·H values, the blended head of
    /// every stored phase ([`SpeedKernel::head_cache_len`]). `None` unless
    /// the length is a non-zero multiple of N·N (a step checks that it is
    /// the schedule's).
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Convolution, Kernel, KernelError, SpeedBlend, SpeedCursor, SpeedKernel, SpeedStateView, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?; // N = 1, P = 2, H = 2, M = 1
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let schedule = SpeedKernel::new(&kernels)?.with_blend(SpeedBlend::Interpolated);
    /// let (mut ring, mut quanta, mut tails) = ([0.0f32; 4], [0i16; 4], [0.0f32; 4]);
    /// let mut cursor = SpeedCursor::default();
    /// let mut view = SpeedStateView::new(&mut ring, &mut quanta, &mut tails, &mut cursor, 1, 4, 1)
    ///     .ok_or("sizes")?;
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
    pub fn cursor(&self) -> &SpeedCursor {
        self.cursor
    }

    /// Back to an unloaded track at phase 0 with no tables in the slots.
    ///
    /// ```
    /// use railgreen_core::{SpeedCursor, SpeedStateView};
    /// let (mut ring, mut quanta, mut tails) = ([1.0f32; 4], [1i16; 4], [1.0f32; 4]);
    /// let mut c = SpeedCursor::default();
    /// let mut view = SpeedStateView::new(&mut ring, &mut quanta, &mut tails, &mut c, 1, 4, 1)
    ///     .ok_or("sizes")?;
    /// view.reset();
    /// assert_eq!(ring, [0.0; 4]);
    /// # Ok::<(), &str>(())
    /// ```
    pub fn reset(&mut self) {
        self.ring.fill(0.0);
        self.quanta.fill(0);
        self.tails.fill(0.0);
        self.heads.fill(0.0);
        *self.cursor = SpeedCursor::default();
    }

    /// The cached head rows of stored phase `p` (`len` = N·N·H weights, row
    /// k·N + i, lag 0 first); empty unless the cache is primed.
    pub(super) fn phase_heads(&self, p: usize, len: usize) -> &[f32] {
        if self.cursor.heads_primed {
            self.heads.get(p * len..(p + 1) * len).proven()
        } else {
            &[]
        }
    }

    /// Length of one slot's tail storage.
    pub(super) fn slot_len(&self) -> usize {
        self.loads * 2 * self.mode_capacity
    }

    /// The parts a kernel reads for slot `j`.
    pub(super) fn parts(&self, j: usize) -> Parts<'_> {
        let len = self.slot_len();
        Parts {
            ring: self.ring,
            quanta: self.quanta,
            ring_len: self.ring_len,
            modes: self.tails.get(j * len..(j + 1) * len).proven(),
            mode_capacity: self.mode_capacity,
            cursor: self.cursor.cursor,
        }
    }
}

/// The const-generic storage of a speed-scheduled state: `N` loads, rings of
/// `R ≥ 2·H` samples, two tail slots of room for `M ≥` the largest table's
/// modes, and `C` values of head cache: P·N·N·H for
/// [`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated) ([`SpeedKernel::head_cache_len`]), any
/// (0 saves the room) for the other blends. `N·(6R + 16M) + 4·C` bytes plus
/// a few words; no allocation (at N = 2, P = 32, H = 256 the cache is
/// 128 KiB: put the state in a `static`, not on a small stack).
///
/// ```
/// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
/// use railgreen_core::{Kernel, SpeedKernel, SpeedState, TableSet};
/// let set = TableSet::from_bytes(set_bytes)?; // N = 1, P = 2, H = 2, M = 1: C = 2·1·1·2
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
    pub(super) ring: [[f32; R]; N],
    pub(super) quanta: [[i16; R]; N],
    pub(super) tails: [[[[f32; M]; 2]; N]; 2],
    pub(super) heads: [f32; C],
    pub(super) cursor: SpeedCursor,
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
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Kernel, KernelError, SpeedBlend, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?;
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
            quanta: [[0; R]; N],
            tails: [[[[0.0; M]; 2]; N]; 2],
            heads: [0.0; C],
            cursor: SpeedCursor::default(),
        })
    }

    /// The size-erased view of this storage.
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Convolution, Kernel, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?;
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
            quanta: self.quanta.as_flattened_mut(),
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
    pub fn cursor(&self) -> &SpeedCursor {
        &self.cursor
    }

    /// One step ([`Convolution::step`](crate::Convolution::step)) with array loads and outputs.
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{Kernel, KernelError, SpeedKernel, SpeedState, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?; // 10 and 20 m/s, dt = 0.1 ms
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
/// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
/// use railgreen_core::{Convolution, HeapSpeedState, Kernel, SpeedKernel, TableSet};
/// let set = TableSet::from_bytes(set_bytes)?;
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
    pub(super) ring: std::vec::Vec<f32>,
    pub(super) quanta: std::vec::Vec<i16>,
    pub(super) tails: std::vec::Vec<f32>,
    pub(super) heads: std::vec::Vec<f32>,
    pub(super) cursor: SpeedCursor,
    pub(super) loads: usize,
    pub(super) ring_len: usize,
    pub(super) mode_capacity: usize,
}

#[cfg(feature = "std")]
impl HeapSpeedState {
    /// An unloaded track at phase 0, sized for `schedule`: rings of 2·H,
    /// slots for its largest table's modes, and for a
    /// [`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated) schedule its head cache (P·N·N·H values;
    /// none for the other blends).
    ///
    /// ```
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{HeapSpeedState, Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let state = HeapSpeedState::new(&SpeedKernel::new(&kernels)?);
    /// assert_eq!(state.cursor().cursor().steps(), 0);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn new(schedule: &SpeedKernel<'_, '_>) -> Self {
        let (n, h, m) = (schedule.n, schedule.lags, schedule.max_modes);
        Self {
            ring: std::vec![0.0; n * 2 * h],
            quanta: std::vec![0; n * 2 * h],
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
    /// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
    /// use railgreen_core::{HeapSpeedState, Kernel, SpeedKernel, TableSet};
    /// let set = TableSet::from_bytes(set_bytes)?;
    /// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    /// let mut state = HeapSpeedState::new(&SpeedKernel::new(&kernels)?);
    /// assert_eq!(state.view().cursor().slot_tables(), [None, None]);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn view(&mut self) -> SpeedStateView<'_> {
        SpeedStateView {
            ring: &mut self.ring,
            quanta: &mut self.quanta,
            tails: &mut self.tails,
            cursor: &mut self.cursor,
            loads: self.loads,
            ring_len: self.ring_len,
            mode_capacity: self.mode_capacity,
            heads: &mut self.heads,
        }
    }

    /// The state's cursor.
    pub fn cursor(&self) -> &SpeedCursor {
        &self.cursor
    }
}
