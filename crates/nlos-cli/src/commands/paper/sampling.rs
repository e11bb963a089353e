//! The spatial-sampling figure (paper section 4.2). The numbers are
//! [`nlos_core::analysis::paper::sampling`]'s.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use nlos_core::analysis::paper::{self, PaperSetup, SamplingSpec};
use serde::Serialize;

use crate::commands::wall::{SAMPLING_DEFINITION, SamplingEntry, sampling_plot};
use crate::figures;
use crate::paper::FigureHead;
use crate::report::write_json;

#[derive(Debug, Serialize)]
struct SamplingIllum {
    illumination: &'static str,
    depths: Vec<SamplingEntry>,
    /// Whether ν_max(Z) never increases from one depth to the next (the paper's expectation).
    nu_max_non_increasing: bool,
}

#[derive(Debug, Serialize)]
struct SamplingFigReport {
    #[serde(flatten)]
    head: FigureHead,
    definition: &'static str,
    energy_epsilon: f64,
    half_wavelength_spacing_m: f64,
    target: String,
    target_width_m: f64,
    target_height_m: f64,
    results: Vec<SamplingIllum>,
    nu_max_png: String,
    spacing_png: String,
    /// The composite figure (PNG, SVG).
    composite: Vec<String>,
    wall_time_s: f64,
}

pub(super) fn sampling(dir: &Path, wall: &PaperSetup, spec: &SamplingSpec) -> Result<String> {
    let start = Instant::now();
    let w = *wall;
    let f = paper::sampling(&w, spec)?;
    let lambda = w.wavelength_m;
    let eps = f.spec.energy_epsilon;
    let results: Vec<SamplingIllum> = f
        .curves
        .iter()
        .map(|c| SamplingIllum {
            illumination: c.illumination,
            depths: c.points.iter().copied().map(SamplingEntry::from).collect(),
            nu_max_non_increasing: c.nu_max_non_increasing,
        })
        .collect();
    let nu_max_png = write_nu_max(dir, lambda, &f.spec.depths_m, &results)?;
    let spacing_png = "sampling_spacing.png".to_string();
    sampling_plot(
        &dir.join(&spacing_png),
        &results[0].depths,
        lambda,
        eps,
        "confocal",
    )?;
    let summary = summary(&f.spec.depths_m, &results);
    let report = SamplingFigReport {
        head: FigureHead::new(
            "sampling",
            "Spatial-sampling criterion (paper section 4.2): nu_max(Z) of the captured \
             field of the letters target over depth, the recommended spacing \
             1/(2 nu_max) and the samples saved against the lambda/2 rule",
            &w,
            *spec == SamplingSpec::paper(),
        ),
        definition: SAMPLING_DEFINITION,
        energy_epsilon: eps,
        half_wavelength_spacing_m: 0.5 * lambda,
        target: f.target.text.clone(),
        target_width_m: f.target.width_m,
        target_height_m: f.target.height_m,
        results,
        nu_max_png,
        spacing_png,
        composite: super::panels::sampling(dir, &w, &f)?,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("sampling.json"), &report)?;
    Ok(summary)
}

/// ν_max against depth for both illuminations, with 1/λ.
fn write_nu_max(
    dir: &Path,
    lambda: f64,
    depths: &[f64],
    results: &[SamplingIllum],
) -> Result<String> {
    let nu: Vec<Vec<f64>> = results
        .iter()
        .map(|r| r.depths.iter().map(|e| e.nu_max_cycles_per_m).collect())
        .collect();
    let inv = vec![1.0 / lambda; depths.len()];
    let png = "sampling_nu_max.png".to_string();
    figures::line_plot(
        &dir.join(&png),
        &format!(
            "k_max(Z): radius holding 99 % of the spectral energy of p_o, Eq. 21 (lambda = {lambda} m)"
        ),
        "target depth Z (m)",
        "nu_max (cycles/m)",
        &[
            ("confocal", depths, &nu[0]),
            ("non-confocal (centre)", depths, &nu[1]),
            ("1/lambda", depths, &inv),
        ],
    )?;
    Ok(png)
}

fn summary(depths: &[f64], results: &[SamplingIllum]) -> String {
    format!(
        "sampling: confocal nu_max {} cycles/m at Z = {} m, saved vs lambda/2 {}",
        results[0]
            .depths
            .iter()
            .map(|e| format!("{:.1}", e.nu_max_cycles_per_m))
            .collect::<Vec<_>>()
            .join("/"),
        depths
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join("/"),
        results[0]
            .depths
            .iter()
            .map(|e| format!("{:.0}%", e.samples_saved_fraction * 100.0))
            .collect::<Vec<_>>()
            .join("/"),
    )
}
