//! Process-wide caches that make repeated propagations cheap: FFT plans per length and direction
//! (re-planning per call was measured 2–2.5x slower), and a small pool of large work buffers (a
//! fresh multi-megabyte allocation costs a page fault per 4 KiB on first touch).
//!
//! Both are bounded, and an embedder can shrink or empty them: [`Caches::set_pool_limit_bytes`]
//! (default [`DEFAULT_POOL_BYTES`] per element type), [`Caches::release`], or [`release_all`]
//! for the two process-wide caches. At most [`MAX_PLANS`] FFT plans are kept per element type;
//! beyond that the cache starts afresh (plans are rebuilt on demand, results do not change).

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use num_complex::{Complex, Complex64};
use rayon::prelude::*;
use rustfft::{Fft, FftDirection, FftPlanner};

use crate::math::precision::Real;

/// Buffers kept per element type at most.
const POOL_BUFFERS: usize = 8;
/// Task buffers ([`Caches::task_buffers`]) kept per element type at most: this many per
/// thread of the rayon pool.
const TASK_BUFFERS_PER_THREAD: usize = 4;
/// The largest task buffer kept, in bytes (larger ones are dropped when given back).
const TASK_BUFFER_BYTES: usize = 4 << 20;
/// Default bound on the bytes of pooled buffers per element type: 1 GiB.
pub const DEFAULT_POOL_BYTES: usize = 1 << 30;
/// FFT plans kept per element type at most.
pub const MAX_PLANS: usize = 256;

/// FFT plans by (length, forward?).
type PlanMap<T> = HashMap<(usize, bool), Arc<dyn Fft<T>>>;

/// A cache of FFT plans and a pool of buffers for one element type.
pub struct Caches<T: Real> {
    planner: Mutex<FftPlanner<T>>,
    plans: Mutex<PlanMap<T>>,
    pool: Mutex<Vec<Vec<Complex<T>>>>,
    /// Small per-task buffers ([`Caches::task_buffers`]), apart from the large ones so that
    /// neither evicts the other.
    tasks: Mutex<Vec<Vec<Complex<T>>>>,
    pool_limit: AtomicUsize,
}

impl<T: Real> std::fmt::Debug for Caches<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Caches").finish_non_exhaustive()
    }
}

impl<T: Real> Caches<T> {
    /// Empty caches.
    pub fn new() -> Self {
        Self {
            planner: Mutex::new(FftPlanner::new()),
            plans: Mutex::new(HashMap::new()),
            pool: Mutex::new(Vec::new()),
            tasks: Mutex::new(Vec::new()),
            pool_limit: AtomicUsize::new(DEFAULT_POOL_BYTES),
        }
    }

    /// Bounds the bytes of pooled buffers (0 disables pooling) and trims the pool to it now.
    pub fn set_pool_limit_bytes(&self, bytes: usize) {
        self.pool_limit.store(bytes, Ordering::Relaxed);
        if let Ok(mut pool) = self.pool.lock() {
            Self::trim(&mut pool, bytes);
        }
        if bytes == 0
            && let Ok(mut t) = self.tasks.lock()
        {
            *t = Vec::new();
        }
    }

    /// The current bound on pooled bytes.
    pub fn pool_limit_bytes(&self) -> usize {
        self.pool_limit.load(Ordering::Relaxed)
    }

    /// Bytes held by pooled buffers now (the large ones and the task buffers).
    pub fn pooled_bytes(&self) -> usize {
        let elem = std::mem::size_of::<Complex<T>>();
        let bytes = |m: &Mutex<Vec<Vec<Complex<T>>>>| {
            m.lock()
                .map(|p| p.iter().map(|b| b.capacity() * elem).sum())
                .unwrap_or(0)
        };
        bytes(&self.pool) + bytes(&self.tasks)
    }

    /// FFT plans cached now.
    pub fn plan_count(&self) -> usize {
        self.plans.lock().map(|m| m.len()).unwrap_or(0)
    }

    /// Frees every pooled buffer and cached plan (plans in use elsewhere stay alive until their
    /// last user drops them). Later calls plan and allocate afresh.
    pub fn release(&self) {
        if let Ok(mut pool) = self.pool.lock() {
            *pool = Vec::new();
        }
        if let Ok(mut t) = self.tasks.lock() {
            *t = Vec::new();
        }
        if let Ok(mut m) = self.plans.lock() {
            *m = HashMap::new();
        }
        if let Ok(mut p) = self.planner.lock() {
            *p = FftPlanner::new();
        }
    }

    /// Drops buffers (smallest first: large ones are the expensive ones to refault) until the
    /// pool holds at most [`POOL_BUFFERS`] buffers and `limit` bytes.
    fn trim(pool: &mut Vec<Vec<Complex<T>>>, limit: usize) {
        let elem = std::mem::size_of::<Complex<T>>();
        while pool.len() > POOL_BUFFERS
            || pool.iter().map(|b| b.capacity() * elem).sum::<usize>() > limit
        {
            let Some(smallest) = pool
                .iter()
                .enumerate()
                .min_by_key(|(_, b)| b.capacity())
                .map(|(i, _)| i)
            else {
                break;
            };
            pool.swap_remove(smallest);
        }
    }

    /// The FFT of length `len` in the given direction, planned once per process.
    pub fn fft(&self, len: usize, direction: FftDirection) -> Arc<dyn Fft<T>> {
        let key = (len, direction == FftDirection::Forward);
        if let Some(p) = self.plans.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return p;
        }
        let plan = match self.planner.lock() {
            Ok(mut p) => p.plan_fft(len, direction),
            Err(_) => FftPlanner::new().plan_fft(len, direction),
        };
        if let Ok(mut m) = self.plans.lock() {
            if m.len() >= MAX_PLANS {
                m.clear();
            }
            m.insert(key, Arc::clone(&plan));
        }
        plan
    }

    /// A buffer of length `len` with unspecified contents (callers overwrite every element).
    pub fn take(&self, len: usize) -> Vec<Complex<T>> {
        take_from(&self.pool, len)
    }

    /// A parallel task's two buffers of lengths `block` and `scratch`, with unspecified
    /// contents, given back to the caches when the [`TaskBuffers`] is dropped (at most
    /// [`TASK_BUFFERS_PER_THREAD`] per thread are kept, each at most 4 MiB). For the engine's
    /// `for_each_init` tasks, which start about two dozen times per 512² propagation, each with
    /// a half-MiB block that was allocated and zero-filled afresh. Measured on the 2-core
    /// machine, alternated with the build before (medians of rounds): with the transforms
    /// skipped (a local build), a 512² f64 run took 1.51–1.86 ms against 1.57–2.19 ms; the whole
    /// run over its transforms alone (`fft_floor` as first committed, c4cdf23) went from
    /// 1.74–1.82 to 1.71–1.81; the whole run alone changed within the noise of `exec_loop`.
    pub(crate) fn task_buffers(&self, block: usize, scratch: usize) -> TaskBuffers<'_, T> {
        TaskBuffers {
            caches: self,
            block: take_from(&self.tasks, block),
            scratch: take_from(&self.tasks, scratch),
        }
    }

    fn give_task(&self, buf: Vec<Complex<T>>) {
        let bytes = buf.capacity() * std::mem::size_of::<Complex<T>>();
        if buf.capacity() == 0 || bytes > TASK_BUFFER_BYTES || self.pool_limit_bytes() == 0 {
            return;
        }
        if let Ok(mut t) = self.tasks.lock()
            && t.len() < TASK_BUFFERS_PER_THREAD * rayon::current_num_threads()
        {
            t.push(buf);
        }
    }

    /// Returns a buffer to the pool (dropped if the pool is full).
    pub fn give(&self, buf: Vec<Complex<T>>) {
        if buf.capacity() == 0 {
            return;
        }
        let limit = self.pool_limit_bytes();
        if buf.capacity() * std::mem::size_of::<Complex<T>>() > limit {
            return;
        }
        if let Ok(mut pool) = self.pool.lock() {
            pool.push(buf);
            Self::trim(&mut pool, limit);
        }
    }
}

/// The smallest buffer in `pool` of capacity at least `len`, resized to `len` (contents
/// unspecified), or a new one.
fn take_from<T: Real>(pool: &Mutex<Vec<Vec<Complex<T>>>>, len: usize) -> Vec<Complex<T>> {
    let zero = Complex::new(T::zero(), T::zero());
    let reused = pool.lock().ok().and_then(|mut pool| {
        let best = pool
            .iter()
            .enumerate()
            .filter(|(_, b)| b.capacity() >= len)
            .min_by_key(|(_, b)| b.capacity())
            .map(|(i, _)| i)?;
        Some(pool.swap_remove(best))
    });
    match reused {
        Some(mut b) => {
            b.resize(len, zero);
            b.truncate(len);
            b
        }
        None => vec![zero; len],
    }
}

/// A parallel task's local block and FFT scratch ([`Caches::task_buffers`]); given back to
/// the caches on drop.
pub(crate) struct TaskBuffers<'a, T: Real> {
    caches: &'a Caches<T>,
    pub(crate) block: Vec<Complex<T>>,
    pub(crate) scratch: Vec<Complex<T>>,
}

impl<T: Real> Drop for TaskBuffers<'_, T> {
    fn drop(&mut self) {
        self.caches.give_task(std::mem::take(&mut self.block));
        self.caches.give_task(std::mem::take(&mut self.scratch));
    }
}

impl<T: Real> Default for Caches<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// The process-wide caches for f64.
pub fn caches_f64() -> &'static Caches<f64> {
    static C: OnceLock<Caches<f64>> = OnceLock::new();
    C.get_or_init(Caches::new)
}

/// The process-wide caches for f32.
pub fn caches_f32() -> &'static Caches<f32> {
    static C: OnceLock<Caches<f32>> = OnceLock::new();
    C.get_or_init(Caches::new)
}

/// Frees the pooled buffers and cached plans of both process-wide caches
/// ([`Caches::release`]).
pub fn release_all() {
    caches_f64().release();
    caches_f32().release();
}

/// An unnormalised 2D DFT in place, row-major `(py, px)`.
pub(crate) fn fft2(buf: &mut [Complex64], py: usize, px: usize, direction: FftDirection) {
    let c = caches_f64();
    if px > 1 {
        fft_rows(&c.fft(px, direction), buf);
    }
    if py > 1 {
        // The columns as rows of a transposed copy (batched FFTs with reused scratch, in
        // parallel), then back: the same transform of each column as one at a time.
        let mut t = c.take(py * px); // fully overwritten by the transpose
        transpose_pad(buf, py, px, &mut t, py);
        fft_rows(&c.fft(py, direction), &mut t);
        transpose_pad(&t, px, py, buf, px);
        c.give(t);
    }
}

/// FFTs of every `len`-long chunk of `buf`, in parallel.
pub(crate) fn fft_rows<T: Real>(fft: &Arc<dyn Fft<T>>, buf: &mut [Complex<T>]) {
    let len = fft.len();
    if len <= 1 || buf.is_empty() {
        return;
    }
    let scratch_len = fft.get_inplace_scratch_len();
    let rows = buf.len() / len;
    // A few rows per task amortise the scratch allocation.
    let per_task = rows_per_task(rows);
    buf.par_chunks_mut(len * per_task).for_each_init(
        || vec![Complex::new(T::zero(), T::zero()); scratch_len],
        |scratch, chunk| fft.process_with_scratch(chunk, scratch),
    );
}

/// Rows per parallel task: enough to amortise the task, few enough to balance two or more threads.
pub(crate) fn rows_per_task(rows: usize) -> usize {
    (rows / (4 * rayon::current_num_threads()).max(1)).clamp(1, 16)
}

/// `dst[c * rows + r] = src[r * cols + c]` for `r < src_rows`, zero for `src_rows <= r < rows`,
/// for the first `dst.len() / rows` columns.
pub(crate) fn transpose_pad<T: Real>(
    src: &[Complex<T>],
    src_rows: usize,
    cols: usize,
    dst: &mut [Complex<T>],
    rows: usize,
) {
    transpose_pad_mirrored(src, src_rows, src_rows, cols, dst, rows);
}

/// [`transpose_pad`] of a table of `logical_rows ≥ src_rows` rows of which only the first
/// `src_rows` are stored and row `r ≥ src_rows` is row `logical_rows − 1 − r` (a table even
/// about its middle row); zero for `logical_rows <= r < rows`.
pub(crate) fn transpose_pad_mirrored<T: Real>(
    src: &[Complex<T>],
    src_rows: usize,
    logical_rows: usize,
    cols: usize,
    dst: &mut [Complex<T>],
    rows: usize,
) {
    const B: usize = 32;
    let zero = Complex::new(T::zero(), T::zero());
    dst.par_chunks_mut(rows * B)
        .enumerate()
        .for_each(|(cb, block)| {
            let c0 = cb * B;
            let nc = block.len() / rows;
            for r0 in (0..rows).step_by(B) {
                let r1 = (r0 + B).min(rows);
                for dc in 0..nc {
                    let c = c0 + dc;
                    let out = &mut block[dc * rows..(dc + 1) * rows];
                    for r in r0..r1 {
                        out[r] = if r < src_rows {
                            src[r * cols + c]
                        } else if r < logical_rows {
                            src[(logical_rows - 1 - r) * cols + c]
                        } else {
                            zero
                        };
                    }
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `fft2` against the direct 2D DFT in f64, both directions, on shapes with one axis of
    /// length 1, odd and even lengths, and more rows than a parallel task takes.
    #[test]
    fn fft2_equals_the_direct_dft() {
        let mut rng = crate::math::rng::SplitMix64::new(3);
        for (py, px) in [(1, 7), (6, 1), (5, 9), (16, 12), (70, 3)] {
            let x: Vec<Complex64> = (0..py * px)
                .map(|_| Complex64::new(rng.signed_unit(), rng.signed_unit()))
                .collect();
            for (dir, sign) in [(FftDirection::Forward, -1.0), (FftDirection::Inverse, 1.0)] {
                let mut got = x.clone();
                fft2(&mut got, py, px, dir);
                let mut err = 0.0f64;
                for ky in 0..py {
                    for kx in 0..px {
                        let mut want = Complex64::new(0.0, 0.0);
                        for y in 0..py {
                            for xx in 0..px {
                                let t = (ky * y) as f64 / py as f64 + (kx * xx) as f64 / px as f64;
                                let w =
                                    Complex64::from_polar(1.0, sign * std::f64::consts::TAU * t);
                                want += x[y * px + xx] * w;
                            }
                        }
                        err = err.max((got[ky * px + kx] - want).norm());
                    }
                }
                assert!(err < 1e-12, "{py}x{px} {dir:?}: {err:e}");
            }
        }
    }

    #[test]
    fn plans_are_shared_and_buffers_reused() {
        let c = Caches::<f64>::new();
        let a = c.fft(1000, FftDirection::Forward);
        let b = c.fft(1000, FftDirection::Forward);
        assert!(Arc::ptr_eq(&a, &b));
        let i = c.fft(1000, FftDirection::Inverse);
        assert_eq!(i.fft_direction(), FftDirection::Inverse);
        let buf = c.take(4096);
        let ptr = buf.as_ptr();
        c.give(buf);
        let again = c.take(1000);
        assert_eq!(again.len(), 1000);
        assert_eq!(again.as_ptr(), ptr);
        for _ in 0..20 {
            c.give(vec![Complex::new(0.0, 0.0); 16]);
        }
        assert!(c.pool.lock().unwrap().len() <= POOL_BUFFERS);
    }

    /// Task buffers come back to the caches when dropped and are reused (the smallest that
    /// fits), their number and size are bounded, and a zero pool limit or a release keeps none.
    #[test]
    fn task_buffers_are_reused_and_bounded() {
        let c = Caches::<f64>::new();
        let (block_ptr, scratch_ptr) = {
            let t = c.task_buffers(4096, 64);
            assert_eq!((t.block.len(), t.scratch.len()), (4096, 64));
            (t.block.as_ptr(), t.scratch.as_ptr())
        };
        assert_eq!(c.tasks.lock().unwrap().len(), 2);
        {
            let t = c.task_buffers(1000, 10);
            assert_eq!((t.block.len(), t.scratch.len()), (1000, 10));
            assert_eq!(t.block.as_ptr(), block_ptr);
            assert_eq!(t.scratch.as_ptr(), scratch_ptr);
            // Both buffers are out: the pool is empty while the task runs.
            assert!(c.tasks.lock().unwrap().is_empty());
        }
        let max = TASK_BUFFERS_PER_THREAD * rayon::current_num_threads();
        let live: Vec<_> = (0..max + 3).map(|_| c.task_buffers(16, 16)).collect();
        drop(live);
        assert_eq!(c.tasks.lock().unwrap().len(), max);
        // The large pool is untouched by task buffers.
        assert!(c.pool.lock().unwrap().is_empty());
        assert_eq!(c.pooled_bytes(), {
            let t = c.tasks.lock().unwrap();
            t.iter().map(|b| b.capacity() * 16).sum::<usize>()
        });
        // Over 4 MiB is not kept.
        c.release();
        drop(c.task_buffers(TASK_BUFFER_BYTES / 16 + 1, 1));
        assert_eq!(c.tasks.lock().unwrap().len(), 1);
        c.set_pool_limit_bytes(0);
        assert_eq!(c.pooled_bytes(), 0);
        drop(c.task_buffers(8, 8));
        assert_eq!(c.pooled_bytes(), 0);
    }

    #[test]
    fn pool_is_bounded_and_releasable() {
        let c = Caches::<f64>::new();
        assert_eq!(c.pool_limit_bytes(), DEFAULT_POOL_BYTES);
        // 4 buffers of 1 MiB (16 B per complex f64), limit 2.5 MiB: the two smallest dropped.
        c.set_pool_limit_bytes(5 << 19);
        for k in 0..4 {
            c.give(vec![Complex::new(0.0, 0.0); (1 << 16) + k]);
        }
        assert!(c.pooled_bytes() <= 5 << 19, "{}", c.pooled_bytes());
        assert_eq!(c.pool.lock().unwrap().len(), 2);
        // A buffer above the limit is not kept at all.
        c.give(vec![Complex::new(0.0, 0.0); 1 << 20]);
        assert_eq!(c.pool.lock().unwrap().len(), 2);
        c.set_pool_limit_bytes(0);
        assert_eq!(c.pooled_bytes(), 0);
        c.set_pool_limit_bytes(DEFAULT_POOL_BYTES);
        c.give(vec![Complex::new(0.0, 0.0); 64]);
        let _ = c.fft(64, FftDirection::Forward);
        assert_eq!(c.plan_count(), 1);
        c.release();
        assert_eq!((c.pooled_bytes(), c.plan_count()), (0, 0));
        // Still works after a release.
        assert_eq!(c.fft(64, FftDirection::Forward).len(), 64);
        for n in 1..=(MAX_PLANS + 3) {
            let _ = c.fft(n, FftDirection::Forward);
        }
        assert!(c.plan_count() <= MAX_PLANS);
    }
}
