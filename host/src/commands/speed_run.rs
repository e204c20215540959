//! The flags and set-up of a run on a table set along a speed profile (`simulate`, `interact`).

use crate::CliError;
use crate::table_file::TableFile;
use railgreen_core::{Kernel, SpeedBlend, TableSet};
use railgreen_precompute::run::speed::{SpeedOptions, SpeedProfile};
use std::path::Path;

use super::simulate::steps_for;

/// The flags of a run along a speed profile (flattened into `simulate` and `interact`).
#[derive(clap::Args)]
pub struct SpeedArgs {
    /// Speed history of a table set's run: `ramp:from=V0,to=V1,accel=A`
    /// (m/s, m/s, m/s²) or `csv:FILE` with columns `time_s,speed_m_per_s`
    /// (linear between rows, constant after the last).
    #[arg(long)]
    pub speed_profile: Option<String>,
    /// How a table set's kernel takes the output from the two tables around
    /// the current speed: `interpolated` (linear in speed, about the cost of
    /// a constant-speed step) or `nearest` (the nearer table; the cheapest).
    #[arg(long, default_value = "interpolated")]
    pub blend: String,
    /// With `--blend interpolated`: the longest period (ms) of a full
    /// re-blend of the head cache at the current speed [default: 60]. A
    /// shorter one follows a steeper change of speed and costs more per step
    /// (about P·N·N·H·dt/T weights, each step's within one row).
    #[arg(long)]
    pub head_refresh_ms: Option<f64>,
    /// With `--blend nearest`: the share (0..1) of a table's memory that its
    /// tail, entering the bracket with no history, runs before it is used
    /// [default: 1, the exact tail]. A smaller share uses an entering table
    /// sooner on steep ramps; `interpolated` blends an entering table at
    /// once and needs none.
    #[arg(long)]
    pub tail_warmup: Option<f32>,
    /// With `--blend interpolated`: the frequency (Hz) at or below which
    /// the tails' modes are blended in speed from both tables [default:
    /// 1500]; the modes above it come from one table. 0 blends none; the
    /// Nyquist frequency or more blends all.
    #[arg(long)]
    pub tail_split_hz: Option<f32>,
}

impl SpeedArgs {
    /// The `--speed-profile` CSV, if any, as an input file (outputs must not overwrite it).
    pub fn input_file(&self) -> Option<(&'static str, &Path)> {
        let spec = self.speed_profile.as_deref()?;
        spec.strip_prefix("csv:")
            .map(|f| ("--speed-profile", Path::new(f)))
    }

    /// `--blend`, `--head-refresh-ms` (in s) and `--tail-warmup` as the
    /// run's options, with `standstill_below` (m/s); the refresh only with
    /// cached heads, a finite period of at least one time step `dt_s`; the
    /// warm-up a share in 0..=1.
    pub fn options(
        &self,
        dt_s: f64,
        standstill_below: Option<f32>,
    ) -> Result<SpeedOptions, CliError> {
        let blend = parse_blend(&self.blend)?;
        let head_refresh_s = match self.head_refresh_ms {
            None => None,
            Some(_) if !blend.uses_head_cache() => {
                return Err(CliError::input(format!(
                    "--head-refresh-ms: only for --blend interpolated (the blend is `{}`)",
                    self.blend
                )));
            }
            Some(ms) => {
                let dt_ms = dt_s * 1e3;
                if !(ms.is_finite() && ms >= dt_ms * (1.0 - 1e-9)) {
                    return Err(CliError::input(format!(
                        "--head-refresh-ms {ms}: expected a period of at least one time step of \
                         the set ({dt_ms:.6} ms)"
                    )));
                }
                Some(ms * 1e-3)
            }
        };
        if let Some(f) = self.tail_warmup {
            if blend != SpeedBlend::Nearest {
                return Err(CliError::input(format!(
                    "--tail-warmup: only for --blend nearest (the blend is `{}`)",
                    self.blend
                )));
            }
            if !(0.0..=1.0).contains(&f) {
                return Err(CliError::input(format!(
                    "--tail-warmup {f}: expected a share of the memory from 0 to 1"
                )));
            }
        }
        if let Some(f) = self.tail_split_hz {
            if blend != SpeedBlend::Interpolated {
                return Err(CliError::input(format!(
                    "--tail-split-hz: only for --blend interpolated (the blend is `{}`)",
                    self.blend
                )));
            }
            if !(f.is_finite() && f >= 0.0) {
                return Err(CliError::input(format!(
                    "--tail-split-hz {f}: expected a frequency of 0 Hz or more"
                )));
            }
        }
        Ok(SpeedOptions {
            head_refresh_s,
            standstill_below_m_per_s: standstill_below,
            tail_warmup: self.tail_warmup,
            tail_split_hz: self.tail_split_hz,
            ..SpeedOptions::new(blend)
        })
    }
}

/// Parses `--speed-profile`: `ramp:from=V0,to=V1,accel=A` or `csv:FILE` (`time_s,speed_m_per_s`).
pub fn parse_speed_profile(spec: &str) -> Result<SpeedProfile, CliError> {
    let bad = |m: String| CliError::input(format!("--speed-profile {spec}: {m}"));
    let profile = if let Some(args) = spec.strip_prefix("ramp:") {
        let (mut from, mut to, mut accel) = (None, None, None);
        for kv in args.split(',') {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| bad(format!("`{kv}` is not KEY=VALUE")))?;
            let v: f64 = v
                .trim()
                .parse()
                .map_err(|_| bad(format!("`{v}` is not a number")))?;
            match k.trim() {
                "from" => from = Some(v),
                "to" => to = Some(v),
                "accel" => accel = Some(v),
                other => return Err(bad(format!("unknown key `{other}` (from, to, accel)"))),
            }
        }
        match (from, to, accel) {
            (Some(from), Some(to), Some(accel)) => SpeedProfile::Ramp { from, to, accel },
            _ => return Err(bad("a ramp needs from=, to= and accel=".into())),
        }
    } else if let Some(file) = spec.strip_prefix("csv:") {
        let path = Path::new(file);
        let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
        let headers = reader.headers().map_err(|e| bad(e.to_string()))?.clone();
        let names: Vec<&str> = headers.iter().map(str::trim).collect();
        if names != ["time_s", "speed_m_per_s"] {
            return Err(bad(format!(
                "the header must be `time_s,speed_m_per_s`, got `{}`",
                names.join(",")
            )));
        }
        let mut points = Vec::new();
        for (j, record) in reader.records().enumerate() {
            let record = record.map_err(|e| bad(e.to_string()))?;
            let value = |c: usize| -> Result<f64, CliError> {
                record
                    .get(c)
                    .and_then(|x| x.trim().parse().ok())
                    .ok_or_else(|| bad(format!("row {}: column {} is not a number", j + 2, c + 1)))
            };
            points.push((value(0)?, value(1)?));
            if points.len() > 10_000_000 {
                return Err(bad("more than 10 million rows".into()));
            }
        }
        SpeedProfile::Points(points)
    } else {
        return Err(bad("give `ramp:from=V0,to=V1,accel=A` or `csv:FILE`".into()));
    };
    profile.validate().map_err(bad)?;
    Ok(profile)
}

/// The `--blend` name of `blend`.
pub fn blend_name(blend: SpeedBlend) -> &'static str {
    match blend {
        SpeedBlend::Interpolated => "interpolated",
        SpeedBlend::Nearest => "nearest",
        // the tests' reference, or a blend added to core but not to `--blend`
        _ => "(unnamed)",
    }
}

/// Parses `--blend`.
pub fn parse_blend(text: &str) -> Result<SpeedBlend, CliError> {
    match text {
        "interpolated" => Ok(SpeedBlend::Interpolated),
        "nearest" => Ok(SpeedBlend::Nearest),
        other => Err(CliError::input(format!(
            "--blend: `{other}` is not `interpolated` or `nearest`"
        ))),
    }
}

/// The refusal of `--speed-profile` on the single-speed table at `path`.
pub fn profile_needs_a_set(path: &Path) -> CliError {
    CliError::input(format!(
        "--speed-profile: {} is a single-speed table; a speed profile needs a table set \
         (.rgs, from `railgreen precompute --speeds`)",
        path.display()
    ))
}

/// A table set, the speed profile of its run (checked to stay within the
/// set's speeds), how its output is taken from the tables, and its step count.
pub struct SetRun<'a> {
    /// The set.
    pub set: TableSet<'a>,
    /// The speed history.
    pub profile: SpeedProfile,
    /// Blend, head refresh and standstill speed of the schedule.
    pub options: SpeedOptions,
    /// Steps of the run.
    pub steps: usize,
    /// What the run's head cache (`--blend interpolated`) does (for the user), if it has one.
    pub head_note: Option<String>,
}

/// Opens the table set in `file` (read from `path`) for a run of `duration`
/// s along `--speed-profile` (required) with `--blend` and
/// `--head-refresh-ms`; speeds below `standstill_below` (m/s) may leave the
/// set's range. Errors name the flag.
pub fn open_set_run<'a>(
    file: &'a TableFile,
    path: &Path,
    flags: &SpeedArgs,
    standstill_below: Option<f32>,
    duration: f64,
) -> Result<SetRun<'a>, CliError> {
    let set = TableSet::from_bytes(file.bytes()).map_err(|e| {
        CliError::input(format!(
            "{}: not a valid railgreen table set: {e}",
            path.display()
        ))
    })?;
    let spec = flags.speed_profile.as_deref().ok_or_else(|| {
        CliError::input(format!(
            "{} is a table set: give --speed-profile (ramp:from=V0,to=V1,accel=A or csv:FILE)",
            path.display()
        ))
    })?;
    let profile = parse_speed_profile(spec)?;
    let dt = set.dt_s();
    let options = flags.options(dt, standstill_below)?;
    let steps = steps_for(duration, dt, set.n_loads())?;
    let (lo, hi) = profile.speed_range_m_per_s(steps as f64 * dt);
    let speeds: Vec<f64> = set.speeds_m_per_s().collect();
    let (v_min, v_max) = (speeds[0], speeds[speeds.len() - 1]);
    let standstill = standstill_below.map_or(0.0, f64::from);
    if hi > v_max * (1.0 + 1e-5) || (lo < v_min * (1.0 - 1e-5) && lo > standstill) {
        return Err(CliError::input(format!(
            "--speed-profile reaches {lo}..{hi} m/s, outside the set's {v_min}..{v_max} m/s \
             (build the set over the whole range, or set --standstill-below for the crawl)"
        )));
    }
    let head_note = head_note(&set, &options)?;
    Ok(SetRun {
        set,
        profile,
        options,
        steps,
        head_note,
    })
}

/// For `--blend interpolated`: the head cache's size, the
/// weights re-blended a step and the period of a full re-blend that gives
/// (steps of dt).
fn head_note(set: &TableSet<'_>, options: &SpeedOptions) -> Result<Option<String>, CliError> {
    if !options.blend.uses_head_cache() {
        return Ok(None);
    }
    let kernels: Vec<Kernel<'_>> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    let schedule = options
        .schedule(&kernels)
        .map_err(|e| CliError::input(format!("table set: {e}")))?;
    let (len, chunk) = (schedule.head_cache_len(), schedule.head_weights_per_step());
    let period_ms = schedule.head_refresh_steps() as f64 * set.dt_s() * 1e3;
    Ok(Some(format!(
        "{}: head cache of {len} weights, {chunk} re-blended a step: in full every \
         {period_ms:.3} ms",
        blend_name(options.blend)
    )))
}
