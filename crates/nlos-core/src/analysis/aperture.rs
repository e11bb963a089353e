//! Relay-wall apertures T(x, y) (paper Eq. 15 and section 4.1).
//!
//! A [`Wall`] is the sampling grid of the relay wall (positions in metres, docs/conventions.md
//! §3–4 conventions) together with an [`Aperture`], the real, non-negative weight of every
//! wall sample: 1 where the wall is scanned, 0 where it is not (or any weight ≥ 0 for
//! [`Aperture::Weights`]). Shapes are placed in the wall's absolute coordinates (the origin is the
//! usual wall centre).

use ndarray::{Array2, ArrayView2};

use crate::error::{NlosError, Result, finite, positive_finite};
use crate::math::rng::SplitMix64;
use crate::propagation::grid::Grid2;

/// Relative slack on the geometric tests, so that samples exactly on an edge (e.g. `|x| = N`
/// computed with rounding) count as inside.
const EDGE_SLACK: f64 = 1e-9;

/// The scanned pattern on the relay wall.
#[derive(Debug, Clone, PartialEq)]
pub enum Aperture {
    /// Square of half side `N` (m): `T = 1` for `|x| ≤ N, |y| ≤ N` (paper Eq. 15; Fig. 6 Type 1).
    Square {
        /// Half side N (m), finite and > 0.
        half_side_m: f64,
    },
    /// Disc of radius `R` (m) centred on the origin (paper Fig. 6 Type 2).
    Circle {
        /// Radius R (m), finite and > 0.
        radius_m: f64,
    },
    /// The square of half side `N` with its right half (`x > 0`) blocked (paper section 4.1,
    /// the half-blocked Type 1 case).
    HalfBlockedSquare {
        /// Half side N (m), finite and > 0.
        half_side_m: f64,
    },
    /// Random binary pattern (paper Fig. 6 Type 3): a seeded uniform draw `U[0, 1)` per wall
    /// sample (row-major order), `T = 1` where the draw exceeds the discard fraction `p`, so about
    /// a fraction `p` of the samples is discarded (Types 3a–c: p = 0.5, 0.8, 0.9).
    Random {
        /// Discard fraction p, in [0, 1).
        discard_fraction: f64,
        /// Seed of the generator ([`SplitMix64`]).
        seed: u64,
    },
    /// A mask image of the wall's shape `(ny, nx)`: `T = 1` where the value is ≥ `threshold`,
    /// 0 elsewhere (a decoded PNG, for example).
    Mask {
        /// The mask values, shape `(ny, nx)`, finite.
        values: Array2<f64>,
        /// The threshold, finite.
        threshold: f64,
    },
    /// Real non-negative weights of the wall's shape `(ny, nx)`, used as they are.
    Weights(Array2<f64>),
}

impl Aperture {
    /// The three random apertures of paper Fig. 6 (Types 3a, 3b, 3c: discard 50, 80, 90 %).
    pub fn paper_random_types(seed: u64) -> [Aperture; 3] {
        [0.5, 0.8, 0.9].map(|p| Aperture::Random {
            discard_fraction: p,
            seed,
        })
    }

    /// Short name for reports (`square`, `circle`, `half-blocked`, `random-p0.5`, `mask`,
    /// `weights`).
    pub fn name(&self) -> String {
        match self {
            Self::Square { .. } => "square".into(),
            Self::Circle { .. } => "circle".into(),
            Self::HalfBlockedSquare { .. } => "half-blocked".into(),
            Self::Random {
                discard_fraction, ..
            } => format!("random-p{discard_fraction}"),
            Self::Mask { .. } => "mask".into(),
            Self::Weights(_) => "weights".into(),
        }
    }

    /// Samples `T` on `grid` (shape `(ny, nx)`).
    ///
    /// Errors: [`NlosError::InvalidParameter`] for a bad size, fraction or threshold,
    /// [`NlosError::ShapeMismatch`] when a mask or weight array does not match the grid,
    /// [`NlosError::InvalidParameter`] for non-finite or negative weights,
    /// [`NlosError::Empty`] when no sample is open.
    pub fn sample(&self, grid: &Grid2) -> Result<Array2<f64>> {
        let (ny, nx) = grid.shape();
        let inside = |f: &dyn Fn(f64, f64) -> bool| {
            Array2::from_shape_fn((ny, nx), |(i, j)| {
                f64::from(u8::from(f(grid.x.coord(j), grid.y.coord(i))))
            })
        };
        let t = match self {
            Self::Square { half_side_m } => {
                let n =
                    positive_finite("aperture half side N (m)", *half_side_m)? * (1.0 + EDGE_SLACK);
                inside(&|x, y| x.abs() <= n && y.abs() <= n)
            }
            Self::HalfBlockedSquare { half_side_m } => {
                let n =
                    positive_finite("aperture half side N (m)", *half_side_m)? * (1.0 + EDGE_SLACK);
                inside(&|x, y| x.abs() <= n && y.abs() <= n && x <= n * EDGE_SLACK)
            }
            Self::Circle { radius_m } => {
                let r = positive_finite("aperture radius (m)", *radius_m)? * (1.0 + EDGE_SLACK);
                inside(&|x, y| x.hypot(y) <= r)
            }
            Self::Random {
                discard_fraction,
                seed,
            } => {
                let p = *discard_fraction;
                if !(p.is_finite() && (0.0..1.0).contains(&p)) {
                    return Err(NlosError::InvalidParameter {
                        name: "aperture discard fraction p",
                        value: format!("{p}"),
                        range: "finite, in [0, 1)",
                    });
                }
                let mut rng = SplitMix64::new(*seed);
                let mut t = Array2::zeros((ny, nx));
                for v in t.iter_mut() {
                    *v = f64::from(u8::from(rng.unit() > p));
                }
                t
            }
            Self::Mask { values, threshold } => {
                let th = finite("aperture mask threshold", *threshold)?;
                check_shape("aperture mask", values.view(), grid)?;
                if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
                    return Err(NlosError::InvalidParameter {
                        name: "aperture mask value",
                        value: format!("{bad}"),
                        range: "finite",
                    });
                }
                values.mapv(|v| f64::from(u8::from(v >= th)))
            }
            Self::Weights(w) => {
                check_shape("aperture weights", w.view(), grid)?;
                if let Some(bad) = w.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                    return Err(NlosError::InvalidParameter {
                        name: "aperture weight",
                        value: format!("{bad}"),
                        range: "finite and >= 0",
                    });
                }
                w.clone()
            }
        };
        if t.iter().all(|&v| v == 0.0) {
            return Err(NlosError::Empty {
                what: "aperture (no open wall sample)",
            });
        }
        Ok(t)
    }
}

fn check_shape(what: &'static str, a: ArrayView2<f64>, grid: &Grid2) -> Result<()> {
    let (ny, nx) = grid.shape();
    if a.dim() != (ny, nx) {
        return Err(NlosError::ShapeMismatch {
            what,
            expected: vec![ny, nx],
            got: a.shape().to_vec(),
        });
    }
    Ok(())
}

/// A relay wall: its sampling grid (m) and the scanned aperture on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    /// The wall's sampling grid (positions in m), shape `(ny, nx)`.
    pub grid: Grid2,
    /// The aperture T(x, y) on that grid.
    pub aperture: Aperture,
}

impl Wall {
    /// A wall from its grid and aperture.
    pub fn new(grid: Grid2, aperture: Aperture) -> Self {
        Self { grid, aperture }
    }

    /// The paper's usual wall: `n × n` samples at `spacing` (m) centred on the origin, fully
    /// scanned by a square of half side `(n − 1)·spacing / 2` (the outermost samples on its edge).
    pub fn full_square(n: usize, spacing: f64) -> Result<Self> {
        let grid = Grid2::square(n, spacing)?;
        let half = if n > 1 {
            0.5 * (n as f64 - 1.0) * spacing
        } else {
            0.5 * spacing
        };
        Ok(Self::new(grid, Aperture::Square { half_side_m: half }))
    }

    /// `T` sampled on the wall grid; see [`Aperture::sample`].
    pub fn transmission(&self) -> Result<Array2<f64>> {
        self.aperture.sample(&self.grid)
    }
}

/// Open fraction of a sampled aperture: `Σ T / (number of samples)` (for a binary T, the fraction
/// of wall samples that are scanned; for weights, the mean weight).
pub fn open_fraction(t: ArrayView2<f64>) -> f64 {
    if t.is_empty() {
        return 0.0;
    }
    t.sum() / t.len() as f64
}

/// Width of the bounding box of the open samples (`T > 0`) along x and y, `(D_x, D_y)` in m,
/// counting each sample as a cell of one spacing: the effective aperture size `D` of the
/// Fraunhofer estimate `0.886 λ z / D` (a square of `m` open samples has `D = m·Δ`).
/// `(0, 0)` when nothing is open.
pub fn open_extent(grid: &Grid2, t: ArrayView2<f64>) -> (f64, f64) {
    let (mut i0, mut i1, mut j0, mut j1) = (usize::MAX, 0usize, usize::MAX, 0usize);
    for ((i, j), &v) in t.indexed_iter() {
        if v > 0.0 {
            i0 = i0.min(i);
            i1 = i1.max(i);
            j0 = j0.min(j);
            j1 = j1.max(j);
        }
    }
    if i0 == usize::MAX {
        return (0.0, 0.0);
    }
    (
        (j1 - j0 + 1) as f64 * grid.x.spacing(),
        (i1 - i0 + 1) as f64 * grid.y.spacing(),
    )
}

/// The aperture-coding study of paper section 4.1 (Fig. 6): the planar letters target at one
/// depth, imaged through several apertures on the same wall grid with the single-frequency
/// phasor-field model (`p_o = T · ((u f) ⊛ h_z)`, then `p_r = p_o ⊛ h*_z`, see
/// [`crate::analysis::illumination`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CodingStudy {
    /// The wall grid, also the target-plane grid.
    pub grid: Grid2,
    /// The apertures to compare (e.g. Types 1, 2, 3a–c).
    pub apertures: Vec<Aperture>,
    /// Wavelength λ_c (m), finite and > 0 (the paper: 4 cm).
    pub wavelength_m: f64,
    /// Target depth z (m), finite and > 0.
    pub depth_m: f64,
    /// The planar target.
    pub target: crate::analysis::targets::LetterTarget,
    /// The illumination u.
    pub illumination: crate::analysis::illumination::Illumination,
    /// The target's surface phase (flat, or diffuse: speckle); the reconstruction's quality is
    /// measured against the albedo either way.
    pub surface: crate::analysis::illumination::Surface,
}

/// The result of one aperture of a [`CodingStudy`].
#[derive(Debug, Clone, PartialEq)]
pub struct CodingResult {
    /// The aperture's name ([`Aperture::name`]).
    pub aperture: String,
    /// Its open fraction ([`open_fraction`]).
    pub open_fraction: f64,
    /// The sampled transmission `T(x, y)` on the grid.
    pub transmission: Array2<f64>,
    /// The captured field `p_o` on the wall.
    pub captured: Array2<num_complex::Complex64>,
    /// The reconstruction `p_r` on the target grid.
    pub reconstruction: Array2<num_complex::Complex64>,
    /// Quality (a): Pearson correlation of `|p_r|` with the albedo (1 = perfect, up to scale).
    pub correlation: f64,
    /// Quality (b): normalised L2 error `‖s·|p_r| − f‖ / ‖f‖` after the least-squares scale `s`
    /// (0 = perfect).
    pub nrmse: f64,
    /// The predicted relative L2 error of `p_r` (capture and reconstruction,
    /// [`crate::analysis::illumination::ForwardModel::predicted_error`]).
    pub predicted_error: Option<f64>,
}

/// Pearson correlation and least-squares-scaled normalised L2 error of `image` against `truth`.
pub fn image_quality(image: ArrayView2<f64>, truth: ArrayView2<f64>) -> Result<(f64, f64)> {
    if image.dim() != truth.dim() {
        return Err(NlosError::ShapeMismatch {
            what: "image quality image",
            expected: truth.shape().to_vec(),
            got: image.shape().to_vec(),
        });
    }
    if truth.is_empty() {
        return Err(NlosError::Empty {
            what: "image quality truth",
        });
    }
    let n = truth.len() as f64;
    let (ma, mb) = (image.sum() / n, truth.sum() / n);
    let (mut sab, mut saa, mut sbb, mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    ndarray::Zip::from(&image).and(&truth).for_each(|&a, &b| {
        sab += (a - ma) * (b - mb);
        saa += (a - ma) * (a - ma);
        sbb += (b - mb) * (b - mb);
        ab += a * b;
        aa += a * a;
        bb += b * b;
    });
    let corr = if saa > 0.0 && sbb > 0.0 {
        sab / (saa * sbb).sqrt()
    } else {
        0.0
    };
    let s = if aa > 0.0 { ab / aa } else { 0.0 };
    // ‖s a − b‖² = s² aa − 2 s ab + bb.
    let nrmse = if bb > 0.0 {
        ((s * s * aa - 2.0 * s * ab + bb).max(0.0) / bb).sqrt()
    } else {
        0.0
    };
    Ok((corr, nrmse))
}

/// Runs the aperture-coding study (paper Fig. 6).
///
/// Errors: [`NlosError::Empty`] for no aperture, and those of the target, the apertures and
/// [`crate::analysis::illumination::ForwardModel::new`].
pub fn aperture_coding(study: &CodingStudy) -> Result<Vec<CodingResult>> {
    let albedo = study.target.albedo(&study.grid)?;
    aperture_coding_surface(
        &study.grid,
        &study.apertures,
        study.wavelength_m,
        study.depth_m,
        &study.illumination,
        albedo.view(),
        study.surface,
    )
}

/// [`aperture_coding`] of any albedo `f` on `grid` (shape `(ny, nx)`): per aperture,
/// `p_o = T ((u f) ⊛ h_z)`, `p_r = p_o ⊛ h*_z` and the quality of `|p_r|` against `f`
/// ([`image_quality`]).
///
/// Errors: as [`aperture_coding`].
pub fn aperture_coding_albedo(
    grid: &Grid2,
    apertures: &[Aperture],
    wavelength_m: f64,
    depth_m: f64,
    illumination: &crate::analysis::illumination::Illumination,
    albedo: ArrayView2<f64>,
) -> Result<Vec<CodingResult>> {
    aperture_coding_surface(
        grid,
        apertures,
        wavelength_m,
        depth_m,
        illumination,
        albedo,
        crate::analysis::illumination::Surface::Flat,
    )
}

/// [`aperture_coding_albedo`] of a target whose surface adds the phase of `surface` to the
/// albedo `f` (the quality of `|p_r|` still measured against `f`).
///
/// Errors: as [`aperture_coding`].
pub fn aperture_coding_surface(
    grid: &Grid2,
    apertures: &[Aperture],
    wavelength_m: f64,
    depth_m: f64,
    illumination: &crate::analysis::illumination::Illumination,
    albedo: ArrayView2<f64>,
    surface: crate::analysis::illumination::Surface,
) -> Result<Vec<CodingResult>> {
    use crate::analysis::illumination::{ForwardModel, TargetScene};
    let reflectance = surface.reflectance(albedo);
    if apertures.is_empty() {
        return Err(NlosError::Empty {
            what: "aperture coding apertures",
        });
    }
    let mut out = Vec::with_capacity(apertures.len());
    for a in apertures {
        let model = ForwardModel::new(&TargetScene::rsd(
            Wall::new(*grid, a.clone()),
            wavelength_m,
            depth_m,
        ))?;
        let cap = model.simulate_reflectance(illumination, reflectance.view())?;
        let p_r = model.reconstruct(cap.captured.view())?;
        let (correlation, nrmse) = image_quality(p_r.mapv(|v| v.norm()).view(), albedo)?;
        out.push(CodingResult {
            aperture: a.name(),
            open_fraction: open_fraction(model.transmission().view()),
            transmission: model.transmission().clone(),
            captured: cap.captured,
            reconstruction: p_r,
            correlation,
            nrmse,
            predicted_error: model.predicted_error(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_and_fractions() {
        let w = Wall::full_square(11, 0.1).unwrap();
        let t = w.transmission().unwrap();
        assert_eq!(open_fraction(t.view()), 1.0);
        let (dx, dy) = open_extent(&w.grid, t.view());
        assert!((dx - 1.1).abs() < 1e-12 && (dy - 1.1).abs() < 1e-12);
        let half = Aperture::HalfBlockedSquare { half_side_m: 0.5 }
            .sample(&w.grid)
            .unwrap();
        // Columns x <= 0: 6 of 11.
        assert!((open_fraction(half.view()) - 6.0 / 11.0).abs() < 1e-12);
        let c = Aperture::Circle { radius_m: 0.3 }.sample(&w.grid).unwrap();
        assert!(c[[5, 5]] == 1.0 && c[[0, 0]] == 0.0);
    }

    #[test]
    fn bad_apertures_are_errors() {
        let g = Grid2::square(5, 0.1).unwrap();
        assert!(Aperture::Square { half_side_m: -1.0 }.sample(&g).is_err());
        assert!(
            Aperture::Random {
                discard_fraction: 1.0,
                seed: 1
            }
            .sample(&g)
            .is_err()
        );
        assert!(matches!(
            Aperture::Weights(Array2::zeros((4, 5))).sample(&g),
            Err(NlosError::ShapeMismatch { .. })
        ));
        assert!(matches!(
            Aperture::Weights(Array2::zeros((5, 5))).sample(&g),
            Err(NlosError::Empty { .. })
        ));
        let mut w = Array2::ones((5, 5));
        w[[1, 1]] = -0.5;
        assert!(Aperture::Weights(w).sample(&g).is_err());
    }
}
