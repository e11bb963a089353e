//! Capture files (tal / Zaragoza HDF5, LCT / f-k MAT, NPY with a JSON sidecar) read into one raw
//! capture value, [`CaptureFile`], which converts to `nlos_core::transient::capture::Transient`.
//!
//! [`read_capture`] dispatches on the file's content, not its extension: MAT v5 header text,
//! the HDF5 signature `\x89HDF\r\n\x1a\n` (read with the `hdf5` feature, otherwise an error saying
//! to rebuild with `--features hdf5`), or the NPY magic `\x93NUMPY` (with its sidecar).
//!
//! ## Layout
//! `CaptureFile::data` has shape `(ny, nx, nt)`, row-major: element `[i, j, b]` is the count at
//! wall point `(x_j, y_i)` of `CaptureFile::wall` in time bin `b`, centred on the optical path
//! `t0_m + b·bin_m` (m). This is the layout of `Transient`.
//!
//! ## MAT captures (LCT, f-k and other releases)
//! The counts: the variable [`ReadOptions::var`] (`--var`), else the first of
//! [`MAT_DATA_VARS`] present (`rect_data`, `meas`, `data`, `sig`, `sig_in`, `transient`,
//! `counts`, `sub_Sig`), else the file's only 3-D numeric variable; MATLAB size `(N1, N2, nt)`.
//! The wall: `width` (half the side of the scanned square, m) or `wall_size` / `wallSize` (the
//! side, m), or the flags of [`ReadOptions::geometry`] (`--width`, `--wall-size`, `--spacing`,
//! used over the file's own value with a warning where they differ); without either, an error
//! that names the flags. Confocal, grid `N1 × N2` of spacing `2·width/(N−1)` centred on 0 (the
//! LCT code's `linspace(-width, width, N)`). The bin width: the first of
//! [`layout::TIME_NAMES`] present — `bin_resolution`, `deltat`, `deltaT` (s), `timeRes`,
//! `time_res`, `bin_width` (seconds or picoseconds, inferred from the value and warned about:
//! [`layout::infer_time`]), `bin_m` (m of optical path) — or [`ReadOptions::bin_width`]
//! (`--bin-width`, used over the file's value with a warning where they differ); without
//! either, the LCT default of 4 ps ([`LCT_DEFAULT_BIN_S`]) with a warning. Small variables whose
//! names look like a time or a size and that were not used are named in a warning
//! ([`layout::unused_scalars`]). Warnings are notes that start with [`WARNING_PREFIX`]
//! ([`warnings`]).
//!
//! Orientation: MATLAB index 1 is x and index 2 is y, both reversed:
//! `data[iy, ix, b] = rect_data(N1 − ix, N2 − iy, b + 1)` (1-based MATLAB indices on the right).
//! This makes the array, displayed with x to the right and y **up** (row `ny − 1` at the top),
//! look like the LCT reference code's "front view" (`imagesc` of `max(vol, [], 1)` after its
//! `vol(:, :, end:-1:1)` flip and `permute(rect_data, [3 2 1])`), in which the letter S of
//! `lct_data_diffuse_s.mat` reads correctly. (Displayed with row 0 at the top, it is upside
//! down.)
//!
//! ## NPY + JSON sidecar
//! `capture.npy`: float32, float64 or (u)int8/16/32 (any byte order, C or Fortran order; read
//! with the crate's one NPY parser, see [`crate::io::npy`]) of shape `(ny, nx, nt)` in the layout
//! above. Its sidecar is the same path with extension `.json`:
//! ```json
//! {
//!   "wall": { "nx": 64, "ny": 64, "spacing_m": 0.0111, "center_m": [0.0, 0.0] },
//!   "time": { "unit": "m", "t0": 0.0, "bin": 0.0012 },
//!   "acquisition": "confocal",
//!   "notes": ["free text"]
//! }
//! ```
//! - `wall.spacing_m` (square cells) or both `wall.dx_m` and `wall.dy_m` (m, > 0); `center_m`
//!   `[x, y]` (m, optional, default `[0, 0]`); `nx`, `ny` must match the array.
//! - `time.unit` is `"m"` (optical path) or `"s"` (seconds, converted with c); `t0` optional
//!   (default 0), `bin` > 0.
//! - `acquisition` is `"confocal"` or `{ "laser_m": [x, y, z] }` (m, wall frame, z = 0 on the
//!   wall).
//! - `notes` optional. Unknown keys are errors (they are most likely typos).
//!
//! Flattened scans: counts `(P, nt)` with a position per measurement ([`flat_from_mat`],
//! `--positions`) or a 1-based linear index into an `N1 × N2` scan ([`indexed_from_mat`],
//! `--indices` with `--grid`).
//!
//! ## Orientation flags
//! [`ReadOptions::orientation`] (`--transpose`, `--flip-x`, `--flip-y`, in that order) applies
//! to every format after its reader's own mapping: see [`layout::Orientation`]. The shape, wall
//! and laser reported are those after it.
//!
//! [`write_npy_capture`] writes both files atomically (float32, `t0`/`bin` in metres).
//! [`write_capture`] writes either NPY + JSON or (feature `hdf5`) a tal HDF5 file.

use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

use ndarray::{Array3, Axis};
use nlos_core::transient::capture::{Acquisition, C_M_PER_S, Transient};
use nlos_core::{Grid1, Grid2, NlosError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::io::layout::{
    self, AMBIGUOUS_TIME_NAMES, Geometry, HALF_WIDTH_NAMES, Orientation, TIME_NAMES,
    WALL_SIZE_NAMES,
};
use crate::io::mat::{self, MatError, MatFile};
use crate::io::npy;

/// LCT's default bin width (s): `bin_resolution = 4e-12` in the LCT reference code.
pub const LCT_DEFAULT_BIN_S: f64 = 4e-12;
/// Default cap on the bytes a capture's samples may occupy as f32 (16 GiB).
pub const DEFAULT_MAX_BYTES: u64 = 16 << 30;
/// NPY magic bytes.
const NPY_MAGIC: &[u8; 6] = b"\x93NUMPY";

/// Everything that can go wrong reading or writing a capture. Messages name the file.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// The file could not be read or written.
    #[error("{}: {op}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What we were doing.
        op: &'static str,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The MAT reader failed.
    #[error(transparent)]
    Mat(#[from] MatError),
    /// The NPY writer failed.
    #[error(transparent)]
    Npy(#[from] npy::NpyError),
    /// The file is readable but its content is not a valid capture of its format.
    #[error("{}: {format}: {detail}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The format name (e.g. `LCT MAT`).
        format: &'static str,
        /// What is wrong and what is expected.
        detail: String,
    },
    /// A parameter of the file that the numerics refuse (out of range, empty, mismatched).
    #[error("{}: {source}", path.display())]
    Core {
        /// The file.
        path: PathBuf,
        /// The core's error.
        #[source]
        source: NlosError,
    },
    /// A valid layout or operation this reader or writer does not handle (an irregular wall,
    /// writing a read-only format), with what is handled.
    #[error("{}: unsupported: {format}: {detail}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// The format name (e.g. `tal HDF5`), or the operation.
        format: &'static str,
        /// What is not handled and what is.
        detail: String,
    },
    /// An HDF5 file in a build without the `hdf5` feature.
    #[error(
        "{}: this is an HDF5 file (tal / Zaragoza capture or MAT v7.3); HDF5 support is not \
         compiled in: rebuild with `cargo build --features hdf5` (needs the system libhdf5, e.g. \
         apt install libhdf5-dev)",
        path.display()
    )]
    NoHdf5 {
        /// The file.
        path: PathBuf,
    },
    /// The content matches no known capture format.
    #[error(
        "{}: unknown capture format (first bytes {magic:?}); accepted: MAT v5 (LCT / f-k), HDF5 \
         (tal, Zaragoza), NPY + JSON sidecar",
        path.display()
    )]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// Its first bytes.
        magic: Vec<u8>,
    },
}

/// Unit of a time value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TimeUnit {
    /// Metres of optical path.
    #[serde(rename = "m")]
    Metres,
    /// Seconds.
    #[serde(rename = "s")]
    Seconds,
}

/// A time value with its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeValue {
    /// The value, in `unit`.
    pub value: f64,
    /// Its unit.
    pub unit: TimeUnit,
}

impl TimeValue {
    /// The value in metres of optical path (seconds × c).
    pub fn metres(self) -> f64 {
        match self.unit {
            TimeUnit::Metres => self.value,
            TimeUnit::Seconds => self.value * C_M_PER_S,
        }
    }
}

/// Where the time axis of a capture came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeSource {
    /// Stored in the file.
    File,
    /// Given by the caller ([`ReadOptions::bin_width`]).
    Flag,
    /// A documented default of the format (e.g. LCT's 4 ps).
    Default,
}

/// The file formats read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum CaptureFormat {
    /// LCT / f-k migration MATLAB captures (`rect_data` / `meas`, `width`).
    LctMat,
    /// NPY array with a JSON sidecar.
    NpyJson,
    /// HDF5 written by tal (`H`, `H_format`, …).
    TalHdf5,
    /// HDF5 of the Zaragoza NLOS dataset (`data`, `cameraGridPositions`, …).
    ZaragozaHdf5,
}

impl CaptureFormat {
    /// A short human name.
    pub fn name(self) -> &'static str {
        match self {
            CaptureFormat::LctMat => "LCT MAT",
            CaptureFormat::NpyJson => "NPY + JSON",
            CaptureFormat::TalHdf5 => "tal HDF5",
            CaptureFormat::ZaragozaHdf5 => "Zaragoza HDF5",
        }
    }
}

impl fmt::Display for CaptureFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Options of [`read_capture`]: what the caller says the file holds (issue 13).
#[derive(Debug, Clone, PartialEq)]
pub struct ReadOptions {
    /// The bin width (`--bin-width`): used where the file has none, and over the file's own
    /// value where it has one (a differing value is warned about).
    pub bin_width: Option<TimeValue>,
    /// Largest capture accepted, in bytes of f32 samples (memory estimate before allocating).
    pub max_bytes: u64,
    /// The variable holding the counts (`--var`; MAT files): otherwise the first of
    /// [`MAT_DATA_VARS`] present, else the file's only 3-D numeric variable.
    pub var: Option<String>,
    /// The wall geometry (`--wall-size`, `--width`, `--spacing`): used where the file has none
    /// and over the file's own (warned about where it differs); HDF5 files give their wall's
    /// positions, and the flags are ignored there with a warning.
    pub geometry: Option<Geometry>,
    /// `--transpose`, `--flip-x`, `--flip-y`, applied to the capture as read.
    pub orientation: Orientation,
    /// `--positions NAME` (MAT files): the variable of per-measurement wall positions `(P, 2|3)`
    /// (m) of a flattened scan whose counts are `(P, nt)`; see [`flat_from_mat`].
    pub positions: Option<String>,
    /// `--indices NAME` with `--grid N1xN2` (MAT files): the variable of 1-based linear
    /// indices into an `N1 × N2` scan (MATLAB order) of a flattened scan whose counts are
    /// `(P, nt)`; see [`indexed_from_mat`].
    pub indices: Option<(String, [usize; 2])>,
    /// `--lasers NAME` (MAT files, with `positions` the sensor points): the variable of
    /// per-measurement laser spots `(P, 2|3)` (m) of a paired capture; see [`pairs_from_mat`].
    pub lasers: Option<String>,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            bin_width: None,
            max_bytes: DEFAULT_MAX_BYTES,
            var: None,
            geometry: None,
            orientation: Orientation::default(),
            positions: None,
            indices: None,
            lasers: None,
        }
    }
}

impl ReadOptions {
    /// Whether the metadata of this layout needs the counts' file read whole: a flattened scan
    /// (`positions`, `indices`), whose grid comes from its variables' values.
    pub fn meta_reads_counts(&self) -> bool {
        self.positions.is_some() || self.indices.is_some()
    }
}

/// Notes that start with this are warnings: the CLI prints them (and lists them in its report's
/// warnings) as well as keeping them in the notes.
pub const WARNING_PREFIX: &str = "warning: ";

/// The warnings among `notes` (see [`WARNING_PREFIX`]), without the prefix.
pub fn warnings(notes: &[String]) -> impl Iterator<Item = &str> {
    notes.iter().filter_map(|n| n.strip_prefix(WARNING_PREFIX))
}

/// Adds a warning to `notes` (see [`WARNING_PREFIX`]).
pub fn warn(notes: &mut Vec<String>, message: impl std::fmt::Display) {
    notes.push(format!("{WARNING_PREFIX}{message}"));
}

/// A capture as read from a file, before validation into a `Transient`.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureFile {
    /// Counts, shape `(ny, nx, nt)` (see the module docs).
    pub data: Array3<f32>,
    /// The wall grid (m), shape `(ny, nx)`.
    pub wall: Grid2,
    /// Optical path of bin 0's centre (m).
    pub t0_m: f64,
    /// Bin width in optical path (m).
    pub bin_m: f64,
    /// Where the bin width came from.
    pub time_source: TimeSource,
    /// Confocal, or the laser spot (m, wall frame).
    pub acquisition: Acquisition,
    /// The format read.
    pub format: CaptureFormat,
    /// Free-form notes (defaults used, axes mapped, values ignored).
    pub notes: Vec<String>,
}

/// Everything about a capture but its counts, as [`read_capture_meta`] reads it from a file's
/// headers (and [`CaptureFile::meta`] from a capture read whole).
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureMeta {
    /// The format.
    pub format: CaptureFormat,
    /// `[ny, nx, nt]` of the counts once read (the layout of [`CaptureFile::data`]).
    pub shape: [usize; 3],
    /// The wall grid (m), shape `(ny, nx)`.
    pub wall: Grid2,
    /// Optical path of bin 0's centre (m).
    pub t0_m: f64,
    /// Bin width in optical path (m).
    pub bin_m: f64,
    /// Where the bin width came from.
    pub time_source: TimeSource,
    /// Confocal, or the laser spot (m, wall frame).
    pub acquisition: Acquisition,
    /// The same notes as reading the whole capture gives.
    pub notes: Vec<String>,
    /// Estimated peak memory (bytes) of reading the counts with [`read_capture`]: the f32 counts
    /// plus what the format's reader holds besides them (file bytes, decoded variables, grid
    /// positions, one read block).
    pub read_bytes: u64,
    /// The array the counts come from, for messages (e.g. `dataset 'H' of shape [...]`).
    pub data_source: String,
}

impl CaptureMeta {
    /// Bytes of the counts as f32.
    pub fn data_bytes(&self) -> u64 {
        self.shape
            .iter()
            .fold(4u64, |a, &d| a.saturating_mul(d as u64))
    }

    /// Refuses, before anything is read, a capture whose reading ([`Self::read_bytes`]) would
    /// exceed `limit` bytes; `path` names the file.
    pub fn check_read_memory(&self, path: &Path, limit: u64) -> Result<(), CaptureError> {
        if self.read_bytes > limit {
            let [ny, nx, nt] = self.shape;
            return Err(CaptureError::Invalid {
                path: path.to_path_buf(),
                format: self.format.name(),
                detail: format!(
                    "{} is a capture of {ny} x {nx} points x {nt} bins needing about {} bytes \
                     ({}) to read (counts {} bytes as f32 and what the reader holds besides \
                     them), above the memory limit of {limit} bytes ({}); refused before \
                     reading it",
                    self.data_source,
                    self.read_bytes,
                    human_bytes(self.read_bytes),
                    self.data_bytes(),
                    human_bytes(limit)
                ),
            });
        }
        Ok(())
    }

    /// A summary for `nlos info`, with the memory estimate for `n_depths` planes;
    /// `total_counts` when the counts were read.
    pub fn describe(&self, n_depths: usize, total_counts: Option<f64>) -> CaptureSummary {
        let [ny, nx, nt] = self.shape;
        let g = &self.wall;
        let last = self.t0_m + (nt.max(1) - 1) as f64 * self.bin_m;
        let (laser_m, acq) = match self.acquisition {
            Acquisition::Confocal => (None, "confocal"),
            Acquisition::NonConfocal { laser } => (Some(laser), "non-confocal"),
        };
        CaptureSummary {
            format: self.format.name().to_string(),
            shape: self.shape,
            wall: WallSummary {
                nx,
                ny,
                dx_m: g.x.spacing(),
                dy_m: g.y.spacing(),
                center_m: [g.x.center(), g.y.center()],
                x_range_m: [g.x.start(), g.x.coord(g.x.len() - 1)],
                y_range_m: [g.y.start(), g.y.coord(g.y.len() - 1)],
            },
            time: TimeSummary {
                nt,
                bin_m: self.bin_m,
                bin_s: self.bin_m / C_M_PER_S,
                range_m: [self.t0_m, last],
                depth_range_m: [self.t0_m / 2.0, last / 2.0],
                source: self.time_source,
            },
            acquisition: acq.to_string(),
            laser_m,
            total_counts,
            data_bytes: self.data_bytes(),
            read_bytes: self.read_bytes,
            n_depths,
            reconstruction_bytes: reconstruction_bytes(ny, nx, nt, n_depths),
            notes: self.notes.clone(),
        }
    }
}

/// A byte count for messages (binary units, one decimal).
fn human_bytes(b: u64) -> String {
    const U: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < U.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{v:.1} {}", U[u])
}

/// A serialisable summary of a capture, for `nlos info FILE`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaptureSummary {
    /// Format name.
    pub format: String,
    /// Data shape `[ny, nx, nt]`.
    pub shape: [usize; 3],
    /// Wall grid.
    pub wall: WallSummary,
    /// Time axis.
    pub time: TimeSummary,
    /// `"confocal"` or `"non-confocal"`.
    pub acquisition: String,
    /// Laser spot (m), non-confocal only.
    pub laser_m: Option<[f64; 3]>,
    /// Sum of all counts; `None` when the counts were not read (`nlos info` without
    /// `--counts`).
    pub total_counts: Option<f64>,
    /// Bytes of the counts as f32.
    pub data_bytes: u64,
    /// Estimated peak memory of reading the counts (bytes), see [`CaptureMeta::read_bytes`].
    pub read_bytes: u64,
    /// Number of depths the estimate below assumes.
    pub n_depths: usize,
    /// Estimated memory of a reconstruction into `n_depths` planes (bytes), see
    /// [`reconstruction_bytes`].
    pub reconstruction_bytes: u64,
    /// Notes from the reader.
    pub notes: Vec<String>,
}

/// Wall part of a [`CaptureSummary`] (all lengths in m).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WallSummary {
    /// Samples along x.
    pub nx: usize,
    /// Samples along y.
    pub ny: usize,
    /// Spacing along x (m).
    pub dx_m: f64,
    /// Spacing along y (m).
    pub dy_m: f64,
    /// Centre `[x, y]` (m).
    pub center_m: [f64; 2],
    /// First and last sample x (m).
    pub x_range_m: [f64; 2],
    /// First and last sample y (m).
    pub y_range_m: [f64; 2],
}

/// Time part of a [`CaptureSummary`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimeSummary {
    /// Number of bins.
    pub nt: usize,
    /// Bin width (m of optical path).
    pub bin_m: f64,
    /// Bin width (s).
    pub bin_s: f64,
    /// Centre of bin 0 and of the last bin (m of optical path).
    pub range_m: [f64; 2],
    /// Confocal depth range `range_m / 2` (m); for a non-confocal capture the same halving is
    /// only a rough depth scale.
    pub depth_range_m: [f64; 2],
    /// Where the bin width came from.
    pub source: TimeSource,
}

/// Estimated peak memory (bytes) of a phasor-field reconstruction of an `(ny, nx, nt)` capture
/// into `n_depths` planes:
/// `4·n_depths·ny·nx` (f32 intensity volume) `+ 16·(nt/2 + 1)·ny·nx` (complex128 phasor planes
/// `P(s, ω)`, all kept frequencies at most `nt/2 + 1`) `+ 3·16·(2ny)·(2nx)` (zero-padded FFT
/// convolution buffers: input, kernel spectrum, output). An upper bound for one worker; more
/// workers add one padded buffer set each.
pub fn reconstruction_bytes(ny: usize, nx: usize, nt: usize, n_depths: usize) -> u64 {
    let plane = (ny as u64).saturating_mul(nx as u64);
    let volume = plane.saturating_mul(n_depths as u64).saturating_mul(4);
    let phasor = plane.saturating_mul(nt as u64 / 2 + 1).saturating_mul(16);
    let padded = plane.saturating_mul(4).saturating_mul(16 * 3);
    volume.saturating_add(phasor).saturating_add(padded)
}

impl CaptureFile {
    /// Validates and converts into a `Transient` (finite counts, shape matching the grid, …).
    pub fn into_transient(self) -> nlos_core::Result<Transient> {
        Transient::new(
            self.data,
            self.wall,
            self.t0_m,
            self.bin_m,
            self.acquisition,
        )
    }

    /// The metadata of this capture (`read_bytes`: the f32 counts; `data_source`: the array
    /// of counts).
    pub fn meta(&self) -> CaptureMeta {
        let (ny, nx, nt) = self.data.dim();
        let shape = [ny, nx, nt];
        CaptureMeta {
            format: self.format,
            shape,
            wall: self.wall,
            t0_m: self.t0_m,
            bin_m: self.bin_m,
            time_source: self.time_source,
            acquisition: self.acquisition,
            notes: self.notes.clone(),
            read_bytes: shape.iter().fold(4u64, |a, &d| a.saturating_mul(d as u64)),
            data_source: format!("the counts of shape {shape:?}"),
        }
    }

    /// A summary for `nlos info`, with the memory estimate for `n_depths` planes and the total
    /// counts ([`CaptureMeta::describe`] of [`Self::meta`]).
    pub fn describe(&self, n_depths: usize) -> CaptureSummary {
        let total = self.data.iter().map(|&v| v as f64).sum();
        self.meta().describe(n_depths, Some(total))
    }
}

/// The formats [`detect`] recognises from a file's first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Detected {
    /// MAT v5 (or v7.3) header text.
    Mat,
    /// HDF5 signature at byte 0.
    Hdf5,
    /// NPY magic.
    Npy,
}

/// Recognises a capture file from its first bytes (at least 20 are needed for MAT).
pub fn detect(head: &[u8]) -> Option<Detected> {
    if head.starts_with(mat::HDF5_SIGNATURE) {
        Some(Detected::Hdf5)
    } else if head.starts_with(NPY_MAGIC) {
        Some(Detected::Npy)
    } else if mat::looks_like_mat(head) {
        Some(Detected::Mat)
    } else {
        None
    }
}

/// The length of the regular file at `path` (symlinks followed), or an error when it is a
/// FIFO, socket, device or directory: opening a FIFO blocks until a writer comes and a device
/// may never end, so inputs must be regular files. Opens nothing.
pub fn regular_file_len(path: &Path) -> std::io::Result<u64> {
    use std::os::unix::fs::FileTypeExt;
    let m = fs::metadata(path)?;
    let t = m.file_type();
    if t.is_file() {
        return Ok(m.len());
    }
    let kind = if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_char_device() || t.is_block_device() {
        "a device"
    } else {
        "not a regular file"
    };
    Err(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!("{kind}: inputs must be regular files (copy the data to a file first)"),
    ))
}

/// [`regular_file_len`] as a [`CaptureError`] (`op`: what we were doing).
pub(crate) fn check_regular_op(path: &Path, op: &'static str) -> Result<u64, CaptureError> {
    regular_file_len(path).map_err(|source| CaptureError::Io {
        path: path.to_path_buf(),
        op,
        source,
    })
}

pub(crate) fn check_regular(path: &Path) -> Result<u64, CaptureError> {
    check_regular_op(path, "cannot read")
}

/// The format of the regular file at `path` from its first bytes (refusing anything that is
/// not a regular file before opening it).
pub(crate) fn detect_file(path: &Path) -> Result<Detected, CaptureError> {
    use std::io::Read;
    check_regular(path)?;
    let mut head = Vec::with_capacity(32);
    fs::File::open(path)
        .and_then(|f| f.take(32).read_to_end(&mut head))
        .map_err(|source| CaptureError::Io {
            path: path.to_path_buf(),
            op: "cannot read",
            source,
        })?;
    detect(&head).ok_or_else(|| CaptureError::UnknownFormat {
        path: path.to_path_buf(),
        magic: head.into_iter().take(8).collect(),
    })
}

/// Reads a capture file of any supported format, recognised by content (see the module docs).
/// Refuses anything that is not a regular file before opening it.
pub fn read_capture(path: &Path, opts: &ReadOptions) -> Result<CaptureFile, CaptureError> {
    let detected = detect_file(path)?;
    check_var(path, detected, opts)?;
    let mut c = match detected {
        Detected::Mat => {
            // The reader holds each variable (as f32 or f64) besides the capture: bound it too.
            let m = mat::read_mat_limited(path, opts.max_bytes)?;
            if opts.positions.is_some() {
                flat_from_mat(&m, path, opts)
            } else if opts.indices.is_some() {
                indexed_from_mat(&m, path, opts)
            } else {
                lct_from_mat(&m, path, opts)
            }
        }
        Detected::Npy => read_npy_capture(path, opts),
        Detected::Hdf5 => read_hdf5(path, opts),
    }?;
    if detected == Detected::Hdf5 {
        geometry_ignored(&mut c.notes, opts);
    }
    let o = opts.orientation;
    if !o.is_identity() {
        let data = std::mem::take(&mut c.data);
        c.data = o.data(data);
        (c.wall, c.acquisition) = o.wall(c.wall, c.acquisition);
        c.notes.push(format!("orientation: {}", o.describe()));
    }
    Ok(c)
}

/// A per-wall-point array (`--t0-shifts`, `--mask`: `flag` names it in messages) for a capture
/// of wall shape `[ny, nx]` (as read, after the orientation flags): `source` is an NPY file
/// (`*.npy`) of that shape, in that orientation, or the name of a variable of the MAT file
/// `input` of MATLAB size `(N1, N2)` mapped onto the wall as the counts of a gridded MAT capture
/// are (`c[iy, ix] = A(N1 - ix, N2 - iy)`, then the orientation flags). Values as stored, finite.
pub fn read_wall_array(
    input: &Path,
    opts: &ReadOptions,
    flag: &str,
    source: &str,
    wall: [usize; 2],
) -> Result<ndarray::Array2<f64>, CaptureError> {
    let invalid = |path: &Path, format: &'static str, detail: String| CaptureError::Invalid {
        path: path.to_path_buf(),
        format,
        detail,
    };
    let is_npy = source.to_ascii_lowercase().ends_with(".npy");
    // Where a problem with the values lies: the NPY file, or the MAT variable's file.
    let at = if is_npy { Path::new(source) } else { input };
    let a = if is_npy {
        let path = Path::new(source);
        let len = check_regular(path)?;
        if len > opts.max_bytes {
            return Err(invalid(
                path,
                "NPY",
                format!("{len} bytes: above the memory limit"),
            ));
        }
        let bytes = fs::read(path).map_err(|source| CaptureError::Io {
            path: path.to_path_buf(),
            op: "cannot read the per-point array",
            source,
        })?;
        // Real dtypes in any byte order, read in f64 (complex values are refused below).
        let (c, _) = npy::parse_complex(&bytes, source)?;
        if c.iter().any(|v| v.im != 0.0) {
            return Err(invalid(
                path,
                "NPY",
                format!("{flag}: the array must be real"),
            ));
        }
        c.mapv(|v| v.re)
            .into_dimensionality::<ndarray::Ix2>()
            .map_err(|_| {
                invalid(
                    path,
                    "NPY",
                    format!("{flag}: the array must be 2-D (ny, nx) = {wall:?}"),
                )
            })?
    } else {
        if detect_file(input)? != Detected::Mat
            || opts.positions.is_some()
            || opts.indices.is_some()
        {
            return Err(invalid(
                input,
                "capture",
                format!(
                    "{flag} {source}: a variable name is read from a gridded MAT capture; \
                     for other files give an NPY file (ny, nx) in the capture's orientation"
                ),
            ));
        }
        let m = mat::read_mat_limited(input, opts.max_bytes)?;
        let var = m.find(source).ok_or_else(|| {
            lct_invalid(
                input,
                format!("{flag} {source}: no numeric variable of that name"),
            )
        })?;
        let d = var.data.shape().to_vec();
        let [n1, n2] = d[..] else {
            return Err(lct_invalid(
                input,
                format!("{flag} {source} has MATLAB size {d:?}; expected (N1, N2)"),
            ));
        };
        let values = var.data.to_f64();
        let a3 = ndarray::Array3::from_shape_fn((n2, n1, 1), |(iy, ix, _)| {
            values[[n1 - 1 - ix, n2 - 1 - iy]]
        });
        let a3 = opts.orientation.data(a3);
        a3.index_axis_move(ndarray::Axis(2), 0)
    };
    if a.dim() != (wall[0], wall[1]) {
        return Err(CaptureError::Core {
            path: at.to_path_buf(),
            source: NlosError::ShapeMismatch {
                what: "per-point array (--t0-shifts, --mask) (ny, nx) vs the capture's wall",
                expected: wall.to_vec(),
                got: a.shape().to_vec(),
            },
        });
    }
    if let Some(v) = a.iter().find(|v| !v.is_finite()) {
        return Err(invalid(
            at,
            "capture",
            format!("{flag} {source}: a value is {v}; all must be finite"),
        ));
    }
    Ok(a)
}

/// `--var` and `--positions` name variables of a MAT file; the other formats have one array of
/// counts.
fn check_var(path: &Path, detected: Detected, opts: &ReadOptions) -> Result<(), CaptureError> {
    if let Some(l) = &opts.lasers {
        return Err(CaptureError::Unsupported {
            path: path.to_path_buf(),
            format: "MAT paired capture",
            detail: format!(
                "--lasers {l}: a paired capture (a laser spot per measurement) is not a gridded \
                 capture; it is read by io::pairs::read_pairs, as nlos reconstruct does"
            ),
        });
    }
    let format = match detected {
        Detected::Mat => return Ok(()),
        Detected::Npy => "NPY + JSON",
        Detected::Hdf5 => "HDF5",
    };
    let refuse = |detail: String| {
        Err(CaptureError::Unsupported {
            path: path.to_path_buf(),
            format,
            detail,
        })
    };
    let flat = opts
        .positions
        .as_ref()
        .map(|p| format!("--positions {p}"))
        .or_else(|| opts.indices.as_ref().map(|(i, _)| format!("--indices {i}")));
    if let Some(p) = flat {
        return refuse(format!(
            "{p}: flattened scans are read from MAT files only so far (an NPY capture is a (ny, \
             nx, nt) grid; tal HDF5 gives its positions itself)"
        ));
    }
    match &opts.var {
        Some(v) => refuse(format!(
            "--var {v}: the variable is chosen by name in MAT files only; this format holds one \
             array of counts (NPY) or names it itself (tal 'H', Zaragoza 'data')"
        )),
        None => Ok(()),
    }
}

/// HDF5 files give the wall's positions: a geometry flag is not used, and said so.
fn geometry_ignored(notes: &mut Vec<String>, opts: &ReadOptions) {
    if let Some(g) = opts.geometry {
        warn(
            notes,
            format!(
                "{} ignored: the HDF5 file gives the wall's positions",
                g.describe()
            ),
        );
    }
}

/// Reads everything about a capture but its counts (see [`CaptureMeta`]), without reading the
/// array of counts: for NPY the header (at most [`MAX_NPY_HEADER_BYTES`]) and the sidecar, whose
/// recorded NPY length is checked against the file's; for MAT the variables' array headers
/// ([`mat::read_mat_headers`]: a compressed element is inflated only as far as its header); for
/// HDF5 the dataspaces, the scalar datasets and the grid positions (the wall grid). The counts'
/// declared size is not checked against `opts.max_bytes` (see
/// [`CaptureMeta::check_read_memory`]); what the metadata reader itself reads is.
/// The metadata equals [`CaptureFile::meta`] of [`read_capture`] on the same file, but for
/// `read_bytes` and `data_source`.
pub fn read_capture_meta(path: &Path, opts: &ReadOptions) -> Result<CaptureMeta, CaptureError> {
    let detected = detect_file(path)?;
    check_var(path, detected, opts)?;
    let mut m = match detected {
        // A flattened scan's grid comes from its positions' values: the file is read.
        Detected::Mat if opts.meta_reads_counts() => {
            let m = mat::read_mat_limited(path, opts.max_bytes)?;
            let c = if opts.positions.is_some() {
                flat_from_mat(&m, path, opts)?
            } else {
                indexed_from_mat(&m, path, opts)?
            };
            Ok(c.meta())
        }
        Detected::Mat => {
            let h = mat::read_mat_headers(path)?;
            lct_meta(&h, path, opts)
        }
        Detected::Npy => read_npy_meta(path, opts),
        Detected::Hdf5 => read_hdf5_meta(path, opts),
    }?;
    if detected == Detected::Hdf5 {
        geometry_ignored(&mut m.notes, opts);
    }
    let o = opts.orientation;
    if !o.is_identity() {
        m.shape = o.shape(m.shape);
        (m.wall, m.acquisition) = o.wall(m.wall, m.acquisition);
        m.notes.push(format!("orientation: {}", o.describe()));
    }
    Ok(m)
}

#[cfg(feature = "hdf5")]
fn read_hdf5(path: &Path, opts: &ReadOptions) -> Result<CaptureFile, CaptureError> {
    crate::io::hdf5::read_hdf5_capture(path, opts)
}

#[cfg(not(feature = "hdf5"))]
fn read_hdf5(path: &Path, _opts: &ReadOptions) -> Result<CaptureFile, CaptureError> {
    Err(CaptureError::NoHdf5 {
        path: path.to_path_buf(),
    })
}

#[cfg(feature = "hdf5")]
fn read_hdf5_meta(path: &Path, opts: &ReadOptions) -> Result<CaptureMeta, CaptureError> {
    crate::io::hdf5::read_hdf5_meta(path, opts)
}

#[cfg(not(feature = "hdf5"))]
fn read_hdf5_meta(path: &Path, _opts: &ReadOptions) -> Result<CaptureMeta, CaptureError> {
    Err(CaptureError::NoHdf5 {
        path: path.to_path_buf(),
    })
}

/// Checks the f32 size of a `(ny, nx, nt)` capture against `max_bytes`.
pub(crate) fn check_size(
    path: &Path,
    shape: [usize; 3],
    max_bytes: u64,
) -> Result<(), CaptureError> {
    let needed = shape
        .iter()
        .try_fold(4u64, |acc, &d| acc.checked_mul(d as u64))
        .unwrap_or(u64::MAX);
    if needed > max_bytes {
        return Err(CaptureError::Core {
            path: path.to_path_buf(),
            source: NlosError::TooLarge {
                what: "capture counts (f32)",
                needed_bytes: needed,
                limit_bytes: max_bytes,
            },
        });
    }
    Ok(())
}

/// The first non-finite sample, as an error naming its `(iy, ix, b)` index and the file
/// ([`nlos_core::transient::capture::check_finite3`], the check the core repeats on the capture).
pub(crate) fn check_finite(path: &Path, data: &Array3<f32>) -> Result<(), CaptureError> {
    nlos_core::transient::capture::check_finite3("capture counts (iy, ix, bin)", data.view())
        .map_err(|source| CaptureError::Core {
            path: path.to_path_buf(),
            source,
        })
}

/// Resolves the bin width: file value, else flag, else `default_s` (seconds) if given.
pub(crate) fn resolve_bin(
    from_file: Option<TimeValue>,
    opts: &ReadOptions,
    default_s: Option<f64>,
    notes: &mut Vec<String>,
) -> Option<(f64, TimeSource)> {
    match (from_file, opts.bin_width) {
        (Some(f), Some(fl)) => {
            if (fl.metres() - f.metres()).abs() > 1e-9 * f.metres().abs() {
                warn(
                    notes,
                    format!(
                        "--bin-width ({} m of optical path) used over the file's {} m",
                        fl.metres(),
                        f.metres()
                    ),
                );
            }
            Some((fl.metres(), TimeSource::Flag))
        }
        (Some(f), None) => Some((f.metres(), TimeSource::File)),
        (None, Some(fl)) => Some((fl.metres(), TimeSource::Flag)),
        (None, None) => default_s.map(|s| {
            warn(
                notes,
                format!(
                    "no bin width in the file (none of {}): using the format default {} ps ({} m \
                     of optical path); pass the real value with --bin-width and --unit if it \
                     differs",
                    TIME_NAMES.join(", "),
                    s * 1e12,
                    s * C_M_PER_S
                ),
            );
            (s * C_M_PER_S, TimeSource::Default)
        }),
    }
}

/// The capture variable of a MAT file without `--var`: the first of these present (LCT, f-k,
/// and the names other releases use), else the file's only 3-D numeric variable.
pub const MAT_DATA_VARS: [&str; 8] = [
    "rect_data",
    "meas",
    "data",
    "sig",
    "sig_in",
    "transient",
    "counts",
    "sub_Sig",
];

/// The metadata of an LCT / f-k confocal capture from the array headers of a MAT file (see the
/// module docs for the variables, defaults and orientation). `path` is used in messages.
pub fn lct_meta(
    h: &mat::MatHeaders,
    path: &Path,
    opts: &ReadOptions,
) -> Result<CaptureMeta, CaptureError> {
    let var = lct_data_var(h, path, opts)?;
    let (n1, n2, nt) = (var.dims[0], var.dims[1], var.dims[2]);
    let mut notes = Vec::new();
    let mut used = vec![var.name.as_str()];
    let (geometry, w_name) = lct_geometry(h, path, opts, n1, n2, &mut notes)?;
    used.extend(w_name);
    let (file_bin, bin_name) = lct_file_bin(h, path, &mut notes)?;
    used.extend(bin_name);
    let (bin_m, time_source) = resolve_bin(file_bin, opts, Some(LCT_DEFAULT_BIN_S), &mut notes)
        .expect("a default is given");
    if let Some(s) = file_bin
        && s.unit == TimeUnit::Seconds
        && !(1e-13..=1e-9).contains(&s.value)
    {
        notes.push(format!(
            "bin width {} s is outside the usual 0.1 ps .. 1 ns of SPAD captures: check its unit",
            s.value
        ));
    }
    for w in layout::unused_scalars(
        h.arrays
            .iter()
            .filter_map(|a| Some((a.name.as_str(), a.values.as_deref()?))),
        &used,
    ) {
        warn(&mut notes, w);
    }
    let wall = geometry.wall(n2, n1).map_err(|source| CaptureError::Core {
        path: path.to_path_buf(),
        source,
    })?;
    notes.push(format!(
        "'{}' ({}) mapped as data[iy, ix, t] = {}(N1-ix, N2-iy, t+1): MATLAB axis 1 = x, axis 2 \
         = y, both reversed; view with y up",
        var.name,
        var.class.name(),
        var.name
    ));
    notes.push(format!(
        "confocal; wall {n1} x {n2} points spanning {}..{} m along x, {}..{} m along y",
        wall.x.start(),
        wall.x.coord(n1 - 1),
        wall.y.start(),
        wall.y.coord(n2 - 1)
    ));
    let counts = (n1 as u64)
        .saturating_mul(n2 as u64)
        .saturating_mul(nt as u64)
        .saturating_mul(4);
    Ok(CaptureMeta {
        format: CaptureFormat::LctMat,
        shape: [n2, n1, nt],
        wall,
        t0_m: 0.0,
        bin_m,
        time_source,
        acquisition: Acquisition::Confocal,
        notes,
        // While parsing: the file's bytes, the largest inflated element and the decoded (f64)
        // variables; then the decoded variables and the f32 capture built from them.
        read_bytes: h
            .file_bytes
            .saturating_add(h.largest_inflated)
            .max(counts)
            .saturating_add(h.decoded_bytes()),
        data_source: format!(
            "variable '{}' ({}) of size {:?}",
            var.name,
            var.class.name(),
            var.dims
        ),
    })
}

/// An LCT MAT file that is not a capture as read.
fn lct_invalid(path: &Path, detail: String) -> CaptureError {
    CaptureError::Invalid {
        path: path.to_path_buf(),
        format: "LCT MAT",
        detail,
    }
}

/// The value of a variable of exactly one value.
fn single_value(v: &mat::MatArrayHeader) -> Option<f64> {
    match v.values.as_deref() {
        Some(&[x]) => Some(x),
        _ => None,
    }
}

/// The capture variable: `--var`, else the first of [`MAT_DATA_VARS`] present, else the only
/// 3-D numeric variable; of 3 non-empty axes.
fn lct_data_var<'h>(
    h: &'h mat::MatHeaders,
    path: &Path,
    opts: &ReadOptions,
) -> Result<&'h mat::MatArrayHeader, CaptureError> {
    let listing = || {
        h.arrays
            .iter()
            .map(|v| format!("{} {:?}", v.name, v.dims))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let var = match &opts.var {
        Some(name) => h.find(name).ok_or_else(|| {
            lct_invalid(
                path,
                format!(
                    "--var {name}: no numeric variable of that name; present: [{}]",
                    listing()
                ),
            )
        })?,
        None => match MAT_DATA_VARS.iter().find_map(|n| h.find(n)) {
            Some(v) => v,
            None => {
                let three: Vec<&mat::MatArrayHeader> =
                    h.arrays.iter().filter(|v| v.dims.len() == 3).collect();
                match three.as_slice() {
                    [only] => *only,
                    _ => {
                        return Err(lct_invalid(
                            path,
                            format!(
                                "no capture variable: none of {} is present{}; name it with \
                                 --var (numeric variables present: [{}])",
                                MAT_DATA_VARS.join(", "),
                                if three.is_empty() {
                                    ", nor any 3-D variable"
                                } else {
                                    ", and several are 3-D"
                                },
                                listing()
                            ),
                        ));
                    }
                }
            }
        },
    };
    if var.dims.len() != 3 || var.dims.contains(&0) {
        return Err(lct_invalid(
            path,
            format!(
                "'{}' has shape {:?}; expected 3 non-empty axes (x, y, t)",
                var.name, var.dims
            ),
        ));
    }
    Ok(var)
}

/// One finite value > 0 of the variable `n`, if present (an error names it otherwise).
fn positive_scalar(h: &mat::MatHeaders, path: &Path, n: &str) -> Result<Option<f64>, CaptureError> {
    match h.find(n) {
        None => Ok(None),
        Some(v) => match single_value(v) {
            Some(x) if x.is_finite() && x > 0.0 => Ok(Some(x)),
            _ => Err(lct_invalid(
                path,
                format!(
                    "'{n}' must be one finite value > 0, got {:?} ({} values)",
                    v.values
                        .as_deref()
                        .map_or(&[][..], |x| &x[..x.len().min(4)]),
                    v.count()
                ),
            )),
        },
    }
}

/// The geometry of the `n1 × n2` scan and the variable it came from: `--wall-size` / `--width`
/// / `--spacing` (over the file's own, warned about where the spacings differ), else `width`
/// (half side) or `wall_size` / `wallSize` (full side), else an error that names the flags. A
/// size gives both axes the same extent (the LCT code's `linspace(-width, width, N)` per axis);
/// a spacing gives both axes that spacing.
fn lct_geometry(
    h: &mat::MatHeaders,
    path: &Path,
    opts: &ReadOptions,
    n1: usize,
    n2: usize,
    notes: &mut Vec<String>,
) -> Result<(Geometry, Option<&'static str>), CaptureError> {
    let mut file = None;
    for n in HALF_WIDTH_NAMES {
        if let Some(w) = positive_scalar(h, path, n)? {
            file = Some((Geometry::HalfWidth(w), n));
            break;
        }
    }
    if file.is_none() {
        for n in WALL_SIZE_NAMES {
            if let Some(s) = positive_scalar(h, path, n)? {
                file = Some((Geometry::WallSize(s), n));
                break;
            }
        }
    }
    match (opts.geometry, file) {
        (Some(g), Some((f, name))) => {
            let differs = [n1, n2].iter().any(|&n| {
                let (a, b) = (g.spacing(n), f.spacing(n));
                (a - b).abs() > 1e-9 * b
            });
            if differs {
                warn(
                    notes,
                    format!(
                        "{} (spacing {} x {} m) used over the file's '{name}' (spacing {} x {} \
                         m)",
                        g.describe(),
                        g.spacing(n1),
                        g.spacing(n2),
                        f.spacing(n1),
                        f.spacing(n2)
                    ),
                );
            }
            Ok((g, Some(name)))
        }
        (Some(g), None) => Ok((g, None)),
        (None, Some((f, name))) => Ok((f, Some(name))),
        (None, None) => Err(lct_invalid(
            path,
            format!(
                "no wall size: none of {} (half the side of the scanned square, m) or {} (the \
                 side) is in the file; give it with --width, --wall-size or --spacing (m)",
                HALF_WIDTH_NAMES.join(", "),
                WALL_SIZE_NAMES.join(", ")
            ),
        )),
    }
}

/// The file's bin width, if it gives one, and the variable it came from: the first of
/// [`TIME_NAMES`] present (seconds; the unit of [`AMBIGUOUS_TIME_NAMES`] inferred and noted;
/// `bin_m` in metres), each one finite value > 0.
fn lct_file_bin(
    h: &mat::MatHeaders,
    path: &Path,
    notes: &mut Vec<String>,
) -> Result<(Option<TimeValue>, Option<&'static str>), CaptureError> {
    for n in TIME_NAMES {
        let Some(v) = positive_scalar(h, path, n)? else {
            continue;
        };
        if n == "bin_m" {
            return Ok((
                Some(TimeValue {
                    value: v,
                    unit: TimeUnit::Metres,
                }),
                Some(n),
            ));
        }
        let seconds = if AMBIGUOUS_TIME_NAMES.contains(&n) {
            let Some((s, said)) = layout::infer_time(n, v) else {
                return Err(lct_invalid(
                    path,
                    format!(
                        "'{n}' = {v} is neither a bin width in seconds (1e-13 .. 1e-8) nor in \
                         picoseconds (0.1 .. 1e5): give the bin width with --bin-width and --unit"
                    ),
                ));
            };
            warn(notes, said);
            s
        } else {
            v
        };
        return Ok((
            Some(TimeValue {
                value: seconds,
                unit: TimeUnit::Seconds,
            }),
            Some(n),
        ));
    }
    Ok((None, None))
}

/// The counts `(P, nt)` or `(nt, P)` of a flattened scan: [`ReadOptions::var`], else the first
/// of [`MAT_DATA_VARS`] present. `what` names the layout and its `P` source in messages.
struct FlatCounts<'m> {
    var: &'m mat::MatVariable,
    /// Its values as f64.
    values: std::borrow::Cow<'m, ndarray::ArrayD<f64>>,
    nt: usize,
    time_last: bool,
}

impl<'m> FlatCounts<'m> {
    fn find(
        m: &'m MatFile,
        path: &Path,
        opts: &ReadOptions,
        p: usize,
        what: &str,
    ) -> Result<Self, CaptureError> {
        let var = match &opts.var {
            Some(v) => m.find(v),
            None => MAT_DATA_VARS.iter().find_map(|n| m.find(n)),
        }
        .ok_or_else(|| {
            lct_invalid(
                path,
                format!("no counts variable for the {what}: name it with --var (counts of shape (P, nt))"),
            )
        })?;
        let ds = var.data.shape();
        let (nt, time_last) = match ds {
            [a, b] if *a == p => (*b, true),
            [a, b] if *b == p => (*a, false),
            _ => {
                return Err(lct_invalid(
                    path,
                    format!(
                        "'{}' has shape {ds:?}; the {what}'s counts are (P, nt) with P = {p}",
                        var.name
                    ),
                ));
            }
        };
        Ok(Self {
            var,
            values: var.data.to_f64(),
            nt,
            time_last,
        })
    }

    /// Measurement `i`'s count in bin `b`.
    fn at(&self, i: usize, b: usize) -> f64 {
        if self.time_last {
            self.values[[i, b]]
        } else {
            self.values[[b, i]]
        }
    }
}

/// The bin width of a MAT capture whose layout the flags name (the file's, the flag's, or LCT's
/// default, noted), and a warning for each time- or size-like scalar neither it nor `used`
/// took.
fn mat_bin_and_unused(
    m: &MatFile,
    path: &Path,
    opts: &ReadOptions,
    used: &[&str],
    notes: &mut Vec<String>,
) -> Result<(f64, TimeSource), CaptureError> {
    let headers = m.headers(0);
    let (file_bin, bin_name) = lct_file_bin(&headers, path, notes)?;
    let (bin_m, time_source) =
        resolve_bin(file_bin, opts, Some(LCT_DEFAULT_BIN_S), notes).expect("a default is given");
    let mut used = used.to_vec();
    used.extend(bin_name);
    for w in layout::unused_scalars(
        headers
            .arrays
            .iter()
            .filter_map(|a| Some((a.name.as_str(), a.values.as_deref()?))),
        &used,
    ) {
        warn(notes, w);
    }
    Ok((bin_m, time_source))
}

/// What a flattened scan's readers share once the counts are on the grid: the bin width, the
/// unused-variable and fill-fraction warnings, and the confocal capture.
fn finish_flat(
    m: &MatFile,
    path: &Path,
    opts: &ReadOptions,
    grid: (Array3<f32>, Grid2, usize),
    used: &[&str],
    mut notes: Vec<String>,
) -> Result<CaptureFile, CaptureError> {
    let (data, wall, p) = grid;
    check_finite(path, &data)?;
    let (bin_m, time_source) = mat_bin_and_unused(m, path, opts, used, &mut notes)?;
    let cells = data.dim().0 * data.dim().1;
    if p < cells {
        warn(
            &mut notes,
            format!(
                "{} of the {cells} grid points have no measurement (fill fraction {:.4}): they \
                 are absent, with zero counts (an absent measurement adds nothing to the \
                 phasor-field sums)",
                cells - p,
                p as f64 / cells as f64
            ),
        );
    }
    Ok(CaptureFile {
        data,
        wall,
        t0_m: 0.0,
        bin_m,
        time_source,
        acquisition: Acquisition::Confocal,
        format: CaptureFormat::LctMat,
        notes,
    })
}

/// The points `(P, 2)` or `(P, 3)` (x, y[, z] in m, or transposed; z = 0 for two columns) of
/// the MAT variable `name` that the flag `flag` names, every coordinate finite; with the
/// variable and its column count.
fn mat_points<'m>(
    m: &'m MatFile,
    path: &Path,
    flag: &str,
    name: &str,
) -> Result<(&'m mat::MatVariable, Vec<[f64; 3]>, usize), CaptureError> {
    let var = m.find(name).ok_or_else(|| {
        let names: Vec<String> = m
            .variables
            .iter()
            .map(|v| format!("{} {:?}", v.name, v.data.shape()))
            .collect();
        lct_invalid(
            path,
            format!(
                "{flag} {name}: no numeric variable of that name; present: [{}]",
                names.join(", ")
            ),
        )
    })?;
    let ps = var.data.shape();
    let (p, k, coords_first) = match ps {
        [p, k] if (*k == 2 || *k == 3) && *p != *k => (*p, *k, false),
        [k, p] if *k == 2 || *k == 3 => (*p, *k, true),
        _ => {
            return Err(lct_invalid(
                path,
                format!(
                    "{flag} {name} has shape {ps:?}; expected (P, 2) or (P, 3): x, y[, z] in \
                     metres per measurement"
                ),
            ));
        }
    };
    let values = var.data.to_f64();
    let coord = |i: usize, c: usize| match (c < k, coords_first) {
        (false, _) => 0.0,
        (true, true) => values[[c, i]],
        (true, false) => values[[i, c]],
    };
    let points: Vec<[f64; 3]> = (0..p)
        .map(|i| [coord(i, 0), coord(i, 1), coord(i, 2)])
        .collect();
    if let Some(v) = points.iter().flatten().find(|v| !v.is_finite()) {
        return Err(lct_invalid(
            path,
            format!("{flag} {name}: a coordinate is {v}; all must be finite (m)"),
        ));
    }
    Ok((var, points, k))
}

/// A flattened scan from a MAT file (`--positions`, issue 13): the counts `(P, nt)` (or
/// `(nt, P)`) of [`ReadOptions::var`] (or the first of [`MAT_DATA_VARS`] present) and the wall
/// positions `(P, 2)` or `(P, 3)` (x, y[, z] in m; or transposed) of the variable `--positions`
/// names, placed on the regular grid the positions span (spacing: the smallest gap between
/// distinct coordinates; every position must lie on it). Grid points without a measurement are
/// absent: their counts are zero, which is what an absent measurement adds to the phasor-field
/// sums, and the fill fraction is warned about. Confocal; the bin width as for other MAT files.
/// No reversal of axes: `data[iy, ix, b]` is the measurement at `(x_ix, y_iy)`.
pub fn flat_from_mat(
    m: &MatFile,
    path: &Path,
    opts: &ReadOptions,
) -> Result<CaptureFile, CaptureError> {
    let pos_name = opts.positions.as_deref().unwrap_or_default();
    let (pos, points, k) = mat_points(m, path, "--positions", pos_name)?;
    let p = points.len();
    let coord = |i: usize, c: usize| points[i][c];
    let counts = FlatCounts::find(m, path, opts, p, "flattened scan")?;
    let (data_var, nt) = (counts.var, counts.nt);
    let ds = data_var.data.shape();
    let mut notes = Vec::new();
    let xs: Vec<f64> = (0..p).map(|i| coord(i, 0)).collect();
    let ys: Vec<f64> = (0..p).map(|i| coord(i, 1)).collect();
    if k == 3 {
        let zs: Vec<f64> = (0..p).map(|i| coord(i, 2)).collect();
        let (zl, zh) = zs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &z| {
                (a.min(z), b.max(z))
            });
        let extent = xs
            .iter()
            .chain(&ys)
            .fold(0.0f64, |a, &v| a.max(v.abs()))
            .max(1e-3);
        if zh - zl > 1e-6 * extent {
            return Err(CaptureError::Unsupported {
                path: path.to_path_buf(),
                format: "MAT flattened scan",
                detail: format!(
                    "--positions {pos_name}: z spans {zl}..{zh} m; only a planar wall (one z) is \
                     handled"
                ),
            });
        }
        notes.push(format!(
            "wall positions' z = {zl} m (planar) taken as the wall plane"
        ));
    }
    let invalid = |d: String| lct_invalid(path, format!("--positions {pos_name}: {d}"));
    let (x0, dx0, nx) = nlos_core::transient::pairs::regular_axis(&xs, None).map_err(invalid)?;
    let (y0, dy, ny) =
        nlos_core::transient::pairs::regular_axis(&ys, Some(dx0)).map_err(invalid)?;
    let dx = if nx == 1 { dy } else { dx0 };
    let cells = (nx as u64).saturating_mul(ny as u64);
    if cells > 64 * p as u64 {
        return Err(invalid(format!(
            "the positions span a {nx} x {ny} grid for {p} measurements (fill below 1/64): not \
             a regular grid scan"
        )));
    }
    check_size(path, [ny, nx, nt], opts.max_bytes)?;
    let mut data = Array3::<f32>::zeros((ny, nx, nt));
    let mut seen = ndarray::Array2::<bool>::from_elem((ny, nx), false);
    for i in 0..p {
        let ix = ((xs[i] - x0) / dx).round() as usize;
        let iy = ((ys[i] - y0) / dy).round() as usize;
        if seen[[iy, ix]] {
            return Err(invalid(format!(
                "measurements {i} and an earlier one share the position ({}, {}) m",
                xs[i], ys[i]
            )));
        }
        seen[[iy, ix]] = true;
        for b in 0..nt {
            data[[iy, ix, b]] = counts.at(i, b) as f32;
        }
    }
    if let Some(g) = opts.geometry {
        warn(
            &mut notes,
            format!("{} ignored: the positions give the wall", g.describe()),
        );
    }
    let core = |source: NlosError| CaptureError::Core {
        path: path.to_path_buf(),
        source,
    };
    let wall = Grid2::new(
        Grid1::new(nx, dx, x0 + 0.5 * (nx - 1) as f64 * dx).map_err(core)?,
        Grid1::new(ny, dy, y0 + 0.5 * (ny - 1) as f64 * dy).map_err(core)?,
    );
    notes.push(format!(
        "flattened scan: '{}' {ds:?} placed by '{pos_name}' on a {nx} x {ny} grid at {dx} x {dy} \
         m (x {x0}.., y {y0}..); confocal",
        data_var.name
    ));
    finish_flat(
        m,
        path,
        opts,
        (data, wall, p),
        &[data_var.name.as_str(), pos.name.as_str()],
        notes,
    )
}

/// A paired capture from a MAT file (`--lasers`, issue 13): the counts `(P, nt)` (or `(nt, P)`)
/// of [`ReadOptions::var`] (or the first of [`MAT_DATA_VARS`] present), the sensor points of
/// `--positions` and the laser spots of `--lasers`, `(P, 2|3)` each (m; z = 0 for two
/// columns); the bin width as for other MAT files; t0 = 0 (times start at the wall).
pub fn pairs_from_mat(
    m: &MatFile,
    path: &Path,
    opts: &ReadOptions,
) -> Result<crate::io::pairs::PairsFile, CaptureError> {
    let (Some(sensor_name), Some(laser_name)) = (opts.positions.as_deref(), opts.lasers.as_deref())
    else {
        return Err(lct_invalid(
            path,
            "--lasers needs --positions: the sensor point of each measurement".into(),
        ));
    };
    let (svar, sensors, _) = mat_points(m, path, "--positions", sensor_name)?;
    let (lvar, lasers, _) = mat_points(m, path, "--lasers", laser_name)?;
    if lasers.len() != sensors.len() {
        return Err(lct_invalid(
            path,
            format!(
                "--lasers {laser_name} has {} points and --positions {sensor_name} {}: one laser \
                 spot and one sensor point per measurement",
                lasers.len(),
                sensors.len()
            ),
        ));
    }
    let p = sensors.len();
    let counts = FlatCounts::find(m, path, opts, p, "paired capture")?;
    let nt = counts.nt;
    check_size(path, [1, p, nt], opts.max_bytes)?;
    let data = ndarray::Array2::from_shape_fn((p, nt), |(i, b)| counts.at(i, b) as f32);
    let mut notes = vec![format!(
        "paired capture: '{}' ({p} measurements x {nt} bins), sensor points '{}', laser spots \
         '{}'",
        counts.var.name, svar.name, lvar.name
    )];
    if let Some(g) = opts.geometry {
        warn(
            &mut notes,
            format!("{} ignored: the positions give the wall", g.describe()),
        );
    }
    if !opts.orientation.is_identity() {
        warn(
            &mut notes,
            format!(
                "{} ignored: a paired capture's points are used as given",
                opts.orientation.describe()
            ),
        );
    }
    let used = [
        counts.var.name.as_str(),
        svar.name.as_str(),
        lvar.name.as_str(),
    ];
    let (bin_m, time_source) = mat_bin_and_unused(m, path, opts, &used, &mut notes)?;
    let capture =
        nlos_core::transient::pairs::PairedCapture::new(data, lasers, sensors, 0.0, bin_m)
            .map_err(|source| CaptureError::Core {
                path: path.to_path_buf(),
                source,
            })?;
    Ok(crate::io::pairs::PairsFile {
        capture,
        format: CaptureFormat::LctMat,
        time_source,
        notes,
    })
}

/// A flattened scan addressed by an index list (`--indices NAME --grid N1xN2`, issue 13): the
/// counts `(P, nt)` (or `(nt, P)`) of [`ReadOptions::var`] (or the first of [`MAT_DATA_VARS`]
/// present) and `P` 1-based linear indices into an `N1 × N2` scan in MATLAB's column-major
/// order, each measurement placed where the `(N1, N2, nt)` array it was cut from would put it
/// (the LCT orientation of the module docs: `data[iy, ix] = A(N1 − ix, N2 − iy)`). The wall and
/// the bin width as for any MAT capture (`width` / `wall_size` or the geometry flags); grid
/// points without a measurement are absent, with zero counts, and the fill fraction is warned
/// about. Confocal.
pub fn indexed_from_mat(
    m: &MatFile,
    path: &Path,
    opts: &ReadOptions,
) -> Result<CaptureFile, CaptureError> {
    let (idx_name, [n1, n2]) = opts.indices.clone().unwrap_or_default();
    let idx = m.find(&idx_name).ok_or_else(|| {
        lct_invalid(
            path,
            format!("--indices {idx_name}: no numeric variable of that name"),
        )
    })?;
    let p = idx.data.len();
    let counts = FlatCounts::find(m, path, opts, p, "indexed scan")?;
    let (data_var, nt) = (counts.var, counts.nt);
    let ds = data_var.data.shape();
    let cells = n1.saturating_mul(n2);
    check_size(path, [n2, n1, nt], opts.max_bytes)?;
    let mut notes = Vec::new();
    let headers = m.headers(0);
    let (geometry, size_name) = lct_geometry(&headers, path, opts, n1, n2, &mut notes)?;
    let mut data = Array3::<f32>::zeros((n2, n1, nt));
    let mut seen = vec![false; cells];
    for (i, &v) in idx.data.to_f64().iter().enumerate() {
        if !(v.fract() == 0.0 && v >= 1.0 && v <= cells as f64) {
            return Err(lct_invalid(
                path,
                format!(
                    "--indices {idx_name}: entry {i} is {v}; indices are whole numbers 1..={cells} \
                     (1-based, into the {n1} x {n2} --grid)"
                ),
            ));
        }
        let k = v as usize - 1;
        if seen[k] {
            return Err(lct_invalid(
                path,
                format!("--indices {idx_name}: index {v} appears twice"),
            ));
        }
        seen[k] = true;
        let (i1, i2) = (k % n1, k / n1);
        let (ix, iy) = (n1 - 1 - i1, n2 - 1 - i2);
        for b in 0..nt {
            data[[iy, ix, b]] = counts.at(i, b) as f32;
        }
    }
    let wall = geometry.wall(n2, n1).map_err(|source| CaptureError::Core {
        path: path.to_path_buf(),
        source,
    })?;
    notes.push(format!(
        "indexed scan: '{}' {ds:?} placed by the 1-based indices '{idx_name}' into a {n1} x {n2} \
         grid in the LCT orientation (data[iy, ix] = A(N1-ix, N2-iy)); confocal",
        data_var.name
    ));
    let mut used = vec![data_var.name.as_str(), idx.name.as_str()];
    used.extend(size_name);
    finish_flat(m, path, opts, (data, wall, p), &used, notes)
}

/// The LCT counts `data[iy, ix, b] = A[n1-1-ix, n2-1-iy, b]` (module docs: orientation) as
/// f32, from `A` `(n1, n2, nt)` as the MAT reader decodes it (column-major: each bin's plane
/// is contiguous). Each output row `iy` (`n1` points of `nt` bins, contiguous) is one parallel
/// task, transposed in tiles of 16 bins by 64 points: a tile reads 16 runs of points and
/// writes 64 runs of bins. Measured on the real capture's shape (64 × 64 × 2048, uint16,
/// medians of 9): 13.8 ms, against 18.1 ms for tiles of 64 by 64 and 36-37 ms for the former
/// serial tiles of 16 bins across all points. Any other layout is taken element by element.
fn lct_counts<A: Copy + Sync>(
    a: &ndarray::ArrayD<A>,
    f32_of: impl Fn(A) -> f32 + Sync,
) -> Array3<f32> {
    const BINS: usize = 16;
    const POINTS: usize = 64;
    let (n1, n2, nt) = (a.shape()[0], a.shape()[1], a.shape()[2]);
    // Reversed axes `(nt, n2, n1)` are in standard order exactly when `A` is column-major.
    let rev = a.view().reversed_axes();
    let Some(src) = rev.as_slice() else {
        return Array3::from_shape_fn((n2, n1, nt), |(iy, ix, b)| {
            f32_of(a[[n1 - 1 - ix, n2 - 1 - iy, b]])
        });
    };
    let np = n1 * n2;
    let mut out = vec![0.0f32; np * nt];
    out.par_chunks_mut((n1 * nt).max(1))
        .enumerate()
        .for_each(|(iy, slab)| {
            // Point ix of this row is entry `last - ix` of each bin's plane.
            let last = (n2 - 1 - iy) * n1 + n1 - 1;
            for b0 in (0..nt).step_by(BINS) {
                let nb = BINS.min(nt - b0);
                for ix0 in (0..n1).step_by(POINTS) {
                    for ix in ix0..n1.min(ix0 + POINTS) {
                        let p = last - ix;
                        let run = &mut slab[ix * nt + b0..ix * nt + b0 + nb];
                        for (j, d) in run.iter_mut().enumerate() {
                            *d = f32_of(src[(b0 + j) * np + p]);
                        }
                    }
                }
            }
        });
    Array3::from_shape_vec((n2, n1, nt), out).expect("n2 · n1 · nt values")
}

/// Builds an LCT / f-k confocal capture from the variables of a MAT file (see the module docs
/// for the variables, defaults and orientation; [`lct_meta`] of the same variables). `path` is
/// used in messages.
pub fn lct_from_mat(
    m: &MatFile,
    path: &Path,
    opts: &ReadOptions,
) -> Result<CaptureFile, CaptureError> {
    let headers = m.headers(0);
    let meta = lct_meta(&headers, path, opts)?;
    let name = lct_data_var(&headers, path, opts)?.name.clone();
    let var = m.find(&name).expect("lct_meta found it");
    let shape = var.data.shape();
    let (n1, n2, nt) = (shape[0], shape[1], shape[2]);
    // The f32 capture is built while the decoded variables are held.
    let held: u64 = m
        .variables
        .iter()
        .map(|v| v.data.held_bytes())
        .fold(0u64, u64::saturating_add);
    check_size(path, [n2, n1, nt], opts.max_bytes)?;
    let needed = held.saturating_add((n1 as u64) * (n2 as u64) * (nt as u64) * 4);
    if needed > opts.max_bytes {
        return Err(CaptureError::Core {
            path: path.to_path_buf(),
            source: NlosError::TooLarge {
                what: "the capture counts (f32) besides the decoded MAT variables",
                needed_bytes: needed,
                limit_bytes: opts.max_bytes,
            },
        });
    }
    let data = match &var.data {
        mat::MatValues::U16(a) => lct_counts(a, f32::from),
        mat::MatValues::F32(a) => lct_counts(a, |v| v),
        mat::MatValues::F64(a) => lct_counts(a, |v| v as f32),
    };
    // Counts stored as uint16 are finite.
    if !matches!(var.data, mat::MatValues::U16(_)) {
        check_finite(path, &data)?;
    }
    Ok(CaptureFile {
        data,
        wall: meta.wall,
        t0_m: meta.t0_m,
        bin_m: meta.bin_m,
        time_source: meta.time_source,
        acquisition: meta.acquisition,
        format: meta.format,
        notes: meta.notes,
    })
}

// ---------------------------------------------------------------------------------------------
// NPY + JSON sidecar

/// Largest JSON sidecar read (bytes).
const MAX_SIDECAR_BYTES: u64 = 16 << 20;

/// The sidecar path of an NPY capture: same path, extension `.json`.
pub fn sidecar_path(npy_path: &Path) -> PathBuf {
    npy_path.with_extension("json")
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Sidecar {
    wall: SidecarWall,
    time: SidecarTime,
    acquisition: SidecarAcq,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    notes: Vec<String>,
    /// The NPY file this sidecar was written with (optional: hand-written sidecars omit it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    npy: Option<SidecarNpy>,
}

/// Size and checksum of the NPY written beside a sidecar, so that a reader can tell a pair that
/// does not belong together (a run killed between the two renames, two writers at once, a
/// capture copied over another one's NPY).
#[derive(Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
struct SidecarNpy {
    /// Length of the NPY file (bytes).
    bytes: u64,
    /// 64-bit FNV-1a of the NPY file's bytes over 64-bit words ([`fnv1a64`]), 16 lower-case
    /// hex digits.
    fnv1a64: String,
}

impl SidecarNpy {
    fn of(bytes: &[u8]) -> Self {
        Self {
            bytes: bytes.len() as u64,
            fnv1a64: format!("{:016x}", fnv1a64(bytes)),
        }
    }
}

/// 64-bit FNV-1a (Fowler–Noll–Vo) folded over little-endian 64-bit words (then the last
/// 0–7 bytes one by one): eight times fewer multiplies than the byte-wise hash, so checking a
/// 512 MiB capture costs a fraction of a second. Not cryptographic: it tells files apart.
fn fnv1a64(bytes: &[u8]) -> u64 {
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut words = bytes.chunks_exact(8);
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for w in &mut words {
        let v = u64::from_le_bytes(w.try_into().expect("chunks of 8"));
        h = (h ^ v).wrapping_mul(PRIME);
    }
    for &b in words.remainder() {
        h = (h ^ u64::from(b)).wrapping_mul(PRIME);
    }
    h
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SidecarWall {
    nx: usize,
    ny: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spacing_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    dx_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    dy_m: Option<f64>,
    #[serde(default)]
    center_m: [f64; 2],
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SidecarTime {
    unit: TimeUnit,
    #[serde(default)]
    t0: f64,
    bin: f64,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(untagged)]
enum SidecarAcq {
    Name(String),
    Laser { laser_m: [f64; 3] },
}

/// Largest NPY header the metadata reader accepts (bytes; numpy itself refuses headers above
/// 10 000 bytes unless told otherwise).
pub const MAX_NPY_HEADER_BYTES: usize = 1 << 20;

/// The text of the JSON sidecar of `npy_path`, refusing a non-regular or oversized file.
pub(crate) fn read_sidecar(npy_path: &Path) -> Result<String, CaptureError> {
    let side = sidecar_path(npy_path);
    let side_len = check_regular_op(&side, "cannot read the JSON sidecar of the NPY capture")?;
    if side_len > MAX_SIDECAR_BYTES {
        return Err(CaptureError::Invalid {
            path: side.clone(),
            format: "NPY + JSON",
            detail: format!(
                "the sidecar is {side_len} bytes; a capture's JSON sidecar is a few hundred \
                 (valid range: <= {MAX_SIDECAR_BYTES} bytes)"
            ),
        });
    }
    fs::read_to_string(&side).map_err(|source| CaptureError::Io {
        path: side.clone(),
        op: "cannot read the JSON sidecar of the NPY capture",
        source,
    })
}

/// Reads `capture.npy` and its sidecar `capture.json` (see the module docs for the schema).
pub fn read_npy_capture(npy_path: &Path, opts: &ReadOptions) -> Result<CaptureFile, CaptureError> {
    let text = read_sidecar(npy_path)?;
    let npy_len = check_regular(npy_path)?;
    // The file's bytes are held while the f32 array is decoded: both count against the limit.
    if npy_len > opts.max_bytes {
        return Err(CaptureError::Core {
            path: npy_path.to_path_buf(),
            source: NlosError::TooLarge {
                what: "NPY capture file (read whole before decoding)",
                needed_bytes: npy_len,
                limit_bytes: opts.max_bytes,
            },
        });
    }
    let bytes = fs::read(npy_path).map_err(|source| CaptureError::Io {
        path: npy_path.to_path_buf(),
        op: "cannot read",
        source,
    })?;
    parse_npy_capture(&bytes, &text, npy_path, opts)
}

/// The metadata of `capture.npy` with its sidecar (see [`read_capture_meta`]): the sidecar, the
/// NPY header (the first bytes of the file, at most [`MAX_NPY_HEADER_BYTES`]) and the file's
/// length, which must be the header's plus the data's the shape declares (and the sidecar's
/// record of it, when present). The data is not read, nor its checksum verified.
pub fn read_npy_meta(npy_path: &Path, opts: &ReadOptions) -> Result<CaptureMeta, CaptureError> {
    use std::io::Read;
    let text = read_sidecar(npy_path)?;
    let npy_len = check_regular(npy_path)?;
    let want = npy_len.min(MAX_NPY_HEADER_BYTES as u64);
    let mut head = Vec::with_capacity(want as usize);
    fs::File::open(npy_path)
        .and_then(|f| f.take(want).read_to_end(&mut head))
        .map_err(|source| CaptureError::Io {
            path: npy_path.to_path_buf(),
            op: "cannot read",
            source,
        })?;
    parse_npy_meta(&head, npy_len, &text, npy_path, opts)
}

/// Same as [`read_npy_meta`], from the first bytes of the NPY file (`head`, at least its
/// header, or all of a shorter file), the file's length and the sidecar's text.
pub fn parse_npy_meta(
    head: &[u8],
    npy_len: u64,
    sidecar_json: &str,
    npy_path: &Path,
    opts: &ReadOptions,
) -> Result<CaptureMeta, CaptureError> {
    let sc = parse_sidecar(sidecar_json, npy_path, opts)?;
    if let Some(want) = &sc.npy
        && want.bytes != npy_len
    {
        return Err(CaptureError::Invalid {
            path: sidecar_path(npy_path),
            format: "NPY + JSON",
            detail: format!(
                "describes a different NPY file ({} bytes) than {} ({npy_len} bytes): the pair \
                 was not written together (an interrupted or concurrent write, or a copied \
                 file); write the capture again",
                want.bytes,
                npy_path.display(),
            ),
        });
    }
    let name = npy_path.display().to_string();
    let header = match npy::parse_header(head, &name, <f32 as npy::NpyElement>::ACCEPTED) {
        Err(npy::NpyError::TruncatedHeader { .. }) if npy_len > head.len() as u64 => {
            return Err(CaptureError::Invalid {
                path: npy_path.to_path_buf(),
                format: "NPY + JSON",
                detail: format!(
                    "the NPY header does not end within the first {} bytes of the file; an NPY \
                     header is a few hundred bytes (valid range: <= {MAX_NPY_HEADER_BYTES} \
                     bytes)",
                    head.len()
                ),
            });
        }
        r => r?,
    };
    let shape = npy_shape(&header, &sc, npy_path)?;
    // The data's length from the file's: exactly what the shape needs must follow the header.
    let item_size = header.dtype.item_size();
    let available = npy_len.saturating_sub(header.data_offset as u64);
    let expected = (header.elements as u64).checked_mul(item_size as u64);
    match expected {
        Some(e) if e == available => {}
        Some(e) if e > available => {
            return Err(npy::NpyError::Truncated {
                name,
                elements: header.elements,
                item_size,
                available: available as usize,
            }
            .into());
        }
        Some(e) => {
            return Err(npy::NpyError::TrailingData {
                name,
                elements: header.elements,
                item_size,
                expected: e as usize,
                available: available as usize,
            }
            .into());
        }
        None => {
            return Err(npy::NpyError::InvalidShape {
                name,
                shape: header.shape_repr.clone(),
                detail: format!(
                    "{} elements of {item_size} bytes overflow the address space",
                    header.elements
                ),
            }
            .into());
        }
    }
    let counts = shape.iter().fold(4u64, |a, &d| a.saturating_mul(d as u64));
    Ok(CaptureMeta {
        format: CaptureFormat::NpyJson,
        shape,
        wall: sc.wall,
        t0_m: sc.t0_m,
        bin_m: sc.bin_m,
        time_source: sc.time_source,
        acquisition: sc.acquisition,
        notes: sc.notes,
        // The file's bytes and the decoded f32 array are held together.
        read_bytes: npy_len.saturating_add(counts),
        data_source: format!(
            "NPY array of shape {} ({})",
            header.shape_repr,
            header.dtype.descr()
        ),
    })
}

/// What a sidecar says, checked.
struct SidecarParts {
    wall: Grid2,
    ny: usize,
    nx: usize,
    t0_m: f64,
    bin_m: f64,
    time_source: TimeSource,
    acquisition: Acquisition,
    notes: Vec<String>,
    npy: Option<SidecarNpy>,
}

/// Parses and checks the sidecar of `npy_path` (messages name the sidecar).
fn parse_sidecar(
    sidecar_json: &str,
    npy_path: &Path,
    opts: &ReadOptions,
) -> Result<SidecarParts, CaptureError> {
    const FMT: &str = "NPY + JSON";
    let side = sidecar_path(npy_path);
    let invalid = |p: &Path, detail: String| CaptureError::Invalid {
        path: p.to_path_buf(),
        format: FMT,
        detail,
    };
    let sc: Sidecar = serde_json::from_str(sidecar_json).map_err(|e| {
        invalid(
            &side,
            format!(
                "bad sidecar: {e}; expected {{\"wall\": {{\"nx\", \"ny\", \"spacing_m\" or \
                 \"dx_m\"+\"dy_m\", \"center_m\"}}, \"time\": {{\"unit\": \"m\"|\"s\", \"t0\", \
                 \"bin\"}}, \"acquisition\": \"confocal\" | {{\"laser_m\": [x, y, z]}}}}"
            ),
        )
    })?;
    let (dx, dy) = match (sc.wall.spacing_m, sc.wall.dx_m, sc.wall.dy_m) {
        (Some(s), None, None) => (s, s),
        (None, Some(dx), Some(dy)) => (dx, dy),
        _ => {
            return Err(invalid(
                &side,
                "wall: give either \"spacing_m\" or both \"dx_m\" and \"dy_m\" (m, > 0)".into(),
            ));
        }
    };
    let core = |p: &Path, source: NlosError| CaptureError::Core {
        path: p.to_path_buf(),
        source,
    };
    let mut notes = sc.notes;
    // A geometry flag is used over the sidecar's spacing (the centre is kept).
    let (dx, dy) = match opts.geometry {
        Some(g) => {
            let (gx, gy) = (g.spacing(sc.wall.nx), g.spacing(sc.wall.ny));
            if (gx - dx).abs() > 1e-9 * dx || (gy - dy).abs() > 1e-9 * dy {
                warn(
                    &mut notes,
                    format!(
                        "{} (spacing {gx} x {gy} m) used over the sidecar's {dx} x {dy} m",
                        g.describe()
                    ),
                );
            }
            (gx, gy)
        }
        None => (dx, dy),
    };
    let wall = Grid2::new(
        Grid1::new(sc.wall.nx, dx, sc.wall.center_m[0]).map_err(|e| core(&side, e))?,
        Grid1::new(sc.wall.ny, dy, sc.wall.center_m[1]).map_err(|e| core(&side, e))?,
    );
    let bin_file = TimeValue {
        value: sc.time.bin,
        unit: sc.time.unit,
    };
    if !(bin_file.value.is_finite() && bin_file.value > 0.0) {
        return Err(invalid(
            &side,
            format!("time.bin = {}: must be finite and > 0", sc.time.bin),
        ));
    }
    if !sc.time.t0.is_finite() {
        return Err(invalid(
            &side,
            format!("time.t0 = {}: must be finite", sc.time.t0),
        ));
    }
    let t0_m = TimeValue {
        value: sc.time.t0,
        unit: sc.time.unit,
    }
    .metres();
    let (bin_m, time_source) =
        resolve_bin(Some(bin_file), opts, None, &mut notes).expect("file value given");
    let acquisition = match sc.acquisition {
        SidecarAcq::Name(n) if n == "confocal" => Acquisition::Confocal,
        SidecarAcq::Name(n) => {
            return Err(invalid(
                &side,
                format!("acquisition \"{n}\": expected \"confocal\" or {{\"laser_m\": [x, y, z]}}"),
            ));
        }
        SidecarAcq::Laser { laser_m } => {
            if laser_m.iter().any(|v| !v.is_finite()) {
                return Err(invalid(
                    &side,
                    format!("laser_m {laser_m:?} must be finite"),
                ));
            }
            Acquisition::NonConfocal { laser: laser_m }
        }
    };
    Ok(SidecarParts {
        wall,
        ny: sc.wall.ny,
        nx: sc.wall.nx,
        t0_m,
        bin_m,
        time_source,
        acquisition,
        notes,
        npy: sc.npy,
    })
}

/// The `(ny, nx, nt)` of an NPY capture's header, checked against its sidecar's wall.
fn npy_shape(
    header: &npy::NpyHeader,
    sc: &SidecarParts,
    npy_path: &Path,
) -> Result<[usize; 3], CaptureError> {
    let shape = &header.shape;
    let expected = [sc.ny, sc.nx];
    if shape.len() != 3 || shape[..2] != expected || shape[2] == 0 {
        return Err(CaptureError::Core {
            path: npy_path.to_path_buf(),
            source: NlosError::ShapeMismatch {
                what: "NPY capture (ny, nx, nt) vs sidecar wall (ny, nx)",
                expected: vec![sc.ny, sc.nx, shape.get(2).copied().unwrap_or(0)],
                got: shape.clone(),
            },
        });
    }
    Ok([shape[0], shape[1], shape[2]])
}

/// Same as [`read_npy_capture`], from the NPY file's bytes and the sidecar's text (for tests and
/// fuzzing); `npy_path` names both files in messages (the sidecar as [`sidecar_path`]). The NPY
/// is read with the crate's one NPY parser ([`npy::parse_header`], [`npy::decode_array`]) as
/// f32: float32, float64 and (u)int8/16/32 in any byte order, C or Fortran order.
pub fn parse_npy_capture(
    npy_bytes: &[u8],
    sidecar_json: &str,
    npy_path: &Path,
    opts: &ReadOptions,
) -> Result<CaptureFile, CaptureError> {
    let sc = parse_sidecar(sidecar_json, npy_path, opts)?;
    if let Some(want) = &sc.npy {
        let got = SidecarNpy::of(npy_bytes);
        if got != *want {
            return Err(CaptureError::Invalid {
                path: sidecar_path(npy_path),
                format: "NPY + JSON",
                detail: format!(
                    "describes a different NPY file ({} bytes, FNV-1a {}) than {} ({} bytes, \
                     FNV-1a {}): the pair was not written together (an interrupted or \
                     concurrent write, or a copied file); write the capture again",
                    want.bytes,
                    want.fnv1a64,
                    npy_path.display(),
                    got.bytes,
                    got.fnv1a64
                ),
            });
        }
    }
    let name = npy_path.display().to_string();
    let header = npy::parse_header(npy_bytes, &name, <f32 as npy::NpyElement>::ACCEPTED)?;
    let shape = npy_shape(&header, &sc, npy_path)?;
    // The decoded f32 array and the file's bytes are alive together.
    let budget = opts.max_bytes.saturating_sub(npy_bytes.len() as u64);
    check_size(npy_path, shape, budget)?;
    let data = npy::decode_array::<f32>(npy_bytes, &header, &name, budget)?
        .into_dimensionality::<ndarray::Ix3>()
        .map_err(|e| CaptureError::Invalid {
            path: npy_path.to_path_buf(),
            format: "NPY + JSON",
            detail: e.to_string(),
        })?;
    check_finite(npy_path, &data)?;
    Ok(CaptureFile {
        data,
        wall: sc.wall,
        t0_m: sc.t0_m,
        bin_m: sc.bin_m,
        time_source: sc.time_source,
        acquisition: sc.acquisition,
        format: CaptureFormat::NpyJson,
        notes: sc.notes,
    })
}

/// Writes `capture` as float32 NPY at `npy_path` plus its JSON sidecar, each atomically
/// (time in metres).
pub fn write_npy_capture(npy_path: &Path, capture: &CaptureFile) -> Result<(), CaptureError> {
    let io = |path: &Path, source| CaptureError::Io {
        path: path.to_path_buf(),
        op: "cannot write",
        source,
    };
    let (npy_bytes, json) = npy_capture_bytes(capture);
    npy::write_atomic(npy_path, &npy_bytes).map_err(|e| io(npy_path, e))?;
    let side = sidecar_path(npy_path);
    npy::write_atomic(&side, json.as_bytes()).map_err(|e| io(&side, e))?;
    Ok(())
}

/// What [`write_npy_capture`] writes for `capture`: the float32 NPY bytes and the sidecar's
/// JSON text ([`parse_npy_capture`] reads them back).
pub fn npy_capture_bytes(capture: &CaptureFile) -> (Vec<u8>, String) {
    let (dx, dy) = (capture.wall.x.spacing(), capture.wall.y.spacing());
    let square = dx == dy;
    let sc = Sidecar {
        wall: SidecarWall {
            nx: capture.wall.x.len(),
            ny: capture.wall.y.len(),
            spacing_m: square.then_some(dx),
            dx_m: (!square).then_some(dx),
            dy_m: (!square).then_some(dy),
            center_m: [capture.wall.x.center(), capture.wall.y.center()],
        },
        time: SidecarTime {
            unit: TimeUnit::Metres,
            t0: capture.t0_m,
            bin: capture.bin_m,
        },
        acquisition: match capture.acquisition {
            Acquisition::Confocal => SidecarAcq::Name("confocal".into()),
            Acquisition::NonConfocal { laser } => SidecarAcq::Laser { laser_m: laser },
        },
        notes: capture.notes.clone(),
        npy: None,
    };
    let npy_bytes = npy::to_bytes_f32(&capture.data.view().into_dyn());
    let sc = Sidecar {
        npy: Some(SidecarNpy::of(&npy_bytes)),
        ..sc
    };
    let json = serde_json::to_string_pretty(&sc).expect("plain data serialises");
    (npy_bytes, json)
}

/// Writes `capture` in `format`: [`CaptureFormat::NpyJson`] (see [`write_npy_capture`]) or
/// [`CaptureFormat::TalHdf5`] (`io::hdf5::write_tal`, feature `hdf5`; without it a
/// [`CaptureError::NoHdf5`] saying how to enable it). Both write atomically. LCT MAT and
/// Zaragoza HDF5 are read-only formats here: a [`CaptureError::Unsupported`].
pub fn write_capture(
    path: &Path,
    capture: &CaptureFile,
    format: CaptureFormat,
) -> Result<(), CaptureError> {
    match format {
        CaptureFormat::NpyJson => write_npy_capture(path, capture),
        #[cfg(feature = "hdf5")]
        CaptureFormat::TalHdf5 => crate::io::hdf5::write_tal(path, capture),
        #[cfg(not(feature = "hdf5"))]
        CaptureFormat::TalHdf5 => Err(CaptureError::NoHdf5 {
            path: path.to_path_buf(),
        }),
        CaptureFormat::LctMat | CaptureFormat::ZaragozaHdf5 => Err(CaptureError::Unsupported {
            path: path.to_path_buf(),
            format: "capture writer",
            detail: format!(
                "writing {} captures; writable formats: tal HDF5 (feature hdf5), NPY + JSON",
                format.name()
            ),
        }),
    }
}

/// Sums a capture over its wall points: the total time response per bin (f64).
pub fn time_response(data: &Array3<f32>) -> Vec<f64> {
    let nt = data.len_of(Axis(2));
    let mut out = vec![0.0f64; nt];
    for lane in data.lanes(Axis(2)) {
        for (o, &v) in out.iter_mut().zip(lane.iter()) {
            *o += v as f64;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tiled transpose against the element-wise orientation formula: a column-major `A`
    /// (as the MAT reader decodes it) whose bins are not a multiple of the tile, and the same
    /// values in row-major order (the element-wise path).
    #[test]
    fn lct_counts_equal_the_orientation_formula() {
        // Within one tile, across tiles of points and of bins, and a single value.
        for (n1, n2, nt) in [(5, 3, 37), (70, 2, 130), (1, 1, 1)] {
            lct_counts_case(n1, n2, nt);
        }
    }

    fn lct_counts_case(n1: usize, n2: usize, nt: usize) {
        use ndarray::ShapeBuilder;
        let mut rng = nlos_core::math::rng::SplitMix64::new(5);
        let vals: Vec<f64> = (0..n1 * n2 * nt).map(|_| rng.signed_unit()).collect();
        let f = ndarray::ArrayD::from_shape_vec(ndarray::IxDyn(&[n1, n2, nt]).f(), vals).unwrap();
        let c = f.as_standard_layout().into_owned();
        // Both paths: the tiled one takes `f` only.
        assert!(f.view().reversed_axes().as_slice().is_some());
        if n1 * n2 > 1 {
            assert!(c.view().reversed_axes().as_slice().is_none());
        }
        for a in [&f, &c] {
            let got = lct_counts(a, |v| v as f32);
            assert_eq!(got.dim(), (n2, n1, nt));
            for ((iy, ix, b), &v) in got.indexed_iter() {
                assert_eq!(
                    v,
                    a[[n1 - 1 - ix, n2 - 1 - iy, b]] as f32,
                    "({iy}, {ix}, {b})"
                );
            }
        }
    }
}
