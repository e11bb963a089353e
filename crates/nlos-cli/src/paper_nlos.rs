//! `nlos paper fig3|fig4|fig5|fig6|sampling`: the paper's NLOS figures (sections 3-4).
//!
//! All figures use the paper's setup: the 2 m × 2 m relay wall (N = 1 m, Eq. 15) sampled every
//! 1 cm (201 × 201 samples, the paper's Δ), λ = 4 cm, depths 0.5–2 m. Each writes PNGs (x across,
//! +y up, units on the axes), EXR float32 data where the maps are data, and `<figure>.json` with
//! every number behind the images. The numerics are `nlos-core`'s; this module picks the
//! parameters the paper gives (and states the ones it does not: target positions, the letters'
//! size, ε, seeds) and lays out the results.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use ndarray::{Array2, s};
use nlos_core::analysis::aperture::{Aperture, Wall};
use nlos_core::analysis::focus_error::{
    FocusErrorCase, WdfErrorStudy, focus_error, wdf_error_maps,
};
use nlos_core::analysis::illumination::Illumination;
use nlos_core::analysis::psf::{
    PointTarget, PsfPlane, PsfSetup, ResolutionMapSpec, bandwidth, resolution, resolution_map,
};
use nlos_core::wigner::wdf1d::Wdf;
use nlos_core::{Complex64, Grid1, Grid2};
use serde::Serialize;

use crate::cli::PaperFigure;
use crate::cmd_analysis::{
    BandReport, CodingEntry, FOCUS_NOTE, FocusReport, Fraunhofer, PAPER_HALF_SIDE_M,
    PAPER_SPACING_M, PAPER_WAVELENGTH_M, SAMPLING_DEFINITION, SPECTRUM_PNG_NU_FACTOR,
    SamplingEntry, WallSpec, band_report, coding_pngs, coding_runs, focus_report, fraunhofer,
    letters, normalised, sampling_entries, sampling_plot, spectrum_png, write_exr,
};
use crate::figures::{self, MapStyle};
use crate::report::{finite, write_json};
use crate::term;

/// The depths of Figs. 3-5 (m): the paper's range 0.5–2 m.
const DEPTHS_M: [f64; 4] = [0.5, 1.0, 1.5, 2.0];

/// The wall of every figure.
fn paper_wall() -> Result<WallSpec> {
    WallSpec::new(PAPER_HALF_SIDE_M, PAPER_SPACING_M, PAPER_WAVELENGTH_M)
}

/// Regenerates `figure` into `dir`.
pub fn run(figure: PaperFigure, dir: &Path, quiet: bool) -> Result<()> {
    let start = Instant::now();
    let summary = match figure {
        PaperFigure::Fig3 => fig3(dir)?,
        PaperFigure::Fig4 => fig4(dir)?,
        PaperFigure::Fig5 => fig5(dir)?,
        PaperFigure::Fig6 => fig6(dir)?,
        PaperFigure::Sampling => sampling(dir)?,
        PaperFigure::Fig2 => anyhow::bail!("fig2 is drawn by cmd_paper"),
    };
    if !quiet {
        term::out(&format!(
            "{summary}; -> {}; {:.2} s",
            dir.display(),
            start.elapsed().as_secs_f64()
        ));
    }
    Ok(())
}

/// The first keys of every figure's JSON (flattened into it).
#[derive(Debug, Serialize)]
struct FigureHead {
    figure: &'static str,
    version: &'static str,
    description: &'static str,
    setup: Setup,
}

impl FigureHead {
    fn new(figure: &'static str, description: &'static str, w: &WallSpec) -> Self {
        Self {
            figure,
            version: env!("CARGO_PKG_VERSION"),
            description,
            setup: setup(w),
        }
    }
}

/// The setup in every figure's JSON.
#[derive(Debug, Serialize)]
struct Setup {
    wall_half_side_m: f64,
    wall_spacing_m: f64,
    wall_samples_per_side: usize,
    wavelength_m: f64,
}

fn setup(w: &WallSpec) -> Setup {
    Setup {
        wall_half_side_m: w.half_side_m,
        wall_spacing_m: w.spacing_m,
        wall_samples_per_side: w.samples(),
        wavelength_m: w.wavelength_m,
    }
}

/// The PSF setup of Figs. 3 and 5: the whole square wall at the paper's wavelength, no window.
fn psf_setup(w: &WallSpec) -> PsfSetup {
    PsfSetup {
        wall: square(w),
        wavelength_m: w.wavelength_m,
        window: None,
    }
}

fn square(w: &WallSpec) -> Wall {
    Wall::new(
        w.grid,
        Aperture::Square {
            half_side_m: w.half_side_m,
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Fig. 3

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

fn fig3(dir: &Path) -> Result<String> {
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

/// Crops a WDF to `|ν| ≤ nu_max` for display.
fn crop_nu(w: &Wdf, nu_max: f64) -> Wdf {
    let nnu = w.values.dim().1;
    let cols: Vec<usize> = (0..nnu).filter(|&q| w.nu(q).abs() <= nu_max).collect();
    let (Some(&q0), Some(&q1)) = (cols.first(), cols.last()) else {
        return w.clone();
    };
    Wdf {
        values: w.values.slice(s![.., q0..=q1]).to_owned(),
        x0_m: w.x0_m,
        dx_m: w.dx_m,
        nu0_cycles_per_m: w.nu(q0),
        dnu_cycles_per_m: w.dnu_cycles_per_m,
    }
}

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

fn fig4(dir: &Path) -> Result<String> {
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

fn fig5(dir: &Path) -> Result<String> {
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

fn fig6(dir: &Path) -> Result<String> {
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

fn sampling(dir: &Path) -> Result<String> {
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
