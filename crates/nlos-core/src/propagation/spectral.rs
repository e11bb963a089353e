//! The transfer-function methods, ASM (band-limited angular spectrum, Matsushima & Shimobaba
//! 2009) and the Fresnel transfer function: the kernel's analytic transfer function on the
//! padded frequency grid, cut at its band limit, with the sub-sample window shifts. The
//! convolution itself is [`super::convolution::Spectral`]'s.

use num_complex::Complex64;
use rayon::prelude::*;

use crate::math::precision::Real;
use crate::propagation::convolution::Spec;
use crate::propagation::diagnostics::{band_limit, fftfreq, in_band};
use crate::propagation::plan::{Axis, Plan};

/// The transfer function of `plan`'s kernel times `norm` ([`Spec`]) on the padded grid of the
/// axes `ay`, `ax` (array order). Evaluated in f64, then cast to `T`. It depends on `|νx|`,
/// `|νy|` only, so without sub-sample window shifts it is even and only the bins `0..=p/2`
/// of each axis are stored.
pub(super) fn transfer_spectrum<T: Real>(plan: &Plan, ay: Axis, ax: Axis, norm: f64) -> Spec<T> {
    let (py, px) = (ay.padded, ax.padded);
    let c64 = crate::math::buffers::caches_f64();
    let k = plan.kernel;
    let limits: Vec<f64> = if plan.axes.len() == 1 {
        vec![band_limit(&k, &ax)]
    } else {
        vec![band_limit(&k, &ay), band_limit(&k, &ax)]
    };
    let (siy, fy) = ay.sample_shift();
    let (six, fxs) = ax.sample_shift();
    let (dy, dx) = (ay.input.spacing(), ax.input.spacing());
    let two_d = plan.axes.len() == 2;
    // H depends on |νx|, |νy| only: evaluate bins 0..=P/2 (the rest mirror p ↦ P − p).
    let (hx, hy) = (px / 2 + 1, py / 2 + 1);
    let mut half = c64.take(hx * hy); // fully overwritten below
    let nuys: Vec<f64> = (0..hy).map(|iy| fftfreq(iy, py, dy)).collect();
    half.par_chunks_mut(hy).enumerate().for_each(|(jx, col)| {
        let nux = fftfreq(jx, px, dx);
        if two_d {
            // A column at a time (Kernel::transfer2_col, bit for bit transfer2).
            let keep: Vec<bool> = nuys
                .iter()
                .map(|&nuy| in_band(k.kind(), &[nuy, nux], &limits))
                .collect();
            k.transfer2_col(nux, &nuys, &keep, norm, col);
            return;
        }
        // 1D: a single bin per column.
        let v = if in_band(k.kind(), &[nux], &limits) {
            k.transfer1(nux) * norm
        } else {
            Complex64::new(0.0, 0.0)
        };
        col.fill(v);
    });
    let start = (
        siy.rem_euclid(py as i64) as usize,
        six.rem_euclid(px as i64) as usize,
    );
    if fxs == 0.0 && fy == 0.0 {
        return Spec {
            values: T::vec_from_c64(half),
            even: true,
            start,
        };
    }
    // Every bin, then the sub-sample window shifts e^{j2πνδ} (separable).
    let mut spec64 = c64.take(px * py); // fully overwritten below
    spec64.par_chunks_mut(py).enumerate().for_each(|(jx, col)| {
        let src = &half[jx.min(px - jx) * hy..][..hy];
        for (iy, v) in col.iter_mut().enumerate() {
            *v = src[iy.min(py - iy)];
        }
    });
    c64.give(half);
    {
        let sy: Vec<Complex64> = (0..py)
            .map(|iy| crate::propagation::kernel::cis_turns(fftfreq(iy, py, dy) * fy * dy))
            .collect();
        spec64.par_chunks_mut(py).enumerate().for_each(|(jx, col)| {
            let sx = crate::propagation::kernel::cis_turns(fftfreq(jx, px, dx) * fxs * dx);
            for (v, &sy) in col.iter_mut().zip(&sy) {
                *v *= sx * sy;
            }
        });
    }
    Spec {
        values: T::vec_from_c64(spec64),
        even: false,
        start,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagation::convolution::kernel_spectrum;
    use crate::propagation::grid::{Grid1, Grid2};
    use crate::propagation::kernel::{Direction, Kernel, KernelKind, cis_turns};
    use crate::propagation::plan::{PropagationMethod, PropagationOptions};

    /// The ASM and Fresnel-TF spectra (stored folded, a quarter of the bins, when the window
    /// has no sub-sample shift) equal the transfer function evaluated at every bin of the
    /// padded grid and cut at the band limit, times `e^{j2πν·δ}` for a sub-sample shift `δ`:
    /// same grids of odd and even sizes, a window shifted by whole samples, and by a fraction
    /// of one on either axis.
    #[test]
    fn transfer_spectrum_equals_the_transfer_function_at_every_bin() {
        let d = 0.4;
        let g = |n: usize| Grid1::centered(n, d).unwrap();
        let cases = [
            (Grid2::new(g(6), g(8)), Grid2::new(g(6), g(8))),
            (Grid2::new(g(5), g(7)), Grid2::new(g(5), g(7))),
            (
                Grid2::new(g(6), g(5)),
                Grid2::new(g(4), Grid1::new(5, d, 2.0 * d).unwrap()),
            ),
            (
                Grid2::new(g(5), g(6)),
                Grid2::new(Grid1::new(5, d, 0.3 * d).unwrap(), g(6)),
            ),
            (
                Grid2::new(g(5), g(6)),
                Grid2::new(g(5), Grid1::new(6, d, -0.45 * d).unwrap()),
            ),
        ];
        for (input, output) in cases {
            for (method, kind) in [
                (PropagationMethod::Asm, KernelKind::Rsd),
                (PropagationMethod::Asm, KernelKind::Rs1),
                (PropagationMethod::FresnelTf, KernelKind::Fresnel),
            ] {
                let k = Kernel::new(kind, 1.0, 3.0, Direction::Forward).unwrap();
                let opts = PropagationOptions::default().with_method(method);
                let plan = Plan::new_2d(input, output, k, opts).unwrap();
                let got = kernel_spectrum(&plan).unwrap();
                let (ay, ax) = (plan.axes[0], plan.axes[1]);
                let (py, px) = (ay.padded, ax.padded);
                assert_eq!(got.padded, (py, px));
                let limits = [band_limit(&k, &ay), band_limit(&k, &ax)];
                let (siy, fy) = ay.sample_shift();
                let (six, fx) = ax.sample_shift();
                assert_eq!(
                    got.start,
                    (
                        siy.rem_euclid(py as i64) as usize,
                        six.rem_euclid(px as i64) as usize
                    )
                );
                let (dy, dx) = (ay.input.spacing(), ax.input.spacing());
                let norm = 1.0 / (py * px) as f64;
                let mut err = 0.0f64;
                let mut scale = 0.0f64;
                for iy in 0..py {
                    for jx in 0..px {
                        let (nuy, nux) = (fftfreq(iy, py, dy), fftfreq(jx, px, dx));
                        let want = if in_band(kind, &[nuy, nux], &limits) {
                            k.transfer2(nux, nuy)
                                * norm
                                * cis_turns(nux * fx * dx)
                                * cis_turns(nuy * fy * dy)
                        } else {
                            Complex64::new(0.0, 0.0)
                        };
                        err = err.max((got.values[iy * px + jx] - want).norm());
                        scale = scale.max(want.norm());
                    }
                }
                assert!(scale > 0.0);
                assert!(
                    err <= 1e-14 * scale,
                    "{method:?} {kind:?} {py}×{px}: {err:e} of {scale:e}"
                );
            }
        }
    }
}
