//! `railgreen receptance`: cross receptances of the track against frequency (the paper's Fig. 3.1).

use super::require;
use crate::CliError;
use crate::cli::ReceptanceArgs as Args;
use crate::cli::values::MethodArg;
use crate::output::{Csv, check_outputs};
use crate::plot::{Axes, Series, line_plot};
use num_complex::Complex64;
use railgreen_precompute::Track;
use railgreen_precompute::receptance::{Method, frequency_grid, solver, sweep};
use railgreen_precompute::table::cost;
use std::path::Path;

/// Highest frequency of a sweep, Hz (far above the rail's cut-off).
const MAX_FREQUENCY_HZ: f64 = 1e6;

/// Most frequencies of a sweep (a sweep of more is refused before its cost is estimated).
const MAX_FREQUENCIES: f64 = 1e12;

/// Compute and write.
pub fn run(a: &Args) -> Result<(), CliError> {
    let mut outputs = vec![("--out", a.output.out.as_path())];
    outputs.extend(a.plot.plot.as_deref().map(|p| ("--plot", p)));
    let inputs: Vec<_> = a.track.file().into_iter().collect();
    check_outputs(&outputs, &inputs)?;
    let track = a.track.load()?;
    let d = track.support.d;
    let xi = a.source.metres(d);
    let distances = &a.distances.0;
    use railgreen_precompute::model::short;
    use railgreen_precompute::table::scenario::MAX_LOAD_POSITION_M as FAR;
    require((0.0..=MAX_FREQUENCY_HZ).contains(&a.f_min), || {
        format!(
            "--f-min: must be in [0, {}] Hz, got {}",
            short(MAX_FREQUENCY_HZ),
            short(a.f_min)
        )
    })?;
    require((a.f_min..=MAX_FREQUENCY_HZ).contains(&a.f_max), || {
        format!(
            "--f-max: must be in [--f-min, {}] Hz, got {}",
            short(MAX_FREQUENCY_HZ),
            short(a.f_max)
        )
    })?;
    require(a.df > 0.0 && a.df.is_finite(), || {
        format!("--df: must be > 0 Hz, got {}", short(a.df))
    })?;
    require(xi.abs() <= FAR, || {
        format!(
            "--source: must be within ±{} m of a sleeper, got {}",
            short(FAR),
            short(xi)
        )
    })?;
    if let Some(r) = distances.iter().find(|r| r.abs() > FAR) {
        return Err(CliError::input(format!(
            "--distances: must be within ±{} m, got {}",
            short(FAR),
            short(*r)
        )));
    }
    let method = match a.method {
        MethodArg::Periodic => Method::Periodic,
        MethodArg::Direct => {
            require(a.bays >= 2, || "--bays: must be >= 2".into())?;
            Method::Direct { bays: a.bays }
        }
    };
    // Sized before anything is allocated.
    let n_freqs = ((a.f_max - a.f_min) / a.df).floor() + 1.0;
    require(n_freqs <= MAX_FREQUENCIES, || {
        format!(
            "--df {}: {} frequencies from --f-min to --f-max, more than {}: raise --df or \
             narrow --f-min..--f-max",
            short(a.df),
            short(n_freqs),
            short(MAX_FREQUENCIES)
        )
    })?;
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
    let plot = a.plot.plot.as_deref().map(|p| (p, title.as_str()));
    let g = write_sweep(&track, method, xi, distances, &freqs, &a.output.out, plot)?;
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
