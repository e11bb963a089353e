//! Transients, phasor field and reconstruction (docs/equations.md §5, paper Eqs. 11–14):
//! synthetic point and letter targets through the analytic simulator and back.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use ndarray::{Array2, Array3};
use nlos_core::analysis::targets::LetterTarget;
use nlos_core::math::rng::SplitMix64;
use nlos_core::metrics::pearson;
use nlos_core::transient::capture::{
    Acquisition, AlbedoPlane, Jitter, PhotonNoise, Scatterer, SimOptions, SimScene, Transient,
    simulate,
};
use nlos_core::transient::phasor::{FrequencyBand, Pulse};
use nlos_core::transient::reconstruct::{
    Depths, ReconMethod, ReconOptions, Reconstruction, ReconstructionPlan, reconstruct,
};
use nlos_core::{Grid1, Grid2, NlosError};
use nlos_tests::captures::{self, argmax3};

/// Wall of the synthetic captures: 32 × 32 points at 2 cm (a 0.64 m wall).
const WALL_N: usize = 32;
const WALL_SPACING_M: f64 = 0.02;
/// Time axis: 5 mm of optical path per bin (16.7 ps), 512 bins (2.56 m).
const BIN_M: f64 = 0.005;
const NT: usize = 512;
/// Virtual pulse: λ_c = 6 cm = 3 Δ (docs/equations.md §5.2: λ_c ≥ 2–3 Δ), 4 cycles.
const LAMBDA_C_M: f64 = 0.06;
const CYCLES: f64 = 4.0;
/// Depth sampling of the test volumes (m).
const Z_START: f64 = 0.30;
const Z_STOP: f64 = 0.70;
const Z_STEP: f64 = 0.02;
/// The brief's bound: the intensity peak lies within one voxel of the truth along x, y and z.
const PEAK_VOXELS: usize = 1;
/// Fast confocal path (`e^{jKr}/r`, analytic transfer function, band limit) vs the exact path
/// (the same kernel sampled), both volumes normalised to max 1: they differ in how the band edge
/// is cut (measured 0.0089; 0.11 when the exact path's kernel was `e^{j2kr}/r²`).
const FAST_VS_EXACT_REL_L2: f64 = 0.05;
/// Letters MIP vs the true albedo (Pearson correlation); the letter strokes (2.6 × 3.7 cm
/// cells) are near the ~3 cm diffraction limit `λ_c z / L`, so the image is blurred but must
/// correlate clearly (measured 0.93).
const LETTERS_MIN_CORRELATION: f64 = 0.8;
/// Poisson draws per mean and the 3σ rule for the sample mean and variance.
const POISSON_SAMPLES: usize = 40_000;
const SIGMAS: f64 = 3.0;

fn wall() -> Grid2 {
    Grid2::square(WALL_N, WALL_SPACING_M).unwrap()
}

fn pulse() -> Pulse {
    Pulse::new(LAMBDA_C_M, CYCLES).unwrap()
}

fn depths() -> Depths {
    Depths::new(Z_START, Z_STOP, Z_STEP)
}

fn point_capture(points: &[(usize, usize, f64)], acq: Acquisition) -> Transient {
    captures::point_capture(wall(), points, acq, &SimOptions::new(NT, BIN_M), 1.0)
}

fn run(t: &Transient, method: ReconMethod) -> Reconstruction {
    let opts = ReconOptions::default().with_method(method);
    let plan = ReconstructionPlan::new(t, &pulse(), depths(), &opts).unwrap();
    reconstruct(t, &plan, None).unwrap()
}

fn depth_index(z: f64) -> usize {
    ((z - Z_START) / Z_STEP).round() as usize
}

fn check_peak(rec: &Reconstruction, ix: usize, iy: usize, z: f64, label: &str) {
    let (d, i, j) = argmax3(&rec.intensity);
    let dz = d.abs_diff(depth_index(z));
    println!(
        "{label}: truth (z {z}, y {iy}, x {ix}) peak (z {}, y {i}, x {j}), offsets z {dz} y {} x {}; {:?}",
        rec.plan.depths()[d],
        i.abs_diff(iy),
        j.abs_diff(ix),
        rec.timings
    );
    assert!(
        dz <= PEAK_VOXELS && i.abs_diff(iy) <= PEAK_VOXELS && j.abs_diff(ix) <= PEAK_VOXELS,
        "{label}: peak at {:?}, truth ({}, {iy}, {ix})",
        (d, i, j),
        depth_index(z)
    );
}

const POINTS: [(usize, usize, f64); 4] =
    [(16, 16, 0.40), (8, 22, 0.50), (24, 10, 0.60), (15, 5, 0.34)];

#[test]
fn confocal_points_peak_within_one_voxel() {
    for &(ix, iy, z) in &POINTS {
        let t = point_capture(&[(ix, iy, z)], Acquisition::Confocal);
        for m in [ReconMethod::ConfocalFast, ReconMethod::ConfocalExact] {
            let rec = run(&t, m);
            check_peak(&rec, ix, iy, z, m.name());
        }
    }
}

#[test]
fn non_confocal_points_peak_within_one_voxel() {
    let acq = Acquisition::NonConfocal {
        laser: [0.12, -0.07, 0.0],
    };
    for &(ix, iy, z) in &POINTS {
        let t = point_capture(&[(ix, iy, z)], acq);
        let rec = run(&t, ReconMethod::Auto);
        assert_eq!(rec.plan.method(), ReconMethod::NonConfocal);
        check_peak(&rec, ix, iy, z, "non-confocal");
    }
}

fn normalised(v: &Array3<f32>) -> Vec<f64> {
    let m = v.iter().fold(0.0f32, |a, &b| a.max(b)) as f64;
    v.iter().map(|&x| x as f64 / m).collect()
}

#[test]
fn fast_confocal_matches_exact_path() {
    let t = point_capture(&[(12, 18, 0.45), (22, 9, 0.55)], Acquisition::Confocal);
    let fast = run(&t, ReconMethod::ConfocalFast);
    let exact = run(&t, ReconMethod::ConfocalExact);
    let (a, b) = (normalised(&fast.intensity), normalised(&exact.intensity));
    let num: f64 = a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    let err = (num / den).sqrt();
    println!(
        "fast vs exact: rel L2 of normalised volumes {err:.4} (bound {FAST_VS_EXACT_REL_L2}); \
         fast {:?}, exact {:?}",
        fast.timings, exact.timings
    );
    assert!(err < FAST_VS_EXACT_REL_L2, "{err}");
}

#[test]
fn letters_mip_correlates_with_albedo() {
    let g = Grid2::square(48, 0.015).unwrap();
    let target = LetterTarget::nlos(0.6, 0.26);
    let z = 0.5;
    let tgrid = Grid2::new(
        Grid1::centered(80, 0.0075).unwrap(),
        Grid1::centered(40, 0.0075).unwrap(),
    );
    let scene = SimScene {
        points: vec![],
        planes: vec![AlbedoPlane {
            albedo: target.albedo(&tgrid).unwrap(),
            grid: tgrid,
            z_m: z,
        }],
    };
    let t = simulate(
        &scene,
        &g,
        Acquisition::Confocal,
        &SimOptions::new(NT, BIN_M),
    )
    .unwrap();
    let opts = ReconOptions::default();
    let plan = ReconstructionPlan::new(
        &t,
        &Pulse::new(0.04, CYCLES).unwrap(),
        Depths::new(0.4, 0.6, 0.02),
        &opts,
    )
    .unwrap();
    println!("{plan}");
    let rec = reconstruct(&t, &plan, None).unwrap();
    let (_, ny, nx) = plan.output_shape();
    let mut mip = Array2::<f64>::zeros((ny, nx));
    for ((_, i, j), &v) in rec.intensity.indexed_iter() {
        mip[[i, j]] = mip[[i, j]].max(v as f64);
    }
    let truth = target.albedo(plan.output_grid()).unwrap();
    let r = pearson(mip.as_slice().unwrap(), truth.as_slice().unwrap());
    println!(
        "letters: MIP vs albedo correlation {r:.4} (bound {LETTERS_MIN_CORRELATION}); {:?}",
        rec.timings
    );
    assert!(r > LETTERS_MIN_CORRELATION, "{r}");
}

#[test]
fn kept_frequency_report_follows_the_threshold_rule() {
    let p = pulse();
    for thr in [1e-1, 1e-2, 1e-4] {
        let band = FrequencyBand::new(&p, NT, BIN_M, thr).unwrap();
        let df = 1.0 / (NT as f64 * BIN_M);
        let expected = (0..=NT / 2)
            .filter(|&b| p.relative_spectrum(b as f64 * df) >= thr)
            .count();
        let rep = band.report();
        println!("threshold {thr:e}: {rep}");
        assert_eq!(rep.kept, expected);
        assert_eq!(rep.total, NT);
        // The two bins around f_c = 1/λ_c are always kept.
        let b_c = p.center_frequency() / df;
        for b in [b_c.floor() as usize, b_c.ceil() as usize] {
            assert!(band.bins.contains(&b), "bin {b} near f_c not kept");
        }
        assert!(rep.wavelength_min_m <= LAMBDA_C_M && rep.wavelength_max_m >= LAMBDA_C_M);
        // Edges obey the rule, the bins just outside do not.
        let (lo, hi) = (band.bins[0], *band.bins.last().unwrap());
        assert!(p.relative_spectrum((lo - 1) as f64 * df) < thr);
        assert!(p.relative_spectrum((hi + 1) as f64 * df) < thr);
    }
    // The pulse definition: FWHM of the envelope = cycles × λ_c.
    let half = 0.5 * CYCLES * LAMBDA_C_M;
    let env = p.eval(half).norm();
    assert_abs_diff_eq!(env, 0.5, epsilon = 1e-12);
}

#[test]
fn binning_preserves_total_counts() {
    let t = point_capture(&[(10, 12, 0.4), (20, 25, 0.6)], Acquisition::Confocal);
    let total = t.total();
    // Factors that divide the axes: every count is kept.
    let tb = t.bin_time(4).unwrap();
    let sb = t.bin_space(2).unwrap();
    println!(
        "total {total:.6e}; time-binned ×4 {:.6e} ({} bins of {} m); space-binned ×2 {:.6e} ({:?})",
        tb.total(),
        tb.nt(),
        tb.bin_m(),
        sb.total(),
        sb.grid().shape()
    );
    // f32 storage of sums: relative rounding ~1e-7 per element.
    const SUM_RTOL: f64 = 1e-5;
    assert_relative_eq!(tb.total(), total, max_relative = SUM_RTOL);
    assert_relative_eq!(sb.total(), total, max_relative = SUM_RTOL);
    assert_eq!(tb.nt(), NT / 4);
    assert_abs_diff_eq!(tb.bin_m(), 4.0 * BIN_M, epsilon = 1e-15);
    assert_eq!(sb.grid().shape(), (WALL_N / 2, WALL_N / 2));
    assert!(sb.grid().x.center().abs() < 1e-12);
    // A remainder: the trailing bins / rows that do not fill a group are dropped.
    let tr = t.bin_time(3).unwrap();
    let kept: f64 = t
        .data()
        .indexed_iter()
        .filter(|((_, _, b), _)| *b < (NT / 3) * 3)
        .map(|(_, &v)| v as f64)
        .sum();
    assert_relative_eq!(tr.total(), kept, max_relative = SUM_RTOL);
    let sr = t.bin_space(3).unwrap();
    assert_eq!(sr.grid().shape(), (WALL_N / 3, WALL_N / 3));
    let kept: f64 = t
        .data()
        .indexed_iter()
        .filter(|((i, j, _), _)| *i < 30 && *j < 30)
        .map(|(_, &v)| v as f64)
        .sum();
    assert_relative_eq!(sr.total(), kept, max_relative = SUM_RTOL);
    assert!(t.bin_time(0).is_err() && t.bin_space(0).is_err() && t.bin_space(33).is_err());
}

#[test]
fn poisson_mean_and_variance_within_three_sigma() {
    for (seed, lambda) in [(1u64, 0.7), (2, 4.5), (3, 25.0), (4, 900.0)] {
        let mut rng = SplitMix64::new(seed);
        let draws: Vec<f64> = (0..POISSON_SAMPLES)
            .map(|_| rng.poisson(lambda) as f64)
            .collect();
        let n = POISSON_SAMPLES as f64;
        let mean = draws.iter().sum::<f64>() / n;
        let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        // Standard errors: mean √(λ/n); sample variance √((μ4 − σ⁴)/n) with μ4 = λ(1 + 3λ).
        let se_mean = (lambda / n).sqrt();
        let se_var = ((lambda + 2.0 * lambda * lambda) / n).sqrt();
        println!(
            "Poisson λ = {lambda}: mean {mean:.4} ({:+.2}σ), variance {var:.4} ({:+.2}σ)",
            (mean - lambda) / se_mean,
            (var - lambda) / se_var
        );
        assert!((mean - lambda).abs() < SIGMAS * se_mean);
        assert!((var - lambda).abs() < SIGMAS * se_var);
    }
    // Through the simulator: total counts = photon budget + background, within 3σ.
    let g = Grid2::square(8, 0.05).unwrap();
    let scene = SimScene {
        points: vec![Scatterer {
            position: [0.0, 0.0, 0.5],
            albedo: 1.0,
        }],
        planes: vec![],
    };
    let noise = PhotonNoise {
        photons: 2.0e5,
        background_per_bin: 0.01,
        seed: 7,
    };
    let mut o = SimOptions::new(256, BIN_M);
    o.noise = Some(noise);
    o.jitter = Jitter::Seconds(30e-12);
    let a = simulate(&scene, &g, Acquisition::Confocal, &o).unwrap();
    let b = simulate(&scene, &g, Acquisition::Confocal, &o).unwrap();
    assert_eq!(a, b, "same seed, same capture");
    let mean = noise.photons + noise.background_per_bin * (8 * 8 * 256) as f64;
    println!("simulated total {} vs expected {mean}", a.total());
    assert!((a.total() - mean).abs() < SIGMAS * mean.sqrt());
}

#[test]
fn simulator_splats_with_sub_bin_accuracy_and_jitter_keeps_the_centroid() {
    let g = Grid2::square(3, 0.1).unwrap();
    let x = [0.013, -0.021, 0.437];
    let scene = SimScene {
        points: vec![Scatterer {
            position: x,
            albedo: 1.0,
        }],
        planes: vec![],
    };
    let laser = [0.05, 0.02, 0.0];
    for (acq, jitter) in [
        (Acquisition::Confocal, Jitter::None),
        (Acquisition::NonConfocal { laser }, Jitter::PathM(0.012)),
    ] {
        let mut o = SimOptions::new(400, BIN_M);
        o.jitter = jitter;
        let t = simulate(&scene, &g, acq, &o).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let s = [g.x.coord(j), g.y.coord(i), 0.0];
                let d = |a: [f64; 3], b: [f64; 3]| {
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
                };
                let (path, fall) = match acq {
                    Acquisition::Confocal => (2.0 * d(x, s), d(x, s).powi(-4)),
                    Acquisition::NonConfocal { laser } => {
                        (d(x, laser) + d(x, s), (d(x, laser) * d(x, s)).powi(-2))
                    }
                };
                let h = t.data();
                let (mut m0, mut m1) = (0.0, 0.0);
                for b in 0..t.nt() {
                    let v = h[[i, j, b]] as f64;
                    m0 += v;
                    m1 += v * t.path_m(b);
                }
                // f32 counts: relative rounding 6e-8; the truncated Gaussian loses < 1e-4.
                const CENTROID_TOL_M: f64 = 1e-6;
                const WEIGHT_RTOL: f64 = 1e-4;
                assert!(
                    (m1 / m0 - path).abs() < CENTROID_TOL_M,
                    "{} vs {path}",
                    m1 / m0
                );
                assert!((m0 - fall).abs() < WEIGHT_RTOL * fall, "{m0} vs {fall}");
            }
        }
    }
}

#[test]
fn bad_inputs_are_clear_errors() {
    let g = wall();
    let mut data = Array3::<f32>::zeros((WALL_N, WALL_N, 16));
    data[[3, 4, 5]] = f32::NAN;
    let e = Transient::new(data, g, 0.0, BIN_M, Acquisition::Confocal).unwrap_err();
    assert!(
        matches!(&e, NlosError::NonFinite { index, .. } if index == &vec![3, 4, 5]),
        "{e}"
    );
    let ok = || Array3::<f32>::zeros((WALL_N, WALL_N, 16));
    for bin in [0.0, -1e-3, f64::NAN] {
        let e = Transient::new(ok(), g, 0.0, bin, Acquisition::Confocal).unwrap_err();
        assert!(e.to_string().contains("time bin width"), "{e}");
    }
    assert!(Transient::from_seconds(ok(), g, 0.0, -1e-12, Acquisition::Confocal).is_err());
    let e = Transient::new(
        Array3::<f32>::zeros((WALL_N, WALL_N - 1, 16)),
        g,
        0.0,
        BIN_M,
        Acquisition::Confocal,
    )
    .unwrap_err();
    assert!(matches!(e, NlosError::ShapeMismatch { .. }), "{e}");
    let e = Transient::new(
        ok(),
        g,
        0.0,
        BIN_M,
        Acquisition::NonConfocal {
            laser: [f64::NAN, 0.0, 0.0],
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("laser"), "{e}");

    let t = point_capture(&[(16, 16, 0.4)], Acquisition::Confocal);
    let p = pulse();
    let o = ReconOptions::default();
    let e = ReconstructionPlan::new(&t, &p, Depths::new(0.3, 0.7, 0.0), &o).unwrap_err();
    assert!(e.to_string().contains("depth step"), "{e}");
    let e = ReconstructionPlan::new(&t, &p, Depths::new(0.3, 0.7, -0.01), &o).unwrap_err();
    assert!(e.to_string().contains("depth step"), "{e}");
    let e = ReconstructionPlan::new(&t, &p, Depths::new(0.7, 0.3, 0.01), &o).unwrap_err();
    assert!(matches!(e, NlosError::Empty { .. }), "{e}");
    let e = ReconstructionPlan::new(&t, &p, Depths::new(0.0, 0.3, 0.01), &o).unwrap_err();
    assert!(e.to_string().contains("depth start"), "{e}");
    assert!(Pulse::new(-0.06, 4.0).is_err() && Pulse::new(0.06, 0.0).is_err());
    // A wavelength below 2× the wall spacing (2 cm here) is flagged in the plan.
    let plan = ReconstructionPlan::new(&t, &Pulse::new(0.03, 4.0).unwrap(), depths(), &o).unwrap();
    println!("{plan}");
    assert!(
        plan.warnings()
            .iter()
            .any(|w| w.contains("2× the wall spacing"))
    );
    assert!(plan.to_string().contains("warning"));
    let fine = ReconstructionPlan::new(&t, &p, depths(), &o).unwrap();
    assert!(fine.warnings().is_empty(), "{:?}", fine.warnings());
    // A pulse band beyond the time axis' Nyquist (λ_c far below 2 bins).
    let e = FrequencyBand::new(&Pulse::new(0.002, 4.0).unwrap(), NT, BIN_M, 1e-2).unwrap_err();
    assert!(e.to_string().contains("Nyquist"), "{e}");
    // Output spacing must equal the wall spacing.
    let bad_out = o.with_output(Some(Grid2::square(16, 0.03).unwrap()));
    assert!(ReconstructionPlan::new(&t, &p, depths(), &bad_out).is_err());
    // The exact confocal method on a non-confocal capture.
    let nc = point_capture(
        &[(16, 16, 0.4)],
        Acquisition::NonConfocal {
            laser: [0.0, 0.0, 0.0],
        },
    );
    let exact = o.with_method(ReconMethod::ConfocalExact);
    let e = ReconstructionPlan::new(&nc, &p, depths(), &exact).unwrap_err();
    assert!(
        matches!(
            e,
            NlosError::AcquisitionMismatch {
                what: "method confocal-exact",
                expected: "confocal",
                got: "non-confocal",
            }
        ),
        "{e}"
    );
    // A non-confocal plan run on a confocal capture of the same grid, and on a capture lit from
    // another laser spot.
    let nc_plan = ReconstructionPlan::new(&nc, &p, depths(), &o).unwrap();
    let e = reconstruct(&t, &nc_plan, None).unwrap_err();
    assert!(
        matches!(
            e,
            NlosError::AcquisitionMismatch {
                expected: "non-confocal",
                got: "confocal",
                ..
            }
        ),
        "{e}"
    );
    let moved = point_capture(
        &[(16, 16, 0.4)],
        Acquisition::NonConfocal {
            laser: [0.01, 0.0, 0.0],
        },
    );
    let e = reconstruct(&moved, &nc_plan, None).unwrap_err();
    assert!(e.to_string().contains("laser spot"), "{e}");
    // A plan run on another capture.
    let other = t.bin_space(2).unwrap();
    let e = reconstruct(&other, &fine, None).unwrap_err();
    assert!(matches!(e, NlosError::ShapeMismatch { .. }), "{e}");
}

#[test]
fn memory_estimate_is_checked_before_allocation() {
    let t = point_capture(&[(16, 16, 0.4)], Acquisition::Confocal);
    let limit = 1u64 << 20;
    let o = ReconOptions::default().with_memory_limit_bytes(limit);
    let e = ReconstructionPlan::new(&t, &pulse(), depths(), &o).unwrap_err();
    println!("{e}");
    match &e {
        NlosError::TooLarge {
            needed_bytes,
            limit_bytes,
            ..
        } => {
            assert_eq!(*limit_bytes, limit);
            assert!(*needed_bytes > limit);
            assert!(e.to_string().contains(&needed_bytes.to_string()));
        }
        other => panic!("expected TooLarge, got {other}"),
    }
    let plan = ReconstructionPlan::new(&t, &pulse(), depths(), &ReconOptions::default()).unwrap();
    assert!(plan.memory_bytes() > limit && plan.to_string().contains("memory estimate"));
}

#[test]
fn window_field_and_progress() {
    // A shifted output window must place the point at the same physical position.
    let (ix, iy, z) = (20, 11, 0.5);
    let t = point_capture(&[(ix, iy, z)], Acquisition::Confocal);
    let g = wall();
    let out = Grid2::new(
        Grid1::new(
            16,
            WALL_SPACING_M,
            g.x.coord(ix) + 0.5 * WALL_SPACING_M + 0.06,
        )
        .unwrap(),
        Grid1::new(12, WALL_SPACING_M, g.y.coord(iy) - 0.5 * WALL_SPACING_M).unwrap(),
    );
    let o = ReconOptions::default()
        .with_output(Some(out))
        .with_keep_field(true);
    let plan = ReconstructionPlan::new(&t, &pulse(), depths(), &o).unwrap();
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let cb = |done: usize, total: usize| {
        assert!(done <= total);
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    let rec = reconstruct(&t, &plan, Some(&cb)).unwrap();
    assert_eq!(calls.into_inner(), plan.depths().len());
    let (d, i, j) = argmax3(&rec.intensity);
    let (px, py) = (out.x.coord(j), out.y.coord(i));
    println!(
        "window: peak at ({px:.3}, {py:.3}, {}) vs truth ({:.3}, {:.3}, {z})",
        plan.depths()[d],
        g.x.coord(ix),
        g.y.coord(iy)
    );
    assert!((px - g.x.coord(ix)).abs() < 1.5 * WALL_SPACING_M);
    assert!((py - g.y.coord(iy)).abs() < 1.5 * WALL_SPACING_M);
    assert!(d.abs_diff(depth_index(z)) <= PEAK_VOXELS);
    let field = rec.field.as_ref().unwrap();
    const FIELD_RTOL: f32 = 1e-6;
    for (u, &v) in field.iter().zip(rec.intensity.iter()) {
        assert!((u.norm_sqr() - v).abs() <= FIELD_RTOL * v.max(f32::MIN_POSITIVE));
    }
}
