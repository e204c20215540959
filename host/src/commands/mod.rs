//! One module per subcommand.

pub mod batch;
pub mod compare;
pub mod decay_rate;
pub mod demo;
pub mod estimate;
pub mod inspect;
pub mod interact;
pub mod precompute;
pub mod receptance;
pub mod simulate;
pub mod speed_run;
pub mod track_info;

use crate::CliError;
use railgreen_precompute::Track;
use std::path::Path;

/// The file `--track` reads, unless it names a preset.
pub fn track_file(spec: &str) -> Option<(&'static str, &Path)> {
    Track::preset(spec)
        .is_none()
        .then(|| ("--track", Path::new(spec)))
}

/// The files of the `csv:FILE` specs among `--load` values.
pub fn load_files(specs: &[String]) -> impl Iterator<Item = (&'static str, &Path)> {
    specs
        .iter()
        .filter_map(|s| s.strip_prefix("csv:"))
        .map(|f| ("--load", Path::new(f)))
}

/// `--track paper|FILE.toml`, validated.
pub fn load_track(spec: &str) -> Result<Track, CliError> {
    Ok(Track::load(spec)?)
}

/// A comma-separated list of finite numbers.
pub fn parse_list(name: &str, text: &str) -> Result<Vec<f64>, CliError> {
    text.split(',')
        .map(|s| {
            let v: f64 = s.trim().parse().map_err(|_| {
                CliError::input(format!("--{name}: `{}` is not a number", s.trim()))
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(CliError::input(format!("--{name}: {v} is not finite")))
            }
        })
        .collect()
}

/// Fail unless `cond`, naming the flag.
pub fn require(cond: bool, msg: impl FnOnce() -> String) -> Result<(), CliError> {
    if cond {
        Ok(())
    } else {
        Err(CliError::input(msg()))
    }
}
