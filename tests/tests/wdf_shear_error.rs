//! The predicted error of the WDF-domain Fresnel propagation (paper Eq. 9,
//! `nlos_core::wigner::ops::fresnel_shear`; issue 12) against an independent reference: the
//! continuous WDF of the exactly propagated field (the closed-form Fresnel integral of Gaussians
//! on carriers, `nlos_core::closed_forms::fresnel_gaussian_1d`) at the output's sample points,
//! summed directly over every lag in f64 (no FFT, no upsampling, no shift). Over a sweep of single
//! Gaussians and pairs on carriers up to 0.35/Δ, widths from the band limit to a quarter of the
//! window, windows of 100 to 256 samples and shifts of a tenth of a sample to tens of samples,
//! the measured error never exceeds the prediction; where the x-aliased share is large enough to
//! matter, the prediction is not vacuous (measured/predicted ≥ 0.05 somewhere), and the pairs
//! whose cross terms alias most get no number but a reason.

use std::f64::consts::TAU;

use ndarray::{Array1, Array2};
use nlos_core::closed_forms::fresnel_gaussian_1d;
use nlos_core::metrics::rel_l2;
use nlos_core::wigner::error::{shear_predicted_error, x_aliased_fraction};
use nlos_core::wigner::ops::fresnel_shear;
use nlos_core::wigner::wdf1d::{Wdf, WdfOptions, wdf, wdf_direct};
use nlos_core::{Complex64, Grid1};

const DX: f64 = 1e-3;
const WAVELENGTH: f64 = 0.5e-3;

/// A sum of Gaussians `(centre, sigma, carrier)` (m, m, cycles/m), unit amplitude each.
type Field = Vec<(f64, f64, f64)>;

fn at(field: &Field, x: f64, z: Option<f64>) -> Complex64 {
    field
        .iter()
        .map(|&(a, s, c)| match z {
            Some(z) => fresnel_gaussian_1d(x, a, s, c, WAVELENGTH, z),
            None => Complex64::from_polar((-(x - a) * (x - a) / (2.0 * s * s)).exp(), TAU * c * x),
        })
        .sum()
}

/// The continuous WDF of the propagated field at the output's samples, summed directly over
/// every lag where the field is not negligible (`wdf_direct`: no FFT, no upsampling, no shift).
fn reference(field: &Field, z: f64, axes: &Wdf) -> Array2<f64> {
    let (nx, nn) = axes.values.dim();
    wdf_direct(|x| at(field, x, Some(z)), &axes.axes(), nx, nn, 4 * nx)
        .unwrap()
        .values
}

/// The sweep: (name, window samples, field, z).
fn cases() -> Vec<(String, usize, Field, f64)> {
    let mut out = Vec::new();
    // Narrowest width at carrier c that keeps the spectrum within the band to ~e^{-50}.
    let s_min = |c: f64| 1.7 / (0.5 / DX - c.abs());
    for &(n, c, s_mul) in &[
        (100usize, 0.0, 1.0),
        (128, 0.0, 2.0),
        (128, 100.0, 1.0),
        (160, 200.0, 1.0),
        (192, -300.0, 1.0),
        (256, 350.0, 1.0),
        (128, 150.0, 3.0),
    ] {
        let s = s_min(c) * s_mul;
        for &z in &[2e-3, 0.013, 0.05] {
            out.push((
                format!("gauss n {n} c {c} s {s:.4}"),
                n,
                vec![(0.0, s, c)],
                z,
            ));
        }
    }
    for &(n, c, s) in &[
        (192usize, 100.0, 6e-3),
        (192, 150.0, 6e-3),
        (192, 180.0, 6e-3),
        (192, 200.0, 6e-3),
        (192, 220.0, 6e-3),
        (256, 230.0, 8e-3),
        (192, 260.0, 7e-3),
        (192, 300.0, 9e-3),
    ] {
        for &z in &[1e-3, 0.011, 0.04] {
            let a = 0.018;
            out.push((
                format!("pair n {n} c ±{c} s {s}"),
                n,
                vec![(-a, s, -c), (a, s, c)],
                z,
            ));
        }
    }
    // Same carrier, two positions (the cross term oscillates along ν, not x); and a beam that
    // leaves the window (what leaves is not an error).
    out.push((
        "pair same carrier".into(),
        160,
        vec![(-0.02, 5e-3, 120.0), (0.02, 5e-3, 120.0)],
        0.03,
    ));
    out.push(("leaving".into(), 128, vec![(0.03, 6e-3, 250.0)], 0.2));
    out
}

#[test]
fn shear_error_within_prediction() {
    let mut worst: f64 = 0.0;
    let mut best_aliased: f64 = 0.0;
    let mut unavailable = 0;
    let mut rows = Vec::new();
    for (name, n, field, z) in cases() {
        let grid = Grid1::centered(n, DX).unwrap();
        let f: Array1<Complex64> = grid.coords().iter().map(|&x| at(&field, x, None)).collect();
        let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
        let o = fresnel_shear(&w, WAVELENGTH, z).unwrap();
        let want = reference(&field, z, &o);
        let err = rel_l2(o.values.iter().copied(), want.iter().copied());
        let p = shear_predicted_error(f.view(), &grid, &WdfOptions::default(), WAVELENGTH, z, &o)
            .unwrap();
        let line = format!(
            "{name:32} z {z:<6} E {:.2e} S {:.2} measured {err:.3e} predicted {}",
            p.x_aliased_fraction,
            p.shift_factor,
            p.relative_l2.map_or_else(
                || format!("none ({})", p.unavailable.clone().unwrap()),
                |v| format!("{v:.3e}")
            )
        );
        eprintln!("{line}");
        match p.relative_l2 {
            Some(pred) => {
                assert!(err <= pred, "{line}");
                worst = worst.max(err / pred);
                if p.aliasing > 1e3 * p.rounding {
                    best_aliased = best_aliased.max(err / pred);
                }
            }
            None => {
                unavailable += 1;
                // No number only where the aliased share makes the bound exceed the output.
                assert!(p.x_aliased_fraction > 1e-3, "{line}");
            }
        }
        rows.push(line);
    }
    eprintln!(
        "{} cases, worst measured/predicted {worst:.3}, aliasing-dominated best {best_aliased:.3}, \
         {unavailable} without a number",
        rows.len()
    );
    assert!(
        best_aliased >= 0.05,
        "aliasing bound vacuous: best ratio {best_aliased}"
    );
    assert!(
        unavailable >= 1,
        "the strongly aliased pairs should get no number"
    );
}

#[test]
fn x_aliased_fraction_of_two_carriers() {
    // Two narrow lines ±c apart: the cross pairs (half of Moyal's (P₁+P₂)²) alias iff 2c ≥ 1/(2Δ).
    let n = 256;
    let grid = Grid1::centered(n, DX).unwrap();
    let line = |c: f64| -> Array1<Complex64> {
        grid.coords()
            .iter()
            .map(|&x| {
                let e = (-(x / 0.015).powi(2) / 2.0).exp();
                Complex64::from_polar(e, TAU * c * x) + Complex64::from_polar(e, -TAU * c * x)
            })
            .collect()
    };
    let lo = x_aliased_fraction(line(150.0).view());
    let hi = x_aliased_fraction(line(350.0).view());
    assert!(lo < 1e-12, "{lo}");
    assert!((hi - 0.5).abs() < 1e-3, "{hi}");
    // One line alone never aliases.
    let one: Array1<Complex64> = grid
        .coords()
        .iter()
        .map(|&x| Complex64::from_polar((-(x / 0.015).powi(2) / 2.0).exp(), TAU * 350.0 * x))
        .collect();
    assert!(x_aliased_fraction(one.view()) < 1e-12);
}

#[test]
fn closed_form_matches_the_spatial_fresnel_propagator() {
    use nlos_core::propagation::kernel::{Direction, Kernel, KernelKind};
    use nlos_core::{Plan, PropagationMethod, PropagationOptions, Propagator};
    let grid = Grid1::centered(512, DX).unwrap();
    let field: Field = vec![(-0.02, 6e-3, -150.0), (0.03, 8e-3, 200.0)];
    let z = 0.05;
    let f: Array1<Complex64> = grid.coords().iter().map(|&x| at(&field, x, None)).collect();
    let kernel = Kernel::new(KernelKind::Fresnel, WAVELENGTH, z, Direction::Forward).unwrap();
    let plan = Plan::new_1d(
        grid,
        grid,
        kernel,
        PropagationOptions::default().with_method(PropagationMethod::FresnelTf),
    )
    .unwrap();
    let g = Propagator::new(&plan)
        .unwrap()
        .propagate_1d(f.view())
        .unwrap();
    // Up to the carrier e^{jkz}, which the closed form leaves out.
    let carrier = Complex64::cis(TAU * z / WAVELENGTH);
    let want: Vec<Complex64> = grid
        .coords()
        .iter()
        .map(|&x| at(&field, x, Some(z)) * carrier)
        .collect();
    let err = rel_l2(g.iter().copied(), want.iter().copied());
    eprintln!("closed form vs spatial Fresnel: {err:.3e}");
    assert!(err < 1e-9, "{err}");
}
