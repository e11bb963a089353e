//! Fig. 6: aperture coding of the relay wall (paper section 4.1): the letters target imaged
//! through Type 1 (square), half-blocked, Type 2 (circle) and Type 3a–c (random) apertures.

use ndarray::{Array2, Array3, Axis};

use super::PaperSetup;
use crate::analysis::aperture::{
    Aperture, CodingResult, aperture_coding_albedo, image_quality, open_fraction,
};
use crate::analysis::illumination::Illumination;
use crate::analysis::targets::LetterTarget;
use crate::error::{NlosError, Result};
use crate::transient::capture::Transient;
use crate::transient::phasor::Pulse;
use crate::transient::reconstruct::{Depths, ReconOptions, ReconstructionPlan, reconstruct};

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

/// Fig. 6 on a real capture: the reconstruction parameters (the paper's apertures come from
/// [`Fig6Spec::apertures`] on the capture's wall).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fig6CaptureSpec {
    /// Phasor-field central wavelength λ_c (m).
    pub wavelength_m: f64,
    /// Pulse cycles within the envelope's FWHM.
    pub cycles: f64,
    /// Depths of the volume whose maximum-intensity projection is shown.
    pub depths: Depths,
    /// Seed of the random apertures.
    pub seed: u64,
}

impl Fig6CaptureSpec {
    /// The shipped confocal capture's settings (data/README.md): λ_c = 8 cm, 4 cycles,
    /// depths 0.3–0.8 m every 1 cm; seed 1 as in [`Fig6Spec::paper`].
    pub fn shipped_capture() -> Self {
        Self {
            wavelength_m: 0.08,
            cycles: 4.0,
            depths: Depths::new(0.3, 0.8, 0.01),
            seed: Fig6Spec::paper().seed,
        }
    }
}

/// One aperture on a real capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig6CaptureRun {
    /// The aperture's name ([`Aperture::name`]).
    pub aperture: String,
    /// Its open fraction on the capture's wall.
    pub open_fraction: f64,
    /// The sampled transmission `T` on the capture's wall `(ny, nx)`.
    pub transmission: Array2<f64>,
    /// The fraction of the capture's counts the aperture lets through.
    pub counts_fraction: f64,
    /// `|U|` (amplitude) at the target's depth ([`Fig6Capture::target_depth_m`]), `(ny, nx)`
    /// on the wall grid: what the simulated figure compares (the target plane).
    pub slice: Array2<f64>,
    /// The maximum over depth of `|U|`, `(ny, nx)`.
    pub mip: Array2<f64>,
    /// The depth of this volume's brightest voxel (m).
    pub peak_depth_m: f64,
    /// Pearson correlation of `slice` with the whole wall's (1 = the same image up to scale).
    pub correlation: f64,
    /// Normalised L2 error of `slice` against the whole wall's after the least-squares scale.
    pub nrmse: f64,
    /// Pearson correlation of `mip` with the whole wall's: lower than `correlation` where an
    /// aperture's artefacts, spread over every depth, are picked up by the maximum.
    pub mip_correlation: f64,
}

/// Everything the real-capture row of Fig. 6 shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig6Capture {
    /// The spec it was computed for.
    pub spec: Fig6CaptureSpec,
    /// The reconstruction method the plan chose (the same for every aperture).
    pub method: String,
    /// The depths reconstructed (m).
    pub depths_m: Vec<f64>,
    /// The target's depth: that of the whole wall's brightest voxel (m).
    pub target_depth_m: f64,
    /// The whole wall (no aperture): `|U|` at the target's depth.
    pub full_slice: Array2<f64>,
    /// The whole wall: `|U|` maximum over depth.
    pub full_mip: Array2<f64>,
    /// Per aperture of [`Fig6Spec::apertures`], in that order.
    pub runs: Vec<Fig6CaptureRun>,
}

/// Fig. 6 on a real time-resolved capture `t` (counts already cleaned: direct bounce trimmed):
/// each aperture's transmission `T(x, y)` (sampled on the capture's wall, centred on the wall
/// origin, half side the scan's half extent) multiplies the counts of every wall point — an aperture on the relay
/// wall removes those measurements — and the capture is reconstructed with one plan for all
/// apertures. Each image at the target's depth (the whole wall's brightest voxel's) is compared
/// with the whole wall's there, as the simulated figure compares the target plane; the
/// maximum-over-depth images are compared too.
///
/// Errors: the plan's and reconstruction's; [`NlosError::InvalidParameter`] for a capture with
/// no counts, or an aperture that blocks every counted point.
pub fn fig6_capture(t: &Transient, spec: &Fig6CaptureSpec) -> Result<Fig6Capture> {
    let pulse = Pulse::new(spec.wavelength_m, spec.cycles)?;
    let plan = ReconstructionPlan::new(t, &pulse, spec.depths, &ReconOptions::default())?;
    let grid = *t.grid();
    let data = t.data();
    let per_point = data.map_axis(Axis(2), |c| c.iter().map(|&v| f64::from(v)).sum::<f64>());
    let total: f64 = per_point.sum();
    if !(total.is_finite() && total > 0.0) {
        return Err(NlosError::InvalidParameter {
            name: "capture counts",
            value: format!("sum {total}"),
            range: "a finite, positive sum: an aperture study needs counts",
        });
    }
    // |U| at every depth: its maximum over depth, and the depth index of its brightest voxel.
    let volume = |tr: &Transient| -> Result<(Array3<f64>, Array2<f64>, usize)> {
        let r = reconstruct(tr, &plan, None)?;
        let amp = r.intensity.mapv(|v| f64::from(v).sqrt());
        let mip = amp.map_axis(Axis(0), |c| c.iter().fold(0.0f64, |m, &v| m.max(v)));
        let (mut best, mut at) = (f64::NEG_INFINITY, 0);
        for ((k, _, _), &v) in amp.indexed_iter() {
            if v > best {
                (best, at) = (v, k);
            }
        }
        Ok((amp, mip, at))
    };
    let (full, full_mip, k_full) = volume(t)?;
    let full_slice = full.index_axis(Axis(0), k_full).to_owned();
    // The scan's half extent, plus a quarter cell so that rounding keeps the edge samples in.
    let half = |g: &crate::Grid1| (0.5 * (g.len() - 1) as f64 + 0.25) * g.spacing();
    let (half_x, half_y) = (half(&grid.x), half(&grid.y));
    let runs = Fig6Spec {
        z_m: 1.0,
        seed: spec.seed,
    }
    .apertures(half_x.max(half_y))
    .into_iter()
    .map(|a| {
        let transmission = a.sample(&grid)?;
        let kept: f64 = (&transmission * &per_point).sum();
        if kept <= 0.0 {
            return Err(NlosError::InvalidParameter {
                name: "aperture",
                value: a.name(),
                range: "an aperture that lets some of the capture's counts through",
            });
        }
        let mut coded = data.to_owned();
        for ((i, j), &tv) in transmission.indexed_iter() {
            if tv != 1.0 {
                coded
                    .index_axis_mut(Axis(0), i)
                    .index_axis_mut(Axis(0), j)
                    .mapv_inplace(|v| v * tv as f32);
            }
        }
        let coded = Transient::new(coded, grid, t.t0_m(), t.bin_m(), t.acquisition())?;
        let (amp, mip, at) = volume(&coded)?;
        let slice = amp.index_axis(Axis(0), k_full).to_owned();
        let (correlation, nrmse) = image_quality(slice.view(), full_slice.view())?;
        let (mip_correlation, _) = image_quality(mip.view(), full_mip.view())?;
        Ok(Fig6CaptureRun {
            aperture: a.name(),
            open_fraction: open_fraction(transmission.view()),
            counts_fraction: kept / total,
            transmission,
            slice,
            mip,
            peak_depth_m: plan.depths()[at],
            correlation,
            nrmse,
            mip_correlation,
        })
    })
    .collect::<Result<Vec<_>>>()?;
    Ok(Fig6Capture {
        spec: *spec,
        method: format!("{:?}", plan.method()),
        depths_m: plan.depths().to_vec(),
        target_depth_m: plan.depths()[k_full],
        full_slice,
        full_mip,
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

    fn flat_capture(value: f32) -> Transient {
        use crate::transient::capture::Acquisition;
        let g = crate::Grid1::centered(16, 0.02).unwrap();
        let data = ndarray::Array3::from_shape_fn((16, 16, 256), |(i, j, t)| {
            value * (1.0 + ((i * 7 + j * 3 + t) % 5) as f32)
        });
        Transient::new(
            data,
            crate::Grid2::new(g, g),
            0.0,
            0.005,
            Acquisition::Confocal,
        )
        .unwrap()
    }

    fn small_capture_spec() -> Fig6CaptureSpec {
        Fig6CaptureSpec {
            wavelength_m: 0.08,
            cycles: 4.0,
            depths: Depths::new(0.1, 0.3, 0.05),
            seed: 1,
        }
    }

    #[test]
    fn fig6_capture_small() {
        let f = fig6_capture(&flat_capture(1.0), &small_capture_spec()).unwrap();
        assert_eq!(f.depths_m.len(), 5);
        assert_eq!(f.runs.len(), 6);
        // The square is the whole scan: the same counts and images.
        let sq = &f.runs[0];
        assert_eq!((sq.open_fraction, sq.counts_fraction), (1.0, 1.0));
        assert_eq!(sq.slice, f.full_slice);
        assert_eq!(sq.mip, f.full_mip);
        assert_eq!(
            (sq.correlation, sq.nrmse, sq.mip_correlation),
            (1.0, 0.0, 1.0)
        );
        // Half the scan blocked: half the points, and (counts nearly uniform) half the counts.
        let half = &f.runs[1];
        assert_eq!(half.open_fraction, 0.5);
        assert!(
            (half.counts_fraction - 0.5).abs() < 0.01,
            "{}",
            half.counts_fraction
        );
        for r in &f.runs {
            // The reported quality is that of the returned images.
            let (c, e) = image_quality(r.slice.view(), f.full_slice.view()).unwrap();
            assert_eq!((c, e), (r.correlation, r.nrmse));
            assert!(f.depths_m.contains(&r.peak_depth_m));
            assert_eq!(r.transmission.dim(), (16, 16));
        }
    }

    #[test]
    fn fig6_capture_refuses_a_capture_without_counts() {
        let e = fig6_capture(&flat_capture(0.0), &small_capture_spec()).unwrap_err();
        assert!(e.to_string().contains("a finite, positive sum"), "{e}");
        let bad = Fig6CaptureSpec {
            wavelength_m: -1.0,
            ..small_capture_spec()
        };
        assert!(fig6_capture(&flat_capture(1.0), &bad).is_err());
    }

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
