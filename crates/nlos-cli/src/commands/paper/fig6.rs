//! Fig. 6: aperture coding of the relay wall (paper section 4.1).

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use ndarray::Array2;
use nlos_core::analysis::aperture::Aperture;
use nlos_core::analysis::illumination::Illumination;
use serde::Serialize;

use crate::commands::wall::{CodingEntry, coding_pngs, coding_runs, letters, write_exr};
use crate::figures::{self, MapStyle};
use crate::paper::{FigureHead, paper_wall};
use crate::report::write_json;

/// Depth of the letters target of Fig. 6 (m; the paper does not give one).
const FIG6_Z_M: f64 = 1.0;

/// Seed of the random apertures of Fig. 6.
const FIG6_SEED: u64 = 1;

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
    wall_time_s: f64,
}

pub(super) fn fig6(dir: &Path) -> Result<String> {
    let start = Instant::now();
    let w = paper_wall()?;
    let lambda = w.wavelength_m;
    let n = w.half_side_m;
    let mut apertures = vec![
        Aperture::Square { half_side_m: n },
        Aperture::HalfBlockedSquare { half_side_m: n },
        Aperture::Circle { radius_m: n },
    ];
    apertures.extend(Aperture::paper_random_types(FIG6_SEED));
    let target = letters(None, &w)?;
    let albedo = target.albedo(&w.grid)?;
    let ill = Illumination::confocal();
    let runs = coding_runs(&w.grid, &apertures, lambda, FIG6_Z_M, &ill, albedo.view())?;
    let target_png = "fig6_target.png".to_string();
    figures::plane_map(
        &dir.join(&target_png),
        albedo.view(),
        &w.grid,
        &format!("Fig. 6: letters target albedo f at z = {FIG6_Z_M} m"),
        "albedo",
        MapStyle::Intensity,
    )?;
    let sub = format!("lambda_c = {lambda} m, z = {FIG6_Z_M} m");
    let mut entries = Vec::new();
    for r in &runs {
        entries.push(CodingEntry {
            aperture: r.name.clone(),
            open_fraction: r.open_fraction,
            correlation: r.correlation,
            nrmse: r.nrmse,
            files: coding_pngs(dir, "fig6", r, &w.grid, &sub)?,
        });
    }
    let exr = "fig6_reconstructions.exr".to_string();
    let layers: Vec<(String, Array2<f64>)> = runs
        .iter()
        .map(|r| {
            (
                format!("|p_r| {}", r.name),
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
        depth_m: FIG6_Z_M,
        illumination: ill.name(),
        target: target.text.clone(),
        target_width_m: target.width_m,
        target_height_m: target.height_m,
        target_png,
        random_seed: FIG6_SEED,
        apertures: entries,
        exr,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("fig6.json"), &report)?;
    Ok(summary)
}

// ---------------------------------------------------------------------------------------------
// Section 4.2
