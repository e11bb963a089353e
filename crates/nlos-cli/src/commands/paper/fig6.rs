//! Fig. 6: aperture coding of the relay wall (paper section 4.1). The numbers are
//! [`nlos_core::analysis::paper::fig6`]'s.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use ndarray::Array2;
use nlos_core::analysis::paper::{self, Fig6Spec};
use serde::Serialize;

use crate::commands::wall::{CodingEntry, coding_pngs, write_exr};
use crate::figures::{self, MapStyle};
use crate::paper::{FigureHead, paper_wall};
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
    /// The composite figure (PNG, SVG).
    composite: Vec<String>,
    wall_time_s: f64,
}

pub(super) fn fig6(dir: &Path) -> Result<String> {
    let start = Instant::now();
    let w = paper_wall()?;
    let f = paper::fig6(&w, &Fig6Spec::paper())?;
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
    let summary = format!(
        "fig6: correlation of |p_r| with the letters: {}",
        entries
            .iter()
            .map(|e| format!("{} {:.3}", e.aperture, e.correlation))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let report = Fig6Report {
        head: FigureHead::new(
            "fig6",
            "Aperture coding (paper section 4.1): the NLOS letters target imaged \
             through Type 1 (square), Type 1 half-blocked, Type 2 (circle) and Type 3a-c \
             (random, 50/80/90 % discarded) apertures: T, Re p_o on the wall and the \
             RSD reconstruction |p_r|, each normalised; quality of |p_r| against the \
             albedo",
            &w,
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
        composite: super::panels::fig6(dir, &w, &f)?,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("fig6.json"), &report)?;
    Ok(summary)
}
