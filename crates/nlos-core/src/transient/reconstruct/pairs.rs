//! Reconstruction of a [`PairedCapture`] (a laser spot and a sensor point per measurement):
//! laser scans through the non-confocal path, the direct sum over pairs, or the midpoint
//! approximation through the confocal paths (module docs of [`crate::transient::pairs`]).

use std::time::Instant;

use ndarray::Array3;
use num_complex::{Complex32, Complex64};
use rayon::prelude::*;

use crate::error::{NlosError, Result};
use crate::propagation::grid::Grid2;
use crate::propagation::kernel::cis_turns;
use crate::transient::capture::{Acquisition, Transient};
use crate::transient::pairs::{MidpointError, PairedCapture, PointGrid, midpoint_error};
use crate::transient::phasor::{FrequencyBand, Pulse, phasor_field_scaled};
use crate::transient::reconstruct::scaling::{pow2, scale_exponent, unscale_and_check};
use crate::transient::reconstruct::{
    DEFAULT_MEMORY_LIMIT, Depths, ReconMethod, ReconOptions, ReconstructionPlan, reconstruct,
};

/// Default most terms (voxels × pairs × kept frequencies) of [`PairMethod::Direct`]: about a
/// minute on two cores.
pub const DEFAULT_MAX_PAIR_TERMS: u64 = 20_000_000_000;

/// How a paired capture is reconstructed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairMethod {
    /// Laser scans if the capture has them, else the direct sum if within its term limit, else
    /// the midpoint approximation (with its error bound); a confocal capture (every spot on its
    /// sensor point) goes to the midpoint path, which is then exact. With a tolerance, the
    /// midpoint path is taken first wherever its bound meets it.
    Auto,
    /// One non-confocal reconstruction per laser spot, the fields summed
    /// ([`PairedCapture::laser_scans`]).
    LaserScans,
    /// The discrete phasor-field sum over every pair, in f64.
    Direct,
    /// The confocal capture at the pair midpoints ([`PairedCapture::midpoints`]).
    Midpoint,
}

impl PairMethod {
    /// A short name (`auto`, `laser-scans`, `direct`, `midpoint`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::LaserScans => "laser-scans",
            Self::Direct => "direct",
            Self::Midpoint => "midpoint",
        }
    }
}

/// Options of [`reconstruct_pairs`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct PairOptions {
    /// Method (default [`PairMethod::Auto`]).
    pub method: PairMethod,
    /// Method of the confocal reconstruction of [`PairMethod::Midpoint`] (default
    /// [`ReconMethod::Auto`]).
    pub confocal_method: ReconMethod,
    /// Relative pulse-spectrum threshold of the kept frequencies.
    pub threshold: f64,
    /// Output window; `None`: the laser scans' sensor grid, the midpoint grid, or (direct) the
    /// grid the sensor points span. Laser scans and midpoints need the spacing of their grid.
    pub output: Option<Grid2>,
    /// Refuse above this estimate (bytes).
    pub memory_limit_bytes: u64,
    /// Most terms of [`PairMethod::Direct`].
    pub max_direct_terms: u64,
    /// Also return the complex field.
    pub keep_field: bool,
    /// With [`PairMethod::Auto`]: take the midpoint path where its bound is below this.
    pub tolerance: Option<f64>,
    /// Also predict the error ([`PairReconstruction::predicted_error`]); costs about one more
    /// pass over the phasor field per laser scan or midpoint capture.
    pub predict: bool,
}

impl Default for PairOptions {
    fn default() -> Self {
        Self {
            method: PairMethod::Auto,
            confocal_method: ReconMethod::Auto,
            threshold: ReconOptions::default().threshold,
            output: None,
            memory_limit_bytes: DEFAULT_MEMORY_LIMIT,
            max_direct_terms: DEFAULT_MAX_PAIR_TERMS,
            keep_field: false,
            tolerance: None,
            predict: false,
        }
    }
}

impl PairOptions {
    /// Sets [`PairOptions::method`].
    #[must_use]
    pub fn with_method(mut self, method: PairMethod) -> Self {
        self.method = method;
        self
    }

    /// Sets [`PairOptions::confocal_method`].
    #[must_use]
    pub fn with_confocal_method(mut self, method: ReconMethod) -> Self {
        self.confocal_method = method;
        self
    }

    /// Sets [`PairOptions::output`].
    #[must_use]
    pub fn with_output(mut self, output: Option<Grid2>) -> Self {
        self.output = output;
        self
    }

    /// Sets [`PairOptions::keep_field`].
    #[must_use]
    pub fn with_keep_field(mut self, keep_field: bool) -> Self {
        self.keep_field = keep_field;
        self
    }

    /// Sets [`PairOptions::tolerance`].
    #[must_use]
    pub fn with_tolerance(mut self, tolerance: Option<f64>) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// Sets [`PairOptions::threshold`].
    #[must_use]
    pub fn with_threshold(mut self, threshold: f64) -> Self {
        self.threshold = threshold;
        self
    }

    /// Sets [`PairOptions::predict`].
    #[must_use]
    pub fn with_predict(mut self, predict: bool) -> Self {
        self.predict = predict;
        self
    }

    /// Sets [`PairOptions::max_direct_terms`].
    #[must_use]
    pub fn with_max_direct_terms(mut self, terms: u64) -> Self {
        self.max_direct_terms = terms;
        self
    }

    /// Sets [`PairOptions::memory_limit_bytes`].
    #[must_use]
    pub fn with_memory_limit_bytes(mut self, bytes: u64) -> Self {
        self.memory_limit_bytes = bytes;
        self
    }
}

/// The midpoint path's record.
#[derive(Debug, Clone, PartialEq)]
pub struct MidpointReport {
    /// The bound of the approximation (over the depths and kept frequencies).
    pub error: MidpointError,
    /// Share of the midpoint grid's nodes reached.
    pub fill: f64,
    /// Pairs summed into a node another pair reached.
    pub merged: usize,
    /// The confocal plan that ran (its own predicted error is
    /// [`ReconstructionPlan::predicted_error`]).
    pub plan: ReconstructionPlan,
}

/// The result of [`reconstruct_pairs`].
#[derive(Debug, Clone)]
pub struct PairReconstruction {
    /// `|U|²`, shape `(nz, ny, nx)` on [`PairReconstruction::output`] (unnormalised; the three
    /// methods share the direct sum's units).
    pub intensity: Array3<f32>,
    /// `U` if asked for.
    pub field: Option<Array3<Complex32>>,
    /// The method that ran.
    pub method: PairMethod,
    /// Why.
    pub reason: String,
    /// The kept frequencies.
    pub band: FrequencyBand,
    /// The depths (m).
    pub depths: Vec<f64>,
    /// The output grid.
    pub output: Grid2,
    /// Laser scans reconstructed (laser-scans method), else 0.
    pub scans: usize,
    /// The midpoint path's bound, fill and plan (midpoint method).
    pub midpoint: Option<MidpointReport>,
    /// Predicted relative L2 error of the field against the direct sum over pairs (with
    /// [`PairOptions::predict`]; `None` for the direct sum itself, and without it):
    /// laser scans `Σ_k η_k‖U_k‖ / ‖Σ_k U_k‖`, `η_k` each non-confocal plan's capture-weighted
    /// prediction; midpoint: [`MidpointError::total`] plus the confocal plan's capture-weighted
    /// prediction (the midpoint bound is per term, relative to a perfect focus).
    pub predicted_error: Option<f64>,
    /// What the prediction is, or why there is none.
    pub predicted_reason: String,
    /// Wall-clock time (s).
    pub total_s: f64,
}

/// Reconstructs `capture` with virtual pulse `pulse` into `depths` (see [`PairMethod`]).
pub fn reconstruct_pairs(
    capture: &PairedCapture,
    pulse: &Pulse,
    depths: Depths,
    options: &PairOptions,
) -> Result<PairReconstruction> {
    let t = Instant::now();
    let zs = depths.values()?;
    let band = FrequencyBand::new(pulse, capture.nt(), capture.bin_m(), options.threshold)?;
    let f_max = *band.freqs.last().unwrap_or(&band.freqs[0]);
    let mid_err = midpoint_error(capture.max_half_separation_m(), zs[0], f_max.max(1e-300))?;
    let (method, reason, scans) = choose(capture, &band, &zs, options, &mid_err)?;
    let recon_opts = |output: Option<Grid2>| {
        ReconOptions::default()
            .with_threshold(options.threshold)
            .with_output(output)
            .with_memory_limit_bytes(options.memory_limit_bytes)
            .with_keep_field(true)
    };
    let (field, output, n_scans, midpoint, predicted_error, why) = match method {
        PairMethod::LaserScans => {
            let scans = scans.unwrap_or_default();
            let first = scans
                .first()
                .ok_or_else(|| NlosError::Internal("laser-scans path without scans".into()))?;
            let output = options.output.unwrap_or(*first.grid());
            let mut sum: Option<Array3<Complex32>> = None;
            let mut bound = 0.0;
            for s in &scans {
                let o = recon_opts(Some(output)).with_method(ReconMethod::NonConfocal);
                let plan = ReconstructionPlan::new(s, pulse, depths, &o)?;
                let r = reconstruct(s, &plan, None)?;
                let f = r
                    .field
                    .ok_or_else(|| NlosError::Internal("laser scan field".into()))?;
                if options.predict {
                    bound += plan.predicted_error_for(s)?.relative_l2 * l2(&f);
                }
                match sum.as_mut() {
                    Some(acc) => *acc += &f,
                    None => sum = Some(f),
                }
            }
            let f = sum.ok_or_else(|| NlosError::Internal("no laser scans".into()))?;
            let predicted = options.predict.then(|| bound / l2(&f));
            let why = "Σ_k η_k‖U_k‖/‖ΣU_k‖ over the laser scans, η_k each non-confocal \
                       plan's capture-weighted prediction against the direct sum";
            (f, output, scans.len(), None, predicted, why)
        }
        PairMethod::Midpoint => {
            let mid = capture.midpoints()?;
            let output = options.output.unwrap_or(*mid.transient.grid());
            let o = recon_opts(Some(output)).with_method(options.confocal_method);
            let plan = ReconstructionPlan::new(&mid.transient, pulse, depths, &o)?;
            let r = reconstruct(&mid.transient, &plan, None)?;
            let mut f = r
                .field
                .ok_or_else(|| NlosError::Internal("midpoint field".into()))?;
            let ratio = mid.area_ratio as f32;
            f.par_mapv_inplace(|u| u * ratio);
            let predicted = if options.predict {
                Some(mid_err.total + plan.predicted_error_for(&mid.transient)?.relative_l2)
            } else {
                None
            };
            let why = "the midpoint bound (per term, relative to a perfect focus) plus the \
                       confocal plan's capture-weighted prediction";
            let report = MidpointReport {
                error: mid_err,
                fill: mid.fill,
                merged: mid.merged,
                plan,
            };
            (f, output, 0, Some(report), predicted, why)
        }
        PairMethod::Direct => {
            let output = match options.output {
                Some(g) => g,
                None => sensor_grid(capture)?,
            };
            return direct(capture, band, zs, output, options, reason, t);
        }
        PairMethod::Auto => return Err(NlosError::Internal("unresolved pair method".into())),
    };
    let intensity = checked_intensity(&field)?;
    Ok(PairReconstruction {
        intensity,
        field: options.keep_field.then_some(field),
        method,
        reason,
        band,
        depths: zs,
        output,
        scans: n_scans,
        midpoint,
        predicted_error,
        predicted_reason: if options.predict {
            why.into()
        } else {
            "not asked for".into()
        },
        total_s: t.elapsed().as_secs_f64(),
    })
}

/// The method to run, why, and the laser scans when they run.
fn choose(
    capture: &PairedCapture,
    band: &FrequencyBand,
    zs: &[f64],
    options: &PairOptions,
    mid_err: &MidpointError,
) -> Result<(PairMethod, String, Option<Vec<Transient>>)> {
    let terms = direct_terms(capture, band, zs, options)?;
    match options.method {
        PairMethod::LaserScans => match capture.laser_scans() {
            Some(s) => Ok((PairMethod::LaserScans, "asked for".into(), Some(s))),
            None => Err(NlosError::InvalidParameter {
                name: "pair method",
                value: "laser-scans".into(),
                range: "a capture whose sensor points fill one regular grid per laser spot \
                        (exhaustive); use direct or midpoint",
            }),
        },
        PairMethod::Direct => {
            check_terms(terms, options)?;
            Ok((PairMethod::Direct, "asked for".into(), None))
        }
        PairMethod::Midpoint => Ok((PairMethod::Midpoint, "asked for".into(), None)),
        PairMethod::Auto => {
            if capture.is_confocal() && capture.midpoint_grid().is_ok() {
                return Ok((
                    PairMethod::Midpoint,
                    "every laser spot is its sensor point: the midpoint capture is exact".into(),
                    None,
                ));
            }
            if let Some(tol) = options.tolerance
                && mid_err.total <= tol
                && capture.midpoint_grid().is_ok()
            {
                return Ok((
                    PairMethod::Midpoint,
                    format!(
                        "the midpoint bound {:.3e} meets the tolerance {tol:e}",
                        mid_err.total
                    ),
                    None,
                ));
            }
            if let Some(s) = capture.laser_scans() {
                return Ok((
                    PairMethod::LaserScans,
                    format!("{} laser spots, each with a full sensor grid", s.len()),
                    Some(s),
                ));
            }
            if terms <= options.max_direct_terms {
                return Ok((
                    PairMethod::Direct,
                    format!("no laser scans; {terms} direct terms within the limit"),
                    None,
                ));
            }
            if capture.midpoint_grid().is_ok() {
                return Ok((
                    PairMethod::Midpoint,
                    format!(
                        "no laser scans and {terms} direct terms above the limit {}: the \
                         midpoint approximation, bound {:.3e}",
                        options.max_direct_terms, mid_err.total
                    ),
                    None,
                ));
            }
            Err(too_many_terms(terms, options))
        }
    }
}

/// Voxels × pairs × kept frequencies of the direct sum.
fn direct_terms(
    capture: &PairedCapture,
    band: &FrequencyBand,
    zs: &[f64],
    options: &PairOptions,
) -> Result<u64> {
    let (ny, nx) = match options.output {
        Some(g) => g.shape(),
        None => sensor_grid(capture).map(|g| g.shape()).unwrap_or((1, 1)),
    };
    Ok((zs.len() * ny * nx) as u64 * capture.len() as u64 * band.len() as u64)
}

fn check_terms(terms: u64, options: &PairOptions) -> Result<()> {
    if terms > options.max_direct_terms {
        return Err(too_many_terms(terms, options));
    }
    Ok(())
}

fn too_many_terms(terms: u64, options: &PairOptions) -> NlosError {
    NlosError::TooLarge {
        what: "direct sum over pairs (voxels × pairs × frequencies, × 16 bytes)",
        needed_bytes: terms.saturating_mul(16),
        limit_bytes: options.max_direct_terms.saturating_mul(16),
    }
}

/// The grid the distinct sensor points span (holes allowed).
fn sensor_grid(capture: &PairedCapture) -> Result<Grid2> {
    let xy: Vec<[f64; 2]> = capture.sensors().iter().map(|s| [s[0], s[1]]).collect();
    PointGrid::of(&xy)
        .map(|g| g.grid)
        .map_err(|detail| NlosError::InvalidParameter {
            name: "sensor points (m) as the default output grid",
            value: detail,
            range: "points on a regular grid, or give the output window",
        })
}

/// `|U|²`, refusing a non-finite value (an f32 overflow of the summed field).
fn checked_intensity(field: &Array3<Complex32>) -> Result<Array3<f32>> {
    let intensity = field.mapv(|u| u.norm_sqr());
    if intensity.iter().any(|v| !v.is_finite()) {
        return Err(NlosError::OutOfRange {
            what: "reconstructed intensity",
            detail: "the summed field leaves the f32 range: scale the capture's counts down".into(),
        });
    }
    Ok(intensity)
}

/// [`PairMethod::Direct`]: per voxel `v`, `Σ_i a Σ_q P_i(f_q) e^{j2πf_q(|v − l_i| + |v − s_i|)}
/// / |v − s_i|` in f64 (`a` the cell area), the phase stepped over the consecutive kept bins
/// from two f64 seeds per pair and voxel.
fn direct(
    capture: &PairedCapture,
    band: FrequencyBand,
    zs: Vec<f64>,
    output: Grid2,
    options: &PairOptions,
    reason: String,
    t: Instant,
) -> Result<PairReconstruction> {
    let p = capture.len();
    let nt = capture.nt();
    let nf = band.len();
    let (nyo, nxo) = output.shape();
    let nz = zs.len();
    let mem = (nz * nyo * nxo) as u64 * 16 + (p * nf) as u64 * 24 + (p * nt) as u64 * 4;
    if mem > options.memory_limit_bytes {
        return Err(NlosError::TooLarge {
            what: "direct sum over pairs (field, phasors)",
            needed_bytes: mem,
            limit_bytes: options.memory_limit_bytes,
        });
    }
    // The temporal spectra through the shared phasor code: the pairs as a 1 × P "wall".
    let e = scale_exponent(capture.data().iter().fold(0.0f32, |m, &v| m.max(v.abs())));
    let rows = capture
        .data()
        .to_owned()
        .into_shape_with_order((1, p, nt))
        .map_err(|e| NlosError::Internal(format!("pairs as a row ({e})")))?;
    let proxy = Transient::new(
        rows,
        Grid2::new(
            crate::propagation::grid::Grid1::centered(p, 1.0)?,
            crate::propagation::grid::Grid1::centered(1, 1.0)?,
        ),
        capture.t0_m(),
        capture.bin_m(),
        Acquisition::Confocal,
    )?;
    let pf = phasor_field_scaled(&proxy, &band, pow2(-e))?;
    // P[i·nf + q] in f64.
    let mut phasor = vec![Complex64::new(0.0, 0.0); p * nf];
    for q in 0..nf {
        for i in 0..p {
            let v = pf.data[[q, 0, i]];
            phasor[i * nf + q] = Complex64::new(f64::from(v.re), f64::from(v.im));
        }
    }
    let consecutive = band.bins.windows(2).all(|w| w[1] == w[0] + 1);
    let (f0, df) = (
        band.freqs[0],
        band.freqs.get(1).map_or(0.0, |f| f - band.freqs[0]),
    );
    let freqs = &band.freqs;
    let cell = capture.cell_area_m2();
    let (lasers, sensors) = (capture.lasers(), capture.sensors());
    let (ox, oy) = (output.x.coords(), output.y.coords());
    let values: Vec<Complex32> = (0..nz * nyo * nxo)
        .into_par_iter()
        .map(|v| {
            let (d, yo, xo) = (v / (nyo * nxo), (v / nxo) % nyo, v % nxo);
            let pt = [ox[xo], oy[yo], zs[d]];
            let mut acc = Complex64::new(0.0, 0.0);
            for i in 0..p {
                let rs = dist(pt, sensors[i]);
                let path = dist(pt, lasers[i]) + rs;
                let pi = &phasor[i * nf..(i + 1) * nf];
                let mut s = Complex64::new(0.0, 0.0);
                if consecutive {
                    let step = cis_turns(df * path);
                    let mut c = cis_turns(f0 * path);
                    for &w in pi {
                        s += w * c;
                        c *= step;
                    }
                } else {
                    for (w, &f) in pi.iter().zip(freqs) {
                        s += w * cis_turns(f * path);
                    }
                }
                acc += s / rs;
            }
            let u = acc * cell;
            Complex32::new(u.re as f32, u.im as f32)
        })
        .collect();
    let mut field = Array3::from_shape_vec((nz, nyo, nxo), values)
        .map_err(|e| NlosError::Internal(format!("direct field shape ({e})")))?;
    let mut intensity = checked_intensity(&field)?;
    unscale_and_check(&mut intensity, Some(&mut field), e)?;
    Ok(PairReconstruction {
        intensity,
        field: options.keep_field.then_some(field),
        method: PairMethod::Direct,
        reason,
        band,
        depths: zs,
        output,
        scans: 0,
        midpoint: None,
        predicted_error: None,
        predicted_reason: "the direct sum over pairs is the reference (f64 sums; f32 temporal \
                           spectra)"
            .into(),
        total_s: t.elapsed().as_secs_f64(),
    })
}

/// `‖u‖₂` in f64.
fn l2(u: &Array3<Complex32>) -> f64 {
    u.iter()
        .map(|v| f64::from(v.norm_sqr()))
        .sum::<f64>()
        .sqrt()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
