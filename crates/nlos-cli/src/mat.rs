//! MATLAB MAT v5 reader (numeric arrays, zlib-compressed elements).
