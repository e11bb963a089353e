//! Line plots: the figure and series types, their plan (limits, ticks, legend, layout) and
//! drawing with anti-aliased strokes.

use super::canvas::{Canvas, FRAME, GRID, INK, TEXT_H, WHITE, ascii_text, fit, text_width};
use super::layout::{
    LABEL_GAP, PAD, TICK_GAP, TICK_LEN, TITLE_GAP, axis_label, canvas_width, check_decades,
    check_range, data_name, draw_titles, draw_x_ticks, draw_y_ticks_left, widen,
};
use super::ticks::{TickMark, choose_linear, choose_log, marks, max_width};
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
    xlo: f64,
    xhi: f64,
    /// y limits in axis space (log10 for log y).
    ylo: f64,
    yhi: f64,
    log: bool,
    y_label_x: usize,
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

/// Validates the line plot and computes where everything goes, without drawing.
pub(super) fn layout(p: &LinePlot) -> Result<FigureLayout, RenderError> {
    Ok(plan_line(p)?.layout)
}

/// Validates the line plot and draws it.
pub(super) fn render(p: &LinePlot) -> Result<Canvas, RenderError> {
    Ok(draw_line(p, &plan_line(p)?))
}
