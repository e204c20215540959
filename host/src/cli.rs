//! The command line's definition: every subcommand and its options.
//!
//! One vocabulary: an option that several subcommands take is defined once,
//! in one of the groups below (`#[derive(clap::Args)]`, flattened into each
//! subcommand that needs it), so it has the same name, value, default and help
//! everywhere (`host/tests/vocabulary.rs` checks this). A subcommand's short
//! help (`-h`) shows the options most runs need; `--help` adds the expert
//! ones and the detail.

pub mod values;

use std::path::PathBuf;
use values::{
    Against, Blend, List, LoadArg, MethodArg, ProfileArg, RoughnessArg, Source, Speeds, StorageArg,
    TailArg,
};

/// The `railgreen` command line.
#[derive(clap::Parser)]
#[command(
    name = "railgreen",
    version,
    about = "Rail deflection under moving wheel loads on a periodic track, by the Green's matrix of the track"
)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub(crate) command: Command,
    /// Most memory a command may use, e.g. 8G, 512M or bytes [default: half the machine's, at most 16G]
    ///
    /// Estimated before the work starts: a command that would need more is refused up front.
    #[arg(long, global = true, value_name = "BYTES", display_order = LAST,
          value_parser = parse_max_memory)]
    pub(crate) max_memory: Option<f64>,
    /// Longest a command may run, s [default: 600]
    ///
    /// Estimated before the work starts: a command that would take longer is refused up front.
    #[arg(long, global = true, value_name = "S", display_order = LAST,
          value_parser = crate::limits::parse_seconds)]
    pub(crate) max_time: Option<f64>,
}

/// `--max-memory`, also the most bytes an input file may have (checked
/// before it is read; a command sets the default itself).
fn parse_max_memory(text: &str) -> Result<f64, String> {
    let bytes = crate::limits::parse_bytes(text)?;
    railgreen_precompute::model::input::set_max_bytes(bytes);
    Ok(bytes)
}

/// Makes `--max-memory` (or its default) the most bytes an input file may
/// have; every command that reads input files calls it first.
pub fn limit_inputs() {
    railgreen_precompute::model::input::set_max_bytes(crate::limits::get().max_bytes);
}

/// The place of the limits (global options) in every subcommand's help: after its own options.
const LAST: usize = 100;

/// The subcommands.
#[derive(clap::Subcommand)]
pub(crate) enum Command {
    /// Receptance G(x, xi, f) of the infinite periodic track to CSV (and a plot like the paper's Fig. 3.1).
    ///
    /// Writes to --out the CSV
    /// `frequency_hz,distance_m,source_m,re_m_per_n,im_m_per_n,abs_m_per_n`, one
    /// row per frequency and distance; --plot draws |receptance| against
    /// frequency, one curve per distance.
    Receptance(ReceptanceArgs),
    /// Static stiffness, resonances, pinned-pinned and cut-off frequencies of a track, as JSON.
    TrackInfo(TrackInfoArgs),
    /// Track decay rate per one-third-octave band (EN 15461 definition), dB/m.
    ///
    /// Writes to --out the CSV `band_centre_hz,decay_rate_db_per_m`; --plot
    /// draws it against the band centre.
    DecayRate(DecayRateArgs),
    /// Build the Green's-matrix table of a moving-load scenario (.rgt).
    ///
    /// The scenario comes from --scenario or from --speed and --loads; the
    /// table is written to --out. With --speeds: a speed-scheduled table set
    /// (.rgs) of the scenario at those speeds, with a report of the error of
    /// each --blend between neighbouring speeds. With --batch: one table per
    /// scenario of the batch file into the folder --out, with an `index.json`.
    Precompute(PrecomputeArgs),
    /// Header fields, payload size and CRC status of a table, as JSON.
    ///
    /// For a table set: every table's header and the speed-step errors of
    /// every neighbouring pair (at --frequency, and for random loads).
    Inspect(InspectArgs),
    /// Run the table kernel with harmonic, constant or CSV loads.
    ///
    /// Writes to --out the CSV
    /// `time_s,position_m,load_index,load_n,displacement_m` (a table set adds
    /// `speed_m_per_s,table_speed_m_per_s` after `position_m`); --plot draws
    /// the displacement under each load against its position. A table set
    /// runs along --speed-profile.
    Simulate(SimulateArgs),
    /// The paper's numeric application end to end (tables, runs, amplitudes, plots).
    ///
    /// Writes its receptance, tables, time histories, plots and `summary.json`
    /// into the folder --out, `out/demo` unless given.
    Demo(DemoArgs),
    /// The table kernel against the full solvers (direct convolution, FE) on one scenario.
    ///
    /// Writes `compare.csv` (every solver's displacement under every load) and
    /// `metrics.json` (relative RMS and max errors, run times) into the folder
    /// --out. Without --load, the loads are a unit sine at the reference
    /// frequency (all solvers start from the track at rest; the FE in static
    /// equilibrium with the loads at t = 0).
    Compare(CompareArgs),
    /// Wheels on Hertz springs riding the table kernel over a roughness: contact forces to CSV.
    ///
    /// Writes to --out the CSV `time_s,wheel,position_m,roughness_m,
    /// contact_force_n,wheel_displacement_m,wheel_acceleration_m_per_s2,
    /// rail_displacement_m,in_contact`, one row per step and wheel
    /// (displacements, accelerations and roughness positive downward;
    /// in_contact 1/0); --plot draws every wheel's contact force against its
    /// position. The table's loads are the wheels; a table set runs along
    /// --speed-profile.
    Interact(InteractArgs),
    /// The onboard estimator over recorded axle-box accelerations: contact force, rail displacement, roughness.
    ///
    /// Writes to --out the CSV
    /// `time_s,wheel,position_m,contact_force_n,rail_displacement_m,roughness_m,settled`
    /// (`settled` 1 from the row where the start-up is over and the estimates
    /// are valid) and prints that time and the roughness band it holds. On
    /// one table (.rgt) the train runs at the table's speed; a table set runs
    /// along --speed-profile, whose t = 0 is the first measurement row.
    Estimate(EstimateArgs),
}

// ---- Shared option groups -------------------------------------------------

/// `--track`.
#[derive(clap::Args, Clone)]
pub struct TrackArgs {
    /// Track: a preset (paper, pad-sleeper-ballast, one-layer) or a track file (TOML)
    #[arg(long, value_name = "TRACK", default_value = "paper")]
    pub track: String,
}

/// `--table`.
#[derive(clap::Args)]
pub struct TableArgs {
    /// Table file (.rgt) or table set (.rgs, from `precompute --speeds`)
    #[arg(long, value_name = "FILE")]
    pub table: PathBuf,
}

/// `--frequency`.
#[derive(clap::Args, Clone)]
pub struct FrequencyArgs {
    /// Reference frequency, Hz: where accuracy and speed-step errors are measured [default: 1067]
    ///
    /// A scenario's time step is 1 / (--samples-per-period x this) unless
    /// --dt is given. A scenario file's `frequency_hz` is the default when it
    /// has one, else the rail's pinned-pinned frequency.
    #[arg(long, value_name = "HZ", value_parser = values::parse_finite)]
    pub frequency: Option<f64>,
}

/// The scenario of a table: `--scenario` or the flags.
#[derive(clap::Args, Clone)]
pub struct ScenarioArgs {
    /// Scenario file (TOML); the flags below override its values
    #[arg(long, value_name = "FILE", conflicts_with_all = ["speed", "loads", "dt"])]
    pub scenario: Option<PathBuf>,
    /// Speed V, m/s
    #[arg(long, value_name = "M_PER_S", value_parser = values::parse_finite)]
    pub speed: Option<f64>,
    /// Initial load positions, m, comma separated (e.g. -1.8,0)
    #[arg(long, value_name = "LIST", allow_hyphen_values = true, value_parser = values::parse_list)]
    pub loads: Option<List>,
    /// Time step, s [default: 1 / (--samples-per-period x --frequency)]
    ///
    /// Not together with --samples-per-period.
    #[arg(long, value_name = "S", value_parser = values::parse_finite)]
    pub dt: Option<f64>,
    #[command(flatten)]
    pub frequency: FrequencyArgs,
    /// Time steps per period of --frequency [default: 32, or the scenario file's]
    #[arg(long, value_name = "N", value_parser = values::parse_finite)]
    pub samples_per_period: Option<f64>,
    /// Relative accuracy the table's memory and phases are chosen for [default: 1e-3, or the scenario file's]
    #[arg(long, value_name = "REL", value_parser = values::parse_finite)]
    pub accuracy: Option<f64>,
    /// Weight storage [default: f32, or the scenario file's]
    #[arg(long, value_name = "STORAGE", value_enum)]
    pub storage: Option<StorageArg>,
    /// Stored phases per bay [default: the fewest (4, 8, .. 256) that reach --accuracy]
    #[arg(long, value_name = "N", hide_short_help = true)]
    pub phases: Option<usize>,
    /// Memory length T, s [default: the shortest that reaches --accuracy, at most 1 s]
    #[arg(long, value_name = "S", hide_short_help = true, value_parser = values::parse_finite)]
    pub memory: Option<f64>,
    /// Green's-function receiver points per bay [default: 64, or the scenario file's]
    #[arg(long, value_name = "N", hide_short_help = true)]
    pub points_per_bay: Option<usize>,
    /// Memory beyond the full-rate head [default: modal, or the scenario file's]
    #[arg(long, value_name = "TAIL", value_enum, hide_short_help = true)]
    pub tail: Option<TailArg>,
}

/// `--load`: the load histories of a run.
#[derive(clap::Args)]
pub struct LoadArgs {
    /// Load history: harmonic:freq=HZ[,amp=N][,phase=RAD], constant:N or csv:FILE
    ///
    /// Once for all loads or once per load. A CSV has a header row, the time
    /// column first, then either one load column (`time_s,load_n`: that
    /// history for every load it is given for) or one column per load of the
    /// table, matched by name (`time_s,load_0_n,load_1_n,..`, any order),
    /// linear between rows, its rows covering the whole run. Any other number
    /// of load columns is an error.
    #[arg(long, value_name = "SPEC", value_parser = values::parse_load)]
    pub load: Vec<LoadArg>,
}

/// `--duration`.
#[derive(clap::Args)]
pub struct DurationArgs {
    /// Simulated time, s [default: the table's memory plus three bays of travel]
    ///
    /// On a table set the memory is its longest table's, the travel along
    /// --speed-profile.
    #[arg(long, value_name = "S", value_parser = values::parse_duration)]
    pub duration: Option<f64>,
}

/// `--wheels`.
#[derive(clap::Args)]
pub struct WheelsArgs {
    /// Wheels: a TOML file with one [[wheel]] per table load, or `default`
    ///
    /// A wheel has `unsprung_mass_kg`, `static_load_n`, and
    /// `hertz_n_per_m1_5` or `wheel_radius_m` + `rail_head_radius_m`.
    /// `default`: 600 kg, 75 kN, a 0.46 m wheel on a 0.3 m rail head (C =
    /// 9.43e10 N/m^1.5) under every load.
    #[arg(long, value_name = "FILE", default_value = "default")]
    pub wheels: String,
}

/// The speed history of a run on a table set and how the kernel blends its tables.
#[derive(clap::Args)]
pub struct SpeedArgs {
    /// Speed history of a run on a table set: ramp:from=V0,to=V1,accel=A, constant:V or csv:FILE
    ///
    /// A ramp goes from V0 to V1 m/s at A m/s² (no accel when V0 = V1), then
    /// stays at V1; constant:V stays at V m/s. A CSV has
    /// the columns `time_s,speed_m_per_s`, linear between rows, constant
    /// after the last.
    #[arg(long, value_name = "SPEC", value_parser = values::parse_profile)]
    pub speed_profile: Option<ProfileArg>,
    /// How a table set's kernel takes its output from the tables around the current speed
    #[arg(long, value_name = "BLEND", value_enum, default_value_t = Blend::Interpolated)]
    pub blend: Blend,
    /// With a table set: speeds below this are a standstill (the static response), m/s [default: only 0]
    ///
    /// A speed that leaves the set's range is otherwise an error.
    #[arg(long, value_name = "M_PER_S", value_parser = values::parse_standstill)]
    pub standstill_below: Option<f32>,
    /// With --blend interpolated: longest period of a full re-blend of the head cache, ms [default: 60]
    ///
    /// A shorter one follows a steeper change of speed and costs more per
    /// step (about P·N·N·H·dt/T weights a step); at least one time step.
    #[arg(long, value_name = "MS", hide_short_help = true, value_parser = values::parse_refresh_ms)]
    pub head_refresh_ms: Option<f64>,
    /// With --blend interpolated: the tails' modes up to this frequency are blended, Hz [default: 1500]
    ///
    /// The modes above it come from one table. 0 blends none; the Nyquist
    /// frequency or more blends all.
    #[arg(long, value_name = "HZ", hide_short_help = true, value_parser = values::parse_split_hz)]
    pub tail_split_hz: Option<f32>,
    /// With --blend nearest: share of its memory a table's tail runs before it is used [default: 1]
    ///
    /// A table entering the bracket around the current speed starts with no
    /// history; 1 runs its whole memory first (the exact tail), less uses it
    /// sooner.
    #[arg(long, value_name = "SHARE", hide_short_help = true, value_parser = values::parse_share)]
    pub tail_warmup: Option<f32>,
}

/// `--out`.
#[derive(clap::Args)]
pub struct OutArgs {
    #[arg(long, value_name = "PATH", help = OUT_HELP)]
    pub out: PathBuf,
}

/// The help of `--out`.
pub const OUT_HELP: &str =
    "Output file, or folder where a command writes several (written whole or not at all)";

/// `--plot`.
#[derive(clap::Args)]
pub struct PlotArgs {
    /// PNG plot of the output too
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// `--quiet`.
#[derive(clap::Args)]
pub struct ProgressArgs {
    /// No progress bar or notes on stderr (warnings and errors are still shown)
    #[arg(long)]
    pub quiet: bool,
}

// ---- Subcommands ----------------------------------------------------------

/// `receptance`.
#[derive(clap::Args)]
pub struct ReceptanceArgs {
    #[command(flatten)]
    pub track: TrackArgs,
    /// Force position from a sleeper: mid-span, sleeper or metres
    #[arg(long, value_name = "POSITION", default_value = "mid-span",
          allow_negative_numbers = true, value_parser = values::parse_source)]
    pub source: Source,
    /// Receiver distances x - xi, m, comma separated (e.g. -0.3,0,0.3)
    #[arg(long, value_name = "LIST", default_value = "0,0.3,0.6,0.9,1.2,1.5,1.8,2.1,2.4",
          allow_hyphen_values = true, value_parser = values::parse_list)]
    pub distances: List,
    /// Lowest frequency, Hz
    #[arg(long, value_name = "HZ", default_value_t = 10.0, value_parser = values::parse_finite)]
    pub f_min: f64,
    /// Highest frequency, Hz
    #[arg(long, value_name = "HZ", default_value_t = 3000.0, value_parser = values::parse_finite)]
    pub f_max: f64,
    /// Frequency step, Hz
    #[arg(long, value_name = "HZ", default_value_t = 1.0, value_parser = values::parse_finite)]
    pub df: f64,
    /// How the track is solved
    #[arg(long, value_name = "METHOD", value_enum, default_value_t = MethodArg::Periodic)]
    pub method: MethodArg,
    /// Bays of the direct method
    #[arg(long, value_name = "N", default_value_t = 50)]
    pub bays: usize,
    #[command(flatten)]
    pub output: OutArgs,
    #[command(flatten)]
    pub plot: PlotArgs,
}

/// `track-info`.
#[derive(clap::Args)]
pub struct TrackInfoArgs {
    #[command(flatten)]
    pub track: TrackArgs,
    /// Print the track's parameters as TOML (the track file schema) instead of the JSON
    #[arg(long)]
    pub toml: bool,
}

/// `decay-rate`.
#[derive(clap::Args)]
pub struct DecayRateArgs {
    #[command(flatten)]
    pub track: TrackArgs,
    /// Frequencies averaged per band
    #[arg(long, value_name = "N", default_value_t = 16)]
    pub lines_per_band: usize,
    #[command(flatten)]
    pub output: OutArgs,
    #[command(flatten)]
    pub plot: PlotArgs,
}

/// `precompute`.
#[derive(clap::Args)]
pub struct PrecomputeArgs {
    #[command(flatten)]
    pub track: TrackArgs,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Build a table set at these speeds, m/s: MIN:MAX:STEP or a list 10,20,30
    ///
    /// One table of the scenario per speed (same dt, head and loads) in one
    /// file (.rgs). The report gives, for every neighbouring pair, how much
    /// the responses differ, the estimated error of each --blend midway and
    /// the speed step that would meet --accuracy.
    #[arg(long, value_name = "LIST", conflicts_with_all = ["speed", "batch"],
          value_parser = values::parse_speeds)]
    pub speeds: Option<Speeds>,
    /// Batch file of many scenarios: one table each into the folder --out
    ///
    /// The file holds `[defaults]`, `[[scenario]]` tables and a `[sweep]`
    /// (README, "Batches"); the folder gets one table per scenario and an
    /// `index.json`, all or none. --track is the default track of its
    /// scenarios.
    #[arg(long, value_name = "FILE", conflicts_with_all = [
        "scenario", "speed", "loads", "dt", "frequency", "samples_per_period", "accuracy",
        "phases", "memory", "storage", "points_per_bay", "tail",
    ])]
    pub batch: Option<PathBuf>,
    #[command(flatten)]
    pub output: OutArgs,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// `inspect`.
#[derive(clap::Args)]
pub struct InspectArgs {
    #[command(flatten)]
    pub table: TableArgs,
    #[command(flatten)]
    pub frequency: FrequencyArgs,
}

/// `simulate`.
#[derive(clap::Args)]
#[command(mut_arg("load", |a| a.required(true)))]
pub struct SimulateArgs {
    #[command(flatten)]
    pub table: TableArgs,
    #[command(flatten)]
    pub loads: LoadArgs,
    #[command(flatten)]
    pub duration: DurationArgs,
    #[command(flatten)]
    pub speed: SpeedArgs,
    #[command(flatten)]
    pub output: OutArgs,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// `demo`.
#[derive(clap::Args)]
pub struct DemoArgs {
    /// Coarser tables (16 steps per period, 16 phases, 3 % accuracy target), for CI
    ///
    /// The errors are still reported.
    #[arg(long)]
    pub quick: bool,
    // `--out` of the other commands, not required: `out/demo` unless given.
    #[arg(long, value_name = "PATH", help = OUT_HELP)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// `compare`.
#[derive(clap::Args)]
pub struct CompareArgs {
    #[command(flatten)]
    pub track: TrackArgs,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Full solvers to run the table kernel against
    #[arg(long, value_name = "SOLVERS", value_enum, default_value_t = Against::All)]
    pub against: Against,
    #[command(flatten)]
    pub loads: LoadArgs,
    #[command(flatten)]
    pub duration: DurationArgs,
    /// FE elements per sleeper bay
    #[arg(long, value_name = "N", default_value_t = 20, hide_short_help = true)]
    pub fe_elements_per_bay: usize,
    /// FE time steps per table time step
    #[arg(long, value_name = "N", default_value_t = 2, hide_short_help = true)]
    pub fe_substeps: usize,
    /// Memory of the direct convolution (the reference), s [default: where the responses fall below 1e-3]
    ///
    /// The default is the memory after which the track's responses keep less
    /// than 1e-3 of their RMS, so the reference includes what the table's
    /// memory cuts off.
    #[arg(long, value_name = "S", hide_short_help = true, value_parser = values::parse_finite)]
    pub reference_memory: Option<f64>,
    #[command(flatten)]
    pub output: OutArgs,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// `interact`.
#[derive(clap::Args)]
pub struct InteractArgs {
    #[command(flatten)]
    pub table: TableArgs,
    #[command(flatten)]
    pub wheels: WheelsArgs,
    /// Roughness under the wheels by track position, m (positive = dip)
    ///
    /// `harmonic:wavelength=M,amplitude=M`, `dip:depth=M,length=M,at=M`,
    /// `csv:FILE` (`position_m,roughness_m`) or
    /// `random:spectrum=iso3095|FILE,seed=N[,offset_db=DB]`.
    #[arg(long, value_name = "SPEC", value_parser = values::parse_roughness)]
    pub roughness: RoughnessArg,
    #[command(flatten)]
    pub duration: DurationArgs,
    #[command(flatten)]
    pub speed: SpeedArgs,
    #[command(flatten)]
    pub output: OutArgs,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// `estimate`.
#[derive(clap::Args)]
pub struct EstimateArgs {
    #[command(flatten)]
    pub table: TableArgs,
    #[command(flatten)]
    pub wheels: WheelsArgs,
    /// Measurements CSV: time_s,accel_0_m_per_s2[,accel_1_m_per_s2..][,force_0_n..]
    ///
    /// One row per table time step, the first at the table's load positions;
    /// vertical axle-box accelerations positive downward; optional
    /// primary-suspension forces (all wheels or none; else the static loads).
    #[arg(long, value_name = "FILE")]
    pub measurements: PathBuf,
    /// High-pass (drift-free integration) wavelength, m
    ///
    /// The roughness is estimated for wavelengths below about a third of it.
    /// The high-pass corner is the speed over this wavelength: on a table set
    /// the lowest speed of the run (at least the set's lowest), so the band
    /// holds at every speed of the run.
    #[arg(long, value_name = "M", default_value_t = 1.0, value_parser = values::parse_finite)]
    pub highpass_wavelength: f64,
    #[command(flatten)]
    pub speed: SpeedArgs,
    #[command(flatten)]
    pub output: OutArgs,
    #[command(flatten)]
    pub progress: ProgressArgs,
}
