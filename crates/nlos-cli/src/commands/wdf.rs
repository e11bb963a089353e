//! `nlos wdf`: NPY signal in, its Wigner distribution function out (float64 NPY), optional JSON
//! report with the marginal checks. The numerics are `nlos_core::wigner::wdf1d`'s; this module selects the
//! line, checks the flags and input, and measures how well the marginals hold.

use std::f64::consts::TAU;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use ndarray::{Array1, ArrayView1, Ix1, Ix2};
use nlos_cli::io::npy::{self, NpyDtype};
use nlos_core::math::finite::{check_finite1, check_finite2};
use nlos_core::metrics::rel_l2;
use nlos_core::propagation::plan::DEFAULT_TOLERANCE;
use nlos_core::wigner::error::shear_predicted_error;
use nlos_core::wigner::ops::{ShearReport, fresnel_shear_report, rsd_propagate_wdf};
use nlos_core::wigner::wdf1d::{Wdf, WdfOptions, analytic_signal, wdf};
use nlos_core::{Complex64, Direction, Grid1, Kernel, KernelKind, NlosError};
use serde::Serialize;

use crate::args::{WdfArgs, WdfPropagateArg};
use crate::commands::wdf_choice::{self, WdfCandidate, WdfPredictedReport};
use crate::engine::{npy_error, reference_1d, shape_repr};
use crate::figures::{self, MapStyle};
use crate::report::{check_output, check_outputs, ensure_finite_f64, finite, write_json};
use crate::term;

/// Above this many `n·n_nu` terms the direct x-marginal reference `F(ν_q)` is skipped.
pub const MAX_DIRECT_SPECTRUM_TERMS: usize = 50_000_000;

/// The `--json` report of `nlos wdf`.
#[derive(Debug, Serialize)]
struct WdfReport {
    command: &'static str,
    version: &'static str,
    input: String,
    input_dtype: String,
    input_shape: Vec<usize>,
    output: String,
    /// `[n_x, n_nu]`.
    shape: [usize; 2],
    /// `x` (1D input or --row) or `y` (--col): the axis the line runs along.
    line_axis: &'static str,
    x0_m: Option<f64>,
    dx_m: Option<f64>,
    nx: usize,
    nu0_cycles_per_m: Option<f64>,
    dnu_cycles_per_m: Option<f64>,
    nnu: usize,
    alias_free: bool,
    lag_window: Option<usize>,
    analytic: bool,
    row: Option<usize>,
    col: Option<usize>,
    /// `--propagate`: what was propagated and how well it agrees with the spatial propagator.
    propagation: Option<PropagationReport>,
    /// The WDF computation alone (s), no I/O and no marginal checks.
    wall_time_s: f64,
    /// `‖Σ_q W Δν − |f|²‖ / ‖|f|²‖`.
    nu_marginal_rel_error: Option<f64>,
    /// `‖Σ_i W Δx − |F(ν_q)|²‖ / ‖|F|²‖`, `F(ν) = Δ Σ_n f[n] e^{−j2πν x_n}` summed directly;
    /// `null` when skipped (see `notes`).
    x_marginal_rel_error: Option<f64>,
    /// What the WDF's marginals are predicted to be off by (`wdf_choice`).
    predicted_error: WdfPredictedReport,
    /// `--tolerance`, when given.
    tolerance: Option<f64>,
    /// The WDFs considered.
    candidates: Vec<WdfCandidate>,
    notes: Vec<String>,
}

/// `nlos wdf --propagate` in the JSON report.
#[derive(Debug, Serialize)]
struct PropagationReport {
    /// `rsd` (paper Eq. 8) or `fresnel` (paper Eq. 9).
    kernel: &'static str,
    /// How the propagated WDF was computed.
    method: &'static str,
    z_m: f64,
    wavelength_m: f64,
    /// `‖Σ_q W_o Δν − |f_o|²‖ / ‖|f_o|²‖` with `f_o` from the space-domain propagator on the
    /// same x window (rsd: FFT convolution of the point-sampled kernel; fresnel: the Fresnel
    /// transfer function, whose samples do not alias): how well the WDF-domain result
    /// reproduces the propagated intensity.
    intensity_rel_error_vs_spatial: Option<f64>,
    /// Fresnel only: signed energy fraction that the shear moved out of the x window.
    escaped_energy_fraction: Option<f64>,
    /// Fresnel only: `Σ|W|` fraction that the shear moved out of the x window.
    escaped_abs_fraction: Option<f64>,
    /// Fresnel only: the largest shift `|λzν|` over the ν axis (m).
    max_shift_m: Option<f64>,
    /// Fresnel: bound on the relative L2 (Frobenius) error of the propagated WDF against the
    /// continuous WDF of the propagated field at its samples
    /// (`nlos_core::wigner::error::shear_predicted_error`); `null` with
    /// `predicted_error_unavailable` where none holds (and always for rsd).
    predicted_error: Option<f64>,
    predicted_error_unavailable: Option<String>,
    /// Fresnel: the share of `∫∫W²` at x-frequencies `≥ 1/(2Δ)`, which the rows alias.
    x_aliased_fraction: Option<f64>,
    /// Fresnel: `max |sin(π λzν/Δ)|` over the ν axis.
    shift_factor: Option<f64>,
    /// Sampling warnings of the spatial kernel on this grid.
    warnings: Vec<String>,
}

/// Why `nlos wdf --propagate rsd` has no predicted error (docs/accuracy.md §7).
pub(crate) const RSD_UNPREDICTED: &str = "the x-convolution of Eq. 8 loses digits to the cancellation of \
     the kernel WDF's interference terms (measured 1.6e-7 to 1.9e-6 against the spatial \
     propagator), which no estimate here bounds: intensity_rel_error_vs_spatial measures it";

/// The line the WDF is computed of, with where it came from.
struct Line {
    signal: Array1<Complex64>,
    spacing: f64,
    axis: &'static str,
}

/// Runs `nlos wdf`. Nothing is written unless the WDF was computed.
pub fn run(args: &WdfArgs) -> Result<()> {
    nlos_cli::io::atomic::note_input("the input", &args.input);
    let kernel = check_flags(args)?;
    let tolerance = crate::report::check_tolerance(args.tolerance)?;
    let input_name = args.input.display().to_string();
    let (data, dtype) = npy::read_complex(&args.input).map_err(npy_error)?;
    let input_shape = data.shape().to_vec();
    let real_input = matches!(dtype, NpyDtype::Float32 | NpyDtype::Float64);
    if args.analytic && !real_input {
        bail!(
            "{input_name}: --analytic needs a real input (float32 or float64), and the input \
             is {dtype}"
        );
    }
    let line = select_line(args, data).with_context(|| input_name.clone())?;
    let signal = if args.analytic {
        let re: Array1<f64> = line.signal.mapv(|c| c.re);
        analytic_signal(re.view())
    } else {
        line.signal
    };

    let grid = Grid1::centered(signal.len(), line.spacing).context(if line.axis == "y" {
        "invalid --dy"
    } else {
        "invalid --dx"
    })?;
    let choice =
        wdf_choice::choose(args, tolerance, signal.view(), &grid).map_err(|e| match e {
            NlosError::InvalidParameter { .. } => {
                anyhow::Error::new(e).context("invalid --lag-window")
            }
            e => anyhow::Error::new(e),
        })?;
    if args.explain {
        term::err(&wdf_choice::explain(&choice));
    }
    let opts = choice.options;
    let start = Instant::now();
    let (w_in, propagated, shear) =
        compute(signal.view(), &grid, &opts, kernel.as_ref(), &input_name)?;
    let wall_time_s = start.elapsed().as_secs_f64();
    // What is written: the propagated WDF with --propagate, else the input's.
    let w = propagated.as_ref().unwrap_or(&w_in);

    let (n_x, n_nu) = w.values.dim();
    ensure_finite_f64(
        if propagated.is_some() {
            "propagated WDF (WDF-domain propagation stage)"
        } else {
            "WDF (Wigner stage)"
        },
        &w.values.view().into_dyn(),
    )?;
    npy::write_f64(&args.output, &w.values.view().into_dyn()).map_err(npy_error)?;
    if let Some(png) = &args.png {
        figures::wdf_map(
            png,
            w,
            &png_title(kernel.as_ref(), &input_name),
            MapStyle::Signed,
        )?;
    }

    let mut notes = Vec::new();
    if let Some(w) = &choice.warning {
        if !args.quiet {
            term::warn(w);
        }
        notes.push(w.clone());
    }
    let propagation = match &kernel {
        Some(k) => {
            let p = propagation_report(k, w, signal.view(), &grid, &opts, shear)?;
            warn_propagation(args, &p, tolerance, &mut notes);
            Some(p)
        }
        None => None,
    };
    let (nu_err, x_err) = marginal_errors(&w_in, signal.view(), &grid, n_nu, &mut notes);
    if args.lag_window.is_some() {
        notes.push(
            "pseudo-WDF: the lag window smooths along ν, so the x-marginal is not exact".into(),
        );
    }
    if !args.quiet {
        let summary = Summary {
            input: &input_name,
            dtype,
            input_shape: &input_shape,
            samples: signal.len(),
            axis: line.axis,
            spacing: line.spacing,
            w,
            nu_err,
            x_err,
            wall_time_s,
            w_alias_free: opts.alias_free,
        };
        term::err(&summary.line(args));
    }
    if let Some(path) = &args.json {
        let report = WdfReport {
            command: "wdf",
            version: env!("CARGO_PKG_VERSION"),
            input: input_name,
            input_dtype: dtype.to_string(),
            input_shape,
            output: args.output.display().to_string(),
            shape: [n_x, n_nu],
            line_axis: line.axis,
            x0_m: finite(w.x0_m),
            dx_m: finite(w.dx_m),
            nx: n_x,
            nu0_cycles_per_m: finite(w.nu0_cycles_per_m),
            dnu_cycles_per_m: finite(w.dnu_cycles_per_m),
            nnu: n_nu,
            alias_free: opts.alias_free,
            lag_window: opts.lag_window,
            analytic: args.analytic,
            row: args.row,
            col: args.col,
            propagation,
            wall_time_s,
            nu_marginal_rel_error: finite(nu_err),
            x_marginal_rel_error: x_err.and_then(finite),
            predicted_error: WdfPredictedReport::from(&choice.predicted),
            tolerance,
            candidates: choice.candidates,
            notes,
        };
        write_json(path, &report)?;
    }
    Ok(())
}

/// Prints the propagation's warnings (unless `--quiet`) and notes that the marginal checks are
/// the input's.
fn warn_propagation(
    args: &WdfArgs,
    p: &PropagationReport,
    tolerance: Option<f64>,
    notes: &mut Vec<String>,
) {
    let tol = tolerance.unwrap_or(DEFAULT_TOLERANCE);
    let warning = match (p.predicted_error, &p.predicted_error_unavailable) {
        (Some(e), _) if e > tol => Some(format!(
            "the propagated WDF is predicted off by up to {e:.2e} (relative L2), above the \
             tolerance {tol:.1e}: {:.2e} of the input WDF's ∫∫W² lies at x-frequencies of \
             1/(2Δ) and above, which the rows alias and the shear moves with the wrong phase \
             (halve the spacing, or propagate the field and take its WDF)",
            p.x_aliased_fraction.unwrap_or(f64::NAN)
        )),
        (None, Some(why)) if p.kernel == "fresnel" => {
            Some(format!("the propagated WDF has no predicted error: {why}"))
        }
        _ => None,
    };
    if let Some(w) = warning {
        if !args.quiet {
            term::warn(&w);
        }
        notes.push(w);
    }
    if !args.quiet {
        for msg in &p.warnings {
            term::warn(msg);
        }
        if let Some(f) = p.escaped_abs_fraction.filter(|f| *f > SHEAR_ESCAPE_WARN) {
            term::warn(&format!(
                "the Fresnel shear moved {:.2}% of Σ|W| out of the x window: widen the window \
                 (zero-pad the input) so that the propagated field fits",
                f * 100.0
            ));
        }
    }
    notes.push(
        "the marginal checks below refer to the input signal's WDF; see propagation for the \
         propagated one"
            .into(),
    );
}

/// What the one-line summary of `nlos wdf` reports.
struct Summary<'a> {
    input: &'a str,
    dtype: NpyDtype,
    input_shape: &'a [usize],
    samples: usize,
    axis: &'static str,
    spacing: f64,
    w: &'a Wdf,
    nu_err: f64,
    x_err: Option<f64>,
    wall_time_s: f64,
    w_alias_free: bool,
}

impl Summary<'_> {
    fn line(&self, args: &WdfArgs) -> String {
        let fmt_err =
            |e: Option<f64>| e.map_or_else(|| "skipped".to_string(), |v| format!("{v:.2e}"));
        let what = match (args.row, args.col) {
            (Some(i), _) => format!("row {i} of "),
            (_, Some(j)) => format!("column {j} of "),
            _ => String::new(),
        };
        let (n_x, n_nu) = self.w.values.dim();
        format!(
            "{} -> {}: WDF of {what}{} {} ({} samples along {}, spacing {:e} m), {}{}{}; shape \
             {}, ν in [{:e}, {:e}] cycles/m; marginal errors ν {}, x {}; {:.3} ms.",
            self.input,
            args.output.display(),
            self.dtype,
            shape_repr(self.input_shape),
            self.samples,
            self.axis,
            self.spacing,
            if self.w_alias_free {
                "alias-free"
            } else {
                "plain"
            },
            args.lag_window
                .map_or_else(String::new, |l| format!(", lag window {l}")),
            if args.analytic {
                ", analytic signal"
            } else {
                ""
            },
            shape_repr(&[n_x, n_nu]),
            self.w.nu0_cycles_per_m,
            self.w.nu(n_nu.saturating_sub(1)),
            fmt_err(finite(self.nu_err)),
            fmt_err(self.x_err.and_then(finite)),
            self.wall_time_s * 1e3,
        )
    }
}

/// The flags that need no file, checked first (a bad flag should not wait for a large file to
/// load), and the outputs; returns the propagation kernel of `--propagate`.
fn check_flags(args: &WdfArgs) -> Result<Option<Kernel>> {
    Grid1::centered(1, args.dx).context("invalid --dx")?;
    if let Some(dy) = args.dy {
        if args.col.is_none() {
            bail!("--dy only applies with --col (the line along y)");
        }
        Grid1::centered(1, dy).context("invalid --dy")?;
    }
    let kernel = propagation_kernel(args)?;
    check_output("--output", &args.output)?;
    check_outputs(&[
        ("--json", args.json.as_deref()),
        ("--png", args.png.as_deref()),
    ])?;
    Ok(kernel)
}

/// The input's WDF and, with a kernel, the propagated WDF (Fresnel shear, Eq. 9, with its
/// report; or the RSD by Eq. 8).
fn compute(
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
    opts: &WdfOptions,
    kernel: Option<&Kernel>,
    input_name: &str,
) -> Result<(Wdf, Option<Wdf>, Option<ShearReport>)> {
    let lag_context = |e: NlosError| match e {
        NlosError::InvalidParameter { .. } => anyhow::Error::new(e).context("invalid --lag-window"),
        e => anyhow::Error::new(e),
    };
    let w_in = wdf(signal, grid, opts)
        .map_err(lag_context)
        .with_context(|| format!("{input_name}: cannot compute the WDF"))?;
    let Some(kernel) = kernel else {
        return Ok((w_in, None, None));
    };
    if kernel.kind() == KernelKind::Fresnel {
        let (o, r) = fresnel_shear_report(&w_in, kernel.wavelength(), kernel.z())?;
        return Ok((w_in, Some(o), Some(r)));
    }
    let o = rsd_propagate_wdf(signal, grid, kernel.wavelength(), kernel.z(), opts)
        .map_err(lag_context)
        .with_context(|| format!("{input_name}: cannot propagate the WDF"))?;
    Ok((w_in, Some(o), None))
}

/// The title of `--png`.
fn png_title(kernel: Option<&Kernel>, input_name: &str) -> String {
    match kernel {
        Some(k) => format!(
            "WDF after {} propagation, z = {} m, lambda = {} m",
            if k.kind() == KernelKind::Fresnel {
                "Fresnel"
            } else {
                "RSD"
            },
            k.z(),
            k.wavelength()
        ),
        None => format!("WDF of {input_name}"),
    }
}

/// The marginal checks of the input's WDF (Eq. 10): the ν marginal against `|f|²`, the x
/// marginal against the direct spectrum (skipped, with a note, when its `n · n_nu` terms are
/// too many; `n_nu` of the WDF written).
fn marginal_errors(
    w_in: &Wdf,
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
    n_nu: usize,
    notes: &mut Vec<String>,
) -> (f64, Option<f64>) {
    let nu_err = nu_marginal_rel_error(w_in, signal);
    let x_err = if signal.len().saturating_mul(n_nu) > MAX_DIRECT_SPECTRUM_TERMS {
        notes.push(format!(
            "x_marginal_rel_error skipped: the direct spectrum takes n·n_nu = {} terms, above {}",
            signal.len().saturating_mul(n_nu),
            MAX_DIRECT_SPECTRUM_TERMS
        ));
        None
    } else {
        Some(x_marginal_rel_error(w_in, signal, grid))
    };
    (nu_err, x_err)
}

/// Above this escaped `Σ|W|` fraction the Fresnel shear warns that the window is too small.
const SHEAR_ESCAPE_WARN: f64 = 1e-3;

/// The forward kernel of `--propagate`, validated before the input is read.
fn propagation_kernel(args: &WdfArgs) -> Result<Option<Kernel>> {
    let Some(kind) = args.propagate else {
        return Ok(None);
    };
    // clap makes --z and --wavelength required with --propagate.
    let (Some(z), Some(wavelength)) = (args.z, args.wavelength) else {
        bail!("--propagate needs --z and --wavelength");
    };
    let kind = match kind {
        WdfPropagateArg::Rsd => KernelKind::Rsd,
        WdfPropagateArg::Fresnel => KernelKind::Fresnel,
    };
    let k = Kernel::new(kind, wavelength, z, Direction::Forward).map_err(|e| {
        let flag = match &e {
            NlosError::InvalidParameter { name, .. } if name.starts_with('z') => "invalid --z",
            _ => "invalid --wavelength",
        };
        anyhow::Error::new(e).context(flag)
    })?;
    Ok(Some(k))
}

/// Compares the propagated WDF's ν-marginal with `|f ⊛ h|²` from the spatial propagator.
fn propagation_report(
    kernel: &Kernel,
    w: &Wdf,
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
    opts: &WdfOptions,
    shear: Option<nlos_core::wigner::ops::ShearReport>,
) -> Result<PropagationReport> {
    let (out, warnings) = reference_1d(kernel, grid, signal)?;
    let marginal = w.nu_marginal();
    let err = rel_l2(marginal.iter().copied(), out.iter().map(|c| c.norm_sqr()));
    let fresnel = kernel.kind() == KernelKind::Fresnel;
    let predicted = if fresnel {
        Some(shear_predicted_error(
            signal,
            grid,
            opts,
            kernel.wavelength(),
            kernel.z(),
            w,
        )?)
    } else {
        None
    };
    Ok(PropagationReport {
        kernel: if fresnel { "fresnel" } else { "rsd" },
        method: if fresnel {
            "shear x - lambda z nu of the input WDF, Fourier shift per nu column (paper Eq. 9)"
        } else {
            "x-convolution of the zero-padded signal's WDF with the point-sampled kernel's WDF \
             (paper Eq. 8)"
        },
        z_m: kernel.z(),
        wavelength_m: kernel.wavelength(),
        intensity_rel_error_vs_spatial: finite(err),
        escaped_energy_fraction: shear.map(|r| r.escaped_energy_fraction),
        escaped_abs_fraction: shear.map(|r| r.escaped_abs_fraction),
        max_shift_m: shear.map(|r| r.max_shift_m),
        predicted_error: predicted
            .as_ref()
            .and_then(|p| p.relative_l2)
            .and_then(finite),
        predicted_error_unavailable: match &predicted {
            Some(p) => p.unavailable.clone(),
            None => Some(RSD_UNPREDICTED.to_string()),
        },
        x_aliased_fraction: predicted.as_ref().map(|p| p.x_aliased_fraction),
        shift_factor: predicted.as_ref().map(|p| p.shift_factor),
        warnings,
    })
}

/// The 1D signal to transform: the input itself, or the row / column asked for. Checks rank,
/// emptiness, the index ranges and finiteness (of the whole input, naming the first bad index).
fn select_line(args: &WdfArgs, data: ndarray::ArrayD<Complex64>) -> Result<Line> {
    let shape = data.shape().to_vec();
    if shape.contains(&0) && (1..=2).contains(&shape.len()) {
        return Err(NlosError::Empty {
            what: "input signal",
        })
        .with_context(|| format!("the input has shape {}", shape_repr(&shape)));
    }
    match data.ndim() {
        1 => {
            if args.row.is_some() || args.col.is_some() {
                bail!(
                    "--row and --col only apply to 2D input, and the input is 1D (shape {})",
                    shape_repr(&shape)
                );
            }
            let a = data.into_dimensionality::<Ix1>()?;
            check_finite1("input signal", a.view())?;
            Ok(Line {
                signal: a,
                spacing: args.dx,
                axis: "x",
            })
        }
        2 => {
            let a = data.into_dimensionality::<Ix2>()?;
            let (ny, nx) = a.dim();
            check_finite2("input field", a.view())?;
            match (args.row, args.col) {
                (Some(i), _) => {
                    if i >= ny {
                        bail!(
                            "--row {i} is out of range: the input has shape {} and valid rows \
                             are 0..={}",
                            shape_repr(&shape),
                            ny - 1
                        );
                    }
                    Ok(Line {
                        signal: a.row(i).to_owned(),
                        spacing: args.dx,
                        axis: "x",
                    })
                }
                (None, Some(j)) => {
                    if j >= nx {
                        bail!(
                            "--col {j} is out of range: the input has shape {} and valid columns \
                             are 0..={}",
                            shape_repr(&shape),
                            nx - 1
                        );
                    }
                    Ok(Line {
                        signal: a.column(j).to_owned(),
                        spacing: args.dy.unwrap_or(args.dx),
                        axis: "y",
                    })
                }
                (None, None) => bail!(
                    "the input is 2D (shape {}): choose a line with --row I (along x) or \
                     --col J (along y)",
                    shape_repr(&shape)
                ),
            }
        }
        r => bail!(
            "the input has rank {r} (shape {}); accepted: rank 1, shape (n,), or rank 2, \
             shape (ny, nx) with --row or --col",
            shape_repr(&shape)
        ),
    }
}

/// `‖Σ_q W Δν − |f|²‖ / ‖|f|²‖`.
fn nu_marginal_rel_error(w: &Wdf, f: ArrayView1<Complex64>) -> f64 {
    let m = w.nu_marginal();
    rel_l2(m.iter().copied(), f.iter().map(|c| c.norm_sqr()))
}

/// `‖Σ_i W Δx − |F(ν_q)|²‖ / ‖|F|²‖` with `F(ν_q) = Δ Σ_n f[n] e^{−j2πν_q x_n}` summed directly.
fn x_marginal_rel_error(w: &Wdf, f: ArrayView1<Complex64>, grid: &Grid1) -> f64 {
    let m = w.x_marginal();
    let xs = grid.coords();
    let d = grid.spacing();
    let reference = (0..m.len()).map(|q| {
        let nu = w.nu(q);
        let sum: Complex64 = f
            .iter()
            .zip(&xs)
            .map(|(v, &x)| v * Complex64::from_polar(1.0, -TAU * nu * x))
            .sum();
        (sum * d).norm_sqr()
    });
    rel_l2(m.iter().copied(), reference)
}
