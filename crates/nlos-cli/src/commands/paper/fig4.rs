//! Fig. 4: confocal vs non-confocal illumination (paper section 3.2). The numbers are
//! [`nlos_core::analysis::paper::fig4`]'s.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use ndarray::Array2;
use nlos_core::analysis::focus_error::WdfErrorMap;
use nlos_core::analysis::paper::{self, Fig4Spec, PaperSetup};
use nlos_core::wigner::wdf1d::Wdf;
use serde::Serialize;

use crate::commands::wall::{SPECTRUM_PNG_NU_FACTOR, write_exr};
use crate::figures::{self, MapStyle};
use crate::paper::{FigureHead, crop_nu};
use crate::report::write_json;

#[derive(Debug, Serialize)]
struct Fig4Map {
    depth_m: f64,
    illumination: &'static str,
    /// Mean of |W_RSD − W_Fre| (both normalised to max |W| = 1).
    mean_abs_diff: f64,
    max_abs_diff: f64,
    /// ‖p_o^RSD − p_o^Fre‖ / ‖p_o^RSD‖ over the whole wall.
    captured_rel_l2: f64,
    /// Offset beyond which the sampled Fresnel kernel aliases: λz/(2Δ) (m).
    fresnel_kernel_alias_offset_m: f64,
    /// How far captured_rel_l2 can be off: the two forward models' predicted errors summed.
    predicted_error: Option<f64>,
    wdf_rsd_png: String,
    wdf_fresnel_png: String,
    abs_diff_png: String,
}

#[derive(Debug, Serialize)]
struct Fig4Depth {
    depth_m: f64,
    confocal_captured_rel_l2: f64,
    non_confocal_captured_rel_l2: f64,
    confocal_mean_abs_diff: f64,
    non_confocal_mean_abs_diff: f64,
    /// The paper's claim at this depth: the confocal Fresnel error (captured-field L2) is the
    /// smaller one.
    confocal_error_smaller: bool,
}

#[derive(Debug, Serialize)]
struct Fig4Report {
    #[serde(flatten)]
    head: FigureHead,
    target: String,
    target_width_m: f64,
    target_height_m: f64,
    line_slice_y_m: f64,
    illumination_point_m: (f64, f64),
    maps: Vec<Fig4Map>,
    per_depth: Vec<Fig4Depth>,
    /// The depths where the confocal captured-field error is smaller, and where it is not.
    claim_holds_at_depths_m: Vec<f64>,
    claim_fails_at_depths_m: Vec<f64>,
    summary_png: String,
    exr: String,
    notes: Vec<String>,
    /// The composite figure (PNG, SVG).
    composite: Vec<String>,
    wall_time_s: f64,
}

pub(super) fn fig4(dir: &Path, setup: &PaperSetup, spec: &Fig4Spec) -> Result<String> {
    let start = Instant::now();
    let w = *setup;
    let f = paper::fig4(&w, spec)?;
    let mut layers = Vec::new();
    let maps = f
        .maps
        .iter()
        .zip(&f.fresnel_alias_offset_m)
        .map(|(m, &alias)| write_map(dir, w.wavelength_m, m, alias, &mut layers))
        .collect::<Result<Vec<_>>>()?;
    let per_depth: Vec<Fig4Depth> = f.per_depth.iter().map(Fig4Depth::from).collect();
    let summary_png = write_summary_plot(dir, &per_depth)?;
    let exr = "fig4_abs_diff.exr".to_string();
    write_exr(&dir.join(&exr), &layers)?;
    let summary = format!(
        "fig4: captured-field RSD vs Fresnel L2, confocal / non-confocal: {}",
        per_depth
            .iter()
            .map(|d| format!(
                "z {} m {:.3}/{:.3}",
                d.depth_m, d.confocal_captured_rel_l2, d.non_confocal_captured_rel_l2
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let report = Fig4Report {
        head: FigureHead::new(
            "fig4",
            "WDFs (x in m across, nu in cycles/m up) of the line slice y = 0 of the \
             captured field p_o = T ((u f) * h_z) (paper Eqs. 18-19), simulated with RSD \
             and with Fresnel propagation, each normalised to max |W| = 1, and \
             |W_RSD - W_Fre|, per depth, confocal and non-confocal (single point at the \
             wall centre)",
            &w,
            *spec == Fig4Spec::paper(),
        ),
        target: f.target.text.clone(),
        target_width_m: f.target.width_m,
        target_height_m: f.target.height_m,
        line_slice_y_m: f.spec.line_y_m,
        illumination_point_m: f.spec.illumination_point_m,
        maps,
        per_depth,
        claim_holds_at_depths_m: f.claim_holds_at_depths_m.clone(),
        claim_fails_at_depths_m: f.claim_fails_at_depths_m.clone(),
        summary_png,
        exr,
        notes: vec![
            "The PNGs show |nu| <= 1.25/lambda; the EXR layers hold the whole maps (columns x, \
             rows nu descending)."
                .into(),
            "The sampled Fresnel kernel exp(j k rho^2/(2z)) aliases beyond the offset \
             lambda z/(2 spacing) (fresnel_kernel_alias_offset_m): at 0.5 m that is 1 m, half \
             the wall, so part of the Fresnel error there is the approximation's unbounded \
             local frequency."
                .into(),
        ],
        composite: super::panels::fig4(dir, &w, &f)?,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("fig4.json"), &report)?;
    Ok(summary)
}

impl From<&paper::Fig4Depth> for Fig4Depth {
    fn from(d: &paper::Fig4Depth) -> Self {
        Self {
            depth_m: d.depth_m,
            confocal_captured_rel_l2: d.confocal_captured_rel_l2,
            non_confocal_captured_rel_l2: d.non_confocal_captured_rel_l2,
            confocal_mean_abs_diff: d.confocal_mean_abs_diff,
            non_confocal_mean_abs_diff: d.non_confocal_mean_abs_diff,
            confocal_error_smaller: d.confocal_error_smaller,
        }
    }
}

/// One map's three PNGs (RSD WDF, Fresnel WDF, |difference|) and its EXR layer.
fn write_map(
    dir: &Path,
    lambda: f64,
    m: &WdfErrorMap,
    alias: f64,
    layers: &mut Vec<(String, Array2<f64>)>,
) -> Result<Fig4Map> {
    let nu_show = SPECTRUM_PNG_NU_FACTOR / lambda;
    let tag = format!("z{}_{}", m.depth_m, m.illumination);
    let sub = format!("{}, z = {} m", m.illumination, m.depth_m);
    let names = [
        format!("fig4_wdf_rsd_{tag}.png"),
        format!("fig4_wdf_fresnel_{tag}.png"),
        format!("fig4_abs_diff_{tag}.png"),
    ];
    figures::wdf_map_labelled(
        &dir.join(&names[0]),
        &crop_nu(&m.wdf_rsd, nu_show),
        &format!("W_po RSD, normalised ({sub})"),
        "W / max|W|",
        MapStyle::Signed,
    )?;
    figures::wdf_map_labelled(
        &dir.join(&names[1]),
        &crop_nu(&m.wdf_fresnel, nu_show),
        &format!("W_po Fresnel, normalised ({sub})"),
        "W / max|W|",
        MapStyle::Signed,
    )?;
    let diff = Wdf {
        values: m.abs_diff.clone(),
        ..m.wdf_rsd.clone()
    };
    figures::wdf_map_labelled(
        &dir.join(&names[2]),
        &crop_nu(&diff, nu_show),
        &format!("|W_RSD - W_Fre| ({sub}; mean {:.4})", m.mean_abs_diff),
        "|W_RSD - W_Fre| (normalised WDFs)",
        MapStyle::Intensity,
    )?;
    // EXR: x across (columns), ν up.
    let mut t = m.abs_diff.t().as_standard_layout().to_owned();
    t.invert_axis(ndarray::Axis(0));
    layers.push((format!("abs_diff {tag}"), t));
    let [wdf_rsd_png, wdf_fresnel_png, abs_diff_png] = names;
    Ok(Fig4Map {
        depth_m: m.depth_m,
        illumination: m.illumination,
        mean_abs_diff: m.mean_abs_diff,
        max_abs_diff: m.max_abs_diff,
        captured_rel_l2: m.captured_rel_l2,
        fresnel_kernel_alias_offset_m: alias,
        predicted_error: m.predicted_error.and_then(crate::report::finite),
        wdf_rsd_png,
        wdf_fresnel_png,
        abs_diff_png,
    })
}

/// The errors over depth, both illuminations.
fn write_summary_plot(dir: &Path, per_depth: &[Fig4Depth]) -> Result<String> {
    let z: Vec<f64> = per_depth.iter().map(|d| d.depth_m).collect();
    let get = |f: fn(&Fig4Depth) -> f64| per_depth.iter().map(f).collect::<Vec<f64>>();
    let (c2, n2, cm, nm) = (
        get(|d| d.confocal_captured_rel_l2),
        get(|d| d.non_confocal_captured_rel_l2),
        get(|d| d.confocal_mean_abs_diff),
        get(|d| d.non_confocal_mean_abs_diff),
    );
    let png = "fig4_summary.png".to_string();
    figures::line_plot(
        &dir.join(&png),
        "Fig. 4: RSD vs Fresnel error of the captured field p_o",
        "target depth z (m)",
        "error",
        &[
            ("confocal ||dp_o|| / ||p_o||", &z, &c2),
            ("non-confocal ||dp_o|| / ||p_o||", &z, &n2),
            ("confocal mean |dW|", &z, &cm),
            ("non-confocal mean |dW|", &z, &nm),
        ],
    )?;
    Ok(png)
}
