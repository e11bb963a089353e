//! End-to-end tests of `nlos simulate`, `nlos reconstruct`, `nlos info` and the letters demo:
//! synthetic point targets through the real binary and back, the real LCT capture of
//! `data/` (its S), memory refusal and bad input.

use std::fs;
use std::path::{Path, PathBuf};

use ndarray::{Array2, Array3};
use nlos_core::metrics::pearson;
use serde_json::Value;

mod common;

use common::*;

/// The bound: the intensity peak lies within one voxel of the truth along x, y and z.
const PEAK_VOXELS: f64 = 1.0;
/// Slack on "within one voxel" for the float round-off of coordinates read back from JSON.
const COORD_EPS_M: f64 = 1e-9;
/// The real capture's brightest depth must lie in this range (m): the 0.45–0.55 m
/// (the data README: "the letter appears at a depth of about 0.5 m").
const S_DEPTH_RANGE_M: (f64, f64) = (0.45, 0.55);
/// Pearson correlation of the real capture's MIP with the committed coarse S mask
/// (tests/data/s_mask.txt, a 5 × 7 glyph on a 64 × 64 wall of a diffuse, noisy target: the
/// blurred strokes and the background keep it well below 1; measured 0.651, its mirror image
/// 0.525, with the radial band limit; 0.635 and 0.516 before). The bound lies between the two, so that the correlation alone tells the S from its
/// mirror.
const S_MIN_CORRELATION: f64 = 0.58;
/// The S must correlate better than its mirror image by at least this (measured 0.126).
const S_OVER_MIRROR_MIN: f64 = 0.06;
/// Orientation check (an axis read reversed mirrors the S): the mean MIP on the S's own
/// vertical strokes over the mean on its mirror image's strokes (1 for no preference; measured
/// 2.39; 2.13 before the radial band limit).
const S_STROKE_RATIO: f64 = 1.5;
/// The demo's letters MIP against the true albedo (the core's letters test bound; the demo
/// measured 0.959).
const DEMO_MIN_CORRELATION: f64 = 0.8;
/// The demo's MIP correlation recomputed from `volume.npy` against the JSON's: the same f32
/// values, this file's Pearson sum against the core's (0.958848 both ways to the printed
/// digits).
const DEMO_SAME_CORRELATION: f64 = 1e-12;

/// `|U|²` from the written complex field vs the written intensity: both from the same f32
/// values, squared in f32 by the core and in f64 here (a few f32 ulps): measured 5.3e-8, bound
/// 19×.
const FIELD_REL: f64 = 1e-6;
/// Geometry of the synthetic captures: 32 × 32 wall points at 2 cm (0.62 m first to last),
/// 512 bins of 5 mm.
const WALL_POINTS: &str = "32";
const WALL_SIZE_M: f64 = 0.62;
const WALL_SPACING_M: f64 = WALL_SIZE_M / 31.0;
const DEPTH_STEP_M: f64 = 0.02;

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Asserts a failed run: exit 2 (bad input), the message contains every `needle`, no panic.
fn assert_fails(o: &std::process::Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr:\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "expected {n:?} in:\n{e}");
    }
}

/// The real LCT capture, committed in the repository (see data/README.md).
fn lct_capture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/lct_data_diffuse_s.mat")
}

/// Simulates a point capture into `dir/cap.npy` (with `extra` flags).
fn simulate_points(t: &TempDir, points: &str, extra: &[&str]) -> PathBuf {
    let cap = t.path("cap.npy");
    let size = WALL_SIZE_M.to_string();
    let mut args = vec![
        "simulate",
        "-o",
        s(&cap),
        "--points",
        points,
        "--wall-points",
        WALL_POINTS,
        "--wall-size",
        &size,
        "--bins",
        "512",
        "--bin-width",
        "0.005",
        "--unit",
        "m",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let o = nlos(&args);
    assert_ok(&o);
    cap
}

/// A float64 NPY volume as (nz, ny, nx).
fn read_volume(path: &Path) -> Array3<f64> {
    let (a, _) = npy::read_complex(path).unwrap();
    let sh = a.shape().to_vec();
    assert_eq!(sh.len(), 3, "{sh:?}");
    Array3::from_shape_vec((sh[0], sh[1], sh[2]), a.iter().map(|c| c.re).collect()).unwrap()
}

fn mip(v: &Array3<f64>) -> Array2<f64> {
    let (_, ny, nx) = v.dim();
    Array2::from_shape_fn((ny, nx), |(i, j)| {
        v.slice(ndarray::s![.., i, j])
            .fold(0.0f64, |a, &b| a.max(b))
    })
}

/// The committed S mask rasterised on a wall grid (x and y sample coordinates), `mirror`
/// flipping it left-right.
fn s_mask(xs: &[f64], ys: &[f64], mirror: bool) -> Array2<f64> {
    let text =
        fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/s_mask.txt"))
            .unwrap();
    let mut bx = None;
    let mut rows: Vec<Vec<bool>> = vec![];
    for line in text.lines().filter(|l| !l.starts_with("//")) {
        if let Some(b) = line.strip_prefix("box ") {
            let v: Vec<f64> = b.split_whitespace().map(|p| p.parse().unwrap()).collect();
            bx = Some((v[0], v[1], v[2], v[3]));
        } else if !line.trim().is_empty() {
            rows.push(line.trim().chars().map(|c| c == '#').collect());
        }
    }
    let (x0, x1, y0, y1) = bx.expect("box line");
    let (nr, nc) = (rows.len(), rows[0].len());
    Array2::from_shape_fn((ys.len(), xs.len()), |(i, j)| {
        let (x, y) = (xs[j], ys[i]);
        if x < x0 || x >= x1 || y < y0 || y >= y1 {
            return 0.0;
        }
        let c = ((x - x0) / (x1 - x0) * nc as f64) as usize;
        let r = ((y1 - y) / (y1 - y0) * nr as f64) as usize;
        let c = if mirror { nc - 1 - c } else { c };
        f64::from(u8::from(rows[r][c]))
    })
}

fn coords(range: &Value, n: usize) -> Vec<f64> {
    let (a, b) = (range[0].as_f64().unwrap(), range[1].as_f64().unwrap());
    (0..n)
        .map(|k| a + (b - a) * k as f64 / (n - 1) as f64)
        .collect()
}

fn assert_peak(v: &Value, truth: [f64; 3], what: &str) {
    let got = [
        v["peak_x_m"].as_f64().unwrap(),
        v["peak_y_m"].as_f64().unwrap(),
        v["peak_z_m"].as_f64().unwrap(),
    ];
    let steps = [WALL_SPACING_M, WALL_SPACING_M, DEPTH_STEP_M];
    println!("{what}: peak {got:?} m, truth {truth:?} m");
    for a in 0..3 {
        assert!(
            (got[a] - truth[a]).abs() <= PEAK_VOXELS * steps[a] + COORD_EPS_M,
            "{what}: axis {a}: peak {got:?} vs truth {truth:?}"
        );
    }
}

// ---------------------------------------------------------------------------------------------

#[test]
fn point_round_trip_confocal_and_non_confocal() {
    let t = TempDir::new("rt");
    let truth = [0.07, -0.11, 0.46];
    let cap = simulate_points(&t, "0.07,-0.11,0.46", &[]);
    let side = json(&cap.with_extension("json"));
    assert_eq!(side["acquisition"], "confocal");
    assert_eq!(side["wall"]["nx"], 32);
    let (vol, exr, js) = (t.path("v.npy"), t.path("v.exr"), t.path("r.json"));
    let (field, png) = (t.path("u.npy"), t.path("mip.png"));
    let o = nlos(&[
        "reconstruct",
        s(&cap),
        "--wavelength",
        "0.06",
        "--depths",
        "0.3:0.7:0.02",
        "-o",
        s(&vol),
        "--exr",
        s(&exr),
        "--complex",
        s(&field),
        "--mip",
        s(&png),
        "--json",
        s(&js),
        "--threads",
        "2",
    ]);
    assert_ok(&o);
    let v = json(&js);
    assert_peak(&v, truth, "confocal");
    assert_eq!(v["method"], "confocal-fast");
    assert_eq!(v["depths"]["count"], 21);
    assert_eq!(v["threads"], 2);
    assert!(v["frequencies_kept"].as_u64().unwrap() > 0);
    assert_eq!(v["frequencies_total"], 512);
    for k in [
        "wall_time_s",
        "memory",
        "padding",
        "method_reason",
        "warnings",
    ] {
        assert!(v.get(k).is_some(), "{k}");
    }
    // The wall time holds the plan, the method choice (its predictions: the JSON asks for
    // them) and the stages of the reconstruction.
    let t = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k}"));
    let parts = t("plan_time_s")
        + t("choice_time_s")
        + t("phasor_time_s")
        + t("spectra_time_s")
        + t("depths_time_s");
    assert!(t("choice_time_s") > 0.0 && t("plan_time_s") > 0.0);
    assert!(
        parts <= t("wall_time_s") * (1.0 + 1e-9),
        "{parts} > {}",
        t("wall_time_s")
    );
    // The volume file is (nz, ny, nx) and peaks where the JSON says.
    let a = read_volume(&vol);
    assert_eq!(a.dim(), (21, 32, 32));
    let idx: Vec<usize> = v["peak_index"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect();
    let max = a.iter().fold(0.0f64, |m, &x| m.max(x));
    assert_eq!(a[[idx[0], idx[1], idx[2]]], max);
    // The complex field: |U|² is the volume (f32 products, compared in f64).
    let (u, dtype) = npy::read_complex(&field).unwrap();
    assert_eq!(dtype, npy::NpyDtype::Complex128);
    assert_eq!(u.shape(), &[21, 32, 32]);
    let u_peak = u[[idx[0], idx[1], idx[2]]].norm_sqr();
    assert!((u_peak - max).abs() <= FIELD_REL * max, "{u_peak} vs {max}");
    assert!(fs::metadata(&png).unwrap().len() > 1000);
    // EXR: one layer per depth, flipped so that row 0 is the top (+y largest).
    let layers = nlos_cli::io::exr::read_exr_layers(&exr).unwrap();
    assert_eq!(layers.len(), 21);
    let (name, l) = &layers[idx[0]];
    assert!(name.starts_with("z=0.46"), "{name}");
    assert_eq!(f64::from(l[[31 - idx[1], idx[2]]]), max as f32 as f64);

    // Non-confocal, one laser spot off-axis: the per-voxel illumination phase path.
    let t2 = TempDir::new("rt-nc");
    let truth = [-0.09, 0.05, 0.5];
    let cap = simulate_points(&t2, "-0.09,0.05,0.5,2", &["--laser", "0.15,-0.1,0"]);
    assert_eq!(
        json(&cap.with_extension("json"))["acquisition"]["laser_m"][0],
        0.15
    );
    let (vol, js) = (t2.path("v.npy"), t2.path("r.json"));
    let o = nlos(&[
        "reconstruct",
        s(&cap),
        "--wavelength",
        "0.06",
        "--depths",
        "0.3:0.7:0.02",
        "-o",
        s(&vol),
        "--json",
        s(&js),
        "--quiet",
    ]);
    assert_ok(&o);
    assert!(stderr(&o).is_empty(), "--quiet: {}", stderr(&o));
    let v = json(&js);
    assert_eq!(v["method"], "non-confocal");
    assert_peak(&v, truth, "non-confocal");
}

#[test]
fn real_capture_shows_the_s_at_half_a_metre() {
    let file = lct_capture();
    let t = TempDir::new("lct");
    let (vol, png, js) = (t.path("s.npy"), t.path("s.png"), t.path("s.json"));
    let o = nlos(&[
        "reconstruct",
        s(&file),
        "--wavelength",
        "0.08",
        "--cycles",
        "4",
        "--depths",
        "0.3:0.8:0.01",
        "--trim-bins",
        "600",
        "-o",
        s(&vol),
        "--mip",
        s(&png),
        "--json",
        s(&js),
    ]);
    assert_ok(&o);
    let v = json(&js);
    let z = v["peak_z_m"].as_f64().unwrap();
    let zb = v["brightest_plane_z_m"].as_f64().unwrap();
    println!(
        "real capture: peak z {z} m, brightest plane z {zb} m, reconstruction {} s, {} of {} \
         frequencies",
        v["wall_time_s"], v["frequencies_kept"], v["frequencies_total"]
    );
    assert!(
        (S_DEPTH_RANGE_M.0..=S_DEPTH_RANGE_M.1).contains(&z),
        "peak depth {z}"
    );
    assert_eq!(v["capture"]["time_source"], "default");
    assert_eq!(v["capture"]["trimmed_bins"], 600);
    let a = read_volume(&vol);
    let (_, ny, nx) = a.dim();
    let m = mip(&a);
    let xs = coords(&v["output_x_range_m"], nx);
    let ys = coords(&v["output_y_range_m"], ny);
    let (mask, mirrored) = (s_mask(&xs, &ys, false), s_mask(&xs, &ys, true));
    let r = pearson(m.as_slice().unwrap(), mask.as_slice().unwrap());
    let r_mirror = pearson(m.as_slice().unwrap(), mirrored.as_slice().unwrap());
    // The S and its mirror image share their three bars: what tells them apart are the two
    // vertical strokes (upper left and lower right for the S, the other two for its mirror).
    let mean_where = |keep: &dyn Fn(f64, f64) -> bool| {
        let (mut sum, mut n) = (0.0, 0.0);
        for ((&v, &a), &b) in m.iter().zip(&mask).zip(&mirrored) {
            if keep(a, b) {
                sum += v;
                n += 1.0;
            }
        }
        sum / n
    };
    let own = mean_where(&|a, b| a > 0.5 && b < 0.5);
    let other = mean_where(&|a, b| a < 0.5 && b > 0.5);
    println!(
        "real capture: MIP vs S mask correlation {r:.4} (bound {S_MIN_CORRELATION}), mirrored \
         mask {r_mirror:.4}; mean MIP on the S's own vertical strokes / on the mirror's \
         {:.3} (bound {S_STROKE_RATIO})",
        own / other
    );
    assert!(r > S_MIN_CORRELATION, "{r}");
    assert!(
        r - r_mirror > S_OVER_MIRROR_MIN,
        "{r} vs mirrored {r_mirror}"
    );
    assert!(own / other > S_STROKE_RATIO, "{own} vs {other}");
    assert!(fs::metadata(&png).unwrap().len() > 1000);
}

#[test]
fn info_describes_the_real_capture() {
    let file = lct_capture();
    let o = nlos(&[
        "info",
        s(&file),
        "--trim-bins",
        "600",
        "--counts",
        "--json",
        "-",
    ]);
    assert_ok(&o);
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["shape"], serde_json::json!([64, 64, 2048]));
    assert_eq!(v["acquisition"], "confocal");
    assert_eq!(v["counts_computed"], true);
    assert!(v["total_counts"].as_f64().unwrap() > 0.0);
    // Without --counts: the same description from the metadata, the count statistics null
    // and a note saying why.
    let o = nlos(&["info", s(&file), "--trim-bins", "600", "--json", "-"]);
    assert_ok(&o);
    let m: Value = serde_json::from_str(&stdout(&o)).unwrap();
    for key in [
        "shape",
        "wall",
        "time",
        "acquisition",
        "notes",
        "data_bytes",
    ] {
        assert_eq!(m[key], v[key], "{key}");
    }
    assert_eq!(m["counts_computed"], false);
    for key in [
        "total_counts",
        "response_peak_bin",
        "response_peak_path_m",
        "response_peak_confocal_depth_m",
        "fraction_in_trimmed_bins",
    ] {
        assert!(m[key].is_null(), "{key}: {}", m[key]);
    }
    assert!(m["counts_note"].as_str().unwrap().contains("--counts"));
    let d = v["response_peak_confocal_depth_m"].as_f64().unwrap();
    let f = v["fraction_in_trimmed_bins"].as_f64().unwrap();
    println!("info: response peak at confocal depth {d} m; {f} of the counts in bins < 600");
    assert!((S_DEPTH_RANGE_M.0..=S_DEPTH_RANGE_M.1).contains(&d), "{d}");
    // The direct bounce dominates the first 600 bins (the reason for --trim-bins 600).
    assert!(f > 0.5, "{f}");
    let o = nlos(&[
        "info",
        s(&file),
        "--depths",
        "0.3:0.8:0.01",
        "--wavelength",
        "0.08",
    ]);
    assert_ok(&o);
    let text = stdout(&o);
    for needle in [
        "LCT MAT",
        "confocal",
        "64 x 64",
        "2048 bins",
        "confocal-fast",
        "memory",
        "counts: not computed",
        "pass --counts",
    ] {
        assert!(text.contains(needle), "{needle} in\n{text}");
    }
    // The plan's predicted error, from the plan alone (info reads no counts): white weighting.
    // (With --json, info writes the JSON instead of the text: a second run.)
    let t = TempDir::new("info-plan");
    let js = t.path("info.json");
    let o = nlos(&[
        "info",
        s(&file),
        "--depths",
        "0.3:0.8:0.01",
        "--wavelength",
        "0.08",
        "--json",
        s(&js),
    ]);
    assert_ok(&o);
    let v = json(&js);
    let p = &v["plan"]["predicted_error"];
    assert_eq!(p["weighting"], "white", "{p}");
    let e = p["relative_l2"].as_f64().unwrap();
    assert!(e > 0.0 && e.is_finite(), "{p}");
}

#[test]
fn simulate_json_says_why_it_predicts_no_error() {
    let t = TempDir::new("simjson");
    let j = t.path("s.json");
    let o = nlos(&[
        "simulate",
        "-o",
        s(&t.path("c.npy")),
        "--points",
        "0,0,0.5",
        "--wall-points",
        "8",
        "--bins",
        "256",
        "--json",
        s(&j),
        "--quiet",
    ]);
    assert_ok(&o);
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&j).unwrap()).unwrap();
    assert!(v["predicted_error"].is_null(), "{v}");
    assert!(
        v["predicted_error_unavailable"]
            .as_str()
            .unwrap()
            .contains("forward model"),
        "{v}"
    );
}

#[test]
fn memory_above_the_limit_is_refused_with_the_estimate() {
    let t = TempDir::new("mem");
    let cap = simulate_points(&t, "0,0,0.5", &[]);
    let vol = t.path("v.npy");
    // Reading the capture (its file bytes and the decoded 32·32·512 f32, alive together) fits;
    // capture plus reconstruction does not.
    let limit = (2 * (32 * 32 * 512 * 4 + 1000)).to_string();
    let o = nlos(&[
        "reconstruct",
        s(&cap),
        "--wavelength",
        "0.06",
        "--depths",
        "0.3:0.7:0.02",
        "-o",
        s(&vol),
        "--max-memory",
        &limit,
    ]);
    assert_fails(&o, &["estimated", "above the memory limit", &limit]);
    assert!(!vol.exists());
    let o = nlos(&[
        "reconstruct",
        s(&cap),
        "--wavelength",
        "0.06",
        "--depths",
        "0.3:0.7:0.02",
        "-o",
        s(&vol),
        "--max-memory",
        "lots",
    ]);
    assert_fails(&o, &["--max-memory", "75%"]);
    assert!(!vol.exists());
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let t = TempDir::new("bad");
    let cap = simulate_points(&t, "0,0,0.5", &[]);
    let vol = t.path("v.npy");
    let js = t.path("r.json");
    let run = |file: &Path, wavelength: &str, depths: &str| {
        nlos(&[
            "reconstruct",
            s(file),
            "--wavelength",
            wavelength,
            "--depths",
            depths,
            "-o",
            s(&vol),
            "--json",
            s(&js),
        ])
    };
    let missing = t.path("nope.mat");
    assert_fails(
        &run(&missing, "0.06", "0.3:0.7:0.02"),
        &["nope.mat", "no such file"],
    );
    assert_fails(
        &run(&cap, "0.06", "0.3:0.7"),
        &["--depths", "START:STOP:STEP"],
    );
    assert_fails(
        &run(&cap, "0.06", "0.3:x:0.02"),
        &["--depths", "START:STOP:STEP"],
    );
    assert_fails(&run(&cap, "0.06", "0.3:0.7:0"), &["STEP must be > 0"]);
    assert_fails(&run(&cap, "0.06", "0.3:0.7:-0.01"), &["STEP must be > 0"]);
    assert_fails(&run(&cap, "0.06", "0.7:0.3:0.01"), &["STOP"]);
    assert_fails(&run(&cap, "0", "0.3:0.7:0.02"), &["--wavelength", "> 0"]);
    assert_fails(
        &run(&cap, "-0.06", "0.3:0.7:0.02"),
        &["--wavelength", "> 0"],
    );
    // A truncated capture: the reader names the file and the size mismatch.
    let bytes = fs::read(&cap).unwrap();
    let short = t.path("short.npy");
    fs::write(&short, &bytes[..bytes.len() / 2]).unwrap();
    fs::copy(cap.with_extension("json"), short.with_extension("json")).unwrap();
    assert_fails(&run(&short, "0.06", "0.3:0.7:0.02"), &["short.npy"]);
    // A truncated MAT file (the real capture's first kilobytes).
    let bytes = fs::read(lct_capture()).unwrap();
    let mat = t.path("short.mat");
    fs::write(&mat, &bytes[..4096]).unwrap();
    assert_fails(&run(&mat, "0.06", "0.3:0.7:0.02"), &["short.mat"]);
    // --trim-bins beyond the time axis.
    let o = nlos(&[
        "reconstruct",
        s(&cap),
        "--wavelength",
        "0.06",
        "--depths",
        "0.3:0.7:0.02",
        "-o",
        s(&vol),
        "--trim-bins",
        "512",
    ]);
    assert_fails(&o, &["--trim-bins", "512"]);
    // An output directory that does not exist: refused before the work.
    let o = nlos(&[
        "reconstruct",
        s(&cap),
        "--wavelength",
        "0.06",
        "--depths",
        "0.3:0.7:0.02",
        "-o",
        s(&t.path("no/such/dir/v.npy")),
    ]);
    assert_fails(&o, &["does not exist"]);
    assert!(!vol.exists() && !js.exists());
    // Bad simulate flags.
    let o = nlos(&["simulate", "-o", s(&t.path("c2.npy")), "--points", "0,0,-1"]);
    assert_fails(&o, &["--points", "z must be > 0"]);
    let o = nlos(&["simulate", "-o", s(&t.path("c2.npy")), "--bin-width", "0"]);
    assert_fails(&o, &["--bin-width", "> 0"]);
    assert!(!t.path("c2.npy").exists());
}

#[test]
fn demo_writes_the_letters_files() {
    let t = TempDir::new("demo-letters");
    let dir = t.path("d");
    let o = nlos(&["demo", "--out", s(&dir), "--n", "32"]);
    assert_ok(&o);
    let text = stdout(&o);
    assert!(
        text.contains("peak depth") && text.contains("correlation"),
        "{text}"
    );
    for f in [
        "report.json",
        "volume.npy",
        "mip.png",
        "albedo.png",
        "beam/report.json",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let v = json(&dir.join("report.json"));
    let l = &v["letters"];
    let r = l["mip_correlation"].as_f64().unwrap();
    let dz = l["peak_z_error_m"].as_f64().unwrap();
    println!(
        "demo: MIP correlation {r:.4} (bound {DEMO_MIN_CORRELATION}), peak depth error {dz} m, \
         simulate {} s, reconstruct {} s",
        l["simulate_time_s"], l["wall_time_s"]
    );
    assert!(r > DEMO_MIN_CORRELATION, "{r}");
    // The reconstruction's predicted error is reported (issue 12).
    let p = l["predicted_error"]["relative_l2"].as_f64().unwrap();
    assert!(p > 0.0 && p.is_finite(), "{}", l["predicted_error"]);
    let step = l["depth_step_m"].as_f64().unwrap();
    assert!(dz.abs() <= PEAK_VOXELS * step + COORD_EPS_M, "{dz}");
    let a = read_volume(&dir.join("volume.npy"));
    assert_eq!(
        a.dim().0,
        l["depths"].as_u64().unwrap() as usize,
        "volume depth axis"
    );
    // The correlation recomputed from the written volume: its MIP against the letters' albedo
    // on the wall grid (the box and spacing from the JSON), graded by the same bound; and
    // against the JSON's own figure (f32 volume written as f64: the same numbers, measured
    // difference 0).
    let (_, ny, nx) = a.dim();
    let spacing = l["wall_spacing_m"].as_f64().unwrap();
    let grid = nlos_core::Grid2::square(nx, spacing).unwrap();
    assert_eq!(ny, nx);
    let truth = nlos_core::analysis::targets::LetterTarget::nlos(
        l["letters_width_m"].as_f64().unwrap(),
        l["letters_height_m"].as_f64().unwrap(),
    )
    .albedo(&grid)
    .unwrap();
    let m = mip(&a);
    let r_npy = pearson(m.as_slice().unwrap(), truth.as_slice().unwrap());
    println!("demo: MIP correlation from volume.npy {r_npy:.6} (JSON {r:.6})");
    assert!(r_npy > DEMO_MIN_CORRELATION, "{r_npy}");
    assert!((r_npy - r).abs() < DEMO_SAME_CORRELATION, "{r_npy} vs {r}");
}

/// Sanity warnings on where the peak lies (issue 12): a point beyond the last requested depth
/// puts the brightest voxel on the last plane, which is said (stderr and JSON); a point inside
/// the range and the wall gives no such warning.
#[test]
fn a_peak_on_the_volume_boundary_is_a_warning() {
    let t = TempDir::new("edge");
    let cap = simulate_points(&t, "0.07,-0.11,0.46", &[]);
    let run = |depths: &str, name: &str| {
        let (vol, js) = (
            t.path(&format!("{name}.npy")),
            t.path(&format!("{name}.json")),
        );
        let o = nlos(&[
            "reconstruct",
            s(&cap),
            "--wavelength",
            "0.06",
            "--depths",
            depths,
            "-o",
            s(&vol),
            "--json",
            s(&js),
        ]);
        assert_ok(&o);
        (stderr(&o), json(&js))
    };
    let (e, v) = run("0.3:0.4:0.02", "short");
    assert!(
        e.contains("warning: the intensity peak lies on the last depth plane"),
        "{e}"
    );
    let w = v["warnings"].to_string();
    assert!(
        w.contains("last depth plane") && w.contains("widen --depths"),
        "{w}"
    );
    assert_eq!(v["peak_z_m"].as_f64(), Some(0.4));
    let (e, v) = run("0.3:0.7:0.02", "full");
    assert!(!e.contains("intensity peak lies"), "{e}");
    assert!(
        !v["warnings"].to_string().contains("intensity peak"),
        "{}",
        v["warnings"]
    );
}

/// Issue 12: every reconstruction reports its predicted error; `--tolerance` with
/// `--method auto` takes the first of fast and exact predicted to meet it, `--explain` lists
/// both, a method predicted above the tolerance warns, and a tolerance outside its range is
/// refused before the capture is read.
#[test]
fn predicted_error_tolerance_and_explain() {
    let t = TempDir::new("tolerance");
    let cap = simulate_points(&t, "0.07,-0.11,0.46", &[]);
    let run = |extra: &[&str], name: &str| {
        let (vol, js) = (
            t.path(&format!("{name}.npy")),
            t.path(&format!("{name}.json")),
        );
        let mut a = vec![
            "reconstruct",
            s(&cap),
            "--wavelength",
            "0.06",
            "--depths",
            "0.3:0.6:0.02",
            "-o",
            s(&vol),
            "--json",
            s(&js),
        ];
        a.extend_from_slice(extra);
        let o = nlos(&a);
        (o, js)
    };
    // No tolerance: --method auto is the fast path, its prediction reported, no warning.
    let (o, js) = run(&[], "plain");
    assert_ok(&o);
    let v = json(&js);
    assert_eq!(v["method"], "confocal-fast");
    let p = &v["predicted_error"];
    let fast_pred = p["relative_l2"].as_f64().unwrap();
    assert!(fast_pred > 0.0 && fast_pred.is_finite(), "{p}");
    assert!(
        p["reference"]
            .as_str()
            .unwrap()
            .contains("phasor-field integral")
    );
    // Three frequencies (lowest, strongest, highest) at the first and the last depth, on the
    // capture's own phasor field.
    assert_eq!(p["pairs_evaluated"], 6);
    assert_eq!(p["weighting"], "capture");
    assert!(v["tolerance"].is_null());
    assert_eq!(v["candidates"].as_array().unwrap().len(), 1);
    assert!(!stderr(&o).contains("--tolerance"), "{}", stderr(&o));

    // A tolerance the fast path is predicted to miss: the exact path, explained.
    let (o, js) = run(&["--tolerance", "1e-4", "--explain"], "tight");
    assert_ok(&o);
    let e = stderr(&o);
    let v = json(&js);
    assert!(fast_pred > 1e-4, "the fast path's prediction {fast_pred}");
    assert_eq!(v["method"], "confocal-exact", "{e}");
    let c = v["candidates"].as_array().unwrap();
    assert_eq!(c.len(), 2);
    assert_eq!(
        (c[0]["method"].as_str(), c[0]["chosen"].as_bool()),
        (Some("confocal-fast"), Some(false))
    );
    assert_eq!(
        (c[1]["method"].as_str(), c[1]["chosen"].as_bool()),
        (Some("confocal-exact"), Some(true))
    );
    assert!(c[1]["padded_ffts"].as_u64() > c[0]["padded_ffts"].as_u64());
    let exact_pred = v["predicted_error"]["relative_l2"].as_f64().unwrap();
    assert!(exact_pred <= 1e-4, "{exact_pred}");
    assert_eq!(v["tolerance"].as_f64(), Some(1e-4));
    for needle in [
        "reconstruction methods considered",
        "confocal-fast",
        "* confocal-exact",
        "predicted to meet --tolerance",
    ] {
        assert!(e.contains(needle), "{needle:?} in:\n{e}");
    }
    assert!(!e.contains("warning: confocal"), "{e}");

    // An explicit method predicted above the tolerance: it runs, and warns with the figure.
    let (o, js) = run(&["--method", "fast", "--tolerance", "1e-4"], "warned");
    assert_ok(&o);
    let e = stderr(&o);
    assert!(
        e.contains("warning: confocal-fast is predicted to differ"),
        "{e}"
    );
    assert!(
        json(&js)["warnings"]
            .to_string()
            .contains("above --tolerance")
    );

    // A loose tolerance: the fast path again.
    let (o, js) = run(&["--tolerance", "1"], "loose");
    assert_ok(&o);
    let loose = json(&js);
    assert_eq!(
        loose["method"],
        if fast_pred <= 1.0 {
            "confocal-fast"
        } else {
            "confocal-exact"
        }
    );

    for bad in ["0", "2", "nan", "-1e-3"] {
        let (o, js) = run(&["--tolerance", bad], "bad");
        assert_fails(&o, &["invalid --tolerance", "from 1e-300 to 1"]);
        assert!(!js.exists());
    }
}

/// Issue 12 on real data: the fast path's field on the shipped capture differs from the exact
/// path's (which is predicted at f32 round-off of the discrete integral) by no more than the
/// fast path's capture-weighted prediction, and by more than a tenth of it (measured 0.039
/// against 0.079 at these settings; 0.048 with 2.5 cm depth steps).
#[test]
fn real_capture_fast_path_is_within_its_predicted_error() {
    let file = lct_capture();
    let t = TempDir::new("lct-pred");
    let run = |method: &str| {
        let (vol, field, js) = (
            t.path(&format!("{method}.npy")),
            t.path(&format!("{method}-u.npy")),
            t.path(&format!("{method}.json")),
        );
        let o = nlos(&[
            "reconstruct",
            s(&file),
            "--wavelength",
            "0.05",
            "--depths",
            "0.5:1.2:0.05",
            "--method",
            method,
            "-o",
            s(&vol),
            "--complex",
            s(&field),
            "--json",
            s(&js),
            "--quiet",
        ]);
        assert_ok(&o);
        let (u, _) = npy::read_complex(&field).unwrap();
        (
            u,
            json(&js)["predicted_error"]["relative_l2"]
                .as_f64()
                .unwrap(),
        )
    };
    let (fast, fast_pred) = run("fast");
    let (exact, exact_pred) = run("exact");
    let num: f64 = fast
        .iter()
        .zip(&exact)
        .map(|(a, b)| (a - b).norm_sqr())
        .sum();
    let den: f64 = exact.iter().map(|b| b.norm_sqr()).sum();
    let err = (num / den).sqrt();
    println!(
        "real capture: fast vs exact {err:.4}, predicted {fast_pred:.4} (exact {exact_pred:.2e})"
    );
    assert!(exact_pred < 1e-4, "{exact_pred}");
    assert!(err <= fast_pred, "{err} > {fast_pred}");
    assert!(err >= 0.1 * fast_pred, "{err} vs {fast_pred}");
}
