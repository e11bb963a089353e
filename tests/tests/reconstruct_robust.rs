//! Reconstructions that must never be silently wrong (issue 9, item 1): no NaN planes from the
//! band limit, no blow-up when the bin width sits one ulp below a round value, finite volumes
//! over a sweep of walls, spacings, wavelengths and depth ranges for every method, and counts
//! near the f32 range rescaled exactly or refused.

use ndarray::Array3;
use nlos_core::math::rng::SplitMix64;
use nlos_core::transient::capture::{
    Acquisition, Scatterer, SimOptions, SimScene, Transient, simulate,
};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    Depths, ReconMethod, ReconOptions, ReconstructionPlan, reconstruct,
};
use nlos_core::{Grid2, NlosError};

fn point_scene(p: [f64; 3]) -> SimScene {
    SimScene {
        points: vec![Scatterer {
            position: p,
            albedo: 1.0,
        }],
        planes: vec![],
    }
}

fn run(
    t: &Transient,
    lambda: f64,
    depths: Depths,
    method: ReconMethod,
) -> nlos_core::Result<Array3<f32>> {
    let opts = ReconOptions::default().with_method(method);
    let plan = ReconstructionPlan::new(t, &Pulse::new(lambda, 4.0)?, depths, &opts)?;
    Ok(reconstruct(t, &plan, None)?.intensity)
}

fn non_finite(v: &Array3<f32>) -> usize {
    v.iter().filter(|x| !x.is_finite()).count()
}

fn argmax(v: &Array3<f32>) -> ((usize, usize, usize), f32) {
    v.indexed_iter().fold(
        ((0, 0, 0), f32::MIN),
        |b, (i, &x)| if x > b.1 { (i, x) } else { b },
    )
}

/// The geometry of the issue's reproduction: a 0.6 m wall of 64 points (spacing 0.6/63), 512
/// bins of 5 mm, a target at 0.45 m, λ_c = 3 cm, 81 depths 0.3–0.7 m (with the letters scene
/// of `nlos simulate`, 31 of the 81 planes were NaN before the radial band limit; that exact
/// command is a CLI test). Here a point target: finite, peak on the target's plane.
#[test]
fn issue_reproduction_has_no_nan_planes() {
    let wall = Grid2::square(64, 0.6 / 63.0).unwrap();
    let t = simulate(
        &point_scene([0.05, -0.05, 0.45]),
        &wall,
        Acquisition::Confocal,
        &SimOptions::new(512, 0.005),
    )
    .unwrap();
    let v = run(
        &t,
        0.03,
        Depths::new(0.3, 0.7, 0.005),
        ReconMethod::ConfocalFast,
    )
    .unwrap();
    assert_eq!(v.dim().0, 81);
    assert_eq!(non_finite(&v), 0);
    let ((d, _, _), peak) = argmax(&v);
    let z = 0.3 + d as f64 * 0.005;
    println!("peak {peak:.4e} at z = {z:.3} m");
    assert!(
        (z - 0.45).abs() <= 0.0051,
        "peak plane {z} m, target at 0.45 m"
    );
}

/// A bin one ulp (or 1e-16…1e-9 relative) below a round value put K = 2f a hair above a grid
/// frequency, so one entry had q ≈ 1e-8·K and weight 1/q: every plane peaked at the wall centre
/// at ~1e10 instead of ~1e3 at the target. The peak value and voxel must not depend on that.
#[test]
fn bins_a_hair_below_round_values_do_not_blow_up() {
    let wall = Grid2::square(16, 0.6 / 15.0).unwrap();
    let target = [0.12, -0.12, 0.4];
    let depths = Depths::new(0.2, 0.6, 0.05);
    for &bin in &[0.005, 0.01, 0.015, 0.02, 0.03] {
        let t0 = simulate(
            &point_scene(target),
            &wall,
            Acquisition::Confocal,
            &SimOptions::new(128.max((2.0 / bin) as usize), bin),
        )
        .unwrap();
        let (ref_idx, ref_peak) =
            argmax(&run(&t0, 0.2, depths, ReconMethod::ConfocalFast).unwrap());
        for &rel in &[f64::EPSILON / 2.0, 1e-16, 1e-12, 1e-9] {
            let b = bin * (1.0 - rel);
            let t =
                Transient::new(t0.data().to_owned(), wall, 0.0, b, Acquisition::Confocal).unwrap();
            let v = run(&t, 0.2, depths, ReconMethod::ConfocalFast).unwrap();
            assert_eq!(non_finite(&v), 0);
            let (idx, peak) = argmax(&v);
            let ratio = f64::from(peak) / f64::from(ref_peak);
            println!(
                "bin {b:.17e}: peak {peak:.4e} at {idx:?} (round bin {ref_peak:.4e} at {ref_idx:?}), ratio {ratio:.6}"
            );
            assert_eq!(idx, ref_idx, "bin {b:e}: peak moved");
            // Same capture, bin changed by ≤ 1e-9: the volume may change by as much (plus f32
            // round-off), not by factors of 19…5e7 as before.
            assert!((ratio - 1.0).abs() < 1e-4, "bin {b:e}: peak ratio {ratio}");
        }
    }
}

/// Seeded sweep: random wall sizes, point counts, wavelengths (1.5–6 Δ) and depth ranges, every
/// method; each volume is finite and not all zero.
#[test]
fn random_setups_give_finite_volumes_for_every_method() {
    let mut rng = SplitMix64::new(0x5eed_0009);
    let mut u = |a: f64, b: f64| a + (b - a) * rng.uniform();
    let mut cases = 0;
    for case in 0..18 {
        let n = 8 + (u(0.0, 1.0) * 40.0) as usize;
        let size = u(0.2, 1.5);
        let wall = Grid2::square(n, size / (n - 1) as f64).unwrap();
        let dx = wall.x.spacing();
        let lambda = dx * u(1.5, 6.0);
        let z0 = u(0.1, 0.6);
        let step = u(0.002, 0.05);
        let z1 = z0 + step * (1.0 + u(0.0, 30.0)).floor();
        let bin = u(0.002, 0.02);
        let nt = ((2.0 * z1 + 1.0) / bin) as usize;
        let laser = [u(-0.2, 0.2), u(-0.2, 0.2), 0.0];
        let target = [u(-0.2, 0.2) * size, u(-0.2, 0.2) * size, u(z0, z1)];
        let methods: &[(ReconMethod, Acquisition)] = &[
            (ReconMethod::ConfocalFast, Acquisition::Confocal),
            (ReconMethod::ConfocalExact, Acquisition::Confocal),
            (ReconMethod::NonConfocal, Acquisition::NonConfocal { laser }),
        ];
        let (method, acq) = methods[case % 3];
        let t = simulate(&point_scene(target), &wall, acq, &SimOptions::new(nt, bin)).unwrap();
        let v = run(&t, lambda, Depths::new(z0, z1, step), method).unwrap();
        let bad = non_finite(&v);
        let (_, peak) = argmax(&v);
        println!(
            "case {case}: {method:?} n {n} wall {size:.3} m λ {lambda:.4} depths {z0:.3}..{z1:.3}/{step:.4} bin {bin:.4}: non-finite {bad}, peak {peak:.3e}"
        );
        assert_eq!(bad, 0, "case {case}");
        assert!(peak > 0.0, "case {case}: all-zero volume");
        cases += 1;
    }
    assert_eq!(cases, 18);
}

/// Counts scaled by 2^k reconstruct to exactly 2^{2k} times the intensity while that fits in
/// f32 (the input is normalised by a power of two internally), and are refused with a clear
/// error when it does not — never written as inf, NaN or all zeros.
#[test]
fn counts_near_the_float_range_are_rescaled_or_refused() {
    let wall = Grid2::square(16, 0.04).unwrap();
    let t = simulate(
        &point_scene([0.0, 0.0, 0.4]),
        &wall,
        Acquisition::Confocal,
        &SimOptions::new(256, 0.005),
    )
    .unwrap();
    let depths = Depths::new(0.3, 0.5, 0.05);
    let base = run(&t, 0.1, depths, ReconMethod::ConfocalFast).unwrap();
    let scaled = |s: f32| {
        Transient::new(
            t.data().mapv(|v| v * s),
            wall,
            0.0,
            0.005,
            Acquisition::Confocal,
        )
        .unwrap()
    };
    let (_, base_peak) = argmax(&base);
    // Counts of the base capture reach ~1e-3: up to 2^60 the intensity (×2^120) still fits.
    for k in [-40i32, -20, 20, 50] {
        let s = 2f32.powi(k);
        let v = run(&scaled(s), 0.1, depths, ReconMethod::ConfocalFast).unwrap();
        let g = 2f64.powi(2 * k);
        let worst = v
            .iter()
            .zip(base.iter())
            .map(|(&a, &b)| (f64::from(a) - f64::from(b) * g).abs() / (f64::from(base_peak) * g))
            .fold(0.0, f64::max);
        println!("scale 2^{k}: worst deviation {worst:.2e} of the peak");
        assert_eq!(non_finite(&v), 0);
        // Powers of two are exact: only the last rounding of each voxel differs.
        assert!(worst == 0.0, "scale 2^{k}: {worst}");
    }
    // Largest counts of 1e30, f32::MAX and 1e-30: the intensity cannot be held in f32.
    let max = t.data().fold(0.0f32, |m, &v| m.max(v));
    for top in [1e30f32, f32::MAX, 1e-30] {
        let c = Transient::new(
            t.data()
                .mapv(|v| ((f64::from(v) / f64::from(max)) * f64::from(top)) as f32),
            wall,
            0.0,
            0.005,
            Acquisition::Confocal,
        )
        .unwrap();
        let e = run(&c, 0.1, depths, ReconMethod::ConfocalFast).unwrap_err();
        println!("largest count {top:e}: {e}");
        assert!(matches!(e, NlosError::OutOfRange { .. }), "{top:e}: {e}");
        let m = e.to_string();
        assert!(
            m.contains("f32 range") || m.contains("smallest normal f32"),
            "{m}"
        );
    }
}

/// Depth ranges and thread counts are checked with the valid range before any work.
#[test]
fn absurd_depths_and_threads_are_refused_with_the_range() {
    for (d, want) in [
        (Depths::new(0.3, 1e30, 1e-10), "<= 1e4"),
        (Depths::new(0.3, 1e300, 1.0), "<= 1e4"),
        (Depths::new(1e300, 1e300, 1.0), "<= 1e4"),
        (Depths::new(0.01, 10485.76, 0.01), "<= 1e4"),
        (Depths::new(0.01, 9000.0, 0.01), "65536"),
    ] {
        let e = d.values().unwrap_err().to_string();
        assert!(e.contains(want), "{d:?}: {e}");
    }
    // A depth the capture's time window never reaches: every plane would be empty.
    let wall = Grid2::square(8, 0.05).unwrap();
    let t = Transient::new(
        Array3::from_elem((8, 8, 64), 1.0),
        wall,
        0.0,
        0.005,
        Acquisition::Confocal,
    )
    .unwrap();
    let e = ReconstructionPlan::new(
        &t,
        &Pulse::new(0.1, 4.0).unwrap(),
        Depths::new(0.5, 0.6, 0.05),
        &ReconOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("time window ends at 0.3200 m"), "{e}");
    let e = nlos_core::transient::reconstruct::set_global_threads(100_000)
        .unwrap_err()
        .to_string();
    assert!(e.contains("1 ..= 1024"), "{e}");
}
