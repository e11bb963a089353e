//! Finiteness checks of input arrays: the first NaN or infinity, as an error naming the input
//! and the index.

use ndarray::{ArrayView1, ArrayView2};
use num_complex::Complex;

use crate::error::{NlosError, Result};
use crate::math::precision::Real;

/// Branch-free test that every sample is finite: `x − x` is exactly 0 for finite `x` and NaN
/// otherwise, so the sum is 0 exactly when all are finite (the fast path; callers then search
/// for the first bad index only on failure).
fn all_finite<'a, T: Real>(samples: impl Iterator<Item = &'a Complex<T>>) -> bool {
    #[allow(clippy::eq_op)] // x − x is the finiteness probe
    let probe = samples.fold(T::zero(), |acc, c| acc + (c.re - c.re) + (c.im - c.im));
    probe == T::zero()
}

/// Checks that every sample is finite; names the first bad one.
pub fn check_finite1<T: Real>(what: &'static str, a: ArrayView1<Complex<T>>) -> Result<()> {
    if all_finite(a.iter()) {
        return Ok(());
    }
    match a
        .iter()
        .position(|c| !(c.re.is_finite() && c.im.is_finite()))
    {
        None => Ok(()),
        Some(i) => Err(NlosError::NonFinite {
            what,
            value: format!("{}", a[i]),
            index: vec![i],
        }),
    }
}

/// Checks that every sample is finite; names the first bad one.
pub fn check_finite2<T: Real>(what: &'static str, a: ArrayView2<Complex<T>>) -> Result<()> {
    if all_finite(a.iter()) {
        return Ok(());
    }
    for ((i, j), c) in a.indexed_iter() {
        if !(c.re.is_finite() && c.im.is_finite()) {
            return Err(NlosError::NonFinite {
                what,
                value: format!("{c}"),
                index: vec![i, j],
            });
        }
    }
    Ok(())
}
