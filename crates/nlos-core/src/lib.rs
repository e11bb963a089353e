//! # nlos-core
//!
//! CPU numerics of phasor-field Non-Line-of-Sight (NLOS) imaging and its Wigner Distribution
//! Function analysis, after Liu & Velten, "The role of Wigner Distribution Function in
//! Non-Line-of-Sight Imaging".
//!
//! Conventions (see `EQUATIONS.md` of the design notes): SI units (metres, seconds), spatial
//! frequency `ν` in cycles per metre, forward kernel `e^{+jkr}/r`, centred grids
//! `x_j = c + (j − (n−1)/2)·Δ`, 2D arrays of shape `(ny, nx)` with x along the last axis.
//!
//! Modules:
//! - [`grid`]: sampling grids;
//! - [`kernel`]: the RSD, Rayleigh–Sommerfeld I and Fresnel kernels and transfer functions,
//!   with phase-reduced evaluation and cell-integrated near-field samples;
//! - [`propagate`]: plans and propagators between parallel planes (direct sum, FFT convolution,
//!   band-limited angular spectrum, Fresnel transfer function), forward and backward, f64 and f32;
//! - [`field`], [`precision`]: complex fields in f64 and f32;
//! - [`special`]: Fresnel integrals, Bessel and Hankel functions, Gauss–Legendre rules;
//! - [`buffers`]: process-wide FFT-plan cache and work-buffer pool;
//! - [`wdf`]: Wigner Distribution Functions of 1D signals (auto, cross, from the spectrum);
//! - [`wdf_ops`]: WDF-domain operators (paper Eqs. 8, 9, 17);
//! - [`wdf2d`]: WDFs of 2D fields (4D blocks, slices) and the general WDF-domain kernel;
//! - [`aperture`], [`illumination`], [`psf`], [`focus_error`], [`sampling`]: the paper's NLOS
//!   analysis (relay-wall apertures, confocal / non-confocal illumination, PSF and lateral
//!   resolution, Fresnel focusing error, spatial-sampling criterion);
//! - [`transient`], [`phasor`], [`reconstruct`]: time-resolved captures, the phasor-field
//!   virtual illumination and reconstruction;
//! - [`targets`]: built-in planar targets (the "NLOS" letters);
//! - [`error`]: typed errors.

#![deny(missing_docs)]

pub mod aperture;
pub mod buffers;
pub mod error;
pub mod field;
pub mod focus_error;
pub mod grid;
pub mod illumination;
pub mod kernel;
pub mod phasor;
pub mod precision;
pub mod propagate;
pub mod psf;
pub mod reconstruct;
pub mod sampling;
pub mod special;
pub mod targets;
pub mod transient;
pub mod wdf;
pub mod wdf2d;
pub mod wdf_ops;

pub use error::{NlosError, Result};
pub use field::{Field1, Field2};
pub use grid::{Grid1, Grid2};
pub use kernel::{Direction, Kernel, KernelKind};
pub use num_complex::{Complex32, Complex64};
pub use precision::{Precision, Real};
pub use propagate::{
    AxisDiagnostics, Diagnostics, Method, Options, Plan, Propagator, Sampling, Warning,
};
