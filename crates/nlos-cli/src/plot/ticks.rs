//! Tick values and labels: 1-2-5 linear steps, decades on log axes, the shared power of ten.

use super::canvas::{TEXT_H, text_width};

/// A tick: its offset along the axis from the rect's start (pixels, continuous) and its label.
#[derive(Debug, Clone)]
pub(super) struct TickMark {
    pub(super) pos: f64,
    pub(super) label: String,
}

/// Tick values in axis space (log10 for log axes), their labels and the shared power of ten.
#[derive(Debug, Clone)]
pub(super) struct TickSet {
    pub(super) values: Vec<f64>,
    pub(super) labels: Vec<String>,
    pub(super) exponent: i32,
}

pub(super) fn marks(set: &TickSet, pos: impl Fn(f64) -> f64) -> Vec<TickMark> {
    set.values
        .iter()
        .zip(&set.labels)
        .map(|(&v, l)| TickMark {
            pos: pos(v),
            label: l.clone(),
        })
        .collect()
}

pub(super) fn max_width(ticks: &[TickMark]) -> usize {
    ticks
        .iter()
        .map(|t| text_width(&t.label))
        .max()
        .unwrap_or(0)
}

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
pub(super) fn choose_linear(
    lo: f64,
    hi: f64,
    pixels: usize,
    horizontal: bool,
    min_step: f64,
) -> TickSet {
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
pub(super) fn choose_log(lo: f64, hi: f64, pixels: usize, horizontal: bool) -> TickSet {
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
