//! Hostile inputs (issue 9, items 3 and 5): huge declared HDF5 datasets, a MAT zip bomb,
//! absurd simulate flags, FIFOs as inputs and all-zero outputs. Every run must end quickly
//! with an error message (or a warning), never by a signal, a panic or a hang.

mod common;

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{TempDir, json, s};

/// Longest any of these runs may take before the test fails (a hang).
const TIMEOUT: Duration = Duration::from_secs(20);

/// Runs `nlos args`, killing it and failing the test after [`TIMEOUT`]. Returns the output
/// and the wall time.
fn run(args: &[&str]) -> (Output, Duration) {
    let t = Instant::now();
    let mut child = common::spawn(
        Command::new(env!("CARGO_BIN_EXE_nlos"))
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    )
    .expect("cannot start the nlos binary");
    loop {
        if child.try_wait().unwrap().is_some() {
            return (child.wait_with_output().unwrap(), t.elapsed());
        }
        if t.elapsed() > TIMEOUT {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!(
                "nlos {args:?} still running after {TIMEOUT:?} (killed); stderr:\n{}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A refused run: an exit code (no signal death), not success, no panic, every needle in
/// stderr. (The exit-code mapping is being reworked elsewhere: only non-success is asserted.)
fn assert_refused(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert!(
        o.status.code().is_some(),
        "killed by a signal: {:?}\n{e}",
        o.status
    );
    assert_eq!(o.status.code(), Some(2), "bad input must exit 2:\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "expected {n:?} in:\n{e}");
    }
    println!("refused as expected: {}", e.trim_end());
}

fn assert_ok(o: &Output) {
    let e = stderr(o);
    assert!(o.status.success(), "{:?}\n{e}", o.status);
    assert!(!e.contains("panicked"), "{e}");
}

/// Peak resident memory (bytes) of the finished children of this process (getrusage through
/// `/proc/self/status` is per process; `ru_maxrss` of children is not reachable without libc,
/// so `/usr/bin/time` is used when present).
fn peak_rss_bytes(args: &[&str]) -> Option<(Output, u64)> {
    if !Path::new("/usr/bin/time").exists() {
        return None;
    }
    let o = common::output(
        Command::new("/usr/bin/time")
            .arg("-v")
            .arg(env!("CARGO_BIN_EXE_nlos"))
            .args(args),
    )
    .ok()?;
    let e = stderr(&o);
    let kib: u64 = e
        .lines()
        .find_map(|l| l.trim().strip_prefix("Maximum resident set size (kbytes):"))?
        .trim()
        .parse()
        .ok()?;
    Some((o, kib * 1024))
}

// ---------------------------------------------------------------------------------------------
// simulate flags

#[test]
fn simulate_refuses_absurd_jitter_and_memory_limits_before_any_work() {
    let t = TempDir::new("simflags");
    let out = t.path("c.npy");
    for (flags, needles) in [
        (
            vec!["--jitter", "1e9"],
            vec![
                "invalid --jitter 1e9",
                "must be in [0, 5.12]",
                "time window",
            ],
        ),
        (
            vec!["--jitter", "1e300"],
            vec!["invalid --jitter 1e300", "must be in [0, 5.12]"],
        ),
        (
            vec!["--jitter", "-1"],
            vec!["invalid --jitter", "[0, 5.12]"],
        ),
        (
            vec!["--max-memory", "9000000000000000000"],
            vec!["invalid --max-memory", "must be in [1 B,"],
        ),
        (
            vec!["--wall-points", "100000", "--bins", "100000"],
            vec!["above the memory limit"],
        ),
    ] {
        let mut args = vec!["simulate", "-o", s(&out), "-q"];
        args.extend(flags.iter().copied());
        let (o, dt) = run(&args);
        assert_refused(&o, &needles);
        assert!(dt < Duration::from_secs(5), "{flags:?} took {dt:?}");
        assert!(!out.exists());
    }
    // The largest jitter accepted (the whole window) runs.
    let (o, _) = run(&[
        "simulate",
        "-o",
        s(&out),
        "-q",
        "--wall-points",
        "4",
        "--bins",
        "64",
        "--jitter",
        "0.32",
        "--depth",
        "0.1",
    ]);
    assert_ok(&o);
}

// ---------------------------------------------------------------------------------------------
// All-zero outputs

#[test]
fn all_zero_capture_and_volume_warn_and_say_why() {
    let t = TempDir::new("zeros");
    let cap = t.path("z.npy");
    let sim_json = t.path("sim-report.json");
    // 64 bins of 5 mm reach 0.32 m of path; the letters at 0.5 m need 1 m.
    let (o, _) = run(&[
        "simulate",
        "-o",
        s(&cap),
        "--bins",
        "64",
        "--wall-points",
        "16",
        "--json",
        s(&sim_json),
    ]);
    assert_ok(&o);
    let e = stderr(&o);
    assert!(
        e.contains("warning: the simulated capture is all zeros"),
        "{e}"
    );
    assert!(e.contains("beyond its end"), "{e}");
    let w = json(&sim_json)["warnings"].clone();
    assert!(w[0].as_str().unwrap().contains("all zeros"), "{w}");

    // Depths the time window never reaches: refused, saying why.
    let vol = t.path("v.npy");
    let (o, _) = run(&[
        "reconstruct",
        s(&cap),
        "--wavelength",
        "0.15",
        "--depths",
        "0.3:0.6:0.05",
        "-o",
        s(&vol),
    ]);
    assert_refused(&o, &["depth start", "time window ends at 0.3200 m"]);
    assert!(!vol.exists());
    // Depths it reaches, but an all-zero capture: a warning that says why.
    let rec_json = t.path("rec.json");
    let (o, _) = run(&[
        "reconstruct",
        s(&cap),
        "--wavelength",
        "0.15",
        "--depths",
        "0.05:0.15:0.05",
        "-o",
        s(&vol),
        "--json",
        s(&rec_json),
    ]);
    assert_ok(&o);
    let e = stderr(&o);
    assert!(
        e.contains("warning: the reconstructed volume is all zeros"),
        "{e}"
    );
    assert!(e.contains("the capture is all zeros"), "{e}");
    let w = json(&rec_json)["warnings"].to_string();
    assert!(w.contains("volume is all zeros"), "{w}");
    // ... and no peak is reported for it (issue 12: a capture with no counts had a "peak").
    let r = json(&rec_json);
    for key in [
        "peak_x_m",
        "peak_y_m",
        "peak_z_m",
        "peak_index",
        "peak_intensity",
    ] {
        assert!(r[key].is_null(), "{key}: {}", r[key]);
    }
    assert!(e.contains("no peak (the volume is all zeros)"), "{e}");

    // An absurd wavelength is refused with the valid range, after the (small) read.
    for wl in ["1e-300", "0.009"] {
        let (o, _) = run(&[
            "reconstruct",
            s(&cap),
            "--wavelength",
            wl,
            "--depths",
            "0.3:0.6:0.05",
            "-o",
            s(&t.path("w.npy")),
        ]);
        assert_refused(
            &o,
            &["invalid --wavelength", "must be >= 0.01 m", "two time bins"],
        );
        let (o, _) = run(&[
            "info",
            s(&cap),
            "--wavelength",
            wl,
            "--depths",
            "0.3:0.6:0.05",
        ]);
        assert_refused(&o, &["invalid --wavelength", "must be >= 0.01 m"]);
    }
}

// ---------------------------------------------------------------------------------------------
// Metadata first: cheap checks before a large read

/// A float32 NPY capture of `(ny, nx, nt)` zeros, written as a header and a sparse extent (no
/// disk blocks, no time), with a hand-written sidecar (no size record): 0.01 m bins, 0.02 m
/// wall spacing.
fn sparse_npy_capture(path: &Path, ny: usize, nx: usize, nt: usize) -> u64 {
    let mut h =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({ny}, {nx}, {nt}), }}");
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(h.len() as u16).to_le_bytes());
    b.extend_from_slice(h.as_bytes());
    let len = b.len() as u64 + (ny * nx * nt * 4) as u64;
    let f = std::fs::File::create(path).unwrap();
    (&f).write_all(&b).unwrap();
    f.set_len(len).unwrap();
    std::fs::write(
        path.with_extension("json"),
        format!(
            r#"{{"wall": {{"nx": {nx}, "ny": {ny}, "spacing_m": 0.02}},
               "time": {{"unit": "m", "t0": 0.0, "bin": 0.01}}, "acquisition": "confocal"}}"#
        ),
    )
    .unwrap();
    len
}

#[test]
fn reconstruct_checks_the_metadata_before_reading_a_large_capture() {
    let t = TempDir::new("metafirst");
    let p = t.path("big.npy");
    // 64 x 64 x 65536 float32: 1 GiB of counts.
    let len = sparse_npy_capture(&p, 64, 64, 65536);
    assert!(len > 1 << 30);
    let out = t.path("v.npy");
    // 64 MiB of counts on 4096 bins: its time window ends at 40.96 m of path.
    let q = t.path("window.npy");
    sparse_npy_capture(&q, 64, 64, 4096);
    let recon = |wl: &'static str, depths: &'static str, extra: &[&'static str]| {
        let input = if depths.starts_with("1000") { &q } else { &p };
        let mut a = vec![
            "reconstruct",
            s(input),
            "--wavelength",
            wl,
            "--depths",
            depths,
            "-o",
            s(&out),
        ];
        a.extend_from_slice(extra);
        a.iter().map(|x| x.to_string()).collect::<Vec<String>>()
    };
    // Each refusal: exit 2, well under a second's work, and (with /usr/bin/time) a peak RSS far
    // below the 1 GiB the counts would take. The 16 MiB limit is far below the data: a
    // wavelength error (not a memory error) shows the counts were never read.
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            recon("0.001", "0.3:0.5:0.1", &["--max-memory", "16M"]),
            vec!["invalid --wavelength", "must be >= 0.02 m", "two time bins"],
        ),
        (
            recon(
                "0.1",
                "0.3:0.5:0.1",
                &["--trim-bins", "65536", "--max-memory", "16M"],
            ),
            vec!["invalid --trim-bins 65536", "(65536)"],
        ),
        (
            // A plane at 1000 m is out of the time window's reach: refused by the plan, made
            // from the metadata (the limit admits reading the 64 MiB).
            recon("0.1", "1000:1001:1", &["--max-memory", "1G"]),
            vec!["cannot plan the reconstruction", "depth start"],
        ),
        (
            recon("0.1", "0.3:0.5:0.1", &["--max-memory", "16M"]),
            vec![
                "big.npy",
                "NPY array of shape (64, 64, 65536)",
                "above the memory limit of 16000000 bytes",
                "refused before reading",
            ],
        ),
    ];
    for (args, needles) in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (o, dt) = run(&args);
        assert_refused(&o, needles);
        println!("{:?}: refused in {dt:?}", &args[5..]);
        assert!(dt < Duration::from_secs(2), "{dt:?}");
        assert!(!out.exists());
        if let Some((o, rss)) = peak_rss_bytes(&args) {
            assert_eq!(o.status.code(), Some(2));
            println!("  peak RSS {rss} bytes ({:.1} MiB)", rss as f64 / 1048576.0);
            assert!(rss < 64 << 20, "peak RSS {rss}");
        }
    }
    // info describes it from the metadata within 16 MiB; with --counts it must read the data.
    let (o, _) = run(&["info", s(&p), "--max-memory", "16M"]);
    assert_ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("65536 bins"));
    let (o, _) = run(&["info", s(&p), "--counts", "--max-memory", "16M"]);
    assert_refused(&o, &["big.npy", "above the limit"]);
}

// ---------------------------------------------------------------------------------------------
// FIFOs and other non-regular inputs

fn mkfifo(path: &Path) -> bool {
    let _spawning = common::spawning();
    Command::new("mkfifo")
        .arg(path)
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

#[test]
fn fifo_and_directory_inputs_are_refused_without_hanging() {
    let t = TempDir::new("fifo");
    let fifo = t.path("in.npy");
    if !mkfifo(&fifo) {
        eprintln!("mkfifo unavailable: test skipped");
        return;
    }
    let out = t.path("out.npy");
    let cases: Vec<Vec<&str>> = vec![
        vec![
            "propagate",
            s(&fifo),
            "-o",
            s(&out),
            "--dx",
            "1e-3",
            "--wavelength",
            "1e-6",
            "--z",
            "0.1",
        ],
        vec!["wdf", s(&fifo), "-o", s(&out), "--dx", "1e-3"],
        vec!["info", s(&fifo)],
        vec![
            "reconstruct",
            s(&fifo),
            "--wavelength",
            "0.1",
            "--depths",
            "0.3:0.5:0.1",
            "-o",
            s(&out),
        ],
    ];
    for args in &cases {
        let (o, dt) = run(args);
        assert_refused(&o, &["in.npy", "FIFO", "regular file"]);
        assert!(dt < Duration::from_secs(5), "{args:?} took {dt:?}");
        assert!(!out.exists());
    }
    // A directory as input.
    let (o, _) = run(&["info", s(&t.0)]);
    assert_refused(&o, &["a directory", "regular file"]);

    // A regular NPY capture whose JSON sidecar is a FIFO.
    let cap = t.path("cap.npy");
    let (o, _) = run(&[
        "simulate",
        "-o",
        s(&cap),
        "-q",
        "--wall-points",
        "4",
        "--bins",
        "64",
    ]);
    assert_ok(&o);
    let side = t.path("cap.json");
    std::fs::remove_file(&side).unwrap();
    assert!(mkfifo(&side));
    let (o, _) = run(&["info", s(&cap)]);
    assert_refused(&o, &["cap.json", "sidecar", "FIFO"]);
}

// ---------------------------------------------------------------------------------------------
// MAT zip bomb

/// A MAT v5 file with one compressed `double` variable `rect_data` of `dims` holding zeros: a
/// small file that inflates to `8·prod(dims)` bytes.
fn mat_bomb(dims: [u32; 3]) -> Vec<u8> {
    let count: u64 = dims.iter().map(|&d| d as u64).product();
    let data_bytes = count * 8;
    let mut m = Vec::new();
    // array flags: miUINT32, 8 bytes, class double (6)
    m.extend_from_slice(&6u32.to_le_bytes());
    m.extend_from_slice(&8u32.to_le_bytes());
    m.extend_from_slice(&6u32.to_le_bytes());
    m.extend_from_slice(&0u32.to_le_bytes());
    // dims: miINT32, 12 bytes (+4 padding)
    m.extend_from_slice(&5u32.to_le_bytes());
    m.extend_from_slice(&12u32.to_le_bytes());
    for d in dims {
        m.extend_from_slice(&d.to_le_bytes());
    }
    m.extend_from_slice(&[0; 4]);
    // name: miINT8 "rect_data" (9 bytes, padded to 16)
    m.extend_from_slice(&1u32.to_le_bytes());
    m.extend_from_slice(&9u32.to_le_bytes());
    m.extend_from_slice(b"rect_data\0\0\0\0\0\0\0");
    // real part: miDOUBLE
    m.extend_from_slice(&9u32.to_le_bytes());
    m.extend_from_slice(&(data_bytes as u32).to_le_bytes());
    let header_len = m.len() as u64;
    // The miMATRIX element, compressed.
    let mut enc = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(&14u32.to_le_bytes()).unwrap();
    enc.write_all(&((header_len + data_bytes) as u32).to_le_bytes())
        .unwrap();
    enc.write_all(&m).unwrap();
    let zeros = vec![0u8; 1 << 20];
    let mut left = data_bytes;
    while left > 0 {
        let n = left.min(zeros.len() as u64) as usize;
        enc.write_all(&zeros[..n]).unwrap();
        left -= n as u64;
    }
    let z = enc.finish().unwrap();
    let mut f = Vec::new();
    let mut text = b"MATLAB 5.0 MAT-file, made by the nlos robustness test".to_vec();
    text.resize(116, b' ');
    f.extend_from_slice(&text);
    f.extend_from_slice(&[0; 8]);
    f.extend_from_slice(&0x0100u16.to_le_bytes());
    f.extend_from_slice(b"IM");
    f.extend_from_slice(&15u32.to_le_bytes());
    f.extend_from_slice(&(z.len() as u32).to_le_bytes());
    f.extend_from_slice(&z);
    f
}

#[test]
fn mat_zip_bomb_is_refused_at_the_limit() {
    let t = TempDir::new("bomb");
    let p = t.path("bomb.mat");
    // 512 x 512 x 640 doubles: 1.34 GB inflated, ~1.3 MiB on disk.
    let mut bytes = mat_bomb([512, 512, 640]);
    let bomb_inflated = 512u64 * 512 * 640 * 8;
    assert!(bytes.len() < 8 << 20, "{}", bytes.len());
    // With the required `width`, its metadata is valid.
    bytes.extend_from_slice(&mat_scalar("width", 0.5));
    std::fs::write(&p, &bytes).unwrap();
    let limit = "1G";
    // Without --counts, info reads the array headers only (the compressed element is inflated
    // as far as its header): described at once, at a small RSS.
    let meta_args = ["info", s(&p), "--max-memory", limit];
    let (o, dt) = run(&meta_args);
    assert_ok(&o);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("(640, 512, 512)")
            || String::from_utf8_lossy(&o.stdout).contains("512 x 512"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    println!("MAT bomb, metadata only: described in {dt:?}");
    assert!(dt < Duration::from_secs(2), "{dt:?}");
    if let Some((o, rss)) = peak_rss_bytes(&meta_args) {
        assert!(o.status.success());
        println!("MAT bomb, metadata only: peak RSS {rss} bytes");
        assert!(rss < 64 << 20, "peak RSS {rss}");
    }
    // Without the width, the metadata says so (still without inflating the element).
    let nw = t.path("nowidth.mat");
    std::fs::write(&nw, mat_bomb([512, 512, 640])).unwrap();
    let (o, dt) = run(&["info", s(&nw), "--counts", "--max-memory", limit]);
    assert_refused(&o, &["nowidth.mat", "no wall size", "--wall-size"]);
    assert!(dt < Duration::from_secs(2), "{dt:?}");
    let args = ["info", s(&p), "--counts", "--max-memory", limit];
    let (o, dt) = run(&args);
    assert_refused(
        &o,
        &[
            "bomb.mat",
            "compressed element",
            "above the limit of 1000000000",
        ],
    );
    println!("MAT bomb ({bomb_inflated} bytes inflated) refused in {dt:?}");
    assert!(dt < Duration::from_secs(10), "{dt:?}");
    if let Some((o, rss)) = peak_rss_bytes(&args) {
        assert!(!o.status.success());
        println!("MAT bomb: peak RSS {rss} bytes, limit {limit}");
        assert!(rss < 1_000_000_000, "peak RSS {rss}");
    }
    // Below the declared size, a smaller bomb that fits is read (all zeros) and described.
    let small = t.path("small.mat");
    let mut b = mat_bomb([64, 64, 256]);
    // Add the required `width` (a 1x1 double 0.5) uncompressed after the bomb.
    b.extend_from_slice(&mat_scalar("width", 0.5));
    std::fs::write(&small, &b).unwrap();
    let (o, _) = run(&["info", s(&small), "--counts", "--max-memory", "1G"]);
    assert_ok(&o);
    // Its metadata is read within 10 MB; its counts are not.
    let (o, _) = run(&["info", s(&small), "--max-memory", "10M"]);
    assert_ok(&o);
    let args = ["info", s(&small), "--counts", "--max-memory", "10M"];
    let (o, _) = run(&args);
    assert_refused(&o, &["small.mat", "above the limit of 10000000"]);
}

/// An uncompressed 1 x 1 double MAT element.
fn mat_scalar(name: &str, v: f64) -> Vec<u8> {
    let mut m = Vec::new();
    m.extend_from_slice(&6u32.to_le_bytes());
    m.extend_from_slice(&8u32.to_le_bytes());
    m.extend_from_slice(&6u32.to_le_bytes());
    m.extend_from_slice(&0u32.to_le_bytes());
    m.extend_from_slice(&5u32.to_le_bytes());
    m.extend_from_slice(&8u32.to_le_bytes());
    m.extend_from_slice(&1u32.to_le_bytes());
    m.extend_from_slice(&1u32.to_le_bytes());
    let mut nm = name.as_bytes().to_vec();
    m.extend_from_slice(&1u32.to_le_bytes());
    m.extend_from_slice(&(nm.len() as u32).to_le_bytes());
    nm.resize(nm.len().div_ceil(8) * 8, 0);
    m.extend_from_slice(&nm);
    m.extend_from_slice(&9u32.to_le_bytes());
    m.extend_from_slice(&8u32.to_le_bytes());
    m.extend_from_slice(&v.to_le_bytes());
    let mut out = Vec::new();
    out.extend_from_slice(&14u32.to_le_bytes());
    out.extend_from_slice(&(m.len() as u32).to_le_bytes());
    out.extend_from_slice(&m);
    out
}

// ---------------------------------------------------------------------------------------------
// HDF5 with huge declared datasets

#[cfg(feature = "hdf5")]
mod hdf5_huge {
    use super::*;
    use hdf5_metno as h5;

    /// A tal file whose `H` declares `(t, sx, sy)` float32, chunked and never written (so the
    /// file stays a few KiB), with a valid H_format.
    fn tal_declared(path: &Path, shape: [usize; 3]) {
        let _no_spawns = common::no_spawns();
        let f = h5::File::create(path).unwrap();
        f.new_dataset::<f32>()
            .chunk([1, shape[1].min(256), shape[2].min(256)])
            .shape(shape)
            .create("H")
            .unwrap();
        f.new_dataset::<i32>()
            .shape([1])
            .create("H_format")
            .unwrap()
            .write_raw(&[1i32])
            .unwrap();
    }

    /// A tal file with `nt` bins on a 2 x 2 confocal grid (0.1 m spacing, 0.01 m bins), `H`
    /// chunked and never written: a few KiB declaring `16·nt` bytes of counts.
    fn tal_declared_bins(path: &Path, nt: usize) {
        let _no_spawns = common::no_spawns();
        let f = h5::File::create(path).unwrap();
        f.new_dataset::<f32>()
            .chunk([nt.min(1 << 16), 2, 2])
            .shape([nt, 2, 2])
            .create("H")
            .unwrap();
        f.new_dataset::<i32>()
            .shape([1])
            .create("H_format")
            .unwrap()
            .write_raw(&[1i32])
            .unwrap();
        let g = [
            0.0f32, 0.0, 0.0, 0.0, 0.1, 0.0, 0.1, 0.0, 0.0, 0.1, 0.1, 0.0,
        ];
        for n in ["sensor_grid_xyz", "laser_grid_xyz"] {
            f.new_dataset::<f32>()
                .shape([2, 2, 3])
                .create(n)
                .unwrap()
                .write_raw(&g)
                .unwrap();
        }
        for (n, v) in [("delta_t", 0.01f64), ("t_start", 0.0)] {
            f.new_dataset::<f64>()
                .shape(())
                .create(n)
                .unwrap()
                .write_scalar(&v)
                .unwrap();
        }
    }

    fn reconstruct_args<'a>(input: &'a str, out: &'a str, limit: &'a str) -> Vec<&'a str> {
        vec![
            "reconstruct",
            input,
            "--wavelength",
            "0.1",
            "--depths",
            "0.3:0.5:0.1",
            "-o",
            out,
            "--max-memory",
            limit,
        ]
    }

    #[test]
    fn tal_with_an_80_gb_unallocated_h_is_refused_quickly() {
        let t = TempDir::new("h5huge");
        let p = t.path("huge.hdf5");
        // 5000 x 2000 x 2000 float32 = 80 GB declared.
        tal_declared(&p, [5000, 2000, 2000]);
        assert!(std::fs::metadata(&p).unwrap().len() < 1 << 20);
        let out = t.path("v.npy");
        // Only H and H_format: the metadata (read first, with or without --counts) stops at
        // the missing sensor grid.
        for args in [vec!["info", s(&p)], vec!["info", s(&p), "--counts"]] {
            let (o, dt) = run(&args);
            assert_refused(&o, &["huge.hdf5", "'sensor_grid_xyz' is missing"]);
            assert!(dt < Duration::from_secs(5), "{dt:?}");
        }
        // A complete tal file declaring 80 GB (5·10^9 bins of 2 x 2 points): info describes it
        // from its metadata; reconstruct and info --counts refuse it before reading.
        let q = t.path("huge2.hdf5");
        tal_declared_bins(&q, 5_000_000_000);
        assert!(std::fs::metadata(&q).unwrap().len() < 1 << 20);
        let j = t.path("info.json");
        let (o, dt) = run(&["info", s(&q), "--max-memory", "1G", "--json", s(&j)]);
        assert_ok(&o);
        assert!(dt < Duration::from_secs(5), "{dt:?}");
        let v = json(&j);
        assert_eq!(v["shape"], serde_json::json!([2, 2, 5_000_000_000u64]));
        assert_eq!(v["data_bytes"], 80_000_000_000u64);
        assert!(v["total_counts"].is_null());
        for args in [
            vec!["info", s(&q), "--counts", "--max-memory", "1G"],
            reconstruct_args(s(&q), s(&out), "1G"),
        ] {
            let (o, dt) = run(&args);
            assert_refused(
                &o,
                &[
                    "huge2.hdf5",
                    "dataset 'H'",
                    "above the memory limit",
                    "refused before reading",
                ],
            );
            println!("{args:?}: refused in {dt:?}");
            assert!(dt < Duration::from_secs(5), "{dt:?}");
            assert!(!out.exists());
        }
    }

    #[test]
    fn huge_auxiliary_datasets_are_refused_without_reading_them() {
        let t = TempDir::new("h5aux");
        let p = t.path("aux.hdf5");
        // A valid small tal H and grids, but delta_t declared with 10^10 values (40 GB).
        {
            let _no_spawns = common::no_spawns();
            let f = h5::File::create(&p).unwrap();
            let (nt, sx, sy) = (16usize, 2usize, 2usize);
            f.new_dataset::<f32>()
                .shape([nt, sx, sy])
                .create("H")
                .unwrap()
                .write_raw(&vec![0f32; nt * sx * sy])
                .unwrap();
            f.new_dataset::<i32>()
                .shape([1])
                .create("H_format")
                .unwrap()
                .write_raw(&[1i32])
                .unwrap();
            let mut g = Vec::new();
            for ix in 0..sx {
                for iy in 0..sy {
                    g.extend_from_slice(&[ix as f32 * 0.1, iy as f32 * 0.1, 0.0]);
                }
            }
            for n in ["sensor_grid_xyz", "laser_grid_xyz"] {
                f.new_dataset::<f32>()
                    .shape([sx, sy, 3])
                    .create(n)
                    .unwrap()
                    .write_raw(&g)
                    .unwrap();
            }
            f.new_dataset::<f32>()
                .chunk([1 << 20])
                .shape([10_000_000_000usize])
                .create("delta_t")
                .unwrap();
        }
        let (o, dt) = run(&["info", s(&p)]);
        assert_refused(
            &o,
            &["aux.hdf5", "'delta_t' must hold one value", "10000000000"],
        );
        assert!(dt < Duration::from_secs(5), "{dt:?}");
    }

    /// A Zaragoza confocal capture on a 1 x 2 grid with `colors` colour channels and `nt` bins,
    /// `data` chunked and never written (zeros, the fill value).
    fn zaragoza_declared(path: &Path, colors: usize, nt: usize) {
        let _no_spawns = common::no_spawns();
        let f = h5::File::create(path).unwrap();
        f.new_dataset::<f32>()
            .chunk([colors.min(1 << 16), nt.min(64), 1, 1, 2])
            .shape([colors, nt, 1, 1, 2])
            .create("data")
            .unwrap();
        f.new_dataset::<f32>()
            .shape([3, 1, 2])
            .create("cameraGridPositions")
            .unwrap()
            .write_raw(&[-0.1f32, 0.1, 0.0, 0.0, 0.0, 0.0])
            .unwrap();
        for (n, v) in [("deltaT", 0.01f64), ("t0", 0.0), ("isConfocal", 1.0)] {
            f.new_dataset::<f64>()
                .shape([1])
                .create(n)
                .unwrap()
                .write_raw(&[v])
                .unwrap();
        }
        for n in ["cameraPosition", "laserPosition"] {
            f.new_dataset::<f64>()
                .shape([3])
                .create(n)
                .unwrap()
                .write_raw(&[0.0, -0.5, 0.5])
                .unwrap();
        }
    }

    #[test]
    fn zaragoza_with_80_gb_declared_data_is_refused_quickly() {
        let t = TempDir::new("zhuge");
        let p = t.path("zhuge.hdf5");
        // 1 colour, 10^10 bins, 2 points: 80 GB of f32 counts declared.
        zaragoza_declared(&p, 1, 10_000_000_000);
        let out = t.path("v.npy");
        for args in [
            vec!["info", s(&p), "--counts", "--max-memory", "1G"],
            reconstruct_args(s(&p), s(&out), "1G"),
        ] {
            let (o, dt) = run(&args);
            assert_refused(
                &o,
                &["zhuge.hdf5", "dataset 'data'", "above the memory limit"],
            );
            assert!(dt < Duration::from_secs(5), "{dt:?}");
        }
        // Described from its metadata without reading it.
        let (o, dt) = run(&["info", s(&p), "--max-memory", "1G"]);
        assert_ok(&o);
        assert!(dt < Duration::from_secs(5), "{dt:?}");
    }

    #[test]
    fn zaragoza_with_20_million_colours_is_read_in_blocks() {
        let t = TempDir::new("zcol");
        let p = t.path("zcol.hdf5");
        zaragoza_declared(&p, 20_000_000, 4);
        let j = t.path("info.json");
        let (o, dt) = run(&["info", s(&p), "--json", s(&j)]);
        assert_ok(&o);
        println!("20M colours: info in {dt:?}");
        let v = json(&j);
        assert_eq!(v["shape"], serde_json::json!([1, 2, 4]));
        let notes = v["notes"].to_string();
        assert!(
            notes.contains("summed 20000000 colour channel(s)"),
            "{notes}"
        );
        // Reading them (640 MB declared, under the limit) sums them a block at a time.
        let (o, dt) = run(&["info", s(&p), "--counts", "--json", s(&j)]);
        assert_ok(&o);
        println!("20M colours: info --counts in {dt:?}");
        assert_eq!(json(&j)["total_counts"], 0.0);
        // 10^10 colours (160 GB declared, unallocated) are refused before the first block.
        let q = t.path("zcol10.hdf5");
        zaragoza_declared(&q, 10_000_000_000, 4);
        let (o, dt) = run(&["info", s(&q), "--counts", "--max-memory", "1G"]);
        assert_refused(&o, &["zcol10.hdf5", "dataset 'data'", "values to sum"]);
        assert!(dt < Duration::from_secs(5), "{dt:?}");
    }
}
