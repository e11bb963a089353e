//! Fig. 5: the Fresnel focusing error (paper section 3.3). The numbers are
//! [`nlos_core::analysis::paper::fig5`]'s.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use ndarray::Array2;
use nlos_core::analysis::paper::{self, Fig5Spec, PaperSetup};
use serde::Serialize;

use crate::commands::wall::{FOCUS_NOTE, FocusReport, write_exr};
use crate::figures::{self, MapStyle};
use crate::paper::FigureHead;
use crate::report::write_json;

#[derive(Debug, Serialize)]
struct Fig5Case {
    x_m: f64,
    y_m: f64,
    z_m: f64,
    confocal: FocusReport,
    non_confocal: FocusReport,
}

#[derive(Debug, Serialize)]
struct Fig5Map {
    z_m: f64,
    error_png: String,
    rsd_png: String,
    /// Largest |E| of the map over the largest RSD reference |.| (both summed over targets).
    max_error_over_max_rsd: f64,
}

#[derive(Debug, Serialize)]
struct Fig5Report {
    #[serde(flatten)]
    head: FigureHead,
    fresnel_kernel: &'static str,
    map_targets_x_m: Vec<f64>,
    map_targets_y_m: Vec<f64>,
    maps: Vec<Fig5Map>,
    cases: Vec<Fig5Case>,
    peak_loss_png: String,
    exr: String,
    note: &'static str,
    /// Offset beyond which the sampled Fresnel kernel aliases, λz/(2Δ), per depth of `cases` (m).
    fresnel_kernel_alias_offset_m: Vec<(f64, f64)>,
    /// The composite figure (PNG, SVG).
    composite: Vec<String>,
    wall_time_s: f64,
}

pub(super) fn fig5(dir: &Path, setup: &PaperSetup, spec: &Fig5Spec) -> Result<String> {
    let start = Instant::now();
    let w = *setup;
    let f = paper::fig5(&w, spec)?;
    let mut layers = Vec::new();
    let maps = f
        .maps
        .iter()
        .map(|m| write_map(dir, &w, m, &mut layers))
        .collect::<Result<Vec<_>>>()?;
    let cases: Vec<Fig5Case> = f.cases.iter().map(Fig5Case::from).collect();
    let peak_loss_png = write_peak_loss(dir, &f.spec.table_targets_m, &cases)?;
    let exr = "fig5.exr".to_string();
    write_exr(&dir.join(&exr), &layers)?;
    let on_axis: Vec<&Fig5Case> = cases
        .iter()
        .filter(|c| c.x_m == 0.0 && c.y_m == 0.0)
        .collect();
    let summary = format!(
        "fig5: on-axis peak loss {} and rel L2 vs RSD {} at z = {:?} m",
        on_axis
            .iter()
            .map(|c| format!("{:.4}", c.confocal.peak_loss))
            .collect::<Vec<_>>()
            .join("/"),
        on_axis
            .iter()
            .map(|c| format!("{:.4}", c.confocal.rel_l2_vs_rsd))
            .collect::<Vec<_>>()
            .join("/"),
        f.spec.table_depths_m
    );
    let report = Fig5Report {
        head: FigureHead::new(
            "fig5",
            "Fresnel focusing error E (paper Eq. 20) against the RSD PSF: |E| maps of \
             a 3x3 target grid at z = 0.5 and 2 m (confocal; each target's fields \
             divided by its RSD peak and summed), and peak shift, peak loss and relative \
             L2 difference per target and depth for confocal and non-confocal \
             illumination",
            &w,
            *spec == Fig5Spec::paper(),
        ),
        fresnel_kernel: "alpha(z) exp(j k rho^2 / (2 z)), alpha(z) = exp(j k z) / z",
        map_targets_x_m: f.spec.map_positions_m.clone(),
        map_targets_y_m: f.spec.map_positions_m.clone(),
        maps,
        cases,
        peak_loss_png,
        exr,
        note: FOCUS_NOTE,
        fresnel_kernel_alias_offset_m: f.fresnel_alias_offset_m.clone(),
        composite: super::panels::fig5(dir, &w, &f)?,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("fig5.json"), &report)?;
    Ok(summary)
}

impl From<&paper::Fig5Case> for Fig5Case {
    fn from(c: &paper::Fig5Case) -> Self {
        Self {
            x_m: c.target.x_m,
            y_m: c.target.y_m,
            z_m: c.target.z_m,
            confocal: c.confocal.into(),
            non_confocal: c.non_confocal.into(),
        }
    }
}

/// One depth's |E| and RSD maps.
fn write_map(
    dir: &Path,
    w: &PaperSetup,
    m: &paper::Fig5Map,
    layers: &mut Vec<(String, Array2<f64>)>,
) -> Result<Fig5Map> {
    let z = m.z_m;
    let (error_png, rsd_png) = (
        format!("fig5_error_abs_z{z}.png"),
        format!("fig5_rsd_abs_z{z}.png"),
    );
    figures::plane_map(
        &dir.join(&error_png),
        m.error_sum.view(),
        &w.grid,
        &format!(
            "Fig. 5: Fresnel focusing error |E|, Eq. 20 (confocal, z = {z} m, lambda = {} m)",
            w.wavelength_m
        ),
        "|E| / RSD peak",
        MapStyle::Intensity,
    )?;
    figures::plane_map(
        &dir.join(&rsd_png),
        m.rsd_sum.view(),
        &w.grid,
        &format!("Fig. 5: RSD reference sqrt(PSF) (confocal, z = {z} m)"),
        "|RSD field| / its peak",
        MapStyle::Intensity,
    )?;
    layers.push((format!("abs_E z={z:.3}m"), m.error_sum.clone()));
    layers.push((format!("abs_rsd z={z:.3}m"), m.rsd_sum.clone()));
    Ok(Fig5Map {
        z_m: z,
        error_png,
        rsd_png,
        max_error_over_max_rsd: m.max_error_over_max_rsd,
    })
}

/// The confocal peak loss over depth, one curve per table target.
fn write_peak_loss(dir: &Path, targets: &[(f64, f64)], cases: &[Fig5Case]) -> Result<String> {
    let curves: Vec<(String, Vec<f64>, Vec<f64>)> = targets
        .iter()
        .map(|&(x, y)| {
            let sel: Vec<&Fig5Case> = cases.iter().filter(|c| c.x_m == x && c.y_m == y).collect();
            (
                format!("target ({x}, {y}) m"),
                sel.iter().map(|c| c.z_m).collect(),
                sel.iter().map(|c| c.confocal.peak_loss).collect(),
            )
        })
        .collect();
    let series: Vec<(&str, &[f64], &[f64])> = curves
        .iter()
        .map(|(n, x, y)| (n.as_str(), x.as_slice(), y.as_slice()))
        .collect();
    let png = "fig5_peak_loss.png".to_string();
    figures::line_plot(
        &dir.join(&png),
        "Fig. 5: peak intensity lost by Fresnel focusing, 1 - max|E|^2 / max PSF",
        "target depth z (m)",
        "peak loss",
        &series,
    )?;
    Ok(png)
}
