//! Output files that appear whole or not at all: one function for the command line and the Python package.
//!
//! [`write_atomic`] writes a temporary file in the target's folder, flushes
//! and syncs it, and renames it onto the target, so a failure leaves the old
//! contents (or nothing). The rename only ever replaces a regular file: a
//! directory, a device, a FIFO, a socket, and any of the caller's input
//! files are refused. [`write_output`] is the same, except that it writes
//! straight into a character device or a FIFO (`/dev/null`, a named pipe),
//! which are streams rather than files. A symbolic link is followed to the
//! file it names. New files get the usual mode, `0666` less the umask.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why an output was not written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The file system refused (a missing folder, no permission, a full disk).
    #[error("{}: {source}", path.display())]
    Io {
        /// The output path.
        path: PathBuf,
        /// What the file system said.
        source: std::io::Error,
    },
    /// The output is a directory.
    #[error("{}: is a directory, not an output file", path.display())]
    Directory {
        /// The output path.
        path: PathBuf,
    },
    /// The output is a device, a FIFO or a socket where a file is needed.
    #[error("{}: is not a regular file; refusing to replace it", path.display())]
    NotRegular {
        /// The output path.
        path: PathBuf,
    },
    /// The output is one of the command's input files.
    #[error("{}: is the same file as the input {input}; refusing to overwrite an input", path.display())]
    SameAsInput {
        /// The output path.
        path: PathBuf,
        /// The input's name (a flag, or the path itself).
        input: String,
    },
}

/// What an output path is now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// A regular file or nothing yet: written beside it and renamed onto
    /// it (the path with symbolic links resolved).
    Replace(PathBuf),
    /// A character device or a FIFO: written into.
    Stream,
}

#[cfg(unix)]
fn is_stream(ft: &std::fs::FileType) -> bool {
    use std::os::unix::fs::FileTypeExt;
    ft.is_char_device() || ft.is_fifo()
}

#[cfg(not(unix))]
fn is_stream(_: &std::fs::FileType) -> bool {
    false
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> WriteError + '_ {
    move |source| WriteError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// What `path` is as an output: [`Target::Replace`] for a regular file or
/// nothing, [`Target::Stream`] for a character device or FIFO; a directory
/// or anything else is an error.
pub fn target(path: &Path) -> Result<Target, WriteError> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // Nothing there, or a dangling symbolic link: create the file it names.
            let resolved = match std::fs::read_link(path) {
                Ok(link) => match path.parent() {
                    Some(dir) => dir.join(link),
                    None => link,
                },
                Err(_) => path.to_path_buf(),
            };
            return Ok(Target::Replace(resolved));
        }
        Err(e) => return Err(io(path)(e)),
    };
    let ft = meta.file_type();
    if ft.is_file() {
        Ok(Target::Replace(
            std::fs::canonicalize(path).map_err(io(path))?,
        ))
    } else if is_stream(&ft) {
        Ok(Target::Stream)
    } else if ft.is_dir() {
        Err(WriteError::Directory {
            path: path.to_path_buf(),
        })
    } else {
        Err(WriteError::NotRegular {
            path: path.to_path_buf(),
        })
    }
}

/// Whether `a` and `b` are the same existing regular file (device and
/// inode on Unix, canonical path elsewhere).
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.is_file() && x.dev() == y.dev() && x.ino() == y.ino();
        }
        false
    }
    #[cfg(not(unix))]
    {
        match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        }
    }
}

/// Refuses `path` if it is one of `inputs` (`(name, path)`).
pub fn check_not_input(path: &Path, inputs: &[(&str, &Path)]) -> Result<(), WriteError> {
    match inputs.iter().find(|(_, p)| same_file(path, p)) {
        Some((name, _)) => Err(WriteError::SameAsInput {
            path: path.to_path_buf(),
            input: (*name).to_string(),
        }),
        None => Ok(()),
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the target's
/// folder (created if needed), written, flushed and synced, then renamed
/// onto `path`. Refuses a directory, a device, a FIFO, a socket, and any
/// of `inputs` (`(name, path)`, e.g. `("--table", path)`); on failure the
/// target keeps its old contents and no temporary file is left.
pub fn write_atomic(path: &Path, bytes: &[u8], inputs: &[(&str, &Path)]) -> Result<(), WriteError> {
    check_not_input(path, inputs)?;
    match target(path)? {
        Target::Replace(resolved) => replace(path, &resolved, bytes),
        Target::Stream => Err(WriteError::NotRegular {
            path: path.to_path_buf(),
        }),
    }
}

/// [`write_atomic`], except that a character device or a FIFO is written
/// into directly (it is a stream, not a file to replace).
pub fn write_output(path: &Path, bytes: &[u8], inputs: &[(&str, &Path)]) -> Result<(), WriteError> {
    check_not_input(path, inputs)?;
    match target(path)? {
        Target::Replace(resolved) => replace(path, &resolved, bytes),
        Target::Stream => {
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(io(path))?;
            f.write_all(bytes)
                .and_then(|()| f.flush())
                .map_err(io(path))
        }
    }
}

/// The prefix of every temporary file and folder railgreen makes beside
/// its outputs (`.railgreen-…`).
pub const TEMP_PREFIX: &str = ".railgreen-";

/// A new, unused temporary path in `dir` for an output named `name`.
fn temp_path(dir: &Path, name: &str, attempt: u64) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    dir.join(format!(
        "{TEMP_PREFIX}{}-{n}-{nanos:x}{attempt}-{name}.tmp",
        std::process::id()
    ))
}

/// Writes `bytes` beside `resolved` and renames the temporary file onto it.
fn replace(path: &Path, resolved: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let dir = match resolved.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    // Output folders are created on demand; a file in the way is an error.
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let name = resolved
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut attempt = 0;
    let (tmp, mut file) = loop {
        let tmp = temp_path(&dir, &name, attempt);
        // `create_new`: never an existing file; mode 0666 less the umask.
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(f) => break (tmp, f),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempt < 100 => {
                attempt += 1;
            }
            Err(e) => return Err(io(path)(e)),
        }
    };
    let written = file
        .write_all(bytes)
        .and_then(|()| file.flush())
        .and_then(|()| file.sync_all())
        .and_then(|()| {
            drop(file);
            std::fs::rename(&tmp, resolved)
        });
    written.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(path)(e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("railgreen-io-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn replaces_a_file_whole_and_leaves_no_temporary() {
        let d = tmpdir("replace");
        let f = d.join("a.rgt");
        write_atomic(&f, b"one", &[]).unwrap();
        write_atomic(&f, b"two", &[]).unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"two");
        assert_eq!(names(&d), ["a.rgt"]);
        // into a folder made on demand
        let g = d.join("sub/b.csv");
        write_atomic(&g, b"x", &[]).unwrap();
        assert_eq!(std::fs::read(&g).unwrap(), b"x");
    }

    #[test]
    fn refuses_folders_streams_and_inputs() {
        let d = tmpdir("refuse");
        let e = write_atomic(&d, b"x", &[]).unwrap_err();
        assert!(matches!(e, WriteError::Directory { .. }), "{e}");
        #[cfg(unix)]
        {
            let e = write_atomic(Path::new("/dev/null"), b"x", &[]).unwrap_err();
            assert!(matches!(e, WriteError::NotRegular { .. }), "{e}");
            // a stream is written into by write_output, never replaced
            use std::os::unix::fs::FileTypeExt;
            write_output(Path::new("/dev/null"), b"x", &[]).unwrap();
            let ft = std::fs::metadata("/dev/null").unwrap().file_type();
            assert!(ft.is_char_device());
        }
        let input = d.join("in.rgt");
        std::fs::write(&input, b"table").unwrap();
        for write in [write_atomic, write_output] {
            let e = write(&input, b"x", &[("--table", &input)]).unwrap_err();
            assert!(e.to_string().contains("the input --table"), "{e}");
        }
        assert_eq!(std::fs::read(&input).unwrap(), b"table");
        assert_eq!(names(&d), ["in.rgt"]);
    }
}
