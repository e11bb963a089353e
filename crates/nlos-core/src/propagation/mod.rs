//! Propagation between parallel planes (paper section 2; docs/equations.md): sampling grids,
//! the RSD / Rayleigh–Sommerfeld I / Fresnel kernels and their transfer functions, plans with
//! their sampling diagnostics, and propagators (direct compensated sum, FFT linear convolution,
//! band-limited angular spectrum, Fresnel transfer function) in f64 and f32.

pub mod grid;
pub mod kernel;
pub mod propagate;

pub use grid::{Grid1, Grid2};
pub use kernel::{Direction, Kernel, KernelKind};
pub use propagate::{
    AxisDiagnostics, Diagnostics, Method, Options, Plan, Propagator, Sampling, Warning,
};
