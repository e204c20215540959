//! `railgreen inspect`: every header field of a table, its payload size, CRC status and tail modes, as JSON.

use crate::CliError;
use crate::cli::InspectArgs as Args;
use crate::table_file::TableFile;
use railgreen_core::TableSet;
use railgreen_precompute::table::describe::table_json;
use railgreen_precompute::table::set::{
    LOAD_BAND_HZ, PairError, random_load_speed_errors, speed_errors,
};
use serde_json::json;

/// The reference frequency of a set's speed-step errors unless `--frequency` is given, Hz.
const DEFAULT_FREQUENCY_HZ: f64 = 1067.0;

/// Print the JSON, or fail with exit code 2 on a corrupt file.
pub fn run(a: &Args) -> Result<(), CliError> {
    let path = &a.table.table;
    let file = TableFile::read(path)?;
    if file.is_set() {
        return inspect_set(a, &file);
    }
    let table = file.table(path)?;
    let mut value = table_json(&table, file.bytes().len());
    value["file"] = json!(path.display().to_string());
    crate::out!(
        "{}",
        serde_json::to_string_pretty(&value).map_err(CliError::internal)?
    );
    Ok(())
}

/// A table set: its speeds, each table's header and the speed-step errors of every neighbouring pair.
fn inspect_set(a: &Args, file: &TableFile) -> Result<(), CliError> {
    let path = &a.table.table;
    let set = TableSet::from_bytes(file.bytes()).map_err(|e| {
        CliError::input(format!(
            "{}: not a valid railgreen table set: {e}",
            path.display()
        ))
    })?;
    let frequency = a.frequency.frequency.unwrap_or(DEFAULT_FREQUENCY_HZ);
    if !(frequency.is_finite() && frequency >= 0.0) {
        return Err(CliError::input(format!(
            "--frequency: must be finite and ≥ 0, got {frequency}"
        )));
    }
    let tables: Vec<serde_json::Value> = (0..set.n_speeds())
        .filter_map(|s| Some(table_json(&set.table(s)?, set.table_len_bytes(s)?)))
        .collect();
    let pairs = pairs_json(&speed_errors(&set, frequency));
    let band_pairs = pairs_json(&random_load_speed_errors(&set));
    let value = json!({
        "file": path.display().to_string(),
        "bytes": file.bytes().len(),
        "crc": "ok",
        "format": "table set",
        "version": railgreen_core::table_set::SET_VERSION,
        "n_speeds": set.n_speeds(),
        "speeds_m_per_s": set.speeds_m_per_s().collect::<Vec<_>>(),
        "dt_s": set.dt_s(),
        "reference_frequency_hz": frequency,
        "speed_steps": pairs,
        "band_hz": [LOAD_BAND_HZ.0, LOAD_BAND_HZ.1],
        "speed_steps_band": band_pairs,
        "tables": tables,
    });
    crate::out!(
        "{}",
        serde_json::to_string_pretty(&value).map_err(CliError::internal)?
    );
    Ok(())
}

/// The speed-step errors of every pair as JSON objects.
fn pairs_json(pairs: &[PairError]) -> Vec<serde_json::Value> {
    pairs
        .iter()
        .map(|p| {
            json!({
                "speeds_m_per_s": [p.speeds_m_per_s.0, p.speeds_m_per_s.1],
                "harmonic_difference": p.harmonic_difference,
                "head_difference": p.head_difference,
                "tail_difference": p.tail_difference,
                "static_difference": p.static_difference,
                "nearest_error_midway": p.nearest,
                "linear_error_midway": p.linear,
                "high_tail_difference": p.high_tail_difference,
                "low_phase_error": p.low_phase,
                "interpolated_error_midway": p.interpolated,
            })
        })
        .collect()
}
