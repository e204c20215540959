//! `railgreen simulate`: run the table kernel with harmonic, constant or CSV loads.

use crate::CliError;
use crate::output::{Csv, check_outputs};
use crate::plot::{Axes, Series, line_plot};
use crate::table_file::TableFile;
use railgreen_precompute::simulate::run_kernel;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Arguments of `simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// The table (.rgt).
    #[arg(long)]
    table: PathBuf,
    /// Load history: `harmonic:freq=HZ,amp=N[,phase=RAD]`, `constant:N` or `csv:FILE`
    /// (columns `time_s,load_0_n[,load_1_n,..]`, linear between rows). Once for all loads or once per load.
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
    /// `amp cos(2 pi freq t + phase)`.
    Harmonic {
        /// Hz.
        freq: f64,
        /// N.
        amp: f64,
        /// rad.
        phase: f64,
    },
    /// Constant, N.
    Constant(f64),
    /// Tabulated `(t, P)` pairs.
    Table(Vec<(f64, f64)>),
}

impl LoadSpec {
    /// The load at time `t_s`.
    pub fn at(&self, t_s: f64) -> f64 {
        match self {
            LoadSpec::Harmonic { freq, amp, phase } => {
                amp * ((2.0 * PI * freq * t_s) % (2.0 * PI) + phase).cos()
            }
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

/// Parse the `--load` values into one spec per load.
pub fn parse_loads(specs: &[String], n: usize, duration: f64) -> Result<Vec<LoadSpec>, CliError> {
    if specs.len() != 1 && specs.len() != n {
        return Err(CliError::input(format!(
            "--load: give one spec for all loads or one per load ({n}), got {}",
            specs.len()
        )));
    }
    let mut out = Vec::new();
    for k in 0..n {
        let spec = &specs[if specs.len() == 1 { 0 } else { k }];
        out.push(parse_one(
            spec,
            if specs.len() == 1 { 0 } else { k },
            duration,
        )?);
    }
    Ok(out)
}

fn parse_one(spec: &str, column: usize, duration: f64) -> Result<LoadSpec, CliError> {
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
            Ok(LoadSpec::Harmonic { freq, amp, phase })
        }
        "csv" => read_csv(Path::new(rest), column, duration),
        _ => Err(CliError::input(format!("--load: unknown kind `{kind}`"))),
    }
}

fn read_csv(path: &Path, column: usize, duration: f64) -> Result<LoadSpec, CliError> {
    let mut r = csv::Reader::from_path(path)
        .map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
    let mut pts = Vec::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
        let field = |c: usize| -> Result<f64, CliError> {
            let text = rec.get(c).ok_or_else(|| {
                CliError::input(format!(
                    "{}: row {}: missing column {}",
                    path.display(),
                    line + 2,
                    c + 1
                ))
            })?;
            let v: f64 = text.trim().parse().map_err(|_| {
                CliError::input(format!(
                    "{}: row {}: `{text}` is not a number",
                    path.display(),
                    line + 2
                ))
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(CliError::input(format!(
                    "{}: row {}: {v} is not finite",
                    path.display(),
                    line + 2
                )))
            }
        };
        let t = field(0)?;
        if pts.last().is_some_and(|p: &(f64, f64)| t <= p.0) {
            return Err(CliError::input(format!(
                "{}: row {}: time_s must increase",
                path.display(),
                line + 2
            )));
        }
        pts.push((t, field(column + 1)?));
    }
    match (pts.first(), pts.last()) {
        (Some(a), Some(b)) if pts.len() >= 2 && a.0 <= 0.0 && b.0 >= duration => {
            Ok(LoadSpec::Table(pts))
        }
        _ => Err(CliError::input(format!(
            "{}: needs at least two rows covering 0 ..= {duration} s",
            path.display()
        ))),
    }
}

/// Steps that fit in `duration` with step `dt`, or an error naming the duration.
pub fn steps_for(duration: f64, dt: f64) -> Result<usize, CliError> {
    if !(duration.is_finite() && duration >= dt) {
        return Err(CliError::input(format!(
            "--duration: must be at least one time step ({dt:e} s), got {duration}"
        )));
    }
    let steps = (duration / dt).floor() as usize + 1;
    if steps > 50_000_000 {
        return Err(CliError::input(format!(
            "--duration: {steps} steps is too many"
        )));
    }
    Ok(steps)
}

/// Run and write.
pub fn run(a: &Args) -> Result<(), CliError> {
    let mut outputs = vec![("--out", a.out.as_path())];
    outputs.extend(a.plot.as_deref().map(|p| ("--plot", p)));
    let mut inputs = vec![("--table", a.table.as_path())];
    inputs.extend(super::load_files(&a.load));
    check_outputs(&outputs, &inputs)?;
    let file = TableFile::read(&a.table)?;
    let table = file.table(&a.table)?;
    let dt = table.dt_s();
    let steps = steps_for(a.duration, dt)?;
    let loads = parse_loads(&a.load, table.n_loads(), a.duration)?;
    let run = run_kernel(&table, steps, None, &|k, n| loads[k].at(n as f64 * dt))
        .map_err(|e| CliError::input(e.to_string()))?;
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
