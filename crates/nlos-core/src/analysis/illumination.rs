//! Confocal and non-confocal illumination of the target plane and the captured field (paper
//! Eqs. 18–19, docs/equations.md §4.2), at one wavelength:
//!
//! - illumination at the target plane (paper Eq. 18): confocal `u_con = (T e^{jφ}) ⊛ h_z`,
//!   non-confocal from the wall point `(x_i, y_i)`: `u_ncon = h_z(x − x_i, y − y_i)`;
//! - target field `p_i = u · f` (f the albedo), captured field `p_o = T · (p_i ⊛ h_z)` on the wall
//!   (paper Eq. 19);
//! - reconstruction at the target depth `p_r = p_o ⊛ h*_z`.
//!
//! `h_z` is the paper's RSD kernel `e^{jkr}/r` ([`KernelKind::Rsd`]), or its paraxial form
//! `α(z) e^{jkρ²/(2z)}` with `α(z) = e^{jkz}/z` ([`KernelKind::Fresnel`]: the standard Fresnel
//! kernel of [`crate::propagation::kernel`] times `jλ`, so that RSD and Fresnel fields have the same amplitude
//! scale and their difference measures only the paraxial error). Convolutions are the discrete
//! sums `Δ² Σ f[m] h(x_n − x_m)` of [`crate::propagation::propagator`]; one [`ForwardModel`] holds its
//! propagators and reuses them across calls.

use ndarray::{Array2, ArrayView2, Zip};
use num_complex::Complex64;

use crate::analysis::aperture::Wall;
use crate::error::{NlosError, Result, finite, positive_finite};
use crate::math::finite::check_finite2;
use crate::propagation::grid::Grid2;
use crate::propagation::kernel::{Direction, Kernel, KernelKind};
use crate::propagation::{ErrorReference, Plan, PropagationOptions, Propagator, Sampling};

/// Largest memory (bytes) the propagators of one analysis may hold: 4 GiB.
pub const MAX_ANALYSIS_BYTES: u64 = 4 << 30;

/// How the target plane is illuminated.
#[derive(Debug, Clone, PartialEq)]
pub enum Illumination {
    /// Confocal scanning (paper Eq. 18): `u_con = (T e^{jφ}) ⊛ h_z`, with the phase `φ` (rad) on
    /// the wall grid, or `φ = 0` when `None`.
    Confocal {
        /// Phase φ(x, y) (rad) on the wall grid, shape `(ny, nx)`; `None` for φ = 0.
        phase_rad: Option<Array2<f64>>,
    },
    /// A single illumination point `(x_i, y_i)` (m) on the wall (paper Eq. 18):
    /// `u_ncon = h_z(x − x_i, y − y_i)`.
    NonConfocal {
        /// x_i (m).
        x_m: f64,
        /// y_i (m).
        y_m: f64,
    },
    /// `u = 1`: the target plane is a source of its own (the one-way model, paper footnote b).
    Uniform,
}

impl Illumination {
    /// Confocal with `φ = 0`.
    pub fn confocal() -> Self {
        Self::Confocal { phase_rad: None }
    }

    /// Non-confocal from the wall centre.
    pub fn center_point() -> Self {
        Self::NonConfocal { x_m: 0.0, y_m: 0.0 }
    }

    /// Short name for reports (`confocal`, `non-confocal`, `uniform`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Confocal { .. } => "confocal",
            Self::NonConfocal { .. } => "non-confocal",
            Self::Uniform => "uniform",
        }
    }
}

/// The phase a target surface adds to its albedo.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Surface {
    /// No phase: `r = f` (a mirror-flat target; its captured field keeps the narrow spectrum of
    /// the albedo's shapes, which makes the sampling savings optimistic).
    #[default]
    Flat,
    /// A diffuse (optically rough) surface: `r = f·e^{j2πφ}`, φ independent and uniform in
    /// [0, 1) per sample (SplitMix64 from `seed`): speckle, whose spectrum fills the band.
    Diffuse {
        /// Seed of the phases.
        seed: u64,
    },
}

impl Surface {
    /// The complex reflectance of `albedo` with this surface's phase.
    pub fn reflectance(&self, albedo: ArrayView2<f64>) -> Array2<Complex64> {
        match *self {
            Self::Flat => albedo.mapv(|f| Complex64::new(f, 0.0)),
            Self::Diffuse { seed } => {
                let mut rng = crate::math::rng::SplitMix64::new(seed);
                albedo.mapv(|f| {
                    let phi = rng.unit();
                    f * crate::propagation::kernel::cis_turns(phi)
                })
            }
        }
    }

    /// A short description (`flat`, `diffuse (seed N)`).
    pub fn describe(&self) -> String {
        match self {
            Self::Flat => "flat".into(),
            Self::Diffuse { seed } => format!("diffuse (uniform random phase, seed {seed})"),
        }
    }
}

/// One wall, one wavelength, one target depth: the parameters of a [`ForwardModel`].
#[derive(Debug, Clone, PartialEq)]
pub struct TargetScene {
    /// The relay wall (grid and aperture).
    pub wall: Wall,
    /// Wavelength λ (m), finite and > 0.
    pub wavelength_m: f64,
    /// Depth z of the target plane (m), finite and > 0.
    pub depth_m: f64,
    /// The propagation kernel: [`KernelKind::Rsd`] or [`KernelKind::Fresnel`] (see the module
    /// docs for the amplitude convention).
    pub kernel: KernelKind,
    /// The target-plane grid (same spacings as the wall); `None`: the wall grid.
    pub target_grid: Option<Grid2>,
}

impl TargetScene {
    /// An RSD scene on the wall grid.
    pub fn rsd(wall: Wall, wavelength_m: f64, depth_m: f64) -> Self {
        Self {
            wall,
            wavelength_m,
            depth_m,
            kernel: KernelKind::Rsd,
            target_grid: None,
        }
    }
}

/// A propagator and the constant that turns the library's kernel into the model's (`jλ` for the
/// Fresnel kernel's forward direction, see the module docs).
#[derive(Debug)]
pub(crate) struct Scaled {
    prop: Propagator,
    scale: Complex64,
}

impl Scaled {
    /// The predicted error of the propagation.
    pub(crate) fn predicted_error(&self) -> &crate::propagation::PredictedError {
        self.prop.plan().predicted_error()
    }

    /// The propagation's plan.
    pub(crate) fn plan(&self) -> &Plan {
        self.prop.plan()
    }

    pub(crate) fn run(&self, f: ArrayView2<Complex64>) -> Result<Array2<Complex64>> {
        let mut out = self.prop.propagate_2d(f)?;
        if self.scale != Complex64::new(1.0, 0.0) {
            out.mapv_inplace(|v| v * self.scale);
        }
        Ok(out)
    }
}

/// `jλ` (forward) or its conjugate (backward) for the Fresnel kernel, 1 for RSD.
pub(crate) fn model_scale(kind: KernelKind, wavelength: f64, dir: Direction) -> Result<Complex64> {
    match kind {
        KernelKind::Rsd => Ok(Complex64::new(1.0, 0.0)),
        KernelKind::Fresnel => Ok(match dir {
            Direction::Forward => Complex64::new(0.0, wavelength),
            Direction::Backward => Complex64::new(0.0, -wavelength),
        }),
        KernelKind::Rs1 => Err(NlosError::KernelNotSupported {
            what: "the NLOS model",
            needs: "the paper's RSD kernel or its Fresnel approximation",
            kernel: KernelKind::Rs1.name(),
        }),
    }
}

/// Plans `input → output` with the model kernel `kind` at `(λ, z)` in direction `dir`.
pub(crate) fn scaled_propagator(
    input: Grid2,
    output: Grid2,
    kind: KernelKind,
    wavelength: f64,
    z: f64,
    dir: Direction,
    tolerance: Option<f64>,
) -> Result<Scaled> {
    let scale = model_scale(kind, wavelength, dir)?;
    let kernel = Kernel::new(kind, wavelength, z, dir)?;
    // The model's convolutions are the discrete sums over the wall's point samples (the
    // captures are point-sampled too): point kernel samples at every depth, the point sum as the
    // reference of the predicted error. (Cell integrals near the wall made the focusing kernel
    // differ from the capture's and the PSF jump where z crossed 3 spacings.)
    let opts = PropagationOptions::default()
        .with_max_memory_bytes(Some(MAX_ANALYSIS_BYTES))
        .with_sampling(Sampling::Point)
        .with_reference(ErrorReference::Samples)
        .with_tolerance(tolerance);
    let plan = Plan::new_2d(input, output, kernel, opts)?;
    Ok(Scaled {
        prop: Propagator::new(&plan)?,
        scale,
    })
}

/// The fields of one simulated capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// Illumination u at the target plane, shape of the target grid.
    pub illumination: Array2<Complex64>,
    /// Target field `p_i = u f` (paper Eq. 19).
    pub target_field: Array2<Complex64>,
    /// Captured field `p_o = T (p_i ⊛ h_z)` on the wall grid (paper Eq. 19).
    pub captured: Array2<Complex64>,
}

/// The single-frequency forward model of a [`TargetScene`], with its propagators built once.
#[derive(Debug)]
pub struct ForwardModel {
    scene: TargetScene,
    target_grid: Grid2,
    transmission: Array2<f64>,
    kernel: Kernel,
    scale: Complex64,
    /// Wall → target, `h_z` (confocal illumination; also target → wall when the grids are equal).
    wall_to_target: Scaled,
    /// Target → wall, `h_z`, when the target grid differs from the wall grid.
    target_to_wall: Option<Scaled>,
    /// Wall → target, `h*_z` (reconstruction).
    focus: Scaled,
}

impl ForwardModel {
    /// Validates the scene, samples the aperture and plans the three propagations.
    ///
    /// Errors: [`NlosError::InvalidParameter`] for a bad wavelength, depth or spacing,
    /// [`NlosError::KernelNotSupported`] for the rs1 kernel, the aperture's errors
    /// ([`crate::analysis::aperture::Aperture::sample`]), [`NlosError::TooLarge`] above
    /// [`MAX_ANALYSIS_BYTES`].
    pub fn new(scene: &TargetScene) -> Result<Self> {
        let lambda = positive_finite("wavelength (m)", scene.wavelength_m)?;
        let z = positive_finite("target depth z (m)", scene.depth_m)?;
        let wall_grid = scene.wall.grid;
        let target_grid = scene.target_grid.unwrap_or(wall_grid);
        let transmission = scene.wall.transmission()?;
        let kind = scene.kernel;
        let wall_to_target = scaled_propagator(
            wall_grid,
            target_grid,
            kind,
            lambda,
            z,
            Direction::Forward,
            None,
        )?;
        let target_to_wall = if target_grid == wall_grid {
            None
        } else {
            Some(scaled_propagator(
                target_grid,
                wall_grid,
                kind,
                lambda,
                z,
                Direction::Forward,
                None,
            )?)
        };
        let focus = scaled_propagator(
            wall_grid,
            target_grid,
            kind,
            lambda,
            z,
            Direction::Backward,
            None,
        )?;
        Ok(Self {
            scene: scene.clone(),
            target_grid,
            transmission,
            kernel: Kernel::new(kind, lambda, z, Direction::Forward)?,
            scale: model_scale(kind, lambda, Direction::Forward)?,
            wall_to_target,
            target_to_wall,
            focus,
        })
    }

    /// The scene.
    pub fn scene(&self) -> &TargetScene {
        &self.scene
    }

    /// The target-plane grid.
    pub fn target_grid(&self) -> &Grid2 {
        &self.target_grid
    }

    /// The sampled aperture T on the wall grid.
    pub fn transmission(&self) -> &Array2<f64> {
        &self.transmission
    }

    /// The model kernel `h_z(x, y)` at a transverse offset (m), in the module's convention.
    pub fn kernel_at(&self, x: f64, y: f64) -> Complex64 {
        self.kernel.eval2(x, y) * self.scale
    }

    /// The illumination `u` on the target grid (paper Eq. 18).
    ///
    /// Errors: [`NlosError::ShapeMismatch`] / [`NlosError::InvalidParameter`] for a confocal phase
    /// of the wrong shape or with non-finite values, [`NlosError::InvalidParameter`] for a
    /// non-finite illumination point.
    pub fn illumination(&self, illumination: &Illumination) -> Result<Array2<Complex64>> {
        match illumination {
            Illumination::Confocal { phase_rad } => {
                let t = &self.transmission;
                let src = match phase_rad {
                    None => t.mapv(|v| Complex64::new(v, 0.0)),
                    Some(phi) => {
                        if phi.dim() != t.dim() {
                            return Err(NlosError::ShapeMismatch {
                                what: "confocal illumination phase",
                                expected: t.shape().to_vec(),
                                got: phi.shape().to_vec(),
                            });
                        }
                        if let Some(bad) = phi.iter().find(|v| !v.is_finite()) {
                            return Err(NlosError::InvalidParameter {
                                name: "confocal illumination phase (rad)",
                                value: format!("{bad}"),
                                range: "finite",
                            });
                        }
                        Zip::from(t)
                            .and(phi)
                            .map_collect(|&a, &p| Complex64::from_polar(a, p))
                    }
                };
                // paper Eq. 18 (confocal)
                self.wall_to_target.run(src.view())
            }
            Illumination::NonConfocal { x_m, y_m } => {
                let xi = finite("illumination point x_i (m)", *x_m)?;
                let yi = finite("illumination point y_i (m)", *y_m)?;
                let g = &self.target_grid;
                // paper Eq. 18 (non-confocal)
                Ok(Array2::from_shape_fn(g.shape(), |(i, j)| {
                    self.kernel_at(g.x.coord(j) - xi, g.y.coord(i) - yi)
                }))
            }
            Illumination::Uniform => Ok(Array2::from_elem(
                self.target_grid.shape(),
                Complex64::new(1.0, 0.0),
            )),
        }
    }

    /// `p_i = u · f` (paper Eq. 19), `f` the albedo on the target grid (finite).
    pub fn target_field(
        &self,
        illumination: ArrayView2<Complex64>,
        albedo: ArrayView2<f64>,
    ) -> Result<Array2<Complex64>> {
        let shape = self.target_grid.shape();
        for (what, dim) in [
            ("illumination field", illumination.dim()),
            ("target albedo", albedo.dim()),
        ] {
            if dim != shape {
                return Err(NlosError::ShapeMismatch {
                    what,
                    expected: vec![shape.0, shape.1],
                    got: vec![dim.0, dim.1],
                });
            }
        }
        if let Some(bad) = albedo.iter().find(|v| !v.is_finite()) {
            return Err(NlosError::InvalidParameter {
                name: "target albedo",
                value: format!("{bad}"),
                range: "finite",
            });
        }
        check_finite2("illumination field", illumination)?;
        Ok(Zip::from(illumination)
            .and(albedo)
            .map_collect(|&u, &f| u * f))
    }

    /// `p_o = T · (p_i ⊛ h_z)` on the wall grid (paper Eq. 19).
    pub fn capture(&self, target_field: ArrayView2<Complex64>) -> Result<Array2<Complex64>> {
        let prop = self.target_to_wall.as_ref().unwrap_or(&self.wall_to_target);
        let mut p = prop.run(target_field)?;
        Zip::from(&mut p)
            .and(&self.transmission)
            .for_each(|v, &t| *v *= t);
        Ok(p)
    }

    /// The predicted relative L2 error of a simulated capture followed by its reconstruction:
    /// the sum of the propagations' predictions (illumination, target to wall, focusing;
    /// [`crate::propagation::Plan::predicted_error`] against the point sum over the samples),
    /// `None` when one of them has no prediction.
    pub fn predicted_error(&self) -> Option<f64> {
        let mut sum = self.wall_to_target.predicted_error().relative_l2?;
        if let Some(p) = &self.target_to_wall {
            sum += p.predicted_error().relative_l2?;
        }
        Some(sum + self.focus.predicted_error().relative_l2?)
    }

    /// `p_r = p_o ⊛ h*_z` on the target grid.
    pub fn reconstruct(&self, captured: ArrayView2<Complex64>) -> Result<Array2<Complex64>> {
        self.focus.run(captured)
    }

    /// Illumination, target field and capture of a complex reflectance `r` (albedo times the
    /// surface's phase, [`Surface::reflectance`]) in one call: `p_i = u·r`.
    pub fn simulate_reflectance(
        &self,
        illumination: &Illumination,
        reflectance: ArrayView2<Complex64>,
    ) -> Result<Capture> {
        let u = self.illumination(illumination)?;
        let shape = self.target_grid.shape();
        if reflectance.dim() != shape {
            return Err(NlosError::ShapeMismatch {
                what: "target reflectance",
                expected: vec![shape.0, shape.1],
                got: reflectance.shape().to_vec(),
            });
        }
        check_finite2("target reflectance", reflectance)?;
        let p_i = Zip::from(&u).and(reflectance).map_collect(|&u, &r| u * r);
        let p_o = self.capture(p_i.view())?;
        Ok(Capture {
            illumination: u,
            target_field: p_i,
            captured: p_o,
        })
    }

    /// Illumination, target field and capture of the albedo `f` in one call.
    pub fn simulate(
        &self,
        illumination: &Illumination,
        albedo: ArrayView2<f64>,
    ) -> Result<Capture> {
        let u = self.illumination(illumination)?;
        let p_i = self.target_field(u.view(), albedo)?;
        let p_o = self.capture(p_i.view())?;
        Ok(Capture {
            illumination: u,
            target_field: p_i,
            captured: p_o,
        })
    }
}
