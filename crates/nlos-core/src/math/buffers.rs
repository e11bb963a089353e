//! Process-wide caches that make repeated propagations cheap: FFT plans per length and direction
//! (re-planning per call was measured 2–2.5x slower), and a small pool of large work buffers (a
//! fresh multi-megabyte allocation costs a page fault per 4 KiB on first touch).

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use num_complex::Complex;
use rustfft::{Fft, FftDirection, FftPlanner};

use crate::math::precision::Real;

/// Buffers kept per element type at most.
const POOL_BUFFERS: usize = 8;
/// Bytes kept per element type at most.
const POOL_BYTES: usize = 1 << 31;

/// FFT plans by (length, forward?).
type PlanMap<T> = HashMap<(usize, bool), Arc<dyn Fft<T>>>;

/// A cache of FFT plans and a pool of buffers for one element type.
pub struct Caches<T: Real> {
    planner: Mutex<FftPlanner<T>>,
    plans: Mutex<PlanMap<T>>,
    pool: Mutex<Vec<Vec<Complex<T>>>>,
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
            m.insert(key, Arc::clone(&plan));
        }
        plan
    }

    /// A buffer of length `len` with unspecified contents (callers overwrite every element).
    pub fn take(&self, len: usize) -> Vec<Complex<T>> {
        let zero = Complex::new(T::zero(), T::zero());
        let reused = self.pool.lock().ok().and_then(|mut pool| {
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

    /// Returns a buffer to the pool (dropped if the pool is full).
    pub fn give(&self, buf: Vec<Complex<T>>) {
        if buf.capacity() == 0 {
            return;
        }
        if let Ok(mut pool) = self.pool.lock() {
            pool.push(buf);
            let elem = std::mem::size_of::<Complex<T>>();
            while pool.len() > POOL_BUFFERS
                || pool.iter().map(|b| b.capacity() * elem).sum::<usize>() > POOL_BYTES
            {
                // Drop the smallest: large buffers are the expensive ones to refault.
                let smallest = pool
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, b)| b.capacity())
                    .map(|(i, _)| i)
                    .unwrap_or(0);
                pool.swap_remove(smallest);
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
