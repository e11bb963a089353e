//! The WDF-domain case of `nlos report`: the WDF of a Fresnel-propagated field, by the shear of
//! the input's WDF (paper Eq. 9) and by each spatial propagator followed by the WDF of its
//! output, against the continuous WDF of the closed-form propagated field summed directly over
//! every lag ([`nlos_core::wigner::wdf1d::wdf_direct`] of
//! [`nlos_core::closed_forms::fresnel_gaussian_1d`]: no FFT, no upsampling, no shift).
//!
//! The field is two Gaussians on opposite carriers, whose cross term oscillates along x close to
//! the rows' Nyquist frequency: the shear's Fourier shift aliases its tails (a measurable error,
//! within its prediction), while propagating the field first (Fresnel transfer function, f64 or
//! f32, or the planner's choice) and taking the WDF after does not. The FFT paths are left out:
//! their Fresnel kernel aliases on any window that holds the propagated beams.

use std::f64::consts::TAU;
use std::time::Instant;

use anyhow::{Context, Result};
use ndarray::Array1;
use nlos_core::closed_forms::fresnel_gaussian_1d;
use nlos_core::metrics::rel_l2;
use nlos_core::propagation::{
    ErrorReference, FieldSpectrum, PropagationMethod, PropagationOptions,
};
use nlos_core::wigner::error::{shear_predicted_error, wdf_error_from_field_error};
use nlos_core::wigner::ops::fresnel_shear;
use nlos_core::wigner::wdf1d::{Wdf, WdfOptions, wdf, wdf_direct};
use nlos_core::{Complex64, Direction, Grid1, Kernel, KernelKind, Plan, Precision, Propagator};

use super::{Entry, OwnCase, median};
use crate::report::finite;

/// Spacing (m), wavelength (m), distance (m); the Gaussians' centres (m), width (m) and carrier
/// (cycles/m, of the rows' Nyquist frequency 500).
const DX: f64 = 1e-3;
const WAVELENGTH: f64 = 0.5e-3;
const Z: f64 = 0.011;
const CENTRE: f64 = 0.018;
const SIGMA: f64 = 6e-3;
const CARRIER: f64 = 200.0;

fn field(x: f64, z: Option<f64>) -> Complex64 {
    [(-CENTRE, -CARRIER), (CENTRE, CARRIER)]
        .iter()
        .map(|&(a, c)| match z {
            Some(z) => fresnel_gaussian_1d(x, a, SIGMA, c, WAVELENGTH, z),
            None => Complex64::from_polar(
                (-(x - a) * (x - a) / (2.0 * SIGMA * SIGMA)).exp(),
                TAU * c * x,
            ),
        })
        .sum()
}

/// A scored plan: measured error, predicted error, note, median time (s).
struct Scored(Option<f64>, Option<f64>, Option<String>, Option<f64>);

/// Times `run` (`repeats` runs, the median: the computation only), then scores its last WDF
/// against `want` and asks `predict` (once, outside the timing) for its predicted error and
/// the reason when there is none.
fn timed<T>(
    repeats: usize,
    want: &Wdf,
    mut run: impl FnMut() -> Result<(Wdf, T)>,
    predict: impl FnOnce(&Wdf, &T) -> Result<(Option<f64>, Option<String>)>,
) -> Result<Scored> {
    let mut times = Vec::with_capacity(repeats);
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let r = run()?;
        times.push(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    let (w, extra) = last.context("no run")?;
    let error = rel_l2(w.values.iter().copied(), want.values.iter().copied());
    let (predicted, note) = predict(&w, &extra)?;
    Ok(Scored(
        finite(error),
        predicted.and_then(finite),
        note,
        finite(median(times)),
    ))
}

fn entry(
    method: &'static str,
    sampling: &'static str,
    chosen: Option<String>,
    scored: Scored,
) -> Entry {
    let Scored(error, predicted_error, note, wall_time_s) = scored;
    Entry {
        method,
        sampling,
        precision: "f64",
        chosen,
        error,
        predicted_error,
        note,
        wall_time_s,
        within_prediction: match (error, predicted_error) {
            (Some(e), Some(p)) => Some(e <= p),
            _ => None,
        },
        pareto: false,
    }
}

/// The case on `n` (quick 128, else 192) samples.
pub fn case(quick: bool, repeats: usize) -> Result<OwnCase> {
    let n = if quick { 128 } else { 192 };
    let grid = Grid1::centered(n, DX)?;
    let f: Array1<Complex64> = grid.coords().iter().map(|&x| field(x, None)).collect();
    let opts = WdfOptions::default();
    let axes = wdf(f.view(), &grid, &opts)?;
    let (nx, nn) = axes.values.dim();
    let want = wdf_direct(|x| field(x, Some(Z)), &axes.axes(), nx, nn, 4 * n)?;
    let mut entries = Vec::new();

    let shear = timed(
        repeats,
        &want,
        || {
            Ok((
                fresnel_shear(&wdf(f.view(), &grid, &opts)?, WAVELENGTH, Z)?,
                (),
            ))
        },
        |w, ()| {
            let p = shear_predicted_error(f.view(), &grid, &opts, WAVELENGTH, Z, w)?;
            Ok((p.relative_l2, p.unavailable))
        },
    )?;
    entries.push(entry("wdf-shear", "-", None, shear));

    let kernel = Kernel::new(KernelKind::Fresnel, WAVELENGTH, Z, Direction::Forward)?;
    // The FFT paths are left out: their point-sampled or cell-integrated Fresnel kernel aliases
    // unless λz ≥ 2ΔL over a window of L, while the beams move by λzν ≈ 0.4L at ν = 200/m, so
    // no window holds both (the planner declines to predict them; measured errors 0.5 and 28).
    for (method, precision) in [
        (PropagationMethod::FresnelTf, Precision::F64),
        (PropagationMethod::FresnelTf, Precision::F32),
        (PropagationMethod::Auto, Precision::F64),
    ] {
        let mut chosen = None;
        let scored = timed(
            repeats,
            &want,
            || {
                let options = PropagationOptions::default()
                    .with_method(method)
                    .with_precision(precision)
                    .with_reference(ErrorReference::Samples)
                    .with_field(Some(FieldSpectrum::of_1d(f.view())));
                let plan = Plan::new_1d(grid, grid, kernel, options)?;
                let g = Propagator::new(&plan)?.propagate_1d(f.view())?;
                Ok((wdf(g.view(), &grid, &opts)?, (plan, g)))
            },
            |w, (plan, g)| {
                if method == PropagationMethod::Auto {
                    chosen = Some(format!(
                        "{}/{}",
                        plan.method().name(),
                        plan.sampling().name()
                    ));
                }
                let predicted = plan.predicted_error();
                let bound = predicted
                    .relative_l2
                    .and_then(|e| wdf_error_from_field_error(g.view(), &grid, &opts, e, w));
                let note = match (&predicted.unavailable, bound) {
                    (Some(why), _) => Some(why.clone()),
                    (None, None) => Some(format!(
                        "the field's predicted error {} gives no WDF bound (1/2 or more)",
                        predicted.relative_l2.unwrap_or(f64::NAN)
                    )),
                    _ => None,
                };
                Ok((bound, note))
            },
        )?;
        // The spatial method's name; the WDF of its output follows (the description says so).
        let mut e = entry(method.name(), "-", chosen, scored);
        e.precision = precision.name();
        entries.push(e);
    }
    Ok(OwnCase {
        name: "wdf-propagation".to_string(),
        description: format!(
            "WDF after Fresnel propagation over {Z} m at {WAVELENGTH} m: two Gaussians (sigma \
             {SIGMA} m) at +-{CENTRE} m on carriers +-{CARRIER} cycles/m, {n} samples at {DX} m \
             (alias-free WDF, {nn} frequencies); wdf-shear shears the input's WDF (paper Eq. 9), \
             the other plans propagate the field and take the WDF of the result"
        ),
        reference: "the continuous WDF of the closed-form propagated field, summed directly over \
                    every lag in f64",
        field_model: "samples",
        entries,
    })
}
