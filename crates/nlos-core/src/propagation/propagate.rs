//! Propagation of a complex field between parallel planes (docs/equations.md §3).
//!
//! Plan, then execute: [`Plan::new_1d`] / [`Plan::new_2d`] resolve the method, kernel sampling,
//! padding and precision and compute the sampling diagnostics; the plan is a plain value that can
//! be printed and inspected. [`Propagator::new`] builds the kernel spectrum and FFT plans once;
//! [`Propagator::propagate_1d`] / [`Propagator::propagate_2d`] then run as often as needed.
//!
//! All methods compute `f_o(x_n) = Δ^d Σ_m f_i(x_m) h(x_n − x_m)` on an output window of the same
//! spacing as the input, at any offset and size:
//! - [`Method::Direct`]: the direct sum in f64 with compensated (Neumaier) accumulation — the
//!   reference, `O(N_out·N_in)`;
//! - [`Method::Fft`]: the same sum as a linear convolution by FFT (Shen & Wang 2006), padded to a
//!   fast length `≥ N_in + N_out − 1`: equal to the direct sum to round-off;
//! - [`Method::Asm`]: band-limited angular spectrum with the analytic transfer function
//!   (Matsushima & Shimobaba 2009), padded to twice the span of input and output windows;
//! - [`Method::FresnelTf`]: the Fresnel transfer function on the same padded grid.
//!
//! Kernel samples are point values, or, in the near field (`z < 3Δ`, [`Sampling::Auto`]) cell
//! integrals ([`Kernel::cell1`], [`Kernel::cell2`]), the exact weights for a field that is constant
//! over each sample cell.

use std::fmt;
use std::sync::{Arc, Mutex};

use ndarray::{Array1, Array2, ArrayView1, ArrayView2};
use num_complex::{Complex, Complex64};
use rayon::prelude::*;
use rustfft::{Fft, FftDirection};

use crate::error::{NlosError, Result};
use crate::math::finite::{check_finite1, check_finite2};
use crate::math::precision::{Precision, Real};
use crate::propagation::grid::{Grid1, Grid2};
use crate::propagation::kernel::{Kernel, KernelKind};

/// How a propagation is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Method {
    /// Direct summation in f64 with compensated accumulation (the reference).
    Direct,
    /// FFT linear convolution of the sampled kernel.
    Fft,
    /// Band-limited angular spectrum with the kernel's analytic transfer function.
    Asm,
    /// Fresnel transfer function (requires the Fresnel kernel).
    FresnelTf,
    /// Chosen by the planner: `fft`, or `asm` where the kernel samples alias.
    #[default]
    Auto,
}

impl Method {
    /// Name as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Direct => "direct",
            Self::Fft => "fft",
            Self::Asm => "asm",
            Self::FresnelTf => "fresnel-tf",
            Self::Auto => "auto",
        }
    }

    fn samples_kernel(self) -> bool {
        matches!(self, Self::Direct | Self::Fft)
    }
}

/// How the spatial kernel is sampled (direct and FFT methods).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Sampling {
    /// Point values `h(x_n − x_m)`.
    Point,
    /// Cell integrals of the kernel over each sample cell (near field).
    Cell,
    /// Cell integrals when `z < 3Δ` (largest spacing), point values otherwise.
    #[default]
    Auto,
}

impl Sampling {
    /// Name as used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Point => "point",
            Self::Cell => "cell",
            Self::Auto => "auto",
        }
    }
}

/// Below this many spacings, [`Sampling::Auto`] integrates the kernel over cells.
pub const NEAR_FIELD_SPACINGS: f64 = 3.0;

/// Options of a plan.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Options {
    /// The method (default [`Method::Auto`]).
    pub method: Method,
    /// Kernel sampling (default [`Sampling::Auto`]).
    pub sampling: Sampling,
    /// Working precision (default f64).
    pub precision: Precision,
    /// Turn under-sampling warnings into an error.
    pub strict: bool,
    /// Refuse plans whose [`Plan::memory_bytes`] estimate exceeds this many bytes (`None`: only
    /// the hard limit of [`MAX_PADDED_ELEMENTS`] applies).
    pub max_memory_bytes: Option<u64>,
}

/// Largest padded grid (elements) any plan may ask for: 2^34, i.e. 256 GiB in complex f64.
pub const MAX_PADDED_ELEMENTS: u64 = 1 << 34;

/// Lengths (m) must lie in this range so that their squares and fourth powers stay finite and
/// normal in f64.
pub const LENGTH_RANGE_M: (f64, f64) = (1e-60, 1e60);

fn check_length(name: &'static str, v: f64) -> Result<()> {
    if v.abs() <= LENGTH_RANGE_M.1 && (v == 0.0 || v.abs() >= LENGTH_RANGE_M.0) {
        Ok(())
    } else {
        Err(NlosError::InvalidParameter {
            name,
            value: format!("{v:e}"),
            range: "0 or 1e-60 to 1e60 in magnitude (so that powers stay finite in f64)",
        })
    }
}

/// Sampling diagnostics of one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisDiagnostics {
    /// `"x"` or `"y"`.
    pub axis: &'static str,
    /// Sample spacing Δ (m).
    pub spacing_m: f64,
    /// Sampling Nyquist frequency `1/(2Δ)` (cycles/m).
    pub nyquist_cycles_per_m: f64,
    /// Largest kernel offset along the axis `max |x_n − x_m|` (m).
    pub max_offset_m: f64,
    /// Largest local frequency of the kernel's phase along this axis over the offsets used
    /// (cycles/m).
    pub max_local_frequency_cycles_per_m: f64,
    /// Offset (m) beyond which point samples alias along this axis; `None`: never.
    pub alias_offset_m: Option<f64>,
    /// Padded FFT length along this axis (1 for the direct method).
    pub padded_len: usize,
    /// Band limit of the transfer function along this axis (cycles/m), spectral methods only.
    pub band_limit_cycles_per_m: Option<f64>,
}

impl AxisDiagnostics {
    /// Largest local kernel frequency over Nyquist; above 1 the point samples alias.
    pub fn local_frequency_ratio(&self) -> f64 {
        self.max_local_frequency_cycles_per_m / self.nyquist_cycles_per_m
    }
}

/// A sampling problem the plan found.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// Point samples of the kernel alias (local frequency above Nyquist).
    UnderSampled {
        /// Axis (`x` or `y`).
        axis: &'static str,
        /// Offset beyond which samples alias (m).
        alias_offset_m: f64,
        /// Largest offset used (m).
        max_offset_m: f64,
        /// Largest local frequency over Nyquist.
        ratio: f64,
        /// Fraction of all kernel samples that alias.
        aliased_fraction: f64,
    },
    /// The Fresnel kernel's phase differs from the RSD kernel's by more than 1 rad at the largest
    /// offset used.
    FresnelValidity {
        /// The bound `kρ⁴/(8z³)` (rad).
        phase_error_bound_rad: f64,
    },
    /// Point samples in the near field, where `1/r` is sharply peaked.
    NearFieldPointSamples {
        /// `z / Δ`.
        z_over_spacing: f64,
    },
    /// The angular spectrum's band limit assumes overlapping windows; the output window is offset.
    OffsetAsmWindow {
        /// Offset of the output window's centre from the input's (m), largest axis.
        offset_m: f64,
    },
}

impl Warning {
    /// True for the warnings that `strict` turns into errors.
    pub fn is_under_sampling(&self) -> bool {
        matches!(self, Self::UnderSampled { .. })
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnderSampled {
                axis,
                alias_offset_m,
                max_offset_m,
                ratio,
                aliased_fraction,
            } => write!(
                f,
                "kernel under-sampled along {axis}: local frequency up to {ratio:.3}x Nyquist; \
                 samples alias beyond |{axis}| = {alias_offset_m:.6e} m (offsets reach \
                 {max_offset_m:.6e} m; {:.2}% of kernel samples alias); reduce the spacing, \
                 or use --method asm",
                100.0 * aliased_fraction
            ),
            Self::FresnelValidity {
                phase_error_bound_rad,
            } => write!(
                f,
                "Fresnel approximation: phase error bound k rho^4/(8 z^3) = \
                 {phase_error_bound_rad:.3e} rad at the largest offset (> 1 rad)"
            ),
            Self::NearFieldPointSamples { z_over_spacing } => write!(
                f,
                "near field (z = {z_over_spacing:.3} spacings) with point kernel samples: \
                 expect large errors; use cell sampling"
            ),
            Self::OffsetAsmWindow { offset_m } => write!(
                f,
                "angular spectrum with an output window offset by {offset_m:.6e} m: its band \
                 limit assumes overlapping windows; prefer --method fft"
            ),
        }
    }
}

/// Everything the planner measured about the sampling.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// Per axis, in array order (`[x]` in 1D, `[y, x]` in 2D).
    pub axes: Vec<AxisDiagnostics>,
    /// Fraction of kernel samples whose local frequency exceeds Nyquist on some axis.
    pub aliased_fraction: f64,
    /// The Fresnel phase-error bound `kρ⁴_max/(8z³)` (rad) over the offsets used.
    pub fresnel_phase_error_bound_rad: f64,
    /// `z / Δ` (largest spacing).
    pub z_over_spacing: f64,
    /// Fraction of the padded frequency grid inside the band limit (spectral methods).
    pub band_kept_fraction: Option<f64>,
    /// Problems found.
    pub warnings: Vec<Warning>,
}

/// One axis of a plan.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    input: Grid1,
    output: Grid1,
    padded: usize,
}

impl Axis {
    /// Offset of the first output sample from the first input sample (m).
    fn first_offset(&self) -> f64 {
        self.output.start() - self.input.start()
    }

    /// Kernel offsets `x_out[n] − x_in[m]` for `t = n − m + N_in − 1`, `t ∈ [0, N_in + N_out − 1)`.
    fn kernel_offsets(&self) -> Vec<f64> {
        let (ni, no, d) = (self.input.len(), self.output.len(), self.input.spacing());
        let d0 = self.first_offset();
        (0..ni + no - 1)
            .map(|t| d0 + (t as f64 - (ni as f64 - 1.0)) * d)
            .collect()
    }

    fn max_offset(&self) -> f64 {
        let (ni, no, d) = (self.input.len(), self.output.len(), self.input.spacing());
        let d0 = self.first_offset();
        let lo = d0 - (ni as f64 - 1.0) * d;
        let hi = d0 + (no as f64 - 1.0) * d;
        lo.abs().max(hi.abs())
    }

    /// For the spectral methods: the integer and fractional output shift in samples.
    fn sample_shift(&self) -> (i64, f64) {
        let s = self.first_offset() / self.input.spacing();
        let r = s.round();
        if (s - r).abs() < 1e-9 {
            (r as i64, 0.0)
        } else {
            let f = s.floor();
            (f as i64, s - f)
        }
    }

    /// Span in samples covering input and output windows (spectral methods).
    fn span(&self) -> usize {
        let (si, frac) = self.sample_shift();
        let (ni, no) = (self.input.len() as i64, self.output.len() as i64);
        let lo = si.min(0);
        // A sub-sample shift reaches one sample further.
        let hi = ni.max(si + no + i64::from(frac != 0.0));
        (hi - lo) as usize
    }
}

/// A resolved propagation plan: a plain value, printable, reusable.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    kernel: Kernel,
    method: Method,
    method_reason: &'static str,
    sampling: Sampling,
    precision: Precision,
    /// Array order: `[x]` or `[y, x]`.
    axes: Vec<Axis>,
    diagnostics: Diagnostics,
}

/// Smallest `n >= len` whose prime factors are 2, 3 and 5 (fast FFT lengths).
pub fn fast_len(len: usize) -> usize {
    let mut n = len.max(1);
    loop {
        let mut m = n;
        for p in [2, 3, 5] {
            while m.is_multiple_of(p) {
                m /= p;
            }
        }
        if m == 1 {
            return n;
        }
        n += 1;
    }
}

fn check_spacings(input: &Grid1, output: &Grid1, axis: &'static str) -> Result<()> {
    let (a, b) = (input.spacing(), output.spacing());
    if ((a - b) / a).abs() > 1e-12 {
        return Err(NlosError::InvalidParameter {
            name: if axis == "x" {
                "output spacing along x (m)"
            } else {
                "output spacing along y (m)"
            },
            value: format!("{b}"),
            range: "equal to the input spacing (relative difference <= 1e-12)",
        });
    }
    Ok(())
}

impl Plan {
    /// Plans a 1D propagation from `input` to the `output` window (same spacing).
    pub fn new_1d(input: Grid1, output: Grid1, kernel: Kernel, options: Options) -> Result<Self> {
        check_spacings(&input, &output, "x")?;
        Self::build(
            kernel,
            options,
            vec![Axis {
                input,
                output,
                padded: 1,
            }],
        )
    }

    /// Plans a 2D propagation from `input` to the `output` window (same spacings).
    pub fn new_2d(input: Grid2, output: Grid2, kernel: Kernel, options: Options) -> Result<Self> {
        check_spacings(&input.x, &output.x, "x")?;
        check_spacings(&input.y, &output.y, "y")?;
        Self::build(
            kernel,
            options,
            vec![
                Axis {
                    input: input.y,
                    output: output.y,
                    padded: 1,
                },
                Axis {
                    input: input.x,
                    output: output.x,
                    padded: 1,
                },
            ],
        )
    }

    fn build(kernel: Kernel, options: Options, mut axes: Vec<Axis>) -> Result<Self> {
        let names: &[&'static str] = if axes.len() == 1 { &["x"] } else { &["y", "x"] };
        check_length("wavelength (m)", kernel.wavelength())?;
        check_length("z (m)", kernel.z())?;
        for a in &axes {
            check_length("spacing (m)", a.input.spacing())?;
            check_length(
                "output window offset (m)",
                a.output.center() - a.input.center(),
            )?;
            check_length("largest kernel offset (m)", a.max_offset())?;
        }
        let max_spacing = axes
            .iter()
            .map(|a| a.input.spacing())
            .fold(0.0_f64, f64::max);
        let z_over_spacing = kernel.z() / max_spacing;

        // Aliasing of point samples, per axis and as a fraction of all kernel samples.
        let axis_aliases = axis_aliases(&kernel, &axes);
        let aliased_fraction = aliased_fraction(&kernel, &axes);

        let mut offset_m = 0.0_f64;
        for a in &axes {
            offset_m = offset_m.max((a.output.center() - a.input.center()).abs());
        }
        let windows_overlap = axes.iter().all(|a| {
            let half = 0.5 * (a.input.extent() + a.output.extent());
            (a.output.center() - a.input.center()).abs() < half
        });

        let (method, method_reason) = match options.method {
            Method::FresnelTf if kernel.kind() != KernelKind::Fresnel => {
                return Err(NlosError::Unsupported(format!(
                    "method fresnel-tf needs the Fresnel kernel, not {}",
                    kernel.kind().name()
                )));
            }
            Method::Auto if aliased_fraction > 0.0 && windows_overlap => (
                if kernel.kind() == KernelKind::Fresnel {
                    Method::FresnelTf
                } else {
                    Method::Asm
                },
                "auto: kernel samples alias and the windows overlap, so the band-limited transfer function",
            ),
            Method::Auto => (Method::Fft, "auto: FFT convolution of the sampled kernel"),
            m => (m, "requested"),
        };
        let sampling = if method.samples_kernel() {
            match options.sampling {
                Sampling::Auto if z_over_spacing < NEAR_FIELD_SPACINGS => Sampling::Cell,
                Sampling::Auto => Sampling::Point,
                s => s,
            }
        } else {
            Sampling::Point
        };

        // Padding. The spectral methods pad over the span of both windows: refuse absurd offsets
        // before any arithmetic on them.
        if !method.samples_kernel() {
            for a in &axes {
                let s = a.first_offset() / a.input.spacing();
                if s.abs() > MAX_PADDED_ELEMENTS as f64 {
                    return Err(NlosError::InvalidParameter {
                        name: "output window offset (samples)",
                        value: format!("{s:e}"),
                        range: "at most 2^34 samples for asm / fresnel-tf (use --method fft)",
                    });
                }
            }
        }
        for a in axes.iter_mut() {
            a.padded = match method {
                Method::Direct => 1,
                Method::Fft => fast_len(a.input.len() + a.output.len() - 1),
                _ => fast_len(2 * a.span()),
            };
        }

        let mut warnings = Vec::new();
        let mut diag_axes = Vec::new();
        let mut rho2 = 0.0;
        for (i, a) in axes.iter().enumerate() {
            let d = a.input.spacing();
            let max_off = a.max_offset();
            rho2 += max_off * max_off;
            // Largest along-axis local frequency: at this axis' largest offset, others at their
            // smallest.
            let min_other: f64 = axes
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, b)| {
                    let o = b.kernel_offsets();
                    o.iter().fold(f64::INFINITY, |m, v| m.min(v.abs()))
                })
                .sum();
            let rho = (max_off * max_off + min_other * min_other).sqrt();
            let band_limit = (!method.samples_kernel()).then(|| band_limit(&kernel, a));
            let ad = AxisDiagnostics {
                axis: names[i],
                spacing_m: d,
                nyquist_cycles_per_m: 0.5 / d,
                max_offset_m: max_off,
                max_local_frequency_cycles_per_m: kernel.local_frequency(max_off, rho),
                alias_offset_m: kernel.alias_offset(d),
                padded_len: a.padded,
                band_limit_cycles_per_m: band_limit,
            };
            if method.samples_kernel() && ad.local_frequency_ratio() > 1.0 && axis_aliases[i] {
                warnings.push(Warning::UnderSampled {
                    axis: names[i],
                    alias_offset_m: ad.alias_offset_m.unwrap_or(f64::INFINITY),
                    max_offset_m: max_off,
                    ratio: ad.local_frequency_ratio(),
                    aliased_fraction,
                });
            }
            diag_axes.push(ad);
        }
        let fresnel_bound = kernel.fresnel_phase_error_bound(rho2.sqrt());
        if kernel.kind() == KernelKind::Fresnel && fresnel_bound > 1.0 {
            warnings.push(Warning::FresnelValidity {
                phase_error_bound_rad: fresnel_bound,
            });
        }
        if method.samples_kernel()
            && sampling == Sampling::Point
            && z_over_spacing < NEAR_FIELD_SPACINGS
        {
            warnings.push(Warning::NearFieldPointSamples { z_over_spacing });
        }
        if !method.samples_kernel() && !windows_overlap {
            warnings.push(Warning::OffsetAsmWindow { offset_m });
        }
        let band_kept_fraction =
            (!method.samples_kernel()).then(|| band_kept_fraction(&kernel, &axes));

        let padded: u64 = axes
            .iter()
            .map(|a| a.padded as u64)
            .fold(1u64, u64::saturating_mul);
        if padded > MAX_PADDED_ELEMENTS {
            return Err(NlosError::TooLarge {
                what: "the padded FFT grid",
                needed_bytes: padded.saturating_mul(16),
                limit_bytes: MAX_PADDED_ELEMENTS * 16,
            });
        }

        if options.strict {
            let msgs: Vec<String> = warnings
                .iter()
                .filter(|w| w.is_under_sampling())
                .map(ToString::to_string)
                .collect();
            if !msgs.is_empty() {
                return Err(NlosError::UnderSampled(msgs.join("; ")));
            }
        }

        let plan = Self {
            kernel,
            method,
            method_reason,
            sampling,
            precision: options.precision,
            axes,
            diagnostics: Diagnostics {
                axes: diag_axes,
                aliased_fraction: if method.samples_kernel() {
                    aliased_fraction
                } else {
                    0.0
                },
                fresnel_phase_error_bound_rad: fresnel_bound,
                z_over_spacing,
                band_kept_fraction,
                warnings,
            },
        };
        if let Some(limit) = options.max_memory_bytes {
            let needed = plan.memory_bytes();
            if needed > limit {
                return Err(NlosError::TooLarge {
                    what: "this propagation",
                    needed_bytes: needed,
                    limit_bytes: limit,
                });
            }
        }
        Ok(plan)
    }

    /// The kernel.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// The resolved method (never [`Method::Auto`]).
    pub fn method(&self) -> Method {
        self.method
    }

    /// Why this method.
    pub fn method_reason(&self) -> &'static str {
        self.method_reason
    }

    /// The resolved kernel sampling (never [`Sampling::Auto`]).
    pub fn sampling(&self) -> Sampling {
        self.sampling
    }

    /// The working precision.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// 1 or 2.
    pub fn dims(&self) -> usize {
        self.axes.len()
    }

    /// Padded lengths in array order (`[px]` or `[py, px]`); 1 for the direct method.
    pub fn padding(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.padded).collect()
    }

    /// Input shape in array order.
    pub fn input_shape(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.input.len()).collect()
    }

    /// Output shape in array order.
    pub fn output_shape(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.output.len()).collect()
    }

    /// The output grid of a 1D plan.
    pub fn output_grid_1d(&self) -> Option<Grid1> {
        (self.axes.len() == 1).then(|| self.axes[0].output)
    }

    /// The output grid of a 2D plan.
    pub fn output_grid_2d(&self) -> Option<Grid2> {
        (self.axes.len() == 2).then(|| Grid2::new(self.axes[1].output, self.axes[0].output))
    }

    /// Sampling diagnostics and warnings.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diagnostics
    }

    /// Bytes a [`Propagator`] of this plan holds and uses per call (estimate).
    pub fn memory_bytes(&self) -> u64 {
        let elem: u64 = match self.precision {
            Precision::F64 => 16,
            Precision::F32 => 8,
        };
        let padded: u64 = self.axes.iter().map(|a| a.padded as u64).product();
        let table: u64 = self
            .axes
            .iter()
            .map(|a| (a.input.len() + a.output.len() - 1) as u64)
            .product();
        match self.method {
            Method::Direct => 16 * table,
            _ => elem * 3 * padded + 16 * padded,
        }
    }
}

impl fmt::Display for Plan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let k = &self.kernel;
        writeln!(
            f,
            "propagation plan: {}D, kernel {} ({}), lambda = {:e} m, z = {:e} m",
            self.dims(),
            k.kind().name(),
            k.direction().name(),
            k.wavelength(),
            k.z()
        )?;
        writeln!(
            f,
            "  method {} ({}), kernel sampling {}, precision {}, padding {:?}",
            self.method.name(),
            self.method_reason,
            self.sampling.name(),
            self.precision.name(),
            self.padding()
        )?;
        let d = &self.diagnostics;
        for a in &d.axes {
            writeln!(
                f,
                "  axis {}: spacing {:e} m, max offset {:e} m, local frequency {:.4}x Nyquist, alias offset {}{}",
                a.axis,
                a.spacing_m,
                a.max_offset_m,
                a.local_frequency_ratio(),
                a.alias_offset_m
                    .map_or("none".to_string(), |v| format!("{v:e} m")),
                a.band_limit_cycles_per_m
                    .map_or(String::new(), |v| format!(", band limit {v:e} cycles/m")),
            )?;
        }
        writeln!(
            f,
            "  aliased kernel samples {:.3}%, Fresnel phase-error bound {:.3e} rad, z/spacing {:.3}",
            100.0 * d.aliased_fraction,
            d.fresnel_phase_error_bound_rad,
            d.z_over_spacing
        )?;
        for w in &d.warnings {
            writeln!(f, "  warning: {w}")?;
        }
        Ok(())
    }
}

/// `|u|` beyond which point samples alias along an axis of spacing `d`, when the offset along the
/// other axis is `v` (local frequency `|u|/(λ√(u²+v²+z²))` for RSD/RS-I, `|u|/(λz)` for Fresnel,
/// against `1/(2d)`); `None`: never.
fn alias_threshold(kernel: &Kernel, d: f64, v: f64) -> Option<f64> {
    let s = kernel.wavelength() / (2.0 * d);
    let z = kernel.z();
    match kernel.kind() {
        KernelKind::Fresnel => Some(s * z),
        KernelKind::Rsd | KernelKind::Rs1 => {
            (s < 1.0).then(|| s * (v * v + z * z).sqrt() / (1.0 - s * s).sqrt())
        }
    }
}

/// Per axis, whether any kernel offset aliases along it (at the other offsets' smallest).
fn axis_aliases(kernel: &Kernel, axes: &[Axis]) -> Vec<bool> {
    axes.iter()
        .map(|a| match alias_threshold(kernel, a.input.spacing(), 0.0) {
            Some(t) => a.max_offset() > t * (1.0 + 1e-12),
            None => false,
        })
        .collect()
}

/// Exact fraction of kernel samples whose local frequency exceeds Nyquist along at least one
/// axis, counted per row with sorted offsets (`O(L log L)`).
fn aliased_fraction(kernel: &Kernel, axes: &[Axis]) -> f64 {
    let sorted_abs = |a: &Axis| {
        let mut v: Vec<f64> = a.kernel_offsets().iter().map(|o| o.abs()).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    // Number of entries of the sorted |offsets| strictly above / below a threshold.
    let above = |v: &[f64], t: f64| v.len() - v.partition_point(|&x| x <= t * (1.0 + 1e-12));
    let below = |v: &[f64], t: f64| v.partition_point(|&x| x < t);
    if axes.len() == 1 {
        let a = &axes[0];
        let au = sorted_abs(a);
        return alias_threshold(kernel, a.input.spacing(), 0.0)
            .map_or(0.0, |t| above(&au, t) as f64 / au.len() as f64);
    }
    let (ay, ax) = (&axes[0], &axes[1]);
    let au = sorted_abs(ax);
    let (dx, dy) = (ax.input.spacing(), ay.input.spacing());
    let z = kernel.z();
    let sy = kernel.wavelength() / (2.0 * dy);
    let mut count = 0usize;
    for v in ay.kernel_offsets() {
        // Along x: |u| > T_x(v).
        let tx = alias_threshold(kernel, dx, v);
        let n_x = tx.map_or(0, |t| above(&au, t));
        // Along y at this v, as a condition on u: |v| > T_y(u).
        let n_y_all = match kernel.kind() {
            KernelKind::Fresnel if v.abs() > sy * z * (1.0 + 1e-12) => au.len(),
            KernelKind::Fresnel => 0,
            // |v| > s√(u²+z²)/√(1−s²)  ⇔  u² < v²(1−s²)/s² − z²
            KernelKind::Rsd | KernelKind::Rs1 if sy < 1.0 => {
                let w = v * v * (1.0 - sy * sy) / (sy * sy) - z * z;
                if w > 0.0 { below(&au, w.sqrt()) } else { 0 }
            }
            _ => 0,
        };
        let both = match (kernel.kind(), tx) {
            (KernelKind::Fresnel, Some(_)) if n_y_all == au.len() => n_x,
            (KernelKind::Fresnel, _) => 0,
            // Entries with T_x < |u| < √w: the y set is the n_y_all smallest |u|.
            (_, Some(t)) => n_y_all.saturating_sub(au.partition_point(|&x| x <= t * (1.0 + 1e-12))),
            _ => 0,
        };
        count += n_x + n_y_all - both;
    }
    count as f64 / (au.len() * ay.kernel_offsets().len()) as f64
}

/// Band limit (cycles/m) of the transfer function along one axis on its padded grid.
fn band_limit(kernel: &Kernel, a: &Axis) -> f64 {
    let d = a.input.spacing();
    let width = a.padded as f64 * d;
    let lam = kernel.wavelength();
    match kernel.kind() {
        // Sampling of the transfer-function chirp: |λ z ν| ≤ P Δ / 2.
        KernelKind::Fresnel => width / (2.0 * lam * kernel.z()),
        // Matsushima & Shimobaba 2009: 1 / (λ √((2 Δν z)² + 1)), Δν = 1/(PΔ).
        KernelKind::Rsd | KernelKind::Rs1 => {
            let dnu = 1.0 / width;
            1.0 / (lam * ((2.0 * dnu * kernel.z()).powi(2) + 1.0).sqrt())
        }
    }
}

/// Frequency of bin `p` of a length-`n` DFT with spacing `d` (cycles/m), as numpy's fftfreq.
fn fftfreq(p: usize, n: usize, d: f64) -> f64 {
    let p = p as f64;
    let nf = n as f64;
    if p < (nf / 2.0).ceil() {
        p / (nf * d)
    } else {
        (p - nf) / (nf * d)
    }
}

/// Whether a frequency is inside the band limits.
fn in_band(kind: KernelKind, nus: &[f64], limits: &[f64]) -> bool {
    match kind {
        // Elliptic for RSD keeps clear of the 1/q singularity at the evanescent cutoff.
        KernelKind::Rsd => {
            nus.iter()
                .zip(limits)
                .map(|(n, l)| (n / l) * (n / l))
                .sum::<f64>()
                < 1.0
        }
        _ => nus.iter().zip(limits).all(|(n, l)| n.abs() < *l),
    }
}

/// Fraction of the padded frequency grid inside the band limit, counted per row with sorted
/// frequencies (`O(P log P)`); agrees with [`in_band`] bin by bin.
fn band_kept_fraction(kernel: &Kernel, axes: &[Axis]) -> f64 {
    let limits: Vec<f64> = axes.iter().map(|a| band_limit(kernel, a)).collect();
    let sorted_ratios = |a: &Axis, l: f64| {
        let mut v: Vec<f64> = (0..a.padded)
            .map(|p| (fftfreq(p, a.padded, a.input.spacing()) / l).abs())
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let below = |v: &[f64], t: f64| v.partition_point(|&x| x < t);
    if axes.len() == 1 {
        let r = sorted_ratios(&axes[0], limits[0]);
        let kept = match kernel.kind() {
            KernelKind::Rsd => r.partition_point(|&x| x * x < 1.0),
            _ => below(&r, 1.0),
        };
        return kept as f64 / r.len() as f64;
    }
    let (ry, rx) = (
        sorted_ratios(&axes[0], limits[0]),
        sorted_ratios(&axes[1], limits[1]),
    );
    let kept: usize = match kernel.kind() {
        KernelKind::Rsd => ry
            .iter()
            .map(|&y| {
                let rest = 1.0 - y * y;
                if rest > 0.0 {
                    rx.partition_point(|&x| x * x < rest)
                } else {
                    0
                }
            })
            .sum(),
        _ => below(&ry, 1.0) * below(&rx, 1.0),
    };
    kept as f64 / (rx.len() * ry.len()) as f64
}

/// Neumaier-compensated complex accumulator.
#[derive(Clone, Copy, Default)]
struct Compensated {
    sum: Complex64,
    comp: Complex64,
}

impl Compensated {
    #[inline]
    fn add(&mut self, v: Complex64) {
        self.sum.re = neumaier(self.sum.re, v.re, &mut self.comp.re);
        self.sum.im = neumaier(self.sum.im, v.im, &mut self.comp.im);
    }

    #[inline]
    fn value(&self) -> Complex64 {
        self.sum + self.comp
    }
}

#[inline]
fn neumaier(sum: f64, v: f64, comp: &mut f64) -> f64 {
    let t = sum + v;
    if sum.abs() >= v.abs() {
        *comp += (sum - t) + v;
    } else {
        *comp += (v - t) + sum;
    }
    t
}

/// For offsets symmetric about zero (`o[t] = −o[L−1−t]`, e.g. centred windows), the number of
/// leading entries that determine the rest by mirroring; `L` otherwise.
fn mirror_len(offsets: &[f64], spacing: f64) -> usize {
    let l = offsets.len();
    let symmetric = (0..l / 2).all(|t| (offsets[t] + offsets[l - 1 - t]).abs() <= 1e-9 * spacing);
    if symmetric { l.div_ceil(2) } else { l }
}

/// Fills `buf` (row stride `stride`) with the weighted kernel table `Δ^d · h(offset)` (or cell
/// integrals), times `scale`, shape `(Ly, Lx)` (`Ly = 1` in 1D), in f64. The kernel is even in each offset, so
/// for symmetric offsets only a quarter is evaluated and the rest mirrored.
fn fill_kernel_table(plan: &Plan, buf: &mut [Complex64], stride: usize, scale: f64) {
    let k = plan.kernel;
    let cell = plan.sampling == Sampling::Cell;
    let one_d = plan.axes.len() == 1;
    let ax = plan.axes[plan.axes.len() - 1];
    let dx = ax.input.spacing();
    let ox = ax.kernel_offsets();
    let (oy, dy) = if one_d {
        (vec![0.0], 1.0)
    } else {
        (plan.axes[0].kernel_offsets(), plan.axes[0].input.spacing())
    };
    let (lx, ly) = (ox.len(), oy.len());
    let (hx, hy) = (mirror_len(&ox, dx), mirror_len(&oy, dy));
    let weight = scale * if one_d { dx } else { dx * dy };
    buf[..hy * stride]
        .par_chunks_mut(stride)
        .zip(oy[..hy].par_iter())
        .for_each(|(row, &y)| {
            for (v, &x) in row[..hx].iter_mut().zip(&ox[..hx]) {
                let h = match (one_d, cell) {
                    (true, false) => k.eval1(x),
                    (true, true) => k.cell1(x, dx),
                    (false, false) => k.eval2(x, y),
                    (false, true) => k.cell2(x, y, dx, dy),
                };
                *v = h * weight;
            }
            for t in hx..lx {
                row[t] = row[lx - 1 - t];
            }
            row[lx..].fill(Complex64::new(0.0, 0.0));
        });
    let (top, bottom) = buf.split_at_mut(hy * stride);
    bottom
        .par_chunks_mut(stride)
        .take(ly - hy)
        .enumerate()
        .for_each(|(i, row)| {
            let src = ly - 1 - (hy + i);
            row[..lx].copy_from_slice(&top[src * stride..src * stride + lx]);
            row[lx..].fill(Complex64::new(0.0, 0.0));
        });
}

/// The weighted kernel table as an array of shape `(Ly, Lx)`.
fn kernel_table(plan: &Plan) -> Array2<Complex64> {
    let lens: Vec<usize> = plan
        .axes
        .iter()
        .map(|a| a.input.len() + a.output.len() - 1)
        .collect();
    let (ly, lx) = if lens.len() == 1 {
        (1, lens[0])
    } else {
        (lens[0], lens[1])
    };
    let mut buf = vec![Complex64::new(0.0, 0.0); ly * lx];
    fill_kernel_table(plan, &mut buf, lx, 1.0);
    Array2::from_shape_vec((ly, lx), buf).unwrap_or_else(|_| unreachable!())
}

/// Work buffers of one spectral run: input (then output) rows, transposed columns.
type Work<T> = (Vec<Complex<T>>, Vec<Complex<T>>);

/// Precomputed state of a spectral (FFT-based) propagation.
struct Spectral<T: Real> {
    py: usize,
    px: usize,
    /// Kernel spectrum, transposed layout `[jx * py + iy]`, scaled by `1/(px·py)`.
    spectrum: Vec<Complex<T>>,
    start_y: usize,
    start_x: usize,
    fwd_x: Arc<dyn Fft<T>>,
    inv_x: Arc<dyn Fft<T>>,
    fwd_y: Arc<dyn Fft<T>>,
    inv_y: Arc<dyn Fft<T>>,
    /// Reused work buffers (taken while in use; a concurrent call allocates its own).
    work: Mutex<Option<Work<T>>>,
}

impl<T: Real> Drop for Spectral<T> {
    fn drop(&mut self) {
        let c = T::caches();
        c.give(std::mem::take(&mut self.spectrum));
        if let Some((a, b)) = self.work.get_mut().ok().and_then(Option::take) {
            c.give(a);
            c.give(b);
        }
    }
}

enum Engine<T: Real> {
    Direct(Array2<Complex64>),
    Spectral(Box<Spectral<T>>),
}

/// A propagator built from a [`Plan`]: kernel spectrum and FFT plans computed once, then applied to
/// any number of fields. `T` is the working precision (`f64` or `f32`); it must match the plan's.
pub struct Propagator<T: Real> {
    plan: Plan,
    engine: Engine<T>,
}

impl<T: Real> fmt::Debug for Propagator<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Propagator")
            .field("plan", &self.plan)
            .finish_non_exhaustive()
    }
}

/// FFTs of every `len`-long chunk of `buf`, in parallel.
fn fft_rows<T: Real>(fft: &Arc<dyn Fft<T>>, buf: &mut [Complex<T>]) {
    let len = fft.len();
    if len <= 1 || buf.is_empty() {
        return;
    }
    let scratch_len = fft.get_inplace_scratch_len();
    let rows = buf.len() / len;
    // A few rows per task amortise the scratch allocation.
    let per_task = rows_per_task(rows);
    buf.par_chunks_mut(len * per_task).for_each_init(
        || vec![Complex::new(T::zero(), T::zero()); scratch_len],
        |scratch, chunk| fft.process_with_scratch(chunk, scratch),
    );
}

/// Rows per parallel task: enough to amortise the task, few enough to balance two or more threads.
fn rows_per_task(rows: usize) -> usize {
    (rows / (4 * rayon::current_num_threads()).max(1)).clamp(1, 16)
}

/// For each `len`-long chunk of `buf`: forward FFT, multiply by the matching chunk of
/// `spectrum`, inverse FFT — in parallel, each chunk while it is in cache.
fn convolve_columns<T: Real>(
    fwd: &Arc<dyn Fft<T>>,
    inv: &Arc<dyn Fft<T>>,
    buf: &mut [Complex<T>],
    spectrum: &[Complex<T>],
) {
    let len = fwd.len();
    let scratch_len = fwd
        .get_inplace_scratch_len()
        .max(inv.get_inplace_scratch_len());
    let rows = buf.len() / len;
    let per_task = rows_per_task(rows);
    buf.par_chunks_mut(len * per_task)
        .zip(spectrum.par_chunks(len * per_task))
        .for_each_init(
            || vec![Complex::new(T::zero(), T::zero()); scratch_len],
            |scratch, (chunk, spec)| {
                if len > 1 {
                    fwd.process_with_scratch(chunk, scratch);
                }
                for (c, s) in chunk.iter_mut().zip(spec) {
                    *c = *c * *s;
                }
                if len > 1 {
                    inv.process_with_scratch(chunk, scratch);
                }
            },
        );
}

/// `dst[c * rows + r] = src[r * cols + c]` for `r < src_rows`, zero for `src_rows <= r < rows`.
fn transpose_pad<T: Real>(
    src: &[Complex<T>],
    src_rows: usize,
    cols: usize,
    dst: &mut [Complex<T>],
    rows: usize,
) {
    const B: usize = 32;
    let zero = Complex::new(T::zero(), T::zero());
    dst.par_chunks_mut(rows * B)
        .enumerate()
        .for_each(|(cb, block)| {
            let c0 = cb * B;
            let nc = block.len() / rows;
            for r0 in (0..rows).step_by(B) {
                let r1 = (r0 + B).min(rows);
                for dc in 0..nc {
                    let c = c0 + dc;
                    let out = &mut block[dc * rows..(dc + 1) * rows];
                    for r in r0..r1 {
                        out[r] = if r < src_rows {
                            src[r * cols + c]
                        } else {
                            zero
                        };
                    }
                }
            }
        });
}

impl<T: Real> Propagator<T> {
    /// Builds the propagator. Fails if `T` differs from the plan's precision.
    pub fn new(plan: &Plan) -> Result<Self> {
        if T::PRECISION != plan.precision {
            return Err(NlosError::Unsupported(format!(
                "a Propagator<{}> cannot run a plan of precision {}",
                T::PRECISION.name(),
                plan.precision.name()
            )));
        }
        let engine = match plan.method {
            Method::Direct => Engine::Direct(kernel_table(plan)),
            Method::Fft | Method::Asm | Method::FresnelTf => {
                Engine::Spectral(Box::new(Self::spectral(plan)))
            }
            Method::Auto => unreachable!("plans resolve auto"),
        };
        Ok(Self {
            plan: plan.clone(),
            engine,
        })
    }

    fn spectral(plan: &Plan) -> Spectral<T> {
        // Array order [y, x]; a 1D plan is a 2D one with a single row.
        let (ay, ax) = if plan.axes.len() == 1 {
            let one =
                Grid1::centered(1, plan.axes[0].input.spacing()).unwrap_or_else(|_| unreachable!());
            (
                Axis {
                    input: one,
                    output: one,
                    padded: 1,
                },
                plan.axes[0],
            )
        } else {
            (plan.axes[0], plan.axes[1])
        };
        let (py, px) = (ay.padded, ax.padded);
        let c64 = crate::math::buffers::caches_f64();
        let caches = T::caches();
        let norm = 1.0 / (px as f64 * py as f64);

        // Kernel spectrum, transposed layout [jx * py + iy]. Kernel samples and transfer
        // functions are evaluated in f64 (distances, reduced phases); the FFT of the sampled
        // kernel runs in the working precision.
        let spectrum: Vec<Complex<T>>;
        let (start_y, start_x);
        if plan.method == Method::Fft {
            let ly = ay.input.len() + ay.output.len() - 1;
            let mut table = c64.take(ly * px);
            // The inverse-FFT normalisation rides on the table weights.
            fill_kernel_table(plan, &mut table, px, norm);
            let mut rows = T::vec_from_c64(table);
            fft_rows(&caches.fft(px, FftDirection::Forward), &mut rows);
            let mut spec = caches.take(px * py); // fully overwritten by the transpose
            transpose_pad(&rows, ly, px, &mut spec, py);
            caches.give(rows);
            fft_rows(&caches.fft(py, FftDirection::Forward), &mut spec);
            spectrum = spec;
            start_y = ay.input.len() - 1;
            start_x = ax.input.len() - 1;
        } else {
            let mut spec64 = c64.take(px * py); // fully overwritten below
            let k = plan.kernel;
            let limits: Vec<f64> = if plan.axes.len() == 1 {
                vec![band_limit(&k, &ax)]
            } else {
                vec![band_limit(&k, &ay), band_limit(&k, &ax)]
            };
            let (siy, fy) = ay.sample_shift();
            let (six, fxs) = ax.sample_shift();
            let (dy, dx) = (ay.input.spacing(), ax.input.spacing());
            let two_d = plan.axes.len() == 2;
            // H depends on |νx|, |νy| only: evaluate bins 0..=P/2 and mirror p ↦ P − p.
            let (hx, hy) = (px / 2 + 1, py / 2 + 1);
            spec64
                .par_chunks_mut(py)
                .take(hx)
                .enumerate()
                .for_each(|(jx, col)| {
                    let nux = fftfreq(jx, px, dx);
                    for (iy, v) in col[..hy.min(py)].iter_mut().enumerate() {
                        let nuy = fftfreq(iy, py, dy);
                        let (inside, h) = if two_d {
                            let inside = in_band(k.kind(), &[nuy, nux], &limits);
                            (
                                inside,
                                if inside {
                                    k.transfer2(nux, nuy)
                                } else {
                                    Complex64::default()
                                },
                            )
                        } else {
                            let inside = in_band(k.kind(), &[nux], &limits);
                            (
                                inside,
                                if inside {
                                    k.transfer1(nux)
                                } else {
                                    Complex64::default()
                                },
                            )
                        };
                        *v = if inside {
                            h * norm
                        } else {
                            Complex64::new(0.0, 0.0)
                        };
                    }
                    for iy in hy..py {
                        col[iy] = col[py - iy];
                    }
                });
            let (left, right) = spec64.split_at_mut(hx.min(px) * py);
            right.par_chunks_mut(py).enumerate().for_each(|(i, col)| {
                let src = px - (hx + i);
                col.copy_from_slice(&left[src * py..(src + 1) * py]);
            });
            // Sub-sample window shifts e^{j2πνδ} (separable).
            if fxs != 0.0 || fy != 0.0 {
                spec64.par_chunks_mut(py).enumerate().for_each(|(jx, col)| {
                    let sx = crate::propagation::kernel::cis_turns(fftfreq(jx, px, dx) * fxs * dx);
                    for (iy, v) in col.iter_mut().enumerate() {
                        *v *= sx
                            * crate::propagation::kernel::cis_turns(fftfreq(iy, py, dy) * fy * dy);
                    }
                });
            }
            start_y = siy.rem_euclid(py as i64) as usize;
            start_x = six.rem_euclid(px as i64) as usize;
            spectrum = T::vec_from_c64(spec64);
        }
        Spectral {
            py,
            px,
            spectrum,
            start_y,
            start_x,
            fwd_x: caches.fft(px, FftDirection::Forward),
            inv_x: caches.fft(px, FftDirection::Inverse),
            fwd_y: caches.fft(py, FftDirection::Forward),
            inv_y: caches.fft(py, FftDirection::Inverse),
            work: Mutex::new(None),
        }
    }

    /// The plan this propagator runs.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Propagates a 1D field (length = the plan's input length); returns the output window.
    pub fn propagate_1d(&self, input: ArrayView1<Complex<T>>) -> Result<Array1<Complex<T>>> {
        if self.plan.dims() != 1 {
            return Err(NlosError::Unsupported(
                "propagate_1d called on a 2D plan".into(),
            ));
        }
        let n = self.plan.axes[0].input.len();
        if input.len() != n {
            return Err(NlosError::ShapeMismatch {
                what: "input field",
                expected: vec![n],
                got: vec![input.len()],
            });
        }
        check_finite1("input field", input)?;
        let len = input.len();
        let view = input
            .into_shape_with_order((1, len))
            .map_err(|e| NlosError::Unsupported(format!("non-contiguous 1D input: {e}")))?;
        let out = self.run(view)?;
        let m = out.len();
        out.into_shape_with_order(m)
            .map_err(|e| NlosError::Internal(format!("reshape: {e}")))
    }

    /// Propagates a 2D field of shape `(ny, nx)` = the plan's input; returns the output window.
    pub fn propagate_2d(&self, input: ArrayView2<Complex<T>>) -> Result<Array2<Complex<T>>> {
        if self.plan.dims() != 2 {
            return Err(NlosError::Unsupported(
                "propagate_2d called on a 1D plan".into(),
            ));
        }
        let shape = self.plan.input_shape();
        if input.shape() != shape.as_slice() {
            return Err(NlosError::ShapeMismatch {
                what: "input field",
                expected: shape,
                got: input.shape().to_vec(),
            });
        }
        check_finite2("input field", input)?;
        self.run(input)
    }

    /// Propagates as a 2D problem of shape `(ny, nx)` (`ny = 1` for 1D plans).
    fn run(&self, input: ArrayView2<Complex<T>>) -> Result<Array2<Complex<T>>> {
        let out_shape = self.plan.output_shape();
        let (noy, nox) = if out_shape.len() == 1 {
            (1, out_shape[0])
        } else {
            (out_shape[0], out_shape[1])
        };
        match &self.engine {
            Engine::Direct(table) => Ok(direct(table, input, noy, nox)),
            Engine::Spectral(s) => Ok(s.run(input, noy, nox)),
        }
    }
}

/// The reference: `out[n] = Σ_m f[m] table[n − m + N_in − 1]`, compensated, in f64.
fn direct<T: Real>(
    table: &Array2<Complex64>,
    input: ArrayView2<Complex<T>>,
    noy: usize,
    nox: usize,
) -> Array2<Complex<T>> {
    let (niy, nix) = input.dim();
    let f: Array2<Complex64> = input.mapv(T::to_c64);
    let mut out = Array2::<Complex<T>>::zeros((noy, nox));
    out.axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each(|(ny, mut row)| {
            for (nx, o) in row.iter_mut().enumerate() {
                let mut acc = Compensated::default();
                for my in 0..niy {
                    let ty = ny + niy - 1 - my;
                    let trow = table.row(ty);
                    let frow = f.row(my);
                    for mx in 0..nix {
                        acc.add(frow[mx] * trow[nx + nix - 1 - mx]);
                    }
                }
                *o = T::from_c64(acc.value());
            }
        });
    out
}

impl<T: Real> Spectral<T> {
    fn run(&self, input: ArrayView2<Complex<T>>, noy: usize, nox: usize) -> Array2<Complex<T>> {
        let (niy, nix) = input.dim();
        let (py, px) = (self.py, self.px);
        let zero = Complex::new(T::zero(), T::zero());
        let taken = self.work.lock().ok().and_then(|mut g| g.take());
        let (mut rows, mut cols) = taken.unwrap_or_else(|| {
            let c = T::caches();
            (c.take(niy * px), c.take(px * py))
        });
        // Every element of these buffers is overwritten below, so no zeroing pass is needed.
        rows.resize(niy * px, zero);
        cols.resize(px * py, zero);

        // Input rows with their zero padding, transformed while in cache (the padding rows
        // below them are implicit zeros).
        let fwd_x = &self.fwd_x;
        let per = rows_per_task(niy);
        let scratch_x = fwd_x
            .get_inplace_scratch_len()
            .max(self.inv_x.get_inplace_scratch_len());
        rows.par_chunks_mut(px * per)
            .zip(
                input
                    .axis_chunks_iter(ndarray::Axis(0), per)
                    .into_par_iter(),
            )
            .for_each_init(
                || vec![zero; scratch_x],
                |scratch, (dst, src)| {
                    for (drow, srow) in dst.chunks_mut(px).zip(src.outer_iter()) {
                        for (d, s) in drow[..nix].iter_mut().zip(srow.iter()) {
                            *d = *s;
                        }
                        drow[nix..].fill(zero);
                    }
                    if px > 1 {
                        fwd_x.process_with_scratch(dst, scratch);
                    }
                },
            );
        transpose_pad(&rows, niy, px, &mut cols, py);
        // Columns: forward FFT, kernel spectrum, inverse FFT in one cache-hot pass per chunk.
        convolve_columns(&self.fwd_y, &self.inv_y, &mut cols, &self.spectrum);
        // The input rows are consumed: their buffer receives the output rows.
        let mut outrows = rows;
        outrows.resize(noy * px, zero);
        // Per block of B output rows: gather them from the columns (a blocked transpose),
        // inverse-transform them and copy out the window, all while the block is in cache.
        let (sy, sx) = (self.start_y, self.start_x);
        const B: usize = 32;
        let inv_x = &self.inv_x;
        let mut out = Array2::<Complex<T>>::zeros((noy, nox));
        out.axis_chunks_iter_mut(ndarray::Axis(0), B)
            .into_par_iter()
            .zip(outrows.par_chunks_mut(px * B))
            .enumerate()
            .for_each_init(
                || vec![zero; scratch_x],
                |scratch, (blk, (mut o, dst))| {
                    let rows_here = dst.len() / px;
                    // Row indices wrap at most once (windows are shorter than the padding).
                    let first = (sy + blk * B) % py;
                    // Tiles of B columns: contiguous writes, strided reads that stay in cache
                    // from one row to the next.
                    for j0 in (0..px).step_by(B) {
                        let j1 = (j0 + B).min(px);
                        let mut iy = first;
                        for r in 0..rows_here {
                            let drow = &mut dst[r * px + j0..r * px + j1];
                            for (d, jx) in drow.iter_mut().zip(j0..j1) {
                                *d = cols[jx * py + iy];
                            }
                            iy += 1;
                            if iy == py {
                                iy = 0;
                            }
                        }
                    }
                    if px > 1 {
                        inv_x.process_with_scratch(dst, scratch);
                    }
                    for (mut orow, src) in o.outer_iter_mut().zip(dst.chunks(px)) {
                        // src[(sx + nx) mod px] as at most two contiguous runs.
                        let head = (px - sx).min(orow.len());
                        for (v, x) in orow.iter_mut().zip(&src[sx..sx + head]) {
                            *v = *x;
                        }
                        for (v, x) in orow.iter_mut().skip(head).zip(src.iter()) {
                            *v = *x;
                        }
                    }
                },
            );
        if let Ok(mut g) = self.work.lock() {
            *g = Some((outrows, cols));
        }
        out
    }
}

/// Convenience: plans and runs a 1D propagation in one call.
pub fn propagate_1d<T: Real>(
    input: ArrayView1<Complex<T>>,
    input_grid: Grid1,
    output_grid: Grid1,
    kernel: Kernel,
    options: Options,
) -> Result<(Array1<Complex<T>>, Plan)> {
    let options = Options {
        precision: T::PRECISION,
        ..options
    };
    let plan = Plan::new_1d(input_grid, output_grid, kernel, options)?;
    let out = Propagator::<T>::new(&plan)?.propagate_1d(input)?;
    Ok((out, plan))
}

/// Convenience: plans and runs a 2D propagation in one call.
pub fn propagate_2d<T: Real>(
    input: ArrayView2<Complex<T>>,
    input_grid: Grid2,
    output_grid: Grid2,
    kernel: Kernel,
    options: Options,
) -> Result<(Array2<Complex<T>>, Plan)> {
    let options = Options {
        precision: T::PRECISION,
        ..options
    };
    let plan = Plan::new_2d(input_grid, output_grid, kernel, options)?;
    let out = Propagator::<T>::new(&plan)?.propagate_2d(input)?;
    Ok((out, plan))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagation::kernel::Direction;

    /// Brute force: every kernel sample's local frequency along x and y against Nyquist.
    fn brute_aliased_fraction(plan: &Plan) -> f64 {
        let k = plan.kernel;
        let (ay, ax) = (plan.axes[0], plan.axes[1]);
        let (ny, nx) = (0.5 / ay.input.spacing(), 0.5 / ax.input.spacing());
        let (oy, ox) = (ay.kernel_offsets(), ax.kernel_offsets());
        let mut c = 0usize;
        for &v in &oy {
            for &u in &ox {
                let rho = (u * u + v * v).sqrt();
                let fx = k.local_frequency(u, rho) > nx * (1.0 + 1e-12);
                let fy = k.local_frequency(v, rho) > ny * (1.0 + 1e-12);
                c += usize::from(fx || fy);
            }
        }
        c as f64 / (ox.len() * oy.len()) as f64
    }

    #[test]
    fn aliased_fraction_is_exact() {
        for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
            for (nx, ny, dx, dy, z, c) in [
                (64, 48, 2.0, 1.5, 10.0, 0.0),
                (33, 65, 0.8, 3.0, 4.0, 7.3),
                (20, 20, 0.4, 0.45, 30.0, 0.0),
                (50, 40, 5.0, 0.3, 100.0, -40.0),
            ] {
                let gin = Grid2::new(
                    Grid1::centered(nx, dx).unwrap(),
                    Grid1::centered(ny, dy).unwrap(),
                );
                let gout = Grid2::new(gin.x.window(nx / 2, c).unwrap(), gin.y);
                let k = Kernel::new(kind, 1.0, z, Direction::Forward).unwrap();
                let opts = Options {
                    method: Method::Fft,
                    ..Options::default()
                };
                let plan = Plan::new_2d(gin, gout, k, opts).unwrap();
                let (got, want) = (
                    plan.diagnostics().aliased_fraction,
                    brute_aliased_fraction(&plan),
                );
                assert!(
                    (got - want).abs() < 1e-12,
                    "{kind:?} {nx}x{ny} dx={dx} dy={dy} z={z}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn band_kept_fraction_counts_the_bins_in_band() {
        for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
            for (n, d, z) in [(40, 0.3, 5.0), (33, 0.7, 50.0), (16, 0.25, 0.5)] {
                let g = Grid2::new(
                    Grid1::centered(n, d).unwrap(),
                    Grid1::centered(n + 7, d * 1.3).unwrap(),
                );
                let k = Kernel::new(kind, 1.0, z, Direction::Forward).unwrap();
                let opts = Options {
                    method: if kind == KernelKind::Fresnel {
                        Method::FresnelTf
                    } else {
                        Method::Asm
                    },
                    ..Options::default()
                };
                let plan = Plan::new_2d(g, g, k, opts).unwrap();
                let limits: Vec<f64> = plan.axes.iter().map(|a| band_limit(&k, a)).collect();
                let (ay, ax) = (plan.axes[0], plan.axes[1]);
                let mut kept = 0;
                for iy in 0..ay.padded {
                    for jx in 0..ax.padded {
                        let nus = [
                            fftfreq(iy, ay.padded, ay.input.spacing()),
                            fftfreq(jx, ax.padded, ax.input.spacing()),
                        ];
                        kept += usize::from(in_band(kind, &nus, &limits));
                    }
                }
                let want = kept as f64 / (ay.padded * ax.padded) as f64;
                let got = plan.diagnostics().band_kept_fraction.unwrap();
                assert!(
                    (got - want).abs() < 1e-12,
                    "{kind:?} n={n}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn fast_lengths() {
        assert_eq!(fast_len(1), 1);
        assert_eq!(fast_len(1023), 1024);
        assert_eq!(fast_len(2047), 2048);
        assert_eq!(fast_len(511), 512);
        assert_eq!(fast_len(7), 8);
        assert_eq!(fast_len(2 * 97 - 1), 200);
    }

    #[test]
    fn plan_is_printable_with_its_diagnostics() {
        let g = Grid1::centered(256, 2.0).unwrap();
        let k = Kernel::new(KernelKind::Rsd, 1.0, 10.0, Direction::Forward).unwrap();
        let plan = Plan::new_1d(g, g, k, Options::default()).unwrap();
        // Auto picks the band-limited transfer function for an aliased kernel on overlapping windows.
        assert_eq!(plan.method(), Method::Asm);
        let text = plan.to_string();
        assert!(
            text.contains("method asm") && text.contains("axis x"),
            "{text}"
        );
        let fft = Plan::new_1d(
            g,
            g,
            k,
            Options {
                method: Method::Fft,
                ..Options::default()
            },
        )
        .unwrap();
        assert!(
            fft.to_string().contains("warning: kernel under-sampled"),
            "{fft}"
        );
    }
}
