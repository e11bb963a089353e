//! Preprocessing of raw captures (issue 13): the steps of [`PreprocessFlags`] on a capture as
//! read ([`apply`], used by `nlos reconstruct` before `--trim-bins`), and `nlos preprocess`,
//! which writes the cleaned capture. The numerics are `nlos_core::transient::preprocess`'s and
//! `Transient::bin_time` / `bin_space`.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use nlos_cli::io::capture::{self as capture_io, CaptureFile, CaptureFormat};
use nlos_core::transient::capture::{C_M_PER_S, Transient};
use nlos_core::transient::preprocess::{
    SnakeAxis, align_to_peaks, apply_mask, shift_time_zero, time_window, unsnake,
};
use serde::Serialize;

use crate::args::{PreprocessArgs, PreprocessFlags, SnakeArg, T0UnitArg};
use crate::commands::transient::{
    capture_warnings, memory_limit, note_capture_input, read_counts, read_options,
};
use crate::report::{check_output, write_json};
use crate::term;

/// `--time-window START:END` as bins.
fn parse_window(s: &str) -> Result<(usize, usize)> {
    let bad = || {
        anyhow!(
            "invalid --time-window '{s}': expected START:END, whole time bins with START < END \
             (0-based, END excluded)"
        )
    };
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let (a, b): (usize, usize) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if a >= b {
        return Err(bad());
    }
    Ok((a, b))
}

/// Checks the flags that need no file (a bad flag should not wait for a large file to load).
pub fn check_flags(steps: &PreprocessFlags) -> Result<()> {
    if let Some(w) = &steps.time_window {
        parse_window(w)?;
    }
    Ok(())
}

/// Applies the steps (in the order of [`PreprocessFlags`]) to `capture`; returns the log, one
/// line per step, which is also added to the capture's notes.
pub fn apply(
    capture: &mut CaptureFile,
    steps: &PreprocessFlags,
    input: &Path,
    opts: &capture_io::ReadOptions,
) -> Result<Vec<String>> {
    if !steps.any() {
        return Ok(Vec::new());
    }
    let name = &input.display().to_string();
    let ctx = |step: &str| format!("{name}: {step}");
    // The counts are moved, not copied (a raw capture can be most of the memory).
    let mut t = Transient::new(
        std::mem::take(&mut capture.data),
        capture.wall,
        capture.t0_m,
        capture.bin_m,
        capture.acquisition,
    )
    .with_context(|| format!("{name}: invalid capture"))?;
    let mut log = Vec::new();
    if let Some(axis) = steps.unsnake {
        let a = match axis {
            SnakeArg::X => SnakeAxis::X,
            SnakeArg::Y => SnakeAxis::Y,
        };
        let (o, line) = unsnake(&t, a).with_context(|| ctx("--unsnake"))?;
        t = o;
        log.push(line);
    }
    if let Some(source) = &steps.mask {
        let (ny, nx) = t.grid().shape();
        let raw = capture_io::read_wall_array(input, opts, "--mask", source, [ny, nx])
            .with_context(|| ctx("--mask"))?;
        let (o, line) =
            apply_mask(&t, raw.mapv(|v| v != 0.0).view()).with_context(|| ctx("--mask"))?;
        t = o;
        capture_io::warn(&mut capture.notes, &line);
        log.push(line);
    }
    if steps.t0_from_peak {
        let (o, _, line) = align_to_peaks(&t).with_context(|| ctx("--t0-from-peak"))?;
        t = o;
        log.push(line);
    }
    if let Some(source) = &steps.t0_shifts {
        let (ny, nx) = t.grid().shape();
        let raw = capture_io::read_wall_array(input, opts, "--t0-shifts", source, [ny, nx])
            .with_context(|| ctx("--t0-shifts"))?;
        let unit = steps.t0_unit.unwrap_or(T0UnitArg::Bins);
        let to_m = match unit {
            T0UnitArg::Bins => t.bin_m(),
            T0UnitArg::S => C_M_PER_S,
            T0UnitArg::Ps => C_M_PER_S * 1e-12,
            T0UnitArg::M => 1.0,
        };
        let t0 = raw.mapv(|v| v * to_m);
        let (o, line) = shift_time_zero(&t, t0.view()).with_context(|| ctx("--t0-shifts"))?;
        t = o;
        log.push(format!("{line}; calibration '{source}' in {unit:?}"));
    }
    if let Some(w) = &steps.time_window {
        let (a, b) = parse_window(w)?;
        let (o, line) = time_window(&t, a, b).with_context(|| ctx("--time-window"))?;
        t = o;
        log.push(line);
    }
    if let Some(k) = steps.bin_time {
        let nt = t.nt();
        t = t.bin_time(k).with_context(|| ctx("--bin-time"))?;
        log.push(format!(
            "time bins summed in groups of {k}: {nt} -> {} bins of {} m",
            t.nt(),
            t.bin_m()
        ));
    }
    if let Some(k) = steps.bin_space {
        let (ny, nx) = t.grid().shape();
        t = t.bin_space(k).with_context(|| ctx("--bin-space"))?;
        let (ny2, nx2) = t.grid().shape();
        log.push(format!(
            "wall points summed in {k} x {k} blocks: {nx} x {ny} -> {nx2} x {ny2} points at {} m",
            t.grid().x.spacing()
        ));
    }
    capture.t0_m = t.t0_m();
    capture.bin_m = t.bin_m();
    capture.wall = *t.grid();
    capture.acquisition = t.acquisition();
    capture.data = t.into_data();
    capture
        .notes
        .extend(log.iter().map(|l| format!("preprocessed: {l}")));
    Ok(log)
}

/// `nlos preprocess --json`.
#[derive(Debug, Serialize)]
struct PreprocessReport {
    command: &'static str,
    version: &'static str,
    input: String,
    output: String,
    format: &'static str,
    /// `[ny, nx, nt]` read and written.
    shape_in: [usize; 3],
    shape_out: [usize; 3],
    t0_m: f64,
    bin_m: f64,
    wall_spacing_m: [f64; 2],
    /// One line per step, in the order applied.
    steps: Vec<String>,
    warnings: Vec<String>,
    notes: Vec<String>,
    wall_time_s: f64,
}

/// Runs `nlos preprocess`: read (with the capture flags), clean, write atomically.
pub fn run(args: &PreprocessArgs) -> Result<()> {
    let t_all = Instant::now();
    note_capture_input(&args.input);
    check_flags(&args.steps)?;
    if !args.steps.any() {
        bail!(
            "nothing to do: give at least one of --unsnake, --mask, --t0-from-peak, \
             --t0-shifts, --time-window, --bin-time, --bin-space"
        );
    }
    let format = crate::commands::simulate::output_format(&args.output)?;
    if args.output == Path::new("-") {
        bail!("--output -: the capture needs a file path");
    }
    check_output("--output", &args.output)?;
    if format == CaptureFormat::NpyJson {
        check_output(
            "--output's JSON sidecar",
            &capture_io::sidecar_path(&args.output),
        )?;
    }
    if let Some(j) = &args.json {
        check_output("--json", j)?;
    }
    let (limit, _) = memory_limit(args.max_memory.as_deref())?;
    let opts = read_options(&args.input, &args.capture, limit)?;
    let name = args.input.display().to_string();
    let mut capture = read_counts(&args.input, &opts, limit)?;
    let warnings = capture_warnings(&name, &capture.notes, args.quiet);
    let (ny, nx, nt) = capture.data.dim();
    let steps = apply(&mut capture, &args.steps, &args.input, &opts)?;
    capture.format = format;
    capture_io::write_capture(&args.output, &capture, format)?;
    let (ny2, nx2, nt2) = capture.data.dim();
    if !args.quiet {
        term::err(&format!(
            "{name} -> {}: {} step(s): {}",
            args.output.display(),
            steps.len(),
            steps.join("; ")
        ));
    }
    if let Some(j) = &args.json {
        let report = PreprocessReport {
            command: "preprocess",
            version: env!("CARGO_PKG_VERSION"),
            input: name,
            output: args.output.display().to_string(),
            format: format.name(),
            shape_in: [ny, nx, nt],
            shape_out: [ny2, nx2, nt2],
            t0_m: capture.t0_m,
            bin_m: capture.bin_m,
            wall_spacing_m: [capture.wall.x.spacing(), capture.wall.y.spacing()],
            steps,
            warnings,
            notes: capture.notes.clone(),
            wall_time_s: t_all.elapsed().as_secs_f64(),
        };
        write_json(j, &report)?;
    }
    Ok(())
}
