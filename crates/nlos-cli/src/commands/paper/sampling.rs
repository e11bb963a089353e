//! The spatial-sampling figure (paper section 4.3).

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use nlos_core::analysis::illumination::Illumination;
use serde::Serialize;

use crate::commands::wall::{
    SAMPLING_DEFINITION, SamplingEntry, letters, sampling_entries, sampling_plot,
};
use crate::figures::{self};
use crate::paper::{Setup, paper_wall, setup};
use crate::report::write_json;

/// Depths of the sampling study (m): 0.25 to 3 m every 0.25 m.
const SAMPLING_DEPTHS_N: usize = 12;

const SAMPLING_DEPTH_STEP_M: f64 = 0.25;

/// ε of the sampling study: 99 % of the spectral energy below ν_max.
const SAMPLING_EPSILON: f64 = 0.01;

#[derive(Debug, Serialize)]
struct SamplingIllum {
    illumination: &'static str,
    depths: Vec<SamplingEntry>,
    /// Whether ν_max(Z) never increases from one depth to the next (the paper's expectation).
    nu_max_non_increasing: bool,
}

#[derive(Debug, Serialize)]
struct SamplingFigReport {
    figure: &'static str,
    version: &'static str,
    description: &'static str,
    definition: &'static str,
    setup: Setup,
    energy_epsilon: f64,
    half_wavelength_spacing_m: f64,
    target: String,
    target_width_m: f64,
    target_height_m: f64,
    results: Vec<SamplingIllum>,
    nu_max_png: String,
    spacing_png: String,
    wall_time_s: f64,
}

pub(super) fn sampling(dir: &Path) -> Result<String> {
    let start = Instant::now();
    let w = paper_wall()?;
    let lambda = w.wavelength_m;
    let depths: Vec<f64> = (1..=SAMPLING_DEPTHS_N)
        .map(|k| k as f64 * SAMPLING_DEPTH_STEP_M)
        .collect();
    let target = letters(None, &w)?;
    let mut results = Vec::new();
    for ill in [Illumination::confocal(), Illumination::center_point()] {
        let e = sampling_entries(&w, &depths, SAMPLING_EPSILON, &ill, &target)?;
        let non_inc = e
            .windows(2)
            .all(|p| p[1].nu_max_cycles_per_m <= p[0].nu_max_cycles_per_m);
        results.push(SamplingIllum {
            illumination: ill.name(),
            depths: e,
            nu_max_non_increasing: non_inc,
        });
    }
    let nu: Vec<Vec<f64>> = results
        .iter()
        .map(|r| r.depths.iter().map(|e| e.nu_max_cycles_per_m).collect())
        .collect();
    let inv = vec![1.0 / lambda; depths.len()];
    let nu_max_png = "sampling_nu_max.png".to_string();
    figures::line_plot(
        &dir.join(&nu_max_png),
        &format!(
            "k_max(Z): radius holding 99 % of the spectral energy of p_o, Eq. 21 (lambda = {lambda} m)"
        ),
        "target depth Z (m)",
        "nu_max (cycles/m)",
        &[
            ("confocal", &depths, &nu[0]),
            ("non-confocal (centre)", &depths, &nu[1]),
            ("1/lambda", &depths, &inv),
        ],
    )?;
    let spacing_png = "sampling_spacing.png".to_string();
    sampling_plot(
        &dir.join(&spacing_png),
        &results[0].depths,
        lambda,
        SAMPLING_EPSILON,
        "confocal",
    )?;
    let summary = format!(
        "sampling: confocal nu_max {} cycles/m at Z = {} m, saved vs lambda/2 {}",
        nu[0]
            .iter()
            .map(|v| format!("{v:.1}"))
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
    );
    let report = SamplingFigReport {
        figure: "sampling",
        version: env!("CARGO_PKG_VERSION"),
        description: "Spatial-sampling criterion (paper section 4.2): nu_max(Z) of the captured \
                      field of the letters target over depth, the recommended spacing \
                      1/(2 nu_max) and the samples saved against the lambda/2 rule",
        definition: SAMPLING_DEFINITION,
        setup: setup(&w),
        energy_epsilon: SAMPLING_EPSILON,
        half_wavelength_spacing_m: 0.5 * lambda,
        target: target.text.clone(),
        target_width_m: target.width_m,
        target_height_m: target.height_m,
        results,
        nu_max_png,
        spacing_png,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("sampling.json"), &report)?;
    Ok(summary)
}
