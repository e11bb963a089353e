//! Capture readers: MAT v5 (fixtures from `tests/data/gen_fixtures.py` and a tiny in-test
//! writer), the real LCT capture, NPY + JSON sidecars and (feature `hdf5`) tal HDF5.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use ndarray::Dimension;
use nlos_cli::io::capture::{
    self, CaptureError, CaptureFormat, ReadOptions, TimeSource, TimeUnit, TimeValue,
};
use nlos_cli::io::layout::Geometry;
use nlos_cli::io::mat::{self, MatClass};
use nlos_core::transient::capture::{Acquisition, C_M_PER_S};

use common::TempDir;
use common::mat_writer::MatWriter;

/// Relative tolerance for values computed from the same f64 expression in two places.
const EXACT_REL: f64 = 1e-12;
/// The real LCT capture, committed in the repository (see data/README.md).
const LCT_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/lct_data_diffuse_s.mat"
);
/// LCT's reference code zeroes this many leading bins (direct bounce).
const LCT_Z_TRIM: usize = 600;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Fixture value at 0-based index `idx` (see gen_fixtures.py).
fn fixture_value(idx: &[usize]) -> f64 {
    let w = [100.0, 10.0, 1.0];
    idx.iter().zip(w).map(|(&i, w)| i as f64 * w).sum::<f64>() + 0.5
}

fn close(a: f64, b: f64) -> bool {
    approx::relative_eq!(a, b, epsilon = 1e-300, max_relative = EXACT_REL)
}

#[test]
fn mat_fixtures_compressed_and_plain_column_major() {
    for file in ["mat_plain.mat", "mat_zlib.mat"] {
        let m = mat::read_mat(&data(file)).unwrap();
        assert!(m.header_text.starts_with("MATLAB 5.0 MAT-file"), "{file}");
        let a = m.get("a", file).unwrap();
        assert_eq!((a.class, a.data.shape()), (MatClass::Double, &[2, 3][..]));
        for (idx, &v) in a.data.to_f64().indexed_iter() {
            assert_eq!(v, fixture_value(idx.slice()), "{file} a{idx:?}");
        }
        // Stored doubles stay f64, uint16 stays uint16; other 8- and 16-bit integers and
        // singles are held as f32 (exact).
        assert!(matches!(a.data, mat::MatValues::F64(_)), "{file}");
        let cube = m.get("cube", file).unwrap();
        assert_eq!(cube.class, MatClass::Uint16);
        assert!(matches!(cube.data, mat::MatValues::U16(_)), "{file}");
        assert_eq!(cube.data.held_bytes(), 3 * 4 * 5 * 2);
        assert_eq!(cube.data.shape(), &[3, 4, 5]);
        for (idx, &v) in cube.data.to_f64().indexed_iter() {
            assert_eq!(v, fixture_value(idx.slice()).trunc(), "{file} cube{idx:?}");
        }
        let sgl = m.get("sgl", file).unwrap();
        assert_eq!(
            (sgl.class, sgl.data.shape()),
            (MatClass::Single, &[4, 2][..])
        );
        for (idx, &v) in sgl.data.to_f64().indexed_iter() {
            assert_eq!(v, fixture_value(idx.slice()), "{file} sgl{idx:?}");
        }
        let vec = m.get("vec", file).unwrap();
        assert_eq!((vec.class, vec.data.shape()), (MatClass::Int8, &[1, 7][..]));
        let want: Vec<f64> = (-3..4).map(f64::from).collect();
        assert_eq!(vec.data.to_f64().iter().copied().collect::<Vec<_>>(), want);
        // Struct and char variables are skipped, and named when asked for.
        let skipped: Vec<&str> = m.skipped.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(skipped, ["st", "txt"], "{file}");
        let e = m.get("st", file).unwrap_err().to_string();
        assert!(e.contains("'st' is a struct"), "{e}");
        let e = m.get("nope", file).unwrap_err().to_string();
        assert!(e.contains("missing") && e.contains("cube"), "{e}");
    }
}

/// `be` in a big-endian file, `le` otherwise.
fn in_order<const N: usize>(big: bool, be: [u8; N], le: [u8; N]) -> [u8; N] {
    if big { be } else { le }
}

#[test]
fn mat_doubles_stored_as_small_ints_and_small_elements() {
    for big in [false, true] {
        let mut w = MatWriter::new(big);
        // 1x3 double stored as 3 uint8 in a small element.
        w.matrix("u", &[1, 3], 2, &[7, 8, 250], true);
        // 2x2 double stored as int16, column-major: [[-1, 3], [2, -4]].
        let vals: [i16; 4] = [-1, 2, 3, -4];
        let raw: Vec<u8> = vals
            .iter()
            .flat_map(|v| in_order(big, v.to_be_bytes(), v.to_le_bytes()))
            .collect();
        w.matrix("m", &[2, 2], 3, &raw, false);
        // 1x1x2 double stored as doubles.
        let raw: Vec<u8> = [0.25f64, -1e300]
            .iter()
            .flat_map(|v| in_order(big, v.to_be_bytes(), v.to_le_bytes()))
            .collect();
        w.matrix("d3", &[1, 1, 2], 9, &raw, false);
        // 1x70001 double stored as uint16 (more values than one decoding chunk of 65536).
        let n16 = 70_001;
        let v16: Vec<u16> = (0..n16).map(|i| ((i * 7919) % 65_536) as u16).collect();
        let raw: Vec<u8> = v16
            .iter()
            .flat_map(|v| in_order(big, v.to_be_bytes(), v.to_le_bytes()))
            .collect();
        w.matrix("w16", &[1, n16], 4, &raw, false);
        let m = mat::parse_mat(&w.out, "w.mat").unwrap();
        let w16 = m.get("w16", "w").unwrap();
        let mat::MatValues::U16(a) = &w16.data else {
            panic!("uint16 held as {:?}", w16.data.shape());
        };
        assert!(a.iter().eq(v16.iter()), "big endian: {big}");
        let u = m.get("u", "w").unwrap();
        assert_eq!(u.class, MatClass::Double);
        // A double stored as uint8 is exact in f32, and held so.
        assert!(matches!(u.data, mat::MatValues::F32(_)));
        assert_eq!(
            u.data.to_f64().iter().copied().collect::<Vec<_>>(),
            [7.0, 8.0, 250.0]
        );
        let mm = m.get("m", "w").unwrap();
        let mv = mm.data.to_f64();
        assert_eq!(
            (mv[[0, 0]], mv[[1, 0]], mv[[0, 1]], mv[[1, 1]]),
            (-1.0, 2.0, 3.0, -4.0),
            "big endian: {big}"
        );
        let d3 = m.get("d3", "w").unwrap();
        assert!(matches!(d3.data, mat::MatValues::F64(_)));
        assert_eq!(d3.data.shape(), &[1, 1, 2]);
        let dv = d3.data.to_f64();
        assert_eq!((dv[[0, 0, 0]], dv[[0, 0, 1]]), (0.25, -1e300));
    }
    // Element count disagreeing with the dimensions.
    let mut w = MatWriter::new(false);
    w.matrix("bad", &[2, 3], 2, &[1, 2, 3], true);
    let e = mat::parse_mat(&w.out, "w.mat").unwrap_err().to_string();
    assert!(e.contains("'bad'") && e.contains("6 elements"), "{e}");
    // Complex arrays are refused by name.
    let mut w = MatWriter::new(false);
    w.matrix("z", &[1, 1], 2, &[1], true);
    let flags_at = 128 + 8 + 8; // matrix tag, flags tag
    w.out[flags_at + 1] |= 0x08; // complex bit 0x800 of the flags word (little endian)
    let e = mat::parse_mat(&w.out, "w.mat").unwrap_err().to_string();
    assert!(e.contains("'z' is complex"), "{e}");
}

#[test]
fn mat_truncated_and_corrupted_files_are_errors() {
    for file in ["mat_plain.mat", "mat_zlib.mat", "lct_small.mat"] {
        let good = fs::read(data(file)).unwrap();
        let full = mat::parse_mat(&good, "t.mat").unwrap();
        let mut errors = 0;
        // Every cut point inside an element: an error, never a panic. (A cut exactly between
        // two elements is a valid shorter file.)
        for n in 0..good.len() {
            match mat::parse_mat(&good[..n], "t.mat") {
                Err(e) => {
                    errors += 1;
                    assert!(e.to_string().starts_with("t.mat: "), "{e}");
                }
                // Only at element boundaries: then it is a prefix of the full file.
                Ok(m) => assert_eq!(m.variables[..], full.variables[..m.variables.len()]),
            }
        }
        assert!(errors > good.len() / 2, "{file}: {errors} errors");
        // Deterministic random byte flips: no panic, no huge allocation.
        let mut s = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..3000 {
            let mut b = good.clone();
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let pos = 128 + (s as usize % (good.len() - 128));
            b[pos] = (s >> 32) as u8;
            let _ = mat::parse_mat(&b, "t.mat");
        }
    }
    let e = mat::parse_mat(b"MATLAB 5.0 MAT-file", "x.mat")
        .unwrap_err()
        .to_string();
    assert!(e.contains("shorter than the 128-byte header"), "{e}");
}

#[test]
fn mat_v73_is_refused_with_advice() {
    let mut b =
        b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: x HDF5 schema 1.00 .".to_vec();
    b.resize(512, b' ');
    b.extend_from_slice(mat::HDF5_SIGNATURE);
    b.resize(1024, 0);
    let e = mat::parse_mat(&b, "v73.mat").unwrap_err().to_string();
    assert!(
        e.contains("MAT v7.3") && e.contains("HDF5") && e.contains("-v7"),
        "{e}"
    );
}

#[test]
fn lct_small_fixture_orientation_and_bin() {
    let p = data("lct_small.mat");
    let c = capture::read_capture(&p, &ReadOptions::default()).unwrap();
    assert_eq!(c.format, CaptureFormat::LctMat);
    // rect_data (x, y, t) = (4, 3, 16) -> (ny, nx, nt) = (3, 4, 16).
    assert_eq!(c.data.dim(), (3, 4, 16));
    assert!(close(c.wall.x.spacing(), 0.6 / 3.0) && close(c.wall.y.spacing(), 0.6 / 2.0));
    assert!(close(c.wall.x.start(), -0.3) && close(c.wall.y.coord(2), 0.3));
    assert_eq!(c.time_source, TimeSource::File);
    assert!(close(c.bin_m, 8e-12 * C_M_PER_S), "{}", c.bin_m);
    assert_eq!(c.acquisition, Acquisition::Confocal);
    // rect_data(x, y, 5+x+y) = 10(x+1) + y (0-based); data[iy, ix] = rect(3-ix, 2-iy).
    for ((iy, ix, b), &v) in c.data.indexed_iter() {
        let (x, y) = (3 - ix, 2 - iy);
        let want = if b == 5 + x + y {
            (10 * (x + 1) + y) as f32
        } else {
            0.0
        };
        assert_eq!(v, want, "[{iy}, {ix}, {b}]");
    }
    // A flag is used over the file's own value (the caller says what the file holds: a
    // release whose stored unit is wrong is read right), and the difference is warned about.
    let opts = ReadOptions {
        bin_width: Some(TimeValue {
            value: 1e-12,
            unit: TimeUnit::Seconds,
        }),
        ..ReadOptions::default()
    };
    let c2 = capture::read_capture(&p, &opts).unwrap();
    assert!(close(c2.bin_m, 1e-12 * C_M_PER_S));
    assert_eq!(c2.time_source, TimeSource::Flag);
    assert!(
        capture::warnings(&c2.notes).any(|n| n.contains("--bin-width") && n.contains("file's")),
        "{:?}",
        c2.notes
    );
    let t = c.into_transient().unwrap();
    assert_eq!(t.nt(), 16);
}

#[test]
fn lct_bad_files_give_clear_errors() {
    let o = ReadOptions::default();
    let e = capture::read_capture(&data("lct_nowidth.mat"), &o)
        .unwrap_err()
        .to_string();
    assert!(e.contains("width") && e.contains("--wall-size"), "{e}");
    let e = capture::read_capture(&data("lct_2d.mat"), &o)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'rect_data' has shape [4, 3]") && e.contains("3 non-empty"),
        "{e}"
    );
    let e = capture::read_capture(&data("lct_nan.mat"), &o).unwrap_err();
    // rect_data(1, 2, 3) (0-based x=1, y=2) -> iy = 3-1-2 = 0, ix = 4-1-1 = 2.
    assert!(matches!(&e, CaptureError::Core { .. }), "{e}");
    let s = e.to_string();
    assert!(s.contains("NaN") && s.contains("[0, 2, 3]"), "{s}");
    // Too large for the caller's limit: refused before allocating (here already the MAT
    // reader's decompression buffer, 464 bytes, is above it).
    let small = ReadOptions {
        max_bytes: 100,
        ..ReadOptions::default()
    };
    let e = capture::read_capture(&data("lct_small.mat"), &small)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("needs about") && e.contains("limit of 100"),
        "{e}"
    );
}

#[test]
fn real_lct_capture() {
    let p = Path::new(LCT_FILE);
    let raw = mat::read_mat(p).unwrap();
    let rect = raw.get("rect_data", LCT_FILE).unwrap();
    // Class double, stored on disk as miUINT16 (MATLAB's lossless narrowing; scipy reports the
    // stored type, uint16).
    println!(
        "LCT rect_data: class {}, shape {:?}",
        rect.class.name(),
        rect.data.shape()
    );
    assert!(matches!(rect.class, MatClass::Double | MatClass::Uint16));
    assert_eq!(rect.data.shape(), &[64, 64, 2048]);
    let rect_values = rect.data.to_f64();
    assert!(
        rect_values
            .iter()
            .all(|&v| v >= 0.0 && v == v.trunc() && v <= 65535.0)
    );
    let c = capture::read_capture(p, &ReadOptions::default()).unwrap();
    assert_eq!(c.data.dim(), (64, 64, 2048));
    assert!(close(c.wall.x.spacing(), 0.7 / 63.0) && close(c.wall.x.start(), -0.35));
    assert_eq!(c.time_source, TimeSource::Default);
    assert!(close(c.bin_m, 4e-12 * C_M_PER_S));
    assert!(c.notes.iter().any(|n| n.contains("format default 4 ps")));
    // Orientation, element by element on a sparse sample.
    for iy in (0..64).step_by(7) {
        for ix in (0..64).step_by(5) {
            for b in (0..2048).step_by(97) {
                assert_eq!(
                    c.data[[iy, ix, b]] as f64,
                    rect_values[[63 - ix, 63 - iy, b]],
                    "[{iy}, {ix}, {b}]"
                );
            }
        }
    }
    let resp = capture::time_response(&c.data);
    let total: f64 = resp.iter().sum();
    let (peak_all, _) = argmax(&resp);
    let (peak_late, peak_val) = argmax(&resp[LCT_Z_TRIM..]);
    let peak_late = peak_late + LCT_Z_TRIM;
    let depth = c.t0_m + peak_late as f64 * c.bin_m / 2.0;
    let direct: f64 = resp[..LCT_Z_TRIM].iter().sum();
    println!(
        "LCT: total counts {total}, direct (< bin {LCT_Z_TRIM}) {:.1} %, peak of the summed \
         response at bin {peak_all}, after the trim at bin {peak_late} ({peak_val} counts, \
         confocal depth {depth:.3} m)",
        100.0 * direct / total
    );
    assert!(total > 0.0);
    assert!(
        peak_all < LCT_Z_TRIM,
        "the direct bounce dominates the raw response"
    );
    assert!(
        peak_late > LCT_Z_TRIM + 10,
        "hidden-scene peak after the trimmed region"
    );
    // README: the letter is at about 0.5 m.
    assert!((0.3..0.8).contains(&depth), "depth {depth}");
    let s = c.describe(128);
    println!("{}", serde_json::to_string(&s).unwrap());
    assert_eq!(s.shape, [64, 64, 2048]);
    assert_eq!(s.total_counts, Some(total));
    assert_eq!(s.data_bytes, 64 * 64 * 2048 * 4);
    let t = c.into_transient().unwrap();
    assert_eq!(t.total(), total);
}

#[test]
fn real_lct_capture_respects_the_memory_limit_while_reading() {
    // rect_data is 64·64·2048 values: 64 MiB as the reader's f64, 32 MiB as the f32 capture.
    let f64_bytes = 64 * 64 * 2048 * 8u64;
    let e = mat::read_mat_limited(Path::new(LCT_FILE), f64_bytes - 1).unwrap_err();
    // The limit bounds everything held at once: the file's bytes, the inflated element and the
    // f64 copy of rect_data.
    let file_len = fs::metadata(LCT_FILE).unwrap().len();
    let total = match e {
        mat::MatError::TooLarge { needed_bytes, .. } => needed_bytes,
        ref other => panic!("{other}"),
    };
    assert!(total >= f64_bytes + file_len, "{e}");
    assert!(e.to_string().contains("rect_data"), "{e}");
    assert!(e.to_string().contains("already held"), "{e}");
    assert!(mat::read_mat_limited(Path::new(LCT_FILE), total - 1).is_err());
    let limited = ReadOptions {
        max_bytes: 40 << 20,
        ..ReadOptions::default()
    };
    let e = capture::read_capture(Path::new(LCT_FILE), &limited).unwrap_err();
    assert!(e.to_string().contains("above the limit"), "{e}");
    // At the total exactly, the read goes through.
    assert!(mat::read_mat_limited(Path::new(LCT_FILE), total).is_ok());
}

fn argmax(v: &[f64]) -> (usize, f64) {
    v.iter().copied().enumerate().fold(
        (0, f64::NEG_INFINITY),
        |a, (i, x)| if x > a.1 { (i, x) } else { a },
    )
}

#[test]
fn npy_json_round_trip_and_u16_fixture() {
    let c = capture::read_capture(&data("u16_capture.npy"), &ReadOptions::default()).unwrap();
    assert_eq!(c.format, CaptureFormat::NpyJson);
    assert_eq!(c.data.dim(), (2, 3, 4));
    for (idx, &v) in c.data.indexed_iter() {
        assert_eq!(v as f64, fixture_value(&[idx.0, idx.1, idx.2]).trunc());
    }
    assert!(close(c.bin_m, 2e-12 * C_M_PER_S) && close(c.t0_m, 1e-9 * C_M_PER_S));
    assert!(close(c.wall.x.spacing(), 0.01) && close(c.wall.y.spacing(), 0.02));
    assert_eq!((c.wall.x.center(), c.wall.y.center()), (0.1, -0.2));
    assert_eq!(
        c.acquisition,
        Acquisition::NonConfocal {
            laser: [0.1, 0.2, 0.0]
        }
    );
    let dir = TempDir::new("rt");
    let p = dir.0.join("cap.npy");
    let mut c2 = c.clone();
    c2.notes = vec!["round trip".into()];
    capture::write_npy_capture(&p, &c2).unwrap();
    let back = capture::read_capture(&p, &ReadOptions::default()).unwrap();
    assert_eq!(back, c2);
    // The LCT fixture round-trips too (confocal, square spacing).
    let l = capture::read_capture(&data("lct_small.mat"), &ReadOptions::default()).unwrap();
    let q = dir.0.join("lct.npy");
    capture::write_npy_capture(&q, &l).unwrap();
    let back = capture::read_capture(&q, &ReadOptions::default()).unwrap();
    // serde_json's float parsing may differ from the written value in the last bit.
    assert_eq!(back.data, l.data);
    assert!(close(back.wall.x.spacing(), l.wall.x.spacing()) && close(back.bin_m, l.bin_m));
    assert_eq!(back.acquisition, Acquisition::Confocal);
    let side = fs::read_to_string(dir.0.join("lct.json")).unwrap();
    assert!(
        side.contains("\"dx_m\"") && side.contains("\"confocal\""),
        "{side}"
    );
}

#[test]
fn npy_bad_sidecars() {
    let dir = TempDir::new("bad");
    let p = dir.0.join("c.npy");
    fs::copy(data("u16_capture.npy"), &p).unwrap();
    let side = dir.0.join("c.json");
    let o = ReadOptions::default();
    let e = capture::read_capture(&p, &o).unwrap_err().to_string();
    assert!(e.contains("c.json") && e.contains("sidecar"), "{e}");
    let good = fs::read_to_string(data("u16_capture.json")).unwrap();
    let cases = [
        (good.replace("\"s\"", "\"ps\""), "unknown variant"),
        (
            good.replace("\"nx\": 3", "\"nx\": 3, \"nz\": 1"),
            "unknown field",
        ),
        (good.replace("\"nx\": 3", "\"nx\": 4"), "shape mismatch"),
        (
            good.replace("\"bin\": 2e-12", "\"bin\": -2e-12"),
            "time.bin",
        ),
        (
            good.replace("\"dy_m\": 0.02", "\"spacing_m\": 0.02"),
            "either \"spacing_m\"",
        ),
        (
            good.replace("{ \"laser_m\": [0.1, 0.2, 0.0] }", "\"exhaustive\""),
            "acquisition \"exhaustive\"",
        ),
        ("{".to_string(), "bad sidecar"),
    ];
    for (text, needle) in cases {
        fs::write(&side, &text).unwrap();
        let e = capture::read_capture(&p, &o).unwrap_err().to_string();
        assert!(e.contains(needle), "{needle}: {e}");
    }
}

#[test]
fn dispatch_on_content_not_extension() {
    let dir = TempDir::new("disp");
    let p = dir.0.join("capture.dat");
    fs::copy(data("lct_small.mat"), &p).unwrap();
    let c = capture::read_capture(&p, &ReadOptions::default()).unwrap();
    assert_eq!(c.format, CaptureFormat::LctMat);
    let q = dir.0.join("junk.mat");
    fs::write(&q, b"hello world").unwrap();
    let e = capture::read_capture(&q, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown capture format"), "{e}");
    #[cfg(not(feature = "hdf5"))]
    {
        let e = read_fake_hdf5(&dir);
        assert!(
            e.contains("--features hdf5") && e.contains("libhdf5"),
            "{e}"
        );
    }
}

/// The error of reading `x.hdf5` in `dir`: the HDF5 signature followed by zeros.
fn read_fake_hdf5(dir: &TempDir) -> String {
    let h = dir.0.join("x.hdf5");
    let mut b = mat::HDF5_SIGNATURE.to_vec();
    b.resize(64, 0);
    fs::write(&h, b).unwrap();
    capture::read_capture(&h, &ReadOptions::default())
        .unwrap_err()
        .to_string()
}

#[test]
fn describe_reports_geometry_and_memory() {
    let c = capture::read_capture(&data("u16_capture.npy"), &ReadOptions::default()).unwrap();
    let s = c.describe(10);
    assert_eq!(s.shape, [2, 3, 4]);
    assert_eq!(s.acquisition, "non-confocal");
    assert_eq!(s.laser_m, Some([0.1, 0.2, 0.0]));
    assert!(close(s.wall.x_range_m[0], 0.1 - 0.01) && close(s.wall.y_range_m[1], -0.2 + 0.01));
    assert!(close(s.time.range_m[1], c.t0_m + 3.0 * c.bin_m));
    assert_eq!(
        s.reconstruction_bytes,
        capture::reconstruction_bytes(2, 3, 4, 10)
    );
    // Formula: 4·10·6 + 16·3·6 + 48·4·6.
    assert_eq!(capture::reconstruction_bytes(2, 3, 4, 10), 240 + 288 + 1152);
    let j = serde_json::to_value(&s).unwrap();
    assert_eq!(j["time"]["source"], "file");
}

#[cfg(feature = "hdf5")]
#[test]
fn a_corrupt_hdf5_file_is_a_clear_error() {
    let dir = TempDir::new("h5");
    let e = read_fake_hdf5(&dir);
    // A signature followed by zeros is no HDF5 file: the error says so and how to convert
    // layouts the readers do not know.
    assert!(
        e.contains("cannot open as HDF5") && e.contains("NPY + JSON"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------------------
// Metadata without the counts

/// `read_capture_meta` agrees with the metadata of `read_capture` on every fixture of every
/// format (the real LCT capture included): same shape, wall, time axis, acquisition and notes;
/// its read estimate covers at least the f32 counts. Where the full read fails on the metadata,
/// the metadata reader fails too, naming the file; where it fails on the counts (NaN), the
/// metadata reader succeeds.
#[test]
fn metadata_agrees_with_the_full_read_for_every_fixture() {
    let mut files: Vec<PathBuf> = fs::read_dir(data(""))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let e = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            e == "mat" || e == "npy" || (cfg!(feature = "hdf5") && e == "hdf5")
        })
        .collect();
    files.sort();
    files.push(PathBuf::from(LCT_FILE));
    let opts = ReadOptions::default();
    let mut agreed = 0;
    for p in &files {
        let full = capture::read_capture(p, &opts);
        let meta = capture::read_capture_meta(p, &opts);
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        match (&full, &meta) {
            (Ok(c), Ok(m)) => {
                let want = c.meta();
                assert_eq!(m.format, want.format, "{name}");
                assert_eq!(m.shape, want.shape, "{name}");
                assert_eq!(m.wall, want.wall, "{name}");
                assert_eq!((m.t0_m, m.bin_m), (want.t0_m, want.bin_m), "{name}");
                assert_eq!(m.time_source, want.time_source, "{name}");
                assert_eq!(m.acquisition, want.acquisition, "{name}");
                assert_eq!(m.notes, want.notes, "{name}");
                assert!(m.read_bytes >= want.data_bytes(), "{name}");
                let s = m.describe(8, None);
                let mut f = c.describe(8);
                assert!(f.total_counts.is_some());
                f.total_counts = None;
                f.read_bytes = s.read_bytes;
                assert_eq!(s, f, "{name}");
                agreed += 1;
            }
            (Err(e), Err(me)) => {
                println!("{name}: both refuse: {e} / {me}");
                assert!(me.to_string().contains(&name), "{me}");
            }
            (Err(e), Ok(_)) => {
                println!("{name}: the counts are refused, the metadata is not: {e}");
                assert!(e.to_string().contains("NonFinite") || e.to_string().contains("NaN"));
            }
            (Ok(_), Err(me)) => panic!("{name}: read whole but its metadata is refused: {me}"),
        }
    }
    println!("{agreed} of {} fixtures agree", files.len());
    assert!(
        agreed >= if cfg!(feature = "hdf5") { 9 } else { 3 },
        "{agreed}"
    );
}

/// The NPY metadata comes from the header and the file's length: a prefix of the file is
/// enough, and a length that disagrees with the shape or the sidecar's record is refused.
#[test]
fn npy_metadata_reads_only_the_header() {
    let dir = TempDir::new("npymeta");
    let p = dir.0.join("c.npy");
    let c = capture::read_capture(&data("u16_capture.npy"), &ReadOptions::default()).unwrap();
    capture::write_npy_capture(&p, &c).unwrap();
    let bytes = fs::read(&p).unwrap();
    let side = fs::read_to_string(capture::sidecar_path(&p)).unwrap();
    let opts = ReadOptions::default();
    let len = bytes.len() as u64;
    // The header alone (128 bytes here) with the file's length.
    let m = capture::parse_npy_meta(&bytes[..128], len, &side, &p, &opts).unwrap();
    assert_eq!(m.shape, [2, 3, 4]);
    assert_eq!(m.read_bytes, len + 2 * 3 * 4 * 4);
    assert!(m.data_source.contains("(2, 3, 4)"), "{}", m.data_source);
    // One byte more or less than the sidecar recorded.
    for l in [len - 1, len + 1] {
        let e = capture::parse_npy_meta(&bytes[..128], l, &side, &p, &opts)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("c.json") && e.contains("different NPY file"),
            "{e}"
        );
    }
    // Without the record, the shape's length is checked instead.
    let mut v: serde_json::Value = serde_json::from_str(&side).unwrap();
    v.as_object_mut().unwrap().remove("npy");
    let hand = v.to_string();
    for l in [len - 4, len + 4] {
        let e = capture::parse_npy_meta(&bytes[..128], l, &hand, &p, &opts)
            .unwrap_err()
            .to_string();
        println!("{e}");
        assert!(e.contains("c.npy") && e.contains("24 elements"), "{e}");
    }
    // A header that does not end within the bytes read is refused, not read further.
    let e = capture::parse_npy_meta(&bytes[..20], 2 << 20, &hand, &p, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("does not end within the first 20 bytes"), "{e}");
}

/// The MAT header scan reads dims and classes without the data, inflating a compressed
/// element only as far as its header; small variables carry their values.
#[test]
fn mat_headers_without_the_data() {
    for f in ["mat_plain.mat", "mat_zlib.mat", "lct_small.mat"] {
        let full = mat::read_mat(&data(f)).unwrap();
        let h = mat::read_mat_headers(&data(f)).unwrap();
        let want = full.headers(h.file_bytes);
        assert_eq!(h.arrays, want.arrays, "{f}");
        assert_eq!(h.skipped, want.skipped, "{f}");
        assert_eq!(h.header_text, want.header_text, "{f}");
    }
    let h = mat::read_mat_headers(Path::new(LCT_FILE)).unwrap();
    let v = h.get("rect_data", "lct").unwrap();
    assert_eq!(v.dims, [64, 64, 2048]);
    assert!(v.values.is_none());
    assert!(h.largest_inflated > 64 * 64 * 2048);
    assert_eq!(
        h.get("width", "lct").unwrap().values.as_deref(),
        Some(&[0.35][..])
    );
}

// ---- Captures as other labs ship them (issue 13): names, geometry, units, orientation ------

/// `sig` of MATLAB size (n1, n2, nt) with `sig(i, j, b) = 100 i + 10 j + b` (0-based), stored
/// column-major, plus the extra variables `extra` adds.
fn lab_mat(path: &Path, var: &str, dims: [usize; 3], extra: impl FnOnce(&mut MatWriter)) {
    let [n1, n2, nt] = dims;
    let mut vals = Vec::with_capacity(n1 * n2 * nt);
    for b in 0..nt {
        for j in 0..n2 {
            for i in 0..n1 {
                vals.push((100 * i + 10 * j + b) as f64);
            }
        }
    }
    let mut w = MatWriter::new(false);
    w.double(var, &dims, &vals);
    extra(&mut w);
    w.write(path);
}

fn warnings_of(notes: &[String]) -> Vec<&str> {
    capture::warnings(notes).collect()
}

#[test]
fn mat_with_other_names_reads_with_its_geometry_and_inferred_unit() {
    let t = TempDir::new("lab-names");
    let p = t.path("sig.mat");
    lab_mat(&p, "sig", [4, 3, 16], |w| {
        w.double("wall_size", &[1, 1], &[0.3]);
        w.double("timeRes", &[1, 1], &[32.0]);
        w.double("camera_pos", &[1, 3], &[0.0, 0.1, 1.0]);
        w.double("unrelated", &[1, 1], &[7.0]);
    });
    let c = capture::read_capture(&p, &ReadOptions::default()).unwrap();
    assert_eq!(c.data.dim(), (3, 4, 16));
    // wall_size is the distance between the outermost points: 0.3 m over 3 gaps.
    assert!(close(c.wall.x.spacing(), 0.1) && close(c.wall.x.start(), -0.15));
    // timeRes = 32 read as picoseconds, and said so.
    assert!(close(c.bin_m, 32e-12 * C_M_PER_S), "{}", c.bin_m);
    assert_eq!(c.time_source, TimeSource::File);
    let w = warnings_of(&c.notes);
    assert!(
        w.iter()
            .any(|w| w.contains("'timeRes' = 32 read as picoseconds")),
        "{w:?}"
    );
    // The unused position is named; a name that looks like neither is not.
    assert!(w.iter().any(|w| w.contains("'camera_pos'")), "{w:?}");
    assert!(!w.iter().any(|w| w.contains("unrelated")), "{w:?}");
    // LCT orientation: data[iy, ix, b] = sig(n1-1-ix, n2-1-iy, b).
    for ((iy, ix, b), &v) in c.data.indexed_iter() {
        assert_eq!(v as usize, 100 * (3 - ix) + 10 * (2 - iy) + b);
    }
    // The metadata reader says the same without the counts.
    let m = capture::read_capture_meta(&p, &ReadOptions::default()).unwrap();
    assert_eq!((m.shape, m.wall, m.bin_m), ([3, 4, 16], c.wall, c.bin_m));
    assert_eq!(m.notes, c.notes);
    // timeRes in seconds, as other releases store it.
    lab_mat(&p, "sig", [4, 3, 16], |w| {
        w.double("width", &[1, 1], &[0.15]);
        w.double("timeRes", &[1, 1], &[32e-12]);
    });
    let c = capture::read_capture(&p, &ReadOptions::default()).unwrap();
    assert!(close(c.bin_m, 32e-12 * C_M_PER_S));
    assert!(close(c.wall.x.spacing(), 0.1));
    // Neither seconds nor picoseconds: refused, naming the flag.
    lab_mat(&p, "sig", [4, 3, 16], |w| {
        w.double("width", &[1, 1], &[0.15]);
        w.double("timeRes", &[1, 1], &[1e-3]);
    });
    let e = capture::read_capture_meta(&p, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("timeRes") && e.contains("--bin-width"), "{e}");
}

#[test]
fn mat_variable_is_found_or_named() {
    let t = TempDir::new("lab-var");
    let p = t.path("c.mat");
    // The only 3-D variable, whatever its name.
    lab_mat(&p, "histogram", [2, 2, 8], |w| {
        w.double("width", &[1, 1], &[0.5]);
        w.double("deltaT", &[1, 1], &[4e-12]);
    });
    let c = capture::read_capture(&p, &ReadOptions::default()).unwrap();
    assert_eq!(c.data.dim(), (2, 2, 8));
    // Two 3-D variables and no known name: --var is asked for, and both are listed.
    lab_mat(&p, "a3", [2, 2, 8], |w| {
        w.double("b3", &[2, 2, 4], &[1.0; 16]);
        w.double("width", &[1, 1], &[0.5]);
    });
    let e = capture::read_capture_meta(&p, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--var") && e.contains("a3") && e.contains("b3"),
        "{e}"
    );
    let opts = |v: &str| ReadOptions {
        var: Some(v.to_string()),
        ..ReadOptions::default()
    };
    let c = capture::read_capture(&p, &opts("b3")).unwrap();
    assert_eq!(c.data.dim(), (2, 2, 4));
    assert!(c.data.iter().all(|&v| v == 1.0));
    let e = capture::read_capture(&p, &opts("nope"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--var nope") && e.contains("a3 [2, 2, 8]"),
        "{e}"
    );
    let e = capture::read_capture(&p, &opts("width"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected 3 non-empty axes"), "{e}");
}

#[test]
fn geometry_and_bin_width_flags_fill_in_and_override() {
    let t = TempDir::new("lab-geom");
    let p = t.path("c.mat");
    lab_mat(&p, "meas", [5, 5, 8], |_| {});
    // No size in the file: an error that names the flags; the flag fills it in.
    let e = capture::read_capture_meta(&p, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--wall-size") && e.contains("--spacing"), "{e}");
    let with = |g: Geometry| ReadOptions {
        geometry: Some(g),
        ..ReadOptions::default()
    };
    for g in [
        Geometry::Spacing(0.05),
        Geometry::WallSize(0.2),
        Geometry::HalfWidth(0.1),
    ] {
        let m = capture::read_capture_meta(&p, &with(g)).unwrap();
        assert!(
            close(m.wall.x.spacing(), 0.05),
            "{g:?}: {}",
            m.wall.x.spacing()
        );
        // No bin width anywhere: the LCT default, as a warning, not a silent note.
        let w = warnings_of(&m.notes);
        assert!(w.iter().any(|w| w.contains("format default 4 ps")), "{w:?}");
    }
    // A scan of 5 x 3 points: a spacing is that spacing on both axes; a size is the same
    // extent on both (LCT's linspace(-w, w, N) per axis).
    lab_mat(&p, "meas", [5, 3, 8], |_| {});
    let m = capture::read_capture_meta(&p, &with(Geometry::Spacing(0.05))).unwrap();
    assert!(close(m.wall.x.spacing(), 0.05) && close(m.wall.y.spacing(), 0.05));
    let m = capture::read_capture_meta(&p, &with(Geometry::HalfWidth(0.1))).unwrap();
    assert!(close(m.wall.x.spacing(), 0.05) && close(m.wall.y.spacing(), 0.1));
    assert!(close(m.wall.y.start(), -0.1) && close(m.wall.x.coord(4), 0.1));
    // A file value and a differing flag: the flag is used, and the difference said.
    lab_mat(&p, "meas", [5, 5, 8], |w| {
        w.double("width", &[1, 1], &[0.1]);
        w.double("bin_resolution", &[1, 1], &[4e-12]);
    });
    let opts = ReadOptions {
        geometry: Some(Geometry::Spacing(0.1)),
        bin_width: Some(TimeValue {
            value: 32e-12,
            unit: TimeUnit::Seconds,
        }),
        ..ReadOptions::default()
    };
    let c = capture::read_capture(&p, &opts).unwrap();
    assert!(close(c.wall.x.spacing(), 0.1));
    assert!(close(c.bin_m, 32e-12 * C_M_PER_S));
    assert_eq!(c.time_source, TimeSource::Flag);
    let w = warnings_of(&c.notes);
    assert!(
        w.iter()
            .any(|w| w.contains("--spacing 0.1 m") && w.contains("'width'")),
        "{w:?}"
    );
    assert!(w.iter().any(|w| w.contains("--bin-width")), "{w:?}");
    // Equal values: nothing to warn about.
    let same = ReadOptions {
        geometry: Some(Geometry::HalfWidth(0.1)),
        ..ReadOptions::default()
    };
    let c = capture::read_capture(&p, &same).unwrap();
    assert!(warnings_of(&c.notes).is_empty(), "{:?}", c.notes);
}

#[test]
fn orientation_flags_move_counts_wall_and_laser() {
    let t = TempDir::new("orient");
    let p = t.path("c.npy");
    let (ny, nx, nt) = (2, 3, 4);
    let data =
        ndarray::Array3::from_shape_fn((ny, nx, nt), |(i, j, b)| (100 * i + 10 * j + b) as f32);
    let wall = nlos_core::Grid2::new(
        nlos_core::Grid1::new(nx, 0.1, 0.5).unwrap(),
        nlos_core::Grid1::new(ny, 0.2, -0.3).unwrap(),
    );
    let c0 = capture::CaptureFile {
        data: data.clone(),
        wall,
        t0_m: 0.0,
        bin_m: 0.01,
        time_source: TimeSource::File,
        acquisition: Acquisition::NonConfocal {
            laser: [0.45, -0.2, 0.0],
        },
        format: CaptureFormat::NpyJson,
        notes: vec![],
    };
    capture::write_npy_capture(&p, &c0).unwrap();
    let opts = ReadOptions {
        orientation: nlos_cli::io::layout::Orientation {
            transpose: true,
            flip_x: true,
            flip_y: true,
        },
        ..ReadOptions::default()
    };
    let c = capture::read_capture(&p, &opts).unwrap();
    assert_eq!(c.data.dim(), (nx, ny, nt));
    // Transposed, then both axes reversed: c[j', i', b] = data[ny-1-i', nx-1-j', b].
    for ((jj, ii, b), &v) in c.data.indexed_iter() {
        assert_eq!(v, data[[ny - 1 - ii, nx - 1 - jj, b]]);
    }
    assert!(close(c.wall.x.spacing(), 0.2) && close(c.wall.x.center(), -0.3));
    assert!(close(c.wall.y.spacing(), 0.1) && close(c.wall.y.center(), 0.5));
    // The laser: swapped to (-0.2, 0.45), then mirrored about the centres (-0.3, 0.5).
    let Acquisition::NonConfocal { laser } = c.acquisition else {
        panic!("{:?}", c.acquisition)
    };
    assert!(close(laser[0], -0.4) && close(laser[1], 0.55), "{laser:?}");
    assert!(c.notes.iter().any(|n| n.contains("--transpose")));
    let m = capture::read_capture_meta(&p, &opts).unwrap();
    assert_eq!(
        (m.shape, m.wall, m.acquisition),
        ([nx, ny, nt], c.wall, c.acquisition)
    );
    // A geometry flag is used over the sidecar's spacing (centre kept), and said so.
    let g = ReadOptions {
        geometry: Some(Geometry::Spacing(0.05)),
        ..ReadOptions::default()
    };
    let c = capture::read_capture(&p, &g).unwrap();
    assert!(close(c.wall.x.spacing(), 0.05) && close(c.wall.y.spacing(), 0.05));
    assert!(close(c.wall.x.center(), 0.5) && close(c.wall.y.center(), -0.3));
    assert!(
        capture::warnings(&c.notes)
            .any(|w| w.contains("--spacing 0.05 m") && w.contains("sidecar")),
        "{:?}",
        c.notes
    );
    // --var names a MAT variable only.
    let e = capture::read_capture(
        &p,
        &ReadOptions {
            var: Some("x".into()),
            ..ReadOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--var x") && e.contains("MAT files only"), "{e}");
}
