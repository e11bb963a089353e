//! `nlos reconstruct` and `nlos info` on captures as other labs ship them (issue 13): a MAT
//! file with another variable name, no `width`, an ambiguous `timeRes` and unused metadata,
//! read with flags only, gives the same volume as the same counts in the native NPY layout;
//! `--flip-x` / `--transpose` move the volume as they say; every bad flag is a clear error.

mod common;

use std::path::{Path, PathBuf};

use common::mat_writer::MatWriter;
use common::*;
use ndarray::Array3;
use nlos_cli::io::capture::{self, CaptureFile, CaptureFormat, TimeSource};
use nlos_core::transient::capture::{
    Acquisition, Scatterer, SimOptions, SimScene, Transient, simulate,
};
use nlos_core::{Grid1, Grid2};

/// 12 × 12 wall points 2 cm apart, 384 bins of 5 mm of optical path.
const N: usize = 12;
const SPACING_M: f64 = 0.02;
const NT: usize = 384;
const BIN_M: f64 = 0.005;

fn capture() -> Transient {
    let wall = Grid2::new(
        Grid1::centered(N, SPACING_M).unwrap(),
        Grid1::centered(N, SPACING_M).unwrap(),
    );
    let scene = SimScene {
        points: vec![Scatterer {
            position: [0.04, -0.02, 0.3],
            albedo: 1.0,
        }],
        planes: vec![],
    };
    simulate(
        &scene,
        &wall,
        Acquisition::Confocal,
        &SimOptions::new(NT, BIN_M),
    )
    .unwrap()
}

/// The capture in the native layout (NPY + JSON sidecar).
fn write_native(t: &Transient, path: &Path) {
    capture::write_npy_capture(
        path,
        &CaptureFile {
            data: t.data().to_owned(),
            wall: *t.grid(),
            t0_m: 0.0,
            bin_m: BIN_M,
            time_source: TimeSource::File,
            acquisition: Acquisition::Confocal,
            format: CaptureFormat::NpyJson,
            notes: vec![],
        },
    )
    .unwrap();
}

/// The same counts as a lab's MAT file: variable `sig` of MATLAB size (x, y, t) in the LCT
/// orientation (`data[iy, ix, b] = sig(N-ix, N-iy, b+1)`), the bin width as `timeRes` in
/// picoseconds, no `width`, and a `camera_pos` that is not used.
fn write_lab_mat(t: &Transient, path: &Path) {
    let mut w = MatWriter::new(false);
    w.double("sig", &[N, N, NT], &lab_sig(t));
    let ps = BIN_M / nlos_core::transient::capture::C_M_PER_S * 1e12;
    w.double("timeRes", &[1, 1], &[ps]);
    w.double("camera_pos", &[1, 3], &[0.0, 0.0, -1.0]);
    w.write(path);
}

/// The counts as the MATLAB array `sig` of size (x, y, t), column-major, in the LCT orientation
/// (`data[iy, ix, b] = sig(N-ix, N-iy, b+1)`).
fn lab_sig(t: &Transient) -> Vec<f64> {
    let d = t.data();
    let mut vals = Vec::with_capacity(N * N * NT);
    for b in 0..NT {
        for j in 0..N {
            for i in 0..N {
                vals.push(f64::from(d[[N - 1 - j, N - 1 - i, b]]));
            }
        }
    }
    vals
}

/// A per-point array `f(iy, ix)` as the MATLAB array of size (N, N), column-major, in the counts'
/// LCT orientation (`A(N-ix, N-iy)` is point `[iy, ix]`).
fn lab_2d(f: impl Fn(usize, usize) -> f64) -> Vec<f64> {
    let mut a = vec![0.0; N * N];
    for iy in 0..N {
        for ix in 0..N {
            a[(N - 1 - ix) + (N - 1 - iy) * N] = f(iy, ix);
        }
    }
    a
}

/// Flags that read the lab MAT file with the native geometry and bin width exactly (timeRes in
/// ps comes back an ulp off, which moves this small fast-path volume by 2.8e-4).
const LAB_EXACT: [&str; 7] = [
    "-q",
    "--spacing",
    "0.02",
    "--bin-width",
    "0.005",
    "--unit",
    "m",
];

fn reconstruct(input: &Path, out: &Path, js: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "reconstruct",
        s(input),
        "-o",
        s(out),
        "--json",
        s(js),
        "--wavelength",
        "0.06",
        "--depths",
        "0.2:0.4:0.02",
    ];
    args.extend_from_slice(extra);
    nlos(&args)
}

fn volume(path: &Path) -> Array3<f64> {
    let (a, _) = npy::read_complex(path).unwrap();
    let sh = a.shape().to_vec();
    Array3::from_shape_vec((sh[0], sh[1], sh[2]), a.iter().map(|c| c.re).collect()).unwrap()
}

struct Files {
    _t: TempDir,
    native: PathBuf,
    lab: PathBuf,
    dir: PathBuf,
}

fn files(name: &str) -> Files {
    let t = TempDir::new(name);
    let c = capture();
    let native = t.path("native.npy");
    let lab = t.path("lab.mat");
    write_native(&c, &native);
    write_lab_mat(&c, &lab);
    let dir = t.0.clone();
    Files {
        _t: t,
        native,
        lab,
        dir,
    }
}

#[test]
fn lab_mat_read_with_flags_gives_the_native_volume() {
    let f = files("lab-recon");
    let (vn, vl) = (f.dir.join("vn.npy"), f.dir.join("vl.npy"));
    let (jn, jl) = (f.dir.join("n.json"), f.dir.join("l.json"));
    // Without the geometry: a clear error naming the flags (exit 2).
    let o = reconstruct(&f.lab, &vl, &jl, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--wall-size"), "{}", stderr(&o));
    let size = ((N - 1) as f64 * SPACING_M).to_string();
    let o = reconstruct(&f.lab, &vl, &jl, &["--var", "sig", "--wall-size", &size]);
    assert_ok(&o);
    // The assumed unit and the unused position are warned about, on the terminal and in the
    // JSON.
    let e = stderr(&o);
    assert!(e.contains("'timeRes'") && e.contains("picoseconds"), "{e}");
    assert!(e.contains("'camera_pos'"), "{e}");
    let r = json(&jl);
    let warnings = r["warnings"].to_string();
    assert!(warnings.contains("camera_pos"), "{warnings}");
    // The bin width came back through picoseconds: 5 mm to within an ulp.
    let bin = r["capture"]["bin_m"].as_f64().unwrap();
    assert!((bin - BIN_M).abs() <= 2.0 * f64::EPSILON * BIN_M, "{bin}");
    // The same counts, geometry and bin width: the same volume, bit for bit (the native
    // capture given that bin width: one ulp of it moves this small fast-path volume by 2.8e-4,
    // measured, within the path's predicted 0.32).
    let bin_flag = bin.to_string();
    assert_ok(&reconstruct(
        &f.native,
        &vn,
        &jn,
        &["--bin-width", &bin_flag, "--unit", "m", "-q"],
    ));
    let (a, b) = (volume(&vn), volume(&vl));
    assert_eq!(a.dim(), b.dim());
    assert_eq!(a, b, "lab MAT vs native NPY");
    // --spacing says the same as --wall-size.
    let vs = f.dir.join("vs.npy");
    let spacing = SPACING_M.to_string();
    assert_ok(&reconstruct(
        &f.lab,
        &vs,
        &jl,
        &["--spacing", &spacing, "-q"],
    ));
    assert_eq!(volume(&vs), a, "--spacing vs --wall-size");
}

#[test]
fn flip_and_transpose_move_the_volume() {
    let f = files("lab-flip");
    let (v0, v1) = (f.dir.join("v0.npy"), f.dir.join("v1.npy"));
    let js = f.dir.join("r.json");
    assert_ok(&reconstruct(&f.native, &v0, &js, &["-q"]));
    let a = volume(&v0);
    let (nz, ny, nx) = a.dim();
    for (flags, map) in [
        (
            &["--flip-x"][..],
            Box::new(|z: usize, y: usize, x: usize| (z, y, nx - 1 - x))
                as Box<dyn Fn(usize, usize, usize) -> (usize, usize, usize)>,
        ),
        (&["--flip-y"][..], Box::new(|z, y, x| (z, ny - 1 - y, x))),
        (&["--transpose"][..], Box::new(|z, y, x| (z, x, y))),
    ] {
        let mut args = flags.to_vec();
        args.push("-q");
        assert_ok(&reconstruct(&f.native, &v1, &js, &args));
        let b = volume(&v1);
        assert_eq!(b.dim(), (nz, nx, ny), "{flags:?}");
        let peak = a.iter().fold(0.0f64, |m, &v| m.max(v));
        let mut worst = 0.0f64;
        for ((z, y, x), &v) in b.indexed_iter() {
            let (zz, yy, xx) = map(z, y, x);
            worst = worst.max((v - a[[zz, yy, xx]]).abs() / peak);
        }
        println!("{flags:?}: largest difference from the moved volume {worst:.2e} of the peak");
        assert!(worst < 1e-5, "{flags:?}: {worst}");
        let r = json(&js);
        assert!(
            r["capture"]["notes"].to_string().contains("orientation:"),
            "{flags:?}: {}",
            r["capture"]
        );
        assert!(
            r["capture"].to_string().contains("orientation")
                || r.to_string().contains("--flip")
                || r.to_string().contains("--transpose"),
            "{flags:?}"
        );
    }
}

#[test]
fn bad_capture_flags_are_clear_errors() {
    let f = files("lab-bad");
    let (v, js) = (f.dir.join("v.npy"), f.dir.join("r.json"));
    for (args, needle) in [
        (&["--var", "sig"][..], "MAT files only"),
        (
            &["--spacing", "0"][..],
            "--spacing 0 m: must be finite and > 0",
        ),
        (&["--wall-size", "nan"][..], "must be finite and > 0"),
        (&["--var", " "][..], "invalid --var"),
    ] {
        let o = reconstruct(&f.native, &v, &js, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"));
    }
    // Two geometry flags: a usage error.
    let o = reconstruct(&f.lab, &v, &js, &["--wall-size", "0.2", "--width", "0.1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
    // --var naming a missing variable lists what is there.
    let o = reconstruct(&f.lab, &v, &js, &["--var", "nope", "--spacing", "0.02"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("sig [12, 12, 384]"), "{}", stderr(&o));
}

#[test]
fn info_shows_the_warnings_and_the_flags_geometry() {
    let f = files("lab-info");
    let o = nlos(&["info", s(&f.lab), "--width", "0.11"]);
    assert_ok(&o);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        text.contains("warning: the file has 'camera_pos'"),
        "{text}"
    );
    assert!(text.contains("picoseconds"), "{text}");
    assert!(text.contains("spacing 0.020000 x 0.020000 m"), "{text}");
}

/// The native capture's counts, changed by `f`, written as NPY + sidecar at `path`.
fn write_changed(path: &Path, f: impl Fn(&mut Array3<f32>)) -> Array3<f32> {
    let c = capture();
    let mut d = c.data().to_owned();
    f(&mut d);
    let t = Transient::new(d.clone(), *c.grid(), 0.0, BIN_M, Acquisition::Confocal).unwrap();
    write_native(&t, path);
    d
}

#[test]
fn snake_order_and_time_zero_are_undone() {
    let f = files("lab-pre");
    let js = f.dir.join("r.json");
    let (v0, v1) = (f.dir.join("v0.npy"), f.dir.join("v1.npy"));
    assert_ok(&reconstruct(
        &f.native,
        &v0,
        &js,
        &["-q", "--trim-bins", "1"],
    ));
    let want = volume(&v0);
    // A snake scan along x: every odd row recorded right to left.
    let snaked = f.dir.join("snaked.npy");
    write_changed(&snaked, |d| {
        for i in (1..N).step_by(2) {
            let row = d.slice(ndarray::s![i, ..;-1, ..]).to_owned();
            d.slice_mut(ndarray::s![i, .., ..]).assign(&row);
        }
    });
    assert_ok(&reconstruct(
        &snaked,
        &v1,
        &js,
        &["-q", "--trim-bins", "1", "--unsnake", "x"],
    ));
    assert_eq!(volume(&v1), want, "--unsnake x");
    let r = json(&js);
    assert!(
        r["preprocessing"][0].as_str().unwrap().contains("snake"),
        "{}",
        r["preprocessing"]
    );
    // Each wall point delayed by its own 3..25 bins behind a direct bounce far above the rest:
    // --t0-from-peak moves each bounce to bin 0, --trim-bins 1 removes it.
    let raw = f.dir.join("raw.npy");
    write_changed(&raw, |d| {
        for i in 0..N {
            for j in 0..N {
                let delay = 3 + (7 * i + 5 * j) % 23;
                let h = d.slice(ndarray::s![i, j, ..NT - delay]).to_owned();
                d.slice_mut(ndarray::s![i, j, delay..]).assign(&h);
                d.slice_mut(ndarray::s![i, j, ..delay]).fill(0.0);
                d[[i, j, delay]] = 1e6;
            }
        }
    });
    assert_ok(&reconstruct(
        &raw,
        &v1,
        &js,
        &["-q", "--trim-bins", "1", "--t0-from-peak"],
    ));
    assert_eq!(volume(&v1), want, "--t0-from-peak");
    let steps = json(&js)["preprocessing"].to_string();
    assert!(steps.contains("bins 3..25 moved to bin 0"), "{steps}");
}

#[test]
fn preprocess_writes_the_cleaned_capture() {
    let f = files("lab-prep");
    let out = f.dir.join("clean.npy");
    let js = f.dir.join("p.json");
    let o = nlos(&[
        "preprocess",
        s(&f.lab),
        "--spacing",
        "0.02",
        "--time-window",
        "10:210",
        "--bin-time",
        "2",
        "--bin-space",
        "2",
        "-o",
        s(&out),
        "--json",
        s(&js),
    ]);
    assert_ok(&o);
    let r = json(&js);
    assert_eq!(r["shape_in"].to_string(), "[12,12,384]");
    assert_eq!(r["shape_out"].to_string(), "[6,6,100]");
    let steps = r["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 3, "{steps:?}");
    // The written capture reads back as what the steps say, and equals the core's binning of
    // the window.
    let c = capture::read_capture(&out, &Default::default()).unwrap();
    assert_eq!(c.data.dim(), (6, 6, 100));
    assert!((c.bin_m - 2.0 * BIN_M).abs() < 1e-12 * BIN_M);
    assert!((c.t0_m - (10.5 * BIN_M)).abs() < 1e-12, "{}", c.t0_m);
    assert!((c.wall.x.spacing() - 2.0 * SPACING_M).abs() < 1e-12);
    let t = capture();
    let win = Transient::new(
        t.data().slice(ndarray::s![.., .., 10..210]).to_owned(),
        *t.grid(),
        10.0 * BIN_M,
        BIN_M,
        Acquisition::Confocal,
    )
    .unwrap();
    let want = win.bin_time(2).unwrap().bin_space(2).unwrap();
    let got = c.data.mapv(f64::from);
    let want = want.data().mapv(f64::from);
    let err = nlos_core::metrics::rel_l2(got.iter().copied(), want.iter().copied());
    assert!(err < 1e-7, "{err}");
    // Bad steps: clear errors, nothing written.
    for (args, needle) in [
        (&["--time-window", "5:3"][..], "invalid --time-window '5:3'"),
        (
            &["--time-window", "300:400"][..],
            "start < end <= the number of time bins",
        ),
        (&[][..], "nothing to do"),
    ] {
        let bad = f.dir.join("bad.npy");
        let mut a = vec!["preprocess", s(&f.native), "-o", s(&bad)];
        a.extend_from_slice(args);
        let o = nlos(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!bad.exists(), "{args:?}");
    }
}

/// The grid points the flattened-scan tests leave out (a fifth, a fixed pattern).
fn is_hole(i: usize, j: usize) -> bool {
    (3 * i + 7 * j).is_multiple_of(5)
}

/// The native capture with the holes' counts zeroed: what a flattened scan should read as.
fn write_holes(dir: &Path) -> PathBuf {
    let holes = dir.join("holes.npy");
    write_changed(&holes, |d| {
        for i in 0..N {
            for j in 0..N {
                if is_hole(i, j) {
                    d.slice_mut(ndarray::s![i, j, ..]).fill(0.0);
                }
            }
        }
    });
    holes
}

#[test]
fn flattened_scan_with_positions_reads_as_its_grid_with_absent_points() {
    let f = files("lab-flat");
    let c = capture();
    let d = c.data();
    let xs = c.grid().x.coords();
    let ys = c.grid().y.coords();
    // Every grid point but a fifth of them (a deterministic pattern), in a shuffled order.
    let mut kept: Vec<(usize, usize)> = (0..N)
        .flat_map(|i| (0..N).map(move |j| (i, j)))
        .filter(|&(i, j)| !is_hole(i, j))
        .collect();
    kept.sort_by_key(|&(i, j)| (j * 31 + i * 17) % 101);
    let p = kept.len();
    // MATLAB column-major: counts (P, nt) and positions (P, 3) with z = 0.
    let mut counts = vec![0.0; p * NT];
    let mut pos = vec![0.0; p * 3];
    for (k, &(i, j)) in kept.iter().enumerate() {
        for b in 0..NT {
            counts[b * p + k] = f64::from(d[[i, j, b]]);
        }
        pos[k] = xs[j];
        pos[p + k] = ys[i];
    }
    let flat = f.dir.join("flat.mat");
    let mut w = MatWriter::new(false);
    w.double("transient", &[p, NT], &counts);
    w.double("lighting", &[p, 3], &pos);
    w.double("bin_m", &[1, 1], &[BIN_M]);
    w.write(&flat);
    // The same counts on the grid, absent points zero, in the native layout.
    let holes = write_holes(&f.dir);
    let js = f.dir.join("r.json");
    let (v0, v1) = (f.dir.join("v0.npy"), f.dir.join("v1.npy"));
    // The grid spacing comes back from the positions to within ulps of the native one; the
    // exact path is the same to the bit for that, while the fast path's output moves by ~3e-4
    // for one ulp of bin width or three of spacing (measured; cause not yet found), so the
    // exact path is compared.
    assert_ok(&reconstruct(&holes, &v0, &js, &["-q", "--method", "exact"]));
    let o = reconstruct(
        &flat,
        &v1,
        &js,
        &["--positions", "lighting", "--method", "exact"],
    );
    assert_ok(&o);
    let r = json(&js);
    let dx = r["capture"]["wall_dx_m"].as_f64().unwrap();
    assert!(
        (dx - SPACING_M).abs() <= 4.0 * f64::EPSILON * SPACING_M,
        "{dx}"
    );
    assert_eq!(volume(&v1), volume(&v0), "flattened vs gridded");
    let e = stderr(&o);
    let fill = p as f64 / (N * N) as f64;
    assert!(e.contains(&format!("fill fraction {fill:.4}")), "{e}");
    assert!(json(&js)["warnings"].to_string().contains("fill fraction"));
    // Positions off the grid, repeated, or of the wrong shape: clear errors.
    let bad = f.dir.join("bad.mat");
    for (name, edit) in [
        (
            "off-grid",
            Box::new(|pos: &mut Vec<f64>, _p: usize| pos[0] += 0.3 * SPACING_M)
                as Box<dyn Fn(&mut Vec<f64>, usize)>,
        ),
        (
            "repeated",
            Box::new(|pos: &mut Vec<f64>, p: usize| {
                pos[1] = pos[0];
                pos[p + 1] = pos[p];
            }),
        ),
    ] {
        let mut q = pos.clone();
        edit(&mut q, p);
        let mut w = MatWriter::new(false);
        w.double("transient", &[p, NT], &counts);
        w.double("lighting", &[p, 3], &q);
        w.write(&bad);
        let o = reconstruct(&bad, &v1, &js, &["--positions", "lighting"]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains("not on a regular grid") || e.contains("share the position"),
            "{name}: {e}"
        );
    }
    let o = reconstruct(&flat, &v1, &js, &["--positions", "transient"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("expected (P, 2) or (P, 3)"),
        "{}",
        stderr(&o)
    );
    let o = reconstruct(&f.native, &v1, &js, &["--positions", "x"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("MAT files only"), "{}", stderr(&o));
}

#[test]
fn indexed_scan_reads_as_its_grid() {
    let f = files("lab-idx");
    let c = capture();
    let d = c.data();
    // Every grid point but a fifth (the same pattern as the positions test), as 1-based linear
    // indices into the (N1, N2) = (N, N) MATLAB array the LCT orientation reads:
    // data[iy, ix] = A(N - ix, N - iy), so A's (i1, i2) = (N-1-ix, N-1-iy), index i1 + N i2 + 1.
    let kept: Vec<(usize, usize)> = (0..N)
        .flat_map(|i| (0..N).map(move |j| (i, j)))
        .filter(|&(i, j)| !is_hole(i, j))
        .rev()
        .collect();
    let p = kept.len();
    let mut counts = vec![0.0; p * NT];
    let mut idx = Vec::with_capacity(p);
    for (k, &(iy, ix)) in kept.iter().enumerate() {
        for b in 0..NT {
            counts[b * p + k] = f64::from(d[[iy, ix, b]]);
        }
        idx.push(((N - 1 - ix) + N * (N - 1 - iy) + 1) as f64);
    }
    let mat = f.dir.join("idx.mat");
    let mut w = MatWriter::new(false);
    w.double("sub_Sig", &[p, NT], &counts);
    w.double("C_i", &[p, 1], &idx);
    w.double("width", &[1, 1], &[0.5 * (N - 1) as f64 * SPACING_M]);
    w.double("bin_m", &[1, 1], &[BIN_M]);
    w.write(&mat);
    let holes = write_holes(&f.dir);
    let js = f.dir.join("r.json");
    let (v0, v1) = (f.dir.join("v0.npy"), f.dir.join("v1.npy"));
    assert_ok(&reconstruct(&holes, &v0, &js, &["-q", "--method", "exact"]));
    let grid = format!("{N}x{N}");
    let o = reconstruct(
        &mat,
        &v1,
        &js,
        &["--indices", "C_i", "--grid", &grid, "--method", "exact"],
    );
    assert_ok(&o);
    assert!(stderr(&o).contains("fill fraction"), "{}", stderr(&o));
    let (a, b) = (volume(&v1), volume(&v0));
    let err = nlos_core::metrics::rel_l2(a.iter().copied(), b.iter().copied());
    println!("indexed vs gridded: rel L2 {err:.3e}");
    assert!(err <= 1e-12, "{err}");
    // Bad indices and flags: clear errors.
    for (args, needle) in [
        (&["--indices", "C_i"][..], "--grid"),
        (
            &["--indices", "C_i", "--grid", "12"][..],
            "invalid --grid '12'",
        ),
        (
            &["--indices", "C_i", "--grid", "5x5"][..],
            "indices are whole numbers 1..=25",
        ),
        (
            &["--indices", "nope", "--grid", "12x12"][..],
            "--indices nope",
        ),
        (
            &["--indices", "C_i", "--grid", "12x12", "--positions", "C_i"][..],
            "cannot be used with",
        ),
    ] {
        let o = reconstruct(&mat, &v1, &js, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
}

/// Per-point delay (bins) of the calibration tests, at data index `[iy, ix]`.
fn delay(iy: usize, ix: usize) -> usize {
    2 + (5 * iy + 3 * ix) % 17
}

/// Counts `d` with each wall point delayed by [`delay`] bins.
fn delayed(d: &mut Array3<f32>) {
    for i in 0..N {
        for j in 0..N {
            let k = delay(i, j);
            let h = d.slice(ndarray::s![i, j, ..NT - k]).to_owned();
            d.slice_mut(ndarray::s![i, j, k..]).assign(&h);
            d.slice_mut(ndarray::s![i, j, ..k]).fill(0.0);
        }
    }
}

#[test]
fn time_zero_calibration_from_a_mat_variable_or_an_npy_undoes_the_delays() {
    let f = files("lab-t0cal");
    let js = f.dir.join("r.json");
    let (v0, v1) = (f.dir.join("v0.npy"), f.dir.join("v1.npy"));
    assert_ok(&reconstruct(&f.native, &v0, &js, &["-q"]));
    let want = volume(&v0);

    // A lab MAT file: the delayed counts and a calibration variable `t0cal` of MATLAB size
    // (N, N) in picoseconds, in the counts' orientation (A(N-ix, N-iy) is point [iy, ix]).
    let c = capture();
    let mut d = c.data().to_owned();
    delayed(&mut d);
    let t = Transient::new(d, *c.grid(), 0.0, BIN_M, Acquisition::Confocal).unwrap();
    let mat = f.dir.join("delayed.mat");
    write_lab_mat(&t, &mat);
    let bin_ps = BIN_M / nlos_core::transient::capture::C_M_PER_S * 1e12;
    let cal = lab_2d(|iy, ix| delay(iy, ix) as f64 * bin_ps);
    let mut w = MatWriter::new(false);
    w.double("sig", &[N, N, NT], &lab_sig(&t));
    w.double("timeRes", &[1, 1], &[bin_ps]);
    w.double("t0cal", &[N, N], &cal);
    w.write(&mat);
    assert_ok(&reconstruct(
        &mat,
        &v1,
        &js,
        &[&LAB_EXACT[..], &["--t0-shifts", "t0cal", "--t0-unit", "ps"]].concat(),
    ));
    assert_eq!(volume(&v1), want, "--t0-shifts t0cal");
    let steps = json(&js)["preprocessing"].to_string();
    assert!(steps.contains("2..18 bins earlier"), "{steps}");
    assert!(steps.contains("at most 0.000 bins off"), "{steps}");

    // The same from an NPY calibration (ny, nx) in bins, on an NPY capture.
    let raw = f.dir.join("raw.npy");
    write_changed(&raw, delayed);
    let cal_npy = f.dir.join("cal.npy");
    let cal = ndarray::Array2::from_shape_fn((N, N), |(i, j)| delay(i, j) as f64);
    npy::write_f64(&cal_npy, &cal.view().into_dyn()).unwrap();
    assert_ok(&reconstruct(
        &raw,
        &v1,
        &js,
        &["-q", "--t0-shifts", s(&cal_npy)],
    ));
    assert_eq!(volume(&v1), want, "--t0-shifts cal.npy");

    // Refusals: a variable name on an NPY capture, a wrong shape, a shift beyond the axis,
    // --t0-unit alone, and both alignments at once.
    let bad = f.dir.join("bad.npy");
    npy::write_f64(&bad, &cal.slice(ndarray::s![..3, ..]).into_dyn()).unwrap();
    let far = f.dir.join("far.npy");
    npy::write_f64(&far, &cal.mapv(|_| NT as f64).view().into_dyn()).unwrap();
    for (extra, want_msg) in [
        (vec!["--t0-shifts", "t0cal"], "gridded MAT capture"),
        (
            vec!["--t0-shifts", s(&bad)],
            "bad.npy: shape mismatch for per-point array",
        ),
        (vec!["--t0-shifts", s(&far)], "shorter than the time axis"),
        (vec!["--t0-unit", "ps"], "--t0-shifts"),
        (
            vec!["--t0-shifts", s(&cal_npy), "--t0-from-peak"],
            "cannot be used with",
        ),
    ] {
        let o = reconstruct(&raw, &f.dir.join("never.npy"), &js, &extra);
        assert!(!o.status.success(), "{extra:?}");
        assert!(stderr(&o).contains(want_msg), "{extra:?}: {}", stderr(&o));
    }
}

#[test]
fn a_mask_marks_points_absent_and_reports_the_fill() {
    let f = files("lab-mask");
    let js = f.dir.join("r.json");
    let (v0, v1) = (f.dir.join("v0.npy"), f.dir.join("v1.npy"));
    let absent = |i: usize, j: usize| (3 * i + 7 * j).is_multiple_of(11);
    let zeroed = f.dir.join("zeroed.npy");
    write_changed(&zeroed, |d| {
        for i in 0..N {
            for j in 0..N {
                if absent(i, j) {
                    d.slice_mut(ndarray::s![i, j, ..]).fill(0.0);
                }
            }
        }
    });
    assert_ok(&reconstruct(&zeroed, &v0, &js, &["-q"]));
    let want = volume(&v0);
    let n_absent = (0..N * N).filter(|k| absent(k / N, k % N)).count();
    // An NPY mask in the capture's orientation (0 = absent).
    let mask = f.dir.join("mask.npy");
    let m = ndarray::Array2::from_shape_fn((N, N), |(i, j)| if absent(i, j) { 0.0 } else { 1.0 });
    npy::write_f64(&mask, &m.view().into_dyn()).unwrap();
    let o = reconstruct(&f.native, &v1, &js, &["--mask", s(&mask)]);
    assert_ok(&o);
    assert_eq!(volume(&v1), want, "--mask mask.npy");
    let r = json(&js);
    let said = format!("{n_absent} of {} wall points absent", N * N);
    assert!(
        r["preprocessing"].to_string().contains(&said),
        "{}",
        r["preprocessing"]
    );
    assert!(
        r["warnings"].to_string().contains(&said),
        "{}",
        r["warnings"]
    );
    assert!(stderr(&o).contains(&said), "{}", stderr(&o));
    // The same mask as a variable of the lab's MAT file (MATLAB (N, N), the counts'
    // orientation: A(N-ix, N-iy) is point [iy, ix]).
    let mat = f.dir.join("masked.mat");
    let vals = lab_sig(&capture());
    let mv = lab_2d(|iy, ix| m[[iy, ix]]);
    let mut w = MatWriter::new(false);
    w.double("sig", &[N, N, NT], &vals);
    w.double("good", &[N, N], &mv);
    w.write(&mat);
    assert_ok(&reconstruct(
        &mat,
        &v1,
        &js,
        &[&LAB_EXACT[..], &["--mask", "good"]].concat(),
    ));
    assert_eq!(volume(&v1), want, "--mask good (MAT variable)");
    // A mask that keeps nothing is refused.
    let none = f.dir.join("none.npy");
    npy::write_f64(&none, &m.mapv(|_| 0.0).view().into_dyn()).unwrap();
    let o = reconstruct(
        &f.native,
        &f.dir.join("never.npy"),
        &js,
        &["--mask", s(&none)],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no wall point kept"), "{}", stderr(&o));
}
