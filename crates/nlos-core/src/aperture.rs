//! Relay-wall apertures T(x, y) (paper Eq. 15 and section 4.1).
