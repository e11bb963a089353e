//! How close the prebuilt 2D FFT propagation (the `propagate_execute` benchmark's problem) runs
//! to its transforms alone. The engine (docs/equations.md §3.4) takes, for an `n × n` input and
//! output on a `py × px` padded grid, `n` row FFTs of length `px`, `px` column FFTs of length `py`
//! each way, and `n` inverse row FFTs: this example times exactly those transforms with rustfft
//! on the same threads, with their data in cache (each thread transforms its own 16 lines over
//! and over) and as one batch from memory, alternately with the engine, and prints the medians
//! of each round and the engine's time over the in-cache transforms.
//!
//! `fft_floor 512 f64 9` (n, precision, rounds). Compare ratios within a run: the machines these
//! run on are shared and their speed varies from minute to minute.
use std::sync::Arc;
use std::time::Instant;

use nlos_benches::{csp, median};
use nlos_core::propagation::{
    Plan, PropagationMethod, PropagationOptions, Propagator, kernel_spectrum,
};
use nlos_core::{Complex64, Grid2, Precision, Real};
use num_complex::Complex;
use rayon::prelude::*;
use rustfft::{Fft, FftPlanner};

/// Lines per in-cache block (16 lines of 1024 complex f64 are 256 KiB).
const BLOCK: usize = 16;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(512);
    let f32 = args.next().as_deref() == Some("f32");
    let rounds: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(9);
    if f32 {
        run::<f32>(n, Precision::F32, rounds);
    } else {
        run::<f64>(n, Precision::F64, rounds);
    }
}

/// Milliseconds of `f`, the median of `reps` calls.
fn time_ms(reps: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

/// The transforms of one propagation: `(fft, lines)` for each of the engine's passes.
fn transforms<T: Real>(py: usize, px: usize, n: usize) -> Vec<(Arc<dyn Fft<T>>, usize)> {
    let mut p = FftPlanner::<T>::new();
    vec![
        (p.plan_fft_forward(px), n),
        (p.plan_fft_forward(py), px),
        (p.plan_fft_inverse(py), px),
        (p.plan_fft_inverse(px), n),
    ]
}

/// Every transform of `plan` in `BLOCK`-line blocks that each thread keeps in cache: thread `t`
/// transforms its share of each pass's lines in `blocks[t]`, with scratch `scratch[t]`. The
/// buffers are allocated once, outside the timing (the engine's tasks reuse theirs too). The
/// values grow with each transform and end as inf and NaN, which x86 SIMD runs at full speed
/// (only subnormals are slow).
fn in_cache<T: Real>(
    plan: &[(Arc<dyn Fft<T>>, usize)],
    blocks: &mut [Vec<Complex<T>>],
    scratch: &mut [Vec<Complex<T>>],
) {
    let threads = blocks.len();
    blocks
        .par_iter_mut()
        .zip(scratch.par_iter_mut())
        .enumerate()
        .for_each(|(t, (block, scratch))| {
            for (fft, lines) in plan {
                let len = fft.len();
                let mut left = lines / threads + usize::from(t < lines % threads);
                let s = &mut scratch[..fft.get_inplace_scratch_len()];
                while left > 0 {
                    let k = left.min(BLOCK);
                    fft.process_with_scratch(&mut block[..k * len], s);
                    left -= k;
                }
            }
            std::hint::black_box(&block);
        });
}

/// Every transform of `plan` on its own buffer of all its lines, in parallel chunks.
fn batch<T: Real>(plan: &[(Arc<dyn Fft<T>>, usize)], bufs: &mut [Vec<Complex<T>>]) {
    for ((fft, _), buf) in plan.iter().zip(bufs.iter_mut()) {
        let len = fft.len();
        let z = Complex::new(T::zero(), T::zero());
        buf.par_chunks_mut(BLOCK * len).for_each_init(
            || vec![z; fft.get_inplace_scratch_len()],
            |s, c| fft.process_with_scratch(c, s),
        );
    }
}

fn run<T: Real>(n: usize, precision: Precision, rounds: usize) {
    let g = Grid2::square(n, csp::SPACING).expect("grid");
    let k = csp::rs1_kernel();
    let opts = PropagationOptions::default()
        .with_method(PropagationMethod::Fft)
        .with_precision(precision);
    let plan = Plan::new_2d(g, g, k, opts).expect("plan");
    let (py, px) = kernel_spectrum(&plan).expect("spectrum").padded;
    let prop = Propagator::new(&plan).expect("propagator");
    let field = csp::field(n, 0.0).mapv(|c: Complex64| T::from_c64(c));
    let ffts = transforms::<T>(py, px, n);
    let count: usize = ffts.iter().map(|(_, l)| l).sum();
    let mut bufs: Vec<Vec<Complex<T>>> = ffts
        .iter()
        .map(|(f, l)| vec![Complex::new(T::one(), T::zero()); f.len() * l])
        .collect();
    let threads = rayon::current_num_threads();
    let longest = ffts.iter().map(|(f, _)| f.len()).max().unwrap_or(1);
    let most_scratch = ffts
        .iter()
        .map(|(f, _)| f.get_inplace_scratch_len())
        .max()
        .unwrap_or(0);
    let one = Complex::new(T::one(), T::zero());
    let mut blocks = vec![vec![one; BLOCK * longest]; threads];
    let mut scratch = vec![vec![one; most_scratch]; threads];
    let reps = (200 * 512 * 512 / (n * n)).clamp(5, 200);
    println!(
        "{n}x{n} {precision:?}, padded {py}x{px}: {count} FFTs per propagation, {threads} threads, \
         medians of {reps} calls per round"
    );
    println!("round  engine_ms  ffts_in_cache_ms  ffts_batch_ms  engine/in_cache");
    let mut ratios = Vec::new();
    for r in 0..rounds {
        let e = time_ms(reps, || {
            std::hint::black_box(prop.propagate_2d(field.view()).expect("propagate"));
        });
        let c = time_ms(reps, || in_cache(&ffts, &mut blocks, &mut scratch));
        let b = time_ms(reps, || batch(&ffts, &mut bufs));
        ratios.push(e / c);
        println!("{r:>5}  {e:>9.3}  {c:>16.3}  {b:>13.3}  {:>15.2}", e / c);
    }
    println!("median engine/in_cache: {:.2}", median(ratios));
}
