//! `fastmpc`: fly the simulated quadrotor (`fly`). Each subcommand is one
//! variant of [`Command`] and one module under `commands/`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands {
    pub mod fly;
}

#[derive(Debug, Parser)]
#[command(
    name = "fastmpc",
    version,
    about = "Fast MPC for a quadrotor among obstacles (Greatwood and Richards 2013)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fly a scenario with the paper's convexifiers; print a table (or JSON) and write plots.
    Fly(commands::fly::FlyArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Fly(args) => commands::fly::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
