//! The paper's figure computations (Figs. 2–6 and the sampling figure of section 4.2): the
//! setup the paper gives (a 2 m × 2 m relay wall, N = 1 m in Eq. 15, sampled every Δ = 1 cm,
//! λ = 4 cm, depths 0.5–2 m), the parameters it does not give (target positions, the letters'
//! size, ε, seeds), and per figure a function returning every number and array the figure shows.
//!
//! Each figure has a spec (`Fig3Spec::paper()` …: the figure's positions and depths) and a
//! result struct; the `nlos paper` command renders and writes them. The specs can be shrunk for
//! a quick run (the unit tests use a 0.5 m wall).

mod fig2;
mod fig3;
mod fig4;
mod fig5;
mod fig6;
mod sampling;

pub use fig2::{Fig2, Fig2Spec, fig2};
pub use fig3::{
    Fig3, Fig3Box, Fig3Checker, Fig3OnAxis, Fig3Spec, PSF_SUM_MARGIN_M, checkerboard, fig3,
    psf_sum_window,
};
pub use fig4::{Fig4, Fig4Depth, Fig4Spec, fig4};
pub use fig5::{Fig5, Fig5Case, Fig5Map, Fig5Spec, fig5};
pub use fig6::{Fig6, Fig6Capture, Fig6CaptureRun, Fig6CaptureSpec, Fig6Spec, fig6, fig6_capture};
pub use sampling::{SamplingCurve, SamplingFigure, SamplingSpec, sampling};

use crate::analysis::aperture::{Aperture, Wall};
use crate::analysis::psf::PsfSetup;
use crate::analysis::targets::LetterTarget;
use crate::error::{NlosError, Result, positive_finite};
use crate::propagation::grid::{Grid1, Grid2};

/// The paper's wall half side N (m): a 2 m × 2 m wall (paper Eq. 15).
pub const HALF_SIDE_M: f64 = 1.0;

/// The paper's wall spacing Δ (m).
pub const SPACING_M: f64 = 0.01;

/// The paper's central wavelength λ_c (m).
pub const WAVELENGTH_M: f64 = 0.04;

/// The depths of Figs. 3–5 (m): the paper's range 0.5–2 m.
pub const DEPTHS_M: [f64; 4] = [0.5, 1.0, 1.5, 2.0];

/// Width of the built-in "NLOS" letters' box as a fraction of the wall side (the paper gives
/// no size).
pub const LETTERS_WIDTH_FRACTION: f64 = 0.6;

/// Height / width of the "NLOS" box that keeps the 5×7 glyph cells square (23 columns, 7 rows).
pub const LETTERS_ASPECT: f64 = 7.0 / 23.0;

/// Rounding slack when counting the wall samples `2N/Δ + 1` (so that `N = 1, Δ = 0.01` gives 201).
pub const COUNT_SLACK: f64 = 1e-9;

/// The relay wall and wavelength of the figures: the square `[−N, N]²` sampled every `Δ`
/// (`⌊2N/Δ⌋ + 1` samples per side, centred on the origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperSetup {
    /// Wall half side N (m).
    pub half_side_m: f64,
    /// Wall spacing Δ (m).
    pub spacing_m: f64,
    /// Wavelength λ (m).
    pub wavelength_m: f64,
    /// The wall grid.
    pub grid: Grid2,
}

impl PaperSetup {
    /// The paper's setup: N = 1 m, Δ = 1 cm, λ = 4 cm (201 × 201 samples).
    pub fn paper() -> Result<Self> {
        Self::new(HALF_SIDE_M, SPACING_M, WAVELENGTH_M)
    }

    /// A wall of half side `half_side_m` every `spacing_m` at `wavelength_m`.
    ///
    /// Errors: [`NlosError::InvalidParameter`] for a value that is not finite and > 0, or
    /// `λ < 2Δ` (the wall samples must carry the phasor field, paper Eq. 14).
    pub fn new(half_side_m: f64, spacing_m: f64, wavelength_m: f64) -> Result<Self> {
        let n_half = positive_finite("wall half side N (m)", half_side_m)?;
        let d = positive_finite("wall spacing Δ (m)", spacing_m)?;
        let lambda = positive_finite("wavelength λ (m)", wavelength_m)?;
        if lambda < 2.0 * d {
            return Err(NlosError::InvalidParameter {
                name: "wavelength λ (m)",
                value: lambda.to_string(),
                range: ">= 2·spacing: the wall samples must carry the phasor field (paper Eq. 14)",
            });
        }
        let n = (2.0 * n_half / d + COUNT_SLACK).floor() as usize + 1;
        let g = Grid1::centered(n, d)?;
        Ok(Self {
            half_side_m: n_half,
            spacing_m: d,
            wavelength_m: lambda,
            grid: Grid2::new(g, g),
        })
    }

    /// Samples per side.
    pub fn samples(&self) -> usize {
        self.grid.x.len()
    }

    /// The whole square wall, `T = 1` on `[−N, N]²`.
    pub fn square(&self) -> Wall {
        Wall::new(
            self.grid,
            Aperture::Square {
                half_side_m: self.half_side_m,
            },
        )
    }

    /// The PSF setup of Figs. 3 and 5: the whole square wall, no window.
    pub fn psf_setup(&self) -> PsfSetup {
        PsfSetup {
            wall: self.square(),
            wavelength_m: self.wavelength_m,
            window: None,
        }
    }

    /// The aperture width D of the Fraunhofer estimates (m): `2N + Δ`, the wall's sampled
    /// extent (one cell per sample).
    pub fn aperture_width_m(&self) -> f64 {
        2.0 * self.half_side_m + self.spacing_m
    }

    /// The built-in "NLOS" letters of Figs. 4, 6 and the sampling figure:
    /// [`LETTERS_WIDTH_FRACTION`] of the wall side wide, [`LETTERS_ASPECT`] as high as wide.
    pub fn letters(&self) -> LetterTarget {
        let w = LETTERS_WIDTH_FRACTION * 2.0 * self.half_side_m;
        LetterTarget::nlos(w, w * LETTERS_ASPECT)
    }

    /// The offset beyond which the sampled Fresnel kernel `exp(j k ρ²/(2z))` aliases on this
    /// wall, `λz/(2Δ)` (m): its local frequency `ρ/(λz)` passes Nyquist `1/(2Δ)` there.
    pub fn fresnel_alias_offset_m(&self, z_m: f64) -> f64 {
        self.wavelength_m * z_m / (2.0 * self.spacing_m)
    }
}

/// The reduced setup of the unit tests: a 0.5 m wall every 1 cm at λ = 4 cm (51 × 51).
#[cfg(test)]
pub(crate) fn small_setup() -> PaperSetup {
    PaperSetup::new(0.25, 0.01, 0.04).unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_setup() {
        let s = PaperSetup::paper().unwrap();
        assert_eq!(s.samples(), 201);
        assert!((s.grid.x.coord(0) + 1.0).abs() < 1e-12);
        assert!((s.aperture_width_m() - 2.01).abs() < 1e-12);
        // λz/(2Δ) at 0.5 m: 1 m, half the wall.
        assert!((s.fresnel_alias_offset_m(0.5) - 1.0).abs() < 1e-12);
        let l = s.letters();
        assert!((l.width_m - 1.2).abs() < 1e-12 && (l.height_m - 1.2 * 7.0 / 23.0).abs() < 1e-12);
        assert!(PaperSetup::new(1.0, 0.03, 0.04).is_err());
        assert!(PaperSetup::new(-1.0, 0.01, 0.04).is_err());
    }
}
