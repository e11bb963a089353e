//! End-to-end tests of the real `nlos` binary: NPY files in, NPY and JSON out, exit codes and
//! messages for bad input.

use std::f64::consts::TAU;
use std::fs;
use std::path::Path;
use std::process::Output;

use ndarray::{Array1, Array2, ArrayD};
use nlos_core::metrics::rel_l2;
use num_complex::Complex64;
use serde_json::Value;

mod common;

use common::npy;
use common::*;

/// FFT convolution against an independent f64 direct sum: round-off of a few hundred terms.
/// Measured rel L2 ≤ 5.3e-15, bound 19×.
const DIRECT_SUM_REL: f64 = 1e-13;
/// f32 against f64 runs: the bound (f32 epsilon is 6e-8; FFTs of a few hundred points).
/// Measured 1.3e-7 (propagate) and 3.9e-7 (the demo's f32 beam), so 26× the largest.
const F32_REL: f64 = 1e-5;
/// The demo's closed-form comparison (as `CSP_REL_L2` in tests/tests/closed_forms.rs): measured
/// 4.5e-12, bound 22×.
const DEMO_REL: f64 = 1e-10;
/// The demo's error region: `|U_ref| >= DEMO_REGION · max |U_ref|` (as in `nlos demo`).
const DEMO_REGION: f64 = 1e-3;
/// The demo's JSON errors against the same errors recomputed from its NPY files (complex128,
/// the same sums in the same order: expected identical; the region error was 4.546e-12 both
/// ways).
const DEMO_SAME_REL: f64 = 1e-12;

// ---------------------------------------------------------------------------------------------
// Helpers

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn read(path: &Path) -> (ArrayD<Complex64>, npy::NpyDtype) {
    npy::read_complex(path).unwrap()
}

/// A smooth deterministic test field.
fn field1(n: usize) -> Array1<Complex64> {
    Array1::from_shape_fn(n, |i| {
        let t = i as f64;
        Complex64::new((0.7 * t).sin() + 0.3, (1.3 * t).cos() - 0.1 * t)
    })
}

fn field2(ny: usize, nx: usize) -> Array2<Complex64> {
    Array2::from_shape_fn((ny, nx), |(i, j)| {
        let (a, b) = (i as f64, j as f64);
        Complex64::new((0.5 * a + 0.9 * b).sin(), (0.3 * a * b).cos() - 0.2)
    })
}

/// `x_j = c + (j − (n−1)/2) Δ`.
fn coords(n: usize, d: f64, c: f64) -> Vec<f64> {
    (0..n)
        .map(|j| c + (j as f64 - (n as f64 - 1.0) / 2.0) * d)
        .collect()
}

/// `e^{jkr}/r`, computed directly (no phase reduction, no library code).
fn rsd(k: f64, r: f64) -> Complex64 {
    Complex64::new((k * r).cos(), (k * r).sin()) / r
}

/// The independent 1D reference: `out[n] = Δ Σ_m f[m] e^{jkr}/r`, `r = √((x_n − x_m)² + z²)`.
fn direct_1d(f: &Array1<Complex64>, d: f64, lam: f64, z: f64, out: &[f64]) -> Vec<Complex64> {
    let k = TAU / lam;
    let xin = coords(f.len(), d, 0.0);
    out.iter()
        .map(|&xo| {
            xin.iter()
                .zip(f.iter())
                .map(|(&xi, &v)| v * rsd(k, ((xo - xi).powi(2) + z * z).sqrt()) * d)
                .sum()
        })
        .collect()
}

/// The 2D reference `Δx Δy Σ f e^{jkr}/r`, `r = √(Δx² + Δy² + z²)`, on the output coordinates.
fn direct_2d(
    f: &Array2<Complex64>,
    (dy, dx): (f64, f64),
    lam: f64,
    z: f64,
    (ys_out, xs_out): (&[f64], &[f64]),
) -> Array2<Complex64> {
    let k = TAU / lam;
    let (ny, nx) = f.dim();
    let (ys, xs) = (coords(ny, dy, 0.0), coords(nx, dx, 0.0));
    Array2::from_shape_fn((ys_out.len(), xs_out.len()), |(i, j)| {
        let mut acc = Complex64::new(0.0, 0.0);
        for (a, &y) in ys.iter().enumerate() {
            for (b, &x) in xs.iter().enumerate() {
                let r = ((xs_out[j] - x).powi(2) + (ys_out[i] - y).powi(2) + z * z).sqrt();
                acc += f[[a, b]] * rsd(k, r) * (dx * dy);
            }
        }
        acc
    })
}

// Parameters of the well-sampled test problem: Δ < λ/2 (no aliasing), z ≫ Δ (point samples).
const LAM: &str = "1e-6";
const DX: &str = "0.4e-6";
const Z: &str = "10e-6";
const LAM_V: f64 = 1e-6;
const DX_V: f64 = 0.4e-6;
const Z_V: f64 = 10e-6;

// ---------------------------------------------------------------------------------------------
// Propagation, end to end

#[test]
fn propagate_1d_complex128_matches_an_independent_direct_sum() {
    let t = TempDir::new("1d");
    let (inp, out) = (t.path("in.npy"), t.path("out.npy"));
    let f = field1(23);
    write_c128(&inp, &f.clone().into_dyn());
    let want = direct_1d(&f, DX_V, LAM_V, Z_V, &coords(23, DX_V, 0.0));
    for method in ["auto", "fft", "direct"] {
        let o = nlos(&[
            "propagate",
            // The reference is the point sum: the samples model.
            "--field-model",
            "samples",
            s(&inp),
            "-o",
            s(&out),
            "--dx",
            DX,
            "--wavelength",
            LAM,
            "--z",
            Z,
            "--method",
            method,
        ]);
        assert_ok(&o);
        let (got, dtype) = read(&out);
        assert_eq!(dtype, npy::NpyDtype::Complex128);
        assert_eq!(got.shape(), &[23]);
        let e = rel_l2(got.iter(), want.iter());
        assert!(e <= DIRECT_SUM_REL, "{method}: rel L2 {e:e}");
        // The summary paragraph goes to stderr.
        assert!(stderr(&o).contains("method "), "{}", stderr(&o));
    }
}

#[test]
fn propagate_1d_output_window_offset_and_size() {
    let t = TempDir::new("1d-window");
    let (inp, out) = (t.path("in.npy"), t.path("out.npy"));
    let f = field1(16);
    write_c128(&inp, &f.clone().into_dyn());
    let center = 3.3e-6;
    let o = nlos(&[
        "propagate",
        // The reference is the point sum: the samples model.
        "--field-model",
        "samples",
        s(&inp),
        "-o",
        s(&out),
        "--dx",
        DX,
        "--wavelength",
        LAM,
        "--z",
        Z,
        "--out-n",
        "11",
        "--out-center",
        "3.3e-6",
        "--quiet",
    ]);
    assert_ok(&o);
    assert_eq!(stderr(&o), "", "--quiet prints nothing");
    let (got, _) = read(&out);
    assert_eq!(got.shape(), &[11]);
    let want = direct_1d(&f, DX_V, LAM_V, Z_V, &coords(11, DX_V, center));
    let e = rel_l2(got.iter(), want.iter());
    assert!(e <= DIRECT_SUM_REL, "rel L2 {e:e}");
}

#[test]
fn propagate_2d_complex128_non_square_window() {
    let t = TempDir::new("2d");
    let (inp, out) = (t.path("in.npy"), t.path("out.npy"));
    let (ny, nx) = (7, 10);
    let (dy, dx) = (0.45e-6, 0.4e-6);
    let f = field2(ny, nx);
    write_c128(&inp, &f.clone().into_dyn());
    let o = nlos(&[
        "propagate",
        // The reference is the point sum: the samples model.
        "--field-model",
        "samples",
        s(&inp),
        "-o",
        s(&out),
        "--dx",
        "0.4e-6",
        "--dy",
        "0.45e-6",
        "--wavelength",
        LAM,
        "--z",
        Z,
        "--out-ny",
        "5",
        "--out-nx",
        "8",
        "--out-center",
        "-1e-6",
        "--out-center-y",
        "0.9e-6",
    ]);
    assert_ok(&o);
    let (got, _) = read(&out);
    assert_eq!(got.shape(), &[5, 8], "x along the last axis");
    let want = direct_2d(
        &f,
        (dy, dx),
        LAM_V,
        Z_V,
        (&coords(5, dy, 0.9e-6), &coords(8, dx, -1e-6)),
    );
    let e = rel_l2(got.iter(), want.iter());
    assert!(e <= DIRECT_SUM_REL, "rel L2 {e:e}");
}

#[test]
fn propagate_float64_input_is_a_real_field() {
    let t = TempDir::new("f64");
    let (inp, out) = (t.path("in.npy"), t.path("out.npy"));
    let re = Array1::from_shape_fn(19, |i| (0.4 * i as f64).cos());
    npy::write_f64(&inp, &re.view().into_dyn()).unwrap();
    let o = nlos(&[
        "propagate",
        // The reference is the point sum: the samples model.
        "--field-model",
        "samples",
        s(&inp),
        "-o",
        s(&out),
        "--dx",
        DX,
        "--wavelength",
        LAM,
        "--z",
        Z,
    ]);
    assert_ok(&o);
    let (got, dtype) = read(&out);
    assert_eq!(dtype, npy::NpyDtype::Complex128, "output is complex128");
    let f = re.mapv(|v| Complex64::new(v, 0.0));
    let want = direct_1d(&f, DX_V, LAM_V, Z_V, &coords(19, DX_V, 0.0));
    let e = rel_l2(got.iter(), want.iter());
    assert!(e <= DIRECT_SUM_REL, "rel L2 {e:e}");
}

#[test]
fn float32_and_complex64_inputs_are_read() {
    let t = TempDir::new("f32-input");
    let (inp, out) = (t.path("in.npy"), t.path("out.npy"));
    let data: Vec<u8> = [1.0f32, 0.5, -0.25, 2.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    for (descr, shape) in [("<f4", "(4,)"), ("<c8", "(2,)"), ("<f4", "(2, 2)")] {
        fs::write(&inp, raw_npy(descr, shape, &data)).unwrap();
        let o = nlos(&[
            "propagate",
            s(&inp),
            "-o",
            s(&out),
            "--dx",
            DX,
            "--wavelength",
            LAM,
            "--z",
            Z,
            "--quiet",
        ]);
        assert_ok(&o);
        assert!(read(&out).0.iter().all(|c| c.norm() > 0.0), "{descr}");
    }
}

#[test]
fn backward_is_the_conjugate_kernel() {
    // backward(f) = Σ f h* = conj(Σ conj(f) h) = conj(forward(conj f)).
    let t = TempDir::new("backward");
    let (a, b) = (t.path("a.npy"), t.path("b.npy"));
    let (oa, ob) = (t.path("oa.npy"), t.path("ob.npy"));
    let f = field2(6, 9);
    write_c128(&a, &f.clone().into_dyn());
    write_c128(&b, &f.mapv(|c| c.conj()).into_dyn());
    let args = ["--dx", DX, "--wavelength", LAM, "--z", Z, "--quiet"];
    let mut back = vec!["propagate", s(&a), "-o", s(&oa), "--backward"];
    back.extend_from_slice(&args);
    assert_ok(&nlos(&back));
    let mut fwd = vec!["propagate", s(&b), "-o", s(&ob)];
    fwd.extend_from_slice(&args);
    assert_ok(&nlos(&fwd));
    let (gb, gf) = (read(&oa).0, read(&ob).0.mapv(|c| c.conj()));
    let e = rel_l2(gb.iter(), gf.iter());
    assert!(e <= DIRECT_SUM_REL, "rel L2 {e:e}");
}

#[test]
fn json_report_has_the_documented_keys() {
    let t = TempDir::new("json");
    let (inp, out, rep) = (t.path("in.npy"), t.path("out.npy"), t.path("r.json"));
    write_c128(&inp, &field2(12, 16).into_dyn());
    let o = nlos(&[
        "propagate",
        s(&inp),
        "-o",
        s(&out),
        "--dx",
        DX,
        "--wavelength",
        LAM,
        "--z",
        Z,
        "--json",
        s(&rep),
    ]);
    assert_ok(&o);
    let v = json(&rep);
    for key in [
        "command",
        "input",
        "output",
        "shape_in",
        "shape_out",
        "method",
        "method_reason",
        "kernel",
        "direction",
        "precision",
        "sampling",
        "padding",
        "wavelength_m",
        "z_m",
        "dx_m",
        "dy_m",
        "wall_time_s",
        "plan_time_s",
        "propagate_time_s",
        "memory_bytes_estimate",
        "warnings",
        "diagnostics",
        "predicted_error",
        "tolerance",
        "candidates",
        "field_model",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v:#}");
    }
    assert_eq!(v["command"], "propagate");
    assert_eq!(v["input"], s(&inp));
    assert_eq!(v["output"], s(&out));
    assert_eq!(v["shape_in"], serde_json::json!([12, 16]));
    assert_eq!(v["shape_out"], serde_json::json!([12, 16]));
    assert_eq!(v["method"], "fft");
    assert_eq!(v["kernel"], "rsd");
    assert_eq!(v["direction"], "forward");
    assert_eq!(v["precision"], "f64");
    // This field (sinusoids and a ramp, cut off at the window's edges) has energy near Nyquist:
    // the cells model, and cell integrals to meet the default tolerance.
    assert_eq!(v["field_model"]["requested"], "auto");
    assert_eq!(v["field_model"]["used"], "cells");
    assert!(v["field_model"]["tail_fraction"].as_f64().unwrap() > 1e-6);
    assert_eq!(v["sampling"], "cell");
    let p = &v["predicted_error"];
    assert_eq!(p["reference"], "cells");
    let tolerance = v["tolerance"].as_f64().unwrap();
    assert_eq!(tolerance, 1e-3);
    assert!(p["relative_l2"].as_f64().unwrap() <= tolerance, "{p}");
    for key in [
        "discretisation",
        "rounding",
        "paraxial_vs_rs1",
        "unavailable",
    ] {
        assert!(p.get(key).is_some(), "missing predicted_error.{key}");
    }
    let candidates = v["candidates"].as_array().unwrap();
    assert_eq!(candidates.iter().filter(|c| c["chosen"] == true).count(), 1);
    assert!(
        candidates.len() >= 2,
        "point samples were considered first: {candidates:?}"
    );
    assert_eq!(candidates[0]["sampling"], "point");
    // FFT linear convolution: a fast length >= N_in + N_out - 1.
    let pad: Vec<u64> = v["padding"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_u64().unwrap())
        .collect();
    assert_eq!(pad.len(), 2);
    assert!(pad[0] >= 23 && pad[1] >= 31, "{pad:?}");
    assert_eq!(v["wavelength_m"].as_f64(), Some(LAM_V));
    assert_eq!(v["z_m"].as_f64(), Some(Z_V));
    assert_eq!(v["dx_m"].as_f64(), Some(DX_V));
    assert_eq!(v["dy_m"].as_f64(), Some(DX_V), "dy defaults to dx");
    let (wall, plan, prop) = (
        v["wall_time_s"].as_f64().unwrap(),
        v["plan_time_s"].as_f64().unwrap(),
        v["propagate_time_s"].as_f64().unwrap(),
    );
    assert!(plan >= 0.0 && prop >= 0.0 && (wall - plan - prop).abs() <= 1e-6 * wall.max(1e-3));
    assert!(v["memory_bytes_estimate"].as_u64().unwrap() > 0);
    assert_eq!(v["warnings"], serde_json::json!([]));

    let d = &v["diagnostics"];
    assert_eq!(d["aliased_fraction"].as_f64(), Some(0.0));
    assert!(d["fresnel_phase_error_bound_rad"].as_f64().unwrap() > 0.0);
    assert!((d["z_over_spacing"].as_f64().unwrap() - 25.0).abs() < 1e-9);
    assert!(d["band_kept_fraction"].is_null(), "fft has no band limit");
    let axes = d["axes"].as_array().unwrap();
    assert_eq!(axes.len(), 2);
    assert_eq!(axes[0]["axis"], "y");
    assert_eq!(axes[1]["axis"], "x");
    for (a, p) in axes.iter().zip(&pad) {
        for key in [
            "spacing_m",
            "nyquist_cycles_per_m",
            "max_offset_m",
            "max_local_frequency_cycles_per_m",
            "local_frequency_ratio",
            "alias_offset_m",
            "padded_len",
            "band_limit_cycles_per_m",
        ] {
            assert!(a.get(key).is_some(), "missing axes[].{key}");
        }
        assert!((a["nyquist_cycles_per_m"].as_f64().unwrap() - 1.25e6).abs() < 1e-3);
        let ratio = a["local_frequency_ratio"].as_f64().unwrap();
        assert!(ratio > 0.0 && ratio < 1.0, "well sampled: {ratio}");
        assert!(a["alias_offset_m"].is_null(), "Δ < λ/2 never aliases");
        assert!(a["band_limit_cycles_per_m"].is_null());
        assert_eq!(a["padded_len"].as_u64(), Some(*p));
    }
}

#[test]
fn json_report_of_a_spectral_method_and_to_stdout() {
    let t = TempDir::new("json-asm");
    let (inp, out) = (t.path("in.npy"), t.path("out.npy"));
    write_c128(&inp, &field1(32).into_dyn());
    let o = nlos(&[
        "propagate",
        s(&inp),
        "-o",
        s(&out),
        "--dx",
        DX,
        "--wavelength",
        LAM,
        "--z",
        Z,
        "--method",
        "asm",
        "--sampling",
        "cell",
        "--json",
        "-",
    ]);
    assert_ok(&o);
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["method"], "asm");
    assert!(v.get("dy_m").is_none(), "no dy in 1D");
    let kept = v["diagnostics"]["band_kept_fraction"].as_f64().unwrap();
    assert!(kept > 0.0 && kept <= 1.0);
    assert!(
        v["diagnostics"]["axes"][0]["band_limit_cycles_per_m"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    // --sampling cell does nothing for asm, and says so; the only other warning is the
    // predicted error of asm on a random (cells) field, above the tolerance.
    assert!(stderr(&o).contains("warning: --sampling cell has no effect"));
    let warnings = v["warnings"].as_array().unwrap();
    assert!(
        warnings.iter().all(|w| {
            let w = w.as_str().unwrap();
            w.starts_with("--sampling cell has no effect")
                || w.starts_with("predicted relative error")
        }),
        "{warnings:?}"
    );
    let predicted = v["predicted_error"]["relative_l2"].as_f64().unwrap();
    assert_eq!(v["predicted_error"]["reference"], "cells");
    assert_eq!(v["field_model"]["used"], "cells");
    assert_eq!(
        warnings.len(),
        1 + usize::from(predicted > v["tolerance"].as_f64().unwrap())
    );
}

#[test]
fn fresnel_tf_defaults_to_the_fresnel_kernel() {
    let t = TempDir::new("fresnel-tf");
    let (inp, out, rep) = (t.path("in.npy"), t.path("out.npy"), t.path("r.json"));
    write_c128(&inp, &field1(16).into_dyn());
    let base = [
        "propagate",
        s(&inp),
        "-o",
        s(&out),
        "--dx",
        DX,
        "--wavelength",
        LAM,
        "--z",
        Z,
        "--method",
        "fresnel-tf",
        "--json",
        s(&rep),
    ];
    assert_ok(&nlos(&base));
    let v = json(&rep);
    assert_eq!(v["kernel"], "fresnel");
    assert_eq!(v["method"], "fresnel-tf");
    // An explicit non-Fresnel kernel is the library's error.
    let mut args = base.to_vec();
    args.extend_from_slice(&["--kernel", "rsd"]);
    let o = nlos(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("fresnel-tf needs the Fresnel kernel"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn f32_run_matches_f64() {
    let t = TempDir::new("f32");
    let inp = t.path("in.npy");
    let (o64, o32, rep) = (t.path("o64.npy"), t.path("o32.npy"), t.path("r.json"));
    write_c128(&inp, &field2(20, 24).into_dyn());
    let args = ["--dx", DX, "--wavelength", LAM, "--z", Z, "--quiet"];
    let mut a = vec!["propagate", s(&inp), "-o", s(&o64)];
    a.extend_from_slice(&args);
    assert_ok(&nlos(&a));
    let mut b = vec![
        "propagate",
        s(&inp),
        "-o",
        s(&o32),
        "--precision",
        "f32",
        "--json",
        s(&rep),
    ];
    b.extend_from_slice(&args);
    assert_ok(&nlos(&b));
    let (x64, x32) = (read(&o64), read(&o32));
    assert_eq!(x32.1, npy::NpyDtype::Complex128, "widened back");
    let e = rel_l2(x32.0.iter(), x64.0.iter());
    assert!(e <= F32_REL && e > 0.0, "rel L2 {e:e}");
    assert_eq!(json(&rep)["precision"], "f32");
}

/// `--precision f32` on fields far outside the f32 range (1e-300, 1e300, which narrowing first
/// turned into zeros or refused as non-finite): scaled by a power of two into it, the result is
/// the f64 run's to f32 round-off.
#[test]
fn f32_runs_of_extreme_amplitudes_match_f64() {
    let t = TempDir::new("f32-extreme");
    let args = ["--dx", DX, "--wavelength", LAM, "--z", Z, "--quiet"];
    for amp in [1e-300, 1e300] {
        let inp = t.path("in.npy");
        let (o64, o32) = (t.path("o64.npy"), t.path("o32.npy"));
        write_c128(&inp, &field2(20, 24).mapv(|c| c * amp).into_dyn());
        let mut a = vec!["propagate", s(&inp), "-o", s(&o64)];
        a.extend_from_slice(&args);
        assert_ok(&nlos(&a));
        let mut b = vec!["propagate", s(&inp), "-o", s(&o32), "--precision", "f32"];
        b.extend_from_slice(&args);
        assert_ok(&nlos(&b));
        let unit = |p: &Path| read(p).0.mapv(|c| c / amp);
        let e = rel_l2(unit(&o32).iter(), unit(&o64).iter());
        assert!(e <= F32_REL && e > 0.0, "amplitude {amp:e}: rel L2 {e:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// Sampling warnings and --strict

/// Δ = 2λ over a wide window: the RSD kernel's samples alias.
fn under_sampled_args<'a>(inp: &'a Path, out: &'a Path) -> Vec<&'a str> {
    vec![
        "propagate",
        s(inp),
        "-o",
        s(out),
        "--dx",
        "2e-6",
        "--wavelength",
        "1e-6",
        "--z",
        "10e-6",
        "--method",
        "fft",
        // Point samples: cell integrals (what auto takes for this field) do not alias.
        "--sampling",
        "point",
    ]
}

#[test]
fn under_sampling_warns_and_strict_refuses() {
    let t = TempDir::new("under");
    let (inp, out, rep) = (t.path("in.npy"), t.path("out.npy"), t.path("r.json"));
    write_c128(&inp, &field1(64).into_dyn());

    let mut args = under_sampled_args(&inp, &out);
    args.extend_from_slice(&["--json", s(&rep)]);
    let o = nlos(&args);
    assert_ok(&o);
    let err = stderr(&o);
    assert!(
        err.lines()
            .any(|l| l.starts_with("warning: ") && l.contains("under-sampled")),
        "{err}"
    );
    let v = json(&rep);
    let warnings = v["warnings"].as_array().unwrap();
    assert!(warnings[0].as_str().unwrap().contains("under-sampled"));
    assert!(v["diagnostics"]["aliased_fraction"].as_f64().unwrap() > 0.0);
    assert!(
        v["diagnostics"]["axes"][0]["local_frequency_ratio"]
            .as_f64()
            .unwrap()
            > 1.0
    );
    assert!(
        v["diagnostics"]["axes"][0]["alias_offset_m"]
            .as_f64()
            .unwrap()
            > 0.0
    );

    // --quiet silences the warning, not the run.
    let mut quiet = under_sampled_args(&inp, &out);
    quiet.push("--quiet");
    let o = nlos(&quiet);
    assert_ok(&o);
    assert_eq!(stderr(&o), "");

    // --strict: an error, and neither the output nor the report is written.
    let (out2, rep2) = (t.path("strict.npy"), t.path("strict.json"));
    let mut strict = under_sampled_args(&inp, &out2);
    strict.extend_from_slice(&["--strict", "--json", s(&rep2)]);
    let o = nlos(&strict);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("error: ") && err.contains("under-sampled (strict mode)"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    assert!(!out2.exists() && !rep2.exists());
    // Nothing else, e.g. a temporary file, is left in the directory.
    let names: Vec<_> = fs::read_dir(&t.0)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
}

#[test]
fn auto_avoids_aliasing_with_the_angular_spectrum() {
    let t = TempDir::new("auto-asm");
    let (inp, out, rep) = (t.path("in.npy"), t.path("out.npy"), t.path("r.json"));
    write_c128(&inp, &field1(64).into_dyn());
    let mut args = under_sampled_args(&inp, &out);
    args.truncate(10); // drop --method fft --sampling point
    // For a smooth field (the samples model) auto takes the band-limited transfer function; for
    // cells (a random field is not resolved by its samples) the cell integrals, exact for it.
    let mut smooth = args.clone();
    smooth.extend_from_slice(&["--strict", "--field-model", "samples", "--json", s(&rep)]);
    let o = nlos(&smooth);
    assert_ok(&o);
    assert_eq!(json(&rep)["method"], "asm");
    args.extend_from_slice(&["--strict", "--json", s(&rep)]);
    let o = nlos(&args);
    assert_ok(&o);
    let v = json(&rep);
    assert_eq!(
        (v["method"].as_str(), v["sampling"].as_str()),
        (Some("fft"), Some("cell"))
    );
    assert!(v["predicted_error"]["relative_l2"].as_f64().unwrap() < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Bad input: a clear message, a non-zero exit, no panic, nothing written

/// What a bad-input case writes as INPUT (`None`: no file at all).
struct Case {
    name: &'static str,
    input: Option<Vec<u8>>,
    extra: Vec<&'static str>,
    /// Replaces the default `--wavelength`, `--dx`, `--z` values where given.
    params: [&'static str; 3],
    expect: &'static [&'static str],
    code: i32,
}

fn c128_bytes(a: &ArrayD<Complex64>) -> Vec<u8> {
    npy::to_bytes_complex128(&a.view())
}

fn with_value(i: usize, v: Complex64) -> Vec<u8> {
    let mut f = field1(8);
    f[i] = v;
    c128_bytes(&f.into_dyn())
}

#[test]
fn bad_input_gives_clear_errors() {
    let good = Some(c128_bytes(&field1(8).into_dyn()));
    let p = [LAM, DX, Z];
    let cases = vec![
        Case {
            name: "nan",
            input: Some(with_value(2, Complex64::new(f64::NAN, 0.0))),
            extra: vec![],
            params: p,
            expect: &["non-finite", "NaN", "index [2]"],
            code: 2,
        },
        Case {
            name: "inf",
            input: Some(with_value(5, Complex64::new(1.0, f64::INFINITY))),
            extra: vec![],
            params: p,
            expect: &["non-finite", "inf", "index [5]"],
            code: 2,
        },
        Case {
            name: "nan-2d",
            input: Some({
                let mut f = field2(3, 4);
                f[[1, 3]] = Complex64::new(0.0, f64::NAN);
                c128_bytes(&f.into_dyn())
            }),
            extra: vec![],
            params: p,
            expect: &["non-finite", "index [1, 3]"],
            code: 2,
        },
        Case {
            name: "zero-wavelength",
            input: good.clone(),
            extra: vec![],
            params: ["0", DX, Z],
            expect: &[
                "invalid --wavelength: invalid wavelength (m) = 0: valid range is finite and > 0",
            ],
            code: 2,
        },
        Case {
            name: "negative-wavelength",
            input: good.clone(),
            extra: vec![],
            params: ["-1", DX, Z],
            expect: &[
                "invalid --wavelength: invalid wavelength (m) = -1: valid range is finite and > 0",
            ],
            code: 2,
        },
        Case {
            name: "nan-wavelength",
            input: good.clone(),
            extra: vec![],
            params: ["nan", DX, Z],
            expect: &["invalid --wavelength", "NaN"],
            code: 2,
        },
        Case {
            name: "negative-dx",
            input: good.clone(),
            extra: vec![],
            params: [LAM, "-0.5e-6", Z],
            expect: &[
                "invalid --dx: invalid spacing (m) = -0.0000005: valid range is finite and > 0",
            ],
            code: 2,
        },
        Case {
            name: "zero-z",
            input: good.clone(),
            extra: vec![],
            params: [LAM, DX, "0"],
            expect: &["invalid --z: invalid z (m) = 0: valid range is finite and > 0"],
            code: 2,
        },
        Case {
            name: "bad-out-center",
            input: good.clone(),
            extra: vec!["--out-center", "inf"],
            params: p,
            expect: &["invalid --out-center", "grid centre"],
            code: 2,
        },
        Case {
            name: "empty-1d",
            input: Some(raw_npy("<c16", "(0,)", &[])),
            extra: vec![],
            params: p,
            expect: &["shape (0,)", "empty"],
            code: 2,
        },
        Case {
            name: "empty-2d",
            input: Some(raw_npy("<f8", "(0, 4)", &[])),
            extra: vec![],
            params: p,
            expect: &["shape (0, 4)", "empty"],
            code: 2,
        },
        Case {
            name: "int64",
            input: Some(raw_npy("<i8", "(3,)", &[0u8; 24])),
            extra: vec![],
            params: p,
            expect: &["unsupported dtype '<i8'", "accepted: complex64"],
            code: 2,
        },
        Case {
            name: "rank-3",
            input: Some(raw_npy("<f8", "(2, 2, 2)", &[0u8; 64])),
            extra: vec![],
            params: p,
            expect: &["rank 3 (shape (2, 2, 2))", "accepted: rank 1"],
            code: 2,
        },
        Case {
            name: "rank-0",
            input: Some(raw_npy("<f8", "()", &[0u8; 8])),
            extra: vec![],
            params: p,
            expect: &["rank 0"],
            code: 2,
        },
        Case {
            name: "truncated",
            input: Some({
                let mut b = c128_bytes(&field1(8).into_dyn());
                b.truncate(b.len() - 20);
                b
            }),
            extra: vec![],
            params: p,
            expect: &["truncated"],
            code: 2,
        },
        Case {
            name: "truncated-header",
            input: Some(b"\x93NUMPY\x01\x00\xff".to_vec()),
            extra: vec![],
            params: p,
            expect: &["truncated header"],
            code: 2,
        },
        Case {
            name: "missing",
            input: None,
            extra: vec![],
            params: p,
            expect: &["cannot read", "missing.npy"],
            code: 2,
        },
        Case {
            name: "not-npy",
            input: Some(b"x,y\n1,2\n".to_vec()),
            extra: vec![],
            params: p,
            expect: &["not an NPY file"],
            code: 2,
        },
        Case {
            name: "dy-on-1d",
            input: good.clone(),
            extra: vec!["--dy", "1e-6"],
            params: p,
            expect: &["--dy only applies to 2D input"],
            code: 2,
        },
        Case {
            name: "bad-method",
            input: good.clone(),
            extra: vec!["--method", "magic"],
            params: p,
            expect: &["invalid value 'magic'", "possible values"],
            code: 2,
        },
        Case {
            name: "bad-number",
            input: good.clone(),
            extra: vec![],
            params: [LAM, "1micron", Z],
            expect: &["invalid value '1micron' for '--dx <M>'"],
            code: 2,
        },
        Case {
            name: "zero-out-n",
            input: good.clone(),
            extra: vec!["--out-n", "0"],
            params: p,
            expect: &["--out-n"],
            code: 2,
        },
        Case {
            name: "overflow",
            input: Some(c128_bytes(&field2(3, 4).into_dyn())),
            extra: vec![],
            params: ["1", "1e-300", "1e-300"],
            // Lengths whose powers leave f64's range are refused by the planner.
            expect: &["invalid z (m) = 1e-300", "1e-60 to 1e60"],
            code: 2,
        },
        Case {
            name: "far-asm-window",
            input: good.clone(),
            extra: vec!["--method", "asm", "--out-center", "1e300"],
            params: p,
            expect: &["too far from the input"],
            code: 2,
        },
        Case {
            name: "huge-out-n",
            input: good,
            extra: vec!["--out-n", "1000000000000000"],
            params: p,
            expect: &["too large"],
            code: 2,
        },
    ];

    let t = TempDir::new("bad");
    for case in &cases {
        let inp = t.path(&format!("{}.npy", case.name));
        let inp = if case.name == "missing" {
            t.path("missing.npy")
        } else {
            inp
        };
        if let Some(bytes) = &case.input {
            fs::write(&inp, bytes).unwrap();
        }
        let out = t.path(&format!("{}.out.npy", case.name));
        let rep = t.path(&format!("{}.json", case.name));
        let [lam, dx, z] = case.params;
        let mut args = vec![
            "propagate",
            s(&inp),
            "-o",
            s(&out),
            "--wavelength",
            lam,
            "--dx",
            dx,
            "--z",
            z,
            "--json",
            s(&rep),
        ];
        args.extend_from_slice(&case.extra);
        let o = nlos(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(case.code), "{}: {err}", case.name);
        assert!(!err.contains("panicked"), "{}: {err}", case.name);
        assert!(err.starts_with("error: "), "{}: {err}", case.name);
        assert!(
            err.matches("os error").count() <= 1,
            "{}: repeated: {err}",
            case.name
        );
        for e in case.expect {
            assert!(err.contains(e), "{}: expected {e:?} in:\n{err}", case.name);
        }
        assert!(!out.exists(), "{}: output written", case.name);
        assert!(!rep.exists(), "{}: report written", case.name);
        assert!(o.stdout.is_empty(), "{}", case.name);
    }
}

#[test]
fn a_failing_run_leaves_existing_files_untouched() {
    let t = TempDir::new("untouched");
    let (inp, out, rep) = (t.path("in.npy"), t.path("out.npy"), t.path("r.json"));
    fs::write(&out, b"previous output").unwrap();
    fs::write(&rep, b"previous report").unwrap();
    let mut f = field1(8);
    f[3] = Complex64::new(f64::NAN, 0.0);
    write_c128(&inp, &f.into_dyn());
    let args = [
        "propagate",
        s(&inp),
        "-o",
        s(&out),
        "--dx",
        DX,
        "--wavelength",
        LAM,
        "--z",
        Z,
        "--json",
        s(&rep),
    ];
    let o = nlos(&args);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(fs::read(&out).unwrap(), b"previous output");
    assert_eq!(fs::read(&rep).unwrap(), b"previous report");

    // The same for a strict-mode refusal.
    write_c128(&inp, &field1(64).into_dyn());
    let mut strict = under_sampled_args(&inp, &out);
    strict.push("--strict");
    let o = nlos(&strict);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(fs::read(&out).unwrap(), b"previous output");

    // A successful run replaces it.
    let mut good = args.to_vec();
    good.push("--quiet");
    write_c128(&inp, &field1(8).into_dyn());
    assert_ok(&nlos(&good));
    assert_eq!(read(&out).0.shape(), &[8]);
    assert_eq!(json(&rep)["command"], "propagate");
}

#[test]
fn unwritable_output_is_an_error_not_a_panic() {
    let t = TempDir::new("unwritable");
    let inp = t.path("in.npy");
    write_c128(&inp, &field1(8).into_dyn());
    let out = t.path("no/such/dir/out.npy");
    let o = nlos(&[
        "propagate",
        s(&inp),
        "-o",
        s(&out),
        "--dx",
        DX,
        "--wavelength",
        LAM,
        "--z",
        Z,
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    // Refused before the work, naming the flag and the missing directory.
    assert!(
        err.contains("invalid --output")
            && err.contains("does not exist")
            && !err.contains("panicked"),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// Usage

#[test]
fn usage_errors_exit_2_and_help_exits_0() {
    let o = nlos(&[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("Usage"));
    let o = nlos(&["propagate", "in.npy", "-o", "out.npy"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--dx"), "{}", stderr(&o));
    let o = nlos(&["--help"]);
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o).contains("propagate") && stdout(&o).contains("demo"));
    let o = nlos(&["propagate", "--help"]);
    assert_eq!(o.status.code(), Some(0));
    for flag in [
        "--out-center-y",
        "--strict",
        "--json",
        "--precision",
        "--backward",
    ] {
        assert!(stdout(&o).contains(flag), "{flag}");
    }
    let o = nlos(&["--version"]);
    assert_eq!(o.status.code(), Some(0));
}

// ---------------------------------------------------------------------------------------------
// Demo

#[test]
fn demo_writes_its_files_and_meets_the_closed_form() {
    let t = TempDir::new("demo");
    let dir = t.path("demo-out");
    let o = nlos(&["demo", "--out", s(&dir), "--n", "64"]);
    assert_ok(&o);
    let text = stdout(&o);
    // The beam check of the demo lives in its own folder, next to the letters reconstruction.
    let top = json(&dir.join("report.json"));
    assert_eq!(top["command"], "demo");
    let dir = dir.join("beam");
    // The grade, recomputed from the written arrays: output.npy against reference.npy (the
    // closed form) where |U_ref| >= 1e-3 max |U_ref| (the demo's error region), and on the
    // whole grid.
    let (out, refr) = (
        read(&dir.join("output.npy")).0,
        read(&dir.join("reference.npy")).0,
    );
    let peak = refr.iter().map(|c| c.norm()).fold(0.0, f64::max);
    let region = |keep: &dyn Fn(f64) -> bool| {
        let (mut num, mut den) = (0.0, 0.0);
        for (x, y) in out.iter().zip(refr.iter()) {
            if keep(y.norm()) {
                num += (x - y).norm_sqr();
                den += y.norm_sqr();
            }
        }
        (num / den).sqrt()
    };
    let e_npy = region(&|m| m >= DEMO_REGION * peak);
    let e_full = region(&|_| true);
    println!("demo beam: rel L2 from the NPY files {e_npy:.3e} (region), {e_full:.3e} (full)");
    assert!(e_npy < DEMO_REL, "{e_npy:e}");
    // And the JSON's numbers are those of the written arrays.
    let e_json = top["beam"]["rel_l2_error"].as_f64().unwrap();
    assert!(
        (e_json - e_npy).abs() <= DEMO_SAME_REL * e_npy,
        "{e_json:e} vs {e_npy:e}"
    );
    let f_json = top["beam"]["rel_l2_error_full_grid"].as_f64().unwrap();
    assert!(
        (f_json - e_full).abs() <= DEMO_SAME_REL * e_full,
        "{f_json:e} vs {e_full:e}"
    );
    assert!(
        text.contains("method fft") && text.contains("relative L2"),
        "{text}"
    );
    for name in ["input.npy", "output.npy", "reference.npy"] {
        let (a, dtype) = read(&dir.join(name));
        assert_eq!(a.shape(), &[64, 64], "{name}");
        assert_eq!(dtype, npy::NpyDtype::Complex128);
    }
    let v = json(&dir.join("report.json"));
    assert_eq!(v["command"], "demo");
    assert_eq!(v["method"], "fft");
    assert_eq!(v["kernel"], "rs1");
    assert_eq!(v["scene"]["method_auto_resolves_to"], "fft");
    let e = v["rel_l2_error"].as_f64().unwrap();
    assert!(e < DEMO_REL, "{e:e}");
    assert!(v["rel_l2_error_full_grid"].as_f64().unwrap() < 1e-6);
    assert!(
        v["scene"]["name"]
            .as_str()
            .unwrap()
            .contains("complex-source-point")
    );
    assert!(v.get("diagnostics").is_some() && v.get("wall_time_s").is_some());
    // The written output really is the reference, to the reported error.
    assert!(rel_l2(out.iter(), refr.iter()) < 1e-6);
    // Consistency: propagating input.npy with `nlos propagate` gives output.npy.
    let again = t.path("again.npy");
    let p = nlos(&[
        "propagate",
        s(&dir.join("input.npy")),
        "-o",
        s(&again),
        "--dx",
        "0.3e-6",
        "--wavelength",
        "0.6328e-6",
        "--z",
        "40e-6",
        "--kernel",
        "rs1",
        "--quiet",
    ]);
    assert_ok(&p);
    let again = read(&again).0;
    assert!(rel_l2(again.iter(), out.iter()) < 1e-12);
}

#[test]
fn demo_in_f32() {
    let t = TempDir::new("demo-f32");
    let dir = t.path("d");
    let o = nlos(&["demo", "--out", s(&dir), "--n", "48", "--precision", "f32"]);
    assert_ok(&o);
    let v = json(&dir.join("beam/report.json"));
    assert_eq!(v["precision"], "f32");
    assert!(v["rel_l2_error"].as_f64().unwrap() < F32_REL);
}
