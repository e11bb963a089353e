//! The spatial-sampling figure (paper section 4.2, Eq. 21): `ν_max(Z)` of the captured field of
//! the letters target over depth, the recommended spacing `1/(2ν_max)` and the samples saved
//! against the `λ/2` rule, confocal and non-confocal.

use super::PaperSetup;
use crate::analysis::illumination::Illumination;
use crate::analysis::sampling::{SamplingPoint, SamplingStudy, sampling_criterion};
use crate::analysis::targets::LetterTarget;
use crate::error::Result;

/// The depths and ε of the sampling figure.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplingSpec {
    /// Depths Z (m).
    pub depths_m: Vec<f64>,
    /// ε: the fraction of spectral energy allowed above ν_max.
    pub energy_epsilon: f64,
}

impl SamplingSpec {
    /// The figure's values: 0.25 to 3 m every 0.25 m, ε = 0.01 (99 % of the energy).
    pub fn paper() -> Self {
        Self {
            depths_m: (1..=12).map(|k| k as f64 * 0.25).collect(),
            energy_epsilon: 0.01,
        }
    }
}

/// One illumination's curve.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplingCurve {
    /// [`Illumination::name`].
    pub illumination: &'static str,
    /// One point per depth.
    pub points: Vec<SamplingPoint>,
    /// Whether ν_max(Z) never increases from one depth to the next (the paper's expectation).
    pub nu_max_non_increasing: bool,
}

/// Everything the sampling figure shows.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplingFigure {
    /// The spec it was computed for.
    pub spec: SamplingSpec,
    /// The letters target.
    pub target: LetterTarget,
    /// Confocal, then non-confocal at the wall centre.
    pub curves: Vec<SamplingCurve>,
}

/// Computes the sampling figure on `setup` (its spacing must be ≤ λ/4 for ν_max not to be
/// capped by the grid; the paper's 1 cm at λ = 4 cm is).
///
/// Errors: those of the albedo and of [`sampling_criterion`].
pub fn sampling(setup: &PaperSetup, spec: &SamplingSpec) -> Result<SamplingFigure> {
    let target = setup.letters();
    let curves = [Illumination::confocal(), Illumination::center_point()]
        .iter()
        .map(|ill| curve(setup, spec, ill, &target))
        .collect::<Result<Vec<_>>>()?;
    Ok(SamplingFigure {
        spec: spec.clone(),
        target,
        curves,
    })
}

fn curve(
    setup: &PaperSetup,
    spec: &SamplingSpec,
    ill: &Illumination,
    target: &LetterTarget,
) -> Result<SamplingCurve> {
    let study = SamplingStudy::for_target(
        &setup.grid,
        setup.wavelength_m,
        &spec.depths_m,
        spec.energy_epsilon,
        ill,
        target,
    )?;
    let points = sampling_criterion(&study)?;
    let nu_max_non_increasing = points
        .windows(2)
        .all(|p| p[1].nu_max_cycles_per_m <= p[0].nu_max_cycles_per_m);
    Ok(SamplingCurve {
        illumination: ill.name(),
        points,
        nu_max_non_increasing,
    })
}

#[cfg(test)]
mod tests {
    use super::super::small_setup;
    use super::*;

    #[test]
    fn sampling_small() {
        let s = small_setup();
        let spec = SamplingSpec {
            depths_m: vec![0.5, 1.0, 2.0],
            energy_epsilon: 0.01,
        };
        let f = sampling(&s, &spec).unwrap();
        assert_eq!(f.curves.len(), 2);
        let lambda = s.wavelength_m;
        for c in &f.curves {
            for p in &c.points {
                // ν_max is inside the propagating band |ν| ≤ 1/λ (plus one padded bin), and the
                // spacing is 1/(2ν_max).
                assert!(p.nu_max_cycles_per_m > 0.0 && p.nu_max_cycles_per_m < 1.1 / lambda);
                let want = 1.0 / (2.0 * p.nu_max_cycles_per_m);
                assert!((p.recommended_spacing_m - want).abs() <= 1e-15 * want);
                // Samples at λ/2 over the 0.51 m wall: ⌈0.51/0.02⌉² = 26².
                assert_eq!(p.samples_half_wavelength, 26 * 26);
            }
            // The flag is that of the curve: confocal measured 16.4, 14.9, 15.3 cycles/m (not
            // monotone), non-confocal 20.7, 20.6, 18.6 (non-increasing).
            let nu: Vec<f64> = c.points.iter().map(|p| p.nu_max_cycles_per_m).collect();
            assert_eq!(
                c.nu_max_non_increasing,
                nu.windows(2).all(|w| w[1] <= w[0]),
                "{nu:?}"
            );
            eprintln!(
                "sampling small {}: nu_max {:?}",
                c.illumination,
                c.points
                    .iter()
                    .map(|p| p.nu_max_cycles_per_m)
                    .collect::<Vec<_>>()
            );
        }
    }
}
