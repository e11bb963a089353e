//! Fig. 6: aperture coding of the relay wall (paper section 4.1): the letters target imaged
//! through Type 1 (square), half-blocked, Type 2 (circle) and Type 3a–c (random) apertures.

use ndarray::Array2;

use super::PaperSetup;
use crate::analysis::aperture::{Aperture, CodingResult, aperture_coding_albedo};
use crate::analysis::illumination::Illumination;
use crate::analysis::targets::LetterTarget;
use crate::error::Result;

/// The depth and seed of Fig. 6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fig6Spec {
    /// Depth of the letters (m; the paper does not give one).
    pub z_m: f64,
    /// Seed of the random apertures.
    pub seed: u64,
}

impl Fig6Spec {
    /// The figure's values: z = 1 m, seed 1.
    pub fn paper() -> Self {
        Self { z_m: 1.0, seed: 1 }
    }

    /// The apertures of the figure on a wall of half side `n`: square, half-blocked square,
    /// circle, and the three random types of [`Aperture::paper_random_types`].
    pub fn apertures(&self, n: f64) -> Vec<Aperture> {
        let mut a = vec![
            Aperture::Square { half_side_m: n },
            Aperture::HalfBlockedSquare { half_side_m: n },
            Aperture::Circle { radius_m: n },
        ];
        a.extend(Aperture::paper_random_types(self.seed));
        a
    }
}

/// Everything Fig. 6 shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig6 {
    /// The spec it was computed for.
    pub spec: Fig6Spec,
    /// The letters target.
    pub target: LetterTarget,
    /// Its albedo on the wall grid.
    pub albedo: Array2<f64>,
    /// The illumination (confocal).
    pub illumination: Illumination,
    /// Per aperture: T, p_o, p_r and the quality of |p_r|.
    pub runs: Vec<CodingResult>,
}

/// Computes Fig. 6 on `setup`.
///
/// Errors: those of the albedo and of [`aperture_coding_albedo`].
pub fn fig6(setup: &PaperSetup, spec: &Fig6Spec) -> Result<Fig6> {
    let target = setup.letters();
    let albedo = target.albedo(&setup.grid)?;
    let illumination = Illumination::confocal();
    let runs = aperture_coding_albedo(
        &setup.grid,
        &spec.apertures(setup.half_side_m),
        setup.wavelength_m,
        spec.z_m,
        &illumination,
        albedo.view(),
    )?;
    Ok(Fig6 {
        spec: *spec,
        target,
        albedo,
        illumination,
        runs,
    })
}

#[cfg(test)]
mod tests {
    use super::super::small_setup;
    use super::*;
    use crate::analysis::aperture::image_quality;

    /// Random aperture open fractions: binomial 3σ of 51² samples.
    const OPEN_FRACTION_SIGMAS: f64 = 3.0;

    #[test]
    fn fig6_small() {
        let s = small_setup();
        let f = fig6(&s, &Fig6Spec { z_m: 0.5, seed: 1 }).unwrap();
        assert_eq!(f.runs.len(), 6);
        assert_eq!(f.runs[0].open_fraction, 1.0);
        let n = (s.samples() * s.samples()) as f64;
        for (r, p) in f.runs[3..].iter().zip([0.5, 0.8, 0.9]) {
            let sigma = (p * (1.0 - p) / n).sqrt();
            assert!((r.open_fraction - (1.0 - p)).abs() <= OPEN_FRACTION_SIGMAS * sigma);
        }
        for r in &f.runs {
            // The reported quality is that of the returned reconstruction.
            let (c, e) =
                image_quality(r.reconstruction.mapv(|v| v.norm()).view(), f.albedo.view()).unwrap();
            assert_eq!((c, e), (r.correlation, r.nrmse));
        }
        let corr: Vec<f64> = f.runs.iter().map(|r| r.correlation).collect();
        eprintln!("fig6 small correlations {corr:?}");
        assert!(corr[0] > corr[5], "{corr:?}");
    }
}
