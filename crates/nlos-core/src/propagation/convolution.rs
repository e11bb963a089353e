//! FFT linear convolution (Shen & Wang 2006): the weighted kernel tables of the direct and FFT
//! methods, and the padded 2D FFT convolution engine that the FFT, ASM and Fresnel-TF methods
//! all run (row FFTs, column FFTs with the kernel spectrum and back, inverse row FFTs: three
//! passes over cache-sized blocks, [`Spectral::run`]).

use std::sync::{Arc, Mutex};

use ndarray::{Array2, ArrayView2};
use num_complex::{Complex, Complex64};
use rayon::prelude::*;
use rustfft::{Fft, FftDirection};

use crate::math::buffers::{fft_rows, rows_per_task, transpose_pad_mirrored};
use crate::math::precision::Real;
use crate::propagation::grid::Grid1;
use crate::propagation::kernel::cis_turns;
use crate::propagation::plan::Sampling;
use crate::propagation::plan::{Axis, Plan, PropagationMethod};
use crate::propagation::spectral::transfer_spectrum;

/// For offsets symmetric about zero (`o[t] = −o[L−1−t]`, e.g. centred windows), the number of
/// leading entries that determine the rest by mirroring; `L` otherwise.
fn mirror_len(offsets: &[f64], spacing: f64) -> usize {
    let l = offsets.len();
    let symmetric = (0..l / 2).all(|t| (offsets[t] + offsets[l - 1 - t]).abs() <= 1e-9 * spacing);
    if symmetric { l.div_ceil(2) } else { l }
}

/// Fills `buf` (row stride `stride`) with the weighted kernel table `Δ^d · h(offset)` (or cell
/// integrals), times `scale`, shape `(Ly, Lx)` (`Ly = 1` in 1D), in f64. The kernel is even in each offset, so
/// for symmetric offsets only a quarter is evaluated and the rest mirrored. With `all_rows` false
/// the mirrored bottom rows are left out: returns the number of rows written (`Ly`, or the
/// `⌈Ly/2⌉` rows that determine the rest when the y offsets are symmetric and `all_rows` is false).
///
/// With `centred` (x offsets symmetric, `Lx` odd: [`is_centred`]) each row is laid out on the
/// period `stride` with offset 0 at sample 0 and offset `−s` at sample `stride − s`, zeros
/// between (the table row rotated left by `(Lx − 1)/2`, without moving it).
fn fill_kernel_table(
    plan: &Plan,
    buf: &mut [Complex64],
    stride: usize,
    scale: f64,
    all_rows: bool,
    centred: bool,
) -> usize {
    let k = plan.kernel;
    let cell = plan.sampling == Sampling::Cell;
    let one_d = plan.axes.len() == 1;
    let ax = plan.axes[plan.axes.len() - 1];
    let dx = ax.input.spacing();
    let ox = ax.kernel_offsets();
    let (oy, dy) = if one_d {
        (vec![0.0], 1.0)
    } else {
        (plan.axes[0].kernel_offsets(), plan.axes[0].input.spacing())
    };
    let (lx, ly) = (ox.len(), oy.len());
    let (hx, hy) = (mirror_len(&ox, dx), mirror_len(&oy, dy));
    let weight = scale * if one_d { dx } else { dx * dy };
    buf[..hy * stride]
        .par_chunks_mut(stride)
        .zip(oy[..hy].par_iter())
        .for_each(|(row, &y)| {
            let cells = row[..hx].iter_mut().zip(&ox[..hx]);
            match (one_d, cell) {
                (false, false) => k.eval2_row(y, &ox[..hx], weight, &mut row[..hx]),
                (false, true) => cells.for_each(|(v, &x)| *v = k.cell2(x, y, dx, dy) * weight),
                (true, false) => cells.for_each(|(v, &x)| *v = k.eval1(x) * weight),
                (true, true) => cells.for_each(|(v, &x)| *v = k.cell1(x, dx) * weight),
            }
            if centred {
                // row[..hx] holds offsets −c..=0 (c = hx − 1): −c..−1 go to the end of the
                // period, and reversed they are offsets 0..=c (the kernel is even).
                let c = hx - 1;
                let (head, tail) = row.split_at_mut(stride - c);
                tail.copy_from_slice(&head[..c]);
                head[..hx].reverse();
                head[hx..].fill(Complex64::new(0.0, 0.0));
                return;
            }
            for t in hx..lx {
                row[t] = row[lx - 1 - t];
            }
            row[lx..].fill(Complex64::new(0.0, 0.0));
        });
    if !all_rows {
        return hy;
    }
    let (top, bottom) = buf.split_at_mut(hy * stride);
    bottom
        .par_chunks_mut(stride)
        .take(ly - hy)
        .enumerate()
        .for_each(|(i, row)| {
            let src = ly - 1 - (hy + i);
            row[..lx].copy_from_slice(&top[src * stride..src * stride + lx]);
            row[lx..].fill(Complex64::new(0.0, 0.0));
        });
    ly
}

/// The weighted kernel table as an array of shape `(Ly, Lx)`.
pub(super) fn kernel_table(plan: &Plan) -> Array2<Complex64> {
    let lens: Vec<usize> = plan
        .axes
        .iter()
        .map(|a| a.input.len() + a.output.len() - 1)
        .collect();
    let (ly, lx) = if lens.len() == 1 {
        (1, lens[0])
    } else {
        (lens[0], lens[1])
    };
    let mut buf = vec![Complex64::new(0.0, 0.0); ly * lx];
    fill_kernel_table(plan, &mut buf, lx, 1.0, true, false);
    Array2::from_shape_vec((ly, lx), buf).unwrap_or_else(|_| unreachable!())
}

/// Bytes of one task's local block of columns or rows: it stays in the L2 cache while it is
/// transformed, multiplied and transformed back (the L2 cache here is 1 MiB per core).
/// Measured with the benches example `exec_loop`, 3 alternated runs each: 64 KiB was 15–40 %
/// slower than 128 KiB, 256 KiB 5–12 % faster than 128 KiB at 512² f64 and 1024²; with the
/// in-place work buffer, 512 KiB took 1024² f64 from 18.3–19.5 to 17.3–17.8 ms (f32 and 512²
/// the same or slightly faster) and 1 MiB was no better than 512 KiB. Blocks have at most 32
/// lines, so below 512² (padded length 1024) the size does not change them.
const BLOCK_BYTES: usize = 512 << 10;

/// How many `len`-long lines of `T` make one local block ([`BLOCK_BYTES`]), 1 to 32.
fn lines_per_block<T: Real>(len: usize) -> usize {
    (BLOCK_BYTES / (len.max(1) * std::mem::size_of::<Complex<T>>())).clamp(1, 32)
}

/// Block sizes of one spectral run ([`Spectral::run`]): `r1` input rows per chunk of the first
/// pass, `cb` columns per block of the second, `rb` output rows per block of the third; `m`
/// rows (`max(niy, noy)`) in each column block's region of the work buffer.
struct Blocks {
    r1: usize,
    cb: usize,
    rb: usize,
    m: usize,
}

impl Blocks {
    /// Columns in block `blk` of a `px`-wide spectrum (the last block may be partial).
    fn width(&self, blk: usize, px: usize) -> usize {
        self.cb.min(px - blk * self.cb)
    }
}

/// Precomputed state of a spectral (FFT-based) propagation.
pub(super) struct Spectral<T: Real> {
    py: usize,
    px: usize,
    /// Kernel spectrum and the output window's start.
    spectrum: Spec<T>,
    fwd_x: Arc<dyn Fft<T>>,
    inv_x: Arc<dyn Fft<T>>,
    fwd_y: Arc<dyn Fft<T>>,
    inv_y: Arc<dyn Fft<T>>,
    /// The reused work buffer (taken while in use; a concurrent call allocates its own).
    work: Mutex<Option<Vec<Complex<T>>>>,
}

impl<T: Real> Drop for Spectral<T> {
    fn drop(&mut self) {
        let c = T::caches();
        c.give(std::mem::take(&mut self.spectrum.values));
        if let Some(w) = self.work.get_mut().ok().and_then(Option::take) {
            c.give(w);
        }
    }
}

/// The plan's axes in array order `[y, x]`; a 1D plan is a 2D one with a single row.
fn array_axes(plan: &Plan) -> (Axis, Axis) {
    if plan.axes.len() == 1 {
        let one =
            Grid1::centered(1, plan.axes[0].input.spacing()).unwrap_or_else(|_| unreachable!());
        (
            Axis {
                input: one,
                output: one,
                padded: 1,
            },
            plan.axes[0],
        )
    } else {
        (plan.axes[0], plan.axes[1])
    }
}

/// The kernel spectrum scaled by `1/(px·py)` ([`Spec`]). Kernel samples and transfer
/// functions are evaluated in f64 (distances, reduced phases); the FFT of the sampled kernel
/// runs in `T`.
fn spectrum_of<T: Real>(plan: &Plan, ay: Axis, ax: Axis) -> Spec<T> {
    let norm = 1.0 / (ax.padded as f64 * ay.padded as f64);
    if plan.method != PropagationMethod::Fft {
        transfer_spectrum(plan, ay, ax, norm)
    } else if is_centred(ay) && is_centred(ax) {
        centred_kernel_spectrum(plan, ay, ax, norm)
    } else {
        sampled_kernel_spectrum(plan, ay, ax, norm)
    }
}

/// The kernel spectrum of a spectral plan (FFT, ASM or Fresnel-TF method), as the CPU engine
/// convolves with it: what another backend (the GPU) uploads so that both compute the same
/// thing and differ only by round-off.
///
/// The propagation of a field `f` of the plan's input shape `(niy, nix)` (`niy = 1` in 1D) is:
/// zero-pad `f` into the top-left corner of a `padded` array, take its unnormalised 2D DFT,
/// multiply by `values`, take the unnormalised inverse 2D DFT `g`, and read the output window
/// `out[r, c] = g[(start.0 + r) mod py, (start.1 + c) mod px]`.
#[derive(Debug, Clone, PartialEq)]
pub struct KernelSpectrum {
    /// The padded FFT shape `(py, px)` (`py = 1` for a 1D plan).
    pub padded: (usize, usize),
    /// Row and column of the output window's first sample in the periodic result.
    pub start: (usize, usize),
    /// The spectrum, row-major `[iy * px + jx]`, already scaled by `1/(py·px)`; computed in f64
    /// whatever the plan's precision.
    pub values: Vec<Complex64>,
}

/// The [`KernelSpectrum`] of `plan`, in f64.
///
/// Errors: [`crate::NlosError::OptionNotSupported`] for a plan of the direct method.
pub fn kernel_spectrum(plan: &Plan) -> crate::error::Result<KernelSpectrum> {
    if !matches!(
        plan.method,
        PropagationMethod::Fft | PropagationMethod::Asm | PropagationMethod::FresnelTf
    ) {
        return Err(crate::error::NlosError::OptionNotSupported {
            function: "kernel_spectrum",
            option: "a plan of the direct method (it sums the kernel table; it has no spectrum)",
            instead: "plan with the fft, asm or fresnel-tf method",
        });
    }
    let (ay, ax) = array_axes(plan);
    let (py, px) = (ay.padded, ax.padded);
    let spec = spectrum_of::<f64>(plan, ay, ax);
    let values = (0..py * px)
        .map(|i| spec.get(i / px, i % px, py, px))
        .collect();
    let start = spec.start;
    crate::math::buffers::caches_f64().give(spec.values);
    Ok(KernelSpectrum {
        padded: (py, px),
        start,
        values,
    })
}

impl<T: Real> Spectral<T> {
    /// The engine of an FFT, ASM or Fresnel-TF plan: kernel spectrum and FFT plans.
    pub(super) fn new(plan: &Plan) -> Self {
        let (ay, ax) = array_axes(plan);
        let (py, px) = (ay.padded, ax.padded);
        let caches = T::caches();
        let spectrum = spectrum_of(plan, ay, ax);
        Spectral {
            py,
            px,
            spectrum,
            fwd_x: caches.fft(px, FftDirection::Forward),
            inv_x: caches.fft(px, FftDirection::Inverse),
            fwd_y: caches.fft(py, FftDirection::Forward),
            inv_y: caches.fft(py, FftDirection::Inverse),
            work: Mutex::new(None),
        }
    }
}

impl<T: Real> Spectral<T> {
    /// Convolves `input` (shape `(niy, nix)`) and returns the `(noy, nox)` output window.
    ///
    /// Three passes over one work buffer, each on blocks that stay in cache while they are
    /// worked on. The buffer holds one region per block of `cb` spectrum columns: `m` rows of
    /// the block's `nb` columns (row-major).
    /// 1. per chunk of `r1` input rows: zero-padded to `px` and transformed, each block's
    ///    columns stored in that block's region, rows `y0..y0 + r1`;
    /// 2. per block of columns, in place: its region gathered into columns, zero-padded to
    ///    `py`, transformed, multiplied by the kernel spectrum, transformed back, and the output
    ///    window's `noy` rows stored back into the region;
    /// 3. per block of `rb` output rows: those rows of every region gathered into rows,
    ///    inverse-transformed, and the window's `nox` columns copied out.
    ///
    /// Every gather reads contiguous runs, and the second pass writes back the cache lines it
    /// has just read.
    pub(super) fn run(
        &self,
        input: ArrayView2<Complex<T>>,
        noy: usize,
        nox: usize,
    ) -> Array2<Complex<T>> {
        let (niy, _) = input.dim();
        let (py, px) = (self.py, self.px);
        let zero = Complex::new(T::zero(), T::zero());
        let b = Blocks {
            r1: lines_per_block::<T>(px),
            cb: lines_per_block::<T>(py),
            rb: lines_per_block::<T>(px),
            m: niy.max(noy),
        };
        let len = px.div_ceil(b.cb) * b.m * b.cb;
        let taken = self.work.lock().ok().and_then(|mut g| g.take());
        let mut work = taken.unwrap_or_else(|| T::caches().take(len));
        // Every element that is read below is written first, so no zeroing pass is needed.
        work.resize(len, zero);
        self.forward_rows(input, &mut work, &b);
        self.convolve_columns(&mut work, niy, noy, &b);
        let out = self.inverse_rows(&work, noy, nox, &b);
        if let Ok(mut g) = self.work.lock() {
            *g = Some(work);
        }
        out
    }

    /// Pass 1: the FFTs of the input rows zero-padded to `px`, into the column blocks' regions
    /// (see [`Self::run`]).
    fn forward_rows(&self, input: ArrayView2<Complex<T>>, work: &mut [Complex<T>], b: &Blocks) {
        let (niy, nix) = input.dim();
        let px = self.px;
        let ld = line_stride::<T>(px);
        let zero = Complex::new(T::zero(), T::zero());
        let fwd_x = &self.fwd_x;
        // Each chunk of rows writes one run of every region: the regions are split into those
        // runs, and each chunk gets its own.
        let mut runs: Vec<Vec<&mut [Complex<T>]>> = (0..niy.div_ceil(b.r1))
            .map(|_| Vec::with_capacity(px.div_ceil(b.cb)))
            .collect();
        for (blk, region) in work.chunks_mut(b.m * b.cb).enumerate() {
            let nb = b.width(blk, px);
            for (chunk, run) in runs
                .iter_mut()
                .zip(region[..niy * nb].chunks_mut(b.r1 * nb))
            {
                chunk.push(run);
            }
        }
        runs.into_par_iter()
            .zip(
                input
                    .axis_chunks_iter(ndarray::Axis(0), b.r1)
                    .into_par_iter(),
            )
            .with_min_len(rows_per_task(niy.div_ceil(b.r1)))
            .for_each_init(
                || T::caches().task_buffers(b.r1 * ld, fwd_x.get_inplace_scratch_len()),
                |bufs, (mut dst, src)| {
                    let (local, scratch) = (&mut bufs.block, &mut bufs.scratch);
                    let rq = src.nrows();
                    let local = &mut local[..rq * ld];
                    for (line, srow) in local.chunks_mut(ld).zip(src.outer_iter()) {
                        match srow.as_slice() {
                            Some(s) => line[..nix].copy_from_slice(s),
                            None => line[..nix].iter_mut().zip(srow).for_each(|(d, s)| *d = *s),
                        }
                        line[nix..px].fill(zero);
                    }
                    fft_lines(fwd_x, local, ld, scratch);
                    for (blk, run) in dst.iter_mut().enumerate() {
                        let (c0, nb) = (blk * b.cb, b.width(blk, px));
                        for (prow, line) in run.chunks_exact_mut(nb).zip(local.chunks(ld)) {
                            prow.copy_from_slice(&line[c0..c0 + nb]);
                        }
                    }
                },
            );
    }

    /// Pass 2, in place: for each column `jx` of the row spectra, the kept rows
    /// `(sy + r) mod py` of `IFFT_y(H[:, jx] · FFT_y(column jx zero-padded to py))`
    /// (see [`Self::run`]).
    fn convolve_columns(&self, work: &mut [Complex<T>], niy: usize, noy: usize, b: &Blocks) {
        let (py, px, sy) = (self.py, self.px, self.spectrum.start.0);
        let ld = line_stride::<T>(py);
        let zero = Complex::new(T::zero(), T::zero());
        let scratch_len = self
            .fwd_y
            .get_inplace_scratch_len()
            .max(self.inv_y.get_inplace_scratch_len());
        let mut regions: Vec<(usize, &mut [Complex<T>])> =
            work.chunks_mut(b.m * b.cb).enumerate().collect();
        if self.spectrum.even {
            // Column px − jx multiplies by the stored column of jx: a block and its mirror
            // image, one after the other, read most stored columns once from memory.
            regions = ends_inward(regions);
        }
        regions
            .into_par_iter()
            .with_min_len(rows_per_task(px.div_ceil(b.cb)))
            .for_each_init(
                || T::caches().task_buffers(b.cb * ld, scratch_len),
                |bufs, (blk, region)| {
                    let (local, scratch) = (&mut bufs.block, &mut bufs.scratch);
                    let (c0, nb) = (blk * b.cb, b.width(blk, px));
                    let local = &mut local[..nb * ld];
                    rows_to_lines(&region[..niy * nb], nb, local, ld);
                    for line in local.chunks_mut(ld) {
                        line[niy..py].fill(zero);
                    }
                    fft_lines(&self.fwd_y, local, ld, scratch);
                    for (j, line) in local.chunks_mut(ld).enumerate() {
                        let s = self.spectrum.column(c0 + j, py, px);
                        apply_column(&mut line[..py], s, self.spectrum.even);
                    }
                    fft_lines(&self.inv_y, local, ld, scratch);
                    // Rows sy.. of the lines, wrapping at py: at most two runs.
                    let head = (py - sy).min(noy);
                    let (top, rest) = region[..noy * nb].split_at_mut(head * nb);
                    lines_to_rows(local, ld, sy, top, nb);
                    lines_to_rows(local, ld, 0, rest, nb);
                },
            );
    }

    /// Pass 3: the output rows, `IFFT_x` of the kept column entries, window `(sx + c) mod px`.
    fn inverse_rows(
        &self,
        work: &[Complex<T>],
        noy: usize,
        nox: usize,
        b: &Blocks,
    ) -> Array2<Complex<T>> {
        let (px, sx) = (self.px, self.spectrum.start.1);
        let ld = line_stride::<T>(px);
        let zero = Complex::new(T::zero(), T::zero());
        let inv_x = &self.inv_x;
        let mut out = vec![zero; noy * nox];
        out.par_chunks_mut(b.rb * nox.max(1))
            .enumerate()
            .with_min_len(rows_per_task(noy.div_ceil(b.rb)))
            .for_each_init(
                || T::caches().task_buffers(b.rb * ld, inv_x.get_inplace_scratch_len()),
                |bufs, (blk, o)| {
                    let (local, scratch) = (&mut bufs.block, &mut bufs.scratch);
                    let r0 = blk * b.rb;
                    let mq = o.len() / nox.max(1);
                    let local = &mut local[..mq * ld];
                    // These rows of every column block's region.
                    for (cblk, region) in work.chunks(b.m * b.cb).enumerate() {
                        let (c0, nb) = (cblk * b.cb, b.width(cblk, px));
                        let run = &region[r0 * nb..(r0 + mq) * nb];
                        for (line, prow) in local.chunks_mut(ld).zip(run.chunks_exact(nb)) {
                            line[c0..c0 + nb].copy_from_slice(prow);
                        }
                    }
                    fft_lines(inv_x, local, ld, scratch);
                    let head = (px - sx).min(nox);
                    // Row r is line[(sx + c) mod px]: at most two contiguous runs.
                    for (orow, line) in o.chunks_exact_mut(nox).zip(local.chunks(ld)) {
                        let (top, rest) = orow.split_at_mut(head);
                        top.copy_from_slice(&line[sx..sx + head]);
                        rest.copy_from_slice(&line[..nox - head]);
                    }
                },
            );
        Array2::from_shape_vec((noy, nox), out).unwrap_or_else(|_| unreachable!())
    }
}

/// Transposes `rows` (row-major, `nb` wide) into the lines of `lines` (stride `ld`): entry
/// `y` of line `j` is entry `j` of row `y`. Four rows at a time, so that each line gets one
/// four-entry run per step.
fn rows_to_lines<T: Real>(rows: &[Complex<T>], nb: usize, lines: &mut [Complex<T>], ld: usize) {
    let quads = rows.chunks_exact(4 * nb);
    let tail = quads.remainder();
    let mut y = 0;
    for q in quads {
        let (a, rest) = q.split_at(nb);
        let (b, rest) = rest.split_at(nb);
        let (c, d) = rest.split_at(nb);
        let src = a.iter().zip(b).zip(c).zip(d);
        for (line, (((a, b), c), d)) in lines.chunks_mut(ld).zip(src) {
            line[y..y + 4].copy_from_slice(&[*a, *b, *c, *d]);
        }
        y += 4;
    }
    for row in tail.chunks_exact(nb) {
        for (line, v) in lines.chunks_mut(ld).zip(row) {
            line[y] = *v;
        }
        y += 1;
    }
}

/// The inverse of [`rows_to_lines`] from line entry `y0` on: row `r` of `rows` (`nb` wide)
/// gets entry `y0 + r` of each of the first `nb` lines of `lines` (stride `ld`).
fn lines_to_rows<T: Real>(
    lines: &[Complex<T>],
    ld: usize,
    y0: usize,
    rows: &mut [Complex<T>],
    nb: usize,
) {
    let mut quads = rows.chunks_exact_mut(4 * nb);
    let mut y = y0;
    for q in &mut quads {
        let (a, rest) = q.split_at_mut(nb);
        let (b, rest) = rest.split_at_mut(nb);
        let (c, d) = rest.split_at_mut(nb);
        let dst = a.iter_mut().zip(b).zip(c).zip(d);
        for (line, (((a, b), c), d)) in lines.chunks(ld).zip(dst) {
            let s = &line[y..y + 4];
            (*a, *b, *c, *d) = (s[0], s[1], s[2], s[3]);
        }
        y += 4;
    }
    for row in quads.into_remainder().chunks_exact_mut(nb) {
        for (line, v) in lines.chunks(ld).zip(row) {
            *v = line[y];
        }
        y += 1;
    }
}

/// The items of `v` from both ends inward: first, last, second, second to last, …
fn ends_inward<X>(v: Vec<X>) -> Vec<X> {
    let mut out = Vec::with_capacity(v.len());
    let mut it = v.into_iter();
    while let Some(a) = it.next() {
        out.push(a);
        if let Some(z) = it.next_back() {
            out.push(z);
        }
    }
    out
}

/// The stride of the lines of a local block of `len`-long lines: one cache line more than
/// `len`, so that the lines do not all map to the same cache sets (a power-of-two stride
/// would, and a block's gather or scatter, which touches every line at once, would thrash).
fn line_stride<T: Real>(len: usize) -> usize {
    len + 64 / std::mem::size_of::<Complex<T>>()
}

/// `fft` on the first `fft.len()` entries of each `ld`-long line of `buf`.
fn fft_lines<T: Real>(
    fft: &Arc<dyn Fft<T>>,
    buf: &mut [Complex<T>],
    ld: usize,
    scratch: &mut [Complex<T>],
) {
    let len = fft.len();
    if len <= 1 {
        return;
    }
    for line in buf.chunks_mut(ld) {
        fft.process_with_scratch(&mut line[..len], scratch);
    }
}

/// The FFT of the sampled kernel table (times `norm`), every bin ([`Spec`]), on the padded
/// grid of the axes `ay`, `ax` (array order), the table's first offset at sample 0.
fn sampled_kernel_spectrum<T: Real>(plan: &Plan, ay: Axis, ax: Axis, norm: f64) -> Spec<T> {
    let (py, px) = (ay.padded, ax.padded);
    let c64 = crate::math::buffers::caches_f64();
    let caches = T::caches();
    let ly = ay.input.len() + ay.output.len() - 1;
    let lx = ax.input.len() + ax.output.len() - 1;
    // The kernel is even in each offset. For symmetric y offsets the table's rows t and
    // ly − 1 − t are the same, so are their FFTs: only the first hy rows are filled and
    // transformed, and the transpose reads the rest from them.
    let hy = if is_symmetric(ay) { ly.div_ceil(2) } else { ly };
    let mut table = c64.take(hy * px);
    // The inverse-FFT normalisation rides on the table weights.
    let filled = fill_kernel_table(plan, &mut table, px, norm, false, false);
    debug_assert_eq!(filled, hy);
    let mut rows = T::vec_from_c64(table);
    fft_rows(&caches.fft(px, FftDirection::Forward), &mut rows);
    // Each row is even about (lx − 1)/2, so its FFT R has R[px − k] = e^{j2πk(lx − 1)/px} R[k]:
    // column px − k of the transposed spectrum is column k times that phase, and so is its
    // FFT. Half the columns are transposed and transformed, the other half follow from them.
    let lower = if is_symmetric(ax) && px > 2 {
        px / 2 + 1
    } else {
        px
    };
    let mut spec = caches.take(px * py); // fully overwritten below
    transpose_pad_mirrored(&rows, hy, ly, px, &mut spec[..lower * py], py);
    caches.give(rows);
    let (lo, hi) = spec.split_at_mut(lower * py);
    fft_rows(&caches.fft(py, FftDirection::Forward), lo);
    let lo = &*lo;
    hi.par_chunks_mut(py).enumerate().for_each(|(i, col)| {
        let k = px - (lower + i);
        let turns = ((k * (lx - 1)) % px) as f64 / px as f64;
        let f = T::from_c64(cis_turns(turns));
        for (v, s) in col.iter_mut().zip(&lo[k * py..(k + 1) * py]) {
            *v = *s * f;
        }
    });
    Spec {
        values: spec,
        even: false,
        start: (ay.input.len() - 1, ax.input.len() - 1),
    }
}

/// A kernel spectrum as the engine stores it (scaled by `1/(px·py)`), with the output window's
/// start `(start_y, start_x)` in the periodic result.
pub(super) struct Spec<T: Real> {
    /// Column-major `[jx · stride + iy]`: every bin (`stride = py`), or for an even spectrum
    /// (`H[ky, kx] = H[py − ky, kx] = H[ky, px − kx]`) only the bins `0..=p/2` of each axis
    /// (`stride = py/2 + 1`), bin `k > p/2` being bin `p − k`.
    pub(super) values: Vec<Complex<T>>,
    pub(super) even: bool,
    pub(super) start: (usize, usize),
}

/// The stored bin of bin `k` on a `p`-periodic axis of an even spectrum: `min(k, p − k)`.
fn folded(k: usize, p: usize) -> usize {
    k.min(p - k)
}

impl<T: Real> Spec<T> {
    /// Stored bins per column.
    fn stride(&self, py: usize) -> usize {
        if self.even { py / 2 + 1 } else { py }
    }

    /// The stored column of spectrum column `jx`.
    fn column(&self, jx: usize, py: usize, px: usize) -> &[Complex<T>] {
        let s = self.stride(py);
        let m = if self.even { folded(jx, px) } else { jx };
        &self.values[m * s..(m + 1) * s]
    }

    /// `H[iy, jx]`.
    fn get(&self, iy: usize, jx: usize, py: usize, px: usize) -> Complex<T> {
        let col = self.column(jx, py, px);
        col[if self.even { folded(iy, py) } else { iy }]
    }
}

/// `col[k] *= H[k]` for a column `col` of `p` bins and its stored spectrum column `s`
/// ([`Spec::column`]): bin `k > p/2` of an even column is `s[p − k]`.
fn apply_column<T: Real>(col: &mut [Complex<T>], s: &[Complex<T>], even: bool) {
    let h = s.len().min(col.len());
    for (c, v) in col[..h].iter_mut().zip(s) {
        *c = *c * *v;
    }
    if even && col.len() > h {
        let rest = col.len() - h;
        for (c, v) in col[h..].iter_mut().zip(s[1..=rest].iter().rev()) {
            *c = *c * *v;
        }
    }
}

/// Whether an axis's kernel table is even about its middle sample: symmetric offsets and an
/// odd length (a single offset included). Its table, rotated so that offset 0 is sample 0,
/// is then even on the padded period, and so is its FFT.
fn is_centred(a: Axis) -> bool {
    let l = a.input.len() + a.output.len() - 1;
    l % 2 == 1 && (l == 1 || is_symmetric(a))
}

/// [`sampled_kernel_spectrum`] where both axes are centred ([`is_centred`]): the table with
/// offset 0 at sample 0, whose spectrum is even. Only the rows of offsets `0..=c`
/// (`c = (l − 1)/2`) are evaluated and transformed, only the columns `0..=px/2` of their FFTs
/// are transformed along y, and only the bins `0..=py/2` of those are kept.
fn centred_kernel_spectrum<T: Real>(plan: &Plan, ay: Axis, ax: Axis, norm: f64) -> Spec<T> {
    let (py, px) = (ay.padded, ax.padded);
    let c64 = crate::math::buffers::caches_f64();
    let caches = T::caches();
    let ly = ay.input.len() + ay.output.len() - 1;
    let lx = ax.input.len() + ax.output.len() - 1;
    let (cy, cx) = ((ly - 1) / 2, (lx - 1) / 2);
    let mut table = c64.take((cy + 1) * px);
    // The inverse-FFT normalisation rides on the table weights.
    let filled = fill_kernel_table(plan, &mut table, px, norm, false, true);
    debug_assert_eq!(filled, cy + 1);
    let mut rows_buf = T::vec_from_c64(table);
    fft_rows(&caches.fft(px, FftDirection::Forward), &mut rows_buf);
    // Row t of the stored table is y offset t − cy; the centred column holds offset i at sample
    // i and −i at py − i, both the stored row cy − i.
    let (hx, hy) = (px / 2 + 1, py / 2 + 1);
    let mut spec = caches.take(hx * hy); // fully overwritten below
    let zero = Complex::new(T::zero(), T::zero());
    let fwd_y = caches.fft(py, FftDirection::Forward);
    let cb = lines_per_block::<T>(py);
    let ld = line_stride::<T>(py);
    let rows = &rows_buf;
    spec.par_chunks_mut(hy * cb).enumerate().for_each_init(
        || {
            (
                vec![zero; cb * ld],
                vec![zero; fwd_y.get_inplace_scratch_len()],
            )
        },
        |(local, scratch), (blk, out)| {
            let c0 = blk * cb;
            let nb = out.len() / hy;
            let local = &mut local[..nb * ld];
            // Row-outer: a short contiguous run of each row of the row spectra.
            for i in 0..=cy {
                let src = &rows[(cy - i) * px + c0..][..nb];
                for (j, &v) in src.iter().enumerate() {
                    local[j * ld + i] = v;
                    if i > 0 {
                        local[j * ld + py - i] = v;
                    }
                }
            }
            for line in local.chunks_mut(ld) {
                line[cy + 1..py - cy].fill(zero);
            }
            fft_lines(&fwd_y, local, ld, scratch);
            for (o, line) in out.chunks_exact_mut(hy).zip(local.chunks(ld)) {
                o.copy_from_slice(&line[..hy]);
            }
        },
    );
    caches.give(rows_buf);
    let start = |a: Axis, c: usize| {
        (a.input.len() as i64 - 1 - c as i64).rem_euclid(a.padded as i64) as usize
    };
    Spec {
        values: spec,
        even: true,
        start: (start(ay, cy), start(ax, cx)),
    }
}

/// Whether an axis's kernel offsets are symmetric about zero (the table then mirrors,
/// [`fill_kernel_table`]).
fn is_symmetric(a: Axis) -> bool {
    let o = a.kernel_offsets();
    mirror_len(&o, a.input.spacing()) < o.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagation::grid::Grid2;
    use crate::propagation::kernel::{Direction, Kernel, KernelKind};
    use crate::propagation::plan::PropagationOptions;

    /// The weighted kernel table on the plan's padded grid, transformed by a direct f64 DFT
    /// sum and scaled by `1/(py·px)`: row-major `[iy * px + jx]`. The table's first offset is
    /// placed where an output window starting at `start` needs it: table sample `t` at
    /// `(t − shift) mod p`, `shift = n_in − 1 − start` (`shift = 0` puts it at sample 0).
    fn naive_spectrum(plan: &Plan, start: (usize, usize)) -> (Vec<Complex64>, usize, usize) {
        let table = kernel_table(plan);
        let (ay, ax) = array_axes(plan);
        let (py, px) = (ay.padded, ax.padded);
        let (ly, lx) = table.dim();
        let shift = |a: Axis, s: usize| (a.input.len() - 1 + a.padded - s) % a.padded;
        let (shy, shx) = (shift(ay, start.0), shift(ax, start.1));
        let norm = 1.0 / (py * px) as f64;
        let mut out = vec![Complex64::new(0.0, 0.0); py * px];
        for iy in 0..py {
            for jx in 0..px {
                let mut acc = Complex64::new(0.0, 0.0);
                for t in 0..ly {
                    for s in 0..lx {
                        let (ty, sx) = ((t + py - shy) % py, (s + px - shx) % px);
                        let turns = -(((iy * ty) % py) as f64 / py as f64
                            + ((jx * sx) % px) as f64 / px as f64);
                        acc += table[[t, s]] * Complex64::cis(std::f64::consts::TAU * turns);
                    }
                }
                out[iy * px + jx] = acc * norm;
            }
        }
        (out, py, px)
    }

    /// The largest `|a − b|` and the largest `|b|`.
    fn max_error(a: &[Complex64], b: &[Complex64]) -> (f64, f64) {
        let err = a
            .iter()
            .zip(b)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        (err, b.iter().map(|v| v.norm()).fold(0.0, f64::max))
    }

    fn fft_plan(input: Grid2, output: Grid2, kind: KernelKind, sampling: Sampling) -> Plan {
        let k = Kernel::new(kind, 1.0, 3.0, Direction::Forward).unwrap();
        let opts = PropagationOptions::default()
            .with_method(PropagationMethod::Fft)
            .with_sampling(sampling);
        Plan::new_2d(input, output, k, opts).unwrap()
    }

    /// The sampled kernel spectrum equals the direct DFT of the whole padded table, placed as
    /// the returned window start says: centred tables (symmetric offsets, odd lengths: the
    /// even spectrum, a quarter stored), symmetric tables of even length (half the row and
    /// column FFTs, the rest from the evenness with a phase), shifted windows; odd and even
    /// padded lengths, unequal input and output sizes, point and cell sampling, f64 (≤ 1e-13
    /// of the largest value) and f32 (≤ 2e-6).
    #[test]
    fn sampled_spectrum_equals_direct_dft() {
        let d = 0.4;
        let g = |n: usize| Grid1::centered(n, d).unwrap();
        let cases = [
            // same grid: centred on both axes (tables 11 × 15), padded 15 × 12
            (Grid2::new(g(6), g(8)), Grid2::new(g(6), g(8))),
            // centred, unequal sizes (tables 11 × 9, the window starts one sample in)
            (Grid2::new(g(7), g(6)), Grid2::new(g(5), g(4))),
            // symmetric but of even length on both axes (tables 8 × 8): not centred
            (Grid2::new(g(4), g(5)), Grid2::new(g(5), g(4))),
            // output 4 of 6 centred (still symmetric), y shifted by 2.5 samples (not)
            (
                Grid2::new(g(6), g(5)),
                Grid2::new(g(4), Grid1::new(5, d, 2.5 * d).unwrap()),
            ),
            // x shifted by a fraction of a sample, y symmetric
            (
                Grid2::new(g(5), g(6)),
                Grid2::new(Grid1::new(5, d, 0.3 * d).unwrap(), g(6)),
            ),
        ];
        for (input, output) in cases {
            for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
                for sampling in [Sampling::Point, Sampling::Cell] {
                    let plan = fft_plan(input, output, kind, sampling);
                    let got = kernel_spectrum(&plan).unwrap();
                    let (want, py, px) = naive_spectrum(&plan, got.start);
                    assert_eq!(got.padded, (py, px));
                    let (ay, ax) = array_axes(&plan);
                    assert_eq!(
                        spectrum_of::<f64>(&plan, ay, ax).even,
                        is_centred(ay) && is_centred(ax)
                    );
                    let (err, scale) = max_error(&got.values, &want);
                    assert!(
                        err <= 1e-13 * scale,
                        "{kind:?} {sampling:?} {py}×{px}: {err:e} of {scale:e}"
                    );
                    let s32 = spectrum_of::<f32>(&plan, ay, ax);
                    assert_eq!(s32.start, got.start);
                    let got32: Vec<Complex64> = (0..py * px)
                        .map(|i| f32::to_c64(s32.get(i / px, i % px, py, px)))
                        .collect();
                    let (err32, _) = max_error(&got32, &want);
                    assert!(
                        err32 <= 2e-6 * scale,
                        "f32 {kind:?} {sampling:?} {py}×{px}: {err32:e} of {scale:e}"
                    );
                }
            }
        }
    }

    /// A 1D plan (one row, no column transform): symmetric and shifted windows.
    #[test]
    fn sampled_spectrum_1d_equals_direct_dft() {
        let d = 0.25;
        for (input, output) in [
            (
                Grid1::centered(9, d).unwrap(),
                Grid1::centered(9, d).unwrap(),
            ),
            (
                Grid1::centered(8, d).unwrap(),
                Grid1::new(5, d, 1.5 * d).unwrap(),
            ),
        ] {
            let k = Kernel::new(KernelKind::Rsd, 1.0, 2.0, Direction::Forward).unwrap();
            let opts = PropagationOptions::default().with_method(PropagationMethod::Fft);
            let plan = Plan::new_1d(input, output, k, opts).unwrap();
            let got = kernel_spectrum(&plan).unwrap();
            let (want, _, px) = naive_spectrum(&plan, got.start);
            assert_eq!(got.padded, (1, px));
            let (err, scale) = max_error(&got.values, &want);
            assert!(err <= 1e-13 * scale, "{px}: {err:e} of {scale:e}");
        }
    }

    #[test]
    fn ends_inward_visits_every_block_once_mirror_after_block() {
        assert_eq!(ends_inward(Vec::<usize>::new()), Vec::<usize>::new());
        assert_eq!(ends_inward(vec![0]), [0]);
        assert_eq!(ends_inward((0..6).collect()), [0, 5, 1, 4, 2, 3]);
        assert_eq!(ends_inward((0..7).collect()), [0, 6, 1, 5, 2, 4, 3]);
    }

    /// The four-row transposes against entry-by-entry indexing, for row counts that are and are
    /// not multiples of four, one to a few columns, and reads from an offset line entry.
    #[test]
    fn row_line_transposes_equal_indexing() {
        let z = Complex64::new(0.0, 0.0);
        for (rows, nb, ld) in [(1, 1, 3), (4, 2, 5), (7, 3, 9), (9, 5, 12), (16, 32, 20)] {
            let src: Vec<Complex64> = (0..rows * nb)
                .map(|i| Complex64::new(i as f64, -(i as f64) - 0.5))
                .collect();
            let mut lines = vec![z; nb * ld];
            rows_to_lines(&src, nb, &mut lines, ld);
            for y in 0..rows {
                for j in 0..nb {
                    assert_eq!(lines[j * ld + y], src[y * nb + j], "{rows}x{nb} ({y}, {j})");
                }
            }
            for j in 0..nb {
                assert!(lines[j * ld + rows..(j + 1) * ld].iter().all(|v| *v == z));
            }
            // Every line entry distinct, so a read from the wrong entry cannot pass.
            let full: Vec<Complex64> = (0..nb * ld)
                .map(|i| Complex64::new(-(i as f64) - 1.0, i as f64))
                .collect();
            for y0 in [0, 1, ld - rows] {
                let mut back = vec![z; rows * nb];
                lines_to_rows(&full, ld, y0, &mut back, nb);
                for r in 0..rows {
                    for j in 0..nb {
                        assert_eq!(back[r * nb + j], full[j * ld + y0 + r], "from {y0}");
                    }
                }
            }
        }
    }
}
