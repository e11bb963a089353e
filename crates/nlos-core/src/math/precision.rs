//! Floating-point precision of a computation.

use num_complex::{Complex, Complex64};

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
}
