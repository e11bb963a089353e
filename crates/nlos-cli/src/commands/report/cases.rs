//! The cases of `nlos report`: each a propagation problem with an independent reference (a
//! closed form, or a direct f64 sum) and the plans to run on it.

use ndarray::{Array1, Array2};
use nlos_core::propagation::{ErrorReference, PropagationMethod as M, Sampling as S};
use nlos_core::{Direction, Grid1, Grid2, Kernel, KernelKind, Precision};
use num_complex::Complex64;

/// A field and its grids: 1D or 2D.
pub enum Data {
    /// `(input grid, output grid, field)`.
    D1(Grid1, Grid1, Array1<Complex64>),
    /// `(input grid, output grid, field)`, array order `[y, x]`.
    D2(Grid2, Grid2, Array2<Complex64>),
}

/// One plan to run on a case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variant {
    /// The method (`Auto`: the planner's choice).
    pub method: M,
    /// The kernel sampling.
    pub sampling: S,
    /// The working precision.
    pub precision: Precision,
}

/// A propagation case.
pub struct Case {
    /// Short name (file names).
    pub name: String,
    /// What it is.
    pub description: String,
    /// What the error is measured against.
    pub reference: &'static str,
    /// The field model the plans are told.
    pub model: ErrorReference,
    /// The kernel.
    pub kernel: Kernel,
    /// Field and grids.
    pub data: Data,
    /// The reference output.
    pub want: Vec<Complex64>,
    /// The plans to run.
    pub variants: Vec<Variant>,
}

/// The plans run on every case: each method and sampling rule, f64 and f32 for the FFT paths,
/// and the planner's choice; the reference's own method is left out.
fn variants(kind: KernelKind, reference: (M, S)) -> Vec<Variant> {
    let transfer = if kind == KernelKind::Fresnel {
        M::FresnelTf
    } else {
        M::Asm
    };
    let v = |method, sampling, precision| Variant {
        method,
        sampling,
        precision,
    };
    let mut out = vec![
        v(M::Direct, S::Point, Precision::F64),
        v(M::Direct, S::Cell, Precision::F64),
    ];
    for p in [Precision::F64, Precision::F32] {
        out.push(v(M::Fft, S::Point, p));
        out.push(v(M::Fft, S::Cell, p));
        out.push(v(transfer, S::Point, p));
    }
    out.push(v(M::Auto, S::Auto, Precision::F64));
    out.retain(|x| (x.method, x.sampling) != reference);
    out
}

/// A square aperture covering the central half of an `n × n` grid.
fn square(n: usize) -> Array2<Complex64> {
    let c = (n as f64 - 1.0) / 2.0;
    Array2::from_shape_fn((n, n), |(i, j)| {
        let inside =
            (i as f64 - c).abs() <= n as f64 / 4.0 && (j as f64 - c).abs() <= n as f64 / 4.0;
        Complex64::new(f64::from(u8::from(inside)), 0.0)
    })
}

/// A slit over the central half of `n` samples.
fn slit(n: usize) -> Array1<Complex64> {
    let c = (n as f64 - 1.0) / 2.0;
    Array1::from_shape_fn(n, |j| {
        Complex64::new(
            f64::from(u8::from((j as f64 - c).abs() <= n as f64 / 4.0)),
            0.0,
        )
    })
}

/// `e^{−x²/w² + jax}` on a grid.
fn gaussian(g: &Grid1, w: f64, a: f64) -> Array1<Complex64> {
    Array1::from_iter(
        g.coords()
            .iter()
            .map(|&x| Complex64::from_polar((-(x / w).powi(2)).exp(), a * x)),
    )
}

/// Neumaier-compensated complex sum: the references' own rounding stays near one unit of the
/// last place of the result.
#[derive(Default)]
struct Kahan {
    sum: Complex64,
    comp: Complex64,
}

impl Kahan {
    fn add(&mut self, v: Complex64) {
        fn one(sum: &mut f64, comp: &mut f64, v: f64) {
            let t = *sum + v;
            *comp += if sum.abs() >= v.abs() {
                (*sum - t) + v
            } else {
                (v - t) + *sum
            };
            *sum = t;
        }
        one(&mut self.sum.re, &mut self.comp.re, v.re);
        one(&mut self.sum.im, &mut self.comp.im, v.im);
    }

    fn value(&self) -> Complex64 {
        self.sum + self.comp
    }
}

/// Offsets `x_out[n] − x_in[m]` for `t = n − m + N_in − 1`.
fn offsets(gi: &Grid1, go: &Grid1) -> Vec<f64> {
    let d0 = go.start() - gi.start();
    (0..gi.len() + go.len() - 1)
        .map(|t| d0 + (t as f64 - (gi.len() as f64 - 1.0)) * gi.spacing())
        .collect()
}

/// The direct f64 sum `Σ_m f_m K(x_n − x_m)` with the kernel weights `weight(ox, oy)`, each
/// evaluated once per offset.
fn direct2(
    gi: &Grid2,
    go: &Grid2,
    f: &Array2<Complex64>,
    weight: impl Fn(f64, f64) -> Complex64 + Sync,
) -> Vec<Complex64> {
    use rayon::prelude::*;
    let (ox, oy) = (offsets(&gi.x, &go.x), offsets(&gi.y, &go.y));
    let table: Vec<Complex64> = (0..oy.len() * ox.len())
        .into_par_iter()
        .map(|t| weight(ox[t % ox.len()], oy[t / ox.len()]))
        .collect();
    let (niy, nix) = f.dim();
    let (noy, nox) = (go.y.len(), go.x.len());
    (0..noy * nox)
        .into_par_iter()
        .map(|n| {
            let (r, c) = (n / nox, n % nox);
            let mut acc = Kahan::default();
            for i in 0..niy {
                let row = (r + niy - 1 - i) * ox.len();
                for j in 0..nix {
                    acc.add(f[[i, j]] * table[row + c + nix - 1 - j]);
                }
            }
            acc.value()
        })
        .collect()
}

/// The same in 1D.
fn direct1(
    gi: &Grid1,
    go: &Grid1,
    f: &Array1<Complex64>,
    weight: impl Fn(f64) -> Complex64 + Sync,
) -> Vec<Complex64> {
    use rayon::prelude::*;
    let o = offsets(gi, go);
    let table: Vec<Complex64> = o.par_iter().map(|&x| weight(x)).collect();
    let ni = gi.len();
    (0..go.len())
        .into_par_iter()
        .map(|n| {
            let mut acc = Kahan::default();
            for m in 0..ni {
                acc.add(f[m] * table[n + ni - 1 - m]);
            }
            acc.value()
        })
        .collect()
}

/// The near-field cases: a sharp-edged square aperture (the cells model) at z = Δ/100, Δ/10,
/// 3Δ and 10Δ, RS-I kernel, against the direct sum of cell integrals.
fn near_field(n: usize) -> nlos_core::Result<Vec<Case>> {
    let (lam, d) = (1e-6, 0.5e-6);
    let g = Grid2::square(n, d)?;
    let mut out = Vec::new();
    for (label, zr) in [("0.01", 0.01), ("0.1", 0.1), ("3", 3.0), ("10", 10.0)] {
        let k = Kernel::new(KernelKind::Rs1, lam, zr * d, Direction::Forward)?;
        let f = square(n);
        let want = direct2(&g, &g, &f, |x, y| k.cell2(x, y, d, d) * (d * d));
        out.push(Case {
            name: format!("near-field-{label}"),
            description: format!(
                "square aperture {n}x{n}, RS-I, lambda = 1 um, spacing 0.5 um, z = {zr} spacings"
            ),
            reference: "direct f64 sum of cell-integrated kernels",
            model: ErrorReference::Cells,
            kernel: k,
            data: Data::D2(g, g, f),
            want,
            variants: variants(KernelKind::Rs1, (M::Direct, S::Cell)),
        });
    }
    Ok(out)
}

/// Typical NLOS: the wavefront of a point 0.3 m off axis on a square relay wall of `side` m at
/// 2 cm, λ = 4 cm, focused back to its depth (the backward RSD kernel), against the direct point
/// sum (the point-sampled wall's operator).
fn nlos(n: usize) -> nlos_core::Result<Vec<Case>> {
    let (lam, d) = (0.04, 0.02);
    let g = Grid2::square(n, d)?;
    let mut out = Vec::new();
    for z in [0.5, 2.0] {
        let capture = Kernel::new(KernelKind::Rsd, lam, z, Direction::Forward)?;
        let (xs, ys) = (g.x.coords(), g.y.coords());
        let f = Array2::from_shape_fn((n, n), |(i, j)| capture.eval2(xs[j] - 0.3, ys[i] + 0.1));
        let k = capture.reversed();
        let want = direct2(&g, &g, &f, |x, y| k.eval2(x, y) * (d * d));
        out.push(Case {
            name: format!("nlos-z{z}"),
            description: format!(
                "point wavefront on a {:.2} m wall ({n}x{n} at 2 cm), RSD, lambda = 4 cm, focused \
                 at z = {z} m",
                n as f64 * d
            ),
            reference: "direct f64 sum of point kernel samples (the wall's operator)",
            model: ErrorReference::Samples,
            kernel: k,
            data: Data::D2(g, g, f),
            want,
            variants: variants(KernelKind::Rsd, (M::Direct, S::Point)),
        });
    }
    Ok(out)
}

/// Far field: a slit of `n` samples at z = 1000 × its window, onto a window 4× wider, RSD,
/// against the direct sum of cell integrals.
fn far_field(n: usize) -> nlos_core::Result<Case> {
    let (lam, d) = (0.5e-6, 1e-6);
    let gi = Grid1::centered(n, d)?;
    let go = Grid1::centered(4 * n, d)?;
    let z = 1000.0 * n as f64 * d;
    let k = Kernel::new(KernelKind::Rsd, lam, z, Direction::Forward)?;
    let f = slit(n);
    let want = direct1(&gi, &go, &f, |x| k.cell1(x, d) * d);
    Ok(Case {
        name: "far-field".to_string(),
        description: format!(
            "slit of {n} samples, RSD, lambda = 0.5 um, spacing 1 um, z = 1000 windows, output 4x wider"
        ),
        reference: "direct f64 sum of cell-integrated kernels",
        model: ErrorReference::Cells,
        kernel: k,
        data: Data::D1(gi, go, f),
        want,
        variants: variants(KernelKind::Rsd, (M::Direct, S::Cell)),
    })
}

/// Under-sampled kernel: λ = Δ/2 (the kernel's local frequency reaches 4× Nyquist), square
/// aperture, z = 20Δ, RSD, against the direct sum of cell integrals.
fn under_sampled(n: usize) -> nlos_core::Result<Case> {
    let d = 1e-6;
    let g = Grid2::square(n, d)?;
    let k = Kernel::new(KernelKind::Rsd, 0.5 * d, 20.0 * d, Direction::Forward)?;
    let f = square(n);
    let want = direct2(&g, &g, &f, |x, y| k.cell2(x, y, d, d) * (d * d));
    Ok(Case {
        name: "under-sampled".to_string(),
        description: format!("square aperture {n}x{n}, RSD, lambda = spacing / 2, z = 20 spacings"),
        reference: "direct f64 sum of cell-integrated kernels",
        model: ErrorReference::Cells,
        kernel: k,
        data: Data::D2(g, g, f),
        want,
        variants: variants(KernelKind::Rsd, (M::Direct, S::Cell)),
    })
}

/// Off-axis window: a Gaussian beam tilted towards a window three widths off axis (the samples
/// model), RSD, against the point sum on an 8× finer grid.
fn off_axis(n: usize) -> nlos_core::Result<Case> {
    let (lam, d) = (2e-6, 1e-6);
    let gi = Grid1::centered(n, d)?;
    let (xc, z) = (3.0 * n as f64 * d, 50.0 * n as f64 * d / 8.0);
    let go = gi.window(n, xc)?;
    let k = Kernel::new(KernelKind::Rsd, lam, z, Direction::Forward)?;
    // Tilted so that the beam lands on the window's centre (0.43 of Nyquist): a window that
    // saw only the beam's faint high-angle tail would see larger relative errors than the
    // predictions, which assume it receives the field's spectrum in proportion.
    let nu = xc / (xc * xc + z * z).sqrt() / lam;
    let (w, a) = (n as f64 * d / 12.0, std::f64::consts::TAU * nu);
    let f = gaussian(&gi, w, a);
    // The point sum on grids 8x finer (input and output window), read every 8th sample.
    let fine = Grid1::centered(8 * (n - 1) + 1, d / 8.0)?;
    let fine_out = Grid1::new(8 * (n - 1) + 1, d / 8.0, go.center())?;
    let ff = gaussian(&fine, w, a);
    let want = direct1(&fine, &fine_out, &ff, |x| k.eval1(x) * (d / 8.0))
        .into_iter()
        .step_by(8)
        .collect();
    Ok(Case {
        name: "off-axis-window".to_string(),
        description: format!(
            "Gaussian beam on {n} samples tilted onto an output window 3 widths off axis, RSD, \
             lambda = 2 spacings"
        ),
        reference: "direct f64 point sum on an 8x finer grid",
        model: ErrorReference::Samples,
        kernel: k,
        data: Data::D1(gi, go, f),
        want,
        variants: variants(KernelKind::Rsd, (M::Direct, S::Cell)),
    })
}

/// Large phase: a Gaussian beam under the Fresnel kernel at kz = 1.26e7 (λ = 0.5 µm, z = 1 m),
/// against the closed-form Fresnel integral of a Gaussian.
fn large_phase(n: usize) -> nlos_core::Result<Case> {
    use std::f64::consts::PI;
    let (lam, d, z) = (0.5e-6, 20e-6, 1.0);
    let g = Grid1::centered(n, d)?;
    // The window reaches 8 widths each side: the truncated tail, e^{-64}, is below round-off.
    let w = n as f64 * d / 16.0;
    let k = Kernel::new(KernelKind::Fresnel, lam, z, Direction::Forward)?;
    let f = gaussian(&g, w, 0.0);
    // ∫ e^{−x²/w²} e^{jπ(x_n − x)²/(λz)} dx e^{jkz}/√(jλz) = √(π/A) e^{B²/(4A) + C} (…)
    let j = Complex64::new(0.0, 1.0);
    let want = g
        .coords()
        .iter()
        .map(|&x| {
            let a = Complex64::new(1.0 / (w * w), -PI / (lam * z));
            let b = j * (-2.0 * PI * x / (lam * z));
            let c = j * (PI * x * x / (lam * z));
            let carrier = nlos_core::propagation::kernel::cis_turns(z / lam);
            let amp = Complex64::from_polar(1.0, -PI / 4.0) / (lam * z).sqrt();
            carrier * amp * (PI / a).sqrt() * (b * b / (4.0 * a) + c).exp()
        })
        .collect();
    Ok(Case {
        name: "large-phase".to_string(),
        description: format!(
            "Gaussian beam on {n} samples, Fresnel, lambda = 0.5 um, z = 1 m (kz = 1.26e7)"
        ),
        reference: "closed form (Fresnel integral of a Gaussian)",
        model: ErrorReference::Samples,
        kernel: k,
        data: Data::D1(g, g, f),
        want,
        variants: variants(KernelKind::Fresnel, (M::Direct, S::Cell)),
    })
}

/// Every propagation case, at the quick or the full size.
pub fn cases(quick: bool) -> nlos_core::Result<Vec<Case>> {
    let mut all = near_field(if quick { 16 } else { 40 })?;
    all.extend(nlos(if quick { 51 } else { 101 })?);
    all.push(far_field(if quick { 64 } else { 256 })?);
    all.push(under_sampled(if quick { 16 } else { 40 })?);
    all.push(off_axis(if quick { 128 } else { 512 })?);
    all.push(large_phase(if quick { 256 } else { 1024 })?);
    Ok(all)
}
