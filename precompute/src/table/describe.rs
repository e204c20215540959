//! A table's header as JSON: what `railgreen inspect` prints and the Python package's `Table.header`.

use railgreen_core::{Storage, Table};
use serde_json::json;

/// Every header field of `table` (`bytes` long) as JSON.
pub fn table_json(table: &Table<'_>, bytes: usize) -> serde_json::Value {
    let h = table.header();
    let positions: Vec<f64> = table.load_positions_m().collect();
    json!({
        "bytes": bytes,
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
        "payload_bytes": bytes - h.header_len as usize - 4,
    })
}
