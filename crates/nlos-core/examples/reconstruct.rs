//! Simulates a confocal capture of one point 0.5 m behind a 1 m relay wall and reconstructs
//! it by phasor fields (paper Eqs. 11–14); prints where the brightest voxel lands.
//!
//! `cargo run --release -p nlos-core --example reconstruct`

use nlos_core::Grid2;
use nlos_core::transient::capture::{Acquisition, Scatterer, SimOptions, SimScene, simulate};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{Depths, ReconOptions, reconstruct_with};

fn main() -> Result<(), nlos_core::NlosError> {
    let wall = Grid2::square(64, 1.0 / 63.0)?;
    let truth = [0.1, -0.15, 0.5];
    let scene = SimScene {
        points: vec![Scatterer {
            position: truth,
            albedo: 1.0,
        }],
        planes: vec![],
    };
    // 1024 bins of 5 mm of optical path (16.7 ps).
    let capture = simulate(
        &scene,
        &wall,
        Acquisition::Confocal,
        &SimOptions::new(1024, 0.005),
    )?;
    // Virtual pulse: central wavelength 6 cm (about 4 wall spacings), 4 cycles.
    let pulse = Pulse::new(0.06, 4.0)?;
    let rec = reconstruct_with(
        &capture,
        &pulse,
        Depths::new(0.3, 0.7, 0.01),
        &ReconOptions::default(),
        None,
    )?;
    println!("{}", rec.plan);
    let ((d, i, j), peak) =
        rec.intensity
            .indexed_iter()
            .fold(
                ((0, 0, 0), f32::MIN),
                |b, (idx, &v)| if v > b.1 { (idx, v) } else { b },
            );
    let out = rec.plan.output_grid();
    println!(
        "peak {peak:.3e} at (x, y, z) = ({:.3}, {:.3}, {:.3}) m; truth ({}, {}, {}) m; {:.1} ms",
        out.x.coord(j),
        out.y.coord(i),
        rec.plan.depths()[d],
        truth[0],
        truth[1],
        truth[2],
        rec.timings.total_s * 1e3
    );
    Ok(())
}
