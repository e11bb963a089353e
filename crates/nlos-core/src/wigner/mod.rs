//! Wigner Distribution Functions (paper section 2): of 1D signals ([`wdf1d`]: auto, cross,
//! pseudo, from the spectrum), the WDF-domain operators of paper Eqs. 8, 9 and 17 ([`ops`]),
//! and of 2D fields ([`wdf2d`]: 4D blocks, slices, the general WDF-domain kernel of Eqs. 3–4).

pub mod error;
pub mod ops;
pub mod wdf1d;
pub mod wdf2d;
