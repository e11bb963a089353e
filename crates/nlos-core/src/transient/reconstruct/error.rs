//! The predicted error of a reconstruction plan ([`ReconstructionPlan::predicted_error`]),
//! before it runs.
//!
//! **Reference**: the discrete phasor-field integral (paper Eq. 14) as the capture defines it —
//! per kept frequency `f`, the phasor field on the point-sampled wall times the kernel
//! `e^{j2πKr}/r` (`K = 2f` confocal, `f` non-confocal) sampled at every wall-to-voxel offset,
//! times the cell area, summed in f64 (the non-confocal illumination phase is a unit-modulus
//! factor per voxel and frequency and does not change the relative error).
//!
//! Each method computes, per frequency and depth, `U = Σ_w P(w) K(v − w)` with an *effective
//! kernel* `K`: the f32-rounded point samples (`confocal-exact`), or the inverse DFT over the
//! padded grid of the band-limited transfer function `j e^{j2πqz}/q` that the spectral paths
//! multiply by (`confocal-fast`, `non-confocal`; the same entries, evanescent cut and per-depth
//! band limit, built by the same code), at the lowest kept frequency, the one the pulse weights
//! most and the highest, each at the first and the last depth (the band limit cuts most at the
//! deepest plane and at the highest frequency), against the point samples `g`:
//!
//! - **white** ([`ReconstructionPlan::predicted_error`], from the plan alone): as for a
//!   propagation plan under the `cells` model ([`crate::propagation::error`]), the white-input
//!   expectation `η² = Σ_t c_t |K_t − g_t|² / Σ_t c_t |g_t|²` over every wall-to-voxel offset
//!   `t` (`c_t` its number of wall/voxel pairs), times
//!   [`WHITE_MARGIN`]; the largest over the pairs.
//!   An upper estimate: a white field has much energy near the evanescent cut-off, where the
//!   transfer function's `1/q` differs most from the sampled kernel, and a scene's has little
//!   (1.3–3.1 predicted where 0.07–0.95 was measured, `tests/tests/reconstruct_error.rs`).
//! - **capture** ([`ReconstructionPlan::predicted_error_for`]): the capture's own phasor field
//!   `P` at those frequencies (direct temporal sums), and per pair the error `P ⊛ (K − g)` and
//!   the reference `P ⊛ g` on the output window (padded FFTs); `WHITE_MARGIN ·
//!   √(Σ‖e‖² / Σ‖r‖²)` over the pairs, so that frequencies the pulse weights little count as
//!   little as they do in the volume. The margin covers the frequencies and depths between the
//!   pairs (measured/estimate up to 0.96 in the sweep, 1.8 on the shipped real capture).
//!
//! **Rounding** (f32 work buffers): `u₃₂ (32 + 4 log₂ P + n_f) A` for the FFTs and the sum over
//! the `n_f` kept frequencies (`P` the padded size, `A ≥ 1` the ratio of the padded output's
//! energy to the window's for a white input), `2 u₃₂` for the phasor field's and the output's
//! narrowing, and for the spectral paths the stepped phase's drift between re-seeds
//! ([`RESEED_INTERVAL`], below 2.7e-6).

use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::FftDirection;

use crate::error::{NlosError, Result};
use crate::math::buffers::fft2;
use crate::propagation::error::WHITE_MARGIN;
use crate::propagation::kernel::cis_turns;
use crate::transient::capture::Transient;
use crate::transient::reconstruct::backend::phasor_weights;
use crate::transient::reconstruct::exact::padded_offsets;
use crate::transient::reconstruct::lanes::Geometry;
use crate::transient::reconstruct::plan::lane_scale;
use crate::transient::reconstruct::{RESEED_INTERVAL, ReconMethod, ReconstructionPlan};

/// Unit round-off of f32.
const U32: f64 = f32::EPSILON as f64 / 2.0;

/// The stepped phase's drift between re-seeds (module docs of [`super`]): `2·16·√2·2⁻²⁴`.
const STEPPING_DRIFT: f64 = 2.0 * RESEED_INTERVAL as f64 * std::f64::consts::SQRT_2 * U32;

/// The predicted relative L2 error of a reconstruction's complex field `U` (see the
/// [module docs](self)).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ReconPredictedError {
    /// `discretisation + rounding`: the predicted `‖U − U_ref‖ / ‖U_ref‖`.
    pub relative_l2: f64,
    /// The effective kernel's predicted difference from the point-sampled kernel.
    pub discretisation: f64,
    /// f32 rounding of the FFTs, the frequency sum and the stepped phase.
    pub rounding: f64,
    /// The predicted relative L2 error of the intensity `|U|²`: `2η + η²`.
    pub intensity_relative_l2: f64,
    /// Frequency (cycles/m of path) of the largest discretisation prediction.
    pub worst_frequency_cycles_per_m: f64,
    /// Depth (m) of the largest discretisation prediction.
    pub worst_depth_m: f64,
    /// The (frequency, depth) pairs evaluated.
    pub evaluated: usize,
    /// What input the discretisation part assumes.
    pub weighting: Weighting,
}

/// The input a reconstruction's discretisation prediction assumes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weighting {
    /// A white phasor field (independent random phases): an upper estimate for a real scene,
    /// whose phasor field has little energy near the evanescent cut-off where the transfer
    /// function's `1/q` differs most from the sampled kernel.
    White,
    /// The capture's own phasor field at the evaluated frequencies: the error of those
    /// (frequency, depth) pairs on this capture, computed on the output window.
    Capture,
}

impl Weighting {
    /// `white` or `capture`.
    pub fn name(self) -> &'static str {
        match self {
            Self::White => "white",
            Self::Capture => "capture",
        }
    }
}

impl ReconPredictedError {
    /// What the prediction is measured against.
    pub const REFERENCE: &'static str = "the discrete phasor-field integral: the kernel e^{j2πKr}/r \
         point-sampled at every wall-to-voxel offset, summed in f64";
}

/// Per-axis pair counts `c` of the padded offsets `0..n` (`None`: unused), for `nin` wall and
/// `nout` output samples: offset index `m` (output minus wall) has `#{o : 0 ≤ o < nout,
/// 0 ≤ o − m < nin}` pairs.
fn pair_counts(n: usize, nin: usize, nout: usize) -> Vec<f64> {
    (0..n)
        .map(|a| {
            let m = if a < nout {
                a as i64
            } else if a + nin > n {
                a as i64 - n as i64
            } else {
                return 0.0;
            };
            let hi = (nout as i64).min(nin as i64 + m);
            let lo = m.max(0);
            (hi - lo).max(0) as f64
        })
        .collect()
}

/// The effective kernel and reference of one (frequency, depth) pair on the padded grid
/// (row-major `(npy, npx)`).
struct Kernels {
    /// The plan's method's effective kernel.
    eff: Vec<Complex64>,
    /// Its 2D DFT where the method builds it as a spectrum (the transfer-function paths).
    eff_spectrum: Option<Vec<Complex64>>,
    /// The point-sampled reference kernel, times the cell area.
    g: Vec<Complex64>,
}

/// The [`Kernels`] of the plan's method at frequency `f` and depth `z`.
fn kernels(plan: &ReconstructionPlan, geo: &Geometry, f: f64, z: f64) -> Kernels {
    let (npy, npx) = (geo.npy, geo.npx);
    let offx = padded_offsets(npx, geo.nx, geo.nxo, geo.dx, geo.shift.0);
    let offy = padded_offsets(npy, geo.ny, geo.nyo, geo.dy, geo.shift.1);
    let kk = lane_scale(plan.method) * f;
    let cell = geo.dx * geo.dy;
    let zero = Complex64::new(0.0, 0.0);
    let mut g = vec![zero; npy * npx];
    for (a, oy) in offy.iter().enumerate() {
        for (b, ox) in offx.iter().enumerate() {
            if let (Some(y), Some(x)) = (oy, ox) {
                let r = (x * x + y * y + z * z).sqrt();
                g[a * npx + b] = cis_turns(kk * r) * (cell / r);
            }
        }
    }
    if plan.method == ReconMethod::ConfocalExact {
        let eff = g
            .iter()
            .map(|c| Complex64::new(f64::from(c.re as f32), f64::from(c.im as f32)))
            .collect();
        return Kernels {
            eff,
            eff_spectrum: None,
            g,
        };
    }
    let mut h = vec![zero; npy * npx];
    for ky in 0..npy {
        for kx in 0..npx {
            if let Some(e) = geo.entry(kk, kx, ky, &[z]) {
                h[ky * npx + kx] = e.transfer * cis_turns(e.q * z);
            }
        }
    }
    let mut eff = h.clone();
    fft2(&mut eff, npy, npx, FftDirection::Inverse);
    let s = 1.0 / (npy * npx) as f64;
    eff.iter_mut().for_each(|v| *v *= s);
    Kernels {
        eff,
        eff_spectrum: Some(h),
        g,
    }
}

/// The kept frequencies evaluated (indices): the lowest, the one the pulse weights most, and
/// the highest (without repeats).
fn evaluated_bins(plan: &ReconstructionPlan) -> Vec<usize> {
    let w = &plan.band.weights;
    let peak = (0..w.len())
        .max_by(|&a, &b| w[a].abs().total_cmp(&w[b].abs()))
        .unwrap_or(0);
    let mut qs = vec![0, peak, w.len().saturating_sub(1)];
    qs.dedup();
    qs
}

/// A capture's phasor field at the frequencies a prediction evaluates, zero-padded and
/// transformed ([`ReconstructionPlan::capture_spectra`]); plans of one capture with the same
/// kept band and padding (its fast and exact plans) share it
/// ([`ReconstructionPlan::predicted_error_with`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureSpectra {
    /// The kept-band indices evaluated.
    bins: Vec<usize>,
    /// Their temporal frequency bins (FFT indices), to recognise the band.
    fft_bins: Vec<usize>,
    /// The padded grid `(npy, npx)`.
    padded: (usize, usize),
    /// One 2D DFT (row-major) per evaluated frequency.
    planes: Vec<Vec<Complex64>>,
}

impl CaptureSpectra {
    /// Whether these spectra serve `plan`'s prediction.
    fn serves(&self, plan: &ReconstructionPlan) -> bool {
        let bins = evaluated_bins(plan);
        self.padded == plan.padded
            && self.bins == bins
            && self
                .fft_bins
                .iter()
                .zip(&bins)
                .all(|(&b, &q)| plan.band.bins.get(q) == Some(&b))
    }
}

/// The phasor field on the wall at the evaluated frequencies ([`evaluated_bins`]),
/// zero-padded to the plan's padded grid and transformed (2D DFT, row-major): direct temporal
/// sums in f64 of the plan's weights (the capture checked against the plan).
pub(super) fn capture_spectra(
    transient: &Transient,
    plan: &ReconstructionPlan,
) -> Result<CaptureSpectra> {
    let geo = Geometry::new(plan);
    let w = phasor_weights(transient, plan)?;
    let data = transient.data();
    let (ny, nx, nt) = data.dim();
    let qs = evaluated_bins(plan);
    let nq = qs.len();
    // Each evaluated frequency's weights, real and imaginary parts apart (f64).
    let parts: Vec<(Vec<f64>, Vec<f64>)> = qs
        .iter()
        .map(|&q| {
            let w = &w.values[q * nt..(q + 1) * nt];
            w.iter().map(|c| (f64::from(c.re), f64::from(c.im))).unzip()
        })
        .collect();
    let (npy, npx) = (geo.npy, geo.npx);
    let mut planes = vec![vec![Complex64::new(0.0, 0.0); npy * npx]; nq];
    let sums: Vec<Vec<Complex64>> = (0..ny)
        .into_par_iter()
        .map(|i| {
            let mut row = vec![Complex64::new(0.0, 0.0); nx * nq];
            for j in 0..nx {
                let series = data.slice(ndarray::s![i, j, ..]);
                // Contiguous in a standard-layout capture; copied otherwise.
                let series = series
                    .as_slice()
                    .map_or_else(|| std::borrow::Cow::Owned(series.to_vec()), Into::into);
                for ((wr, wi), a) in parts.iter().zip(&mut row[j * nq..(j + 1) * nq]) {
                    *a = weighted_sum(wr, wi, &series);
                }
            }
            row
        })
        .collect();
    for (i, row) in sums.iter().enumerate() {
        for j in 0..nx {
            for (k, plane) in planes.iter_mut().enumerate() {
                plane[i * npx + j] = row[j * nq + k];
            }
        }
    }
    planes
        .par_iter_mut()
        .for_each(|plane| fft2(plane, npy, npx, FftDirection::Forward));
    Ok(CaptureSpectra {
        fft_bins: qs.iter().map(|&q| plan.band.bins[q]).collect(),
        bins: qs,
        padded: plan.padded,
        planes,
    })
}

/// `Σ_n (wr[n] + j wi[n]) g[n]` in f64 with four partial sums per part (so that it
/// vectorises), added pairwise at the end.
fn weighted_sum(wr: &[f64], wi: &[f64], g: &[f32]) -> Complex64 {
    let (mut ar, mut ai) = ([0.0f64; 4], [0.0f64; 4]);
    let (wr4, wi4, g4) = (wr.chunks_exact(4), wi.chunks_exact(4), g.chunks_exact(4));
    let tail = (wr4.remainder(), wi4.remainder(), g4.remainder());
    for ((r, i), x) in wr4.zip(wi4).zip(g4) {
        for l in 0..4 {
            let x = f64::from(x[l]);
            ar[l] += r[l] * x;
            ai[l] += i[l] * x;
        }
    }
    for ((&r, &i), &x) in tail.0.iter().zip(tail.1).zip(tail.2) {
        let x = f64::from(x);
        ar[0] += r * x;
        ai[0] += i * x;
    }
    Complex64::new(
        (ar[0] + ar[1]) + (ar[2] + ar[3]),
        (ai[0] + ai[1]) + (ai[2] + ai[3]),
    )
}

/// `(‖e‖², ‖r‖²)` on the output window for the input spectrum `pf`: `e = P ⊛ (K − g)`,
/// `r = P ⊛ g` (circular on the padded grid, which is the linear sum on the window).
fn windowed_sums(geo: &Geometry, pf: &[Complex64], k: &Kernels) -> (f64, f64) {
    let (npy, npx) = (geo.npy, geo.npx);
    let mut r = k.g.clone();
    fft2(&mut r, npy, npx, FftDirection::Forward);
    let mut d: Vec<Complex64> = match &k.eff_spectrum {
        // The transfer function is the effective kernel's spectrum already.
        Some(h) => h.iter().zip(&r).map(|(a, b)| a - b).collect(),
        None => {
            let mut d: Vec<Complex64> = k.eff.iter().zip(&k.g).map(|(a, b)| a - b).collect();
            fft2(&mut d, npy, npx, FftDirection::Forward);
            d
        }
    };
    for ((dv, rv), p) in d.iter_mut().zip(r.iter_mut()).zip(pf) {
        *dv *= p;
        *rv *= p;
    }
    fft2(&mut d, npy, npx, FftDirection::Inverse);
    fft2(&mut r, npy, npx, FftDirection::Inverse);
    let (mut num, mut den) = (0.0, 0.0);
    for y in 0..geo.nyo {
        for x in 0..geo.nxo {
            num += d[y * npx + x].norm_sqr();
            den += r[y * npx + x].norm_sqr();
        }
    }
    (num, den)
}

/// `(η², window energy, padded energy)` of one (frequency, depth) pair.
fn white_sums(eff: &[Complex64], g: &[Complex64], cy: &[f64], cx: &[f64]) -> (f64, f64, f64) {
    let npx = cx.len();
    let (mut num, mut den, mut all) = (0.0, 0.0, 0.0);
    for (a, &wy) in cy.iter().enumerate() {
        for (b, &wx) in cx.iter().enumerate() {
            let i = a * npx + b;
            let c = wy * wx;
            num += c * (eff[i] - g[i]).norm_sqr();
            den += c * g[i].norm_sqr();
            all += eff[i].norm_sqr();
        }
    }
    (num, den, all)
}

/// Whether a pair's reference energy `den` can be compared against (positive, not NaN).
fn comparable(den: f64) -> bool {
    den > 0.0
}

/// The prediction of [`ReconstructionPlan::predicted_error`] (white input) and, with the
/// capture's spectra, of [`ReconstructionPlan::predicted_error_with`].
pub(super) fn predict(
    plan: &ReconstructionPlan,
    spectra: Option<&CaptureSpectra>,
) -> Result<ReconPredictedError> {
    if spectra.is_some_and(|s| !s.serves(plan)) {
        return Err(NlosError::InvalidParameter {
            name: "capture spectra of a reconstruction prediction",
            value: "made for a plan with another kept band or padding".to_string(),
            range: "spectra from ReconstructionPlan::capture_spectra of a plan with the same                     kept frequencies and padded grid",
        });
    }
    let geo = Geometry::new(plan);
    let spectra = spectra.map(|s| &s.planes);
    let cx = pair_counts(geo.npx, geo.nx, geo.nxo);
    let cy = pair_counts(geo.npy, geo.ny, geo.nyo);
    let freqs = &plan.band.freqs;
    let zs = &plan.depths;
    let qs = evaluated_bins(plan);
    let mut ds = vec![zs[0]];
    if zs.len() > 1 {
        ds.push(zs[zs.len() - 1]);
    }
    let n_in = (geo.nx * geo.ny) as f64;
    let n_out = (geo.nxo * geo.nyo) as f64;
    let p = (geo.npx * geo.npy) as f64;
    let mut worst_at = (freqs[qs[0]], ds[0]);
    let (mut worst, mut amp, mut evaluated) = (0.0f64, 1.0f64, 0);
    // The capture's error and reference energies summed over the pairs.
    let (mut e_sum, mut r_sum, mut weighted) = (0.0, 0.0, spectra.is_some());
    // The pairs' sums in parallel, then taken in order (the same result as one at a time).
    let pairs: Vec<(usize, f64, f64)> = qs
        .iter()
        .enumerate()
        .flat_map(|(fi, &q)| ds.iter().map(move |&z| (fi, freqs[q], z)))
        .collect();
    let sums: Vec<_> = pairs
        .par_iter()
        .map(|&(fi, f, z)| {
            let k = kernels(plan, &geo, f, z);
            let white = white_sums(&k.eff, &k.g, &cy, &cx);
            let windowed = spectra
                .filter(|_| comparable(white.1))
                .map(|s| windowed_sums(&geo, &s[fi], &k));
            (white, windowed)
        })
        .collect();
    for (&(_, f, z), ((num, den, all), windowed)) in pairs.iter().zip(sums) {
        if !comparable(den) {
            continue;
        }
        evaluated += 1;
        amp = amp.max((n_in * n_out * all / (p * den)).sqrt());
        let mut ratio = num / den;
        if let Some((e2, r2)) = windowed {
            e_sum += e2;
            r_sum += r2;
            if r2 > 0.0 {
                ratio = e2 / r2;
            }
        }
        let eta = WHITE_MARGIN * ratio.sqrt();
        if eta > worst || !eta.is_finite() {
            worst = eta;
            worst_at = (f, z);
        }
    }
    if weighted {
        if r_sum > 0.0 && e_sum.is_finite() {
            // The pairs' error energy over their reference energy: frequencies the pulse
            // weights little (the band edges, where the transfer function errs most) count as
            // little as they do in the volume.
            worst = WHITE_MARGIN * (e_sum / r_sum).sqrt();
        } else {
            // A capture with nothing at these frequencies: the white-input figure stands.
            weighted = false;
        }
    }
    if evaluated == 0 || !worst.is_finite() {
        // No pair could be compared (cannot happen for a checked plan): no number to trust.
        worst = f64::INFINITY;
    }
    let spectral = plan.method != ReconMethod::ConfocalExact;
    let rounding = U32 * (32.0 + 4.0 * p.log2().max(1.0) + freqs.len() as f64) * amp
        + 2.0 * U32
        + if spectral { STEPPING_DRIFT } else { U32 };
    let relative_l2 = worst + rounding;
    Ok(ReconPredictedError {
        relative_l2,
        weighting: if weighted {
            Weighting::Capture
        } else {
            Weighting::White
        },
        discretisation: worst,
        rounding,
        intensity_relative_l2: 2.0 * relative_l2 + relative_l2 * relative_l2,
        worst_frequency_cycles_per_m: worst_at.0,
        worst_depth_m: worst_at.1,
        evaluated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The four-way partial sums against a sequential f64 sum, on lengths around the chunk.
    #[test]
    fn weighted_sum_equals_the_sequential_sum() {
        let mut rng = crate::math::rng::SplitMix64::new(9);
        for n in [0usize, 1, 3, 4, 5, 8, 1023, 1024] {
            let wr: Vec<f64> = (0..n).map(|_| rng.signed_unit()).collect();
            let wi: Vec<f64> = (0..n).map(|_| rng.signed_unit()).collect();
            let g: Vec<f32> = (0..n).map(|_| rng.uniform() as f32 * 100.0).collect();
            let want = (0..n).fold(Complex64::new(0.0, 0.0), |a, k| {
                a + Complex64::new(wr[k], wi[k]) * f64::from(g[k])
            });
            let got = weighted_sum(&wr, &wi, &g);
            let scale = (0..n).map(|k| f64::from(g[k])).sum::<f64>().max(1.0);
            assert!(
                (got - want).norm() <= 1e-14 * scale,
                "n = {n}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn pair_counts_sum_to_all_pairs() {
        for (nin, nout) in [(1, 1), (3, 5), (8, 8), (7, 2)] {
            let n = nin + nout - 1 + 3;
            let c = pair_counts(n, nin, nout);
            assert_eq!(c.iter().sum::<f64>(), (nin * nout) as f64, "{nin} {nout}");
            assert_eq!(c[0], nin.min(nout) as f64);
        }
    }
}
