//! The figures the commands write, on top of [`nlos_cli::plot`]: WDF maps (x across, ν up),
//! images on a wall or target-plane grid (x across, +y up) and line plots, with the units in the
//! labels.

use std::path::Path;

use anyhow::{Context, Result};
use ndarray::{Array2, ArrayView2};
use nlos_cli::plot::{
    Axis, ColorRange, Colormap, Figure, Heatmap, LinePlot, Origin, Scale, Series, render_png,
};
use nlos_core::Grid2;
use nlos_core::wigner::wdf1d::Wdf;

/// How a map's values become colours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MapStyle {
    /// Signed data on the diverging map, symmetric about 0, full range.
    Signed,
    /// Signed data on the diverging map, limits at this quantile (in (0, 1]) of `|v|`: for maps
    /// whose extremes are a few isolated samples (a kernel's WDF).
    SignedClipped(f64),
    /// Non-negative data on viridis, linear.
    Intensity,
    /// Non-negative data on viridis, log scale spanning this many decades below the maximum.
    IntensityLog(f64),
}

/// The `q`-quantile (in [0, 1]) of `|v|` over the finite values of `data` (0 without any).
pub fn abs_quantile(data: ArrayView2<f64>, q: f64) -> f64 {
    let mut a: Vec<f64> = data
        .iter()
        .filter(|v| v.is_finite())
        .map(|v| v.abs())
        .collect();
    a.sort_by(f64::total_cmp);
    a.get(((a.len() as f64 - 1.0) * q.clamp(0.0, 1.0)).round() as usize)
        .copied()
        .unwrap_or(0.0)
}

/// `h` with the colour map, scale and range of `style` (`data`: its values, for the clipped
/// limits).
fn styled<'a>(h: Heatmap<'a>, style: MapStyle, data: ArrayView2<f64>) -> Heatmap<'a> {
    match style {
        MapStyle::Signed => h.colormap(Colormap::CoolWarm),
        MapStyle::SignedClipped(q) => {
            let lim = abs_quantile(data, q);
            let h = h.colormap(Colormap::CoolWarm);
            if lim > 0.0 {
                h.range(ColorRange::Fixed {
                    min: -lim,
                    max: lim,
                })
            } else {
                h
            }
        }
        MapStyle::Intensity => h.colormap(Colormap::Viridis),
        MapStyle::IntensityLog(decades) => {
            h.colormap(Colormap::Viridis).scale(Scale::Log { decades })
        }
    }
}

fn write(path: &Path, figure: &Figure<'_>) -> Result<()> {
    render_png(figure, path).with_context(|| format!("cannot write the figure {}", path.display()))
}

/// A WDF as a map: x (m) across, ν (cycles/m) up.
pub fn wdf_map(path: &Path, w: &Wdf, title: &str, style: MapStyle) -> Result<()> {
    wdf_map_labelled(path, w, title, "W (|f|^2 m)", style)
}

/// A heatmap of `data` (row 0 at the bottom) on the given axes, written as a PNG.
fn heatmap(
    path: &Path,
    data: ArrayView2<f64>,
    axes: [Axis; 2],
    title: &str,
    colorbar: &str,
    style: MapStyle,
) -> Result<()> {
    write(
        path,
        &Figure::Heatmap(styled_map(data, axes, title, colorbar, style)),
    )
}

/// A heatmap of `data` (row 0 at the bottom) on the given axes, its colours set by `style`.
pub fn styled_map<'a>(
    data: ArrayView2<'a, f64>,
    [x_axis, y_axis]: [Axis; 2],
    title: &str,
    colorbar: &str,
    style: MapStyle,
) -> Heatmap<'a> {
    let h = Heatmap::new(data)
        .title(title)
        .x_axis(x_axis)
        .y_axis(y_axis)
        .origin(Origin::Lower)
        .colorbar_label(colorbar);
    styled(h, style, data)
}

/// An image on a plane grid (shape `(ny, nx)`, row `i` at `y_i`): x (m) across, +y up.
pub fn plane_map(
    path: &Path,
    data: ArrayView2<f64>,
    grid: &Grid2,
    title: &str,
    colorbar: &str,
    style: MapStyle,
) -> Result<()> {
    heatmap(path, data, plane_axes(data, grid), title, colorbar, style)
}

/// The axes of an image on a plane grid (shape `(ny, nx)`, row `i` at `y_i`): x (m), y (m).
pub fn plane_axes(data: ArrayView2<f64>, grid: &Grid2) -> [Axis; 2] {
    let (ny, nx) = data.dim();
    [
        Axis::from_centers("x (m)", grid.x.coord(0), grid.x.coord(nx - 1), nx),
        Axis::from_centers("y (m)", grid.y.coord(0), grid.y.coord(ny - 1), ny),
    ]
}

/// Curves `(name, x, y)` on shared axes.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(&str, &[f64], &[f64])],
) -> Result<()> {
    let mut p = LinePlot::new(title).x_label(x_label).y_label(y_label);
    for (name, x, y) in series {
        p = p.series(Series::new(*name, x.to_vec(), y.to_vec()));
    }
    write(path, &Figure::Line(p))
}

/// A 2D spectrum (shape `(n_νy, n_νx)`, ν ascending on both axes): ν_x (cycles/m) across, ν_y
/// up. `nu_x` and `nu_y` are `(first ν, spacing)` in cycles/m.
pub fn spectrum_map(
    path: &Path,
    data: ArrayView2<f64>,
    nu_x: (f64, f64),
    nu_y: (f64, f64),
    title: &str,
    colorbar: &str,
    style: MapStyle,
) -> Result<()> {
    heatmap(
        path,
        data,
        spectrum_axes(data, nu_x, nu_y),
        title,
        colorbar,
        style,
    )
}

/// The axes of a 2D spectrum (see [`spectrum_map`]): ν_x, ν_y (cycles/m).
pub fn spectrum_axes(data: ArrayView2<f64>, nu_x: (f64, f64), nu_y: (f64, f64)) -> [Axis; 2] {
    let (ny, nx) = data.dim();
    let last = |(a, d): (f64, f64), n: usize| a + (n.max(1) - 1) as f64 * d;
    [
        Axis::from_centers("nu_x (cycles/m)", nu_x.0, last(nu_x, nx), nx),
        Axis::from_centers("nu_y (cycles/m)", nu_y.0, last(nu_y, ny), ny),
    ]
}

/// [`wdf_map`] with its own colour-bar label (for normalised or derived WDF-domain maps).
pub fn wdf_map_labelled(
    path: &Path,
    w: &Wdf,
    title: &str,
    colorbar: &str,
    style: MapStyle,
) -> Result<()> {
    let (t, axes) = wdf_image(w);
    heatmap(path, t.view(), axes, title, colorbar, style)
}

/// A WDF as an image drawn with row 0 at the bottom: data row `q` is `ν_q` (the transposed
/// values), with its axes x (m) and ν (cycles/m).
pub fn wdf_image(w: &Wdf) -> (Array2<f64>, [Axis; 2]) {
    let (nx, nnu) = w.values.dim();
    let t: Array2<f64> = w.values.t().as_standard_layout().to_owned();
    let axes = [
        Axis::from_centers("x (m)", w.x(0), w.x(nx - 1), nx),
        Axis::from_centers("nu (cycles/m)", w.nu(0), w.nu(nnu - 1), nnu),
    ];
    (t, axes)
}
