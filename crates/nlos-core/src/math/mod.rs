//! Numerical building blocks shared by the other modules: special functions and quadrature
//! ([`special`]), the `Real` trait over f32 and f64 ([`precision`]), and the process-wide FFT
//! plan cache and work-buffer pool ([`buffers`]), and finiteness checks of inputs ([`finite`]).

pub mod buffers;
pub mod finite;
pub mod precision;
pub mod special;
