//! `nlos psf`: the point-spread function and lateral resolution of a finite relay wall (paper
//! section 3) on a user's own setup.
//!
//! Every analysis command validates all of its flags first (ranges in the messages, nothing
//! computed or written on bad input), then computes with `nlos-core`, then writes its outputs
//! atomically: PNG figures (x across, +y up, units on the axes, colour bar), EXR float32 data (row
//! 0 = largest y, so that image viewers also show +y up) and a JSON report whose keys carry their
//! units.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use ndarray::Array2;
use nlos_core::analysis::aperture::Wall;
use nlos_core::analysis::psf::{
    PsfPlane, PsfSetup, ResolutionMap, ResolutionMapSpec, bandwidth, resolution, resolution_map,
};
use nlos_core::{Grid1, Grid2};
use serde::Serialize;

use crate::args::PsfArgs;
use crate::commands::wall::{
    ApertureSpec, BandReport, Fraunhofer, GridReport, MAX_WALL_SAMPLES, PSF_PNG_DECADES,
    WallReport, WallSpec, band_report, fraunhofer, normalised, parse_list, parse_target, positive,
    spectrum_png, target_window, wall_from_args, wall_report, write_exr,
};
use crate::figures::{self, MapStyle};
use crate::report::{check_outputs, finite, write_json};
use crate::term;

#[derive(Debug, Serialize)]
struct PsfReport {
    command: &'static str,
    version: &'static str,
    wavelength_m: f64,
    wall: WallReport,
    target_x_m: f64,
    target_y_m: f64,
    target_z_m: f64,
    window: GridReport,
    fwhm_x_m: Option<f64>,
    fwhm_y_m: Option<f64>,
    peak_x_m: f64,
    peak_y_m: f64,
    /// Peak of |field|^2; the field Δ² Σ T h h* is dimensionless (h = e^{jkr}/r in 1/m).
    peak_intensity: f64,
    /// The predicted relative L2 error of the focused field (the focusing propagation's plan,
    /// against the point sum over the wall samples).
    predicted_error: crate::report::PredictedErrorReport,
    /// About twice it: the intensity's (`2e + e²`).
    predicted_intensity_error: Option<f64>,
    /// The tolerance the focusing propagation was planned for.
    tolerance: Option<f64>,
    /// The focusing plans considered.
    candidates: Vec<crate::report::CandidateReport>,
    /// The focusing plan's warnings (a predicted error above the tolerance, under-sampling).
    warnings: Vec<String>,
    #[serde(flatten)]
    fraunhofer: Fraunhofer,
    #[serde(flatten)]
    band: BandReport,
    #[serde(flatten)]
    diffraction: crate::commands::wall::DiffractionReport,
    /// The PSF, spectrum and reporting (no file I/O), s.
    wall_time_s: f64,
    files: Vec<String>,
}

#[derive(Debug, Serialize)]
struct MapEntry {
    x_m: f64,
    y_m: f64,
    z_m: f64,
    fwhm_x_m: Option<f64>,
    fwhm_y_m: Option<f64>,
    peak_x_m: f64,
    peak_y_m: f64,
    /// The predicted relative L2 error of the focused field (`null`: none could be made).
    predicted_error: Option<f64>,
    #[serde(flatten)]
    fraunhofer: Fraunhofer,
    /// The target's effective numerical aperture per axis.
    effective_na_x: f64,
    effective_na_y: f64,
    /// FWHM over the diffraction limit `0.886 λ/(2 NA(x_t, z))`.
    fwhm_x_over_diffraction: Option<f64>,
    fwhm_y_over_diffraction: Option<f64>,
}

#[derive(Debug, Serialize)]
struct MapReport {
    command: &'static str,
    version: &'static str,
    mode: &'static str,
    wavelength_m: f64,
    wall: WallReport,
    window: GridReport,
    xs_m: Vec<f64>,
    ys_m: Vec<f64>,
    depths_m: Vec<f64>,
    /// Entries in the order depth, then y, then x (x fastest).
    entries: Vec<MapEntry>,
    wall_time_s: f64,
    files: Vec<String>,
}

fn psf_outputs(args: &PsfArgs) -> Result<Vec<String>> {
    check_outputs(&[
        ("--json", args.json.as_deref()),
        ("--png", args.png.as_deref()),
        ("--spectrum-png", args.spectrum_png.as_deref()),
        ("--exr", args.exr.as_deref()),
    ])
}

/// Runs `nlos psf`.
pub fn run_psf(args: &PsfArgs) -> Result<()> {
    let wall = wall_from_args(&args.wall)?;
    let ap = ApertureSpec::from_args(&args.aperture, &wall)?;
    let files = psf_outputs(args)?;
    if args.map {
        return run_psf_map(args, &wall, &ap, files);
    }
    let text = args.target.as_deref().context("--target is required")?;
    let target = parse_target(text)?;
    let window = target_window(&wall, args.window_n, &target)?;
    let tolerance = crate::report::check_tolerance(args.tolerance)?;

    let start = Instant::now();
    let setup = PsfSetup {
        wall: Wall::new(wall.grid, ap.aperture.clone()),
        wavelength_m: wall.wavelength_m,
        window: Some(window),
    };
    let plane = PsfPlane::with_tolerance(&setup, target.z_m, tolerance)?;
    let plan = plane.focus_plan();
    if args.explain {
        term::err(&crate::report::explain(plan));
    }
    let warnings: Vec<String> = plan
        .diagnostics()
        .warnings
        .iter()
        .map(ToString::to_string)
        .collect();
    if !args.quiet {
        for w in &warnings {
            term::warn(w);
        }
    }
    let p = plane.psf(target.x_m, target.y_m)?;
    let r = resolution(&p)?;
    let b = bandwidth(&p)?;
    let covered = nlos_core::analysis::psf::covered_band(&p, wall.wavelength_m)?;
    let t = setup.wall.transmission()?;
    let na = nlos_core::analysis::psf::effective_na(&setup.wall.grid, t.view(), target)?;
    let wall_rep = wall_report(&wall, &ap.aperture, ap.mask_file.clone())?;
    let d = (wall_rep.aperture_width_x_m, wall_rep.aperture_width_y_m);
    let report = PsfReport {
        command: "psf",
        version: env!("CARGO_PKG_VERSION"),
        wavelength_m: wall.wavelength_m,
        target_x_m: target.x_m,
        target_y_m: target.y_m,
        target_z_m: target.z_m,
        window: GridReport::from(&window),
        fwhm_x_m: r.fwhm_x_m.and_then(finite),
        fwhm_y_m: r.fwhm_y_m.and_then(finite),
        peak_x_m: r.peak.x_m,
        peak_y_m: r.peak.y_m,
        peak_intensity: r.peak.value,
        predicted_error: crate::report::PredictedErrorReport::from(&p.predicted_error),
        predicted_intensity_error: p
            .predicted_error
            .relative_l2
            .map(|e| 2.0 * e + e * e)
            .and_then(finite),
        tolerance: finite(plan.tolerance()),
        candidates: crate::report::CandidateReport::list(plan),
        warnings,
        fraunhofer: fraunhofer(wall.wavelength_m, target.z_m, d, (r.fwhm_x_m, r.fwhm_y_m)),
        band: band_report(&b, wall.half_side_m, target.z_m, wall.wavelength_m),
        diffraction: crate::commands::wall::DiffractionReport::new(
            &covered,
            &na,
            wall.wavelength_m,
            (r.fwhm_x_m, r.fwhm_y_m),
        ),
        wall: wall_rep,
        wall_time_s: start.elapsed().as_secs_f64(),
        files,
    };

    let sub = format!(
        "target ({}, {}, {}) m, lambda = {} m",
        target.x_m, target.y_m, target.z_m, wall.wavelength_m
    );
    if let Some(path) = &args.png {
        figures::plane_map(
            path,
            normalised(&p.intensity).view(),
            &window,
            &format!("PSF, paper Eq. 16 ({sub})"),
            "PSF (normalised, log)",
            MapStyle::IntensityLog(PSF_PNG_DECADES),
        )?;
    }
    if let Some(path) = &args.spectrum_png {
        spectrum_png(
            path,
            &b,
            wall.wavelength_m,
            &format!("Spectrum of the focused field ({sub})"),
        )?;
    }
    if let Some(path) = &args.exr {
        write_exr(
            path,
            &[
                ("psf".into(), p.intensity.clone()),
                ("field_re".into(), p.field.mapv(|c| c.re)),
                ("field_im".into(), p.field.mapv(|c| c.im)),
            ],
        )?;
    }
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let f = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{:.4}", v * 100.0));
        term::out(&format!(
            "psf {sub}: FWHM x {} cm, y {} cm (Fraunhofer 0.886 lambda z/D {:.4} cm, ratio x {}); \
             peak ({:.4}, {:.4}) m; bandwidth: radial 95 % {:.2} cycles/m, nu_x 10 % half \
             width {:.2} cycles/m; {:.3} s",
            f(report.fwhm_x_m),
            f(report.fwhm_y_m),
            report.fraunhofer.fraunhofer_fwhm_x_m * 100.0,
            report
                .fraunhofer
                .fwhm_x_over_fraunhofer
                .map_or("n/a".into(), |v| format!("{v:.4}")),
            report.peak_x_m,
            report.peak_y_m,
            b.radial_radius_cycles_per_m,
            b.nu_x_half_width_cycles_per_m,
            report.wall_time_s
        ));
    }
    Ok(())
}

/// Samples of margin beyond the outermost target of a map's window: the PSF's main lobe and
/// its half-maximum crossings stay inside it (the FWHM is a few samples where the wall
/// resolves, and grows off the wall).
const MAP_MARGIN_SAMPLES: f64 = 16.0;

/// One axis of a map's output window: the wall's axis extended, on its nodes, to every target
/// `targets` (m, finite) plus [`MAP_MARGIN_SAMPLES`]; at most [`MAX_WALL_SAMPLES`] samples.
fn map_axis(flag: &str, wall: &Grid1, targets: &[f64]) -> Result<Grid1> {
    let d = wall.spacing();
    let (x0, n) = (wall.coord(0), wall.len() as f64);
    let (mut lo, mut hi) = (0.0f64, n - 1.0);
    for &t in targets {
        if !t.is_finite() {
            bail!("invalid {flag}: target position {t} must be finite (m)");
        }
        let k = (t - x0) / d;
        if k < 0.0 {
            lo = lo.min((k - MAP_MARGIN_SAMPLES).floor());
        }
        if k > n - 1.0 {
            hi = hi.max((k + MAP_MARGIN_SAMPLES).ceil());
        }
    }
    let samples = hi - lo + 1.0;
    if samples > MAX_WALL_SAMPLES as f64 {
        bail!(
            "invalid {flag}: the targets need an output window of {samples} samples along this \
             axis (the wall and every target, {MAP_MARGIN_SAMPLES} samples of margin); at most \
             {MAX_WALL_SAMPLES}: bring the targets closer to the wall"
        );
    }
    Ok(Grid1::new(samples as usize, d, x0 + 0.5 * (lo + hi) * d)?)
}

fn run_psf_map(
    args: &PsfArgs,
    wall: &WallSpec,
    ap: &ApertureSpec,
    files: Vec<String>,
) -> Result<()> {
    if args.spectrum_png.is_some() {
        bail!("--spectrum-png applies to a single PSF, not to --map");
    }
    let list = |flag: &str, v: &Option<String>| -> Result<Vec<f64>> {
        parse_list(flag, v.as_deref().unwrap_or_default())
    };
    let xs = list("--xs", &args.xs)?;
    let ys = list("--ys", &args.ys)?;
    let depths = list("--depths", &args.depths)?;
    // Targets outside the wall are allowed (resolution is lost there): the output window then
    // spans the wall and every target with a margin, on the wall's sample nodes.
    let window = Grid2::new(
        map_axis("--xs", &wall.grid.x, &xs)?,
        map_axis("--ys", &wall.grid.y, &ys)?,
    );
    for &z in &depths {
        positive("resolution map depth z (m)", z).context("invalid --depths")?;
    }
    let start = Instant::now();
    let setup = PsfSetup {
        wall: Wall::new(wall.grid, ap.aperture.clone()),
        wavelength_m: wall.wavelength_m,
        window: Some(window),
    };
    let spec = ResolutionMapSpec {
        xs_m: xs.clone(),
        ys_m: ys.clone(),
        depths_m: depths.clone(),
    };
    let map = resolution_map(&setup, &spec)?;
    let d = map.aperture_width_m;
    let entries: Vec<MapEntry> = map
        .samples
        .iter()
        .map(|s| MapEntry {
            x_m: s.target.x_m,
            y_m: s.target.y_m,
            z_m: s.target.z_m,
            fwhm_x_m: s.resolution.fwhm_x_m.and_then(finite),
            fwhm_y_m: s.resolution.fwhm_y_m.and_then(finite),
            peak_x_m: s.resolution.peak.x_m,
            peak_y_m: s.resolution.peak.y_m,
            predicted_error: s.predicted_error.and_then(finite),
            fraunhofer: fraunhofer(
                wall.wavelength_m,
                s.target.z_m,
                d,
                (s.resolution.fwhm_x_m, s.resolution.fwhm_y_m),
            ),
            effective_na_x: s.effective_na.na_x,
            effective_na_y: s.effective_na.na_y,
            fwhm_x_over_diffraction: s.ratio_na_x(),
            fwhm_y_over_diffraction: s.ratio_na_y(),
        })
        .collect();
    let report = MapReport {
        command: "psf",
        version: env!("CARGO_PKG_VERSION"),
        mode: "map",
        wavelength_m: wall.wavelength_m,
        wall: wall_report(wall, &ap.aperture, ap.mask_file.clone())?,
        window: GridReport::from(&window),
        xs_m: xs.clone(),
        ys_m: ys.clone(),
        depths_m: depths.clone(),
        entries,
        wall_time_s: start.elapsed().as_secs_f64(),
        files,
    };
    let (nx, ny) = (xs.len(), ys.len());
    if let Some(path) = &args.png {
        map_plot(path, &map, &xs, &ys, &depths)?;
    }
    if let Some(path) = &args.exr {
        map_exr(path, &map, nx, ny, &depths)?;
    }
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let ratios: Vec<f64> = map.samples.iter().filter_map(|s| s.ratio_x()).collect();
        let (lo, hi) = ratios
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        term::out(&format!(
            "psf --map: {} x {} x {} targets, FWHM_x / Fraunhofer in [{lo:.3}, {hi:.3}]; {:.3} s",
            nx,
            ny,
            depths.len(),
            report.wall_time_s
        ));
    }
    Ok(())
}

/// The `--png` of `--map`: FWHM_x over the Fraunhofer estimate along x for the row of targets
/// nearest y = 0, one curve per depth.
fn map_plot(
    path: &Path,
    map: &ResolutionMap,
    xs: &[f64],
    ys: &[f64],
    depths: &[f64],
) -> Result<()> {
    let (nx, ny) = (xs.len(), ys.len());
    // The row of targets nearest y = 0, one curve per depth.
    let iy = (0..ny)
        .min_by(|&a, &b| ys[a].abs().total_cmp(&ys[b].abs()))
        .unwrap_or(0);
    let curves: Vec<(String, Vec<f64>)> = depths
        .iter()
        .enumerate()
        .map(|(k, z)| {
            let v = (0..nx)
                .map(|ix| {
                    map.get(k, iy, ix)
                        .and_then(|s| s.ratio_x())
                        .unwrap_or(f64::NAN)
                })
                .collect();
            (format!("z = {z} m"), v)
        })
        .collect();
    let series: Vec<(&str, &[f64], &[f64])> = curves
        .iter()
        .map(|(n, v)| (n.as_str(), xs, v.as_slice()))
        .collect();
    figures::line_plot(
        path,
        &format!(
            "Lateral resolution FWHM_x / (0.886 lambda z / D) at y_t = {} m",
            ys[iy]
        ),
        "target x_t (m)",
        "FWHM_x / Fraunhofer estimate",
        &series,
    )?;
    Ok(())
}

/// The `--exr` of `--map`: one layer per depth and axis of the FWHM (m), NaN where undefined.
fn map_exr(path: &Path, map: &ResolutionMap, nx: usize, ny: usize, depths: &[f64]) -> Result<()> {
    let mut layers = Vec::new();
    for (k, z) in depths.iter().enumerate() {
        for (axis, pick) in [("x", 0), ("y", 1)] {
            let a = Array2::from_shape_fn((ny, nx), |(iy, ix)| {
                map.get(k, iy, ix)
                    .and_then(|s| {
                        if pick == 0 {
                            s.resolution.fwhm_x_m
                        } else {
                            s.resolution.fwhm_y_m
                        }
                    })
                    .unwrap_or(f64::NAN)
            });
            layers.push((format!("fwhm_{axis} z={z:.3}m"), a));
        }
    }
    write_exr(path, &layers)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// nlos fresnel-error
