//! The paper's NLOS analysis (sections 3–4, docs/equations.md §4): apertures, illumination,
//! PSF and lateral resolution, Fresnel focusing error and the Fig. 4 WDF maps, aperture coding
//! and the spatial-sampling criterion.
//!
//! Grids: the paper's 2 m wall at 1 cm (201 × 201) with λ = 4 cm where the figure being checked
//! needs it; coarser or smaller walls where a test allows (said per test), to keep the run short.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use ndarray::Array2;
use nlos_core::analysis::aperture::{
    Aperture, CodingStudy, Wall, aperture_coding, open_extent, open_fraction,
};
use nlos_core::analysis::focus_error::{
    FocusErrorCase, WdfErrorStudy, focus_error, wdf_error_maps,
};
use nlos_core::analysis::illumination::{ForwardModel, Illumination, Surface, TargetScene};
use nlos_core::analysis::psf::{
    FRAUNHOFER_FWHM_FACTOR, PointTarget, PsfPlane, PsfSetup, ResolutionMapSpec, bandwidth,
    numerical_aperture_frequency, psf, resolution, resolution_map,
};
use nlos_core::analysis::sampling::{SamplingStudy, sampling_criterion};
use nlos_core::analysis::targets::LetterTarget;
use nlos_core::metrics::max_rel_diff;
use nlos_core::{
    Direction, Grid1, Grid2, Kernel, KernelKind, NlosError, Plan, PropagationMethod,
    PropagationOptions, Propagator,
};
use num_complex::Complex64;

/// The paper's wavelength λ_c (m).
const LAMBDA: f64 = 0.04;
/// The paper's wall spacing (m).
const SPACING: f64 = 0.01;
/// Samples per side of the paper's 2 m wall at 1 cm.
const WALL_N: usize = 201;

/// Far-field FWHM vs `0.886 λ z / D`: the bound. At z = 10 D the paraxial phase error
/// over the aperture is ~kD⁴/(8z³)-small and the sampled sinc² is resolved by ~35 samples.
const FRAUNHOFER_REL: f64 = 0.05;
/// The tight bound beside the issue's: measured |ratio − 1| = 1.4e-3 in x and y, bound 14×.
const FRAUNHOFER_MEASURED_REL: f64 = 0.02;
// The tight bound implies the issue's.
const _: () = assert!(FRAUNHOFER_MEASURED_REL <= FRAUNHOFER_REL);
/// On-axis ν_x half width at 10 % power vs NA/λ: the bound (the numpy check gave
/// 23.9, 18.9, 11.9 cycles/m against 22.4, 17.7, 11.2, i.e. 6–7 % above).
const NA_BAND_REL: f64 = 0.10;
/// The tight check beside the bound: the measured ratios half width / (NA/λ) at
/// z = 0.5, 1 and 2 m (a systematic excess of the 10 %-power half width over NA/λ, not an
/// error that shrinks), each to be reproduced within `NA_BAND_RATIO_SLACK`.
const NA_BAND_RATIO_MEASURED: [f64; 3] = [1.074, 1.080, 1.084];
/// Slack on each measured ratio (measured to three decimals): 0.003, 3–4 % of the excess itself.
const NA_BAND_RATIO_SLACK: f64 = 0.003;
/// PSF by the FFT propagator vs the direct compensated sum: both are the same discrete sum, so
/// only FFT rounding remains (relative to the PSF peak). Measured 6.4e-16, bound 47×.
const PSF_DIRECT_REL_MAX: f64 = 3e-14;
/// Open fraction of a random aperture: within 3 binomial standard deviations of 1 − p.
const OPEN_FRACTION_SIGMAS: f64 = 3.0;
/// k_max may "increase" by at most this relative amount between depths and still count as not
/// increasing: the energy radius moves in steps of one padded frequency bin (~0.25 cycles/m).
const KMAX_STEP_TOL: f64 = 0.02;
/// ν_max of the library (rustfft, padding to `fast_len(2n)`, FFT convolutions) against a direct
/// f64 sum of paper Eqs. 18–19 and a naive DFT at 3n bins per axis (relative): two samplings of
/// one continuous spectrum, so the disc edges differ by a fraction of a bin (0.23 cycles/m).
/// Measured ≤ 2.4e-3 (0.030 cycles/m, uniform at Z = 1 m), bound 4×.
const KMAX_DIRECT_REL: f64 = 1e-2;
/// E with two illuminations, each divided by |u(x_t, y_t)|: the same field up to rounding.
/// Measured ≤ 3.3e-16 (the peak losses agree exactly), bound 30×.
const SCALAR_U_REL: f64 = 1e-14;

fn paper_wall() -> Wall {
    Wall::full_square(WALL_N, SPACING).expect("wall")
}

fn letters(grid: &Grid2) -> Array2<f64> {
    LetterTarget::nlos(1.2, 0.4).albedo(grid).expect("letters")
}

#[test]
fn far_field_fwhm_matches_fraunhofer() {
    // A 1.01 m wall (101 samples at 1 cm) at z = 10 m ≈ 10 D: FWHM ≈ 35 samples.
    let wall = Wall::full_square(101, SPACING).unwrap();
    let t = wall.transmission().unwrap();
    let (dx, dy) = open_extent(&wall.grid, t.view());
    let setup = PsfSetup {
        wall,
        wavelength_m: LAMBDA,
        window: None,
    };
    let z = 10.0;
    let r = resolution(&psf(&setup, PointTarget::on_axis(z)).unwrap()).unwrap();
    let est_x = FRAUNHOFER_FWHM_FACTOR * LAMBDA * z / dx;
    let est_y = FRAUNHOFER_FWHM_FACTOR * LAMBDA * z / dy;
    let (fx, fy) = (r.fwhm_x_m.unwrap(), r.fwhm_y_m.unwrap());
    println!(
        "far field z = {z} m, D = {dx} m: FWHM x {fx:.5} y {fy:.5} m vs 0.886 λz/D {est_x:.5} m \
         (ratio {:.4}, {:.4}); peak at ({:.2e}, {:.2e}) m",
        fx / est_x,
        fy / est_y,
        r.peak.x_m,
        r.peak.y_m
    );
    for (got, est, axis) in [(fx, est_x, "x"), (fy, est_y, "y")] {
        let dev = (got / est - 1.0).abs();
        assert!(dev < FRAUNHOFER_MEASURED_REL, "{axis}: {got} vs {est}");
    }
    assert!(r.peak.x_m.abs() < SPACING && r.peak.y_m.abs() < SPACING);
}

#[test]
fn on_axis_bandwidth_matches_numerical_aperture() {
    // The paper's 2 m wall at 1 cm, λ = 4 cm (Fig. 3b).
    let setup = PsfSetup {
        wall: paper_wall(),
        wavelength_m: LAMBDA,
        window: None,
    };
    for (iz, z) in [0.5, 1.0, 2.0].into_iter().enumerate() {
        let p = psf(&setup, PointTarget::on_axis(z)).unwrap();
        let b = bandwidth(&p).unwrap();
        let r = resolution(&p).unwrap();
        let na = numerical_aperture_frequency(1.0, z, LAMBDA).unwrap();
        let half = b.nu_x_half_width_cycles_per_m;
        println!(
            "z = {z} m: nu_x half width at 10 % power {half:.2} cycles/m, radial 95 % energy \
             radius {:.2} cycles/m, NA/λ {na:.2} (ratio {:.3}); FWHM x {:.4} m, \
             0.886 λz/D {:.4} m",
            b.radial_radius_cycles_per_m,
            half / na,
            r.fwhm_x_m.unwrap_or(f64::NAN),
            FRAUNHOFER_FWHM_FACTOR * LAMBDA * z / 2.01
        );
        assert!(
            (half / na - 1.0).abs() < NA_BAND_REL,
            "z {z}: {half} vs {na}"
        );
        assert!(
            (half / na - NA_BAND_RATIO_MEASURED[iz]).abs() <= NA_BAND_RATIO_SLACK,
            "z {z}: ratio {} vs measured {}",
            half / na,
            NA_BAND_RATIO_MEASURED[iz]
        );
        // Centred band for an on-axis target.
        let (lo, hi) = b.nu_x_band_cycles_per_m;
        assert!((lo + hi).abs() < 1e-6 * hi, "band ({lo}, {hi}) not centred");
    }
}

#[test]
fn fwhm_grows_off_axis() {
    // The paper's wall, z = 2 m (FWHM ≈ 3.5 samples on axis).
    let setup = PsfSetup {
        wall: paper_wall(),
        wavelength_m: LAMBDA,
        window: None,
    };
    let spec = ResolutionMapSpec {
        xs_m: vec![0.0, 0.4, 0.8],
        ys_m: vec![0.0],
        depths_m: vec![2.0],
    };
    let map = resolution_map(&setup, &spec).unwrap();
    let mut last = 0.0;
    for (ix, x) in spec.xs_m.iter().enumerate() {
        let s = map.get(0, 0, ix).unwrap();
        let fx = s.resolution.fwhm_x_m.unwrap();
        println!(
            "x_t = {x} m, z = 2 m: FWHM x {fx:.4} m, y {:.4} m, ratio to 0.886 λz/D {:.3}, \
             peak x {:.4} m",
            s.resolution.fwhm_y_m.unwrap_or(f64::NAN),
            s.ratio_x().unwrap(),
            s.resolution.peak.x_m
        );
        assert!(fx > last, "FWHM did not grow at x_t = {x}: {fx} <= {last}");
        last = fx;
    }
}

#[test]
fn psf_equals_direct_reference() {
    // A small case: 21 × 21 wall at 1 cm with a circular aperture, an off-axis target, and an
    // offset 15 × 13 output window.
    let grid = Grid2::square(21, SPACING).unwrap();
    let wall = Wall::new(grid, Aperture::Circle { radius_m: 0.08 });
    let window = Grid2::new(
        Grid1::new(15, SPACING, 0.02).unwrap(),
        Grid1::new(13, SPACING, -0.01).unwrap(),
    );
    let setup = PsfSetup {
        wall: wall.clone(),
        wavelength_m: LAMBDA,
        window: Some(window),
    };
    let target = PointTarget {
        x_m: 0.03,
        y_m: -0.02,
        z_m: 0.3,
    };
    let p = psf(&setup, target).unwrap();
    // Reference: T · h_z(· − x_t, · − y_t), then the direct compensated sum with h*_z.
    let t = wall.transmission().unwrap();
    let h = Kernel::new(KernelKind::Rsd, LAMBDA, target.z_m, Direction::Forward).unwrap();
    let captured = Array2::from_shape_fn(grid.shape(), |(i, j)| {
        h.eval2(grid.x.coord(j) - target.x_m, grid.y.coord(i) - target.y_m) * t[[i, j]]
    });
    let plan = Plan::new_2d(
        grid,
        window,
        h.reversed(),
        PropagationOptions::default().with_method(PropagationMethod::Direct),
    )
    .unwrap();
    let reference = Propagator::new(&plan)
        .unwrap()
        .propagate_2d(captured.view())
        .unwrap()
        .mapv(|v: Complex64| v.norm_sqr());
    let err = max_rel_diff(&p.intensity, &reference);
    println!("PSF (FFT) vs direct reference: max rel {err:.2e}");
    assert!(err < PSF_DIRECT_REL_MAX, "{err}");
}

#[test]
fn confocal_fresnel_error_is_smaller() {
    // The paper's wall and wavelength, the letters target, non-confocal point at the centre.
    let wall = paper_wall();
    let study = WdfErrorStudy {
        albedo: letters(&wall.grid),
        wall,
        wavelength_m: LAMBDA,
        depths_m: vec![0.5, 1.0, 2.0],
        line_y_m: 0.0,
        illumination_point_m: (0.0, 0.0),
    };
    let maps = wdf_error_maps(&study).unwrap();
    for m in &maps {
        println!(
            "z = {} m {:>12}: captured-field normalised L2 RSD vs Fresnel {:.3}; \
             |W_RSD − W_Fre| mean {:.4} max {:.3}",
            m.depth_m, m.illumination, m.captured_rel_l2, m.mean_abs_diff, m.max_abs_diff
        );
        // Normalised WDFs differ by at most 2; RSD and Fresnel do differ at these depths, and
        // the mean difference cannot exceed the largest.
        assert!(m.max_abs_diff <= 2.0 + 1e-12);
        assert!(m.mean_abs_diff > 0.0 && m.mean_abs_diff <= m.max_abs_diff);
        assert!(m.captured_rel_l2.is_finite());
    }
    for z in [0.5, 1.0] {
        let get = |name: &str| {
            maps.iter()
                .find(|m| m.depth_m == z && m.illumination == name)
                .unwrap()
        };
        let (c, n) = (get("confocal"), get("non-confocal"));
        assert!(c.mean_abs_diff < n.mean_abs_diff, "z {z}: WDF error maps");
        assert!(
            c.captured_rel_l2 < n.captured_rel_l2,
            "z {z}: confocal {} vs non-confocal {}",
            c.captured_rel_l2,
            n.captured_rel_l2
        );
    }
}

#[test]
fn fresnel_focusing_error_of_a_point() {
    // 101 × 101 wall at 2 cm (2 m wall, coarser than the paper: still λ/2), point targets.
    let wall = Wall::full_square(101, 0.02).unwrap();
    let setup = PsfSetup {
        wall,
        wavelength_m: LAMBDA,
        window: None,
    };
    let mut by_depth = Vec::new();
    for z in [0.5, 2.0] {
        for ill in [Illumination::confocal(), Illumination::center_point()] {
            let case = FocusErrorCase {
                target: PointTarget {
                    x_m: 0.3,
                    y_m: 0.0,
                    z_m: z,
                },
                focus_depth_m: None,
                illumination: ill.clone(),
            };
            let e = focus_error(&setup, &case).unwrap();
            println!(
                "z = {z} m, x_t = 0.3 m, {:>12}: |u(x_t)| {:.3e}, max|E| {:.3e}, peak shift \
                 ({:.4}, {:.4}) m, peak loss {:.3}, ‖E − E_RSD‖/‖E_RSD‖ {:.3}",
                ill.name(),
                e.illumination_at_target.norm(),
                e.error_peak.value.sqrt(),
                e.peak_shift_m.0,
                e.peak_shift_m.1,
                e.peak_loss,
                e.rel_l2_vs_rsd
            );
            assert!(e.peak_loss.is_finite() && e.peak_loss < 1.0);
            by_depth.push((z, e));
        }
    }
    for pair in by_depth.chunks(2) {
        // u(x_t, y_t) is a scalar factor of E: confocal and non-confocal differ only in scale.
        let (c, n) = (&pair[0].1, &pair[1].1);
        let sc = c.error_peak.value.sqrt() / c.illumination_at_target.norm();
        let sn = n.error_peak.value.sqrt() / n.illumination_at_target.norm();
        assert_relative_eq!(sc, sn, max_relative = SCALAR_U_REL);
        assert_abs_diff_eq!(c.peak_loss, n.peak_loss, epsilon = SCALAR_U_REL);
    }
    // The paraxial error shrinks with depth.
    let (near, far) = (&by_depth[0].1, &by_depth[2].1);
    assert!(near.peak_loss > far.peak_loss);
    assert!(near.rel_l2_vs_rsd > far.rel_l2_vs_rsd);
}

#[test]
fn random_aperture_open_fraction() {
    let grid = Grid2::square(WALL_N, SPACING).unwrap();
    let n = (WALL_N * WALL_N) as f64;
    for a in Aperture::paper_random_types(7) {
        let Aperture::Random {
            discard_fraction: p,
            ..
        } = a
        else {
            unreachable!()
        };
        let t = a.sample(&grid).unwrap();
        let f = open_fraction(t.view());
        let sigma = (p * (1.0 - p) / n).sqrt();
        println!(
            "random p = {p}: open fraction {f:.4} vs {:.4} ({:.2} sigma)",
            1.0 - p,
            (f - (1.0 - p)) / sigma
        );
        assert!((f - (1.0 - p)).abs() < OPEN_FRACTION_SIGMAS * sigma);
        assert!(t.iter().all(|&v| v == 0.0 || v == 1.0));
        // Seeded: the same seed gives the same pattern, another seed another one.
        assert_eq!(a.sample(&grid).unwrap(), t);
    }
    let a = Aperture::Random {
        discard_fraction: 0.5,
        seed: 8,
    };
    let b = Aperture::Random {
        discard_fraction: 0.5,
        seed: 9,
    };
    assert_ne!(a.sample(&grid).unwrap(), b.sample(&grid).unwrap());
}

#[test]
fn aperture_coding_quality() {
    // The paper's wall and λ_c, letters at z = 1 m, the one-way (uniform) illumination.
    let grid = Grid2::square(WALL_N, SPACING).unwrap();
    let mut apertures = vec![
        Aperture::Square { half_side_m: 1.0 },
        Aperture::HalfBlockedSquare { half_side_m: 1.0 },
        Aperture::Circle { radius_m: 1.0 },
    ];
    apertures.extend(Aperture::paper_random_types(3));
    let study = CodingStudy {
        grid,
        apertures,
        wavelength_m: LAMBDA,
        depth_m: 1.0,
        target: LetterTarget::nlos(1.2, 0.4),
        illumination: Illumination::Uniform,
        surface: Surface::Flat,
    };
    let res = aperture_coding(&study).unwrap();
    for r in &res {
        println!(
            "{:>14}: open {:.3}, correlation of |p_r| with albedo {:.3}, LS-scaled normalised L2 \
             {:.3}",
            r.aperture, r.open_fraction, r.correlation, r.nrmse
        );
    }
    let corr = |name: &str| res.iter().find(|r| r.aperture == name).unwrap().correlation;
    assert!(corr("square") > corr("random-p0.9"));
    assert!(corr("random-p0.5") > corr("random-p0.9"));
    assert!(corr("square") > corr("half-blocked"));
}

#[test]
fn forward_model_reuse_and_reconstruction() {
    // A 61 × 61 wall at 2 cm, z = 0.5 m: p_r of the letters peaks on the letters.
    let wall = Wall::full_square(61, 0.02).unwrap();
    let model = ForwardModel::new(&TargetScene::rsd(wall.clone(), LAMBDA, 0.5)).unwrap();
    let f = LetterTarget::nlos(0.8, 0.3).albedo(&wall.grid).unwrap();
    let a = model.simulate(&Illumination::confocal(), f.view()).unwrap();
    let b = model.simulate(&Illumination::confocal(), f.view()).unwrap();
    assert_eq!(a, b, "a reused model must be deterministic");
    let p_r = model.reconstruct(a.captured.view()).unwrap();
    let on: f64 = p_r
        .iter()
        .zip(&f)
        .filter(|(_, f)| **f > 0.5)
        .map(|(p, _)| p.norm())
        .sum::<f64>()
        / f.iter().filter(|v| **v > 0.5).count() as f64;
    let off: f64 = p_r
        .iter()
        .zip(&f)
        .filter(|(_, f)| **f == 0.0)
        .map(|(p, _)| p.norm())
        .sum::<f64>()
        / f.iter().filter(|v| **v == 0.0).count() as f64;
    println!("reconstruction mean |p_r| on letters {on:.3e}, off {off:.3e}");
    assert!(on > 2.0 * off);
    // Non-confocal u is the kernel from the point.
    let u = model.illumination(&Illumination::center_point()).unwrap();
    let g = wall.grid;
    assert_eq!(u[[7, 9]], model.kernel_at(g.x.coord(9), g.y.coord(7)));
    // PsfPlane reuse: two targets on one plane.
    let plane = PsfPlane::new(
        &PsfSetup {
            wall,
            wavelength_m: LAMBDA,
            window: None,
        },
        0.5,
    )
    .unwrap();
    let p1 = plane.psf(0.1, 0.0).unwrap();
    let r1 = resolution(&p1).unwrap();
    assert!((r1.peak.x_m - 0.1).abs() < 0.02, "{:?}", r1.peak);
}

#[test]
fn bad_inputs_are_clear_errors() {
    let wall = Wall::full_square(11, SPACING).unwrap();
    let setup = |lambda: f64| PsfSetup {
        wall: wall.clone(),
        wavelength_m: lambda,
        window: None,
    };
    let msg = |e: NlosError| e.to_string();
    let e = msg(psf(&setup(-1.0), PointTarget::on_axis(1.0)).unwrap_err());
    assert!(e.contains("wavelength (m)") && e.contains("> 0"), "{e}");
    let e = msg(psf(&setup(LAMBDA), PointTarget::on_axis(0.0)).unwrap_err());
    assert!(e.contains("depth") && e.contains("> 0"), "{e}");
    let bad = PointTarget {
        x_m: f64::NAN,
        y_m: 0.0,
        z_m: 1.0,
    };
    let e = msg(psf(&setup(LAMBDA), bad).unwrap_err());
    assert!(e.contains("x_t (m)") && e.contains("finite"), "{e}");
    let e = msg(Aperture::Random {
        discard_fraction: 1.5,
        seed: 1,
    }
    .sample(&wall.grid)
    .unwrap_err());
    assert!(
        e.contains("discard fraction") && e.contains("[0, 1)"),
        "{e}"
    );
    assert!(matches!(
        Aperture::Mask {
            values: Array2::zeros((3, 3)),
            threshold: 0.5
        }
        .sample(&wall.grid),
        Err(NlosError::ShapeMismatch { .. })
    ));
    assert!(matches!(
        // No sample of an even grid lies at the origin.
        Aperture::Circle { radius_m: 1e-6 }.sample(&Grid2::square(10, SPACING).unwrap()),
        Err(NlosError::Empty { .. })
    ));
    let spec = ResolutionMapSpec {
        xs_m: vec![],
        ys_m: vec![0.0],
        depths_m: vec![1.0],
    };
    assert!(matches!(
        resolution_map(&setup(LAMBDA), &spec),
        Err(NlosError::Empty { .. })
    ));
    let study = SamplingStudy {
        albedo: Array2::ones((11, 11)),
        wall: wall.clone(),
        wavelength_m: LAMBDA,
        depths_m: vec![1.0],
        illumination: Illumination::Uniform,
        energy_epsilon: 1.0,
        surface: Surface::Flat,
    };
    let e = msg(sampling_criterion(&study).unwrap_err());
    assert!(e.contains("epsilon") && e.contains("(0, 1)"), "{e}");
    let study = SamplingStudy {
        albedo: Array2::ones((5, 11)),
        energy_epsilon: 0.05,
        ..study
    };
    assert!(matches!(
        sampling_criterion(&study),
        Err(NlosError::ShapeMismatch { .. })
    ));
    let mut scene = TargetScene::rsd(wall.clone(), LAMBDA, 1.0);
    scene.kernel = KernelKind::Rs1;
    assert!(matches!(
        ForwardModel::new(&scene),
        Err(NlosError::KernelNotSupported { kernel: "rs1", .. })
    ));
    let model = ForwardModel::new(&TargetScene::rsd(wall.clone(), LAMBDA, 1.0)).unwrap();
    let e = msg(model
        .illumination(&Illumination::NonConfocal {
            x_m: f64::INFINITY,
            y_m: 0.0,
        })
        .unwrap_err());
    assert!(e.contains("x_i (m)"), "{e}");
    let mut f = Array2::ones((11, 11));
    f[[2, 3]] = f64::NAN;
    assert!(model.simulate(&Illumination::Uniform, f.view()).is_err());
    let study = WdfErrorStudy {
        wall,
        wavelength_m: LAMBDA,
        depths_m: vec![],
        albedo: Array2::ones((11, 11)),
        line_y_m: 0.0,
        illumination_point_m: (0.0, 0.0),
    };
    assert!(matches!(
        wdf_error_maps(&study),
        Err(NlosError::Empty { .. })
    ));
}

/// `Σ_t h_z(x_w − x_t, y_w − y_t) a_t` on a square grid of `n` samples at spacing `d`, for the RSD
/// kernel `e^{jkr}/r` evaluated here (not by the library), as a plain f64 sum over the nonzero
/// samples of `a`; rows of the output split over the available threads.
fn rsd_direct_sum(a: &Array2<Complex64>, d: f64, z: f64) -> Array2<Complex64> {
    let n = a.nrows();
    let k = 2.0 * std::f64::consts::PI / LAMBDA;
    let m = 2 * n - 1;
    let table: Vec<Complex64> = (0..m * m)
        .map(|t| {
            let (dy, dx) = (
                (t / m) as f64 - (n - 1) as f64,
                (t % m) as f64 - (n - 1) as f64,
            );
            let r = ((dx * d).powi(2) + (dy * d).powi(2) + z * z).sqrt();
            Complex64::from_polar(1.0 / r, k * r)
        })
        .collect();
    let sources: Vec<(usize, usize, Complex64)> = a
        .indexed_iter()
        .filter(|(_, v)| **v != Complex64::new(0.0, 0.0))
        .map(|((i, j), v)| (i, j, *v))
        .collect();
    let mut out = Array2::<Complex64>::zeros((n, n));
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let rows_per = n.div_ceil(threads);
    std::thread::scope(|s| {
        for (c, chunk) in out
            .as_slice_mut()
            .expect("standard layout")
            .chunks_mut(rows_per * n)
            .enumerate()
        {
            let (table, sources) = (&table, &sources);
            s.spawn(move || {
                for (r, row) in chunk.chunks_mut(n).enumerate() {
                    let wy = c * rows_per + r;
                    for (wx, o) in row.iter_mut().enumerate() {
                        *o = sources
                            .iter()
                            .map(|&(ty, tx, v)| {
                                table[(wy + n - 1 - ty) * m + (wx + n - 1 - tx)] * v
                            })
                            .sum();
                    }
                }
            });
        }
    });
    out
}

/// `ν_max`: the radius (cycles/m) of the disc about ν = 0 holding `fraction` of the power of the
/// field's DTFT sampled by a naive separable DFT at `3n` frequencies per axis (spacing
/// `1/(3nd)`, one full period), independent of the library's FFT and its padding to `fast_len(2n)`.
fn energy_radius_naive_dft(f: &Array2<Complex64>, d: f64, fraction: f64) -> f64 {
    let n = f.nrows();
    let m = 3 * n;
    let nu = |q: usize| (q as f64 - (m / 2) as f64) / (m as f64 * d);
    let twiddle = |q: usize, j: usize| -> Complex64 {
        Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * nu(q) * j as f64 * d)
    };
    // Along x: (n rows) × (m frequencies), then along y: (m) × (m).
    let fx: Array2<Complex64> = Array2::from_shape_fn((n, m), |(i, q)| {
        (0..n).map(|j| f[[i, j]] * twiddle(q, j)).sum::<Complex64>()
    });
    let power = Array2::from_shape_fn((m, m), |(p, q)| {
        (0..n)
            .map(|i| fx[[i, q]] * twiddle(p, i))
            .sum::<Complex64>()
            .norm_sqr()
    });
    let mut bins: Vec<(f64, f64)> = power
        .indexed_iter()
        .map(|((p, q), &w)| (nu(q).hypot(nu(p)), w))
        .collect();
    bins.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = bins.iter().map(|b| b.1).sum();
    let mut acc = 0.0;
    for (r, w) in bins {
        acc += w;
        if acc >= fraction * total {
            return r;
        }
    }
    unreachable!("the cumulative power reaches the total")
}

#[test]
fn kmax_matches_a_direct_sum_and_does_not_increase_with_depth() {
    // The paper's 2 m wall, letters target, λ_c and ε = 5 %, at 2 cm (λ/2, 101 × 101) so that the
    // O(n⁴) direct sums stay short.
    let (n, d, eps) = (101, 0.02, 0.05);
    let wall = Wall::full_square(n, d).unwrap();
    let albedo = letters(&wall.grid);
    let t = wall.transmission().unwrap();
    let depths = [0.5, 1.0, 2.0, 4.0];
    for ill in [Illumination::confocal(), Illumination::Uniform] {
        let study = SamplingStudy {
            albedo: albedo.clone(),
            wall: wall.clone(),
            wavelength_m: LAMBDA,
            depths_m: depths.to_vec(),
            illumination: ill.clone(),
            energy_epsilon: eps,
            surface: Surface::Flat,
        };
        let pts = sampling_criterion(&study).unwrap();
        for (p, &z) in pts.iter().zip(&depths) {
            // Paper Eqs. 18–19 by direct sums: u (confocal: T ⊛ h_z; uniform: 1), p_o = T·(u f ⊛ h_z).
            let u = match ill {
                Illumination::Uniform => Array2::from_elem((n, n), Complex64::new(1.0, 0.0)),
                _ => rsd_direct_sum(&t.mapv(|v| Complex64::new(v, 0.0)), d, z),
            };
            let p_i = &u * &albedo.mapv(|v| Complex64::new(v, 0.0));
            let p_o = rsd_direct_sum(&p_i, d, z) * &t.mapv(|v| Complex64::new(v, 0.0));
            let reference = energy_radius_naive_dft(&p_o, d, 1.0 - eps);
            let rel = (p.nu_max_cycles_per_m - reference).abs() / reference;
            println!(
                "{:>8} Z = {z} m: nu_max {:.4} cycles/m, direct sum + naive DFT {:.4} (rel {:.2e}); \
                 spacing {:.4} m, samples {} vs {} at λ/2",
                ill.name(),
                p.nu_max_cycles_per_m,
                reference,
                rel,
                p.recommended_spacing_m,
                p.samples_recommended,
                p.samples_half_wavelength,
            );
            assert!(
                rel <= KMAX_DIRECT_REL,
                "{}: Z = {z} m, rel {rel:e}",
                ill.name()
            );
        }
        for w in pts.windows(2) {
            assert!(
                w[1].nu_max_cycles_per_m <= w[0].nu_max_cycles_per_m * (1.0 + KMAX_STEP_TOL),
                "{}: k_max grew from {} to {}",
                ill.name(),
                w[0].nu_max_cycles_per_m,
                w[1].nu_max_cycles_per_m
            );
        }
    }
}

#[test]
fn a_diffuse_target_fills_the_band_and_speckles() {
    // A 1 m wall at 1 cm, λ = 4 cm, the letters at 1 and 2 m: the same albedo, flat and with a
    // random phase per sample (a rough surface).
    let grid = Grid2::square(101, SPACING).unwrap();
    let target = LetterTarget::nlos(0.6, 0.2);
    let ill = Illumination::confocal();
    let depths = [1.0, 2.0];
    let flat = SamplingStudy::for_target(&grid, LAMBDA, &depths, 0.01, &ill, &target).unwrap();
    let rough = flat.clone().with_surface(Surface::Diffuse { seed: 7 });
    let (pf, pr) = (
        sampling_criterion(&flat).unwrap(),
        sampling_criterion(&rough).unwrap(),
    );
    for (a, b) in pf.iter().zip(&pr) {
        println!(
            "Z {} m: nu_max flat {:.2}, diffuse {:.2} cycles/m; saved vs λ/2 {:.0} % vs {:.0} %",
            a.depth_m,
            a.nu_max_cycles_per_m,
            b.nu_max_cycles_per_m,
            100.0 * a.saved_fraction,
            100.0 * b.saved_fraction
        );
        // Speckle spreads the captured spectrum: the diffuse target needs finer sampling, so
        // the flat target's savings are optimistic.
        assert!(b.nu_max_cycles_per_m > a.nu_max_cycles_per_m, "{a:?} {b:?}");
        assert!(b.saved_fraction < a.saved_fraction);
    }
    // The same seed, the same result; another seed, another speckle.
    assert_eq!(sampling_criterion(&rough).unwrap(), pr);
    let other = flat.clone().with_surface(Surface::Diffuse { seed: 8 });
    assert_ne!(sampling_criterion(&other).unwrap(), pr);
    // Aperture coding of the rough target: |p_r| is speckled, below the flat target's quality.
    let study = |surface| CodingStudy {
        grid,
        apertures: vec![Aperture::Square { half_side_m: 0.5 }],
        wavelength_m: LAMBDA,
        depth_m: 1.0,
        target: target.clone(),
        illumination: Illumination::Uniform,
        surface,
    };
    let cf = aperture_coding(&study(Surface::Flat)).unwrap()[0].correlation;
    let cr = aperture_coding(&study(Surface::Diffuse { seed: 7 })).unwrap()[0].correlation;
    println!("square aperture, 1 m: correlation flat {cf:.3}, diffuse {cr:.3}");
    assert!(cr < cf - 0.05 && cr > 0.0, "{cf} {cr}");
}
