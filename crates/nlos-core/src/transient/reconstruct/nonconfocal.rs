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
use crate::transient::reconstruct::lanes::{
    Block, Geometry, Split, SplitBuf, balance, build_lanes,
};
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
    // Per group: the block's spectra (split parts), one plane's spectrum, FFT scratch, the
    // block's summed planes, lane scratch.
    struct Bufs {
        spec: SplitBuf,
        plane: Vec<Complex32>,
        work: Vec<Complex32>,
        acc: Vec<Complex32>,
        state: SplitBuf,
        scratch: Vec<Complex32>,
    }
    let mut bufs: Vec<Bufs> = groups
        .iter()
        .map(|_| Bufs {
            spec: SplitBuf {
                re: vec![0.0; r * np],
                im: vec![0.0; r * np],
            },
            plane: vec![zero; np],
            work: vec![zero; nyo * geo.npx],
            acc: vec![zero; r * nwin],
            state: SplitBuf::default(),
            scratch: Vec::new(),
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
            .for_each(|(g, b)| {
                let Bufs {
                    spec,
                    plane,
                    work,
                    acc,
                    state,
                    scratch,
                } = b;
                acc[..planes * nwin].fill(zero);
                for lane in g {
                    let (re, im) = (&mut spec.re[..planes * np], &mut spec.im[..planes * np]);
                    re.fill(0.0);
                    im.fill(0.0);
                    let b = Block {
                        d0,
                        planes,
                        lo: 0,
                        width: np,
                    };
                    lane.add_block(zs, b, Split { re, im }, state);
                    for k in 0..planes {
                        let (re, im) = (&spec.re[k * np..(k + 1) * np], &spec.im[k * np..]);
                        for ((p, &a), &b) in plane.iter_mut().zip(re).zip(im) {
                            *p = Complex32::new(a, b);
                        }
                        // The groups are the parallelism: the FFTs on this thread.
                        geo.inverse(plane, work, scratch);
                        let f = lane.f;
                        let rows = acc[k * nwin..(k + 1) * nwin].chunks_mut(nxo);
                        let dist = dist[k * nwin..(k + 1) * nwin].chunks(nxo);
                        for (y, (acc, dist)) in rows.zip(dist).enumerate() {
                            let u = &work[y * geo.npx..y * geo.npx + nxo];
                            for ((a, &dv), &u) in acc.iter_mut().zip(dist).zip(u) {
                                // Illumination leg |v − l| as a phase (module docs).
                                let c = cis_turns(f * dv);
                                *a += u * Complex32::new(c.re as f32, c.im as f32);
                            }
                        }
                    }
                }
            });
        let (first, rest) = bufs.split_at_mut(1);
        let acc0 = &mut first[0].acc;
        for r in rest.iter() {
            for (v, w) in acc0[..planes * nwin].iter_mut().zip(&r.acc) {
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
