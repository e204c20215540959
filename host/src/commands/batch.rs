//! `railgreen precompute --batch FILE.toml --out DIR`: many tables in one run, one progress bar, one index.
//!
//! The batch file lists scenarios in the keys of a scenario file (README,
//! "Scenario files"), with shared `[defaults]`, explicit `[[scenario]]`
//! tables and a `[sweep]` whose lists are crossed:
//!
//! ```toml
//! track = "paper"                 # preset or track file (relative to this file); else --track
//! [defaults]
//! accuracy = 1e-2
//! samples_per_period = 32.0
//! frequency_hz = 1067.0
//! [sweep]                         # every speed x layout x track
//! speeds = [20.0, 40.0, 80.0]
//! loads = [[0.0, 1.8], [0.0, 2.5]]
//! tracks = ["paper", "one-layer"] # optional, else `track`
//! [[scenario]]                    # and any number of single ones
//! name = "freight_v15"            # the table is DIR/freight_v15.rgt
//! speed = 15.0
//! loads = [0.0, 1.83, 7.2, 9.03]
//! ```
//!
//! Every scenario is read and validated, every output checked, and the whole
//! batch's time and memory estimated against `--max-time` and `--max-memory`,
//! before the first build; a failing build names its scenario and leaves
//! nothing in `DIR` (the tables and `index.json` are moved in together at the
//! end).

use crate::CliError;
use crate::output::{Staged, check_outputs, write_json};
use railgreen_precompute::Track;
use railgreen_precompute::green::matrix::{load_distances, load_span_m};
use railgreen_precompute::table::build::{MAX_MEMORY_S, build_table_within};
use railgreen_precompute::table::cost::{self, Cost, Limits};
use railgreen_precompute::table::scenario::Scenario;
use serde::Serialize;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// Most scenarios one batch may hold (a sweep's product is counted).
pub const MAX_SCENARIOS: usize = 10_000;

/// The memory assumed, for the up-front estimate, of a scenario that
/// chooses its own (s): a short one, so that the estimate errs low rather
/// than refusing a batch that fits.
const AUTOMATIC_MEMORY_ESTIMATE_S: f64 = 0.1;

/// Phases assumed for the estimate when a scenario chooses its own.
const AUTOMATIC_PHASES_ESTIMATE: usize = 32;

/// One scenario of a batch, ready to build.
struct Job {
    name: String,
    track_spec: String,
    track: Track,
    scenario: Scenario,
}

/// A scenario as the batch file gives it: the sweep's name for it, its
/// track if the sweep set it (resolved), and its scenario keys.
type RawScenario = (Option<String>, Option<String>, Table);

/// What `index.json` holds for one table.
#[derive(Serialize)]
struct IndexEntry {
    name: String,
    file: String,
    track: String,
    track_hash: String,
    speed_m_per_s: f64,
    load_positions_m: Vec<f64>,
    dt_s: f64,
    n_loads: usize,
    phases: usize,
    lags: usize,
    head_lags: usize,
    modes: usize,
    memory_s: f64,
    bytes: usize,
    estimated_error: f64,
    accuracy: f64,
    build_s: f64,
    /// The scenario as a scenario file (its hash is in the table header).
    scenario_toml: String,
}

/// The index of a batch: one entry per table, in the order built.
#[derive(Serialize)]
struct Index {
    batch_file: String,
    tables: Vec<IndexEntry>,
}

/// Build every table of `batch` into `out_dir` (all or none); `track` is
/// the default track of scenarios whose batch file names none.
pub fn run(batch: &Path, track: &str, out_dir: &Path, quiet: bool) -> Result<(), CliError> {
    let text = railgreen_precompute::model::input::read_text(batch).map_err(CliError::input)?;
    let here = batch.parent().unwrap_or(Path::new("."));
    let jobs = read_batch(&text, track, here).map_err(|e| match e {
        CliError::Input(m) => CliError::input(format!("{}: {m}", batch.display())),
        other => other,
    })?;
    let mut names: Vec<String> = jobs.iter().map(|j| format!("{}.rgt", j.name)).collect();
    names.push("index.json".into());
    let track_paths: std::collections::BTreeSet<PathBuf> = jobs
        .iter()
        .filter(|j| Track::preset(&j.track_spec).is_none())
        .map(|j| PathBuf::from(&j.track_spec))
        .collect();
    let mut inputs: Vec<(&str, &Path)> = vec![("--batch", batch)];
    inputs.extend(track_paths.iter().map(|p| ("track", p.as_path())));
    // The names are distinct (ignoring case), so each output is checked
    // against the inputs alone.
    for name in &names {
        check_outputs(&[("--out", &out_dir.join(name))], &inputs)?;
    }
    check_batch(&jobs, &crate::limits::get())?;
    let staged = Staged::new(out_dir, &names)?;
    let bar = (!quiet && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
        let b = indicatif::ProgressBar::new(jobs.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{msg:32} [{bar:40}] {pos}/{len} tables")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    // Lines above the bar (or plain on stdout/stderr without one).
    let say = |line: String, stdout: bool| match &bar {
        Some(b) => b.suspend(|| print_line(&line, stdout)),
        None => print_line(&line, stdout),
    };
    let mut tables = Vec::with_capacity(jobs.len());
    for job in &jobs {
        if let Some(b) = &bar {
            b.set_message(job.name.clone());
        }
        // One bar for the batch: the builds' own stages are not shown.
        let (bytes, report) = build_table_within(
            &job.track,
            &job.scenario,
            &crate::limits::get(),
            &|_, _, _| {},
        )
        .map_err(|e| {
            if let Some(b) = &bar {
                b.finish_and_clear();
            }
            named(&job.name, e.into())
        })?;
        if let Some(w) = report.accuracy_warning(&job.scenario) {
            say(
                format!("railgreen: warning: scenario `{}`: {w}", job.name),
                false,
            );
        }
        let file = format!("{}.rgt", job.name);
        std::fs::write(staged.path(&file), &bytes)
            .map_err(|e| CliError::io(&staged.path(&file), e))?;
        // The file reaches DIR with the others at the end.
        say(format!("{}: {report}", out_dir.join(&file).display()), true);
        tables.push(IndexEntry {
            name: job.name.clone(),
            file,
            track: job.track_spec.clone(),
            track_hash: format!("{:016x}", job.track.hash64()),
            speed_m_per_s: report.speed_m_per_s,
            load_positions_m: job.scenario.load_positions_m.clone(),
            dt_s: report.dt_s,
            n_loads: report.n_loads,
            phases: report.phases,
            lags: report.lags,
            head_lags: report.head_lags,
            modes: report.modes,
            memory_s: report.memory_s,
            bytes: report.bytes,
            estimated_error: report.estimated_error,
            accuracy: job.scenario.accuracy,
            build_s: report.build_s,
            scenario_toml: job.scenario.to_toml(),
        });
        if let Some(b) = &bar {
            b.inc(1);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let index = Index {
        batch_file: batch.display().to_string(),
        tables,
    };
    write_json(&staged.path("index.json"), &index)?;
    staged.commit()?;
    crate::out!(
        "{}: {} tables and index.json",
        out_dir.display(),
        jobs.len()
    );
    Ok(())
}

/// The estimated cost of building `job`: its memory probes, then its
/// Green's matrices at its memory (or [`AUTOMATIC_MEMORY_ESTIMATE_S`]).
fn estimate(job: &Job) -> Result<Cost, CliError> {
    let s = &job.scenario;
    let dt = s.dt_s()?;
    let receivers = 2.0 * load_distances(&s.load_positions_m).len() as f64;
    let observe_s = MAX_MEMORY_S.max(2.0 * s.memory_s.unwrap_or(0.0));
    let probes = cost::memory_probes(observe_s, dt, receivers);
    let memory_s = s.memory_s.unwrap_or(AUTOMATIC_MEMORY_ESTIMATE_S);
    let matrices = cost::green_matrices(
        s.load_positions_m.len(),
        load_span_m(&s.load_positions_m),
        s.speed_m_per_s,
        dt,
        (memory_s / dt).ceil().max(2.0),
        s.phases.unwrap_or(AUTOMATIC_PHASES_ESTIMATE) as f64,
        job.track.support.d,
        s.points_per_bay,
    );
    Ok(probes.then(matrices))
}

/// Refuses the batch before any work if its builds, one after the other,
/// would take longer than `limits.max_seconds` (the sum of their
/// estimates). Memory is each build's own: checked by the build, before
/// each of its stages.
fn check_batch(jobs: &[Job], limits: &Limits) -> Result<(), CliError> {
    let mut total = Cost::default();
    for job in jobs {
        total = total.then(estimate(job).map_err(|e| named(&job.name, e))?);
    }
    let time_only = Limits {
        max_bytes: f64::INFINITY,
        ..*limits
    };
    time_only.check(
        &format!("this batch of {} tables", jobs.len()),
        total,
        "split it into smaller batches, or raise --max-time",
    )?;
    Ok(())
}

/// `line` on stdout or stderr. A closed stdout does not stop the batch: its
/// tables are still built and written.
fn print_line(line: &str, stdout: bool) {
    if stdout {
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), "{line}");
    } else {
        eprintln!("{line}");
    }
}

/// `e` prefixed with the scenario it happened in.
fn named(name: &str, e: CliError) -> CliError {
    match e {
        CliError::Input(m) => CliError::input(format!("scenario `{name}`: {m}")),
        CliError::Internal(m) => CliError::internal(format!("scenario `{name}`: {m}")),
    }
}

/// The scenarios of a batch file's `text` (track files relative to `here`), validated.
fn read_batch(text: &str, track: &str, here: &Path) -> Result<Vec<Job>, CliError> {
    let mut root: Table = text
        .parse()
        .map_err(|e: toml::de::Error| CliError::input(e.to_string()))?;
    // The command line's --track as given; tracks named in the file from its folder.
    let default_track = match root.remove("track") {
        None => track.to_string(),
        Some(v) => resolve(&string(&v, "track")?, here),
    };
    let defaults = match root.remove("defaults") {
        None => Table::new(),
        Some(Value::Table(t)) => file_keys(t, "defaults")?,
        Some(_) => return Err(CliError::input("`defaults` must be a table".into())),
    };
    for key in ["name", "track"] {
        if defaults.contains_key(key) {
            return Err(CliError::input(format!(
                "defaults.{key}: give `{key}` per scenario (or `track` at the top of the file)"
            )));
        }
    }
    let mut raw: Vec<RawScenario> = Vec::new();
    if let Some(sweep) = root.remove("sweep") {
        let Value::Table(sweep) = sweep else {
            return Err(CliError::input("`sweep` must be a table".into()));
        };
        raw.extend(sweep_scenarios(sweep, &default_track, here)?);
    }
    match root.remove("scenario") {
        None => {}
        Some(Value::Array(list)) => {
            for (i, v) in list.into_iter().enumerate() {
                let Value::Table(t) = v else {
                    return Err(CliError::input(format!("scenario[{i}] must be a table")));
                };
                raw.push((None, None, file_keys(t, &format!("scenario[{i}]"))?));
            }
        }
        Some(_) => {
            return Err(CliError::input(
                "`scenario` must be an array of tables ([[scenario]])".into(),
            ));
        }
    }
    if let Some(key) = root.keys().next() {
        return Err(CliError::input(format!(
            "unknown key `{key}` (track, defaults, sweep, scenario)"
        )));
    }
    if raw.is_empty() {
        return Err(CliError::input(
            "no scenarios: give [[scenario]] tables or a [sweep]".into(),
        ));
    }
    if raw.len() > MAX_SCENARIOS {
        return Err(CliError::input(format!(
            "{} scenarios, more than the {MAX_SCENARIOS} a batch may hold",
            raw.len()
        )));
    }
    let mut jobs: Vec<Job> = Vec::with_capacity(raw.len());
    let mut tracks: std::collections::BTreeMap<String, Track> = Default::default();
    for (i, (sweep_name, sweep_track, mut table)) in raw.into_iter().enumerate() {
        let name = match table.remove("name") {
            Some(v) => string(&v, &format!("scenario[{i}].name"))?,
            None => sweep_name.unwrap_or_else(|| format!("scenario_{i}")),
        };
        check_name(&name)?;
        // Case-insensitive: `A.rgt` and `a.rgt` are one file on some file systems.
        if let Some(j) = jobs.iter().find(|j| j.name.eq_ignore_ascii_case(&name)) {
            return Err(CliError::input(format!(
                "two scenarios are named `{}` and `{name}` (table file names, compared ignoring case)",
                j.name
            )));
        }
        let track_spec = match (table.remove("track"), sweep_track) {
            (Some(v), _) => resolve(&string(&v, &format!("scenario `{name}`: track"))?, here),
            (None, Some(t)) => t,
            (None, None) => default_track.clone(),
        };
        let track = match tracks.get(&track_spec) {
            Some(t) => t.clone(),
            None => {
                let t = Track::load(&track_spec)
                    .map_err(|e| CliError::input(format!("scenario `{name}`: {e}")))?;
                tracks.insert(track_spec.clone(), t.clone());
                t
            }
        };
        let mut merged = defaults.clone();
        // A scenario's own time step replaces the defaults' either way.
        if table.contains_key("dt") {
            merged.remove("samples_per_period");
        }
        if table.contains_key("samples_per_period") {
            merged.remove("dt");
        }
        merged.extend(table);
        let text = toml::to_string(&merged).map_err(CliError::internal)?;
        let scenario = Scenario::from_toml_str(&text, track.support.d)
            .map_err(|e| CliError::input(format!("scenario `{name}`: {e}")))?;
        let warnings = scenario
            .validate_for(&track)
            .map_err(|e| CliError::input(format!("scenario `{name}`: {e}")))?;
        for w in warnings {
            eprintln!("railgreen: warning: scenario `{name}`: {w}");
        }
        jobs.push(Job {
            name,
            track_spec,
            track,
            scenario,
        });
    }
    Ok(jobs)
}

/// The scenarios of a `[sweep]`: every speed × load layout × track, named
/// `<track>_v<speed>_l<layout>`.
fn sweep_scenarios(
    mut sweep: Table,
    default_track: &str,
    here: &Path,
) -> Result<Vec<RawScenario>, CliError> {
    let list = |sweep: &mut Table, key: &str| -> Result<Option<Vec<Value>>, CliError> {
        match sweep.remove(key) {
            None => Ok(None),
            Some(Value::Array(a)) if !a.is_empty() => Ok(Some(a)),
            Some(_) => Err(CliError::input(format!(
                "sweep.{key} must be a non-empty list"
            ))),
        }
    };
    let speeds = list(&mut sweep, "speeds")?;
    let layouts = list(&mut sweep, "loads")?;
    let tracks = match list(&mut sweep, "tracks")? {
        Some(t) => t
            .iter()
            .map(|v| Ok(resolve(&string(v, "sweep.tracks")?, here)))
            .collect::<Result<Vec<_>, CliError>>()?,
        None => vec![default_track.to_string()],
    };
    if let Some(key) = sweep.keys().next() {
        return Err(CliError::input(format!(
            "unknown key sweep.{key} (speeds, loads, tracks)"
        )));
    }
    let speeds = speeds.ok_or_else(|| CliError::input("sweep.speeds is missing".into()))?;
    let count = speeds.len() * layouts.as_ref().map_or(1, Vec::len) * tracks.len();
    if count > MAX_SCENARIOS {
        return Err(CliError::input(format!(
            "the sweep crosses to {count} scenarios, more than the {MAX_SCENARIOS} a batch may hold"
        )));
    }
    let mut out = Vec::with_capacity(count);
    for track in &tracks {
        let stem = Path::new(track)
            .file_stem()
            .map_or_else(|| track.clone(), |s| s.to_string_lossy().into_owned());
        for speed in &speeds {
            let v = speed
                .as_float()
                .or_else(|| speed.as_integer().map(|i| i as f64));
            let v = v.ok_or_else(|| CliError::input("sweep.speeds must be numbers".into()))?;
            let layout_choices: Vec<Option<(usize, &Value)>> = match &layouts {
                Some(l) => l.iter().enumerate().map(Some).collect(),
                None => vec![None],
            };
            for choice in layout_choices {
                let mut t = Table::new();
                t.insert("speed".into(), Value::Float(v));
                let mut name = format!("{stem}_v{v}");
                if let Some((j, layout)) = choice {
                    t.insert("loads".into(), layout.clone());
                    name.push_str(&format!("_l{j}"));
                }
                out.push((Some(name), Some(track.clone()), t));
            }
        }
    }
    Ok(out)
}

/// Scenario keys as a scenario file spells them: the unit-suffixed aliases
/// of [`Scenario`]'s fields mapped to the file keys (so that `[defaults]` and
/// a scenario override each other whichever spelling each uses).
fn file_keys(table: Table, what: &str) -> Result<Table, CliError> {
    const ALIASES: [(&str, &str); 4] = [
        ("speed_m_per_s", "speed"),
        ("load_positions_m", "loads"),
        ("dt_s", "dt"),
        ("memory_s", "memory"),
    ];
    let mut out = Table::new();
    for (key, value) in table {
        let key = ALIASES
            .iter()
            .find(|(alias, _)| *alias == key)
            .map_or(key.clone(), |(_, file)| file.to_string());
        if out.insert(key.clone(), value).is_some() {
            return Err(CliError::input(format!(
                "{what}: `{key}` is given twice (under its two names)"
            )));
        }
    }
    Ok(out)
}

/// A track spec: a preset as it is, a relative file path taken from the batch file's folder.
fn resolve(spec: &str, here: &Path) -> String {
    if Track::preset(spec).is_some() || Path::new(spec).is_absolute() {
        spec.to_string()
    } else {
        here.join(spec).display().to_string()
    }
}

/// A table name usable as a file name in the output folder.
fn check_name(name: &str) -> Result<(), CliError> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        && !name.starts_with('.');
    if ok {
        Ok(())
    } else {
        Err(CliError::input(format!(
            "scenario name `{name}`: use letters, digits, `_`, `-`, `.` (not starting with `.`)"
        )))
    }
}

/// `v` as a string, or an error naming `what`.
fn string(v: &Value, what: &str) -> Result<String, CliError> {
    v.as_str()
        .map(str::to_string)
        .ok_or_else(|| CliError::input(format!("{what} must be a string")))
}
