//! Opening a table (`.rgt`) or table set (`.rgs`) file: one path for the command line and the Python package.
//!
//! [`open`] refuses a file larger than its byte limit before reading it,
//! then reads the header alone and checks its magic, version and declared
//! size against the file's length, and only then reads the rest, once,
//! into 4-byte-aligned memory (the core reader views tables in place). The
//! bytes are validated by core's [`Table::from_bytes`] or
//! [`TableSet::from_bytes`] (checksum, version, shape, the tail's mode
//! order) before [`TableBytes`] is handed out.

use railgreen_core::table_set::SET_MAGIC;
use railgreen_core::{Table, TableError, TableSet, TableSetError};
use std::io::Read;
use std::path::{Path, PathBuf};

/// The path errors name for bytes given in memory ([`TableBytes::from_bytes`]).
pub const IN_MEMORY: &str = "<bytes>";

/// Whether a file holds one table or a table set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableKind {
    /// One table (`RAILGRN\0`).
    Table,
    /// A table set (`RAILGRS\0`).
    Set,
}

/// Why a table file was not opened.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the file system said.
        source: std::io::Error,
    },
    /// The file is larger than the byte limit (refused unread).
    #[error(
        "{}: {len} bytes, more than the limit of {max} bytes (--max-memory); not read",
        path.display()
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its length, bytes.
        len: u64,
        /// The limit, bytes.
        max: u64,
    },
    /// Not a valid table.
    #[error("{}: not a valid railgreen table: {error}", path.display())]
    Table {
        /// The file.
        path: PathBuf,
        /// What the reader found.
        error: TableError,
    },
    /// Not a valid table set.
    #[error("{}: not a valid railgreen table set: {error}", path.display())]
    Set {
        /// The file.
        path: PathBuf,
        /// What the reader found.
        error: TableSetError,
    },
}

/// A validated table or table set file's bytes, 4-byte aligned, owned.
///
/// The core views ([`TableBytes::table`], [`TableBytes::set`]) borrow
/// these bytes; they never change after validation.
#[derive(Debug, Clone)]
pub struct TableBytes {
    words: Vec<u32>,
    len: usize,
    kind: TableKind,
}

impl TableBytes {
    /// Validates `bytes` (a table or a table set, by its magic), copying
    /// them once into aligned memory.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, FileError> {
        Self::from_bytes_named(bytes, Path::new(IN_MEMORY))
    }

    fn from_bytes_named(bytes: &[u8], path: &Path) -> Result<Self, FileError> {
        let mut words = vec![0u32; bytes.len().div_ceil(4)];
        let all: &mut [u8] = zerocopy::IntoBytes::as_mut_bytes(words.as_mut_slice());
        all[..bytes.len()].copy_from_slice(bytes);
        TableBytes::validated(words, bytes.len(), path)
    }

    /// Takes `words` (holding `len` bytes) and validates them.
    fn validated(words: Vec<u32>, len: usize, path: &Path) -> Result<Self, FileError> {
        let mut t = TableBytes {
            words,
            len,
            kind: TableKind::Table,
        };
        if t.bytes().starts_with(&SET_MAGIC) {
            t.kind = TableKind::Set;
            TableSet::from_bytes(t.bytes()).map_err(|error| FileError::Set {
                path: path.to_path_buf(),
                error,
            })?;
        } else {
            Table::from_bytes(t.bytes()).map_err(|error| FileError::Table {
                path: path.to_path_buf(),
                error,
            })?;
        }
        Ok(t)
    }

    /// The bytes, 4-byte aligned.
    pub fn bytes(&self) -> &[u8] {
        let all: &[u8] = zerocopy::IntoBytes::as_bytes(self.words.as_slice());
        &all[..self.len]
    }

    /// A table or a table set.
    pub fn kind(&self) -> TableKind {
        self.kind
    }

    /// True for a table set.
    pub fn is_set(&self) -> bool {
        self.kind == TableKind::Set
    }

    /// The table (an error for a table set: it is not one table). Views
    /// the bytes again (a full check, no copy).
    pub fn table(&self) -> Result<Table<'_>, TableError> {
        Table::from_bytes(self.bytes())
    }

    /// The table set (an error for a single table).
    pub fn set(&self) -> Result<TableSet<'_>, TableSetError> {
        TableSet::from_bytes(self.bytes())
    }
}

/// Fixed table header: magic, version, codes, sizes (see `docs/TABLE_FORMAT.md`).
const TABLE_HEADER_LEN: usize = 128;
/// Fixed set header, then 16 bytes per speed.
const SET_HEADER_LEN: usize = railgreen_core::table_set::SET_FIXED_HEADER_LEN;
const SET_ENTRY_LEN: usize = railgreen_core::table_set::SET_ENTRY_LEN;

/// Opens the table or table set at `path`: refused unread if it is longer
/// than `max_bytes`; its header checked (magic, version, fields, declared
/// size against the file's length) before the rest is read; read once into
/// aligned memory and validated by core's reader.
pub fn open(path: &Path, max_bytes: u64) -> Result<TableBytes, FileError> {
    let io = |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if meta.is_dir() {
        return Err(io(std::io::Error::other(
            "is a directory, not a table file",
        )));
    }
    let len = meta.len();
    if len > max_bytes {
        return Err(FileError::TooLarge {
            path: path.to_path_buf(),
            len,
            max: max_bytes,
        });
    }
    let len = usize::try_from(len).map_err(|_| {
        io(std::io::Error::other(
            "larger than this machine's address space",
        ))
    })?;
    // The header alone first: a foreign or inconsistent file is refused
    // after reading at most its header.
    let mut head = vec![0u8; len.min(TABLE_HEADER_LEN)];
    file.read_exact(&mut head).map_err(io)?;
    let declared = declared_len(&mut head, &mut file, path, len)?;
    if declared != len {
        return Err(size_error(&head, path, declared, len));
    }
    // The rest, read once into its final, aligned place.
    let mut words = vec![0u32; len.div_ceil(4)];
    let all: &mut [u8] = zerocopy::IntoBytes::as_mut_bytes(words.as_mut_slice());
    let (start, rest) = all[..len].split_at_mut(head.len());
    start.copy_from_slice(&head);
    file.read_exact(rest).map_err(io)?;
    // Nothing may have been appended since the length was taken.
    let mut probe = [0u8; 1];
    if file.read(&mut probe).map_err(io)? != 0 {
        return Err(io(std::io::Error::other("the file grew while it was read")));
    }
    TableBytes::validated(words, len, path)
}

/// The reader's error for a file of `len` bytes whose header declares `declared`.
fn size_error(head: &[u8], path: &Path, declared: usize, len: usize) -> FileError {
    let path = path.to_path_buf();
    let (expected, actual) = (declared, len);
    if head.starts_with(&SET_MAGIC) {
        let error = if declared > len {
            TableSetError::Truncated { expected, actual }
        } else {
            TableSetError::WrongSize { expected, actual }
        };
        FileError::Set { path, error }
    } else {
        let error = if declared > len {
            TableError::Truncated { expected, actual }
        } else {
            TableError::WrongSize { expected, actual }
        };
        FileError::Table { path, error }
    }
}

/// The total length the header in `head` declares, or the reader's error
/// for a header that is not one (bad magic, unsupported version, bad
/// fields). A set's speed entries are read from `file` into `head` (at
/// most 16 KiB).
fn declared_len(
    head: &mut Vec<u8>,
    file: &mut std::fs::File,
    path: &Path,
    len: usize,
) -> Result<usize, FileError> {
    let set = |error| FileError::Set {
        path: path.to_path_buf(),
        error,
    };
    let table = |error| FileError::Table {
        path: path.to_path_buf(),
        error,
    };
    if !head.starts_with(&SET_MAGIC) {
        // The table reader on the fixed header checks everything that comes
        // before the file's length, then says `Truncated` with the declared
        // size; on a file shorter than the header its error is final.
        return match Table::from_bytes(&aligned(head)) {
            Err(TableError::Truncated { expected, .. }) if head.len() == TABLE_HEADER_LEN => {
                Ok(expected)
            }
            Err(e) => Err(table(e)),
            Ok(_) => Ok(head.len()),
        };
    }
    // The set reader on the fixed set header: magic, version, n_speeds,
    // header_len, then `Truncated` with the header's length.
    let fixed = &head[..head.len().min(SET_HEADER_LEN)];
    let header_len = match TableSet::from_bytes(&aligned(fixed)) {
        Err(TableSetError::Truncated { expected, .. }) if fixed.len() == SET_HEADER_LEN => expected,
        Err(e) => return Err(set(e)),
        Ok(_) => return Ok(fixed.len()),
    };
    if header_len > len {
        return Err(set(TableSetError::Truncated {
            expected: header_len,
            actual: len,
        }));
    }
    if header_len > head.len() {
        let have = head.len();
        head.resize(header_len, 0);
        file.read_exact(&mut head[have..])
            .map_err(|source| FileError::Io {
                path: path.to_path_buf(),
                source,
            })?;
    }
    // The whole set header: its CRC and first entry; the first table is
    // not read yet (`Truncated`).
    match TableSet::from_bytes(&aligned(&head[..header_len])) {
        Err(TableSetError::Truncated { .. }) => {}
        Err(e) => return Err(set(e)),
        Ok(_) => return Ok(header_len),
    }
    // The last entry's table ends the file.
    let u32_at = |at: usize| -> usize {
        head.get(at..at + 4)
            .and_then(|s| s.try_into().ok())
            .map_or(0, u32::from_le_bytes) as usize
    };
    let last = header_len - SET_ENTRY_LEN;
    Ok(u32_at(last + 8).saturating_add(u32_at(last + 12)))
}

/// An aligned copy of a (small) header.
fn aligned(bytes: &[u8]) -> AlignedHeader {
    let mut words = vec![0u32; bytes.len().div_ceil(4)];
    let all: &mut [u8] = zerocopy::IntoBytes::as_mut_bytes(words.as_mut_slice());
    all[..bytes.len()].copy_from_slice(bytes);
    AlignedHeader {
        words,
        len: bytes.len(),
    }
}

struct AlignedHeader {
    words: Vec<u32>,
    len: usize,
}

impl std::ops::Deref for AlignedHeader {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        let all: &[u8] = zerocopy::IntoBytes::as_bytes(self.words.as_slice());
        &all[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../core/tests/data")
            .join(name)
    }

    fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("railgreen-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn opens_tables_and_sets_aligned_and_checked() {
        let t = open(&data("tiny_i16.rgt"), 1 << 20).unwrap();
        assert_eq!(t.kind(), TableKind::Table);
        assert_eq!(t.bytes().as_ptr() as usize % 4, 0);
        assert_eq!(t.bytes(), std::fs::read(data("tiny_i16.rgt")).unwrap());
        assert_eq!(t.table().unwrap().n_loads(), 3);
        let s = open(&data("speeds_f32.rgs"), 1 << 20).unwrap();
        assert!(s.is_set());
        assert_eq!(s.set().unwrap().n_speeds(), 2);
        // the same checks on bytes from elsewhere
        let again = TableBytes::from_bytes(s.bytes()).unwrap();
        assert!(again.is_set());
    }

    #[test]
    fn a_file_over_the_limit_is_refused_unread() {
        let e = open(&data("tiny_i16.rgt"), 100).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::TooLarge {
                    len: 548,
                    max: 100,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn a_huge_foreign_file_is_refused_from_its_header() {
        // 3.6 GB, sparse: refused by its magic without reading (or
        // allocating) the rest.
        let p = scratch("huge.bin", b"not a table at all");
        let f = std::fs::OpenOptions::new().write(true).open(&p).unwrap();
        f.set_len(3_600_000_000).unwrap();
        let t0 = std::time::Instant::now();
        let e = open(&p, u64::MAX).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::Table {
                    error: TableError::BadMagic { .. },
                    ..
                }
            ),
            "{e}"
        );
        assert!(t0.elapsed().as_secs_f64() < 2.0, "{:?}", t0.elapsed());
        // A table header declaring less than the file holds: refused by size.
        let mut b = std::fs::read(data("tiny_i16.rgt")).unwrap();
        b.truncate(128);
        let p = scratch("huge.rgt", &b);
        let f = std::fs::OpenOptions::new().write(true).open(&p).unwrap();
        f.set_len(3_600_000_000).unwrap();
        let e = open(&p, u64::MAX).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::Table {
                    error: TableError::WrongSize {
                        expected: 548,
                        actual: 3_600_000_000
                    },
                    ..
                }
            ),
            "{e}"
        );
        std::fs::remove_file(&p).unwrap();
        std::fs::remove_file(p.with_file_name("huge.bin")).unwrap();
    }

    #[test]
    fn short_long_and_corrupt_files_get_the_readers_errors() {
        let table = std::fs::read(data("tiny_i16.rgt")).unwrap();
        let e = open(&scratch("short.rgt", &table[..300]), 1 << 20).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::Table {
                    error: TableError::Truncated {
                        expected: 548,
                        actual: 300
                    },
                    ..
                }
            ),
            "{e}"
        );
        let e = open(&scratch("tiny.rgt", &table[..20]), 1 << 20).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::Table {
                    error: TableError::Truncated { actual: 20, .. },
                    ..
                }
            ),
            "{e}"
        );
        let mut corrupt = table.clone();
        corrupt[400] ^= 1;
        let e = open(&scratch("crc.rgt", &corrupt), 1 << 20).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::Table {
                    error: TableError::CrcMismatch { .. },
                    ..
                }
            ),
            "{e}"
        );
        let set = std::fs::read(data("speeds_f32.rgs")).unwrap();
        let e = open(&scratch("short.rgs", &set[..set.len() - 8]), 1 << 20).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::Set {
                    error: TableSetError::Truncated { .. },
                    ..
                }
            ),
            "{e}"
        );
        let mut long = set.clone();
        long.extend_from_slice(&[0; 16]);
        let e = open(&scratch("long.rgs", &long), 1 << 20).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::Set {
                    error: TableSetError::WrongSize { .. },
                    ..
                }
            ),
            "{e}"
        );
        let e = open(&scratch("magic.rgs", &set[..20]), 1 << 20).unwrap_err();
        assert!(matches!(e, FileError::Set { .. }), "{e}");
        let dir = std::env::temp_dir();
        assert!(matches!(open(&dir, 1 << 20), Err(FileError::Io { .. })));
    }
}
