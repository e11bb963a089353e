//! Reconstructions and PSFs near the relay wall (issue 12).

use nlos_core::Grid2;
use nlos_core::transient::capture::{Acquisition, SimOptions};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    Depths, ReconMethod, ReconOptions, ReconstructionPlan, reconstruct,
};
use nlos_tests::captures::{self, argmax3};

/// Largest distance (m) of the reconstruction's peak depth from the truth near the wall: three
/// planes of 5 mm (measured with λ_c = 6 cm: 10 mm for the exact path and 5 mm for the fast one
/// at 3 cm, at most 5 mm at 5–15 cm; the old exact path's 25–75 mm fail it).
const NEAR_WALL_DEPTH_TOL_M: f64 = 0.015;

/// The reconstruction case: `--method exact` with depths from 5 mm put the brightest
/// plane at the first depth for a point at 3, 5 or 8 cm (the sampled `1/r²` of the round-trip
/// kernel, `Δ²/z²` = 16 under the wall sample at 5 mm for a 2 cm wall spacing, outweighed the
/// focus). The exact path is now the fast path's operator sampled (`e^{jKr}/r`): both peak at
/// the point's depth.
#[test]
fn reconstructions_near_the_wall_peak_at_the_point() {
    let wall = Grid2::square(32, 0.02).unwrap();
    let pulse = Pulse::new(0.06, 4.0).unwrap();
    for z in [0.03, 0.05, 0.08, 0.15] {
        let t = captures::point_capture(
            wall,
            &[(16, 16, z)],
            Acquisition::Confocal,
            &SimOptions::new(512, 0.005),
            1.0,
        );
        for m in [ReconMethod::ConfocalFast, ReconMethod::ConfocalExact] {
            let opts = ReconOptions::default().with_method(m);
            let plan =
                ReconstructionPlan::new(&t, &pulse, Depths::new(0.005, 0.2, 0.005), &opts).unwrap();
            let rec = reconstruct(&t, &plan, None).unwrap();
            let (d, i, j) = argmax3(&rec.intensity);
            let peak = plan.depths()[d];
            println!(
                "point at {z} m, {}: peak depth {peak:.3} m at ({i}, {j})",
                m.name()
            );
            assert!(
                (peak - z).abs() <= NEAR_WALL_DEPTH_TOL_M && (i, j) == (16, 16),
                "{}: point at {z} m, peak at {peak} m ({i}, {j})",
                m.name()
            );
        }
    }
}

/// The PSF case: with the target closer than 3Δ to the wall the peak intensity was
/// 16–17 % low (the capture point-sampled, the focusing kernel cell-averaged) and jumped as z
/// crossed 3Δ. At the target the focused field is `Σ_m |h(x_m − x_t)|² Δ²` (the phases cancel):
/// the PSF's value there must be that sum squared on both sides of 3Δ.
#[test]
fn psf_near_the_wall_matches_the_point_sum_on_both_sides_of_three_spacings() {
    use nlos_core::analysis::aperture::Wall;
    use nlos_core::analysis::psf::{PointTarget, PsfSetup, psf};
    let d = 0.01;
    let wall = Wall::full_square(33, d).unwrap();
    let setup = PsfSetup {
        wall: wall.clone(),
        wavelength_m: 0.04,
        window: None,
    };
    for zr in [0.5, 2.9, 3.1, 10.0] {
        let z = zr * d;
        let p = psf(&setup, PointTarget::on_axis(z)).unwrap();
        let (ny, nx) = p.intensity.dim();
        let got = p.intensity[[ny / 2, nx / 2]];
        let mut sum = 0.0;
        for &y in &wall.grid.y.coords() {
            for &x in &wall.grid.x.coords() {
                sum += d * d / (x * x + y * y + z * z);
            }
        }
        let want = sum * sum;
        let e = (got - want).abs() / want;
        println!(
            "z = {zr} spacings: PSF at the target {got:.6e}, point sum {want:.6e}, rel {e:.2e}"
        );
        assert!(e < 1e-12, "z = {zr} spacings: {e:e}");
    }
}
