//! Composite, paper-like figures: a title over rows of panels, each row with an optional label
//! at its left, rendered to PNG and to SVG.
//!
//! A panel is a heatmap ([`HeatmapPanel`]: a [`Heatmap`] with overlays) or a line plot
//! ([`LinePanel`]: a [`LinePlot`] with its legend inside a corner). The data, axes, colour maps,
//! scales and ranges are those of the single-figure types, with their conventions: a heatmap's
//! array has shape `(ny, nx)`, column `j` (x, across, `x.start` at the left) and row `i` (y),
//! and [`Origin`] says where row 0 goes ([`Origin::Lower`]: at the bottom, `y.start` there; the
//! usual choice for physical images with y ascending). NaN and infinite cells are drawn in
//! [`Colormap::nan_rgb`], with a `NaN` swatch under the colour bar.
//!
//! Why a second renderer: the paper's figures need many panels on one page, shared colour
//! scales, contours and outlines over maps, and real symbols in labels (ν, λ, µ, |ΔW|, ², °),
//! which the 5x7 bitmap font of [`super::Heatmap`] cannot write. Text, lines and shapes are
//! drawn with the `plotters` crate (its bitmap backend into an RGB buffer that `image` encodes,
//! and its SVG backend) in the bundled DejaVu Sans, so no system font or fontconfig is used.
//! The PNG's text is rasterised here with `ab_glyph` (the rasteriser plotters uses): plotters
//! 0.3.7 places each glyph without its left side bearing, which runs letters together ("cl"
//! reads "d"). The SVG's text is `<text>` in `sans-serif`, drawn by the viewer. The layout
//! (panel rectangles, equal aspect, 1-2-5 ticks shared with the single figures) is computed
//! here, so that every panel's plot rectangle is known exactly ([`CompositeLayout`]).
//!
//! ## Sizes and aspect
//! A heatmap's plot area has the physical aspect of its axis ranges (`|Δx| / |Δy|`,
//! [`Aspect::Data`], for axes in the same unit) or a fixed one ([`Aspect::Fixed`], e.g. for a
//! WDF's x (m) against ν (cycles/m)); its longer side is the row's panel size. Panels with equal
//! ranges therefore get equal pixel sizes. Line plots have a fixed aspect.
//!
//! ## Colour bars
//! Each heatmap has its own bar ([`ColorbarPlace::Own`]), none, or refers to one of the
//! figure's [`SharedColorbar`]s: all panels on a shared bar use its colour map, scale and range
//! (a fixed range, or the union of the panels' automatic ranges), so equal values get equal
//! colours across panels. Shared bars stand at the right of the figure, each spanning the rows
//! whose panels use it. Binary masks read best on a fixed 0–1 grey range.
//!
//! ## Overlays
//! In the panel's data coordinates ([`Overlay`]): rectangle outlines (an aperture), numbered
//! boxes, text labels, polylines, and contour lines of the panel's data at given levels
//! (marching squares, [`contour_lines`]). Overlays are clipped to the plot area.
//!
//! ## SVG
//! Text, axes, bars and overlays are vector elements; each heatmap's raster is one embedded
//! PNG (`<image>` with a base64 data URI) at its plot rectangle, not one element per cell.

use std::collections::HashMap;
use std::path::Path;
use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, GlyphId, PxScale, ScaleFont, point};
use ndarray::ArrayView2;
use plotters::backend::{BitMapBackend, DrawingBackend, SVGBackend};
use plotters::coord::Shift;
use plotters::drawing::{DrawingArea, IntoDrawingArea};
use plotters::element::{Circle, PathElement, Rectangle, Text};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{
    Color, FontFamily, FontStyle, FontTransform, IntoFont, RGBColor, ShapeStyle, register_font,
};

use super::heatmap::{ColourLimits, axis_ticks, resample};
use super::layout::check_decades;
use super::lines::{AxisLimits, PALETTE};
use super::ticks::{TickMark, TickSet};
use super::{
    ColorRange, Colormap, Heatmap, LinePlot, Origin, Rect, RenderError, RgbImage, Scale,
    write_figure_file,
};

/// An 8-bit sRGB colour.
pub type Rgb = [u8; 3];

/// Default longer side of a panel's plot area (pixels).
pub const DEFAULT_PANEL_SIZE: usize = 260;
/// The most extreme plot-area aspect (width / height, or its inverse) drawn.
pub const MAX_ASPECT: f64 = 5.0;

/// The bundled font (DejaVu Sans, Bitstream Vera licence: `assets/fonts/LICENSE-DejaVu.txt`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FAMILY: FontFamily<'static> = FontFamily::SansSerif;

const INK: Rgb = [20, 20, 20];
const FRAME: Rgb = [40, 40, 40];
const GRID: Rgb = [225, 225, 225];
const WHITE: Rgb = [255, 255, 255];

const PAD: usize = 16;
const GAP: usize = 26;
const ROW_GAP: usize = 14;
const TITLE_FONT: f64 = 26.0;
const PANEL_TITLE_FONT: f64 = 17.0;
const MIN_PANEL_TITLE_FONT: f64 = 12.0;
const LABEL_FONT: f64 = 16.0;
const TICK_FONT: f64 = 14.0;
const ROW_LABEL_FONT: f64 = 19.0;
const LEGEND_FONT: f64 = 14.0;
const TICK_LEN: usize = 5;
const TICK_GAP: usize = 3;
const LABEL_GAP: usize = 6;
const CBAR_GAP: usize = 12;
const CBAR_W: usize = 14;
const LINE_WIDTH: u32 = 2;
const MARKER_MAX_POINTS: usize = 40;
/// The 5x7 font's tick spacing rules, scaled to DejaVu at [`TICK_FONT`] (about 2/3 as wide).
fn fit_across(px: usize) -> usize {
    px * 3 / 2
}

/// Registers the bundled font as `sans-serif`, once.
fn ensure_font() -> Result<(), RenderError> {
    static OK: OnceLock<bool> = OnceLock::new();
    if *OK.get_or_init(|| register_font(FAMILY.as_str(), FontStyle::Normal, FONT).is_ok())
        && face().is_some()
    {
        Ok(())
    } else {
        Err(RenderError::Font)
    }
}

/// The bundled font's face, parsed once.
fn face() -> Option<&'static FontRef<'static>> {
    static FACE: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FACE.get_or_init(|| FontRef::try_from_slice(FONT).ok())
        .as_ref()
}

/// The em of text at `size` (pixels): the SVG backend writes `font-size` `size / 1.24`.
fn em(size: f64) -> f32 {
    (size / 1.24) as f32
}

/// The glyphs of `s` at `size` with their pen positions along the baseline, and the advance
/// width of the whole text (kerning included).
fn layout_text(f: &FontRef<'static>, s: &str, size: f64) -> (Vec<(GlyphId, f32)>, f32) {
    let upm = f.units_per_em().unwrap_or(2048.0);
    let sf = f.as_scaled(PxScale::from(em(size) * f.height_unscaled() / upm));
    let mut pen = 0.0f32;
    let mut prev: Option<GlyphId> = None;
    let mut out = Vec::with_capacity(s.len());
    for c in s.chars() {
        let id = sf.glyph_id(c);
        if let Some(p) = prev {
            pen += sf.kern(p, id);
        }
        out.push((id, pen));
        pen += sf.h_advance(id);
        prev = Some(id);
    }
    (out, pen)
}

/// Width of `s` at `size` (pixels).
fn text_w(s: &str, size: f64) -> usize {
    face().map_or(0, |f| layout_text(f, s, size).1.ceil() as usize)
}

/// Line height reserved for text at `size` (pixels).
fn text_h(size: f64) -> usize {
    size.ceil() as usize
}

/// `s` cut to `max_w` pixels at `size`, ending in "…" when cut.
fn fit(s: &str, size: f64, max_w: usize) -> String {
    if text_w(s, size) <= max_w {
        return s.to_string();
    }
    let chars: Vec<char> = s.chars().collect();
    for n in (0..chars.len()).rev() {
        let t: String = chars[..n].iter().collect::<String>() + "…";
        if text_w(&t, size) <= max_w {
            return t;
        }
    }
    String::new()
}

/// The largest size in `[MIN_PANEL_TITLE_FONT, size]` at which `s` fits `max_w`, and `s` (cut
/// at the smallest size if it still does not fit).
fn fit_shrinking(s: &str, size: f64, max_w: usize) -> (String, f64) {
    let mut z = size;
    while z > MIN_PANEL_TITLE_FONT && text_w(s, z) > max_w {
        z -= 1.0;
    }
    (fit(s, z, max_w), z)
}

fn superscript(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            '9' => '⁹',
            '-' => '⁻',
            c => c,
        })
        .collect()
}

/// A tick label with a true minus sign, and decades (`1e-3`) as powers of ten (`10⁻³`).
fn tick_text(label: &str) -> String {
    if let Some(k) = label.strip_prefix("1e")
        && k.parse::<i64>().is_ok()
    {
        return format!("10{}", superscript(k));
    }
    match label.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => label.to_string(),
    }
}

/// An axis label with the ticks' shared power of ten, `label [×10⁻³]`.
fn axis_text(label: &str, exponent: i32) -> String {
    if exponent == 0 {
        label.to_string()
    } else {
        let p = format!("×10{}", superscript(&exponent.to_string()));
        if label.is_empty() {
            format!("[{p}]")
        } else {
            format!("{label} [{p}]")
        }
    }
}

fn max_tick_w(ticks: &[TickMark]) -> usize {
    ticks
        .iter()
        .map(|t| text_w(&tick_text(&t.label), TICK_FONT))
        .max()
        .unwrap_or(0)
}

// ---------------------------------------------------------------------------------------------
// The figure description.

/// How a heatmap's plot area is shaped.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Aspect {
    /// Width / height = `|x.stop − x.start| / |y.stop − y.start|`: the physical aspect, for axes
    /// in one unit (clamped to `[1/MAX_ASPECT, MAX_ASPECT]`).
    #[default]
    Data,
    /// This width / height (finite, > 0; clamped likewise), for axes in different units.
    Fixed(f64),
}

/// Where a heatmap's colour bar is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorbarPlace {
    /// Its own bar at its right, on its own colour limits.
    #[default]
    Own,
    /// The figure's shared bar with this index in [`Composite::colorbars`].
    Shared(usize),
    /// No bar (its own colour limits).
    Hidden,
}

/// Something drawn over a heatmap, in the panel's data coordinates (the axes' units).
#[derive(Debug, Clone, PartialEq)]
pub enum Overlay {
    /// A rectangle outline `x.0..x.1 × y.0..y.1`, with an optional label at its upper left
    /// corner, inside.
    Outline {
        /// x extent.
        x: (f64, f64),
        /// y extent.
        y: (f64, f64),
        /// Line colour.
        color: Rgb,
        /// Label text.
        label: Option<String>,
    },
    /// A square of half side `half_side` centred on `(x, y)` with `number` above it (below it at
    /// the plot's top).
    NumberedBox {
        /// Centre x.
        x: f64,
        /// Centre y.
        y: f64,
        /// Half side, in x units (the square is drawn square on screen, `half_side` wide in x).
        half_side: f64,
        /// The number written beside it.
        number: usize,
        /// Line and text colour.
        color: Rgb,
    },
    /// Text with its upper left corner at `(x, y)`, on a white box when `boxed`.
    Text {
        /// x of the upper left corner.
        x: f64,
        /// y of the upper left corner.
        y: f64,
        /// The text.
        text: String,
        /// Text colour.
        color: Rgb,
        /// Whether a white box is drawn under it.
        boxed: bool,
    },
    /// A polyline through `points`.
    Polyline {
        /// The vertices.
        points: Vec<(f64, f64)>,
        /// Line colour.
        color: Rgb,
    },
    /// Contour lines of the panel's data at each of `levels` (data units).
    Contours {
        /// The levels.
        levels: Vec<f64>,
        /// Line colour.
        color: Rgb,
    },
}

/// A heatmap panel: the map (data, title, axes, origin, colour map, scale, range, bar label),
/// its aspect, its colour bar and what is drawn over it.
#[derive(Debug, Clone)]
pub struct HeatmapPanel<'a> {
    /// The map; its title is the panel's title.
    pub map: Heatmap<'a>,
    /// The plot area's shape.
    pub aspect: Aspect,
    /// Where its colour bar is.
    pub colorbar: ColorbarPlace,
    /// Drawn over the map, in order.
    pub overlays: Vec<Overlay>,
    /// Whether the map's colours are drawn (`false`: a white plot area with the overlays only,
    /// e.g. a contour panel; no colour bar then).
    pub raster: bool,
}

impl<'a> HeatmapPanel<'a> {
    /// A panel of `map`, physical aspect, own colour bar, no overlays.
    pub fn new(map: Heatmap<'a>) -> Self {
        HeatmapPanel {
            map,
            aspect: Aspect::Data,
            colorbar: ColorbarPlace::Own,
            overlays: Vec::new(),
            raster: true,
        }
    }

    /// Sets the aspect.
    #[must_use]
    pub fn aspect(mut self, aspect: Aspect) -> Self {
        self.aspect = aspect;
        self
    }

    /// Sets the colour bar.
    #[must_use]
    pub fn colorbar(mut self, place: ColorbarPlace) -> Self {
        self.colorbar = place;
        self
    }

    /// Adds an overlay.
    #[must_use]
    pub fn overlay(mut self, overlay: Overlay) -> Self {
        self.overlays.push(overlay);
        self
    }

    /// Draws the overlays only, on white (no colour bar).
    #[must_use]
    pub fn without_raster(mut self) -> Self {
        self.raster = false;
        self.colorbar = ColorbarPlace::Hidden;
        self
    }
}

/// A corner of a plot area.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Corner {
    /// Upper right.
    #[default]
    TopRight,
    /// Upper left.
    TopLeft,
    /// Lower right.
    BottomRight,
    /// Lower left.
    BottomLeft,
}

/// A line-plot panel: the plot (title, labels, series, scale, ranges), its aspect and where
/// its legend is.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePanel {
    /// The plot; its title is the panel's title.
    pub plot: LinePlot,
    /// Plot-area width / height.
    pub aspect: f64,
    /// The legend's corner (inside the plot area).
    pub legend: Corner,
}

impl LinePanel {
    /// A panel of `plot`, 1.4 times as wide as high, legend at the upper right.
    pub fn new(plot: LinePlot) -> Self {
        LinePanel {
            plot,
            aspect: 1.4,
            legend: Corner::TopRight,
        }
    }

    /// Sets the aspect (width / height).
    #[must_use]
    pub fn aspect(mut self, aspect: f64) -> Self {
        self.aspect = aspect;
        self
    }

    /// Sets the legend's corner.
    #[must_use]
    pub fn legend(mut self, corner: Corner) -> Self {
        self.legend = corner;
        self
    }
}

/// One panel of a [`Composite`].
#[derive(Debug, Clone)]
pub enum Panel<'a> {
    /// A map.
    Heatmap(HeatmapPanel<'a>),
    /// Curves.
    Line(LinePanel),
}

impl<'a> From<HeatmapPanel<'a>> for Panel<'a> {
    fn from(p: HeatmapPanel<'a>) -> Self {
        Panel::Heatmap(p)
    }
}

impl<'a> From<Heatmap<'a>> for Panel<'a> {
    fn from(h: Heatmap<'a>) -> Self {
        Panel::Heatmap(HeatmapPanel::new(h))
    }
}

impl From<LinePanel> for Panel<'_> {
    fn from(p: LinePanel) -> Self {
        Panel::Line(p)
    }
}

impl From<LinePlot> for Panel<'_> {
    fn from(p: LinePlot) -> Self {
        Panel::Line(LinePanel::new(p))
    }
}

/// A row of panels, left to right, with an optional label at its left (written upward; one
/// column per line of the label).
#[derive(Debug, Clone, Default)]
pub struct PanelRow<'a> {
    /// The row's label (empty: none).
    pub label: String,
    /// The panels.
    pub panels: Vec<Panel<'a>>,
    /// The longer side of this row's plot areas (pixels); `None`: the figure's.
    pub size: Option<usize>,
}

impl<'a> PanelRow<'a> {
    /// A row labelled `label` (may be empty).
    pub fn new(label: impl Into<String>) -> Self {
        PanelRow {
            label: label.into(),
            panels: Vec::new(),
            size: None,
        }
    }

    /// Adds a panel.
    #[must_use]
    pub fn panel(mut self, panel: impl Into<Panel<'a>>) -> Self {
        self.panels.push(panel.into());
        self
    }

    /// Sets the row's plot-area size.
    #[must_use]
    pub fn size(mut self, size: usize) -> Self {
        self.size = Some(size);
        self
    }
}

/// A colour bar shared by several heatmap panels ([`ColorbarPlace::Shared`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SharedColorbar {
    /// Label with unit.
    pub label: String,
    /// The colour map of every panel on it.
    pub colormap: Colormap,
    /// The scale of every panel on it.
    pub scale: Scale,
    /// Fixed, or `Auto`: the union of the panels' automatic limits (on a log scale: `decades`
    /// below the largest maximum).
    pub range: ColorRange,
}

impl SharedColorbar {
    /// A bar labelled `label` of `colormap` on `scale` over `range`.
    pub fn new(
        label: impl Into<String>,
        colormap: Colormap,
        scale: Scale,
        range: ColorRange,
    ) -> Self {
        SharedColorbar {
            label: label.into(),
            colormap,
            scale,
            range,
        }
    }
}

/// A composite figure: a title over rows of panels, with shared colour bars at the right.
#[derive(Debug, Clone)]
pub struct Composite<'a> {
    /// The figure's title.
    pub title: String,
    /// The rows, top to bottom.
    pub rows: Vec<PanelRow<'a>>,
    /// Bars that panels refer to by index.
    pub colorbars: Vec<SharedColorbar>,
    /// Default longer side of a plot area (pixels).
    pub panel_size: usize,
    /// Whether the `k`-th panels of all rows share a column (grids); else each row is packed
    /// left to right.
    pub align_columns: bool,
}

impl<'a> Composite<'a> {
    /// An empty figure with a title; rows packed, [`DEFAULT_PANEL_SIZE`].
    pub fn new(title: impl Into<String>) -> Self {
        Composite {
            title: title.into(),
            rows: Vec::new(),
            colorbars: Vec::new(),
            panel_size: DEFAULT_PANEL_SIZE,
            align_columns: false,
        }
    }

    /// Adds a row.
    #[must_use]
    pub fn row(mut self, row: PanelRow<'a>) -> Self {
        self.rows.push(row);
        self
    }

    /// Adds a shared colour bar; panels refer to it as `ColorbarPlace::Shared(index)`, the index
    /// being the number of bars added before it.
    #[must_use]
    pub fn colorbar(mut self, bar: SharedColorbar) -> Self {
        self.colorbars.push(bar);
        self
    }

    /// Sets the default plot-area size.
    #[must_use]
    pub fn panel_size(mut self, size: usize) -> Self {
        self.panel_size = size;
        self
    }

    /// Aligns the rows' panels in columns.
    #[must_use]
    pub fn aligned(mut self) -> Self {
        self.align_columns = true;
        self
    }

    /// Validates the figure and computes where everything goes, without drawing.
    pub fn layout(&self) -> Result<CompositeLayout, RenderError> {
        Ok(plan(self)?.layout)
    }

    /// Draws the figure into an RGB raster.
    pub fn to_rgb(&self) -> Result<RgbImage, RenderError> {
        let p = plan(self)?;
        let (w, h) = (p.layout.width, p.layout.height);
        let mut buf = vec![255u8; 3 * w * h];
        for item in &p.items {
            if let Item::Raster { rect, image } = item {
                blit(&mut buf, w, *rect, image);
            }
        }
        {
            let root =
                BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
            draw_items(&root, &p.items, false)?;
            root.present().map_err(draw_error)?;
        }
        for item in &p.items {
            if let Item::Text(t) = item {
                draw_text_rgb(&mut buf, (w, h), t);
            }
        }
        Ok(RgbImage {
            width: w,
            height: h,
            pixels: buf,
        })
    }

    /// Encodes the figure as an 8-bit RGB PNG in memory.
    pub fn to_png_bytes(&self) -> Result<Vec<u8>, RenderError> {
        self.to_rgb()?.to_png_bytes()
    }

    /// The figure as an SVG document: vector text, axes and overlays, one embedded PNG per
    /// heatmap raster.
    pub fn to_svg(&self) -> Result<String, RenderError> {
        let p = plan(self)?;
        let (w, h) = (p.layout.width, p.layout.height);
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (w as u32, h as u32)).into_drawing_area();
            draw_items(&root, &p.items, true)?;
            root.present().map_err(draw_error)?;
        }
        let mut under = format!(r##"<rect x="0" y="0" width="{w}" height="{h}" fill="#FFFFFF"/>"##);
        under.push('\n');
        for item in &p.items {
            if let Item::Raster { rect, image } = item {
                under.push_str(&format!(
                    r#"<image x="{}" y="{}" width="{}" height="{}" preserveAspectRatio="none" href="data:image/png;base64,{}"/>"#,
                    rect.x,
                    rect.y,
                    rect.width,
                    rect.height,
                    base64(&image.to_png_bytes()?)
                ));
                under.push('\n');
            }
        }
        // Under everything else: right after the opening <svg ...> tag.
        let at = svg
            .find("<svg")
            .and_then(|i| svg[i..].find('>').map(|j| i + j + 1))
            .ok_or_else(|| RenderError::Draw("the SVG backend wrote no <svg> tag".into()))?;
        svg.insert_str(at, &format!("\n{under}"));
        Ok(svg)
    }

    /// Renders the figure to a PNG at `path`, replacing it atomically; on any error nothing is
    /// written.
    pub fn write_png(&self, path: impl AsRef<Path>) -> Result<(), RenderError> {
        write_figure_file(path.as_ref(), &self.to_png_bytes()?)
    }

    /// Renders the figure to an SVG at `path`, replacing it atomically; on any error nothing is
    /// written.
    pub fn write_svg(&self, path: impl AsRef<Path>) -> Result<(), RenderError> {
        write_figure_file(path.as_ref(), self.to_svg()?.as_bytes())
    }
}

/// Where one panel's parts are (pixels, origin top-left).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PanelRects {
    /// The plot area, inside its frame: heatmap pixel `(i, r)` of it shows the data resampled
    /// as in [`super::FigureLayout::plot`].
    pub plot: Rect,
    /// Its own colour bar's gradient, inside the frame (top = highest value).
    pub colorbar: Option<Rect>,
}

/// Where things are in a rendered composite (pixels, origin top-left).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompositeLayout {
    /// Canvas width.
    pub width: usize,
    /// Canvas height.
    pub height: usize,
    /// Per row, per panel.
    pub panels: Vec<Vec<PanelRects>>,
    /// The shared colour bars' gradients, by index (`None` for a bar no panel uses).
    pub colorbars: Vec<Option<Rect>>,
}

// ---------------------------------------------------------------------------------------------
// Contours.

/// A crossing of the level on a grid edge: horizontal `(i, j)–(i, j+1)` or vertical
/// `(i, j)–(i+1, j)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Edge {
    H(usize, usize),
    V(usize, usize),
}

/// The contour lines of `data` at `level` by marching squares, in index coordinates
/// `(column, row)`: sample `data[[i, j]]` sits at `(j, i)`, and crossings are interpolated
/// linearly along the grid edges. Cells with a non-finite corner are skipped; saddles are
/// resolved by the cell's mean. Segments are joined into polylines (a closed line repeats its
/// first point at its end).
pub fn contour_lines(data: ArrayView2<'_, f64>, level: f64) -> Vec<Vec<(f64, f64)>> {
    let (ny, nx) = data.dim();
    if nx < 2 || ny < 2 || !level.is_finite() {
        return Vec::new();
    }
    let above = |v: f64| v >= level;
    let crossing = |e: Edge| -> (f64, f64) {
        let ((i0, j0), (i1, j1)) = match e {
            Edge::H(i, j) => ((i, j), (i, j + 1)),
            Edge::V(i, j) => ((i, j), (i + 1, j)),
        };
        let (a, b) = (data[[i0, j0]], data[[i1, j1]]);
        let t = ((level - a) / (b - a)).clamp(0.0, 1.0);
        (
            j0 as f64 + t * (j1 as f64 - j0 as f64),
            i0 as f64 + t * (i1 as f64 - i0 as f64),
        )
    };
    let mut segments: Vec<(Edge, Edge)> = Vec::new();
    for i in 0..ny - 1 {
        for j in 0..nx - 1 {
            let (a, b, c, d) = (
                data[[i, j]],
                data[[i, j + 1]],
                data[[i + 1, j + 1]],
                data[[i + 1, j]],
            );
            if ![a, b, c, d].iter().all(|v| v.is_finite()) {
                continue;
            }
            // Edges in order: top (a-b), right (b-c), bottom (d-c), left (a-d).
            let edges = [
                Edge::H(i, j),
                Edge::V(i, j + 1),
                Edge::H(i + 1, j),
                Edge::V(i, j),
            ];
            let ends = [(a, b), (b, c), (d, c), (a, d)];
            let crossed: Vec<usize> = (0..4)
                .filter(|&k| above(ends[k].0) != above(ends[k].1))
                .collect();
            match crossed.len() {
                2 => segments.push((edges[crossed[0]], edges[crossed[1]])),
                4 => {
                    if above((a + b + c + d) / 4.0) == above(a) {
                        // a and c connected: cut off b and d.
                        segments.push((edges[0], edges[1]));
                        segments.push((edges[2], edges[3]));
                    } else {
                        // a and c apart: cut off a and c.
                        segments.push((edges[3], edges[0]));
                        segments.push((edges[1], edges[2]));
                    }
                }
                _ => {}
            }
        }
    }
    chain(&segments)
        .into_iter()
        .map(|line| line.into_iter().map(crossing).collect())
        .collect()
}

/// The contour lines of `map`'s data at `level` ([`contour_lines`]) in its axes' units: cell
/// `(i, j)` centred on `x.start + (j + ½)·Δx`, `y.start + (i + ½)·Δy`.
pub fn contour_paths(map: &Heatmap<'_>, level: f64) -> Vec<Vec<(f64, f64)>> {
    let (ny, nx) = map.data.dim();
    let dx = (map.x.stop - map.x.start) / nx as f64;
    let dy = (map.y.stop - map.y.start) / ny as f64;
    contour_lines(map.data, level)
        .into_iter()
        .map(|line| {
            line.into_iter()
                .map(|(j, i)| (map.x.start + (j + 0.5) * dx, map.y.start + (i + 0.5) * dy))
                .collect()
        })
        .collect()
}

/// Joins segments sharing an edge crossing into polylines.
fn chain(segments: &[(Edge, Edge)]) -> Vec<Vec<Edge>> {
    let mut at: HashMap<Edge, Vec<usize>> = HashMap::new();
    for (k, &(a, b)) in segments.iter().enumerate() {
        at.entry(a).or_default().push(k);
        at.entry(b).or_default().push(k);
    }
    let mut used = vec![false; segments.len()];
    let mut lines = Vec::new();
    let extend = |line: &mut Vec<Edge>, used: &mut Vec<bool>| {
        while let Some(&end) = line.last() {
            let next = at[&end].iter().copied().find(|&k| !used[k]);
            let Some(k) = next else { break };
            used[k] = true;
            let (a, b) = segments[k];
            line.push(if a == end { b } else { a });
        }
    };
    for k in 0..segments.len() {
        if used[k] {
            continue;
        }
        used[k] = true;
        let mut line = vec![segments[k].0, segments[k].1];
        extend(&mut line, &mut used);
        line.reverse();
        extend(&mut line, &mut used);
        lines.push(line);
    }
    lines
}

// ---------------------------------------------------------------------------------------------
// Base64 (the SVG's embedded rasters).

fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The display list.

/// What the figure draws, in order; rasters are drawn before everything else.
#[derive(Clone)]
enum Item {
    /// A heatmap's colours, `image` exactly covering `rect`.
    Raster { rect: Rect, image: RgbImage },
    /// A filled rectangle.
    Fill { rect: Rect, color: Rgb },
    /// A one-pixel outline just outside `rect`.
    Frame { rect: Rect, color: Rgb },
    /// A polyline (pixel coordinates).
    Line {
        points: Vec<(i32, i32)>,
        color: Rgb,
        width: u32,
    },
    /// A filled dot.
    Dot {
        at: (i32, i32),
        radius: u32,
        color: Rgb,
    },
    /// Text.
    Text(TextItem),
}

/// A text of the display list.
#[derive(Clone)]
struct TextItem {
    text: String,
    /// The anchor point (pixels).
    at: (i32, i32),
    size: f64,
    color: Rgb,
    anchor: (HPos, VPos),
    /// Written upward (rotated 270°).
    up: bool,
}

fn draw_error(e: impl std::fmt::Display) -> RenderError {
    RenderError::Draw(e.to_string())
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// Draws the vector items (both backends fill rectangles up to, not including, their
/// bottom-right corner); text only with `with_text` (the SVG's: the PNG's text is drawn by
/// [`draw_text_rgb`]).
fn draw_items<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    items: &[Item],
    with_text: bool,
) -> Result<(), RenderError> {
    let end = |v: usize| v as i32;
    for item in items {
        match item {
            Item::Raster { .. } => {}
            Item::Fill { rect, color } => {
                let (x, y) = (rect.x as i32, rect.y as i32);
                root.draw(&Rectangle::new(
                    [(x, y), (x + end(rect.width), y + end(rect.height))],
                    rgb(*color).filled(),
                ))
                .map_err(draw_error)?;
            }
            Item::Frame { rect, color } => {
                let (x, y) = (rect.x as i32 - 1, rect.y as i32 - 1);
                let (x1, y1) = ((rect.x + rect.width) as i32, (rect.y + rect.height) as i32);
                root.draw(&Rectangle::new(
                    [(x, y), (x1, y1)],
                    ShapeStyle::from(&rgb(*color)).stroke_width(1),
                ))
                .map_err(draw_error)?;
            }
            Item::Line {
                points,
                color,
                width,
            } => {
                root.draw(&PathElement::new(
                    points.clone(),
                    ShapeStyle::from(&rgb(*color)).stroke_width(*width),
                ))
                .map_err(draw_error)?;
            }
            Item::Dot { at, radius, color } => {
                root.draw(&Circle::new(*at, *radius, rgb(*color).filled()))
                    .map_err(draw_error)?;
            }
            Item::Text(_) if !with_text => {}
            Item::Text(t) => {
                let mut style = (FAMILY, t.size)
                    .into_font()
                    .color(&rgb(t.color))
                    .pos(Pos::new(t.anchor.0, t.anchor.1));
                if t.up {
                    style = style.transform(FontTransform::Rotate270);
                }
                root.draw(&Text::new(t.text.clone(), t.at, style))
                    .map_err(draw_error)?;
            }
        }
    }
    Ok(())
}

/// Copies `image` into the RGB buffer `buf` (`width` pixels wide) at `rect`.
fn blit(buf: &mut [u8], width: usize, rect: Rect, image: &RgbImage) {
    for r in 0..rect.height.min(image.height) {
        let src = &image.pixels[3 * r * image.width..3 * (r * image.width + rect.width)];
        let at = 3 * ((rect.y + r) * width + rect.x);
        buf[at..at + src.len()].copy_from_slice(src);
    }
}

/// Draws a text into the RGB buffer `buf` of `(width, height)` pixels with the bundled font,
/// anti-aliased. The anchor follows the SVG backend's: the text
/// starts at, is centred on or ends at the point; its baseline is 0.76 em below it (top),
/// half an x-height below it (centre) or half an x-height above it (bottom). Upward text is
/// the same turned 90° counter-clockwise about the point.
fn draw_text_rgb(buf: &mut [u8], (width, height): (usize, usize), t: &TextItem) {
    let TextItem {
        text,
        at,
        size,
        color,
        anchor,
        up,
    } = t;
    let Some(f) = face() else { return };
    let upm = f.units_per_em().unwrap_or(2048.0);
    let scale = PxScale::from(em(*size) * f.height_unscaled() / upm);
    let (glyphs, advance) = layout_text(f, text, *size);
    let e = em(*size);
    let du = match anchor.0 {
        HPos::Left => 0.0,
        HPos::Center => -advance / 2.0,
        HPos::Right => -advance,
    };
    let half_ex = 0.5 * X_HEIGHT_EM * e;
    let baseline = match anchor.1 {
        VPos::Top => 0.76 * e,
        VPos::Center => half_ex,
        VPos::Bottom => -half_ex,
    };
    let (x0, y0) = (at.0 as f32, at.1 as f32);
    for &(id, pen) in &glyphs {
        let g = id.with_scale_and_position(scale, point(pen + du, baseline));
        let Some(outline) = f.outline_glyph(g) else {
            continue;
        };
        let b = outline.px_bounds();
        outline.draw(|gx, gy, cover| {
            let (u, v) = (b.min.x + gx as f32, b.min.y + gy as f32);
            let (sx, sy) = if *up {
                (x0 + v, y0 - u - 1.0)
            } else {
                (x0 + u, y0 + v)
            };
            if sx < 0.0 || sy < 0.0 || sx >= width as f32 || sy >= height as f32 {
                return;
            }
            let i = 3 * (sy as usize * width + sx as usize);
            let a = cover.clamp(0.0, 1.0);
            for (k, c) in color.iter().enumerate() {
                let bg = f32::from(buf[i + k]);
                buf[i + k] = (bg + (f32::from(*c) - bg) * a).round() as u8;
            }
        });
    }
}

/// DejaVu Sans's x-height (1118 of 2048 units per em).
const X_HEIGHT_EM: f32 = 1118.0 / 2048.0;

// ---------------------------------------------------------------------------------------------
// Planning.

struct Plan {
    layout: CompositeLayout,
    items: Vec<Item>,
}

/// A colour scale as drawn: the limits, the colour map and the bar's label.
#[derive(Debug, Clone)]
struct ColourScale {
    limits: ColourLimits,
    colormap: Colormap,
    label: String,
}

/// A panel measured: its plot size and the margins around it.
#[derive(Debug)]
struct Measured<'p, 'a> {
    panel: &'p Panel<'a>,
    w: usize,
    h: usize,
    left: usize,
    right: usize,
    bottom: usize,
    /// Title height wanted (0 without a title).
    title_h: usize,
    x_ticks: Vec<TickMark>,
    y_ticks: Vec<TickMark>,
    x_label: String,
    y_label: String,
    /// Heatmaps: the colour scale used, and whether the panel draws its own bar.
    scale: Option<ColourScale>,
    own_bar: Option<(TickSet, Vec<TickMark>)>,
    line_limits: Option<AxisLimits>,
}

fn invalid(name: &'static str, value: impl std::fmt::Display, valid: &'static str) -> RenderError {
    RenderError::InvalidOption {
        name,
        value: value.to_string(),
        valid,
    }
}

/// Plot-area size for `aspect` (width / height) with the longer side `size`.
fn plot_dims(size: usize, aspect: f64) -> (usize, usize) {
    let a = aspect.clamp(1.0 / MAX_ASPECT, MAX_ASPECT);
    if a >= 1.0 {
        (size, ((size as f64 / a).round() as usize).max(1))
    } else {
        (((size as f64 * a).round() as usize).max(1), size)
    }
}

/// The shared bars' colour scales: each bar's limits over the panels that use it (`None` for a
/// bar no panel uses).
fn shared_scales(fig: &Composite<'_>) -> Result<Vec<Option<ColourScale>>, RenderError> {
    let mut out: Vec<Option<ColourScale>> = vec![None; fig.colorbars.len()];
    for row in &fig.rows {
        for panel in &row.panels {
            let Panel::Heatmap(hp) = panel else { continue };
            let ColorbarPlace::Shared(k) = hp.colorbar else {
                continue;
            };
            let Some(bar) = fig.colorbars.get(k) else {
                return Err(invalid(
                    "shared colour bar index",
                    k,
                    "an index into Composite::colorbars",
                ));
            };
            let m = on_bar(&hp.map, bar);
            let l = ColourLimits::of(&m)?;
            out[k] = Some(match out[k].take() {
                None => ColourScale {
                    limits: l,
                    colormap: bar.colormap,
                    label: bar.label.clone(),
                },
                Some(mut s) => {
                    s.limits.lo = s.limits.lo.min(l.lo);
                    s.limits.hi = s.limits.hi.max(l.hi);
                    s.limits.any_nonfinite |= l.any_nonfinite;
                    s
                }
            });
        }
    }
    for (s, bar) in out.iter_mut().zip(&fig.colorbars) {
        if let (Some(s), Some(decades), ColorRange::Auto) =
            (s, check_decades(bar.scale)?, bar.range)
        {
            s.limits.lo = s.limits.hi - decades;
        }
    }
    Ok(out)
}

/// `map` with the bar's colour map, scale, range and label.
fn on_bar<'a>(map: &Heatmap<'a>, bar: &SharedColorbar) -> Heatmap<'a> {
    Heatmap {
        colormap: bar.colormap,
        scale: bar.scale,
        range: bar.range,
        colorbar_label: bar.label.clone(),
        ..map.clone()
    }
}

fn measure<'p, 'a>(
    panel: &'p Panel<'a>,
    size: usize,
    shared: &[Option<ColourScale>],
) -> Result<Measured<'p, 'a>, RenderError> {
    match panel {
        Panel::Heatmap(hp) => measure_heatmap(panel, hp, size, shared),
        Panel::Line(lp) => measure_line(panel, lp, size),
    }
}

fn measure_heatmap<'p, 'a>(
    panel: &'p Panel<'a>,
    hp: &HeatmapPanel<'a>,
    size: usize,
    shared: &[Option<ColourScale>],
) -> Result<Measured<'p, 'a>, RenderError> {
    let m = &hp.map;
    let own = ColourLimits::of(m)?;
    let aspect = match hp.aspect {
        Aspect::Data => ((m.x.stop - m.x.start) / (m.y.stop - m.y.start)).abs(),
        Aspect::Fixed(a) if a.is_finite() && a > 0.0 => a,
        Aspect::Fixed(a) => return Err(invalid("panel aspect", a, "finite and > 0")),
    };
    if !aspect.is_finite() || aspect <= 0.0 {
        return Err(invalid(
            "panel aspect",
            aspect,
            "axis ranges whose ratio is finite and > 0 (or Aspect::Fixed)",
        ));
    }
    let (w, h) = plot_dims(size, aspect);
    let scale = match hp.colorbar {
        ColorbarPlace::Shared(k) => shared[k].clone().expect("set for every panel on the bar"),
        ColorbarPlace::Own | ColorbarPlace::Hidden => ColourScale {
            limits: own,
            colormap: m.colormap,
            label: m.colorbar_label.clone(),
        },
    };
    let (x_set, x_ticks) = axis_ticks(&m.x, w, fit_across(w), true, false);
    let (y_set, y_ticks) = axis_ticks(&m.y, h, h, false, m.origin == Origin::Lower);
    let own_bar =
        (hp.colorbar == ColorbarPlace::Own && hp.raster).then(|| scale.limits.ticks(h, h));
    let right = own_bar.as_ref().map_or(0, |(set, ticks)| {
        bar_width(&axis_text(&scale.label, set.exponent), ticks)
    });
    let x_label = fit(&axis_text(&m.x.label, x_set.exponent), LABEL_FONT, w + 40);
    let y_label = fit(&axis_text(&m.y.label, y_set.exponent), LABEL_FONT, h);
    Ok(Measured {
        panel,
        w,
        h,
        left: left_margin(&y_label, &y_ticks),
        right,
        bottom: bottom_margin(&x_label),
        title_h: title_height(&m.title),
        x_ticks,
        y_ticks,
        x_label,
        y_label,
        scale: Some(scale),
        own_bar,
        line_limits: None,
    })
}

fn measure_line<'p, 'a>(
    panel: &'p Panel<'a>,
    lp: &LinePanel,
    size: usize,
) -> Result<Measured<'p, 'a>, RenderError> {
    let limits = AxisLimits::of(&lp.plot)?;
    if !lp.aspect.is_finite() || lp.aspect <= 0.0 {
        return Err(invalid("line panel aspect", lp.aspect, "finite and > 0"));
    }
    let (w, h) = plot_dims(size, lp.aspect);
    let [(x_set, x_ticks), (y_set, y_ticks)] = limits.ticks((w, h), fit_across(w));
    let x_label = fit(
        &axis_text(&lp.plot.x_label, x_set.exponent),
        LABEL_FONT,
        w + 40,
    );
    let y_label = fit(&axis_text(&lp.plot.y_label, y_set.exponent), LABEL_FONT, h);
    Ok(Measured {
        panel,
        w,
        h,
        left: left_margin(&y_label, &y_ticks),
        right: 0,
        bottom: bottom_margin(&x_label),
        title_h: title_height(&lp.plot.title),
        x_ticks,
        y_ticks,
        x_label,
        y_label,
        scale: None,
        own_bar: None,
        line_limits: Some(limits),
    })
}

fn title_height(title: &str) -> usize {
    if title.is_empty() {
        0
    } else {
        text_h(PANEL_TITLE_FONT) + 8
    }
}

fn left_margin(y_label: &str, ticks: &[TickMark]) -> usize {
    let label = if y_label.is_empty() {
        0
    } else {
        text_h(LABEL_FONT) + LABEL_GAP
    };
    label + max_tick_w(ticks) + TICK_GAP + TICK_LEN + 1
}

fn bottom_margin(x_label: &str) -> usize {
    let label = if x_label.is_empty() {
        0
    } else {
        LABEL_GAP + text_h(LABEL_FONT)
    };
    1 + TICK_LEN + TICK_GAP + text_h(TICK_FONT) + label
}

/// Width of a colour bar column: gap, bar, ticks, labels, rotated bar label.
fn bar_width(label: &str, ticks: &[TickMark]) -> usize {
    let l = if label.is_empty() {
        0
    } else {
        LABEL_GAP + text_h(LABEL_FONT)
    };
    CBAR_GAP + 1 + CBAR_W + 1 + TICK_LEN + TICK_GAP + max_tick_w(ticks) + l
}

fn plan(fig: &Composite<'_>) -> Result<Plan, RenderError> {
    ensure_font()?;
    if fig.rows.iter().all(|r| r.panels.is_empty()) {
        return Err(RenderError::Empty {
            what: format!("composite `{}`", fig.title),
            shape: format!("{} rows, no panels", fig.rows.len()),
        });
    }
    if fig.panel_size < 16 || fig.rows.iter().any(|r| r.size.is_some_and(|s| s < 16)) {
        return Err(invalid(
            "panel size",
            fig.panel_size,
            "at least 16 pixels (figure and rows)",
        ));
    }
    let shared = shared_scales(fig)?;
    let measured: Vec<Vec<Measured<'_, '_>>> = fig
        .rows
        .iter()
        .map(|row| {
            let size = row.size.unwrap_or(fig.panel_size);
            row.panels
                .iter()
                .map(|p| measure(p, size, &shared))
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<_, _>>()?;

    let label_lines = fig
        .rows
        .iter()
        .map(|r| r.label.lines().filter(|l| !l.is_empty()).count())
        .max()
        .unwrap_or(0);
    let row_label_w = if label_lines > 0 {
        label_lines * (text_h(ROW_LABEL_FONT) + 4) + 10
    } else {
        0
    };
    // Column geometry when aligned: per column the widest left margin and cell.
    let ncols = measured.iter().map(Vec::len).max().unwrap_or(0);
    let col_left: Vec<usize> = (0..ncols)
        .map(|k| {
            measured
                .iter()
                .filter_map(|r| r.get(k))
                .map(|m| m.left)
                .max()
                .unwrap_or(0)
        })
        .collect();
    let col_rest: Vec<usize> = (0..ncols)
        .map(|k| {
            measured
                .iter()
                .filter_map(|r| r.get(k))
                .map(|m| m.w + m.right)
                .max()
                .unwrap_or(0)
        })
        .collect();

    let mut items = Vec::new();
    let title_band = text_h(TITLE_FONT) + 18;
    let mut y = PAD + title_band;
    let mut rects: Vec<Vec<PanelRects>> = Vec::new();
    // Per row: the plot areas' top and bottom (for shared bars and row labels).
    let mut row_spans: Vec<(usize, usize)> = Vec::new();
    // Per row: the right edge of its panels.
    let mut row_right: Vec<usize> = Vec::new();
    for (row, ms) in fig.rows.iter().zip(&measured) {
        let title_h = ms.iter().map(|m| m.title_h).max().unwrap_or(0);
        let top = y + title_h;
        let mut x = PAD + row_label_w;
        let mut row_rects = Vec::new();
        let mut bottom = top;
        let mut right_edge = 0usize;
        for (k, m) in ms.iter().enumerate() {
            let (left, cell) = if fig.align_columns {
                (col_left[k], col_left[k] + col_rest[k])
            } else {
                (m.left, m.left + m.w + m.right)
            };
            let plot = Rect {
                x: x + left,
                y: top,
                width: m.w,
                height: m.h,
            };
            let bar = draw_panel(&mut items, m, plot, title_h, cell)?;
            row_rects.push(PanelRects {
                plot,
                colorbar: bar,
            });
            bottom = bottom.max(top + m.h + m.bottom);
            right_edge = right_edge.max(x + left + m.w + m.right);
            x += cell + GAP;
        }
        let plot_bottom = ms.iter().map(|m| top + m.h).max().unwrap_or(top);
        for (k, line) in row.label.lines().filter(|l| !l.is_empty()).enumerate() {
            items.push(Item::Text(TextItem {
                text: fit(line, ROW_LABEL_FONT, plot_bottom - top),
                at: (
                    (PAD + k * (text_h(ROW_LABEL_FONT) + 4)) as i32,
                    ((top + plot_bottom) / 2) as i32,
                ),
                size: ROW_LABEL_FONT,
                color: INK,
                anchor: (HPos::Center, VPos::Top),
                up: true,
            }));
        }
        row_spans.push((top, plot_bottom));
        row_right.push(right_edge);
        rects.push(row_rects);
        y = bottom + ROW_GAP;
    }

    // Shared bars: each spans the rows that use it, right of their panels; bars whose rows
    // overlap stand side by side.
    let mut bar_rects: Vec<Option<Rect>> = vec![None; fig.colorbars.len()];
    let mut spans: Vec<Option<(usize, usize)>> = vec![None; fig.colorbars.len()];
    for (r, row) in fig.rows.iter().enumerate() {
        for p in &row.panels {
            if let Panel::Heatmap(HeatmapPanel {
                colorbar: ColorbarPlace::Shared(k),
                ..
            }) = p
            {
                let s = spans[*k].get_or_insert((r, r));
                s.1 = r;
            }
        }
    }
    let mut right = row_right;
    for (k, span) in spans.iter().enumerate() {
        let (Some((r0, r1)), Some(scale)) = (*span, &shared[k]) else {
            continue;
        };
        let (top, bottom) = (row_spans[r0].0, row_spans[r1].1);
        let h = bottom - top;
        let (set, ticks) = scale.limits.ticks(h, h);
        let label = fit(&axis_text(&scale.label, set.exponent), LABEL_FONT, h);
        let x = right[r0..=r1].iter().copied().max().unwrap_or(0);
        right[r0..=r1].fill(x + bar_width(&label, &ticks) + 8);
        let rect = Rect {
            x: x + CBAR_GAP + 1,
            y: top,
            width: CBAR_W,
            height: h,
        };
        draw_bar(&mut items, rect, scale, &ticks, &label);
        bar_rects[k] = Some(rect);
    }
    let x0 = right.iter().copied().max().unwrap_or(0);

    let title_w = text_w(&fig.title, TITLE_FONT);
    let width = x0.max(title_w + 2 * PAD) + PAD;
    let height = y - ROW_GAP + PAD;
    items.push(Item::Text(TextItem {
        text: fig.title.clone(),
        at: ((width / 2) as i32, PAD as i32),
        size: TITLE_FONT,
        color: INK,
        anchor: (HPos::Center, VPos::Top),
        up: false,
    }));
    Ok(Plan {
        layout: CompositeLayout {
            width,
            height,
            panels: rects,
            colorbars: bar_rects,
        },
        items,
    })
}

// ---------------------------------------------------------------------------------------------
// Drawing one panel.

/// Maps data coordinates to pixels (continuous, plot-area origin at `plot.x`, `plot.y`).
struct Mapper {
    plot: Rect,
    x: (f64, f64),
    y: (f64, f64),
    /// Whether `y.0` is at the bottom.
    y_up: bool,
}

impl Mapper {
    fn px(&self, x: f64) -> f64 {
        self.plot.x as f64 + (x - self.x.0) / (self.x.1 - self.x.0) * self.plot.width as f64
    }

    fn py(&self, y: f64) -> f64 {
        let f = (y - self.y.0) / (self.y.1 - self.y.0);
        let f = if self.y_up { 1.0 - f } else { f };
        self.plot.y as f64 + f * self.plot.height as f64
    }

    fn map(&self, (x, y): (f64, f64)) -> (f64, f64) {
        (self.px(x), self.py(y))
    }
}

/// Draws panel `m` with its plot area at `plot`; `title_h` is the row's title band and `cell`
/// the panel's width with its margins. Returns its own colour bar's rect.
fn draw_panel(
    items: &mut Vec<Item>,
    m: &Measured<'_, '_>,
    plot: Rect,
    title_h: usize,
    cell: usize,
) -> Result<Option<Rect>, RenderError> {
    let mut bar = None;
    let title = match m.panel {
        Panel::Heatmap(hp) => {
            let scale = m.scale.as_ref().expect("heatmaps have a colour scale");
            if hp.raster {
                items.push(Item::Raster {
                    rect: plot,
                    image: raster(&hp.map, scale, plot.width, plot.height),
                });
            }
            let mapper = Mapper {
                plot,
                x: (hp.map.x.start, hp.map.x.stop),
                y: (hp.map.y.start, hp.map.y.stop),
                y_up: hp.map.origin == Origin::Lower,
            };
            for o in &hp.overlays {
                draw_overlay(items, o, &mapper, &hp.map);
            }
            if let Some((set, ticks)) = &m.own_bar {
                let rect = Rect {
                    x: plot.x + plot.width + 1 + CBAR_GAP + 1,
                    y: plot.y,
                    width: CBAR_W,
                    height: plot.height,
                };
                let label = fit(
                    &axis_text(&scale.label, set.exponent),
                    LABEL_FONT,
                    plot.height,
                );
                draw_bar(items, rect, scale, ticks, &label);
                bar = Some(rect);
            }
            &hp.map.title
        }
        Panel::Line(lp) => {
            let limits = m.line_limits.expect("line panels have limits");
            draw_line_panel(items, lp, &limits, m, plot);
            &lp.plot.title
        }
    };
    items.push(Item::Frame {
        rect: plot,
        color: FRAME,
    });
    draw_axes(items, m, plot);
    if !title.is_empty() {
        let (text, size) = fit_shrinking(title, PANEL_TITLE_FONT, cell);
        let cx = (plot.x + plot.width / 2) as i32;
        items.push(Item::Text(TextItem {
            text,
            at: (cx, (plot.y - title_h) as i32),
            size,
            color: INK,
            anchor: (HPos::Center, VPos::Top),
            up: false,
        }));
    }
    Ok(bar)
}

/// The panel's colours at `w x h` display pixels (row 0 at the top of the plot).
fn raster(map: &Heatmap<'_>, scale: &ColourScale, w: usize, h: usize) -> RgbImage {
    let display = resample(map.data, w, h);
    let mut pixels = Vec::with_capacity(3 * w * h);
    for r in 0..h {
        let src = if map.origin == Origin::Lower {
            h - 1 - r
        } else {
            r
        };
        for i in 0..w {
            pixels.extend_from_slice(&scale.limits.rgb(scale.colormap, display[[src, i]]));
        }
    }
    RgbImage {
        width: w,
        height: h,
        pixels,
    }
}

/// Ticks, tick labels and axis labels around `plot`.
fn draw_axes(items: &mut Vec<Item>, m: &Measured<'_, '_>, plot: Rect) {
    let (x0, y0) = (plot.x as i32, plot.y as i32);
    let (x1, y1) = ((plot.x + plot.width) as i32, (plot.y + plot.height) as i32);
    for t in &m.x_ticks {
        let x = x0 + (t.pos.floor() as i32).clamp(0, plot.width as i32 - 1);
        items.push(Item::Line {
            points: vec![(x, y1), (x, y1 + TICK_LEN as i32)],
            color: FRAME,
            width: 1,
        });
        items.push(Item::Text(TextItem {
            text: tick_text(&t.label),
            at: (x, y1 + (TICK_LEN + TICK_GAP) as i32),
            size: TICK_FONT,
            color: INK,
            anchor: (HPos::Center, VPos::Top),
            up: false,
        }));
    }
    for t in &m.y_ticks {
        let y = y0 + (t.pos.floor() as i32).clamp(0, plot.height as i32 - 1);
        items.push(Item::Line {
            points: vec![(x0 - 1 - TICK_LEN as i32, y), (x0 - 1, y)],
            color: FRAME,
            width: 1,
        });
        items.push(Item::Text(TextItem {
            text: tick_text(&t.label),
            at: (x0 - 1 - (TICK_LEN + TICK_GAP) as i32, y),
            size: TICK_FONT,
            color: INK,
            anchor: (HPos::Right, VPos::Center),
            up: false,
        }));
    }
    if !m.x_label.is_empty() {
        let y = y1 + 1 + (TICK_LEN + TICK_GAP + text_h(TICK_FONT) + LABEL_GAP) as i32;
        items.push(Item::Text(TextItem {
            text: m.x_label.clone(),
            at: ((x0 + x1) / 2, y),
            size: LABEL_FONT,
            color: INK,
            anchor: (HPos::Center, VPos::Top),
            up: false,
        }));
    }
    if !m.y_label.is_empty() {
        let x = x0 - m.left as i32;
        items.push(Item::Text(TextItem {
            text: m.y_label.clone(),
            at: (x, (y0 + y1) / 2),
            size: LABEL_FONT,
            color: INK,
            anchor: (HPos::Center, VPos::Top),
            up: true,
        }));
    }
}

/// A colour bar: gradient (one fill per run of equal colour), frame, ticks, label, and a NaN
/// swatch under it when a panel on it has non-finite values.
fn draw_bar(
    items: &mut Vec<Item>,
    bar: Rect,
    scale: &ColourScale,
    ticks: &[TickMark],
    label: &str,
) {
    let mut r0 = 0;
    let colour = |r: usize| {
        scale
            .colormap
            .rgb(1.0 - (r as f64 + 0.5) / bar.height as f64)
    };
    for r in 1..=bar.height {
        if r == bar.height || colour(r) != colour(r0) {
            // One row longer than the run (the next run covers it): no seam between runs
            // where an SVG viewer anti-aliases the edges.
            items.push(Item::Fill {
                rect: Rect {
                    x: bar.x,
                    y: bar.y + r0,
                    width: bar.width,
                    height: r - r0 + usize::from(r < bar.height),
                },
                color: colour(r0),
            });
            r0 = r;
        }
    }
    items.push(Item::Frame {
        rect: bar,
        color: FRAME,
    });
    let xt = (bar.x + bar.width + 1) as i32;
    for t in ticks {
        let y = bar.y as i32 + (t.pos.floor() as i32).clamp(0, bar.height as i32 - 1);
        items.push(Item::Line {
            points: vec![(xt, y), (xt + TICK_LEN as i32, y)],
            color: FRAME,
            width: 1,
        });
        items.push(Item::Text(TextItem {
            text: tick_text(&t.label),
            at: (xt + (TICK_LEN + TICK_GAP) as i32, y),
            size: TICK_FONT,
            color: INK,
            anchor: (HPos::Left, VPos::Center),
            up: false,
        }));
    }
    if !label.is_empty() {
        let x = xt + (TICK_LEN + TICK_GAP + max_tick_w(ticks) + LABEL_GAP) as i32;
        items.push(Item::Text(TextItem {
            text: label.to_string(),
            at: (x, (bar.y + bar.height / 2) as i32),
            size: LABEL_FONT,
            color: INK,
            anchor: (HPos::Center, VPos::Top),
            up: true,
        }));
    }
    if scale.limits.any_nonfinite {
        let sw = Rect {
            x: bar.x,
            y: bar.y + bar.height + 4,
            width: bar.width,
            height: 10,
        };
        items.push(Item::Fill {
            rect: sw,
            color: scale.colormap.nan_rgb(),
        });
        items.push(Item::Frame {
            rect: sw,
            color: FRAME,
        });
        items.push(Item::Text(TextItem {
            text: "NaN".into(),
            at: (xt + TICK_GAP as i32, (sw.y + 5) as i32),
            size: TICK_FONT,
            color: INK,
            anchor: (HPos::Left, VPos::Center),
            up: false,
        }));
    }
}

/// Clips the segment `a`–`b` to `r` (Liang–Barsky); `None` when it lies outside.
fn clip(a: (f64, f64), b: (f64, f64), r: Rect) -> Option<((f64, f64), (f64, f64))> {
    let (x0, y0) = (r.x as f64, r.y as f64);
    let (x1, y1) = (x0 + r.width as f64, y0 + r.height as f64);
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

/// A polyline in pixel coordinates, clipped to `r` and split where it leaves it; points that
/// are not finite break it.
fn clipped_lines(points: &[(f64, f64)], r: Rect, color: Rgb, width: u32) -> Vec<Item> {
    let mut out = Vec::new();
    let mut cur: Vec<(i32, i32)> = Vec::new();
    let px = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    let mut flush = |cur: &mut Vec<(i32, i32)>| {
        if cur.len() >= 2 {
            out.push(Item::Line {
                points: std::mem::take(cur),
                color,
                width,
            });
        }
        cur.clear();
    };
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let finite = a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite();
        let Some((ca, cb)) = finite.then(|| clip(a, b, r)).flatten() else {
            flush(&mut cur);
            continue;
        };
        if cur.last() != Some(&px(ca)) {
            flush(&mut cur);
            cur.push(px(ca));
        }
        cur.push(px(cb));
        if cb != b {
            flush(&mut cur);
        }
    }
    flush(&mut cur);
    out
}

fn draw_overlay(items: &mut Vec<Item>, o: &Overlay, mp: &Mapper, map: &Heatmap<'_>) {
    let plot = mp.plot;
    match o {
        Overlay::Outline { x, y, color, label } => {
            let pts = [(x.0, y.0), (x.1, y.0), (x.1, y.1), (x.0, y.1), (x.0, y.0)];
            let px: Vec<(f64, f64)> = pts.iter().map(|&p| mp.map(p)).collect();
            items.extend(clipped_lines(&px, plot, *color, 2));
            if let Some(label) = label {
                let (lx, ly) = (
                    mp.px(x.0).min(mp.px(x.1)).max(plot.x as f64),
                    mp.py(y.0).min(mp.py(y.1)).max(plot.y as f64),
                );
                items.push(Item::Text(TextItem {
                    text: label.clone(),
                    at: (lx as i32 + 5, ly as i32 + 4),
                    size: TICK_FONT,
                    color: *color,
                    anchor: (HPos::Left, VPos::Top),
                    up: false,
                }));
            }
        }
        Overlay::NumberedBox {
            x,
            y,
            half_side,
            number,
            color,
        } => {
            let (cx, cy) = mp.map((*x, *y));
            let half = (mp.px(x + half_side) - mp.px(*x)).abs().max(2.0);
            let pts = [
                (cx - half, cy - half),
                (cx + half, cy - half),
                (cx + half, cy + half),
                (cx - half, cy + half),
                (cx - half, cy - half),
            ];
            items.extend(clipped_lines(&pts, plot, *color, 2));
            // The number centred above the box, or below it where it would leave the plot.
            let above = cy - half - 2.0 - text_h(PANEL_TITLE_FONT) as f64 >= plot.y as f64;
            let (ty, v) = if above {
                (cy - half - 2.0, VPos::Bottom)
            } else {
                (cy + half + 2.0, VPos::Top)
            };
            items.push(Item::Text(TextItem {
                text: number.to_string(),
                at: (cx as i32, ty as i32),
                size: PANEL_TITLE_FONT,
                color: *color,
                anchor: (HPos::Center, v),
                up: false,
            }));
        }
        Overlay::Text {
            x,
            y,
            text,
            color,
            boxed,
        } => {
            let (tx, ty) = mp.map((*x, *y));
            if *boxed {
                items.push(Item::Fill {
                    rect: Rect {
                        x: (tx as usize).saturating_sub(3),
                        y: (ty as usize).saturating_sub(2),
                        width: text_w(text, TICK_FONT) + 6,
                        height: text_h(TICK_FONT) + 4,
                    },
                    color: WHITE,
                });
            }
            items.push(Item::Text(TextItem {
                text: text.clone(),
                at: (tx as i32, ty as i32),
                size: TICK_FONT,
                color: *color,
                anchor: (HPos::Left, VPos::Top),
                up: false,
            }));
        }
        Overlay::Polyline { points, color } => {
            let px: Vec<(f64, f64)> = points.iter().map(|&p| mp.map(p)).collect();
            items.extend(clipped_lines(&px, plot, *color, LINE_WIDTH));
        }
        Overlay::Contours { levels, color } => {
            for &level in levels {
                for line in contour_paths(map, level) {
                    let px: Vec<(f64, f64)> = line.into_iter().map(|p| mp.map(p)).collect();
                    items.extend(clipped_lines(&px, plot, *color, 1));
                }
            }
        }
    }
}

/// A line panel's grid, series and legend (axes and frame are drawn by the caller).
fn draw_line_panel(
    items: &mut Vec<Item>,
    lp: &LinePanel,
    limits: &AxisLimits,
    m: &Measured<'_, '_>,
    plot: Rect,
) {
    let (x0, y0) = (plot.x as i32, plot.y as i32);
    for t in &m.x_ticks {
        let x = x0 + (t.pos.floor() as i32).clamp(0, plot.width as i32 - 1);
        items.push(Item::Line {
            points: vec![(x, y0), (x, y0 + plot.height as i32 - 1)],
            color: GRID,
            width: 1,
        });
    }
    for t in &m.y_ticks {
        let y = y0 + (t.pos.floor() as i32).clamp(0, plot.height as i32 - 1);
        items.push(Item::Line {
            points: vec![(x0, y), (x0 + plot.width as i32 - 1, y)],
            color: GRID,
            width: 1,
        });
    }
    let mp = Mapper {
        plot,
        x: (limits.xlo, limits.xhi),
        y: (limits.ylo, limits.yhi),
        y_up: true,
    };
    for (k, s) in lp.plot.series.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let pts: Vec<(f64, f64)> =
            s.x.iter()
                .zip(&s.y)
                .map(|(&x, &y)| {
                    if x.is_finite() && y.is_finite() {
                        mp.map((x, limits.y_axis_value(y)))
                    } else {
                        (f64::NAN, f64::NAN)
                    }
                })
                .collect();
        items.extend(clipped_lines(&pts, plot, color, LINE_WIDTH));
        let inside = |p: &(f64, f64)| {
            p.0 >= plot.x as f64
                && p.0 <= (plot.x + plot.width) as f64
                && p.1 >= plot.y as f64
                && p.1 <= (plot.y + plot.height) as f64
        };
        if pts.iter().filter(|p| p.0.is_finite()).count() <= MARKER_MAX_POINTS {
            for p in pts.iter().filter(|p| p.0.is_finite() && inside(p)) {
                items.push(Item::Dot {
                    at: (p.0.round() as i32, p.1.round() as i32),
                    radius: 3,
                    color,
                });
            }
        }
    }
    // The legend, inside the chosen corner.
    let names: Vec<String> = lp
        .plot
        .series
        .iter()
        .map(|s| fit(&s.name, LEGEND_FONT, plot.width / 2))
        .collect();
    if names.is_empty() {
        return;
    }
    let row_h = text_h(LEGEND_FONT) + 4;
    let sample = 22;
    let w = 6
        + sample
        + 6
        + names
            .iter()
            .map(|n| text_w(n, LEGEND_FONT))
            .max()
            .unwrap_or(0)
        + 6;
    let h = names.len() * row_h + 6;
    let (lx, ly) = match lp.legend {
        Corner::TopRight => (plot.x + plot.width.saturating_sub(w + 6), plot.y + 6),
        Corner::TopLeft => (plot.x + 6, plot.y + 6),
        Corner::BottomRight => (
            plot.x + plot.width.saturating_sub(w + 6),
            plot.y + plot.height.saturating_sub(h + 6),
        ),
        Corner::BottomLeft => (plot.x + 6, plot.y + plot.height.saturating_sub(h + 6)),
    };
    let rect = Rect {
        x: lx,
        y: ly,
        width: w,
        height: h,
    };
    items.push(Item::Fill { rect, color: WHITE });
    items.push(Item::Frame {
        rect,
        color: [160, 160, 160],
    });
    for (k, name) in names.iter().enumerate() {
        let cy = (ly + 3 + k * row_h + row_h / 2) as i32;
        let color = PALETTE[k % PALETTE.len()];
        let sx = (lx + 6) as i32;
        items.push(Item::Line {
            points: vec![(sx, cy), (sx + sample as i32, cy)],
            color,
            width: LINE_WIDTH,
        });
        items.push(Item::Text(TextItem {
            text: name.clone(),
            at: (sx + sample as i32 + 6, cy),
            size: LEGEND_FONT,
            color: INK,
            anchor: (HPos::Left, VPos::Center),
            up: false,
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::{Axis, Series};
    use ndarray::Array2;

    fn decode(png: &[u8]) -> image::RgbImage {
        image::load_from_memory(png).unwrap().to_rgb8()
    }

    /// A 20 x 40 ramp along x on x in [0, 2] m, y in [0, 1] m (row 0 at the bottom).
    fn ramp() -> Array2<f64> {
        Array2::from_shape_fn((20, 40), |(_, j)| j as f64 / 39.0)
    }

    fn map<'a>(data: &'a Array2<f64>, title: &str) -> Heatmap<'a> {
        Heatmap::new(data.view())
            .title(title)
            .x_axis(Axis::new("x (m)", 0.0, 2.0))
            .y_axis(Axis::new("y (m)", 0.0, 1.0))
            .origin(Origin::Lower)
            .colorbar_label("v")
    }

    #[test]
    fn png_decodes_to_the_layout_size() {
        let d = ramp();
        let fig = Composite::new("ramp: ν, λ, µ, |ΔW|, m², 90°")
            .row(PanelRow::new("row").panel(map(&d, "a")));
        let l = fig.layout().unwrap();
        let img = decode(&fig.to_png_bytes().unwrap());
        assert_eq!(
            (img.width() as usize, img.height() as usize),
            (l.width, l.height)
        );
        // The 2 m x 1 m map is drawn twice as wide as high.
        let p = l.panels[0][0].plot;
        assert_eq!(
            (p.width, p.height),
            (DEFAULT_PANEL_SIZE, DEFAULT_PANEL_SIZE / 2)
        );
    }

    #[test]
    fn heatmap_pixels_carry_the_colour_map() {
        // Constant halves: 0 on the left, 1 on the right, fixed range 0..1.
        let d = Array2::from_shape_fn((10, 10), |(_, j)| if j < 5 { 0.0 } else { 1.0 });
        let h = map(&d, "halves")
            .x_axis(Axis::new("x", 0.0, 1.0))
            .range(ColorRange::Fixed { min: 0.0, max: 1.0 });
        let fig = Composite::new("t").row(PanelRow::new("").panel(h));
        let l = fig.layout().unwrap();
        let img = fig.to_rgb().unwrap();
        let p = l.panels[0][0].plot;
        let (yc, q) = (p.y + p.height / 2, p.width / 4);
        assert_eq!(img.pixel(p.x + q, yc), Colormap::Viridis.rgb(0.0));
        assert_eq!(img.pixel(p.x + 3 * q, yc), Colormap::Viridis.rgb(1.0));
        // The own colour bar: top is the last colour, bottom the first.
        let b = l.panels[0][0].colorbar.unwrap();
        assert_eq!(
            img.pixel(b.x + b.width / 2, b.y),
            Colormap::Viridis.rgb(1.0)
        );
        assert_eq!(
            img.pixel(b.x + b.width / 2, b.y + b.height - 1),
            Colormap::Viridis.rgb(0.0)
        );
    }

    #[test]
    fn nan_cells_are_drawn_in_the_nan_colour() {
        let mut d = Array2::from_elem((8, 8), 1.0);
        d[[0, 0]] = f64::NAN;
        let fig = Composite::new("nan")
            .row(PanelRow::new("").panel(map(&d, "").x_axis(Axis::new("x", 0.0, 1.0))));
        let l = fig.layout().unwrap();
        let img = fig.to_rgb().unwrap();
        let p = l.panels[0][0].plot;
        // Row 0 is at the bottom (lower origin): the NaN cell is the bottom-left corner.
        assert_eq!(
            img.pixel(p.x + 2, p.y + p.height - 3),
            Colormap::Viridis.nan_rgb()
        );
    }

    #[test]
    fn a_shared_fixed_range_gives_equal_colours_for_equal_values() {
        let a = Array2::from_shape_fn((10, 10), |(_, j)| if j < 5 { 0.25 } else { 0.5 });
        let b = Array2::from_shape_fn((10, 10), |(_, j)| if j < 5 { 0.25 } else { 4.0 });
        let fig = Composite::new("shared")
            .colorbar(SharedColorbar::new(
                "v",
                Colormap::CoolWarm,
                Scale::Linear,
                ColorRange::Fixed {
                    min: -1.0,
                    max: 1.0,
                },
            ))
            .row(
                PanelRow::new("")
                    .panel(HeatmapPanel::new(map(&a, "a")).colorbar(ColorbarPlace::Shared(0)))
                    .panel(HeatmapPanel::new(map(&b, "b")).colorbar(ColorbarPlace::Shared(0))),
            );
        let l = fig.layout().unwrap();
        let img = fig.to_rgb().unwrap();
        let (pa, pb) = (l.panels[0][0].plot, l.panels[0][1].plot);
        let left = |p: Rect| img.pixel(p.x + p.width / 4, p.y + p.height / 2);
        let right = |p: Rect| img.pixel(p.x + 3 * p.width / 4, p.y + p.height / 2);
        assert_eq!(left(pa), left(pb));
        assert_eq!(left(pa), Colormap::CoolWarm.rgb(0.625));
        // 4.0 is clamped to the top colour.
        assert_eq!(right(pb), Colormap::CoolWarm.rgb(1.0));
        assert_eq!(right(pa), Colormap::CoolWarm.rgb(0.75));
        assert!(l.colorbars[0].is_some());
        assert!(l.panels[0][0].colorbar.is_none());
    }

    #[test]
    fn a_shared_auto_range_is_the_union() {
        let mut a = Array2::from_elem((4, 4), 1.0);
        a[[0, 0]] = 2.0;
        let mut b = Array2::from_elem((4, 4), 3.0);
        b[[0, 0]] = 2.0;
        let fig = Composite::new("union")
            .colorbar(SharedColorbar::new(
                "v",
                Colormap::Gray,
                Scale::Linear,
                ColorRange::Auto,
            ))
            .row(
                PanelRow::new("").panel(
                    HeatmapPanel::new(map(&a, "a").x_axis(Axis::new("x", 0.0, 1.0)))
                        .colorbar(ColorbarPlace::Shared(0)),
                ),
            )
            .row(
                PanelRow::new("").panel(
                    HeatmapPanel::new(map(&b, "b").x_axis(Axis::new("x", 0.0, 1.0)))
                        .colorbar(ColorbarPlace::Shared(0)),
                ),
            );
        let l = fig.layout().unwrap();
        let img = fig.to_rgb().unwrap();
        let p = l.panels[0][0].plot;
        assert_eq!(img.pixel(p.x + p.width / 2, p.y + p.height / 2), [0, 0, 0]);
        let p = l.panels[1][0].plot;
        assert_eq!(
            img.pixel(p.x + p.width / 2, p.y + p.height / 2),
            [255, 255, 255]
        );
        // The bar spans both rows.
        let bar = l.colorbars[0].unwrap();
        assert_eq!(bar.y, l.panels[0][0].plot.y);
        assert_eq!(bar.y + bar.height, p.y + p.height);
    }

    #[test]
    fn equal_ranges_give_equal_pixel_aspect() {
        let (a, b) = (ramp(), Array2::from_elem((7, 90), 0.5));
        let c = Array2::from_elem((30, 30), 0.5);
        let fig = Composite::new("aspect")
            .row(
                PanelRow::new("")
                    .panel(map(&a, "20x40"))
                    .panel(map(&b, "7x90"))
                    .panel(map(&c, "square").y_axis(Axis::new("y", -1.0, 1.0))),
            )
            .row(
                PanelRow::new("")
                    .size(300)
                    .panel(HeatmapPanel::new(map(&c, "fixed")).aspect(Aspect::Fixed(1.5))),
            );
        let l = fig.layout().unwrap();
        let r: Vec<Rect> = l.panels.iter().flatten().map(|p| p.plot).collect();
        // Same 2 m x 1 m ranges, different sample counts: same size.
        assert_eq!((r[0].width, r[0].height), (r[1].width, r[1].height));
        assert_eq!(r[0].width, 2 * r[0].height);
        assert_eq!(r[2].width, r[2].height);
        assert_eq!((r[3].width, r[3].height), (300, 200));
        // Panels of a row share the plot top.
        assert!(r[..3].iter().all(|p| p.y == r[0].y));
    }

    #[test]
    fn marching_squares_traces_a_circle() {
        let (n, c, radius) = (41, 20.0, 12.5);
        let d = Array2::from_shape_fn((n, n), |(i, j)| {
            ((i as f64 - c).powi(2) + (j as f64 - c).powi(2)).sqrt()
        });
        let lines = contour_lines(d.view(), radius);
        assert_eq!(lines.len(), 1, "one closed line");
        let line = &lines[0];
        assert_eq!(line.first(), line.last(), "closed");
        assert!(line.len() > 60, "{} points", line.len());
        for &(x, y) in line {
            let r = ((x - c).powi(2) + (y - c).powi(2)).sqrt();
            assert!((r - radius).abs() < 0.1, "point ({x}, {y}) at radius {r}");
        }
        // A level outside the data gives nothing; NaN cells are skipped.
        assert!(contour_lines(d.view(), 100.0).is_empty());
        let mut holes = d.clone();
        holes[[20, 32]] = f64::NAN;
        let open = contour_lines(holes.view(), radius);
        assert!(!open.is_empty() && open.iter().all(|l| l.first() != l.last()));
    }

    #[test]
    fn marching_squares_resolves_saddles() {
        // A checker of 2 x 2: one saddle cell; two separate segments.
        let d = ndarray::arr2(&[[1.0, 0.0], [0.0, 1.0]]);
        let lines = contour_lines(d.view(), 0.5);
        assert_eq!(lines.len(), 2);
        assert!(lines.iter().all(|l| l.len() == 2));
    }

    #[test]
    fn base64_matches_the_rfc_vectors() {
        for (s, want) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(s.as_bytes()), want);
        }
    }

    #[test]
    fn svg_has_vector_text_and_one_image_per_heatmap() {
        let (a, c) = (ramp(), Array2::from_elem((30, 30), 0.5));
        let title = "WDF W(x, ν) at λ = 4 cm";
        let line = LinePlot::new("profile")
            .x_label("x (m)")
            .y_label("I")
            .series(Series::new(
                "z = 0.5 m",
                vec![0.0, 1.0, 2.0],
                vec![1.0, 0.5, 0.2],
            ));
        let fig = Composite::new(title)
            .row(
                PanelRow::new("RSD")
                    .panel(HeatmapPanel::new(map(&a, "a")).overlay(Overlay::Contours {
                        levels: vec![0.5],
                        color: WHITE,
                    }))
                    .panel(map(&c, "b"))
                    .panel(
                        HeatmapPanel::new(map(&a, "contours only"))
                            .without_raster()
                            .overlay(Overlay::Contours {
                                levels: vec![0.25, 0.75],
                                color: INK,
                            }),
                    ),
            )
            .row(PanelRow::new("").panel(LinePanel::new(line.log_y(2.0))));
        let svg = fig.to_svg().unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..80]);
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains(title));
        assert_eq!(svg.matches("<image").count(), 2);
        assert!(svg.matches("data:image/png;base64,").count() == 2);
        // Far smaller than one element per cell would be.
        assert!(svg.len() < 400_000, "{} bytes", svg.len());
    }

    /// `s` drawn at 24 px on a 60 x 40 white raster.
    fn glyph_pixels(s: &str) -> Vec<u8> {
        let mut buf = vec![255u8; 3 * 60 * 40];
        let item = TextItem {
            text: s.into(),
            at: (4, 4),
            size: 24.0,
            color: INK,
            anchor: (HPos::Left, VPos::Top),
            up: false,
        };
        draw_text_rgb(&mut buf, (60, 40), &item);
        buf
    }

    #[test]
    fn the_font_draws_symbols() {
        ensure_font().unwrap();
        // Each symbol the labels use is drawn (ink on the raster) and is not the font's
        // missing-glyph box (what a private-use character gets).
        let missing = glyph_pixels("\u{E000}");
        for s in ["ν", "λ", "µ", "Δ", "²", "°", "⁻", "×", "−", "|"] {
            let px = glyph_pixels(s);
            assert!(px.iter().any(|&v| v < 200), "{s} draws nothing");
            assert_ne!(px, missing, "{s} is the missing-glyph box");
        }
        assert_eq!(tick_text("1e-3"), "10⁻³");
        assert_eq!(tick_text("-0.5"), "−0.5");
        assert_eq!(axis_text("ν (cycles/m)", 3), "ν (cycles/m) [×10³]");
    }

    #[test]
    fn errors_are_results() {
        let empty = Array2::<f64>::zeros((0, 3));
        let nan = Array2::from_elem((3, 3), f64::NAN);
        let ok = Array2::from_elem((3, 3), 1.0);
        let one = |p: Panel<'_>| Composite::new("e").row(PanelRow::new("").panel(p)).layout();
        assert!(matches!(
            one(Heatmap::new(empty.view()).into()),
            Err(RenderError::Empty { .. })
        ));
        assert!(matches!(
            one(Heatmap::new(nan.view()).into()),
            Err(RenderError::NoFiniteData { .. })
        ));
        assert!(matches!(
            one(Heatmap::new(ok.view())
                .x_axis(Axis::new("x", 1.0, 1.0))
                .into()),
            Err(RenderError::InvalidAxis { .. })
        ));
        assert!(matches!(
            one(Heatmap::new(ok.view())
                .range(ColorRange::Fixed { min: 2.0, max: 1.0 })
                .into()),
            Err(RenderError::InvalidRange { .. })
        ));
        assert!(matches!(
            one(HeatmapPanel::new(Heatmap::new(ok.view()))
                .aspect(Aspect::Fixed(f64::NAN))
                .into()),
            Err(RenderError::InvalidOption { .. })
        ));
        assert!(matches!(
            one(HeatmapPanel::new(Heatmap::new(ok.view()))
                .colorbar(ColorbarPlace::Shared(3))
                .into()),
            Err(RenderError::InvalidOption { .. })
        ));
        assert!(matches!(
            one(LinePlot::new("none").into()),
            Err(RenderError::NoSeries { .. })
        ));
        assert!(matches!(
            Composite::new("no panels").layout(),
            Err(RenderError::Empty { .. })
        ));
        // Nothing is written on error.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.png");
        let bad = Composite::new("bad").row(PanelRow::new("").panel(Heatmap::new(nan.view())));
        assert!(bad.write_png(&path).is_err());
        assert!(bad.write_svg(dir.path().join("bad.svg")).is_err());
        assert!(!path.exists());
    }
}
