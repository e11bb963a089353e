//! The Wigner Distribution Function of a chirped Gaussian: its ridge follows the instantaneous
//! frequency ν(x) = a·x, and its ν-marginal is |f(x)|² (docs/equations.md §2).
//!
//! `cargo run --release -p nlos-core --example wdf`

use ndarray::Array1;
use nlos_core::wigner::wdf1d::{WdfOptions, wdf};
use nlos_core::{Complex64, Grid1};

fn main() -> Result<(), nlos_core::NlosError> {
    let (n, dx) = (512, 1e-2);
    let grid = Grid1::centered(n, dx)?;
    let (s, a) = (0.6, 8.0); // envelope width (m), chirp rate (cycles/m²)
    let signal = Array1::from_shape_fn(n, |j| {
        let x = grid.coord(j);
        let phase = std::f64::consts::PI * a * x * x;
        Complex64::from_polar((-(x / s).powi(2)).exp(), phase)
    });
    let w = wdf(signal.view(), &grid, &WdfOptions::default())?;
    let (nx, nnu) = w.values.dim();
    println!(
        "WDF {nx} x {nnu}: x from {:.3} m by {:.4} m, ν from {:.2} cycles/m by {:.3}",
        w.x0_m, w.dx_m, w.nu0_cycles_per_m, w.dnu_cycles_per_m
    );
    for x_target in [-0.5, 0.0, 0.5] {
        let row = ((x_target - w.x0_m) / w.dx_m).round() as usize;
        let (col, _) = w
            .values
            .row(row)
            .iter()
            .enumerate()
            .fold((0, f64::MIN), |b, (c, &v)| if v > b.1 { (c, v) } else { b });
        let nu = w.nu0_cycles_per_m + col as f64 * w.dnu_cycles_per_m;
        println!(
            "x = {x_target:+.2} m: ridge at ν = {nu:+.3} cycles/m (a·x = {:+.3})",
            a * x_target
        );
    }
    Ok(())
}
