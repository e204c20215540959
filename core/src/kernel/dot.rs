//! The inner products of the hot loop: lanes of four `f32` sums over a
//! row of weights (`f32`, or `i16` widened) against the ring of past loads
//! or the tail's states, and exact 64-bit sums of `i16` weights against
//! the loads' quanta.

use crate::proven::Proven;

/// A table weight type that the dot product widens to `f32`.
pub(super) trait Weight: Copy {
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
        a.get(..n).proven(),
        b.get(..n).proven(),
        x.get(..n).proven(),
    );
    dot2(a, b, x)
}

/// `(Σ a_j·x_j, Σ b_j·x_j)` over the common length: the two stored phase
/// rows against the same history, so each sample is loaded once for two
/// multiply–adds (on the M7: 3 loads per 2 `vmla` instead of 4). `LANES`
/// independent accumulators per row combined pairwise, then the tail: the
/// summation order is fixed, so every target gives the same bits.
#[inline(always)]
pub(super) fn dot2<W: Weight>(a: &[W], b: &[W], x: &[f32]) -> (f32, f32) {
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

/// `(Σ a_j·x_j, Σ b_j·x_j)` of two i16 rows against the load quanta over
/// the common length, exact in 64 bits (|a_j·x_j| < 2^30), so that the order
/// of the sums, and the target, cannot change a bit.
#[inline(always)]
pub(super) fn dot2_i16(a: &[i16], b: &[i16], x: &[i16]) -> (i64, i64) {
    let (mut sa, mut sb) = (0i64, 0i64);
    // on a Cortex-M DSP all lag pairs (`smlald`); the loop below takes the rest
    let done = railgreen_dsp::dot2_i16_blocks(a, b, x, &mut sa, &mut sb);
    let (a, b, x) = (
        a.get(done..).proven(),
        b.get(done..).proven(),
        x.get(done..).proven(),
    );
    for ((&a, &b), &x) in a.iter().zip(b).zip(x) {
        sa += i64::from(i32::from(a) * i32::from(x));
        sb += i64::from(i32::from(b) * i32::from(x));
    }
    (sa, sb)
}

/// An exact integer sum as `f32`: its high part (above 16 bits, exact in
/// `f32` below 2^40) plus its low part, one rounding, the same on every
/// target; the nearest `f32` for |s| < 2^40 (a head of H < 1024 lags).
#[inline(always)]
pub(super) fn sum_to_f32(s: i64) -> f32 {
    let (hi, lo) = ((s >> 16) as i32, (s & 0xffff) as i32);
    hi as f32 * 65_536.0 + lo as f32
}

/// `out_j = ((1 − g)·sa)·a_j + (g·sb)·b_j`: one row segment of the speed
/// blend of two tables' head weights, `sa`, `sb` the rows' i16 scales (1 for
/// f32 weights), folded into the two factors once per segment. g = 0 and
/// g = 1 give `sa·a_j` and `sb·b_j` exactly.
#[inline(always)]
pub(super) fn blend_seg<A: Weight, B: Weight>(
    sa: f32,
    a: Option<&[A]>,
    sb: f32,
    b: Option<&[B]>,
    g: f32,
    out: &mut [f32],
) {
    let (a, b) = (a.proven(), b.proven());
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
