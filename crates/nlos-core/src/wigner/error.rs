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

use ndarray::ArrayView1;
use num_complex::Complex64;

use crate::error::Result;
use crate::propagation::error::FieldSpectrum;
use crate::propagation::grid::Grid1;
use crate::wigner::wdf1d::{WdfOptions, layout};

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
