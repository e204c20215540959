//! Reading table files into 4-byte-aligned memory so the core reader can view them in place.

use crate::CliError;
use railgreen_core::Table;
use railgreen_precompute::run::simulate::AlignedBytes;
use std::path::Path;

/// A table file's bytes in a `u32`-aligned buffer.
pub struct TableFile {
    bytes: AlignedBytes,
}

impl TableFile {
    /// Read `path` whole.
    pub fn read(path: &Path) -> Result<Self, CliError> {
        let bytes = std::fs::read(path).map_err(|e| CliError::io(path, e))?;
        Ok(TableFile {
            bytes: AlignedBytes::new(&bytes),
        })
    }

    /// The file's bytes (4-byte aligned).
    pub fn bytes(&self) -> &[u8] {
        self.bytes.bytes()
    }

    /// Whether the file is a table set (by its magic).
    pub fn is_set(&self) -> bool {
        self.bytes()
            .starts_with(&railgreen_core::table_set::SET_MAGIC)
    }

    /// The validated table, or an error that says what is wrong with the file.
    pub fn table(&self, path: &Path) -> Result<Table<'_>, CliError> {
        Table::from_bytes(self.bytes()).map_err(|e| {
            CliError::input(format!(
                "{}: not a valid railgreen table: {e}",
                path.display()
            ))
        })
    }
}
