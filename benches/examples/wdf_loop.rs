//! Runs the alias-free 1D WDF many times and prints the median, for profilers
//! (`perf record target/release/examples/wdf_loop 1024 300`); the benchmarks are in `benches/`.
use std::time::Instant;

use ndarray::Array1;
use nlos_core::wigner::wdf1d::{WdfOptions, wdf};
use nlos_core::{Complex64, Grid1};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1024);
    let reps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(100);
    let g = Grid1::centered(n, 1.0).unwrap();
    // A chirped Gaussian, as in the benchmark.
    let s = n as f64 / 8.0;
    let f =
        Array1::from_iter(g.coords().into_iter().map(|x| {
            Complex64::from_polar((-x * x / (2.0 * s * s)).exp(), 0.3 * x * x / n as f64)
        }));
    let mut times = Vec::new();
    for _ in 0..reps {
        let t = Instant::now();
        let w = wdf(f.view(), &g, &WdfOptions::default()).unwrap();
        std::hint::black_box(&w);
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    println!("n = {n}: median {:.3} ms", times[reps / 2] * 1e3);
}
