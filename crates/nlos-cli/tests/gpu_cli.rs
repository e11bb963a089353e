//! `nlos propagate --backend gpu|auto` end to end on the GPU: the binary's output against its
//! CPU f64 output, and the backend its JSON report names. Its own harness (`harness = false`,
//! `nlos_gpu::harness`): without an adapter these are reported as ignored ("skipped: no
//! adapter"), never as passed; `NLOS_GPU_REQUIRED=1` makes them fail instead.

mod common;

use std::process::ExitCode;

use common::{TempDir, assert_ok, json, nlos, npy, s, stderr, write_c128};
use ndarray::Array2;
use nlos_core::Complex64;
use nlos_core::math::rng::SplitMix64;
use nlos_core::metrics::rel_l2;
use nlos_gpu::Gpu;

/// The GPU's f32 result against the CPU's f64 result (relative L2), as the library's GPU tests.
const GPU_VS_CPU_F64_REL_L2: f64 = 1e-5;

const TESTS: [(&str, nlos_gpu::harness::Test); 4] = [
    ("info_lists_the_adapter", info_lists_the_adapter),
    (
        "propagate_on_the_gpu_gives_the_cpu_answer",
        propagate_on_the_gpu_gives_the_cpu_answer,
    ),
    (
        "auto_picks_the_gpu_for_f32_and_says_why",
        auto_picks_the_gpu_for_f32_and_says_why,
    ),
    ("gpu_refuses_an_f64_plan", gpu_refuses_an_f64_plan),
];

fn main() -> ExitCode {
    nlos_gpu::harness::run(&TESTS)
}

const PROBLEM: [&str; 8] = [
    "--dx",
    "0.01",
    "--wavelength",
    "0.04",
    "--z",
    "0.5",
    "--method",
    "fft",
];

fn input(t: &TempDir, ny: usize, nx: usize) -> std::path::PathBuf {
    let mut rng = SplitMix64::new(21);
    let a = Array2::from_shape_fn((ny, nx), |_| {
        Complex64::new(rng.signed_unit(), rng.signed_unit())
    });
    let p = t.path("in.npy");
    write_c128(&p, &a.into_dyn());
    p
}

fn propagate(inp: &std::path::Path, out: &std::path::Path, js: &std::path::Path, extra: &[&str]) {
    let mut args = vec!["propagate", s(inp), "-o", s(out), "--json", s(js), "-q"];
    args.extend(PROBLEM);
    args.extend(extra);
    assert_ok(&nlos(&args));
}

fn propagate_on_the_gpu_gives_the_cpu_answer(gpu: &Gpu) {
    let t = TempDir::new("gpu-propagate");
    let inp = input(&t, 100, 257);
    let (cpu, gpu_out, js) = (t.path("cpu.npy"), t.path("gpu.npy"), t.path("gpu.json"));
    propagate(&inp, &cpu, &t.path("cpu.json"), &["--backend", "cpu"]);
    propagate(
        &inp,
        &gpu_out,
        &js,
        &["--backend", "gpu", "--precision", "f32"],
    );
    let (a, _) = npy::read_complex(&gpu_out).unwrap();
    let (b, _) = npy::read_complex(&cpu).unwrap();
    assert_eq!(a.shape(), b.shape());
    let err = rel_l2(a.iter(), b.iter());
    eprintln!("nlos propagate --backend gpu (f32) vs cpu (f64): rel L2 {err:.2e}");
    assert!(err <= GPU_VS_CPU_F64_REL_L2, "{err:e}");
    let v = json(&js);
    let b = &v["backend"];
    assert_eq!(b["used"].as_str(), Some("gpu"));
    assert_eq!(b["requested"].as_str(), Some("gpu"));
    assert_eq!(
        b["adapter"]["name"].as_str(),
        Some(gpu.adapter().name.as_str())
    );
    assert!(!b["adapter"]["driver"].as_str().unwrap().is_empty());
    assert_eq!(v["precision"].as_str(), Some("f32"));
}

fn auto_picks_the_gpu_for_f32_and_says_why(_gpu: &Gpu) {
    let t = TempDir::new("gpu-auto");
    let inp = input(&t, 64, 64);
    let js = t.path("a.json");
    propagate(&inp, &t.path("a.npy"), &js, &["--precision", "f32"]);
    let v = json(&js);
    assert_eq!(v["backend"]["requested"].as_str(), Some("auto"));
    assert_eq!(v["backend"]["used"].as_str(), Some("gpu"));
    // The default f64 plan stays on the CPU, and the report says why.
    propagate(&inp, &t.path("b.npy"), &js, &[]);
    let v = json(&js);
    assert_eq!(v["backend"]["used"].as_str(), Some("cpu"));
    assert!(v["backend"]["adapter"].is_null());
    let why = v["backend"]["reason"].as_str().unwrap();
    assert!(why.contains("f32"), "{why}");
}

fn gpu_refuses_an_f64_plan(_gpu: &Gpu) {
    let t = TempDir::new("gpu-f64");
    let inp = input(&t, 8, 8);
    let out = t.path("o.npy");
    let mut args = vec!["propagate", s(&inp), "-o", s(&out), "--backend", "gpu"];
    args.extend(PROBLEM);
    let o = nlos(&args);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--precision f32"), "{}", stderr(&o));
    assert!(!out.exists());
}

fn info_lists_the_adapter(gpu: &Gpu) {
    let o = nlos(&["info", "--adapters"]);
    assert_ok(&o);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains(&format!("adapter: {}", gpu.adapter().name)),
        "{out}"
    );
}
