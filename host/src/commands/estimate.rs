//! `railgreen estimate`: the onboard estimator over recorded axle-box accelerations: contact force, rail displacement and roughness per wheel.

use super::speed_run::{RunLength, SetRun, open_set_run, profile_needs_a_set};
use crate::CliError;
use crate::cli::EstimateArgs as Args;
use crate::output::{Csv, check_outputs};
use crate::table_file::TableFile;
use railgreen_core::{EstimateError, EstimatorConfig, Wheel};
use railgreen_precompute::model::short;
use railgreen_precompute::model::wheel::load_wheels;
use railgreen_precompute::run::estimate::{
    EstimateRun, EstimateRunError, run_estimator, run_estimator_along,
};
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
                    short(v),
                    short(limit(c))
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
                    short(t),
                    short(want),
                    short(dt)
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
    inputs.extend(a.speed.input_file());
    check_outputs(&[("--out", out.as_path())], &inputs)?;
    if !(a.highpass_wavelength.is_finite() && a.highpass_wavelength > 0.0) {
        return Err(CliError::input(format!(
            "--highpass-wavelength: must be finite and > 0 m, got {}",
            short(a.highpass_wavelength)
        )));
    }
    let file = TableFile::read(path)?;
    if file.is_set() {
        return run_set(a, &file);
    }
    if a.speed.speed_profile.is_some() {
        return Err(profile_needs_a_set(path));
    }
    let table = file.table(path)?;
    let (dt, v, n) = (table.dt_s(), table.speed_m_per_s(), table.n_loads());
    let (wheels, m) = wheels_and_measurements(a, n, dt)?;
    let config = EstimatorConfig::for_speed(v as f32, a.highpass_wavelength as f32);
    let run = run_estimator(
        &table,
        &wheels,
        config,
        &m.accel_m_per_s2,
        m.force_n.as_deref(),
    )
    .map_err(|e| run_error(e, a.highpass_wavelength, v, dt))?;
    let positions: Vec<f64> = table.load_positions_m().collect();
    write(a, &m, &positions, &|t| v * t, &run)?;
    summary(&wheels, &run, &m.times_s)?;
    crate::out!(
        "roughness band: wavelengths {:.2} cm .. {:.1} cm (4 steps of travel .. a third of the \
         high-pass wavelength {} m)",
        4.0 * v * dt * 100.0,
        a.highpass_wavelength / 3.0 * 100.0,
        a.highpass_wavelength
    );
    Ok(())
}

/// `estimate` on a table set along `--speed-profile`, one step per
/// measurement row (the profile's t = 0 at the first row).
fn run_set(a: &Args, file: &TableFile) -> Result<(), CliError> {
    let path = &a.table.table;
    if a.speed.speed_profile.is_none() {
        return Err(super::speed_run::profile_needed(path));
    }
    let (n, dt) = {
        let set = file.set(path)?;
        (set.n_loads(), set.dt_s())
    };
    let (wheels, m) = wheels_and_measurements(a, n, dt)?;
    let SetRun {
        set,
        profile,
        options,
        steps,
        head_note,
        ..
    } = open_set_run(file, path, &a.speed, RunLength::Steps(m.times_s.len()))?;
    // the speeds the run passes through, up to the end of its last step
    let (lo, hi) = profile.speed_range_m_per_s(steps as f64 * dt);
    let v_set_min = set.speeds_m_per_s().next().unwrap_or(lo);
    // The corner at the lowest speed keeps every wavelength below a third of
    // the high-pass wavelength in the band at every speed of the run; below
    // the set's lowest speed the run is a standstill, with no roughness to see.
    let v_corner = lo.max(v_set_min);
    let config = EstimatorConfig::for_speed(v_corner as f32, a.highpass_wavelength as f32);
    let run = run_estimator_along(
        &set,
        &wheels,
        config,
        (&profile, &options),
        &m.accel_m_per_s2,
        m.force_n.as_deref(),
    )
    .map_err(|e| run_error(e, a.highpass_wavelength, v_corner, dt))?;
    let positions: Vec<f64> = set
        .table(0)
        .map(|t| t.load_positions_m().collect())
        .ok_or_else(|| CliError::input(format!("{}: a table set of no table", path.display())))?;
    write(a, &m, &positions, &|t| profile.distance_m(t), &run)?;
    summary(&wheels, &run, &m.times_s)?;
    if hi < v_set_min {
        crate::out!(
            "roughness band: none held: the run stays below the set's lowest speed, {} m/s (a \
             standstill for the set)",
            short(v_set_min)
        );
    } else {
        crate::out!(
            "roughness band: wavelengths {:.2} cm .. {:.1} cm (4 steps of travel at {} m/s .. a \
             third of the high-pass wavelength {} m at {} m/s)",
            4.0 * hi * dt * 100.0,
            a.highpass_wavelength / 3.0 * 100.0,
            short(hi),
            a.highpass_wavelength,
            short(v_corner)
        );
    }
    if !a.progress.quiet {
        if lo < v_corner && hi >= v_set_min {
            eprintln!(
                "railgreen: note: below {} m/s (a standstill for the set) the band's long end \
                 shrinks with the speed, to none at a stop",
                short(v_corner)
            );
        }
        if let Some(note) = head_note {
            eprintln!("railgreen: note: {note}");
        }
    }
    Ok(())
}

/// The message of a failed run; a high-pass corner out of the estimator's
/// range names `--highpass-wavelength` (the corner is `speed / wavelength`,
/// at `speed` m/s, on a time step of `dt` s).
fn run_error(e: EstimateRunError, wavelength: f64, speed: f64, dt: f64) -> CliError {
    match e {
        EstimateRunError::Estimate {
            error:
                EstimateError::Config {
                    field: "highpass_hz",
                    requirement,
                },
            ..
        } => CliError::input(format!(
            "--highpass-wavelength {} m: the high-pass corner {} m/s / {} m = {} Hz {requirement} \
             (the Nyquist frequency is {} Hz): give a longer wavelength",
            short(wavelength),
            short(speed),
            short(wavelength),
            short(speed / wavelength),
            short(0.5 / dt)
        )),
        e => CliError::input(format!("estimate: {e}")),
    }
}

/// `--wheels` for `n` loads and `--measurements` at the time step `dt`,
/// the file's size checked against the limits before it is read.
fn wheels_and_measurements(
    a: &Args,
    n: usize,
    dt: f64,
) -> Result<(Vec<Wheel>, Measurements), CliError> {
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
    Ok((wheels, m))
}

/// The CSV of the run: wheel k at `positions[k] + distance_m(t - t0)`.
fn write(
    a: &Args,
    m: &Measurements,
    positions: &[f64],
    distance_m: &dyn Fn(f64) -> f64,
    run: &EstimateRun,
) -> Result<(), CliError> {
    let mut csv = Csv::new(&[
        "time_s",
        "wheel",
        "position_m",
        "contact_force_n",
        "rail_displacement_m",
        "roughness_m",
        "settled",
    ])?;
    let t0 = m.times_s[0];
    for (step, t) in m.times_s.iter().enumerate() {
        let x = distance_m(t - t0);
        for (k, a_k) in positions.iter().enumerate() {
            csv.row([
                format!("{t:e}"),
                k.to_string(),
                format!("{}", a_k + x),
                format!("{:e}", run.contact_force_n[step][k]),
                format!("{:e}", run.rail_m[step][k]),
                format!("{:e}", run.roughness_m[step][k]),
                u8::from(step >= run.settled_from_row).to_string(),
            ])?;
        }
    }
    csv.save(&a.output.out)
}

/// Per wheel: static load, the estimated force's mean and dynamic RMS, steps out of contact;
/// then the row from which the estimates are valid (`times_s` of the rows).
fn summary(wheels: &[Wheel], run: &EstimateRun, times_s: &[f64]) -> Result<(), CliError> {
    let steps = run.contact_force_n.len();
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
    let t0 = times_s.first().copied().unwrap_or(0.0);
    match times_s.get(run.settled_from_row) {
        Some(t) => crate::out!(
            "estimates valid from time_s = {} ({} s after the first measurement: the start-up; \
             column `settled`)",
            short(*t),
            short(t - t0)
        ),
        None => crate::out!(
            "estimates not valid in this run: the start-up takes {} measurements, the file has {} \
             (column `settled` is 0 throughout)",
            run.settled_from_row + 1,
            times_s.len()
        ),
    }
    Ok(())
}
