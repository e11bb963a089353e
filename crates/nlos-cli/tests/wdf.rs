//! End-to-end tests of `nlos wdf` on the real binary: NPY in, float64 WDF and JSON out, closed
//! forms, line selection, options and bad input.

use std::f64::consts::{PI, TAU};
use std::fs;
use std::path::Path;

use ndarray::{Array1, Array2, ArrayD, Ix2};
use num_complex::Complex64;
use serde_json::Value;

mod common;

use common::npy;
use common::*;

fn write_f64(path: &Path, a: &ArrayD<f64>) {
    npy::write_f64(path, &a.view()).unwrap();
}

/// Reads the float64 WDF written by the binary.
fn read_wdf(path: &Path) -> Array2<f64> {
    let (a, dtype) = npy::read_complex(path).unwrap();
    assert_eq!(dtype, npy::NpyDtype::Float64);
    a.mapv(|c| c.re).into_dimensionality::<Ix2>().unwrap()
}

/// `x_j = (j − (n−1)/2) Δ`.
fn coords(n: usize, d: f64) -> Vec<f64> {
    (0..n)
        .map(|j| (j as f64 - (n as f64 - 1.0) / 2.0) * d)
        .collect()
}

/// `e^{−x²/(2s²)}` on the centred grid.
fn gaussian(n: usize, d: f64, s: f64) -> Array1<f64> {
    Array1::from(
        coords(n, d)
            .into_iter()
            .map(|x| (-x * x / (2.0 * s * s)).exp())
            .collect::<Vec<_>>(),
    )
}

fn f64_of(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number: {}", v[key]))
}

fn usize_of(v: &Value, key: &str) -> usize {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} is not an integer: {}", v[key])) as usize
}

const N: usize = 128;
const DX: f64 = 1e-6;
const DX_S: &str = "1e-6";
const SIGMA: f64 = 8e-6;

// ---------------------------------------------------------------------------------------------

#[test]
fn gaussian_end_to_end_meets_the_closed_form() {
    let t = TempDir::new("gauss");
    let (inp, out, rep) = (t.path("g.npy"), t.path("w.npy"), t.path("r.json"));
    write_f64(&inp, &gaussian(N, DX, SIGMA).into_dyn());
    let o = nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        DX_S,
        "-o",
        s(&out),
        "--json",
        s(&rep),
    ]);
    assert_ok(&o);
    assert!(stderr(&o).contains("WDF of"), "no summary: {}", stderr(&o));

    let r = json(&rep);
    for key in [
        "command",
        "input",
        "output",
        "shape",
        "x0_m",
        "dx_m",
        "nx",
        "nu0_cycles_per_m",
        "dnu_cycles_per_m",
        "nnu",
        "alias_free",
        "lag_window",
        "analytic",
        "row",
        "col",
        "wall_time_s",
        "nu_marginal_rel_error",
        "x_marginal_rel_error",
        "notes",
    ] {
        assert!(r.get(key).is_some(), "missing key {key} in {r}");
    }
    assert_eq!(r["command"], "wdf");
    assert_eq!(r["alias_free"], true);
    assert_eq!(r["analytic"], false);
    assert!(r["lag_window"].is_null() && r["row"].is_null() && r["col"].is_null());

    let w = read_wdf(&out);
    let (nx, nnu) = (usize_of(&r, "nx"), usize_of(&r, "nnu"));
    assert_eq!(w.dim(), (nx, nnu));
    assert_eq!(r["shape"], serde_json::json!([nx, nnu]));
    assert_eq!(nx, N);
    // Alias-free: the full band [−1/(2Δ), 1/(2Δ)).
    let (x0, dx) = (f64_of(&r, "x0_m"), f64_of(&r, "dx_m"));
    let (nu0, dnu) = (
        f64_of(&r, "nu0_cycles_per_m"),
        f64_of(&r, "dnu_cycles_per_m"),
    );
    assert!((dx - DX).abs() < 1e-20);
    assert!((x0 - coords(N, DX)[0]).abs() < 1e-18);
    assert!((nu0 + 0.5 / DX).abs() < 1e-6 * (0.5 / DX));
    assert!((nnu as f64 * dnu - 1.0 / DX).abs() < 1e-9 / DX);

    assert!(f64_of(&r, "nu_marginal_rel_error") < 1e-12, "{r}");
    assert!(f64_of(&r, "x_marginal_rel_error") < 1e-10, "{r}");

    // docs/closed_forms.md §1: W = 2s√π e^{−x²/s²} e^{−4π²s²ν²} for f = e^{−x²/(2s²)}.
    let closed = |x: f64, nu: f64| {
        2.0 * SIGMA
            * PI.sqrt()
            * (-x * x / (SIGMA * SIGMA)).exp()
            * (-4.0 * PI * PI * SIGMA * SIGMA * nu * nu).exp()
    };
    let peak = 2.0 * SIGMA * PI.sqrt();
    let q_zero = ((0.0 - nu0) / dnu).round() as usize;
    let mut worst = 0.0f64;
    for &i in &[N / 2 - 1, N / 2, N / 2 + 5, N / 2 - 9, 40, 90] {
        for &q in &[q_zero, q_zero + 3, q_zero - 7, q_zero + 12, q_zero - 20, 10] {
            let (x, nu) = (x0 + i as f64 * dx, nu0 + q as f64 * dnu);
            worst = worst.max((w[[i, q]] - closed(x, nu)).abs() / peak);
        }
    }
    assert!(worst < 1e-8, "closed-form error {worst:e} of the peak");
    // And everywhere, as a sanity net.
    let all = w
        .indexed_iter()
        .map(|((i, q), &v)| (v - closed(x0 + i as f64 * dx, nu0 + q as f64 * dnu)).abs())
        .fold(0.0f64, f64::max);
    assert!(
        all / peak < 1e-8,
        "closed-form error {:e} of the peak",
        all / peak
    );
}

#[test]
fn row_and_col_of_a_2d_field_equal_the_1d_results() {
    let t = TempDir::new("rowcol");
    let (ny, nx) = (5, 64);
    let field = Array2::from_shape_fn((ny, nx), |(i, j)| {
        let x = j as f64 - (nx as f64 - 1.0) / 2.0;
        let sg = 5.0 + i as f64;
        Complex64::from_polar((-x * x / (2.0 * sg * sg)).exp(), 0.05 * x * i as f64)
    });
    let inp = t.path("f2.npy");
    write_c128(&inp, &field.clone().into_dyn());

    // --row 2 against the 1D file of that row.
    let (row_in, row_out, out2) = (t.path("row.npy"), t.path("w1.npy"), t.path("w2.npy"));
    write_c128(&row_in, &field.row(2).to_owned().into_dyn());
    let rep = t.path("r.json");
    assert_ok(&nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        "2e-6",
        "-o",
        s(&out2),
        "--row",
        "2",
        "--json",
        s(&rep),
        "-q",
    ]));
    assert_ok(&nlos(&[
        "wdf",
        s(&row_in),
        "--dx",
        "2e-6",
        "-o",
        s(&row_out),
        "-q",
    ]));
    assert_eq!(read_wdf(&out2), read_wdf(&row_out));
    let r = json(&rep);
    assert_eq!(r["row"], 2);
    assert!(r["col"].is_null());
    assert_eq!(r["line_axis"], "x");
    assert_eq!(r["shape"], serde_json::json!([nx, usize_of(&r, "nnu")]));

    // --col 7 with --dy against the 1D file of that column.
    let (col_in, col_out, out3) = (t.path("col.npy"), t.path("w3.npy"), t.path("w4.npy"));
    write_c128(&col_in, &field.column(7).to_owned().into_dyn());
    assert_ok(&nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        "2e-6",
        "--dy",
        "3e-6",
        "-o",
        s(&out3),
        "--col",
        "7",
        "--json",
        s(&rep),
        "-q",
    ]));
    assert_ok(&nlos(&[
        "wdf",
        s(&col_in),
        "--dx",
        "3e-6",
        "-o",
        s(&col_out),
        "-q",
    ]));
    assert_eq!(read_wdf(&out3), read_wdf(&col_out));
    let r = json(&rep);
    assert_eq!(r["col"], 7);
    assert_eq!(r["line_axis"], "y");
    assert_eq!(usize_of(&r, "nx"), ny);
    assert!((f64_of(&r, "dx_m") - 3e-6).abs() < 1e-20);
}

#[test]
fn plain_halves_the_nu_range_as_the_library_reports() {
    let t = TempDir::new("plain");
    let g = gaussian(N, DX, SIGMA);
    let inp = t.path("g.npy");
    write_f64(&inp, &g.clone().into_dyn());
    let (wa, wp, ra, rp) = (
        t.path("a.npy"),
        t.path("p.npy"),
        t.path("a.json"),
        t.path("p.json"),
    );
    assert_ok(&nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        DX_S,
        "-o",
        s(&wa),
        "--json",
        s(&ra),
        "-q",
    ]));
    let o = nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        DX_S,
        "-o",
        s(&wp),
        "--json",
        s(&rp),
        "--plain",
    ]);
    assert_ok(&o);
    assert!(stderr(&o).contains("plain"), "{}", stderr(&o));
    let (a, p) = (json(&ra), json(&rp));
    assert_eq!(p["alias_free"], false);
    let span = |r: &Value| usize_of(r, "nnu") as f64 * f64_of(r, "dnu_cycles_per_m");
    assert!((span(&p) - 0.5 * span(&a)).abs() < 1e-9 * span(&a));
    assert!((span(&p) - 0.5 / DX).abs() < 1e-9 / DX);

    // The axes and values are the library's.
    let grid = nlos_core::Grid1::centered(N, DX).unwrap();
    let sig = g.mapv(|v| Complex64::new(v, 0.0));
    let lib = nlos_core::wigner::wdf1d::wdf(
        sig.view(),
        &grid,
        &nlos_core::wigner::wdf1d::WdfOptions::default()
            .with_alias_free(false)
            .with_lag_window(None),
    )
    .unwrap();
    assert_eq!(usize_of(&p, "nnu"), lib.values.ncols());
    assert_eq!(f64_of(&p, "dnu_cycles_per_m"), lib.dnu_cycles_per_m);
    assert_eq!(f64_of(&p, "nu0_cycles_per_m"), lib.nu0_cycles_per_m);
    assert_eq!(read_wdf(&wp), lib.values);
    assert!(f64_of(&p, "nu_marginal_rel_error") < 1e-12);
}

#[test]
fn lag_window_is_the_pseudo_wdf() {
    let t = TempDir::new("lag");
    let g = gaussian(N, DX, SIGMA);
    let (inp, out, rep) = (t.path("g.npy"), t.path("w.npy"), t.path("r.json"));
    write_f64(&inp, &g.clone().into_dyn());
    assert_ok(&nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        DX_S,
        "-o",
        s(&out),
        "--lag-window",
        "16",
        "--json",
        s(&rep),
        "-q",
    ]));
    let r = json(&rep);
    assert_eq!(r["lag_window"], 16);
    assert!(f64_of(&r, "nu_marginal_rel_error") < 1e-12);
    assert!(!r["notes"].as_array().unwrap().is_empty());
    let grid = nlos_core::Grid1::centered(N, DX).unwrap();
    let sig = g.mapv(|v| Complex64::new(v, 0.0));
    let lib = nlos_core::wigner::wdf1d::wdf(
        sig.view(),
        &grid,
        &nlos_core::wigner::wdf1d::WdfOptions::default()
            .with_alias_free(true)
            .with_lag_window(Some(16)),
    )
    .unwrap();
    assert_eq!(read_wdf(&out), lib.values);
}

/// Σ|W| over ν < 0 relative to Σ|W|.
fn negative_nu_fraction(w: &Array2<f64>, r: &Value) -> f64 {
    let (nu0, dnu) = (f64_of(r, "nu0_cycles_per_m"), f64_of(r, "dnu_cycles_per_m"));
    let (mut neg, mut all) = (0.0, 0.0);
    for ((_, q), v) in w.indexed_iter() {
        all += v.abs();
        if nu0 + q as f64 * dnu < 0.0 {
            neg += v.abs();
        }
    }
    neg / all
}

#[test]
fn analytic_cosine_has_no_energy_at_negative_nu() {
    let t = TempDir::new("analytic");
    // A Gaussian-windowed cosine at a quarter of the sampling rate: narrow band, vanishing edges.
    let (n, sg, nu_c) = (256, 16.0 * DX, 0.25 / DX);
    let xs = coords(n, DX);
    let c = Array1::from_shape_fn(n, |j| {
        let x = xs[j];
        (-x * x / (2.0 * sg * sg)).exp() * (TAU * nu_c * x).cos()
    });
    let (inp, out, rep) = (t.path("c.npy"), t.path("w.npy"), t.path("r.json"));
    write_f64(&inp, &c.into_dyn());

    assert_ok(&nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        DX_S,
        "-o",
        s(&out),
        "--analytic",
        "--json",
        s(&rep),
        "-q",
    ]));
    let r = json(&rep);
    assert_eq!(r["analytic"], true);
    let frac = negative_nu_fraction(&read_wdf(&out), &r);
    assert!(frac < 1e-8, "analytic: {frac:e} of the energy at ν < 0");
    assert!(f64_of(&r, "nu_marginal_rel_error") < 1e-12);

    // Without --analytic the real cosine has its mirror image at −ν (the test bites).
    assert_ok(&nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        DX_S,
        "-o",
        s(&out),
        "--json",
        s(&rep),
        "-q",
    ]));
    let frac = negative_nu_fraction(&read_wdf(&out), &json(&rep));
    assert!(frac > 0.2, "real: only {frac:e} of the energy at ν < 0");
}

#[test]
fn json_to_stdout_and_quiet() {
    let t = TempDir::new("stdout");
    let (inp, out) = (t.path("g.npy"), t.path("w.npy"));
    write_f64(&inp, &gaussian(32, DX, 4.0 * DX).into_dyn());
    let o = nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        DX_S,
        "-o",
        s(&out),
        "--json",
        "-",
        "--quiet",
    ]);
    assert_ok(&o);
    assert!(stderr(&o).is_empty(), "--quiet printed: {}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["command"], "wdf");
    assert_eq!(v["shape"][0], 32);
}

// ---------------------------------------------------------------------------------------------
// Errors: non-zero exit, a message naming the option or index, nothing written, no panic.

fn assert_fails(t: &TempDir, args: &[&str], expect: &[&str]) {
    let out = t.path("out.npy");
    let rep = t.path("out.json");
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["-o", s(&out), "--json", s(&rep)]);
    let o = nlos(&all);
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for e in expect {
        assert!(err.contains(e), "{args:?}: expected {e:?} in:\n{err}");
    }
    assert!(!out.exists(), "{args:?} wrote the output");
    assert!(!rep.exists(), "{args:?} wrote the report");
}

fn with_value(n: usize, i: usize, v: f64) -> Vec<u8> {
    (0..n)
        .flat_map(|j| (if j == i { v } else { 1.0 }).to_le_bytes())
        .collect()
}

#[test]
fn bad_input_gives_clear_errors() {
    let t = TempDir::new("errors");
    let one = t.path("one.npy");
    write_f64(&one, &gaussian(16, DX, 3.0 * DX).into_dyn());
    let two = t.path("two.npy");
    write_c128(
        &two,
        &Array2::from_elem((3, 4), Complex64::new(1.0, 0.5)).into_dyn(),
    );
    let files: [(&str, Vec<u8>); 6] = [
        (
            "nan.npy",
            raw_npy("<f8", "(8,)", &with_value(8, 2, f64::NAN)),
        ),
        (
            "inf.npy",
            raw_npy("<f8", "(8,)", &with_value(8, 5, f64::INFINITY)),
        ),
        ("empty.npy", raw_npy("<f8", "(0,)", &[])),
        ("empty2.npy", raw_npy("<c16", "(0, 4)", &[])),
        ("rank3.npy", raw_npy("<f8", "(2, 2, 2)", &[0u8; 64])),
        (
            "nan2.npy",
            raw_npy("<f8", "(2, 4)", &with_value(8, 6, f64::NAN)),
        ),
    ];
    for (name, bytes) in &files {
        fs::write(t.path(name), bytes).unwrap();
    }
    let p = |name: &str| t.path(name).to_str().unwrap().to_string();
    let (one_s, two_s) = (s(&one), s(&two));

    assert_fails(
        &t,
        &["wdf", &p("nan.npy"), "--dx", DX_S],
        &["non-finite", "NaN", "index [2]"],
    );
    assert_fails(
        &t,
        &["wdf", &p("inf.npy"), "--dx", DX_S],
        &["non-finite", "inf", "index [5]"],
    );
    assert_fails(
        &t,
        &["wdf", &p("nan2.npy"), "--dx", DX_S, "--row", "0"],
        &["non-finite", "index [1, 2]"],
    );
    assert_fails(
        &t,
        &["wdf", &p("empty.npy"), "--dx", DX_S],
        &["empty", "(0,)"],
    );
    assert_fails(
        &t,
        &["wdf", &p("empty2.npy"), "--dx", DX_S, "--row", "0"],
        &["empty", "(0, 4)"],
    );
    assert_fails(
        &t,
        &["wdf", &p("rank3.npy"), "--dx", DX_S],
        &["rank 3", "(2, 2, 2)"],
    );
    for dx in ["0", "-1e-6", "nan", "inf"] {
        assert_fails(&t, &["wdf", one_s, "--dx", dx], &["invalid --dx"]);
    }
    assert_fails(
        &t,
        &["wdf", two_s, "--dx", DX_S, "--col", "1", "--dy", "0"],
        &["invalid --dy"],
    );
    assert_fails(
        &t,
        &["wdf", one_s, "--dx", DX_S, "--dy", "1e-6"],
        &["--dy", "--col"],
    );
    assert_fails(
        &t,
        &["wdf", two_s, "--dx", DX_S],
        &["--row", "--col", "(3, 4)"],
    );
    assert_fails(
        &t,
        &["wdf", two_s, "--dx", DX_S, "--row", "3"],
        &["--row 3", "out of range", "0..=2"],
    );
    assert_fails(
        &t,
        &["wdf", two_s, "--dx", DX_S, "--col", "4"],
        &["--col 4", "out of range", "0..=3"],
    );
    assert_fails(
        &t,
        &["wdf", one_s, "--dx", DX_S, "--row", "0"],
        &["--row", "1D"],
    );
    assert_fails(
        &t,
        &["wdf", two_s, "--dx", DX_S, "--row", "0", "--analytic"],
        &["--analytic", "real", "complex128"],
    );
    assert_fails(
        &t,
        &["wdf", &p("missing.npy"), "--dx", DX_S],
        &["missing.npy"],
    );
}

#[test]
fn usage_errors_exit_2() {
    let t = TempDir::new("usage");
    let one = t.path("one.npy");
    write_f64(&one, &gaussian(16, DX, 3.0 * DX).into_dyn());
    for extra in [
        &["--lag-window", "0"][..],
        &["--row", "0", "--col", "0"][..],
        &["--row", "-1"][..],
        &["--dx", "abc"][..],
    ] {
        let out = t.path("o.npy");
        let mut args = vec!["wdf", s(&one), "-o", s(&out)];
        if !extra.contains(&"--dx") {
            args.extend(["--dx", DX_S]);
        }
        args.extend(extra);
        let o = nlos(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(!out.exists());
    }
    let o = nlos(&["wdf", "--help"]);
    assert_eq!(o.status.code(), Some(0));
    let help = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--row",
        "--col",
        "--plain",
        "--lag-window",
        "--analytic",
        "--json",
        "--quiet",
    ] {
        assert!(help.contains(flag), "help lacks {flag}");
    }
}

// --propagate ---------------------------------------------------------------------------------

/// The WDF-domain propagation must reproduce the propagated intensity of the spatial sum; the
/// core tests measure 5.3e-7 (RSD, Eq. 8) and 3e-16 (Fresnel shear) on this problem, and the
/// issue asks for 1e-6 when well sampled.
const PROPAGATED_INTENSITY_TOL: f64 = 1e-6;
/// `nlos paper fig2`'s JSON figures against the same figures recomputed from its NPY files
/// (f64 arrays, the sums in another order: expected ~1e-15; 0.034264 both ways to the printed
/// digits).
const FIG2_SAME_REL: f64 = 1e-12;

/// `f_o[n] = Δ Σ_m f[m] h(x_n − x_m)`, summed directly (the slow reference).
fn direct_1d(f: &Array1<f64>, d: f64, h: impl Fn(f64) -> Complex64) -> Vec<f64> {
    let xs = coords(f.len(), d);
    xs.iter()
        .map(|&xn| {
            let s: Complex64 = xs
                .iter()
                .zip(f.iter())
                .map(|(&xm, &v)| h(xn - xm) * v)
                .sum();
            (s * d).norm_sqr()
        })
        .collect()
}

fn marginal_rel_error(w: &Array2<f64>, dnu: f64, reference: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (row, &r) in w.rows().into_iter().zip(reference) {
        let m = row.sum() * dnu;
        num += (m - r) * (m - r);
        den += r * r;
    }
    (num / den).sqrt()
}

#[test]
fn propagate_rsd_and_fresnel_reproduce_the_spatial_intensity() {
    // Gaussian s = 3λ, Δ = λ/4, N = 256, z = 20λ (the core test's well-sampled case).
    let (lambda, n) = (4e-6, 256);
    let (d, sigma, z) = (lambda / 4.0, 3.0 * lambda, 20.0 * lambda);
    let k = TAU / lambda;
    let f = gaussian(n, d, sigma);
    for (kernel, h) in [
        (
            "rsd",
            Box::new(move |x: f64| {
                let r = (x * x + z * z).sqrt();
                Complex64::from_polar(1.0 / r, k * r)
            }) as Box<dyn Fn(f64) -> Complex64>,
        ),
        (
            "fresnel",
            Box::new(move |x: f64| {
                // e^{jkz}/√(jλz) · e^{jkx²/(2z)}; |·|² drops the constant phase.
                Complex64::from_polar((lambda * z).sqrt().recip(), k * x * x / (2.0 * z))
            }),
        ),
    ] {
        let t = TempDir::new(kernel);
        let (inp, out, rep) = (t.path("g.npy"), t.path("w.npy"), t.path("r.json"));
        write_f64(&inp, &f.clone().into_dyn());
        let o = nlos(&[
            "wdf",
            s(&inp),
            "--dx",
            &d.to_string(),
            "-o",
            s(&out),
            "--json",
            s(&rep),
            "--propagate",
            kernel,
            "--z",
            &z.to_string(),
            "--wavelength",
            &lambda.to_string(),
        ]);
        assert_ok(&o);
        let w = read_wdf(&out);
        let r = json(&rep);
        assert_eq!(usize_of(&r, "nx"), n);
        let reference = direct_1d(&f, d, &h);
        let err = marginal_rel_error(&w, f64_of(&r, "dnu_cycles_per_m"), &reference);
        let p = &r["propagation"];
        let self_check = f64_of(p, "intensity_rel_error_vs_spatial");
        println!("{kernel}: marginal vs direct sum {err:.2e}, reported {self_check:.2e}");
        if kernel == "fresnel" {
            // The shear's bound (issue 12): a Gaussian whose WDF's columns do not alias is at
            // rounding (the marginal's measured error is of the same order or below).
            let pred = f64_of(p, "predicted_error");
            println!("fresnel: predicted {pred:.2e}");
            assert!(pred < 1e-12, "{pred:e}");
            assert!(p["predicted_error_unavailable"].is_null());
            assert!(f64_of(p, "x_aliased_fraction") < 1e-20);
        } else {
            // No prediction for Eq. 8, and the report says why.
            assert!(p["predicted_error"].is_null());
            assert!(
                p["predicted_error_unavailable"]
                    .as_str()
                    .unwrap()
                    .contains("cancellation")
            );
        }
        assert!(err < PROPAGATED_INTENSITY_TOL, "{kernel}: {err:e}");
        assert!(
            self_check < PROPAGATED_INTENSITY_TOL,
            "{kernel}: {self_check:e}"
        );
        assert_eq!(p["kernel"], kernel);
        if kernel == "fresnel" {
            assert!(f64_of(p, "escaped_abs_fraction") < 1e-6);
        }
    }
}

#[test]
fn propagate_flags_are_checked() {
    let t = TempDir::new("propflags");
    let (inp, out) = (t.path("g.npy"), t.path("w.npy"));
    write_f64(&inp, &gaussian(N, DX, SIGMA).into_dyn());
    // Usage errors (exit 2): --propagate without --z / --wavelength, --z without --propagate.
    for extra in [
        &["--propagate", "rsd"][..],
        &["--propagate", "rsd", "--z", "1e-5"][..],
        &["--z", "1e-5", "--wavelength", "1e-6"][..],
    ] {
        let mut a = vec!["wdf", s(&inp), "--dx", DX_S, "-o", s(&out)];
        a.extend_from_slice(extra);
        let o = nlos(&a);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(!out.exists());
    }
    // Bad values (exit 2) name the flag and the valid range.
    for (extra, flag) in [
        (["--z", "-1e-5", "--wavelength", "1e-6"], "--z"),
        (["--z", "1e-5", "--wavelength", "0"], "--wavelength"),
        (["--z", "nan", "--wavelength", "1e-6"], "--z"),
    ] {
        let mut a = vec![
            "wdf",
            s(&inp),
            "--dx",
            DX_S,
            "-o",
            s(&out),
            "--propagate",
            "fresnel",
        ];
        a.extend_from_slice(&extra);
        let o = nlos(&a);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {e}");
        assert!(e.contains(flag) && e.contains("valid range"), "{e}");
        assert!(!out.exists());
    }
}

#[test]
fn propagate_fresnel_warns_when_the_columns_alias() {
    // Two Gaussians on carriers ±220 cycles/m at Δ = 1 mm: their cross term oscillates along x
    // at ~440 cycles/m, and its tails above 1/(2Δ) = 500 alias (core sweep: measured 3.3e-2
    // against 0.196 predicted at this z).
    let t = TempDir::new("xalias");
    let (inp, out, rep) = (t.path("g.npy"), t.path("w.npy"), t.path("r.json"));
    let (n, d) = (192, 1e-3);
    let xs = coords(n, d);
    let f: Vec<Complex64> = xs
        .iter()
        .map(|&x| {
            let g = |a: f64, c: f64| {
                Complex64::from_polar((-(x - a).powi(2) / (2.0 * 36e-6)).exp(), TAU * c * x)
            };
            g(-0.018, -220.0) + g(0.018, 220.0)
        })
        .collect();
    write_c128(&inp, &Array1::from(f).into_dyn());
    let args = |tol: &'static str| {
        vec![
            "wdf".to_string(),
            s(&inp).to_string(),
            "--dx".into(),
            "1e-3".into(),
            "-o".into(),
            s(&out).to_string(),
            "--json".into(),
            s(&rep).to_string(),
            "--propagate".into(),
            "fresnel".into(),
            "--z".into(),
            "0.011".into(),
            "--wavelength".into(),
            "5e-4".into(),
            "--tolerance".into(),
            tol.into(),
        ]
    };
    let run = |tol| {
        let a = args(tol);
        nlos(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = run("1e-3");
    assert_ok(&o);
    assert!(stderr(&o).contains("x-frequencies"), "{}", stderr(&o));
    let r = json(&rep);
    let p = &r["propagation"];
    let pred = f64_of(p, "predicted_error");
    assert!((0.05..0.5).contains(&pred), "{pred}");
    assert!(f64_of(p, "x_aliased_fraction") > 1e-3);
    assert!(r["notes"].to_string().contains("x-frequencies"));
    // Above the prediction: no warning.
    let o = run("0.9");
    assert_ok(&o);
    assert!(!stderr(&o).contains("x-frequencies"), "{}", stderr(&o));
}

#[test]
fn propagate_fresnel_warns_when_the_window_is_too_small() {
    // The shear λzν (rms ~56 µm here) moves most of the WDF out of a 64 µm window.
    let t = TempDir::new("escape");
    let (inp, out, rep) = (t.path("g.npy"), t.path("w.npy"), t.path("r.json"));
    let (n, d, lambda) = (64, 1e-6, 1e-6);
    write_f64(&inp, &gaussian(n, d, 2e-6).into_dyn());
    let o = nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        "1e-6",
        "-o",
        s(&out),
        "--json",
        s(&rep),
        "--propagate",
        "fresnel",
        "--z",
        "1e-3",
        "--wavelength",
        &lambda.to_string(),
    ]);
    assert_ok(&o);
    assert!(stderr(&o).contains("out of the x window"), "{}", stderr(&o));
    let r = json(&rep);
    assert!(f64_of(&r["propagation"], "escaped_abs_fraction") > 0.1);
}

#[test]
fn png_output_is_a_decodable_figure() {
    let t = TempDir::new("png");
    let (inp, out, png) = (t.path("g.npy"), t.path("w.npy"), t.path("w.png"));
    write_f64(&inp, &gaussian(N, DX, SIGMA).into_dyn());
    let o = nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        DX_S,
        "-o",
        s(&out),
        "--png",
        s(&png),
    ]);
    assert_ok(&o);
    let decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(&png).unwrap()));
    let reader = decoder.read_info().unwrap();
    let info = reader.info();
    // The plot area alone is at least 128 px (one per sample, upscaled) plus axes and a bar.
    assert!(
        info.width > 300 && info.height > 300,
        "{}x{}",
        info.width,
        info.height
    );
    // A PNG path in a missing directory is refused before the work: the NPY is not written.
    fs::remove_file(&out).unwrap();
    let bad = t.path("missing-dir/w.png");
    let o = nlos(&[
        "wdf",
        s(&inp),
        "--dx",
        DX_S,
        "-o",
        s(&out),
        "--png",
        s(&bad),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--png") && stderr(&o).contains("does not exist"));
    assert!(!bad.exists() && !out.exists());
}

#[test]
fn paper_fig2_writes_its_figures_and_checks_both_propagators() {
    let t = TempDir::new("fig2");
    let dir = t.path("fig2");
    let o = nlos(&["paper", "fig2", "--out", s(&dir), "--quiet"]);
    assert_ok(&o);
    let r = json(&dir.join("fig2.json"));
    // The sheared WDF's bound (issue 12), and the reason Eq. 8 has none.
    let p = f64_of(&r, "fresnel_output_predicted_error");
    assert!(p > 0.0 && p < 1e-3, "{p}");
    assert!(r["rsd_output_predicted_error"].is_null());
    assert!(
        r["rsd_output_predicted_error_unavailable"]
            .as_str()
            .unwrap()
            .contains("cancellation")
    );
    for key in [
        "input_wdf",
        "rsd_kernel_wdf",
        "rsd_output_wdf",
        "fresnel_output_wdf",
    ] {
        let png = dir.join(r[key]["file"].as_str().unwrap());
        let npy = dir.join(r[key]["data_file"].as_str().unwrap());
        assert!(png.exists() && npy.exists(), "{key}");
        let w = read_wdf(&npy);
        assert_eq!(w.dim(), (usize_of(&r[key], "nx"), usize_of(&r[key], "nnu")));
    }
    assert!(dir.join(r["intensity_plot"].as_str().unwrap()).exists());
    // Recomputed from the written arrays: the ν-marginal (Eq. 10) of the RSD output WDF
    // against an independent direct sum of the Gaussian (s = 2 cm, 512 samples every 1 cm)
    // with h = e^{jkr}/r (λ = 4 cm, z = 0.5 m); measured 5.9e-10, as the JSON's figure against
    // the FFT convolution.
    let p = &r["parameters"];
    let (n, d) = (usize_of(p, "samples"), f64_of(p, "spacing_m"));
    let (lambda, z) = (f64_of(p, "wavelength_m"), f64_of(p, "z_m"));
    let k = TAU / lambda;
    let f = gaussian(n, d, f64_of(p, "gaussian_sigma_m"));
    let reference = direct_1d(&f, d, |x| {
        let r = (x * x + z * z).sqrt();
        Complex64::from_polar(1.0 / r, k * r)
    });
    let w_rsd = read_wdf(&dir.join(r["rsd_output_wdf"]["data_file"].as_str().unwrap()));
    let dnu = f64_of(&r["rsd_output_wdf"], "dnu_cycles_per_m");
    let e_npy = marginal_rel_error(&w_rsd, dnu, &reference);
    println!("fig2: RSD marginal from the NPY vs direct sum {e_npy:.2e}");
    assert!(e_npy < PROPAGATED_INTENSITY_TOL, "{e_npy:e}");
    // The RSD vs Fresnel intensity difference from the two written output WDFs (each marginal
    // normalised to max 1), against the JSON's (the same f64 arrays; measured 1e-16 relative).
    let w_fre = read_wdf(&dir.join(r["fresnel_output_wdf"]["data_file"].as_str().unwrap()));
    let marginal = |w: &Array2<f64>| -> Vec<f64> {
        let m: Vec<f64> = w.rows().into_iter().map(|row| row.sum()).collect();
        let top = m.iter().copied().fold(0.0, f64::max);
        m.iter().map(|v| v / top).collect()
    };
    let (m_rsd, m_fre) = (marginal(&w_rsd), marginal(&w_fre));
    let (mut num, mut den) = (0.0, 0.0);
    for (a, b) in m_fre.iter().zip(&m_rsd) {
        num += (a - b) * (a - b);
        den += b * b;
    }
    let diff_npy = (num / den).sqrt();
    let diff_json = f64_of(&r, "rsd_vs_fresnel_intensity_rel_difference");
    println!("fig2: RSD vs Fresnel difference from the NPY {diff_npy:.6} (JSON {diff_json:.6})");
    assert!(diff_npy > 1e-3 && diff_npy < 0.5, "{diff_npy}");
    assert!((diff_npy - diff_json).abs() < FIG2_SAME_REL * diff_json);
    // Both WDF-domain intensities agree with their space-domain propagators (measured 5.9e-10
    // and 4.5e-11); the paraxial error itself is a few percent here.
    let e_rsd = f64_of(&r, "rsd_intensity_rel_error_vs_spatial");
    let e_fre = f64_of(&r, "fresnel_intensity_rel_error_vs_spatial");
    assert!(e_rsd < PROPAGATED_INTENSITY_TOL && e_fre < PROPAGATED_INTENSITY_TOL);
    let d = f64_of(&r, "rsd_vs_fresnel_intensity_rel_difference");
    assert!(d > 1e-3 && d < 0.5, "RSD vs Fresnel difference {d}");
    assert!(f64_of(&r, "fresnel_escaped_abs_fraction") < 1e-3);
}

/// Issue 12: `wdf --tolerance` takes the plain WDF (half the lag FFT length) where the signal
/// has nothing above 1/(4Δ) to alias, the alias-free one otherwise; `--explain` lists both; a
/// `--plain` that aliases warns (and says so in the JSON's notes); every report carries the
/// predicted ν-marginal error, which bounds the measured one, and says why the x marginal has
/// no prediction.
#[test]
fn tolerance_chooses_plain_or_alias_free_and_plain_aliasing_warns() {
    let t = TempDir::new("wdf-tol");
    let (n, d) = (128usize, 1e-3);
    let x = coords(n, d);
    let write = |name: &str, nu0: f64| {
        let f: Array1<Complex64> = x
            .iter()
            .map(|&x| Complex64::from_polar((-(x / 0.008).powi(2) / 2.0).exp(), TAU * nu0 * x))
            .collect();
        let p = t.path(name);
        write_c128(&p, &f.into_dyn());
        p
    };
    let low = write("low.npy", 60.0);
    let high = write("high.npy", 380.0);
    let (out, js) = (t.path("w.npy"), t.path("w.json"));
    let run = |input: &Path, extra: &[&str]| {
        let mut a = vec![
            "wdf",
            s(input),
            "-o",
            s(&out),
            "--dx",
            "0.001",
            "--json",
            s(&js),
        ];
        a.extend_from_slice(extra);
        let o = nlos(&a);
        assert_ok(&o);
        (stderr(&o), json(&js))
    };
    let (e, v) = run(&low, &["--tolerance", "1e-6", "--explain"]);
    assert_eq!(v["alias_free"], false, "{e}");
    assert_eq!(usize_of(&v, "nnu"), n, "plain: lag FFT length n");
    assert!(
        e.contains("WDFs considered") && e.contains("* plain"),
        "{e}"
    );
    let c = v["candidates"].as_array().unwrap();
    assert_eq!(c.len(), 2);
    assert_eq!(c[1]["variant"], "plain");
    assert_eq!(c[1]["chosen"], true);
    assert!(c[0]["lag_products"].as_u64() > c[1]["lag_products"].as_u64());
    let p = &v["predicted_error"];
    assert!(f64_of(&v, "nu_marginal_rel_error") <= f64_of(p, "nu_marginal_rel_error"));
    assert!(p["x_marginal_rel_error"].is_null());
    assert!(
        p["x_marginal_unavailable"]
            .as_str()
            .unwrap()
            .contains("window edges")
    );
    assert!(f64_of(p, "aliased_energy_fraction") < 1e-12);

    let (e, v) = run(&high, &["--tolerance", "1e-6", "--explain"]);
    assert_eq!(v["alias_free"], true, "{e}");
    assert!(
        e.contains("* alias-free") && e.contains("would alias it"),
        "{e}"
    );
    assert!(!e.contains("warning:"), "{e}");

    let (e, v) = run(&high, &["--plain"]);
    assert_eq!(v["alias_free"], false);
    assert!(e.contains("warning: the plain WDF aliases"), "{e}");
    assert!(v["notes"].to_string().contains("plain WDF aliases"));
    assert!(f64_of(&v["predicted_error"], "aliased_energy_fraction") > 0.9);
    // Without --tolerance: the alias-free default, no warning.
    let (e, v) = run(&low, &[]);
    assert_eq!(v["alias_free"], true);
    assert!(v["tolerance"].is_null() && !e.contains("warning:"), "{e}");

    let o = nlos(&[
        "wdf",
        s(&low),
        "-o",
        s(&out),
        "--dx",
        "0.001",
        "--tolerance",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("invalid --tolerance"), "{}", stderr(&o));
}
