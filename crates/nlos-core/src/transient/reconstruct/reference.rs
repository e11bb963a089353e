//! The slow reference of a reconstruction: the discrete phasor-field integral summed directly
//! in f64 ([`direct_field`]), for tests and `nlos report`. It shares no code with the methods
//! it checks beyond the plan's temporal weights: no FFT, no transfer function, no kernel table.

use ndarray::Array3;
use num_complex::Complex64;
use rayon::prelude::*;

use crate::error::{NlosError, Result};
use crate::transient::capture::{Acquisition, Transient};
use crate::transient::reconstruct::ReconstructionPlan;
use crate::transient::reconstruct::backend::phasor_weights;

/// Most kernel terms (voxels × wall points × kept frequencies) [`direct_field`] sums: about a
/// minute on two cores.
pub const MAX_DIRECT_TERMS: u64 = 4_000_000_000;

/// `e^{j2π·turns}` with the whole turns removed first.
fn cis(turns: f64) -> Complex64 {
    Complex64::from_polar(1.0, std::f64::consts::TAU * turns.fract())
}

/// The field `U[z, y, x]` of `plan` on `transient` as the discrete phasor-field integral: per
/// kept frequency `f` the phasor field (the plan's temporal weights summed over the capture in
/// f64) times `e^{j2πKr}/r` (`K = 2f` confocal, `f` non-confocal) at every wall-to-voxel
/// distance `r`, times the cell area, and for a non-confocal capture the illumination phase
/// `e^{j2πf|v − l|}`; summed over the frequencies, in the units of [`super::reconstruct`]'s
/// field. Refuses ([`NlosError::TooLarge`]) above [`MAX_DIRECT_TERMS`] terms.
pub fn direct_field(transient: &Transient, plan: &ReconstructionPlan) -> Result<Array3<Complex64>> {
    let (nz, nyo, nxo) = plan.output_shape();
    let wall = plan.wall_grid();
    let out = plan.output_grid();
    let (ny, nx) = wall.shape();
    let freqs = &plan.band().freqs;
    let terms = (nz * nyo * nxo) as u64 * (ny * nx) as u64 * freqs.len() as u64;
    if terms > MAX_DIRECT_TERMS {
        return Err(NlosError::TooLarge {
            what: "direct-sum reconstruction reference (kernel terms × 16 bytes)",
            needed_bytes: terms.saturating_mul(16),
            limit_bytes: MAX_DIRECT_TERMS * 16,
        });
    }
    let w = phasor_weights(transient, plan)?;
    let data = transient.data();
    let nt = w.nt;
    let (scale, laser) = match transient.acquisition() {
        Acquisition::Confocal => (2.0, None),
        Acquisition::NonConfocal { laser } => (1.0, Some(laser)),
    };
    let cell = wall.x.spacing() * wall.y.spacing();
    let gain = 2f64.powi(w.exponent);
    // P[q][i·nx + j] = Σ_n g[i, j, n] w[q, n].
    let phasor: Vec<Vec<Complex64>> = (0..freqs.len())
        .into_par_iter()
        .map(|q| {
            let wq = &w.values[q * nt..(q + 1) * nt];
            (0..ny * nx)
                .map(|s| {
                    let series = data.slice(ndarray::s![s / nx, s % nx, ..]);
                    series
                        .iter()
                        .zip(wq)
                        .map(|(&g, c)| {
                            Complex64::new(f64::from(c.re), f64::from(c.im)) * f64::from(g)
                        })
                        .sum()
                })
                .collect()
        })
        .collect();
    let voxels: Vec<Complex64> = (0..nz * nyo * nxo)
        .into_par_iter()
        .map(|v| {
            let (d, yo, xo) = (v / (nyo * nxo), (v / nxo) % nyo, v % nxo);
            let z = plan.depths()[d];
            let (vx, vy) = (out.x.coord(xo), out.y.coord(yo));
            let mut acc = Complex64::new(0.0, 0.0);
            for (q, &f) in freqs.iter().enumerate() {
                let mut s = Complex64::new(0.0, 0.0);
                for i in 0..ny {
                    let dy = vy - wall.y.coord(i);
                    for j in 0..nx {
                        let dx = vx - wall.x.coord(j);
                        let r = (dx * dx + dy * dy + z * z).sqrt();
                        s += phasor[q][i * nx + j] * cis(scale * f * r) / r;
                    }
                }
                if let Some(l) = laser {
                    let dl =
                        ((vx - l[0]).powi(2) + (vy - l[1]).powi(2) + (z - l[2]).powi(2)).sqrt();
                    s *= cis(f * dl);
                }
                acc += s;
            }
            acc * cell * gain
        })
        .collect();
    Ok(Array3::from_shape_vec((nz, nyo, nxo), voxels).expect("nz·ny·nx voxels"))
}
