//! `railgreen inspect`: every header field of a table, its payload size and CRC status, as JSON.

use crate::CliError;
use crate::table_file::TableFile;
use railgreen_core::Storage;
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `inspect`.
#[derive(clap::Args)]
pub struct Args {
    /// The table file (.rgt).
    file: PathBuf,
}

/// Print the JSON, or fail with exit code 2 on a corrupt file.
pub fn run(a: &Args) -> Result<(), CliError> {
    let file = TableFile::read(&a.file)?;
    let table = file.table(&a.file)?;
    let h = table.header();
    let positions: Vec<f64> = table.load_positions_m().collect();
    let value = json!({
        "file": a.file.display().to_string(),
        "bytes": file.bytes().len(),
        "crc": "ok",
        "version": h.version,
        "storage": match h.storage { Storage::F32 => "f32", Storage::I16 => "i16" },
        "quantity": "rail displacement under each load per unit hat load",
        "unit": "m/N",
        "header_len": h.header_len,
        "n_loads": h.n_loads,
        "n_phases": h.n_phases,
        "n_lags": h.n_lags,
        "n_modes": h.n_modes,
        "memory_lags": h.memory_lags,
        "phase_step_q32": h.phase_step,
        "dt_s": h.dt_s,
        "head_s": h.dt_s * h.n_lags as f64,
        "memory_s": h.dt_s * h.memory_lags as f64,
        "speed_m_per_s": h.speed_m_per_s,
        "sleeper_bay_m": h.sleeper_bay_m,
        "load_positions_m": positions,
        "estimated_error": h.estimated_error,
        "track_hash": format!("{:016x}", h.track_hash),
        "scenario_hash": format!("{:016x}", h.scenario_hash),
        "producer": h.producer_str(),
        "payload_bytes": file.bytes().len() - h.header_len as usize - 4,
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&value).map_err(CliError::internal)?
    );
    Ok(())
}
