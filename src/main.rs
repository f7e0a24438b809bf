//! The `auvtrack` command line.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // Die quietly when the reader of stdout goes away (`auvtrack plan ... | head`), as Unix
    // tools do, instead of panicking on the failed write. Run directories are crash-safe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of one signal before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = auvtrack::cli::Cli::parse();
    match auvtrack::cli::run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(auvtrack::cli::exit_code(&err))
        }
    }
}
