//! The head: the H stored lags of every row, interpolated between the two
//! stored phases around the wheels' place in the bay, dotted with the ring.

use super::dot::*;
use super::ring::LOAD_QUANTUM_N;
use super::{Cursor, Kernel, Parts};
use crate::proven::Proven;
use crate::table::Payload;

impl Kernel<'_> {
    /// For rows r0 and r1 (the two stored phases):
    /// `Σ_{l=1}^{H-1} W(r, l) · past_l`, the past loads newest first from
    /// ring position `at` (m): against the `f32` loads for f32 weights,
    /// against their quanta (exact integer sums, one rounding to `f32`) for
    /// i16 weights.
    #[inline(always)]
    pub(super) fn head_dots(&self, r0: usize, r1: usize, s: &Parts<'_>, at: usize) -> (f32, f32) {
        let lags = |row: usize| row * self.lags + 1..(row + 1) * self.lags;
        let past = at..at + self.lags - 1;
        match self.table.payload() {
            Payload::F32(w) => {
                let row = |r: usize| w.get(lags(r)).proven();
                dot2(row(r0), row(r1), s.ring.get(past).proven())
            }
            Payload::I16 { scales, values } => {
                let past_q = s.quanta.get(past).proven();
                let row = |r: usize| values.get(lags(r)).proven();
                let scale = |r: usize| scales.get(r).copied().proven();
                let (d0, d1) = dot2_i16(row(r0), row(r1), past_q);
                let newtons = |d: i64| LOAD_QUANTUM_N * sum_to_f32(d);
                (scale(r0) * newtons(d0), scale(r1) * newtons(d1))
            }
        }
    }

    /// The lag-0 weight W_{k,i}(φ_p, 0) (m/N).
    #[inline(always)]
    pub(crate) fn lag0(&self, p: usize, k: usize, i: usize) -> f32 {
        let row = self.row_index(p, k, i);
        let r = row * self.lags;
        match self.table.payload() {
            Payload::F32(w) => w.get(r).copied().proven(),
            Payload::I16 { scales, values } => {
                let scale = scales.get(row).copied().proven();
                scale * f32::from(values.get(r).copied().proven())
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
        self.history_by(s, rows, k, |_, r0, r1, at| self.head_dots(r0, r1, s, at))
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
        self.history_by(s, rows, k, |i, _, _, at| {
            let j = k * self.n + i;
            let lags = j * h + 1..(j + 1) * h;
            let (a, b) = (c0.get(lags.clone()), c1.get(lags));
            let past = s.ring.get(at..at + h - 1).proven();
            dot2(a.proven(), b.proven(), past)
        })
    }

    /// The history sum over the sources i, with the head dots of rows
    /// (p0, k, i), (p1, k, i) from `head(i, r0, r1, at)`, `at` the ring
    /// position of source i's lag 1: one loop for table rows and cached
    /// rows, so that both run the same arithmetic.
    #[inline(always)]
    pub(super) fn history_by<F: Fn(usize, usize, usize, usize) -> (f32, f32)>(
        &self,
        s: &Parts<'_>,
        (p0, p1, f): (usize, usize, f32),
        k: usize,
        head: F,
    ) -> f32 {
        let g = 1.0 - f;
        let tail_len = 2 * self.modes.len();
        let pos = s.cursor.pos;
        let mut acc = 0.0;
        for i in 0..self.n {
            let ring = i * s.ring_len + pos;
            let modes = i * 2 * s.mode_capacity;
            let tail = s.modes.get(modes..modes + tail_len).proven();
            let (r0, r1) = (self.row_index(p0, k, i), self.row_index(p1, k, i));
            let (h0, h1) = self.plus_tail_dots(head(i, r0, r1, ring), r0, r1, tail);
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
        let at = |c: &[f32]| c.get(j * lags).copied().proven();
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
            let scale = |scales: &[f32]| scales.get(r).copied().proven();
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
    pub(super) fn row_sum(&self, r: usize) -> f32 {
        let lags = r * self.lags..(r + 1) * self.lags;
        let head = match self.table.payload() {
            Payload::F32(w) => w.get(lags).proven().iter().sum(),
            Payload::I16 { scales, values } => {
                let sum: f32 = values
                    .get(lags)
                    .proven()
                    .iter()
                    .map(|&v| f32::from(v))
                    .sum();
                scales.get(r).copied().proven() * sum
            }
        };
        let m = self.modes.len();
        let coefficients = self.modes.coefficient_row(r).proven();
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
}
