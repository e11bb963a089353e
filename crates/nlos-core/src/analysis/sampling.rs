//! Spatial-sampling criterion (paper section 4.2, Eq. 21, docs/equations.md §4.6).
//!
//! For a planar target f at depth Z, the captured field `p_o = T · ((u f) ⊛ h_Z)` (paper Eqs.
//! 19, 21) is simulated on a wall grid fine enough to carry it (`Δ ≤ λ/4` keeps its whole
//! propagating band `|ν| ≤ 1/λ` below Nyquist), and `ν_max(Z)` (the paper's `k_max(Z)`, here in
//! cycles/m) is the radius of the disc about `ν = 0` that holds `(1 − ε)` of the energy of its 2D
//! spectrum. The recommended wall spacing is `Δ ≤ 1/(2 ν_max)`; the "safe" rule is `Δ = λ/2`.
//! Sample counts are the cells of the wall's extent, `⌈L_x/Δ⌉ · ⌈L_y/Δ⌉`.

use ndarray::Array2;

use crate::analysis::aperture::Wall;
use crate::analysis::illumination::{ForwardModel, Illumination, TargetScene};
use crate::analysis::psf::{energy_radius, power_spectrum};
use crate::error::{NlosError, Result, positive_finite};
use crate::propagation::kernel::KernelKind;

/// The inputs of the sampling study.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplingStudy {
    /// The relay wall (its grid is the simulation grid).
    pub wall: Wall,
    /// Wavelength λ (m), finite and > 0.
    pub wavelength_m: f64,
    /// Target depths Z (m), finite and > 0.
    pub depths_m: Vec<f64>,
    /// The target albedo f on the wall grid (shape `(ny, nx)`).
    pub albedo: Array2<f64>,
    /// The illumination u of paper Eq. 21.
    pub illumination: Illumination,
    /// ε: the fraction of spectral energy allowed outside `ν_max`, in (0, 1).
    pub energy_epsilon: f64,
    /// The target's surface phase (flat, or diffuse: speckle).
    pub surface: crate::analysis::illumination::Surface,
}

/// The criterion at one depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplingPoint {
    /// Depth Z (m).
    pub depth_m: f64,
    /// `ν_max(Z)` (cycles/m): radius holding `1 − ε` of the spectral energy of `p_o`.
    pub nu_max_cycles_per_m: f64,
    /// Recommended spacing `1/(2 ν_max)` (m).
    pub recommended_spacing_m: f64,
    /// Wall samples at the recommended spacing.
    pub samples_recommended: u64,
    /// Wall samples at `λ/2`.
    pub samples_half_wavelength: u64,
    /// `1 − samples_recommended / samples_half_wavelength` (negative when the criterion asks
    /// for more than `λ/2`).
    pub saved_fraction: f64,
    /// The predicted relative L2 error of the simulated capture `p_o` whose spectrum sets
    /// `ν_max` (its propagations' predictions summed, an upper estimate:
    /// [`crate::analysis::illumination::ForwardModel::predicted_error`]).
    pub predicted_error: Option<f64>,
}

impl SamplingStudy {
    /// The study of `target` on the full square wall of `grid` (square, one spacing on both
    /// axes), at `wavelength_m`, over `depths_m`, with ε = `energy_epsilon`.
    ///
    /// Errors: those of the target's albedo and of [`Wall::full_square`].
    pub fn for_target(
        grid: &crate::propagation::grid::Grid2,
        wavelength_m: f64,
        depths_m: &[f64],
        energy_epsilon: f64,
        illumination: &Illumination,
        target: &crate::analysis::targets::LetterTarget,
    ) -> Result<Self> {
        Ok(Self {
            wall: Wall::full_square(grid.x.len(), grid.x.spacing())?,
            wavelength_m,
            depths_m: depths_m.to_vec(),
            albedo: target.albedo(grid)?,
            illumination: illumination.clone(),
            energy_epsilon,
            surface: Default::default(),
        })
    }

    /// Sets [`SamplingStudy::surface`].
    #[must_use]
    pub fn with_surface(mut self, surface: crate::analysis::illumination::Surface) -> Self {
        self.surface = surface;
        self
    }
}

fn cells(extent: f64, spacing: f64) -> u64 {
    // Samples are cells of one spacing; a rounding hair above an integer must not add a cell.
    ((extent / spacing) * (1.0 - 1e-12)).ceil().max(1.0) as u64
}

/// `ν_max(Z)` and the recommended spacing for each depth (paper Eq. 21).
///
/// Errors: [`NlosError::Empty`] for no depth, [`NlosError::InvalidParameter`] for ε outside
/// (0, 1) or a bad depth or wavelength, and the errors of [`ForwardModel`].
pub fn sampling_criterion(study: &SamplingStudy) -> Result<Vec<SamplingPoint>> {
    if study.depths_m.is_empty() {
        return Err(NlosError::Empty {
            what: "sampling study depths",
        });
    }
    let eps = study.energy_epsilon;
    if !(eps.is_finite() && eps > 0.0 && eps < 1.0) {
        return Err(NlosError::InvalidParameter {
            name: "spectral energy fraction epsilon",
            value: format!("{eps}"),
            range: "finite, in (0, 1)",
        });
    }
    let lambda = positive_finite("wavelength (m)", study.wavelength_m)?;
    let g = study.wall.grid;
    let (lx, ly) = (g.x.extent(), g.y.extent());
    let safe = cells(lx, 0.5 * lambda) * cells(ly, 0.5 * lambda);
    let reflectance = study.surface.reflectance(study.albedo.view());
    let mut out = Vec::with_capacity(study.depths_m.len());
    for &z in &study.depths_m {
        positive_finite("sampling study depth Z (m)", z)?;
        let model = ForwardModel::new(&TargetScene {
            wall: study.wall.clone(),
            wavelength_m: lambda,
            depth_m: z,
            kernel: KernelKind::Rsd,
            target_grid: None,
        })?;
        let p_o = model
            .simulate_reflectance(&study.illumination, reflectance.view())?
            .captured;
        let (power, axes) = power_spectrum(&p_o, &g);
        // paper Eq. 21
        let nu_max = energy_radius(&power, axes, 1.0 - eps);
        if nu_max <= 0.0 {
            return Err(NlosError::Empty {
                what: "captured field spectrum (no energy beyond ν = 0)",
            });
        }
        let spacing = 0.5 / nu_max;
        let rec = cells(lx, spacing) * cells(ly, spacing);
        out.push(SamplingPoint {
            depth_m: z,
            nu_max_cycles_per_m: nu_max,
            recommended_spacing_m: spacing,
            samples_recommended: rec,
            samples_half_wavelength: safe,
            saved_fraction: 1.0 - rec as f64 / safe as f64,
            predicted_error: model.predicted_error(),
        });
    }
    Ok(out)
}
