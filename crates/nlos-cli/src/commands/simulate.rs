//! `nlos simulate`: a time-resolved capture of a built-in or user scene (paper Eq. 11), written
//! as NPY + JSON sidecar, MAT or HDF5.
//!
//! Checks its flags before computing, estimates memory before large allocations (refusing above
//! `--max-memory`, default 75 % of the RAM in `/proc/meminfo`), and writes nothing when it fails.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use nlos_cli::io::capture::{self as capture_io, CaptureFile, CaptureFormat, TimeSource};
use nlos_core::analysis::targets::LetterTarget;
use nlos_core::transient::capture::{
    Acquisition, C_M_PER_S, Jitter, PhotonNoise, SimOptions, SimScene, simulate,
};
use nlos_core::transient::reconstruct::global_threads;
use nlos_core::{Grid1, Grid2};
use serde::Serialize;

use crate::args::{SceneArg, SimulateArgs, UnitArg};
use crate::commands::transient::{
    apply_threads, letters_scene, memory_limit, num, parse_points, parse_xyz, progress_bar,
};
use crate::report::{check_output, human_bytes, write_json};
use crate::term;

/// The `--json` report of `nlos simulate`.
#[derive(Debug, Serialize)]
struct SimulateReport {
    command: &'static str,
    version: &'static str,
    output: String,
    /// The JSON sidecar of an NPY capture; `null` for HDF5.
    sidecar: Option<String>,
    scene: String,
    scatterers: usize,
    acquisition: &'static str,
    laser_m: Option<[f64; 3]>,
    /// `[ny, nx, nt]`.
    shape: [usize; 3],
    wall_spacing_m: f64,
    wall_size_m: f64,
    t0_m: f64,
    bin_m: f64,
    bin_s: f64,
    falloff: bool,
    jitter_sigma_m: f64,
    photons: Option<f64>,
    background_per_bin: f64,
    seed: Option<u64>,
    total_counts: f64,
    memory_estimate_bytes: u64,
    memory_limit_bytes: u64,
    wall_time_s: f64,
    /// Always `null`: see `predicted_error_unavailable`.
    predicted_error: Option<f64>,
    predicted_error_unavailable: &'static str,
    warnings: Vec<String>,
}

/// Why `nlos simulate` predicts no error.
const SIMULATE_UNPREDICTED: &str = "the simulation is the forward model itself (each scatterer's \
     path lengths to the wall points, binned in time, with the falloff, jitter and noise asked \
     for), not an approximation of another computation: there is no reference to be off from";

/// Memory estimate (bytes) of `nlos simulate` on an `n × n` wall with `bins` bins and a jitter
/// σ of `jitter_bins` bins: f32 counts plus their encoded file bytes (8 per sample), the f64
/// jitter kernel (`2·⌈4σ⌉ + 1` values) and two f64 histograms per worker thread. `None` when it
/// overflows `u64`.
pub fn simulate_bytes(n: usize, bins: usize, jitter_bins: f64) -> Option<u64> {
    let samples = (n as u64).checked_mul(n as u64)?.checked_mul(bins as u64)?;
    let counts = samples.checked_mul(8)?;
    let half = (4.0 * jitter_bins).ceil();
    if !(half.is_finite() && half < 1e18) {
        return None;
    }
    let kernel = (half as u64)
        .checked_mul(2)?
        .checked_add(1)?
        .checked_mul(8)?;
    let threads = global_threads().max(1) as u64;
    let hists = threads.checked_mul(bins as u64)?.checked_mul(16)?;
    counts.checked_add(kernel)?.checked_add(hists)
}

/// Runs `nlos simulate`: check every flag and output, estimate memory, simulate, write.
pub fn run_simulate(args: &SimulateArgs) -> Result<()> {
    let t_all = Instant::now();
    apply_threads(args.threads)?;
    let scene_kind = check_flags(args)?;
    let format = output_format(&args.output)?;
    let sidecar = capture_io::sidecar_path(&args.output);
    check_outputs(args, format, &sidecar)?;
    let acquisition = match &args.laser {
        Some(l) => Acquisition::NonConfocal {
            laser: parse_xyz("--laser", l)?,
        },
        None => Acquisition::Confocal,
    };
    let n = args.wall_points;
    let spacing = args.wall_size / (n - 1) as f64;
    let wall = Grid2::square(n, spacing).context("invalid --wall-size / --wall-points")?;
    let (estimate, limit) = check_memory(args)?;
    let (scene, scene_name) = build_scene(scene_kind, args, &wall)?;
    let (scatterers, shortest_path_m) = scatterers_and_shortest_path(&scene, &wall, acquisition)?;
    let options = sim_options(args);
    let pb = progress_bar(None, args.quiet, "simulating");
    let t = Instant::now();
    let sim = simulate(&scene, &wall, acquisition, &options);
    pb.finish_and_clear();
    let transient = sim.context("cannot simulate the capture")?;
    let sim_s = t.elapsed().as_secs_f64();
    let total = transient.total();
    let warnings: Vec<String> = (total == 0.0)
        .then(|| zero_capture_warning(&options, shortest_path_m))
        .into_iter()
        .collect();
    if !args.quiet {
        for w in &warnings {
            term::warn(w);
        }
    }
    let capture = CaptureFile {
        t0_m: transient.t0_m(),
        bin_m: transient.bin_m(),
        wall: *transient.grid(),
        time_source: TimeSource::File,
        acquisition,
        format: CaptureFormat::NpyJson,
        notes: vec![capture_note(args, &scene_name, acquisition, &options)],
        data: transient.into_data(),
    };
    capture_io::write_capture(&args.output, &capture, format)?;
    let report = SimulateReport {
        command: "simulate",
        version: env!("CARGO_PKG_VERSION"),
        output: args.output.display().to_string(),
        sidecar: (format == CaptureFormat::NpyJson).then(|| sidecar.display().to_string()),
        scene: scene_name.clone(),
        scatterers,
        acquisition: acquisition.name(),
        laser_m: match acquisition {
            Acquisition::NonConfocal { laser } => Some(laser),
            Acquisition::Confocal => None,
        },
        shape: [n, n, args.bins],
        wall_spacing_m: spacing,
        wall_size_m: args.wall_size,
        t0_m: capture.t0_m,
        bin_m: capture.bin_m,
        bin_s: capture.bin_m / C_M_PER_S,
        falloff: !args.no_falloff,
        jitter_sigma_m: options.jitter.sigma_m().unwrap_or(0.0),
        photons: args.photons,
        background_per_bin: args.background,
        seed: args.photons.map(|_| args.seed),
        total_counts: total,
        memory_estimate_bytes: estimate,
        memory_limit_bytes: limit,
        wall_time_s: t_all.elapsed().as_secs_f64(),
        predicted_error: None,
        predicted_error_unavailable: SIMULATE_UNPREDICTED,
        warnings,
    };
    if let Some(j) = &args.json {
        write_json(j, &report)?;
    }
    if !args.quiet {
        term::err(&format!(
            "{}: {scene_name}, {} scatterer(s), {}, {n} x {n} wall points over {} m, {} bins of \
             {:.4e} m; total counts {:.4e}; simulated in {:.3} s",
            args.output.display(),
            scatterers,
            acquisition.name(),
            args.wall_size,
            args.bins,
            capture.bin_m,
            total,
            sim_s
        ));
    }
    Ok(())
}

/// Checks every numeric flag (ranges in the messages) and resolves the scene kind.
fn check_flags(args: &SimulateArgs) -> Result<SceneArg> {
    let scene_kind = match (args.scene, &args.points) {
        (Some(SceneArg::Letters), Some(_)) => {
            bail!("--points conflicts with --scene letters (use --scene points)")
        }
        (Some(SceneArg::Points), None) => bail!("--scene points needs --points X,Y,Z[,A];..."),
        (Some(k), _) => k,
        (None, Some(_)) => SceneArg::Points,
        (None, None) => SceneArg::Letters,
    };
    if !(args.wall_size.is_finite() && args.wall_size > 0.0) {
        bail!("invalid --wall-size {}: must be > 0 (m)", args.wall_size);
    }
    if args.wall_points < 2 {
        bail!(
            "invalid --wall-points {}: must be >= 2 (the spacing is size/(points - 1))",
            args.wall_points
        );
    }
    let unit = args.unit.name();
    if !(args.bin_width.is_finite() && args.bin_width > 0.0) {
        bail!(
            "invalid --bin-width {}: must be > 0 ({unit})",
            args.bin_width
        );
    }
    if !args.t0.is_finite() {
        bail!("invalid --t0 {}: must be finite ({unit})", args.t0);
    }
    // σ beyond the whole time window only smears every count over it (and its sampled kernel,
    // 8·σ/bin + 1 values, would not fit in memory for absurd values).
    let window = args.bin_width * args.bins as f64;
    if !(args.jitter.is_finite() && args.jitter >= 0.0 && args.jitter <= window) {
        bail!(
            "invalid --jitter {}: must be in [0, {window}] ({unit}): at most the time window \
             --bins x --bin-width",
            num(args.jitter)
        );
    }
    if let Some(p) = args.photons
        && !(p.is_finite() && p > 0.0)
    {
        bail!("invalid --photons {p}: must be > 0 (expected signal photons)");
    }
    if !(args.background.is_finite() && args.background >= 0.0) {
        bail!(
            "invalid --background {}: must be >= 0 (counts per bin and wall point)",
            args.background
        );
    }
    Ok(scene_kind)
}

/// `.h5` / `.hdf5`: a tal HDF5 file (feature hdf5); anything else: NPY + JSON sidecar.
pub(crate) fn output_format(output: &Path) -> Result<CaptureFormat> {
    let ext = output
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if !matches!(ext.as_str(), "h5" | "hdf5") {
        return Ok(CaptureFormat::NpyJson);
    }
    if !cfg!(feature = "hdf5") {
        bail!(
            "{}: writing HDF5 needs nlos built with `--features hdf5` (and the system \
             libhdf5, e.g. `apt-get install libhdf5-dev`); or write NPY (.npy, with its \
             .json sidecar)",
            output.display()
        );
    }
    Ok(CaptureFormat::TalHdf5)
}

/// Every output path checked before any work (`--output`, its sidecar, `--json`).
fn check_outputs(args: &SimulateArgs, format: CaptureFormat, sidecar: &Path) -> Result<()> {
    if args.output == Path::new("-") {
        bail!("--output -: the capture needs a file path");
    }
    check_output("--output", &args.output)?;
    if format == CaptureFormat::NpyJson {
        check_output("--output's JSON sidecar", sidecar)?;
    }
    if let Some(j) = &args.json {
        check_output("--json", j)?;
    }
    Ok(())
}

/// The memory estimate of the simulation against `--max-memory`: `(estimate, limit)` bytes.
fn check_memory(args: &SimulateArgs) -> Result<(u64, u64)> {
    let n = args.wall_points;
    let (limit, limit_source) = memory_limit(args.max_memory.as_deref())?;
    let estimate = simulate_bytes(n, args.bins, args.jitter / args.bin_width);
    match estimate {
        Some(e) if e <= limit => Ok((e, limit)),
        _ => bail!(
            "the simulated capture needs about {} ({n} x {n} x {} bins: f32 counts and their \
             file bytes, the jitter kernel and per-thread histograms), above the memory limit of \
             {} ({limit_source}); use fewer points or bins, or raise --max-memory",
            estimate.map_or("more than 2^64 bytes".into(), human_bytes),
            args.bins,
            human_bytes(limit)
        ),
    }
}

/// The scene and its description for the report.
fn build_scene(kind: SceneArg, args: &SimulateArgs, wall: &Grid2) -> Result<(SimScene, String)> {
    Ok(match kind {
        SceneArg::Letters => {
            let target = LetterTarget {
                text: args.text.clone(),
                width_m: args.letters_width,
                height_m: args.letters_height,
                center_x_m: 0.0,
                center_y_m: 0.0,
            };
            (
                letters_scene(&target, wall, args.depth)?,
                format!(
                    "letters {:?}, {} x {} m box at z = {} m",
                    args.text, args.letters_width, args.letters_height, args.depth
                ),
            )
        }
        SceneArg::Points => {
            let pts = parse_points(args.points.as_deref().unwrap_or(""))?;
            let name = format!("{} point scatterer(s)", pts.len());
            (
                SimScene {
                    points: pts,
                    planes: vec![],
                },
                name,
            )
        }
    })
}

/// The number of scatterers and the shortest optical path from the wall of any of them (via its
/// nearest wall point), to say why a capture came out all zeros.
fn scatterers_and_shortest_path(
    scene: &SimScene,
    wall: &Grid2,
    acquisition: Acquisition,
) -> Result<(usize, f64)> {
    let scat = scene.scatterers().context("invalid scene")?;
    let span = |g: &Grid1| (g.start(), g.coord(g.len() - 1));
    let ((x0, x1), (y0, y1)) = (span(&wall.x), span(&wall.y));
    let d = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let shortest = scat
        .iter()
        .map(|sc| {
            let [x, y, z] = sc.position;
            let near = [x.clamp(x0, x1), y.clamp(y0, y1), 0.0];
            match acquisition {
                Acquisition::Confocal => 2.0 * d(sc.position, near),
                Acquisition::NonConfocal { laser } => d(sc.position, laser) + z.abs(),
            }
        })
        .fold(f64::INFINITY, f64::min);
    Ok((scat.len(), shortest))
}

/// The simulator's options from the flags (times in metres of optical path).
fn sim_options(args: &SimulateArgs) -> SimOptions {
    let jitter = if args.jitter == 0.0 {
        Jitter::None
    } else {
        match args.unit {
            UnitArg::M => Jitter::PathM(args.jitter),
            UnitArg::S => Jitter::Seconds(args.jitter),
        }
    };
    SimOptions::new(args.bins, args.unit.metres(args.bin_width))
        .with_t0_m(args.unit.metres(args.t0))
        .with_falloff(!args.no_falloff)
        .with_jitter(jitter)
        .with_noise(args.photons.map(|photons| PhotonNoise {
            photons,
            background_per_bin: args.background,
            seed: args.seed,
        }))
}

/// Why a simulated capture is all zeros, and what to change.
fn zero_capture_warning(options: &SimOptions, shortest_path_m: f64) -> String {
    let t0 = options.t0_m;
    let t_end = t0 + options.nt as f64 * options.bin_m;
    format!(
        "the simulated capture is all zeros: the time window covers optical paths {t0} .. \
         {t_end} m, and the scene's shortest path is about {shortest_path_m:.4} m{}; raise \
         --bins or --bin-width (or move --t0) so that the window reaches the scene",
        if shortest_path_m > t_end {
            ", beyond its end"
        } else {
            ""
        }
    )
}

/// The capture's provenance note (written into its metadata).
fn capture_note(
    args: &SimulateArgs,
    scene_name: &str,
    acquisition: Acquisition,
    options: &SimOptions,
) -> String {
    format!(
        "simulated by nlos {} ({scene_name}; {}; falloff {}; jitter σ {} m; {})",
        env!("CARGO_PKG_VERSION"),
        acquisition.name(),
        if args.no_falloff { "off" } else { "on" },
        options.jitter.sigma_m().unwrap_or(0.0),
        match options.noise {
            Some(nz) => format!(
                "Poisson noise, {} signal photons, background {} per bin, seed {}",
                nz.photons, nz.background_per_bin, nz.seed
            ),
            None => "noiseless expected counts".into(),
        }
    )
}

// ---------------------------------------------------------------------------------------------
// nlos reconstruct
