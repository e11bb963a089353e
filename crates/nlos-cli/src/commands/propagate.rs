//! `nlos propagate`: NPY in, propagated field out, optional JSON report.

use std::path::Path;

use anyhow::{Context, Result, bail};
use nlos_cli::io::npy;
use nlos_core::{Direction, KernelKind, Precision, PropagationMethod, PropagationOptions};
use serde::Serialize;

use crate::args::{BackendArg, PropagateArgs, PropagatePrecisionArg};
use crate::engine::{self, Field, Planned, Spec, npy_error};
use crate::report::{RunReport, check_output, ensure_finite_c64, write_json};
use crate::term;

/// The `--json` report of `nlos propagate`.
#[derive(Debug, Serialize)]
struct PropagateReport {
    command: &'static str,
    version: &'static str,
    input: String,
    input_dtype: String,
    output: String,
    #[serde(flatten)]
    run: RunReport,
}

/// The run's parameters from the command line. Without `--kernel`, `--method fresnel-tf`
/// implies the Fresnel kernel and everything else the RSD kernel.
pub fn spec(args: &PropagateArgs) -> Spec {
    let method = PropagationMethod::from(args.method);
    let kernel = match args.kernel {
        Some(k) => k.into(),
        None if method == PropagationMethod::FresnelTf => KernelKind::Fresnel,
        None => KernelKind::Rsd,
    };
    Spec {
        kernel,
        direction: if args.backward {
            Direction::Backward
        } else {
            Direction::Forward
        },
        wavelength: args.wavelength,
        z: args.z,
        dx: args.dx,
        dy: args.dy,
        options: PropagationOptions::default()
            .with_method(method)
            .with_sampling(args.sampling.into())
            .with_precision(args.precision.fixed().unwrap_or(Precision::F64))
            .with_strict(args.strict)
            .with_tolerance(args.tolerance)
            .with_reference(args.field_model.reference().unwrap_or_default()),
        out_n: args.out_n,
        out_nx: args.out_nx,
        out_ny: args.out_ny,
        out_center_x: args.out_center,
        out_center_y: args.out_center_y,
    }
}

/// Runs `nlos propagate`. Nothing is written unless the propagation succeeded.
pub fn run(args: &PropagateArgs) -> Result<()> {
    let mut spec = spec(args);
    // Parameters first: a bad flag should not wait for a large file to load.
    spec.validate()?;
    nlos_cli::io::atomic::note_input("the input", &args.input);
    if args.output == Path::new("-") {
        bail!("--output -: the propagated field needs a file path (or /dev/stdout)");
    }
    check_output("--output", &args.output)?;
    if let Some(j) = &args.json {
        check_output("--json", j)?;
    }
    let input_name = args.input.display().to_string();
    let (data, dtype) = npy::read_complex(&args.input).map_err(npy_error)?;
    let field = Field::from_dyn(data).with_context(|| input_name.clone())?;
    spec.check_dims(field.dims())
        .with_context(|| input_name.clone())?;
    field.check_finite().with_context(|| input_name.clone())?;
    let field_model = engine::field_model(&mut spec, &field, args.field_model)?;

    let (planned, precision_reason) = if args.precision == PropagatePrecisionArg::Auto {
        let (p, why) = by_precision(&mut spec, &field, args.backend)?;
        if args.explain {
            term::err(&format!("precision auto: {why}"));
        }
        (p, Some(why))
    } else {
        (Planned::new(&spec, &field)?, None)
    };
    if args.explain {
        term::err(&crate::report::explain(&planned.plan));
    }
    if !args.quiet {
        for w in &planned.warnings {
            term::warn(w);
        }
    }
    let outcome = engine::execute(planned, &field, args.backend)?;
    ensure_finite_c64(
        "propagated field (propagation stage)",
        &outcome.output.view(),
    )?;

    npy::write_complex128(&args.output, &outcome.output.view()).map_err(npy_error)?;
    let mut run = RunReport::new(&spec, &outcome);
    run.field_model = Some(field_model);
    run.precision_reason = precision_reason;
    if !args.quiet {
        term::err(&format!(
            "{input_name} -> {}: {}",
            args.output.display(),
            run.summary()
        ));
    }
    if let Some(path) = &args.json {
        let report = PropagateReport {
            command: "propagate",
            version: env!("CARGO_PKG_VERSION"),
            input: input_name,
            input_dtype: dtype.to_string(),
            output: args.output.display().to_string(),
            run,
        };
        write_json(path, &report)?;
    }
    Ok(())
}

/// `--precision auto`: the f32 plan where it will run on a GPU (`--backend gpu`, or `auto` with
/// a hardware adapter) and its predicted error meets the tolerance, else the f64 plan (planned
/// as asked, `--strict` included). On the CPU the f64 plan is taken: for one run f32 saves
/// little (cold commands with `--backend cpu`, 256² and 512², fft and asm: 0–10 %) for about
/// 10⁷ times the rounding error. `spec` is left with the precision chosen.
fn by_precision(spec: &mut Spec, field: &Field, backend: BackendArg) -> Result<(Planned, String)> {
    let tol = spec
        .options
        .tolerance
        .unwrap_or(nlos_core::propagation::plan::DEFAULT_TOLERANCE);
    let gpu = match backend {
        BackendArg::Cpu => Err("--backend cpu".to_string()),
        BackendArg::Gpu => Ok(String::new()),
        BackendArg::Auto => match nlos_gpu::preferred_adapter_summary() {
            Ok(a) if a.device_type != "cpu" => Ok(format!("a hardware GPU ({})", a.name)),
            Ok(a) => Err(format!("the only adapter, {}, is a software one", a.name)),
            Err(e) => Err(format!("no GPU adapter ({e})")),
        },
    };
    if backend == BackendArg::Gpu {
        // The only precision the GPU runs; above the tolerance the plan warns (or, --strict,
        // refuses) as any plan does.
        spec.options = spec.options.with_precision(Precision::F32);
        let p = Planned::new(spec, field)?;
        let e = p.plan.predicted_error().relative_l2;
        return Ok((
            p,
            format!(
                "f32, the precision the GPU runs (--backend gpu): predicted {}",
                e.map_or_else(|| "none".to_string(), |e| format!("{e:.2e}"))
            ),
        ));
    }
    let why_f64 = match gpu {
        Ok(on) => {
            let mut single = *spec;
            single.options = single
                .options
                .with_precision(Precision::F32)
                .with_strict(false);
            let p32 = Planned::new(&single, field)?;
            match p32.plan.predicted_error().relative_l2 {
                Some(e) if e <= tol => {
                    spec.options = spec.options.with_precision(Precision::F32);
                    return Ok((
                        p32,
                        format!("f32 for {on}: predicted {e:.2e}, meets the tolerance {tol:.1e}"),
                    ));
                }
                Some(e) => format!("f32 is predicted at {e:.2e}, above the tolerance {tol:.1e}"),
                None => "the f32 plan has no prediction".to_string(),
            }
        }
        Err(cpu) => format!(
            "on the CPU ({cpu}) f32 saves little for one run (0-10 % measured) and rounds \
             about 1e7 times coarser"
        ),
    };
    spec.options = spec.options.with_precision(Precision::F64);
    Ok((Planned::new(spec, field)?, format!("f64: {why_f64}")))
}
