//! tal HDF5 captures with a laser point per measurement (feature `hdf5`):
//! `io::hdf5::read_tal_pairs` on exhaustive (`T_Lx_Ly_Sx_Sy`) and paired (`T_Sx_Sy` with a laser
//! grid of the sensor grid's shape) files written here with hdf5-metno from tal's format
//! description (`NLOSCaptureData`, h5py axis order), the h5py-made fixtures, and what stays
//! refused.
#![cfg(feature = "hdf5")]

mod common;

use std::path::{Path, PathBuf};

use common::TempDir;
use hdf5_metno as h5;
use ndarray::{Array3, Array5, ArrayD, IxDyn};
use nlos_cli::io::capture::{self, CaptureFormat, ReadOptions, TimeSource, TimeUnit, TimeValue};
use nlos_cli::io::hdf5;
use nlos_cli::io::layout::{Geometry, Orientation};
use nlos_cli::io::pairs::PairsFile;

/// tal's current `HFormat` numbers, written as plain integers (read by the current numbering).
const T_SX_SY: i32 = 1;
const T_LX_LY_SX_SY: i32 = 2;
/// tal's `GridFormat` numbers.
const N_3: i32 = 1;
const X_Y_3: i32 = 2;

const DELTA_T: f64 = 0.0125;
const T_START: f64 = 0.75;

/// A tal file as `tal.io.write_capture` lays it out, h5py order.
struct TalSpec {
    /// `H`, `(T, Lx, Ly, Sx, Sy)` or `(T, Sx, Sy)`.
    h: ArrayD<f32>,
    h_format: i32,
    /// `sensor_grid_xyz`, `(Sx, Sy, 3)`.
    sensors: ArrayD<f32>,
    /// `laser_grid_xyz`, `(Lx, Ly, 3)` (exhaustive), `(Sx, Sy, 3)` or `(1, 1, 3)`.
    lasers: ArrayD<f32>,
    grid_format: i32,
    /// `t_accounts_first_and_last_bounces`, with `sensor_xyz` and `laser_xyz` when true.
    bounces: Option<([f32; 3], [f32; 3])>,
}

impl TalSpec {
    fn write(&self, p: &Path) {
        let _guard = common::no_spawns();
        let f = h5::File::create(p).unwrap();
        let put_f32 = |name: &str, a: &ArrayD<f32>| {
            f.new_dataset_builder().with_data(a).create(name).unwrap();
        };
        let put_i32 = |name: &str, v: i32| {
            f.new_dataset_builder()
                .with_data(&[v][..])
                .create(name)
                .unwrap();
        };
        let put_f64 = |name: &str, v: f64| {
            f.new_dataset::<f64>()
                .shape(())
                .create(name)
                .unwrap()
                .write_scalar(&v)
                .unwrap();
        };
        put_f32("H", &self.h);
        put_i32("H_format", self.h_format);
        put_f32("sensor_grid_xyz", &self.sensors);
        put_f32("laser_grid_xyz", &self.lasers);
        put_i32("sensor_grid_format", self.grid_format);
        put_i32("laser_grid_format", self.grid_format);
        let normals = |a: &ArrayD<f32>| {
            let mut n = ArrayD::<f32>::zeros(a.raw_dim());
            n.slice_each_axis_mut(|ax| {
                if ax.axis.index() == a.ndim() - 1 {
                    ndarray::Slice::new(2, None, 1)
                } else {
                    ndarray::Slice::from(..)
                }
            })
            .fill(1.0);
            n
        };
        put_f32("sensor_grid_normals", &normals(&self.sensors));
        put_f32("laser_grid_normals", &normals(&self.lasers));
        put_f64("delta_t", DELTA_T);
        put_f64("t_start", T_START);
        f.new_dataset::<bool>()
            .shape(())
            .create("t_accounts_first_and_last_bounces")
            .unwrap()
            .write_scalar(&self.bounces.is_some())
            .unwrap();
        if let Some((so, lo)) = self.bounces {
            for (name, v) in [("sensor_xyz", so), ("laser_xyz", lo)] {
                f.new_dataset_builder()
                    .with_data(&v[..])
                    .create(name)
                    .unwrap();
            }
        }
        f.close().unwrap();
    }
}

/// Sensor point `(sx, sy)`: an off-centre, non-square grid (float32 as in the file).
fn sensor_xyz(sx: usize, sy: usize) -> [f32; 3] {
    [-0.3 + 0.2 * sx as f32, 0.1 + 0.15 * sy as f32, 0.0]
}

/// Laser point `(lx, ly)` of the exhaustive files: off the plane z = 0 on purpose.
fn laser_xyz(lx: usize, ly: usize) -> [f32; 3] {
    [
        0.4 - 0.35 * lx as f32,
        -0.2 + 0.25 * ly as f32,
        0.02 * (lx + ly) as f32,
    ]
}

fn grid(n0: usize, n1: usize, p: impl Fn(usize, usize) -> [f32; 3]) -> ArrayD<f32> {
    Array3::from_shape_fn((n0, n1, 3), |(a, b, k)| p(a, b)[k]).into_dyn()
}

fn f64s(p: [f32; 3]) -> [f64; 3] {
    p.map(f64::from)
}

/// Distinct value of `H[t, lx, ly, sx, sy]` (exact in float32).
fn hval5(t: usize, lx: usize, ly: usize, sx: usize, sy: usize) -> f32 {
    (100_000 * t + 10_000 * lx + 1_000 * ly + 10 * sx + sy) as f32 + 0.5
}

/// Distinct value of `H[t, sx, sy]` of the paired files.
fn hval3(t: usize, sx: usize, sy: usize) -> f32 {
    (1_000 * t + 10 * sx + sy) as f32 + 0.25
}

const LX: usize = 2;
const LY: usize = 2;
const SX: usize = 3;
const SY: usize = 4;

fn exhaustive_spec(nt: usize) -> TalSpec {
    TalSpec {
        h: Array5::from_shape_fn((nt, LX, LY, SX, SY), |(t, a, b, c, d)| hval5(t, a, b, c, d))
            .into_dyn(),
        h_format: T_LX_LY_SX_SY,
        sensors: grid(SX, SY, sensor_xyz),
        lasers: grid(LX, LY, laser_xyz),
        grid_format: X_Y_3,
        bounces: None,
    }
}

/// Paired: laser = sensor + (0.1, 0, 0).
fn paired_laser(sx: usize, sy: usize) -> [f32; 3] {
    let s = sensor_xyz(sx, sy);
    [s[0] + 0.1, s[1], s[2]]
}

fn paired_spec(nt: usize) -> TalSpec {
    TalSpec {
        h: Array3::from_shape_fn((nt, SX, SY), |(t, a, b)| hval3(t, a, b)).into_dyn(),
        h_format: T_SX_SY,
        sensors: grid(SX, SY, sensor_xyz),
        lasers: grid(SX, SY, paired_laser),
        grid_format: X_Y_3,
        bounces: None,
    }
}

fn written(dir: &TempDir, name: &str, spec: &TalSpec) -> PathBuf {
    let p = dir.path(name);
    spec.write(&p);
    p
}

fn read_some(p: &Path, opts: &ReadOptions) -> PairsFile {
    match hdf5::read_tal_pairs(p, opts) {
        Ok(Some(f)) => f,
        Ok(None) => panic!("{}: read as not paired", p.display()),
        Err(e) => panic!("{}: {e}", p.display()),
    }
}

fn pairs_err(p: &Path) -> String {
    match hdf5::read_tal_pairs(p, &ReadOptions::default()) {
        Ok(Some(f)) => panic!("{} was accepted: {:?}", p.display(), f.notes),
        Ok(None) => panic!("{}: read as not paired", p.display()),
        Err(e) => e.to_string(),
    }
}

/// Measurement index of laser (lx, ly), sensor (sx, sy) in the documented order.
fn row5(lx: usize, ly: usize, sx: usize, sy: usize) -> usize {
    ((lx * LY + ly) * SX + sx) * SY + sy
}

#[test]
fn exhaustive_order_positions_rows_and_time_axis() {
    let dir = TempDir::new("pairs-exh");
    let nt = 16;
    let p = written(&dir, "exh.hdf5", &exhaustive_spec(nt));
    let f = read_some(&p, &ReadOptions::default());
    assert_eq!(f.format, CaptureFormat::TalHdf5);
    assert_eq!(f.time_source, TimeSource::File);
    assert_eq!(capture::warnings(&f.notes).count(), 0, "{:?}", f.notes);
    let c = &f.capture;
    assert_eq!(c.len(), LX * LY * SX * SY);
    assert_eq!(c.len(), 48);
    assert_eq!(c.nt(), nt);
    assert_eq!(c.data().dim(), (48, nt));
    assert_eq!(c.bin_m(), DELTA_T);
    assert_eq!(c.t0_m(), T_START);
    let mut seen = 0;
    for lx in 0..LX {
        for ly in 0..LY {
            for sx in 0..SX {
                for sy in 0..SY {
                    let i = row5(lx, ly, sx, sy);
                    assert_eq!(i, seen, "row order");
                    seen += 1;
                    assert_eq!(c.lasers()[i], f64s(laser_xyz(lx, ly)), "laser of row {i}");
                    assert_eq!(
                        c.sensors()[i],
                        f64s(sensor_xyz(sx, sy)),
                        "sensor of row {i}"
                    );
                    for t in 0..nt {
                        assert_eq!(
                            c.data()[[i, t]],
                            hval5(t, lx, ly, sx, sy),
                            "row {i} (laser {lx},{ly} sensor {sx},{sy}) bin {t}"
                        );
                    }
                }
            }
        }
    }
    assert!(
        f.notes
            .iter()
            .any(|n| n.contains("exhaustive") && n.contains("48")),
        "{:?}",
        f.notes
    );
    // Four distinct laser spots, twelve sensor points each.
    assert_eq!(c.distinct_lasers().len(), 4);
}

#[test]
fn paired_positions_and_rows() {
    let dir = TempDir::new("pairs-pair");
    let nt = 16;
    let p = written(&dir, "pair.hdf5", &paired_spec(nt));
    let f = read_some(&p, &ReadOptions::default());
    let c = &f.capture;
    assert_eq!(c.len(), SX * SY);
    assert_eq!(c.len(), 12);
    assert_eq!(c.nt(), nt);
    assert_eq!(c.bin_m(), DELTA_T);
    assert_eq!(c.t0_m(), T_START);
    for sx in 0..SX {
        for sy in 0..SY {
            let i = sx * SY + sy;
            assert_eq!(
                c.sensors()[i],
                f64s(sensor_xyz(sx, sy)),
                "sensor of row {i}"
            );
            assert_eq!(
                c.lasers()[i],
                f64s(paired_laser(sx, sy)),
                "laser of row {i}"
            );
            for t in 0..nt {
                assert_eq!(c.data()[[i, t]], hval3(t, sx, sy), "row {i} bin {t}");
            }
        }
    }
    assert!(
        f.notes.iter().any(|n| n.contains("paired")),
        "{:?}",
        f.notes
    );
}

#[test]
fn paired_points_need_not_be_a_regular_grid() {
    let dir = TempDir::new("pairs-irr");
    let mut spec = paired_spec(8);
    // Jitter the sensor points in x, y and z: read_tal would refuse such a wall.
    let jitter = |sx: usize, sy: usize| {
        let s = sensor_xyz(sx, sy);
        [
            s[0] + 0.01 * (sy as f32),
            s[1] - 0.003 * (sx * sx) as f32,
            0.05 * ((sx + sy) % 2) as f32,
        ]
    };
    spec.sensors = grid(SX, SY, jitter);
    let p = written(&dir, "irr.hdf5", &spec);
    let f = read_some(&p, &ReadOptions::default());
    for sx in 0..SX {
        for sy in 0..SY {
            assert_eq!(f.capture.sensors()[sx * SY + sy], f64s(jitter(sx, sy)));
        }
    }
    let e = hdf5::read_tal(&p, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("sensor grid"), "{e}");
}

#[test]
fn confocal_single_laser_and_non_tal_files_are_not_pairs() {
    let dir = TempDir::new("pairs-none");
    let opts = ReadOptions::default();
    // Written here: confocal (laser grid = sensor grid) and one laser point.
    let mut confocal = paired_spec(8);
    confocal.lasers = confocal.sensors.clone();
    let pc = written(&dir, "confocal.hdf5", &confocal);
    let mut single = paired_spec(8);
    single.lasers = grid(1, 1, |_, _| [0.05, -0.1, 0.0]);
    let ps = written(&dir, "single.hdf5", &single);
    // T_Lx_Ly_Sx_Sy with one laser point is read by read_tal as single-laser.
    let mut single5 = exhaustive_spec(8);
    single5.h =
        Array5::from_shape_fn((8, 1, 1, SX, SY), |(t, _, _, c, d)| hval5(t, 0, 0, c, d)).into_dyn();
    single5.lasers = grid(1, 1, |_, _| [0.05, -0.1, 0.0]);
    let ps5 = written(&dir, "single5.hdf5", &single5);
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    for p in [
        pc,
        ps,
        ps5,
        fixtures.join("tal_confocal.hdf5"),
        fixtures.join("tal_single_old.hdf5"),
        fixtures.join("zaragoza_confocal.hdf5"),
        fixtures.join("lct_small.mat"),
    ] {
        match hdf5::read_tal_pairs(&p, &opts) {
            Ok(None) => {}
            Ok(Some(f)) => panic!("{} read as paired: {:?}", p.display(), f.notes),
            Err(e) => panic!("{}: {e}", p.display()),
        }
    }
    // ... and read_tal does read the ones written here.
    for name in ["confocal.hdf5", "single.hdf5", "single5.hdf5"] {
        let c = hdf5::read_tal(&dir.path(name), &opts).unwrap();
        assert_eq!(c.data.dim(), (SY, SX, 8), "{name}");
    }
}

#[test]
fn h5py_exhaustive_fixture_is_read() {
    // gen_hdf5_fixtures.py case 7: H zeros (8, 2, 2, 4, 3), enum H_format T_Lx_Ly_Sx_Sy,
    // laser grid = the sensor grid's first 2 x 2 points, delta_t 0.003, t_start 0.
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tal_exhaustive.hdf5");
    let f = read_some(&p, &ReadOptions::default());
    let c = &f.capture;
    assert_eq!(c.len(), 2 * 2 * 4 * 3);
    assert_eq!(c.nt(), 8);
    assert_eq!(c.bin_m(), 0.003);
    assert_eq!(c.t0_m(), 0.0);
    // Laser (0, 1) with sensor (0, 1) is row (0·2 + 1)·12 + 0·3 + 1 = 13: both points equal
    // the sensor grid's point (0, 1).
    assert_eq!(c.lasers()[13], c.sensors()[13]);
    assert_eq!(c.lasers()[13], c.sensors()[1]);
    assert_ne!(c.lasers()[13], c.lasers()[0]);
}

#[test]
fn first_and_last_bounces_are_removed_per_measurement() {
    let dir = TempDir::new("pairs-bounce");
    let nt = 160;
    let so = [-0.45f32, 0.05, 0.3];
    let lo = [0.5f32, -0.35, 0.25];
    let mut spec = exhaustive_spec(nt);
    spec.bounces = Some((so, lo));
    let p = written(&dir, "bounce.hdf5", &spec);
    let f = read_some(&p, &ReadOptions::default());
    let c = &f.capture;
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let mut shifts = Vec::new();
    for lx in 0..LX {
        for ly in 0..LY {
            for sx in 0..SX {
                for sy in 0..SY {
                    let i = row5(lx, ly, sx, sy);
                    let d = dist(f64s(lo), f64s(laser_xyz(lx, ly)))
                        + dist(f64s(so), f64s(sensor_xyz(sx, sy)));
                    let k = (d / DELTA_T).round() as usize;
                    assert!(k > 0 && k < nt, "test set-up: shift {k}");
                    shifts.push(k);
                    for t in 0..nt {
                        let want = if t + k < nt {
                            hval5(t + k, lx, ly, sx, sy)
                        } else {
                            0.0
                        };
                        assert_eq!(c.data()[[i, t]], want, "row {i} bin {t} (shift {k})");
                    }
                }
            }
        }
    }
    let (kmin, kmax) = (shifts.iter().min().unwrap(), shifts.iter().max().unwrap());
    assert!(kmax - kmin >= 5, "shifts should differ: {kmin} .. {kmax}");
    let note = f
        .notes
        .iter()
        .find(|n| n.contains("first and last bounces removed"))
        .unwrap_or_else(|| panic!("{:?}", f.notes));
    assert!(note.contains(&format!("{kmin} .. {kmax} bins")), "{note}");
}

#[test]
fn read_tal_refuses_both_layouts_naming_read_tal_pairs() {
    let dir = TempDir::new("pairs-readtal");
    let pe = written(&dir, "exh.hdf5", &exhaustive_spec(8));
    let pp = written(&dir, "pair.hdf5", &paired_spec(8));
    let opts = ReadOptions::default();
    let e = hdf5::read_tal(&pe, &opts).unwrap_err().to_string();
    for n in [
        "read_tal_pairs",
        "exhaustive",
        "2 x 2 laser points",
        "T_Lx_Ly_Sx_Sy",
    ] {
        assert!(e.contains(n), "'{n}' not in: {e}");
    }
    let e = hdf5::read_tal(&pp, &opts).unwrap_err().to_string();
    for n in ["read_tal_pairs", "paired"] {
        assert!(e.contains(n), "'{n}' not in: {e}");
    }
    // The generic reader refuses them the same way.
    let e = capture::read_capture(&pe, &opts).unwrap_err().to_string();
    assert!(e.contains("read_tal_pairs"), "{e}");
    // The metadata reader too (it shares read_tal's checks).
    let e = capture::read_capture_meta(&pe, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("read_tal_pairs"), "{e}");
}

#[test]
fn mismatched_and_unsupported_layouts_are_clear_errors() {
    let dir = TempDir::new("pairs-bad");
    type Edit = Box<dyn Fn(&mut TalSpec)>;
    let cases: Vec<(&str, bool, Edit, &[&str])> = vec![
        (
            "laser grid (2, 3, 3) for 2 x 2 lasers",
            true,
            Box::new(|s| s.lasers = grid(2, 3, laser_xyz)),
            &["laser_grid_xyz", "(Lx, Ly, 3)", "[2, 2, 3]", "[2, 3, 3]"],
        ),
        (
            "laser grid as a list (4, 3)",
            true,
            Box::new(|s| s.lasers = ArrayD::zeros(IxDyn(&[4, 3]))),
            &["laser_grid_xyz", "[2, 2, 3]", "[4, 3]"],
        ),
        (
            "sensor grid (3, 3, 3) for 3 x 4 sensors",
            true,
            Box::new(|s| s.sensors = grid(3, 3, sensor_xyz)),
            &["sensor_grid_xyz", "[3, 4, 3]", "[3, 3, 3]"],
        ),
        (
            "paired laser grid of another shape",
            false,
            Box::new(|s| s.lasers = grid(3, 3, paired_laser)),
            &[
                "laser_grid_xyz of shape [3, 3, 3]",
                "neither the sensor grid's shape",
            ],
        ),
        (
            "N_3 grid format",
            true,
            Box::new(|s| s.grid_format = N_3),
            &["N_3", "not supported"],
        ),
        (
            "H_format T_Si",
            false,
            Box::new(|s| s.h_format = 3),
            &["H_format T_Si is not supported"],
        ),
        (
            "H_format T_Li_Si",
            true,
            Box::new(|s| s.h_format = 4),
            &["H_format T_Li_Si is not supported"],
        ),
        (
            "exhaustive H of rank 4",
            true,
            Box::new(|s| s.h = ArrayD::zeros(IxDyn(&[8, 2, 3, 4]))),
            &["T_Lx_Ly_Sx_Sy", "5 axes"],
        ),
        (
            "exhaustive with an empty sensor axis",
            true,
            Box::new(|s| {
                s.h = ArrayD::zeros(IxDyn(&[8, 2, 2, 0, 4]));
                s.sensors = ArrayD::zeros(IxDyn(&[0, 4, 3]));
            }),
            &["every axis needs at least one sample"],
        ),
        (
            "NaN laser point",
            true,
            Box::new(|s| s.lasers[[1, 0, 2]] = f32::NAN),
            &["laser_grid_xyz positions", "NaN", "[1, 0, 2]"],
        ),
        (
            "NaN count",
            false,
            Box::new(|s| s.h[[5, 2, 1]] = f32::INFINITY),
            &["paired capture counts", "inf", "[9, 5]"],
        ),
    ];
    for (i, (what, exhaustive, edit, needles)) in cases.into_iter().enumerate() {
        let mut spec = if exhaustive {
            exhaustive_spec(8)
        } else {
            paired_spec(8)
        };
        edit(&mut spec);
        let p = written(&dir, &format!("bad{i}.hdf5"), &spec);
        let e = pairs_err(&p);
        for n in needles {
            assert!(e.contains(n), "{what}: '{n}' not in: {e}");
        }
        println!("{what}: {e}");
    }
}

#[test]
fn bounces_without_device_origins_are_refused() {
    let dir = TempDir::new("pairs-noorig");
    let p = written(&dir, "b.hdf5", &paired_spec(8));
    {
        let _guard = common::no_spawns();
        let f = h5::File::open_rw(&p).unwrap();
        f.unlink("t_accounts_first_and_last_bounces").unwrap();
        f.new_dataset::<bool>()
            .shape(())
            .create("t_accounts_first_and_last_bounces")
            .unwrap()
            .write_scalar(&true)
            .unwrap();
        f.close().unwrap();
    }
    let e = pairs_err(&p);
    assert!(
        e.contains("sensor_xyz") && e.contains("first and last bounces"),
        "{e}"
    );
}

#[test]
fn flags_bin_width_orientation_geometry_and_memory_limit() {
    let dir = TempDir::new("pairs-flags");
    let p = written(&dir, "exh.hdf5", &exhaustive_spec(16));
    let opts = ReadOptions {
        bin_width: Some(TimeValue {
            value: 0.02,
            unit: TimeUnit::Metres,
        }),
        orientation: Orientation {
            transpose: false,
            flip_x: true,
            flip_y: false,
        },
        geometry: Some(Geometry::Spacing(0.1)),
        ..ReadOptions::default()
    };
    let f = read_some(&p, &opts);
    assert_eq!(f.capture.bin_m(), 0.02);
    assert_eq!(f.time_source, TimeSource::Flag);
    let warnings: Vec<&str> = capture::warnings(&f.notes).collect();
    assert!(
        warnings.iter().any(|w| w.contains("--bin-width")),
        "{warnings:?}"
    );
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("--flip-x") && w.contains("ignored")),
        "{warnings:?}"
    );
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("--spacing") && w.contains("ignored")),
        "{warnings:?}"
    );
    // Positions as in the file despite --flip-x.
    assert_eq!(f.capture.sensors()[1], f64s(sensor_xyz(0, 1)));

    // The counts (48 x 16 f32 = 3 KiB) over a 2 KiB limit: refused before reading H.
    let small = ReadOptions {
        max_bytes: 2048,
        ..ReadOptions::default()
    };
    let e = match hdf5::read_tal_pairs(&p, &small) {
        Err(e) => e.to_string(),
        Ok(r) => panic!("accepted under 2 KiB: {:?}", r.map(|f| f.notes)),
    };
    assert!(e.contains("memory limit") && e.contains("'H'"), "{e}");
    let pp = written(&dir, "pair.hdf5", &paired_spec(64));
    let e = match hdf5::read_tal_pairs(&pp, &small) {
        Err(e) => e.to_string(),
        Ok(r) => panic!("accepted under 2 KiB: {:?}", r.map(|f| f.notes)),
    };
    assert!(e.contains("memory limit") && e.contains("'H'"), "{e}");
}
