//! Data I/O and figures of the `nlos` tool, usable on their own. The numerics live in
//! `nlos-core`; this crate only reads, writes and renders.
//!
//! - [`io`]: file formats (NPY, MAT v5, EXR, HDF5 with the `hdf5` feature), capture detection
//!   and metadata, and the atomic, all-or-nothing writing of outputs;
//! - [`plot`]: PNG figures (heatmaps, line plots, ticks, colour maps) with no plotting library.
//!
//! ## Cargo features
//! - `hdf5` (off by default): tal / Zaragoza HDF5 captures through the system libhdf5.

#![deny(missing_docs)]

pub mod io;
pub mod plot;
