//! The `railgreen` binary: [`railgreen_cli::main`].

fn main() -> std::process::ExitCode {
    railgreen_cli::main()
}
