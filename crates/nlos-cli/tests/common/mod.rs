//! Helpers shared by the CLI integration tests: temp dirs, running the binary, NPY fixtures.

#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};

use ndarray::ArrayD;
use num_complex::Complex64;
use serde_json::Value;

pub use nlos_cli::io::npy;

pub mod mat_writer;

/// Set (to anything) to keep the tests' scratch directories for inspection: each is then left
/// in place and its path printed to stderr (`--nocapture` shows it).
pub const KEEP_ENV: &str = "NLOS_TEST_KEEP";

/// A fresh, empty directory under the system temp dir (`nlos-cli-test-{name}-XXXXXX`, a unique
/// name), removed with its contents when dropped, also when the test panics and unwinds (unless
/// [`KEEP_ENV`] is set). `.0` is its path; `.1` owns the directory (dropping it removes it).
pub struct TempDir(pub PathBuf, tempfile::TempDir);

impl TempDir {
    pub fn new(name: &str) -> Self {
        let keep = std::env::var_os(KEEP_ENV).is_some();
        let dir = tempfile::Builder::new()
            .prefix(&format!("nlos-cli-test-{name}-"))
            .disable_cleanup(keep)
            .tempdir()
            .unwrap();
        if keep {
            eprintln!("{KEEP_ENV}: keeping {}", dir.path().display());
        }
        Self(dir.path().to_path_buf(), dir)
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

/// Orders the test process's child processes against the HDF5 files it writes itself. HDF5
/// opens a file without close-on-exec and holds a `flock(2)` on it (exclusive while writing);
/// a child spawned (from any test thread) while such a file is open inherits the descriptor,
/// and with it the lock, which then outlives the writer's close for as long as that child runs:
/// an `nlos` run opening the finished file meanwhile fails with "unable to lock file, errno =
/// 11". Spawns share this lock for the instant of the spawn; an HDF5 writer holds it alone
/// ([`no_spawns`]) from before its create to after its close.
static SPAWNS: RwLock<()> = RwLock::new(());

/// Held while an HDF5 file of the test process is open for writing: no child process is
/// spawned meanwhile (see [`SPAWNS`]). Take it before creating the file, so that the file (a
/// later local) is closed before the guard is dropped.
pub fn no_spawns() -> RwLockWriteGuard<'static, ()> {
    SPAWNS.write().unwrap_or_else(|e| e.into_inner())
}

/// Held while a child process is spawned (see [`SPAWNS`]); shared with other spawns.
pub fn spawning() -> RwLockReadGuard<'static, ()> {
    SPAWNS.read().unwrap_or_else(|e| e.into_inner())
}

/// `cmd.spawn()`, never while a [`no_spawns`] guard is held.
pub fn spawn(cmd: &mut Command) -> std::io::Result<Child> {
    let _spawning = spawning();
    cmd.spawn()
}

/// `cmd.output()` (stdin closed, stdout and stderr captured), spawned through [`spawn`].
pub fn output(cmd: &mut Command) -> std::io::Result<Output> {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    spawn(cmd)?.wait_with_output()
}

pub fn nlos(args: &[&str]) -> Output {
    output(Command::new(env!("CARGO_BIN_EXE_nlos")).args(args))
        .expect("cannot start the nlos binary")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn assert_ok(o: &Output) {
    assert!(
        o.status.success(),
        "nlos failed: {:?}\nstderr:\n{}",
        o.status,
        stderr(o)
    );
    assert!(!stderr(o).contains("panicked"), "{}", stderr(o));
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Writes a complex128 NPY fixture as is (NaN and infinities included: the library's writer
/// refuses those, but the tests need them as bad inputs).
pub fn write_c128(path: &Path, a: &ArrayD<Complex64>) {
    fs::write(path, npy::to_bytes_complex128(&a.view())).unwrap();
}

pub fn json(path: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

/// An NPY file with any `descr` and raw little-endian data, padded like NumPy.
pub fn raw_npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    let mut h =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}").into_bytes();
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
