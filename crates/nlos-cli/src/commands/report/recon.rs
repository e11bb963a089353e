//! The reconstruction case of `nlos report`: a confocal capture of one known point, simulated,
//! reconstructed by each method and by the planner at the default tolerance, against the
//! discrete phasor-field integral summed directly in f64
//! ([`nlos_core::transient::reconstruct::direct_field`]: no FFT, no transfer function).

use std::time::Instant;

use anyhow::{Context, Result};
use nlos_core::Grid2;
use nlos_core::propagation::plan::DEFAULT_TOLERANCE;
use nlos_core::transient::capture::{
    Acquisition, Scatterer, SimOptions, SimScene, Transient, simulate,
};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    Depths, ReconMethod, ReconOptions, ReconstructionPlan, direct_field, reconstruct,
};
use num_complex::Complex64;

use nlos_core::metrics::rel_l2;

use super::{Entry, OwnCase, median};
use crate::report::finite;

/// Wall spacing (m), pulse wavelength (3 spacings) and cycles, time bins.
const SPACING_M: f64 = 0.02;
const LAMBDA_M: f64 = 0.06;
const CYCLES: f64 = 4.0;
const BIN_M: f64 = 0.005;
const NT: usize = 512;

fn plan(t: &Transient, method: ReconMethod, depths: Depths) -> Result<ReconstructionPlan> {
    let pulse = Pulse::new(LAMBDA_M, CYCLES)?;
    let opts = ReconOptions::default()
        .with_method(method)
        .with_keep_field(true);
    Ok(ReconstructionPlan::new(t, &pulse, depths, &opts)?)
}

/// The method `auto` takes at the default tolerance: the first of fast and exact predicted to
/// meet it (as `nlos reconstruct --tolerance`), else the one predicted most accurate.
fn by_tolerance(t: &Transient, depths: Depths) -> Result<ReconMethod> {
    let mut best = (ReconMethod::ConfocalFast, f64::INFINITY);
    let mut spectra = None;
    for m in [ReconMethod::ConfocalFast, ReconMethod::ConfocalExact] {
        let p = plan(t, m, depths)?;
        // Sampled once: both methods share the band and the padding.
        if spectra.is_none() {
            spectra = Some(p.capture_spectra(t)?);
        }
        let e = p
            .predicted_error_with(spectra.as_ref().context("sampled above")?)?
            .relative_l2;
        if e <= DEFAULT_TOLERANCE {
            return Ok(m);
        }
        if e < best.1 {
            best = (m, e);
        }
    }
    Ok(best.0)
}

/// Runs `method` (`Auto`: [`by_tolerance`]) `repeats` times (plan and reconstruction timed)
/// and scores it against `want`.
fn entry(
    t: &Transient,
    depths: Depths,
    method: ReconMethod,
    want: &ndarray::Array3<Complex64>,
    repeats: usize,
) -> Result<Entry> {
    let mut times = Vec::with_capacity(repeats);
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let m = if method == ReconMethod::Auto {
            by_tolerance(t, depths)?
        } else {
            method
        };
        let p = plan(t, m, depths)?;
        let rec = reconstruct(t, &p, None)?;
        times.push(start.elapsed().as_secs_f64());
        last = Some((p, rec));
    }
    let (p, rec) = last.context("no run")?;
    let field = rec.field.as_ref().context("the plan keeps the field")?;
    let error = rel_l2(field.iter().copied(), want.iter().copied());
    let predicted = p.predicted_error_for(t)?.relative_l2;
    Ok(Entry {
        method: method.name(),
        sampling: "point",
        precision: "f32",
        chosen: (method == ReconMethod::Auto).then(|| p.method().name().to_string()),
        error: finite(error),
        predicted_error: finite(predicted),
        note: None,
        wall_time_s: finite(median(times)),
        within_prediction: Some(error <= predicted),
        pareto: false,
    })
}

/// The case: a point 0.25 m (quick) or 0.3 m from a 12 × 12 (quick) or 20 × 20 wall at 2 cm.
pub fn case(quick: bool, repeats: usize) -> Result<OwnCase> {
    let (n, point, depths) = if quick {
        (12, [0.02, -0.03, 0.25], Depths::new(0.15, 0.35, 0.04))
    } else {
        (20, [0.05, -0.03, 0.30], Depths::new(0.15, 0.45, 0.03))
    };
    let wall = Grid2::square(n, SPACING_M)?;
    let scene = SimScene {
        points: vec![Scatterer {
            position: point,
            albedo: 1.0,
        }],
        planes: vec![],
    };
    let t = simulate(
        &scene,
        &wall,
        Acquisition::Confocal,
        &SimOptions::new(NT, BIN_M),
    )?;
    let want = direct_field(&t, &plan(&t, ReconMethod::ConfocalExact, depths)?)?;
    let entries = [
        ReconMethod::ConfocalFast,
        ReconMethod::ConfocalExact,
        ReconMethod::Auto,
    ]
    .into_iter()
    .map(|m| entry(&t, depths, m, &want, repeats))
    .collect::<Result<Vec<_>>>()?;
    Ok(OwnCase {
        name: "confocal-reconstruction".to_string(),
        description: format!(
            "confocal capture of a point at ({}, {}, {}) m, {n} x {n} wall at {SPACING_M} m, \
             pulse {LAMBDA_M} m / {CYCLES} cycles, {} depths",
            point[0],
            point[1],
            point[2],
            depths.values()?.len()
        ),
        reference: "the discrete phasor-field integral summed directly in f64 (complex field)",
        field_model: "capture",
        entries,
    })
}
