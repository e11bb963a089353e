//! HDF5 captures (feature `hdf5`): h5py-made tal / Zaragoza fixtures
//! (`tests/data/gen_hdf5_fixtures.py`), write → read round trips of the tal writer, and
//! malformed files (made here by editing a written file with hdf5-metno).
#![cfg(feature = "hdf5")]

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use common::TempDir;
use hdf5_metno as h5;
use ndarray::{Array3, ArrayD, IxDyn};
use nlos_cli::io::capture::{
    self, CaptureError, CaptureFile, CaptureFormat, ReadOptions, TimeSource,
};
use nlos_cli::io::hdf5;
use nlos_core::math::rng::SplitMix64;
use nlos_core::transient::capture::Acquisition;
use nlos_core::{Grid1, Grid2, NlosError};

/// Fixture wall (gen_hdf5_fixtures.py): NX x NY points, NB signal bins.
const NX: usize = 4;
const NY: usize = 3;
const NB: usize = 8;
/// Fixture grid spacing (m): tal's `linspace(-p, p, 2n+1)[1::2]` with p = 0.4 / 0.3.
const FIX_SPACING: f64 = 0.2;
/// Positions pass through float32 in the files: a few float32 ulps of a coordinate of order 1.
const F32_POS_TOL: f64 = 4.0 * f32::EPSILON as f64;
/// Values computed from the same f64 expression on both sides.
const EXACT_REL: f64 = 1e-12;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// The fixtures' wall signal (see gen_hdf5_fixtures.py).
fn val(iy: usize, ix: usize, b: usize) -> f32 {
    if b < NB {
        (100 * iy + 10 * ix + b) as f32 + 0.5
    } else {
        0.0
    }
}

fn read(p: &Path) -> Result<CaptureFile, CaptureError> {
    capture::read_capture(p, &ReadOptions::default())
}

fn err(p: &Path) -> String {
    match read(p) {
        Ok(c) => panic!("{} was accepted: {:?}", p.display(), c.notes),
        Err(e) => e.to_string(),
    }
}

/// `|a − b| ≤ tol · max(|a|, |b|, 1)`: relative, absolute below 1.
fn close(a: f64, b: f64, tol: f64) -> bool {
    approx::relative_eq!(a, b, epsilon = tol, max_relative = tol)
}

/// Checks the fixture wall: 4 x 3 points, spacing 0.2 m, centred on 0, ascending.
fn check_fixture_wall(c: &CaptureFile) {
    assert_eq!(c.wall.shape(), (NY, NX));
    for g in [c.wall.x, c.wall.y] {
        assert!(close(g.spacing(), FIX_SPACING, F32_POS_TOL), "{g:?}");
        assert!(g.center().abs() <= F32_POS_TOL, "{g:?}");
    }
    let x_first = -(NX as f64 - 1.0) / 2.0 * FIX_SPACING;
    assert!(close(c.wall.x.coord(0), x_first, F32_POS_TOL));
}

/// Checks `data[iy, ix, b] == val(iy, ix, b)` exactly (the fixtures' values are exact in f32).
fn check_fixture_data(c: &CaptureFile, nt: usize) {
    assert_eq!(c.data.dim(), (NY, NX, nt));
    let mut checked = 0;
    for ((iy, ix, b), &v) in c.data.indexed_iter() {
        assert_eq!(v, val(iy, ix, b), "data[{iy}, {ix}, {b}]");
        checked += 1;
    }
    println!("{}: {checked} samples equal the fixture signal", c.format);
}

#[test]
fn tal_confocal_fixture() {
    let c = read(&fixture("tal_confocal.hdf5")).unwrap();
    assert_eq!(c.format, CaptureFormat::TalHdf5);
    assert_eq!(c.acquisition, Acquisition::Confocal);
    assert_eq!(c.time_source, TimeSource::File);
    check_fixture_wall(&c);
    check_fixture_data(&c, NB);
    assert!(close(c.t0_m, 0.1, EXACT_REL) && close(c.bin_m, 0.003, EXACT_REL));
    println!("notes: {:#?}", c.notes);
}

#[test]
fn tal_old_numbering_single_laser_transposed_descending_grid() {
    let c = read(&fixture("tal_single_old.hdf5")).unwrap();
    check_fixture_wall(&c);
    check_fixture_data(&c, NB);
    match c.acquisition {
        Acquisition::NonConfocal { laser } => {
            for (a, b) in laser.iter().zip([0.1, -0.05, 0.0]) {
                assert!(close(*a, b, F32_POS_TOL), "{laser:?}");
            }
        }
        a => panic!("expected single-laser, got {a:?}"),
    }
    assert_eq!(c.t0_m, 0.0);
    let notes = c.notes.join("\n");
    assert!(notes.contains("t_start absent or empty"), "{notes}");
    assert!(
        notes.contains("axis 1 = x") && notes.contains("descending"),
        "{notes}"
    );
}

#[test]
fn tal_first_and_last_bounces_are_removed() {
    let c = read(&fixture("tal_bounces.hdf5")).unwrap();
    check_fixture_wall(&c);
    // The fixture delays each response by round(d / bin); the reader moves it back.
    check_fixture_data(&c, 40);
    let notes = c.notes.join("\n");
    assert!(notes.contains("bounces removed"), "{notes}");
    println!("notes: {:#?}", c.notes);
}

#[test]
fn zaragoza_fixtures_both_axis_orders() {
    let a = read(&fixture("zaragoza_confocal.hdf5")).unwrap();
    let b = read(&fixture("zaragoza_reversed.hdf5")).unwrap();
    for c in [&a, &b] {
        assert_eq!(c.format, CaptureFormat::ZaragozaHdf5);
        assert_eq!(c.acquisition, Acquisition::Confocal);
        check_fixture_wall(c);
        // Colour / bounce weights are powers of two summing to 1: the sum is exact.
        check_fixture_data(c, 40);
        assert!(close(c.t0_m, 0.25, EXACT_REL) && close(c.bin_m, 0.05, EXACT_REL));
        let notes = c.notes.join("\n");
        assert!(notes.contains("summed 2 colour") && notes.contains("bounces removed"));
    }
    assert_eq!(a.data, b.data);
    println!("notes (normal order): {:#?}", a.notes);
}

#[test]
fn zaragoza_single_laser_7d() {
    let c = read(&fixture("zaragoza_single.hdf5")).unwrap();
    check_fixture_data(&c, 40);
    match c.acquisition {
        Acquisition::NonConfocal { laser } => {
            for (a, b) in laser.iter().zip([0.1, -0.07, 0.0]) {
                assert!(close(*a, b, F32_POS_TOL), "{laser:?}");
            }
        }
        a => panic!("expected single-laser, got {a:?}"),
    }
}

#[test]
fn tal_exhaustive_is_refused_by_name() {
    let e = err(&fixture("tal_exhaustive.hdf5"));
    assert!(
        e.contains("T_Lx_Ly_Sx_Sy") && e.contains("exhaustive"),
        "{e}"
    );
}

/// A deterministic pseudo-random capture (seeded [`SplitMix64`]) on a non-square, off-centre
/// grid: values in [0, 1000).
fn synthetic(acq: Acquisition, seed: u64) -> CaptureFile {
    let (ny, nx, nt) = (5, 7, 33);
    let mut rng = SplitMix64::new(seed);
    let data = Array3::from_shape_simple_fn((ny, nx, nt), || {
        (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * 1000.0
    });
    CaptureFile {
        data,
        wall: Grid2::new(
            Grid1::new(nx, 0.0125, 0.031).unwrap(),
            Grid1::new(ny, 0.02, -0.047).unwrap(),
        ),
        t0_m: 0.137,
        bin_m: 0.0021,
        time_source: TimeSource::File,
        acquisition: acq,
        format: CaptureFormat::NpyJson,
        notes: vec!["synthetic".into()],
    }
}

#[test]
fn write_read_round_trip() {
    let dir = TempDir::new("h5rt");
    for (i, acq) in [
        Acquisition::Confocal,
        Acquisition::NonConfocal {
            laser: [0.05, -0.02, 0.0],
        },
    ]
    .into_iter()
    .enumerate()
    {
        let c = synthetic(acq, 7 + i as u64);
        let p = dir.path(&format!("rt{i}.hdf5"));
        capture::write_capture(&p, &c, CaptureFormat::TalHdf5).unwrap();
        // For checking by hand with h5py / tal: NLOS_HDF5_KEEP=<folder> keeps the files.
        if let Some(keep) = std::env::var_os("NLOS_HDF5_KEEP") {
            fs::copy(&p, Path::new(&keep).join(format!("rt{i}.hdf5"))).unwrap();
        }
        let r = read(&p).unwrap();
        assert_eq!(r.format, CaptureFormat::TalHdf5);
        assert_eq!(r.data, c.data, "counts are float32 on both sides: exact");
        assert_eq!(r.t0_m, c.t0_m, "t_start is float64: exact");
        assert_eq!(r.bin_m, c.bin_m, "delta_t is float64: exact");
        let mut worst = 0.0f64;
        for (g, h) in [(r.wall.x, c.wall.x), (r.wall.y, c.wall.y)] {
            assert_eq!(g.len(), h.len());
            for j in 0..g.len() {
                worst = worst.max((g.coord(j) - h.coord(j)).abs());
            }
        }
        assert!(worst <= F32_POS_TOL, "wall coordinates off by {worst:e} m");
        match (r.acquisition, c.acquisition) {
            (Acquisition::Confocal, Acquisition::Confocal) => {}
            (Acquisition::NonConfocal { laser: a }, Acquisition::NonConfocal { laser: b }) => {
                for (x, y) in a.iter().zip(b) {
                    assert!((x - y).abs() <= F32_POS_TOL, "{a:?} vs {b:?}");
                }
            }
            (a, b) => panic!("acquisition {a:?} read back as {b:?}"),
        }
        println!(
            "round trip {}: {} samples exact, wall max error {worst:.2e} m",
            acq.name(),
            c.data.len()
        );
        let t = r.into_transient().unwrap();
        assert_eq!(t.data().dim(), (5, 7, 33));
    }
    let p = dir.path("x.mat");
    let e = capture::write_capture(
        &p,
        &synthetic(Acquisition::Confocal, 1),
        CaptureFormat::LctMat,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("writing LCT MAT"), "{e}");
}

#[test]
fn writer_refuses_bad_captures() {
    let dir = TempDir::new("h5bad");
    let p = dir.path("bad.hdf5");
    let mut c = synthetic(Acquisition::Confocal, 3);
    c.data[[1, 2, 3]] = f32::NAN;
    let e = hdf5::write_tal(&p, &c).unwrap_err();
    assert!(
        matches!(
            e,
            CaptureError::Core {
                source: NlosError::NonFinite { .. },
                ..
            }
        ),
        "{e}"
    );
    let mut c = synthetic(Acquisition::Confocal, 3);
    c.bin_m = 0.0;
    let e = hdf5::write_tal(&p, &c).unwrap_err().to_string();
    assert!(e.contains("bin width"), "{e}");
    let mut c = synthetic(Acquisition::Confocal, 3);
    c.wall = Grid2::square(4, 0.01).unwrap();
    let e = hdf5::write_tal(&p, &c).unwrap_err().to_string();
    assert!(e.contains("wall grid"), "{e}");
    assert!(!p.exists(), "no file is left behind");
    assert_eq!(
        fs::read_dir(&dir.0).unwrap().count(),
        0,
        "no temporary left behind"
    );
}

/// Writes a valid tal file and applies `edit` to it.
fn edited(dir: &TempDir, name: &str, edit: impl FnOnce(&h5::File)) -> PathBuf {
    let p = dir.path(name);
    hdf5::write_tal(&p, &synthetic(Acquisition::Confocal, 11)).unwrap();
    let f = h5::File::open_rw(&p).unwrap();
    edit(&f);
    f.close().unwrap();
    p
}

fn replace_f32(f: &h5::File, name: &str, a: &ArrayD<f32>) {
    f.unlink(name).unwrap();
    f.new_dataset_builder().with_data(a).create(name).unwrap();
}

fn grid(f: &h5::File) -> ArrayD<f32> {
    f.dataset("sensor_grid_xyz")
        .unwrap()
        .read_dyn::<f32>()
        .unwrap()
}

/// A malformed-file case: name, edit of a valid file, substrings the error must contain.
type Case = (
    &'static str,
    Box<dyn FnOnce(&h5::File)>,
    &'static [&'static str],
);

#[test]
fn malformed_tal_files_give_clear_errors() {
    let dir = TempDir::new("h5mal");
    let cases: Vec<Case> = vec![
        (
            "missing delta_t",
            Box::new(|f| f.unlink("delta_t").unwrap()),
            &["'delta_t' is missing"],
        ),
        (
            "missing laser grid",
            Box::new(|f| f.unlink("laser_grid_xyz").unwrap()),
            &["laser_grid_xyz", "missing", "confocal"],
        ),
        (
            "wrong grid shape",
            Box::new(|f| replace_f32(f, "sensor_grid_xyz", &ArrayD::zeros(IxDyn(&[3, 3, 3])))),
            &["sensor_grid_xyz", "expected [7, 5, 3]"],
        ),
        (
            "wrong H rank",
            Box::new(|f| replace_f32(f, "H", &ArrayD::zeros(IxDyn(&[33, 35])))),
            &["T_Sx_Sy", "(T, Sx, Sy)"],
        ),
        (
            "NaN count",
            Box::new(|f| {
                let mut h = f.dataset("H").unwrap().read_dyn::<f32>().unwrap();
                h[[4, 2, 1]] = f32::NAN;
                replace_f32(f, "H", &h);
            }),
            &["non-finite", "capture counts", "[1, 2, 4]"],
        ),
        (
            "NaN position",
            Box::new(|f| {
                let mut g = grid(f);
                g[[3, 1, 0]] = f32::NAN;
                replace_f32(f, "sensor_grid_xyz", &g);
                replace_f32(f, "laser_grid_xyz", &g);
            }),
            &["sensor grid positions", "NaN"],
        ),
        (
            "irregular spacing",
            Box::new(|f| {
                let mut g = grid(f);
                for iy in 0..5 {
                    g[[3, iy, 0]] += 1e-3;
                }
                replace_f32(f, "sensor_grid_xyz", &g);
                replace_f32(f, "laser_grid_xyz", &g);
            }),
            &["tal HDF5", "spacing along x is not uniform", "point 3 of 7"],
        ),
        (
            "rotated grid",
            Box::new(|f| {
                let mut g = grid(f);
                for ix in 0..7 {
                    for iy in 0..5 {
                        g[[ix, iy, 1]] += 0.01 * ix as f32;
                    }
                }
                replace_f32(f, "sensor_grid_xyz", &g);
                replace_f32(f, "laser_grid_xyz", &g);
            }),
            &["not axis-aligned"],
        ),
        (
            "off the z = 0 plane",
            Box::new(|f| {
                let mut g = grid(f);
                g.slice_mut(ndarray::s![.., .., 2]).fill(0.1);
                replace_f32(f, "sensor_grid_xyz", &g);
                replace_f32(f, "laser_grid_xyz", &g);
            }),
            &["not in the wall plane z = 0"],
        ),
        (
            "paired non-confocal",
            Box::new(|f| {
                let mut g = grid(f);
                g[[0, 0, 0]] -= 0.05;
                replace_f32(f, "laser_grid_xyz", &g);
            }),
            &["paired"],
        ),
        (
            "unknown H_format number",
            Box::new(|f| {
                f.unlink("H_format").unwrap();
                f.new_dataset_builder()
                    .with_data(&[7i32][..])
                    .create("H_format")
                    .unwrap();
            }),
            &["H_format 7", "T_Sx_Sy"],
        ),
        (
            "H_format T_Si",
            Box::new(|f| {
                f.unlink("H_format").unwrap();
                f.new_dataset_builder()
                    .with_data(&[3i64][..])
                    .create("H_format")
                    .unwrap();
            }),
            &["H_format T_Si is not supported"],
        ),
        (
            "negative delta_t",
            Box::new(|f| {
                f.unlink("delta_t").unwrap();
                f.new_dataset::<f64>()
                    .shape(())
                    .create("delta_t")
                    .unwrap()
                    .write_scalar(&-0.1)
                    .unwrap();
            }),
            &["delta_t = -0.1", "> 0"],
        ),
        (
            "bounces without origins",
            Box::new(|f| {
                f.unlink("t_accounts_first_and_last_bounces").unwrap();
                f.new_dataset::<bool>()
                    .shape(())
                    .create("t_accounts_first_and_last_bounces")
                    .unwrap()
                    .write_scalar(&true)
                    .unwrap();
            }),
            &["sensor_xyz", "first and last bounces"],
        ),
        (
            "not a capture",
            Box::new(|f| f.unlink("H").unwrap()),
            &["neither 'H'", "not implemented", "NPY + JSON"],
        ),
    ];
    for (i, (what, edit, needles)) in cases.into_iter().enumerate() {
        let p = edited(&dir, &format!("m{i}.hdf5"), edit);
        let e = err(&p);
        for n in needles {
            assert!(e.contains(n), "{what}: '{n}' not in: {e}");
        }
        println!("{what}: {e}");
    }
}

#[test]
fn unknown_enum_member_and_truncated_file() {
    let dir = TempDir::new("h5enum");
    // An H_format enum with a member name tal never had (fixture made with h5py).
    let e = err(&fixture("tal_unknown_enum.hdf5"));
    assert!(
        e.contains("T_Sx_Sy_Sz = 5") && e.contains("known: [UNKNOWN, T_Sx_Sy"),
        "{e}"
    );
    println!("unknown enum member: {e}");

    let q = dir.path("trunc.hdf5");
    let bytes = fs::read(fixture("tal_confocal.hdf5")).unwrap();
    fs::write(&q, &bytes[..bytes.len() / 2]).unwrap();
    let e = err(&q);
    assert!(e.contains("HDF5"), "{e}");
    println!("truncated: {e}");
}

#[test]
fn zaragoza_malformed() {
    let dir = TempDir::new("h5zar");
    let p = dir.path("z.hdf5");
    fs::copy(fixture("zaragoza_confocal.hdf5"), &p).unwrap();
    {
        let f = h5::File::open_rw(&p).unwrap();
        f.unlink("cameraPosition").unwrap();
    }
    let e = err(&p);
    assert!(e.contains("cameraPosition") && e.contains("bounces"), "{e}");

    fs::copy(fixture("zaragoza_confocal.hdf5"), &p).unwrap();
    {
        let f = h5::File::open_rw(&p).unwrap();
        let pos = f
            .dataset("cameraGridPositions")
            .unwrap()
            .read_dyn::<f32>()
            .unwrap();
        let t = pos.t().as_standard_layout().into_owned();
        f.unlink("cameraGridPositions").unwrap();
        // (sx, sy, 3) does not match data (colors, t, bounces, sy, sx).
        f.new_dataset_builder()
            .with_data(&t)
            .create("cameraGridPositions")
            .unwrap();
    }
    let e = err(&p);
    assert!(
        e.contains("expected data (colors, t, bounces, s1, s0)"),
        "{e}"
    );

    fs::copy(fixture("zaragoza_confocal.hdf5"), &p).unwrap();
    {
        let f = h5::File::open_rw(&p).unwrap();
        f.unlink("t").unwrap();
        f.new_dataset::<i64>()
            .shape(())
            .create("t")
            .unwrap()
            .write_scalar(&41)
            .unwrap();
    }
    let e = err(&p);
    assert!(e.contains("'t' says 41 bins"), "{e}");
}

#[test]
fn size_limit_is_checked_before_reading() {
    let opts = ReadOptions {
        max_bytes: 300,
        ..ReadOptions::default()
    };
    for name in ["tal_confocal.hdf5", "zaragoza_confocal.hdf5"] {
        let e = capture::read_capture(&fixture(name), &opts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("300"), "{name}: {e}");
    }
}
