//! Fig. 3: the PSF of the paper's wall at on- and off-axis targets, its WDF band and the
//! resolution map (paper section 3).

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use ndarray::Array2;
use nlos_core::analysis::aperture::Aperture;
use nlos_core::analysis::illumination::Illumination;
use nlos_core::analysis::psf::{
    PsfPlane, ResolutionMapSpec, bandwidth, resolution, resolution_map,
};
use nlos_core::{Grid1, Grid2};
use serde::Serialize;

use crate::commands::wall::{
    BandReport, Fraunhofer, band_report, coding_runs, fraunhofer, normalised, spectrum_png,
    write_exr,
};
use crate::figures::{self, MapStyle};
use crate::paper::{DEPTHS_M, FigureHead, paper_wall, psf_setup};
use crate::report::{finite, write_json};

/// Targets of Fig. 3a: a 5 × 5 grid over the wall (m).
const FIG3A_POSITIONS_M: [f64; 5] = [-0.75, -0.375, 0.0, 0.375, 0.75];

/// The five positions of Fig. 3b, from the centre outward (m).
const FIG3B_POSITIONS_M: [(f64, f64); 5] =
    [(0.0, 0.0), (0.3, 0.0), (0.6, 0.0), (0.9, 0.0), (0.6, 0.6)];

/// The depth of Figs. 3a-b (m).
const FIG3_Z_M: f64 = 0.5;

/// Resolution map positions (m): 9 per axis over [-0.8, 0.8].
const FIG3_MAP_N: usize = 9;

const FIG3_MAP_STEP_M: f64 = 0.2;

/// Side of the checkerboard squares of Fig. 3c (m) over the box |x|, |y| <= 0.5 m.
const CHECKER_SQUARE_M: f64 = 0.1;

const CHECKER_HALF_M: f64 = 0.5;

/// Fig. 3c profiles show |x| <= this (m).
const PROFILE_HALF_M: f64 = 0.2;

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
    spectrum_png: String,
}

#[derive(Debug, Serialize)]
struct OnAxisBand {
    z_m: f64,
    fwhm_x_m: Option<f64>,
    #[serde(flatten)]
    fraunhofer: Fraunhofer,
    #[serde(flatten)]
    band: BandReport,
    /// nu_x_half_width / (NA/λ).
    nu_x_half_width_over_na_lambda: Option<f64>,
    /// radial 95 % radius / (NA/λ).
    radial_radius_over_na_lambda: Option<f64>,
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
    wall_time_s: f64,
}

pub(super) fn fig3(dir: &Path) -> Result<String> {
    let start = Instant::now();
    let w = paper_wall()?;
    let lambda = w.wavelength_m;
    let ps = psf_setup(&w);
    let d = 2.0 * w.half_side_m + w.spacing_m;
    let mut exr_layers = Vec::new();

    // a. The PSFs of a grid of targets at z = 0.5 m, each normalised to its own peak.
    let plane = PsfPlane::new(&ps, FIG3_Z_M)?;
    let mut multi = Array2::<f64>::zeros(w.grid.shape());
    for &y in &FIG3A_POSITIONS_M {
        for &x in &FIG3A_POSITIONS_M {
            multi += &normalised(&plane.psf(x, y)?.intensity);
        }
    }
    let fig3a_png = "fig3a_psf_multi.png".to_string();
    figures::plane_map(
        &dir.join(&fig3a_png),
        multi.view(),
        &w.grid,
        &format!(
            "Fig. 3a: PSFs of 5x5 point targets, Eq. 16 (2 m wall, z = {FIG3_Z_M} m, lambda = \
             {lambda} m)"
        ),
        "sum of PSFs (each max 1, log)",
        MapStyle::IntensityLog(3.0),
    )?;
    exr_layers.push(("fig3a_psf_sum z=0.500m".to_string(), multi));

    // b. Spectra of the focused field at five positions.
    let mut positions = Vec::new();
    for (k, &(x, y)) in FIG3B_POSITIONS_M.iter().enumerate() {
        let p = plane.psf(x, y)?;
        let r = resolution(&p)?;
        let b = bandwidth(&p)?;
        let png = format!("fig3b_spectrum_{}.png", k + 1);
        spectrum_png(
            &dir.join(&png),
            &b,
            lambda,
            &format!(
                "Fig. 3b box {}: spectrum of the focused field, target ({x}, {y}, {FIG3_Z_M}) m",
                k + 1
            ),
        )?;
        positions.push(Fig3Position {
            box_number: k + 1,
            x_m: x,
            y_m: y,
            z_m: FIG3_Z_M,
            fwhm_x_m: r.fwhm_x_m,
            fwhm_y_m: r.fwhm_y_m,
            peak_x_m: r.peak.x_m,
            peak_y_m: r.peak.y_m,
            fraunhofer: fraunhofer(lambda, FIG3_Z_M, (d, d), (r.fwhm_x_m, r.fwhm_y_m)),
            band: band_report(&b, w.half_side_m, FIG3_Z_M, lambda),
            spectrum_png: png,
        });
    }

    // c. On-axis PSF profiles and bandwidth over depth.
    let mut on_axis = Vec::new();
    let mut profiles: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    let j_keep: Vec<usize> = (0..w.grid.x.len())
        .filter(|&j| w.grid.x.coord(j).abs() <= PROFILE_HALF_M + 1e-12)
        .collect();
    for &z in &DEPTHS_M {
        let p = PsfPlane::new(&ps, z)?.psf(0.0, 0.0)?;
        let r = resolution(&p)?;
        let b = bandwidth(&p)?;
        let band = band_report(&b, w.half_side_m, z, lambda);
        let na = band.na_over_lambda_cycles_per_m;
        on_axis.push(OnAxisBand {
            z_m: z,
            fwhm_x_m: r.fwhm_x_m,
            fraunhofer: fraunhofer(lambda, z, (d, d), (r.fwhm_x_m, r.fwhm_y_m)),
            nu_x_half_width_over_na_lambda: na
                .and_then(|n| finite(b.nu_x_half_width_cycles_per_m / n)),
            radial_radius_over_na_lambda: na.and_then(|n| finite(b.radial_radius_cycles_per_m / n)),
            band,
        });
        let row = p.intensity.row(r.peak.index.0);
        let m = row.iter().fold(0.0f64, |m, &v| m.max(v));
        profiles.push((
            format!("z = {z} m"),
            j_keep.iter().map(|&j| w.grid.x.coord(j)).collect(),
            j_keep.iter().map(|&j| row[j] / m).collect(),
        ));
    }
    let fig3c_profile_png = "fig3c_psf_profiles.png".to_string();
    let series: Vec<(&str, &[f64], &[f64])> = profiles
        .iter()
        .map(|(n, x, y)| (n.as_str(), x.as_slice(), y.as_slice()))
        .collect();
    figures::line_plot(
        &dir.join(&fig3c_profile_png),
        &format!("Fig. 3c: on-axis PSF profiles along x, y = 0 (lambda = {lambda} m)"),
        "x (m)",
        "PSF (normalised to max 1)",
        &series,
    )?;

    // c. A checkerboard imaged at z = 0.5 m and 2 m (the one-way model, u = 1, so that the image
    // is the PSF-limited reconstruction of the albedo).
    let albedo = Array2::from_shape_fn(w.grid.shape(), |(i, j)| {
        let (x, y) = (w.grid.x.coord(j), w.grid.y.coord(i));
        if x.abs() >= CHECKER_HALF_M || y.abs() >= CHECKER_HALF_M {
            return 0.0;
        }
        let (a, b) = (
            ((x + CHECKER_HALF_M) / CHECKER_SQUARE_M).floor() as i64,
            ((y + CHECKER_HALF_M) / CHECKER_SQUARE_M).floor() as i64,
        );
        f64::from(u8::from((a + b) % 2 == 0))
    });
    let mut checkers = Vec::new();
    for z in [0.5, 2.0] {
        let runs = coding_runs(
            &w.grid,
            &[Aperture::Square {
                half_side_m: w.half_side_m,
            }],
            lambda,
            z,
            &Illumination::Uniform,
            albedo.view(),
        )?;
        let r = &runs[0];
        let png = format!("fig3c_checkerboard_z{z}.png");
        let img = normalised(&r.reconstruction.mapv(|c| c.norm()));
        figures::plane_map(
            &dir.join(&png),
            img.view(),
            &w.grid,
            &format!(
                "Fig. 3c: checkerboard ({CHECKER_SQUARE_M} m squares) reconstructed at z = {z} m"
            ),
            "|p_r| (normalised)",
            MapStyle::Intensity,
        )?;
        exr_layers.push((format!("fig3c_checkerboard z={z:.3}m"), img));
        checkers.push(Checker {
            z_m: z,
            png,
            correlation: r.correlation,
            nrmse: r.nrmse,
        });
    }

    // The resolution map: 9 x 9 positions x 4 depths.
    let pos: Vec<f64> = Grid1::centered(FIG3_MAP_N, FIG3_MAP_STEP_M)?.coords();
    let map = resolution_map(
        &ps,
        &ResolutionMapSpec {
            xs_m: pos.clone(),
            ys_m: pos.clone(),
            depths_m: DEPTHS_M.to_vec(),
        },
    )?;
    let entries: Vec<MapEntry> = map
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
        })
        .collect();
    let n = FIG3_MAP_N;
    let mid = n / 2;
    let curves: Vec<(String, Vec<f64>)> = DEPTHS_M
        .iter()
        .enumerate()
        .map(|(k, z)| {
            (
                format!("z = {z} m"),
                (0..n)
                    .map(|ix| {
                        map.get(k, mid, ix)
                            .and_then(|s| s.ratio_x())
                            .unwrap_or(f64::NAN)
                    })
                    .collect(),
            )
        })
        .collect();
    let series: Vec<(&str, &[f64], &[f64])> = curves
        .iter()
        .map(|(n, v)| (n.as_str(), pos.as_slice(), v.as_slice()))
        .collect();
    let resolution_map_png = "fig3_resolution_ratio.png".to_string();
    figures::line_plot(
        &dir.join(&resolution_map_png),
        "Lateral resolution: FWHM_x / (0.886 lambda z / D) along y_t = 0 (D = 2.01 m)",
        "target x_t (m)",
        "FWHM_x / Fraunhofer estimate",
        &series,
    )?;
    let tgrid = Grid2::new(
        Grid1::centered(n, FIG3_MAP_STEP_M)?,
        Grid1::centered(n, FIG3_MAP_STEP_M)?,
    );
    let fwhm0 = Array2::from_shape_fn((n, n), |(iy, ix)| {
        map.get(0, iy, ix)
            .and_then(|s| s.resolution.fwhm_x_m)
            .map_or(f64::NAN, |v| v * 100.0)
    });
    let resolution_map_fwhm_png = "fig3_resolution_map_z0.5.png".to_string();
    figures::plane_map(
        &dir.join(&resolution_map_fwhm_png),
        fwhm0.view(),
        &tgrid,
        "FWHM_x of the PSF over target positions (x_t, y_t), z = 0.5 m",
        "FWHM_x (cm)",
        MapStyle::Intensity,
    )?;
    let exr = "fig3.exr".to_string();
    write_exr(&dir.join(&exr), &exr_layers)?;

    let on0 = &on_axis;
    let summary = format!(
        "fig3: on-axis nu_x 10 % half width {} cycles/m vs NA/lambda {} at z = {:?} m; \
         FWHM_x/Fraunhofer on axis {}",
        on0.iter()
            .map(|o| format!(
                "{:.2}",
                o.band.nu_x_half_width_cycles_per_m.unwrap_or(f64::NAN)
            ))
            .collect::<Vec<_>>()
            .join("/"),
        on0.iter()
            .map(|o| format!(
                "{:.2}",
                o.band.na_over_lambda_cycles_per_m.unwrap_or(f64::NAN)
            ))
            .collect::<Vec<_>>()
            .join("/"),
        DEPTHS_M,
        on0.iter()
            .map(|o| format!(
                "{:.3}",
                o.fraunhofer.fwhm_x_over_fraunhofer.unwrap_or(f64::NAN)
            ))
            .collect::<Vec<_>>()
            .join("/"),
    );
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
        ),
        fig3a_png,
        fig3a_z_m: FIG3_Z_M,
        fig3a_targets_x_m: FIG3A_POSITIONS_M.to_vec(),
        fig3a_targets_y_m: FIG3A_POSITIONS_M.to_vec(),
        fig3b_positions: positions,
        on_axis_bandwidth: on_axis,
        fig3c_profile_png,
        fig3c_checkerboard_square_m: CHECKER_SQUARE_M,
        fig3c_checkerboards: checkers,
        resolution_map_png,
        resolution_map_fwhm_png,
        resolution_map_aperture_width_m: map.aperture_width_m.0,
        resolution_map: entries,
        exr,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    write_json(&dir.join("fig3.json"), &report)?;
    Ok(summary)
}

// ---------------------------------------------------------------------------------------------
// Fig. 4
