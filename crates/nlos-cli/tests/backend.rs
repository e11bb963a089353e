//! `--backend` where no GPU adapter exists (the Vulkan loader pointed at no driver, so this runs
//! on any Linux machine, GPU or not): `gpu` is a clear error (exit 2), never a silent CPU run;
//! `auto` runs on the CPU and says why.

mod common;

use std::path::Path;
use std::process::Command;

use common::{TempDir, json, s, stderr, write_c128};
use ndarray::Array2;
use nlos_core::Complex64;

fn nlos_without_adapter(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_nlos"))
        .args(args)
        .env("VK_ICD_FILENAMES", "/nonexistent/nlos-no-driver.json")
        .env("VK_DRIVER_FILES", "/nonexistent/nlos-no-driver.json")
        .output()
        .expect("cannot start the nlos binary")
}

/// `base` (a command writing `out` and the JSON report `js`) with `--backend gpu` fails (exit
/// 2, nothing written), and as given (`auto`) runs on the CPU, saying there is no adapter.
fn gpu_fails_and_auto_falls_back(base: &[&str], out: &Path, js: &Path) {
    let mut gpu = base.to_vec();
    gpu.extend(["--backend", "gpu"]);
    let o = nlos_without_adapter(&gpu);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no GPU adapter"), "{}", stderr(&o));
    assert!(!out.exists() && !js.exists());
    let o = nlos_without_adapter(base);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(js);
    assert_eq!(v["backend"]["used"].as_str(), Some("cpu"));
    assert_eq!(v["backend"]["requested"].as_str(), Some("auto"));
    let why = v["backend"]["reason"].as_str().unwrap();
    assert!(why.contains("no GPU adapter"), "{why}");
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "hides the adapters through the Vulkan loader's environment (Linux)"
)]
fn without_an_adapter_gpu_fails_and_auto_falls_back() {
    let t = TempDir::new("no-adapter");
    let inp = t.path("in.npy");
    write_c128(
        &inp,
        &Array2::from_elem((8, 8), Complex64::new(1.0, 0.0)).into_dyn(),
    );
    let (out, js) = (t.path("o.npy"), t.path("o.json"));
    let base = [
        "propagate",
        s(&inp),
        "-o",
        s(&out),
        "--json",
        s(&js),
        "--dx",
        "0.01",
        "--wavelength",
        "0.04",
        "--z",
        "0.5",
        "--precision",
        "f32",
    ];
    gpu_fails_and_auto_falls_back(&base, &out, &js);
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "hides the adapters through the Vulkan loader's environment (Linux)"
)]
fn info_lists_no_adapter_without_a_driver() {
    let o = nlos_without_adapter(&["info", "--adapters"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("no GPU adapter found"), "{out}");
    assert!(!out.contains("adapter: "), "{out}");
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "hides the adapters through the Vulkan loader's environment (Linux)"
)]
fn reconstruct_without_an_adapter_gpu_fails_and_auto_falls_back() {
    let t = TempDir::new("no-adapter-recon");
    let file =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/lct_data_diffuse_s.mat");
    let (out, js) = (t.path("o.npy"), t.path("o.json"));
    let base = [
        "reconstruct",
        s(&file),
        "-o",
        s(&out),
        "--json",
        s(&js),
        "--wavelength",
        "0.08",
        "--depths",
        "0.45:0.5:0.05",
        "--trim-bins",
        "600",
        "-q",
    ];
    gpu_fails_and_auto_falls_back(&base, &out, &js);
}
