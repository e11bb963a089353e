//! Fig. 2: the WDF of a field and its propagation by the RSD operator (x-convolution with the
//! kernel's WDF, paper Eq. 8) and the Fresnel operator (the shear `x − λzν`, Eq. 9), with the
//! intensity projections (Eq. 10) checked against the space-domain propagators (section 2).

use ndarray::Array1;
use num_complex::Complex64;

use crate::analysis::psf::finite_or_none;
use crate::error::Result;
use crate::propagation::grid::Grid1;
use crate::propagation::kernel::{Direction, Kernel, KernelKind};
use crate::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator, Sampling};
use crate::wigner::error::{ShearPredictedError, shear_predicted_error};
use crate::wigner::ops::{fresnel_shear_report, rsd_propagate_wdf};
use crate::wigner::wdf1d::{Wdf, WdfOptions, wdf};

/// The parameters of Fig. 2 (the paper gives none for this illustration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fig2Spec {
    /// Wavelength λ (m).
    pub wavelength_m: f64,
    /// Sample spacing (m).
    pub spacing_m: f64,
    /// Samples of the input.
    pub samples: usize,
    /// Width `s` of the Gaussian input `exp(−x²/(2s²))` (m).
    pub gaussian_sigma_m: f64,
    /// Propagation distance z (m).
    pub z_m: f64,
}

impl Fig2Spec {
    /// The NLOS scale of the other figures: λ = 4 cm, Δ = 1 cm, 512 samples, a Gaussian spot of
    /// `s = λ/2` (a wide angular spectrum, so that the shear and the RSD/Fresnel difference
    /// show) propagated over 0.5 m.
    pub fn paper() -> Self {
        Self {
            wavelength_m: super::WAVELENGTH_M,
            spacing_m: super::SPACING_M,
            samples: 512,
            gaussian_sigma_m: 0.02,
            z_m: 0.5,
        }
    }
}

/// Everything Fig. 2 shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig2 {
    /// The spec it was computed for.
    pub spec: Fig2Spec,
    /// The input's grid.
    pub grid: Grid1,
    /// The input WDF `W_fi`.
    pub input_wdf: Wdf,
    /// The RSD kernel's WDF `W_h` on the offsets the x-convolution uses (`2n − 1` samples).
    pub rsd_kernel_wdf: Wdf,
    /// The RSD-propagated WDF (Eq. 8).
    pub rsd_output_wdf: Wdf,
    /// The Fresnel-propagated (sheared) WDF (Eq. 9).
    pub fresnel_output_wdf: Wdf,
    /// Fraction of `Σ|W|` the shear moved out of the window.
    pub fresnel_escaped_abs_fraction: f64,
    /// The sheared WDF's predicted error
    /// ([`crate::wigner::error::shear_predicted_error`]).
    pub fresnel_predicted_error: ShearPredictedError,
    /// The ν-marginal of the RSD output (Eq. 10), per x.
    pub rsd_intensity: Vec<f64>,
    /// The ν-marginal of the Fresnel output.
    pub fresnel_intensity: Vec<f64>,
    /// `|f ⊛ h_RSD|²` by FFT convolution with the point-sampled kernel.
    pub rsd_spatial_intensity: Vec<f64>,
    /// `|f ⊛ h_Fre|²` by the Fresnel transfer function.
    pub fresnel_spatial_intensity: Vec<f64>,
    /// `‖I_RSD − |f ⊛ h_RSD|²‖ / ‖|f ⊛ h_RSD|²‖`.
    pub rsd_intensity_rel_error_vs_spatial: Option<f64>,
    /// `‖I_Fre − |f ⊛ h_Fre|²‖ / ‖|f ⊛ h_Fre|²‖`.
    pub fresnel_intensity_rel_error_vs_spatial: Option<f64>,
    /// `‖I_Fre − I_RSD‖ / ‖I_RSD‖`, both normalised to max 1: how far the paraxial propagator
    /// is from the exact one here.
    pub rsd_vs_fresnel_intensity_rel_difference: Option<f64>,
    /// Peak position of the RSD intensity (m).
    pub rsd_intensity_peak_x_m: f64,
    /// Peak position of the Fresnel intensity (m).
    pub fresnel_intensity_peak_x_m: f64,
}

/// Computes Fig. 2.
///
/// Errors: those of the grid, the WDFs, the shear and the propagators.
pub fn fig2(spec: &Fig2Spec) -> Result<Fig2> {
    let grid = Grid1::centered(spec.samples, spec.spacing_m)?;
    let s = spec.gaussian_sigma_m;
    let f = Array1::from_iter(
        grid.coords()
            .into_iter()
            .map(|x| Complex64::new((-x * x / (2.0 * s * s)).exp(), 0.0)),
    );
    let opts = WdfOptions::default();
    let input_wdf = wdf(f.view(), &grid, &opts)?;
    let rsd_output_wdf = rsd_propagate_wdf(f.view(), &grid, spec.wavelength_m, spec.z_m, &opts)?;
    let (fresnel_output_wdf, shear) =
        fresnel_shear_report(&input_wdf, spec.wavelength_m, spec.z_m)?;
    let fresnel_predicted_error = shear_predicted_error(
        f.view(),
        &grid,
        &opts,
        spec.wavelength_m,
        spec.z_m,
        &fresnel_output_wdf,
    )?;
    let rsd_kernel_wdf = kernel_wdf(spec, &opts)?;
    let rsd_intensity = rsd_output_wdf.nu_marginal().to_vec();
    let fresnel_intensity = fresnel_output_wdf.nu_marginal().to_vec();
    let rsd_spatial_intensity = spatial_intensity(spec, KernelKind::Rsd, &f, &grid)?;
    let fresnel_spatial_intensity = spatial_intensity(spec, KernelKind::Fresnel, &f, &grid)?;
    Ok(Fig2 {
        spec: *spec,
        grid,
        rsd_intensity_rel_error_vs_spatial: finite_or_none(rel_l2(
            &rsd_intensity,
            &rsd_spatial_intensity,
        )),
        fresnel_intensity_rel_error_vs_spatial: finite_or_none(rel_l2(
            &fresnel_intensity,
            &fresnel_spatial_intensity,
        )),
        rsd_vs_fresnel_intensity_rel_difference: finite_or_none(rel_l2(
            &normalised(&fresnel_intensity),
            &normalised(&rsd_intensity),
        )),
        rsd_intensity_peak_x_m: argmax_x(&rsd_intensity, &grid),
        fresnel_intensity_peak_x_m: argmax_x(&fresnel_intensity, &grid),
        fresnel_escaped_abs_fraction: shear.escaped_abs_fraction,
        fresnel_predicted_error,
        input_wdf,
        rsd_kernel_wdf,
        rsd_output_wdf,
        fresnel_output_wdf,
        rsd_intensity,
        fresnel_intensity,
        rsd_spatial_intensity,
        fresnel_spatial_intensity,
    })
}

/// The RSD kernel's WDF on the offsets the x-convolution uses (−(n−1)Δ … (n−1)Δ).
fn kernel_wdf(spec: &Fig2Spec, opts: &WdfOptions) -> Result<Wdf> {
    let kernel = Kernel::new(
        KernelKind::Rsd,
        spec.wavelength_m,
        spec.z_m,
        Direction::Forward,
    )?;
    let hgrid = Grid1::centered(2 * spec.samples - 1, spec.spacing_m)?;
    let h = Array1::from_iter(hgrid.coords().into_iter().map(|x| kernel.eval1(x)));
    wdf(h.view(), &hgrid, opts)
}

/// `|f ⊛ h|²` on `grid` from the space-domain propagator: FFT convolution with the
/// point-sampled kernel for RSD, the transfer function for Fresnel.
fn spatial_intensity(
    spec: &Fig2Spec,
    kind: KernelKind,
    f: &Array1<Complex64>,
    grid: &Grid1,
) -> Result<Vec<f64>> {
    let kernel = Kernel::new(kind, spec.wavelength_m, spec.z_m, Direction::Forward)?;
    let method = if kind == KernelKind::Fresnel {
        PropagationMethod::FresnelTf
    } else {
        PropagationMethod::Fft
    };
    let options = PropagationOptions::default()
        .with_method(method)
        .with_sampling(Sampling::Point);
    let plan = Plan::new_1d(*grid, *grid, kernel, options)?;
    let out = Propagator::new(&plan)?.propagate_1d(f.view())?;
    Ok(out.iter().map(|c| c.norm_sqr()).collect())
}

/// `‖a − b‖ / ‖b‖`.
fn rel_l2(a: &[f64], b: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        num += (x - y) * (x - y);
        den += y * y;
    }
    (num / den).sqrt()
}

fn normalised(a: &[f64]) -> Vec<f64> {
    let m = a.iter().copied().fold(0.0, f64::max);
    a.iter().map(|v| v / m).collect()
}

fn argmax_x(a: &[f64], grid: &Grid1) -> f64 {
    let (i, _) = a
        .iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |(bi, bv), (i, &v)| {
            if v > bv { (i, v) } else { (bi, bv) }
        });
    grid.coord(i)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The WDF-domain RSD intensity against the FFT convolution at the reduced size (128
    /// samples): measured 3.5e-9 (the full figure: 5.9e-10).
    const RSD_PROPAGATED_REL: f64 = 1e-7;
    /// The Fresnel (shear) intensity against the transfer function: measured 2.4e-11 (the full
    /// figure: 4.5e-11).
    const FRESNEL_PROPAGATED_REL: f64 = 1e-9;

    #[test]
    fn fig2_small_against_the_spatial_propagators() {
        let spec = Fig2Spec {
            samples: 128,
            ..Fig2Spec::paper()
        };
        let f = fig2(&spec).unwrap();
        let (e_rsd, e_fre) = (
            f.rsd_intensity_rel_error_vs_spatial.unwrap(),
            f.fresnel_intensity_rel_error_vs_spatial.unwrap(),
        );
        eprintln!("fig2 small: RSD {e_rsd:.2e}, Fresnel {e_fre:.2e}");
        assert!(e_rsd < RSD_PROPAGATED_REL, "{e_rsd:e}");
        assert!(e_fre < FRESNEL_PROPAGATED_REL, "{e_fre:e}");
        // The Gaussian is centred: both intensities peak on the axis (±half a sample).
        assert!(f.rsd_intensity_peak_x_m.abs() <= spec.spacing_m);
        assert!(f.fresnel_intensity_peak_x_m.abs() <= spec.spacing_m);
        assert_eq!(f.rsd_kernel_wdf.values.dim().0, 2 * spec.samples - 1);
        let d = f.rsd_vs_fresnel_intensity_rel_difference.unwrap();
        assert!(d > 1e-3 && d < 0.5, "{d}");
    }
}
