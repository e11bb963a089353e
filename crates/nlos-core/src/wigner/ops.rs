//! WDF-domain operators (docs/equations.md §2.8; paper Eqs. 8, 9, 17) on discrete 1D WDFs
//! ([`Wdf`], x in metres, ν in cycles per metre):
//!
//! - [`fresnel_shear`] (Eq. 9): Fresnel propagation over `z` is the shear
//!   `W_o(x, ν) = W_i(x − λzν, ν)`;
//! - [`convolve_x`] (Eq. 8): `f_o = f_i ⊛ h` gives `W_o(x, ν) = ∫ W_h(x − x', ν) W_i(x', ν) dx'`,
//!   a convolution along x at each ν; [`rsd_propagate_wdf`] applies it with the sampled RSD kernel;
//! - [`multiply_aperture`] (Eq. 17): `f_o = T·f_i` gives
//!   `W_o(x, ν) = ∫ W_T(x, ν − ν') W_i(x, ν') dν'`, a convolution along ν at each x.
//!
//! The intensity of the output field is the ν-marginal of the output WDF (paper Eq. 10,
//! [`Wdf::nu_marginal`]).
//!
//! All three are the continuous identities applied to the samples; how exactly they hold for the
//! discrete WDF of [`crate::wigner::wdf1d::wdf`] is stated at each function.

use std::f64::consts::TAU;

use ndarray::{Array2, ArrayView1};
use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::FftDirection;

use crate::error::{NlosError, Result, positive_finite};
use crate::math::buffers::caches_f64;
use crate::propagation::fast_len;
use crate::propagation::grid::Grid1;
use crate::propagation::kernel::{Direction, Kernel, KernelKind};
use crate::wigner::wdf1d::{Wdf, WdfOptions, wdf};

/// Relative tolerance within which two WDF axes (spacings, first ν) count as equal.
pub const AXIS_REL_TOL: f64 = 1e-12;

/// What the Fresnel shear moved out of the x window (see [`fresnel_shear_report`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShearReport {
    /// Signed energy that left the window, as a fraction of the input's energy
    /// `Σ W Δx Δν` (the WDF's integral is `∫|f|² dx`); 0 when everything stays inside.
    pub escaped_energy_fraction: f64,
    /// `Σ|W|` that left the window, as a fraction of the input's `Σ|W|` (insensitive to the
    /// cancellation of the signed sum; the better "did anything leave" indicator).
    pub escaped_abs_fraction: f64,
    /// Largest shift `|λzν|` over the ν axis (m).
    pub max_shift_m: f64,
    /// Padded column length of the shift FFTs (samples).
    pub padded_len: usize,
}

fn check_values(what: &'static str, w: &Wdf) -> Result<()> {
    let (nx, nn) = w.values.dim();
    if nx == 0 || nn == 0 {
        return Err(NlosError::Empty { what });
    }
    if let Some(((i, q), v)) = w.values.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(NlosError::NonFinite {
            what,
            value: format!("{v}"),
            index: vec![i, q],
        });
    }
    positive_finite("WDF x spacing (m)", w.dx_m)?;
    positive_finite("WDF ν spacing (cycles/m)", w.dnu_cycles_per_m)?;
    Ok(())
}

fn same(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= AXIS_REL_TOL * scale.abs()
}

fn check_nu_axes(what: &'static str, a: &Wdf, b: &Wdf) -> Result<()> {
    if a.values.ncols() != b.values.ncols() {
        return Err(NlosError::ShapeMismatch {
            what,
            expected: vec![a.values.nrows(), a.values.ncols()],
            got: vec![b.values.nrows(), b.values.ncols()],
        });
    }
    if !same(a.dnu_cycles_per_m, b.dnu_cycles_per_m, a.dnu_cycles_per_m) {
        return Err(NlosError::InvalidParameter {
            name: "ν spacing of the second WDF (cycles/m)",
            value: format!("{}", b.dnu_cycles_per_m),
            range: "equal to the first WDF's ν spacing (relative 1e-12)",
        });
    }
    if !same(a.nu0_cycles_per_m, b.nu0_cycles_per_m, a.dnu_cycles_per_m) {
        return Err(NlosError::InvalidParameter {
            name: "first ν of the second WDF (cycles/m)",
            value: format!("{}", b.nu0_cycles_per_m),
            range: "equal to the first WDF's first ν (within 1e-12 of a ν spacing)",
        });
    }
    Ok(())
}

fn check_dx(a: &Wdf, b: &Wdf) -> Result<()> {
    if !same(a.dx_m, b.dx_m, a.dx_m) {
        return Err(NlosError::InvalidParameter {
            name: "x spacing of the second WDF (m)",
            value: format!("{}", b.dx_m),
            range: "equal to the first WDF's x spacing (relative 1e-12)",
        });
    }
    Ok(())
}

/// Columns of a `(n_x, n_nu)` array, each as a contiguous vector.
fn columns(values: &Array2<f64>) -> Vec<Vec<f64>> {
    values.columns().into_iter().map(|c| c.to_vec()).collect()
}

fn from_columns(cols: &[Vec<f64>], n_x: usize) -> Array2<f64> {
    Array2::from_shape_fn((n_x, cols.len()), |(i, q)| cols[q][i])
}

/// Paper Eq. 9 in cycles/m: the WDF after Fresnel propagation over `z_m` at `wavelength_m`,
/// `W_o(x, ν) = W_i(x − λzν, ν)`, on the same axes as `w`. See [`fresnel_shear_report`] for the
/// method and the window requirement; this drops the report.
///
/// Errors: as [`fresnel_shear_report`].
pub fn fresnel_shear(w: &Wdf, wavelength_m: f64, z_m: f64) -> Result<Wdf> {
    fresnel_shear_report(w, wavelength_m, z_m).map(|(o, _)| o)
}

/// [`fresnel_shear`] with a [`ShearReport`] of what left the x window.
///
/// Each ν column (a real function of x at fixed ν) is shifted by the non-integer amount
/// `s = λzν` (m) with the Fourier shift theorem on a zero-padded copy of length
/// `L = fast_len(2·n_x)` (band-limited interpolation; exact for columns band-limited in x and
/// decaying to ~0 at the window ends, which holds for the WDF of a well-sampled signal that
/// vanishes at the window ends). The output keeps the input x window: content sheared beyond it
/// is lost, so **the caller must choose a window wide enough that the sheared WDF stays inside**
/// (the output intensity `|f_o|²` must vanish at its ends) — the report says how much left
/// (`escaped_*_fraction`). Columns with `|s| > (L − n_x)·Δx` (which would wrap around the padded
/// copy) lie entirely outside the window; they are set to 0 and counted as escaped.
///
/// The constant is 1: with `h = e^{jπx²/(λz)}/√(jλz)`, `W_h(x, ν) = δ(x − λzν)`, and Eq. 8 gives
/// the shear.
///
/// Errors: [`NlosError::InvalidParameter`] (wavelength or z not finite and > 0, bad WDF
/// spacings), [`NlosError::Empty`], [`NlosError::NonFinite`].
pub fn fresnel_shear_report(w: &Wdf, wavelength_m: f64, z_m: f64) -> Result<(Wdf, ShearReport)> {
    let wavelength = positive_finite("wavelength (m)", wavelength_m)?;
    let z = positive_finite("z (m)", z_m)?;
    check_values("WDF to shear", w)?;
    let (n_x, n_nu) = w.values.dim();
    let l = fast_len(2 * n_x);
    let dx = w.dx_m;
    let plan_f = caches_f64().fft(l, FftDirection::Forward);
    let plan_i = caches_f64().fft(l, FftDirection::Inverse);
    let cols = columns(&w.values);
    let max_wrap = (l - n_x) as f64;
    // Per column: (sheared column, escaped signed sum, escaped |·| sum).
    let out: Vec<(Vec<f64>, f64, f64)> = cols
        .par_iter()
        .enumerate()
        .map(|(q, col)| {
            let shift = wavelength * z * w.nu(q) / dx; // samples
            if shift.abs() > max_wrap {
                let s: f64 = col.iter().sum();
                let a: f64 = col.iter().map(|v| v.abs()).sum();
                return (vec![0.0; n_x], s, a);
            }
            let mut buf = vec![Complex64::new(0.0, 0.0); l];
            for (b, &v) in buf.iter_mut().zip(col) {
                b.re = v;
            }
            plan_f.process(&mut buf);
            for (p, b) in buf.iter_mut().enumerate() {
                let ps = if 2 * p < l {
                    p as f64
                } else {
                    p as f64 - l as f64
                };
                if 2 * p == l {
                    // Nyquist bin of an even length: the real (cosine) part of the shift.
                    *b *= (std::f64::consts::PI * shift).cos();
                } else {
                    *b *= Complex64::cis(-TAU * ps * shift / l as f64);
                }
            }
            plan_i.process(&mut buf);
            let scale = 1.0 / l as f64;
            let kept: Vec<f64> = buf[..n_x].iter().map(|v| v.re * scale).collect();
            let (mut s, mut a) = (0.0, 0.0);
            for v in &buf[n_x..] {
                s += v.re * scale;
                a += (v.re * scale).abs();
            }
            (kept, s, a)
        })
        .collect();
    let total: f64 = w.values.sum();
    let total_abs: f64 = w.values.iter().map(|v| v.abs()).sum();
    let (mut esc, mut esc_abs) = (0.0, 0.0);
    let mut kept = Vec::with_capacity(n_nu);
    for (c, s, a) in out {
        kept.push(c);
        esc += s;
        esc_abs += a;
    }
    let max_shift_m = (0..n_nu)
        .map(|q| (wavelength * z * w.nu(q)).abs())
        .fold(0.0, f64::max);
    let report = ShearReport {
        escaped_energy_fraction: if total != 0.0 { esc / total } else { 0.0 },
        escaped_abs_fraction: if total_abs != 0.0 {
            esc_abs / total_abs
        } else {
            0.0
        },
        max_shift_m,
        padded_len: l,
    };
    let mut o = w.clone();
    o.values = from_columns(&kept, n_x);
    Ok((o, report))
}

/// Paper Eq. 8: `W_o(x, ν) = ∫ W_h(x − x', ν) W_i(x', ν) dx'`, discretised as the linear (not
/// circular) convolution `W_o[n, q] = Δx Σ_m W_h[n − m, q] W_i[m, q]` along x at each ν, by
/// zero-padded FFTs of length `fast_len(n_i + n_h − 1)`.
///
/// The output x axis is the full linear-convolution support: `x0 = x0_i + x0_h` (m), length
/// `n_i + n_h − 1`, same Δx and ν axis. (The WDF of `f ⊛ h` on a window is its rows there.)
///
/// Both WDFs must share Δx (m) and the ν axis (count, first ν and Δν in cycles/m, within
/// [`AXIS_REL_TOL`]); for the default alias-free [`wdf`] the ν spacing `1/(MΔ)` depends on the
/// signal length through `M`, so compute both on grids of the same length (as
/// [`rsd_propagate_wdf`] does).
///
/// Accuracy: Eq. 8 is exact for continuous WDFs; for discrete ones it is the Riemann sum of that
/// integral on the sample rows, exact to rounding when the product `W_h(x − x')W_i(x')` is band
/// limited in `x'` below `1/Δx` — see [`rsd_propagate_wdf`] for what that means in practice.
///
/// Errors: [`NlosError::ShapeMismatch`] (different ν counts), [`NlosError::InvalidParameter`]
/// (different Δx or ν axes), [`NlosError::Empty`], [`NlosError::NonFinite`].
pub fn convolve_x(w: &Wdf, kernel_wdf: &Wdf) -> Result<Wdf> {
    check_values("input WDF", w)?;
    check_values("kernel WDF", kernel_wdf)?;
    check_nu_axes("kernel WDF (ν columns)", w, kernel_wdf)?;
    check_dx(w, kernel_wdf)?;
    let n_i = w.values.nrows();
    let n_h = kernel_wdf.values.nrows();
    let n_o = n_i + n_h - 1;
    let l = fast_len(n_o);
    let plan_f = caches_f64().fft(l, FftDirection::Forward);
    let plan_i = caches_f64().fft(l, FftDirection::Inverse);
    let a = columns(&w.values);
    let b = columns(&kernel_wdf.values);
    let scale = w.dx_m / l as f64;
    let cols: Vec<Vec<f64>> = a
        .par_iter()
        .zip(b.par_iter())
        .map(|(ca, cb)| {
            // Two real sequences in one complex FFT: A + jB, then separate by symmetry.
            let mut buf = vec![Complex64::new(0.0, 0.0); l];
            for (v, &x) in buf.iter_mut().zip(ca) {
                v.re = x;
            }
            for (v, &x) in buf.iter_mut().zip(cb) {
                v.im = x;
            }
            plan_f.process(&mut buf);
            let spec: Vec<Complex64> = (0..l)
                .map(|p| {
                    let z = buf[p];
                    let zc = buf[(l - p) % l].conj();
                    let fa = (z + zc) * 0.5;
                    let fb = (z - zc) * Complex64::new(0.0, -0.5);
                    fa * fb
                })
                .collect();
            buf.copy_from_slice(&spec);
            plan_i.process(&mut buf);
            buf[..n_o].iter().map(|v| v.re * scale).collect()
        })
        .collect();
    Ok(Wdf {
        values: from_columns(&cols, n_o),
        x0_m: w.x0_m + kernel_wdf.x0_m,
        dx_m: w.dx_m,
        nu0_cycles_per_m: w.nu0_cycles_per_m,
        dnu_cycles_per_m: w.dnu_cycles_per_m,
    })
}

/// The two WDFs paper Eq. 8 convolves: of the signal zero-padded at its end to `K = 2N − 1`
/// samples, and of the point-sampled RSD kernel at the offsets `−(N−1)Δ … (N−1)Δ` (see
/// [`rsd_propagate_wdf`]).
fn rsd_wdf_inputs(
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
    wavelength_m: f64,
    z_m: f64,
    opts: &WdfOptions,
) -> Result<(Wdf, Wdf)> {
    let kernel = Kernel::new(KernelKind::Rsd, wavelength_m, z_m, Direction::Forward)?;
    if signal.is_empty() {
        return Err(NlosError::Empty {
            what: "RSD WDF signal",
        });
    }
    if signal.len() != grid.len() {
        return Err(NlosError::ShapeMismatch {
            what: "RSD WDF signal",
            expected: vec![grid.len()],
            got: vec![signal.len()],
        });
    }
    let n = grid.len();
    let k = 2 * n - 1;
    let d = grid.spacing();
    let mut padded = ndarray::Array1::from_elem(k, Complex64::new(0.0, 0.0));
    padded
        .slice_mut(ndarray::s![..n])
        .assign(&signal.to_owned());
    // The padded grid starts where `grid` starts: its centre is start + (K − 1)Δ/2.
    let pgrid = Grid1::new(k, d, grid.start() + (k - 1) as f64 * d / 2.0)?;
    let hgrid = Grid1::new(k, d, 0.0)?;
    let h = ndarray::Array1::from_iter(hgrid.coords().into_iter().map(|x| kernel.eval1(x)));
    Ok((
        wdf(padded.view(), &pgrid, opts)?,
        wdf(h.view(), &hgrid, opts)?,
    ))
}

/// The WDF of the RSD-propagated field `f_o = f ⊛ h`, `h(x) = e^{jkr}/r`, `r = √(x² + z²)`
/// (paper Eq. 6 as a 1D slice, [`KernelKind::Rsd`], forward), by paper Eq. 8, returned on the
/// rows of `grid` (the output window equals the input window, as a 1D [`crate::Plan`] from
/// `grid` to `grid`).
///
/// The signal (length N on `grid`) is zero-padded at its end to `K = 2N − 1` samples; the kernel
/// is point-sampled ([`Kernel::eval1`], as [`crate::Sampling::Point`]) at the offsets
/// `−(N−1)Δ … (N−1)Δ` (K samples), exactly the offsets that the spatial sum
/// `f_o[n] = Δ Σ_m f[m] h(x_n − x_m)` uses on `grid`. Both WDFs are taken with `opts` on
/// K samples, so they share the ν axis, convolved along x ([`convolve_x`]) and cropped to the
/// rows of `grid`. Cost: memory about `4K·fast_len(2K − 1)` f64 values.
///
/// Accuracy: the ν-marginal of the result reproduces `|f_o|²` of the spatial propagator (same
/// grid, point-sampled kernel) up to rounding amplified by cancellation, not to machine
/// precision: the kernel's WDF has large oscillating interference terms (`max|W_h|` ~ 2e5 ×
/// the output's scale in the tested case) that cancel in the x-convolution, and the FFT
/// convolution's rounding is relative to each column's largest values. Measured relative L2 of
/// the marginal (Gaussian `s = 3λ`, `Δ = λ/4`, N = 256): 1.9e-6 at `z = 10λ`, 5.3e-7 at `20λ`,
/// 1.6e-7 at `40λ`. The direct compensated x-sum [`rsd_propagate_wdf_direct`] avoids that
/// rounding: 1.4e-11 at `z = 10λ`, 2.2e-11 at `20λ` on the same case. Tapering or extending the
/// kernel beyond the needed offsets does not change this (measured). Near field (`z ≲ 3Δ`)
/// needs cell integration, which this does not do.
///
/// Errors: [`NlosError::InvalidParameter`] (wavelength or z), and those of [`wdf`] and
/// [`convolve_x`].
pub fn rsd_propagate_wdf(
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
    wavelength_m: f64,
    z_m: f64,
    opts: &WdfOptions,
) -> Result<Wdf> {
    let (wf, wh) = rsd_wdf_inputs(signal, grid, wavelength_m, z_m, opts)?;
    let (n, p) = (grid.len(), grid.len() - 1);
    let d = grid.spacing();
    let full = convolve_x(&wf, &wh)?;
    // Row of grid.start(): x0 = start − pΔ, so row p.
    let rows = full.values.slice(ndarray::s![p..p + n, ..]).to_owned();
    Ok(Wdf {
        values: rows,
        x0_m: grid.start(),
        dx_m: d,
        nu0_cycles_per_m: full.nu0_cycles_per_m,
        dnu_cycles_per_m: full.dnu_cycles_per_m,
    })
}

/// Paper Eq. 17: the WDF of `T·f` is `W_{Tf}(x, ν) = ∫ W_T(x, ν − ν') W_f(x, ν') dν'` (ν in
/// cycles/m; constant 1, from the lag form: the WDF at fixed x is the Fourier transform in τ of
/// the product of the two lag products, and a product's transform is the convolution of the
/// transforms).
///
/// Discrete normalisation: `W_o[i, q] = Δν Σ_{q'} W_T[i, q − q'] W_f[i, q']` with the index
/// `q − q'` taken **circularly** modulo `n_nu` — the discrete lag-form WDF is periodic in q
/// with period `M = n_nu`, and with `Δν = 1/(2Md)` (d the working spacing) this is exactly the
/// DFT of the product of the lag sequences: it equals the WDF of the product of the working
/// signals. With the alias-free (2× upsampled) [`wdf`], the working signal of `T·f` is the
/// upsampling of the product, which equals the product of the upsamplings when `T·f` is band
/// limited within `|ν| < 1/(2Δ)` (smooth, well-sampled T and f); the identity then holds to
/// rounding. Computed by FFTs of length `n_nu` per row.
///
/// Both WDFs must share the x axis (rows, x0 and Δx, m) and the ν axis.
///
/// Errors: [`NlosError::ShapeMismatch`] (different shapes), [`NlosError::InvalidParameter`]
/// (different axes), [`NlosError::Empty`], [`NlosError::NonFinite`].
pub fn multiply_aperture(w: &Wdf, aperture_wdf: &Wdf) -> Result<Wdf> {
    check_values("input WDF", w)?;
    check_values("aperture WDF", aperture_wdf)?;
    if w.values.dim() != aperture_wdf.values.dim() {
        let (a, b) = (w.values.dim(), aperture_wdf.values.dim());
        return Err(NlosError::ShapeMismatch {
            what: "aperture WDF",
            expected: vec![a.0, a.1],
            got: vec![b.0, b.1],
        });
    }
    check_nu_axes("aperture WDF (ν columns)", w, aperture_wdf)?;
    check_dx(w, aperture_wdf)?;
    if !same(w.x0_m, aperture_wdf.x0_m, w.dx_m) {
        return Err(NlosError::InvalidParameter {
            name: "first x of the aperture WDF (m)",
            value: format!("{}", aperture_wdf.x0_m),
            range: "equal to the input WDF's first x (within 1e-12 of a spacing)",
        });
    }
    let (n_x, m) = w.values.dim();
    let h = m / 2;
    let plan_f = caches_f64().fft(m, FftDirection::Forward);
    let plan_i = caches_f64().fft(m, FftDirection::Inverse);
    let scale = w.dnu_cycles_per_m / m as f64;
    let rows: Vec<Vec<f64>> = (0..n_x)
        .into_par_iter()
        .map(|i| {
            let mut buf: Vec<Complex64> = w
                .values
                .row(i)
                .iter()
                .zip(aperture_wdf.values.row(i))
                .map(|(&f, &t)| Complex64::new(f, t))
                .collect();
            plan_f.process(&mut buf);
            let spec: Vec<Complex64> = (0..m)
                .map(|p| {
                    let z = buf[p];
                    let zc = buf[(m - p) % m].conj();
                    ((z + zc) * 0.5) * ((z - zc) * Complex64::new(0.0, -0.5))
                })
                .collect();
            buf.copy_from_slice(&spec);
            plan_i.process(&mut buf);
            // c[j] = Σ_k' W_T[j − k'] W_f[k'] (index arrays); out[k] = c[(k + h) mod M].
            (0..m).map(|k| buf[(k + h) % m].re * scale).collect()
        })
        .collect();
    let values = Array2::from_shape_fn((n_x, m), |(i, q)| rows[i][q]);
    let mut o = w.clone();
    o.values = values;
    Ok(o)
}

/// [`rsd_propagate_wdf`] with the x-convolution of paper Eq. 8 as a direct, compensated
/// (Neumaier) f64 sum `W_o[n, q] = Δx Σ_m W_h[n + p − m, q] W_i[m, q]` (`p = N − 1`) instead of
/// zero-padded FFTs: the kernel WDF's large interference terms still cancel, but each output
/// sample's rounding is now relative to its own terms, not to each column's maximum. Same
/// inputs, sampling, output rows and errors as [`rsd_propagate_wdf`]; cost
/// `O(N · (2N − 1) · M)` multiply-adds instead of FFTs (N = 256: about 1.3e8), in parallel over
/// ν columns. Measured relative L2 of the ν-marginal against the spatial propagator
/// (`tests/tests/wdf2d.rs`; Gaussian `s = 3λ`, `Δ = λ/4`, N = 256): 1.35e-11 at `z = 10λ`,
/// 2.2e-11 at `20λ` (the FFT route: 1.9e-6, 5.3e-7).
pub fn rsd_propagate_wdf_direct(
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
    wavelength_m: f64,
    z_m: f64,
    opts: &WdfOptions,
) -> Result<Wdf> {
    let (wf, wh) = rsd_wdf_inputs(signal, grid, wavelength_m, z_m, opts)?;
    let (n, p) = (grid.len(), grid.len() - 1);
    let k = 2 * p + 1;
    let d = grid.spacing();
    let a = columns(&wf.values);
    let b = columns(&wh.values);
    let cols: Vec<Vec<f64>> = a
        .par_iter()
        .zip(b.par_iter())
        .map(|(ca, cb)| {
            (0..n)
                .map(|row| {
                    // Full-convolution index row + p: W_h index row + p − m must lie in [0, K).
                    let t = row + p;
                    let lo = t.saturating_sub(k - 1);
                    let hi = t.min(k - 1);
                    let (mut sum, mut comp) = (0.0f64, 0.0f64);
                    for m in lo..=hi {
                        let v = ca[m] * cb[t - m];
                        let s = sum + v;
                        comp += if sum.abs() >= v.abs() {
                            (sum - s) + v
                        } else {
                            (v - s) + sum
                        };
                        sum = s;
                    }
                    (sum + comp) * d
                })
                .collect()
        })
        .collect();
    Ok(Wdf {
        values: from_columns(&cols, n),
        x0_m: grid.start(),
        dx_m: d,
        nu0_cycles_per_m: wf.nu0_cycles_per_m,
        dnu_cycles_per_m: wf.dnu_cycles_per_m,
    })
}
