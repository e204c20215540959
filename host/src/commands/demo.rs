//! `railgreen demo`: the paper's numeric application end to end on the built-in `paper` track.

use super::precompute::build_with_progress;
use crate::CliError;
use crate::cli::DemoArgs as Args;
use crate::output::{Csv, Staged, write_atomic, write_json};
use crate::plot::{Axes, Series, line_plot};
use railgreen_precompute::Track;
use railgreen_precompute::receptance::{Method, frequency_grid};
use railgreen_precompute::run::envelope::{Envelope, Readings, harmonic_envelope};
use railgreen_precompute::run::simulate::AlignedBytes;
use railgreen_precompute::table::build::BuildReport;
use railgreen_precompute::table::scenario::Scenario;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Frequency of the unit harmonic loads, Hz (inside the pinned-pinned range).
pub const LOAD_HZ: f64 = 1067.0;
/// Distance between the two loads, m.
pub const SPACING_M: f64 = 1.8;

#[derive(Serialize)]
struct Amplitude {
    mid_span_nm: f64,
    sleeper_nm: f64,
}

#[derive(Serialize)]
struct SpeedSummary {
    single: Amplitude,
    leading: Amplitude,
    trailing: Amplitude,
    table: BuildReport,
    steps: usize,
    bays_crossed: usize,
    periodicity_spread: f64,
}

fn amplitude(r: &Readings) -> Amplitude {
    Amplitude {
        mid_span_nm: r.mid_span_m * 1e9,
        sleeper_nm: r.sleeper_m * 1e9,
    }
}

/// Speeds of the demo, m/s.
const SPEEDS: [f64; 2] = [20.0, 80.0];

/// Every file the demo writes into its folder.
fn output_names() -> Vec<String> {
    let mut names = vec![
        "fig3_1_receptance.csv".to_string(),
        "fig3_1_receptance.png".to_string(),
    ];
    for speed in SPEEDS {
        let tag = format!("v{speed}");
        names.push(format!("table_{tag}.rgt"));
        names.push(format!("{tag}_time_histories.csv"));
        names.push(format!("{tag}_amplitude.png"));
    }
    names.push("summary.json".into());
    names
}

fn fig_3_1(track: &Track, a: &Args, out: &Staged) -> Result<(), CliError> {
    let freqs = frequency_grid(10.0, 3000.0, if a.quick { 2.0 } else { 1.0 });
    super::receptance::write_sweep(
        track,
        Method::Periodic,
        track.support.d / 2.0,
        &[0.0, 0.5, 1.0, 1.5, 2.0, 2.5],
        &freqs,
        &out.path("fig3_1_receptance.csv"),
        Some((
            &out.path("fig3_1_receptance.png"),
            "Fig. 3.1: receptance of the paper track, unit force at mid-span",
        )),
    )?;
    Ok(())
}

fn envelope_outputs(
    out: &Staged,
    tag: &str,
    speed: f64,
    single: &Envelope,
    pair: &Envelope,
    from: usize,
) -> Result<(), CliError> {
    let mut csv = Csv::new(&[
        "time_s",
        "case",
        "load",
        "position_m",
        "displacement_cos_load_m",
        "amplitude_m",
    ])?;
    let cases = [
        ("single", single, 0usize, "single"),
        ("pair", pair, 0, "trailing"),
        ("pair", pair, 1, "leading"),
    ];
    for (case, e, k, name) in cases {
        for n in 0..e.time_s.len() {
            csv.row([
                format!("{:e}", e.time_s[n]),
                case.to_string(),
                name.to_string(),
                e.position_m[n][k].to_string(),
                format!("{:e}", e.cosine_m[n][k]),
                format!("{:e}", e.amplitude_m[n][k]),
            ])?;
        }
    }
    csv.save(&out.path(&format!("{tag}_time_histories.csv")))?;
    // Like the paper's Figs. 3.2-3.3: amplitude under each load against its position in the bay.
    let series: Vec<Series> = cases
        .iter()
        .map(|(_, e, k, name)| Series {
            label: format!("{name} load"),
            points: (from..e.time_s.len())
                .map(|n| {
                    (
                        e.position_m[n][*k] - e.position_m[from][*k],
                        e.amplitude_m[n][*k] * 1e9,
                    )
                })
                .collect(),
        })
        .collect();
    let title = format!(
        "Displacement amplitude under unit {LOAD_HZ} Hz loads at {speed} m/s (sleepers every 0.6 m)"
    );
    let axes = Axes {
        title: &title,
        x_label: "distance travelled after the start-up transient, m",
        y_label: "amplitude, nm per N",
        log_y: false,
    };
    line_plot(&out.path(&format!("{tag}_amplitude.png")), &axes, &series)
}

/// Run the demo.
pub fn run(a: &Args) -> Result<(), CliError> {
    let track = Track::paper();
    let d = track.support.d;
    let dest = a.out.clone().unwrap_or_else(|| PathBuf::from("out/demo"));
    // Everything is written into a temporary folder and moved in at the end.
    let out = Staged::new(&dest, &output_names())?;
    fig_3_1(&track, a, &out)?;
    let mut summary = BTreeMap::new();
    for speed in SPEEDS {
        let tag = format!("v{speed}");
        let mut s = Scenario::paper(speed);
        s.load_positions_m = vec![0.0, SPACING_M];
        if a.quick {
            s.samples_per_period = Some(16.0);
            s.phases = Some(16);
            s.accuracy = 3e-2;
        } else {
            s.accuracy = 1e-2;
        }
        let (bytes, report) = build_with_progress(&track, &s, a.progress.quiet)?;
        write_atomic(&out.path(&format!("table_{tag}.rgt")), &bytes)?;
        crate::out!("table {tag}: {report}");
        let aligned = AlignedBytes::new(&bytes);
        let table = aligned.table().map_err(CliError::internal)?;
        // After L steps the unloaded start is forgotten exactly; then cross 3 bays and a bit.
        let from = table.memory_lags();
        let steps = from + (3.2 * d / (speed * table.dt_s())).ceil() as usize;
        let run = |active: &[bool]| {
            harmonic_envelope(&table, LOAD_HZ, active, steps)
                .map_err(|e| CliError::internal(e.to_string()))
        };
        let single = run(&[true, false])?;
        let pair = run(&[true, true])?;
        let read = |e: &Envelope, k: usize| {
            e.readings(k, from, d)
                .ok_or_else(|| CliError::internal("no sleeper crossing in the window"))
        };
        let (r_single, r_trail, r_lead) = (read(&single, 0)?, read(&pair, 0)?, read(&pair, 1)?);
        envelope_outputs(&out, &tag, speed, &single, &pair, from)?;
        summary.insert(
            tag,
            SpeedSummary {
                single: amplitude(&r_single),
                leading: amplitude(&r_lead),
                trailing: amplitude(&r_trail),
                bays_crossed: r_single.crossings,
                periodicity_spread: r_single.spread.max(r_trail.spread).max(r_lead.spread),
                steps,
                table: report,
            },
        );
    }
    crate::out!(
        "Displacement amplitude (complex envelope) under unit {LOAD_HZ} Hz loads, nm per N:"
    );
    crate::out!(
        "{:>6}  {:>9}  {:>12}  {:>12}",
        "speed",
        "load",
        "mid-span",
        "sleeper"
    );
    for (tag, s) in &summary {
        for (name, amp) in [
            ("leading", &s.leading),
            ("trailing", &s.trailing),
            ("single", &s.single),
        ] {
            crate::out!(
                "{:>6}  {:>9}  {:>12.4}  {:>12.4}",
                tag,
                name,
                amp.mid_span_nm,
                amp.sleeper_nm
            );
        }
    }
    write_json(&out.path("summary.json"), &summary)?;
    out.commit()?;
    crate::out!("wrote {}", dest.display());
    Ok(())
}
