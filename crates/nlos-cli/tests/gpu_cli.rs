//! `nlos propagate` and `nlos reconstruct` with `--backend gpu|auto` end to end on the GPU: the
//! binary's output against its CPU output (propagation: the CPU in f64; reconstruction: the CPU
//! path, f32, on the real capture and a simulated one), and the backend its JSON report names. Its own harness (`harness = false`,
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

/// The GPU's volume against the CPU's (relative L2 of the intensity), as the library's tests.
const GPU_VS_CPU_VOLUME_REL_L2: f64 = 1e-4;

const TESTS: [(&str, nlos_gpu::harness::Test); 8] = [
    ("info_lists_the_adapter", info_lists_the_adapter),
    (
        "propagate_on_the_gpu_gives_the_cpu_answer",
        propagate_on_the_gpu_gives_the_cpu_answer,
    ),
    (
        "auto_picks_a_hardware_gpu_for_f32_and_says_why",
        auto_picks_a_hardware_gpu_for_f32_and_says_why,
    ),
    ("gpu_refuses_an_f64_plan", gpu_refuses_an_f64_plan),
    (
        "precision_auto_takes_f32_for_a_gpu_only",
        precision_auto_takes_f32_for_a_gpu_only,
    ),
    (
        "reconstruct_the_real_capture_on_the_gpu",
        reconstruct_the_real_capture_on_the_gpu,
    ),
    (
        "reconstruct_a_simulated_capture_on_the_gpu",
        reconstruct_a_simulated_capture_on_the_gpu,
    ),
    (
        "reconstruct_gpu_refuses_the_cpu_only_methods",
        reconstruct_gpu_refuses_the_cpu_only_methods,
    ),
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

/// `auto` takes a hardware adapter, never a software one (lavapipe is slower than the CPU).
fn auto_picks_a_hardware_gpu_for_f32_and_says_why(gpu: &Gpu) {
    let t = TempDir::new("gpu-auto");
    let inp = input(&t, 64, 64);
    let js = t.path("a.json");
    propagate(&inp, &t.path("a.npy"), &js, &["--precision", "f32"]);
    let v = json(&js);
    assert_eq!(v["backend"]["requested"].as_str(), Some("auto"));
    check_auto(gpu, &v["backend"]);
    // The default f64 plan stays on the CPU, and the report says why.
    propagate(&inp, &t.path("b.npy"), &js, &[]);
    let v = json(&js);
    assert_eq!(v["backend"]["used"].as_str(), Some("cpu"));
    assert!(v["backend"]["adapter"].is_null());
    let why = v["backend"]["reason"].as_str().unwrap();
    assert!(why.contains("f32"), "{why}");
}

/// `--precision auto`: f32 where the run goes to a GPU (`--backend gpu`, or `auto` with a
/// hardware adapter) and it meets the tolerance; f64 on the CPU, and the report says why.
fn precision_auto_takes_f32_for_a_gpu_only(gpu: &Gpu) {
    let t = TempDir::new("gpu-precision");
    let inp = input(&t, 64, 64);
    let js = t.path("p.json");
    let run = |extra: &[&str]| {
        let mut a = vec!["--precision", "auto"];
        a.extend_from_slice(extra);
        propagate(&inp, &t.path("o.npy"), &js, &a);
        json(&js)
    };
    let v = run(&["--backend", "gpu"]);
    assert_eq!(v["precision"], "f32", "{v}");
    assert_eq!(v["backend"]["used"], "gpu", "{v}");
    assert!(v["precision_reason"].as_str().unwrap().contains("GPU"));
    let v = run(&["--backend", "cpu"]);
    assert_eq!(v["precision"], "f64", "{v}");
    assert!(v["precision_reason"].as_str().unwrap().contains("CPU"));
    let v = run(&[]);
    let hardware = gpu.adapter().device_type != "cpu";
    assert_eq!(v["precision"], if hardware { "f32" } else { "f64" }, "{v}");
    assert_eq!(
        v["backend"]["used"],
        if hardware { "gpu" } else { "cpu" },
        "{v}"
    );
    if !hardware {
        let why = v["precision_reason"].as_str().unwrap();
        assert!(
            why.contains("software") && why.contains(&gpu.adapter().name),
            "{why}"
        );
    }
    // Above what f32 can meet, auto stays in f64 (on the CPU) even with a hardware GPU.
    let v = run(&["--tolerance", "1e-12"]);
    assert_eq!(v["precision"], "f64", "{v}");
    assert!(
        v["precision_reason"].as_str().unwrap().contains("above")
            || v["precision_reason"].as_str().unwrap().contains("CPU"),
        "{v}"
    );
}

/// What `auto` must have chosen on `gpu`: the GPU if it is hardware, else the CPU, saying so.
fn check_auto(gpu: &Gpu, backend: &serde_json::Value) {
    if gpu.adapter().device_type == "cpu" {
        assert_eq!(backend["used"].as_str(), Some("cpu"), "{backend}");
        let why = backend["reason"].as_str().unwrap();
        assert!(
            why.contains("software") && why.contains(&gpu.adapter().name),
            "{why}"
        );
    } else {
        assert_eq!(backend["used"].as_str(), Some("gpu"), "{backend}");
    }
}

/// A float64 NPY volume, flat, with its shape.
fn volume(path: &std::path::Path) -> (Vec<f64>, Vec<usize>) {
    let (a, _) = npy::read_complex(path).unwrap();
    (a.iter().map(|c| c.re).collect(), a.shape().to_vec())
}

fn argmax(v: &[f64]) -> usize {
    (0..v.len()).fold(0, |b, i| if v[i] > v[b] { i } else { b })
}

/// `nlos reconstruct FILE ARGS` on the CPU and on the GPU: the volumes agree (relative L2,
/// peak voxel); the GPU report names the adapter.
fn reconstruct_both(gpu: &Gpu, t: &TempDir, file: &std::path::Path, args: &[&str]) {
    let run = |backend: &str| {
        let (vol, js) = (
            t.path(&format!("{backend}.npy")),
            t.path(&format!("{backend}.json")),
        );
        let mut a = vec![
            "reconstruct",
            s(file),
            "-o",
            s(&vol),
            "--json",
            s(&js),
            "-q",
        ];
        a.extend(args);
        a.extend(["--backend", backend]);
        assert_ok(&nlos(&a));
        (volume(&vol), json(&js))
    };
    let ((c, cshape), cj) = run("cpu");
    let ((g, gshape), gj) = run("gpu");
    assert_eq!(cshape, gshape);
    let err = rel_l2(g.iter(), c.iter());
    eprintln!(
        "nlos reconstruct {args:?} --backend gpu vs cpu: rel L2 {err:.2e} (bound \
         {GPU_VS_CPU_VOLUME_REL_L2:e}), GPU {:.3} s, CPU {:.3} s",
        gj["wall_time_s"].as_f64().unwrap(),
        cj["wall_time_s"].as_f64().unwrap()
    );
    assert!(err <= GPU_VS_CPU_VOLUME_REL_L2, "{err:e}");
    assert_eq!(argmax(&g), argmax(&c), "peak voxel");
    assert_eq!(gj["peak_index"], cj["peak_index"]);
    let b = &gj["backend"];
    assert_eq!(b["used"].as_str(), Some("gpu"));
    assert_eq!(
        b["adapter"]["name"].as_str(),
        Some(gpu.adapter().name.as_str())
    );
    assert_eq!(cj["backend"]["used"].as_str(), Some("cpu"));
}

/// The real LCT capture (data/README.md), the flags of the CPU's real-capture test.
fn reconstruct_the_real_capture_on_the_gpu(gpu: &Gpu) {
    let t = TempDir::new("gpu-lct");
    let file =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/lct_data_diffuse_s.mat");
    let args = [
        "--wavelength",
        "0.08",
        "--cycles",
        "4",
        "--depths",
        "0.3:0.8:0.01",
        "--trim-bins",
        "600",
    ];
    reconstruct_both(gpu, &t, &file, &args);
    // auto: the GPU only if it is hardware.
    let (js, vol) = (t.path("auto.json"), t.path("auto.npy"));
    let mut a = vec![
        "reconstruct",
        s(&file),
        "-o",
        s(&vol),
        "--json",
        s(&js),
        "-q",
    ];
    a.extend(args);
    assert_ok(&nlos(&a));
    check_auto(gpu, &json(&js)["backend"]);
}

/// A simulated two-point capture, the complex field kept.
fn reconstruct_a_simulated_capture_on_the_gpu(gpu: &Gpu) {
    let t = TempDir::new("gpu-sim");
    let cap = t.path("cap.npy");
    assert_ok(&nlos(&[
        "simulate",
        "-o",
        s(&cap),
        "--points",
        "0.05,-0.1,0.45;-0.12,0.08,0.6",
        "--wall-points",
        "32",
        "--wall-size",
        "0.64",
        "--bins",
        "512",
        "--bin-width",
        "0.005",
        "--unit",
        "m",
        "--quiet",
    ]));
    let field = t.path("field.npy");
    // The volumes' agreement is reconstruct_both's; here the kept field is also non-zero.
    reconstruct_both(
        gpu,
        &t,
        &cap,
        &[
            "--wavelength",
            "0.06",
            "--depths",
            "0.3:0.7:0.01",
            "--complex",
            s(&field),
        ],
    );
    let (f, _) = npy::read_complex(&field).unwrap();
    assert!(f.iter().any(|c| c.norm() > 0.0));
}

fn reconstruct_gpu_refuses_the_cpu_only_methods(_gpu: &Gpu) {
    let t = TempDir::new("gpu-exact");
    let file =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/lct_data_diffuse_s.mat");
    let out = t.path("o.npy");
    let o = nlos(&[
        "reconstruct",
        s(&file),
        "-o",
        s(&out),
        "--wavelength",
        "0.08",
        "--depths",
        "0.4:0.5:0.05",
        "--trim-bins",
        "600",
        "--method",
        "exact",
        "--backend",
        "gpu",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("CPU only"), "{}", stderr(&o));
    assert!(!out.exists());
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
