//! Propagates a complex-source-point beam 40 µm with the Rayleigh–Sommerfeld I kernel and
//! compares the result with the beam's exact closed form (docs/closed_forms.md §2).
//!
//! `cargo run --release -p nlos-core --example propagate`

use nlos_core::closed_forms::CspBeam;
use nlos_core::propagation::{Plan, PropagationOptions, Propagator};
use nlos_core::{Direction, Grid2, Kernel, KernelKind};

fn main() -> Result<(), nlos_core::NlosError> {
    let (n, dx, wavelength) = (256, 0.3e-6, 0.6328e-6);
    let (z_in, z_out) = (10e-6, 50e-6);
    let grid = Grid2::square(n, dx)?;
    let beam = CspBeam {
        wavelength_m: wavelength,
        rayleigh_range_m: 20e-6,
    };
    println!("beam waist {:.2} µm", beam.waist_m() * 1e6);
    let kernel = Kernel::new(
        KernelKind::Rs1,
        wavelength,
        z_out - z_in,
        Direction::Forward,
    )?;
    let plan = Plan::new_2d(grid, grid, kernel, PropagationOptions::default())?;
    println!("{plan}");
    let propagator = Propagator::new(&plan)?;
    let output = propagator.propagate_2d(beam.sample(&grid, z_in).view())?;
    let exact = beam.sample(&grid, z_out);
    let (mut num, mut den) = (0.0, 0.0);
    for (a, b) in output.iter().zip(exact.iter()) {
        num += (a - b).norm_sqr();
        den += b.norm_sqr();
    }
    println!(
        "relative L2 error against the exact beam: {:.2e}",
        (num / den).sqrt()
    );
    Ok(())
}
