//! Zero-copy reader of the railgreen table format, versions 1 and 2.
//!
//! The byte layout is specified in `docs/TABLE_FORMAT.md`; this module is its
//! reference reader. [`Table::from_bytes`] validates *everything* (size,
//! CRC-32, every header field, every payload value, zero padding) and then
//! hands out views into the original bytes: no allocation, no copy, no panic
//! on any input.
//!
//! The input must be 4-byte aligned so that the payload can be viewed in
//! place as `f32` / `i16`. For a table in flash:
//!
//! ```
//! #[repr(C, align(4))]
//! struct Aligned<B: ?Sized>(B);
//! // static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!("track.rgt"));
//! static TABLE: &Aligned<[u8]> = &Aligned([0u8; 12]);
//! let bytes: &[u8] = &TABLE.0;
//! assert_eq!(bytes.as_ptr() as usize % 4, 0);
//! assert!(railgreen_core::Table::from_bytes(bytes).is_err()); // 12 zero bytes are no table
//! ```

use core::ops::Range;

use zerocopy::FromBytes;

use crate::error::TableError;

/// The eight magic bytes at offset 0.
///
/// ```
/// use railgreen_core::table::MAGIC;
/// let bytes = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt"));
/// assert_eq!(bytes[..8], MAGIC);
/// assert_eq!(&MAGIC, b"RAILGRN\0");
/// ```
pub const MAGIC: [u8; 8] = *b"RAILGRN\0";
/// The format version written by this crate (version 1 is still read).
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
/// use railgreen_core::{Table, table::VERSION};
/// let table = Table::from_bytes(&TABLE.0)?; // tests/data/modal_f32.rgt
/// assert_eq!(table.header().version, VERSION); // a table with a modal tail
/// assert_eq!(table.n_modes(), 1);
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
pub const VERSION: u16 = 2;
/// The first format version: a full-rate memory only (no modal tail).
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Table, table::VERSION_1};
/// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
/// assert_eq!(table.header().version, VERSION_1);
/// assert_eq!((table.n_modes(), table.memory_lags()), (0, table.n_lags()));
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
pub const VERSION_1: u16 = 1;
/// Length of the fixed part of the header (bytes).
///
/// ```
/// use railgreen_core::table::FIXED_HEADER_LEN;
/// use railgreen_core::{Table, TableError};
/// let e = Table::from_bytes(&[0u8; 64]).err(); // shorter than the fixed header
/// assert_eq!(e, Some(TableError::Truncated { expected: FIXED_HEADER_LEN, actual: 64 }));
/// ```
pub const FIXED_HEADER_LEN: usize = 128;
/// Length of the NUL-padded ASCII producer field (bytes).
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Table, table::PRODUCER_LEN};
/// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
/// let header = table.header();
/// assert_eq!(header.producer.len(), PRODUCER_LEN);
/// assert_eq!(header.producer_str(), "railgreen-core test"); // up to the first NUL
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
pub const PRODUCER_LEN: usize = 32;

// Offsets of the fixed header fields (bytes).
const OFF_VERSION: usize = 8;
const OFF_STORAGE: usize = 10;
const OFF_QUANTITY: usize = 11;
const OFF_HEADER_LEN: usize = 12;
const OFF_N_LOADS: usize = 16;
const OFF_N_PHASES: usize = 20;
const OFF_N_LAGS: usize = 24;
const OFF_PHASE_STEP: usize = 28;
const OFF_DT: usize = 32;
const OFF_SPEED: usize = 40;
const OFF_BAY: usize = 48;
const OFF_ERROR: usize = 56;
const OFF_TRACK_HASH: usize = 64;
const OFF_SCENARIO_HASH: usize = 72;
const OFF_PRODUCER: usize = 80;
const OFF_N_MODES: usize = 112;
const OFF_MEMORY_LAGS: usize = 116;
/// Reserved bytes start here in version 1 (n_modes is reserved, zero, there).
const OFF_RESERVED_V1: usize = 112;
const OFF_RESERVED: usize = 120;

/// 2^32 as `f64`: one sleeper bay in Q0.32 phase units.
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Table, table::PHASE_ONE};
/// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
/// // the phase step is V·dt/d of a bay, in units of 2^-32 bays
/// let step = table.speed_m_per_s() * table.dt_s() / table.sleeper_bay_m() * PHASE_ONE;
/// assert_eq!(f64::from(table.phase_step()), step.round());
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
pub const PHASE_ONE: f64 = 4_294_967_296.0;
/// [`PHASE_ONE`] in `f32` (exactly representable), for the kernel's single-precision phase arithmetic.
///
/// ```
/// use railgreen_core::table::{PHASE_ONE, PHASE_ONE_F32};
/// assert_eq!(f64::from(PHASE_ONE_F32), PHASE_ONE);
/// let half_bay = (1u32 << 31) as f32 / PHASE_ONE_F32; // q = 2^31 is half a bay
/// assert_eq!(half_bay, 0.5);
/// ```
pub const PHASE_ONE_F32: f32 = 4_294_967_296.0;

#[cfg(not(target_endian = "little"))]
compile_error!(
    "railgreen-core reads little-endian tables in place and needs a little-endian target"
);

/// How the weights are stored in the payload (`"f32"` or `"i16"` with serde,
/// as in a scenario file's `storage`).
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Table, table::Storage};
/// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
/// assert_eq!(table.storage(), Storage::I16);
/// assert_eq!(Storage::from_code(table.storage().code()), Some(Storage::I16));
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Storage {
    /// IEEE-754 binary32 weights (m/N).
    F32 = 1,
    /// 16-bit integers with one `f32` scale per row (weight = scale · value, m/N).
    I16 = 2,
}

impl Storage {
    /// Decodes the storage code of header offset 10.
    ///
    /// ```
    /// use railgreen_core::table::Storage;
    /// assert_eq!(Storage::from_code(1), Some(Storage::F32));
    /// assert_eq!(Storage::from_code(2), Some(Storage::I16));
    /// assert_eq!(Storage::from_code(0), None);
    /// ```
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            1 => Some(Self::F32),
            2 => Some(Self::I16),
            _ => None,
        }
    }

    /// The storage code written at header offset 10.
    ///
    /// ```
    /// use railgreen_core::table::Storage;
    /// assert_eq!((Storage::F32.code(), Storage::I16.code()), (1, 2));
    /// let bytes = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt"));
    /// assert_eq!(bytes[10], Storage::I16.code());
    /// ```
    pub const fn code(self) -> u8 {
        self as u8
    }
}

/// What the weights mean physically.
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Table, table::Quantity};
/// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
/// assert_eq!(table.header().quantity, Quantity::RailDisplacement); // m/N
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Quantity {
    /// Rail vertical displacement under load k per newton of a unit hat
    /// (piecewise-linear) pulse of load i (m/N).
    RailDisplacement = 1,
}

impl Quantity {
    /// Decodes the quantity code of header offset 11.
    ///
    /// ```
    /// use railgreen_core::table::Quantity;
    /// assert_eq!(Quantity::from_code(1), Some(Quantity::RailDisplacement));
    /// assert_eq!(Quantity::from_code(2), None);
    /// ```
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            1 => Some(Self::RailDisplacement),
            _ => None,
        }
    }

    /// The quantity code written at header offset 11.
    ///
    /// ```
    /// use railgreen_core::table::Quantity;
    /// let bytes = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt"));
    /// assert_eq!(bytes[11], Quantity::RailDisplacement.code());
    /// ```
    pub const fn code(self) -> u8 {
        self as u8
    }
}

/// The decoded, validated fixed header of a table.
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Table, table::{Header, Storage, VERSION_1}};
/// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
/// let h: Header = *table.header(); // `Copy`
/// assert_eq!((h.version, h.storage), (VERSION_1, Storage::I16));
/// assert_eq!((h.n_loads, h.n_phases, h.n_lags, h.n_modes, h.memory_lags), (3, 3, 5, 0, 5));
/// assert_eq!(h.header_len, 160); // 128 + 8·3 rounded up to 16
/// assert_eq!((h.dt_s, h.speed_m_per_s, h.sleeper_bay_m), (1e-4, 20.0, 0.6));
/// assert!(h.estimated_error >= 0.0);
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Header {
    /// Format version ([`VERSION_1`] or [`VERSION`]).
    pub version: u16,
    /// Payload storage.
    pub storage: Storage,
    /// Physical meaning of the weights.
    pub quantity: Quantity,
    /// Offset of the payload (bytes) = 128 + 8·N rounded up to 16.
    pub header_len: u32,
    /// Number of loads N ≥ 1.
    pub n_loads: u32,
    /// Number of stored phases P ≥ 1 (rows per sleeper bay).
    pub n_phases: u32,
    /// Number of full-rate lags H ≥ 1 (lag 0 included): the head of the memory.
    pub n_lags: u32,
    /// Number of modes M of the recursive tail (0: the memory ends after the head; always 0 in version 1).
    pub n_modes: u32,
    /// Lags the table represents, L ≥ H: the head plus the lags its tail
    /// was fitted to (= H without a tail). After L steps the response to
    /// loads before the start has decayed to the table's memory error.
    pub memory_lags: u32,
    /// Phase advance per step, Q0.32 fraction of the bay: round(V·dt/d·2^32) ≥ 1.
    pub phase_step: u32,
    /// Time step dt (s).
    pub dt_s: f64,
    /// Load speed V (m/s).
    pub speed_m_per_s: f64,
    /// Sleeper bay (support spacing) d (m).
    pub sleeper_bay_m: f64,
    /// Producer's estimate of the relative error of the table (informative, ≥ 0).
    pub estimated_error: f64,
    /// FNV-1a 64 hash of the producer's canonical track parameter text.
    pub track_hash: u64,
    /// FNV-1a 64 hash of the producer's canonical scenario text.
    pub scenario_hash: u64,
    /// Producer name and version, printable ASCII, NUL padded.
    pub producer: [u8; PRODUCER_LEN],
}

/// The counts are the format's `u32` fields; [`Table`] gives them as `usize`.
impl Header {
    /// The producer field up to its first NUL (validated printable ASCII).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// let header = table.header();
    /// assert_eq!(header.producer_str(), "railgreen-core test");
    /// assert!(header.producer[19..].iter().all(|&b| b == 0)); // the NUL padding
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn producer_str(&self) -> &str {
        let end = self
            .producer
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(PRODUCER_LEN);
        self.producer
            .get(..end)
            .and_then(|b| core::str::from_utf8(b).ok())
            .unwrap_or("")
    }
}

/// Byte layout of a table, computed from its shape with overflow checks.
///
/// ```
/// use railgreen_core::table::{Layout, Storage};
/// // tests/data/tiny_i16.rgt: N = 3, P = 3, H = 5, i16, no tail
/// let l = Layout::new(3, 3, 5, 0, Storage::I16)?;
/// assert_eq!(l.header_len, 160); // 128 + 8·N = 152, rounded up to 16
/// assert_eq!(l.scales, 160..268); // P·N·N = 27 row scales
/// assert_eq!(l.weights, 272..542); // 135 counts, from a 16-byte boundary
/// assert!(l.poles.is_empty() && l.coefficients.is_empty());
/// assert_eq!((l.crc_offset, l.total_len), (544, 548));
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Offset of the payload (bytes) = 128 + 8·N rounded up to 16.
    pub header_len: usize,
    /// Byte range of the per-row `f32` scales (empty for `f32` storage).
    pub scales: Range<usize>,
    /// Byte range of the weights (`f32` or `i16`).
    pub weights: Range<usize>,
    /// Byte range of the tail's poles: M real parts then M imaginary parts (`f32`).
    pub poles: Range<usize>,
    /// Byte range of the tail's coefficients: `P·N·N` rows of 2·M `f32`.
    pub coefficients: Range<usize>,
    /// Offset of the CRC-32 (bytes), a multiple of 4.
    pub crc_offset: usize,
    /// Total file size (bytes) = `crc_offset + 4`.
    pub total_len: usize,
}

const fn round_up(x: usize, m: usize) -> Option<usize> {
    match x.checked_add(m - 1) {
        Some(y) => Some(y / m * m),
        None => None,
    }
}

impl Layout {
    /// Computes the layout of a table with `n` loads, `p` phases, `l`
    /// full-rate lags and `m` tail modes (`m = 0`: the version-1 layout).
    ///
    /// Fails with [`TableError::OutOfRange`]: field `"size"` if a size
    /// overflows `usize`, field `"n_loads/n_phases/n_lags"` if `n`, `p` or
    /// `l` is zero.
    ///
    /// ```
    /// use railgreen_core::TableError;
    /// use railgreen_core::table::{Layout, Storage};
    /// // tests/data/modal_f32.rgt: N = 1, P = 2, H = 2, M = 1 mode, f32
    /// let l = Layout::new(1, 2, 2, 1, Storage::F32)?;
    /// assert_eq!((l.weights, l.poles, l.coefficients), (144..160, 160..168, 168..184));
    /// assert_eq!(l.total_len, 188);
    /// let e = Layout::new(usize::MAX / 2, 2, 2, 0, Storage::F32).err();
    /// assert!(matches!(e, Some(TableError::OutOfRange { field: "size", .. })));
    /// # Ok::<(), TableError>(())
    /// ```
    pub fn new(
        n: usize,
        p: usize,
        l: usize,
        m: usize,
        storage: Storage,
    ) -> Result<Self, TableError> {
        const fn size() -> TableError {
            TableError::OutOfRange {
                field: "size",
                requirement: "table size must fit in usize",
            }
        }
        if n == 0 || p == 0 || l == 0 {
            return Err(TableError::OutOfRange {
                field: "n_loads/n_phases/n_lags",
                requirement: "every dimension must be ≥ 1",
            });
        }
        let header_len = n
            .checked_mul(8)
            .and_then(|b| b.checked_add(FIXED_HEADER_LEN))
            .and_then(|b| round_up(b, 16))
            .ok_or_else(size)?;
        let rows = p
            .checked_mul(n)
            .and_then(|r| r.checked_mul(n))
            .ok_or_else(size)?;
        let n_weights = rows.checked_mul(l).ok_or_else(size)?;
        let (scales, weights) = match storage {
            Storage::F32 => {
                let end = n_weights
                    .checked_mul(4)
                    .and_then(|b| b.checked_add(header_len))
                    .ok_or_else(size)?;
                (header_len..header_len, header_len..end)
            }
            Storage::I16 => {
                let scales_end = rows
                    .checked_mul(4)
                    .and_then(|b| b.checked_add(header_len))
                    .ok_or_else(size)?;
                let values = round_up(scales_end, 16).ok_or_else(size)?;
                let values_end = n_weights
                    .checked_mul(2)
                    .and_then(|b| b.checked_add(values))
                    .ok_or_else(size)?;
                (header_len..scales_end, values..values_end)
            }
        };
        // The tail sections start on 16 bytes when present; without modes the
        // layout is exactly version 1's.
        let tail_start = if m == 0 {
            weights.end
        } else {
            round_up(weights.end, 16).ok_or_else(size)?
        };
        let pole_bytes = m.checked_mul(8).ok_or_else(size)?;
        let poles = tail_start..tail_start.checked_add(pole_bytes).ok_or_else(size)?;
        let coefficient_bytes = rows.checked_mul(pole_bytes).ok_or_else(size)?;
        let coefficients = poles.end..poles.end.checked_add(coefficient_bytes).ok_or_else(size)?;
        let crc_offset = round_up(coefficients.end, 4).ok_or_else(size)?;
        let total_len = crc_offset.checked_add(4).ok_or_else(size)?;
        Ok(Self {
            header_len,
            scales,
            weights,
            poles,
            coefficients,
            crc_offset,
            total_len,
        })
    }
}

/// The weights of a table, viewed in place.
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Table, table::Payload};
/// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
/// // N = 3, P = 3, H = 5: 27 rows of 5 lags
/// let Payload::I16 { scales, values } = table.payload() else {
///     panic!("tests/data/tiny_i16.rgt stores i16 weights")
/// };
/// assert_eq!((scales.len(), values.len()), (27, 135));
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub enum Payload<'a> {
    /// `P·N·N·L` weights (m/N), order `[p][k][i][l]`.
    F32(&'a [f32]),
    /// Quantised weights: weight = `scales[row] · values[row·L + l]` (m/N).
    I16 {
        /// `P·N·N` row scales (m/N per count), order `[p][k][i]`.
        scales: &'a [f32],
        /// `P·N·N·L` counts, order `[p][k][i][l]`.
        values: &'a [i16],
    },
}

/// One row `W_{k,i}(φ_p, l)`, `l = 0..L`, of a table (m/N).
///
/// ```
/// # #[repr(C, align(4))]
/// # struct Aligned<B: ?Sized>(B);
/// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
/// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
/// use railgreen_core::{Table, table::Row};
/// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
/// let row = table.row(2, 0, 1).expect("p = 2, k = 0, i = 1 is in range");
/// let Row::I16 { values, scale } = row else {
///     panic!("tests/data/tiny_i16.rgt stores i16 weights")
/// };
/// assert_eq!(values.len(), table.n_lags());
/// assert_eq!(row.weight(3), Some(scale * f32::from(values[3])));
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub enum Row<'a> {
    /// `f32` weights (m/N).
    F32(&'a [f32]),
    /// Quantised weights: weight = `scale · values[l]` (m/N).
    I16 {
        /// Counts.
        values: &'a [i16],
        /// Scale (m/N per count).
        scale: f32,
    },
}

impl Row<'_> {
    /// Number of lags L.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.row(0, 0, 0).map(|r| r.len()), Some(5));
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn len(&self) -> usize {
        match self {
            Self::F32(w) => w.len(),
            Self::I16 { values, .. } => values.len(),
        }
    }

    /// True if the row has no lags (never for a validated table).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.row(0, 0, 0).map(|r| r.is_empty()), Some(false));
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The weight at lag `l` (m/N), `None` if `l ≥ L`.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/modal_f32.rgt
    /// let row = table.row(1, 0, 0).expect("phase 1 of 2, load 0 on load 0");
    /// assert_eq!((row.weight(0), row.weight(1)), (Some(3e-9), Some(2e-9)));
    /// assert_eq!(row.weight(2), None); // H = 2 (the tail is in `Table::modes`)
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn weight(&self, l: usize) -> Option<f32> {
        match self {
            Self::F32(w) => w.get(l).copied(),
            Self::I16 { values, scale } => values.get(l).map(|&v| scale * f32::from(v)),
        }
    }
}

/// The recursive tail of a table, viewed in place: for lags `l ≥ H`,
/// `W_{k,i}(φ_p, H + j) = Σ_m a_m·Re(z_m^j) + b_m·Im(z_m^j)`, j ≥ 0.
///
/// ```
/// # use railgreen_core::table::Modes;
/// let m = Modes::default(); // what a version-1 table has: no modes
/// assert_eq!(m.len(), 0);
/// assert!(m.coefficient_row(0).is_some_and(|r| r.is_empty()));
/// ```
#[derive(Clone, Copy, Debug, Default)]
pub struct Modes<'a> {
    /// Real parts of the poles z_m, m = 0..M (each |z_m| < 1).
    pub poles_re: &'a [f32],
    /// Imaginary parts of the poles z_m.
    pub poles_im: &'a [f32],
    /// `P·N·N` rows `[a_0..a_M, b_0..b_M]` (m/N), order `[p][k][i]`.
    pub coefficients: &'a [f32],
}

impl<'a> Modes<'a> {
    /// Number of modes M.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/modal_f32.rgt
    /// assert_eq!(table.modes().len(), 1);
    /// assert_eq!(table.modes().len(), table.n_modes());
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn len(&self) -> usize {
        self.poles_re.len()
    }

    /// True if the table has no tail (version 1, or M = 0).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/modal_f32.rgt
    /// assert!(!table.modes().is_empty());
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn is_empty(&self) -> bool {
        self.poles_re.is_empty()
    }

    /// Coefficient row `[a, b]` (2·M values, m/N) of row index `(p·N + k)·N + i`;
    /// `None` past the last row.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/modal_f32.rgt
    /// let modes = table.modes(); // one real pole z = 0.5
    /// assert_eq!((modes.poles_re, modes.poles_im), (&[0.5f32][..], &[0.0f32][..]));
    /// // row (p = 1, k = 0, i = 0) = 1: a_0 = 1e-9, b_0 = 0, so W(φ_1, H + j) = 1e-9·0.5^j
    /// assert_eq!(modes.coefficient_row(1), Some(&[1e-9f32, 0.0][..]));
    /// assert_eq!(modes.coefficient_row(2), None); // P·N·N = 2 rows
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn coefficient_row(&self, row: usize) -> Option<&'a [f32]> {
        let m2 = 2 * self.len();
        let start = row.checked_mul(m2)?;
        self.coefficients.get(start..start.checked_add(m2)?)
    }
}

/// A validated, zero-copy view of a railgreen table.
///
/// ```
/// use railgreen_core::Table;
/// #[repr(C, align(4))]
/// struct Aligned<B: ?Sized>(B);
/// static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
///     env!("CARGO_MANIFEST_DIR"),
///     "/tests/data/tiny_i16.rgt"
/// )));
/// let table = Table::from_bytes(&TABLE.0)?; // `Copy`: a few words, no copy of the bytes
/// assert_eq!((table.n_loads(), table.n_phases(), table.n_lags()), (3, 3, 5));
/// assert!(table.row(0, 2, 1).is_some() && table.row(0, 3, 0).is_none());
/// # Ok::<(), railgreen_core::TableError>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Table<'a> {
    header: Header,
    positions: &'a [u8],
    payload: Payload<'a>,
    modes: Modes<'a>,
}

/// CRC-32 (IEEE 802.3, reflected, as zlib / `crc32fast`) of `bytes`.
///
/// Shared by the reader and the writer of the table format.
///
/// ```
/// use railgreen_core::table::crc32;
/// assert_eq!(crc32(b"123456789"), 0xcbf4_3926); // the CRC-32 check value
/// // a table ends with the CRC-32 of everything before it
/// let bytes = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt"));
/// let (content, stored) = bytes.split_at(bytes.len() - 4);
/// assert_eq!(crc32(content).to_le_bytes(), stored);
/// ```
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// FNV-1a 64-bit hash of `bytes`, the provenance hash of the table header.
///
/// ```
/// use railgreen_core::table::fnv1a64;
/// assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325); // the offset basis
/// assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
/// ```
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn array<const M: usize>(bytes: &[u8], offset: usize) -> Result<[u8; M], TableError> {
    bytes
        .get(offset..offset.saturating_add(M))
        .and_then(|b| b.try_into().ok())
        .ok_or(TableError::Truncated {
            expected: offset.saturating_add(M),
            actual: bytes.len(),
        })
}

fn u32_at(bytes: &[u8], offset: usize) -> Result<u32, TableError> {
    array(bytes, offset).map(u32::from_le_bytes)
}

fn u64_at(bytes: &[u8], offset: usize) -> Result<u64, TableError> {
    array(bytes, offset).map(u64::from_le_bytes)
}

fn f64_at(bytes: &[u8], offset: usize) -> Result<f64, TableError> {
    array(bytes, offset).map(f64::from_le_bytes)
}

fn positive(value: f64, field: &'static str) -> Result<f64, TableError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(TableError::OutOfRange {
            field,
            requirement: "must be finite and > 0",
        })
    }
}

fn all_zero(bytes: &[u8], range: Range<usize>, field: &'static str) -> Result<(), TableError> {
    let zero = bytes.get(range).is_some_and(|b| b.iter().all(|&x| x == 0));
    if zero {
        Ok(())
    } else {
        Err(TableError::OutOfRange {
            field,
            requirement: "padding/reserved bytes must be zero",
        })
    }
}

fn nonzero(value: u32, field: &'static str) -> Result<usize, TableError> {
    if value == 0 {
        Err(TableError::OutOfRange {
            field,
            requirement: "must be ≥ 1",
        })
    } else {
        usize::try_from(value).map_err(|_| TableError::OutOfRange {
            field,
            requirement: "must fit in usize",
        })
    }
}

/// Relative width of the band around the kernel's fast-mode modulus in which
/// a mode may sit in either group (the writer decides in f64, the kernel in
/// f32).
const FAST_BOUNDARY_TOLERANCE: f32 = 1e-5;

/// Whether the poles are in the order the speed kernel's split blend reads
/// them: first the modes decaying faster than
/// [`FAST_MODE_DECAY_PER_S`](crate::kernel::FAST_MODE_DECAY_PER_S)
/// (|z|² ≤ e^(−2·2000·dt)), in any order, then the others in increasing
/// arg z (ties allowed).
fn modes_in_kernel_order(poles_re: &[f32], poles_im: &[f32], dt_s: f64) -> bool {
    let fast2 = crate::kernel::fast_modulus2(dt_s);
    let (fast_hi, fast_lo) = (
        fast2 * (1.0 + FAST_BOUNDARY_TOLERANCE),
        fast2 * (1.0 - FAST_BOUNDARY_TOLERANCE),
    );
    let mut leading_fast = true;
    let mut last_angle = f64::NEG_INFINITY;
    for (&re, &im) in poles_re.iter().zip(poles_im) {
        let r2 = re * re + im * im;
        if leading_fast && r2 <= fast_hi {
            continue;
        }
        leading_fast = false;
        let angle = libm::atan2(f64::from(im), f64::from(re));
        if r2 < fast_lo || angle < last_angle {
            return false;
        }
        last_angle = angle;
    }
    true
}

/// Views and validates the tail sections: finite poles strictly inside the
/// unit circle (a stable recursion) in the kernel's order
/// ([`modes_in_kernel_order`]), finite coefficients.
fn tail_modes<'a>(
    bytes: &'a [u8],
    layout: &Layout,
    m: usize,
    dt_s: f64,
) -> Result<Modes<'a>, TableError> {
    let view = |range: Range<usize>| -> Result<&'a [f32], TableError> {
        if range.is_empty() {
            // no modes: nothing to view (the range may sit on any 2-byte offset)
            return Ok(&[]);
        }
        let b = bytes.get(range).ok_or_else(|| misaligned(bytes))?;
        <[f32]>::ref_from_bytes(b).map_err(|_| misaligned(bytes))
    };
    let poles = view(layout.poles.clone())?;
    let (poles_re, poles_im) = poles.split_at(m.min(poles.len()));
    let stable = poles_re.iter().zip(poles_im).all(|(&re, &im)| {
        let (re, im) = (f64::from(re), f64::from(im));
        re.is_finite() && im.is_finite() && re * re + im * im < 1.0
    });
    if !stable {
        return Err(TableError::OutOfRange {
            field: "poles",
            requirement: "every pole must be finite with |z| < 1",
        });
    }
    if !modes_in_kernel_order(poles_re, poles_im, dt_s) {
        return Err(TableError::OutOfRange {
            field: "poles",
            requirement: "the modes decaying faster than e^(-2000·dt) per step must come first, \
                          then the others in increasing arg z",
        });
    }
    let coefficients = view(layout.coefficients.clone())?;
    if !coefficients.iter().all(|c| c.is_finite()) {
        return Err(TableError::OutOfRange {
            field: "coefficients",
            requirement: "every tail coefficient must be finite",
        });
    }
    Ok(Modes {
        poles_re,
        poles_im,
        coefficients,
    })
}

fn misaligned(bytes: &[u8]) -> TableError {
    TableError::Misaligned {
        address_mod_4: bytes.as_ptr() as usize % 4,
    }
}

impl<'a> Table<'a> {
    /// Validates `bytes` as a version-1 or version-2 table and views it in place.
    ///
    /// Checks, in this order: fixed-header length, magic, version, storage
    /// and quantity codes, N, P, H ≥ 1, `memory_lags`, the sizes (no
    /// `usize` overflow), `header_len`, exact file size, 4-byte alignment,
    /// CRC-32, the floating-point header fields, the phase step, the
    /// producer text, reserved and padding bytes, the load positions, every
    /// payload value (finite weights; finite, non-negative scales) and the
    /// tail (finite poles with |z| < 1, the fast-decaying modes first and
    /// then the others in increasing frequency, finite coefficients). Never panics,
    /// never allocates.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Table, TableError};
    /// let bytes: &[u8] = &TABLE.0; // 548 bytes, 4-byte aligned
    /// let table = Table::from_bytes(bytes)?;
    /// assert_eq!(table.n_loads(), 3);
    /// let e = Table::from_bytes(&bytes[..544]).err(); // the CRC-32 cut off
    /// assert_eq!(e, Some(TableError::Truncated { expected: 548, actual: 544 }));
    /// # Ok::<(), TableError>(())
    /// ```
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self, TableError> {
        if bytes.len() < FIXED_HEADER_LEN {
            return Err(TableError::Truncated {
                expected: FIXED_HEADER_LEN,
                actual: bytes.len(),
            });
        }
        let magic: [u8; 8] = array(bytes, 0)?;
        if magic != MAGIC {
            return Err(TableError::BadMagic { found: magic });
        }
        let version = u16::from_le_bytes(array(bytes, OFF_VERSION)?);
        if version != VERSION && version != VERSION_1 {
            return Err(TableError::UnsupportedVersion(version));
        }
        let [storage_code] = array(bytes, OFF_STORAGE)?;
        let storage = Storage::from_code(storage_code).ok_or(TableError::OutOfRange {
            field: "storage",
            requirement: "must be 1 (f32) or 2 (i16 + scale)",
        })?;
        let [quantity_code] = array(bytes, OFF_QUANTITY)?;
        let quantity = Quantity::from_code(quantity_code).ok_or(TableError::OutOfRange {
            field: "quantity",
            requirement: "must be 1 (rail displacement per unit hat load, m/N)",
        })?;
        let header_len = u32_at(bytes, OFF_HEADER_LEN)?;
        let n_loads = u32_at(bytes, OFF_N_LOADS)?;
        let n_phases = u32_at(bytes, OFF_N_PHASES)?;
        let n_lags = u32_at(bytes, OFF_N_LAGS)?;
        let n = nonzero(n_loads, "n_loads")?;
        let p = nonzero(n_phases, "n_phases")?;
        let l = nonzero(n_lags, "n_lags")?;
        // Version 1 has reserved zero bytes where version 2 keeps n_modes.
        let n_modes = u32_at(bytes, OFF_N_MODES)?;
        let (m, memory_lags, reserved_from) = if version == VERSION_1 {
            (0, n_lags, OFF_RESERVED_V1)
        } else {
            (
                n_modes as usize,
                u32_at(bytes, OFF_MEMORY_LAGS)?,
                OFF_RESERVED,
            )
        };
        if memory_lags < n_lags || (m == 0 && memory_lags != n_lags) {
            return Err(TableError::OutOfRange {
                field: "memory_lags",
                requirement: "must be ≥ n_lags, and equal to it without tail modes",
            });
        }
        let layout = Layout::new(n, p, l, m, storage)?;
        if usize::try_from(header_len).ok() != Some(layout.header_len) {
            return Err(TableError::OutOfRange {
                field: "header_len",
                requirement: "must equal 128 + 8·n_loads rounded up to a multiple of 16",
            });
        }
        if bytes.len() < layout.total_len {
            return Err(TableError::Truncated {
                expected: layout.total_len,
                actual: bytes.len(),
            });
        }
        if bytes.len() > layout.total_len {
            return Err(TableError::WrongSize {
                expected: layout.total_len,
                actual: bytes.len(),
            });
        }
        if bytes.as_ptr() as usize % 4 != 0 {
            return Err(misaligned(bytes));
        }
        let stored = u32_at(bytes, layout.crc_offset)?;
        let computed = bytes.get(..layout.crc_offset).map(crc32).unwrap_or(!stored);
        if stored != computed {
            return Err(TableError::CrcMismatch { stored, computed });
        }

        let dt_s = positive(f64_at(bytes, OFF_DT)?, "dt_s")?;
        let speed_m_per_s = positive(f64_at(bytes, OFF_SPEED)?, "speed_m_per_s")?;
        let sleeper_bay_m = positive(f64_at(bytes, OFF_BAY)?, "sleeper_bay_m")?;
        let estimated_error = f64_at(bytes, OFF_ERROR)?;
        if !(estimated_error.is_finite() && estimated_error >= 0.0) {
            return Err(TableError::OutOfRange {
                field: "estimated_error",
                requirement: "must be finite and ≥ 0",
            });
        }
        let phase_step = u32_at(bytes, OFF_PHASE_STEP)?;
        let exact_step = speed_m_per_s * dt_s / sleeper_bay_m * PHASE_ONE;
        if exact_step >= PHASE_ONE {
            return Err(TableError::OutOfRange {
                field: "speed_m_per_s",
                requirement: "the loads must advance less than one sleeper bay per step (V·dt < d)",
            });
        }
        if phase_step == 0 || (f64::from(phase_step) - exact_step).abs() > 1.0 {
            return Err(TableError::OutOfRange {
                field: "phase_step",
                requirement: "must be ≥ 1 and equal round(V·dt/d·2^32)",
            });
        }
        let producer: [u8; PRODUCER_LEN] = array(bytes, OFF_PRODUCER)?;
        let text_end = producer
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(PRODUCER_LEN);
        let (text, pad) = producer.split_at(text_end);
        if !text.iter().all(|b| (0x20..0x7f).contains(b)) || !pad.iter().all(|&b| b == 0) {
            return Err(TableError::OutOfRange {
                field: "producer",
                requirement: "must be printable ASCII followed by NUL padding",
            });
        }
        all_zero(bytes, reserved_from..FIXED_HEADER_LEN, "reserved")?;
        let positions_end = FIXED_HEADER_LEN + 8 * n;
        all_zero(bytes, positions_end..layout.header_len, "header padding")?;
        let positions =
            bytes
                .get(FIXED_HEADER_LEN..positions_end)
                .ok_or(TableError::Truncated {
                    expected: positions_end,
                    actual: bytes.len(),
                })?;
        if !positions
            .chunks_exact(8)
            .filter_map(|c| c.try_into().ok().map(f64::from_le_bytes))
            .all(f64::is_finite)
        {
            return Err(TableError::OutOfRange {
                field: "load_positions",
                requirement: "every load position must be finite",
            });
        }

        let weight_bytes = bytes
            .get(layout.weights.clone())
            .ok_or_else(|| misaligned(bytes))?;
        let payload = match storage {
            Storage::F32 => {
                let w = <[f32]>::ref_from_bytes(weight_bytes).map_err(|_| misaligned(bytes))?;
                if !w.iter().all(|x| x.is_finite()) {
                    return Err(TableError::OutOfRange {
                        field: "weights",
                        requirement: "every weight must be finite",
                    });
                }
                Payload::F32(w)
            }
            Storage::I16 => {
                let scale_bytes = bytes
                    .get(layout.scales.clone())
                    .ok_or_else(|| misaligned(bytes))?;
                let scales = <[f32]>::ref_from_bytes(scale_bytes).map_err(|_| misaligned(bytes))?;
                if !scales.iter().all(|s| s.is_finite() && *s >= 0.0) {
                    return Err(TableError::OutOfRange {
                        field: "scales",
                        requirement: "every row scale must be finite and ≥ 0",
                    });
                }
                all_zero(
                    bytes,
                    layout.scales.end..layout.weights.start,
                    "scale padding",
                )?;
                let values =
                    <[i16]>::ref_from_bytes(weight_bytes).map_err(|_| misaligned(bytes))?;
                Payload::I16 { scales, values }
            }
        };
        all_zero(
            bytes,
            layout.weights.end..layout.poles.start,
            "payload padding",
        )?;
        let modes = tail_modes(bytes, &layout, m, dt_s)?;
        all_zero(
            bytes,
            layout.coefficients.end..layout.crc_offset,
            "payload padding",
        )?;

        Ok(Self {
            header: Header {
                version,
                storage,
                quantity,
                header_len,
                n_loads,
                n_phases,
                n_lags,
                n_modes: m as u32,
                memory_lags,
                phase_step,
                dt_s,
                speed_m_per_s,
                sleeper_bay_m,
                estimated_error,
                track_hash: u64_at(bytes, OFF_TRACK_HASH)?,
                scenario_hash: u64_at(bytes, OFF_SCENARIO_HASH)?,
                producer,
            },
            positions,
            payload,
            modes,
        })
    }

    /// The validated header.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// let header = table.header();
    /// assert_eq!((header.n_loads, header.n_lags), (3, 5));
    /// assert_eq!(header.track_hash, 0x0123_4567_89ab_cdef);
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// Number of loads N.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.n_loads(), 3);
    /// assert_eq!(table.load_positions_m().len(), table.n_loads());
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn n_loads(&self) -> usize {
        self.header.n_loads as usize
    }

    /// Number of stored phases P.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.n_phases(), 3); // rows at φ_p = p·d/3
    /// assert!(table.row(2, 0, 0).is_some() && table.row(3, 0, 0).is_none());
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn n_phases(&self) -> usize {
        self.header.n_phases as usize
    }

    /// Number of full-rate lags H (the head of the memory).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.n_lags(), 5);
    /// assert_eq!(table.row(0, 0, 0).map(|r| r.len()), Some(table.n_lags()));
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn n_lags(&self) -> usize {
        self.header.n_lags as usize
    }

    /// Number of modes M of the recursive tail (0 for a version-1 table).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/modal_f32.rgt
    /// assert_eq!(table.n_modes(), 1);
    /// assert_eq!(table.n_modes(), table.header().n_modes as usize);
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn n_modes(&self) -> usize {
        self.header.n_modes as usize
    }

    /// Lags the table represents, L ≥ H (the memory: after L steps the
    /// start of a run is forgotten to the table's memory error).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/modal_f32.rgt
    /// // H = 2 stored lags, then a tail that stands for 400 more
    /// assert_eq!((table.n_lags(), table.memory_lags()), (2, 402));
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn memory_lags(&self) -> usize {
        self.header.memory_lags as usize
    }

    /// The recursive tail: poles and coefficients, viewed in place.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/modal_f32.rgt
    /// let modes = table.modes();
    /// assert_eq!(modes.len(), table.n_modes());
    /// assert!(modes.poles_re.iter().zip(modes.poles_im).all(|(re, im)| re * re + im * im < 1.0));
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn modes(&self) -> Modes<'a> {
        self.modes
    }

    /// Phase advance per step (Q0.32 fraction of the sleeper bay).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// // V·dt = 2 mm per step in a 0.6 m bay: round(2^32 / 300)
    /// assert_eq!(table.phase_step(), 14_316_558);
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn phase_step(&self) -> u32 {
        self.header.phase_step
    }

    /// Time step dt (s).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.dt_s(), 1e-4); // 10 kHz
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn dt_s(&self) -> f64 {
        self.header.dt_s
    }

    /// Load speed V (m/s).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.speed_m_per_s(), 20.0); // 72 km/h
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn speed_m_per_s(&self) -> f64 {
        self.header.speed_m_per_s
    }

    /// Sleeper bay d (m).
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.sleeper_bay_m(), 0.6);
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn sleeper_bay_m(&self) -> f64 {
        self.header.sleeper_bay_m
    }

    /// Payload storage.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::{Table, table::Storage};
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.storage(), Storage::I16);
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn storage(&self) -> Storage {
        self.header.storage
    }

    /// The initial load positions a_i (m), i = 0..N; load i is at a_i + V·t.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// let a: Vec<f64> = table.load_positions_m().collect();
    /// assert_eq!(a, [0.0, 1.8, 3.6]);
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn load_positions_m(&self) -> impl ExactSizeIterator<Item = f64> + 'a {
        self.positions
            .chunks_exact(8)
            .map(|c| c.try_into().map(f64::from_le_bytes).unwrap_or(f64::NAN))
    }

    /// The initial position a_i of load `i` (m), `None` if `i ≥ N`.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// assert_eq!(table.load_position_m(1), Some(1.8));
    /// assert_eq!(table.load_position_m(3), None); // N = 3
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn load_position_m(&self, i: usize) -> Option<f64> {
        let start = i.checked_mul(8)?;
        let b: [u8; 8] = self.positions.get(start..start + 8)?.try_into().ok()?;
        Some(f64::from_le_bytes(b))
    }

    /// The whole payload, viewed in place.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/modal_f32.rgt")));
    /// use railgreen_core::{Table, table::Payload};
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/modal_f32.rgt
    /// // P·N·N·H = 2·1·1·2 weights, order [p][k][i][l]
    /// assert!(matches!(table.payload(), Payload::F32(w) if w == [4e-9, 2e-9, 3e-9, 2e-9]));
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn payload(&self) -> Payload<'a> {
        self.payload
    }

    /// Row `W_{k,i}(φ_p, ·)`: receiver load `k`, source load `i`, stored
    /// phase `p` (φ_p = p·d/P). `None` if an index is out of range.
    ///
    /// ```
    /// # #[repr(C, align(4))]
    /// # struct Aligned<B: ?Sized>(B);
    /// # static TABLE: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    /// #     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// use railgreen_core::Table;
    /// let table = Table::from_bytes(&TABLE.0)?; // tests/data/tiny_i16.rgt
    /// // the displacement under load 0 per newton on load 1, at φ_2 = 2d/3
    /// let row = table.row(2, 0, 1).expect("every index is in range");
    /// assert_eq!(row.len(), table.n_lags());
    /// assert!(table.row(0, 0, 3).is_none()); // N = 3
    /// # Ok::<(), railgreen_core::TableError>(())
    /// ```
    pub fn row(&self, p: usize, k: usize, i: usize) -> Option<Row<'a>> {
        let (n, l) = (self.n_loads(), self.n_lags());
        if p >= self.n_phases() || k >= n || i >= n {
            return None;
        }
        let r = (p * n + k) * n + i;
        let lags = r * l..(r + 1) * l;
        match self.payload {
            Payload::F32(w) => w.get(lags).map(Row::F32),
            Payload::I16 { scales, values } => Some(Row::I16 {
                values: values.get(lags)?,
                scale: *scales.get(r)?,
            }),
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
    use crate::test_table::{Aligned, AlignedBuf, Spec, encode};
    use proptest::prelude::*;
    use std::vec::Vec;

    fn small(storage: Storage) -> (Spec, Vec<f64>) {
        let spec = Spec {
            n: 2,
            p: 3,
            l: 5,
            storage,
            ..Spec::default()
        };
        let w = (0..spec.p * spec.n * spec.n * spec.l)
            .map(|j| ((j as f64) * 0.37).sin() * 1e-9)
            .collect();
        (spec, w)
    }

    #[test]
    fn layout_matches_the_documented_sizes() {
        // N = 2: header 128 + 16 = 144 (already a multiple of 16).
        let f = Layout::new(2, 3, 5, 0, Storage::F32).unwrap();
        assert_eq!(f.header_len, 144);
        assert_eq!(f.weights, 144..144 + 3 * 4 * 5 * 4);
        assert_eq!(f.total_len, 144 + 240 + 4);
        // N = 3: 128 + 24 = 152 -> 160. i16: 27 scales = 108 B -> 160+108 = 268 -> 272,
        // 135 i16 = 270 B -> 542 -> 544, + CRC = 548.
        let q = Layout::new(3, 3, 5, 0, Storage::I16).unwrap();
        assert_eq!(q.header_len, 160);
        assert_eq!(q.scales, 160..268);
        assert_eq!(q.weights, 272..542);
        assert_eq!(q.crc_offset, 544);
        assert_eq!(q.total_len, 548);
        assert!(Layout::new(usize::MAX / 2, 2, 2, 0, Storage::F32).is_err());
        assert!(Layout::new(1, 0, 1, 0, Storage::F32).is_err());
    }

    #[test]
    fn reads_back_every_field_f32_and_i16() {
        for storage in [Storage::F32, Storage::I16] {
            let (spec, w) = small(storage);
            let bytes = AlignedBuf::new(&encode(&spec, &w));
            let t = Table::from_bytes(bytes.as_slice()).unwrap();
            let h = t.header();
            assert_eq!(h.storage, storage);
            assert_eq!(h.quantity, Quantity::RailDisplacement);
            assert_eq!((t.n_loads(), t.n_phases(), t.n_lags()), (2, 3, 5));
            assert_eq!(h.header_len, 144);
            assert_eq!(t.dt_s(), spec.dt_s);
            assert_eq!(t.speed_m_per_s(), spec.speed);
            assert_eq!(t.sleeper_bay_m(), spec.bay);
            assert_eq!(t.phase_step(), spec.phase_step());
            assert_eq!(h.track_hash, spec.track_hash);
            assert_eq!(h.scenario_hash, spec.scenario_hash);
            assert_eq!(h.estimated_error, spec.estimated_error);
            assert_eq!(h.producer_str(), "railgreen-core test");
            let a: Vec<f64> = t.load_positions_m().collect();
            assert_eq!(a, spec.positions[..2].to_vec());
            assert_eq!(t.load_position_m(1), Some(spec.positions[1]));
            assert_eq!(t.load_position_m(2), None);
            for p in 0..3 {
                for k in 0..2 {
                    for i in 0..2 {
                        let row = t.row(p, k, i).unwrap();
                        assert_eq!(row.len(), 5);
                        for l in 0..5 {
                            let want = w[((p * 2 + k) * 2 + i) * 5 + l];
                            let got = f64::from(row.weight(l).unwrap());
                            let tol = match storage {
                                Storage::F32 => 1e-7 * want.abs(),
                                // half a quantisation step of a row with max |w| ≤ 1e-9
                                Storage::I16 => 0.5e-9 / 32767.0 * 1.0001,
                            };
                            assert!((got - want).abs() <= tol, "{storage:?} {p} {k} {i} {l}");
                        }
                        assert_eq!(row.weight(5), None);
                    }
                }
            }
            assert!(t.row(3, 0, 0).is_none());
            assert!(t.row(0, 2, 0).is_none());
            assert!(t.row(0, 0, 2).is_none());
        }
    }

    /// A version-2 table (dt = 1e-4 s, N = P = 1, H = 2) with these tail
    /// poles in this order (the test encoder would sort them).
    fn with_poles(poles: &[[f32; 2]]) -> AlignedBuf {
        let spec = Spec {
            l: 2,
            modes: Some((poles.to_vec(), std::vec![1e-10; 2 * poles.len()])),
            ..Spec::default()
        };
        let mut bytes = encode(&spec, &[1e-9, 1e-9]);
        let layout = Layout::new(1, 1, 2, poles.len(), Storage::F32).unwrap();
        let m = poles.len();
        for (j, z) in poles.iter().enumerate() {
            for (part, v) in z.iter().enumerate() {
                let at = layout.poles.start + 4 * (part * m + j);
                bytes[at..at + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
        crate::test_table::reseal(&mut bytes);
        AlignedBuf::new(&bytes)
    }

    #[test]
    fn tail_modes_out_of_the_kernels_order_are_refused() {
        // dt = 1e-4 s: a mode is fast for |z| ≤ e^(−2000·dt) ≈ 0.819
        let slow = |arg: f32| [0.95 * libm::cosf(arg), 0.95 * libm::sinf(arg)];
        let fast = |arg: f32| [0.5 * libm::cosf(arg), 0.5 * libm::sinf(arg)];
        let order = TableError::OutOfRange {
            field: "poles",
            requirement: "the modes decaying faster than e^(-2000·dt) per step must come first, \
                          then the others in increasing arg z",
        };
        for good in [
            &[fast(2.0), fast(0.1), slow(0.2), slow(0.2), slow(1.0)][..],
            &[slow(0.0), slow(3.0)][..],
            &[fast(3.0)][..],
        ] {
            let b = with_poles(good);
            let t = Table::from_bytes(b.as_slice());
            assert!(t.is_ok(), "{good:?}: {t:?}");
        }
        for bad in [
            &[slow(0.2), fast(0.1)][..],
            &[fast(0.1), slow(1.0), slow(0.2)][..],
            &[slow(0.2), slow(1.0), fast(2.0)][..],
        ] {
            let b = with_poles(bad);
            assert_eq!(
                Table::from_bytes(b.as_slice()).err(),
                Some(order),
                "{bad:?}"
            );
        }
        // On the boundary (the writer decides in f64, the kernel in f32) a
        // mode may sit in either group.
        let edge = libm::exp(-2000.0 * 1e-4) as f32;
        let edge = |arg: f32| [edge * libm::cosf(arg), edge * libm::sinf(arg)];
        for poles in [
            [edge(0.3), slow(0.0), slow(0.5)],
            [slow(0.0), edge(0.3), slow(0.5)],
        ] {
            let b = with_poles(&poles[..]);
            assert!(Table::from_bytes(b.as_slice()).is_ok(), "{poles:?}");
        }
    }

    #[test]
    fn golden_file_is_stable() {
        // Regenerate with RAILGREEN_BLESS=1 after a deliberate format change.
        let (mut spec, w) = small(Storage::I16);
        spec.n = 3;
        let w: Vec<f64> = w.iter().cycle().take(3 * 9 * 5).copied().collect();
        let bytes = encode(&spec, &w);
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt");
        if std::env::var_os("RAILGREEN_BLESS").is_some() {
            std::fs::write(path, &bytes).unwrap();
        }
        static GOLDEN: &Aligned<[u8]> = &Aligned(*include_bytes!("../tests/data/tiny_i16.rgt"));
        assert_eq!(GOLDEN.0.len(), 548);
        assert_eq!(&GOLDEN.0[..], &bytes[..]);
        let t = Table::from_bytes(&GOLDEN.0).unwrap();
        assert_eq!(t.n_loads(), 3);
    }

    #[test]
    fn every_error_is_reported() {
        let (spec, w) = small(Storage::F32);
        let good = encode(&spec, &w);
        let check = |bytes: &[u8]| Table::from_bytes(AlignedBuf::new(bytes).as_slice()).err();
        // patch a header field and re-seal the CRC, so that the field check is reached
        let patched = |off: usize, new: &[u8]| {
            let mut b = good.clone();
            b[off..off + new.len()].copy_from_slice(new);
            crate::test_table::reseal(&mut b);
            check(&b)
        };
        assert!(matches!(
            check(&good[..100]),
            Some(TableError::Truncated {
                expected: 128,
                actual: 100
            })
        ));
        assert!(matches!(
            patched(0, b"RAILGRX"),
            Some(TableError::BadMagic { .. })
        ));
        assert_eq!(
            patched(8, &3u16.to_le_bytes()),
            Some(TableError::UnsupportedVersion(3))
        );
        let field = |e: Option<TableError>| match e {
            Some(TableError::OutOfRange { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(field(patched(10, &[3])), "storage");
        assert_eq!(field(patched(11, &[0])), "quantity");
        assert_eq!(field(patched(12, &160u32.to_le_bytes())), "header_len");
        assert_eq!(field(patched(16, &0u32.to_le_bytes())), "n_loads");
        assert_eq!(field(patched(20, &0u32.to_le_bytes())), "n_phases");
        assert_eq!(field(patched(24, &0u32.to_le_bytes())), "n_lags");
        assert_eq!(field(patched(16, &[0xff; 12])), "size");
        assert!(matches!(
            patched(24, &6u32.to_le_bytes()),
            Some(TableError::Truncated { .. })
        ));
        assert!(matches!(
            patched(24, &4u32.to_le_bytes()),
            Some(TableError::WrongSize { .. })
        ));
        assert_eq!(field(patched(28, &0u32.to_le_bytes())), "phase_step");
        assert_eq!(
            field(patched(28, &(spec.phase_step() + 2).to_le_bytes())),
            "phase_step"
        );
        assert_eq!(field(patched(32, &f64::NAN.to_le_bytes())), "dt_s");
        assert_eq!(field(patched(32, &0.0f64.to_le_bytes())), "dt_s");
        assert_eq!(field(patched(32, &1.0f64.to_le_bytes())), "speed_m_per_s");
        assert_eq!(
            field(patched(40, &(-1.0f64).to_le_bytes())),
            "speed_m_per_s"
        );
        assert_eq!(
            field(patched(48, &f64::INFINITY.to_le_bytes())),
            "sleeper_bay_m"
        );
        assert_eq!(
            field(patched(56, &(-0.1f64).to_le_bytes())),
            "estimated_error"
        );
        assert_eq!(field(patched(80, &[0x07])), "producer");
        assert_eq!(field(patched(110, b"x")), "producer");
        assert_eq!(field(patched(120, &[1])), "reserved");
        assert_eq!(
            field(patched(128, &f64::NAN.to_le_bytes())),
            "load_positions"
        );
        assert_eq!(field(patched(144, &f32::INFINITY.to_le_bytes())), "weights");
        let mut extended = good.clone();
        extended.extend_from_slice(&[0; 4]);
        assert!(matches!(
            check(&extended),
            Some(TableError::WrongSize { .. })
        ));
        let mut flipped = good.clone();
        flipped[200] ^= 1;
        assert!(matches!(
            check(&flipped),
            Some(TableError::CrcMismatch { .. })
        ));
        // misaligned: same bytes one byte into an aligned buffer
        let mut buf = AlignedBuf::new(&[&[0u8][..], &good[..]].concat());
        assert!(matches!(
            Table::from_bytes(&buf.as_mut_slice()[1..]),
            Err(TableError::Misaligned { address_mod_4: 1 })
        ));
        assert!(check(&good).is_none());
    }

    #[test]
    fn i16_scale_and_padding_are_validated() {
        let (mut spec, w) = small(Storage::I16);
        spec.n = 3;
        let w: Vec<f64> = w.iter().cycle().take(3 * 9 * 5).copied().collect();
        let good = encode(&spec, &w);
        let check = |off: usize, new: &[u8]| {
            let mut b = good.clone();
            b[off..off + new.len()].copy_from_slice(new);
            crate::test_table::reseal(&mut b);
            match Table::from_bytes(AlignedBuf::new(&b).as_slice()) {
                Err(TableError::OutOfRange { field, .. }) => field,
                other => panic!("{other:?}"),
            }
        };
        assert_eq!(check(152, &[1]), "header padding");
        assert_eq!(check(160, &(-1.0f32).to_le_bytes()), "scales");
        assert_eq!(check(160, &f32::NAN.to_le_bytes()), "scales");
        assert_eq!(check(268, &[1]), "scale padding");
        assert_eq!(check(542, &[1]), "payload padding");
    }

    #[test]
    fn error_messages_name_the_problem() {
        let e = TableError::OutOfRange {
            field: "n_lags",
            requirement: "must be ≥ 1",
        };
        assert_eq!(
            std::format!("{e}"),
            "table field `n_lags` out of range: must be ≥ 1"
        );
        let e = TableError::CrcMismatch {
            stored: 1,
            computed: 2,
        };
        assert!(std::format!("{e}").contains("0x00000001"));
    }

    #[test]
    fn hashes_match_reference_values() {
        // CRC-32/ISO-HDLC check value and FNV-1a 64 test vectors.
        assert_eq!(crc32(b"123456789"), 0xcbf4_3926);
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    fn valid_tables() -> impl Strategy<Value = Vec<u8>> {
        (1usize..4, 1usize..4, 1usize..9, any::<bool>(), any::<u64>()).prop_map(
            |(n, p, l, q, seed)| {
                let spec = Spec {
                    n,
                    p,
                    l,
                    storage: if q { Storage::I16 } else { Storage::F32 },
                    ..Spec::default()
                };
                let w: Vec<f64> = (0..p * n * n * l)
                    .map(|j| ((j as u64 ^ seed) as f64 * 1e-3).cos() * 1e-9)
                    .collect();
                encode(&spec, &w)
            },
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn any_single_byte_change_is_detected(bytes in valid_tables(), at in any::<prop::sample::Index>(), x in 1u8..=255) {
            let mut b = bytes.clone();
            let at = at.index(b.len());
            b[at] ^= x;
            prop_assert!(Table::from_bytes(AlignedBuf::new(&bytes).as_slice()).is_ok());
            prop_assert!(Table::from_bytes(AlignedBuf::new(&b).as_slice()).is_err());
        }

        #[test]
        fn truncation_and_extension_are_errors(bytes in valid_tables(), cut in any::<prop::sample::Index>(), extra in prop::collection::vec(any::<u8>(), 1..64)) {
            let cut = cut.index(bytes.len());
            prop_assert!(Table::from_bytes(AlignedBuf::new(&bytes[..cut]).as_slice()).is_err());
            let mut longer = bytes.clone();
            longer.extend_from_slice(&extra);
            prop_assert!(Table::from_bytes(AlignedBuf::new(&longer).as_slice()).is_err());
        }

        #[test]
        fn arbitrary_mutations_never_panic(bytes in valid_tables(), edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..16), reseal in any::<bool>()) {
            let mut b = bytes;
            for (at, v) in edits {
                let at = at.index(b.len());
                b[at] = v;
            }
            if reseal {
                crate::test_table::reseal(&mut b);
            }
            if let Ok(t) = Table::from_bytes(AlignedBuf::new(&b).as_slice()) {
                // whatever parsed must be internally consistent
                let (n, p, l) = (t.n_loads(), t.n_phases(), t.n_lags());
                prop_assert_eq!(t.load_positions_m().len(), n);
                prop_assert!(t.row(p - 1, n - 1, n - 1).is_some_and(|r| r.len() == l));
            }
        }

        #[test]
        fn random_bytes_never_panic(b in prop::collection::vec(any::<u8>(), 0..600)) {
            let _ = Table::from_bytes(AlignedBuf::new(&b).as_slice());
            let mut with_magic = b.clone();
            if with_magic.len() >= 10 {
                with_magic[..8].copy_from_slice(&MAGIC);
                with_magic[8..10].copy_from_slice(&1u16.to_le_bytes());
            }
            let _ = Table::from_bytes(AlignedBuf::new(&with_magic).as_slice());
        }
    }
}
