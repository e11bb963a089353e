//! Bounded property test of the HDF5 metadata checks (feature `hdf5`): `proptest` writes tal
//! and Zaragoza files with libhdf5 (via hdf5-metno) whose datasets are replaced by random
//! dataspaces (rank 0 to 4, zero-sized axes, huge declared axes in never-written chunked
//! datasets), random dtypes (int, float, string) or removed, a fixed number of cases
//! ([`CASES`], override with `NLOS_FUZZ_CASES`) from a fixed seed (`NLOS_FUZZ_SEED`).
//!
//! Properties, for the metadata reader (`read_capture_meta`, what `nlos info` uses) and the
//! full reader (`read_capture`, what `nlos info --counts` and `reconstruct` use):
//! - no panic; a refusal names the file and a dataset (or the sensor grid it describes);
//! - no single allocation larger than the memory limit ([`LIMIT`]) plus a small slack
//!   (measured with a counting global allocator on the test's thread);
//! - a capture declaring more counts than the limit is refused by the full reader, quickly
//!   (an 80 GB declared `H` or `data` is never read);
//! - what the metadata reader accepts, the full reader describes identically (or refuses for
//!   the counts themselves: unreadable dtype, non-finite values, the limit).
//!
//! The committed corpus under `tests/corpus/hdf5/` (files written by
//! [`write_the_corpus`], run with `--ignored` to regenerate) is replayed by every run: `valid_*`
//! must be read, `bad_*` refused by the full reader.

#![cfg(feature = "hdf5")]

mod common;

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::{Duration, Instant};

use h5::types::VarLenUnicode;
use hdf5_metno as h5;
use nlos_cli::io::capture::{self, ReadOptions};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

// The counting allocator needs `unsafe impl GlobalAlloc`; it forwards to `System`.
#[allow(unsafe_code)]
#[path = "common/alloc.rs"]
mod alloc;

use alloc::largest_alloc;
use common::TempDir;

// ---------------------------------------------------------------------------------------------
// Configuration

/// Generated files per layout (override with `NLOS_FUZZ_CASES`).
const CASES: u32 = 32;
/// The readers' memory limit (bytes).
const LIMIT: u64 = 4 << 20;
/// Allowed above [`LIMIT`] for one allocation (messages, names, small vectors).
const SLACK: usize = 64 << 10;
/// A declared axis far beyond the limit (10^10).
const HUGE: usize = 10_000_000_000;

fn config() -> Config {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    Config {
        cases: env("NLOS_FUZZ_CASES").map_or(CASES, |n| n as u32),
        rng_seed: RngSeed::Fixed(env("NLOS_FUZZ_SEED").unwrap_or(0x6835_6d65)),
        failure_persistence: None,
        max_shrink_iters: 256,
        ..Config::default()
    }
}

fn opts() -> ReadOptions {
    ReadOptions {
        max_bytes: LIMIT,
        ..ReadOptions::default()
    }
}

// ---------------------------------------------------------------------------------------------
// File model

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Int,
    Float,
    Str,
}

/// One dataset: its dtype, shape and whether values are written (small ones only; a large or
/// unwritten one is chunked and unallocated: zeros, a few bytes in the file).
#[derive(Debug, Clone, PartialEq)]
struct Ds {
    name: &'static str,
    kind: Kind,
    shape: Vec<usize>,
    /// Values (cycled to the dataset's size) when written.
    values: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Fmt {
    Tal,
    Zaragoza,
}

/// A 2 x 3 point grid, x = 0.1·i0, y = 0.1·i1, as `(2, 3, 3)` or channels first `(3, 2, 3)`.
fn grid_values(channels_first: bool) -> Vec<f64> {
    let mut v = vec![0.0; 18];
    for i0 in 0..2 {
        for i1 in 0..3 {
            let p = [0.1 * i0 as f64, 0.1 * i1 as f64, 0.0];
            for (c, &pc) in p.iter().enumerate() {
                let k = if channels_first {
                    c * 6 + i0 * 3 + i1
                } else {
                    (i0 * 3 + i1) * 3 + c
                };
                v[k] = pc;
            }
        }
    }
    v
}

fn ds(name: &'static str, shape: &[usize], values: Vec<f64>) -> Ds {
    Ds {
        name,
        kind: Kind::Float,
        shape: shape.to_vec(),
        values: Some(values),
    }
}

/// A valid capture of 16 bins on a 2 x 3 grid in `layout`.
fn base(layout: Fmt) -> Vec<Ds> {
    let counts: Vec<f64> = (0..96).map(|i| (i % 7) as f64).collect();
    match layout {
        Fmt::Tal => vec![
            ds("H", &[16, 2, 3], counts),
            Ds {
                kind: Kind::Int,
                ..ds("H_format", &[1], vec![1.0])
            },
            ds("sensor_grid_xyz", &[2, 3, 3], grid_values(false)),
            ds("laser_grid_xyz", &[2, 3, 3], grid_values(false)),
            ds("delta_t", &[], vec![0.01]),
            ds("t_start", &[], vec![0.0]),
            Ds {
                kind: Kind::Int,
                ..ds("t_accounts_first_and_last_bounces", &[], vec![0.0])
            },
        ],
        Fmt::Zaragoza => vec![
            ds("data", &[1, 16, 1, 2, 3], counts),
            ds("cameraGridPositions", &[3, 2, 3], grid_values(true)),
            ds("deltaT", &[1], vec![0.01]),
            ds("t0", &[1], vec![0.0]),
            ds("isConfocal", &[1], vec![1.0]),
            ds("cameraPosition", &[3], vec![0.0, -0.5, 0.5]),
            ds("laserPosition", &[3], vec![0.0, -0.5, 0.5]),
            ds("t", &[1], vec![16.0]),
            ds("cameraGridPoints", &[2], vec![2.0, 3.0]),
        ],
    }
}

fn count(shape: &[usize]) -> Option<u64> {
    shape.iter().try_fold(1u64, |a, &d| a.checked_mul(d as u64))
}

/// Writes the datasets to `path`; `None` when libhdf5 refuses a dataspace (e.g. overflowing
/// dimensions), which is not what is tested here.
fn write(path: &Path, sets: &[Ds]) -> Option<()> {
    let f = h5::File::create(path).ok()?;
    for d in sets {
        let n = count(&d.shape)?;
        let values = d.values.as_ref().filter(|_| n <= 4096);
        let big = n > 4096 || d.shape.iter().any(|&a| a > 4096);
        let chunk: Vec<usize> = d.shape.iter().map(|&a| a.clamp(1, 16)).collect();
        let chunked = big && !d.shape.contains(&0) && !d.shape.is_empty();
        if big && !chunked {
            return None;
        }
        macro_rules! create {
            ($t:ty, $vals:expr) => {{
                let b = f.new_dataset::<$t>();
                let b = if chunked { b.chunk(chunk.clone()) } else { b };
                let set = b.shape(d.shape.clone()).create(d.name).ok()?;
                if let Some(v) = values {
                    let vals: Vec<$t> = (0..n as usize)
                        .map(|i| $vals(v[i % v.len().max(1)]))
                        .collect();
                    if !vals.is_empty() {
                        set.write_raw(&vals).ok()?;
                    }
                }
            }};
        }
        match d.kind {
            Kind::Float => create!(f64, |x: f64| x),
            Kind::Int => create!(i32, |x: f64| x as i32),
            Kind::Str => create!(VarLenUnicode, |x: f64| VarLenUnicode::from_str(&format!(
                "{x}"
            ))
            .unwrap()),
        }
    }
    f.close().ok()?;
    Some(())
}

// ---------------------------------------------------------------------------------------------
// Checks

/// Names an error must contain one of: the datasets of both layouts, and the sensor grid they
/// describe (regularity errors speak of the grid).
const NAMED: [&str; 17] = [
    "'H'",
    "H_format",
    "sensor_grid_xyz",
    "laser_grid_xyz",
    "delta_t",
    "t_start",
    "t_accounts_first_and_last_bounces",
    "data",
    "cameraGridPositions",
    "deltaT",
    "t0",
    "isConfocal",
    "cameraPosition",
    "laserPosition",
    "'t'",
    "cameraGridPoints",
    "sensor grid",
];

/// Runs both readers on `path` and checks the properties of the module docs. Returns whether
/// the metadata and the full read were accepted.
fn check(path: &Path, counts_bytes: Option<u64>) -> (bool, bool) {
    let name = path.display().to_string();
    let t = Instant::now();
    let (meta, largest_meta) = largest_alloc(|| capture::read_capture_meta(path, &opts()));
    let (full, largest_full) = largest_alloc(|| capture::read_capture(path, &opts()));
    let dt = t.elapsed();
    assert!(dt < Duration::from_secs(5), "{name}: {dt:?}");
    for (what, largest) in [("metadata", largest_meta), ("full", largest_full)] {
        assert!(
            largest <= LIMIT as usize + SLACK,
            "{name}: the {what} reader allocated {largest} bytes at once (limit {LIMIT})"
        );
    }
    for e in [meta.as_ref().err(), full.as_ref().err()]
        .into_iter()
        .flatten()
    {
        let msg = e.to_string();
        assert!(msg.contains(&name), "{msg}");
        assert!(
            NAMED.iter().any(|n| msg.contains(n)),
            "the error names no dataset: {msg}"
        );
    }
    if let Some(b) = counts_bytes
        && b > LIMIT
    {
        assert!(
            full.is_err(),
            "{name}: {b} bytes of counts read under a {LIMIT} limit"
        );
    }
    if let (Ok(m), Ok(c)) = (&meta, &full) {
        let want = c.meta();
        assert_eq!(m.shape, want.shape, "{name}");
        assert_eq!(m.wall, want.wall, "{name}");
        assert_eq!((m.t0_m, m.bin_m), (want.t0_m, want.bin_m), "{name}");
        assert_eq!(m.acquisition, want.acquisition, "{name}");
        assert_eq!(m.notes, want.notes, "{name}");
        let _ = m.describe(4, None);
    }
    if meta.is_err() {
        assert!(
            full.is_err(),
            "{name}: read whole but its metadata is refused"
        );
    }
    (meta.is_ok(), full.is_ok())
}

/// f32 bytes of the counts dataset of `sets` as declared (`None`: absent or overflowing).
fn declared_counts(sets: &[Ds]) -> Option<u64> {
    sets.iter()
        .find(|d| d.name == "H" || d.name == "data")
        .and_then(|d| count(&d.shape))
        .map(|c| c.saturating_mul(4))
}

// ---------------------------------------------------------------------------------------------
// Strategies

#[derive(Debug, Clone)]
enum Edit {
    Remove,
    Replace {
        kind: Kind,
        shape: Vec<usize>,
        write: bool,
    },
}

fn dim() -> impl Strategy<Value = usize> {
    prop_oneof![4 => 0usize..5, 1 => Just(16usize), 1 => Just(HUGE)]
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        1 => Just(Edit::Remove),
        4 => (
            prop_oneof![Just(Kind::Int), Just(Kind::Float), Just(Kind::Str)],
            prop::collection::vec(dim(), 0..5),
            any::<bool>(),
        )
            .prop_map(|(kind, shape, write)| Edit::Replace { kind, shape, write }),
    ]
}

fn apply(mut sets: Vec<Ds>, edits: &[(usize, Edit)]) -> Vec<Ds> {
    for (i, e) in edits {
        if sets.is_empty() {
            break;
        }
        let i = i % sets.len();
        match e {
            Edit::Remove => {
                sets.remove(i);
            }
            Edit::Replace { kind, shape, write } => {
                let d = &mut sets[i];
                d.kind = *kind;
                d.shape = shape.clone();
                if !write {
                    d.values = None;
                }
            }
        }
    }
    sets
}

fn run_case(layout: Fmt, edits: &[(usize, Edit)], file: &str) -> Result<(), TestCaseError> {
    let sets = apply(base(layout), edits);
    let dir = TempDir::new("h5meta");
    let path = dir.path(file);
    let written = write(&path, &sets);
    prop_assume!(written.is_some());
    let (m, f) = check(&path, declared_counts(&sets));
    println!("{layout:?} {edits:?}: metadata {m}, full read {f}");
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn tal_metadata_checks_never_panic_or_overallocate(
        edits in prop::collection::vec((any::<usize>(), edit()), 1..4),
    ) {
        run_case(Fmt::Tal, &edits, "tal.hdf5")?;
    }

    #[test]
    fn zaragoza_metadata_checks_never_panic_or_overallocate(
        edits in prop::collection::vec((any::<usize>(), edit()), 1..4),
    ) {
        run_case(Fmt::Zaragoza, &edits, "zaragoza.hdf5")?;
    }
}

#[test]
fn the_base_files_are_valid() {
    for (layout, file) in [(Fmt::Tal, "base_tal.hdf5"), (Fmt::Zaragoza, "base_z.hdf5")] {
        let dir = TempDir::new("h5meta-base");
        let path = dir.path(file);
        write(&path, &base(layout)).unwrap();
        assert_eq!(check(&path, declared_counts(&base(layout))), (true, true));
    }
}

// ---------------------------------------------------------------------------------------------
// Corpus

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus/hdf5")
}

/// A corpus file: its name, layout and the edits of its base file.
type CorpusCase = (&'static str, Fmt, Vec<(usize, Edit)>);

/// The corpus.
fn corpus_cases() -> Vec<CorpusCase> {
    let replace = |kind, shape: &[usize], write| Edit::Replace {
        kind,
        shape: shape.to_vec(),
        write,
    };
    use Fmt::{Tal, Zaragoza};
    use Kind::{Float, Int, Str};
    vec![
        ("valid_tal.hdf5", Tal, vec![]),
        ("valid_zaragoza.hdf5", Zaragoza, vec![]),
        // 80 GB of counts declared (5·10^9 bins of 2 x 3 points), never written.
        (
            "bad_tal_80gb_h.hdf5",
            Tal,
            vec![(0, replace(Float, &[HUGE / 3, 2, 3], false))],
        ),
        (
            "bad_zaragoza_huge_colours.hdf5",
            Zaragoza,
            vec![(0, replace(Float, &[HUGE, 16, 1, 2, 3], false))],
        ),
        (
            "bad_tal_delta_t_string.hdf5",
            Tal,
            vec![(4, replace(Str, &[], true))],
        ),
        (
            "bad_tal_h_empty_axis.hdf5",
            Tal,
            vec![(0, replace(Float, &[16, 0, 3], true))],
        ),
        (
            "bad_tal_grid_rank_2.hdf5",
            Tal,
            vec![(2, replace(Float, &[6, 3], true))],
        ),
        (
            "bad_tal_t_start_huge.hdf5",
            Tal,
            vec![(5, replace(Float, &[HUGE], false))],
        ),
        (
            "bad_zaragoza_deltat_int_pair.hdf5",
            Zaragoza,
            vec![(2, replace(Int, &[2], true))],
        ),
        (
            "bad_zaragoza_no_camera_position.hdf5",
            Zaragoza,
            vec![(5, Edit::Remove)],
        ),
    ]
}

/// Regenerates `tests/corpus/hdf5/` (run with `--ignored`).
#[test]
#[ignore]
fn write_the_corpus() {
    let dir = corpus_dir();
    std::fs::create_dir_all(&dir).unwrap();
    for (file, layout, edits) in corpus_cases() {
        write(&dir.join(file), &apply(base(layout), &edits)).unwrap();
    }
}

#[test]
fn hdf5_corpus_replays() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(corpus_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "hdf5"))
        .collect();
    files.sort();
    assert!(files.len() >= 8, "{}", files.len());
    let cases = corpus_cases();
    for p in &files {
        let file = p.file_name().unwrap().to_string_lossy().into_owned();
        let len = std::fs::metadata(p).unwrap().len();
        assert!(len < 64 << 10, "{file}: {len} bytes");
        let declared = cases
            .iter()
            .find(|(f, _, _)| *f == file)
            .and_then(|(_, l, e)| declared_counts(&apply(base(*l), e)));
        let (meta_ok, full_ok) = check(p, declared);
        println!("{file}: metadata {meta_ok}, full read {full_ok}");
        assert_eq!(full_ok, file.starts_with("valid_"), "{file}");
    }
}
