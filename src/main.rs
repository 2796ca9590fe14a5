//! The railfault binary: parse, run, print errors with their chain, map them to exit codes
//! (0 ok, 2 bad input or missing device, 128 + signal when stopped by SIGINT/SIGTERM/SIGHUP,
//! 1 anything else).

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = railfault::cli::Cli::parse();
    railfault::commands::install_signal_handlers();
    match railfault::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            if let Some(hint) = railfault::commands::hint(&e) {
                eprintln!("hint: {hint}");
            }
            ExitCode::from(railfault::commands::exit_code(&e))
        }
    }
}
