//! The composite figures of `nlos paper`: one `figN.png` and `figN.svg` per figure, laid out like
//! the paper's (issue 14) with [`nlos_cli::plot::panels`], from the same result structs, crops
//! and scales as the figure's loose PNGs.
//!
//! - Fig. 2: rows RSD and Fresnel, each the kernel's WDF, the output WDF and its contours (the
//!   input's in grey). The Fresnel kernel's WDF is the line `δ(x − λzν)`, drawn sampled on the
//!   RSD kernel's grid.
//! - Fig. 3: a. the PSFs of the target grid (log), the wall's outline and the numbered 3b
//!   positions; b. the spectra of those positions, numbered alike, on one log scale; c. the
//!   on-axis profiles (sampled finer than the wall), the checkerboard and its reconstructions.
//! - Fig. 4: one row per depth; non-confocal then confocal, each RSD, Fresnel and |ΔW|. All WDF
//!   panels share one colour scale (each WDF is normalised to max |W| = 1, so ±1), and all |ΔW|
//!   panels a second one (0 to the largest |ΔW|), so that depths and illuminations compare.
//! - Fig. 5: one row per depth: |E| and the RSD reference PSF as an intensity `|E_RSD|²`, each
//!   on one scale across depths.
//! - Fig. 6: one row per aperture type: T (binary masks on a fixed 0–1 grey), Re p_o and |p_r|
//!   (each normalised), one scale per column.
//! - Sampling: the recommended spacing and ν_max against depth, side by side.

use std::path::Path;

use anyhow::{Context, Result};
use ndarray::{Array2, ArrayView2};
use nlos_cli::plot::panels::{
    Aspect, ColorbarPlace, Composite, Corner, HeatmapPanel, LinePanel, Overlay, PanelRow, Rgb,
    SharedColorbar, contour_paths,
};
use nlos_cli::plot::{Axis, ColorRange, Colormap, Heatmap, LinePlot, Scale, Series};
use nlos_core::Grid2;
use nlos_core::analysis::paper::{
    Fig2, Fig3, Fig4, Fig5, Fig6, Fig6Capture, PaperSetup, SamplingFigure,
};
use nlos_core::wigner::wdf1d::Wdf;

use super::crop_nu;
use super::fig2::{DISPLAY_X_MAX_M, KERNEL_CLIP_QUANTILE, crop};
use crate::commands::wall::{
    SPECTRUM_PNG_DECADES, SPECTRUM_PNG_NU_FACTOR, normalised, spectrum_view,
};
use crate::figures::{self, MapStyle, styled_map as map};

const WHITE: Rgb = [255, 255, 255];
const GREY: Rgb = [120, 120, 120];
/// Positive and negative contour lines: the ends of the cool-warm map.
const WARM: Rgb = [180, 4, 38];
const COOL: Rgb = [59, 76, 192];
/// Fig. 2: contour levels as fractions of max |W|.
const CONTOUR_FRACTIONS: [f64; 5] = [0.1, 0.3, 0.5, 0.7, 0.9];
/// Fig. 2: the contour panels show `|x| ≤` this (m).
const CONTOUR_X_MAX_M: f64 = 0.5;
/// The ±1 range of WDFs normalised to max |W| = 1, and of normalised images.
const UNIT_SIGNED: ColorRange = ColorRange::Fixed {
    min: -1.0,
    max: 1.0,
};
const UNIT: ColorRange = ColorRange::Fixed { min: 0.0, max: 1.0 };
/// Fig. 4: the |ΔW| scale spans this many decades below the largest |ΔW| of all panels.
const DIFF_DECADES: f64 = 3.0;

/// Writes `fig` as `{stem}.png` and `{stem}.svg` into `dir`; returns the two names.
fn write(dir: &Path, stem: &str, fig: &Composite<'_>) -> Result<Vec<String>> {
    let names = vec![format!("{stem}.png"), format!("{stem}.svg")];
    fig.write_png(dir.join(&names[0]))
        .with_context(|| format!("cannot write the composite figure {}", names[0]))?;
    fig.write_svg(dir.join(&names[1]))
        .with_context(|| format!("cannot write the composite figure {}", names[1]))?;
    Ok(names)
}

/// A WDF as an image (x across, ν up) with its axes labelled in symbols.
fn wdf_image(w: &Wdf) -> (Array2<f64>, [Axis; 2]) {
    let (t, [mut x, mut nu]) = figures::wdf_image(w);
    x.label = "x (m)".into();
    nu.label = "ν (cycles/m)".into();
    (t, [x, nu])
}

/// `axes` with the labels blanked where `keep` is false (inner panels of a grid).
fn labels(axes: &[Axis; 2], keep_x: bool, keep_y: bool) -> [Axis; 2] {
    let [mut x, mut y] = axes.clone();
    if !keep_x {
        x.label.clear();
    }
    if !keep_y {
        y.label.clear();
    }
    [x, y]
}

/// A boxed `corr …` label in a panel's top-left corner.
fn corr_text(axes: &[Axis; 2], correlation: f64) -> Overlay {
    Overlay::Text {
        x: axes[0].start + 0.04 * (axes[0].stop - axes[0].start),
        y: axes[1].stop - 0.04 * (axes[1].stop - axes[1].start),
        text: format!("corr {correlation:.3}"),
        color: [20, 20, 20],
        boxed: true,
    }
}

/// `v` relative to max |v| (unchanged where that is 0).
fn over_max_abs(a: &Array2<f64>) -> Array2<f64> {
    let m = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m > 0.0 { a / m } else { a.clone() }
}

// ---------------------------------------------------------------------------------------------

/// Fig. 2's contour panel of an output WDF `data`: its levels ±[`CONTOUR_FRACTIONS`] of
/// max |W| (warm positive, cool negative) and the input's at 0.1 and 0.5 of its max (grey).
fn contour_panel<'a>(
    data: &'a Array2<f64>,
    axes: &[Axis; 2],
    what: &str,
    input: &Heatmap<'_>,
    aspect: Aspect,
) -> HeatmapPanel<'a> {
    let w = map(
        data.view(),
        axes.clone(),
        &format!("{what} output: contours (input grey)"),
        "",
        MapStyle::Signed,
    );
    let max_abs = |a: ArrayView2<f64>| a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let max = max_abs(data.view());
    let mut panel = HeatmapPanel::new(w).aspect(aspect).without_raster();
    for frac in [0.1, 0.5] {
        for line in contour_paths(input, frac * max_abs(input.data)) {
            panel = panel.overlay(Overlay::Polyline {
                points: line,
                color: GREY,
            });
        }
    }
    panel
        .overlay(Overlay::Contours {
            levels: CONTOUR_FRACTIONS.iter().map(|c| c * max).collect(),
            color: WARM,
        })
        .overlay(Overlay::Contours {
            levels: CONTOUR_FRACTIONS.iter().map(|c| -c * max).collect(),
            color: COOL,
        })
}

/// Fig. 2: `fig2.png`, `fig2.svg`.
pub(super) fn fig2(dir: &Path, f: &Fig2) -> Result<Vec<String>> {
    let p = f.spec;
    let (lam, z) = (p.wavelength_m, p.z_m);
    let show = |w: &Wdf| wdf_image(&crop(w, DISPLAY_X_MAX_M, 1.0 / lam));
    let (kernel, kernel_axes) = show(&f.rsd_kernel_wdf);
    let (rsd, axes) = show(&f.rsd_output_wdf);
    let (fresnel, fresnel_axes) = show(&f.fresnel_output_wdf);
    // The Fresnel kernel's WDF, δ(x − λzν), sampled on the RSD kernel's grid: 1 in the cells
    // the line crosses.
    let [kx, knu] = &kernel_axes;
    let (nnu, nx) = kernel.dim();
    let (dx, dnu) = (
        (kx.stop - kx.start) / nx as f64,
        (knu.stop - knu.start) / nnu as f64,
    );
    let line = Array2::from_shape_fn((nnu, nx), |(q, i)| {
        let nu = knu.start + (q as f64 + 0.5) * dnu;
        let x = kx.start + (i as f64 + 0.5) * dx;
        f64::from(u8::from((x - lam * z * nu).abs() <= 0.5 * dx.abs()))
    });
    let kernel_lim = figures::abs_quantile(kernel.view(), KERNEL_CLIP_QUANTILE);
    let wdf_bar = "W (|f|² m)";
    let aspect = Aspect::Fixed(1.25);
    // The contour panels zoom on |x| <= CONTOUR_X_MAX_M, where the output lies.
    let zoom = |w: &Wdf| wdf_image(&crop(w, CONTOUR_X_MAX_M, 1.0 / lam));
    let (input_zoom, input_axes) = zoom(&f.input_wdf);
    let (rsd_zoom, rsd_zoom_axes) = zoom(&f.rsd_output_wdf);
    let (fresnel_zoom, fresnel_zoom_axes) = zoom(&f.fresnel_output_wdf);
    let input_map = map(input_zoom.view(), input_axes, "", wdf_bar, MapStyle::Signed);
    let contours = |data, axes, what| contour_panel(data, axes, what, &input_map, aspect);
    let fig = Composite::new(format!(
        "Fig. 2: WDF propagation of a Gaussian (s = {} m) over z = {z} m, λ = {lam} m: RSD (Eq. 8) and Fresnel shear (Eq. 9)",
        p.gaussian_sigma_m
    ))
    .aligned()
    .row(
        PanelRow::new("RSD")
            .panel(
                HeatmapPanel::new(
                    map(
                        kernel.view(),
                        kernel_axes.clone(),
                        "RSD kernel W_h",
                        "W_h (99 % clipped)",
                        MapStyle::Signed,
                    )
                    .range(ColorRange::Fixed {
                        min: -kernel_lim,
                        max: kernel_lim,
                    }),
                )
                .aspect(aspect),
            )
            .panel(
                HeatmapPanel::new(map(
                    rsd.view(),
                    axes.clone(),
                    "RSD output W_fo (Eq. 8)",
                    wdf_bar,
                    MapStyle::Signed,
                ))
                .aspect(aspect),
            )
            .panel(contours(&rsd_zoom, &rsd_zoom_axes, "RSD")),
    )
    .row(
        PanelRow::new("Fresnel")
            .panel(
                HeatmapPanel::new(
                    map(
                        line.view(),
                        kernel_axes.clone(),
                        "Fresnel kernel W_h = δ(x − λzν)",
                        "W_h (sampled line)",
                        MapStyle::Signed,
                    )
                    .range(UNIT_SIGNED),
                )
                .aspect(aspect),
            )
            .panel(
                HeatmapPanel::new(map(
                    fresnel.view(),
                    fresnel_axes.clone(),
                    "Fresnel output W_fo (shear x − λzν)",
                    wdf_bar,
                    MapStyle::Signed,
                ))
                .aspect(aspect),
            )
            .panel(contours(&fresnel_zoom, &fresnel_zoom_axes, "Fresnel")),
    );
    write(dir, "fig2", &fig)
}

// ---------------------------------------------------------------------------------------------

/// Fig. 3: `fig3.png`, `fig3.svg`.
pub(super) fn fig3(dir: &Path, w: &PaperSetup, f: &Fig3) -> Result<Vec<String>> {
    let lam = w.wavelength_m;
    let n = w.half_side_m;
    // a. The PSFs, the wall's outline and the numbered positions of b.
    let mut a = HeatmapPanel::new(map(
        f.psf_sum.view(),
        figures::plane_axes(f.psf_sum.view(), &f.psf_sum_grid),
        &format!(
            "a. PSFs of {0}×{0} point targets, z = {1} m",
            f.spec.grid_positions_m.len(),
            f.spec.z_m
        ),
        "Σ PSF (each max 1)",
        MapStyle::IntensityLog(3.0),
    ))
    .overlay(Overlay::Outline {
        x: (-n, n),
        y: (-n, n),
        color: WHITE,
        label: Some(format!("wall {0} m × {0} m", 2.0 * n)),
    });
    for (k, b) in f.boxes.iter().enumerate() {
        a = a.overlay(Overlay::NumberedBox {
            x: b.target.x_m,
            y: b.target.y_m,
            half_side: 0.06,
            number: k + 1,
            color: WHITE,
        });
    }
    // Beside a: where resolution is lost, the FWHM over target positions (first depth) and its
    // ratio to the diffraction limit along y_t = 0, per depth.
    let pos = f.spec.map_positions_m()?;
    let n_map = pos.len();
    let fwhm_cm = f.map_fwhm_x_first_depth_m.mapv(|v| v * 100.0);
    let target_axes = [
        Axis::from_centers("x_t (m)", pos[0], pos[n_map - 1], n_map),
        Axis::from_centers("y_t (m)", pos[0], pos[n_map - 1], n_map),
    ];
    let fwhm = HeatmapPanel::new(map(
        fwhm_cm.view(),
        target_axes,
        &format!(
            "FWHM_x over target positions, z = {} m",
            f.spec.depths_m.first().copied().unwrap_or(f.spec.z_m)
        ),
        "FWHM_x (cm)",
        MapStyle::Intensity,
    ));
    let mut ratio = LinePlot::new("FWHM_x / (0.886 λ / (2 NA_x)) along y_t = 0")
        .x_label("target x_t (m)")
        .y_label("FWHM_x / diffraction limit");
    for (z, r) in f.spec.depths_m.iter().zip(&f.map_ratio_na_x_middle_row) {
        ratio = ratio.series(Series::new(format!("z = {z} m"), pos.clone(), r.clone()));
    }
    // b. The spectra, numbered alike, on one log scale.
    let spectra: Vec<_> = f
        .boxes
        .iter()
        .map(|b| spectrum_view(&b.bandwidth, lam))
        .collect();
    let mut row_b = PanelRow::new("b").size(210);
    for (k, (b, s)) in f.boxes.iter().zip(&spectra).enumerate() {
        let [mut x, mut y] = figures::spectrum_axes(s.power.view(), s.nu_x, s.nu_y);
        x.label = "ν_x (cycles/m)".into();
        y.label = if k == 0 {
            "ν_y (cycles/m)".into()
        } else {
            String::new()
        };
        let (x0, y1) = (x.start.min(x.stop), y.start.max(y.stop));
        let side = (x.stop - x.start).abs();
        let t = b.target;
        row_b = row_b.panel(
            HeatmapPanel::new(map(
                s.power.view(),
                [x, y],
                &format!("{}: ({}, {}) m", k + 1, t.x_m, t.y_m),
                "",
                MapStyle::IntensityLog(SPECTRUM_PNG_DECADES),
            ))
            .colorbar(ColorbarPlace::Shared(0))
            .overlay(Overlay::NumberedBox {
                x: x0 + 0.1 * side,
                y: y1 - 0.16 * side,
                half_side: 0.04 * side,
                number: k + 1,
                color: WHITE,
            }),
        );
    }
    // c. The fine on-axis profiles, the checkerboard and its reconstructions.
    let mut profiles = LinePlot::new(format!("c. On-axis PSF profiles along x (λ = {lam} m)"))
        .x_label("x (m)")
        .y_label("PSF (max 1)");
    for o in &f.on_axis {
        profiles = profiles.series(Series::new(
            format!("z = {} m", o.z_m),
            o.profile_x_m.clone(),
            o.profile.clone(),
        ));
    }
    let grid_axes = figures::plane_axes(f.checkerboard.view(), &w.grid);
    let mut row_c = PanelRow::new("c")
        .size(260)
        .panel(LinePanel::new(profiles).aspect(1.3))
        .panel(
            HeatmapPanel::new(
                map(
                    f.checkerboard.view(),
                    grid_axes.clone(),
                    &format!("Checkerboard ({} m squares)", f.spec.checker_square_m),
                    "",
                    MapStyle::Intensity,
                )
                .colormap(Colormap::Gray)
                .range(UNIT),
            )
            .colorbar(ColorbarPlace::Hidden),
        );
    for c in &f.checkers {
        row_c = row_c.panel(
            HeatmapPanel::new(
                map(
                    c.image.view(),
                    labels(&grid_axes, true, false),
                    &format!("|p_r| at z = {} m (corr {:.3})", c.z_m, c.correlation),
                    "",
                    MapStyle::Intensity,
                )
                .range(UNIT),
            )
            .colorbar(ColorbarPlace::Shared(1)),
        );
    }
    let fig = Composite::new(format!(
        "Fig. 3: PSF of the {0} m × {0} m wall (Eq. 16, λ = {lam} m)",
        2.0 * n
    ))
    .colorbar(SharedColorbar::new(
        "|F|² (normalised)",
        Colormap::Viridis,
        Scale::Log {
            decades: SPECTRUM_PNG_DECADES,
        },
        ColorRange::Auto,
    ))
    .colorbar(SharedColorbar::new(
        "|p_r| (normalised)",
        Colormap::Viridis,
        Scale::Linear,
        UNIT,
    ))
    .row(
        PanelRow::new("a").size(380).panel(a).panel(fwhm).panel(
            LinePanel::new(ratio)
                .aspect(1.2)
                .legend(Corner::BottomRight),
        ),
    )
    .row(row_b)
    .row(row_c);
    write(dir, "fig3", &fig)
}

// ---------------------------------------------------------------------------------------------

/// Fig. 4: `fig4.png`, `fig4.svg`.
pub(super) fn fig4(dir: &Path, w: &PaperSetup, f: &Fig4) -> Result<Vec<String>> {
    let nu_show = SPECTRUM_PNG_NU_FACTOR / w.wavelength_m;
    // Per depth: non-confocal, then confocal (the core lists confocal first).
    let mut depths: Vec<f64> = Vec::new();
    let mut images: Vec<[(Array2<f64>, [Axis; 2]); 3]> = Vec::new();
    let mut means: Vec<f64> = Vec::new();
    let mut order = Vec::new();
    for pair in f.maps.chunks(2) {
        for m in pair.iter().rev() {
            order.push(m);
        }
    }
    for m in &order {
        if depths.last() != Some(&m.depth_m) {
            depths.push(m.depth_m);
        }
        let diff = Wdf {
            values: m.abs_diff.clone(),
            ..m.wdf_rsd.clone()
        };
        images.push([
            wdf_image(&crop_nu(&m.wdf_rsd, nu_show)),
            wdf_image(&crop_nu(&m.wdf_fresnel, nu_show)),
            wdf_image(&crop_nu(&diff, nu_show)),
        ]);
        means.push(m.mean_abs_diff);
    }
    let mut fig = Composite::new(format!(
        "Fig. 4: WDFs of the captured field p_o (line y = {} m), RSD vs Fresnel, per depth and illumination",
        f.spec.line_y_m
    ))
    .aligned()
    .panel_size(190)
    .colorbar(
        SharedColorbar::new("W / max|W|", Colormap::CoolWarm, Scale::Linear, UNIT_SIGNED),
    )
    .colorbar(
        SharedColorbar::new(
            "|W_RSD − W_Fre| (log)",
            Colormap::Viridis,
            Scale::Log {
                decades: DIFF_DECADES,
            },
            ColorRange::Auto,
        ),
    );
    let per_row = 2;
    for (r, z) in depths.iter().enumerate() {
        let mut row = PanelRow::new(format!("z = {} m", *z));
        let last = r + 1 == depths.len();
        for c in 0..per_row {
            let k = r * per_row + c;
            let Some((im, mp)) = images.get(k).zip(order.get(k)) else {
                continue;
            };
            let ill = mp.illumination;
            let titles = [
                format!("RSD, {ill}"),
                format!("Fresnel, {ill}"),
                format!("|ΔW|, {ill}"),
            ];
            for (j, (data, axes)) in im.iter().enumerate() {
                let title = if r == 0 { titles[j].as_str() } else { "" };
                let first = c == 0 && j == 0;
                let h = map(
                    data.view(),
                    labels(axes, last, first),
                    title,
                    "",
                    MapStyle::Signed,
                );
                let panel = HeatmapPanel::new(h).aspect(Aspect::Fixed(1.0));
                row = row.panel(if j < 2 {
                    panel.colorbar(ColorbarPlace::Shared(0))
                } else {
                    panel
                        .colorbar(ColorbarPlace::Shared(1))
                        .overlay(Overlay::Text {
                            x: axes[0].start + 0.04 * (axes[0].stop - axes[0].start),
                            y: axes[1].stop - 0.04 * (axes[1].stop - axes[1].start),
                            text: format!("mean {:.4}", means[k]),
                            color: [20, 20, 20],
                            boxed: true,
                        })
                });
            }
        }
        fig = fig.row(row);
    }
    write(dir, "fig4", &fig)
}

// ---------------------------------------------------------------------------------------------

/// Fig. 5: `fig5.png`, `fig5.svg`.
pub(super) fn fig5(dir: &Path, w: &PaperSetup, f: &Fig5) -> Result<Vec<String>> {
    // The reference as an intensity: the targets' fields barely overlap, so the square of the
    // summed |E_RSD| / peak is the sum of their PSFs / peak.
    let psf: Vec<Array2<f64>> = f.maps.iter().map(|m| m.rsd_sum.mapv(|v| v * v)).collect();
    let k = f.spec.map_positions_m.len();
    let max_error = f
        .maps
        .iter()
        .flat_map(|m| m.error_sum.iter())
        .fold(0.0f64, |a, &v| a.max(v));
    let max_error = if max_error > 0.0 { max_error } else { 1.0 };
    let mut fig = Composite::new(format!(
        "Fig. 5: Fresnel focusing error |E| (Eq. 20) of {k}×{k} targets against the RSD PSF (confocal, λ = {} m)",
        w.wavelength_m
    ))
    .aligned()
    .panel_size(320)
    .colorbar(
        SharedColorbar::new(
            "|E| / RSD peak |E_RSD|",
            Colormap::Viridis,
            Scale::Linear,
            ColorRange::Fixed {
                min: 0.0,
                max: max_error,
            },
        ),
    )
    .colorbar(SharedColorbar::new("PSF |E_RSD|² / peak", Colormap::Viridis, Scale::Linear, UNIT));
    for (r, (mp, psf)) in f.maps.iter().zip(&psf).enumerate() {
        let axes = figures::plane_axes(mp.error_sum.view(), &w.grid);
        let last = r + 1 == f.maps.len();
        fig = fig.row(
            PanelRow::new(format!("z = {} m", mp.z_m))
                .panel(
                    HeatmapPanel::new(map(
                        mp.error_sum.view(),
                        labels(&axes, last, true),
                        &format!(
                            "|E|, z = {} m (max {:.3} of RSD)",
                            mp.z_m, mp.max_error_over_max_rsd
                        ),
                        "",
                        MapStyle::Intensity,
                    ))
                    .colorbar(ColorbarPlace::Shared(0)),
                )
                .panel(
                    HeatmapPanel::new(map(
                        psf.view(),
                        labels(&axes, last, false),
                        &format!("RSD reference PSF, z = {} m", mp.z_m),
                        "",
                        MapStyle::Intensity,
                    ))
                    .colorbar(ColorbarPlace::Shared(1)),
                ),
        );
    }
    write(dir, "fig5", &fig)
}

// ---------------------------------------------------------------------------------------------

/// The paper's name of an aperture of [`nlos_core::analysis::paper::Fig6Spec::apertures`]
/// (`k`-th random one: Type 3a, 3b, …).
fn aperture_type(name: &str, k_random: usize) -> String {
    match name {
        "square" => "Type 1 (square)".into(),
        "half-blocked" => "Type 1, half blocked".into(),
        "circle" => "Type 2 (circle)".into(),
        other if other.starts_with("random") => {
            format!("Type 3{} (random)", (b'a' + (k_random % 26) as u8) as char)
        }
        other => other.into(),
    }
}

/// Fig. 6: `fig6.png`, `fig6.svg`.
///
/// With a real capture, two more columns per aperture: its T on the capture's wall and the
/// capture's |U| at the letter's depth through it (each normalised), on the same scales.
pub(super) fn fig6(
    dir: &Path,
    w: &PaperSetup,
    f: &Fig6,
    capture: Option<(&Fig6Capture, &Grid2)>,
) -> Result<Vec<String>> {
    let images: Vec<[Array2<f64>; 3]> = f
        .runs
        .iter()
        .map(|r| {
            [
                r.transmission.clone(),
                over_max_abs(&r.captured.mapv(|c| c.re)),
                normalised(&r.reconstruction.mapv(|c| c.norm())),
            ]
        })
        .collect();
    let mut fig = Composite::new(format!(
        "Fig. 6: aperture coding, the letters “{}” at z = {} m ({}, λ = {} m)",
        f.target.text,
        f.spec.z_m,
        f.illumination.name(),
        w.wavelength_m
    ))
    .aligned()
    .panel_size(200)
    .colorbar(SharedColorbar::new(
        "T",
        Colormap::Gray,
        Scale::Linear,
        UNIT,
    ))
    .colorbar(SharedColorbar::new(
        "Re p_o (normalised)",
        Colormap::CoolWarm,
        Scale::Linear,
        UNIT_SIGNED,
    ))
    .colorbar(SharedColorbar::new(
        "|p_r| (normalised)",
        Colormap::Viridis,
        Scale::Linear,
        UNIT,
    ));
    let mut k_random = 0;
    let titles = [
        "T (aperture)",
        "Re p_o on the wall",
        "|p_r| (reconstruction)",
    ];
    let styles = [MapStyle::Intensity, MapStyle::Signed, MapStyle::Intensity];
    let real: Option<Vec<[Array2<f64>; 2]>> = capture.map(|(c, _)| {
        c.runs
            .iter()
            .map(|r| [r.transmission.clone(), normalised(&r.slice)])
            .collect()
    });
    let real_titles = capture.map(|(c, _)| {
        [
            "T on the real capture's wall".to_string(),
            format!("real capture: |U| at z = {:.2} m", c.target_depth_m),
        ]
    });
    for (r, (run, ims)) in f.runs.iter().zip(&images).enumerate() {
        let label = aperture_type(&run.aperture, k_random);
        if run.aperture.starts_with("random") {
            k_random += 1;
        }
        let last = r + 1 == f.runs.len();
        let mut row = PanelRow::new(format!("{label}\nopen {:.0} %", run.open_fraction * 100.0));
        for (j, im) in ims.iter().enumerate() {
            let axes = figures::plane_axes(im.view(), &w.grid);
            let mut panel = HeatmapPanel::new(map(
                im.view(),
                labels(&axes, last, j == 0),
                if r == 0 { titles[j] } else { "" },
                "",
                styles[j],
            ))
            .colorbar(ColorbarPlace::Shared(j));
            if j == 2 {
                panel = panel.overlay(corr_text(&axes, run.correlation));
            }
            row = row.panel(panel);
        }
        if let (Some((c, grid)), Some(real), Some(rt)) = (capture, &real, &real_titles) {
            let cr = c.runs.iter().position(|x| x.aperture == run.aperture);
            if let Some(k) = cr {
                for (j, im) in real[k].iter().enumerate() {
                    let axes = figures::plane_axes(im.view(), grid);
                    let mut panel = HeatmapPanel::new(map(
                        im.view(),
                        labels(&axes, last, false),
                        if r == 0 { rt[j].as_str() } else { "" },
                        "",
                        MapStyle::Intensity,
                    ))
                    .colorbar(ColorbarPlace::Shared(if j == 0 { 0 } else { 2 }));
                    if j == 1 {
                        panel = panel.overlay(corr_text(&axes, c.runs[k].correlation));
                    }
                    row = row.panel(panel);
                }
            }
        }
        fig = fig.row(row);
    }
    write(dir, "fig6", &fig)
}

// ---------------------------------------------------------------------------------------------

/// The sampling figure: `sampling.png`, `sampling.svg`.
pub(super) fn sampling(dir: &Path, w: &PaperSetup, f: &SamplingFigure) -> Result<Vec<String>> {
    let lam = w.wavelength_m;
    let z: Vec<f64> = f.spec.depths_m.clone();
    let confocal = &f.curves[0];
    let spacing = LinePlot::new("Recommended wall spacing (confocal)")
        .x_label("target depth Z (m)")
        .y_label("wall spacing (m)")
        .series(Series::new(
            "1/(2 ν_max)",
            z.clone(),
            confocal
                .points
                .iter()
                .map(|p| p.recommended_spacing_m)
                .collect::<Vec<_>>(),
        ))
        .series(Series::new("λ/2 rule", z.clone(), vec![0.5 * lam; z.len()]));
    let mut nu = LinePlot::new(format!(
        "ν_max(Z), {:.0} % of the spectral energy",
        (1.0 - f.spec.energy_epsilon) * 100.0
    ))
    .x_label("target depth Z (m)")
    .y_label("ν_max (cycles/m)");
    for c in &f.curves {
        let name = if c.illumination == "non-confocal" {
            "non-confocal (centre)".to_string()
        } else {
            c.illumination.to_string()
        };
        nu = nu.series(Series::new(
            name,
            c.points.iter().map(|p| p.depth_m).collect::<Vec<_>>(),
            c.points
                .iter()
                .map(|p| p.nu_max_cycles_per_m)
                .collect::<Vec<_>>(),
        ));
    }
    nu = nu.series(Series::new("1/λ", z.clone(), vec![1.0 / lam; z.len()]));
    let fig = Composite::new(format!(
        "Spatial sampling (paper Eq. 21, ε = {}, λ = {lam} m): the letters “{}”",
        f.spec.energy_epsilon, f.target.text
    ))
    .panel_size(420)
    .row(
        PanelRow::new("")
            .panel(LinePanel::new(spacing).legend(Corner::TopLeft))
            .panel(LinePanel::new(nu).legend(Corner::BottomLeft)),
    );
    write(dir, "sampling", &fig)
}
