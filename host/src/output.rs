//! Output files: CSV, JSON, tables and plots appear whole or not at all.
//!
//! A regular file (or a new one) is written to a temporary file beside it and
//! renamed onto it, so a failure leaves the old contents. The rename only ever
//! replaces a regular file: a character device or a FIFO (`/dev/null`,
//! `/dev/stdout`, a named pipe) is written into directly, a symbolic link is
//! followed to the file it names, and anything else (a directory, a block
//! device, a socket) is refused. New files get the usual mode, `0666` less the
//! umask.

use crate::CliError;
use railgreen_precompute::io::{self, Target, WriteError, same_file};
use std::io::Write;
use std::path::{Path, PathBuf};

impl From<WriteError> for CliError {
    fn from(e: WriteError) -> Self {
        CliError::input(e.to_string())
    }
}

/// What an output path is now ([`io::target`]).
fn target(path: &Path) -> Result<Target, CliError> {
    Ok(io::target(path)?)
}

/// Check output paths before any work: each must be writable as an output
/// (not a directory, not a block device), none may be one of the command's
/// `inputs` (`(flag, path)`), and no two outputs may be the same file.
pub fn check_outputs(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<(), CliError> {
    for (i, &(flag, out)) in outputs.iter().enumerate() {
        target(out)?;
        if let Some((in_flag, _)) = inputs.iter().find(|(_, p)| same_file(out, p)) {
            return Err(CliError::input(format!(
                "{flag} {}: is the same file as the input {in_flag}; refusing to overwrite an input",
                out.display()
            )));
        }
        if let Some((other, _)) = outputs[..i]
            .iter()
            .find(|(_, p)| same_file(out, p) || out == *p)
        {
            return Err(CliError::input(format!(
                "{flag} {}: is the same file as {other}",
                out.display()
            )));
        }
    }
    Ok(())
}

/// A temporary file for the contents of `path`: beside it when the output
/// replaces a regular file (same file system, so the final rename is atomic),
/// else in the system's temporary folder. Created with mode `0666` less the umask.
pub fn temp_beside(path: &Path, suffix: &str) -> Result<tempfile::NamedTempFile, CliError> {
    let dir = match target(path)? {
        Target::Replace(resolved) => match resolved.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        },
        Target::Stream => std::env::temp_dir(),
    };
    // Output folders are created on demand; a file in the way is an error.
    std::fs::create_dir_all(&dir).map_err(|e| CliError::io(&dir, e))?;
    let mut b = tempfile::Builder::new();
    b.prefix(".railgreen-").suffix(suffix);
    #[cfg(unix)]
    {
        // The usual mode of a new file: open(2) takes 0666 off the umask
        // (tempfile's default is 0600 whatever the umask).
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(&dir).map_err(|e| CliError::io(path, e))
}

/// Move a finished temporary file onto `path` (or copy it into `path` when
/// that is a character device or a FIFO).
pub fn persist(tmp: tempfile::NamedTempFile, path: &Path) -> Result<(), CliError> {
    match target(path)? {
        Target::Replace(resolved) => {
            tmp.persist(&resolved)
                .map_err(|e| CliError::io(path, e.error))?;
        }
        Target::Stream => {
            let mut src = tmp.reopen().map_err(|e| CliError::io(tmp.path(), e))?;
            let mut dst = std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(|e| CliError::io(path, e))?;
            std::io::copy(&mut src, &mut dst)
                .and_then(|_| dst.flush())
                .map_err(|e| CliError::io(path, e))?;
        }
    }
    Ok(())
}

/// Write `bytes` to `path` atomically (temporary file in the same directory,
/// then rename), or straight into a character device or FIFO:
/// [`io::write_output`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    Ok(io::write_output(path, bytes, &[])?)
}

/// The outputs of one command in a folder, all or none: written into a
/// temporary folder inside the destination and moved in together by
/// [`Staged::commit`]; on failure (or drop) nothing reaches the destination.
pub struct Staged {
    dest: PathBuf,
    names: Vec<String>,
    tmp: tempfile::TempDir,
}

impl Staged {
    /// Stage the files `names` for the folder `dest` (created if needed):
    /// each destination is checked now, before any work.
    pub fn new(dest: &Path, names: &[String]) -> Result<Self, CliError> {
        std::fs::create_dir_all(dest).map_err(|e| CliError::io(dest, e))?;
        for name in names {
            target(&dest.join(name))?;
        }
        let tmp = tempfile::Builder::new()
            .prefix(".railgreen-")
            .tempdir_in(dest)
            .map_err(|e| CliError::io(dest, e))?;
        Ok(Staged {
            dest: dest.to_path_buf(),
            names: names.to_vec(),
            tmp,
        })
    }

    /// Where to write the output `name` (one of the staged names) for now.
    pub fn path(&self, name: &str) -> PathBuf {
        debug_assert!(self.names.iter().any(|n| n == name), "{name} not staged");
        self.tmp.path().join(name)
    }

    /// Move every staged file to the destination. Every destination is
    /// checked again first; if a move still fails, the files already moved
    /// are removed again.
    pub fn commit(self) -> Result<(), CliError> {
        let mut moves = Vec::new();
        for name in &self.names {
            let (from, to) = (self.tmp.path().join(name), self.dest.join(name));
            if !from.exists() {
                return Err(CliError::internal(format!(
                    "{}: was not written",
                    to.display()
                )));
            }
            moves.push((from, target(&to)?, to));
        }
        let mut done: Vec<&Path> = Vec::new();
        for (from, kind, to) in &moves {
            let moved = match kind {
                Target::Replace(resolved) => {
                    std::fs::rename(from, resolved).map_err(|e| CliError::io(to, e))
                }
                Target::Stream => std::fs::read(from)
                    .and_then(|bytes| std::fs::write(to, bytes))
                    .map_err(|e| CliError::io(to, e)),
            };
            if let Err(e) = moved {
                for p in done {
                    let _ = std::fs::remove_file(p);
                }
                return Err(e);
            }
            if let Target::Replace(resolved) = kind {
                done.push(resolved);
            }
        }
        Ok(())
    }
}

/// A CSV document built in memory and written atomically.
pub struct Csv {
    writer: csv::Writer<Vec<u8>>,
}

impl Csv {
    /// A CSV with this header row.
    pub fn new(header: &[&str]) -> Result<Self, CliError> {
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer.write_record(header).map_err(CliError::internal)?;
        Ok(Csv { writer })
    }

    /// Append one row.
    pub fn row<I, S>(&mut self, fields: I) -> Result<(), CliError>
    where
        I: IntoIterator<Item = S>,
        S: AsRef<[u8]>,
    {
        self.writer.write_record(fields).map_err(CliError::internal)
    }

    /// Write the whole document to `path` atomically.
    pub fn save(self, path: &Path) -> Result<(), CliError> {
        let bytes = self
            .writer
            .into_inner()
            .map_err(|e| CliError::internal(e.to_string()))?;
        write_atomic(path, &bytes)
    }
}

/// Write `value` as pretty JSON to `path` atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), CliError> {
    let mut text = serde_json::to_string_pretty(value).map_err(CliError::internal)?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn staged_outputs_arrive_all_or_none() {
        let root = tempfile::tempdir().unwrap();
        let dest = root.path().join("out");
        let names = ["a.csv".to_string(), "b.json".to_string()];
        let st = Staged::new(&dest, &names).unwrap();
        write_atomic(&st.path("a.csv"), b"a").unwrap();
        write_atomic(&st.path("b.json"), b"b").unwrap();
        assert!(!dest.join("a.csv").exists());
        // The last destination becomes impossible after the work: nothing arrives.
        std::fs::create_dir(dest.join("b.json")).unwrap();
        let e = st.commit().unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        let left: Vec<_> = std::fs::read_dir(&dest)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, vec![std::ffi::OsString::from("b.json")]);
        // Without the obstacle both arrive and the temporary folder is gone.
        std::fs::remove_dir(dest.join("b.json")).unwrap();
        let st = Staged::new(&dest, &names).unwrap();
        write_atomic(&st.path("a.csv"), b"a").unwrap();
        write_atomic(&st.path("b.json"), b"b").unwrap();
        st.commit().unwrap();
        let mut left: Vec<_> = std::fs::read_dir(&dest)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        left.sort();
        assert_eq!(
            left,
            vec![std::ffi::OsString::from("a.csv"), "b.json".into()]
        );
        assert_eq!(std::fs::read(dest.join("b.json")).unwrap(), b"b");
    }
}
