//! The `railgreen` binary: [`railgreen::main`].

fn main() -> std::process::ExitCode {
    railgreen::main()
}
