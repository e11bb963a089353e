//! The f32 path: phases are reduced in f64 before the cast, so at kr = 1.8e6 the f32 kernel and
//! the f32 propagation keep their phase to 1e-4 rad (the bound; naive f32 gives 0.3 rad).

use std::f64::consts::TAU;

use ndarray::Array1;
use nlos_core::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator};
use nlos_core::{Direction, Grid1, Kernel, KernelKind, NlosError, Precision, Real};
use nlos_tests::Rng;
use num_complex::{Complex32, Complex64};

/// The bound for the f32 phase error at kr = 1.8e6 (a fixed requirement; naive f32 gives
/// 0.2–0.3 rad). The tight bounds beside it are the measured ones below.
const F32_PHASE_RAD: f64 = 1e-4;
/// f32 kernel samples (the f64-reduced value cast to f32): measured 4.2e-8 rad, bound 24×.
const F32_KERNEL_PHASE_RAD: f64 = 1e-6;
/// `Propagator<f32>` (FFT convolution in f32) against `Propagator<f64>` on the same input, where
/// |U| > 0.1 of its peak: measured 3.1e-7 rad, bound 32×.
const F32_PROPAGATION_PHASE_RAD: f64 = 1e-5;
// The tight bounds imply the issue's.
const _: () =
    assert!(F32_KERNEL_PHASE_RAD <= F32_PHASE_RAD && F32_PROPAGATION_PHASE_RAD <= F32_PHASE_RAD);

const LAMBDA: f64 = 0.5e-6;

/// Distance with k·r = 1.8e6.
fn r_for_kr() -> f64 {
    1.8e6 / (TAU / LAMBDA)
}

fn phase_diff(a: Complex64, b: Complex64) -> f64 {
    (a * b.conj()).arg().abs()
}

#[test]
fn f32_kernel_samples_keep_their_phase() {
    let z = r_for_kr();
    let kern = Kernel::new(KernelKind::Rsd, LAMBDA, z, Direction::Forward).unwrap();
    let mut worst = 0.0_f64;
    let mut naive_worst = 0.0_f64;
    for i in 0..200 {
        let x = i as f64 * 1.3e-5;
        let exact = kern.eval1(x);
        let cast = f32::to_c64(f32::from_c64(exact));
        worst = worst.max(phase_diff(cast, exact));
        // Naive f32: k r in single precision, then the complex exponential.
        let (kf, rf) = ((TAU / LAMBDA) as f32, ((x * x + z * z).sqrt()) as f32);
        let ph = kf * rf;
        let naive = Complex32::new(ph.cos(), ph.sin()) / rf;
        naive_worst = naive_worst.max(phase_diff(f32::to_c64(naive), exact));
    }
    eprintln!("f32 kernel phase error {worst:e} rad; naive f32 {naive_worst:e} rad");
    assert!(worst <= F32_KERNEL_PHASE_RAD, "{worst:e}");
    // The check would catch the naive evaluation.
    assert!(naive_worst > 100.0 * F32_PHASE_RAD, "{naive_worst:e}");
}

#[test]
fn f32_propagation_keeps_its_phase() {
    let z = r_for_kr();
    let n = 512;
    let dx = 0.2e-6;
    let g = Grid1::centered(n, dx).unwrap();
    let mut rng = Rng::new(5);
    let f64_in = rng.field1(n);
    let f32_in: Array1<Complex32> = f64_in.mapv(f32::from_c64);
    let kern = Kernel::new(KernelKind::Rs1, LAMBDA, z, Direction::Forward).unwrap();
    let plan = |precision| {
        Plan::new_1d(
            g,
            g,
            kern,
            PropagationOptions {
                method: PropagationMethod::Fft,
                precision,
                ..PropagationOptions::default()
            },
        )
        .unwrap()
    };
    // Reference: the f64 path on the same (f32-rounded) input.
    let reference = Propagator::<f64>::new(&plan(Precision::F64))
        .unwrap()
        .propagate_1d(f32_in.mapv(f32::to_c64).view())
        .unwrap();
    let got = Propagator::<f32>::new(&plan(Precision::F32))
        .unwrap()
        .propagate_1d(f32_in.view())
        .unwrap();
    let peak = reference.iter().map(|c| c.norm()).fold(0.0, f64::max);
    let mut worst = 0.0_f64;
    for (g, r) in got.iter().zip(reference.iter()) {
        if r.norm() > 0.1 * peak {
            worst = worst.max(phase_diff(f32::to_c64(*g), *r));
        }
    }
    eprintln!("f32 propagation phase error {worst:e} rad");
    assert!(worst <= F32_PROPAGATION_PHASE_RAD, "{worst:e}");
}

#[test]
fn precision_must_match_the_plan() {
    let g = Grid1::centered(8, 1.0).unwrap();
    let kern = Kernel::new(KernelKind::Rsd, 1.0, 10.0, Direction::Forward).unwrap();
    let plan = Plan::new_1d(g, g, kern, PropagationOptions::default()).unwrap();
    let err = Propagator::<f32>::new(&plan).unwrap_err();
    assert_eq!(
        err,
        NlosError::PrecisionMismatch {
            plan: Precision::F64,
            propagator: Precision::F32,
        }
    );
    let msg = err.to_string();
    assert!(
        msg.contains("Propagator<f32>") && msg.contains("f64"),
        "{msg}"
    );
}
