//! `railgreen track-info`: the derived quantities of a track as JSON on stdout.

use super::load_track;
use crate::CliError;
use railgreen_precompute::model::track_info::TrackInfo;

/// Arguments of `track-info`.
#[derive(clap::Args)]
pub struct Args {
    /// Built-in preset (paper, pad-sleeper-ballast, one-layer) or a TOML file.
    #[arg(long, default_value = "paper")]
    track: String,
    /// Print the track's parameters as TOML (the file schema) instead of the JSON.
    #[arg(long)]
    toml: bool,
}

/// Print the JSON.
pub fn run(a: &Args) -> Result<(), CliError> {
    let track = load_track(&a.track)?;
    if a.toml {
        print!("{}", track.to_toml());
        return Ok(());
    }
    let info = TrackInfo::compute(&track)?;
    crate::out!(
        "{}",
        serde_json::to_string_pretty(&info).map_err(CliError::internal)?
    );
    Ok(())
}
