//! Special functions in `f64`: Fresnel integrals, Bessel functions `J_n`, `Y_n` (n = 0, 1), Hankel
//! functions `H_n^(1)` (plain and phase-reduced), modified Bessel functions `K_n` (plain and
//! exponentially scaled), and Gauss–Legendre quadrature rules.
//!
//! Accuracy target: relative error ≤ 1e-13 (absolute ≤ 1e-15, relative to the envelope, next to a
//! zero of an oscillating function) against high-precision references over `x ∈ [1e-8, 1e7]`
//! (Fresnel over `[-1e6, 1e6]`); the tests at the end of this file check it against a table
//! computed with mpmath.
//!
//! Methods, with the source of each formula (A&S = Abramowitz & Stegun, *Handbook of Mathematical
//! Functions*, 1964; DLMF = NIST Digital Library of Mathematical Functions; NR = Press et al.,
//! *Numerical Recipes*, 3rd ed., 2007):
//!
//! * `J_0, J_1, Y_0, Y_1`:
//!   - `|x| < 2`: ascending power series (A&S 9.1.10 / DLMF 10.2.2 for `J`; A&S 9.1.13, 9.1.11 /
//!     DLMF 10.8.2, 10.8.1 for `Y`);
//!   - `2 ≤ |x| < 25`: Miller's backward recurrence `J_{k−1} = (2k/x) J_k − J_{k+1}` (recurrence
//!     A&S 9.1.27; algorithm A&S §9.12, NR §6.5), normalised with `1 = J_0 + 2 Σ J_{2k}`
//!     (DLMF 10.12.4); `Y_0`, `Y_1` from Neumann's series in the same `J_k` (A&S §9.1,
//!     9.1.88–9.1.89);
//!   - `|x| ≥ 25`: Hankel's asymptotic expansion `H_ν^(1)(x) ~ √(2/(πx)) e^{iω} (P + iQ)`,
//!     `ω = x − νπ/2 − π/4` (A&S 9.2.5–9.2.10 / DLMF 10.17.3), summed until the terms are below
//!     1e-17 (the smallest term is ≈ e^{−2x} < 2e-22 there).
//! * `H_n^(1) = J_n + iY_n`; the phase-reduced `H_n^(1)(x) e^{−ix}` is `(J_n + iY_n)(cos x − i sin x)`
//!   for `x < 25` and `√(2/(πx)) e^{−i(2n+1)π/4} (P + iQ)` (no `e^{ix}` evaluated) for `x ≥ 25`.
//! * `K_0, K_1`:
//!   - `x < 1.5`: ascending series (A&S 9.6.13 and 9.6.11 / DLMF 10.31.1–10.31.2);
//!   - `x ≥ 1.5`: the trapezoidal rule (step 1/4) on the integral representation
//!     `K_ν(x) = ∫_0^∞ e^{−x cosh t} cosh(νt) dt` (DLMF 10.32.9), rewritten with
//!     `s = √(2x) sinh(t/2)` as `e^x K_0(x) = √(2/x) ∫_0^∞ e^{−s²} (1 + s²/(2x))^{−1/2} ds` and
//!     `e^x K_1(x) = √(2/x) ∫_0^∞ e^{−s²} (1 + s²/x)(1 + s²/(2x))^{−1/2} ds`; the integrand is
//!     analytic in the strip `|Im s| < √(2x)`, so the rule converges exponentially (Trefethen &
//!     Weideman, "The exponentially convergent trapezoidal rule", SIAM Review 56, 2014); the error is
//!     below 2e-16 for `x ≥ 1.5`.
//! * Fresnel `C`, `S`: power series (DLMF 7.6.4, 7.6.6) for `|x| < 1.5`; beyond,
//!   `C + iS = ((1+i)/2) erf ζ`, `ζ = (√π/2)(1−i)x` (DLMF §7.5), with `erfc ζ` from the even form
//!   of its continued fraction (DLMF 7.9.2) evaluated by the modified Lentz method as in NR §6.8
//!   (`frenel`): `C + iS = (1+i)/2 · [1 − (1−i) x e^{iπx²/2} F]`,
//!   `F = 1/(1−iπx² −) 1·2/(5−iπx² −) 3·4/(9−iπx² −) …`, with the phase `πx²/2` reduced exactly
//!   (`x² = hi + lo` by a fused multiply–add, `hi` reduced mod 4).
//! * Gauss–Legendre: Newton's iteration on `P_n` (three-term recurrence A&S 22.7.10, derivative
//!   A&S 22.8.5) from Tricomi's initial guess `x_k ≈ (1 − (n−1)/(8n³)) cos(π(4k−1)/(4n+2))`
//!   (Tricomi 1950; cf. A&S 22.16.6), weights `w = 2/((1−x²) P_n'(x)²)` (A&S 25.4.29); the final
//!   evaluation of each node runs the recurrence in double-double arithmetic.
//!
//! Equation numbers are given for orientation; every formula above was also checked numerically
//! against mpmath (to ~40 digits) when this module was written.

use num_complex::Complex64;
use std::f64::consts::{FRAC_2_PI, FRAC_PI_2, PI};

/// Euler's constant γ (DLMF 5.2.3), 0.57721566490153286060651209…
const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;

/// Below this |x| the J/Y power series is used; from it on, Miller's recurrence.
const JY_SERIES_MAX: f64 = 2.0;
/// From this x on, Hankel's asymptotic expansion is used for J, Y and H.
const JY_ASYMPTOTIC_MIN: f64 = 25.0;
/// Below this x the K power series is used; from it on, the trapezoidal rule.
const K_SERIES_MAX: f64 = 1.5;
/// Below this |x| the Fresnel power series is used; from it on, the continued fraction.
const FRESNEL_SERIES_MAX: f64 = 1.5;
/// Beyond this |x|, `C` and `S` equal ±1/2 to within half an ulp (the next term is ≈ 1/(π x)).
const FRESNEL_LIMIT: f64 = 1e16;

/// Size of the reciprocal tables (covers the Miller start index and the asymptotic series).
const TABLE_LEN: usize = 128;

/// `INV[k] = 1/k` (`INV[0] = 0`), to keep divisions out of the inner loops.
const INV: [f64; TABLE_LEN] = {
    let mut t = [0.0; TABLE_LEN];
    let mut k = 1;
    while k < TABLE_LEN {
        t[k] = 1.0 / k as f64;
        k += 1;
    }
    t
};

/// `Y1C[k] = (2k+1)/(k(k+1)) = 1/k + 1/(k+1)` for `k ≥ 1`, `Y1C[0] = 0`: the coefficients of the
/// Neumann series of `Y_1` (A&S 9.1.89).
const Y1C: [f64; TABLE_LEN] = {
    let mut t = [0.0; TABLE_LEN];
    let mut k = 1;
    while k < TABLE_LEN {
        t[k] = (2 * k + 1) as f64 / (k * (k + 1)) as f64;
        k += 1;
    }
    t
};

/// Trapezoidal-rule step for the K integrals.
const K_TRAP_STEP: f64 = 0.25;

/// `e^{−s_j²}` at the nodes `s_j = j/4`, `j = 1..=25` (correctly rounded, from mpmath
/// `exp(-(mpf(j)/4)**2)` at 40 digits); `e^{−(26/4)²} ≈ 4e-19` is negligible.
const K_TRAP_WEIGHTS: [f64; 25] = [
    0.9394130628134758,
    0.7788007830714049,
    0.569782824730923,
    0.36787944117144233,
    0.2096113871510978,
    0.10539922456186433,
    0.04677062238395898,
    0.01831563888873418,
    0.006329715427485747,
    0.0019304541362277093,
    0.0005195746821548384,
    0.00012340980408667956,
    2.586810022265412e-05,
    4.785117392129009e-06,
    7.811489408304491e-07,
    1.1253517471925912e-07,
    1.4307241918567688e-08,
    1.6052280551856116e-09,
    1.5893910094516368e-10,
    1.3887943864964021e-11,
    1.0709232382508077e-12,
    7.287724095819692e-14,
    4.37661850287085e-15,
    2.3195228302435696e-16,
    1.0848552640429378e-17,
];

// ---------------------------------------------------------------------------------------------
// Fresnel integrals
// ---------------------------------------------------------------------------------------------

/// Fresnel integrals `C(x) = ∫_0^x cos(π t²/2) dt` and `S(x) = ∫_0^x sin(π t²/2) dt`, returned as
/// `(C, S)`, for any finite `x` (both are odd functions; `±∞` gives the limits `±1/2`, NaN gives NaN).
///
/// Power series (DLMF 7.6.4, 7.6.6) for `|x| < 1.5`, the continued fraction of NR §6.8 (modified
/// Lentz) beyond, with the phase `πx²/2` reduced exactly so that large `|x|` stays accurate.
pub fn fresnel_cs(x: f64) -> (f64, f64) {
    if x.is_nan() {
        return (f64::NAN, f64::NAN);
    }
    let ax = x.abs();
    let (c, s) = if ax < FRESNEL_SERIES_MAX {
        fresnel_series(ax)
    } else if ax < FRESNEL_LIMIT {
        fresnel_cf(ax)
    } else {
        (0.5, 0.5)
    };
    if x < 0.0 { (-c, -s) } else { (c, s) }
}

/// Power series (DLMF 7.6.4, 7.6.6), written with `t = πx²/2`:
/// `C = x Σ_{n even} (−1)^{n/2} tⁿ/(n!(2n+1))`, `S = x Σ_{n odd} (−1)^{(n−1)/2} tⁿ/(n!(2n+1))`.
fn fresnel_series(x: f64) -> (f64, f64) {
    let t = FRAC_PI_2 * x * x;
    // term = (−1)^{⌊n/2⌋} tⁿ/n!
    let mut term = 1.0;
    let mut c = 1.0;
    let mut s = 0.0;
    let mut n = 1;
    while n < 60 {
        // odd n: sign unchanged
        term *= t * INV[n];
        s += term * INV[2 * n + 1];
        // even n + 1: sign flips
        term *= -t * INV[n + 1];
        c += term * INV[2 * n + 3];
        if term.abs() < 1e-17 * c.abs() {
            break;
        }
        n += 2;
    }
    (x * c, x * s)
}

/// `(cos(πx²/2), sin(πx²/2))` with the phase reduced exactly: `x² = hi + lo` exactly (fused
/// multiply–add), `hi` reduced modulo 4 exactly, so the phase error is a few ulps of π, not of πx²/2.
fn cos_sin_half_pi_x2(x: f64) -> (f64, f64) {
    let hi = x * x;
    let lo = x.mul_add(x, -hi);
    // hi − 4·round(hi/4) is exact (|result| ≤ 2, both operands multiples of the result's ulp).
    let r = hi - 4.0 * (0.25 * hi).round();
    let (s, c) = (FRAC_PI_2 * (r + lo)).sin_cos();
    (c, s)
}

/// Continued fraction for `|x| ≥ 1.5` (NR §6.8, `frenel`): with `z = (1−i)√π x/2`,
/// `erfc z = (2z/√π) e^{−z²} / (2z²+1 −) 1·2/(2z²+5 −) 3·4/(2z²+9 −) …` (the even form of the
/// continued fraction DLMF 7.9.2), `2z² = −iπx²`, and `C + iS = (1+i)/2 · (1 − erfc z)`
/// (DLMF §7.5).
fn fresnel_cf(x: f64) -> (f64, f64) {
    let pix2 = PI * x * x;
    // Modified Lentz (NR §5.2) for F = 1/(b0 + a1/(b1 + a2/(b2 + …))), b_k = 4k + 1 − iπx²,
    // a_k = −(2k−1)(2k).
    let mut b = Complex64::new(1.0, -pix2);
    let mut d = b.inv();
    let mut h = d;
    // First step done by hand: c_1 = b_1 (Lentz's c_0 = ∞).
    let mut cc = Complex64::new(0.0, 0.0);
    let mut n = -1.0_f64;
    for k in 0..200 {
        n += 2.0;
        let a = -n * (n + 1.0);
        b.re += 4.0;
        d = (d * a + b).inv();
        cc = if k == 0 { b } else { b + a / cc };
        let del = cc * d;
        h *= del;
        if (del.re - 1.0).abs() + del.im.abs() < 1e-15 {
            break;
        }
    }
    // erfc z = (1−i) x e^{iπx²/2} F
    let (cp, sp) = cos_sin_half_pi_x2(x);
    let erfc = Complex64::new(x, -x) * Complex64::new(cp, sp) * h;
    let cs = Complex64::new(0.5, 0.5) * (Complex64::new(1.0, 0.0) - erfc);
    (cs.re, cs.im)
}

// ---------------------------------------------------------------------------------------------
// Bessel J, Y and Hankel H
// ---------------------------------------------------------------------------------------------

/// Bessel function of the first kind of order 0, `J_0(x)`, for any finite `x` (even; `J_0(±∞) = 0`).
pub fn bessel_j0(x: f64) -> f64 {
    j01(x.abs()).0
}

/// Bessel function of the first kind of order 1, `J_1(x)`, for any finite `x` (odd; `J_1(±∞) = 0`).
pub fn bessel_j1(x: f64) -> f64 {
    let j1 = j01(x.abs()).1;
    if x < 0.0 { -j1 } else { j1 }
}

/// Bessel function of the second kind of order 0, `Y_0(x)`, for `x > 0`; NaN for `x ≤ 0` or NaN.
pub fn bessel_y0(x: f64) -> f64 {
    jy01(x)[2]
}

/// Bessel function of the second kind of order 1, `Y_1(x)`, for `x > 0`; NaN for `x ≤ 0` or NaN.
pub fn bessel_y1(x: f64) -> f64 {
    jy01(x)[3]
}

/// Hankel function of the first kind of order 0, `H_0^(1)(x) = J_0(x) + i Y_0(x)`, for `x > 0`
/// (NaN + NaN·i for `x ≤ 0` or NaN).
pub fn hankel1_0(x: f64) -> Complex64 {
    let v = jy01(x);
    Complex64::new(v[0], v[2])
}

/// Hankel function of the first kind of order 1, `H_1^(1)(x) = J_1(x) + i Y_1(x)`, for `x > 0`
/// (NaN + NaN·i for `x ≤ 0` or NaN).
pub fn hankel1_1(x: f64) -> Complex64 {
    let v = jy01(x);
    Complex64::new(v[1], v[3])
}

/// Phase-reduced Hankel function `H_0^(1)(x) e^{−ix}`, `x > 0` (NaN + NaN·i for `x ≤ 0` or NaN).
///
/// Slowly varying for large `x` (≈ `√(2/(πx)) e^{−iπ/4}`), so that a caller can multiply by `e^{ix}`
/// computed from an exactly reduced phase. For `x ≥ 25` it is evaluated as
/// `√(2/(πx)) e^{−iπ/4} (P_0 + iQ_0)` from Hankel's expansion without forming `e^{ix}`, so it is
/// accurate for any large `x` (e.g. 1e7 and beyond).
pub fn hankel1_0_scaled(x: f64) -> Complex64 {
    hankel1_scaled(x, 0)
}

/// Phase-reduced Hankel function `H_1^(1)(x) e^{−ix}`, `x > 0` (NaN + NaN·i for `x ≤ 0` or NaN).
///
/// As [`hankel1_0_scaled`], with the asymptotic form `√(2/(πx)) e^{−3iπ/4} (P_1 + iQ_1)` for `x ≥ 25`.
pub fn hankel1_1_scaled(x: f64) -> Complex64 {
    hankel1_scaled(x, 1)
}

/// `H_n^(1)(x) e^{−ix}` for n = 0, 1.
fn hankel1_scaled(x: f64, n: usize) -> Complex64 {
    if x.is_nan() || x <= 0.0 {
        return Complex64::new(f64::NAN, f64::NAN);
    }
    if x < JY_ASYMPTOTIC_MIN {
        let v = jy01(x);
        let (s, c) = x.sin_cos();
        return Complex64::new(v[n], v[n + 2]) * Complex64::new(c, -s);
    }
    // e^{−i(2n+1)π/4} √(2/(πx)) = (1/√(πx)) × (1 − i) for n = 0, (−1 − i) for n = 1.
    let b = 1.0 / (PI * x).sqrt();
    if n == 0 {
        let (p, q) = hankel_pq(0.0, x);
        Complex64::new(b * (p + q), b * (q - p))
    } else {
        let (p, q) = hankel_pq(4.0, x);
        Complex64::new(b * (q - p), -b * (p + q))
    }
}

/// `(J_0(x), J_1(x))` for `x ≥ 0` (or NaN).
#[inline]
fn j01(x: f64) -> (f64, f64) {
    if x < JY_SERIES_MAX {
        let s = jy_series::<false>(x);
        (s[0], s[1])
    } else if x < JY_ASYMPTOTIC_MIN {
        let s = jy_miller::<false>(x);
        (s[0], s[1])
    } else if x.is_finite() {
        let s = jy_asymptotic(x);
        (s[0], s[1])
    } else if x.is_nan() {
        (f64::NAN, f64::NAN)
    } else {
        (0.0, 0.0)
    }
}

/// `[J_0, J_1, Y_0, Y_1](x)` for `x > 0`; all NaN for `x ≤ 0` or NaN; zeros for `x = +∞`.
#[inline]
fn jy01(x: f64) -> [f64; 4] {
    if x.is_nan() || x <= 0.0 {
        [f64::NAN; 4]
    } else if x < JY_SERIES_MAX {
        jy_series::<true>(x)
    } else if x < JY_ASYMPTOTIC_MIN {
        jy_miller::<true>(x)
    } else if x.is_finite() {
        jy_asymptotic(x)
    } else {
        [0.0; 4]
    }
}

/// Ascending series, `0 ≤ x < 2`, with `q = x²/4`, `t0_k = (−q)^k/(k!)²`, `t1_k = (−q)^k/(k!(k+1)!)`:
/// `J_0 = Σ t0_k`, `J_1 = (x/2) Σ t1_k` (A&S 9.1.10);
/// `Y_0 = (2/π)[(ln(x/2)+γ) J_0 − Σ_{k≥1} H_k t0_k]` (A&S 9.1.13);
/// `Y_1 = −2/(πx) + (2/π)(ln(x/2)+γ) J_1 − (x/(2π)) Σ_{k≥0} (H_k + H_{k+1}) t1_k` (A&S 9.1.11 with
/// `ψ(k+1) = H_k − γ`), `H_k` the harmonic numbers.
#[inline]
fn jy_series<const WANT_Y: bool>(x: f64) -> [f64; 4] {
    let q = 0.25 * x * x;
    let mut t0 = 1.0;
    let mut t1 = 1.0;
    let mut s0 = 1.0;
    let mut s1 = 1.0;
    // Σ_{k≥1} H_k t0_k and Σ_{k≥0} (H_k + H_{k+1}) t1_k
    let mut h = 0.0;
    let mut sy0 = 0.0;
    let mut sy1 = 1.0; // k = 0: H_0 + H_1 = 1
    let mut k = 1;
    while k < 40 {
        let ik = INV[k];
        t0 *= -q * ik * ik;
        t1 *= -q * ik * INV[k + 1];
        s0 += t0;
        s1 += t1;
        if WANT_Y {
            h += ik;
            sy0 += h * t0;
            sy1 += (2.0 * h + INV[k + 1]) * t1;
        }
        if t0.abs() < 1e-17 * s0.abs() && t1.abs() < 1e-17 * s1.abs() {
            break;
        }
        k += 1;
    }
    let j0 = s0;
    let j1 = 0.5 * x * s1;
    if !WANT_Y {
        return [j0, j1, 0.0, 0.0];
    }
    let l = (0.5 * x).ln() + EULER_GAMMA;
    let y0 = FRAC_2_PI * (l * j0 - sy0);
    let y1 = -FRAC_2_PI / x + FRAC_2_PI * l * j1 - (0.5 / PI) * x * sy1;
    [j0, j1, y0, y1]
}

/// Miller's backward recurrence, `2 ≤ x < 25` (A&S 9.12, NR §6.5): start at `f_{N+1} = 0`,
/// `f_N = 1` with an even `N ≈ 1.4x + 28` (checked to give full double precision), recur
/// `f_{k−1} = (2k/x) f_k − f_{k+1}` (A&S 9.1.27) down to `k = 1`, normalise by
/// `J_0 + 2 Σ_{k≥1} J_{2k} = 1` (DLMF 10.12.4), and sum the Neumann series
/// `(π/2) Y_0 = (ln(x/2)+γ) J_0 − 2 Σ_{k≥1} (−1)^k J_{2k}/k` (A&S 9.1.88),
/// `(π/2) Y_1 = −J_0/x + (ln(x/2)+γ−1) J_1 − Σ_{k≥1} (−1)^k (2k+1)/(k(k+1)) J_{2k+1}` (A&S 9.1.89).
#[inline]
fn jy_miller<const WANT_Y: bool>(x: f64) -> [f64; 4] {
    let mut m = (0.7 * x) as usize + 14; // N = 2m ≤ 62 for x < 25
    let two_over_x = 2.0 / x;
    let mut fp = 0.0; // f_{2m+1}
    let mut f = 1.0; // f_{2m}
    let mut sum_even = 0.0; // Σ_{k≥1} f_{2k}
    let mut sy0 = 0.0; // Σ_{k≥1} (−1)^k f_{2k}/k
    let mut sy1 = 0.0; // Σ_{k≥1} (−1)^k (2k+1)/(k(k+1)) f_{2k+1}
    let mut sign = if m.is_multiple_of(2) { 1.0 } else { -1.0 }; // (−1)^m
    while m >= 1 {
        // here f = f_{2m}, fp = f_{2m+1}
        sum_even += f;
        if WANT_Y {
            sy0 += sign * INV[m] * f;
        }
        let fm = (2 * m) as f64 * two_over_x * f - fp; // f_{2m−1} = f_{2(m−1)+1}
        if WANT_Y {
            sy1 -= sign * Y1C[m - 1] * fm; // sign (−1)^{m−1}; Y1C[0] = 0
        }
        let fmm = (2 * m - 1) as f64 * two_over_x * fm - f; // f_{2m−2}
        fp = fm;
        f = fmm;
        sign = -sign;
        m -= 1;
    }
    let norm = 1.0 / (f + 2.0 * sum_even);
    let j0 = f * norm;
    let j1 = fp * norm;
    if !WANT_Y {
        return [j0, j1, 0.0, 0.0];
    }
    let l = (0.5 * x).ln() + EULER_GAMMA;
    let y0 = FRAC_2_PI * (l * j0 - 2.0 * sy0 * norm);
    let y1 = FRAC_2_PI * (-j0 / x + (l - 1.0) * j1 - sy1 * norm);
    [j0, j1, y0, y1]
}

/// `P(ν, x)` and `Q(ν, x)` of Hankel's expansion for `mu = 4ν²` (A&S 9.2.9–9.2.10, DLMF 10.17.1–3):
/// `Σ_k i^k a_k(ν)/x^k = P + iQ`, `a_k(ν)/x^k = a_{k−1}(ν)/x^{k−1} · (μ − (2k−1)²)/(8kx)`, summed
/// until a term is below 1e-17 (at most 120 terms; for `x ≥ 25` the terms shrink until `k ≈ 2x`).
#[inline]
fn hankel_pq(mu: f64, x: f64) -> (f64, f64) {
    let inv8x = 0.125 / x;
    // t holds (−1)^{⌊k/2⌋} a_k/x^k, so that P = Σ_{k even} t and Q = Σ_{k odd} t.
    let mut t = 1.0;
    let mut p = 1.0;
    let mut q = 0.0;
    let mut k = 1;
    while k + 1 < TABLE_LEN {
        let a = (2 * k - 1) as f64;
        t *= (mu - a * a) * inv8x * INV[k];
        q += t;
        let a = (2 * k + 1) as f64;
        t *= -(mu - a * a) * inv8x * INV[k + 1];
        p += t;
        if t.abs() < 1e-17 {
            break;
        }
        k += 2;
    }
    (p, q)
}

/// `[J_0, J_1, Y_0, Y_1](x)` from Hankel's expansion, finite `x ≥ 25` (A&S 9.2.5–9.2.6):
/// `J_ν = √(2/(πx)) (P cos ω − Q sin ω)`, `Y_ν = √(2/(πx)) (P sin ω + Q cos ω)`,
/// `ω = x − νπ/2 − π/4`, with `cos ω`, `sin ω` expanded in `cos x`, `sin x` (exact argument
/// reduction of the library `sin_cos`).
#[inline]
fn jy_asymptotic(x: f64) -> [f64; 4] {
    let (p0, q0) = hankel_pq(0.0, x);
    let (p1, q1) = hankel_pq(4.0, x);
    let (s, c) = x.sin_cos();
    // √(2/(πx))/√2 = 1/√(πx); cos(x − π/4) = (c + s)/√2, sin(x − π/4) = (s − c)/√2,
    // cos(x − 3π/4) = (s − c)/√2, sin(x − 3π/4) = −(s + c)/√2.
    let b = 1.0 / (PI * x).sqrt();
    let spc = s + c;
    let smc = s - c;
    [
        b * (p0 * spc - q0 * smc),
        b * (p1 * smc + q1 * spc),
        b * (p0 * smc + q0 * spc),
        b * (q1 * smc - p1 * spc),
    ]
}

// ---------------------------------------------------------------------------------------------
// Modified Bessel K
// ---------------------------------------------------------------------------------------------

/// Modified Bessel function of the second kind of order 0, `K_0(x)`, for `x > 0` (underflows to 0
/// beyond `x ≈ 745`; `K_0(+∞) = 0`); NaN for `x ≤ 0` or NaN.
pub fn bessel_k0(x: f64) -> f64 {
    k01::<false>(x).0
}

/// Modified Bessel function of the second kind of order 1, `K_1(x)`, for `x > 0` (underflows to 0
/// beyond `x ≈ 745`; `K_1(+∞) = 0`); NaN for `x ≤ 0` or NaN.
pub fn bessel_k1(x: f64) -> f64 {
    k01::<false>(x).1
}

/// Exponentially scaled `e^x K_0(x)`, `x > 0` (no underflow for any large `x`; ≈ `√(π/(2x))`);
/// NaN for `x ≤ 0` or NaN.
pub fn bessel_k0_scaled(x: f64) -> f64 {
    k01::<true>(x).0
}

/// Exponentially scaled `e^x K_1(x)`, `x > 0` (no underflow for any large `x`; ≈ `√(π/(2x))`);
/// NaN for `x ≤ 0` or NaN.
pub fn bessel_k1_scaled(x: f64) -> f64 {
    k01::<true>(x).1
}

/// `(K_0, K_1)(x)`, multiplied by `e^x` when `SCALED`.
#[inline]
fn k01<const SCALED: bool>(x: f64) -> (f64, f64) {
    if x.is_nan() || x <= 0.0 {
        return (f64::NAN, f64::NAN);
    }
    if x < K_SERIES_MAX {
        let (k0, k1) = k_series(x);
        if SCALED {
            let e = x.exp();
            (k0 * e, k1 * e)
        } else {
            (k0, k1)
        }
    } else {
        let (k0, k1) = k_trapezoid_scaled(x);
        if SCALED {
            (k0, k1)
        } else {
            let e = (-x).exp();
            (k0 * e, k1 * e)
        }
    }
}

/// Ascending series, `0 < x < 1.5`, with `q = x²/4`, `t0_k = q^k/(k!)²`, `t1_k = q^k/(k!(k+1)!)`,
/// `I_0 = Σ t0_k`, `I_1 = (x/2) Σ t1_k` (A&S 9.6.10):
/// `K_0 = −(ln(x/2)+γ) I_0 + Σ_{k≥1} H_k t0_k` (A&S 9.6.13);
/// `K_1 = 1/x + (ln(x/2)+γ) I_1 − (x/4) Σ_{k≥0} (H_k + H_{k+1}) t1_k` (A&S 9.6.11 with
/// `ψ(k+1) = H_k − γ`).
#[inline]
fn k_series(x: f64) -> (f64, f64) {
    let q = 0.25 * x * x;
    let mut t0 = 1.0;
    let mut t1 = 1.0;
    let mut i0 = 1.0;
    let mut i1 = 1.0;
    let mut h = 0.0;
    let mut s0 = 0.0;
    let mut s1 = 1.0; // k = 0: H_0 + H_1 = 1
    let mut k = 1;
    while k < 40 {
        let ik = INV[k];
        t0 *= q * ik * ik;
        t1 *= q * ik * INV[k + 1];
        i0 += t0;
        i1 += t1;
        h += ik;
        s0 += h * t0;
        s1 += (2.0 * h + INV[k + 1]) * t1;
        if t0 < 1e-17 * i0 {
            break;
        }
        k += 1;
    }
    let l = (0.5 * x).ln() + EULER_GAMMA;
    let k0 = s0 - l * i0;
    let k1 = 1.0 / x + 0.5 * x * (l * i1 - 0.5 * s1);
    (k0, k1)
}

/// `(e^x K_0(x), e^x K_1(x))` for `x ≥ 1.5` by the trapezoidal rule with step `h = 1/4` on
/// `e^x K_0 = √(2/x) ∫_0^∞ e^{−s²} g(s) ds`, `e^x K_1 = √(2/x) ∫_0^∞ e^{−s²} (1 + 2u) g(s) ds`,
/// `u = s²/(2x)`, `g = (1+u)^{−1/2}` (DLMF 10.32.9 with `s = √(2x) sinh(t/2)`); the integrands are
/// even in `s`, so the rule on `[0, ∞)` is `h (f(0)/2 + Σ_{j≥1} f(jh))`.
#[inline]
fn k_trapezoid_scaled(x: f64) -> (f64, f64) {
    let c = 1.0 / (32.0 * x); // u_j = (j/4)²/(2x) = j²/(32x)
    let mut s0 = 0.5;
    let mut s1 = 0.5;
    for (j, &w) in K_TRAP_WEIGHTS.iter().enumerate() {
        let jf = (j + 1) as f64;
        let u = c * jf * jf;
        let wg = w / (1.0 + u).sqrt();
        s0 += wg;
        s1 += wg * (1.0 + 2.0 * u);
    }
    let f = K_TRAP_STEP * (2.0 / x).sqrt();
    (f * s0, f * s1)
}

// ---------------------------------------------------------------------------------------------
// Gauss–Legendre quadrature
// ---------------------------------------------------------------------------------------------

/// Gauss–Legendre nodes and weights on `[-1, 1]` for `n ≥ 1` points, as `(nodes, weights)` with the
/// nodes ascending; `n = 0` gives two empty vectors.
///
/// The rule integrates polynomials of degree `2n − 1` exactly. Nodes by Newton's iteration on the
/// Legendre polynomial `P_n` (three-term recurrence, A&S 22.7.10) from Tricomi's initial guess
/// `x_k ≈ (1 − (n−1)/(8n³)) cos(π(4k−1)/(4n+2))` (Tricomi 1950; cf. A&S 22.16.6); weights
/// `w_k = 2/((1 − x_k²) P_n'(x_k)²)` (A&S 25.4.29), with the last evaluation at each node in
/// double-double arithmetic so that nodes are correctly rounded and weights accurate to a few ulps
/// (checked for n = 200 against mpmath). The rule is made exactly symmetric. Cost O(n²).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    let nf = n as f64;
    let scale = 1.0 - (nf - 1.0) / (8.0 * nf * nf * nf);
    for k in 1..=n / 2 {
        // k-th largest root
        let theta = PI * (4 * k - 1) as f64 / (4 * n + 2) as f64;
        let mut z = scale * theta.cos();
        for _ in 0..100 {
            let (p, d) = legendre_p_dp(n, z);
            let dz = p / d;
            z -= dz;
            if dz.abs() <= 1e-15 * z.abs() {
                break;
            }
        }
        // Final evaluation in double-double arithmetic: the plain recurrence has an absolute error
        // of O(n·ε), which near ±1 (where P_{n−1} is small) costs up to ~1e-11 relative in the
        // weight. The root z* = z − p/p' is then rounded once, and the weight at the evaluated
        // point z is moved to z* to first order: at a root of P_n, Legendre's equation
        // (1−z²)P'' = 2zP' gives d ln w/dz = −2z/(1−z²) for w(z) = 2/((1−z²)P'(z)²).
        let (p, dp) = legendre_p_dp_dd(n, z);
        let dz = p / dp;
        let one_m_z2 = (1.0 - z) * (1.0 + z);
        let w = 2.0 / (one_m_z2 * dp * dp) * (1.0 + 2.0 * z * dz / one_m_z2);
        let z = z - dz;
        nodes[n - k] = z;
        nodes[k - 1] = -z;
        weights[n - k] = w;
        weights[k - 1] = w;
    }
    if n % 2 == 1 {
        let dp = legendre_p_dp_dd(n, 0.0).1;
        nodes[n / 2] = 0.0;
        weights[n / 2] = 2.0 / (dp * dp);
    }
    (nodes, weights)
}

/// `(P_n(z), P_n'(z))` for `|z| < 1`, `n ≥ 1`: `k P_k = (2k−1) z P_{k−1} − (k−1) P_{k−2}`
/// (A&S 22.7.10), `P_n' = n (z P_n − P_{n−1})/(z² − 1)` (A&S 22.8.5).
fn legendre_p_dp(n: usize, z: f64) -> (f64, f64) {
    let mut p0 = 1.0; // P_{k−2}
    let mut p1 = z; // P_{k−1}
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    // p1 = P_n, p0 = P_{n−1} (for n = 1: P_1 = z, P_0 = 1)
    let dp = n as f64 * (z * p1 - p0) / ((z - 1.0) * (z + 1.0));
    (p1, dp)
}

/// `(P_n(z), P_n'(z))` as [`legendre_p_dp`], with the recurrence run in double-double arithmetic
/// (error-free transformations of Dekker and Knuth; e.g. Muller et al., *Handbook of
/// Floating-Point Arithmetic*, 2nd ed., §4.3–4.4, §14.2), so both are accurate to a few ulps.
fn legendre_p_dp_dd(n: usize, z: f64) -> (f64, f64) {
    let mut p0 = (1.0, 0.0); // P_{k−2}
    let mut p1 = (z, 0.0); // P_{k−1}
    for k in 2..=n {
        let kf = k as f64;
        // k P_k = (2k−1) z P_{k−1} − (k−1) P_{k−2}
        let a = dd_mul(dd_mul(p1, z), 2.0 * kf - 1.0);
        let b = dd_mul(p0, kf - 1.0);
        let p2 = dd_div(dd_add(a, (-b.0, -b.1)), kf);
        p0 = p1;
        p1 = p2;
    }
    let zp = dd_mul(p1, z);
    let num = dd_add(zp, (-p0.0, -p0.1));
    let dp = n as f64 * (num.0 + num.1) / ((z - 1.0) * (z + 1.0));
    (p1.0 + p1.1, dp)
}

/// `s + e = a + b` exactly (Knuth's TwoSum).
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// `s + e = a + b` exactly for `|a| ≥ |b|` (Dekker's FastTwoSum).
#[inline]
fn fast_two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    (s, b - (s - a))
}

/// Double-double plus double-double.
#[inline]
fn dd_add(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let (s, e) = two_sum(a.0, b.0);
    let (t, f) = two_sum(a.1, b.1);
    let (s, e) = fast_two_sum(s, e + t);
    fast_two_sum(s, e + f)
}

/// Double-double times double (`p + e = a·b` exactly by a fused multiply–add).
#[inline]
fn dd_mul(a: (f64, f64), b: f64) -> (f64, f64) {
    let p = a.0 * b;
    let e = a.0.mul_add(b, -p);
    fast_two_sum(p, e + a.1 * b)
}

/// Double-double divided by double.
#[inline]
fn dd_div(a: (f64, f64), b: f64) -> (f64, f64) {
    let q = a.0 / b;
    let r = dd_add(a, dd_mul((q, 0.0), -b));
    fast_two_sum(q, (r.0 + r.1) / b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative tolerance of the accuracy target.
    const REL: f64 = 1e-13;
    /// Absolute tolerance next to a zero of an oscillating function, in units of its envelope
    /// `min(1, √(2/(πx)))`.
    const ABS: f64 = 1e-15;

    /// Envelope `min(1, √(2/(πx)))` of `J_n`, `Y_n`.
    fn envelope(x: f64) -> f64 {
        (2.0 / (PI * x)).sqrt().min(1.0)
    }

    /// Largest relative error seen per function (points with `|want| ≥ 0.1·scale`), for the report
    /// printed with `--nocapture`.
    struct MaxErr(Vec<(&'static str, f64, f64)>);

    impl MaxErr {
        fn new() -> Self {
            Self(Vec::new())
        }

        /// Asserts `|got − want| ≤ REL·|want| + ABS·scale` and records the relative error.
        fn check(&mut self, name: &'static str, x: f64, got: f64, want: f64, scale: f64) {
            let err = (got - want).abs();
            assert!(
                err <= REL * want.abs() + ABS * scale,
                "{name}({x:e}) = {got:e}, reference {want:e}, error {err:e}"
            );
            if want.abs() >= 0.1 * scale {
                let rel = err / want.abs();
                match self.0.iter_mut().find(|e| e.0 == name) {
                    Some(e) if rel > e.1 => *e = (name, rel, x),
                    Some(_) => {}
                    None => self.0.push((name, rel, x)),
                }
            }
        }

        fn report(&self) {
            for (name, rel, x) in &self.0 {
                println!("{name:10} max relative error {rel:.2e} at x = {x:e}");
            }
        }
    }

    // Reference tables. Generated with mpmath 1.4.1 (`pip install mpmath` in a venv) at
    // `mp.dps = 40`; every x is an f64 taken exactly (`mpf(x)`), every value is rounded to the nearest
    // f64 by `repr(float(Decimal(nstr(v, 30))))`, values below the smallest normal f64 are written
    // `0.0`. Functions: `besselj(n, x)`, `bessely(n, x)`, `hankel1(n, x) * expj(-x)`,
    // `besselk(n, x)`, `besselk(n, x) * exp(x)`, `fresnelc(x)`, `fresnels(x)`. The points include
    // both neighbours of every switch-over point (1.5, 2, 25), zeros of J_0, J_1, Y_0, and
    // x = 1e3, 1e5, 1e7 (1e6 for Fresnel).
    /// `[x, J_0, J_1, Y_0, Y_1]`.
    #[rustfmt::skip]
    const JY_REF: [[f64; 5]; 61] = [
        [1e-08, 1.0, 5e-09, -11.80077387717953, -63661977.236758195],
        [1e-06, 0.99999999999975, 4.999999999999375e-07, -8.869031481659444, -636619.772372175],
        [0.0001, 0.9999999975, 4.99999999375e-05, -5.937289069709337, -6366.198036455761],
        [0.001, 0.9999997500000156, 0.0004999999375000026, -4.471416611375923, -636.6221672311394],
        [0.01, 0.9999750001562495, 0.004999937500260416, -3.005455637083646, -63.67859628206065],
        [0.05, 0.9993750976494686, 0.0249921883137597, -1.9793110008172097, -12.78985517117497],
        [0.1, 0.99750156206604, 0.049937526036242, -1.5342386513503667, -6.4589510947020266],
        [0.25, 0.9844359292958527, 0.12402597732272692, -0.9315730249300587, -2.7041052293152825],
        [0.5, 0.9384698072408129, 0.2422684576748739, -0.44451873350670656, -1.471472392670243],
        [0.75, 0.8642422751666486, 0.34924360217486217, -0.1371727693857724, -1.0375945507692854],
        [0.8935769662791675, 0.8101238593535642, 0.4036537406955804, -2.3389279284062102e-17, -0.8794208024971948],
        [1.0, 0.7651976865579666, 0.4400505857449335, 0.08825696421567696, -0.7812128213002887],
        [1.25, 0.6459060852712852, 0.5106232603198805, 0.2582168515945408, -0.5843640366150081],
        [1.5, 0.5118276717359181, 0.5579365079100996, 0.38244892379775886, -0.4123086269739113],
        [1.75, 0.36903253018515075, 0.5801561976389925, 0.46549262864690605, -0.2539729859462457],
        [1.9, 0.28181855937438555, 0.5811570727134341, 0.4968199712838202, -0.1644057723315953],
        [1.9999999999999998, 0.22389077914123579, 0.5767248077568734, 0.5103756726497451, -0.10703243154093767],
        [2.0, 0.22389077914123567, 0.5767248077568734, 0.5103756726497451, -0.10703243154093754],
        [2.0000000000000004, 0.22389077914123542, 0.5767248077568734, 0.5103756726497451, -0.10703243154093729],
        [2.1, 0.16660698033199028, 0.5682921357570386, 0.5182937375137607, -0.05167861213042353],
        [2.404825557695773, -6.10876525973673e-17, 0.5191474972894667, 0.509924383448479, 0.1027466824382596],
        [3.0, -0.26005195490193345, 0.3390589585259365, 0.3768500100127904, 0.3246744247918],
        [3.8317059702075125, -0.402759395702553, -6.149807356994906e-17, 0.0513976730994109, 0.41251739515882574],
        [4.5, -0.32054250898512143, -0.23106043192337064, -0.19470500862950454, 0.3009973230696546],
        [5.0, -0.1775967713143383, -0.32757913759146523, -0.30851762524903376, 0.14786314339122683],
        [6.0, 0.15064525725099692, -0.27668385812756563, -0.28819468398157916, -0.17501034430039825],
        [7.0, 0.3000792705195556, -0.004682823482345833, -0.025949743967209265, -0.30266723702418485],
        [8.0, 0.1716508071375539, 0.23463634685391463, 0.22352148938756622, -0.1580604617312475],
        [9.5, -0.19392874768742235, 0.16126443075752986, 0.17121062620272384, 0.20317989938720768],
        [10.0, -0.24593576445134835, 0.04347274616886144, 0.055671167283599395, 0.24901542420695388],
        [11.0, -0.1711903004071961, -0.17678529895672151, -0.16884732389207954, 0.16370553741494284],
        [12.5, 0.1468840547004211, -0.16548380461475973, -0.1712143068446693, -0.1538382565375012],
        [14.0, 0.17107347611045867, 0.13337515469879324, 0.1271925685821837, -0.16664484185617226],
        [15.5, -0.10923065090005017, 0.16721318035174715, 0.17064491122943462, 0.11478614251334232],
        [17.0, -0.16985425215118355, -0.09766849275778065, -0.0926371984423237, 0.1672050360772337],
        [18.5, 0.0771648214225547, -0.16663364001001604, -0.16865634504032312, -0.08174785849680946],
        [20.0, 0.16702466434058316, 0.06683312417585005, 0.06264059680938383, -0.1655116143625213],
        [21.5, -0.048942043721558054, 0.16385208254581224, 0.16494520346148386, 0.05278910893417191],
        [23.0, -0.16241278131348655, -0.03951932188370151, -0.03598179027370283, 0.16166920099263313],
        [24.5, 0.0236974337340679, -0.1589784118193281, -0.15942871774975043, -0.026954655331885412],
        [24.999999999999996, 0.09626678327595767, -0.12535024958029026, -0.1272494322680065, -0.09882996478323697],
        [25.0, 0.09626678327595811, -0.1253502495802899, -0.12724943226800614, -0.09882996478323741],
        [25.000000000000004, 0.09626678327595856, -0.12535024958028954, -0.12724943226800578, -0.09882996478323784],
        [25.5, 0.14406215754684787, -0.062048536491484105, -0.06485976549878349, -0.1453610587230494],
        [27.0, 0.07274191800588709, 0.13658472451850767, 0.13521497620787234, -0.07025123823578323],
        [30.0, -0.08636798358104021, -0.11875106261662294, -0.11729573168666403, 0.08442557066174723],
        [33.3, 0.06333848594752126, 0.12386214790148009, 0.12289749913503732, -0.061500722807785735],
        [40.0, 0.00736689058423729, 0.126038318037585, 0.12593641705826092, -0.005793505821549633],
        [50.0, 0.055812327669251816, -0.09751182812517514, -0.09806499547007708, -0.05679566856201477],
        [64.0, 0.09259001221604811, 0.037791549354396374, 0.03706710323208833, -0.09230326767947217],
        [80.0, -0.06974216551221002, -0.056057296675712576, -0.05562033908977, 0.06939591378458805],
        [100.0, 0.019985850304223122, -0.07714535201411216, -0.07724431336508315, -0.020372312002759792],
        [200.0, -0.015437439930565091, -0.05430453818237822, -0.05426577524981791, 0.01530182458038999],
        [500.0, -0.034100556880732, 0.010472613470372294, 0.010506708739831373, 0.03411108062913713],
        [1000.0, 0.024786686152420176, 0.004728311907089524, 0.0047159179776228135, -0.024784331292351778],
        [3000.0, -0.0077918452618899, 0.012306980664764856, 0.012308279134657473, 0.007793896749908748],
        [10000.0, -0.0070961603533888015, 0.0036474507555295803, 0.0036478055589866058, 0.007096342752536495],
        [100000.0, -0.0017192011162359723, 0.0018467575628825677, 0.001846766158865064, 0.0017192103500882562],
        [1000000.0, 0.00033104301373987376, -0.000725968356813763, -0.0007259685223351791, -0.00033104337672417626],
        [3300000.0, 0.0001688389136808425, 0.00040547321059233377, 0.00040547318501067556, -0.00016883885224551338],
        [10000000.0, -8.683734864191702e-05, 0.00023689924031205785, 0.000236899244653925, 8.683736048687936e-05],
    ];
    /// `[x, Re, Im of H_0^(1)(x) e^{-ix}, Re, Im of H_1^(1)(x) e^{-ix}]`.
    #[rustfmt::skip]
    const HS_REF: [[f64; 5]; 61] = [
        [1e-08, 0.9999998819922612, -11.80077388717953, -0.636619767367582, -63661977.23675819],
        [1e-06, 0.9999911309677684, -8.86903248165501, -0.636619272372069, -636619.7723718567],
        [0.0001, 0.9994062635940186, -5.937389040022475, -0.6365698025848556, -6366.198004629771],
        [0.001, 0.9955278341340424, -4.472414375251137, -0.6361220614399501, -636.6218494200822],
        [0.01, 0.9698709463588284, -3.0153049488939567, -0.6317756622688229, -63.6754623773209],
        [0.05, 0.8992018194604925, -2.026785314639133, -0.6142653819614069, -12.775120271435085],
        [0.1, 0.8393499226111181, -1.6261578376757566, -0.5951311093291336, -6.431668676398669],
        [0.25, 0.7233573455706048, -1.1461660221254937, -0.5488360299306677, -2.6507256641363433],
        [0.5, 0.6104711044640458, -0.8400282817592887, -0.4928508706456014, -1.4074881979180944],
        [0.75, 0.5388541763165379, -0.6894688212765048, -0.45172700675660055, -0.9972543591345745],
        [0.8935769662791675, 0.507646655461478, -0.6313442331190561, -0.432407682687477, -0.8656447806087617],
        [1.0, 0.4877037490869563, -0.5962062096060041, -0.4196075759074961, -0.7923808884743819],
        [1.25, 0.4487124533148647, -0.5315333928155683, -0.39354155011414843, -0.6688366688530498],
        [1.5, 0.417696141355075, -0.483492169911526, -0.3718089210622671, -0.585704427979285],
        [1.75, 0.39225961205010845, -0.44609504863174504, -0.3533164029464752, -0.5255958624821447],
        [1.9, 0.3790317823964962, -0.42730164077340627, -0.3434592150908934, -0.4967983179419426],
        [1.9999999999999998, 0.37091184638313957, -0.41597453098693393, -0.3373265188933522, -0.4798731758861512],
        [2.0, 0.3709118463831395, -0.41597453098693393, -0.33732651889335213, -0.4798731758861512],
        [2.0000000000000004, 0.3709118463831395, -0.4159745309869339, -0.33732651889335213, -0.4798731758861511],
        [2.1, 0.36328512387758066, -0.40547528039398184, -0.33150953305807007, -0.4644653485531978],
        [2.404825557695773, 0.3426166604253344, -0.37767274303860293, -0.31546860545925043, -0.4249124188154322],
        [3.0, 0.31063056052955756, -0.3363801482847201, -0.28984776740238716, -0.369273247341898],
        [3.8317059702075125, 0.27787650411535875, -0.2960430713381865, -0.26261871059956343, -0.31812264011171154],
        [4.5, 0.25789902442864987, -0.2722969585776579, -0.24552738017305056, -0.2893175025487932],
        [5.0, 0.24546755173048568, -0.2578166389471827, -0.23471137160719777, -0.2721804045058544],
        [6.0, 0.2251711610402028, -0.23462335272361184, -0.21676301682721255, -0.2453494905160073],
        [7.0, 0.20918180449974708, -0.21671162976116887, -0.20237870977616507, -0.22510496003632544],
        [8.0, 0.19616763058133946, -0.20234652584394114, -0.1905180176788833, -0.20914160219180303],
        [9.5, 0.1805136770858277, -0.1853004319727676, -0.17607759723053396, -0.19048613570564088],
        [10.0, 0.1760714076626474, -0.1805063392423696, -0.17194639130671377, -0.18529166108875467],
        [11.0, 0.16808803372628822, -0.17193589112530594, -0.16448633251497233, -0.1760590563512897],
        [12.5, 0.15791591470246183, -0.16109571154199503, -0.1549166104177639, -0.16447474754789795],
        [14.0, 0.14939000525972382, -0.15207468579467412, -0.1468422584997802, -0.15490896141566318],
        [15.5, 0.14210973374615496, -0.14441552686310152, -0.13991070953804274, -0.14683698291983763],
        [17.0, 0.1357988332413761, -0.1378070912520877, -0.13387571382458413, -0.1399069398390363],
        [18.5, 0.13025980000636309, -0.13202937888908503, -0.12855939578874176, -0.13387294015683543],
        [20.0, 0.12534720475766606, -0.1269218701649168, -0.12382964316141508, -0.1285573041507528],
        [21.5, 0.12095128060837929, -0.12236433919972885, -0.11958600821737166, -0.12382803242924541],
        [23.0, 0.11698741791637166, -0.11826472345777224, -0.1157505769658425, -0.11958474519694638],
        [24.5, 0.1133892082625654, -0.11455117571853506, -0.11226186222276878, -0.11574957088012332],
        [24.999999999999996, 0.11226159133179996, -0.11338891782922224, -0.11116720105060882, -0.114550863896657],
        [25.0, 0.11226159133179994, -0.11338891782922222, -0.1111672010506088, -0.114550863896657],
        [25.000000000000004, 0.11226159133179993, -0.11338891782922222, -0.1111672010506088, -0.11455086389665699],
        [25.5, 0.11116694807274968, -0.1122613204705903, -0.1101039392729697, -0.11338862742971648],
        [27.0, 0.10806561113374247, -0.10907016143914633, -0.10708829190138913, -0.11010322966698241],
        [30.0, 0.1025695055862927, -0.10342733576549375, -0.10173265728019815, -0.1043070385776939],
        [33.3, 0.09739639995758846, -0.09813001768608987, -0.09667898424714849, -0.09888045607493849],
        [40.0, 0.08892362200707066, -0.08948095701039399, -0.0883765689588486, -0.09004889995169087],
        [50.0, 0.07958678901183633, -0.07998563790576167, -0.07919384628698035, -0.08039054236658724],
        [64.0, 0.0703847658864685, -0.07066020970315084, -0.07011251781210724, -0.07093891226231915],
        [80.0, 0.06297906937895273, -0.06317617106911871, -0.0627838008620471, -0.0633751347919801],
        [100.0, 0.056348042155241584, -0.05648908128919337, -0.0562080541228801, -0.0566311847433766],
        [200.0, 0.03986922438905574, -0.039919091443677404, -0.03981954374789927, -0.03996914608043982],
        [500.0, 0.025225010307415405, -0.025237625940457913, -0.025212413574109284, -0.025250260520544892],
        [1000.0, 0.01783900975322898, -0.017843470060905905, -0.017834552788689433, -0.01784793371590174],
        [3000.0, 0.010300216113281416, -0.010301074500341139, -0.010299357940773732, -0.010301933102042315],
        [10000.0, 0.005641825307813075, -0.0056419663552081355, -0.005641684270995907, -0.005642107413182411],
        [100000.0, 0.0017841218859850814, -0.0017841263462953715, -0.0017841174257082434, -0.001784130806639114],
        [1000000.0, 0.0005641895130240187, -0.0005641896540714145, -0.0005641893719767286, -0.0005641897951189162],
        [3300000.0, 0.0003105761323096557, -0.0003105761558381515, -0.0003105761087811653, -0.00031057617936665257],
        [10000000.0, 0.00017841240938512183, -0.00017841241384543212, -0.0001784124049248119, -0.00017841241830574274],
    ];
    /// `[x, K_0, K_1, e^x K_0, e^x K_1]` (`0.0` where `K_n` underflows).
    #[rustfmt::skip]
    const K_REF: [[f64; 5]; 60] = [
        [1e-08, 18.536612259610777, 99999999.9999999, 18.536612444976903, 100000000.99999991],
        [1e-06, 13.93144207362642, 999999.9999927843, 13.931456005075459, 1000000.9999932843],
        [0.0001, 9.326271913450276, 9999.999508686404, 9.327204587274533, 10000.999558638938],
        [0.001, 7.023688800562382, 999.9962381560856, 7.030716002378251, 1000.9967345590684],
        [0.01, 4.721244730161095, 99.97389411829624, 4.768694028544462, 100.97864845824004],
        [0.05, 3.11423402947199, 19.909674325882506, 3.273904222534542, 20.93046515706008],
        [0.1, 2.4270690247020164, 9.853844780870606, 2.6823261022628944, 10.890182683049696],
        [0.2, 1.7527038555281458, 4.775972543220472, 2.140757323380041, 5.833386037186726],
        [0.3, 1.3724600605442974, 3.055992033457325, 1.8526273007720142, 4.12515776224447],
        [0.4, 1.1145291345244344, 2.184354424732687, 1.662682089124301, 3.2586738792182124],
        [0.5, 0.9244190712276659, 1.656441120003301, 1.5241093857739094, 2.731009708211786],
        [0.6, 0.7775220919047293, 1.3028349397635022, 1.4167376213785645, 2.3739200375487135],
        [0.7, 0.6605198599151016, 1.050283535312918, 1.3301236562420558, 2.1150113128480523],
        [0.8, 0.5653471052658956, 0.8617816344721803, 1.2582031215739902, 1.9179302989409726],
        [0.9, 0.4867303081629005, 0.7165335787760191, 1.1971633802518509, 1.7623882196059197],
        [1.0, 0.42102443824070834, 0.6019072301972346, 1.144463079806895, 1.6361534862632583],
        [1.2, 0.31850822028659365, 0.43459239106071507, 1.0574845322042197, 1.4428975520532195],
        [1.4, 0.24365506118154193, 0.3208359022298758, 0.9880699960249258, 1.3010537400851734],
        [1.4999999999999998, 0.2138055626475258, 0.2773878004568439, 0.9582100532948966, 1.243165873552553],
        [1.5, 0.21380556264752573, 0.2773878004568438, 0.9582100532948965, 1.243165873552553],
        [1.5000000000000002, 0.21380556264752568, 0.27738780045684375, 0.9582100532948964, 1.2431658735525528],
        [1.6, 0.1879547519693323, 0.24063391135761183, 0.9309459808232445, 1.1918675653632713],
        [1.8, 0.14593140048982797, 0.18262309980174696, 0.882833526951518, 1.104805372658871],
        [2.0, 0.11389387274953344, 0.13986588181652243, 0.8415682150707714, 1.0334768470686886],
        [2.5, 0.06234755320036619, 0.07389081634774707, 0.7595486903280996, 0.900174423907878],
        [3.0, 0.03473950438627925, 0.040156431128194184, 0.6977615980438517, 0.8065634801287869],
        [4.0, 0.011159676085853025, 0.012483498887268431, 0.6092976692566953, 0.681575945185671],
        [5.0, 0.0036910983340425942, 0.004044613445452165, 0.547807564313519, 0.6002738587883126],
        [6.0, 0.0012439943280131232, 0.001343919717735509, 0.5018631308621401, 0.5421759102771335],
        [7.5, 0.00024917761635611437, 0.0002652973901252895, 0.4505236991049157, 0.4796689337910206],
        [8.0, 0.0001464707052228154, 0.00015536921180500115, 0.4366230186015861, 0.4631490928704961],
        [9.0, 5.0881312956459246e-05, 5.363701637945195e-05, 0.4122955492314181, 0.4346252453474347],
        [10.0, 1.778006231616765e-05, 1.8648773453825585e-05, 0.39163193443659866, 0.41076657059578875],
        [12.0, 2.2008253973114916e-06, 2.290757464767188e-06, 0.3581948784890782, 0.37283175336970986],
        [15.0, 9.819536482396435e-08, 1.0141729369762092e-07, 0.3210023535057762, 0.3315348949666291],
        [20.0, 5.741237815336525e-10, 5.883057969557038e-10, 0.27854487665718225, 0.28542549694072644],
        [25.0, 3.4641615622131143e-12, 3.5327780731999337e-12, 0.2494366045755967, 0.25437732954208525],
        [30.0, 2.1324774964630563e-14, 2.1677320018915495e-14, 0.22788666561625373, 0.2316541293777118],
        [40.0, 8.392861100099567e-19, 8.497131954861039e-19, 0.19755558495729816, 0.20000996725443349],
        [50.0, 3.4101677497894956e-23, 3.4441022267175555e-23, 0.17680715585742934, 0.17856655855881556],
        [75.0, 3.870117045586912e-34, 3.895832946742191e-34, 0.14448083487112737, 0.14544087169291156],
        [100.0, 4.656628229175902e-45, 4.6798537356369095e-45, 0.12517562165912657, 0.12579995047957854],
        [150.0, 7.336371406107646e-67, 7.36078548876807e-67, 0.10224771116019105, 0.10258797256926121],
        [200.0, 1.2256819797765334e-88, 1.2287423734729859e-88, 0.08856745833929666, 0.08878860158500368],
        [300.0, 3.7236948548891435e-132, 3.7298958583323724e-132, 0.0723300317396073, 0.07245048166725841],
        [400.0, 1.199780043200976e-175, 1.2012788332610325e-175, 0.06264615129957811, 0.06272441016827716],
        [500.0, 3.992321609117793e-219, 3.9963119385460035e-219, 0.056035915417234516, 0.05609192337055557],
        [600.0, 1.3558285309948523e-262, 1.356957918112806e-262, 0.05115568572023596, 0.05119829772547244],
        [700.0, 4.669776431685377e-306, 4.6731107967079664e-306, 0.04736236945461357, 0.04739618765349454],
        [705.0, 3.135297023712879e-308, 3.137519851223379e-308, 0.04719417862735435, 0.04722763782365853],
        [1000.0, 0.0, 0.0, 0.03962832160075422, 0.03964813081296021],
        [2000.0, 0.0, 0.0, 0.02802320501460432, 0.028030209940570337],
        [5000.0, 0.0, 0.0, 0.017724095445432315, 0.017725867766374102],
        [10000.0, 0.0, 0.0, 0.012532984717699286, 0.012533611351270506],
        [30000.0, 0.0, 0.0, 0.007235982396095697, 0.007236102994797335],
        [100000.0, 0.0, 0.0, 0.003963322343474756, 0.003963342160036932],
        [300000.0, 0.0, 0.0, 0.0022882271287328424, 0.002288230942441546],
        [1000000.0, 0.0, 0.0, 0.0012533139806513213, 0.0012533146073081549],
        [3000000.0, 0.0, 0.0, 0.000723601224408221, 0.0007236013450084151],
        [10000000.0, 0.0, 0.0, 0.00039633272480644224, 0.000396332744623078],
    ];
    /// `[x, C, S]`.
    #[rustfmt::skip]
    const FRESNEL_REF: [[f64; 3]; 60] = [
        [1e-08, 1e-08, 5.235987755982989e-25],
        [0.0001, 0.0001, 5.23598775598299e-13],
        [0.01, 0.009999999975325989, 5.235987746754931e-07],
        [0.05, 0.04999992289377067, 6.544977485561544e-05],
        [0.1, 0.09999753262708508, 0.0005235895476122107],
        [0.2, 0.19992105759445308, 0.004187609161656763],
        [0.3, 0.2994009760520472, 0.014116998006576583],
        [0.5, 0.4923442258714464, 0.06473243285999927],
        [0.7, 0.6596523519045103, 0.17213645786347742],
        [0.9, 0.7648230212733265, 0.33977634439314025],
        [1.0, 0.7798934003768229, 0.43825914739035476],
        [1.1, 0.763806666062012, 0.5364979110968205],
        [1.2, 0.7154377229230734, 0.6234009185462497],
        [1.3, 0.6385504547270292, 0.6863332855346501],
        [1.4, 0.5430957835462564, 0.7135250773634121],
        [1.4999999999999998, 0.44526117603982174, 0.6975049600820931],
        [1.5, 0.4452611760398215, 0.6975049600820931],
        [1.5000000000000002, 0.44526117603982135, 0.697504960082093],
        [1.6, 0.36546168344048763, 0.6388876835093809],
        [1.8, 0.33363292722155713, 0.4509387692675831],
        [2.0, 0.48825340607534073, 0.34341567836369824],
        [2.2, 0.6362860449033195, 0.45570461212465707],
        [2.35, 0.5969682018320356, 0.5931086202353267],
        [2.5, 0.45741300964177706, 0.6191817558195929],
        [2.8, 0.46749165169890583, 0.39152844354317184],
        [3.0, 0.6057207892976856, 0.496312998967375],
        [3.3, 0.4056944037062585, 0.5192860849820631],
        [3.7, 0.5419456621544874, 0.5749803498874729],
        [4.0, 0.4984260330381776, 0.42051575424692844],
        [4.5, 0.5260259150535388, 0.4342729750487036],
        [5.0, 0.5636311887040122, 0.49919138191711687],
        [5.5, 0.4784214149253145, 0.5536840627790217],
        [6.0, 0.4995314678555011, 0.4469607612369303],
        [7.0, 0.5454670925469698, 0.49970478945344676],
        [8.0, 0.49980218037719715, 0.46021421439301446],
        [9.0, 0.5353661274681198, 0.4998610456296849],
        [10.0, 0.49989869420551575, 0.46816997858488224],
        [12.0, 0.4999413693520114, 0.47347456491993545],
        [15.0, 0.5212205316743734, 0.49996997980970276],
        [20.0, 0.4999873349723444, 0.4840845359259539],
        [25.0, 0.5127323855397702, 0.4999935154694762],
        [31.6, 0.4922405939792699, 0.5064233062516688],
        [50.0, 0.49999918943072796, 0.49363380258593875],
        [70.7, 0.4968670245586164, 0.5032333918490299],
        [100.0, 0.4999998986788179, 0.49681690114783755],
        [141.0, 0.5022575169215532, 0.49999996385544226],
        [200.0, 0.49999998733485207, 0.49840845056938343],
        [316.0, 0.4999999967890096, 0.4989926902336263],
        [500.0, 0.49999999918943056, 0.4993633802276355],
        [1000.0, 0.4999999998986788, 0.4996816901138163],
        [2000.0, 0.49999999998733485, 0.4998408450569081],
        [5000.0, 0.4999999999991894, 0.4999363380227632],
        [10000.0, 0.4999999999998987, 0.49996816901138164],
        [30000.0, 0.4999999999999962, 0.4999893896704605],
        [100000.0, 0.4999999999999999, 0.4999968169011382],
        [123456.789, 0.4999992398522264, 0.5000024637082502],
        [300000.0, 0.5, 0.49999893896704606],
        [654321.123, 0.4999999856032333, 0.49999951373957763],
        [999999.9, 0.5000000050230751, 0.49999968172971765],
        [1000000.0, 0.5, 0.49999968169011383],
    ];

    #[test]
    fn special_bessel_jy_against_mpmath() {
        let mut m = MaxErr::new();
        for r in &JY_REF {
            let x = r[0];
            let e = envelope(x);
            m.check("J0", x, bessel_j0(x), r[1], e);
            m.check("J1", x, bessel_j1(x), r[2], e);
            m.check("Y0", x, bessel_y0(x), r[3], e);
            m.check("Y1", x, bessel_y1(x), r[4], e);
            let h0 = hankel1_0(x);
            let h1 = hankel1_1(x);
            m.check("Re H0", x, h0.re, r[1], e);
            m.check("Im H0", x, h0.im, r[3], e);
            m.check("Re H1", x, h1.re, r[2], e);
            m.check("Im H1", x, h1.im, r[4], e);
            // parity: J_0 even, J_1 odd, exactly
            assert_eq!(bessel_j0(-x), bessel_j0(x));
            assert_eq!(bessel_j1(-x), -bessel_j1(x));
        }
        m.report();
    }

    #[test]
    fn special_hankel_scaled_against_mpmath() {
        let mut worst = [0.0_f64; 2];
        for r in &HS_REF {
            let x = r[0];
            for (n, got) in [hankel1_0_scaled(x), hankel1_1_scaled(x)]
                .into_iter()
                .enumerate()
            {
                let want = Complex64::new(r[1 + 2 * n], r[2 + 2 * n]);
                let rel = (got - want).norm() / want.norm();
                assert!(
                    rel <= REL,
                    "H{n} scaled ({x:e}) = {got}, reference {want}, rel {rel:e}"
                );
                worst[n] = worst[n].max(rel);
            }
        }
        println!("H0 scaled  max relative error {:.2e}", worst[0]);
        println!("H1 scaled  max relative error {:.2e}", worst[1]);
    }

    #[test]
    fn special_hankel_scaled_times_phase_is_hankel() {
        for x in [1e-3_f64, 0.5, 3.0, 24.9, 25.0, 25.1, 40.0, 1e3, 1e4] {
            let ph = Complex64::new(x.cos(), x.sin());
            for (scaled, plain) in [
                (hankel1_0_scaled(x), hankel1_0(x)),
                (hankel1_1_scaled(x), hankel1_1(x)),
            ] {
                let d = (scaled * ph - plain).norm() / plain.norm();
                assert!(d <= 1e-14, "x = {x}: {scaled} e^(ix) vs {plain}: {d:e}");
            }
        }
    }

    #[test]
    fn special_bessel_k_against_mpmath() {
        let mut m = MaxErr::new();
        for r in &K_REF {
            let x = r[0];
            m.check("K0 scaled", x, bessel_k0_scaled(x), r[3], 0.0);
            m.check("K1 scaled", x, bessel_k1_scaled(x), r[4], 0.0);
            if r[1] > 0.0 {
                m.check("K0", x, bessel_k0(x), r[1], 0.0);
                m.check("K1", x, bessel_k1(x), r[2], 0.0);
            } else {
                // underflow in f64: must give (at most) a subnormal, never garbage
                assert!((0.0..f64::MIN_POSITIVE).contains(&bessel_k0(x)), "K0({x})");
                assert!((0.0..f64::MIN_POSITIVE).contains(&bessel_k1(x)), "K1({x})");
            }
        }
        m.report();
    }

    #[test]
    fn special_fresnel_against_mpmath() {
        let mut m = MaxErr::new();
        for r in &FRESNEL_REF {
            let x = r[0];
            let (c, s) = fresnel_cs(x);
            m.check("C", x, c, r[1], 0.0);
            m.check("S", x, s, r[2], 0.0);
            // odd functions, exactly
            assert_eq!(fresnel_cs(-x), (-c, -s));
        }
        m.report();
    }

    #[test]
    fn special_wronskian_sweep() {
        // J_1(x) Y_0(x) − J_0(x) Y_1(x) = 2/(πx) (A&S 9.1.16), x from 1e-3 to 1e7
        let mut worst = 0.0_f64;
        for i in 0..=1000 {
            let x = 10f64.powf(-3.0 + 10.0 * f64::from(i) / 1000.0);
            let w = bessel_j1(x) * bessel_y0(x) - bessel_j0(x) * bessel_y1(x);
            let want = 2.0 / (PI * x);
            let rel = ((w - want) / want).abs();
            assert!(
                rel <= 2e-14,
                "Wronskian at x = {x:e}: {w:e} vs {want:e} ({rel:e})"
            );
            worst = worst.max(rel);
        }
        println!("Wronskian  max relative error {worst:.2e}");
    }

    #[test]
    fn special_k_scaled_consistency() {
        for i in 0..=600 {
            // 1e-3 .. ~700 (before K underflows)
            let x = 10f64.powf(-3.0 + 5.845 * f64::from(i) / 600.0);
            let e = x.exp();
            for (scaled, plain) in [
                (bessel_k0_scaled(x), bessel_k0(x)),
                (bessel_k1_scaled(x), bessel_k1(x)),
            ] {
                let rel = ((plain * e - scaled) / scaled).abs();
                assert!(
                    rel <= 1e-14,
                    "x = {x:e}: {plain:e}·e^x vs {scaled:e} ({rel:e})"
                );
            }
        }
        // large x: e^x K_ν(x) ≈ √(π/(2x)) (1 + (4ν²−1)/(8x) + (4ν²−1)(4ν²−9)/(2!(8x)²)) (A&S 9.7.2)
        for x in [1e5, 1e6, 1e7] {
            let a = (PI / (2.0 * x)).sqrt();
            let k0 = a * (1.0 - 1.0 / (8.0 * x) + 9.0 / (128.0 * x * x));
            let k1 = a * (1.0 + 3.0 / (8.0 * x) - 15.0 / (128.0 * x * x));
            assert!(
                ((bessel_k0_scaled(x) - k0) / k0).abs() <= 1e-15,
                "K0 scaled({x})"
            );
            assert!(
                ((bessel_k1_scaled(x) - k1) / k1).abs() <= 1e-15,
                "K1 scaled({x})"
            );
        }
        // continuity of K_ν e^x ≈ √(π/(2x)) up to 1e12: no underflow
        assert!((bessel_k0_scaled(1e12) * (2e12 / PI).sqrt() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn special_fresnel_limits() {
        // C(∞) = S(∞) = 1/2, with C(x) − 1/2 ≈ sin(πx²/2)/(πx), S(x) − 1/2 ≈ −cos(πx²/2)/(πx)
        // (DLMF §7.5 and §7.12).
        for x in [1e3, 1e4, 1e5, 1e6] {
            let (c, s) = fresnel_cs(x);
            let bound = 1.0 / (PI * x) * (1.0 + 1e-6);
            assert!(
                (c - 0.5).abs() <= bound && (s - 0.5).abs() <= bound,
                "x = {x}: {c}, {s}"
            );
        }
        // x = 1e6: πx²/2 = 5e11·π exactly a multiple of 2π, so C = 1/2 − O(x⁻³) and
        // S = 1/2 − 1/(πx) + O(x⁻⁵): this needs the exact reduction of the phase.
        let (c, s) = fresnel_cs(1e6);
        assert!((c - 0.5).abs() <= 1e-16, "C(1e6) = {c}");
        let s_want = 0.5 - 1.0 / (PI * 1e6);
        assert!((s - s_want).abs() <= 1e-16, "S(1e6) = {s} vs {s_want}");
        assert_eq!(fresnel_cs(f64::INFINITY), (0.5, 0.5));
        assert_eq!(fresnel_cs(f64::NEG_INFINITY), (-0.5, -0.5));
        assert_eq!(fresnel_cs(1e300), (0.5, 0.5));
    }

    #[test]
    fn special_switch_points_are_seamless() {
        // one ulp on either side of each switch-over point: values differ by O(ulp)
        let below = |p: f64| f64::from_bits(p.to_bits() - 1);
        let jy: [fn(f64) -> f64; 4] = [bessel_j0, bessel_j1, bessel_y0, bessel_y1];
        for p in [JY_SERIES_MAX, JY_ASYMPTOTIC_MIN] {
            for f in jy {
                assert!((f(below(p)) - f(p)).abs() <= 2e-15, "J/Y switch at {p}");
            }
            let d = (hankel1_0_scaled(below(p)) - hankel1_0_scaled(p)).norm();
            assert!(d <= 2e-15, "H0 scaled switch at {p}: {d:e}");
            let d = (hankel1_1_scaled(below(p)) - hankel1_1_scaled(p)).norm();
            assert!(d <= 2e-15, "H1 scaled switch at {p}: {d:e}");
        }
        let k: [fn(f64) -> f64; 4] = [bessel_k0, bessel_k1, bessel_k0_scaled, bessel_k1_scaled];
        for f in k {
            let (a, b) = (f(below(K_SERIES_MAX)), f(K_SERIES_MAX));
            assert!(((a - b) / b).abs() <= 2e-15, "K switch: {a} vs {b}");
        }
        let (a, b) = (
            fresnel_cs(below(FRESNEL_SERIES_MAX)),
            fresnel_cs(FRESNEL_SERIES_MAX),
        );
        assert!(
            (a.0 - b.0).abs() <= 2e-15 && (a.1 - b.1).abs() <= 2e-15,
            "Fresnel switch"
        );
    }

    #[test]
    fn special_invalid_and_limit_arguments() {
        for x in [0.0, -1.0, f64::NAN] {
            assert!(bessel_y0(x).is_nan() && bessel_y1(x).is_nan(), "Y({x})");
            assert!(bessel_k0(x).is_nan() && bessel_k1(x).is_nan(), "K({x})");
            assert!(
                bessel_k0_scaled(x).is_nan() && bessel_k1_scaled(x).is_nan(),
                "Ks({x})"
            );
            for h in [
                hankel1_0(x),
                hankel1_1(x),
                hankel1_0_scaled(x),
                hankel1_1_scaled(x),
            ] {
                assert!(h.re.is_nan() && h.im.is_nan(), "H({x})");
            }
        }
        assert!(bessel_j0(f64::NAN).is_nan() && fresnel_cs(f64::NAN).0.is_nan());
        assert_eq!(bessel_j0(0.0), 1.0);
        assert_eq!(bessel_j1(0.0), 0.0);
        assert_eq!(bessel_j0(f64::INFINITY), 0.0);
        assert_eq!(bessel_j1(f64::NEG_INFINITY), 0.0);
        assert_eq!(bessel_y0(f64::INFINITY), 0.0);
        assert_eq!(bessel_k1(f64::INFINITY), 0.0);
        assert_eq!(bessel_k0_scaled(f64::INFINITY), 0.0);
        assert_eq!(hankel1_1_scaled(f64::INFINITY), Complex64::new(0.0, 0.0));
        assert_eq!(fresnel_cs(0.0), (0.0, 0.0));
    }

    #[test]
    fn special_gauss_legendre_exactness() {
        let mut worst_mono = 0.0_f64;
        for n in 1..=200usize {
            let (x, w) = gauss_legendre(n);
            assert_eq!((x.len(), w.len()), (n, n));
            for i in 0..n {
                assert_eq!(x[i], -x[n - 1 - i], "n = {n}: symmetric nodes");
                assert_eq!(w[i], w[n - 1 - i], "n = {n}: symmetric weights");
                assert!(w[i] > 0.0 && x[i].abs() < 1.0);
            }
            assert!(x.windows(2).all(|p| p[0] < p[1]), "n = {n}: ascending");
            let sum: f64 = w.iter().sum();
            assert!(
                (sum - 2.0).abs() <= 4e-15,
                "n = {n}: Σw − 2 = {:e}",
                sum - 2.0
            );
            // degree 2n − 2 (the odd degree 2n − 1 vanishes by symmetry): ∫ x^(2n−2) = 2/(2n−1).
            // The node rounding (½ ulp) is amplified by the degree, up to ~400·1.1e-16.
            let d = 2 * n - 2;
            let q: f64 = x.iter().zip(&w).map(|(&x, &w)| w * x.powi(d as i32)).sum();
            let want = 2.0 / (2 * n - 1) as f64;
            let rel = ((q - want) / want).abs();
            assert!(rel <= 1e-13, "n = {n}: ∫x^{d} = {q} vs {want} ({rel:e})");
            worst_mono = worst_mono.max(rel);
            // a full polynomial of degree 2n − 1: ∫_{-1}^{1} (1+x)^(2n−1) dx = 2^(2n)/(2n)
            if n <= 100 {
                let m = 2 * n - 1;
                let q: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(&x, &w)| w * (1.0 + x).powi(m as i32))
                    .sum();
                let want = 2f64.powi(2 * n as i32) / (2 * n) as f64;
                let rel = ((q - want) / want).abs();
                assert!(
                    rel <= 1e-13,
                    "n = {n}: ∫(1+x)^{m} = {q} vs {want} ({rel:e})"
                );
            }
        }
        println!("Gauss–Legendre max relative error of ∫x^(2n−2), n ≤ 200: {worst_mono:.2e}");
        // degree 2n is not integrated exactly (the test above could fail)
        let (x, w) = gauss_legendre(5);
        let q: f64 = x.iter().zip(&w).map(|(&x, &w)| w * x.powi(10)).sum();
        assert!((q - 2.0 / 11.0).abs() > 1e-4);
        assert_eq!(gauss_legendre(0), (vec![], vec![]));
    }

    #[test]
    fn special_gauss_legendre_closed_forms() {
        let close = |a: f64, b: f64| (a - b).abs() <= 2.3e-16 * b.abs().max(1.0);
        let (x, w) = gauss_legendre(1);
        assert_eq!((x, w), (vec![0.0], vec![2.0]));
        let (x, w) = gauss_legendre(2);
        let r = 1.0 / 3f64.sqrt();
        assert!(close(x[0], -r) && close(x[1], r) && close(w[0], 1.0) && close(w[1], 1.0));
        let (x, w) = gauss_legendre(3);
        let r = 0.6f64.sqrt();
        assert!(close(x[0], -r) && x[1] == 0.0 && close(x[2], r));
        assert!(close(w[0], 5.0 / 9.0) && close(w[1], 8.0 / 9.0) && close(w[2], 5.0 / 9.0));
        // n = 4: x = ±√(3/7 ∓ (2/7)√(6/5)), w = (18 ± √30)/36
        let (x, w) = gauss_legendre(4);
        let (a, b) = (
            (3.0 / 7.0 - 2.0 / 7.0 * 1.2f64.sqrt()).sqrt(),
            (3.0 / 7.0 + 2.0 / 7.0 * 1.2f64.sqrt()).sqrt(),
        );
        let (wa, wb) = ((18.0 + 30f64.sqrt()) / 36.0, (18.0 - 30f64.sqrt()) / 36.0);
        assert!(
            close(x[0], -b) && close(x[1], -a) && close(x[2], a) && close(x[3], b),
            "{x:?}"
        );
        assert!(
            close(w[0], wb) && close(w[1], wa) && close(w[2], wa) && close(w[3], wb),
            "{w:?}"
        );
    }
}
