//! PNG figures: perceptual colour maps, labelled axes with units, colour bars.
//!
//! Two figure kinds, both drawn into an 8-bit RGB raster with an embedded 5x7 bitmap font (no
//! font files, no plotting library):
//!
//! - [`Heatmap`]: a 2D array with a title, x/y axes in physical units with 1-2-5 ticks, and a
//!   colour bar with its own ticks and label. Colour maps ([`Colormap`]): viridis (sequential,
//!   perceptual), Moreland's cool-warm (diverging, perceptual, centred on 0 with symmetric limits)
//!   and grey; scales ([`Scale`]): linear or log with a floor in decades below the maximum; range
//!   ([`ColorRange`]): automatic (finite min..max) or fixed.
//! - [`LinePlot`]: one or more named [`Series`] with a legend, 1-2-5 ticks, light grid lines and
//!   optional log y (intensity projections, PSF profiles).
//!
//! Render with [`render_png`] (atomic write) or [`to_png_bytes`]; [`Figure::layout`] tells where
//! the plot area and colour bar are, in pixels.
//!
//! ## Orientation
//! Data row 0 is drawn at the TOP by default ([`Origin::Upper`], the image convention: the row
//! index grows downward on screen, so with an ascending y axis the y values grow downward too,
//! and a descending `Axis` — `start = y_max` — puts +y up). [`Origin::Lower`] says "data row 0
//! is at `y.start`, draw it at the BOTTOM": the usual choice for physical images stored with y
//! ascending, e.g. centred grids `y_j = c + (j - (n-1)/2)·Δ`. Columns always run left to right,
//! column 0 at `x.start`.
//!
//! ## Sizes
//! Each data cell is drawn square. Arrays whose longer side is at most [`UPSCALE_TARGET`] are
//! enlarged by the largest integer factor that keeps that side <= [`UPSCALE_TARGET`] (so it ends
//! up above `UPSCALE_TARGET / 2` pixels), nearest neighbour; arrays longer than
//! [`MAX_PLOT_SIDE`] are shrunk to that size by area (box) averaging. A side that would end up
//! shorter than [`MIN_PLOT_SIDE`] pixels is stretched to at least that.
//!
//! ## Non-finite data
//! NaN and infinite pixels of otherwise finite data are drawn in the colour map's
//! [`Colormap::nan_rgb`] (magenta for viridis, bright green for cool-warm, red for grey), and a
//! `nan` swatch appears under the colour bar. When shrinking, a screen pixel whose box touches a
//! non-finite sample is drawn in that colour, so missing data is never averaged away. Data with
//! no finite value at all is an error ([`RenderError::NoFiniteData`]).
//!
//! ## Text
//! ASCII 32..=126 in a 5x7 font at integer scale 2. Greek letters and a few symbols are written
//! as words or ASCII (`ν` → `nu`, `λ` → `lambda`, `µ` → `u`, `°` → `deg`, `²` → `^2`); any
//! other character is drawn as `?`. Text that does not fit is cut and ends in `...`.
//! Tick labels of very large or small values share a power of ten, appended to the axis label as
//! `[x1e-3]`: a tick reading `2` then means `2e-3` in the label's unit.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ndarray::{Array2, ArrayView2};
use nlos_core::Grid1;

/// Arrays whose longer side is at most this (pixels) are enlarged by an integer factor.
pub const UPSCALE_TARGET: usize = 800;
/// Arrays whose longer side exceeds this are box-averaged down to this many pixels.
pub const MAX_PLOT_SIDE: usize = 1000;
/// No side of a heatmap's plot area is shorter than this (pixels).
pub const MIN_PLOT_SIDE: usize = 200;
/// Width of a line plot's plot area (pixels).
pub const LINE_PLOT_WIDTH: usize = 720;
/// Height of a line plot's plot area (pixels).
pub const LINE_PLOT_HEIGHT: usize = 440;
/// Largest number of decades a log scale may span.
pub const MAX_LOG_DECADES: f64 = 300.0;

/// Widest canvas (pixels): a longer title is cut rather than widening the figure further.
const MAX_CANVAS_WIDTH: usize = 4000;
const GLYPH_W: usize = 5;
const GLYPH_H: usize = 7;
/// Horizontal advance of one character (font pixels): glyph plus one column of spacing.
const ADVANCE: usize = GLYPH_W + 1;
/// Integer scale of all text.
const FONT_SCALE: usize = 2;
const TEXT_H: usize = GLYPH_H * FONT_SCALE;
const PAD: usize = 16;
const TICK_LEN: usize = 6;
const TICK_GAP: usize = 4;
const LABEL_GAP: usize = 10;
const TITLE_GAP: usize = 16;
const CBAR_GAP: usize = 28;
const CBAR_W: usize = 24;
/// Line plots: series line half-width (pixels).
const LINE_HALF_WIDTH: f64 = 1.0;
/// Line plots: series with at most this many points also get a marker at each point.
const MARKER_MAX_POINTS: usize = 40;
const MARKER_RADIUS: f64 = 2.5;
const LEGEND_ROW: usize = 22;
const LEGEND_SAMPLE: usize = 28;
/// Legend rows at most; further series are summarised as "+N more".
const MAX_LEGEND_ROWS: usize = 24;

const WHITE: [u8; 3] = [255, 255, 255];
const INK: [u8; 3] = [20, 20, 20];
const FRAME: [u8; 3] = [40, 40, 40];
const GRID: [u8; 3] = [226, 226, 226];

/// Series colours: the Okabe-Ito palette (distinguishable with common colour-vision
/// deficiencies), yellow last because it is faint on white.
const PALETTE: [[u8; 3]; 8] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [230, 159, 0],
    [86, 180, 233],
    [0, 0, 0],
    [240, 228, 66],
];

/// Everything that can go wrong building or writing a figure.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The data array has no elements.
    #[error("{what} is empty (shape {shape}); nothing to draw")]
    Empty {
        /// Which data, e.g. "heatmap `WDF` data".
        what: String,
        /// The shape found, e.g. "0x5 (ny x nx)".
        shape: String,
    },
    /// Every value is NaN or infinite.
    #[error("all {count} values of {what} are non-finite (NaN or infinite); nothing to draw")]
    NoFiniteData {
        /// Which data.
        what: String,
        /// How many values there are.
        count: usize,
    },
    /// A log scale was asked for but no finite value is positive.
    #[error("{what}: log scale needs positive values, but no finite value is > 0")]
    NoPositiveData {
        /// Which data.
        what: String,
    },
    /// A fixed range is not finite, is empty or (log scale) not positive.
    #[error("{what} [{min}, {max}] is invalid: {reason}")]
    InvalidRange {
        /// Which range, e.g. "colour range".
        what: &'static str,
        /// Lower limit given.
        min: f64,
        /// Upper limit given.
        max: f64,
        /// What a valid range is.
        reason: &'static str,
    },
    /// An axis extent is not finite or has zero length.
    #[error("axis `{label}`: start {start} and stop {stop} must be finite and differ")]
    InvalidAxis {
        /// The axis label.
        label: String,
        /// Data-extent start given.
        start: f64,
        /// Data-extent stop given.
        stop: f64,
    },
    /// An option is out of its valid range or does not combine with another.
    #[error("invalid option {name} = {value}; valid: {valid}")]
    InvalidOption {
        /// The option.
        name: &'static str,
        /// The value given.
        value: String,
        /// What is accepted.
        valid: &'static str,
    },
    /// A series' x and y have different lengths.
    #[error("series `{name}`: x has {x_len} values but y has {y_len}; they must match")]
    SeriesLength {
        /// The series name.
        name: String,
        /// Number of x values.
        x_len: usize,
        /// Number of y values.
        y_len: usize,
    },
    /// A series has no points.
    #[error("series `{name}` has no points")]
    EmptySeries {
        /// The series name.
        name: String,
    },
    /// A line plot has no series.
    #[error("line plot `{title}` has no series; add at least one")]
    NoSeries {
        /// The plot title.
        title: String,
    },
    /// The PNG encoder failed.
    #[error("cannot encode PNG: {0}")]
    Png(#[from] png::EncodingError),
    /// Writing the file failed (the target, if it existed, is unchanged).
    #[error("{}: cannot write PNG: {source}", path.display())]
    Io {
        /// The target file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// A colour map from a normalised value `t` in [0, 1] to 8-bit sRGB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Colormap {
    /// Matplotlib's viridis (256 entries): perceptually uniform, lightness rising from dark
    /// blue-purple to yellow; for non-negative data such as intensities.
    #[default]
    Viridis,
    /// Moreland's cool-warm diverging map (blue - light grey - red), built by interpolation in
    /// his CIELAB-based Msh space so both halves have matching lightness; for signed data such
    /// as WDFs. Heatmaps centre it on 0 with symmetric limits.
    CoolWarm,
    /// Linear grey, black to white.
    Gray,
}

impl Colormap {
    /// Whether this is a diverging map (limits forced symmetric about 0).
    pub fn is_diverging(self) -> bool {
        matches!(self, Colormap::CoolWarm)
    }

    /// The colour at `t` (clamped to [0, 1]; NaN gives [`Colormap::nan_rgb`]).
    ///
    /// Viridis and grey index 256 entries (`round(255 t)`); cool-warm indexes 513 entries
    /// (`round(512 t)`), so `t = 0.5` hits its exact centre colour.
    pub fn rgb(self, t: f64) -> [u8; 3] {
        if t.is_nan() {
            return self.nan_rgb();
        }
        let t = t.clamp(0.0, 1.0);
        match self {
            Colormap::Viridis => VIRIDIS[(t * 255.0).round() as usize],
            Colormap::Gray => {
                let g = (t * 255.0).round() as u8;
                [g, g, g]
            }
            Colormap::CoolWarm => {
                let table = coolwarm_table();
                table[(t * (COOLWARM_N - 1) as f64).round() as usize]
            }
        }
    }

    /// The colour of non-finite pixels: one that does not occur in the map.
    pub fn nan_rgb(self) -> [u8; 3] {
        match self {
            Colormap::Viridis => [255, 0, 255],
            Colormap::CoolWarm => [0, 200, 0],
            Colormap::Gray => [255, 0, 0],
        }
    }

    /// The colour value 0 gets on a diverging map, and the middle of the others: `rgb(0.5)`.
    pub fn center_rgb(self) -> [u8; 3] {
        self.rgb(0.5)
    }
}

/// How values map to colour (heatmaps) or to the y axis (line plots).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Scale {
    /// Linear in the value.
    #[default]
    Linear,
    /// Linear in `log10(value)`, spanning `decades` (in (0, [`MAX_LOG_DECADES`]]) below the
    /// maximum when the range is automatic; values <= 0 or below the floor get the floor.
    Log {
        /// Floor, in decades below the maximum.
        decades: f64,
    },
}

/// Which values span the colour map.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ColorRange {
    /// Finite min..max of the data (sequential maps), `±max|v|` (diverging maps), or
    /// `max / 10^decades .. max` (log scale). A constant image gets a range around its value.
    #[default]
    Auto,
    /// Given limits, in the data's unit: `min < max`, both finite (and `> 0` for a log scale,
    /// which then ignores `decades`). Diverging maps use `±max(|min|, |max|)`. Values outside
    /// are clamped to the end colours.
    Fixed {
        /// Value drawn with the first colour.
        min: f64,
        /// Value drawn with the last colour.
        max: f64,
    },
}

/// Where data row 0 of a heatmap is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Origin {
    /// Row 0 at the top (image convention); the y axis reads `y.start` at the top.
    #[default]
    Upper,
    /// Row 0 at the bottom; the y axis reads `y.start` at the bottom (physical +y up when the
    /// y axis ascends).
    Lower,
}

/// One axis of a heatmap: its label (with unit) and the data extent it spans.
///
/// `start` and `stop` are the outer edges of the first and last data cell along the axis, in
/// the caller's unit (m, cycles/m, s, ...): with cell centres `c_0 .. c_{n-1}` and spacing `Δ`,
/// `start = c_0 - Δ/2`, `stop = c_{n-1} + Δ/2` (see [`Axis::from_centers`]). `start > stop` is
/// allowed (a descending axis).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Label with unit, e.g. `"x (m)"`, `"nu (cycles/m)"`.
    pub label: String,
    /// Coordinate of the outer edge of cell 0.
    pub start: f64,
    /// Coordinate of the outer edge of cell n-1.
    pub stop: f64,
    /// Only whole-number ticks (index axes).
    pub integer_ticks: bool,
}

impl Axis {
    /// An axis spanning the data extent `start..stop` (outer cell edges).
    pub fn new(label: impl Into<String>, start: f64, stop: f64) -> Self {
        Axis {
            label: label.into(),
            start,
            stop,
            integer_ticks: false,
        }
    }

    /// An axis for `n` cells whose centres run evenly from `first` to `last`; the extent is
    /// widened by half a cell at each end. For `n = 1` the extent is `first ± 0.5`.
    pub fn from_centers(label: impl Into<String>, first: f64, last: f64, n: usize) -> Self {
        let half = if n >= 2 {
            (last - first) / (n - 1) as f64 / 2.0
        } else {
            0.5
        };
        Axis::new(label, first - half, last + half)
    }

    /// The axis of a core grid (m): cell centres `grid.coord(j)`, extent `n·Δ`.
    pub fn from_grid(label: impl Into<String>, grid: &Grid1) -> Self {
        let half = grid.spacing() / 2.0;
        Axis::new(
            label,
            grid.coord(0) - half,
            grid.coord(grid.len() - 1) + half,
        )
    }

    /// An axis in array indices: cell `j` is centred on `j`, ticks fall on whole indices.
    pub fn index(label: impl Into<String>, n: usize) -> Self {
        Axis {
            integer_ticks: true,
            ..Axis::new(label, -0.5, n as f64 - 0.5)
        }
    }
}

/// A heatmap figure of a 2D array of shape `(ny, nx)` (x on the last axis).
#[derive(Debug, Clone)]
pub struct Heatmap<'a> {
    /// The values; NaN/infinite entries are drawn in [`Colormap::nan_rgb`].
    pub data: ArrayView2<'a, f64>,
    /// Title drawn above the plot.
    pub title: String,
    /// The horizontal axis (array columns, left to right).
    pub x: Axis,
    /// The vertical axis (array rows, placed by `origin`).
    pub y: Axis,
    /// Where row 0 is drawn.
    pub origin: Origin,
    /// The colour map.
    pub colormap: Colormap,
    /// Linear or log colour scale.
    pub scale: Scale,
    /// Which values span the colour map.
    pub range: ColorRange,
    /// Label of the colour bar, with unit (e.g. `"W (a.u.)"`).
    pub colorbar_label: String,
}

impl<'a> Heatmap<'a> {
    /// A heatmap with index axes (`column`, `row`), row 0 at the top, viridis, linear scale and
    /// automatic range; set the rest with the builder methods.
    pub fn new(data: ArrayView2<'a, f64>) -> Self {
        let (ny, nx) = data.dim();
        Heatmap {
            data,
            title: String::new(),
            x: Axis::index("column", nx),
            y: Axis::index("row", ny),
            origin: Origin::Upper,
            colormap: Colormap::Viridis,
            scale: Scale::Linear,
            range: ColorRange::Auto,
            colorbar_label: String::new(),
        }
    }

    /// Sets the title.
    #[must_use]
    pub fn title(mut self, title: impl Into<String>) -> Self {
        self.title = title.into();
        self
    }

    /// Sets the x axis (columns).
    #[must_use]
    pub fn x_axis(mut self, axis: Axis) -> Self {
        self.x = axis;
        self
    }

    /// Sets the y axis (rows).
    #[must_use]
    pub fn y_axis(mut self, axis: Axis) -> Self {
        self.y = axis;
        self
    }

    /// Sets where row 0 is drawn.
    #[must_use]
    pub fn origin(mut self, origin: Origin) -> Self {
        self.origin = origin;
        self
    }

    /// Sets the colour map.
    #[must_use]
    pub fn colormap(mut self, colormap: Colormap) -> Self {
        self.colormap = colormap;
        self
    }

    /// Sets the colour scale.
    #[must_use]
    pub fn scale(mut self, scale: Scale) -> Self {
        self.scale = scale;
        self
    }

    /// Sets the colour range.
    #[must_use]
    pub fn range(mut self, range: ColorRange) -> Self {
        self.range = range;
        self
    }

    /// Sets the colour bar label.
    #[must_use]
    pub fn colorbar_label(mut self, label: impl Into<String>) -> Self {
        self.colorbar_label = label.into();
        self
    }
}

/// One named curve of a [`LinePlot`]. Points with a non-finite x or y break the line.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Abscissae, in the x label's unit.
    pub x: Vec<f64>,
    /// Ordinates, in the y label's unit.
    pub y: Vec<f64>,
}

impl Series {
    /// A series from its points.
    pub fn new(name: impl Into<String>, x: impl Into<Vec<f64>>, y: impl Into<Vec<f64>>) -> Self {
        Series {
            name: name.into(),
            x: x.into(),
            y: y.into(),
        }
    }
}

/// A line plot of one or more named series with a legend.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinePlot {
    /// Title drawn above the plot.
    pub title: String,
    /// x label with unit.
    pub x_label: String,
    /// y label with unit.
    pub y_label: String,
    /// The curves, drawn in order with the Okabe-Ito palette.
    pub series: Vec<Series>,
    /// Linear or log y. On a log axis values <= 0 or below the floor are drawn at the floor.
    pub y_scale: Scale,
    /// Fixed x limits (`min < max`), else the finite data extent.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y limits (`min < max`, `> 0` for log), else the data extent plus a 5 % margin
    /// (linear) or whole decades (log).
    pub y_range: Option<(f64, f64)>,
}

impl LinePlot {
    /// An empty plot with a title; add series with [`LinePlot::series`].
    pub fn new(title: impl Into<String>) -> Self {
        LinePlot {
            title: title.into(),
            ..LinePlot::default()
        }
    }

    /// Sets the x label.
    #[must_use]
    pub fn x_label(mut self, label: impl Into<String>) -> Self {
        self.x_label = label.into();
        self
    }

    /// Sets the y label.
    #[must_use]
    pub fn y_label(mut self, label: impl Into<String>) -> Self {
        self.y_label = label.into();
        self
    }

    /// Adds a series.
    #[must_use]
    pub fn series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Uses a log y axis with a floor `decades` below the maximum.
    #[must_use]
    pub fn log_y(mut self, decades: f64) -> Self {
        self.y_scale = Scale::Log { decades };
        self
    }

    /// Fixes the x limits.
    #[must_use]
    pub fn x_range(mut self, min: f64, max: f64) -> Self {
        self.x_range = Some((min, max));
        self
    }

    /// Fixes the y limits.
    #[must_use]
    pub fn y_range(mut self, min: f64, max: f64) -> Self {
        self.y_range = Some((min, max));
        self
    }
}

/// A figure to render.
#[derive(Debug, Clone)]
pub enum Figure<'a> {
    /// A 2D map with a colour bar.
    Heatmap(Heatmap<'a>),
    /// Curves with a legend.
    Line(LinePlot),
}

impl<'a> From<Heatmap<'a>> for Figure<'a> {
    fn from(h: Heatmap<'a>) -> Self {
        Figure::Heatmap(h)
    }
}

impl From<LinePlot> for Figure<'_> {
    fn from(p: LinePlot) -> Self {
        Figure::Line(p)
    }
}

/// A pixel rectangle; `x`, `y` is the top-left pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    /// Left column (pixels).
    pub x: usize,
    /// Top row (pixels).
    pub y: usize,
    /// Width (pixels).
    pub width: usize,
    /// Height (pixels).
    pub height: usize,
}

/// Where things are in a rendered figure (pixels, origin top-left).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FigureLayout {
    /// Canvas width.
    pub width: usize,
    /// Canvas height.
    pub height: usize,
    /// The data area, inside its 1-pixel frame. For a heatmap enlarged by nearest neighbour,
    /// plot pixel `(i, r)` (column, row from the top of this rect) shows data column
    /// `floor((i + 0.5)·nx / width)` and row `floor((r + 0.5)·ny / height)` (upper origin) or
    /// `ny - 1 -` that (lower origin).
    pub plot: Rect,
    /// The colour bar's gradient, inside its frame (heatmaps): bar row `r` (from the top) shows
    /// the normalised value `t = 1 - (r + 0.5) / height`.
    pub colorbar: Option<Rect>,
    /// The legend box (line plots).
    pub legend: Option<Rect>,
    /// The band holding the title.
    pub title: Rect,
}

/// An 8-bit RGB raster, row-major, 3 bytes per pixel, row 0 at the top.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width (pixels).
    pub width: usize,
    /// Height (pixels).
    pub height: usize,
    /// `3 · width · height` bytes.
    pub pixels: Vec<u8>,
}

impl RgbImage {
    /// The colour at column `x`, row `y` (panics out of bounds, like indexing).
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) out of bounds"
        );
        let i = 3 * (y * self.width + x);
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }
}

impl Figure<'_> {
    /// Validates the figure and computes where everything goes, without drawing.
    pub fn layout(&self) -> Result<FigureLayout, RenderError> {
        match self {
            Figure::Heatmap(h) => Ok(plan_heatmap(h)?.layout),
            Figure::Line(p) => Ok(plan_line(p)?.layout),
        }
    }

    /// Draws the figure into an RGB raster.
    pub fn to_rgb(&self) -> Result<RgbImage, RenderError> {
        let canvas = match self {
            Figure::Heatmap(h) => draw_heatmap(h, &plan_heatmap(h)?),
            Figure::Line(p) => draw_line(p, &plan_line(p)?),
        };
        Ok(RgbImage {
            width: canvas.w,
            height: canvas.h,
            pixels: canvas.px,
        })
    }
}

/// Encodes the figure as an 8-bit RGB PNG in memory.
pub fn to_png_bytes(figure: &Figure<'_>) -> Result<Vec<u8>, RenderError> {
    let img = figure.to_rgb()?;
    let mut out = Vec::new();
    {
        // The canvas is at most MAX_CANVAS_WIDTH wide and a few thousand pixels high.
        let mut encoder = png::Encoder::new(&mut out, img.width as u32, img.height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&img.pixels)?;
        writer.finish()?;
    }
    Ok(out)
}

/// Renders the figure to an 8-bit RGB PNG at `path`, replacing it atomically (temp file in the
/// same directory, then rename). On any error — bad data included — nothing is created and an
/// existing file is left untouched.
pub fn render_png(figure: &Figure<'_>, path: impl AsRef<Path>) -> Result<(), RenderError> {
    let path = path.as_ref();
    let bytes = to_png_bytes(figure)?;
    crate::io::npy::write_atomic(path, &bytes).map_err(|source| RenderError::Io {
        path: path.into(),
        source,
    })
}

// ---------------------------------------------------------------------------------------------
// Planning: validate, pick limits, ticks and layout. Drawing comes after, from the plan.

/// A tick: its offset along the axis from the rect's start (pixels, continuous) and its label.
#[derive(Debug, Clone)]
struct TickMark {
    pos: f64,
    label: String,
}

/// Tick values in axis space (log10 for log axes), their labels and the shared power of ten.
#[derive(Debug, Clone)]
struct TickSet {
    values: Vec<f64>,
    labels: Vec<String>,
    exponent: i32,
}

#[derive(Debug)]
struct HeatmapPlan {
    layout: FigureLayout,
    title: String,
    x_label: String,
    y_label: String,
    cb_label: String,
    x_ticks: Vec<TickMark>,
    y_ticks: Vec<TickMark>,
    cb_ticks: Vec<TickMark>,
    /// Colour limits in mapped space (log10 of the value for a log scale).
    lo: f64,
    hi: f64,
    log: bool,
    any_nonfinite: bool,
    /// Left edge of the rotated y label.
    y_label_x: usize,
    /// Left edge of the rotated colour bar label.
    cb_label_x: usize,
}

#[derive(Debug)]
struct LinePlan {
    layout: FigureLayout,
    title: String,
    x_label: String,
    y_label: String,
    names: Vec<String>,
    x_ticks: Vec<TickMark>,
    y_ticks: Vec<TickMark>,
    xlo: f64,
    xhi: f64,
    /// y limits in axis space (log10 for log y).
    ylo: f64,
    yhi: f64,
    log: bool,
    y_label_x: usize,
}

fn check_axis(axis: &Axis) -> Result<(), RenderError> {
    if !axis.start.is_finite()
        || !axis.stop.is_finite()
        || axis.start == axis.stop
        || !(axis.stop - axis.start).is_finite()
    {
        return Err(RenderError::InvalidAxis {
            label: axis.label.clone(),
            start: axis.start,
            stop: axis.stop,
        });
    }
    Ok(())
}

fn check_decades(scale: Scale) -> Result<Option<f64>, RenderError> {
    match scale {
        Scale::Linear => Ok(None),
        Scale::Log { decades } => {
            if decades.is_finite() && decades > 0.0 && decades <= MAX_LOG_DECADES {
                Ok(Some(decades))
            } else {
                Err(RenderError::InvalidOption {
                    name: "log scale decades",
                    value: decades.to_string(),
                    valid: "finite, in (0, 300]",
                })
            }
        }
    }
}

/// A range around a constant value: the value sits in the middle.
fn widen(v: f64) -> (f64, f64) {
    if v == 0.0 {
        (-1.0, 1.0)
    } else {
        let d = v.abs() / 2.0;
        (v - d, v + d)
    }
}

fn check_range(what: &'static str, min: f64, max: f64, log: bool) -> Result<(), RenderError> {
    let reason = if !min.is_finite() || !max.is_finite() || min >= max {
        Some("needs finite min < max")
    } else if log && min <= 0.0 {
        Some("a log scale needs 0 < min < max")
    } else if !(max - min).is_finite() {
        Some("its width overflows f64")
    } else {
        None
    };
    match reason {
        Some(reason) => Err(RenderError::InvalidRange {
            what,
            min,
            max,
            reason,
        }),
        None => Ok(()),
    }
}

/// Plot-area size (W, H) for an `ny x nx` array; see the module docs.
fn plot_size(nx: usize, ny: usize) -> (usize, usize) {
    let long = nx.max(ny);
    let (w, h) = if long <= UPSCALE_TARGET {
        let k = UPSCALE_TARGET / long;
        (nx * k, ny * k)
    } else if long <= MAX_PLOT_SIDE {
        (nx, ny)
    } else {
        let f = MAX_PLOT_SIDE as f64 / long as f64;
        (
            ((nx as f64 * f).round() as usize).max(1),
            ((ny as f64 * f).round() as usize).max(1),
        )
    };
    let stretch = |size: usize, n: usize| {
        if size >= MIN_PLOT_SIDE {
            size
        } else if n <= MIN_PLOT_SIDE {
            // Keep an integer factor so every cell gets the same number of pixels.
            n * MIN_PLOT_SIDE.div_ceil(n)
        } else {
            MIN_PLOT_SIDE
        }
    };
    (stretch(w, nx), stretch(h, ny))
}

fn data_name(kind: &str, title: &str) -> String {
    if title.is_empty() {
        format!("{kind} data")
    } else {
        format!("{kind} `{title}` data")
    }
}

fn plan_heatmap(h: &Heatmap<'_>) -> Result<HeatmapPlan, RenderError> {
    let (ny, nx) = h.data.dim();
    let what = data_name("heatmap", &h.title);
    if nx == 0 || ny == 0 {
        return Err(RenderError::Empty {
            what,
            shape: format!("{ny}x{nx} (ny x nx)"),
        });
    }
    check_axis(&h.x)?;
    check_axis(&h.y)?;
    let decades = check_decades(h.scale)?;
    if decades.is_some() && h.colormap.is_diverging() {
        return Err(RenderError::InvalidOption {
            name: "scale",
            value: "log with a diverging colour map".into(),
            valid: "a linear scale for diverging maps (they show signed data), or a \
                    sequential map with a log scale",
        });
    }

    let (mut min, mut max, mut max_abs, mut max_pos) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0.0);
    let mut finite = 0usize;
    for &v in h.data.iter() {
        if v.is_finite() {
            finite += 1;
            min = min.min(v);
            max = max.max(v);
            max_abs = f64::max(max_abs, v.abs());
            if v > max_pos {
                max_pos = v;
            }
        }
    }
    if finite == 0 {
        return Err(RenderError::NoFiniteData {
            what,
            count: nx * ny,
        });
    }

    let (lo, hi) = match (decades, h.range) {
        (None, ColorRange::Auto) if h.colormap.is_diverging() => {
            if max_abs == 0.0 {
                (-1.0, 1.0)
            } else {
                (-max_abs, max_abs)
            }
        }
        (None, ColorRange::Auto) => {
            if min < max {
                (min, max)
            } else {
                widen(min)
            }
        }
        (None, ColorRange::Fixed { min, max }) => {
            check_range("colour range", min, max, false)?;
            if h.colormap.is_diverging() {
                let m = min.abs().max(max.abs());
                (-m, m)
            } else {
                (min, max)
            }
        }
        (Some(decades), ColorRange::Auto) => {
            if max_pos <= 0.0 {
                return Err(RenderError::NoPositiveData { what });
            }
            let top = max_pos.log10();
            (top - decades, top)
        }
        (Some(_), ColorRange::Fixed { min, max }) => {
            check_range("colour range", min, max, true)?;
            (min.log10(), max.log10())
        }
    };
    if !(hi - lo).is_finite() {
        return Err(RenderError::InvalidRange {
            what: "colour range",
            min: lo,
            max: hi,
            reason: "its width overflows f64",
        });
    }

    let (w, hh) = plot_size(nx, ny);
    let axis_set = |a: &Axis, len: usize, horizontal: bool| {
        let min_step = if a.integer_ticks { 1.0 } else { 0.0 };
        choose_linear(
            a.start.min(a.stop),
            a.start.max(a.stop),
            len,
            horizontal,
            min_step,
        )
    };
    let x_set = axis_set(&h.x, w, true);
    let y_set = axis_set(&h.y, hh, false);
    let cb_set = if decades.is_some() {
        choose_log(lo, hi, hh, false)
    } else {
        choose_linear(lo, hi, hh, false, 0.0)
    };
    let along = |set: &TickSet, axis: &Axis, len: usize, flip: bool| -> Vec<TickMark> {
        marks(set, |v| {
            let f = (v - axis.start) / (axis.stop - axis.start);
            (if flip { 1.0 - f } else { f }) * len as f64
        })
    };
    let x_ticks = along(&x_set, &h.x, w, false);
    let y_ticks = along(&y_set, &h.y, hh, h.origin == Origin::Lower);
    let cb_ticks = marks(&cb_set, |v| (1.0 - (v - lo) / (hi - lo)) * hh as f64);

    let ytick_w = max_width(&y_ticks);
    let cbtick_w = max_width(&cb_ticks);
    let left = PAD + TEXT_H + LABEL_GAP + ytick_w + TICK_GAP + TICK_LEN + 1;
    let top = PAD + TEXT_H + TITLE_GAP;
    let bottom = 1 + TICK_LEN + TICK_GAP + TEXT_H + LABEL_GAP + TEXT_H + PAD;
    let right =
        1 + CBAR_GAP + 1 + CBAR_W + 1 + TICK_LEN + TICK_GAP + cbtick_w + LABEL_GAP + TEXT_H + PAD;
    let content_w = left + w + right;
    let title = ascii_text(&h.title);
    let (width, ox) = canvas_width(content_w, &title);
    let plot = Rect {
        x: ox + left,
        y: top,
        width: w,
        height: hh,
    };
    let colorbar = Rect {
        x: plot.x + w + 1 + CBAR_GAP + 1,
        y: top,
        width: CBAR_W,
        height: hh,
    };
    let layout = FigureLayout {
        width,
        height: top + hh + bottom,
        plot,
        colorbar: Some(colorbar),
        legend: None,
        title: Rect {
            x: 0,
            y: PAD,
            width,
            height: TEXT_H,
        },
    };
    Ok(HeatmapPlan {
        title: fit(&title, width - 2 * PAD),
        x_label: fit(&axis_label(&h.x.label, x_set.exponent), w + 2 * CBAR_GAP),
        y_label: fit(&axis_label(&h.y.label, y_set.exponent), hh),
        cb_label: fit(&axis_label(&h.colorbar_label, cb_set.exponent), hh),
        x_ticks,
        y_ticks,
        cb_ticks,
        lo,
        hi,
        log: decades.is_some(),
        any_nonfinite: finite < nx * ny,
        y_label_x: ox + PAD,
        cb_label_x: colorbar.x + CBAR_W + 1 + TICK_LEN + TICK_GAP + cbtick_w + LABEL_GAP,
        layout,
    })
}

fn plan_line(p: &LinePlot) -> Result<LinePlan, RenderError> {
    if p.series.is_empty() {
        return Err(RenderError::NoSeries {
            title: p.title.clone(),
        });
    }
    for s in &p.series {
        if s.x.len() != s.y.len() {
            return Err(RenderError::SeriesLength {
                name: s.name.clone(),
                x_len: s.x.len(),
                y_len: s.y.len(),
            });
        }
        if s.x.is_empty() {
            return Err(RenderError::EmptySeries {
                name: s.name.clone(),
            });
        }
    }
    let decades = check_decades(p.y_scale)?;
    let what = data_name("line plot", &p.title);

    let (mut xmin, mut xmax) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut pmin, mut pmax) = (f64::INFINITY, 0.0f64);
    let mut finite = 0usize;
    let mut total = 0usize;
    for s in &p.series {
        for (&x, &y) in s.x.iter().zip(&s.y) {
            total += 1;
            if x.is_finite() && y.is_finite() {
                finite += 1;
                xmin = xmin.min(x);
                xmax = xmax.max(x);
                ymin = ymin.min(y);
                ymax = ymax.max(y);
                if y > 0.0 {
                    pmin = pmin.min(y);
                    pmax = pmax.max(y);
                }
            }
        }
    }
    if finite == 0 {
        return Err(RenderError::NoFiniteData { what, count: total });
    }

    let (xlo, xhi) = match p.x_range {
        Some((a, b)) => {
            check_range("x range", a, b, false)?;
            (a, b)
        }
        None if xmin < xmax => (xmin, xmax),
        None => widen(xmin),
    };
    let (ylo, yhi) = match (decades, p.y_range) {
        (None, Some((a, b))) => {
            check_range("y range", a, b, false)?;
            (a, b)
        }
        (None, None) if ymin < ymax => {
            let m = 0.05 * (ymax - ymin);
            (ymin - m, ymax + m)
        }
        (None, None) => widen(ymin),
        (Some(_), Some((a, b))) => {
            check_range("y range", a, b, true)?;
            (a.log10(), b.log10())
        }
        (Some(decades), None) => {
            if pmax <= 0.0 {
                return Err(RenderError::NoPositiveData { what });
            }
            let hi = pmax.log10();
            let lo = pmin.log10().max(hi - decades);
            // Whole decades read best; stay within the floor.
            let (lo_r, hi_r) = (lo.floor().max(hi - decades), hi.ceil());
            if hi_r > lo_r {
                (lo_r, hi_r)
            } else {
                (lo_r - 0.5, hi_r + 0.5)
            }
        }
    };
    for (what, lo, hi) in [("x range", xlo, xhi), ("y range", ylo, yhi)] {
        if !(hi - lo).is_finite() {
            return Err(RenderError::InvalidRange {
                what,
                min: lo,
                max: hi,
                reason: "its width overflows f64",
            });
        }
    }

    let (w, hh) = (LINE_PLOT_WIDTH, LINE_PLOT_HEIGHT);
    let x_set = choose_linear(xlo, xhi, w, true, 0.0);
    let y_set = if decades.is_some() {
        choose_log(ylo, yhi, hh, false)
    } else {
        choose_linear(ylo, yhi, hh, false, 0.0)
    };
    let x_ticks = marks(&x_set, |v| (v - xlo) / (xhi - xlo) * w as f64);
    let y_ticks = marks(&y_set, |v| (1.0 - (v - ylo) / (yhi - ylo)) * hh as f64);

    let mut names: Vec<String> = p
        .series
        .iter()
        .take(MAX_LEGEND_ROWS)
        .map(|s| fit(&ascii_text(&s.name), 400))
        .collect();
    if p.series.len() > MAX_LEGEND_ROWS {
        // The last row says how many are not listed (drawn without a line sample).
        names[MAX_LEGEND_ROWS - 1] = format!("+{} more", p.series.len() - MAX_LEGEND_ROWS + 1);
    }
    let name_w = names.iter().map(|n| text_width(n)).max().unwrap_or(0);
    let legend_w = 8 + LEGEND_SAMPLE + 8 + name_w + 8;
    let legend_h = names.len() * LEGEND_ROW + 8;

    let ytick_w = max_width(&y_ticks);
    let left = PAD + TEXT_H + LABEL_GAP + ytick_w + TICK_GAP + TICK_LEN + 1;
    let top = PAD + TEXT_H + TITLE_GAP;
    let bottom = 1 + TICK_LEN + TICK_GAP + TEXT_H + LABEL_GAP + TEXT_H + PAD;
    let right = 1 + 20 + legend_w + PAD;
    let content_w = left + w + right;
    let title = ascii_text(&p.title);
    let (width, ox) = canvas_width(content_w, &title);
    let plot = Rect {
        x: ox + left,
        y: top,
        width: w,
        height: hh,
    };
    let legend = Rect {
        x: plot.x + w + 1 + 20,
        y: top,
        width: legend_w,
        height: legend_h,
    };
    let layout = FigureLayout {
        width,
        height: (top + hh + bottom).max(top + legend_h + PAD),
        plot,
        colorbar: None,
        legend: Some(legend),
        title: Rect {
            x: 0,
            y: PAD,
            width,
            height: TEXT_H,
        },
    };
    Ok(LinePlan {
        title: fit(&title, width - 2 * PAD),
        x_label: fit(&axis_label(&p.x_label, x_set.exponent), w),
        y_label: fit(&axis_label(&p.y_label, y_set.exponent), hh),
        names,
        x_ticks,
        y_ticks,
        xlo,
        xhi,
        ylo,
        yhi,
        log: decades.is_some(),
        y_label_x: ox + PAD,
        layout,
    })
}

/// Canvas width for `content_w` pixels of content and a title, and the content's left offset.
fn canvas_width(content_w: usize, title: &str) -> (usize, usize) {
    let width = content_w
        .max(text_width(title) + 2 * PAD)
        .min(MAX_CANVAS_WIDTH.max(content_w));
    (width, (width - content_w) / 2)
}

fn marks(set: &TickSet, pos: impl Fn(f64) -> f64) -> Vec<TickMark> {
    set.values
        .iter()
        .zip(&set.labels)
        .map(|(&v, l)| TickMark {
            pos: pos(v),
            label: l.clone(),
        })
        .collect()
}

fn max_width(ticks: &[TickMark]) -> usize {
    ticks
        .iter()
        .map(|t| text_width(&t.label))
        .max()
        .unwrap_or(0)
}

fn axis_label(label: &str, exponent: i32) -> String {
    let label = ascii_text(label);
    if exponent == 0 {
        label
    } else if label.is_empty() {
        format!("[x1e{exponent}]")
    } else {
        format!("{label} [x1e{exponent}]")
    }
}

// ---------------------------------------------------------------------------------------------
// Ticks.

/// `m · 10^k` with `m` in {1, 2, 5}: the smallest such step >= `raw` (> 0).
fn nice_step(raw: f64) -> (f64, i32) {
    let mut k = raw.log10().floor() as i32;
    let m = raw / 10f64.powi(k);
    let m = if m <= 1.0 + 1e-9 {
        1.0
    } else if m <= 2.0 + 1e-9 {
        2.0
    } else if m <= 5.0 + 1e-9 {
        5.0
    } else {
        k += 1;
        1.0
    };
    (m * 10f64.powi(k), k)
}

/// Ticks at whole multiples of a 1-2-5 step, about `target` intervals over `lo..hi` (lo < hi).
fn linear_ticks(lo: f64, hi: f64, target: usize) -> TickSet {
    let (step, k) = nice_step((hi - lo) / target as f64);
    // The tolerance keeps end points that are multiples of the step despite rounding.
    let i0 = (lo / step - 1e-9).ceil() as i64;
    let i1 = (hi / step + 1e-9).floor() as i64;
    let values: Vec<f64> = (i0..=i1).map(|i| i as f64 * step).collect();
    let m = values
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(if values.is_empty() {
            lo.abs().max(hi.abs())
        } else {
            0.0
        });
    let exponent = if m >= 1e4 || (m > 0.0 && m < 1e-2) {
        3 * (m.log10() / 3.0).floor() as i32
    } else {
        0
    };
    let decimals = (exponent - k).max(0) as usize;
    let scale = 10f64.powi(exponent);
    let labels = values
        .iter()
        .map(|&v| clean_zero(format!("{:.*}", decimals, v / scale)))
        .collect();
    TickSet {
        values,
        labels,
        exponent,
    }
}

/// "-0.00" -> "0.00".
fn clean_zero(s: String) -> String {
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    }
}

fn ticks_fit(set: &TickSet, lo: f64, hi: f64, pixels: usize, horizontal: bool) -> bool {
    let need = if horizontal {
        set.labels.iter().map(|l| text_width(l)).max().unwrap_or(0) + 16
    } else {
        TEXT_H + 12
    } as f64;
    set.values
        .windows(2)
        .all(|w| (w[1] - w[0]).abs() / (hi - lo) * pixels as f64 >= need)
}

/// The densest linear ticks, at least `min_step` apart, whose labels do not crowd each other.
fn choose_linear(lo: f64, hi: f64, pixels: usize, horizontal: bool, min_step: f64) -> TickSet {
    let max_target = (pixels / if horizontal { 48 } else { 36 }).clamp(2, 12);
    for target in (2..=max_target).rev() {
        let set = linear_ticks(lo, hi, target);
        let step_ok = set
            .values
            .windows(2)
            .all(|w| w[1] - w[0] >= min_step * (1.0 - 1e-9));
        if step_ok && ticks_fit(&set, lo, hi, pixels, horizontal) {
            return set;
        }
    }
    linear_ticks(lo, hi, 1)
}

/// Ticks for a log axis over `lo..hi` (log10 units): whole decades (every 1, 2, 5, ... decades)
/// when at least two fall inside, else 1-2-5 values placed at their log10.
fn choose_log(lo: f64, hi: f64, pixels: usize, horizontal: bool) -> TickSet {
    let first = (lo - 1e-9).ceil() as i64;
    let last = (hi + 1e-9).floor() as i64;
    if last > first {
        for step in [1i64, 2, 5, 10, 20, 50, 100] {
            let values: Vec<f64> = (first..=last)
                .filter(|k| k.rem_euclid(step) == 0)
                .map(|k| k as f64)
                .collect();
            let labels = values.iter().map(|&k| format!("1e{k}")).collect();
            let set = TickSet {
                values,
                labels,
                exponent: 0,
            };
            if set.values.len() >= 2 && ticks_fit(&set, lo, hi, pixels, horizontal) {
                return set;
            }
        }
    }
    // Less than two decades: linear ticks in value space, placed logarithmically.
    let (vlo, vhi) = (10f64.powf(lo), 10f64.powf(hi));
    let mut best = None;
    for target in (2..=8).rev() {
        let lin = linear_ticks(vlo, vhi, target);
        let (values, labels) = lin
            .values
            .iter()
            .zip(lin.labels)
            .filter(|(v, _)| **v > 0.0)
            .map(|(v, l)| (v.log10(), l))
            .unzip();
        let set = TickSet {
            values,
            labels,
            exponent: lin.exponent,
        };
        if ticks_fit(&set, lo, hi, pixels, horizontal) {
            best = Some(set);
            break;
        }
    }
    best.unwrap_or(TickSet {
        values: vec![lo, hi],
        labels: vec![format_g(vlo), format_g(vhi)],
        exponent: 0,
    })
}

/// A short label for any value (3 significant digits).
fn format_g(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-2) {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
    }
}

// ---------------------------------------------------------------------------------------------
// Drawing.

fn draw_heatmap(h: &Heatmap<'_>, plan: &HeatmapPlan) -> Canvas {
    let l = &plan.layout;
    let mut c = Canvas::new(l.width, l.height);
    let plot = l.plot;
    let (w, hh) = (plot.width, plot.height);
    let display = resample(h.data, w, hh);
    let span = plan.hi - plan.lo;
    let to_t = |v: f64| {
        if plan.log {
            if v > 0.0 {
                (v.log10() - plan.lo) / span
            } else {
                0.0
            }
        } else {
            (v - plan.lo) / span
        }
    };
    for r in 0..hh {
        let src = if h.origin == Origin::Lower {
            hh - 1 - r
        } else {
            r
        };
        for i in 0..w {
            let v = display[[src, i]];
            let rgb = if v.is_finite() {
                h.colormap.rgb(to_t(v))
            } else {
                h.colormap.nan_rgb()
            };
            c.put((plot.x + i) as i64, (plot.y + r) as i64, rgb);
        }
    }
    c.frame(plot, FRAME);
    draw_x_ticks(&mut c, plot, &plan.x_ticks);
    draw_y_ticks_left(&mut c, plot, &plan.y_ticks);

    let bar = l.colorbar.unwrap_or(plot);
    for r in 0..bar.height {
        let t = 1.0 - (r as f64 + 0.5) / bar.height as f64;
        let rgb = h.colormap.rgb(t);
        c.fill(bar.x as i64, (bar.y + r) as i64, bar.width as i64, 1, rgb);
    }
    c.frame(bar, FRAME);
    draw_y_ticks_right(&mut c, bar, &plan.cb_ticks);
    if plan.any_nonfinite {
        let y = (bar.y + bar.height + 1 + TICK_LEN + TICK_GAP) as i64;
        let sw = Rect {
            x: bar.x,
            y: y as usize,
            width: bar.width,
            height: TEXT_H,
        };
        c.fill(
            sw.x as i64,
            y,
            sw.width as i64,
            sw.height as i64,
            h.colormap.nan_rgb(),
        );
        c.frame(sw, FRAME);
        c.text((bar.x + bar.width + 1 + TICK_GAP * 2) as i64, y, "nan", INK);
    }

    draw_titles(
        &mut c,
        l,
        &plan.title,
        &plan.x_label,
        &plan.y_label,
        plan.y_label_x,
    );
    if !plan.cb_label.is_empty() {
        let y = bar.y + bar.height / 2 + text_width(&plan.cb_label) / 2;
        c.text_up(plan.cb_label_x as i64, y as i64, &plan.cb_label, INK);
    }
    c
}

fn draw_line(p: &LinePlot, plan: &LinePlan) -> Canvas {
    let l = &plan.layout;
    let mut c = Canvas::new(l.width, l.height);
    let plot = l.plot;
    let (w, hh) = (plot.width, plot.height);
    for t in &plan.x_ticks {
        let x = plot.x as i64 + (t.pos.floor() as i64).clamp(0, w as i64 - 1);
        c.fill(x, plot.y as i64, 1, hh as i64, GRID);
    }
    for t in &plan.y_ticks {
        let y = plot.y as i64 + (t.pos.floor() as i64).clamp(0, hh as i64 - 1);
        c.fill(plot.x as i64, y, w as i64, 1, GRID);
    }

    // Screen coordinates inside the plot rect (pixel centres at +0.5).
    let sx = |x: f64| (x - plan.xlo) / (plan.xhi - plan.xlo) * w as f64;
    let sy = |y: f64| {
        let v = if plan.log {
            if y > 0.0 {
                y.log10().max(plan.ylo)
            } else {
                plan.ylo
            }
        } else {
            y
        };
        (1.0 - (v - plan.ylo) / (plan.yhi - plan.ylo)) * hh as f64
    };
    let mut cover = vec![0.0f32; w * hh];
    for (k, s) in p.series.iter().enumerate() {
        cover.iter_mut().for_each(|v| *v = 0.0);
        let pts: Vec<Option<(f64, f64)>> =
            s.x.iter()
                .zip(&s.y)
                .map(|(&x, &y)| (x.is_finite() && y.is_finite()).then(|| (sx(x), sy(y))))
                .collect();
        let markers = pts.iter().flatten().count() <= MARKER_MAX_POINTS;
        for (i, pt) in pts.iter().enumerate() {
            let Some(a) = *pt else { continue };
            let next = pts.get(i + 1).copied().flatten();
            if let Some(b) = next {
                stroke(&mut cover, w, hh, a, b, LINE_HALF_WIDTH);
            }
            let prev = if i > 0 { pts[i - 1] } else { None };
            if markers || (prev.is_none() && next.is_none()) {
                stroke(&mut cover, w, hh, a, a, MARKER_RADIUS);
            }
        }
        let colour = PALETTE[k % PALETTE.len()];
        for r in 0..hh {
            for i in 0..w {
                let a = cover[r * w + i];
                if a > 0.0 {
                    c.blend((plot.x + i) as i64, (plot.y + r) as i64, colour, a as f64);
                }
            }
        }
    }
    c.frame(plot, FRAME);
    draw_x_ticks(&mut c, plot, &plan.x_ticks);
    draw_y_ticks_left(&mut c, plot, &plan.y_ticks);

    if let Some(lg) = l.legend {
        c.fill(
            lg.x as i64,
            lg.y as i64,
            lg.width as i64,
            lg.height as i64,
            WHITE,
        );
        c.frame(lg, FRAME);
        let summarised = p.series.len() > plan.names.len();
        for (k, name) in plan.names.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            let y = lg.y + 4 + k * LEGEND_ROW + (LEGEND_ROW - TEXT_H) / 2;
            let x = lg.x + 8;
            if summarised && k + 1 == plan.names.len() {
                c.text((x + LEGEND_SAMPLE + 8) as i64, y as i64, name, INK);
                continue;
            }
            c.fill(
                x as i64,
                (y + TEXT_H / 2 - 1) as i64,
                LEGEND_SAMPLE as i64,
                3,
                colour,
            );
            c.text((x + LEGEND_SAMPLE + 8) as i64, y as i64, name, INK);
        }
    }
    draw_titles(
        &mut c,
        l,
        &plan.title,
        &plan.x_label,
        &plan.y_label,
        plan.y_label_x,
    );
    c
}

/// Anti-aliased capsule from `a` to `b` (plot-rect pixel coordinates) of half-width `hw`,
/// max-combined into the coverage buffer so overlapping segments do not darken joints.
fn stroke(cover: &mut [f32], w: usize, h: usize, a: (f64, f64), b: (f64, f64), hw: f64) {
    let reach = hw + 1.0;
    let x0 = (a.0.min(b.0) - reach).floor().max(0.0);
    let x1 = (a.0.max(b.0) + reach).ceil().min(w as f64);
    let y0 = (a.1.min(b.1) - reach).floor().max(0.0);
    let y1 = (a.1.max(b.1) + reach).ceil().min(h as f64);
    if x0 >= x1 || y0 >= y1 {
        return;
    }
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    for r in y0 as usize..y1 as usize {
        for i in x0 as usize..x1 as usize {
            let (px, py) = (i as f64 + 0.5, r as f64 + 0.5);
            let t = if len2 > 0.0 {
                (((px - a.0) * dx + (py - a.1) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (qx, qy) = (a.0 + t * dx - px, a.1 + t * dy - py);
            let d = (qx * qx + qy * qy).sqrt();
            let cov = (hw + 0.5 - d).clamp(0.0, 1.0) as f32;
            let cell = &mut cover[r * w + i];
            *cell = cell.max(cov);
        }
    }
}

fn draw_titles(c: &mut Canvas, l: &FigureLayout, title: &str, xl: &str, yl: &str, ylx: usize) {
    let plot = l.plot;
    let tw = text_width(title);
    c.text(
        ((l.width - tw.min(l.width)) / 2) as i64,
        l.title.y as i64,
        title,
        INK,
    );
    let xw = text_width(xl) as i64;
    let y = plot.y + plot.height + 1 + TICK_LEN + TICK_GAP + TEXT_H + LABEL_GAP;
    c.text((plot.x + plot.width / 2) as i64 - xw / 2, y as i64, xl, INK);
    let y_bottom = plot.y + plot.height / 2 + text_width(yl) / 2;
    c.text_up(ylx as i64, y_bottom as i64, yl, INK);
}

fn draw_x_ticks(c: &mut Canvas, plot: Rect, ticks: &[TickMark]) {
    for t in ticks {
        let x = plot.x as i64 + (t.pos.floor() as i64).clamp(0, plot.width as i64 - 1);
        let y = (plot.y + plot.height + 1) as i64;
        c.fill(x, y, 1, TICK_LEN as i64, FRAME);
        let tw = text_width(&t.label) as i64;
        c.text(x - tw / 2, y + (TICK_LEN + TICK_GAP) as i64, &t.label, INK);
    }
}

fn draw_y_ticks_left(c: &mut Canvas, plot: Rect, ticks: &[TickMark]) {
    for t in ticks {
        let y = plot.y as i64 + (t.pos.floor() as i64).clamp(0, plot.height as i64 - 1);
        let x = plot.x as i64 - 1 - TICK_LEN as i64;
        c.fill(x, y, TICK_LEN as i64, 1, FRAME);
        let tw = text_width(&t.label) as i64;
        c.text(
            x - TICK_GAP as i64 - tw,
            y - (TEXT_H / 2) as i64,
            &t.label,
            INK,
        );
    }
}

fn draw_y_ticks_right(c: &mut Canvas, bar: Rect, ticks: &[TickMark]) {
    for t in ticks {
        let y = bar.y as i64 + (t.pos.floor() as i64).clamp(0, bar.height as i64 - 1);
        let x = (bar.x + bar.width + 1) as i64;
        c.fill(x, y, TICK_LEN as i64, 1, FRAME);
        let lx = x + (TICK_LEN + TICK_GAP) as i64;
        c.text(lx, y - (TEXT_H / 2) as i64, &t.label, INK);
    }
}

/// Running sums for box averaging: value sum, finite weight, non-finite weight.
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    sum: f64,
    weight: f64,
    bad: f64,
}

impl Acc {
    fn leaf(v: f64) -> Acc {
        if v.is_finite() {
            Acc {
                sum: v,
                weight: 1.0,
                bad: 0.0,
            }
        } else {
            Acc {
                sum: 0.0,
                weight: 0.0,
                bad: 1.0,
            }
        }
    }

    fn add(&mut self, o: Acc, w: f64) {
        self.sum += w * o.sum;
        self.weight += w * o.weight;
        self.bad += w * o.bad;
    }
}

/// For each output cell along one axis, the input cells it takes and their weights: one cell
/// sampled at the output centre when enlarging (nearest neighbour), the overlapped cells
/// weighted by overlap length when shrinking (box filter).
fn axis_weights(n_in: usize, n_out: usize) -> Vec<Vec<(usize, f64)>> {
    let ratio = n_in as f64 / n_out as f64;
    (0..n_out)
        .map(|i| {
            if n_out >= n_in {
                let j = ((i as f64 + 0.5) * ratio).floor() as usize;
                vec![(j.min(n_in - 1), 1.0)]
            } else {
                let (a, b) = (i as f64 * ratio, (i + 1) as f64 * ratio);
                let (j0, j1) = (a.floor() as usize, (b.ceil() as usize).min(n_in));
                (j0..j1)
                    .filter_map(|j| {
                        let wt = b.min((j + 1) as f64) - a.max(j as f64);
                        (wt > 0.0).then_some((j, wt))
                    })
                    .collect()
            }
        })
        .collect()
}

/// The data resampled to `h x w` display cells (row 0 = data row 0); NaN where a cell touches
/// a non-finite sample. Streams over input rows, so extra memory is O(w·h) whatever the input.
fn resample(data: ArrayView2<'_, f64>, w: usize, h: usize) -> Array2<f64> {
    let (ny, nx) = data.dim();
    let wx = axis_weights(nx, w);
    let wy = axis_weights(ny, h);
    let mut rows_to_out: Vec<Vec<(usize, f64)>> = vec![Vec::new(); ny];
    for (o, list) in wy.iter().enumerate() {
        for &(r, wt) in list {
            rows_to_out[r].push((o, wt));
        }
    }
    let mut acc = vec![Acc::default(); w * h];
    let mut row = vec![Acc::default(); w];
    for (r, outs) in rows_to_out.iter().enumerate() {
        if outs.is_empty() {
            continue;
        }
        let src = data.row(r);
        for (cell, list) in row.iter_mut().zip(&wx) {
            *cell = Acc::default();
            for &(j, wt) in list {
                cell.add(Acc::leaf(src[j]), wt);
            }
        }
        for &(o, wt) in outs {
            for (dst, &cell) in acc[o * w..(o + 1) * w].iter_mut().zip(&row) {
                dst.add(cell, wt);
            }
        }
    }
    let values = acc
        .into_iter()
        .map(|a| {
            if a.bad > 0.0 || a.weight <= 0.0 {
                f64::NAN
            } else {
                a.sum / a.weight
            }
        })
        .collect();
    Array2::from_shape_vec((h, w), values).expect("h*w accumulators were allocated")
}

// ---------------------------------------------------------------------------------------------
// Raster, font and text.

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Canvas {
        Canvas {
            w,
            h,
            px: vec![255; 3 * w * h],
        }
    }

    fn index(&self, x: i64, y: i64) -> Option<usize> {
        (x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h)
            .then(|| 3 * (y as usize * self.w + x as usize))
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if let Some(i) = self.index(x, y) {
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Alpha-blends `c` with coverage `a` in [0, 1] over the pixel (in sRGB values: lines
    /// are thin, so the gamma error is invisible).
    fn blend(&mut self, x: i64, y: i64, c: [u8; 3], a: f64) {
        if let Some(i) = self.index(x, y) {
            for (dst, &ck) in self.px[i..i + 3].iter_mut().zip(&c) {
                let old = *dst as f64;
                *dst = (old + a * (ck as f64 - old)).round() as u8;
            }
        }
    }

    fn fill(&mut self, x: i64, y: i64, w: i64, h: i64, c: [u8; 3]) {
        for yy in y.max(0)..(y + h).min(self.h as i64) {
            for xx in x.max(0)..(x + w).min(self.w as i64) {
                self.put(xx, yy, c);
            }
        }
    }

    /// A 1-pixel frame just outside `r`.
    fn frame(&mut self, r: Rect, c: [u8; 3]) {
        let (x, y, w, h) = (r.x as i64, r.y as i64, r.width as i64, r.height as i64);
        self.fill(x - 1, y - 1, w + 2, 1, c);
        self.fill(x - 1, y + h, w + 2, 1, c);
        self.fill(x - 1, y, 1, h, c);
        self.fill(x + w, y, 1, h, c);
    }

    /// ASCII text with its top-left corner at (x, y).
    fn text(&mut self, x: i64, y: i64, s: &str, c: [u8; 3]) {
        let sc = FONT_SCALE as i64;
        for (k, ch) in s.chars().enumerate() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..GLYPH_W {
                    if bits >> (GLYPH_W - 1 - col) & 1 == 1 {
                        let gx = x + ((k * ADVANCE + col) as i64) * sc;
                        self.fill(gx, y + row as i64 * sc, sc, sc, c);
                    }
                }
            }
        }
    }

    /// ASCII text rotated a quarter turn counter-clockwise (reading bottom to top), its glyph
    /// tops at column `x` and its start at row `y_bottom`.
    fn text_up(&mut self, x: i64, y_bottom: i64, s: &str, c: [u8; 3]) {
        let sc = FONT_SCALE as i64;
        for (k, ch) in s.chars().enumerate() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..GLYPH_W {
                    if bits >> (GLYPH_W - 1 - col) & 1 == 1 {
                        let along = ((k * ADVANCE + col + 1) as i64) * sc;
                        self.fill(x + row as i64 * sc, y_bottom - along + 1, sc, sc, c);
                    }
                }
            }
        }
    }
}

fn glyph(ch: char) -> &'static [u8; GLYPH_H] {
    let code = ch as usize;
    if (32..=126).contains(&code) {
        &GLYPHS[code - 32]
    } else {
        &GLYPHS[b'?' as usize - 32]
    }
}

/// Width of ASCII text in pixels.
fn text_width(s: &str) -> usize {
    let n = s.chars().count();
    if n == 0 {
        0
    } else {
        (n * ADVANCE - 1) * FONT_SCALE
    }
}

/// Cuts `s` to at most `max_px` pixels, ending in "..." when cut.
fn fit(s: &str, max_px: usize) -> String {
    if text_width(s) <= max_px {
        return s.to_string();
    }
    let room = max_px / (ADVANCE * FONT_SCALE);
    if room <= 3 {
        return String::new();
    }
    let mut out: String = s.chars().take(room - 3).collect();
    out.push_str("...");
    out
}

/// The text in the font's ASCII: Greek letters as words, a few symbols as ASCII, others `?`.
fn ascii_text(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        let word = match ch {
            ' '..='~' => {
                out.push(ch);
                continue;
            }
            '\t' | '\n' | '\r' => " ",
            'α' => "alpha",
            'β' => "beta",
            'γ' => "gamma",
            'Γ' => "Gamma",
            'δ' => "delta",
            'Δ' => "Delta",
            'ε' => "epsilon",
            'θ' => "theta",
            'Θ' => "Theta",
            'κ' => "kappa",
            'λ' => "lambda",
            'Λ' => "Lambda",
            'μ' => "mu",
            'ν' => "nu",
            'π' => "pi",
            'ρ' => "rho",
            'σ' => "sigma",
            'Σ' => "Sigma",
            'τ' => "tau",
            'φ' | 'ϕ' => "phi",
            'Φ' => "Phi",
            'χ' => "chi",
            'ψ' => "psi",
            'Ψ' => "Psi",
            'ω' => "omega",
            'Ω' => "Omega",
            'µ' => "u",
            '°' => "deg",
            '²' => "^2",
            '³' => "^3",
            '·' | '×' => "x",
            '−' | '–' | '—' => "-",
            '±' => "+/-",
            _ => "?",
        };
        out.push_str(word);
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Colour tables.

/// Entries of the cool-warm table: odd, so `t = 0.5` has an entry of its own.
const COOLWARM_N: usize = 513;

/// Moreland's cool-warm map, sampled once: "Diverging Color Maps for Scientific
/// Visualization" (K. Moreland, ISVC 2009), interpolating between sRGB (59, 76, 192) and
/// (180, 4, 38) in his Msh space through an unsaturated midpoint of magnitude 88.
fn coolwarm_table() -> &'static [[u8; 3]; COOLWARM_N] {
    static TABLE: OnceLock<[[u8; 3]; COOLWARM_N]> = OnceLock::new();
    TABLE.get_or_init(|| {
        let cool = lab_to_msh(srgb_to_lab([59, 76, 192]));
        let warm = lab_to_msh(srgb_to_lab([180, 4, 38]));
        std::array::from_fn(|i| {
            let t = i as f64 / (COOLWARM_N - 1) as f64;
            lab_to_srgb(msh_to_lab(msh_interpolate(cool, warm, t)))
        })
    })
}

/// CIE D65 reference white (XYZ, Y = 1).
const WHITE_D65: [f64; 3] = [0.95047, 1.0, 1.08883];

fn srgb_to_lab(c: [u8; 3]) -> [f64; 3] {
    let lin = c.map(|v| {
        let v = v as f64 / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    });
    let x = 0.4124564 * lin[0] + 0.3575761 * lin[1] + 0.1804375 * lin[2];
    let y = 0.2126729 * lin[0] + 0.7151522 * lin[1] + 0.0721750 * lin[2];
    let z = 0.0193339 * lin[0] + 0.1191920 * lin[1] + 0.9503041 * lin[2];
    let f = |t: f64| {
        if t > (6.0f64 / 29.0).powi(3) {
            t.cbrt()
        } else {
            t / (3.0 * (6.0f64 / 29.0).powi(2)) + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (
        f(x / WHITE_D65[0]),
        f(y / WHITE_D65[1]),
        f(z / WHITE_D65[2]),
    );
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

fn lab_to_srgb(lab: [f64; 3]) -> [u8; 3] {
    let fy = (lab[0] + 16.0) / 116.0;
    let fx = fy + lab[1] / 500.0;
    let fz = fy - lab[2] / 200.0;
    let finv = |t: f64| {
        if t > 6.0 / 29.0 {
            t * t * t
        } else {
            3.0 * (6.0f64 / 29.0).powi(2) * (t - 4.0 / 29.0)
        }
    };
    let (x, y, z) = (
        WHITE_D65[0] * finv(fx),
        WHITE_D65[1] * finv(fy),
        WHITE_D65[2] * finv(fz),
    );
    let lin = [
        3.2404542 * x - 1.5371385 * y - 0.4985314 * z,
        -0.9692660 * x + 1.8760108 * y + 0.0415560 * z,
        0.0556434 * x - 0.2040259 * y + 1.0572252 * z,
    ];
    lin.map(|v| {
        let v = v.clamp(0.0, 1.0);
        let s = if v <= 0.0031308 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    })
}

fn lab_to_msh(lab: [f64; 3]) -> [f64; 3] {
    let m = (lab[0] * lab[0] + lab[1] * lab[1] + lab[2] * lab[2]).sqrt();
    [m, (lab[0] / m).acos(), lab[2].atan2(lab[1])]
}

fn msh_to_lab(msh: [f64; 3]) -> [f64; 3] {
    let [m, s, h] = msh;
    [m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin()]
}

/// Moreland's hue spin for an unsaturated end, so the hue does not jump at the white point.
fn adjust_hue(msh: [f64; 3], m_unsat: f64) -> f64 {
    let [m, s, h] = msh;
    if m >= m_unsat {
        return h;
    }
    let spin = s * (m_unsat * m_unsat - m * m).sqrt() / (m * s.sin());
    if h > -std::f64::consts::FRAC_PI_3 {
        h + spin
    } else {
        h - spin
    }
}

fn msh_interpolate(c1: [f64; 3], c2: [f64; 3], t: f64) -> [f64; 3] {
    let (mut a, mut b, mut t) = (c1, c2, t);
    if a[1] > 0.05 && b[1] > 0.05 && (a[2] - b[2]).abs() > std::f64::consts::FRAC_PI_3 {
        // Distinct saturated ends: pass through a neutral midpoint.
        let mid = a[0].max(b[0]).max(88.0);
        if t < 0.5 {
            b = [mid, 0.0, 0.0];
            t *= 2.0;
        } else {
            a = [mid, 0.0, 0.0];
            t = 2.0 * t - 1.0;
        }
    }
    if a[1] < 0.05 && b[1] > 0.05 {
        a[2] = adjust_hue(b, a[0]);
    } else if b[1] < 0.05 && a[1] > 0.05 {
        b[2] = adjust_hue(a, b[0]);
    }
    [0, 1, 2].map(|k| (1.0 - t) * a[k] + t * b[k])
}

/// Matplotlib's viridis (van der Walt & Smith, CC0), its 256 entries rounded to 8-bit sRGB.
#[rustfmt::skip]
const VIRIDIS: [[u8; 3]; 256] = [
    [68, 1, 84], [68, 2, 86], [69, 4, 87], [69, 5, 89], [70, 7, 90], [70, 8, 92],
    [70, 10, 93], [70, 11, 94], [71, 13, 96], [71, 14, 97], [71, 16, 99], [71, 17, 100],
    [71, 19, 101], [72, 20, 103], [72, 22, 104], [72, 23, 105], [72, 24, 106], [72, 26, 108],
    [72, 27, 109], [72, 28, 110], [72, 29, 111], [72, 31, 112], [72, 32, 113], [72, 33, 115],
    [72, 35, 116], [72, 36, 117], [72, 37, 118], [72, 38, 119], [72, 40, 120], [72, 41, 121],
    [71, 42, 122], [71, 44, 122], [71, 45, 123], [71, 46, 124], [71, 47, 125], [70, 48, 126],
    [70, 50, 126], [70, 51, 127], [70, 52, 128], [69, 53, 129], [69, 55, 129], [69, 56, 130],
    [68, 57, 131], [68, 58, 131], [68, 59, 132], [67, 61, 132], [67, 62, 133], [66, 63, 133],
    [66, 64, 134], [66, 65, 134], [65, 66, 135], [65, 68, 135], [64, 69, 136], [64, 70, 136],
    [63, 71, 136], [63, 72, 137], [62, 73, 137], [62, 74, 137], [62, 76, 138], [61, 77, 138],
    [61, 78, 138], [60, 79, 138], [60, 80, 139], [59, 81, 139], [59, 82, 139], [58, 83, 139],
    [58, 84, 140], [57, 85, 140], [57, 86, 140], [56, 88, 140], [56, 89, 140], [55, 90, 140],
    [55, 91, 141], [54, 92, 141], [54, 93, 141], [53, 94, 141], [53, 95, 141], [52, 96, 141],
    [52, 97, 141], [51, 98, 141], [51, 99, 141], [50, 100, 142], [50, 101, 142], [49, 102, 142],
    [49, 103, 142], [49, 104, 142], [48, 105, 142], [48, 106, 142], [47, 107, 142], [47, 108, 142],
    [46, 109, 142], [46, 110, 142], [46, 111, 142], [45, 112, 142], [45, 113, 142], [44, 113, 142],
    [44, 114, 142], [44, 115, 142], [43, 116, 142], [43, 117, 142], [42, 118, 142], [42, 119, 142],
    [42, 120, 142], [41, 121, 142], [41, 122, 142], [41, 123, 142], [40, 124, 142], [40, 125, 142],
    [39, 126, 142], [39, 127, 142], [39, 128, 142], [38, 129, 142], [38, 130, 142], [38, 130, 142],
    [37, 131, 142], [37, 132, 142], [37, 133, 142], [36, 134, 142], [36, 135, 142], [35, 136, 142],
    [35, 137, 142], [35, 138, 141], [34, 139, 141], [34, 140, 141], [34, 141, 141], [33, 142, 141],
    [33, 143, 141], [33, 144, 141], [33, 145, 140], [32, 146, 140], [32, 146, 140], [32, 147, 140],
    [31, 148, 140], [31, 149, 139], [31, 150, 139], [31, 151, 139], [31, 152, 139], [31, 153, 138],
    [31, 154, 138], [30, 155, 138], [30, 156, 137], [30, 157, 137], [31, 158, 137], [31, 159, 136],
    [31, 160, 136], [31, 161, 136], [31, 161, 135], [31, 162, 135], [32, 163, 134], [32, 164, 134],
    [33, 165, 133], [33, 166, 133], [34, 167, 133], [34, 168, 132], [35, 169, 131], [36, 170, 131],
    [37, 171, 130], [37, 172, 130], [38, 173, 129], [39, 173, 129], [40, 174, 128], [41, 175, 127],
    [42, 176, 127], [44, 177, 126], [45, 178, 125], [46, 179, 124], [47, 180, 124], [49, 181, 123],
    [50, 182, 122], [52, 182, 121], [53, 183, 121], [55, 184, 120], [56, 185, 119], [58, 186, 118],
    [59, 187, 117], [61, 188, 116], [63, 188, 115], [64, 189, 114], [66, 190, 113], [68, 191, 112],
    [70, 192, 111], [72, 193, 110], [74, 193, 109], [76, 194, 108], [78, 195, 107], [80, 196, 106],
    [82, 197, 105], [84, 197, 104], [86, 198, 103], [88, 199, 101], [90, 200, 100], [92, 200, 99],
    [94, 201, 98], [96, 202, 96], [99, 203, 95], [101, 203, 94], [103, 204, 92], [105, 205, 91],
    [108, 205, 90], [110, 206, 88], [112, 207, 87], [115, 208, 86], [117, 208, 84], [119, 209, 83],
    [122, 209, 81], [124, 210, 80], [127, 211, 78], [129, 211, 77], [132, 212, 75], [134, 213, 73],
    [137, 213, 72], [139, 214, 70], [142, 214, 69], [144, 215, 67], [147, 215, 65], [149, 216, 64],
    [152, 216, 62], [155, 217, 60], [157, 217, 59], [160, 218, 57], [162, 218, 55], [165, 219, 54],
    [168, 219, 52], [170, 220, 50], [173, 220, 48], [176, 221, 47], [178, 221, 45], [181, 222, 43],
    [184, 222, 41], [186, 222, 40], [189, 223, 38], [192, 223, 37], [194, 223, 35], [197, 224, 33],
    [200, 224, 32], [202, 225, 31], [205, 225, 29], [208, 225, 28], [210, 226, 27], [213, 226, 26],
    [216, 226, 25], [218, 227, 25], [221, 227, 24], [223, 227, 24], [226, 228, 24], [229, 228, 25],
    [231, 228, 25], [234, 229, 26], [236, 229, 27], [239, 229, 28], [241, 229, 29], [244, 230, 30],
    [246, 230, 32], [248, 230, 33], [251, 231, 35], [253, 231, 37],
];

/// The 5x7 glyphs of ASCII 32..=126, one `u8` per row (top row first), bit 4 = leftmost column.
#[rustfmt::skip]
const GLYPHS: [[u8; GLYPH_H]; 95] = [
    [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000], // ' '
    [0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00100], // '!'
    [0b01010, 0b01010, 0b01010, 0b00000, 0b00000, 0b00000, 0b00000], // '"'
    [0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010], // '#'
    [0b00100, 0b01111, 0b10100, 0b01110, 0b00101, 0b11110, 0b00100], // '$'
    [0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011], // '%'
    [0b01100, 0b10010, 0b10100, 0b01000, 0b10101, 0b10010, 0b01101], // '&'
    [0b00100, 0b00100, 0b01000, 0b00000, 0b00000, 0b00000, 0b00000], // '\''
    [0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010], // '('
    [0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000], // ')'
    [0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000], // '*'
    [0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000], // '+'
    [0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000], // ','
    [0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000], // '-'
    [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100], // '.'
    [0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000], // '/'
    [0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110], // '0'
    [0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110], // '1'
    [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111], // '2'
    [0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110], // '3'
    [0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010], // '4'
    [0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110], // '5'
    [0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110], // '6'
    [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000], // '7'
    [0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110], // '8'
    [0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100], // '9'
    [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000], // ':'
    [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b00100, 0b01000], // ';'
    [0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010], // '<'
    [0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000], // '='
    [0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000], // '>'
    [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100], // '?'
    [0b01110, 0b10001, 0b00001, 0b01101, 0b10101, 0b10101, 0b01110], // '@'
    [0b01110, 0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001], // 'A'
    [0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110], // 'B'
    [0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110], // 'C'
    [0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100], // 'D'
    [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111], // 'E'
    [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000], // 'F'
    [0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111], // 'G'
    [0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001], // 'H'
    [0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110], // 'I'
    [0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100], // 'J'
    [0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001], // 'K'
    [0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111], // 'L'
    [0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001], // 'M'
    [0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001], // 'N'
    [0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110], // 'O'
    [0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000], // 'P'
    [0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101], // 'Q'
    [0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001], // 'R'
    [0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110], // 'S'
    [0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100], // 'T'
    [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110], // 'U'
    [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100], // 'V'
    [0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010], // 'W'
    [0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001], // 'X'
    [0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100], // 'Y'
    [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111], // 'Z'
    [0b01110, 0b01000, 0b01000, 0b01000, 0b01000, 0b01000, 0b01110], // '['
    [0b00000, 0b10000, 0b01000, 0b00100, 0b00010, 0b00001, 0b00000], // '\\'
    [0b01110, 0b00010, 0b00010, 0b00010, 0b00010, 0b00010, 0b01110], // ']'
    [0b00100, 0b01010, 0b10001, 0b00000, 0b00000, 0b00000, 0b00000], // '^'
    [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111], // '_'
    [0b01000, 0b00100, 0b00010, 0b00000, 0b00000, 0b00000, 0b00000], // '`'
    [0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111], // 'a'
    [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b11110], // 'b'
    [0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110], // 'c'
    [0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111], // 'd'
    [0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110], // 'e'
    [0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000], // 'f'
    [0b00000, 0b00000, 0b01111, 0b10001, 0b01111, 0b00001, 0b01110], // 'g'
    [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001], // 'h'
    [0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110], // 'i'
    [0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b10010, 0b01100], // 'j'
    [0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010], // 'k'
    [0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110], // 'l'
    [0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10001, 0b10001], // 'm'
    [0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001], // 'n'
    [0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110], // 'o'
    [0b00000, 0b00000, 0b11110, 0b10001, 0b11110, 0b10000, 0b10000], // 'p'
    [0b00000, 0b00000, 0b01101, 0b10011, 0b01111, 0b00001, 0b00001], // 'q'
    [0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000], // 'r'
    [0b00000, 0b00000, 0b01110, 0b10000, 0b01110, 0b00001, 0b11110], // 's'
    [0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110], // 't'
    [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101], // 'u'
    [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100], // 'v'
    [0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010], // 'w'
    [0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001], // 'x'
    [0b00000, 0b00000, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110], // 'y'
    [0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111], // 'z'
    [0b00010, 0b00100, 0b00100, 0b01000, 0b00100, 0b00100, 0b00010], // '{'
    [0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100], // '|'
    [0b01000, 0b00100, 0b00100, 0b00010, 0b00100, 0b00100, 0b01000], // '}'
    [0b00000, 0b00000, 0b01000, 0b10101, 0b00010, 0b00000, 0b00000], // '~'
];
