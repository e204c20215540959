//! `railgreen estimate`: the onboard estimator over recorded axle-box accelerations: contact force, rail displacement and roughness per wheel.

use crate::CliError;
use crate::cli::EstimateArgs as Args;
use crate::output::{Csv, check_outputs};
use crate::table_file::TableFile;
use railgreen_core::EstimatorConfig;
use railgreen_precompute::model::wheel::load_wheels;
use railgreen_precompute::run::estimate::run_estimator;
use std::path::Path;

/// The measurement columns: time, accelerations per wheel, optional forces per wheel.
struct Measurements {
    times_s: Vec<f64>,
    accel_m_per_s2: Vec<Vec<f64>>,
    force_n: Option<Vec<Vec<f64>>>,
}

/// Largest axle-box acceleration accepted, m/s² (some 100,000 g).
const MAX_ACCEL_M_PER_S2: f64 = 1e6;

/// Reads and checks the measurements of `n` wheels taken every `dt` s.
fn read_measurements(path: &Path, n: usize, dt: f64) -> Result<Measurements, CliError> {
    let bad = |msg: String| CliError::input(format!("--measurements {}: {msg}", path.display()));
    let text = railgreen_precompute::model::input::read_text(path)
        .map_err(|e| CliError::input(format!("--measurements {e}")))?;
    let mut r = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let header: Vec<String> = r
        .headers()
        .map_err(|e| bad(e.to_string()))?
        .iter()
        .map(|h| h.trim().to_string())
        .collect();
    let column = |name: &str| header.iter().position(|h| h == name);
    let names_of: Vec<&str> = header.iter().map(String::as_str).collect();
    let indexed = |h: &str, stem: &str, unit: &str| {
        h.strip_prefix(stem)
            .and_then(|r| r.strip_suffix(unit))
            .is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
    };
    railgreen_precompute::model::input::check_header(
        &names_of,
        "time_s",
        &|h| h == "time_s" || indexed(h, "accel_", "_m_per_s2") || indexed(h, "force_", "_n"),
        "time_s,accel_0_m_per_s2[,accel_1_m_per_s2..][,force_0_n..]",
    )
    .map_err(bad)?;
    if header.first().map(String::as_str) != Some("time_s") {
        return Err(bad("the first column must be `time_s`".into()));
    }
    let names =
        |stem: &'static str, unit: &'static str| (0..n).map(move |k| format!("{stem}_{k}_{unit}"));
    let accel: Vec<usize> = names("accel", "m_per_s2")
        .map(|name| column(&name).ok_or_else(|| bad(format!("no column `{name}` ({n} wheel(s))"))))
        .collect::<Result<_, _>>()?;
    let forces: Vec<Option<usize>> = names("force", "n").map(|name| column(&name)).collect();
    let force: Option<Vec<usize>> = match forces.iter().filter(|f| f.is_some()).count() {
        0 => None,
        c if c == n => Some(forces.into_iter().flatten().collect()),
        c => {
            return Err(bad(format!(
                "{c} of {n} force columns: give force_<k>_n for every wheel or for none"
            )));
        }
    };
    let known = 1 + n + force.as_ref().map_or(0, Vec::len);
    if header.len() != known {
        return Err(bad(format!(
            "{} column(s), expected {known}: time_s, accel_<k>_m_per_s2 and optionally \
             force_<k>_n for k = 0..{}",
            header.len(),
            n - 1
        )));
    }
    // The largest magnitude of column c: time, acceleration (m/s²) or force (N).
    let limit = |c: usize| match header[c].as_str() {
        h if h.starts_with("accel_") => MAX_ACCEL_M_PER_S2,
        h if h.starts_with("force_") => super::simulate::MAX_LOAD_N,
        _ => 1e9,
    };
    let mut m = Measurements {
        times_s: Vec::new(),
        accel_m_per_s2: Vec::new(),
        force_n: force.as_ref().map(|_| Vec::new()),
    };
    for (i, rec) in r.records().enumerate() {
        let row = i + 2;
        let rec = rec.map_err(|e| bad(e.to_string()))?;
        let value = |c: usize| -> Result<f64, CliError> {
            let text = rec.get(c).unwrap_or("");
            match text.trim().parse::<f64>() {
                // beyond these no axle box is measured (and the estimator's f32 overflows)
                Ok(v) if v.is_finite() && v.abs() <= limit(c) => Ok(v),
                Ok(v) if v.is_finite() => Err(bad(format!(
                    "row {row}, column `{}`: {} is beyond what an axle box measures (at most {} \
                     in magnitude)",
                    header[c],
                    railgreen_precompute::model::short(v),
                    railgreen_precompute::model::short(limit(c))
                ))),
                _ => Err(bad(format!(
                    "row {row}, column `{}`: `{text}` is not a finite number",
                    header[c]
                ))),
            }
        };
        let t = value(0)?;
        if let Some(&t0) = m.times_s.first() {
            let want = t0 + i as f64 * dt;
            if (t - want).abs() > 1e-3 * dt {
                return Err(bad(format!(
                    "row {row}: time_s = {} but one row per table time step needs {} \
                     (dt = {} s): resample the measurements to the table's time step",
                    railgreen_precompute::model::short(t),
                    railgreen_precompute::model::short(want),
                    railgreen_precompute::model::short(dt)
                )));
            }
        }
        m.times_s.push(t);
        m.accel_m_per_s2
            .push(accel.iter().map(|&c| value(c)).collect::<Result<_, _>>()?);
        if let (Some(cols), Some(out)) = (&force, m.force_n.as_mut()) {
            out.push(cols.iter().map(|&c| value(c)).collect::<Result<_, _>>()?);
        }
    }
    if m.times_s.len() < 2 {
        return Err(bad("needs at least two rows".into()));
    }
    Ok(m)
}

/// Run and write.
pub fn run(a: &Args) -> Result<(), CliError> {
    let (path, out) = (&a.table.table, &a.output.out);
    let mut inputs = vec![
        ("--table", path.as_path()),
        ("--measurements", a.measurements.as_path()),
    ];
    if a.wheels.wheels != "default" {
        inputs.push(("--wheels", Path::new(&a.wheels.wheels)));
    }
    check_outputs(&[("--out", out.as_path())], &inputs)?;
    if !(a.highpass_wavelength.is_finite() && a.highpass_wavelength > 0.0) {
        return Err(CliError::input(format!(
            "--highpass-wavelength: must be finite and > 0 m, got {}",
            railgreen_precompute::model::short(a.highpass_wavelength)
        )));
    }
    let file = TableFile::read(path)?;
    if file.is_set() {
        return Err(CliError::input(format!(
            "--table {}: a table set; the estimator runs on one table (.rgt) of the train's speed",
            path.display()
        )));
    }
    let table = file.table(path)?;
    let (dt, v, n) = (table.dt_s(), table.speed_m_per_s(), table.n_loads());
    let wheels =
        load_wheels(&a.wheels.wheels, n).map_err(|e| CliError::input(format!("--wheels: {e}")))?;
    let size = std::fs::metadata(&a.measurements)
        .map_err(|e| CliError::io(&a.measurements, e))?
        .len();
    // ~20 bytes per value in the file, held as f64 and written again as text
    crate::limits::get().check(
        &format!(
            "estimating over {} ({size} bytes)",
            a.measurements.display()
        ),
        railgreen_precompute::table::cost::Cost {
            bytes: 8.0 * size as f64,
            seconds: 1e-7 * size as f64,
        },
        "split the measurements",
    )?;
    let m = read_measurements(&a.measurements, n, dt)?;
    let config = EstimatorConfig::for_speed(v as f32, a.highpass_wavelength as f32);
    let run = run_estimator(
        &table,
        &wheels,
        config,
        &m.accel_m_per_s2,
        m.force_n.as_deref(),
    )
    .map_err(|e| CliError::input(format!("estimate: {e}")))?;
    let positions: Vec<f64> = table.load_positions_m().collect();
    let mut csv = Csv::new(&[
        "time_s",
        "wheel",
        "position_m",
        "contact_force_n",
        "rail_displacement_m",
        "roughness_m",
    ])?;
    let t0 = m.times_s[0];
    for (step, t) in m.times_s.iter().enumerate() {
        for (k, a_k) in positions.iter().enumerate() {
            csv.row([
                format!("{t:e}"),
                k.to_string(),
                format!("{}", a_k + v * (t - t0)),
                format!("{:e}", run.contact_force_n[step][k]),
                format!("{:e}", run.rail_m[step][k]),
                format!("{:e}", run.roughness_m[step][k]),
            ])?;
        }
    }
    csv.save(out)?;
    let steps = m.times_s.len();
    for (k, w) in wheels.iter().enumerate() {
        let p: Vec<f64> = run.contact_force_n.iter().map(|r| r[k]).collect();
        let mean = p.iter().sum::<f64>() / steps as f64;
        let dynamic = (p.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / steps as f64).sqrt();
        let lost = run.in_contact.iter().filter(|r| !r[k]).count();
        crate::out!(
            "wheel {k}: static load {:.1} kN, estimated contact force mean {:.2} kN, dynamic RMS \
             {:.3} kN{}",
            f64::from(w.static_load_n) / 1e3,
            mean / 1e3,
            dynamic / 1e3,
            if lost > 0 {
                format!(", out of contact in {lost} step(s) (roughness not observable there)")
            } else {
                String::new()
            }
        );
    }
    crate::out!(
        "roughness band: wavelengths {:.2} cm .. {:.1} cm (4 steps of travel .. a third of the \
         high-pass wavelength {} m)",
        4.0 * v * dt * 100.0,
        a.highpass_wavelength / 3.0 * 100.0,
        a.highpass_wavelength
    );
    Ok(())
}
