//! Fig. 5: the Fresnel focusing error E of paper Eq. 20 against the RSD PSF (section 3.3).

use ndarray::Array2;
use num_complex::Complex64;

use super::PaperSetup;
use crate::analysis::focus_error::{FocusError, FocusErrorCase, FocusSummary, focus_error};
use crate::analysis::illumination::Illumination;
use crate::analysis::psf::{PointTarget, PsfSetup};
use crate::error::Result;

/// The targets and depths of Fig. 5.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig5Spec {
    /// Map targets on the grid `positions × positions` (m).
    pub map_positions_m: Vec<f64>,
    /// Depths of the maps (m).
    pub map_depths_m: Vec<f64>,
    /// Targets of the table (m).
    pub table_targets_m: Vec<(f64, f64)>,
    /// Depths of the table (m).
    pub table_depths_m: Vec<f64>,
}

impl Fig5Spec {
    /// The figure's values: a 3 × 3 map grid over ±0.6 m at 0.5 and 2 m, three table targets
    /// at the depths 0.5–2 m.
    pub fn paper() -> Self {
        Self {
            map_positions_m: vec![-0.6, 0.0, 0.6],
            map_depths_m: vec![0.5, 2.0],
            table_targets_m: vec![(0.0, 0.0), (0.5, 0.0), (0.5, 0.5)],
            table_depths_m: super::DEPTHS_M.to_vec(),
        }
    }
}

/// One map of Fig. 5 (confocal): `|E|` and the RSD reference of the grid targets, each
/// target's fields divided by its own RSD peak `|·|` and summed, so that the Fresnel loss shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig5Map {
    /// Depth (m).
    pub z_m: f64,
    /// `Σ |E| / max|E_RSD|` on the wall grid.
    pub error_sum: Array2<f64>,
    /// `Σ |E_RSD| / max|E_RSD|`.
    pub rsd_sum: Array2<f64>,
    /// `max error_sum / max rsd_sum`.
    pub max_error_over_max_rsd: f64,
}

/// One target and depth of the Fig. 5 table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fig5Case {
    /// The target.
    pub target: PointTarget,
    /// Confocal illumination.
    pub confocal: FocusSummary,
    /// Non-confocal illumination at the wall centre.
    pub non_confocal: FocusSummary,
}

/// Everything Fig. 5 shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig5 {
    /// The spec it was computed for.
    pub spec: Fig5Spec,
    /// One per map depth.
    pub maps: Vec<Fig5Map>,
    /// Depth, then target.
    pub cases: Vec<Fig5Case>,
    /// `(z, λz/(2Δ))` per table depth: where the sampled Fresnel kernel aliases (m).
    pub fresnel_alias_offset_m: Vec<(f64, f64)>,
}

/// Computes Fig. 5 on `setup`.
///
/// Errors: those of [`focus_error`].
pub fn fig5(setup: &PaperSetup, spec: &Fig5Spec) -> Result<Fig5> {
    let ps = setup.psf_setup();
    let maps = spec
        .map_depths_m
        .iter()
        .map(|&z| error_map(setup, &ps, &spec.map_positions_m, z))
        .collect::<Result<Vec<_>>>()?;
    let mut cases = Vec::new();
    for &z in &spec.table_depths_m {
        for &(x, y) in &spec.table_targets_m {
            cases.push(case(
                &ps,
                PointTarget {
                    x_m: x,
                    y_m: y,
                    z_m: z,
                },
            )?);
        }
    }
    Ok(Fig5 {
        spec: spec.clone(),
        maps,
        cases,
        fresnel_alias_offset_m: spec
            .table_depths_m
            .iter()
            .map(|&z| (z, setup.fresnel_alias_offset_m(z)))
            .collect(),
    })
}

fn error_of(ps: &PsfSetup, target: PointTarget, ill: &Illumination) -> Result<FocusError> {
    focus_error(
        ps,
        &FocusErrorCase {
            target,
            focus_depth_m: None,
            illumination: ill.clone(),
        },
    )
}

/// One map: the confocal error fields of the grid targets at depth `z`.
fn error_map(setup: &PaperSetup, ps: &PsfSetup, positions: &[f64], z: f64) -> Result<Fig5Map> {
    let con = Illumination::confocal();
    let mut error_sum = Array2::<f64>::zeros(setup.grid.shape());
    let mut rsd_sum = Array2::<f64>::zeros(setup.grid.shape());
    for &y in positions {
        for &x in positions {
            let f = error_of(
                ps,
                PointTarget {
                    x_m: x,
                    y_m: y,
                    z_m: z,
                },
                &con,
            )?;
            let s = f.rsd_peak.value.sqrt();
            if s > 0.0 {
                error_sum += &f.error_field.mapv(|c: Complex64| c.norm() / s);
                rsd_sum += &f.rsd_field.mapv(|c: Complex64| c.norm() / s);
            }
        }
    }
    let mx = |a: &Array2<f64>| a.iter().fold(0.0f64, |m, &v| m.max(v));
    Ok(Fig5Map {
        z_m: z,
        max_error_over_max_rsd: mx(&error_sum) / mx(&rsd_sum),
        error_sum,
        rsd_sum,
    })
}

/// One table entry: the target under both illuminations.
fn case(ps: &PsfSetup, target: PointTarget) -> Result<Fig5Case> {
    let (con, ncon) = (Illumination::confocal(), Illumination::center_point());
    Ok(Fig5Case {
        target,
        confocal: error_of(ps, target, &con)?.summary(&con),
        non_confocal: error_of(ps, target, &ncon)?.summary(&ncon),
    })
}

#[cfg(test)]
mod tests {
    use super::super::small_setup;
    use super::*;

    /// u(x_t, y_t) is a common complex factor of E and E_RSD (paper Eq. 20), so shift, loss and
    /// L2 agree between the illuminations to rounding: measured max difference 2.4e-15.
    const SAME_METRIC_ABS: f64 = 1e-13;

    #[test]
    fn fig5_small() {
        let s = small_setup();
        let spec = Fig5Spec {
            map_positions_m: vec![0.0, 0.1],
            map_depths_m: vec![0.5],
            table_targets_m: vec![(0.0, 0.0), (0.1, 0.0)],
            table_depths_m: vec![0.5, 2.0],
        };
        let f = fig5(&s, &spec).unwrap();
        assert_eq!(f.cases.len(), 4);
        let m = &f.maps[0];
        // Four targets, each RSD field divided by its own peak: the sum's max is ≥ 1 and ≤ 4.
        let rmax = m.rsd_sum.iter().fold(0.0f64, |a, &v| a.max(v));
        assert!((1.0..=4.0).contains(&rmax), "{rmax}");
        let emax = m.error_sum.iter().fold(0.0f64, |a, &v| a.max(v));
        assert_eq!(m.max_error_over_max_rsd, emax / rmax);
        let mut worst = 0.0f64;
        for c in &f.cases {
            let (a, b) = (c.confocal, c.non_confocal);
            worst = worst
                .max((a.peak_loss - b.peak_loss).abs())
                .max((a.rel_l2_vs_rsd - b.rel_l2_vs_rsd).abs())
                .max((a.peak_shift_abs_m - b.peak_shift_abs_m).abs());
            assert_eq!(b.source_m, Some((0.0, 0.0)));
            assert_eq!(a.source_m, None);
        }
        eprintln!("fig5 small: confocal vs non-confocal metric difference {worst:.1e}");
        assert!(worst < SAME_METRIC_ABS, "{worst:e}");
        // Fresnel focusing loses peak intensity less far from the wall (z/N = 2 vs 8).
        let on = |z: f64| {
            f.cases
                .iter()
                .find(|c| c.target.z_m == z && c.target.x_m == 0.0)
                .unwrap()
                .confocal
        };
        eprintln!(
            "fig5 small on-axis rel L2 vs RSD: z 0.5 {:.4}, z 2 {:.4}",
            on(0.5).rel_l2_vs_rsd,
            on(2.0).rel_l2_vs_rsd
        );
        assert!(on(2.0).rel_l2_vs_rsd < on(0.5).rel_l2_vs_rsd);
        assert_eq!(f.fresnel_alias_offset_m[1], (2.0, 4.0));
    }
}
