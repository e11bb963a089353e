//! The predicted error of a 1D WDF computation ([`predicted_error`], issue 12), before it runs.
//!
//! **ν marginal** (`Σ_q W[i,q] Δν = |f_i|²`): an identity of the discrete WDF (only the lag
//! `m = 0` survives the ν sum), so its error is the f64 rounding of the lag FFTs (length `M`)
//! and, alias-free, of the 2× upsampling (length `2N`); bounded as
//! `u (8 + 4 log₂ M + 4 log₂ 2N) · Σ|f|² / √(Σ|f|⁴)`, the last factor bounding how much larger a
//! row's lag sequence can be than its own `|f_i|²` (`Σ_i Σ_m |f_{i+m} f_{i−m}|² ≤ (Σ|f|²)²`).
//!
//! **x marginal** (`Σ_i W[i,q] Δx = |F(ν_q)|²`): no number is predicted, and the reason is
//! given: a pseudo-WDF's lag window smooths along ν by construction; the plain WDF aliases the
//! signal's content above `1/(4Δ)` (its energy share is
//! [`WdfPredictedError::aliased_energy_fraction`], from one FFT of the input; the reason names it
//! above `ε₆₄`); and even a band-limited signal's x marginal depends on its values
//! at the window edges, where the lag sums stop (measured up to 3e-3 for a plane wave filling the
//! window, 1e-15 for a field that vanishes there) — `nlos wdf` measures it instead.
//!
//! **Fresnel propagation by shear** ([`shear_predicted_error`], paper Eq. 9,
//! [`crate::wigner::ops::fresnel_shear`]): against the continuous WDF of the Fresnel-propagated
//! field at the sample points. The discrete WDF's rows sample the continuous one exactly (for a
//! signal band-limited within its ν span and vanishing at the window ends), but its ν columns,
//! as functions of x, reach x-frequencies up to `1/Δ` — the cross terms of spectral components
//! `ν₁, ν₂` oscillate at `ν₁ − ν₂` — while the rows are `Δ` apart: the part above `1/(2Δ)`
//! aliases, and the Fourier shift by `s = λzν/Δ` samples moves it with the phase error
//! `e^{j2πs}`. By Moyal's identity that part's share of `∫∫W²` is
//! `E = ∫∫_{|ν₁−ν₂| ≥ 1/(2Δ)} |F(ν₁)|²|F(ν₂)|² / (∫|F|²)²`, summed from one zero-padded FFT of
//! the input (prefix sums of non-negative terms: no cancellation), so the error is at most
//! `2·max_q|sin(π s_q)|·√E·∫|f|²` absolute, plus rounding and a term for the input's values at
//! the window ends; relative to the output's own norm less that bound. What leaves the window is
//! not an error: the WDF on the window is still exact there.

use ndarray::ArrayView1;
use num_complex::Complex64;

use rustfft::FftDirection;

use crate::error::{Result, positive_finite};
use crate::math::buffers::caches_f64;
use crate::propagation::error::FieldSpectrum;
use crate::propagation::fast_len;
use crate::propagation::grid::Grid1;
use crate::wigner::wdf1d::{Wdf, WdfOptions, layout};

/// The predicted error of a WDF (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct WdfPredictedError {
    /// Bound on `‖Σ_q W Δν − |f|²‖ / ‖|f|²‖` (f64 rounding).
    pub nu_marginal: f64,
    /// The signal's energy above `1/(4Δ)` as a fraction: what the plain WDF aliases.
    pub aliased_energy_fraction: f64,
    /// Why the x marginal's error is not predicted.
    pub x_marginal_unavailable: &'static str,
    /// The lag FFT length `M`.
    pub lag_fft_len: usize,
}

/// Why the x marginal is not predicted, by case.
const PSEUDO: &str = "a pseudo-WDF's lag window smooths along ν: its x marginal is not |F|² by \
                      construction";
const ALIASED: &str = "the plain WDF aliases the signal's content above 1/(4Δ) into its ν span \
                       (see aliased_energy_fraction; the alias-free WDF does not)";
const EDGES: &str = "it depends on the signal's values at the window edges, where the lag sums \
                     stop (exact to rounding for a field that vanishes there): measured instead";

/// The predicted error of `wdf(signal, grid, opts)`. Errors as [`crate::wigner::wdf1d::wdf`]
/// does for a bad lag window.
pub fn predicted_error(
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
    opts: &WdfOptions,
) -> Result<WdfPredictedError> {
    let n = signal.len().max(1);
    let lay = layout(n, grid, opts)?;
    let u = f64::EPSILON / 2.0;
    let m = lay.m_len as f64;
    let up = if opts.alias_free {
        4.0 * (2.0 * n as f64).log2()
    } else {
        0.0
    };
    let e2: f64 = signal.iter().map(|c| c.norm_sqr()).sum();
    let e4: f64 = signal.iter().map(|c| c.norm_sqr().powi(2)).sum();
    let spread = if e4 > 0.0 { e2 / e4.sqrt() } else { 1.0 };
    let aliased = if signal.is_empty() {
        0.0
    } else {
        FieldSpectrum::of_1d(signal).tail_fraction
    };
    let x_marginal_unavailable = if opts.lag_window.is_some() {
        PSEUDO
    } else if !opts.alias_free && aliased > f64::EPSILON {
        ALIASED
    } else {
        EDGES
    };
    Ok(WdfPredictedError {
        nu_marginal: u * (8.0 + 4.0 * m.max(2.0).log2() + up) * spread,
        aliased_energy_fraction: aliased,
        x_marginal_unavailable,
        lag_fft_len: lay.m_len,
    })
}

/// The predicted error of a Fresnel shear (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ShearPredictedError {
    /// Bound on `‖W_o − W_ref‖ / ‖W_ref‖` (Frobenius, on the output's samples) against the
    /// continuous WDF of the Fresnel-propagated field; `None` where no bound holds
    /// ([`ShearPredictedError::unavailable`] says why).
    pub relative_l2: Option<f64>,
    /// `E`: the share of `∫∫W²` at x-frequencies of `1/(2Δ)` and above, which the rows alias.
    pub x_aliased_fraction: f64,
    /// `max_q |sin(π λzν_q/Δ)|`: how far the shifts are from whole samples (0: every shift is a
    /// whole number of samples, and aliasing costs nothing).
    pub shift_factor: f64,
    /// The input's larger end sample over its largest, `|f|` (the WDF is that of a field that
    /// vanishes outside the window).
    pub edge_ratio: f64,
    /// Absolute bound over `∫|f|²`: aliasing `2·shift_factor·√E`.
    pub aliasing: f64,
    /// Absolute bound over `∫|f|²`: f64 rounding of the WDF and the shift FFTs.
    pub rounding: f64,
    /// Absolute bound over `∫|f|²`: the window ends, `8·edge_ratio`.
    pub edges: f64,
    /// Why there is no bound.
    pub unavailable: Option<String>,
}

/// Above this [`ShearPredictedError::edge_ratio`] no bound is given: the WDF is that of a field
/// cut at the window ends.
pub const SHEAR_EDGE_MAX: f64 = 1e-4;

/// The share of `∫∫W²` of the WDF of `signal` (spacing `dx`) at x-frequencies `≥ 1/(2Δ)`:
/// `Σ_{|k₁−k₂| ≥ N} P₁P₂ / (ΣP)²` over the `2N` bins of the zero-padded DFT (`P = |F|²`,
/// bins `1/(2NΔ)` apart, so `N` bins are `1/(2Δ)`).
pub fn x_aliased_fraction(signal: ArrayView1<Complex64>) -> f64 {
    let n = signal.len();
    if n < 2 {
        return 0.0;
    }
    let l = 2 * n;
    let mut buf = vec![Complex64::new(0.0, 0.0); l];
    for (b, v) in buf.iter_mut().zip(signal.iter()) {
        *b = *v;
    }
    caches_f64().fft(l, FftDirection::Forward).process(&mut buf);
    // Frequency order: k = −N … N−1 at index k + N.
    let p: Vec<f64> = (0..l).map(|i| buf[(i + n) % l].norm_sqr()).collect();
    let mut pre = vec![0.0; l + 1]; // pre[j] = Σ_{t < j} P_t
    for i in 0..l {
        pre[i + 1] = pre[i] + p[i];
    }
    let mut suf = vec![0.0; l + 1]; // suf[j] = Σ_{t ≥ j} P_t
    for i in (0..l).rev() {
        suf[i] = suf[i + 1] + p[i];
    }
    let total = pre[l];
    if total <= 0.0 {
        return 0.0;
    }
    let hi: f64 = (0..l)
        .map(|i| {
            let below = if i >= n { pre[i - n + 1] } else { 0.0 };
            let above = if i + n < l { suf[i + n] } else { 0.0 };
            p[i] * (below + above)
        })
        .sum();
    (hi / (total * total)).clamp(0.0, 1.0)
}

/// The predicted error of `fresnel_shear(&wdf(signal, grid, opts), wavelength_m, z_m)`, given its
/// output `sheared` (whose norm is the denominator). Errors: a bad wavelength or z, or a bad lag
/// window (as [`crate::wigner::wdf1d::wdf`]).
pub fn shear_predicted_error(
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
    opts: &WdfOptions,
    wavelength_m: f64,
    z_m: f64,
    sheared: &Wdf,
) -> Result<ShearPredictedError> {
    let wavelength = positive_finite("wavelength (m)", wavelength_m)?;
    let z = positive_finite("z (m)", z_m)?;
    let n = signal.len().max(1);
    let lay = layout(n, grid, opts)?;
    let dx = grid.spacing();
    let peak = signal.iter().map(|c| c.norm()).fold(0.0, f64::max);
    let ends = match (signal.first(), signal.last()) {
        (Some(a), Some(b)) => a.norm().max(b.norm()),
        _ => 0.0,
    };
    let edge_ratio = if peak > 0.0 { ends / peak } else { 0.0 };
    let e = x_aliased_fraction(signal);
    let shift_factor = (0..sheared.values.ncols())
        .map(|q| {
            (std::f64::consts::PI * wavelength * z * sheared.nu(q) / dx)
                .sin()
                .abs()
        })
        .fold(0.0, f64::max);
    let u = f64::EPSILON / 2.0;
    let l = fast_len(2 * sheared.values.nrows().max(1)) as f64;
    let rounding = u
        * (8.0
            + 4.0 * (lay.m_len.max(2) as f64).log2()
            + 4.0 * (2.0 * n as f64).log2()
            + 6.0 * l.log2());
    let aliasing = 2.0 * shift_factor * e.sqrt();
    let edges = 8.0 * edge_ratio;
    let mut out = ShearPredictedError {
        relative_l2: None,
        x_aliased_fraction: e,
        shift_factor,
        edge_ratio,
        aliasing,
        rounding,
        edges,
        unavailable: None,
    };
    let aliased_nu = FieldSpectrum::of_1d(signal).tail_fraction;
    out.unavailable = if peak == 0.0 {
        Some("the input is zero: so is its propagated WDF, and no relative error is defined".into())
    } else if opts.lag_window.is_some() {
        Some(
            "a pseudo-WDF's lag window smooths along ν, and the shear does not commute with that \
             smoothing: the result is not the pseudo-WDF of the propagated field"
                .into(),
        )
    } else if !opts.alias_free && aliased_nu > f64::EPSILON {
        Some(format!(
            "the plain WDF aliases the input's content above 1/(4Δ) (energy share {aliased_nu:.2e}) \
             into its ν span, and the shear moves the aliases to the wrong place: use the \
             alias-free WDF"
        ))
    } else if edge_ratio > SHEAR_EDGE_MAX {
        Some(format!(
            "the input does not vanish at the window ends (end sample {edge_ratio:.2e} of the \
             largest, above {SHEAR_EDGE_MAX:e}): its WDF is that of a field cut there; zero-pad \
             the input"
        ))
    } else {
        None
    };
    if out.unavailable.is_some() {
        return Ok(out);
    }
    // Absolute bound in units of ‖W‖ = ∫|f|² dx (Moyal), against the output's own norm.
    let energy: f64 = signal.iter().map(|c| c.norm_sqr()).sum::<f64>() * dx;
    let bound = (aliasing + rounding + edges) * energy;
    let norm = (sheared.values.iter().map(|v| v * v).sum::<f64>()
        * sheared.dx_m
        * sheared.dnu_cycles_per_m)
        .sqrt();
    if norm > 2.0 * bound {
        out.relative_l2 = Some(bound / (norm - bound));
    } else {
        out.unavailable = Some(format!(
            "the propagated WDF on the window (norm {norm:.3e}) is not larger than twice its \
             possible error ({bound:.3e}): the x-aliased share of the input's WDF is {e:.2e}, or \
             most of the field left the window"
        ));
    }
    Ok(out)
}

/// Bound on the relative L2 (Frobenius) error of `w_a = wdf(a, grid, opts)` (alias-free, no lag
/// window) against the continuous WDF of the field `b` that the samples `a` stand for, given
/// `‖a − b‖ ≤ field_error·‖b‖` (for instance a spatial propagator's predicted error): the WDF is
/// bilinear and a discrete cross-WDF obeys `‖W_gh‖ ≤ 2Δ‖g‖‖h‖` (Parseval over the lag FFT;
/// each sample pair enters once), so
/// `‖W_a − W_b‖ ≤ 2Δ‖a − b‖(‖a‖ + ‖b‖)`, with `‖b‖ ≤ ‖a‖/(1 − e)`; plus f64 rounding and the
/// window-end term of [`shear_predicted_error`], over `‖w_a‖` less the bound. `None` where
/// `field_error ≥ 1/2`, the options are not alias-free without a lag window, `a` is zero or
/// does not vanish at the window ends ([`SHEAR_EDGE_MAX`]), or the bound is not below half of
/// `‖w_a‖`.
pub fn wdf_error_from_field_error(
    a: ArrayView1<Complex64>,
    grid: &Grid1,
    opts: &WdfOptions,
    field_error: f64,
    w_a: &Wdf,
) -> Option<f64> {
    if !(opts.alias_free && opts.lag_window.is_none() && (0.0..0.5).contains(&field_error)) {
        return None;
    }
    let n = a.len().max(1);
    let lay = layout(n, grid, opts).ok()?;
    let peak = a.iter().map(|c| c.norm()).fold(0.0, f64::max);
    let ends = match (a.first(), a.last()) {
        (Some(x), Some(y)) => x.norm().max(y.norm()),
        _ => 0.0,
    };
    if peak == 0.0 || ends / peak > SHEAR_EDGE_MAX {
        return None;
    }
    let dx = grid.spacing();
    let na = a.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
    let nb = na / (1.0 - field_error);
    let u = f64::EPSILON / 2.0;
    let rounding =
        u * (8.0 + 4.0 * (lay.m_len.max(2) as f64).log2() + 4.0 * (2.0 * n as f64).log2());
    let energy = dx * na * na;
    let bound = 2.0 * dx * field_error * nb * (na + nb) + (rounding + 8.0 * ends / peak) * energy;
    let norm =
        (w_a.values.iter().map(|v| v * v).sum::<f64>() * w_a.dx_m * w_a.dnu_cycles_per_m).sqrt();
    (norm > 2.0 * bound).then(|| bound / (norm - bound))
}
