//! What the spectral paths share: the padded geometry, the FFT frequencies, the radial band limit
//! and the per-frequency lanes (transfer-function steps with their f64 re-seeds), balanced over
//! threads.

use std::sync::Arc;

use num_complex::{Complex32, Complex64};
use rayon::prelude::*;
use rustfft::{Fft, FftDirection};

use crate::propagation::kernel::cis_turns;
use crate::transient::phasor::PhasorField;
use crate::transient::reconstruct::plan::lane_scale;
use crate::transient::reconstruct::{RESEED_INTERVAL, ReconstructionPlan};

/// Frequency (cycles/m) of FFT index `k` of an `n`-point axis of spacing `d`.
#[inline]
pub(super) fn fft_freq(k: usize, n: usize, d: f64) -> f64 {
    let s = if k < n.div_ceil(2) {
        k as f64
    } else {
        k as f64 - n as f64
    };
    s / (n as f64 * d)
}

/// Shared geometry of a run.
pub(super) struct Geometry {
    pub(super) npy: usize,
    pub(super) npx: usize,
    pub(super) ny: usize,
    pub(super) nx: usize,
    pub(super) nyo: usize,
    pub(super) nxo: usize,
    pub(super) dx: f64,
    pub(super) dy: f64,
    /// Output start minus wall start (m).
    pub(super) shift: (f64, f64),
    /// Largest wall-to-voxel lateral offsets (m).
    pub(super) rho: (f64, f64),
    pub(super) fwd_x: Arc<dyn Fft<f32>>,
    pub(super) fwd_y: Arc<dyn Fft<f32>>,
    pub(super) inv_x: Arc<dyn Fft<f32>>,
    pub(super) inv_y: Arc<dyn Fft<f32>>,
}

impl Geometry {
    pub(super) fn new(plan: &ReconstructionPlan) -> Self {
        let (npy, npx) = plan.padded;
        let (ny, nx) = plan.wall.shape();
        let (nyo, nxo) = plan.output.shape();
        let (dx, dy) = (plan.wall.x.spacing(), plan.wall.y.spacing());
        let shift = (
            plan.output.x.start() - plan.wall.x.start(),
            plan.output.y.start() - plan.wall.y.start(),
        );
        let rho = (
            (shift.0 + (nxo - 1) as f64 * dx)
                .abs()
                .max((shift.0 - (nx - 1) as f64 * dx).abs()),
            (shift.1 + (nyo - 1) as f64 * dy)
                .abs()
                .max((shift.1 - (ny - 1) as f64 * dy).abs()),
        );
        let c = crate::math::buffers::caches_f32();
        Self {
            npy,
            npx,
            ny,
            nx,
            nyo,
            nxo,
            dx,
            dy,
            shift,
            rho,
            fwd_x: c.fft(npx, FftDirection::Forward),
            fwd_y: c.fft(npy, FftDirection::Forward),
            inv_x: c.fft(npx, FftDirection::Inverse),
            inv_y: c.fft(npy, FftDirection::Inverse),
        }
    }

    pub(super) fn np(&self) -> usize {
        self.npx * self.npy
    }

    /// Spectral entry `(kx, ky)` of the one-way transfer function at wave number `kk`
    /// (cycles/m), or `None` where it is evanescent or never inside the band limit at the
    /// depths `zs` (ascending).
    pub(super) fn entry(&self, kk: f64, kx: usize, ky: usize, zs: &[f64]) -> Option<SpectralEntry> {
        let nux = fft_freq(kx, self.npx, self.dx);
        let nuy = fft_freq(ky, self.npy, self.dy);
        if nux.abs() >= kk {
            return None;
        }
        let nu2 = nux * nux + nuy * nuy;
        if nu2 >= kk * kk {
            return None;
        }
        let nu = nu2.sqrt();
        let q = ((kk - nu) * (kk + nu)).sqrt();
        let zmax = band_limit_depth(nux, nuy, q, self.rho)?;
        let count = zs.partition_point(|&z| z <= zmax);
        // RSD transfer function j e^{j2πqz}/q (docs/equations.md §5.4), shifted to the
        // output window's origin; the e^{j2πqz} factor is the caller's.
        (count > 0).then(|| SpectralEntry {
            count,
            q,
            transfer: Complex64::new(0.0, 1.0 / q)
                * cis_turns(nux * self.shift.0 + nuy * self.shift.1),
        })
    }

    /// The spatial spectrum of the phasor field at kept frequency `q` into `out` (transposed
    /// layout, see [`Geometry::forward`]); `work` is `npy × npx` scratch.
    pub(super) fn spectrum(
        &self,
        pf: &PhasorField,
        q: usize,
        work: &mut [Complex32],
        out: &mut [Complex32],
    ) {
        self.place(pf.data.index_axis(ndarray::Axis(0), q), work);
        self.forward(self.ny, work, out);
    }

    /// Forward 2D FFT of `src` (`rows × npx` row-major, rows beyond are zero) into `out` in
    /// transposed layout `out[kx·npy + ky]`; `work` is `npy × npx` scratch.
    pub(super) fn forward(&self, src_rows: usize, work: &mut [Complex32], out: &mut [Complex32]) {
        let (npx, npy) = (self.npx, self.npy);
        fft_rows(&mut work[..src_rows * npx], npx, &self.fwd_x);
        let zero = Complex32::new(0.0, 0.0);
        out.par_chunks_mut(npy).enumerate().for_each(|(kx, col)| {
            for (y, o) in col.iter_mut().enumerate() {
                *o = if y < src_rows {
                    work[y * npx + kx]
                } else {
                    zero
                };
            }
        });
        fft_rows(out, npy, &self.fwd_y);
    }

    /// Inverse 2D FFT of a transposed-layout spectrum `spec` (destroyed), normalised by
    /// `1/(npx·npy)`, into `work` rows `0..nyo` (`nyo × npx`, columns `0..nxo` are the window).
    pub(super) fn inverse(&self, spec: &mut [Complex32], work: &mut [Complex32]) {
        let (npx, npy) = (self.npx, self.npy);
        fft_rows(spec, npy, &self.inv_y);
        let spec = &*spec;
        work[..self.nyo * npx]
            .par_chunks_mut(npx)
            .enumerate()
            .for_each(|(y, row)| {
                for (kx, o) in row.iter_mut().enumerate() {
                    *o = spec[kx * npy + y];
                }
            });
        fft_rows(&mut work[..self.nyo * npx], npx, &self.inv_x);
        let s = 1.0 / (npx * npy) as f32;
        work[..self.nyo * npx].par_iter_mut().for_each(|v| *v *= s);
    }

    /// Places a wall plane `(ny, nx)` into the top-left of a zeroed `npy × npx` buffer.
    pub(super) fn place(&self, plane: ndarray::ArrayView2<'_, Complex32>, work: &mut [Complex32]) {
        let zero = Complex32::new(0.0, 0.0);
        work.iter_mut().for_each(|v| *v = zero);
        for (i, row) in plane.outer_iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                work[i * self.npx + j] = v;
            }
        }
    }
}

/// One kept spectral entry of a lane ([`Geometry::entry`]).
pub(super) struct SpectralEntry {
    /// Depths `zs[..count]` keep it.
    pub(super) count: usize,
    /// `q = √(K² − ν²)` (cycles/m).
    pub(super) q: f64,
    /// `j/q · e^{j2πν·shift}`.
    pub(super) transfer: Complex64,
}

/// In-place FFTs of consecutive rows of length `len`, split across threads.
pub(super) fn fft_rows(buf: &mut [Complex32], len: usize, fft: &Arc<dyn Fft<f32>>) {
    let rows = buf.len() / len;
    if rows == 0 {
        return;
    }
    let per = rows
        .div_ceil(2 * rayon::current_num_threads().max(1))
        .max(1);
    buf.par_chunks_mut(per * len).for_each(|chunk| {
        let mut scratch = vec![Complex32::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        fft.process_with_scratch(chunk, &mut scratch);
    });
}

/// The deepest plane (m) at which spectral component `(ν_x, ν_y)` of the transfer function
/// `j e^{j2πqz}/q` (`q = √(K² − ν²)`, cycles/m) still comes from a kernel offset inside the
/// padded window, or `None` when it never does.
///
/// A component ν of `e^{jKr}/r` at depth z comes from the offset where the kernel's local
/// frequency `K ρ/r` equals ν, i.e. `ρ = z ν/q` (stationary phase). It lies within the largest
/// wall-to-voxel offsets `ρ_max` when `z |ν_a|/q ≤ ρ_max,a` on both axes, so
/// `z_max = min_a ρ_max,a q/|ν_a|`. The limit uses the radial `q`: a per-axis `√(K² − ν_a²)`
/// passes diagonal components grazing `|ν| → K`, where `1/q` is unbounded (a single entry with
/// `q ≈ 1e-8 K` was enough to fill whole planes with NaN, or to scale them by 1e8). Entries
/// with `q ≤ 0` (on or beyond the evanescent edge) are never kept.
pub(super) fn band_limit_depth(nux: f64, nuy: f64, q: f64, rho: (f64, f64)) -> Option<f64> {
    if !(q > 0.0 && q.is_finite()) {
        return None;
    }
    let lim = |nu: f64, r: f64| {
        if nu == 0.0 {
            f64::INFINITY
        } else {
            r * q / nu.abs()
        }
    };
    let z = lim(nux, rho.0).min(lim(nuy, rho.1));
    (z > 0.0).then_some(z)
}

/// One kept frequency's spectral entries, sorted so that the entries still inside the band
/// limit at depth `d` are the prefix `..active[d]`.
pub(super) struct Lane {
    /// Temporal frequency (cycles/m of path).
    pub(super) f: f64,
    pub(super) idx: Vec<u32>,
    /// `q = √(K² − ν²)` (cycles/m).
    pub(super) q: Vec<f64>,
    /// `P̂_f · j/q · e^{j2πν·shift}`.
    pub(super) seed: Vec<Complex32>,
    /// `seed · e^{j2πq z}` at the current depth.
    pub(super) state: Vec<Complex32>,
    /// `e^{j2πq dz}`.
    pub(super) step: Vec<Complex32>,
    pub(super) active: Vec<u32>,
}

impl Lane {
    pub(super) fn build(
        geo: &Geometry,
        f: f64,
        kscale: f64,
        spec: &[Complex32],
        zs: &[f64],
    ) -> Self {
        let kk = kscale * f;
        let dz = if zs.len() > 1 { zs[1] - zs[0] } else { 0.0 };
        let (npx, npy) = (geo.npx, geo.npy);
        // (depth count, index, q, seed)
        let mut ent: Vec<(u32, u32, f64, Complex32)> = Vec::new();
        for kx in 0..npx {
            for ky in 0..npy {
                let i = kx * npy + ky;
                let Some(e) = geo.entry(kk, kx, ky, zs) else {
                    continue;
                };
                let s = e.transfer * Complex64::new(f64::from(spec[i].re), f64::from(spec[i].im));
                ent.push((
                    e.count as u32,
                    i as u32,
                    e.q,
                    Complex32::new(s.re as f32, s.im as f32),
                ));
            }
        }
        ent.sort_unstable_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        let active = (0..zs.len())
            .map(|d| ent.partition_point(|e| e.0 as usize > d) as u32)
            .collect();
        let step = ent
            .iter()
            .map(|e| {
                let c = cis_turns(e.2 * dz);
                Complex32::new(c.re as f32, c.im as f32)
            })
            .collect();
        Self {
            f,
            idx: ent.iter().map(|e| e.1).collect(),
            q: ent.iter().map(|e| e.2).collect(),
            seed: ent.iter().map(|e| e.3).collect(),
            state: vec![Complex32::new(0.0, 0.0); ent.len()],
            step,
            active,
        }
    }

    pub(super) fn len(&self) -> usize {
        self.idx.len()
    }

    /// Sets the state of the first `n` entries to `seed · e^{j2πqz}` (phase in f64).
    pub(super) fn reseed(&mut self, z: f64, n: usize) {
        for i in 0..n {
            let c = cis_turns(self.q[i] * z);
            self.state[i] = self.seed[i] * Complex32::new(c.re as f32, c.im as f32);
        }
    }

    /// Adds the active states at depth `d` into `acc`, then steps them to the next depth
    /// (re-seeding at multiples of [`RESEED_INTERVAL`]).
    pub(super) fn accumulate(&mut self, d: usize, zs: &[f64], acc: &mut [Complex32]) {
        let n = self.active[d] as usize;
        if d.is_multiple_of(RESEED_INTERVAL) {
            self.reseed(zs[d], n);
        }
        for i in 0..n {
            acc[self.idx[i] as usize] += self.state[i];
            self.state[i] *= self.step[i];
        }
    }
}

/// Spreads lanes over `groups` groups of similar total size (largest first).
pub(super) fn balance(mut lanes: Vec<Lane>, groups: usize) -> Vec<Vec<Lane>> {
    lanes.sort_by_key(|l| std::cmp::Reverse(l.len()));
    let mut out: Vec<(usize, Vec<Lane>)> = (0..groups.max(1)).map(|_| (0, Vec::new())).collect();
    for l in lanes {
        let g = out
            .iter_mut()
            .min_by_key(|(s, _)| *s)
            .expect("at least one group");
        g.0 += l.len();
        g.1.push(l);
    }
    out.into_iter()
        .map(|(_, v)| v)
        .filter(|v| !v.is_empty())
        .collect()
}

/// The lanes of every kept frequency (fast and non-confocal paths), each built as soon as its
/// spatial spectrum is computed so that only `threads` full spectra exist at once.
pub(super) fn build_lanes(
    plan: &ReconstructionPlan,
    geo: &Geometry,
    pf: &PhasorField,
) -> Vec<Lane> {
    let zero = Complex32::new(0.0, 0.0);
    let np = geo.np();
    let kscale = lane_scale(plan.method);
    (0..plan.band.len())
        .into_par_iter()
        .map_init(
            || (vec![zero; np], vec![zero; np]),
            |(work, out), q| {
                geo.spectrum(pf, q, work, out);
                Lane::build(geo, plan.band.freqs[q], kscale, out, &plan.depths)
            },
        )
        .collect()
}
