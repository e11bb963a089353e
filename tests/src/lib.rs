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
