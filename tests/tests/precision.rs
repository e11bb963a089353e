//! The f32 path: phases are reduced in f64 before the cast, so at kr = 1.8e6 the f32 kernel and
//! the f32 propagation keep their phase to 1e-4 rad (the bound; naive f32 gives 0.3 rad).

use std::f64::consts::TAU;

use ndarray::{Array1, Array2};
use nlos_core::propagation::{
    Plan, PropagationMethod, PropagationOptions, Propagator, propagate_1d, propagate_2d,
};
use nlos_core::{Direction, Grid1, Grid2, Kernel, KernelKind, Precision, Real};
use nlos_tests::Rng;
use num_complex::{Complex32, Complex64};

/// The bound for the f32 phase error at kr = 1.8e6 (a fixed requirement; naive f32 gives
/// 0.2–0.3 rad). The tight bounds beside it are the measured ones below.
const F32_PHASE_RAD: f64 = 1e-4;
/// f32 kernel samples (the f64-reduced value cast to f32): measured 4.2e-8 rad, bound 24×.
const F32_KERNEL_PHASE_RAD: f64 = 1e-6;
/// A `Precision::F32` plan (FFT convolution in f32) against a `Precision::F64` plan on the same
/// input, where |U| > 0.1 of its peak: measured 3.1e-7 rad, bound 32×.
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
            PropagationOptions::default()
                .with_method(PropagationMethod::Fft)
                .with_precision(precision),
        )
        .unwrap()
    };
    // Reference: the f64 path on the same (f32-rounded) input.
    let reference = Propagator::new(&plan(Precision::F64))
        .unwrap()
        .propagate_1d(f32_in.mapv(f32::to_c64).view())
        .unwrap();
    let got = Propagator::new(&plan(Precision::F32))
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

/// A 2D problem (ASM, 48 × 40) and its plan in `precision`.
fn plan_2d(method: PropagationMethod, precision: Precision) -> (Plan, Array2<Complex64>) {
    let g = Grid2::new(
        Grid1::centered(40, 0.3e-6).unwrap(),
        Grid1::centered(48, 0.3e-6).unwrap(),
    );
    let kern = Kernel::new(KernelKind::Rsd, LAMBDA, 20e-6, Direction::Forward).unwrap();
    let options = PropagationOptions::default()
        .with_method(method)
        .with_precision(precision);
    let plan = Plan::new_2d(g, g, kern, options).unwrap();
    (plan, Rng::new(11).field2(48, 40))
}

/// The methods checked: the spectral ones compute in the working precision; direct sums in f64
/// whatever the plan says and rounds its result to the working precision.
const METHODS: [PropagationMethod; 3] = [
    PropagationMethod::Direct,
    PropagationMethod::Fft,
    PropagationMethod::Asm,
];

#[test]
fn f64_data_on_an_f32_plan_computes_in_f32() {
    for method in METHODS {
        let (plan, f64_in) = plan_2d(method, Precision::F32);
        let prop = Propagator::new(&plan).unwrap();
        let got: Array2<Complex64> = prop.propagate_2d(f64_in.view()).unwrap();
        // The same data rounded to f32, on the f32 plan (the no-copy path), widened.
        let want = prop
            .propagate_2d(f64_in.mapv(f32::from_c64).view())
            .unwrap()
            .mapv(f32::to_c64);
        assert_eq!(got, want, "{method:?}");
        // And not the f64 computation: the f32 rounding shows.
        let (plan64, _) = plan_2d(method, Precision::F64);
        let f64_out = Propagator::new(&plan64)
            .unwrap()
            .propagate_2d(f64_in.view())
            .unwrap();
        assert_ne!(got, f64_out, "{method:?}");
        // 1D: the same dispatch.
        let row = f64_in.row(3);
        let g = plan.output_grid_2d().unwrap().x;
        let plan1 = Plan::new_1d(
            g,
            g,
            *plan.kernel(),
            PropagationOptions::default()
                .with_method(method)
                .with_precision(Precision::F32),
        )
        .unwrap();
        let prop1 = Propagator::new(&plan1).unwrap();
        let got1: Array1<Complex64> = prop1.propagate_1d(row).unwrap();
        let want1 = prop1
            .propagate_1d(row.mapv(f32::from_c64).view())
            .unwrap()
            .mapv(f32::to_c64);
        assert_eq!(got1, want1, "{method:?} 1D");
    }
}

#[test]
fn f32_data_on_an_f64_plan_computes_in_f64() {
    for method in METHODS {
        let (plan, f64_in) = plan_2d(method, Precision::F64);
        let f32_in: Array2<Complex32> = f64_in.mapv(f32::from_c64);
        let prop = Propagator::new(&plan).unwrap();
        let got: Array2<Complex32> = prop.propagate_2d(f32_in.view()).unwrap();
        // The f64 path on the widened data, rounded to f32.
        let want = prop
            .propagate_2d(f32_in.mapv(f32::to_c64).view())
            .unwrap()
            .mapv(f32::from_c64);
        assert_eq!(got, want, "{method:?}");
        // And not the f32 computation (direct sums in f64 on either plan).
        if method != PropagationMethod::Direct {
            let (plan32, _) = plan_2d(method, Precision::F32);
            let f32_out = Propagator::new(&plan32)
                .unwrap()
                .propagate_2d(f32_in.view())
                .unwrap();
            assert_ne!(got, f32_out, "{method:?}");
        }
    }
}

#[test]
fn the_one_call_functions_take_the_precision_from_the_options() {
    let (plan, f64_in) = plan_2d(PropagationMethod::Fft, Precision::F32);
    let g = Grid2::new(
        Grid1::centered(40, 0.3e-6).unwrap(),
        Grid1::centered(48, 0.3e-6).unwrap(),
    );
    let options = PropagationOptions::default()
        .with_method(PropagationMethod::Fft)
        .with_precision(Precision::F32);
    let (got, planned) = propagate_2d(f64_in.view(), g, g, *plan.kernel(), options).unwrap();
    assert_eq!(planned.precision(), Precision::F32);
    let want = Propagator::new(&plan)
        .unwrap()
        .propagate_2d(f64_in.view())
        .unwrap();
    assert_eq!(got, want);
    // f32 data with the default options: an f64 plan.
    let f32_in = f64_in.row(0).mapv(f32::from_c64);
    let (_, planned) = propagate_1d(
        f32_in.view(),
        g.x,
        g.x,
        *plan.kernel(),
        PropagationOptions::default(),
    )
    .unwrap();
    assert_eq!(planned.precision(), Precision::F64);
}

/// f64 data beyond the f32 range on an f32 plan (one sample of 1e39 among values near 1) was
/// refused; it is now scaled by a power of two into the range, and the result is the f64
/// plan's to f32 round-off (relative to the whole field: the samples near 1 are 1e-39 of it).
#[test]
fn f64_data_beyond_the_f32_range_is_scaled_on_an_f32_plan() {
    let (plan, mut f64_in) = plan_2d(PropagationMethod::Fft, Precision::F32);
    f64_in[[2, 5]] = Complex64::new(1e39, 0.0);
    let got = Propagator::new(&plan)
        .unwrap()
        .propagate_2d(f64_in.view())
        .unwrap();
    let (wide, _) = plan_2d(PropagationMethod::Fft, Precision::F64);
    let want = Propagator::new(&wide)
        .unwrap()
        .propagate_2d(f64_in.view())
        .unwrap();
    let err = nlos_core::metrics::rel_l2(
        got.mapv(|c| c / 1e39).iter(),
        want.mapv(|c| c / 1e39).iter(),
    );
    println!("one sample of 1e39 on an f32 plan: rel L2 {err:.2e}");
    assert!(err <= F32_SCALED_REL_L2, "{err:e}");
}

/// An f32 plan against the f64 plan on f64 data of amplitude 1e-300 … 1e300: measured ≤ 2.4e-7
/// at every amplitude (f32 round-off), where narrowing the data first gave all zeros at 1e-300,
/// 0.8 % at 1e-40 and a refusal at 1e38 (issue 12).
const F32_SCALED_REL_L2: f64 = 1e-5;

#[test]
fn f32_plans_scale_extreme_amplitudes_into_range() {
    let g = Grid2::square(32, 0.01).unwrap();
    let kernel = Kernel::new(KernelKind::Rsd, 0.04, 0.5, Direction::Forward).unwrap();
    let plan = |p: Precision| {
        let o = PropagationOptions::default()
            .with_method(PropagationMethod::Fft)
            .with_precision(p);
        Propagator::new(&Plan::new_2d(g, g, kernel, o).unwrap()).unwrap()
    };
    let (p64, p32) = (plan(Precision::F64), plan(Precision::F32));
    let mut rng = Rng::new(7);
    let base = Array2::from_shape_fn((32, 32), |_| Complex64::new(rng.uniform(), rng.uniform()));
    for amp in [1e-300, 1e-100, 1e-40, 1e-20, 1.0, 1e20, 1e38, 1e100, 1e300] {
        let field = base.mapv(|c| c * amp);
        let want = p64.propagate_2d(field.view()).unwrap();
        let got = p32.propagate_2d(field.view()).unwrap();
        // Compared at unit scale: the squares of 1e-300 underflow in the metric itself.
        let unit = |a: &Array2<Complex64>| a.mapv(|c| c / amp);
        let err = nlos_core::metrics::rel_l2(unit(&got).iter(), unit(&want).iter());
        println!("f32 plan, amplitude {amp:e}: rel L2 {err:.2e} against the f64 plan");
        assert!(err <= F32_SCALED_REL_L2, "amplitude {amp:e}: {err:e}");
    }
    // f32 data near the top of its range: scaled too, and the result is right.
    let big = base.mapv(|c| Complex32::new((c.re * 1e38) as f32, (c.im * 1e38) as f32));
    let got = p32.propagate_2d(big.view()).unwrap();
    let want = p64
        .propagate_2d(
            big.mapv(|c| Complex64::new(c.re.into(), c.im.into()))
                .view(),
        )
        .unwrap();
    let got64 = got.mapv(|c| Complex64::new(c.re.into(), c.im.into()));
    let err = nlos_core::metrics::rel_l2(got64.iter(), want.iter());
    println!("f32 data of amplitude 1e38 on the f32 plan: rel L2 {err:.2e}");
    assert!(err <= F32_SCALED_REL_L2, "{err:e}");
}
