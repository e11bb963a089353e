//! File formats and safe writing.
//!
//! - [`npy`]: NumPy `.npy` (versions 1–3, every byte order and layout numpy writes);
//! - [`mat`]: MATLAB MAT v5 (the LCT / f-k captures), with budgeted decompression;
//! - [`exr`]: OpenEXR float32 layers;
//! - [`hdf5`] (feature `hdf5`): tal and Zaragoza NLOS captures;
//! - [`capture`]: capture detection, metadata-first reading and the NPY + JSON sidecar format;
//! - [`atomic`]: output checks against the run's inputs, staged writes, one commit per run.

pub mod atomic;
pub mod capture;
pub mod exr;
#[cfg(feature = "hdf5")]
pub mod hdf5;
pub mod layout;
pub mod mat;
pub mod npy;
pub mod pairs;
