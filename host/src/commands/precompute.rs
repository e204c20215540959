//! `railgreen precompute`: build the Green's-matrix table of a scenario and write it atomically.

use super::{load_track, parse_list, track_file};
use crate::CliError;
use crate::output::{check_outputs, write_atomic};
use indicatif::{ProgressBar, ProgressStyle};
use railgreen_precompute::Track;
use railgreen_precompute::table::build::{BuildReport, build_table_within};
use railgreen_precompute::table::scenario::{Scenario, Storage, TailKind};
use railgreen_precompute::table::set::{
    LOAD_BAND_HZ, PairError, encode_table_set, parse_speeds, random_load_speed_errors, speed_errors,
};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Scenario flags shared by the commands that build tables.
#[derive(clap::Args, Clone)]
pub struct ScenarioArgs {
    /// Scenario TOML file (instead of the flags below).
    #[arg(long, conflicts_with_all = ["speed", "loads", "dt"])]
    pub scenario: Option<PathBuf>,
    /// Speed V, m/s.
    #[arg(long)]
    pub speed: Option<f64>,
    /// Initial load positions a_i, m, comma separated.
    #[arg(long)]
    pub loads: Option<String>,
    /// Time step, s (default: 1 / (--samples-per-period x --frequency); not together with --samples-per-period).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Reference frequency, Hz (sets dt with --samples-per-period; accuracy is measured there)
    /// [default: 1067, or the scenario file's `frequency_hz`, else the pinned-pinned frequency].
    #[arg(long)]
    pub frequency: Option<f64>,
    /// Steps per period of --frequency [default: 32, or the scenario file's].
    #[arg(long)]
    pub samples_per_period: Option<f64>,
    /// Accuracy target (relative) for the memory length and the phase count
    /// [default: 1e-3, or the scenario file's].
    #[arg(long)]
    pub accuracy: Option<f64>,
    /// Stored phases per bay [default: the fewest (4, 8, .. 256) that reach --accuracy].
    #[arg(long)]
    pub phases: Option<usize>,
    /// Memory length T, s [default: the shortest that reaches --accuracy, at most 1 s].
    #[arg(long)]
    pub memory: Option<f64>,
    /// Storage precision: f32 or i16 [default: f32, or the scenario file's].
    #[arg(long)]
    pub storage: Option<String>,
    /// Green's-function receiver points per bay [default: 64, or the scenario file's].
    #[arg(long)]
    pub points_per_bay: Option<usize>,
    /// Memory beyond the full-rate head: `modal` (recursive tail, default) or `none` (all lags at full rate).
    #[arg(long)]
    pub tail: Option<String>,
}

impl ScenarioArgs {
    /// The files the scenario is read from (with the `--track` spec): `(flag, path)`.
    pub fn inputs<'a>(&'a self, track: &'a str) -> Vec<(&'static str, &'a Path)> {
        let mut v: Vec<_> = track_file(track).into_iter().collect();
        v.extend(self.scenario.as_deref().map(|p| ("--scenario", p)));
        v
    }

    /// The scenario from the file or the flags; flags override file values where both are given.
    pub fn scenario(&self, track: &Track) -> Result<Scenario, CliError> {
        let d = track.support.d;
        if let (Some(dt), Some(n)) = (self.dt, self.samples_per_period) {
            return Err(CliError::input(format!(
                "--dt {dt} and --samples-per-period {n} both set the time step \
                 (dt = 1 / (samples per period x frequency)): give one of them"
            )));
        }
        let mut s = match &self.scenario {
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|e| CliError::io(path, e))?;
                Scenario::from_toml_str(&text, d)
                    .map_err(|e| CliError::input(format!("{}: {e}", path.display())))?
            }
            None => {
                let speed = self.speed.ok_or_else(|| {
                    CliError::input("give --scenario FILE or --speed, --loads and --dt".into())
                })?;
                let loads = parse_list(
                    "loads",
                    self.loads.as_deref().ok_or_else(|| {
                        CliError::input("--loads: missing (e.g. --loads 0,1.8)".into())
                    })?,
                )?;
                let mut s = Scenario::paper(speed);
                s.load_positions_m = loads;
                if self.dt.is_some() {
                    s.samples_per_period = None;
                }
                s.dt_s = self.dt;
                s
            }
        };
        if let Some(f) = self.frequency {
            s.frequency_hz = Some(f);
        }
        if let Some(n) = self.samples_per_period {
            s.samples_per_period = Some(n);
            s.dt_s = None;
        }
        if let Some(a) = self.accuracy {
            s.accuracy = a;
        }
        if self.phases.is_some() {
            s.phases = self.phases;
        }
        if self.memory.is_some() {
            s.memory_s = self.memory;
        }
        if let Some(t) = &self.tail {
            s.tail = match t.as_str() {
                "modal" => TailKind::Modal,
                "none" => TailKind::None,
                other => {
                    return Err(CliError::input(format!(
                        "--tail: expected modal or none, got {other:?}"
                    )));
                }
            };
        }
        if let Some(p) = self.points_per_bay {
            s.points_per_bay = p;
        }
        if let Some(st) = &self.storage {
            s.storage = match st.as_str() {
                "f32" => Storage::F32,
                "i16" => Storage::I16,
                _ => {
                    return Err(CliError::input(format!(
                        "--storage: `{st}` is not f32 or i16"
                    )));
                }
            };
        }
        let from_file = self.scenario.as_deref();
        let warnings = s.validate_for(track).map_err(|e| match from_file {
            Some(path) => CliError::input(format!("{}: {e}", path.display())),
            None => CliError::input(flag_names(&e)),
        })?;
        for w in warnings {
            let w = match from_file {
                Some(_) => w,
                None => flag_names_in(&w),
            };
            eprintln!("railgreen: warning: {w}");
        }
        Ok(s)
    }
}

/// Scenario keys and the flags that set them.
const FLAGS: [(&str, &str); 10] = [
    ("speed", "--speed"),
    ("loads", "--loads"),
    ("dt", "--dt"),
    ("samples_per_period", "--samples-per-period"),
    ("frequency_hz", "--frequency"),
    ("accuracy", "--accuracy"),
    ("phases", "--phases"),
    ("memory", "--memory"),
    ("storage", "--storage"),
    ("points_per_bay", "--points-per-bay"),
];

/// `text` with every scenario key quoted in backticks (`` `dt` ``) named as its flag.
fn flag_names_in(text: &str) -> String {
    FLAGS.iter().fold(text.to_string(), |t, (key, flag)| {
        t.replace(&format!("`{key}`"), &format!("`{flag}`"))
    })
}

/// A scenario error when the scenario came from the flags: named by the flag.
fn flag_names(e: &railgreen_precompute::ConfigError) -> String {
    let field = e.field.split('[').next().unwrap_or_default();
    let flag = FLAGS
        .iter()
        .find(|(key, _)| *key == field)
        .map_or(e.field.as_str(), |(_, flag)| flag);
    let message = flag_names_in(&e.message);
    if flag.is_empty() {
        message
    } else {
        format!("{flag}: {message}")
    }
}

/// Arguments of `precompute`.
#[derive(clap::Args)]
pub struct Args {
    /// Built-in preset (paper, pad-sleeper-ballast, one-layer) or a TOML file.
    #[arg(long, default_value = "paper")]
    track: String,
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Batch file of many scenarios (`[defaults]`, `[[scenario]]`, `[sweep]`;
    /// README): builds one table per scenario into the folder --out, with an
    /// `index.json`, all or none; `--track` is the default track of its scenarios.
    #[arg(long, conflicts_with_all = [
        "scenario", "speed", "loads", "dt", "frequency", "samples_per_period", "accuracy",
        "phases", "memory", "storage", "points_per_bay", "tail",
    ])]
    batch: Option<PathBuf>,
    /// Build a speed-scheduled table set (.rgs) of the scenario at these
    /// speeds (m/s): `MIN:MAX:STEP` or a list `10,20,30`. The report gives,
    /// for every neighbouring pair, how much the responses differ and the
    /// estimated error of the kernel's nearest and linear outputs midway.
    #[arg(long, conflicts_with_all = ["speed", "batch"])]
    speeds: Option<String>,
    /// Output table file (.rgt), written atomically; with --batch, the output
    /// folder; with --speeds, the table set (.rgs).
    #[arg(long)]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Build a table with a progress bar on a terminal; returns its bytes and report.
pub fn build_with_progress(
    track: &Track,
    scenario: &Scenario,
    quiet: bool,
) -> Result<(Vec<u8>, BuildReport), CliError> {
    let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
        let b = ProgressBar::new(1);
        b.set_style(
            ProgressStyle::with_template("{msg:32} [{bar:40}] {pos}/{len} sources")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    });
    let bar = Mutex::new(bar);
    let progress = |stage: &str, done: usize, total: usize| {
        if let Ok(guard) = bar.lock() {
            if let Some(b) = guard.as_ref() {
                b.set_message(stage.to_string());
                b.set_length(total as u64);
                b.set_position(done as u64);
            }
        }
    };
    let result = build_table_within(track, scenario, &crate::limits::get(), &progress);
    if let Ok(Some(b)) = bar.into_inner() {
        b.finish_and_clear();
    }
    let (bytes, report) = result?;
    if let Some(w) = accuracy_warning(scenario, &report) {
        eprintln!("railgreen: warning: {w}");
    }
    Ok((bytes, report))
}

/// The warning for a table whose estimated error is above the accuracy asked for, and why.
pub fn accuracy_warning(scenario: &Scenario, report: &BuildReport) -> Option<String> {
    (report.estimated_error > scenario.accuracy).then(|| {
        format!(
            "the table's estimated error {:.2e} is above the accuracy asked for, {:.2e} ({}): \
             it is stored and reported as it is",
            report.estimated_error,
            scenario.accuracy,
            match (scenario.memory_s, scenario.phases) {
                (Some(_), _) | (_, Some(_)) =>
                    "a given --memory or --phases sets it; leave them out to choose them from --accuracy",
                _ => "the phase count or the memory reached its cap (256 phases, 1 s)",
            }
        )
    })
}

/// Build and write.
pub fn run(a: &Args) -> Result<(), CliError> {
    if let Some(batch) = &a.batch {
        return super::batch::run(batch, &a.track, &a.out, a.quiet);
    }
    check_outputs(&[("--out", &a.out)], &a.scenario.inputs(&a.track))?;
    let track = load_track(&a.track)?;
    if let Some(speeds) = &a.speeds {
        return run_set(a, &track, speeds);
    }
    let scenario = a.scenario.scenario(&track)?;
    let (bytes, report) = build_with_progress(&track, &scenario, a.quiet)?;
    write_atomic(&a.out, &bytes)?;
    crate::out!("{}: {report}", a.out.display());
    Ok(())
}

/// `--speeds`: one table per speed, assembled into a set, with the speed-step report.
fn run_set(a: &Args, track: &Track, speeds: &str) -> Result<(), CliError> {
    let speeds = parse_speeds(speeds).map_err(|e| CliError::input(format!("--speeds: {e}")))?;
    let mut flags = a.scenario.clone();
    if flags.scenario.is_none() {
        flags.speed = speeds.first().copied();
    }
    let base = flags.scenario(track)?;
    let mut tables = Vec::with_capacity(speeds.len());
    let mut worst_table = 0.0f64;
    for &v in &speeds {
        let mut scenario = base.clone();
        scenario.speed_m_per_s = v;
        let (bytes, report) = build_with_progress(track, &scenario, a.quiet)
            .map_err(|e| CliError::input(format!("speed {v} m/s: {e}")))?;
        if !a.quiet {
            eprintln!("railgreen: {v} m/s: {report}");
        }
        worst_table = worst_table.max(report.estimated_error);
        tables.push(bytes);
    }
    let set_bytes = encode_table_set(&tables).map_err(|e| CliError::input(e.to_string()))?;
    let aligned = railgreen_precompute::run::simulate::AlignedBytes::new(&set_bytes);
    let set = railgreen_core::TableSet::from_bytes(aligned.bytes())
        .map_err(|e| CliError::input(format!("internal: the set does not read back: {e}")))?;
    let frequency = base.reference_frequency_hz(track);
    let pairs = speed_errors(&set, frequency);
    let band_pairs = random_load_speed_errors(&set);
    write_atomic(&a.out, &set_bytes)?;
    crate::out!(
        "{}: {} speeds {:?} m/s, {} bytes, worst table error {worst_table:.2e}",
        a.out.display(),
        speeds.len(),
        speeds,
        set_bytes.len()
    );
    let harmonic =
        format!("responses at {frequency:.0} Hz of neighbouring tables, equal loads in phase");
    crate::out!("{}", speed_report(&pairs, &harmonic, base.accuracy));
    let broadband = format!(
        "independent random loads at every wheel, {:.0}–{:.0} Hz",
        LOAD_BAND_HZ.0, LOAD_BAND_HZ.1
    );
    crate::out!("{}", speed_report(&band_pairs, &broadband, base.accuracy));
    Ok(())
}

/// The speed-step report of a set for the loads `loads` describes: one line
/// per neighbouring pair, and whether the step fits the accuracy.
pub fn speed_report(pairs: &[PairError], loads: &str, accuracy: f64) -> String {
    let mut text = format!(
        "speed steps ({loads}; error of the kernel midway between them, on top of each table's own):"
    );
    for p in pairs {
        text += &format!(
            "\n  {:>6.2}..{:<6.2} m/s: differ {:.2e} (head {:.2e}, tail {:.2e}; static {:.2e}); nearest {:.2e}, interpolated {:.2e}",
            p.speeds_m_per_s.0,
            p.speeds_m_per_s.1,
            p.harmonic_difference,
            p.head_difference,
            p.tail_difference,
            p.static_difference,
            p.nearest,
            p.interpolated
        );
    }
    let worst = |f: fn(&PairError) -> f64| pairs.iter().map(f).fold(0.0, f64::max);
    let (nearest, linear) = (worst(|p| p.nearest), worst(|p| p.linear));
    let step = pairs
        .iter()
        .map(|p| p.speeds_m_per_s.1 - p.speeds_m_per_s.0)
        .fold(0.0, f64::max);
    if !pairs.is_empty() {
        // nearest error ∝ step: the step that would meet the accuracy
        let nearest_step = if nearest > 0.0 {
            step * accuracy / nearest
        } else {
            f64::INFINITY
        };
        // interpolated: the high modes' whole difference a grows ∝ step,
        // the linear part b ∝ step², the nearer-phase part c not at all:
        // the step ratio x with c + a·x + b·x² = accuracy (none if c alone
        // exceeds it)
        let (a, c) = (
            worst(|p| p.interpolated - p.linear - p.low_phase),
            worst(|p| p.low_phase),
        );
        let target = accuracy - c;
        let x = match (target > 0.0, a > 0.0, linear > 0.0) {
            (false, _, _) => 0.0,
            (true, _, true) => (-a + (a * a + 4.0 * linear * target).sqrt()) / (2.0 * linear),
            (true, true, false) => target / a,
            (true, false, false) => f64::INFINITY,
        };
        let interpolated = worst(|p| p.interpolated);
        let interpolated_step = step * x;
        text += &format!(
            "\n  worst: nearest {nearest:.2e}, interpolated {interpolated:.2e} at steps ≤ {step:.2} m/s; \
             for --accuracy {accuracy:.0e} the step should be ≤ {nearest_step:.2} m/s (nearest) \
             or ≤ {interpolated_step:.2} m/s (interpolated)"
        );
    }
    text
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;

    /// A pair at a 10 m/s step whose errors are given.
    fn pair(nearest: f64, linear: f64, tail: f64) -> PairError {
        PairError {
            speeds_m_per_s: (20.0, 30.0),
            harmonic_difference: 2.0 * nearest,
            head_difference: 0.0,
            tail_difference: tail,
            static_difference: 0.0,
            nearest,
            linear,
            high_tail_difference: 0.25 * tail,
            low_phase: 0.0,
            interpolated: linear + 0.25 * tail,
        }
    }

    /// The suggested steps: nearest ∝ step, interpolated the root of
    /// c + a·x + b·x² = accuracy (x the step ratio).
    #[test]
    fn the_report_scales_each_output_by_its_own_law() {
        // nearest 2e-2 → 5 m/s; interpolated: a = 3e-3 (the high modes'
        // difference), b = 4e-3: x = 1.25
        let text = speed_report(&[pair(2e-2, 4e-3, 1.2e-2)], "1067 Hz", 1e-2);
        assert!(text.contains("≤ 5.00 m/s (nearest)"), "{text}");
        assert!(text.contains("≤ 12.50 m/s (interpolated)"), "{text}");
        // no curvature (two speeds): interpolated ∝ step
        let text = speed_report(&[pair(2e-2, 0.0, 1e-2)], "1067 Hz", 1e-2);
        assert!(text.contains("≤ 40.00 m/s (interpolated)"), "{text}");
        // the nearer-phase part c = 1e-3 does not scale:
        // c + a·x + b·x² = 1e-2 with a = 3e-3, b = 4e-3: x = 1.1712
        let phased = |c: f64| PairError {
            low_phase: c,
            interpolated: 4e-3 + 3e-3 + c,
            ..pair(2e-2, 4e-3, 1.2e-2)
        };
        let text = speed_report(&[phased(1e-3)], "1067 Hz", 1e-2);
        assert!(text.contains("≤ 11.71 m/s (interpolated)"), "{text}");
        // c alone over the accuracy: no step meets it
        let text = speed_report(&[phased(1.2e-2)], "1067 Hz", 1e-2);
        assert!(text.contains("≤ 0.00 m/s (interpolated)"), "{text}");
    }
}
