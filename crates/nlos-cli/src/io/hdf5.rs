//! tal / Zaragoza HDF5 captures (feature `hdf5`, needs the system libhdf5).
//!
//! Entry points: [`read_hdf5_capture`] (called by `capture::read_capture` for any file with
//! the HDF5 signature; it picks the layout by its datasets), [`read_tal`], [`read_zaragoza`],
//! [`read_tal_pairs`] (tal captures with a laser point per measurement, and tal point lists,
//! into a [`PairsFile`]) and the writer [`write_tal`] (also reachable as
//! `capture::write_capture(path, &capture, CaptureFormat::TalHdf5)`).
//!
//! ## tal layout (`H` present)
//! Datasets as `tal.io.write_capture` (tal's `NLOSCaptureData`) writes them, in h5py order:
//! - `H` float32 `(T, Sx, Sy)` for `H_format` = `T_Sx_Sy`; `(T, 1, 1, Sx, Sy)` for
//!   `T_Lx_Ly_Sx_Sy` with one laser point is accepted as single-laser too.
//! - `H_format`, `sensor_grid_format`, `laser_grid_format`: int32 HDF5 enums of shape `(1,)`.
//!   The numbering changed between tal versions (`T_Sx_Sy` was 0, now 1; `X_Y_3` was 1, now 2),
//!   so an enum is decoded **by member name**; a plain integer by the current numbering
//!   (`UNKNOWN` 0, `T_Sx_Sy` 1, `T_Lx_Ly_Sx_Sy` 2, `T_Si` 3, `T_Li_Si` 4; a 0 with a 3-D `H` is
//!   read as the old `T_Sx_Sy`, with a note). Grid formats: `N_3` 1 (a list of points
//!   `(N, 3)`), `X_Y_3` 2 (a grid `(X, Y, 3)`), `UNKNOWN` 0 (read as the kind `H_format` needs,
//!   noted).
//! - Accepted by [`read_tal`]: `T_Sx_Sy` (and single-laser `T_Lx_Ly_Sx_Sy`) with `X_Y_3` grids;
//!   by [`read_tal_pairs`]: the exhaustive, paired and point-list layouts below. [`read_tal`]
//!   refuses `T_Lx_Ly_Sx_Sy` with several laser points, paired `T_Sx_Sy`, `T_Si` and `T_Li_Si`
//!   with a message naming [`read_tal_pairs`]; every other format (`T_Si_Li`, `UNKNOWN`, an
//!   unknown number) is refused by both with a message naming it. A grid format other than the
//!   kind `H_format` needs (`X_Y_3` for `T_Sx_Sy` and `T_Lx_Ly_Sx_Sy`, `N_3` for `T_Si` and
//!   `T_Li_Si`), or a positions dataset shaped as the other kind (`(N, 3)` declared `X_Y_3`,
//!   `(X, Y, 3)` declared `N_3`), is refused naming the shapes; a dataset of one point (3
//!   values: `(3,)`, `(1, 3)`, `(1, 1, 3)`) fits either format.
//! - `sensor_grid_xyz`, `laser_grid_xyz` float `(Sx, Sy, 3)` (m; for the point lists, below,
//!   `(Si, 3)` and `(Li, 3)`). Confocal when the laser grid equals the sensor grid
//!   (`np.allclose`, as tal's `is_confocal`); single-laser when the laser grid is one point
//!   (the laser spot on the wall); paired (below) when it has the sensor grid's shape but other
//!   positions; anything else is refused.
//! - `delta_t`, `t_start`: scalars, metres of optical path (`t_start` absent or empty: 0, noted).
//! - `t_accounts_first_and_last_bounces` (bool): when true the times include the paths laser
//!   origin → laser spot and sensor point → sensor origin; they are removed (see below) using
//!   `laser_xyz` and `sensor_xyz`, which must then be present.
//! - `sensor_grid_normals`, `laser_grid_normals`, `scene_info` (YAML text) are not interpreted.
//!
//! ## tal exhaustive, paired and point-list captures ([`read_tal_pairs`])
//! Captures with a laser point per measurement, and point lists, read into a
//! [`PairedCapture`] (counts `(P, nt)`, a laser and a sensor point per row); [`read_tal`]
//! refuses them with a message naming [`read_tal_pairs`], which returns `None` for what
//! [`read_tal`] reads (`T_Sx_Sy` confocal or with one laser point) and for files that are not
//! tal captures.
//! - **Exhaustive**: `H_format` `T_Lx_Ly_Sx_Sy`, `H` `(T, Lx, Ly, Sx, Sy)` with `Lx·Ly > 1`,
//!   `laser_grid_xyz` `(Lx, Ly, 3)`, `sensor_grid_xyz` `(Sx, Sy, 3)`. `P = Lx·Ly·Sx·Sy`
//!   measurements, ordered by laser point `(lx, ly)` row-major, then sensor point `(sx, sy)`
//!   row-major: row `(lx·Ly + ly)·Sx·Sy + sx·Sy + sy` is `H[:, lx, ly, sx, sy]`, with the laser
//!   on `laser_grid_xyz[lx, ly]` and the sensor on `sensor_grid_xyz[sx, sy]`.
//! - **Paired**: `H_format` `T_Sx_Sy`, `H` `(T, Sx, Sy)`, `laser_grid_xyz` of the sensor grid's
//!   shape `(Sx, Sy, 3)` but not `np.allclose` to it: `P = Sx·Sy` measurements, row
//!   `sx·Sy + sy` is `H[:, sx, sy]`, with the laser on `laser_grid_xyz[sx, sy]` and the sensor
//!   on `sensor_grid_xyz[sx, sy]`.
//! - **Point list**: `H_format` `T_Si`, `H` `(T, Si)`, `sensor_grid_xyz` `(Si, 3)`: `P = Si`
//!   measurements, row `i` is `H[:, i]` with the sensor on `sensor_grid_xyz[i]` and the laser
//!   on `laser_grid_xyz[i]` when that is `(Si, 3)` (`np.allclose` to the sensor list: confocal,
//!   a flattened confocal scan, the laser exactly on each row's sensor point; otherwise paired),
//!   or on its one point for every row when it holds one point (`(1, 3)`, `(3,)` or
//!   `(1, 1, 3)`); any other laser shape is refused. A confocal list is returned too (`Some`):
//!   the caller reconstructs it through the paired path, whose midpoint method is exact for
//!   confocal data.
//! - **Exhaustive point list**: `H_format` `T_Li_Si`, `H` `(T, Li, Si)`, `laser_grid_xyz`
//!   `(Li, 3)`, `sensor_grid_xyz` `(Si, 3)`: `P = Li·Si` measurements ordered laser-major: row
//!   `li·Si + si` is `H[:, li, si]`, with the laser on `laser_grid_xyz[li]` and the sensor on
//!   `sensor_grid_xyz[si]`.
//!
//! Grid formats: `X_Y_3` for the exhaustive and paired layouts, `N_3` for the point lists (or
//! `UNKNOWN`, or absent), as above; the numbers of points of `H` and of the positions must
//! agree (a mismatch is refused naming the shapes). The points are taken as the file gives
//! them (m): they need not form a regular grid nor lie in the plane z = 0, only be finite;
//! the orientation and geometry flags do not apply (a `warning: ` note says they were
//! ignored). The time axis (`delta_t`, `t_start`, the `--bin-width` override), the memory
//! limit and `t_accounts_first_and_last_bounces` are handled as for [`read_tal`]; the bounces
//! are removed per measurement, from its own laser and sensor points (see below).
//!
//! ## Zaragoza layout (`data` present)
//! `data` `(colors, t, bounces, s1, s0)` in h5py order, or the same axes reversed
//! `(s0, s1, bounces, t, colors)`; 7-D single-laser files add two laser axes of size 1
//! (`(colors, t, bounces, s1, s0, 1, 1)` or reversed). `cameraGridPositions` is `(3, s1, s0)`
//! (respectively `(s0, s1, 3)`); the layout is the one whose grid axes match `data`'s. Colours
//! and bounces are **summed** (noted). `deltaT`, `t0` in metres of optical path; `isConfocal`;
//! `cameraPosition`, `laserPosition` (device origins), `laserGridPositions` (the laser spot(s)),
//! `cameraGridPoints` (checked against the grid size) and `t` (number of bins, checked). The
//! Zaragoza renders include the first and last bounces (tal converts them with
//! `t_accounts_first_and_last_bounces = True`), so they are always removed.
//!
//! ## Wall grid and orientation
//! The sensor positions must form a regular grid: every point within [`GRID_REL_TOL`] × `L` of
//! `x0 + i·Δx`, `y0 + j·Δy`, `z = 0`, where `L` is the grid's coordinate scale (largest |x|, |y|
//! and the extents; the tolerance is ~8 float32 ulps of a coordinate). Otherwise an
//! `CaptureError::Unsupported` names the format and what is irregular (spacing, axis alignment or
//! the plane). Which array axis carries x is found from the positions, not from the dataset's
//! name, and each axis is sorted ascending: `CaptureFile::data[iy, ix, b]` is the sample at
//! `(x_ix, y_iy)` with `x_0 < x_1 < …` and `y_0 < y_1 < …` (notes say how the file's axes were
//! mapped). A one-row grid takes the other axis' spacing (square cells, noted).
//!
//! ## Removing the first and last bounces
//! For each sensor point `s` (laser spot `l = s` when confocal; for [`read_tal_pairs`], each
//! measurement's own laser and sensor points) the path
//! `d = |laser_xyz − l| + |sensor_xyz − s|` is removed by moving that point's response
//! `round(d / bin)` bins earlier (bins shifted in from beyond the end are 0). The rounding moves
//! each response by at most half a bin; the range of `d` is noted.
//!
//! ## Writer
//! [`write_tal`] writes exactly the dataset names, dtypes and shapes of tal (current
//! numbering), so h5py and `tal.io.read_capture` read it back: `H` float32 `(T, Sx, Sy)` with
//! `H[b, ix, iy] = data[iy, ix, b]`; `H_format` int32 enum `(1,)` = `T_Sx_Sy` (1);
//! `sensor_grid_xyz` / `sensor_grid_normals` float32 `(Sx, Sy, 3)`; `laser_grid_xyz` /
//! `laser_grid_normals` the same grid (confocal) or `(1, 1, 3)` (the laser spot); both grid
//! formats int32 enums `(1,)` = `X_Y_3` (2); `delta_t`, `t_start` float64 scalars (m);
//! `t_accounts_first_and_last_bounces` bool (`False`); `scene_info` a UTF-8 string holding a
//! JSON (hence YAML) mapping with the writer, acquisition and notes. `sensor_xyz` / `laser_xyz`
//! (device origins) are unknown and not written, which tal leaves as `None`. The file is written
//! to a temporary name in the same folder and renamed.

use std::fs;
use std::path::Path;
use std::str::FromStr;

use h5::types::{TypeDescriptor, VarLenUnicode};
use hdf5_metno as h5;
use ndarray::{Array2, Array3, ArrayD, ArrayViewMut1, s};
use nlos_core::transient::capture::Acquisition;
use nlos_core::{Grid1, Grid2, NlosError};

use crate::io::capture::{
    self, CaptureError, CaptureFile, CaptureFormat, CaptureMeta, ReadOptions, TimeSource, TimeUnit,
    TimeValue,
};
use crate::io::pairs::PairsFile;
use nlos_core::transient::pairs::PairedCapture;

/// Relative tolerance of the sensor-grid regularity check (see the module docs): a few float32
/// ulps (float32 epsilon is 1.2e-7), so float32 grids written by tal or h5py pass.
pub const GRID_REL_TOL: f64 = 1e-6;

const TAL: &str = "tal HDF5";
const ZAR: &str = "Zaragoza HDF5";

/// tal's enums as HDF5 enums. The `H5Type` derive emits an `unsafe impl` of its marker trait;
/// there is no hand-written unsafe code here. Variants are built by HDF5 reads, which the
/// compiler does not see.
#[allow(unsafe_code, dead_code)]
mod tal_enums {
    use hdf5_metno::H5Type;

    /// Every `HFormat` member name tal has used, to decode enums by name. The numbers are ours.
    #[derive(H5Type, Clone, Copy, Debug, PartialEq, Eq)]
    #[repr(i32)]
    pub enum HFormatAnyVersion {
        #[hdf5(rename = "UNKNOWN")]
        Unknown = 0,
        #[hdf5(rename = "T_Sx_Sy")]
        TSxSy = 1,
        #[hdf5(rename = "T_Lx_Ly_Sx_Sy")]
        TLxLySxSy = 2,
        #[hdf5(rename = "T_Si")]
        TSi = 3,
        #[hdf5(rename = "T_Li_Si")]
        TLiSi = 4,
        #[hdf5(rename = "T_Si_Li")]
        TSiLi = 5,
    }

    /// tal's current `HFormat` (tal/enums.py), as written.
    #[derive(H5Type, Clone, Copy, Debug, PartialEq, Eq)]
    #[repr(i32)]
    pub enum HFormatTal {
        #[hdf5(rename = "UNKNOWN")]
        Unknown = 0,
        #[hdf5(rename = "T_Sx_Sy")]
        TSxSy = 1,
        #[hdf5(rename = "T_Lx_Ly_Sx_Sy")]
        TLxLySxSy = 2,
        #[hdf5(rename = "T_Si")]
        TSi = 3,
        #[hdf5(rename = "T_Li_Si")]
        TLiSi = 4,
    }

    /// tal's `GridFormat` (same names in every version; current numbering).
    #[derive(H5Type, Clone, Copy, Debug, PartialEq, Eq)]
    #[repr(i32)]
    pub enum GridFormatTal {
        #[hdf5(rename = "UNKNOWN")]
        Unknown = 0,
        #[hdf5(rename = "N_3")]
        N3 = 1,
        #[hdf5(rename = "X_Y_3")]
        XY3 = 2,
    }
}

use tal_enums::{GridFormatTal, HFormatAnyVersion, HFormatTal};

/// Context for error messages: the file and the format name.
#[derive(Clone, Copy)]
struct Ctx<'a> {
    path: &'a Path,
    fmt: &'static str,
}

impl Ctx<'_> {
    fn invalid(&self, detail: impl Into<String>) -> CaptureError {
        CaptureError::Invalid {
            path: self.path.to_path_buf(),
            format: self.fmt,
            detail: detail.into(),
        }
    }

    fn core(&self, source: NlosError) -> CaptureError {
        CaptureError::Core {
            path: self.path.to_path_buf(),
            source,
        }
    }

    fn unsupported(&self, detail: impl std::fmt::Display) -> CaptureError {
        CaptureError::Unsupported {
            path: self.path.to_path_buf(),
            format: self.fmt,
            detail: detail.to_string(),
        }
    }

    fn h5(&self, what: &str, e: h5::Error) -> CaptureError {
        self.invalid(format!("HDF5 error {what}: {e}"))
    }
}

/// What to say about an HDF5 file whose content is not a capture we read.
const OTHER_HDF5_HINT: &str = "HDF5 readers are implemented for tal captures (dataset 'H', \
     'H_format', …) and Zaragoza captures ('data', 'cameraGridPositions', …) only; reading other \
     HDF5 layouts is not implemented: convert to NPY + JSON sidecar (see the io::capture docs)";

/// Reads a tal or Zaragoza capture, chosen by the datasets present (`H`: tal, `data`:
/// Zaragoza); see the module docs for the layouts, orientation and notes.
pub fn read_hdf5_capture(path: &Path, opts: &ReadOptions) -> Result<CaptureFile, CaptureError> {
    let ctx = Ctx { path, fmt: "HDF5" };
    let file = h5::File::open(path).map_err(|e| {
        ctx.invalid(format!(
            "cannot open as HDF5 (truncated or corrupt?): {e}; {OTHER_HDF5_HINT}"
        ))
    })?;
    if file.link_exists("H") {
        tal_from_file(&file, path, opts)
    } else if file.link_exists("data") {
        zaragoza_from_file(&file, path, opts)
    } else {
        let names = file.member_names().unwrap_or_default();
        Err(ctx.invalid(format!(
            "neither 'H' (tal) nor 'data' (Zaragoza) found; top-level names: [{}]; \
             {OTHER_HDF5_HINT}",
            names.join(", ")
        )))
    }
}

/// The metadata of a tal or Zaragoza capture (see `capture::read_capture_meta`): the
/// dataspaces, the scalar datasets and the grid positions, not the counts; the counts' declared
/// size is not checked against the memory limit (what is read is).
pub fn read_hdf5_meta(path: &Path, opts: &ReadOptions) -> Result<CaptureMeta, CaptureError> {
    let ctx = Ctx { path, fmt: "HDF5" };
    let file = h5::File::open(path).map_err(|e| {
        ctx.invalid(format!(
            "cannot open as HDF5 (truncated or corrupt?): {e}; {OTHER_HDF5_HINT}"
        ))
    })?;
    if file.link_exists("H") {
        Ok(tal_parts(&file, path, opts, false)?.0)
    } else if file.link_exists("data") {
        Ok(zaragoza_parts(&file, path, opts, false)?.0)
    } else {
        let names = file.member_names().unwrap_or_default();
        Err(ctx.invalid(format!(
            "neither 'H' (tal) nor 'data' (Zaragoza) found; top-level names: [{}]; \
             {OTHER_HDF5_HINT}",
            names.join(", ")
        )))
    }
}

/// Reads a tal capture (see the module docs).
pub fn read_tal(path: &Path, opts: &ReadOptions) -> Result<CaptureFile, CaptureError> {
    let ctx = Ctx { path, fmt: TAL };
    let file = h5::File::open(path).map_err(|e| ctx.h5("opening the file", e))?;
    tal_from_file(&file, path, opts)
}

/// A tal capture whose laser and sensor points differ per measurement (exhaustive or paired), or
/// a tal point list (`T_Si`, confocal included, or `T_Li_Si`), or `None` for one that
/// `read_tal` reads (`T_Sx_Sy` confocal, one laser point) or that is not a tal file.
///
/// See the module docs ("tal exhaustive, paired and point-list captures") for the layouts and
/// the order of the measurements. Not a tal file: not an HDF5 file (it cannot be opened as
/// one) or no `H` dataset. A tal file that neither this nor [`read_tal`] reads is refused with
/// [`read_tal`]'s message.
pub fn read_tal_pairs(path: &Path, opts: &ReadOptions) -> Result<Option<PairsFile>, CaptureError> {
    let Ok(file) = h5::File::open(path) else {
        return Ok(None);
    };
    if !file.link_exists("H") {
        return Ok(None);
    }
    tal_pairs_from_file(&file, path, opts)
}

/// Reads a Zaragoza NLOS dataset capture (see the module docs).
pub fn read_zaragoza(path: &Path, opts: &ReadOptions) -> Result<CaptureFile, CaptureError> {
    let ctx = Ctx { path, fmt: ZAR };
    let file = h5::File::open(path).map_err(|e| ctx.h5("opening the file", e))?;
    zaragoza_from_file(&file, path, opts)
}

// ---------------------------------------------------------------------------------------------
// Dataset helpers

fn dataset(file: &h5::File, name: &str, ctx: Ctx<'_>) -> Result<h5::Dataset, CaptureError> {
    if !file.link_exists(name) {
        return Err(ctx.invalid(format!("dataset '{name}' is missing")));
    }
    file.dataset(name)
        .map_err(|e| ctx.h5(&format!("opening dataset '{name}'"), e))
}

fn opt_dataset(
    file: &h5::File,
    name: &str,
    ctx: Ctx<'_>,
) -> Result<Option<h5::Dataset>, CaptureError> {
    if !file.link_exists(name) {
        return Ok(None);
    }
    let ds = dataset(file, name, ctx)?;
    // h5py writes `None` as an empty (null-dataspace) dataset.
    let null = ds.space().map(|s| s.is_null()).unwrap_or(false);
    Ok((!null).then_some(ds))
}

/// Number of values of `ds` from its dataspace, `None` when the product of its dimensions
/// overflows `u64`. Reads no data.
fn declared_count(ds: &h5::Dataset) -> Option<u64> {
    ds.shape()
        .iter()
        .try_fold(1u64, |a, &d| a.checked_mul(d as u64))
}

/// Checks, before anything of `ds` is read, that its values held in memory as `mem_elem`-byte
/// numbers fit in `limit` bytes (the memory limit, or the little a scalar may take), and that a
/// contiguous or compact dataset's declared bytes lie within the file (chunked datasets may be
/// compressed or unallocated, i.e. filled, and legitimately declare more than the file holds:
/// for them only the memory limit applies). Returns the number of values.
fn check_read(
    ds: &h5::Dataset,
    name: &str,
    mem_elem: u64,
    limit: u64,
    ctx: Ctx<'_>,
) -> Result<u64, CaptureError> {
    let shape = ds.shape();
    let count = declared_count(ds);
    let bytes = count.and_then(|c| c.checked_mul(mem_elem));
    match bytes {
        Some(b) if b <= limit => {}
        _ => {
            return Err(ctx.invalid(format!(
                "dataset '{name}' declares shape {shape:?} ({}), {} as {mem_elem}-byte values, \
                 above the memory limit of {limit} bytes ({}); refused before reading it",
                count.map_or("more than 2^64 values".to_string(), |c| format!(
                    "{c} values"
                )),
                bytes.map_or("more than 2^64 bytes".to_string(), |b| format!(
                    "{b} bytes ({})",
                    human(b)
                )),
                human(limit),
            )));
        }
    }
    let count = count.unwrap_or(u64::MAX);
    let file_elem = ds.dtype().map(|t| t.size() as u64).unwrap_or(0);
    let on_disk = count.saturating_mul(file_elem);
    let file_len = fs::metadata(ctx.path).map(|m| m.len()).unwrap_or(u64::MAX);
    let past_end = match ds.layout() {
        h5::dataset::Layout::Contiguous => ds
            .offset()
            .map(|off| (off, off.saturating_add(on_disk) > file_len)),
        h5::dataset::Layout::Compact => Some((0, on_disk > file_len)),
        _ => None,
    };
    if let Some((off, true)) = past_end {
        return Err(ctx.invalid(format!(
            "dataset '{name}' of shape {shape:?} declares {on_disk} bytes of data (at byte \
             {off}) but the file has only {file_len} bytes: truncated or corrupt"
        )));
    }
    Ok(count)
}

/// A byte count for messages (binary units).
fn human(b: u64) -> String {
    const U: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < U.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{v:.1} {}", U[u])
}

/// Refuses a dataset that must hold `want` values before reading it (`what`: the expectation,
/// for the message).
fn expect_count(
    ds: &h5::Dataset,
    name: &str,
    want: u64,
    what: &str,
    ctx: Ctx<'_>,
) -> Result<(), CaptureError> {
    if declared_count(ds) != Some(want) {
        return Err(ctx.invalid(format!(
            "'{name}' must hold {what}, it has shape {:?}",
            ds.shape()
        )));
    }
    Ok(())
}

/// All values of a numeric dataset as f64 (any shape), after [`check_read`] against `limit`.
fn read_f64(
    ds: &h5::Dataset,
    name: &str,
    limit: u64,
    ctx: Ctx<'_>,
) -> Result<Vec<f64>, CaptureError> {
    check_read(ds, name, 8, limit, ctx)?;
    ds.read_raw::<f64>()
        .map_err(|e| ctx.invalid(format!("'{name}' is not numeric: {e}")))
}

/// One finite value (shape `()`, `(1,)`, `(1, 1)`, …).
fn read_scalar(
    ds: &h5::Dataset,
    name: &str,
    unit: &str,
    ctx: Ctx<'_>,
) -> Result<f64, CaptureError> {
    expect_count(ds, name, 1, &format!("one value ({unit})"), ctx)?;
    let v = read_f64(ds, name, 8, ctx)?;
    match v.as_slice() {
        [x] if x.is_finite() => Ok(*x),
        [x] => Err(ctx.core(NlosError::NonFinite {
            what: "HDF5 scalar (see the message prefix for its name)",
            value: format!("{name} = {x} {unit}"),
            index: vec![],
        })),
        _ => Err(ctx.invalid(format!(
            "'{name}' ({unit}) must hold one value, it has shape {:?}",
            ds.shape()
        ))),
    }
}

/// Three finite values (a point, m).
fn read_point(ds: &h5::Dataset, name: &str, ctx: Ctx<'_>) -> Result<[f64; 3], CaptureError> {
    expect_count(ds, name, 3, "one point (3 values, m)", ctx)?;
    let v = read_f64(ds, name, 24, ctx)?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|a| a.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(ctx.invalid(format!(
            "'{name}' must be one finite point (3 values, m), got shape {:?} values {:?}",
            ds.shape(),
            v.iter().take(6).collect::<Vec<_>>()
        ))),
    }
}

/// A boolean flag stored as an HDF5 bool enum (h5py) or a number (nonzero = true).
fn read_flag(ds: &h5::Dataset, name: &str, ctx: Ctx<'_>) -> Result<bool, CaptureError> {
    expect_count(ds, name, 1, "one boolean", ctx)?;
    if let Ok(v) = ds.read_raw::<bool>()
        && v.len() == 1
    {
        return Ok(v[0]);
    }
    let v = read_f64(ds, name, 8, ctx)?;
    match v.as_slice() {
        [x] if x.is_finite() => Ok(*x != 0.0),
        _ => Err(ctx.invalid(format!(
            "'{name}' must be one boolean, got shape {:?}",
            ds.shape()
        ))),
    }
}

/// The member names of an enum dataset, or `None` if it is not an enum.
fn enum_members(ds: &h5::Dataset) -> Option<Vec<(String, u64)>> {
    match ds.dtype().ok()?.to_descriptor().ok()? {
        TypeDescriptor::Enum(e) => Some(e.members.into_iter().map(|m| (m.name, m.value)).collect()),
        _ => None,
    }
}

/// A tal enum decoded by member name (see the module docs). `known` lists the names of `T`.
fn read_tal_enum<T: h5::H5Type + Copy>(
    ds: &h5::Dataset,
    name: &str,
    known: &[&str],
    ctx: Ctx<'_>,
) -> Result<Result<T, i64>, CaptureError> {
    expect_count(ds, name, 1, "one enum or integer value", ctx)?;
    if let Some(members) = enum_members(ds) {
        let unknown: Vec<String> = members
            .iter()
            .filter(|(n, _)| !known.contains(&n.as_str()))
            .map(|(n, v)| format!("{n} = {v}"))
            .collect();
        if !unknown.is_empty() {
            return Err(ctx.unsupported(format!(
                "'{name}' is an enum with members unknown to this reader: [{}] (known: [{}])",
                unknown.join(", "),
                known.join(", ")
            )));
        }
        let v = ds
            .read_raw::<T>()
            .map_err(|e| ctx.invalid(format!("'{name}': cannot decode the enum: {e}")))?;
        return match v.as_slice() {
            [x] => Ok(Ok(*x)),
            _ => Err(ctx.invalid(format!(
                "'{name}' must hold one value, it has shape {:?}",
                ds.shape()
            ))),
        };
    }
    let v = read_f64(ds, name, 8, ctx)?;
    match v.as_slice() {
        [x] if x.is_finite() && x.fract() == 0.0 => Ok(Err(*x as i64)),
        _ => Err(ctx.invalid(format!(
            "'{name}' must be one enum or integer value, got shape {:?}",
            ds.shape()
        ))),
    }
}

/// Largest hyperslab (bytes as f32) the capture readers read at a time.
const BLOCK_BYTES: u64 = 1 << 20;

/// Checks before reading that the capture of `n = (ny, nx, nt)` f32 counts taken from dataset
/// `name`, plus the grid positions (`grid_values` f64) and one hyperslab of [`BLOCK_BYTES`], fit
/// in the memory limit.
fn check_capture_memory(
    ds: &h5::Dataset,
    name: &str,
    n: [usize; 3],
    grid_values: u64,
    opts: &ReadOptions,
    ctx: Ctx<'_>,
) -> Result<(), CaptureError> {
    let counts = n.iter().fold(4u64, |a, &d| a.saturating_mul(d as u64));
    let grids = grid_values.saturating_mul(8);
    let total = capture_read_bytes(n, grid_values);
    if total > opts.max_bytes {
        return Err(ctx.invalid(format!(
            "dataset '{name}' of shape {:?} is a capture of {} x {} points x {} bins needing \
             about {total} bytes ({}: counts {counts} bytes as f32, grid positions {grids} bytes, \
             one read block), above the memory limit of {} bytes ({}); refused before reading \
             it",
            ds.shape(),
            n[0],
            n[1],
            n[2],
            human(total),
            opts.max_bytes,
            human(opts.max_bytes)
        )));
    }
    Ok(())
}

/// Peak memory of reading a capture of `n = (ny, nx, nt)` f32 counts with `grid_values` f64
/// grid positions: the counts, the grids and one hyperslab of at most [`BLOCK_BYTES`].
fn capture_read_bytes(n: [usize; 3], grid_values: u64) -> u64 {
    let counts = n.iter().fold(4u64, |a, &d| a.saturating_mul(d as u64));
    counts
        .saturating_add(grid_values.saturating_mul(8))
        .saturating_add(BLOCK_BYTES.min(counts))
}

/// Refuses to sum a `data` set (colours and bounces) whose declared values, as f32, exceed both
/// the memory limit and what the file could hold even compressed
/// ([`crate::io::mat::MAX_INFLATE_RATIO`] times its length): the reading time grows with the
/// declared size, and such a set is unallocated (fill values) or corrupt. The counts themselves
/// are checked by [`check_capture_memory`].
fn check_summed_source(
    ds: &h5::Dataset,
    opts: &ReadOptions,
    ctx: Ctx<'_>,
) -> Result<(), CaptureError> {
    let declared = declared_count(ds).map_or(u64::MAX, |c| c.saturating_mul(4));
    let file_len = fs::metadata(ctx.path).map(|m| m.len()).unwrap_or(0);
    let could_hold = file_len.saturating_mul(crate::io::mat::MAX_INFLATE_RATIO as u64);
    if declared > opts.max_bytes.max(could_hold) {
        return Err(ctx.invalid(format!(
            "dataset 'data' of shape {:?} declares {declared} bytes of values to sum ({}), above \
             the memory limit of {} bytes and more than a {file_len}-byte file can hold even \
             compressed: unallocated or corrupt; refused before reading it",
            ds.shape(),
            human(declared),
            opts.max_bytes
        )));
    }
    Ok(())
}

/// Number of time bins per hyperslab of `plane` values per bin (at least 1).
fn bins_per_block(plane: usize) -> usize {
    ((BLOCK_BYTES / 4) as usize / plane.max(1)).max(1)
}

// ---------------------------------------------------------------------------------------------
// Wall grid

/// How the file's `(n0, n1)` sensor array maps onto the ascending `(ny, nx)` wall.
#[derive(Debug, Clone, Copy)]
struct WallMap {
    wall: Grid2,
    /// Which file axis (0 or 1) carries x.
    x_axis: usize,
    flip_x: bool,
    flip_y: bool,
}

impl WallMap {
    /// The file's `(i0, i1)` for output `(iy, ix)`.
    fn source(&self, iy: usize, ix: usize) -> (usize, usize) {
        let (nx, ny) = (self.wall.x.len(), self.wall.y.len());
        let rx = if self.flip_x { nx - 1 - ix } else { ix };
        let ry = if self.flip_y { ny - 1 - iy } else { iy };
        if self.x_axis == 0 { (rx, ry) } else { (ry, rx) }
    }

    /// Offsets `(iy·nx + ix)·nt` in the `(ny, nx, nt)` output of every file point `i0·n1 + i1`.
    fn targets(&self, n1: usize, nt: usize) -> Vec<usize> {
        let (ny, nx) = self.wall.shape();
        let mut t = vec![0usize; ny * nx];
        for iy in 0..ny {
            for ix in 0..nx {
                let (i0, i1) = self.source(iy, ix);
                t[i0 * n1 + i1] = (iy * nx + ix) * nt;
            }
        }
        t
    }

    fn describe(&self, what: &str) -> String {
        let dir = |f: bool| if f { "descending" } else { "ascending" };
        format!(
            "{what}: file axis {} = x ({} in the file), axis {} = y ({}); mapped to (ny, nx) = \
             ({}, {}) with x and y ascending",
            self.x_axis,
            dir(self.flip_x),
            1 - self.x_axis,
            dir(self.flip_y),
            self.wall.y.len(),
            self.wall.x.len()
        )
    }
}

/// Checks that `g` (row-major `(n0, n1, 3)`, m) is a regular axis-aligned grid in the plane
/// z = 0 and returns its mapping (see the module docs).
fn regular_wall(
    g: &[f64],
    n0: usize,
    n1: usize,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<WallMap, CaptureError> {
    debug_assert_eq!(g.len(), n0 * n1 * 3);
    check_grid_points(g, n0, n1, ctx)?;
    let x_axis = grid_x_axis(g, n0, n1, ctx)?;
    let (nx, ny) = if x_axis == 0 { (n0, n1) } else { (n1, n0) };
    let grid = RawGrid {
        g,
        n1,
        x_axis,
        nx,
        ny,
    };
    let o = grid.at(0, 0);
    let dx = if nx > 1 {
        (grid.at(nx - 1, 0)[0] - o[0]) / (nx - 1) as f64
    } else {
        0.0
    };
    let dy = if ny > 1 {
        (grid.at(0, ny - 1)[1] - o[1]) / (ny - 1) as f64
    } else {
        0.0
    };
    grid.check_uniform(o, dx, dy, ctx)?;
    let (sx, sy) = match (nx > 1, ny > 1) {
        (true, true) => (dx.abs(), dy.abs()),
        (true, false) => {
            notes.push("one-row sensor grid: y spacing set to the x spacing".into());
            (dx.abs(), dx.abs())
        }
        _ => {
            notes.push("one-column sensor grid: x spacing set to the y spacing".into());
            (dy.abs(), dy.abs())
        }
    };
    let cx = o[0] + 0.5 * (nx - 1) as f64 * dx;
    let cy = o[1] + 0.5 * (ny - 1) as f64 * dy;
    let gx = Grid1::new(nx, sx, cx).map_err(|e| ctx.core(e))?;
    let gy = Grid1::new(ny, sy, cy).map_err(|e| ctx.core(e))?;
    Ok(WallMap {
        wall: Grid2::new(gx, gy),
        x_axis,
        flip_x: dx < 0.0,
        flip_y: dy < 0.0,
    })
}

/// Position `(i0, i1)` of a row-major `(n0, n1, 3)` grid `g`.
fn grid_point(g: &[f64], n1: usize, i0: usize, i1: usize) -> [f64; 3] {
    let k = (i0 * n1 + i1) * 3;
    [g[k], g[k + 1], g[k + 2]]
}

/// Refuses a grid with a non-finite coordinate or fewer than 2 points.
fn check_grid_points(g: &[f64], n0: usize, n1: usize, ctx: Ctx<'_>) -> Result<(), CaptureError> {
    if let Some(k) = g.iter().position(|v| !v.is_finite()) {
        return Err(ctx.core(NlosError::NonFinite {
            what: "sensor grid positions (i0, i1, xyz)",
            value: g[k].to_string(),
            index: vec![k / 3 / n1, k / 3 % n1, k % 3],
        }));
    }
    if n0 * n1 < 2 {
        return Err(ctx.unsupported(
            "the sensor grid has a single point: a wall grid needs at least 2 points",
        ));
    }
    Ok(())
}

/// The file axis (0 or 1) along which x mainly runs, from the grid's two edges; refuses a
/// grid whose two axes both run mainly along x, or along y.
fn grid_x_axis(g: &[f64], n0: usize, n1: usize, ctx: Ctx<'_>) -> Result<usize, CaptureError> {
    let p = |i0, i1| grid_point(g, n1, i0, i1);
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1]];
    let v0 = (n0 > 1).then(|| sub(p(n0 - 1, 0), p(0, 0)));
    let v1 = (n1 > 1).then(|| sub(p(0, n1 - 1), p(0, 0)));
    let x_dominant = |v: [f64; 2]| v[0].abs() >= v[1].abs();
    Ok(match (v0, v1) {
        (Some(a), Some(b)) => {
            if x_dominant(a) == x_dominant(b) {
                let c = if x_dominant(a) { "x" } else { "y" };
                return Err(ctx.unsupported(format!(
                    "the sensor grid is not axis-aligned: both array axes run mainly along {c} \
                     (axis 0 spans ({:.6}, {:.6}) m, axis 1 spans ({:.6}, {:.6}) m)",
                    a[0], a[1], b[0], b[1]
                )));
            }
            if x_dominant(a) { 0 } else { 1 }
        }
        (Some(a), None) => usize::from(!x_dominant(a)),
        (None, Some(b)) => usize::from(x_dominant(b)),
        (None, None) => unreachable!("n0 * n1 >= 2"),
    })
}

/// A sensor grid as read (row-major `(n0, n1, 3)`, m) once the file axis carrying x is
/// known: `nx` by `ny` points, indexed by raw (x index, y index).
struct RawGrid<'a> {
    g: &'a [f64],
    n1: usize,
    x_axis: usize,
    nx: usize,
    ny: usize,
}

impl RawGrid<'_> {
    /// Position at raw (x index, y index).
    fn at(&self, rx: usize, ry: usize) -> [f64; 3] {
        if self.x_axis == 0 {
            grid_point(self.g, self.n1, rx, ry)
        } else {
            grid_point(self.g, self.n1, ry, rx)
        }
    }

    /// Refuses a grid off the plane z = 0, rotated, or unevenly spaced: a point further than
    /// the tolerance from `o + (rx·dx, ry·dy, 0)`.
    fn check_uniform(
        &self,
        o: [f64; 3],
        dx: f64,
        dy: f64,
        ctx: Ctx<'_>,
    ) -> Result<(), CaptureError> {
        let (nx, ny) = (self.nx, self.ny);
        let mut scale = (dx.abs() * (nx - 1) as f64).max(dy.abs() * (ny - 1) as f64);
        for v in self.g.chunks_exact(3) {
            scale = scale.max(v[0].abs()).max(v[1].abs());
        }
        let tol = GRID_REL_TOL * scale;
        let worst = self.worst_deviations(o, dx, dy);
        if worst[2].0.abs() > tol {
            let (zmin, zmax) = self
                .g
                .chunks_exact(3)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v[2]), b.max(v[2]))
                });
            return Err(ctx.unsupported(format!(
                "the sensor grid is not in the wall plane z = 0: z spans {zmin} .. {zmax} m \
                 (tolerance {tol:.3e} m); only relay walls in the plane z = 0 are supported"
            )));
        }
        for (c, name, n_along, d) in [(0usize, "x", nx, dx), (1, "y", ny, dy)] {
            let (dev, rx, ry) = worst[c];
            if dev.abs() <= tol {
                continue;
            }
            // Deviation that grows along the other axis means a rotated grid, otherwise the
            // spacing is not uniform.
            let (other_len, along_idx) = if c == 0 { (ny, rx) } else { (nx, ry) };
            let drift = if c == 0 {
                self.at(0, ny - 1)[0] - o[0]
            } else {
                self.at(nx - 1, 0)[1] - o[1]
            };
            if other_len > 1 && drift.abs() > tol {
                return Err(ctx.unsupported(format!(
                    "the sensor grid is not axis-aligned: {name} changes by {drift:.3e} m along \
                     the other axis (tolerance {tol:.3e} m)"
                )));
            }
            return Err(ctx.unsupported(format!(
                "the sensor grid spacing along {name} is not uniform: point {along_idx} of \
                 {n_along} is {dev:.3e} m off the uniform spacing {d:.6e} m (tolerance \
                 {tol:.3e} m, relative {GRID_REL_TOL:e})"
            )));
        }
        Ok(())
    }

    /// The largest deviations in x, y and z from `o + (rx·dx, ry·dy, 0)`, each as (value, raw
    /// x index, raw y index).
    fn worst_deviations(&self, o: [f64; 3], dx: f64, dy: f64) -> [(f64, usize, usize); 3] {
        let mut worst = [(0.0f64, 0usize, 0usize); 3];
        for ry in 0..self.ny {
            for rx in 0..self.nx {
                let v = self.at(rx, ry);
                let dev = [
                    v[0] - (o[0] + rx as f64 * dx),
                    v[1] - (o[1] + ry as f64 * dy),
                    v[2],
                ];
                for (w, d) in worst.iter_mut().zip(dev) {
                    if d.abs() > w.0.abs() {
                        *w = (d, rx, ry);
                    }
                }
            }
        }
        worst
    }
}

/// Grid positions of a `(n0, n1, 3)` or `(3, n0, n1)` dataset as row-major `(n0, n1, 3)`.
fn grid_positions(
    ds: &h5::Dataset,
    name: &str,
    channels_first: bool,
    limit: u64,
    ctx: Ctx<'_>,
) -> Result<Vec<f64>, CaptureError> {
    let v = read_f64(ds, name, limit, ctx)?;
    if !channels_first {
        return Ok(v);
    }
    let sh = ds.shape();
    let (n0, n1) = (sh[1], sh[2]);
    let mut out = vec![0.0; v.len()];
    for c in 0..3 {
        for i in 0..n0 * n1 {
            out[i * 3 + c] = v[c * n0 * n1 + i];
        }
    }
    Ok(out)
}

/// The shift (bins) of each wall point `iy·nx + ix` that removes the first and last bounces
/// (see the module docs), and the note saying so.
fn bounce_shifts(
    wall: &Grid2,
    acquisition: Acquisition,
    sensor_origin: [f64; 3],
    laser_origin: [f64; 3],
    bin_m: f64,
) -> (Vec<usize>, String) {
    let (ny, nx) = wall.shape();
    let pairs = (0..ny).flat_map(|iy| {
        (0..nx).map(move |ix| {
            let sp = [wall.x.coord(ix), wall.y.coord(iy), 0.0];
            let spot = match acquisition {
                Acquisition::Confocal => sp,
                Acquisition::NonConfocal { laser } => laser,
            };
            (spot, sp)
        })
    });
    pair_bounce_shifts(pairs, sensor_origin, laser_origin, bin_m)
}

/// The shift (bins) of each measurement of `(laser spot, sensor point)` pairs that removes the
/// first and last bounces (see the module docs), and the note saying so.
fn pair_bounce_shifts(
    pairs: impl Iterator<Item = ([f64; 3], [f64; 3])>,
    sensor_origin: [f64; 3],
    laser_origin: [f64; 3],
    bin_m: f64,
) -> (Vec<usize>, String) {
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let (mut dmin, mut dmax) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut kmin, mut kmax) = (usize::MAX, 0usize);
    let mut shifts = Vec::with_capacity(pairs.size_hint().0);
    for (spot, sp) in pairs {
        let d = dist(laser_origin, spot) + dist(sensor_origin, sp);
        dmin = dmin.min(d);
        dmax = dmax.max(d);
        let k = (d / bin_m).round().max(0.0) as usize;
        kmin = kmin.min(k);
        kmax = kmax.max(k);
        shifts.push(k);
    }
    let note = format!(
        "first and last bounces removed: laser origin -> laser spot plus sensor point -> sensor \
         origin = {dmin:.6} .. {dmax:.6} m, each response moved {kmin} .. {kmax} bins earlier \
         (rounded to whole bins: at most half a bin off)"
    );
    (shifts, note)
}

/// Moves each wall point's response `shifts[iy·nx + ix]` bins earlier (zeros shifted in).
fn apply_shifts(data: &mut Array3<f32>, shifts: &[usize]) {
    let (ny, nx, _) = data.dim();
    for iy in 0..ny {
        for ix in 0..nx {
            shift_lane(data.slice_mut(s![iy, ix, ..]), shifts[iy * nx + ix]);
        }
    }
}

/// Moves each row `i` of `data` (`(P, nt)`) `shifts[i]` bins earlier (zeros shifted in).
fn apply_row_shifts(data: &mut Array2<f32>, shifts: &[usize]) {
    for (row, &k) in data.rows_mut().into_iter().zip(shifts) {
        shift_lane(row, k);
    }
}

/// Moves one response `k` bins earlier (zeros shifted in from beyond the end).
fn shift_lane(mut lane: ArrayViewMut1<'_, f32>, k: usize) {
    let nt = lane.len();
    for b in 0..nt {
        // `k < nt - b`: no overflow for any k (b < nt).
        lane[b] = if k < nt - b { lane[b + k] } else { 0.0 };
    }
}

/// A block read from the file that does not hold whole bins of every point ([`add_block`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a block of {values} values does not hold {bins} bins of {points} points")]
struct BlockShapeError {
    values: usize,
    bins: usize,
    points: usize,
}

/// Bins per tile of [`add_block`]'s transpose: 16 f32, one 64-byte cache line per point.
const TILE_BINS: usize = 16;

/// Adds a block read from the file to `out` (`(ny, nx, nt)`, standard layout) at bins
/// `b0..b0 + tb`. `time_first`: the block is `(reps, tb, n0·n1)` row-major (tal, Zaragoza
/// normal), else `(n0·n1, tb, reps)` (Zaragoza reversed); `reps` (colours) are summed.
fn add_block(
    out: &mut Array3<f32>,
    targets: &[usize],
    b0: usize,
    tb: usize,
    block: &ndarray::ArrayViewD<'_, f32>,
    time_first: bool,
) -> Result<(), BlockShapeError> {
    let np = targets.len();
    let block = block.as_standard_layout();
    let vals = block.as_slice().expect("standard layout");
    if tb == 0 || np == 0 || !vals.len().is_multiple_of(tb * np) {
        return Err(BlockShapeError {
            values: vals.len(),
            bins: tb,
            points: np,
        });
    }
    let reps = vals.len() / (tb * np);
    let o = out.as_slice_mut().expect("standard layout");
    if time_first {
        // A transpose: tiles of TILE_BINS bins, so that each point's bins of a tile are one
        // contiguous write (a cache line) instead of a write a whole response (nt values)
        // apart per value. The same sums per value in the same order (colours in turn).
        for rows in vals.chunks_exact(tb * np) {
            for j0 in (0..tb).step_by(TILE_BINS) {
                let nb = TILE_BINS.min(tb - j0);
                let tile = &rows[j0 * np..(j0 + nb) * np];
                for (p, &t) in targets.iter().enumerate() {
                    let at = t + b0 + j0;
                    for (j, d) in o[at..at + nb].iter_mut().enumerate() {
                        *d += tile[j * np + p];
                    }
                }
            }
        }
    } else {
        for (p, chunk) in vals.chunks_exact(tb * reps).enumerate() {
            let base = targets[p] + b0;
            for (j, bin) in chunk.chunks_exact(reps).enumerate() {
                o[base + j] += bin.iter().sum::<f32>();
            }
        }
    }
    Ok(())
}

/// A capture file's time axis.
#[derive(Debug, Clone, Copy)]
struct TimeAxis {
    /// Bin width (m of optical path), after `resolve_file_bin`.
    bin_m: f64,
    /// Optical path of bin 0 (m).
    t0_m: f64,
    /// Where the bin width came from.
    source: TimeSource,
}

/// The bin width and time origin (m of optical path) from the datasets `[bin, t0]`; an absent
/// or empty `t0` is 0 with `t0_absent_note`.
fn read_time_axis(
    file: &h5::File,
    [bin_name, t0_name]: [&str; 2],
    t0_absent_note: &str,
    opts: &ReadOptions,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<TimeAxis, CaptureError> {
    let bin_m = read_scalar(&dataset(file, bin_name, ctx)?, bin_name, "m", ctx)?;
    if bin_m <= 0.0 {
        return Err(ctx.invalid(format!(
            "{bin_name} = {bin_m} m: the bin width must be > 0 (m of optical path)"
        )));
    }
    let t0_m = match opt_dataset(file, t0_name, ctx)? {
        Some(ds) => read_scalar(&ds, t0_name, "m", ctx)?,
        None => {
            notes.push(t0_absent_note.into());
            0.0
        }
    };
    let (bin_m, source) = resolve_file_bin(bin_m, opts, notes);
    Ok(TimeAxis {
        bin_m,
        t0_m,
        source,
    })
}

fn resolve_file_bin(bin_m: f64, opts: &ReadOptions, notes: &mut Vec<String>) -> (f64, TimeSource) {
    capture::resolve_bin(
        Some(TimeValue {
            value: bin_m,
            unit: TimeUnit::Metres,
        }),
        opts,
        None,
        notes,
    )
    .expect("a file value is given")
}

/// f64 values of the grid positions read besides the counts for an `(n0, n1)` grid: its
/// positions, and (tal's laser grid, Zaragoza's transposed copy) as many again.
fn grid_values(n0: usize, n1: usize) -> u64 {
    (n0 as u64).saturating_mul(n1 as u64).saturating_mul(6)
}

/// Reads the `(n0, n1)` grid positions of `ds` (see [`grid_positions`]) and maps them onto the
/// wall ([`regular_wall`]). Returns the positions and the map.
fn wall_map(
    ds: &h5::Dataset,
    name: &str,
    channels_first: bool,
    [n0, n1]: [usize; 2],
    opts: &ReadOptions,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<(Vec<f64>, WallMap), CaptureError> {
    let g = grid_positions(ds, name, channels_first, opts.max_bytes, ctx)?;
    let map = regular_wall(&g, n0, n1, ctx, notes)?;
    Ok((g, map))
}

/// The sensor and laser device origins (m), from the datasets `names`, for removing the first
/// and last bounces. A missing one is refused: "{before}'{name}' (device origin, m) is missing:
/// {after}".
fn device_origins(
    file: &h5::File,
    names: [&str; 2],
    [before, after]: [&str; 2],
    ctx: Ctx<'_>,
) -> Result<[[f64; 3]; 2], CaptureError> {
    let origin = |name: &str| -> Result<[f64; 3], CaptureError> {
        let ds = opt_dataset(file, name, ctx)?.ok_or_else(|| {
            ctx.invalid(format!(
                "{before}'{name}' (device origin, m) is missing: {after}"
            ))
        })?;
        read_point(&ds, name, ctx)
    };
    Ok([origin(names[0])?, origin(names[1])?])
}

/// The metadata of a capture of `(n0, n1, nt)` file samples mapped onto `wall`, once its
/// checks pass (the acquisition noted last); `data_source` names the counts' dataset.
fn capture_meta(
    format: CaptureFormat,
    wall: Grid2,
    [n0, n1, nt]: [usize; 3],
    time: TimeAxis,
    acquisition: Acquisition,
    mut notes: Vec<String>,
    data_source: String,
) -> CaptureMeta {
    notes.push(format!(
        "{}; time axis in metres of optical path",
        acquisition.name()
    ));
    let (ny, nx) = wall.shape();
    CaptureMeta {
        format,
        shape: [ny, nx, nt],
        wall,
        t0_m: time.t0_m,
        bin_m: time.bin_m,
        time_source: time.source,
        acquisition,
        notes,
        read_bytes: capture_read_bytes([n0, n1, nt], grid_values(n0, n1)),
        data_source,
    }
}

// ---------------------------------------------------------------------------------------------
// tal

/// tal `H_format` values after decoding.
#[derive(Debug, Clone, Copy, PartialEq)]
enum HFormat {
    TSxSy,
    TLxLySxSy,
    /// `H` `(T, Si)`: a list of sensor points.
    TSi,
    /// `H` `(T, Li, Si)`: every point of a laser list with every point of a sensor list.
    TLiSi,
    Other(&'static str),
    Number(i64),
}

impl HFormat {
    /// The format as tal names it (a number tal does not know as itself).
    fn name(self) -> String {
        match self {
            HFormat::TSxSy => "T_Sx_Sy".into(),
            HFormat::TLxLySxSy => "T_Lx_Ly_Sx_Sy".into(),
            HFormat::TSi => "T_Si".into(),
            HFormat::TLiSi => "T_Li_Si".into(),
            HFormat::Other(n) => n.into(),
            HFormat::Number(n) => n.to_string(),
        }
    }
}

/// What reading the counts of a tal file needs besides its metadata.
struct TalParts {
    h: h5::Dataset,
    /// `H` is 5-D (`T_Lx_Ly_Sx_Sy` with one laser point).
    five: bool,
    map: WallMap,
    n1: usize,
    /// Bounce removal shifts per wall point, when the times include them.
    shifts: Option<Vec<usize>>,
}

fn tal_from_file(
    file: &h5::File,
    path: &Path,
    opts: &ReadOptions,
) -> Result<CaptureFile, CaptureError> {
    let ctx = Ctx { path, fmt: TAL };
    let (meta, p) = tal_parts(file, path, opts, true)?;
    let [ny, nx, nt] = meta.shape;
    // H[b, i0, i1] (row-major (T, Sx, Sy)), read a block of bins at a time into the wall
    // layout: memory stays at the counts plus one block.
    let mut data = Array3::<f32>::zeros((ny, nx, nt));
    let targets = p.map.targets(p.n1, nt);
    let step = bins_per_block(ny * nx);
    for b0 in (0..nt).step_by(step) {
        let b1 = (b0 + step).min(nt);
        let block: ArrayD<f32> = if p.five {
            p.h.read_slice(s![b0..b1, 0, 0, .., ..])
        } else {
            p.h.read_slice(s![b0..b1, .., ..])
        }
        .map_err(|e| ctx.invalid(format!("'H' cannot be read as float32 counts: {e}")))?;
        add_block(&mut data, &targets, b0, b1 - b0, &block.view(), true)
            .map_err(|e| ctx.invalid(format!("'H' bins {b0}..{b1}: {e}")))?;
    }
    capture::check_finite(path, &data)?;
    if let Some(sh) = &p.shifts {
        apply_shifts(&mut data, sh);
    }
    Ok(CaptureFile {
        data,
        wall: meta.wall,
        t0_m: meta.t0_m,
        bin_m: meta.bin_m,
        time_source: meta.time_source,
        acquisition: meta.acquisition,
        format: CaptureFormat::TalHdf5,
        notes: meta.notes,
    })
}

/// The metadata of a tal capture and what reading its counts needs; `read_counts`: check
/// first that the counts fit in the memory limit (they are about to be read).
fn tal_parts(
    file: &h5::File,
    path: &Path,
    opts: &ReadOptions,
    read_counts: bool,
) -> Result<(CaptureMeta, TalParts), CaptureError> {
    let ctx = Ctx { path, fmt: TAL };
    let mut notes = Vec::new();
    let h = dataset(file, "H", ctx)?;
    let hs = h.shape();
    let hf_ds = dataset(file, "H_format", ctx)?;
    let hformat = tal_h_format(&hf_ds, hs.len(), ctx, &mut notes)?;
    let (nt, n0, n1) = tal_h_axes(hformat, &hs, ctx, &mut notes)?;
    if read_counts {
        check_capture_memory(&h, "H", [n0, n1, nt], grid_values(n0, n1), opts, ctx)?;
    }
    let h_desc = format!("H_format {} (H of shape {hs:?})", hformat.name());
    check_tal_grid_formats(
        file,
        GridKind::Grid,
        &h_desc,
        [Some(&[n0, n1, 3][..]), None],
        ctx,
        &mut notes,
    )?;
    let (sg, sgv, map) = tal_sensor_grid(file, [n0, n1], opts, ctx, &mut notes)?;
    let acquisition = tal_acquisition(file, &sg, &sgv, opts, ctx)?;
    let time = tal_time_axis(file, opts, ctx, &mut notes)?;
    let bounces = tal_times_include_bounces(file, ctx, &mut notes)?;

    // The declared size against the limit (when reading) and a contiguous H against the file.
    if read_counts {
        check_read(&h, "H", 4, opts.max_bytes, ctx)?;
    } else {
        check_read(&h, "H", 0, u64::MAX, ctx)?;
    }
    let shifts = if bounces {
        let [so, lo] = tal_device_origins(file, ctx)?;
        let (sh, note) = bounce_shifts(&map.wall, acquisition, so, lo, time.bin_m);
        notes.push(note);
        Some(sh)
    } else {
        None
    };
    let data_source = format!("dataset 'H' of shape {hs:?}");
    let meta = capture_meta(
        CaptureFormat::TalHdf5,
        map.wall,
        [n0, n1, nt],
        time,
        acquisition,
        notes,
        data_source,
    );
    let parts = TalParts {
        h,
        five: hs.len() == 5,
        map,
        n1,
        shifts,
    };
    Ok((meta, parts))
}

/// `sensor_grid_xyz`, of shape `(n0, n1, 3)` as `H`'s grid axes, mapped onto the wall: the
/// dataset, its positions and the map.
fn tal_sensor_grid(
    file: &h5::File,
    [n0, n1]: [usize; 2],
    opts: &ReadOptions,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<(h5::Dataset, Vec<f64>, WallMap), CaptureError> {
    let sg = dataset(file, "sensor_grid_xyz", ctx)?;
    let sgs = sg.shape();
    if sgs != [n0, n1, 3] {
        return Err(ctx.core(NlosError::ShapeMismatch {
            what: "tal sensor_grid_xyz (Sx, Sy, 3) vs H (T, Sx, Sy)",
            expected: vec![n0, n1, 3],
            got: sgs,
        }));
    }
    let (sgv, map) = wall_map(&sg, "sensor_grid_xyz", false, [n0, n1], opts, ctx, notes)?;
    notes.push(map.describe("tal H (T, Sx, Sy) and sensor_grid_xyz"));
    Ok((sg, sgv, map))
}

/// The `H_format` of a tal file whose `H` has `h_rank` axes: the enum of any tal version, or
/// a plain integer in the oldest numbering.
fn tal_h_format(
    hf_ds: &h5::Dataset,
    h_rank: usize,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<HFormat, CaptureError> {
    const HF_NAMES: [&str; 6] = [
        "UNKNOWN",
        "T_Sx_Sy",
        "T_Lx_Ly_Sx_Sy",
        "T_Si",
        "T_Li_Si",
        "T_Si_Li",
    ];
    Ok(
        match read_tal_enum::<HFormatAnyVersion>(hf_ds, "H_format", &HF_NAMES, ctx)? {
            Ok(HFormatAnyVersion::TSxSy) => HFormat::TSxSy,
            Ok(HFormatAnyVersion::TLxLySxSy) => HFormat::TLxLySxSy,
            Ok(HFormatAnyVersion::Unknown) => HFormat::Other("UNKNOWN"),
            Ok(HFormatAnyVersion::TSi) => HFormat::TSi,
            Ok(HFormatAnyVersion::TLiSi) => HFormat::TLiSi,
            Ok(HFormatAnyVersion::TSiLi) => HFormat::Other("T_Si_Li"),
            Err(1) => HFormat::TSxSy,
            Err(0) if h_rank == 3 => {
                notes.push(
                    "H_format is the plain integer 0 with a 3-D H: read as T_Sx_Sy of the oldest \
                     tal numbering (0 is UNKNOWN in the current one)"
                        .into(),
                );
                HFormat::TSxSy
            }
            Err(0) => HFormat::Other("UNKNOWN"),
            Err(2) => HFormat::TLxLySxSy,
            Err(3) => HFormat::TSi,
            Err(4) => HFormat::TLiSi,
            Err(n) => HFormat::Number(n),
        },
    )
}

/// `(T, n0, n1)` of `H` of shape `hs` in `hformat`, accepting a single laser point in
/// `T_Lx_Ly_Sx_Sy`; every axis must be non-empty.
fn tal_h_axes(
    hformat: HFormat,
    hs: &[usize],
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<(usize, usize, usize), CaptureError> {
    let (nt, n0, n1) = match (hformat, hs) {
        (HFormat::TSxSy, &[t, a, b]) => (t, a, b),
        (HFormat::TSxSy, _) => {
            return Err(ctx.invalid(format!(
                "H has shape {hs:?}; H_format T_Sx_Sy needs 3 axes (T, Sx, Sy)"
            )));
        }
        (HFormat::TLxLySxSy, &[t, 1, 1, a, b]) => {
            notes.push("H_format T_Lx_Ly_Sx_Sy with a single laser point: read as T_Sx_Sy".into());
            (t, a, b)
        }
        (HFormat::TLxLySxSy, &[_, lx, ly, _, _]) if lx.saturating_mul(ly) > 1 => {
            return Err(ctx.unsupported(format!(
                "H_format T_Lx_Ly_Sx_Sy with H of shape {hs:?} is an exhaustive capture ({lx} x \
                 {ly} laser points, each with the whole sensor grid): read it with \
                 io::hdf5::read_tal_pairs (nlos reconstruct does); read_tal reads T_Sx_Sy \
                 captures, confocal or with one laser point"
            )));
        }
        (HFormat::TLxLySxSy, _) => {
            return Err(ctx.invalid(format!(
                "H has shape {hs:?}; H_format T_Lx_Ly_Sx_Sy needs 5 axes (T, Lx, Ly, Sx, Sy), \
                 each with at least one sample"
            )));
        }
        (HFormat::TSi | HFormat::TLiSi, _) => {
            let (name, axes) = if hformat == HFormat::TSi {
                ("T_Si", "(T, Si), a list of sensor points")
            } else {
                (
                    "T_Li_Si",
                    "(T, Li, Si), a list of laser points with a list of sensor points",
                )
            };
            return Err(ctx.unsupported(format!(
                "H_format {name} is not supported by read_tal: H {axes} (here of shape {hs:?}), \
                 is a point-list capture: read it with io::hdf5::read_tal_pairs (nlos \
                 reconstruct does); read_tal reads T_Sx_Sy captures, confocal or with one laser \
                 point"
            )));
        }
        (HFormat::Other(name), _) => {
            return Err(ctx.unsupported(format!(
                "H_format {name} is not supported; supported: T_Sx_Sy (confocal or one laser \
                 point: read_tal; a laser point per sensor point: read_tal_pairs), and \
                 T_Lx_Ly_Sx_Sy, T_Si, T_Li_Si (io::hdf5::read_tal_pairs)"
            )));
        }
        (HFormat::Number(n), _) => {
            return Err(ctx.unsupported(format!(
                "H_format {n} is not a known tal format number (0 UNKNOWN, 1 T_Sx_Sy, 2 \
                 T_Lx_Ly_Sx_Sy, 3 T_Si, 4 T_Li_Si); supported: T_Sx_Sy, and T_Lx_Ly_Sx_Sy, \
                 T_Si, T_Li_Si (io::hdf5::read_tal_pairs)"
            )));
        }
    };
    if nt == 0 || n0 == 0 || n1 == 0 {
        return Err(ctx.invalid(format!(
            "dataset 'H' (T, Sx, Sy) has shape {hs:?}: every axis needs at least one sample"
        )));
    }
    Ok((nt, n0, n1))
}

/// What a tal grid dataset holds, as its grid format says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GridKind {
    /// `N_3`: a list of points `(N, 3)`.
    List,
    /// `X_Y_3`: a grid of points `(X, Y, 3)`.
    Grid,
}

impl GridKind {
    fn name(self) -> &'static str {
        match self {
            GridKind::List => "N_3",
            GridKind::Grid => "X_Y_3",
        }
    }

    fn describe(self) -> &'static str {
        match self {
            GridKind::List => "a list of points (N, 3)",
            GridKind::Grid => "a grid of points (X, Y, 3)",
        }
    }

    /// The kind a positions dataset of shape `s` has by its shape, if either.
    fn of_shape(s: &[usize]) -> Option<Self> {
        match s {
            [_, 3] => Some(GridKind::List),
            [_, _, 3] => Some(GridKind::Grid),
            _ => None,
        }
    }
}

/// Checks `sensor_grid_format` and `laser_grid_format` (when present) against `kind`, the grid
/// kind of the file's `H` layout (`h_desc`, for messages: its format and shape), and against
/// the shapes of `sensor_grid_xyz` and `laser_grid_xyz`: a format other than `kind`, or a
/// dataset shaped as the other kind (`(N, 3)` for `X_Y_3`, `(X, Y, 3)` for `N_3`), is refused
/// naming the shapes (`expected`: the shapes `H` implies for the sensor and laser positions,
/// where it fixes one). `UNKNOWN` is read as `kind` (noted); a dataset of one point (3 values)
/// is both a 1-point list and a 1 x 1 grid.
fn check_tal_grid_formats(
    file: &h5::File,
    kind: GridKind,
    h_desc: &str,
    expected: [Option<&[usize]>; 2],
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<(), CaptureError> {
    let names = [
        ("sensor_grid_format", "sensor_grid_xyz"),
        ("laser_grid_format", "laser_grid_xyz"),
    ];
    for ((name, xyz_name), want) in names.into_iter().zip(expected) {
        let Some(ds) = opt_dataset(file, name, ctx)? else {
            continue;
        };
        let declared =
            match read_tal_enum::<GridFormatTal>(&ds, name, &["UNKNOWN", "N_3", "X_Y_3"], ctx)? {
                Ok(GridFormatTal::N3) | Err(1) => GridKind::List,
                Ok(GridFormatTal::XY3) | Err(2) => GridKind::Grid,
                Ok(GridFormatTal::Unknown) | Err(0) => {
                    notes.push(format!(
                        "{name} is UNKNOWN (or 0): treated as {} ({h_desc})",
                        kind.name()
                    ));
                    continue;
                }
                Err(n) => {
                    return Err(ctx.unsupported(format!(
                        "{name} = {n} is not a known tal grid format (1 N_3, 2 X_Y_3)"
                    )));
                }
            };
        // A missing positions dataset is refused where it is read.
        let Some(xyz) = opt_dataset(file, xyz_name, ctx)? else {
            continue;
        };
        if declared_count(&xyz) == Some(3) {
            continue;
        }
        let shape = xyz.shape();
        // The shape H implies, where it fixes one and the dataset has another.
        let want = want.filter(|w| *w != shape.as_slice());
        if declared != kind {
            return Err(ctx.invalid(format!(
                "{name} is {} ({}) but {h_desc} needs {} positions ({}); {xyz_name} has shape \
                 {shape:?}{}",
                declared.name(),
                declared.describe(),
                kind.name(),
                kind.describe(),
                want.map_or(String::new(), |w| format!(" (expected shape {w:?})")),
            )));
        }
        if let Some(k) = GridKind::of_shape(&shape)
            && k != declared
        {
            return Err(ctx.invalid(format!(
                "{xyz_name} has shape {shape:?}, {}, but {name} is {}, {}, as {h_desc} needs{}",
                k.describe(),
                declared.name(),
                declared.describe(),
                want.map_or(String::new(), |w| format!(": expected shape {w:?}")),
            )));
        }
    }
    Ok(())
}

/// Confocal (`laser_grid_xyz` equal to the sensor grid `sg`, positions `sgv`) or one laser
/// point; anything else is refused (a paired capture with a message pointing to
/// [`read_tal_pairs`]).
fn tal_acquisition(
    file: &h5::File,
    sg: &h5::Dataset,
    sgv: &[f64],
    opts: &ReadOptions,
    ctx: Ctx<'_>,
) -> Result<Acquisition, CaptureError> {
    match tal_laser_grid(file, &sg.shape(), sgv, opts, ctx)? {
        TalLaserGrid::Confocal => Ok(Acquisition::Confocal),
        TalLaserGrid::One(laser) => Ok(Acquisition::NonConfocal { laser }),
        TalLaserGrid::Paired(_) => Err(ctx.unsupported(
            "laser_grid_xyz has the sensor grid's shape but other positions: a paired capture \
             (one laser point per sensor point): read it with io::hdf5::read_tal_pairs (nlos \
             reconstruct does); read_tal reads confocal (laser grid = sensor grid) or one-laser-\
             point captures",
        )),
    }
}

/// What `laser_grid_xyz` of a `T_Sx_Sy` capture holds.
#[derive(Debug, Clone, PartialEq)]
enum TalLaserGrid {
    /// Equal to the sensor grid (`np.allclose`).
    Confocal,
    /// One laser point (m).
    One([f64; 3]),
    /// The sensor grid's shape, other positions: the laser point of each sensor point
    /// (row-major `(Sx, Sy, 3)`, m).
    Paired(Vec<f64>),
}

/// Reads `laser_grid_xyz` of a `T_Sx_Sy` capture whose sensor grid has shape `sgs` and
/// positions `sgv`: confocal, one laser point or paired; any other shape is refused.
fn tal_laser_grid(
    file: &h5::File,
    sgs: &[usize],
    sgv: &[f64],
    opts: &ReadOptions,
    ctx: Ctx<'_>,
) -> Result<TalLaserGrid, CaptureError> {
    let lg = dataset(file, "laser_grid_xyz", ctx).map_err(|_| {
        ctx.invalid(
            "dataset 'laser_grid_xyz' is missing: it tells confocal (equal to \
             sensor_grid_xyz) from single-laser (one point) captures",
        )
    })?;
    if lg.shape() != sgs && declared_count(&lg) != Some(3) {
        return Err(ctx.unsupported(format!(
            "laser_grid_xyz of shape {:?} is neither the sensor grid's shape {sgs:?} nor one \
             point; supported: confocal (laser grid = sensor grid) or one laser point",
            lg.shape(),
        )));
    }
    let lgv = read_f64(&lg, "laser_grid_xyz", opts.max_bytes, ctx)?;
    if lgv.len() == sgv.len() && lg.shape() == sgs {
        // np.allclose defaults, as tal's is_confocal.
        let close = lgv
            .iter()
            .zip(sgv)
            .all(|(a, b)| (a - b).abs() <= 1e-8 + 1e-5 * b.abs());
        Ok(if close {
            TalLaserGrid::Confocal
        } else {
            TalLaserGrid::Paired(lgv)
        })
    } else if lgv.len() == 3 {
        Ok(TalLaserGrid::One(read_point(&lg, "laser_grid_xyz", ctx)?))
    } else {
        Err(ctx.unsupported(format!(
            "laser_grid_xyz of shape {:?}: {} laser points that are not the sensor grid are \
             not supported; supported: confocal (laser grid = sensor grid) or one laser point",
            lg.shape(),
            lgv.len() / 3
        )))
    }
}

/// tal's time axis: `delta_t` and `t_start` (metres of optical path; `t_start` absent or empty:
/// 0, noted), the `--bin-width` flag over the file's.
fn tal_time_axis(
    file: &h5::File,
    opts: &ReadOptions,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<TimeAxis, CaptureError> {
    read_time_axis(
        file,
        ["delta_t", "t_start"],
        "t_start absent or empty: time origin 0 m",
        opts,
        ctx,
        notes,
    )
}

/// tal's `sensor_xyz` and `laser_xyz` (the device origins), needed to remove the first and
/// last bounces.
fn tal_device_origins(file: &h5::File, ctx: Ctx<'_>) -> Result<[[f64; 3]; 2], CaptureError> {
    device_origins(
        file,
        ["sensor_xyz", "laser_xyz"],
        [
            "t_accounts_first_and_last_bounces is true but ",
            "the first and last bounces cannot be removed",
        ],
        ctx,
    )
}

/// `t_accounts_first_and_last_bounces`: whether the times include the first and last bounces
/// (false when absent, noted).
fn tal_times_include_bounces(
    file: &h5::File,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<bool, CaptureError> {
    Ok(
        match opt_dataset(file, "t_accounts_first_and_last_bounces", ctx)? {
            Some(ds) => read_flag(&ds, "t_accounts_first_and_last_bounces", ctx)?,
            None => {
                notes.push(
                    "t_accounts_first_and_last_bounces absent: assumed false (times start at \
                     the wall)"
                        .into(),
                );
                false
            }
        },
    )
}

// ---------------------------------------------------------------------------------------------
// tal exhaustive, paired and point-list captures

/// The measurements of a tal capture with a laser point per measurement, in `H`'s order after
/// its time axis.
struct TalPoints {
    /// Time bins of `H`.
    nt: usize,
    /// The laser spot of each measurement (m).
    lasers: Vec<[f64; 3]>,
    /// The sensor point of each measurement (m).
    sensors: Vec<[f64; 3]>,
}

fn tal_pairs_from_file(
    file: &h5::File,
    path: &Path,
    opts: &ReadOptions,
) -> Result<Option<PairsFile>, CaptureError> {
    let ctx = Ctx { path, fmt: TAL };
    let mut notes = Vec::new();
    let h = dataset(file, "H", ctx)?;
    let hs = h.shape();
    let hf_ds = dataset(file, "H_format", ctx)?;
    let hformat = tal_h_format(&hf_ds, hs.len(), ctx, &mut notes)?;
    let points = match hformat {
        HFormat::TSi => tal_list_points(file, &h, false, opts, ctx, &mut notes)?,
        HFormat::TLiSi => tal_list_points(file, &h, true, opts, ctx, &mut notes)?,
        _ => match tal_grid_points(file, &h, hformat, opts, ctx, &mut notes)? {
            Some(p) => p,
            None => return Ok(None),
        },
    };
    tal_pairs_counts(file, &h, points, opts, ctx, notes).map(Some)
}

/// Checks before reading that the counts of `nl` laser by `ns` sensor points (`nl` = 1: one
/// measurement per sensor point) of `nt` bins, their positions (as f64: the lists and the
/// points of every measurement) and one block fit in the memory limit.
fn check_pairs_memory(
    h: &h5::Dataset,
    [nl, ns, nt]: [usize; 3],
    opts: &ReadOptions,
    ctx: Ctx<'_>,
) -> Result<(), CaptureError> {
    let np = (nl as u64).saturating_mul(ns as u64);
    let grid_f64 = np
        .saturating_mul(6)
        .saturating_add((nl as u64).saturating_add(ns as u64).saturating_mul(3));
    check_capture_memory(h, "H", [nl, ns, nt], grid_f64, opts, ctx)
}

/// The measurements of an exhaustive (`T_Lx_Ly_Sx_Sy`) or paired (`T_Sx_Sy`) capture, or `None`
/// for one that [`read_tal`] reads (confocal, one laser point); other formats are refused with
/// [`read_tal`]'s message.
fn tal_grid_points(
    file: &h5::File,
    h: &h5::Dataset,
    hformat: HFormat,
    opts: &ReadOptions,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<Option<TalPoints>, CaptureError> {
    let hs = h.shape();
    let (nt, lasers_shape, [s0, s1]) = match (hformat, hs.as_slice()) {
        (HFormat::TLxLySxSy, &[t, lx, ly, a, b]) if lx.saturating_mul(ly) > 1 => {
            if t == 0 || a == 0 || b == 0 {
                return Err(ctx.invalid(format!(
                    "dataset 'H' (T, Lx, Ly, Sx, Sy) has shape {hs:?}: every axis needs at \
                     least one sample"
                )));
            }
            (t, Some([lx, ly]), [a, b])
        }
        _ => {
            // The other formats as read_tal: its refusals, or a single-laser T_Lx_Ly_Sx_Sy.
            let (t, a, b) = tal_h_axes(hformat, &hs, ctx, notes)?;
            if hs.len() != 3 {
                return Ok(None);
            }
            (t, None, [a, b])
        }
    };
    let ns = s0.saturating_mul(s1);
    // Checked before anything but the grids is read (a T_Sx_Sy capture once known to be
    // paired, so that one read_tal reads is judged by read_tal's estimate).
    if let Some([lx, ly]) = lasers_shape {
        check_pairs_memory(h, [lx.saturating_mul(ly), ns, nt], opts, ctx)?;
    }
    let h_desc = format!("H_format {} (H of shape {hs:?})", hformat.name());
    let laser_want = lasers_shape.map(|[lx, ly]| [lx, ly, 3]);
    check_tal_grid_formats(
        file,
        GridKind::Grid,
        &h_desc,
        [Some(&[s0, s1, 3][..]), laser_want.as_ref().map(|w| &w[..])],
        ctx,
        notes,
    )?;

    // The sensor grid: any finite points (not necessarily a regular grid, nor z = 0).
    let sg = dataset(file, "sensor_grid_xyz", ctx)?;
    if sg.shape() != [s0, s1, 3] {
        return Err(ctx.core(NlosError::ShapeMismatch {
            what: if lasers_shape.is_some() {
                "tal sensor_grid_xyz (Sx, Sy, 3) vs H (T, Lx, Ly, Sx, Sy)"
            } else {
                "tal sensor_grid_xyz (Sx, Sy, 3) vs H (T, Sx, Sy)"
            },
            expected: vec![s0, s1, 3],
            got: sg.shape(),
        }));
    }
    let sgv = read_f64(&sg, "sensor_grid_xyz", opts.max_bytes, ctx)?;
    let lgv = match lasers_shape {
        Some([lx, ly]) => {
            let lg = dataset(file, "laser_grid_xyz", ctx)?;
            if lg.shape() != [lx, ly, 3] {
                return Err(ctx.core(NlosError::ShapeMismatch {
                    what: "tal laser_grid_xyz (Lx, Ly, 3) vs H (T, Lx, Ly, Sx, Sy)",
                    expected: vec![lx, ly, 3],
                    got: lg.shape(),
                }));
            }
            read_f64(&lg, "laser_grid_xyz", opts.max_bytes, ctx)?
        }
        None => match tal_laser_grid(file, &sg.shape(), &sgv, opts, ctx)? {
            TalLaserGrid::Paired(lgv) => {
                check_pairs_memory(h, [1, ns, nt], opts, ctx)?;
                lgv
            }
            TalLaserGrid::Confocal | TalLaserGrid::One(_) => return Ok(None),
        },
    };
    check_finite_points(
        &sgv,
        "tal sensor_grid_xyz positions (Sx, Sy, xyz)",
        Some(s1),
        ctx,
    )?;
    let (lasers, sensors): (Vec<[f64; 3]>, Vec<[f64; 3]>) = match lasers_shape {
        // Laser (lx, ly) row-major, then sensor (sx, sy) row-major.
        Some([lx, ly]) => {
            check_finite_points(
                &lgv,
                "tal laser_grid_xyz positions (Lx, Ly, xyz)",
                Some(ly),
                ctx,
            )?;
            // Within the memory limit (checked above): the product does not overflow.
            let nl = lx * ly;
            let (lasers, sensors) = (0..nl)
                .flat_map(|li| (0..ns).map(move |si| (li, si)))
                .map(|(li, si)| (list_point(&lgv, li), list_point(&sgv, si)))
                .unzip();
            notes.push(format!(
                "tal exhaustive capture: {lx} x {ly} laser points x {s0} x {s1} sensor points = \
                 {} measurements, ordered by laser point (Lx, Ly) row-major, then sensor point \
                 (Sx, Sy) row-major",
                nl * ns
            ));
            (lasers, sensors)
        }
        // Sensor (sx, sy) row-major with its own laser point.
        None => {
            check_finite_points(
                &lgv,
                "tal laser_grid_xyz positions (Sx, Sy, xyz)",
                Some(s1),
                ctx,
            )?;
            notes.push(format!(
                "tal paired capture: {s0} x {s1} sensor points, each with its own laser point \
                 (laser_grid_xyz), {ns} measurements in (Sx, Sy) row-major order"
            ));
            (0..ns)
                .map(|si| (list_point(&lgv, si), list_point(&sgv, si)))
                .unzip()
        }
    };
    Ok(Some(TalPoints {
        nt,
        lasers,
        sensors,
    }))
}

/// Point `i` of row-major positions `g` (`(…, 3)`, m).
fn list_point(g: &[f64], i: usize) -> [f64; 3] {
    [g[3 * i], g[3 * i + 1], g[3 * i + 2]]
}

/// The measurements of a point-list capture: `T_Si` (`exhaustive` false; `H` `(T, Si)`, a
/// laser list equal to the sensor list, of the same length, or one point) or `T_Li_Si`
/// (`H` `(T, Li, Si)`, every laser point with every sensor point, laser-major).
fn tal_list_points(
    file: &h5::File,
    h: &h5::Dataset,
    exhaustive: bool,
    opts: &ReadOptions,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<TalPoints, CaptureError> {
    let hs = h.shape();
    let (name, axes) = if exhaustive {
        ("T_Li_Si", "(T, Li, Si)")
    } else {
        ("T_Si", "(T, Si)")
    };
    let (nt, nl, ns) = match (exhaustive, hs.as_slice()) {
        (false, &[t, si]) => (t, None, si),
        (true, &[t, li, si]) => (t, Some(li), si),
        _ => {
            return Err(ctx.invalid(format!(
                "H has shape {hs:?}; H_format {name} needs {} axes {axes}",
                if exhaustive { 3 } else { 2 }
            )));
        }
    };
    if hs.contains(&0) {
        return Err(ctx.invalid(format!(
            "dataset 'H' {axes} has shape {hs:?}: every axis needs at least one sample"
        )));
    }
    check_pairs_memory(h, [nl.unwrap_or(1), ns, nt], opts, ctx)?;
    let h_desc = format!("H_format {name} (H {axes} of shape {hs:?})");
    let laser_want = nl.map(|l| [l, 3]);
    check_tal_grid_formats(
        file,
        GridKind::List,
        &h_desc,
        [Some(&[ns, 3][..]), laser_want.as_ref().map(|w| &w[..])],
        ctx,
        notes,
    )?;
    // A list of `n` points `(n, 3)`; one point may also be `(3,)` or `(1, 1, 3)`.
    let is_list = |ds: &h5::Dataset, n: usize| {
        ds.shape() == [n, 3] || (n == 1 && declared_count(ds) == Some(3))
    };

    // The sensor list: any finite points.
    let sg = dataset(file, "sensor_grid_xyz", ctx)?;
    if !is_list(&sg, ns) {
        return Err(ctx.invalid(format!(
            "sensor_grid_xyz has shape {:?} but {h_desc} has {ns} sensor points: expected a \
             list of {ns} points of shape {:?}",
            sg.shape(),
            [ns, 3]
        )));
    }
    let sgv = read_f64(&sg, "sensor_grid_xyz", opts.max_bytes, ctx)?;
    check_finite_points(&sgv, "tal sensor_grid_xyz positions (Si, xyz)", None, ctx)?;
    let lg = dataset(file, "laser_grid_xyz", ctx)?;
    let ls = lg.shape();
    let (lasers, sensors): (Vec<[f64; 3]>, Vec<[f64; 3]>) = match nl {
        Some(nl) => {
            if !is_list(&lg, nl) {
                return Err(ctx.invalid(format!(
                    "laser_grid_xyz has shape {ls:?} but {h_desc} has {nl} laser points: \
                     expected a list of {nl} points of shape {:?}",
                    [nl, 3]
                )));
            }
            let lgv = read_f64(&lg, "laser_grid_xyz", opts.max_bytes, ctx)?;
            check_finite_points(&lgv, "tal laser_grid_xyz positions (Li, xyz)", None, ctx)?;
            notes.push(format!(
                "tal exhaustive point-list capture (H_format T_Li_Si): {nl} laser points x {ns} \
                 sensor points = {} measurements, ordered by laser point, then sensor point \
                 (row li·Si + si is H[:, li, si])",
                nl * ns
            ));
            (0..nl)
                .flat_map(|li| (0..ns).map(move |si| (li, si)))
                .map(|(li, si)| (list_point(&lgv, li), list_point(&sgv, si)))
                .unzip()
        }
        None if ls == [ns, 3] => {
            let lgv = read_f64(&lg, "laser_grid_xyz", opts.max_bytes, ctx)?;
            check_finite_points(&lgv, "tal laser_grid_xyz positions (Si, xyz)", None, ctx)?;
            let sensors: Vec<[f64; 3]> = (0..ns).map(|i| list_point(&sgv, i)).collect();
            // np.allclose defaults, as tal's is_confocal.
            let confocal = lgv
                .iter()
                .zip(&sgv)
                .all(|(a, b)| (a - b).abs() <= 1e-8 + 1e-5 * b.abs());
            if confocal {
                notes.push(format!(
                    "tal point-list capture (H_format T_Si): {ns} sensor points, confocal \
                     (laser_grid_xyz = sensor_grid_xyz: a flattened confocal scan, the laser on \
                     each measurement's sensor point), {ns} measurements in list order"
                ));
                (sensors.clone(), sensors)
            } else {
                notes.push(format!(
                    "tal point-list capture (H_format T_Si): {ns} sensor points, each with its \
                     own laser point (laser_grid_xyz row i), {ns} measurements in list order"
                ));
                ((0..ns).map(|i| list_point(&lgv, i)).collect(), sensors)
            }
        }
        None if declared_count(&lg) == Some(3) => {
            let laser = read_point(&lg, "laser_grid_xyz", ctx)?;
            notes.push(format!(
                "tal point-list capture (H_format T_Si): {ns} sensor points with one laser \
                 point ({:.6}, {:.6}, {:.6}) m, {ns} measurements in list order",
                laser[0], laser[1], laser[2]
            ));
            (0..ns).map(|i| (laser, list_point(&sgv, i))).unzip()
        }
        None => {
            return Err(ctx.invalid(format!(
                "laser_grid_xyz has shape {ls:?} but {h_desc} has {ns} sensor points \
                 (sensor_grid_xyz {:?}): expected the sensor list's shape {:?} (confocal or a \
                 laser point per sensor point) or one point ((1, 3), (3,) or (1, 1, 3))",
                sg.shape(),
                [ns, 3]
            )));
        }
    };
    Ok(TalPoints {
        nt,
        lasers,
        sensors,
    })
}

/// Reads the counts of the measurements `points` from `H` (a row per measurement, in `H`'s order
/// after its time axis) with the time axis, the bounce removal and the flags' warnings.
fn tal_pairs_counts(
    file: &h5::File,
    h: &h5::Dataset,
    points: TalPoints,
    opts: &ReadOptions,
    ctx: Ctx<'_>,
    mut notes: Vec<String>,
) -> Result<PairsFile, CaptureError> {
    let TalPoints {
        nt,
        lasers,
        sensors,
    } = points;
    check_read(h, "H", 4, opts.max_bytes, ctx)?;
    let np = lasers.len();
    let time = tal_time_axis(file, opts, ctx, &mut notes)?;
    let shifts = if tal_times_include_bounces(file, ctx, &mut notes)? {
        let [so, lo] = tal_device_origins(file, ctx)?;
        let pairs = lasers.iter().copied().zip(sensors.iter().copied());
        let (sh, note) = pair_bounce_shifts(pairs, so, lo, time.bin_m);
        notes.push(note);
        Some(sh)
    } else {
        None
    };
    if !opts.orientation.is_identity() {
        capture::warn(
            &mut notes,
            format!(
                "{} ignored for paired captures: the laser and sensor points are used as the \
                 file gives them",
                opts.orientation.describe()
            ),
        );
    }
    if let Some(g) = opts.geometry {
        capture::warn(
            &mut notes,
            format!(
                "{} ignored for paired captures: the HDF5 file gives the laser and sensor \
                 positions",
                g.describe()
            ),
        );
    }

    // H[b, ...] holds the measurements of bin b in their order: read a block of bins at a
    // time into (P, nt) (viewed as (1, P, nt)).
    let rank = h.shape().len();
    let mut data = Array3::<f32>::zeros((1, np, nt));
    let targets: Vec<usize> = (0..np).map(|i| i * nt).collect();
    let step = bins_per_block(np);
    for b0 in (0..nt).step_by(step) {
        let b1 = (b0 + step).min(nt);
        let block: ArrayD<f32> = match rank {
            2 => h.read_slice(s![b0..b1, ..]),
            3 => h.read_slice(s![b0..b1, .., ..]),
            // T_Lx_Ly_Sx_Sy (the layouts above have 2, 3 or 5 axes).
            _ => h.read_slice(s![b0..b1, .., .., .., ..]),
        }
        .map_err(|e| ctx.invalid(format!("'H' cannot be read as float32 counts: {e}")))?;
        add_block(&mut data, &targets, b0, b1 - b0, &block.view(), true)
            .map_err(|e| ctx.invalid(format!("'H' bins {b0}..{b1}: {e}")))?;
    }
    let mut data = data
        .into_shape_with_order((np, nt))
        .expect("(1, P, nt) in standard layout");
    if let Some((idx, v)) = data.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(ctx.core(NlosError::NonFinite {
            what: "paired capture counts (measurement, bin)",
            value: v.to_string(),
            index: vec![idx.0, idx.1],
        }));
    }
    if let Some(sh) = &shifts {
        apply_row_shifts(&mut data, sh);
    }
    notes.push(
        "laser spot and sensor point per measurement; time axis in metres of optical path".into(),
    );
    let capture = PairedCapture::new(data, lasers, sensors, time.t0_m, time.bin_m)
        .map_err(|e| ctx.core(e))?;
    Ok(PairsFile {
        capture,
        format: CaptureFormat::TalHdf5,
        time_source: time.source,
        notes,
    })
}

/// Refuses a non-finite coordinate of the row-major positions `g`: `(n0, n1, 3)` with `n1`
/// given, else a list `(n, 3)` (the index in the message follows).
fn check_finite_points(
    g: &[f64],
    what: &'static str,
    n1: Option<usize>,
    ctx: Ctx<'_>,
) -> Result<(), CaptureError> {
    match g.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(ctx.core(NlosError::NonFinite {
            what,
            value: g[k].to_string(),
            index: match n1 {
                Some(n1) => vec![k / 3 / n1, k / 3 % n1, k % 3],
                None => vec![k / 3, k % 3],
            },
        })),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------------------------------------
// Zaragoza

/// Axis roles of a Zaragoza `data` array.
#[derive(Debug, Clone, Copy)]
struct ZLayout {
    /// `data` is reversed (`(s0, s1, bounces, t, colors)`).
    reversed: bool,
    /// 7-D with two unit laser axes.
    seven: bool,
    nt: usize,
    n0: usize,
    n1: usize,
    colors: usize,
    bounces: usize,
}

/// What reading the counts of a Zaragoza file needs besides its metadata.
struct ZarParts {
    data: h5::Dataset,
    layout: ZLayout,
    map: WallMap,
    shifts: Vec<usize>,
}

fn zaragoza_from_file(
    file: &h5::File,
    path: &Path,
    opts: &ReadOptions,
) -> Result<CaptureFile, CaptureError> {
    let ctx = Ctx { path, fmt: ZAR };
    let (meta, p) = zaragoza_parts(file, path, opts, true)?;
    let (layout, data_ds) = (p.layout, &p.data);
    let ZLayout {
        nt,
        n0,
        n1,
        colors,
        bounces,
        ..
    } = layout;
    // Sum colours and bounces a bounded hyperslab at a time straight into the wall layout:
    // memory stays at the counts plus one block of at most BLOCK_BYTES (a colour axis of
    // millions of entries is read in a few blocks, not one read per colour).
    let (ny, nx) = p.map.wall.shape();
    let mut data = Array3::<f32>::zeros((ny, nx, nt));
    let targets = p.map.targets(n1, nt);
    let plane = n0 * n1;
    let tstep = bins_per_block(plane).min(nt);
    let cstep = ((BLOCK_BYTES / 4) as usize / (plane * tstep)).clamp(1, colors);
    for k in 0..bounces {
        for c0 in (0..colors).step_by(cstep) {
            let c1 = (c0 + cstep).min(colors);
            for b0 in (0..nt).step_by(tstep) {
                let b1 = (b0 + tstep).min(nt);
                let block: ArrayD<f32> = match (layout.reversed, layout.seven) {
                    (false, false) => data_ds.read_slice(s![c0..c1, b0..b1, k, .., ..]),
                    (false, true) => data_ds.read_slice(s![c0..c1, b0..b1, k, .., .., 0, 0]),
                    (true, false) => data_ds.read_slice(s![.., .., k, b0..b1, c0..c1]),
                    (true, true) => data_ds.read_slice(s![0, 0, .., .., k, b0..b1, c0..c1]),
                }
                .map_err(|e| {
                    ctx.h5(
                        &format!("reading data (colours {c0}..{c1}, bounce {k}, bins {b0}..{b1})"),
                        e,
                    )
                })?;
                add_block(
                    &mut data,
                    &targets,
                    b0,
                    b1 - b0,
                    &block.view(),
                    !layout.reversed,
                )
                .map_err(|e| ctx.invalid(format!("data (colours {c0}..{c1}, bounce {k}): {e}")))?;
            }
        }
    }
    capture::check_finite(path, &data)?;
    apply_shifts(&mut data, &p.shifts);
    Ok(CaptureFile {
        data,
        wall: meta.wall,
        t0_m: meta.t0_m,
        bin_m: meta.bin_m,
        time_source: meta.time_source,
        acquisition: meta.acquisition,
        format: CaptureFormat::ZaragozaHdf5,
        notes: meta.notes,
    })
}

/// The metadata of a Zaragoza capture and what reading its counts needs; `read_counts`: check
/// first that the counts fit in the memory limit (they are about to be read).
fn zaragoza_parts(
    file: &h5::File,
    path: &Path,
    opts: &ReadOptions,
    read_counts: bool,
) -> Result<(CaptureMeta, ZarParts), CaptureError> {
    let ctx = Ctx { path, fmt: ZAR };
    let mut notes = Vec::new();
    let data_ds = dataset(file, "data", ctx)?;
    let ds_shape = data_ds.shape();
    let pos = dataset(file, "cameraGridPositions", ctx)?;
    let layout = zaragoza_layout(&ds_shape, &pos.shape(), ctx)?;
    let (nt, n0, n1) = (layout.nt, layout.n0, layout.n1);
    if read_counts {
        check_capture_memory(
            &data_ds,
            "data",
            [n0, n1, nt],
            grid_values(n0, n1),
            opts,
            ctx,
        )?;
        check_summed_source(&data_ds, opts, ctx)?;
    }
    check_zaragoza_grid_size(file, layout, &ds_shape, ctx)?;
    let map = zaragoza_wall(&pos, layout, opts, ctx, &mut notes)?;
    let acquisition = zaragoza_acquisition(file, layout.seven, &ds_shape, ctx, &mut notes)?;
    let time = read_time_axis(
        file,
        ["deltaT", "t0"],
        "t0 absent: time origin 0 m",
        opts,
        ctx,
        &mut notes,
    )?;
    let [so, lo] = device_origins(
        file,
        ["cameraPosition", "laserPosition"],
        [
            "",
            "Zaragoza times include the first and last bounces, which cannot be removed \
             without it",
        ],
        ctx,
    )?;

    // A contiguous data set must lie within the file.
    check_read(&data_ds, "data", 0, u64::MAX, ctx)?;
    let (colors, bounces) = (layout.colors, layout.bounces);
    if colors * bounces > 1 {
        notes.push(format!(
            "summed {colors} colour channel(s) and {bounces} bounce bin(s) of data"
        ));
    }
    let (shifts, note) = bounce_shifts(&map.wall, acquisition, so, lo, time.bin_m);
    notes.push(note);
    let data_source = format!("dataset 'data' of shape {ds_shape:?}");
    let meta = capture_meta(
        CaptureFormat::ZaragozaHdf5,
        map.wall,
        [n0, n1, nt],
        time,
        acquisition,
        notes,
        data_source,
    );
    let parts = ZarParts {
        data: data_ds,
        layout,
        map,
        shifts,
    };
    Ok((meta, parts))
}

/// The layout of Zaragoza `data` of shape `d` with `cameraGridPositions` of shape `ps`:
/// normal or reversed, 5-D or 7-D (two laser axes of size 1); every axis must be non-empty.
fn zaragoza_layout(d: &[usize], ps: &[usize], ctx: Ctx<'_>) -> Result<ZLayout, CaptureError> {
    // The two laser axes of 7-D data must be of size 1 (one laser point).
    let check_laser_axes = |l0: usize, l1: usize| {
        if l0 != 1 || l1 != 1 {
            return Err(ctx.unsupported(format!(
                "data of shape {d:?} has {l0} x {l1} laser points (exhaustive capture); \
                 supported: confocal or one laser point"
            )));
        }
        Ok(())
    };
    let normal = ps.len() == 3
        && ps[0] == 3
        && (d.len() == 5 || d.len() == 7)
        && d[3] == ps[1]
        && d[4] == ps[2];
    let reversed = ps.len() == 3 && ps[2] == 3 && (d.len() == 5 || d.len() == 7) && {
        let o = d.len() - 5;
        d[o] == ps[0] && d[o + 1] == ps[1]
    };
    let layout = if normal {
        if d.len() == 7 {
            check_laser_axes(d[5], d[6])?;
        }
        ZLayout {
            reversed: false,
            seven: d.len() == 7,
            nt: d[1],
            n0: d[3],
            n1: d[4],
            colors: d[0],
            bounces: d[2],
        }
    } else if reversed {
        if d.len() == 7 {
            check_laser_axes(d[0], d[1])?;
        }
        let o = d.len() - 5;
        ZLayout {
            reversed: true,
            seven: d.len() == 7,
            nt: d[o + 3],
            n0: d[o],
            n1: d[o + 1],
            colors: d[o + 4],
            bounces: d[o + 2],
        }
    } else {
        let expect = "data (colors, t, bounces, s1, s0) with cameraGridPositions (3, s1, s0), or \
                      both reversed: data (s0, s1, bounces, t, colors) with cameraGridPositions \
                      (s0, s1, 3) (7-D: two more laser axes of size 1)";
        return Err(ctx.invalid(format!(
            "data has shape {d:?} and cameraGridPositions {ps:?}; expected {expect}"
        )));
    };
    let ZLayout {
        nt,
        n0,
        n1,
        colors,
        bounces,
        ..
    } = layout;
    if nt == 0 || n0 == 0 || n1 == 0 || colors == 0 || bounces == 0 {
        return Err(ctx.invalid(format!(
            "dataset 'data' has shape {d:?}: every axis (colours, bins, bounces, grid) needs at \
             least one sample"
        )));
    }
    Ok(layout)
}

/// `cameraGridPositions` (`pos`, as `layout` orders it) mapped onto the wall.
fn zaragoza_wall(
    pos: &h5::Dataset,
    layout: ZLayout,
    opts: &ReadOptions,
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<WallMap, CaptureError> {
    let name = "cameraGridPositions";
    let n = [layout.n0, layout.n1];
    let (_, map) = wall_map(pos, name, !layout.reversed, n, opts, ctx, notes)?;
    notes.push(map.describe(if layout.reversed {
        "Zaragoza data (s0, s1, bounces, t, colors), file axes 0, 1 = data axes 0, 1"
    } else {
        "Zaragoza data (colors, t, bounces, s1, s0), file axes 0, 1 = data axes 3, 4"
    }));
    Ok(map)
}

/// The optional `t` (bins) and `cameraGridPoints` (grid size) must agree with `data` (of
/// shape `ds_shape`, read as `layout`).
fn check_zaragoza_grid_size(
    file: &h5::File,
    layout: ZLayout,
    ds_shape: &[usize],
    ctx: Ctx<'_>,
) -> Result<(), CaptureError> {
    let ZLayout { nt, n0, n1, .. } = layout;
    if let Some(ds) = opt_dataset(file, "t", ctx)? {
        let t = read_scalar(&ds, "t", "bins", ctx)?;
        if t != nt as f64 {
            return Err(ctx.invalid(format!(
                "'t' says {t} bins but data's time axis has {nt} (data shape {ds_shape:?})"
            )));
        }
    }
    if let Some(ds) = opt_dataset(file, "cameraGridPoints", ctx)? {
        expect_count(&ds, "cameraGridPoints", 2, "the grid size (2 values)", ctx)?;
        let v = read_f64(&ds, "cameraGridPoints", 16, ctx)?;
        let mut a = v.clone();
        a.sort_by(f64::total_cmp);
        let mut b = vec![n0 as f64, n1 as f64];
        b.sort_by(f64::total_cmp);
        if a != b {
            return Err(ctx.invalid(format!(
                "cameraGridPoints {v:?} does not match the grid of data ({n0} x {n1})"
            )));
        }
    }
    Ok(())
}

/// Confocal (`isConfocal` 1, or absent with 5-D data) or one laser point
/// (`laserGridPositions`); `seven`: the data has laser axes.
fn zaragoza_acquisition(
    file: &h5::File,
    seven: bool,
    ds_shape: &[usize],
    ctx: Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<Acquisition, CaptureError> {
    let confocal_flag = match opt_dataset(file, "isConfocal", ctx)? {
        Some(ds) => Some(read_flag(&ds, "isConfocal", ctx)?),
        None => None,
    };
    match (confocal_flag, seven) {
        (Some(true), true) => Err(ctx.invalid(format!(
            "isConfocal is 1 but data is 7-D {ds_shape:?} (laser axes): inconsistent"
        ))),
        (Some(true), false) => Ok(Acquisition::Confocal),
        (None, false) => {
            notes.push("isConfocal absent: 5-D data read as confocal".into());
            Ok(Acquisition::Confocal)
        }
        (_, _) => {
            let lg = dataset(file, "laserGridPositions", ctx)?;
            if declared_count(&lg) != Some(3) {
                return Err(ctx.unsupported(format!(
                    "non-confocal capture with laserGridPositions of shape {:?} ({} points); \
                     supported: confocal or one laser point",
                    lg.shape(),
                    declared_count(&lg).map_or(u64::MAX, |c| c / 3)
                )));
            }
            Ok(Acquisition::NonConfocal {
                laser: read_point(&lg, "laserGridPositions", ctx)?,
            })
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Writer

/// Writes `capture` as a tal HDF5 capture (layout in the module docs), atomically: a temporary
/// file in the same folder renamed onto `path`. Refuses a capture whose data shape does not
/// match its wall grid, an empty time axis, a non-finite or non-positive bin width, a
/// non-finite `t0_m`, laser position or count.
pub fn write_tal(path: &Path, capture: &CaptureFile) -> Result<(), CaptureError> {
    let ctx = Ctx { path, fmt: TAL };
    let (ny, nx, nt) = capture.data.dim();
    if capture.wall.shape() != (ny, nx) {
        return Err(ctx.core(NlosError::ShapeMismatch {
            what: "capture data (ny, nx, nt) vs wall grid (ny, nx)",
            expected: vec![capture.wall.y.len(), capture.wall.x.len(), nt],
            got: vec![ny, nx, nt],
        }));
    }
    if nt == 0 {
        return Err(ctx.core(NlosError::Empty {
            what: "capture time axis",
        }));
    }
    if !(capture.bin_m.is_finite() && capture.bin_m > 0.0) {
        return Err(ctx.core(NlosError::InvalidParameter {
            name: "bin width (m of optical path)",
            value: capture.bin_m.to_string(),
            range: "finite, > 0",
        }));
    }
    if !capture.t0_m.is_finite() {
        return Err(ctx.core(NlosError::InvalidParameter {
            name: "time origin t0 (m of optical path)",
            value: capture.t0_m.to_string(),
            range: "finite",
        }));
    }
    if let Acquisition::NonConfocal { laser } = capture.acquisition
        && laser.iter().any(|v| !v.is_finite())
    {
        return Err(ctx.core(NlosError::InvalidParameter {
            name: "laser position (m)",
            value: format!("{laser:?}"),
            range: "finite",
        }));
    }
    capture::check_finite(path, &capture.data)?;

    let io_err = |op: &'static str| {
        move |source: std::io::Error| CaptureError::Io {
            path: path.to_path_buf(),
            op,
            source,
        }
    };
    if fs::metadata(path).is_ok_and(|m| !m.is_file()) {
        return Err(io_err("cannot write an HDF5 file there")(
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "HDF5 needs a regular file (it seeks), not a device, FIFO or directory",
            ),
        ));
    }
    // A registered temporary (removed on interrupt), staged like every other output.
    let (tmp, file) =
        crate::io::atomic::create_temp(path).map_err(io_err("cannot create a temporary file"))?;
    drop(file);
    let result = write_tal_file(&tmp, capture, ctx).and_then(|()| {
        crate::io::atomic::finish_temp(&tmp, path)
            .map_err(io_err("cannot move the written HDF5 file into place"))
    });
    if result.is_err() {
        crate::io::atomic::discard_temp(&tmp);
    }
    result
}

fn write_tal_file(tmp: &Path, c: &CaptureFile, ctx: Ctx<'_>) -> Result<(), CaptureError> {
    let (ny, nx, nt) = c.data.dim();
    let e = |what: &'static str| move |err: h5::Error| ctx.h5(what, err);
    let file = h5::File::create(tmp).map_err(e("creating the file"))?;
    // H[b, ix, iy] = data[iy, ix, b].
    let h = Array3::from_shape_fn((nt, nx, ny), |(b, ix, iy)| c.data[[iy, ix, b]]);
    file.new_dataset_builder()
        .with_data(&h)
        .create("H")
        .map_err(e("writing H"))?;
    drop(h);
    let grid = Array3::from_shape_fn((nx, ny, 3), |(ix, iy, k)| match k {
        0 => c.wall.x.coord(ix) as f32,
        1 => c.wall.y.coord(iy) as f32,
        _ => 0.0,
    });
    let normals = |a: usize, b: usize| {
        Array3::from_shape_fn((a, b, 3), |(_, _, k)| if k == 2 { 1.0f32 } else { 0.0 })
    };
    let (laser_grid, laser_normals) = match c.acquisition {
        Acquisition::Confocal => (grid.clone(), normals(nx, ny)),
        Acquisition::NonConfocal { laser } => (
            Array3::from_shape_fn((1, 1, 3), |(_, _, k)| laser[k] as f32),
            normals(1, 1),
        ),
    };
    let f32_sets = [
        ("sensor_grid_xyz", &grid),
        ("sensor_grid_normals", &normals(nx, ny)),
        ("laser_grid_xyz", &laser_grid),
        ("laser_grid_normals", &laser_normals),
    ];
    for (n, a) in f32_sets {
        file.new_dataset_builder()
            .with_data(a)
            .create(n)
            .map_err(|err| ctx.h5(&format!("writing {n}"), err))?;
    }
    file.new_dataset::<HFormatTal>()
        .shape([1])
        .create("H_format")
        .and_then(|d| d.write_raw(&[HFormatTal::TSxSy][..]))
        .map_err(e("writing H_format"))?;
    for n in ["sensor_grid_format", "laser_grid_format"] {
        file.new_dataset::<GridFormatTal>()
            .shape([1])
            .create(n)
            .and_then(|d| d.write_raw(&[GridFormatTal::XY3][..]))
            .map_err(|err| ctx.h5(&format!("writing {n}"), err))?;
    }
    for (n, v) in [("delta_t", c.bin_m), ("t_start", c.t0_m)] {
        file.new_dataset::<f64>()
            .shape(())
            .create(n)
            .and_then(|d| d.write_scalar(&v))
            .map_err(|err| ctx.h5(&format!("writing {n}"), err))?;
    }
    file.new_dataset::<bool>()
        .shape(())
        .create("t_accounts_first_and_last_bounces")
        .and_then(|d| d.write_scalar(&false))
        .map_err(e("writing t_accounts_first_and_last_bounces"))?;
    let acq = match c.acquisition {
        Acquisition::Confocal => serde_json::json!("confocal"),
        Acquisition::NonConfocal { laser } => serde_json::json!({ "laser_m": laser }),
    };
    // JSON is valid YAML, which tal parses with yaml.load.
    let info = serde_json::json!({
        "original_format": "nlos",
        "writer": format!("nlos-cli {}", env!("CARGO_PKG_VERSION")),
        "acquisition": acq,
        "source_format": c.format.name(),
        "notes": c.notes,
    });
    let text = serde_json::to_string_pretty(&info).expect("plain data serialises");
    let text = VarLenUnicode::from_str(&text)
        .map_err(|err| ctx.invalid(format!("scene_info text: {err}")))?;
    file.new_dataset::<VarLenUnicode>()
        .shape(())
        .create("scene_info")
        .and_then(|d| d.write_scalar(&text))
        .map_err(e("writing scene_info"))?;
    file.close().map_err(e("closing the file"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_of_partial_bins_is_refused() {
        let mut out = Array3::<f32>::zeros((1, 2, 4));
        let block = ArrayD::<f32>::zeros(vec![5]);
        let e = add_block(&mut out, &[0, 4], 0, 2, &block.view(), true).unwrap_err();
        assert_eq!(
            e.to_string(),
            "a block of 5 values does not hold 2 bins of 2 points"
        );
    }

    /// The tiled transpose against the value-by-value one: two colours, a block of bins
    /// that is not a multiple of the tile, at an offset, into points in scrambled order.
    #[test]
    fn add_block_equals_value_by_value() {
        let (ny, nx, nt) = (3, 5, 53);
        let np = ny * nx;
        let targets: Vec<usize> = (0..np).map(|p| ((p * 7) % np) * nt).collect();
        let (b0, tb, reps) = (4, 37, 2);
        let mut rng = nlos_core::math::rng::SplitMix64::new(11);
        let vals: Vec<f32> = (0..reps * tb * np).map(|_| rng.uniform() as f32).collect();
        let block = ArrayD::from_shape_vec(vec![reps, tb, np], vals.clone()).unwrap();
        let mut out = Array3::<f32>::from_elem((ny, nx, nt), 0.5);
        add_block(&mut out, &targets, b0, tb, &block.view(), true).unwrap();
        let mut want = vec![0.5f32; ny * nx * nt];
        for (rj, chunk) in vals.chunks_exact(np).enumerate() {
            let j = rj % tb;
            for (&t, &v) in targets.iter().zip(chunk) {
                want[t + b0 + j] += v;
            }
        }
        assert_eq!(out.as_slice().unwrap(), &want[..]);
    }
}
