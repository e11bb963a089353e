//! The FFT convolution is the same discrete sum as the direct (compensated f64) reference: they
//! must agree to round-off on seeded random fields of odd, even and prime sizes, 1D and 2D,
//! forward and backward, for off-centre output windows of other sizes.

use nlos_core::metrics::rel_l2;
use nlos_core::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator, Sampling};
use nlos_core::{Direction, Grid1, Grid2, Kernel, KernelKind};
use nlos_tests::Rng;

/// f64 FFT vs direct sum: the issue asks for 1e-12 relative (a fixed requirement). Round-off of a
/// length-P FFT pair is about `ε·log2 P` ≈ 2e-15 for P ≤ 4096, far below.
const FFT_VS_DIRECT: f64 = 1e-12;
/// The tight bound beside the issue's: measured rel L2 ≤ 2.4e-15 over every case here (1D and
/// 2D, all kernels, both directions, point and cell sampling), bound 21×.
const FFT_VS_DIRECT_MEASURED: f64 = 5e-14;
// The tight bound implies the issue's.
const _: () = assert!(FFT_VS_DIRECT_MEASURED <= FFT_VS_DIRECT);

const LAMBDA: f64 = 0.5e-6;

fn options(method: PropagationMethod, sampling: Sampling) -> PropagationOptions {
    PropagationOptions::default()
        .with_method(method)
        .with_sampling(sampling)
}

#[test]
fn one_d_all_kernels_sizes_windows_directions() {
    let mut rng = Rng::new(7);
    let dx = 0.2e-6;
    // (n_in, n_out, output centre in spacings): odd, even, prime, 1, non-integer offsets.
    let cases: &[(usize, usize, f64)] = &[
        (1, 1, 0.0),
        (2, 3, 0.5),
        (7, 7, 0.0),
        (16, 9, -3.0),
        (31, 64, 10.25),
        (97, 97, 0.0),
        (128, 50, -40.7),
        (257, 101, 300.0),
    ];
    for &kind in &[KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
        for &dir in &[Direction::Forward, Direction::Backward] {
            for &(ni, no, c) in cases {
                for &(z, sampling) in &[(5e-6, Sampling::Point), (0.05e-6, Sampling::Cell)] {
                    let gin = Grid1::centered(ni, dx).unwrap();
                    let gout = gin.window(no, c * dx).unwrap();
                    let kern = Kernel::new(kind, LAMBDA, z, dir).unwrap();
                    let f = rng.field1(ni);
                    let run = |m| {
                        let plan = Plan::new_1d(gin, gout, kern, options(m, sampling)).unwrap();
                        Propagator::new(&plan)
                            .unwrap()
                            .propagate_1d(f.view())
                            .unwrap()
                    };
                    let (a, b) = (run(PropagationMethod::Fft), run(PropagationMethod::Direct));
                    let e = rel_l2(&a, &b);
                    assert!(
                        e <= FFT_VS_DIRECT_MEASURED,
                        "{kind:?} {dir:?} n_in={ni} n_out={no} c={c} z={z}: {e:e}"
                    );
                }
            }
        }
    }
}

#[test]
fn two_d_sizes_windows_directions() {
    let mut rng = Rng::new(11);
    let (dx, dy) = (0.25e-6, 0.3e-6);
    // (ny_in, nx_in, ny_out, nx_out, cy, cx) in spacings.
    let cases: &[(usize, usize, usize, usize, f64, f64)] = &[
        (1, 1, 1, 1, 0.0, 0.0),
        (5, 7, 5, 7, 0.0, 0.0),
        (16, 16, 16, 16, 0.0, 0.0),
        (13, 17, 8, 11, 3.0, -2.5),
        (31, 29, 23, 37, -20.0, 15.0),
        (2, 19, 3, 4, 0.5, 9.0),
        // Several blocks in each of the engine's passes, the last of each partial: 70 input
        // rows (chunks of 32), 100 padded columns (blocks of 32), 37 output rows (blocks of 32).
        (70, 45, 37, 56, 6.0, -3.5),
        // More output rows than input rows (each column block's region holds the output's),
        // with several blocks again.
        (37, 56, 70, 45, -6.0, 3.5),
        // Centred (the folded, even kernel spectrum) over three column blocks, the last
        // partial, visited from both ends inward.
        (61, 45, 61, 45, 0.0, 0.0),
    ];
    for &kind in &[KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
        for &dir in &[Direction::Forward, Direction::Backward] {
            for &(niy, nix, noy, nox, cy, cx) in cases {
                for &(z, sampling) in &[(4e-6, Sampling::Point), (0.05e-6, Sampling::Cell)] {
                    let gin = Grid2::new(
                        Grid1::centered(nix, dx).unwrap(),
                        Grid1::centered(niy, dy).unwrap(),
                    );
                    let gout = Grid2::new(
                        gin.x.window(nox, cx * dx).unwrap(),
                        gin.y.window(noy, cy * dy).unwrap(),
                    );
                    let kern = Kernel::new(kind, LAMBDA, z, dir).unwrap();
                    let f = rng.field2(niy, nix);
                    let run = |m| {
                        let plan = Plan::new_2d(gin, gout, kern, options(m, sampling)).unwrap();
                        Propagator::new(&plan)
                            .unwrap()
                            .propagate_2d(f.view())
                            .unwrap()
                    };
                    let (a, b) = (run(PropagationMethod::Fft), run(PropagationMethod::Direct));
                    let e = rel_l2(&a, &b);
                    assert!(
                        e <= FFT_VS_DIRECT_MEASURED,
                        "{kind:?} {dir:?} in=({niy},{nix}) out=({noy},{nox}) c=({cy},{cx}) z={z}: {e:e}"
                    );
                }
            }
        }
    }
}

#[test]
fn backward_is_the_conjugate_kernel() {
    // Backward propagation of f equals the conjugate of forward propagation of conj(f).
    let mut rng = Rng::new(3);
    let g = Grid2::square(24, 0.3e-6).unwrap();
    let f = rng.field2(24, 24);
    let kf = Kernel::new(KernelKind::Rsd, LAMBDA, 3e-6, Direction::Forward).unwrap();
    let run = |k: Kernel, x: &ndarray::Array2<num_complex::Complex64>| {
        let plan = Plan::new_2d(g, g, k, options(PropagationMethod::Fft, Sampling::Auto)).unwrap();
        Propagator::new(&plan)
            .unwrap()
            .propagate_2d(x.view())
            .unwrap()
    };
    let back = run(kf.reversed(), &f);
    let fwd_conj = run(kf, &f.mapv(|c| c.conj())).mapv(|c| c.conj());
    // Measured 1.1e-15.
    assert!(rel_l2(&back, &fwd_conj) < FFT_VS_DIRECT_MEASURED);
}
