//! A table's header and tail modes as JSON: what `railgreen inspect` prints and the Python package's `Table.header`.

use railgreen_core::{Storage, Table};
use serde_json::json;

/// One mode of a table's tail as the moving loads see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TailMode {
    /// Frequency of the pole, |arg z| / (2π dt), Hz.
    pub frequency_hz: f64,
    /// Decay rate of the pole, −ln|z| / dt, 1/s (infinite for z = 0, `null` in JSON).
    pub decay_per_s: f64,
}

impl TailMode {
    /// The mode of the pole `[re, im]` of a recursion stepped every `dt_s` s.
    ///
    /// ```
    /// use railgreen_precompute::table::describe::TailMode;
    /// let m = TailMode::of_pole([0.0, 0.5], 1e-4); // a quarter turn per step
    /// assert!((m.frequency_hz - 2500.0).abs() < 1e-9);
    /// assert!((m.decay_per_s - 2f64.ln() / 1e-4).abs() < 1e-6);
    /// ```
    pub fn of_pole(pole: [f32; 2], dt_s: f64) -> Self {
        let z = crate::table::tail::pole_of(pole);
        TailMode {
            frequency_hz: z.arg().abs() / (2.0 * std::f64::consts::PI * dt_s),
            decay_per_s: -z.norm().ln() / dt_s,
        }
    }
}

/// The modes of `table`'s tail, in the table's order (none for a tail-less table).
///
/// ```
/// use railgreen_precompute::run::simulate::AlignedBytes;
/// use railgreen_precompute::table::describe::tail_modes;
/// // core/tests/data/modal_f32.rgt: one mode, pole z = 0.5 (dt = 1e-4 s)
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../core/tests/data/modal_f32.rgt");
/// let bytes = AlignedBytes::new(&std::fs::read(path)?);
/// let modes = tail_modes(&bytes.table()?);
/// assert_eq!(modes.len(), 1);
/// assert_eq!(modes[0].frequency_hz, 0.0);
/// let ln2_per_dt = 2f64.ln() / 1e-4; // |z| = 1/2 per step of 0.1 ms
/// assert!((modes[0].decay_per_s - ln2_per_dt).abs() < 1e-9 * ln2_per_dt);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn tail_modes(table: &Table<'_>) -> Vec<TailMode> {
    let dt_s = table.header().dt_s;
    let modes = table.modes();
    modes
        .poles_re
        .iter()
        .zip(modes.poles_im)
        .map(|(&re, &im)| TailMode::of_pole([re, im], dt_s))
        .collect()
}

/// Every header field of `table` (`bytes` long) as JSON, and its tail's
/// modes ([`tail_modes`]) as `tail_modes`.
pub fn table_json(table: &Table<'_>, bytes: usize) -> serde_json::Value {
    let h = table.header();
    let positions: Vec<f64> = table.load_positions_m().collect();
    let modes: Vec<serde_json::Value> = tail_modes(table)
        .iter()
        .map(|m| json!({"frequency_hz": m.frequency_hz, "decay_per_s": m.decay_per_s}))
        .collect();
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
        "tail_modes": modes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::simulate::AlignedBytes;

    /// The JSON's `tail_modes` of core's one-mode test table (pole 0.5, dt = 1e-4 s).
    #[test]
    fn json_lists_the_tail_modes() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../core/tests/data/modal_f32.rgt"
        );
        let bytes = AlignedBytes::new(&std::fs::read(path).unwrap());
        let json = table_json(&bytes.table().unwrap(), bytes.bytes().len());
        let modes = json["tail_modes"].as_array().unwrap();
        assert_eq!(modes.len(), 1);
        assert_eq!(json["n_modes"], 1);
        assert_eq!(modes[0]["frequency_hz"], 0.0);
        let decay = modes[0]["decay_per_s"].as_f64().unwrap();
        assert!((decay - 2f64.ln() / 1e-4).abs() < 1e-9 * decay, "{decay}");
    }
}
