//! The `auvtrack` command line.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = auvtrack::cli::Cli::parse();
    match auvtrack::cli::run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(auvtrack::cli::exit_code(&err))
        }
    }
}
