//! What `simulate`, `reconstruct`, `info` and `demo` share: flag values (depths, points, memory,
//! threads), the progress bar, the letters scene and the volume summaries (MIP, peak, EXR).

use std::fs;
use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use ndarray::{Array2, Array3, Axis, s};
use nlos_cli::io::capture::{
    self as capture_io, CaptureFile, CaptureMeta, ReadOptions, TimeUnit, TimeValue,
};
use nlos_cli::io::exr;
use nlos_cli::io::layout::{Geometry, Orientation};
use nlos_core::analysis::targets::LetterTarget;
use nlos_core::transient::capture::{AlbedoPlane, CaptureShape, Scatterer, SimScene};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    DEFAULT_MEMORY_LIMIT, Depths, ReconMethod, ReconOptions, ReconstructionPlan, set_global_threads,
};
use nlos_core::{Grid1, Grid2};
use serde::Serialize;

use crate::args::{CaptureFlags, ReconMethodArg, UnitArg};
use crate::report::human_bytes;

/// Default `--max-memory`: this percentage of the total RAM (`MemTotal` of `/proc/meminfo`).
pub const DEFAULT_MEMORY_PERCENT: f64 = 75.0;

/// A flag value for messages: plain for ordinary magnitudes, exponent notation otherwise
/// (1e300 is not printed with 300 digits).
pub(crate) fn num(v: f64) -> String {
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

impl From<UnitArg> for TimeUnit {
    fn from(u: UnitArg) -> Self {
        match u {
            UnitArg::M => TimeUnit::Metres,
            UnitArg::S => TimeUnit::Seconds,
        }
    }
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
pub(crate) fn note_capture_input(path: &Path) {
    nlos_cli::io::atomic::note_input("the input capture", path);
    let side = capture_io::sidecar_path(path);
    if side != path {
        nlos_cli::io::atomic::note_input("the input capture's JSON sidecar", &side);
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
pub(crate) fn parse_xyz(flag: &str, text: &str) -> Result<[f64; 3]> {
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

/// EXR of a volume: one layer per depth named `z=<depth>m`, rows flipped so that viewers (which
/// show row 0 at the top) show +y up.
pub fn write_volume_exr(path: &Path, volume: &Array3<f32>, depths: &[f64]) -> Result<()> {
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
    exr::write_exr_layers(path, nx, ny, &layers)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// nlos info

/// The read options of `--bin-width` / `--unit` and the size limit; checks that `path` exists.
pub(crate) fn read_options(path: &Path, flags: &CaptureFlags, max: u64) -> Result<ReadOptions> {
    let bin_width = match (flags.bin_width, flags.unit) {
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
    let geometry = match (flags.wall_size, flags.width, flags.spacing) {
        (Some(v), _, _) => Some(Geometry::WallSize(v)),
        (_, Some(v), _) => Some(Geometry::HalfWidth(v)),
        (_, _, Some(v)) => Some(Geometry::Spacing(v)),
        _ => None,
    }
    .map(|g| g.checked().map_err(|e| anyhow!("invalid {e}")))
    .transpose()?;
    if let Some(v) = &flags.var
        && v.trim().is_empty()
    {
        bail!("invalid --var '{v}': name the variable that holds the counts");
    }
    if fs::metadata(path).is_err() {
        bail!("{}: no such file", path.display());
    }
    Ok(ReadOptions {
        bin_width,
        max_bytes: max,
        var: flags.var.clone(),
        geometry,
        orientation: Orientation {
            transpose: flags.transpose,
            flip_x: flags.flip_x,
            flip_y: flags.flip_y,
        },
        positions: flags.positions.clone(),
        lasers: flags.lasers.clone(),
        indices: match (&flags.indices, &flags.grid) {
            (Some(i), Some(g)) => Some((i.clone(), parse_grid(g)?)),
            _ => None,
        },
    })
}

/// `--grid N1xN2`: two whole numbers >= 1.
fn parse_grid(g: &str) -> Result<[usize; 2]> {
    let bad =
        || anyhow!("invalid --grid '{g}': expected N1xN2, two whole numbers >= 1 (e.g. 64x64)");
    let (a, b) = g.split_once(['x', 'X']).ok_or_else(bad)?;
    let (a, b): (usize, usize) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if a == 0 || b == 0 {
        return Err(bad());
    }
    Ok([a, b])
}

/// Reads a capture's counts once, for a command that needs them before it plans: the
/// metadata first (headers only) and the memory check of reading, unless the layout's metadata
/// needs the counts' file anyway (a flattened scan, read whole and bounded by `opts.max_bytes`),
/// then the counts.
pub(crate) fn read_counts(path: &Path, opts: &ReadOptions, limit: u64) -> Result<CaptureFile> {
    if !opts.meta_reads_counts() {
        capture_io::read_capture_meta(path, opts)?.check_read_memory(path, limit)?;
    }
    Ok(capture_io::read_capture(path, opts)?)
}

/// The warnings among a capture's notes (what its reader assumed or left unused), each naming
/// the file, printed unless `quiet`: said before anything runs.
pub(crate) fn capture_warnings(name: &str, notes: &[String], quiet: bool) -> Vec<String> {
    let w: Vec<String> = capture_io::warnings(notes)
        .map(|w| format!("{name}: {w}"))
        .collect();
    if !quiet {
        for x in &w {
            crate::term::warn(x);
        }
    }
    w
}

/// Refuses a central wavelength shorter than two time bins of the capture: its frequency would
/// lie above the time axis' Nyquist frequency, and nothing of the capture would be kept.
pub(crate) fn check_wavelength_bins(wavelength_m: f64, meta: &CaptureMeta) -> Result<()> {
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
pub(crate) fn check_trim(n: usize, nt: usize) -> Result<()> {
    if n >= nt {
        bail!("invalid --trim-bins {n}: must be < the number of time bins ({nt})");
    }
    Ok(())
}

/// A plan for the capture described by `meta` (no counts needed).
pub(crate) fn plan_for(
    meta: &CaptureMeta,
    pulse: &Pulse,
    depths: Depths,
    options: &ReconOptions,
) -> nlos_core::Result<ReconstructionPlan> {
    let shape = CaptureShape {
        grid: meta.wall,
        nt: meta.shape[2],
        t0_m: meta.t0_m,
        bin_m: meta.bin_m,
        acquisition: meta.acquisition,
    };
    ReconstructionPlan::for_capture_shape(&shape, pulse, depths, options)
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
