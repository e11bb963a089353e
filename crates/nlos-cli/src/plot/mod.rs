//! PNG figures: perceptual colour maps, labelled axes with units, colour bars.
//!
//! Two single-figure kinds, both drawn into an 8-bit RGB raster with an embedded 5x7 bitmap font
//! (no font files, no plotting library), and composites of them ([`panels`]: many panels on a
//! page, shared colour bars, overlays, real symbols in a bundled font, PNG and SVG, drawn with
//! `plotters`):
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
//! Composite, paper-like figures (rows of such panels with overlays, shared colour bars, real
//! symbols, PNG and SVG) are [`panels`], drawn with the `plotters` crate.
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

mod canvas;
mod colormap;
mod heatmap;
mod layout;
mod lines;
pub mod panels;
mod ticks;

pub use colormap::Colormap;
pub use heatmap::Heatmap;
pub use lines::{LinePlot, Series};

use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder};
use nlos_core::Grid1;
use std::path::Path;
use std::path::PathBuf;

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
    Png(#[from] image::ImageError),
    /// The plotting backend failed to draw (composite figures, [`panels`]).
    #[error("cannot draw the figure: {0}")]
    Draw(String),
    /// The bundled font could not be loaded ([`panels`]).
    #[error("the bundled font DejaVu Sans cannot be loaded")]
    Font,
    /// Writing the file failed (the target, if it existed, is unchanged).
    #[error("{}: cannot write the figure: {source}", path.display())]
    Io {
        /// The target file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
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
            Figure::Heatmap(h) => heatmap::layout(h),
            Figure::Line(p) => lines::layout(p),
        }
    }

    /// Draws the figure into an RGB raster.
    pub fn to_rgb(&self) -> Result<RgbImage, RenderError> {
        let canvas = match self {
            Figure::Heatmap(h) => heatmap::render(h)?,
            Figure::Line(p) => lines::render(p)?,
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
    figure.to_rgb()?.to_png_bytes()
}

impl RgbImage {
    /// Encodes the raster as an 8-bit RGB PNG in memory.
    pub fn to_png_bytes(&self) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::new();
        // Figures are at most a few thousand pixels on a side: the sizes fit u32.
        PngEncoder::new(&mut out).write_image(
            &self.pixels,
            self.width as u32,
            self.height as u32,
            ExtendedColorType::Rgb8,
        )?;
        Ok(out)
    }
}

/// Renders the figure to an 8-bit RGB PNG at `path`, replacing it atomically (temp file in the
/// same directory, then rename). On any error — bad data included — nothing is created and an
/// existing file is left untouched.
pub fn render_png(figure: &Figure<'_>, path: impl AsRef<Path>) -> Result<(), RenderError> {
    write_figure_file(path.as_ref(), &to_png_bytes(figure)?)
}

/// Writes a rendered figure's bytes to `path` atomically ([`crate::io::npy::write_atomic`]).
fn write_figure_file(path: &Path, bytes: &[u8]) -> Result<(), RenderError> {
    crate::io::npy::write_atomic(path, bytes).map_err(|source| RenderError::Io {
        path: path.into(),
        source,
    })
}
