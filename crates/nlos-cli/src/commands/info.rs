//! `nlos info`: a capture's metadata (headers only, never the counts unless `--counts`) and the
//! reconstruction plan it would get.

use std::path::Path;

use anyhow::{Result, anyhow};
use nlos_cli::io::capture::{self as capture_io, CaptureMeta, ReadOptions, TimeSource};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{Depths, ReconOptions};
use serde::Serialize;

use crate::args::InfoArgs;
use crate::commands::recon_choice::PredictedReport;
use crate::commands::transient::{
    INFO_DEFAULT_DEPTHS, check_trim, check_wavelength_bins, memory_limit, note_capture_input,
    parse_depths, plan_for, read_options,
};
use crate::engine::shape_repr;
use crate::report::{PlanSummary, check_output, finite, human_bytes, write_json};
use crate::term;

/// `nlos info --json`.
#[derive(Debug, Serialize)]
struct InfoReport {
    command: &'static str,
    version: &'static str,
    input: String,
    #[serde(flatten)]
    summary: capture_io::CaptureSummary,
    /// Whether the counts were read (`--counts`); without, the count statistics are `null`.
    counts_computed: bool,
    /// Why the count statistics are `null`, when they are.
    counts_note: Option<String>,
    /// Bins ignored before locating the response peak.
    trim_bins: usize,
    /// Bin of the peak of the summed time response (after `trim_bins`).
    response_peak_bin: Option<usize>,
    response_peak_path_m: Option<f64>,
    /// Half the peak path: the depth of the peak for a confocal capture (m).
    response_peak_confocal_depth_m: Option<f64>,
    /// Fraction of all counts in the first `trim_bins` bins.
    fraction_in_trimmed_bins: Option<f64>,
    /// With --wavelength: the plan of a reconstruction.
    plan: Option<InfoPlan>,
}

/// The reconstruction plan part of `nlos info`.
#[derive(Debug, Serialize)]
struct InfoPlan {
    #[serde(flatten)]
    plan: PlanSummary,
    padding: [usize; 2],
    memory_estimate_bytes: u64,
    /// The plan's predicted error for white input (`weighting: white`, an upper estimate: info
    /// does not read the counts; `nlos reconstruct --json` weights it by the capture).
    predicted_error: PredictedReport,
    warnings: Vec<String>,
}

/// What `nlos info` says about the count statistics without `--counts`.
const COUNTS_NOT_COMPUTED: &str = "not computed: info reads only the metadata (headers, \
     sidecar, scalars, grids); pass --counts to read the data (bounded by --max-memory) for the \
     total counts, the peak of the summed time response and the fraction in the first \
     --trim-bins bins";

/// Count statistics of `nlos info --counts`.
struct CountStats {
    total: f64,
    peak_bin: usize,
    peak_path_m: f64,
    fraction_trimmed: Option<f64>,
}

/// Prints the adapters wgpu finds, one per line (stdout), or why there are none.
fn print_adapters() {
    let found = nlos_gpu::adapters();
    if found.is_empty() {
        println!(
            "no GPU adapter found (without a GPU on Linux, Mesa's lavapipe provides one: \
             apt-get install mesa-vulkan-drivers libvulkan1)"
        );
    }
    for a in &found {
        println!("adapter: {a}");
    }
}

/// Runs `nlos info`: describes the capture from its metadata; reads the counts only with
/// `--counts`.
pub fn run_info(args: &InfoArgs) -> Result<()> {
    if args.adapters {
        print_adapters();
    }
    let Some(input) = &args.input else {
        return Ok(());
    };
    note_capture_input(input);
    let depths = args.depths.as_deref().map(parse_depths).transpose()?;
    let pulse = args
        .wavelength
        .map(|w| {
            Pulse::new(w, args.cycles).map_err(|e| {
                anyhow!(
                    "invalid --wavelength {w} / --cycles {}: both must be > 0 ({e})",
                    args.cycles
                )
            })
        })
        .transpose()?;
    if let Some(j) = &args.json {
        check_output("--json", j)?;
    }
    let (limit, _) = memory_limit(args.max_memory.as_deref())?;
    let opts = read_options(input, &args.capture, limit)?;
    if let Some(file) = nlos_cli::io::pairs::read_pairs(input, &opts)? {
        return pairs_info(args, input, &file);
    }
    let meta = capture_io::read_capture_meta(input, &opts)?;
    let nt = meta.shape[2];
    check_trim(args.trim_bins, nt)?;
    let n_depths = match &depths {
        Some(d) => d.values()?.len(),
        None => INFO_DEFAULT_DEPTHS,
    };
    let name = input.display().to_string();
    let plan = match (pulse, depths) {
        (Some(p), Some(d)) => Some(info_plan(input, &meta, &p, d, limit)?),
        _ => None,
    };
    let stats = if args.counts {
        Some(count_stats(input, &opts, &meta, args.trim_bins)?)
    } else {
        None
    };
    let report = InfoReport {
        command: "info",
        version: env!("CARGO_PKG_VERSION"),
        input: name.clone(),
        summary: meta.describe(n_depths, stats.as_ref().map(|c| c.total)),
        counts_computed: stats.is_some(),
        counts_note: stats.is_none().then(|| COUNTS_NOT_COMPUTED.to_string()),
        trim_bins: args.trim_bins,
        response_peak_bin: stats.as_ref().map(|c| c.peak_bin),
        response_peak_path_m: stats.as_ref().map(|c| c.peak_path_m),
        response_peak_confocal_depth_m: stats.as_ref().map(|c| c.peak_path_m / 2.0),
        fraction_in_trimmed_bins: stats.as_ref().and_then(|c| c.fraction_trimmed),
        plan,
    };
    if let Some(j) = &args.json {
        return write_json(j, &report);
    }
    for l in text_lines(&report, stats.as_ref()) {
        term::out(&l);
    }
    Ok(())
}

/// The reconstruction plan the capture would get with `--wavelength` and `--depths`.
fn info_plan(
    input: &Path,
    meta: &CaptureMeta,
    pulse: &Pulse,
    depths: Depths,
    limit: u64,
) -> Result<InfoPlan> {
    check_wavelength_bins(pulse.wavelength_m(), meta)?;
    // A capture that cannot be read within the limit cannot be reconstructed either (and its
    // time axis may be too long to plan).
    meta.check_read_memory(input, limit)?;
    let plan = plan_for(
        meta,
        pulse,
        depths,
        &ReconOptions::default().with_memory_limit_bytes(u64::MAX),
    )
    .map_err(|e| anyhow!("{}: cannot plan a reconstruction: {e}", input.display()))?;
    Ok(InfoPlan {
        plan: PlanSummary::new(&plan),
        padding: [plan.padded().0, plan.padded().1],
        memory_estimate_bytes: plan.memory_bytes().saturating_add(meta.data_bytes()),
        predicted_error: PredictedReport::white(&plan),
        warnings: plan.warnings().to_vec(),
    })
}

/// `--counts`: reads the counts and summarises the wall-summed time response.
fn count_stats(
    input: &Path,
    opts: &ReadOptions,
    meta: &CaptureMeta,
    trim_bins: usize,
) -> Result<CountStats> {
    let capture = capture_io::read_capture(input, opts)?;
    let response = capture_io::time_response(&capture.data);
    drop(capture);
    let total: f64 = response.iter().sum();
    let trimmed: f64 = response[..trim_bins].iter().sum();
    let peak_bin = response
        .iter()
        .enumerate()
        .skip(trim_bins)
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(trim_bins, |(b, _)| b);
    Ok(CountStats {
        total,
        peak_bin,
        peak_path_m: meta.t0_m + peak_bin as f64 * meta.bin_m,
        fraction_trimmed: (total > 0.0).then(|| trimmed / total).and_then(finite),
    })
}

/// The counts line of the text output.
fn counts_line(stats: Option<&CountStats>, trim_bins: usize) -> String {
    match stats {
        Some(c) => format!(
            "  counts: total {:.6e}; summed response peaks at bin {}{} (path {:.4} m, \
             confocal depth {:.4} m){}",
            c.total,
            c.peak_bin,
            if trim_bins > 0 {
                format!(" after the first {trim_bins} bins")
            } else {
                String::new()
            },
            c.peak_path_m,
            c.peak_path_m / 2.0,
            c.fraction_trimmed
                .filter(|_| trim_bins > 0)
                .map_or_else(String::new, |f| format!(
                    "; {:.1} % of the counts are in the first {trim_bins} bins",
                    f * 100.0,
                ))
        ),
        None => format!("  counts: {COUNTS_NOT_COMPUTED}"),
    }
}

/// The text output (without `--json`).
fn text_lines(report: &InfoReport, stats: Option<&CountStats>) -> Vec<String> {
    let name = &report.input;
    let s = &report.summary;
    let w = &s.wall;
    let tm = &s.time;
    let counts_line = counts_line(stats, report.trim_bins);
    let mut lines = vec![
        format!(
            "{name}: {} capture, {}{}, shape (ny, nx, nt) = {}",
            s.format,
            s.acquisition,
            s.laser_m
                .map_or_else(String::new, |l| format!(" (laser at {l:?} m)")),
            shape_repr(&s.shape)
        ),
        format!(
            "  wall: {} x {} points (x by y), spacing {:.6} x {:.6} m, x {:.4}..{:.4} m, y \
             {:.4}..{:.4} m",
            w.nx,
            w.ny,
            w.dx_m,
            w.dy_m,
            w.x_range_m[0],
            w.x_range_m[1],
            w.y_range_m[0],
            w.y_range_m[1]
        ),
        format!(
            "  time: {} bins of {:.6e} m of optical path ({:.4e} s, {}), path {:.4}..{:.4} m \
             (confocal depth {:.4}..{:.4} m)",
            tm.nt,
            tm.bin_m,
            tm.bin_s,
            match tm.source {
                TimeSource::File => "from the file",
                TimeSource::Flag => "from --bin-width",
                TimeSource::Default => "the format's default",
            },
            tm.range_m[0],
            tm.range_m[1],
            tm.depth_range_m[0],
            tm.depth_range_m[1]
        ),
        counts_line,
        format!(
            "  memory: counts {} as f32 (reading them needs about {}); a reconstruction into {} \
             depths needs about {}",
            human_bytes(s.data_bytes),
            human_bytes(s.read_bytes),
            s.n_depths,
            human_bytes(s.reconstruction_bytes)
        ),
    ];
    if let Some(p) = &report.plan {
        lines.push(format!(
            "  plan (λ_c = {} m, {} cycles): {}, {}/{} frequencies, {} depths, padding {}x{}, \
             memory estimate {}",
            p.plan.wavelength_m,
            p.plan.cycles,
            p.plan.method,
            p.plan.frequencies_kept,
            p.plan.frequencies_total,
            p.plan.depths,
            p.padding[1],
            p.padding[0],
            human_bytes(p.memory_estimate_bytes)
        ));
        for w in &p.warnings {
            lines.push(format!("  warning: {w}"));
        }
    }
    for n in &s.notes {
        match n.strip_prefix(capture_io::WARNING_PREFIX) {
            Some(w) => lines.push(format!("  warning: {w}")),
            None => lines.push(format!("  note: {n}")),
        }
    }
    lines
}

/// `nlos info --json` of a paired capture.
#[derive(Debug, serde::Serialize)]
struct PairsInfo {
    command: &'static str,
    input: String,
    format: capture_io::CaptureFormat,
    layout: &'static str,
    measurements: usize,
    distinct_laser_spots: usize,
    time_bins: usize,
    bin_m: f64,
    t0_m: f64,
    max_half_separation_m: f64,
    confocal: bool,
    laser_scans: Option<usize>,
    midpoint_grid: Option<[usize; 2]>,
    midpoint_fill: Option<f64>,
    midpoint_refused: Option<String>,
    notes: Vec<String>,
}

/// `nlos info` on a paired capture: its layout, and what each reconstruction path can do with
/// it (laser scans, the midpoint grid).
fn pairs_info(
    args: &InfoArgs,
    input: &std::path::Path,
    file: &nlos_cli::io::pairs::PairsFile,
) -> Result<()> {
    let c = &file.capture;
    let scans = c.has_laser_scans().then(|| c.distinct_lasers().len());
    let mid = c.midpoint_grid();
    let report = PairsInfo {
        command: "info",
        input: input.display().to_string(),
        format: file.format,
        layout: "paired (a laser spot and a sensor point per measurement)",
        measurements: c.len(),
        distinct_laser_spots: c.distinct_lasers().len(),
        time_bins: c.nt(),
        bin_m: c.bin_m(),
        t0_m: c.t0_m(),
        max_half_separation_m: c.max_half_separation_m(),
        confocal: c.is_confocal(),
        laser_scans: scans,
        midpoint_grid: mid.as_ref().ok().map(|m| {
            let (ny, nx) = m.grid.shape();
            [ny, nx]
        }),
        midpoint_fill: mid.as_ref().ok().map(|m| {
            let (ny, nx) = m.grid.shape();
            (c.len() - m.repeated) as f64 / (ny * nx) as f64
        }),
        midpoint_refused: mid.as_ref().err().map(|e| e.to_string()),
        notes: file.notes.clone(),
    };
    let mut text = format!(
        "{}: {} paired capture, {} measurements x {} bins of {:.6e} m (t0 {:.6e} m), {} laser \
         spots, half-separation up to {:.4} m{}",
        report.input,
        file.format.name(),
        report.measurements,
        report.time_bins,
        report.bin_m,
        report.t0_m,
        report.distinct_laser_spots,
        report.max_half_separation_m,
        if report.confocal { " (confocal)" } else { "" }
    );
    match scans {
        Some(n) => text.push_str(&format!(
            "\n  laser scans: {n} (each spot has a full sensor grid)"
        )),
        None => text.push_str("\n  laser scans: none (the direct sum or the midpoint path)"),
    }
    match (&report.midpoint_grid, &report.midpoint_refused) {
        (Some([ny, nx]), _) => text.push_str(&format!(
            "\n  midpoint grid: {nx} x {ny}, fill {:.4}",
            report.midpoint_fill.unwrap_or(0.0)
        )),
        (None, Some(e)) => text.push_str(&format!("\n  midpoint path: {e}")),
        _ => {}
    }
    for n in &file.notes {
        text.push_str(&format!("\n  {n}"));
    }
    println!("{text}");
    if let Some(j) = &args.json {
        crate::report::write_json(j, &report)?;
    }
    Ok(())
}
