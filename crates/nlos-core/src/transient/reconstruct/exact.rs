//! [`ReconMethod::ConfocalExact`](super::ReconMethod::ConfocalExact): the fast path's kernel
//! `e^{jKr}/r` (`K = 2k`, the round-trip phase) sampled on the grid, FFT linear convolution per
//! frequency and depth (the reference path).

use std::time::Instant;

use num_complex::Complex32;
use rayon::prelude::*;

use crate::propagation::kernel::cis_turns;
use crate::transient::phasor::PhasorField;
use crate::transient::reconstruct::lanes::Geometry;
use crate::transient::reconstruct::{ReconstructionPlan, StageTimes, Volume};

/// [`ReconMethod::ConfocalExact`]: per depth and frequency, the sampled kernel's spectrum
/// times the phasor field's, summed over the frequencies, and one inverse 2D FFT.
pub(super) fn confocal_exact(
    plan: &ReconstructionPlan,
    geo: &Geometry,
    pf: &PhasorField,
    volume: &mut Volume<'_>,
) -> StageTimes {
    let t = Instant::now();
    let zero = Complex32::new(0.0, 0.0);
    let np = geo.np();
    let nf = plan.band.len();
    let spectra: Vec<Vec<Complex32>> = (0..nf)
        .into_par_iter()
        .map_init(
            || (vec![zero; np], Vec::new()),
            |(work, scratch), q| {
                let mut out = vec![zero; np];
                geo.spectrum(pf, q, (work, scratch), &mut out);
                out
            },
        )
        .collect();
    let spectra_s = t.elapsed().as_secs_f64();
    let t_depth = Instant::now();
    let freqs = &plan.band.freqs;
    let chunks: Vec<Vec<usize>> = {
        let g = rayon::current_num_threads().max(1).min(nf).max(1);
        (0..g).map(|k| (k..nf).step_by(g).collect()).collect()
    };
    // Per group: the kernel, its spectrum, the summed spectrum, FFT scratch.
    type Bufs = (
        Vec<Complex32>,
        Vec<Complex32>,
        Vec<Complex32>,
        Vec<Complex32>,
    );
    let mut bufs: Vec<Bufs> = chunks
        .iter()
        .map(|_| (vec![zero; np], vec![zero; np], vec![zero; np], Vec::new()))
        .collect();
    let (mut work, mut scratch) = (vec![zero; geo.nyo * geo.npx], Vec::new());
    let offx = padded_offsets(geo.npx, geo.nx, geo.nxo, geo.dx, geo.shift.0);
    let offy = padded_offsets(geo.npy, geo.ny, geo.nyo, geo.dy, geo.shift.1);
    for (d, &z) in plan.depths.iter().enumerate() {
        chunks
            .par_iter()
            .zip(bufs.par_iter_mut())
            .for_each(|(qs, (kbuf, kspec, acc, scratch))| {
                acc.iter_mut().for_each(|v| *v = zero);
                for &q in qs {
                    round_trip_kernel(geo, &offy, &offx, freqs[q], z, kbuf);
                    geo.forward(geo.npy, (kbuf, scratch), kspec);
                    for ((a, s), k) in acc.iter_mut().zip(&spectra[q]).zip(kspec.iter()) {
                        *a += *s * *k;
                    }
                }
            });
        let (first, rest) = bufs.split_at_mut(1);
        let acc0 = &mut first[0].2;
        for r in rest.iter() {
            for (v, w) in acc0.iter_mut().zip(&r.2) {
                *v += *w;
            }
        }
        geo.inverse(acc0, &mut work, &mut scratch);
        volume.write_plane(d, &work, geo.npx);
    }
    StageTimes {
        spectra_s,
        depths_s: t_depth.elapsed().as_secs_f64(),
    }
}

/// Kernel offsets (m) per padded index `0..n` of an axis with `nin` wall and `nout` output
/// samples of spacing `d`, output start minus wall start `s` (`None`: never needed by the
/// output window).
pub(super) fn padded_offsets(
    n: usize,
    nin: usize,
    nout: usize,
    d: f64,
    s: f64,
) -> Vec<Option<f64>> {
    (0..n)
        .map(|a| {
            if a < nout {
                Some(s + a as f64 * d)
            } else if a + nin > n {
                Some(s + (a as f64 - n as f64) * d)
            } else {
                None
            }
        })
        .collect()
}

/// Fills `kbuf` (`npy × npx`) with the kernel `e^{jKr}/r` (`K = 2k = 4πf`: the round-trip
/// phase) at depth `z`, times the cell area (discrete convolution sum), at the padded offsets
/// `offy`, `offx`. (Its amplitude was `1/r²`, whose `Δ²/z²` under each wall sample outweighed the
/// focus at depths below the wall spacing.)
pub(super) fn round_trip_kernel(
    geo: &Geometry,
    offy: &[Option<f64>],
    offx: &[Option<f64>],
    f: f64,
    z: f64,
    kbuf: &mut [Complex32],
) {
    let zero = Complex32::new(0.0, 0.0);
    let cell = geo.dx * geo.dy;
    for (a, oy) in offy.iter().enumerate() {
        let row = &mut kbuf[a * geo.npx..(a + 1) * geo.npx];
        for (b, ox) in offx.iter().enumerate() {
            row[b] = match (oy, ox) {
                (Some(y), Some(x)) => {
                    let r = (x * x + y * y + z * z).sqrt();
                    // e^{jKr}/r, K = 2k = 4πf, times the cell area (discrete convolution sum).
                    let c = cis_turns(2.0 * f * r) * (cell / r);
                    Complex32::new(c.re as f32, c.im as f32)
                }
                _ => zero,
            };
        }
    }
}
