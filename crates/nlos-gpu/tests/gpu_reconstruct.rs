//! The fast confocal reconstruction on the GPU against the CPU's: the same plans on synthetic
//! point captures (the real capture runs through the CLI, `crates/nlos-cli/tests/gpu_cli.rs`).
//! Its own harness, as `gpu.rs`: "skipped: no adapter" (ignored) without an adapter, a failure
//! with `NLOS_GPU_REQUIRED=1`.

use std::process::ExitCode;
use std::sync::Mutex;

use nlos_core::metrics::rel_l2;
use nlos_core::transient::capture::{Acquisition, SimOptions, Transient};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    CpuReconstructor, Depths, ReconMethod, ReconOptions, Reconstruct, Reconstruction,
    ReconstructionPlan,
};
use nlos_core::{Grid1, Grid2, NlosError};
use nlos_gpu::{Gpu, GpuError, GpuReconstructor};
use nlos_tests::captures::{argmax3, field_rel_l2, point_capture};

/// The bound: relative L2 of the GPU's volume against the CPU's.
const GPU_VS_CPU_REL_L2: f64 = 1e-4;

const TESTS: [(&str, nlos_gpu::harness::Test); 5] = [
    (
        "confocal_volume_matches_the_cpu",
        confocal_volume_matches_the_cpu,
    ),
    ("offset_windows_and_odd_grids", offset_windows_and_odd_grids),
    (
        "chunked_runs_give_the_same_volume",
        chunked_runs_give_the_same_volume,
    ),
    (
        "a_reconstructor_is_reused_across_captures",
        a_reconstructor_is_reused_across_captures,
    ),
    (
        "unsupported_plans_and_captures_are_clear_errors",
        unsupported_plans_and_captures_are_clear_errors,
    ),
];

fn main() -> ExitCode {
    nlos_gpu::harness::run(&TESTS)
}

/// A confocal capture of point scatterers `(ix, iy, z)` on an `n × n` wall of 2 cm spacing,
/// 512 bins of 5 mm, counts times `scale`.
fn capture(n: usize, points: &[(usize, usize, f64)], scale: f32) -> Transient {
    let g = Grid2::square(n, 0.02).unwrap();
    let opts = SimOptions::new(512, 0.005);
    point_capture(g, points, Acquisition::Confocal, &opts, scale)
}

fn plan(t: &Transient, output: Option<Grid2>, keep_field: bool) -> ReconstructionPlan {
    let opts = ReconOptions::default()
        .with_method(ReconMethod::ConfocalFast)
        .with_output(output)
        .with_keep_field(keep_field);
    let pulse = Pulse::new(0.06, 4.0).unwrap();
    ReconstructionPlan::new(t, &pulse, Depths::new(0.3, 0.7, 0.02), &opts).unwrap()
}

fn volume_error(a: &Reconstruction, b: &Reconstruction) -> f64 {
    rel_l2(
        a.intensity.mapv(f64::from).view(),
        b.intensity.mapv(f64::from).view(),
    )
}

/// The GPU's reconstruction of `t` under `plan` against the CPU's: the relative L2 of the
/// intensity (and of the field when kept); the peak voxels must agree.
fn compare(gpu: &Gpu, t: &Transient, plan: &ReconstructionPlan, label: &str) -> f64 {
    let cpu = CpuReconstructor::new(plan.clone())
        .reconstruct(t, None)
        .unwrap();
    let dev = GpuReconstructor::new(gpu, plan).unwrap();
    let got = dev.reconstruct(t, None).unwrap();
    let err = volume_error(&got, &cpu);
    let field_err = match (&got.field, &cpu.field) {
        (Some(a), Some(b)) => field_rel_l2(a, b),
        (None, None) => 0.0,
        _ => panic!("{label}: the field is kept by one backend only"),
    };
    println!(
        "{label}: GPU vs CPU intensity rel L2 {err:.3e}, field {field_err:.3e} (bound \
         {GPU_VS_CPU_REL_L2:e}); padded {:?}, {} frequencies, {} depths, depth chunk {}, capture \
         chunk {} points; peak {:?}",
        plan.padded(),
        plan.band().len(),
        plan.depths().len(),
        dev.depth_chunk(),
        dev.capture_chunk(),
        argmax3(&cpu.intensity)
    );
    assert!(err <= GPU_VS_CPU_REL_L2, "{label}: {err}");
    assert!(field_err <= GPU_VS_CPU_REL_L2, "{label}: field {field_err}");
    assert_eq!(
        argmax3(&got.intensity),
        argmax3(&cpu.intensity),
        "{label}: peak voxel"
    );
    err
}

fn confocal_volume_matches_the_cpu(gpu: &Gpu) {
    // Counts far above 1 exercise the power-of-two input scale.
    let t = capture(24, &[(7, 15, 0.42), (17, 6, 0.58)], 3.0e6);
    compare(gpu, &t, &plan(&t, None, true), "24 x 24 wall, field kept");
    let t = capture(24, &[(12, 12, 0.5)], 1.0e-3);
    compare(
        gpu,
        &t,
        &plan(&t, None, false),
        "24 x 24 wall, small counts",
    );
}

fn offset_windows_and_odd_grids(gpu: &Gpu) {
    // An output window shifted off the wall (the shift phase of the transfer function) and
    // walls whose padded lengths take radices 3 and 5.
    let t = capture(20, &[(6, 13, 0.45)], 1.0);
    let window = Grid2::new(
        Grid1::new(15, 0.02, 0.05).unwrap(),
        Grid1::new(11, 0.02, -0.03).unwrap(),
    );
    compare(
        gpu,
        &t,
        &plan(&t, Some(window), true),
        "20 x 20 wall, offset 15 x 11 window",
    );
    for n in [15, 27] {
        let t = capture(n, &[(n / 3, n / 2, 0.5)], 1.0);
        let p = plan(&t, None, false);
        compare(gpu, &t, &p, &format!("{n} x {n} wall"));
    }
}

fn chunked_runs_give_the_same_volume(gpu: &Gpu) {
    let t = capture(24, &[(7, 15, 0.42), (17, 6, 0.58)], 1.0);
    let p = plan(&t, None, false);
    let whole = GpuReconstructor::new(gpu, &p).unwrap();
    // 37 series of 512 bins per capture chunk; 75 776 bytes hold four 48 x 48 depth planes, and
    // four frequencies per group (24 kept: six groups).
    let chunked = GpuReconstructor::with_chunk_limit(gpu, &p, 37 * 512 * 4).unwrap();
    assert_eq!(chunked.capture_chunk(), 37);
    assert_eq!(chunked.frequency_group(), 4);
    assert_eq!(whole.frequency_group(), p.band().len());
    assert!(chunked.depth_chunk() < whole.depth_chunk());
    let done = Mutex::new(Vec::new());
    let progress = |d: usize, n: usize| done.lock().unwrap().push((d, n));
    let a = whole.reconstruct(&t, None).unwrap();
    let b = chunked.reconstruct(&t, Some(&progress)).unwrap();
    let err = volume_error(&b, &a);
    println!(
        "chunked ({} points, {} depths, {} frequencies per chunk) vs whole ({} points, {} depths): \
         rel L2 {err:.3e}",
        chunked.capture_chunk(),
        chunked.depth_chunk(),
        chunked.frequency_group(),
        whole.capture_chunk(),
        whole.depth_chunk()
    );
    // The same operations per element in either split.
    assert!(err <= 1e-7, "{err}");
    // Both FFT paths, whatever the adapter's choice: global-memory stages, workgroup memory.
    let cpu = CpuReconstructor::new(p.clone())
        .reconstruct(&t, None)
        .unwrap();
    for max_line in [1, 2048] {
        let dev = GpuReconstructor::with_max_line(gpu, &p, max_line).unwrap();
        let c = dev.reconstruct(&t, None).unwrap();
        let err = volume_error(&c, &cpu);
        println!("FFT lines up to {max_line} in workgroup memory: GPU vs CPU rel L2 {err:.3e}");
        assert!(err <= GPU_VS_CPU_REL_L2, "{err}");
        assert_eq!(argmax3(&c.intensity), argmax3(&cpu.intensity));
    }
    let nz = p.depths().len();
    assert_eq!(
        *done.lock().unwrap(),
        (1..=nz).map(|d| (d, nz)).collect::<Vec<_>>()
    );
}

fn a_reconstructor_is_reused_across_captures(gpu: &Gpu) {
    let a = capture(16, &[(4, 11, 0.4)], 1.0);
    let b = capture(16, &[(12, 3, 0.6)], 50.0);
    let p = plan(&a, None, false);
    let dev = GpuReconstructor::new(gpu, &p).unwrap();
    for (t, label) in [(&a, "first"), (&b, "second"), (&a, "first again")] {
        let cpu = CpuReconstructor::new(p.clone())
            .reconstruct(t, None)
            .unwrap();
        let got = dev.reconstruct(t, None).unwrap();
        let err = volume_error(&got, &cpu);
        println!("reused reconstructor, {label} capture: rel L2 {err:.3e}");
        assert!(err <= GPU_VS_CPU_REL_L2, "{label}: {err}");
        assert_eq!(argmax3(&got.intensity), argmax3(&cpu.intensity), "{label}");
    }
}

fn unsupported_plans_and_captures_are_clear_errors(gpu: &Gpu) {
    let t = capture(8, &[(3, 4, 0.5)], 1.0);
    let pulse = Pulse::new(0.06, 4.0).unwrap();
    let exact = ReconstructionPlan::new(
        &t,
        &pulse,
        Depths::new(0.3, 0.7, 0.02),
        &ReconOptions::default().with_method(ReconMethod::ConfocalExact),
    )
    .unwrap();
    let e = GpuReconstructor::new(gpu, &exact).unwrap_err();
    assert!(matches!(e, GpuError::Unsupported { .. }), "{e}");
    assert!(e.to_string().contains("CPU"), "{e}");
    let p = plan(&t, None, false);
    let dev = GpuReconstructor::new(gpu, &p).unwrap();
    let other = capture(9, &[(3, 4, 0.5)], 1.0);
    let e = dev.reconstruct(&other, None).unwrap_err();
    assert!(
        matches!(e, GpuError::Core(NlosError::ShapeMismatch { .. })),
        "{e}"
    );
}
