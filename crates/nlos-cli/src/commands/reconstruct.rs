//! `nlos reconstruct`: phasor-field reconstruction of a time-resolved capture (paper Eqs. 11–14,
//! docs/equations.md §5).
//!
//! Checks its flags and the capture's metadata before reading the counts, estimates memory before
//! large allocations (refusing above `--max-memory`), and writes nothing when it fails: output
//! paths are checked up front and every file is replaced atomically.
//!
//! ## LCT / f-k captures
//! Their first ~600 bins hold the direct bounce off the wall (93.7 % of the counts of
//! `lct_data_diffuse_s.mat`), which would swamp the hidden scene: reconstruct them with
//! `--trim-bins 600`, as LCT's reference code does (`z_trim = 600`). Their bin width is not in
//! the file: the reader uses LCT's 4 ps unless `--bin-width V --unit s|m` says otherwise.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use ndarray::s;
use nlos_cli::io::capture::{self as capture_io, CaptureFile, CaptureMeta, TimeSource};
use nlos_cli::io::npy;
use nlos_core::Complex64;
use nlos_core::transient::capture::{Acquisition, C_M_PER_S, Transient};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    Depths, ReconMethod, ReconOptions, Reconstruction, ReconstructionPlan, global_threads,
    reconstruct,
};
use nlos_gpu::GpuReconstructor;
use serde::Serialize;

use crate::args::{BackendArg, ReconstructArgs};
use crate::commands::recon_choice::{self, CandidateReport, PredictedReport};
use crate::commands::transient::{
    Peak, apply_threads, capture_warnings, check_trim, check_wavelength_bins, memory_limit, mip,
    note_capture_input, parse_depths, peak, plan_for, progress_bar, read_counts, read_options,
    write_volume_exr,
};
use crate::engine::{BackendReport, Choice, choose, npy_error};
use crate::figures::{MapStyle, plane_map};
use crate::report::{self, finite, human_bytes, write_json};
use crate::term;

/// Zeroes the first `n` bins (checked against the time axis).
fn trim(capture: &mut CaptureFile, n: usize) -> Result<()> {
    check_trim(n, capture.data.dim().2)?;
    if n > 0 {
        capture.data.slice_mut(s![.., .., ..n]).fill(0.0);
        capture
            .notes
            .push(format!("the first {n} time bins were zeroed (--trim-bins)"));
    }
    Ok(())
}

/// Depths of the `--json` report.
#[derive(Debug, Serialize)]
struct DepthsReport {
    count: usize,
    start_m: f64,
    stop_m: f64,
    step_m: f64,
    values_m: Vec<f64>,
}

/// The capture part of a report.
#[derive(Debug, Serialize)]
struct CaptureReport {
    format: String,
    /// `[ny, nx, nt]`.
    shape: [usize; 3],
    acquisition: &'static str,
    laser_m: Option<[f64; 3]>,
    wall_dx_m: f64,
    wall_dy_m: f64,
    t0_m: f64,
    bin_m: f64,
    bin_s: f64,
    time_source: TimeSource,
    trimmed_bins: usize,
    notes: Vec<String>,
}

/// Memory accounting of a run (bytes).
#[derive(Debug, Serialize)]
struct MemoryReport {
    /// The capture's f32 counts.
    capture_bytes: u64,
    /// The reconstruction plan's estimate (phasor field, spectra, lanes, volume).
    reconstruction_bytes: u64,
    /// Conversions and encoded bytes of the output files, at most one at a time.
    outputs_bytes: u64,
    /// The sum, checked against the limit before the reconstruction allocates.
    total_estimate_bytes: u64,
    limit_bytes: u64,
    limit_source: String,
}

/// The `--json` report of `nlos reconstruct`.
#[derive(Debug, Serialize)]
struct ReconstructReport {
    command: &'static str,
    version: &'static str,
    input: String,
    output: String,
    exr: Option<String>,
    mip: Option<String>,
    complex: Option<String>,
    capture: CaptureReport,
    /// The preprocessing steps applied after reading (`--unsnake`, `--t0-from-peak`,
    /// `--time-window`, `--bin-time`, `--bin-space`), one line each, in order.
    preprocessing: Vec<String>,
    wavelength_m: f64,
    cycles: f64,
    pulse_sigma_m: f64,
    method: &'static str,
    method_reason: &'static str,
    backend: BackendReport,
    spectrum_threshold: f64,
    frequencies_kept: usize,
    frequencies_total: usize,
    frequency_range_cycles_per_m: [Option<f64>; 2],
    wavelength_range_m: [Option<f64>; 2],
    depths: DepthsReport,
    /// `[nz, ny, nx]`.
    output_shape: [usize; 3],
    output_x_range_m: [f64; 2],
    output_y_range_m: [f64; 2],
    /// Padded FFT shape `[npy, npx]`.
    padding: [usize; 2],
    memory: MemoryReport,
    threads: usize,
    /// The brightest voxel (`null` for an all-zero volume, which has none).
    peak_x_m: Option<f64>,
    peak_y_m: Option<f64>,
    peak_z_m: Option<f64>,
    /// `[iz, iy, ix]`.
    peak_index: Option<[usize; 3]>,
    peak_intensity: Option<f64>,
    brightest_plane_z_m: Option<f64>,
    /// Plan and reconstruction (s), no file I/O; with the method choice's predictions.
    wall_time_s: f64,
    /// Of `wall_time_s`: the first plan (s).
    plan_time_s: f64,
    /// Of `wall_time_s`: the method choice and the predicted errors it computes (s; 0 when no
    /// prediction is shown: no --json, --tolerance or --explain).
    choice_time_s: f64,
    phasor_time_s: f64,
    spectra_time_s: f64,
    depths_time_s: f64,
    read_time_s: f64,
    write_time_s: f64,
    total_time_s: f64,
    /// The chosen method's predicted error (`recon_choice`; computed whenever the JSON is
    /// written).
    predicted_error: Option<PredictedReport>,
    /// `--tolerance`, when given.
    tolerance: Option<f64>,
    /// The methods considered, with their predicted error and cost.
    candidates: Vec<CandidateReport>,
    warnings: Vec<String>,
}

/// Extra bytes the outputs need after the reconstruction, the largest one at a time: f64 copy
/// plus NPY bytes (16/voxel), EXR layers and encoding (≈ 16/voxel), complex128 copy plus bytes
/// (32/voxel).
fn outputs_bytes(args: &ReconstructArgs, voxels: u64) -> u64 {
    let mut b = voxels.saturating_mul(16);
    if args.exr.is_some() {
        b = b.max(voxels.saturating_mul(16));
    }
    if args.complex.is_some() {
        b = b.max(voxels.saturating_mul(32));
    }
    b
}

/// Runs `nlos reconstruct`. Nothing is written unless the reconstruction succeeded.
pub fn run_reconstruct(args: &ReconstructArgs) -> Result<()> {
    let t_all = Instant::now();
    note_capture_input(&args.input);
    // Flags first: a bad flag should not wait for a large file to load.
    let (pulse, depths) = check_flags(args)?;
    let tolerance = report::check_tolerance(args.tolerance)?;
    let (limit, limit_source) = memory_limit(args.max_memory.as_deref())?;
    check_outputs(args)?;
    apply_threads(args.threads)?;

    let t = Instant::now();
    let opts = read_options(&args.input, &args.capture, limit)?;
    // A paired capture (a laser spot per measurement) has its own path.
    if let Some(file) = nlos_cli::io::pairs::read_pairs(&args.input, &opts)? {
        return crate::commands::pairs::run(args, file, pulse, depths, tolerance, limit, t_all);
    }
    let name = args.input.display().to_string();
    // The metadata first (headers, sidecar, scalars, grids): every check it allows runs before
    // the counts are read, so a bad flag does not wait for (or run out of memory on) a large
    // file.
    crate::commands::preprocess::check_flags(&args.steps)?;
    // With preprocessing (the steps change the time axis and the wall), or a layout whose
    // metadata needs the counts (a flattened scan), the counts are read first, once: the checks
    // below then run on the capture as it will be reconstructed.
    let (meta, preprocessed) = if args.steps.any() || opts.meta_reads_counts() {
        let mut c = read_counts(&args.input, &opts, limit)?;
        let log = crate::commands::preprocess::apply(&mut c, &args.steps, &args.input, &opts)?;
        (c.meta(), Some((c, log)))
    } else {
        (capture_io::read_capture_meta(&args.input, &opts)?, None)
    };
    // What the reader assumed or left unused, said before anything runs.
    let capture_warnings = capture_warnings(&name, &meta.notes, args.quiet);
    check_wavelength_bins(pulse.wavelength_m(), &meta)?;
    check_trim(args.trim_bins, meta.shape[2])?;
    meta.check_read_memory(&args.input, limit)?;
    let options = ReconOptions::default()
        .with_method(args.method.into())
        .with_threshold(args.threshold)
        .with_memory_limit_bytes(u64::MAX)
        .with_keep_field(args.complex.is_some());
    let t_plan = Instant::now();
    let plan = plan_for(&meta, &pulse, depths, &options)
        .map_err(|e| anyhow!("{name}: cannot plan the reconstruction: {e}"))?;
    let plan_s = t_plan.elapsed().as_secs_f64();
    let first_memory = check_memory(args, &name, &meta, &plan, limit, limit_source.clone())?;

    let (mut capture, steps) = match preprocessed {
        Some((c, log)) => (c, log),
        None => (capture_io::read_capture(&args.input, &opts)?, Vec::new()),
    };
    trim(&mut capture, args.trim_bins)?;
    let capture_zero = capture.data.iter().all(|&v| v == 0.0);
    let capture_report = CaptureReport::new(&capture, args.trim_bins);
    let transient = capture
        .into_transient()
        .with_context(|| format!("{name}: invalid capture"))?;
    let read_s = t.elapsed().as_secs_f64() - plan_s;

    // The method by predicted error (with --tolerance), predicted for this capture's phasor
    // field; the candidates within the memory the first plan left. Only where something shows
    // the prediction (the JSON, --tolerance, --explain): on the shipped capture it costs about
    // as long as the reconstruction itself (15 against 13 ms).
    let t_choice = Instant::now();
    let wanted = args.json.is_some() || tolerance.is_some() || args.explain;
    let (plan, predicted, candidates, tolerance_warning) = if wanted {
        let room = limit
            .saturating_sub(first_memory.total_estimate_bytes - first_memory.reconstruction_bytes);
        let choice = recon_choice::choose(
            &recon_choice::Request {
                method: args.method,
                tolerance,
                meta: &meta,
                pulse: &pulse,
                depths,
                options: &options,
                memory_room: room,
            },
            plan,
            &transient,
        )
        .with_context(|| format!("{name}: cannot plan the reconstruction"))?;
        if args.explain {
            term::err(&recon_choice::explain(&choice));
        }
        // Said before the run, not after it.
        if let (Some(w), false) = (&choice.warning, args.quiet) {
            term::warn(w);
        }
        (
            choice.plan,
            Some(choice.predicted),
            choice.candidates,
            choice.warning,
        )
    } else {
        (plan, None, Vec::new(), None)
    };
    let choice_s = t_choice.elapsed().as_secs_f64();
    let (plan_only_s, plan_s) = (plan_s, plan_s + choice_s);
    let (nz, nyo, nxo) = plan.output_shape();
    let memory = check_memory(args, &name, &meta, &plan, limit, limit_source)?;

    let t = Instant::now();
    let (rec, mut warnings, backend) =
        reconstruct_volume(args, &name, &transient, &plan, capture_zero)?;
    let wall_time_s = t.elapsed().as_secs_f64() + plan_s;
    drop(transient);

    let t = Instant::now();
    write_outputs(args, &rec)?;
    let write_s = t.elapsed().as_secs_f64();

    let pk = peak(&rec.intensity, plan.output_grid(), plan.depths());
    warnings.extend(tolerance_warning);
    warnings.splice(0..0, capture_warnings);
    // An all-zero volume has no peak (its warning says why); otherwise where the peak lies may
    // say that the scene reaches beyond the volume.
    let found = pk.intensity > 0.0;
    if found {
        for w in peak_warnings(&pk, &plan) {
            if !args.quiet {
                term::warn(&w);
            }
            warnings.push(w);
        }
    }
    let band = plan.band().report();
    let g = plan.output_grid();
    let report = ReconstructReport {
        command: "reconstruct",
        version: env!("CARGO_PKG_VERSION"),
        input: name.clone(),
        output: args.output.display().to_string(),
        exr: args.exr.as_ref().map(|p| p.display().to_string()),
        mip: args.mip.as_ref().map(|p| p.display().to_string()),
        complex: args.complex.as_ref().map(|p| p.display().to_string()),
        capture: capture_report,
        preprocessing: steps,
        wavelength_m: pulse.wavelength_m(),
        cycles: pulse.cycles(),
        pulse_sigma_m: pulse.sigma_m(),
        method: plan.method().name(),
        method_reason: plan.reason(),
        backend,
        spectrum_threshold: args.threshold,
        frequencies_kept: band.kept,
        frequencies_total: band.total,
        frequency_range_cycles_per_m: [finite(band.f_min), finite(band.f_max)],
        wavelength_range_m: [finite(band.wavelength_min_m), finite(band.wavelength_max_m)],
        depths: DepthsReport {
            count: nz,
            start_m: depths.start,
            stop_m: plan.depths()[nz - 1],
            step_m: depths.step,
            values_m: plan.depths().to_vec(),
        },
        output_shape: [nz, nyo, nxo],
        output_x_range_m: [g.x.coord(0), g.x.coord(nxo - 1)],
        output_y_range_m: [g.y.coord(0), g.y.coord(nyo - 1)],
        padding: [plan.padded().0, plan.padded().1],
        memory,
        threads: global_threads(),
        peak_x_m: found.then_some(pk.x_m),
        peak_y_m: found.then_some(pk.y_m),
        peak_z_m: found.then_some(pk.z_m),
        peak_index: found.then_some(pk.index),
        peak_intensity: found.then(|| finite(pk.intensity)).flatten(),
        brightest_plane_z_m: found.then_some(pk.brightest_plane_z_m),
        wall_time_s,
        plan_time_s: plan_only_s,
        choice_time_s: if wanted { choice_s } else { 0.0 },
        phasor_time_s: rec.timings.phasor_s,
        spectra_time_s: rec.timings.spectra_s,
        depths_time_s: rec.timings.depths_s,
        read_time_s: read_s,
        write_time_s: write_s,
        total_time_s: t_all.elapsed().as_secs_f64(),
        predicted_error: predicted,
        tolerance,
        candidates,
        warnings,
    };
    if let Some(j) = &args.json {
        write_json(j, &report)?;
    }
    if !args.quiet {
        term::err(&report.summary());
    }
    Ok(())
}

/// The reconstruction on the backend `--backend` selects, with its progress bar; the plan's
/// warnings, and one more when the volume is all zeros (printed unless `--quiet`).
fn reconstruct_volume(
    args: &ReconstructArgs,
    name: &str,
    transient: &Transient,
    plan: &ReconstructionPlan,
    capture_zero: bool,
) -> Result<(Reconstruction, Vec<String>, BackendReport)> {
    if !args.quiet {
        for w in plan.warnings() {
            term::warn(w);
        }
    }
    let nz = plan.depths().len();
    let pb = progress_bar(Some(nz as u64), args.quiet, "reconstructing");
    let progress = |done: usize, _total: usize| pb.set_position(done as u64);
    let (rec, backend) = match build_backend(args.backend, plan)? {
        (Some(dev), report) => (
            dev.reconstruct(transient, Some(&progress))
                .map_err(|e| anyhow!("{name}: reconstruction failed on the GPU: {e}")),
            report,
        ),
        (None, report) => (
            reconstruct(transient, plan, Some(&progress))
                .map_err(|e| anyhow!("{name}: reconstruction failed: {e}")),
            report,
        ),
    };
    pb.finish_and_clear();
    let rec = rec?;
    let mut warnings = plan.warnings().to_vec();
    if rec.intensity.iter().all(|&v| v == 0.0) {
        let w = zero_volume_warning(capture_zero, args.trim_bins, plan.warnings());
        if !args.quiet {
            term::warn(&w);
        }
        warnings.push(w);
    }
    Ok((rec, warnings, backend))
}

/// The GPU reconstructor `--backend` selects for `plan` (`None`: the CPU), with the report. A
/// plan the GPU refuses fails under `gpu` (exit 2) and runs on the CPU under `auto`.
fn build_backend(
    requested: BackendArg,
    plan: &ReconstructionPlan,
) -> Result<(Option<GpuReconstructor>, BackendReport)> {
    let refusal = (plan.method() != ReconMethod::ConfocalFast).then(|| {
        format!(
            "the {} method runs on the CPU only (the GPU runs confocal-fast)",
            plan.method().name()
        )
    });
    let gpu = match choose(requested, refusal.as_deref())? {
        Choice::Cpu(reason) => return Ok((None, BackendReport::cpu(requested, reason))),
        Choice::Gpu(g) => g,
    };
    match GpuReconstructor::new(&gpu, plan) {
        Ok(r) => Ok((Some(r), BackendReport::gpu(requested, &gpu))),
        Err(e) if requested == BackendArg::Auto => Ok((
            None,
            BackendReport::cpu(requested, format!("the GPU refused the plan: {e}")),
        )),
        Err(e) => Err(e).context("--backend gpu"),
    }
}

impl ReconstructReport {
    /// The one-line summary printed unless `--quiet`.
    fn summary(&self) -> String {
        let [ny, nx, nt] = self.capture.shape;
        let zs = &self.depths.values_m;
        let peak = match (
            self.peak_x_m,
            self.peak_y_m,
            self.peak_z_m,
            self.brightest_plane_z_m,
        ) {
            (Some(x), Some(y), Some(z), Some(b)) => format!(
                "peak at (x, y, z) = ({x:.4}, {y:.4}, {z:.4}) m, brightest plane z = {b:.4} m"
            ),
            _ => "no peak (the volume is all zeros)".to_string(),
        };
        format!(
            "{} -> {}: {} ({}) on {nx} x {ny} x {nt}, {} depths {}..{} m, {}/{} frequencies; \
             {peak}; {:.3} s (read {:.3} s, write {:.3} s), memory estimate {}",
            self.input,
            self.output,
            self.method,
            self.backend.used,
            zs.len(),
            zs[0],
            zs[zs.len() - 1],
            self.frequencies_kept,
            self.frequencies_total,
            self.wall_time_s,
            self.read_time_s,
            self.write_time_s,
            human_bytes(self.memory.total_estimate_bytes)
        )
    }
}

/// Warnings on where the brightest voxel `pk` of a volume planned by `plan` lies: on its first
/// or last depth plane, or on the edge of the output window (the scene may reach beyond the
/// volume, and the true peak lie outside it), or outside the relay wall's lateral extent (seen
/// only at grazing angles, poorly localised).
fn peak_warnings(pk: &Peak, plan: &ReconstructionPlan) -> Vec<String> {
    let mut out = Vec::new();
    let (nz, ny, nx) = plan.output_shape();
    let [k, i, j] = pk.index;
    let zs = plan.depths();
    if nz >= 3 && (k == 0 || k == nz - 1) {
        out.push(format!(
            "the intensity peak lies on the {} depth plane (z = {:.4} m): the scene may reach \
             beyond the depth range {:.4}..{:.4} m; widen --depths to see whether it does",
            if k == 0 { "first" } else { "last" },
            zs[k],
            zs[0],
            zs[nz - 1]
        ));
    }
    if (ny >= 3 && (i == 0 || i == ny - 1)) || (nx >= 3 && (j == 0 || j == nx - 1)) {
        out.push(format!(
            "the intensity peak lies on the edge of the output window, at (x, y) = ({:.4}, \
             {:.4}) m: the scene may reach beyond it",
            pk.x_m, pk.y_m
        ));
    }
    let w = plan.wall_grid();
    let inside = |v: f64, a: &nlos_core::Grid1| {
        let (lo, hi) = (
            a.coord(0).min(a.coord(a.len() - 1)),
            a.coord(0).max(a.coord(a.len() - 1)),
        );
        let tol = 0.5 * a.spacing();
        v >= lo - tol && v <= hi + tol
    };
    if !(inside(pk.x_m, &w.x) && inside(pk.y_m, &w.y)) {
        out.push(format!(
            "the intensity peak at (x, y) = ({:.4}, {:.4}) m lies outside the relay wall \
             (x {:.4}..{:.4} m, y {:.4}..{:.4} m): points there are seen only at grazing angles \
             and poorly localised",
            pk.x_m,
            pk.y_m,
            w.x.coord(0),
            w.x.coord(w.x.len() - 1),
            w.y.coord(0),
            w.y.coord(w.y.len() - 1)
        ));
    }
    out
}

/// The flags that need no file, checked first (a bad flag should not wait for a large file to
/// load): the pulse, the depths and the spectrum threshold.
fn check_flags(args: &ReconstructArgs) -> Result<(Pulse, Depths)> {
    let pulse = Pulse::new(args.wavelength, args.cycles).map_err(|e| {
        anyhow!(
            "invalid --wavelength {} / --cycles {}: both must be > 0 (m, cycles) ({e})",
            args.wavelength,
            args.cycles
        )
    })?;
    let depths = parse_depths(&args.depths)?;
    if !(args.threshold > 0.0 && args.threshold < 1.0) {
        bail!(
            "invalid --threshold {}: must be in (0, 1) (relative pulse spectrum)",
            args.threshold
        );
    }
    Ok((pulse, depths))
}

/// Every output path checked before any work.
fn check_outputs(args: &ReconstructArgs) -> Result<()> {
    report::check_outputs(&[
        ("--output", Some(args.output.as_path())),
        ("--exr", args.exr.as_deref()),
        ("--mip", args.mip.as_deref()),
        ("--complex", args.complex.as_deref()),
        ("--json", args.json.as_deref()),
    ])?;
    if args.output == Path::new("-") {
        bail!("--output -: the volume needs a file path");
    }
    Ok(())
}

/// The memory estimate (capture, reconstruction, outputs) against the limit, before the counts
/// are read.
fn check_memory(
    args: &ReconstructArgs,
    name: &str,
    meta: &CaptureMeta,
    plan: &ReconstructionPlan,
    limit: u64,
    limit_source: String,
) -> Result<MemoryReport> {
    let (nz, nyo, nxo) = plan.output_shape();
    let voxels = (nz * nyo * nxo) as u64;
    let capture_bytes = meta.data_bytes();
    let memory = MemoryReport {
        capture_bytes,
        reconstruction_bytes: plan.memory_bytes(),
        outputs_bytes: outputs_bytes(args, voxels),
        total_estimate_bytes: capture_bytes
            .saturating_add(plan.memory_bytes())
            .saturating_add(outputs_bytes(args, voxels)),
        limit_bytes: limit,
        limit_source,
    };
    if memory.total_estimate_bytes > limit {
        bail!(
            "{name}: the reconstruction needs an estimated {} ({} bytes: capture {}, \
             reconstruction {}, outputs {}) for {nz} depths of {nxo} x {nyo}, above the memory \
             limit of {} ({} bytes, {}); use fewer depths, bin the capture, or raise --max-memory",
            human_bytes(memory.total_estimate_bytes),
            memory.total_estimate_bytes,
            human_bytes(memory.capture_bytes),
            human_bytes(memory.reconstruction_bytes),
            human_bytes(memory.outputs_bytes),
            human_bytes(limit),
            limit,
            memory.limit_source
        );
    }
    Ok(memory)
}

impl CaptureReport {
    fn new(capture: &CaptureFile, trimmed_bins: usize) -> Self {
        let (ny, nx, nt) = capture.data.dim();
        CaptureReport {
            format: capture.format.name().to_string(),
            shape: [ny, nx, nt],
            acquisition: capture.acquisition.name(),
            laser_m: match capture.acquisition {
                Acquisition::NonConfocal { laser } => Some(laser),
                Acquisition::Confocal => None,
            },
            wall_dx_m: capture.wall.x.spacing(),
            wall_dy_m: capture.wall.y.spacing(),
            t0_m: capture.t0_m,
            bin_m: capture.bin_m,
            bin_s: capture.bin_m / C_M_PER_S,
            time_source: capture.time_source,
            trimmed_bins,
            notes: capture.notes.clone(),
        }
    }
}

/// Why a reconstructed volume is all zeros.
fn zero_volume_warning(capture_zero: bool, trim_bins: usize, plan_warnings: &[String]) -> String {
    let why = if capture_zero {
        format!(
            "the capture is all zeros{}",
            if trim_bins > 0 {
                " after --trim-bins"
            } else {
                ""
            }
        )
    } else if plan_warnings.is_empty() {
        "no counts reach the requested depths with the kept frequencies".to_string()
    } else {
        format!("see the warnings above: {}", plan_warnings.join("; "))
    };
    format!("the reconstructed volume is all zeros: {why}")
}

/// Writes the volume, EXR, MIP and complex field of `rec`.
fn write_outputs(args: &ReconstructArgs, rec: &Reconstruction) -> Result<()> {
    let plan = &rec.plan;
    let vol64 = rec.intensity.mapv(f64::from);
    npy::write_f64(&args.output, &vol64.view().into_dyn()).map_err(npy_error)?;
    drop(vol64);
    if let Some(path) = &args.exr {
        write_volume_exr(path, &rec.intensity, plan.depths())?;
    }
    if let Some(path) = &args.mip {
        let m = mip(&rec.intensity);
        let (z0, z1) = (plan.depths()[0], plan.depths()[plan.depths().len() - 1]);
        plane_map(
            path,
            m.view(),
            plan.output_grid(),
            &format!(
                "max over z = {z0:.3}..{z1:.3} m of |U|^2 (lambda_c = {} m, {})",
                plan.pulse().wavelength_m(),
                plan.method().name()
            ),
            "|U|^2 (arb.)",
            MapStyle::Intensity,
        )?;
    }
    if let (Some(path), Some(field)) = (&args.complex, &rec.field) {
        let f64s = field.mapv(|c| Complex64::new(f64::from(c.re), f64::from(c.im)));
        npy::write_complex128(path, &f64s.view().into_dyn()).map_err(npy_error)?;
    }
    Ok(())
}
