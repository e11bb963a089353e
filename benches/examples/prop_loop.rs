//! One-off propagations of the `propagate` benchmark's problem (`nlos_benches::csp`) run many
//! times, with the median time of each step: plan, propagator (the kernel spectrum), one
//! propagation. For profilers and side-by-side runs (`prop_loop 512 f64 15 [fft|asm]`); the
//! benchmarks are in `benches/propagate.rs`.
use std::time::Instant;

use nlos_benches::{csp, median};
use nlos_core::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator};
use nlos_core::{Grid2, Precision, Real};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(512);
    let precision = match args.next().as_deref() {
        Some("f32") => Precision::F32,
        _ => Precision::F64,
    };
    let reps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(15);
    let method = match args.next().as_deref() {
        Some("asm") => PropagationMethod::Asm,
        _ => PropagationMethod::Fft,
    };
    let g = Grid2::square(n, csp::SPACING).expect("grid");
    let k = csp::rs1_kernel();
    let opts = PropagationOptions::default()
        .with_method(method)
        .with_precision(precision);
    let f64_in = csp::field(n, 0.0);
    let f32_in = f64_in.mapv(f32::from_c64);
    let mut steps: [Vec<f64>; 4] = Default::default();
    for _ in 0..reps {
        let t0 = Instant::now();
        let plan = Plan::new_2d(g, g, k, opts).expect("plan");
        let t1 = Instant::now();
        let prop = Propagator::new(&plan).expect("propagator");
        let t2 = Instant::now();
        match precision {
            Precision::F32 => drop(prop.propagate_2d(f32_in.view()).expect("run")),
            _ => drop(prop.propagate_2d(f64_in.view()).expect("run")),
        }
        let t3 = Instant::now();
        for (s, d) in steps.iter_mut().zip([t1 - t0, t2 - t1, t3 - t2, t3 - t0]) {
            s.push(d.as_secs_f64() * 1e3);
        }
    }
    let [pl, bu, ru, to] = steps.map(median);
    println!(
        "{n}² {} {} ×{reps}: medians (ms) plan {pl:.2} propagator {bu:.2} propagate {ru:.2} total {to:.2}",
        method.name(),
        precision.name()
    );
}
