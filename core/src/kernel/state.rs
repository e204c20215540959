//! The state a kernel runs on: the cursor, a size-erased view of caller
//! storage, const-generic storage for firmware and heap storage for the host.

use super::{Kernel, Parts};
use crate::error::KernelError;

/// Where a state stands: ring write position, phase accumulator, step count.
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// use railgreen_core::{Kernel, State, Table};
/// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
/// let table = Table::from_bytes(table_bytes)?;
/// let kernel = Kernel::new(&table);
/// let mut state = State::<3, 10, 0>::new(&kernel)?;
/// for _ in 0..3 {
///     state.step(&kernel, [0.0; 3])?;
/// }
/// let cursor = *state.cursor(); // `Copy`
/// assert_eq!(cursor.steps(), 3);
/// assert_eq!(cursor.phase_q32(), 3 * table.phase_step()); // q_n = n·phase_step
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cursor {
    pub(crate) pos: usize,
    pub(crate) phase: u32,
    pub(crate) steps: u64,
}

impl Cursor {
    /// Number of steps pushed since construction or reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Phase accumulator q_n (Q0.32 fraction of the sleeper bay).
    pub fn phase_q32(&self) -> u32 {
        self.phase
    }
}

/// Size-erased view of a kernel state: N rings of `ring_len` samples (as
/// `f32`, and as the `i16` load quanta that an i16 table's head reads), N
/// tail slots of `2·mode_capacity` values in caller storage, and a cursor.
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("modal_f32.rgt");
/// use railgreen_core::{Kernel, Table};
/// use railgreen_core::kernel::{Cursor, StateView};
/// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
/// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
/// // storage for N = 1 load: a ring of 2·H = 4 samples, 2·M = 2 tail values
/// let (mut ring, mut quanta, mut modes) = ([0.0f32; 4], [0i16; 4], [0.0f32; 2]);
/// let mut cursor = Cursor::default();
/// let mut view = StateView::new(&mut ring, &mut quanta, &mut modes, &mut cursor, 1, 4, 1)
///     .ok_or("sizes")?;
/// let mut w = [0.0f32; 1];
/// kernel.step(&mut view, &[1e5], &mut w)?;
/// assert!((w[0] - 4e-4).abs() < 1e-10);
/// assert_eq!(cursor.steps(), 1); // the view wrote to the caller's storage
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct StateView<'s> {
    pub(super) ring: &'s mut [f32],
    pub(super) quanta: &'s mut [i16],
    pub(super) modes: &'s mut [f32],
    pub(super) cursor: &'s mut Cursor,
    pub(super) loads: usize,
    pub(super) ring_len: usize,
    pub(super) mode_capacity: usize,
}

impl<'s> StateView<'s> {
    /// A view of `loads` rings of `ring_len` samples (`ring` and `quanta`,
    /// `loads·ring_len` values each) and tail slots of `2·mode_capacity`
    /// values (`modes`, `loads·2·mode_capacity` values). `None` if a slice
    /// has the wrong length.
    ///
    /// ```
    /// use railgreen_core::kernel::{Cursor, StateView};
    /// let (mut ring, mut quanta, mut modes) = ([0.0f32; 2 * 16], [0i16; 2 * 16], [0.0f32; 2 * 2 * 4]);
    /// let mut cursor = Cursor::default();
    /// assert!(StateView::new(&mut ring, &mut quanta, &mut modes, &mut cursor, 2, 16, 4).is_some());
    /// ```
    pub fn new(
        ring: &'s mut [f32],
        quanta: &'s mut [i16],
        modes: &'s mut [f32],
        cursor: &'s mut Cursor,
        loads: usize,
        ring_len: usize,
        mode_capacity: usize,
    ) -> Option<Self> {
        let fits = loads.checked_mul(ring_len) == Some(ring.len())
            && quanta.len() == ring.len()
            && loads
                .checked_mul(mode_capacity)
                .and_then(|x| x.checked_mul(2))
                == Some(modes.len());
        fits.then_some(Self {
            ring,
            quanta,
            modes,
            cursor,
            loads,
            ring_len,
            mode_capacity,
        })
    }

    pub(super) fn parts(&self) -> Parts<'_> {
        Parts {
            ring: self.ring,
            quanta: self.quanta,
            ring_len: self.ring_len,
            modes: self.modes,
            mode_capacity: self.mode_capacity,
            cursor: *self.cursor,
        }
    }

    /// The cursor: step count and phase.
    pub fn cursor(&self) -> &Cursor {
        self.cursor
    }

    /// Back to the unloaded track at phase 0 and step 0.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// use railgreen_core::{Kernel, State, Table, kernel::Cursor};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// let (mut view, mut w) = (state.view(), [1.0f32; 3]);
    /// kernel.step(&mut view, &[1e5; 3], &mut w)?;
    /// view.reset();
    /// assert_eq!(*view.cursor(), Cursor::default());
    /// kernel.step(&mut view, &[0.0; 3], &mut w)?;
    /// assert_eq!(w, [0.0; 3]); // the loads are forgotten
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn reset(&mut self) {
        self.ring.fill(0.0);
        self.quanta.fill(0);
        self.modes.fill(0.0);
        *self.cursor = Cursor::default();
    }
}

/// A kernel state in const-generic arrays: `N` loads, rings of `R ≥ 2·H`
/// samples, room for `M ≥` the table's modes. `N·(6R + 8M)` bytes plus a
/// few words; no allocation.
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// use railgreen_core::{Kernel, State, Table};
/// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
/// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
/// // N = 3 loads, rings of R = 10 = 2·H samples, no tail modes
/// let mut state = State::<3, 10, 0>::new(&kernel)?;
/// state.prefill(&kernel, [75e3; 3])?;
/// let snapshot = state.clone(); // plain data: a clone is a snapshot
/// let w = state.step(&kernel, [76e3, 75e3, 75e3])?;
/// assert_eq!(snapshot.clone().step(&kernel, [76e3, 75e3, 75e3])?, w); // the same bits
/// assert_eq!((state.cursor().steps(), snapshot.cursor().steps()), (1, 0));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct State<const N: usize, const R: usize, const M: usize> {
    pub(super) ring: [[f32; R]; N],
    pub(super) quanta: [[i16; R]; N],
    pub(super) modes: [[[f32; M]; 2]; N],
    pub(super) cursor: Cursor,
}

impl<const N: usize, const R: usize, const M: usize> State<N, R, M> {
    /// An unloaded track at phase 0 for `kernel`.
    ///
    /// Errors: [`KernelError::ShapeMismatch`] if N differs from the table's,
    /// `R < 2·H` or `M` is below the table's mode count.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// use railgreen_core::{Kernel, KernelError, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// assert!(State::<3, 10, 0>::new(&kernel).is_ok()); // R = 2·H
    /// assert!(State::<3, 64, 4>::new(&kernel).is_ok()); // more room fits too
    /// let e = State::<2, 10, 0>::new(&kernel).err(); // a state for 2 loads
    /// assert!(matches!(e, Some(KernelError::ShapeMismatch { state_loads: 2, .. })));
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn new(kernel: &Kernel<'_>) -> Result<Self, KernelError> {
        kernel.shape(N, R, M)?;
        Ok(Self {
            ring: [[0.0; R]; N],
            quanta: [[0; R]; N],
            modes: [[[0.0; M]; 2]; N],
            cursor: Cursor::default(),
        })
    }

    /// The size-erased view of this state.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// let mut copy = state.clone();
    /// let mut w = [0.0f32; 3]; // the slice API of `Kernel` on the view ...
    /// kernel.step(&mut state.view(), &[1e5, 0.0, 0.0], &mut w)?;
    /// assert_eq!(w, copy.step(&kernel, [1e5, 0.0, 0.0])?); // ... is the array API of `State`
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn view(&mut self) -> StateView<'_> {
        StateView {
            ring: self.ring.as_flattened_mut(),
            quanta: self.quanta.as_flattened_mut(),
            modes: self.modes.as_flattened_mut().as_flattened_mut(),
            cursor: &mut self.cursor,
            loads: N,
            ring_len: R,
            mode_capacity: M,
        }
    }

    /// The cursor: step count and phase.
    pub fn cursor(&self) -> &Cursor {
        &self.cursor
    }

    /// One step: displacement under each load (m); see [`Kernel::step`].
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("modal_f32.rgt");
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let mut state = State::<1, 4, 1>::new(&kernel)?;
    /// let w = state.step(&kernel, [1e5])?; // 100 kN onto an unloaded track
    /// assert!((w[0] - 4e-4).abs() < 1e-10); // W(φ_0, 0)·P = 4e-9 m/N · 1e5 N
    /// assert!(state.step(&kernel, [f32::NAN]).is_err()); // refused, state unchanged
    /// assert_eq!(state.cursor().steps(), 1);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn step(&mut self, kernel: &Kernel<'_>, loads: [f32; N]) -> Result<[f32; N], KernelError> {
        let mut w = [0.0; N];
        kernel.step(&mut self.view(), &loads, &mut w)?;
        Ok(w)
    }

    /// Constant loads acting forever (N); see [`Kernel::prefill`].
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("modal_f32.rgt");
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let mut state = State::<1, 4, 1>::new(&kernel)?;
    /// state.prefill(&kernel, [1e5])?; // 100 kN acting forever
    /// // the static deflection: lags 0 and 1 and the tail, (4 + 2 + 2)e-9 m/N · P
    /// assert!((state.step(&kernel, [1e5])?[0] - 8e-4).abs() < 1e-9);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn prefill(&mut self, kernel: &Kernel<'_>, loads: [f32; N]) -> Result<(), KernelError> {
        kernel.prefill(&mut self.view(), &loads)
    }
}

/// A kernel state on the heap, sized exactly for one table (host use):
/// any N, H and M without const generics.
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// use railgreen_core::{HeapState, Kernel, Table};
/// let table = Table::from_bytes(table_bytes)?;
/// let kernel = Kernel::new(&table);
/// let mut state = HeapState::new(&kernel);
/// let mut w = vec![0.0f32; kernel.n_loads()];
/// kernel.step(&mut state.view(), &[1.0, 2.0, 3.0], &mut w)?;
/// assert!(w.iter().all(|x| x.is_finite()));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[cfg(feature = "std")]
#[derive(Clone, Debug)]
pub struct HeapState {
    pub(super) ring: std::vec::Vec<f32>,
    pub(super) quanta: std::vec::Vec<i16>,
    pub(super) modes: std::vec::Vec<f32>,
    pub(super) cursor: Cursor,
    pub(super) loads: usize,
    pub(super) ring_len: usize,
    pub(super) mode_capacity: usize,
}

#[cfg(feature = "std")]
impl HeapState {
    /// An unloaded track at phase 0 for `kernel`: N rings of 2·H samples and
    /// N tail slots of M modes.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("modal_f32.rgt");
    /// use railgreen_core::{HeapState, Kernel, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let mut state = HeapState::new(&kernel); // sized at run time: no const generics
    /// let mut w = [0.0f32; 1];
    /// kernel.step(&mut state.view(), &[1e5], &mut w)?;
    /// assert!((w[0] - 4e-4).abs() < 1e-10); // W(φ_0, 0)·P
    /// assert_eq!(state.view().cursor().steps(), 1);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn new(kernel: &Kernel<'_>) -> Self {
        let (n, h, m) = (kernel.n_loads(), kernel.n_lags(), kernel.n_modes());
        Self {
            ring: std::vec![0.0; n * 2 * h],
            quanta: std::vec![0; n * 2 * h],
            modes: std::vec![0.0; n * 2 * m],
            cursor: Cursor::default(),
            loads: n,
            ring_len: 2 * h,
            mode_capacity: m,
        }
    }

    /// The size-erased view of this state.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("modal_f32.rgt");
    /// use railgreen_core::{HeapState, Kernel, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let mut state = HeapState::new(&kernel);
    /// let mut view = state.view();
    /// kernel.prefill(&mut view, &[1e5])?; // 100 kN acting forever
    /// let mut h = [0.0f32; 1];
    /// kernel.step(&mut view, &[0.0], &mut h)?; // no load now: the history alone
    /// assert!((h[0] - 4e-4).abs() < 1e-10); // the steady state, as with a `State`
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn view(&mut self) -> StateView<'_> {
        StateView {
            ring: &mut self.ring,
            quanta: &mut self.quanta,
            modes: &mut self.modes,
            cursor: &mut self.cursor,
            loads: self.loads,
            ring_len: self.ring_len,
            mode_capacity: self.mode_capacity,
        }
    }
}
