//! `nlos reconstruct` on a paired capture (a laser spot and a sensor point per measurement;
//! issue 13): tal exhaustive or paired HDF5, an NPY whose sidecar lists `pairs`, a MAT file
//! with `--lasers`. The method is `--pairs` (core `reconstruct_pairs`): laser scans through the
//! non-confocal path, the direct sum over pairs, or the midpoint approximation with its error
//! bound; everything runs on the CPU.

use std::time::Instant;

use anyhow::{Result, anyhow, bail};
use ndarray::s;
use nlos_cli::io::capture::CaptureFormat;
use nlos_cli::io::npy;
use nlos_cli::io::pairs::PairsFile;
use nlos_core::Complex64;
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    Depths, PairOptions, PairReconstruction, ReconMethod, global_threads, reconstruct_pairs,
};
use serde::Serialize;

use crate::args::{BackendArg, ReconMethodArg, ReconstructArgs};
use crate::commands::transient::{capture_warnings, check_trim, mip, peak, write_volume_exr};
use crate::engine::npy_error;
use crate::figures::{MapStyle, plane_map};
use crate::report::{finite, write_json};
use crate::term;

/// The capture part of the report.
#[derive(Debug, Serialize)]
struct PairsCaptureReport {
    format: CaptureFormat,
    measurements: usize,
    distinct_laser_spots: usize,
    time_bins: usize,
    bin_m: f64,
    t0_m: f64,
    max_half_separation_m: f64,
    confocal: bool,
    laser_scans_available: bool,
    notes: Vec<String>,
}

/// The midpoint path's part of the report.
#[derive(Debug, Serialize)]
struct MidpointJson {
    bound_total: f64,
    path_error_m: f64,
    phase_bound: f64,
    amplitude_bound: f64,
    fill: f64,
    merged_pairs: usize,
    confocal_method: &'static str,
}

/// `nlos reconstruct --json` of a paired capture.
#[derive(Debug, Serialize)]
struct PairsReport {
    command: &'static str,
    version: &'static str,
    input: String,
    output: String,
    capture: PairsCaptureReport,
    wavelength_m: f64,
    cycles: f64,
    pairs_method: &'static str,
    method_reason: String,
    laser_scans: usize,
    midpoint: Option<MidpointJson>,
    frequencies_kept: usize,
    output_shape: [usize; 3],
    output_x_range_m: [f64; 2],
    output_y_range_m: [f64; 2],
    depths_m: Vec<f64>,
    peak_x_m: Option<f64>,
    peak_y_m: Option<f64>,
    peak_z_m: Option<f64>,
    peak_intensity: Option<f64>,
    predicted_error: Option<f64>,
    predicted_error_reason: String,
    tolerance: Option<f64>,
    threads: usize,
    reconstruct_time_s: f64,
    total_time_s: f64,
    warnings: Vec<String>,
}

/// The flags of `reconstruct` that a paired capture cannot take, refused by name.
fn check_pair_flags(args: &ReconstructArgs) -> Result<ReconMethod> {
    if args.backend == BackendArg::Gpu {
        bail!(
            "--backend gpu: a paired capture is reconstructed on the CPU (the GPU backend takes \
             gridded captures); use --backend auto or cpu"
        );
    }
    if args.steps.any() {
        bail!(
            "the preprocessing steps (--unsnake, --mask, --t0-from-peak, --t0-shifts, \
             --time-window, --bin-time, --bin-space) take gridded captures; a paired capture \
             takes --trim-bins only"
        );
    }
    Ok(match args.method {
        ReconMethodArg::Auto => ReconMethod::Auto,
        ReconMethodArg::Fast => ReconMethod::ConfocalFast,
        ReconMethodArg::Exact => ReconMethod::ConfocalExact,
        ReconMethodArg::NonConfocal => bail!(
            "--method non-confocal: a paired capture's laser scans run the non-confocal path \
             by themselves (--pairs laser-scans); --method fast|exact picks the midpoint \
             path's confocal method"
        ),
    })
}

/// Runs `nlos reconstruct` on the paired capture `file` read from `args.input`.
pub fn run(
    args: &ReconstructArgs,
    mut file: PairsFile,
    pulse: Pulse,
    depths: Depths,
    tolerance: Option<f64>,
    limit: u64,
    t_all: Instant,
) -> Result<()> {
    let confocal_method = check_pair_flags(args)?;
    let name = args.input.display().to_string();
    let mut warnings = capture_warnings(&name, &file.notes, args.quiet);
    let nt = file.capture.nt();
    check_trim(args.trim_bins, nt)?;
    if args.trim_bins > 0 {
        let c = &file.capture;
        let mut data = c.data().to_owned();
        data.slice_mut(s![.., ..args.trim_bins]).fill(0.0);
        file.capture = nlos_core::transient::pairs::PairedCapture::new(
            data,
            c.lasers().to_vec(),
            c.sensors().to_vec(),
            c.t0_m(),
            c.bin_m(),
        )?;
        file.notes.push(format!(
            "the first {} time bins were zeroed (--trim-bins)",
            args.trim_bins
        ));
    }
    let capture = &file.capture;
    let predict = args.json.is_some() || tolerance.is_some() || args.explain;
    let options = PairOptions::default()
        .with_method(args.pairs.into())
        .with_confocal_method(confocal_method)
        .with_keep_field(args.complex.is_some())
        .with_tolerance(tolerance)
        .with_predict(predict)
        .with_memory_limit_bytes(limit)
        .with_threshold(args.threshold);
    let t = Instant::now();
    let rec = reconstruct_pairs(capture, &pulse, depths, &options)
        .map_err(|e| anyhow!("{name}: cannot reconstruct the paired capture: {e}"))?;
    let reconstruct_s = t.elapsed().as_secs_f64();
    if args.explain {
        term::err(&explain(&rec));
    }
    if let (Some(tol), Some(p)) = (tolerance, rec.predicted_error)
        && p > tol
    {
        let w = format!(
            "the {} path's predicted error {p:.3e} is above the tolerance {tol:e} ({})",
            rec.method.name(),
            rec.predicted_reason
        );
        if !args.quiet {
            term::warn(&w);
        }
        warnings.push(w);
    }
    write_outputs(args, &rec, &pulse)?;
    let pk = peak(&rec.intensity, &rec.output, &rec.depths);
    let found = pk.intensity > 0.0;
    let (nz, nyo, nxo) = rec.intensity.dim();
    let report = PairsReport {
        command: "reconstruct",
        version: env!("CARGO_PKG_VERSION"),
        input: name.clone(),
        output: args.output.display().to_string(),
        capture: PairsCaptureReport {
            format: file.format,
            measurements: capture.len(),
            distinct_laser_spots: capture.distinct_lasers().len(),
            time_bins: nt,
            bin_m: capture.bin_m(),
            t0_m: capture.t0_m(),
            max_half_separation_m: capture.max_half_separation_m(),
            confocal: capture.is_confocal(),
            laser_scans_available: capture.has_laser_scans(),
            notes: file.notes.clone(),
        },
        wavelength_m: pulse.wavelength_m(),
        cycles: pulse.cycles(),
        pairs_method: rec.method.name(),
        method_reason: rec.reason.clone(),
        laser_scans: rec.scans,
        midpoint: rec.midpoint.as_ref().map(|m| MidpointJson {
            bound_total: m.error.total,
            path_error_m: m.error.path_m,
            phase_bound: m.error.phase,
            amplitude_bound: m.error.amplitude,
            fill: m.fill,
            merged_pairs: m.merged,
            confocal_method: m.plan.method().name(),
        }),
        frequencies_kept: rec.band.len(),
        output_shape: [nz, nyo, nxo],
        output_x_range_m: [rec.output.x.coord(0), rec.output.x.coord(nxo - 1)],
        output_y_range_m: [rec.output.y.coord(0), rec.output.y.coord(nyo - 1)],
        depths_m: rec.depths.clone(),
        peak_x_m: found.then_some(pk.x_m),
        peak_y_m: found.then_some(pk.y_m),
        peak_z_m: found.then_some(pk.z_m),
        peak_intensity: found.then(|| finite(pk.intensity)).flatten(),
        predicted_error: rec.predicted_error,
        predicted_error_reason: rec.predicted_reason.clone(),
        tolerance,
        threads: global_threads(),
        reconstruct_time_s: reconstruct_s,
        total_time_s: t_all.elapsed().as_secs_f64(),
        warnings,
    };
    if let Some(j) = &args.json {
        write_json(j, &report)?;
    }
    if !args.quiet {
        let peak = if found {
            format!(
                "peak at (x, y, z) = ({:.4}, {:.4}, {:.4}) m",
                pk.x_m, pk.y_m, pk.z_m
            )
        } else {
            "no peak (the volume is all zeros)".into()
        };
        let err = rec
            .predicted_error
            .map_or(String::new(), |p| format!(", predicted error {p:.3e}"));
        term::err(&format!(
            "{name} -> {}: paired capture ({} measurements, {} laser spots), {} ({}) into {nz} \
             x {nyo} x {nxo}; {peak}{err}; {:.3} s",
            args.output.display(),
            capture.len(),
            capture.distinct_lasers().len(),
            rec.method.name(),
            rec.reason,
            report.total_time_s
        ));
    }
    Ok(())
}

/// `--explain`: the method, why, and what its error is.
fn explain(rec: &PairReconstruction) -> String {
    let mut s = format!(
        "paired capture: {} ({})\n  predicted error: {} ({})",
        rec.method.name(),
        rec.reason,
        rec.predicted_error
            .map_or("none".to_string(), |p| format!("{p:.3e}")),
        rec.predicted_reason
    );
    if let Some(m) = &rec.midpoint {
        s.push_str(&format!(
            "\n  midpoint bound {:.3e} (path error <= {:.3e} m, phase {:.3e}, amplitude {:.3e}); \
             fill {:.4}, {} pairs merged; confocal method {}",
            m.error.total,
            m.error.path_m,
            m.error.phase,
            m.error.amplitude,
            m.fill,
            m.merged,
            m.plan.method().name()
        ));
    }
    s
}

/// The volume (NPY), and the EXR, MIP and complex field where asked for.
fn write_outputs(args: &ReconstructArgs, rec: &PairReconstruction, pulse: &Pulse) -> Result<()> {
    let vol64 = rec.intensity.mapv(f64::from);
    npy::write_f64(&args.output, &vol64.view().into_dyn()).map_err(npy_error)?;
    drop(vol64);
    if let Some(path) = &args.exr {
        write_volume_exr(path, &rec.intensity, &rec.depths)?;
    }
    if let Some(path) = &args.mip {
        let m = mip(&rec.intensity);
        let (z0, z1) = (rec.depths[0], rec.depths[rec.depths.len() - 1]);
        plane_map(
            path,
            m.view(),
            &rec.output,
            &format!(
                "max over z = {z0:.3}..{z1:.3} m of |U|^2 (lambda_c = {} m, pairs: {})",
                pulse.wavelength_m(),
                rec.method.name()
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
