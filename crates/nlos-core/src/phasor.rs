//! Phasor-field virtual illumination (paper Eq. 11): the pulse, its spectrum and the kept frequency bins.
