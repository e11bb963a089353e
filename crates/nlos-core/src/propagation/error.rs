//! The predicted error of a propagation plan ([`Plan::predicted_error`]): what a plan's output
//! is expected to differ from a stated reference by, before it runs, and what it is built from.
//!
//! Every method computes `f_o(x_n) = Σ_m f_m K(x_n − x_m)` with an *effective kernel* `K`: the
//! point samples `Δ^d h(o)` (point sampling), the cell integrals `∫_cell h` (cell sampling), or
//! for the transfer-function methods the inverse DFT of their band-limited transfer function on
//! the padded grid (periodic, band-limited). Two references, [`ErrorReference`]:
//!
//! - **Cells** — the field is constant over each sample cell (a sharp-edged aperture, a binary
//!   mask): the exact output is the sum with the cell-integrated kernel `g = ∫_cell h`. The
//!   discretisation error is predicted as the expected relative L2 error for a *white* input
//!   (independent random phases, equal amplitudes):
//!   `η² = Σ_t c_t |K_t − g_t|² / Σ_t c_t |g_t|²`, where `t` runs over the kernel offsets the
//!   windows use and `c_t` counts the input/output pairs at offset `t`. That is exact in
//!   expectation for a white input and an upper estimate for a field with less high-frequency
//!   content (a wide aperture); it is evaluated on a subsample of the offsets (every offset
//!   near zero, the rest in bins weighted by their pair counts), and the prediction is
//!   [`WHITE_MARGIN`] times it. Where the kernel's point samples alias badly (predictions
//!   above 0.1), a structured input can add the aliased errors coherently and exceed it
//!   several times (4.2× measured for a slit under a Fresnel kernel at 4× Nyquist): such a
//!   prediction says "wrong by order one", not by how much.
//! - **Samples** — the field is a smooth, well-resolved function whose spectrum is negligible
//!   beyond a bandwidth `ν_f` per axis (default half the Nyquist frequency, or measured by
//!   [`FieldSpectrum`]); also the operator of a point-sampled relay wall. The point sum is then
//!   the trapezoid rule of the continuous integral, whose error is the aliasing of the kernel's
//!   evanescent spectrum (Poisson summation): predicted as `2 Σ_a |H(1/Δ_a − ν_f)| / |H(ν_f)|`
//!   (`ν_f` at most half Nyquist: a field with content above it is not smooth at its sampling,
//!   and for it the reference is the point sum itself).
//!   Cell sampling replaces the smooth field by a staircase: `1 − sinc(νΔ)` per axis, weighted by
//!   the field's spectrum when it is known ([`FieldSpectrum::staircase`]), else at `ν_f`. The
//!   transfer-function methods are exact for such a field up to the share of its band that their
//!   band limit removes, which is the prediction; on an axis whose transfer function gets fewer
//!   than [`MIN_BAND_BINS`] in-band bins (a padded period too small for the kernel it folds:
//!   axes of 1–3 samples) the periodic kernel is compared with the point samples instead (white
//!   weighting). Where the point samples alias within the windows, the point sum is no reference
//!   for a smooth field and point-sampled plans have no prediction (the transfer-function
//!   methods keep theirs).
//!
//! Rounding adds `u (32 + 4 log₂ P) A` for the FFT paths (`u` the unit round-off of the plan's
//! precision, `P` the padded size, `A ≥ 1` the ratio of the padded output's energy to the
//! window's for a white input; the constant covers the kernel samples' own evaluation, a few
//! `u₆₄` each, and the cancellation of the sums); the same with `u₆₄` and `P` the table's size
//! for the compensated direct sum; `2u₃₂` for the narrowing of an f32 plan's input and output;
//! and `2π u₆₄ T` for a largest evaluated phase of `T` turns (the kernel's excess phase at its
//! largest offset, or the transfer function's at its band limit; the carrier `e^{jkz}` is
//! reduced exactly). The 1D RS-I kernel and the 1D RSD transfer function add [`SPECIAL_REL`],
//! the accuracy of their Hankel functions; cell tables add [`QUADRATURE_REL`], the quadrature's.
//! A window that receives a small share of the field's output (a beam aimed elsewhere) sees a
//! larger relative rounding error than this, in proportion.
//!
//! The Fresnel kernel's *model* error — how far the paraxial kernel is from the RS-I kernel it
//! approximates — is reported apart ([`PredictedError::paraxial`]), by the same white-input
//! formula with RS-I point samples as the reference; it is not part of `relative_l2`, which is
//! the error of computing the Fresnel propagation itself.

use std::fmt;

use ndarray::ArrayView2;
use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::FftDirection;

use crate::math::precision::Precision;
use crate::propagation::convolution::kernel_spectrum;
use crate::propagation::kernel::{Kernel, KernelKind};
use crate::propagation::plan::{Axis, Plan, PropagationMethod, Sampling};

/// What a predicted error is measured against (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ErrorReference {
    /// A field constant over each sample cell: the sum of cell-integrated kernel samples.
    Cells,
    /// A smooth, well-resolved field (or a point-sampled wall): the point sum as the trapezoid
    /// rule of the continuous integral.
    #[default]
    Samples,
}

impl ErrorReference {
    /// Name as used on the command line and in reports (`cells`, `samples`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Cells => "cells",
            Self::Samples => "samples",
        }
    }
}

/// Factor on the white-input expectation in the predictions that use it: one field's error
/// scatters about the expectation, most for short windows (300 white fields of 17 samples, RSD
/// at z = 100Δ: measured/expectation median 1.06, 99th percentile 2.1, largest 2.6; of 200
/// samples: largest 1.25), and the binned subsample approximates the sum.
pub const WHITE_MARGIN: f64 = 3.0;

/// Factor on the staircase estimate `1 − sinc` of the cell rule for a smooth field: the field's
/// spectrum is weighted without the kernel's `|H(ν)|²` (measured/estimate 1.000 for a tilted
/// Gaussian under RSD and RS-I at z = 3Δ, `tests/tests/predicted_error.rs`).
pub const STAIRCASE_MARGIN: f64 = 2.0;

/// Accuracy of the Hankel and Bessel functions (relative, their tables' target,
/// `math::special`) that the 1D RS-I kernel and the 1D RSD transfer function evaluate.
pub const SPECIAL_REL: f64 = 1e-13;

/// Accuracy of the cell integrals' Gauss–Legendre quadrature, relative (measured ≤ 2.07e-14
/// against independent quadratures and closed forms, `tests/tests/near_field.rs`).
pub const QUADRATURE_REL: f64 = 1e-13;

/// Fraction of the Nyquist frequency below which a [`ErrorReference::Samples`] field is assumed
/// to lie when its spectrum is not known.
pub const DEFAULT_BANDWIDTH_FRACTION: f64 = 0.5;

/// What the planner needs to know of an input field's spectrum (one FFT of the field):
/// [`FieldSpectrum::of_2d`] / [`FieldSpectrum::of_1d`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldSpectrum {
    /// Fraction of the field's energy above half the Nyquist frequency on some axis.
    pub tail_fraction: f64,
    /// Per axis in array order (`[x]` or `[y, x]`, padded to two with the last entry unused in
    /// 1D): the frequency below which all but `1e-12` of the energy lies, over Nyquist (0–1).
    pub bandwidth: [f64; 2],
    /// The energy-weighted RMS of `1 − sinc(ν_x Δx) sinc(ν_y Δy)`: how far the staircase of
    /// the samples is from the smooth field they sample (the cell rule's error for a smooth
    /// field).
    pub staircase: f64,
    /// The number of axes (1 or 2).
    pub dims: usize,
}

/// Energy fraction left out of [`FieldSpectrum::bandwidth`].
const BANDWIDTH_TAIL: f64 = 1e-12;

impl FieldSpectrum {
    /// The spectrum of a 1D field.
    pub fn of_1d(field: ndarray::ArrayView1<Complex64>) -> Self {
        let n = field.len();
        let view = field
            .into_shape_with_order((1, n))
            .unwrap_or_else(|_| unreachable!());
        let mut s = Self::of_2d(view);
        s.bandwidth = [s.bandwidth[1], 0.0];
        s.dims = 1;
        s
    }

    /// The spectrum of a 2D field (array order `[y, x]`).
    pub fn of_2d(field: ArrayView2<Complex64>) -> Self {
        let (ny, nx) = field.dim();
        let pool = crate::math::buffers::caches_f64();
        let mut buf = pool.take(ny * nx);
        for (b, v) in buf.iter_mut().zip(field.iter()) {
            *b = *v;
        }
        crate::math::buffers::fft2(&mut buf, ny, nx, FftDirection::Forward);
        // |ν|/Nyquist of bin p of a length-n DFT.
        let ratio = |p: usize, n: usize| {
            if n <= 1 {
                0.0
            } else {
                let q = if p <= n / 2 { p } else { n - p } as f64;
                2.0 * q / n as f64
            }
        };
        // Per axis: the ratio and the staircase factor sinc(ratio/2) of every bin, once.
        let axis = |n: usize| -> Vec<(f64, f64)> {
            (0..n)
                .map(|p| {
                    let r = ratio(p, n);
                    (r, sinc(0.5 * r))
                })
                .collect()
        };
        let (ay, ax) = (axis(ny), axis(nx));
        let (mut total, mut tail, mut stair) = (0.0, 0.0, 0.0);
        // Energy per |bin| along each axis, for the bandwidths.
        let mut ex = vec![0.0; nx / 2 + 1];
        let mut ey = vec![0.0; ny / 2 + 1];
        for (i, &(ry, sy)) in ay.iter().enumerate() {
            let qy = if i <= ny / 2 { i } else { ny - i };
            for (j, &(rx, sx)) in ax.iter().enumerate() {
                let qx = if j <= nx / 2 { j } else { nx - j };
                let e = buf[i * nx + j].norm_sqr();
                total += e;
                if rx > 0.5 || ry > 0.5 {
                    tail += e;
                }
                let s = 1.0 - sx * sy;
                stair += e * s * s;
                ex[qx] += e;
                ey[qy] += e;
            }
        }
        pool.give(buf);
        let band = |e: &[f64], n: usize| {
            if n <= 1 || total == 0.0 {
                return 0.0;
            }
            let mut above = total;
            for (q, v) in e.iter().enumerate() {
                above -= v;
                if above <= BANDWIDTH_TAIL * total {
                    return (2.0 * q as f64 / n as f64).min(1.0);
                }
            }
            1.0
        };
        let (tail_fraction, staircase) = if total > 0.0 {
            (tail / total, (stair / total).sqrt())
        } else {
            (0.0, 0.0)
        };
        Self {
            tail_fraction,
            bandwidth: [band(&ey, ny), band(&ex, nx)],
            staircase,
            dims: 2,
        }
    }

    /// The reference this field fits: [`ErrorReference::Samples`] when its energy above half the
    /// Nyquist frequency is at most `tolerance²` (the samples resolve it to within the
    /// tolerance), [`ErrorReference::Cells`] otherwise (edges the samples do not resolve).
    pub fn reference(&self, tolerance: f64) -> ErrorReference {
        if self.tail_fraction <= tolerance * tolerance {
            ErrorReference::Samples
        } else {
            ErrorReference::Cells
        }
    }

    /// The per-axis bandwidths in array order, over Nyquist.
    fn bandwidths(&self) -> &[f64] {
        &self.bandwidth[..self.dims]
    }
}

/// `sin(πx)/(πx)`.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0
    } else {
        let p = std::f64::consts::PI * x;
        p.sin() / p
    }
}

/// A plan's predicted relative L2 error (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PredictedError {
    /// `discretisation + rounding`; `None` where no prediction can be made
    /// ([`PredictedError::unavailable`] says why).
    pub relative_l2: Option<f64>,
    /// The method's and sampling rule's error against the reference.
    pub discretisation: f64,
    /// Floating-point rounding.
    pub rounding: f64,
    /// What the prediction is measured against.
    pub reference: ErrorReference,
    /// Fresnel kernels: the paraxial model's difference from the RS-I kernel (white input), not
    /// part of `relative_l2`.
    pub paraxial: Option<f64>,
    /// Why there is no prediction.
    pub unavailable: Option<String>,
}

impl fmt::Display for PredictedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.relative_l2 {
            Some(v) => write!(
                f,
                "{v:.2e} against the {} reference (discretisation {:.2e}, rounding {:.2e})",
                self.reference.name(),
                self.discretisation,
                self.rounding
            )?,
            None => write!(
                f,
                "none: {}",
                self.unavailable.as_deref().unwrap_or("no prediction")
            )?,
        }
        if let Some(p) = self.paraxial {
            write!(f, "; the Fresnel kernel differs from RS-I by {p:.2e}")?;
        }
        Ok(())
    }
}

/// Offsets near zero taken one by one (each side), and bins for the rest (each side): 2D.
const CORE_2D: usize = 4;
const BINS_2D: usize = 12;
/// The same in 1D.
const CORE_1D: usize = 16;
const BINS_1D: usize = 160;

/// A subsample of one axis' kernel offsets: table indices with the pair counts and the number of
/// offsets each stands for.
#[derive(Debug, Default)]
struct AxisSample {
    index: Vec<usize>,
    offset: Vec<f64>,
    pairs: Vec<f64>,
    count: Vec<f64>,
}

impl AxisSample {
    fn new(a: &Axis, core: usize, bins: usize) -> Self {
        let offs = a.kernel_offsets();
        let l = offs.len();
        let (ni, no) = (a.input.len(), a.output.len());
        let pairs_at = |t: usize| (t + 1).min(ni).min(no).min(l - t) as f64;
        let t0 = (0..l)
            .min_by(|&i, &j| offs[i].abs().total_cmp(&offs[j].abs()))
            .unwrap_or(0);
        let lo = t0.saturating_sub(core);
        let hi = (t0 + core + 1).min(l);
        let mut s = Self::default();
        let mut push = |u: usize, v: usize| {
            let mid = (u + v - 1) / 2;
            s.index.push(mid);
            s.offset.push(offs[mid]);
            s.pairs.push((u..v).map(pairs_at).sum());
            s.count.push((v - u) as f64);
        };
        let binned = |a0: usize, b0: usize, push: &mut dyn FnMut(usize, usize)| {
            let n = b0 - a0;
            let nb = bins.min(n);
            for k in 0..nb {
                let (u, v) = (a0 + k * n / nb, a0 + (k + 1) * n / nb);
                if v > u {
                    push(u, v);
                }
            }
        };
        binned(0, lo, &mut push);
        for t in lo..hi {
            push(t, t + 1);
        }
        binned(hi, l, &mut push);
        s
    }
}

/// How a table's values are obtained on the subsample.
#[derive(Clone, Copy, PartialEq)]
enum Rule {
    Point,
    Cell,
}

/// The weighted kernel value `Δ^d h` (point) or `∫_cell h` (cell) at offsets `(oy, ox)`.
fn table_value(
    k: &Kernel,
    rule: Rule,
    one_d: bool,
    (oy, dy): (f64, f64),
    (ox, dx): (f64, f64),
) -> Complex64 {
    match (one_d, rule) {
        (true, Rule::Point) => k.eval1(ox) * dx,
        (true, Rule::Cell) => k.cell1(ox, dx) * dx,
        (false, Rule::Point) => k.eval2(ox, oy) * (dx * dy),
        (false, Rule::Cell) => k.cell2(ox, oy, dx, dy) * (dx * dy),
    }
}

/// The plan's axes as `(y, x)` subsamples (a 1D plan has a single y entry of weight 1).
struct Samples2 {
    y: AxisSample,
    x: AxisSample,
    dy: f64,
    dx: f64,
    one_d: bool,
}

impl Samples2 {
    fn new(plan: &Plan) -> Self {
        let one_d = plan.axes.len() == 1;
        let (core, bins) = if one_d {
            (CORE_1D, BINS_1D)
        } else {
            (CORE_2D, BINS_2D)
        };
        let ax = &plan.axes[plan.axes.len() - 1];
        let x = AxisSample::new(ax, core, bins);
        let (y, dy) = if one_d {
            (
                AxisSample {
                    index: vec![0],
                    offset: vec![0.0],
                    pairs: vec![1.0],
                    count: vec![1.0],
                },
                1.0,
            )
        } else {
            (
                AxisSample::new(&plan.axes[0], core, bins),
                plan.axes[0].input.spacing(),
            )
        };
        Self {
            y,
            x,
            dy,
            dx: ax.input.spacing(),
            one_d,
        }
    }

    /// The values of `f(iy, ix)` on the subsample, row-major.
    fn map(&self, f: impl Fn(usize, usize) -> Complex64 + Sync) -> Vec<Complex64> {
        let nx = self.x.index.len();
        (0..self.y.index.len() * nx)
            .into_par_iter()
            .map(|i| f(i / nx, i % nx))
            .collect()
    }

    fn table(&self, k: &Kernel, rule: Rule) -> Vec<Complex64> {
        self.map(|iy, ix| {
            table_value(
                k,
                rule,
                self.one_d,
                (self.y.offset[iy], self.dy),
                (self.x.offset[ix], self.dx),
            )
        })
    }

    /// `(Σ c |a − b|², Σ c |b|², Σ n |a|²)` with pair weights `c`, count weights `n`, over the
    /// entries where `keep` holds.
    fn sums(
        &self,
        a: &[Complex64],
        b: &[Complex64],
        keep: impl Fn(usize, usize) -> bool,
    ) -> (f64, f64, f64) {
        let nx = self.x.index.len();
        let (mut num, mut den, mut all) = (0.0, 0.0, 0.0);
        for (i, (va, vb)) in a.iter().zip(b).enumerate() {
            let (iy, ix) = (i / nx, i % nx);
            all += self.y.count[iy] * self.x.count[ix] * va.norm_sqr();
            if !keep(iy, ix) {
                continue;
            }
            let c = self.y.pairs[iy] * self.x.pairs[ix];
            num += c * (va - vb).norm_sqr();
            den += c * vb.norm_sqr();
        }
        (num, den, all)
    }
}

/// The effective kernel of a transfer-function plan on the subsample: the unnormalised inverse
/// DFT `w` of its [`crate::propagation::KernelSpectrum`], read at `(start + t − (N_in − 1)) mod P`
/// per axis. Also returns `Σ_q |w_q|²` over the padded grid (Parseval).
fn spectral_effective(plan: &Plan, s: &Samples2) -> crate::error::Result<(Vec<Complex64>, f64)> {
    let ks = kernel_spectrum(plan)?;
    let (py, px) = ks.padded;
    let (sy, sx) = ks.start;
    let energy = (py * px) as f64 * ks.values.iter().map(|v| v.norm_sqr()).sum::<f64>();
    let c = crate::math::buffers::caches_f64();
    let mut rows = ks.values;
    if px > 1 {
        let inv = c.fft(px, FftDirection::Inverse);
        rows.par_chunks_mut(px).for_each(|r| inv.process(r));
    }
    let (niy, nix) = if plan.axes.len() == 1 {
        (1, plan.axes[0].input.len())
    } else {
        (plan.axes[0].input.len(), plan.axes[1].input.len())
    };
    let wrap = |start: usize, t: usize, n_in: usize, p: usize| {
        (start as i64 + t as i64 - (n_in as i64 - 1)).rem_euclid(p as i64) as usize
    };
    let inv_y = c.fft(py, FftDirection::Inverse);
    let cols: Vec<Vec<Complex64>> =
        s.x.index
            .par_iter()
            .map(|&tx| {
                let jx = wrap(sx, tx, nix, px);
                let mut col: Vec<Complex64> = (0..py).map(|iy| rows[iy * px + jx]).collect();
                if py > 1 {
                    inv_y.process(&mut col);
                }
                col
            })
            .collect();
    let values = s.map(|iy, ix| cols[ix][wrap(sy, s.y.index[iy], niy, py)]);
    Ok((values, energy))
}

/// An axis whose transfer function is sampled by fewer in-band DFT bins than this is "short":
/// the padded period is too small for the kernel it folds (axes of 1–3 samples in the far
/// field), and its prediction compares the periodic kernel with the point samples instead.
pub const MIN_BAND_BINS: usize = 8;

/// In-band DFT bins along one padded axis of a transfer-function plan.
fn band_bins(plan: &Plan, a: &Axis) -> usize {
    let limit = crate::propagation::diagnostics::band_limit(&plan.kernel, a);
    (0..a.padded)
        .filter(|&p| {
            crate::propagation::diagnostics::fftfreq(p, a.padded, a.input.spacing()).abs() < limit
        })
        .count()
}

/// A transfer-function plan against a smooth field of the given bandwidths (over Nyquist, per
/// axis): the share of the field's band (equal weight on every padded bin inside it) that the
/// band limit removes. On a short axis ([`MIN_BAND_BINS`]) the periodic effective kernel is
/// instead compared with the point samples on the windows' offsets (white input, as the cells
/// reference does), which sees the wrap-around of a padded period too small for the kernel.
fn spectral_vs_smooth(plan: &Plan, s: &Samples2, bandwidths: &[f64]) -> crate::error::Result<f64> {
    use crate::propagation::diagnostics::fftfreq;
    if plan.axes.iter().any(|a| band_bins(plan, a) < MIN_BAND_BINS) {
        let (eff, _) = spectral_effective(plan, s)?;
        let p = s.table(&plan.kernel, Rule::Point);
        let (num, den, _) = s.sums(&eff, &p, |_, _| true);
        return Ok(if den > 0.0 {
            WHITE_MARGIN * (num / den).sqrt()
        } else {
            f64::NAN
        });
    }
    use crate::propagation::diagnostics::{band_limit, in_band};
    let one_d = plan.axes.len() == 1;
    let (py, px) = if one_d {
        (1, plan.axes[0].padded)
    } else {
        (plan.axes[0].padded, plan.axes[1].padded)
    };
    // The band limit the plan's transfer function is cut at (the same test as its spectrum's).
    let limits: Vec<f64> = plan
        .axes
        .iter()
        .map(|a| band_limit(&plan.kernel, a))
        .collect();
    let (dy, dx) = if one_d {
        (1.0, plan.axes[0].input.spacing())
    } else {
        (plan.axes[0].input.spacing(), plan.axes[1].input.spacing())
    };
    let (by, bx) = if one_d {
        (1.0, bandwidths[0])
    } else {
        (bandwidths[0], bandwidths[1])
    };
    // A bin is in the field's band when |ν| ≤ b·Nyquist on each axis (an axis of one bin: its
    // only bin).
    let inside = |p: usize, n: usize, d: f64, b: f64| {
        n <= 1 || fftfreq(p, n, d).abs() <= b.max(1e-9) * 0.5 / d * (1.0 + 1e-12)
    };
    let k = plan.kernel;
    // The bins in the field's band, per axis (fftfreq once per bin, not per pair).
    let band = |n: usize, d: f64, b: f64| -> Vec<f64> {
        (0..n)
            .filter(|&p| inside(p, n, d, b))
            .map(|p| fftfreq(p, n, d))
            .collect()
    };
    let (nuys, nuxs) = (band(py, dy, by), band(px, dx, bx));
    let (mut lost, mut total) = (0.0, 0.0);
    for &nuy in &nuys {
        for &nux in &nuxs {
            // |H|²: in 2D from its closed form (no phase to evaluate).
            let e = if one_d {
                k.transfer1(nux).norm_sqr()
            } else {
                k.transfer2_power(nux, nuy)
            };
            total += e;
            let kept = if one_d {
                in_band(k.kind(), &[nux], &limits)
            } else {
                in_band(k.kind(), &[nuy, nux], &limits)
            };
            if !kept {
                lost += e;
            }
        }
    }
    Ok(if total > 0.0 {
        (lost / total).sqrt()
    } else {
        f64::NAN
    })
}

/// Unit round-off of a precision.
fn unit_roundoff(p: Precision) -> f64 {
    match p {
        Precision::F64 => f64::EPSILON / 2.0,
        Precision::F32 => f64::from(f32::EPSILON) / 2.0,
    }
}

/// The largest phase (turns, beyond the carrier `e^{jkz}`, which is reduced exactly) that the
/// plan evaluates: the kernel's excess phase at the largest offset, or the transfer function's
/// at its band limit. Evaluated in f64, it carries an absolute error of about `u₆₄` times it.
fn max_phase_turns(plan: &Plan) -> f64 {
    let k = plan.kernel;
    let (lam, z) = (k.wavelength(), k.z());
    if plan.method.samples_kernel() {
        let rho2: f64 = plan.axes.iter().map(|a| a.max_offset().powi(2)).sum();
        return match k.kind() {
            KernelKind::Fresnel => rho2 / (2.0 * z * lam),
            KernelKind::Rsd | KernelKind::Rs1 => {
                let r = (rho2 + z * z).sqrt();
                rho2 / ((r + z) * lam)
            }
        };
    }
    let nu2: f64 = plan
        .axes
        .iter()
        .map(|a| crate::propagation::diagnostics::band_limit(&k, a).powi(2))
        .sum();
    match k.kind() {
        KernelKind::Fresnel => 0.5 * lam * z * nu2,
        KernelKind::Rsd | KernelKind::Rs1 => {
            let nu2 = nu2.min(1.0 / (lam * lam));
            let q = (1.0 / (lam * lam) - nu2).max(0.0).sqrt();
            z * nu2 / (1.0 / lam + q)
        }
    }
}

/// The rounding part: see the [module docs](self). `all` is the padded output's energy per unit
/// input energy, `den` the window's.
fn rounding(plan: &Plan, all: f64, den: f64) -> f64 {
    let u = unit_roundoff(plan.precision);
    let io = match plan.precision {
        Precision::F64 => 0.0,
        Precision::F32 => 2.0 * unit_roundoff(Precision::F32),
    };
    // The direct sum is compensated, but its kernel samples carry their own rounding, which the
    // sum's cancellation amplifies as the FFT's does: the same form, over the table's length.
    let p: f64 = if plan.method == PropagationMethod::Direct {
        plan.axes
            .iter()
            .map(|a| (a.input.len() + a.output.len() - 1) as f64)
            .product()
    } else {
        plan.axes.iter().map(|a| a.padded as f64).product()
    };
    let n_in: f64 = plan.axes.iter().map(|a| a.input.len() as f64).product();
    let n_out: f64 = plan.axes.iter().map(|a| a.output.len() as f64).product();
    let amp = if den > 0.0 {
        (n_in * n_out * all / (p * den)).sqrt().max(1.0)
    } else {
        1.0
    };
    let u = if plan.method == PropagationMethod::Direct {
        unit_roundoff(Precision::F64)
    } else {
        u
    };
    let phase = std::f64::consts::TAU * unit_roundoff(Precision::F64) * max_phase_turns(plan);
    u * (32.0 + 4.0 * p.log2().max(1.0)) * amp + phase + io
}

/// Whether the point samples alias anywhere in the windows.
fn point_samples_alias(plan: &Plan) -> bool {
    crate::propagation::diagnostics::point_aliased_fraction(&plan.kernel, &plan.axes) > 0.0
}

/// `2 Σ_a |H(1/Δ_a − ν_f)| / |H(ν_f)|` over the axes whose `1/Δ_a − ν_f` is evanescent (the
/// leading alias of the trapezoid rule for a field of bandwidth `ν_f`).
fn trapezoid_alias(plan: &Plan, bandwidths: &[f64]) -> f64 {
    let k = plan.kernel;
    let one_d = plan.axes.len() == 1;
    let h = |nu: f64| {
        if one_d {
            k.transfer1(nu).norm()
        } else {
            k.transfer2(nu, 0.0).norm()
        }
    };
    plan.axes
        .iter()
        .zip(bandwidths)
        .map(|(a, &b)| {
            let d = a.input.spacing();
            // A field with content above half Nyquist is not smooth at its sampling: for it the
            // samples reference is the point sum itself, and the term is taken at half Nyquist.
            let nu_f = 0.5 * b.clamp(1e-3, DEFAULT_BANDWIDTH_FRACTION) / d;
            let nu_a = 1.0 / d - nu_f;
            if k.kind() == KernelKind::Fresnel || nu_a <= 1.0 / k.wavelength() {
                return 0.0;
            }
            let (top, bottom) = (h(nu_a), h(nu_f));
            if bottom > 0.0 {
                2.0 * top / bottom
            } else {
                f64::INFINITY
            }
        })
        .sum()
}

/// `1 − Π_a sinc(ν_f,a Δ_a)`: the staircase error of a field at its bandwidth.
fn staircase_at(bandwidths: &[f64]) -> f64 {
    1.0 - bandwidths.iter().map(|&b| sinc(0.5 * b)).product::<f64>()
}

/// The Fresnel kernel's difference from the RS-I kernel it approximates (white input).
fn paraxial(plan: &Plan, s: &Samples2) -> Option<f64> {
    let k = plan.kernel;
    if k.kind() != KernelKind::Fresnel {
        return None;
    }
    let rs1 = Kernel::new(KernelKind::Rs1, k.wavelength(), k.z(), k.direction()).ok()?;
    let (a, b) = (s.table(&k, Rule::Point), s.table(&rs1, Rule::Point));
    let (num, den, _) = s.sums(&a, &b, |_, _| true);
    (den > 0.0 && num.is_finite()).then(|| WHITE_MARGIN * (num / den).sqrt())
}

/// The discretisation error and the energies the rounding estimate needs: `(error, window
/// energy, padded energy)` per unit input energy, or why there is no prediction.
type Part = std::result::Result<(f64, f64, f64), String>;

/// Against the cells reference: the white-input comparison of the effective kernel with the
/// cell integrals.
fn cells_part(plan: &Plan, s: &Samples2, rule: Rule) -> Part {
    let k = plan.kernel;
    let sampled = plan.method.samples_kernel();
    let (eff, padded) = if sampled {
        (s.table(&k, rule), None)
    } else {
        let (t, e) = spectral_effective(plan, s)
            .map_err(|e| format!("the effective kernel could not be formed: {e}"))?;
        (t, Some(e))
    };
    let g = if rule == Rule::Cell && sampled {
        eff.clone()
    } else {
        s.table(&k, Rule::Cell)
    };
    let (num, den, all) = s.sums(&eff, &g, |_, _| true);
    let quad = if rule == Rule::Cell || !sampled {
        QUADRATURE_REL
    } else {
        0.0
    };
    if den <= 0.0 {
        return Err("the reference kernel vanishes on the windows".to_string());
    }
    Ok((
        WHITE_MARGIN * (num / den).sqrt() + quad,
        den,
        padded.unwrap_or(all),
    ))
}

/// Against the samples reference (a smooth field of the given bandwidths).
fn samples_part(
    plan: &Plan,
    s: &Samples2,
    rule: Rule,
    field: Option<&FieldSpectrum>,
    bandwidths: &[f64],
) -> Part {
    let k = plan.kernel;
    let aliased = point_samples_alias(plan);
    let sampled = plan.method.samples_kernel();
    if sampled && aliased {
        return Err(
            "the kernel oscillates faster than the samples within the windows, so \
                    neither its point samples nor its cell integrals are a reference for a \
                    smooth field (use --field-model cells, or --method asm)"
                .to_string(),
        );
    }
    // The energies for the rounding estimate, from the point samples.
    let p = s.table(&k, Rule::Point);
    let (_, den, all) = s.sums(&p, &p, |_, _| true);
    let d = match (sampled, rule) {
        (true, Rule::Point) => trapezoid_alias(plan, bandwidths),
        (true, Rule::Cell) => {
            let stair = field.map_or_else(|| staircase_at(bandwidths), |f| f.staircase);
            STAIRCASE_MARGIN * stair + QUADRATURE_REL
        }
        (false, _) => spectral_vs_smooth(plan, s, bandwidths)
            .map_err(|e| format!("the transfer function could not be formed: {e}"))?,
    };
    Ok((d, den, all))
}

/// The predicted error of `plan` (see the [module docs](self)), with the input field's spectrum
/// when it is known.
pub(super) fn predict(plan: &Plan, field: Option<&FieldSpectrum>) -> PredictedError {
    let s = Samples2::new(plan);
    let rule = if plan.sampling == Sampling::Cell {
        Rule::Cell
    } else {
        Rule::Point
    };
    let bandwidths: Vec<f64> = match field {
        Some(f) if f.dims == plan.axes.len() => f.bandwidths().to_vec(),
        _ => vec![DEFAULT_BANDWIDTH_FRACTION; plan.axes.len()],
    };
    let part = match plan.reference {
        ErrorReference::Cells => cells_part(plan, &s, rule),
        ErrorReference::Samples => samples_part(plan, &s, rule, field, &bandwidths),
    };
    let mut out = PredictedError {
        reference: plan.reference,
        paraxial: paraxial(plan, &s),
        ..PredictedError::default()
    };
    // The 1D RS-I kernel (point or cell) and the 1D RSD transfer function evaluate Hankel
    // functions.
    let special = plan.axes.len() == 1
        && match plan.kernel.kind() {
            KernelKind::Rs1 => plan.method.samples_kernel(),
            KernelKind::Rsd => !plan.method.samples_kernel(),
            KernelKind::Fresnel => false,
        };
    match part {
        Ok((disc, den, all)) if disc.is_finite() && den > 0.0 => {
            out.discretisation = disc + if special { SPECIAL_REL } else { 0.0 };
            out.rounding = rounding(plan, all, den);
            out.relative_l2 = Some(out.discretisation + out.rounding);
        }
        Ok(_) => {
            out.unavailable =
                Some("the reference kernel vanishes or is not finite on the windows".to_string());
        }
        Err(why) => out.unavailable = Some(why),
    }
    out
}
