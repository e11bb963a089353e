//! Fig. 3: the PSF of the paper's wall at on- and off-axis targets, its WDF band and the
//! resolution map (paper section 3). The numbers are [`nlos_core::analysis::paper::fig3`]'s.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use ndarray::Array2;
use nlos_core::analysis::paper::{self, Fig3, Fig3Spec, PaperSetup};
use nlos_core::{Grid1, Grid2};
use serde::Serialize;

use crate::commands::wall::{BandReport, DiffractionReport, Fraunhofer, spectrum_png, write_exr};
use crate::figures::{self, MapStyle};
use crate::paper::FigureHead;
use crate::report::{finite, write_json};

#[derive(Debug, Serialize)]
struct Fig3Position {
    box_number: usize,
    x_m: f64,
    y_m: f64,
    z_m: f64,
    fwhm_x_m: Option<f64>,
    fwhm_y_m: Option<f64>,
    peak_x_m: f64,
    peak_y_m: f64,
    #[serde(flatten)]
    fraunhofer: Fraunhofer,
    #[serde(flatten)]
    band: BandReport,
    #[serde(flatten)]
    diffraction: DiffractionReport,
    /// The PSF's predicted relative L2 error (its focusing plan's).
    predicted_error: Option<f64>,
    spectrum_png: String,
}

#[derive(Debug, Serialize)]
struct OnAxisBand {
    z_m: f64,
    fwhm_x_m: Option<f64>,
    /// The FWHM of the profile sampled 8 times finer than the wall (m).
    fine_fwhm_x_m: Option<f64>,
    #[serde(flatten)]
    fraunhofer: Fraunhofer,
    #[serde(flatten)]
    band: BandReport,
    /// nu_x_half_width / (NA/λ).
    nu_x_half_width_over_na_lambda: Option<f64>,
    /// radial 95 % radius / (NA/λ).
    radial_radius_over_na_lambda: Option<f64>,
    #[serde(flatten)]
    diffraction: DiffractionReport,
    /// The PSF's predicted relative L2 error (its focusing plan's).
    predicted_error: Option<f64>,
}

#[derive(Debug, Serialize)]
struct MapEntry {
    x_m: f64,
    y_m: f64,
    z_m: f64,
    fwhm_x_m: Option<f64>,
    fwhm_y_m: Option<f64>,
    fwhm_x_over_fraunhofer: Option<f64>,
    fwhm_y_over_fraunhofer: Option<f64>,
    effective_na_x: f64,
    effective_na_y: f64,
    fwhm_x_over_diffraction: Option<f64>,
    fwhm_y_over_diffraction: Option<f64>,
}

#[derive(Debug, Serialize)]
struct Checker {
    z_m: f64,
    png: String,
    /// Pearson correlation of |p_r| with the checkerboard albedo.
    correlation: f64,
    /// Least-squares-scaled normalised L2 error of |p_r|.
    nrmse: f64,
}

#[derive(Debug, Serialize)]
struct Fig3Report {
    #[serde(flatten)]
    head: FigureHead,
    fig3a_png: String,
    /// 3a's map (its window covers the targets beyond the wall: its own EXR).
    fig3a_exr: String,
    fig3a_z_m: f64,
    fig3a_targets_x_m: Vec<f64>,
    fig3a_targets_y_m: Vec<f64>,
    fig3b_positions: Vec<Fig3Position>,
    on_axis_bandwidth: Vec<OnAxisBand>,
    fig3c_profile_png: String,
    fig3c_checkerboard_square_m: f64,
    fig3c_checkerboards: Vec<Checker>,
    resolution_map_png: String,
    resolution_map_fwhm_png: String,
    resolution_map_aperture_width_m: f64,
    /// Entries in the order depth, then y, then x.
    resolution_map: Vec<MapEntry>,
    exr: String,
    /// The composite figure (PNG, SVG).
    composite: Vec<String>,
    wall_time_s: f64,
}

/// The EXR layers of the figure: name and `(ny, nx)` array.
type Layers = Vec<(String, Array2<f64>)>;

pub(super) fn fig3(dir: &Path, setup: &PaperSetup, spec: &Fig3Spec) -> Result<String> {
    let start = Instant::now();
    let w = *setup;
    let f = paper::fig3(&w, spec)?;
    let mut layers = Layers::new();
    let (fig3a_png, fig3a_exr) = write_psf_sum(dir, &w, &f)?;
    let positions = write_boxes(dir, &w, &f)?;
    let fig3c_profile_png = write_profiles(dir, &w, &f)?;
    let checkers = write_checkers(dir, &w, &f, &mut layers)?;
    let (resolution_map_png, resolution_map_fwhm_png) = write_map(dir, &f)?;
    let exr = "fig3.exr".to_string();
    write_exr(&dir.join(&exr), &layers)?;
    let on_axis = on_axis(&f, w.wavelength_m);
    let summary = summary(&on_axis, &f.spec.depths_m);
    let report = Fig3Report {
        head: FigureHead::new(
            "fig3",
            "PSF (paper Eq. 16) of point targets on the 2 m wall: a. PSFs of a target \
             grid at z = 0.5 m (log, each normalised); b. spectra of the focused field \
             at five positions with two bandwidth figures; c. on-axis PSF profiles at \
             z = 0.5-2 m and a checkerboard reconstructed (one-way model, u = 1) at 0.5 \
             and 2 m; plus the FWHM map over 9x9 positions x 4 depths against the \
             Fraunhofer estimate",
            &w,
            *spec == Fig3Spec::paper(),
        ),
        fig3a_png,
        fig3a_exr,
        fig3a_z_m: f.spec.z_m,
        fig3a_targets_x_m: f.spec.grid_positions_m.clone(),
        fig3a_targets_y_m: f.spec.grid_positions_m.clone(),
        fig3b_positions: positions,
        on_axis_bandwidth: on_axis,
        fig3c_profile_png,
        fig3c_checkerboard_square_m: f.spec.checker_square_m,
        fig3c_checkerboards: checkers,
        resolution_map_png,
        resolution_map_fwhm_png,
        resolution_map_aperture_width_m: f.map.aperture_width_m.0,
        resolution_map: map_entries(&f),
        exr,
        composite: super::panels::fig3(dir, &w, &f)?,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("fig3.json"), &report)?;
    Ok(summary)
}

/// a. The PSFs of a grid of targets, each normalised to its own peak.
fn write_psf_sum(dir: &Path, w: &PaperSetup, f: &Fig3) -> Result<(String, String)> {
    let png = "fig3a_psf_multi.png".to_string();
    figures::plane_map(
        &dir.join(&png),
        f.psf_sum.view(),
        &f.psf_sum_grid,
        &format!(
            "Fig. 3a: PSFs of {0}x{0} point targets, Eq. 16 ({1} m wall, z = {2} m, lambda = {3} m)",
            f.spec.grid_positions_m.len(),
            2.0 * w.half_side_m,
            f.spec.z_m,
            w.wavelength_m
        ),
        "sum of PSFs (each max 1, log)",
        MapStyle::IntensityLog(3.0),
    )?;
    let exr = "fig3a.exr".to_string();
    write_exr(
        &dir.join(&exr),
        &[(
            format!("fig3a_psf_sum z={:.3}m", f.spec.z_m),
            f.psf_sum.clone(),
        )],
    )?;
    Ok((png, exr))
}

/// b. The spectra of the focused field at the boxes' positions.
fn write_boxes(dir: &Path, w: &PaperSetup, f: &Fig3) -> Result<Vec<Fig3Position>> {
    let mut out = Vec::new();
    for (k, b) in f.boxes.iter().enumerate() {
        let t = b.target;
        let png = format!("fig3b_spectrum_{}.png", k + 1);
        spectrum_png(
            &dir.join(&png),
            &b.bandwidth,
            w.wavelength_m,
            &format!(
                "Fig. 3b box {}: spectrum of the focused field, target ({}, {}, {}) m",
                k + 1,
                t.x_m,
                t.y_m,
                t.z_m
            ),
        )?;
        out.push(Fig3Position {
            box_number: k + 1,
            x_m: t.x_m,
            y_m: t.y_m,
            z_m: t.z_m,
            fwhm_x_m: b.resolution.fwhm_x_m,
            fwhm_y_m: b.resolution.fwhm_y_m,
            peak_x_m: b.resolution.peak.x_m,
            peak_y_m: b.resolution.peak.y_m,
            fraunhofer: b.fraunhofer.into(),
            band: b.band.into(),
            diffraction: DiffractionReport::new(
                &b.covered,
                &b.effective_na,
                w.wavelength_m,
                (b.resolution.fwhm_x_m, b.resolution.fwhm_y_m),
            ),
            predicted_error: b.predicted_error.and_then(finite),
            spectrum_png: png,
        });
    }
    Ok(out)
}

/// c. The on-axis bandwidths over depth, for the JSON.
fn on_axis(f: &Fig3, wavelength_m: f64) -> Vec<OnAxisBand> {
    f.on_axis
        .iter()
        .map(|o| OnAxisBand {
            z_m: o.z_m,
            fwhm_x_m: o.resolution.fwhm_x_m,
            fine_fwhm_x_m: o.fine_fwhm_x_m,
            fraunhofer: o.fraunhofer.into(),
            nu_x_half_width_over_na_lambda: o.band.nu_x_half_width_over_na_lambda(),
            radial_radius_over_na_lambda: o.band.radial_radius_over_na_lambda(),
            diffraction: DiffractionReport::new(
                &o.covered,
                &o.effective_na,
                wavelength_m,
                (o.resolution.fwhm_x_m, o.resolution.fwhm_y_m),
            ),
            band: o.band.into(),
            predicted_error: o.predicted_error.and_then(finite),
        })
        .collect()
}

/// c. The on-axis PSF profiles over depth.
fn write_profiles(dir: &Path, w: &PaperSetup, f: &Fig3) -> Result<String> {
    let names: Vec<String> = f
        .on_axis
        .iter()
        .map(|o| format!("z = {} m", o.z_m))
        .collect();
    let series: Vec<(&str, &[f64], &[f64])> = f
        .on_axis
        .iter()
        .zip(&names)
        .map(|(o, n)| (n.as_str(), o.profile_x_m.as_slice(), o.profile.as_slice()))
        .collect();
    let png = "fig3c_psf_profiles.png".to_string();
    figures::line_plot(
        &dir.join(&png),
        &format!(
            "Fig. 3c: on-axis PSF profiles along x, y = 0 (lambda = {} m)",
            w.wavelength_m
        ),
        "x (m)",
        "PSF (normalised to max 1)",
        &series,
    )?;
    Ok(png)
}

/// c. The checkerboard reconstructions.
fn write_checkers(
    dir: &Path,
    w: &PaperSetup,
    f: &Fig3,
    layers: &mut Layers,
) -> Result<Vec<Checker>> {
    let mut out = Vec::new();
    for c in &f.checkers {
        let z = c.z_m;
        let png = format!("fig3c_checkerboard_z{z}.png");
        figures::plane_map(
            &dir.join(&png),
            c.image.view(),
            &w.grid,
            &format!(
                "Fig. 3c: checkerboard ({} m squares) reconstructed at z = {z} m",
                f.spec.checker_square_m
            ),
            "|p_r| (normalised)",
            MapStyle::Intensity,
        )?;
        layers.push((format!("fig3c_checkerboard z={z:.3}m"), c.image.clone()));
        out.push(Checker {
            z_m: z,
            png,
            correlation: c.correlation,
            nrmse: c.nrmse,
        });
    }
    Ok(out)
}

/// The resolution map's two PNGs: the ratio along y_t = 0 per depth and the FWHM_x map at the
/// first depth.
fn write_map(dir: &Path, f: &Fig3) -> Result<(String, String)> {
    let pos = f.spec.map_positions_m()?;
    let names: Vec<String> = f
        .spec
        .depths_m
        .iter()
        .map(|z| format!("z = {z} m"))
        .collect();
    let series: Vec<(&str, &[f64], &[f64])> = names
        .iter()
        .zip(&f.map_ratio_na_x_middle_row)
        .map(|(n, v)| (n.as_str(), pos.as_slice(), v.as_slice()))
        .collect();
    let ratio_png = "fig3_resolution_ratio.png".to_string();
    figures::line_plot(
        &dir.join(&ratio_png),
        "Lateral resolution: FWHM_x / (0.886 lambda / (2 NA_x(x_t, z))) along y_t = 0",
        "target x_t (m)",
        "FWHM_x / diffraction limit",
        &series,
    )?;
    let (n, step) = (f.spec.map_n, f.spec.map_step_m);
    let tgrid = Grid2::new(Grid1::centered(n, step)?, Grid1::centered(n, step)?);
    let fwhm_png = "fig3_resolution_map_z0.5.png".to_string();
    figures::plane_map(
        &dir.join(&fwhm_png),
        f.map_fwhm_x_first_depth_m.mapv(|v| v * 100.0).view(),
        &tgrid,
        "FWHM_x of the PSF over target positions (x_t, y_t), z = 0.5 m",
        "FWHM_x (cm)",
        MapStyle::Intensity,
    )?;
    Ok((ratio_png, fwhm_png))
}

fn map_entries(f: &Fig3) -> Vec<MapEntry> {
    f.map
        .samples
        .iter()
        .map(|s| MapEntry {
            x_m: s.target.x_m,
            y_m: s.target.y_m,
            z_m: s.target.z_m,
            fwhm_x_m: s.resolution.fwhm_x_m,
            fwhm_y_m: s.resolution.fwhm_y_m,
            fwhm_x_over_fraunhofer: s.ratio_x(),
            fwhm_y_over_fraunhofer: s.ratio_y(),
            effective_na_x: s.effective_na.na_x,
            effective_na_y: s.effective_na.na_y,
            fwhm_x_over_diffraction: s.ratio_na_x(),
            fwhm_y_over_diffraction: s.ratio_na_y(),
        })
        .collect()
}

/// The terminal line: on-axis band against NA/λ and FWHM against Fraunhofer, per depth.
fn summary(on0: &[OnAxisBand], depths: &[f64]) -> String {
    let join = |v: Vec<String>| v.join("/");
    format!(
        "fig3: on-axis nu_x 10 % half width {} cycles/m vs NA/lambda {} at z = {:?} m; \
         FWHM_x/Fraunhofer on axis {}",
        join(
            on0.iter()
                .map(|o| format!(
                    "{:.2}",
                    o.band.nu_x_half_width_cycles_per_m.unwrap_or(f64::NAN)
                ))
                .collect()
        ),
        join(
            on0.iter()
                .map(|o| format!(
                    "{:.2}",
                    o.band.na_over_lambda_cycles_per_m.unwrap_or(f64::NAN)
                ))
                .collect()
        ),
        depths,
        join(
            on0.iter()
                .map(|o| format!(
                    "{:.3}",
                    o.fraunhofer.fwhm_x_over_fraunhofer.unwrap_or(f64::NAN)
                ))
                .collect()
        ),
    )
}
