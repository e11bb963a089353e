//! WDF-domain operators (paper Eqs. 8, 9, 17; docs/equations.md §2.8) against the spatial
//! propagators and closed forms.

use std::f64::consts::PI;

use ndarray::{Array1, Array2};
use nlos_core::metrics::{max_rel_diff, rel_l2};
use nlos_core::propagation::kernel::{Direction, Kernel, KernelKind};
use nlos_core::wigner::ops::{
    convolve_x, fresnel_shear, fresnel_shear_report, multiply_aperture, rsd_propagate_wdf,
};
use nlos_core::wigner::wdf1d::{Wdf, WdfOptions, wdf};
use nlos_core::{
    Grid1, NlosError, Plan, PropagationMethod, PropagationOptions, Propagator, Sampling,
};
use nlos_tests::Rng;
use num_complex::Complex64;

/// Fresnel-by-shear against the spatial Fresnel propagator. The Gaussian is sampled and
/// windowed to e^{−30}, so only FFT rounding remains (measured 3.0e-16; bound 100×).
const SHEAR_VS_PROPAGATOR_REL_L2: f64 = 3e-14;
/// Sheared WDF of f vs the WDF of the propagated field (both discrete WDFs of well-sampled,
/// well-windowed Gaussians, exact to e^{−30} terms and rounding), relative to the peak
/// (measured 4.9e-15; bound 100×).
const SHEAR_VS_WDF_REL_MAX: f64 = 5e-13;
/// Shear of a shifted Gaussian's WDF vs the closed form (brief's bound): the discrete WDF matches
/// the closed form to ~1e-13 and the Fourier shift of a Gaussian column is exact to rounding
/// (measured 3.0e-15; bound 100×).
const SHEAR_CLOSED_FORM_REL_MAX: f64 = 3e-13;
/// Everything stays inside the window by construction (the output beam is ~e^{−60} at the ends;
/// measured escaped |W| fraction 3.2e-15; bound 100×).
const SHEAR_ESCAPED_MAX: f64 = 3e-13;
/// RSD by Eq. 8 (ν-marginal of the discrete convolution of discrete WDFs) vs the spatial RSD
/// propagator, relative L2: the bound. Not rounding-level: the kernel WDF's interference
/// terms (max |W_h| ~ 2e5) cancel in the FFT x-convolution, whose rounding is relative to each
/// column's maximum. Measured 5.29e-7 for this case (N = 256, Δ = λ/4, z = 20λ, s = 3λ), so the
/// bound has a 1.9x margin; measured 1.9e-6 at z = 10λ, 1.6e-7 at 40λ; a direct x-sum gives
/// ~1.2e-8 (the floor from the WDFs' own rounding).
const RSD_EQ8_REL_L2: f64 = 1e-6;
/// Multiplication theorem on smooth Gaussians: exact discrete identity up to the difference
/// between upsampling the product and multiplying the upsamplings (e^{−30} here) and rounding
/// (measured 5.0e-12 relative to the peak; rounding of length-M FFT convolutions of rows).
const MULTIPLY_REL_MAX: f64 = 1e-10;

fn gaussian(grid: &Grid1, x0: f64, s: f64, nu0: f64) -> Array1<Complex64> {
    Array1::from_iter(grid.coords().into_iter().map(|x| {
        let e = (-(x - x0) * (x - x0) / (2.0 * s * s)).exp();
        Complex64::from_polar(e, 2.0 * PI * nu0 * x)
    }))
}

fn spatial(
    kind: KernelKind,
    grid: Grid1,
    f: &Array1<Complex64>,
    wavelength: f64,
    z: f64,
) -> Array1<Complex64> {
    let kernel = Kernel::new(kind, wavelength, z, Direction::Forward).unwrap();
    let plan = Plan::new_1d(
        grid,
        grid,
        kernel,
        PropagationOptions::default()
            .with_method(PropagationMethod::Fft)
            .with_sampling(Sampling::Point),
    )
    .unwrap();
    Propagator::new(&plan)
        .unwrap()
        .propagate_1d(f.view())
        .unwrap()
}

/// Δ = λ = 1 µm, N = 512, Gaussian s = 8Δ (spectrum ~e^{−36} at 0.12/Δ), λz = 1250Δ² (beam
/// width ~26Δ at z; the sampled chirp's local frequency over the used offsets stays below 0.4/Δ).
struct FresnelSetup {
    grid: Grid1,
    f: Array1<Complex64>,
    wavelength: f64,
    z: f64,
}

fn fresnel_setup() -> FresnelSetup {
    let d = 1e-6;
    let wavelength = 1e-6;
    let grid = Grid1::centered(512, d).unwrap();
    let f = gaussian(&grid, 0.0, 8.0 * d, 0.0);
    FresnelSetup {
        grid,
        f,
        wavelength,
        z: 1250.0 * d * d / wavelength,
    }
}

#[test]
fn fresnel_shear_matches_spatial_propagator() {
    let FresnelSetup {
        grid,
        f,
        wavelength,
        z,
    } = fresnel_setup();
    let wi = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    let (wo, report) = fresnel_shear_report(&wi, wavelength, z).unwrap();
    let g = spatial(KernelKind::Fresnel, grid, &f, wavelength, z);
    let intensity = g.mapv(|v| v.norm_sqr());
    let err = rel_l2(&wo.nu_marginal(), &intensity);
    eprintln!("fresnel shear marginal vs propagator: rel L2 {err:.3e}; report {report:?}");
    assert!(err <= SHEAR_VS_PROPAGATOR_REL_L2, "rel L2 {err:e}");
    assert!(
        report.escaped_abs_fraction <= SHEAR_ESCAPED_MAX,
        "{report:?}"
    );
    // The beam spreads: the peak intensity drops by the factor s/s(z) ≈ 1/3.26.
    let peak = intensity.iter().fold(0.0f64, |m, &v| m.max(v));
    assert!((0.2..0.4).contains(&peak), "peak {peak}");

    let wg = wdf(g.view(), &grid, &WdfOptions::default()).unwrap();
    let err2 = max_rel_diff(&wo.values, &wg.values);
    eprintln!("fresnel shear vs WDF of propagated field: rel max {err2:.3e}");
    assert!(err2 <= SHEAR_VS_WDF_REL_MAX, "rel max {err2:e}");
}

#[test]
fn shear_of_shifted_gaussian_matches_closed_form() {
    let d = 1e-6;
    let wavelength = 0.8e-6;
    let grid = Grid1::centered(384, d).unwrap();
    let (s, x0) = (6.0 * d, -40.0 * d);
    let z = 900.0 * d * d / wavelength;
    let f = gaussian(&grid, x0, s, 0.0);
    let wi = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    let wo = fresnel_shear(&wi, wavelength, z).unwrap();
    let closed = Array2::from_shape_fn(wo.values.dim(), |(i, q)| {
        let (x, nu) = (wo.x(i), wo.nu(q));
        let u = x - wavelength * z * nu - x0;
        2.0 * s * PI.sqrt() * (-u * u / (s * s)).exp() * (-4.0 * PI * PI * s * s * nu * nu).exp()
    });
    let err = max_rel_diff(&wo.values, &closed);
    eprintln!("shear vs closed form: rel max {err:.3e}");
    assert!(err <= SHEAR_CLOSED_FORM_REL_MAX, "rel max {err:e}");
    // Nothing is sheared: z → tiny keeps the WDF (a sanity check that the shift is the shear).
    let same = fresnel_shear(&wi, wavelength, 1e-30).unwrap();
    assert!(max_rel_diff(&same.values, &wi.values) <= SHEAR_CLOSED_FORM_REL_MAX);
}

#[test]
fn shear_reports_escaped_energy() {
    // A window too small for the sheared beam: a sizeable part must be reported as escaped.
    let d = 1e-6;
    let grid = Grid1::centered(96, d).unwrap();
    let f = gaussian(&grid, 0.0, 4.0 * d, 0.0);
    let wi = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    let (_, report) = fresnel_shear_report(&wi, 1e-6, 2000.0 * d * d / 1e-6).unwrap();
    eprintln!("small window: {report:?}");
    assert!(report.escaped_abs_fraction > 0.1, "{report:?}");
    assert!(report.escaped_energy_fraction > 0.1, "{report:?}");
}

#[test]
fn rsd_by_eq8_matches_spatial_propagator() {
    let wavelength = 1e-6;
    let d = wavelength / 4.0;
    let grid = Grid1::centered(256, d).unwrap();
    let z = 20.0 * wavelength;
    let f = gaussian(&grid, 0.0, 3.0 * wavelength, 0.0);
    let wo = rsd_propagate_wdf(f.view(), &grid, wavelength, z, &WdfOptions::default()).unwrap();
    let g = spatial(KernelKind::Rsd, grid, &f, wavelength, z);
    let intensity = g.mapv(|v| v.norm_sqr());
    let err = rel_l2(&wo.nu_marginal(), &intensity);
    eprintln!("RSD Eq. 8 marginal vs propagator: rel L2 {err:.3e}");
    assert!(err <= RSD_EQ8_REL_L2, "rel L2 {err:e}");
}

#[test]
fn multiplication_theorem_on_gaussians() {
    let d = 1.0;
    let grid = Grid1::centered(256, d).unwrap();
    let t = gaussian(&grid, 10.0, 20.0, 0.0);
    let f = gaussian(&grid, -5.0, 12.0, 0.05);
    let tf = &t * &f;
    let opts = WdfOptions::default();
    let wt = wdf(t.view(), &grid, &opts).unwrap();
    let wf = wdf(f.view(), &grid, &opts).unwrap();
    let want = wdf(tf.view(), &grid, &opts).unwrap();
    let got = multiply_aperture(&wf, &wt).unwrap();
    let err = max_rel_diff(&got.values, &want.values);
    eprintln!("multiplication theorem: rel max {err:.3e}");
    assert!(err <= MULTIPLY_REL_MAX, "rel max {err:e}");
    // Symmetric in its arguments.
    let swapped = multiply_aperture(&wt, &wf).unwrap();
    assert!(max_rel_diff(&swapped.values, &want.values) <= MULTIPLY_REL_MAX);
}

#[test]
fn convolve_x_of_deltas_is_linear_and_weighted() {
    // Unit columns at rows 2 and 3 (Δx = 0.5): the linear convolution sits at row 5 with weight
    // Δx, on the axis x0 = x0_i + x0_h, length n_i + n_h − 1, with no wrap-around.
    let mk = |n: usize, row: usize, x0: f64| {
        let mut v = Array2::zeros((n, 4));
        v.row_mut(row).fill(1.0);
        Wdf {
            values: v,
            x0_m: x0,
            dx_m: 0.5,
            nu0_cycles_per_m: -1.0,
            dnu_cycles_per_m: 0.5,
        }
    };
    let o = convolve_x(&mk(6, 2, 1.0), &mk(4, 3, -2.0)).unwrap();
    assert_eq!(o.values.dim(), (9, 4));
    assert!((o.x0_m + 1.0).abs() < 1e-15);
    for ((i, _), &v) in o.values.indexed_iter() {
        let want = if i == 5 { 0.5 } else { 0.0 };
        assert!((v - want).abs() < 1e-14, "row {i}: {v}");
    }
}

#[test]
fn bad_inputs_are_errors() {
    let mut rng = Rng::new(7);
    let g8 = Grid1::centered(8, 1e-6).unwrap();
    let g9 = Grid1::centered(9, 1e-6).unwrap();
    let opts = WdfOptions::default();
    let w8 = wdf(rng.field1(8).view(), &g8, &opts).unwrap();
    let w9 = wdf(rng.field1(9).view(), &g9, &opts).unwrap();
    for (lam, z) in [
        (0.0, 1.0),
        (-1e-6, 1.0),
        (f64::NAN, 1.0),
        (1e-6, 0.0),
        (1e-6, -1.0),
        (1e-6, f64::INFINITY),
    ] {
        assert!(matches!(
            fresnel_shear(&w8, lam, z),
            Err(NlosError::InvalidParameter { .. })
        ));
        assert!(matches!(
            rsd_propagate_wdf(rng.field1(8).view(), &g8, lam, z, &opts),
            Err(NlosError::InvalidParameter { .. })
        ));
    }
    // 8 and 9 samples: different ν counts (M = 15 vs 18 → fast lengths 15, 18).
    assert!(matches!(
        convolve_x(&w8, &w9),
        Err(NlosError::ShapeMismatch { .. } | NlosError::InvalidParameter { .. })
    ));
    assert!(matches!(
        multiply_aperture(&w8, &w9),
        Err(NlosError::ShapeMismatch { .. })
    ));
    let mut other = w8.clone();
    other.dx_m *= 2.0;
    assert!(matches!(
        convolve_x(&w8, &other),
        Err(NlosError::InvalidParameter { .. })
    ));
    let mut other = w8.clone();
    other.dnu_cycles_per_m *= 1.5;
    assert!(matches!(
        convolve_x(&w8, &other),
        Err(NlosError::InvalidParameter { .. })
    ));
    assert!(matches!(
        multiply_aperture(&w8, &other),
        Err(NlosError::InvalidParameter { .. })
    ));
    let mut other = w8.clone();
    other.x0_m += 1e-6;
    assert!(matches!(
        multiply_aperture(&w8, &other),
        Err(NlosError::InvalidParameter { .. })
    ));
    let mut other = w8.clone();
    other.values[[0, 0]] = f64::NAN;
    assert!(matches!(
        fresnel_shear(&other, 1e-6, 1.0),
        Err(NlosError::NonFinite { .. })
    ));
    assert!(matches!(
        rsd_propagate_wdf(rng.field1(5).view(), &g8, 1e-6, 1.0, &opts),
        Err(NlosError::ShapeMismatch { .. })
    ));
}
