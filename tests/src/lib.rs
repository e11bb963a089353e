//! Shared helpers of the workspace-level accuracy tests: seeded random fields and closed-form
//! fields of docs/closed_forms.md §2. The error norms are [`nlos_core::metrics`].

#![deny(missing_docs)]

use ndarray::{Array1, Array2};
use nlos_core::math::rng::SplitMix64;
use num_complex::Complex64;

/// Seeded random test fields on the core's one generator
/// ([`nlos_core::math::rng::SplitMix64`]): the same streams as before it was shared.
#[derive(Debug, Clone)]
pub struct Rng(SplitMix64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(SplitMix64::new(seed))
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0.signed_unit()
    }

    /// A complex value with both parts uniform in [-1, 1).
    pub fn complex(&mut self) -> Complex64 {
        Complex64::new(self.uniform(), self.uniform())
    }

    /// A random 1D field.
    pub fn field1(&mut self, n: usize) -> Array1<Complex64> {
        Array1::from_shape_fn(n, |_| self.complex())
    }

    /// A random 2D field of shape `(ny, nx)`.
    pub fn field2(&mut self, ny: usize, nx: usize) -> Array2<Complex64> {
        Array2::from_shape_fn((ny, nx), |_| self.complex())
    }
}

/// Complex-source-point beam `e^{jkR_c}/R_c` at squared transverse distance `rho2` and axial
/// position `z` ([`nlos_core::closed_forms::CspBeam::field`]).
pub fn csp_beam(rho2: f64, z: f64, z_r: f64, wavelength: f64) -> Complex64 {
    nlos_core::closed_forms::CspBeam {
        wavelength_m: wavelength,
        rayleigh_range_m: z_r,
    }
    .field(rho2, z)
}

pub use nlos_core::closed_forms::fresnel_slit;

/// Synthetic captures and volume comparisons shared by the reconstruction tests of the
/// workspace and of the GPU backend.
pub mod captures {
    use ndarray::Array3;
    use nlos_core::Grid2;
    use nlos_core::transient::capture::{
        Acquisition, Scatterer, SimOptions, SimScene, Transient, simulate,
    };
    use num_complex::Complex32;

    /// A capture of unit-albedo point scatterers `(ix, iy, z)` in front of wall samples
    /// `(ix, iy)`, through the analytic simulator, counts times `scale`.
    pub fn point_capture(
        wall: Grid2,
        points: &[(usize, usize, f64)],
        acquisition: Acquisition,
        options: &SimOptions,
        scale: f32,
    ) -> Transient {
        let scene = SimScene {
            points: points
                .iter()
                .map(|&(ix, iy, z)| Scatterer {
                    position: [wall.x.coord(ix), wall.y.coord(iy), z],
                    albedo: 1.0,
                })
                .collect(),
            planes: vec![],
        };
        let t = simulate(&scene, &wall, acquisition, options).unwrap();
        if scale == 1.0 {
            return t;
        }
        let data = t.data().mapv(|v| v * scale);
        Transient::new(data, *t.grid(), t.t0_m(), t.bin_m(), t.acquisition()).unwrap()
    }

    /// Index `(z, y, x)` of the largest voxel.
    pub fn argmax3(v: &Array3<f32>) -> (usize, usize, usize) {
        let mut best = ((0, 0, 0), f32::MIN);
        for (idx, &x) in v.indexed_iter() {
            if x > best.1 {
                best = (idx, x);
            }
        }
        best.0
    }

    /// Relative L2 of the complex field `a` against `b`, accumulated in f64.
    pub fn field_rel_l2(a: &Array3<Complex32>, b: &Array3<Complex32>) -> f64 {
        let num: f64 = a
            .iter()
            .zip(b)
            .map(|(x, y)| f64::from((x - y).norm_sqr()))
            .sum();
        let den: f64 = b.iter().map(|y| f64::from(y.norm_sqr())).sum();
        (num / den).sqrt()
    }
}
