//! Reading input files under a size limit: every file a command reads as
//! text (track, wheels and scenario TOML, the CSV inputs) is checked
//! against the run's memory limit before it is read, and a CSV's header is
//! checked by name.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use super::short;

/// The most bytes an input file may have (`f64` bits); unlimited until set.
static MAX_BYTES: AtomicU64 = AtomicU64::new(0x7FF0_0000_0000_0000); // +inf

/// Sets the most bytes an input file may have (the host's `--max-memory`).
pub fn set_max_bytes(bytes: f64) {
    MAX_BYTES.store(bytes.to_bits(), Ordering::Relaxed);
}

/// The most bytes an input file may have.
pub fn max_bytes() -> f64 {
    f64::from_bits(MAX_BYTES.load(Ordering::Relaxed))
}

/// Fails unless `path` exists, is a file, and has at most [`max_bytes`]
/// bytes; the message names the file.
pub fn check_size(path: &Path) -> Result<u64, String> {
    check_size_within(path, max_bytes())
}

/// [`check_size`] against `max` bytes.
fn check_size_within(path: &Path, max: f64) -> Result<u64, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if meta.is_dir() {
        return Err(format!("{}: a folder, not a file", path.display()));
    }
    let len = meta.len();
    if len as f64 > max {
        return Err(format!(
            "{}: {} bytes, more than --max-memory ({} bytes): give a smaller file or a larger \
             --max-memory",
            path.display(),
            short(len as f64),
            short(max)
        ));
    }
    Ok(len)
}

/// The text of `path`, after [`check_size`]; errors name the file.
pub fn read_text(path: &Path) -> Result<String, String> {
    check_size(path)?;
    std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))
}

/// Checks a CSV header row: every name is one of `allowed` (trimmed), the
/// first is `first`, no name twice. A header that is a number (a data row
/// where the header belongs) is named as such.
pub fn check_header(
    header: &[&str],
    first: &str,
    allowed: &dyn Fn(&str) -> bool,
    want: &str,
) -> Result<(), String> {
    if header
        .first()
        .is_some_and(|h| h.trim().parse::<f64>().is_ok())
    {
        return Err(format!(
            "the first row `{}` is numbers, not a header: the header must be `{want}`",
            header.join(",")
        ));
    }
    if header.first().map(|h| h.trim()) != Some(first) {
        return Err(format!(
            "the header must be `{want}`: the first column must be `{first}`, got `{}`",
            header.join(",")
        ));
    }
    for (i, h) in header.iter().enumerate() {
        let h = h.trim();
        if !allowed(h) {
            return Err(format!(
                "header column {} `{h}` is not a known column (`{want}`)",
                i + 1
            ));
        }
        if header[..i].iter().any(|g| g.trim() == h) {
            return Err(format!("header column {} `{h}` is given twice", i + 1));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_are_checked_by_name() {
        let any = |h: &str| ["time_s", "load_n"].contains(&h);
        assert!(check_header(&["time_s", "load_n"], "time_s", &any, "time_s,load_n").is_ok());
        let e = check_header(&["0", "5"], "time_s", &any, "time_s,load_n").unwrap_err();
        assert!(e.contains("not a header"), "{e}");
        let e = check_header(&["foo", "bar"], "time_s", &any, "time_s,load_n").unwrap_err();
        assert!(e.contains("`time_s`"), "{e}");
        let e = check_header(&["time_s", "bar"], "time_s", &any, "time_s,load_n").unwrap_err();
        assert!(e.contains("`bar`"), "{e}");
        let e = check_header(&["time_s", "load_n", "load_n"], "time_s", &any, "x").unwrap_err();
        assert!(e.contains("twice"), "{e}");
    }

    #[test]
    fn a_file_above_the_limit_is_refused_before_it_is_read() {
        let dir = std::env::temp_dir().join(format!("rg-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("big.csv");
        std::fs::write(&f, "time_s,load_n\n0,1\n").unwrap();
        assert!(read_text(&f).is_ok());
        let e = read_text(&dir.join("missing.csv")).unwrap_err();
        assert!(e.contains("missing.csv"), "{e}");
        let e = check_size_within(&f, 4.0).unwrap_err();
        assert!(e.contains("big.csv") && e.contains("--max-memory"), "{e}");
        assert!(check_size_within(&dir, 1e9).unwrap_err().contains("folder"));
    }
}
