//! The reconstruction plan: inputs checked, method chosen, padding sized, memory estimated,
//! before anything large is allocated.

use std::fmt;

use crate::error::{NlosError, Result};
use crate::propagation::fast_len;
use crate::propagation::grid::Grid2;
use crate::transient::capture::{Acquisition, CaptureShape, Transient};
use crate::transient::phasor::{
    DEFAULT_SPECTRUM_THRESHOLD, FrequencyBand, Pulse, phasor_field_bytes,
};
use crate::transient::reconstruct::{
    DEFAULT_MEMORY_LIMIT, MAX_DEPTH_M, MAX_DEPTHS, RESEED_INTERVAL,
};

/// Relative tolerance on the output grid spacing equalling the wall spacing.
pub(super) const SPACING_RTOL: f64 = 1e-9;

/// Bytes per kept spectral entry of a lane: q (f64), seed and step (c32), count (u32); its
/// spatial indices are stored as runs, a few per spectrum column.
pub(super) const LANE_ENTRY_BYTES: u64 = 8 + 2 * 8 + 4;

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
    /// Confocal, the fast path's kernel `e^{jKr}/r` (`K = 2k`) sampled, FFT convolution per
    /// (f, z).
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
#[non_exhaustive]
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

impl ReconOptions {
    /// Sets [`ReconOptions::method`].
    #[must_use]
    pub fn with_method(mut self, method: ReconMethod) -> Self {
        self.method = method;
        self
    }

    /// Sets [`ReconOptions::threshold`].
    #[must_use]
    pub fn with_threshold(mut self, threshold: f64) -> Self {
        self.threshold = threshold;
        self
    }

    /// Sets [`ReconOptions::output`].
    #[must_use]
    pub fn with_output(mut self, output: Option<Grid2>) -> Self {
        self.output = output;
        self
    }

    /// Sets [`ReconOptions::memory_limit_bytes`].
    #[must_use]
    pub fn with_memory_limit_bytes(mut self, memory_limit_bytes: u64) -> Self {
        self.memory_limit_bytes = memory_limit_bytes;
        self
    }

    /// Sets [`ReconOptions::keep_field`].
    #[must_use]
    pub fn with_keep_field(mut self, keep_field: bool) -> Self {
        self.keep_field = keep_field;
        self
    }
}

/// A checked reconstruction: what will be computed, how, and at what memory cost.
#[derive(Debug, Clone, PartialEq)]
pub struct ReconstructionPlan {
    pub(super) method: ReconMethod,
    pub(super) reason: &'static str,
    pub(super) acquisition: Acquisition,
    pub(super) depths: Vec<f64>,
    pub(super) band: FrequencyBand,
    pub(super) pulse: Pulse,
    pub(super) wall: Grid2,
    pub(super) output: Grid2,
    pub(super) nt: usize,
    /// Padded FFT shape (npy, npx).
    pub(super) padded: (usize, usize),
    pub(super) memory_bytes: u64,
    pub(super) keep_field: bool,
    pub(super) warnings: Vec<String>,
}

/// Wave number scale of the one-way kernel per temporal frequency: 2 for the confocal round
/// trip at half speed (K = 2k), 1 for the non-confocal sensor leg.
pub(super) fn lane_scale(method: ReconMethod) -> f64 {
    if method == ReconMethod::NonConfocal {
        1.0
    } else {
        2.0
    }
}

impl ReconstructionPlan {
    /// Plans the reconstruction of `transient` with virtual pulse `pulse` into `depths`
    /// ([`ReconstructionPlan::for_capture_shape`] of its [`Transient::shape`]).
    pub fn new(
        transient: &Transient,
        pulse: &Pulse,
        depths: Depths,
        options: &ReconOptions,
    ) -> Result<Self> {
        Self::for_capture_shape(&transient.shape(), pulse, depths, options)
    }

    /// Plans the reconstruction of a capture known only by its `shape` (wall grid, time axis,
    /// acquisition; e.g. from a file's metadata, before its counts are read).
    /// [`reconstruct`](super::reconstruct) later checks that the capture matches.
    pub fn for_capture_shape(
        shape: &CaptureShape,
        pulse: &Pulse,
        depths: Depths,
        options: &ReconOptions,
    ) -> Result<Self> {
        let CaptureShape {
            grid,
            nt,
            t0_m,
            bin_m,
            acquisition,
        } = *shape;
        let t0_m = crate::error::finite("time origin t0 (m of optical path)", t0_m)?;
        let zs = depths.values()?;
        let acq = acquisition;
        let (method, reason) = choose_method(options.method, acq)?;
        let band = FrequencyBand::new(pulse, nt, bin_m, options.threshold)?;
        let wall = grid;
        let output = options.output.unwrap_or(wall);
        check_output_spacing(&wall, &output)?;
        let (ny, nx) = wall.shape();
        let (nyo, nxo) = output.shape();
        let padded = (fast_len(ny + nyo - 1), fast_len(nx + nxo - 1));
        let nz = zs.len();
        let mem = memory_estimate(
            method,
            &band,
            &wall,
            &output,
            padded,
            nz,
            nt,
            options.keep_field,
        );
        if mem > options.memory_limit_bytes {
            return Err(NlosError::TooLarge {
                what: "phasor-field reconstruction (plan estimate)",
                needed_bytes: mem,
                limit_bytes: options.memory_limit_bytes,
            });
        }
        let mut warnings = sampling_warnings(pulse, &band, &wall);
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

    /// The wall grid of the capture it was made for (m).
    pub fn wall_grid(&self) -> &Grid2 {
        &self.wall
    }

    /// Time bins of the capture it was made for.
    pub fn time_bins(&self) -> usize {
        self.nt
    }

    /// Whether the complex field is kept besides the intensity.
    pub fn keeps_field(&self) -> bool {
        self.keep_field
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

    /// The predicted relative L2 error of the field `U` against the discrete phasor-field
    /// integral in f64, for a white phasor field ([`ReconPredictedError`](super::ReconPredictedError);
    /// how it is formed: [`super::error`]). Costs up to six 2D FFTs of the padded size in f64.
    pub fn predicted_error(&self) -> super::ReconPredictedError {
        super::error::predict(self, None).expect("no capture to check")
    }

    /// [`ReconstructionPlan::predicted_error`] with the discretisation part evaluated for
    /// `transient`'s own phasor field instead of a white input:
    /// [`ReconstructionPlan::capture_spectra`], then
    /// [`ReconstructionPlan::predicted_error_with`]. Errors if `transient` is not the capture
    /// the plan was made for.
    pub fn predicted_error_for(&self, transient: &Transient) -> Result<super::ReconPredictedError> {
        self.predicted_error_with(&self.capture_spectra(transient)?)
    }

    /// The phasor field of `transient` at the frequencies the prediction evaluates (three direct
    /// temporal sums over the wall, three padded 2D FFTs), for
    /// [`ReconstructionPlan::predicted_error_with`] of this plan or of another of the same
    /// capture with the same kept band and padding (its other methods).
    pub fn capture_spectra(&self, transient: &Transient) -> Result<super::error::CaptureSpectra> {
        super::error::capture_spectra(transient, self)
    }

    /// The capture-weighted prediction from `spectra` (per evaluated pair four 2D FFTs more);
    /// [`NlosError::InvalidParameter`] when they were made for another band or padding.
    pub fn predicted_error_with(
        &self,
        spectra: &super::error::CaptureSpectra,
    ) -> Result<super::ReconPredictedError> {
        super::error::predict(self, Some(spectra))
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

/// The method of a plan (`Auto` resolved by the acquisition) and why it was chosen.
fn choose_method(requested: ReconMethod, acq: Acquisition) -> Result<(ReconMethod, &'static str)> {
    Ok(match (requested, acq) {
        (ReconMethod::Auto, Acquisition::Confocal)
        | (ReconMethod::ConfocalFast, Acquisition::Confocal) => (
            ReconMethod::ConfocalFast,
            "confocal capture: analytic RSD transfer function at half speed (K = 2k), \
             frequencies summed in the spectral domain, one inverse FFT per depth",
        ),
        (ReconMethod::ConfocalExact, Acquisition::Confocal) => (
            ReconMethod::ConfocalExact,
            "requested: the kernel e^{jKr}/r (K = 2k) sampled, FFT convolution per frequency \
             and depth (reference)",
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
    })
}

/// The output window must share the wall's spacing (the paths convolve on one grid).
fn check_output_spacing(wall: &Grid2, output: &Grid2) -> Result<()> {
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
    Ok(())
}

/// The plan's memory estimate (bytes): phasor field, volume (and complex field), the parallel
/// forward transforms, and the method's lanes or kernel spectra.
#[allow(clippy::too_many_arguments)]
fn memory_estimate(
    method: ReconMethod,
    band: &FrequencyBand,
    wall: &Grid2,
    output: &Grid2,
    padded: (usize, usize),
    nz: usize,
    nt: usize,
    keep_field: bool,
) -> u64 {
    let (ny, nx) = wall.shape();
    let (nyo, nxo) = output.shape();
    let np = padded.0 * padded.1;
    let nf = band.len();
    let threads = rayon::current_num_threads().max(1) as u64;
    let c32 = 8u64;
    let mut mem = phasor_field_bytes(ny * nx, nt, nf);
    mem += (nz * nyo * nxo) as u64 * 4;
    if keep_field {
        mem += (nz * nyo * nxo) as u64 * c32;
    }
    // Forward transforms of P_f run in parallel, two padded buffers each.
    mem += threads * 2 * np as u64 * c32;
    let area = wall.x.extent() * wall.y.extent() / (ny * nx) as f64 * (padded.0 * padded.1) as f64;
    let entries = |f: f64| -> u64 {
        let kk = lane_scale(method) * f;
        let disk = std::f64::consts::PI * kk * kk * area + 4.0 * (padded.0 + padded.1) as f64;
        (disk.ceil() as u64).min(np as u64)
    };
    match method {
        ReconMethod::ConfocalFast => {
            mem += band.freqs.iter().map(|&f| entries(f)).sum::<u64>() * LANE_ENTRY_BYTES;
            // The block of depths' accumulators, a plane per thread and the block's inverse
            // FFT rows (its planes are transformed side by side).
            let r = RESEED_INTERVAL.min(nz) as u64;
            mem += (RESEED_INTERVAL as u64 + threads) * np as u64 * c32
                + r * (nyo * padded.1) as u64 * c32;
        }
        ReconMethod::NonConfocal => {
            mem += band.freqs.iter().map(|&f| entries(f)).sum::<u64>() * LANE_ENTRY_BYTES;
            // Per thread: a block of depths' spectra and summed planes, the FFT rows; the
            // block's voxel-to-laser distances (f64).
            let r = RESEED_INTERVAL as u64;
            mem +=
                threads * (r * np as u64 + (nyo * padded.1) as u64 + r * (nyo * nxo) as u64) * c32;
            mem += r * (nyo * nxo) as u64 * 8;
        }
        ReconMethod::ConfocalExact => {
            mem += nf as u64 * np as u64 * c32;
            mem += threads * 3 * np as u64 * c32 + (nyo * padded.1) as u64 * c32;
        }
        ReconMethod::Auto => {}
    }
    mem
}

/// Warnings of spatial aliasing on the wall: the central or the shortest kept wavelength below
/// twice the wall spacing.
fn sampling_warnings(pulse: &Pulse, band: &FrequencyBand, wall: &Grid2) -> Vec<String> {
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
    warnings
}
