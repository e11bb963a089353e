//! [`ReconMethod::ConfocalFast`](super::ReconMethod::ConfocalFast): one-way propagation at half
//! speed through the analytic transfer function, the kept frequencies summed in the spectral
//! domain, one inverse 2D FFT per depth (module docs of [`super`]).

use std::time::Instant;

use num_complex::Complex32;
use rayon::prelude::*;

use crate::transient::phasor::PhasorField;
use crate::transient::reconstruct::lanes::{Geometry, balance, build_lanes};
use crate::transient::reconstruct::{ReconstructionPlan, StageTimes, Volume};

/// [`ReconMethod::ConfocalFast`]: per depth, the lanes' stepped spectral terms summed per group in
/// parallel, the groups summed, and one inverse 2D FFT.
pub(super) fn confocal_fast(
    plan: &ReconstructionPlan,
    geo: &Geometry,
    pf: &PhasorField,
    volume: &mut Volume<'_>,
) -> StageTimes {
    let t = Instant::now();
    let lanes = build_lanes(plan, geo, pf);
    let spectra_s = t.elapsed().as_secs_f64();
    let t_depth = Instant::now();
    let zs = &plan.depths;
    let zero = Complex32::new(0.0, 0.0);
    let np = geo.np();
    let mut groups = balance(lanes, rayon::current_num_threads().max(1));
    let mut accs: Vec<Vec<Complex32>> = groups.iter().map(|_| vec![zero; np]).collect();
    let mut work = vec![zero; geo.nyo * geo.npx];
    for d in 0..zs.len() {
        groups
            .par_iter_mut()
            .zip(accs.par_iter_mut())
            .for_each(|(g, acc)| {
                acc.iter_mut().for_each(|v| *v = zero);
                for lane in g.iter_mut() {
                    lane.accumulate(d, zs, acc);
                }
            });
        let (first, rest) = accs.split_at_mut(1);
        let first = &mut first[0];
        if !rest.is_empty() {
            first
                .par_chunks_mut(4096)
                .enumerate()
                .for_each(|(c, chunk)| {
                    for r in rest.iter() {
                        for (v, w) in chunk.iter_mut().zip(&r[c * 4096..]) {
                            *v += *w;
                        }
                    }
                });
        }
        geo.inverse(first, &mut work);
        volume.write_plane(d, &work, geo.npx);
    }
    StageTimes {
        spectra_s,
        depths_s: t_depth.elapsed().as_secs_f64(),
    }
}
