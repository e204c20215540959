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
use crate::cli::values::LoadArg;
use crate::cli::{Command, TrackArgs};
use railgreen_precompute::Track;
use std::path::Path;

/// Run one subcommand.
pub fn run(command: &Command) -> Result<(), CliError> {
    // every input file is checked against --max-memory (or its default) before it is read
    crate::cli::limit_inputs();
    match command {
        Command::Receptance(a) => receptance::run(a),
        Command::TrackInfo(a) => track_info::run(a),
        Command::DecayRate(a) => decay_rate::run(a),
        Command::Precompute(a) => precompute::run(a),
        Command::Inspect(a) => inspect::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Interact(a) => interact::run(a),
        Command::Estimate(a) => estimate::run(a),
    }
}

impl TrackArgs {
    /// The file `--track` reads, unless it names a preset.
    pub fn file(&self) -> Option<(&'static str, &Path)> {
        Track::preset(&self.track)
            .is_none()
            .then(|| ("--track", Path::new(&self.track)))
    }

    /// The track, validated.
    pub fn load(&self) -> Result<Track, CliError> {
        Ok(Track::load(&self.track)?)
    }
}

/// The files of the `csv:FILE` specs among `--load` values.
pub fn load_files(specs: &[LoadArg]) -> impl Iterator<Item = (&'static str, &Path)> {
    specs.iter().filter_map(|s| match s {
        LoadArg::Csv(f) => Some(("--load", f.as_path())),
        _ => None,
    })
}

/// Fail unless `cond`, naming the flag.
pub fn require(cond: bool, msg: impl FnOnce() -> String) -> Result<(), CliError> {
    if cond {
        Ok(())
    } else {
        Err(CliError::input(msg()))
    }
}

/// The default `--duration`: the memory `memory_s` plus the time it takes
/// to travel three bays of `bay_m` along `distance_m(t)` (the distance
/// travelled by time t, non-decreasing), or an error if it never gets there.
pub fn default_duration(
    memory_s: f64,
    bay_m: f64,
    distance_m: impl Fn(f64) -> f64,
) -> Result<f64, CliError> {
    let far = 3.0 * bay_m;
    let (mut lo, mut hi) = (0.0f64, 1e-3f64);
    while distance_m(hi) < far {
        lo = hi;
        hi *= 2.0;
        if hi > 1e6 {
            return Err(CliError::input(
                "--duration: give it; the speed profile does not travel three bays".into(),
            ));
        }
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if distance_m(mid) < far {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(memory_s + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_duration_is_the_memory_and_three_bays() {
        let t = default_duration(0.1, 0.6, |t| 20.0 * t).unwrap();
        assert!((t - (0.1 + 1.8 / 20.0)).abs() < 1e-12, "{t}");
        assert!(default_duration(0.1, 0.6, |_| 0.0).is_err());
    }
}
