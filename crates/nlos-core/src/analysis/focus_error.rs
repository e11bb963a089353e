//! Fresnel focusing error (paper Eq. 20, docs/equations.md §4.4) and the WDF error maps of paper
//! Fig. 4.
//!
//! - [`focus_error`]: `E = (T · u(x_t, y_t) · h_{z_t}(· − x_t, · − y_t)) ⊛ conj(h^Fre_z)` on a
//!   slice at focus depth z, next to the RSD reference `u(x_t, y_t) · (T · h_{z_t}(·)) ⊛ h*_z`.
//!   The Fresnel kernel is taken as `α(z) e^{jkρ²/(2z)}` with `α(z) = e^{jkz}/z`, the paraxial
//!   form of the RSD kernel `e^{jkr}/r` (the paper leaves α free; this choice gives both fields
//!   the same amplitude scale). The point's illumination `u(x_t, y_t)` (RSD, paper Eq. 18) is a
//!   complex factor of both fields: it scales |E| (confocal vs non-confocal) but not the peak
//!   shift, the peak loss or the relative difference.
//! - [`wdf_error_maps`]: for each depth and for confocal and non-confocal illumination, the
//!   captured field `p_o` (paper Eq. 19) simulated once with RSD and once with Fresnel
//!   propagation (illumination and capture), the WDFs of its line slice at `y = y0`, each
//!   normalised to max |W| = 1, and `|W_RSD − W_Fre|` with its mean and max; plus the normalised
//!   L2 difference `‖p_o^RSD − p_o^Fre‖ / ‖p_o^RSD‖` of the whole captured field.

use ndarray::{Array2, Zip};
use num_complex::Complex64;

use crate::analysis::aperture::Wall;
use crate::analysis::illumination::{ForwardModel, Illumination, TargetScene};
use crate::analysis::psf::{Peak, PointTarget, PsfPlane, PsfSetup, find_peak};
use crate::error::{NlosError, Result, finite, positive_finite};
use crate::propagation::kernel::{Direction, Kernel, KernelKind};
use crate::wigner::wdf1d::{Wdf, WdfOptions, wdf};

/// One slice of paper Eq. 20: the point target, the focus depth and the illumination.
#[derive(Debug, Clone, PartialEq)]
pub struct FocusErrorCase {
    /// The point target `(x_t, y_t, z_t)`.
    pub target: PointTarget,
    /// The focus depth z (m); `None`: the target's depth.
    pub focus_depth_m: Option<f64>,
    /// The illumination whose value at the target enters E.
    pub illumination: Illumination,
}

/// The Fresnel focusing error of one case.
#[derive(Debug, Clone, PartialEq)]
pub struct FocusError {
    /// The illumination at the target point, `u(x_t, y_t)` (paper Eq. 18).
    pub illumination_at_target: Complex64,
    /// E on the output window (paper Eq. 20).
    pub error_field: Array2<Complex64>,
    /// The RSD reference `u(x_t, y_t) · (T h_{z_t}) ⊛ h*_z` on the same window.
    pub rsd_field: Array2<Complex64>,
    /// Peak of `|E|²`.
    pub error_peak: Peak,
    /// Peak of the RSD reference `|·|²` (the PSF times `|u|²`).
    pub rsd_peak: Peak,
    /// Peak position of `|E|²` minus that of the RSD PSF, `(Δx, Δy)` (m).
    pub peak_shift_m: (f64, f64),
    /// `1 − max|E|² / max PSF_RSD` (both times `|u|²`): the peak intensity lost by Fresnel focusing.
    pub peak_loss: f64,
    /// `‖E − E_RSD‖ / ‖E_RSD‖` over the window.
    pub rel_l2_vs_rsd: f64,
    /// The predicted relative L2 error of `E` and of the RSD reference as computed (the two
    /// focusing propagations' predictions, summed; `None` when one has none): how far
    /// `rel_l2_vs_rsd` itself can be off.
    pub predicted_error: Option<f64>,
}

/// The numbers of one [`FocusError`] as the reports give them (paper Eq. 20).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FocusSummary {
    /// [`Illumination::name`].
    pub illumination: &'static str,
    /// The non-confocal source point `(x_i, y_i)` (m); `None` otherwise.
    pub source_m: Option<(f64, f64)>,
    /// `|u(x_t, y_t)|` (paper Eq. 18, RSD).
    pub illumination_abs_at_target: f64,
    /// `arg u(x_t, y_t)` (rad).
    pub illumination_phase_at_target_rad: f64,
    /// `max |E|` (the square root of the `|E|²` peak).
    pub error_peak_abs: f64,
    /// `max |E_RSD|`.
    pub rsd_peak_abs: f64,
    /// Peak position of `|E|²` (m).
    pub error_peak_m: (f64, f64),
    /// Peak position of the RSD reference (m).
    pub rsd_peak_m: (f64, f64),
    /// [`FocusError::peak_shift_m`].
    pub peak_shift_m: (f64, f64),
    /// `|peak_shift_m|` (m).
    pub peak_shift_abs_m: f64,
    /// [`FocusError::peak_loss`].
    pub peak_loss: f64,
    /// [`FocusError::rel_l2_vs_rsd`].
    pub rel_l2_vs_rsd: f64,
    /// [`FocusError::predicted_error`].
    pub predicted_error: Option<f64>,
}

impl FocusError {
    /// The summary numbers of this error under `illumination` (the case's).
    pub fn summary(&self, illumination: &Illumination) -> FocusSummary {
        let source_m = match illumination {
            Illumination::NonConfocal { x_m, y_m } => Some((*x_m, *y_m)),
            _ => None,
        };
        FocusSummary {
            illumination: illumination.name(),
            source_m,
            illumination_abs_at_target: self.illumination_at_target.norm(),
            illumination_phase_at_target_rad: self.illumination_at_target.arg(),
            error_peak_abs: self.error_peak.value.sqrt(),
            rsd_peak_abs: self.rsd_peak.value.sqrt(),
            error_peak_m: (self.error_peak.x_m, self.error_peak.y_m),
            rsd_peak_m: (self.rsd_peak.x_m, self.rsd_peak.y_m),
            peak_shift_m: self.peak_shift_m,
            peak_shift_abs_m: self.peak_shift_m.0.hypot(self.peak_shift_m.1),
            peak_loss: self.peak_loss,
            rel_l2_vs_rsd: self.rel_l2_vs_rsd,
            predicted_error: self.predicted_error,
        }
    }
}

/// `u(x, y)` of the illumination at one point of the plane at depth `z` (paper Eq. 18, RSD):
/// the confocal value is the direct sum `Δ² Σ T e^{jφ} h_z(x − x', y − y')` over the wall.
pub fn illumination_at(
    wall: &Wall,
    illumination: &Illumination,
    wavelength_m: f64,
    point: PointTarget,
) -> Result<Complex64> {
    let x = finite("target x_t (m)", point.x_m)?;
    let y = finite("target y_t (m)", point.y_m)?;
    let h = Kernel::new(KernelKind::Rsd, wavelength_m, point.z_m, Direction::Forward)?;
    match illumination {
        Illumination::Uniform => Ok(Complex64::new(1.0, 0.0)),
        Illumination::NonConfocal { x_m, y_m } => {
            let xi = finite("illumination point x_i (m)", *x_m)?;
            let yi = finite("illumination point y_i (m)", *y_m)?;
            Ok(h.eval2(x - xi, y - yi))
        }
        Illumination::Confocal { phase_rad } => {
            let t = wall.transmission()?;
            if let Some(phi) = phase_rad
                && phi.dim() != t.dim()
            {
                return Err(NlosError::ShapeMismatch {
                    what: "confocal illumination phase",
                    expected: t.shape().to_vec(),
                    got: phi.shape().to_vec(),
                });
            }
            let g = wall.grid;
            let mut acc = Complex64::new(0.0, 0.0);
            for ((i, j), &w) in t.indexed_iter() {
                if w == 0.0 {
                    continue;
                }
                let ph = match phase_rad {
                    Some(p) => finite("confocal illumination phase (rad)", p[[i, j]])?,
                    None => 0.0,
                };
                acc += Complex64::from_polar(w, ph) * h.eval2(x - g.x.coord(j), y - g.y.coord(i));
            }
            Ok(acc * (g.x.spacing() * g.y.spacing()))
        }
    }
}

/// The Fresnel focusing error of one case (paper Eq. 20) against the RSD PSF.
///
/// Errors: those of [`crate::analysis::psf::psf`] and [`illumination_at`].
pub fn focus_error(setup: &PsfSetup, case: &FocusErrorCase) -> Result<FocusError> {
    let t = case.target;
    let zf = case.focus_depth_m.unwrap_or(t.z_m);
    let u = illumination_at(&setup.wall, &case.illumination, setup.wavelength_m, t)?;
    let fre = PsfPlane::with_focus(setup, t.z_m, zf, KernelKind::Fresnel, None)?;
    let rsd = PsfPlane::with_focus(setup, t.z_m, zf, KernelKind::Rsd, None)?;
    let captured = rsd.captured(t.x_m, t.y_m)?.mapv(|v| v * u);
    let predicted_error = fre
        .focus_plan()
        .predicted_error()
        .relative_l2
        .zip(rsd.focus_plan().predicted_error().relative_l2)
        .map(|(a, b)| a + b);
    // paper Eq. 20
    let e = fre.focus_field(captured.view())?;
    let r = rsd.focus_field(captured.view())?;
    let grid = *rsd.window();
    let ep = find_peak(&grid, &e.mapv(|v| v.norm_sqr()))?;
    let rp = find_peak(&grid, &r.mapv(|v| v.norm_sqr()))?;
    let (mut num, mut den) = (0.0, 0.0);
    Zip::from(&e).and(&r).for_each(|a, b| {
        num += (a - b).norm_sqr();
        den += b.norm_sqr();
    });
    Ok(FocusError {
        illumination_at_target: u,
        peak_shift_m: (ep.x_m - rp.x_m, ep.y_m - rp.y_m),
        peak_loss: if rp.value > 0.0 {
            1.0 - ep.value / rp.value
        } else {
            0.0
        },
        rel_l2_vs_rsd: if den > 0.0 { (num / den).sqrt() } else { 0.0 },
        predicted_error,
        error_field: e,
        rsd_field: r,
        error_peak: ep,
        rsd_peak: rp,
    })
}

/// The inputs of the Fig. 4 study: one wall, wavelength, planar target and a list of depths.
#[derive(Debug, Clone, PartialEq)]
pub struct WdfErrorStudy {
    /// The relay wall; the target plane uses the wall grid.
    pub wall: Wall,
    /// Wavelength λ (m), finite and > 0.
    pub wavelength_m: f64,
    /// Target depths (m), finite and > 0.
    pub depths_m: Vec<f64>,
    /// The target albedo f on the wall grid (shape `(ny, nx)`), the same at every depth.
    pub albedo: Array2<f64>,
    /// y0 (m) of the line slice of `p_o` whose WDF is taken (the nearest wall row).
    pub line_y_m: f64,
    /// The non-confocal illumination point `(x_i, y_i)` (m) on the wall.
    pub illumination_point_m: (f64, f64),
}

/// One map of paper Fig. 4.
#[derive(Debug, Clone, PartialEq)]
pub struct WdfErrorMap {
    /// Target depth (m).
    pub depth_m: f64,
    /// `confocal` or `non-confocal`.
    pub illumination: &'static str,
    /// WDF of the line slice of `p_o` with RSD propagation, normalised to max |W| = 1.
    pub wdf_rsd: Wdf,
    /// The same with Fresnel propagation.
    pub wdf_fresnel: Wdf,
    /// `|W_RSD − W_Fre|`, shape of the WDFs.
    pub abs_diff: Array2<f64>,
    /// Mean of `abs_diff`.
    pub mean_abs_diff: f64,
    /// Max of `abs_diff`.
    pub max_abs_diff: f64,
    /// `‖p_o^RSD − p_o^Fre‖ / ‖p_o^RSD‖` over the whole wall.
    pub captured_rel_l2: f64,
    /// How far `captured_rel_l2` can be off: the sum of the two forward models' predicted
    /// relative L2 errors ([`ForwardModel::predicted_error`]); `None` where one has none.
    pub predicted_error: Option<f64>,
}

fn normalised_wdf(mut w: Wdf) -> Wdf {
    let m = w.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m > 0.0 {
        w.values.mapv_inplace(|v| v / m);
    }
    w
}

/// The Fig. 4 maps: per depth, confocal then non-confocal.
///
/// Errors: [`NlosError::Empty`] for no depth, [`NlosError::InvalidParameter`] for a bad depth,
/// wavelength, line position or point, the errors of [`ForwardModel::new`] and of the WDF.
pub fn wdf_error_maps(study: &WdfErrorStudy) -> Result<Vec<WdfErrorMap>> {
    if study.depths_m.is_empty() {
        return Err(NlosError::Empty {
            what: "WDF error study depths",
        });
    }
    let y0 = finite("WDF line slice y0 (m)", study.line_y_m)?;
    let g = study.wall.grid;
    let row = (0..g.y.len())
        .min_by(|&a, &b| {
            (g.y.coord(a) - y0)
                .abs()
                .total_cmp(&(g.y.coord(b) - y0).abs())
        })
        .unwrap_or(0);
    let (xi, yi) = study.illumination_point_m;
    let illuminations = [
        Illumination::confocal(),
        Illumination::NonConfocal { x_m: xi, y_m: yi },
    ];
    let mut out = Vec::new();
    for &z in &study.depths_m {
        positive_finite("WDF error study depth (m)", z)?;
        let mut models = Vec::new();
        for kind in [KernelKind::Rsd, KernelKind::Fresnel] {
            models.push(ForwardModel::new(&TargetScene {
                wall: study.wall.clone(),
                wavelength_m: study.wavelength_m,
                depth_m: z,
                kernel: kind,
                target_grid: None,
            })?);
        }
        for ill in &illuminations {
            let pr = models[0].simulate(ill, study.albedo.view())?.captured;
            let pf = models[1].simulate(ill, study.albedo.view())?.captured;
            let (mut num, mut den) = (0.0, 0.0);
            Zip::from(&pr).and(&pf).for_each(|a, b| {
                num += (a - b).norm_sqr();
                den += a.norm_sqr();
            });
            let opts = WdfOptions::default();
            let wr = normalised_wdf(wdf(pr.row(row), &g.x, &opts)?);
            let wf = normalised_wdf(wdf(pf.row(row), &g.x, &opts)?);
            let diff = Zip::from(&wr.values)
                .and(&wf.values)
                .map_collect(|a, b| (a - b).abs());
            let n = diff.len().max(1) as f64;
            out.push(WdfErrorMap {
                depth_m: z,
                illumination: ill.name(),
                mean_abs_diff: diff.sum() / n,
                max_abs_diff: diff.iter().fold(0.0f64, |m, &v| m.max(v)),
                abs_diff: diff,
                wdf_rsd: wr,
                wdf_fresnel: wf,
                captured_rel_l2: if den > 0.0 { (num / den).sqrt() } else { 0.0 },
                predicted_error: models[0]
                    .predicted_error()
                    .zip(models[1].predicted_error())
                    .map(|(a, b)| a + b),
            });
        }
    }
    Ok(out)
}
