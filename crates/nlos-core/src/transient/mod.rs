//! Time-resolved captures and phasor-field reconstruction (paper Eqs. 11–14): the capture type,
//! binning and the analytic simulator ([`capture`]), the virtual illumination pulse and the
//! phasor field ([`phasor`]), and the reconstruction plans and paths ([`reconstruct`]).

pub mod capture;
pub mod pairs;
pub mod phasor;
pub mod preprocess;
pub mod reconstruct;
