//! # nlos-gpu
//!
//! The GPU backend of nlos: the padded FFT convolution of `nlos-core`'s spectral propagation
//! plans (the RSD, RS-I and Fresnel kernels; methods fft, asm and fresnel-tf) and the fast
//! confocal phasor-field reconstruction as WGSL compute shaders on [wgpu](https://wgpu.rs) —
//! Vulkan, Metal or DX12, and Mesa's lavapipe (a software Vulkan driver) on machines without a
//! GPU, as in CI.
//!
//! - [`Gpu`]: the adapter, its device and queue ([`adapters`] lists what wgpu finds).
//! - [`GpuPropagator`]: built once from a [`nlos_core::Plan`] of precision f32, then applied to
//!   any number of fields, like the CPU [`nlos_core::Propagator`].
//! - [`GpuReconstructor`]: the fast confocal phasor-field reconstruction of a
//!   [`ReconstructionPlan`](nlos_core::transient::reconstruct::ReconstructionPlan), built once,
//!   then run on any capture of the plan's shape, like the CPU's
//!   [`CpuReconstructor`](nlos_core::transient::reconstruct::CpuReconstructor) (both implement
//!   [`Reconstruct`](nlos_core::transient::reconstruct::Reconstruct)); it uploads the tables the
//!   CPU plan builds (`ReconstructionPlan::spectral_tables`, `phasor_weights`).
//!
//! **Same computation, f32 round-off.** The GPU uploads exactly the kernel spectrum the CPU plan
//! builds ([`nlos_core::propagation::kernel_spectrum`], evaluated in f64 and rounded once to
//! f32), so both backends compute the same discrete convolution and differ only by round-off.
//! The FFT is a mixed-radix (4, 2, 3, 5) Stockham transform written here
//! (`shaders/fft_stage.wgsl`): no published GPU FFT crate takes a wgpu 30 device. Twiddles are
//! tabulated in f64 on the host: WGSL f32 `sin`/`cos` are accurate only on [−π, π], so no phase
//! is evaluated on the GPU (docs/accuracy.md §4).
//!
//! ```no_run
//! use ndarray::Array2;
//! use nlos_core::{Complex32, Direction, Grid2, Kernel, KernelKind, Plan, Precision};
//! use nlos_core::{PropagationMethod, PropagationOptions};
//! use nlos_gpu::{Gpu, GpuPropagator};
//!
//! let g = Grid2::square(256, 0.01)?;
//! let kernel = Kernel::new(KernelKind::Rsd, 0.04, 1.0, Direction::Forward)?;
//! let opts = PropagationOptions::default()
//!     .with_method(PropagationMethod::Fft)
//!     .with_precision(Precision::F32);
//! let plan = Plan::new_2d(g, g, kernel, opts)?;
//! let gpu = Gpu::new()?;
//! let prop = GpuPropagator::new(&gpu, &plan)?;
//! let field = Array2::from_elem((256, 256), Complex32::new(1.0, 0.0));
//! let out = prop.propagate_2d(field.view())?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![deny(missing_docs)]

mod context;
mod error;
mod fft;
mod passes;
mod propagator;
mod reconstruct;

#[doc(hidden)]
pub mod harness;

pub use context::{AdapterSummary, Gpu, adapters, preferred_adapter_summary};
pub use error::{GpuError, Result};
pub use propagator::GpuPropagator;
pub use reconstruct::GpuReconstructor;

/// The WGSL sources (`shaders/` at the workspace root), compiled into the crate.
pub mod shaders {
    /// One stage of the mixed-radix Stockham FFT.
    pub const FFT_STAGE: &str = include_str!("../../../shaders/fft_stage.wgsl");
    /// A whole FFT of one line per workgroup, in workgroup memory (lines up to 2048).
    pub const FFT_LINE: &str = include_str!("../../../shaders/fft_line.wgsl");
    /// Zero padding, the spectrum multiply and the output crop.
    pub const CONVOLVE: &str = include_str!("../../../shaders/convolve.wgsl");
    /// The phasor field, seeds, depth sums and crop of the fast confocal reconstruction.
    pub const RECONSTRUCT: &str = include_str!("../../../shaders/reconstruct.wgsl");
    /// Every shader, with its file name.
    pub const ALL: [(&str, &str); 4] = [
        ("fft_stage.wgsl", FFT_STAGE),
        ("fft_line.wgsl", FFT_LINE),
        ("convolve.wgsl", CONVOLVE),
        ("reconstruct.wgsl", RECONSTRUCT),
    ];
}
