//! Near field (z = Δ/10): point samples of a kernel that is singular at the origin (or, for
//! Fresnel, a chirp far above Nyquist) are useless there; cell-integrated samples must be at
//! least 100 times closer to the closed form (the bound; a Python peer's relative error
//! there is 2.5).

use std::f64::consts::TAU;

use ndarray::{Array1, Array2};
use nlos_core::metrics::rel_l2;
use nlos_core::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator, Sampling};
use nlos_core::{Direction, Grid1, Grid2, Kernel, KernelKind};
use nlos_tests::fresnel_slit;
use num_complex::Complex64;

/// Required improvement of cell over point samples at z = Δ/10: the fixed requirement (a
/// Python peer's relative error there is 2.5). Measured improvements are 1.9e15 (Fresnel 1D),
/// 7.0e13 (RSD 1D) and 2.0e14 (RS1 2D); the tight bounds are the `CELL_*` constants.
const IMPROVEMENT: f64 = 100.0;
/// Cell-sampled Fresnel slit at z = Δ/10, rel L2: measured 5.2e-16, bound 38×.
const CELL_FRESNEL_1D: f64 = 2e-14;
/// Cell-sampled RSD slit at z = Δ/10 against a 200 000-step Simpson rule, rel L2: measured
/// 2.07e-14, bound 48×.
const CELL_RSD_1D: f64 = 1e-12;
/// Cell-sampled RS1 square aperture on axis at z = Δ/10, relative error: measured 4.2e-15, bound
/// 24×.
const CELL_RS1_2D: f64 = 1e-13;

fn options(sampling: Sampling) -> PropagationOptions {
    PropagationOptions::default()
        .with_method(PropagationMethod::Fft)
        .with_sampling(sampling)
}

/// Composite Simpson of a smooth complex function: an independent quadrature for references.
fn simpson(a: f64, b: f64, n: usize, f: impl Fn(f64) -> Complex64) -> Complex64 {
    let n = n + n % 2;
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * (h / 3.0)
}

fn slit_1d(n: usize, dx: f64, half: f64) -> (Grid1, Array1<Complex64>) {
    let g = Grid1::centered(n, dx).unwrap();
    let xs = g.coords();
    let f = Array1::from_shape_fn(n, |j| {
        Complex64::new(if xs[j].abs() < half { 1.0 } else { 0.0 }, 0.0)
    });
    (g, f)
}

fn errors_1d(kind: KernelKind, reference: impl Fn(f64) -> Complex64) -> (f64, f64) {
    let (lam, dx) = (1.0, 0.5);
    let z = dx / 10.0;
    let (g, f) = slit_1d(256, dx, 20.0 * dx);
    let want: Vec<Complex64> = g.coords().iter().map(|&x| reference(x)).collect();
    let kern = Kernel::new(kind, lam, z, Direction::Forward).unwrap();
    let run = |s| {
        let plan = Plan::new_1d(g, g, kern, options(s)).unwrap();
        Propagator::new(&plan)
            .unwrap()
            .propagate_1d(f.view())
            .unwrap()
    };
    (
        rel_l2(&run(Sampling::Cell), &want),
        rel_l2(&run(Sampling::Point), &want),
    )
}

#[test]
fn fresnel_slit_at_a_tenth_of_a_spacing() {
    let (lam, z, half) = (1.0, 0.05, 10.0);
    let ekz = Complex64::new(0.0, TAU * z / lam).exp();
    let (cell, point) = errors_1d(KernelKind::Fresnel, |x| ekz * fresnel_slit(x, half, z, lam));
    eprintln!("fresnel 1D z=dx/10: cell {cell:e}, point {point:e}");
    assert!(
        cell * IMPROVEMENT <= point,
        "cell {cell:e}, point {point:e}"
    );
    assert!(cell < CELL_FRESNEL_1D, "cell {cell:e}");
}

#[test]
fn rsd_slit_at_a_tenth_of_a_spacing() {
    // U(x) = ∫_{−a}^{a} e^{jk√((x−ξ)²+z²)}/√((x−ξ)²+z²) dξ = ∫ e^{jkz cosh t} dt over
    // t ∈ [asinh((−a−x)/z), asinh((a−x)/z)], evaluated with a fine Simpson rule.
    let (lam, z, half) = (1.0, 0.05, 10.0);
    let k = TAU / lam;
    let reference = |x: f64| {
        let (t0, t1) = (((-half - x) / z).asinh(), ((half - x) / z).asinh());
        simpson(t0, t1, 200_000, |t| {
            Complex64::new(0.0, k * z * t.cosh()).exp()
        })
    };
    let (cell, point) = errors_1d(KernelKind::Rsd, reference);
    eprintln!("rsd 1D z=dx/10: cell {cell:e}, point {point:e}");
    assert!(
        cell * IMPROVEMENT <= point,
        "cell {cell:e}, point {point:e}"
    );
    assert!(cell < CELL_RSD_1D, "cell {cell:e}");
}

#[test]
fn rs1_square_aperture_on_axis_at_a_tenth_of_a_spacing() {
    // On the axis of a square aperture of half side a (edges on cell edges):
    // ∫∫ h dA = 8 ∫_0^{π/4} G(a / cos θ) dθ, G(ρ) = (1/2π)(e^{jkz} − (z/R) e^{jkR}), R = √(ρ²+z²).
    let (lam, dx) = (1.0, 0.5);
    let z = dx / 10.0;
    let k = TAU / lam;
    let n = 64;
    let half = 8.0 * dx;
    let g = Grid2::square(n, dx).unwrap();
    let xs = g.x.coords();
    let f = Array2::from_shape_fn((n, n), |(i, j)| {
        Complex64::new(
            if xs[i].abs() < half && xs[j].abs() < half {
                1.0
            } else {
                0.0
            },
            0.0,
        )
    });
    let gr = |rho: f64| {
        let r = (rho * rho + z * z).sqrt();
        (Complex64::new(0.0, k * z).exp() - Complex64::new(0.0, k * r).exp() * (z / r)) / TAU
    };
    let want = simpson(0.0, std::f64::consts::FRAC_PI_4, 20_000, |th| {
        gr(half / th.cos())
    }) * 8.0;
    // A 1×1 output window on the axis: half a cell off the input samples (n is even), which
    // the FFT path allows (window offsets need not be whole spacings).
    let out_grid = Grid2::new(g.x.window(1, 0.0).unwrap(), g.y.window(1, 0.0).unwrap());
    let kern = Kernel::new(KernelKind::Rs1, lam, z, Direction::Forward).unwrap();
    let run = |s| {
        let plan = Plan::new_2d(g, out_grid, kern, options(s)).unwrap();
        Propagator::new(&plan)
            .unwrap()
            .propagate_2d(f.view())
            .unwrap()[[0, 0]]
    };
    let (cell, point) = (
        (run(Sampling::Cell) - want).norm(),
        (run(Sampling::Point) - want).norm(),
    );
    let (cell, point) = (cell / want.norm(), point / want.norm());
    eprintln!("rs1 2D on-axis z=dx/10: cell {cell:e}, point {point:e}");
    assert!(
        cell * IMPROVEMENT <= point,
        "cell {cell:e}, point {point:e}"
    );
    assert!(cell < CELL_RS1_2D, "cell {cell:e}");
}

#[test]
fn auto_sampling_switches_to_cells_in_the_near_field() {
    let g = Grid1::centered(16, 1.0).unwrap();
    for (z, want) in [
        (0.1, Sampling::Cell),
        (2.9, Sampling::Cell),
        (3.1, Sampling::Point),
    ] {
        let kern = Kernel::new(KernelKind::Rsd, 1.0, z, Direction::Forward).unwrap();
        let plan = Plan::new_1d(g, g, kern, options(Sampling::Auto)).unwrap();
        assert_eq!(plan.sampling(), want, "z = {z}");
        assert!(plan.diagnostics().warnings.iter().all(|w| !matches!(
            w,
            nlos_core::propagation::Warning::NearFieldPointSamples { .. }
        )));
    }
    let kern = Kernel::new(KernelKind::Rsd, 1.0, 0.1, Direction::Forward).unwrap();
    let plan = Plan::new_1d(g, g, kern, options(Sampling::Point)).unwrap();
    assert!(plan.diagnostics().warnings.iter().any(|w| matches!(
        w,
        nlos_core::propagation::Warning::NearFieldPointSamples { .. }
    )));
}
