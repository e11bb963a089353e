//! Data I/O of the `nlos` tool, usable on its own: NPY, PNG figures, EXR volumes, MAT v5 and
//! (with the `hdf5` feature) HDF5 captures. The numerics live in `nlos-core`; this crate only
//! reads, writes and renders.
//!
//! ## Cargo features
//! - `hdf5` (off by default): tal / Zaragoza HDF5 captures through the system libhdf5.

#![deny(missing_docs)]

pub mod atomic;
pub mod capture_io;
pub mod exr_out;
#[cfg(feature = "hdf5")]
pub mod hdf5_io;
pub mod mat;
pub mod npy;
pub mod render;
