//! The transfer-function methods, ASM (band-limited angular spectrum, Matsushima & Shimobaba
//! 2009) and the Fresnel transfer function: the kernel's analytic transfer function on the
//! padded frequency grid, cut at its band limit, with the sub-sample window shifts. The
//! convolution itself is [`super::convolution::Spectral`]'s.

use num_complex::{Complex, Complex64};
use rayon::prelude::*;

use crate::math::precision::Real;
use crate::propagation::diagnostics::{band_limit, fftfreq, in_band};
use crate::propagation::plan::{Axis, Plan};

/// The transfer function of `plan`'s kernel times `norm`, transposed layout `[jx * py + iy]`,
/// on the padded grid of the axes `ay`, `ax` (array order), and the output window's start
/// `(start_y, start_x)` in the periodic result. Evaluated in f64, then cast to `T`.
pub(super) fn transfer_spectrum<T: Real>(
    plan: &Plan,
    ay: Axis,
    ax: Axis,
    norm: f64,
) -> (Vec<Complex<T>>, usize, usize) {
    let (py, px) = (ay.padded, ax.padded);
    let c64 = crate::math::buffers::caches_f64();
    let mut spec64 = c64.take(px * py); // fully overwritten below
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
    // H depends on |νx|, |νy| only: evaluate bins 0..=P/2 and mirror p ↦ P − p.
    let (hx, hy) = (px / 2 + 1, py / 2 + 1);
    let nuys: Vec<f64> = (0..hy.min(py)).map(|iy| fftfreq(iy, py, dy)).collect();
    spec64
        .par_chunks_mut(py)
        .take(hx)
        .enumerate()
        .for_each(|(jx, col)| {
            let nux = fftfreq(jx, px, dx);
            if two_d {
                // A column at a time (Kernel::transfer2_col, bit for bit transfer2).
                let keep: Vec<bool> = nuys
                    .iter()
                    .map(|&nuy| in_band(k.kind(), &[nuy, nux], &limits))
                    .collect();
                k.transfer2_col(nux, &nuys, &keep, norm, &mut col[..nuys.len()]);
                for iy in hy..py {
                    col[iy] = col[py - iy];
                }
                return;
            }
            for (iy, v) in col[..hy.min(py)].iter_mut().enumerate() {
                let nuy = fftfreq(iy, py, dy);
                let (inside, h) = if two_d {
                    let inside = in_band(k.kind(), &[nuy, nux], &limits);
                    (
                        inside,
                        if inside {
                            k.transfer2(nux, nuy)
                        } else {
                            Complex64::default()
                        },
                    )
                } else {
                    let inside = in_band(k.kind(), &[nux], &limits);
                    (
                        inside,
                        if inside {
                            k.transfer1(nux)
                        } else {
                            Complex64::default()
                        },
                    )
                };
                *v = if inside {
                    h * norm
                } else {
                    Complex64::new(0.0, 0.0)
                };
            }
            for iy in hy..py {
                col[iy] = col[py - iy];
            }
        });
    let (left, right) = spec64.split_at_mut(hx.min(px) * py);
    right.par_chunks_mut(py).enumerate().for_each(|(i, col)| {
        let src = px - (hx + i);
        col.copy_from_slice(&left[src * py..(src + 1) * py]);
    });
    // Sub-sample window shifts e^{j2πνδ} (separable).
    if fxs != 0.0 || fy != 0.0 {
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
    (
        T::vec_from_c64(spec64),
        siy.rem_euclid(py as i64) as usize,
        six.rem_euclid(px as i64) as usize,
    )
}
