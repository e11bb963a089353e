//! tal HDF5 captures with a laser point per measurement (feature `hdf5`):
//! `io::hdf5::read_tal_pairs` on exhaustive (`T_Lx_Ly_Sx_Sy`) and paired (`T_Sx_Sy` with a laser
//! grid of the sensor grid's shape) files and on point lists (`T_Si`: confocal, paired or one
//! laser point; `T_Li_Si`: exhaustive) written here with hdf5-metno from tal's format
//! description (`NLOSCaptureData`, h5py axis order), the h5py-made fixtures, and what stays
//! refused.
#![cfg(feature = "hdf5")]

mod common;

use std::path::{Path, PathBuf};

use common::TempDir;
use hdf5_metno as h5;
use ndarray::{Array2, Array3, Array5, ArrayD, IxDyn};
use nlos_cli::io::capture::{self, CaptureFormat, ReadOptions, TimeSource, TimeUnit, TimeValue};
use nlos_cli::io::hdf5;
use nlos_cli::io::layout::{Geometry, Orientation};
use nlos_cli::io::pairs::PairsFile;

/// tal's current `HFormat` numbers, written as plain integers (read by the current numbering).
const T_SX_SY: i32 = 1;
const T_LX_LY_SX_SY: i32 = 2;
const T_SI: i32 = 3;
const T_LI_SI: i32 = 4;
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
            "N_3 grid format with X_Y_3 grids",
            true,
            Box::new(|s| s.grid_format = N_3),
            &[
                "sensor_grid_format is N_3",
                "T_Lx_Ly_Sx_Sy",
                "X_Y_3",
                "sensor_grid_xyz has shape [3, 4, 3]",
            ],
        ),
        (
            "H_format T_Si with a 3-D H",
            false,
            Box::new(|s| s.h_format = T_SI),
            &[
                "H has shape [8, 3, 4]",
                "H_format T_Si needs 2 axes (T, Si)",
            ],
        ),
        (
            "H_format T_Li_Si with a 5-D H",
            true,
            Box::new(|s| s.h_format = T_LI_SI),
            &[
                "H has shape [8, 2, 2, 3, 4]",
                "H_format T_Li_Si needs 3 axes (T, Li, Si)",
            ],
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

// ---------------------------------------------------------------------------------------------
// Point lists: H_format T_Si (H (T, Si)) and T_Li_Si (H (T, Li, Si)), grid format N_3.

/// tal's enums with numbers of their own (as an older or newer tal might number them): the
/// reader decodes HDF5 enums by member name. The `H5Type` derive emits an `unsafe impl`.
#[allow(unsafe_code, dead_code, clippy::enum_variant_names)]
mod shuffled {
    use hdf5_metno::H5Type;

    #[derive(H5Type, Clone, Copy, Debug, PartialEq, Eq)]
    #[repr(i32)]
    pub enum HFormat {
        #[hdf5(rename = "T_Li_Si")]
        TLiSi = 0,
        #[hdf5(rename = "T_Si")]
        TSi = 1,
        #[hdf5(rename = "T_Sx_Sy")]
        TSxSy = 2,
    }

    #[derive(H5Type, Clone, Copy, Debug, PartialEq, Eq)]
    #[repr(i32)]
    pub enum GridFormat {
        #[hdf5(rename = "X_Y_3")]
        XY3 = 1,
        #[hdf5(rename = "N_3")]
        N3 = 2,
    }
}

/// Seven sensor points that form no grid (nor lie in one plane).
const LIST: [[f32; 3]; 7] = [
    [-0.31, 0.12, 0.0],
    [0.07, -0.22, 0.01],
    [0.25, 0.18, -0.02],
    [-0.12, -0.05, 0.0],
    [0.4, -0.33, 0.03],
    [-0.27, 0.41, 0.0],
    [0.11, 0.29, 0.015],
];

/// Two laser points of the T_Li_Si files.
const LIST_LASERS: [[f32; 3]; 2] = [[0.05, -0.1, 0.02], [-0.35, 0.2, 0.0]];

/// Distinct value of `H[t, i]` (T_Si) or `H[t, li, si]` (`i = 10·li + si`, T_Li_Si).
fn hval_list(t: usize, i: usize) -> f32 {
    (1_000 * t + i) as f32 + 0.75
}

fn points(p: &[[f32; 3]]) -> ArrayD<f32> {
    Array2::from_shape_fn((p.len(), 3), |(i, k)| p[i][k]).into_dyn()
}

/// Paired laser of list point `i`: the sensor point moved.
fn list_laser(i: usize) -> [f32; 3] {
    let s = LIST[i];
    [s[0] - 0.05, s[1] + 0.02 * i as f32, 0.01]
}

/// T_Si with the seven-point list, confocal (laser list = sensor list).
fn t_si_spec(nt: usize) -> TalSpec {
    TalSpec {
        h: Array2::from_shape_fn((nt, LIST.len()), |(t, i)| hval_list(t, i)).into_dyn(),
        h_format: T_SI,
        sensors: points(&LIST),
        lasers: points(&LIST),
        grid_format: N_3,
        bounces: None,
    }
}

/// T_Li_Si: the two lasers with the first five sensor points.
fn t_li_si_spec(nt: usize) -> TalSpec {
    TalSpec {
        h: Array3::from_shape_fn((nt, 2, 5), |(t, l, s)| hval_list(t, 10 * l + s)).into_dyn(),
        h_format: T_LI_SI,
        sensors: points(&LIST[..5]),
        lasers: points(&LIST_LASERS),
        grid_format: N_3,
        bounces: None,
    }
}

/// Replaces dataset `name` of the file at `p` by an `(1,)` int32 `v`.
fn replace_i32(p: &Path, name: &str, v: i32) {
    let _guard = common::no_spawns();
    let f = h5::File::open_rw(p).unwrap();
    f.unlink(name).unwrap();
    f.new_dataset_builder()
        .with_data(&[v][..])
        .create(name)
        .unwrap();
    f.close().unwrap();
}

/// Replaces the format datasets of the file at `p` by HDF5 enums of [`shuffled`].
fn write_shuffled_enums(p: &Path, h: shuffled::HFormat, grids: shuffled::GridFormat) {
    let _guard = common::no_spawns();
    let f = h5::File::open_rw(p).unwrap();
    f.unlink("H_format").unwrap();
    f.new_dataset::<shuffled::HFormat>()
        .shape([1])
        .create("H_format")
        .unwrap()
        .write_raw(&[h][..])
        .unwrap();
    for n in ["sensor_grid_format", "laser_grid_format"] {
        f.unlink(n).unwrap();
        f.new_dataset::<shuffled::GridFormat>()
            .shape([1])
            .create(n)
            .unwrap()
            .write_raw(&[grids][..])
            .unwrap();
    }
    f.close().unwrap();
}

#[test]
fn t_si_confocal_list_is_a_flattened_scan() {
    let dir = TempDir::new("pairs-tsi");
    let nt = 12;
    let p = written(&dir, "tsi.hdf5", &t_si_spec(nt));
    let f = read_some(&p, &ReadOptions::default());
    assert_eq!(f.format, CaptureFormat::TalHdf5);
    assert_eq!(f.time_source, TimeSource::File);
    assert_eq!(capture::warnings(&f.notes).count(), 0, "{:?}", f.notes);
    let c = &f.capture;
    assert_eq!(c.len(), 7);
    assert_eq!(c.nt(), nt);
    assert_eq!(c.data().dim(), (7, nt));
    assert_eq!(c.bin_m(), DELTA_T);
    assert_eq!(c.t0_m(), T_START);
    assert_eq!(c.lasers(), c.sensors());
    assert!(c.is_confocal());
    for (i, &s) in LIST.iter().enumerate() {
        assert_eq!(c.sensors()[i], f64s(s), "sensor of row {i}");
        for t in 0..nt {
            assert_eq!(c.data()[[i, t]], hval_list(t, i), "row {i} bin {t}");
        }
    }
    assert!(
        f.notes
            .iter()
            .any(|n| n.contains("T_Si") && n.contains("confocal") && n.contains("7 measurements")),
        "{:?}",
        f.notes
    );
    // The path nlos reconstruct takes reads it as a paired capture too.
    let g = nlos_cli::io::pairs::read_pairs(&p, &ReadOptions::default())
        .unwrap()
        .expect("read as paired");
    assert_eq!(g.capture.data(), c.data());
}

#[test]
fn t_si_with_one_laser_point() {
    let dir = TempDir::new("pairs-tsi-one");
    let nt = 12;
    let laser = [0.05f32, -0.4, 0.02];
    // (1, 3) N_3, (3,) and (1, 1, 3) (written as a 1 x 1 X_Y_3 grid).
    let shapes: [(&str, &[usize], i32); 3] = [
        ("one-13.hdf5", &[1, 3], N_3),
        ("one-3.hdf5", &[3], N_3),
        ("one-113.hdf5", &[1, 1, 3], X_Y_3),
    ];
    for (name, shape, laser_format) in shapes {
        let mut spec = t_si_spec(nt);
        spec.lasers = ArrayD::from_shape_vec(IxDyn(shape), laser.to_vec()).unwrap();
        let p = written(&dir, name, &spec);
        replace_i32(&p, "laser_grid_format", laser_format);
        let f = read_some(&p, &ReadOptions::default());
        let c = &f.capture;
        assert_eq!(c.len(), 7, "{name}");
        assert!(
            c.lasers().iter().all(|&l| l == f64s(laser)),
            "{name}: {:?}",
            c.lasers()
        );
        assert_eq!(c.distinct_lasers(), vec![f64s(laser)], "{name}");
        for (i, &s) in LIST.iter().enumerate() {
            assert_eq!(c.sensors()[i], f64s(s), "{name}: sensor of row {i}");
            for t in 0..nt {
                assert_eq!(c.data()[[i, t]], hval_list(t, i), "{name}: row {i} bin {t}");
            }
        }
        assert!(
            f.notes.iter().any(|n| n.contains("one laser point")),
            "{name}: {:?}",
            f.notes
        );
    }
}

#[test]
fn t_si_paired_list() {
    let dir = TempDir::new("pairs-tsi-pair");
    let nt = 12;
    let mut spec = t_si_spec(nt);
    let lasers: Vec<[f32; 3]> = (0..LIST.len()).map(list_laser).collect();
    spec.lasers = points(&lasers);
    let p = written(&dir, "tsi-pair.hdf5", &spec);
    let f = read_some(&p, &ReadOptions::default());
    let c = &f.capture;
    assert_eq!(c.len(), 7);
    assert!(!c.is_confocal());
    for (i, &s) in LIST.iter().enumerate() {
        assert_eq!(c.sensors()[i], f64s(s), "sensor of row {i}");
        assert_eq!(c.lasers()[i], f64s(list_laser(i)), "laser of row {i}");
        for t in 0..nt {
            assert_eq!(c.data()[[i, t]], hval_list(t, i), "row {i} bin {t}");
        }
    }
    assert!(
        f.notes
            .iter()
            .any(|n| n.contains("T_Si") && n.contains("its own laser point")),
        "{:?}",
        f.notes
    );
}

#[test]
fn t_li_si_exhaustive_list_order_and_rows() {
    let dir = TempDir::new("pairs-tlisi");
    let nt = 12;
    let p = written(&dir, "tlisi.hdf5", &t_li_si_spec(nt));
    let f = read_some(&p, &ReadOptions::default());
    assert_eq!(capture::warnings(&f.notes).count(), 0, "{:?}", f.notes);
    let c = &f.capture;
    assert_eq!(c.len(), 10);
    assert_eq!(c.nt(), nt);
    assert_eq!(c.bin_m(), DELTA_T);
    assert_eq!(c.t0_m(), T_START);
    for (li, &laser) in LIST_LASERS.iter().enumerate() {
        for (si, &sensor) in LIST[..5].iter().enumerate() {
            let i = li * 5 + si;
            assert_eq!(c.lasers()[i], f64s(laser), "laser of row {i}");
            assert_eq!(c.sensors()[i], f64s(sensor), "sensor of row {i}");
            for t in 0..nt {
                assert_eq!(
                    c.data()[[i, t]],
                    hval_list(t, 10 * li + si),
                    "row {i} bin {t}"
                );
            }
        }
    }
    assert_eq!(
        c.distinct_lasers(),
        vec![f64s(LIST_LASERS[0]), f64s(LIST_LASERS[1])]
    );
    assert!(
        f.notes
            .iter()
            .any(|n| n.contains("T_Li_Si") && n.contains("10 measurements")),
        "{:?}",
        f.notes
    );
}

#[test]
fn point_list_formats_are_decoded_by_enum_name() {
    use shuffled::{GridFormat, HFormat};
    let dir = TempDir::new("pairs-enum");
    let p = written(&dir, "tsi.hdf5", &t_si_spec(8));
    // T_Si is 1 here: T_Sx_Sy in the current numbering if read as a number.
    write_shuffled_enums(&p, HFormat::TSi, GridFormat::N3);
    assert_eq!(read_some(&p, &ReadOptions::default()).capture.len(), 7);
    let q = written(&dir, "tlisi.hdf5", &t_li_si_spec(8));
    write_shuffled_enums(&q, HFormat::TLiSi, GridFormat::N3);
    assert_eq!(read_some(&q, &ReadOptions::default()).capture.len(), 10);
    // X_Y_3 by name (2 here is N_3 in the current numbering) with the list: refused.
    write_shuffled_enums(&q, HFormat::TLiSi, GridFormat::XY3);
    let e = pairs_err(&q);
    for n in ["sensor_grid_format is X_Y_3", "T_Li_Si", "N_3", "[5, 3]"] {
        assert!(e.contains(n), "'{n}' not in: {e}");
    }
}

#[test]
fn point_list_bounces_flags_and_memory_limit() {
    let dir = TempDir::new("pairs-list-flags");
    let nt = 240;
    let so = [-0.45f32, 0.05, 0.3];
    let lo = [0.5f32, -0.35, 0.25];
    let mut spec = t_li_si_spec(nt);
    spec.bounces = Some((so, lo));
    let p = written(&dir, "b.hdf5", &spec);
    let opts = ReadOptions {
        orientation: Orientation {
            transpose: true,
            flip_x: false,
            flip_y: false,
        },
        ..ReadOptions::default()
    };
    let f = read_some(&p, &opts);
    let c = &f.capture;
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let mut shifts = Vec::new();
    for (li, &laser) in LIST_LASERS.iter().enumerate() {
        for (si, &sensor) in LIST[..5].iter().enumerate() {
            let i = li * 5 + si;
            let d = dist(f64s(lo), f64s(laser)) + dist(f64s(so), f64s(sensor));
            let k = (d / DELTA_T).round() as usize;
            assert!(k > 0 && k < nt, "test set-up: shift {k}");
            shifts.push(k);
            for t in 0..nt {
                let want = if t + k < nt {
                    hval_list(t + k, 10 * li + si)
                } else {
                    0.0
                };
                assert_eq!(c.data()[[i, t]], want, "row {i} bin {t} (shift {k})");
            }
        }
    }
    let (kmin, kmax) = (shifts.iter().min().unwrap(), shifts.iter().max().unwrap());
    assert!(kmax > kmin, "shifts should differ: {kmin} .. {kmax}");
    assert!(
        f.notes
            .iter()
            .any(|n| n.contains(&format!("moved {kmin} .. {kmax} bins"))),
        "{:?}",
        f.notes
    );
    assert!(
        capture::warnings(&f.notes).any(|w| w.contains("--transpose") && w.contains("ignored")),
        "{:?}",
        f.notes
    );

    // The counts (10 x 240 and 7 x 200 f32: 9.6 and 5.6 KB) over a 4 KiB limit: refused
    // before reading H.
    let small = ReadOptions {
        max_bytes: 4096,
        ..ReadOptions::default()
    };
    let q = written(&dir, "tsi.hdf5", &t_si_spec(200));
    for p in [&p, &q] {
        let e = match hdf5::read_tal_pairs(p, &small) {
            Err(e) => e.to_string(),
            Ok(r) => panic!("accepted under 4 KiB: {:?}", r.map(|f| f.notes)),
        };
        assert!(e.contains("memory limit") && e.contains("'H'"), "{e}");
    }
}

#[test]
fn point_list_mismatches_are_clear_errors() {
    let dir = TempDir::new("pairs-list-bad");
    type Edit = Box<dyn Fn(&mut TalSpec)>;
    let cases: Vec<(&str, bool, Edit, &[&str])> = vec![
        (
            "H (T, 6) with 7 sensor points",
            false,
            Box::new(|s| s.h = ArrayD::zeros(IxDyn(&[8, 6]))),
            &[
                "sensor_grid_xyz has shape [7, 3]",
                "6 sensor points",
                "[6, 3]",
                "[8, 6]",
            ],
        ),
        (
            "laser list of 3 points for 7 sensors",
            false,
            Box::new(|s| s.lasers = points(&LIST[..3])),
            &[
                "laser_grid_xyz has shape [3, 3]",
                "7 sensor points",
                "[7, 3]",
                "one point",
            ],
        ),
        (
            "N_3 format with a (2, 3, 3) sensor dataset",
            false,
            Box::new(|s| {
                s.h = ArrayD::zeros(IxDyn(&[8, 6]));
                s.sensors = grid(2, 3, sensor_xyz);
                s.lasers = grid(2, 3, sensor_xyz);
            }),
            &[
                "sensor_grid_xyz has shape [2, 3, 3]",
                "sensor_grid_format is N_3",
                "expected shape [6, 3]",
            ],
        ),
        (
            "X_Y_3 format with point lists",
            false,
            Box::new(|s| s.grid_format = X_Y_3),
            &["sensor_grid_format is X_Y_3", "T_Si", "N_3", "[7, 3]"],
        ),
        (
            "H of rank 3 for T_Si",
            false,
            Box::new(|s| s.h = ArrayD::zeros(IxDyn(&[8, 7, 1]))),
            &["H has shape [8, 7, 1]", "T_Si needs 2 axes (T, Si)"],
        ),
        (
            "empty sensor list",
            false,
            Box::new(|s| {
                s.h = ArrayD::zeros(IxDyn(&[8, 0]));
                s.sensors = ArrayD::zeros(IxDyn(&[0, 3]));
                s.lasers = ArrayD::zeros(IxDyn(&[0, 3]));
            }),
            &["[8, 0]", "every axis needs at least one sample"],
        ),
        (
            "NaN sensor point",
            false,
            Box::new(|s| s.sensors[[4, 1]] = f32::NAN),
            &["sensor_grid_xyz positions (Si, xyz)", "NaN", "[4, 1]"],
        ),
        (
            "T_Li_Si with 3 laser points for 2 laser axes",
            true,
            Box::new(|s| s.lasers = points(&LIST[..3])),
            &[
                "laser_grid_xyz has shape [3, 3]",
                "2 laser points",
                "[2, 3]",
            ],
        ),
        (
            "T_Li_Si with a sensor list of 7 for 5",
            true,
            Box::new(|s| s.sensors = points(&LIST)),
            &[
                "sensor_grid_xyz has shape [7, 3]",
                "5 sensor points",
                "[5, 3]",
            ],
        ),
        (
            "T_Li_Si with a rank-2 H",
            true,
            Box::new(|s| s.h = ArrayD::zeros(IxDyn(&[8, 10]))),
            &["H has shape [8, 10]", "T_Li_Si needs 3 axes (T, Li, Si)"],
        ),
        (
            "T_Li_Si infinite count",
            true,
            Box::new(|s| s.h[[3, 1, 2]] = f32::INFINITY),
            &["paired capture counts", "inf", "[7, 3]"],
        ),
    ];
    for (i, (what, exhaustive, edit, needles)) in cases.into_iter().enumerate() {
        let mut spec = if exhaustive {
            t_li_si_spec(8)
        } else {
            t_si_spec(8)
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
fn read_tal_refuses_point_lists_naming_read_tal_pairs() {
    let dir = TempDir::new("pairs-list-readtal");
    let opts = ReadOptions::default();
    for (name, spec, format) in [
        ("tsi.hdf5", t_si_spec(8), "H_format T_Si"),
        ("tlisi.hdf5", t_li_si_spec(8), "H_format T_Li_Si"),
    ] {
        let p = written(&dir, name, &spec);
        let e = hdf5::read_tal(&p, &opts).unwrap_err().to_string();
        for n in [format, "read_tal_pairs", "nlos reconstruct"] {
            assert!(e.contains(n), "{name}: '{n}' not in: {e}");
        }
        // The generic and the metadata readers share read_tal's checks.
        let e = capture::read_capture(&p, &opts).unwrap_err().to_string();
        assert!(e.contains("read_tal_pairs"), "{name}: {e}");
        let e = capture::read_capture_meta(&p, &opts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("read_tal_pairs"), "{name}: {e}");
    }
}
