//! Fig. 6: aperture coding of the relay wall (paper section 4.1). The numbers are
//! [`nlos_core::analysis::paper::fig6`]'s.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use ndarray::{Array2, s};
use nlos_cli::io::capture::{ReadOptions, read_capture};
use nlos_core::Grid2;
use nlos_core::analysis::paper::{self, Fig6Capture, Fig6CaptureSpec, Fig6Spec, PaperSetup};
use serde::Serialize;

use crate::args::Fig6Args;

use crate::commands::wall::{CodingEntry, coding_pngs, write_exr};
use crate::figures::{self, MapStyle};
use crate::paper::FigureHead;
use crate::report::write_json;

#[derive(Debug, Serialize)]
struct Fig6Report {
    #[serde(flatten)]
    head: FigureHead,
    depth_m: f64,
    illumination: &'static str,
    target: String,
    target_width_m: f64,
    target_height_m: f64,
    target_png: String,
    random_seed: u64,
    apertures: Vec<CodingEntry>,
    exr: String,
    /// The same apertures on a real capture; `null` where none was read (and why, in
    /// `capture_skipped`).
    capture: Option<CaptureReport>,
    capture_skipped: Option<String>,
    /// The composite figure (PNG, SVG).
    composite: Vec<String>,
    wall_time_s: f64,
}

/// The shipped confocal capture, relative to the working directory (the repository root).
pub(crate) const SHIPPED_CAPTURE: &str = "data/lct_data_diffuse_s.mat";

/// A real capture to image through the figure's apertures.
#[derive(Debug, Clone)]
pub(crate) struct CaptureInput {
    pub path: PathBuf,
    pub trim_bins: usize,
    pub spec: Fig6CaptureSpec,
}

/// Where the shipped capture is: the working directory's `data/`, else the source tree's.
fn shipped_capture() -> Option<PathBuf> {
    [
        PathBuf::from(SHIPPED_CAPTURE),
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(SHIPPED_CAPTURE),
    ]
    .into_iter()
    .find(|p| p.is_file())
}

fn missing_shipped() -> String {
    format!(
        "the shipped capture {SHIPPED_CAPTURE} is not in the working directory (run from the \
         repository root, or pass --capture FILE)"
    )
}

impl CaptureInput {
    /// The shipped capture with its settings (data/README.md), where it is found.
    pub(crate) fn shipped() -> std::result::Result<Self, String> {
        Ok(Self {
            path: shipped_capture().ok_or_else(missing_shipped)?,
            trim_bins: crate::args::SHIPPED_TRIM_BINS,
            spec: Fig6CaptureSpec::shipped_capture(),
        })
    }

    /// What `fig6`'s flags ask for: `Ok(Err(reason))` where no capture is to be read.
    pub(crate) fn from_args(a: &Fig6Args) -> Result<std::result::Result<Self, String>> {
        let spec = a.capture_spec()?;
        let path = match a.capture.as_deref() {
            Some("none") => return Ok(Err("--capture none".into())),
            Some(p) => {
                let p = PathBuf::from(p);
                if !p.is_file() {
                    bail!("--capture {}: no such file", p.display());
                }
                p
            }
            None => match shipped_capture() {
                Some(p) => p,
                None => return Ok(Err(missing_shipped())),
            },
        };
        Ok(Ok(Self {
            path,
            trim_bins: a.capture_trim_bins,
            spec,
        }))
    }
}

/// The capture part of the JSON.
#[derive(Debug, Serialize)]
struct CaptureReport {
    file: String,
    trim_bins: usize,
    wavelength_m: f64,
    cycles: f64,
    depths_m: Vec<f64>,
    /// The whole wall's brightest voxel's depth, where the images are compared.
    target_depth_m: f64,
    method: String,
    /// Quality is measured against the whole wall's reconstruction of the same capture (there
    /// is no ground truth): the share of it that each aperture keeps.
    reference: &'static str,
    full_png: String,
    full_mip_png: String,
    apertures: Vec<CaptureEntry>,
    exr: String,
}

#[derive(Debug, Serialize)]
struct CaptureEntry {
    aperture: String,
    open_fraction: f64,
    counts_fraction: f64,
    /// At the target's depth, against the whole wall's image there.
    correlation: f64,
    nrmse: f64,
    /// Of the max-over-depth images.
    mip_correlation: f64,
    peak_depth_m: f64,
    transmission_png: String,
    slice_png: String,
    mip_png: String,
}

/// Reads, trims and reconstructs `c` through every aperture; writes its PNGs and EXR.
fn capture_part(dir: &Path, c: &CaptureInput) -> Result<(CaptureReport, Fig6Capture, Grid2)> {
    let name = c.path.display().to_string();
    let mut file = read_capture(&c.path, &ReadOptions::default())
        .with_context(|| format!("fig6: cannot read the capture {name}"))?;
    let nt = file.data.dim().2;
    if c.trim_bins >= nt {
        bail!(
            "--capture-trim-bins {}: valid 0..{nt} (the capture has {nt} time bins)",
            c.trim_bins
        );
    }
    file.data.slice_mut(s![.., .., ..c.trim_bins]).fill(0.0);
    let t = file
        .into_transient()
        .with_context(|| format!("fig6: invalid capture {name}"))?;
    let f = paper::fig6_capture(&t, &c.spec)
        .with_context(|| format!("fig6: the apertures on {name}"))?;
    let grid = *t.grid();
    let z = f.target_depth_m;
    let map = |file: &str, data: &Array2<f64>, title: &str, bar: &str| {
        figures::plane_map(
            &dir.join(file),
            data.view(),
            &grid,
            title,
            bar,
            MapStyle::Intensity,
        )
    };
    let full_png = "fig6_capture_full.png".to_string();
    map(
        &full_png,
        &f.full_slice,
        &format!("Fig. 6, real capture: whole wall, |U| at z = {z:.2} m"),
        "|U| (counts)",
    )?;
    let full_mip_png = "fig6_capture_full_mip.png".to_string();
    map(
        &full_mip_png,
        &f.full_mip,
        "Fig. 6, real capture: whole wall, max over depth of |U|",
        "|U| (counts)",
    )?;
    let mut layers = vec![
        (format!("|U| z{z:.2} whole wall"), f.full_slice.clone()),
        ("|U| max whole wall".to_string(), f.full_mip.clone()),
    ];
    let apertures = f
        .runs
        .iter()
        .map(|r| {
            let a = &r.aperture;
            let transmission_png = format!("fig6_capture_{a}_T.png");
            let slice_png = format!("fig6_capture_{a}.png");
            let mip_png = format!("fig6_capture_{a}_mip.png");
            map(
                &transmission_png,
                &r.transmission,
                &format!("Fig. 6, real capture: T of {a}"),
                "T",
            )?;
            map(
                &slice_png,
                &r.slice,
                &format!(
                    "Fig. 6, real capture, {a}: |U| at z = {z:.2} m (corr {:.3})",
                    r.correlation
                ),
                "|U| (counts)",
            )?;
            map(
                &mip_png,
                &r.mip,
                &format!(
                    "Fig. 6, real capture, {a}: max over depth of |U| (corr {:.3})",
                    r.mip_correlation
                ),
                "|U| (counts)",
            )?;
            layers.push((format!("|U| z{z:.2} {a}"), r.slice.clone()));
            layers.push((format!("|U| max {a}"), r.mip.clone()));
            Ok(CaptureEntry {
                aperture: a.clone(),
                open_fraction: r.open_fraction,
                counts_fraction: r.counts_fraction,
                correlation: r.correlation,
                nrmse: r.nrmse,
                mip_correlation: r.mip_correlation,
                peak_depth_m: r.peak_depth_m,
                transmission_png,
                slice_png,
                mip_png,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let exr = "fig6_capture.exr".to_string();
    write_exr(&dir.join(&exr), &layers)?;
    let report = CaptureReport {
        file: name,
        trim_bins: c.trim_bins,
        wavelength_m: c.spec.wavelength_m,
        cycles: c.spec.cycles,
        depths_m: f.depths_m.clone(),
        target_depth_m: z,
        method: f.method.clone(),
        reference: "the whole wall's reconstruction of the same capture at the target's depth \
                    (Pearson correlation and least-squares-scaled NRMSE of |U|); \
                    mip_correlation compares the max-over-depth images",
        full_png,
        full_mip_png,
        apertures,
        exr,
    };
    Ok((report, f, grid))
}

pub(super) fn fig6(
    dir: &Path,
    setup: &PaperSetup,
    spec: &Fig6Spec,
    capture: std::result::Result<CaptureInput, String>,
) -> Result<String> {
    let start = Instant::now();
    let w = *setup;
    let f = paper::fig6(&w, spec)?;
    let z = f.spec.z_m;
    let target_png = "fig6_target.png".to_string();
    figures::plane_map(
        &dir.join(&target_png),
        f.albedo.view(),
        &w.grid,
        &format!("Fig. 6: letters target albedo f at z = {z} m"),
        "albedo",
        MapStyle::Intensity,
    )?;
    let sub = format!("lambda_c = {} m, z = {z} m", w.wavelength_m);
    let entries = f
        .runs
        .iter()
        .map(|r| {
            Ok(CodingEntry {
                aperture: r.aperture.clone(),
                open_fraction: r.open_fraction,
                correlation: r.correlation,
                nrmse: r.nrmse,
                predicted_error: r.predicted_error.and_then(crate::report::finite),
                files: coding_pngs(dir, "fig6", r, &w.grid, &sub)?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let exr = "fig6_reconstructions.exr".to_string();
    let layers: Vec<(String, Array2<f64>)> = f
        .runs
        .iter()
        .map(|r| {
            (
                format!("|p_r| {}", r.aperture),
                r.reconstruction.mapv(|c| c.norm()),
            )
        })
        .collect();
    write_exr(&dir.join(&exr), &layers)?;
    let (capture, real, capture_skipped) = match capture {
        Ok(c) => {
            let (report, f, grid) = capture_part(dir, &c)?;
            (Some(report), Some((f, grid)), None)
        }
        Err(why) => (None, None, Some(why)),
    };
    let mut summary = format!(
        "fig6: correlation of |p_r| with the letters: {}",
        entries
            .iter()
            .map(|e| format!("{} {:.3}", e.aperture, e.correlation))
            .collect::<Vec<_>>()
            .join(", ")
    );
    match (&capture, &capture_skipped) {
        (Some(c), _) => summary.push_str(&format!(
            "; real capture, against its whole wall: {}",
            c.apertures
                .iter()
                .map(|e| format!("{} {:.3}", e.aperture, e.correlation))
                .collect::<Vec<_>>()
                .join(", ")
        )),
        (None, Some(why)) => summary.push_str(&format!("; no real capture ({why})")),
        (None, None) => {}
    }
    let report = Fig6Report {
        head: FigureHead::new(
            "fig6",
            "Aperture coding (paper section 4.1): the NLOS letters target imaged \
             through Type 1 (square), Type 1 half-blocked, Type 2 (circle) and Type 3a-c \
             (random, 50/80/90 % discarded) apertures: T, Re p_o on the wall and the \
             RSD reconstruction |p_r|, each normalised; quality of |p_r| against the \
             albedo",
            &w,
            *spec == Fig6Spec::paper(),
        ),
        depth_m: z,
        illumination: f.illumination.name(),
        target: f.target.text.clone(),
        target_width_m: f.target.width_m,
        target_height_m: f.target.height_m,
        target_png,
        random_seed: f.spec.seed,
        apertures: entries,
        exr,
        capture,
        capture_skipped,
        composite: super::panels::fig6(dir, &w, &f, real.as_ref().map(|(c, g)| (c, g)))?,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("fig6.json"), &report)?;
    Ok(summary)
}
