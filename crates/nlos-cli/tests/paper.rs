//! End-to-end tests of `nlos paper fig3`, `fig4`, `fig5` and `sampling`: the real binary, the
//! files it writes, and key metrics recomputed from the written arrays (EXR layers) or by
//! `nlos-core` and closed forms, then compared with the JSON. (`fig2` is in `wdf.rs`, `fig6` in
//! `analysis.rs`.)

mod common;

use std::path::Path;
use std::time::Instant;

use common::{TempDir, assert_ok, json, nlos, s};
use ndarray::{Array2, Axis};
use nlos_cli::io::exr::read_exr_layers;
use nlos_core::analysis::aperture::image_quality;
use nlos_core::analysis::focus_error::{FocusErrorCase, focus_error};
use nlos_core::analysis::illumination::Illumination;
use nlos_core::analysis::paper::{Fig3Spec, Fig5Spec, PaperSetup, SamplingSpec, checkerboard};
use nlos_core::analysis::psf::{FRAUNHOFER_FWHM_FACTOR, PointTarget, PsfPlane, resolution};
use nlos_core::analysis::sampling::{SamplingStudy, sampling_criterion};
use serde_json::Value;

/// The EXR layers are f32: a metric recomputed from them against the f64 JSON. Rounding
/// estimate: a ratio of two f32-rounded maxima is off by up to 2·2⁻²⁴ ≈ 1.2e-7; measured 6.5e-10
/// (fig4 mean |ΔW|; fig3 and fig5 agree to the 6 printed digits; fig6 5.1e-10 in analysis.rs).
const F32_METRIC_REL: f64 = 1e-6;
/// The same computation in the test process and in the binary (same library, same inputs):
/// expected identical (fig5's peak loss and sampling's ν_max agree to the printed digits).
const SAME_CODE_REL: f64 = 1e-12;
/// Closed forms written out here against the binary's JSON (both f64 evaluations of one
/// formula, a few roundings apart: ≤ 1e-15 expected).
const CLOSED_FORM_REL: f64 = 1e-14;

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {v}"))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Runs `nlos paper FIGURE` into a fresh folder, returning it, its JSON and the run's seconds.
fn run(figure: &str) -> (TempDir, std::path::PathBuf, Value) {
    let t = TempDir::new(figure);
    let dir = t.path(figure);
    let start = Instant::now();
    let o = nlos(&["paper", figure, "--out", s(&dir), "-q"]);
    assert_ok(&o);
    eprintln!(
        "nlos paper {figure}: {:.1} s",
        start.elapsed().as_secs_f64()
    );
    let v = json(&dir.join(format!("{figure}.json")));
    assert_eq!(v["figure"], figure);
    assert_eq!(v["setup"]["wall_samples_per_side"], 201);
    (t, dir, v)
}

fn assert_file(dir: &Path, v: &Value) {
    let name = v.as_str().unwrap_or_else(|| panic!("not a file name: {v}"));
    let p = dir.join(name);
    assert!(
        p.metadata().map(|m| m.len() > 0).unwrap_or(false),
        "{} missing or empty",
        p.display()
    );
}

/// An EXR layer by name, back in the wall's `(y ascending, x)` order as f64.
fn layer(layers: &[(String, Array2<f32>)], name: &str) -> Array2<f64> {
    let (_, a) = layers
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no EXR layer {name}: {:?}", names(layers)));
    let mut a = a.mapv(f64::from);
    a.invert_axis(Axis(0));
    a
}

fn names(layers: &[(String, Array2<f32>)]) -> Vec<&str> {
    layers.iter().map(|(n, _)| n.as_str()).collect()
}

/// The composite figure the JSON lists as `composite`: `{figure}.png` decodes, is a full page
/// and not one colour; `{figure}.svg` is an SVG with the title (real symbols) as text and one
/// embedded raster per heatmap panel.
fn assert_composite(dir: &Path, v: &Value, figure: &str, title: &str, heatmaps: usize) {
    let png = format!("{figure}.png");
    let svg = format!("{figure}.svg");
    assert_eq!(v["composite"], serde_json::json!([png, svg]));
    let img = image::open(dir.join(&png))
        .unwrap_or_else(|e| panic!("{png}: {e}"))
        .to_rgb8();
    assert!(
        img.width() >= 800 && img.height() >= 400,
        "{png}: {}x{}",
        img.width(),
        img.height()
    );
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(colours.len() > 50, "{png}: {} colours", colours.len());
    let text = std::fs::read_to_string(dir.join(&svg)).unwrap();
    assert!(
        text.starts_with("<svg"),
        "{svg}: {}",
        &text[..text.len().min(80)]
    );
    assert!(text.trim_end().ends_with("</svg>"), "{svg} is not closed");
    assert!(text.contains(title), "{svg} lacks its title {title:?}");
    assert_eq!(text.matches("<image").count(), heatmaps, "{svg}");
    eprintln!(
        "{figure} composite: PNG {}x{} {} bytes, SVG {} bytes",
        img.width(),
        img.height(),
        std::fs::metadata(dir.join(&png)).unwrap().len(),
        text.len()
    );
}

fn max(a: &Array2<f64>) -> f64 {
    a.iter().fold(0.0f64, |m, &v| m.max(v))
}

#[test]
fn paper_fig3_files_and_metrics() {
    let (_t, dir, v) = run("fig3");
    // 3a, the FWHM map, five spectra, the checkerboard and its two reconstructions.
    assert_composite(&dir, &v, "fig3", "Fig. 3: PSF of the 2 m × 2 m wall", 10);
    // Every PSF of 3b and 3c carries its focusing plan's predicted error (issue 12).
    for key in ["fig3b_positions", "on_axis_bandwidth"] {
        for e in v[key].as_array().unwrap() {
            let p = num(e, "predicted_error");
            assert!(p > 0.0 && p < 1e-6, "{key}: {e}");
        }
    }
    let w = PaperSetup::paper().unwrap();
    let spec = Fig3Spec::paper();
    for key in [
        "fig3a_png",
        "fig3c_profile_png",
        "resolution_map_png",
        "resolution_map_fwhm_png",
        "exr",
    ] {
        assert_file(&dir, &v[key]);
    }
    let boxes = v["fig3b_positions"].as_array().unwrap();
    assert_eq!(boxes.len(), 5);
    for b in boxes {
        assert_file(&dir, &b["spectrum_png"]);
    }
    assert_eq!(v["resolution_map"].as_array().unwrap().len(), 9 * 9 * 4);

    // The checkerboards, recomputed from the EXR layers against the albedo built here.
    let layers = read_exr_layers(dir.join(v["exr"].as_str().unwrap())).unwrap();
    let albedo = checkerboard(&w, spec.checker_square_m, spec.checker_half_m);
    for c in v["fig3c_checkerboards"].as_array().unwrap() {
        assert_file(&dir, &c["png"]);
        let z = num(c, "z_m");
        let img = layer(&layers, &format!("fig3c_checkerboard z={z:.3}m"));
        let (corr, nrmse) = image_quality(img.view(), albedo.view()).unwrap();
        eprintln!(
            "fig3 checkerboard z {z}: corr {corr:.6} (JSON {:.6}), nrmse {nrmse:.6}",
            num(c, "correlation")
        );
        assert!(rel(corr, num(c, "correlation")) < F32_METRIC_REL);
        assert!(rel(nrmse, num(c, "nrmse")) < F32_METRIC_REL);
    }
    // 3a: the sum of 81 PSFs each normalised to 1 peaks at ≈ 1 (the targets are 0.3 m apart,
    // 15 FWHMs). The targets reach 1.2 m, beyond the 1 m half side: the map covers them
    // (±1.35 m, 271² at 1 cm), and the 3b positions are among them.
    let layers_a = read_exr_layers(dir.join(v["fig3a_exr"].as_str().unwrap())).unwrap();
    let sum = layer(&layers_a, "fig3a_psf_sum z=0.500m");
    assert!((1.0..1.1).contains(&max(&sum)), "{}", max(&sum));
    assert_eq!(sum.dim(), (271, 271));
    let spec = Fig3Spec::paper();
    let on_grid = |v: f64| spec.grid_positions_m.iter().any(|&p| (p - v).abs() < 1e-12);
    for &(x, y) in &spec.box_positions_m {
        assert!(
            on_grid(x) && on_grid(y),
            "3b position ({x}, {y}) is not a 3a target"
        );
    }
    // A target beyond the wall still focuses at its position: the brightest sample within
    // 5 cm of (1.2, 0) m is within a sample of it (row y = 0 is index 135, x = 1.2 m is 255).
    let (mut best, mut at) = (0.0, (0, 0));
    for i in 130..=140 {
        for j in 250..=260 {
            if sum[[i, j]] > best {
                (best, at) = (sum[[i, j]], (i, j));
            }
        }
    }
    assert!(best > 0.5, "{best}");
    assert!(at.0.abs_diff(135) <= 1 && at.1.abs_diff(255) <= 1, "{at:?}");

    // The on-axis PSF at 0.5 m recomputed by nlos-core, and the closed forms of the JSON's
    // Fraunhofer width 0.886 λz/D (D = 2.01 m) and NA/λ = sin(atan(N/z))/λ.
    let plane = PsfPlane::new(&w.psf_setup(), 0.5).unwrap();
    let r = resolution(&plane.psf(0.0, 0.0).unwrap()).unwrap();
    let on = v["on_axis_bandwidth"].as_array().unwrap();
    assert_eq!(on.len(), 4);
    assert!(rel(num(&on[0], "fwhm_x_m"), r.fwhm_x_m.unwrap()) < SAME_CODE_REL);
    for o in on {
        let z = num(o, "z_m");
        let fr = FRAUNHOFER_FWHM_FACTOR * w.wavelength_m * z / 2.01;
        assert!(rel(num(o, "fraunhofer_fwhm_x_m"), fr) < CLOSED_FORM_REL);
        assert!(rel(num(o, "fwhm_x_over_fraunhofer"), num(o, "fwhm_x_m") / fr) < CLOSED_FORM_REL);
        let na = (1.0 / z).atan().sin() / w.wavelength_m;
        assert!(rel(num(o, "na_over_lambda_cycles_per_m"), na) < CLOSED_FORM_REL);
    }
    // The map's on-axis entry at the first depth is the on-axis FWHM.
    let centre = v["resolution_map"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| num(e, "x_m").abs() < 1e-12 && num(e, "y_m").abs() < 1e-12)
        .unwrap();
    assert_eq!(num(centre, "fwhm_x_m"), num(&on[0], "fwhm_x_m"));
}

#[test]
fn paper_fig4_files_and_metrics() {
    let (_t, dir, v) = run("fig4");
    // 4 depths x 2 illuminations x (RSD, Fresnel, |ΔW|).
    assert_composite(&dir, &v, "fig4", "Fig. 4: WDFs of the captured field", 24);
    let maps = v["maps"].as_array().unwrap();
    assert_eq!(maps.len(), 8);
    // captured_rel_l2 is a difference of two forward models: their predictions bound its error.
    for m in maps {
        let p = num(m, "predicted_error");
        assert!(p > 0.0 && p < 1e-3 * num(m, "captured_rel_l2"), "{m}");
    }
    let layers = read_exr_layers(dir.join(v["exr"].as_str().unwrap())).unwrap();
    assert_eq!(layers.len(), 8);
    let mut worst = 0.0f64;
    for m in maps {
        for key in ["wdf_rsd_png", "wdf_fresnel_png", "abs_diff_png"] {
            assert_file(&dir, &m[key]);
        }
        let (z, ill) = (num(m, "depth_m"), m["illumination"].as_str().unwrap());
        // The mean and max of |W_RSD − W_Fre| recomputed from the EXR layer.
        let a = layer(&layers, &format!("abs_diff z{z}_{ill}"));
        let mean = a.mean().unwrap();
        worst = worst.max(rel(mean, num(m, "mean_abs_diff")));
        assert!(rel(max(&a), num(m, "max_abs_diff")) < F32_METRIC_REL);
        // λz/(2Δ) = 0.04 z / 0.02.
        assert!(rel(num(m, "fresnel_kernel_alias_offset_m"), 2.0 * z) < CLOSED_FORM_REL);
    }
    eprintln!("fig4 mean |dW| from EXR vs JSON: max rel {worst:.1e}");
    assert!(worst < F32_METRIC_REL);
    // per_depth pairs the maps, and the claim lists follow from it.
    let per = v["per_depth"].as_array().unwrap();
    assert_eq!(per.len(), 4);
    let mut holds = Vec::new();
    for (k, d) in per.iter().enumerate() {
        let (c, n) = (&maps[2 * k], &maps[2 * k + 1]);
        assert_eq!(
            (c["illumination"].as_str(), n["illumination"].as_str()),
            (Some("confocal"), Some("non-confocal"))
        );
        assert_eq!(
            num(d, "confocal_captured_rel_l2"),
            num(c, "captured_rel_l2")
        );
        assert_eq!(
            num(d, "non_confocal_captured_rel_l2"),
            num(n, "captured_rel_l2")
        );
        let smaller = num(c, "captured_rel_l2") < num(n, "captured_rel_l2");
        assert_eq!(d["confocal_error_smaller"].as_bool(), Some(smaller));
        if smaller {
            holds.push(num(d, "depth_m"));
        }
    }
    let listed: Vec<f64> = v["claim_holds_at_depths_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(listed, holds);
    assert_file(&dir, &v["summary_png"]);
}

#[test]
fn paper_fig5_files_and_metrics() {
    let (_t, dir, v) = run("fig5");
    assert_composite(&dir, &v, "fig5", "Fig. 5: Fresnel focusing error |E|", 4);
    let layers = read_exr_layers(dir.join(v["exr"].as_str().unwrap())).unwrap();
    let maps = v["maps"].as_array().unwrap();
    assert_eq!(maps.len(), 2);
    for m in maps {
        assert_file(&dir, &m["error_png"]);
        assert_file(&dir, &m["rsd_png"]);
        let z = num(m, "z_m");
        let e = layer(&layers, &format!("abs_E z={z:.3}m"));
        let r = layer(&layers, &format!("abs_rsd z={z:.3}m"));
        let ratio = max(&e) / max(&r);
        eprintln!(
            "fig5 z {z}: max|E|/max|RSD| from EXR {ratio:.6} (JSON {:.6})",
            num(m, "max_error_over_max_rsd")
        );
        assert!(rel(ratio, num(m, "max_error_over_max_rsd")) < F32_METRIC_REL);
        // Nine targets, each RSD field over its own peak: the sum peaks at ≥ 1.
        assert!(max(&r) >= 1.0 - 1e-6 && max(&r) < 9.0);
    }
    assert_file(&dir, &v["peak_loss_png"]);
    let spec = Fig5Spec::paper();
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(
        cases.len(),
        spec.table_depths_m.len() * spec.table_targets_m.len()
    );
    // One case recomputed by nlos-core: the on-axis target at 2 m, confocal.
    let w = PaperSetup::paper().unwrap();
    let fe = focus_error(
        &w.psf_setup(),
        &FocusErrorCase {
            target: PointTarget::on_axis(2.0),
            focus_depth_m: None,
            illumination: Illumination::confocal(),
        },
    )
    .unwrap();
    let c = cases
        .iter()
        .find(|c| num(c, "z_m") == 2.0 && num(c, "x_m") == 0.0 && num(c, "y_m") == 0.0)
        .unwrap();
    let con = &c["confocal"];
    eprintln!(
        "fig5 on-axis z 2 m: peak loss {:.6} (JSON {:.6}), rel L2 {:.6}",
        fe.peak_loss,
        num(con, "peak_loss"),
        fe.rel_l2_vs_rsd
    );
    assert!(rel(num(con, "peak_loss"), fe.peak_loss) < SAME_CODE_REL);
    assert!(rel(num(con, "rel_l2_vs_rsd"), fe.rel_l2_vs_rsd) < SAME_CODE_REL);
    // u(x_t, y_t) is a common factor (paper Eq. 20): the metrics agree between illuminations.
    for c in cases {
        for key in ["peak_loss", "rel_l2_vs_rsd"] {
            let (a, b) = (num(&c["confocal"], key), num(&c["non_confocal"], key));
            assert!((a - b).abs() < 1e-9, "{key} {a} {b}");
        }
    }
}

#[test]
fn paper_sampling_files_and_metrics() {
    let (_t, dir, v) = run("sampling");
    assert_composite(
        &dir,
        &v,
        "sampling",
        "Spatial sampling (paper Eq. 21, ε = 0.01",
        0,
    );
    assert_file(&dir, &v["nu_max_png"]);
    assert_file(&dir, &v["spacing_png"]);
    let spec = SamplingSpec::paper();
    let lambda = num(&v["setup"], "wavelength_m");
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 2);
    for r in results {
        let d = r["depths"].as_array().unwrap();
        assert_eq!(d.len(), spec.depths_m.len());
        for e in d {
            // The JSON's derived numbers recomputed from its ν_max: 1/(2 ν_max), the λ/2 cells
            // of the 2.01 m wall (⌈2.01/0.02⌉² = 101²) and the fraction saved.
            let nu = num(e, "nu_max_cycles_per_m");
            assert!(nu > 0.0 && nu < 1.1 / lambda, "{nu}");
            assert!(rel(num(e, "recommended_spacing_m"), 1.0 / (2.0 * nu)) < CLOSED_FORM_REL);
            assert_eq!(e["samples_half_wavelength"], 101 * 101);
            let saved = 1.0 - num(e, "samples_recommended") / num(e, "samples_half_wavelength");
            assert!((num(e, "samples_saved_fraction") - saved).abs() < CLOSED_FORM_REL);
        }
        let non_inc = d
            .windows(2)
            .all(|p| num(&p[1], "nu_max_cycles_per_m") <= num(&p[0], "nu_max_cycles_per_m"));
        assert_eq!(r["nu_max_non_increasing"].as_bool(), Some(non_inc));
    }
    // One depth recomputed by nlos-core: confocal, Z = 1 m.
    let w = PaperSetup::paper().unwrap();
    let study = SamplingStudy::for_target(
        &w.grid,
        w.wavelength_m,
        &[1.0],
        spec.energy_epsilon,
        &Illumination::confocal(),
        &w.letters(),
    )
    .unwrap();
    let p = sampling_criterion(&study).unwrap()[0];
    let e = results[0]["depths"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| num(e, "depth_m") == 1.0)
        .unwrap();
    eprintln!(
        "sampling confocal Z 1 m: nu_max {:.3} cycles/m (JSON {:.3})",
        p.nu_max_cycles_per_m,
        num(e, "nu_max_cycles_per_m")
    );
    assert!(rel(num(e, "nu_max_cycles_per_m"), p.nu_max_cycles_per_m) < SAME_CODE_REL);
}

/// Each figure's own flags (`nlos paper FIG --help` lists them with the paper's values as
/// defaults) reach the computation: the sampling figure on a smaller wall, two depths and
/// another ε, recomputed by nlos-core on that wall; bad values are errors naming the range.
#[test]
fn paper_figures_take_their_parameters() {
    let help = nlos(&["paper", "fig3", "--help"]);
    assert_ok(&help);
    let text = String::from_utf8_lossy(&help.stdout);
    for want in [
        "--wavelength <M>",
        "[default: 0.04]",
        "--targets <M,..>",
        "[default: -1.2 -0.9 -0.6 -0.3 0 0.3 0.6 0.9 1.2]",
        "--box <X,Y>",
        "[default: 0,0 0.3,0 0.6,0 0.9,0 0.6,0.6]",
        "--depths <M,..>",
        "[default: 0.5 1 1.5 2]",
        "--wall-half-side <M>",
    ] {
        assert!(text.contains(want), "fig3 --help lacks {want}:\n{text}");
    }
    let t = TempDir::new("paper-params");
    let dir = t.path("sampling");
    let o = nlos(&[
        "paper",
        "sampling",
        "--out",
        s(&dir),
        "-q",
        "--wall-half-side",
        "0.5",
        "--depths",
        "0.5,1",
        "--epsilon",
        "0.02",
    ]);
    assert_ok(&o);
    let v = json(&dir.join("sampling.json"));
    assert_eq!(v["paper_parameters"], false);
    assert_eq!(v["setup"]["wall_samples_per_side"], 101);
    let d = v["results"][0]["depths"].as_array().unwrap();
    assert_eq!(d.len(), 2);
    let w = PaperSetup::new(0.5, 0.01, 0.04).unwrap();
    let study = SamplingStudy::for_target(
        &w.grid,
        w.wavelength_m,
        &[1.0],
        0.02,
        &Illumination::confocal(),
        &w.letters(),
    )
    .unwrap();
    let p = sampling_criterion(&study).unwrap()[0];
    assert_eq!(num(&d[1], "depth_m"), 1.0);
    assert!(rel(num(&d[1], "nu_max_cycles_per_m"), p.nu_max_cycles_per_m) < SAME_CODE_REL);
    for (args, want) in [
        (&["fig6", "--wavelength", "0.01"][..], ">= 2·spacing"),
        (&["fig3", "--map-n", "0"][..], "valid 1..=41"),
        (&["sampling", "--depths", "-1"][..], "valid finite and > 0"),
        (&["fig4", "--illumination", "0.2"][..], "expected X,Y"),
    ] {
        let mut a = vec!["paper", args[0], "--out", s(&dir), "-q"];
        a.extend_from_slice(&args[1..]);
        let o = nlos(&a);
        assert!(!o.status.success(), "{a:?} succeeded");
        let e = common::stderr(&o);
        assert!(e.contains(want), "{a:?}: {e}");
    }
}

/// `nlos paper fig6`'s composite: one row per aperture (T, Re p_o, |p_r|, and beside them the
/// shipped real capture's T and |U| at the letter's depth), and the JSON lists it.
#[test]
fn paper_fig6_writes_its_composite() {
    let (_t, dir, v) = run("fig6");
    let rows = v["apertures"].as_array().unwrap().len();
    assert_eq!(rows, 6);
    assert!(!v["capture"].is_null(), "the shipped capture is found");
    assert_composite(
        &dir,
        &v,
        "fig6",
        "Fig. 6: aperture coding, the letters “NLOS”",
        5 * rows,
    );
}

/// `nlos paper all`: every figure's files, and an index (Markdown, HTML, JSON) whose every row
/// pairs a claim with a measured number, a reference and a verdict — the claims that fail
/// (confocal vs non-confocal Fresnel error at 2 m; the real capture through the sparsest coded
/// aperture) included, with their reasons.
#[test]
fn paper_all_writes_every_figure_and_an_index_of_the_claims() {
    let dir = TempDir::new("paper-all");
    let o = nlos(&["paper", "all", "--out", s(&dir.0), "-q"]);
    assert_ok(&o);
    for f in ["fig2", "fig3", "fig4", "fig5", "fig6", "sampling"] {
        assert!(dir.path(&format!("{f}.json")).is_file(), "{f}.json missing");
    }
    let index = json(&dir.path("index.json"));
    let claims = index["claims"].as_array().unwrap();
    assert!(claims.len() >= 14, "{} claims", claims.len());
    let (mut passed, mut failed) = (0, 0);
    for c in claims {
        let measured = c["measured"].as_str().unwrap();
        assert!(
            measured.chars().any(|ch| ch.is_ascii_digit()),
            "no number in {measured}"
        );
        assert!(!c["reference"].as_str().unwrap().is_empty(), "{c}");
        match c["verdict"].as_str().unwrap() {
            "pass" => passed += 1,
            "fail" => {
                failed += 1;
                assert!(
                    !c["note"].as_str().unwrap().is_empty(),
                    "a failure says why: {c}"
                );
            }
            v => panic!("verdict {v}"),
        }
    }
    assert_eq!(
        (index["passed"].as_u64(), index["failed"].as_u64()),
        (Some(passed), Some(failed))
    );
    // Every figure contributes a claim.
    for f in ["fig2", "fig3", "fig4", "fig5", "fig6", "sampling"] {
        assert!(claims.iter().any(|c| c["figure"] == f), "no claim of {f}");
    }
    let fig4 = claims.iter().find(|c| c["figure"] == "fig4").unwrap();
    assert_eq!(fig4["verdict"], "fail");
    assert!(
        fig4["note"].as_str().unwrap().contains("fails at [2.0] m"),
        "{fig4}"
    );
    // The real capture's row: its verdict follows from fig6.json's numbers.
    let real = claims
        .iter()
        .find(|c| c["claim"].as_str().unwrap().contains("real capture"))
        .expect("a claim on the real capture");
    let f6 = json(&dir.path("fig6.json"));
    let cc: Vec<f64> = ["random-p0.5", "random-p0.8", "random-p0.9"]
        .iter()
        .map(|n| {
            let e = f6["capture"]["apertures"]
                .as_array()
                .unwrap()
                .iter()
                .find(|e| e["aperture"] == *n)
                .unwrap();
            num(e, "correlation")
        })
        .collect();
    let pass = cc.iter().all(|&v| v > 0.5) && cc[0] > cc[1] && cc[1] > cc[2];
    assert_eq!(
        real["verdict"],
        if pass { "pass" } else { "fail" },
        "{real}"
    );
    // The Markdown has a row per claim; the HTML shows figures that exist.
    let md = std::fs::read_to_string(dir.path("index.md")).unwrap();
    let rows = md
        .lines()
        .filter(|l| {
            l.starts_with("| sampling ")
                || (l.starts_with("| fig") && l[5..].starts_with(|c: char| c.is_ascii_digit()))
        })
        .count();
    assert_eq!(rows, claims.len(), "{md}");
    // Each figure's composite leads its section, at full width in the HTML.
    for f in ["fig2", "fig3", "fig4", "fig5", "fig6", "sampling"] {
        assert!(
            md.contains(&format!("![{f}.png]({f}.png)")),
            "{f} composite not in index.md"
        );
        assert!(dir.path(&format!("{f}.svg")).is_file(), "{f}.svg missing");
    }
    let html = std::fs::read_to_string(dir.path("index.html")).unwrap();
    let imgs: Vec<&str> = html
        .split("<img src=\"")
        .skip(1)
        .map(|t| t.split('"').next().unwrap())
        .collect();
    assert!(imgs.len() >= 20, "{} images", imgs.len());
    assert_eq!(
        html.matches("<img class=\"composite\"").count(),
        6,
        "{html}"
    );
    for i in &imgs {
        assert!(dir.path(i).is_file(), "{i} shown but not written");
    }
}
