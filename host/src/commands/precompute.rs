//! `railgreen precompute`: build the Green's-matrix table of a scenario and write it atomically.

use crate::CliError;
use crate::cli::values::Blend;
use crate::cli::{PrecomputeArgs as Args, ScenarioArgs, TrackArgs};
use crate::output::{check_outputs, write_atomic};
use indicatif::{ProgressBar, ProgressStyle};
use railgreen_precompute::Track;
use railgreen_precompute::model::short;
use railgreen_precompute::table::build::{BuildReport, build_table_within};
use railgreen_precompute::table::scenario::Scenario;
use railgreen_precompute::table::set::{
    LOAD_BAND_HZ, PairError, encode_table_set, random_load_speed_errors, speed_errors,
};
use std::io::IsTerminal;
use std::path::Path;
use std::sync::Mutex;

impl ScenarioArgs {
    /// The files the scenario is read from (with the `--track` spec): `(flag, path)`.
    pub fn inputs<'a>(&'a self, track: &'a TrackArgs) -> Vec<(&'static str, &'a Path)> {
        let mut v: Vec<_> = track.file().into_iter().collect();
        v.extend(self.scenario.as_deref().map(|p| ("--scenario", p)));
        v
    }

    /// The scenario from the file or the flags; flags override file values where both are given.
    pub fn scenario(&self, track: &Track) -> Result<Scenario, CliError> {
        let d = track.support.d;
        if let (Some(dt), Some(n)) = (self.dt, self.samples_per_period) {
            let (dt, n) = (short(dt), short(n));
            return Err(CliError::input(format!(
                "--dt {dt} and --samples-per-period {n} both set the time step \
                 (dt = 1 / (samples per period x frequency)): give one of them"
            )));
        }
        let mut s = match &self.scenario {
            Some(path) => {
                let text = railgreen_precompute::model::input::read_text(path)
                    .map_err(|e| CliError::input(format!("--scenario {e}")))?;
                Scenario::from_toml_str(&text, d)
                    .map_err(|e| CliError::input(format!("{}: {e}", path.display())))?
            }
            None => {
                let speed = self.speed.ok_or_else(|| {
                    CliError::input("give --scenario FILE or --speed, --loads and --dt".into())
                })?;
                let loads = self.loads.clone().map(|l| l.0).ok_or_else(|| {
                    CliError::input("--loads: missing (e.g. --loads 0,1.8)".into())
                })?;
                let mut s = Scenario::paper(speed);
                s.load_positions_m = loads;
                if self.dt.is_some() {
                    s.samples_per_period = None;
                }
                s.dt_s = self.dt;
                s
            }
        };
        if let Some(f) = self.frequency.frequency {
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
        if let Some(t) = self.tail {
            s.tail = t.into();
        }
        if let Some(p) = self.points_per_bay {
            s.points_per_bay = p;
        }
        if let Some(st) = self.storage {
            s.storage = st.into();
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

/// Build a table with a progress bar on a terminal; returns its bytes and report.
pub fn build_with_progress(
    track: &Track,
    scenario: &Scenario,
    quiet: bool,
) -> Result<(Vec<u8>, BuildReport), CliError> {
    build_with_progress_within(track, scenario, quiet, &crate::limits::get())
}

/// [`build_with_progress`] within `limits`.
pub fn build_with_progress_within(
    track: &Track,
    scenario: &Scenario,
    quiet: bool,
    limits: &railgreen_precompute::table::cost::Limits,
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
    let result = build_table_within(track, scenario, limits, &progress);
    if let Ok(Some(b)) = bar.into_inner() {
        b.finish_and_clear();
    }
    let (bytes, report) = result?;
    if let Some(w) = report.accuracy_warning(scenario) {
        eprintln!("railgreen: warning: {w}");
    }
    Ok((bytes, report))
}

/// Build and write.
pub fn run(a: &Args) -> Result<(), CliError> {
    let (out, quiet) = (&a.output.out, a.progress.quiet);
    if let Some(batch) = &a.batch {
        return super::batch::run(batch, &a.track.track, out, quiet);
    }
    check_outputs(&[("--out", out)], &a.scenario.inputs(&a.track))?;
    let track = a.track.load()?;
    if let Some(speeds) = &a.speeds {
        return run_set(a, &track, &speeds.0);
    }
    let scenario = a.scenario.scenario(&track)?;
    let (bytes, report) = build_with_progress(&track, &scenario, quiet)?;
    write_atomic(out, &bytes)?;
    crate::out!("{}: {report}", out.display());
    Ok(())
}

/// `--speeds`: one table per speed, assembled into a set, with the speed-step report.
fn run_set(a: &Args, track: &Track, speeds: &[f64]) -> Result<(), CliError> {
    let (out, quiet) = (&a.output.out, a.progress.quiet);
    for &v in speeds {
        railgreen_precompute::table::scenario::validate_speed_on(track, v)
            .map_err(|e| CliError::input(format!("--speeds: speed {}: {}", short(v), e.message)))?;
    }
    let mut flags = a.scenario.clone();
    if flags.scenario.is_none() {
        flags.speed = speeds.first().copied();
    }
    let base = flags.scenario(track)?;
    // Every speed checked by the rules of a single --speed, and the whole
    // set's cost estimated, before the first table is built.
    let mut scenarios = Vec::with_capacity(speeds.len());
    let mut floors = Vec::with_capacity(speeds.len());
    let mut floor = railgreen_precompute::table::cost::Cost::default();
    for &v in speeds {
        let mut scenario = base.clone();
        scenario.speed_m_per_s = v;
        scenario.validate_for(track).map_err(|e| {
            let e = match &a.scenario.scenario {
                Some(_) => e.to_string(),
                None => flag_names(&e),
            };
            CliError::input(format!("--speeds: speed {}: {e}", short(v)))
        })?;
        let c = scenario.build_cost_floor(track.support.d)?;
        floor = railgreen_precompute::table::cost::Cost {
            bytes: floor.bytes.max(c.bytes),
            seconds: floor.seconds + c.seconds,
        };
        floors.push(c.seconds);
        scenarios.push(scenario);
    }
    crate::limits::get().check(
        &format!("building a set of {} tables (at least)", speeds.len()),
        floor,
        "give fewer --speeds, a larger --dt or a shorter --memory, or a larger --max-time",
    )?;
    let started = std::time::Instant::now();
    let mut tables = Vec::with_capacity(speeds.len());
    let mut worst_table = 0.0f64;
    for (i, scenario) in scenarios.iter().enumerate() {
        let v = scenario.speed_m_per_s;
        // The time left for this table and the floors of those after it.
        let after: f64 = floors[i + 1..].iter().sum();
        let limits = crate::limits::get();
        let limits = railgreen_precompute::table::cost::Limits {
            max_seconds: limits.max_seconds - started.elapsed().as_secs_f64() - after,
            ..limits
        };
        let (bytes, report) = build_with_progress_within(track, scenario, quiet, &limits)
            .map_err(|e| CliError::input(format!("speed {} m/s: {e}", short(v))))?;
        if !quiet {
            eprintln!("railgreen: {} m/s: {report}", short(v));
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
    write_atomic(out, &set_bytes)?;
    crate::out!(
        "{}: {} speeds {:?} m/s, {} bytes, worst table error {worst_table:.2e}",
        out.display(),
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
/// per neighbouring pair with the error of each `--blend` midway, and the
/// step that would meet the accuracy.
pub fn speed_report(pairs: &[PairError], loads: &str, accuracy: f64) -> String {
    let (nearest_name, interpolated_name) = (Blend::Nearest.name(), Blend::Interpolated.name());
    let mut text = format!(
        "speed steps ({loads}; error of the kernel midway between them, on top of each table's own):"
    );
    for p in pairs {
        text += &format!(
            "\n  {:>6.2}..{:<6.2} m/s: differ {:.2e} (head {:.2e}, tail {:.2e}; static {:.2e}); \
             {nearest_name} {:.2e}, {interpolated_name} {:.2e}",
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
        // nearest: the error grows ∝ step, so the step that would meet the accuracy
        let nearest_step = if nearest > 0.0 {
            step * accuracy / nearest
        } else {
            f64::INFINITY
        };
        // interpolated: the high modes' difference a grows ∝ step, the
        // curvature of linear interpolation b ∝ step², the nearer-phase part
        // c not at all: the step ratio x with c + a·x + b·x² = accuracy
        // (none if c alone exceeds it)
        let step_for = |a: f64, c: f64| {
            let target = accuracy - c;
            match (target > 0.0, a > 0.0, linear > 0.0) {
                (false, _, _) => 0.0,
                (true, _, true) => {
                    step * (-a + (a * a + 4.0 * linear * target).sqrt()) / (2.0 * linear)
                }
                (true, true, false) => step * target / a,
                (true, false, false) => f64::INFINITY,
            }
        };
        let interpolated = worst(|p| p.interpolated);
        let low_phase = worst(|p| p.low_phase);
        let interpolated_step = step_for(
            worst(|p| p.interpolated - p.linear - p.low_phase),
            low_phase,
        );
        text += &format!(
            "\n  worst: {nearest_name} {nearest:.2e}, {interpolated_name} {interpolated:.2e} at steps \
             ≤ {step:.2} m/s; for --accuracy {accuracy:.0e} the step should be ≤ \
             {nearest_step:.2} m/s ({nearest_name}) or ≤ {interpolated_step:.2} m/s \
             ({interpolated_name})"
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
        // nearest 2e-2 → 5 m/s
        let text = speed_report(&[pair(2e-2, 4e-3, 1.2e-2)], "1067 Hz", 1e-2);
        assert!(text.contains("≤ 5.00 m/s (nearest)"), "{text}");
        // interpolated: a = 3e-3 (the high modes' difference), b = 4e-3: x = 1.25
        assert!(text.contains("≤ 12.50 m/s (interpolated)"), "{text}");
        assert!(
            text.contains("nearest 2.00e-2, interpolated 7.00e-3"),
            "{text}"
        );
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
