//! Fig. 5: the Fresnel focusing error (paper section 3.3).

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use ndarray::Array2;
use nlos_core::Complex64;
use nlos_core::analysis::focus_error::{FocusErrorCase, focus_error};
use nlos_core::analysis::illumination::Illumination;
use nlos_core::analysis::psf::PointTarget;
use serde::Serialize;

use crate::commands::wall::{FOCUS_NOTE, FocusReport, focus_report, write_exr};
use crate::figures::{self, MapStyle};
use crate::paper::{DEPTHS_M, FigureHead, paper_wall, psf_setup};
use crate::report::write_json;

/// Targets of the Fig. 5 maps (m): a 3 × 3 grid.
const FIG5_MAP_POSITIONS_M: [f64; 3] = [-0.6, 0.0, 0.6];

/// Depths of the Fig. 5 maps (m): the paper's 2 m and the near 0.5 m.
const FIG5_MAP_DEPTHS_M: [f64; 2] = [0.5, 2.0];

/// Targets of the Fig. 5 table (m).
const FIG5_TABLE_TARGETS_M: [(f64, f64); 3] = [(0.0, 0.0), (0.5, 0.0), (0.5, 0.5)];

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
    wall_time_s: f64,
}

pub(super) fn fig5(dir: &Path) -> Result<String> {
    let start = Instant::now();
    let w = paper_wall()?;
    let lambda = w.wavelength_m;
    let ps = psf_setup(&w);
    let con = Illumination::confocal();
    let ncon = Illumination::center_point();
    let fe = |x: f64, y: f64, z: f64, ill: &Illumination| {
        focus_error(
            &ps,
            &FocusErrorCase {
                target: PointTarget {
                    x_m: x,
                    y_m: y,
                    z_m: z,
                },
                focus_depth_m: None,
                illumination: ill.clone(),
            },
        )
    };
    // The maps: |E| and the RSD reference for a 3 x 3 target grid, confocal, each target's
    // fields divided by its own RSD peak |.| so that the Fresnel loss shows.
    let mut maps = Vec::new();
    let mut layers = Vec::new();
    for &z in &FIG5_MAP_DEPTHS_M {
        let mut e_sum = Array2::<f64>::zeros(w.grid.shape());
        let mut r_sum = Array2::<f64>::zeros(w.grid.shape());
        for &y in &FIG5_MAP_POSITIONS_M {
            for &x in &FIG5_MAP_POSITIONS_M {
                let f = fe(x, y, z, &con)?;
                let s = f.rsd_peak.value.sqrt();
                if s > 0.0 {
                    e_sum += &f.error_field.mapv(|c: Complex64| c.norm() / s);
                    r_sum += &f.rsd_field.mapv(|c: Complex64| c.norm() / s);
                }
            }
        }
        let (error_png, rsd_png) = (
            format!("fig5_error_abs_z{z}.png"),
            format!("fig5_rsd_abs_z{z}.png"),
        );
        figures::plane_map(
            &dir.join(&error_png),
            e_sum.view(),
            &w.grid,
            &format!(
                "Fig. 5: Fresnel focusing error |E|, Eq. 20 (confocal, z = {z} m, lambda = {lambda} m)"
            ),
            "|E| / RSD peak",
            MapStyle::Intensity,
        )?;
        figures::plane_map(
            &dir.join(&rsd_png),
            r_sum.view(),
            &w.grid,
            &format!("Fig. 5: RSD reference sqrt(PSF) (confocal, z = {z} m)"),
            "|RSD field| / its peak",
            MapStyle::Intensity,
        )?;
        let mx = |a: &Array2<f64>| a.iter().fold(0.0f64, |m, &v| m.max(v));
        maps.push(Fig5Map {
            z_m: z,
            error_png,
            rsd_png,
            max_error_over_max_rsd: mx(&e_sum) / mx(&r_sum),
        });
        layers.push((format!("abs_E z={z:.3}m"), e_sum));
        layers.push((format!("abs_rsd z={z:.3}m"), r_sum));
    }
    let mut cases = Vec::new();
    for &z in &DEPTHS_M {
        for &(x, y) in &FIG5_TABLE_TARGETS_M {
            cases.push(Fig5Case {
                x_m: x,
                y_m: y,
                z_m: z,
                confocal: focus_report(&fe(x, y, z, &con)?, &con),
                non_confocal: focus_report(&fe(x, y, z, &ncon)?, &ncon),
            });
        }
    }
    let curves: Vec<(String, Vec<f64>, Vec<f64>)> = FIG5_TABLE_TARGETS_M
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
    let peak_loss_png = "fig5_peak_loss.png".to_string();
    figures::line_plot(
        &dir.join(&peak_loss_png),
        "Fig. 5: peak intensity lost by Fresnel focusing, 1 - max|E|^2 / max PSF",
        "target depth z (m)",
        "peak loss",
        &series,
    )?;
    let exr = "fig5.exr".to_string();
    write_exr(&dir.join(&exr), &layers)?;
    let summary = format!(
        "fig5: on-axis peak loss {} and rel L2 vs RSD {} at z = {:?} m",
        cases
            .iter()
            .filter(|c| c.x_m == 0.0 && c.y_m == 0.0)
            .map(|c| format!("{:.4}", c.confocal.peak_loss))
            .collect::<Vec<_>>()
            .join("/"),
        cases
            .iter()
            .filter(|c| c.x_m == 0.0 && c.y_m == 0.0)
            .map(|c| format!("{:.4}", c.confocal.rel_l2_vs_rsd))
            .collect::<Vec<_>>()
            .join("/"),
        DEPTHS_M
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
        ),
        fresnel_kernel: "alpha(z) exp(j k rho^2 / (2 z)), alpha(z) = exp(j k z) / z",
        map_targets_x_m: FIG5_MAP_POSITIONS_M.to_vec(),
        map_targets_y_m: FIG5_MAP_POSITIONS_M.to_vec(),
        maps,
        cases,
        peak_loss_png,
        exr,
        note: FOCUS_NOTE,
        fresnel_kernel_alias_offset_m: DEPTHS_M
            .iter()
            .map(|&z| (z, lambda * z / (2.0 * w.spacing_m)))
            .collect(),
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("fig5.json"), &report)?;
    Ok(summary)
}

// ---------------------------------------------------------------------------------------------
// Fig. 6
