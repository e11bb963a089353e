//! # nlos-core
//!
//! CPU numerics of phasor-field Non-Line-of-Sight (NLOS) imaging and its Wigner Distribution
//! Function analysis, after Liu & Velten, "The role of Wigner Distribution Function in
//! Non-Line-of-Sight Imaging".
//!
//! Conventions (see `docs/conventions.md`): SI units (metres, seconds), spatial
//! frequency `ν` in cycles per metre, forward kernel `e^{+jkr}/r`, centred grids
//! `x_j = c + (j − (n−1)/2)·Δ`, 2D arrays of shape `(ny, nx)` with x along the last axis.
//!
//! Layout, by concept of the paper:
//! - [`propagation`]: grids, kernels, plans and propagators between parallel planes;
//! - [`wigner`]: Wigner Distribution Functions of 1D signals and 2D fields, and the WDF-domain
//!   operators;
//! - [`analysis`]: the NLOS analysis of a finite relay wall (apertures, illumination, PSF and
//!   resolution, Fresnel focusing error, sampling criterion, targets);
//! - [`transient`]: time-resolved captures, the phasor field and its reconstruction;
//! - [`math`]: special functions, the `Real` trait, the FFT-plan cache;
//! - [`closed_forms`]: exact fields the tests, benchmarks and demo compare against;
//! - [`metrics`]: error metrics between a result and its reference (relative L2, max errors,
//!   Pearson correlation);
//! - [`error`]: typed errors.

#![deny(missing_docs)]

pub mod analysis;
pub mod closed_forms;
pub mod error;
pub mod math;
pub mod metrics;
pub mod propagation;
pub mod transient;
pub mod wigner;

pub use error::{NlosError, Result};
pub use math::precision::{Precision, Real};
pub use num_complex::{Complex32, Complex64};
pub use propagation::{
    AxisDiagnostics, Diagnostics, Direction, ErrorReference, FieldSpectrum, Grid1, Grid2, Kernel,
    KernelKind, Plan, PredictedError, Propagate, PropagationMethod, PropagationOptions, Propagator,
    Sampling, Warning,
};

/// The README's library example, compiled and run as a doc-test.
#[doc = include_str!("../../../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
