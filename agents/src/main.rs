//! The `virl` command line.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = virl_agents::commands::Cli::parse();
    match virl_agents::commands::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
