//! Spatial-sampling criterion (paper section 4.2, Eq. 21).
