//! Honest PSF measures (issue 14, item 3): the band a focused field carries, with the kernel's
//! `1/q` weights divided out (`covered_band`), against the effective numerical aperture of the
//! aperture's visible angles (`effective_na`), and the FWHM against the diffraction limit
//! `0.886 λ/(2 NA(x_t, z))` — on and off axis, inside and outside the wall, computed from the
//! library's PSF and from a PSF summed directly (no FFT).

use nlos_core::analysis::aperture::{Aperture, Wall};
use nlos_core::analysis::psf::{CoveredBand, PointTarget};
use nlos_core::analysis::psf::{
    Psf, PsfPlane, PsfSetup, bandwidth, covered_band, effective_na, resolution,
};
use nlos_core::{
    Direction, Grid1, Grid2, Kernel, KernelKind, Plan, PropagationMethod, PropagationOptions,
    Propagator,
};
use num_complex::Complex64;

/// The paper's wavelength λ_c (m) and wall spacing (m).
const LAMBDA: f64 = 0.04;
const SPACING: f64 = 0.01;
/// Covered ν_x half width vs NA_eff/λ: measured 0.998–1.042 on the paper's wall (the largest
/// off the wall, where the visible edge is at grazing angles), 0.962–1.010 on the small
/// aperture of the direct-sum test, bound 6 %.
const BAND_REL: f64 = 0.06;
/// FWHM vs 0.886 λ/(2 NA_eff): measured 0.932–1.047 (a sampled FWHM of 2–9 wall spacings,
/// interpolated linearly; 0.973–1.019 on the small aperture), bound 8 %.
const FWHM_REL: f64 = 0.08;
/// The same measures from the FFT PSF and from the direct sum (one discrete sum, rounding
/// apart): relative.
const DIRECT_REL: f64 = 1e-9;

/// A PSF window of 201 × 201 samples centred on the target (so that a focus outside the wall
/// is inside its window).
fn window(n: usize, x: f64, y: f64) -> Grid2 {
    Grid2::new(
        Grid1::new(n, SPACING, x).unwrap(),
        Grid1::new(n, SPACING, y).unwrap(),
    )
}

fn measures(p: &Psf, wall: &Wall) -> (CoveredBand, f64, f64, f64) {
    let c = covered_band(p, LAMBDA).unwrap();
    let t = wall.transmission().unwrap();
    let na = effective_na(&wall.grid, t.view(), p.target).unwrap();
    let fwhm = resolution(p)
        .unwrap()
        .fwhm_x_m
        .expect("FWHM inside the window");
    (c, na.na_x / LAMBDA, fwhm, na.fwhm_x_m(LAMBDA))
}

#[test]
fn covered_band_and_resolution_track_the_effective_aperture_on_and_off_axis() {
    let wall = Wall::full_square(201, SPACING).unwrap();
    let mut last: Option<(f64, f64, f64)> = None;
    for &(x, z) in &[
        (0.0, 0.5),
        (0.0, 1.0),
        (0.0, 2.0),
        (0.4, 2.0),
        (0.8, 2.0),
        (1.2, 2.0),
        (2.0, 2.0),
        (0.5, 1.0),
        (1.0, 1.0),
        (1.5, 1.0),
    ] {
        let setup = PsfSetup {
            wall: wall.clone(),
            wavelength_m: LAMBDA,
            window: Some(window(201, x, 0.0)),
        };
        let p = PsfPlane::new(&setup, z).unwrap().psf(x, 0.0).unwrap();
        let (c, na_nu, fwhm, limit) = measures(&p, &wall);
        let old = bandwidth(&p).unwrap();
        println!(
            "x_t {x} m, z {z} m: covered half width {:.3} cycles/m vs NA_eff/λ {na_nu:.3} \
             (ratio {:.3}); equivalent radius {:.3}; FWHM {fwhm:.4} m vs 0.886λ/(2NA_eff) \
             {limit:.4} m (ratio {:.3}); old: 10 % half width {:.3}, 95 % radius {:.3}",
            c.nu_x_half_width_cycles_per_m,
            c.nu_x_half_width_cycles_per_m / na_nu,
            c.equivalent_radius_cycles_per_m,
            fwhm / limit,
            old.nu_x_half_width_cycles_per_m,
            old.radial_radius_cycles_per_m,
        );
        assert!(
            (c.nu_x_half_width_cycles_per_m / na_nu - 1.0).abs() < BAND_REL,
            "x {x} z {z}: band {} vs NA/λ {na_nu}",
            c.nu_x_half_width_cycles_per_m
        );
        assert!(
            (fwhm / limit - 1.0).abs() < FWHM_REL,
            "x {x} z {z}: FWHM {fwhm} vs {limit}"
        );
        // At z = 2 m, moving off axis (the first row of the sweep at that depth on): the
        // covered band and its equivalent radius shrink and the FWHM grows (the paper's
        // "a smaller region is covered off-centre"), while the old 95 % energy radius grows
        // (the kernel's bright rim near |ν| = 1/λ), the wrong way.
        if z == 2.0 {
            let now = (
                c.nu_x_half_width_cycles_per_m,
                c.equivalent_radius_cycles_per_m,
                old.radial_radius_cycles_per_m,
            );
            if let Some(prev) = last
                && x > 0.0
            {
                assert!(
                    now.0 < prev.0 && now.1 < prev.1,
                    "x {x}: {now:?} vs {prev:?}"
                );
                assert!(now.2 > prev.2, "x {x}: old radius {} vs {}", now.2, prev.2);
            }
            last = Some(now);
        }
        // Centred on axis.
        if x == 0.0 {
            let (lo, hi) = c.nu_x_band_cycles_per_m;
            assert!((lo + hi).abs() < 1e-6 * hi, "({lo}, {hi})");
        }
    }
}

#[test]
fn the_measures_of_a_directly_summed_psf_agree() {
    // A 41 × 41 wall at 1 cm with a smaller square aperture (a circular one focuses to the Airy
    // FWHM 1.029 λ/(2NA), measured 0.0390 m against 1.029·0.0338/0.886 = 0.0393 m on axis:
    // 0.886 is the square's factor); targets on axis, off axis and beyond the aperture's edge;
    // the PSF summed directly (compensated f64, no FFT) on a window about each.
    let grid = Grid2::square(41, SPACING).unwrap();
    let wall = Wall::new(grid, Aperture::Square { half_side_m: 0.155 });
    let t = wall.transmission().unwrap();
    let z = 0.3;
    for &x in &[0.0, 0.1, 0.3] {
        let win = window(61, x, 0.0);
        let setup = PsfSetup {
            wall: wall.clone(),
            wavelength_m: LAMBDA,
            window: Some(win),
        };
        let p = PsfPlane::new(&setup, z).unwrap().psf(x, 0.0).unwrap();
        let h = Kernel::new(KernelKind::Rsd, LAMBDA, z, Direction::Forward).unwrap();
        let captured = ndarray::Array2::from_shape_fn(grid.shape(), |(i, j)| {
            h.eval2(grid.x.coord(j) - x, grid.y.coord(i)) * t[[i, j]]
        });
        let plan = Plan::new_2d(
            grid,
            win,
            h.reversed(),
            PropagationOptions::default().with_method(PropagationMethod::Direct),
        )
        .unwrap();
        let field = Propagator::new(&plan)
            .unwrap()
            .propagate_2d(captured.view())
            .unwrap();
        let direct = Psf {
            intensity: field.mapv(|v: Complex64| v.norm_sqr()),
            field,
            ..p.clone()
        };
        let (a, na_nu, fa, limit) = measures(&p, &wall);
        let (b, _, fb, _) = measures(&direct, &wall);
        let rel = |u: f64, v: f64| (u - v).abs() / v.abs().max(1e-300);
        println!(
            "x_t {x} m: covered half width {:.3} (direct {:.3}) vs NA_eff/λ {na_nu:.3}; FWHM \
             {fa:.4} (direct {fb:.4}) vs {limit:.4} m",
            a.nu_x_half_width_cycles_per_m, b.nu_x_half_width_cycles_per_m
        );
        assert!(
            rel(
                a.nu_x_half_width_cycles_per_m,
                b.nu_x_half_width_cycles_per_m
            ) < DIRECT_REL
        );
        assert!(
            rel(
                a.equivalent_radius_cycles_per_m,
                b.equivalent_radius_cycles_per_m
            ) < DIRECT_REL
        );
        assert!(rel(fa, fb) < DIRECT_REL, "{fa} vs {fb}");
        // A small wall: the same physics within the same bounds.
        assert!(
            (b.nu_x_half_width_cycles_per_m / na_nu - 1.0).abs() < BAND_REL,
            "x {x}: {} vs {na_nu}",
            b.nu_x_half_width_cycles_per_m
        );
        assert!(
            (fb / limit - 1.0).abs() < FWHM_REL,
            "x {x}: {fb} vs {limit}"
        );
    }
}

#[test]
fn effective_na_is_the_on_axis_na_and_refuses_bad_input() {
    let wall = Wall::full_square(201, SPACING).unwrap();
    let t = wall.transmission().unwrap();
    let na = effective_na(&wall.grid, t.view(), PointTarget::on_axis(1.0)).unwrap();
    let want = (1.005f64 / 1.0).atan().sin();
    assert!((na.na_x - want).abs() < 1e-12 && (na.na_y - want).abs() < 1e-12);
    assert!(
        (na.fwhm_x_m(LAMBDA) - 0.886 * LAMBDA / (2.0 * want)).abs() < 1e-15,
        "{na:?}"
    );
    let closed = ndarray::Array2::<f64>::zeros(wall.grid.shape());
    assert!(effective_na(&wall.grid, closed.view(), PointTarget::on_axis(1.0)).is_err());
    assert!(effective_na(&wall.grid, t.view(), PointTarget::on_axis(-1.0)).is_err());
    assert!(
        effective_na(
            &wall.grid,
            t.slice(ndarray::s![..3, ..]),
            PointTarget::on_axis(1.0)
        )
        .is_err()
    );
}

#[test]
fn fine_profiles_resolve_the_fwhm_the_wall_grid_draws_as_a_triangle() {
    use nlos_core::analysis::psf::{fine_profile_x, profile_fwhm};
    // The paper's wall, on axis at 0.5 m: a 2 cm FWHM on the 1 cm grid.
    let wall = Wall::full_square(201, SPACING).unwrap();
    let setup = PsfSetup {
        wall: wall.clone(),
        wavelength_m: LAMBDA,
        window: None,
    };
    let target = PointTarget::on_axis(0.5);
    let (xs, v) = fine_profile_x(&setup, target, 0.05, 8).unwrap();
    assert!(
        xs.windows(2)
            .all(|w| (w[1] - w[0] - SPACING / 8.0).abs() < 1e-12),
        "spacing"
    );
    let fine = profile_fwhm(&xs, &v).unwrap();
    // Reference: the same focus summed directly at the fine positions (no FFT), x only.
    let t = wall.transmission().unwrap();
    let h = Kernel::new(KernelKind::Rsd, LAMBDA, target.z_m, Direction::Forward).unwrap();
    let g = wall.grid;
    let direct: Vec<f64> = xs
        .iter()
        .map(|&x| {
            let mut acc = Complex64::new(0.0, 0.0);
            for i in 0..g.y.len() {
                for j in 0..g.x.len() {
                    if t[[i, j]] > 0.0 {
                        let (wx, wy) = (g.x.coord(j), g.y.coord(i));
                        acc += h.eval2(wx, wy) * h.eval2(x - wx, -wy).conj();
                    }
                }
            }
            acc.norm_sqr()
        })
        .collect();
    let m = direct.iter().fold(0.0f64, |a, &b| a.max(b));
    let direct: Vec<f64> = direct.iter().map(|d| d / m).collect();
    let worst = v
        .iter()
        .zip(&direct)
        .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()));
    let coarse = resolution(&PsfPlane::new(&setup, 0.5).unwrap().psf(0.0, 0.0).unwrap())
        .unwrap()
        .fwhm_x_m
        .unwrap();
    let na = effective_na(&wall.grid, t.view(), target).unwrap();
    println!(
        "on axis, z 0.5 m: FWHM {:.5} m (profile at Δ/8; max |profile − direct sum| {worst:.1e}) \
         vs {coarse:.5} m on the wall's samples; diffraction limit {:.5} m",
        fine,
        na.fwhm_x_m(LAMBDA)
    );
    assert!(worst < 1e-9, "{worst}");
    let direct_fwhm = profile_fwhm(&xs, &direct).unwrap();
    assert!((fine - direct_fwhm).abs() < 1e-9, "{fine} vs {direct_fwhm}");
    // The fine FWHM is closer to the diffraction limit than the coarse one.
    let lim = na.fwhm_x_m(LAMBDA);
    assert!(
        (fine - lim).abs() < (coarse - lim).abs(),
        "{fine} {coarse} {lim}"
    );
    assert!(fine_profile_x(&setup, target, 0.05, 0).is_err());
    assert!(fine_profile_x(&setup, target, -1.0, 4).is_err());
}
