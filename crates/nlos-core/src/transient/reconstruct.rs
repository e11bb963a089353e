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
//! - [`ReconMethod::ConfocalExact`]: the round-trip kernel `e^{j2kr}/r²` sampled on the grid, FFT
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

use std::fmt;
use std::sync::Arc;
use std::time::Instant;

use ndarray::Array3;
use num_complex::{Complex32, Complex64};
use rayon::prelude::*;
use rustfft::{Fft, FftDirection};

use crate::error::{NlosError, Result};
use crate::propagation::fast_len;
use crate::propagation::grid::Grid2;
use crate::propagation::kernel::cis_turns;
use crate::transient::capture::{Acquisition, Transient};
use crate::transient::phasor::{
    DEFAULT_SPECTRUM_THRESHOLD, FrequencyBand, PhasorField, Pulse, phasor_field_bytes,
};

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

/// Relative tolerance on the output grid spacing equalling the wall spacing.
const SPACING_RTOL: f64 = 1e-9;

/// Bytes per kept spectral entry of a lane: index (u32), q (f64), seed, state and step (c32).
const LANE_ENTRY_BYTES: u64 = 4 + 8 + 3 * 8;

/// The depths of the volume (m): `start, start + step, …` up to `stop` inclusive (within a
/// 1e-9 fraction of a step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Depths {
    /// First depth (m, > 0).
    pub start: f64,
    /// Last depth (m, ≥ start).
    pub stop: f64,
    /// Step (m, > 0).
    pub step: f64,
}

impl Depths {
    /// `start..=stop` by `step` (m).
    pub fn new(start: f64, stop: f64, step: f64) -> Self {
        Self { start, stop, step }
    }

    /// The depth values (m), checked.
    pub fn values(&self) -> Result<Vec<f64>> {
        crate::error::positive_finite("depth start (m)", self.start)?;
        crate::error::finite("depth stop (m)", self.stop)?;
        crate::error::positive_finite("depth step (m)", self.step)?;
        if self.stop < self.start {
            return Err(NlosError::Empty {
                what: "depth range (stop < start)",
            });
        }
        if self.stop > MAX_DEPTH_M {
            return Err(NlosError::InvalidParameter {
                name: "depth stop (m)",
                value: format!("{}", self.stop),
                range: "<= 1e4 m (and within the capture's time window)",
            });
        }
        // Counted in f64 first: a tiny step must not overflow the integer count.
        let count = ((self.stop - self.start) / self.step + 1e-9).floor() + 1.0;
        if count.is_nan() || count > MAX_DEPTHS as f64 {
            return Err(NlosError::InvalidParameter {
                name: "depth count (stop − start)/step + 1",
                value: format!("{count:.0}"),
                range: "1 ..= 65536 (raise the step or narrow the range)",
            });
        }
        let n = count as usize;
        Ok((0..n).map(|d| self.start + d as f64 * self.step).collect())
    }
}

/// Reconstruction method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ReconMethod {
    /// Confocal captures: [`ReconMethod::ConfocalFast`]; non-confocal: [`ReconMethod::NonConfocal`].
    #[default]
    Auto,
    /// Confocal, analytic transfer function at half speed, spectral sum, stepped phase.
    ConfocalFast,
    /// Confocal, sampled round-trip kernel `e^{j2kr}/r²`, FFT convolution per (f, z).
    ConfocalExact,
    /// One laser spot: illumination phase per voxel plus one-way sensor-side RSD.
    NonConfocal,
}

impl ReconMethod {
    /// Name (`auto`, `confocal-fast`, `confocal-exact`, `non-confocal`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::ConfocalFast => "confocal-fast",
            Self::ConfocalExact => "confocal-exact",
            Self::NonConfocal => "non-confocal",
        }
    }
}

/// Options of [`ReconstructionPlan::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReconOptions {
    /// Method (default [`ReconMethod::Auto`]).
    pub method: ReconMethod,
    /// Relative pulse-spectrum threshold for keeping a frequency bin (see
    /// [`FrequencyBand::new`]).
    pub threshold: f64,
    /// Output window (same spacing as the wall grid); `None` = the wall grid.
    pub output: Option<Grid2>,
    /// Refuse plans whose memory estimate exceeds this (bytes).
    pub memory_limit_bytes: u64,
    /// Also return the complex field `U` (nz, ny, nx).
    pub keep_field: bool,
}

impl Default for ReconOptions {
    fn default() -> Self {
        Self {
            method: ReconMethod::Auto,
            threshold: DEFAULT_SPECTRUM_THRESHOLD,
            output: None,
            memory_limit_bytes: DEFAULT_MEMORY_LIMIT,
            keep_field: false,
        }
    }
}

/// A checked reconstruction: what will be computed, how, and at what memory cost.
#[derive(Debug, Clone, PartialEq)]
pub struct ReconstructionPlan {
    method: ReconMethod,
    reason: &'static str,
    acquisition: Acquisition,
    depths: Vec<f64>,
    band: FrequencyBand,
    pulse: Pulse,
    wall: Grid2,
    output: Grid2,
    nt: usize,
    /// Padded FFT shape (npy, npx).
    padded: (usize, usize),
    memory_bytes: u64,
    keep_field: bool,
    warnings: Vec<String>,
}

/// Wave number scale of the one-way kernel per temporal frequency: 2 for the confocal round
/// trip at half speed (K = 2k), 1 for the non-confocal sensor leg.
fn lane_scale(method: ReconMethod) -> f64 {
    if method == ReconMethod::NonConfocal {
        1.0
    } else {
        2.0
    }
}

impl ReconstructionPlan {
    /// Plans the reconstruction of `transient` with virtual pulse `pulse` into `depths`
    /// ([`ReconstructionPlan::for_capture_shape`] of its grid, time axis and acquisition).
    pub fn new(
        transient: &Transient,
        pulse: &Pulse,
        depths: Depths,
        options: &ReconOptions,
    ) -> Result<Self> {
        Self::for_capture_shape(
            transient.grid(),
            transient.nt(),
            transient.t0_m(),
            transient.bin_m(),
            transient.acquisition(),
            pulse,
            depths,
            options,
        )
    }

    /// Plans the reconstruction of a capture known only by its shape: wall `grid`, `nt` bins
    /// of `bin_m` (m of optical path) from `t0_m`, and its `acquisition` (e.g. from a file's
    /// metadata, before its counts are read). [`reconstruct`] later checks that the capture
    /// matches.
    #[allow(clippy::too_many_arguments)]
    pub fn for_capture_shape(
        grid: &Grid2,
        nt: usize,
        t0_m: f64,
        bin_m: f64,
        acquisition: Acquisition,
        pulse: &Pulse,
        depths: Depths,
        options: &ReconOptions,
    ) -> Result<Self> {
        let t0_m = crate::error::finite("time origin t0 (m of optical path)", t0_m)?;
        let zs = depths.values()?;
        let acq = acquisition;
        let (method, reason) = match (options.method, acq) {
            (ReconMethod::Auto, Acquisition::Confocal)
            | (ReconMethod::ConfocalFast, Acquisition::Confocal) => (
                ReconMethod::ConfocalFast,
                "confocal capture: analytic RSD transfer function at half speed (K = 2k), \
                 frequencies summed in the spectral domain, one inverse FFT per depth",
            ),
            (ReconMethod::ConfocalExact, Acquisition::Confocal) => (
                ReconMethod::ConfocalExact,
                "requested: sampled round-trip kernel e^{j2kr}/r², FFT convolution per \
                 frequency and depth (reference)",
            ),
            (ReconMethod::Auto, Acquisition::NonConfocal { .. })
            | (ReconMethod::NonConfocal, Acquisition::NonConfocal { .. }) => (
                ReconMethod::NonConfocal,
                "single laser spot: per-voxel illumination phase with the one-way RSD \
                 sensor kernel, one inverse FFT per frequency and depth",
            ),
            (m, a) => {
                let (what, expected) = match m {
                    ReconMethod::ConfocalFast => ("method confocal-fast", "confocal"),
                    ReconMethod::ConfocalExact => ("method confocal-exact", "confocal"),
                    ReconMethod::NonConfocal => ("method non-confocal", "non-confocal"),
                    ReconMethod::Auto => {
                        return Err(NlosError::Internal(format!(
                            "method auto found no path for a {} capture",
                            a.name()
                        )));
                    }
                };
                return Err(NlosError::AcquisitionMismatch {
                    what,
                    expected,
                    got: a.name(),
                });
            }
        };
        let band = FrequencyBand::new(pulse, nt, bin_m, options.threshold)?;
        let wall = *grid;
        let output = options.output.unwrap_or(wall);
        for (a, b, name) in [
            (
                wall.x.spacing(),
                output.x.spacing(),
                "output spacing along x (m)",
            ),
            (
                wall.y.spacing(),
                output.y.spacing(),
                "output spacing along y (m)",
            ),
        ] {
            if ((a - b) / a).abs() > SPACING_RTOL {
                return Err(NlosError::InvalidParameter {
                    name,
                    value: format!("{b}"),
                    range: "equal to the wall spacing (relative difference <= 1e-9)",
                });
            }
        }
        let (ny, nx) = wall.shape();
        let (nyo, nxo) = output.shape();
        let padded = (fast_len(ny + nyo - 1), fast_len(nx + nxo - 1));
        let np = padded.0 * padded.1;
        let nz = zs.len();
        let nf = band.len();
        let threads = rayon::current_num_threads().max(1) as u64;
        let c32 = 8u64;
        let mut mem = phasor_field_bytes(ny * nx, nt, nf);
        mem += (nz * nyo * nxo) as u64 * 4;
        if options.keep_field {
            mem += (nz * nyo * nxo) as u64 * c32;
        }
        // Forward transforms of P_f run in parallel, two padded buffers each.
        mem += threads * 2 * np as u64 * c32;
        let area =
            wall.x.extent() * wall.y.extent() / (ny * nx) as f64 * (padded.0 * padded.1) as f64;
        let entries = |f: f64| -> u64 {
            let kk = lane_scale(method) * f;
            let disk = std::f64::consts::PI * kk * kk * area + 4.0 * (padded.0 + padded.1) as f64;
            (disk.ceil() as u64).min(np as u64)
        };
        match method {
            ReconMethod::ConfocalFast => {
                mem += band.freqs.iter().map(|&f| entries(f)).sum::<u64>() * LANE_ENTRY_BYTES;
                mem += threads * np as u64 * c32 + (nyo * padded.1) as u64 * c32;
            }
            ReconMethod::NonConfocal => {
                mem += band.freqs.iter().map(|&f| entries(f)).sum::<u64>() * LANE_ENTRY_BYTES;
                mem += threads * (np + nyo * padded.1 + nyo * nxo) as u64 * c32;
            }
            ReconMethod::ConfocalExact => {
                mem += nf as u64 * np as u64 * c32;
                mem += threads * 3 * np as u64 * c32 + (nyo * padded.1) as u64 * c32;
            }
            ReconMethod::Auto => {}
        }
        if mem > options.memory_limit_bytes {
            return Err(NlosError::TooLarge {
                what: "phasor-field reconstruction (plan estimate)",
                needed_bytes: mem,
                limit_bytes: options.memory_limit_bytes,
            });
        }
        let mut warnings = Vec::new();
        let dmax = wall.x.spacing().max(wall.y.spacing());
        if pulse.wavelength_m() < 2.0 * dmax {
            warnings.push(format!(
                "central wavelength λ_c = {} m is below 2× the wall spacing ({} m): the phasor \
                 wavefronts are spatially aliased on the wall (use λ_c >= 2–3 Δ)",
                pulse.wavelength_m(),
                2.0 * dmax
            ));
        }
        let rep = band.report();
        if rep.wavelength_min_m < 2.0 * dmax && pulse.wavelength_m() >= 2.0 * dmax {
            warnings.push(format!(
                "the shortest kept wavelength {:.4} m is below 2× the wall spacing ({} m)",
                rep.wavelength_min_m,
                2.0 * dmax
            ));
        }
        let t_end = t0_m + nt as f64 * bin_m;
        let path_to = |z: f64| match acq {
            Acquisition::Confocal => 2.0 * z,
            Acquisition::NonConfocal { laser } => (z - laser[2]).abs() + z,
        };
        let z_last = zs[nz - 1];
        let min_path = path_to(z_last);
        if path_to(zs[0]) > t_end {
            return Err(NlosError::InvalidParameter {
                name: "depth start (m)",
                value: format!(
                    "{} (needs paths of {:.4} m; the capture's time window ends at {t_end:.4} m)",
                    zs[0],
                    path_to(zs[0])
                ),
                range: "a depth whose shortest path the time window reaches (confocal: \
                        z <= window end / 2); beyond it every plane would be empty",
            });
        }
        if min_path > t_end {
            warnings.push(format!(
                "the deepest plane (z = {z_last} m) needs paths >= {min_path:.4} m, beyond the \
                 time window's end ({t_end:.4} m)"
            ));
        }
        Ok(Self {
            method,
            reason,
            acquisition: acq,
            depths: zs,
            band,
            pulse: *pulse,
            wall,
            output,
            nt,
            padded,
            memory_bytes: mem,
            keep_field: options.keep_field,
            warnings,
        })
    }

    /// The method chosen.
    pub fn method(&self) -> ReconMethod {
        self.method
    }

    /// Why this method.
    pub fn reason(&self) -> &'static str {
        self.reason
    }

    /// Depths of the volume (m).
    pub fn depths(&self) -> &[f64] {
        &self.depths
    }

    /// The kept frequency bins.
    pub fn band(&self) -> &FrequencyBand {
        &self.band
    }

    /// The virtual pulse.
    pub fn pulse(&self) -> &Pulse {
        &self.pulse
    }

    /// The output grid (m).
    pub fn output_grid(&self) -> &Grid2 {
        &self.output
    }

    /// The padded FFT shape `(npy, npx)`.
    pub fn padded(&self) -> (usize, usize) {
        self.padded
    }

    /// Estimated peak memory of the run (bytes, excluding the capture itself).
    pub fn memory_bytes(&self) -> u64 {
        self.memory_bytes
    }

    /// Warnings (under-sampling, time window too short).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Output shape `(nz, ny, nx)`.
    pub fn output_shape(&self) -> (usize, usize, usize) {
        let (ny, nx) = self.output.shape();
        (self.depths.len(), ny, nx)
    }
}

impl fmt::Display for ReconstructionPlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (nz, ny, nx) = self.output_shape();
        let (wy, wx) = self.wall.shape();
        writeln!(
            f,
            "reconstruction plan: {} ({})",
            self.method.name(),
            self.reason
        )?;
        writeln!(
            f,
            "  capture: {} on {}×{} wall points (Δ = {} × {} m), {} time bins",
            self.acquisition.name(),
            wx,
            wy,
            self.wall.x.spacing(),
            self.wall.y.spacing(),
            self.nt
        )?;
        writeln!(
            f,
            "  pulse: λ_c = {} m, {} cycles (σ = {:.4} m)",
            self.pulse.wavelength_m(),
            self.pulse.cycles(),
            self.pulse.sigma_m()
        )?;
        writeln!(f, "  frequencies: {}", self.band.report())?;
        writeln!(
            f,
            "  depths: {} from {} to {} m",
            nz,
            self.depths[0],
            self.depths[nz - 1]
        )?;
        writeln!(
            f,
            "  output: {}×{} centred on ({}, {}) m; padding {}×{} (x×y)",
            nx,
            ny,
            self.output.x.center(),
            self.output.y.center(),
            self.padded.1,
            self.padded.0
        )?;
        if self.method != ReconMethod::ConfocalExact {
            writeln!(
                f,
                "  phase stepping: re-seeded every {RESEED_INTERVAL} depths (drift < 3e-6)"
            )?;
        }
        write!(
            f,
            "  memory estimate: {:.1} MiB",
            self.memory_bytes as f64 / (1u64 << 20) as f64
        )?;
        for w in &self.warnings {
            write!(f, "\n  warning: {w}")?;
        }
        Ok(())
    }
}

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

/// Frequency (cycles/m) of FFT index `k` of an `n`-point axis of spacing `d`.
#[inline]
fn fft_freq(k: usize, n: usize, d: f64) -> f64 {
    let s = if k < n.div_ceil(2) {
        k as f64
    } else {
        k as f64 - n as f64
    };
    s / (n as f64 * d)
}

/// Shared geometry of a run.
struct Geometry {
    npy: usize,
    npx: usize,
    ny: usize,
    nx: usize,
    nyo: usize,
    nxo: usize,
    dx: f64,
    dy: f64,
    /// Output start minus wall start (m).
    shift: (f64, f64),
    /// Largest wall-to-voxel lateral offsets (m).
    rho: (f64, f64),
    fwd_x: Arc<dyn Fft<f32>>,
    fwd_y: Arc<dyn Fft<f32>>,
    inv_x: Arc<dyn Fft<f32>>,
    inv_y: Arc<dyn Fft<f32>>,
}

impl Geometry {
    fn new(plan: &ReconstructionPlan) -> Self {
        let (npy, npx) = plan.padded;
        let (ny, nx) = plan.wall.shape();
        let (nyo, nxo) = plan.output.shape();
        let (dx, dy) = (plan.wall.x.spacing(), plan.wall.y.spacing());
        let shift = (
            plan.output.x.start() - plan.wall.x.start(),
            plan.output.y.start() - plan.wall.y.start(),
        );
        let rho = (
            (shift.0 + (nxo - 1) as f64 * dx)
                .abs()
                .max((shift.0 - (nx - 1) as f64 * dx).abs()),
            (shift.1 + (nyo - 1) as f64 * dy)
                .abs()
                .max((shift.1 - (ny - 1) as f64 * dy).abs()),
        );
        let c = crate::math::buffers::caches_f32();
        Self {
            npy,
            npx,
            ny,
            nx,
            nyo,
            nxo,
            dx,
            dy,
            shift,
            rho,
            fwd_x: c.fft(npx, FftDirection::Forward),
            fwd_y: c.fft(npy, FftDirection::Forward),
            inv_x: c.fft(npx, FftDirection::Inverse),
            inv_y: c.fft(npy, FftDirection::Inverse),
        }
    }

    fn np(&self) -> usize {
        self.npx * self.npy
    }

    /// The spatial spectrum of the phasor field at kept frequency `q` into `out` (transposed
    /// layout, see [`Geometry::forward`]); `work` is `npy × npx` scratch.
    fn spectrum(&self, pf: &PhasorField, q: usize, work: &mut [Complex32], out: &mut [Complex32]) {
        self.place(pf.data.index_axis(ndarray::Axis(0), q), work);
        self.forward(self.ny, work, out);
    }

    /// Forward 2D FFT of `src` (`rows × npx` row-major, rows beyond are zero) into `out` in
    /// transposed layout `out[kx·npy + ky]`; `work` is `npy × npx` scratch.
    fn forward(&self, src_rows: usize, work: &mut [Complex32], out: &mut [Complex32]) {
        let (npx, npy) = (self.npx, self.npy);
        fft_rows(&mut work[..src_rows * npx], npx, &self.fwd_x);
        let zero = Complex32::new(0.0, 0.0);
        out.par_chunks_mut(npy).enumerate().for_each(|(kx, col)| {
            for (y, o) in col.iter_mut().enumerate() {
                *o = if y < src_rows {
                    work[y * npx + kx]
                } else {
                    zero
                };
            }
        });
        fft_rows(out, npy, &self.fwd_y);
    }

    /// Inverse 2D FFT of a transposed-layout spectrum `spec` (destroyed), normalised by
    /// `1/(npx·npy)`, into `work` rows `0..nyo` (`nyo × npx`, columns `0..nxo` are the window).
    fn inverse(&self, spec: &mut [Complex32], work: &mut [Complex32]) {
        let (npx, npy) = (self.npx, self.npy);
        fft_rows(spec, npy, &self.inv_y);
        let spec = &*spec;
        work[..self.nyo * npx]
            .par_chunks_mut(npx)
            .enumerate()
            .for_each(|(y, row)| {
                for (kx, o) in row.iter_mut().enumerate() {
                    *o = spec[kx * npy + y];
                }
            });
        fft_rows(&mut work[..self.nyo * npx], npx, &self.inv_x);
        let s = 1.0 / (npx * npy) as f32;
        work[..self.nyo * npx].par_iter_mut().for_each(|v| *v *= s);
    }

    /// Places a wall plane `(ny, nx)` into the top-left of a zeroed `npy × npx` buffer.
    fn place(&self, plane: ndarray::ArrayView2<'_, Complex32>, work: &mut [Complex32]) {
        let zero = Complex32::new(0.0, 0.0);
        work.iter_mut().for_each(|v| *v = zero);
        for (i, row) in plane.outer_iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                work[i * self.npx + j] = v;
            }
        }
    }
}

/// In-place FFTs of consecutive rows of length `len`, split across threads.
fn fft_rows(buf: &mut [Complex32], len: usize, fft: &Arc<dyn Fft<f32>>) {
    let rows = buf.len() / len;
    if rows == 0 {
        return;
    }
    let per = rows
        .div_ceil(2 * rayon::current_num_threads().max(1))
        .max(1);
    buf.par_chunks_mut(per * len).for_each(|chunk| {
        let mut scratch = vec![Complex32::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        fft.process_with_scratch(chunk, &mut scratch);
    });
}

/// The deepest plane (m) at which spectral component `(ν_x, ν_y)` of the transfer function
/// `j e^{j2πqz}/q` (`q = √(K² − ν²)`, cycles/m) still comes from a kernel offset inside the
/// padded window, or `None` when it never does.
///
/// A component ν of `e^{jKr}/r` at depth z comes from the offset where the kernel's local
/// frequency `K ρ/r` equals ν, i.e. `ρ = z ν/q` (stationary phase). It lies within the largest
/// wall-to-voxel offsets `ρ_max` when `z |ν_a|/q ≤ ρ_max,a` on both axes, so
/// `z_max = min_a ρ_max,a q/|ν_a|`. The limit uses the radial `q`: a per-axis `√(K² − ν_a²)`
/// passes diagonal components grazing `|ν| → K`, where `1/q` is unbounded (a single entry with
/// `q ≈ 1e-8 K` was enough to fill whole planes with NaN, or to scale them by 1e8). Entries
/// with `q ≤ 0` (on or beyond the evanescent edge) are never kept.
fn band_limit_depth(nux: f64, nuy: f64, q: f64, rho: (f64, f64)) -> Option<f64> {
    if !(q > 0.0 && q.is_finite()) {
        return None;
    }
    let lim = |nu: f64, r: f64| {
        if nu == 0.0 {
            f64::INFINITY
        } else {
            r * q / nu.abs()
        }
    };
    let z = lim(nux, rho.0).min(lim(nuy, rho.1));
    (z > 0.0).then_some(z)
}

/// One kept frequency's spectral entries, sorted so that the entries still inside the band
/// limit at depth `d` are the prefix `..active[d]`.
struct Lane {
    /// Temporal frequency (cycles/m of path).
    f: f64,
    idx: Vec<u32>,
    /// `q = √(K² − ν²)` (cycles/m).
    q: Vec<f64>,
    /// `P̂_f · j/q · e^{j2πν·shift}`.
    seed: Vec<Complex32>,
    /// `seed · e^{j2πq z}` at the current depth.
    state: Vec<Complex32>,
    /// `e^{j2πq dz}`.
    step: Vec<Complex32>,
    active: Vec<u32>,
}

impl Lane {
    fn build(geo: &Geometry, f: f64, kscale: f64, spec: &[Complex32], zs: &[f64]) -> Self {
        let kk = kscale * f;
        let dz = if zs.len() > 1 { zs[1] - zs[0] } else { 0.0 };
        let (npx, npy) = (geo.npx, geo.npy);
        // (depth count, index, q, seed)
        let mut ent: Vec<(u32, u32, f64, Complex32)> = Vec::new();
        for kx in 0..npx {
            let nux = fft_freq(kx, npx, geo.dx);
            if nux.abs() >= kk {
                continue;
            }
            for ky in 0..npy {
                let nuy = fft_freq(ky, npy, geo.dy);
                let nu2 = nux * nux + nuy * nuy;
                if nu2 >= kk * kk {
                    continue;
                }
                let nu = nu2.sqrt();
                let q = ((kk - nu) * (kk + nu)).sqrt();
                let Some(zmax) = band_limit_depth(nux, nuy, q, geo.rho) else {
                    continue;
                };
                let count = zs.partition_point(|&z| z <= zmax);
                if count == 0 {
                    continue;
                }
                let i = kx * npy + ky;
                // RSD transfer function j e^{j2πqz}/q (docs/equations.md §5.4), shifted to the
                // output window's origin.
                let s = Complex64::new(0.0, 1.0 / q)
                    * cis_turns(nux * geo.shift.0 + nuy * geo.shift.1)
                    * Complex64::new(f64::from(spec[i].re), f64::from(spec[i].im));
                ent.push((
                    count as u32,
                    i as u32,
                    q,
                    Complex32::new(s.re as f32, s.im as f32),
                ));
            }
        }
        ent.sort_unstable_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        let active = (0..zs.len())
            .map(|d| ent.partition_point(|e| e.0 as usize > d) as u32)
            .collect();
        let step = ent
            .iter()
            .map(|e| {
                let c = cis_turns(e.2 * dz);
                Complex32::new(c.re as f32, c.im as f32)
            })
            .collect();
        Self {
            f,
            idx: ent.iter().map(|e| e.1).collect(),
            q: ent.iter().map(|e| e.2).collect(),
            seed: ent.iter().map(|e| e.3).collect(),
            state: vec![Complex32::new(0.0, 0.0); ent.len()],
            step,
            active,
        }
    }

    fn len(&self) -> usize {
        self.idx.len()
    }

    /// Sets the state of the first `n` entries to `seed · e^{j2πqz}` (phase in f64).
    fn reseed(&mut self, z: f64, n: usize) {
        for i in 0..n {
            let c = cis_turns(self.q[i] * z);
            self.state[i] = self.seed[i] * Complex32::new(c.re as f32, c.im as f32);
        }
    }

    /// Adds the active states at depth `d` into `acc`, then steps them to the next depth
    /// (re-seeding at multiples of [`RESEED_INTERVAL`]).
    fn accumulate(&mut self, d: usize, zs: &[f64], acc: &mut [Complex32]) {
        let n = self.active[d] as usize;
        if d.is_multiple_of(RESEED_INTERVAL) {
            self.reseed(zs[d], n);
        }
        for i in 0..n {
            acc[self.idx[i] as usize] += self.state[i];
            self.state[i] *= self.step[i];
        }
    }
}

/// Spreads lanes over `groups` groups of similar total size (largest first).
fn balance(mut lanes: Vec<Lane>, groups: usize) -> Vec<Vec<Lane>> {
    lanes.sort_by_key(|l| std::cmp::Reverse(l.len()));
    let mut out: Vec<(usize, Vec<Lane>)> = (0..groups.max(1)).map(|_| (0, Vec::new())).collect();
    for l in lanes {
        let g = out
            .iter_mut()
            .min_by_key(|(s, _)| *s)
            .expect("at least one group");
        g.0 += l.len();
        g.1.push(l);
    }
    out.into_iter()
        .map(|(_, v)| v)
        .filter(|v| !v.is_empty())
        .collect()
}

/// `2^e` as f32 (`e` within ±126, where it is exact).
fn pow2(e: i32) -> f32 {
    f32::from_bits(((e.clamp(-126, 127) + 127) as u32) << 23)
}

/// The exponent `e` with `max · 2^−e` in `[0.5, 1)`, for `max > 0` (0 otherwise), clamped so
/// that `2^±e` is a normal f32.
fn scale_exponent(max: f32) -> i32 {
    if !(max > 0.0 && max.is_finite()) {
        return 0;
    }
    let (_, e) = frexp(f64::from(max));
    e.clamp(-120, 120)
}

/// `(m, e)` with `x = m · 2^e`, `m` in `[0.5, 1)` (x > 0, finite).
fn frexp(x: f64) -> (f64, i32) {
    let e = x.log2().floor() as i32 + 1;
    let m = x / 2f64.powi(e);
    // log2 can be off by one at exact powers of two.
    if m >= 1.0 {
        (m / 2.0, e + 1)
    } else if m < 0.5 {
        (m * 2.0, e - 1)
    } else {
        (m, e)
    }
}

/// Undoes the input scale `2^−e` on the volume (intensity by `2^{2e}`, field by `2^e`),
/// refusing a volume whose values would not fit in f32 and any non-finite value (naming the
/// stage), so that no inf or NaN reaches the caller.
fn unscale_and_check(
    intensity: &mut Array3<f32>,
    field: Option<&mut Array3<Complex32>>,
    e: i32,
) -> Result<()> {
    if let Some((idx, v)) = intensity.indexed_iter().find(|(_, v)| !v.is_finite()) {
        // Finite inputs, bounded weights and a normalised capture: this is a bug.
        return Err(NlosError::Internal(format!(
            "reconstructed intensity (depth stage) holds a non-finite value ({v}) at (z, y, x) \
             {idx:?}; nothing was written"
        )));
    }
    let max = f64::from(intensity.iter().fold(0.0f32, |m, &v| m.max(v)));
    let gain = 2f64.powi(2 * e);
    let top = max * gain;
    if top > f64::from(f32::MAX) {
        return Err(NlosError::OutOfRange {
            what: "reconstructed intensity",
            detail: format!(
                "its peak would be {top:.3e}, above the f32 range of the volume ({:.3e}): \
                 scale the capture's counts down (by 2^{} or more)",
                f32::MAX,
                ((top / f64::from(f32::MAX)).log2() / 2.0).ceil() as i64
            ),
        });
    }
    if max > 0.0 && top < f64::from(f32::MIN_POSITIVE) {
        return Err(NlosError::OutOfRange {
            what: "reconstructed intensity",
            detail: format!(
                "its peak would be {top:.3e}, below the smallest normal f32 ({:.3e}), so the \
                 volume would be written as zeros: scale the capture's counts up",
                f32::MIN_POSITIVE
            ),
        });
    }
    if e != 0 {
        // In f64, then rounded once: exact for normal results.
        intensity.par_mapv_inplace(|v| (f64::from(v) * gain) as f32);
        if let Some(f) = field {
            let h = 2f64.powi(e);
            f.par_mapv_inplace(|v| {
                Complex32::new((f64::from(v.re) * h) as f32, (f64::from(v.im) * h) as f32)
            });
        }
    }
    Ok(())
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

/// The lanes of every kept frequency (fast and non-confocal paths), each built as soon as its
/// spatial spectrum is computed so that only `threads` full spectra exist at once.
fn build_lanes(plan: &ReconstructionPlan, geo: &Geometry, pf: &PhasorField) -> Vec<Lane> {
    let zero = Complex32::new(0.0, 0.0);
    let np = geo.np();
    let kscale = lane_scale(plan.method);
    (0..plan.band.len())
        .into_par_iter()
        .map_init(
            || (vec![zero; np], vec![zero; np]),
            |(work, out), q| {
                geo.spectrum(pf, q, work, out);
                Lane::build(geo, plan.band.freqs[q], kscale, out, &plan.depths)
            },
        )
        .collect()
}

/// [`ReconMethod::ConfocalFast`]: per depth, the lanes' stepped spectral terms summed per group in
/// parallel, the groups summed, and one inverse 2D FFT.
fn confocal_fast(
    plan: &ReconstructionPlan,
    geo: &Geometry,
    pf: &PhasorField,
    volume: &mut Volume<'_>,
) -> StageTimes {
    let t = Instant::now();
    let lanes = build_lanes(plan, geo, pf);
    let spectra_s = t.elapsed().as_secs_f64();
    let t_depth = Instant::now();
    let zs = &plan.depths;
    let zero = Complex32::new(0.0, 0.0);
    let np = geo.np();
    let mut groups = balance(lanes, rayon::current_num_threads().max(1));
    let mut accs: Vec<Vec<Complex32>> = groups.iter().map(|_| vec![zero; np]).collect();
    let mut work = vec![zero; geo.nyo * geo.npx];
    for d in 0..zs.len() {
        groups
            .par_iter_mut()
            .zip(accs.par_iter_mut())
            .for_each(|(g, acc)| {
                acc.iter_mut().for_each(|v| *v = zero);
                for lane in g.iter_mut() {
                    lane.accumulate(d, zs, acc);
                }
            });
        let (first, rest) = accs.split_at_mut(1);
        let first = &mut first[0];
        if !rest.is_empty() {
            first
                .par_chunks_mut(4096)
                .enumerate()
                .for_each(|(c, chunk)| {
                    for r in rest.iter() {
                        for (v, w) in chunk.iter_mut().zip(&r[c * 4096..]) {
                            *v += *w;
                        }
                    }
                });
        }
        geo.inverse(first, &mut work);
        volume.write_plane(d, &work, geo.npx);
    }
    StageTimes {
        spectra_s,
        depths_s: t_depth.elapsed().as_secs_f64(),
    }
}

/// [`ReconMethod::NonConfocal`]: per depth and lane, the lane's spectral terms through one inverse
/// 2D FFT, times the illumination phase of each voxel, summed over the lanes.
fn non_confocal(
    plan: &ReconstructionPlan,
    geo: &Geometry,
    pf: &PhasorField,
    volume: &mut Volume<'_>,
) -> Result<StageTimes> {
    // Planning pairs this method with non-confocal captures only, and `check_capture` holds
    // the capture to the plan's acquisition.
    let Acquisition::NonConfocal { laser } = plan.acquisition else {
        return Err(NlosError::Internal(
            "non-confocal path reached with a confocal plan".into(),
        ));
    };
    let t = Instant::now();
    let lanes = build_lanes(plan, geo, pf);
    let spectra_s = t.elapsed().as_secs_f64();
    let t_depth = Instant::now();
    let zs = &plan.depths;
    let zero = Complex32::new(0.0, 0.0);
    let np = geo.np();
    let (nyo, nxo) = (geo.nyo, geo.nxo);
    let mut groups = balance(lanes, rayon::current_num_threads().max(1));
    let nwin = nyo * nxo;
    let ox = plan.output.x.coords();
    let oy = plan.output.y.coords();
    let mut bufs: Vec<(Vec<Complex32>, Vec<Complex32>, Vec<Complex32>)> = groups
        .iter()
        .map(|_| (vec![zero; np], vec![zero; nyo * geo.npx], vec![zero; nwin]))
        .collect();
    let mut dist = vec![0.0f64; nwin];
    for (d, &z) in zs.iter().enumerate() {
        // |v − l| per voxel of this plane, f64.
        dist.par_iter_mut().enumerate().for_each(|(p, r)| {
            let (x, y) = (ox[p % nxo], oy[p / nxo]);
            *r = ((x - laser[0]).powi(2) + (y - laser[1]).powi(2) + (z - laser[2]).powi(2)).sqrt();
        });
        let dist = &dist;
        groups
            .par_iter_mut()
            .zip(bufs.par_iter_mut())
            .for_each(|(g, (spec, work, acc))| {
                acc.iter_mut().for_each(|v| *v = zero);
                for lane in g.iter_mut() {
                    spec.iter_mut().for_each(|v| *v = zero);
                    lane.accumulate(d, zs, spec);
                    geo.inverse(spec, work);
                    let f = lane.f;
                    for (p, a) in acc.iter_mut().enumerate() {
                        // Illumination leg |v − l| as a phase (module docs).
                        let c = cis_turns(f * dist[p]);
                        let u = work[(p / nxo) * geo.npx + p % nxo];
                        *a += u * Complex32::new(c.re as f32, c.im as f32);
                    }
                }
            });
        let (first, rest) = bufs.split_at_mut(1);
        let acc0 = &mut first[0].2;
        for r in rest.iter() {
            for (v, w) in acc0.iter_mut().zip(&r.2) {
                *v += *w;
            }
        }
        volume.write_plane(d, acc0, nxo);
    }
    Ok(StageTimes {
        spectra_s,
        depths_s: t_depth.elapsed().as_secs_f64(),
    })
}

/// [`ReconMethod::ConfocalExact`]: per depth and frequency, the sampled round-trip kernel's spectrum
/// times the phasor field's, summed over the frequencies, and one inverse 2D FFT.
fn confocal_exact(
    plan: &ReconstructionPlan,
    geo: &Geometry,
    pf: &PhasorField,
    volume: &mut Volume<'_>,
) -> StageTimes {
    let t = Instant::now();
    let zero = Complex32::new(0.0, 0.0);
    let np = geo.np();
    let nf = plan.band.len();
    let spectra: Vec<Vec<Complex32>> = (0..nf)
        .into_par_iter()
        .map_init(
            || vec![zero; np],
            |work, q| {
                let mut out = vec![zero; np];
                geo.spectrum(pf, q, work, &mut out);
                out
            },
        )
        .collect();
    let spectra_s = t.elapsed().as_secs_f64();
    let t_depth = Instant::now();
    let freqs = &plan.band.freqs;
    let chunks: Vec<Vec<usize>> = {
        let g = rayon::current_num_threads().max(1).min(nf).max(1);
        (0..g).map(|k| (k..nf).step_by(g).collect()).collect()
    };
    let mut bufs: Vec<(Vec<Complex32>, Vec<Complex32>, Vec<Complex32>)> = chunks
        .iter()
        .map(|_| (vec![zero; np], vec![zero; np], vec![zero; np]))
        .collect();
    let mut work = vec![zero; geo.nyo * geo.npx];
    let offx = padded_offsets(geo.npx, geo.nx, geo.nxo, geo.dx, geo.shift.0);
    let offy = padded_offsets(geo.npy, geo.ny, geo.nyo, geo.dy, geo.shift.1);
    for (d, &z) in plan.depths.iter().enumerate() {
        chunks
            .par_iter()
            .zip(bufs.par_iter_mut())
            .for_each(|(qs, (kbuf, kspec, acc))| {
                acc.iter_mut().for_each(|v| *v = zero);
                for &q in qs {
                    round_trip_kernel(geo, &offy, &offx, freqs[q], z, kbuf);
                    geo.forward(geo.npy, kbuf, kspec);
                    for ((a, s), k) in acc.iter_mut().zip(&spectra[q]).zip(kspec.iter()) {
                        *a += *s * *k;
                    }
                }
            });
        let (first, rest) = bufs.split_at_mut(1);
        let acc0 = &mut first[0].2;
        for r in rest.iter() {
            for (v, w) in acc0.iter_mut().zip(&r.2) {
                *v += *w;
            }
        }
        geo.inverse(acc0, &mut work);
        volume.write_plane(d, &work, geo.npx);
    }
    StageTimes {
        spectra_s,
        depths_s: t_depth.elapsed().as_secs_f64(),
    }
}

/// Kernel offsets (m) per padded index `0..n` of an axis with `nin` wall and `nout` output
/// samples of spacing `d`, output start minus wall start `s` (`None`: never needed by the
/// output window).
fn padded_offsets(n: usize, nin: usize, nout: usize, d: f64, s: f64) -> Vec<Option<f64>> {
    (0..n)
        .map(|a| {
            if a < nout {
                Some(s + a as f64 * d)
            } else if a + nin > n {
                Some(s + (a as f64 - n as f64) * d)
            } else {
                None
            }
        })
        .collect()
}

/// Fills `kbuf` (`npy × npx`) with the round-trip kernel `e^{j2kr}/r²` (`k = 2πf`) at depth
/// `z`, times the cell area (discrete convolution sum), at the padded offsets `offy`, `offx`.
fn round_trip_kernel(
    geo: &Geometry,
    offy: &[Option<f64>],
    offx: &[Option<f64>],
    f: f64,
    z: f64,
    kbuf: &mut [Complex32],
) {
    let zero = Complex32::new(0.0, 0.0);
    let cell = geo.dx * geo.dy;
    for (a, oy) in offy.iter().enumerate() {
        let row = &mut kbuf[a * geo.npx..(a + 1) * geo.npx];
        for (b, ox) in offx.iter().enumerate() {
            row[b] = match (oy, ox) {
                (Some(y), Some(x)) => {
                    let r = (x * x + y * y + z * z).sqrt();
                    // Round-trip kernel e^{j2kr}/r², k = 2πf, times
                    // the cell area (discrete convolution sum).
                    let c = cis_turns(2.0 * f * r) * (cell / (r * r));
                    Complex32::new(c.re as f32, c.im as f32)
                }
                _ => zero,
            };
        }
    }
}
