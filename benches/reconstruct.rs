//! Criterion group `reconstruct`: phasor-field reconstruction of simulated captures (the capture
//! is simulated once, outside the timed loop; each iteration plans and reconstructs).
//!
//! - `reconstruct/cpu-confocal/64`: 64×64 wall points on a 1 m wall, 1024 bins of 5 mm of
//!   optical path, λ_c = 6 cm, 4 cycles, 41 depths 0.40–0.80 m (target ≤ 0.3 s on 2 cores);
//! - `reconstruct/cpu-nonconfocal/64`: the same scene with one laser spot (target ≤ 2 s);
//! - `reconstruct/cpu-confocal/256`: 256×256 × 2048 bins into 128 depths (target ≤ 10 s,
//!   ≤ 4 GiB): simulated and run only when a command-line filter names `256`, since the capture
//!   alone is 512 MiB.

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nlos_benches::letters::{capture, pulse};
use nlos_core::transient::capture::{Acquisition, Transient};
use nlos_core::transient::reconstruct::{Depths, ReconOptions, ReconstructionPlan, reconstruct};

fn run(t: &Transient, depths: Depths) -> f32 {
    let p = pulse();
    let plan = ReconstructionPlan::new(t, &p, depths, &ReconOptions::default()).unwrap();
    let r = reconstruct(t, &plan, None).unwrap();
    r.intensity[[0, 0, 0]]
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("reconstruct");
    g.sample_size(10).warm_up_time(Duration::from_secs(1));
    let depths = Depths::new(0.40, 0.80, 0.01);
    let conf = capture(64, 1024, Acquisition::Confocal);
    let p = pulse();
    println!(
        "{}",
        ReconstructionPlan::new(&conf, &p, depths, &ReconOptions::default()).unwrap()
    );
    g.bench_function(BenchmarkId::new("cpu-confocal", 64), |b| {
        b.iter(|| run(&conf, depths))
    });
    drop(conf);
    let nc = capture(
        64,
        1024,
        Acquisition::NonConfocal {
            laser: [0.1, 0.0, 0.0],
        },
    );
    g.measurement_time(Duration::from_secs(8));
    g.bench_function(BenchmarkId::new("cpu-nonconfocal", 64), |b| {
        b.iter(|| run(&nc, depths))
    });
    drop(nc);
    if std::env::args().any(|a| a.contains("256")) {
        let big = capture(256, 2048, Acquisition::Confocal);
        let d = Depths::new(0.40, 0.40 + 127.0 * 0.005, 0.005);
        println!(
            "{}",
            ReconstructionPlan::new(&big, &p, d, &ReconOptions::default()).unwrap()
        );
        g.measurement_time(Duration::from_secs(30));
        g.bench_function(BenchmarkId::new("cpu-confocal", 256), |b| {
            b.iter(|| run(&big, d))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
