//! Wiring between parsed parameters and `nlos-core`: builds grids, kernel and plan, runs the
//! propagator in the requested precision, and times it. No numerics of its own; every parameter
//! error comes from the library, with the command-line flag it belongs to added as context.

use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use nlos_gpu::{Gpu, GpuPropagator};
use serde::Serialize;

use crate::args::BackendArg;
use ndarray::{Array1, Array2, ArrayD, ArrayViewD, Ix1, Ix2};
use nlos_core::math::finite::{check_finite1, check_finite2};
use nlos_core::{
    Complex64, Direction, Grid1, Grid2, Kernel, KernelKind, NlosError, Plan, Precision, Propagate,
    PropagationMethod, PropagationOptions, Propagator,
};

/// An input field of rank 1 or 2, in f64 (the file's dtype widened).
#[derive(Debug, Clone, PartialEq)]
pub enum Field {
    /// Shape `(n,)`.
    D1(Array1<Complex64>),
    /// Shape `(ny, nx)`, x along the last axis.
    D2(Array2<Complex64>),
}

/// Sets what the field's samples stand for: `asked`, or from the field's spectrum (samples when
/// its energy above half the Nyquist frequency is at most the tolerance squared, else cells); the
/// spectrum also goes to the planner. Returns the report of the choice.
pub fn field_model(
    spec: &mut Spec,
    field: &Field,
    asked: crate::args::FieldModelArg,
) -> Result<crate::report::FieldModelReport> {
    use nlos_core::{ErrorReference, FieldSpectrum};
    let t = Instant::now();
    let spectrum = match field {
        Field::D1(a) => FieldSpectrum::of_1d(a.view()),
        Field::D2(a) => FieldSpectrum::of_2d(a.view()),
    };
    let tolerance = spec.options.target()?;
    let (reference, reason) = match asked.reference() {
        Some(r) => (r, "requested"),
        None if spectrum.reference(tolerance) == ErrorReference::Samples => (
            ErrorReference::Samples,
            "auto: the input's energy above half the Nyquist frequency is at most the \
             tolerance squared (the samples resolve it)",
        ),
        None => (
            ErrorReference::Cells,
            "auto: the input's energy above half the Nyquist frequency exceeds the tolerance \
             squared (edges the samples do not resolve)",
        ),
    };
    spec.options = spec
        .options
        .with_reference(reference)
        .with_field(Some(spectrum));
    let requested = match asked {
        crate::args::FieldModelArg::Auto => "auto",
        crate::args::FieldModelArg::Cells => "cells",
        crate::args::FieldModelArg::Samples => "samples",
    };
    Ok(crate::report::FieldModelReport {
        requested,
        used: reference.name(),
        reason,
        tail_fraction: crate::report::finite(spectrum.tail_fraction),
        bandwidth_over_nyquist: spectrum.bandwidth[..field.dims()]
            .iter()
            .map(|&b| crate::report::finite(b))
            .collect(),
        time_s: t.elapsed().as_secs_f64(),
    })
}

/// An NPY error as a plain message. `NpyError::Io` both prints its `io::Error` and returns it
/// as `source()`, so `{:#}` would print the OS message twice; its `Display` already says it all.
pub fn npy_error(e: nlos_cli::io::npy::NpyError) -> anyhow::Error {
    anyhow::Error::msg(e.to_string())
}

/// `(2, 3)` / `(4,)` / `()`, as NumPy prints shapes.
pub fn shape_repr(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", dims.join(", "))
        }
    }
}

impl Field {
    /// Accepts rank 1 and 2 with at least one sample along every axis.
    pub fn from_dyn(a: ArrayD<Complex64>) -> Result<Self> {
        let shape = a.shape().to_vec();
        let field = match a.ndim() {
            1 => Self::D1(a.into_dimensionality::<Ix1>()?),
            2 => Self::D2(a.into_dimensionality::<Ix2>()?),
            r => bail!(
                "the field has rank {r} (shape {}); accepted: rank 1, shape (n,), or rank 2, \
                 shape (ny, nx) with x along the last axis",
                shape_repr(&shape)
            ),
        };
        if shape.contains(&0) {
            return Err(NlosError::Empty {
                what: "input field",
            })
            .with_context(|| format!("the field has shape {}", shape_repr(&shape)));
        }
        Ok(field)
    }

    /// Shape in array order.
    pub fn shape(&self) -> Vec<usize> {
        match self {
            Self::D1(a) => a.shape().to_vec(),
            Self::D2(a) => a.shape().to_vec(),
        }
    }

    /// The samples as a dynamic-rank view.
    pub fn view_dyn(&self) -> ArrayViewD<'_, Complex64> {
        match self {
            Self::D1(a) => a.view().into_dyn(),
            Self::D2(a) => a.view().into_dyn(),
        }
    }

    /// 1 or 2.
    pub fn dims(&self) -> usize {
        match self {
            Self::D1(_) => 1,
            Self::D2(_) => 2,
        }
    }

    /// The library's finiteness check (names the first bad sample and its index).
    pub fn check_finite(&self) -> Result<(), NlosError> {
        match self {
            Self::D1(a) => check_finite1("input field", a.view()),
            Self::D2(a) => check_finite2("input field", a.view()),
        }
    }
}

/// Everything a propagation needs besides the field; lengths in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spec {
    /// Kernel kind.
    pub kernel: KernelKind,
    /// Forward or backward.
    pub direction: Direction,
    /// Wavelength (m).
    pub wavelength: f64,
    /// Plane distance (m).
    pub z: f64,
    /// Spacing along x (m).
    pub dx: f64,
    /// Spacing along y (m), 2D only; `None`: same as `dx`.
    pub dy: Option<f64>,
    /// Method, sampling, precision, strictness.
    pub options: PropagationOptions,
    /// Output size along every axis; `None`: the input's.
    pub out_n: Option<usize>,
    /// Output size along x (overrides `out_n`).
    pub out_nx: Option<usize>,
    /// Output size along y (overrides `out_n`), 2D only.
    pub out_ny: Option<usize>,
    /// Output window centre along x (m).
    pub out_center_x: f64,
    /// Output window centre along y (m), 2D only; `None`: 0.
    pub out_center_y: Option<f64>,
}

/// `"invalid --flag"` as context of a library error.
fn flag(name: &str) -> String {
    format!("invalid {name}")
}

impl Spec {
    /// Spacing along y (m).
    pub fn dy(&self) -> f64 {
        self.dy.unwrap_or(self.dx)
    }

    /// The kernel, with the flag of a bad parameter named.
    pub fn kernel(&self) -> Result<Kernel> {
        Kernel::new(self.kernel, self.wavelength, self.z, self.direction).map_err(|e| {
            let name = match &e {
                NlosError::InvalidParameter { name, .. } if name.starts_with("wavelength") => {
                    flag("--wavelength")
                }
                NlosError::InvalidParameter { name, .. } if name.starts_with("z ") => flag("--z"),
                _ => "invalid kernel parameters".to_string(),
            };
            anyhow::Error::new(e).context(name)
        })
    }

    /// Checks every parameter that does not depend on the field (before reading it).
    pub fn validate(&self) -> Result<()> {
        self.options.target().context(flag("--tolerance"))?;
        Grid1::centered(1, self.dx).context(flag("--dx"))?;
        if let Some(dy) = self.dy {
            Grid1::centered(1, dy).context(flag("--dy"))?;
        }
        self.kernel()?;
        Grid1::new(1, self.dx, self.out_center_x).context(flag("--out-center"))?;
        if let Some(cy) = self.out_center_y {
            Grid1::new(1, self.dy(), cy).context(flag("--out-center-y"))?;
        }
        Ok(())
    }

    /// Rejects 2D-only parameters for a 1D field.
    pub fn check_dims(&self, dims: usize) -> Result<()> {
        if dims == 1 {
            let given: Vec<&str> = [
                ("--dy", self.dy.is_some()),
                ("--out-ny", self.out_ny.is_some()),
                ("--out-center-y", self.out_center_y.is_some()),
            ]
            .iter()
            .filter(|(_, g)| *g)
            .map(|(n, _)| *n)
            .collect();
            if !given.is_empty() {
                bail!(
                    "{} only applies to 2D input, and the input field is 1D",
                    given.join(", ")
                );
            }
        }
        Ok(())
    }

    /// Input and output grids along x.
    fn x_grids(&self, n: usize) -> Result<(Grid1, Grid1)> {
        let input = Grid1::centered(n, self.dx).context(flag("--dx"))?;
        let n_out = self.out_nx.or(self.out_n).unwrap_or(n);
        let output = input
            .window(n_out, self.out_center_x)
            .context("invalid output window along x (--out-n, --out-nx, --out-center)")?;
        Ok((input, output))
    }

    /// Input and output grids along y.
    fn y_grids(&self, n: usize) -> Result<(Grid1, Grid1)> {
        let input = Grid1::centered(n, self.dy()).context(flag("--dy"))?;
        let n_out = self.out_ny.or(self.out_n).unwrap_or(n);
        let output = input
            .window(n_out, self.out_center_y.unwrap_or(0.0))
            .context("invalid output window along y (--out-n, --out-ny, --out-center-y)")?;
        Ok((input, output))
    }

    /// Output shape for an input of `shape`.
    fn output_shape(&self, shape: &[usize]) -> Vec<usize> {
        match shape {
            [nx] => vec![self.out_nx.or(self.out_n).unwrap_or(*nx)],
            [ny, nx] => vec![
                self.out_ny.or(self.out_n).unwrap_or(*ny),
                self.out_nx.or(self.out_n).unwrap_or(*nx),
            ],
            _ => shape.to_vec(),
        }
    }
}

/// Bytes of memory this machine has, if known (Linux: `MemTotal` of `/proc/meminfo`).
fn memory_total_bytes() -> Option<u128> {
    crate::commands::transient::total_ram_bytes().map(u128::from)
}

/// Refuses work whose memory estimate (bytes; may be infinite) exceeds the machine's memory,
/// rather than aborting on a failed allocation.
fn check_memory(needed: f64) -> Result<()> {
    if let Some(limit) = memory_total_bytes()
        && (needed.is_nan() || needed > limit as f64)
    {
        // `as` saturates: an infinite estimate reads as u64::MAX.
        return Err(NlosError::TooLarge {
            what: "the propagation (plan, input and output)",
            needed_bytes: needed as u64,
            limit_bytes: u64::try_from(limit).unwrap_or(u64::MAX),
        })
        .context(
            "output window too large or too far from the input (see --out-n, --out-nx, --out-ny, \
             --out-center, --out-center-y)",
        );
    }
    Ok(())
}

fn product(v: &[usize]) -> f64 {
    v.iter().map(|&n| n as f64).product()
}

/// A plan ready to run, with the time it took and the warnings to show.
#[derive(Debug, Clone)]
pub struct Planned {
    /// The plan.
    pub plan: Plan,
    /// Time of `Plan::new_*`.
    pub plan_time: Duration,
    /// Plan warnings and notes of the command line, as text without the `warning: ` prefix.
    pub warnings: Vec<String>,
}

impl Planned {
    /// Plans the propagation of a field of `field`'s shape.
    pub fn new(spec: &Spec, field: &Field) -> Result<Self> {
        let kernel = spec.kernel()?;
        let shape = field.shape();
        let out_shape = spec.output_shape(&shape);
        // Before planning (which allocates per axis): kernel offsets and masks are
        // O(N_in + N_out) per axis, the output O(Π N_out). The spectral methods pad to twice the
        // span of both windows, so a far-off output window costs memory too.
        let centers = match shape.len() {
            1 => vec![spec.out_center_x],
            _ => vec![spec.out_center_y.unwrap_or(0.0), spec.out_center_x],
        };
        let spacings = match shape.len() {
            1 => vec![spec.dx],
            _ => vec![spec.dy(), spec.dx],
        };
        let axes: f64 = shape
            .iter()
            .zip(&out_shape)
            .map(|(&a, &b)| a as f64 + b as f64)
            .sum();
        let mut needed = 64.0 * axes + 32.0 * product(&out_shape);
        if matches!(
            spec.options.method,
            PropagationMethod::Asm | PropagationMethod::FresnelTf
        ) {
            let padded: f64 = (0..shape.len())
                .map(|i| {
                    let span = (centers[i] / spacings[i]).abs() + (shape[i] + out_shape[i]) as f64;
                    2.0 * (span + 2.0)
                })
                .product();
            needed += 64.0 * padded;
        }
        check_memory(needed)?;

        let t0 = Instant::now();
        let plan = match field {
            Field::D1(_) => {
                let (gi, go) = spec.x_grids(shape[0])?;
                Plan::new_1d(gi, go, kernel, spec.options)
            }
            Field::D2(_) => {
                let (yi, yo) = spec.y_grids(shape[0])?;
                let (xi, xo) = spec.x_grids(shape[1])?;
                Plan::new_2d(Grid2::new(xi, yi), Grid2::new(xo, yo), kernel, spec.options)
            }
        }
        .context("cannot plan the propagation")?;
        let plan_time = t0.elapsed();

        let elem = match plan.precision() {
            Precision::F64 => 16.0,
            Precision::F32 => 8.0,
        };
        check_memory(
            plan.memory_bytes() as f64
                + (16.0 + elem) * (product(&shape) + product(&plan.output_shape())),
        )?;

        let mut warnings: Vec<String> = plan
            .diagnostics()
            .warnings
            .iter()
            .map(ToString::to_string)
            .collect();
        let requested = spec.options.sampling;
        if matches!(
            plan.method(),
            PropagationMethod::Asm | PropagationMethod::FresnelTf
        ) && requested != nlos_core::Sampling::Auto
        {
            warnings.push(format!(
                "--sampling {} has no effect with method {}: it uses the analytic transfer \
                 function, not kernel samples",
                requested.name(),
                plan.method().name()
            ));
        }
        Ok(Self {
            plan,
            plan_time,
            warnings,
        })
    }
}

/// A finished propagation.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The plan that ran.
    pub plan: Plan,
    /// The output field, widened to f64, of the plan's output shape.
    pub output: ArrayD<Complex64>,
    /// Warnings (see [`Planned::warnings`]).
    pub warnings: Vec<String>,
    /// `Plan::new_*`.
    pub plan_time: Duration,
    /// `Propagator::new` (kernel spectrum, FFT plans).
    pub build_time: Duration,
    /// `Propagator::propagate_*` (for f32 plans including the narrowing of the f64 field and
    /// the widening of the result).
    pub propagate_time: Duration,
    /// The backend that ran it.
    pub backend: BackendReport,
}

impl Outcome {
    /// Planning and set-up: `Plan::new_*` and `Propagator::new`.
    pub fn setup_time(&self) -> Duration {
        self.plan_time + self.build_time
    }

    /// Planning, set-up and propagation (no I/O, no casts).
    pub fn wall_time(&self) -> Duration {
        self.setup_time() + self.propagate_time
    }
}

/// The adapter of a GPU run, as the JSON reports name it.
#[derive(Debug, Clone, Serialize)]
pub struct AdapterReport {
    /// The adapter's name.
    pub name: String,
    /// `discrete`, `integrated`, `virtual`, `cpu` (a software driver such as lavapipe), `other`.
    pub device_type: &'static str,
    /// The graphics API (`vulkan`, `metal`, `dx12`).
    pub api: &'static str,
    /// The driver and its version, as the driver reports them.
    pub driver: String,
}

impl From<&nlos_gpu::AdapterSummary> for AdapterReport {
    fn from(a: &nlos_gpu::AdapterSummary) -> Self {
        Self {
            name: a.name.clone(),
            device_type: a.device_type,
            api: a.backend,
            driver: a.driver.clone(),
        }
    }
}

/// Which backend ran a propagation and why (the JSON report's `backend`).
#[derive(Debug, Clone, Serialize)]
pub struct BackendReport {
    /// `--backend`: `cpu`, `gpu` or `auto`.
    pub requested: &'static str,
    /// `cpu` or `gpu`.
    pub used: &'static str,
    /// Why.
    pub reason: String,
    /// The GPU adapter, when the GPU ran.
    pub adapter: Option<AdapterReport>,
}

impl BackendReport {
    /// The report of a CPU run, `requested` by `--backend`, for `reason`.
    pub fn cpu(requested: BackendArg, reason: String) -> Self {
        Self {
            requested: requested.name(),
            used: "cpu",
            reason,
            adapter: None,
        }
    }
}

/// Why the GPU does not run `plan`, if it does not.
fn gpu_refusal(plan: &Plan) -> Option<&'static str> {
    if plan.precision() != Precision::F32 {
        Some(
            "the plan's precision is f64 and the GPU computes in f32 (--precision f32 runs it there)",
        )
    } else if plan.method() == PropagationMethod::Direct {
        Some("the direct method runs on the CPU only (the GPU runs fft, asm and fresnel-tf)")
    } else {
        None
    }
}

/// A propagator of the chosen backend, built, with its report.
enum Built {
    Cpu(Propagator),
    Gpu(GpuPropagator),
}

/// What `--backend` chose: the GPU to build on, or the CPU with the reason.
pub enum Choice {
    /// Build on this GPU.
    Gpu(Gpu),
    /// Run on the CPU, for this reason.
    Cpu(String),
}

/// The backend `requested` selects for a job the GPU would refuse for `refusal` (if any):
/// `cpu` is the CPU; `gpu` is the adapter wgpu finds or an error (exit 2) when there is none or
/// the job is refused; `auto` is a hardware adapter when one is found and the job is not
/// refused, else the CPU with the reason. A software adapter (lavapipe, device type `cpu`) is
/// never chosen by `auto`: it emulates a GPU on the CPU and is slower than the CPU backend
/// (README: 123 ms against 2.1 ms for a 256² RSD plane); `--backend gpu` still runs there.
pub fn choose(requested: BackendArg, refusal: Option<&str>) -> Result<Choice> {
    if requested == BackendArg::Cpu {
        return Ok(Choice::Cpu("--backend cpu".to_string()));
    }
    if let Some(why) = refusal {
        if requested == BackendArg::Gpu {
            bail!("--backend gpu: {why}");
        }
        return Ok(Choice::Cpu(why.to_string()));
    }
    if requested == BackendArg::Auto {
        // The adapter's kind first: no device is opened for one auto would not use.
        match nlos_gpu::preferred_adapter_summary() {
            Err(e) => return Ok(Choice::Cpu(e.to_string())),
            Ok(a) if a.device_type == "cpu" => {
                return Ok(Choice::Cpu(format!(
                    "the adapter found, {}, is a software one that emulates a GPU on the CPU \
                     and is slower than the CPU backend (--backend gpu runs there)",
                    a.name
                )));
            }
            Ok(_) => {}
        }
    }
    match Gpu::new() {
        Ok(g) => Ok(Choice::Gpu(g)),
        Err(e) if requested == BackendArg::Auto => Ok(Choice::Cpu(e.to_string())),
        Err(e) => Err(e).context("--backend gpu"),
    }
}

impl BackendReport {
    /// The report of a GPU run on `gpu`, `requested` by `--backend`.
    pub fn gpu(requested: BackendArg, gpu: &Gpu) -> Self {
        Self {
            requested: requested.name(),
            used: "gpu",
            reason: if requested == BackendArg::Gpu {
                "--backend gpu".to_string()
            } else {
                "a GPU adapter was found and it runs this job".to_string()
            },
            adapter: Some(AdapterReport::from(gpu.adapter())),
        }
    }
}

/// Builds the propagator of the backend `requested` selects for `plan` ([`choose`]); a plan the
/// GPU refuses fails under `gpu` and falls back to the CPU under `auto`, which says why.
fn build(requested: BackendArg, plan: &Plan) -> Result<(Built, BackendReport)> {
    let cpu = |reason: String| -> Result<(Built, BackendReport)> {
        let p = Propagator::new(plan).context("cannot set up the propagator")?;
        Ok((Built::Cpu(p), BackendReport::cpu(requested, reason)))
    };
    let gpu = match choose(requested, gpu_refusal(plan))? {
        Choice::Cpu(reason) => return cpu(reason),
        Choice::Gpu(g) => g,
    };
    match GpuPropagator::new(&gpu, plan) {
        Ok(p) => Ok((Built::Gpu(p), BackendReport::gpu(requested, &gpu))),
        Err(e) if requested == BackendArg::Auto => cpu(format!("the GPU refused the plan: {e}")),
        Err(e) => Err(e).context("--backend gpu"),
    }
}

/// Runs a planned propagation in the plan's precision on the backend `backend` selects.
pub fn execute(planned: Planned, field: &Field, backend: BackendArg) -> Result<Outcome> {
    let t0 = Instant::now();
    let (built, backend) = build(backend, &planned.plan)?;
    let build_time = t0.elapsed();
    // f64 data on every plan: an f32 plan narrows it itself, scaling a field far from magnitude
    // 1 by a power of two first (so 1e-300 does not underflow to zeros, nor 1e38 overflow), and
    // widens the result again.
    let (output, propagate_time) = match &built {
        Built::Cpu(p) => run_on(p, field),
        Built::Gpu(p) => run_on(p, field),
    }?;
    // Kernels and sums are in f64, whose range extreme scales of --dx, --wavelength and --z can
    // overflow: a NaN output is an error, never a silent result.
    let finite = match output.ndim() {
        1 => output
            .view()
            .into_dimensionality::<Ix1>()
            .map(|v| check_finite1("output field", v))
            .unwrap_or(Ok(())),
        _ => output
            .view()
            .into_dimensionality::<Ix2>()
            .map(|v| check_finite2("output field", v))
            .unwrap_or(Ok(())),
    };
    finite.context(
        "numerical overflow in the propagation: the scales of --dx, --dy, --wavelength and --z \
         are outside what floating point represents here",
    )?;
    Ok(Outcome {
        plan: planned.plan,
        output,
        warnings: planned.warnings,
        plan_time: planned.plan_time,
        build_time,
        propagate_time,
        backend,
    })
}

/// Propagates the f64 field on `p` (an f32 plan narrows it, with its power-of-two scaling, and
/// widens the result: inside the timed call).
fn run_on<P: Propagate>(p: &P, field: &Field) -> Result<(ArrayD<Complex64>, Duration)>
where
    P::Error: Send + Sync + 'static,
{
    let t = Instant::now();
    Ok(match field {
        Field::D1(a) => {
            let y = p.propagate_1d(a.view()).context("propagation failed")?;
            (y.into_dyn(), t.elapsed())
        }
        Field::D2(a) => {
            let y = p.propagate_2d(a.view()).context("propagation failed")?;
            (y.into_dyn(), t.elapsed())
        }
    })
}

/// The space-domain reference for a 1D WDF-domain propagation on `grid` → `grid`: the FFT
/// convolution of the point-sampled kernel, except for Fresnel, whose kernel's local frequency
/// `x/(λz)` grows without bound (its samples alias on wide windows), so it uses the Fresnel
/// transfer function. Returns the propagated field and the plan's sampling warnings.
pub fn reference_1d(
    kernel: &Kernel,
    grid: &Grid1,
    signal: ndarray::ArrayView1<Complex64>,
) -> Result<(Array1<Complex64>, Vec<String>)> {
    let method = if kernel.kind() == KernelKind::Fresnel {
        PropagationMethod::FresnelTf
    } else {
        PropagationMethod::Fft
    };
    // The signal's spectrum sharpens the plan's predicted error (and so its warnings).
    let options = PropagationOptions::default()
        .with_method(method)
        .with_sampling(nlos_core::Sampling::Point)
        .with_field(Some(nlos_core::FieldSpectrum::of_1d(signal)));
    let plan = Plan::new_1d(*grid, *grid, *kernel, options)?;
    let warnings = plan
        .diagnostics()
        .warnings
        .iter()
        .map(ToString::to_string)
        .collect();
    let out = Propagator::new(&plan)?.propagate_1d(signal)?;
    Ok((out, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::IxDyn;

    fn spec() -> Spec {
        Spec {
            kernel: KernelKind::Rsd,
            direction: Direction::Forward,
            wavelength: 1e-6,
            z: 1e-3,
            dx: 1e-6,
            dy: None,
            options: PropagationOptions::default(),
            out_n: None,
            out_nx: None,
            out_ny: None,
            out_center_x: 0.0,
            out_center_y: None,
        }
    }

    #[test]
    fn parameter_errors_name_the_flag() {
        let e = Spec {
            wavelength: -1.0,
            ..spec()
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            format!("{e:#}"),
            "invalid --wavelength: invalid wavelength (m) = -1: valid range is finite and > 0"
        );
        let e = Spec { z: 0.0, ..spec() }.validate().unwrap_err();
        assert!(
            format!("{e:#}").starts_with("invalid --z: invalid z (m) = 0"),
            "{e:#}"
        );
        let e = Spec { dx: -1.0, ..spec() }.validate().unwrap_err();
        assert!(format!("{e:#}").starts_with("invalid --dx: "), "{e:#}");
        let e = Spec {
            dy: Some(f64::NAN),
            ..spec()
        }
        .validate()
        .unwrap_err();
        assert!(format!("{e:#}").starts_with("invalid --dy: "), "{e:#}");
        let e = Spec {
            out_center_x: f64::INFINITY,
            ..spec()
        }
        .validate()
        .unwrap_err();
        assert!(
            format!("{e:#}").starts_with("invalid --out-center: "),
            "{e:#}"
        );
    }

    #[test]
    fn rank_and_emptiness() {
        let e = Field::from_dyn(ArrayD::zeros(IxDyn(&[2, 3, 4]))).unwrap_err();
        assert!(
            format!("{e:#}").contains("rank 3 (shape (2, 3, 4))"),
            "{e:#}"
        );
        let e = Field::from_dyn(ArrayD::zeros(IxDyn(&[]))).unwrap_err();
        assert!(format!("{e:#}").contains("rank 0 (shape ())"), "{e:#}");
        let e = Field::from_dyn(ArrayD::zeros(IxDyn(&[0, 4]))).unwrap_err();
        assert!(format!("{e:#}").contains("shape (0, 4)"), "{e:#}");
        assert!(format!("{e:#}").contains("empty"), "{e:#}");
        assert_eq!(
            Field::from_dyn(ArrayD::zeros(IxDyn(&[3, 5])))
                .unwrap()
                .shape(),
            vec![3, 5]
        );
    }

    #[test]
    fn two_d_flags_on_1d_input() {
        let s = Spec {
            dy: Some(1e-6),
            out_center_y: Some(0.0),
            ..spec()
        };
        let e = s.check_dims(1).unwrap_err();
        assert!(format!("{e}").contains("--dy, --out-center-y"), "{e}");
        assert!(s.check_dims(2).is_ok());
    }

    #[test]
    fn output_window_sizes() {
        let s = Spec {
            out_n: Some(8),
            out_nx: Some(5),
            ..spec()
        };
        assert_eq!(s.output_shape(&[3, 4]), vec![8, 5]);
        assert_eq!(s.output_shape(&[3]), vec![5]);
        assert_eq!(spec().output_shape(&[3, 4]), vec![3, 4]);
    }

    #[test]
    fn absurd_output_windows_are_refused_not_aborted() {
        if memory_total_bytes().is_none() {
            return;
        }
        let s = Spec {
            out_n: Some(1 << 40),
            ..spec()
        };
        let f = Field::D2(Array2::zeros((2, 2)));
        let e = Planned::new(&s, &f).unwrap_err();
        assert!(format!("{e:#}").contains("too large"), "{e:#}");
        // A far-off window with the angular spectrum would need a huge padded grid.
        for c in [1e300, 1e12] {
            let mut s = Spec {
                out_center_x: c,
                ..spec()
            };
            s.options.method = PropagationMethod::Asm;
            let e = Planned::new(&s, &f).unwrap_err();
            assert!(format!("{e:#}").contains("too far"), "{e:#}");
            // The FFT method does not pad by the offset; 1e300 m is outside the library's
            // length range for every method.
            s.options.method = PropagationMethod::Fft;
            assert_eq!(Planned::new(&s, &f).is_ok(), c < 1e60, "{c}");
        }
    }

    #[test]
    fn f32_matches_f64() {
        let f = Field::D1(Array1::from_shape_fn(16, |i| {
            Complex64::new((i as f64 * 0.3).sin(), (i as f64 * 0.7).cos())
        }));
        let mut s = spec();
        let a = execute(Planned::new(&s, &f).unwrap(), &f, BackendArg::Cpu).unwrap();
        s.options.precision = Precision::F32;
        let b = execute(Planned::new(&s, &f).unwrap(), &f, BackendArg::Cpu).unwrap();
        let num: f64 = a
            .output
            .iter()
            .zip(b.output.iter())
            .map(|(x, y)| (x - y).norm_sqr())
            .sum();
        let den: f64 = a.output.iter().map(|x| x.norm_sqr()).sum();
        assert!((num / den).sqrt() < 1e-5);
    }
}
