//! Criterion group `psf` (paper Eq. 16): PSF computations on the paper's 2 m relay wall at 1 cm
//! (201 × 201 samples), λ = 4 cm.
//!
//! - `psf/cpu-single/201`: one PSF of a 201 × 201 window, from scratch (plan, kernel spectrum,
//!   captured wavefront, focusing, `|·|²`); target ≤ 0.2 s on the 2-core machine;
//! - `psf/cpu-plane/201`: one more PSF on a prebuilt [`PsfPlane`] (the reuse case);
//! - `psf/cpu-map-9x9x4/201`: a resolution map of 9 × 9 target positions × 4 depths (one
//!   propagator per depth, FWHM of each); target ≤ 10 s.

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nlos_core::analysis::aperture::Wall;
use nlos_core::analysis::psf::{
    PointTarget, PsfPlane, PsfSetup, ResolutionMapSpec, psf, resolution_map,
};

const N: usize = 201;
const SPACING: f64 = 0.01;
const LAMBDA: f64 = 0.04;

fn setup() -> PsfSetup {
    PsfSetup {
        wall: Wall::full_square(N, SPACING).expect("wall"),
        wavelength_m: LAMBDA,
        window: None,
    }
}

fn bench(c: &mut Criterion) {
    let s = setup();
    let target = PointTarget {
        x_m: 0.3,
        y_m: -0.2,
        z_m: 1.0,
    };
    let mut g = c.benchmark_group("psf");
    g.sample_size(10).warm_up_time(Duration::from_secs(1));
    g.throughput(Throughput::Elements((N * N) as u64));
    g.bench_function(BenchmarkId::new("cpu-single", N), |b| {
        b.iter(|| psf(&s, target).expect("psf"))
    });
    let plane = PsfPlane::new(&s, target.z_m).expect("plane");
    g.bench_function(BenchmarkId::new("cpu-plane", N), |b| {
        b.iter(|| plane.psf(target.x_m, target.y_m).expect("psf"))
    });
    let axis: Vec<f64> = (0..9).map(|i| -0.8 + 0.2 * i as f64).collect();
    let spec = ResolutionMapSpec {
        xs_m: axis.clone(),
        ys_m: axis,
        depths_m: vec![0.5, 1.0, 1.5, 2.0],
    };
    g.throughput(Throughput::Elements(9 * 9 * 4));
    g.measurement_time(Duration::from_secs(20));
    g.bench_function(BenchmarkId::new("cpu-map-9x9x4", N), |b| {
        b.iter(|| resolution_map(&s, &spec).expect("map"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
