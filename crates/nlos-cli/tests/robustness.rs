//! The guarantees of issue 9 through the real binary: no silent NaN volume, nothing the user has
//! is destroyed (inputs, sidecars, other outputs, device nodes), absurd flags are refused with
//! their range before any work, interrupts and disk faults leave the old files and no
//! temporaries, and exit codes say whose fault a failure is (2 input, 1 internal, 130/143
//! interrupt).

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::*;

/// Exit status 2 (bad input), no panic, every needle in the message.
fn assert_bad_input(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr:\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "expected {n:?} in:\n{e}");
    }
}

/// Files in `dir` whose name marks a temporary of ours.
fn temporaries(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect()
}

/// A small confocal point capture (NPY + sidecar).
fn capture(t: &TempDir, name: &str) -> PathBuf {
    let cap = t.path(name);
    let o = nlos(&[
        "simulate",
        "-o",
        s(&cap),
        "--points",
        "0,0,0.4",
        "--wall-points",
        "16",
        "--wall-size",
        "0.6",
        "--bins",
        "256",
        "-q",
    ]);
    assert_ok(&o);
    cap
}

fn reconstruct(cap: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "reconstruct",
        s(cap),
        "--wavelength",
        "0.1",
        "--depths",
        "0.3:0.5:0.05",
        "-q",
    ];
    args.extend_from_slice(extra);
    nlos(&args)
}

/// The issue's reproduction, exactly: before the radial band limit 31 of the 81 planes were
/// NaN and the run exited 0.
#[test]
fn issue_reproduction_writes_a_finite_volume() {
    let t = TempDir::new("nan");
    let (cap, vol) = (t.path("s.npy"), t.path("v.npy"));
    let o = nlos(&[
        "simulate",
        "-o",
        s(&cap),
        "--wall-size",
        "0.6",
        "--wall-points",
        "64",
        "--bins",
        "512",
        "--bin-width",
        "0.005",
        "--depth",
        "0.45",
        "-q",
    ]);
    assert_ok(&o);
    let o = nlos(&[
        "reconstruct",
        s(&cap),
        "--wavelength",
        "0.03",
        "--depths",
        "0.3:0.7:0.005",
        "-o",
        s(&vol),
        "--json",
        s(&t.path("r.json")),
        "-q",
    ]);
    assert_ok(&o);
    let (v, _) = npy::read_complex(&vol).unwrap();
    assert_eq!(v.shape(), &[81, 64, 64]);
    let bad = v.iter().filter(|z| !z.re.is_finite()).count();
    assert_eq!(bad, 0, "{bad} non-finite voxels");
    // Every plane carries signal (the letters at 0.45 m blur into all of 0.3–0.7 m).
    for (d, plane) in v.outer_iter().enumerate() {
        assert!(plane.iter().any(|z| z.re > 0.0), "plane {d} is all zero");
    }
}

#[test]
fn outputs_never_replace_inputs_sidecars_or_each_other() {
    let t = TempDir::new("paths");
    let cap = capture(&t, "c.npy");
    let side = cap.with_extension("json");
    let before = (fs::read(&cap).unwrap(), fs::read(&side).unwrap());
    let link = t.path("link.npy");
    std::os::unix::fs::symlink(&cap, &link).unwrap();
    let hard = t.path("hard.npy");
    fs::hard_link(&cap, &hard).unwrap();
    let dotted = t.0.join(".").join("c.npy");
    for target in [&cap, &dotted, &link, &hard] {
        let o = reconstruct(&cap, &["-o", s(target)]);
        assert_bad_input(&o, &["-o", "refusing to overwrite"]);
    }
    // The input's sidecar, as --json or as the volume.
    let o = reconstruct(&cap, &["-o", s(&t.path("v.npy")), "--json", s(&side)]);
    assert_bad_input(&o, &["--json", "sidecar"]);
    // Two outputs of one run on one file.
    let vol = t.path("v.npy");
    let o = reconstruct(
        &cap,
        &["-o", s(&vol), "--complex", s(&t.0.join(".").join("v.npy"))],
    );
    assert_bad_input(&o, &["--complex", "also given for --output"]);
    let o = reconstruct(&cap, &["-o", s(&vol), "--json", s(&vol)]);
    assert_bad_input(&o, &["--json", "also given for --output"]);
    assert!(!vol.exists());
    // simulate: the capture's own sidecar cannot be the capture.
    let o = nlos(&["simulate", "-o", s(&t.path("cap.json")), "-q"]);
    assert_bad_input(&o, &["sidecar", "cap.json"]);
    assert!(!t.path("cap.json").exists());
    assert_eq!(fs::read(&cap).unwrap(), before.0);
    assert_eq!(fs::read(&side).unwrap(), before.1);
    assert!(temporaries(&t.0).is_empty(), "{:?}", temporaries(&t.0));
}

#[test]
fn device_outputs_are_written_in_place() {
    let t = TempDir::new("dev");
    let cap = capture(&t, "c.npy");
    let o = reconstruct(&cap, &["-o", "/dev/null", "--json", "/dev/stdout"]);
    assert_ok(&o);
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(report.get("peak_index").is_some(), "{report}");
    use std::os::unix::fs::FileTypeExt;
    assert!(
        fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
}

/// A disk that fills up (ENOSPC on /dev/full) is an internal failure (exit 1), and the
/// run leaves nothing new behind: the other outputs were only staged.
#[test]
fn a_full_disk_leaves_no_new_files() {
    let t = TempDir::new("full");
    let cap = capture(&t, "c.npy");
    let vol = t.path("v.npy");
    let mip = t.path("m.png");
    let o = reconstruct(
        &cap,
        &["-o", s(&vol), "--mip", s(&mip), "--json", "/dev/full"],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("/dev/full"), "{e}");
    assert!(!vol.exists() && !mip.exists());
    assert!(temporaries(&t.0).is_empty(), "{:?}", temporaries(&t.0));
    let o = nlos(&[
        "simulate",
        "-o",
        s(&t.path("new.npy")),
        "--json",
        "/dev/full",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!t.path("new.npy").exists() && !t.path("new.json").exists());
}

/// Each absurd flag is refused quickly, with the valid range in the message.
#[test]
fn absurd_flags_are_refused_with_their_range() {
    let t = TempDir::new("flags");
    let cap = capture(&t, "c.npy");
    let vol = t.path("v.npy");
    for (depths, needle) in [
        ("0.3:1e30:1e-10", "<= 1e4"),
        ("0.3:1e300:1", "<= 1e4"),
        ("1e300:1e300:1", "<= 1e4"),
        ("0.01:10485.76:0.01", "<= 1e4"),
        ("0.01:5000:0.01", "1 ..= 65536"),
        ("5:6:0.1", "time window ends at 1.2800 m"),
    ] {
        let start = Instant::now();
        let o = nlos(&[
            "reconstruct",
            s(&cap),
            "--wavelength",
            "0.1",
            "--depths",
            depths,
            "-o",
            s(&vol),
        ]);
        assert_bad_input(&o, &["depth", needle]);
        assert!(start.elapsed() < Duration::from_secs(20), "{depths}");
    }
    let o = reconstruct(&cap, &["-o", s(&vol), "--threads", "100000"]);
    assert_bad_input(&o, &["--threads", "1 ..= 1024"]);
    // 40 000 depths (80 kB of flag: one argument may hold 128 KiB on Linux).
    let many = vec!["1"; 40_000].join(",");
    let start = Instant::now();
    let o = nlos(&["sampling", "--depths", &many]);
    assert_bad_input(&o, &["--depths", "1 ..= 256"]);
    assert!(start.elapsed() < Duration::from_secs(20));
    assert!(!vol.exists());
}

/// SIGINT and SIGTERM stop a run promptly with 130 / 143, remove its temporaries and leave the
/// previous outputs as they were.
#[test]
fn interrupts_leave_the_old_outputs_and_no_temporaries() {
    let t = TempDir::new("sig");
    // A capture whose reconstruction takes seconds: 64² wall, 2048 bins, 400 depths.
    let cap = t.path("big.npy");
    let o = nlos(&[
        "simulate",
        "-o",
        s(&cap),
        "--wall-points",
        "64",
        "--bins",
        "2048",
        "-q",
    ]);
    assert_ok(&o);
    let vol = t.path("v.npy");
    let js = t.path("r.json");
    for (sig, code) in [("-INT", 130), ("-TERM", 143)] {
        fs::write(&vol, b"old volume").unwrap();
        fs::write(&js, b"old report").unwrap();
        let child = Command::new(env!("CARGO_BIN_EXE_nlos"))
            .args([
                "reconstruct",
                s(&cap),
                "--wavelength",
                "0.04",
                "--depths",
                "0.2:2.2:0.005",
                "--method",
                "exact",
                "-o",
                s(&vol),
                "--json",
                s(&js),
                "--exr",
                s(&t.path("v.exr")),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(1500));
        let kill = Command::new("kill")
            .args([sig, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(kill.success());
        let start = Instant::now();
        let out = child.wait_with_output().unwrap();
        println!(
            "{sig}: exited {:?} {:.2} s after the signal",
            out.status.code(),
            start.elapsed().as_secs_f64()
        );
        assert_eq!(out.status.code(), Some(code), "{}", stderr(&out));
        assert!(start.elapsed() < Duration::from_secs(5));
        assert!(stderr(&out).contains("interrupted"), "{}", stderr(&out));
        assert_eq!(fs::read(&vol).unwrap(), b"old volume");
        assert_eq!(fs::read(&js).unwrap(), b"old report");
        assert!(!t.path("v.exr").exists());
        assert!(temporaries(&t.0).is_empty(), "{:?}", temporaries(&t.0));
    }
}

/// Exit codes: clap usage errors and bad input 2, success 0.
#[test]
fn exit_codes_say_whose_fault() {
    let t = TempDir::new("codes");
    assert_eq!(nlos(&["reconstruct"]).status.code(), Some(2));
    assert_eq!(nlos(&["no-such-command"]).status.code(), Some(2));
    let o = reconstruct(&t.path("missing.npy"), &["-o", s(&t.path("v.npy"))]);
    assert_bad_input(&o, &["missing.npy"]);
    let o = nlos(&[
        "propagate",
        s(&t.path("missing.npy")),
        "-o",
        s(&t.path("o.npy")),
        "--dx",
        "1e-6",
        "--wavelength",
        "5e-7",
        "--z",
        "1e-3",
    ]);
    assert_bad_input(&o, &["missing.npy"]);
}

/// An NPY capture and its sidecar are one capture: a sidecar beside an NPY it was not written
/// with (a new NPY beside the old sidecar) is refused instead of reconstructed at the wrong
/// depth.
#[test]
fn a_mismatched_npy_and_sidecar_pair_is_refused() {
    let t = TempDir::new("pair");
    let a = capture(&t, "a.npy");
    let b = t.path("b.npy");
    let o = nlos(&[
        "simulate",
        "-o",
        s(&b),
        "--points",
        "0,0,0.3",
        "--wall-points",
        "16",
        "--wall-size",
        "0.6",
        "--bins",
        "256",
        "--bin-width",
        "0.004",
        "-q",
    ]);
    assert_ok(&o);
    assert_ok(&reconstruct(&a, &["-o", s(&t.path("v.npy"))]));
    fs::copy(&b, &a).unwrap();
    let o = reconstruct(&a, &["-o", s(&t.path("v2.npy"))]);
    assert_bad_input(&o, &["a.json", "describes a different NPY file", "a.npy"]);
    assert!(!t.path("v2.npy").exists());
    // A hand-written sidecar without the checksum is still read.
    let mut side: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(b.with_extension("json")).unwrap()).unwrap();
    assert!(side["npy"]["fnv1a64"].is_string(), "{side}");
    side.as_object_mut().unwrap().remove("npy");
    fs::write(a.with_extension("json"), side.to_string()).unwrap();
    assert_ok(&reconstruct(&a, &["-o", s(&t.path("v3.npy"))]));
}

/// Finite inputs whose results leave the float range are refused, naming the stage — never
/// written as inf or NaN: a 1e200 signal's WDF (~1e400), counts of 1e30 (intensity ~1e61 in the
/// f32 volume).
#[test]
fn results_beyond_the_float_range_are_refused_not_written() {
    let t = TempDir::new("range");
    let sig = t.path("big.npy");
    let n = 256;
    let a = ndarray::Array1::from_shape_fn(n, |i| {
        let x = (i as f64 - n as f64 / 2.0) / 20.0;
        num_complex::Complex64::new(1e200 * (-x * x).exp(), 0.0)
    });
    write_c128(&sig, &a.into_dyn());
    let w = t.path("w.npy");
    let o = nlos(&["wdf", s(&sig), "--dx", "1e-6", "-o", s(&w)]);
    assert_bad_input(
        &o,
        &["WDF (Wigner stage)", "non-finite", "nothing was written"],
    );
    assert!(!w.exists());
    let cap = t.path("c.npy");
    let o = nlos(&[
        "simulate",
        "-o",
        s(&cap),
        "--wall-points",
        "16",
        "--bins",
        "256",
        "--points",
        "0,0,0.4,1e30",
        "-q",
    ]);
    assert_ok(&o);
    let vol = t.path("v.npy");
    let o = reconstruct(&cap, &["-o", s(&vol)]);
    assert_bad_input(
        &o,
        &["above the f32 range", "scale the capture's counts down"],
    );
    assert!(!vol.exists());
    assert!(temporaries(&t.0).is_empty());
}
