//! Shared scenes of the criterion benchmarks (the benchmarks themselves are in `benches/*.rs`).

#![deny(missing_docs)]

use ndarray::Array2;
use num_complex::Complex64;

/// The median of timings (the upper one of an even count), for the `*_loop` examples.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The comparison problem shared with `scripts/peer_diffractio.py`: a complex-source-point beam
/// (exact Helmholtz solution) with λ = 0.6328 µm on a grid of spacing 0.3 µm, `z_R` = 20 µm, at
/// the plane `z`; propagating it by 40 µm with RS-I is exact.
pub mod csp {
    use super::*;

    /// Wavelength (m).
    pub const WAVELENGTH: f64 = 0.6328e-6;
    /// Grid spacing (m).
    pub const SPACING: f64 = 0.3e-6;
    /// Rayleigh range of the beam (m).
    pub const Z_R: f64 = 20e-6;
    /// Propagation distance (m).
    pub const DISTANCE: f64 = 40e-6;

    /// The RS-I kernel of the comparison: forward by [`DISTANCE`] at [`WAVELENGTH`].
    pub fn rs1_kernel() -> nlos_core::Kernel {
        use nlos_core::{Direction, Kernel, KernelKind};
        Kernel::new(KernelKind::Rs1, WAVELENGTH, DISTANCE, Direction::Forward)
            .expect("the comparison's kernel is valid")
    }

    /// The beam on an `n × n` centred grid at plane `z` (m).
    pub fn field(n: usize, z: f64) -> Array2<Complex64> {
        let k = std::f64::consts::TAU / WAVELENGTH;
        let c = (n as f64 - 1.0) / 2.0;
        Array2::from_shape_fn((n, n), |(i, j)| {
            let (x, y) = ((j as f64 - c) * SPACING, (i as f64 - c) * SPACING);
            let rho2 = x * x + y * y;
            let q = Complex64::new(z, -Z_R);
            let mut rc = (Complex64::new(rho2, 0.0) + q * q).sqrt();
            if rc.im > 0.0 {
                rc = -rc;
            }
            Complex64::new(0.0, k * z).exp() * (Complex64::new(0.0, k) * rho2 / (rc + q)).exp() / rc
        })
    }
}

/// The reconstruction scene of the `reconstruct` and `gpu` benchmarks: the letters "NLOS"
/// (0.5 × 0.2 m) at z = 0.6 m and two faint points, seen from a 1 m wall through 5 mm bins;
/// virtual pulse λ_c = 6 cm, 4 cycles.
pub mod letters {
    use nlos_core::analysis::targets::LetterTarget;
    use nlos_core::transient::capture::{
        Acquisition, AlbedoPlane, Scatterer, SimOptions, SimScene, Transient, simulate,
    };
    use nlos_core::transient::phasor::Pulse;
    use nlos_core::{Grid1, Grid2};

    /// Wall side (m).
    pub const WALL_M: f64 = 1.0;
    /// Time bin (m of optical path).
    pub const BIN_M: f64 = 0.005;
    /// Central wavelength of the virtual pulse (m).
    pub const LAMBDA_C_M: f64 = 0.06;
    /// Cycles of the virtual pulse.
    pub const CYCLES: f64 = 4.0;

    /// The scene.
    pub fn scene() -> SimScene {
        let tg = Grid2::new(
            Grid1::centered(50, 0.01).unwrap(),
            Grid1::centered(20, 0.01).unwrap(),
        );
        SimScene {
            points: vec![
                Scatterer {
                    position: [0.25, 0.2, 0.45],
                    albedo: 1e-3,
                },
                Scatterer {
                    position: [-0.3, -0.25, 0.75],
                    albedo: 1e-3,
                },
            ],
            planes: vec![AlbedoPlane {
                albedo: LetterTarget::nlos(0.5, 0.2).albedo(&tg).unwrap(),
                grid: tg,
                z_m: 0.6,
            }],
        }
    }

    /// Its capture on an `n × n` wall with `nt` bins.
    pub fn capture(n: usize, nt: usize, acq: Acquisition) -> Transient {
        let g = Grid2::square(n, WALL_M / n as f64).unwrap();
        simulate(&scene(), &g, acq, &SimOptions::new(nt, BIN_M)).unwrap()
    }

    /// The virtual pulse.
    pub fn pulse() -> Pulse {
        Pulse::new(LAMBDA_C_M, CYCLES).unwrap()
    }
}
