//! Fig. 4: confocal vs non-confocal illumination (paper section 3.2).

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use nlos_core::analysis::focus_error::{WdfErrorStudy, wdf_error_maps};
use nlos_core::wigner::wdf1d::Wdf;
use serde::Serialize;

use crate::commands::wall::{SPECTRUM_PNG_NU_FACTOR, letters, write_exr};
use crate::figures::{self, MapStyle};
use crate::paper::{DEPTHS_M, FigureHead, crop_nu, paper_wall, square};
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
    wall_time_s: f64,
}

pub(super) fn fig4(dir: &Path) -> Result<String> {
    let start = Instant::now();
    let w = paper_wall()?;
    let lambda = w.wavelength_m;
    let target = letters(None, &w)?;
    let albedo = target.albedo(&w.grid)?;
    let study = WdfErrorStudy {
        wall: square(&w),
        wavelength_m: lambda,
        depths_m: DEPTHS_M.to_vec(),
        albedo,
        line_y_m: 0.0,
        illumination_point_m: (0.0, 0.0),
    };
    let maps = wdf_error_maps(&study)?;
    let nu_show = SPECTRUM_PNG_NU_FACTOR / lambda;
    let mut out = Vec::new();
    let mut layers = Vec::new();
    for m in &maps {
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
        out.push(Fig4Map {
            depth_m: m.depth_m,
            illumination: m.illumination,
            mean_abs_diff: m.mean_abs_diff,
            max_abs_diff: m.max_abs_diff,
            captured_rel_l2: m.captured_rel_l2,
            fresnel_kernel_alias_offset_m: lambda * m.depth_m / (2.0 * w.spacing_m),
            wdf_rsd_png: names[0].clone(),
            wdf_fresnel_png: names[1].clone(),
            abs_diff_png: names[2].clone(),
        });
    }
    let per_depth: Vec<Fig4Depth> = out
        .chunks(2)
        .map(|c| Fig4Depth {
            depth_m: c[0].depth_m,
            confocal_captured_rel_l2: c[0].captured_rel_l2,
            non_confocal_captured_rel_l2: c[1].captured_rel_l2,
            confocal_mean_abs_diff: c[0].mean_abs_diff,
            non_confocal_mean_abs_diff: c[1].mean_abs_diff,
            confocal_error_smaller: c[0].captured_rel_l2 < c[1].captured_rel_l2,
        })
        .collect();
    let z: Vec<f64> = per_depth.iter().map(|d| d.depth_m).collect();
    let get = |f: fn(&Fig4Depth) -> f64| per_depth.iter().map(f).collect::<Vec<f64>>();
    let (c2, n2, cm, nm) = (
        get(|d| d.confocal_captured_rel_l2),
        get(|d| d.non_confocal_captured_rel_l2),
        get(|d| d.confocal_mean_abs_diff),
        get(|d| d.non_confocal_mean_abs_diff),
    );
    let summary_png = "fig4_summary.png".to_string();
    figures::line_plot(
        &dir.join(&summary_png),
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
    let exr = "fig4_abs_diff.exr".to_string();
    write_exr(&dir.join(&exr), &layers)?;
    let holds: Vec<f64> = per_depth
        .iter()
        .filter(|d| d.confocal_error_smaller)
        .map(|d| d.depth_m)
        .collect();
    let fails: Vec<f64> = per_depth
        .iter()
        .filter(|d| !d.confocal_error_smaller)
        .map(|d| d.depth_m)
        .collect();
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
        ),
        target: target.text.clone(),
        target_width_m: target.width_m,
        target_height_m: target.height_m,
        line_slice_y_m: 0.0,
        illumination_point_m: (0.0, 0.0),
        maps: out,
        per_depth,
        claim_holds_at_depths_m: holds,
        claim_fails_at_depths_m: fails,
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
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("fig4.json"), &report)?;
    Ok(summary)
}

// ---------------------------------------------------------------------------------------------
// Fig. 5
