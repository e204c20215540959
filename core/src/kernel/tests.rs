#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use super::*;
use crate::convolution::Convolution;
use crate::error::KernelError;
use crate::table::{Checked, Layout, Storage};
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
        self.k.advance(&mut self.s.view(), &p, ())
    }
    fn prefill(&mut self, p: [f32; N]) -> Result<(), KernelError> {
        self.s.prefill(&self.k, p)
    }
    fn history(&self) -> [f32; N] {
        history(&self.k, &self.s).unwrap()
    }
    fn instant(&self) -> [[f32; N]; N] {
        instant(&self.k, &self.s).unwrap()
    }
    fn steps(&self) -> u64 {
        self.s.cursor().steps()
    }
    fn phase_q32(&self) -> u32 {
        self.s.cursor().phase_q32()
    }
    fn phase_m(&self) -> f32 {
        self.k.phase_m(self.s.cursor())
    }
    fn reset(&mut self) {
        self.s.view().reset();
    }
}

/// The history under each load of `s` on `k` (m), through the checked API.
fn history<const N: usize, const R: usize, const M: usize>(
    k: &Kernel<'_>,
    s: &State<N, R, M>,
) -> Result<[f32; N], KernelError> {
    let (mut out, mut a) = ([0.0; N], [[0.0; N]; N]);
    k.rail_terms(&mut s.clone().view(), (), &mut out, a.as_flattened_mut())?;
    Ok(out)
}

/// The lag-0 weights of `s` on `k` (m/N), through the checked API.
fn instant<const N: usize, const R: usize, const M: usize>(
    k: &Kernel<'_>,
    s: &State<N, R, M>,
) -> Result<[[f32; N]; N], KernelError> {
    let (mut h, mut a) = ([0.0; N], [[0.0; N]; N]);
    k.rail_terms(&mut s.clone().view(), (), &mut h, a.as_flattened_mut())?;
    Ok(a)
}

/// Direct f64 evaluation of the documented convolution from the stored
/// weights: step n, loads `hist[m]` for m ≤ n (`before` for m < 0), an
/// i16 table's head lags 1..H−1 on the loads' quanta, as the kernel reads them.
/// Returns (w_k, T_k = Σ |W P| over both interpolated rows, ‖W P‖₂).
struct Reference {
    w: Vec<f64>,
    /// Lags 1..this read the loads' quanta (an i16 table's head; 0 for f32).
    quantized_to: usize,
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
            quantized_to: if matches!(t.payload(), crate::table::Payload::I16 { .. }) {
                t.n_lags()
            } else {
                0
            },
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
                let load = if (1..self.quantized_to).contains(&lag) {
                    f64::from(super::ring::quantize(load)) * f64::from(super::LOAD_QUANTUM_N)
                } else {
                    f64::from(load)
                };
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

/// An i16 table's head reads the loads' quanta: against the unquantized
/// loads its error stays within the quantization bound
/// Σ_{l=1}^{H−1} |W_l|·q/2 (plus the rounding bound), and loads beyond the
/// full scale are refused with the state unchanged, where an f32 table
/// takes them.
#[test]
fn i16_head_reads_load_quanta_within_their_bound() {
    let spec = |storage| Spec {
        n: 2,
        p: 4,
        l: 64,
        storage,
        ..Spec::default()
    };
    let bytes = AlignedBuf::new(&random_table(&spec(Storage::I16), 9));
    let t = Table::from_bytes(bytes.as_slice()).unwrap();
    let weights = expanded_weights(&t, t.n_lags());
    let kernel = Kernel::new(&t);
    let mut state = State::<2, 128, 0>::new(&kernel).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (mut hist, mut worst) = (Vec::new(), 0.0f64);
    for n in 0..300 {
        let loads: [f32; 2] = random_loads(&mut rng, 2).try_into().unwrap();
        hist.push(loads);
        let w = state.step(&kernel, loads).unwrap();
        for (k, &wk) in w.iter().enumerate() {
            // the unquantized convolution and the bound, both rows of the bracket
            let (mut exact, mut bound) = (0.0f64, 0.0f64);
            let q = (u64::from(t.phase_step()) * n as u64) % (1 << 32);
            let x = q * t.n_phases() as u64;
            let (p0, f) = (
                (x >> 32) as usize,
                (x % (1 << 32)) as f64 / crate::table::PHASE_ONE,
            );
            let p1 = (p0 + 1) % t.n_phases();
            for lag in 0..t.n_lags().min(n + 1) {
                for (i, &load) in hist[n - lag].iter().enumerate() {
                    let row = |p: usize| ((p * 2 + k) * 2 + i) * t.n_lags() + lag;
                    let wl = (1.0 - f) * weights[row(p0)] + f * weights[row(p1)];
                    exact += wl * f64::from(load);
                    if lag >= 1 {
                        bound += wl.abs() * f64::from(LOAD_QUANTUM_N) / 2.0;
                    }
                }
            }
            let err = (f64::from(wk) - exact).abs();
            assert!(
                err <= bound * 1.001 + 1e-5 * exact.abs(),
                "step {n}: {err:e} > {bound:e}"
            );
            worst = worst.max(err / bound);
        }
    }
    // rounding to quanta uses the bound, not just a corner of it
    assert!(worst > 0.01, "{worst}");
    let snapshot = state.clone();
    let e = state.step(&kernel, [0.0, 1.1 * LOAD_FULL_SCALE_N]).err();
    assert_eq!(
        e,
        Some(KernelError::LoadBeyondFullScale {
            load: 1,
            full_scale_n: LOAD_FULL_SCALE_N as i32
        })
    );
    assert_eq!(state.cursor(), snapshot.cursor());
    assert!(
        state
            .step(&kernel, [LOAD_FULL_SCALE_N, -LOAD_FULL_SCALE_N])
            .is_ok()
    );
    let f32_bytes = AlignedBuf::new(&random_table(&spec(Storage::F32), 9));
    let f32_table = Table::from_bytes(f32_bytes.as_slice()).unwrap();
    let f32_kernel = Kernel::new(&f32_table);
    let mut f32_state = State::<2, 128, 0>::new(&f32_kernel).unwrap();
    assert!(f32_state.step(&f32_kernel, [0.0, 1e7]).is_ok());
}

/// The exact integer head sums: `dot2_i16` is the naive i64 sum and
/// `sum_to_f32` the nearest f32 below 2^40 (fixed seed, the extremes too).
#[test]
fn integer_head_sums_are_exact_and_round_once() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for len in [0, 1, 2, 7, 8, 9, 255] {
        let v = |rng: &mut ChaCha8Rng| -> Vec<i16> { (0..len).map(|_| rng.random()).collect() };
        let (a, b, x) = (v(&mut rng), v(&mut rng), v(&mut rng));
        let naive = |w: &[i16]| {
            w.iter()
                .zip(&x)
                .map(|(&w, &x)| i64::from(w) * i64::from(x))
                .sum()
        };
        assert_eq!(super::dot::dot2_i16(&a, &b, &x), (naive(&a), naive(&b)));
    }
    let extremes = [
        0,
        1,
        -1,
        (1 << 40) - 1,
        -(1 << 40) + 1,
        255 * (1 << 30),
        0x1_2345_6789,
    ];
    let random = (0..10_000).map(|_| rng.random_range(-(1i64 << 40) + 1..1 << 40));
    for s in extremes.into_iter().chain(random) {
        assert_eq!(
            super::dot::sum_to_f32(s).to_bits(),
            (s as f32).to_bits(),
            "{s}"
        );
    }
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
    assert!(history(&k, &State::<2, 16, 0>::new(&k).unwrap()).is_ok());
    // a state made for a shorter table is refused by this one's kernel
    let shorter = Spec {
        l: 4,
        ..spec.clone()
    };
    let b4 = AlignedBuf::new(&random_table(&shorter, 2));
    let t4 = Table::from_bytes(b4.as_slice()).unwrap();
    let s4 = State::<2, 8, 0>::new(&Kernel::new(&t4)).unwrap();
    assert!(matches!(
        history(&k, &s4),
        Err(KernelError::ShapeMismatch { .. })
    ));
    assert!(matches!(
        instant(&k, &s4),
        Err(KernelError::ShapeMismatch { .. })
    ));
    let mut small = State::<2, 16, 0>::new(&k).unwrap();
    let (mut ring, mut quanta, mut modes) = ([0.0f32; 2 * 8], [0i16; 2 * 8], [0.0f32; 0]);
    let mut cursor = Cursor::default();
    let mut short =
        StateView::new(&mut ring, &mut quanta, &mut modes, &mut cursor, 2, 8, 0).unwrap();
    assert!(matches!(
        k.advance(&mut short, &[1.0, 2.0], ()),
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
    let poles = [
        [0.9 * 0.3f32.cos(), 0.9 * 0.3f32.sin()],
        [0.8 * 1.2f32.cos(), 0.8 * 1.2f32.sin()],
        [0.85, 0.0],
    ];
    table_with_poles(seed, storage, (2, 3, 6), &poles)
}

/// A table of N loads, P phases and H lags with tail poles `poles` (none:
/// a table without a tail), seeded random weights and coefficients.
fn table_with_poles(
    seed: u64,
    storage: Storage,
    (n, p, h): (usize, usize, usize),
    poles: &[[f32; 2]],
) -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let coefficients = (0..p * n * n * 2 * poles.len())
        .map(|_| rng.random_range(-1.0..1.0) * 1e-10)
        .collect();
    let spec = Spec {
        n,
        p,
        l: h,
        storage,
        modes: (!poles.is_empty()).then(|| (poles.to_vec(), coefficients)),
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

/// A table of N loads, P phases, H lags and M tail modes (|z| = 0.9, in
/// increasing frequency) with seeded random weights and coefficients.
fn shaped_table(
    seed: u64,
    storage: Storage,
    (n, p, h, m): (usize, usize, usize, usize),
) -> Vec<u8> {
    let poles: Vec<[f32; 2]> = (0..m)
        .map(|j| {
            let angle = 0.1 + 0.4 * j as f32;
            [0.9 * angle.cos(), 0.9 * angle.sin()]
        })
        .collect();
    table_with_poles(seed, storage, (n, p, h), &poles)
}

/// The table bytes one step reads, found by poisoning: each 4-byte word
/// between the header and the CRC-32 is changed in turn (NaN for an f32
/// word, both halves of an i16 pair altered, a pole halved), the table reopened without
/// its value scans, and the word counts as read if the step's output or the
/// state it leaves differs from the clean step's. The state has seen random
/// loads, so that every weight a step uses meets a non-zero sample.
fn bytes_read_per_step<const N: usize, const R: usize, const M: usize>(bytes: &[u8]) -> usize {
    let mut buf = AlignedBuf::new(bytes);
    let check = Checked::of(buf.as_slice()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (start, end) = (
        Table::from_bytes(buf.as_slice())
            .unwrap()
            .header()
            .header_len as usize,
        bytes.len() - 4,
    );
    let (storage, layout, state) = {
        let t = Table::from_bytes(buf.as_slice()).unwrap();
        let storage = t.storage();
        let layout =
            Layout::new(t.n_loads(), t.n_phases(), t.n_lags(), t.n_modes(), storage).unwrap();
        let kernel = Kernel::new(&t);
        let mut state = State::<N, R, M>::new(&kernel).unwrap();
        for _ in 0..3 * R {
            let p: [f32; N] = random_loads(&mut rng, N).try_into().unwrap();
            state.step(&kernel, p).unwrap();
        }
        (storage, layout, state)
    };
    let loads: [f32; N] = random_loads(&mut rng, N).try_into().unwrap();
    let step = |bytes: &[u8]| {
        let t = Table::reopen(bytes, check).unwrap();
        let kernel = Kernel::new(&t);
        let mut s = state.clone();
        let w = s.step(&kernel, loads).unwrap();
        (w, s)
    };
    let differs = |(w, s): ([f32; N], State<N, R, M>), (w0, s0): &([f32; N], State<N, R, M>)| {
        let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        bits(&w) != bits(w0)
            || bits(s.ring.as_flattened()) != bits(s0.ring.as_flattened())
            || bits(s.modes.as_flattened().as_flattened())
                != bits(s0.modes.as_flattened().as_flattened())
    };
    let clean = step(buf.as_slice());
    let mut read = 0;
    for at in (start..end).step_by(4) {
        let word: [u8; 4] = buf.as_slice()[at..at + 4].try_into().unwrap();
        let poison = if storage == Storage::I16 && layout.weights.contains(&at) {
            (u32::from_le_bytes(word) ^ 0x4000_4000).to_le_bytes()
        } else if layout.poles.contains(&at) {
            // a pole must stay one the reader accepts: |z| halved, its argument kept
            (f32::from_le_bytes(word) * 0.5).to_le_bytes()
        } else {
            f32::NAN.to_le_bytes()
        };
        buf.as_mut_slice()[at..at + 4].copy_from_slice(&poison);
        if differs(step(buf.as_slice()), &clean) {
            read += 4;
        }
        buf.as_mut_slice()[at..at + 4].copy_from_slice(&word);
    }
    read
}

/// What docs/PERFORMANCE.md states a constant-speed step reads of its
/// table (bytes): the two stored phases around the step's phase, each with
/// N² rows of H weights (and for i16 their N² scales) and N² tail rows of 2M
/// coefficients, and the M poles.
fn documented_bytes_per_step(n: usize, h: usize, m: usize, storage: Storage) -> usize {
    let (weight, scale) = match storage {
        Storage::F32 => (4, 0),
        Storage::I16 => (2, 4),
    };
    2 * n * n * (h * weight + scale + 2 * m * 4) + 2 * m * 4
}

#[test]
fn a_step_reads_the_documented_bytes_of_its_table() {
    // H even, so that an i16 row fills whole words and no word is shared
    let (n, p, h, m) = (2, 4, 8, 3);
    for storage in [Storage::F32, Storage::I16] {
        let b = shaped_table(17, storage, (n, p, h, m));
        let read = bytes_read_per_step::<2, 16, 3>(&b);
        assert_eq!(
            read,
            documented_bytes_per_step(n, h, m, storage),
            "{storage:?}"
        );
    }
    let b = shaped_table(18, Storage::F32, (3, 2, 6, 2));
    assert_eq!(
        bytes_read_per_step::<3, 12, 2>(&b),
        documented_bytes_per_step(3, 6, 2, Storage::F32)
    );
    let b = shaped_table(19, Storage::F32, (1, 3, 4, 0));
    assert_eq!(
        bytes_read_per_step::<1, 8, 0>(&b),
        documented_bytes_per_step(1, 4, 0, Storage::F32)
    );
}
