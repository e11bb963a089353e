//! Criterion group `wdf`: the WDF of an analytic linear chirp (0 → 0.5 cycles/sample, as the tftb
//! peer's `fmlin(n, 0, 0.5)`) at n = 256, 1024, 4096, alias-free (the default) and plain.

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ndarray::Array1;
use nlos_core::wigner::wdf1d::{WdfOptions, wdf};
use nlos_core::{Complex64, Grid1};

fn chirp(n: usize) -> Array1<Complex64> {
    // Instantaneous frequency 0.5 k / n cycles/sample at sample k.
    Array1::from_shape_fn(n, |k| {
        let k = k as f64;
        let phase = std::f64::consts::PI * 0.5 * k * k / n as f64;
        Complex64::new(phase.cos(), phase.sin())
    })
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("wdf");
    g.sample_size(10).warm_up_time(Duration::from_secs(1));
    for n in [256, 1024, 4096] {
        let grid = Grid1::centered(n, 1.0).expect("grid");
        let s = chirp(n);
        g.throughput(Throughput::Elements((n * n) as u64));
        g.measurement_time(Duration::from_secs(if n >= 4096 { 8 } else { 3 }));
        for (name, alias_free) in [("cpu-alias-free", true), ("cpu-plain", false)] {
            let opts = WdfOptions::default().with_alias_free(alias_free);
            g.bench_function(BenchmarkId::new(name, n), |b| {
                b.iter(|| wdf(s.view(), &grid, &opts).expect("wdf"))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
