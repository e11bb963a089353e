//! Bounded fuzzing of the file parsers (NPY header and data, MAT v5, the JSON sidecar of NPY
//! captures), as property tests that run in every `cargo test`:
//!
//! - the committed seed corpus under `tests/corpus/{npy,mat,sidecar}/` is replayed, each file
//!   as is and with every truncation;
//! - `proptest` generates valid inputs (which must round-trip exactly) and mutations of them
//!   (truncations, byte flips and insertions, random headers, huge declared shapes), a fixed
//!   number of cases per parser ([`CASES`]) from a fixed seed, so a run is reproducible and
//!   takes seconds. Set `NLOS_FUZZ_SEED` to explore other inputs, `NLOS_FUZZ_CASES` for more.
//!
//! Properties: no parser panics; an accepted input decodes consistently; and no parser makes an
//! allocation larger than its memory limit or a small multiple of the input size, whatever
//! shape the input declares. The last one is measured with a counting global allocator (the
//! largest single allocation made on the test's thread while parsing).
//!
//! The MAT array-header scan (`mat::parse_mat_headers`, the metadata `nlos info` reads) is
//! checked on every MAT input too: bounded allocations, and the same variables as the full
//! parse wherever that succeeds. HDF5 metadata checks are fuzzed in `hdf5_meta.rs` (they need
//! libhdf5 files, not byte strings).

use std::fs;
use std::path::{Path, PathBuf};

use ndarray::{Array3, ArrayD, IxDyn};
use nlos_cli::io::capture::{self, CaptureFile, CaptureFormat, ReadOptions, TimeSource};
use nlos_cli::io::{mat, npy};
use nlos_core::transient::capture::Acquisition;
use nlos_core::{Grid1, Grid2};
use num_complex::Complex64;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

// The counting allocator needs `unsafe impl GlobalAlloc`; it forwards to `System`.
#[allow(unsafe_code)]
#[path = "common/alloc.rs"]
mod alloc;

use alloc::largest_alloc;

#[test]
fn the_allocation_counter_sees_allocations() {
    let (v, largest) = largest_alloc(|| vec![1u8; 3 << 20]);
    assert!(largest >= 3 << 20 && v.len() == 3 << 20);
    let (_, largest) = largest_alloc(|| 1 + 1);
    assert_eq!(largest, 0);
}

// ---------------------------------------------------------------------------------------------
// Configuration and corpus

/// Generated cases per property (override with `NLOS_FUZZ_CASES`).
const CASES: u32 = 256;
/// Memory limit passed to the limited parsers (bytes of decoded output).
const LIMIT: u64 = 1 << 20;

fn config() -> Config {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    Config {
        cases: env("NLOS_FUZZ_CASES").map_or(CASES, |n| n as u32),
        rng_seed: RngSeed::Fixed(env("NLOS_FUZZ_SEED").unwrap_or(0x6e6c_6f73)),
        failure_persistence: None,
        max_shrink_iters: 2048,
        ..Config::default()
    }
}

fn corpus(kind: &str) -> Vec<(String, Vec<u8>)> {
    let dir: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus")
        .join(kind);
    let mut files: Vec<_> = fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let out: Vec<_> = files
        .into_iter()
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, fs::read(&p).unwrap())
        })
        .collect();
    assert!(out.len() >= 5, "corpus {kind} has {} files", out.len());
    out
}

// ---------------------------------------------------------------------------------------------
// NPY

/// Checks every NPY reader on `bytes`: no panic, errors name the file, accepted arrays are
/// consistent and re-encode to themselves, allocations are bounded.
fn check_npy(bytes: &[u8]) {
    // Header text is held as chars (4 bytes each); the decoded data is at most 16 bytes per
    // element of at least 1 byte, and a Fortran file is copied once into C order.
    let bound = 16 * bytes.len() + 4096;

    let (r, largest) = largest_alloc(|| npy::parse_complex(bytes, "f.npy"));
    assert!(largest <= bound, "complex reader allocated {largest} bytes");
    match r {
        Ok((a, dtype)) => {
            assert!(a.is_standard_layout());
            let data = a.len() * dtype.item_size();
            assert!(
                data < bytes.len(),
                "{data} data bytes in a {}-byte file",
                bytes.len()
            );
            // Re-encoding as complex128 and decoding gives the same bits.
            let enc = npy::to_bytes_complex128(&a.view());
            let (b, _) = npy::parse_complex(&enc, "re").unwrap();
            assert_eq!(npy::to_bytes_complex128(&b.view()), enc);
        }
        Err(e) => assert!(e.to_string().starts_with("f.npy: "), "{e}"),
    }

    let (r, largest) = largest_alloc(|| npy::parse_array::<f32>(bytes, "f.npy", LIMIT));
    assert!(
        largest as u64 <= (LIMIT * 2).max(bound as u64),
        "f32 reader allocated {largest} bytes"
    );
    match r {
        Ok((a, h)) => {
            assert!(a.is_standard_layout());
            assert_eq!(a.shape(), &h.shape[..]);
            assert!(a.len() as u64 * 4 <= LIMIT);
            assert_eq!(a.len() * h.dtype.item_size() + h.data_offset, bytes.len());
            let enc = npy::to_bytes_f32(&a.view());
            let (b, _) = npy::parse_array::<f32>(&enc, "re", LIMIT).unwrap();
            assert_eq!(npy::to_bytes_f32(&b.view()), enc);
        }
        Err(e) => assert!(e.to_string().starts_with("f.npy: "), "{e}"),
    }
}

/// The element types and how to encode a value in each (real types take `re`).
const DTYPES: [(&str, npy::NpyDtype); 10] = [
    ("c8", npy::NpyDtype::Complex64),
    ("c16", npy::NpyDtype::Complex128),
    ("f4", npy::NpyDtype::Float32),
    ("f8", npy::NpyDtype::Float64),
    ("u1", npy::NpyDtype::UInt8),
    ("i1", npy::NpyDtype::Int8),
    ("u2", npy::NpyDtype::UInt16),
    ("i2", npy::NpyDtype::Int16),
    ("u4", npy::NpyDtype::UInt32),
    ("i4", npy::NpyDtype::Int32),
];

/// Bytes of value `v` (an integer in range of every type, times 1/4 for floats) in `code`.
fn encode(code: &str, v: i64, little: bool) -> Vec<u8> {
    macro_rules! e {
        ($x:expr) => {
            if little {
                $x.to_le_bytes().to_vec()
            } else {
                $x.to_be_bytes().to_vec()
            }
        };
    }
    let f = v as f64 / 4.0;
    match code {
        "c8" => [e!(f as f32), e!(-f as f32)].concat(),
        "c16" => [e!(f), e!(-f)].concat(),
        "f4" => e!(f as f32),
        "f8" => e!(f),
        "u1" => e!(v.rem_euclid(256) as u8),
        "i1" => e!(v.rem_euclid(256) as u8 as i8),
        "u2" => e!(v.rem_euclid(65536) as u16),
        "i2" => e!(v as i16),
        "u4" => e!(v.rem_euclid(1 << 32) as u32),
        _ => e!(v as i32),
    }
}

/// The value `encode(code, v, _)` decodes to, as complex.
fn decoded(code: &str, v: i64) -> Complex64 {
    let f = v as f64 / 4.0;
    let re = match code {
        "c8" | "f4" => f as f32 as f64,
        "c16" | "f8" => f,
        "u1" => v.rem_euclid(256) as f64,
        "i1" => v.rem_euclid(256) as u8 as i8 as f64,
        "u2" => v.rem_euclid(65536) as f64,
        "i2" => v as i16 as f64,
        "u4" => v.rem_euclid(1 << 32) as f64,
        _ => v as i32 as f64,
    };
    let im = match code {
        "c8" => -(f as f32) as f64,
        "c16" => -f,
        _ => 0.0,
    };
    Complex64::new(re, im)
}

/// A valid NPY file in a random header style, with what it must decode to.
#[derive(Debug, Clone)]
struct NpyCase {
    bytes: Vec<u8>,
    dtype: npy::NpyDtype,
    shape: Vec<usize>,
    /// Values in C order.
    values: Vec<Complex64>,
}

fn npy_case() -> impl Strategy<Value = NpyCase> {
    (
        0..DTYPES.len(),
        prop::sample::select(vec!["<", ">", "=", "|", ""]),
        prop::collection::vec(0usize..5, 0..4),
        any::<bool>(),
        prop::sample::select(vec![1u8, 2, 3]),
        // Header style: quote, spacing, key order, trailing comma.
        any::<(bool, bool, bool)>(),
        0usize..6,
        any::<i64>(),
    )
        .prop_map(
            |(di, order, shape, fortran, version, (dq, spaced, comma), perm, seed)| {
                let (code, dtype) = DTYPES[di];
                let little = match order {
                    ">" => false,
                    "<" => true,
                    _ => cfg!(target_endian = "little"),
                };
                let n: usize = shape.iter().product();
                // Value of logical C-order element i.
                let v = |i: usize| (seed.wrapping_mul(i as i64 + 1) >> 40) + i as i64;
                let strides_c =
                    |idx: &[usize]| idx.iter().zip(&shape).fold(0, |acc, (&i, &d)| acc * d + i);
                // File order: C, or Fortran (first index fastest).
                let mut data = Vec::new();
                let mut idx = vec![0usize; shape.len()];
                for _ in 0..n {
                    data.extend(encode(code, v(strides_c(&idx)), little));
                    let axes: Vec<usize> = if fortran {
                        (0..shape.len()).collect()
                    } else {
                        (0..shape.len()).rev().collect()
                    };
                    for a in axes {
                        idx[a] += 1;
                        if idx[a] < shape[a] {
                            break;
                        }
                        idx[a] = 0;
                    }
                }
                let q = if dq { '"' } else { '\'' };
                let sp = if spaced { "  " } else { "" };
                let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
                let shape_s = match shape.len() {
                    0 => "()".to_string(),
                    1 => format!("({},)", dims[0]),
                    _ => format!("({})", dims.join(&format!(",{sp} "))),
                };
                let mut items = [
                    format!("{q}descr{q}{sp}: {q}{order}{code}{q}"),
                    format!(
                        "{q}fortran_order{q}:{sp} {}",
                        if fortran { "True" } else { "False" }
                    ),
                    format!("{q}shape{q}: {sp}{shape_s}"),
                ];
                items.rotate_left(perm % 3);
                if perm >= 3 {
                    items.swap(0, 1);
                }
                let header = format!(
                    "{{{sp}{}{}}}",
                    items.join(&format!("{sp}, ")),
                    if comma { ", " } else { "" }
                );
                let mut bytes = npy_bytes(version, header.as_bytes());
                bytes.extend(data);
                NpyCase {
                    bytes,
                    dtype,
                    shape: shape.clone(),
                    values: (0..n).map(|i| decoded(code, v(i))).collect(),
                }
            },
        )
}

/// Preamble + header padded like NumPy (the data goes after).
fn npy_bytes(version: u8, header: &[u8]) -> Vec<u8> {
    let len_size = if version == 1 { 2 } else { 4 };
    let mut h = header.to_vec();
    while !(8 + len_size + h.len() + 1).is_multiple_of(64) {
        h.push(b' ');
    }
    h.push(b'\n');
    let mut out = b"\x93NUMPY".to_vec();
    out.extend_from_slice(&[version, 0]);
    if version == 1 {
        out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    } else {
        out.extend_from_slice(&(h.len() as u32).to_le_bytes());
    }
    out.extend(h);
    out
}

/// A mutation of a file.
#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    Flip(usize, u8),
    Insert(usize, Vec<u8>),
    /// Replace the shape's text with this.
    Shape(String),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Truncate),
        // Flips mostly in the preamble and header.
        (0usize..200, any::<u8>()).prop_map(|(p, b)| Mutation::Flip(p, b)),
        (0usize..200, prop::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(p, b)| Mutation::Insert(p, b)),
        prop_oneof![
            Just("(1099511627776, 1099511627776)".to_string()),
            Just("(18446744073709551615,)".to_string()),
            Just("(4611686018427387904, 4)".to_string()),
            Just("(-1,)".to_string()),
            "\\((0|[1-9][0-9]{0,20}), ?(0|[1-9][0-9]{0,20}),?\\)",
            "[(),0-9 ]{0,24}",
        ]
        .prop_map(Mutation::Shape),
    ]
}

fn mutate(bytes: &[u8], muts: &[Mutation]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for m in muts {
        match m {
            Mutation::Truncate(n) => b.truncate(n % (b.len() + 1)),
            Mutation::Flip(p, x) => {
                if let Some(c) = b.get_mut(*p) {
                    *c ^= x;
                }
            }
            Mutation::Insert(p, ins) => {
                let p = (*p).min(b.len());
                b.splice(p..p, ins.iter().copied());
            }
            Mutation::Shape(s) => {
                if let Some(at) = b.windows(8).position(|w| w == b"'shape':") {
                    let start = at + 8;
                    let end = b[start..]
                        .iter()
                        .position(|&c| c == b'}')
                        .map_or(b.len(), |e| start + e);
                    b.splice(start..end, format!(" {s}}}").into_bytes());
                }
            }
        }
    }
    b
}

#[test]
fn npy_corpus_replays_without_panics() {
    let files = corpus("npy");
    let mut accepted = 0;
    for (name, bytes) in &files {
        for n in 0..=bytes.len() {
            check_npy(&bytes[..n]);
        }
        accepted += usize::from(npy::parse_complex(bytes, name).is_ok());
    }
    // The corpus holds valid files as well as invalid ones.
    assert!(accepted >= 3 && accepted < files.len(), "{accepted}");
}

#[test]
fn npy_huge_declared_shapes_are_refused_without_allocating() {
    for shape in [
        "(1099511627776, 1099511627776)",
        "(4611686018427387904,)",
        "(2, 3, 1099511627776)",
        "(65536, 65536, 65536)",
    ] {
        let h = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}}}");
        let mut bytes = npy_bytes(1, h.as_bytes());
        bytes.extend_from_slice(&[0; 64]);
        let (r, largest) = largest_alloc(|| npy::parse_array::<f32>(&bytes, "h", LIMIT));
        assert!(r.is_err() && largest < 64 << 10, "{shape}: {largest}");
        let (r, largest) = largest_alloc(|| npy::parse_complex(&bytes, "h"));
        assert!(r.is_err() && largest < 64 << 10, "{shape}: {largest}");
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn npy_valid_files_in_any_header_style_round_trip(case in npy_case()) {
        let (h, largest) = largest_alloc(|| npy::parse_header(&case.bytes, "v", &[case.dtype]));
        let h = h.unwrap();
        prop_assert!(largest < 64 << 10);
        prop_assert_eq!(h.dtype, case.dtype);
        prop_assert_eq!(&h.shape, &case.shape);
        if !matches!(case.dtype, npy::NpyDtype::Complex64 | npy::NpyDtype::Complex128) {
            let (a, _) = npy::parse_array::<f32>(&case.bytes, "v", LIMIT).unwrap();
            let got: Vec<f32> = a.iter().copied().collect();
            let want: Vec<f32> = case.values.iter().map(|z| z.re as f32).collect();
            prop_assert_eq!(got, want);
        }
        if !case.dtype.to_string().contains("int") {
            let (a, d) = npy::parse_complex(&case.bytes, "v").unwrap();
            prop_assert_eq!(d, case.dtype);
            prop_assert_eq!(a.iter().copied().collect::<Vec<_>>(), case.values.clone());
        }
        check_npy(&case.bytes);
    }

    #[test]
    fn npy_mutated_files_never_panic_or_overallocate(
        case in npy_case(),
        muts in prop::collection::vec(mutation(), 1..4),
    ) {
        check_npy(&mutate(&case.bytes, &muts));
    }

    #[test]
    fn npy_random_headers_never_panic(
        version in prop::sample::select(vec![1u8, 2, 3]),
        header in "[{}()\\[\\]'\": ,.0-9a-zA-Z<>|=_\\-\\\\]{0,96}",
        data in prop::collection::vec(any::<u8>(), 0..64),
    ) {
        let mut bytes = npy_bytes(version, header.as_bytes());
        bytes.extend(data);
        check_npy(&bytes);
    }
}

// ---------------------------------------------------------------------------------------------
// MAT v5

/// Checks the MAT reader on `bytes`: no panic, errors name the file, allocations bounded by the
/// limit (a decompressed element or decoded f64 variable may reach it) and the input size.
fn check_mat(bytes: &[u8]) {
    let (r, largest) = largest_alloc(|| mat::parse_mat_limited(bytes, "f.mat", LIMIT));
    assert!(
        largest as u64 <= 2 * LIMIT + 16 * bytes.len() as u64 + 4096,
        "MAT reader allocated {largest} bytes for a {}-byte file",
        bytes.len()
    );
    // The array-header scan (metadata) allocates a bounded amount whatever the file declares,
    // and agrees with the full parse wherever that succeeds.
    let (h, largest) = largest_alloc(|| mat::parse_mat_headers(bytes, "f.mat"));
    assert!(
        largest <= 2 * mat::HEADER_READ_BYTES + 4096,
        "MAT header scan allocated {largest} bytes for a {}-byte file",
        bytes.len()
    );
    if let Err(e) = &h {
        assert!(e.to_string().starts_with("f.mat"), "{e}");
    }
    match r {
        Ok(m) => {
            for v in &m.variables {
                assert!(v.data.held_bytes() <= LIMIT, "{}", v.name);
            }
            let h = h.unwrap_or_else(|e| panic!("parsed whole, header scan refused: {e}"));
            let want = m.headers(bytes.len() as u64);
            assert_eq!(h.arrays, want.arrays);
            assert_eq!(h.skipped, want.skipped);
        }
        Err(e) => assert!(e.to_string().starts_with("f.mat"), "{e}"),
    }
}

/// A MAT v5 file with one double matrix `name` of `dims` holding `values` (column-major).
fn mat_file(big: bool, name: &str, dims: &[u32], values: &[f64]) -> Vec<u8> {
    let u32b = |v: u32| {
        if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    let element = |ty: u32, payload: &[u8]| {
        let mut e = u32b(ty).to_vec();
        e.extend_from_slice(&u32b(payload.len() as u32));
        e.extend_from_slice(payload);
        e.resize(e.len().div_ceil(8) * 8, 0);
        e
    };
    let mut out = b"MATLAB 5.0 MAT-file, written by the nlos fuzz tests".to_vec();
    out.resize(116, b' ');
    out.extend_from_slice(&[0; 8]);
    out.extend_from_slice(if big {
        &[1, 0, b'M', b'I']
    } else {
        &[0, 1, b'I', b'M']
    });
    let mut flags = u32b(6).to_vec();
    flags.extend_from_slice(&[0; 4]);
    let mut body = element(6, &flags);
    let d: Vec<u8> = dims.iter().flat_map(|&v| u32b(v)).collect();
    body.extend(element(5, &d));
    body.extend(element(1, name.as_bytes()));
    let raw: Vec<u8> = values
        .iter()
        .flat_map(|v| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        })
        .collect();
    body.extend(element(9, &raw));
    out.extend(element(14, &body));
    out
}

#[test]
fn mat_corpus_replays_without_panics() {
    let files = corpus("mat");
    let mut accepted = 0;
    for (_, bytes) in &files {
        for n in 0..=bytes.len() {
            check_mat(&bytes[..n]);
        }
        accepted += usize::from(mat::parse_mat_limited(bytes, "f", LIMIT).is_ok());
    }
    assert!(accepted >= 3 && accepted < files.len(), "{accepted}");
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mat_valid_files_round_trip(
        big in any::<bool>(),
        dims in prop::collection::vec(1u32..5, 2..4),
        seed in any::<i64>(),
        name in "[a-z][a-z0-9_]{0,10}",
    ) {
        let n: usize = dims.iter().map(|&d| d as usize).product();
        let values: Vec<f64> = (0..n).map(|i| (seed.wrapping_mul(i as i64 + 7) >> 20) as f64 / 8.0).collect();
        let bytes = mat_file(big, &name, &dims, &values);
        let m = mat::parse_mat_limited(&bytes, "v.mat", LIMIT).unwrap();
        let v = m.get(&name, "v.mat").unwrap();
        let shape: Vec<usize> = dims.iter().map(|&d| d as usize).collect();
        prop_assert_eq!(v.data.shape(), &shape[..]);
        // Column-major in the file: the first index runs fastest.
        let mut want = ArrayD::<f64>::zeros(IxDyn(&shape));
        for (k, idx) in ndarray::indices(IxDyn(&shape)).into_iter().enumerate() {
            let _ = k;
            let mut lin = 0;
            for a in (0..shape.len()).rev() {
                lin = lin * shape[a] + idx[a];
            }
            want[&idx] = values[lin];
        }
        prop_assert_eq!(&*v.data.to_f64(), &want);
        check_mat(&bytes);
    }

    #[test]
    fn mat_mutated_files_never_panic_or_overallocate(
        seed_file in 0usize..64,
        muts in prop::collection::vec(
            prop_oneof![
                any::<usize>().prop_map(Mutation::Truncate),
                (0usize..2048, any::<u8>()).prop_map(|(p, b)| Mutation::Flip(p, b)),
                (0usize..2048, prop::collection::vec(any::<u8>(), 1..8))
                    .prop_map(|(p, b)| Mutation::Insert(p, b)),
            ],
            1..5,
        ),
        // A 32-bit field (tag type, length, dimension) overwritten at an 4-aligned offset.
        field in prop::option::of((0usize..512, any::<u32>())),
    ) {
        let files = corpus("mat");
        let (_, bytes) = &files[seed_file % files.len()];
        let mut b = mutate(bytes, &muts);
        if let Some((at, v)) = field {
            let at = 128 + at * 4;
            if at + 4 <= b.len() {
                b[at..at + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
        check_mat(&b);
    }
}

// ---------------------------------------------------------------------------------------------
// JSON sidecar (and the NPY capture reader around it)

/// A 2 x 3 x 4 float32 capture NPY matching the corpus sidecars.
fn capture_npy() -> Vec<u8> {
    let a = Array3::from_shape_fn((2, 3, 4), |(i, j, k)| (i * 100 + j * 10 + k) as f32);
    npy::to_bytes_f32(&a.view().into_dyn())
}

/// Checks the NPY capture reader on a sidecar text: no panic; errors name a file; an accepted
/// sidecar gives a finite, consistent capture.
fn check_sidecar(npy_bytes: &[u8], text: &str) {
    let opts = ReadOptions {
        max_bytes: LIMIT,
        ..ReadOptions::default()
    };
    let (r, largest) =
        largest_alloc(|| capture::parse_npy_capture(npy_bytes, text, Path::new("c.npy"), &opts));
    assert!(
        largest <= 64 * (text.len() + npy_bytes.len()) + 4096,
        "{largest}"
    );
    match r {
        Ok(c) => {
            assert_eq!(c.format, CaptureFormat::NpyJson);
            assert_eq!(c.data.dim().0, c.wall.y.len());
            assert_eq!(c.data.dim().1, c.wall.x.len());
            assert!(c.t0_m.is_finite() && c.bin_m.is_finite() && c.bin_m > 0.0);
        }
        Err(e) => {
            let e = e.to_string();
            assert!(e.starts_with("c.npy: ") || e.starts_with("c.json: "), "{e}");
        }
    }
}

#[test]
fn sidecar_corpus_replays_without_panics() {
    let files = corpus("sidecar");
    let npy_bytes = capture_npy();
    let mut accepted = 0;
    for (name, bytes) in &files {
        let text = String::from_utf8_lossy(bytes);
        for (n, _) in text.char_indices() {
            check_sidecar(&npy_bytes, &text[..n]);
        }
        check_sidecar(&npy_bytes, &text);
        let opts = ReadOptions::default();
        let ok = capture::parse_npy_capture(&npy_bytes, &text, Path::new("c.npy"), &opts);
        accepted += usize::from(ok.is_ok());
        if name.starts_with("valid") {
            ok.unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
    assert!(accepted >= 3 && accepted < files.len(), "{accepted}");
    // Deep nesting is an error, not a stack overflow.
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    check_sidecar(&npy_bytes, &deep);
}

fn finite(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    lo..hi
}

fn capture() -> impl Strategy<Value = CaptureFile> {
    (
        (1usize..4, 1usize..4, 1usize..5),
        (finite(1e-4, 1.0), finite(1e-4, 1.0), any::<bool>()),
        (finite(-1.0, 1.0), finite(-1.0, 1.0)),
        (finite(-10.0, 10.0), finite(1e-6, 1.0)),
        prop::option::of((finite(-1.0, 1.0), finite(-1.0, 1.0), finite(-1.0, 1.0))),
        prop::collection::vec("\\PC{0,12}", 0..3),
        any::<u32>(),
    )
        .prop_map(
            |((ny, nx, nt), (dx, dy, square), (cx, cy), (t0, bin), laser, notes, seed)| {
                let dy = if square { dx } else { dy };
                let data = Array3::from_shape_fn((ny, nx, nt), |(i, j, k)| {
                    (seed.wrapping_mul((i * 31 + j * 7 + k + 1) as u32) >> 8) as f32 / 16.0
                });
                CaptureFile {
                    data,
                    wall: Grid2::new(
                        Grid1::new(nx, dx, cx).unwrap(),
                        Grid1::new(ny, dy, cy).unwrap(),
                    ),
                    t0_m: t0,
                    bin_m: bin,
                    time_source: TimeSource::File,
                    acquisition: match laser {
                        None => Acquisition::Confocal,
                        Some((x, y, z)) => Acquisition::NonConfocal { laser: [x, y, z] },
                    },
                    format: CaptureFormat::NpyJson,
                    notes,
                }
            },
        )
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn sidecar_valid_captures_round_trip(c in capture()) {
        let (npy_bytes, json) = capture::npy_capture_bytes(&c);
        let back = capture::parse_npy_capture(
            &npy_bytes, &json, Path::new("c.npy"), &ReadOptions::default(),
        ).unwrap();
        prop_assert_eq!(&back.data, &c.data);
        prop_assert_eq!(back.wall.x.len(), c.wall.x.len());
        prop_assert_eq!(back.wall.y.len(), c.wall.y.len());
        // serde_json's float parsing may differ from the written value in the last bit.
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * a.abs().max(b.abs()).max(1e-300);
        prop_assert!(close(back.wall.x.spacing(), c.wall.x.spacing()));
        prop_assert!(close(back.wall.y.spacing(), c.wall.y.spacing()));
        prop_assert!(close(back.wall.x.center(), c.wall.x.center()));
        prop_assert!(close(back.t0_m, c.t0_m) && close(back.bin_m, c.bin_m));
        prop_assert_eq!(&back.notes, &c.notes);
        match (back.acquisition, c.acquisition) {
            (Acquisition::Confocal, Acquisition::Confocal) => {}
            (Acquisition::NonConfocal { laser: a }, Acquisition::NonConfocal { laser: b }) => {
                prop_assert!(a.iter().zip(&b).all(|(&x, &y)| close(x, y)));
            }
            (a, b) => prop_assert!(false, "{a:?} vs {b:?}"),
        }
    }

    #[test]
    fn sidecar_mutations_never_panic(
        seed_file in 0usize..64,
        muts in prop::collection::vec(
            prop_oneof![
                any::<usize>().prop_map(Mutation::Truncate),
                (0usize..400, any::<u8>()).prop_map(|(p, b)| Mutation::Flip(p, b)),
                (0usize..400, "[\\[\\]{}\":,0-9eE.+\\-a-z ]{1,8}")
                    .prop_map(|(p, s)| Mutation::Insert(p, s.into_bytes())),
            ],
            1..5,
        ),
        // A number replaced by a random token (huge, negative, non-finite spellings).
        number in prop::option::of(prop_oneof![
            Just("1e999".to_string()),
            Just("-1e999".to_string()),
            Just("18446744073709551616".to_string()),
            Just("-0".to_string()),
            Just("NaN".to_string()),
            "-?[0-9]{1,25}(\\.[0-9]{0,5})?([eE][+-]?[0-9]{1,4})?",
        ]),
    ) {
        let files = corpus("sidecar");
        let (_, bytes) = &files[seed_file % files.len()];
        let mut b = mutate(bytes, &muts);
        if let Some(tok) = number
            && let Some(p) = b.iter().position(u8::is_ascii_digit)
        {
            let end = b[p..].iter().position(|c| !c.is_ascii_digit()).map_or(b.len(), |e| p + e);
            b.splice(p..end, tok.into_bytes());
        }
        check_sidecar(&capture_npy(), &String::from_utf8_lossy(&b));
    }
}
