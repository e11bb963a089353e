//! Phasor-field reconstruction of time-resolved captures (paper Eq. 14).
