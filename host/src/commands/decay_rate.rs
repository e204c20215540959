//! `railgreen decay-rate`: one-third-octave track decay rates to CSV (and a plot).

use crate::CliError;
use crate::cli::DecayRateArgs as Args;
use crate::output::{Csv, check_outputs};
use crate::plot::{Axes, Series, line_plot};
use railgreen_precompute::model::track_info::{
    DECAY_POSITIONS_BAYS, THIRD_OCTAVE_CENTRES_HZ, decay_rates,
};
use railgreen_precompute::table::cost;

/// Compute and write.
pub fn run(a: &Args) -> Result<(), CliError> {
    let mut outputs = vec![("--out", a.output.out.as_path())];
    outputs.extend(a.plot.plot.as_deref().map(|p| ("--plot", p)));
    let inputs: Vec<_> = a.track.file().into_iter().collect();
    check_outputs(&outputs, &inputs)?;
    let track = a.track.load()?;
    super::require(a.lines_per_band > 0, || {
        "--lines-per-band: must be > 0".to_string()
    })?;
    let lines = (THIRD_OCTAVE_CENTRES_HZ.len() * a.lines_per_band) as f64;
    crate::limits::get().check(
        &format!("decay rates from {lines:.3e} frequencies"),
        cost::receptance_sweep(lines, DECAY_POSITIONS_BAYS.len(), None),
        "give fewer --lines-per-band",
    )?;
    let bands = decay_rates(&track, a.lines_per_band)?;
    let mut csv = Csv::new(&["band_centre_hz", "decay_rate_db_per_m"])?;
    for b in &bands {
        csv.row([
            b.centre_hz.to_string(),
            format!("{:.6}", b.decay_rate_db_per_m),
        ])?;
    }
    if let Some(p) = &a.plot.plot {
        let series = [Series {
            label: format!("track `{}`", track.name),
            points: bands
                .iter()
                .map(|b| (b.centre_hz.log10(), b.decay_rate_db_per_m))
                .collect(),
        }];
        let axes = Axes {
            title: "Track decay rate (EN 15461 definition, modelled)",
            x_label: "log10 of band centre frequency / Hz",
            y_label: "decay rate, dB/m",
            log_y: true,
        };
        line_plot(p, &axes, &series)?;
    }
    csv.save(&a.output.out)
}
