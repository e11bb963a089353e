//! What the spectral paths share: the padded geometry, the FFT frequencies, the radial band limit
//! and the per-frequency lanes (transfer-function steps with their f64 re-seeds), balanced over
//! threads.

use std::sync::Arc;

use num_complex::{Complex32, Complex64};
use rayon::prelude::*;
use rustfft::{Fft, FftDirection};

use crate::propagation::kernel::cis_turns;
use crate::transient::phasor::PhasorField;
use crate::transient::reconstruct::ReconstructionPlan;
use crate::transient::reconstruct::plan::lane_scale;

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
    /// `e^{j2π ν_x shift_x}` per `kx` and `e^{j2π ν_y shift_y}` per `ky`: the output window's
    /// origin shift, separable (one table entry each instead of a phase per spectral entry).
    shift_x: Vec<Complex64>,
    shift_y: Vec<Complex64>,
    /// `ν_x` per `kx`, `ν_y` per `ky` (cycles/m).
    nu_x: Vec<f64>,
    nu_y: Vec<f64>,
    /// `ρ_max,x/|ν_x|` per `kx` and `ρ_max,y/|ν_y|` per `ky` (∞ at ν = 0): the band limit's
    /// depth per unit `q` ([`band_limit_depth`]).
    reach_x: Vec<f64>,
    reach_y: Vec<f64>,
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
        let table = |n: usize, d: f64, s: f64| -> Vec<Complex64> {
            (0..n).map(|k| cis_turns(fft_freq(k, n, d) * s)).collect()
        };
        let nu = |n: usize, d: f64| -> Vec<f64> { (0..n).map(|k| fft_freq(k, n, d)).collect() };
        let reach = |nu: &[f64], r: f64| -> Vec<f64> {
            nu.iter()
                .map(|&v| if v == 0.0 { f64::INFINITY } else { r / v.abs() })
                .collect()
        };
        let (nu_x, nu_y) = (nu(npx, dx), nu(npy, dy));
        Self {
            shift_x: table(npx, dx, shift.0),
            shift_y: table(npy, dy, shift.1),
            reach_x: reach(&nu_x, rho.0),
            reach_y: reach(&nu_y, rho.1),
            nu_x,
            nu_y,
            npy,
            npx,
            ny,
            nx,
            nyo,
            nxo,
            dx,
            dy,
            shift,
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
        let (nux, nuy) = (self.nu_x[kx], self.nu_y[ky]);
        if nux.abs() >= kk {
            return None;
        }
        let nu2 = nux * nux + nuy * nuy;
        if nu2 >= kk * kk {
            return None;
        }
        let nu = nu2.sqrt();
        let q = ((kk - nu) * (kk + nu)).sqrt();
        let zmax = band_limit_depth(q, self.reach_x[kx], self.reach_y[ky])?;
        let count = depths_upto(zs, zmax);
        // RSD transfer function j e^{j2πqz}/q (docs/equations.md §5.4), shifted to the
        // output window's origin; the e^{j2πqz} factor is the caller's.
        (count > 0).then(|| SpectralEntry {
            count,
            q,
            transfer: Complex64::new(0.0, 1.0 / q) * (self.shift_x[kx] * self.shift_y[ky]),
        })
    }

    /// The spatial spectrum of the phasor field at kept frequency `q` into `out` (transposed
    /// layout, see [`Geometry::forward`]); `work` is `npy × npx` scratch, `scratch` the FFTs'.
    pub(super) fn spectrum(
        &self,
        pf: &PhasorField,
        q: usize,
        (work, scratch): (&mut [Complex32], &mut Vec<Complex32>),
        out: &mut [Complex32],
    ) {
        self.place(pf.data.index_axis(ndarray::Axis(0), q), work);
        self.forward(self.ny, (work, scratch), out);
    }

    /// Forward 2D FFT of `src` (`rows × npx` row-major, rows beyond are zero) into `out` in
    /// transposed layout `out[kx·npy + ky]`; `work` is `npy × npx` scratch, `scratch` the
    /// FFTs' (resized as needed). On the calling thread: its callers transform one frequency
    /// (or kernel) per thread.
    pub(super) fn forward(
        &self,
        src_rows: usize,
        (work, scratch): (&mut [Complex32], &mut Vec<Complex32>),
        out: &mut [Complex32],
    ) {
        let (npx, npy) = (self.npx, self.npy);
        let zero = Complex32::new(0.0, 0.0);
        fit_scratch(scratch, [&self.fwd_x, &self.fwd_y]);
        if src_rows > 0 {
            self.fwd_x
                .process_with_scratch(&mut work[..src_rows * npx], scratch);
        }
        for (kx, col) in out.chunks_mut(npy).enumerate() {
            for (y, o) in col.iter_mut().enumerate() {
                *o = if y < src_rows {
                    work[y * npx + kx]
                } else {
                    zero
                };
            }
        }
        self.fwd_y.process_with_scratch(out, scratch);
    }

    /// Inverse 2D FFT of a transposed-layout spectrum `spec` (destroyed), normalised by
    /// `1/(npx·npy)`, into `work` rows `0..nyo` (`nyo × npx`, columns `0..nxo` are the window);
    /// `scratch` is the FFTs' (resized as needed). On the calling thread: its callers transform
    /// planes (or lanes) side by side.
    pub(super) fn inverse(
        &self,
        spec: &mut [Complex32],
        work: &mut [Complex32],
        scratch: &mut Vec<Complex32>,
    ) {
        let (npx, npy) = (self.npx, self.npy);
        fit_scratch(scratch, [&self.inv_x, &self.inv_y]);
        self.inv_y.process_with_scratch(spec, scratch);
        let rows = &mut work[..self.nyo * npx];
        // The transpose in 16 × 16 tiles: each column's 16 rows are one contiguous read.
        const T: usize = 16;
        for y0 in (0..self.nyo).step_by(T) {
            for kx0 in (0..npx).step_by(T) {
                for y in y0..(y0 + T).min(self.nyo) {
                    let row = &mut rows[y * npx..(y + 1) * npx];
                    for kx in kx0..(kx0 + T).min(npx) {
                        row[kx] = spec[kx * npy + y];
                    }
                }
            }
        }
        self.inv_x.process_with_scratch(rows, scratch);
        let s = 1.0 / (npx * npy) as f32;
        rows.iter_mut().for_each(|v| *v *= s);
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

/// Grows `scratch` to what the in-place FFTs `ffts` need.
fn fit_scratch(scratch: &mut Vec<Complex32>, ffts: [&Arc<dyn Fft<f32>>; 2]) {
    let need = ffts
        .iter()
        .map(|f| f.get_inplace_scratch_len())
        .max()
        .unwrap_or(0);
    if scratch.len() < need {
        scratch.resize(need, Complex32::new(0.0, 0.0));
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

/// The deepest plane (m) at which spectral component `(ν_x, ν_y)` of the transfer function
/// `j e^{j2πqz}/q` (`q = √(K² − ν²)`, cycles/m) still comes from a kernel offset inside the
/// padded window, or `None` when it never does; `reach_a = ρ_max,a/|ν_a|` (∞ for ν_a = 0).
///
/// A component ν of `e^{jKr}/r` at depth z comes from the offset where the kernel's local
/// frequency `K ρ/r` equals ν, i.e. `ρ = z ν/q` (stationary phase). It lies within the largest
/// wall-to-voxel offsets `ρ_max` when `z |ν_a|/q ≤ ρ_max,a` on both axes, so
/// `z_max = q · min_a ρ_max,a/|ν_a|`. The limit uses the radial `q`: a per-axis `√(K² − ν_a²)`
/// passes diagonal components grazing `|ν| → K`, where `1/q` is unbounded (a single entry with
/// `q ≈ 1e-8 K` was enough to fill whole planes with NaN, or to scale them by 1e8). Entries
/// with `q ≤ 0` (on or beyond the evanescent edge) are never kept.
pub(super) fn band_limit_depth(q: f64, reach_x: f64, reach_y: f64) -> Option<f64> {
    if !(q > 0.0 && q.is_finite()) {
        return None;
    }
    let z = q * reach_x.min(reach_y);
    (z > 0.0).then_some(z)
}

/// The number of depths of `zs` (ascending) at most `zmax`: `zs.partition_point(|&z| z <= zmax)`
/// ([`DepthCount::upto`]).
#[inline]
pub(super) fn depths_upto(zs: &[f64], zmax: f64) -> usize {
    DepthCount::new(zs).upto(zmax)
}

/// Counts of depths of `zs` (ascending) up to a limit, found from the spacing of the first
/// two (the plan's depths are uniform; its reciprocal taken once) and then checked against
/// the neighbours, so exact for any ascending `zs`.
pub(super) struct DepthCount<'a> {
    zs: &'a [f64],
    /// `1/(zs[1] − zs[0])` where the first two ascend, else 0 (start at one depth).
    inv: f64,
}

impl<'a> DepthCount<'a> {
    pub(super) fn new(zs: &'a [f64]) -> Self {
        let inv = if zs.len() > 1 && zs[1] > zs[0] {
            1.0 / (zs[1] - zs[0])
        } else {
            0.0
        };
        Self { zs, inv }
    }

    /// `zs.partition_point(|&z| z <= zmax)`.
    #[inline]
    pub(super) fn upto(&self, zmax: f64) -> usize {
        let zs = self.zs;
        let n = zs.len();
        // `zmax` NaN or below the first depth: none.
        if n == 0 || zmax.partial_cmp(&zs[0]).is_none_or(|o| o.is_lt()) {
            return 0;
        }
        // The estimate is ≥ 0, so truncation is its floor (f64::floor is a libm call without
        // SSE4.1); ∞ saturates, and the result is clamped to 1..=n. A rounding of the product
        // off by one is corrected below.
        let mut c = (((zmax - zs[0]) * self.inv) as usize)
            .saturating_add(1)
            .clamp(1, n);
        while c > 1 && zs[c - 1] > zmax {
            c -= 1;
        }
        while c < n && zs[c] <= zmax {
            c += 1;
        }
        c
    }
}

/// A block of [`Lane::add_block`]: the depths `d0..d0 + planes` of the spatial indices
/// `lo..lo + width`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Block {
    pub(super) d0: usize,
    pub(super) planes: usize,
    pub(super) lo: usize,
    pub(super) width: usize,
}

/// One kept frequency's spectral entries in ascending spatial index (the transposed spectrum
/// layout `kx·npy + ky`), so that the entries of an index range are one contiguous run.
pub(super) struct Lane {
    /// Temporal frequency (cycles/m of path).
    pub(super) f: f64,
    /// `q = √(K² − ν²)` (cycles/m).
    pub(super) q: Vec<f64>,
    /// `P̂_f · j/q · e^{j2πν·shift}`.
    pub(super) seed: Vec<Complex32>,
    /// `e^{j2πq dz}`, real and imaginary parts apart (the depth loop runs on split parts: its
    /// complex multiply vectorises without shuffles).
    pub(super) step_re: Vec<f32>,
    pub(super) step_im: Vec<f32>,
    /// Depths `zs[..count]` keep the entry (the band limit, [`Geometry::entry`]).
    pub(super) count: Vec<u32>,
    /// The entries' spatial indices, as runs of consecutive ones in order: each is one
    /// contiguous, vectorisable slice of every plane ([`Lane::add_block`]); a lane stores no
    /// index per entry.
    runs: Vec<Run>,
}

/// Entries `start..end` of a [`Lane`], at the consecutive spatial indices from `at`.
#[derive(Debug, Clone, Copy)]
struct Run {
    start: u32,
    end: u32,
    at: u32,
}

impl Run {
    fn len(self) -> usize {
        (self.end - self.start) as usize
    }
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
        // The kept entries fill at most the disk |ν| < K of the spectrum's cells.
        let cell = (npx as f64 * geo.dx).recip() * (npy as f64 * geo.dy).recip();
        let cap = ((std::f64::consts::PI * kk * kk / cell) as usize + npx + npy).min(npx * npy);
        let mut lane = Self {
            f,
            q: Vec::with_capacity(cap),
            seed: Vec::with_capacity(cap),
            // Filled from q below.
            step_re: Vec::new(),
            step_im: Vec::new(),
            count: Vec::with_capacity(cap),
            runs: Vec::new(),
        };
        // Geometry::entry a column at a time: q and the band-limit depth for every ky in a
        // pass without branches (it vectorises), then the kept entries; the same arithmetic
        // and the same tests as `entry`, so the same lane (`lane_equals_entries` below).
        let (mut qs, mut zmaxs) = (vec![0.0; npy], vec![0.0; npy]);
        let kk2 = kk * kk;
        let counts = DepthCount::new(zs);
        for kx in 0..npx {
            let nux = geo.nu_x[kx];
            if nux.abs() >= kk {
                continue;
            }
            let rx = geo.reach_x[kx];
            for (((q, zm), &nuy), &ry) in qs
                .iter_mut()
                .zip(zmaxs.iter_mut())
                .zip(&geo.nu_y)
                .zip(&geo.reach_y)
            {
                let nu2 = nux * nux + nuy * nuy;
                let nu = nu2.sqrt();
                let v = ((kk - nu) * (kk + nu)).sqrt();
                *q = if nu2 < kk2 { v } else { f64::NAN };
                *zm = *q * rx.min(ry);
            }
            for (ky, (&q, &zmax)) in qs.iter().zip(&zmaxs).enumerate() {
                // band_limit_depth's tests (NaN fails both).
                if !(q > 0.0 && q.is_finite() && zmax > 0.0) {
                    continue;
                }
                let count = counts.upto(zmax);
                if count == 0 {
                    continue;
                }
                let i = kx * npy + ky;
                let transfer = Complex64::new(0.0, 1.0 / q) * (geo.shift_x[kx] * geo.shift_y[ky]);
                let s = transfer * Complex64::new(f64::from(spec[i].re), f64::from(spec[i].im));
                let e = lane.q.len() as u32;
                match lane.runs.last_mut() {
                    Some(r) if (r.at as usize) + r.len() == i => r.end = e + 1,
                    _ => lane.runs.push(Run {
                        start: e,
                        end: e + 1,
                        at: i as u32,
                    }),
                }
                lane.q.push(q);
                lane.seed.push(Complex32::new(s.re as f32, s.im as f32));
                lane.count.push(count as u32);
            }
        }
        // A separate pass without branches: it vectorises.
        let steps = lane.q.iter().map(|&q| cis_turns(q * dz));
        let (re, im): (Vec<f32>, Vec<f32>) = steps.map(|c| (c.re as f32, c.im as f32)).unzip();
        lane.step_re = re;
        lane.step_im = im;
        lane
    }

    pub(super) fn len(&self) -> usize {
        self.q.len()
    }

    /// The entries with spatial index in `lo..hi`.
    fn range(&self, lo: usize, hi: usize) -> std::ops::Range<usize> {
        self.entries_below(lo)..self.entries_below(hi)
    }

    /// The number of entries with spatial index below `x`.
    fn entries_below(&self, x: usize) -> usize {
        // The first run that does not end at or below x.
        let k = self.runs.partition_point(|r| r.at as usize + r.len() <= x);
        match self.runs.get(k) {
            None => self.len(),
            Some(r) => r.start as usize + x.saturating_sub(r.at as usize).min(r.len()),
        }
    }

    /// Every entry's spatial index (for the tests: the lane stores runs).
    #[cfg(test)]
    fn indices(&self) -> Vec<usize> {
        self.runs
            .iter()
            .flat_map(|r| (0..r.len()).map(move |k| r.at as usize + k))
            .collect()
    }

    /// Adds this lane's terms ([`Block`]) at the depths `zs[d0..d0 + planes]` (`planes ≤`
    /// [`RESEED_INTERVAL`](super::RESEED_INTERVAL), `d0` a multiple of it) of the entries with
    /// spatial index in `lo..lo + width` into `out.re/im[k·width + (i − lo)]`, `k < planes`. Each
    /// entry starts from `seed · e^{j2πq z_{d0}}` (phase in f64, the re-seed) and steps by
    /// `e^{j2πq dz}` in f32; entries past their band limit add nothing. `state` is scratch.
    pub(super) fn add_block(&self, zs: &[f64], b: Block, out: Split<'_>, state: &mut SplitBuf) {
        let Block {
            d0,
            planes,
            lo,
            width,
        } = b;
        let r = self.range(lo, lo + width);
        let (q, seed, count) = (
            &self.q[r.clone()],
            &self.seed[r.clone()],
            &self.count[r.clone()],
        );
        let (step_re, step_im) = (&self.step_re[r.clone()], &self.step_im[r.clone()]);
        reseed(q, seed, zs[d0], state);
        // The lane's runs within the entries `r`, clipped to them (the runs of the slice).
        let first = self
            .runs
            .partition_point(|run| (run.end as usize) <= r.start);
        let last = first + self.runs[first..].partition_point(|run| (run.start as usize) < r.end);
        let runs = &self.runs[first..last];
        for k in 0..planes {
            let d = (d0 + k) as u32;
            let plane_re = &mut out.re[k * width..(k + 1) * width];
            let plane_im = &mut out.im[k * width..(k + 1) * width];
            for &run in runs {
                let a_abs = (run.start as usize).max(r.start);
                let (a, b) = (a_abs - r.start, (run.end as usize).min(r.end) - r.start);
                if a >= b {
                    continue;
                }
                let at = run.at as usize + (a_abs - run.start as usize) - lo;
                let n = b - a;
                add_run(
                    d,
                    (&mut plane_re[at..at + n], &mut plane_im[at..at + n]),
                    (&mut state.re[a..b], &mut state.im[a..b]),
                    (&step_re[a..b], &step_im[a..b]),
                    &count[a..b],
                );
            }
        }
    }
}

/// Split real and imaginary parts of a block of planes ([`Lane::add_block`]).
pub(super) struct Split<'a> {
    pub(super) re: &'a mut [f32],
    pub(super) im: &'a mut [f32],
}

/// Owned split parts: the stepped state of a lane's run ([`Lane::add_block`]).
#[derive(Default)]
pub(super) struct SplitBuf {
    pub(super) re: Vec<f32>,
    pub(super) im: Vec<f32>,
}

/// One run of one plane: `dst += state` where depth `d` is within the entry's band limit
/// (`d < count`), then `state *= step` — on split parts, all slices of one length, so the loop
/// vectorises (the same products and sums as `Complex32`'s, in the same order).
#[inline]
fn add_run(
    d: u32,
    dst: (&mut [f32], &mut [f32]),
    state: (&mut [f32], &mut [f32]),
    step: (&[f32], &[f32]),
    count: &[u32],
) {
    let n = count.len();
    let (dr, di) = (&mut dst.0[..n], &mut dst.1[..n]);
    let (sr, si) = (&mut state.0[..n], &mut state.1[..n]);
    let (tr, ti) = (&step.0[..n], &step.1[..n]);
    for j in 0..n {
        let (x, y) = (sr[j], si[j]);
        let keep = d < count[j];
        dr[j] += if keep { x } else { 0.0 };
        di[j] += if keep { y } else { 0.0 };
        sr[j] = x * tr[j] - y * ti[j];
        si[j] = x * ti[j] + y * tr[j];
    }
}

/// `e^{j2π t}` with the turns reduced exactly in f64 (nearest quarter turn by adding and
/// subtracting 1.5·2⁵², valid for |t| < 2⁴⁹) and the rest evaluated in f32 on |y| ≤ π/4
/// (sin to y⁹, cos to y¹⁰: truncation ≤ 3e-9): no branches, no integer conversion, so a loop
/// of it vectorises. Error ≤ 2.5e-7 in each part (measured 7.2e-8, tested).
/// (The re-seed uses its two parts in separate passes, [`reseed`]; this whole form is what
/// the tests hold them to.)
#[cfg(test)]
pub(super) fn cis_turns_f32(t: f64) -> Complex32 {
    let (y, k) = reduce_turns(t);
    cis_reduced(y, k)
}

/// The f64 part of [`cis_turns_f32`]: the angle less its nearest quarter turn (radians, f32)
/// and that quarter turn's index `k ∈ {−2, −1, 0, 1, 2}` (as f32).
#[inline]
fn reduce_turns(t: f64) -> (f32, f32) {
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let r = (4.0 * t + ROUND) - ROUND;
    // The quadrant r − 4·round(r/4) ∈ {−2, −1, 0, 1, 2} (−2 and 2 are the same half turn).
    let k = (r - 4.0 * ((0.25 * r + ROUND) - ROUND)) as f32;
    let y = (std::f64::consts::TAU * (t - 0.25 * r)) as f32;
    (y, k)
}

/// The f32 part of [`cis_turns_f32`]: `e^{j(y + kπ/2)}` from the reduced angle and quadrant.
#[inline]
fn cis_reduced(y: f32, k: f32) -> Complex32 {
    let y2 = y * y;
    let s =
        y * (1.0 + y2 * (-1.0 / 6.0 + y2 * (1.0 / 120.0 + y2 * (-1.0 / 5040.0 + y2 / 362_880.0))));
    let c = 1.0
        + y2 * (-0.5
            + y2 * (1.0 / 24.0 + y2 * (-1.0 / 720.0 + y2 * (1.0 / 40_320.0 - y2 / 3_628_800.0))));
    let ka = k.abs();
    if ka == 1.0 {
        // A quarter turn either way: (−s, c)·k.
        Complex32::new(-s * k, c * k)
    } else {
        // None or a half turn: (c, s)·(1 − |k|).
        let sign = 1.0 - ka;
        Complex32::new(c * sign, s * sign)
    }
}

/// `out[i] = seed[i] · e^{j2π q[i] z}` ([`cis_turns_f32`]): the re-seed of a block. In chunks,
/// each in two passes: the f64 reduction of the turns (two lanes a vector), then the f32
/// polynomials and the product (four lanes a vector); the same operations as
/// `seed[i] * cis_turns_f32(q[i] * z)`.
fn reseed(q: &[f64], seed: &[Complex32], z: f64, out: &mut SplitBuf) {
    const CHUNK: usize = 64;
    out.re.resize(q.len(), 0.0);
    out.im.resize(q.len(), 0.0);
    let outs = out.re.chunks_mut(CHUNK).zip(out.im.chunks_mut(CHUNK));
    for ((qc, sc), (rc, ic)) in q.chunks(CHUNK).zip(seed.chunks(CHUNK)).zip(outs) {
        let (mut y, mut k) = ([0.0f32; CHUNK], [0.0f32; CHUNK]);
        for ((y, k), &q) in y.iter_mut().zip(k.iter_mut()).zip(qc) {
            (*y, *k) = reduce_turns(q * z);
        }
        for ((((re, im), &s), &y), &k) in rc.iter_mut().zip(ic.iter_mut()).zip(sc).zip(&y).zip(&k) {
            let c = s * cis_reduced(y, k);
            *re = c.re;
            *im = c.im;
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
            || (vec![zero; np], vec![zero; np], Vec::new()),
            |(work, out, scratch), q| {
                geo.spectrum(pf, q, (work, scratch), out);
                Lane::build(geo, plan.band.freqs[q], kscale, out, &plan.depths)
            },
        )
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest error of [`cis_turns_f32`] against `e^{j2π t}` (each part, absolute): the f32
    /// rounding of the reduced angle (≤ 6e-8 of π/4) and of the polynomials' terms; measured 7.2e-8
    /// in the test below.
    const CIS_F32_ERROR: f32 = 2.5e-7;

    /// A confocal plan on an `nx × 12` wall (0.5 × 0.4 m, 512 bins of 5 mm; λ_c 6 cm, 4 cycles)
    /// at `depths`, and a deterministic test spectrum on its padded grid.
    fn test_plan(
        nx: usize,
        depths: crate::transient::reconstruct::Depths,
    ) -> (ReconstructionPlan, Vec<Complex32>) {
        use crate::propagation::grid::{Grid1, Grid2};
        use crate::transient::capture::{Acquisition, Transient};
        use crate::transient::phasor::Pulse;
        use crate::transient::reconstruct::ReconOptions;
        let wall = Grid2::new(
            Grid1::centered(nx, 0.5 / nx as f64).unwrap(),
            Grid1::centered(12, 0.4 / 12.0).unwrap(),
        );
        let data = ndarray::Array3::<f32>::zeros((12, nx, 512));
        let t = Transient::new(data, wall, 0.0, 0.005, Acquisition::Confocal).unwrap();
        let pulse = Pulse::new(0.06, 4.0).unwrap();
        let plan = ReconstructionPlan::new(&t, &pulse, depths, &ReconOptions::default()).unwrap();
        let np = plan.padded.0 * plan.padded.1;
        let spec = (0..np)
            .map(|i| Complex32::new((i as f32 * 0.37).sin(), (i as f32 * 0.11).cos()))
            .collect();
        (plan, spec)
    }

    /// The entry counts from the runs against a binary search of the spatial indices, at
    /// every index of the padded grid and past it; the runs are consecutive and ascending.
    #[test]
    fn entries_below_equals_the_search() {
        let (plan, spec) = test_plan(
            16,
            crate::transient::reconstruct::Depths::new(0.3, 1.6, 0.02),
        );
        let geo = Geometry::new(&plan);
        let lane = Lane::build(&geo, plan.band.freqs[0], 1.0, &spec, &plan.depths);
        let idx = lane.indices();
        assert_eq!(idx.len(), lane.len());
        assert!(idx.windows(2).all(|w| w[0] < w[1]) && lane.runs.len() > 2);
        for w in lane.runs.windows(2) {
            assert!(w[0].end == w[1].start && w[0].at as usize + w[0].len() < w[1].at as usize);
        }
        for x in 0..=geo.np() + 1 {
            assert_eq!(
                lane.entries_below(x),
                idx.partition_point(|&i| i < x),
                "x = {x}"
            );
        }
    }

    /// `add_block` against the entry-by-entry recurrence (re-seed, then add and step per
    /// plane in Complex32), bit for bit, on windows of the spatial index that cut the lane's
    /// runs anywhere, at the first block and a later one.
    #[test]
    fn add_block_equals_the_recurrence() {
        let (plan, spec) = test_plan(
            16,
            crate::transient::reconstruct::Depths::new(0.3, 1.6, 0.02),
        );
        let geo = Geometry::new(&plan);
        let zs = &plan.depths;
        let np = geo.np();
        let lane = Lane::build(&geo, plan.band.freqs[0], 1.0, &spec, zs);
        assert!(lane.runs.len() > 2 && lane.count.iter().any(|&c| (c as usize) < zs.len()));
        let indices = lane.indices();
        let mut state = SplitBuf::default();
        for d0 in [0, super::super::RESEED_INTERVAL] {
            let planes = super::super::RESEED_INTERVAL.min(zs.len() - d0);
            for (lo, width) in [(0, np), (0, 37), (37, 300), (np - 5, 5), (np / 2, np / 2)] {
                let mut re = vec![0.25f32; planes * width];
                let mut im = vec![-0.5f32; planes * width];
                let (mut wre, mut wim) = (re.clone(), im.clone());
                let b = Block {
                    d0,
                    planes,
                    lo,
                    width,
                };
                lane.add_block(
                    zs,
                    b,
                    Split {
                        re: &mut re,
                        im: &mut im,
                    },
                    &mut state,
                );
                for (e, &i) in indices.iter().enumerate() {
                    if i < lo || i >= lo + width {
                        continue;
                    }
                    let mut v = lane.seed[e] * cis_turns_f32(lane.q[e] * zs[d0]);
                    let step = Complex32::new(lane.step_re[e], lane.step_im[e]);
                    for k in 0..planes {
                        if ((d0 + k) as u32) < lane.count[e] {
                            wre[k * width + i - lo] += v.re;
                            wim[k * width + i - lo] += v.im;
                        }
                        v *= step;
                    }
                }
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&re), bits(&wre), "d0 {d0}, lo {lo}, width {width}");
                assert_eq!(bits(&im), bits(&wim), "d0 {d0}, lo {lo}, width {width}");
            }
        }
    }

    /// The two-pass re-seed against `seed · cis_turns_f32(q z)` entry by entry, bit for bit,
    /// on lengths around its chunk and phases over many turns, both signs of z.
    #[test]
    fn reseed_equals_the_product_per_entry() {
        let mut rng = crate::math::rng::SplitMix64::new(21);
        for n in [0usize, 1, 63, 64, 65, 200] {
            let q: Vec<f64> = (0..n).map(|_| 40.0 * rng.uniform()).collect();
            let seed: Vec<Complex32> = (0..n)
                .map(|_| Complex32::new(rng.signed_unit() as f32, rng.signed_unit() as f32))
                .collect();
            for z in [0.0, 0.37, -1.9, 12.5] {
                let mut out = SplitBuf::default();
                reseed(&q, &seed, z, &mut out);
                assert_eq!(out.re.len(), n);
                for i in 0..n {
                    let want = seed[i] * cis_turns_f32(q[i] * z);
                    assert_eq!(out.re[i].to_bits(), want.re.to_bits(), "n {n} z {z} i {i}");
                    assert_eq!(out.im[i].to_bits(), want.im.to_bits(), "n {n} z {z} i {i}");
                }
            }
        }
    }

    /// The inverse against the direct 2D inverse DFT in f64 of the transposed-layout spectrum,
    /// on a window smaller than the padded grid (rows `0..nyo`).
    #[test]
    fn inverse_equals_the_direct_dft() {
        let (plan, spec) = test_plan(
            20,
            crate::transient::reconstruct::Depths::new(0.3, 0.8, 0.02),
        );
        let geo = Geometry::new(&plan);
        let (npx, npy) = (geo.npx, geo.npy);
        assert!(geo.nyo < npy);
        let zero = Complex32::new(0.0, 0.0);
        let mut work = vec![zero; geo.nyo * npx];
        geo.inverse(&mut spec.clone(), &mut work, &mut Vec::new());
        let mut worst = 0.0f64;
        for y in 0..geo.nyo {
            for x in 0..npx {
                let mut want = Complex64::new(0.0, 0.0);
                for kx in 0..npx {
                    for ky in 0..npy {
                        let t = (kx * x) as f64 / npx as f64 + (ky * y) as f64 / npy as f64;
                        let s = spec[kx * npy + ky];
                        want += Complex64::new(f64::from(s.re), f64::from(s.im)) * cis_turns(t);
                    }
                }
                want /= (npx * npy) as f64;
                let got = work[y * npx + x];
                worst =
                    worst.max((Complex64::new(f64::from(got.re), f64::from(got.im)) - want).norm());
            }
        }
        // f32 FFTs of unit-size entries (outputs up to about 0.1): measured 3.1e-8.
        assert!(worst < 3e-7, "{worst:e}");
    }

    #[test]
    fn lane_equals_entries() {
        use crate::transient::reconstruct::Depths;
        let (mut cut, mut partial) = (false, false);
        for depths in [
            Depths::new(0.3, 0.8, 0.02),
            Depths::new(0.05, 2.5, 0.1),
            Depths::new(0.6, 0.6, 0.01),
        ] {
            let (plan, spec) = test_plan(16, depths);
            let geo = Geometry::new(&plan);
            let zs = &plan.depths;
            let np = geo.np();
            for kscale in [1.0, 2.0] {
                for &f in &plan.band.freqs {
                    let lane = Lane::build(&geo, f, kscale, &spec, zs);
                    let indices = lane.indices();
                    let mut k = 0;
                    for kx in 0..geo.npx {
                        for ky in 0..geo.npy {
                            let Some(e) = geo.entry(kscale * f, kx, ky, zs) else {
                                continue;
                            };
                            let i = kx * geo.npy + ky;
                            let sp = Complex64::new(f64::from(spec[i].re), f64::from(spec[i].im));
                            let s = e.transfer * sp;
                            assert_eq!(indices[k], i);
                            assert_eq!(lane.q[k].to_bits(), e.q.to_bits());
                            assert_eq!(lane.count[k] as usize, e.count);
                            assert_eq!(lane.seed[k], Complex32::new(s.re as f32, s.im as f32));
                            cut |= e.count < zs.len();
                            k += 1;
                        }
                    }
                    assert_eq!(lane.len(), k, "f = {f}, kscale = {kscale}");
                    partial |= k > 0 && k < np;
                }
            }
        }
        assert!(cut, "no entry was cut by the band limit");
        assert!(partial, "no lane kept part of the spectrum");
    }

    /// The arithmetic depth count equals the binary search on uniform depths (the plan's, from
    /// `Depths::values`), on non-uniform ones, at every depth exactly and one ulp either side,
    /// and for limits below, above, NaN and infinite.
    #[test]
    fn depths_upto_equals_partition_point() {
        let uniform = crate::transient::reconstruct::Depths::new(0.4, 0.8, 0.01)
            .values()
            .unwrap();
        let fine = crate::transient::reconstruct::Depths::new(0.123, 7.0, 0.0007)
            .values()
            .unwrap();
        let uneven = vec![0.1, 0.15, 0.4, 0.41, 0.9, 2.0];
        for zs in [uniform, fine, uneven, vec![0.5], vec![]] {
            let mut limits = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0, 0.0, 1e9];
            for &z in &zs {
                limits.extend([z, z.next_up(), z.next_down(), z + 0.003, z - 0.003]);
            }
            for zmax in limits {
                assert_eq!(
                    depths_upto(&zs, zmax),
                    zs.partition_point(|&z| z <= zmax),
                    "{zmax} in {} depths",
                    zs.len()
                );
            }
        }
    }

    /// The f32 phase against the f64 one over a sweep of turns: near the quadrant boundaries,
    /// negative, and up to 10⁶ turns (a 1 km path at 1 mm wavelengths).
    #[test]
    fn cis_turns_f32_matches_f64() {
        let mut worst = 0.0f64;
        let mut ts: Vec<f64> = (-4000..=4000).map(|k| k as f64 * 0.000_987_654_3).collect();
        for q in [-2.0, -1.0, 0.0, 1.0, 2.0, 3.0] {
            for e in [-1e-12, 0.0, 1e-12, 1e-7] {
                ts.push(0.25 * q + 0.125 + e);
                ts.push(0.25 * q + e);
            }
        }
        ts.extend([12.345_678_9, -987.654_321, 123_456.789_012_3, 1e6 + 0.3]);
        for t in ts {
            let a = cis_turns_f32(t);
            let b = cis_turns(t);
            let e = (f64::from(a.re) - b.re)
                .abs()
                .max((f64::from(a.im) - b.im).abs());
            worst = worst.max(e);
        }
        eprintln!("cis_turns_f32 vs cis_turns: max error {worst:.2e}");
        assert!(worst <= f64::from(CIS_F32_ERROR), "{worst:e}");
    }
}
