//! Preprocessing that raw captures need before a reconstruction (issue 13): undoing a
//! snake (zigzag) scan order ([`unsnake`]), aligning each wall point's time zero on its
//! first-bounce peak ([`align_to_peaks`]) or on a calibration ([`shift_time_zero`]) and keeping a window of time bins ([`time_window`]).
//! Binning in time and space is [`Transient::bin_time`] / [`Transient::bin_space`].
//!
//! Each works on a [`Transient`] and returns a new one, with a line for the log that says what
//! it did.

use ndarray::{Array3, ArrayView2, s};

use crate::error::{NlosError, Result};
use crate::transient::capture::Transient;

/// The axis a snake scan runs along: every other line of it was recorded in reverse.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SnakeAxis {
    /// The scan runs along x: rows `1, 3, 5, …` (0-based) were recorded right to left.
    X,
    /// The scan runs along y: columns `1, 3, 5, …` were recorded top to bottom reversed.
    Y,
}

/// Undoes a snake (boustrophedon) scan: reverses every odd row (`SnakeAxis::X`) or every odd
/// column (`SnakeAxis::Y`) of wall points. Its own inverse.
pub fn unsnake(t: &Transient, axis: SnakeAxis) -> Result<(Transient, String)> {
    let mut data = t.data().to_owned();
    let (ny, nx, _) = data.dim();
    let lines = match axis {
        SnakeAxis::X => {
            for i in (1..ny).step_by(2) {
                let row = data.slice(s![i, ..;-1, ..]).to_owned();
                data.slice_mut(s![i, .., ..]).assign(&row);
            }
            ny / 2
        }
        SnakeAxis::Y => {
            for j in (1..nx).step_by(2) {
                let col = data.slice(s![..;-1, j, ..]).to_owned();
                data.slice_mut(s![.., j, ..]).assign(&col);
            }
            nx / 2
        }
    };
    let out = rebuild(t, data, t.t0_m())?;
    Ok((
        out,
        format!(
            "snake scan undone along {}: {lines} of every two {} reversed",
            match axis {
                SnakeAxis::X => "x",
                SnakeAxis::Y => "y",
            },
            match axis {
                SnakeAxis::X => "rows",
                SnakeAxis::Y => "columns",
            }
        ),
    ))
}

/// What [`align_to_peaks`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct PeakAlignment {
    /// Per wall point `(ny, nx)`, the bin its peak was found at (`None`: no counts).
    pub peak_bins: Vec<Option<usize>>,
    /// Wall points without counts, left as they were.
    pub empty_points: usize,
    /// Smallest and largest shift applied (bins).
    pub shift_range: (usize, usize),
}

/// Aligns each wall point's time zero on its first-bounce peak: the largest count of the point's
/// histogram (the direct reflection off the wall) is moved to bin 0, its earlier bins dropped
/// and zeros appended, so that the path axis starts at the wall for every point (`t0_m` becomes
/// 0). Points with no counts are left as they are. The bins that follow the peak keep their
/// spacing: the shift is whole bins.
pub fn align_to_peaks(t: &Transient) -> Result<(Transient, PeakAlignment, String)> {
    let src = t.data();
    let (ny, nx, nt) = src.dim();
    let mut data = Array3::<f32>::zeros((ny, nx, nt));
    let mut peak_bins = Vec::with_capacity(ny * nx);
    let (mut lo, mut hi, mut empty) = (usize::MAX, 0usize, 0usize);
    for i in 0..ny {
        for j in 0..nx {
            let h = src.slice(s![i, j, ..]);
            let peak = h
                .iter()
                .enumerate()
                .filter(|(_, v)| **v > 0.0)
                .fold(None, |best: Option<(usize, f32)>, (b, &v)| match best {
                    Some((_, m)) if m >= v => best,
                    _ => Some((b, v)),
                })
                .map(|(b, _)| b);
            peak_bins.push(peak);
            match peak {
                Some(p) => {
                    lo = lo.min(p);
                    hi = hi.max(p);
                    data.slice_mut(s![i, j, ..nt - p]).assign(&h.slice(s![p..]));
                }
                None => {
                    empty += 1;
                    data.slice_mut(s![i, j, ..]).assign(&h);
                }
            }
        }
    }
    if empty == ny * nx {
        return Err(NlosError::InvalidParameter {
            name: "capture for time-zero alignment",
            value: "no counts at any wall point".into(),
            range: "at least one wall point with counts (its first-bounce peak)",
        });
    }
    let out = rebuild(t, data, 0.0)?;
    let line = format!(
        "time zero aligned on each wall point's first-bounce peak: peaks at bins {lo}..{hi} \
         moved to bin 0 (path 0 at the wall){}",
        if empty > 0 {
            format!("; {empty} points without counts left as they were")
        } else {
            String::new()
        }
    );
    Ok((
        out,
        PeakAlignment {
            peak_bins,
            empty_points: empty,
            shift_range: (lo, hi),
        },
        line,
    ))
}

/// Marks the wall points where `measured[i, j]` is false as absent (a mask of bad or unscanned
/// points, shape `(ny, nx)`): their counts become zero, which is what an absent measurement adds
/// to the phasor-field sums (nothing), so they do not read as a dark wall point. At least one
/// point must be kept. The log line gives the fill fraction.
pub fn apply_mask(t: &Transient, measured: ArrayView2<'_, bool>) -> Result<(Transient, String)> {
    let (ny, nx, _) = t.data().dim();
    if measured.dim() != (ny, nx) {
        return Err(NlosError::ShapeMismatch {
            what: "mask (ny, nx) vs the capture's wall",
            expected: vec![ny, nx],
            got: measured.shape().to_vec(),
        });
    }
    let kept = measured.iter().filter(|&&m| m).count();
    if kept == 0 {
        return Err(NlosError::InvalidParameter {
            name: "mask",
            value: "no wall point kept".into(),
            range: "at least one measured point (non-zero in the mask)",
        });
    }
    let mut data = t.data().to_owned();
    for ((i, j), &m) in measured.indexed_iter() {
        if !m {
            data.slice_mut(s![i, j, ..]).fill(0.0);
        }
    }
    let out = rebuild(t, data, t.t0_m())?;
    Ok((
        out,
        format!(
            "mask: {} of {} wall points absent (fill fraction {:.4}); their counts are zero, \
             so they add nothing to the reconstruction",
            ny * nx - kept,
            ny * nx,
            kept as f64 / (ny * nx) as f64
        ),
    ))
}

/// Shifts each wall point's histogram by its time-zero calibration: `t0_m[i, j]` (m of optical
/// path, shape `(ny, nx)`, finite) is where that point's time zero lies on the capture's axis,
/// so its histogram moves `round(t0_m[i, j] / bin)` bins earlier (a negative value: later),
/// zeros shifted in; the capture's `t0_m` is unchanged. Each shift must be shorter than the
/// time axis. The log line gives the shift range and the largest rounding (bins).
pub fn shift_time_zero(t: &Transient, t0_m: ArrayView2<'_, f64>) -> Result<(Transient, String)> {
    let src = t.data();
    let (ny, nx, nt) = src.dim();
    if t0_m.dim() != (ny, nx) {
        return Err(NlosError::ShapeMismatch {
            what: "time-zero calibration (ny, nx) vs the capture's wall",
            expected: vec![ny, nx],
            got: t0_m.shape().to_vec(),
        });
    }
    let bin = t.bin_m();
    let mut data = Array3::<f32>::zeros((ny, nx, nt));
    let (mut lo, mut hi, mut worst) = (i64::MAX, i64::MIN, 0.0f64);
    for ((i, j), &v) in t0_m.indexed_iter() {
        let b = v / bin;
        if !b.is_finite() || b.abs() >= nt as f64 {
            return Err(NlosError::InvalidParameter {
                name: "time-zero calibration (m of optical path)",
                value: format!("{v} at wall point (row {i}, column {j}) = {b:.3} bins"),
                range: "finite, and shorter than the time axis (|t0| < nt bins)",
            });
        }
        let k = b.round() as i64;
        worst = worst.max((b - k as f64).abs());
        lo = lo.min(k);
        hi = hi.max(k);
        let h = src.slice(s![i, j, ..]);
        let n = nt - k.unsigned_abs() as usize;
        if k >= 0 {
            let k = k as usize;
            data.slice_mut(s![i, j, ..n]).assign(&h.slice(s![k..]));
        } else {
            let k = k.unsigned_abs() as usize;
            data.slice_mut(s![i, j, k..]).assign(&h.slice(s![..n]));
        }
    }
    let out = rebuild(t, data, t.t0_m())?;
    Ok((
        out,
        format!(
            "time zero shifted per wall point by the calibration: {lo}..{hi} bins earlier \
             (rounded to whole bins, at most {worst:.3} bins off)"
        ),
    ))
}

/// Keeps the time bins `start..end` (`end` at most the number of bins, `start < end`); the
/// first kept bin's path becomes `t0_m`.
pub fn time_window(t: &Transient, start: usize, end: usize) -> Result<(Transient, String)> {
    let nt = t.nt();
    if start >= end || end > nt {
        return Err(NlosError::InvalidParameter {
            name: "time window (bins)",
            value: format!("{start}:{end}"),
            range: "start < end <= the number of time bins",
        });
    }
    let data = t.data().slice(s![.., .., start..end]).to_owned();
    let t0 = t.path_m(start);
    let out = rebuild(t, data, t0)?;
    Ok((
        out,
        format!(
            "time bins {start}..{end} of {nt} kept (path {:.6}..{:.6} m)",
            t0,
            t.path_m(end - 1)
        ),
    ))
}

fn rebuild(t: &Transient, data: Array3<f32>, t0_m: f64) -> Result<Transient> {
    Transient::new(data, *t.grid(), t0_m, t.bin_m(), t.acquisition())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_shifts_each_point_by_its_bins() {
        let t = capture(2, 3, 10, |i, j, b| (100 * i + 10 * j + b) as f32);
        let bin = t.bin_m();
        let cal = ndarray::Array2::from_shape_fn((2, 3), |(i, j)| {
            (i as f64 * 3.0 - j as f64 + 0.2) * bin
        });
        let (o, line) = shift_time_zero(&t, cal.view()).unwrap();
        assert!(line.contains("-2..3 bins"), "{line}");
        for i in 0..2 {
            for j in 0..3 {
                let k = 3 * i as i64 - j as i64;
                for b in 0..10i64 {
                    let src = b + k;
                    let want = if (0..10).contains(&src) {
                        (100 * i + 10 * j) as f32 + src as f32
                    } else {
                        0.0
                    };
                    assert_eq!(o.data()[[i, j, b as usize]], want, "{i} {j} {b}");
                }
            }
        }
        let mut bad = cal.clone();
        bad[[1, 2]] = 10.0 * bin;
        assert!(shift_time_zero(&t, bad.view()).is_err());
        assert!(shift_time_zero(&t, cal.slice(s![..1, ..])).is_err());
    }

    #[test]
    fn mask_zeroes_the_absent_points_only() {
        let t = capture(2, 3, 4, |i, j, b| (1 + 100 * i + 10 * j + b) as f32);
        let m = ndarray::arr2(&[[true, false, true], [true, true, false]]);
        let (o, line) = apply_mask(&t, m.view()).unwrap();
        assert!(line.contains("2 of 6 wall points absent"), "{line}");
        for ((i, j, b), &v) in o.data().indexed_iter() {
            let want = if m[[i, j]] { t.data()[[i, j, b]] } else { 0.0 };
            assert_eq!(v, want);
        }
        assert!(apply_mask(&t, ndarray::Array2::from_elem((2, 3), false).view()).is_err());
        assert!(apply_mask(&t, ndarray::Array2::from_elem((3, 2), true).view()).is_err());
    }
    use crate::propagation::grid::{Grid1, Grid2};
    use crate::transient::capture::Acquisition;

    fn capture(
        ny: usize,
        nx: usize,
        nt: usize,
        f: impl Fn(usize, usize, usize) -> f32,
    ) -> Transient {
        let data = Array3::from_shape_fn((ny, nx, nt), |(i, j, b)| f(i, j, b));
        let wall = Grid2::new(
            Grid1::centered(nx, 0.1).unwrap(),
            Grid1::centered(ny, 0.1).unwrap(),
        );
        Transient::new(data, wall, 0.5, 0.01, Acquisition::Confocal).unwrap()
    }

    #[test]
    fn unsnake_reverses_odd_lines_and_is_its_own_inverse() {
        let t = capture(3, 4, 2, |i, j, b| (100 * i + 10 * j + b) as f32);
        let (u, line) = unsnake(&t, SnakeAxis::X).unwrap();
        assert!(line.contains("1 of every two rows"), "{line}");
        for ((i, j, b), &v) in u.data().indexed_iter() {
            let jj = if i % 2 == 1 { 3 - j } else { j };
            assert_eq!(v, (100 * i + 10 * jj + b) as f32);
        }
        assert_eq!(unsnake(&u, SnakeAxis::X).unwrap().0.data(), t.data());
        let (u, _) = unsnake(&t, SnakeAxis::Y).unwrap();
        for ((i, j, b), &v) in u.data().indexed_iter() {
            let ii = if j % 2 == 1 { 2 - i } else { i };
            assert_eq!(v, (100 * ii + 10 * j + b) as f32);
        }
    }

    #[test]
    fn peaks_move_to_bin_zero() {
        // Point (i, j) has its peak at bin 2 + i + j and a tail after it.
        let t = capture(2, 3, 12, |i, j, b| {
            let p = 2 + i + j;
            if b == p {
                10.0
            } else if b == p + 3 {
                1.0
            } else {
                0.0
            }
        });
        let (a, info, line) = align_to_peaks(&t).unwrap();
        assert_eq!(info.shift_range, (2, 5));
        assert_eq!(info.empty_points, 0);
        assert!(line.contains("2..5"), "{line}");
        assert_eq!(a.t0_m(), 0.0);
        for i in 0..2 {
            for j in 0..3 {
                assert_eq!(a.data()[[i, j, 0]], 10.0);
                assert_eq!(a.data()[[i, j, 3]], 1.0);
                assert_eq!(a.data().slice(s![i, j, ..]).sum(), 11.0);
            }
        }
        let empty = capture(1, 1, 4, |_, _, _| 0.0);
        assert!(align_to_peaks(&empty).is_err());
    }

    #[test]
    fn window_keeps_bins_and_moves_t0() {
        let t = capture(1, 2, 10, |_, j, b| (10 * j + b) as f32);
        let (w, line) = time_window(&t, 3, 7).unwrap();
        assert_eq!(w.nt(), 4);
        assert!((w.t0_m() - (0.5 + 3.0 * 0.01)).abs() < 1e-15);
        assert_eq!(w.data()[[0, 1, 0]], 13.0);
        assert!(line.contains("3..7 of 10"), "{line}");
        for (a, b) in [(5, 5), (7, 3), (0, 11)] {
            assert!(time_window(&t, a, b).is_err());
        }
    }
}
