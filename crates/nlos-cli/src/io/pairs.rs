//! Paired captures on disk: a laser spot and a sensor point per measurement
//! ([`nlos_core::transient::pairs::PairedCapture`]).
//!
//! Layouts read:
//! - tal HDF5 (feature `hdf5`, `io::hdf5::read_tal_pairs`): exhaustive
//!   (`H_format` `T_Lx_Ly_Sx_Sy`, `H` `(T, Lx, Ly, Sx, Sy)`, `laser_grid_xyz` `(Lx, Ly, 3)`,
//!   more than one laser point), paired (`T_Sx_Sy` with a `laser_grid_xyz` of the sensor grid's
//!   shape but other positions: one laser spot per sensor point), and the point lists (`N_3`
//!   grids) `T_Si` (`H` `(T, Si)`: confocal — a flattened scan —, paired or one laser spot) and
//!   `T_Li_Si` (`H` `(T, Li, Si)`: an exhaustive list);
//! - NPY + JSON: counts `(P, nt)` and a sidecar with `pairs`: `laser_positions_m` and
//!   `sensor_positions_m`, `P` points `[x, y, z]` (m) each (without `laser_positions_m`: a
//!   confocal flattened scan);
//! - MAT: counts `(P, nt)` (`--var` or the usual names), `--positions NAME` the sensor points and
//!   `--lasers NAME` the laser spots, `(P, 2|3)` each (m).

use std::path::Path;

use nlos_core::transient::pairs::PairedCapture;
use serde::Deserialize;

use crate::io::capture::{
    CaptureError, CaptureFormat, Detected, ReadOptions, TimeSource, TimeUnit, TimeValue,
    check_regular, check_size, detect_file, read_sidecar, resolve_bin, warn,
};
use crate::io::{mat, npy};

/// A paired capture as read, with what the reader assumed.
#[derive(Debug, Clone)]
pub struct PairsFile {
    /// The capture (times in metres of optical path, the device legs removed).
    pub capture: PairedCapture,
    /// The format read.
    pub format: CaptureFormat,
    /// Where the bin width came from.
    pub time_source: TimeSource,
    /// Notes (and `warning: ` notes, see [`super::capture::warnings`]).
    pub notes: Vec<String>,
}

/// The paired capture at `path`, or `None` when the file is a gridded capture (read it with
/// [`super::capture::read_capture`]): tal HDF5 exhaustive or paired layouts, an NPY whose
/// sidecar has `pairs`, or a MAT file with [`ReadOptions::lasers`] (module docs).
pub fn read_pairs(path: &Path, opts: &ReadOptions) -> Result<Option<PairsFile>, CaptureError> {
    match detect_file(path)? {
        Detected::Mat if opts.lasers.is_some() => {
            let m = mat::read_mat_limited(path, opts.max_bytes)?;
            crate::io::capture::pairs_from_mat(&m, path, opts).map(Some)
        }
        Detected::Mat => Ok(None),
        Detected::Npy => {
            let text = read_sidecar(path)?;
            let has_pairs = serde_json::from_str::<serde_json::Value>(&text)
                .ok()
                .is_some_and(|v| v.get("pairs").is_some());
            if !has_pairs {
                return Ok(None);
            }
            refuse_flags(path, opts, "NPY + JSON")?;
            read_npy_pairs(path, &text, opts).map(Some)
        }
        Detected::Hdf5 => {
            refuse_flags(path, opts, "HDF5")?;
            #[cfg(feature = "hdf5")]
            {
                crate::io::hdf5::read_tal_pairs(path, opts)
            }
            #[cfg(not(feature = "hdf5"))]
            {
                Ok(None)
            }
        }
    }
}

/// `--lasers` and the MAT variable flags name MAT variables only.
fn refuse_flags(path: &Path, opts: &ReadOptions, format: &'static str) -> Result<(), CaptureError> {
    if let Some(l) = &opts.lasers {
        return Err(CaptureError::Unsupported {
            path: path.to_path_buf(),
            format,
            detail: format!(
                "--lasers {l}: names a MAT variable; this file gives its laser spots itself"
            ),
        });
    }
    Ok(())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PairsSidecar {
    time: PairsTime,
    pairs: PairsPositions,
    #[serde(default)]
    notes: Vec<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PairsTime {
    unit: TimeUnit,
    #[serde(default)]
    t0: f64,
    bin: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PairsPositions {
    /// Absent: confocal (each laser spot is its sensor point), i.e. a flattened scan.
    #[serde(default)]
    laser_positions_m: Option<Vec<[f64; 3]>>,
    sensor_positions_m: Vec<[f64; 3]>,
}

/// An NPY paired capture: counts `(P, nt)` and the sidecar
/// `{"time": {"unit": "m"|"s", "t0", "bin"}, "pairs": {"laser_positions_m": [[x, y, z], ...],
/// "sensor_positions_m": [[x, y, z], ...]}, "notes": [...]}` (`P` points each). Without
/// `laser_positions_m` the capture is confocal: a flattened scan, whose reconstruction (the
/// midpoint path, exact there) places the points on the grid they span, absent points adding
/// nothing.
fn read_npy_pairs(
    path: &Path,
    sidecar: &str,
    opts: &ReadOptions,
) -> Result<PairsFile, CaptureError> {
    const FMT: &str = "NPY + JSON";
    let side = crate::io::capture::sidecar_path(path);
    let invalid = |p: &Path, detail: String| CaptureError::Invalid {
        path: p.to_path_buf(),
        format: FMT,
        detail,
    };
    let sc: PairsSidecar = serde_json::from_str(sidecar).map_err(|e| {
        invalid(
            &side,
            format!(
                "bad paired-capture sidecar: {e}; expected {{\"time\": {{\"unit\": \"m\"|\"s\", \
                 \"t0\", \"bin\"}}, \"pairs\": {{\"laser_positions_m\": [[x, y, z], ...], \
                 \"sensor_positions_m\": [[x, y, z], ...]}}}}"
            ),
        )
    })?;
    if !(sc.time.bin.is_finite() && sc.time.bin > 0.0 && sc.time.t0.is_finite()) {
        return Err(invalid(
            &side,
            format!(
                "time.bin = {} and time.t0 = {}: the bin must be finite and > 0, t0 finite",
                sc.time.bin, sc.time.t0
            ),
        ));
    }
    let mut notes = sc.notes;
    if opts.geometry.is_some() || !opts.orientation.is_identity() {
        warn(
            &mut notes,
            "geometry and orientation flags ignored: a paired capture's points are used as given",
        );
    }
    let file_bin = TimeValue {
        value: sc.time.bin,
        unit: sc.time.unit,
    };
    let t0_m = TimeValue {
        value: sc.time.t0,
        unit: sc.time.unit,
    }
    .metres();
    let (bin_m, time_source) =
        resolve_bin(Some(file_bin), opts, None, &mut notes).expect("file value given");
    let len = check_regular(path)?;
    if len > opts.max_bytes {
        return Err(CaptureError::Core {
            path: path.to_path_buf(),
            source: nlos_core::NlosError::TooLarge {
                what: "NPY paired capture file (read whole before decoding)",
                needed_bytes: len,
                limit_bytes: opts.max_bytes,
            },
        });
    }
    let bytes = std::fs::read(path).map_err(|source| CaptureError::Io {
        path: path.to_path_buf(),
        op: "cannot read",
        source,
    })?;
    let name = path.display().to_string();
    let header = npy::parse_header(&bytes, &name, <f32 as npy::NpyElement>::ACCEPTED)?;
    let p = sc.pairs.sensor_positions_m.len();
    if header.shape.len() != 2 || header.shape[0] != p || header.shape[1] == 0 {
        return Err(invalid(
            path,
            format!(
                "counts of shape {:?}; the sidecar lists {p} sensor points, so (P, nt) = ({p}, \
                 nt >= 1) is expected",
                header.shape
            ),
        ));
    }
    let budget = opts.max_bytes.saturating_sub(bytes.len() as u64);
    check_size(path, [1, p, header.shape[1]], budget)?;
    let data = npy::decode_array::<f32>(&bytes, &header, &name, budget)?
        .into_dimensionality::<ndarray::Ix2>()
        .map_err(|e| invalid(path, e.to_string()))?;
    let lasers = match sc.pairs.laser_positions_m {
        Some(l) => l,
        None => {
            notes.push(
                "no laser_positions_m: confocal (each laser spot is its sensor point), a \
                 flattened scan"
                    .into(),
            );
            sc.pairs.sensor_positions_m.clone()
        }
    };
    let capture = PairedCapture::new(data, lasers, sc.pairs.sensor_positions_m, t0_m, bin_m)
        .map_err(|source| CaptureError::Core {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(PairsFile {
        capture,
        format: CaptureFormat::NpyJson,
        time_source,
        notes,
    })
}
