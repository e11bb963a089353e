//! One interface for the backends of a reconstruction ([`Reconstruct`]), and what a backend
//! other than the CPU's (the GPU) needs to run the fast confocal path: the tables of
//! [`ReconstructionPlan::spectral_tables`] and the temporal weights of [`phasor_weights`],
//! evaluated on the host in f64 exactly as the CPU path evaluates them and rounded once, so
//! that both backends compute the same sums and differ only by round-off; and [`finish`],
//! which turns the backend's complex planes into a checked [`Reconstruction`].

use ndarray::Array3;
use num_complex::{Complex32, Complex64};

use crate::error::{NlosError, Result};
use crate::propagation::kernel::cis_turns;
use crate::transient::capture::Transient;
use crate::transient::reconstruct::lanes::Geometry;
use crate::transient::reconstruct::plan::lane_scale;
use crate::transient::reconstruct::scaling::{pow2, scale_exponent, unscale_and_check};
use crate::transient::reconstruct::{
    Progress, ReconMethod, Reconstruction, ReconstructionPlan, Timings, check_capture, reconstruct,
};

/// A backend that runs one [`ReconstructionPlan`] on the captures it was made for.
pub trait Reconstruct {
    /// The backend's error; it carries nlos-core's own.
    type Error: From<NlosError> + std::error::Error;

    /// The plan this backend runs.
    fn plan(&self) -> &ReconstructionPlan;

    /// Reconstructs `transient` (the capture the plan was made for); `progress` is told of
    /// each finished depth `(done, total)`.
    fn reconstruct(
        &self,
        transient: &Transient,
        progress: Option<Progress<'_>>,
    ) -> std::result::Result<Reconstruction, Self::Error>;
}

/// The CPU backend of [`Reconstruct`]: [`reconstruct`] with its plan.
#[derive(Debug, Clone)]
pub struct CpuReconstructor {
    plan: ReconstructionPlan,
}

impl CpuReconstructor {
    /// The CPU backend for `plan`.
    pub fn new(plan: ReconstructionPlan) -> Self {
        Self { plan }
    }
}

impl Reconstruct for CpuReconstructor {
    type Error = NlosError;

    fn plan(&self) -> &ReconstructionPlan {
        &self.plan
    }

    fn reconstruct(
        &self,
        transient: &Transient,
        progress: Option<Progress<'_>>,
    ) -> Result<Reconstruction> {
        reconstruct(transient, &self.plan, progress)
    }
}

/// The per-entry tables of a [`ReconMethod::ConfocalFast`] plan, one row of `npy × npx` values
/// per kept frequency (index `q·npy·npx + ky·npx + kx`, the natural row-major layout of the
/// padded spectrum). Entry `(q, i)` contributes `S_q,i · e^{j2π φ_q,i(d)}` to depth `d`
/// while `d < count`, where `S = transfer · P̂_q` (the phasor field's 2D FFT) and the phase in
/// turns is
///
/// `φ(d) = (phase0 + d·phase_step mod 2³²)·2⁻³² + d·step_residual`,
///
/// the integer part computed modulo 2³² (exact wrap-around in `u32`), so that no large phase
/// `q·z` is ever evaluated in f32: `phase0` and `phase_step` are `frac(q·z₀)` and `frac(q·Δz)`
/// in units of 2⁻³² turns (f64, then rounded), `step_residual` what that rounding left of
/// `frac(q·Δz)`, and `transfer` carries `j/q · e^{j2πν·shift}` times the rounding residual of
/// `phase0` (all f64, rounded once). The CPU path steps `e^{j2πq·Δz}` and re-seeds in f64
/// instead; both equal `e^{j2πq·z_d}` to f32 round-off (docs/accuracy.md §4).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct SpectralTables {
    /// Padded FFT shape `(npy, npx)`.
    pub padded: (usize, usize),
    /// Kept frequencies (rows).
    pub frequencies: usize,
    /// Depth planes.
    pub depths: usize,
    /// `j/q · e^{j2π(ν·shift + ε₀)}`, zero where the entry is never kept.
    pub transfer: Vec<Complex32>,
    /// Number of depths (from the first) that keep the entry (the band limit; 0: never).
    pub count: Vec<u32>,
    /// `frac(q·z₀)·2³²`.
    pub phase0: Vec<u32>,
    /// `frac(q·Δz)·2³²`.
    pub phase_step: Vec<u32>,
    /// `frac(q·Δz) − phase_step·2⁻³²` (turns).
    pub step_residual: Vec<f32>,
}

impl SpectralTables {
    /// Bytes of the tables as uploaded (28 per entry).
    pub fn bytes(&self) -> u64 {
        (self.transfer.len() * 28) as u64
    }
}

/// `x` in turns as `(u, r)`: `frac(x)·2³²` rounded to `u32` and what the rounding left (turns).
fn fixed_turns(x: f64) -> (u32, f64) {
    let f = x - x.floor();
    let scaled = (f * 4_294_967_296.0).round();
    let r = f - scaled / 4_294_967_296.0;
    // `scaled` is in 0 ..= 2³²; 2³² wraps to 0 (one whole turn).
    ((scaled as u64 & 0xffff_ffff) as u32, r)
}

impl ReconstructionPlan {
    /// The tables another backend uploads to run this plan ([`SpectralTables`]).
    ///
    /// Errors: [`NlosError::OptionNotSupported`] unless the method is
    /// [`ReconMethod::ConfocalFast`] (the exact and non-confocal paths run on the CPU only).
    pub fn spectral_tables(&self) -> Result<SpectralTables> {
        if self.method != ReconMethod::ConfocalFast {
            return Err(NlosError::OptionNotSupported {
                function: "ReconstructionPlan::spectral_tables",
                option: "a method other than confocal-fast",
                instead: "run the exact and non-confocal methods on the CPU backend",
            });
        }
        let geo = Geometry::new(self);
        let (npy, npx) = self.padded;
        let np = npy * npx;
        let nf = self.band.len();
        let zs = &self.depths;
        let z0 = zs[0];
        let dz = if zs.len() > 1 { zs[1] - zs[0] } else { 0.0 };
        let mut t = SpectralTables {
            padded: self.padded,
            frequencies: nf,
            depths: zs.len(),
            transfer: vec![Complex32::new(0.0, 0.0); nf * np],
            count: vec![0; nf * np],
            phase0: vec![0; nf * np],
            phase_step: vec![0; nf * np],
            step_residual: vec![0.0; nf * np],
        };
        let kscale = lane_scale(self.method);
        for (q, &f) in self.band.freqs.iter().enumerate() {
            for ky in 0..npy {
                for kx in 0..npx {
                    let Some(e) = geo.entry(kscale * f, kx, ky, zs) else {
                        continue;
                    };
                    let i = q * np + ky * npx + kx;
                    let (p0, r0) = fixed_turns(e.q * z0);
                    let (ps, rs) = fixed_turns(e.q * dz);
                    let c = e.transfer * cis_turns(r0);
                    t.transfer[i] = Complex32::new(c.re as f32, c.im as f32);
                    t.count[i] = e.count as u32;
                    t.phase0[i] = p0;
                    t.phase_step[i] = ps;
                    t.step_residual[i] = rs as f32;
                }
            }
        }
        Ok(t)
    }
}

/// The temporal weights of the phasor field of a capture: `P(s, f_q) = Σ_n g(s, t_n)·w_q,n`
/// with `w_q,n = 2^−e · P̃(f_q) · e^{−j2π(b_q·n/nt + f_q·t₀)}` (f64, rounded once), the same
/// bins, pulse weights, `t₀` phase and power-of-two input scale `2^−e` as the CPU's
/// [`phasor_field_scaled`](crate::transient::phasor::phasor_field_scaled) in
/// [`reconstruct`], written as a direct sum instead of an FFT.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct PhasorWeights {
    /// Time bins per series.
    pub nt: usize,
    /// Kept frequencies.
    pub frequencies: usize,
    /// `w[q·nt + n]`.
    pub values: Vec<Complex32>,
    /// The input scale's exponent `e` (the capture's largest count times `2^−e` is in
    /// [0.5, 1)); [`finish`] undoes it.
    pub exponent: i32,
}

/// The weights of [`PhasorWeights`] for `transient` under `plan`, after the checks of
/// [`reconstruct`] (the capture must be the one the plan was made for).
pub fn phasor_weights(transient: &Transient, plan: &ReconstructionPlan) -> Result<PhasorWeights> {
    check_capture(transient, plan)?;
    let exponent = scale_exponent(transient.data().iter().fold(0.0f32, |m, &v| m.max(v.abs())));
    let scale = f64::from(pow2(-exponent));
    let nt = transient.nt();
    let t0 = transient.t0_m();
    let band = &plan.band;
    let mut values = Vec::with_capacity(band.len() * nt);
    for ((&b, &f), &w) in band.bins.iter().zip(&band.freqs).zip(&band.weights) {
        let factor = cis_turns(-f * t0) * (w * scale);
        values.extend((0..nt).map(|n| {
            // b·n reduced modulo nt exactly in integers before the phase is formed.
            let k = ((b as u128 * n as u128) % nt as u128) as f64;
            let c: Complex64 = cis_turns(-k / nt as f64) * factor;
            Complex32::new(c.re as f32, c.im as f32)
        }));
    }
    Ok(PhasorWeights {
        nt,
        frequencies: band.len(),
        values,
        exponent,
    })
}

/// The [`Reconstruction`] of a backend's field `U` on the plan's output grid (shape
/// `(nz, ny, nx)`, computed from a capture scaled by `2^−e`, `e = weights.exponent`): the
/// intensity `|U|²`, the field if the plan keeps it, the scale undone and the volume checked
/// as the CPU path checks it (non-finite values: [`NlosError::Internal`]; a volume beyond the
/// f32 range: [`NlosError::OutOfRange`]).
pub fn finish(
    plan: &ReconstructionPlan,
    weights: &PhasorWeights,
    field: Array3<Complex32>,
    timings: Timings,
) -> Result<Reconstruction> {
    let (nz, ny, nx) = plan.output_shape();
    if field.dim() != (nz, ny, nx) {
        return Err(NlosError::ShapeMismatch {
            what: "backend's field vs the plan's output (nz, ny, nx)",
            expected: vec![nz, ny, nx],
            got: field.shape().to_vec(),
        });
    }
    let mut intensity = field.mapv(|u| u.norm_sqr());
    let mut field = plan.keep_field.then_some(field);
    unscale_and_check(&mut intensity, field.as_mut(), weights.exponent)?;
    Ok(Reconstruction {
        intensity,
        field,
        timings,
        plan: plan.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_turns_splits_the_fraction_exactly() {
        for x in [
            0.0,
            0.25,
            0.999_999_999_9,
            1_234.567_890_123,
            -3.75,
            1e-12,
            7.5e5,
        ] {
            let (u, r) = fixed_turns(x);
            let f = x - x.floor();
            let back = f64::from(u) / 4_294_967_296.0 + r;
            // The wrap of 2³² to 0 is a whole turn.
            let d = (back - f).rem_euclid(1.0).min((f - back).rem_euclid(1.0));
            assert!(d < 1e-15, "{x}: {back} vs {f}");
            assert!(
                r.abs() <= 0.5 / 4_294_967_296.0 + 1e-20,
                "{x}: residual {r}"
            );
        }
    }
}
