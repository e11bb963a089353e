//! Closed-form fields shared by the tests, the benchmarks and the demo (docs/closed_forms.md):
//! the exact complex-source-point beam and the Fresnel-diffracted slit.

use std::f64::consts::{PI, TAU};

use ndarray::Array2;
use num_complex::Complex64;

use crate::propagation::grid::Grid2;

/// The complex-source-point (CSP) beam `U(ρ, z) = e^{jkR_c}/R_c`, `R_c = √(ρ² + q²)`,
/// `q = z − j z_R`: an exact Helmholtz solution whose paraxial limit is the Gaussian beam of
/// Rayleigh range `z_R`. All lengths in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CspBeam {
    /// Wavelength λ (m).
    pub wavelength_m: f64,
    /// Rayleigh range z_R (m).
    pub rayleigh_range_m: f64,
}

impl CspBeam {
    /// Wavenumber `k = 2π/λ` (rad/m).
    pub fn k(&self) -> f64 {
        TAU / self.wavelength_m
    }

    /// Waist radius `w₀ = √(z_R λ/π)` (m) of the paraxial (Gaussian) limit.
    pub fn waist_m(&self) -> f64 {
        (self.rayleigh_range_m * self.wavelength_m / PI).sqrt()
    }

    /// The field at squared transverse distance `rho2` (m²) and axial position `z` (m), up to the
    /// constant factor `e^{−k z_R}`: evaluated as `e^{jkz} e^{jkρ²/(R_c+q)}/R_c`, since
    /// `R_c − q = ρ²/(R_c + q)` and `e^{jkq} = e^{jkz} e^{k z_R}` would overflow. The branch of
    /// `R_c` has `Im R_c ≤ 0`: the principal root for `z > 0` and its limit at `z = 0⁺`.
    /// Singular (infinite) only on the ring `ρ = z_R` of the plane `z = 0`.
    pub fn field(&self, rho2: f64, z: f64) -> Complex64 {
        let k = self.k();
        let q = Complex64::new(z, -self.rayleigh_range_m);
        let mut rc = (Complex64::new(rho2, 0.0) + q * q).sqrt();
        if rc.im > 0.0 {
            rc = -rc;
        }
        let carrier = Complex64::new(0.0, k * z).exp();
        let excess = (Complex64::new(0.0, k * rho2) / (rc + q)).exp();
        carrier * excess / rc
    }

    /// The field sampled on `grid` (shape `(ny, nx)`) in the plane at `z` (m).
    pub fn sample(&self, grid: &Grid2, z: f64) -> Array2<Complex64> {
        let (xs, ys) = (grid.x.coords(), grid.y.coords());
        Array2::from_shape_fn(grid.shape(), |(i, j)| {
            self.field(xs[j] * xs[j] + ys[i] * ys[i], z)
        })
    }
}

/// Fresnel-diffracted field of a unit plane wave through the slit `[−a, a]` at `x`, distance `z`
/// (docs/closed_forms.md §2), without the carrier `e^{jkz}`:
/// `{[C(s₂) − C(s₁)] + j[S(s₂) − S(s₁)]}/√(2j)`, `s₁,₂ = √(2/(λz))(∓a − x)`.
pub fn fresnel_slit(x: f64, a: f64, z: f64, wavelength: f64) -> Complex64 {
    let s = (2.0 / (wavelength * z)).sqrt();
    let (c1, s1) = crate::math::special::fresnel_cs(s * (-a - x));
    let (c2, s2) = crate::math::special::fresnel_cs(s * (a - x));
    let sqrt2j = Complex64::new(1.0, 1.0); // √(2j) = 1 + j
    Complex64::new(c2 - c1, s2 - s1) / sqrt2j
}

/// The 1D Fresnel integral of a Gaussian on a carrier,
/// `f_z(x) = (jλz)^{−1/2} ∫ g(x') e^{jπ(x − x')²/(λz)} dx'` with
/// `g(x) = e^{−(x − a)²/(2s²)} e^{j2πcx}` (a: `center_m`, s: `sigma_m`, c: `carrier_cycles_per_m`),
/// without the carrier `e^{jkz}` — the field that the 1D Fresnel kernel
/// ([`crate::KernelKind::Fresnel`]) propagates `g` to, whose WDF is the shear `W_g(x − λzν, ν)`
/// (paper Eq. 9). With `α = 1/(2s²)`, `β = π/(λz)`, `A = α − jβ` and `P = αa + jπc`, the
/// Gaussian integral `∫e^{−Ax² + Bx} dx = √(π/A) e^{B²/(4A)}` (principal roots) gives
/// `f_z = √(β/(jA)) exp(jαβx²/A − 2jβPx/A + P²/A − αa²)`, the `β²x²` terms cancelled by hand so
/// that large `βx²` loses no digits. Lengths in metres; `z > 0`.
pub fn fresnel_gaussian_1d(
    x: f64,
    center_m: f64,
    sigma_m: f64,
    carrier_cycles_per_m: f64,
    wavelength_m: f64,
    z_m: f64,
) -> Complex64 {
    let alpha = 1.0 / (2.0 * sigma_m * sigma_m);
    let beta = PI / (wavelength_m * z_m);
    let j = Complex64::new(0.0, 1.0);
    let a = Complex64::new(alpha, -beta);
    let p = Complex64::new(alpha * center_m, PI * carrier_cycles_per_m);
    let amp = (Complex64::new(beta, 0.0) / (j * a)).sqrt();
    let exponent = j * (alpha * beta * x * x) / a - j * (2.0 * beta * x) * p / a + p * p / a
        - alpha * center_m * center_m;
    amp * exponent.exp()
}
