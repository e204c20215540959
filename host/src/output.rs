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
    let prefix = own_prefix();
    b.prefix(&prefix).suffix(suffix);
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

/// `.railgreen-<pid>-`: the name prefix of this process's temporary files
/// and work folders, so that a later run can tell its own leftovers.
fn own_prefix() -> String {
    format!("{}{}-", io::TEMP_PREFIX, std::process::id())
}

/// What a SIGINT or SIGTERM must undo: work folders (removed whole) and
/// output folders this run created (removed up to the first one that
/// existed, if still empty).
enum Pending {
    Work(PathBuf),
    Created { dest: PathBuf, top: PathBuf },
}

static PENDING: std::sync::Mutex<Vec<(u64, Pending)>> = std::sync::Mutex::new(Vec::new());
static NEXT_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
static STARTED: std::sync::OnceLock<std::time::SystemTime> = std::sync::OnceLock::new();

fn pending() -> std::sync::MutexGuard<'static, Vec<(u64, Pending)>> {
    PENDING.lock().unwrap_or_else(|p| p.into_inner())
}

fn register(p: Pending) -> u64 {
    let id = NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    pending().push((id, p));
    id
}

fn unregister(id: u64) {
    pending().retain(|(i, _)| *i != id);
}

/// Remove `dest` and its parents up to `top`, each only if empty.
fn remove_created(dest: &Path, top: &Path) {
    let mut dir = Some(dest);
    while let Some(d) = dir {
        if std::fs::remove_dir(d).is_err() || d == top {
            break;
        }
        dir = d.parent();
    }
}

fn undo(p: &Pending) {
    match p {
        Pending::Work(dir) => {
            // A file the command creates meanwhile makes the first try fail.
            for _ in 0..5 {
                if std::fs::remove_dir_all(dir).is_ok() || !dir.exists() {
                    break;
                }
            }
        }
        Pending::Created { dest, top } => remove_created(dest, top),
    }
}

/// On SIGINT or SIGTERM: remove every pending work folder and every output
/// folder this run created and left empty, then exit with 128 + the signal
/// (130, 143). Also notes the start of the run, for [`remove_stale`].
pub fn install_signal_cleanup() {
    let _ = STARTED.set(std::time::SystemTime::now());
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return; // the default action: killed, leftovers removed by a later run
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            let list = pending();
            for (_, p) in list.iter().rev() {
                undo(p);
            }
            std::process::exit(128 + signal);
        }
    });
}

/// Whether process `pid` is running (false only when certain: `/proc` lists
/// processes and has no entry for it).
fn alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

/// Remove from `dir` the temporary files and work folders of earlier
/// railgreen runs: named `.railgreen-<pid>-…` for a process that is no
/// longer running, and older than this run.
pub fn remove_stale(dir: &Path) {
    remove_stale_before(dir, *STARTED.get_or_init(std::time::SystemTime::now));
}

/// [`remove_stale`] for a run that started at `started`.
fn remove_stale_before(dir: &Path, started: std::time::SystemTime) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(io::TEMP_PREFIX)) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        let old = entry
            .metadata()
            .and_then(|m| m.modified())
            .is_ok_and(|t| t < started);
        if pid == std::process::id() || !old || alive(pid) {
            continue;
        }
        let path = entry.path();
        let _ = match entry.file_type() {
            Ok(t) if t.is_dir() => std::fs::remove_dir_all(&path),
            _ => std::fs::remove_file(&path),
        };
    }
}

/// The outputs of one command in a folder, all or none: written into a
/// temporary folder inside the destination and moved in together by
/// [`Staged::commit`]; on failure (or drop, or SIGINT/SIGTERM) nothing
/// reaches the destination, and a destination folder it created is
/// removed again.
pub struct Staged {
    dest: PathBuf,
    names: Vec<String>,
    tmp: Option<tempfile::TempDir>,
    /// The pending entries of the work folder and of the created folders.
    ids: Vec<u64>,
    /// The topmost folder of `dest` that this made, until committed.
    created: Option<PathBuf>,
}

impl Staged {
    /// Stage the files `names` for the folder `dest` (created if needed):
    /// each destination is checked now, before any work. Leftovers of
    /// earlier runs in `dest` ([`remove_stale`]) are removed.
    pub fn new(dest: &Path, names: &[String]) -> Result<Self, CliError> {
        let top = dest
            .ancestors()
            .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
            .last()
            .map(Path::to_path_buf);
        std::fs::create_dir_all(dest).map_err(|e| CliError::io(dest, e))?;
        let mut ids = Vec::new();
        if let Some(top) = &top {
            ids.push(register(Pending::Created {
                dest: dest.to_path_buf(),
                top: top.clone(),
            }));
        }
        let mut staged = Staged {
            dest: dest.to_path_buf(),
            names: names.to_vec(),
            tmp: None,
            ids,
            created: top,
        };
        for name in names {
            target(&dest.join(name))?;
        }
        remove_stale(dest);
        let tmp = tempfile::Builder::new()
            .prefix(&own_prefix())
            .tempdir_in(dest)
            .map_err(|e| CliError::io(dest, e))?;
        staged
            .ids
            .push(register(Pending::Work(tmp.path().to_path_buf())));
        staged.tmp = Some(tmp);
        Ok(staged)
    }

    fn tmp_path(&self) -> &Path {
        self.tmp.as_ref().map_or(&self.dest, |t| t.path())
    }

    /// Where to write the output `name` (one of the staged names) for now.
    pub fn path(&self, name: &str) -> PathBuf {
        debug_assert!(self.names.iter().any(|n| n == name), "{name} not staged");
        self.tmp_path().join(name)
    }

    /// Move every staged file to the destination. Every destination is
    /// checked again first; if a move still fails, the files already moved
    /// are removed again.
    pub fn commit(mut self) -> Result<(), CliError> {
        let mut moves = Vec::new();
        for name in &self.names {
            let (from, to) = (self.tmp_path().join(name), self.dest.join(name));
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
        // The destination now holds the outputs: it stays.
        self.created = None;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        // the work folder first (TempDir removes it), then the folders made
        drop(self.tmp.take());
        if let Some(top) = &self.created {
            remove_created(&self.dest, top);
        }
        for &id in &self.ids {
            unregister(id);
        }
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
    fn an_uncommitted_stage_removes_the_folders_it_made() {
        let root = tempfile::tempdir().unwrap();
        let dest = root.path().join("a/b/out");
        let st = Staged::new(&dest, &["x.csv".to_string()]).unwrap();
        write_atomic(&st.path("x.csv"), b"x").unwrap();
        drop(st);
        assert!(!root.path().join("a").exists());
        // a folder that was there stays
        std::fs::create_dir(root.path().join("keep")).unwrap();
        drop(Staged::new(&root.path().join("keep/out"), &["x.csv".to_string()]).unwrap());
        assert!(root.path().join("keep").exists());
        assert!(!root.path().join("keep/out").exists());
    }

    #[test]
    fn stale_leftovers_of_finished_runs_are_removed() {
        let root = tempfile::tempdir().unwrap();
        // above any pid_max: never a running process
        let dead = root.path().join(".railgreen-4199999-abc");
        std::fs::create_dir(&dead).unwrap();
        std::fs::write(dead.join("part.csv"), b"x").unwrap();
        let dead_file = root.path().join(".railgreen-4199999-1-2-t.rgt.tmp");
        std::fs::write(&dead_file, b"x").unwrap();
        // a live process's (this one's parent) and foreign names stay
        let live = root.path().join(format!(
            ".railgreen-{}-abc",
            std::os::unix::process::parent_id()
        ));
        std::fs::create_dir(&live).unwrap();
        let other = root.path().join(".railgreen-notapid");
        std::fs::create_dir(&other).unwrap();
        // older than this run: the leftovers above were made before it
        std::thread::sleep(std::time::Duration::from_millis(20));
        remove_stale_before(root.path(), std::time::SystemTime::now());
        assert!(!dead.exists() && !dead_file.exists());
        assert!(live.exists() && other.exists());
    }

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
