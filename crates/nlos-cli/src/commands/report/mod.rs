//! `nlos report`: error against run time on a standard set of propagation cases, one
//! WDF-domain propagation and one confocal reconstruction of a known point (issue 12). Every method, sampling rule and
//! precision runs on each case; its error is measured against an independent reference (a
//! closed form, or a direct f64 sum: [`cases`], `recon`) and set beside the plan's predicted
//! error and its run time (median of repeats of plan + set-up + propagation or reconstruction,
//! as a one-off run costs). Writes `report.json`, `report.md` and one PNG per case (error
//! against time, log–log, the Pareto front drawn), and lists every entry whose measured error
//! exceeds its prediction or that has none.

pub mod cases;
mod recon;
mod wdf;

use std::fmt::Write as _;
use std::fs;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use nlos_cli::plot::{Figure, LinePlot, Series, render_png};
use nlos_core::metrics::rel_l2;
use nlos_core::propagation::{
    FieldSpectrum, Plan, PropagationMethod, PropagationOptions, Propagator,
};
use serde::Serialize;

use crate::args::ReportArgs;
use crate::report::{finite, write_json};
use crate::term;
use cases::{Case, Data, Variant};

/// Errors below this are drawn at it (log axis).
const ERROR_FLOOR: f64 = 1e-17;

/// One plan run on one case.
#[derive(Debug, Clone, Serialize)]
struct Entry {
    /// The method as asked (`auto`: the planner's choice, in `chosen`).
    method: &'static str,
    /// The kernel sampling as asked.
    sampling: &'static str,
    /// `f64` or `f32`.
    precision: &'static str,
    /// What `auto` chose (`method/sampling`).
    chosen: Option<String>,
    /// Relative L2 error against the case's reference.
    error: Option<f64>,
    /// The plan's predicted relative L2 error.
    predicted_error: Option<f64>,
    /// Why there is no prediction, or why the plan could not run.
    note: Option<String>,
    /// Median over the repeats of plan, set-up and propagation (s).
    wall_time_s: Option<f64>,
    /// `error <= predicted_error` (`null` without a prediction).
    within_prediction: Option<bool>,
    /// On the case's Pareto front of error against time.
    pareto: bool,
}

/// One case of the report.
#[derive(Debug, Clone, Serialize)]
struct CaseReport {
    name: String,
    description: String,
    reference: &'static str,
    field_model: &'static str,
    figure: String,
    entries: Vec<Entry>,
}

/// `report.json`.
#[derive(Debug, Serialize)]
struct Report {
    command: &'static str,
    version: &'static str,
    quick: bool,
    repeats: usize,
    cases: Vec<CaseReport>,
    /// Entries whose measured error exceeds the prediction, or that have none.
    exceptions: Vec<String>,
    total_time_s: f64,
}

/// Plans, builds and runs `v` on `case` once: the plan, the output, the time (s).
fn run_once(
    case: &Case,
    spectrum: FieldSpectrum,
    v: Variant,
) -> Result<(Plan, Vec<num_complex::Complex64>, f64)> {
    // As `nlos propagate` plans: the field model given, the input's spectrum known.
    let options = PropagationOptions::default()
        .with_method(v.method)
        .with_sampling(v.sampling)
        .with_precision(v.precision)
        .with_reference(case.model)
        .with_field(Some(spectrum));
    let t = Instant::now();
    Ok(match &case.data {
        Data::D1(gi, go, f) => {
            let plan = Plan::new_1d(*gi, *go, case.kernel, options)?;
            let y = Propagator::new(&plan)?.propagate_1d(f.view())?;
            let s = t.elapsed().as_secs_f64();
            (plan, y.to_vec(), s)
        }
        Data::D2(gi, go, f) => {
            let plan = Plan::new_2d(*gi, *go, case.kernel, options)?;
            let y = Propagator::new(&plan)?.propagate_2d(f.view())?;
            let s = t.elapsed().as_secs_f64();
            (plan, y.iter().copied().collect(), s)
        }
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The input's spectrum, as `nlos propagate` gives it to the planner.
fn spectrum(case: &Case) -> FieldSpectrum {
    match &case.data {
        Data::D1(_, _, f) => FieldSpectrum::of_1d(f.view()),
        Data::D2(_, _, f) => FieldSpectrum::of_2d(f.view()),
    }
}

/// Runs `v` on `case` `repeats` times and scores it.
fn run_variant(case: &Case, spectrum: FieldSpectrum, v: Variant, repeats: usize) -> Entry {
    let mut entry = Entry {
        method: v.method.name(),
        sampling: v.sampling.name(),
        precision: v.precision.name(),
        chosen: None,
        error: None,
        predicted_error: None,
        note: None,
        wall_time_s: None,
        within_prediction: None,
        pareto: false,
    };
    let mut times = Vec::with_capacity(repeats);
    let mut last = None;
    for _ in 0..repeats.max(1) {
        match run_once(case, spectrum, v) {
            Ok((plan, y, s)) => {
                times.push(s);
                last = Some((plan, y));
            }
            Err(e) => {
                entry.note = Some(format!("{e:#}"));
                return entry;
            }
        }
    }
    let Some((plan, y)) = last else {
        return entry;
    };
    if v.method == PropagationMethod::Auto {
        entry.chosen = Some(format!(
            "{}/{}",
            plan.method().name(),
            plan.sampling().name()
        ));
    }
    let error = rel_l2(&y[..], &case.want[..]);
    let predicted = plan.predicted_error();
    entry.error = finite(error);
    entry.predicted_error = predicted.relative_l2.and_then(finite);
    entry.note.clone_from(&predicted.unavailable);
    entry.wall_time_s = finite(median(times));
    entry.within_prediction = entry.predicted_error.map(|p| error <= p);
    entry
}

/// Marks the entries on the Pareto front of (time, error): none both faster and more accurate.
fn mark_pareto(entries: &mut [Entry]) {
    let points: Vec<Option<(f64, f64)>> = entries
        .iter()
        .map(|e| Some((e.wall_time_s?, e.error?.max(ERROR_FLOOR))))
        .collect();
    for (i, e) in entries.iter_mut().enumerate() {
        let Some((ti, ei)) = points[i] else { continue };
        e.pareto = !points.iter().enumerate().any(|(j, p)| {
            p.is_some_and(|(tj, ej)| j != i && tj <= ti && ej <= ei && (tj < ti || ej < ei))
        });
    }
}

/// The label of an entry in figures and tables.
fn label(e: &Entry) -> String {
    let what = match &e.chosen {
        Some(c) => format!("auto ({c})"),
        None if e.method == "asm" || e.method == "fresnel-tf" || e.sampling == "-" => {
            e.method.to_string()
        }
        None => format!("{} {}", e.method, e.sampling),
    };
    format!("{what} {}", e.precision)
}

/// The case's figure: error against time, log–log (x as log10 of the time), the Pareto front
/// joined.
fn figure(case: &CaseReport, path: &Path) -> Result<()> {
    let points: Vec<(String, f64, f64, bool)> = case
        .entries
        .iter()
        .filter_map(|e| {
            let (t, err) = (e.wall_time_s?, e.error?);
            Some((
                label(e),
                t.max(1e-9).log10(),
                err.max(ERROR_FLOOR),
                e.pareto,
            ))
        })
        .collect();
    let mut front: Vec<(f64, f64)> = points.iter().filter(|p| p.3).map(|p| (p.1, p.2)).collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (fx, fy): (Vec<f64>, Vec<f64>) = front.into_iter().unzip();
    // The front first (the palette's first colour); the x range padded so that no marker sits
    // on the frame.
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let mut plot = LinePlot::new(format!(
        "{}: error against run time (reference: {})",
        case.name, case.reference
    ))
    .x_label("log10 of the run time (s): plan, set-up, propagation")
    .y_label("relative L2 error")
    .log_y(18.0)
    .series(Series::new("Pareto front", fx, fy));
    if lo.is_finite() && hi.is_finite() {
        let pad = 0.1 * (hi - lo).max(0.5);
        plot = plot.x_range(lo - pad, hi + pad);
    }
    for (name, x, y, _) in points {
        plot = plot.series(Series::new(name, vec![x], vec![y]));
    }
    render_png(&Figure::Line(plot), path).with_context(|| path.display().to_string())?;
    Ok(())
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.2e}"))
}

/// `report.md`: one table per case.
fn markdown(report: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# nlos report{}\n\nError against run time, every method, sampling rule and precision \
         on each case. `error`: relative L2 error against the case's reference; `predicted`: \
         the plan's predicted error; `time`: median of {} runs of plan + set-up + propagation \
         on this machine. `within`: error <= predicted. `*`: on the Pareto front.\n",
        if report.quick { " (--quick)" } else { "" },
        report.repeats
    );
    for c in &report.cases {
        let _ = writeln!(
            s,
            "## {}\n\n{}; field model `{}`; reference: {}.\n\n| plan | error | predicted | time (ms) | within |\n|---|---|---|---|---|",
            c.name, c.description, c.field_model, c.reference
        );
        for e in &c.entries {
            let _ = writeln!(
                s,
                "| {}{} | {} | {} | {} | {} |",
                if e.pareto { "* " } else { "" },
                label(e),
                fmt_opt(e.error),
                fmt_opt(e.predicted_error),
                e.wall_time_s
                    .map_or("-".to_string(), |t| format!("{:.3}", t * 1e3)),
                match e.within_prediction {
                    Some(true) => "yes",
                    Some(false) => "**no**",
                    None => "no prediction",
                }
            );
        }
        s.push('\n');
    }
    let _ = writeln!(s, "## Exceptions\n");
    if report.exceptions.is_empty() {
        let _ = writeln!(s, "None: every measured error is within its prediction.");
    }
    for x in &report.exceptions {
        let _ = writeln!(s, "- {x}");
    }
    s
}

/// A case with its own runner (not a propagation plan): the reconstruction, the WDF-domain
/// propagation.
struct OwnCase {
    name: String,
    description: String,
    reference: &'static str,
    field_model: &'static str,
    entries: Vec<Entry>,
}

/// What names a finished case.
struct Finished<'a> {
    name: &'a str,
    description: &'a str,
    reference: &'static str,
    field_model: &'static str,
}

/// Marks a case's Pareto front, lists its exceptions, draws its figure.
fn finish_case(
    args: &ReportArgs,
    case: &Finished<'_>,
    mut entries: Vec<Entry>,
    exceptions: &mut Vec<String>,
) -> Result<CaseReport> {
    mark_pareto(&mut entries);
    for e in &entries {
        match (e.error, e.predicted_error) {
            (Some(err), Some(p)) if err > p => exceptions.push(format!(
                "{} / {}: measured {err:.3e} > predicted {p:.3e}",
                case.name,
                label(e)
            )),
            (_, None) => exceptions.push(format!(
                "{} / {}: no prediction ({})",
                case.name,
                label(e),
                e.note.as_deref().unwrap_or("none given")
            )),
            _ => {}
        }
    }
    let figure_name = format!("{}.png", case.name);
    let report = CaseReport {
        name: case.name.to_string(),
        description: case.description.to_string(),
        reference: case.reference,
        field_model: case.field_model,
        figure: figure_name.clone(),
        entries,
    };
    figure(&report, &args.out.join(&figure_name))?;
    if !args.quiet {
        term::err(&format!("{}: {} plans", case.name, report.entries.len()));
    }
    Ok(report)
}

/// Runs `nlos report`.
pub fn run(args: &ReportArgs) -> Result<()> {
    let t_all = Instant::now();
    let repeats = args.repeats.unwrap_or(if args.quick { 3 } else { 5 });
    fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create the directory", args.out.display()))?;
    let cases = cases::cases(args.quick).context("cannot set up the report's cases")?;
    let mut reports = Vec::new();
    let mut exceptions = Vec::new();
    for case in &cases {
        let s = spectrum(case);
        let entries: Vec<Entry> = case
            .variants
            .iter()
            .map(|&v| run_variant(case, s, v, repeats))
            .collect();
        let done = Finished {
            name: &case.name,
            description: &case.description,
            reference: case.reference,
            field_model: case.model.name(),
        };
        reports.push(finish_case(args, &done, entries, &mut exceptions)?);
    }
    let own = [
        wdf::case(args.quick, repeats).context("the WDF-domain case")?,
        recon::case(args.quick, repeats).context("the reconstruction case")?,
    ];
    for c in own {
        let done = Finished {
            name: &c.name,
            description: &c.description,
            reference: c.reference,
            field_model: c.field_model,
        };
        reports.push(finish_case(args, &done, c.entries, &mut exceptions)?);
    }
    let report = Report {
        command: "report",
        version: env!("CARGO_PKG_VERSION"),
        quick: args.quick,
        repeats,
        cases: reports,
        exceptions,
        total_time_s: t_all.elapsed().as_secs_f64(),
    };
    let md = args.out.join("report.md");
    nlos_cli::io::npy::write_atomic(&md, markdown(&report).as_bytes())
        .with_context(|| md.display().to_string())?;
    write_json(&args.out.join("report.json"), &report)?;
    term::out(&format!(
        "wrote {} ({} cases, {} exceptions, {:.2} s in all)",
        args.out.display(),
        report.cases.len(),
        report.exceptions.len(),
        report.total_time_s
    ));
    Ok(())
}
