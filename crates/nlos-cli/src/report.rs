//! JSON reports and the human summary of a run.
//!
//! Every float goes through [`finite`]: JSON has no NaN or infinity, so those become `null`
//! (serde_json would write `null` too, but silently; here it is the stated rule).

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result, bail};
use nlos_core::propagation::AxisDiagnostics;
use nlos_core::transient::reconstruct::ReconstructionPlan;
use nlos_core::{Direction, Plan};
use serde::Serialize;

use crate::engine::{Outcome, Spec, shape_repr};
use nlos_cli::io::npy;

/// `Some(v)` for finite `v`, `None` (JSON `null`) for NaN and infinities.
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Name of a direction as in reports.
pub fn direction_name(d: Direction) -> &'static str {
    match d {
        Direction::Forward => "forward",
        Direction::Backward => "backward",
    }
}

/// What a reconstruction plan says about itself in the `nlos info` and `nlos demo` reports
/// (flattened into them, keys in this order).
#[derive(Debug, Clone, Serialize)]
pub struct PlanSummary {
    /// Central wavelength λ_c of the virtual pulse (m).
    pub wavelength_m: f64,
    /// Pulse cycles within the envelope's FWHM.
    pub cycles: f64,
    /// Name of the planned method.
    pub method: &'static str,
    /// Frequency bins kept.
    pub frequencies_kept: usize,
    /// Frequency bins of the transform.
    pub frequencies_total: usize,
    /// Number of depths.
    pub depths: usize,
}

impl PlanSummary {
    /// The summary of `plan`.
    pub fn new(plan: &ReconstructionPlan) -> Self {
        let band = plan.band().report();
        Self {
            wavelength_m: plan.pulse().wavelength_m(),
            cycles: plan.pulse().cycles(),
            method: plan.method().name(),
            frequencies_kept: band.kept,
            frequencies_total: band.total,
            depths: plan.depths().len(),
        }
    }
}

/// The part of a report every propagation shares (propagate and demo).
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// Input shape in array order.
    pub shape_in: Vec<usize>,
    /// Output shape in array order.
    pub shape_out: Vec<usize>,
    /// Resolved method.
    pub method: &'static str,
    /// Why the planner chose it.
    pub method_reason: &'static str,
    /// Kernel kind.
    pub kernel: &'static str,
    /// `forward` or `backward`.
    pub direction: &'static str,
    /// `f64` or `f32`.
    pub precision: &'static str,
    /// `--precision auto`: which precision it took and why.
    pub precision_reason: Option<String>,
    /// Resolved kernel sampling.
    pub sampling: &'static str,
    /// Padded FFT lengths in array order (1 for the direct method).
    pub padding: Vec<usize>,
    /// Wavelength (m).
    pub wavelength_m: Option<f64>,
    /// Plane distance (m).
    pub z_m: Option<f64>,
    /// Spacing along x (m).
    pub dx_m: Option<f64>,
    /// Spacing along y (m), 2D only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dy_m: Option<f64>,
    /// Output window centre along x (m).
    pub out_center_x_m: Option<f64>,
    /// Output window centre along y (m), 2D only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub out_center_y_m: Option<f64>,
    /// Planning, set-up and propagation (s), no I/O.
    pub wall_time_s: f64,
    /// Planning and set-up: `Plan::new_*` and `Propagator::new` (s).
    pub plan_time_s: f64,
    /// Of `plan_time_s`, the part spent setting up the backend: `Propagator::new` (kernel
    /// spectrum, FFT plans), or on the GPU opening the device and `GpuPropagator::new` (s).
    pub propagator_build_time_s: f64,
    /// `Propagator::propagate_*` (s).
    pub propagate_time_s: f64,
    /// The plan's estimate of the propagator's memory (bytes).
    pub memory_bytes_estimate: u64,
    /// Plan warnings and notes.
    pub warnings: Vec<String>,
    /// Sampling diagnostics.
    pub diagnostics: DiagnosticsReport,
    /// The plan's predicted relative L2 error and what it is measured against.
    pub predicted_error: PredictedErrorReport,
    /// The predicted error the planner aimed for (`--tolerance`).
    pub tolerance: Option<f64>,
    /// The plans the planner considered, in the order it tried them, the chosen one marked.
    pub candidates: Vec<CandidateReport>,
    /// What the input's samples were taken to stand for (`--field-model`); `null` where the
    /// command does not read a field.
    pub field_model: Option<FieldModelReport>,
    /// Which backend ran it, why, and on which adapter.
    pub backend: crate::engine::BackendReport,
}

/// A plan's predicted error (`nlos_core::propagation::PredictedError`).
#[derive(Debug, Clone, Serialize)]
pub struct PredictedErrorReport {
    /// Predicted relative L2 error of the output; `null` where none can be made (see
    /// `unavailable`).
    pub relative_l2: Option<f64>,
    /// Of it, the method's and the sampling rule's.
    pub discretisation: Option<f64>,
    /// Of it, floating-point rounding.
    pub rounding: Option<f64>,
    /// `cells` or `samples`.
    pub reference: &'static str,
    /// Fresnel kernel: its own difference from the RS-I kernel (not part of `relative_l2`).
    pub paraxial_vs_rs1: Option<f64>,
    /// Why there is no prediction.
    pub unavailable: Option<String>,
}

impl From<&nlos_core::PredictedError> for PredictedErrorReport {
    fn from(p: &nlos_core::PredictedError) -> Self {
        let known = p.relative_l2.is_some();
        Self {
            relative_l2: p.relative_l2.and_then(finite),
            discretisation: known.then_some(p.discretisation).and_then(finite),
            rounding: known.then_some(p.rounding).and_then(finite),
            reference: p.reference.name(),
            paraxial_vs_rs1: p.paraxial.and_then(finite),
            unavailable: p.unavailable.clone(),
        }
    }
}

/// One plan the planner considered.
#[derive(Debug, Clone, Serialize)]
pub struct CandidateReport {
    /// Method.
    pub method: &'static str,
    /// Kernel sampling.
    pub sampling: &'static str,
    /// Predicted relative error (`null`: none, see `note`).
    pub predicted_error: Option<f64>,
    /// Modeled cost on one core (s): ranks the candidates, not a timing.
    pub modeled_cost_s: Option<f64>,
    /// Whether it ran.
    pub chosen: bool,
    /// Why it has no prediction or could not be planned.
    pub note: Option<String>,
}

impl CandidateReport {
    /// The candidates of `plan`.
    pub fn list(plan: &Plan) -> Vec<Self> {
        plan.candidates()
            .iter()
            .map(|c| Self {
                method: c.method.name(),
                sampling: c.sampling.name(),
                predicted_error: c.predicted.and_then(finite),
                modeled_cost_s: c.modeled_cost_s.and_then(finite),
                chosen: c.chosen,
                note: c.note.clone(),
            })
            .collect()
    }
}

/// What the input's samples were taken to stand for.
#[derive(Debug, Clone, Serialize)]
pub struct FieldModelReport {
    /// `--field-model`: `auto`, `cells` or `samples`.
    pub requested: &'static str,
    /// `cells` or `samples`.
    pub used: &'static str,
    /// Why.
    pub reason: &'static str,
    /// The input's energy above half the Nyquist frequency on some axis, as a fraction.
    pub tail_fraction: Option<f64>,
    /// Per axis in array order: the frequency below which all but 1e-12 of the energy lies,
    /// over Nyquist.
    pub bandwidth_over_nyquist: Vec<Option<f64>>,
    /// The input's spectrum (one f64 FFT of it), s: before planning, not in `wall_time_s`.
    pub time_s: f64,
}

/// The `--explain` text of a plan: the candidates, their predictions and costs, the choice.
pub fn explain(plan: &Plan) -> String {
    let mut s = format!(
        "plans considered (tolerance {:.1e}, predicted error against the {} reference):\n",
        plan.tolerance(),
        plan.reference().name()
    );
    for c in plan.candidates() {
        s.push_str(&format!(
            "  {} {:<10} {:<5} predicted {:<9} modeled cost {}{}\n",
            if c.chosen { "*" } else { " " },
            c.method.name(),
            c.sampling.name(),
            c.predicted
                .map_or("none".to_string(), |p| format!("{p:.2e}")),
            c.modeled_cost_s
                .map_or("-".to_string(), |t| format!("{t:.2e} s")),
            c.note.as_ref().map_or(String::new(), |n| format!(" ({n})")),
        ));
    }
    s.push_str(&format!(
        "chosen: {} with {} sampling: {}; predicted error {}",
        plan.method().name(),
        plan.sampling().name(),
        plan.method_reason(),
        plan.predicted_error()
    ));
    s
}

/// The plan's sampling diagnostics.
#[derive(Debug, Clone, Serialize)]
pub struct DiagnosticsReport {
    /// Fraction of kernel samples whose local frequency exceeds Nyquist.
    pub aliased_fraction: Option<f64>,
    /// `kρ⁴_max/(8z³)` (rad).
    pub fresnel_phase_error_bound_rad: Option<f64>,
    /// `z / Δ` (largest spacing).
    pub z_over_spacing: Option<f64>,
    /// Fraction of the padded frequency grid inside the band limit (spectral methods).
    pub band_kept_fraction: Option<f64>,
    /// Per axis, in array order.
    pub axes: Vec<AxisReport>,
}

/// Diagnostics of one axis.
#[derive(Debug, Clone, Serialize)]
pub struct AxisReport {
    /// `x` or `y`.
    pub axis: &'static str,
    /// Δ (m).
    pub spacing_m: Option<f64>,
    /// `1/(2Δ)` (cycles/m).
    pub nyquist_cycles_per_m: Option<f64>,
    /// Largest kernel offset (m).
    pub max_offset_m: Option<f64>,
    /// Largest local kernel frequency (cycles/m).
    pub max_local_frequency_cycles_per_m: Option<f64>,
    /// Its ratio to Nyquist (above 1: point samples alias).
    pub local_frequency_ratio: Option<f64>,
    /// Offset beyond which point samples alias (m); `null`: never.
    pub alias_offset_m: Option<f64>,
    /// Padded FFT length.
    pub padded_len: usize,
    /// Band limit of the transfer function (cycles/m); `null` for the sampled-kernel methods.
    pub band_limit_cycles_per_m: Option<f64>,
}

impl From<&AxisDiagnostics> for AxisReport {
    fn from(a: &AxisDiagnostics) -> Self {
        Self {
            axis: a.axis,
            spacing_m: finite(a.spacing_m),
            nyquist_cycles_per_m: finite(a.nyquist_cycles_per_m),
            max_offset_m: finite(a.max_offset_m),
            max_local_frequency_cycles_per_m: finite(a.max_local_frequency_cycles_per_m),
            local_frequency_ratio: finite(a.local_frequency_ratio()),
            alias_offset_m: a.alias_offset_m.and_then(finite),
            padded_len: a.padded_len,
            band_limit_cycles_per_m: a.band_limit_cycles_per_m.and_then(finite),
        }
    }
}

impl RunReport {
    /// The report of a finished run.
    pub fn new(spec: &Spec, outcome: &Outcome) -> Self {
        let plan: &Plan = &outcome.plan;
        let d = plan.diagnostics();
        let two_d = plan.dims() == 2;
        let kernel = plan.kernel();
        Self {
            shape_in: plan.input_shape(),
            shape_out: plan.output_shape(),
            method: plan.method().name(),
            method_reason: plan.method_reason(),
            kernel: kernel.kind().name(),
            direction: direction_name(kernel.direction()),
            precision: plan.precision().name(),
            precision_reason: None,
            sampling: plan.sampling().name(),
            padding: plan.padding(),
            wavelength_m: finite(kernel.wavelength()),
            z_m: finite(kernel.z()),
            dx_m: finite(spec.dx),
            dy_m: two_d.then(|| spec.dy()).and_then(finite),
            out_center_x_m: finite(spec.out_center_x),
            out_center_y_m: two_d
                .then(|| spec.out_center_y.unwrap_or(0.0))
                .and_then(finite),
            wall_time_s: outcome.wall_time().as_secs_f64(),
            plan_time_s: outcome.setup_time().as_secs_f64(),
            propagator_build_time_s: outcome.build_time.as_secs_f64(),
            propagate_time_s: outcome.propagate_time.as_secs_f64(),
            memory_bytes_estimate: plan.memory_bytes(),
            warnings: outcome.warnings.clone(),
            diagnostics: DiagnosticsReport {
                aliased_fraction: finite(d.aliased_fraction),
                fresnel_phase_error_bound_rad: finite(d.fresnel_phase_error_bound_rad),
                z_over_spacing: finite(d.z_over_spacing),
                band_kept_fraction: d.band_kept_fraction.and_then(finite),
                axes: d.axes.iter().map(AxisReport::from).collect(),
            },
            predicted_error: PredictedErrorReport::from(plan.predicted_error()),
            tolerance: finite(plan.tolerance()),
            candidates: CandidateReport::list(plan),
            field_model: None,
            backend: outcome.backend.clone(),
        }
    }

    /// One paragraph for people: what ran, how, how long, how many warnings.
    pub fn summary(&self) -> String {
        let ms = |s: f64| s * 1e3;
        let mut spacing = format!("dx = {:e} m", self.dx_m.unwrap_or(f64::NAN));
        if let Some(dy) = self.dy_m {
            spacing.push_str(&format!(", dy = {dy:e} m"));
        }
        format!(
            "{}D field {} -> {}: kernel {} {}, wavelength = {:e} m, z = {:e} m, {spacing}; \
             method {} ({}), sampling {}, precision {}, padding {:?}; predicted error {} \
             against the {} reference; on the {}{}; {:.3} ms (plan {:.3} ms, propagate {:.3} \
             ms), about {} of working memory; {} warning{}.",
            self.shape_in.len(),
            shape_repr(&self.shape_in),
            shape_repr(&self.shape_out),
            self.kernel,
            self.direction,
            self.wavelength_m.unwrap_or(f64::NAN),
            self.z_m.unwrap_or(f64::NAN),
            self.method,
            self.method_reason,
            self.sampling,
            self.precision,
            self.padding,
            self.predicted_error
                .relative_l2
                .map_or("none".to_string(), |p| format!("{p:.2e}")),
            self.predicted_error.reference,
            self.backend.used.to_uppercase(),
            self.backend
                .adapter
                .as_ref()
                .map_or(String::new(), |a| format!(" ({})", a.name)),
            ms(self.wall_time_s),
            ms(self.plan_time_s),
            ms(self.propagate_time_s),
            human_bytes(self.memory_bytes_estimate),
            self.warnings.len(),
            if self.warnings.len() == 1 { "" } else { "s" },
        )
    }
}

/// `1.5 MiB` and the like.
pub fn human_bytes(b: u64) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// `--tolerance`, checked (before any file is read).
pub fn check_tolerance(tolerance: Option<f64>) -> Result<Option<f64>> {
    use nlos_core::propagation::plan::TOLERANCE_RANGE;
    match tolerance {
        Some(t) if !(t.is_finite() && (TOLERANCE_RANGE.0..=TOLERANCE_RANGE.1).contains(&t)) => {
            bail!(
                "invalid --tolerance: {t:e} (a relative L2 error from {:e} to {})",
                TOLERANCE_RANGE.0,
                TOLERANCE_RANGE.1
            )
        }
        t => Ok(t),
    }
}

/// Writes `report` as pretty JSON to `path` atomically, or to stdout for `-`.
pub fn write_json<R: Serialize>(path: &Path, report: &R) -> Result<()> {
    let mut bytes = serde_json::to_vec_pretty(report).context("cannot serialise the report")?;
    bytes.push(b'\n');
    if path == Path::new("-") {
        let mut out = std::io::stdout().lock();
        out.write_all(&bytes)
            .and_then(|()| out.flush())
            .context("cannot write the JSON report to stdout")
    } else {
        npy::write_atomic(path, &bytes)
            .with_context(|| format!("{}: cannot write the JSON report", path.display()))
    }
}

/// Refuses to write a result holding NaN or infinity: an error naming the stage and the first
/// bad element (the inputs were checked finite, so this is an overflow or a bug).
pub fn ensure_finite_c64(
    what: &str,
    a: &ndarray::ArrayViewD<'_, num_complex::Complex64>,
) -> Result<()> {
    ensure_finite(what, a, |v| v.re.is_finite() && v.im.is_finite())
}

/// [`ensure_finite_c64`] for real arrays.
pub fn ensure_finite_f64(what: &str, a: &ndarray::ArrayViewD<'_, f64>) -> Result<()> {
    ensure_finite(what, a, |v| v.is_finite())
}

fn ensure_finite<T: std::fmt::Display>(
    what: &str,
    a: &ndarray::ArrayViewD<'_, T>,
    finite: impl Fn(&T) -> bool,
) -> Result<()> {
    // A plain scan first; the (several times slower) indexed walk of a dynamic-rank array only
    // to report a failure.
    let all_finite = match a.as_slice_memory_order() {
        Some(s) => s.iter().all(&finite),
        None => a.iter().all(&finite),
    };
    if all_finite {
        return Ok(());
    }
    if let Some((i, v)) = a.indexed_iter().find(|(_, v)| !finite(v)) {
        bail!(
            "{what}: non-finite value {v} at index {:?}; nothing was written (the input's \
             amplitude may be too close to the float range: scale it towards 1)",
            ndarray::Dimension::slice(&i)
        );
    }
    Ok(())
}

/// Checks that output `path` of `flag` can be written without destroying anything: a file
/// name in an existing directory, not a directory, not an input of this run (noted with
/// [`nlos_cli::io::atomic::note_input`]: the same file by inode, so links count) and not another
/// output of this run; `-` (stdout) passes once. Called before any work, so that a run does
/// not compute for nothing and then fail to write.
pub fn check_output(flag: &str, path: &Path) -> Result<()> {
    Ok(nlos_cli::io::atomic::check_output(flag, path)?)
}

/// [`check_output`] for each `(flag, path)` given; returns the given paths of the flags other
/// than `--json` (the report's list of files written).
pub fn check_outputs(outputs: &[(&str, Option<&Path>)]) -> Result<Vec<String>> {
    let mut files = Vec::new();
    for &(flag, p) in outputs {
        if let Some(p) = p {
            check_output(flag, p)?;
            if flag != "--json" {
                files.push(p.display().to_string());
            }
        }
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_floats_become_null() {
        let a = AxisDiagnostics {
            axis: "x",
            spacing_m: 1.0,
            nyquist_cycles_per_m: 0.5,
            max_offset_m: f64::INFINITY,
            max_local_frequency_cycles_per_m: f64::NAN,
            alias_offset_m: Some(f64::INFINITY),
            padded_len: 8,
            band_limit_cycles_per_m: Some(f64::NEG_INFINITY),
        };
        let v = serde_json::to_value(AxisReport::from(&a)).unwrap();
        assert_eq!(v["spacing_m"], 1.0);
        assert!(v["max_offset_m"].is_null());
        assert!(v["max_local_frequency_cycles_per_m"].is_null());
        assert!(v["local_frequency_ratio"].is_null());
        assert!(v["alias_offset_m"].is_null());
        assert!(v["band_limit_cycles_per_m"].is_null());
        assert_eq!(v["padded_len"], 8);
    }

    #[test]
    fn bytes_for_people() {
        assert_eq!(human_bytes(12), "12 B");
        assert_eq!(human_bytes(1536), "1.5 KiB");
        assert_eq!(human_bytes(u64::MAX), "16.0 EiB");
    }

    #[test]
    fn json_numbers_read_back_bit_for_bit() {
        // Without serde_json's `float_roundtrip` about a quarter of these came back one ulp off.
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let f = f64::from_bits(x);
            if !f.is_finite() {
                continue;
            }
            let text = serde_json::to_string(&f).unwrap();
            let back: f64 = serde_json::from_str(&text).unwrap();
            assert_eq!(back.to_bits(), f.to_bits(), "{text}");
        }
    }
}
