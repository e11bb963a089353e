//! Fig. 4: confocal vs non-confocal illumination (paper section 3.2): the WDFs of a line slice
//! of the captured field `p_o = T ((u f) ⊛ h_z)` (paper Eqs. 18–19) simulated with RSD and with
//! Fresnel propagation, and their difference, per depth.

use super::PaperSetup;
use crate::analysis::focus_error::{WdfErrorMap, WdfErrorStudy, wdf_error_maps};
use crate::analysis::targets::LetterTarget;
use crate::error::Result;

/// The depths, line slice and illumination point of Fig. 4.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig4Spec {
    /// Target depths (m).
    pub depths_m: Vec<f64>,
    /// y (m) of the line slice of `p_o`.
    pub line_y_m: f64,
    /// The non-confocal illumination point on the wall (m).
    pub illumination_point_m: (f64, f64),
}

impl Fig4Spec {
    /// The figure's values: depths 0.5–2 m, the slice y = 0, the point at the wall centre.
    pub fn paper() -> Self {
        Self {
            depths_m: super::DEPTHS_M.to_vec(),
            line_y_m: 0.0,
            illumination_point_m: (0.0, 0.0),
        }
    }
}

/// The two illuminations at one depth of Fig. 4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fig4Depth {
    /// Depth (m).
    pub depth_m: f64,
    /// Confocal `‖p_o^RSD − p_o^Fre‖ / ‖p_o^RSD‖`.
    pub confocal_captured_rel_l2: f64,
    /// The same, non-confocal.
    pub non_confocal_captured_rel_l2: f64,
    /// Confocal mean `|W_RSD − W_Fre|`.
    pub confocal_mean_abs_diff: f64,
    /// The same, non-confocal.
    pub non_confocal_mean_abs_diff: f64,
    /// The paper's claim at this depth: the confocal Fresnel error (captured-field L2) is the
    /// smaller one.
    pub confocal_error_smaller: bool,
}

/// Everything Fig. 4 shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig4 {
    /// The spec it was computed for.
    pub spec: Fig4Spec,
    /// The letters target.
    pub target: LetterTarget,
    /// Per depth, confocal then non-confocal.
    pub maps: Vec<WdfErrorMap>,
    /// Per map, the offset beyond which the sampled Fresnel kernel aliases, `λz/(2Δ)` (m).
    pub fresnel_alias_offset_m: Vec<f64>,
    /// The two illuminations per depth.
    pub per_depth: Vec<Fig4Depth>,
    /// The depths where the confocal captured-field error is smaller (m).
    pub claim_holds_at_depths_m: Vec<f64>,
    /// The depths where it is not (m).
    pub claim_fails_at_depths_m: Vec<f64>,
}

/// Computes Fig. 4 on `setup` with the letters target ([`PaperSetup::letters`]).
///
/// Errors: those of the albedo and of [`wdf_error_maps`].
pub fn fig4(setup: &PaperSetup, spec: &Fig4Spec) -> Result<Fig4> {
    let target = setup.letters();
    let study = WdfErrorStudy {
        wall: setup.square(),
        wavelength_m: setup.wavelength_m,
        depths_m: spec.depths_m.clone(),
        albedo: target.albedo(&setup.grid)?,
        line_y_m: spec.line_y_m,
        illumination_point_m: spec.illumination_point_m,
    };
    let maps = wdf_error_maps(&study)?;
    let per_depth = per_depth(&maps);
    let depths_where = |holds: bool| {
        per_depth
            .iter()
            .filter(|d| d.confocal_error_smaller == holds)
            .map(|d| d.depth_m)
            .collect()
    };
    Ok(Fig4 {
        spec: spec.clone(),
        target,
        fresnel_alias_offset_m: maps
            .iter()
            .map(|m| setup.fresnel_alias_offset_m(m.depth_m))
            .collect(),
        claim_holds_at_depths_m: depths_where(true),
        claim_fails_at_depths_m: depths_where(false),
        per_depth,
        maps,
    })
}

/// Pairs the maps (confocal, non-confocal) of each depth.
fn per_depth(maps: &[WdfErrorMap]) -> Vec<Fig4Depth> {
    maps.chunks(2)
        .filter(|c| c.len() == 2)
        .map(|c| Fig4Depth {
            depth_m: c[0].depth_m,
            confocal_captured_rel_l2: c[0].captured_rel_l2,
            non_confocal_captured_rel_l2: c[1].captured_rel_l2,
            confocal_mean_abs_diff: c[0].mean_abs_diff,
            non_confocal_mean_abs_diff: c[1].mean_abs_diff,
            confocal_error_smaller: c[0].captured_rel_l2 < c[1].captured_rel_l2,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::small_setup;
    use super::*;

    #[test]
    fn fig4_small_pairs_the_illuminations() {
        let s = small_setup();
        let spec = Fig4Spec {
            depths_m: vec![0.5, 1.0],
            ..Fig4Spec::paper()
        };
        let f = fig4(&s, &spec).unwrap();
        assert_eq!(f.maps.len(), 4);
        assert_eq!(f.per_depth.len(), 2);
        assert_eq!(
            f.claim_holds_at_depths_m.len() + f.claim_fails_at_depths_m.len(),
            2
        );
        for (k, d) in f.per_depth.iter().enumerate() {
            let (c, n) = (&f.maps[2 * k], &f.maps[2 * k + 1]);
            assert_eq!(
                (c.illumination, n.illumination),
                ("confocal", "non-confocal")
            );
            assert_eq!(d.confocal_captured_rel_l2, c.captured_rel_l2);
            assert_eq!(d.non_confocal_mean_abs_diff, n.mean_abs_diff);
            // λz/(2Δ) = 0.04 z / 0.02 = 2z.
            assert!((f.fresnel_alias_offset_m[2 * k] - 2.0 * d.depth_m).abs() < 1e-12);
            // The mean |ΔW| is the mean of the map it reports.
            let mean = c.abs_diff.mean().unwrap();
            assert!((mean - c.mean_abs_diff).abs() <= 1e-12 * mean);
            eprintln!(
                "fig4 small z {}: captured rel L2 confocal {:.4} non-confocal {:.4}",
                d.depth_m, d.confocal_captured_rel_l2, d.non_confocal_captured_rel_l2
            );
        }
        // Fresnel approaches RSD with depth: the error falls from 0.5 to 1 m.
        assert!(f.per_depth[1].confocal_captured_rel_l2 < f.per_depth[0].confocal_captured_rel_l2);
    }
}
