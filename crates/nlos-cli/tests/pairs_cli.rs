//! `nlos reconstruct` on paired captures (issue 13, item 4): a laser spot and a sensor point per
//! measurement, from an NPY whose sidecar lists the pairs and from a MAT file with `--lasers`;
//! the volume is the core's `reconstruct_pairs`, the method and its error are in the JSON, and
//! every flag a paired capture cannot take is refused by name.

mod common;

use std::path::Path;

use common::mat_writer::MatWriter;
use common::*;
use ndarray::{Array2, Array3, Ix3};
use nlos_core::Grid2;
use nlos_core::transient::capture::{
    Acquisition, Scatterer, SimOptions, SimScene, Transient, simulate,
};
use nlos_core::transient::pairs::PairedCapture;
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{Depths, PairMethod, PairOptions, reconstruct_pairs};

const N: usize = 8;
const SPACING_M: f64 = 0.02;
const NT: usize = 256;
const BIN_M: f64 = 0.005;
const LAMBDA: &str = "0.06";
const DEPTHS: &str = "0.12:0.24:0.04";

fn scene() -> SimScene {
    SimScene {
        points: vec![Scatterer {
            position: [0.01, -0.03, 0.16],
            albedo: 1.0,
        }],
        planes: vec![],
    }
}

/// Two laser spots, each with the full 8 × 8 sensor grid (exhaustive).
fn exhaustive() -> PairedCapture {
    let wall = Grid2::square(N, SPACING_M).unwrap();
    let scans: Vec<Transient> = [[-0.05, 0.0, 0.0], [0.05, 0.02, 0.0]]
        .iter()
        .map(|&laser| {
            simulate(
                &scene(),
                &wall,
                Acquisition::NonConfocal { laser },
                &SimOptions::new(NT, BIN_M),
            )
            .unwrap()
        })
        .collect();
    PairedCapture::from_laser_scans(&scans).unwrap()
}

/// The counts as NPY `(P, nt)` and a sidecar listing the pairs.
fn write_npy_pairs(c: &PairedCapture, path: &Path) {
    let counts = c.data().mapv(f64::from);
    npy::write_f64(path, &counts.view().into_dyn()).unwrap();
    let side = serde_json::json!({
        "time": {"unit": "m", "t0": c.t0_m(), "bin": c.bin_m()},
        "pairs": {
            "laser_positions_m": c.lasers(),
            "sensor_positions_m": c.sensors(),
        },
        "notes": ["written by the test"],
    });
    std::fs::write(path.with_extension("json"), side.to_string()).unwrap();
}

/// The same counts as a MAT file: `counts` (P, nt), `det` (P, 3) and `laser` (P, 2), bin width
/// `deltaT` in seconds.
fn write_mat_pairs(c: &PairedCapture, path: &Path) {
    let p = c.len();
    let mut w = MatWriter::new(false);
    // MATLAB is column-major: element (i, b) at i + b·P.
    let mut counts = vec![0.0; p * NT];
    for i in 0..p {
        for b in 0..NT {
            counts[i + b * p] = f64::from(c.data()[[i, b]]);
        }
    }
    w.double("counts", &[p, NT], &counts);
    let col = |pts: &[[f64; 3]], k: usize| -> Vec<f64> {
        (0..k).flat_map(|c| pts.iter().map(move |q| q[c])).collect()
    };
    w.double("det", &[p, 3], &col(c.sensors(), 3));
    w.double("laser", &[p, 2], &col(c.lasers(), 2));
    w.double(
        "deltaT",
        &[1, 1],
        &[BIN_M / nlos_core::transient::capture::C_M_PER_S],
    );
    w.write(path);
}

fn volume(path: &Path) -> Array3<f64> {
    let (a, _) = npy::read_complex(path).unwrap();
    a.mapv(|c| c.re).into_dimensionality::<Ix3>().unwrap()
}

fn core_volume(c: &PairedCapture, method: PairMethod) -> Array3<f64> {
    let pulse = Pulse::new(0.06, 4.0).unwrap();
    reconstruct_pairs(
        c,
        &pulse,
        Depths::new(0.12, 0.24, 0.04),
        &PairOptions::default().with_method(method),
    )
    .unwrap()
    .intensity
    .mapv(f64::from)
}

fn rel(a: &Array3<f64>, b: &Array3<f64>) -> f64 {
    nlos_core::metrics::rel_l2(a.iter().copied(), b.iter().copied())
}

fn reconstruct(input: &Path, out: &Path, json: &Path, extra: &[&str]) -> std::process::Output {
    let mut a = vec![
        "reconstruct",
        s(input),
        "--wavelength",
        LAMBDA,
        "--depths",
        DEPTHS,
        "-o",
        s(out),
        "--json",
        s(json),
    ];
    a.extend_from_slice(extra);
    nlos(&a)
}

#[test]
fn an_npy_paired_capture_reconstructs_as_the_core_does() {
    let dir = TempDir::new("pairs-npy");
    let c = exhaustive();
    let input = dir.path("pairs.npy");
    write_npy_pairs(&c, &input);
    let (out, json_path) = (dir.path("vol.npy"), dir.path("r.json"));
    let o = reconstruct(&input, &out, &json_path, &[]);
    assert_ok(&o);
    let j = json(&json_path);
    assert_eq!(j["pairs_method"], "laser-scans", "{j}");
    assert_eq!(j["laser_scans"], 2);
    assert_eq!(j["capture"]["measurements"], 128);
    assert_eq!(j["capture"]["distinct_laser_spots"], 2);
    // With --json the prediction is made, and said.
    let p = j["predicted_error"].as_f64().expect("a number");
    assert!(p > 0.0 && p < 2.0, "{p}");
    let e = rel(&volume(&out), &core_volume(&c, PairMethod::LaserScans));
    assert!(e < 1e-5, "CLI vs core laser scans: {e:e}");
    // The peak is at the scatterer (x 0.01, y -0.03, z 0.16).
    for (k, want) in [("peak_x_m", 0.01), ("peak_y_m", -0.03), ("peak_z_m", 0.16)] {
        let got = j[k].as_f64().unwrap();
        assert!((got - want).abs() < 1e-9, "{k} = {got}");
    }

    // --pairs midpoint: the bound and its parts in the JSON, and said on stderr with --explain.
    let o = reconstruct(
        &input,
        &out,
        &json_path,
        &["--pairs", "midpoint", "--method", "exact", "--explain"],
    );
    assert_ok(&o);
    let j = json(&json_path);
    assert_eq!(j["pairs_method"], "midpoint");
    let m = &j["midpoint"];
    let bound = m["bound_total"].as_f64().unwrap();
    assert!(bound > 0.0 && bound <= 2.0, "{m}");
    assert_eq!(m["confocal_method"], "confocal-exact");
    assert!(j["predicted_error"].as_f64().unwrap() >= bound);
    assert!(stderr(&o).contains("midpoint bound"), "{}", stderr(&o));

    // A tolerance the midpoint bound cannot meet, with --pairs midpoint: warned.
    let o = reconstruct(
        &input,
        &out,
        &json_path,
        &["--pairs", "midpoint", "--tolerance", "1e-6"],
    );
    assert_ok(&o);
    assert!(stderr(&o).contains("above the tolerance"), "{}", stderr(&o));
}

#[test]
fn a_mat_paired_capture_reads_with_flags_and_matches_the_npy_one() {
    let dir = TempDir::new("pairs-mat");
    let c = exhaustive();
    let input = dir.path("pairs.mat");
    write_mat_pairs(&c, &input);
    let (out, json_path) = (dir.path("vol.npy"), dir.path("r.json"));
    let o = reconstruct(
        &input,
        &out,
        &json_path,
        &[
            "--var",
            "counts",
            "--positions",
            "det",
            "--lasers",
            "laser",
            "--pairs",
            "direct",
        ],
    );
    assert_ok(&o);
    let j = json(&json_path);
    assert_eq!(j["pairs_method"], "direct");
    assert_eq!(j["capture"]["format"], "LctMat");
    assert!(j["predicted_error"].is_null());
    assert!(
        j["predicted_error_reason"]
            .as_str()
            .unwrap()
            .contains("reference"),
        "{j}"
    );
    // deltaT is unambiguous (seconds): no default bin width is used.
    assert!(
        !j["warnings"].to_string().contains("4 ps"),
        "{}",
        j["warnings"]
    );
    let e = rel(&volume(&out), &core_volume(&c, PairMethod::Direct));
    assert!(e < 1e-5, "MAT CLI vs core direct: {e:e}");
}

#[test]
fn a_paired_capture_refuses_what_it_cannot_take() {
    let dir = TempDir::new("pairs-bad");
    let input = dir.path("pairs.npy");
    // One laser spot per sensor point (a paired scan): no laser scans.
    let mut c = exhaustive();
    let lasers: Vec<[f64; 3]> = c
        .sensors()
        .iter()
        .map(|s| [s[0] + 0.1, s[1], 0.0])
        .collect();
    c = PairedCapture::new(
        c.data().to_owned(),
        lasers,
        c.sensors().to_vec(),
        c.t0_m(),
        c.bin_m(),
    )
    .unwrap();
    write_npy_pairs(&c, &input);
    let (out, json_path) = (dir.path("vol.npy"), dir.path("r.json"));
    for (extra, want) in [
        (
            &["--pairs", "laser-scans"][..],
            "one regular grid per laser spot",
        ),
        (&["--backend", "gpu"][..], "reconstructed on the CPU"),
        (&["--method", "non-confocal"][..], "--pairs laser-scans"),
        (&["--unsnake", "x"][..], "take gridded captures"),
        (&["--trim-bins", "100000"][..], "invalid --trim-bins"),
    ] {
        let o = reconstruct(&input, &out, &json_path, extra);
        assert!(!o.status.success(), "{extra:?} succeeded");
        assert!(stderr(&o).contains(want), "{extra:?}: {}", stderr(&o));
        assert!(!out.exists(), "{extra:?} wrote the volume");
    }
    // --lasers without --positions: a usage error.
    let o = reconstruct(&input, &out, &json_path, &["--lasers", "laser"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--positions"), "{}", stderr(&o));
    // A sidecar whose pair count differs from the counts' rows.
    let bad = dir.path("bad.npy");
    let counts = Array2::<f64>::zeros((5, NT));
    npy::write_f64(&bad, &counts.view().into_dyn()).unwrap();
    std::fs::write(
        bad.with_extension("json"),
        r#"{"time": {"unit": "m", "bin": 0.005},
            "pairs": {"laser_positions_m": [[0, 0, 0]], "sensor_positions_m": [[0, 0, 0]]}}"#,
    )
    .unwrap();
    let o = reconstruct(&bad, &out, &json_path, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("(P, nt)"), "{}", stderr(&o));
}

#[test]
fn an_npy_flattened_scan_without_laser_positions_is_confocal_with_absent_points() {
    let dir = TempDir::new("pairs-flat");
    let wall = Grid2::square(N, SPACING_M).unwrap();
    let t = simulate(
        &scene(),
        &wall,
        Acquisition::Confocal,
        &SimOptions::new(NT, BIN_M),
    )
    .unwrap();
    // Every wall point but five inner ones, as a list.
    let holes = [(2, 3), (4, 4), (5, 1), (3, 6), (6, 5)];
    let (mut sensors, mut rows) = (Vec::new(), Vec::new());
    let mut gridded = t.data().to_owned();
    for i in 0..N {
        for j in 0..N {
            if holes.contains(&(i, j)) {
                gridded.slice_mut(ndarray::s![i, j, ..]).fill(0.0);
                continue;
            }
            sensors.push([wall.x.coord(j), wall.y.coord(i), 0.0]);
            rows.push(t.data().slice(ndarray::s![i, j, ..]).mapv(f64::from));
        }
    }
    let p = sensors.len();
    let mut counts = Array2::<f64>::zeros((p, NT));
    for (k, r) in rows.iter().enumerate() {
        counts.row_mut(k).assign(r);
    }
    let input = dir.path("flat.npy");
    npy::write_f64(&input, &counts.view().into_dyn()).unwrap();
    let side = serde_json::json!({
        "time": {"unit": "m", "bin": BIN_M},
        "pairs": {"sensor_positions_m": sensors},
    });
    std::fs::write(input.with_extension("json"), side.to_string()).unwrap();
    let (out, json_path) = (dir.path("vol.npy"), dir.path("r.json"));
    assert_ok(&reconstruct(&input, &out, &json_path, &[]));
    let j = json(&json_path);
    assert_eq!(j["pairs_method"], "midpoint", "{j}");
    assert_eq!(j["capture"]["confocal"], true);
    let m = &j["midpoint"];
    assert_eq!(m["bound_total"], 0.0);
    assert!(
        (m["fill"].as_f64().unwrap() - 59.0 / 64.0).abs() < 1e-12,
        "{m}"
    );
    // The gridded capture with the holes as zeros, reconstructed as a gridded capture.
    let gridded = Transient::new(gridded, wall, 0.0, BIN_M, Acquisition::Confocal).unwrap();
    let want = nlos_core::transient::reconstruct::reconstruct_with(
        &gridded,
        &Pulse::new(0.06, 4.0).unwrap(),
        Depths::new(0.12, 0.24, 0.04),
        &nlos_core::transient::reconstruct::ReconOptions::default(),
        None,
    )
    .unwrap()
    .intensity
    .mapv(f64::from);
    let e = rel(&volume(&out), &want);
    assert!(e < 1e-6, "flattened NPY vs gridded with holes: {e:e}");
    // `info` says what the paths can do with it.
    let o = nlos(&["info", s(&input)]);
    assert_ok(&o);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        text.contains("59 measurements") && text.contains("(confocal)"),
        "{text}"
    );
    assert!(text.contains("midpoint grid: 8 x 8, fill 0.9219"), "{text}");
}
