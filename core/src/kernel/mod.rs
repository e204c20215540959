//! The Green's-matrix convolution: a read-only configuration ([`Kernel`],
//! the table) apart from the state (ring of past loads, tail modes).
//!
//! A [`Kernel`] is `Copy` and borrows the (possibly flash-resident) table;
//! any number of states run on it independently — e.g. the cosine and sine
//! runs of an envelope measurement. A state is either a [`State<N, R, M>`]
//! (const-generic arrays, for firmware) or any caller storage seen through a
//! size-erased [`StateView`] (the host allocates one `HeapState` (feature `std`) of the
//! table's exact size, no dispatch over shapes).
//!
//! At step n the displacement under load k is
//!
//! ```text
//! w_k(t_n) = Σ_i Σ_{l=0}^{H-1} W_{k,i}(φ_n, l)·P_i(t_{n-l})                 head (m)
//!          + Σ_i Σ_m a_{k,i,m}(φ_n)·Re s_{i,m}(n) + b_{k,i,m}(φ_n)·Im s_{i,m}(n)   tail
//! s_{i,m}(n) = Σ_{l≥H} z_m^{l−H}·P_i(t_{n−l})  =  z_m·s_{i,m}(n−1) + P_i(t_{n−H})
//! ```
//!
//! so the tail `W(φ, H + j) = Σ_m a_m Re z_m^j + b_m Im z_m^j` of the memory
//! costs O(M) per step however long it rings. Head weights and tail
//! coefficients are interpolated linearly between the two stored phases
//! nearest to φ_n = (q_n / 2^32)·d, q_n = n·phase_step (wrapping u32). Per
//! step: 2·N²·(H−1) + 4·N²·M + 4·N·M multiply–adds plus O(N²), independent
//! of the data. A version-1 table is the case M = 0.
//!
//! The memory of a table with a tail reaches past its H stored lags:
//!
//! ```
//! # let table_bytes = railgreen_core::doc_bytes!("modal_f32.rgt");
//! use railgreen_core::{Kernel, State, Table};
//! // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
//! let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
//! let mut state = State::<1, 4, 1>::new(&kernel)?;
//! state.step(&kernel, [1.0])?; // a 1 N pulse at step 0, then nothing
//! let mut memory = [0.0f32; 4];
//! for w in &mut memory {
//!     *w = state.step(&kernel, [0.0])?[0]; // W(φ, l) at lags l = 1, 2, 3, 4
//! }
//! // head lag 1 (m/N), then the tail 1e-9·0.5^j, past the H = 2 stored lags
//! let expected = [2e-9, 1e-9, 0.5e-9, 0.25e-9];
//! assert!(memory.iter().zip(expected).all(|(w, e)| (w - e).abs() < 1e-6 * e));
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

mod dot;
mod head;
mod ring;
mod state;
mod tail;
#[cfg(test)]
mod tests;

pub use dot::row_pair_dot;
pub(crate) use ring::check_loads;
pub use ring::{LOAD_FULL_SCALE_N, LOAD_QUANTUM_N};
#[cfg(feature = "std")]
pub use state::HeapState;
pub use state::{Cursor, State, StateView};
pub(crate) use tail::split_angle;

use crate::convolution::Convolution;
use crate::error::KernelError;
use crate::table::{Modes, PHASE_ONE_F32, Table};

/// The read-only configuration of the convolution: a validated table and
/// the constants derived from it. `Copy`, shared by any number of states.
///
/// ```
/// use railgreen_core::{Kernel, State, Table};
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// let table = Table::from_bytes(table_bytes)?;
/// let kernel = Kernel::new(&table);
/// assert_eq!((kernel.n_loads(), kernel.n_lags(), kernel.n_modes()), (3, 5, 0));
/// assert_eq!((kernel.dt_s(), kernel.table().n_phases()), (1e-4, 3));
/// assert!(State::<3, 9, 0>::new(&kernel).is_err()); // a state needs rings of ≥ 2·H samples
/// assert!(State::<2, 10, 0>::new(&kernel).is_err()); // and N loads
/// // two independent states on one configuration: a cosine and a sine run
/// let (mut cos, mut sin) = (State::<3, 10, 0>::new(&kernel)?, State::<3, 10, 0>::new(&kernel)?);
/// let w_cos = cos.step(&kernel, [1.0, 0.0, 0.0])?;
/// let w_sin = sin.step(&kernel, [0.0; 3])?;
/// assert!(w_cos.iter().all(|x| x.is_finite()) && w_sin == [0.0; 3]);
/// assert_eq!((cos.cursor().steps(), sin.cursor().steps()), (1, 1));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Kernel<'t> {
    table: Table<'t>,
    n: usize,
    lags: usize,
    modes: Modes<'t>,
    phases: u64,
    phase_step: u32,
    bay_m: f32,
}

/// A state's storage as plain slices: what every kernel operation works on.
pub(crate) struct Parts<'a> {
    pub(crate) ring: &'a [f32],
    pub(crate) quanta: &'a [i16],
    pub(crate) ring_len: usize,
    pub(crate) modes: &'a [f32],
    pub(crate) mode_capacity: usize,
    pub(crate) cursor: Cursor,
}

/// Whether a state of `loads` rings of `ring_len` samples and `mode_capacity`
/// modes per load fits a configuration of `[N, H, M]`; else the mismatch.
pub(crate) fn fit_shape(
    table: [usize; 3],
    loads: usize,
    ring_len: usize,
    mode_capacity: usize,
) -> Result<(), KernelError> {
    let [table_loads, table_lags, table_modes] = table;
    let fits = loads == table_loads
        && table_lags.checked_mul(2).is_some_and(|r| r <= ring_len)
        && table_modes <= mode_capacity;
    fits.then_some(())
        .ok_or_else(|| mismatch(table, loads, ring_len, mode_capacity))
}

/// Whether a state and the two outputs of a rail-terms tick (`history` N
/// values, `instant` N²) fit a configuration of `[N, H, M]`; else the
/// mismatch, naming the length that does not fit.
pub(crate) fn fit_rail_terms(
    table: [usize; 3],
    (loads, ring_len, mode_capacity): (usize, usize, usize),
    history: usize,
    instant: usize,
) -> Result<(), KernelError> {
    fit_shape(table, loads, ring_len, mode_capacity)?;
    fit_shape(table, history, ring_len, mode_capacity)?;
    let fits = instant == table[0] * table[0];
    fits.then_some(())
        .ok_or_else(|| mismatch(table, instant, ring_len, mode_capacity))
}

fn mismatch(
    [table_loads, table_lags, table_modes]: [usize; 3],
    state_loads: usize,
    ring_len: usize,
    mode_capacity: usize,
) -> KernelError {
    KernelError::ShapeMismatch {
        table_loads,
        table_lags,
        table_modes,
        state_loads,
        ring_len,
        mode_capacity,
    }
}

impl<'t> Kernel<'t> {
    /// The configuration of `table`.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// use railgreen_core::{Kernel, Table};
    /// let table = Table::from_bytes(table_bytes)?; // tests/data/tiny_i16.rgt
    /// let kernel = Kernel::new(&table);
    /// let shape = (kernel.n_loads(), kernel.n_lags(), kernel.n_modes());
    /// assert_eq!(shape, (table.n_loads(), table.n_lags(), table.n_modes()));
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn new(table: &Table<'t>) -> Self {
        Self {
            table: *table,
            n: table.n_loads(),
            lags: table.n_lags(),
            modes: table.modes(),
            phases: table.n_phases() as u64,
            phase_step: table.phase_step(),
            bay_m: table.sleeper_bay_m() as f32,
        }
    }

    /// The table this kernel reads.
    pub fn table(&self) -> &Table<'t> {
        &self.table
    }

    /// Number of loads N.
    pub fn n_loads(&self) -> usize {
        self.n
    }

    /// Full-rate lags H: a state needs a ring of ≥ 2·H samples per load.
    pub fn n_lags(&self) -> usize {
        self.lags
    }

    /// Tail modes M: a state needs room for ≥ M modes per load.
    pub fn n_modes(&self) -> usize {
        self.modes.len()
    }

    /// Time step dt (s).
    pub fn dt_s(&self) -> f64 {
        self.table.dt_s()
    }

    /// Phase φ = (V·t) mod d of the load set in the bay (m) at the cursor's
    /// phase accumulator q_n.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// assert_eq!(kernel.phase_m(state.cursor()), 0.0);
    /// state.step(&kernel, [0.0; 3])?; // one step: V·dt = 20 m/s · 0.1 ms = 2 mm
    /// assert!((kernel.phase_m(state.cursor()) - 2e-3).abs() < 1e-7);
    /// for _ in 1..300 {
    ///     state.step(&kernel, [0.0; 3])?;
    /// }
    /// assert!(kernel.phase_m(state.cursor()) < 1e-6); // 300 steps: one 0.6 m bay, wrapped
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn phase_m(&self, cursor: &Cursor) -> f32 {
        cursor.phase as f32 * (self.bay_m / PHASE_ONE_F32)
    }

    pub(super) fn shape(
        &self,
        loads: usize,
        ring_len: usize,
        mode_capacity: usize,
    ) -> Result<(), KernelError> {
        fit_shape(
            [self.n, self.lags, self.modes.len()],
            loads,
            ring_len,
            mode_capacity,
        )
    }

    /// The two stored phases around phase `q` and the weight of the
    /// second: W(φ) = (1 − f)·W(φ_p0) + f·W(φ_p1), p1 = (p0 + 1) mod P.
    #[inline]
    pub(crate) fn phase_rows(&self, q: u32) -> (usize, usize, f32) {
        let x = u64::from(q) * self.phases;
        let p0 = (x >> 32) as usize;
        let p1 = if p0 as u64 + 1 == self.phases {
            0
        } else {
            p0 + 1
        };
        let f = (x as u32) as f32 * (1.0 / PHASE_ONE_F32);
        (p0, p1, f)
    }

    /// Index of row (p, k, i) in the payload (= its scale index).
    #[inline(always)]
    pub(super) fn row_index(&self, p: usize, k: usize, i: usize) -> usize {
        (p * self.n + k) * self.n + i
    }

    /// Whether this table's head reads the ring's load quanta (i16 weights).
    #[inline(always)]
    pub(crate) fn quantized(&self) -> bool {
        matches!(self.table.payload(), crate::table::Payload::I16 { .. })
    }

    /// Loads this kernel takes: finite, and for an i16 table within
    /// [`LOAD_FULL_SCALE_N`].
    #[inline(always)]
    pub(crate) fn check(&self, loads: &[f32]) -> Result<(), KernelError> {
        ring::check_loads(loads, self.quantized())
    }

    /// One step: the rail displacement under each load (m) into `out`,
    /// `history + instant · loads`, then pushes `loads` (N). Non-finite
    /// loads are rejected and leave the state unchanged.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("modal_f32.rgt");
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let mut state = State::<1, 4, 1>::new(&kernel)?;
    /// let mut view = state.view();
    /// let mut w = [0.0f32; 1];
    /// kernel.step(&mut view, &[1e5], &mut w)?; // 100 kN onto an unloaded track
    /// assert!((w[0] - 4e-4).abs() < 1e-10); // W(φ_0, 0)·P = 4e-9 m/N · 1e5 N
    /// kernel.step(&mut view, &[0.0], &mut w)?; // one step later: the memory only
    /// assert!((w[0] - 2e-4).abs() < 1e-10); // W(φ, 1)·P
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn step(
        &self,
        state: &mut StateView<'_>,
        loads: &[f32],
        out: &mut [f32],
    ) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        self.shape(out.len(), state.ring_len, state.mode_capacity)?;
        self.check(loads)?;
        self.response_into(&state.parts(), loads, out);
        self.push_into(state, loads);
        Ok(())
    }

    /// Fills the whole history with constant loads (N), as if they had been
    /// acting forever (ring = P, tail s_m = P/(1 − z_m)): the steady state of
    /// e.g. the static wheel loads instead of an unloaded track. Phase and
    /// step count are kept. Non-finite loads are rejected, state unchanged.
    ///
    /// ```
    /// # let table_bytes = railgreen_core::doc_bytes!("modal_f32.rgt");
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
    /// let mut state = State::<1, 4, 1>::new(&kernel)?;
    /// let mut view = state.view();
    /// kernel.prefill(&mut view, &[1e5])?; // 100 kN acting forever
    /// let mut h = [0.0f32; 1];
    /// kernel.step(&mut view, &[0.0], &mut h)?; // no load now: the history alone
    /// // Σ_{l≥1} W(φ, l)·P: head lag 1 (2e-9 m/N) plus the whole tail, 1e-9/(1 − 0.5)
    /// assert!((h[0] - 4e-4).abs() < 1e-10);
    /// assert_eq!(view.cursor().steps(), 1); // prefill kept step 0; the step made it 1
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn prefill(&self, state: &mut StateView<'_>, loads: &[f32]) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        self.check(loads)?;
        Self::fill_ring((state.ring, state.quanta), state.ring_len, loads);
        self.prefill_tails(state.modes, state.mode_capacity, loads);
        Ok(())
    }
}

/// A table's convolution at its own constant speed: a tick needs no motion
/// (the phase advances by the table's `phase_step`) and reports nothing.
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("modal_f32.rgt");
/// use railgreen_core::{Convolution, Kernel, State, Table};
/// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
/// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?);
/// let mut storage = State::<1, 4, 1>::new(&kernel)?;
/// let mut state = storage.view();
/// Convolution::prefill(&kernel, &mut state, &[1e5], ())?; // 100 kN forever
/// let (mut h, mut a) = ([0.0f32], [0.0f32]);
/// kernel.rail_terms(&mut state, (), &mut h, &mut a)?;
/// // the static deflection: lag 0 (4e-9), lag 1 (2e-9), the tail 1e-9/(1 − 0.5) m/N
/// assert!((h[0] + a[0] * 1e5 - 8e-4).abs() < 1e-9);
/// assert_eq!(Kernel::steps(&state), 0);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
impl Convolution for Kernel<'_> {
    type State<'s> = StateView<'s>;
    type Motion = ();
    type Report = ();

    fn n_loads(&self) -> usize {
        self.n
    }

    fn dt_s(&self) -> f64 {
        self.table.dt_s()
    }

    fn steps(state: &StateView<'_>) -> u64 {
        state.cursor().steps()
    }

    fn prefill(&self, state: &mut StateView<'_>, loads: &[f32], (): ()) -> Result<(), KernelError> {
        // checked before the reset, so that a refusal leaves the state as it was
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        self.check(loads)?;
        state.reset();
        Kernel::prefill(self, state, loads)
    }

    #[inline(always)]
    fn rail_terms(
        &self,
        state: &mut StateView<'_>,
        (): (),
        history: &mut [f32],
        instant: &mut [f32],
    ) -> Result<(), KernelError> {
        fit_rail_terms(
            [self.n, self.lags, self.modes.len()],
            (state.loads, state.ring_len, state.mode_capacity),
            history.len(),
            instant.len(),
        )?;
        self.history_into(&state.parts(), history);
        self.instant_into(state.cursor, instant);
        Ok(())
    }

    #[inline(always)]
    fn advance(&self, state: &mut StateView<'_>, loads: &[f32], (): ()) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        self.check(loads)?;
        self.push_into(state, loads);
        Ok(())
    }

    #[inline(always)]
    fn step(
        &self,
        state: &mut StateView<'_>,
        loads: &[f32],
        (): (),
        out: &mut [f32],
    ) -> Result<(), KernelError> {
        Kernel::step(self, state, loads, out)
    }
}
