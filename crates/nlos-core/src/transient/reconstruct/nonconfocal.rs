//! [`ReconMethod::NonConfocal`](super::ReconMethod::NonConfocal): one fixed laser spot, the
//! laser-to-voxel leg as its exact phase, one inverse FFT per (frequency, depth) (module docs of
//! [`super`]).

use std::time::Instant;

use num_complex::Complex32;
use rayon::prelude::*;

use crate::error::{NlosError, Result};
use crate::propagation::kernel::cis_turns;
use crate::transient::capture::Acquisition;
use crate::transient::phasor::PhasorField;
use crate::transient::reconstruct::lanes::{Block, Geometry, balance, build_lanes};
use crate::transient::reconstruct::{RESEED_INTERVAL, ReconstructionPlan, StageTimes, Volume};

/// [`ReconMethod::NonConfocal`]: per depth and lane, the lane's spectral terms through one inverse
/// 2D FFT, times the illumination phase of each voxel, summed over the lanes.
pub(super) fn non_confocal(
    plan: &ReconstructionPlan,
    geo: &Geometry,
    pf: &PhasorField,
    volume: &mut Volume<'_>,
) -> Result<StageTimes> {
    // Planning pairs this method with non-confocal captures only, and `check_capture` holds
    // the capture to the plan's acquisition.
    let Acquisition::NonConfocal { laser } = plan.acquisition else {
        return Err(NlosError::Internal(
            "non-confocal path reached with a confocal plan".into(),
        ));
    };
    let t = Instant::now();
    let lanes = build_lanes(plan, geo, pf);
    let spectra_s = t.elapsed().as_secs_f64();
    let t_depth = Instant::now();
    let zs = &plan.depths;
    let zero = Complex32::new(0.0, 0.0);
    let np = geo.np();
    let (nyo, nxo) = (geo.nyo, geo.nxo);
    let groups = balance(lanes, rayon::current_num_threads().max(1));
    let nwin = nyo * nxo;
    let ox = plan.output.x.coords();
    let oy = plan.output.y.coords();
    let r = RESEED_INTERVAL;
    // Per group: the block's spectra, FFT scratch, the block's summed planes, lane scratch.
    type Bufs = (
        Vec<Complex32>,
        Vec<Complex32>,
        Vec<Complex32>,
        Vec<Complex32>,
    );
    let mut bufs: Vec<Bufs> = groups
        .iter()
        .map(|_| {
            (
                vec![zero; r * np],
                vec![zero; nyo * geo.npx],
                vec![zero; r * nwin],
                Vec::new(),
            )
        })
        .collect();
    let mut dist = vec![0.0f64; r * nwin];
    for d0 in (0..zs.len()).step_by(r) {
        let planes = r.min(zs.len() - d0);
        // |v − l| per voxel of the block's planes, f64.
        dist[..planes * nwin]
            .par_iter_mut()
            .enumerate()
            .for_each(|(p, dv)| {
                let (k, p) = (p / nwin, p % nwin);
                let (x, y, z) = (ox[p % nxo], oy[p / nxo], zs[d0 + k]);
                *dv = ((x - laser[0]).powi(2) + (y - laser[1]).powi(2) + (z - laser[2]).powi(2))
                    .sqrt();
            });
        let dist = &dist;
        groups
            .par_iter()
            .zip(bufs.par_iter_mut())
            .for_each(|(g, (spec, work, acc, state))| {
                acc[..planes * nwin].fill(zero);
                for lane in g {
                    spec[..planes * np].fill(zero);
                    let b = Block {
                        d0,
                        planes,
                        lo: 0,
                        width: np,
                    };
                    lane.add_block(zs, b, spec, state);
                    for k in 0..planes {
                        geo.inverse(&mut spec[k * np..(k + 1) * np], work);
                        let f = lane.f;
                        let (acc, dist) = (&mut acc[k * nwin..], &dist[k * nwin..]);
                        for (p, a) in acc[..nwin].iter_mut().enumerate() {
                            // Illumination leg |v − l| as a phase (module docs).
                            let c = cis_turns(f * dist[p]);
                            let u = work[(p / nxo) * geo.npx + p % nxo];
                            *a += u * Complex32::new(c.re as f32, c.im as f32);
                        }
                    }
                }
            });
        let (first, rest) = bufs.split_at_mut(1);
        let acc0 = &mut first[0].2;
        for r in rest.iter() {
            for (v, w) in acc0[..planes * nwin].iter_mut().zip(&r.2) {
                *v += *w;
            }
        }
        for k in 0..planes {
            volume.write_plane(d0 + k, &acc0[k * nwin..(k + 1) * nwin], nxo);
        }
    }
    Ok(StageTimes {
        spectra_s,
        depths_s: t_depth.elapsed().as_secs_f64(),
    })
}
