//! End-to-end tests of `nlos psf`, `nlos fresnel-error`, `nlos sampling`, `nlos aperture` and one
//! `nlos paper` NLOS figure: the real binary, its JSON, PNG and EXR outputs, and its errors.

mod common;

use std::fs;
use std::path::Path;

use common::{TempDir, assert_ok, json, nlos, s, stderr};
use nlos_cli::io::exr::read_exr_layers;
use nlos_core::Grid2;
use nlos_core::analysis::illumination::Illumination;
use nlos_core::analysis::sampling::{SamplingStudy, sampling_criterion};
use nlos_core::analysis::targets::LetterTarget;
use serde_json::Value;

/// The example: a 2 m wall every 1 cm at λ = 4 cm, a target at (0.3, −0.2, 1.5) m.
const EXAMPLE: [&str; 10] = [
    "psf",
    "--half-side",
    "1.0",
    "--spacing",
    "0.01",
    "--wavelength",
    "0.04",
    "--target",
    "0.3,-0.2,1.5",
    "-q",
];
const EXAMPLE_TARGET: (f64, f64) = (0.3, -0.2);
const EXAMPLE_SPACING: f64 = 0.01;
/// Issue item 8: far from the wall (z ≫ D) the FWHM is within 5 % of 0.886 λz/D (a fixed
/// requirement).
const FAR_FIELD_FWHM_TOL: f64 = 0.05;
/// The tight bound beside the issue's: measured |ratio − 1| = 9.2e-5, bound 22×.
const FAR_FIELD_FWHM_MEASURED: f64 = 2e-3;
// The tight bound implies the issue's.
const _: () = assert!(FAR_FIELD_FWHM_MEASURED <= FAR_FIELD_FWHM_TOL);
/// At z = 1.5 m on the 2 m wall (NA ≈ 0.55, not paraxial) the Fraunhofer estimate only bounds the
/// FWHM from below: the wall's edges are seen obliquely and weakly (1/r), so the effective aperture
/// is narrower. Ratio band allowed for the example: [1, 1.5].
const NEAR_FIELD_RATIO_RANGE: (f64, f64) = (1.0, 1.5);
/// The same computation in the test process and in the binary (same library, same inputs):
/// expected identical.
const SAME_CODE_REL: f64 = 1e-12;
/// f32 storage of the EXR layers: relative agreement with the f64 JSON numbers. Measured ≤ 1.1e-8
/// (f32's half ulp is 6e-8), bound 88×.
const F32_REL_TOL: f64 = 1e-6;
/// Fresnel-error JSON: the two illuminations' shift / loss / L2 agree to rounding (u(x_t, y_t) is
/// a complex factor of both E and the RSD reference). Measured ≤ 2.8e-16, bound 36×.
const SAME_METRIC_TOL: f64 = 1e-14;

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {v}"))
}

/// Decodes a PNG, returning (width, height).
fn png_size(path: &Path) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("PNG frame");
    (info.width, info.height)
}

fn assert_figure(path: &Path) {
    let (w, h) = png_size(path);
    // A plot area of >= 200 px plus axes, title and colour bar.
    assert!(w > 300 && h > 250, "{}: {w}x{h}", path.display());
}

/// Writes an 8-bit grey PNG of `w × h` whose left `open_cols` columns are white.
fn write_mask(path: &Path, w: u32, h: u32, open_cols: u32) {
    let file = fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().unwrap();
    let data: Vec<u8> = (0..h)
        .flat_map(|_| (0..w).map(move |x| if x < open_cols { 255 } else { 0 }))
        .collect();
    writer.write_image_data(&data).unwrap();
}

#[test]
fn psf_example_end_to_end() {
    let t = TempDir::new("psf");
    let (js, png, spec, exr) = (
        t.path("out.json"),
        t.path("psf.png"),
        t.path("spec.png"),
        t.path("psf.exr"),
    );
    let mut args = EXAMPLE.to_vec();
    args.extend([
        "--json",
        s(&js),
        "--png",
        s(&png),
        "--spectrum-png",
        s(&spec),
        "--exr",
        s(&exr),
    ]);
    let o = nlos(&args);
    assert_ok(&o);
    let v = json(&js);
    for key in [
        "fwhm_x_m",
        "fwhm_y_m",
        "peak_x_m",
        "peak_y_m",
        "bandwidth_radius_cycles_per_m",
        "nu_x_half_width_cycles_per_m",
        "nu_x_band_low_cycles_per_m",
        "nu_x_band_high_cycles_per_m",
        "fraunhofer_fwhm_x_m",
        "fwhm_x_over_fraunhofer",
        "na_over_lambda_cycles_per_m",
        "wall_time_s",
    ] {
        num(&v, key);
    }
    assert!(
        v["bandwidth_radius_definition"]
            .as_str()
            .unwrap()
            .contains("95 %")
    );
    assert!(v["nu_x_band_definition"].as_str().unwrap().contains("10 %"));
    let (px, py) = (num(&v, "peak_x_m"), num(&v, "peak_y_m"));
    assert!(
        (px - EXAMPLE_TARGET.0).abs() <= EXAMPLE_SPACING
            && (py - EXAMPLE_TARGET.1).abs() <= EXAMPLE_SPACING,
        "peak ({px}, {py})"
    );
    let rx = num(&v, "fwhm_x_over_fraunhofer");
    let ry = num(&v, "fwhm_y_over_fraunhofer");
    assert_eq!(v["fraunhofer_applies"], false);
    for r in [rx, ry] {
        assert!(
            (NEAR_FIELD_RATIO_RANGE.0..=NEAR_FIELD_RATIO_RANGE.1).contains(&r),
            "FWHM / Fraunhofer {r}"
        );
    }
    // The off-axis target's band is lopsided towards the wall's far side (−x).
    let (lo, hi) = (
        num(&v, "nu_x_band_low_cycles_per_m"),
        num(&v, "nu_x_band_high_cycles_per_m"),
    );
    assert!(lo < 0.0 && hi > 0.0 && -lo > hi, "band [{lo}, {hi}]");
    eprintln!(
        "psf example: FWHM x {:.5} m y {:.5} m, Fraunhofer {:.5} m, ratio x {rx:.4} y {ry:.4}; \
         peak ({px:.5}, {py:.5}); radial 95 % {:.3} cycles/m, nu_x 10 % [{lo:.3}, {hi:.3}]",
        num(&v, "fwhm_x_m"),
        num(&v, "fwhm_y_m"),
        num(&v, "fraunhofer_fwhm_x_m"),
        num(&v, "bandwidth_radius_cycles_per_m"),
    );
    assert_figure(&png);
    assert_figure(&spec);

    // EXR round trip: three layers, +y up (row 0 = largest y), |field|² = re² + im².
    let layers = read_exr_layers(&exr).unwrap();
    let names: Vec<&str> = layers.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["psf", "field_re", "field_im"]);
    let (psf, re, im) = (&layers[0].1, &layers[1].1, &layers[2].1);
    assert_eq!(psf.dim(), (201, 201));
    let (mut best, mut at) = (f32::MIN, (0, 0));
    for ((i, j), &p) in psf.indexed_iter() {
        if p > best {
            best = p;
            at = (i, j);
        }
        let q = re[[i, j]] * re[[i, j]] + im[[i, j]] * im[[i, j]];
        assert!(
            (p - q).abs() <= 1e-5 * best.max(p),
            "psf vs re²+im² at {i},{j}"
        );
    }
    let peak = num(&v, "peak_intensity");
    assert!((f64::from(best) - peak).abs() <= F32_REL_TOL * peak);
    // The focused field's predicted error, against the point sum over the wall samples (the
    // plan's, docs/accuracy.md §7), and the intensity's.
    let pe = &v["predicted_error"];
    assert_eq!(pe["reference"], "samples");
    let e = pe["relative_l2"].as_f64().unwrap();
    assert!(e > 0.0 && e < 1e-3, "{pe}");
    assert!((num(&v, "predicted_intensity_error") - (2.0 * e + e * e)).abs() <= 1e-15);
    // Row 0 is y = +1 m: the target's y = −0.2 m is row 120, its x = 0.3 m column 130.
    assert_eq!(at, (120, 130));
}

#[test]
fn psf_far_field_matches_fraunhofer() {
    // A 21 cm wall, target 5 m away (z ≈ 24 D): paraxial, the sinc² estimate holds.
    let t = TempDir::new("psf-far");
    let js = t.path("far.json");
    let o = nlos(&[
        "psf",
        "--half-side",
        "0.1",
        "--spacing",
        "0.01",
        "--wavelength",
        "0.04",
        "--target",
        "0,0,5",
        "--window-n",
        "201",
        "--json",
        s(&js),
        "-q",
    ]);
    assert_ok(&o);
    let v = json(&js);
    assert_eq!(v["fraunhofer_applies"], true);
    let r = num(&v, "fwhm_x_over_fraunhofer");
    eprintln!("far field: FWHM / (0.886 lambda z / D) = {r:.4}");
    assert!((r - 1.0).abs() <= FAR_FIELD_FWHM_MEASURED, "ratio {r}");
}

#[test]
fn psf_map_and_mask() {
    let t = TempDir::new("psf-map");
    let (js, png, exr) = (t.path("map.json"), t.path("map.png"), t.path("map.exr"));
    let o = nlos(&[
        "psf",
        "--half-side",
        "0.25",
        "--map",
        "--xs",
        "0,0.1,0.2",
        "--ys",
        "0",
        "--depths",
        "0.5,1",
        "--json",
        s(&js),
        "--png",
        s(&png),
        "--exr",
        s(&exr),
        "-q",
    ]);
    assert_ok(&o);
    let v = json(&js);
    let e = v["entries"].as_array().unwrap();
    assert_eq!(e.len(), 6);
    assert!(
        e.iter().all(|x| x["predicted_error"]
            .as_f64()
            .is_some_and(|p| p > 0.0 && p < 1e-3)),
        "{e:?}"
    );
    for d in 0..2 {
        let f: Vec<f64> = (0..3).map(|i| num(&e[3 * d + i], "fwhm_x_m")).collect();
        eprintln!("map z index {d}: FWHM_x at x = 0, 0.1, 0.2 m: {f:?}");
        // Issue item 8: the FWHM grows off-axis.
        assert!(f[0] < f[1] && f[1] < f[2], "{f:?}");
    }
    assert_figure(&png);
    let layers = read_exr_layers(&exr).unwrap();
    assert_eq!(layers.len(), 4);
    assert_eq!(layers[0].0, "fwhm_x z=0.500m");
    assert_eq!(layers[0].1.dim(), (1, 3));
    let f0 = num(&e[0], "fwhm_x_m");
    assert!((f64::from(layers[0].1[[0, 0]]) - f0).abs() <= F32_REL_TOL * f0);

    // A mask opening the left 11 of 21 columns (x <= 0) of a 21 x 21 wall.
    let mask = t.path("mask.png");
    write_mask(&mask, 21, 21, 11);
    let mj = t.path("mask.json");
    let o = nlos(&[
        "psf",
        "--half-side",
        "0.1",
        "--target",
        "0,0,0.5",
        "--mask",
        s(&mask),
        "--json",
        s(&mj),
        "-q",
    ]);
    assert_ok(&o);
    let v = json(&mj);
    let open = num(&v["wall"], "aperture_open_fraction");
    assert!((open - 11.0 / 21.0).abs() < 1e-12, "open fraction {open}");
    assert!((num(&v["wall"], "aperture_width_x_m") - 0.11).abs() < 1e-12);
}

/// Runs `nlos` expecting exit 2 (bad input) with every `needles` in stderr and none of `outputs` written.
fn assert_rejected(args: &[&str], needles: &[&str], outputs: &[&Path]) {
    let o = nlos(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
    }
    for p in outputs {
        assert!(!p.exists(), "{} written on bad input", p.display());
    }
}

#[test]
fn bad_input_is_rejected_before_anything_is_written() {
    let t = TempDir::new("bad");
    let (js, png) = (t.path("o.json"), t.path("o.png"));
    let outs = ["--json", s(&js), "--png", s(&png)];
    let run = |extra: &[&str], needles: &[&str]| {
        let mut a = vec!["psf", "--half-side", "0.1"];
        a.extend_from_slice(extra);
        a.extend_from_slice(&outs);
        assert_rejected(&a, needles, &[&js, &png]);
    };
    run(
        &["--wavelength", "-0.04", "--target", "0,0,1"],
        &["--wavelength", "finite and > 0"],
    );
    run(
        &["--wavelength", "0.01", "--target", "0,0,1"],
        &["--wavelength", ">= 2·spacing"],
    );
    run(
        &["--target", "0.5,0,1"],
        &["--target", "x_t", "valid range"],
    );
    run(
        &["--target", "0,-0.3,1"],
        &["--target", "y_t", "valid range"],
    );
    run(&["--target", "0,0,0"], &["--target", "finite and > 0"]);
    run(&["--target", "0,0,-1"], &["--target", "finite and > 0"]);
    run(&["--target", "0.3,-0.2"], &["--target", "x,y,z"]);
    run(&["--target", "0.3,abc,1"], &["--target", "\"abc\""]);
    run(
        &["--spacing", "0", "--target", "0,0,1"],
        &["--spacing", "> 0"],
    );
    run(
        &[
            "--target",
            "0,0,1",
            "--aperture",
            "random",
            "--discard",
            "1.5",
        ],
        &["--discard", "[0, 1)"],
    );
    let missing = t.path("no-such-mask.png");
    run(
        &["--target", "0,0,1", "--mask", s(&missing)],
        &["--mask", "cannot open"],
    );
    let small = t.path("small.png");
    write_mask(&small, 10, 10, 5);
    run(
        &["--target", "0,0,1", "--mask", s(&small)],
        &["--mask", "10x10", "21x21"],
    );
    run(
        &["--target", "0,0,1", "--mask", s(&small), "--threshold", "2"],
        &["--mask"],
    );
    // The other commands share the checks.
    assert_rejected(
        &["fresnel-error", "--target", "0,0,0", "--json", s(&js)],
        &["--target", "> 0"],
        &[&js],
    );
    assert_rejected(
        &["sampling", "--depths", "1,-2", "--json", s(&js)],
        &["--depths", "> 0"],
        &[&js],
    );
    assert_rejected(
        &["sampling", "--spacing", "0.02", "--json", s(&js)],
        &["--spacing", "λ/4"],
        &[&js],
    );
    assert_rejected(
        &["sampling", "--epsilon", "1", "--json", s(&js)],
        &["--epsilon", "(0, 1)"],
        &[&js],
    );
    assert_rejected(
        &["aperture", "--types", "square,hexagon", "--json", s(&js)],
        &["--types", "hexagon"],
        &[&js],
    );
    assert_rejected(
        &["aperture", "--depth", "0", "--json", s(&js)],
        &["--depth", "> 0"],
        &[&js],
    );
}

#[test]
fn fresnel_error_reports_both_illuminations() {
    let t = TempDir::new("fe");
    let (js, png, exr) = (t.path("fe.json"), t.path("fe.png"), t.path("fe.exr"));
    let o = nlos(&[
        "fresnel-error",
        "--half-side",
        "0.25",
        "--target",
        "0.1,0,0.5",
        "--illumination",
        "non-confocal",
        "--source",
        "0,0",
        "--json",
        s(&js),
        "--png",
        s(&png),
        "--exr",
        s(&exr),
        "-q",
    ]);
    assert_ok(&o);
    let v = json(&js);
    let (c, n) = (&v["confocal"], &v["non_confocal"]);
    // Issue 12: the two focusing propagations' predicted error, far below the model difference
    // it qualifies.
    for r in [c, n] {
        let p = num(r, "predicted_error");
        assert!(p > 0.0 && p < 1e-9 * num(r, "rel_l2_vs_rsd"), "{p}");
    }
    for key in ["peak_shift_m", "peak_loss", "rel_l2_vs_rsd"] {
        let (a, b) = (num(c, key), num(n, key));
        assert!(
            (a - b).abs() <= SAME_METRIC_TOL * (1.0 + a.abs()),
            "{key}: {a} vs {b}"
        );
    }
    // Fresnel focusing at NA ≈ 0.45 loses some peak, but not all.
    let loss = num(c, "peak_loss");
    assert!(loss > 0.0 && loss < 1.0, "peak loss {loss}");
    let (ec, en) = (num(c, "error_peak_abs"), num(n, "error_peak_abs"));
    let (uc, un) = (
        num(c, "illumination_abs_at_target"),
        num(n, "illumination_abs_at_target"),
    );
    // |E| scales with |u(x_t, y_t)|.
    assert!(((ec / en) / (uc / un) - 1.0).abs() < 1e-9);
    eprintln!(
        "fresnel-error (0.1, 0, 0.5) m on a 0.5 m wall: shift {:.3e} m, loss {loss:.4}, rel L2 \
         {:.4}; |u| confocal {uc:.4e}, non-confocal {un:.4e}",
        num(c, "peak_shift_m"),
        num(c, "rel_l2_vs_rsd")
    );
    assert_eq!(v["drawn_illumination"], "non-confocal");
    assert_figure(&png);
    let layers = read_exr_layers(&exr).unwrap();
    assert_eq!(layers[0].0, "abs_E");
    let max = layers[0].1.iter().fold(0.0f32, |m, &x| m.max(x));
    assert!(
        (f64::from(max) - en).abs() <= F32_REL_TOL * en,
        "{max} vs {en}"
    );
}

#[test]
fn sampling_criterion_over_depth() {
    let t = TempDir::new("sampling");
    let (js, png) = (t.path("s.json"), t.path("s.png"));
    let o = nlos(&[
        "sampling",
        "--half-side",
        "0.5",
        "--depths",
        "0.5,1,2",
        "--epsilon",
        "0.01",
        "--json",
        s(&js),
        "--png",
        s(&png),
        "-q",
    ]);
    assert_ok(&o);
    let v = json(&js);
    let d = v["depths"].as_array().unwrap();
    assert_eq!(d.len(), 3);
    let nu: Vec<f64> = d.iter().map(|e| num(e, "nu_max_cycles_per_m")).collect();
    eprintln!("sampling nu_max at 0.5/1/2 m: {nu:?}");
    // The binary's ν_max equal to nlos-core's for the study its JSON describes (nlos-core's
    // numbers are checked against a direct sum and a naive DFT in tests/tests/nlos_analysis.rs);
    // and k_max(Z) does not increase with Z for the letters target (paper section 4.3).
    let n = v["wall_samples_per_side"].as_u64().unwrap() as usize;
    let grid = Grid2::square(n, num(&v, "simulation_spacing_m")).unwrap();
    assert_eq!(v["illumination"].as_str(), Some("confocal"));
    assert_eq!(v["target"].as_str(), Some("NLOS"));
    let target = LetterTarget::nlos(num(&v, "target_width_m"), num(&v, "target_height_m"));
    let depths: Vec<f64> = d.iter().map(|e| num(e, "depth_m")).collect();
    let study = SamplingStudy::for_target(
        &grid,
        num(&v, "wavelength_m"),
        &depths,
        num(&v, "energy_epsilon"),
        &Illumination::confocal(),
        &target,
    )
    .unwrap();
    let expected: Vec<f64> = sampling_criterion(&study)
        .unwrap()
        .iter()
        .map(|p| p.nu_max_cycles_per_m)
        .collect();
    for (got, want) in nu.iter().zip(&expected) {
        assert!(
            (got - want).abs() <= SAME_CODE_REL * want,
            "{nu:?} vs {expected:?}"
        );
    }
    assert!(nu.windows(2).all(|w| w[1] <= w[0]), "{nu:?}");
    for e in d {
        let rec = num(e, "recommended_spacing_m");
        assert!((rec - 0.5 / num(e, "nu_max_cycles_per_m")).abs() < 1e-12);
        let saved = 1.0 - num(e, "samples_recommended") / num(e, "samples_half_wavelength");
        assert!((saved - num(e, "samples_saved_fraction")).abs() < 1e-12);
        let p = num(e, "predicted_error");
        assert!(p > 0.0 && p < 1e-9, "predicted error of the capture {p}");
    }
    assert_figure(&png);
}

#[test]
fn aperture_coding_writes_one_set_of_panels_per_aperture() {
    let t = TempDir::new("aperture");
    let js = t.path("a.json");
    let dir = t.path("png");
    fs::create_dir_all(&dir).unwrap();
    let o = nlos(&[
        "aperture",
        "--half-side",
        "0.25",
        "--types",
        "square,random-0.5",
        "--seed",
        "7",
        "--depth",
        "0.5",
        "--png-dir",
        s(&dir),
        "--json",
        s(&js),
        "-q",
    ]);
    assert_ok(&o);
    let v = json(&js);
    let a = v["apertures"].as_array().unwrap();
    assert_eq!(a.len(), 2);
    // Issue item 8: a random aperture's open fraction within 3 σ of 1 − p (51² samples).
    let n: f64 = 51.0 * 51.0;
    let (p, open) = (0.5, num(&a[1], "open_fraction"));
    let sigma = (p * (1.0 - p) / n).sqrt();
    assert!((open - (1.0 - p)).abs() <= 3.0 * sigma, "open {open}");
    for e in a {
        let c = num(e, "correlation");
        assert!(c > 0.0 && c <= 1.0, "correlation {c}");
        for f in e["files"].as_array().unwrap() {
            assert_figure(&dir.join(f.as_str().unwrap()));
        }
    }
    assert_figure(&dir.join("target.png"));
    eprintln!(
        "aperture (0.5 m wall, z 0.5 m): square corr {:.3}, random-0.5 corr {:.3} (open {open:.3})",
        num(&a[0], "correlation"),
        num(&a[1], "correlation")
    );
}

#[test]
fn paper_fig6_writes_its_files() {
    let t = TempDir::new("paper");
    let dir = t.path("fig6");
    let o = nlos(&["paper", "fig6", "--out", s(&dir), "-q"]);
    assert_ok(&o);
    let v = json(&dir.join("fig6.json"));
    let a = v["apertures"].as_array().unwrap();
    assert_eq!(a.len(), 6);
    for e in a {
        let p = num(e, "predicted_error");
        assert!(p > 0.0 && p < 1e-9, "predicted error of p_r {p}");
        for f in e["files"].as_array().unwrap() {
            assert_figure(&dir.join(f.as_str().unwrap()));
        }
    }
    let layers = read_exr_layers(dir.join(v["exr"].as_str().unwrap())).unwrap();
    assert_eq!(layers.len(), 6);
    assert_eq!(layers[0].1.dim(), (201, 201));
    let corr: Vec<f64> = a.iter().map(|e| num(e, "correlation")).collect();
    eprintln!("paper fig6 correlations: {corr:?}");
    // Each correlation recomputed from its EXR layer (|p_r|, f32, rows +y up) against the
    // letters' albedo built here; the layers are in the order of the JSON's apertures.
    let w = nlos_core::analysis::paper::PaperSetup::paper().unwrap();
    let albedo = w.letters().albedo(&w.grid).unwrap();
    let mut worst = 0.0f64;
    for ((name, l), e) in layers.iter().zip(a) {
        assert_eq!(name, &format!("|p_r| {}", e["aperture"].as_str().unwrap()));
        let mut img = l.mapv(f64::from);
        img.invert_axis(ndarray::Axis(0));
        let (c, _) =
            nlos_core::analysis::aperture::image_quality(img.view(), albedo.view()).unwrap();
        worst = worst.max((c - num(e, "correlation")).abs() / num(e, "correlation"));
    }
    eprintln!("paper fig6 correlation from the EXR vs JSON: max rel {worst:.1e}");
    assert!(worst < F32_REL_TOL, "{worst:e}");
    // The full square sees the letters best; discarding 90 % of the wall costs quality.
    assert!(corr[0] > corr[5], "{corr:?}");

    // Issue 14 item 5: the same apertures on the shipped real capture (found by default),
    // each image compared with the whole wall's.
    assert!(v["capture_skipped"].is_null(), "{}", v["capture_skipped"]);
    let c = &v["capture"];
    assert!(
        c["file"]
            .as_str()
            .unwrap()
            .ends_with("lct_data_diffuse_s.mat")
    );
    assert_eq!(c["trim_bins"], 600);
    assert_eq!(c["depths_m"].as_array().unwrap().len(), 51);
    let ca = c["apertures"].as_array().unwrap();
    let names: Vec<&str> = ca.iter().map(|e| e["aperture"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        a.iter()
            .map(|e| e["aperture"].as_str().unwrap())
            .collect::<Vec<_>>()
    );
    assert_figure(&dir.join(c["full_mip_png"].as_str().unwrap()));
    // The square spans the whole scan: the same counts, the same image.
    assert_eq!(num(&ca[0], "open_fraction"), 1.0);
    assert_eq!(num(&ca[0], "counts_fraction"), 1.0);
    assert_eq!(num(&ca[0], "correlation"), 1.0);
    assert_eq!(num(&ca[0], "nrmse"), 0.0);
    let n = 64.0f64 * 64.0;
    for (e, p) in ca[3..].iter().zip([0.5, 0.8, 0.9]) {
        // Binomial 3σ of the 64² scan points, for the open fraction and (the aperture being
        // independent of the scene) nearly so for the counts it keeps.
        let sigma = (p * (1.0 - p) / n).sqrt();
        assert!(
            (num(e, "open_fraction") - (1.0 - p)).abs() <= 3.0 * sigma,
            "{e}"
        );
        assert!(
            (num(e, "counts_fraction") - (1.0 - p)).abs() <= 6.0 * sigma,
            "{e}"
        );
    }
    let layers = read_exr_layers(dir.join(c["exr"].as_str().unwrap())).unwrap();
    assert_eq!(layers.len(), 14);
    let z = num(c, "target_depth_m");
    assert!(
        (0.45..=0.55).contains(&z),
        "the letter S at about 0.5 m: {z}"
    );
    assert_eq!(layers[0].0, format!("|U| z{z:.2} whole wall"));
    assert_eq!(layers[1].0, "|U| max whole wall");
    assert_eq!(layers[0].1.dim(), (64, 64));
    let full = layers[0].1.mapv(f64::from);
    let full_mip = layers[1].1.mapv(f64::from);
    let mut worst = 0.0f64;
    for (l, e) in layers[2..].chunks(2).zip(ca) {
        let name = e["aperture"].as_str().unwrap();
        assert_eq!(l[0].0, format!("|U| z{z:.2} {name}"));
        assert_eq!(l[1].0, format!("|U| max {name}"));
        for f in ["transmission_png", "slice_png", "mip_png"] {
            assert_figure(&dir.join(e[f].as_str().unwrap()));
        }
        for (layer, reference, key) in [
            (&l[0].1, &full, "correlation"),
            (&l[1].1, &full_mip, "mip_correlation"),
        ] {
            let (cr, _) = nlos_core::analysis::aperture::image_quality(
                layer.mapv(f64::from).view(),
                reference.view(),
            )
            .unwrap();
            worst = worst.max((cr - num(e, key)).abs());
        }
        let z = num(e, "peak_depth_m");
        assert!((0.3..=0.8).contains(&z), "{e}");
    }
    let cc: Vec<f64> = ca.iter().map(|e| num(e, "correlation")).collect();
    let mc: Vec<f64> = ca.iter().map(|e| num(e, "mip_correlation")).collect();
    eprintln!(
        "paper fig6 real capture vs its whole wall at z {z:.2} m: correlations {cc:?}, of the \
         max over depth {mc:?}; EXR vs JSON {worst:.1e}"
    );
    assert!(worst < F32_REL_TOL, "{worst:e}");
    // Discarding more of the wall costs more of the image.
    assert!(cc[3] > cc[4] && cc[4] > cc[5], "{cc:?}");
    assert!(mc[3] > mc[4] && mc[4] > mc[5], "{mc:?}");

    // `--capture none` leaves it out and says so.
    let dir2 = t.path("fig6-none");
    let o = nlos(&[
        "paper",
        "fig6",
        "--out",
        s(&dir2),
        "-q",
        "--capture",
        "none",
    ]);
    assert_ok(&o);
    let v = json(&dir2.join("fig6.json"));
    assert!(v["capture"].is_null());
    assert_eq!(v["capture_skipped"], "--capture none");
    let o = nlos(&[
        "paper",
        "fig6",
        "--out",
        s(&dir2),
        "-q",
        "--capture",
        "missing.mat",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--capture missing.mat: no such file"),
        "{}",
        stderr(&o)
    );
}

/// Issue 12: `psf --tolerance` plans the focusing propagation for it and warns (in the JSON too)
/// when the plan is predicted above it; `--explain` lists the plans; a tolerance out of range is
/// refused, and both flags conflict with --map.
#[test]
fn psf_tolerance_warns_and_explain_lists_the_plans() {
    let t = TempDir::new("psf-tol");
    let js = t.path("p.json");
    let base = ["psf", "--target", "0.1,0,1", "--json", s(&js)];
    let run = |extra: &[&str]| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(extra);
        nlos(&a)
    };
    let o = run(&["--tolerance", "1e-6", "--explain"]);
    assert_ok(&o);
    let e = stderr(&o);
    assert!(e.contains("plans considered (tolerance 1.0e-6"), "{e}");
    assert!(e.contains("* fft"), "{e}");
    assert!(!e.contains("warning:"), "{e}");
    let v = json(&js);
    assert_eq!(v["tolerance"].as_f64(), Some(1e-6));
    let c = v["candidates"].as_array().unwrap();
    assert_eq!(c.iter().filter(|c| c["chosen"] == true).count(), 1, "{c:?}");
    let p = v["predicted_error"]["relative_l2"].as_f64().unwrap();
    assert!(p <= 1e-6, "{p}");
    assert!(v["warnings"].as_array().unwrap().is_empty());

    // Below the plan's predicted error: it runs, and warns with the figure.
    let o = run(&["--tolerance", "1e-20"]);
    assert_ok(&o);
    let e = stderr(&o);
    assert!(e.contains("warning: predicted relative error"), "{e}");
    assert!(e.contains("exceeds the tolerance 1.0e-20"), "{e}");
    let w = json(&js)["warnings"].to_string();
    assert!(w.contains("exceeds the tolerance"), "{w}");

    let o = run(&["--tolerance", "2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("invalid --tolerance: 2e0"),
        "{}",
        stderr(&o)
    );
    let o = nlos(&[
        "psf",
        "--map",
        "--xs",
        "0",
        "--ys",
        "0",
        "--depths",
        "1",
        "--tolerance",
        "1e-3",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
}

#[test]
fn psf_map_takes_targets_outside_the_wall_and_normalises_by_the_effective_na() {
    let t = TempDir::new("psf-map-out");
    let js = t.path("map.json");
    // A 0.5 m wall: x = 0.5 and 0.8 m are beyond its edge (0.25 m).
    let o = nlos(&[
        "psf",
        "--half-side",
        "0.25",
        "--map",
        "--xs",
        "0,0.2,0.5,0.8",
        "--ys",
        "0",
        "--depths",
        "0.5",
        "--json",
        s(&js),
        "-q",
    ]);
    assert_ok(&o);
    let v = json(&js);
    let e = v["entries"].as_array().unwrap();
    assert_eq!(e.len(), 4);
    // The window spans the wall and the farthest target with a margin.
    let w = &v["window"];
    let hi = num(w, "x0_m") + (num(w, "nx") - 1.0) * num(w, "dx_m");
    assert!(hi > 0.8 && num(w, "ny") == 51.0, "{w}");
    let mut last = (0.0, f64::INFINITY);
    for x in e {
        let (f, na) = (num(x, "fwhm_x_m"), num(x, "effective_na_x"));
        let r = num(x, "fwhm_x_over_diffraction");
        eprintln!(
            "x_t {}: FWHM_x {f:.4} m, NA_x {na:.4}, FWHM / (0.886 lambda/(2 NA)) {r:.3}, \
             FWHM / Fraunhofer {:.3}",
            num(x, "x_m"),
            num(x, "fwhm_x_over_fraunhofer")
        );
        // The focus is found off the wall too, where the resolution is lost (FWHM grows, the
        // aperture seen shrinks), and it stays diffraction-limited by what is seen.
        assert!(f > last.0 && na < last.1, "{x}");
        assert!((r - 1.0).abs() < 0.08, "{x}");
        last = (f, na);
    }
}

#[test]
fn sampling_and_aperture_take_a_diffuse_target() {
    let t = TempDir::new("diffuse");
    let run = |extra: &[&str], cmd: &str, js: &Path| {
        let mut a = vec![cmd, "--half-side", "0.5", "--json", s(js), "-q"];
        a.extend_from_slice(extra);
        let o = nlos(&a);
        assert_ok(&o);
        json(js)
    };
    let (a, b) = (t.path("flat.json"), t.path("rough.json"));
    let flat = run(&["--depths", "1,2"], "sampling", &a);
    let rough = run(
        &["--depths", "1,2", "--diffuse", "--diffuse-seed", "3"],
        "sampling",
        &b,
    );
    assert_eq!(flat["target_surface"], "flat");
    assert!(rough["target_surface"].as_str().unwrap().contains("seed 3"));
    for (f, r) in flat["depths"]
        .as_array()
        .unwrap()
        .iter()
        .zip(rough["depths"].as_array().unwrap())
    {
        assert!(
            num(r, "nu_max_cycles_per_m") > num(f, "nu_max_cycles_per_m"),
            "{f} {r}"
        );
    }
    let flat = run(&["--types", "square", "--depth", "1"], "aperture", &a);
    let rough = run(
        &["--types", "square", "--depth", "1", "--diffuse"],
        "aperture",
        &b,
    );
    let c = |v: &Value| num(&v["apertures"][0], "correlation");
    assert!(c(&rough) < c(&flat), "{} vs {}", c(&rough), c(&flat));
    // --diffuse-seed needs --diffuse.
    let o = nlos(&["sampling", "--diffuse-seed", "2"]);
    assert_eq!(o.status.code(), Some(2));
}
