//! Typed errors of the table reader, the kernel, the wheel–rail coupling and the estimator.
//!
//! Every error is a small `Copy` value with a [`Display`](core::fmt::Display)
//! message that names what is wrong; none of them allocates.
//!
//! ```
//! use railgreen_core::{Table, TableError};
//! let e = Table::from_bytes(&[0u8; 100]).err();
//! assert_eq!(e, Some(TableError::Truncated { expected: 128, actual: 100 }));
//! let message = e.map(|e| e.to_string());
//! let expected = "table truncated: 100 bytes supplied, the header requires 128";
//! assert_eq!(message.as_deref(), Some(expected));
//! ```

use core::fmt;

/// Why a byte slice is not a usable railgreen table.
///
/// ```
/// use railgreen_core::{Table, TableError};
/// #[repr(C, align(4))]
/// struct Aligned<B>(B);
/// let mut bytes = Aligned([0u8; 128]); // as long as a fixed header, but all zero
/// let e = Table::from_bytes(&bytes.0).err();
/// assert_eq!(e, Some(TableError::BadMagic { found: [0; 8] }));
/// assert!(e.is_some_and(|e| e.to_string().starts_with("not a railgreen table")));
/// bytes.0[..10].copy_from_slice(b"RAILGRN\0\x03\0"); // the magic, then version 3
/// let e = Table::from_bytes(&bytes.0).err();
/// assert_eq!(e, Some(TableError::UnsupportedVersion(3)));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum TableError {
    /// The first eight bytes are not `b"RAILGRN\0"`: not a railgreen table.
    BadMagic {
        /// The eight bytes found at offset 0.
        found: [u8; 8],
    },
    /// The format version is not one this reader understands (1 and 2).
    UnsupportedVersion(u16),
    /// The input is shorter than the header says it must be (bytes).
    Truncated {
        /// Number of bytes the header (or the fixed header) requires.
        expected: usize,
        /// Number of bytes supplied.
        actual: usize,
    },
    /// The input is longer than the header says it must be (trailing bytes).
    WrongSize {
        /// Number of bytes the header requires.
        expected: usize,
        /// Number of bytes supplied.
        actual: usize,
    },
    /// The CRC-32 stored in the last four bytes does not match the content.
    ///
    /// ```
    /// use railgreen_core::{Table, TableError};
    /// #[repr(C, align(4))]
    /// struct Aligned<B>(B);
    /// let mut bytes = Aligned(*include_bytes!(concat!(
    ///     env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt")));
    /// assert!(Table::from_bytes(&bytes.0).is_ok());
    /// bytes.0[300] ^= 1; // one flipped bit in the payload
    /// assert!(matches!(Table::from_bytes(&bytes.0), Err(TableError::CrcMismatch { .. })));
    /// ```
    CrcMismatch {
        /// CRC-32 read from the file.
        stored: u32,
        /// CRC-32 computed over all preceding bytes.
        computed: u32,
    },
    /// The input does not start on a 4-byte boundary, so the payload cannot
    /// be viewed in place as `f32`/`i16` (the reader never copies).
    ///
    /// ```
    /// use railgreen_core::{Table, TableError};
    /// #[repr(C, align(4))]
    /// struct Aligned<B>(B);
    /// let table = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny_i16.rgt"));
    /// let mut buf = Aligned([0u8; 549]);
    /// buf.0[1..].copy_from_slice(table); // the same bytes, one byte off a 4-byte boundary
    /// let e = Table::from_bytes(&buf.0[1..]).err();
    /// assert_eq!(e, Some(TableError::Misaligned { address_mod_4: 1 }));
    /// ```
    Misaligned {
        /// Start address modulo 4 (1, 2 or 3).
        address_mod_4: usize,
    },
    /// A header field (or a payload value) has a value outside its valid range.
    ///
    /// ```
    /// use railgreen_core::table::{Layout, Storage};
    /// let e = Layout::new(2, 0, 8, 0, Storage::F32).err().map(|e| e.to_string());
    /// let expected = "table field `n_loads/n_phases/n_lags` out of range: \
    ///                 every dimension must be ≥ 1";
    /// assert_eq!(e.as_deref(), Some(expected));
    /// ```
    OutOfRange {
        /// Name of the field as in `docs/TABLE_FORMAT.md`.
        field: &'static str,
        /// What the field must satisfy.
        requirement: &'static str,
    },
    /// [`Table::reopen`](crate::Table::reopen) was given bytes other than
    /// the ones its [`Checked`](crate::table::Checked) records (another
    /// address, length or stored CRC-32).
    NotTheCheckedBytes,
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadMagic { found } => write!(
                f,
                "not a railgreen table: magic is {found:02x?}, expected b\"RAILGRN\\0\""
            ),
            Self::UnsupportedVersion(v) => {
                write!(
                    f,
                    "unsupported table format version {v} (this reader reads versions 1 and 2; rebuild the table with this railgreen-precompute)"
                )
            }
            Self::Truncated { expected, actual } => write!(
                f,
                "table truncated: {actual} bytes supplied, the header requires {expected}"
            ),
            Self::WrongSize { expected, actual } => write!(
                f,
                "table has trailing bytes: {actual} bytes supplied, the header requires exactly {expected}"
            ),
            Self::CrcMismatch { stored, computed } => write!(
                f,
                "table corrupt: stored CRC-32 {stored:#010x} but content gives {computed:#010x}"
            ),
            Self::Misaligned { address_mod_4 } => write!(
                f,
                "table bytes start at an address ≡ {address_mod_4} (mod 4); they must be 4-byte \
                 aligned to be read in place (wrap include_bytes! in a #[repr(align(4))] struct)"
            ),
            Self::OutOfRange { field, requirement } => {
                write!(f, "table field `{field}` out of range: {requirement}")
            }
            Self::NotTheCheckedBytes => write!(
                f,
                "not the bytes that were checked: reopen takes the same, unchanged bytes that from_bytes accepted"
            ),
        }
    }
}

impl core::error::Error for TableError {}

/// Why bytes are not a valid table set ([`crate::TableSet::from_bytes`]).
///
/// ```
/// use railgreen_core::{TableSet, TableSetError};
/// #[repr(C, align(4))]
/// struct Aligned<B>(B);
/// let e = TableSet::from_bytes(&Aligned([0u8; 64]).0).err();
/// assert!(matches!(e, Some(TableSetError::BadMagic { .. })));
/// assert!(e.is_some_and(|e| e.to_string().starts_with("not a railgreen table set")));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum TableSetError {
    /// The first eight bytes are not `b"RAILGRS\0"`.
    BadMagic {
        /// The eight bytes found at offset 0.
        found: [u8; 8],
    },
    /// The set format version is not 1.
    UnsupportedVersion(u16),
    /// The input is shorter than the header says it must be (bytes).
    Truncated {
        /// Number of bytes required.
        expected: usize,
        /// Number of bytes supplied.
        actual: usize,
    },
    /// The input is longer than its last table (trailing bytes).
    WrongSize {
        /// Number of bytes the header requires.
        expected: usize,
        /// Number of bytes supplied.
        actual: usize,
    },
    /// The CRC-32 of the set header does not match it.
    HeaderCrcMismatch {
        /// CRC-32 read from the header.
        stored: u32,
        /// CRC-32 computed over the header.
        computed: u32,
    },
    /// A set header field has a value outside its valid range.
    OutOfRange {
        /// Name of the field as in `docs/TABLE_FORMAT.md`.
        field: &'static str,
        /// What the field must satisfy.
        requirement: &'static str,
    },
    /// Table `index` (0-based, in speed order) is not a valid table.
    Table {
        /// Speed index of the table.
        index: usize,
        /// What is wrong with it.
        error: TableError,
    },
    /// Table `index` describes another scenario than table 0 (or another
    /// speed than its entry): the field that differs.
    Mismatch {
        /// Speed index of the table.
        index: usize,
        /// The header field that differs.
        field: &'static str,
    },
}

impl fmt::Display for TableSetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadMagic { found } => write!(
                f,
                "not a railgreen table set: magic is {found:02x?}, expected b\"RAILGRS\\0\""
            ),
            Self::UnsupportedVersion(v) => write!(
                f,
                "unsupported table-set format version {v} (this reader reads version 1)"
            ),
            Self::Truncated { expected, actual } => write!(
                f,
                "table set truncated: {actual} bytes supplied, its header requires {expected}"
            ),
            Self::WrongSize { expected, actual } => write!(
                f,
                "table set has trailing bytes: {actual} bytes supplied, its header requires exactly {expected}"
            ),
            Self::HeaderCrcMismatch { stored, computed } => write!(
                f,
                "table set header corrupt: stored CRC-32 {stored:#010x} but content gives {computed:#010x}"
            ),
            Self::OutOfRange { field, requirement } => {
                write!(f, "table set field `{field}` out of range: {requirement}")
            }
            Self::Table { index, error } => write!(f, "table {index} of the set: {error}"),
            Self::Mismatch { index, field } => write!(
                f,
                "table {index} of the set differs from table 0 in `{field}`: a set holds one \
                 scenario (loads, head lags, time step, bay, track) at several speeds"
            ),
        }
    }
}

impl core::error::Error for TableSetError {}

/// Why a kernel step was refused. The kernel state is unchanged after an error.
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// use railgreen_core::{Kernel, KernelError, State, Table};
/// let table = Table::from_bytes(table_bytes)?; // N = 3, H = 5
/// let kernel = Kernel::new(&table);
/// let e = State::<3, 8, 0>::new(&kernel).err(); // a ring of 8 < 2·H samples
/// assert!(matches!(e, Some(KernelError::ShapeMismatch { table_lags: 5, ring_len: 8, .. })));
/// let mut state = State::<3, 10, 0>::new(&kernel)?;
/// let e = state.step(&kernel, [0.0, f32::NAN, 0.0]).err();
/// assert_eq!(e, Some(KernelError::NonFiniteLoad { load: 1 }));
/// assert_eq!(
///     e.map(|e| e.to_string()).as_deref(),
///     Some("load 1 is not finite; kernel state left unchanged")
/// );
/// assert_eq!(state.cursor().steps(), 0);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum KernelError {
    /// The load of this index (0-based) is NaN or infinite.
    NonFiniteLoad {
        /// Index of the offending load.
        load: usize,
    },
    /// The load of this index exceeds the full scale of an i16 table's
    /// load quanta ([`LOAD_FULL_SCALE_N`](crate::kernel::LOAD_FULL_SCALE_N)).
    LoadBeyondFullScale {
        /// Index of the offending load.
        load: usize,
        /// The full scale (N).
        full_scale_n: i32,
    },
    /// The state's storage does not fit the table (or the loads/outputs
    /// slices have the wrong length): it needs N loads, a ring of ≥ 2·H
    /// samples per load and room for ≥ M modes per load.
    ShapeMismatch {
        /// Number of loads N of the table.
        table_loads: usize,
        /// Full-rate lags H of the table.
        table_lags: usize,
        /// Tail modes M of the table.
        table_modes: usize,
        /// Loads of the state (or length of the loads/outputs slice).
        state_loads: usize,
        /// Ring samples per load of the state (const generic `R`).
        ring_len: usize,
        /// Modes per load of the state (const generic `M`).
        mode_capacity: usize,
    },
    /// The travelled distance of a step is negative or not finite.
    BadTravelledDistance,
    /// The speed of a step (travelled distance / dt) lies outside the
    /// speeds of the schedule's tables (and is not a standstill).
    SpeedOutOfRange {
        /// The step's speed, mm/s (rounded, saturated).
        speed_mm_per_s: i64,
        /// Lowest speed of the schedule, mm/s.
        min_mm_per_s: i64,
        /// Highest speed of the schedule, mm/s.
        max_mm_per_s: i64,
    },
    /// The kernels of a speed schedule differ in loads, head lags, time step
    /// or bay or stored phases, or their speeds are not strictly increasing, or there are none.
    ScheduleMismatch {
        /// Index of the first kernel that does not fit (0 when there are none).
        index: usize,
    },
    /// A [`SpeedBlend::Interpolated`](crate::SpeedBlend::Interpolated) step
    /// needs a head cache of P·N·N·H values in its state
    /// ([`SpeedStateView::with_head_cache`](crate::SpeedStateView::with_head_cache)),
    /// and the state has none or one of another length.
    HeadCacheMismatch {
        /// Values the schedule's head cache needs: P·N·N·H.
        needed: usize,
        /// Values the state's head cache holds (0: none).
        len: usize,
    },
}

impl fmt::Display for KernelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFiniteLoad { load } => {
                write!(f, "load {load} is not finite; kernel state left unchanged")
            }
            Self::LoadBeyondFullScale { load, full_scale_n } => write!(
                f,
                "load {load} exceeds the i16 table's full scale of {full_scale_n} N \
                 (an f32 table takes any finite load); kernel state left unchanged"
            ),
            Self::ShapeMismatch {
                table_loads,
                table_lags,
                table_modes,
                state_loads,
                ring_len,
                mode_capacity,
            } => write!(
                f,
                "table shape N = {table_loads}, H = {table_lags}, M = {table_modes} does not fit \
                 a kernel state with N = {state_loads}, R = {ring_len}, M = {mode_capacity} \
                 (needs equal N, 2·H ≤ R and M ≤ its mode capacity)"
            ),
            Self::BadTravelledDistance => write!(
                f,
                "travelled distance is negative or not finite; kernel state left unchanged"
            ),
            Self::SpeedOutOfRange {
                speed_mm_per_s,
                min_mm_per_s,
                max_mm_per_s,
            } => write!(
                f,
                "speed {:.3} m/s is outside the tables' speeds {:.3} ..= {:.3} m/s; kernel state left unchanged",
                *speed_mm_per_s as f64 / 1e3,
                *min_mm_per_s as f64 / 1e3,
                *max_mm_per_s as f64 / 1e3
            ),
            Self::ScheduleMismatch { index } => write!(
                f,
                "kernel {index} of the speed schedule does not fit: the kernels need equal loads, \
                 head lags, stored phases, time step and bay, and strictly increasing speeds"
            ),
            Self::HeadCacheMismatch { needed, len } => write!(
                f,
                "the linear-head blend needs a head cache of {needed} values (P·N·N·H) in the \
                 state, which has {len}; kernel state left unchanged"
            ),
        }
    }
}

impl core::error::Error for KernelError {}

/// Why the wheel–rail coupling could not be built or stepped. The coupling
/// state is unchanged after an error.
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// use railgreen_core::{ContactError, Coupling, Kernel, State, Table, Wheel};
/// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?); // N = 3
/// let mut storage = State::<3, 10, 0>::new(&kernel)?;
/// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
/// let massless = Wheel { unsprung_mass_kg: 0.0, ..wheel };
/// let e = Coupling::new(kernel, storage.view(), [wheel, massless, wheel], [0.0; 3], ()).err();
/// assert_eq!(
///     e.map(|e| e.to_string()).as_deref(),
///     Some("wheel 1: `unsprung_mass_kg` out of range: must be finite and > 0")
/// );
/// let e = Coupling::new(kernel, storage.view(), [wheel; 3], [0.0, 0.0, f32::NAN], ()).err();
/// assert_eq!(e, Some(ContactError::NonFiniteRoughness { wheel: 2 }));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ContactError {
    /// A wheel parameter is non-finite or non-positive.
    OutOfRange {
        /// Index of the wheel (0-based).
        wheel: usize,
        /// Name of the parameter.
        field: &'static str,
        /// What the parameter must satisfy.
        requirement: &'static str,
    },
    /// The roughness under this wheel (0-based) is NaN or infinite.
    NonFiniteRoughness {
        /// Index of the offending wheel.
        wheel: usize,
    },
    /// The contact force (or the wheel's motion) under this wheel came out
    /// NaN or infinite: the wheels, roughness and table together overflow f32.
    NonFiniteForce {
        /// Index of the offending wheel.
        wheel: usize,
    },
    /// The kernel refused the state (shape) or the contact forces.
    Kernel(KernelError),
}

impl fmt::Display for ContactError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::OutOfRange {
                wheel,
                field,
                requirement,
            } => write!(f, "wheel {wheel}: `{field}` out of range: {requirement}"),
            Self::NonFiniteRoughness { wheel } => write!(
                f,
                "roughness under wheel {wheel} is not finite; coupling state left unchanged"
            ),
            Self::NonFiniteForce { wheel } => write!(
                f,
                "the contact force or motion of wheel {wheel} overflowed to a non-finite value \
                 (roughness or loads far outside f32's range); coupling state left unchanged"
            ),
            Self::Kernel(e) => write!(f, "kernel: {e}"),
        }
    }
}

impl core::error::Error for ContactError {}

impl From<KernelError> for ContactError {
    fn from(e: KernelError) -> Self {
        Self::Kernel(e)
    }
}

/// Why the estimator could not be built or stepped. Its state is unchanged after an error.
///
/// ```
/// # let table_bytes = railgreen_core::doc_bytes!("tiny_i16.rgt");
/// use railgreen_core::{EstimateError, Estimator, EstimatorConfig, Kernel, State, Table, Wheel};
/// let kernel = Kernel::new(&Table::from_bytes(table_bytes)?); // N = 3, dt = 0.1 ms
/// let mut storage = State::<3, 10, 0>::new(&kernel)?;
/// let wheel = Wheel { unsprung_mass_kg: 600.0, static_load_n: 75e3, hertz_n_per_m1_5: 9.4e10 };
/// // a 2 kHz high-pass is above a fifth of the 5 kHz Nyquist frequency
/// let config = EstimatorConfig { highpass_hz: 2e3 };
/// let e = Estimator::new(kernel, storage.view(), [wheel; 3], config, ()).err();
/// assert!(matches!(e, Some(EstimateError::Config { field: "highpass_hz", .. })));
/// let config = EstimatorConfig { highpass_hz: 20.0 };
/// let mut est = Estimator::new(kernel, storage.view(), [wheel; 3], config, ())?;
/// let e = est.step([0.0, f32::INFINITY, 0.0], None, ()).err();
/// assert_eq!(e, Some(EstimateError::NonFiniteInput { wheel: 1 }));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum EstimateError {
    /// A setting or wheel parameter is out of range.
    Config {
        /// The setting.
        field: &'static str,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A measured acceleration or suspension force of this wheel is NaN or infinite.
    NonFiniteInput {
        /// Index of the wheel (0-based).
        wheel: usize,
    },
    /// The kernel refused the state (shape).
    Kernel(KernelError),
}

impl fmt::Display for EstimateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config { field, requirement } => {
                write!(f, "estimator `{field}` out of range: {requirement}")
            }
            Self::NonFiniteInput { wheel } => write!(
                f,
                "measurement of wheel {wheel} is not finite; estimator state left unchanged"
            ),
            Self::Kernel(e) => write!(f, "kernel: {e}"),
        }
    }
}

impl core::error::Error for EstimateError {}

impl From<KernelError> for EstimateError {
    fn from(e: KernelError) -> Self {
        Self::Kernel(e)
    }
}
