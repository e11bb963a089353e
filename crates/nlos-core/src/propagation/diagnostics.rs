//! Sampling diagnostics of a plan: per-axis local kernel frequency against Nyquist, the exact
//! fraction of aliased kernel samples, the band limits of the transfer-function methods and the
//! fraction of the padded spectrum they keep, and the warnings drawn from them.

use std::fmt;

use crate::propagation::kernel::{Kernel, KernelKind};
use crate::propagation::plan::{Axis, NEAR_FIELD_SPACINGS, PropagationMethod, Sampling};

/// Sampling diagnostics of one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisDiagnostics {
    /// `"x"` or `"y"`.
    pub axis: &'static str,
    /// Sample spacing Δ (m).
    pub spacing_m: f64,
    /// Sampling Nyquist frequency `1/(2Δ)` (cycles/m).
    pub nyquist_cycles_per_m: f64,
    /// Largest kernel offset along the axis `max |x_n − x_m|` (m).
    pub max_offset_m: f64,
    /// Largest local frequency of the kernel's phase along this axis over the offsets used
    /// (cycles/m).
    pub max_local_frequency_cycles_per_m: f64,
    /// Offset (m) beyond which point samples alias along this axis; `None`: never.
    pub alias_offset_m: Option<f64>,
    /// Padded FFT length along this axis (1 for the direct method).
    pub padded_len: usize,
    /// Band limit of the transfer function along this axis (cycles/m), spectral methods only.
    pub band_limit_cycles_per_m: Option<f64>,
}

impl AxisDiagnostics {
    /// Largest local kernel frequency over Nyquist; above 1 the point samples alias.
    pub fn local_frequency_ratio(&self) -> f64 {
        self.max_local_frequency_cycles_per_m / self.nyquist_cycles_per_m
    }
}

/// A sampling problem the plan found.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// Point samples of the kernel alias (local frequency above Nyquist).
    UnderSampled {
        /// Axis (`x` or `y`).
        axis: &'static str,
        /// Offset beyond which samples alias (m).
        alias_offset_m: f64,
        /// Largest offset used (m).
        max_offset_m: f64,
        /// Largest local frequency over Nyquist.
        ratio: f64,
        /// Fraction of all kernel samples that alias.
        aliased_fraction: f64,
    },
    /// The Fresnel kernel's phase differs from the RSD kernel's by more than 1 rad at the largest
    /// offset used.
    FresnelValidity {
        /// The bound `kρ⁴/(8z³)` (rad).
        phase_error_bound_rad: f64,
    },
    /// Point samples in the near field, where `1/r` is sharply peaked.
    NearFieldPointSamples {
        /// `z / Δ`.
        z_over_spacing: f64,
    },
    /// The angular spectrum's band limit assumes overlapping windows; the output window is offset.
    OffsetAsmWindow {
        /// Offset of the output window's centre from the input's (m), largest axis.
        offset_m: f64,
    },
    /// The plan's predicted error exceeds the tolerance.
    PredictedError {
        /// The predicted relative L2 error.
        predicted: f64,
        /// The tolerance.
        tolerance: f64,
        /// The reference (`cells` or `samples`).
        reference: &'static str,
    },
}

impl Warning {
    /// True for the under-sampling warning.
    pub fn is_under_sampling(&self) -> bool {
        matches!(self, Self::UnderSampled { .. })
    }

    /// True for the warnings that `strict` turns into errors: under-sampling, and a predicted
    /// error above the tolerance.
    pub fn is_refused_by_strict(&self) -> bool {
        matches!(
            self,
            Self::UnderSampled { .. } | Self::PredictedError { .. }
        )
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnderSampled {
                axis,
                alias_offset_m,
                max_offset_m,
                ratio,
                aliased_fraction,
            } => write!(
                f,
                "kernel under-sampled along {axis}: local frequency up to {ratio:.3}x Nyquist; \
                 samples alias beyond |{axis}| = {alias_offset_m:.6e} m (offsets reach \
                 {max_offset_m:.6e} m; {:.2}% of kernel samples alias); reduce the spacing, \
                 or use --method asm",
                100.0 * aliased_fraction
            ),
            Self::FresnelValidity {
                phase_error_bound_rad,
            } => write!(
                f,
                "Fresnel approximation: phase error bound k rho^4/(8 z^3) = \
                 {phase_error_bound_rad:.3e} rad at the largest offset (> 1 rad)"
            ),
            Self::NearFieldPointSamples { z_over_spacing } => write!(
                f,
                "near field (z = {z_over_spacing:.3} spacings) with point kernel samples: \
                 expect large errors; use cell sampling"
            ),
            Self::OffsetAsmWindow { offset_m } => write!(
                f,
                "angular spectrum with an output window offset by {offset_m:.6e} m: its band \
                 limit assumes overlapping windows; prefer --method fft"
            ),
            Self::PredictedError {
                predicted,
                tolerance,
                reference,
            } => write!(
                f,
                "predicted relative error {predicted:.2e} (against the {reference} reference) \
                 exceeds the tolerance {tolerance:.1e}; a cheaper plan may not be accurate here \
                 (see --explain)"
            ),
        }
    }
}

/// Everything the planner measured about the sampling.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// Per axis, in array order (`[x]` in 1D, `[y, x]` in 2D).
    pub axes: Vec<AxisDiagnostics>,
    /// Fraction of kernel samples whose local frequency exceeds Nyquist on some axis.
    pub aliased_fraction: f64,
    /// The Fresnel phase-error bound `kρ⁴_max/(8z³)` (rad) over the offsets used.
    pub fresnel_phase_error_bound_rad: f64,
    /// `z / Δ` (largest spacing).
    pub z_over_spacing: f64,
    /// Fraction of the padded frequency grid inside the band limit (spectral methods).
    pub band_kept_fraction: Option<f64>,
    /// Problems found.
    pub warnings: Vec<Warning>,
}

/// What the planner measures of the kernel and the windows before it chooses the method.
pub(super) struct Measured {
    /// `z / Δ` (largest spacing).
    pub(super) z_over_spacing: f64,
    /// Fraction of point kernel samples that alias on some axis.
    pub(super) aliased_fraction: f64,
    /// Offset of the output window's centre from the input's (m), largest axis.
    pub(super) offset_m: f64,
    /// Whether the output window overlaps the input window on every axis.
    pub(super) windows_overlap: bool,
}

impl Measured {
    pub(super) fn new(kernel: &Kernel, axes: &[Axis]) -> Self {
        let max_spacing = axes
            .iter()
            .map(|a| a.input.spacing())
            .fold(0.0_f64, f64::max);
        let mut offset_m = 0.0_f64;
        for a in axes {
            offset_m = offset_m.max((a.output.center() - a.input.center()).abs());
        }
        let windows_overlap = axes.iter().all(|a| {
            let half = 0.5 * (a.input.extent() + a.output.extent());
            (a.output.center() - a.input.center()).abs() < half
        });
        Self {
            z_over_spacing: kernel.z() / max_spacing,
            aliased_fraction: aliased_fraction(kernel, axes),
            offset_m,
            windows_overlap,
        }
    }
}

/// The diagnostics of a plan whose method, sampling and padding are resolved: per axis, then
/// the warnings (aliased point samples, Fresnel validity, near-field point samples, offset
/// angular-spectrum windows) and the band kept by the spectral methods.
pub(super) fn diagnose(
    kernel: &Kernel,
    axes: &[Axis],
    method: PropagationMethod,
    sampling: Sampling,
    measured: &Measured,
) -> Diagnostics {
    let names: &[&'static str] = if axes.len() == 1 { &["x"] } else { &["y", "x"] };
    let axis_aliases = axis_aliases(kernel, axes);
    let aliased_fraction = measured.aliased_fraction;
    let z_over_spacing = measured.z_over_spacing;
    let mut warnings = Vec::new();
    let mut diag_axes = Vec::new();
    let mut rho2 = 0.0;
    for (i, a) in axes.iter().enumerate() {
        let max_off = a.max_offset();
        rho2 += max_off * max_off;
        let ad = axis_diagnostics(kernel, axes, i, names[i], method);
        // Cell integrals are exact however fast the kernel oscillates: only point samples alias.
        if method.samples_kernel()
            && sampling == Sampling::Point
            && ad.local_frequency_ratio() > 1.0
            && axis_aliases[i]
        {
            warnings.push(Warning::UnderSampled {
                axis: names[i],
                alias_offset_m: ad.alias_offset_m.unwrap_or(f64::INFINITY),
                max_offset_m: max_off,
                ratio: ad.local_frequency_ratio(),
                aliased_fraction,
            });
        }
        diag_axes.push(ad);
    }
    let fresnel_bound = kernel.fresnel_phase_error_bound(rho2.sqrt());
    if kernel.kind() == KernelKind::Fresnel && fresnel_bound > 1.0 {
        warnings.push(Warning::FresnelValidity {
            phase_error_bound_rad: fresnel_bound,
        });
    }
    if method.samples_kernel()
        && sampling == Sampling::Point
        && z_over_spacing < NEAR_FIELD_SPACINGS
    {
        warnings.push(Warning::NearFieldPointSamples { z_over_spacing });
    }
    if !method.samples_kernel() && !measured.windows_overlap {
        warnings.push(Warning::OffsetAsmWindow {
            offset_m: measured.offset_m,
        });
    }
    let band_kept_fraction = (!method.samples_kernel()).then(|| band_kept_fraction(kernel, axes));
    Diagnostics {
        axes: diag_axes,
        aliased_fraction: if method.samples_kernel() {
            aliased_fraction
        } else {
            0.0
        },
        fresnel_phase_error_bound_rad: fresnel_bound,
        z_over_spacing,
        band_kept_fraction,
        warnings,
    }
}

/// The diagnostics of axis `i` (named `name`) of a padded plan.
fn axis_diagnostics(
    kernel: &Kernel,
    axes: &[Axis],
    i: usize,
    name: &'static str,
    method: PropagationMethod,
) -> AxisDiagnostics {
    let a = &axes[i];
    let d = a.input.spacing();
    let max_off = a.max_offset();
    // Largest along-axis local frequency: at this axis' largest offset, others at their
    // smallest.
    let min_other: f64 = axes
        .iter()
        .enumerate()
        .filter(|(j, _)| *j != i)
        .map(|(_, b)| {
            let o = b.kernel_offsets();
            o.iter().fold(f64::INFINITY, |m, v| m.min(v.abs()))
        })
        .sum();
    let rho = (max_off * max_off + min_other * min_other).sqrt();
    AxisDiagnostics {
        axis: name,
        spacing_m: d,
        nyquist_cycles_per_m: 0.5 / d,
        max_offset_m: max_off,
        max_local_frequency_cycles_per_m: kernel.local_frequency(max_off, rho),
        alias_offset_m: kernel.alias_offset(d),
        padded_len: a.padded,
        band_limit_cycles_per_m: (!method.samples_kernel()).then(|| band_limit(kernel, a)),
    }
}

/// `|u|` beyond which point samples alias along an axis of spacing `d`, when the offset along the
/// other axis is `v` (local frequency `|u|/(λ√(u²+v²+z²))` for RSD/RS-I, `|u|/(λz)` for Fresnel,
/// against `1/(2d)`); `None`: never.
fn alias_threshold(kernel: &Kernel, d: f64, v: f64) -> Option<f64> {
    let s = kernel.wavelength() / (2.0 * d);
    let z = kernel.z();
    match kernel.kind() {
        KernelKind::Fresnel => Some(s * z),
        KernelKind::Rsd | KernelKind::Rs1 => {
            (s < 1.0).then(|| s * (v * v + z * z).sqrt() / (1.0 - s * s).sqrt())
        }
    }
}

/// Per axis, whether any kernel offset aliases along it (at the other offsets' smallest).
fn axis_aliases(kernel: &Kernel, axes: &[Axis]) -> Vec<bool> {
    axes.iter()
        .map(|a| match alias_threshold(kernel, a.input.spacing(), 0.0) {
            Some(t) => a.max_offset() > t * (1.0 + 1e-12),
            None => false,
        })
        .collect()
}

/// The fraction of point kernel samples that alias on some axis, whatever the plan's method.
pub(super) fn point_aliased_fraction(kernel: &Kernel, axes: &[Axis]) -> f64 {
    aliased_fraction(kernel, axes)
}

/// Exact fraction of kernel samples whose local frequency exceeds Nyquist along at least one
/// axis, counted per row with sorted offsets (`O(L log L)`).
fn aliased_fraction(kernel: &Kernel, axes: &[Axis]) -> f64 {
    let sorted_abs = |a: &Axis| {
        let mut v: Vec<f64> = a.kernel_offsets().iter().map(|o| o.abs()).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    // Number of entries of the sorted |offsets| strictly above / below a threshold.
    let above = |v: &[f64], t: f64| v.len() - v.partition_point(|&x| x <= t * (1.0 + 1e-12));
    let below = |v: &[f64], t: f64| v.partition_point(|&x| x < t);
    if axes.len() == 1 {
        let a = &axes[0];
        let au = sorted_abs(a);
        return alias_threshold(kernel, a.input.spacing(), 0.0)
            .map_or(0.0, |t| above(&au, t) as f64 / au.len() as f64);
    }
    let (ay, ax) = (&axes[0], &axes[1]);
    let au = sorted_abs(ax);
    let (dx, dy) = (ax.input.spacing(), ay.input.spacing());
    let z = kernel.z();
    let sy = kernel.wavelength() / (2.0 * dy);
    let mut count = 0usize;
    for v in ay.kernel_offsets() {
        // Along x: |u| > T_x(v).
        let tx = alias_threshold(kernel, dx, v);
        let n_x = tx.map_or(0, |t| above(&au, t));
        // Along y at this v, as a condition on u: |v| > T_y(u).
        let n_y_all = match kernel.kind() {
            KernelKind::Fresnel if v.abs() > sy * z * (1.0 + 1e-12) => au.len(),
            KernelKind::Fresnel => 0,
            // |v| > s√(u²+z²)/√(1−s²)  ⇔  u² < v²(1−s²)/s² − z²
            KernelKind::Rsd | KernelKind::Rs1 if sy < 1.0 => {
                let w = v * v * (1.0 - sy * sy) / (sy * sy) - z * z;
                if w > 0.0 { below(&au, w.sqrt()) } else { 0 }
            }
            _ => 0,
        };
        let both = match (kernel.kind(), tx) {
            (KernelKind::Fresnel, Some(_)) if n_y_all == au.len() => n_x,
            (KernelKind::Fresnel, _) => 0,
            // Entries with T_x < |u| < √w: the y set is the n_y_all smallest |u|.
            (_, Some(t)) => n_y_all.saturating_sub(au.partition_point(|&x| x <= t * (1.0 + 1e-12))),
            _ => 0,
        };
        count += n_x + n_y_all - both;
    }
    count as f64 / (au.len() * ay.kernel_offsets().len()) as f64
}

/// Band limit (cycles/m) of the transfer function along one axis on its padded grid.
pub(super) fn band_limit(kernel: &Kernel, a: &Axis) -> f64 {
    let d = a.input.spacing();
    let width = a.padded as f64 * d;
    let lam = kernel.wavelength();
    match kernel.kind() {
        // Sampling of the transfer-function chirp: |λ z ν| ≤ P Δ / 2.
        KernelKind::Fresnel => width / (2.0 * lam * kernel.z()),
        // Matsushima & Shimobaba 2009: 1 / (λ √((2 Δν z)² + 1)), Δν = 1/(PΔ).
        KernelKind::Rsd | KernelKind::Rs1 => {
            let dnu = 1.0 / width;
            1.0 / (lam * ((2.0 * dnu * kernel.z()).powi(2) + 1.0).sqrt())
        }
    }
}

/// Frequency of bin `p` of a length-`n` DFT with spacing `d` (cycles/m), as numpy's fftfreq.
pub(super) fn fftfreq(p: usize, n: usize, d: f64) -> f64 {
    let p = p as f64;
    let nf = n as f64;
    if p < (nf / 2.0).ceil() {
        p / (nf * d)
    } else {
        (p - nf) / (nf * d)
    }
}

/// Whether a frequency is inside the band limits.
pub(super) fn in_band(kind: KernelKind, nus: &[f64], limits: &[f64]) -> bool {
    match kind {
        // Elliptic for RSD keeps clear of the 1/q singularity at the evanescent cutoff.
        KernelKind::Rsd => {
            nus.iter()
                .zip(limits)
                .map(|(n, l)| (n / l) * (n / l))
                .sum::<f64>()
                < 1.0
        }
        _ => nus.iter().zip(limits).all(|(n, l)| n.abs() < *l),
    }
}

/// Fraction of the padded frequency grid inside the band limit, counted per row with sorted
/// frequencies (`O(P log P)`); agrees with [`in_band`] bin by bin.
fn band_kept_fraction(kernel: &Kernel, axes: &[Axis]) -> f64 {
    let limits: Vec<f64> = axes.iter().map(|a| band_limit(kernel, a)).collect();
    let sorted_ratios = |a: &Axis, l: f64| {
        let mut v: Vec<f64> = (0..a.padded)
            .map(|p| (fftfreq(p, a.padded, a.input.spacing()) / l).abs())
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let below = |v: &[f64], t: f64| v.partition_point(|&x| x < t);
    if axes.len() == 1 {
        let r = sorted_ratios(&axes[0], limits[0]);
        let kept = match kernel.kind() {
            KernelKind::Rsd => r.partition_point(|&x| x * x < 1.0),
            _ => below(&r, 1.0),
        };
        return kept as f64 / r.len() as f64;
    }
    let (ry, rx) = (
        sorted_ratios(&axes[0], limits[0]),
        sorted_ratios(&axes[1], limits[1]),
    );
    let kept: usize = match kernel.kind() {
        KernelKind::Rsd => ry
            .iter()
            .map(|&y| {
                let rest = 1.0 - y * y;
                if rest > 0.0 {
                    rx.partition_point(|&x| x * x < rest)
                } else {
                    0
                }
            })
            .sum(),
        _ => below(&ry, 1.0) * below(&rx, 1.0),
    };
    kept as f64 / (rx.len() * ry.len()) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagation::grid::{Grid1, Grid2};
    use crate::propagation::kernel::Direction;
    use crate::propagation::plan::{Plan, PropagationOptions};

    /// Brute force: every kernel sample's local frequency along x and y against Nyquist.
    fn brute_aliased_fraction(plan: &Plan) -> f64 {
        let k = plan.kernel;
        let (ay, ax) = (plan.axes[0], plan.axes[1]);
        let (ny, nx) = (0.5 / ay.input.spacing(), 0.5 / ax.input.spacing());
        let (oy, ox) = (ay.kernel_offsets(), ax.kernel_offsets());
        let mut c = 0usize;
        for &v in &oy {
            for &u in &ox {
                let rho = (u * u + v * v).sqrt();
                let fx = k.local_frequency(u, rho) > nx * (1.0 + 1e-12);
                let fy = k.local_frequency(v, rho) > ny * (1.0 + 1e-12);
                c += usize::from(fx || fy);
            }
        }
        c as f64 / (ox.len() * oy.len()) as f64
    }

    #[test]
    fn aliased_fraction_is_exact() {
        for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
            for (nx, ny, dx, dy, z, c) in [
                (64, 48, 2.0, 1.5, 10.0, 0.0),
                (33, 65, 0.8, 3.0, 4.0, 7.3),
                (20, 20, 0.4, 0.45, 30.0, 0.0),
                (50, 40, 5.0, 0.3, 100.0, -40.0),
            ] {
                let gin = Grid2::new(
                    Grid1::centered(nx, dx).unwrap(),
                    Grid1::centered(ny, dy).unwrap(),
                );
                let gout = Grid2::new(gin.x.window(nx / 2, c).unwrap(), gin.y);
                let k = Kernel::new(kind, 1.0, z, Direction::Forward).unwrap();
                let opts = PropagationOptions::default().with_method(PropagationMethod::Fft);
                let plan = Plan::new_2d(gin, gout, k, opts).unwrap();
                let (got, want) = (
                    plan.diagnostics().aliased_fraction,
                    brute_aliased_fraction(&plan),
                );
                assert!(
                    (got - want).abs() < 1e-12,
                    "{kind:?} {nx}x{ny} dx={dx} dy={dy} z={z}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn band_kept_fraction_counts_the_bins_in_band() {
        for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
            for (n, d, z) in [(40, 0.3, 5.0), (33, 0.7, 50.0), (16, 0.25, 0.5)] {
                let g = Grid2::new(
                    Grid1::centered(n, d).unwrap(),
                    Grid1::centered(n + 7, d * 1.3).unwrap(),
                );
                let k = Kernel::new(kind, 1.0, z, Direction::Forward).unwrap();
                let method = if kind == KernelKind::Fresnel {
                    PropagationMethod::FresnelTf
                } else {
                    PropagationMethod::Asm
                };
                let opts = PropagationOptions::default().with_method(method);
                let plan = Plan::new_2d(g, g, k, opts).unwrap();
                let limits: Vec<f64> = plan.axes.iter().map(|a| band_limit(&k, a)).collect();
                let (ay, ax) = (plan.axes[0], plan.axes[1]);
                let mut kept = 0;
                for iy in 0..ay.padded {
                    for jx in 0..ax.padded {
                        let nus = [
                            fftfreq(iy, ay.padded, ay.input.spacing()),
                            fftfreq(jx, ax.padded, ax.input.spacing()),
                        ];
                        kept += usize::from(in_band(kind, &nus, &limits));
                    }
                }
                let want = kept as f64 / (ay.padded * ax.padded) as f64;
                let got = plan.diagnostics().band_kept_fraction.unwrap();
                assert!(
                    (got - want).abs() < 1e-12,
                    "{kind:?} n={n}: {got} vs {want}"
                );
            }
        }
    }
}
