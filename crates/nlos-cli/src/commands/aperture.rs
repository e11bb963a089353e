//! `nlos aperture`: aperture coding of the relay wall (paper section 4.1,
//! [`nlos_core::analysis::aperture`]).

use std::time::Instant;

use anyhow::{Context, Result, bail};
use ndarray::Array2;
use nlos_core::analysis::aperture::Aperture;
use serde::Serialize;

use crate::args::ApertureArgs;
use crate::commands::wall::{
    CodingEntry, WallSpec, coding_pngs, coding_runs, illumination, letters, load_mask, positive,
    threshold, wall_from_args, write_exr,
};
use crate::figures::{self, MapStyle};
use crate::report::{check_outputs, write_json};
use crate::term;

/// Parses `--types`.
fn parse_types(text: &str, seed: u64, mask: Option<&Aperture>, n: f64) -> Result<Vec<Aperture>> {
    let mut out = Vec::new();
    for item in text.split(',').map(str::trim) {
        let ap = match item {
            "square" => Aperture::Square { half_side_m: n },
            "half" => Aperture::HalfBlockedSquare { half_side_m: n },
            "circle" => Aperture::Circle { radius_m: n },
            "mask" => mask
                .cloned()
                .context("invalid --types: the `mask` type needs --mask FILE.png")?,
            r if r.starts_with("random-") => {
                let p: f64 = r["random-".len()..]
                    .parse()
                    .ok()
                    .filter(|p: &f64| p.is_finite())
                    .with_context(|| {
                        format!("invalid --types: {r:?} needs a discard fraction, e.g. random-0.8")
                    })?;
                Aperture::Random {
                    discard_fraction: p,
                    seed,
                }
            }
            other => bail!(
                "invalid --types: unknown aperture {other:?}; valid: square, half, circle, \
                 random-P (P in [0, 1)), mask"
            ),
        };
        out.push(ap);
    }
    Ok(out)
}

#[derive(Debug, Serialize)]
struct ApertureReport {
    command: &'static str,
    version: &'static str,
    wavelength_m: f64,
    depth_m: f64,
    wall_half_side_m: f64,
    wall_spacing_m: f64,
    wall_samples_per_side: usize,
    illumination: &'static str,
    target: String,
    target_width_m: f64,
    target_height_m: f64,
    /// `flat`, or `diffuse (...)` with its seed (`--diffuse`).
    target_surface: String,
    target_png: Option<String>,
    apertures: Vec<CodingEntry>,
    wall_time_s: f64,
}

/// The apertures of `--types` (with `--mask`), each sampled once on the wall to check it.
fn apertures(args: &ApertureArgs, wall: &WallSpec) -> Result<Vec<Aperture>> {
    let mask = match &args.mask {
        Some(p) => Some(Aperture::Mask {
            values: load_mask(p, &wall.grid)?,
            threshold: threshold(args.threshold)?,
        }),
        None => None,
    };
    let apertures = parse_types(&args.types, args.seed, mask.as_ref(), wall.half_side_m)?;
    for a in &apertures {
        a.sample(&wall.grid)
            .with_context(|| format!("invalid --types ({})", a.name()))?;
    }
    Ok(apertures)
}

/// Runs `nlos aperture`.
pub fn run_aperture(args: &ApertureArgs) -> Result<()> {
    let wall = wall_from_args(&args.wall)?;
    let z = positive("target depth z (m)", args.depth).context("invalid --depth")?;
    let apertures = apertures(args, &wall)?;
    let ill = illumination(args.scene.illumination, &args.scene.source)?;
    let target = letters(args.scene.letters_width, &wall)?;
    if let Some(d) = &args.png_dir
        && !d.is_dir()
    {
        bail!(
            "invalid --png-dir {}: not an existing directory",
            d.display()
        );
    }
    check_outputs(&[
        ("--json", args.json.as_deref()),
        ("--exr", args.exr.as_deref()),
    ])?;
    let start = Instant::now();
    let albedo = target.albedo(&wall.grid)?;
    let runs = coding_runs(
        &wall.grid,
        &apertures,
        wall.wavelength_m,
        z,
        &ill,
        albedo.view(),
        args.scene.surface(),
    )?;
    let wall_time_s = start.elapsed().as_secs_f64();
    let sub = format!(
        "lambda_c = {} m, z = {z} m, {}",
        wall.wavelength_m,
        ill.name()
    );
    let mut entries = Vec::new();
    let mut target_png = None;
    if let Some(dir) = &args.png_dir {
        figures::plane_map(
            &dir.join("target.png"),
            albedo.view(),
            &wall.grid,
            &format!("Letters target albedo f at z = {z} m"),
            "albedo",
            MapStyle::Intensity,
        )?;
        target_png = Some("target.png".to_string());
    }
    for r in &runs {
        let files = match &args.png_dir {
            Some(dir) => coding_pngs(dir, "aperture", r, &wall.grid, &sub)?,
            None => Vec::new(),
        };
        entries.push(CodingEntry {
            aperture: r.aperture.clone(),
            open_fraction: r.open_fraction,
            correlation: r.correlation,
            nrmse: r.nrmse,
            predicted_error: r.predicted_error.and_then(crate::report::finite),
            files,
        });
    }
    if let Some(path) = &args.exr {
        let layers: Vec<(String, Array2<f64>)> = runs
            .iter()
            .map(|r| {
                (
                    format!("|p_r| {}", r.aperture),
                    r.reconstruction.mapv(|c| c.norm()),
                )
            })
            .collect();
        write_exr(path, &layers)?;
    }
    let report = ApertureReport {
        command: "aperture",
        version: env!("CARGO_PKG_VERSION"),
        wavelength_m: wall.wavelength_m,
        depth_m: z,
        wall_half_side_m: wall.half_side_m,
        wall_spacing_m: wall.spacing_m,
        wall_samples_per_side: wall.samples(),
        illumination: ill.name(),
        target: target.text.clone(),
        target_width_m: target.width_m,
        target_height_m: target.height_m,
        target_surface: args.scene.surface().describe(),
        target_png,
        apertures: entries,
        wall_time_s,
    };
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let parts: Vec<String> = report
            .apertures
            .iter()
            .map(|e| {
                format!(
                    "{} (open {:.2}) corr {:.3} nrmse {:.3}",
                    e.aperture, e.open_fraction, e.correlation, e.nrmse
                )
            })
            .collect();
        term::out(&format!(
            "aperture ({sub}): {}; {:.3} s",
            parts.join("; "),
            wall_time_s
        ));
    }
    Ok(())
}
