//! Propagators against the closed forms of docs/closed_forms.md §2.

use std::f64::consts::TAU;

use ndarray::{Array1, Array2};
use nlos_core::metrics::rel_l2;
use nlos_core::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator, Sampling};
use nlos_core::{Direction, Grid1, Grid2, Kernel, KernelKind};
use nlos_tests::{csp_beam, fresnel_slit};
use num_complex::Complex64;

/// A well-sampled complex-source-point beam through RS-I (measured 3.1e-14 on the offset windows
/// and at n = 128, 4.5e-12 at n = 64 where the window cuts the beam's tail; bound ~100× the
/// largest).
const CSP_REL_L2: f64 = 5e-10;

fn run2(plan: &Plan, f: &Array2<Complex64>) -> Array2<Complex64> {
    Propagator::new(plan)
        .unwrap()
        .propagate_2d(f.view())
        .unwrap()
}

fn run1(plan: &Plan, f: &Array1<Complex64>) -> Array1<Complex64> {
    Propagator::new(plan)
        .unwrap()
        .propagate_1d(f.view())
        .unwrap()
}

/// The diffractio comparison problem (scripts/peer_diffractio.py): λ = 0.6328 µm, Δ = 0.3 µm,
/// beam with z_R = 20 µm from z = 0 to z = 40 µm, onto an output window of `n_out` samples
/// centred at `(cx, cy)` spacings (off the input samples when fractional).
fn csp_error_window(n: usize, method: PropagationMethod, n_out: usize, cx: f64, cy: f64) -> f64 {
    let (lam, dx, z_r, d) = (0.6328e-6, 0.3e-6, 20e-6, 40e-6);
    let g = Grid2::square(n, dx).unwrap();
    let go = Grid2::new(
        g.x.window(n_out, cx * dx).unwrap(),
        g.y.window(n_out, cy * dx).unwrap(),
    );
    let field = |grid: &Grid2, z: f64| {
        let (xs, ys) = (grid.x.coords(), grid.y.coords());
        Array2::from_shape_fn((ys.len(), xs.len()), |(i, j)| {
            csp_beam(xs[j] * xs[j] + ys[i] * ys[i], z, z_r, lam)
        })
    };
    let (input, reference) = (field(&g, 0.0), field(&go, d));
    let kern = Kernel::new(KernelKind::Rs1, lam, d, Direction::Forward).unwrap();
    let opts = PropagationOptions::default().with_method(method);
    let plan = Plan::new_2d(g, go, kern, opts).unwrap();
    assert!(plan.diagnostics().warnings.is_empty(), "{plan}");
    let out = run2(&plan, &input);
    // Region where the beam is significant, as in the peer script.
    let peak = reference.iter().map(|c| c.norm()).fold(0.0, f64::max);
    let (a, b): (Vec<_>, Vec<_>) = out
        .iter()
        .zip(reference.iter())
        .filter(|(_, r)| r.norm() >= 1e-3 * peak)
        .map(|(o, r)| (*o, *r))
        .unzip();
    rel_l2(&a, &b)
}

fn csp_error(n: usize, method: PropagationMethod) -> f64 {
    csp_error_window(n, method, n, 0.0, 0.0)
}

#[test]
fn csp_beam_on_offset_windows() {
    // Whole-sample and sub-sample window offsets, smaller windows, both spatial methods.
    for method in [PropagationMethod::Fft, PropagationMethod::Asm] {
        for (cx, cy) in [(6.0, -4.0), (7.3, -4.5)] {
            let e = csp_error_window(128, method, 72, cx, cy);
            eprintln!("csp {method:?} window ({cx}, {cy}): rel L2 {e:e}");
            assert!(e <= CSP_REL_L2, "{method:?} ({cx}, {cy}): {e:e}");
        }
    }
}

#[test]
fn csp_beam_through_rs1_fft() {
    for n in [64, 128] {
        let e = csp_error(n, PropagationMethod::Fft);
        eprintln!("csp fft n={n}: rel L2 {e:e}");
        assert!(e <= CSP_REL_L2, "n={n}: {e:e}");
    }
}

#[test]
fn csp_beam_through_rs1_asm() {
    let e = csp_error(128, PropagationMethod::Asm);
    eprintln!("csp asm n=128: rel L2 {e:e}");
    assert!(e <= CSP_REL_L2, "{e:e}");
}

/// Circular aperture of radius `a`, unit plane wave: on-axis values. The aperture is sampled with
/// each cell weighted by its area fraction inside the circle (32×32 sub-samples), so the only
/// error left is the sub-cell shape of the rim.
fn circle_on_axis(kind: KernelKind, method: PropagationMethod, dx: f64) -> (Complex64, Complex64) {
    let lam = 1.0;
    let (a, z) = (12.0, 60.0);
    let n = (28.0 / dx) as usize; // covers ±14 > a
    let g = Grid2::square(n, dx).unwrap();
    let xs = g.x.coords();
    let sub = 32;
    let t = Array2::from_shape_fn((n, n), |(i, j)| {
        let mut inside = 0;
        for u in 0..sub {
            for v in 0..sub {
                let x = xs[j] + ((u as f64 + 0.5) / sub as f64 - 0.5) * dx;
                let y = xs[i] + ((v as f64 + 0.5) / sub as f64 - 0.5) * dx;
                inside += usize::from(x * x + y * y <= a * a);
            }
        }
        Complex64::new(inside as f64 / (sub * sub) as f64, 0.0)
    });
    let out_grid = Grid2::new(g.x.window(1, 0.0).unwrap(), g.y.window(1, 0.0).unwrap());
    let kern = Kernel::new(kind, lam, z, Direction::Forward).unwrap();
    let opts = PropagationOptions::default().with_method(method);
    let plan = Plan::new_2d(g, out_grid, kern, opts).unwrap();
    let got = run2(&plan, &t)[[0, 0]];
    let k = TAU / lam;
    let ekz = Complex64::new(0.0, k * z).exp();
    let expected = match kind {
        KernelKind::Rs1 => {
            let r = (z * z + a * a).sqrt();
            ekz - Complex64::new(0.0, k * r).exp() * (z / r)
        }
        KernelKind::Fresnel => ekz * (1.0 - Complex64::new(0.0, k * a * a / (2.0 * z)).exp()),
        KernelKind::Rsd => unreachable!(),
    };
    (got, expected)
}

/// Rim discretisation error of the area-weighted circle, second order in Δ: measured 8.9e-4
/// (RS-I) and 9.5e-4 (Fresnel) of the plane-wave amplitude at Δ = λ/8, 2.3e-4 and 2.4e-4 at
/// λ/16. Bounded with a 1.5x margin; the order is checked too (ratio 3.9 measured).
const CIRCLE_ABS_AT_LAMBDA_16: f64 = 3.5e-4;

#[test]
fn circular_aperture_on_axis_rs1_and_fresnel() {
    for (kind, method) in [
        (KernelKind::Rs1, PropagationMethod::Fft),
        (KernelKind::Rs1, PropagationMethod::Direct),
        (KernelKind::Fresnel, PropagationMethod::Fft),
    ] {
        let err = |dx| {
            let (got, want) = circle_on_axis(kind, method, dx);
            (got - want).norm()
        };
        let (coarse, fine) = (err(0.125), err(0.0625));
        assert!(
            fine <= CIRCLE_ABS_AT_LAMBDA_16,
            "{kind:?} {method:?}: |err| {fine:e} at dx = lambda/16"
        );
        assert!(
            coarse / fine > 3.0,
            "{kind:?} {method:?}: not second order: {coarse:e} -> {fine:e}"
        );
    }
}
/// Slit `[−a, a]` whose edges are cell edges: with cell-integrated Fresnel kernel samples the
/// discrete sum is the exact Fresnel integral, at any distance. Round-off only: measured rel L2
/// ≤ 1.56e-14 (z = 400; 4.4e-16 at z = 0.05), bound 64×.
const SLIT_EXACT: f64 = 1e-12;

#[test]
fn fresnel_slit_and_rectangle_exact_with_cell_kernels() {
    let (lam, dx) = (1.0, 0.5);
    let n = 256; // cell edges at integer multiples of dx (n even, centred)
    let half = 40.0 * dx;
    let g = Grid1::centered(n, dx).unwrap();
    let xs = g.coords();
    let slit = Array1::from_shape_fn(n, |j| {
        Complex64::new(if xs[j].abs() < half { 1.0 } else { 0.0 }, 0.0)
    });
    for z in [0.05, 3.0, 40.0, 400.0] {
        let kern = Kernel::new(KernelKind::Fresnel, lam, z, Direction::Forward).unwrap();
        let opts = PropagationOptions::default()
            .with_method(PropagationMethod::Fft)
            .with_sampling(Sampling::Cell);
        let plan = Plan::new_1d(g, g, kern, opts).unwrap();
        let out = run1(&plan, &slit);
        let ekz = Complex64::new(0.0, TAU * z / lam).exp();
        let want: Vec<Complex64> = xs
            .iter()
            .map(|&x| ekz * fresnel_slit(x, half, z, lam))
            .collect();
        let e = rel_l2(&out, &want);
        eprintln!("cell slit z={z}: rel L2 {e:e}");
        assert!(e <= SLIT_EXACT, "slit z={z}: {e:e}");

        // Rectangle: the product of two slits (separable kernel).
        let (ny, nx) = (64, 96);
        let gx = Grid1::centered(nx, dx).unwrap();
        let gy = Grid1::centered(ny, dx).unwrap();
        let g2 = Grid2::new(gx, gy);
        let (hx, hy) = (10.0 * dx, 6.0 * dx);
        let (cx, cy) = (gx.coords(), gy.coords());
        let rect = Array2::from_shape_fn((ny, nx), |(i, j)| {
            Complex64::new(
                if cx[j].abs() < hx && cy[i].abs() < hy {
                    1.0
                } else {
                    0.0
                },
                0.0,
            )
        });
        let plan = Plan::new_2d(g2, g2, kern, opts).unwrap();
        let out = run2(&plan, &rect);
        let want = Array2::from_shape_fn((ny, nx), |(i, j)| {
            ekz * fresnel_slit(cx[j], hx, z, lam) * fresnel_slit(cy[i], hy, z, lam)
        });
        let e = rel_l2(&out, &want);
        assert!(e <= SLIT_EXACT, "rectangle z={z}: {e:e}");
    }
}

/// A well-sampled Fresnel slit far from the near field: point samples and the Fresnel transfer
/// function both approach the closed form; their error is the sampling of a discontinuous slit.
#[test]
fn fresnel_slit_point_samples_and_transfer_function() {
    let (lam, dx) = (1.0, 0.25);
    let n = 1024;
    let half = 40.0 * dx;
    let z = 200.0;
    let g = Grid1::centered(n, dx).unwrap();
    let xs = g.coords();
    let slit = Array1::from_shape_fn(n, |j| {
        Complex64::new(if xs[j].abs() < half { 1.0 } else { 0.0 }, 0.0)
    });
    let kern = Kernel::new(KernelKind::Fresnel, lam, z, Direction::Forward).unwrap();
    let ekz = Complex64::new(0.0, TAU * z / lam).exp();
    let want: Vec<Complex64> = xs
        .iter()
        .map(|&x| ekz * fresnel_slit(x, half, z, lam))
        .collect();
    for method in [PropagationMethod::Fft, PropagationMethod::FresnelTf] {
        let opts = PropagationOptions::default()
            .with_method(method)
            .with_sampling(Sampling::Point);
        let plan = Plan::new_1d(g, g, kern, opts).unwrap();
        let out = run1(&plan, &slit);
        let e = rel_l2(&out, &want);
        eprintln!("fresnel slit {method:?}: rel L2 {e:e}");
        // Measured 2.27e-3 (fft) and 2.27e-3 (tf): the slit's edges are not band-limited.
        assert!(e <= 5e-3, "{method:?}: {e:e}");
    }
}

/// For a smooth, compact field both the sampled-kernel convolution and the band-limited angular
/// spectrum approximate the same continuous convolution; their agreement checks each kernel's
/// transfer function against its spatial form (1D RSD: `jπH₀(2πqz)` against `e^{jkr}/r`; 1D RS-I:
/// `e^{j2πqz}` against `(jkz/2r)H₁(kr)`; 2D RSD: `j e^{j2πqz}/q`).
#[test]
fn asm_matches_fft_for_smooth_fields() {
    let (lam, dx) = (1.0, 0.25);
    for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
        // 1D: Gaussian of width 6λ on a 128λ window, z = 20λ.
        let n = 512;
        let g = Grid1::centered(n, dx).unwrap();
        let xs = g.coords();
        let f = Array1::from_shape_fn(n, |j| Complex64::new((-(xs[j] / 6.0).powi(2)).exp(), 0.0));
        let kern = Kernel::new(kind, lam, 20.0, Direction::Forward).unwrap();
        let run = |method| {
            let opts = PropagationOptions::default()
                .with_method(method)
                .with_sampling(Sampling::Point);
            run1(&Plan::new_1d(g, g, kern, opts).unwrap(), &f)
        };
        let (a, b) = (run(PropagationMethod::Fft), run(PropagationMethod::Asm));
        let e = rel_l2(
            a.slice(ndarray::s![128..384]),
            b.slice(ndarray::s![128..384]),
        );
        eprintln!("1D {kind:?}: fft vs asm {e:e}");
        // Measured <= 4.4e-15 (round-off): the two discretisations agree for this field.
        assert!(e < 1e-12, "1D {kind:?}: {e:e}");
    }
    // 2D RSD and RS-I: Gaussian of width 3λ on a 32λ window, z = 8λ.
    let n = 128;
    let g = Grid2::square(n, dx).unwrap();
    let xs = g.x.coords();
    let f = Array2::from_shape_fn((n, n), |(i, j)| {
        Complex64::new((-(xs[i] * xs[i] + xs[j] * xs[j]) / 9.0).exp(), 0.0)
    });
    for kind in [KernelKind::Rsd, KernelKind::Rs1] {
        let kern = Kernel::new(kind, lam, 8.0, Direction::Forward).unwrap();
        let run = |method| {
            let opts = PropagationOptions::default()
                .with_method(method)
                .with_sampling(Sampling::Point);
            run2(&Plan::new_2d(g, g, kern, opts).unwrap(), &f)
        };
        let (a, b) = (run(PropagationMethod::Fft), run(PropagationMethod::Asm));
        let c = ndarray::s![32..96, 32..96];
        let e = rel_l2(a.slice(c), b.slice(c));
        eprintln!("2D {kind:?}: fft vs asm {e:e}");
        assert!(e < 1e-12, "2D {kind:?}: {e:e}"); // measured <= 7.2e-15
    }
}
