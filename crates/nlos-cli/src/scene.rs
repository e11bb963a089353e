//! Built-in scenes with closed-form fields, for the demo (docs/closed_forms.md §2): the beam
//! itself is [`nlos_core::closed_forms::CspBeam`]; its error metric is
//! [`nlos_core::metrics::rel_l2_where`].

pub use nlos_core::closed_forms::CspBeam;

#[cfg(test)]
mod tests {
    use nlos_core::Complex64;

    use super::*;

    const BEAM: CspBeam = CspBeam {
        wavelength_m: 0.6328e-6,
        rayleigh_range_m: 20e-6,
    };

    #[test]
    fn on_axis_value_and_branch() {
        // ρ = 0: R_c = q (Im < 0), U = e^{jkz}/q.
        let z = 40e-6;
        let u = BEAM.field(0.0, z);
        let q = Complex64::new(z, -20e-6);
        let want = Complex64::new(0.0, BEAM.k() * z).exp() / q;
        assert!((u - want).norm() <= 1e-12 * want.norm(), "{u} vs {want}");
        // Inside the source disk at z = 0 the field is finite and Gaussian-like.
        let u0 = BEAM.field(0.0, 0.0);
        let u1 = BEAM.field(BEAM.waist_m().powi(2), 0.0);
        let ratio = u1.norm() / u0.norm();
        assert!((ratio - (-1.0f64).exp()).abs() < 0.05, "{ratio}");
    }

    #[test]
    fn stable_form_matches_the_direct_form_where_it_does_not_overflow() {
        // A short Rayleigh range keeps e^{k z_R} representable.
        let b = CspBeam {
            wavelength_m: 1.0,
            rayleigh_range_m: 2.0,
        };
        for (rho2, z) in [(0.5, 1.0), (9.0, 3.0), (1.0, 0.0), (25.0, 0.0)] {
            let q = Complex64::new(z, -2.0);
            let mut rc = (Complex64::new(rho2, 0.0) + q * q).sqrt();
            if rc.im > 0.0 {
                rc = -rc;
            }
            let k = b.k();
            let direct = (Complex64::new(0.0, k) * rc).exp() / rc * (-k * 2.0).exp();
            let stable = b.field(rho2, z);
            assert!(
                (direct - stable).norm() <= 1e-10 * direct.norm(),
                "{rho2} {z}: {direct} vs {stable}"
            );
        }
    }
}
