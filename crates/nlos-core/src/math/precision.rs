//! Floating-point precision of a computation.

use ndarray::{Array2, ArrayView2};
use num_complex::{Complex, Complex32, Complex64};

/// Working precision of a propagation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Precision {
    /// Double precision (the default).
    #[default]
    F64,
    /// Single precision: kernels and transfer functions are still computed in f64 (distances,
    /// reduced phases) and cast afterwards; FFTs and products run in f32.
    F32,
}

impl Precision {
    /// Name as used on the command line (`f64`, `f32`).
    pub fn name(self) -> &'static str {
        match self {
            Self::F64 => "f64",
            Self::F32 => "f32",
        }
    }
}

/// The real scalar types computations run in: `f32` and `f64`.
pub trait Real: rustfft::FftNum + num_traits::Float + Send + Sync + std::fmt::Display {
    /// Which precision this is.
    const PRECISION: Precision;
    /// Casts a double-precision complex value (rounding to nearest).
    fn from_c64(c: Complex64) -> Complex<Self>;
    /// Widens to double precision.
    fn to_c64(c: Complex<Self>) -> Complex64;
    /// Casts a whole buffer (no copy for f64; for f32 the f64 buffer goes back to the pool).
    fn vec_from_c64(v: Vec<Complex64>) -> Vec<Complex<Self>>;
    /// The process-wide FFT-plan cache and buffer pool of this type.
    fn caches() -> &'static crate::math::buffers::Caches<Self>;
    /// The same view as complex f64 when `Self` is `f64` (no copy), `None` for `f32`. With
    /// [`Real::view2_as_f32`] and the `array2_from_*` pair, this lets code generic over the data
    /// type reach a precision-specific computation without copying (and without `unsafe`).
    fn view2_as_f64<'a>(v: ArrayView2<'a, Complex<Self>>) -> Option<ArrayView2<'a, Complex64>>;
    /// The same view as complex f32 when `Self` is `f32` (no copy), `None` for `f64`.
    fn view2_as_f32<'a>(v: ArrayView2<'a, Complex<Self>>) -> Option<ArrayView2<'a, Complex32>>;
    /// The same array (moved, no copy) when `Self` is `f64`, `None` for `f32`.
    fn array2_from_f64(a: Array2<Complex64>) -> Option<Array2<Complex<Self>>>;
    /// The same array (moved, no copy) when `Self` is `f32`, `None` for `f64`.
    fn array2_from_f32(a: Array2<Complex32>) -> Option<Array2<Complex<Self>>>;
}

impl Real for f64 {
    const PRECISION: Precision = Precision::F64;
    #[inline]
    fn from_c64(c: Complex64) -> Complex<Self> {
        c
    }
    #[inline]
    fn to_c64(c: Complex<Self>) -> Complex64 {
        c
    }
    fn vec_from_c64(v: Vec<Complex64>) -> Vec<Complex<Self>> {
        v
    }
    fn caches() -> &'static crate::math::buffers::Caches<Self> {
        crate::math::buffers::caches_f64()
    }
    fn view2_as_f64<'a>(v: ArrayView2<'a, Complex<Self>>) -> Option<ArrayView2<'a, Complex64>> {
        Some(v)
    }
    fn view2_as_f32<'a>(_: ArrayView2<'a, Complex<Self>>) -> Option<ArrayView2<'a, Complex32>> {
        None
    }
    fn array2_from_f64(a: Array2<Complex64>) -> Option<Array2<Complex<Self>>> {
        Some(a)
    }
    fn array2_from_f32(_: Array2<Complex32>) -> Option<Array2<Complex<Self>>> {
        None
    }
}

impl Real for f32 {
    const PRECISION: Precision = Precision::F32;
    #[inline]
    fn from_c64(c: Complex64) -> Complex<Self> {
        Complex::new(c.re as f32, c.im as f32)
    }
    #[inline]
    fn to_c64(c: Complex<Self>) -> Complex64 {
        Complex64::new(f64::from(c.re), f64::from(c.im))
    }
    fn vec_from_c64(v: Vec<Complex64>) -> Vec<Complex<Self>> {
        use rayon::prelude::*;
        let mut out = Self::caches().take(v.len());
        out.par_iter_mut()
            .zip(v.par_iter())
            .for_each(|(o, c)| *o = Self::from_c64(*c));
        crate::math::buffers::caches_f64().give(v);
        out
    }
    fn caches() -> &'static crate::math::buffers::Caches<Self> {
        crate::math::buffers::caches_f32()
    }
    fn view2_as_f64<'a>(_: ArrayView2<'a, Complex<Self>>) -> Option<ArrayView2<'a, Complex64>> {
        None
    }
    fn view2_as_f32<'a>(v: ArrayView2<'a, Complex<Self>>) -> Option<ArrayView2<'a, Complex32>> {
        Some(v)
    }
    fn array2_from_f64(_: Array2<Complex64>) -> Option<Array2<Complex<Self>>> {
        None
    }
    fn array2_from_f32(a: Array2<Complex32>) -> Option<Array2<Complex<Self>>> {
        Some(a)
    }
}
