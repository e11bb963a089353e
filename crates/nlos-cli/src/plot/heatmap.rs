//! Heatmaps: the figure type, its plan (limits, ticks, layout), resampling to the plot size
//! and drawing with the colour bar.

use super::canvas::{Canvas, FRAME, INK, TEXT_H, ascii_text, fit, text_width};
use super::colormap::Colormap;
use super::layout::{
    LABEL_GAP, PAD, TICK_GAP, TICK_LEN, axis_label, check_decades, check_range, data_name,
    draw_titles, draw_x_ticks, draw_y_ticks_left, frame, widen,
};
use super::ticks::{TickMark, TickSet, choose_linear, choose_log, marks, max_width};
use super::{
    Axis, ColorRange, FigureLayout, MAX_PLOT_SIDE, MIN_PLOT_SIDE, Origin, Rect, RenderError, Scale,
    UPSCALE_TARGET,
};
use ndarray::Array2;
use ndarray::ArrayView2;

const CBAR_GAP: usize = 28;
const CBAR_W: usize = 24;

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
    limits: ColourLimits,
    /// Left edge of the rotated y label.
    y_label_x: usize,
    /// Left edge of the rotated colour bar label.
    cb_label_x: usize,
}

pub(super) fn check_axis(axis: &Axis) -> Result<(), RenderError> {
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

/// A heatmap's colour limits in mapped space (log10 of the value for a log scale), after
/// validating it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ColourLimits {
    pub(super) lo: f64,
    pub(super) hi: f64,
    /// Whether the scale is log (`lo`, `hi` are then log10 of values).
    pub(super) log: bool,
    /// Whether some value is NaN or infinite.
    pub(super) any_nonfinite: bool,
}

impl ColourLimits {
    /// Validates `h` ([`check_heatmap`]) and chooses its colour limits.
    pub(super) fn of(h: &Heatmap<'_>) -> Result<ColourLimits, RenderError> {
        let decades = check_heatmap(h)?;
        let stats = DataStats::of(h)?;
        let (lo, hi) = colour_limits(h, decades, &stats)?;
        Ok(ColourLimits {
            lo,
            hi,
            log: decades.is_some(),
            any_nonfinite: stats.finite < h.data.len(),
        })
    }

    /// The colour of value `v` on `colormap` within these limits (non-finite values get
    /// [`Colormap::nan_rgb`]; on a log scale values <= 0 get the first colour).
    pub(super) fn rgb(&self, colormap: Colormap, v: f64) -> [u8; 3] {
        if !v.is_finite() {
            return colormap.nan_rgb();
        }
        let span = self.hi - self.lo;
        let t = if self.log {
            if v > 0.0 {
                (v.log10() - self.lo) / span
            } else {
                0.0
            }
        } else {
            (v - self.lo) / span
        };
        colormap.rgb(t)
    }

    /// The ticks of a colour bar `len` pixels high showing these limits (top = `hi`), as
    /// dense as labels `fit_len` pixels apart in the bitmap font would allow.
    pub(super) fn ticks(&self, len: usize, fit_len: usize) -> (TickSet, Vec<TickMark>) {
        let (lo, hi) = (self.lo, self.hi);
        let set = if self.log {
            choose_log(lo, hi, fit_len, false)
        } else {
            choose_linear(lo, hi, fit_len, false, 0.0)
        };
        let ticks = marks(&set, |v| (1.0 - (v - lo) / (hi - lo)) * len as f64);
        (set, ticks)
    }
}

fn plan_heatmap(h: &Heatmap<'_>) -> Result<HeatmapPlan, RenderError> {
    let (ny, nx) = h.data.dim();
    let limits = ColourLimits::of(h)?;

    let (w, hh) = plot_size(nx, ny);
    let (x_set, x_ticks) = axis_ticks(&h.x, w, w, true, false);
    let (y_set, y_ticks) = axis_ticks(&h.y, hh, hh, false, h.origin == Origin::Lower);
    let (cb_set, cb_ticks) = limits.ticks(hh, hh);

    let cbtick_w = max_width(&cb_ticks);
    let right =
        1 + CBAR_GAP + 1 + CBAR_W + 1 + TICK_LEN + TICK_GAP + cbtick_w + LABEL_GAP + TEXT_H + PAD;
    let title = ascii_text(&h.title);
    let fr = frame(w, hh, max_width(&y_ticks), right, &title);
    let colorbar = Rect {
        x: fr.plot.x + w + 1 + CBAR_GAP + 1,
        y: fr.plot.y,
        width: CBAR_W,
        height: hh,
    };
    let layout = FigureLayout {
        width: fr.width,
        height: fr.plot.y + hh + fr.bottom,
        plot: fr.plot,
        colorbar: Some(colorbar),
        legend: None,
        title: fr.title,
    };
    Ok(HeatmapPlan {
        title: fit(&title, fr.width - 2 * PAD),
        x_label: fit(&axis_label(&h.x.label, x_set.exponent), w + 2 * CBAR_GAP),
        y_label: fit(&axis_label(&h.y.label, y_set.exponent), hh),
        cb_label: fit(&axis_label(&h.colorbar_label, cb_set.exponent), hh),
        x_ticks,
        y_ticks,
        cb_ticks,
        limits,
        y_label_x: fr.ox + PAD,
        cb_label_x: colorbar.x + CBAR_W + 1 + TICK_LEN + TICK_GAP + cbtick_w + LABEL_GAP,
        layout,
    })
}

/// The ticks of `axis` drawn over `len` pixels (`flip`: the axis start at the far end), as
/// dense as labels `fit_len` pixels apart in the bitmap font would allow.
pub(super) fn axis_ticks(
    axis: &Axis,
    len: usize,
    fit_len: usize,
    horizontal: bool,
    flip: bool,
) -> (TickSet, Vec<TickMark>) {
    let min_step = if axis.integer_ticks { 1.0 } else { 0.0 };
    let set = choose_linear(
        axis.start.min(axis.stop),
        axis.start.max(axis.stop),
        fit_len,
        horizontal,
        min_step,
    );
    let ticks = marks(&set, |v| {
        let f = (v - axis.start) / (axis.stop - axis.start);
        (if flip { 1.0 - f } else { f }) * len as f64
    });
    (set, ticks)
}

/// Refuses an empty array, a bad axis or log scale, and a log scale with a diverging map;
/// returns the log scale's decades (`None`: linear).
pub(super) fn check_heatmap(h: &Heatmap<'_>) -> Result<Option<f64>, RenderError> {
    let (ny, nx) = h.data.dim();
    if nx == 0 || ny == 0 {
        return Err(RenderError::Empty {
            what: data_name("heatmap", &h.title),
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
    Ok(decades)
}

/// What the colour limits are chosen from: the finite values of a heatmap's array.
#[derive(Debug, Clone, Copy)]
struct DataStats {
    min: f64,
    max: f64,
    max_abs: f64,
    /// Largest positive value (0 without any).
    max_pos: f64,
    /// How many values are finite.
    finite: usize,
}

impl DataStats {
    /// The statistics of `h`'s array; refused without a finite value.
    fn of(h: &Heatmap<'_>) -> Result<DataStats, RenderError> {
        let mut st = DataStats {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            max_abs: 0.0,
            max_pos: 0.0,
            finite: 0,
        };
        for &v in h.data.iter() {
            if v.is_finite() {
                st.finite += 1;
                st.min = st.min.min(v);
                st.max = st.max.max(v);
                st.max_abs = f64::max(st.max_abs, v.abs());
                if v > st.max_pos {
                    st.max_pos = v;
                }
            }
        }
        if st.finite == 0 {
            return Err(RenderError::NoFiniteData {
                what: data_name("heatmap", &h.title),
                count: h.data.len(),
            });
        }
        Ok(st)
    }
}

/// The colour limits in mapped space (log10 of the value for a log scale of `decades`): the
/// fixed range, or from the data (symmetric about 0 for a diverging map).
fn colour_limits(
    h: &Heatmap<'_>,
    decades: Option<f64>,
    st: &DataStats,
) -> Result<(f64, f64), RenderError> {
    let (lo, hi) = match (decades, h.range) {
        (None, ColorRange::Auto) if h.colormap.is_diverging() => {
            if st.max_abs == 0.0 {
                (-1.0, 1.0)
            } else {
                (-st.max_abs, st.max_abs)
            }
        }
        (None, ColorRange::Auto) => {
            if st.min < st.max {
                (st.min, st.max)
            } else {
                widen(st.min)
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
            if st.max_pos <= 0.0 {
                return Err(RenderError::NoPositiveData {
                    what: data_name("heatmap", &h.title),
                });
            }
            let top = st.max_pos.log10();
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
    Ok((lo, hi))
}

fn draw_heatmap(h: &Heatmap<'_>, plan: &HeatmapPlan) -> Canvas {
    let l = &plan.layout;
    let mut c = Canvas::new(l.width, l.height);
    let plot = l.plot;
    let (w, hh) = (plot.width, plot.height);
    let display = resample(h.data, w, hh);
    for r in 0..hh {
        let src = if h.origin == Origin::Lower {
            hh - 1 - r
        } else {
            r
        };
        for i in 0..w {
            let rgb = plan.limits.rgb(h.colormap, display[[src, i]]);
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
    if plan.limits.any_nonfinite {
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
pub(super) fn resample(data: ArrayView2<'_, f64>, w: usize, h: usize) -> Array2<f64> {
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

/// Validates the heatmap and computes where everything goes, without drawing.
pub(super) fn layout(h: &Heatmap<'_>) -> Result<FigureLayout, RenderError> {
    Ok(plan_heatmap(h)?.layout)
}

/// Validates the heatmap and draws it.
pub(super) fn render(h: &Heatmap<'_>) -> Result<Canvas, RenderError> {
    Ok(draw_heatmap(h, &plan_heatmap(h)?))
}
