//! Criterion group `propagate`: 2D propagation of the diffractio comparison problem (see
//! `nlos_benches::csp`) at n = 128, 256, 512, 1024, per method and precision.
//!
//! - `propagate/cpu-METHOD-PRECISION/n`: plan + kernel spectrum + one propagation, what a single
//!   call of diffractio's `RS` does (it builds its kernel every call);
//! - `propagate_execute/...`: one propagation with a prebuilt [`Propagator`] (the reuse case).
//!
//! The direct sum is `O(n⁴)` (about 1e10 complex products at n = 512): it runs at n = 64 only,
//! as the reference's cost point. `fresnel-tf` runs with the Fresnel kernel (timing only: the
//! paraxial result is not the exact beam).

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ndarray::Array2;
use nlos_benches::csp;
use nlos_core::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator};
use nlos_core::{Complex32, Direction, Grid2, Kernel, KernelKind, Precision, Real};

const SIZES: [usize; 4] = [128, 256, 512, 1024];

fn plan(n: usize, method: PropagationMethod, precision: Precision) -> Plan {
    let g = Grid2::square(n, csp::SPACING).expect("grid");
    // The Fresnel transfer function needs the Fresnel kernel (not exact for this beam: timing only).
    let kind = if method == PropagationMethod::FresnelTf {
        KernelKind::Fresnel
    } else {
        KernelKind::Rs1
    };
    let k = Kernel::new(kind, csp::WAVELENGTH, csp::DISTANCE, Direction::Forward).expect("kernel");
    let opts = PropagationOptions::default()
        .with_method(method)
        .with_precision(precision);
    Plan::new_2d(g, g, k, opts).expect("plan")
}

fn bench(c: &mut Criterion) {
    let cases = [
        (PropagationMethod::Fft, Precision::F64),
        (PropagationMethod::Fft, Precision::F32),
        (PropagationMethod::Asm, Precision::F64),
        (PropagationMethod::Asm, Precision::F32),
        (PropagationMethod::FresnelTf, Precision::F64),
        (PropagationMethod::FresnelTf, Precision::F32),
    ];
    let mut full = c.benchmark_group("propagate");
    full.sample_size(10).warm_up_time(Duration::from_secs(1));
    for n in SIZES {
        let f64_in = csp::field(n, 0.0);
        let f32_in: Array2<Complex32> = f64_in.mapv(f32::from_c64);
        full.throughput(Throughput::Elements((n * n) as u64));
        full.measurement_time(Duration::from_secs(if n >= 1024 { 6 } else { 3 }));
        for (method, precision) in cases {
            let id = BenchmarkId::new(format!("cpu-{}-{}", method.name(), precision.name()), n);
            full.bench_function(id, |b| match precision {
                Precision::F64 => b.iter(|| {
                    let p = plan(n, method, precision);
                    Propagator::new(&p)
                        .expect("propagator")
                        .propagate_2d(f64_in.view())
                }),
                Precision::F32 => b.iter(|| {
                    let p = plan(n, method, precision);
                    Propagator::new(&p)
                        .expect("propagator")
                        .propagate_2d(f32_in.view())
                }),
            });
        }
    }
    let n = 64;
    let f = csp::field(n, 0.0);
    full.throughput(Throughput::Elements((n * n) as u64));
    full.bench_function(BenchmarkId::new("cpu-direct-f64", n), |b| {
        let p = plan(n, PropagationMethod::Direct, Precision::F64);
        let prop = Propagator::new(&p).expect("propagator");
        b.iter(|| prop.propagate_2d(f.view()))
    });
    full.finish();

    let mut exec = c.benchmark_group("propagate_execute");
    exec.sample_size(10).warm_up_time(Duration::from_secs(1));
    for n in SIZES {
        let f64_in = csp::field(n, 0.0);
        let f32_in: Array2<Complex32> = f64_in.mapv(f32::from_c64);
        exec.throughput(Throughput::Elements((n * n) as u64));
        exec.measurement_time(Duration::from_secs(if n >= 1024 { 5 } else { 2 }));
        for (method, precision) in cases {
            let id = BenchmarkId::new(format!("cpu-{}-{}", method.name(), precision.name()), n);
            let prop = Propagator::new(&plan(n, method, precision)).expect("propagator");
            // Data of the plan's precision: the no-copy path.
            match precision {
                Precision::F64 => {
                    exec.bench_function(id, |b| b.iter(|| prop.propagate_2d(f64_in.view())));
                }
                Precision::F32 => {
                    exec.bench_function(id, |b| b.iter(|| prop.propagate_2d(f32_in.view())));
                }
            }
        }
    }
    exec.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
