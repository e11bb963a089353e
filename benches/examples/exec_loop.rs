//! Runs one prebuilt 2D FFT propagation many times and prints the median, for profilers
//! (`perf record target/release/examples/exec_loop 512 f32 200`); the benchmarks are in `benches/`.
use std::time::Instant;

use nlos_benches::csp;
use nlos_core::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator};
use nlos_core::{Complex32, Grid2, Precision, Real};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(512);
    let prec = args.next().unwrap_or_else(|| "f64".into());
    let reps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(30);
    let g = Grid2::square(n, csp::SPACING).unwrap();
    let k = csp::rs1_kernel();
    let f = csp::field(n, 0.0);
    let mut times = Vec::new();
    if prec == "f32" {
        let opts = PropagationOptions::default()
            .with_method(PropagationMethod::Fft)
            .with_precision(Precision::F32);
        let p = Propagator::new(&Plan::new_2d(g, g, k, opts).unwrap()).unwrap();
        let f32_in = f.mapv(f32::from_c64);
        let _: ndarray::Array2<Complex32> = p.propagate_2d(f32_in.view()).unwrap();
        for _ in 0..reps {
            let t = Instant::now();
            let _ = p.propagate_2d(f32_in.view()).unwrap();
            times.push(t.elapsed().as_secs_f64());
        }
    } else {
        let opts = PropagationOptions::default().with_method(PropagationMethod::Fft);
        let p = Propagator::new(&Plan::new_2d(g, g, k, opts).unwrap()).unwrap();
        let _ = p.propagate_2d(f.view()).unwrap();
        for _ in 0..reps {
            let t = Instant::now();
            let _ = p.propagate_2d(f.view()).unwrap();
            times.push(t.elapsed().as_secs_f64());
        }
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!(
        "{prec} n={n}: min {:.3} ms median {:.2} ms",
        times[0] * 1e3,
        times[times.len() / 2] * 1e3
    );
}
