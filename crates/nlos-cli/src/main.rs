//! `nlos`: the command-line tool of the nlos phasor-field NLOS imaging toolkit.
//!
//! Thin by design: parse ([`cli`]), read ([`npy`]), hand the numerics to `nlos-core`
//! ([`engine`]), write results and reports ([`report`]). Exit status: 0 success, 1 runtime
//! error, 2 usage error.

use std::process::ExitCode;

use clap::Parser;

mod cli;
mod cmd_analysis;
mod cmd_capture;
mod cmd_demo;
mod cmd_paper;
mod cmd_propagate;
mod cmd_wdf;
mod engine;
mod figures;
mod paper_nlos;
mod report;
mod scene;
mod term;

use cli::{Cli, Command};
use nlos_cli::npy;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version go to stdout with status 0; usage errors to stderr with 2.
            let _ = e.print();
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            term::err(&format!("error: {e:#}"));
            ExitCode::from(1)
        }
    }
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Propagate(args) => cmd_propagate::run(args),
        Command::Demo(args) => cmd_demo::run(args),
        Command::Wdf(args) => cmd_wdf::run(args),
        Command::Paper(args) => cmd_paper::run(args),
        Command::Psf(args) => cmd_analysis::run_psf(args),
        Command::FresnelError(args) => cmd_analysis::run_fresnel_error(args),
        Command::Sampling(args) => cmd_analysis::run_sampling(args),
        Command::Aperture(args) => cmd_analysis::run_aperture(args),
        Command::Simulate(args) => cmd_capture::run_simulate(args),
        Command::Reconstruct(args) => cmd_capture::run_reconstruct(args),
        Command::Info(args) => cmd_capture::run_info(args),
    }
}
