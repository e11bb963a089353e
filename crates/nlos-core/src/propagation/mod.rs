//! Propagation between parallel planes (paper section 2; docs/equations.md §3): sampling grids,
//! the RSD / Rayleigh–Sommerfeld I / Fresnel kernels and their transfer functions, plans with
//! their sampling diagnostics, and propagators computing in f64 or f32 (the plan decides).
//!
//! Plan, then execute: [`Plan::new_1d`] / [`Plan::new_2d`] resolve the method, kernel sampling,
//! padding and precision and compute the sampling diagnostics; the plan is a plain value that can
//! be printed and inspected. [`Propagator::new`] builds the kernel spectrum and FFT plans once;
//! [`Propagator::propagate_1d`] / [`Propagator::propagate_2d`] then run as often as needed.
//!
//! All methods compute `f_o(x_n) = Δ^d Σ_m f_i(x_m) h(x_n − x_m)` on an output window of the same
//! spacing as the input, at any offset and size:
//! - [`PropagationMethod::Direct`]: the direct sum in f64 with compensated (Neumaier) accumulation — the
//!   reference, `O(N_out·N_in)`;
//! - [`PropagationMethod::Fft`]: the same sum as a linear convolution by FFT (Shen & Wang 2006), padded to a
//!   fast length `≥ N_in + N_out − 1`: equal to the direct sum to round-off;
//! - [`PropagationMethod::Asm`]: band-limited angular spectrum with the analytic transfer function
//!   (Matsushima & Shimobaba 2009), padded to twice the span of input and output windows;
//! - [`PropagationMethod::FresnelTf`]: the Fresnel transfer function on the same padded grid.
//!
//! Kernel samples are point values, or, in the near field (`z < 3Δ`, [`Sampling::Auto`]) cell
//! integrals ([`Kernel::cell1`], [`Kernel::cell2`]), the exact weights for a field that is constant
//! over each sample cell.
//!
//! Layout: [`grid`] and [`kernel`] (what is propagated, and with what); [`plan`] (method,
//! sampling, padding, limits) with its [`diagnostics`]; the engines, private: `direct` (the
//! compensated sum), `convolution` (kernel tables and the padded FFT convolution that the FFT,
//! ASM and Fresnel-TF methods run) and `spectral` (the transfer functions of ASM and Fresnel
//! TF); [`propagator`] (the [`Propagator`] that runs a plan).

pub mod diagnostics;
pub mod error;
pub mod grid;
pub mod kernel;
pub mod plan;
pub mod propagator;

mod backend;
mod convolution;
mod direct;
mod spectral;

pub use backend::{Propagate, check_input_1d, check_input_2d};
pub use convolution::{KernelSpectrum, kernel_spectrum};
pub use diagnostics::{AxisDiagnostics, Diagnostics, Warning};
pub use error::{ErrorReference, FieldSpectrum, PredictedError};
pub use grid::{Grid1, Grid2};
pub use kernel::{Direction, Kernel, KernelKind};
pub use plan::{
    Candidate, DEFAULT_TOLERANCE, LENGTH_RANGE_M, MAX_PADDED_ELEMENTS, NEAR_FIELD_SPACINGS, Plan,
    PropagationMethod, PropagationOptions, Sampling, TOLERANCE_RANGE, fast_len,
};
pub use propagator::{Propagator, propagate_1d, propagate_2d};
