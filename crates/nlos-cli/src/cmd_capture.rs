//! `nlos simulate`, `nlos reconstruct`, `nlos info`: time-resolved captures in and out, and
//! their phasor-field reconstruction (paper Eqs. 11–14, docs/equations.md §5).
//!
//! Every command checks its flags before reading anything, estimates memory before large
//! allocations (refusing above `--max-memory`, default 75 % of the RAM in `/proc/meminfo`), and
//! writes nothing when it fails: output directories are checked up front and every file is
//! replaced atomically.
//!
//! ## LCT / f-k captures
//! Their first ~600 bins hold the direct bounce off the wall (93.7 % of the counts of
//! `lct_data_diffuse_s.mat`), which would swamp the hidden scene: reconstruct them with
//! `--trim-bins 600`, as LCT's reference code does (`z_trim = 600`). Their bin width is not in
//! the file: the reader uses LCT's 4 ps unless `--bin-width V --unit s|m` says otherwise.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use ndarray::{Array2, Array3, Axis, s};
use nlos_cli::capture_io::{
    self, CaptureFile, CaptureFormat, CaptureMeta, ReadOptions, TimeSource, TimeUnit, TimeValue,
};
use nlos_cli::exr_out;
use nlos_core::analysis::targets::LetterTarget;
use nlos_core::transient::capture::{
    Acquisition, AlbedoPlane, C_M_PER_S, Jitter, PhotonNoise, Scatterer, SimOptions, SimScene,
    simulate,
};
use nlos_core::transient::phasor::{DEFAULT_SPECTRUM_THRESHOLD, Pulse};
use nlos_core::transient::reconstruct::{
    DEFAULT_MEMORY_LIMIT, Depths, ReconMethod, ReconOptions, Reconstruction, ReconstructionPlan,
    global_threads, reconstruct, set_global_threads,
};
use nlos_core::{Complex64, Grid1, Grid2};
use serde::Serialize;

use crate::engine::{npy_error, shape_repr};
use crate::figures::{MapStyle, plane_map};
use crate::npy;
use crate::report::{PlanSummary, check_output, finite, human_bytes, write_json};
use crate::term;

/// Default `--max-memory`: this percentage of the total RAM (`MemTotal` of `/proc/meminfo`).
pub const DEFAULT_MEMORY_PERCENT: f64 = 75.0;

/// A flag value for messages: plain for ordinary magnitudes, exponent notation otherwise
/// (1e300 is not printed with 300 digits).
fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Largest `--max-memory` (bytes) where `/proc/meminfo` cannot be read (1 TiB).
pub const MAX_MEMORY_NO_MEMINFO: u64 = 1 << 40;

/// Depths `nlos info` assumes for its memory estimate without `--depths`.
pub const INFO_DEFAULT_DEPTHS: usize = 64;

/// Positive integer sizes.
fn count() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..)
}

/// Unit of a time flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum UnitArg {
    /// Metres of optical path.
    M,
    /// Seconds (converted with c = 299 792 458 m/s).
    S,
}

impl From<UnitArg> for TimeUnit {
    fn from(u: UnitArg) -> Self {
        match u {
            UnitArg::M => TimeUnit::Metres,
            UnitArg::S => TimeUnit::Seconds,
        }
    }
}

impl UnitArg {
    fn name(self) -> &'static str {
        match self {
            UnitArg::M => "m",
            UnitArg::S => "s",
        }
    }

    fn metres(self, v: f64) -> f64 {
        TimeValue {
            value: v,
            unit: self.into(),
        }
        .metres()
    }
}

/// `nlos simulate --scene`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SceneArg {
    /// The built-in planar "NLOS" letters target (albedo 1 on the strokes) at `--depth`.
    Letters,
    /// The point scatterers of `--points`.
    Points,
}

/// `nlos simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Output capture: float32 NPY of shape (ny, nx, nt) plus its JSON sidecar (same path,
    /// extension .json) holding the geometry, both written atomically; or, for a .h5 / .hdf5
    /// path, a tal HDF5 file (needs the hdf5 feature).
    #[arg(short, long, value_name = "CAPTURE.npy")]
    pub output: PathBuf,

    /// Hidden scene [default: letters, or points when --points is given].
    #[arg(long, value_enum)]
    pub scene: Option<SceneArg>,

    /// Point scatterers `x,y,z[,albedo];…` (m; z > 0 in front of the wall; albedo ≥ 0,
    /// default 1).
    #[arg(long, value_name = "X,Y,Z[,A];...", allow_hyphen_values = true)]
    pub points: Option<String>,

    /// Depth of the letters plane (m, > 0).
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.5,
        allow_hyphen_values = true
    )]
    pub depth: f64,

    /// Text of the letters target (letters from N, L, O, S).
    #[arg(long, default_value = "NLOS")]
    pub text: String,

    /// Width of the letters box (m), centred on the axis.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.6,
        allow_hyphen_values = true
    )]
    pub letters_width: f64,

    /// Height of the letters box (m).
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.26,
        allow_hyphen_values = true
    )]
    pub letters_height: f64,

    /// Non-confocal acquisition with one laser spot at `x,y,z` (m, wall frame, z = 0 on the
    /// wall) [default: confocal].
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub laser: Option<String>,

    /// Side of the scanned square on the wall (m), from the first to the last sample (the
    /// spacing is size/(points − 1)), centred on 0.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 1.0,
        allow_hyphen_values = true
    )]
    pub wall_size: f64,

    /// Wall points per side (the scan is points × points).
    #[arg(long, value_name = "N", default_value_t = 64, value_parser = count())]
    pub wall_points: usize,

    /// Number of time bins.
    #[arg(long, value_name = "N", default_value_t = 1024, value_parser = count())]
    pub bins: usize,

    /// Time-bin width, in --unit.
    #[arg(
        long,
        value_name = "V",
        default_value_t = 0.005,
        allow_hyphen_values = true
    )]
    pub bin_width: f64,

    /// Centre of the first bin, in --unit.
    #[arg(
        long,
        value_name = "V",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub t0: f64,

    /// Unit of --bin-width, --t0 and --jitter: m (optical path) or s.
    #[arg(long, value_enum, default_value_t = UnitArg::M)]
    pub unit: UnitArg,

    /// Gaussian timing jitter σ of the detector, in --unit (0: none).
    #[arg(
        long,
        value_name = "V",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub jitter: f64,

    /// Poisson photon noise: expected signal photons of the whole capture [default:
    /// noiseless expected counts].
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub photons: Option<f64>,

    /// Expected ambient counts per time bin and wall point (with --photons).
    #[arg(
        long,
        value_name = "COUNTS",
        default_value_t = 0.0,
        allow_hyphen_values = true,
        requires = "photons"
    )]
    pub background: f64,

    /// Seed of the photon noise (the same seed gives the same capture on any thread count).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// No radiometric falloff (1/r⁴ confocal, 1/(r_l² r_s²) non-confocal).
    #[arg(long)]
    pub no_falloff: bool,

    /// Refuse to allocate more than this: bytes (suffixes K, M, G, KiB, MiB, GiB) or a
    /// percentage of the RAM [default: 75%].
    #[arg(long, value_name = "BYTES|P%")]
    pub max_memory: Option<String>,

    /// Worker threads [default: one per core].
    #[arg(long, value_name = "N", value_parser = count())]
    pub threads: Option<usize>,

    /// Write a JSON report of the run to PATH (atomically; `-` for stdout).
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// Print no summary or progress (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

/// `nlos reconstruct --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ReconMethodArg {
    /// fast for confocal captures, non-confocal for single-laser ones.
    Auto,
    /// Confocal: analytic transfer function at half speed, frequencies summed in the spectral
    /// domain, one inverse FFT per depth.
    Fast,
    /// Confocal: the sampled round-trip kernel e^{j2kr}/r², one FFT convolution per
    /// (frequency, depth) (the slow reference).
    Exact,
    /// One laser spot: per-voxel illumination phase with the one-way sensor kernel.
    NonConfocal,
}

impl From<ReconMethodArg> for ReconMethod {
    fn from(m: ReconMethodArg) -> Self {
        match m {
            ReconMethodArg::Auto => ReconMethod::Auto,
            ReconMethodArg::Fast => ReconMethod::ConfocalFast,
            ReconMethodArg::Exact => ReconMethod::ConfocalExact,
            ReconMethodArg::NonConfocal => ReconMethod::NonConfocal,
        }
    }
}

/// `nlos reconstruct`.
#[derive(Debug, Args)]
pub struct ReconstructArgs {
    /// The capture: LCT / f-k MAT, NPY with its JSON sidecar, or HDF5 (with the hdf5 feature);
    /// recognised by content.
    #[arg(value_name = "FILE")]
    pub input: PathBuf,

    /// Central wavelength λ_c of the virtual phasor pulse (m, > 0; use at least 2–3 wall
    /// spacings).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub wavelength: f64,

    /// Carrier cycles within the pulse envelope's FWHM (> 0, typically 3–6).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 4.0,
        allow_hyphen_values = true
    )]
    pub cycles: f64,

    /// Depths of the volume (m): START:STOP:STEP, STOP included, e.g. 0.3:0.8:0.01.
    #[arg(long, value_name = "START:STOP:STEP", allow_hyphen_values = true)]
    pub depths: String,

    /// Reconstruction method.
    #[arg(long, value_enum, default_value_t = ReconMethodArg::Auto)]
    pub method: ReconMethodArg,

    /// Output intensity volume |U|²: float64 NPY of shape (nz, ny, nx), row i at y_i.
    #[arg(short, long, value_name = "VOL.npy")]
    pub output: PathBuf,

    /// Also write the volume as EXR, one float32 layer per depth named `z=<depth>m`; layers are
    /// flipped vertically so that viewers show +y up.
    #[arg(long, value_name = "VOL.exr")]
    pub exr: Option<PathBuf>,

    /// Also write the maximum-intensity projection over depth as a PNG (+y up).
    #[arg(long, value_name = "MIP.png")]
    pub mip: Option<PathBuf>,

    /// Also write the complex field U as complex128 NPY of shape (nz, ny, nx).
    #[arg(long, value_name = "FIELD.npy")]
    pub complex: Option<PathBuf>,

    /// Write a JSON report of the run to PATH (atomically; `-` for stdout).
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// Zero the first N time bins before reconstructing (the direct bounce: 600 for LCT
    /// captures).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub trim_bins: usize,

    /// Time-bin width for files that lack one (LCT MAT: default 4 ps), in --unit.
    #[arg(long, value_name = "V", allow_hyphen_values = true, requires = "unit")]
    pub bin_width: Option<f64>,

    /// Unit of --bin-width: s or m (optical path).
    #[arg(long, value_enum, requires = "bin_width")]
    pub unit: Option<UnitArg>,

    /// Relative pulse-spectrum threshold for keeping a frequency bin, in (0, 1).
    #[arg(long, value_name = "T", default_value_t = DEFAULT_SPECTRUM_THRESHOLD,
          allow_hyphen_values = true)]
    pub threshold: f64,

    /// Worker threads [default: one per core].
    #[arg(long, value_name = "N", value_parser = count())]
    pub threads: Option<usize>,

    /// Refuse runs whose memory estimate exceeds this: bytes (suffixes K, M, G, KiB, MiB,
    /// GiB) or a percentage of the RAM [default: 75%].
    #[arg(long, value_name = "BYTES|P%")]
    pub max_memory: Option<String>,

    /// Print no warnings, progress or summary (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

/// `nlos info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The capture (MAT, NPY + JSON sidecar, HDF5 with the hdf5 feature).
    #[arg(value_name = "FILE")]
    pub input: PathBuf,

    /// Time-bin width for files that lack one, in --unit.
    #[arg(long, value_name = "V", allow_hyphen_values = true, requires = "unit")]
    pub bin_width: Option<f64>,

    /// Unit of --bin-width: s or m (optical path).
    #[arg(long, value_enum, requires = "bin_width")]
    pub unit: Option<UnitArg>,

    /// With --counts: ignore the first N bins when locating the peak of the summed time
    /// response (and report the fraction of the counts in them).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub trim_bins: usize,

    /// Also read the counts (bounded by --max-memory) for the total, the peak of the summed
    /// time response and the fraction in the first --trim-bins bins; without it only the
    /// metadata is read (headers, sidecar, scalars and grids).
    #[arg(long)]
    pub counts: bool,

    /// Depths START:STOP:STEP (m) for the memory estimate [default: 64 depths].
    #[arg(long, value_name = "START:STOP:STEP", allow_hyphen_values = true)]
    pub depths: Option<String>,

    /// With --depths: also plan a reconstruction with this central wavelength (m) and report
    /// its method, kept frequencies and memory estimate.
    #[arg(
        long,
        value_name = "M",
        allow_hyphen_values = true,
        requires = "depths"
    )]
    pub wavelength: Option<f64>,

    /// Pulse cycles for --wavelength.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 4.0,
        allow_hyphen_values = true
    )]
    pub cycles: f64,

    /// Refuse to read captures needing more memory than this: bytes (suffixes K, M, G, KiB,
    /// MiB, GiB) or a percentage of the RAM [default: 75%].
    #[arg(long, value_name = "BYTES|P%")]
    pub max_memory: Option<String>,

    /// Write the summary as JSON to PATH instead of the text on stdout (`-` for stdout).
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,
}

// ---------------------------------------------------------------------------------------------
// Flag parsing shared by the commands (and the demo)

/// Parses `START:STOP:STEP` (m) into checked depths: start > 0, stop ≥ start, step > 0.
pub fn parse_depths(text: &str) -> Result<Depths> {
    let bad = || {
        anyhow!(
            "invalid --depths {text:?}: expected START:STOP:STEP in metres with START > 0, \
             STOP >= START and STEP > 0, e.g. 0.3:0.8:0.01"
        )
    };
    let parts: Vec<&str> = text.split(':').map(str::trim).collect();
    let [a, b, c] = parts.as_slice() else {
        return Err(bad());
    };
    let num = |p: &str| p.parse::<f64>().ok().filter(|v| v.is_finite());
    let (Some(start), Some(stop), Some(step)) = (num(a), num(b), num(c)) else {
        return Err(bad());
    };
    if step <= 0.0 {
        bail!("invalid --depths {text:?}: STEP must be > 0 (m), got {step}");
    }
    if start <= 0.0 {
        bail!(
            "invalid --depths {text:?}: START must be > 0 (m, in front of the wall), got {start}"
        );
    }
    if stop < start {
        bail!("invalid --depths {text:?}: STOP ({stop} m) must be >= START ({start} m)");
    }
    let d = Depths::new(start, stop, step);
    d.values()
        .with_context(|| format!("invalid --depths {text:?}"))?;
    Ok(d)
}

/// Total RAM (bytes) from `MemTotal` of `/proc/meminfo`, if readable.
pub fn total_ram_bytes() -> Option<u64> {
    let text = fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// The memory limit (bytes) of `--max-memory` and where it came from.
pub fn memory_limit(flag: Option<&str>) -> Result<(u64, String)> {
    let default = format!("{DEFAULT_MEMORY_PERCENT}%");
    let text = flag.unwrap_or(&default).trim();
    let bad = || {
        anyhow!(
            "invalid --max-memory {text:?}: expected a byte count (optionally with K, M, G, KiB, \
             MiB or GiB) or a percentage of the RAM in (0, 100], e.g. 4GiB or 75%"
        )
    };
    if let Some(p) = text.strip_suffix('%') {
        let p: f64 = p.trim().parse().map_err(|_| bad())?;
        if !(p > 0.0 && p <= 100.0) {
            return Err(bad());
        }
        return Ok(match total_ram_bytes() {
            Some(ram) => (
                (ram as f64 * p / 100.0) as u64,
                format!("{p}% of {} RAM", human_bytes(ram)),
            ),
            None => (
                DEFAULT_MEMORY_LIMIT,
                format!(
                    "/proc/meminfo unreadable: {} instead of {p}% of the RAM",
                    human_bytes(DEFAULT_MEMORY_LIMIT)
                ),
            ),
        });
    }
    let split = text
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(text.len());
    let (num, unit) = text.split_at(split);
    let v: f64 = num.parse().map_err(|_| bad())?;
    let scale: f64 = match unit.trim() {
        "" | "B" => 1.0,
        "K" | "KB" => 1e3,
        "M" | "MB" => 1e6,
        "G" | "GB" => 1e9,
        "KiB" => 1024.0,
        "MiB" => 1024.0 * 1024.0,
        "GiB" => 1024.0 * 1024.0 * 1024.0,
        _ => return Err(bad()),
    };
    let bytes = v * scale;
    if !(bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(bad());
    }
    // A limit above the machine's RAM would let an allocation abort the process instead of
    // being refused.
    let max = total_ram_bytes().unwrap_or(MAX_MEMORY_NO_MEMINFO);
    if bytes > max as f64 {
        bail!(
            "invalid --max-memory {text:?}: must be in [1 B, {} ({max} bytes)], {}",
            human_bytes(max),
            if total_ram_bytes().is_some() {
                "the RAM (MemTotal of /proc/meminfo)"
            } else {
                "the cap used when /proc/meminfo is unreadable"
            }
        );
    }
    Ok((bytes as u64, "--max-memory".into()))
}

/// Notes a capture file and, for NPY, its JSON sidecar as inputs that no output may replace.
fn note_capture_input(path: &Path) {
    nlos_cli::atomic::note_input("the input capture", path);
    let side = capture_io::sidecar_path(path);
    if side != path {
        nlos_cli::atomic::note_input("the input capture's JSON sidecar", &side);
    }
}

/// `--threads N` through rayon's global pool (before any parallel work).
pub fn apply_threads(threads: Option<usize>) -> Result<()> {
    if let Some(n) = threads {
        set_global_threads(n).context("invalid --threads")?;
    }
    Ok(())
}

/// Parses `x,y,z` (m).
fn parse_xyz(flag: &str, text: &str) -> Result<[f64; 3]> {
    let v: Vec<Option<f64>> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect();
    match v.as_slice() {
        [Some(x), Some(y), Some(z)] => Ok([*x, *y, *z]),
        _ => bail!("invalid {flag} {text:?}: expected X,Y,Z in metres (three finite numbers)"),
    }
}

/// Parses `x,y,z[,albedo];…` (m) into scatterers in front of the wall.
pub fn parse_points(text: &str) -> Result<Vec<Scatterer>> {
    let mut out = Vec::new();
    for (k, item) in text
        .split(';')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .enumerate()
    {
        let v: Vec<Option<f64>> = item
            .split(',')
            .map(|p| p.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect();
        let (position, albedo) = match v.as_slice() {
            [Some(x), Some(y), Some(z)] => ([*x, *y, *z], 1.0),
            [Some(x), Some(y), Some(z), Some(a)] => ([*x, *y, *z], *a),
            _ => bail!(
                "invalid --points entry {} {item:?}: expected X,Y,Z[,ALBEDO] (m, finite numbers)",
                k + 1
            ),
        };
        if position[2] <= 0.0 {
            bail!(
                "invalid --points entry {} {item:?}: z must be > 0 (m, in front of the wall)",
                k + 1
            );
        }
        if albedo < 0.0 {
            bail!(
                "invalid --points entry {} {item:?}: the albedo must be >= 0",
                k + 1
            );
        }
        out.push(Scatterer { position, albedo });
    }
    if out.is_empty() {
        bail!("invalid --points {text:?}: no point given (expected X,Y,Z[,ALBEDO];...)");
    }
    Ok(out)
}

/// A progress bar on stderr (hidden when stderr is not a terminal, or with `quiet`).
pub fn progress_bar(len: Option<u64>, quiet: bool, message: &'static str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let target = ProgressDrawTarget::stderr();
    match len {
        Some(n) => {
            let pb = ProgressBar::with_draw_target(Some(n), target);
            if let Ok(style) =
                ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} depths, {elapsed}")
            {
                pb.set_style(style.progress_chars("=> "));
            }
            pb.set_message(message);
            pb
        }
        None => {
            let pb = ProgressBar::with_draw_target(None, target);
            if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} {elapsed}") {
                pb.set_style(style);
            }
            pb.set_message(message);
            pb.enable_steady_tick(Duration::from_millis(120));
            pb
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Volume analysis shared with the demo

/// Maximum-intensity projection over depth: shape `(ny, nx)` of a `(nz, ny, nx)` volume.
pub fn mip(volume: &Array3<f32>) -> Array2<f64> {
    let (_, ny, nx) = volume.dim();
    let mut out = Array2::<f64>::zeros((ny, nx));
    for plane in volume.axis_iter(Axis(0)) {
        for (o, &v) in out.iter_mut().zip(plane.iter()) {
            *o = o.max(f64::from(v));
        }
    }
    out
}

/// Where a volume peaks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    /// Voxel index `[iz, iy, ix]`.
    pub index: [usize; 3],
    /// Its position (m).
    pub x_m: f64,
    /// Its position (m).
    pub y_m: f64,
    /// Its depth (m).
    pub z_m: f64,
    /// Its intensity |U|² (unnormalised).
    pub intensity: f64,
    /// The depth whose plane holds the largest summed intensity (m).
    pub brightest_plane_z_m: f64,
}

/// The brightest voxel of `volume` on `grid` × `depths`, and the brightest plane.
pub fn peak(volume: &Array3<f32>, grid: &Grid2, depths: &[f64]) -> Peak {
    let mut best = ([0usize; 3], f32::NEG_INFINITY);
    for ((k, i, j), &v) in volume.indexed_iter() {
        if v > best.1 {
            best = ([k, i, j], v);
        }
    }
    let sums: Vec<f64> = volume
        .axis_iter(Axis(0))
        .map(|p| p.iter().map(|&v| f64::from(v)).sum())
        .collect();
    let plane = sums
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(k, _)| k);
    let [k, i, j] = best.0;
    Peak {
        index: best.0,
        x_m: grid.x.coord(j),
        y_m: grid.y.coord(i),
        z_m: depths[k],
        intensity: f64::from(best.1),
        brightest_plane_z_m: depths[plane],
    }
}

/// The letters scene of `nlos simulate` / `nlos demo`: the text target on a pixel grid fine
/// enough for the wall (half its spacing, at least 4 samples per glyph row), at depth `z_m`.
pub fn letters_scene(target: &LetterTarget, wall: &Grid2, z_m: f64) -> Result<SimScene> {
    if !(z_m.is_finite() && z_m > 0.0) {
        bail!("invalid --depth {z_m}: the letters depth must be > 0 (m, in front of the wall)");
    }
    for (flag, v) in [
        ("--letters-width", target.width_m),
        ("--letters-height", target.height_m),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bail!("invalid {flag} {v}: must be > 0 (m)");
        }
    }
    // 4 sub-samples per glyph cell row (7 rows) and half the wall spacing, whichever is finer.
    let pixel = (0.5 * wall.x.spacing().min(wall.y.spacing())).min(target.height_m / 28.0);
    let n = |extent: f64| ((extent / pixel).ceil() as usize + 2).max(1);
    let (nx, ny) = (n(target.width_m), n(target.height_m));
    if nx.saturating_mul(ny) > 4_000_000 {
        bail!("the letters target would need {nx} x {ny} scatterers; use a smaller box");
    }
    let grid = Grid2::new(
        Grid1::new(nx, pixel, target.center_x_m)?,
        Grid1::new(ny, pixel, target.center_y_m)?,
    );
    let albedo = target.albedo(&grid).context("invalid letters target")?;
    Ok(SimScene {
        points: vec![],
        planes: vec![AlbedoPlane { albedo, grid, z_m }],
    })
}

// ---------------------------------------------------------------------------------------------
// nlos simulate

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
    warnings: Vec<String>,
}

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

/// Runs `nlos simulate`.
pub fn run_simulate(args: &SimulateArgs) -> Result<()> {
    let t_all = Instant::now();
    apply_threads(args.threads)?;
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
    let ext = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    // `.h5` / `.hdf5`: a tal HDF5 file (feature hdf5); anything else: NPY + JSON sidecar.
    let format = if matches!(ext.as_str(), "h5" | "hdf5") {
        if !cfg!(feature = "hdf5") {
            bail!(
                "{}: writing HDF5 needs nlos built with `--features hdf5` (and the system \
                 libhdf5, e.g. `apt-get install libhdf5-dev`); or write NPY (.npy, with its \
                 .json sidecar)",
                args.output.display()
            );
        }
        CaptureFormat::TalHdf5
    } else {
        CaptureFormat::NpyJson
    };
    let sidecar = capture_io::sidecar_path(&args.output);
    if args.output == Path::new("-") {
        bail!("--output -: the capture needs a file path");
    }
    check_output("--output", &args.output)?;
    if format == CaptureFormat::NpyJson {
        check_output("--output's JSON sidecar", &sidecar)?;
    }
    if let Some(j) = &args.json {
        check_output("--json", j)?;
    }
    let acquisition = match &args.laser {
        Some(l) => Acquisition::NonConfocal {
            laser: parse_xyz("--laser", l)?,
        },
        None => Acquisition::Confocal,
    };
    let n = args.wall_points;
    let spacing = args.wall_size / (n - 1) as f64;
    let wall = Grid2::square(n, spacing).context("invalid --wall-size / --wall-points")?;
    let (limit, limit_source) = memory_limit(args.max_memory.as_deref())?;
    let estimate = simulate_bytes(n, args.bins, args.jitter / args.bin_width);
    if estimate.is_none_or(|e| e > limit) {
        bail!(
            "the simulated capture needs about {} ({n} x {n} x {} bins: f32 counts and their \
             file bytes, the jitter kernel and per-thread histograms), above the memory limit of \
             {} ({limit_source}); use fewer points or bins, or raise --max-memory",
            estimate.map_or("more than 2^64 bytes".into(), human_bytes),
            args.bins,
            human_bytes(limit)
        );
    }
    let estimate = estimate.unwrap_or(u64::MAX);
    let (scene, scene_name) = match scene_kind {
        SceneArg::Letters => {
            let target = LetterTarget {
                text: args.text.clone(),
                width_m: args.letters_width,
                height_m: args.letters_height,
                center_x_m: 0.0,
                center_y_m: 0.0,
            };
            (
                letters_scene(&target, &wall, args.depth)?,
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
    };
    let scat = scene.scatterers().context("invalid scene")?;
    let scatterers = scat.len();
    // Shortest path from the wall of any scatterer (its nearest wall point), to say why a
    // capture came out all zeros.
    let span = |g: &Grid1| (g.start(), g.coord(g.len() - 1));
    let ((x0, x1), (y0, y1)) = (span(&wall.x), span(&wall.y));
    let shortest_path_m = scat
        .iter()
        .map(|sc| {
            let [x, y, z] = sc.position;
            let near = [x.clamp(x0, x1), y.clamp(y0, y1), 0.0];
            let d = |a: [f64; 3], b: [f64; 3]| {
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            };
            match acquisition {
                Acquisition::Confocal => 2.0 * d(sc.position, near),
                Acquisition::NonConfocal { laser } => d(sc.position, laser) + z.abs(),
            }
        })
        .fold(f64::INFINITY, f64::min);
    drop(scat);
    let jitter = if args.jitter == 0.0 {
        Jitter::None
    } else {
        match args.unit {
            UnitArg::M => Jitter::PathM(args.jitter),
            UnitArg::S => Jitter::Seconds(args.jitter),
        }
    };
    let options = SimOptions {
        t0_m: args.unit.metres(args.t0),
        bin_m: args.unit.metres(args.bin_width),
        nt: args.bins,
        falloff: !args.no_falloff,
        jitter,
        noise: args.photons.map(|photons| PhotonNoise {
            photons,
            background_per_bin: args.background,
            seed: args.seed,
        }),
    };
    let pb = progress_bar(None, args.quiet, "simulating");
    let t = Instant::now();
    let sim = simulate(&scene, &wall, acquisition, &options);
    pb.finish_and_clear();
    let transient = sim.context("cannot simulate the capture")?;
    let sim_s = t.elapsed().as_secs_f64();
    let total = transient.total();
    let mut warnings = Vec::new();
    if total == 0.0 {
        let t0 = options.t0_m;
        let t_end = t0 + args.bins as f64 * options.bin_m;
        warnings.push(format!(
            "the simulated capture is all zeros: the time window covers optical paths {t0} .. \
             {t_end} m, and the scene's shortest path is about {shortest_path_m:.4} m{}; raise \
             --bins or --bin-width (or move --t0) so that the window reaches the scene",
            if shortest_path_m > t_end {
                ", beyond its end"
            } else {
                ""
            }
        ));
    }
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
        notes: vec![format!(
            "simulated by nlos {} ({scene_name}; {}; falloff {}; jitter σ {} m; {})",
            env!("CARGO_PKG_VERSION"),
            acquisition.name(),
            if args.no_falloff { "off" } else { "on" },
            jitter.sigma_m().unwrap_or(0.0),
            match options.noise {
                Some(nz) => format!(
                    "Poisson noise, {} signal photons, background {} per bin, seed {}",
                    nz.photons, nz.background_per_bin, nz.seed
                ),
                None => "noiseless expected counts".into(),
            }
        )],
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
        jitter_sigma_m: jitter.sigma_m().unwrap_or(0.0),
        photons: args.photons,
        background_per_bin: args.background,
        seed: args.photons.map(|_| args.seed),
        total_counts: total,
        memory_estimate_bytes: estimate,
        memory_limit_bytes: limit,
        wall_time_s: t_all.elapsed().as_secs_f64(),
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

// ---------------------------------------------------------------------------------------------
// nlos reconstruct

/// The read options of `--bin-width` / `--unit` and the size limit; checks that `path` exists.
fn read_options(
    path: &Path,
    bin_width: Option<f64>,
    unit: Option<UnitArg>,
    max: u64,
) -> Result<ReadOptions> {
    let bin_width = match (bin_width, unit) {
        (Some(v), Some(u)) => {
            if !(v.is_finite() && v > 0.0) {
                bail!("invalid --bin-width {v}: must be > 0 ({})", u.name());
            }
            Some(TimeValue {
                value: v,
                unit: u.into(),
            })
        }
        _ => None,
    };
    if fs::metadata(path).is_err() {
        bail!("{}: no such file", path.display());
    }
    Ok(ReadOptions {
        bin_width,
        max_bytes: max,
    })
}

/// Refuses a central wavelength shorter than two time bins of the capture: its frequency would
/// lie above the time axis' Nyquist frequency, and nothing of the capture would be kept.
fn check_wavelength_bins(wavelength_m: f64, meta: &CaptureMeta) -> Result<()> {
    let min = 2.0 * meta.bin_m;
    if wavelength_m.is_nan() || wavelength_m < min {
        bail!(
            "invalid --wavelength {}: must be >= {min} m, two time bins of this \
             capture (bin {} m of optical path): a shorter λ_c is above the Nyquist frequency of \
             the time axis (use at least 2–3 wall spacings, here {} m)",
            num(wavelength_m),
            meta.bin_m,
            meta.wall.x.spacing().max(meta.wall.y.spacing())
        );
    }
    Ok(())
}

/// Refuses `--trim-bins` of `n` bins on a time axis of `nt`.
fn check_trim(n: usize, nt: usize) -> Result<()> {
    if n >= nt {
        bail!("invalid --trim-bins {n}: must be < the number of time bins ({nt})");
    }
    Ok(())
}

/// A plan for the capture described by `meta` (no counts needed).
fn plan_for(
    meta: &CaptureMeta,
    pulse: &Pulse,
    depths: Depths,
    options: &ReconOptions,
) -> nlos_core::Result<ReconstructionPlan> {
    ReconstructionPlan::for_capture_shape(
        &meta.wall,
        meta.shape[2],
        meta.t0_m,
        meta.bin_m,
        meta.acquisition,
        pulse,
        depths,
        options,
    )
}

/// Zeroes the first `n` bins (checked against the time axis).
fn trim(capture: &mut CaptureFile, n: usize) -> Result<()> {
    check_trim(n, capture.data.dim().2)?;
    if n > 0 {
        capture.data.slice_mut(s![.., .., ..n]).fill(0.0);
        capture
            .notes
            .push(format!("the first {n} time bins were zeroed (--trim-bins)"));
    }
    Ok(())
}

/// Depths of the `--json` report.
#[derive(Debug, Serialize)]
struct DepthsReport {
    count: usize,
    start_m: f64,
    stop_m: f64,
    step_m: f64,
    values_m: Vec<f64>,
}

/// The capture part of a report.
#[derive(Debug, Serialize)]
struct CaptureReport {
    format: String,
    /// `[ny, nx, nt]`.
    shape: [usize; 3],
    acquisition: &'static str,
    laser_m: Option<[f64; 3]>,
    wall_dx_m: f64,
    wall_dy_m: f64,
    t0_m: f64,
    bin_m: f64,
    bin_s: f64,
    time_source: TimeSource,
    trimmed_bins: usize,
    notes: Vec<String>,
}

/// Memory accounting of a run (bytes).
#[derive(Debug, Serialize)]
struct MemoryReport {
    /// The capture's f32 counts.
    capture_bytes: u64,
    /// The reconstruction plan's estimate (phasor field, spectra, lanes, volume).
    reconstruction_bytes: u64,
    /// Conversions and encoded bytes of the output files, at most one at a time.
    outputs_bytes: u64,
    /// The sum, checked against the limit before the reconstruction allocates.
    total_estimate_bytes: u64,
    limit_bytes: u64,
    limit_source: String,
}

/// The `--json` report of `nlos reconstruct`.
#[derive(Debug, Serialize)]
struct ReconstructReport {
    command: &'static str,
    version: &'static str,
    input: String,
    output: String,
    exr: Option<String>,
    mip: Option<String>,
    complex: Option<String>,
    capture: CaptureReport,
    wavelength_m: f64,
    cycles: f64,
    pulse_sigma_m: f64,
    method: &'static str,
    method_reason: &'static str,
    spectrum_threshold: f64,
    frequencies_kept: usize,
    frequencies_total: usize,
    frequency_range_cycles_per_m: [Option<f64>; 2],
    wavelength_range_m: [Option<f64>; 2],
    depths: DepthsReport,
    /// `[nz, ny, nx]`.
    output_shape: [usize; 3],
    output_x_range_m: [f64; 2],
    output_y_range_m: [f64; 2],
    /// Padded FFT shape `[npy, npx]`.
    padding: [usize; 2],
    memory: MemoryReport,
    threads: usize,
    peak_x_m: f64,
    peak_y_m: f64,
    peak_z_m: f64,
    /// `[iz, iy, ix]`.
    peak_index: [usize; 3],
    peak_intensity: Option<f64>,
    brightest_plane_z_m: f64,
    /// Plan and reconstruction (s), no file I/O.
    wall_time_s: f64,
    phasor_time_s: f64,
    spectra_time_s: f64,
    depths_time_s: f64,
    read_time_s: f64,
    write_time_s: f64,
    total_time_s: f64,
    warnings: Vec<String>,
}

/// Extra bytes the outputs need after the reconstruction, the largest one at a time: f64 copy
/// plus NPY bytes (16/voxel), EXR layers and encoding (≈ 16/voxel), complex128 copy plus bytes
/// (32/voxel).
fn outputs_bytes(args: &ReconstructArgs, voxels: u64) -> u64 {
    let mut b = voxels.saturating_mul(16);
    if args.exr.is_some() {
        b = b.max(voxels.saturating_mul(16));
    }
    if args.complex.is_some() {
        b = b.max(voxels.saturating_mul(32));
    }
    b
}

/// Runs `nlos reconstruct`. Nothing is written unless the reconstruction succeeded.
pub fn run_reconstruct(args: &ReconstructArgs) -> Result<()> {
    let t_all = Instant::now();
    note_capture_input(&args.input);
    // Flags first: a bad flag should not wait for a large file to load.
    let pulse = Pulse::new(args.wavelength, args.cycles).map_err(|e| {
        anyhow!(
            "invalid --wavelength {} / --cycles {}: both must be > 0 (m, cycles) ({e})",
            args.wavelength,
            args.cycles
        )
    })?;
    let depths = parse_depths(&args.depths)?;
    if !(args.threshold > 0.0 && args.threshold < 1.0) {
        bail!(
            "invalid --threshold {}: must be in (0, 1) (relative pulse spectrum)",
            args.threshold
        );
    }
    let (limit, limit_source) = memory_limit(args.max_memory.as_deref())?;
    let mut outputs: Vec<&Path> = vec![];
    for (flag, p) in [
        ("--output", Some(&args.output)),
        ("--exr", args.exr.as_ref()),
        ("--mip", args.mip.as_ref()),
        ("--complex", args.complex.as_ref()),
        ("--json", args.json.as_ref()),
    ] {
        if let Some(p) = p {
            check_output(flag, p)?;
            if p.as_path() != Path::new("-") {
                outputs.push(p);
            }
        }
    }
    if args.output == Path::new("-") {
        bail!("--output -: the volume needs a file path");
    }
    apply_threads(args.threads)?;

    let t = Instant::now();
    let opts = read_options(&args.input, args.bin_width, args.unit, limit)?;
    let name = args.input.display().to_string();
    // The metadata first (headers, sidecar, scalars, grids): every check it allows runs before
    // the counts are read, so a bad flag does not wait for (or run out of memory on) a large
    // file.
    let meta = capture_io::read_capture_meta(&args.input, &opts)?;
    check_wavelength_bins(pulse.wavelength_m(), &meta)?;
    check_trim(args.trim_bins, meta.shape[2])?;
    meta.check_read_memory(&args.input, limit)?;
    let options = ReconOptions {
        method: args.method.into(),
        threshold: args.threshold,
        output: None,
        memory_limit_bytes: u64::MAX,
        keep_field: args.complex.is_some(),
    };
    let t_plan = Instant::now();
    let plan = plan_for(&meta, &pulse, depths, &options)
        .map_err(|e| anyhow!("{name}: cannot plan the reconstruction: {e}"))?;
    let plan_s = t_plan.elapsed().as_secs_f64();
    let (nz, nyo, nxo) = plan.output_shape();
    let voxels = (nz * nyo * nxo) as u64;
    let capture_bytes = meta.data_bytes();
    let memory = MemoryReport {
        capture_bytes,
        reconstruction_bytes: plan.memory_bytes(),
        outputs_bytes: outputs_bytes(args, voxels),
        total_estimate_bytes: capture_bytes
            .saturating_add(plan.memory_bytes())
            .saturating_add(outputs_bytes(args, voxels)),
        limit_bytes: limit,
        limit_source,
    };
    if memory.total_estimate_bytes > limit {
        bail!(
            "{name}: the reconstruction needs an estimated {} ({} bytes: capture {}, \
             reconstruction {}, outputs {}) for {nz} depths of {nxo} x {nyo}, above the memory \
             limit of {} ({} bytes, {}); use fewer depths, bin the capture, or raise --max-memory",
            human_bytes(memory.total_estimate_bytes),
            memory.total_estimate_bytes,
            human_bytes(memory.capture_bytes),
            human_bytes(memory.reconstruction_bytes),
            human_bytes(memory.outputs_bytes),
            human_bytes(limit),
            limit,
            memory.limit_source
        );
    }

    let mut capture = capture_io::read_capture(&args.input, &opts)?;
    trim(&mut capture, args.trim_bins)?;
    let capture_zero = capture.data.iter().all(|&v| v == 0.0);
    let (ny, nx, nt) = capture.data.dim();
    let capture_report = CaptureReport {
        format: capture.format.name().to_string(),
        shape: [ny, nx, nt],
        acquisition: capture.acquisition.name(),
        laser_m: match capture.acquisition {
            Acquisition::NonConfocal { laser } => Some(laser),
            Acquisition::Confocal => None,
        },
        wall_dx_m: capture.wall.x.spacing(),
        wall_dy_m: capture.wall.y.spacing(),
        t0_m: capture.t0_m,
        bin_m: capture.bin_m,
        bin_s: capture.bin_m / C_M_PER_S,
        time_source: capture.time_source,
        trimmed_bins: args.trim_bins,
        notes: capture.notes.clone(),
    };
    let transient = capture
        .into_transient()
        .with_context(|| format!("{name}: invalid capture"))?;
    let read_s = t.elapsed().as_secs_f64() - plan_s;

    let t = Instant::now();
    if !args.quiet {
        for w in plan.warnings() {
            term::warn(w);
        }
    }
    let pb = progress_bar(Some(nz as u64), args.quiet, "reconstructing");
    let progress = |done: usize, _total: usize| pb.set_position(done as u64);
    let rec = reconstruct(&transient, &plan, Some(&progress));
    pb.finish_and_clear();
    let rec = rec.map_err(|e| anyhow!("{name}: reconstruction failed: {e}"))?;
    let wall_time_s = t.elapsed().as_secs_f64() + plan_s;
    let mut warnings = plan.warnings().to_vec();
    if rec.intensity.iter().all(|&v| v == 0.0) {
        let why = if capture_zero {
            format!(
                "the capture is all zeros{}",
                if args.trim_bins > 0 {
                    " after --trim-bins"
                } else {
                    ""
                }
            )
        } else if plan.warnings().is_empty() {
            "no counts reach the requested depths with the kept frequencies".to_string()
        } else {
            format!("see the warnings above: {}", plan.warnings().join("; "))
        };
        let w = format!("the reconstructed volume is all zeros: {why}");
        if !args.quiet {
            term::warn(&w);
        }
        warnings.push(w);
    }
    drop(transient);

    let t = Instant::now();
    write_outputs(args, &rec)?;
    let write_s = t.elapsed().as_secs_f64();

    let pk = peak(&rec.intensity, plan.output_grid(), plan.depths());
    let band = plan.band().report();
    let g = plan.output_grid();
    let report = ReconstructReport {
        command: "reconstruct",
        version: env!("CARGO_PKG_VERSION"),
        input: name.clone(),
        output: args.output.display().to_string(),
        exr: args.exr.as_ref().map(|p| p.display().to_string()),
        mip: args.mip.as_ref().map(|p| p.display().to_string()),
        complex: args.complex.as_ref().map(|p| p.display().to_string()),
        capture: capture_report,
        wavelength_m: pulse.wavelength_m(),
        cycles: pulse.cycles(),
        pulse_sigma_m: pulse.sigma_m(),
        method: plan.method().name(),
        method_reason: plan.reason(),
        spectrum_threshold: args.threshold,
        frequencies_kept: band.kept,
        frequencies_total: band.total,
        frequency_range_cycles_per_m: [finite(band.f_min), finite(band.f_max)],
        wavelength_range_m: [finite(band.wavelength_min_m), finite(band.wavelength_max_m)],
        depths: DepthsReport {
            count: nz,
            start_m: depths.start,
            stop_m: plan.depths()[nz - 1],
            step_m: depths.step,
            values_m: plan.depths().to_vec(),
        },
        output_shape: [nz, nyo, nxo],
        output_x_range_m: [g.x.coord(0), g.x.coord(nxo - 1)],
        output_y_range_m: [g.y.coord(0), g.y.coord(nyo - 1)],
        padding: [plan.padded().0, plan.padded().1],
        memory,
        threads: global_threads(),
        peak_x_m: pk.x_m,
        peak_y_m: pk.y_m,
        peak_z_m: pk.z_m,
        peak_index: pk.index,
        peak_intensity: finite(pk.intensity),
        brightest_plane_z_m: pk.brightest_plane_z_m,
        wall_time_s,
        phasor_time_s: rec.timings.phasor_s,
        spectra_time_s: rec.timings.spectra_s,
        depths_time_s: rec.timings.depths_s,
        read_time_s: read_s,
        write_time_s: write_s,
        total_time_s: t_all.elapsed().as_secs_f64(),
        warnings,
    };
    if let Some(j) = &args.json {
        write_json(j, &report)?;
    }
    if !args.quiet {
        term::err(&format!(
            "{name} -> {}: {} on {nx} x {ny} x {nt}, {nz} depths {}..{} m, {}/{} frequencies; \
             peak at (x, y, z) = ({:.4}, {:.4}, {:.4}) m, brightest plane z = {:.4} m; {:.3} s \
             (read {:.3} s, write {:.3} s), memory estimate {}",
            args.output.display(),
            plan.method().name(),
            plan.depths()[0],
            plan.depths()[nz - 1],
            band.kept,
            band.total,
            pk.x_m,
            pk.y_m,
            pk.z_m,
            pk.brightest_plane_z_m,
            wall_time_s,
            read_s,
            write_s,
            human_bytes(report.memory.total_estimate_bytes)
        ));
    }
    Ok(())
}

/// Writes the volume, EXR, MIP and complex field of `rec`.
fn write_outputs(args: &ReconstructArgs, rec: &Reconstruction) -> Result<()> {
    let plan = &rec.plan;
    let vol64 = rec.intensity.mapv(f64::from);
    npy::write_f64(&args.output, &vol64.view().into_dyn()).map_err(npy_error)?;
    drop(vol64);
    if let Some(path) = &args.exr {
        write_exr(path, &rec.intensity, plan.depths())?;
    }
    if let Some(path) = &args.mip {
        let m = mip(&rec.intensity);
        let (z0, z1) = (plan.depths()[0], plan.depths()[plan.depths().len() - 1]);
        plane_map(
            path,
            m.view(),
            plan.output_grid(),
            &format!(
                "max over z = {z0:.3}..{z1:.3} m of |U|^2 (lambda_c = {} m, {})",
                plan.pulse().wavelength_m(),
                plan.method().name()
            ),
            "|U|^2 (arb.)",
            MapStyle::Intensity,
        )?;
    }
    if let (Some(path), Some(field)) = (&args.complex, &rec.field) {
        let f64s = field.mapv(|c| Complex64::new(f64::from(c.re), f64::from(c.im)));
        npy::write_complex128(path, &f64s.view().into_dyn()).map_err(npy_error)?;
    }
    Ok(())
}

/// EXR of a volume: one layer per depth named `z=<depth>m`, rows flipped so that viewers (which
/// show row 0 at the top) show +y up.
pub fn write_exr(path: &Path, volume: &Array3<f32>, depths: &[f64]) -> Result<()> {
    let (_, ny, nx) = volume.dim();
    let mut names: Vec<String> = depths
        .iter()
        .map(|z| format!("z={}m", (z * 1e6).round() / 1e6))
        .collect();
    let mut sorted = names.clone();
    sorted.sort();
    sorted.dedup();
    if sorted.len() != names.len() {
        names = depths
            .iter()
            .enumerate()
            .map(|(k, z)| format!("{k}:z={z:e}m"))
            .collect();
    }
    let flipped: Vec<Array2<f32>> = volume
        .axis_iter(Axis(0))
        .map(|p| p.slice(s![..;-1, ..]).to_owned())
        .collect();
    let layers: Vec<(String, ndarray::ArrayView2<'_, f32>)> = names
        .into_iter()
        .zip(flipped.iter().map(|a| a.view()))
        .collect();
    exr_out::write_exr_layers(path, nx, ny, &layers)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// nlos info

/// `nlos info --json`.
#[derive(Debug, Serialize)]
struct InfoReport {
    command: &'static str,
    version: &'static str,
    input: String,
    #[serde(flatten)]
    summary: capture_io::CaptureSummary,
    /// Whether the counts were read (`--counts`); without, the count statistics are `null`.
    counts_computed: bool,
    /// Why the count statistics are `null`, when they are.
    counts_note: Option<String>,
    /// Bins ignored before locating the response peak.
    trim_bins: usize,
    /// Bin of the peak of the summed time response (after `trim_bins`).
    response_peak_bin: Option<usize>,
    response_peak_path_m: Option<f64>,
    /// Half the peak path: the depth of the peak for a confocal capture (m).
    response_peak_confocal_depth_m: Option<f64>,
    /// Fraction of all counts in the first `trim_bins` bins.
    fraction_in_trimmed_bins: Option<f64>,
    /// With --wavelength: the plan of a reconstruction.
    plan: Option<InfoPlan>,
}

/// The reconstruction plan part of `nlos info`.
#[derive(Debug, Serialize)]
struct InfoPlan {
    #[serde(flatten)]
    plan: PlanSummary,
    padding: [usize; 2],
    memory_estimate_bytes: u64,
    warnings: Vec<String>,
}

/// What `nlos info` says about the count statistics without `--counts`.
const COUNTS_NOT_COMPUTED: &str = "not computed: info reads only the metadata (headers, \
     sidecar, scalars, grids); pass --counts to read the data (bounded by --max-memory) for the \
     total counts, the peak of the summed time response and the fraction in the first \
     --trim-bins bins";

/// Count statistics of `nlos info --counts`.
struct CountStats {
    total: f64,
    peak_bin: usize,
    peak_path_m: f64,
    fraction_trimmed: Option<f64>,
}

/// Runs `nlos info`: describes the capture from its metadata; reads the counts only with
/// `--counts`.
pub fn run_info(args: &InfoArgs) -> Result<()> {
    note_capture_input(&args.input);
    let depths = args.depths.as_deref().map(parse_depths).transpose()?;
    let pulse = args
        .wavelength
        .map(|w| {
            Pulse::new(w, args.cycles).map_err(|e| {
                anyhow!(
                    "invalid --wavelength {w} / --cycles {}: both must be > 0 ({e})",
                    args.cycles
                )
            })
        })
        .transpose()?;
    if let Some(j) = &args.json {
        check_output("--json", j)?;
    }
    let (limit, _) = memory_limit(args.max_memory.as_deref())?;
    let opts = read_options(&args.input, args.bin_width, args.unit, limit)?;
    let meta = capture_io::read_capture_meta(&args.input, &opts)?;
    let nt = meta.shape[2];
    check_trim(args.trim_bins, nt)?;
    let n_depths = match &depths {
        Some(d) => d.values()?.len(),
        None => INFO_DEFAULT_DEPTHS,
    };
    let name = args.input.display().to_string();
    let plan = match (pulse, depths) {
        (Some(p), Some(d)) => {
            check_wavelength_bins(p.wavelength_m(), &meta)?;
            // A capture that cannot be read within the limit cannot be reconstructed either
            // (and its time axis may be too long to plan).
            meta.check_read_memory(&args.input, limit)?;
            let plan = plan_for(
                &meta,
                &p,
                d,
                &ReconOptions {
                    memory_limit_bytes: u64::MAX,
                    ..ReconOptions::default()
                },
            )
            .map_err(|e| anyhow!("{name}: cannot plan a reconstruction: {e}"))?;
            Some(InfoPlan {
                plan: PlanSummary::new(&plan),
                padding: [plan.padded().0, plan.padded().1],
                memory_estimate_bytes: plan.memory_bytes().saturating_add(meta.data_bytes()),
                warnings: plan.warnings().to_vec(),
            })
        }
        _ => None,
    };
    let stats = if args.counts {
        let capture = capture_io::read_capture(&args.input, &opts)?;
        let response = capture_io::time_response(&capture.data);
        drop(capture);
        let total: f64 = response.iter().sum();
        let trimmed: f64 = response[..args.trim_bins].iter().sum();
        let peak_bin = response
            .iter()
            .enumerate()
            .skip(args.trim_bins)
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(args.trim_bins, |(b, _)| b);
        Some(CountStats {
            total,
            peak_bin,
            peak_path_m: meta.t0_m + peak_bin as f64 * meta.bin_m,
            fraction_trimmed: (total > 0.0).then(|| trimmed / total).and_then(finite),
        })
    } else {
        None
    };
    let report = InfoReport {
        command: "info",
        version: env!("CARGO_PKG_VERSION"),
        input: name.clone(),
        summary: meta.describe(n_depths, stats.as_ref().map(|c| c.total)),
        counts_computed: stats.is_some(),
        counts_note: stats.is_none().then(|| COUNTS_NOT_COMPUTED.to_string()),
        trim_bins: args.trim_bins,
        response_peak_bin: stats.as_ref().map(|c| c.peak_bin),
        response_peak_path_m: stats.as_ref().map(|c| c.peak_path_m),
        response_peak_confocal_depth_m: stats.as_ref().map(|c| c.peak_path_m / 2.0),
        fraction_in_trimmed_bins: stats.as_ref().and_then(|c| c.fraction_trimmed),
        plan,
    };
    if let Some(j) = &args.json {
        return write_json(j, &report);
    }
    let s = &report.summary;
    let w = &s.wall;
    let tm = &s.time;
    let counts_line = match &stats {
        Some(c) => format!(
            "  counts: total {:.6e}; summed response peaks at bin {}{} (path {:.4} m, \
             confocal depth {:.4} m){}",
            c.total,
            c.peak_bin,
            if args.trim_bins > 0 {
                format!(" after the first {} bins", args.trim_bins)
            } else {
                String::new()
            },
            c.peak_path_m,
            c.peak_path_m / 2.0,
            c.fraction_trimmed
                .filter(|_| args.trim_bins > 0)
                .map_or_else(String::new, |f| format!(
                    "; {:.1} % of the counts are in the first {} bins",
                    f * 100.0,
                    args.trim_bins
                ))
        ),
        None => format!("  counts: {COUNTS_NOT_COMPUTED}"),
    };
    let mut lines = vec![
        format!(
            "{name}: {} capture, {}{}, shape (ny, nx, nt) = {}",
            s.format,
            s.acquisition,
            s.laser_m
                .map_or_else(String::new, |l| format!(" (laser at {l:?} m)")),
            shape_repr(&s.shape)
        ),
        format!(
            "  wall: {} x {} points (x by y), spacing {:.6} x {:.6} m, x {:.4}..{:.4} m, y \
             {:.4}..{:.4} m",
            w.nx,
            w.ny,
            w.dx_m,
            w.dy_m,
            w.x_range_m[0],
            w.x_range_m[1],
            w.y_range_m[0],
            w.y_range_m[1]
        ),
        format!(
            "  time: {} bins of {:.6e} m of optical path ({:.4e} s, {}), path {:.4}..{:.4} m \
             (confocal depth {:.4}..{:.4} m)",
            tm.nt,
            tm.bin_m,
            tm.bin_s,
            match tm.source {
                TimeSource::File => "from the file",
                TimeSource::Flag => "from --bin-width",
                TimeSource::Default => "the format's default",
            },
            tm.range_m[0],
            tm.range_m[1],
            tm.depth_range_m[0],
            tm.depth_range_m[1]
        ),
        counts_line,
        format!(
            "  memory: counts {} as f32 (reading them needs about {}); a reconstruction into {} \
             depths needs about {}",
            human_bytes(s.data_bytes),
            human_bytes(s.read_bytes),
            s.n_depths,
            human_bytes(s.reconstruction_bytes)
        ),
    ];
    if let Some(p) = &report.plan {
        lines.push(format!(
            "  plan (λ_c = {} m, {} cycles): {}, {}/{} frequencies, {} depths, padding {}x{}, \
             memory estimate {}",
            p.plan.wavelength_m,
            p.plan.cycles,
            p.plan.method,
            p.plan.frequencies_kept,
            p.plan.frequencies_total,
            p.plan.depths,
            p.padding[1],
            p.padding[0],
            human_bytes(p.memory_estimate_bytes)
        ));
        for w in &p.warnings {
            lines.push(format!("  warning: {w}"));
        }
    }
    for n in &s.notes {
        lines.push(format!("  note: {n}"));
    }
    for l in lines {
        term::out(&l);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depths_strings() {
        let d = parse_depths("0.3:0.8:0.01").unwrap();
        assert_eq!((d.start, d.stop, d.step), (0.3, 0.8, 0.01));
        for bad in [
            "0.3:0.8",
            "a:b:c",
            "0.3:0.8:0",
            "0.3:0.8:-0.1",
            "0:1:0.1",
            "1:0.5:0.1",
        ] {
            assert!(parse_depths(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn memory_flags() {
        assert_eq!(memory_limit(Some("4096")).unwrap().0, 4096);
        assert_eq!(memory_limit(Some("2KiB")).unwrap().0, 2048);
        assert_eq!(memory_limit(Some("1.5G")).unwrap().0, 1_500_000_000);
        for bad in ["", "0", "-1", "12XB", "0%", "101%", "abc%"] {
            assert!(memory_limit(Some(bad)).is_err(), "{bad}");
        }
        if let Some(ram) = total_ram_bytes() {
            let (b, _) = memory_limit(Some("50%")).unwrap();
            assert_eq!(b, ram / 2);
        }
    }

    #[test]
    fn points_strings() {
        let p = parse_points("0,0,0.5; 0.1,-0.1,0.6,2").unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p[1].position, [0.1, -0.1, 0.6]);
        assert_eq!(p[1].albedo, 2.0);
        for bad in ["", "0,0", "0,0,-1", "0,0,1,-1", "x,0,1"] {
            assert!(parse_points(bad).is_err(), "{bad}");
        }
    }
}
