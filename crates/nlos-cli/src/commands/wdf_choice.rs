//! `nlos wdf --tolerance / --explain` and its `predicted_error` (issue 12): the alias-free and
//! the plain WDF as candidates. The plain one (half the lag FFT length and half the ν span) is
//! taken where the signal's energy above `1/(4Δ)`, which it would alias, is at most the
//! tolerance squared; a `--plain` above that warns.

use ndarray::ArrayView1;
use nlos_core::propagation::plan::DEFAULT_TOLERANCE;
use nlos_core::wigner::error::{WdfPredictedError, predicted_error};
use nlos_core::wigner::wdf1d::WdfOptions;
use nlos_core::{Complex64, Grid1};
use serde::Serialize;

use crate::args::WdfArgs;
use crate::report::finite;

/// `predicted_error` in the JSON report of `nlos wdf`.
#[derive(Debug, Clone, Serialize)]
pub struct WdfPredictedReport {
    /// Bound on the ν marginal's relative L2 error against |f|² (f64 rounding).
    pub nu_marginal_rel_error: Option<f64>,
    /// Not predicted: see `x_marginal_unavailable` (`x_marginal_rel_error` is measured).
    pub x_marginal_rel_error: Option<f64>,
    pub x_marginal_unavailable: &'static str,
    /// The signal's energy above 1/(4Δ), which the plain WDF aliases.
    pub aliased_energy_fraction: Option<f64>,
    pub lag_fft_len: usize,
}

impl From<&WdfPredictedError> for WdfPredictedReport {
    fn from(p: &WdfPredictedError) -> Self {
        Self {
            nu_marginal_rel_error: finite(p.nu_marginal),
            x_marginal_rel_error: None,
            x_marginal_unavailable: p.x_marginal_unavailable,
            aliased_energy_fraction: finite(p.aliased_energy_fraction),
            lag_fft_len: p.lag_fft_len,
        }
    }
}

/// One WDF considered.
#[derive(Debug, Clone, Serialize)]
pub struct WdfCandidate {
    /// `alias-free` or `plain`.
    pub variant: &'static str,
    pub lag_fft_len: usize,
    /// Rows × lag FFT length: the work, in lag products.
    pub lag_products: usize,
    /// Whether it ran.
    pub chosen: bool,
}

/// The WDF chosen, with its prediction, the candidates, why and any warning.
pub struct WdfChoice {
    pub options: WdfOptions,
    pub predicted: WdfPredictedError,
    pub candidates: Vec<WdfCandidate>,
    pub why: String,
    pub warning: Option<String>,
}

/// Chooses between the alias-free and the plain WDF (module docs); errors as the WDF would for
/// a bad lag window.
pub fn choose(
    args: &WdfArgs,
    tolerance: Option<f64>,
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
) -> nlos_core::Result<WdfChoice> {
    let base = WdfOptions::default().with_lag_window(args.lag_window);
    let af = predicted_error(signal, grid, &base.with_alias_free(true))?;
    let pl = predicted_error(signal, grid, &base.with_alias_free(false))?;
    let tol = tolerance.unwrap_or(DEFAULT_TOLERANCE);
    let aliased = pl.aliased_energy_fraction;
    let plain_ok = aliased <= tol * tol;
    let (plain, why) = if args.plain {
        (true, "--plain".to_string())
    } else if tolerance.is_some() && plain_ok {
        (
            true,
            format!(
                "the signal's energy above 1/(4Δ) ({aliased:.2e}) is at most the tolerance \
                 squared ({:.1e}): the plain WDF, at half the lag FFT length, aliases nothing \
                 that matters",
                tol * tol
            ),
        )
    } else if tolerance.is_some() {
        (
            false,
            format!(
                "the signal's energy above 1/(4Δ) ({aliased:.2e}) exceeds the tolerance squared \
                 ({:.1e}): the plain WDF would alias it",
                tol * tol
            ),
        )
    } else {
        (false, "the default (alias-free)".to_string())
    };
    let warning = (plain && !plain_ok).then(|| {
        format!(
            "the plain WDF aliases the signal's content above 1/(4Δ): {aliased:.2e} of its \
             energy, above the tolerance squared ({:.1e}); its x marginal is not |F|² (drop \
             --plain for the alias-free WDF)",
            tol * tol
        )
    });
    let rows = signal.len();
    let candidates = [("alias-free", &af, !plain), ("plain", &pl, plain)]
        .into_iter()
        .map(|(variant, p, chosen)| WdfCandidate {
            variant,
            lag_fft_len: p.lag_fft_len,
            lag_products: rows * p.lag_fft_len,
            chosen,
        })
        .collect();
    Ok(WdfChoice {
        options: base.with_alias_free(!plain),
        predicted: if plain { pl } else { af },
        candidates,
        why,
        warning,
    })
}

/// The `--explain` text.
pub fn explain(c: &WdfChoice) -> String {
    let mut s = String::from("WDFs considered:\n");
    for k in &c.candidates {
        s.push_str(&format!(
            "  {} {:<10} lag FFT length {:>7}, {} lag products\n",
            if k.chosen { "*" } else { " " },
            k.variant,
            k.lag_fft_len,
            k.lag_products
        ));
    }
    s.push_str(&format!(
        "  chosen: {} ({}); predicted ν-marginal error {:.2e}; energy above 1/(4Δ) {:.2e}",
        if c.options.alias_free {
            "alias-free"
        } else {
            "plain"
        },
        c.why,
        c.predicted.nu_marginal,
        c.predicted.aliased_energy_fraction
    ));
    s
}
