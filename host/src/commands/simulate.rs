//! `railgreen simulate`: run the table kernel with harmonic, constant or CSV loads.

use crate::CliError;
use crate::output::{Csv, check_outputs};
use crate::plot::{Axes, Series, line_plot};
use crate::table_file::TableFile;
use railgreen_core::Harmonic;
use railgreen_precompute::run::simulate::run_kernel;
use railgreen_precompute::run::speed::run_speed_kernel;

use super::speed_run::{SetRun, SpeedArgs, open_set_run, profile_needs_a_set};
use std::path::{Path, PathBuf};

/// Arguments of `simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// The table (.rgt), or a speed-scheduled table set (.rgs, from
    /// `precompute --speeds`) run along --speed-profile.
    #[arg(long)]
    table: PathBuf,
    #[command(flatten)]
    speed: SpeedArgs,
    /// With a table set: speeds below this (m/s) are a standstill (static
    /// response) instead of an error [default: only a speed of exactly 0].
    #[arg(long)]
    standstill_below: Option<f32>,
    /// Load history: `harmonic:freq=HZ,amp=N[,phase=RAD]`, `constant:N` or `csv:FILE`
    /// (linear between rows). Once for all loads or once per load.
    ///
    /// A CSV has a header row, the time column first, then either one load column
    /// (`time_s,load_n`: that history for every load it is given for) or one column
    /// per load of the table, matched by name (`time_s,load_0_n,load_1_n,..`, any
    /// order). Any other number of load columns is an error.
    #[arg(long, required = true)]
    load: Vec<String>,
    /// Simulated time, s.
    #[arg(long)]
    duration: f64,
    /// CSV output `time_s,position_m,load_index,load_n,displacement_m`.
    #[arg(long)]
    out: PathBuf,
    /// Optional PNG: displacement under each load against its position.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// A load history `P(t)` in newtons.
pub enum LoadSpec {
    /// `amp cos(2 pi freq t + phase)` (core's source, evaluated at any time).
    Harmonic(Harmonic),
    /// Constant, N.
    Constant(f64),
    /// Tabulated `(t, P)` pairs.
    Table(Vec<(f64, f64)>),
}

/// Largest load magnitude accepted, N (a wheel load is ~1e5 N).
pub const MAX_LOAD_N: f64 = 1e9;

impl LoadSpec {
    /// Largest `|P|` the history reaches, N.
    pub fn peak_n(&self) -> f64 {
        match self {
            LoadSpec::Harmonic(h) => h.amplitude_n.abs(),
            LoadSpec::Constant(v) => v.abs(),
            LoadSpec::Table(pts) => pts.iter().fold(0.0, |m, p| m.max(p.1.abs())),
        }
    }

    /// The load at time `t_s`.
    pub fn at(&self, t_s: f64) -> f64 {
        match self {
            LoadSpec::Harmonic(h) => h.load_at_time_n(t_s),
            LoadSpec::Constant(v) => *v,
            LoadSpec::Table(pts) => {
                let i = pts.partition_point(|p| p.0 <= t_s).clamp(1, pts.len() - 1);
                let (a, b) = (pts[i - 1], pts[i]);
                a.1 + (b.1 - a.1) * (t_s - a.0) / (b.0 - a.0)
            }
        }
    }
}

fn number(name: &str, text: &str) -> Result<f64, CliError> {
    let v: f64 = text
        .parse()
        .map_err(|_| CliError::input(format!("--load: `{name}={text}` is not a number")))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CliError::input(format!(
            "--load: `{name}` must be finite, got {v}"
        )))
    }
}

/// Parse the `--load` values into one spec per load (`n` loads).
///
/// A `csv:FILE` has a time column first and then either one load column (the
/// same history for every load it is given for) or one column per load,
/// matched by its header name `load_<i>_n` (in any order); any other number of
/// load columns is an error naming both counts.
pub fn parse_loads(specs: &[String], n: usize, duration: f64) -> Result<Vec<LoadSpec>, CliError> {
    if specs.len() != 1 && specs.len() != n {
        return Err(CliError::input(format!(
            "--load: give one spec for all loads or one per load ({n}), got {}",
            specs.len()
        )));
    }
    let mut files: std::collections::BTreeMap<&str, LoadCsv> = Default::default();
    let mut out = Vec::new();
    for k in 0..n {
        let spec = &specs[if specs.len() == 1 { 0 } else { k }];
        match spec.strip_prefix("csv:") {
            Some(file) => {
                if !files.contains_key(file) {
                    files.insert(file, LoadCsv::read(Path::new(file), duration)?);
                }
                out.push(files[file].history(k, n)?);
            }
            None => out.push(parse_one(spec)?),
        }
    }
    for (k, l) in out.iter().enumerate() {
        let peak = l.peak_n();
        if peak > MAX_LOAD_N {
            return Err(CliError::input(format!(
                "--load: load {k} reaches {peak:e} N, more than {MAX_LOAD_N:e} N: outside what a \
                 linear track model means (a wheel load is ~1e5 N)"
            )));
        }
    }
    Ok(out)
}

fn parse_one(spec: &str) -> Result<LoadSpec, CliError> {
    let (kind, rest) = spec.split_once(':').ok_or_else(|| {
        CliError::input(format!(
            "--load: `{spec}` is not harmonic:..., constant:N or csv:FILE"
        ))
    })?;
    match kind {
        "constant" => Ok(LoadSpec::Constant(number("constant", rest)?)),
        "harmonic" => {
            let (mut freq, mut amp, mut phase) = (None, 1.0, 0.0);
            for kv in rest.split(',') {
                let (k, v) = kv
                    .split_once('=')
                    .ok_or_else(|| CliError::input(format!("--load: `{kv}` is not key=value")))?;
                match k.trim() {
                    "freq" => freq = Some(number("freq", v.trim())?),
                    "amp" => amp = number("amp", v.trim())?,
                    "phase" => phase = number("phase", v.trim())?,
                    other => {
                        return Err(CliError::input(format!(
                            "--load: unknown harmonic key `{other}` (freq, amp, phase)"
                        )));
                    }
                }
            }
            let freq =
                freq.ok_or_else(|| CliError::input("--load: harmonic needs freq=HZ".into()))?;
            if freq < 0.0 {
                return Err(CliError::input(format!(
                    "--load: freq must be >= 0, got {freq}"
                )));
            }
            Ok(LoadSpec::Harmonic(Harmonic {
                amplitude_n: amp,
                frequency_hz: freq,
                phase_rad: phase,
            }))
        }
        _ => Err(CliError::input(format!("--load: unknown kind `{kind}`"))),
    }
}

/// A load CSV: the time column and every load column with its header name.
struct LoadCsv {
    path: PathBuf,
    times: Vec<f64>,
    columns: Vec<(String, Vec<f64>)>,
}

impl LoadCsv {
    fn read(path: &Path, duration: f64) -> Result<Self, CliError> {
        let bad = |msg: String| CliError::input(format!("{}: {msg}", path.display()));
        let mut r = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
        let header = r.headers().map_err(|e| bad(e.to_string()))?.clone();
        if header.len() < 2 {
            return Err(bad(format!(
                "needs a time column and at least one load column, header has {} column(s)",
                header.len()
            )));
        }
        let mut times = Vec::new();
        let mut columns: Vec<(String, Vec<f64>)> = header
            .iter()
            .skip(1)
            .map(|h| (h.trim().to_string(), Vec::new()))
            .collect();
        for (line, rec) in r.records().enumerate() {
            let row = line + 2;
            let rec = rec.map_err(|e| bad(e.to_string()))?;
            let field = |c: usize| -> Result<f64, CliError> {
                let text = rec
                    .get(c)
                    .ok_or_else(|| bad(format!("row {row}: missing column {}", c + 1)))?;
                let v: f64 = text
                    .trim()
                    .parse()
                    .map_err(|_| bad(format!("row {row}: `{text}` is not a number")))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(bad(format!("row {row}: {v} is not finite")))
                }
            };
            let t = field(0)?;
            if times.last().is_some_and(|&p| t <= p) {
                return Err(bad(format!("row {row}: time_s must increase")));
            }
            times.push(t);
            for (c, (_, col)) in columns.iter_mut().enumerate() {
                col.push(field(c + 1)?);
            }
        }
        match (times.first(), times.last()) {
            (Some(&a), Some(&b)) if times.len() >= 2 && a <= 0.0 && b >= duration => {}
            _ => {
                return Err(bad(format!(
                    "needs at least two rows covering 0 ..= {duration} s"
                )));
            }
        }
        Ok(LoadCsv {
            path: path.to_path_buf(),
            times,
            columns,
        })
    }

    /// The history of load `k` of `n`: the only load column, or the one named `load_<k>_n`.
    fn history(&self, k: usize, n: usize) -> Result<LoadSpec, CliError> {
        let names = || {
            self.columns
                .iter()
                .map(|(h, _)| format!("`{h}`"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let column = match self.columns.as_slice() {
            [(_, only)] => only,
            cols if cols.len() == n => {
                let want = format!("load_{k}_n");
                &cols
                    .iter()
                    .find(|(h, _)| *h == want)
                    .ok_or_else(|| {
                        CliError::input(format!(
                            "{}: no column `{want}` for load {k} (load columns {}); name the \
                             columns load_0_n .. load_{}_n, one per load",
                            self.path.display(),
                            names(),
                            n - 1
                        ))
                    })?
                    .1
            }
            cols => {
                return Err(CliError::input(format!(
                    "{}: {} load columns ({}) but the table has {n} load(s): give one load \
                     column (the same history for every load) or one column load_<i>_n per load",
                    self.path.display(),
                    cols.len(),
                    names()
                )));
            }
        };
        Ok(LoadSpec::Table(
            self.times
                .iter()
                .copied()
                .zip(column.iter().copied())
                .collect(),
        ))
    }
}

/// The first (step, load) whose value is not finite.
pub fn first_non_finite(w: &[Vec<f64>]) -> Option<(usize, usize)> {
    w.iter()
        .enumerate()
        .find_map(|(n, row)| row.iter().position(|v| !v.is_finite()).map(|k| (n, k)))
}

/// Steps that fit in `duration` with step `dt`, or an error naming the duration.
pub fn steps_for(duration: f64, dt: f64, rows_per_step: usize) -> Result<usize, CliError> {
    if !(duration.is_finite() && duration >= dt) {
        return Err(CliError::input(format!(
            "--duration: must be at least one time step ({dt:e} s), got {duration}"
        )));
    }
    let steps = (duration / dt).floor() + 1.0;
    // The kernel's step and one CSV row per load, all held until written.
    crate::limits::get().check(
        &format!("a run of {steps:.3e} steps"),
        railgreen_precompute::table::cost::time_run(steps, rows_per_step as f64, 2e-6),
        "shorten --duration",
    )?;
    Ok(steps as usize)
}

/// Run and write.
pub fn run(a: &Args) -> Result<(), CliError> {
    let mut outputs = vec![("--out", a.out.as_path())];
    outputs.extend(a.plot.as_deref().map(|p| ("--plot", p)));
    let mut inputs = vec![("--table", a.table.as_path())];
    inputs.extend(super::load_files(&a.load));
    inputs.extend(a.speed.input_file());
    check_outputs(&outputs, &inputs)?;
    let file = TableFile::read(&a.table)?;
    if file
        .bytes()
        .starts_with(&railgreen_core::table_set::SET_MAGIC)
    {
        return run_set(a, &file);
    }
    if a.speed.speed_profile.is_some() {
        return Err(profile_needs_a_set(&a.table));
    }
    let table = file.table(&a.table)?;
    let dt = table.dt_s();
    let steps = steps_for(a.duration, dt, table.n_loads())?;
    let loads = parse_loads(&a.load, table.n_loads(), a.duration)?;
    let run = run_kernel(&table, steps, None, &|k, n| loads[k].at(n as f64 * dt))
        .map_err(|e| CliError::input(e.to_string()))?;
    if let Some((n, k)) = first_non_finite(&run.w_m) {
        return Err(CliError::input(format!(
            "the displacement under load {k} at step {n} overflowed to {}: the table's weights \
             times these loads exceed the f32/f64 range (check the loads' magnitude)",
            run.w_m[n][k]
        )));
    }
    let positions: Vec<f64> = table.load_positions_m().collect();
    let v = table.speed_m_per_s();
    let mut csv = Csv::new(&[
        "time_s",
        "position_m",
        "load_index",
        "load_n",
        "displacement_m",
    ])?;
    for (n, (w, p)) in run.w_m.iter().zip(&run.p_n).enumerate() {
        let t = n as f64 * dt;
        for (k, (wk, pk)) in w.iter().zip(p).enumerate() {
            csv.row([
                format!("{t:e}"),
                format!("{}", positions[k] + v * t),
                k.to_string(),
                format!("{pk:e}"),
                format!("{wk:e}"),
            ])?;
        }
    }
    if let Some(p) = &a.plot {
        let series: Vec<Series> = (0..table.n_loads())
            .map(|k| Series {
                label: format!("under load {k} (a = {} m)", positions[k]),
                points: run
                    .w_m
                    .iter()
                    .enumerate()
                    .map(|(n, w)| (positions[k] + v * n as f64 * dt, w[k] * 1e9))
                    .collect(),
            })
            .collect();
        let axes = Axes {
            title: "Rail displacement under the loads (table kernel)",
            x_label: "load position, m",
            y_label: "displacement, nm",
            log_y: false,
        };
        line_plot(p, &axes, &series)?;
    }
    csv.save(&a.out)
}

/// `simulate` on a table set along a speed profile.
fn run_set(a: &Args, file: &TableFile) -> Result<(), CliError> {
    let SetRun {
        set,
        profile,
        options,
        steps,
        head_note,
    } = open_set_run(file, &a.table, &a.speed, a.standstill_below, a.duration)?;
    let dt = set.dt_s();
    let n = set.n_loads();
    let speeds: Vec<f64> = set.speeds_m_per_s().collect();
    let loads = parse_loads(&a.load, n, a.duration)?;
    if let Some(note) = head_note {
        eprintln!("railgreen: note: {note}");
    }
    let run = run_speed_kernel(&set, &options, &profile, steps, &|k, s| {
        loads[k].at(s as f64 * dt)
    })
    .map_err(|e| CliError::input(e.to_string()))?;
    if let Some((s, k)) = first_non_finite(&run.run.w_m) {
        return Err(CliError::input(format!(
            "the displacement under load {k} at step {s} overflowed: check the loads' magnitude"
        )));
    }
    if run.cold_steps > 0 {
        eprintln!(
            "railgreen: note: {} of {steps} steps used a table whose tail had not yet seen its whole \
             memory (the speed changed by a table step within the memory)",
            run.cold_steps
        );
    }
    let table0 = set
        .table(0)
        .ok_or_else(|| CliError::input("internal: empty set".into()))?;
    let positions: Vec<f64> = table0.load_positions_m().collect();
    let mut csv = Csv::new(&[
        "time_s",
        "position_m",
        "speed_m_per_s",
        "table_speed_m_per_s",
        "load_index",
        "load_n",
        "displacement_m",
    ])?;
    for (s, (w, p)) in run.run.w_m.iter().zip(&run.run.p_n).enumerate() {
        let t = s as f64 * dt;
        let (x, v) = (profile.distance_m(t), profile.speed_m_per_s(t));
        let table_v = speeds.get(run.table_index[s]).copied().unwrap_or(f64::NAN);
        for (k, (wk, pk)) in w.iter().zip(p).enumerate() {
            csv.row([
                format!("{t:e}"),
                format!("{}", positions[k] + x),
                format!("{v}"),
                format!("{table_v}"),
                k.to_string(),
                format!("{pk:e}"),
                format!("{wk:e}"),
            ])?;
        }
    }
    if let Some(p) = &a.plot {
        let series: Vec<Series> = (0..n)
            .map(|k| Series {
                label: format!("under load {k} (a = {} m)", positions[k]),
                points: run
                    .run
                    .w_m
                    .iter()
                    .enumerate()
                    .map(|(s, w)| (positions[k] + profile.distance_m(s as f64 * dt), w[k] * 1e9))
                    .collect(),
            })
            .collect();
        let axes = Axes {
            title: "Rail displacement under the loads (speed-scheduled kernel)",
            x_label: "load position, m",
            y_label: "displacement, nm",
            log_y: false,
        };
        line_plot(p, &axes, &series)?;
    }
    csv.save(&a.out)
}
