//! Criterion groups that put the CPU and the GPU side by side on one RSD plane: the 2D FFT
//! convolution (method fft, RSD kernel, λ = 4 cm, Δ = 1 cm, z = 1 m), complex f32 on both, n × n
//! for n = 256, 512, 1024, 2048.
//!
//! - `rsd_plane/{cpu,gpu}/n`: one propagation with a prebuilt propagator, end to end (the GPU's
//!   upload of the field and download of the result included);
//! - `rsd_plane_execute/{cpu,gpu}/n`: the GPU with the field resident (no transfers), against
//!   the CPU's same prebuilt call.
//!
//! - `rsd_plane_device/gpu/n`: the GPU's own time for the resident propagation, from timestamp
//!   queries written at the start and end of its compute pass (where the adapter has them;
//!   left out otherwise): what the device spends, without submission and wait;
//! - `reconstruct_confocal/{cpu,gpu}/n`: the fast confocal reconstruction of the `reconstruct`
//!   group's letters scene with a prebuilt plan and backend (`CpuReconstructor`,
//!   `GpuReconstructor`), end to end from the capture in host memory to the volume in host
//!   memory: n = 64 (1024 bins, 41 depths); n = 256 (2048 bins, 128 depths, a 512 MiB capture)
//!   only when a command-line filter names `256`.
//!
//! The GPU is timed with `iter_custom` around a submission and a blocking device poll. Without
//! an adapter the GPU entries are left out (said on stderr). On lavapipe (a CPU emulation) only
//! the CPU entries mean anything for speed; 2048² needs 32 MiB per buffer, within its 128 MiB
//! binding limit.

use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ndarray::Array2;
use nlos_benches::letters::{capture, pulse};
use nlos_core::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator};
use nlos_core::transient::capture::Acquisition;
use nlos_core::transient::reconstruct::{
    CpuReconstructor, Depths, ReconMethod, ReconOptions, Reconstruct, ReconstructionPlan,
};
use nlos_core::{Complex32, Direction, Grid2, Kernel, KernelKind, Precision};
use nlos_gpu::{Gpu, GpuPropagator, GpuReconstructor};

const SIZES: [usize; 4] = [256, 512, 1024, 2048];

fn plan(n: usize) -> Plan {
    let g = Grid2::square(n, 0.01).expect("grid");
    let k = Kernel::new(KernelKind::Rsd, 0.04, 1.0, Direction::Forward).expect("kernel");
    let opts = PropagationOptions::default()
        .with_method(PropagationMethod::Fft)
        .with_precision(Precision::F32);
    Plan::new_2d(g, g, k, opts).expect("plan")
}

fn field(n: usize) -> Array2<Complex32> {
    Array2::from_shape_fn((n, n), |(i, j)| {
        let (x, y) = (i as f32 / n as f32 - 0.5, j as f32 / n as f32 - 0.5);
        Complex32::new((-(x * x + y * y) * 40.0).exp(), 0.0)
    })
}

/// The CPU and the GPU on the fast confocal reconstruction.
fn bench_reconstruct(c: &mut Criterion, gpu: Option<&Gpu>) {
    let mut g = c.benchmark_group("reconstruct_confocal");
    g.sample_size(10).warm_up_time(Duration::from_secs(1));
    let mut cases = vec![(64, 1024, Depths::new(0.40, 0.80, 0.01))];
    if std::env::args().any(|a| a.contains("256")) {
        cases.push((256, 2048, Depths::new(0.40, 0.40 + 127.0 * 0.005, 0.005)));
    }
    for (n, nt, depths) in cases {
        let t = capture(n, nt, Acquisition::Confocal);
        let opts = ReconOptions::default().with_method(ReconMethod::ConfocalFast);
        let plan = ReconstructionPlan::new(&t, &pulse(), depths, &opts).expect("plan");
        println!("{plan}");
        g.measurement_time(Duration::from_secs(if n >= 256 { 30 } else { 5 }));
        let cpu = CpuReconstructor::new(plan.clone());
        g.bench_function(BenchmarkId::new("cpu", n), |b| {
            b.iter(|| cpu.reconstruct(&t, None).expect("cpu"))
        });
        let Some(gpu) = gpu else { continue };
        match GpuReconstructor::new(gpu, &plan) {
            Ok(gr) => {
                g.bench_function(BenchmarkId::new("gpu", n), |b| {
                    b.iter(|| gr.reconstruct(&t, None).expect("gpu"))
                });
            }
            Err(e) => eprintln!("reconstruct_confocal/gpu/{n} left out: {e}"),
        }
    }
    g.finish();
}

fn bench(c: &mut Criterion) {
    let gpu = match Gpu::new() {
        Ok(g) => {
            eprintln!("GPU: {}", g.adapter());
            Some(g)
        }
        Err(e) => {
            eprintln!("no GPU adapter, CPU entries only: {e}");
            None
        }
    };
    for (group, resident) in [("rsd_plane", false), ("rsd_plane_execute", true)] {
        let mut g = c.benchmark_group(group);
        g.sample_size(10).warm_up_time(Duration::from_secs(1));
        for n in SIZES {
            let p = plan(n);
            let f = field(n);
            g.throughput(Throughput::Elements((n * n) as u64));
            g.measurement_time(Duration::from_secs(if n >= 1024 { 6 } else { 3 }));
            let cpu = Propagator::new(&p).expect("cpu propagator");
            g.bench_function(BenchmarkId::new("cpu", n), |b| {
                b.iter(|| cpu.propagate_2d(f.view()).expect("cpu"))
            });
            let Some(gpu) = &gpu else { continue };
            let gp = match GpuPropagator::new(gpu, &p) {
                Ok(gp) => gp,
                Err(e) => {
                    eprintln!("{group}/gpu/{n} left out: {e}");
                    continue;
                }
            };
            // Upload once, so that the resident case runs on the field.
            gp.propagate_2d(f.view()).expect("gpu");
            g.bench_function(BenchmarkId::new("gpu", n), |b| {
                b.iter_custom(|iters| {
                    let t = Instant::now();
                    for _ in 0..iters {
                        if resident {
                            gp.execute_resident().expect("gpu");
                        } else {
                            gp.propagate_2d(f.view()).expect("gpu");
                        }
                    }
                    t.elapsed()
                })
            });
        }
        g.finish();
    }
    if let Some(gpu) = gpu.as_ref().filter(|g| g.has_timestamps()) {
        let mut g = c.benchmark_group("rsd_plane_device");
        g.sample_size(10).warm_up_time(Duration::from_secs(1));
        for n in SIZES {
            let p = plan(n);
            let Ok(gp) = GpuPropagator::new(gpu, &p) else {
                continue;
            };
            gp.propagate_2d(field(n).view()).expect("gpu");
            g.throughput(Throughput::Elements((n * n) as u64));
            g.bench_function(BenchmarkId::new("gpu", n), |b| {
                b.iter_custom(|iters| {
                    (0..iters)
                        .map(|_| {
                            gp.execute_resident_timed()
                                .expect("gpu")
                                .unwrap_or_default()
                        })
                        .sum()
                })
            });
        }
        g.finish();
    } else if gpu.is_some() {
        eprintln!("rsd_plane_device left out: the adapter has no timestamp queries");
    }
    bench_reconstruct(c, gpu.as_ref());
}

criterion_group!(benches, bench);
criterion_main!(benches);
