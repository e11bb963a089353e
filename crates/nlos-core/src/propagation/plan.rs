//! The propagation plan: method, kernel sampling, padding and precision resolved, the sampling
//! diagnostics computed, the limits checked. A [`Plan`] is a plain value that can be printed
//! and inspected; a [`crate::propagation::Propagator`] runs it.

use std::fmt;

use crate::error::{NlosError, Result};
use crate::math::precision::Precision;
use crate::propagation::diagnostics::{Diagnostics, Measured, Warning, diagnose};
use crate::propagation::grid::{Grid1, Grid2};
use crate::propagation::kernel::{Kernel, KernelKind};

/// How a propagation is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum PropagationMethod {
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

impl PropagationMethod {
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

    /// Whether the method samples the spatial kernel (direct and FFT) rather than its transfer
    /// function.
    pub(super) fn samples_kernel(self) -> bool {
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

/// Options of a plan: start from [`Default`] and set what differs with the `with_*` builders. The
/// struct is `#[non_exhaustive]` (it will grow), so other crates build it this way rather than as
/// a literal; the fields stay public for reading and assignment.
///
/// ```
/// use nlos_core::propagation::{PropagationMethod, PropagationOptions, Sampling};
/// use nlos_core::Precision;
///
/// let options = PropagationOptions::default()
///     .with_method(PropagationMethod::Fft)
///     .with_sampling(Sampling::Point)
///     .with_precision(Precision::F32);
/// assert_eq!(options.method, PropagationMethod::Fft);
/// assert_eq!(options.precision, Precision::F32);
/// assert!(!options.strict && options.max_memory_bytes.is_none()); // the rest: defaults
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub struct PropagationOptions {
    /// The method (default [`PropagationMethod::Auto`]).
    pub method: PropagationMethod,
    /// Kernel sampling (default [`Sampling::Auto`]).
    pub sampling: Sampling,
    /// Working precision (default f64): the one setting of it; a [`Propagator`](super::Propagator)
    /// runs fields of either element type in this precision.
    pub precision: Precision,
    /// Turn under-sampling warnings into an error.
    pub strict: bool,
    /// Refuse plans whose [`Plan::memory_bytes`] estimate exceeds this many bytes (`None`: only
    /// the hard limit of [`MAX_PADDED_ELEMENTS`] applies).
    pub max_memory_bytes: Option<u64>,
}

impl PropagationOptions {
    /// Sets [`PropagationOptions::method`].
    #[must_use]
    pub fn with_method(mut self, method: PropagationMethod) -> Self {
        self.method = method;
        self
    }

    /// Sets [`PropagationOptions::sampling`].
    #[must_use]
    pub fn with_sampling(mut self, sampling: Sampling) -> Self {
        self.sampling = sampling;
        self
    }

    /// Sets [`PropagationOptions::precision`].
    #[must_use]
    pub fn with_precision(mut self, precision: Precision) -> Self {
        self.precision = precision;
        self
    }

    /// Sets [`PropagationOptions::strict`].
    #[must_use]
    pub fn with_strict(mut self, strict: bool) -> Self {
        self.strict = strict;
        self
    }

    /// Sets [`PropagationOptions::max_memory_bytes`].
    #[must_use]
    pub fn with_max_memory_bytes(mut self, max_memory_bytes: Option<u64>) -> Self {
        self.max_memory_bytes = max_memory_bytes;
        self
    }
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

/// One axis of a plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Axis {
    pub(super) input: Grid1,
    pub(super) output: Grid1,
    pub(super) padded: usize,
}

impl Axis {
    /// Offset of the first output sample from the first input sample (m).
    pub(super) fn first_offset(&self) -> f64 {
        self.output.start() - self.input.start()
    }

    /// Kernel offsets `x_out[n] − x_in[m]` for `t = n − m + N_in − 1`, `t ∈ [0, N_in + N_out − 1)`.
    pub(super) fn kernel_offsets(&self) -> Vec<f64> {
        let (ni, no, d) = (self.input.len(), self.output.len(), self.input.spacing());
        let d0 = self.first_offset();
        (0..ni + no - 1)
            .map(|t| d0 + (t as f64 - (ni as f64 - 1.0)) * d)
            .collect()
    }

    pub(super) fn max_offset(&self) -> f64 {
        let (ni, no, d) = (self.input.len(), self.output.len(), self.input.spacing());
        let d0 = self.first_offset();
        let lo = d0 - (ni as f64 - 1.0) * d;
        let hi = d0 + (no as f64 - 1.0) * d;
        lo.abs().max(hi.abs())
    }

    /// For the spectral methods: the integer and fractional output shift in samples.
    pub(super) fn sample_shift(&self) -> (i64, f64) {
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
    pub(super) fn span(&self) -> usize {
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
    pub(super) kernel: Kernel,
    pub(super) method: PropagationMethod,
    method_reason: &'static str,
    pub(super) sampling: Sampling,
    pub(super) precision: Precision,
    /// Array order: `[x]` or `[y, x]`.
    pub(super) axes: Vec<Axis>,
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

/// Every length the plan squares or raises to the fourth power: wavelength, z, and per axis the
/// spacing, the window offset and the largest kernel offset.
fn check_lengths(kernel: &Kernel, axes: &[Axis]) -> Result<()> {
    check_length("wavelength (m)", kernel.wavelength())?;
    check_length("z (m)", kernel.z())?;
    for a in axes {
        check_length("spacing (m)", a.input.spacing())?;
        check_length(
            "output window offset (m)",
            a.output.center() - a.input.center(),
        )?;
        check_length("largest kernel offset (m)", a.max_offset())?;
    }
    Ok(())
}

/// The method to run and why: as requested, or for [`PropagationMethod::Auto`] the band-limited transfer
/// function where point samples alias and the windows overlap, FFT convolution otherwise.
fn resolve_method(
    requested: PropagationMethod,
    kernel: &Kernel,
    measured: &Measured,
) -> Result<(PropagationMethod, &'static str)> {
    Ok(match requested {
        PropagationMethod::FresnelTf if kernel.kind() != KernelKind::Fresnel => {
            return Err(NlosError::KernelNotSupported {
                what: "method fresnel-tf",
                needs: "the Fresnel kernel",
                kernel: kernel.kind().name(),
            });
        }
        PropagationMethod::Auto if measured.aliased_fraction > 0.0 && measured.windows_overlap => (
            if kernel.kind() == KernelKind::Fresnel {
                PropagationMethod::FresnelTf
            } else {
                PropagationMethod::Asm
            },
            "auto: kernel samples alias and the windows overlap, so the band-limited transfer function",
        ),
        PropagationMethod::Auto => (
            PropagationMethod::Fft,
            "auto: FFT convolution of the sampled kernel",
        ),
        m => (m, "requested"),
    })
}

/// The kernel sampling: cell integrals in the near field for [`Sampling::Auto`]; point values
/// for the transfer-function methods, which do not sample the kernel.
fn resolve_sampling(
    method: PropagationMethod,
    requested: Sampling,
    z_over_spacing: f64,
) -> Sampling {
    if method.samples_kernel() {
        match requested {
            Sampling::Auto if z_over_spacing < NEAR_FIELD_SPACINGS => Sampling::Cell,
            Sampling::Auto => Sampling::Point,
            s => s,
        }
    } else {
        Sampling::Point
    }
}

/// Sets each axis' padded length: none for the direct sum, the linear-convolution length for
/// FFT, twice the span of both windows for the spectral methods (refusing absurd window offsets
/// before any arithmetic on them).
fn pad_axes(method: PropagationMethod, axes: &mut [Axis]) -> Result<()> {
    if !method.samples_kernel() {
        for a in axes.iter() {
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
            PropagationMethod::Direct => 1,
            PropagationMethod::Fft => fast_len(a.input.len() + a.output.len() - 1),
            _ => fast_len(2 * a.span()),
        };
    }
    Ok(())
}

/// Refuses a padded grid above [`MAX_PADDED_ELEMENTS`].
fn check_padded_size(axes: &[Axis]) -> Result<()> {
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
    Ok(())
}

/// With `strict`: the under-sampling warnings as one error.
fn refuse_under_sampling(warnings: &[Warning]) -> Result<()> {
    let msgs: Vec<String> = warnings
        .iter()
        .filter(|w| w.is_under_sampling())
        .map(ToString::to_string)
        .collect();
    if msgs.is_empty() {
        Ok(())
    } else {
        Err(NlosError::UnderSampled(msgs.join("; ")))
    }
}

impl Plan {
    /// Plans a 1D propagation from `input` to the `output` window (same spacing).
    pub fn new_1d(
        input: Grid1,
        output: Grid1,
        kernel: Kernel,
        options: PropagationOptions,
    ) -> Result<Self> {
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
    pub fn new_2d(
        input: Grid2,
        output: Grid2,
        kernel: Kernel,
        options: PropagationOptions,
    ) -> Result<Self> {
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

    /// Checks the lengths, measures the windows, resolves method and sampling, pads the axes,
    /// computes the diagnostics and checks the limits.
    fn build(kernel: Kernel, options: PropagationOptions, mut axes: Vec<Axis>) -> Result<Self> {
        check_lengths(&kernel, &axes)?;
        let measured = Measured::new(&kernel, &axes);
        let (method, method_reason) = resolve_method(options.method, &kernel, &measured)?;
        let sampling = resolve_sampling(method, options.sampling, measured.z_over_spacing);
        pad_axes(method, &mut axes)?;
        let diagnostics = diagnose(&kernel, &axes, method, sampling, &measured);
        check_padded_size(&axes)?;
        if options.strict {
            refuse_under_sampling(&diagnostics.warnings)?;
        }
        let plan = Self {
            kernel,
            method,
            method_reason,
            sampling,
            precision: options.precision,
            axes,
            diagnostics,
        };
        if let Some(limit) = options.max_memory_bytes {
            plan.check_memory(limit)?;
        }
        Ok(plan)
    }

    /// Refuses a plan whose [`Plan::memory_bytes`] estimate exceeds `limit`.
    fn check_memory(&self, limit: u64) -> Result<()> {
        let needed = self.memory_bytes();
        if needed > limit {
            return Err(NlosError::TooLarge {
                what: "this propagation",
                needed_bytes: needed,
                limit_bytes: limit,
            });
        }
        Ok(())
    }

    /// The kernel.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// The resolved method (never [`PropagationMethod::Auto`]).
    pub fn method(&self) -> PropagationMethod {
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

    /// Bytes a [`Propagator`](super::Propagator) of this plan holds and uses per call (estimate).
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
            PropagationMethod::Direct => 16 * table,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagation::kernel::Direction;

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
        let plan = Plan::new_1d(g, g, k, PropagationOptions::default()).unwrap();
        // Auto picks the band-limited transfer function for an aliased kernel on overlapping windows.
        assert_eq!(plan.method(), PropagationMethod::Asm);
        let text = plan.to_string();
        assert!(
            text.contains("method asm") && text.contains("axis x"),
            "{text}"
        );
        let fft = Plan::new_1d(
            g,
            g,
            k,
            PropagationOptions::default().with_method(PropagationMethod::Fft),
        )
        .unwrap();
        assert!(
            fft.to_string().contains("warning: kernel under-sampled"),
            "{fft}"
        );
    }
}
