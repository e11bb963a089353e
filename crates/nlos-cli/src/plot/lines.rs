//! Line plots: the figure and series types, their plan (limits, ticks, legend, layout) and
//! drawing with anti-aliased strokes.

use super::canvas::{Canvas, FRAME, GRID, INK, TEXT_H, WHITE, ascii_text, fit, text_width};
use super::layout::{
    PAD, axis_label, check_decades, check_range, data_name, draw_titles, draw_x_ticks,
    draw_y_ticks_left, frame, widen,
};
use super::ticks::{TickMark, TickSet, choose_linear, choose_log, marks, max_width};
use super::{FigureLayout, LINE_PLOT_HEIGHT, LINE_PLOT_WIDTH, Rect, RenderError, Scale};

/// Line plots: series line half-width (pixels).
const LINE_HALF_WIDTH: f64 = 1.0;
/// Line plots: series with at most this many points also get a marker at each point.
const MARKER_MAX_POINTS: usize = 40;
const MARKER_RADIUS: f64 = 2.5;
const LEGEND_ROW: usize = 22;
const LEGEND_SAMPLE: usize = 28;
/// Legend rows at most; further series are summarised as "+N more".
const MAX_LEGEND_ROWS: usize = 24;

/// Series colours: the Okabe-Ito palette (distinguishable with common colour-vision
/// deficiencies), yellow last because it is faint on white.
pub(super) const PALETTE: [[u8; 3]; 8] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [230, 159, 0],
    [86, 180, 233],
    [0, 0, 0],
    [240, 228, 66],
];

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

#[derive(Debug)]
struct LinePlan {
    layout: FigureLayout,
    title: String,
    x_label: String,
    y_label: String,
    names: Vec<String>,
    x_ticks: Vec<TickMark>,
    y_ticks: Vec<TickMark>,
    /// x, and y in axis space (log10 for log y).
    limits: AxisLimits,
    y_label_x: usize,
}

/// A line plot's axis limits, after validating it: x, and y in axis space (log10 of y for a
/// log scale).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct AxisLimits {
    pub(super) xlo: f64,
    pub(super) xhi: f64,
    pub(super) ylo: f64,
    pub(super) yhi: f64,
    /// Whether y is on a log scale.
    pub(super) log: bool,
}

impl AxisLimits {
    /// Validates `p` (series, scale, ranges) and chooses its limits.
    pub(super) fn of(p: &LinePlot) -> Result<AxisLimits, RenderError> {
        check_series(p)?;
        let decades = check_decades(p.y_scale)?;
        let stats = SeriesStats::of(p)?;
        let (xlo, xhi) = x_limits(p, &stats)?;
        let (ylo, yhi) = y_limits(p, decades, &stats)?;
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
        Ok(AxisLimits {
            xlo,
            xhi,
            ylo,
            yhi,
            log: decades.is_some(),
        })
    }

    /// The x and y ticks of a `size = (w, h)` pixel plot area, x as dense as labels `fit_w`
    /// pixels apart in the bitmap font would allow.
    pub(super) fn ticks(
        &self,
        (w, h): (usize, usize),
        fit_w: usize,
    ) -> [(TickSet, Vec<TickMark>); 2] {
        let x_set = choose_linear(self.xlo, self.xhi, fit_w, true, 0.0);
        let y_set = if self.log {
            choose_log(self.ylo, self.yhi, h, false)
        } else {
            choose_linear(self.ylo, self.yhi, h, false, 0.0)
        };
        let x_ticks = marks(&x_set, |v| {
            (v - self.xlo) / (self.xhi - self.xlo) * w as f64
        });
        let y_ticks = marks(&y_set, |v| {
            (1.0 - (v - self.ylo) / (self.yhi - self.ylo)) * h as f64
        });
        [(x_set, x_ticks), (y_set, y_ticks)]
    }

    /// The value `y` in axis space, clamped up to the floor on a log axis (values <= 0 too).
    pub(super) fn y_axis_value(&self, y: f64) -> f64 {
        if self.log {
            if y > 0.0 {
                y.log10().max(self.ylo)
            } else {
                self.ylo
            }
        } else {
            y
        }
    }
}

fn plan_line(p: &LinePlot) -> Result<LinePlan, RenderError> {
    let limits = AxisLimits::of(p)?;

    let (w, hh) = (LINE_PLOT_WIDTH, LINE_PLOT_HEIGHT);
    let [(x_set, x_ticks), (y_set, y_ticks)] = limits.ticks((w, hh), w);

    let names = legend_names(p);
    let name_w = names.iter().map(|n| text_width(n)).max().unwrap_or(0);
    let legend_w = 8 + LEGEND_SAMPLE + 8 + name_w + 8;
    let legend_h = names.len() * LEGEND_ROW + 8;
    let title = ascii_text(&p.title);
    let fr = frame(w, hh, max_width(&y_ticks), 1 + 20 + legend_w + PAD, &title);
    let top = fr.plot.y;
    let legend = Rect {
        x: fr.plot.x + w + 1 + 20,
        y: top,
        width: legend_w,
        height: legend_h,
    };
    let layout = FigureLayout {
        width: fr.width,
        height: (top + hh + fr.bottom).max(top + legend_h + PAD),
        plot: fr.plot,
        colorbar: None,
        legend: Some(legend),
        title: fr.title,
    };
    Ok(LinePlan {
        title: fit(&title, fr.width - 2 * PAD),
        x_label: fit(&axis_label(&p.x_label, x_set.exponent), w),
        y_label: fit(&axis_label(&p.y_label, y_set.exponent), hh),
        names,
        x_ticks,
        y_ticks,
        limits,
        y_label_x: fr.ox + PAD,
        layout,
    })
}

/// Refuses a plot without series, and a series that is empty or whose x and y differ in
/// length.
fn check_series(p: &LinePlot) -> Result<(), RenderError> {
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
    Ok(())
}

/// What the axis limits are chosen from: the points of all series with a finite x and y.
#[derive(Debug, Clone, Copy)]
struct SeriesStats {
    xmin: f64,
    xmax: f64,
    ymin: f64,
    ymax: f64,
    /// Smallest and largest positive y (`(inf, 0)` without any).
    pmin: f64,
    pmax: f64,
}

impl SeriesStats {
    /// The statistics of `p`'s series; refused without a finite point.
    fn of(p: &LinePlot) -> Result<SeriesStats, RenderError> {
        let mut st = SeriesStats {
            xmin: f64::INFINITY,
            xmax: f64::NEG_INFINITY,
            ymin: f64::INFINITY,
            ymax: f64::NEG_INFINITY,
            pmin: f64::INFINITY,
            pmax: 0.0,
        };
        let mut finite = 0usize;
        let mut total = 0usize;
        for s in &p.series {
            for (&x, &y) in s.x.iter().zip(&s.y) {
                total += 1;
                if x.is_finite() && y.is_finite() {
                    finite += 1;
                    st.xmin = st.xmin.min(x);
                    st.xmax = st.xmax.max(x);
                    st.ymin = st.ymin.min(y);
                    st.ymax = st.ymax.max(y);
                    if y > 0.0 {
                        st.pmin = st.pmin.min(y);
                        st.pmax = st.pmax.max(y);
                    }
                }
            }
        }
        if finite == 0 {
            return Err(RenderError::NoFiniteData {
                what: data_name("line plot", &p.title),
                count: total,
            });
        }
        Ok(st)
    }
}

/// The x limits: the fixed range, or the data's.
fn x_limits(p: &LinePlot, st: &SeriesStats) -> Result<(f64, f64), RenderError> {
    Ok(match p.x_range {
        Some((a, b)) => {
            check_range("x range", a, b, false)?;
            (a, b)
        }
        None if st.xmin < st.xmax => (st.xmin, st.xmax),
        None => widen(st.xmin),
    })
}

/// The y limits (log10 of y for a log scale of `decades`): the fixed range, or the data's with
/// a 5% margin (whole decades, at most `decades` of them, for a log scale).
fn y_limits(
    p: &LinePlot,
    decades: Option<f64>,
    st: &SeriesStats,
) -> Result<(f64, f64), RenderError> {
    Ok(match (decades, p.y_range) {
        (None, Some((a, b))) => {
            check_range("y range", a, b, false)?;
            (a, b)
        }
        (None, None) if st.ymin < st.ymax => {
            let m = 0.05 * (st.ymax - st.ymin);
            (st.ymin - m, st.ymax + m)
        }
        (None, None) => widen(st.ymin),
        (Some(_), Some((a, b))) => {
            check_range("y range", a, b, true)?;
            (a.log10(), b.log10())
        }
        (Some(decades), None) => {
            if st.pmax <= 0.0 {
                return Err(RenderError::NoPositiveData {
                    what: data_name("line plot", &p.title),
                });
            }
            let hi = st.pmax.log10();
            let lo = st.pmin.log10().max(hi - decades);
            // Whole decades read best; stay within the floor.
            let (lo_r, hi_r) = (lo.floor().max(hi - decades), hi.ceil());
            if hi_r > lo_r {
                (lo_r, hi_r)
            } else {
                (lo_r - 0.5, hi_r + 0.5)
            }
        }
    })
}

/// The legend's rows: the series names, at most [`MAX_LEGEND_ROWS`], the last row saying how
/// many are not listed when there are more.
fn legend_names(p: &LinePlot) -> Vec<String> {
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
    names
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
    let sx = |x: f64| (x - plan.limits.xlo) / (plan.limits.xhi - plan.limits.xlo) * w as f64;
    let sy = |y: f64| {
        let v = plan.limits.y_axis_value(y);
        (1.0 - (v - plan.limits.ylo) / (plan.limits.yhi - plan.limits.ylo)) * hh as f64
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

/// Validates the line plot and computes where everything goes, without drawing.
pub(super) fn layout(p: &LinePlot) -> Result<FigureLayout, RenderError> {
    Ok(plan_line(p)?.layout)
}

/// Validates the line plot and draws it.
pub(super) fn render(p: &LinePlot) -> Result<Canvas, RenderError> {
    Ok(draw_line(p, &plan_line(p)?))
}
