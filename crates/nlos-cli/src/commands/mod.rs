//! The commands of `nlos`, one module each (`paper` one per figure); their flags are in
//! [`crate::args`]. Each checks its flags and outputs before any work, computes with `nlos-core`,
//! and writes through [`nlos_cli::io::atomic`].

pub mod aperture;
pub mod demo;
pub mod fresnel_error;
pub mod info;
pub mod pairs;
pub mod paper;
pub mod preprocess;
pub mod propagate;
pub mod psf;
pub mod recon_choice;
pub mod reconstruct;
pub mod report;
pub mod sampling;
pub mod simulate;
pub mod transient;
pub mod wall;
pub mod wdf;
pub mod wdf_choice;
