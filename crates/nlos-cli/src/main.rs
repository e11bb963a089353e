//! `nlos`: the command-line tool of the nlos phasor-field NLOS imaging toolkit.
//!
//! Parse ([`args`]), run one of the [`commands`], read, hand the numerics to `nlos-core`, write results and reports. Every
//! output goes through [`atomic`]: checked before the work, staged, renamed into place together
//! at the end. Exit status: 0 success; 1 internal failure (a bug, a full disk); 2 bad input,
//! flags or paths (as clap's usage errors); 130 / 143 interrupted by SIGINT / SIGTERM.

use std::process::ExitCode;

use clap::Parser;

mod args;
mod commands;
mod engine;
mod figures;
mod report;
mod scene;
mod term;

use args::{Cli, Command};
use commands::{
    aperture, demo, fresnel_error, info, paper, preprocess, propagate, psf, reconstruct,
    report as report_cmd, sampling, simulate, wdf,
};
use nlos_cli::io::atomic;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version go to stdout with status 0; usage errors to stderr with 2.
            let _ = e.print();
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    if let Err(e) = atomic::install_signal_handlers() {
        term::err(&format!(
            "warning: cannot install the interrupt handlers: {e}"
        ));
    }
    // Every output of the run is staged and renamed into place together at the end: a failed
    // or interrupted run leaves the old files (atomic module docs).
    let tx = match atomic::Transaction::begin() {
        Ok(tx) => tx,
        Err(e) => {
            term::err(&format!("error: {e}"));
            return ExitCode::from(1);
        }
    };
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&cli)));
    match outcome {
        Ok(Ok(())) => match tx.commit() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                term::err(&format!("error: {e}"));
                ExitCode::from(1)
            }
        },
        Ok(Err(e)) => {
            drop(tx);
            term::err(&format!("error: {}", message(&e)));
            ExitCode::from(exit_code(&e))
        }
        Err(_) => {
            drop(tx);
            term::err(
                "error: internal failure (a bug in nlos, please report it); no output written",
            );
            ExitCode::from(1)
        }
    }
}

/// The error and its causes, `: `-separated, leaving out a cause whose text the message
/// already holds (typed errors that print their source).
fn message(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg
}

/// Exit status of a failed run: 1 for internal failures (a bug, or the machine: disk full, out
/// of memory), 2 for what the user controls (bad input, flags, paths).
fn exit_code(e: &anyhow::Error) -> u8 {
    use std::io::ErrorKind as K;
    for cause in e.chain() {
        if let Some(g) = cause.downcast_ref::<nlos_gpu::GpuError>() {
            return match g {
                nlos_gpu::GpuError::Device { .. }
                | nlos_gpu::GpuError::Execution { .. }
                | nlos_gpu::GpuError::Core(nlos_core::NlosError::Internal(_)) => 1,
                _ => 2,
            };
        }
        if let Some(n) = cause.downcast_ref::<nlos_core::NlosError>() {
            return if matches!(n, nlos_core::NlosError::Internal(_)) {
                1
            } else {
                2
            };
        }
        if let Some(io) = cause.downcast_ref::<std::io::Error>() {
            return match io.kind() {
                K::StorageFull
                | K::OutOfMemory
                | K::WriteZero
                | K::QuotaExceeded
                | K::FileTooLarge
                | K::ResourceBusy
                | K::Interrupted
                | K::Other => 1,
                _ => 2,
            };
        }
    }
    2
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Propagate(args) => propagate::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Wdf(args) => wdf::run(args),
        Command::Paper(args) => paper::run(args),
        Command::Psf(args) => psf::run_psf(args),
        Command::FresnelError(args) => fresnel_error::run_fresnel_error(args),
        Command::Sampling(args) => sampling::run_sampling(args),
        Command::Aperture(args) => aperture::run_aperture(args),
        Command::Simulate(args) => simulate::run_simulate(args),
        Command::Reconstruct(args) => reconstruct::run_reconstruct(args),
        Command::Info(args) => info::run_info(args),
        Command::Preprocess(args) => preprocess::run(args),
        Command::Report(args) => report_cmd::run(args),
    }
}
