//! The capture's power-of-two normalisation (exact) and the check that the volume fits f32
//! (docs/equations.md §5.7).

use ndarray::Array3;
use num_complex::Complex32;

use crate::error::{NlosError, Result};

pub(super) use crate::math::scale::pow2_f32 as pow2;

/// The exponent `e` with `max · 2^−e` in `[0.5, 1)`, for `max > 0` (0 otherwise), clamped so
/// that `2^±e` is a normal f32.
pub(super) fn scale_exponent(max: f32) -> i32 {
    crate::math::scale::exponent_of(f64::from(max), 120)
}

/// Undoes the input scale `2^−e` on the volume (intensity by `2^{2e}`, field by `2^e`),
/// refusing a volume whose values would not fit in f32 and any non-finite value (naming the
/// stage), so that no inf or NaN reaches the caller.
pub(super) fn unscale_and_check(
    intensity: &mut Array3<f32>,
    field: Option<&mut Array3<Complex32>>,
    e: i32,
) -> Result<()> {
    if let Some((idx, v)) = intensity.indexed_iter().find(|(_, v)| !v.is_finite()) {
        // Finite inputs, bounded weights and a normalised capture: this is a bug.
        return Err(NlosError::Internal(format!(
            "reconstructed intensity (depth stage) holds a non-finite value ({v}) at (z, y, x) \
             {idx:?}; nothing was written"
        )));
    }
    let max = f64::from(intensity.iter().fold(0.0f32, |m, &v| m.max(v)));
    let gain = 2f64.powi(2 * e);
    let top = max * gain;
    if top > f64::from(f32::MAX) {
        return Err(NlosError::OutOfRange {
            what: "reconstructed intensity",
            detail: format!(
                "its peak would be {top:.3e}, above the f32 range of the volume ({:.3e}): \
                 scale the capture's counts down (by 2^{} or more)",
                f32::MAX,
                ((top / f64::from(f32::MAX)).log2() / 2.0).ceil() as i64
            ),
        });
    }
    if max > 0.0 && top < f64::from(f32::MIN_POSITIVE) {
        return Err(NlosError::OutOfRange {
            what: "reconstructed intensity",
            detail: format!(
                "its peak would be {top:.3e}, below the smallest normal f32 ({:.3e}), so the \
                 volume would be written as zeros: scale the capture's counts up",
                f32::MIN_POSITIVE
            ),
        });
    }
    if e != 0 {
        // In f64, then rounded once: exact for normal results.
        intensity.par_mapv_inplace(|v| (f64::from(v) * gain) as f32);
        if let Some(f) = field {
            let h = 2f64.powi(e);
            f.par_mapv_inplace(|v| {
                Complex32::new((f64::from(v.re) * h) as f32, (f64::from(v.im) * h) as f32)
            });
        }
    }
    Ok(())
}
