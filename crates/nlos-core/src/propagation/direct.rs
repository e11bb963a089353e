//! The direct method: the kernel-table sum `f_o(x_n) = Δ^d Σ_m f_i(x_m) h(x_n − x_m)` in f64
//! with compensated (Neumaier) accumulation — the reference, `O(N_out·N_in)`.

use ndarray::{Array2, ArrayView2};
use num_complex::{Complex, Complex64};
use rayon::prelude::*;

use crate::math::precision::Real;

/// Neumaier-compensated complex accumulator.
#[derive(Clone, Copy, Default)]
struct Compensated {
    sum: Complex64,
    comp: Complex64,
}

impl Compensated {
    #[inline]
    fn add(&mut self, v: Complex64) {
        self.sum.re = neumaier(self.sum.re, v.re, &mut self.comp.re);
        self.sum.im = neumaier(self.sum.im, v.im, &mut self.comp.im);
    }

    #[inline]
    fn value(&self) -> Complex64 {
        self.sum + self.comp
    }
}

#[inline]
fn neumaier(sum: f64, v: f64, comp: &mut f64) -> f64 {
    let t = sum + v;
    if sum.abs() >= v.abs() {
        *comp += (sum - t) + v;
    } else {
        *comp += (v - t) + sum;
    }
    t
}

/// The reference: `out[n] = Σ_m f[m] table[n − m + N_in − 1]`, compensated, in f64.
pub(super) fn direct<T: Real>(
    table: &Array2<Complex64>,
    input: ArrayView2<Complex<T>>,
    noy: usize,
    nox: usize,
) -> Array2<Complex<T>> {
    let (niy, nix) = input.dim();
    let f: Array2<Complex64> = input.mapv(T::to_c64);
    let mut out = Array2::<Complex<T>>::zeros((noy, nox));
    out.axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each(|(ny, mut row)| {
            for (nx, o) in row.iter_mut().enumerate() {
                let mut acc = Compensated::default();
                for my in 0..niy {
                    let ty = ny + niy - 1 - my;
                    let trow = table.row(ty);
                    let frow = f.row(my);
                    for mx in 0..nix {
                        acc.add(frow[mx] * trow[nx + nix - 1 - mx]);
                    }
                }
                *o = T::from_c64(acc.value());
            }
        });
    out
}
