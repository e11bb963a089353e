//! Command-line definitions (clap derive). Parsing only: the commands live in their own modules.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use nlos_core::{KernelKind, Precision, PropagationMethod, Sampling};

/// Phasor-field NLOS imaging toolkit.
#[derive(Debug, Parser)]
#[command(name = "nlos", version, about, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Propagate a 1D or 2D complex field (NPY) between parallel planes a distance z apart.
    Propagate(PropagateArgs),
    /// The main job on built-in scenes: simulate the "NLOS" letters behind a corner, reconstruct
    /// them by phasor fields and compare with the truth; then propagate a complex-source-point
    /// beam and compare with its closed form.
    Demo(DemoArgs),
    /// Wigner distribution function (float64 NPY, shape (n_x, n_nu)) of a 1D signal, or of one
    /// row or column of a 2D field.
    Wdf(WdfArgs),
    /// Regenerate one of the paper's figures (PNGs, NPY data and a JSON of the numbers).
    Paper(PaperArgs),
    /// Point-spread function and lateral resolution of a relay wall (paper Eq. 16).
    Psf(crate::cmd_analysis::PsfArgs),
    /// Fresnel focusing error against the RSD PSF, confocal and non-confocal (paper Eq. 20).
    FresnelError(crate::cmd_analysis::FresnelErrorArgs),
    /// Spatial-sampling criterion: k_max(Z) and the recommended wall spacing (paper Eq. 21).
    Sampling(crate::cmd_analysis::SamplingArgs),
    /// Aperture coding: reconstruct the letters target through relay-wall apertures.
    Aperture(crate::cmd_analysis::ApertureArgs),
    /// Simulate a time-resolved capture of a built-in or point scene.
    Simulate(crate::cmd_capture::SimulateArgs),
    /// Phasor-field reconstruction of a capture (MAT, NPY + JSON, HDF5) into a volume.
    Reconstruct(crate::cmd_capture::ReconstructArgs),
    /// Describe a capture file: shape, units, grid, acquisition, memory needs.
    Info(crate::cmd_capture::InfoArgs),
}

/// Positive integer sizes (sample counts).
fn count() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..)
}

/// `nlos propagate`.
#[derive(Debug, Args)]
pub struct PropagateArgs {
    /// Input field: NPY of rank 1 (n,) or 2 (ny, nx), x along the last axis; complex64,
    /// complex128, float32 or float64 (real arrays are real fields).
    #[arg(value_name = "INPUT.npy")]
    pub input: PathBuf,

    /// Output field, written atomically as complex128 NPY of the output shape.
    #[arg(short, long, value_name = "OUTPUT.npy")]
    pub output: PathBuf,

    /// Sample spacing along x (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub dx: f64,

    /// Sample spacing along y (m), 2D input only [default: the value of --dx].
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub dy: Option<f64>,

    /// Wavelength (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub wavelength: f64,

    /// Distance between the input and output planes (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub z: f64,

    /// Propagation kernel [default: rsd, or fresnel with --method fresnel-tf].
    #[arg(long, value_enum)]
    pub kernel: Option<KernelArg>,

    /// How to compute the propagation.
    #[arg(long, value_enum, default_value_t = MethodArg::Auto)]
    pub method: MethodArg,

    /// Kernel sampling of the direct and FFT methods (auto: cell integrals when z < 3 spacings).
    #[arg(long, value_enum, default_value_t = SamplingArg::Auto)]
    pub sampling: SamplingArg,

    /// Propagate backward (conjugate kernel: focusing, reconstruction).
    #[arg(long)]
    pub backward: bool,

    /// Working precision (the output is written as complex128 either way).
    #[arg(long, value_enum, default_value_t = PrecisionArg::F64)]
    pub precision: PrecisionArg,

    /// Output window size along every axis [default: the input's].
    #[arg(long, value_name = "N", value_parser = count())]
    pub out_n: Option<usize>,

    /// Output window size along y (2D only; overrides --out-n for y).
    #[arg(long, value_name = "N", value_parser = count())]
    pub out_ny: Option<usize>,

    /// Output window size along x (overrides --out-n for x).
    #[arg(long, value_name = "N", value_parser = count())]
    pub out_nx: Option<usize>,

    /// Centre of the output window along x (m); the input grid is centred at 0.
    #[arg(
        long,
        value_name = "X",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub out_center: f64,

    /// Centre of the output window along y (m), 2D only [default: 0].
    #[arg(long, value_name = "Y", allow_hyphen_values = true)]
    pub out_center_y: Option<f64>,

    /// Treat kernel under-sampling as an error (nothing is written).
    #[arg(long)]
    pub strict: bool,

    /// Write a JSON report of the run to PATH (atomically; `-` for stdout).
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// Print no warnings or summary (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

/// `nlos wdf`.
#[derive(Debug, Args)]
pub struct WdfArgs {
    /// Input signal: NPY of rank 1 (n,), or rank 2 (ny, nx) with --row or --col; complex64,
    /// complex128, float32 or float64 (real arrays are real signals).
    #[arg(value_name = "INPUT.npy")]
    pub input: PathBuf,

    /// Output WDF, written atomically as float64 NPY of shape (n_x, n_nu): row i at
    /// x_i = x0 + i·dx (m), column q at ν_q = nu0 + q·dnu (cycles/m), ν ascending.
    #[arg(short, long, value_name = "OUTPUT.npy")]
    pub output: PathBuf,

    /// Sample spacing along x (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub dx: f64,

    /// Sample spacing along y (m), with --col only [default: the value of --dx].
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub dy: Option<f64>,

    /// 2D input: the WDF of row I (the line y = y_I, along x, spacing --dx).
    #[arg(long, value_name = "I", conflicts_with = "col")]
    pub row: Option<usize>,

    /// 2D input: the WDF of column J (the line x = x_J, along y, spacing --dy).
    #[arg(long, value_name = "J")]
    pub col: Option<usize>,

    /// Plain discrete WDF: no alias-free 2x upsampling, so ν spans only [−1/(4Δ), 1/(4Δ)).
    #[arg(long)]
    pub plain: bool,

    /// Pseudo-WDF: Hann lag window of half-length L input samples (smooths along ν).
    #[arg(long, value_name = "L", value_parser = count())]
    pub lag_window: Option<usize>,

    /// Convert a real input to its analytic signal first (no energy at ν < 0, no ±ν cross
    /// terms); an error for complex input.
    #[arg(long)]
    pub analytic: bool,

    /// Also render the written WDF as a PNG: x (m) across, ν (cycles/m) up, a perceptual
    /// diverging colour map centred on 0 (the WDF is signed), labelled axes and a colour bar.
    #[arg(long, value_name = "PATH")]
    pub png: Option<PathBuf>,

    /// Write the WDF of the propagated signal instead: rsd by the x-convolution with the
    /// kernel's WDF (paper Eq. 8), fresnel by the shear x − λzν (paper Eq. 9). Output on the
    /// input's x window; needs --z and --wavelength.
    #[arg(long, value_enum, value_name = "KERNEL", requires_all = ["z", "wavelength"])]
    pub propagate: Option<WdfPropagateArg>,

    /// Propagation distance (m), with --propagate.
    #[arg(
        long,
        value_name = "M",
        allow_hyphen_values = true,
        requires = "propagate"
    )]
    pub z: Option<f64>,

    /// Wavelength (m), with --propagate.
    #[arg(
        long,
        value_name = "M",
        allow_hyphen_values = true,
        requires = "propagate"
    )]
    pub wavelength: Option<f64>,

    /// Write a JSON report of the run to PATH (atomically; `-` for stdout).
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// Print no summary (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

/// `nlos paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Which figure.
    #[arg(value_enum)]
    pub figure: PaperFigure,

    /// Output directory (created if missing; files in it are replaced atomically).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Print no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

/// The figures `nlos paper` regenerates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PaperFigure {
    /// Fig. 2: RSD (Eq. 8) and Fresnel (Eq. 9) propagation in the WDF domain.
    Fig2,
    /// Fig. 3: PSF, lateral resolution and focused-field spectra on the 2 m wall.
    Fig3,
    /// Fig. 4: WDF error maps of RSD vs Fresnel, confocal and non-confocal.
    Fig4,
    /// Fig. 5: Fresnel focusing error.
    Fig5,
    /// Fig. 6: aperture coding of the letters target.
    Fig6,
    /// Section 4.2: the spatial-sampling criterion over depth.
    Sampling,
}

/// `nlos wdf --propagate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WdfPropagateArg {
    /// Rayleigh-Sommerfeld diffraction (paper Eq. 8: x-convolution with the kernel's WDF).
    Rsd,
    /// Fresnel (paper Eq. 9: the shear x − λzν).
    Fresnel,
}

/// `nlos demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output directory: the letters' capture, volume, MIP and report.json at the top, the beam
    /// check in DIR/beam/.
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    pub out: PathBuf,

    /// Which built-in scenes to run.
    #[arg(long, value_enum, default_value_t = crate::cmd_demo::DemoScene::All)]
    pub scene: crate::cmd_demo::DemoScene,

    /// Beam part: grid size N (the scene is N x N samples).
    #[arg(long, value_name = "N", default_value_t = 256,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=8192))]
    pub n: usize,

    /// Beam part: working precision.
    #[arg(long, value_enum, default_value_t = PrecisionArg::F64)]
    pub precision: PrecisionArg,
}

/// `--kernel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum KernelArg {
    /// Rayleigh-Sommerfeld diffraction kernel e^{jkr}/r (the paper's).
    Rsd,
    /// Exact Rayleigh-Sommerfeld I kernel.
    Rs1,
    /// Fresnel (paraxial) kernel.
    Fresnel,
}

impl From<KernelArg> for KernelKind {
    fn from(k: KernelArg) -> Self {
        match k {
            KernelArg::Rsd => KernelKind::Rsd,
            KernelArg::Rs1 => KernelKind::Rs1,
            KernelArg::Fresnel => KernelKind::Fresnel,
        }
    }
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Direct summation in f64 (the reference; O(N_out N_in)).
    Direct,
    /// FFT linear convolution of the sampled kernel.
    Fft,
    /// Band-limited angular spectrum.
    Asm,
    /// Fresnel transfer function (Fresnel kernel).
    FresnelTf,
    /// fft, or asm where the kernel samples alias.
    Auto,
}

impl From<MethodArg> for PropagationMethod {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Direct => PropagationMethod::Direct,
            MethodArg::Fft => PropagationMethod::Fft,
            MethodArg::Asm => PropagationMethod::Asm,
            MethodArg::FresnelTf => PropagationMethod::FresnelTf,
            MethodArg::Auto => PropagationMethod::Auto,
        }
    }
}

/// `--sampling`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SamplingArg {
    /// Cell integrals in the near field, point values otherwise.
    Auto,
    /// Point values of the kernel.
    Point,
    /// Kernel integrated over each sample cell.
    Cell,
}

impl From<SamplingArg> for Sampling {
    fn from(s: SamplingArg) -> Self {
        match s {
            SamplingArg::Auto => Sampling::Auto,
            SamplingArg::Point => Sampling::Point,
            SamplingArg::Cell => Sampling::Cell,
        }
    }
}

/// `--precision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PrecisionArg {
    /// Double precision.
    F64,
    /// Single precision (FFTs and products in f32).
    F32,
}

impl From<PrecisionArg> for Precision {
    fn from(p: PrecisionArg) -> Self {
        match p {
            PrecisionArg::F64 => Precision::F64,
            PrecisionArg::F32 => Precision::F32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn negative_values_parse_as_values() {
        let cli = Cli::try_parse_from([
            "nlos",
            "propagate",
            "in.npy",
            "-o",
            "out.npy",
            "--dx",
            "-1e-6",
            "--wavelength",
            "-1",
            "--z",
            "-2",
            "--out-center",
            "-3e-6",
        ])
        .unwrap();
        let Command::Propagate(a) = cli.command else {
            panic!("not propagate")
        };
        assert_eq!(
            (a.dx, a.wavelength, a.z, a.out_center),
            (-1e-6, -1.0, -2.0, -3e-6)
        );
        assert_eq!(a.method, MethodArg::Auto);
        assert_eq!(a.kernel, None);
    }

    #[test]
    fn method_names_match_the_library() {
        for m in MethodArg::value_variants() {
            let name = m.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(name, PropagationMethod::from(*m).name());
        }
        for k in KernelArg::value_variants() {
            let name = k.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(name, KernelKind::from(*k).name());
        }
    }

    #[test]
    fn zero_sizes_are_usage_errors() {
        let e = Cli::try_parse_from([
            "nlos",
            "propagate",
            "in.npy",
            "-o",
            "o.npy",
            "--dx",
            "1",
            "--wavelength",
            "1",
            "--z",
            "1",
            "--out-n",
            "0",
        ])
        .unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let e = Cli::try_parse_from(["nlos", "demo", "--n", "0"]).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let e = Cli::try_parse_from([
            "nlos",
            "wdf",
            "in.npy",
            "-o",
            "o.npy",
            "--dx",
            "1",
            "--lag-window",
            "0",
        ])
        .unwrap_err();
        assert_eq!(e.exit_code(), 2);
    }

    #[test]
    fn wdf_row_and_col_conflict() {
        let base = ["nlos", "wdf", "in.npy", "-o", "o.npy", "--dx", "-1e-6"];
        let a = Cli::try_parse_from(base.iter().copied().chain(["--row", "3"])).unwrap();
        let Command::Wdf(a) = a.command else {
            panic!("not wdf")
        };
        assert_eq!(
            (a.dx, a.row, a.col, a.plain, a.analytic),
            (-1e-6, Some(3), None, false, false)
        );
        let e = Cli::try_parse_from(base.iter().copied().chain(["--row", "1", "--col", "2"]))
            .unwrap_err();
        assert_eq!(e.exit_code(), 2);
    }
}
