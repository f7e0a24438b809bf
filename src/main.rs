//! The `auvtrack` command line.

use std::process::ExitCode;

use clap::error::ErrorKind;
use clap::Parser;

fn main() -> ExitCode {
    // Die quietly when the reader of stdout goes away (`auvtrack plan ... | head`), as Unix
    // tools do, instead of panicking on the failed write. Run directories are crash-safe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of one signal before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match auvtrack::cli::Cli::try_parse() {
        Ok(cli) => cli,
        // --help, --version, and the help of a bare `auvtrack`.
        Err(e)
            if !e.use_stderr()
                || e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand =>
        {
            e.exit()
        }
        Err(e) => {
            // clap's first paragraph names the flag and what is wrong; usage and tips follow.
            let text = e.render().to_string();
            let first: Vec<&str> = text
                .lines()
                .take_while(|l| !l.trim().is_empty())
                .map(str::trim)
                .collect();
            eprintln!("{} (`--help` lists the flags)", first.join(" "));
            return ExitCode::from(2);
        }
    };
    match auvtrack::cli::run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(auvtrack::cli::exit_code(&err))
        }
    }
}
