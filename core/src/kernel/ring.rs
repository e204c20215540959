//! The ring of past loads: pushing a tick's loads and handing the sample
//! that leaves the head to the tail.
//!
//! The ring keeps every load twice: as `f32`, which the f32 head and the
//! tail read, and as a whole number of [`LOAD_QUANTUM_N`] in an `i16`,
//! which an i16 table's head reads with 16-bit multiply–adds (two a cycle
//! on the Cortex-M4/M7, exact in 64 bits).

use super::{Kernel, StateView};
use crate::error::KernelError;
use crate::proven::Proven;

/// The load quantum of an i16 table's head: the ring stores each load as
/// the nearest whole multiple of 8 N (1/8 is exact in binary).
///
/// ```
/// use railgreen_core::kernel::{LOAD_FULL_SCALE_N, LOAD_QUANTUM_N};
/// assert_eq!((LOAD_QUANTUM_N, LOAD_FULL_SCALE_N), (8.0, 262_136.0));
/// ```
pub const LOAD_QUANTUM_N: f32 = 8.0;

/// The largest load magnitude an i16 table's kernel takes, 32,767 quanta
/// (N): a step on a larger load is refused with
/// [`KernelError::LoadBeyondFullScale`]. f32 tables take any finite load.
pub const LOAD_FULL_SCALE_N: f32 = 32_767.0 * LOAD_QUANTUM_N;

/// `x` in load quanta, rounded half away from zero (saturating; the
/// callers check the full scale first where it matters).
#[inline(always)]
pub(crate) fn quantize(x: f32) -> i16 {
    let y = x * (1.0 / LOAD_QUANTUM_N);
    (if y < 0.0 { y - 0.5 } else { y + 0.5 }) as i16
}

/// Non-finite loads, and for a kernel that reads quanta (`quantized`) loads
/// beyond [`LOAD_FULL_SCALE_N`], refused: the error names the first.
#[inline(always)]
pub(crate) fn check_loads(loads: &[f32], quantized: bool) -> Result<(), KernelError> {
    for (load, &x) in loads.iter().enumerate() {
        if !x.is_finite() {
            return Err(KernelError::NonFiniteLoad { load });
        }
        if quantized && x.abs() > LOAD_FULL_SCALE_N {
            return Err(KernelError::LoadBeyondFullScale {
                load,
                full_scale_n: LOAD_FULL_SCALE_N as i32,
            });
        }
    }
    Ok(())
}

impl Kernel<'_> {
    /// The tail recursions `(Re s, Im s)` of load `i` (M each) in a state's
    /// mode storage with `capacity` modes per load.
    pub(super) fn tail_mut<'a>(
        &self,
        modes: &'a mut [f32],
        i: usize,
        capacity: usize,
    ) -> (&'a mut [f32], &'a mut [f32]) {
        let m = self.modes.len();
        let start = i * 2 * capacity;
        let tail = modes.get_mut(start..start + 2 * m).proven();
        tail.split_at_mut(m.min(tail.len()))
    }

    /// Writes `loads` at lag 0, moves the oldest head sample (lag H − 1)
    /// into the tail recursion, advances the phase. Loads are checked.
    pub(super) fn push_into(&self, s: &mut StateView<'_>, loads: &[f32]) {
        let rings = (&mut *s.ring, &mut *s.quanta);
        let shape = (s.ring_len, self.quantized());
        let pos = Self::push_ring(self.lags, rings, shape, &mut s.cursor.pos, loads);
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
    /// there, as `f32` and, where a head reads them (`quantize`), as load
    /// quanta (twice each, `lags` apart, so that lags 0..H−1 stay
    /// contiguous). Returns the new position.
    pub(crate) fn push_ring(
        lags: usize,
        (ring, quanta): (&mut [f32], &mut [i16]),
        (ring_len, quantize): (usize, bool),
        pos: &mut usize,
        loads: &[f32],
    ) -> usize {
        *pos = if *pos == 0 { lags - 1 } else { *pos - 1 };
        let (a, b) = (*pos, *pos + lags);
        for (i, &x) in loads.iter().enumerate() {
            let span = i * ring_len..(i + 1) * ring_len;
            let ring = ring.get_mut(span.clone()).proven();
            let quanta = quanta.get_mut(span).proven();
            for j in [a, b] {
                if let Some(v) = ring.get_mut(j) {
                    *v = x;
                }
            }
            if quantize {
                let q = self::quantize(x);
                for j in [a, b] {
                    if let Some(u) = quanta.get_mut(j) {
                        *u = q;
                    }
                }
            }
        }
        *pos
    }

    /// Fills every load's ring with its constant load (the prefill).
    pub(crate) fn fill_ring(
        (ring, quanta): (&mut [f32], &mut [i16]),
        ring_len: usize,
        loads: &[f32],
    ) {
        let (rings, quantas) = (
            ring.chunks_exact_mut(ring_len.max(1)),
            quanta.chunks_exact_mut(ring_len.max(1)),
        );
        for ((ring, quanta), &x) in rings.zip(quantas).zip(loads) {
            ring.fill(x);
            quanta.fill(quantize(x));
        }
    }

    /// The sample of load `i` at lag H − 1 (ring position `pos`): the one
    /// that leaves the head and enters the tail this step.
    #[inline(always)]
    pub(super) fn leaving_head<'r>(
        &self,
        ring: &'r [f32],
        ring_len: usize,
        pos: usize,
    ) -> impl Fn(usize) -> f32 + 'r {
        let lags = self.lags;
        move |i: usize| ring.get(i * ring_len + pos + lags - 1).copied().proven()
    }
}
