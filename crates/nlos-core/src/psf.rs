//! Point-spread function and lateral resolution of a finite relay wall (paper Eq. 16).
