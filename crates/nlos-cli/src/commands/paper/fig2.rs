//! Fig. 2: the WDF of a field and its propagation by the RSD (Eq. 8) and Fresnel (shear)
//! operators, checked against the space-domain propagators (paper section 2). The numbers are
//! [`nlos_core::analysis::paper::fig2`]'s.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use ndarray::ArrayView2;
use nlos_cli::io::npy;
use nlos_core::analysis::paper::{self, Fig2Spec};
use nlos_core::wigner::wdf1d::Wdf;
use serde::Serialize;

use crate::figures::{self, MapStyle};
use crate::report::{finite, write_json};
use crate::term;

/// The parameters of Fig. 2 in the JSON ([`Fig2Spec::paper`]).
#[derive(Debug, Clone, Copy, Serialize)]
struct Fig2Params {
    wavelength_m: f64,
    spacing_m: f64,
    samples: usize,
    gaussian_sigma_m: f64,
    z_m: f64,
}

impl From<Fig2Spec> for Fig2Params {
    fn from(p: Fig2Spec) -> Self {
        Self {
            wavelength_m: p.wavelength_m,
            spacing_m: p.spacing_m,
            samples: p.samples,
            gaussian_sigma_m: p.gaussian_sigma_m,
            z_m: p.z_m,
        }
    }
}

/// The kernel's WDF has isolated extreme samples near x = 0; its map's colour limits sit at this
/// quantile of |W| so that the structure elsewhere shows.
pub(super) const KERNEL_CLIP_QUANTILE: f64 = 0.99;

/// Half width of the x range the WDF maps show (m).
pub(super) const DISPLAY_X_MAX_M: f64 = 1.5;

/// One WDF panel in the JSON: its axes and value range.
#[derive(Debug, Serialize)]
struct Panel {
    file: String,
    data_file: String,
    x0_m: f64,
    dx_m: f64,
    nx: usize,
    nu0_cycles_per_m: f64,
    dnu_cycles_per_m: f64,
    nnu: usize,
    min: Option<f64>,
    max: Option<f64>,
}

#[derive(Debug, Serialize)]
struct Fig2Report {
    figure: &'static str,
    version: &'static str,
    description: &'static str,
    /// Whether the parameters are the paper's ([`Fig2Spec::paper`]).
    paper_parameters: bool,
    parameters: Fig2Params,
    /// The PNGs show |x| <= this (m) and |nu| <= 1/lambda; the NPY files hold the whole arrays
    /// (axes below).
    display_x_max_m: f64,
    input_wdf: Panel,
    rsd_kernel_wdf: Panel,
    rsd_output_wdf: Panel,
    fresnel_output_wdf: Panel,
    intensity_plot: String,
    /// `‖I_RSD(Eq. 8 marginal) − |f ⊛ h_RSD|²‖ / ‖|f ⊛ h_RSD|²‖` (FFT convolution with the
    /// point-sampled kernel).
    rsd_intensity_rel_error_vs_spatial: Option<f64>,
    /// `‖I_Fre(Eq. 9 marginal) − |f ⊛ h_Fre|²‖ / ‖|f ⊛ h_Fre|²‖` (Fresnel transfer function).
    fresnel_intensity_rel_error_vs_spatial: Option<f64>,
    /// `‖I_Fre − I_RSD‖ / ‖I_RSD‖` after normalising both to unit maximum: how far the paraxial
    /// propagator is from the exact one here.
    rsd_vs_fresnel_intensity_rel_difference: Option<f64>,
    /// Peak positions of the two intensity projections (m).
    rsd_intensity_peak_x_m: f64,
    fresnel_intensity_peak_x_m: f64,
    /// Fraction of `Σ|W|` the shear moved out of the window (0 = the window holds it all).
    fresnel_escaped_abs_fraction: f64,
    /// The sheared WDF's predicted relative L2 error (`nlos wdf --propagate fresnel`'s bound);
    /// `null` with the reason where none holds.
    fresnel_output_predicted_error: Option<f64>,
    fresnel_output_predicted_error_unavailable: Option<String>,
    /// Always `null` (Eq. 8 has no bound): see `rsd_output_predicted_error_unavailable`.
    rsd_output_predicted_error: Option<f64>,
    rsd_output_predicted_error_unavailable: &'static str,
    /// The composite figure (PNG, SVG).
    composite: Vec<String>,
    wall_time_s: f64,
}

/// The part of `w` with `|x| ≤ x_max` and `|ν| ≤ nu_max`, for display.
pub(super) fn crop(w: &Wdf, x_max: f64, nu_max: f64) -> Wdf {
    let (nx, nnu) = w.values.dim();
    let rows: Vec<usize> = (0..nx).filter(|&i| w.x(i).abs() <= x_max).collect();
    let cols: Vec<usize> = (0..nnu).filter(|&q| w.nu(q).abs() <= nu_max).collect();
    let (Some(&i0), Some(&q0)) = (rows.first(), cols.first()) else {
        return w.clone();
    };
    let values = w
        .values
        .slice(ndarray::s![i0..i0 + rows.len(), q0..q0 + cols.len()])
        .to_owned();
    Wdf {
        values,
        x0_m: w.x(i0),
        dx_m: w.dx_m,
        nu0_cycles_per_m: w.nu(q0),
        dnu_cycles_per_m: w.dnu_cycles_per_m,
    }
}

/// Writes one WDF panel: the PNG shows `|x| ≤ DISPLAY_X_MAX_M`, `|ν| ≤ 1/λ` (the propagating
/// band); the NPY holds the whole array.
fn panel(
    dir: &Path,
    stem: &str,
    w: &Wdf,
    wavelength_m: f64,
    title: &str,
    style: MapStyle,
) -> Result<Panel> {
    let (nx, nnu) = w.values.dim();
    let png = format!("{stem}.png");
    let data = format!("{stem}.npy");
    let shown = crop(w, DISPLAY_X_MAX_M, 1.0 / wavelength_m);
    figures::wdf_map(&dir.join(&png), &shown, title, style)?;
    npy::write_f64(&dir.join(&data), &w.values.view().into_dyn())
        .map_err(crate::engine::npy_error)?;
    let (min, max) = min_max(w.values.view());
    Ok(Panel {
        file: png,
        data_file: data,
        x0_m: w.x0_m,
        dx_m: w.dx_m,
        nx,
        nu0_cycles_per_m: w.nu0_cycles_per_m,
        dnu_cycles_per_m: w.dnu_cycles_per_m,
        nnu,
        min: finite(min),
        max: finite(max),
    })
}

fn min_max(a: ArrayView2<f64>) -> (f64, f64) {
    a.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        })
}

fn normalised(a: &[f64]) -> Vec<f64> {
    let m = a.iter().copied().fold(0.0, f64::max);
    a.iter().map(|v| v / m).collect()
}

/// Paper Fig. 2 ([`paper::fig2`]): the input WDF; the RSD kernel's WDF and the RSD-propagated
/// WDF (Eq. 8); the Fresnel-propagated (sheared, Eq. 9) WDF; the intensity projections of both
/// (Eq. 10).
pub(super) fn fig2(dir: &Path, spec: &Fig2Spec, quiet: bool) -> Result<()> {
    let start = Instant::now();
    let f = paper::fig2(spec)?;
    let p = f.spec;
    let wall_time_s = start.elapsed().as_secs_f64();
    let lam = p.wavelength_m;
    let s = p.gaussian_sigma_m;
    let sub = format!("lambda = {lam} m, z = {} m", p.z_m);
    let report = Fig2Report {
        figure: "fig2",
        version: env!("CARGO_PKG_VERSION"),
        description: "RSD (x-convolution with the kernel's WDF, paper Eq. 8) and Fresnel \
                      (shear x - lambda z nu, Eq. 9) propagation of one input WDF, and the \
                      intensity projections (Eq. 10); nu in cycles/m",
        paper_parameters: p == Fig2Spec::paper(),
        parameters: p.into(),
        display_x_max_m: DISPLAY_X_MAX_M,
        input_wdf: panel(
            dir,
            "fig2_input_wdf",
            &f.input_wdf,
            lam,
            &format!("Input WDF W_fi (Gaussian, s = {s} m)"),
            MapStyle::Signed,
        )?,
        rsd_kernel_wdf: panel(
            dir,
            "fig2_rsd_kernel_wdf",
            &f.rsd_kernel_wdf,
            lam,
            &format!("RSD kernel WDF W_h ({sub})"),
            MapStyle::SignedClipped(KERNEL_CLIP_QUANTILE),
        )?,
        rsd_output_wdf: panel(
            dir,
            "fig2_rsd_output_wdf",
            &f.rsd_output_wdf,
            lam,
            &format!("RSD output WDF, Eq. 8 ({sub})"),
            MapStyle::Signed,
        )?,
        fresnel_output_wdf: panel(
            dir,
            "fig2_fresnel_output_wdf",
            &f.fresnel_output_wdf,
            lam,
            &format!("Fresnel output WDF, shear Eq. 9 ({sub})"),
            MapStyle::Signed,
        )?,
        intensity_plot: "fig2_intensity.png".into(),
        rsd_intensity_rel_error_vs_spatial: f.rsd_intensity_rel_error_vs_spatial,
        fresnel_intensity_rel_error_vs_spatial: f.fresnel_intensity_rel_error_vs_spatial,
        rsd_vs_fresnel_intensity_rel_difference: f.rsd_vs_fresnel_intensity_rel_difference,
        rsd_intensity_peak_x_m: f.rsd_intensity_peak_x_m,
        fresnel_intensity_peak_x_m: f.fresnel_intensity_peak_x_m,
        fresnel_escaped_abs_fraction: f.fresnel_escaped_abs_fraction,
        fresnel_output_predicted_error: f.fresnel_predicted_error.relative_l2.and_then(finite),
        fresnel_output_predicted_error_unavailable: f.fresnel_predicted_error.unavailable.clone(),
        rsd_output_predicted_error: None,
        rsd_output_predicted_error_unavailable: crate::commands::wdf::RSD_UNPREDICTED,
        composite: super::panels::fig2(dir, &f)?,
        wall_time_s,
    };
    let xs = f.grid.coords();
    figures::line_plot(
        &dir.join(&report.intensity_plot),
        &format!("Intensity projections, Eq. 10 ({sub})"),
        "x (m)",
        "intensity (normalised to max 1)",
        &[
            ("RSD (Eq. 8 marginal)", &xs, &normalised(&f.rsd_intensity)),
            (
                "Fresnel (Eq. 9 marginal)",
                &xs,
                &normalised(&f.fresnel_intensity),
            ),
        ],
    )?;
    write_json(&dir.join("fig2.json"), &report)?;
    if !quiet {
        summary(dir, &report, wall_time_s);
    }
    Ok(())
}

fn summary(dir: &Path, report: &Fig2Report, wall_time_s: f64) {
    term::out(&format!(
        "fig2 -> {}: 4 WDF maps + intensity plot; intensity vs spatial propagator: RSD {:.1e}, \
         Fresnel {:.1e}; RSD vs Fresnel intensity difference {:.3}; {:.2} s",
        dir.display(),
        report
            .rsd_intensity_rel_error_vs_spatial
            .unwrap_or(f64::NAN),
        report
            .fresnel_intensity_rel_error_vs_spatial
            .unwrap_or(f64::NAN),
        report
            .rsd_vs_fresnel_intensity_rel_difference
            .unwrap_or(f64::NAN),
        wall_time_s
    ));
}
