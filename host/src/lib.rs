//! The `railgreen` command line: receptances, track data, tables, moving-load runs and checks.
//!
//! The binary is [`main`]; the definition of every subcommand and option is
//! [`command`] (one vocabulary: a flag means the same in every subcommand).

mod cli;
mod commands;
mod limits;
mod output;
mod plot;
mod table_file;

use clap::{CommandFactory, Parser};
use std::fmt;
use std::path::Path;
use std::process::ExitCode;

/// Why a command failed; every variant exits with code 2 (bad input) or 1 (internal).
#[derive(Debug)]
pub(crate) enum CliError {
    /// Bad input: a parameter, file or value that is wrong; exit code 2.
    Input(String),
    /// Something that should not happen; exit code 1.
    Internal(String),
}

/// `println!` without its panic: a stdout closed by its reader (`railgreen
/// inspect --table F | head`) is ignored — the command still finishes its
/// work and writes its files — and any other write error is a [`CliError`].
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
pub(crate) use out;

/// `print!` of `text` without its panic, like [`out!`]: a closed stdout is
/// ignored, any other write error is a [`CliError`].
pub(crate) fn write_stdout(text: &str) -> Result<(), CliError> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(CliError::input(format!("standard output: {e}")))
        }
        _ => Ok(()),
    }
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
        if e.is_internal() {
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

/// The whole command line: every subcommand with its options, as `railgreen --help` shows it.
pub fn command() -> clap::Command {
    cli::Cli::command()
}

/// Parse the process's arguments, run the subcommand and return its exit
/// code: 0 on success, 2 for bad input (usage errors included), 1 for an
/// internal failure.
pub fn main() -> ExitCode {
    let cli = match cli::Cli::try_parse() {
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
    output::install_signal_cleanup();
    match commands::run(&cli.command) {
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
    fn solver_failures_exit_by_their_kind_not_their_text() {
        assert!(matches!(
            CliError::from(SolveError::internal("grid lost")),
            CliError::Internal(_)
        ));
        // The text does not decide: an input failure that happens to start
        // with "internal" is still the input's fault.
        assert!(matches!(
            CliError::from(SolveError::general("internal resonance at 0 Hz")),
            CliError::Input(_)
        ));
        assert!(matches!(
            CliError::from(SolveError::at(1.0, "source jump system is singular")),
            CliError::Input(_)
        ));
        let b = railgreen_precompute::table::build::BuildError::Solve(SolveError::internal("x"));
        assert!(matches!(CliError::from(b), CliError::Internal(_)));
    }
}
