//! Phasor-field reconstruction of time-resolved captures (paper Eq. 14, docs/equations.md §5.3).
//!
//! Plan, then execute: [`ReconstructionPlan::new`] checks the inputs, chooses the method, sizes
//! the padding and estimates the memory before anything large is allocated (refusing with
//! [`NlosError::TooLarge`] above the caller's limit); [`reconstruct`] runs it.
//!
//! The phasor field `P(s, f)` of [`crate::transient::phasor`] carries `e^{−j2πfτ}` for a return at path `τ`
//! (FFT sign), so focusing uses the forward kernels `e^{+jkr}` (module docs of `phasor`); the
//! intensity `|U|²` is the same as with docs/equations.md §5.3's `conj(P) ⊛ h*`. Methods:
//!
//! - [`ReconMethod::ConfocalFast`]: one-way propagation at half speed, `e^{jKr}/r` with `K = 2k` (the
//!   RSD kernel at wavelength `λ/2`), through its analytic transfer function
//!   `H = j e^{j2πqz}/q`, `q = √((2f)² − ν²)` (docs/equations.md §5.4). Because the inverse FFT
//!   is linear the kept frequencies are summed in the spectral domain: one inverse 2D FFT per
//!   depth. The phase `e^{j2πq z}` is stepped in z by a complex multiply and re-seeded in f64
//!   every [`RESEED_INTERVAL`] depths. Evanescent components (`ν ≥ 2f`) are dropped, and so are
//!   components whose kernel offset would fall outside the padded window at that depth (the
//!   band limit of Matsushima & Shimobaba, taken radially: the component ν comes from the
//!   offset `ρ = zν/q`, so it is kept while `z|ν_a|/q ≤ ρ_a` on both axes, `ρ_a` the largest
//!   wall-to-voxel offset along axis a), so the periodic transfer-function kernel does not wrap
//!   around and `1/q` stays bounded by `ρ_a/(z|ν_a|)`.
//! - [`ReconMethod::ConfocalExact`]: the fast path's kernel `e^{jKr}/r` sampled on the grid, FFT
//!   linear convolution per frequency and depth (the reference: slower, no approximation beyond
//!   the sampling).
//! - [`ReconMethod::NonConfocal`]: one fixed laser spot `l`. Per voxel `v` and frequency,
//!   `U(v) = Σ_f e^{+j2πf|v − l|} · [P_f ⊛ e^{jkr}/r](v)`: the laser-to-voxel leg is applied as
//!   its exact phase (docs/equations.md §5.6: illumination phase `e^{−jk|v−l|}` in the conjugate
//!   convention) without its `1/|v − l|` amplitude, and the voxel-to-wall leg is the one-way RSD
//!   kernel at wavelength `λ` (same transfer function, stepping and band limit as the fast
//!   path). The approximation is radiometric only: both legs' `1/r` amplitudes are not inverted.
//!   The illumination phase depends on f, so this needs one inverse FFT per (frequency, depth).
//!
//! Work buffers and FFTs are f32 (phases and distances computed in f64, then cast); FFT plans
//! come from [`crate::math::buffers::caches_f32`].

mod backend;
mod confocal;
pub mod error;
mod exact;
mod lanes;
mod nonconfocal;
mod pairs;
mod plan;
mod reference;
mod scaling;

use std::time::Instant;

pub use backend::{
    CpuReconstructor, PhasorWeights, Reconstruct, SpectralTables, finish, phasor_weights,
};
pub use error::{ReconPredictedError, Weighting};
use ndarray::Array3;
use num_complex::Complex32;
pub use pairs::{
    DEFAULT_MAX_PAIR_TERMS, MidpointReport, PairMethod, PairOptions, PairReconstruction,
    reconstruct_pairs,
};
pub use plan::{Depths, ReconMethod, ReconOptions, ReconstructionPlan};
pub use reference::{MAX_DIRECT_TERMS, direct_field};

use crate::error::{NlosError, Result};
use crate::transient::capture::{Acquisition, Transient};
use crate::transient::phasor::Pulse;
use crate::transient::reconstruct::confocal::confocal_fast;
use crate::transient::reconstruct::exact::confocal_exact;
use crate::transient::reconstruct::lanes::Geometry;
use crate::transient::reconstruct::nonconfocal::non_confocal;
use crate::transient::reconstruct::scaling::{pow2, scale_exponent, unscale_and_check};

/// Depths between two re-seeds of the stepped transfer-function phase. Each step multiplies by
/// `e^{j2πq·dz}` rounded to f32 (relative error ≤ √2·2⁻²⁴) and rounds the product (≤ √2·2⁻²⁴
/// more), so between re-seeds the error stays below `2·16·√2·2⁻²⁴ ≈ 2.7e-6` of each term: below
/// the f32 FFTs' own round-off.
pub const RESEED_INTERVAL: usize = 16;

/// Most depth planes one reconstruction takes.
pub const MAX_DEPTHS: usize = 1 << 16;

/// Deepest plane accepted (m): far beyond any capture's time window (one of 10 km needs
/// 67 µs of paths); the plan checks the window itself.
pub const MAX_DEPTH_M: f64 = 1e4;

/// Most worker threads [`set_global_threads`] accepts.
pub const MAX_THREADS: usize = 1024;

/// Default memory limit of a reconstruction (bytes): 8 GiB.
pub const DEFAULT_MEMORY_LIMIT: u64 = 8 << 30;

/// Wall-clock time of each stage (s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Timings {
    /// Temporal FFTs (the phasor field).
    pub phasor_s: f64,
    /// Spatial spectra of the phasor field and the lanes.
    pub spectra_s: f64,
    /// The depth loop.
    pub depths_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// The result of [`reconstruct`].
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// `|U|²`, shape `(nz, ny, nx)` on the plan's output grid (unnormalised).
    pub intensity: Array3<f32>,
    /// `U` if the plan asked for it.
    pub field: Option<Array3<Complex32>>,
    /// Stage timings.
    pub timings: Timings,
    /// The plan that ran.
    pub plan: ReconstructionPlan,
}

/// A progress callback: `(done, total)` depths.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Sets the number of worker threads (≥ 1) of rayon's global pool, which every parallel step
/// of this crate uses. Must run before the first parallel call of the process: once the pool
/// has started it cannot be resized, and this returns [`NlosError::ThreadPoolStarted`].
pub fn set_global_threads(threads: usize) -> Result<()> {
    if threads == 0 || threads > MAX_THREADS {
        return Err(NlosError::InvalidParameter {
            name: "worker threads",
            value: format!("{threads}"),
            range: "1 ..= 1024",
        });
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .map_err(|e| {
            // Rayon's two "a pool is already there" kinds have no source; a failure to spawn
            // the threads carries the OS error.
            if std::error::Error::source(&e).is_none() {
                NlosError::ThreadPoolStarted { threads }
            } else {
                NlosError::Internal(format!("cannot start {threads} worker threads: {e}"))
            }
        })
}

/// Worker threads of rayon's global pool (what [`set_global_threads`] set, else one per core).
pub fn global_threads() -> usize {
    rayon::current_num_threads()
}

/// Plans and runs in one call.
pub fn reconstruct_with(
    transient: &Transient,
    pulse: &Pulse,
    depths: Depths,
    options: &ReconOptions,
    progress: Option<Progress<'_>>,
) -> Result<Reconstruction> {
    let plan = ReconstructionPlan::new(transient, pulse, depths, options)?;
    reconstruct(transient, &plan, progress)
}

/// Runs `plan` on `transient` (which must be the capture it was planned for). `progress` is
/// called after each depth with `(done, total)`.
pub fn reconstruct(
    transient: &Transient,
    plan: &ReconstructionPlan,
    progress: Option<Progress<'_>>,
) -> Result<Reconstruction> {
    let t_all = Instant::now();
    check_capture(transient, plan)?;
    let t = Instant::now();
    // Work on the capture scaled by 2^−e (exact) so that its largest count is near 1: counts
    // near the f32 range (or its bottom) stay inside it through the FFTs and the sums.
    let exponent = scale_exponent(transient.data().iter().fold(0.0f32, |m, &v| m.max(v.abs())));
    let pf = crate::transient::phasor::phasor_field_scaled(transient, &plan.band, pow2(-exponent))?;
    let phasor_s = t.elapsed().as_secs_f64();
    let geo = Geometry::new(plan);
    let mut volume = Volume::new(plan, progress);
    let stages = match plan.method {
        ReconMethod::ConfocalFast => confocal_fast(plan, &geo, &pf, &mut volume),
        ReconMethod::NonConfocal => non_confocal(plan, &geo, &pf, &mut volume)?,
        ReconMethod::ConfocalExact => confocal_exact(plan, &geo, &pf, &mut volume),
        ReconMethod::Auto => {
            return Err(NlosError::Internal("unresolved method in a plan".into()));
        }
    };
    let Volume {
        mut intensity,
        mut field,
        ..
    } = volume;
    unscale_and_check(&mut intensity, field.as_mut(), exponent)?;
    Ok(Reconstruction {
        intensity,
        field,
        timings: Timings {
            phasor_s,
            spectra_s: stages.spectra_s,
            depths_s: stages.depths_s,
            total_s: t_all.elapsed().as_secs_f64(),
        },
        plan: plan.clone(),
    })
}

/// Refuses a capture other than the one `plan` was made for (grid, time bins, acquisition).
fn check_capture(transient: &Transient, plan: &ReconstructionPlan) -> Result<()> {
    if *transient.grid() != plan.wall || transient.nt() != plan.nt {
        let (ny, nx) = plan.wall.shape();
        return Err(NlosError::ShapeMismatch {
            what: "capture vs the capture the plan was made for (ny, nx, nt)",
            expected: vec![ny, nx, plan.nt],
            got: transient.data().shape().to_vec(),
        });
    }
    if let (Acquisition::NonConfocal { laser: got }, Acquisition::NonConfocal { laser: planned }) =
        (transient.acquisition(), plan.acquisition)
        && got != planned
    {
        return Err(NlosError::InvalidParameter {
            name: "capture's laser spot [x, y, z] (m)",
            value: format!("{got:?}"),
            range: "the laser spot of the capture the plan was made for",
        });
    }
    if transient.acquisition() != plan.acquisition {
        return Err(NlosError::AcquisitionMismatch {
            what: "the reconstruction plan",
            expected: plan.acquisition.name(),
            got: transient.acquisition().name(),
        });
    }
    Ok(())
}

/// Wall-clock time of a path's two stages (s): the spatial spectra (and lanes), the depth loop.
struct StageTimes {
    spectra_s: f64,
    depths_s: f64,
}

/// The volume being filled plane by plane, and the progress callback told of each plane.
struct Volume<'a> {
    intensity: Array3<f32>,
    field: Option<Array3<Complex32>>,
    done: usize,
    progress: Option<Progress<'a>>,
}

impl<'a> Volume<'a> {
    fn new(plan: &ReconstructionPlan, progress: Option<Progress<'a>>) -> Self {
        let (nz, nyo, nxo) = plan.output_shape();
        Self {
            intensity: Array3::<f32>::zeros((nz, nyo, nxo)),
            field: plan
                .keep_field
                .then(|| Array3::<Complex32>::zeros((nz, nyo, nxo))),
            done: 0,
            progress,
        }
    }

    /// Writes plane `d` from the field `u` (rows of stride `stride`, the output window at the
    /// top left): `|u|²` and, if kept, `u`; then reports the progress.
    fn write_plane(&mut self, d: usize, u: &[Complex32], stride: usize) {
        let mut plane = self.intensity.index_axis_mut(ndarray::Axis(0), d);
        for ((i, j), v) in plane.indexed_iter_mut() {
            *v = u[i * stride + j].norm_sqr();
        }
        if let Some(fl) = self.field.as_mut() {
            let mut fp = fl.index_axis_mut(ndarray::Axis(0), d);
            for ((i, j), v) in fp.indexed_iter_mut() {
                *v = u[i * stride + j];
            }
        }
        self.done += 1;
        if let Some(p) = self.progress {
            p(self.done, self.intensity.dim().0);
        }
    }
}
