//! `nlos demo`: the README's main job. Simulates the built-in "NLOS" letters behind a corner
//! (confocal capture, docs/equations.md §5), reconstructs it with the phasor-field fast path
//! (paper Eq. 14), writes the volume, its maximum-intensity projection and a JSON report, and
//! compares the result with the truth (peak depth, MIP correlation with the true albedo). Then
//! it runs the propagator check of the earlier demo: a complex-source-point beam propagated by
//! RS-I and compared with its closed form, written into `beam/` (`--n` and `--precision` apply
//! to this part only).
//!
//! Files in the output folder: `report.json` (both parts), `volume.npy` (float64 |U|², shape
//! (nz, ny, nx)), `mip.png`, `albedo.png` (the truth on the wall grid), and
//! `beam/{input,output,reference}.npy` with `beam/report.json`.

use std::fs;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::ValueEnum;
use ndarray::Array2;
use nlos_cli::io::npy;
use nlos_core::analysis::aperture::image_quality;
use nlos_core::analysis::targets::LetterTarget;
use nlos_core::metrics::rel_l2_where;
use nlos_core::transient::capture::{Acquisition, SimOptions, simulate};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{Depths, ReconOptions, ReconstructionPlan, reconstruct};
use nlos_core::{
    Direction, Grid2, KernelKind, Plan, PropagationMethod, PropagationOptions, Sampling,
};
use serde::Serialize;

use crate::args::{BackendArg, DemoArgs};
use crate::commands::recon_choice::PredictedReport;
use crate::commands::transient::{letters_scene, memory_limit, mip, peak, progress_bar};
use crate::engine::{self, Field, Planned, Spec, npy_error};
use crate::figures::{MapStyle, plane_map};
use crate::report::{PlanSummary, RunReport, finite, human_bytes, write_json};
use crate::scene::CspBeam;
use crate::term;

/// Which parts of the demo run (`all` by default; see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum DemoScene {
    /// The letters reconstruction, then the beam check.
    #[default]
    All,
    /// The NLOS letters: simulate, reconstruct, compare with the truth.
    Letters,
    /// The complex-source-point beam propagated by RS-I against its closed form.
    Beam,
}

/// Letters demo: wall points per side (the capture is `WALL_N × WALL_N × NT`).
const WALL_N: usize = 64;
/// Side of the scanned wall square (m), first to last sample: spacing 1/63 m ≈ 1.6 cm.
const WALL_SIZE_M: f64 = 1.0;
/// Time bins and their width (m of optical path: 5 mm ≈ 16.7 ps); 2.56 m of path.
const NT: usize = 512;
const BIN_M: f64 = 0.005;
/// Letters box (m) and its depth (m).
const LETTERS_WIDTH_M: f64 = 0.6;
const LETTERS_HEIGHT_M: f64 = 0.26;
const LETTERS_Z_M: f64 = 0.5;
/// Virtual pulse: λ_c = 6 cm ≈ 3.8 wall spacings (docs/equations.md §5.2: λ_c ≥ 2–3 Δ), 4 cycles.
const LAMBDA_C_M: f64 = 0.06;
const CYCLES: f64 = 4.0;
/// Depths of the volume (m).
const Z_START_M: f64 = 0.3;
const Z_STOP_M: f64 = 0.7;
const Z_STEP_M: f64 = 0.01;

/// The letters part of `report.json`.
#[derive(Debug, Serialize)]
struct LettersReport {
    scene: String,
    text: &'static str,
    letters_width_m: f64,
    letters_height_m: f64,
    truth_z_m: f64,
    acquisition: &'static str,
    /// `[ny, nx, nt]`.
    capture_shape: [usize; 3],
    wall_size_m: f64,
    wall_spacing_m: f64,
    bin_m: f64,
    scatterers: usize,
    #[serde(flatten)]
    plan: PlanSummary,
    depth_start_m: f64,
    depth_stop_m: f64,
    depth_step_m: f64,
    peak_x_m: f64,
    peak_y_m: f64,
    peak_z_m: f64,
    peak_z_error_m: f64,
    brightest_plane_z_m: f64,
    /// Pearson correlation of the MIP with the true albedo sampled on the wall grid.
    mip_correlation: Option<f64>,
    memory_estimate_bytes: u64,
    /// The reconstruction's predicted error against the discrete phasor-field integral.
    predicted_error: PredictedReport,
    simulate_time_s: f64,
    /// Plan and reconstruction (s).
    wall_time_s: f64,
    volume: String,
    mip: String,
    albedo: String,
    warnings: Vec<String>,
}

/// The beam part of `report.json` (the full report is `beam/report.json`).
#[derive(Debug, Serialize)]
struct BeamSummary {
    report: String,
    rel_l2_error: Option<f64>,
    rel_l2_error_full_grid: Option<f64>,
}

/// `report.json` of the demo.
#[derive(Debug, Serialize)]
struct TopReport {
    command: &'static str,
    version: &'static str,
    scene: &'static str,
    letters: Option<LettersReport>,
    beam: Option<BeamSummary>,
    total_time_s: f64,
}

/// Runs `nlos demo` (all parts).
pub fn run(args: &DemoArgs) -> Result<()> {
    run_with(args, args.scene)
}

/// Runs the parts of `nlos demo` that `scene` selects.
pub fn run_with(args: &DemoArgs, scene: DemoScene) -> Result<()> {
    let t_all = Instant::now();
    fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create the directory", args.out.display()))?;
    let letters = match scene {
        DemoScene::All | DemoScene::Letters => Some(run_letters(&args.out)?),
        DemoScene::Beam => None,
    };
    let beam = match scene {
        DemoScene::All | DemoScene::Beam => {
            let dir = args.out.join("beam");
            let (rel, rel_full) = run_beam(args, &dir)?;
            Some(BeamSummary {
                report: dir.join("report.json").display().to_string(),
                rel_l2_error: finite(rel),
                rel_l2_error_full_grid: finite(rel_full),
            })
        }
        DemoScene::Letters => None,
    };
    let report = TopReport {
        command: "demo",
        version: env!("CARGO_PKG_VERSION"),
        scene: match scene {
            DemoScene::All => "all",
            DemoScene::Letters => "letters",
            DemoScene::Beam => "beam",
        },
        letters,
        beam,
        total_time_s: t_all.elapsed().as_secs_f64(),
    };
    write_json(&args.out.join("report.json"), &report)?;
    term::out(&format!(
        "wrote {} ({:.2} s in all)",
        args.out.display(),
        report.total_time_s
    ));
    Ok(())
}

/// Simulates, reconstructs and scores the letters scene; writes its files into `dir`.
/// Writes the demo's letters files into `dir`: the volume (NPY), its MIP and the true albedo
/// (PNGs); returns their paths.
fn write_letters_files(
    dir: &Path,
    intensity: &ndarray::Array3<f32>,
    m: &Array2<f64>,
    truth: &Array2<f64>,
    grid: &Grid2,
) -> Result<(std::path::PathBuf, std::path::PathBuf, std::path::PathBuf)> {
    let (volume, mip_png, albedo_png) = (
        dir.join("volume.npy"),
        dir.join("mip.png"),
        dir.join("albedo.png"),
    );
    let vol64 = intensity.mapv(f64::from);
    npy::write_f64(&volume, &vol64.view().into_dyn()).map_err(npy_error)?;
    plane_map(
        &mip_png,
        m.view(),
        grid,
        &format!(
            "NLOS letters at z = {LETTERS_Z_M} m: max over z of |U|^2 (lambda_c = \
             {LAMBDA_C_M} m)"
        ),
        "|U|^2 (arb.)",
        MapStyle::Intensity,
    )?;
    plane_map(
        &albedo_png,
        truth.view(),
        grid,
        "true albedo on the wall grid",
        "albedo",
        MapStyle::Intensity,
    )?;
    Ok((volume, mip_png, albedo_png))
}

fn run_letters(dir: &Path) -> Result<LettersReport> {
    let spacing = WALL_SIZE_M / (WALL_N - 1) as f64;
    let wall = Grid2::square(WALL_N, spacing)?;
    let target = LetterTarget::nlos(LETTERS_WIDTH_M, LETTERS_HEIGHT_M);
    let scene = letters_scene(&target, &wall, LETTERS_Z_M)?;
    let scatterers = scene.scatterers()?.len();
    let t = Instant::now();
    let pb = progress_bar(None, false, "simulating the letters");
    let capture = simulate(
        &scene,
        &wall,
        Acquisition::Confocal,
        &SimOptions::new(NT, BIN_M),
    );
    pb.finish_and_clear();
    let capture = capture.context("cannot simulate the letters scene")?;
    let simulate_time_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let pulse = Pulse::new(LAMBDA_C_M, CYCLES)?;
    let (limit, _) = memory_limit(None)?;
    let plan = ReconstructionPlan::new(
        &capture,
        &pulse,
        Depths::new(Z_START_M, Z_STOP_M, Z_STEP_M),
        &ReconOptions::default().with_memory_limit_bytes(limit),
    )
    .context("cannot plan the letters reconstruction")?;
    let (nz, _, _) = plan.output_shape();
    let pb = progress_bar(Some(nz as u64), false, "reconstructing");
    let progress = |done: usize, _: usize| pb.set_position(done as u64);
    let rec = reconstruct(&capture, &plan, Some(&progress));
    pb.finish_and_clear();
    let rec = rec.context("cannot reconstruct the letters")?;
    let wall_time_s = t.elapsed().as_secs_f64();
    let predicted_error = PredictedReport::of(&plan, &capture)
        .context("cannot predict the letters reconstruction's error")?;

    let grid = plan.output_grid();
    let pk = peak(&rec.intensity, grid, plan.depths());
    let m = mip(&rec.intensity);
    let truth: Array2<f64> = target.albedo(grid)?;
    // Pearson correlation of the MIP with the true albedo.
    let (r, _) = image_quality(m.view(), truth.view())?;

    let (volume, mip_png, albedo_png) = write_letters_files(dir, &rec.intensity, &m, &truth, grid)?;
    let rep = LettersReport {
        scene: format!(
            "built-in letters \"NLOS\", {LETTERS_WIDTH_M} x {LETTERS_HEIGHT_M} m box at z = \
             {LETTERS_Z_M} m, albedo 1 on the strokes; noiseless confocal capture with falloff"
        ),
        text: "NLOS",
        letters_width_m: LETTERS_WIDTH_M,
        letters_height_m: LETTERS_HEIGHT_M,
        truth_z_m: LETTERS_Z_M,
        acquisition: "confocal",
        capture_shape: [WALL_N, WALL_N, NT],
        wall_size_m: WALL_SIZE_M,
        wall_spacing_m: spacing,
        bin_m: BIN_M,
        scatterers,
        plan: PlanSummary::new(&plan),
        depth_start_m: Z_START_M,
        depth_stop_m: plan.depths()[nz - 1],
        depth_step_m: Z_STEP_M,
        peak_x_m: pk.x_m,
        peak_y_m: pk.y_m,
        peak_z_m: pk.z_m,
        peak_z_error_m: pk.z_m - LETTERS_Z_M,
        brightest_plane_z_m: pk.brightest_plane_z_m,
        mip_correlation: finite(r),
        memory_estimate_bytes: plan.memory_bytes(),
        predicted_error,
        simulate_time_s,
        wall_time_s,
        volume: volume.display().to_string(),
        mip: mip_png.display().to_string(),
        albedo: albedo_png.display().to_string(),
        warnings: plan.warnings().to_vec(),
    };
    for w in &rep.warnings {
        term::warn(w);
    }
    term::out(&format!(
        "NLOS letters ({LETTERS_WIDTH_M} x {LETTERS_HEIGHT_M} m) at z = {LETTERS_Z_M} m behind a \
         corner: confocal capture {WALL_N} x {WALL_N} x {NT} (wall {WALL_SIZE_M} m, bins \
         {BIN_M} m), {scatterers} scatterers, simulated in {simulate_time_s:.3} s"
    ));
    term::out(&format!(
        "reconstructed {nz} depths {Z_START_M}..{} m ({}, lambda_c {LAMBDA_C_M} m, {}/{} \
         frequencies, memory estimate {}) in {wall_time_s:.3} s",
        rep.depth_stop_m,
        rep.plan.method,
        rep.plan.frequencies_kept,
        rep.plan.frequencies_total,
        human_bytes(rep.memory_estimate_bytes),
    ));
    term::out(&format!(
        "peak depth {:.3} m (truth {LETTERS_Z_M} m, error {:+.3} m); MIP vs true albedo \
         correlation {r:.3}",
        pk.z_m, rep.peak_z_error_m
    ));
    Ok(rep)
}

/// Wavelength (m): HeNe, as in the diffractio comparison (scripts/peer_diffractio.py).
const WAVELENGTH: f64 = 0.6328e-6;
/// Sample spacing (m), below λ/2 so that the kernel samples never alias.
const SPACING: f64 = 0.3e-6;
/// Rayleigh range of the beam (m).
const RAYLEIGH_RANGE: f64 = 20e-6;
/// Propagation distance (m), from the source plane z = 0.
const DISTANCE: f64 = 40e-6;
/// The error is measured where the reference is at least this fraction of its peak.
const REGION_THRESHOLD: f64 = 1e-3;

/// What the demo propagated.
#[derive(Debug, Serialize)]
struct SceneReport {
    name: &'static str,
    field: &'static str,
    wavelength_m: f64,
    rayleigh_range_m: f64,
    waist_m: f64,
    spacing_m: f64,
    n: usize,
    z_input_m: f64,
    z_output_m: f64,
    method_requested: &'static str,
    method_auto_resolves_to: &'static str,
    error_region: String,
}

/// `report.json` of the demo.
#[derive(Debug, Serialize)]
struct DemoReport {
    command: &'static str,
    version: &'static str,
    input: String,
    output: String,
    reference: String,
    #[serde(flatten)]
    run: RunReport,
    rel_l2_error: Option<f64>,
    rel_l2_error_full_grid: Option<f64>,
    scene: SceneReport,
}

/// The complex-source-point beam check, written into `dir`; returns the relative L2 errors
/// (region, full grid).
fn run_beam(args: &DemoArgs, dir: &Path) -> Result<(f64, f64)> {
    let beam = CspBeam {
        wavelength_m: WAVELENGTH,
        rayleigh_range_m: RAYLEIGH_RANGE,
    };
    let n = args.n;
    let grid = Grid2::square(n, SPACING).context("invalid --n")?;
    let input = beam.sample(&grid, 0.0);
    let reference = beam.sample(&grid, DISTANCE);

    let spec = Spec {
        kernel: KernelKind::Rs1,
        direction: Direction::Forward,
        wavelength: WAVELENGTH,
        z: DISTANCE,
        dx: SPACING,
        dy: None,
        options: PropagationOptions::default()
            .with_method(PropagationMethod::Fft)
            .with_sampling(Sampling::Auto)
            .with_precision(args.precision.into())
            .with_strict(false),
        out_n: None,
        out_nx: None,
        out_ny: None,
        out_center_x: 0.0,
        out_center_y: None,
    };
    // What the planner would pick by itself (fft: Δ < λ/2, nothing aliases).
    let auto = Plan::new_2d(
        grid,
        grid,
        spec.kernel()?,
        spec.options.with_method(PropagationMethod::Auto),
    )
    .context("cannot plan the propagation")?;

    let field = Field::D2(input);
    field.check_finite().context("the built-in scene")?;
    let planned = Planned::new(&spec, &field)?;
    for w in &planned.warnings {
        term::warn(w);
    }
    let outcome = engine::execute(planned, &field, BackendArg::Cpu)?;

    let peak = reference.iter().map(|c| c.norm()).fold(0.0, f64::max);
    let rel = rel_l2_where(outcome.output.iter(), reference.iter(), |m| {
        m >= REGION_THRESHOLD * peak
    });
    let rel_full = rel_l2_where(outcome.output.iter(), reference.iter(), |_| true);

    fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create the directory", dir.display()))?;
    let path = |name: &str| dir.join(name);
    npy::write_complex128(&path("input.npy"), &field.view_dyn()).map_err(npy_error)?;
    npy::write_complex128(&path("output.npy"), &outcome.output.view()).map_err(npy_error)?;
    npy::write_complex128(&path("reference.npy"), &reference.view().into_dyn())
        .map_err(npy_error)?;

    let run = RunReport::new(&spec, &outcome);
    let report = DemoReport {
        command: "demo",
        version: env!("CARGO_PKG_VERSION"),
        input: path("input.npy").display().to_string(),
        output: path("output.npy").display().to_string(),
        reference: path("reference.npy").display().to_string(),
        rel_l2_error: finite(rel),
        rel_l2_error_full_grid: finite(rel_full),
        scene: SceneReport {
            name: "complex-source-point beam",
            field: "U(rho, z) = e^{jkR_c}/R_c, R_c = sqrt(rho^2 + q^2), q = z - j z_R, \
                    Im R_c <= 0 (exact Helmholtz solution; stored up to the factor e^{-k z_R})",
            wavelength_m: WAVELENGTH,
            rayleigh_range_m: RAYLEIGH_RANGE,
            waist_m: beam.waist_m(),
            spacing_m: SPACING,
            n,
            z_input_m: 0.0,
            z_output_m: DISTANCE,
            method_requested: spec.options.method.name(),
            method_auto_resolves_to: auto.method().name(),
            error_region: format!("|U_ref| >= {REGION_THRESHOLD:e} max |U_ref|"),
        },
        run,
    };
    let report_path = path("report.json");
    write_json(&report_path, &report)?;

    let r = &report.run;
    term::out(&format!(
        "complex-source-point beam, {n} x {n} samples of {SPACING:e} m, wavelength {WAVELENGTH:e} m, \
         z_R = {RAYLEIGH_RANGE:e} m, propagated z = 0 -> {DISTANCE:e} m with kernel {}",
        r.kernel
    ));
    term::out(&format!(
        "method {} (auto resolves to {}), sampling {}, precision {}, padding {:?}",
        r.method,
        auto.method().name(),
        r.sampling,
        r.precision,
        r.padding
    ));
    term::out(&format!(
        "time {:.3} ms (plan {:.3} ms, propagate {:.3} ms)",
        r.wall_time_s * 1e3,
        r.plan_time_s * 1e3,
        r.propagate_time_s * 1e3
    ));
    term::out(&format!(
        "relative L2 error vs closed form: {rel:.3e} (|U_ref| >= {REGION_THRESHOLD:e} max), \
         {rel_full:.3e} (full grid)"
    ));
    Ok((rel, rel_full))
}
