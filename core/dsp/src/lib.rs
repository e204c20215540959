//! The i16 head's inner loop on a Cortex-M4/M7 DSP.
//!
//! An i16 table's head is `(Σ a_j·x_j, Σ b_j·x_j)` over two rows of a few
//! hundred 16-bit weights against the loads' 16-bit quanta. The compiler
//! widens each operand on its own; here `ldr` takes two lags of a row and
//! of the quanta at once and `smlald` adds both products into a 64-bit sum.
//! The sums are exact integers, so any order and any target give the same
//! result. Elsewhere [`dot2_i16_blocks`] does nothing and the caller's
//! portable loop does all the work.
#![no_std]

/// Adds the first `2·k` lags of `a·x` into `sa` and of `b·x` into `sb`
/// (16-bit weights and samples, exact 64-bit sums), for the largest `k`
/// the shortest slice allows (all but an odd last lag), and returns `2·k`,
/// the lags consumed. Returns 0 (and leaves the sums) where there is no
/// Cortex-M DSP extension; the sums are exact integers, so any order gives
/// the same result.
///
/// ```
/// let (a, b, x) = ([3i16; 21], [-2i16; 21], [1000i16; 21]);
/// let (mut sa, mut sb) = (0i64, 0i64);
/// let done = railgreen_dsp::dot2_i16_blocks(&a, &b, &x, &mut sa, &mut sb);
/// assert!(done == 0 || done == 20); // 20 on an M4F/M7, 0 on the host
/// assert_eq!((sa, sb), (3000 * done as i64, -2000 * done as i64));
/// ```
#[inline(always)]
pub fn dot2_i16_blocks(a: &[i16], b: &[i16], x: &[i16], sa: &mut i64, sb: &mut i64) -> usize {
    let pairs = a.len().min(b.len()).min(x.len()) / 2;
    if pairs == 0 {
        return 0;
    }
    dot2_i16_arm(a, b, x, sa, sb, pairs)
}

#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[inline(always)]
fn dot2_i16_arm(
    a: &[i16],
    b: &[i16],
    x: &[i16],
    sa: &mut i64,
    sb: &mut i64,
    pairs: usize,
) -> usize {
    // Two lags a load: `ldr` takes lags j and j + 1 (the lower address in
    // the low half) of a row and of the samples, `smlald` adds both
    // products into a 64-bit sum. The rows and the ring are 2-byte aligned
    // only; the Cortex-M4/M7 `ldr` reads unaligned words from normal memory
    // (`ldrd` and `ldm` would fault), so the loop uses plain `ldr`: blocks
    // of four pairs, then the pairs left one at a time.
    let (mut alo, mut ahi) = (*sa as u32, (*sa >> 32) as u32);
    let (mut blo, mut bhi) = (*sb as u32, (*sb >> 32) as u32);
    let (blocks, rest) = (pairs / 4, pairs % 4);
    // SAFETY: each of `a`, `b` and `x` holds at least `2·pairs` values
    // (`pairs` is half the shortest length, and ≥ 1), and the loops read
    // exactly 2·pairs values (4·pairs bytes) of each, from their starts,
    // through pointers they advance themselves; they write only registers.
    unsafe {
        core::arch::asm!(
            "cmp {n}, #0",
            "beq 3f",
            "2:",
            "ldr {xw}, [{x}], #4",
            "ldr {w}, [{a}], #4",
            "smlald {alo}, {ahi}, {w}, {xw}",
            "ldr {w}, [{b}], #4",
            "smlald {blo}, {bhi}, {w}, {xw}",
            "ldr {xw}, [{x}], #4",
            "ldr {w}, [{a}], #4",
            "smlald {alo}, {ahi}, {w}, {xw}",
            "ldr {w}, [{b}], #4",
            "smlald {blo}, {bhi}, {w}, {xw}",
            "ldr {xw}, [{x}], #4",
            "ldr {w}, [{a}], #4",
            "smlald {alo}, {ahi}, {w}, {xw}",
            "ldr {w}, [{b}], #4",
            "smlald {blo}, {bhi}, {w}, {xw}",
            "ldr {xw}, [{x}], #4",
            "ldr {w}, [{a}], #4",
            "smlald {alo}, {ahi}, {w}, {xw}",
            "ldr {w}, [{b}], #4",
            "smlald {blo}, {bhi}, {w}, {xw}",
            "subs {n}, {n}, #1",
            "bne 2b",
            "3:",
            "cmp {r}, #0",
            "beq 5f",
            "4:",
            "ldr {xw}, [{x}], #4",
            "ldr {w}, [{a}], #4",
            "smlald {alo}, {ahi}, {w}, {xw}",
            "ldr {w}, [{b}], #4",
            "smlald {blo}, {bhi}, {w}, {xw}",
            "subs {r}, {r}, #1",
            "bne 4b",
            "5:",
            x = inout(reg) x.as_ptr() => _,
            a = inout(reg) a.as_ptr() => _,
            b = inout(reg) b.as_ptr() => _,
            n = inout(reg) blocks => _,
            r = inout(reg) rest => _,
            alo = inout(reg) alo,
            ahi = inout(reg) ahi,
            blo = inout(reg) blo,
            bhi = inout(reg) bhi,
            xw = out(reg) _,
            w = out(reg) _,
            options(nostack, readonly),
        );
    }
    *sa = ((u64::from(ahi) << 32) | u64::from(alo)) as i64;
    *sb = ((u64::from(bhi) << 32) | u64::from(blo)) as i64;
    2 * pairs
}

#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
#[inline(always)]
fn dot2_i16_arm(_: &[i16], _: &[i16], _: &[i16], _: &mut i64, _: &mut i64, _: usize) -> usize {
    0
}
