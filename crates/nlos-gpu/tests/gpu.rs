//! GPU against CPU: the same plans on the GPU (complex f32) and on the CPU in f64, on seeded
//! random fields. Runs on any adapter wgpu finds (Mesa's lavapipe in CI).
//!
//! Its own harness (`harness = false`, [`nlos_gpu::harness`]): where no adapter is found every
//! test is reported as ignored ("skipped: no adapter"), never as passed; with
//! `NLOS_GPU_REQUIRED=1` they fail instead.

use std::process::ExitCode;

use ndarray::{Array1, Array2};
use nlos_core::math::rng::SplitMix64;
use nlos_core::metrics::rel_l2;
use nlos_core::{
    Complex32, Complex64, Direction, Grid1, Grid2, Kernel, KernelKind, NlosError, Plan, Precision,
    PropagationMethod, PropagationOptions, Propagator,
};
use nlos_gpu::{Gpu, GpuError, GpuPropagator};

/// The bound: relative L2 of the GPU's f32 result against the CPU's f64 result.
const GPU_VS_CPU_F64_REL_L2: f64 = 1e-5;

/// Sizes the issue names (n, and n × n in 2D); lavapipe is a CPU emulation, so ≤ 512.
const SIZES: [usize; 6] = [1, 3, 64, 100, 257, 512];

const TESTS: [(&str, nlos_gpu::harness::Test); 9] = [
    (
        "extreme_amplitudes_are_scaled_into_the_f32_range",
        extreme_amplitudes_are_scaled_into_the_f32_range,
    ),
    (
        "timestamps_time_the_passes_on_the_device",
        timestamps_time_the_passes_on_the_device,
    ),
    (
        "both_fft_paths_match_the_cpu_f64",
        both_fft_paths_match_the_cpu_f64,
    ),
    (
        "propagation_2d_matches_the_cpu_f64",
        propagation_2d_matches_the_cpu_f64,
    ),
    (
        "propagation_1d_matches_the_cpu_f64",
        propagation_1d_matches_the_cpu_f64,
    ),
    (
        "spectral_methods_and_offset_windows",
        spectral_methods_and_offset_windows,
    ),
    (
        "a_propagator_is_reused_across_fields",
        a_propagator_is_reused_across_fields,
    ),
    (
        "unsupported_plans_are_clear_errors",
        unsupported_plans_are_clear_errors,
    ),
    ("bad_fields_are_clear_errors", bad_fields_are_clear_errors),
];

fn main() -> ExitCode {
    nlos_gpu::harness::run(&TESTS)
}

// ---- The problems.

/// λ = 4 cm, Δ = 1 cm (the paper's wall sampling), z = 0.5 m.
const LAMBDA: f64 = 0.04;
const SPACING: f64 = 0.01;
const Z: f64 = 0.5;

fn options(method: PropagationMethod, precision: Precision) -> PropagationOptions {
    PropagationOptions::default()
        .with_method(method)
        .with_precision(precision)
}

/// The square-grid fft plan of `kernel` on `g` in `precision`.
fn fft_plan(g: Grid2, kernel: Kernel, precision: Precision) -> Plan {
    Plan::new_2d(g, g, kernel, options(PropagationMethod::Fft, precision)).unwrap()
}

fn field2(rng: &mut SplitMix64, ny: usize, nx: usize) -> Array2<Complex64> {
    Array2::from_shape_fn((ny, nx), |_| {
        Complex64::new(rng.signed_unit(), rng.signed_unit())
    })
}

fn to_c32(a: &Array2<Complex64>) -> Array2<Complex32> {
    a.mapv(|c| Complex32::new(c.re as f32, c.im as f32))
}

/// The GPU (plan of precision f32) and the CPU in f64 (the same plan in f64) on `input`; the
/// relative L2 error of the GPU's result. The CPU runs the f32-rounded input, so that the
/// comparison measures the propagation, not the input's rounding. FFT lines up to `max_line`
/// run in workgroup memory, longer ones by global-memory stages.
fn compare_2d_lines(
    gpu: &Gpu,
    (input, output): (Grid2, Grid2),
    kernel: Kernel,
    method: PropagationMethod,
    field: &Array2<Complex64>,
    max_line: usize,
) -> f64 {
    let f32_field = to_c32(field);
    let plan32 = Plan::new_2d(input, output, kernel, options(method, Precision::F32)).unwrap();
    let plan64 = Plan::new_2d(input, output, kernel, options(method, Precision::F64)).unwrap();
    let got = GpuPropagator::with_max_line(gpu, &plan32, max_line)
        .unwrap()
        .propagate_2d(f32_field.view())
        .unwrap();
    let want = Propagator::new(&plan64)
        .unwrap()
        .propagate_2d(
            f32_field
                .mapv(|c| Complex64::new(c.re.into(), c.im.into()))
                .view(),
        )
        .unwrap();
    assert_eq!(got.dim(), want.dim());
    rel_l2(got.iter(), want.iter())
}

/// [`compare_2d_lines`] with the adapter's choice of FFT passes.
fn compare_2d(
    gpu: &Gpu,
    input: Grid2,
    output: Grid2,
    kernel: Kernel,
    method: PropagationMethod,
    field: &Array2<Complex64>,
) -> f64 {
    compare_2d_lines(
        gpu,
        (input, output),
        kernel,
        method,
        field,
        gpu.fft_line_limit(),
    )
}

/// Both FFT paths whatever the adapter's choice: every line in workgroup memory (2048), every
/// line by global-memory stages (1), and a mix (rows of 540 by stages, columns of 200 in
/// workgroup memory).
fn both_fft_paths_match_the_cpu_f64(gpu: &Gpu) {
    let mut rng = SplitMix64::new(13);
    for (ny, nx, max_line) in [
        (3, 3, 2048),
        (64, 64, 2048),
        (100, 257, 2048),
        (3, 3, 1),
        (64, 64, 1),
        (100, 257, 1),
        (257, 100, 1),
        (100, 257, 300),
    ] {
        let (gy, gx) = (
            Grid1::centered(ny, SPACING).unwrap(),
            Grid1::centered(nx, SPACING).unwrap(),
        );
        let g = Grid2::new(gx, gy);
        let field = field2(&mut rng, ny, nx);
        for dir in [Direction::Forward, Direction::Backward] {
            let kernel = Kernel::new(KernelKind::Rsd, LAMBDA, Z, dir).unwrap();
            let err = compare_2d_lines(
                gpu,
                (g, g),
                kernel,
                PropagationMethod::Fft,
                &field,
                max_line,
            );
            eprintln!("{ny} x {nx}, lines > {max_line} by stages, {dir:?}: rel L2 {err:.2e}");
            assert!(err <= GPU_VS_CPU_F64_REL_L2, "{ny} x {nx} {dir:?}: {err:e}");
        }
    }
}

/// f64 data of amplitude 1e-300 … 1e300 on the GPU: scaled by a power of two into the f32 range
/// as on the CPU's f32 path, so the result is the CPU f64 result to f32 round-off (not zeros or
/// infinities).
fn extreme_amplitudes_are_scaled_into_the_f32_range(gpu: &Gpu) {
    let g = Grid2::square(32, SPACING).unwrap();
    let kernel = Kernel::new(KernelKind::Rsd, LAMBDA, Z, Direction::Forward).unwrap();
    let p32 = fft_plan(g, kernel, Precision::F32);
    let p64 = fft_plan(g, kernel, Precision::F64);
    let (dev, cpu) = (
        GpuPropagator::new(gpu, &p32).unwrap(),
        Propagator::new(&p64).unwrap(),
    );
    let mut rng = SplitMix64::new(17);
    let base = field2(&mut rng, 32, 32);
    for amp in [1e-300, 1e-40, 1e38, 1e300] {
        let f = base.mapv(|c| c * amp);
        let got = dev.propagate_2d(f.view()).unwrap();
        let want = cpu.propagate_2d(f.view()).unwrap();
        // At unit scale: the squares of 1e-300 underflow in the metric itself.
        let unit = |a: &Array2<Complex64>| a.mapv(|c| c / amp);
        let err = rel_l2(unit(&got).iter(), unit(&want).iter());
        eprintln!("GPU, amplitude {amp:e}: rel L2 {err:.2e} against the CPU in f64");
        assert!(err <= GPU_VS_CPU_F64_REL_L2, "{amp:e}: {err:e}");
    }
}

/// Where the device has timestamp queries, the device time of a resident propagation is
/// positive and within the wall-clock time of the call that measured it (a wrong timestamp
/// period or a reversed pair of queries would fail one or the other).
fn timestamps_time_the_passes_on_the_device(gpu: &Gpu) {
    let g = Grid2::square(256, SPACING).unwrap();
    let kernel = Kernel::new(KernelKind::Rsd, LAMBDA, Z, Direction::Forward).unwrap();
    let plan = fft_plan(g, kernel, Precision::F32);
    let prop = GpuPropagator::new(gpu, &plan).unwrap();
    let t = std::time::Instant::now();
    let timed = prop.execute_resident_timed().unwrap();
    let wall = t.elapsed();
    match timed {
        None => {
            assert!(!gpu.has_timestamps());
            eprintln!(
                "no timestamp queries on {}: nothing to check",
                gpu.adapter()
            );
        }
        Some(d) => {
            eprintln!("256² propagation: device time {d:?}, wall-clock time of the call {wall:?}");
            assert!(
                d > std::time::Duration::ZERO && d <= wall,
                "{d:?} vs {wall:?}"
            );
        }
    }
}

fn kernels() -> Vec<(KernelKind, Direction)> {
    let mut k = Vec::new();
    for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
        for dir in [Direction::Forward, Direction::Backward] {
            k.push((kind, dir));
        }
    }
    k
}

fn propagation_2d_matches_the_cpu_f64(gpu: &Gpu) {
    let mut rng = SplitMix64::new(11);
    let mut worst = 0.0f64;
    for n in SIZES {
        let g = Grid2::square(n, SPACING).unwrap();
        let field = field2(&mut rng, n, n);
        for (kind, dir) in kernels() {
            let kernel = Kernel::new(kind, LAMBDA, Z, dir).unwrap();
            let err = compare_2d(gpu, g, g, kernel, PropagationMethod::Fft, &field);
            eprintln!("2D n = {n:>3} {kind:?} {dir:?}: rel L2 {err:.2e}");
            assert!(
                err <= GPU_VS_CPU_F64_REL_L2,
                "n {n} {kind:?} {dir:?}: {err:e}"
            );
            worst = worst.max(err);
        }
    }
    eprintln!("2D worst rel L2 {worst:.2e}");
}

fn propagation_1d_matches_the_cpu_f64(gpu: &Gpu) {
    let mut rng = SplitMix64::new(12);
    for n in SIZES {
        let g = Grid1::centered(n, SPACING).unwrap();
        let field: Array1<Complex64> =
            Array1::from_shape_fn(n, |_| Complex64::new(rng.signed_unit(), rng.signed_unit()));
        let f32_field = field.mapv(|c| Complex32::new(c.re as f32, c.im as f32));
        for (kind, dir) in kernels() {
            let kernel = Kernel::new(kind, LAMBDA, Z, dir).unwrap();
            let p32 = Plan::new_1d(
                g,
                g,
                kernel,
                options(PropagationMethod::Fft, Precision::F32),
            )
            .unwrap();
            let p64 = Plan::new_1d(
                g,
                g,
                kernel,
                options(PropagationMethod::Fft, Precision::F64),
            )
            .unwrap();
            let got = GpuPropagator::new(gpu, &p32)
                .unwrap()
                .propagate_1d(f32_field.view())
                .unwrap();
            let want = Propagator::new(&p64)
                .unwrap()
                .propagate_1d(
                    f32_field
                        .mapv(|c| Complex64::new(c.re.into(), c.im.into()))
                        .view(),
                )
                .unwrap();
            let err = rel_l2(got.iter(), want.iter());
            eprintln!("1D n = {n:>3} {kind:?} {dir:?}: rel L2 {err:.2e}");
            assert!(
                err <= GPU_VS_CPU_F64_REL_L2,
                "n {n} {kind:?} {dir:?}: {err:e}"
            );
        }
    }
}

fn spectral_methods_and_offset_windows(gpu: &Gpu) {
    let mut rng = SplitMix64::new(13);
    let input = Grid2::square(100, SPACING).unwrap();
    // A non-square output window off the axis: checks the crop offsets and orientation.
    let output = Grid2::new(
        Grid1::new(37, SPACING, 0.23).unwrap(),
        Grid1::new(64, SPACING, -0.4).unwrap(),
    );
    let field = field2(&mut rng, 100, 100);
    let rsd = Kernel::new(KernelKind::Rsd, LAMBDA, Z, Direction::Forward).unwrap();
    let fresnel = Kernel::new(KernelKind::Fresnel, LAMBDA, Z, Direction::Forward).unwrap();
    for (kernel, method) in [
        (rsd, PropagationMethod::Fft),
        (rsd, PropagationMethod::Asm),
        (fresnel, PropagationMethod::FresnelTf),
    ] {
        for out in [input, output] {
            let err = compare_2d(gpu, input, out, kernel, method, &field);
            eprintln!("{method:?} output {:?}: rel L2 {err:.2e}", out.shape());
            assert!(err <= GPU_VS_CPU_F64_REL_L2, "{method:?}: {err:e}");
        }
    }
}

fn a_propagator_is_reused_across_fields(gpu: &Gpu) {
    let mut rng = SplitMix64::new(14);
    let g = Grid2::square(64, SPACING).unwrap();
    let kernel = Kernel::new(KernelKind::Rsd, LAMBDA, Z, Direction::Forward).unwrap();
    let plan = fft_plan(g, kernel, Precision::F32);
    let prop = GpuPropagator::new(gpu, &plan).unwrap();
    let (a, b) = (
        to_c32(&field2(&mut rng, 64, 64)),
        to_c32(&field2(&mut rng, 64, 64)),
    );
    let first = prop.propagate_2d(a.view()).unwrap();
    let other = prop.propagate_2d(b.view()).unwrap();
    let again = prop.propagate_2d(a.view()).unwrap();
    // Deterministic: the same field gives the same bits; another field another result.
    assert_eq!(first, again);
    assert!(rel_l2(first.iter(), other.iter()) > 0.1);
    // Linear: a + b propagates to the sum of the results (f32 round-off only).
    let sum = prop.propagate_2d((&a + &b).view()).unwrap();
    let err = rel_l2(sum.iter(), (&first + &other).iter());
    assert!(err <= GPU_VS_CPU_F64_REL_L2, "{err:e}");
}

fn unsupported_plans_are_clear_errors(gpu: &Gpu) {
    let g = Grid2::square(8, SPACING).unwrap();
    let kernel = Kernel::new(KernelKind::Rsd, LAMBDA, Z, Direction::Forward).unwrap();
    let f64_plan = fft_plan(g, kernel, Precision::F64);
    let err = GpuPropagator::new(gpu, &f64_plan).unwrap_err();
    assert!(matches!(err, GpuError::Unsupported { .. }), "{err:?}");
    assert!(err.to_string().contains("f32"), "{err}");
    let direct = Plan::new_2d(
        g,
        g,
        kernel,
        options(PropagationMethod::Direct, Precision::F32),
    )
    .unwrap();
    let err = GpuPropagator::new(gpu, &direct).unwrap_err();
    assert!(err.to_string().contains("direct"), "{err}");
}

fn bad_fields_are_clear_errors(gpu: &Gpu) {
    let g = Grid2::square(8, SPACING).unwrap();
    let kernel = Kernel::new(KernelKind::Rsd, LAMBDA, Z, Direction::Forward).unwrap();
    let plan = fft_plan(g, kernel, Precision::F32);
    let prop = GpuPropagator::new(gpu, &plan).unwrap();
    let wrong = Array2::<Complex32>::zeros((8, 7));
    let err = prop.propagate_2d(wrong.view()).unwrap_err();
    assert!(
        matches!(err, GpuError::Core(NlosError::ShapeMismatch { .. })),
        "{err:?}"
    );
    // NaN input: the CPU propagator's error, word for word.
    let cpu = Propagator::new(&plan).unwrap();
    let mut nan = Array2::<Complex32>::zeros((8, 8));
    nan[[3, 4]] = Complex32::new(f32::NAN, 0.0);
    assert_eq!(
        prop.propagate_2d(nan.view()).unwrap_err(),
        GpuError::Core(cpu.propagate_2d(nan.view()).unwrap_err())
    );
    // f64 data beyond the f32 range is scaled into it, as on the CPU (no error): the two agree.
    let mut big = Array2::<Complex64>::zeros((8, 8));
    big[[0, 0]] = Complex64::new(1e300, 0.0);
    let (g, c) = (
        prop.propagate_2d(big.view()).unwrap(),
        cpu.propagate_2d(big.view()).unwrap(),
    );
    let err = rel_l2(g.mapv(|v| v / 1e300).iter(), c.mapv(|v| v / 1e300).iter());
    assert!(err <= GPU_VS_CPU_F64_REL_L2, "{err:e}");
    // A 1D call on a 2D plan.
    let line = Array1::<Complex32>::zeros(8);
    assert!(matches!(
        prop.propagate_1d(line.view()).unwrap_err(),
        GpuError::Core(NlosError::DimensionMismatch { .. })
    ));
}
