//! Point-spread function and lateral resolution of a finite relay wall (paper Eq. 16,
//! docs/equations.md §4.3):
//! `PSF(x_t, y_t, z, ω) = |(T · h_z(· − x_t, · − y_t)) ⊛ h*_z|²` over an output window at depth z
//! (default: the wall's grid, i.e. the wall's extent at the target's depth with the same spacing),
//! with `h_z = e^{jkr}/r` the paper's RSD kernel.
//!
//! From a PSF: the peak (sub-sample, parabolic), the lateral resolution as the FWHM along x and y
//! through the peak (half-maximum crossings interpolated linearly between samples, so it is
//! resolved only when the FWHM spans a few wall spacings), and the 2D spectrum of the focused
//! complex field with two bandwidth figures (see [`Bandwidth`]) and the band it covers with the
//! kernel's weight divided out ([`CoveredBand`]), which tracks the target's effective numerical
//! aperture ([`EffectiveNa`]) on and off axis. A [`ResolutionMap`] gathers the FWHM over target
//! positions × depths next to the diffraction limit `0.886 λ/(2 NA(x_t, z))` (and the paraxial
//! Fraunhofer estimate `0.886 λ z / D`, which only holds on axis far from the wall).
//! Frequencies are in cycles/m.

use ndarray::{Array2, ArrayView1, ArrayView2, Zip};
use num_complex::Complex64;
use rustfft::FftDirection;

use crate::analysis::aperture::{Wall, open_extent};
use crate::analysis::illumination::{Scaled, scaled_propagator};
use crate::error::{NlosError, Result, finite, positive_finite};
use crate::propagation::fast_len;
use crate::propagation::grid::Grid2;
use crate::propagation::kernel::{Direction, Kernel, KernelKind};

/// The far-field FWHM of `sinc²(D x/(λz))`, in units of `λz/D` (docs/closed_forms.md §2).
pub const FRAUNHOFER_FWHM_FACTOR: f64 = 0.886;
/// Power threshold (fraction of the maximum on the `ν_y = 0` line) of
/// [`Bandwidth::nu_x_half_width_cycles_per_m`].
pub const BAND_POWER_FRACTION: f64 = 0.10;
/// Energy fraction of [`Bandwidth::radial_radius_cycles_per_m`].
pub const BAND_ENERGY_FRACTION: f64 = 0.95;

/// A point target in the hidden scene at `(x, y)` (m) on the plane at depth `z` (m) from the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointTarget {
    /// x_t (m), finite.
    pub x_m: f64,
    /// y_t (m), finite.
    pub y_m: f64,
    /// Depth z (m), finite and > 0.
    pub z_m: f64,
}

impl PointTarget {
    /// The on-axis target at depth `z_m`.
    pub fn on_axis(z_m: f64) -> Self {
        Self {
            x_m: 0.0,
            y_m: 0.0,
            z_m,
        }
    }
}

/// The wall, the wavelength and the output window of PSF computations.
#[derive(Debug, Clone, PartialEq)]
pub struct PsfSetup {
    /// The relay wall (grid and aperture T).
    pub wall: Wall,
    /// Wavelength λ (m), finite and > 0.
    pub wavelength_m: f64,
    /// The output window at the target's depth (same spacings as the wall grid); `None`: the
    /// wall grid.
    pub window: Option<Grid2>,
}

/// A PSF: the focused complex field and its intensity on the output window.
#[derive(Debug, Clone, PartialEq)]
pub struct Psf {
    /// The target.
    pub target: PointTarget,
    /// The output window (m).
    pub grid: Grid2,
    /// The focused field `(T · h_z(· − x_t, · − y_t)) ⊛ h*_z` (paper Eq. 16 before `|·|²`).
    pub field: Array2<Complex64>,
    /// `|field|²`, the PSF.
    pub intensity: Array2<f64>,
    /// The predicted relative L2 error of `field` against the point sum over the wall samples
    /// (the focusing propagation's plan, [`crate::propagation::Plan::predicted_error`]; the
    /// capture itself is evaluated exactly). The intensity's is about twice it.
    pub predicted_error: crate::propagation::PredictedError,
}

/// Focusing of point targets at one depth, with the propagator built once and reused.
#[derive(Debug)]
pub struct PsfPlane {
    wall_grid: Grid2,
    window: Grid2,
    transmission: Array2<f64>,
    /// Capture kernel `h_{z_t}` (RSD).
    capture: Kernel,
    depth_m: f64,
    focus: Scaled,
}

impl PsfPlane {
    /// Focusing at depth `depth_m` (m) with the RSD kernel's conjugate (paper Eq. 16).
    pub fn new(setup: &PsfSetup, depth_m: f64) -> Result<Self> {
        Self::with_focus(setup, depth_m, depth_m, KernelKind::Rsd, None)
    }

    /// [`PsfPlane::new`] with the focusing propagation planned for `tolerance` (the predicted
    /// relative error `auto` plans for, [`crate::propagation::PropagationOptions::tolerance`];
    /// `None`: the default). The kernel stays point-sampled (the capture is).
    pub fn with_tolerance(setup: &PsfSetup, depth_m: f64, tolerance: Option<f64>) -> Result<Self> {
        Self::with_focus(setup, depth_m, depth_m, KernelKind::Rsd, tolerance)
    }

    /// The focusing propagation's plan (its candidates, prediction and warnings).
    pub fn focus_plan(&self) -> &crate::propagation::Plan {
        self.focus.plan()
    }

    /// Targets at depth `target_depth_m`, focused at `focus_depth_m` with `conj(h)` of the model
    /// kernel `focus_kernel` (RSD, or Fresnel with `α(z) = e^{jkz}/z`, see
    /// [`crate::analysis::illumination`]): the general slice of paper Eq. 20.
    pub(crate) fn with_focus(
        setup: &PsfSetup,
        target_depth_m: f64,
        focus_depth_m: f64,
        focus_kernel: KernelKind,
        tolerance: Option<f64>,
    ) -> Result<Self> {
        let lambda = positive_finite("wavelength (m)", setup.wavelength_m)?;
        let zt = positive_finite("target depth z (m)", target_depth_m)?;
        let zf = positive_finite("focus depth z (m)", focus_depth_m)?;
        let wall_grid = setup.wall.grid;
        let window = setup.window.unwrap_or(wall_grid);
        let transmission = setup.wall.transmission()?;
        let focus = scaled_propagator(
            wall_grid,
            window,
            focus_kernel,
            lambda,
            zf,
            Direction::Backward,
            tolerance,
        )?;
        Ok(Self {
            wall_grid,
            window,
            transmission,
            capture: Kernel::new(KernelKind::Rsd, lambda, zt, Direction::Forward)?,
            depth_m: zt,
            focus,
        })
    }

    /// The output window.
    pub fn window(&self) -> &Grid2 {
        &self.window
    }

    /// The captured wavefront of a point at `(x_t, y_t)` on this plane: `T · h_z(x − x_t, y − y_t)`
    /// on the wall grid (paper Eq. 16).
    pub fn captured(&self, x_t: f64, y_t: f64) -> Result<Array2<Complex64>> {
        let xt = finite("target x_t (m)", x_t)?;
        let yt = finite("target y_t (m)", y_t)?;
        let g = self.wall_grid;
        let mut c = Array2::<Complex64>::zeros(g.shape());
        Zip::indexed(&mut c)
            .and(&self.transmission)
            .par_for_each(|(i, j), v, &t| {
                if t != 0.0 {
                    *v = self.capture.eval2(g.x.coord(j) - xt, g.y.coord(i) - yt) * t;
                }
            });
        Ok(c)
    }

    /// The focused field `(T · h_z(· − x_t, · − y_t)) ⊛ h*_z` on the window.
    pub fn focused(&self, x_t: f64, y_t: f64) -> Result<Array2<Complex64>> {
        let c = self.captured(x_t, y_t)?;
        self.focus.run(c.view())
    }

    /// Focuses any wall field (shape of the wall grid) onto the window with this plane's kernel.
    pub fn focus_field(&self, wall_field: ArrayView2<Complex64>) -> Result<Array2<Complex64>> {
        self.focus.run(wall_field)
    }

    /// The PSF of the point at `(x_t, y_t)` (m) on this plane (paper Eq. 16).
    pub fn psf(&self, x_t: f64, y_t: f64) -> Result<Psf> {
        let field = self.focused(x_t, y_t)?;
        let intensity = field.mapv(|v| v.norm_sqr());
        Ok(Psf {
            target: PointTarget {
                x_m: x_t,
                y_m: y_t,
                z_m: self.depth_m,
            },
            grid: self.window,
            field,
            intensity,
            predicted_error: self.focus.predicted_error().clone(),
        })
    }
}

/// The PSF of one point target (paper Eq. 16). For many targets at one depth use a [`PsfPlane`].
///
/// Errors: [`NlosError::InvalidParameter`] for a bad wavelength, depth or position (name and range
/// in the message), the aperture's errors, [`NlosError::TooLarge`] for a huge window.
pub fn psf(setup: &PsfSetup, target: PointTarget) -> Result<Psf> {
    PsfPlane::new(setup, target.z_m)?.psf(target.x_m, target.y_m)
}

/// Most oversampling factor of [`fine_profile_x`].
pub const MAX_PROFILE_OVERSAMPLING: usize = 64;

/// The PSF of `target` along x through `y_t`, sampled `k` times finer than the wall (`k`
/// one-row windows at the wall's spacing, offset by `Δ/k` from one another: the same discrete
/// focusing, evaluated between the wall's nodes), over `|x − x_t| ≤ half_m`; x ascending, values
/// over their maximum. The FWHM of a focus only a few samples wide is then resolved (a 2 cm FWHM
/// on a 1 cm wall draws as a triangle on the wall's samples).
pub fn fine_profile_x(
    setup: &PsfSetup,
    target: PointTarget,
    half_m: f64,
    k: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let half = positive_finite("profile half width (m)", half_m)?;
    if !(1..=MAX_PROFILE_OVERSAMPLING).contains(&k) {
        return Err(NlosError::InvalidParameter {
            name: "profile oversampling factor",
            value: format!("{k}"),
            range: "1..=64",
        });
    }
    let (dx, dy) = (setup.wall.grid.x.spacing(), setup.wall.grid.y.spacing());
    let m = (half / dx).ceil() as usize;
    let mut pts: Vec<(f64, f64)> = Vec::with_capacity(k * (2 * m + 1));
    for s in 0..k {
        let off = s as f64 * dx / k as f64;
        let window = Grid2::new(
            crate::propagation::grid::Grid1::new(2 * m + 1, dx, target.x_m + off)?,
            crate::propagation::grid::Grid1::new(1, dy, target.y_m)?,
        );
        let st = PsfSetup {
            window: Some(window),
            ..setup.clone()
        };
        let p = PsfPlane::new(&st, target.z_m)?.psf(target.x_m, target.y_m)?;
        for (j, &v) in p.intensity.row(0).iter().enumerate() {
            let x = window.x.coord(j);
            if (x - target.x_m).abs() <= half + 1e-12 {
                pts.push((x, v));
            }
        }
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let max = pts.iter().fold(0.0f64, |a, p| a.max(p.1));
    if max <= 0.0 {
        return Err(NlosError::Empty {
            what: "PSF profile (all zero)",
        });
    }
    Ok((
        pts.iter().map(|p| p.0).collect(),
        pts.iter().map(|p| p.1 / max).collect(),
    ))
}

/// FWHM (m) of a profile `(xs ascending, values)` about its maximum, half-maximum crossings
/// interpolated linearly; `None` if the half maximum is not reached on both sides.
pub fn profile_fwhm(xs: &[f64], values: &[f64]) -> Option<f64> {
    let (imax, &vmax) = values
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    let half = 0.5 * vmax;
    let left = (1..=imax).rev().find(|&i| values[i - 1] < half).map(|i| {
        let (a, b) = (values[i - 1], values[i]);
        xs[i - 1] + (half - a) / (b - a) * (xs[i] - xs[i - 1])
    })?;
    let right = (imax..values.len() - 1)
        .find(|&i| values[i + 1] < half)
        .map(|i| {
            let (a, b) = (values[i], values[i + 1]);
            xs[i] + (a - half) / (a - b) * (xs[i + 1] - xs[i])
        })?;
    Some(right - left)
}

/// The peak of a sampled 2D intensity, refined to sub-sample position by a parabola through the
/// peak sample and its neighbours along each axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Peak position x (m).
    pub x_m: f64,
    /// Peak position y (m).
    pub y_m: f64,
    /// The largest sample value.
    pub value: f64,
    /// Array index `(i, j)` of the largest sample.
    pub index: (usize, usize),
}

/// Lateral resolution figures of a PSF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resolution {
    /// The PSF peak.
    pub peak: Peak,
    /// FWHM along x (m) on the row through the peak; `None` if the half maximum is not reached
    /// inside the window on both sides.
    pub fwhm_x_m: Option<f64>,
    /// FWHM along y (m) on the column through the peak; `None` as for x.
    pub fwhm_y_m: Option<f64>,
}

/// Parabolic vertex offset (samples, in [-0.5, 0.5]) through three samples around a maximum.
fn parabolic_offset(a: f64, b: f64, c: f64) -> f64 {
    let den = a - 2.0 * b + c;
    if den < 0.0 {
        (0.5 * (a - c) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// Peak of a non-negative 2D array on `grid`.
pub fn find_peak(grid: &Grid2, a: &Array2<f64>) -> Result<Peak> {
    if a.is_empty() {
        return Err(NlosError::Empty { what: "PSF" });
    }
    let (mut best, mut idx) = (f64::NEG_INFINITY, (0, 0));
    for ((i, j), &v) in a.indexed_iter() {
        if !v.is_finite() {
            return Err(NlosError::NonFinite {
                what: "PSF",
                value: format!("{v}"),
                index: vec![i, j],
            });
        }
        if v > best {
            best = v;
            idx = (i, j);
        }
    }
    let (ny, nx) = a.dim();
    let (i, j) = idx;
    let dj = if j > 0 && j + 1 < nx {
        parabolic_offset(a[[i, j - 1]], a[[i, j]], a[[i, j + 1]])
    } else {
        0.0
    };
    let di = if i > 0 && i + 1 < ny {
        parabolic_offset(a[[i - 1, j]], a[[i, j]], a[[i + 1, j]])
    } else {
        0.0
    };
    Ok(Peak {
        x_m: grid.x.coord(j) + dj * grid.x.spacing(),
        y_m: grid.y.coord(i) + di * grid.y.spacing(),
        value: best,
        index: idx,
    })
}

/// Full width at half maximum (in samples) of `line` around its sample `k`, crossings
/// interpolated linearly; `None` if a side never drops below half.
fn fwhm_samples(line: ArrayView1<f64>, k: usize) -> Option<f64> {
    let half = 0.5 * line[k];
    if half <= 0.0 {
        return None;
    }
    let mut left = None;
    for m in (0..k).rev() {
        if line[m] < half {
            let (lo, hi) = (line[m], line[m + 1]);
            left = Some(m as f64 + (half - lo) / (hi - lo));
            break;
        }
    }
    let mut right = None;
    for m in k + 1..line.len() {
        if line[m] < half {
            let (hi, lo) = (line[m - 1], line[m]);
            right = Some((m - 1) as f64 + (hi - half) / (hi - lo));
            break;
        }
    }
    Some(right? - left?)
}

/// Peak and FWHM along x and y of a PSF.
pub fn resolution(psf: &Psf) -> Result<Resolution> {
    let peak = find_peak(&psf.grid, &psf.intensity)?;
    let (i, j) = peak.index;
    let fx = fwhm_samples(psf.intensity.row(i), j).map(|s| s * psf.grid.x.spacing());
    let fy = fwhm_samples(psf.intensity.column(j), i).map(|s| s * psf.grid.y.spacing());
    Ok(Resolution {
        peak,
        fwhm_x_m: fx,
        fwhm_y_m: fy,
    })
}

/// The 2D power spectrum `|F(ν_x, ν_y)|²` of a focused complex field and its bandwidth.
///
/// The spectrum is the DFT of the window zero-padded to a fast length `≥ 2n` per axis (a finer
/// sampling of the same DTFT), stored with ν ascending along both axes (zero frequency at index
/// `(n_νy/2, n_νx/2)`).
#[derive(Debug, Clone, PartialEq)]
pub struct Bandwidth {
    /// Power, shape `(n_νy, n_νx)`, ν ascending.
    pub power: Array2<f64>,
    /// ν_x of column 0 (cycles/m).
    pub nu_x0_cycles_per_m: f64,
    /// Column spacing (cycles/m).
    pub dnu_x_cycles_per_m: f64,
    /// ν_y of row 0 (cycles/m).
    pub nu_y0_cycles_per_m: f64,
    /// Row spacing (cycles/m).
    pub dnu_y_cycles_per_m: f64,
    /// (a) On the `ν_y = 0` line, the outermost ν_x (cycles/m, interpolated) where the power is
    /// `≥` [`BAND_POWER_FRACTION`] of that line's maximum: `(low, high)`.
    pub nu_x_band_cycles_per_m: (f64, f64),
    /// (a) Half the width of that band, `(high − low)/2` (cycles/m): for an on-axis target, the
    /// largest |ν_x|, comparable with `NA/λ`.
    pub nu_x_half_width_cycles_per_m: f64,
    /// (b) Radius (cycles/m) of the disc about ν = 0 holding [`BAND_ENERGY_FRACTION`] of the
    /// spectrum's energy.
    pub radial_radius_cycles_per_m: f64,
}

/// Power spectrum of `field` zero-padded to `(py, px)`, ν ascending; returns it with
/// `(ν_x0, Δν_x, ν_y0, Δν_y)`.
pub(crate) fn power_spectrum(field: &Array2<Complex64>, grid: &Grid2) -> (Array2<f64>, [f64; 4]) {
    let (ny, nx) = field.dim();
    let (py, px) = (fast_len(2 * ny), fast_len(2 * nx));
    let mut buf = vec![Complex64::new(0.0, 0.0); py * px];
    for ((i, j), v) in field.indexed_iter() {
        buf[i * px + j] = *v;
    }
    crate::math::buffers::fft2(&mut buf, py, px, FftDirection::Forward);
    let (hy, hx) = (py / 2, px / 2);
    let power = Array2::from_shape_fn((py, px), |(i, j)| {
        buf[((i + py - hy) % py) * px + (j + px - hx) % px].norm_sqr()
    });
    let (dnx, dny) = (
        1.0 / (px as f64 * grid.x.spacing()),
        1.0 / (py as f64 * grid.y.spacing()),
    );
    (power, [-(hx as f64) * dnx, dnx, -(hy as f64) * dny, dny])
}

/// Radius (same unit as the axes) of the disc about 0 holding `fraction` of the power.
pub(crate) fn energy_radius(power: &Array2<f64>, axes: [f64; 4], fraction: f64) -> f64 {
    let [nx0, dnx, ny0, dny] = axes;
    let mut bins: Vec<(f64, f64)> = power
        .indexed_iter()
        .map(|((i, j), &p)| ((nx0 + j as f64 * dnx).hypot(ny0 + i as f64 * dny), p))
        .collect();
    bins.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = bins.iter().map(|b| b.1).sum();
    let mut acc = 0.0;
    for (r, p) in &bins {
        acc += p;
        if acc >= fraction * total {
            return *r;
        }
    }
    bins.last().map_or(0.0, |b| b.0)
}

/// The spectrum of the focused field of `psf` and its two bandwidth figures.
pub fn bandwidth(psf: &Psf) -> Result<Bandwidth> {
    let (power, axes) = power_spectrum(&psf.field, &psf.grid);
    let [nx0, dnx, ny0, dny] = axes;
    let (py, px) = power.dim();
    if power.iter().all(|&p| p == 0.0) {
        return Err(NlosError::Empty {
            what: "focused field spectrum (all zero)",
        });
    }
    let line = power.row(py / 2);
    let max = line.iter().fold(0.0f64, |m, &v| m.max(v));
    let thr = BAND_POWER_FRACTION * max;
    let first = line.iter().position(|&v| v >= thr).unwrap_or(0);
    let last = line.iter().rposition(|&v| v >= thr).unwrap_or(px - 1);
    // Interpolate the crossings between the outermost bin above and the next one below.
    let lo = if first > 0 {
        let (a, b) = (line[first - 1], line[first]);
        first as f64 - (b - thr) / (b - a)
    } else {
        0.0
    };
    let hi = if last + 1 < px {
        let (a, b) = (line[last], line[last + 1]);
        last as f64 + (a - thr) / (a - b)
    } else {
        (px - 1) as f64
    };
    let band = (nx0 + lo * dnx, nx0 + hi * dnx);
    Ok(Bandwidth {
        radial_radius_cycles_per_m: energy_radius(&power, axes, BAND_ENERGY_FRACTION),
        power,
        nu_x0_cycles_per_m: nx0,
        dnu_x_cycles_per_m: dnx,
        nu_y0_cycles_per_m: ny0,
        dnu_y_cycles_per_m: dny,
        nu_x_band_cycles_per_m: band,
        nu_x_half_width_cycles_per_m: 0.5 * (band.1 - band.0),
    })
}

/// Power threshold of [`CoveredBand`], relative to the in-band level of the corrected spectrum:
/// where the aperture's edge cuts the covered region, the amplitude falls to half its inner
/// level (a blurred step), so the power to a quarter.
pub const COVERED_POWER_FRACTION: f64 = 0.25;

/// The spatial frequencies a focused field carries, with the kernel's weight divided out (issue
/// 14): the region of the spectrum the aperture covers as seen from the target, which shrinks
/// off axis as the paper says (Fig. 3c).
///
/// The focused field's spectrum is `F[T·h_t] · H*`, `H ∝ e^{j2πqz}/q` (`q = √(1/λ² − |ν|²)`),
/// and by stationary phase `F[T·h_t] ≈ H` on the frequencies whose rays from the target land on
/// the open aperture (`ν = sin θ/λ` per axis), 0 elsewhere: the power is `∝ 1/q⁴` there, whose
/// bright rim near `|ν| = 1/λ` is what misleads the plain [`Bandwidth`] figures off axis. The
/// corrected spectrum `C(ν) = P(ν)·(λq)⁴ = P(ν) cos⁴θ` is flat over the covered region; its
/// in-band level is the median of `C` over the bins above a tenth of its maximum, and the region
/// is where `C ≥` [`COVERED_POWER_FRACTION`] × that level.
#[derive(Debug, Clone, PartialEq)]
pub struct CoveredBand {
    /// The in-band level of the corrected spectrum (same units as [`Bandwidth::power`]).
    pub level: f64,
    /// Area of the covered region (cycles²/m²).
    pub area_cycles2_per_m2: f64,
    /// `√(area/π)`: the radius of the disc of that area (cycles/m).
    pub equivalent_radius_cycles_per_m: f64,
    /// Centroid of the covered region `(ν_x, ν_y)` (cycles/m; corrected-power weighted).
    pub centroid_cycles_per_m: (f64, f64),
    /// Along the ν_x line through the centroid, the outermost covered ν_x `(low, high)`.
    pub nu_x_band_cycles_per_m: (f64, f64),
    /// Half its width (cycles/m): compare with [`EffectiveNa::na_x`]`/λ`.
    pub nu_x_half_width_cycles_per_m: f64,
    /// Along the ν_y line through the centroid, the outermost covered ν_y `(low, high)`.
    pub nu_y_band_cycles_per_m: (f64, f64),
    /// Half its width (cycles/m).
    pub nu_y_half_width_cycles_per_m: f64,
}

/// The covered region of the focused field of `psf` at wavelength `wavelength_m` (see
/// [`CoveredBand`]).
pub fn covered_band(psf: &Psf, wavelength_m: f64) -> Result<CoveredBand> {
    let lambda = positive_finite("wavelength (m)", wavelength_m)?;
    let (mut c, axes) = power_spectrum(&psf.field, &psf.grid);
    let [nx0, dnx, ny0, dny] = axes;
    for ((i, j), v) in c.indexed_iter_mut() {
        let (nx, ny) = (nx0 + j as f64 * dnx, ny0 + i as f64 * dny);
        let cos2 = 1.0 - lambda * lambda * (nx * nx + ny * ny);
        *v = if cos2 > 0.0 { *v * cos2 * cos2 } else { 0.0 };
    }
    let max = c.iter().fold(0.0f64, |m, &v| m.max(v));
    if max <= 0.0 {
        return Err(NlosError::Empty {
            what: "focused field spectrum (all zero)",
        });
    }
    let mut inband: Vec<f64> = c.iter().copied().filter(|&v| v >= 0.1 * max).collect();
    inband.sort_unstable_by(f64::total_cmp);
    let level = inband[inband.len() / 2];
    let thr = COVERED_POWER_FRACTION * level;
    let (mut n, mut w, mut cx, mut cy) = (0usize, 0.0, 0.0, 0.0);
    for ((i, j), &v) in c.indexed_iter() {
        if v >= thr {
            n += 1;
            w += v;
            cx += v * (nx0 + j as f64 * dnx);
            cy += v * (ny0 + i as f64 * dny);
        }
    }
    let area = n as f64 * dnx * dny;
    let centroid = (cx / w, cy / w);
    let (py, px) = c.dim();
    let row = (((centroid.1 - ny0) / dny).round() as usize).min(py - 1);
    let col = (((centroid.0 - nx0) / dnx).round() as usize).min(px - 1);
    let (xl, xh) = outer_crossings(c.row(row), thr);
    let (yl, yh) = outer_crossings(c.column(col), thr);
    let nu_x = (nx0 + xl * dnx, nx0 + xh * dnx);
    let nu_y = (ny0 + yl * dny, ny0 + yh * dny);
    Ok(CoveredBand {
        level,
        area_cycles2_per_m2: area,
        equivalent_radius_cycles_per_m: (area / std::f64::consts::PI).sqrt(),
        centroid_cycles_per_m: centroid,
        nu_x_band_cycles_per_m: nu_x,
        nu_x_half_width_cycles_per_m: 0.5 * (nu_x.1 - nu_x.0),
        nu_y_band_cycles_per_m: nu_y,
        nu_y_half_width_cycles_per_m: 0.5 * (nu_y.1 - nu_y.0),
    })
}

/// The outermost positions (fractional indices, linearly interpolated) where `line ≥ thr`.
fn outer_crossings(line: ArrayView1<f64>, thr: f64) -> (f64, f64) {
    let n = line.len();
    let first = line.iter().position(|&v| v >= thr).unwrap_or(0);
    let last = line.iter().rposition(|&v| v >= thr).unwrap_or(n - 1);
    let lo = if first > 0 {
        let (a, b) = (line[first - 1], line[first]);
        first as f64 - (b - thr) / (b - a)
    } else {
        0.0
    };
    let hi = if last + 1 < n {
        let (a, b) = (line[last], line[last + 1]);
        last as f64 + (a - thr) / (a - b)
    } else {
        (n - 1) as f64
    };
    (lo, hi)
}

/// The effective numerical aperture of a target through the open aperture, per axis: half the
/// spread of the direction sines of the rays from the target to the aperture's two edges (the
/// open samples' bounding box, each edge half a spacing beyond its outermost open sample), on the
/// wall line through the band's centre (`sin θ_x(x) = (x − x_t)/√((x − x_t)² + (y_c − y_t)² +
/// z²)`, `y_c` the aperture point whose ray has the mean of the y sines, clamped into the
/// aperture; likewise for y). On axis it is the usual `NA = sin(atan(D/2z))`;
/// off axis it shrinks, and with it the band the focused field carries (`2·NA/λ` wide) and the
/// resolution: the diffraction-limited FWHM is `0.886 λ/(2 NA)` ([`EffectiveNa::fwhm_x_m`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EffectiveNa {
    /// `(sin θ_x at the low edge, at the high edge)`.
    pub sin_x: (f64, f64),
    /// `(sin θ_y at the low edge, at the high edge)`.
    pub sin_y: (f64, f64),
    /// `(sin_x.1 − sin_x.0)/2`.
    pub na_x: f64,
    /// `(sin_y.1 − sin_y.0)/2`.
    pub na_y: f64,
}

impl EffectiveNa {
    /// `0.886 λ/(2 NA_x)` (m): the FWHM of a focus whose band is `2 NA_x/λ` wide.
    pub fn fwhm_x_m(&self, wavelength_m: f64) -> f64 {
        FRAUNHOFER_FWHM_FACTOR * wavelength_m / (2.0 * self.na_x)
    }

    /// `0.886 λ/(2 NA_y)` (m).
    pub fn fwhm_y_m(&self, wavelength_m: f64) -> f64 {
        FRAUNHOFER_FWHM_FACTOR * wavelength_m / (2.0 * self.na_y)
    }
}

/// The [`EffectiveNa`] of `target` through the aperture `t` (open where `> 0`) on `grid`.
pub fn effective_na(grid: &Grid2, t: ArrayView2<f64>, target: PointTarget) -> Result<EffectiveNa> {
    let z = positive_finite("target depth z (m)", target.z_m)?;
    let (xt, yt) = (
        finite("target x (m)", target.x_m)?,
        finite("target y (m)", target.y_m)?,
    );
    if t.dim() != grid.shape() {
        return Err(NlosError::ShapeMismatch {
            what: "aperture transmission vs wall grid",
            expected: vec![grid.shape().0, grid.shape().1],
            got: t.shape().to_vec(),
        });
    }
    let (mut i0, mut i1, mut j0, mut j1) = (usize::MAX, 0usize, usize::MAX, 0usize);
    for ((i, j), &v) in t.indexed_iter() {
        if v > 0.0 {
            (i0, i1, j0, j1) = (i0.min(i), i1.max(i), j0.min(j), j1.max(j));
        }
    }
    if i0 == usize::MAX {
        return Err(NlosError::Empty {
            what: "open aperture (no sample with T > 0)",
        });
    }
    let (hx, hy) = (0.5 * grid.x.spacing(), 0.5 * grid.y.spacing());
    let (xe, ye) = (
        (grid.x.coord(j0) - hx, grid.x.coord(j1) + hx),
        (grid.y.coord(i0) - hy, grid.y.coord(i1) + hy),
    );
    let sin = |d: f64, other: f64| d / (d * d + other * other + z * z).sqrt();
    // The wall line of each axis' band: through the aperture point whose ray has the mean
    // direction sine of the other axis (the band's centre), clamped into the aperture.
    let centre = |lo: f64, hi: f64, t: f64, s0: f64, s1: f64| {
        let m = 0.5 * (s0 + s1);
        (t + z * m / (1.0 - m * m).sqrt()).clamp(lo, hi)
    };
    let yc0 = yt.clamp(ye.0, ye.1);
    let xc0 = xt.clamp(xe.0, xe.1);
    let sx0 = (sin(xe.0 - xt, yc0 - yt), sin(xe.1 - xt, yc0 - yt));
    let sy0 = (sin(ye.0 - yt, xc0 - xt), sin(ye.1 - yt, xc0 - xt));
    let (xc, yc) = (
        centre(xe.0, xe.1, xt, sx0.0, sx0.1),
        centre(ye.0, ye.1, yt, sy0.0, sy0.1),
    );
    let sin_x = (sin(xe.0 - xt, yc - yt), sin(xe.1 - xt, yc - yt));
    let sin_y = (sin(ye.0 - yt, xc - xt), sin(ye.1 - yt, xc - xt));
    Ok(EffectiveNa {
        sin_x,
        sin_y,
        na_x: 0.5 * (sin_x.1 - sin_x.0),
        na_y: 0.5 * (sin_y.1 - sin_y.0),
    })
}

/// Target positions and depths of a [`ResolutionMap`].
#[derive(Debug, Clone, PartialEq)]
pub struct ResolutionMapSpec {
    /// Target x positions (m), finite.
    pub xs_m: Vec<f64>,
    /// Target y positions (m), finite.
    pub ys_m: Vec<f64>,
    /// Depths (m), finite and > 0.
    pub depths_m: Vec<f64>,
}

/// One entry of a [`ResolutionMap`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResolutionSample {
    /// The target.
    pub target: PointTarget,
    /// Peak and FWHM of its PSF.
    pub resolution: Resolution,
    /// Fraunhofer estimate `0.886 λ z / D_x` (m).
    pub fraunhofer_x_m: f64,
    /// Fraunhofer estimate `0.886 λ z / D_y` (m).
    pub fraunhofer_y_m: f64,
    /// The predicted relative L2 error of its focused field ([`Psf::predicted_error`]); `None`
    /// where none could be made.
    pub predicted_error: Option<f64>,
    /// The target's effective numerical aperture through the open aperture.
    pub effective_na: EffectiveNa,
    /// The diffraction limit `0.886 λ/(2 NA_x)` (m) of [`ResolutionSample::effective_na`].
    pub diffraction_x_m: f64,
    /// `0.886 λ/(2 NA_y)` (m).
    pub diffraction_y_m: f64,
}

impl ResolutionSample {
    /// `FWHM_x / (0.886 λ/(2 NA_x))`: 1 for a diffraction-limited focus, on and off axis.
    pub fn ratio_na_x(&self) -> Option<f64> {
        self.resolution
            .fwhm_x_m
            .and_then(|f| finite_or_none(f / self.diffraction_x_m))
    }

    /// `FWHM_y / (0.886 λ/(2 NA_y))`.
    pub fn ratio_na_y(&self) -> Option<f64> {
        self.resolution
            .fwhm_y_m
            .and_then(|f| finite_or_none(f / self.diffraction_y_m))
    }

    /// `FWHM_x / (0.886 λ z / D_x)`.
    pub fn ratio_x(&self) -> Option<f64> {
        self.resolution.fwhm_x_m.map(|f| f / self.fraunhofer_x_m)
    }

    /// `FWHM_y / (0.886 λ z / D_y)`.
    pub fn ratio_y(&self) -> Option<f64> {
        self.resolution.fwhm_y_m.map(|f| f / self.fraunhofer_y_m)
    }
}

/// Lateral resolution over target positions × depths.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolutionMap {
    /// The positions and depths.
    pub spec: ResolutionMapSpec,
    /// The aperture width `(D_x, D_y)` (m) of the Fraunhofer estimate: the bounding box of the
    /// open wall samples ([`open_extent`]); for a square wall, its side.
    pub aperture_width_m: (f64, f64),
    /// Entries in the order depth, then y, then x (x fastest).
    pub samples: Vec<ResolutionSample>,
}

impl ResolutionMap {
    /// The entry of depth `d`, y index `iy`, x index `ix`.
    pub fn get(&self, d: usize, iy: usize, ix: usize) -> Option<&ResolutionSample> {
        let (nx, ny) = (self.spec.xs_m.len(), self.spec.ys_m.len());
        (ix < nx && iy < ny)
            .then(|| self.samples.get((d * ny + iy) * nx + ix))
            .flatten()
    }
}

/// The resolution map: one [`PsfPlane`] (one propagator) per depth, reused for all positions.
///
/// Errors: [`NlosError::Empty`] for an empty list, [`NlosError::InvalidParameter`] for a bad
/// position or depth, and those of [`psf`].
pub fn resolution_map(setup: &PsfSetup, spec: &ResolutionMapSpec) -> Result<ResolutionMap> {
    for (what, v) in [
        ("resolution map x positions", &spec.xs_m),
        ("resolution map y positions", &spec.ys_m),
        ("resolution map depths", &spec.depths_m),
    ] {
        if v.is_empty() {
            return Err(NlosError::Empty { what });
        }
    }
    for &x in spec.xs_m.iter().chain(&spec.ys_m) {
        finite("resolution map target position (m)", x)?;
    }
    for &z in &spec.depths_m {
        positive_finite("resolution map depth (m)", z)?;
    }
    let lambda = positive_finite("wavelength (m)", setup.wavelength_m)?;
    let t = setup.wall.transmission()?;
    let (dx, dy) = open_extent(&setup.wall.grid, t.view());
    let mut samples = Vec::with_capacity(spec.depths_m.len() * spec.xs_m.len() * spec.ys_m.len());
    for &z in &spec.depths_m {
        let plane = PsfPlane::new(setup, z)?;
        for &y in &spec.ys_m {
            for &x in &spec.xs_m {
                let p = plane.psf(x, y)?;
                let na = effective_na(&setup.wall.grid, t.view(), p.target)?;
                samples.push(ResolutionSample {
                    target: p.target,
                    resolution: resolution(&p)?,
                    fraunhofer_x_m: FRAUNHOFER_FWHM_FACTOR * lambda * z / dx,
                    fraunhofer_y_m: FRAUNHOFER_FWHM_FACTOR * lambda * z / dy,
                    predicted_error: p.predicted_error.relative_l2,
                    effective_na: na,
                    diffraction_x_m: na.fwhm_x_m(lambda),
                    diffraction_y_m: na.fwhm_y_m(lambda),
                });
            }
        }
    }
    Ok(ResolutionMap {
        spec: spec.clone(),
        aperture_width_m: (dx, dy),
        samples,
    })
}

/// The Fraunhofer estimate `0.886 λz/D` applies when `z ≥ FRAUNHOFER_MIN_Z_OVER_D · D` (then the
/// numerical aperture is ≤ 0.1: paraxial focusing, where the far-field `sinc²` holds).
pub const FRAUNHOFER_MIN_Z_OVER_D: f64 = 5.0;

/// `Some(v)` for a finite `v`, else `None` (the analyses report undefined figures as `None`).
pub(crate) fn finite_or_none(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// A measured FWHM against the Fraunhofer estimate (docs/closed_forms.md §2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fraunhofer {
    /// `0.886 λ z / D_x` (m), `D` the open aperture's bounding box along x.
    pub fwhm_x_m: f64,
    /// `0.886 λ z / D_y` (m).
    pub fwhm_y_m: f64,
    /// Measured FWHM_x over the estimate; `None` without a measured FWHM.
    pub ratio_x: Option<f64>,
    /// Measured FWHM_y over the estimate.
    pub ratio_y: Option<f64>,
    /// `z ≥` [`FRAUNHOFER_MIN_Z_OVER_D`] `· max(D_x, D_y)`: paraxial focusing.
    pub applies: bool,
}

/// The Fraunhofer estimate `FRAUNHOFER_FWHM_FACTOR · λz/D` per axis of an aperture of width
/// `d = (D_x, D_y)` (m) at depth `z` (m), and the ratios of the measured `fwhm` to it.
pub fn fraunhofer(
    wavelength_m: f64,
    z_m: f64,
    d: (f64, f64),
    fwhm: (Option<f64>, Option<f64>),
) -> Fraunhofer {
    // docs/closed_forms.md §2: FWHM of sinc²(D x/(λz)).
    let fx = FRAUNHOFER_FWHM_FACTOR * wavelength_m * z_m / d.0;
    let fy = FRAUNHOFER_FWHM_FACTOR * wavelength_m * z_m / d.1;
    Fraunhofer {
        fwhm_x_m: fx,
        fwhm_y_m: fy,
        ratio_x: fwhm.0.and_then(|f| finite_or_none(f / fx)),
        ratio_y: fwhm.1.and_then(|f| finite_or_none(f / fy)),
        applies: z_m >= FRAUNHOFER_MIN_Z_OVER_D * d.0.max(d.1),
    }
}

/// The bandwidth figures of a focused field as reported (each `None` where not finite), with
/// the on-axis `NA/λ` they compare with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandFigures {
    /// [`Bandwidth::radial_radius_cycles_per_m`].
    pub radial_radius_cycles_per_m: Option<f64>,
    /// Low end of [`Bandwidth::nu_x_band_cycles_per_m`].
    pub nu_x_band_low_cycles_per_m: Option<f64>,
    /// High end of [`Bandwidth::nu_x_band_cycles_per_m`].
    pub nu_x_band_high_cycles_per_m: Option<f64>,
    /// [`Bandwidth::nu_x_half_width_cycles_per_m`].
    pub nu_x_half_width_cycles_per_m: Option<f64>,
    /// [`numerical_aperture_frequency`] of a wall of half side N at depth z.
    pub na_over_lambda_cycles_per_m: Option<f64>,
}

impl BandFigures {
    /// The figures of `b`, focused at depth `z_m` through a wall of half side `half_side_m`.
    pub fn new(b: &Bandwidth, half_side_m: f64, z_m: f64, wavelength_m: f64) -> Self {
        Self {
            radial_radius_cycles_per_m: finite_or_none(b.radial_radius_cycles_per_m),
            nu_x_band_low_cycles_per_m: finite_or_none(b.nu_x_band_cycles_per_m.0),
            nu_x_band_high_cycles_per_m: finite_or_none(b.nu_x_band_cycles_per_m.1),
            nu_x_half_width_cycles_per_m: finite_or_none(b.nu_x_half_width_cycles_per_m),
            na_over_lambda_cycles_per_m: numerical_aperture_frequency(
                half_side_m,
                z_m,
                wavelength_m,
            )
            .ok()
            .and_then(finite_or_none),
        }
    }

    /// `ν_x half width / (NA/λ)`.
    pub fn nu_x_half_width_over_na_lambda(&self) -> Option<f64> {
        let (h, na) = (
            self.nu_x_half_width_cycles_per_m?,
            self.na_over_lambda_cycles_per_m?,
        );
        finite_or_none(h / na)
    }

    /// `radial radius / (NA/λ)`.
    pub fn radial_radius_over_na_lambda(&self) -> Option<f64> {
        let (r, na) = (
            self.radial_radius_cycles_per_m?,
            self.na_over_lambda_cycles_per_m?,
        );
        finite_or_none(r / na)
    }
}

/// The part of a [`Bandwidth`] spectrum with `|ν_x|, |ν_y| ≤ nu_max`, normalised to max 1.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumCrop {
    /// Power, ν ascending, max 1 (unless all zero).
    pub power: Array2<f64>,
    /// `(ν_x of column 0, column spacing)` (cycles/m).
    pub nu_x: (f64, f64),
    /// `(ν_y of row 0, row spacing)` (cycles/m).
    pub nu_y: (f64, f64),
}

impl Bandwidth {
    /// The spectrum cropped to `|ν_x|, |ν_y| ≤ nu_max` (the whole axis where none is inside).
    pub fn crop(&self, nu_max: f64) -> SpectrumCrop {
        let (py, px) = self.power.dim();
        let keep = |n: usize, nu0: f64, d: f64| -> (usize, usize) {
            let idx: Vec<usize> = (0..n)
                .filter(|&k| (nu0 + k as f64 * d).abs() <= nu_max)
                .collect();
            match (idx.first(), idx.last()) {
                (Some(&a), Some(&z)) => (a, z + 1),
                _ => (0, n),
            }
        };
        let (j0, j1) = keep(px, self.nu_x0_cycles_per_m, self.dnu_x_cycles_per_m);
        let (i0, i1) = keep(py, self.nu_y0_cycles_per_m, self.dnu_y_cycles_per_m);
        let power = self.power.slice(ndarray::s![i0..i1, j0..j1]).to_owned();
        SpectrumCrop {
            power: normalised_to_max(&power),
            nu_x: (
                self.nu_x0_cycles_per_m + j0 as f64 * self.dnu_x_cycles_per_m,
                self.dnu_x_cycles_per_m,
            ),
            nu_y: (
                self.nu_y0_cycles_per_m + i0 as f64 * self.dnu_y_cycles_per_m,
                self.dnu_y_cycles_per_m,
            ),
        }
    }
}

/// `a / max(a)` (unchanged if the maximum is not positive).
pub fn normalised_to_max(a: &Array2<f64>) -> Array2<f64> {
    let m = a.iter().fold(0.0f64, |m, &v| m.max(v));
    if m > 0.0 { a / m } else { a.clone() }
}

/// `NA/λ` (cycles/m) of an on-axis point at depth `z` seen by a wall of half side `half_side_m`:
/// `sin(atan(half_side / z)) / λ`, the largest spatial frequency its wavefront carries on the
/// wall.
pub fn numerical_aperture_frequency(half_side_m: f64, z_m: f64, wavelength_m: f64) -> Result<f64> {
    let n = positive_finite("wall half side (m)", half_side_m)?;
    let z = positive_finite("depth z (m)", z_m)?;
    let l = positive_finite("wavelength (m)", wavelength_m)?;
    Ok((n / z).atan().sin() / l)
}
