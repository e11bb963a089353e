//! The test harness of the GPU tests (theirs is `harness = false`): libtest's output format,
//! and tests that cannot run for want of an adapter reported as ignored, never as passed.
//! Used by this crate's and the CLI's GPU tests; not part of the library's API.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::process::ExitCode;

use crate::Gpu;

/// A GPU test: panics on failure.
pub type Test = fn(&Gpu);

/// Runs `tests` on the adapter [`Gpu::new`] finds, reporting as libtest does. Arguments: a
/// substring filter, `--list`. Without an adapter every test is reported ignored ("skipped: no
/// adapter") and the run succeeds, unless `NLOS_GPU_REQUIRED=1`, where they fail.
pub fn run(tests: &[(&str, Test)]) -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let filter = args.iter().find(|a| !a.starts_with('-')).cloned();
    let selected: Vec<&(&str, Test)> = tests
        .iter()
        .filter(|(name, _)| filter.as_ref().is_none_or(|f| name.contains(f.as_str())))
        .collect();
    if args.iter().any(|a| a == "--list") {
        for (name, _) in &selected {
            println!("{name}: test");
        }
        return ExitCode::SUCCESS;
    }
    let required = std::env::var("NLOS_GPU_REQUIRED").is_ok_and(|v| v == "1");
    println!("\nrunning {} tests", selected.len());
    let gpu = match Gpu::new() {
        Ok(g) => g,
        Err(e) => {
            for (name, _) in &selected {
                if required {
                    println!("test {name} ... FAILED");
                } else {
                    println!("test {name} ... ignored, skipped: no adapter");
                }
            }
            println!("\nno GPU adapter: {e}");
            return if required {
                println!(
                    "NLOS_GPU_REQUIRED=1: the GPU tests must run\n\ntest result: FAILED. 0 \
                     passed; {} failed; 0 ignored; 0 measured; 0 filtered out\n",
                    selected.len()
                );
                ExitCode::FAILURE
            } else {
                println!(
                    "\ntest result: ok. 0 passed; 0 failed; {} ignored; 0 measured; 0 filtered \
                     out\n",
                    selected.len()
                );
                ExitCode::SUCCESS
            };
        }
    };
    println!("adapter: {}", gpu.adapter());
    let mut failed = Vec::new();
    for (name, test) in &selected {
        let ok = catch_unwind(AssertUnwindSafe(|| test(&gpu))).is_ok();
        println!("test {name} ... {}", if ok { "ok" } else { "FAILED" });
        if !ok {
            failed.push(*name);
        }
    }
    let passed = selected.len() - failed.len();
    println!(
        "\ntest result: {}. {passed} passed; {} failed; 0 ignored; 0 measured; {} filtered out\n",
        if failed.is_empty() { "ok" } else { "FAILED" },
        failed.len(),
        tests.len() - selected.len()
    );
    if failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        println!("failures: {failed:?}");
        ExitCode::FAILURE
    }
}
