//! Paired captures (issue 13, item 4): a laser spot and a sensor point per measurement. The
//! direct sum over pairs is checked against the existing f64 reference (`direct_field`, which
//! shares no code with it) on single-laser captures; the laser-scan path (non-confocal per spot,
//! fields summed) against the direct sum within the non-confocal plans' own predicted errors; the
//! midpoint approximation against the direct sum within its stated bound, swept over pair
//! separations and depths; and every refusal.

use ndarray::Array2;
use nlos_core::metrics::rel_l2;
use nlos_core::transient::capture::{
    Acquisition, Scatterer, SimOptions, SimScene, Transient, simulate,
};
use nlos_core::transient::pairs::{PairedCapture, midpoint_error};
use nlos_core::transient::phasor::{FrequencyBand, Pulse, phasor_field};
use nlos_core::transient::reconstruct::{
    Depths, PairMethod, PairOptions, ReconMethod, ReconOptions, ReconstructionPlan, direct_field,
    reconstruct_pairs,
};
use nlos_core::{Grid1, Grid2, NlosError};
use num_complex::Complex32;

const SPACING: f64 = 0.02;
const BIN: f64 = 0.005;
const NT: usize = 512;

fn scene(points: &[[f64; 3]]) -> SimScene {
    SimScene {
        points: points
            .iter()
            .map(|&position| Scatterer {
                position,
                albedo: 1.0,
            })
            .collect(),
        planes: Vec::new(),
    }
}

fn options() -> SimOptions {
    SimOptions::new(NT, BIN)
}

/// A non-confocal scan of an `n × n` wall (spacing 2 cm, centred at 0) with the laser at `laser`.
fn scan(n: usize, laser: [f64; 3], sc: &SimScene) -> Transient {
    let wall = Grid2::square(n, SPACING).unwrap();
    simulate(sc, &wall, Acquisition::NonConfocal { laser }, &options()).unwrap()
}

/// A paired capture: measurement `i` with the laser at `lasers[i]` and the sensor at
/// `sensors[i]`, each simulated as a one-point non-confocal scan.
fn paired(lasers: &[[f64; 3]], sensors: &[[f64; 3]], sc: &SimScene) -> PairedCapture {
    let mut data = Array2::<f32>::zeros((lasers.len(), NT));
    for (i, (l, s)) in lasers.iter().zip(sensors).enumerate() {
        let g = Grid2::new(
            Grid1::new(1, SPACING, s[0]).unwrap(),
            Grid1::new(1, SPACING, s[1]).unwrap(),
        );
        let t = simulate(sc, &g, Acquisition::NonConfocal { laser: *l }, &options()).unwrap();
        data.row_mut(i)
            .assign(&t.data().slice(ndarray::s![0, 0, ..]));
    }
    PairedCapture::new(data, lasers.to_vec(), sensors.to_vec(), 0.0, BIN).unwrap()
}

fn field(r: &nlos_core::transient::reconstruct::PairReconstruction) -> &ndarray::Array3<Complex32> {
    r.field.as_ref().expect("field kept")
}

fn c64(a: &ndarray::Array3<Complex32>) -> ndarray::Array3<num_complex::Complex64> {
    a.mapv(|u| num_complex::Complex64::new(f64::from(u.re), f64::from(u.im)))
}

#[test]
fn direct_pair_sum_equals_the_f64_reference_on_single_laser_scans() {
    let pulse = Pulse::new(3.0 * SPACING, 4.0).unwrap();
    let depths = Depths::new(0.08, 0.24, 0.04);
    let mut worst = 0.0f64;
    for (n, laser, target) in [
        (8, [0.03, -0.02, 0.0], [0.01, 0.0, 0.15]),
        (10, [-0.06, 0.05, 0.0], [-0.03, 0.02, 0.12]),
        (6, [0.0, 0.0, 0.0], [0.0, 0.01, 0.2]),
    ] {
        let t = scan(n, laser, &scene(&[target]));
        let pc = PairedCapture::from_laser_scans(std::slice::from_ref(&t)).unwrap();
        let opts = PairOptions::default()
            .with_method(PairMethod::Direct)
            .with_keep_field(true);
        let r = reconstruct_pairs(&pc, &pulse, depths, &opts).unwrap();
        assert_eq!(r.method, PairMethod::Direct);
        let plan = ReconstructionPlan::new(
            &t,
            &pulse,
            depths,
            &ReconOptions::default().with_method(ReconMethod::NonConfocal),
        )
        .unwrap();
        let reference = direct_field(&t, &plan).unwrap();
        let e = rel_l2(c64(field(&r)).iter(), reference.iter());
        println!("n = {n}: direct pair sum vs direct_field {e:.3e}");
        worst = worst.max(e);
    }
    // f32 temporal spectra against f64 ones: rounding only.
    assert!(worst < 2e-6, "worst {worst:e}");
}

#[test]
fn laser_scans_are_within_the_non_confocal_predicted_error_of_the_direct_sum() {
    let pulse = Pulse::new(3.0 * SPACING, 4.0).unwrap();
    let depths = Depths::new(0.1, 0.3, 0.05);
    let sc = scene(&[[0.01, -0.01, 0.2], [-0.05, 0.03, 0.28]]);
    let lasers = [[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [0.0, 0.06, 0.0]];
    let scans: Vec<Transient> = lasers.iter().map(|&l| scan(12, l, &sc)).collect();
    let pc = PairedCapture::from_laser_scans(&scans).unwrap();
    assert_eq!(pc.len(), 3 * 144);
    let auto = reconstruct_pairs(
        &pc,
        &pulse,
        depths,
        &PairOptions::default()
            .with_keep_field(true)
            .with_predict(true),
    )
    .unwrap();
    assert_eq!(auto.method, PairMethod::LaserScans, "{}", auto.reason);
    assert_eq!(auto.scans, 3);
    let direct = reconstruct_pairs(
        &pc,
        &pulse,
        depths,
        &PairOptions::default()
            .with_method(PairMethod::Direct)
            .with_keep_field(true),
    )
    .unwrap();
    let measured = rel_l2(c64(field(&auto)).iter(), c64(field(&direct)).iter());
    // ‖Σ_k ΔU_k‖ ≤ Σ_k η_k ‖U_k‖ with η_k each scan's capture-weighted prediction.
    let mut bound = 0.0;
    for s in &scans {
        let plan = ReconstructionPlan::new(
            s,
            &pulse,
            depths,
            &ReconOptions::default()
                .with_method(ReconMethod::NonConfocal)
                .with_keep_field(true),
        )
        .unwrap();
        let eta = plan.predicted_error_for(s).unwrap().relative_l2;
        let u = nlos_core::transient::reconstruct::reconstruct(s, &plan, None).unwrap();
        let norm: f64 = u
            .field
            .unwrap()
            .iter()
            .map(|v| f64::from(v.norm_sqr()))
            .sum::<f64>()
            .sqrt();
        bound += eta * norm;
    }
    let total: f64 = field(&auto)
        .iter()
        .map(|v| f64::from(v.norm_sqr()))
        .sum::<f64>()
        .sqrt();
    let predicted = bound / total;
    println!("laser scans vs direct: measured {measured:.3e}, predicted {predicted:.3e}");
    assert!(measured <= predicted, "{measured} > {predicted}");
    // The reconstruction's own prediction is the same sum (over ‖ΣU_k‖ of its own field).
    let own = auto.predicted_error.expect("asked for");
    assert!(
        (own - predicted).abs() <= 1e-6 * predicted,
        "{own} vs {predicted}"
    );
    // The brightest voxel is at the nearer scatterer (x = 0.01, y = -0.01, z = 0.2).
    let (d, i, j) = argmax(&auto.intensity);
    let at = [
        auto.output.x.coord(j),
        auto.output.y.coord(i),
        auto.depths[d],
    ];
    assert!(
        (at[0] - 0.01).abs() < 1e-9 && (at[1] + 0.01).abs() < 1e-9 && (at[2] - 0.2).abs() < 1e-9,
        "peak at {at:?}"
    );
}

fn argmax(a: &ndarray::Array3<f32>) -> (usize, usize, usize) {
    a.indexed_iter()
        .fold(
            ((0, 0, 0), f32::MIN),
            |m, (i, &v)| if v > m.1 { (i, v) } else { m },
        )
        .0
}

/// Σ_i Σ_q a|P_i(f_q)| / |v − s_i|: the field of a perfect focus at `v`, the scale of the
/// midpoint bound.
fn focus_magnitude(pc: &PairedCapture, pulse: &Pulse, v: [f64; 3]) -> f64 {
    let band = FrequencyBand::new(
        pulse,
        pc.nt(),
        pc.bin_m(),
        ReconOptions::default().threshold,
    )
    .unwrap();
    let p = pc.len();
    let rows = pc
        .data()
        .to_owned()
        .into_shape_with_order((1, p, pc.nt()))
        .unwrap();
    let proxy = Transient::new(
        rows,
        Grid2::new(
            Grid1::centered(p, 1.0).unwrap(),
            Grid1::centered(1, 1.0).unwrap(),
        ),
        pc.t0_m(),
        pc.bin_m(),
        Acquisition::Confocal,
    )
    .unwrap();
    let pf = phasor_field(&proxy, &band).unwrap();
    let mut s = 0.0;
    for (i, sp) in pc.sensors().iter().enumerate() {
        let r = ((v[0] - sp[0]).powi(2) + (v[1] - sp[1]).powi(2) + v[2].powi(2)).sqrt();
        for q in 0..band.len() {
            s += f64::from(pf.data[[q, 0, i]].norm()) / r;
        }
    }
    s * pc.cell_area_m2()
}

#[test]
fn midpoint_approximation_is_within_its_bound_swept_over_separations_and_depths() {
    let pulse = Pulse::new(3.0 * SPACING, 4.0).unwrap();
    let mut checked = 0;
    for &(offset, z0) in &[
        ([0.0, 0.0], 0.1),
        ([0.02, 0.0], 0.1),
        ([0.04, 0.02], 0.15),
        ([0.08, 0.0], 0.2),
        ([0.12, -0.08], 0.3),
    ] {
        // Every sensor of a 10 × 10 grid paired with a laser spot `offset` away.
        let wall = Grid2::square(10, SPACING).unwrap();
        let (mut lasers, mut sensors) = (Vec::new(), Vec::new());
        for i in 0..10 {
            for j in 0..10 {
                let s = [wall.x.coord(j), wall.y.coord(i), 0.0];
                sensors.push(s);
                lasers.push([s[0] + offset[0], s[1] + offset[1], 0.0]);
            }
        }
        let target = [0.01, -0.03, z0 + 0.05];
        let pc = paired(&lasers, &sensors, &scene(&[target]));
        let depths = Depths::new(z0, z0 + 0.1, 0.05);
        let exact = reconstruct_pairs(
            &pc,
            &pulse,
            depths,
            &PairOptions::default()
                .with_method(PairMethod::Direct)
                .with_keep_field(true),
        )
        .unwrap();
        let mid = reconstruct_pairs(
            &pc,
            &pulse,
            depths,
            &PairOptions::default()
                .with_method(PairMethod::Midpoint)
                .with_confocal_method(ReconMethod::ConfocalExact)
                .with_output(Some(exact.output))
                .with_keep_field(true),
        )
        .unwrap();
        let report = mid.midpoint.as_ref().unwrap();
        let bound = report.error.total;
        let f_max = *exact.band.freqs.last().unwrap();
        let h = 0.5 * offset[0].hypot(offset[1]);
        let expect = midpoint_error(h, z0, f_max).unwrap();
        assert!(
            (report.error.total - expect.total).abs() <= 1e-12,
            "{report:?} vs {expect:?}"
        );
        // Largest field error over the largest focus magnitude of the volume.
        let (de, dm) = (field(&exact), field(&mid));
        let mut err = 0.0f64;
        let mut scale = 0.0f64;
        for ((d, i, j), u) in de.indexed_iter() {
            err = err.max(f64::from((*u - dm[[d, i, j]]).norm()));
            let v = [
                exact.output.x.coord(j),
                exact.output.y.coord(i),
                exact.depths[d],
            ];
            scale = scale.max(focus_magnitude(&pc, &pulse, v));
        }
        // The exact confocal path's own f32 error (≤ 2e-6) besides the bound.
        let measured = err / scale;
        println!("offset {offset:?}, z0 {z0}: measured {measured:.3e}, bound {bound:.3e}");
        assert!(measured <= bound + 2e-6, "{measured} > {bound}");
        // Not vacuous: where the bound says something, the error reaches a tenth of it.
        if bound > 0.0 && bound < 1.0 {
            assert!(measured >= 0.1 * bound, "{measured} far below {bound}");
        }
        checked += 1;
    }
    assert_eq!(checked, 5);
}

#[test]
fn a_confocal_pair_list_takes_the_exact_midpoint_path() {
    let pulse = Pulse::new(3.0 * SPACING, 4.0).unwrap();
    let depths = Depths::new(0.1, 0.2, 0.05);
    let wall = Grid2::square(8, SPACING).unwrap();
    let t = simulate(
        &scene(&[[0.0, 0.02, 0.15]]),
        &wall,
        Acquisition::Confocal,
        &options(),
    )
    .unwrap();
    let (mut lasers, mut data) = (Vec::new(), Array2::<f32>::zeros((64, NT)));
    for i in 0..8 {
        for j in 0..8 {
            lasers.push([wall.x.coord(j), wall.y.coord(i), 0.0]);
            data.row_mut(i * 8 + j)
                .assign(&t.data().slice(ndarray::s![i, j, ..]));
        }
    }
    let pc = PairedCapture::new(data, lasers.clone(), lasers, 0.0, BIN).unwrap();
    assert!(pc.is_confocal());
    let r = reconstruct_pairs(&pc, &pulse, depths, &PairOptions::default()).unwrap();
    assert_eq!(r.method, PairMethod::Midpoint, "{}", r.reason);
    let m = r.midpoint.as_ref().unwrap();
    assert_eq!((m.error.total, m.fill, m.merged), (0.0, 1.0, 0));
    let direct = nlos_core::transient::reconstruct::reconstruct_with(
        &t,
        &pulse,
        depths,
        &ReconOptions::default(),
        None,
    )
    .unwrap();
    assert_eq!(r.intensity, direct.intensity);
}

#[test]
fn paired_captures_refuse_bad_input_with_clear_errors() {
    let d = Array2::<f32>::zeros((2, 8));
    let p = vec![[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]];
    let e = PairedCapture::new(d.clone(), p.clone(), p[..1].to_vec(), 0.0, BIN).unwrap_err();
    assert!(matches!(e, NlosError::ShapeMismatch { .. }), "{e}");
    let mut bad = d.clone();
    bad[[1, 3]] = f32::NAN;
    assert!(PairedCapture::new(bad, p.clone(), p.clone(), 0.0, BIN).is_err());
    let nan = vec![[0.0, f64::NAN, 0.0], [0.02, 0.0, 0.0]];
    assert!(PairedCapture::new(d.clone(), nan, p.clone(), 0.0, BIN).is_err());
    assert!(PairedCapture::new(d.clone(), p.clone(), p.clone(), 0.0, 0.0).is_err());
    assert!(PairedCapture::new(Array2::zeros((0, 8)), vec![], vec![], 0.0, BIN).is_err());

    // A paired scan has no laser scans; a direct sum above its limit is refused.
    let sc = scene(&[[0.0, 0.0, 0.2]]);
    let sensors: Vec<[f64; 3]> = (0..6).map(|j| [j as f64 * SPACING, 0.0, 0.0]).collect();
    let lasers: Vec<[f64; 3]> = sensors.iter().map(|s| [s[0] + 0.1, 0.0, 0.0]).collect();
    let pc = paired(&lasers, &sensors, &sc);
    assert!(pc.laser_scans().is_none());
    let pulse = Pulse::new(3.0 * SPACING, 4.0).unwrap();
    let depths = Depths::new(0.1, 0.3, 0.05);
    let e = reconstruct_pairs(
        &pc,
        &pulse,
        depths,
        &PairOptions::default().with_method(PairMethod::LaserScans),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("one regular grid per laser spot"),
        "{e}"
    );
    let e = reconstruct_pairs(
        &pc,
        &pulse,
        depths,
        &PairOptions::default()
            .with_method(PairMethod::Direct)
            .with_max_direct_terms(10),
    )
    .unwrap_err();
    assert!(matches!(e, NlosError::TooLarge { .. }), "{e}");
    // Auto above the limit falls back to the midpoint path and says so.
    let r = reconstruct_pairs(
        &pc,
        &pulse,
        depths,
        &PairOptions::default().with_max_direct_terms(10),
    )
    .unwrap();
    assert_eq!(r.method, PairMethod::Midpoint);
    assert!(r.reason.contains("above the limit"), "{}", r.reason);
    // Midpoints off any regular grid, or a spot off the wall, are refused.
    let mut off = lasers.clone();
    off[2][0] += 0.013;
    let pc2 = paired(&off, &sensors, &sc);
    let e = pc2.midpoints().unwrap_err();
    assert!(e.to_string().contains("regular grid"), "{e}");
    let mut up = lasers;
    up[0][2] = 0.1;
    let e = paired(&up, &sensors, &sc).midpoints().unwrap_err();
    assert!(e.to_string().contains("on the wall plane"), "{e}");
}
