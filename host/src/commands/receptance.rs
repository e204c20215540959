//! `railgreen receptance`: cross receptances of the track against frequency (the paper's Fig. 3.1).

use super::{load_track, parse_list, require, track_file};
use crate::CliError;
use crate::output::{Csv, check_outputs};
use crate::plot::{Axes, Series, line_plot};
use num_complex::Complex64;
use railgreen_precompute::Track;
use railgreen_precompute::receptance::{Method, frequency_grid, solver, sweep};
use railgreen_precompute::table::cost;
use std::path::{Path, PathBuf};

/// Arguments of `receptance`.
#[derive(clap::Args)]
pub struct Args {
    /// Built-in preset (paper, pad-sleeper-ballast, one-layer) or a TOML file.
    #[arg(long, default_value = "paper")]
    track: String,
    /// Force position from a sleeper: `mid-span` (d/2), `sleeper` (0) or metres.
    #[arg(long, default_value = "mid-span")]
    source: String,
    /// Receiver distances `x - xi`, m, comma separated.
    #[arg(long, default_value = "0,0.3,0.6,0.9,1.2,1.5,1.8,2.1,2.4")]
    distances: String,
    /// Lowest frequency, Hz.
    #[arg(long, default_value_t = 10.0)]
    f_min: f64,
    /// Highest frequency, Hz.
    #[arg(long, default_value_t = 3000.0)]
    f_max: f64,
    /// Frequency step, Hz.
    #[arg(long, default_value_t = 1.0)]
    df: f64,
    /// `periodic` (exact Floquet solution, default) or `direct` (free rail + `--bays` supports).
    #[arg(long, default_value = "periodic")]
    method: String,
    /// Bays of the direct method.
    #[arg(long, default_value_t = 50)]
    bays: usize,
    /// CSV output.
    #[arg(long)]
    out: PathBuf,
    /// Optional PNG plot: |receptance| against frequency, one curve per distance.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// Source position in metres from a sleeper.
pub fn parse_source(text: &str, bay_m: f64) -> Result<f64, CliError> {
    match text {
        "mid-span" => Ok(bay_m / 2.0),
        "sleeper" => Ok(0.0),
        _ => parse_list("source", text).and_then(|v| match v.as_slice() {
            [x] => Ok(*x),
            _ => Err(CliError::input(
                "--source: give mid-span, sleeper or one position in metres".into(),
            )),
        }),
    }
}

/// Compute and write.
pub fn run(a: &Args) -> Result<(), CliError> {
    let mut outputs = vec![("--out", a.out.as_path())];
    outputs.extend(a.plot.as_deref().map(|p| ("--plot", p)));
    let inputs: Vec<_> = track_file(&a.track).into_iter().collect();
    check_outputs(&outputs, &inputs)?;
    let track = load_track(&a.track)?;
    let d = track.support.d;
    let xi = parse_source(&a.source, d)?;
    let distances = parse_list("distances", &a.distances)?;
    require(a.f_min >= 0.0 && a.f_min.is_finite(), || {
        format!("--f-min: must be >= 0, got {}", a.f_min)
    })?;
    require(a.f_max >= a.f_min && a.f_max.is_finite(), || {
        format!("--f-max: must be >= --f-min, got {}", a.f_max)
    })?;
    require(a.df > 0.0 && a.df.is_finite(), || {
        format!("--df: must be > 0, got {}", a.df)
    })?;
    let method = match a.method.as_str() {
        "periodic" => Method::Periodic,
        "direct" => {
            require(a.bays >= 2, || "--bays: must be >= 2".into())?;
            Method::Direct { bays: a.bays }
        }
        m => {
            return Err(CliError::input(format!(
                "--method: `{m}` is not periodic or direct"
            )));
        }
    };
    // Sized before anything is allocated.
    let n_freqs = ((a.f_max - a.f_min) / a.df).floor() + 1.0;
    let bays = match method {
        Method::Direct { bays } => Some(bays),
        Method::Periodic => None,
    };
    crate::limits::get().check(
        &format!(
            "a sweep of {n_freqs:.3e} frequencies at {} distances",
            distances.len()
        ),
        cost::receptance_sweep(n_freqs, distances.len(), bays),
        "raise --df, narrow --f-min..--f-max, or give fewer --bays",
    )?;
    let freqs = frequency_grid(a.f_min, a.f_max, a.df);
    let title = format!(
        "Receptance of track `{}`, unit force at {xi} m from a sleeper",
        track.name
    );
    let plot = a.plot.as_deref().map(|p| (p, title.as_str()));
    let g = write_sweep(&track, method, xi, &distances, &freqs, &a.out, plot)?;
    if let Method::Direct { bays } = method {
        // How far the finite track is from the infinite one, on the same points.
        let xs: Vec<f64> = distances.iter().map(|r| xi + r).collect();
        let periodic = sweep(solver(&track, Method::Periodic).as_ref(), &freqs, xi, &xs)?;
        let (mut num, mut den) = (0.0, 0.0);
        for (rd, rp) in g.iter().zip(&periodic) {
            for (gd, gp) in rd.iter().zip(rp) {
                num += (gd[0] - gp[0]).norm_sqr();
                den += gp[0].norm_sqr();
            }
        }
        let off = (num / den).sqrt();
        if off > 1e-2 {
            eprintln!(
                "railgreen: warning: --method direct with --bays {bays} differs from the \
                 periodic (infinite-track) receptance by {off:.1e} relative RMS over the sweep: \
                 not converged in --bays"
            );
        }
    }
    Ok(())
}

/// Receptances at `distances` (m) from a unit force at `xi` (m from a sleeper) for `freqs` (Hz):
/// the CSV of `railgreen receptance` at `out` and optionally a plot `(path, title)`;
/// returns the responses `[frequency][distance]` (`[w, theta]` each).
pub fn write_sweep(
    track: &Track,
    method: Method,
    xi: f64,
    distances: &[f64],
    freqs: &[f64],
    out: &Path,
    plot: Option<(&Path, &str)>,
) -> Result<Vec<Vec<[Complex64; 2]>>, CliError> {
    let xs: Vec<f64> = distances.iter().map(|r| xi + r).collect();
    let s = solver(track, method);
    let g = sweep(s.as_ref(), freqs, xi, &xs)?;
    let mut csv = Csv::new(&[
        "frequency_hz",
        "distance_m",
        "source_m",
        "re_m_per_n",
        "im_m_per_n",
        "abs_m_per_n",
    ])?;
    for (f, row) in freqs.iter().zip(&g) {
        for (r, v) in distances.iter().zip(row) {
            let w = v[0];
            csv.row([
                f.to_string(),
                r.to_string(),
                xi.to_string(),
                format!("{:e}", w.re),
                format!("{:e}", w.im),
                format!("{:e}", w.norm()),
            ])?;
        }
    }
    if let Some((path, title)) = plot {
        let series: Vec<Series> = distances
            .iter()
            .enumerate()
            .map(|(j, r)| Series {
                label: format!("x - xi = {r} m"),
                points: freqs
                    .iter()
                    .zip(&g)
                    .map(|(&f, row)| (f, row[j][0].norm()))
                    .collect(),
            })
            .collect();
        let axes = Axes {
            title,
            x_label: "frequency, Hz",
            y_label: "|receptance|, m/N",
            log_y: true,
        };
        line_plot(path, &axes, &series)?;
    }
    csv.save(out)?;
    Ok(g)
}
