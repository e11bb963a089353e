//! The paper's NLOS analysis (sections 3–4): relay-wall apertures and aperture coding
//! ([`aperture`]), confocal and non-confocal illumination (Eqs. 18–19, [`illumination`]), the
//! point-spread function and lateral resolution (Eq. 16, [`psf`]), the Fresnel focusing error
//! (Eq. 20, [`focus_error`]), the spatial-sampling criterion (Eq. 21, [`sampling`]) and the
//! built-in planar targets ([`targets`]); the paper's figure computations (Figs. 3–6 and the
//! sampling figure) with its setup ([`paper`]).

pub mod aperture;
pub mod focus_error;
pub mod illumination;
pub mod paper;
pub mod psf;
pub mod sampling;
pub mod targets;
