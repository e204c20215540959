//! `railgreen compare`: the table kernel against the full solvers (direct convolution, FE) on one scenario.

use super::precompute::build_with_progress;
use super::simulate::{LoadSpec, parse_loads};
use crate::CliError;
use crate::cli::CompareArgs as Args;
use crate::cli::values::{Against, LoadArg};
use crate::limits::steps_for;
use crate::output::{Csv, Staged, check_outputs, write_json};
use railgreen_precompute::green::matrix::{choose_memory, load_distances};
use railgreen_precompute::receptance::PeriodicTrack;
use railgreen_precompute::run::simulate::{AlignedBytes, run_kernel};
use railgreen_precompute::table::build::MAX_MEMORY_S;
use railgreen_precompute::table::cost;
use railgreen_precompute::verify::convolution::{
    commensurate_dt, direct_convolution, direct_options,
};
use railgreen_precompute::verify::fe::{FeConfig, FeModel};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Error of one solver against a reference, per load.
#[derive(Serialize)]
struct Metric {
    /// `sqrt(sum (w - w_ref)^2 / sum w_ref^2)` over the whole run.
    relative_rms: Vec<f64>,
    /// Largest `|w - w_ref|` over the run, relative to the largest `|w_ref|`.
    relative_max: Vec<f64>,
}

fn metric(w: &[Vec<f64>], reference: &[Vec<f64>]) -> Metric {
    let n = reference.first().map_or(0, Vec::len);
    let mut m = Metric {
        relative_rms: vec![0.0; n],
        relative_max: vec![0.0; n],
    };
    for k in 0..n {
        let (mut num, mut den, mut dmax, mut rmax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for (a, b) in w.iter().zip(reference) {
            let e = a[k] - b[k];
            num += e * e;
            den += b[k] * b[k];
            dmax = dmax.max(e.abs());
            rmax = rmax.max(b[k].abs());
        }
        m.relative_rms[k] = (num / den).sqrt();
        m.relative_max[k] = dmax / rmax;
    }
    m
}

/// The memory of a 1e-3 tail of the track's responses at the loads' distances (s).
fn reference_memory(
    track: &railgreen_precompute::Track,
    loads_m: &[f64],
    dt_s: f64,
) -> Result<f64, CliError> {
    let periodic = PeriodicTrack::new(track);
    let m = choose_memory(
        &periodic,
        &load_distances(loads_m),
        dt_s,
        1e-3,
        MAX_MEMORY_S,
    )
    .map_err(|e| CliError::internal(format!("reference memory: {e}")))?;
    Ok(m.memory_s)
}

/// The FE track for loads starting at `loads_m` and running `duration_s`
/// at `v` m/s on bays of `d` m, and the loads' start positions on it: the
/// loads moved by whole bays so that the rearmost is in the first bay (the
/// same scenario on the periodic track), whole bays ahead of the margin (keeping the
/// loads' phase in the bay), and the track long enough that every load stays
/// in the measuring zone for the whole run, whatever the loads' offset.
fn fe_layout(
    loads_m: &[f64],
    v: f64,
    duration_s: f64,
    d: f64,
    elements_per_bay: usize,
    dt_s: f64,
) -> (FeConfig, Vec<f64>) {
    let lowest = loads_m.iter().fold(f64::INFINITY, |m, &x| m.min(x));
    let ahead = -(lowest / d).floor() * d;
    let start: Vec<f64> = loads_m.iter().map(|x| x + ahead).collect();
    let span = start.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let lead_bays = (span / d).ceil();
    // The margin FeConfig gives a long track.
    let margin = FeConfig::new(usize::MAX / 4, elements_per_bay, dt_s).margin_bays;
    // From the zone's start: the lead, the loads' span, the travel, a span beyond.
    let run_m = lead_bays * d + 2.0 * span + v * duration_s;
    let n_bays = 2 * margin + (run_m / d).ceil().max(1.0) as usize + 1;
    let cfg = FeConfig::new(n_bays, elements_per_bay, dt_s);
    let offset = (cfg.margin_bays as f64 + lead_bays) * d;
    (cfg, start.iter().map(|x| x + offset).collect())
}

/// Run and report.
pub fn run(a: &Args) -> Result<(), CliError> {
    let (csv_name, json_name) = ("compare.csv", "metrics.json");
    let (out, quiet, given_duration) = (&a.output.out, a.progress.quiet, a.duration.duration);
    let mut inputs = a.scenario.inputs(&a.track);
    inputs.extend(super::load_files(&a.loads.load));
    check_outputs(
        &[
            ("--out", &out.join(csv_name)),
            ("--out", &out.join(json_name)),
        ],
        &inputs,
    )?;
    let track = a.track.load()?;
    let mut scenario = a.scenario.scenario(&track)?;
    // A whole number of steps per bay: the direct solver then needs the Green's
    // matrices of only that many phases, however long the run.
    let dt0 = scenario.dt_s()?;
    let (dt_c, per_bay) = commensurate_dt(scenario.speed_m_per_s, dt0, track.support.d);
    scenario.dt_s = Some(dt_c);
    let (direct_on, fe_on) = match a.against {
        Against::Direct => (true, false),
        Against::Fe => (false, true),
        Against::All => (true, true),
    };
    super::require(a.fe_elements_per_bay >= 2 && a.fe_substeps >= 1, || {
        "--fe-elements-per-bay must be >= 2 and --fe-substeps >= 1".into()
    })?;
    if let Some(t) = a.reference_memory {
        super::require(t.is_finite() && t > 0.0 && t <= MAX_MEMORY_S, || {
            format!(
                "--reference-memory must be in (0, {MAX_MEMORY_S}] s, got {}",
                railgreen_precompute::model::short(t)
            )
        })?;
    }
    // Everything that can be checked before the table is built.
    let n = scenario.load_positions_m.len();
    let d = track.support.d;
    let v = scenario.speed_m_per_s;
    if let Some(t) = given_duration {
        steps_for(t, dt_c, n)?;
    }
    if fe_on {
        // The run the FE will need (the memory is not known yet: 0.2 s).
        let t = given_duration.unwrap_or(0.2 + 3.0 * d / v);
        let (cfg, _) = fe_layout(
            &scenario.load_positions_m,
            v,
            t,
            d,
            a.fe_elements_per_bay,
            1.0,
        );
        let elements = cfg.n_bays as f64 * a.fe_elements_per_bay as f64;
        let substeps = (t / dt_c).ceil() * a.fe_substeps as f64;
        crate::limits::get().check(
            &format!("the FE run ({elements:.3e} elements, {substeps:.3e} steps)"),
            cost::fe_run(elements, substeps),
            "give fewer --fe-elements-per-bay or --fe-substeps, or a shorter --duration",
        )?;
    }
    crate::out!(
        "compare: dt {dt0:.6e} s -> {dt_c:.6e} s ({per_bay} steps per bay, relative change {:.1e})",
        (dt_c - dt0).abs() / dt0
    );
    let (bytes, report) = build_with_progress(&track, &scenario, quiet)?;
    let reference_memory_s = match a.reference_memory {
        Some(t) => t,
        None => reference_memory(&track, &scenario.load_positions_m, report.dt_s)?,
    };
    let aligned = AlignedBytes::new(&bytes);
    let table = aligned.table().map_err(CliError::internal)?;
    let dt = table.dt_s();
    let duration = given_duration.unwrap_or(report.memory_s + 3.0 * d / v);
    let steps = steps_for(duration, dt, n)?;
    if direct_on {
        let span = scenario
            .load_positions_m
            .iter()
            .fold(f64::NEG_INFINITY, |m, &x| m.max(x))
            - scenario
                .load_positions_m
                .iter()
                .fold(f64::INFINITY, |m, &x| m.min(x));
        let lags = (reference_memory_s / dt).ceil();
        crate::limits::get().check(
            &format!("the direct convolution ({lags:.0} lags, {per_bay} phases, {steps} steps)"),
            cost::direct_convolution(n, span, v, dt, lags, per_bay as f64, d, steps as f64),
            "give a shorter --reference-memory or --duration, or raise --max-time",
        )?;
    }
    let specs = if a.loads.load.is_empty() {
        // A sine starts at zero, so every solver starts from the unloaded track at rest
        // (the FE starts in static equilibrium with the loads at t = 0).
        vec![LoadArg::Harmonic(railgreen_core::Harmonic {
            amplitude_n: 1.0,
            frequency_hz: report.reference_frequency_hz,
            phase_rad: -std::f64::consts::FRAC_PI_2,
        })]
    } else {
        a.loads.load.clone()
    };
    let loads: Vec<LoadSpec> = parse_loads(&specs, n, duration)?;
    let load = |k: usize, step: usize| loads[k].at(step as f64 * dt);

    let t0 = Instant::now();
    let kernel =
        run_kernel(&table, steps, None, &load).map_err(|e| CliError::input(e.to_string()))?;
    let kernel_s = t0.elapsed().as_secs_f64();
    let mut results: BTreeMap<&str, (Vec<Vec<f64>>, f64)> = BTreeMap::new();
    results.insert("kernel", (kernel.w_m, kernel_s));
    if direct_on {
        let run = direct_convolution(
            &track,
            &scenario.load_positions_m,
            v,
            dt,
            reference_memory_s,
            steps,
            &load,
            &direct_options(),
        )?;
        results.insert("direct", (run.w_m, run.elapsed_s));
    }
    if fe_on {
        let (cfg, pos) = fe_layout(
            &scenario.load_positions_m,
            v,
            duration,
            d,
            a.fe_elements_per_bay,
            dt / a.fe_substeps as f64,
        );
        let t0 = Instant::now();
        let model = FeModel::new(&track, &cfg).map_err(|e| CliError::input(format!("FE: {e}")))?;
        let sub = a.fe_substeps;
        let fe = model
            .run_moving_loads(v, &pos, |k, t| loads[k].at(t), steps * sub)
            .map_err(|e| CliError::input(format!("FE: {e}")))?;
        let w: Vec<Vec<f64>> = fe.w_m.iter().step_by(sub).take(steps).cloned().collect();
        results.insert("fe", (w, t0.elapsed().as_secs_f64()));
    }
    // Reference: the direct convolution when it ran, else the FE.
    let reference = if direct_on { "direct" } else { "fe" };
    let mut metrics = BTreeMap::new();
    for (name, (w, _)) in &results {
        if *name != reference {
            metrics.insert(
                format!("{name}_vs_{reference}"),
                metric(w, &results[reference].0),
            );
        }
    }
    if direct_on && fe_on {
        metrics.insert(
            "kernel_vs_fe".into(),
            metric(&results["kernel"].0, &results["fe"].0),
        );
    }
    let mut header = vec!["time_s".to_string(), "load".to_string()];
    header.extend(results.keys().map(|k| format!("{k}_m")));
    let header_ref: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut csv = Csv::new(&header_ref)?;
    for step in 0..steps {
        for k in 0..n {
            let mut row = vec![format!("{:e}", step as f64 * dt), k.to_string()];
            row.extend(results.values().map(|(w, _)| format!("{:e}", w[step][k])));
            csv.row(row)?;
        }
    }
    // Both files are written into a temporary folder and moved in together.
    let staged = Staged::new(out, &[csv_name.into(), json_name.into()])?;
    csv.save(&staged.path(csv_name))?;
    let times: BTreeMap<&str, f64> = results.iter().map(|(k, (_, t))| (*k, *t)).collect();
    #[derive(Serialize)]
    struct Out<'a> {
        table: &'a railgreen_precompute::table::build::BuildReport,
        reference_memory_s: f64,
        steps: usize,
        duration_s: f64,
        run_time_s: &'a BTreeMap<&'a str, f64>,
        metrics: &'a BTreeMap<String, Metric>,
    }
    let out = Out {
        table: &report,
        reference_memory_s,
        steps,
        duration_s: duration,
        run_time_s: &times,
        metrics: &metrics,
    };
    write_json(&staged.path(json_name), &out)?;
    staged.commit()?;
    crate::out!("table: {report}");
    if direct_on {
        crate::out!("direct convolution (reference) memory: {reference_memory_s:.4} s");
    }
    crate::out!(
        "{:<20} {:>6} {:>14} {:>14}",
        "comparison",
        "load",
        "relative RMS",
        "relative max"
    );
    for (name, m) in &metrics {
        for k in 0..n {
            crate::out!(
                "{:<20} {:>6} {:>14.3e} {:>14.3e}",
                name,
                k,
                m.relative_rms[k],
                m.relative_max[k]
            );
        }
    }
    for (name, t) in &times {
        crate::out!("run time {name:<8} {t:.3} s for {duration:.3} s simulated");
    }
    crate::out!(
        "{}",
        serde_json::to_string(&out).map_err(CliError::internal)?
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::fe_layout;

    #[test]
    fn the_fe_zone_holds_the_loads_whatever_their_offset() {
        for d in [0.6, 0.65, 1.0] {
            for loads in [
                vec![0.0],
                vec![0.3],
                vec![-5.3, -3.5],
                vec![7.1, 8.9],
                vec![100.0],
                vec![-40.0, 40.0],
            ] {
                for (v, t) in [(20.0, 0.3), (80.0, 1.2), (0.5, 0.01)] {
                    let (cfg, pos) = fe_layout(&loads, v, t, d, 4, 1e-4);
                    let zone = (
                        cfg.margin_bays as f64 * d,
                        (cfg.n_bays - cfg.margin_bays) as f64 * d,
                    );
                    for x in &pos {
                        assert!(
                            *x >= zone.0 && x + v * t <= zone.1,
                            "d {d}, loads {loads:?}, v {v}, t {t}: {x} in {zone:?}"
                        );
                    }
                    // the loads keep their phase in the bay
                    for (x, a) in pos.iter().zip(&loads) {
                        let bays = (x - a) / d;
                        assert!((bays - bays.round()).abs() < 1e-9, "{x} {a}");
                    }
                }
            }
        }
    }
}
