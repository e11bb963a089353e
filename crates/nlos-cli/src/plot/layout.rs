//! The frame shared by both figure kinds: margins, option and range checks, canvas width,
//! axis labels, titles and the tick marks along the plot rectangle.

use super::canvas::{Canvas, FRAME, INK, TEXT_H, ascii_text, text_width};
use super::ticks::TickMark;
use super::{FigureLayout, MAX_LOG_DECADES, Rect, RenderError, Scale};

/// Widest canvas (pixels): a longer title is cut rather than widening the figure further.
const MAX_CANVAS_WIDTH: usize = 4000;

pub(super) const PAD: usize = 16;
pub(super) const TICK_LEN: usize = 6;
pub(super) const TICK_GAP: usize = 4;
pub(super) const LABEL_GAP: usize = 10;
pub(super) const TITLE_GAP: usize = 16;

pub(super) fn check_decades(scale: Scale) -> Result<Option<f64>, RenderError> {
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
pub(super) fn widen(v: f64) -> (f64, f64) {
    if v == 0.0 {
        (-1.0, 1.0)
    } else {
        let d = v.abs() / 2.0;
        (v - d, v + d)
    }
}

pub(super) fn check_range(
    what: &'static str,
    min: f64,
    max: f64,
    log: bool,
) -> Result<(), RenderError> {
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

pub(super) fn data_name(kind: &str, title: &str) -> String {
    if title.is_empty() {
        format!("{kind} data")
    } else {
        format!("{kind} `{title}` data")
    }
}

/// Canvas width for `content_w` pixels of content and a title, and the content's left offset.
pub(super) fn canvas_width(content_w: usize, title: &str) -> (usize, usize) {
    let width = content_w
        .max(text_width(title) + 2 * PAD)
        .min(MAX_CANVAS_WIDTH.max(content_w));
    (width, (width - content_w) / 2)
}

/// The frame both figure kinds share: a `w` x `h` plot with its title above, its x ticks and
/// label below, its y ticks (`ytick_w` wide) and rotated label on the left, and `right` pixels
/// beside it (colour bar or legend).
#[derive(Debug, Clone, Copy)]
pub(super) struct Frame {
    /// Canvas width.
    pub(super) width: usize,
    /// Left offset of the content on the canvas (a wide title centres it).
    pub(super) ox: usize,
    /// The plot rectangle.
    pub(super) plot: Rect,
    /// The title band.
    pub(super) title: Rect,
    /// Pixels below the plot: x ticks, their labels and the x label.
    pub(super) bottom: usize,
}

pub(super) fn frame(w: usize, h: usize, ytick_w: usize, right: usize, title: &str) -> Frame {
    let left = PAD + TEXT_H + LABEL_GAP + ytick_w + TICK_GAP + TICK_LEN + 1;
    let top = PAD + TEXT_H + TITLE_GAP;
    let bottom = 1 + TICK_LEN + TICK_GAP + TEXT_H + LABEL_GAP + TEXT_H + PAD;
    let (width, ox) = canvas_width(left + w + right, title);
    Frame {
        width,
        ox,
        plot: Rect {
            x: ox + left,
            y: top,
            width: w,
            height: h,
        },
        title: Rect {
            x: 0,
            y: PAD,
            width,
            height: TEXT_H,
        },
        bottom,
    }
}

pub(super) fn axis_label(label: &str, exponent: i32) -> String {
    let label = ascii_text(label);
    if exponent == 0 {
        label
    } else if label.is_empty() {
        format!("[x1e{exponent}]")
    } else {
        format!("{label} [x1e{exponent}]")
    }
}

pub(super) fn draw_titles(
    c: &mut Canvas,
    l: &FigureLayout,
    title: &str,
    xl: &str,
    yl: &str,
    ylx: usize,
) {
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

pub(super) fn draw_x_ticks(c: &mut Canvas, plot: Rect, ticks: &[TickMark]) {
    for t in ticks {
        let x = plot.x as i64 + (t.pos.floor() as i64).clamp(0, plot.width as i64 - 1);
        let y = (plot.y + plot.height + 1) as i64;
        c.fill(x, y, 1, TICK_LEN as i64, FRAME);
        let tw = text_width(&t.label) as i64;
        c.text(x - tw / 2, y + (TICK_LEN + TICK_GAP) as i64, &t.label, INK);
    }
}

pub(super) fn draw_y_ticks_left(c: &mut Canvas, plot: Rect, ticks: &[TickMark]) {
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
