//! Phasor-field virtual illumination (paper Eq. 11, docs/equations.md §5.2): the pulse, its
//! spectrum, the kept frequency bins, and the phasor field `P(s, ω)` of a capture.
//!
//! Time is measured in metres of optical path throughout (`t` in m, temporal frequency `f` in
//! cycles per metre of path, so the phasor wavelength is `λ = 1/f` and `k = 2πf`).
//!
//! Sign convention: the temporal transform is the FFT's `G(f) = Σ_n g(t_n) e^{−j2πf t_n}`, so a
//! return at path `τ` carries the phase `e^{−j2πfτ}` (the conjugate of the forward kernel
//! `e^{+jkr}`). Reconstruction therefore focuses with the forward kernel `e^{+jkr}`: this is
//! docs/equations.md §5.3's `P ⊛ h*` applied to `conj(P)`, and yields the same intensity `|U|²`.

use std::fmt;

use ndarray::Array3;
use num_complex::{Complex32, Complex64};
use rayon::prelude::*;
use rustfft::FftDirection;

use crate::error::{NlosError, Result, positive_finite};
use crate::propagation::kernel::cis_turns;
use crate::transient::capture::Transient;

/// Default relative threshold on the pulse spectrum magnitude `|P̃(f)|/|P̃(f_c)|` for keeping a
/// bin. The magnitude is Gaussian, `e^{−(f−f_c)²/(2σ_f²)}`, so 1e-2 keeps `|f − f_c| ≤ 3.03σ_f`
/// and drops a fraction `erfc(3.03) ≈ 1.8e-5` of the pulse energy `∫|P̃|²`.
pub const DEFAULT_SPECTRUM_THRESHOLD: f64 = 1e-2;

/// `2√(2 ln 2)`: FWHM over standard deviation of a Gaussian.
const FWHM_PER_SIGMA: f64 = 2.354_820_045_030_949_4;

/// The virtual illumination pulse `p(t) = e^{j2πt/λ_c} e^{−t²/(2σ²)}` (paper Eq. 11 and the
/// remark after Eq. 14; `t` in m of optical path).
///
/// `σ` is defined from the number of cycles `n`: the envelope's full width at half maximum spans
/// `n` carrier periods, `FWHM = n·λ_c`, so `σ = n·λ_c / (2√(2 ln 2)) ≈ 0.4247·n·λ_c`. Its
/// spectrum is Gaussian around `f_c = 1/λ_c` with standard deviation `σ_f = 1/(2πσ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulse {
    wavelength_m: f64,
    cycles: f64,
    sigma_m: f64,
}

impl Pulse {
    /// A pulse of central wavelength `wavelength_m` (m, > 0) and `cycles` (> 0, typically 3–6)
    /// carrier periods within the envelope's FWHM.
    pub fn new(wavelength_m: f64, cycles: f64) -> Result<Self> {
        let wavelength_m = positive_finite("phasor central wavelength λ_c (m)", wavelength_m)?;
        let cycles = positive_finite("phasor pulse cycles", cycles)?;
        Ok(Self {
            wavelength_m,
            cycles,
            sigma_m: cycles * wavelength_m / FWHM_PER_SIGMA,
        })
    }

    /// Central wavelength λ_c (m).
    pub fn wavelength_m(&self) -> f64 {
        self.wavelength_m
    }

    /// Cycles within the envelope's FWHM.
    pub fn cycles(&self) -> f64 {
        self.cycles
    }

    /// Envelope standard deviation σ (m of optical path).
    pub fn sigma_m(&self) -> f64 {
        self.sigma_m
    }

    /// Central frequency `f_c = 1/λ_c` (cycles/m).
    pub fn center_frequency(&self) -> f64 {
        1.0 / self.wavelength_m
    }

    /// Spectral standard deviation `σ_f = 1/(2πσ)` (cycles/m).
    pub fn sigma_f(&self) -> f64 {
        1.0 / (std::f64::consts::TAU * self.sigma_m)
    }

    /// `p(t)` at `t` (m of optical path).
    pub fn eval(&self, t_m: f64) -> Complex64 {
        let env = (-0.5 * (t_m / self.sigma_m).powi(2)).exp();
        cis_turns(t_m / self.wavelength_m) * env
    }

    /// Continuous spectrum `P̃(f) = ∫ p(t) e^{−j2πft} dt = σ√(2π) e^{−2π²σ²(f − f_c)²}` (real,
    /// `f` in cycles/m).
    pub fn spectrum(&self, f: f64) -> f64 {
        let d = f - self.center_frequency();
        let s = self.sigma_m;
        s * (std::f64::consts::TAU).sqrt()
            * (-2.0 * std::f64::consts::PI.powi(2) * s * s * d * d).exp()
    }

    /// `|P̃(f)| / |P̃(f_c)|`.
    pub fn relative_spectrum(&self, f: f64) -> f64 {
        self.spectrum(f) / self.spectrum(self.center_frequency())
    }
}

/// The temporal frequency bins kept for a capture's time axis (see [`FrequencyBand::new`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyBand {
    /// FFT bin indices kept (ascending, all in `0..=nt/2`).
    pub bins: Vec<usize>,
    /// Their frequencies `f_b = b/(nt·bin_m)` (cycles/m of path).
    pub freqs: Vec<f64>,
    /// The pulse spectrum `P̃(f_b)` at each kept bin.
    pub weights: Vec<f64>,
    /// Number of FFT bins of the time axis (`nt`).
    pub total: usize,
    /// The relative threshold used.
    pub threshold: f64,
    /// Bin width of the time axis (m of optical path).
    pub bin_m: f64,
}

impl FrequencyBand {
    /// The bins `b` of an `nt`-point FFT of a time axis of bin width `bin_m` (m) whose
    /// frequency `f_b = b/(nt·bin_m)` has `|P̃(f_b)|/|P̃(f_c)| ≥ threshold` (`0 < threshold < 1`).
    /// Only non-negative frequencies are candidates: the pulse spectrum is centred on `+f_c` and
    /// is below `e^{−2π²σ²f_c²}` (< 1e-30 for 2 cycles or more) at negative frequencies.
    pub fn new(pulse: &Pulse, nt: usize, bin_m: f64, threshold: f64) -> Result<Self> {
        if nt == 0 {
            return Err(NlosError::Empty {
                what: "transient time axis",
            });
        }
        let bin_m = positive_finite("time bin width (m of optical path)", bin_m)?;
        if !(threshold > 0.0 && threshold < 1.0) {
            return Err(NlosError::InvalidParameter {
                name: "pulse spectrum threshold (relative)",
                value: format!("{threshold}"),
                range: "(0, 1)",
            });
        }
        let df = 1.0 / (nt as f64 * bin_m);
        let (mut bins, mut freqs, mut weights) = (Vec::new(), Vec::new(), Vec::new());
        for b in 0..=nt / 2 {
            let f = b as f64 * df;
            if pulse.relative_spectrum(f) >= threshold {
                bins.push(b);
                freqs.push(f);
                weights.push(pulse.spectrum(f));
            }
        }
        if bins.is_empty() {
            return Err(NlosError::InvalidParameter {
                name: "phasor central wavelength λ_c (m) for this time axis",
                value: format!(
                    "{} (f_c = {:.4} cycles/m, Nyquist {:.4} cycles/m, Δf = {:.4e})",
                    pulse.wavelength_m(),
                    pulse.center_frequency(),
                    0.5 / bin_m,
                    df
                ),
                range: "a pulse band with at least one FFT bin below Nyquist above the threshold",
            });
        }
        Ok(Self {
            bins,
            freqs,
            weights,
            total: nt,
            threshold,
            bin_m,
        })
    }

    /// Number of kept bins.
    pub fn len(&self) -> usize {
        self.bins.len()
    }

    /// Never true: construction fails when no bin passes.
    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }

    /// A summary: kept and total bins, frequency and wavelength range.
    pub fn report(&self) -> BandReport {
        let f_min = self.freqs[0];
        let f_max = *self.freqs.last().unwrap_or(&f_min);
        BandReport {
            kept: self.len(),
            total: self.total,
            f_min,
            f_max,
            wavelength_min_m: 1.0 / f_max,
            wavelength_max_m: if f_min > 0.0 {
                1.0 / f_min
            } else {
                f64::INFINITY
            },
            threshold: self.threshold,
        }
    }
}

/// What [`FrequencyBand::report`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandReport {
    /// Bins kept.
    pub kept: usize,
    /// Bins of the FFT (`nt`).
    pub total: usize,
    /// Lowest kept frequency (cycles/m of path).
    pub f_min: f64,
    /// Highest kept frequency (cycles/m of path).
    pub f_max: f64,
    /// Shortest kept wavelength `1/f_max` (m).
    pub wavelength_min_m: f64,
    /// Longest kept wavelength `1/f_min` (m; infinite if the DC bin is kept).
    pub wavelength_max_m: f64,
    /// Relative threshold used.
    pub threshold: f64,
}

impl fmt::Display for BandReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} of {} frequency bins kept (|P(f)|/|P(f_c)| >= {:e}): f = {:.4}..{:.4} cycles/m, \
             λ = {:.4}..{:.4} m",
            self.kept,
            self.total,
            self.threshold,
            self.f_min,
            self.f_max,
            self.wavelength_min_m,
            self.wavelength_max_m
        )
    }
}

/// The phasor field of a capture at the kept bins: `P(s, f_b) = G(s, f_b)·P̃(f_b)` with
/// `G(s, f) = Σ_n g(s, t_n) e^{−j2πf t_n}`, `t_n = t0 + n·bin` (the `t0` phase is included, so
/// phases refer to absolute optical path). Shape `(nf, ny, nx)`.
#[derive(Debug, Clone, PartialEq)]
pub struct PhasorField {
    /// `P[q, i, j]` at frequency `band.freqs[q]` and wall point `(x_j, y_i)`.
    pub data: Array3<Complex32>,
    /// The kept bins.
    pub band: FrequencyBand,
}

/// Bytes [`phasor_field`] allocates for `n_points` wall points and `nf` kept bins (the output
/// and the per-thread FFT buffers).
pub fn phasor_field_bytes(n_points: usize, nt: usize, nf: usize) -> u64 {
    let threads = rayon::current_num_threads().max(1);
    // Output twice (point-major then frequency-major), plus per-thread FFT buffer and scratch.
    (2 * n_points * nf * 8 + threads * 3 * nt * 8) as u64
}

/// The phasor field of `transient` at the bins of `band` (which must have been built for its
/// time axis). Two real time series are packed into one complex f32 FFT (`z = a + jb`,
/// `A_k = (Z_k + Z*_{N−k})/2`, `B_k = (Z_k − Z*_{N−k})/(2j)`); the pulse weight and the `t0`
/// phase are computed in f64 and cast. Parallel over pairs of wall points.
pub fn phasor_field(transient: &Transient, band: &FrequencyBand) -> Result<PhasorField> {
    phasor_field_scaled(transient, band, 1.0)
}

/// [`phasor_field`] of the capture multiplied by `scale` (applied to each sample as it is
/// loaded, so a power of two is exact): keeps captures whose counts reach the f32 range, or
/// lie near its bottom, inside it through the FFT and the depth sums.
pub fn phasor_field_scaled(
    transient: &Transient,
    band: &FrequencyBand,
    scale: f32,
) -> Result<PhasorField> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(NlosError::InvalidParameter {
            name: "phasor-field input scale",
            value: format!("{scale}"),
            range: "finite and > 0",
        });
    }
    let nt = transient.nt();
    if band.total != nt || (band.bin_m - transient.bin_m()).abs() > 1e-12 * transient.bin_m() {
        return Err(NlosError::ShapeMismatch {
            what: "frequency band vs capture time axis (nt)",
            expected: vec![nt],
            got: vec![band.total],
        });
    }
    let (ny, nx) = transient.grid().shape();
    let nf = band.len();
    let t0 = transient.t0_m();
    // Per-bin factor P̃(f_b)·e^{−j2πf_b t0} (f64 phase, then cast).
    let factors: Vec<Complex32> = band
        .freqs
        .iter()
        .zip(&band.weights)
        .map(|(&f, &w)| {
            let c = cis_turns(-f * t0) * w;
            Complex32::new(c.re as f32, c.im as f32)
        })
        .collect();
    let fft = crate::math::buffers::caches_f32().fft(nt, FftDirection::Forward);
    let scratch_len = fft.get_inplace_scratch_len();
    let data = transient.data();
    let flat = data
        .as_slice()
        .map(std::borrow::Cow::Borrowed)
        .unwrap_or_else(|| std::borrow::Cow::Owned(data.iter().copied().collect::<Vec<f32>>()));
    // One wall row at a time (rows in parallel): its points' series two at a time as the real
    // and imaginary parts of one FFT, the kept bins written straight into the row of every
    // frequency's plane (a lone last point of an odd row on its own).
    let mut out = Array3::<Complex32>::zeros((nf, ny, nx));
    out.axis_iter_mut(ndarray::Axis(1))
        .into_par_iter()
        .enumerate()
        .for_each_init(
            || {
                (
                    vec![Complex32::new(0.0, 0.0); nt],
                    vec![Complex32::new(0.0, 0.0); scratch_len],
                )
            },
            |(buf, scratch), (y, mut planes)| {
                let row = &flat[y * nx * nt..(y + 1) * nx * nt];
                for (pair, series) in row.chunks(2 * nt).enumerate() {
                    let a = &series[..nt];
                    let b = series.get(nt..2 * nt);
                    // (A loop without a branch for each case, so that it vectorises.)
                    match b {
                        Some(b) => {
                            for ((z, &u), &v) in buf.iter_mut().zip(a).zip(b) {
                                *z = Complex32::new(u * scale, v * scale);
                            }
                        }
                        None => {
                            for (z, &u) in buf.iter_mut().zip(a) {
                                *z = Complex32::new(u * scale, 0.0);
                            }
                        }
                    }
                    fft.process_with_scratch(buf, scratch);
                    let x0 = 2 * pair;
                    for (q, &bin) in band.bins.iter().enumerate() {
                        let zk = buf[bin];
                        let zn = buf[(nt - bin) % nt].conj();
                        let ga = (zk + zn) * 0.5;
                        planes[[q, x0]] = ga * factors[q];
                        if b.is_some() {
                            let gb = (zk - zn) * Complex32::new(0.0, -0.5);
                            planes[[q, x0 + 1]] = gb * factors[q];
                        }
                    }
                }
            },
        );
    Ok(PhasorField {
        data: out,
        band: band.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagation::grid::{Grid1, Grid2};
    use crate::transient::capture::Acquisition;

    /// The packed-pair FFTs against the direct temporal sum in f64, on walls with an odd and
    /// an even number of points per row (a lone last point on its own), with a time offset
    /// (measured 2.6e-7 of the series norm).
    #[test]
    fn phasor_field_equals_the_direct_sum() {
        let mut rng = crate::math::rng::SplitMix64::new(17);
        let pulse = Pulse::new(0.06, 4.0).unwrap();
        for (ny, nx) in [(3, 5), (2, 4), (1, 1)] {
            let nt = 256;
            let data = ndarray::Array3::from_shape_fn((ny, nx, nt), |_| rng.uniform() as f32);
            let wall = Grid2::new(
                Grid1::centered(nx, 0.02).unwrap(),
                Grid1::centered(ny, 0.02).unwrap(),
            );
            let (t0, bin) = (0.013, 0.005);
            let t = Transient::new(data.clone(), wall, t0, bin, Acquisition::Confocal).unwrap();
            let band = FrequencyBand::new(&pulse, nt, bin, 0.01).unwrap();
            assert!(band.len() > 3);
            let pf = phasor_field_scaled(&t, &band, 2.0).unwrap();
            let mut worst = 0.0f64;
            for (q, (&b, (&f, &w))) in band
                .bins
                .iter()
                .zip(band.freqs.iter().zip(&band.weights))
                .enumerate()
            {
                let factor = cis_turns(-f * t0) * w;
                for y in 0..ny {
                    for x in 0..nx {
                        let (mut sum, mut norm2) = (num_complex::Complex64::new(0.0, 0.0), 0.0);
                        for n in 0..nt {
                            let g = 2.0 * f64::from(data[[y, x, n]]);
                            sum += cis_turns(-((b * n) as f64) / nt as f64) * g;
                            norm2 += g * g;
                        }
                        let want = sum * factor;
                        let got = pf.data[[q, y, x]];
                        let got = num_complex::Complex64::new(f64::from(got.re), f64::from(got.im));
                        // Against the series' norm: an f32 FFT errs by about u₃₂ log₂ n of it.
                        worst = worst.max((got - want).norm() / (norm2.sqrt() * w.abs()));
                    }
                }
            }
            assert!(worst < 2e-6, "{ny}x{nx}: {worst:e}");
        }
    }
}
