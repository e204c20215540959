//! The `railgreen` command line: receptances, track data, tables, moving-load runs and checks.

mod commands;
mod limits;
mod output;
mod plot;
mod table_file;

use clap::{Parser, Subcommand};
use std::fmt;
use std::path::Path;
use std::process::ExitCode;

/// Why a command failed; every variant exits with code 2 (bad input) or 1 (internal).
#[derive(Debug)]
pub enum CliError {
    /// Bad input: a parameter, file or value that is wrong; exit code 2.
    Input(String),
    /// Something that should not happen; exit code 1.
    Internal(String),
}

/// `println!` without its panic: a stdout closed by its reader (`railgreen
/// inspect F | head`) is ignored — the command still finishes its work and
/// writes its files — and any other write error is a [`CliError`].
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($arg)*) {
            if e.kind() != std::io::ErrorKind::BrokenPipe {
                return Err($crate::CliError::input(format!("standard output: {e}")));
            }
        }
    }};
}

impl CliError {
    /// Bad input with this message.
    pub fn input(msg: String) -> Self {
        CliError::Input(msg)
    }

    /// An I/O failure on `path` (counts as bad input: a missing file, a read-only directory).
    pub fn io(path: &Path, e: std::io::Error) -> Self {
        CliError::Input(format!("{}: {e}", path.display()))
    }

    /// An internal failure.
    pub fn internal(e: impl fmt::Display) -> Self {
        CliError::Internal(e.to_string())
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(m) | CliError::Internal(m) => f.write_str(m),
        }
    }
}

impl From<railgreen_precompute::ConfigError> for CliError {
    fn from(e: railgreen_precompute::ConfigError) -> Self {
        CliError::Input(e.to_string())
    }
}

impl From<railgreen_precompute::receptance::SolveError> for CliError {
    fn from(e: railgreen_precompute::receptance::SolveError) -> Self {
        // A failure the program calls internal is not the input's fault.
        if e.message.starts_with("internal") {
            CliError::Internal(format!("solver failed {e}"))
        } else {
            CliError::Input(format!("solver failed {e}"))
        }
    }
}

impl From<railgreen_precompute::table::build::BuildError> for CliError {
    fn from(e: railgreen_precompute::table::build::BuildError) -> Self {
        use railgreen_precompute::table::build::BuildError;
        match e {
            BuildError::Config(e) => e.into(),
            BuildError::Solve(e) => e.into(),
            BuildError::TooLarge(e) => e.into(),
            // encoding, tail fit and anything added later: the program's fault
            _ => CliError::Internal(e.to_string()),
        }
    }
}

impl From<railgreen_precompute::table::cost::TooLarge> for CliError {
    fn from(e: railgreen_precompute::table::cost::TooLarge) -> Self {
        CliError::Input(e.to_string())
    }
}

#[derive(Parser)]
#[command(
    name = "railgreen",
    version,
    about = "Rail deflection under moving wheel loads on a periodic track, by the Green's matrix of the track"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Most memory a command may use (estimated before it starts), e.g. `8G`, `512M` or bytes [default: half the machine's memory, at most 16G]
    #[arg(long, global = true, value_parser = limits::parse_bytes)]
    max_memory: Option<f64>,
    /// Longest a command may run (estimated before it starts), s [default: 600]
    #[arg(long, global = true, value_parser = limits::parse_seconds)]
    max_time: Option<f64>,
}

#[derive(Subcommand)]
enum Command {
    /// Receptance G(x, xi, f) of the infinite periodic track to CSV (and a plot like the paper's Fig. 3.1).
    Receptance(commands::receptance::Args),
    /// Static stiffness, resonances, pinned-pinned and cut-off frequencies of a track, as JSON.
    TrackInfo(commands::track_info::Args),
    /// Track decay rate per one-third-octave band (EN 15461 definition), dB/m.
    DecayRate(commands::decay_rate::Args),
    /// Build the Green's-matrix table of a moving-load scenario (.rgt).
    Precompute(commands::precompute::Args),
    /// Header fields, payload size and CRC status of a table, as JSON.
    Inspect(commands::inspect::Args),
    /// Run the table kernel with harmonic, constant or CSV loads.
    Simulate(commands::simulate::Args),
    /// The paper's numeric application end to end (tables, runs, amplitudes, plots).
    Demo(commands::demo::Args),
    /// The table kernel against the full solvers (direct convolution, FE) on one scenario.
    Compare(commands::compare::Args),
    /// Wheels on Hertz springs riding the table kernel over a roughness: contact forces to CSV.
    Interact(commands::interact::Args),
    /// The onboard estimator over recorded axle-box accelerations: contact force, rail displacement, roughness.
    Estimate(commands::estimate::Args),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion)
                || e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            {
                // --help, --version, or no subcommand: clap's text as it is.
                let _ = e.print();
                return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
            }
            // Usage errors in the one style of every error, exit code 2.
            let text = e.render().to_string();
            let text = text.strip_prefix("error: ").unwrap_or(&text);
            eprint!("railgreen: error: {text}");
            return ExitCode::from(2);
        }
    };
    limits::set(cli.max_memory, cli.max_time);
    let result = match cli.command {
        Command::Receptance(a) => commands::receptance::run(&a),
        Command::TrackInfo(a) => commands::track_info::run(&a),
        Command::DecayRate(a) => commands::decay_rate::run(&a),
        Command::Precompute(a) => commands::precompute::run(&a),
        Command::Inspect(a) => commands::inspect::run(&a),
        Command::Simulate(a) => commands::simulate::run(&a),
        Command::Demo(a) => commands::demo::run(&a),
        Command::Compare(a) => commands::compare::run(&a),
        Command::Interact(a) => commands::interact::run(&a),
        Command::Estimate(a) => commands::estimate::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("railgreen: error: {e}");
            ExitCode::from(match e {
                CliError::Input(_) => 2,
                CliError::Internal(_) => 1,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use railgreen_precompute::receptance::SolveError;

    #[test]
    fn internal_solver_failures_exit_1_not_2() {
        let e = |m: &str| {
            CliError::from(SolveError {
                omega: 0.0,
                message: m.into(),
            })
        };
        assert!(matches!(
            e("internal: receiver outside its Green's-function grid"),
            CliError::Internal(_)
        ));
        assert!(matches!(
            e("source jump system is singular"),
            CliError::Input(_)
        ));
        let b = railgreen_precompute::table::build::BuildError::Solve(SolveError {
            omega: 1.0,
            message: "internal: x".into(),
        });
        assert!(matches!(CliError::from(b), CliError::Internal(_)));
    }
}
