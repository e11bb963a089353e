//! WDFs of 2D fields (4D arrays, slices) and the general WDF-domain kernel of paper Eqs. 3–4,
//! against the closed forms and identities of docs/closed_forms.md §1 and the spatial propagators.

use std::f64::consts::PI;

use ndarray::{Array1, Array2, s};
use nlos_core::math::special::fresnel_cs;
use nlos_core::metrics::{max_abs, max_abs_diff, max_rel_diff, rel_l2};
use nlos_core::propagation::kernel::{Direction, Kernel, KernelKind};
use nlos_core::wigner::ops::{fresnel_shear, rsd_propagate_wdf, rsd_propagate_wdf_direct};
use nlos_core::wigner::wdf1d::{Wdf, WdfOptions, wdf};
use nlos_core::wigner::wdf2d::{
    Wdf2Options, WdfKernelOptions, general_kernel, sample_operator, wdf2_axes,
    wdf2_nu_y_integrated, wdf2_slice, wdf4, wdf4_estimate_bytes,
};
use nlos_core::{
    Grid1, Grid2, NlosError, Plan, PropagationMethod, PropagationOptions, Propagator, Sampling,
};
use nlos_tests::Rng;
use num_complex::Complex64;

/// The brief's bound for the separable Gaussian against the product of the 1D closed forms,
/// relative to the peak: the Gaussians are windowed to ≤ e^{−28} and their spectra are ≤ e^{−28}
/// at the band edge, so only FFT rounding remains. Measured ≤ 8.7e-12 (the sheared Gaussian;
/// 2.4e-13 and 1.1e-13 for the others), so the brief's bound is 11× the largest.
const CLOSED_FORM_REL: f64 = 1e-10;
/// Exact discrete identities (marginals, slice vs 4D array, ν_y-integrated slice vs 1D WDF):
/// rounding of O(N²) sums and FFTs (measured ≤ 6.2e-16; bound 100×).
const IDENTITY_REL: f64 = 6e-14;
/// General kernel K of the identity operator on a Gaussian with s = 2.5Δ on 32 samples, max
/// error / peak of K·W against W. Not rounding: the odd sample pairs of `f f^H` come from a sinc
/// interpolation of the lag products along x, whose spectrum at the row Nyquist 1/(2Δ) is
/// e^{−π²s²/(4Δ²)} ≈ 2e-7 of its peak, and the window ends at 6.4 s (|f| ≈ 1.3e-9). Measured
/// 2.26e-9; 4.4x margin. (s = 3Δ measures 5.2e-8 on this window: the window truncation
/// dominates; a broadband random field 0.15, as the docs of `general_kernel` say.)
const KERNEL_IDENTITY_REL: f64 = 1e-8;
/// K of the band-limited Fresnel propagator (λz = 10Δ², same Gaussian): against the WDF of the
/// propagated field (the discrete identity, limited by the same interpolation; measured 3.84e-8)
/// and against `fresnel_shear` (paper Eq. 31 → the shear; measured 1.59e-8, while the WDF of the
/// propagated field itself differs from the shear by 4.1e-8 through the 32-sample window).
/// Relative to the peak; 2.6x margin over the larger.
const KERNEL_FRESNEL_REL: f64 = 1e-7;
/// ν-marginal of K(RSD)·W against |f ⊛ h|² of the spatial propagator (same point-sampled
/// kernel, Δ = λ/2, z = 5λ and 10λ), relative L2: the interpolation error above (measured
/// 1.93e-9 and 1.16e-9; the FFT-convolution route `rsd_propagate_wdf` measures 1.9e-6 at 10λ on
/// its own test case). 5x margin.
const KERNEL_RSD_MARGINAL_REL_L2: f64 = 1e-8;

fn gaussian_wdf(x: f64, nu: f64, s: f64) -> f64 {
    2.0 * s * PI.sqrt() * (-x * x / (s * s)).exp() * (-4.0 * PI * PI * s * s * nu * nu).exp()
}

/// `e^{−(x−x0)²/(2s²)} e^{j2πν0 x}` on a grid.
fn gaussian(grid: &Grid1, x0: f64, s: f64, nu0: f64) -> Array1<Complex64> {
    Array1::from_iter(grid.coords().into_iter().map(|x| {
        Complex64::from_polar(
            (-(x - x0).powi(2) / (2.0 * s * s)).exp(),
            2.0 * PI * nu0 * x,
        )
    }))
}

/// The outer product `f[iy, ix] = gy[iy]·gx[ix]`.
fn separable(gx: &Array1<Complex64>, gy: &Array1<Complex64>) -> Array2<Complex64> {
    Array2::from_shape_fn((gy.len(), gx.len()), |(i, j)| gy[i] * gx[j])
}

/// Largest difference of two 1D WDFs relative to the largest |value| of `b`, after checking the
/// axes agree.
fn wdf_rel(a: &Wdf, b: &Wdf) -> f64 {
    assert_eq!(a.values.dim(), b.values.dim());
    assert_eq!(a.axes(), b.axes());
    max_rel_diff(&a.values, &b.values)
}

#[test]
fn separable_gaussian_matches_product_of_closed_forms() {
    // s/Δ = 2.6 and 2.4: edges at 7.7 s and 7.5 s (|f| ≤ e^{−28}), spectra ≤ e^{−28} at 1/(2Δ).
    let (dx, dy) = (1.0e-3, 0.8e-3);
    let (sx, sy) = (2.6 * dx, 2.4 * dy);
    let grid = Grid2::new(
        Grid1::centered(40, dx).unwrap(),
        Grid1::centered(36, dy).unwrap(),
    );
    let f = separable(
        &gaussian(&grid.x, 0.0, sx, 0.0),
        &gaussian(&grid.y, 0.0, sy, 0.0),
    );
    let w = wdf4(f.view(), &grid, &Wdf2Options::default()).unwrap();
    assert_eq!(w.values.dim(), (36, 40, 72, 80));
    assert!((w.x.nu(0) + 0.5 / dx).abs() < 1e-9 * w.x.dnu_cycles_per_m.max(1.0));
    assert!((w.y.nu(0) + 0.5 / dy).abs() < 1e-9 * w.y.dnu_cycles_per_m.max(1.0));
    let exact = ndarray::Array4::from_shape_fn(w.values.dim(), |(iy, ix, p, q)| {
        gaussian_wdf(w.y.x(iy), w.y.nu(p), sy) * gaussian_wdf(w.x.x(ix), w.x.nu(q), sx)
    });
    let err = max_rel_diff(&w.values, &exact);
    eprintln!("separable gaussian 4D WDF: max error / peak {err:.2e}");
    assert!(err <= CLOSED_FORM_REL, "{err:e}");
}

#[test]
fn shifted_modulated_gaussian() {
    // Off-centre grids, shifted and modulated Gaussians: W(x − x0, y − y0, ν_x − ν_x0,
    // ν_y − ν_y0). The modulation moves the spectra toward the band edge (≤ e^{−24} there).
    let d = 1.0;
    let grid = Grid2::new(
        Grid1::new(40, d, 3.0).unwrap(),
        Grid1::new(36, d, -2.0).unwrap(),
    );
    let (sx, x0, nux) = (2.6, 4.0, 0.05);
    let (sy, y0, nuy) = (2.4, -2.8, -0.04);
    let f = separable(
        &gaussian(&grid.x, x0, sx, nux),
        &gaussian(&grid.y, y0, sy, nuy),
    );
    let w = wdf4(f.view(), &grid, &Wdf2Options::default()).unwrap();
    let exact = ndarray::Array4::from_shape_fn(w.values.dim(), |(iy, ix, p, q)| {
        gaussian_wdf(w.y.x(iy) - y0, w.y.nu(p) - nuy, sy)
            * gaussian_wdf(w.x.x(ix) - x0, w.x.nu(q) - nux, sx)
    });
    let err = max_rel_diff(&w.values, &exact);
    eprintln!("shifted/modulated gaussian 4D WDF: max error / peak {err:.2e}");
    assert!(err <= CLOSED_FORM_REL, "{err:e}");
}

#[test]
fn marginals_are_exact_for_any_field() {
    let mut rng = Rng::new(11);
    let grid = Grid2::new(
        Grid1::new(10, 0.3, 0.1).unwrap(),
        Grid1::new(7, 0.5, -0.2).unwrap(),
    );
    let f = rng.field2(7, 10);
    let intensity = f.mapv(|v| v.norm_sqr());
    for opts in [
        Wdf2Options::default(),
        Wdf2Options::default().with_alias_free(false),
        Wdf2Options::default().with_lag_window(Some(2)),
    ] {
        let w = wdf4(f.view(), &grid, &opts).unwrap();
        let err = max_rel_diff(&w.nu_marginal(), &intensity);
        eprintln!("ν-marginal vs |f|² ({opts:?}): {err:.2e}");
        assert!(err <= IDENTITY_REL, "{opts:?}: {err:e}");
    }
}

#[test]
fn space_marginal_of_gaussian_is_its_spectrum() {
    // |F(ν_x, ν_y)|² = 2πs_x² e^{−4π²s_x²ν_x²} · 2πs_y² e^{−4π²s_y²ν_y²} for the windowed
    // Gaussians of the closed-form test (band-limited, decaying to ≤ e^{−28}).
    let d = 1.0;
    let grid = Grid2::new(
        Grid1::centered(40, d).unwrap(),
        Grid1::centered(36, d).unwrap(),
    );
    let (sx, sy) = (2.6, 2.4);
    let f = separable(
        &gaussian(&grid.x, 0.0, sx, 0.0),
        &gaussian(&grid.y, 0.0, sy, 0.0),
    );
    let w = wdf4(f.view(), &grid, &Wdf2Options::default()).unwrap();
    let spec = |s: f64, nu: f64| 2.0 * PI * s * s * (-4.0 * PI * PI * s * s * nu * nu).exp();
    let exact = Array2::from_shape_fn(w.space_marginal().dim(), |(p, q)| {
        spec(sy, w.y.nu(p)) * spec(sx, w.x.nu(q))
    });
    let err = max_rel_diff(&w.space_marginal(), &exact);
    eprintln!("space marginal vs |F|²: {err:.2e}");
    assert!(err <= CLOSED_FORM_REL, "{err:e}");
}

#[test]
fn slice_equals_the_4d_array_slice() {
    let mut rng = Rng::new(12);
    let grid = Grid2::new(
        Grid1::centered(9, 0.7).unwrap(),
        Grid1::centered(6, 1.1).unwrap(),
    );
    let f = rng.field2(6, 9);
    for opts in [
        Wdf2Options::default(),
        Wdf2Options::default()
            .with_alias_free(false)
            .with_lag_window(Some(2)),
    ] {
        let w = wdf4(f.view(), &grid, &opts).unwrap();
        let (ax, ay) = wdf2_axes(&grid, &opts).unwrap();
        assert_eq!((ax, ay), (w.x, w.y));
        let mut worst = 0.0f64;
        for iy in 0..6 {
            for p in 0..w.values.dim().2 {
                let a = wdf2_slice(f.view(), &grid, iy, p, &opts).unwrap();
                let b = w.slice(iy, p).unwrap();
                assert_eq!(a.axes(), b.axes());
                let scale = max_abs(&w.values);
                let diff = max_abs_diff(&a.values, &b.values);
                worst = worst.max(diff / scale);
            }
        }
        eprintln!("slice vs 4D slice ({opts:?}): max diff / max|W| {worst:.2e}");
        assert!(worst <= IDENTITY_REL, "{opts:?}: {worst:e}");
    }
}

#[test]
fn nu_y_integrated_slice_is_the_1d_wdf_of_the_row() {
    let mut rng = Rng::new(13);
    let grid = Grid2::new(
        Grid1::centered(11, 0.4).unwrap(),
        Grid1::centered(8, 0.6).unwrap(),
    );
    let f = rng.field2(8, 11);
    for opts in [
        Wdf2Options::default(),
        Wdf2Options::default().with_lag_window(Some(3)),
    ] {
        let w = wdf4(f.view(), &grid, &opts).unwrap();
        let mut worst = 0.0f64;
        for iy in 0..8 {
            let row = wdf(f.row(iy), &grid.x, &opts.wdf1()).unwrap();
            let from_4d = w.nu_y_integrated(iy).unwrap();
            let direct = wdf2_nu_y_integrated(f.view(), &grid, iy, &opts).unwrap();
            // Σ_p of the separately computed slices: the identity without the 4D array.
            let mut summed = wdf2_slice(f.view(), &grid, iy, 0, &opts).unwrap();
            for p in 1..w.values.dim().2 {
                summed.values += &wdf2_slice(f.view(), &grid, iy, p, &opts).unwrap().values;
            }
            summed.values *= w.y.dnu_cycles_per_m;
            for other in [&from_4d, &direct, &summed] {
                worst = worst.max(wdf_rel(other, &row));
            }
        }
        eprintln!("ν_y-integrated slices vs 1D WDF of the row ({opts:?}): {worst:.2e}");
        assert!(worst <= IDENTITY_REL, "{opts:?}: {worst:e}");
    }
}

/// The band-limited Fresnel propagator matrix `h[o, i] = Δ ∫_{|ν|<1/(2Δ)} e^{−jπλzν²}
/// e^{j2πν(x_o − x_i)} dν` (the Fresnel transfer function on the input band, carrier dropped):
/// for band-limited inputs it gives the continuous Fresnel field at the output samples, so the
/// continuous shear (Eq. 9) applies without the aliasing of a point-sampled chirp.
/// `∫ e^{−jπλz(ν−x/λz)²} dν = [C(t) − jS(t)]/√(2λz)` with `t = √(2λz)(ν − x/(λz))`.
fn band_limited_fresnel(input: &Grid1, output: &Grid1, lambda_z: f64) -> Array2<Complex64> {
    let d = input.spacing();
    let a = (2.0 * lambda_z).sqrt();
    Array2::from_shape_fn((output.len(), input.len()), |(o, i)| {
        let x = output.coord(o) - input.coord(i);
        let (c1, s1) = fresnel_cs(a * (-0.5 / d - x / lambda_z));
        let (c2, s2) = fresnel_cs(a * (0.5 / d - x / lambda_z));
        let chirp = Complex64::cis(PI * x * x / lambda_z);
        chirp * Complex64::new(c2 - c1, -(s2 - s1)) * (d / a)
    })
}

#[test]
fn kernel_of_identity_reproduces_the_wdf() {
    let grid = Grid1::centered(32, 1.0).unwrap();
    let h = Array2::from_shape_fn((32, 32), |(o, i)| {
        Complex64::new(if o == i { 1.0 } else { 0.0 }, 0.0)
    });
    let k = general_kernel(h.view(), &grid, &grid, &WdfKernelOptions::default()).unwrap();
    assert_eq!(k.values.dim(), (32, 64, 32, 64));
    let f = gaussian(&grid, 0.5, 2.5, 0.03);
    let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    let err = wdf_rel(&k.apply(&w).unwrap(), &w);
    eprintln!("K(identity)·W vs W, gaussian s = 2.5Δ: {err:.2e}");
    assert!(err <= KERNEL_IDENTITY_REL, "{err:e}");
    // Reported, not bounded: the band-limited reconstruction does not hold for broadband input.
    let f = Rng::new(14).field1(32);
    let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    let err = wdf_rel(&k.apply(&w).unwrap(), &w);
    eprintln!("K(identity)·W vs W, random (broadband) field: {err:.2e}");
    assert!(err > KERNEL_IDENTITY_REL);
}

#[test]
fn kernel_of_fresnel_reproduces_the_shear() {
    let (d, wavelength) = (1e-6, 1e-6);
    let grid = Grid1::centered(32, d).unwrap();
    let lambda_z = 10.0 * d * d;
    let h = band_limited_fresnel(&grid, &grid, lambda_z);
    let k = general_kernel(h.view(), &grid, &grid, &WdfKernelOptions::default()).unwrap();
    let f = gaussian(&grid, 0.0, 2.5 * d, 0.0);
    let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    let out = k.apply(&w).unwrap();
    let of_field = wdf(h.dot(&f).view(), &grid, &WdfOptions::default()).unwrap();
    let sheared = fresnel_shear(&w, wavelength, lambda_z / wavelength).unwrap();
    let (e_field, e_shear) = (wdf_rel(&out, &of_field), wdf_rel(&out, &sheared));
    eprintln!(
        "Fresnel K (λz = 10Δ²): vs WDF of h·f {e_field:.2e}, vs shear {e_shear:.2e} \
         (WDF of h·f vs shear {:.2e})",
        wdf_rel(&of_field, &sheared)
    );
    assert!(e_field <= KERNEL_FRESNEL_REL, "{e_field:e}");
    assert!(e_shear <= KERNEL_FRESNEL_REL, "{e_shear:e}");
    // The kernel concentrates on the shear line: for ν_o = ν_i it is a discrete δ along
    // x_i = x_o − λzν (paper Eq. 31). At the centre row and ν = 0 the input weight peaks at x_o.
    let (o, p) = (16, 32);
    assert!(k.output.nu(p).abs() <= 1e-9 * k.output.dnu_cycles_per_m);
    let row = k.values.slice(s![o, p, .., p]);
    let peak = (0..row.len())
        .max_by(|&a, &b| row[a].abs().total_cmp(&row[b].abs()))
        .unwrap();
    assert_eq!(peak, o);
}

#[test]
fn kernel_of_rsd_reproduces_the_propagated_intensity() {
    let wavelength = 1e-6;
    let d = wavelength / 2.0;
    let grid = Grid1::centered(32, d).unwrap();
    let f = gaussian(&grid, 0.0, 2.5 * d, 0.0);
    let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    for z in [5.0 * wavelength, 10.0 * wavelength] {
        let kernel = Kernel::new(KernelKind::Rsd, wavelength, z, Direction::Forward).unwrap();
        let h = sample_operator(&kernel, &grid, &grid);
        let kk = general_kernel(h.view(), &grid, &grid, &WdfKernelOptions::default()).unwrap();
        let marginal = kk.apply(&w).unwrap().nu_marginal();
        let options = PropagationOptions::default()
            .with_method(PropagationMethod::Fft)
            .with_sampling(Sampling::Point);
        let plan = Plan::new_1d(grid, grid, kernel, options).unwrap();
        let fo = Propagator::new(&plan)
            .unwrap()
            .propagate_1d(f.view())
            .unwrap();
        let a: Vec<Complex64> = marginal.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        let b: Vec<Complex64> = fo
            .iter()
            .map(|v| Complex64::new(v.norm_sqr(), 0.0))
            .collect();
        let err = rel_l2(&a, &b);
        eprintln!(
            "RSD K z = {:.0}λ: ν-marginal vs |f ⊛ h|², rel L2 {err:.2e}",
            z / wavelength
        );
        assert!(err <= KERNEL_RSD_MARGINAL_REL_L2, "z {z}: {err:e}");
    }
}

#[test]
fn memory_refusals_name_the_estimate() {
    // 256² samples: 256²·512² f64 ≈ 137 GB, refused under the default 2 GiB before allocating.
    let grid = Grid2::square(256, 1.0).unwrap();
    let f = Array2::<Complex64>::zeros((256, 256));
    let opts = Wdf2Options::default();
    let est = wdf4_estimate_bytes(&grid, &opts).unwrap();
    assert!(est > opts.max_bytes);
    match wdf4(f.view(), &grid, &opts) {
        Err(NlosError::TooLarge {
            needed_bytes,
            limit_bytes,
            ..
        }) => assert_eq!((needed_bytes, limit_bytes), (est, opts.max_bytes)),
        other => panic!("expected TooLarge, got {other:?}"),
    }
    // A small field under a small configured limit: refused, with the estimate in the message;
    // accepted at a limit equal to the estimate.
    let grid = Grid2::square(16, 1.0).unwrap();
    let f = Rng::new(15).field2(16, 16);
    let small = Wdf2Options::default().with_max_bytes(1 << 20);
    let est = wdf4_estimate_bytes(&grid, &small).unwrap();
    assert!(est > small.max_bytes, "{est}");
    let e = wdf4(f.view(), &grid, &small).unwrap_err();
    let msg = e.to_string();
    eprintln!("refusal: {msg}");
    assert!(matches!(e, NlosError::TooLarge { .. }));
    assert!(
        msg.contains(&est.to_string()) && msg.contains("1048576"),
        "{msg}"
    );
    let exact = Wdf2Options::default().with_max_bytes(est);
    assert!(wdf4(f.view(), &grid, &exact).is_ok());
    let tiny = Wdf2Options::default().with_max_bytes(100);
    assert!(matches!(
        wdf2_slice(f.view(), &grid, 0, 0, &tiny),
        Err(NlosError::TooLarge { .. })
    ));
    assert!(matches!(
        wdf2_nu_y_integrated(f.view(), &grid, 0, &tiny),
        Err(NlosError::TooLarge { .. })
    ));
    // The kernel: n⁴ values, 512²·1024² f64 for n = 512, refused under the default limit.
    let g = Grid1::centered(512, 1.0).unwrap();
    let h = Array2::<Complex64>::zeros((512, 512));
    let e = general_kernel(h.view(), &g, &g, &WdfKernelOptions::default()).unwrap_err();
    assert!(matches!(e, NlosError::TooLarge { .. }), "{e}");
    let g = Grid1::centered(8, 1.0).unwrap();
    let h = Array2::<Complex64>::zeros((8, 8));
    let e = general_kernel(
        h.view(),
        &g,
        &g,
        &WdfKernelOptions::default().with_max_bytes(1000),
    )
    .unwrap_err();
    assert!(matches!(e, NlosError::TooLarge { .. }), "{e}");
}

#[test]
fn bad_inputs_are_errors() {
    let grid = Grid2::new(
        Grid1::centered(5, 1.0).unwrap(),
        Grid1::centered(4, 1.0).unwrap(),
    );
    let opts = Wdf2Options::default();
    let mut f = Rng::new(16).field2(4, 5);
    // Shape mismatch and empty.
    let wrong = Array2::<Complex64>::zeros((5, 4));
    assert!(matches!(
        wdf4(wrong.view(), &grid, &opts),
        Err(NlosError::ShapeMismatch { .. })
    ));
    let empty = Array2::<Complex64>::zeros((0, 5));
    assert!(matches!(
        wdf4(empty.view(), &grid, &opts),
        Err(NlosError::Empty { .. })
    ));
    // Index out of range.
    let (_, ay) = wdf2_axes(&grid, &opts).unwrap();
    let n_nu_y = wdf4(f.view(), &grid, &opts).unwrap().values.dim().2;
    let e = wdf2_slice(f.view(), &grid, 4, 0, &opts).unwrap_err();
    assert!(
        matches!(e, NlosError::InvalidParameter { .. }) && e.to_string().contains("iy"),
        "{e}"
    );
    let e = wdf2_slice(f.view(), &grid, 0, n_nu_y, &opts).unwrap_err();
    assert!(
        matches!(e, NlosError::InvalidParameter { .. }) && e.to_string().contains("ν_y"),
        "{e}"
    );
    assert!(ay.nu(n_nu_y - 1) < 0.5);
    assert!(wdf2_nu_y_integrated(f.view(), &grid, 9, &opts).is_err());
    let w = wdf4(f.view(), &grid, &opts).unwrap();
    assert!(w.slice(4, 0).is_err() && w.slice(0, n_nu_y).is_err() && w.nu_y_integrated(4).is_err());
    // Lag window of 0 samples.
    let zero_window = Wdf2Options::default().with_lag_window(Some(0));
    assert!(matches!(
        wdf4(f.view(), &grid, &zero_window),
        Err(NlosError::InvalidParameter { .. })
    ));
    // Non-finite.
    f[[2, 3]] = Complex64::new(f64::NAN, 0.0);
    for r in [
        wdf4(f.view(), &grid, &opts).map(|_| ()),
        wdf2_slice(f.view(), &grid, 0, 0, &opts).map(|_| ()),
        wdf2_nu_y_integrated(f.view(), &grid, 0, &opts).map(|_| ()),
    ] {
        match r {
            Err(NlosError::NonFinite { index, .. }) => assert_eq!(index, vec![2, 3]),
            other => panic!("expected NonFinite, got {other:?}"),
        }
    }
    // The kernel: shape, empty, non-finite, and a WDF on other axes.
    let g = Grid1::centered(6, 1.0).unwrap();
    let ko = WdfKernelOptions::default();
    let h = Array2::<Complex64>::zeros((6, 5));
    assert!(matches!(
        general_kernel(h.view(), &g, &g, &ko),
        Err(NlosError::ShapeMismatch { .. })
    ));
    let h = Array2::<Complex64>::zeros((0, 6));
    assert!(matches!(
        general_kernel(h.view(), &g, &g, &ko),
        Err(NlosError::Empty { .. })
    ));
    let mut h = Array2::<Complex64>::eye(6);
    h[[1, 4]] = Complex64::new(0.0, f64::INFINITY);
    assert!(matches!(
        general_kernel(h.view(), &g, &g, &ko),
        Err(NlosError::NonFinite { .. })
    ));
    let h = Array2::<Complex64>::eye(6);
    let k = general_kernel(h.view(), &g, &g, &ko).unwrap();
    let other = Grid1::centered(6, 2.0).unwrap();
    let sig = Rng::new(17).field1(6);
    let w_other = wdf(sig.view(), &other, &WdfOptions::default()).unwrap();
    assert!(matches!(
        k.apply(&w_other),
        Err(NlosError::InvalidParameter { .. })
    ));
    let w_short = wdf(
        sig.slice(s![..5]),
        &Grid1::centered(5, 1.0).unwrap(),
        &WdfOptions::default(),
    )
    .unwrap();
    assert!(matches!(
        k.apply(&w_short),
        Err(NlosError::ShapeMismatch { .. })
    ));
    let mut w_nan = wdf(sig.view(), &g, &WdfOptions::default()).unwrap();
    w_nan.values[[0, 0]] = f64::NAN;
    assert!(matches!(k.apply(&w_nan), Err(NlosError::NonFinite { .. })));
    // The identity kernel on the 6-sample grid keeps the ν-marginal (|f|²) of the even pairs:
    // row 0's lags use only the pair (0, 0), exact for any input.
    let w = wdf(sig.view(), &g, &WdfOptions::default()).unwrap();
    let m = k.apply(&w).unwrap().nu_marginal();
    assert!((m[0] - sig[0].norm_sqr()).abs() <= IDENTITY_REL * sig[0].norm_sqr());
}

/// The direct compensated x-sum of Eq. 8 against the spatial RSD propagator (the FFT route's
/// test case: Gaussian s = 3λ, Δ = λ/4, N = 256), relative L2 of the ν-marginal. The FFT route
/// measures 1.9e-6 at z = 10λ (its docs); the direct sum removes the FFT's column-relative
/// rounding, leaving the rounding of the WDFs themselves: measured 1.35e-11 (z = 10λ) and
/// 2.20e-11 (20λ) against 1.90e-6 and 5.29e-7 for the FFT route. 4.5x margin.
const RSD_DIRECT_REL_L2: f64 = 1e-10;

#[test]
fn direct_x_sum_rsd_wdf_beats_the_fft_route() {
    let wavelength = 1e-6;
    let d = wavelength / 4.0;
    let grid = Grid1::centered(256, d).unwrap();
    let f = gaussian(&grid, 0.0, 3.0 * wavelength, 0.0);
    for z in [10.0 * wavelength, 20.0 * wavelength] {
        let kernel = Kernel::new(KernelKind::Rsd, wavelength, z, Direction::Forward).unwrap();
        let options = PropagationOptions::default()
            .with_method(PropagationMethod::Fft)
            .with_sampling(Sampling::Point);
        let plan = Plan::new_1d(grid, grid, kernel, options).unwrap();
        let fo = Propagator::new(&plan)
            .unwrap()
            .propagate_1d(f.view())
            .unwrap();
        let b: Vec<Complex64> = fo
            .iter()
            .map(|v| Complex64::new(v.norm_sqr(), 0.0))
            .collect();
        let err = |w: &Wdf| {
            let a: Vec<Complex64> = w
                .nu_marginal()
                .iter()
                .map(|&v| Complex64::new(v, 0.0))
                .collect();
            rel_l2(&a, &b)
        };
        let opts = WdfOptions::default();
        let direct = rsd_propagate_wdf_direct(f.view(), &grid, wavelength, z, &opts).unwrap();
        let fft = rsd_propagate_wdf(f.view(), &grid, wavelength, z, &opts).unwrap();
        let (ed, ef) = (err(&direct), err(&fft));
        eprintln!(
            "RSD WDF z = {:.0}λ: direct x-sum rel L2 {ed:.2e}, FFT x-convolution {ef:.2e}",
            z / wavelength
        );
        assert!(
            ed <= RSD_DIRECT_REL_L2 && ed < ef,
            "z {z}: {ed:e} vs {ef:e}"
        );
    }
}
