//! The Wigner Distribution Function (WDF) of 1D complex signals (docs/equations.md §2, paper
//! Eq. 2), with x in metres and ν in cycles per metre:
//! `W_f(x, ν) = ∫ f(x+τ/2) f*(x−τ/2) e^{−j2πντ} dτ`.
//!
//! # Discretisation
//!
//! The lag-doubling form on a working signal `u` of spacing `d`:
//! `W[n, q] = 2d Σ_m u[n+m] u*[n−m] w[m] e^{−j2π q m / M}`, `ν_q = q / (2Md)`, `q ∈ [−⌊M/2⌋, ⌈M/2⌉)`,
//! with samples outside the grid taken as 0 (the lag sum stops at the grid ends: zero padding in x,
//! no wrap-around) and `w ≡ 1` unless a pseudo-WDF lag window is asked for.
//!
//! - **Alias-free (default)**: `u` is the band-limited 2× upsampling of the input `f` (spacing
//!   `d = Δ/2`), computed by zero-padding the length-N DFT of `f` to 2N (for even N the Nyquist bin
//!   is split in halves between `±N/2`), so that `u[2i] = f[i]` (set exactly) and the odd samples
//!   are the trigonometric interpolation of the N samples taken as one period. The ν axis then spans
//!   `[−1/(2Δ), 1/(2Δ))`, the full band of the input, at spacing `1/(MΔ)`. Rows are returned only at
//!   the original samples `x_i = x_0 + iΔ` (the even rows of `u`): the returned grid is the input
//!   grid. A signal that does not vanish at the window edges gets Gibbs ringing in its interpolated
//!   samples near the edges (zero-pad the input if that matters).
//! - **Not alias-free**: `u = f`, `d = Δ`; the ν axis spans only `[−1/(4Δ), 1/(4Δ))`, at spacing
//!   `1/(2MΔ)`: content above `1/(4Δ)` aliases.
//!
//! The lag FFT length `M` is the smallest 2·3·5-smooth length `≥ 2·m_max + 1`, where `m_max` is the
//! largest lag any returned row uses (`N − 1` alias-free, `⌊(N−1)/2⌋` otherwise, capped by the lag
//! window), so lags `±m` never share an FFT bin.
//!
//! Marginals on the returned grid: `Σ_q W[i,q] Δν = |f[i]|²` holds exactly (up to rounding) for any
//! input, in both modes (only the lag `m = 0` survives the ν sum, and `w[0] = 1`). The x-marginal
//! `Σ_i W[i,q] Δ = |F(ν_q)|²`, `F(ν) = Δ Σ_k f[k] e^{−j2πν x_k}`, holds to rounding for signals
//! band-limited within the returned ν span and decaying to ~0 at the window edges (it is not exact
//! for a pseudo-WDF, whose lag window smooths along ν).
//!
//! Each row's lag sum is one FFT of length `M` (the real WDF packs two Hermitian lag sequences into
//! one complex FFT); rows run in parallel with rayon.

use ndarray::{Array1, Array2, ArrayView1, Axis};
use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::FftDirection;

use crate::error::{NlosError, Result};
use crate::math::buffers::caches_f64;
use crate::math::finite::check_finite1;
use crate::propagation::fast_len;
use crate::propagation::grid::Grid1;

/// Largest memory estimate (bytes) a WDF computation may need: 2 GiB.
pub const MAX_WDF_BYTES: u64 = 1 << 31;

/// The sample axes of a discrete WDF: row `i` is at `x_i = x0 + i·dx` (m), column `q` at
/// `ν_q = nu0 + q·dnu` (cycles/m), ν ascending.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WdfAxes {
    /// Position of the first row, x_0 (m).
    pub x0_m: f64,
    /// Row spacing Δx (m).
    pub dx_m: f64,
    /// Frequency of the first column, ν_0 (cycles/m).
    pub nu0_cycles_per_m: f64,
    /// Column spacing Δν (cycles/m).
    pub dnu_cycles_per_m: f64,
}

impl WdfAxes {
    /// Position of row `i` (m).
    pub fn x(&self, i: usize) -> f64 {
        self.x0_m + i as f64 * self.dx_m
    }

    /// Spatial frequency of column `q` (cycles/m).
    pub fn nu(&self, q: usize) -> f64 {
        self.nu0_cycles_per_m + q as f64 * self.dnu_cycles_per_m
    }
}

/// A discrete WDF with its axes: `values[[i, q]]` at `x_i = x0 + i·dx` (m),
/// `ν_q = nu0 + q·dnu` (cycles/m); shape `(n_x, n_nu)`, ν ascending. Values are in units of
/// `|f|²·m` (the WDF of a signal in units `U` has units `U²·m`).
#[derive(Debug, Clone, PartialEq)]
pub struct Wdf {
    /// The WDF samples, shape `(n_x, n_nu)`.
    pub values: Array2<f64>,
    /// Position of the first row, x_0 (m).
    pub x0_m: f64,
    /// Row spacing Δx (m).
    pub dx_m: f64,
    /// Frequency of the first column, ν_0 (cycles/m).
    pub nu0_cycles_per_m: f64,
    /// Column spacing Δν (cycles/m).
    pub dnu_cycles_per_m: f64,
}

impl Wdf {
    fn from_parts(values: Array2<f64>, axes: WdfAxes) -> Self {
        Self {
            values,
            x0_m: axes.x0_m,
            dx_m: axes.dx_m,
            nu0_cycles_per_m: axes.nu0_cycles_per_m,
            dnu_cycles_per_m: axes.dnu_cycles_per_m,
        }
    }

    /// The axes of this WDF.
    pub fn axes(&self) -> WdfAxes {
        WdfAxes {
            x0_m: self.x0_m,
            dx_m: self.dx_m,
            nu0_cycles_per_m: self.nu0_cycles_per_m,
            dnu_cycles_per_m: self.dnu_cycles_per_m,
        }
    }

    /// Position of row `i` (m).
    pub fn x(&self, i: usize) -> f64 {
        self.axes().x(i)
    }

    /// Spatial frequency of column `q` (cycles/m).
    pub fn nu(&self, q: usize) -> f64 {
        self.axes().nu(q)
    }

    /// The ν-marginal `Σ_q W[i, q]·Δν` per row (length n_x), `≈ |f(x_i)|²` (exact on the returned
    /// grid, see the module docs); in units of `|f|²`.
    pub fn nu_marginal(&self) -> Array1<f64> {
        self.values.sum_axis(Axis(1)) * self.dnu_cycles_per_m
    }

    /// The x-marginal `Σ_i W[i, q]·Δx` per column (length n_nu), `≈ |F(ν_q)|²` with
    /// `F(ν) = ∫ f(x) e^{−j2πνx} dx`; in units of `|f|²·m²`.
    pub fn x_marginal(&self) -> Array1<f64> {
        self.values.sum_axis(Axis(0)) * self.dx_m
    }
}

/// Options of the WDF computations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct WdfOptions {
    /// Compute on the band-limited 2× upsampled signal so that the ν axis covers the input's
    /// full band `[−1/(2Δ), 1/(2Δ))` (default true). When false the axis spans only
    /// `[−1/(4Δ), 1/(4Δ))` and higher content aliases.
    pub alias_free: bool,
    /// Pseudo-WDF: a Hann lag window `w(τ) = cos²(πτ/(4LΔ))` for `|τ| < 2LΔ`, where `L` is this
    /// half-length in samples of the input grid (`L ≥ 1`; the lag `τ/2` stays below `LΔ`). It
    /// smooths the WDF along ν, suppressing cross terms; `w(0) = 1` keeps the ν-marginal exact.
    /// `None` (default): the full lag range.
    pub lag_window: Option<usize>,
}

impl Default for WdfOptions {
    fn default() -> Self {
        Self {
            alias_free: true,
            lag_window: None,
        }
    }
}

impl WdfOptions {
    /// Sets [`WdfOptions::alias_free`].
    #[must_use]
    pub fn with_alias_free(mut self, alias_free: bool) -> Self {
        self.alias_free = alias_free;
        self
    }

    /// Sets [`WdfOptions::lag_window`].
    #[must_use]
    pub fn with_lag_window(mut self, lag_window: Option<usize>) -> Self {
        self.lag_window = lag_window;
        self
    }
}

/// The computation layout shared by the time and frequency paths.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    /// Working samples per input sample (2 alias-free, else 1).
    pub(crate) s: usize,
    /// Largest lag used.
    pub(crate) m_max: usize,
    /// Lag FFT length.
    pub(crate) m_len: usize,
    /// Working spacing d (m).
    pub(crate) d: f64,
    /// Lag window, `w[m]` for `m = 0..=m_max`.
    pub(crate) window: Vec<f64>,
    /// True when every window weight is 1 (no lag window).
    pub(crate) unit_window: bool,
    pub(crate) axes: WdfAxes,
}

pub(crate) fn layout(n: usize, grid: &Grid1, opts: &WdfOptions) -> Result<Layout> {
    let s = if opts.alias_free { 2 } else { 1 };
    let d = grid.spacing() / s as f64;
    // Largest lag of any returned row: rows sit at working index s·i of a signal of length s·n.
    let len = s * n;
    let full = (0..n)
        .map(|i| (s * i).min(len - 1 - s * i))
        .max()
        .unwrap_or(0);
    let (m_max, window) = match opts.lag_window {
        None => (full, vec![1.0; full + 1]),
        Some(0) => {
            return Err(NlosError::InvalidParameter {
                name: "lag_window half-length (samples)",
                value: "0".into(),
                range: ">= 1",
            });
        }
        Some(l) => {
            // Half-length in working samples; w(m) = cos²(π m / (2K)) vanishes at |m| = K.
            let k = l.saturating_mul(s);
            let m_max = full.min(k - 1);
            let w = (0..=m_max)
                .map(|m| {
                    let c = (std::f64::consts::PI * m as f64 / (2.0 * k as f64)).cos();
                    c * c
                })
                .collect();
            (m_max, w)
        }
    };
    let m_len = fast_len(2 * m_max + 1);
    let dnu = 1.0 / (2.0 * m_len as f64 * d);
    let q0 = -((m_len / 2) as f64);
    Ok(Layout {
        s,
        m_max,
        m_len,
        d,
        unit_window: window.iter().all(|&w| w == 1.0),
        window,
        axes: WdfAxes {
            x0_m: grid.start(),
            dx_m: grid.spacing(),
            nu0_cycles_per_m: q0 * dnu,
            dnu_cycles_per_m: dnu,
        },
    })
}

fn validate(what: &'static str, signal: ArrayView1<Complex64>, grid: &Grid1) -> Result<()> {
    if signal.is_empty() {
        return Err(NlosError::Empty { what });
    }
    if signal.len() != grid.len() {
        return Err(NlosError::ShapeMismatch {
            what,
            expected: vec![grid.len()],
            got: vec![signal.len()],
        });
    }
    check_finite1(what, signal)
}

fn check_memory(n_x: usize, lay: &Layout, elem_bytes: u64, copies: u64) -> Result<()> {
    let threads = rayon::current_num_threads() as u64;
    let m = lay.m_len as u64;
    let needed = (n_x as u64)
        .saturating_mul(m)
        .saturating_mul(elem_bytes)
        .saturating_mul(copies)
        .saturating_add((n_x as u64).saturating_mul(lay.s as u64 * 2 * 16 * 2))
        .saturating_add(threads.saturating_mul(m).saturating_mul(32));
    if needed > MAX_WDF_BYTES {
        return Err(NlosError::TooLarge {
            what: "the WDF",
            needed_bytes: needed,
            limit_bytes: MAX_WDF_BYTES,
        });
    }
    Ok(())
}

/// Band-limited 2× upsampling by zero-padding the DFT; `u[2i] = f[i]` exactly.
pub(crate) fn upsample2(f: &[Complex64]) -> Vec<Complex64> {
    let n = f.len();
    let mut spec = f.to_vec();
    caches_f64()
        .fft(n, FftDirection::Forward)
        .process(&mut spec);
    let zero = Complex64::new(0.0, 0.0);
    let mut up = vec![zero; 2 * n];
    let half = n.div_ceil(2); // bins 0..half are non-negative frequencies (Nyquist excluded)
    up[..half].copy_from_slice(&spec[..half]);
    let neg_start = n / 2 + 1; // first strictly negative bin
    up[neg_start + n..2 * n].copy_from_slice(&spec[neg_start..n]);
    if n.is_multiple_of(2) {
        let nyq = spec[n / 2] * 0.5;
        up[n / 2] = nyq;
        up[n / 2 + n] = nyq;
    }
    caches_f64()
        .fft(2 * n, FftDirection::Inverse)
        .process(&mut up);
    let scale = 1.0 / n as f64;
    for v in up.iter_mut() {
        *v *= scale;
    }
    for (i, &v) in f.iter().enumerate() {
        up[2 * i] = v;
    }
    up
}

fn working(signal: ArrayView1<Complex64>, lay: &Layout) -> Vec<Complex64> {
    let f: Vec<Complex64> = signal.iter().copied().collect();
    if lay.s == 2 { upsample2(&f) } else { f }
}

/// Adds `factor · a[n+m] b*[n−m] w[m]` into `buf[m mod M]` for every valid lag of row `n`.
fn add_lags(
    buf: &mut [Complex64],
    a: &[Complex64],
    b: &[Complex64],
    n: usize,
    lay: &Layout,
    factor: Complex64,
) {
    let m_len = lay.m_len;
    let lim = n.min(a.len() - 1 - n).min(lay.m_max);
    buf[0] += factor * a[n] * b[n].conj() * lay.window[0];
    for m in 1..=lim {
        let w = factor * lay.window[m];
        buf[m] += w * a[n + m] * b[n - m].conj();
        buf[m_len - m] += w * a[n - m] * b[n + m].conj();
    }
}

/// Lag sequences of the auto-WDF at working rows `n1` and (optionally) `n2`, packed as
/// `r1 + j·r2` into `buf` (unscaled): `r[m] = u[n+m] u*[n−m] w[m]`, `r[M−m] = r[m]*`.
fn auto_lags(buf: &mut [Complex64], u: &[Complex64], n1: usize, n2: Option<usize>, lay: &Layout) {
    let m_len = lay.m_len;
    let last = u.len() - 1;
    let lim1 = n1.min(last - n1).min(lay.m_max);
    let lim2 = n2.map_or(0, |n| n.min(last - n).min(lay.m_max));
    buf[0] = Complex64::new(u[n1].norm_sqr(), n2.map_or(0.0, |n| u[n].norm_sqr()));
    let zero = Complex64::new(0.0, 0.0);
    let top = lim1.max(lim2);
    // p1 + j·p2 and its Hermitian partner conj(p1) + j·conj(p2), without complex products.
    let mut put = |m: usize, p1: Complex64, p2: Complex64| {
        buf[m] = Complex64::new(p1.re - p2.im, p1.im + p2.re);
        buf[m_len - m] = Complex64::new(p1.re + p2.im, p2.re - p1.im);
    };
    let lag = |n: usize, m: usize| {
        let p = u[n + m] * u[n - m].conj();
        if lay.unit_window {
            p
        } else {
            p * lay.window[m]
        }
    };
    match n2 {
        Some(n2) => {
            // Both rows reach lags up to min(lim1, lim2); the longer one goes on alone (the two
            // rows of a pair differ by at most a few lags).
            let both = lim1.min(lim2);
            for m in 1..=both {
                put(m, lag(n1, m), lag(n2, m));
            }
            for m in both + 1..=top {
                if m <= lim1 {
                    put(m, lag(n1, m), zero);
                } else {
                    put(m, zero, lag(n2, m));
                }
            }
        }
        None => {
            for m in 1..=lim1 {
                put(m, lag(n1, m), zero);
            }
        }
    }
    // Lags beyond the row's reach are zero.
    buf[top + 1..m_len - top].fill(zero);
}

/// FFT bin of output column `k` (ν ascending).
pub(crate) fn bin(k: usize, m_len: usize) -> usize {
    (k + m_len - m_len / 2) % m_len
}

/// WDF of a complex 1D signal on `grid` (x in m, ν in cycles/m); see the module docs for the
/// discretisation, the axes returned and the exactness of the marginals.
///
/// Errors: [`NlosError::Empty`], [`NlosError::ShapeMismatch`] (signal length ≠ grid length),
/// [`NlosError::NonFinite`], [`NlosError::InvalidParameter`] (lag window 0),
/// [`NlosError::TooLarge`] (estimate above [`MAX_WDF_BYTES`]).
pub fn wdf(signal: ArrayView1<Complex64>, grid: &Grid1, opts: &WdfOptions) -> Result<Wdf> {
    validate("WDF signal", signal, grid)?;
    let n = signal.len();
    let lay = layout(n, grid, opts)?;
    check_memory(n, &lay, 8, 1)?;
    let u = working(signal, &lay);
    let m_len = lay.m_len;
    let plan = caches_f64().fft(m_len, FftDirection::Forward);
    let scale = Complex64::new(2.0 * lay.d, 0.0);
    let mut values = vec![0.0f64; n * m_len];
    values.par_chunks_mut(2 * m_len).enumerate().for_each_init(
        || {
            (
                vec![Complex64::new(0.0, 0.0); m_len],
                vec![Complex64::new(0.0, 0.0); plan.get_inplace_scratch_len()],
            )
        },
        |(buf, scratch), (pair, out)| {
            let i0 = 2 * pair;
            let two = out.len() == 2 * m_len;
            // Two Hermitian lag sequences r1 + j·r2 (r[−m] = r[m]*): the FFT is R1 + j·R2 with
            // R1, R2 real, and each lag product is computed once for ±m.
            auto_lags(buf, &u, lay.s * i0, two.then(|| lay.s * (i0 + 1)), &lay);
            plan.process_with_scratch(buf, scratch);
            // ν ascending: FFT bins [M − M/2, M) then [0, M − M/2) (an fftshift, no modulo);
            // row i0 takes the real parts, row i0 + 1 the imaginary parts. Plain slice loops
            // (no per-element branch) so that they vectorise.
            let h = m_len / 2;
            let (pos, neg) = buf.split_at(m_len - h);
            let (row1, row2) = out.split_at_mut(m_len);
            let sc = scale.re;
            let (r1_neg, r1_pos) = row1.split_at_mut(h);
            r1_neg.iter_mut().zip(neg).for_each(|(o, v)| *o = v.re * sc);
            r1_pos.iter_mut().zip(pos).for_each(|(o, v)| *o = v.re * sc);
            if two {
                let (r2_neg, r2_pos) = row2.split_at_mut(h);
                r2_neg.iter_mut().zip(neg).for_each(|(o, v)| *o = v.im * sc);
                r2_pos.iter_mut().zip(pos).for_each(|(o, v)| *o = v.im * sc);
            }
        },
    );
    let values = Array2::from_shape_vec((n, m_len), values)
        .map_err(|e| NlosError::Internal(format!("shape error: {e}")))?;
    Ok(Wdf::from_parts(values, lay.axes))
}

/// The slow reference: the continuous WDF of the function `f` (x in m) at the samples of
/// `axes` (`n_x` rows, `n_nu` columns), by the direct lag sum
/// `W(x_i, ν_q) = Δ Σ_{|m| ≤ max_lag} f(x_i + mΔ/2) f*(x_i − mΔ/2) e^{−j2πν_q mΔ}` in f64, with
/// `Δ = axes.dx_m`: the Riemann sum of the WDF integral at lag spacing Δ, which is exact for a
/// field band-limited within `|ν| < 1/(2Δ)` once `max_lag` covers its support — no FFT, no
/// upsampling, no window. The columns must be those of an alias-free [`wdf`] (or any ν axis with
/// `1/(Δν Δ) = M` and `ν_0/Δν` integers): the phases then come from one exact table of length
/// `M`, the lags folded modulo `M`. Cost `n_x (2 max_lag + 1 + n_nu M)` evaluations and products;
/// rows in parallel.
///
/// Errors: [`NlosError::InvalidParameter`] for a ν axis not of that form, or spacings not finite
/// and positive.
pub fn wdf_direct(
    f: impl Fn(f64) -> Complex64 + Sync,
    axes: &WdfAxes,
    n_x: usize,
    n_nu: usize,
    max_lag: usize,
) -> Result<Wdf> {
    crate::error::positive_finite("WDF x spacing (m)", axes.dx_m)?;
    crate::error::positive_finite("WDF ν spacing (cycles/m)", axes.dnu_cycles_per_m)?;
    let m_f = 1.0 / (axes.dnu_cycles_per_m * axes.dx_m);
    let q0_f = axes.nu0_cycles_per_m / axes.dnu_cycles_per_m;
    let integral = |v: f64| (v - v.round()).abs() <= 1e-9 * v.abs().max(1.0);
    if !((1.0..1e8).contains(&m_f) && integral(m_f) && integral(q0_f)) {
        return Err(NlosError::InvalidParameter {
            name: "ν axis of the direct WDF",
            value: format!(
                "Δν = {}, ν0 = {} cycles/m at Δ = {} m",
                axes.dnu_cycles_per_m, axes.nu0_cycles_per_m, axes.dx_m
            ),
            range: "1/(Δν Δ) and ν0/Δν integers (the axes of an alias-free WDF)",
        });
    }
    let (m_len, q0) = (m_f.round() as usize, q0_f.round() as i64);
    let d = axes.dx_m;
    let table: Vec<Complex64> = (0..m_len)
        .map(|r| Complex64::cis(-std::f64::consts::TAU * r as f64 / m_len as f64))
        .collect();
    let lag = max_lag as i64;
    let rows: Vec<Vec<f64>> = (0..n_x)
        .into_par_iter()
        .map(|i| {
            let x = axes.x(i);
            let mut folded = vec![Complex64::new(0.0, 0.0); m_len];
            for m in -lag..=lag {
                let h = m as f64 * d / 2.0;
                folded[m.rem_euclid(m_len as i64) as usize] += f(x + h) * f(x - h).conj();
            }
            (0..n_nu)
                .map(|q| {
                    let k = (q0 + q as i64).rem_euclid(m_len as i64) as usize;
                    let s: Complex64 = folded
                        .iter()
                        .enumerate()
                        .map(|(r, v)| v * table[(k * r) % m_len])
                        .sum();
                    s.re * d
                })
                .collect()
        })
        .collect();
    let values = Array2::from_shape_fn((n_x, n_nu), |(i, q)| rows[i][q]);
    Ok(Wdf::from_parts(values, *axes))
}

/// Cross-WDF `W_fg(x, ν) = ∫ f(x+τ/2) g*(x−τ/2) e^{−j2πντ} dτ` (complex; x in m, ν in
/// cycles/m), discretised as [`wdf`] (same axes for the same length and options). It satisfies
/// `W_fg = conj(W_gf)` and `W_ff = W_f`. Returns the values, shape `(n_x, n_nu)`, and the axes.
///
/// Errors: as [`wdf`], plus [`NlosError::ShapeMismatch`] when `f` and `g` differ in length.
pub fn cross_wdf(
    f: ArrayView1<Complex64>,
    g: ArrayView1<Complex64>,
    grid: &Grid1,
    opts: &WdfOptions,
) -> Result<(Array2<Complex64>, WdfAxes)> {
    validate("cross-WDF signal f", f, grid)?;
    if g.len() != f.len() {
        return Err(NlosError::ShapeMismatch {
            what: "cross-WDF signal g",
            expected: vec![f.len()],
            got: vec![g.len()],
        });
    }
    validate("cross-WDF signal g", g, grid)?;
    let n = f.len();
    let lay = layout(n, grid, opts)?;
    check_memory(n, &lay, 16, 1)?;
    let (a, b) = (working(f, &lay), working(g, &lay));
    let m_len = lay.m_len;
    let plan = caches_f64().fft(m_len, FftDirection::Forward);
    let scale = Complex64::new(2.0 * lay.d, 0.0);
    let mut values = vec![Complex64::new(0.0, 0.0); n * m_len];
    values.par_chunks_mut(m_len).enumerate().for_each_init(
        || {
            (
                vec![Complex64::new(0.0, 0.0); m_len],
                vec![Complex64::new(0.0, 0.0); plan.get_inplace_scratch_len()],
            )
        },
        |(buf, scratch), (i, out)| {
            buf.fill(Complex64::new(0.0, 0.0));
            add_lags(buf, &a, &b, lay.s * i, &lay, scale);
            plan.process_with_scratch(buf, scratch);
            for (k, o) in out.iter_mut().enumerate() {
                *o = buf[bin(k, m_len)];
            }
        },
    );
    let values = Array2::from_shape_vec((n, m_len), values)
        .map_err(|e| NlosError::Internal(format!("shape error: {e}")))?;
    Ok((values, lay.axes))
}

/// WDF from the frequency representation (paper Eq. 2, second form), an independent path to
/// [`wdf`]: `W(x, ν) = ∫ F(ν+ξ/2) F*(ν−ξ/2) e^{j2πxξ} dξ`, with `F(ν) = Δ Σ_k f[k] e^{−j2πν x_k}`
/// taken on `|ν| ≤ 1/(2Δ)` (the band-limited reading of the samples; half weight at the band
/// edges) and 0 outside. `F` is sampled at `δ = 1/(2MΔ)` by one zero-padded FFT of length `2M`;
/// each column's sum over `ξ = 2kδ` is one inverse FFT of length `M` whose outputs fall exactly on
/// the input grid. Returns the same samples `(x_i, ν_q)` as [`wdf`] with the same options.
///
/// It equals [`wdf`] (to rounding) for signals band-limited within the returned ν span and
/// decaying to ~0 at the window edges; unlike [`wdf`] with `alias_free = false` it never aliases.
///
/// Errors: as [`wdf`]; [`NlosError::OptionNotSupported`] for a lag window (pseudo-WDF).
pub fn wdf_from_spectrum(
    signal: ArrayView1<Complex64>,
    grid: &Grid1,
    opts: &WdfOptions,
) -> Result<Wdf> {
    validate("WDF signal", signal, grid)?;
    if opts.lag_window.is_some() {
        return Err(NlosError::OptionNotSupported {
            function: "wdf_from_spectrum",
            option: "a lag window (pseudo-WDF)",
            instead: "use wdf",
        });
    }
    let n = signal.len();
    let lay = layout(n, grid, opts)?;
    check_memory(n, &lay, 8, 2)?;
    let m_len = lay.m_len;
    let p_len = 2 * m_len;
    let dx = grid.spacing();
    let x0 = grid.start();
    let delta = 1.0 / (p_len as f64 * dx);
    // Spectrum at ν = pδ, p ∈ [−M, M], stored at index p + M.
    let mut padded = vec![Complex64::new(0.0, 0.0); p_len];
    for (p, &v) in padded.iter_mut().zip(signal.iter()) {
        *p = v;
    }
    caches_f64()
        .fft(p_len, FftDirection::Forward)
        .process(&mut padded);
    let spec: Vec<Complex64> = (0..=p_len)
        .map(|idx| {
            let p = idx as i64 - m_len as i64;
            let nu = p as f64 * delta;
            let edge = if idx == 0 || idx == p_len { 0.5 } else { 1.0 };
            let phase = Complex64::cis(-std::f64::consts::TAU * nu * x0);
            padded[p.rem_euclid(p_len as i64) as usize] * phase * (dx * edge)
        })
        .collect();
    // e^{j4π x0 kδ} for k ∈ [−M, M], at index k + M.
    let shift: Vec<Complex64> = (0..=p_len)
        .map(|idx| {
            let k = idx as f64 - m_len as f64;
            Complex64::cis(2.0 * std::f64::consts::TAU * x0 * k * delta)
        })
        .collect();
    let plan = caches_f64().fft(m_len, FftDirection::Inverse);
    let q0 = -((m_len / 2) as i64);
    let s = lay.s as i64;
    let mm = m_len as i64;
    let columns: Vec<Vec<f64>> = (0..m_len)
        .into_par_iter()
        .map_init(
            || {
                (
                    vec![Complex64::new(0.0, 0.0); m_len],
                    vec![Complex64::new(0.0, 0.0); plan.get_inplace_scratch_len()],
                )
            },
            |(buf, scratch), col| {
                buf.fill(Complex64::new(0.0, 0.0));
                let c = s * (col as i64 + q0);
                let k_max = mm - c.abs();
                for k in -k_max..=k_max {
                    let a = spec[(c + k + mm) as usize];
                    let b = spec[(c - k + mm) as usize];
                    buf[k.rem_euclid(mm) as usize] +=
                        a * b.conj() * shift[(k + mm) as usize] * (2.0 * delta);
                }
                plan.process_with_scratch(buf, scratch);
                buf[..n].iter().map(|v| v.re).collect()
            },
        )
        .collect();
    let values = Array2::from_shape_fn((n, m_len), |(i, q)| columns[q][i]);
    Ok(Wdf::from_parts(values, lay.axes))
}

/// Analytic signal of a real sequence (one-sided spectrum): the DFT with negative-frequency bins
/// zeroed and positive ones doubled (DC and, for even length, Nyquist kept), inverted. Its real
/// part is `x`; its WDF has (for content away from DC and Nyquist) no energy at `ν < 0` and no
/// cross terms between `±ν`. An empty input gives an empty output.
pub fn analytic_signal(x: ArrayView1<f64>) -> Array1<Complex64> {
    let n = x.len();
    if n == 0 {
        return Array1::zeros(0);
    }
    let mut spec: Vec<Complex64> = x.iter().map(|&v| Complex64::new(v, 0.0)).collect();
    caches_f64()
        .fft(n, FftDirection::Forward)
        .process(&mut spec);
    for (p, v) in spec.iter_mut().enumerate() {
        let is_edge = p == 0 || (n.is_multiple_of(2) && p == n / 2);
        if is_edge {
            continue;
        }
        *v *= if p < n.div_ceil(2) { 2.0 } else { 0.0 };
    }
    caches_f64()
        .fft(n, FftDirection::Inverse)
        .process(&mut spec);
    let scale = 1.0 / n as f64;
    Array1::from_iter(spec.into_iter().map(|v| v * scale))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upsampling_keeps_samples_and_interpolates_tones() {
        for n in [7usize, 8] {
            let f: Vec<Complex64> = (0..n)
                .map(|k| Complex64::cis(std::f64::consts::TAU * 2.0 * k as f64 / n as f64))
                .collect();
            let u = upsample2(&f);
            for (j, v) in u.iter().enumerate() {
                let e = Complex64::cis(std::f64::consts::TAU * 2.0 * j as f64 / (2 * n) as f64);
                assert!((v - e).norm() < 1e-13, "n {n} j {j}: {v} vs {e}");
            }
        }
    }

    #[test]
    fn fft_length_covers_lags() {
        let g = Grid1::centered(10, 1.0).unwrap();
        let lay = layout(10, &g, &WdfOptions::default()).unwrap();
        assert_eq!(lay.m_max, 9);
        assert_eq!(lay.m_len, 20);
        let lay = layout(
            10,
            &g,
            &WdfOptions::default()
                .with_alias_free(false)
                .with_lag_window(None),
        )
        .unwrap();
        assert_eq!((lay.m_max, lay.m_len), (4, 9));
    }
}
