//! NPY files in every style NumPy writes (and a few hand-crafted headers NumPy reads), from
//! `tests/data/npy_styles/`, written by `tests/data/gen_npy_styles.py` with numpy itself; the
//! expected values come from the script's `npy_styles_manifest.json`, so no numpy is needed
//! here. Each file is read through both NPY readers that take its element type: the complex
//! reader (`npy::read_complex`) and the capture reader (`capture::read_capture`, f32), which
//! share one header parser. Also: headers NumPy refuses (or that only `ast.literal_eval`'s
//! leniency lets through) are refused by both readers with a message naming the file and field.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use ndarray::ArrayD;
use nlos_cli::io::capture::{self, ReadOptions};
use nlos_cli::io::npy::{self, NpyDtype};
use num_complex::Complex64;
use serde_json::Value;

use common::TempDir;

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

/// A confocal sidecar for a `(ny, nx, nt)` capture.
fn sidecar(ny: usize, nx: usize) -> String {
    format!(
        "{{\"wall\": {{\"nx\": {nx}, \"ny\": {ny}, \"spacing_m\": 0.01}}, \
         \"time\": {{\"unit\": \"m\", \"bin\": 0.001}}, \"acquisition\": \"confocal\"}}"
    )
}

fn dtype_of(name: &str) -> NpyDtype {
    match name {
        "float32" => NpyDtype::Float32,
        "float64" => NpyDtype::Float64,
        "complex64" => NpyDtype::Complex64,
        "complex128" => NpyDtype::Complex128,
        "uint8" => NpyDtype::UInt8,
        "int8" => NpyDtype::Int8,
        "uint16" => NpyDtype::UInt16,
        "int16" => NpyDtype::Int16,
        "uint32" => NpyDtype::UInt32,
        "int32" => NpyDtype::Int32,
        _ => panic!("manifest dtype {name} unknown to the test"),
    }
}

/// Expected values in C order as complex (real dtypes: imaginary part 0).
fn expected(entry: &Value) -> Vec<Complex64> {
    entry["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| match v {
            Value::Array(p) => Complex64::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()),
            x => Complex64::new(x.as_f64().unwrap(), 0.0),
        })
        .collect()
}

#[test]
fn every_numpy_style_reads_the_same_values_through_both_readers() {
    let manifest: Value = serde_json::from_str(
        &fs::read_to_string(data_dir().join("npy_styles_manifest.json")).unwrap(),
    )
    .unwrap();
    let files = manifest["files"].as_array().unwrap();
    let dir = TempDir::new("styles");
    let (mut complex_reads, mut capture_reads, mut fortran, mut by_numpy) = (0, 0, 0, 0);
    let mut versions = std::collections::BTreeSet::new();
    for entry in files {
        let file = entry["file"].as_str().unwrap();
        let path = data_dir().join("npy_styles").join(file);
        let dtype = dtype_of(entry["dtype"].as_str().unwrap());
        let shape: Vec<usize> = entry["shape"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d.as_u64().unwrap() as usize)
            .collect();
        let want = expected(entry);
        assert_eq!(want.len(), shape.iter().product::<usize>(), "{file}");
        fortran += usize::from(entry["fortran_order"].as_bool().unwrap());
        by_numpy += usize::from(entry["written_by"] == "numpy");
        versions.insert(entry["version"].to_string());

        // The parsed header agrees with what numpy reported.
        let bytes = fs::read(&path).unwrap();
        let all = [
            NpyDtype::Complex64,
            NpyDtype::Complex128,
            NpyDtype::Float32,
            NpyDtype::Float64,
            NpyDtype::UInt8,
            NpyDtype::Int8,
            NpyDtype::UInt16,
            NpyDtype::Int16,
            NpyDtype::UInt32,
            NpyDtype::Int32,
        ];
        let h = npy::parse_header(&bytes, file, &all).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(h.dtype, dtype, "{file}");
        assert_eq!(h.shape, shape, "{file}");
        assert_eq!(h.fortran_order, entry["fortran_order"], "{file}");

        // Complex reader: complex and float files, exact values, C order.
        if !dtype.to_string().contains("int") {
            let (a, got) = npy::read_complex(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(got, dtype, "{file}");
            assert_eq!(a.shape(), &shape[..], "{file}");
            assert!(a.is_standard_layout(), "{file}");
            assert_eq!(a.iter().copied().collect::<Vec<_>>(), want, "{file}");
            complex_reads += 1;
        } else {
            let e = npy::read_complex(&path).unwrap_err().to_string();
            assert!(e.contains("unsupported dtype"), "{file}: {e}");
        }

        // f32 reader (the capture reader's decoder): real files, values exact in f32 (the
        // float64 fixtures hold values that round to f32 like `as f32`).
        if !dtype.is_complex() {
            let (a, _) =
                npy::parse_array::<f32>(&bytes, file, u64::MAX).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(a.shape(), &shape[..], "{file}");
            let got: Vec<f32> = a.iter().copied().collect();
            let want32: Vec<f32> = want.iter().map(|z| z.re as f32).collect();
            assert_eq!(got, want32, "{file}");

            // The capture reader proper, from a file with its sidecar, for rank-3 files.
            if shape.len() == 3 {
                let p = dir.0.join(file);
                fs::copy(&path, &p).unwrap();
                fs::write(capture::sidecar_path(&p), sidecar(shape[0], shape[1])).unwrap();
                let c = capture::read_capture(&p, &ReadOptions::default())
                    .unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(c.data.shape(), &shape[..], "{file}");
                assert_eq!(c.data.iter().copied().collect::<Vec<_>>(), want32, "{file}");
                capture_reads += 1;
            }
        } else {
            let e = npy::parse_array::<f32>(&bytes, file, u64::MAX)
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with(&format!("{file}: unsupported dtype")) && e.contains("float32"),
                "{e}"
            );
        }
    }
    eprintln!(
        "{} fixtures ({by_numpy} written by numpy {}), {fortran} Fortran-ordered, versions \
         {versions:?}: {complex_reads} complex reads, {capture_reads} capture reads",
        files.len(),
        manifest["numpy_version"]
    );
    // The set covers what the brief asks for; a regenerated manifest must keep it.
    assert!(
        files.len() >= 60 && by_numpy >= 45 && fortran >= 20,
        "{}",
        files.len()
    );
    assert_eq!(versions.len(), 3, "{versions:?}");
    assert!(complex_reads >= 30 && capture_reads >= 35);
}

/// An NPY file with a hand-written header, padded like NumPy.
fn npy_file(header: &str, data: &[u8]) -> Vec<u8> {
    let mut h = header.as_bytes().to_vec();
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(b' ');
    }
    h.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(data);
    out
}

/// The errors of both readers (complex, capture with a matching sidecar) for one file.
fn both_errors(dir: &TempDir, tag: &str, bytes: &[u8]) -> [String; 2] {
    let p = dir.0.join(format!("{tag}.npy"));
    fs::write(&p, bytes).unwrap();
    fs::write(capture::sidecar_path(&p), sidecar(2, 3)).unwrap();
    let complex = match npy::read_complex(&p) {
        Ok((a, _)) => panic!("{tag}: complex reader accepted, shape {:?}", a.shape()),
        Err(e) => e.to_string(),
    };
    let capture = match capture::read_capture(&p, &ReadOptions::default()) {
        Ok(c) => panic!("{tag}: capture reader accepted, shape {:?}", c.data.shape()),
        Err(e) => e.to_string(),
    };
    for e in [&complex, &capture] {
        assert!(e.starts_with(&p.display().to_string()), "{tag}: {e}");
    }
    [complex, capture]
}

#[test]
fn headers_numpy_refuses_are_refused_by_both_readers() {
    let dir = TempDir::new("refuse");
    let data = [0u8; 2 * 3 * 4 * 4];
    let shape = "(2, 3, 4)";
    let cases = [
        // numpy: "fortran_order is not a valid bool: 1".
        (
            "fortran_one",
            format!("{{'descr': '<f4', 'fortran_order': 1, 'shape': {shape}}}"),
            "'fortran_order' must be True or False, got 1",
        ),
        (
            "fortran_typo",
            format!("{{'descr': '<f4', 'fortran_order': Flase, 'shape': {shape}}}"),
            "unexpected name 'Flase'",
        ),
        (
            "fortran_string",
            format!("{{'descr': '<f4', 'fortran_order': 'True', 'shape': {shape}}}"),
            "'fortran_order' must be True or False, got 'True'",
        ),
        (
            "duplicate_shape",
            format!("{{'descr': '<f4', 'fortran_order': False, 'shape': (9,), 'shape': {shape}}}"),
            "duplicate key 'shape'",
        ),
        (
            "duplicate_descr_double_quoted",
            format!(
                "{{\"descr\": \"<f4\", 'descr': '<f4', 'fortran_order': False, 'shape': {shape}}}"
            ),
            "duplicate key 'descr'",
        ),
        (
            "trailing_garbage",
            format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}}} junk"),
            "after the dictionary",
        ),
        (
            "trailing_comment",
            format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}}} # c"),
            "after the dictionary",
        ),
        (
            "shape_list",
            "{'descr': '<f4', 'fortran_order': False, 'shape': [2, 3, 4]}".to_string(),
            "invalid shape [2, 3, 4]: not a tuple",
        ),
        (
            "extra_key",
            format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, 'x': 1}}"),
            "unexpected key 'x'",
        ),
        (
            "missing_fortran",
            format!("{{'descr': '<f4', 'shape': {shape}}}"),
            "missing key 'fortran_order'",
        ),
        (
            "name_with_byte_order",
            format!("{{'descr': '<float32', 'fortran_order': False, 'shape': {shape}}}"),
            "unsupported dtype '<float32'",
        ),
        (
            "int64",
            format!("{{'descr': '<i8', 'fortran_order': False, 'shape': {shape}}}"),
            "unsupported dtype '<i8'",
        ),
    ];
    for (tag, header, needle) in cases {
        for e in both_errors(&dir, tag, &npy_file(&header, &data)) {
            assert!(e.contains(needle), "{tag}: {e:?} lacks {needle:?}");
        }
    }
    // Data bytes after the array (numpy's np.load would ignore them): refused, see npy.rs.
    let header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}}}");
    let mut long = data.to_vec();
    long.extend_from_slice(&[0; 4]);
    for e in both_errors(&dir, "trailing_data", &npy_file(&header, &long)) {
        assert!(e.contains("trailing data"), "{e}");
    }
    for e in both_errors(&dir, "truncated", &npy_file(&header, &data[..95])) {
        assert!(e.contains("truncated"), "{e}");
    }
}

#[test]
fn fortran_order_is_transposed_not_read_as_c_order() {
    // 'fortran_order': True with the bytes of arange(24) in column-major order: element
    // (i, j, k) of shape (2, 3, 4) is stored at i + 2 j + 6 k.
    let bytes_of = |fortran: bool| {
        let data: Vec<u8> = (0..24u16).flat_map(|v| v.to_le_bytes()).collect();
        let f = if fortran { "True" } else { "False" };
        npy_file(
            &format!("{{'descr': '<u2', 'fortran_order': {f}, 'shape': (2, 3, 4), }}"),
            &data,
        )
    };
    let dir = TempDir::new("fortran");
    let p = dir.0.join("f.npy");
    fs::write(&p, bytes_of(true)).unwrap();
    fs::write(capture::sidecar_path(&p), sidecar(2, 3)).unwrap();
    let c = capture::read_capture(&p, &ReadOptions::default()).unwrap();
    for ((i, j, k), &v) in c.data.indexed_iter() {
        assert_eq!(v, (i + 2 * j + 6 * k) as f32);
    }
    let (a, _): (ArrayD<f32>, _) = npy::parse_array(&bytes_of(false), "c", u64::MAX).unwrap();
    assert_eq!(a[[1, 2, 3]], 23.0);
    assert_eq!(c.data[[1, 2, 3]], 23.0);
    assert_eq!(c.data[[1, 0, 0]], 1.0);
    assert_eq!(a[[1, 0, 0]], 12.0);
}

#[test]
fn capture_reader_bounds_memory_before_allocating() {
    // A declared (2, 3, 2^40) float32 capture with 96 data bytes: refused as too large for the
    // limit or as truncated, never allocated.
    let header = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3, 1099511627776)}";
    let bytes = npy_file(header, &[0; 96]);
    let opts = ReadOptions {
        max_bytes: 1 << 20,
        ..ReadOptions::default()
    };
    let e = capture::parse_npy_capture(&bytes, &sidecar(2, 3), Path::new("big.npy"), &opts)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("big.npy") && e.contains("above the limit"),
        "{e}"
    );
    // Within the limit but truncated: the data length is checked before allocating.
    let header = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3, 1048576)}";
    let short = npy_file(header, &[0; 96]);
    let opts = ReadOptions::default();
    let e = capture::parse_npy_capture(&short, &sidecar(2, 3), Path::new("big.npy"), &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("big.npy") && e.contains("truncated"), "{e}");
    let e = npy::parse_array::<f32>(&bytes, "big.npy", u64::MAX)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("truncated: header says 6597069766656 elements"),
        "{e}"
    );
    // The limit applies to the decoded f32 array: 24 elements are 96 bytes.
    let small = npy_file(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3, 4)}",
        &[0; 192],
    );
    assert!(npy::parse_array::<f32>(&small, "s", 96).is_ok());
    let e = npy::parse_array::<f32>(&small, "s", 95)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "s: the array of 24 elements needs 96 bytes as float32, above the limit of 95 bytes"
    );
}
