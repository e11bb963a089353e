//! The Wigner Distribution Function against the closed forms and identities of docs/closed_forms.md
//! §1.

use std::f64::consts::{PI, TAU};

use ndarray::{Array1, Array2};
use nlos_core::metrics::{max_rel_diff, rel_l2};
use nlos_core::wigner::wdf1d::{WdfOptions, analytic_signal, cross_wdf, wdf, wdf_from_spectrum};
use nlos_core::{Grid1, NlosError};
use nlos_tests::Rng;
use num_complex::Complex64;

/// Closed forms on well-sampled, well-windowed Gaussians: the sampling and truncation errors are
/// below e^{−30}, so what remains is FFT rounding: measured max error / peak ≤ 7.0e-15, bound 43×.
const CLOSED_FORM_REL: f64 = 3e-13;
/// Exact discrete identities (marginals, conjugate symmetry): rounding of O(N) sums. Measured
/// ≤ 4.1e-15 (the x-marginal at n = 301; the others ≤ 4.9e-16), bound 25×.
const IDENTITY_REL: f64 = 1e-13;
/// Time vs frequency path on localized band-limited signals: both are exact up to e^{−30} terms.
/// Measured ≤ 4.2e-14, bound 24×.
const PATHS_REL: f64 = 1e-12;
/// Rect of width a: the WDF of a discontinuous signal converges only like O(Δ/a) away from the
/// edges; measured (max abs error / max |W| on |x| ≤ a/4, |ν| ≤ 4/a) 7.95e-3 at a/Δ = 64,
/// 3.91e-3 at 128, 1.95e-3 at 256. Bound at a/Δ = 128 with ~25% margin.
const RECT_REL: f64 = 5e-3;
/// The measured convergence order is 1.02 between a/Δ = 64 and 128; allow 1 ± 0.2.
const RECT_ORDER_SLACK: f64 = 0.2;
/// Negative-frequency energy of the WDF of an analytic Gaussian-windowed cosine: the Gaussian tail
/// at ν < 0 is e^{−4π²s²ν0²} ≈ e^{−600}, so this is rounding: measured 2.5e-15, bound 41×.
const ANALYTIC_NEG_FRACTION: f64 = 1e-13;

fn gaussian_wdf(x: f64, nu: f64, s: f64) -> f64 {
    2.0 * s * PI.sqrt() * (-x * x / (s * s)).exp() * (-4.0 * PI * PI * s * s * nu * nu).exp()
}

fn sample(grid: &Grid1, f: impl Fn(f64) -> Complex64) -> Array1<Complex64> {
    Array1::from_iter(grid.coords().into_iter().map(f))
}

/// `Σ_r c_r e^{j2πν_r x} e^{−(x−x_r)²/(2σ²)}` with `|ν_r| ≤ band·/Δ`, `|x_r| ≤ NΔ/10`,
/// `σ = NΔ/20`: band-limited well inside the band and ~e^{−32} at the window edges.
fn localized(rng: &mut Rng, grid: &Grid1, band: f64) -> Array1<Complex64> {
    let (n, d) = (grid.len() as f64, grid.spacing());
    let sigma = n * d / 20.0;
    let comps: Vec<(Complex64, f64, f64)> = (0..6)
        .map(|_| {
            (
                rng.complex(),
                rng.uniform() * band / d,
                grid.center() + rng.uniform() * n * d / 10.0,
            )
        })
        .collect();
    sample(grid, |x| {
        comps
            .iter()
            .map(|&(c, nu, xr)| {
                c * Complex64::cis(TAU * nu * x) * (-(x - xr).powi(2) / (2.0 * sigma * sigma)).exp()
            })
            .sum()
    })
}

fn exact_on(w: &nlos_core::wigner::wdf1d::Wdf, f: impl Fn(f64, f64) -> f64) -> Array2<f64> {
    Array2::from_shape_fn(w.values.dim(), |(i, q)| f(w.x(i), w.nu(q)))
}

#[test]
fn gaussian_closed_form() {
    let s = 1.0;
    for n in [161usize, 160] {
        let grid = Grid1::centered(n, s / 8.0).unwrap();
        let f = sample(&grid, |x| {
            Complex64::new((-x * x / (2.0 * s * s)).exp(), 0.0)
        });
        let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
        assert_eq!(w.values.nrows(), n);
        assert!((w.nu(0) + 0.5 / grid.spacing()).abs() < w.dnu_cycles_per_m);
        let err = max_rel_diff(&w.values, &exact_on(&w, |x, nu| gaussian_wdf(x, nu, s)));
        eprintln!("gaussian n {n}: max rel error {err:.2e}");
        assert!(err <= CLOSED_FORM_REL, "n {n}: {err:e}");
    }
}

#[test]
fn shifted_modulated_gaussian() {
    let (s, x0, nu0) = (1.0, 0.7, 0.9);
    let grid = Grid1::centered(201, s / 8.0).unwrap();
    let f = sample(&grid, |x| {
        Complex64::cis(TAU * nu0 * x) * (-(x - x0).powi(2) / (2.0 * s * s)).exp()
    });
    let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    let err = max_rel_diff(
        &w.values,
        &exact_on(&w, |x, nu| gaussian_wdf(x - x0, nu - nu0, s)),
    );
    eprintln!("shifted/modulated gaussian: max rel error {err:.2e}");
    assert!(err <= CLOSED_FORM_REL, "{err:e}");
}

#[test]
fn chirp_ridge_and_closed_form() {
    let (s, alpha) = (2.0, 0.25);
    let grid = Grid1::centered(257, 0.125).unwrap();
    let f = sample(&grid, |x| {
        Complex64::cis(PI * alpha * x * x) * (-x * x / (2.0 * s * s)).exp()
    });
    let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    let err = max_rel_diff(
        &w.values,
        &exact_on(&w, |x, nu| gaussian_wdf(x, nu - alpha * x, s)),
    );
    eprintln!("chirp: max rel error {err:.2e}");
    assert!(err <= CLOSED_FORM_REL, "{err:e}");
    let mut rows = 0;
    for (i, row) in w.values.outer_iter().enumerate() {
        let x = w.x(i);
        if x.abs() > 2.0 * s {
            continue;
        }
        let q = (0..row.len())
            .max_by(|&a, &b| row[a].total_cmp(&row[b]))
            .unwrap();
        assert!(
            (w.nu(q) - alpha * x).abs() <= w.dnu_cycles_per_m,
            "x {x}: ridge at {} vs {}",
            w.nu(q),
            alpha * x
        );
        rows += 1;
    }
    assert_eq!(rows, 65, "rows with |x| <= 2s at Δ = s/16");
}

/// Max abs error / max |W| of the rect's WDF on |x| ≤ a/4, |ν| ≤ 4/a, at spacing a/r.
fn rect_error(r: usize) -> f64 {
    let a = 2.0;
    let grid = Grid1::centered(4 * r + 1, a / r as f64).unwrap();
    let f = sample(&grid, |x| {
        let v = if x.abs() < a / 2.0 - 1e-12 {
            1.0
        } else if (x.abs() - a / 2.0).abs() <= 1e-12 {
            0.5
        } else {
            0.0
        };
        Complex64::new(v, 0.0)
    });
    let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
    let exact = |x: f64, nu: f64| {
        if x.abs() >= a / 2.0 {
            0.0
        } else if nu == 0.0 {
            2.0 * (a - 2.0 * x.abs())
        } else {
            (TAU * nu * (a - 2.0 * x.abs())).sin() / (PI * nu)
        }
    };
    let (mut err, mut max) = (0.0f64, 0.0f64);
    for i in 0..w.values.nrows() {
        for q in 0..w.values.ncols() {
            let (x, nu) = (w.x(i), w.nu(q));
            let e = exact(x, nu);
            max = max.max(e.abs());
            if x.abs() <= a / 4.0 && nu.abs() <= 4.0 / a {
                err = err.max((w.values[[i, q]] - e).abs());
            }
        }
    }
    err / max
}

#[test]
fn rect_closed_form_away_from_edges() {
    let (coarse, fine) = (rect_error(64), rect_error(128));
    eprintln!(
        "rect: max rel error on |x| <= a/4, |nu| <= 4/a: {coarse:.2e} (a/64), {fine:.2e} (a/128)"
    );
    assert!(fine <= RECT_REL, "{fine:e}");
    let order = (coarse / fine).log2();
    assert!((order - 1.0).abs() <= RECT_ORDER_SLACK, "order {order}");
}

#[test]
fn marginals_on_random_band_limited_signals() {
    let mut rng = Rng::new(3);
    for n in [301usize, 300] {
        let grid = Grid1::new(n, 0.02, 0.3).unwrap();
        let f = localized(&mut rng, &grid, 0.35);
        let w = wdf(f.view(), &grid, &WdfOptions::default()).unwrap();
        let intensity = f.mapv(|v| v.norm_sqr());
        let e_nu = max_rel_diff(&w.nu_marginal(), &intensity);
        let coords = grid.coords();
        let spectrum = Array1::from_shape_fn(w.values.ncols(), |q| {
            let nu = w.nu(q);
            let s: Complex64 = f
                .iter()
                .zip(&coords)
                .map(|(&v, &x)| v * Complex64::cis(-TAU * nu * x))
                .sum();
            (s * grid.spacing()).norm_sqr()
        });
        let e_x = max_rel_diff(&w.x_marginal(), &spectrum);
        eprintln!("marginals n {n}: nu-marginal {e_nu:.2e}, x-marginal {e_x:.2e}");
        assert!(
            e_nu <= IDENTITY_REL && e_x <= IDENTITY_REL,
            "{e_nu:e} {e_x:e}"
        );
    }
}

#[test]
fn nu_marginal_exact_for_any_signal_and_window() {
    let mut rng = Rng::new(5);
    for n in [64usize, 65] {
        let grid = Grid1::centered(n, 0.5).unwrap();
        let f = rng.field1(n); // white: not band-limited
        let intensity = f.mapv(|v| v.norm_sqr());
        for opts in [
            WdfOptions::default(),
            WdfOptions::default()
                .with_alias_free(false)
                .with_lag_window(None),
            WdfOptions::default()
                .with_alias_free(true)
                .with_lag_window(Some(8)),
        ] {
            let w = wdf(f.view(), &grid, &opts).unwrap();
            let e = max_rel_diff(&w.nu_marginal(), &intensity);
            eprintln!("nu-marginal white n {n} {opts:?}: {e:.2e}");
            assert!(e <= IDENTITY_REL, "{opts:?}: {e:e}");
        }
    }
}

#[test]
fn cross_wdf_symmetry_and_auto_term() {
    let mut rng = Rng::new(7);
    for n in [50usize, 51] {
        let grid = Grid1::centered(n, 0.1).unwrap();
        let (f, g) = (rng.field1(n), rng.field1(n));
        for opts in [
            WdfOptions::default(),
            WdfOptions::default()
                .with_alias_free(false)
                .with_lag_window(None),
        ] {
            let (wfg, axes) = cross_wdf(f.view(), g.view(), &grid, &opts).unwrap();
            let (wgf, _) = cross_wdf(g.view(), f.view(), &grid, &opts).unwrap();
            let e_sym = rel_l2(wfg.iter(), wgf.mapv(|v| v.conj()).iter());
            let (wff, axes_ff) = cross_wdf(f.view(), f.view(), &grid, &opts).unwrap();
            let w = wdf(f.view(), &grid, &opts).unwrap();
            assert_eq!(axes_ff, w.axes());
            assert_eq!(axes, w.axes());
            let max = w.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let e_im = wff.iter().fold(0.0f64, |m, v| m.max(v.im.abs())) / max;
            let e_re = max_rel_diff(&wff.mapv(|v| v.re), &w.values);
            eprintln!("cross n {n} {opts:?}: sym {e_sym:.2e}, W_ff imag {e_im:.2e}, re {e_re:.2e}");
            assert!(e_sym <= IDENTITY_REL && e_im <= IDENTITY_REL && e_re <= IDENTITY_REL);
        }
    }
}

#[test]
fn spectrum_path_equals_time_path() {
    let mut rng = Rng::new(11);
    for n in [255usize, 256] {
        let grid = Grid1::new(n, 0.01, -0.4).unwrap();
        for (opts, band) in [
            (WdfOptions::default(), 0.35),
            (
                WdfOptions::default()
                    .with_alias_free(false)
                    .with_lag_window(None),
                0.17,
            ),
        ] {
            let f = localized(&mut rng, &grid, band);
            let a = wdf(f.view(), &grid, &opts).unwrap();
            let b = wdf_from_spectrum(f.view(), &grid, &opts).unwrap();
            assert_eq!(a.axes(), b.axes());
            let e = max_rel_diff(&b.values, &a.values);
            eprintln!(
                "spectrum vs time n {n} alias_free {}: {e:.2e}",
                opts.alias_free
            );
            assert!(e <= PATHS_REL, "{e:e}");
        }
    }
}

/// Column of the largest value of row `i` and of the x-marginal.
fn peaks(w: &nlos_core::wigner::wdf1d::Wdf, i: usize) -> (f64, f64) {
    let argmax = |v: Vec<f64>| (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
    let row = argmax(w.values.row(i).to_vec());
    let marg = argmax(w.x_marginal().to_vec());
    (w.nu(row), w.nu(marg))
}

#[test]
fn tones_and_aliasing() {
    let d = 0.01;
    let n = 200;
    let grid = Grid1::centered(n, d).unwrap();
    let tone = |c: f64| sample(&grid, |x| Complex64::cis(TAU * c / d * x));
    let plain = WdfOptions::default()
        .with_alias_free(false)
        .with_lag_window(None);
    let free = WdfOptions::default();

    let w = wdf(tone(0.1).view(), &grid, &free).unwrap();
    let (row, marg) = peaks(&w, n / 2);
    eprintln!(
        "tone 0.1 alias-free: row peak {row}, marginal peak {marg}, dnu {}",
        w.dnu_cycles_per_m
    );
    assert!((row - 0.1 / d).abs() <= 0.5 * w.dnu_cycles_per_m);
    assert!((marg - 0.1 / d).abs() <= 0.5 * w.dnu_cycles_per_m);
    let w = wdf(tone(0.1).view(), &grid, &plain).unwrap();
    let (row, _) = peaks(&w, n / 2);
    assert!((row - 0.1 / d).abs() <= 0.5 * w.dnu_cycles_per_m, "{row}");

    let w = wdf(tone(0.3).view(), &grid, &plain).unwrap();
    let (row, marg) = peaks(&w, n / 2);
    eprintln!(
        "tone 0.3 plain: row peak {row}, marginal peak {marg} (alias at {})",
        -0.2 / d
    );
    assert!((row - 0.3 / d).abs() > 10.0 * w.dnu_cycles_per_m);
    assert!((row + 0.2 / d).abs() <= 0.5 * w.dnu_cycles_per_m, "{row}");
    let w = wdf(tone(0.3).view(), &grid, &free).unwrap();
    let (row, marg) = peaks(&w, n / 2);
    eprintln!("tone 0.3 alias-free: row peak {row}, marginal peak {marg}");
    assert!((row - 0.3 / d).abs() <= 0.5 * w.dnu_cycles_per_m, "{row}");
    assert!((marg - 0.3 / d).abs() <= 0.5 * w.dnu_cycles_per_m, "{marg}");
}

#[test]
fn analytic_signal_has_no_negative_frequencies() {
    let (d, s, nu0) = (1.0, 20.0, 0.2);
    let grid = Grid1::centered(512, d).unwrap();
    let real = Array1::from_iter(
        grid.coords()
            .into_iter()
            .map(|x| (TAU * nu0 * x).cos() * (-x * x / (2.0 * s * s)).exp()),
    );
    let z = analytic_signal(real.view());
    let e_re = real
        .iter()
        .zip(&z)
        .fold(0.0f64, |m, (r, c)| m.max((r - c.re).abs()));
    assert!(e_re < 1e-14, "{e_re:e}");
    let neg_fraction = |w: &nlos_core::wigner::wdf1d::Wdf| {
        let (mut neg, mut all) = (0.0, 0.0);
        for ((_, q), v) in w.values.indexed_iter() {
            all += v.abs();
            if w.nu(q) < 0.0 {
                neg += v.abs();
            }
        }
        neg / all
    };
    let w = wdf(z.view(), &grid, &WdfOptions::default()).unwrap();
    let fa = neg_fraction(&w);
    let direct = real.mapv(|v| Complex64::new(v, 0.0));
    let fr = neg_fraction(&wdf(direct.view(), &grid, &WdfOptions::default()).unwrap());
    eprintln!("analytic: negative-nu fraction {fa:.2e} (real input directly: {fr:.2e})");
    assert!(fa <= ANALYTIC_NEG_FRACTION, "{fa:e}");
    assert!(fr > 0.2, "{fr}");
}

#[test]
fn bad_inputs() {
    let grid = Grid1::centered(8, 0.1).unwrap();
    let opts = WdfOptions::default();
    let empty = Array1::<Complex64>::zeros(0);
    assert!(matches!(
        wdf(empty.view(), &grid, &opts),
        Err(NlosError::Empty { .. })
    ));
    let mut f = Array1::from_elem(8, Complex64::new(1.0, 0.0));
    f[5] = Complex64::new(f64::NAN, 0.0);
    match wdf(f.view(), &grid, &opts) {
        Err(NlosError::NonFinite { index, .. }) => assert_eq!(index, vec![5]),
        other => panic!("{other:?}"),
    }
    f[5] = Complex64::new(0.0, f64::INFINITY);
    assert!(matches!(
        wdf_from_spectrum(f.view(), &grid, &opts),
        Err(NlosError::NonFinite { .. })
    ));
    let g = Array1::from_elem(7, Complex64::new(1.0, 0.0));
    let ok = Array1::from_elem(8, Complex64::new(1.0, 0.0));
    let pseudo = opts.with_lag_window(Some(4));
    assert!(matches!(
        wdf_from_spectrum(ok.view(), &grid, &pseudo),
        Err(NlosError::OptionNotSupported {
            function: "wdf_from_spectrum",
            ..
        })
    ));
    assert!(matches!(
        cross_wdf(ok.view(), g.view(), &grid, &opts),
        Err(NlosError::ShapeMismatch { .. })
    ));
    assert!(matches!(
        wdf(g.view(), &grid, &opts),
        Err(NlosError::ShapeMismatch { .. })
    ));
    let zero_window = WdfOptions::default()
        .with_alias_free(true)
        .with_lag_window(Some(0));
    assert!(matches!(
        wdf(ok.view(), &grid, &zero_window),
        Err(NlosError::InvalidParameter { .. })
    ));
    let big = 20_000;
    let grid = Grid1::centered(big, 0.1).unwrap();
    let f = Array1::from_elem(big, Complex64::new(1.0, 0.0));
    match wdf(f.view(), &grid, &opts) {
        Err(NlosError::TooLarge {
            needed_bytes,
            limit_bytes,
            ..
        }) => {
            assert_eq!(limit_bytes, 1 << 31);
            // n · M · 8 bytes with M ≥ 2n − 1.
            assert!(needed_bytes >= (big as u64) * (2 * big as u64 - 1) * 8);
        }
        other => panic!("{other:?}"),
    }
}
