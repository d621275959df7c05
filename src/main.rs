//! The `grm` command line. Errors are reported through `anyhow` here only.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
