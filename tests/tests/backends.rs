//! The backend interface: [`Propagate`] on the CPU [`Propagator`] (batch and `_into` entry points)
//! and the [`kernel_spectrum`] recipe another backend (the GPU) follows, checked against the CPU
//! propagator with a naive DFT.

use ndarray::{Array2, Array3};
use nlos_core::math::rng::SplitMix64;
use nlos_core::metrics::rel_l2;
use nlos_core::propagation::kernel_spectrum;
use nlos_core::{
    Complex64, Direction, Grid1, Grid2, Kernel, KernelKind, NlosError, Plan, Propagate,
    PropagationMethod, PropagationOptions, Propagator,
};

/// The recipe with a naive f64 DFT against the CPU engine (rustfft, f64): both are the same
/// discrete convolution. Measured ≤ 1.5e-15, bound 67×.
const RECIPE_REL: f64 = 1e-13;

fn field(rng: &mut SplitMix64, ny: usize, nx: usize) -> Array2<Complex64> {
    Array2::from_shape_fn((ny, nx), |_| {
        Complex64::new(rng.signed_unit(), rng.signed_unit())
    })
}

/// Unnormalised 2D DFT (`sign` −1 forward, +1 inverse) of a row-major `py × px` array.
fn dft2(a: &[Complex64], py: usize, px: usize, sign: f64) -> Vec<Complex64> {
    let w = |k: usize, n: usize| {
        Complex64::from_polar(1.0, sign * std::f64::consts::TAU * k as f64 / n as f64)
    };
    let mut rows = vec![Complex64::new(0.0, 0.0); py * px];
    for i in 0..py {
        for f in 0..px {
            rows[i * px + f] = (0..px).map(|j| a[i * px + j] * w((f * j) % px, px)).sum();
        }
    }
    let mut out = vec![Complex64::new(0.0, 0.0); py * px];
    for g in 0..py {
        for f in 0..px {
            out[g * px + f] = (0..py)
                .map(|i| rows[i * px + f] * w((g * i) % py, py))
                .sum();
        }
    }
    out
}

#[test]
fn kernel_spectrum_recipe_reproduces_the_cpu_propagator() {
    let mut rng = SplitMix64::new(3);
    let input = Grid2::new(
        Grid1::centered(9, 0.01).unwrap(),
        Grid1::centered(7, 0.01).unwrap(),
    );
    let output = Grid2::new(
        Grid1::new(5, 0.01, 0.02).unwrap(),
        Grid1::new(6, 0.01, -0.03).unwrap(),
    );
    let f = field(&mut rng, 7, 9);
    let mut worst = 0.0f64;
    for (kind, method) in [
        (KernelKind::Rsd, PropagationMethod::Fft),
        (KernelKind::Rs1, PropagationMethod::Asm),
        (KernelKind::Fresnel, PropagationMethod::FresnelTf),
    ] {
        let kernel = Kernel::new(kind, 0.04, 0.3, Direction::Forward).unwrap();
        let plan = Plan::new_2d(
            input,
            output,
            kernel,
            PropagationOptions::default().with_method(method),
        )
        .unwrap();
        let want = Propagator::new(&plan)
            .unwrap()
            .propagate_2d(f.view())
            .unwrap();
        let s = kernel_spectrum(&plan).unwrap();
        let (py, px) = s.padded;
        let mut padded = vec![Complex64::new(0.0, 0.0); py * px];
        for ((i, j), v) in f.indexed_iter() {
            padded[i * px + j] = *v;
        }
        let spec: Vec<Complex64> = dft2(&padded, py, px, -1.0)
            .iter()
            .zip(&s.values)
            .map(|(a, b)| a * b)
            .collect();
        let g = dft2(&spec, py, px, 1.0);
        let (noy, nox) = (want.nrows(), want.ncols());
        let got = Array2::from_shape_fn((noy, nox), |(r, c)| {
            g[((s.start.0 + r) % py) * px + (s.start.1 + c) % px]
        });
        let err = rel_l2(got.iter(), want.iter());
        eprintln!("{kind:?} {method:?}: recipe vs Propagator rel L2 {err:.2e}");
        worst = worst.max(err);
        assert!(err <= RECIPE_REL, "{kind:?} {method:?}: {err:e}");
    }
    eprintln!("worst {worst:.2e}");
}

#[test]
fn kernel_spectrum_refuses_the_direct_method() {
    let g = Grid2::square(4, 0.01).unwrap();
    let kernel = Kernel::new(KernelKind::Rsd, 0.04, 0.3, Direction::Forward).unwrap();
    let plan = Plan::new_2d(
        g,
        g,
        kernel,
        PropagationOptions::default().with_method(PropagationMethod::Direct),
    )
    .unwrap();
    assert!(matches!(
        kernel_spectrum(&plan),
        Err(NlosError::OptionNotSupported { .. })
    ));
}

/// Generic over the backend: what a user of either writes.
fn propagate_all<P: Propagate>(p: &P, fields: &Array3<Complex64>) -> Array3<Complex64> {
    p.propagate_many(fields.view()).unwrap()
}

#[test]
fn batch_and_into_entry_points_equal_single_calls() {
    let mut rng = SplitMix64::new(4);
    let g = Grid2::square(16, 0.01).unwrap();
    let kernel = Kernel::new(KernelKind::Rsd, 0.04, 0.3, Direction::Forward).unwrap();
    let plan = Plan::new_2d(g, g, kernel, PropagationOptions::default()).unwrap();
    let p = Propagator::new(&plan).unwrap();
    let fields = Array3::from_shape_fn((3, 16, 16), |_| {
        Complex64::new(rng.signed_unit(), rng.signed_unit())
    });
    let many = propagate_all(&p, &fields);
    for (i, f) in fields.outer_iter().enumerate() {
        let one = p.propagate_2d(f).unwrap();
        assert_eq!(many.index_axis(ndarray::Axis(0), i), one);
        let mut out = Array2::zeros((16, 16));
        Propagate::propagate_2d_into(&p, f, out.view_mut()).unwrap();
        assert_eq!(out, one);
    }
    // An output array of the wrong shape is refused and left untouched.
    let mut wrong = Array2::from_elem((16, 15), Complex64::new(7.0, 0.0));
    let err =
        Propagate::propagate_2d_into(&p, fields.index_axis(ndarray::Axis(0), 0), wrong.view_mut())
            .unwrap_err();
    assert!(matches!(err, NlosError::ShapeMismatch { .. }), "{err:?}");
    assert!(wrong.iter().all(|v| *v == Complex64::new(7.0, 0.0)));
    // A batch on a 1D plan is a dimension error.
    let g1 = Grid1::centered(16, 0.01).unwrap();
    let p1 = Propagator::new(&Plan::new_1d(g1, g1, kernel, PropagationOptions::default()).unwrap())
        .unwrap();
    assert!(matches!(
        p1.propagate_many(fields.view()),
        Err(NlosError::DimensionMismatch { .. })
    ));
}
