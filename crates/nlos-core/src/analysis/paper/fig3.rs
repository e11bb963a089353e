//! Fig. 3: the PSF of the wall at on- and off-axis targets (paper Eq. 16), the spectra of the
//! focused field against `NA/λ`, on-axis profiles, a checkerboard and the resolution map
//! against the Fraunhofer estimate `0.886 λz/D` (docs/closed_forms.md §2; paper section 3).

use ndarray::Array2;

use super::PaperSetup;
use crate::analysis::aperture::{Aperture, aperture_coding_albedo};
use crate::analysis::illumination::Illumination;
use crate::analysis::psf::{
    BandFigures, Bandwidth, CoveredBand, EffectiveNa, Fraunhofer, PointTarget, PsfPlane, PsfSetup,
    Resolution, ResolutionMap, ResolutionMapSpec, bandwidth, covered_band, effective_na,
    fine_profile_x, fraunhofer, normalised_to_max, profile_fwhm, resolution, resolution_map,
};
use crate::error::Result;
use crate::propagation::grid::{Grid1, Grid2};

/// The positions and depths of Fig. 3.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig3Spec {
    /// The depth of Figs. 3a–b (m).
    pub z_m: f64,
    /// Fig. 3a: targets on the grid `positions × positions` (m): the 3b positions among them,
    /// and targets beyond the wall, where resolution is lost.
    pub grid_positions_m: Vec<f64>,
    /// Fig. 3b: the targets whose spectra are shown, from the centre outward (m).
    pub box_positions_m: Vec<(f64, f64)>,
    /// Depths of the on-axis profiles and bandwidths and of the resolution map (m).
    pub depths_m: Vec<f64>,
    /// The profiles show `|x| ≤` this (m).
    pub profile_half_m: f64,
    /// Side of the checkerboard squares (m).
    pub checker_square_m: f64,
    /// The checkerboard covers `|x|, |y| < checker_half_m` (m).
    pub checker_half_m: f64,
    /// Depths the checkerboard is imaged at (m).
    pub checker_depths_m: Vec<f64>,
    /// Resolution map positions per axis (centred, `map_step_m` apart).
    pub map_n: usize,
    /// Resolution map step (m).
    pub map_step_m: f64,
}

impl Fig3Spec {
    /// The figure's values: a 5 × 5 grid over ±0.75 m and five boxes at z = 0.5 m, the depths
    /// 0.5–2 m, 0.1 m checkerboard squares over ±0.5 m imaged at 0.5 and 2 m, a 9 × 9 map
    /// over ±0.8 m.
    pub fn paper() -> Self {
        Self {
            z_m: 0.5,
            grid_positions_m: vec![-1.2, -0.9, -0.6, -0.3, 0.0, 0.3, 0.6, 0.9, 1.2],
            box_positions_m: vec![(0.0, 0.0), (0.3, 0.0), (0.6, 0.0), (0.9, 0.0), (0.6, 0.6)],
            depths_m: super::DEPTHS_M.to_vec(),
            profile_half_m: 0.2,
            checker_square_m: 0.1,
            checker_half_m: 0.5,
            checker_depths_m: vec![0.5, 2.0],
            map_n: 9,
            map_step_m: 0.2,
        }
    }

    /// The resolution map's positions per axis (m).
    pub fn map_positions_m(&self) -> Result<Vec<f64>> {
        Ok(Grid1::centered(self.map_n, self.map_step_m)?.coords())
    }
}

/// One Fig. 3b box: a target's resolution and the spectrum of its focused field.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig3Box {
    /// The target.
    pub target: PointTarget,
    /// Peak and FWHM of its PSF.
    pub resolution: Resolution,
    /// The spectrum of the focused field and its bandwidths.
    pub bandwidth: Bandwidth,
    /// The bandwidths as reported, with `NA/λ`.
    pub band: BandFigures,
    /// The FWHM against `0.886 λz/D`.
    pub fraunhofer: Fraunhofer,
    /// The band the focused field covers, the kernel's weight divided out.
    pub covered: CoveredBand,
    /// The target's effective numerical aperture (the diffraction limit of its FWHM).
    pub effective_na: EffectiveNa,
    /// The PSF's predicted relative L2 error (its focusing plan's,
    /// [`crate::propagation::Plan::predicted_error`]); `None` where the plan has none.
    pub predicted_error: Option<f64>,
}

/// One depth of the on-axis profiles and bandwidths (Fig. 3c).
#[derive(Debug, Clone, PartialEq)]
pub struct Fig3OnAxis {
    /// Depth (m).
    pub z_m: f64,
    /// Peak and FWHM of the on-axis PSF.
    pub resolution: Resolution,
    /// The bandwidths as reported, with `NA/λ`.
    pub band: BandFigures,
    /// The FWHM against `0.886 λz/D`.
    pub fraunhofer: Fraunhofer,
    /// The band the focused field covers, the kernel's weight divided out.
    pub covered: CoveredBand,
    /// The on-axis target's effective numerical aperture.
    pub effective_na: EffectiveNa,
    /// x of the profile samples (m), `|x| ≤ profile_half_m`, `PROFILE_OVERSAMPLING` (8) per wall
    /// spacing.
    pub profile_x_m: Vec<f64>,
    /// The PSF along x through the target at those x, over its maximum
    /// ([`crate::analysis::psf::fine_profile_x`]).
    pub profile: Vec<f64>,
    /// The FWHM of that profile (m): resolved finer than the wall's samples.
    pub fine_fwhm_x_m: Option<f64>,
    /// The PSF's predicted relative L2 error, as [`Fig3Box::predicted_error`].
    pub predicted_error: Option<f64>,
}

/// The checkerboard imaged at one depth (one-way model, `u = 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct Fig3Checker {
    /// Depth (m).
    pub z_m: f64,
    /// `|p_r|` normalised to max 1, on the wall grid.
    pub image: Array2<f64>,
    /// Pearson correlation of `|p_r|` with the albedo.
    pub correlation: f64,
    /// Least-squares-scaled normalised L2 error of `|p_r|`.
    pub nrmse: f64,
}

/// Everything Fig. 3 shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig3 {
    /// The spec it was computed for.
    pub spec: Fig3Spec,
    /// Fig. 3a: the sum of the grid targets' PSFs, each normalised to its own peak.
    pub psf_sum: Array2<f64>,
    /// The grid of `psf_sum`: the wall's spacing, wide enough for every 3a target
    /// ([`psf_sum_window`]).
    pub psf_sum_grid: Grid2,
    /// Fig. 3b.
    pub boxes: Vec<Fig3Box>,
    /// Fig. 3c, per depth of the spec.
    pub on_axis: Vec<Fig3OnAxis>,
    /// The checkerboard albedo on the wall grid.
    pub checkerboard: Array2<f64>,
    /// Its reconstructions, per checker depth.
    pub checkers: Vec<Fig3Checker>,
    /// The resolution map (depth, then y, then x).
    pub map: ResolutionMap,
    /// Per depth, `FWHM_x / Fraunhofer` along the middle row of the map (`NaN` where undefined).
    pub map_ratio_x_middle_row: Vec<Vec<f64>>,
    /// Per depth, `FWHM_x / (0.886 λ/(2 NA_x(x_t, z)))` along the middle row of the map (`NaN`
    /// where undefined): 1 for a diffraction-limited focus, on and off axis.
    pub map_ratio_na_x_middle_row: Vec<Vec<f64>>,
    /// `FWHM_x` (m) over the map's positions at its first depth, shape `(map_n, map_n)`
    /// (`NaN` where undefined).
    pub map_fwhm_x_first_depth_m: Array2<f64>,
}

/// Samples per wall spacing of the Fig. 3c profiles.
pub const PROFILE_OVERSAMPLING: usize = 8;

/// Computes Fig. 3 on `setup`.
///
/// Errors: those of the PSF, bandwidth, resolution-map and aperture-coding computations.
pub fn fig3(setup: &PaperSetup, spec: &Fig3Spec) -> Result<Fig3> {
    let plane = PsfPlane::new(&setup.psf_setup(), spec.z_m)?;
    let psf_sum_grid = psf_sum_window(setup, &spec.grid_positions_m)?;
    let psf_sum = psf_sum(
        &PsfPlane::new(
            &PsfSetup {
                window: Some(psf_sum_grid),
                ..setup.psf_setup()
            },
            spec.z_m,
        )?,
        &spec.grid_positions_m,
    )?;
    let boxes = spec
        .box_positions_m
        .iter()
        .map(|&(x, y)| spectrum_box(setup, &plane, spec.z_m, x, y))
        .collect::<Result<Vec<_>>>()?;
    let on_axis = spec
        .depths_m
        .iter()
        .map(|&z| on_axis(setup, z, spec.profile_half_m))
        .collect::<Result<Vec<_>>>()?;
    let checkerboard = checkerboard(setup, spec.checker_square_m, spec.checker_half_m);
    let checkers = spec
        .checker_depths_m
        .iter()
        .map(|&z| checker(setup, &checkerboard, z))
        .collect::<Result<Vec<_>>>()?;
    let pos = spec.map_positions_m()?;
    let map = resolution_map(
        &setup.psf_setup(),
        &ResolutionMapSpec {
            xs_m: pos.clone(),
            ys_m: pos,
            depths_m: spec.depths_m.clone(),
        },
    )?;
    let (map_ratio_x_middle_row, map_fwhm_x_first_depth_m) = map_views(&map, spec.map_n);
    let map_ratio_na_x_middle_row = middle_row(&map, spec.map_n, |s| s.ratio_na_x());
    Ok(Fig3 {
        spec: spec.clone(),
        psf_sum,
        psf_sum_grid,
        boxes,
        on_axis,
        checkerboard,
        checkers,
        map,
        map_ratio_x_middle_row,
        map_ratio_na_x_middle_row,
        map_fwhm_x_first_depth_m,
    })
}

/// Margin of the 3a window beyond the outermost target (m): the PSF's main lobe and first rings.
pub const PSF_SUM_MARGIN_M: f64 = 0.15;

/// The 3a window: centred, at the wall's spacing, covering the wall and every target of
/// `positions × positions` with [`PSF_SUM_MARGIN_M`] to spare (targets may lie beyond the wall).
pub fn psf_sum_window(setup: &PaperSetup, positions: &[f64]) -> Result<Grid2> {
    let reach = positions.iter().fold(0.0f64, |m, p| m.max(p.abs())) + PSF_SUM_MARGIN_M;
    let half = setup.half_side_m.max(reach);
    let n = (2.0 * half / setup.spacing_m - super::COUNT_SLACK).ceil() as usize + 1;
    let n = n.max(setup.samples()) | 1;
    let g = Grid1::centered(n, setup.spacing_m)?;
    Ok(Grid2::new(g, g))
}

/// Fig. 3a: `Σ PSF / max PSF` over the targets `positions × positions` on `plane`'s window.
fn psf_sum(plane: &PsfPlane, positions: &[f64]) -> Result<Array2<f64>> {
    let mut sum = Array2::<f64>::zeros(plane.window().shape());
    for &y in positions {
        for &x in positions {
            sum += &normalised_to_max(&plane.psf(x, y)?.intensity);
        }
    }
    Ok(sum)
}

/// Fig. 3b: one target's resolution and spectrum.
fn spectrum_box(setup: &PaperSetup, plane: &PsfPlane, z: f64, x: f64, y: f64) -> Result<Fig3Box> {
    let p = plane.psf(x, y)?;
    let r = resolution(&p)?;
    let b = bandwidth(&p)?;
    let d = setup.aperture_width_m();
    let (covered, effective_na) = honest(setup, &p)?;
    Ok(Fig3Box {
        target: p.target,
        resolution: r,
        band: BandFigures::new(&b, setup.half_side_m, z, setup.wavelength_m),
        fraunhofer: fraunhofer(setup.wavelength_m, z, (d, d), (r.fwhm_x_m, r.fwhm_y_m)),
        covered,
        effective_na,
        bandwidth: b,
        predicted_error: p.predicted_error.relative_l2,
    })
}

/// Fig. 3c: the on-axis PSF at depth `z`, its bandwidths and its profile along x.
fn on_axis(setup: &PaperSetup, z: f64, profile_half_m: f64) -> Result<Fig3OnAxis> {
    let p = PsfPlane::new(&setup.psf_setup(), z)?.psf(0.0, 0.0)?;
    let r = resolution(&p)?;
    let b = bandwidth(&p)?;
    let d = setup.aperture_width_m();
    // The profile PROFILE_OVERSAMPLING times finer than the wall (its FWHM is 2–4 samples).
    let (profile_x_m, profile) = fine_profile_x(
        &setup.psf_setup(),
        p.target,
        profile_half_m,
        PROFILE_OVERSAMPLING,
    )?;
    let fine_fwhm_x_m = profile_fwhm(&profile_x_m, &profile);
    let (covered, effective_na) = honest(setup, &p)?;
    Ok(Fig3OnAxis {
        z_m: z,
        resolution: r,
        band: BandFigures::new(&b, setup.half_side_m, z, setup.wavelength_m),
        fraunhofer: fraunhofer(setup.wavelength_m, z, (d, d), (r.fwhm_x_m, r.fwhm_y_m)),
        covered,
        effective_na,
        profile_x_m,
        profile,
        fine_fwhm_x_m,
        predicted_error: p.predicted_error.relative_l2,
    })
}

/// The checkerboard albedo of Fig. 3c: squares of side `square_m`, 1 where the square indices
/// sum to an even number, over `|x|, |y| < half_m`, 0 outside.
pub fn checkerboard(setup: &PaperSetup, square_m: f64, half_m: f64) -> Array2<f64> {
    let g = setup.grid;
    Array2::from_shape_fn(g.shape(), |(i, j)| {
        let (x, y) = (g.x.coord(j), g.y.coord(i));
        if x.abs() >= half_m || y.abs() >= half_m {
            return 0.0;
        }
        let (a, b) = (
            ((x + half_m) / square_m).floor() as i64,
            ((y + half_m) / square_m).floor() as i64,
        );
        f64::from(u8::from((a + b) % 2 == 0))
    })
}

/// The checkerboard imaged at depth `z` through the whole square (one-way model, `u = 1`, so
/// that the image is the PSF-limited reconstruction of the albedo).
fn checker(setup: &PaperSetup, albedo: &Array2<f64>, z: f64) -> Result<Fig3Checker> {
    let runs = aperture_coding_albedo(
        &setup.grid,
        &[Aperture::Square {
            half_side_m: setup.half_side_m,
        }],
        setup.wavelength_m,
        z,
        &Illumination::Uniform,
        albedo.view(),
    )?;
    let r = &runs[0];
    Ok(Fig3Checker {
        z_m: z,
        image: normalised_to_max(&r.reconstruction.mapv(|c| c.norm())),
        correlation: r.correlation,
        nrmse: r.nrmse,
    })
}

/// The covered band of `p`'s focused field and its target's effective NA on the paper's wall.
fn honest(setup: &PaperSetup, p: &crate::analysis::psf::Psf) -> Result<(CoveredBand, EffectiveNa)> {
    let t = setup.psf_setup().wall.transmission()?;
    Ok((
        covered_band(p, setup.wavelength_m)?,
        effective_na(&setup.grid, t.view(), p.target)?,
    ))
}

/// Per depth, `f` of the map's entries along its middle row (`NaN` where `None`).
fn middle_row(
    map: &ResolutionMap,
    n: usize,
    f: impl Fn(&crate::analysis::psf::ResolutionSample) -> Option<f64>,
) -> Vec<Vec<f64>> {
    (0..map.spec.depths_m.len())
        .map(|k| {
            (0..n)
                .map(|ix| map.get(k, n / 2, ix).and_then(&f).unwrap_or(f64::NAN))
                .collect()
        })
        .collect()
}

/// The two views of the map the figure plots: per depth the ratio along the middle row, and
/// the FWHM_x map at the first depth.
fn map_views(map: &ResolutionMap, n: usize) -> (Vec<Vec<f64>>, Array2<f64>) {
    let rows = middle_row(map, n, |s| s.ratio_x());
    let fwhm0 = Array2::from_shape_fn((n, n), |(iy, ix)| {
        map.get(0, iy, ix)
            .and_then(|s| s.resolution.fwhm_x_m)
            .unwrap_or(f64::NAN)
    });
    (rows, fwhm0)
}

#[cfg(test)]
mod tests {
    use super::super::small_setup;
    use super::*;
    use crate::analysis::psf::FRAUNHOFER_FWHM_FACTOR;
    use num_complex::Complex64;

    /// A reduced Fig. 3 on the 0.5 m wall: one target for 3a (so that `psf_sum` is one
    /// normalised PSF), two boxes, depths 0.5 and 3 m (z/D ≈ 5.9: the Fraunhofer regime),
    /// a 3 × 3 map.
    fn small_spec() -> Fig3Spec {
        Fig3Spec {
            z_m: 0.5,
            grid_positions_m: vec![0.0],
            box_positions_m: vec![(0.0, 0.0), (0.1, 0.0)],
            depths_m: vec![0.5, 3.0],
            profile_half_m: 0.1,
            checker_square_m: 0.05,
            checker_half_m: 0.15,
            checker_depths_m: vec![0.5],
            map_n: 3,
            map_step_m: 0.1,
        }
    }

    /// Direct sum of paper Eq. 16 at `(x, y)`: `Σ_s Δ² h_z(s − t) conj(h_z(x − s))`,
    /// `h = e^{jkr}/r` written out here (not the library's kernel or FFT).
    fn direct_psf(s: &PaperSetup, t: (f64, f64), z: f64, x: f64, y: f64) -> f64 {
        let k = std::f64::consts::TAU / s.wavelength_m;
        let h = |dx: f64, dy: f64| {
            let r = (dx * dx + dy * dy + z * z).sqrt();
            Complex64::from_polar(1.0 / r, k * r)
        };
        let mut acc = Complex64::new(0.0, 0.0);
        for i in 0..s.grid.y.len() {
            for j in 0..s.grid.x.len() {
                let (sx, sy) = (s.grid.x.coord(j), s.grid.y.coord(i));
                acc += h(sx - t.0, sy - t.1) * h(x - sx, y - sy).conj();
            }
        }
        (acc * s.spacing_m * s.spacing_m).norm_sqr()
    }

    /// The normalised on-axis PSF against the direct sum at a few offsets: measured max
    /// relative difference 2.3e-14 (the FFT path against f64 summation order).
    const PSF_DIRECT_REL: f64 = 1e-12;

    /// On-axis ν_x half width over NA/λ on the 0.5 m wall at z = 0.5 m (NA = 0.45): measured
    /// 1.251 (the numpy check gave 6–7 % above NA/λ on the paper wall; the 10 % power
    /// threshold reaches further past the band edge of this small wall). The range is ±20 %
    /// of the measured value: a lost `sin` (NA/λ = 0.5/(0.5 λ)) or a factor 2 leaves it.
    const NA_BAND_RATIO_RANGE: (f64, f64) = (1.0, 1.5);

    /// FWHM_x / (0.886 λz/D) on axis at z = 3 m (z/D ≈ 5.9): measured 1.0043 (|ratio − 1| =
    /// 4.3e-3, the bound 12× that).
    const FAR_FIELD_RATIO_TOL: f64 = 0.05;

    #[test]
    fn fig3_small_against_closed_forms_and_a_direct_sum() {
        let s = small_setup();
        let f = fig3(&s, &small_spec()).unwrap();
        let n = s.samples();
        // 3a: one target, so psf_sum is its PSF over its peak, which is the centre sample.
        let c = n / 2;
        assert_eq!(f.psf_sum[[c, c]], 1.0);
        let p0 = direct_psf(&s, (0.0, 0.0), 0.5, 0.0, 0.0);
        let mut worst = 0.0f64;
        for (i, j) in [(c, c + 1), (c, c + 3), (c + 2, c - 5), (c + 10, c + 7)] {
            let d = direct_psf(&s, (0.0, 0.0), 0.5, s.grid.x.coord(j), s.grid.y.coord(i)) / p0;
            worst = worst.max((f.psf_sum[[i, j]] - d).abs() / d);
        }
        eprintln!("fig3 psf_sum vs direct sum: max rel {worst:.2e}");
        assert!(worst < PSF_DIRECT_REL, "{worst:e}");

        // The Fraunhofer estimate is 0.886 λz/D with D = 2N + Δ.
        let d = 2.0 * s.half_side_m + s.spacing_m;
        for o in &f.on_axis {
            let want = FRAUNHOFER_FWHM_FACTOR * s.wavelength_m * o.z_m / d;
            assert!((o.fraunhofer.fwhm_x_m - want).abs() <= 1e-15 * want);
            assert_eq!(o.fraunhofer.applies, o.z_m >= 5.0 * d);
        }
        let far = &f.on_axis[1];
        let ratio = far.fraunhofer.ratio_x.unwrap();
        eprintln!("fig3 on-axis FWHM/Fraunhofer at z = 3 m: {ratio:.4}");
        assert!(far.fraunhofer.applies && (ratio - 1.0).abs() < FAR_FIELD_RATIO_TOL);

        // NA band: sin(atan(N/z))/λ, and the measured half width against it.
        let near = &f.on_axis[0];
        let na = (s.half_side_m / 0.5f64).atan().sin() / s.wavelength_m;
        assert!((near.band.na_over_lambda_cycles_per_m.unwrap() - na).abs() < 1e-12 * na);
        let r = near.band.nu_x_half_width_over_na_lambda().unwrap();
        eprintln!("fig3 on-axis nu_x half width / (NA/lambda) at z = 0.5 m: {r:.4}");
        assert!(
            r > NA_BAND_RATIO_RANGE.0 && r < NA_BAND_RATIO_RANGE.1,
            "{r}"
        );
        // The box on the axis is the on-axis PSF at the same depth.
        assert_eq!(f.boxes[0].resolution, near.resolution);
        // Profiles: |x| <= 0.1 m at Δ/8 (1.25 mm): 161 samples, max 1 at x = 0; the fine FWHM
        // within a wall spacing of the one on the wall's samples.
        assert_eq!(near.profile_x_m.len(), 161);
        assert_eq!(near.profile[80], 1.0);
        assert!(near.profile_x_m[80].abs() < 1e-15);
        let (fine, coarse) = (
            near.fine_fwhm_x_m.unwrap(),
            near.resolution.fwhm_x_m.unwrap(),
        );
        assert!((fine - coarse).abs() < s.spacing_m, "{fine} vs {coarse}");

        // The map: the entry at the centre, first depth, is the on-axis FWHM.
        assert_eq!(
            f.map_fwhm_x_first_depth_m[[1, 1]],
            near.resolution.fwhm_x_m.unwrap()
        );
        // The map's Fraunhofer width uses the open extent of the samples, 2N + Δ as well.
        let r_map = f.map_ratio_x_middle_row[1][1];
        assert!((r_map - ratio).abs() < 1e-12 * ratio, "{r_map} vs {ratio}");
        // The checkerboard is seen (correlation well above that of noise, 0).
        let c = f.checkers[0].correlation;
        eprintln!("fig3 small checkerboard correlation {c:.4}");
        assert!(c > 0.2, "{c}");
    }

    #[test]
    fn checkerboard_squares() {
        let s = small_setup();
        let a = checkerboard(&s, 0.05, 0.15);
        // 0.3 m box: 30 × 30 samples strictly inside (|x| < 0.15), half of them white.
        let inside = a.iter().filter(|&&v| v == 1.0).count();
        assert!((inside as f64 - 29.0 * 29.0 / 2.0).abs() < 40.0, "{inside}");
        assert_eq!(a[[0, 0]], 0.0);
        // The first square, x and y in [−0.15, −0.10) (samples 11–15: −0.14 … −0.10 + Δ), is
        // white, its neighbour along x black.
        assert_eq!((s.grid.x.coord(11) * 100.0).round(), -14.0);
        assert_eq!(a[[11, 11]], 1.0);
        assert_eq!(a[[11, 16]], 0.0);
    }
}
