//! WDFs of 2D fields and the general WDF-domain kernel of paper Eqs. 3–4 (docs/equations.md
//! §2.7, §2.9), with x, y in metres and ν in cycles per metre.
//!
//! # 4D WDF of a 2D field
//!
//! `W(x, y, ν_x, ν_y) = ∬ f(x+τ_x/2, y+τ_y/2) f*(x−τ_x/2, y−τ_y/2) e^{−j2π(ν_x τ_x + ν_y τ_y)}
//! dτ_x dτ_y`, discretised as the separable lag-doubling form of [`crate::wigner::wdf1d`] on a working
//! field `u` of spacings `(d_x, d_y)`:
//! `W[iy, ix, p, q] = 4 d_x d_y Σ_{m,l} u[n+m, k+l] u*[n−m, k−l] w_y[m] w_x[l]
//! e^{−j2π(p m/M_y + q l/M_x)}` at the working sample `(n, k) = (s_y·iy, s_x·ix)`, with samples
//! outside the grid taken as 0. Each axis follows [`crate::wigner::wdf1d::wdf`] exactly: alias-free by
//! default (`u` is the band-limited 2× upsampling of `f` along x, then along y, so that
//! `u[2iy, 2ix] = f[iy, ix]`; the ν axes span the full band `[−1/(2Δ), 1/(2Δ))`), lag FFT lengths
//! `M_x`, `M_y`, the same [`WdfAxes`] per axis, and an optional separable Hann lag window
//! (pseudo-WDF). Values are returned as an `Array4<f64>` of shape `(ny, nx, n_ν_y, n_ν_x)`,
//! both ν axes ascending; units `|f|²·m²`.
//!
//! Exact (to rounding) on the returned grid for any input:
//! - the ν-marginal `Σ_{p,q} W Δν_y Δν_x = |f[iy, ix]|²` (only the lag `(0, 0)` survives);
//! - the ν_y-integrated slice `Σ_p W[iy, :, p, :] Δν_y` is the 1D WDF ([`crate::wigner::wdf1d::wdf`], same
//!   options) of the line slice `f[iy, :]`: `Σ_p e^{−j2πpm/M_y} = M_y δ_{m0}`,
//!   `w_y[0] = 1`, and row `2iy` of `u` is the 1D upsampling of `f[iy, :]` exactly.
//!
//! The space marginal `Σ W Δx Δy = |F(ν_x, ν_y)|²` holds as in 1D (band-limited, decaying fields).
//!
//! The full array has `n_x n_y M_x M_y ≈ 4 n_x² n_y²` values (n = 64 per axis: 537 MB), so it is
//! computed only for small fields, after a memory estimate checked against
//! [`Wdf2Options::max_bytes`]; [`wdf2_slice`] and [`wdf2_nu_y_integrated`] give slices without
//! it. Rows run in parallel with rayon; each pixel is one 2D FFT of the lag block (two pixels per
//! complex FFT, their lag blocks being Hermitian), with plans from [`caches_f64`].
//!
//! # The general kernel (paper Eqs. 3–4), 1D signals
//!
//! See [`general_kernel`]: for a linear operator given as a sampled matrix `h[(o, i)]`
//! (`f_o[o] = Σ_i h[o, i] f_i[i]`), it builds `K[o, p, i, q]` such that
//! `W_o[o, p] = Σ_{i,q} K[o, p, i, q] W_i[i, q] Δx_i Δν_i` between the crate's alias-free discrete
//! WDFs, and [`WdfKernel::apply`] applies it.

use std::f64::consts::PI;
use std::sync::Arc;

use ndarray::{Array2, Array4, ArrayView2, Axis};
use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::{Fft, FftDirection};

use crate::error::{NlosError, Result};
use crate::math::buffers::caches_f64;
use crate::math::finite::check_finite2;
use crate::propagation::grid::{Grid1, Grid2};
use crate::propagation::kernel::Kernel;
use crate::wigner::ops::AXIS_REL_TOL;
use crate::wigner::wdf1d::{
    Layout, MAX_WDF_BYTES, Wdf, WdfAxes, WdfOptions, bin, layout, upsample2, wdf,
};

const C0: Complex64 = Complex64::new(0.0, 0.0);

/// Options of the 2D-field WDFs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct Wdf2Options {
    /// Band-limited 2× upsampling along both axes so that each ν axis covers the input's full
    /// band `[−1/(2Δ), 1/(2Δ))` (default true); as [`WdfOptions::alias_free`].
    pub alias_free: bool,
    /// Pseudo-WDF: the Hann lag window of [`WdfOptions::lag_window`] applied along both axes
    /// (separable, half-length in input samples of each axis, `≥ 1`). `None` (default): none.
    pub lag_window: Option<usize>,
    /// Largest memory estimate (bytes) a computation may need (default [`MAX_WDF_BYTES`],
    /// 2 GiB); above it the call returns [`NlosError::TooLarge`] before allocating.
    pub max_bytes: u64,
}

impl Default for Wdf2Options {
    fn default() -> Self {
        Self {
            alias_free: true,
            lag_window: None,
            max_bytes: MAX_WDF_BYTES,
        }
    }
}

impl Wdf2Options {
    /// Sets [`Wdf2Options::alias_free`].
    #[must_use]
    pub fn with_alias_free(mut self, alias_free: bool) -> Self {
        self.alias_free = alias_free;
        self
    }

    /// Sets [`Wdf2Options::lag_window`].
    #[must_use]
    pub fn with_lag_window(mut self, lag_window: Option<usize>) -> Self {
        self.lag_window = lag_window;
        self
    }

    /// Sets [`Wdf2Options::max_bytes`].
    #[must_use]
    pub fn with_max_bytes(mut self, max_bytes: u64) -> Self {
        self.max_bytes = max_bytes;
        self
    }

    /// The equivalent options of the 1D WDF ([`crate::wigner::wdf1d::wdf`]) along one axis.
    pub fn wdf1(&self) -> WdfOptions {
        WdfOptions {
            alias_free: self.alias_free,
            lag_window: self.lag_window,
        }
    }
}

/// A discrete 4D WDF of a 2D field: `values[[iy, ix, p, q]]` at `y = y.x(iy)`, `x = x.x(ix)` (m),
/// `ν_y = y.nu(p)`, `ν_x = x.nu(q)` (cycles/m); shape `(ny, nx, n_ν_y, n_ν_x)`, ν ascending;
/// units `|f|²·m²`.
#[derive(Debug, Clone, PartialEq)]
pub struct Wdf4 {
    /// The WDF samples, shape `(ny, nx, n_ν_y, n_ν_x)`.
    pub values: Array4<f64>,
    /// The x axis (rows `ix`) and the ν_x axis (columns `q`).
    pub x: WdfAxes,
    /// The y axis (rows `iy`) and the ν_y axis (columns `p`).
    pub y: WdfAxes,
}

fn wdf_from(values: Array2<f64>, axes: WdfAxes) -> Wdf {
    Wdf {
        values,
        x0_m: axes.x0_m,
        dx_m: axes.dx_m,
        nu0_cycles_per_m: axes.nu0_cycles_per_m,
        dnu_cycles_per_m: axes.dnu_cycles_per_m,
    }
}

fn check_index(name: &'static str, value: usize, len: usize, range: &'static str) -> Result<()> {
    if value >= len {
        return Err(NlosError::InvalidParameter {
            name,
            value: format!("{value} (count {len})"),
            range,
        });
    }
    Ok(())
}

impl Wdf4 {
    /// The ν-marginal `Σ_{p,q} W Δν_y Δν_x`, shape `(ny, nx)`: `|f|²` exactly (to rounding).
    pub fn nu_marginal(&self) -> Array2<f64> {
        self.values.sum_axis(Axis(3)).sum_axis(Axis(2))
            * (self.x.dnu_cycles_per_m * self.y.dnu_cycles_per_m)
    }

    /// The space marginal `Σ_{iy,ix} W Δy Δx`, shape `(n_ν_y, n_ν_x)`: `≈ |F(ν_x, ν_y)|²`,
    /// `F = ∬ f e^{−j2π(ν_x x + ν_y y)} dx dy` (for band-limited fields decaying at the window
    /// edges); units `|f|²·m⁴`.
    pub fn space_marginal(&self) -> Array2<f64> {
        self.values.sum_axis(Axis(0)).sum_axis(Axis(0)) * (self.x.dx_m * self.y.dx_m)
    }

    /// The slice `W(x, ν_x)` at row `iy` (y) and ν_y column `p`, as a 1D [`Wdf`] on the x axes.
    ///
    /// Errors: [`NlosError::InvalidParameter`] when `iy` or `p` is out of range.
    pub fn slice(&self, iy: usize, p: usize) -> Result<Wdf> {
        let (ny, _, nnu_y, _) = self.values.dim();
        check_index("row index iy", iy, ny, "< the number of rows ny")?;
        check_index(
            "ν_y column index p",
            p,
            nnu_y,
            "< the number of ν_y columns",
        )?;
        let v = self
            .values
            .index_axis(Axis(0), iy)
            .index_axis(Axis(1), p)
            .to_owned();
        Ok(wdf_from(v, self.x))
    }

    /// The ν_y-integrated slice `Σ_p W[iy, :, p, :] Δν_y` at row `iy`, a 1D [`Wdf`] on the x axes;
    /// it equals the 1D WDF of the line slice `f[iy, :]` (docs/equations.md §2.7; see the module
    /// docs).
    ///
    /// Errors: [`NlosError::InvalidParameter`] when `iy` is out of range.
    pub fn nu_y_integrated(&self, iy: usize) -> Result<Wdf> {
        let ny = self.values.dim().0;
        check_index("row index iy", iy, ny, "< the number of rows ny")?;
        let v = self.values.index_axis(Axis(0), iy).sum_axis(Axis(1)) * self.y.dnu_cycles_per_m;
        Ok(wdf_from(v, self.x))
    }
}

fn validate2(what: &'static str, field: ArrayView2<Complex64>, grid: &Grid2) -> Result<()> {
    if field.is_empty() {
        return Err(NlosError::Empty { what });
    }
    let (ny, nx) = grid.shape();
    if field.dim() != (ny, nx) {
        return Err(NlosError::ShapeMismatch {
            what,
            expected: vec![ny, nx],
            got: vec![field.nrows(), field.ncols()],
        });
    }
    check_finite2(what, field)
}

/// The (x, y) layouts of a grid.
fn layouts(grid: &Grid2, opts: &Wdf2Options) -> Result<(Layout, Layout)> {
    let o1 = opts.wdf1();
    Ok((
        layout(grid.x.len(), &grid.x, &o1)?,
        layout(grid.y.len(), &grid.y, &o1)?,
    ))
}

/// The axes `(x, y)` of the 4D WDF (and of its slices) of a field on `grid` with `opts`: row
/// positions and ν columns per dimension.
///
/// Errors: [`NlosError::InvalidParameter`] (lag window 0).
pub fn wdf2_axes(grid: &Grid2, opts: &Wdf2Options) -> Result<(WdfAxes, WdfAxes)> {
    let (lx, ly) = layouts(grid, opts)?;
    Ok((lx.axes, ly.axes))
}

fn threads() -> u64 {
    rayon::current_num_threads() as u64
}

/// Bytes of the working field `u` and of its transient row-upsampled copy.
fn working_bytes(grid: &Grid2, lx: &Layout, ly: &Layout) -> u64 {
    let (ny, nx) = grid.shape();
    (ly.s as u64 * ny as u64)
        .saturating_mul(lx.s as u64 * nx as u64)
        .saturating_mul(16 * 2)
}

fn estimate_4d(grid: &Grid2, lx: &Layout, ly: &Layout) -> u64 {
    let (ny, nx) = grid.shape();
    let block = (lx.m_len as u64).saturating_mul(ly.m_len as u64);
    (ny as u64)
        .saturating_mul(nx as u64)
        .saturating_mul(block)
        .saturating_mul(8)
        .saturating_add(working_bytes(grid, lx, ly))
        // Per thread: the lag block, its transpose and the FFT scratch.
        .saturating_add(threads().saturating_mul(block).saturating_mul(16 * 3))
}

/// Memory estimate (bytes) of [`wdf4`] for a field on `grid`: the output
/// `ny·nx·M_y·M_x` f64 values, the working field and the per-thread lag blocks.
///
/// Errors: [`NlosError::InvalidParameter`] (lag window 0).
pub fn wdf4_estimate_bytes(grid: &Grid2, opts: &Wdf2Options) -> Result<u64> {
    let (lx, ly) = layouts(grid, opts)?;
    Ok(estimate_4d(grid, &lx, &ly))
}

fn check_limit(what: &'static str, needed: u64, limit: u64) -> Result<()> {
    if needed > limit {
        return Err(NlosError::TooLarge {
            what,
            needed_bytes: needed,
            limit_bytes: limit,
        });
    }
    Ok(())
}

/// The working field `u` (row-major, `s_y·ny × s_x·nx`): the band-limited 2× upsampling along x
/// of every row, then along y of every column, so that row `s_y·iy` is exactly the 1D working
/// signal of `f[iy, :]`.
fn working2(field: ArrayView2<Complex64>, lx: &Layout, ly: &Layout) -> Vec<Complex64> {
    let (ny, nx) = field.dim();
    let (wx, wy) = (lx.s * nx, ly.s * ny);
    let rows: Vec<Vec<Complex64>> = field
        .outer_iter()
        .into_par_iter()
        .map(|r| {
            let v: Vec<Complex64> = r.iter().copied().collect();
            if lx.s == 2 { upsample2(&v) } else { v }
        })
        .collect();
    let mut u = vec![C0; wy * wx];
    if ly.s == 2 {
        let cols: Vec<Vec<Complex64>> = (0..wx)
            .into_par_iter()
            .map(|j| upsample2(&rows.iter().map(|r| r[j]).collect::<Vec<_>>()))
            .collect();
        for (j, c) in cols.iter().enumerate() {
            for (n, &v) in c.iter().enumerate() {
                u[n * wx + j] = v;
            }
        }
    } else {
        for (n, r) in rows.iter().enumerate() {
            u[n * wx..(n + 1) * wx].copy_from_slice(r);
        }
    }
    u
}

/// Largest lag of working index `n` on a working axis of length `len`, capped by the layout.
fn lag_limit(n: usize, len: usize, lay: &Layout) -> usize {
    n.min(len - 1 - n).min(lay.m_max)
}

/// The working field with its shape.
struct Working<'a> {
    u: &'a [Complex64],
    wx: usize,
    wy: usize,
}

impl Working<'_> {
    /// `u[n+m, k+l] u*[n−m, k−l]` (indices known to be in range).
    #[inline]
    fn lag(&self, n: usize, k: usize, m: isize, l: isize) -> Complex64 {
        let a = (n as isize + m) as usize * self.wx + (k as isize + l) as usize;
        let b = (n as isize - m) as usize * self.wx + (k as isize - l) as usize;
        self.u[a] * self.u[b].conj()
    }
}

/// `p1 + j·p2` for two Hermitian lag sequences (their transform is `R1 + j·R2`, both real).
#[inline]
fn pack(p1: Complex64, p2: Complex64) -> Complex64 {
    Complex64::new(p1.re - p2.im, p1.im + p2.re)
}

/// 4D WDF of a 2D field on `grid` (see the module docs for the discretisation, the axes and the
/// exact identities). `field` has shape `(ny, nx)`, x on the last axis.
///
/// Errors: [`NlosError::Empty`], [`NlosError::ShapeMismatch`] (field shape ≠ grid shape),
/// [`NlosError::NonFinite`], [`NlosError::InvalidParameter`] (lag window 0),
/// [`NlosError::TooLarge`] (estimate [`wdf4_estimate_bytes`] above [`Wdf2Options::max_bytes`],
/// checked before any large allocation).
pub fn wdf4(field: ArrayView2<Complex64>, grid: &Grid2, opts: &Wdf2Options) -> Result<Wdf4> {
    validate2("4D WDF field", field, grid)?;
    let (lx, ly) = layouts(grid, opts)?;
    check_limit("the 4D WDF", estimate_4d(grid, &lx, &ly), opts.max_bytes)?;
    let (ny, nx) = field.dim();
    let u = working2(field, &lx, &ly);
    let w = Working {
        u: &u,
        wx: lx.s * nx,
        wy: ly.s * ny,
    };
    let (mx, my) = (lx.m_len, ly.m_len);
    let block = mx * my;
    let plan_x = caches_f64().fft(mx, FftDirection::Forward);
    let plan_y = caches_f64().fft(my, FftDirection::Forward);
    let scratch_len = plan_x
        .get_inplace_scratch_len()
        .max(plan_y.get_inplace_scratch_len());
    let scale = 4.0 * lx.d * ly.d;
    let mut values = vec![0.0f64; ny * nx * block];
    values.par_chunks_mut(nx * block).enumerate().for_each_init(
        || (vec![C0; block], vec![C0; block], vec![C0; scratch_len]),
        |(buf, tbuf, scratch), (iy, out)| {
            let n = ly.s * iy;
            let lim_y = lag_limit(n, w.wy, &ly);
            for ix0 in (0..nx).step_by(2) {
                let k1 = lx.s * ix0;
                let k2 = (ix0 + 1 < nx).then(|| lx.s * (ix0 + 1));
                let lim1 = lag_limit(k1, w.wx, &lx);
                let lim2 = k2.map_or(0, |k| lag_limit(k, w.wx, &lx));
                let top = lim1.max(lim2) as isize;
                buf.fill(C0);
                for m in -(lim_y as isize)..=lim_y as isize {
                    let wm = ly.window[m.unsigned_abs()];
                    let row = m.rem_euclid(my as isize) as usize * mx;
                    for l in -top..=top {
                        let la = l.unsigned_abs();
                        let wl = wm * lx.window[la];
                        let p1 = if la <= lim1 {
                            w.lag(n, k1, m, l) * wl
                        } else {
                            C0
                        };
                        let p2 = match k2 {
                            Some(k) if la <= lim2 => w.lag(n, k, m, l) * wl,
                            _ => C0,
                        };
                        buf[row + l.rem_euclid(mx as isize) as usize] = pack(p1, p2);
                    }
                }
                // 2D FFT: x-FFTs of the non-zero lag rows, transpose, y-FFTs of every column.
                plan_x.process_with_scratch(&mut buf[..(lim_y + 1) * mx], scratch);
                if lim_y > 0 {
                    plan_x.process_with_scratch(&mut buf[(my - lim_y) * mx..], scratch);
                }
                for (p, r) in buf.chunks_exact(mx).enumerate() {
                    for (q, &v) in r.iter().enumerate() {
                        tbuf[q * my + p] = v;
                    }
                }
                plan_y.process_with_scratch(tbuf, scratch);
                let (o1, rest) = out[ix0 * block..].split_at_mut(block);
                for p in 0..my {
                    let pb = bin(p, my);
                    for q in 0..mx {
                        let v = tbuf[bin(q, mx) * my + pb];
                        o1[p * mx + q] = v.re * scale;
                        if k2.is_some() {
                            rest[p * mx + q] = v.im * scale;
                        }
                    }
                }
            }
        },
    );
    let values = Array4::from_shape_vec((ny, nx, my, mx), values)
        .map_err(|e| NlosError::Internal(format!("shape error: {e}")))?;
    Ok(Wdf4 {
        values,
        x: lx.axes,
        y: ly.axes,
    })
}

/// The slice `W(x, ν_x)` of the 4D WDF at row `iy` (y) and ν_y column `p` (axes of
/// [`wdf2_axes`]), without the 4D array: per pixel, the lag sum over `m` (y) at the one frequency
/// `ν_y,p` is direct, then one FFT over `l` (x). Equals `wdf4(...).slice(iy, p)` to rounding.
/// Memory: the working field and the `nx × M_x` output.
///
/// Errors: as [`wdf4`], plus [`NlosError::InvalidParameter`] when `iy ≥ ny` or `p ≥ n_ν_y`.
pub fn wdf2_slice(
    field: ArrayView2<Complex64>,
    grid: &Grid2,
    iy: usize,
    p: usize,
    opts: &Wdf2Options,
) -> Result<Wdf> {
    validate2("2D WDF slice field", field, grid)?;
    let (lx, ly) = layouts(grid, opts)?;
    let (ny, nx) = field.dim();
    check_index("row index iy", iy, ny, "< the number of rows ny")?;
    check_index(
        "ν_y column index p",
        p,
        ly.m_len,
        "< the number of ν_y columns (wdf2_axes)",
    )?;
    let (mx, my) = (lx.m_len, ly.m_len);
    let needed = (nx as u64 * mx as u64 * 8)
        .saturating_add(working_bytes(grid, &lx, &ly))
        .saturating_add(threads().saturating_mul(mx as u64 * 16 * 2));
    check_limit("the 2D WDF slice", needed, opts.max_bytes)?;
    let u = working2(field, &lx, &ly);
    let w = Working {
        u: &u,
        wx: lx.s * nx,
        wy: ly.s * ny,
    };
    let pb = bin(p, my) as isize;
    // e^{−j2π j/M_y}: the phase of lag m at bin pb is entry (pb·m mod M_y), reduced exactly.
    let tw: Vec<Complex64> = (0..my)
        .map(|j| Complex64::cis(-2.0 * PI * j as f64 / my as f64))
        .collect();
    let n = ly.s * iy;
    let lim_y = lag_limit(n, w.wy, &ly) as isize;
    let plan = caches_f64().fft(mx, FftDirection::Forward);
    let scale = 4.0 * lx.d * ly.d;
    let mut values = vec![0.0f64; nx * mx];
    values.par_chunks_mut(2 * mx).enumerate().for_each_init(
        || (vec![C0; mx], vec![C0; plan.get_inplace_scratch_len()]),
        |(buf, scratch), (pair, out)| {
            let ix0 = 2 * pair;
            let k1 = lx.s * ix0;
            let k2 = (out.len() == 2 * mx).then(|| lx.s * (ix0 + 1));
            let lim1 = lag_limit(k1, w.wx, &lx);
            let lim2 = k2.map_or(0, |k| lag_limit(k, w.wx, &lx));
            let top = lim1.max(lim2) as isize;
            buf.fill(C0);
            for l in -top..=top {
                let la = l.unsigned_abs();
                let (mut g1, mut g2) = (C0, C0);
                for m in -lim_y..=lim_y {
                    let e = tw[(pb * m).rem_euclid(my as isize) as usize]
                        * (ly.window[m.unsigned_abs()] * lx.window[la]);
                    if la <= lim1 {
                        g1 += w.lag(n, k1, m, l) * e;
                    }
                    if let Some(k) = k2
                        && la <= lim2
                    {
                        g2 += w.lag(n, k, m, l) * e;
                    }
                }
                // g[−l] = g[l]*, so the two transforms are real: pack them.
                buf[l.rem_euclid(mx as isize) as usize] = pack(g1, g2);
            }
            plan.process_with_scratch(buf, scratch);
            for q in 0..mx {
                let v = buf[bin(q, mx)];
                out[q] = v.re * scale;
                if k2.is_some() {
                    out[mx + q] = v.im * scale;
                }
            }
        },
    );
    let values = Array2::from_shape_vec((nx, mx), values)
        .map_err(|e| NlosError::Internal(format!("shape error: {e}")))?;
    Ok(wdf_from(values, lx.axes))
}

/// The ν_y-integrated slice `Σ_p W[iy, :, p, :] Δν_y` of the 4D WDF at row `iy`, without the 4D
/// array. The ν_y sum keeps only the y lag `m = 0` (`Σ_p e^{−j2πpm/M_y} = M_y δ_{m0}`,
/// `w_y[0] = 1`), and the working row `s_y·iy` is exactly the 1D working signal of `f[iy, :]`,
/// so this is computed as the 1D WDF of the line slice ([`crate::wigner::wdf1d::wdf`] with
/// [`Wdf2Options::wdf1`]) — docs/equations.md §2.7's identity, exact on the discrete grid.
///
/// Errors: as [`wdf2_slice`] (without `p`).
pub fn wdf2_nu_y_integrated(
    field: ArrayView2<Complex64>,
    grid: &Grid2,
    iy: usize,
    opts: &Wdf2Options,
) -> Result<Wdf> {
    validate2("2D WDF slice field", field, grid)?;
    let (lx, _) = layouts(grid, opts)?;
    check_index("row index iy", iy, field.nrows(), "< the number of rows ny")?;
    let needed = (field.ncols() as u64 * lx.m_len as u64 * 8)
        .saturating_add(threads().saturating_mul(lx.m_len as u64 * 16 * 2));
    check_limit("the 2D WDF slice", needed, opts.max_bytes)?;
    wdf(field.row(iy), &grid.x, &opts.wdf1())
}

/// Options of [`general_kernel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct WdfKernelOptions {
    /// Largest memory estimate (bytes) of the kernel build (default [`MAX_WDF_BYTES`]); K has
    /// `n_o M_o n_i M_i ≈ 4 n_o² n_i²` f64 values.
    pub max_bytes: u64,
}

impl Default for WdfKernelOptions {
    fn default() -> Self {
        Self {
            max_bytes: MAX_WDF_BYTES,
        }
    }
}

impl WdfKernelOptions {
    /// Sets [`WdfKernelOptions::max_bytes`].
    #[must_use]
    pub fn with_max_bytes(mut self, max_bytes: u64) -> Self {
        self.max_bytes = max_bytes;
        self
    }
}

/// A WDF-domain kernel `K(x_o, ν_o, x_i, ν_i)` (paper Eqs. 3–4) between the alias-free discrete
/// WDFs of an input grid and an output grid: `W_o[o, p] = Σ_{i,q} K[o, p, i, q] W_i[i, q] Δx Δν`
/// (Δx, Δν of the input). Dimensionless when `h` maps fields to fields of the same unit.
#[derive(Debug, Clone, PartialEq)]
pub struct WdfKernel {
    /// `K[[o, p, i, q]]`, shape `(n_o, n_ν_o, n_i, n_ν_i)`. [`general_kernel`] stores it
    /// input-major (the memory order of `(i, q, o, p)`, axes permuted), so that each input sample
    /// is a contiguous block; index it as usual.
    pub values: Array4<f64>,
    /// Axes of the output WDF.
    pub output: WdfAxes,
    /// Axes of the input WDF.
    pub input: WdfAxes,
}

fn same_axes(a: &WdfAxes, w: &Wdf) -> bool {
    let close = |x: f64, y: f64, s: f64| (x - y).abs() <= AXIS_REL_TOL * s.abs();
    close(a.dx_m, w.dx_m, a.dx_m)
        && close(a.x0_m, w.x0_m, a.dx_m)
        && close(a.dnu_cycles_per_m, w.dnu_cycles_per_m, a.dnu_cycles_per_m)
        && close(a.nu0_cycles_per_m, w.nu0_cycles_per_m, a.dnu_cycles_per_m)
}

impl WdfKernel {
    /// Paper Eq. 3: `W_o[o, p] = Σ_{i,q} K[o, p, i, q] W[i, q] Δx Δν`, on the output axes.
    ///
    /// Errors: [`NlosError::ShapeMismatch`] (shape of `w` ≠ `(n_i, n_ν_i)`),
    /// [`NlosError::InvalidParameter`] (axes of `w` ≠ the kernel's input axes within
    /// [`AXIS_REL_TOL`]), [`NlosError::NonFinite`].
    pub fn apply(&self, w: &Wdf) -> Result<Wdf> {
        let (no, mo, ni, mi) = self.values.dim();
        if w.values.dim() != (ni, mi) {
            return Err(NlosError::ShapeMismatch {
                what: "input WDF of the kernel",
                expected: vec![ni, mi],
                got: vec![w.values.nrows(), w.values.ncols()],
            });
        }
        if !same_axes(&self.input, w) {
            return Err(NlosError::InvalidParameter {
                name: "axes of the input WDF (x0, Δx in m; ν0, Δν in cycles/m)",
                value: format!(
                    "({}, {}, {}, {})",
                    w.x0_m, w.dx_m, w.nu0_cycles_per_m, w.dnu_cycles_per_m
                ),
                range: "equal to the kernel's input axes (relative 1e-12)",
            });
        }
        if let Some(((i, q), v)) = w.values.indexed_iter().find(|(_, v)| !v.is_finite()) {
            return Err(NlosError::NonFinite {
                what: "input WDF of the kernel",
                value: format!("{v}"),
                index: vec![i, q],
            });
        }
        let blocks = self.values.view().permuted_axes([2, 3, 0, 1]);
        let blocks = blocks.as_standard_layout();
        let flat = blocks
            .as_slice()
            .ok_or_else(|| NlosError::Internal("layout error".into()))?;
        let len = no * mo;
        let weight = self.input.dx_m * self.input.dnu_cycles_per_m;
        let win: Vec<f64> = w.values.iter().map(|v| v * weight).collect();
        let out = flat
            .par_chunks(len)
            .zip(win.par_iter())
            .fold(
                || vec![0.0f64; len],
                |mut acc, (blk, &c)| {
                    if c != 0.0 {
                        for (a, k) in acc.iter_mut().zip(blk) {
                            *a += c * k;
                        }
                    }
                    acc
                },
            )
            .reduce(
                || vec![0.0f64; len],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(&b) {
                        *x += y;
                    }
                    a
                },
            );
        let values = Array2::from_shape_vec((no, mo), out)
            .map_err(|e| NlosError::Internal(format!("shape error: {e}")))?;
        Ok(wdf_from(values, self.output))
    }
}

/// The sampled operator matrix `h[(o, i)] = Δ_i · h(x_o − x_i)` of a shift-invariant kernel
/// ([`Kernel::eval1`], point samples, unit 1/m times Δ_i in m: dimensionless), so that
/// `f_o[o] = Σ_i h[o, i] f_i[i]` is the spatial sum of a 1D [`crate::Plan`] with
/// [`crate::Sampling::Point`]; shape `(output.len(), input.len())`.
pub fn sample_operator(kernel: &Kernel, input: &Grid1, output: &Grid1) -> Array2<Complex64> {
    let d = input.spacing();
    Array2::from_shape_fn((output.len(), input.len()), |(o, i)| {
        kernel.eval1(output.coord(o) - input.coord(i)) * d
    })
}

/// Memory estimate (bytes) of [`general_kernel`]: K (`n_o M_o n_i M_i` f64), the upsampled
/// operator, and per-thread work matrices.
fn estimate_kernel(n_o: usize, n_i: usize, lo: &Layout, li: &Layout) -> u64 {
    let (no, ni) = (n_o as u64, n_i as u64);
    let k = no
        .saturating_mul(lo.m_len as u64)
        .saturating_mul(ni)
        .saturating_mul(li.m_len as u64)
        .saturating_mul(8);
    let g = (2 * no).saturating_mul(ni).saturating_mul(16);
    let per_thread = ni
        .saturating_mul(ni)
        .saturating_add(2 * no * ni)
        .saturating_add(2 * lo.m_len as u64)
        .saturating_mul(16);
    k.saturating_add(g)
        .saturating_add(threads().saturating_mul(per_thread))
}

/// The general linear WDF-domain kernel of paper Eqs. 3–4 for 1D signals, in cycles/m (the
/// paper's `1/2π` belongs to ν in rad/m): from the sampled operator `h[(o, i)]`
/// (`f_o[o] = Σ_i h[o, i] f_i[i]`, shape `(output.len(), input.len())`, e.g.
/// [`sample_operator`]), the kernel `K` with `W_o = Σ K · W_i Δx Δν` between the default
/// (alias-free, no lag window) discrete WDFs [`crate::wigner::wdf1d::wdf`] of `input` and `output`.
///
/// # Discretisation
///
/// Continuous Eq. 4 composes three steps: the inverse WDF of the input
/// (`f(x_i+τ_i/2) f*(x_i−τ_i/2) = ∫ W_i e^{j2πν_iτ_i} dν_i`), the operator on both factors, and
/// the WDF of the output. `K` does the same on the discrete WDFs:
///
/// 1. Inverse DFT along ν of input row `i`: `r_i[m] = Δν Σ_q W_i[i, q] e^{j2πκ_q m/M_i}`
///    (`κ_q = q − ⌊M_i/2⌋`) is exactly `u[2i+m] u*[2i−m]`, `|m| ≤ lim_i`, the lag product at
///    centre `x_i` and lag `τ_i = mΔ_i` (M_i ≥ 2 lim_i + 1; larger `|m|` are discarded).
/// 2. The correlation matrix `R[a, b] = f_i[a] f_i*[b]` (the pair at centre `(x_a+x_b)/2`, lag
///    `(a−b)Δ_i`): for `a + b` even it is `r_{(a+b)/2}[a−b]` — **exact for any input**. For
///    `a + b` odd the centre falls between rows: `R[a, b] = Σ_i sinc((a+b)/2 − i) r_i[a−b]`, the
///    band-limited (sinc) interpolation along x of the lag product at fixed lag.
/// 3. `R_o = h R h^H`, and the output WDF `W_o[o, p] = 2d_o Σ_m U_o R_o U_o^H[2o+m, 2o−m]
///    e^{−j2πκ_p m/M_o}` (`U_o` the 2× band-limited upsampling of [`crate::wigner::wdf1d`]), exactly the
///    crate's WDF of `f_o = h f_i` when `R = f_i f_i^H`.
///
/// Written out, `K[o,p,i,q] = (2d_o/Δx_i) Σ_{m_o} e^{−j2πκ_p m_o/M_o} Σ_{a,b} G[2o+m_o, a]
/// G*[2o−m_o, b] e^{j2πκ_q(a−b)/M_i} c_i(a, b)` with `G = U_o h` and `c_i(a, b)` = `δ_{a+b, 2i}`
/// (`a+b` even) or `sinc((a+b)/2 − i)` masked to `|a−b| ≤ lim_i` (`a+b` odd): the discrete
/// Eq. 4 (lags `τ_o = m_oΔ_o`, `τ_i = (a−b)Δ_i`, the output lag pair through `h ⊗ h*`).
///
/// # Exact and approximate
///
/// `K · W_i = W_{h f_i}` (the crate's discrete WDF of the discretely propagated field) holds to
/// rounding for the even pairs of any input; the odd pairs are exact when the lag products of
/// `f_i` are band-limited below `1/(2Δ_i)` along x — input content within `|ν| < 1/(4Δ_i)`, the
/// inner half of the returned ν axis — and decay at the input window's ends (sinc truncation).
/// Measured (`tests/tests/wdf2d.rs`, Gaussian σ = 2.5Δ on 32 samples, window ends at 6.4σ), max
/// error / peak: 2.3e-9 for the identity operator, 3.8e-8 for the band-limited Fresnel
/// propagator (and 1.6e-8 against [`crate::wigner::ops::fresnel_shear`]); relative L2 of the
/// ν-marginal against `|f ⊛ h|²` for the point-sampled RSD kernel: 1.9e-9 (z = 5λ), 1.2e-9
/// (z = 10λ). A broadband random input is far off (0.15): the odd pairs are then not determined. An exact inverse for *every* input does not exist
/// in a usable form: the map from `f f^H` to the alias-free WDF's returned rows is square
/// (`N²` real values either side) but singular for even N and, for odd N, so ill-conditioned
/// (smallest elimination pivot 3.1e-2, 8.9e-3, 1.6e-3, 3.4e-4, 5.4e-5 for N = 5, 7, 9, 11, 13,
/// measured) that an exact K would amplify rounding exponentially with N. The sinc step is the
/// well-conditioned band-limited choice. Kernel aliasing does not enter: the reference is the
/// discrete `h f_i`, whatever `h` is.
///
/// Cost: `n_i M_i` blocks of `O(n_o n_i² + n_o² n_i)` operations each, in parallel (n_i = n_o =
/// 32: a fraction of a second); memory about `8 n_o M_o n_i M_i` bytes (n_i = n_o = 32: 34 MB),
/// estimated and checked before allocating.
///
/// Errors: [`NlosError::Empty`], [`NlosError::ShapeMismatch`] (`h` not
/// `(output.len(), input.len())`), [`NlosError::NonFinite`], [`NlosError::TooLarge`] (estimate
/// above [`WdfKernelOptions::max_bytes`]).
pub fn general_kernel(
    h: ArrayView2<Complex64>,
    input: &Grid1,
    output: &Grid1,
    opts: &WdfKernelOptions,
) -> Result<WdfKernel> {
    check_operator(h, input, output)?;
    let (n_o, n_i) = (output.len(), input.len());
    let o1 = WdfOptions::default();
    let li = layout(n_i, input, &o1)?;
    let lo = layout(n_o, output, &o1)?;
    check_limit(
        "the WDF-domain kernel K",
        estimate_kernel(n_o, n_i, &lo, &li),
        opts.max_bytes,
    )?;
    let (mi, mo) = (li.m_len, lo.m_len);
    let wo = 2 * n_o;
    let g = upsampled_operator(h);
    // e^{j2π j/M_i}, indexed by (κ·m mod M_i).
    let ph: Vec<Complex64> = (0..mi)
        .map(|j| Complex64::cis(2.0 * PI * j as f64 / mi as f64))
        .collect();
    let plan = caches_f64().fft(mo, FftDirection::Forward);
    let scale = 2.0 * lo.d / input.spacing();
    let blk = n_o * mo;
    let mut data = vec![0.0f64; n_i * mi * blk];
    data.par_chunks_mut(blk).enumerate().for_each_init(
        || {
            (
                vec![C0; n_i * n_i],
                vec![C0; wo * n_i],
                vec![C0; mo],
                vec![C0; plan.get_inplace_scratch_len()],
            )
        },
        |(r, pm, buf, scratch), (idx, out)| {
            let (i, q) = (idx / mi, idx % mi);
            let kappa = q as i64 - (mi / 2) as i64;
            unit_wdf_lags(r, i, kappa, n_i, &ph);
            // P = G R.
            mat_mul(pm, &g, r, n_i);
            // Step 3: the WDF of every output row of P G^H.
            let rows = RowTransform {
                fft: &plan,
                mo,
                scale,
            };
            rows.lag_spectra(out, pm, &g, n_o, n_i, buf, scratch);
        },
    );
    let values = Array4::from_shape_vec((n_i, mi, n_o, mo), data)
        .map_err(|e| NlosError::Internal(format!("shape error: {e}")))?
        .permuted_axes([2, 3, 0, 1]);
    Ok(WdfKernel {
        values,
        output: lo.axes,
        input: li.axes,
    })
}

/// `h` must be a finite, non-empty `(output.len(), input.len())` matrix.
fn check_operator(h: ArrayView2<Complex64>, input: &Grid1, output: &Grid1) -> Result<()> {
    let what = "operator matrix h";
    if h.is_empty() {
        return Err(NlosError::Empty { what });
    }
    let (n_o, n_i) = (output.len(), input.len());
    if h.dim() != (n_o, n_i) {
        return Err(NlosError::ShapeMismatch {
            what,
            expected: vec![n_o, n_i],
            got: vec![h.nrows(), h.ncols()],
        });
    }
    check_finite2(what, h)
}

/// `G = U_o h` (`2n_o × n_i`, row-major): the output upsampling applied to each column of `h`.
fn upsampled_operator(h: ArrayView2<Complex64>) -> Vec<Complex64> {
    let (n_o, n_i) = h.dim();
    let mut g = vec![C0; 2 * n_o * n_i];
    for a in 0..n_i {
        let col: Vec<Complex64> = h.column(a).iter().copied().collect();
        for (c, v) in upsample2(&col).into_iter().enumerate() {
            g[c * n_i + a] = v;
        }
    }
    g
}

/// Step 2 for the unit WDF at (i, κ) (Δν factored out of K): the `n_i × n_i` matrix `R` it
/// corresponds to, with `ph[j] = e^{j2πj/M_i}`.
fn unit_wdf_lags(r: &mut [Complex64], i: usize, kappa: i64, n_i: usize, ph: &[Complex64]) {
    let mi = ph.len();
    let lim_i = (2 * i).min(2 * n_i - 1 - 2 * i) as i64;
    for a in 0..n_i {
        for b in 0..n_i {
            let m = a as i64 - b as i64;
            let sum = (a + b) as i64;
            let e = ph[(kappa * m).rem_euclid(mi as i64) as usize];
            r[a * n_i + b] = if sum % 2 == 0 {
                if sum == 2 * i as i64 { e } else { C0 }
            } else if m.abs() <= lim_i {
                // sinc(t) at t = (sum − 2i)/2 = k + 1/2: (−1)^k / (πt).
                let t2 = sum - 2 * i as i64;
                let sign = if (t2 - 1).div_euclid(2) % 2 == 0 {
                    1.0
                } else {
                    -1.0
                };
                e * (2.0 * sign / (PI * t2 as f64))
            } else {
                C0
            };
        }
    }
}

/// `P = G R` (`G`: `rows × n_i`, `R`: `n_i × n_i`, row-major), skipping zero entries of `G`.
fn mat_mul(pm: &mut [Complex64], g: &[Complex64], r: &[Complex64], n_i: usize) {
    for c in 0..g.len() / n_i {
        let grow = &g[c * n_i..(c + 1) * n_i];
        let prow = &mut pm[c * n_i..(c + 1) * n_i];
        prow.fill(C0);
        for (a, &gv) in grow.iter().enumerate() {
            if gv == C0 {
                continue;
            }
            for (pv, &rv) in prow.iter_mut().zip(&r[a * n_i..(a + 1) * n_i]) {
                *pv += gv * rv;
            }
        }
    }
}

/// The lag FFT of step 3: length `mo`, scaled by `scale`.
struct RowTransform<'a> {
    fft: &'a Arc<dyn Fft<f64>>,
    mo: usize,
    scale: f64,
}

impl RowTransform<'_> {
    /// Two output rows per FFT: lag m of row o is `(P G^H)[2o+m, 2o−m]`, Hermitian in m.
    #[allow(clippy::too_many_arguments)]
    fn lag_spectra(
        &self,
        out: &mut [f64],
        pm: &[Complex64],
        g: &[Complex64],
        n_o: usize,
        n_i: usize,
        buf: &mut [Complex64],
        scratch: &mut [Complex64],
    ) {
        let (plan, mo, scale) = (self.fft, self.mo, self.scale);
        let wo = 2 * n_o;
        let lag = |o: usize, m: usize| -> Complex64 {
            let pr = &pm[(2 * o + m) * n_i..(2 * o + m + 1) * n_i];
            let gr = &g[(2 * o - m) * n_i..(2 * o - m + 1) * n_i];
            pr.iter().zip(gr).map(|(p, gv)| p * gv.conj()).sum()
        };
        for o0 in (0..n_o).step_by(2) {
            let o2 = (o0 + 1 < n_o).then_some(o0 + 1);
            let lim = |o: usize| (2 * o).min(wo - 1 - 2 * o);
            let (l1, l2) = (lim(o0), o2.map_or(0, lim));
            buf.fill(C0);
            for m in 0..=l1.max(l2) {
                let y1 = if m <= l1 { lag(o0, m) } else { C0 };
                let y2 = match o2 {
                    Some(o) if m <= l2 => lag(o, m),
                    _ => C0,
                };
                buf[m] = pack(y1, y2);
                if m > 0 {
                    buf[mo - m] = pack(y1.conj(), y2.conj());
                }
            }
            plan.process_with_scratch(buf, scratch);
            for p in 0..mo {
                let v = buf[bin(p, mo)];
                out[o0 * mo + p] = v.re * scale;
                if o2.is_some() {
                    out[(o0 + 1) * mo + p] = v.im * scale;
                }
            }
        }
    }
}
