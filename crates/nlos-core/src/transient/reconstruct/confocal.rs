//! [`ReconMethod::ConfocalFast`](super::ReconMethod::ConfocalFast): one-way propagation at half
//! speed through the analytic transfer function, the kept frequencies summed in the spectral
//! domain, one inverse 2D FFT per depth (module docs of [`super`]).

use std::time::Instant;

use num_complex::Complex32;
use rayon::prelude::*;

use crate::transient::phasor::PhasorField;
use crate::transient::reconstruct::lanes::{Block, Geometry, Split, SplitBuf, build_lanes};
use crate::transient::reconstruct::{RESEED_INTERVAL, ReconstructionPlan, StageTimes, Volume};

/// Spatial-index chunk of [`confocal_fast`]: its accumulators for a block of depths
/// (`RESEED_INTERVAL × CHUNK` c32, 128 KiB) stay in cache while every lane adds to them.
pub(super) const CHUNK: usize = 1024;

/// [`ReconMethod::ConfocalFast`]: per block of [`RESEED_INTERVAL`] depths, every lane's stepped
/// spectral terms summed into each spatial-index chunk (chunks in parallel, each owning its
/// accumulators: no reduction), then one inverse 2D FFT per depth.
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
    let width = CHUNK.min(np);
    // Chunk-major, real and imaginary parts apart: chunk c holds `[k][i − c·width]` for the
    // block's planes k.
    let mut block_re = vec![0.0f32; RESEED_INTERVAL * np];
    let mut block_im = vec![0.0f32; RESEED_INTERVAL * np];
    // The block's planes after their inverse FFTs (rows 0..nyo), transformed side by side.
    let mut outs = vec![vec![zero; geo.nyo * geo.npx]; RESEED_INTERVAL.min(zs.len())];
    for d0 in (0..zs.len()).step_by(RESEED_INTERVAL) {
        let planes = RESEED_INTERVAL.min(zs.len() - d0);
        block_re
            .par_chunks_mut(RESEED_INTERVAL * width)
            .zip(block_im.par_chunks_mut(RESEED_INTERVAL * width))
            .enumerate()
            .for_each_init(SplitBuf::default, |state, (c, (re, im))| {
                let lo = c * width;
                let w = width.min(np - lo);
                let (re, im) = (&mut re[..planes * w], &mut im[..planes * w]);
                re.fill(0.0);
                im.fill(0.0);
                for lane in &lanes {
                    let b = Block {
                        d0,
                        planes,
                        lo,
                        width: w,
                    };
                    lane.add_block(zs, b, Split { re, im }, state);
                }
            });
        let (block_re, block_im) = (&block_re, &block_im);
        outs[..planes].par_iter_mut().enumerate().for_each_init(
            || (vec![zero; np], Vec::new()),
            |(plane, scratch), (k, work)| {
                let chunks = block_re
                    .chunks(RESEED_INTERVAL * width)
                    .zip(block_im.chunks(RESEED_INTERVAL * width));
                for (c, (re, im)) in chunks.enumerate() {
                    let lo = c * width;
                    let w = width.min(np - lo);
                    let (re, im) = (&re[k * w..(k + 1) * w], &im[k * w..(k + 1) * w]);
                    for ((p, &a), &b) in plane[lo..lo + w].iter_mut().zip(re).zip(im) {
                        *p = Complex32::new(a, b);
                    }
                }
                geo.inverse(plane, work, scratch);
            },
        );
        for (k, work) in outs[..planes].iter().enumerate() {
            volume.write_plane(d0 + k, work, geo.npx);
        }
    }
    StageTimes {
        spectra_s,
        depths_s: t_depth.elapsed().as_secs_f64(),
    }
}
