//! `railgreen track-info`: the derived quantities of a track as JSON on stdout.

use crate::CliError;
use crate::cli::TrackInfoArgs as Args;
use railgreen_precompute::model::track_info::TrackInfo;

/// Print the JSON.
pub fn run(a: &Args) -> Result<(), CliError> {
    let track = a.track.load()?;
    if a.toml {
        return crate::write_stdout(&track.to_toml());
    }
    let info = TrackInfo::compute(&track)?;
    crate::out!(
        "{}",
        serde_json::to_string_pretty(&info).map_err(CliError::internal)?
    );
    Ok(())
}
