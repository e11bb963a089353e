//! Finiteness checks of input arrays: the first NaN or infinity, as an error naming the input
//! and the index.

use ndarray::{ArrayView1, ArrayView2};
use num_complex::Complex;

use crate::error::{NlosError, Result};
use crate::math::precision::Real;

/// Branch-free test that every sample is finite: `x − x` is exactly 0 for finite `x` and NaN
/// otherwise, so the sums are 0 exactly when all are finite (the fast path; callers then search
/// for the first bad index only on failure). Eight independent sums ([`in_quads`]), so the loop
/// has no serial dependency chain and vectorises.
fn all_finite<T: Real>(a: ArrayView2<Complex<T>>) -> bool {
    let mut acc = [T::zero(); 8];
    #[allow(clippy::eq_op)] // x − x is the finiteness probe
    in_quads(a, |ch| {
        for (k, c) in ch.iter().enumerate() {
            acc[2 * k] = acc[2 * k] + (c.re - c.re);
            acc[2 * k + 1] = acc[2 * k + 1] + (c.im - c.im);
        }
    });
    acc.iter().all(|&v| v == T::zero())
}

/// Calls `f` on runs of at most four samples that together cover `a` once, four at a time
/// through contiguous memory (a loop that keeps eight lanes, re and im of four samples, can
/// then vectorise), one at a time otherwise and for the remainder.
#[inline]
pub(crate) fn in_quads<T: Real>(a: ArrayView2<Complex<T>>, mut f: impl FnMut(&[Complex<T>])) {
    match a.as_slice_memory_order() {
        Some(s) => {
            let body = s.chunks_exact(4);
            let tail = body.remainder();
            body.for_each(&mut f);
            tail.chunks(1).for_each(&mut f);
        }
        None => a.iter().for_each(|c| f(std::slice::from_ref(c))),
    }
}

/// Whether every value is finite, by an integer test of the exponent bits (all ones for NaN
/// and ±∞) OR-ed over the slice: no branch and no float dependency chain, so it vectorises
/// (a float sum probe adds one value per cycle at best). Callers search for the first bad index
/// only when it fails.
pub fn all_finite_f32(values: &[f32]) -> bool {
    const EXP: u32 = 0x7f80_0000;
    values.chunks(4096).all(|c| {
        c.iter()
            .fold(0u32, |a, &v| a | u32::from(v.to_bits() & EXP == EXP))
            == 0
    })
}

/// Checks that every sample is finite; names the first bad one.
pub fn check_finite1<T: Real>(what: &'static str, a: ArrayView1<Complex<T>>) -> Result<()> {
    if all_finite(a.insert_axis(ndarray::Axis(0))) {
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
    if all_finite(a) {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The bit test against `is_finite` for every special value at every kind of position
    /// (first, last, both sides of a chunk boundary), and on clean slices of odd lengths.
    #[test]
    fn all_finite_f32_equals_is_finite() {
        let specials = [
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            f32::from_bits(1),
            -0.0,
            0.0,
            f32::from_bits(0x7f80_0001),
        ];
        for n in [1usize, 7, 4095, 4096, 4097, 9000] {
            let clean: Vec<f32> = (0..n).map(|i: usize| (i as f32 - 3.5) * 1e3).collect();
            assert!(all_finite_f32(&clean), "n = {n}");
            for at in [0, n / 2, n.saturating_sub(1), 4095, 4096]
                .into_iter()
                .filter(|&a| a < n)
            {
                for &v in &specials {
                    let mut x = clean.clone();
                    x[at] = v;
                    assert_eq!(all_finite_f32(&x), v.is_finite(), "n = {n}, at {at}, {v}");
                }
            }
        }
        assert!(all_finite_f32(&[]));
    }

    /// `check_finite2` finds a NaN or an infinity at every position of arrays whose lengths
    /// leave every remainder of the eight-lane probe, in either component, contiguous and
    /// through non-contiguous views; clean arrays pass.
    #[test]
    fn check_finite2_finds_every_bad_sample() {
        use ndarray::Array2;
        use num_complex::Complex64;
        for (rows, cols) in [(1, 1), (1, 3), (3, 5), (4, 4), (7, 9)] {
            let clean =
                Array2::from_shape_fn((rows, cols), |(i, j)| Complex64::new(i as f64, -(j as f64)));
            assert!(check_finite2("x", clean.view()).is_ok());
            assert!(check_finite2("x", clean.t()).is_ok());
            for at in 0..rows * cols {
                let (i, j) = (at / cols, at % cols);
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    for im in [false, true] {
                        let mut a = clean.clone();
                        if im {
                            a[[i, j]].im = bad;
                        } else {
                            a[[i, j]].re = bad;
                        }
                        match check_finite2("x", a.view()) {
                            Err(NlosError::NonFinite { index, .. }) => {
                                assert_eq!(index, vec![i, j])
                            }
                            other => panic!("{rows}×{cols} at {at}: {other:?}"),
                        }
                        match check_finite2("x", a.t()) {
                            Err(NlosError::NonFinite { index, .. }) => {
                                assert_eq!(index, vec![j, i])
                            }
                            other => panic!("transposed {rows}×{cols} at {at}: {other:?}"),
                        }
                        let f32s =
                            a.mapv(|c| num_complex::Complex32::new(c.re as f32, c.im as f32));
                        assert!(check_finite2("x", f32s.view()).is_err());
                    }
                }
            }
        }
    }
}
