//! FFT linear convolution (Shen & Wang 2006): the weighted kernel tables of the direct and FFT
//! methods, and the padded 2D FFT convolution engine that the FFT, ASM and Fresnel-TF methods
//! all run (row FFTs, a blocked transpose, column FFTs with the kernel spectrum, and back).

use std::sync::{Arc, Mutex};

use ndarray::{Array2, ArrayView2};
use num_complex::{Complex, Complex64};
use rayon::prelude::*;
use rustfft::{Fft, FftDirection};

use crate::math::buffers::{fft_rows, rows_per_task, transpose_pad, transpose_pad_mirrored};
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
fn fill_kernel_table(
    plan: &Plan,
    buf: &mut [Complex64],
    stride: usize,
    scale: f64,
    all_rows: bool,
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
    fill_kernel_table(plan, &mut buf, lx, 1.0, true);
    Array2::from_shape_vec((ly, lx), buf).unwrap_or_else(|_| unreachable!())
}

/// Work buffers of one spectral run: input (then output) rows, transposed columns.
type Work<T> = (Vec<Complex<T>>, Vec<Complex<T>>);

/// Precomputed state of a spectral (FFT-based) propagation.
pub(super) struct Spectral<T: Real> {
    py: usize,
    px: usize,
    /// Kernel spectrum, transposed layout `[jx * py + iy]`, scaled by `1/(px·py)`.
    spectrum: Vec<Complex<T>>,
    start_y: usize,
    start_x: usize,
    fwd_x: Arc<dyn Fft<T>>,
    inv_x: Arc<dyn Fft<T>>,
    fwd_y: Arc<dyn Fft<T>>,
    inv_y: Arc<dyn Fft<T>>,
    /// Reused work buffers (taken while in use; a concurrent call allocates its own).
    work: Mutex<Option<Work<T>>>,
}

impl<T: Real> Drop for Spectral<T> {
    fn drop(&mut self) {
        let c = T::caches();
        c.give(std::mem::take(&mut self.spectrum));
        if let Some((a, b)) = self.work.get_mut().ok().and_then(Option::take) {
            c.give(a);
            c.give(b);
        }
    }
}

/// For each `len`-long chunk of `buf`: forward FFT, multiply by the matching chunk of
/// `spectrum`, inverse FFT — in parallel, each chunk while it is in cache.
fn convolve_columns<T: Real>(
    fwd: &Arc<dyn Fft<T>>,
    inv: &Arc<dyn Fft<T>>,
    buf: &mut [Complex<T>],
    spectrum: &[Complex<T>],
) {
    let len = fwd.len();
    let scratch_len = fwd
        .get_inplace_scratch_len()
        .max(inv.get_inplace_scratch_len());
    let rows = buf.len() / len;
    let per_task = rows_per_task(rows);
    buf.par_chunks_mut(len * per_task)
        .zip(spectrum.par_chunks(len * per_task))
        .for_each_init(
            || vec![Complex::new(T::zero(), T::zero()); scratch_len],
            |scratch, (chunk, spec)| {
                if len > 1 {
                    fwd.process_with_scratch(chunk, scratch);
                }
                for (c, s) in chunk.iter_mut().zip(spec) {
                    *c = *c * *s;
                }
                if len > 1 {
                    inv.process_with_scratch(chunk, scratch);
                }
            },
        );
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

/// Kernel spectrum, transposed layout `[jx * py + iy]`, scaled by `1/(px·py)`, and the output
/// window's start. Kernel samples and transfer functions are evaluated in f64 (distances,
/// reduced phases); the FFT of the sampled kernel runs in `T`.
fn spectrum_of<T: Real>(plan: &Plan, ay: Axis, ax: Axis) -> (Vec<Complex<T>>, usize, usize) {
    let norm = 1.0 / (ax.padded as f64 * ay.padded as f64);
    if plan.method == PropagationMethod::Fft {
        sampled_kernel_spectrum(plan, ay, ax, norm)
    } else {
        transfer_spectrum(plan, ay, ax, norm)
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
    let (transposed, start_y, start_x) = spectrum_of::<f64>(plan, ay, ax);
    let mut values = vec![Complex64::new(0.0, 0.0); py * px];
    for (jx, col) in transposed.chunks(py).enumerate() {
        for (iy, v) in col.iter().enumerate() {
            values[iy * px + jx] = *v;
        }
    }
    crate::math::buffers::caches_f64().give(transposed);
    Ok(KernelSpectrum {
        padded: (py, px),
        start: (start_y, start_x),
        values,
    })
}

impl<T: Real> Spectral<T> {
    /// The engine of an FFT, ASM or Fresnel-TF plan: kernel spectrum and FFT plans.
    pub(super) fn new(plan: &Plan) -> Self {
        let (ay, ax) = array_axes(plan);
        let (py, px) = (ay.padded, ax.padded);
        let caches = T::caches();
        let (spectrum, start_y, start_x) = spectrum_of(plan, ay, ax);
        Spectral {
            py,
            px,
            spectrum,
            start_y,
            start_x,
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
    pub(super) fn run(
        &self,
        input: ArrayView2<Complex<T>>,
        noy: usize,
        nox: usize,
    ) -> Array2<Complex<T>> {
        let (niy, nix) = input.dim();
        let (py, px) = (self.py, self.px);
        let zero = Complex::new(T::zero(), T::zero());
        let taken = self.work.lock().ok().and_then(|mut g| g.take());
        let (mut rows, mut cols) = taken.unwrap_or_else(|| {
            let c = T::caches();
            (c.take(niy * px), c.take(px * py))
        });
        // Every element of these buffers is overwritten below, so no zeroing pass is needed.
        rows.resize(niy * px, zero);
        cols.resize(px * py, zero);

        // Input rows with their zero padding, transformed while in cache (the padding rows
        // below them are implicit zeros).
        let fwd_x = &self.fwd_x;
        let per = rows_per_task(niy);
        let scratch_x = fwd_x
            .get_inplace_scratch_len()
            .max(self.inv_x.get_inplace_scratch_len());
        rows.par_chunks_mut(px * per)
            .zip(
                input
                    .axis_chunks_iter(ndarray::Axis(0), per)
                    .into_par_iter(),
            )
            .for_each_init(
                || vec![zero; scratch_x],
                |scratch, (dst, src)| {
                    for (drow, srow) in dst.chunks_mut(px).zip(src.outer_iter()) {
                        for (d, s) in drow[..nix].iter_mut().zip(srow.iter()) {
                            *d = *s;
                        }
                        drow[nix..].fill(zero);
                    }
                    if px > 1 {
                        fwd_x.process_with_scratch(dst, scratch);
                    }
                },
            );
        transpose_pad(&rows, niy, px, &mut cols, py);
        // Columns: forward FFT, kernel spectrum, inverse FFT in one cache-hot pass per chunk.
        convolve_columns(&self.fwd_y, &self.inv_y, &mut cols, &self.spectrum);
        // The input rows are consumed: their buffer receives the output rows.
        let mut outrows = rows;
        outrows.resize(noy * px, zero);
        // Per block of B output rows: gather them from the columns (a blocked transpose),
        // inverse-transform them and copy out the window, all while the block is in cache.
        let (sy, sx) = (self.start_y, self.start_x);
        const B: usize = 32;
        let inv_x = &self.inv_x;
        let mut out = Array2::<Complex<T>>::zeros((noy, nox));
        out.axis_chunks_iter_mut(ndarray::Axis(0), B)
            .into_par_iter()
            .zip(outrows.par_chunks_mut(px * B))
            .enumerate()
            .for_each_init(
                || vec![zero; scratch_x],
                |scratch, (blk, (mut o, dst))| {
                    let rows_here = dst.len() / px;
                    // Row indices wrap at most once (windows are shorter than the padding).
                    let first = (sy + blk * B) % py;
                    // Tiles of B columns: contiguous writes, strided reads that stay in cache
                    // from one row to the next.
                    for j0 in (0..px).step_by(B) {
                        let j1 = (j0 + B).min(px);
                        let mut iy = first;
                        for r in 0..rows_here {
                            let drow = &mut dst[r * px + j0..r * px + j1];
                            for (d, jx) in drow.iter_mut().zip(j0..j1) {
                                *d = cols[jx * py + iy];
                            }
                            iy += 1;
                            if iy == py {
                                iy = 0;
                            }
                        }
                    }
                    if px > 1 {
                        inv_x.process_with_scratch(dst, scratch);
                    }
                    for (mut orow, src) in o.outer_iter_mut().zip(dst.chunks(px)) {
                        // src[(sx + nx) mod px] as at most two contiguous runs.
                        let head = (px - sx).min(orow.len());
                        for (v, x) in orow.iter_mut().zip(&src[sx..sx + head]) {
                            *v = *x;
                        }
                        for (v, x) in orow.iter_mut().skip(head).zip(src.iter()) {
                            *v = *x;
                        }
                    }
                },
            );
        if let Ok(mut g) = self.work.lock() {
            *g = Some((outrows, cols));
        }
        out
    }
}

/// The FFT of the sampled kernel table (times `norm`), transposed layout `[jx * py + iy]`, on
/// the padded grid of the axes `ay`, `ax` (array order), and the output window's start
/// `(start_y, start_x)` in the periodic result.
fn sampled_kernel_spectrum<T: Real>(
    plan: &Plan,
    ay: Axis,
    ax: Axis,
    norm: f64,
) -> (Vec<Complex<T>>, usize, usize) {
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
    let filled = fill_kernel_table(plan, &mut table, px, norm, false);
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
    (spec, ay.input.len() - 1, ax.input.len() - 1)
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

    /// The weighted kernel table zero-padded to the plan's grid, transformed by a direct f64
    /// DFT sum and scaled by `1/(py·px)`: row-major `[iy * px + jx]`.
    fn naive_spectrum(plan: &Plan) -> (Vec<Complex64>, usize, usize) {
        let table = kernel_table(plan);
        let (ay, ax) = array_axes(plan);
        let (py, px) = (ay.padded, ax.padded);
        let (ly, lx) = table.dim();
        let norm = 1.0 / (py * px) as f64;
        let mut out = vec![Complex64::new(0.0, 0.0); py * px];
        for iy in 0..py {
            for jx in 0..px {
                let mut acc = Complex64::new(0.0, 0.0);
                for t in 0..ly {
                    for s in 0..lx {
                        let turns = -(((iy * t) % py) as f64 / py as f64
                            + ((jx * s) % px) as f64 / px as f64);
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

    /// The sampled kernel spectrum (half the row FFTs and half the column FFTs when the offsets
    /// are symmetric, the rest from the kernel's evenness) equals the direct DFT of the whole
    /// padded table: symmetric and shifted windows, odd and even padded lengths (15, 12, 9,
    /// 10), unequal input and output sizes, point and cell sampling, f64 (≤ 1e-13 of the
    /// largest value) and f32 (≤ 2e-6).
    #[test]
    fn sampled_spectrum_equals_direct_dft() {
        let d = 0.4;
        let g = |n: usize| Grid1::centered(n, d).unwrap();
        let cases = [
            // same grid: symmetric on both axes, padded 15 × 12
            (Grid2::new(g(6), g(8)), Grid2::new(g(6), g(8))),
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
                    let (want, py, px) = naive_spectrum(&plan);
                    let got = kernel_spectrum(&plan).unwrap();
                    assert_eq!(got.padded, (py, px));
                    let (err, scale) = max_error(&got.values, &want);
                    assert!(
                        err <= 1e-13 * scale,
                        "{kind:?} {sampling:?} {py}×{px}: {err:e} of {scale:e}"
                    );
                    let (ay, ax) = array_axes(&plan);
                    let (t32, _, _) = spectrum_of::<f32>(&plan, ay, ax);
                    // Transposed layout [jx·py + iy] back to row-major.
                    let got32: Vec<Complex64> = (0..py * px)
                        .map(|i| f32::to_c64(t32[(i % px) * py + i / px]))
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
            let (want, _, px) = naive_spectrum(&plan);
            let got = kernel_spectrum(&plan).unwrap();
            assert_eq!(got.padded, (1, px));
            let (err, scale) = max_error(&got.values, &want);
            assert!(err <= 1e-13 * scale, "{px}: {err:e} of {scale:e}");
        }
    }
}
