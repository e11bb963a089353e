//! Numerical building blocks shared by the other modules: special functions and quadrature
//! ([`special`]), the `Real` trait over f32 and f64 ([`precision`]), the process-wide FFT
//! plan cache and work-buffer pool ([`buffers`]), finiteness checks of inputs ([`finite`]), and
//! the one seedable pseudo-random generator ([`rng`]).

pub mod buffers;
pub mod finite;
pub mod precision;
pub mod rng;
pub mod scale;
pub mod special;
