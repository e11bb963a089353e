//! Error metrics between a result and its reference, the one place the tests, benchmarks and the
//! tool's reports take them from.
//!
//! Every function takes two sequences of samples, `a` (the result) and `b` (the reference), as
//! anything iterable: array iterators (`a.iter()`), slices, vectors, or mapped iterators. Samples
//! are real ([`f64`], [`f32`]) or complex ([`Complex64`], [`Complex32`]), by value or by
//! reference; sums run in f64 whatever the sample type.
//!
//! | function | value |
//! |---|---|
//! | [`rel_l2`] | `‖a − b‖₂ / ‖b‖₂` |
//! | [`rel_l2_masked`] | the same over the samples whose mask entry is `true` |
//! | [`rel_l2_where`] | the same over the samples where a predicate of `\|b\|` holds |
//! | [`max_abs_diff`] | `max \|a − b\|` |
//! | [`max_rel_diff`] | `max \|a − b\| / max \|b\|` (relative to the reference's peak) |
//! | [`max_abs`] | `max \|a\|` |
//! | [`pearson`] | Pearson's correlation coefficient of two real sequences |
//!
//! A zero reference gives NaN (`0/0`) or infinity, never a panic: a test comparing against it
//! then fails its bound. The functions panic if `a` and `b` differ in length (a caller's bug:
//! silently truncating would hide it).

use num_complex::{Complex32, Complex64};

/// A sample of a compared sequence: real or complex, f32 or f64, by value or by reference.
pub trait Sample {
    /// The sample as a complex f64 (imaginary part 0 for real samples).
    fn to_c64(&self) -> Complex64;
}

impl Sample for f64 {
    fn to_c64(&self) -> Complex64 {
        Complex64::new(*self, 0.0)
    }
}

impl Sample for f32 {
    fn to_c64(&self) -> Complex64 {
        Complex64::new(f64::from(*self), 0.0)
    }
}

impl Sample for Complex64 {
    fn to_c64(&self) -> Complex64 {
        *self
    }
}

impl Sample for Complex32 {
    fn to_c64(&self) -> Complex64 {
        Complex64::new(f64::from(self.re), f64::from(self.im))
    }
}

impl<T: Sample + ?Sized> Sample for &T {
    fn to_c64(&self) -> Complex64 {
        (**self).to_c64()
    }
}

/// A real sample of [`pearson`]: f32 or f64, by value or by reference.
pub trait RealSample {
    /// The sample as an f64.
    fn to_f64(&self) -> f64;
}

impl RealSample for f64 {
    fn to_f64(&self) -> f64 {
        *self
    }
}

impl RealSample for f32 {
    fn to_f64(&self) -> f64 {
        f64::from(*self)
    }
}

impl<T: RealSample + ?Sized> RealSample for &T {
    fn to_f64(&self) -> f64 {
        (**self).to_f64()
    }
}

/// Calls `f` on each pair `(a_i, b_i)`, panicking if one sequence ends before the other.
fn for_each_pair<A, B>(a: A, b: B, mut f: impl FnMut(A::Item, B::Item))
where
    A: IntoIterator,
    B: IntoIterator,
{
    let (mut a, mut b) = (a.into_iter(), b.into_iter());
    let mut n = 0usize;
    loop {
        match (a.next(), b.next()) {
            (Some(x), Some(y)) => f(x, y),
            (None, None) => return,
            _ => panic!("metrics: the two sequences differ in length (they agree on {n} samples)"),
        }
        n += 1;
    }
}

/// Relative L2 error `‖a − b‖₂ / ‖b‖₂` over all samples.
///
/// NaN when `a` and `b` are both zero (or empty), infinity when only `b` is.
///
/// # Panics
/// If `a` and `b` differ in length.
///
/// ```
/// use nlos_core::metrics::rel_l2;
/// // ‖(1, 2) − (1, 1)‖ / ‖(1, 1)‖ = 1/√2.
/// assert!((rel_l2(&[1.0, 2.0], &[1.0, 1.0]) - 0.5f64.sqrt()).abs() < 1e-15);
/// ```
pub fn rel_l2<A, B>(a: A, b: B) -> f64
where
    A: IntoIterator,
    A::Item: Sample,
    B: IntoIterator,
    B::Item: Sample,
{
    rel_l2_masked(a, b, std::iter::repeat(true))
}

/// Relative L2 error `‖a − b‖₂ / ‖b‖₂` over the samples whose `mask` entry is `true` (a region
/// of interest). `mask` may be longer than `a` and `b` (e.g. `std::iter::repeat`); its extra
/// entries are ignored.
///
/// NaN when no sample is kept or the reference is zero on the kept samples and `a` agrees there.
///
/// # Panics
/// If `a` and `b` differ in length, or `mask` is shorter than them.
pub fn rel_l2_masked<A, B, M>(a: A, b: B, mask: M) -> f64
where
    A: IntoIterator,
    A::Item: Sample,
    B: IntoIterator,
    B::Item: Sample,
    M: IntoIterator<Item = bool>,
{
    let mut mask = mask.into_iter();
    let (mut num, mut den) = (0.0, 0.0);
    for_each_pair(a, b, |x, y| {
        let keep = mask
            .next()
            .expect("metrics: the mask is shorter than the compared sequences");
        if keep {
            let y = y.to_c64();
            num += (x.to_c64() - y).norm_sqr();
            den += y.norm_sqr();
        }
    });
    (num / den).sqrt()
}

/// Relative L2 error `‖a − b‖₂ / ‖b‖₂` over the samples where `keep(|b_i|)` holds (e.g. the
/// region where the reference is above a fraction of its peak).
///
/// NaN when no sample is kept or the reference is zero there and `a` agrees.
///
/// # Panics
/// If `a` and `b` differ in length.
pub fn rel_l2_where<A, B>(a: A, b: B, mut keep: impl FnMut(f64) -> bool) -> f64
where
    A: IntoIterator,
    A::Item: Sample,
    B: IntoIterator,
    B::Item: Sample,
{
    let (mut num, mut den) = (0.0, 0.0);
    for_each_pair(a, b, |x, y| {
        let y = y.to_c64();
        if keep(y.norm()) {
            num += (x.to_c64() - y).norm_sqr();
            den += y.norm_sqr();
        }
    });
    (num / den).sqrt()
}

/// Largest absolute difference `max_i |a_i − b_i|` (0 for empty sequences).
///
/// # Panics
/// If `a` and `b` differ in length.
pub fn max_abs_diff<A, B>(a: A, b: B) -> f64
where
    A: IntoIterator,
    A::Item: Sample,
    B: IntoIterator,
    B::Item: Sample,
{
    let mut max = 0.0f64;
    for_each_pair(a, b, |x, y| max = max.max((x.to_c64() - y.to_c64()).norm()));
    max
}

/// Largest absolute difference relative to the reference's largest magnitude:
/// `max_i |a_i − b_i| / max_i |b_i|`. A bound on it is a bound on every sample's error as a
/// fraction of the peak, which is the natural scale for fields with zeros.
///
/// NaN when both are zero (or empty), infinity when only `b` is.
///
/// # Panics
/// If `a` and `b` differ in length.
pub fn max_rel_diff<A, B>(a: A, b: B) -> f64
where
    A: IntoIterator,
    A::Item: Sample,
    B: IntoIterator,
    B::Item: Sample,
{
    let (mut diff, mut peak) = (0.0f64, 0.0f64);
    for_each_pair(a, b, |x, y| {
        let y = y.to_c64();
        diff = diff.max((x.to_c64() - y).norm());
        peak = peak.max(y.norm());
    });
    diff / peak
}

/// Largest magnitude `max_i |a_i|` (0 for an empty sequence).
pub fn max_abs<A>(a: A) -> f64
where
    A: IntoIterator,
    A::Item: Sample,
{
    a.into_iter().fold(0.0f64, |m, x| m.max(x.to_c64().norm()))
}

/// Pearson's correlation coefficient `cov(a, b) / (σ_a σ_b)` of two real sequences, in
/// `[−1, 1]`; 1 when `b` is a positive affine function of `a`. Computed in one pass with
/// Welford's updates (no cancellation of large means).
///
/// NaN when either sequence is constant or has fewer than two samples.
///
/// # Panics
/// If `a` and `b` differ in length.
///
/// ```
/// use nlos_core::metrics::pearson;
/// assert!((pearson(&[1.0, 2.0, 3.0], &[5.0, 3.0, 1.0]) + 1.0).abs() < 1e-15);
/// ```
pub fn pearson<A, B>(a: A, b: B) -> f64
where
    A: IntoIterator,
    A::Item: RealSample,
    B: IntoIterator,
    B::Item: RealSample,
{
    let (mut n, mut ma, mut mb) = (0.0f64, 0.0f64, 0.0f64);
    let (mut sab, mut saa, mut sbb) = (0.0f64, 0.0f64, 0.0f64);
    for_each_pair(a, b, |x, y| {
        let (x, y) = (x.to_f64(), y.to_f64());
        n += 1.0;
        let (dx, dy) = (x - ma, y - mb);
        ma += dx / n;
        mb += dy / n;
        // (x − mean before) · (y − mean after), and likewise for the variances: Welford's
        // exact update of the co-moment.
        sab += dx * (y - mb);
        saa += dx * (x - ma);
        sbb += dy * (y - mb);
    });
    if n < 2.0 {
        return f64::NAN;
    }
    sab / (saa * sbb).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-15;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn rel_l2_real_and_complex_by_hand() {
        // a − b = (0, 1): ‖·‖ = 1, ‖b‖ = √2.
        assert!((rel_l2([1.0, 2.0], [1.0, 1.0]) - 0.5f64.sqrt()).abs() < EPS);
        // f32 samples, by reference: a − b = (3, 4), ‖b‖ = 10 → 0.5.
        let (a, b) = (vec![9.0f32, 4.0], vec![6.0f32, 8.0]);
        assert!((rel_l2(&a, &b) - 0.5).abs() < EPS);
        // a − b = (j, −j): 2 / 2.
        let (a, b) = ([c(1.0, 1.0), c(0.0, 0.0)], [c(1.0, 0.0), c(0.0, 1.0)]);
        assert!((rel_l2(a.iter(), b.iter()) - 1.0).abs() < EPS);
        // a − b = (1 + 2j): |·|² = 5; |b|² = 9 + 16 → √(5/25).
        let a = [Complex32::new(4.0, 6.0)];
        let b = [Complex32::new(3.0, 4.0)];
        assert!((rel_l2(a, b) - 0.2f64.sqrt()).abs() < EPS);
        assert_eq!(rel_l2([2.0, 3.0], [2.0, 3.0]), 0.0);
        assert!(rel_l2([0.0], [0.0]).is_nan());
        assert_eq!(rel_l2([1.0], [0.0]), f64::INFINITY);
        assert!(rel_l2(std::iter::empty::<f64>(), std::iter::empty::<f64>()).is_nan());
    }

    #[test]
    fn rel_l2_over_a_region() {
        let a = [1.0, 5.0, 2.0, 100.0];
        let b = [1.0, 1.0, 1.0, 0.5];
        // Kept: samples 1 and 2: a − b = (4, 1), ‖b‖ = √2 → √(17/2).
        let m = [false, true, true, false];
        assert!((rel_l2_masked(a, b, m) - 8.5f64.sqrt()).abs() < EPS);
        // |b| ≥ 1 keeps samples 0, 1 and 2: a − b = (0, 4, 1), ‖b‖² = 3 → √(17/3).
        assert!((rel_l2_where(a, b, |m| m >= 1.0) - (17.0f64 / 3.0).sqrt()).abs() < EPS);
        // The predicate sees |b|, not b.
        let b = [c(0.0, -1.0), c(0.0, 0.1)];
        let a = [c(0.0, 0.0), c(9.0, 9.0)];
        assert!((rel_l2_where(a, b, |m| m > 0.5) - 1.0).abs() < EPS);
        assert!(rel_l2_masked([1.0], [1.0], [false]).is_nan());
        // A mask longer than the data is fine.
        assert_eq!(rel_l2_masked([1.0], [1.0], std::iter::repeat(true)), 0.0);
    }

    #[test]
    fn max_errors_by_hand() {
        let (a, b) = ([1.0, 5.0, -2.0], [2.0, 2.0, -4.0]);
        assert_eq!(max_abs_diff(a, b), 3.0);
        // max |a − b| = 3 over max |b| = 4.
        assert_eq!(max_rel_diff(a, b), 0.75);
        assert_eq!(max_abs(a), 5.0);
        // |(3 + 4j) − 0| = 5.
        assert_eq!(max_abs_diff([c(3.0, 4.0)], [c(0.0, 0.0)]), 5.0);
        assert_eq!(max_abs([c(-3.0, 4.0), c(1.0, 0.0)]), 5.0);
        assert_eq!(
            max_abs_diff(std::iter::empty::<f64>(), std::iter::empty::<f64>()),
            0.0
        );
        assert!(max_rel_diff([0.0], [0.0]).is_nan());
    }

    #[test]
    fn pearson_by_hand() {
        assert!((pearson([1.0, 2.0, 3.0], [2.0, 4.0, 6.0]) - 1.0).abs() < EPS);
        assert!((pearson([1.0, 2.0, 3.0], [3.0, 2.0, 1.0]) + 1.0).abs() < EPS);
        // Deviations (−1.5, −0.5, 0.5, 1.5) and (−1.5, 0.5, −0.5, 1.5): 4 / √(5·5) = 0.8.
        assert!((pearson([1.0, 2.0, 3.0, 4.0], [1.0, 3.0, 2.0, 4.0]) - 0.8).abs() < EPS);
        // Invariant under positive affine maps, also with a large offset.
        let x = [1.0, 2.0, 3.0, 4.0];
        let y: Vec<f64> = [1.0, 3.0, 2.0, 4.0].iter().map(|v| 1e6 + 3.0 * v).collect();
        assert!((pearson(x, &y) - 0.8).abs() < 1e-9);
        let xf: Vec<f32> = vec![1.0, 2.0, 3.0, 4.0];
        assert!((pearson(&xf, [1.0, 3.0, 2.0, 4.0]) - 0.8).abs() < EPS);
        assert!(pearson([1.0, 1.0], [1.0, 2.0]).is_nan());
        assert!(pearson([1.0], [1.0]).is_nan());
    }

    #[test]
    #[should_panic(expected = "differ in length")]
    fn different_lengths_panic() {
        let _ = rel_l2([1.0, 2.0], [1.0]);
    }
}
