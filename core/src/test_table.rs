//! Test-only table encoder, written independently of [`crate::table::Layout`]
//! straight from `docs/TABLE_FORMAT.md`, so that reader and encoder check
//! each other.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::vec;
use std::vec::Vec;

use zerocopy::IntoBytes;

use crate::table::Storage;

/// `#[repr(align(4))]` wrapper for `include_bytes!` / static arrays.
#[repr(C, align(4))]
pub struct Aligned<B: ?Sized>(pub B);

/// A heap buffer whose bytes start on a 4-byte boundary.
pub struct AlignedBuf {
    words: Vec<u32>,
    len: usize,
}

impl AlignedBuf {
    pub fn new(bytes: &[u8]) -> Self {
        let mut words = vec![0u32; bytes.len().div_ceil(4)];
        words.as_mut_bytes()[..bytes.len()].copy_from_slice(bytes);
        Self {
            words,
            len: bytes.len(),
        }
    }

    pub fn as_slice(&self) -> &[u8] {
        &self.words.as_bytes()[..self.len]
    }

    pub fn as_mut_slice(&mut self) -> &mut [u8] {
        &mut self.words.as_mut_bytes()[..self.len]
    }
}

/// Shape and header of a synthetic table.
#[derive(Clone, Debug)]
pub struct Spec {
    pub n: usize,
    pub p: usize,
    pub l: usize,
    pub storage: Storage,
    pub dt_s: f64,
    pub speed: f64,
    pub bay: f64,
    pub positions: [f64; 8],
    pub track_hash: u64,
    pub scenario_hash: u64,
    pub estimated_error: f64,
    /// Overrides round(V·dt/d·2^32) if set.
    pub phase_step_override: Option<u32>,
    /// Tail poles `[re, im]` and coefficient rows `[p][k][i][a(M), b(M)]`:
    /// written as a version-2 table when set.
    pub modes: Option<(Vec<[f32; 2]>, Vec<f64>)>,
}

impl Default for Spec {
    fn default() -> Self {
        Self {
            n: 1,
            p: 1,
            l: 1,
            storage: Storage::F32,
            dt_s: 1e-4,
            speed: 20.0,
            bay: 0.6,
            positions: [0.0, 1.8, 3.6, 5.4, 7.2, 9.0, 10.8, 12.6],
            track_hash: 0x0123_4567_89ab_cdef,
            scenario_hash: 0xfedc_ba98_7654_3210,
            estimated_error: 1e-3,
            phase_step_override: None,
            modes: None,
        }
    }
}

impl Spec {
    pub fn phase_step(&self) -> u32 {
        self.phase_step_override.unwrap_or_else(|| {
            (self.speed * self.dt_s / self.bay * crate::table::PHASE_ONE).round() as u32
        })
    }

    /// Sets dt so that the phase step is exactly `step` (Q0.32).
    pub fn with_phase_step(mut self, step: u32) -> Self {
        self.dt_s = f64::from(step) / crate::table::PHASE_ONE * self.bay / self.speed;
        self.phase_step_override = Some(step);
        self
    }
}

fn pad_to(b: &mut Vec<u8>, m: usize) {
    while b.len() % m != 0 {
        b.push(0);
    }
}

/// Encodes `weights` (`[p][k][i][l]`, m/N) into table bytes.
pub fn encode(spec: &Spec, weights: &[f64]) -> Vec<u8> {
    let (n, p, l) = (spec.n, spec.p, spec.l);
    assert_eq!(weights.len(), p * n * n * l);
    let mut b = Vec::new();
    b.extend_from_slice(b"RAILGRN\0");
    let version: u16 = if spec.modes.is_some() { 2 } else { 1 };
    b.extend_from_slice(&version.to_le_bytes());
    b.push(spec.storage.code());
    b.push(1);
    let header_len = (128 + 8 * n).div_ceil(16) * 16;
    b.extend_from_slice(&(header_len as u32).to_le_bytes());
    for v in [n, p, l] {
        b.extend_from_slice(&(v as u32).to_le_bytes());
    }
    b.extend_from_slice(&spec.phase_step().to_le_bytes());
    for v in [spec.dt_s, spec.speed, spec.bay, spec.estimated_error] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&spec.track_hash.to_le_bytes());
    b.extend_from_slice(&spec.scenario_hash.to_le_bytes());
    let mut producer = [0u8; 32];
    producer[..19].copy_from_slice(b"railgreen-core test");
    b.extend_from_slice(&producer);
    if let Some((poles, _)) = &spec.modes {
        b.extend_from_slice(&(poles.len() as u32).to_le_bytes());
        // memory_lags: the head plus 400 expanded lags (informative)
        let memory = if poles.is_empty() { l } else { l + 400 };
        b.extend_from_slice(&(memory as u32).to_le_bytes());
    }
    b.resize(128, 0);
    for a in &spec.positions[..n] {
        b.extend_from_slice(&a.to_le_bytes());
    }
    pad_to(&mut b, 16);
    assert_eq!(b.len(), header_len);
    match spec.storage {
        Storage::F32 => {
            for w in weights {
                b.extend_from_slice(&(*w as f32).to_le_bytes());
            }
        }
        Storage::I16 => {
            let scales: Vec<f32> = weights
                .chunks(l)
                .map(|row| (row.iter().fold(0.0f64, |m, w| m.max(w.abs())) / 32767.0) as f32)
                .collect();
            for s in &scales {
                b.extend_from_slice(&s.to_le_bytes());
            }
            pad_to(&mut b, 16);
            for (row, s) in weights.chunks(l).zip(&scales) {
                for w in row {
                    let q = if *s > 0.0 {
                        (w / f64::from(*s)).round().clamp(-32767.0, 32767.0) as i16
                    } else {
                        0
                    };
                    b.extend_from_slice(&q.to_le_bytes());
                }
            }
        }
    }
    if let Some((poles, coefficients)) = &spec.modes {
        assert_eq!(coefficients.len(), p * n * n * 2 * poles.len());
        pad_to(&mut b, 16);
        // The modes in the order the reader requires (fast ones first, then
        // increasing arg z), each row's coefficients permuted with them.
        let order = kernel_order(poles, spec.dt_s);
        for part in [0, 1] {
            for &j in &order {
                b.extend_from_slice(&poles[j][part].to_le_bytes());
            }
        }
        let m = poles.len();
        for row in coefficients.chunks(2 * m) {
            for half in 0..2 {
                for &j in &order {
                    b.extend_from_slice(&(row[half * m + j] as f32).to_le_bytes());
                }
            }
        }
    }
    pad_to(&mut b, 4);
    let crc = crc32fast::hash(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    b
}

/// The indices of `poles` in the reader's order: those with
/// |z|² ≤ e^(−2·2000·dt) first (in their given order), then the others by
/// increasing arg z (stable).
pub fn kernel_order(poles: &[[f32; 2]], dt_s: f64) -> Vec<usize> {
    // the kernel's fast_modulus2, written out: this file is also a bench's module
    let fast2 = libm::exp(-2.0 * 2000.0 * dt_s) as f32;
    let slow = |z: &[f32; 2]| z[0] * z[0] + z[1] * z[1] > fast2;
    let angle = |z: &[f32; 2]| libm::atan2(f64::from(z[1]), f64::from(z[0]));
    let mut order: Vec<usize> = (0..poles.len()).collect();
    order.sort_by(|&a, &b| {
        let (za, zb) = (&poles[a], &poles[b]);
        slow(za).cmp(&slow(zb)).then(if slow(za) && slow(zb) {
            angle(za).total_cmp(&angle(zb))
        } else {
            core::cmp::Ordering::Equal
        })
    });
    order
}

/// Recomputes the trailing CRC-32 after a deliberate edit.
pub fn reseal(b: &mut [u8]) {
    if b.len() >= 4 {
        let end = b.len() - 4;
        let crc = crc32fast::hash(&b[..end]);
        b[end..].copy_from_slice(&crc.to_le_bytes());
    }
}

/// Reference: the weights `[p][k][i][l]` for l < `lags` (≥ H), the head
/// exactly as stored and the tail `Σ a Re z^j + b Im z^j` evaluated in f64
/// from the stored f32 poles and coefficients.
pub fn expanded_weights(t: &crate::table::Table<'_>, lags: usize) -> Vec<f64> {
    let h = t.n_lags();
    let m = t.modes();
    let head = stored_weights(t);
    let mut out = Vec::new();
    for (row, w) in head.chunks(h).enumerate() {
        out.extend_from_slice(w);
        let c = m.coefficient_row(row).unwrap();
        for j in 0..lags - h {
            let mut v = 0.0;
            for q in 0..m.len() {
                let z =
                    num_complex::Complex64::new(f64::from(m.poles_re[q]), f64::from(m.poles_im[q]));
                let zj = z.powu(j as u32);
                v += f64::from(c[q]) * zj.re + f64::from(c[m.len() + q]) * zj.im;
            }
            out.push(v);
        }
    }
    out
}

/// Reference: all stored weights `[p][k][i][l]` exactly as the kernel sees
/// them (f32, or f32 scale times i16 count), widened to f64 without rounding.
pub fn stored_weights(t: &crate::table::Table<'_>) -> Vec<f64> {
    match t.payload() {
        crate::table::Payload::F32(w) => w.iter().map(|&x| f64::from(x)).collect(),
        crate::table::Payload::I16 { scales, values } => values
            .chunks(t.n_lags())
            .zip(scales)
            .flat_map(|(row, &s)| row.iter().map(move |&v| f64::from(s) * f64::from(v)))
            .collect(),
    }
}

/// Encodes `tables` (each a whole table, in increasing speed) into set bytes,
/// straight from `docs/TABLE_FORMAT.md` ("Table sets").
pub fn encode_set(speeds: &[f64], tables: &[Vec<u8>]) -> Vec<u8> {
    let s = tables.len();
    let header_len = 32 + 16 * s;
    let mut b = Vec::new();
    b.extend_from_slice(b"RAILGRS\0");
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&0u16.to_le_bytes());
    b.extend_from_slice(&(header_len as u32).to_le_bytes());
    b.extend_from_slice(&(s as u32).to_le_bytes());
    b.extend_from_slice(&[0u8; 12]); // reserved, header CRC (patched below), reserved
    let mut offset = header_len.next_multiple_of(16);
    for (v, t) in speeds.iter().zip(tables) {
        b.extend_from_slice(&v.to_le_bytes());
        b.extend_from_slice(&(offset as u32).to_le_bytes());
        b.extend_from_slice(&(t.len() as u32).to_le_bytes());
        offset = (offset + t.len()).next_multiple_of(16);
    }
    let crc = crc32fast::hash(&b);
    b[24..28].copy_from_slice(&crc.to_le_bytes());
    for t in tables {
        pad_to(&mut b, 16);
        b.extend_from_slice(t);
    }
    b
}

/// The two tables of `tests/data/speeds_f32.rgs`: N = 1, P = 2, H = 2, one
/// pole 0.5, at 10 m/s (head `[2e-9, 1e-9]` at both phases) and at 20 m/s
/// (the head of `modal_f32.rgt`); tail `a = 1e-9, b = 0` in both.
pub fn speeds_f32() -> Vec<u8> {
    let spec = |speed: f64| Spec {
        n: 1,
        p: 2,
        l: 2,
        speed,
        modes: Some((vec![[0.5, 0.0]], vec![1e-9, 0.0, 1e-9, 0.0])),
        ..Spec::default()
    };
    let slow = encode(&spec(10.0), &[2e-9, 1e-9, 2e-9, 1e-9]);
    let fast = encode(&spec(20.0), &[4e-9, 2e-9, 3e-9, 2e-9]);
    encode_set(&[10.0, 20.0], &[slow, fast])
}
