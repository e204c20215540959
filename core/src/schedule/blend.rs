//! A tick's output from its bracket: the nearer table's, both tables'
//! blended (the reference), or the interpolated blend (cached heads, the
//! full table's tail and the other table's low modes), then the push.

use super::bracket::Plan;
use super::state::SpeedStateView;
use super::{STANDSTILL, SpeedBlend, SpeedKernel, SpeedStep};
use crate::convolution::Convolution;
use crate::error::KernelError;
use crate::kernel::{Kernel, check_loads, fit_rail_terms};
use crate::proven::Proven;

/// The two tables of a [`SpeedBlend::Interpolated`] output.
pub(super) struct Split<'k, 't> {
    /// The table that runs its whole tail and its slot.
    pub(super) full: &'k Kernel<'t>,
    pub(super) full_slot: usize,
    /// The other bracket table, its slot and its modes below the split.
    pub(super) other: Option<(&'k Kernel<'t>, usize, usize)>,
}

/// A table set's convolution along a speed profile: a tick is given the
/// distance travelled during it (m, odometry) and reports the table it used.
///
///
/// A tick costs one (for [`SpeedBlend::Reference`], two) constant-speed dot
/// products, two tail updates and a binary search over the S speeds; with
/// [`SpeedBlend::Interpolated`] one dot product on the cached head rows
/// plus a fixed-size blend ahead (the first moving tick after a reset or
/// prefill blends the whole cache, once). A travelled distance below the
/// standstill threshold gives the lowest table's static response.
/// [`prefill`](Convolution::prefill) puts both bracket tables' tails in
/// their steady state and empties the head cache.
///
/// Errors, each leaving the state unchanged: [`KernelError::ShapeMismatch`],
/// [`KernelError::NonFiniteLoad`], [`KernelError::BadTravelledDistance`],
/// [`KernelError::SpeedOutOfRange`], and with a head cache
/// [`KernelError::HeadCacheMismatch`].
/// ```
/// # let set_bytes = railgreen_core::doc_bytes!("speeds_f32.rgs");
/// use railgreen_core::{Convolution, Kernel, SpeedKernel, SpeedState, TableSet};
/// // tests/data/speeds_f32.rgs: N = 1, H = 2, M = 1 at 10 and 20 m/s, dt = 0.1 ms
/// let set = TableSet::from_bytes(set_bytes)?;
/// let kernels: Vec<Kernel> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
/// let schedule = SpeedKernel::new(&kernels)?;
/// let mut storage = SpeedState::<1, 4, 1, 4>::new(&schedule)?;
/// let mut w = [0.0f32];
/// let used = Convolution::step(&schedule, &mut storage.view(), &[1e5], 1.9e-3, &mut w)?;
/// assert_eq!(used.table_index, 1); // 19 m/s: nearer to the 20 m/s table
/// assert_eq!(SpeedKernel::steps(&storage.view()), 1);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
impl<'k, 't> Convolution for SpeedKernel<'k, 't> {
    type State<'s> = SpeedStateView<'s>;
    type Motion = f32;
    type Report = SpeedStep;

    fn n_loads(&self) -> usize {
        self.n
    }

    fn dt_s(&self) -> f64 {
        self.dt_s
    }

    fn steps(state: &SpeedStateView<'_>) -> u64 {
        state.cursor().cursor().steps()
    }

    fn prefill(
        &self,
        state: &mut SpeedStateView<'_>,
        loads: &[f32],
        travelled_m: f32,
    ) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        self.check_heads(state)?;
        check_loads(loads, self.quantized)?;
        // Checked on a fresh cursor first, so that a refusal leaves the state as it was.
        self.check_speed(travelled_m)?;
        state.reset();
        state.cursor.prefilled = true;
        let plan = self.plan(state, travelled_m)?;
        Kernel::fill_ring((state.ring, state.quanta), state.ring_len, loads);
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

    #[inline(always)]
    fn rail_terms(
        &self,
        state: &mut SpeedStateView<'_>,
        travelled_m: f32,
        history: &mut [f32],
        instant: &mut [f32],
    ) -> Result<SpeedStep, KernelError> {
        fit_rail_terms(
            [self.n, self.lags, self.max_modes],
            (state.loads, state.ring_len, state.mode_capacity),
            history.len(),
            instant.len(),
        )?;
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

    #[inline(always)]
    fn advance(
        &self,
        state: &mut SpeedStateView<'_>,
        loads: &[f32],
        travelled_m: f32,
    ) -> Result<(), KernelError> {
        self.shape(state.loads, state.ring_len, state.mode_capacity)?;
        self.shape(loads.len(), state.ring_len, state.mode_capacity)?;
        self.check_heads(state)?;
        check_loads(loads, self.quantized)?;
        let plan = self.plan(state, travelled_m)?;
        self.ensure_heads(state, &plan);
        self.advance_with(state, loads, &plan);
        Ok(())
    }

    // Inlined, with its parts, into the const-generic states' `step`, where
    // the shapes N, R, M are constants.
    #[inline(always)]
    fn step(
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
        check_loads(loads, self.quantized)?;
        let plan = self.plan(state, travelled_m)?;
        self.ensure_heads(state, &plan);
        let step = self.output(state, loads, &plan, out);
        self.advance_with(state, loads, &plan);
        Ok(step)
    }
}

impl<'k, 't> SpeedKernel<'k, 't> {
    /// Pushes the loads once, feeds both slots' tails, advances by odometry.
    #[inline(always)]
    pub(super) fn advance_with(&self, state: &mut SpeedStateView<'_>, loads: &[f32], plan: &Plan) {
        // the interpolated blend's heads are the f32 cache: no head reads quanta
        let quantize = self.quantized && !self.blend.uses_head_cache();
        let pos = Kernel::push_ring(
            self.lags,
            (&mut *state.ring, &mut *state.quanta),
            (state.ring_len, quantize),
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
                .map(usize::from)
                .proven();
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

    /// The full slot of a [`SpeedBlend::Interpolated`] tick and the
    /// speed weight of its table's low modes (the other table's take the
    /// rest); `None` for any other blend.
    #[inline(always)]
    pub(super) fn split_weight(
        &self,
        state: &SpeedStateView<'_>,
        plan: &Plan,
    ) -> Option<(usize, f32)> {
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
    pub(super) fn split_choice(
        &self,
        state: &SpeedStateView<'_>,
        plan: &Plan,
    ) -> Option<Split<'k, 't>> {
        let (jf, _) = self.split_weight(state, plan)?;
        let c = &state.cursor;
        let slot_of = |j: usize| c.tables.get(j).copied().flatten().map(usize::from);
        let tf = slot_of(jf)?;
        let full = self.kernels.get(tf)?;
        let jo = 1 - jf;
        let low = c.low_modes.get(jo).copied().map(usize::from).proven();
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
    pub(super) fn split_history_into(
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
    pub(super) fn output(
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
