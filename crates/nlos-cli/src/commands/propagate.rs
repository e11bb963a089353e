//! `nlos propagate`: NPY in, propagated field out, optional JSON report.

use std::path::Path;

use anyhow::{Context, Result, bail};
use nlos_cli::io::npy;
use nlos_core::{Direction, KernelKind, PropagationMethod, PropagationOptions};
use serde::Serialize;

use crate::args::PropagateArgs;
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
            .with_precision(args.precision.into())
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

    let planned = Planned::new(&spec, &field)?;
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
