//! The propagation plan: method, kernel sampling, padding and precision resolved, the sampling
//! diagnostics computed, the limits checked. A [`Plan`] is a plain value that can be printed
//! and inspected; a [`crate::propagation::Propagator`] runs it.

use std::fmt;

use crate::error::{NlosError, Result};
use crate::math::precision::Precision;
use crate::propagation::diagnostics::{Diagnostics, Measured, Warning, diagnose};
use crate::propagation::error::{self, ErrorReference, FieldSpectrum, PredictedError};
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
    /// Chosen by the planner: with the [`ErrorReference::Cells`] reference the first of `fft`
    /// (point samples), `asm` / `fresnel-tf` and `fft` (cell integrals), in that order (of
    /// their usual cost), predicted to meet the tolerance; with [`ErrorReference::Samples`]
    /// `fft`, or `asm` / `fresnel-tf` where the kernel samples alias and the windows overlap.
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
    /// By predicted error where the planner can predict it (the [`ErrorReference::Cells`]
    /// reference, or a known [`FieldSpectrum`]): point values when they are predicted to meet the
    /// tolerance, cell integrals otherwise. Without either, cell integrals when `z < 3Δ`
    /// (largest spacing), point values otherwise.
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

/// Below this many spacings, [`Sampling::Auto`] integrates the kernel over cells when it cannot
/// choose by predicted error.
pub const NEAR_FIELD_SPACINGS: f64 = 3.0;

/// The tolerance on the predicted relative error that the planner aims for and warns above when
/// none is given ([`PropagationOptions::tolerance`]).
pub const DEFAULT_TOLERANCE: f64 = 1e-3;

/// Valid range of [`PropagationOptions::tolerance`].
pub const TOLERANCE_RANGE: (f64, f64) = (1e-300, 1.0);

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
    /// What the predicted error is measured against and `auto` plans for (default
    /// [`ErrorReference::Samples`]: a smooth field, or a point-sampled wall).
    pub reference: ErrorReference,
    /// The predicted relative error the planner aims for, and warns above (`None`:
    /// [`DEFAULT_TOLERANCE`]); with `strict`, a plan predicted above it is refused.
    pub tolerance: Option<f64>,
    /// The input field's spectrum, when known ([`FieldSpectrum::of_2d`]): sharpens the
    /// prediction and lets [`Sampling::Auto`] choose by predicted error.
    pub field: Option<FieldSpectrum>,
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

    /// Sets [`PropagationOptions::reference`].
    #[must_use]
    pub fn with_reference(mut self, reference: ErrorReference) -> Self {
        self.reference = reference;
        self
    }

    /// Sets [`PropagationOptions::tolerance`].
    #[must_use]
    pub fn with_tolerance(mut self, tolerance: Option<f64>) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// Sets [`PropagationOptions::field`].
    #[must_use]
    pub fn with_field(mut self, field: Option<FieldSpectrum>) -> Self {
        self.field = field;
        self
    }

    /// The tolerance in effect, checked: [`PropagationOptions::tolerance`] or
    /// [`DEFAULT_TOLERANCE`].
    pub fn target(&self) -> Result<f64> {
        let t = self.tolerance.unwrap_or(DEFAULT_TOLERANCE);
        if t.is_finite() && (TOLERANCE_RANGE.0..=TOLERANCE_RANGE.1).contains(&t) {
            Ok(t)
        } else {
            Err(NlosError::InvalidParameter {
                name: "tolerance (relative error)",
                value: format!("{t:e}"),
                range: "1e-300 to 1",
            })
        }
    }
}

/// One plan the planner considered (see [`Plan::candidates`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Its method.
    pub method: PropagationMethod,
    /// Its kernel sampling.
    pub sampling: Sampling,
    /// Its predicted relative error (`None`: no prediction, or it could not be planned).
    pub predicted: Option<f64>,
    /// Its modeled cost on one core (s), [`Plan::modeled_cost_s`]; `None` if it could not be
    /// planned.
    pub modeled_cost_s: Option<f64>,
    /// Whether it is the plan.
    pub chosen: bool,
    /// Why it has no prediction or could not be planned.
    pub note: Option<String>,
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
    pub(super) reference: ErrorReference,
    tolerance: f64,
    predicted: PredictedError,
    candidates: Vec<Candidate>,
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

const REQUESTED: &str = "requested";
const AUTO_ALIASED: &str =
    "auto: kernel samples alias and the windows overlap, so the band-limited transfer function";
const AUTO_FFT: &str = "auto: FFT convolution of the sampled kernel";
const AUTO_PLANNED: &str = "auto: the first candidate predicted to meet the tolerance (fft/point, then the transfer \
     function, then fft/cell)";
const AUTO_FALLBACK: &str =
    "auto: no candidate is predicted to meet the tolerance; the one predicted most accurate";

/// The plans to consider, in a fixed order of their usual cost (point samples, the transfer
/// function, cell integrals; [`Plan::modeled_cost_s`] is reported, not used to order): one where nothing is left to choose; by predicted
/// error where the planner can predict it (the cells reference, or a known field spectrum);
/// otherwise the fixed rules (the band-limited transfer function where point samples alias and
/// the windows overlap; cell integrals below [`NEAR_FIELD_SPACINGS`]).
fn candidates(
    options: &PropagationOptions,
    kernel: &Kernel,
    measured: &Measured,
) -> Result<Vec<(PropagationMethod, Sampling, &'static str)>> {
    use PropagationMethod as M;
    let transfer = if kernel.kind() == KernelKind::Fresnel {
        M::FresnelTf
    } else {
        M::Asm
    };
    let cells = options.reference == ErrorReference::Cells;
    let predictable = cells || options.field.is_some();
    let samplings = |requested: Sampling| match requested {
        Sampling::Auto if predictable => vec![Sampling::Point, Sampling::Cell],
        Sampling::Auto if measured.z_over_spacing < NEAR_FIELD_SPACINGS => vec![Sampling::Cell],
        Sampling::Auto => vec![Sampling::Point],
        s => vec![s],
    };
    let with = |m: M, list: Vec<Sampling>, reason: &'static str| {
        let reason = if list.len() > 1 { AUTO_PLANNED } else { reason };
        list.into_iter()
            .map(move |s| (m, s, reason))
            .collect::<Vec<_>>()
    };
    Ok(match options.method {
        M::FresnelTf if kernel.kind() != KernelKind::Fresnel => {
            return Err(NlosError::KernelNotSupported {
                what: "method fresnel-tf",
                needs: "the Fresnel kernel",
                kernel: kernel.kind().name(),
            });
        }
        m @ (M::Asm | M::FresnelTf) => vec![(m, Sampling::Point, REQUESTED)],
        m @ (M::Direct | M::Fft) => with(m, samplings(options.sampling), REQUESTED),
        M::Auto if cells => {
            let mut v = Vec::new();
            if options.sampling != Sampling::Cell {
                v.push((M::Fft, Sampling::Point, AUTO_PLANNED));
                if measured.windows_overlap {
                    v.push((transfer, Sampling::Point, AUTO_PLANNED));
                }
            }
            if options.sampling != Sampling::Point {
                v.push((M::Fft, Sampling::Cell, AUTO_PLANNED));
            }
            if v.len() == 1 {
                v[0].2 = AUTO_FFT;
            }
            v
        }
        M::Auto if measured.aliased_fraction > 0.0 && measured.windows_overlap => {
            vec![(transfer, Sampling::Point, AUTO_ALIASED)]
        }
        M::Auto => with(M::Fft, samplings(options.sampling), AUTO_FFT),
    })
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

/// With `strict`: the under-sampling and predicted-error warnings as one error.
fn refuse_under_sampling(warnings: &[Warning]) -> Result<()> {
    let msgs: Vec<String> = warnings
        .iter()
        .filter(|w| w.is_refused_by_strict())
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

    /// Checks the lengths, measures the windows, plans each candidate (padding, diagnostics,
    /// predicted error) in order and keeps the first predicted to meet the tolerance, then checks the
    /// limits and warns (or with `strict` refuses) where the prediction exceeds the tolerance.
    fn build(kernel: Kernel, options: PropagationOptions, axes: Vec<Axis>) -> Result<Self> {
        let target = options.target()?;
        check_lengths(&kernel, &axes)?;
        let measured = Measured::new(&kernel, &axes);
        let list = candidates(&options, &kernel, &measured)?;
        let single = list.len() == 1;
        let mut considered: Vec<(Candidate, Option<Plan>)> = Vec::new();
        let mut last_error = None;
        for (method, sampling, reason) in list {
            let planned = Self::resolved(
                kernel,
                &options,
                axes.clone(),
                (method, sampling, reason),
                &measured,
                target,
            );
            match planned {
                Ok(plan) => {
                    let predicted = plan.predicted.relative_l2;
                    let meets = predicted.is_some_and(|v| v <= target);
                    considered.push((
                        Candidate {
                            method,
                            sampling: plan.sampling,
                            predicted,
                            modeled_cost_s: Some(plan.modeled_cost_s()),
                            chosen: false,
                            note: plan.predicted.unavailable.clone(),
                        },
                        Some(plan),
                    ));
                    if meets {
                        break;
                    }
                }
                Err(e) if !single => {
                    considered.push((
                        Candidate {
                            method,
                            sampling,
                            predicted: None,
                            modeled_cost_s: None,
                            chosen: false,
                            note: Some(e.to_string()),
                        },
                        None,
                    ));
                    last_error = Some(e);
                }
                Err(e) => return Err(e),
            }
        }
        let met = considered
            .iter()
            .position(|(c, p)| p.is_some() && c.predicted.is_some_and(|v| v <= target));
        let pick = met.or_else(|| {
            // The smallest prediction, else the first that could be planned.
            let best = considered
                .iter()
                .enumerate()
                .filter(|(_, (c, p))| p.is_some() && c.predicted.is_some())
                .min_by(|a, b| {
                    a.1.0
                        .predicted
                        .unwrap_or(f64::INFINITY)
                        .total_cmp(&b.1.0.predicted.unwrap_or(f64::INFINITY))
                })
                .map(|(i, _)| i);
            best.or_else(|| considered.iter().position(|(_, p)| p.is_some()))
        });
        let Some(pick) = pick else {
            return Err(last_error.unwrap_or_else(|| {
                NlosError::Internal("the planner had no candidate".to_string())
            }));
        };
        if let (false, None, Some(p)) = (single, met, considered[pick].1.as_mut()) {
            p.method_reason = AUTO_FALLBACK;
        }
        considered[pick].0.chosen = true;
        let mut plan = considered[pick]
            .1
            .take()
            .unwrap_or_else(|| unreachable!("the pick was planned"));
        plan.candidates = considered.into_iter().map(|(c, _)| c).collect();
        if let Some(p) = plan.predicted.relative_l2.filter(|&p| p > target) {
            plan.diagnostics.warnings.push(Warning::PredictedError {
                predicted: p,
                tolerance: target,
                reference: plan.reference.name(),
            });
        }
        if options.strict {
            refuse_under_sampling(&plan.diagnostics.warnings)?;
        }
        if let Some(limit) = options.max_memory_bytes {
            plan.check_memory(limit)?;
        }
        Ok(plan)
    }

    /// One candidate planned: sampling (point for the transfer-function methods), padding,
    /// diagnostics, size limit and predicted error.
    fn resolved(
        kernel: Kernel,
        options: &PropagationOptions,
        mut axes: Vec<Axis>,
        (method, sampling, method_reason): (PropagationMethod, Sampling, &'static str),
        measured: &Measured,
        tolerance: f64,
    ) -> Result<Self> {
        let sampling = if method.samples_kernel() {
            sampling
        } else {
            Sampling::Point
        };
        pad_axes(method, &mut axes)?;
        let diagnostics = diagnose(&kernel, &axes, method, sampling, measured);
        check_padded_size(&axes)?;
        let mut plan = Self {
            kernel,
            method,
            method_reason,
            sampling,
            precision: options.precision,
            axes,
            diagnostics,
            reference: options.reference,
            tolerance,
            predicted: PredictedError::default(),
            candidates: Vec::new(),
        };
        plan.predicted = error::predict(&plan, options.field.as_ref());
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

    /// The predicted error of this plan (see [`crate::propagation::error`]), computed when it
    /// was planned.
    pub fn predicted_error(&self) -> &PredictedError {
        &self.predicted
    }

    /// The predicted error of this plan for an input of the given spectrum.
    pub fn predicted_error_for(&self, field: &FieldSpectrum) -> PredictedError {
        error::predict(self, Some(field))
    }

    /// The reference the prediction is measured against.
    pub fn reference(&self) -> ErrorReference {
        self.reference
    }

    /// The tolerance the planner aimed for.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// The plans the planner considered, in the order it tried them (point samples, the transfer
    /// function, cell integrals); the
    /// chosen one is marked. A plan with nothing left to choose has one entry.
    pub fn candidates(&self) -> &[Candidate] {
        &self.candidates
    }

    /// A modeled cost (s on one core) of building this plan's propagator and running it once:
    /// kernel-table or transfer-function evaluations at rates measured on the 2-core
    /// development machine (point sample 40 ns, 2D RSD / RS-I cell 8 µs, 1D or Fresnel cell
    /// 1 µs, transfer function 40 ns) and `5 P log₂ P` flops per padded FFT at 0.4 ns. It ranks
    /// candidates; it is not a timing.
    pub fn modeled_cost_s(&self) -> f64 {
        let two_d = self.axes.len() == 2;
        let table: f64 = self
            .axes
            .iter()
            .map(|a| (a.input.len() + a.output.len() - 1) as f64)
            .product();
        let padded: f64 = self.axes.iter().map(|a| a.padded as f64).product();
        let fft = 5.0 * padded * padded.log2().max(1.0) * 0.4e-9;
        let cell = match (self.kernel.kind(), two_d) {
            (KernelKind::Rsd | KernelKind::Rs1, true) => 8e-6,
            _ => 1e-6,
        };
        let per_entry = if self.sampling == Sampling::Cell {
            cell
        } else {
            40e-9
        };
        // Centred windows mirror the table: about a quarter (2D) or half (1D) is evaluated.
        let mirrored = if two_d { 0.25 } else { 0.5 };
        match self.method {
            PropagationMethod::Direct => {
                let pairs: f64 = self
                    .axes
                    .iter()
                    .map(|a| (a.input.len() * a.output.len()) as f64)
                    .product();
                table * mirrored * per_entry + pairs * 4e-9
            }
            PropagationMethod::Fft => table * mirrored * per_entry + 3.0 * fft,
            _ => padded * mirrored * 40e-9 + 2.0 * fft,
        }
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
        writeln!(f, "  predicted error {}", self.predicted)?;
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
