//! Propagation kernels between parallel planes a distance `z` apart (docs/equations.md §3.1).
//!
//! | kind | 2D kernel `h(x, y)` | 2D transfer function `H(νx, νy)` |
//! |---|---|---|
//! | [`KernelKind::Rsd`] (paper Eq. 6, 13) | `e^{jkr}/r` | `j e^{j2πqz}/q` (Weyl) |
//! | [`KernelKind::Rs1`] (Rayleigh–Sommerfeld I) | `(z/2π)(1/r − jk) e^{jkr}/r²` | `e^{j2πqz}` |
//! | [`KernelKind::Fresnel`] (paper Eq. 7) | `e^{jkz}/(jλz) e^{jkρ²/(2z)}` | `e^{jkz} e^{−jπλzν²}` |
//!
//! with `r = √(ρ² + z²)`, `q = √(1/λ² − ν²)` (cycles/m; `q = j√(ν² − 1/λ²)` when evanescent).
//!
//! In 1D the paper's RSD kernel is the `y = 0` slice of the 3D kernel, `e^{jk√(x²+z²)}/√(x²+z²)`,
//! not the 2D Green's function; its transfer function is `jπ H₀⁽¹⁾(2πqz)` (`2K₀(2π|q|z)` when
//! evanescent). The 1D Rayleigh–Sommerfeld I kernel is the exact line-source (2D-world) one,
//! `(jkz/2r) H₁⁽¹⁾(kr)`, whose transfer function is `e^{j2πqz}`; the 1D Fresnel kernel is
//! `e^{jkz}/√(jλz) e^{jkx²/(2z)}`, the paraxial limit of that RS-I kernel.
//!
//! Precision rules: distances and reduced phases are computed in f64 before any cast; the carrier
//! `e^{jkz}` is factored out and `k(r − z) = kρ²/(r + z)` is reduced modulo 2π in turns, so an f32
//! kernel sample carries no phase error beyond its own rounding.

use std::f64::consts::{FRAC_1_SQRT_2, PI, TAU};
use std::sync::OnceLock;

use num_complex::Complex64;

use crate::error::{Result, positive_finite};
use crate::math::special;

/// Which propagation kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KernelKind {
    /// The paper's Rayleigh–Sommerfeld diffraction kernel `e^{jkr}/r` (Eq. 6, 13).
    Rsd,
    /// The exact Rayleigh–Sommerfeld I kernel `(z/2π)(1/r − jk)e^{jkr}/r²`.
    Rs1,
    /// The Fresnel (paraxial) kernel (paper Eq. 7).
    Fresnel,
}

impl KernelKind {
    /// Short name as used on the command line (`rsd`, `rs1`, `fresnel`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Rsd => "rsd",
            Self::Rs1 => "rs1",
            Self::Fresnel => "fresnel",
        }
    }
}

/// Forward propagation uses `h`; backward (focusing, reconstruction) uses `h*`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Kernel `h`.
    Forward,
    /// Kernel `h*` (complex conjugate).
    Backward,
}

impl Direction {
    /// `forward` or `backward`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Forward => "forward",
            Self::Backward => "backward",
        }
    }
}

/// A kernel between two parallel planes: kind, wavelength `λ` (m), distance `z` (m), direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kernel {
    kind: KernelKind,
    wavelength: f64,
    z: f64,
    direction: Direction,
    /// `e^{jkz}`, forward orientation.
    carrier: Complex64,
}

/// `cr[i] + j·ci[i] = cis_turns(t[i])`: a pass over plain arrays that vectorises (the row and
/// column evaluators' middle pass).
#[inline]
fn cis_turns_split(t: &[f64], cr: &mut [f64], ci: &mut [f64]) {
    for ((cr, ci), &t) in cr.iter_mut().zip(ci.iter_mut()).zip(t) {
        let c = cis_turns(t);
        (*cr, *ci) = (c.re, c.im);
    }
}

/// `e^{j2π·turns}`: the turns are reduced to the nearest quarter exactly (by adding and
/// subtracting 1.5·2⁵²), then sine and cosine of the remainder (`|y| ≤ π/4`) come from their
/// Taylor series to degree 17/16 (truncation below 2e-16), about 4x faster than the libm pair.
/// No branches and no integer conversion (the quadrant is a select), so loops of it vectorise.
/// Accurate for `|turns| < 2^49`.
#[inline]
pub fn cis_turns(turns: f64) -> Complex64 {
    const ROUND: f64 = 6_755_399_441_055_744.0;
    // r = round(4·turns) (ties to even); exact for |4·turns| < 2⁵¹.
    let r = (4.0 * turns + ROUND) - ROUND;
    // The quadrant r − 4·round(r/4) ∈ {−2, −1, 0, 1, 2} (−2 and 2 are the same half turn).
    let k = r - 4.0 * ((0.25 * r + ROUND) - ROUND);
    // Exact: turns and r/4 are within 1/8 of each other.
    let y = TAU * (turns - 0.25 * r);
    let y2 = y * y;
    // sin y = y (1 − y²/3! + y⁴/5! − …), cos y = 1 − y²/2! + …
    let s = y
        * (1.0
            + y2 * (-1.0 / 6.0
                + y2 * (1.0 / 120.0
                    + y2 * (-1.0 / 5040.0
                        + y2 * (1.0 / 362_880.0
                            + y2 * (-1.0 / 39_916_800.0
                                + y2 * (1.0 / 6_227_020_800.0
                                    + y2 * (-1.0 / 1_307_674_368_000.0
                                        + y2 * (1.0 / 355_687_428_096_000.0)))))))));
    let c = 1.0
        + y2 * (-0.5
            + y2 * (1.0 / 24.0
                + y2 * (-1.0 / 720.0
                    + y2 * (1.0 / 40_320.0
                        + y2 * (-1.0 / 3_628_800.0
                            + y2 * (1.0 / 479_001_600.0
                                + y2 * (-1.0 / 87_178_291_200.0
                                    + y2 * (1.0 / 20_922_789_888_000.0))))))));
    let ka = k.abs();
    if ka == 1.0 {
        // A quarter turn either way: (−s, c)·k.
        Complex64::new(-s * k, c * k)
    } else {
        // None or a half turn: (c, s)·(1 − |k|).
        let sign = 1.0 - ka;
        Complex64::new(c * sign, s * sign)
    }
}

/// `e^{j2π·turns} − 1` without cancellation for small `turns`.
#[inline]
fn expm1_turns(turns: f64) -> Complex64 {
    // e^{jφ} − 1 = 2j sin(φ/2) e^{jφ/2}; the product has period π in φ/2, i.e. 1 in turns.
    let h = PI * (turns - turns.floor());
    let (s, c) = h.sin_cos();
    Complex64::new(0.0, 2.0 * s) * Complex64::new(c, s)
}

/// Gauss–Legendre rule of 16 points on [-1, 1], computed once.
fn gl16() -> &'static (Vec<f64>, Vec<f64>) {
    static RULE: OnceLock<(Vec<f64>, Vec<f64>)> = OnceLock::new();
    RULE.get_or_init(|| special::gauss_legendre(16))
}

/// Composite 16-point Gauss–Legendre of `f` over `[a, b]` in `panels` equal panels.
fn integrate(a: f64, b: f64, panels: usize, f: impl Fn(f64) -> Complex64) -> Complex64 {
    let (nodes, weights) = gl16();
    let panels = panels.max(1);
    let h = (b - a) / panels as f64;
    let mut acc = Complex64::new(0.0, 0.0);
    for p in 0..panels {
        let lo = a + p as f64 * h;
        let mid = lo + 0.5 * h;
        let mut part = Complex64::new(0.0, 0.0);
        for (t, w) in nodes.iter().zip(weights) {
            part += f(mid + 0.5 * h * t) * *w;
        }
        acc += part * (0.5 * h);
    }
    acc
}

/// Panels for a smooth oscillating integrand: a 16-point rule is exact to round-off for a phase
/// change of up to about 6 rad and a parameter span of about 1 per panel.
fn panels_for(span: f64, phase_change: f64) -> usize {
    let m = (span.abs() / 1.0).max(phase_change.abs() / 6.0).ceil();
    (m as usize).clamp(1, 1 << 16)
}

impl Kernel {
    /// A kernel; `wavelength` and `z` in metres, finite and > 0.
    pub fn new(kind: KernelKind, wavelength: f64, z: f64, direction: Direction) -> Result<Self> {
        let wavelength = positive_finite("wavelength (m)", wavelength)?;
        let z = positive_finite("z (m)", z)?;
        Ok(Self {
            kind,
            wavelength,
            z,
            direction,
            carrier: cis_turns(z / wavelength),
        })
    }

    /// The kernel kind.
    pub fn kind(&self) -> KernelKind {
        self.kind
    }

    /// Wavelength λ (m).
    pub fn wavelength(&self) -> f64 {
        self.wavelength
    }

    /// Plane distance z (m).
    pub fn z(&self) -> f64 {
        self.z
    }

    /// Forward (`h`) or backward (`h*`).
    pub fn direction(&self) -> Direction {
        self.direction
    }

    /// Wavenumber `k = 2π/λ` (rad/m).
    pub fn k(&self) -> f64 {
        TAU / self.wavelength
    }

    /// The same kernel in the other direction.
    pub fn reversed(&self) -> Self {
        let direction = match self.direction {
            Direction::Forward => Direction::Backward,
            Direction::Backward => Direction::Forward,
        };
        Self { direction, ..*self }
    }

    #[inline]
    fn orient(&self, v: Complex64) -> Complex64 {
        match self.direction {
            Direction::Forward => v,
            Direction::Backward => v.conj(),
        }
    }

    /// The carrier `e^{jkz}` (forward orientation), from `z/λ` reduced in turns.
    #[inline]
    fn carrier(&self) -> Complex64 {
        self.carrier
    }

    /// Turns of `k(r − z)` for a transverse distance `ρ` (m): `ρ²/((r + z)λ)`, no cancellation.
    #[inline]
    fn excess_turns(&self, rho2: f64, r: f64) -> f64 {
        rho2 / ((r + self.z) * self.wavelength)
    }

    /// Point value of the 2D kernel at transverse offset `(x, y)` (m); unit 1/m².
    pub fn eval2(&self, x: f64, y: f64) -> Complex64 {
        let (z, k) = (self.z, self.k());
        let rho2 = x * x + y * y;
        let v = match self.kind {
            KernelKind::Rsd | KernelKind::Rs1 => {
                let r = (rho2 + z * z).sqrt();
                let ph = self.carrier() * cis_turns(self.excess_turns(rho2, r));
                if self.kind == KernelKind::Rsd {
                    ph / r
                } else {
                    ph * Complex64::new(1.0 / r, -k) * (z / (TAU * r * r))
                }
            }
            KernelKind::Fresnel => {
                let amp = Complex64::new(0.0, -1.0 / (self.wavelength * z)); // 1/(jλz)
                amp * self.carrier() * cis_turns(rho2 / (2.0 * z * self.wavelength))
            }
        };
        self.orient(v)
    }

    /// `out[i] = scale · eval2(xs[i], y)` (bit for bit): one row of a kernel table, with the
    /// kernel's kind and direction looked at once and the work in passes over chunks of plain
    /// f64 arrays (distances and turns, then [`cis_turns`], then the complex products), loops
    /// without branches that vectorise.
    pub fn eval2_row(&self, y: f64, xs: &[f64], scale: f64, out: &mut [Complex64]) {
        const CHUNK: usize = 128;
        let (z, k, lambda) = (self.z, self.k(), self.wavelength);
        let carrier = self.carrier();
        let conj = self.direction == Direction::Backward;
        let orient = |v: Complex64| if conj { v.conj() } else { v };
        let fresnel_amp = Complex64::new(0.0, -1.0 / (lambda * z)); // 1/(jλz)
        let (mut r, mut t) = ([0.0; CHUNK], [0.0; CHUNK]);
        let (mut cr, mut ci) = ([0.0; CHUNK], [0.0; CHUNK]);
        for (xs, out) in xs.chunks(CHUNK).zip(out.chunks_mut(CHUNK)) {
            let n = xs.len();
            let (r, t, cr, ci) = (&mut r[..n], &mut t[..n], &mut cr[..n], &mut ci[..n]);
            if self.kind == KernelKind::Fresnel {
                for (t, &x) in t.iter_mut().zip(xs) {
                    let rho2 = x * x + y * y;
                    *t = rho2 / (2.0 * z * lambda);
                }
            } else {
                for ((r, t), &x) in r.iter_mut().zip(t.iter_mut()).zip(xs) {
                    let rho2 = x * x + y * y;
                    *r = (rho2 + z * z).sqrt();
                    *t = rho2 / ((*r + z) * lambda);
                }
            }
            cis_turns_split(t, cr, ci);
            let terms = out.iter_mut().zip(cr.iter().zip(ci.iter())).zip(r.iter());
            match self.kind {
                KernelKind::Rsd => {
                    for ((o, (&cr, &ci)), &r) in terms {
                        let ph = carrier * Complex64::new(cr, ci);
                        *o = orient(ph / r) * scale;
                    }
                }
                KernelKind::Rs1 => {
                    for ((o, (&cr, &ci)), &r) in terms {
                        let ph = carrier * Complex64::new(cr, ci);
                        let v = ph * Complex64::new(1.0 / r, -k) * (z / (TAU * r * r));
                        *o = orient(v) * scale;
                    }
                }
                KernelKind::Fresnel => {
                    for ((o, (&cr, &ci)), _) in terms {
                        let v = fresnel_amp * carrier * Complex64::new(cr, ci);
                        *o = orient(v) * scale;
                    }
                }
            }
        }
    }

    /// Point value of the 1D kernel at transverse offset `x` (m); unit 1/m (RSD: 1/m as the
    /// 3D kernel's slice; Fresnel and RS-I: 1/√m·√m… see the module docs for their forms).
    pub fn eval1(&self, x: f64) -> Complex64 {
        let (z, k) = (self.z, self.k());
        let rho2 = x * x;
        let v = match self.kind {
            KernelKind::Rsd => {
                let r = (rho2 + z * z).sqrt();
                self.carrier() * cis_turns(self.excess_turns(rho2, r)) / r
            }
            KernelKind::Rs1 => {
                // (jkz / 2r) H1(kr) = (jkz / 2r) H1s(kr) e^{jkz} e^{jk(r−z)}
                let r = (rho2 + z * z).sqrt();
                let h = special::hankel1_1_scaled(k * r);
                Complex64::new(0.0, k * z / (2.0 * r))
                    * h
                    * self.carrier()
                    * cis_turns(self.excess_turns(rho2, r))
            }
            KernelKind::Fresnel => {
                self.fresnel1_amplitude()
                    * self.carrier()
                    * cis_turns(rho2 / (2.0 * z * self.wavelength))
            }
        };
        self.orient(v)
    }

    /// `1/√(jλz)` with the principal root, `√j = e^{jπ/4}`.
    fn fresnel1_amplitude(&self) -> Complex64 {
        Complex64::new(FRAC_1_SQRT_2, -FRAC_1_SQRT_2) / (self.wavelength * self.z).sqrt()
    }

    /// The phase `k(r − z − ρ²/2z)` (rad) by which the RSD kernel leads the Fresnel kernel at
    /// transverse distance `ρ` (m), evaluated as `−kρ⁴/(2z(r+z)²)` to avoid cancellation.
    pub fn rsd_minus_fresnel_phase(&self, rho: f64) -> f64 {
        let z = self.z;
        let r = (rho * rho + z * z).sqrt();
        -self.k() * rho.powi(4) / (2.0 * z * (r + z) * (r + z))
    }

    /// The leading Fresnel phase-error bound `kρ⁴/(8z³)` (rad) at transverse distance `ρ` (m).
    pub fn fresnel_phase_error_bound(&self, rho: f64) -> f64 {
        self.k() * rho.powi(4) / (8.0 * self.z.powi(3))
    }

    /// Local spatial frequency (cycles/m) of the kernel's phase along a transverse axis at
    /// offset `u` (m) on that axis, with total transverse distance `ρ` (m): `u/(λr)` for RSD and
    /// RS-I (always below `1/λ`), `u/(λz)` for Fresnel.
    pub fn local_frequency(&self, u: f64, rho: f64) -> f64 {
        match self.kind {
            KernelKind::Rsd | KernelKind::Rs1 => {
                u.abs() / (self.wavelength * (rho * rho + self.z * self.z).sqrt())
            }
            KernelKind::Fresnel => u.abs() / (self.wavelength * self.z),
        }
    }

    /// The transverse offset (m) beyond which point samples at `spacing` (m) alias along one axis
    /// (local frequency above `1/(2Δ)`), or `None` if they never alias.
    /// RSD/RS-I: `z·tan(asin(λ/(2Δ)))` for `Δ > λ/2`; Fresnel: `λz/(2Δ)`.
    pub fn alias_offset(&self, spacing: f64) -> Option<f64> {
        let s = self.wavelength / (2.0 * spacing);
        match self.kind {
            KernelKind::Rsd | KernelKind::Rs1 => {
                if s >= 1.0 {
                    None
                } else {
                    Some(self.z * s / (1.0 - s * s).sqrt())
                }
            }
            KernelKind::Fresnel => Some(self.wavelength * self.z / (2.0 * spacing)),
        }
    }

    /// Turns of `e^{j2πqz}` relative to the carrier: `z(q − 1/λ) = −zν²/(1/λ + q)` for
    /// propagating `ν² = νx² + νy²` (cycles²/m²); returns `(q, turns)`, or `None` when evanescent.
    fn q_and_turns(&self, nu2: f64) -> Option<(f64, f64)> {
        let inv = 1.0 / self.wavelength;
        let nu = nu2.sqrt();
        if nu < inv {
            // (1/λ − ν)(1/λ + ν) avoids cancellation at the cutoff.
            let q = ((inv - nu) * (inv + nu)).sqrt();
            Some((q, -self.z * nu2 / (inv + q)))
        } else {
            None
        }
    }

    /// `|q| = √(ν² − 1/λ²)` for evanescent `ν² > 1/λ²`.
    fn kappa(&self, nu2: f64) -> f64 {
        let inv = 1.0 / self.wavelength;
        let nu = nu2.sqrt();
        ((nu - inv) * (nu + inv)).sqrt()
    }

    /// The 2D transfer function `H(νx, νy)` (νs in cycles/m), the Fourier transform
    /// `∫∫ h(x,y) e^{−j2π(νx x + νy y)} dx dy` of [`Kernel::eval2`].
    pub fn transfer2(&self, nux: f64, nuy: f64) -> Complex64 {
        let nu2 = nux * nux + nuy * nuy;
        let v = match self.kind {
            KernelKind::Fresnel => {
                self.carrier() * cis_turns(-0.5 * self.wavelength * self.z * nu2)
            }
            KernelKind::Rs1 | KernelKind::Rsd => match self.q_and_turns(nu2) {
                Some((q, turns)) => {
                    let e = self.carrier() * cis_turns(turns);
                    if self.kind == KernelKind::Rs1 {
                        e
                    } else {
                        Complex64::new(0.0, 1.0 / q) * e
                    }
                }
                None => Complex64::new(self.evanescent_amplitude(nu2), 0.0),
            },
        };
        self.orient(v)
    }

    /// The real transfer function `e^{−2πκz}` (RS-I) or `e^{−2πκz}/κ` (RSD) of an evanescent
    /// `ν² > 1/λ²`, `κ = √(ν² − 1/λ²)`.
    fn evanescent_amplitude(&self, nu2: f64) -> f64 {
        let kappa = self.kappa(nu2);
        let e = (-TAU * kappa * self.z).exp();
        if self.kind == KernelKind::Rs1 {
            e
        } else {
            e / kappa
        }
    }

    /// `|transfer2(nux, nuy)|²` from its closed form, without the phase: `1/q²` (RSD) or 1
    /// (RS-I, Fresnel) where propagating, `e^{−4πκz}/κ²` or `e^{−4πκz}` where evanescent. Equal
    /// to `transfer2(..).norm_sqr()` to a few ulp (which that carries in `|e^{jφ}|²`).
    pub fn transfer2_power(&self, nux: f64, nuy: f64) -> f64 {
        let nu2 = nux * nux + nuy * nuy;
        match self.kind {
            KernelKind::Fresnel => 1.0,
            KernelKind::Rs1 | KernelKind::Rsd => match self.q_and_turns(nu2) {
                Some((q, _)) if self.kind == KernelKind::Rsd => 1.0 / (q * q),
                Some(_) => 1.0,
                None => self.evanescent_amplitude(nu2).powi(2),
            },
        }
    }

    /// `out[i] = scale · transfer2(nux, nuys[i])` where `keep[i]`, else zero (bit for bit): a
    /// column of a transfer-function table, the propagating entries in passes without branches
    /// (q and the phase turns, then [`cis_turns`], then the products), the rare evanescent ones
    /// through [`Kernel::transfer2`].
    pub fn transfer2_col(
        &self,
        nux: f64,
        nuys: &[f64],
        keep: &[bool],
        scale: f64,
        out: &mut [Complex64],
    ) {
        const CHUNK: usize = 128;
        let (z, lambda) = (self.z, self.wavelength);
        let inv = 1.0 / lambda;
        let carrier = self.carrier();
        let conj = self.direction == Direction::Backward;
        let orient = |v: Complex64| if conj { v.conj() } else { v };
        let fresnel = self.kind == KernelKind::Fresnel;
        let (mut q, mut t) = ([0.0; CHUNK], [0.0; CHUNK]);
        let (mut cr, mut ci) = ([0.0; CHUNK], [0.0; CHUNK]);
        let chunks = nuys.chunks(CHUNK).zip(keep.chunks(CHUNK));
        for ((nuys, keep), out) in chunks.zip(out.chunks_mut(CHUNK)) {
            let n = nuys.len();
            let (q, t, cr, ci) = (&mut q[..n], &mut t[..n], &mut cr[..n], &mut ci[..n]);
            for ((q, t), &nuy) in q.iter_mut().zip(t.iter_mut()).zip(nuys) {
                let nu2 = nux * nux + nuy * nuy;
                if fresnel {
                    *t = -0.5 * lambda * z * nu2;
                } else {
                    // Kernel::q_and_turns; NaN where evanescent (taken apart below).
                    let nu = nu2.sqrt();
                    *q = ((inv - nu) * (inv + nu)).sqrt();
                    *t = -z * nu2 / (inv + *q);
                }
            }
            cis_turns_split(t, cr, ci);
            for (i, o) in out[..n].iter_mut().enumerate() {
                if !keep[i] {
                    *o = Complex64::new(0.0, 0.0);
                    continue;
                }
                let nuy = nuys[i];
                let v = if fresnel {
                    carrier * Complex64::new(cr[i], ci[i])
                } else if (nux * nux + nuy * nuy).sqrt() < inv {
                    let e = carrier * Complex64::new(cr[i], ci[i]);
                    if self.kind == KernelKind::Rs1 {
                        e
                    } else {
                        Complex64::new(0.0, 1.0 / q[i]) * e
                    }
                } else {
                    *o = self.transfer2(nux, nuy) * scale;
                    continue;
                };
                *o = orient(v) * scale;
            }
        }
    }

    /// The 1D transfer function `H(ν)` (cycles/m) of [`Kernel::eval1`].
    pub fn transfer1(&self, nu: f64) -> Complex64 {
        if self.kind != KernelKind::Rsd {
            return self.transfer2(nu, 0.0);
        }
        let nu2 = nu * nu;
        let v = match self.q_and_turns(nu2) {
            Some((q, turns)) => {
                // jπ H0(2πqz) = jπ H0s(u) e^{ju}, e^{ju} = e^{j2πqz}
                let u = TAU * q * self.z;
                let h = special::hankel1_0_scaled(u.max(f64::MIN_POSITIVE));
                Complex64::new(0.0, PI) * h * self.carrier() * cis_turns(turns)
            }
            None => {
                let u = TAU * self.kappa(nu2) * self.z;
                let u = u.max(f64::MIN_POSITIVE);
                Complex64::new(2.0 * special::bessel_k0_scaled(u) * (-u).exp(), 0.0)
            }
        };
        self.orient(v)
    }

    /// The 1D kernel integrated over the cell `[x − Δ/2, x + Δ/2]` (dimension as
    /// [`Kernel::eval1`] times metres): the exact discretisation for a field that is constant over
    /// each cell, finite also where the point value is singular (`z → 0`).
    pub fn cell1(&self, x: f64, spacing: f64) -> Complex64 {
        let (a, b) = (x - 0.5 * spacing, x + 0.5 * spacing);
        let z = self.z;
        let lam = self.wavelength;
        let v = match self.kind {
            KernelKind::Rsd => {
                // ∫ e^{jkr}/r dx = ∫ e^{jkz cosh t} dt, x = z sinh t; cosh t − 1 = 2 sinh²(t/2).
                let (ta, tb) = ((a / z).asinh(), (b / z).asinh());
                let dphi = self.k() * self.radial_span(a, b);
                let sum = integrate(ta, tb, panels_for(tb - ta, dphi), |t| {
                    let s = (0.5 * t).sinh();
                    cis_turns(2.0 * z * s * s / lam)
                });
                self.carrier() * sum
            }
            KernelKind::Rs1 => {
                // x = z tan θ: ∫ (jkz/2r) H1(kr) dx = ∫ (jkz/2) sec θ H1(kz sec θ) dθ.
                let k = self.k();
                let (ta, tb) = ((a / z).atan(), (b / z).atan());
                let dphi = k * self.radial_span(a, b);
                let sum = integrate(ta, tb, panels_for(4.0 * (tb - ta), dphi), |th| {
                    let (s, c) = th.sin_cos();
                    let sec = 1.0 / c;
                    let r = z * sec;
                    // k(r − z)/2π = z (sec − 1)/λ = z tan²θ / ((sec + 1) λ)
                    let tan = s / c;
                    let turns = z * tan * tan / ((sec + 1.0) * lam);
                    Complex64::new(0.0, 0.5 * k * z * sec)
                        * special::hankel1_1_scaled(k * r)
                        * cis_turns(turns)
                });
                self.carrier() * sum
            }
            KernelKind::Fresnel => {
                self.fresnel1_amplitude() * self.carrier() * self.fresnel_chirp_integral(a, b)
            }
        };
        self.orient(v) / spacing
    }

    /// `∫_a^b e^{jπx²/(λz)} dx` through the Fresnel integrals, exact.
    fn fresnel_chirp_integral(&self, a: f64, b: f64) -> Complex64 {
        let scale = (2.0 / (self.wavelength * self.z)).sqrt();
        let (ca, sa) = special::fresnel_cs(a * scale);
        let (cb, sb) = special::fresnel_cs(b * scale);
        Complex64::new(cb - ca, sb - sa) / scale
    }

    /// `|r(b) − r(a)|`-like span of the distance over `[a, b]`, for choosing quadrature panels.
    fn radial_span(&self, a: f64, b: f64) -> f64 {
        let r = |u: f64| (u * u + self.z * self.z).sqrt();
        if a < 0.0 && b > 0.0 {
            (r(a) - self.z) + (r(b) - self.z)
        } else {
            (r(b) - r(a)).abs()
        }
    }

    /// Average of the 2D kernel over the cell `[x ± Δx/2] × [y ± Δy/2]` (unit of
    /// [`Kernel::eval2`]), exact for a cell-wise constant field and finite as `z → 0`.
    pub fn cell2(&self, x: f64, y: f64, dx: f64, dy: f64) -> Complex64 {
        let (x0, x1, y0, y1) = (x - 0.5 * dx, x + 0.5 * dx, y - 0.5 * dy, y + 0.5 * dy);
        let v = match self.kind {
            KernelKind::Fresnel => {
                // Separable: e^{jkz}/(jλz) ∫ e^{jπx²/λz} dx ∫ e^{jπy²/λz} dy.
                let amp = Complex64::new(0.0, -1.0 / (self.wavelength * self.z));
                amp * self.carrier()
                    * self.fresnel_chirp_integral(x0, x1)
                    * self.fresnel_chirp_integral(y0, y1)
            }
            KernelKind::Rsd | KernelKind::Rs1 => {
                // Counter-clockwise boundary: bottom, right, top, left.
                let e = self.edge_integral((x0, y0), (x1, y0))
                    + self.edge_integral((x1, y0), (x1, y1))
                    - self.edge_integral((x0, y1), (x1, y1))
                    - self.edge_integral((x0, y0), (x0, y1));
                self.carrier() * e
            }
        };
        self.orient(v) / (dx * dy)
    }

    /// Radial antiderivative `G(ρ) = e^{−jkz} ∫_0^ρ h(s) s ds` of the 2D RSD / RS-I kernels.
    fn radial_antiderivative(&self, rho: f64) -> Complex64 {
        let z = self.z;
        let rho2 = rho * rho;
        let r = (rho2 + z * z).sqrt();
        let em1 = expm1_turns(self.excess_turns(rho2, r));
        match self.kind {
            // ∫ e^{jkR} dR from z to r, over e^{jkz}: (e^{jk(r−z)} − 1)/(jk)
            KernelKind::Rsd => em1 / Complex64::new(0.0, self.k()),
            // (1/2π)(1 − (z/r) e^{jk(r−z)}) = (1/2π)[(1 − z/r) − (z/r)(e^{jk(r−z)} − 1)]
            KernelKind::Rs1 => (Complex64::new(rho2 / (r * (r + z)), 0.0) - em1 * (z / r)) / TAU,
            KernelKind::Fresnel => unreachable!("the Fresnel cell is separable"),
        }
    }

    /// `∫ G(ρ) dθ` along the straight segment `p → q` (Green's theorem: the cell integral of a
    /// radial function is the boundary integral of its radial antiderivative against `dθ`).
    fn edge_integral(&self, p: (f64, f64), q: (f64, f64)) -> Complex64 {
        let (ex, ey) = (q.0 - p.0, q.1 - p.1);
        let len = (ex * ex + ey * ey).sqrt();
        let (ux, uy) = (ex / len, ey / len);
        // Signed distance of the line from the origin, and arc parameters of the ends.
        let d = p.0 * uy - p.1 * ux;
        let (s1, s2) = (p.0 * ux + p.1 * uy, q.0 * ux + q.1 * uy);
        let ad = d.abs();
        if ad <= 1e-13 * len {
            // The line passes through the origin: dθ = 0 along it, and G(0) = 0.
            return Complex64::new(0.0, 0.0);
        }
        // s = |d| sinh w  ⇒  dθ = sign(d) dw / cosh w, ρ = |d| cosh w.
        let (w1, w2) = ((s1 / ad).asinh(), (s2 / ad).asinh());
        let r = |s: f64| (s * s + ad * ad + self.z * self.z).sqrt();
        let span_r = if s1 < 0.0 && s2 > 0.0 {
            (r(s1) - r(0.0)) + (r(s2) - r(0.0))
        } else {
            (r(s2) - r(s1)).abs()
        };
        let sum = integrate(w1, w2, panels_for(w2 - w1, self.k() * span_r), |w| {
            let ch = w.cosh();
            self.radial_antiderivative(ad * ch) / ch
        });
        sum * d.signum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cis_turns_matches_libm() {
        let mut worst = 0.0_f64;
        for i in 0..200_001 {
            let t = -3.0 + i as f64 * 3e-5 + 1e-7;
            let (s, c) = (TAU * (t - t.floor())).sin_cos();
            let v = cis_turns(t);
            worst = worst.max((v.re - c).abs()).max((v.im - s).abs());
        }
        // Every quadrant's boundaries (the branch-free select), negative and large turns.
        for q in -12..=12 {
            for e in [-1e-12, 0.0, 1e-12, 1e-7] {
                for base in [0.0, 1e6, -3e8, 2e12] {
                    let t = base + 0.125 * f64::from(q) + e;
                    let (s, c) = (TAU * (t - t.floor())).sin_cos();
                    let v = cis_turns(t);
                    worst = worst.max((v.re - c).abs()).max((v.im - s).abs());
                }
            }
        }
        // libm's own argument 2π·frac(t) carries ~1 ulp; both are within a few ulp.
        assert!(worst < 2e-15, "{worst:e}");
        for t in [0.0, 0.25, 0.5, 0.75, 1.0, -0.25, 1e6 + 0.125] {
            let v = cis_turns(t);
            let w = Complex64::new((TAU * t).cos(), (TAU * t).sin());
            assert!((v - w).norm() < 1e-9, "{t}: {v} vs {w}");
        }
        assert_eq!(cis_turns(0.25), Complex64::new(0.0, 1.0));
    }

    /// The closed-form power equals the evaluated transfer function's to 1e-14 relative:
    /// every kind, propagating and evanescent, near the cutoff.
    #[test]
    fn transfer2_power_equals_norm_sqr() {
        let lambda = 0.6328e-6;
        for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
            for z in [3e-6, 40e-6, 2.0] {
                let k = Kernel::new(kind, lambda, z, Direction::Backward).unwrap();
                for i in -80..=80 {
                    for nux in [0.0, 0.3 / lambda, 0.999 / lambda] {
                        let nuy = f64::from(i) / 60.0 / lambda;
                        let want = k.transfer2(nux, nuy).norm_sqr();
                        let got = k.transfer2_power(nux, nuy);
                        assert!(
                            got == want || (got - want).abs() <= 1e-14 * want,
                            "{kind:?} z={z} ({nux}, {nuy}): {got:e} vs {want:e}"
                        );
                    }
                }
            }
        }
    }

    /// The column evaluator of transfer functions is `transfer2`, bit for bit: every kind, both
    /// directions, propagating and evanescent frequencies, kept and dropped entries.
    #[test]
    fn transfer2_col_equals_transfer2() {
        let lambda = 0.6328e-6;
        let nuys: Vec<f64> = (-60..=60).map(|i| f64::from(i) / 50.0 / lambda).collect();
        let keep: Vec<bool> = (0..nuys.len()).map(|i| i % 7 != 3).collect();
        for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
            for dir in [Direction::Forward, Direction::Backward] {
                for z in [3e-6, 40e-6, 2.0] {
                    let k = Kernel::new(kind, lambda, z, dir).unwrap();
                    for nux in [0.0, 0.3 / lambda, -0.9 / lambda, 1.05 / lambda] {
                        let mut col = vec![Complex64::new(f64::NAN, 0.0); nuys.len()];
                        k.transfer2_col(nux, &nuys, &keep, 0.25, &mut col);
                        for ((&nuy, &kp), v) in nuys.iter().zip(&keep).zip(&col) {
                            let want = if kp {
                                k.transfer2(nux, nuy) * 0.25
                            } else {
                                Complex64::new(0.0, 0.0)
                            };
                            assert_eq!(
                                (v.re.to_bits(), v.im.to_bits()),
                                (want.re.to_bits(), want.im.to_bits()),
                                "{kind:?} {dir:?} z={z} ({nux}, {nuy})"
                            );
                        }
                    }
                }
            }
        }
    }

    /// The row evaluator is the point evaluator, bit for bit: every kind, both directions,
    /// on and off axis, near and far.
    #[test]
    fn eval2_row_equals_eval2() {
        let xs: Vec<f64> = (-40..=40).map(|i| f64::from(i) * 0.37e-6 + 1e-9).collect();
        for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
            for dir in [Direction::Forward, Direction::Backward] {
                for z in [3e-6, 40e-6, 2.0] {
                    let k = Kernel::new(kind, 0.6328e-6, z, dir).unwrap();
                    for y in [0.0, -5e-6, 1.1e-5] {
                        let mut row = vec![Complex64::new(f64::NAN, 0.0); xs.len()];
                        k.eval2_row(y, &xs, 0.7, &mut row);
                        for (&x, v) in xs.iter().zip(&row) {
                            let want = k.eval2(x, y) * 0.7;
                            assert_eq!(
                                (v.re.to_bits(), v.im.to_bits()),
                                (want.re.to_bits(), want.im.to_bits()),
                                "{kind:?} {dir:?} z={z} ({x}, {y})"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn expm1_is_accurate_for_small_phases() {
        let t = 1e-12;
        let v = expm1_turns(t);
        let want = Complex64::new(-(TAU * t).powi(2) / 2.0, TAU * t);
        assert!((v - want).norm() / want.norm() < 1e-12);
    }

    #[test]
    fn rsd_minus_fresnel_phase_is_stable() {
        let k = Kernel::new(KernelKind::Rsd, 1e-6, 1.0, Direction::Forward).unwrap();
        // Tiny ρ: the naive difference cancels to 0 or noise; the stable form gives −kρ⁴/(8z³).
        let rho: f64 = 1e-4;
        let exact = -k.k() * rho.powi(4) / (8.0 * 1.0);
        assert!((k.rsd_minus_fresnel_phase(rho) - exact).abs() / exact.abs() < 1e-6);
    }

    #[test]
    fn fresnel_transfer_function_and_backward_orientation() {
        let k = Kernel::new(KernelKind::Fresnel, 1.0, 5.0, Direction::Forward).unwrap();
        let nu = 0.3;
        let h = k.transfer1(nu);
        let want = k.carrier * cis_turns(-0.5 * 1.0 * 5.0 * nu * nu);
        assert!((h - want).norm() < 1e-14);
        let b = k.reversed();
        assert!((b.transfer1(nu) - want.conj()).norm() < 1e-14);
        assert!((b.eval1(0.7) - k.eval1(0.7).conj()).norm() < 1e-15);
    }
}
