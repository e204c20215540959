//! Writer of the railgreen table format, version 2 (`docs/TABLE_FORMAT.md`).
//!
//! [`encode_table`] validates a [`TableSpec`], its full-rate weights and its
//! recursive tail ([`TailModes`]) and produces
//! the exact bytes that `railgreen_core::Table::from_bytes` accepts (the
//! command line's `output::write_atomic` puts them on disk).

use railgreen_core::table::{FIXED_HEADER_LEN, MAGIC, PHASE_ONE, PRODUCER_LEN, VERSION, crc32};
pub use railgreen_core::table::{Quantity, Storage};

/// Producer string written into every table (at most 32 ASCII bytes).
pub const PRODUCER: &str = concat!("railgreen-precompute ", env!("CARGO_PKG_VERSION"));

/// Largest i16 count used by the quantiser (symmetric range, −32768 unused).
pub const I16_FULL_SCALE: f64 = 32767.0;

/// Everything of a table except its weights.
#[derive(Clone, Debug, PartialEq)]
pub struct TableSpec {
    /// Number of loads N ≥ 1.
    pub n_loads: usize,
    /// Number of stored phases P ≥ 1 per sleeper bay.
    pub n_phases: usize,
    /// Number of full-rate lags H ≥ 1 (lag 0 included).
    pub n_lags: usize,
    /// Lags the table represents (≥ H; ignored and written as H without a tail).
    pub memory_lags: usize,
    /// Time step dt (s), finite and > 0.
    pub dt_s: f64,
    /// Load speed V (m/s), finite and > 0, with V·dt < d.
    pub speed_m_per_s: f64,
    /// Sleeper bay d (m), finite and > 0.
    pub sleeper_bay_m: f64,
    /// Initial load positions a_i (m), N finite values.
    pub load_positions_m: Vec<f64>,
    /// FNV-1a 64 of the canonical track parameter text.
    pub track_hash: u64,
    /// FNV-1a 64 of the canonical scenario text.
    pub scenario_hash: u64,
    /// Estimated relative error of the table (informative), finite and ≥ 0.
    pub estimated_error: f64,
    /// Payload storage.
    pub storage: Storage,
}

/// The recursive tail of a table: for lags `H + j`, j ≥ 0,
/// `W = Σ_m a_m Re(z_m^j) + b_m Im(z_m^j)`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TailModes {
    /// Poles `[re, im]` in f32 (the kernel's own values), each |z| < 1.
    pub poles: Vec<[f32; 2]>,
    /// `P·N·N` rows of `[a_0..a_M, b_0..b_M]` (m/N), order `[p][k][i]`.
    pub coefficients: Vec<f64>,
}

/// Why a table could not be encoded.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TableWriteError {
    /// The tables given for a table set do not make one.
    #[error("table set: {0}")]
    InvalidSet(String),
    /// A specification field is out of range.
    #[error("table spec field `{field}` out of range: {requirement}")]
    InvalidSpec {
        /// Name of the field of [`TableSpec`].
        field: &'static str,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// The weight slice does not have P·N·N·L entries.
    #[error("expected {expected} weights (P·N·N·L), got {actual}")]
    WeightsLength {
        /// P·N·N·L.
        expected: usize,
        /// Length supplied.
        actual: usize,
    },
    /// A weight is NaN, infinite, or too large for `f32`.
    #[error("weight {index} ([p][k][i][l] order) is {value}, not a finite f32")]
    BadWeight {
        /// Flat index in `[p][k][i][l]` order.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A pole is not finite or not strictly inside the unit circle, or the
    /// coefficients do not have P·N·N·2·M finite entries.
    #[error("tail modes invalid: {0}")]
    BadTail(&'static str),
    /// The table would not fit the format's u32 fields or memory.
    #[error("table too large: {0}")]
    TooLarge(&'static str),
}

fn invalid(field: &'static str, requirement: &'static str) -> TableWriteError {
    TableWriteError::InvalidSpec { field, requirement }
}

fn positive(v: f64, field: &'static str) -> Result<f64, TableWriteError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(field, "must be finite and > 0"))
    }
}

/// The phase advance per step as a Q0.32 fraction of the bay:
/// round(V·dt/d·2^32). Fails unless 1 ≤ result and V·dt < d.
pub fn phase_step_q32(speed_m_per_s: f64, dt_s: f64, bay_m: f64) -> Result<u32, TableWriteError> {
    let v = positive(speed_m_per_s, "speed_m_per_s")?;
    let dt = positive(dt_s, "dt_s")?;
    let d = positive(bay_m, "sleeper_bay_m")?;
    let exact = v * dt / d * PHASE_ONE;
    if exact >= PHASE_ONE {
        return Err(invalid(
            "speed_m_per_s",
            "the loads must advance less than one sleeper bay per step (V·dt < d)",
        ));
    }
    let step = exact.round();
    if !(1.0..PHASE_ONE).contains(&step) {
        return Err(invalid(
            "dt_s",
            "phase step round(V·dt/d·2^32) must be between 1 and 2^32 − 1",
        ));
    }
    Ok(step as u32)
}

fn pad_to(b: &mut Vec<u8>, m: usize) {
    let len = b.len().div_ceil(m) * m;
    b.resize(len, 0);
}

fn dim(v: usize, field: &'static str) -> Result<u32, TableWriteError> {
    if v == 0 {
        return Err(invalid(field, "must be ≥ 1"));
    }
    u32::try_from(v).map_err(|_| invalid(field, "must fit in u32"))
}

/// Encodes a table without a tail (M = 0); see [`encode_table_with_tail`].
pub fn encode_table(spec: &TableSpec, weights: &[f64]) -> Result<Vec<u8>, TableWriteError> {
    encode_table_with_tail(spec, weights, &TailModes::default())
}

/// Encodes a table. `weights` holds P·N·N·H values W_{k,i}(φ_p, l) in m/N,
/// order `[p][k][i][l]`, l < H = `spec.n_lags`; `tail` continues every row
/// beyond H. For [`Storage::I16`] each head row (fixed p, k, i) gets the
/// scale max|w|/32767 (stored as f32) and counts round(w/scale); the tail
/// is always f32.
pub fn encode_table_with_tail(
    spec: &TableSpec,
    weights: &[f64],
    tail: &TailModes,
) -> Result<Vec<u8>, TableWriteError> {
    let n = dim(spec.n_loads, "n_loads")?;
    let p = dim(spec.n_phases, "n_phases")?;
    let l = dim(spec.n_lags, "n_lags")?;
    let phase_step = phase_step_q32(spec.speed_m_per_s, spec.dt_s, spec.sleeper_bay_m)?;
    if !(spec.estimated_error.is_finite() && spec.estimated_error >= 0.0) {
        return Err(invalid("estimated_error", "must be finite and ≥ 0"));
    }
    if spec.load_positions_m.len() != spec.n_loads {
        return Err(invalid("load_positions_m", "must have n_loads entries"));
    }
    if !spec.load_positions_m.iter().all(|a| a.is_finite()) {
        return Err(invalid("load_positions_m", "every position must be finite"));
    }
    let rows = spec
        .n_phases
        .checked_mul(spec.n_loads)
        .and_then(|r| r.checked_mul(spec.n_loads))
        .ok_or(TableWriteError::TooLarge("P·N·N overflows usize"))?;
    let expected = rows
        .checked_mul(spec.n_lags)
        .ok_or(TableWriteError::TooLarge("P·N·N·L overflows usize"))?;
    if weights.len() != expected {
        return Err(TableWriteError::WeightsLength {
            expected,
            actual: weights.len(),
        });
    }
    if let Some((index, &value)) = weights
        .iter()
        .enumerate()
        .find(|(_, w)| !(w.is_finite() && w.abs() <= f64::from(f32::MAX)))
    {
        return Err(TableWriteError::BadWeight { index, value });
    }
    let m = tail.poles.len();
    if !tail.poles.iter().all(|&[re, im]| {
        let (re, im) = (f64::from(re), f64::from(im));
        re.is_finite() && im.is_finite() && re * re + im * im < 1.0
    }) {
        return Err(TableWriteError::BadTail(
            "every pole must be finite with |z| < 1",
        ));
    }
    if rows.checked_mul(2 * m) != Some(tail.coefficients.len()) {
        return Err(TableWriteError::BadTail(
            "coefficients must have P·N·N·2·M entries",
        ));
    }
    if !tail
        .coefficients
        .iter()
        .all(|c| c.is_finite() && c.abs() <= f64::from(f32::MAX))
    {
        return Err(TableWriteError::BadTail(
            "every coefficient must be a finite f32",
        ));
    }
    let n_modes = u32::try_from(m).map_err(|_| TableWriteError::TooLarge("n_modes"))?;
    let header_len = (FIXED_HEADER_LEN + 8 * spec.n_loads).div_ceil(16) * 16;
    let header_len_u32 =
        u32::try_from(header_len).map_err(|_| TableWriteError::TooLarge("header_len"))?;
    let producer = PRODUCER.as_bytes();
    debug_assert!(producer.len() <= PRODUCER_LEN && producer.is_ascii());

    let payload_bytes = match spec.storage {
        Storage::F32 => expected.checked_mul(4),
        Storage::I16 => expected
            .checked_mul(2)
            .and_then(|v| v.checked_add(rows * 4 + 32)),
    }
    .and_then(|v| v.checked_add(16 + 4 * (2 * m + tail.coefficients.len())))
    .ok_or(TableWriteError::TooLarge("payload size overflows usize"))?;
    let mut b = Vec::new();
    b.try_reserve_exact(header_len + payload_bytes + 8)
        .map_err(|_| TableWriteError::TooLarge("cannot allocate the table"))?;

    b.extend_from_slice(&MAGIC);
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.push(spec.storage.code());
    b.push(Quantity::RailDisplacement.code());
    b.extend_from_slice(&header_len_u32.to_le_bytes());
    for v in [n, p, l, phase_step] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in [
        spec.dt_s,
        spec.speed_m_per_s,
        spec.sleeper_bay_m,
        spec.estimated_error,
    ] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&spec.track_hash.to_le_bytes());
    b.extend_from_slice(&spec.scenario_hash.to_le_bytes());
    let mut field = [0u8; PRODUCER_LEN];
    field[..producer.len()].copy_from_slice(producer);
    b.extend_from_slice(&field);
    b.extend_from_slice(&n_modes.to_le_bytes());
    let memory_lags = if m == 0 {
        l
    } else {
        u32::try_from(spec.memory_lags.max(spec.n_lags))
            .map_err(|_| invalid("memory_lags", "must fit in u32"))?
    };
    b.extend_from_slice(&memory_lags.to_le_bytes());
    b.resize(FIXED_HEADER_LEN, 0); // reserved
    for a in &spec.load_positions_m {
        b.extend_from_slice(&a.to_le_bytes());
    }
    pad_to(&mut b, 16);
    debug_assert_eq!(b.len(), header_len);

    match spec.storage {
        Storage::F32 => {
            for &w in weights {
                b.extend_from_slice(&(w as f32).to_le_bytes());
            }
        }
        Storage::I16 => {
            let scales: Vec<f32> = weights
                .chunks_exact(spec.n_lags)
                .map(|row| (row.iter().fold(0.0f64, |m, w| m.max(w.abs())) / I16_FULL_SCALE) as f32)
                .collect();
            for s in &scales {
                b.extend_from_slice(&s.to_le_bytes());
            }
            pad_to(&mut b, 16);
            for (row, &s) in weights.chunks_exact(spec.n_lags).zip(&scales) {
                let s = f64::from(s);
                for &w in row {
                    let q = if s > 0.0 {
                        (w / s).round().clamp(-I16_FULL_SCALE, I16_FULL_SCALE) as i16
                    } else {
                        0
                    };
                    b.extend_from_slice(&q.to_le_bytes());
                }
            }
        }
    }
    if m > 0 {
        pad_to(&mut b, 16);
        for part in 0..2 {
            for z in &tail.poles {
                b.extend_from_slice(&z[part].to_le_bytes());
            }
        }
        for &c in &tail.coefficients {
            b.extend_from_slice(&(c as f32).to_le_bytes());
        }
    }
    pad_to(&mut b, 4);
    let crc = crc32(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    Ok(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use railgreen_core::{Kernel, Payload, Table, TableError};

    use crate::run::simulate::AlignedBytes;

    fn aligned(bytes: &[u8]) -> AlignedBytes {
        AlignedBytes::new(bytes)
    }

    fn view(a: &AlignedBytes) -> &[u8] {
        a.bytes()
    }

    fn spec(storage: Storage) -> TableSpec {
        TableSpec {
            n_loads: 2,
            n_phases: 3,
            n_lags: 17,
            memory_lags: 17,
            dt_s: 1e-4,
            speed_m_per_s: 80.0,
            sleeper_bay_m: 0.6,
            load_positions_m: vec![0.0, 1.8],
            track_hash: 42,
            scenario_hash: 43,
            estimated_error: 2e-3,
            storage,
        }
    }

    fn weights(s: &TableSpec) -> Vec<f64> {
        (0..s.n_phases * s.n_loads * s.n_loads * s.n_lags)
            .map(|j| (j as f64 * 0.71).sin() * 1e-9 * (1.0 + (j % 5) as f64))
            .collect()
    }

    #[test]
    fn phase_step_is_rounded_and_validated() {
        assert_eq!(phase_step_q32(20.0, 1e-4, 0.6).unwrap(), 14_316_558);
        assert_eq!(phase_step_q32(0.3, 1.0, 0.6).unwrap(), 1 << 31);
        assert!(phase_step_q32(0.6, 1.0, 0.6).is_err()); // V·dt = d
        assert!(phase_step_q32(1e-12, 1e-4, 0.6).is_err()); // rounds to 0
        assert!(phase_step_q32(f64::NAN, 1e-4, 0.6).is_err());
        assert!(phase_step_q32(20.0, -1e-4, 0.6).is_err());
        assert!(phase_step_q32(20.0, 1e-4, 0.0).is_err());
    }

    #[test]
    fn round_trip_f32_and_i16() {
        for storage in [Storage::F32, Storage::I16] {
            let s = spec(storage);
            let w = weights(&s);
            let bytes = encode_table(&s, &w).unwrap();
            let a = aligned(&bytes);
            let t = Table::from_bytes(view(&a)).unwrap();
            let h = t.header();
            assert_eq!((t.n_loads(), t.n_phases(), t.n_lags()), (2, 3, 17));
            assert_eq!(h.storage, storage);
            assert_eq!(h.producer_str(), PRODUCER);
            assert_eq!((h.track_hash, h.scenario_hash), (42, 43));
            assert_eq!(h.estimated_error, 2e-3);
            assert_eq!(t.dt_s(), 1e-4);
            assert_eq!(t.speed_m_per_s(), 80.0);
            assert_eq!(t.sleeper_bay_m(), 0.6);
            assert_eq!(t.phase_step(), phase_step_q32(80.0, 1e-4, 0.6).unwrap());
            assert_eq!(t.load_positions_m().collect::<Vec<_>>(), vec![0.0, 1.8]);
            for p in 0..3 {
                for k in 0..2 {
                    for i in 0..2 {
                        let r = (p * 2 + k) * 2 + i;
                        let row_w = &w[r * 17..(r + 1) * 17];
                        let max = row_w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                        let row = t.row(p, k, i).unwrap();
                        for (l, &want) in row_w.iter().enumerate() {
                            let got = f64::from(row.weight(l).unwrap());
                            let tol = match storage {
                                Storage::F32 => want.abs() * 6e-8,
                                Storage::I16 => max / I16_FULL_SCALE * 0.5 * 1.001,
                            };
                            assert!((got - want).abs() <= tol, "{storage:?} {r} {l}");
                        }
                    }
                }
            }
            if let (Storage::I16, Payload::I16 { values, .. }) = (storage, t.payload()) {
                // every row uses the full scale
                for row in values.chunks(17) {
                    assert_eq!(row.iter().map(|v| v.unsigned_abs()).max(), Some(32767));
                }
            }
            // and the kernel accepts it
            assert!(railgreen_core::State::<2, 34, 0>::new(&Kernel::new(&t)).is_ok());
        }
    }

    #[test]
    fn matches_the_core_golden_file_byte_for_byte() {
        // core/tests/data/tiny_i16.rgt is produced by core's independent
        // test encoder; only the producer text (and so the CRC) differ.
        let golden = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../core/tests/data/tiny_i16.rgt"
        ))
        .unwrap();
        let s = TableSpec {
            n_loads: 3,
            n_phases: 3,
            n_lags: 5,
            memory_lags: 5,
            dt_s: 1e-4,
            speed_m_per_s: 20.0,
            sleeper_bay_m: 0.6,
            load_positions_m: vec![0.0, 1.8, 3.6],
            track_hash: 0x0123_4567_89ab_cdef,
            scenario_hash: 0xfedc_ba98_7654_3210,
            estimated_error: 1e-3,
            storage: Storage::I16,
        };
        let w: Vec<f64> = (0..60)
            .map(|j| ((j as f64) * 0.37).sin() * 1e-9)
            .cycle()
            .take(135)
            .collect();
        let mut bytes = encode_table(&s, &w).unwrap();
        assert_eq!(bytes.len(), golden.len());
        // the golden file is version 1; without modes version 2 is the same layout
        assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), 2);
        bytes[8..10].copy_from_slice(&golden[8..10]);
        // version 2's memory_lags (= H without modes) is reserved zero in version 1
        assert_eq!(u32::from_le_bytes(bytes[116..120].try_into().unwrap()), 5);
        bytes[116..120].copy_from_slice(&golden[116..120]);
        bytes[80..112].copy_from_slice(&golden[80..112]);
        let end = bytes.len() - 4;
        assert_eq!(&bytes[..end], &golden[..end]);
    }

    #[test]
    fn invalid_specs_are_rejected() {
        let s = spec(Storage::F32);
        let w = weights(&s);
        let field = |s: &TableSpec, w: &[f64]| match encode_table(s, w) {
            Err(TableWriteError::InvalidSpec { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(
            field(
                &TableSpec {
                    n_loads: 0,
                    ..s.clone()
                },
                &w
            ),
            "n_loads"
        );
        assert_eq!(
            field(
                &TableSpec {
                    n_phases: 0,
                    ..s.clone()
                },
                &w
            ),
            "n_phases"
        );
        assert_eq!(
            field(
                &TableSpec {
                    n_lags: 0,
                    ..s.clone()
                },
                &w
            ),
            "n_lags"
        );
        assert_eq!(
            field(
                &TableSpec {
                    dt_s: f64::NAN,
                    ..s.clone()
                },
                &w
            ),
            "dt_s"
        );
        assert_eq!(
            field(
                &TableSpec {
                    speed_m_per_s: 1e4,
                    ..s.clone()
                },
                &w
            ),
            "speed_m_per_s"
        );
        assert_eq!(
            field(
                &TableSpec {
                    estimated_error: -1.0,
                    ..s.clone()
                },
                &w
            ),
            "estimated_error"
        );
        assert_eq!(
            field(
                &TableSpec {
                    load_positions_m: vec![0.0],
                    ..s.clone()
                },
                &w
            ),
            "load_positions_m"
        );
        assert_eq!(
            field(
                &TableSpec {
                    load_positions_m: vec![0.0, f64::INFINITY],
                    ..s.clone()
                },
                &w
            ),
            "load_positions_m"
        );
        assert_eq!(
            encode_table(&s, &w[1..]),
            Err(TableWriteError::WeightsLength {
                expected: w.len(),
                actual: w.len() - 1
            })
        );
        let mut bad = w.clone();
        bad[7] = f64::NAN;
        assert!(matches!(
            encode_table(&s, &bad),
            Err(TableWriteError::BadWeight { index: 7, .. })
        ));
        bad[7] = 1e39;
        assert!(matches!(
            encode_table(&s, &bad),
            Err(TableWriteError::BadWeight { index: 7, .. })
        ));
    }

    #[test]
    fn zero_rows_quantise_to_zero_scale() {
        let s = spec(Storage::I16);
        let w = vec![0.0; weights(&s).len()];
        let bytes = encode_table(&s, &w).unwrap();
        let a = aligned(&bytes);
        let t = Table::from_bytes(view(&a)).unwrap();
        assert_eq!(t.row(2, 1, 1).unwrap().weight(16), Some(0.0));
    }

    #[test]
    fn a_corrupted_copy_is_rejected_by_the_reader() {
        let s = spec(Storage::F32);
        let bytes = encode_table(&s, &weights(&s)).unwrap();
        // a corrupted copy is rejected by the reader
        let mut corrupt = bytes.clone();
        corrupt[300] ^= 0x40;
        let a = aligned(&corrupt);
        assert!(matches!(
            Table::from_bytes(view(&a)),
            Err(TableError::CrcMismatch { .. })
        ));
    }
}
