//! `nlos reconstruct --tolerance / --explain`: the methods considered for a capture, each with
//! its predicted error ([`ReconstructionPlan::predicted_error`]) and cost, and the choice: with
//! `--method auto` and a tolerance, the first of confocal-fast and confocal-exact (in that
//! order of cost) predicted to meet it.

use std::time::Instant;

use anyhow::{Result, anyhow};
use nlos_core::transient::capture::{Acquisition, Transient};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    Depths, ReconMethod, ReconOptions, ReconPredictedError, ReconstructionPlan,
};
use serde::Serialize;

use crate::args::ReconMethodArg;
use crate::commands::transient::plan_for;
use crate::report::finite;
use nlos_cli::io::capture::CaptureMeta;

/// `predicted_error` in the JSON report of `nlos reconstruct`.
#[derive(Debug, Clone, Serialize)]
pub struct PredictedReport {
    /// Predicted `‖U − U_ref‖ / ‖U_ref‖` of the complex field (`null`: no prediction).
    pub relative_l2: Option<f64>,
    pub discretisation: Option<f64>,
    pub rounding: Option<f64>,
    /// Predicted relative L2 error of the intensity volume `|U|²`.
    pub intensity_relative_l2: Option<f64>,
    pub reference: &'static str,
    /// `capture` (the discretisation part evaluated on this capture's phasor field) or `white`.
    pub weighting: &'static str,
    /// Where the discretisation prediction is largest.
    pub worst_frequency_cycles_per_m: f64,
    pub worst_depth_m: f64,
    /// (frequency, depth) pairs evaluated.
    pub pairs_evaluated: usize,
    /// Time the prediction took (s).
    pub time_s: f64,
}

impl PredictedReport {
    /// The prediction of `plan` for the capture `transient`, timed.
    pub fn of(plan: &ReconstructionPlan, transient: &Transient) -> Result<Self> {
        let t = Instant::now();
        let e = plan.predicted_error_for(transient)?;
        Ok(Self::new(&e, t.elapsed().as_secs_f64()))
    }

    /// The prediction of `plan` from the plan alone (white input: an upper estimate, without the
    /// capture's counts), timed.
    pub fn white(plan: &ReconstructionPlan) -> Self {
        let t = Instant::now();
        let e = plan.predicted_error();
        Self::new(&e, t.elapsed().as_secs_f64())
    }

    fn new(p: &ReconPredictedError, time_s: f64) -> Self {
        Self {
            relative_l2: finite(p.relative_l2),
            discretisation: finite(p.discretisation),
            rounding: finite(p.rounding),
            intensity_relative_l2: finite(p.intensity_relative_l2),
            reference: ReconPredictedError::REFERENCE,
            weighting: p.weighting.name(),
            worst_frequency_cycles_per_m: p.worst_frequency_cycles_per_m,
            worst_depth_m: p.worst_depth_m,
            pairs_evaluated: p.evaluated,
            time_s,
        }
    }
}

/// One method considered, in the JSON report's `candidates`.
#[derive(Debug, Clone, Serialize)]
pub struct CandidateReport {
    pub method: &'static str,
    pub predicted_error: Option<f64>,
    /// 2D FFTs of the padded size the method runs (its main cost).
    pub padded_ffts: usize,
    pub memory_bytes: u64,
    pub chosen: bool,
}

/// The plan chosen, with its prediction, the candidates and why.
pub struct Choice {
    pub plan: ReconstructionPlan,
    pub predicted: PredictedReport,
    pub candidates: Vec<CandidateReport>,
    pub why: String,
    /// Set when a tolerance was asked for and the chosen plan is predicted above it.
    pub warning: Option<String>,
}

/// 2D FFTs of the padded size a plan runs: the phasor planes' spectra, then per depth one
/// inverse FFT (the fast path) or one kernel FFT per frequency and one inverse FFT per
/// (frequency, depth) or per depth.
fn padded_ffts(plan: &ReconstructionPlan) -> usize {
    let (nf, nz) = (plan.band().len(), plan.depths().len());
    match plan.method() {
        ReconMethod::ConfocalExact => nf + nf * nz + nz,
        ReconMethod::NonConfocal => nf + nf * nz,
        _ => nf + nz,
    }
}

/// What [`choose`] chooses from.
pub struct Request<'a> {
    pub method: ReconMethodArg,
    pub tolerance: Option<f64>,
    pub meta: &'a CaptureMeta,
    pub pulse: &'a Pulse,
    pub depths: Depths,
    pub options: &'a ReconOptions,
    /// Bytes a candidate's reconstruction may take (the memory limit less the capture and
    /// the outputs).
    pub memory_room: u64,
}

/// Chooses the plan (see the module docs); `plan` is the one `--method` gave, `transient` the
/// capture it was made for (the predictions are for its phasor field).
pub fn choose(r: &Request<'_>, plan: ReconstructionPlan, transient: &Transient) -> Result<Choice> {
    let tolerance = r.tolerance;
    let meta = r.meta;
    let mut plans = vec![plan];
    let search = r.method == ReconMethodArg::Auto
        && tolerance.is_some()
        && meta.acquisition == Acquisition::Confocal;
    let mut left_out = None;
    if search {
        let exact = plan_for(
            meta,
            r.pulse,
            r.depths,
            &r.options.with_method(ReconMethod::ConfocalExact),
        )
        .map_err(|e| anyhow!("cannot plan confocal-exact: {e}"))?;
        if exact.memory_bytes() <= r.memory_room {
            plans.push(exact);
        } else {
            left_out = Some(format!(
                "confocal-exact left out: it needs {} bytes, above the {} the memory limit leaves",
                exact.memory_bytes(),
                r.memory_room
            ));
        }
    }
    // The capture's spectra once: fast and exact share the band and the padding.
    let t = Instant::now();
    let spectra = plans[0]
        .capture_spectra(transient)
        .map_err(|e| anyhow!("cannot sample the capture's phasor field: {e}"))?;
    let spectra_s = t.elapsed().as_secs_f64();
    let mut predicted = Vec::with_capacity(plans.len());
    for p in &plans {
        let t = Instant::now();
        let e = p
            .predicted_error_with(&spectra)
            .map_err(|e| anyhow!("cannot predict the error of {}: {e}", p.method().name()))?;
        predicted.push((e, spectra_s + t.elapsed().as_secs_f64()));
    }
    let meets = |e: &ReconPredictedError| tolerance.is_none_or(|t| e.relative_l2 <= t);
    let pick = predicted
        .iter()
        .position(|(e, _)| meets(e))
        .unwrap_or_else(|| {
            // None meets the tolerance: the one predicted closest to it.
            (0..predicted.len())
                .min_by(|&a, &b| {
                    predicted[a]
                        .0
                        .relative_l2
                        .total_cmp(&predicted[b].0.relative_l2)
                })
                .unwrap_or(0)
        });
    let why = match (tolerance, search) {
        (Some(t), true) if meets(&predicted[pick].0) => format!(
            "the first of confocal-fast, confocal-exact (in order of cost) predicted to meet \
             --tolerance {t:e}"
        ),
        (Some(t), true) => {
            format!("none is predicted to meet --tolerance {t:e}: the one predicted most accurate")
        }
        _ => format!("--method {}: {}", method_name(r.method), plans[0].reason()),
    };
    let why = match left_out {
        Some(l) => format!("{why}; {l}"),
        None => why,
    };
    let warning = tolerance.filter(|_| !meets(&predicted[pick].0)).map(|t| {
        format!(
            "{} is predicted to differ from the discrete phasor-field integral by {:.2e} \
             (relative L2 of the field), above --tolerance {t:e}{}",
            plans[pick].method().name(),
            predicted[pick].0.relative_l2,
            if search {
                ""
            } else if meta.acquisition == Acquisition::Confocal {
                "; --method auto (or exact) with --tolerance chooses by prediction"
            } else {
                ""
            }
        )
    });
    let candidates = plans
        .iter()
        .zip(&predicted)
        .enumerate()
        .map(|(i, (p, (e, _)))| CandidateReport {
            method: p.method().name(),
            predicted_error: finite(e.relative_l2),
            padded_ffts: padded_ffts(p),
            memory_bytes: p.memory_bytes(),
            chosen: i == pick,
        })
        .collect();
    let (e, time_s) = &predicted[pick];
    let report = PredictedReport::new(e, *time_s);
    let plan = plans.swap_remove(pick);
    Ok(Choice {
        plan,
        predicted: report,
        candidates,
        why,
        warning,
    })
}

fn method_name(m: ReconMethodArg) -> &'static str {
    match m {
        ReconMethodArg::Auto => "auto",
        ReconMethodArg::Fast => "fast",
        ReconMethodArg::Exact => "exact",
        ReconMethodArg::NonConfocal => "non-confocal",
    }
}

/// The `--explain` lines: the candidates, their predicted error and cost, the choice and why.
pub fn explain(c: &Choice) -> String {
    let mut s = String::from(
        "reconstruction methods considered (predicted error: relative L2 of the field against \
         the discrete phasor-field integral in f64):\n",
    );
    for k in &c.candidates {
        s.push_str(&format!(
            "  {} {:<14} predicted {:>9}  {} padded 2D FFTs, memory {:.1} MiB\n",
            if k.chosen { "*" } else { " " },
            k.method,
            k.predicted_error
                .map_or_else(|| "none".to_string(), |e| format!("{e:.2e}")),
            k.padded_ffts,
            k.memory_bytes as f64 / f64::from(1u32 << 20)
        ));
    }
    s.push_str(&format!(
        "  chosen: {} ({}); its prediction: discretisation {}, rounding {}, largest at f = \
         {:.3} cycles/m, z = {:.4} m",
        c.plan.method().name(),
        c.why,
        c.predicted
            .discretisation
            .map_or_else(|| "none".to_string(), |e| format!("{e:.2e}")),
        c.predicted
            .rounding
            .map_or_else(|| "none".to_string(), |e| format!("{e:.2e}")),
        c.predicted.worst_frequency_cycles_per_m,
        c.predicted.worst_depth_m
    ));
    s
}
