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
//! # #[repr(C, align(4))]
//! # struct Aligned<B: ?Sized>(B);
//! # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
//! #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
//! use railgreen_core::{Kernel, State, Table};
//! // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
//! let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
//! let mut state = State::<1, 4, 1>::new(&kernel)?;
//! state.push(&kernel, [1.0])?; // a 1 N pulse at step 0, then nothing
//! let mut memory = [0.0f32; 4];
//! for w in &mut memory {
//!     *w = state.history(&kernel)?[0]; // W(φ, l) at lags l = 1, 2, 3, 4
//!     state.push(&kernel, [0.0])?;
//! }
//! // head lag 1 (m/N), then the tail 1e-9·0.5^j, past the H = 2 stored lags
//! let expected = [2e-9, 1e-9, 0.5e-9, 0.25e-9];
//! assert!(memory.iter().zip(expected).all(|(w, e)| (w - e).abs() < 1e-6 * e));
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

use core::ops::Range;

use crate::error::KernelError;
use crate::table::{Modes, PHASE_ONE_F32, Payload, Table};
/// A table weight type that the dot product widens to `f32`.
trait Weight: Copy {
    fn widen(self) -> f32;
}

impl Weight for f32 {
    #[inline(always)]
    fn widen(self) -> f32 {
        self
    }
}

impl Weight for i16 {
    #[inline(always)]
    fn widen(self) -> f32 {
        f32::from(self)
    }
}

/// Accumulators per row of a two-row dot product: lane j mod LANES. Two
/// rows of four lanes are eight accumulators (two SSE registers on the
/// host), and with the loads of one chunk (4 + 4 weights, 4 samples) they
/// fit the Cortex-M7's 32 single-precision registers without spilling.
const LANES: usize = 4;

/// The step's inner loop on `f32` weights, public so that benchmarks time
/// the very code the step runs: `(Σ a_j·x_j, Σ b_j·x_j)` for `j` below the
/// shortest of the three lengths (the two stored phase rows against the
/// same load history; in the step they are equal).
///
/// ```
/// let (a, b, x) = ([1.0f32; 9], [2.0f32; 9], [0.5f32; 9]);
/// assert_eq!(railgreen_core::kernel::row_pair_dot(&a, &b, &x), (4.5, 9.0));
/// // unequal lengths: the shortest one counts
/// assert_eq!(railgreen_core::kernel::row_pair_dot(&a, &b, &x[..4]), (2.0, 4.0));
/// ```
#[inline]
pub fn row_pair_dot(a: &[f32], b: &[f32], x: &[f32]) -> (f32, f32) {
    let n = a.len().min(b.len()).min(x.len());
    let (a, b, x) = (
        a.get(..n).unwrap_or_default(),
        b.get(..n).unwrap_or_default(),
        x.get(..n).unwrap_or_default(),
    );
    dot2(a, b, x)
}

/// `(Σ a_j·x_j, Σ b_j·x_j)` over the common length: the two stored phase
/// rows against the same history, so each sample is loaded once for two
/// multiply–adds (on the M7: 3 loads per 2 `vmla` instead of 4). `LANES`
/// independent accumulators per row combined pairwise, then the tail: the
/// summation order is fixed, so every target gives the same bits.
#[inline(always)]
fn dot2<W: Weight>(a: &[W], b: &[W], x: &[f32]) -> (f32, f32) {
    let (ac, bc, xc) = (
        a.chunks_exact(LANES),
        b.chunks_exact(LANES),
        x.chunks_exact(LANES),
    );
    let (at, bt, xt) = (ac.remainder(), bc.remainder(), xc.remainder());
    let (mut sa, mut sb) = ([0.0f32; LANES], [0.0f32; LANES]);
    for ((a, b), x) in ac.zip(bc).zip(xc) {
        for (((sa, sb), (&a, &b)), &x) in
            sa.iter_mut().zip(sb.iter_mut()).zip(a.iter().zip(b)).zip(x)
        {
            *sa += a.widen() * x;
            *sb += b.widen() * x;
        }
    }
    let (ta, tb) = at
        .iter()
        .zip(bt)
        .zip(xt)
        .fold((0.0f32, 0.0f32), |(ta, tb), ((&a, &b), &x)| {
            (ta + a.widen() * x, tb + b.widen() * x)
        });
    (reduce(sa) + ta, reduce(sb) + tb)
}

/// `out_j = ((1 − g)·sa)·a_j + (g·sb)·b_j`: one row segment of the speed
/// blend of two tables' head weights, `sa`, `sb` the rows' i16 scales (1 for
/// f32 weights), folded into the two factors once per segment. g = 0 and
/// g = 1 give `sa·a_j` and `sb·b_j` exactly. Missing weights (out of range,
/// never for checked shapes) give 0.
#[inline(always)]
fn blend_seg<A: Weight, B: Weight>(
    sa: f32,
    a: Option<&[A]>,
    sb: f32,
    b: Option<&[B]>,
    g: f32,
    out: &mut [f32],
) {
    let (a, b) = (a.unwrap_or(&[]), b.unwrap_or(&[]));
    let (ca, cb) = ((1.0 - g) * sa, g * sb);
    if a.len() < out.len() || b.len() < out.len() {
        out.fill(0.0);
    }
    for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
        *o = ca * a.widen() + cb * b.widen();
    }
}

/// Sum of the lanes, `(s0 + s2) + (s1 + s3)`: halves lane by lane first,
/// which keeps the accumulators in their vector layout on the host.
#[inline(always)]
fn reduce(s: [f32; LANES]) -> f32 {
    let [s0, s1, s2, s3] = s;
    (s0 + s2) + (s1 + s3)
}

/// One step of a tail recursion s ← z·s + x (x real, the sample leaving
/// the head): `(Re s, Im s)` after the step.
#[inline(always)]
fn advance(zr: f32, zi: f32, sr: f32, si: f32, x: f32) -> (f32, f32) {
    (zr * sr - zi * si + x, zr * si + zi * sr)
}

/// `Σ_m a_m·sr_m + b_m·si_m` of two tail rows `[a | b]` (two outputs)
/// against the same states `(Re s, Im s)`, over the shortest length: the
/// few low modes of a split blend in one pass (on the M7 cheaper than short
/// [`dot2`]s).
#[inline(always)]
fn low_dot(rows: [(&[f32], &[f32]); 2], (sr, si): (&[f32], &[f32])) -> [f32; 2] {
    let [(a0, b0), (a1, b1)] = rows;
    let states = sr.iter().zip(si);
    let rows = a0.iter().zip(b0).zip(a1.iter().zip(b1));
    let mut t = [0.0f32; 2];
    // one multiply–add per term (`t += a·x + b·y` would round a·x + b·y first)
    for (((&a0, &b0), (&a1, &b1)), (&sr, &si)) in rows.zip(states) {
        let [t0, t1] = &mut t;
        *t0 += a0 * sr;
        *t0 += b0 * si;
        *t1 += a1 * sr;
        *t1 += b1 * si;
    }
    t
}

/// One load's tail recursions in one table: poles `(Re z, Im z)`, states
/// `(Re s, Im s)` (M each) and the real sample `x` they take this step.
struct TailLane<'a> {
    zr: &'a [f32],
    zi: &'a [f32],
    sr: &'a mut [f32],
    si: &'a mut [f32],
    x: f32,
}

impl<'a> TailLane<'a> {
    /// The lane of `kernel`'s modes `modes` (clamped to its M) in one
    /// load's slot `[Re s | Im s | …]`.
    #[inline(always)]
    fn new(kernel: &'a Kernel<'_>, slot: &'a mut [f32], x: f32, modes: Range<usize>) -> Self {
        let m = kernel.modes.len();
        let states = slot.get_mut(..2 * m).unwrap_or(&mut []);
        let (sr, si) = states.split_at_mut(m.min(states.len()));
        let (start, end) = (modes.start.min(m), modes.end.min(m));
        let poles = |z: &'a [f32]| z.get(start..end).unwrap_or(&[]);
        Self {
            zr: poles(kernel.modes.poles_re),
            zi: poles(kernel.modes.poles_im),
            sr: sr.get_mut(start..).unwrap_or(&mut []),
            si: si.get_mut(start..).unwrap_or(&mut []),
            x,
        }
    }
}

/// Advances one lane.
#[inline(always)]
fn advance_lane(a: TailLane<'_>) {
    let poles = a.zr.iter().zip(a.zi);
    for ((sr, si), (&zr, &zi)) in a.sr.iter_mut().zip(a.si.iter_mut()).zip(poles) {
        (*sr, *si) = advance(zr, zi, *sr, *si, a.x);
    }
}

/// Advances two lanes of the same poles (two loads of one table): each
/// pole is loaded once.
#[inline(always)]
fn advance_lanes(a: TailLane<'_>, b: TailLane<'_>) {
    let poles = a.zr.iter().zip(a.zi);
    let states =
        a.sr.iter_mut()
            .zip(a.si.iter_mut())
            .zip(b.sr.iter_mut().zip(b.si.iter_mut()));
    for (((ar, ai), (br, bi)), (&zr, &zi)) in states.zip(poles) {
        (*ar, *ai) = advance(zr, zi, *ar, *ai, a.x);
        (*br, *bi) = advance(zr, zi, *br, *bi, b.x);
    }
}

/// Where a state stands: ring write position, phase accumulator, step count.
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Kernel, State, Table};
/// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
/// let table = Table::from_bytes(&TABLE.0)?;
/// let kernel = Kernel::new(&table);
/// let mut state = State::<3, 10, 0>::new(&kernel)?;
/// for _ in 0..3 {
///     state.push(&kernel, [0.0; 3])?;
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
    ///
    /// ```
    /// assert_eq!(railgreen_core::kernel::Cursor::default().steps(), 0);
    /// ```
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Phase accumulator q_n (Q0.32 fraction of the sleeper bay).
    ///
    /// ```
    /// assert_eq!(railgreen_core::kernel::Cursor::default().phase_q32(), 0);
    /// ```
    pub fn phase_q32(&self) -> u32 {
        self.phase
    }
}

/// The read-only configuration of the convolution: a validated table and
/// the constants derived from it. `Copy`, shared by any number of states.
///
/// ```
/// use railgreen_core::{Kernel, State, Table};
/// #[repr(C, align(4))]
/// struct Aligned<B: ?Sized>(B);
/// static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
///     env!("CARGO_MANIFEST_DIR"),
///     "/tests/data/tiny_i16.rgt" // N = 3, H = 5, no tail
/// )));
/// let table = Table::from_bytes(&TABLE.0)?;
/// let kernel = Kernel::new(&table);
/// assert_eq!((kernel.n_loads(), kernel.n_lags(), kernel.n_modes()), (3, 5, 0));
/// // two independent states on one configuration: a cosine and a sine run
/// let (mut cos, mut sin) = (State::<3, 10, 0>::new(&kernel)?, State::<3, 10, 0>::new(&kernel)?);
/// let w_cos = cos.step(&kernel, [1.0, 0.0, 0.0])?;
/// let w_sin = sin.step(&kernel, [0.0; 3])?;
/// assert!(w_cos.iter().all(|x| x.is_finite()) && w_sin == [0.0; 3]);
/// assert_eq!((cos.steps(), sin.steps()), (1, 1));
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
    pub(crate) ring_len: usize,
    pub(crate) modes: &'a [f32],
    pub(crate) mode_capacity: usize,
    pub(crate) cursor: Cursor,
}

/// Whether a state of `loads` rings of `ring_len` samples and `mode_capacity`
/// modes per load fits a configuration of `[N, H, M]`; else the mismatch.
pub(crate) fn fit_shape(
    [table_loads, table_lags, table_modes]: [usize; 3],
    loads: usize,
    ring_len: usize,
    mode_capacity: usize,
) -> Result<(), KernelError> {
    let fits = loads == table_loads
        && table_lags.checked_mul(2).is_some_and(|r| r <= ring_len)
        && table_modes <= mode_capacity;
    if fits {
        Ok(())
    } else {
        Err(KernelError::ShapeMismatch {
            table_loads,
            table_lags,
            table_modes,
            state_loads: loads,
            ring_len,
            mode_capacity,
        })
    }
}

impl<'t> Kernel<'t> {
    /// The configuration of `table`.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, Table};
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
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
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let table = Table::from_bytes(&TABLE.0)?;
    /// let kernel = Kernel::new(&table);
    /// assert_eq!(kernel.table().header(), table.header());
    /// assert_eq!(kernel.table().n_phases(), 3);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn table(&self) -> &Table<'t> {
        &self.table
    }

    /// Number of loads N.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// assert_eq!(kernel.n_loads(), 3);
    /// assert!(State::<2, 10, 0>::new(&kernel).is_err()); // a state for 2 loads does not fit
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn n_loads(&self) -> usize {
        self.n
    }

    /// Full-rate lags H: a state needs a ring of ≥ 2·H samples per load.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// assert_eq!(kernel.n_lags(), 5);
    /// assert!(State::<3, 10, 0>::new(&kernel).is_ok());
    /// assert!(State::<3, 9, 0>::new(&kernel).is_err()); // R = 9 < 2·H
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn n_lags(&self) -> usize {
        self.lags
    }

    /// Tail modes M: a state needs room for ≥ M modes per load.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// assert_eq!(kernel.n_modes(), 1);
    /// assert!(State::<1, 4, 1>::new(&kernel).is_ok());
    /// assert!(State::<1, 4, 0>::new(&kernel).is_err()); // no room for the mode
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn n_modes(&self) -> usize {
        self.modes.len()
    }

    /// Time step dt (s).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// assert_eq!(kernel.dt_s(), 1e-4); // step n is at t_n = n·dt
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn dt_s(&self) -> f64 {
        self.table.dt_s()
    }

    /// Phase φ = (V·t) mod d of the load set in the bay (m) at the cursor's
    /// phase accumulator q_n.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// assert_eq!(kernel.phase_m(state.cursor()), 0.0);
    /// state.push(&kernel, [0.0; 3])?; // one step: V·dt = 20 m/s · 0.1 ms = 2 mm
    /// assert!((kernel.phase_m(state.cursor()) - 2e-3).abs() < 1e-7);
    /// for _ in 1..300 {
    ///     state.push(&kernel, [0.0; 3])?;
    /// }
    /// assert!(kernel.phase_m(state.cursor()) < 1e-6); // 300 steps: one 0.6 m bay, wrapped
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn phase_m(&self, cursor: &Cursor) -> f32 {
        cursor.phase as f32 * (self.bay_m / PHASE_ONE_F32)
    }

    fn shape(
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
    fn row_index(&self, p: usize, k: usize, i: usize) -> usize {
        (p * self.n + k) * self.n + i
    }

    /// For rows r0 and r1 (the two stored phases):
    /// `Σ_{l=1}^{H-1} W(r, l) · past_l`, `past` newest first (m).
    #[inline(always)]
    fn head_dots(&self, r0: usize, r1: usize, past: &[f32]) -> (f32, f32) {
        let lags = |row: usize| row * self.lags + 1..(row + 1) * self.lags;
        match self.table.payload() {
            Payload::F32(w) => {
                let row = |r: usize| w.get(lags(r)).unwrap_or(&[]);
                dot2(row(r0), row(r1), past)
            }
            Payload::I16 { scales, values } => {
                let row = |r: usize| values.get(lags(r)).unwrap_or(&[]);
                let scale = |r: usize| scales.get(r).copied().unwrap_or(0.0);
                let (d0, d1) = dot2(row(r0), row(r1), past);
                (scale(r0) * d0, scale(r1) * d1)
            }
        }
    }

    /// The head dots `(h0, h1)` of rows r0 and r1 plus their tail dots
    /// `Σ_m a_m Re s_m + b_m Im s_m`, `tail` = `[Re s, Im s]` (m).
    #[inline(always)]
    fn plus_tail_dots(
        &self,
        (h0, h1): (f32, f32),
        r0: usize,
        r1: usize,
        tail: &[f32],
    ) -> (f32, f32) {
        if self.modes.is_empty() {
            (h0, h1)
        } else {
            let row = |r: usize| self.modes.coefficient_row(r).unwrap_or(&[]);
            let (t0, t1) = dot2(row(r0), row(r1), tail);
            (h0 + t0, h1 + t1)
        }
    }

    /// The lag-0 weight W_{k,i}(φ_p, 0) (m/N).
    #[inline(always)]
    pub(crate) fn lag0(&self, p: usize, k: usize, i: usize) -> f32 {
        let row = self.row_index(p, k, i);
        let r = row * self.lags;
        match self.table.payload() {
            Payload::F32(w) => w.get(r).copied().unwrap_or(0.0),
            Payload::I16 { scales, values } => {
                let scale = scales.get(row).copied().unwrap_or(0.0);
                scale * values.get(r).copied().map_or(0.0, f32::from)
            }
        }
    }

    pub(crate) fn history_into(&self, s: &Parts<'_>, out: &mut [f32]) {
        let rows = self.phase_rows(s.cursor.phase);
        for (k, out_k) in out.iter_mut().enumerate() {
            *out_k = self.history_at(s, rows, k);
        }
    }

    /// Displacement under load `k` due to the past loads, at the phase rows
    /// `(p0, p1, f)` of [`Self::phase_rows`].
    #[inline]
    pub(crate) fn history_at(&self, s: &Parts<'_>, rows: (usize, usize, f32), k: usize) -> f32 {
        self.history_by(s, rows, k, |_, r0, r1, past| self.head_dots(r0, r1, past))
    }

    /// Adds to `history` (N, m) this table's tail modes below `count` at
    /// phase row `p`: under load k, `Σ_i Σ_{m<count} a_m Re s_m + b_m Im s_m`
    /// of rows (p, k, i) — the second table's share of a split speed blend,
    /// whose states carry their speed weight. One row, not two interpolated
    /// in phase: the caller passes the nearer one (half the work; the
    /// speed-step report's `low_phase_error` bounds the share's phase error).
    #[inline(always)]
    pub(crate) fn add_low_tail_history(
        &self,
        s: &Parts<'_>,
        p: usize,
        count: usize,
        history: &mut [f32],
    ) {
        let (m, n) = (self.modes.len(), self.n);
        let c = count.min(m);
        // the first c of each half [a | b] of a row or of a load's states
        fn halves(x: &[f32], m: usize, c: usize) -> (&[f32], &[f32]) {
            let (a, b) = x.split_at_checked(m).unwrap_or((&[], &[]));
            (a.get(..c).unwrap_or(a), b.get(..c).unwrap_or(b))
        }
        let coefficients = self.modes.coefficients;
        let row = |k: usize, i: usize| {
            let start = 2 * m * self.row_index(p, k, i);
            halves(coefficients.get(start..).unwrap_or(&[]), m, c)
        };
        // two outputs at a time: each state is loaded once for four multiply–adds
        for (pair, h) in history.chunks_mut(2).enumerate() {
            let (k0, k1) = (2 * pair, (2 * pair + 1).min(n - 1));
            let mut acc = [0.0f32; 2];
            for i in 0..n {
                let states = s.modes.get(i * 2 * s.mode_capacity..).unwrap_or(&[]);
                let [t0, t1] = low_dot([row(k0, i), row(k1, i)], halves(states, m, c));
                acc[0] += t0;
                acc[1] += t1;
            }
            for (h, a) in h.iter_mut().zip(acc) {
                *h += a;
            }
        }
    }

    /// [`Self::history_at`] with the head rows of p0 and p1 read from
    /// `heads` (two cache slots of N·N rows × H lags, row (k·N + i)·H,
    /// lag 0 first) instead of the table; the tail is this table's.
    #[inline]
    pub(crate) fn cached_history_at(
        &self,
        s: &Parts<'_>,
        rows: (usize, usize, f32),
        (c0, c1): (&[f32], &[f32]),
        k: usize,
    ) -> f32 {
        let h = self.lags;
        self.history_by(s, rows, k, |i, _, _, past| {
            let j = k * self.n + i;
            let lags = j * h + 1..(j + 1) * h;
            let (a, b) = (c0.get(lags.clone()), c1.get(lags));
            dot2(a.unwrap_or(&[]), b.unwrap_or(&[]), past)
        })
    }

    /// The history sum over the sources i, with the head dots of rows
    /// (p0, k, i), (p1, k, i) from `head(i, r0, r1, past)`: one loop for
    /// table rows and cached rows, so that both run the same arithmetic.
    #[inline(always)]
    fn history_by<F: Fn(usize, usize, usize, &[f32]) -> (f32, f32)>(
        &self,
        s: &Parts<'_>,
        (p0, p1, f): (usize, usize, f32),
        k: usize,
        head: F,
    ) -> f32 {
        let g = 1.0 - f;
        let past_len = self.lags - 1;
        let tail_len = 2 * self.modes.len();
        let pos = s.cursor.pos;
        let mut acc = 0.0;
        for i in 0..self.n {
            let ring = i * s.ring_len + pos;
            let past = s.ring.get(ring..ring + past_len).unwrap_or(&[]);
            let modes = i * 2 * s.mode_capacity;
            let tail = s.modes.get(modes..modes + tail_len).unwrap_or(&[]);
            let (r0, r1) = (self.row_index(p0, k, i), self.row_index(p1, k, i));
            let (h0, h1) = self.plus_tail_dots(head(i, r0, r1, past), r0, r1, tail);
            acc += g * h0 + f * h1;
        }
        acc
    }

    /// The step's output under every load into `out` ([`Self::response_at`] for each k).
    #[inline]
    pub(crate) fn response_into(&self, s: &Parts<'_>, loads: &[f32], out: &mut [f32]) {
        let rows = self.phase_rows(s.cursor.phase);
        for (k, w_k) in out.iter_mut().enumerate() {
            *w_k = self.response_at(s, rows, loads, k);
        }
    }

    /// The step's output under load `k` at the phase rows `rows` of
    /// [`Self::phase_rows`]: the history plus the lag-0 weights
    /// times `loads` (the loads of this step, not yet pushed).
    #[inline]
    pub(crate) fn response_at(
        &self,
        s: &Parts<'_>,
        rows: (usize, usize, f32),
        loads: &[f32],
        k: usize,
    ) -> f32 {
        let (p0, p1, f) = rows;
        let g = 1.0 - f;
        let history = self.history_at(s, rows, k);
        history
            + loads.iter().enumerate().fold(0.0, |s, (i, p)| {
                s + (g * self.lag0(p0, k, i) + f * self.lag0(p1, k, i)) * p
            })
    }

    /// The current `loads` times the lag-0 weights of load `k` in the
    /// cache slots `heads` of phase rows `rows` (m).
    #[inline(always)]
    pub(crate) fn cached_instant_at(
        &self,
        (_, _, f): (usize, usize, f32),
        heads: (&[f32], &[f32]),
        loads: &[f32],
        k: usize,
    ) -> f32 {
        let g = 1.0 - f;
        loads.iter().enumerate().fold(0.0, |s, (i, p)| {
            let (a0, a1) = Self::cached_lag0(heads, self.lags, k * self.n + i);
            s + (g * a0 + f * a1) * p
        })
    }

    /// Lag 0 of row `j` (= k·N + i) in the two cache slots `heads` of rows of `lags` weights.
    #[inline(always)]
    pub(crate) fn cached_lag0((c0, c1): (&[f32], &[f32]), lags: usize, j: usize) -> (f32, f32) {
        let at = |c: &[f32]| c.get(j * lags).copied().unwrap_or(0.0);
        (at(c0), at(c1))
    }

    /// Writes `(1 − g)·W_a + g·W_b` of head weights `start..start + out.len()`
    /// (index ((p·N + k)·N + i)·H + l, the payload's own order) of tables `a`
    /// and `b` (same N, H, P) into `out`; i16 weights times their row scale.
    /// g = 0 copies `a` and g = 1 copies `b` exactly (finite weights). Two
    /// f32 tables blend as one run of weights, across rows and phases.
    pub(crate) fn blend_head_into(a: &Self, b: &Self, g: f32, start: usize, out: &mut [f32]) {
        let span = start..start.saturating_add(out.len());
        if let (Payload::F32(wa), Payload::F32(wb)) = (a.table.payload(), b.table.payload()) {
            blend_seg(1.0, wa.get(span.clone()), 1.0, wb.get(span), g, out);
            return;
        }
        let h = a.lags.max(1);
        let mut j = start;
        let mut rest = out;
        while !rest.is_empty() {
            let (r, l) = (j / h, j % h);
            let len = (h - l).min(rest.len());
            let (seg, tail) = rest.split_at_mut(len);
            let lags = j..j + len;
            let scale = |scales: &[f32]| scales.get(r).copied().unwrap_or(0.0);
            match (a.table.payload(), b.table.payload()) {
                (Payload::F32(wa), Payload::F32(wb)) => {
                    blend_seg(1.0, wa.get(lags.clone()), 1.0, wb.get(lags), g, seg)
                }
                (Payload::F32(wa), Payload::I16 { scales, values }) => blend_seg(
                    1.0,
                    wa.get(lags.clone()),
                    scale(scales),
                    values.get(lags),
                    g,
                    seg,
                ),
                (Payload::I16 { scales, values }, Payload::F32(wb)) => blend_seg(
                    scale(scales),
                    values.get(lags.clone()),
                    1.0,
                    wb.get(lags),
                    g,
                    seg,
                ),
                (
                    Payload::I16 { scales, values },
                    Payload::I16 {
                        scales: sb,
                        values: vb,
                    },
                ) => blend_seg(
                    scale(scales),
                    values.get(lags.clone()),
                    scale(sb),
                    vb.get(lags),
                    g,
                    seg,
                ),
            }
            j += len;
            rest = tail;
        }
    }

    /// The static response under load `k` to constant `loads` at phase `q`:
    /// every row's sum over its whole memory (head and tail) — the
    /// deflection of a standing load set, m.
    pub(crate) fn static_response_at(&self, q: u32, loads: &[f32], k: usize) -> f32 {
        let (p0, p1, f) = self.phase_rows(q);
        let g = 1.0 - f;
        loads.iter().enumerate().fold(0.0, |s, (i, p)| {
            let (r0, r1) = (self.row_index(p0, k, i), self.row_index(p1, k, i));
            s + (g * self.row_sum(r0) + f * self.row_sum(r1)) * p
        })
    }

    /// Σ_l W(r, l) over all lags of row `r`: the head's H weights plus the
    /// tail's geometric sums Σ_j z^j = 1/(1 − z) (m/N).
    fn row_sum(&self, r: usize) -> f32 {
        let lags = r * self.lags..(r + 1) * self.lags;
        let head = match self.table.payload() {
            Payload::F32(w) => w.get(lags).unwrap_or(&[]).iter().sum(),
            Payload::I16 { scales, values } => {
                let sum: f32 = values
                    .get(lags)
                    .unwrap_or(&[])
                    .iter()
                    .map(|&v| f32::from(v))
                    .sum();
                scales.get(r).copied().unwrap_or(0.0) * sum
            }
        };
        let m = self.modes.len();
        let coefficients = self.modes.coefficient_row(r).unwrap_or(&[]);
        let (a, b) = coefficients.split_at(m.min(coefficients.len()));
        let poles = self.modes.poles_re.iter().zip(self.modes.poles_im);
        let tail: f32 = a
            .iter()
            .zip(b)
            .zip(poles)
            .map(|((a, b), (&zr, &zi))| {
                // Re and Im of 1/(1 − z) = (1 − z̄)/|1 − z|²
                let (u, v) = (1.0 - zr, zi);
                let den = u * u + v * v;
                (a * u + b * v) / den
            })
            .sum();
        head + tail
    }

    pub(crate) fn instant_into(&self, cursor: &Cursor, out: &mut [f32]) {
        let (p0, p1, f) = self.phase_rows(cursor.phase);
        let g = 1.0 - f;
        for (r, a) in out.iter_mut().enumerate() {
            let (k, i) = (r / self.n.max(1), r % self.n.max(1));
            *a = g * self.lag0(p0, k, i) + f * self.lag0(p1, k, i);
        }
    }

    /// The static compliance at phase `q` into `out` (N·N, row-major, m/N):
    /// [`Self::static_response_at`] is `Σ_i out[k·N + i] · P_i`.
    pub(crate) fn static_instant_into(&self, q: u32, out: &mut [f32]) {
        let (p0, p1, f) = self.phase_rows(q);
        let g = 1.0 - f;
        for (r, a) in out.iter_mut().enumerate() {
            let (k, i) = (r / self.n.max(1), r % self.n.max(1));
            let (r0, r1) = (self.row_index(p0, k, i), self.row_index(p1, k, i));
            *a = g * self.row_sum(r0) + f * self.row_sum(r1);
        }
    }

    pub(crate) fn check(loads: &[f32]) -> Result<(), KernelError> {
        match loads.iter().position(|x| !x.is_finite()) {
            Some(load) => Err(KernelError::NonFiniteLoad { load }),
            None => Ok(()),
        }
    }

    /// The tail recursions `(Re s, Im s)` of load `i` (M each) in a state's
    /// mode storage with `capacity` modes per load.
    fn tail_mut<'a>(
        &self,
        modes: &'a mut [f32],
        i: usize,
        capacity: usize,
    ) -> (&'a mut [f32], &'a mut [f32]) {
        let m = self.modes.len();
        let start = i * 2 * capacity;
        let tail = modes.get_mut(start..start + 2 * m).unwrap_or(&mut []);
        tail.split_at_mut(m.min(tail.len()))
    }

    /// Writes `loads` at lag 0, moves the oldest head sample (lag H − 1)
    /// into the tail recursion, advances the phase. Loads are checked.
    fn push_into(&self, s: &mut StateView<'_>, loads: &[f32]) {
        let pos = Self::push_ring(self.lags, s.ring, s.ring_len, &mut s.cursor.pos, loads);
        let all = 0..self.modes.len();
        self.push_tails(
            s.ring,
            s.ring_len,
            pos,
            (s.modes, s.mode_capacity),
            all,
            1.0,
        );
        let c = &mut *s.cursor;
        c.phase = c.phase.wrapping_add(self.phase_step);
        c.steps = c.steps.wrapping_add(1);
    }

    /// Moves the ring's write position back one sample and writes `loads`
    /// there (twice, `lags` apart, so that lags 0..H−1 stay contiguous).
    /// Returns the new position.
    pub(crate) fn push_ring(
        lags: usize,
        ring: &mut [f32],
        ring_len: usize,
        pos: &mut usize,
        loads: &[f32],
    ) -> usize {
        *pos = if *pos == 0 { lags - 1 } else { *pos - 1 };
        let (a, b) = (*pos, *pos + lags);
        for (i, &x) in loads.iter().enumerate() {
            let ring = ring
                .get_mut(i * ring_len..(i + 1) * ring_len)
                .unwrap_or(&mut []);
            if let Some(v) = ring.get_mut(a) {
                *v = x;
            }
            if let Some(v) = ring.get_mut(b) {
                *v = x;
            }
        }
        *pos
    }

    /// Feeds the sample leaving the head (lag H − 1 at ring position
    /// `pos`) of every load, times `weight`, into this table's tail
    /// recursions `modes` (clamped to its M) in `tails`.
    ///
    /// Loads go in pairs so that each pole is loaded once for two
    /// recursions (on the M7 about 10 instead of 14.5 instructions per mode
    /// and load); the arithmetic of each recursion is the same, so are
    /// the bits. The constant-speed step feeds all modes with weight 1 (a
    /// product the compiler drops); a split speed blend feeds the low modes
    /// with their table's speed weight. (Call it with a constant start, 0
    /// where it can be: a start known only at run time measured ≈ 300
    /// instructions dearer on the M7 for the whole tail.)
    #[inline(always)]
    pub(crate) fn push_tails(
        &self,
        ring: &[f32],
        ring_len: usize,
        pos: usize,
        (tails, mode_capacity): (&mut [f32], usize),
        modes: Range<usize>,
        weight: f32,
    ) {
        let sample = self.leaving_head(ring, ring_len, pos);
        let mut slots = tails
            .chunks_exact_mut((2 * mode_capacity).max(1))
            .take(self.n)
            .enumerate();
        while let Some((i, a)) = slots.next() {
            let a = TailLane::new(self, a, weight * sample(i), modes.clone());
            match slots.next() {
                Some((j, b)) => {
                    let b = TailLane::new(self, b, weight * sample(j), modes.clone());
                    advance_lanes(a, b);
                }
                None => advance_lane(a),
            }
        }
    }

    /// How many of this table's tail modes [`SpeedBlend::LinearLowModes`]
    /// with its split at `split_hz` (0 ..= the Nyquist frequency) blends from
    /// both bracket tables: the leading run of modes that decay faster than
    /// [`FAST_MODE_DECAY_PER_S`] or lie at or below the split (writers store
    /// the fast ones first, then the others in increasing frequency) — the
    /// count the speed kernel takes, for reports that estimate its error.
    ///
    /// [`SpeedBlend::LinearLowModes`]: crate::SpeedBlend::LinearLowModes
    /// [`FAST_MODE_DECAY_PER_S`]: crate::schedule::FAST_MODE_DECAY_PER_S
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Kernel, Table};
    /// // tests/data/modal_f32.rgt: one real mode z = 0.5 (0 Hz)
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// assert_eq!(kernel.low_modes(0.0), 1); // at 0 Hz, and decaying fast
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn low_modes(&self, split_hz: f32) -> usize {
        let dt = self.dt_s();
        let angle = crate::schedule::split_angle(split_hz, dt as f32);
        self.modes_below(angle, crate::schedule::fast_modulus2(dt))
    }

    /// How many leading modes a split blend takes as low: the run of poles
    /// from mode 0 with |z|² ≤ `fast_modulus2` (fast-decaying) or arg z ≤ θ,
    /// θ given as `(cos θ, sin θ)`, 0 ≤ θ ≤ π (θ = 2π·f·dt for a frequency
    /// f). Writers store the fast modes first, then the others in
    /// increasing arg z.
    pub(crate) fn modes_below(&self, (cos_t, sin_t): (f32, f32), fast_modulus2: f32) -> usize {
        let poles = self.modes.poles_re.iter().zip(self.modes.poles_im);
        // arg z ≤ θ for Im z ≥ 0: z lies clockwise of the ray at θ
        poles
            .take_while(|&(&re, &im)| {
                re * re + im * im <= fast_modulus2 || cos_t * im - sin_t * re <= 0.0
            })
            .count()
    }

    /// The sample of load `i` at lag H − 1 (ring position `pos`): the one
    /// that leaves the head and enters the tail this step.
    #[inline(always)]
    fn leaving_head<'r>(
        &self,
        ring: &'r [f32],
        ring_len: usize,
        pos: usize,
    ) -> impl Fn(usize) -> f32 + 'r {
        let lags = self.lags;
        move |i: usize| {
            ring.get(i * ring_len + pos + lags - 1)
                .copied()
                .unwrap_or(0.0)
        }
    }

    /// Displacement under each load due to the past loads only (head lags
    /// 1..H−1 and the tail), at the state's phase (m), into `out` (N).
    ///
    /// Errors: [`KernelError::ShapeMismatch`] if the state or `out` does not fit.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<1, 4, 1>::new(&kernel)?;
    /// let mut view = state.view();
    /// let mut h = [0.0f32; 1];
    /// kernel.history(&view, &mut h)?;
    /// assert_eq!(h, [0.0]); // an unloaded track
    /// kernel.push(&mut view, &[1.0])?; // a 1 N pulse
    /// kernel.history(&view, &mut h)?;
    /// assert!((h[0] - 2e-9).abs() < 1e-15); // W(φ, 1) m/N · 1 N
    /// assert!(kernel.history(&view, &mut [0.0; 2]).is_err()); // N = 1 outputs
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn history(&self, state: &StateView<'_>, out: &mut [f32]) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(out.len(), state.ring_len, state.mode_capacity)?;
        self.history_into(&state.parts(), out);
        Ok(())
    }

    /// Lag-0 weights at the state's phase (m/N) into `out` (N·N, row-major
    /// `out[k·N + i]`): displacement under load k per newton of the
    /// *current* load i, so that `w = history + A·P`.
    ///
    /// Errors: [`KernelError::ShapeMismatch`] if `out.len() ≠ N²`.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<1, 4, 1>::new(&kernel)?;
    /// let mut a = [0.0f32; 1]; // N·N
    /// kernel.instant(&state.view(), &mut a)?;
    /// assert_eq!(a, [4e-9]); // W(φ_0, 0) at phase 0
    /// for _ in 0..75 {
    ///     state.push(&kernel, [0.0])?; // 75 steps of 2 mm: a quarter of the bay
    /// }
    /// kernel.instant(&state.view(), &mut a)?;
    /// assert!((a[0] - 3.5e-9).abs() < 1e-15); // halfway between φ_0 = 0 and φ_1 = d/2 (3e-9)
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn instant(&self, state: &StateView<'_>, out: &mut [f32]) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        if out.len() != self.n * self.n {
            return Err(KernelError::ShapeMismatch {
                table_loads: self.n,
                table_lags: self.lags,
                table_modes: self.modes.len(),
                state_loads: out.len(),
                ring_len: state.ring_len,
                mode_capacity: state.mode_capacity,
            });
        }
        self.instant_into(state.cursor, out);
        Ok(())
    }

    /// Appends the current step's loads P_i(t_n) (N) and advances the phase
    /// by one step. Non-finite loads are rejected and leave the state unchanged.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// let mut view = state.view();
    /// kernel.push(&mut view, &[75e3; 3])?;
    /// assert_eq!(view.cursor().steps(), 1);
    /// assert!(kernel.push(&mut view, &[f32::NAN, 0.0, 0.0]).is_err());
    /// assert_eq!(view.cursor().steps(), 1); // refused: state unchanged
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn push(&self, state: &mut StateView<'_>, loads: &[f32]) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        Self::check(loads)?;
        self.push_into(state, loads);
        Ok(())
    }

    /// One step: the rail displacement under each load (m) into `out`,
    /// `history + instant · loads`, then pushes `loads` (N). Non-finite
    /// loads are rejected and leave the state unchanged.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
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
        Self::check(loads)?;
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
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<1, 4, 1>::new(&kernel)?;
    /// let mut view = state.view();
    /// kernel.prefill(&mut view, &[1e5])?; // 100 kN acting forever
    /// let mut h = [0.0f32; 1];
    /// kernel.history(&view, &mut h)?;
    /// // Σ_{l≥1} W(φ, l)·P: head lag 1 (2e-9 m/N) plus the whole tail, 1e-9/(1 − 0.5)
    /// assert!((h[0] - 4e-4).abs() < 1e-10);
    /// assert_eq!(view.cursor().steps(), 0); // step count (and phase) kept
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn prefill(&self, state: &mut StateView<'_>, loads: &[f32]) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        Self::check(loads)?;
        for (i, &x) in loads.iter().enumerate() {
            if let Some(ring) = state
                .ring
                .get_mut(i * state.ring_len..(i + 1) * state.ring_len)
            {
                ring.fill(x);
            }
        }
        self.prefill_tails(state.modes, state.mode_capacity, loads);
        Ok(())
    }

    /// This table's tail recursions in `modes` (`mode_capacity` per load) in
    /// the steady state of the constant `loads`: `x / (1 − z)` per mode.
    pub(crate) fn prefill_tails(&self, modes: &mut [f32], mode_capacity: usize, loads: &[f32]) {
        for (i, &x) in loads.iter().enumerate() {
            let (re, im) = self.tail_mut(modes, i, mode_capacity);
            let poles = self.modes.poles_re.iter().zip(self.modes.poles_im);
            for ((re, im), (&zr, &zi)) in re.iter_mut().zip(im.iter_mut()).zip(poles) {
                // x / (1 − z) = x (1 − z̄) / |1 − z|²
                let (u, v) = (1.0 - zr, zi);
                let den = u * u + v * v;
                *re = x * u / den;
                *im = x * v / den;
            }
        }
    }
}

/// Size-erased view of a kernel state: N rings of `ring_len` samples and N
/// tail slots of `2·mode_capacity` values in caller storage, and a cursor.
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
/// use railgreen_core::{Kernel, Table};
/// use railgreen_core::kernel::{Cursor, StateView};
/// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
/// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
/// // storage for N = 1 load: a ring of 2·H = 4 samples, 2·M = 2 tail values
/// let (mut ring, mut modes, mut cursor) = ([0.0f32; 4], [0.0f32; 2], Cursor::default());
/// let mut view = StateView::new(&mut ring, &mut modes, &mut cursor, 1, 4, 1).ok_or("sizes")?;
/// let mut w = [0.0f32; 1];
/// kernel.step(&mut view, &[1e5], &mut w)?;
/// assert!((w[0] - 4e-4).abs() < 1e-10);
/// assert_eq!(cursor.steps(), 1); // the view wrote to the caller's storage
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct StateView<'s> {
    ring: &'s mut [f32],
    modes: &'s mut [f32],
    cursor: &'s mut Cursor,
    loads: usize,
    ring_len: usize,
    mode_capacity: usize,
}

impl<'s> StateView<'s> {
    /// A view of `loads` rings of `ring_len` samples (`ring`, `loads·ring_len`
    /// values) and tail slots of `2·mode_capacity` values (`modes`,
    /// `loads·2·mode_capacity` values). `None` if a slice has the wrong length.
    ///
    /// ```
    /// use railgreen_core::kernel::{Cursor, StateView};
    /// let (mut ring, mut modes, mut cursor) = ([0.0f32; 2 * 16], [0.0f32; 2 * 2 * 4], Cursor::default());
    /// assert!(StateView::new(&mut ring, &mut modes, &mut cursor, 2, 16, 4).is_some());
    /// ```
    pub fn new(
        ring: &'s mut [f32],
        modes: &'s mut [f32],
        cursor: &'s mut Cursor,
        loads: usize,
        ring_len: usize,
        mode_capacity: usize,
    ) -> Option<Self> {
        let fits = loads.checked_mul(ring_len) == Some(ring.len())
            && loads
                .checked_mul(mode_capacity)
                .and_then(|x| x.checked_mul(2))
                == Some(modes.len());
        fits.then_some(Self {
            ring,
            modes,
            cursor,
            loads,
            ring_len,
            mode_capacity,
        })
    }

    fn parts(&self) -> Parts<'_> {
        Parts {
            ring: self.ring,
            ring_len: self.ring_len,
            modes: self.modes,
            mode_capacity: self.mode_capacity,
            cursor: *self.cursor,
        }
    }

    /// The cursor: step count and phase.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let table = Table::from_bytes(&TABLE.0)?;
    /// let kernel = Kernel::new(&table);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// let mut view = state.view();
    /// kernel.push(&mut view, &[0.0; 3])?;
    /// assert_eq!(view.cursor().steps(), 1);
    /// assert_eq!(view.cursor().phase_q32(), table.phase_step());
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn cursor(&self) -> &Cursor {
        self.cursor
    }

    /// Back to the unloaded track at phase 0 and step 0.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table, kernel::Cursor};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// let mut view = state.view();
    /// kernel.push(&mut view, &[1e5; 3])?;
    /// view.reset();
    /// assert_eq!(*view.cursor(), Cursor::default());
    /// let mut h = [1.0f32; 3];
    /// kernel.history(&view, &mut h)?;
    /// assert_eq!(h, [0.0; 3]); // the loads are forgotten
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn reset(&mut self) {
        self.ring.fill(0.0);
        self.modes.fill(0.0);
        *self.cursor = Cursor::default();
    }
}

/// A kernel state in const-generic arrays: `N` loads, rings of `R ≥ 2·H`
/// samples, room for `M ≥` the table's modes. `N·(R + 2M)·4` bytes plus a
/// few words; no allocation.
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Kernel, State, Table};
/// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
/// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
/// // N = 3 loads, rings of R = 10 = 2·H samples, no tail modes
/// let mut state = State::<3, 10, 0>::new(&kernel)?;
/// state.prefill(&kernel, [75e3; 3])?;
/// let snapshot = state.clone(); // plain data: a clone is a snapshot
/// let w = state.step(&kernel, [76e3, 75e3, 75e3])?;
/// assert_eq!(snapshot.clone().step(&kernel, [76e3, 75e3, 75e3])?, w); // the same bits
/// assert_eq!((state.steps(), snapshot.steps()), (1, 0));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct State<const N: usize, const R: usize, const M: usize> {
    ring: [[f32; R]; N],
    modes: [[[f32; M]; 2]; N],
    cursor: Cursor,
}

impl<const N: usize, const R: usize, const M: usize> State<N, R, M> {
    /// An unloaded track at phase 0 for `kernel`.
    ///
    /// Errors: [`KernelError::ShapeMismatch`] if N differs from the table's,
    /// `R < 2·H` or `M` is below the table's mode count.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, KernelError, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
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
            modes: [[[0.0; M]; 2]; N],
            cursor: Cursor::default(),
        })
    }

    /// The size-erased view of this state.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// state.push(&kernel, [1e5, 0.0, 0.0])?;
    /// let mut h = [0.0f32; 3]; // the slice API of `Kernel` on the view ...
    /// kernel.history(&state.view(), &mut h)?;
    /// assert_eq!(h, state.history(&kernel)?); // ... is the array API of `State`
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn view(&mut self) -> StateView<'_> {
        StateView {
            ring: self.ring.as_flattened_mut(),
            modes: self.modes.as_flattened_mut().as_flattened_mut(),
            cursor: &mut self.cursor,
            loads: N,
            ring_len: R,
            mode_capacity: M,
        }
    }

    fn parts(&self) -> Parts<'_> {
        Parts {
            ring: self.ring.as_flattened(),
            ring_len: R,
            modes: self.modes.as_flattened().as_flattened(),
            mode_capacity: M,
            cursor: self.cursor,
        }
    }

    /// The cursor: step count and phase.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// state.push(&kernel, [0.0; 3])?;
    /// assert_eq!(state.cursor().steps(), state.steps());
    /// assert_eq!(state.cursor().phase_q32(), state.phase_q32());
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn cursor(&self) -> &Cursor {
        &self.cursor
    }

    /// Number of steps pushed since construction or [`reset`](Self::reset).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// state.push(&kernel, [0.0; 3])?;
    /// state.step(&kernel, [0.0; 3])?;
    /// state.prefill(&kernel, [75e3; 3])?; // not a step
    /// assert_eq!(state.steps(), 2);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn steps(&self) -> u64 {
        self.cursor.steps
    }

    /// Current phase accumulator q_n (Q0.32 fraction of the sleeper bay).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let table = Table::from_bytes(&TABLE.0)?;
    /// let kernel = Kernel::new(&table);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// for _ in 0..300 {
    ///     state.push(&kernel, [0.0; 3])?;
    /// }
    /// // q_n = n·phase_step, wrapping: 300 steps of 2 mm are one 0.6 m bay
    /// assert_eq!(state.phase_q32(), 300u32.wrapping_mul(table.phase_step()));
    /// assert!(state.phase_q32() < 1000); // back at the start of the bay (of 2^32)
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn phase_q32(&self) -> u32 {
        self.cursor.phase
    }

    /// Back to the unloaded track at phase 0 and step 0.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// state.prefill(&kernel, [75e3; 3])?;
    /// state.push(&kernel, [75e3; 3])?;
    /// state.reset();
    /// assert_eq!((state.steps(), state.phase_q32()), (0, 0));
    /// assert_eq!(state.history(&kernel)?, [0.0; 3]);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn reset(&mut self) {
        self.view().reset();
    }

    /// Displacement under each load due to past loads only (m); see
    /// [`Kernel::history`]. Errors: [`KernelError::ShapeMismatch`] if
    /// `kernel`'s table does not fit this state.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<1, 4, 1>::new(&kernel)?;
    /// assert_eq!(state.history(&kernel)?, [0.0]); // an unloaded track
    /// state.push(&kernel, [1.0])?; // a 1 N pulse
    /// state.push(&kernel, [0.0])?;
    /// let h = state.history(&kernel)?; // the pulse two steps ago, in the tail
    /// assert!((h[0] - 1e-9).abs() < 1e-15); // W(φ, 2) = a·z^0 (m/N)
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn history(&self, kernel: &Kernel<'_>) -> Result<[f32; N], KernelError> {
        kernel.shape(N, R, M)?;
        let mut out = [0.0; N];
        kernel.history_into(&self.parts(), &mut out);
        Ok(out)
    }

    /// Lag-0 weights `A[k][i]` at the current phase (m/N); see
    /// [`Kernel::instant`]. Errors: as [`history`](Self::history).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let table = Table::from_bytes(&TABLE.0)?;
    /// let kernel = Kernel::new(&table);
    /// let state = State::<3, 10, 0>::new(&kernel)?;
    /// let a = state.instant(&kernel)?; // at phase 0: the lag-0 weights of stored phase 0
    /// for (k, row) in a.iter().enumerate() {
    ///     for (i, &a_ki) in row.iter().enumerate() {
    ///         assert_eq!(Some(a_ki), table.row(0, k, i).and_then(|r| r.weight(0)));
    ///     }
    /// }
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn instant(&self, kernel: &Kernel<'_>) -> Result<[[f32; N]; N], KernelError> {
        kernel.shape(N, R, M)?;
        let mut a = [[0.0; N]; N];
        kernel.instant_into(&self.cursor, a.as_flattened_mut());
        Ok(a)
    }

    /// Appends the current loads (N); see [`Kernel::push`].
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// state.push(&kernel, [75e3; 3])?;
    /// assert_eq!(state.steps(), 1);
    /// assert!(state.push(&kernel, [0.0, 0.0, f32::INFINITY]).is_err());
    /// assert_eq!(state.steps(), 1); // refused: state unchanged
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn push(&mut self, kernel: &Kernel<'_>, loads: [f32; N]) -> Result<(), KernelError> {
        kernel.push(&mut self.view(), &loads)
    }

    /// One step: displacement under each load (m); see [`Kernel::step`].
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, no tail
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<3, 10, 0>::new(&kernel)?;
    /// state.push(&kernel, [1e5, 2e5, 3e5])?;
    /// let (h, a) = (state.history(&kernel)?, state.instant(&kernel)?);
    /// let p = [7e4, 7.5e4, 8e4];
    /// let w = state.step(&kernel, p)?; // w = history + A·P
    /// for k in 0..3 {
    ///     let want = h[k] + a[k].iter().zip(p).map(|(a, p)| a * p).sum::<f32>();
    ///     assert!((w[k] - want).abs() < 1e-9);
    /// }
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
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Kernel, State, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = State::<1, 4, 1>::new(&kernel)?;
    /// state.prefill(&kernel, [1e5])?; // 100 kN acting forever
    /// for _ in 0..10 {
    ///     // the steady state: head lag 1 plus the whole tail, (2e-9 + 2e-9) m/N · P
    ///     assert!((state.history(&kernel)?[0] - 4e-4).abs() < 1e-10);
    ///     state.step(&kernel, [1e5])?;
    /// }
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
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{HeapState, Kernel, Table};
/// let table = Table::from_bytes(&TABLE.0)?;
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
    ring: std::vec::Vec<f32>,
    modes: std::vec::Vec<f32>,
    cursor: Cursor,
    loads: usize,
    ring_len: usize,
    mode_capacity: usize,
}

#[cfg(feature = "std")]
impl HeapState {
    /// An unloaded track at phase 0 for `kernel`: N rings of 2·H samples and
    /// N tail slots of M modes.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{HeapState, Kernel, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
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
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{HeapState, Kernel, Table};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1
    /// let kernel = Kernel::new(&Table::from_bytes(&TABLE.0)?);
    /// let mut state = HeapState::new(&kernel);
    /// let mut view = state.view();
    /// kernel.prefill(&mut view, &[1e5])?; // 100 kN acting forever
    /// let mut h = [0.0f32; 1];
    /// kernel.history(&view, &mut h)?;
    /// assert!((h[0] - 4e-4).abs() < 1e-10); // the steady state, as with a `State`
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn view(&mut self) -> StateView<'_> {
        StateView {
            ring: &mut self.ring,
            modes: &mut self.modes,
            cursor: &mut self.cursor,
            loads: self.loads,
            ring_len: self.ring_len,
            mode_capacity: self.mode_capacity,
        }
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
    use crate::error::KernelError;
    use crate::table::Storage;
    use crate::test_table::{AlignedBuf, Spec, encode, expanded_weights};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::vec::Vec;

    const U: f64 = f32::EPSILON as f64 / 2.0; // unit roundoff of f32, 2^-24

    /// A configuration and one state, with the single-state API the tests use.
    #[derive(Clone, Debug)]
    struct Run<'t, const N: usize, const R: usize, const M: usize = 0> {
        k: Kernel<'t>,
        s: State<N, R, M>,
    }

    impl<'t, const N: usize, const R: usize, const M: usize> Run<'t, N, R, M> {
        fn new(t: &Table<'t>) -> Result<Self, KernelError> {
            let k = Kernel::new(t);
            Ok(Self {
                s: State::new(&k)?,
                k,
            })
        }
        fn step(&mut self, p: [f32; N]) -> Result<[f32; N], KernelError> {
            self.s.step(&self.k, p)
        }
        fn push(&mut self, p: [f32; N]) -> Result<(), KernelError> {
            self.s.push(&self.k, p)
        }
        fn prefill(&mut self, p: [f32; N]) -> Result<(), KernelError> {
            self.s.prefill(&self.k, p)
        }
        fn history(&self) -> [f32; N] {
            self.s.history(&self.k).unwrap()
        }
        fn instant(&self) -> [[f32; N]; N] {
            self.s.instant(&self.k).unwrap()
        }
        fn steps(&self) -> u64 {
            self.s.steps()
        }
        fn phase_q32(&self) -> u32 {
            self.s.phase_q32()
        }
        fn phase_m(&self) -> f32 {
            self.k.phase_m(self.s.cursor())
        }
        fn reset(&mut self) {
            self.s.reset();
        }
    }

    /// Direct f64 evaluation of the documented convolution from the stored
    /// weights: step n, loads `hist[m]` for m ≤ n (`before` for m < 0).
    /// Returns (w_k, T_k = Σ |W P| over both interpolated rows, ‖W P‖₂).
    struct Reference {
        w: Vec<f64>,
        n: usize,
        p: usize,
        l: usize,
        step: u32,
    }

    impl Reference {
        fn new(t: &Table<'_>) -> Self {
            Self::expanded(t, t.n_lags())
        }

        /// The tail expanded to `lags` lags (≥ H) in f64.
        fn expanded(t: &Table<'_>, lags: usize) -> Self {
            Self {
                w: expanded_weights(t, lags),
                n: t.n_loads(),
                p: t.n_phases(),
                l: lags,
                step: t.phase_step(),
            }
        }

        fn at(&self, step: usize, hist: &[Vec<f32>], before: &[f32], k: usize) -> (f64, f64, f64) {
            let q = (step as u64 * u64::from(self.step)) % (1u64 << 32);
            let x = q * self.p as u64;
            let p0 = (x >> 32) as usize;
            let p1 = (p0 + 1) % self.p;
            let f = (x % (1u64 << 32)) as f64 / crate::table::PHASE_ONE;
            let (mut w, mut t, mut s2) = (0.0, 0.0, 0.0);
            for i in 0..self.n {
                for lag in 0..self.l {
                    let load = if lag <= step {
                        hist[step - lag][i]
                    } else {
                        before[i]
                    };
                    let load = f64::from(load);
                    let w0 = self.w[((p0 * self.n + k) * self.n + i) * self.l + lag];
                    let w1 = self.w[((p1 * self.n + k) * self.n + i) * self.l + lag];
                    w += ((1.0 - f) * w0 + f * w1) * load;
                    t += (w0.abs() + w1.abs()) * load.abs();
                    s2 += (w0 * load).powi(2) + (w1 * load).powi(2);
                }
            }
            (w, t, s2.sqrt())
        }
    }

    fn random_table(spec: &Spec, seed: u64) -> Vec<u8> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let w: Vec<f64> = (0..spec.p * spec.n * spec.n * spec.l)
            .map(|_| rng.random_range(-1.0..1.0) * 1e-9)
            .collect();
        encode(spec, &w)
    }

    fn random_loads(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1e5f32..1e5)).collect()
    }

    /// Runs `steps` random steps and returns (max |err|/T, rms |err|/‖WP‖₂,
    /// max |err| / bound), checking the rigorous bound at every step.
    fn compare<const N: usize, const R: usize>(
        bytes: &[u8],
        steps: usize,
        seed: u64,
    ) -> (f64, f64, f64) {
        let t = Table::from_bytes(bytes).unwrap();
        let reference = Reference::new(&t);
        let mut kernel = Run::<N, R>::new(&t).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut hist = Vec::new();
        // Rigorous worst case (Higham, Accuracy and Stability, §3.1): every
        // computed term W·P passes through at most m roundings: the product,
        // ⌈(L−1)/4⌉ additions in its lane, 2 lane combinations + the tail,
        // the i16 scale, the interpolation coefficient, 2N − 1 additions over
        // sources and rows and N additions of the instantaneous part:
        // m ≤ ⌈L/4⌉ + 7 + 3N. The coefficient f itself is rounded to f32
        // (relative u) and 1 − f adds at most u absolute: 2u·T more.
        let m = (t.n_lags().div_ceil(4) + 7 + 3 * N) as f64;
        let gamma = m * U / (1.0 - m * U) + 2.0 * U;
        let (mut max_rel_t, mut sum_sq, mut count, mut max_frac) = (0.0f64, 0.0, 0usize, 0.0f64);
        for n in 0..steps {
            let loads: [f32; N] = random_loads(&mut rng, N).try_into().unwrap();
            hist.push(loads.to_vec());
            let w = kernel.step(loads).unwrap();
            for (k, wk) in w.iter().enumerate() {
                let (want, tsum, norm2) = reference.at(n, &hist, &[0.0; N], k);
                let err = (f64::from(*wk) - want).abs();
                assert!(
                    err <= gamma * tsum + 1e-30,
                    "step {n} load {k}: err {err:e} > bound {:e}",
                    gamma * tsum
                );
                max_rel_t = max_rel_t.max(err / tsum);
                max_frac = max_frac.max(err / (gamma * tsum));
                if n >= t.n_lags() {
                    sum_sq += (err / norm2).powi(2);
                    count += 1;
                }
            }
        }
        (max_rel_t, (sum_sq / count.max(1) as f64).sqrt(), max_frac)
    }

    #[test]
    fn f32_accumulation_error_is_bounded_for_4096_lags() {
        let spec = Spec {
            n: 2,
            p: 5,
            l: 4096,
            ..Spec::default()
        };
        let bytes = AlignedBuf::new(&random_table(&spec, 7));
        let (max_rel_t, rms_rel, max_frac) = compare::<2, 8192>(bytes.as_slice(), 3 * 4096, 11);
        std::println!(
            "L = 4096, N = 2: max |err|/Σ|WP| = {max_rel_t:.3e}, rms |err|/‖WP‖₂ = {rms_rel:.3e}, \
             max err / rigorous bound = {max_frac:.3e}"
        );
        // Statistical bound for zero-mean random data: rounding errors of the
        // partial sums are independent, each lane of n = L/4 terms
        // contributes u·σ·n/√6 (rms), four lanes and 2N dots add in
        // quadrature, while ‖WP‖₂ = σ·√(2N·L): ratio ≈ u·√L/(2√6) = 7.8e-7.
        // 1e-5 is a 13× margin.
        let predicted = U * 4096f64.sqrt() / (2.0 * 6f64.sqrt());
        assert!(
            rms_rel < 1e-5,
            "rms {rms_rel:e} (predicted ≈ {predicted:e})"
        );
    }

    #[test]
    fn i16_storage_matches_its_own_stored_weights() {
        let spec = Spec {
            n: 3,
            p: 4,
            l: 300,
            storage: Storage::I16,
            ..Spec::default()
        };
        let bytes = AlignedBuf::new(&random_table(&spec, 3));
        compare::<3, 600>(bytes.as_slice(), 1000, 5);
    }

    #[test]
    fn ring_wraps_at_block_edges() {
        // L = 1 (no history at all), L = R/2 exactly, R > 2L, many wraps.
        let one = Spec {
            n: 2,
            p: 3,
            l: 1,
            ..Spec::default()
        };
        let b = AlignedBuf::new(&random_table(&one, 1));
        compare::<2, 2>(b.as_slice(), 50, 2);
        let t = Table::from_bytes(b.as_slice()).unwrap();
        let k = Run::<2, 2>::new(&t).unwrap();
        assert_eq!(k.history(), [0.0; 2]);
        let half = Spec {
            n: 2,
            p: 3,
            l: 8,
            ..Spec::default()
        };
        let b = AlignedBuf::new(&random_table(&half, 3));
        compare::<2, 16>(b.as_slice(), 1000, 4);
        let odd = Spec {
            n: 1,
            p: 2,
            l: 7,
            ..Spec::default()
        };
        let b = AlignedBuf::new(&random_table(&odd, 5));
        compare::<1, 64>(b.as_slice(), 1000, 6);
    }

    #[test]
    fn shape_mismatch_is_rejected() {
        let spec = Spec {
            n: 2,
            p: 1,
            l: 8,
            ..Spec::default()
        };
        let b = AlignedBuf::new(&random_table(&spec, 1));
        let t = Table::from_bytes(b.as_slice()).unwrap();
        assert!(Run::<2, 16>::new(&t).is_ok());
        let e = Run::<2, 15>::new(&t).unwrap_err();
        assert_eq!(
            e,
            KernelError::ShapeMismatch {
                table_loads: 2,
                table_lags: 8,
                table_modes: 0,
                state_loads: 2,
                ring_len: 15,
                mode_capacity: 0,
            }
        );
        assert!(matches!(
            Run::<3, 16>::new(&t),
            Err(KernelError::ShapeMismatch { .. })
        ));
        // a state of the wrong shape is refused by every operation, not misread
        let k = Kernel::new(&t);
        assert!(State::<3, 16, 0>::new(&k).is_err());
        assert!(State::<2, 16, 0>::new(&k).unwrap().history(&k).is_ok());
        // a state made for a shorter table is refused by this one's kernel
        let shorter = Spec {
            l: 4,
            ..spec.clone()
        };
        let b4 = AlignedBuf::new(&random_table(&shorter, 2));
        let t4 = Table::from_bytes(b4.as_slice()).unwrap();
        let s4 = State::<2, 8, 0>::new(&Kernel::new(&t4)).unwrap();
        assert!(matches!(
            s4.history(&k),
            Err(KernelError::ShapeMismatch { .. })
        ));
        assert!(matches!(
            s4.instant(&k),
            Err(KernelError::ShapeMismatch { .. })
        ));
        let mut small = State::<2, 16, 0>::new(&k).unwrap();
        let (mut ring, mut modes, mut cursor) = ([0.0f32; 2 * 8], [0.0f32; 0], Cursor::default());
        let mut short = StateView::new(&mut ring, &mut modes, &mut cursor, 2, 8, 0).unwrap();
        assert!(matches!(
            k.push(&mut short, &[1.0, 2.0]),
            Err(KernelError::ShapeMismatch { .. })
        ));
        let mut out = [0.0f32; 3];
        assert!(matches!(
            k.step(&mut small.view(), &[1.0, 2.0], &mut out),
            Err(KernelError::ShapeMismatch { .. })
        ));
    }

    /// Rows whose weights are p-dependent and known, N = 1, L = 3.
    fn phase_table(p: usize, step: u32) -> (Spec, Vec<f64>) {
        let spec = Spec {
            n: 1,
            p,
            l: 3,
            ..Spec::default()
        }
        .with_phase_step(step);
        let w = (0..p)
            .flat_map(|row| [1.0 + row as f64, 10.0 * (row as f64 + 1.0), -(row as f64)])
            .map(|x| x * 1e-9)
            .collect();
        (spec, w)
    }

    #[test]
    fn phase_interpolates_linearly_and_periodically() {
        // Quarter-bay steps land exactly on the rows of a P = 4 table.
        let (spec, w) = phase_table(4, 1 << 30);
        let b = AlignedBuf::new(&encode(&spec, &w));
        let t = Table::from_bytes(b.as_slice()).unwrap();
        let mut k = Run::<1, 6>::new(&t).unwrap();
        for n in 0..9 {
            let p = n % 4;
            assert_eq!(k.phase_q32(), (n as u32).wrapping_mul(1 << 30));
            assert!((f64::from(k.phase_m()) - 0.6 * p as f64 / 4.0).abs() < 1e-7);
            assert_eq!(f64::from(k.instant()[0][0]), f64::from(w[p * 3] as f32));
            k.push([1.0]).unwrap();
        }
        // Phase 7/8 of the bay: halfway between row 3 and row 0 (wrap-around).
        let (spec, w) = phase_table(4, 0xE000_0000);
        let b = AlignedBuf::new(&encode(&spec, &w));
        let t = Table::from_bytes(b.as_slice()).unwrap();
        let mut k = Run::<1, 6>::new(&t).unwrap();
        k.push([0.0]).unwrap();
        let want = 0.5 * (w[9] as f32 + w[0] as f32);
        assert!((k.instant()[0][0] - want).abs() <= want * 1e-7);
        // History at phase 7/8: lags 1, 2 of the loads 2.0 (n−1) and 0.0 (n−2).
        k.push([2.0]).unwrap(); // phase 3/4 after two pushes (0xE0.. · 2 mod 2^32 = 0xC0..)
        let want = 2.0 * f64::from(w[3 * 3 + 1] as f32);
        assert!((f64::from(k.history()[0]) - want).abs() <= want.abs() * 1e-6);
        // A non-dyadic step over many bays agrees with the direct evaluation.
        let (spec, w) = phase_table(5, 0x1234_5679);
        let b = AlignedBuf::new(&encode(&spec, &w));
        compare::<1, 6>(b.as_slice(), 500, 9);
        // P = 1: phase-independent.
        let (spec, w) = phase_table(1, 0x1234_5679);
        let b = AlignedBuf::new(&encode(&spec, &w));
        let t = Table::from_bytes(b.as_slice()).unwrap();
        let mut k = Run::<1, 6>::new(&t).unwrap();
        for _ in 0..20 {
            assert!((f64::from(k.instant()[0][0]) - w[0]).abs() <= 4.0 * U * w[0]);
            k.push([0.0]).unwrap();
        }
    }

    /// Prefilled with constant loads, every step equals the expanded
    /// convolution with those loads acting forever (`lags` expanded lags).
    fn check_prefill<const R: usize, const M: usize>(
        bytes: &[u8],
        lags: usize,
        steps: usize,
    ) -> Run<'_, 2, R, M> {
        let t = Table::from_bytes(bytes).unwrap();
        let reference = Reference::expanded(&t, lags);
        let mut k = Run::<2, R, M>::new(&t).unwrap();
        let q = [7.5e4f32, 8.0e4];
        k.prefill(q).unwrap();
        let mut hist = Vec::new();
        for n in 0..steps {
            hist.push(q.to_vec());
            let w = k.step(q).unwrap();
            for (j, wj) in w.iter().enumerate() {
                let (want, tsum, _) = reference.at(n, &hist, &q, j);
                assert!((f64::from(*wj) - want).abs() <= 1e-5 * tsum, "step {n}");
            }
        }
        k
    }

    #[test]
    fn prefill_gives_the_steady_state_of_constant_loads() {
        let spec = Spec {
            n: 2,
            p: 3,
            l: 64,
            ..Spec::default()
        };
        let b = AlignedBuf::new(&random_table(&spec, 21));
        check_prefill::<128, 0>(b.as_slice(), 64, 300);
    }

    /// A version-2 table: random head (H = 6) and a tail of three modes
    /// (|z| ≤ 0.9, so 400 expanded lags reach 1e-18 of the first tail weight).
    fn modal_table(seed: u64, storage: Storage) -> Vec<u8> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let poles = [
            [0.9 * 0.3f32.cos(), 0.9 * 0.3f32.sin()],
            [0.8 * 1.2f32.cos(), 0.8 * 1.2f32.sin()],
            [0.85, 0.0],
        ];
        let (n, p, h) = (2, 3, 6);
        let coefficients = (0..p * n * n * 2 * poles.len())
            .map(|_| rng.random_range(-1.0..1.0) * 1e-10)
            .collect();
        let spec = Spec {
            n,
            p,
            l: h,
            storage,
            modes: Some((poles.to_vec(), coefficients)),
            ..Spec::default()
        }
        .with_phase_step(0x1234_5679);
        let w: Vec<f64> = (0..p * n * n * h)
            .map(|_| rng.random_range(-1.0..1.0) * 1e-9)
            .collect();
        encode(&spec, &w)
    }

    #[test]
    fn modal_tail_equals_its_expanded_convolution() {
        for storage in [Storage::F32, Storage::I16] {
            let b = AlignedBuf::new(&modal_table(31, storage));
            let t = Table::from_bytes(b.as_slice()).unwrap();
            assert_eq!((t.n_lags(), t.n_modes()), (6, 3));
            let reference = Reference::expanded(&t, 406);
            let mut k = Run::<2, 12, 3>::new(&t).unwrap();
            assert!(Run::<2, 12, 2>::new(&t).is_err(), "room for 2 of 3 modes");
            let mut rng = ChaCha8Rng::seed_from_u64(8);
            let mut hist = Vec::new();
            let mut worst = 0.0f64;
            for n in 0..1500 {
                let loads: [f32; 2] = random_loads(&mut rng, 2).try_into().unwrap();
                hist.push(loads.to_vec());
                let w = k.step(loads).unwrap();
                for (j, wj) in w.iter().enumerate() {
                    let (want, tsum, _) = reference.at(n, &hist, &[0.0; 2], j);
                    worst = worst.max((f64::from(*wj) - want).abs() / tsum);
                }
            }
            // f32 recursion: each state is a sum of ~1/(1 − |z|) = 10 terms
            // rounded once per step, far below 1e-5 of Σ|W||P|.
            assert!(worst < 1e-5, "{storage:?}: {worst:e}");
        }
    }

    #[test]
    fn modal_prefill_is_the_steady_state_and_reset_clears_it() {
        let b = AlignedBuf::new(&modal_table(5, Storage::F32));
        let mut k = check_prefill::<16, 4>(b.as_slice(), 406, 50);
        k.reset();
        assert_eq!(k.history(), [0.0; 2]);
    }

    #[test]
    fn non_finite_loads_are_rejected_and_keep_the_state() {
        let spec = Spec {
            n: 2,
            p: 3,
            l: 16,
            ..Spec::default()
        };
        let b = AlignedBuf::new(&random_table(&spec, 2));
        let t = Table::from_bytes(b.as_slice()).unwrap();
        let mut k = Run::<2, 32>::new(&t).unwrap();
        for j in 0..10 {
            k.push([j as f32, 1.0]).unwrap();
        }
        let before = k.clone();
        for bad in [
            [f32::NAN, 0.0],
            [0.0, f32::INFINITY],
            [f32::NEG_INFINITY, f32::NAN],
        ] {
            let load = usize::from(bad[0].is_finite());
            assert_eq!(k.push(bad), Err(KernelError::NonFiniteLoad { load }));
            assert_eq!(k.step(bad), Err(KernelError::NonFiniteLoad { load }));
            assert_eq!(k.prefill(bad), Err(KernelError::NonFiniteLoad { load }));
        }
        assert_eq!(k.history(), before.history());
        assert_eq!(k.instant(), before.instant());
        assert_eq!(
            (k.steps(), k.phase_q32()),
            (before.steps(), before.phase_q32())
        );
        assert_eq!(k.step([1.0, 2.0]), before.clone().step([1.0, 2.0]));
        k.reset();
        assert_eq!((k.steps(), k.phase_q32(), k.history()), (0, 0, [0.0; 2]));
    }

    #[test]
    fn i16_agrees_with_f32_to_the_quantisation_step() {
        let (n, p, l) = (2, 3, 200);
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let w: Vec<f64> = (0..p * n * n * l)
            .map(|j| (-((j % l) as f64) / 50.0).exp() * rng.random_range(-1.0..1.0) * 1e-9)
            .collect();
        let sf = Spec {
            n,
            p,
            l,
            ..Spec::default()
        };
        let si = Spec {
            storage: Storage::I16,
            ..sf.clone()
        };
        let (bf, bi) = (
            AlignedBuf::new(&encode(&sf, &w)),
            AlignedBuf::new(&encode(&si, &w)),
        );
        let (tf, ti) = (
            Table::from_bytes(bf.as_slice()).unwrap(),
            Table::from_bytes(bi.as_slice()).unwrap(),
        );
        let (mut kf, mut ki) = (
            Run::<2, 400>::new(&tf).unwrap(),
            Run::<2, 400>::new(&ti).unwrap(),
        );
        // half a count of the larger of the two interpolated rows per weight
        let half_step: Vec<f64> = w
            .chunks(l)
            .map(|r| r.iter().fold(0.0f64, |m, x| m.max(x.abs())) / 32767.0 / 2.0)
            .collect();
        let mut hist: Vec<[f32; 2]> = Vec::new();
        let (mut max_diff, mut max_ref) = (0.0f64, 0.0f64);
        for step in 0..1000 {
            let loads = [
                rng.random_range(-1e5f32..1e5),
                rng.random_range(-1e5f32..1e5),
            ];
            hist.push(loads);
            let (a, b) = (kf.step(loads).unwrap(), ki.step(loads).unwrap());
            for k in 0..n {
                let mut bound = 0.0;
                for i in 0..n {
                    let s = (0..p)
                        .map(|pp| half_step[(pp * n + k) * n + i])
                        .fold(0.0, f64::max);
                    let sum_abs: f64 = hist
                        .iter()
                        .rev()
                        .take(l)
                        .map(|x| f64::from(x[i].abs()))
                        .sum();
                    bound += s * sum_abs;
                }
                // plus the f32 rounding of both kernels, each ≤ γ_m·Σ|W||P| with
                // |W| ≤ 32767·2·half-step (m = ⌈L/4⌉ + 7 + 3N as above)
                let m = (l.div_ceil(4) + 7 + 3 * n) as f64;
                let gamma = m * U / (1.0 - m * U) + 2.0 * U;
                let bound = bound * (1.0 + 2.0 * gamma * 2.0 * 32767.0);
                let diff = f64::from((a[k] - b[k]).abs());
                assert!(diff <= bound, "step {step}: {diff:e} > {bound:e}");
                max_diff = max_diff.max(diff);
                max_ref = max_ref.max(f64::from(a[k].abs()));
            }
        }
        std::println!("i16 vs f32: max |Δw| = {max_diff:.3e} m, max |w| = {max_ref:.3e} m");
        assert!(
            max_diff > 0.0,
            "quantisation must be visible, else the test checks nothing"
        );
    }
}
