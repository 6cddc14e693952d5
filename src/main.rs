//! `stride`: the command line of the trainer. The CLI plus glue; the work is in the crates.

mod balance;
mod cli;
mod error;
mod motion;
mod output;
mod report;
mod run_dir;

use std::process::ExitCode;

use clap::Parser;

use crate::cli::{Cli, Command};
use crate::error::BadInput;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) if error::is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("stride: {err:#}");
            if err.downcast_ref::<BadInput>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Balance(args) => balance::run(&args),
        Command::Motion(command) => motion::run(&command),
        Command::Report { dir } => report::run(&dir),
    }
}
