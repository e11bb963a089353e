//! tal / Zaragoza HDF5 captures (feature `hdf5`, needs the system libhdf5).
