//! Exact power-of-two scaling into the f32 range: data whose magnitudes lie far from 1 (counts
//! of 1e30, fields of 1e-300 or 1e38) are multiplied by `2^−e` before an f32 computation and by
//! `2^e` after it, in f64, so that nothing underflows to zero or overflows to infinity on the way
//! (docs/accuracy.md §4, range). A power of two changes no mantissa: the scaling itself is exact
//! for normal numbers.

use ndarray::{Array2, ArrayView2};
use num_complex::{Complex, Complex32, Complex64};

use crate::error::{NlosError, Result};
use crate::math::precision::Real;

/// `2^e` as f32 (`e` within ±126, where it is exact).
pub fn pow2_f32(e: i32) -> f32 {
    f32::from_bits(((e.clamp(-126, 127) + 127) as u32) << 23)
}

/// `(m, e)` with `x = m · 2^e`, `m` in `[0.5, 1)` (x > 0, finite).
pub fn frexp(x: f64) -> (f64, i32) {
    let e = x.log2().floor() as i32 + 1;
    let m = x / 2f64.powi(e);
    // log2 can be off by one at exact powers of two.
    if m >= 1.0 {
        (m / 2.0, e + 1)
    } else if m < 0.5 {
        (m * 2.0, e - 1)
    } else {
        (m, e)
    }
}

/// The exponent `e` with `max · 2^−e` in `[0.5, 1)` for `max > 0` (0 otherwise), clamped to
/// `±limit`.
pub fn exponent_of(max: f64, limit: i32) -> i32 {
    if !(max > 0.0 && max.is_finite()) {
        return 0;
    }
    frexp(max).1.clamp(-limit, limit)
}

/// Largest `|re|` or `|im|` of a complex field, in f64.
pub fn max_component<T: Real>(a: ArrayView2<'_, Complex<T>>) -> f64 {
    // Eight independent running maxima (NaN never replaces one: `v > m` is false), so the loop
    // has no serial dependency chain and vectorises; the same value as a sequential fold.
    let mut acc = [T::zero(); 8];
    crate::math::finite::in_quads(a, |ch| {
        for (k, c) in ch.iter().enumerate() {
            let (r, i) = (c.re.abs(), c.im.abs());
            if r > acc[2 * k] {
                acc[2 * k] = r;
            }
            if i > acc[2 * k + 1] {
                acc[2 * k + 1] = i;
            }
        }
    });
    acc.iter()
        .fold(0.0f64, |m, &v| m.max(v.to_f64().unwrap_or(0.0)))
}

/// Exponents within this bound leave a field as it is before an f32 computation: its FFT sums
/// (growth ≤ 2²⁶ for the grids the planner accepts) neither overflow nor, for the largest
/// values, reach the subnormal range.
pub const F32_SAFE_EXPONENT: i32 = 32;

/// The power-of-two exponent `e` an f32 computation should divide a field by (`2^−e` on the
/// way in, `2^e` on the way out): 0 when its largest component is within `2^±32` of 1, else
/// the exponent that brings it to `[0.5, 1)` (within ±1000, the f64 range).
pub fn f32_exponent<T: Real>(a: ArrayView2<'_, Complex<T>>) -> i32 {
    let e = exponent_of(max_component(a), 1000);
    if e.abs() <= F32_SAFE_EXPONENT { 0 } else { e }
}

/// `a · 2^−exp` rounded to complex f32 (the product in f64).
pub fn to_f32_scaled<T: Real>(a: ArrayView2<'_, Complex<T>>, exp: i32) -> Array2<Complex32> {
    let s = 2f64.powi(-exp);
    a.mapv(|c| {
        let c = T::to_c64(c) * s;
        Complex32::new(c.re as f32, c.im as f32)
    })
}

/// [`to_f32_scaled`], refusing a value that still rounds to infinity (finite data beyond the
/// f32 range that `exp` did not bring into it) with [`NlosError::NonFinite`] naming the
/// sample.
pub fn narrow_checked<T: Real>(
    a: ArrayView2<'_, Complex<T>>,
    exp: i32,
) -> Result<Array2<Complex32>> {
    let narrow = to_f32_scaled(a, exp);
    crate::math::finite::check_finite2("input field cast to f32", narrow.view())?;
    Ok(narrow)
}

/// `a · 2^exp` in `T` (the product in f64). Errors: [`NlosError::OutOfRange`] when a value
/// does not fit `T` (an f32 result beyond its range).
pub fn from_f32_scaled<T: Real>(a: Array2<Complex32>, exp: i32) -> Result<Array2<Complex<T>>> {
    let s = 2f64.powi(exp);
    let out = a.mapv(|c| T::from_c64(Complex64::new(f64::from(c.re) * s, f64::from(c.im) * s)));
    if let Some(c) = out.iter().find(|c| !T::to_c64(**c).is_finite()) {
        let peak = a.iter().fold(0.0f64, |m, c| m.max(f64::from(c.norm()))) * s;
        return Err(NlosError::OutOfRange {
            what: "propagated field",
            detail: format!(
                "its largest magnitude is {peak:.3e}, beyond the range of the {} output ({:?}): \
                 pass f64 data or scale the input down",
                T::PRECISION.name(),
                T::to_c64(*c)
            ),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponents_bring_the_largest_component_to_half_or_more() {
        for x in [1e-300, 1e-40, 3e-8, 0.75, 1.0, 1e38, 1e300] {
            let e = exponent_of(x, 1000);
            let m = x / 2f64.powi(e);
            assert!((0.5..1.0).contains(&m), "{x}: {m}");
        }
        let a = Array2::from_elem((2, 2), Complex64::new(0.0, -1e-300));
        assert_eq!(f32_exponent(a.view()), exponent_of(1e-300, 1000));
        let b = Array2::from_elem((2, 2), Complex64::new(3.0, 0.0));
        assert_eq!(f32_exponent(b.view()), 0);
        assert_eq!(pow2_f32(-3), 0.125);
    }

    #[test]
    fn scaling_round_trips_and_refuses_what_does_not_fit() {
        let a = Array2::from_elem((2, 3), Complex64::new(1e-300, -3e-301));
        let e = f32_exponent(a.view());
        let narrow = to_f32_scaled(a.view(), e);
        let back: Array2<Complex64> = from_f32_scaled(narrow, e).unwrap();
        for (x, y) in back.iter().zip(&a) {
            assert!((x - y).norm() <= 1e-7 * y.norm(), "{x} vs {y}");
        }
        // 1 · 2^200 is beyond f32: an error naming the range, not an infinity.
        let ones = Array2::from_elem((1, 1), Complex32::new(1.0, 0.0));
        let e = from_f32_scaled::<f32>(ones, 200).unwrap_err();
        assert!(matches!(e, NlosError::OutOfRange { .. }), "{e}");
        assert!(e.to_string().contains("f32"), "{e}");
    }

    /// The eight-lane maximum equals a sequential fold of `f64::max` (NaN skipped, infinity
    /// kept): every shape's remainder lanes, the largest value at every position, special values,
    /// and a non-contiguous view (a transposed, column-sliced array).
    #[test]
    fn max_component_equals_a_sequential_fold() {
        let seq = |a: ArrayView2<'_, Complex64>| {
            a.iter()
                .fold(0.0f64, |m, c| m.max(c.re.abs()).max(c.im.abs()))
        };
        for (rows, cols) in [(1, 1), (1, 3), (3, 5), (4, 4), (7, 9)] {
            let n = rows * cols;
            for at in 0..n {
                for big in [-7.5, 7.5, f64::INFINITY, f64::NAN, f64::NEG_INFINITY] {
                    for im in [false, true] {
                        let mut a = Array2::from_shape_fn((rows, cols), |(i, j)| {
                            Complex64::new((i * cols + j) as f64 * 0.01, -0.5)
                        });
                        let c = &mut a[[at / cols, at % cols]];
                        if im {
                            c.im = big;
                        } else {
                            c.re = big;
                        }
                        let want = seq(a.view());
                        assert_eq!(max_component(a.view()).to_bits(), want.to_bits());
                        let t = a.t();
                        assert_eq!(max_component(t).to_bits(), want.to_bits());
                        if cols > 1 {
                            let part = a.slice(ndarray::s![.., 1..]);
                            assert_eq!(max_component(part).to_bits(), seq(part).to_bits());
                        }
                        let f32s = a.mapv(|c| Complex32::new(c.re as f32, c.im as f32));
                        let want32 = f32s.iter().fold(0.0f64, |m, c| {
                            m.max(f64::from(c.re.abs())).max(f64::from(c.im.abs()))
                        });
                        assert_eq!(max_component(f32s.view()).to_bits(), want32.to_bits());
                    }
                }
            }
        }
    }
}
