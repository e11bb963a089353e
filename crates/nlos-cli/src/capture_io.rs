//! Capture files (tal / Zaragoza HDF5, LCT / f-k MAT, NPY with a JSON sidecar) read into one raw capture value.
