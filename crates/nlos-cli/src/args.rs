//! Every command-line definition of `nlos` (clap derive): parsing only; each command lives in its
//! own module of [`crate::commands`].

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use nlos_cli::io::capture::TimeValue;
use nlos_core::transient::phasor::DEFAULT_SPECTRUM_THRESHOLD;
use nlos_core::{ErrorReference, KernelKind, Precision, PropagationMethod, Sampling};

use crate::commands::wall::{PAPER_HALF_SIDE_M, PAPER_SPACING_M, PAPER_WAVELENGTH_M};

mod paper;
pub use paper::*;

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
    Psf(PsfArgs),
    /// Fresnel focusing error against the RSD PSF, confocal and non-confocal (paper Eq. 20).
    FresnelError(FresnelErrorArgs),
    /// Spatial-sampling criterion: k_max(Z) and the recommended wall spacing (paper Eq. 21).
    Sampling(SamplingArgs),
    /// Aperture coding: reconstruct the letters target through relay-wall apertures.
    Aperture(ApertureArgs),
    /// Simulate a time-resolved capture of a built-in or point scene.
    Simulate(SimulateArgs),
    /// Phasor-field reconstruction of a capture (MAT, NPY + JSON, HDF5) into a volume.
    Reconstruct(ReconstructArgs),
    /// Describe a capture file: shape, units, grid, acquisition, memory needs.
    Info(InfoArgs),
    /// Clean a raw capture (snake order, time zero, time window, binning) and write it as
    /// NPY + JSON (or tal HDF5), reading any layout `reconstruct` reads.
    Preprocess(PreprocessArgs),
    /// Error against run time: every propagation method, sampling rule and precision on a
    /// standard set of cases, measured against independent references beside the predicted
    /// error (report.json, report.md, one PNG per case).
    Report(ReportArgs),
}

/// `nlos report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Output directory: report.json, report.md and one PNG per case.
    #[arg(long, value_name = "DIR", default_value = "out/report")]
    pub out: PathBuf,

    /// Smaller cases and 3 repeats: under a minute on 2 cores (release build).
    #[arg(long)]
    pub quick: bool,

    /// Runs per plan; the median time is reported [default: 3 with --quick, else 5].
    #[arg(long, value_name = "N",
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100))]
    pub repeats: Option<usize>,

    /// Print only the final line.
    #[arg(long)]
    pub quiet: bool,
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

    /// Kernel sampling of the direct and FFT methods (auto: by predicted error — point samples
    /// where they are predicted to meet --tolerance, cell integrals otherwise).
    #[arg(long, value_enum, default_value_t = SamplingArg::Auto)]
    pub sampling: SamplingArg,

    /// What the input's samples stand for, and what the predicted error is measured against:
    /// cells (a field constant over each sample cell: sharp-edged apertures, masks; the
    /// reference is the sum of cell-integrated kernels), samples (a smooth field the samples
    /// resolve; the reference is the continuous integral), or auto (samples when the input's
    /// energy above half the Nyquist frequency is at most the tolerance squared, else cells).
    #[arg(long, value_enum, default_value_t = FieldModelArg::Auto)]
    pub field_model: FieldModelArg,

    /// The predicted relative L2 error to aim for: auto takes the first of fft/point, the
    /// transfer function and fft/cell (in that order of usual cost) predicted to meet it, and a plan predicted above it warns (with --strict: an error, nothing written);
    /// from 1e-300 to 1 [default: 1e-3].
    #[arg(long, value_name = "REL", allow_hyphen_values = true)]
    pub tolerance: Option<f64>,

    /// Print the plans considered, with their predicted error and modeled cost, and which was
    /// chosen and why (stderr).
    #[arg(long)]
    pub explain: bool,

    /// Propagate backward (conjugate kernel: focusing, reconstruction).
    #[arg(long)]
    pub backward: bool,

    /// Working precision (the output is written as complex128 either way); auto: f32 where the
    /// run goes to a GPU (--backend gpu, or auto with a hardware adapter) and its predicted
    /// error meets --tolerance, else f64 (on the CPU f32 saves little for one run).
    #[arg(long, value_enum, default_value_t = PropagatePrecisionArg::F64)]
    pub precision: PropagatePrecisionArg,

    /// Where to run: cpu, gpu (an error, exit 2, when no adapter is found or the plan is not
    /// one the GPU runs: f32 precision and the fft, asm or fresnel-tf method), or auto (a
    /// hardware GPU when one is found and the plan is one it runs, else the CPU — a software
    /// adapter such as lavapipe is slower than the CPU; the report says which and why).
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,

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

    /// Treat kernel under-sampling, and a predicted error above --tolerance, as an error
    /// (nothing is written).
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

    /// The tolerance the WDF is chosen for, from 1e-300 to 1 [default: 1e-3 for --plain's
    /// warning]: the plain WDF (half the lag FFT length and ν span) where the signal's energy
    /// above 1/(4Δ), which it would alias, is at most the tolerance squared, else the
    /// alias-free one. Without it the alias-free WDF runs unless --plain.
    #[arg(long, value_name = "REL", allow_hyphen_values = true)]
    pub tolerance: Option<f64>,

    /// Print the WDFs considered, their cost, and which was chosen and why (stderr).
    #[arg(long)]
    pub explain: bool,

    /// Print no summary (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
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
    #[arg(long, value_enum, default_value_t = crate::commands::demo::DemoScene::All)]
    pub scene: crate::commands::demo::DemoScene,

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

/// `--field-model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FieldModelArg {
    /// From the input's spectrum.
    Auto,
    /// A field constant over each sample cell.
    Cells,
    /// A smooth field the samples resolve.
    Samples,
}

impl FieldModelArg {
    /// The reference, or `None` for auto.
    pub fn reference(self) -> Option<ErrorReference> {
        match self {
            Self::Auto => None,
            Self::Cells => Some(ErrorReference::Cells),
            Self::Samples => Some(ErrorReference::Samples),
        }
    }
}

/// `--sampling`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SamplingArg {
    /// By predicted error (point values where they meet the tolerance, cell integrals otherwise).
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

/// `--backend`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// The CPU (rustfft, rayon), f64 or f32.
    Cpu,
    /// The GPU (wgpu), f32.
    Gpu,
    /// A hardware GPU when one is found and the plan is one it runs, else the CPU.
    Auto,
}

impl BackendArg {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cpu => "cpu",
            Self::Gpu => "gpu",
            Self::Auto => "auto",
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

/// `nlos propagate --precision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PropagatePrecisionArg {
    /// Double precision.
    F64,
    /// Single precision (FFTs and products in f32).
    F32,
    /// f32 on a GPU where its predicted error meets --tolerance, else f64.
    Auto,
}

impl PropagatePrecisionArg {
    /// The precision asked for; `None` for auto.
    pub fn fixed(self) -> Option<Precision> {
        match self {
            Self::F64 => Some(Precision::F64),
            Self::F32 => Some(Precision::F32),
            Self::Auto => None,
        }
    }
}

impl From<PrecisionArg> for Precision {
    fn from(p: PrecisionArg) -> Self {
        match p {
            PrecisionArg::F64 => Precision::F64,
            PrecisionArg::F32 => Precision::F32,
        }
    }
}

// ---- The relay-wall analysis commands: psf, fresnel-error, sampling, aperture.

/// The relay wall and the wavelength.
#[derive(Debug, Args)]
pub struct WallArgs {
    /// Half side N of the square relay wall (m): the wall is sampled on [-N, N]^2 (paper Eq. 15;
    /// N = 1 is the paper's 2 m x 2 m wall).
    #[arg(
        long,
        default_value_t = PAPER_HALF_SIDE_M,
        value_name = "M",
        allow_negative_numbers = true
    )]
    pub half_side: f64,

    /// Wall sample spacing Δ (m).
    #[arg(
        long,
        default_value_t = PAPER_SPACING_M,
        value_name = "M",
        allow_negative_numbers = true
    )]
    pub spacing: f64,

    /// Phasor-field wavelength λ (m); at least 2·spacing (paper Eq. 14).
    #[arg(
        long,
        default_value_t = PAPER_WAVELENGTH_M,
        value_name = "M",
        allow_negative_numbers = true
    )]
    pub wavelength: f64,
}

/// Aperture kinds of `--aperture`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ApertureArg {
    /// The whole square wall (paper Eq. 15, Fig. 6 Type 1).
    Square,
    /// The disc of radius N inscribed in the wall (Fig. 6 Type 2).
    Circle,
    /// The square with its x > 0 half blocked (section 4.1).
    Half,
    /// Random binary pattern discarding a fraction --discard of the samples (Fig. 6 Type 3).
    Random,
}

/// One aperture on the wall.
#[derive(Debug, Args)]
pub struct ApertureSelect {
    /// Scanned pattern T(x, y) on the wall.
    #[arg(long, value_enum, default_value_t = ApertureArg::Square)]
    pub aperture: ApertureArg,

    /// Discard fraction p of --aperture random, in [0, 1).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub discard: f64,

    /// Seed of --aperture random.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// Aperture from a PNG mask of the wall's size (width = height = samples per side), drawn as
    /// seen in the figures (top row = largest y): T = 1 where the luminance (0..1) is at least
    /// --threshold. Replaces --aperture.
    #[arg(long, value_name = "FILE.png")]
    pub mask: Option<PathBuf>,

    /// Luminance threshold of --mask, in [0, 1].
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub threshold: f64,
}

/// Illuminations of `--illumination`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IlluminationArg {
    /// Confocal scanning, u = T ⊛ h_z (paper Eq. 18).
    Confocal,
    /// One illumination point --source on the wall, u = h_z(x − x_i, y − y_i) (paper Eq. 18).
    NonConfocal,
    /// u = 1: the one-way model (paper footnote b).
    Uniform,
}

/// `nlos psf`.
#[derive(Debug, Args)]
pub struct PsfArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub wall: WallArgs,

    #[command(flatten)]
    #[allow(missing_docs)]
    pub aperture: ApertureSelect,

    /// Point target x,y,z (m); z > 0 is its depth. Required unless --map.
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        required_unless_present = "map"
    )]
    pub target: Option<String>,

    /// Output window of N x N samples at the wall spacing, centred on the target (default: the
    /// wall's grid, at the target's depth).
    #[arg(long, value_name = "N")]
    pub window_n: Option<usize>,

    /// Resolution map instead of one PSF: FWHM over --xs x --ys x --depths (PSF over the wall's
    /// grid for each).
    #[arg(long, requires_all = ["xs", "ys", "depths"], conflicts_with_all = ["target", "window_n"])]
    pub map: bool,

    /// Target x positions of --map (m), comma-separated.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    pub xs: Option<String>,

    /// Target y positions of --map (m), comma-separated.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    pub ys: Option<String>,

    /// Depths of --map (m), comma-separated, each > 0.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    pub depths: Option<String>,

    /// JSON report (every scalar, units in the key names); `-` for stdout.
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// PSF figure (log scale); with --map, FWHM_x / Fraunhofer against x_t per depth.
    #[arg(long, value_name = "PATH")]
    pub png: Option<PathBuf>,

    /// Figure of the focused field's 2D power spectrum (log), |ν| <= 1.25/λ.
    #[arg(long, value_name = "PATH")]
    pub spectrum_png: Option<PathBuf>,

    /// EXR float32: layers `psf` (|field|^2), `field_re`, `field_im`; with --map, `fwhm_x z=..`
    /// and `fwhm_y z=..` over (ys, xs) per depth (m).
    #[arg(long, value_name = "PATH")]
    pub exr: Option<PathBuf>,

    /// The predicted relative L2 error of the focused field (against the point sum over the
    /// wall samples) to plan for, from 1e-300 to 1 [default: 1e-3]. The focusing propagation is
    /// point-sampled, as the capture is (fft; the transfer function where the kernel's samples
    /// alias); a plan predicted above the tolerance warns. One target only (not with --map).
    #[arg(
        long,
        value_name = "REL",
        allow_hyphen_values = true,
        conflicts_with = "map"
    )]
    pub tolerance: Option<f64>,

    /// Print the focusing plans considered, with their predicted error and modeled cost, and
    /// which was chosen and why (stderr). One target only (not with --map).
    #[arg(long, conflicts_with = "map")]
    pub explain: bool,

    /// Print no summary or warnings.
    #[arg(short, long)]
    pub quiet: bool,
}

/// `nlos fresnel-error`.
#[derive(Debug, Args)]
pub struct FresnelErrorArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub wall: WallArgs,

    #[command(flatten)]
    #[allow(missing_docs)]
    pub aperture: ApertureSelect,

    /// Point target x,y,z (m), z > 0.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub target: String,

    /// Focus depth z of the Fresnel reconstruction (m); default: the target's depth.
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub focus_depth: Option<f64>,

    /// The illumination whose |E| is drawn (--png, --exr); the JSON holds both.
    #[arg(long, value_enum, default_value_t = IlluminationArg::Confocal)]
    pub illumination: IlluminationArg,

    /// Non-confocal illumination point x,y on the wall (m).
    #[arg(
        long,
        value_name = "X,Y",
        default_value = "0,0",
        allow_hyphen_values = true
    )]
    pub source: String,

    /// Output window of N x N samples at the wall spacing, centred on the target (default: the
    /// wall's grid).
    #[arg(long, value_name = "N")]
    pub window_n: Option<usize>,

    /// JSON report; `-` for stdout.
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// |E| map of --illumination (linear).
    #[arg(long, value_name = "PATH")]
    pub png: Option<PathBuf>,

    /// EXR float32: layers `abs_E` and `abs_rsd` (the RSD reference |u|·sqrt(PSF)) of
    /// --illumination.
    #[arg(long, value_name = "PATH")]
    pub exr: Option<PathBuf>,

    /// Print no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

/// The letters target and its illumination, shared by `nlos sampling` and `nlos aperture`.
#[derive(Debug, Args)]
pub struct LettersSceneArgs {
    /// Illumination u of the target (paper Eqs. 18 and 21).
    #[arg(long, value_enum, default_value_t = IlluminationArg::Confocal)]
    pub illumination: IlluminationArg,

    /// Non-confocal illumination point x,y on the wall (m).
    #[arg(
        long,
        value_name = "X,Y",
        default_value = "0,0",
        allow_hyphen_values = true
    )]
    pub source: String,

    /// Width of the built-in "NLOS" letters target (m); default 0.6 x the wall side.
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub letters_width: Option<f64>,

    /// A diffuse (optically rough) target: a uniform random phase per sample on the albedo
    /// (speckle). The flat default makes the sampling savings optimistic.
    #[arg(long)]
    pub diffuse: bool,

    /// Seed of the --diffuse phases.
    #[arg(long, value_name = "N", default_value_t = 1, requires = "diffuse")]
    pub diffuse_seed: u64,
}

impl LettersSceneArgs {
    /// The target surface these flags ask for.
    pub fn surface(&self) -> nlos_core::analysis::illumination::Surface {
        use nlos_core::analysis::illumination::Surface;
        if self.diffuse {
            Surface::Diffuse {
                seed: self.diffuse_seed,
            }
        } else {
            Surface::Flat
        }
    }
}

/// `nlos sampling`.
#[derive(Debug, Args)]
pub struct SamplingArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub wall: WallArgs,

    /// Target depths Z (m), comma-separated, each > 0.
    #[arg(
        long,
        value_name = "LIST",
        default_value = "0.5,1,1.5,2",
        allow_hyphen_values = true
    )]
    pub depths: String,

    /// ε: fraction of the captured field's spectral energy allowed beyond ν_max (paper Eq. 21),
    /// in (0, 1).
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub epsilon: f64,

    #[command(flatten)]
    #[allow(missing_docs)]
    pub scene: LettersSceneArgs,

    /// JSON report; `-` for stdout.
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// Line plot of the recommended spacing 1/(2 ν_max) against Z, with λ/2.
    #[arg(long, value_name = "PATH")]
    pub png: Option<PathBuf>,

    /// Print no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

/// `nlos aperture`.
#[derive(Debug, Args)]
pub struct ApertureArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub wall: WallArgs,

    /// Apertures to compare, comma-separated: square (Type 1), half (Type 1 half-blocked),
    /// circle (Type 2), random-P (Type 3, discarding a fraction P in [0, 1)), mask (--mask).
    #[arg(
        long,
        value_name = "LIST",
        default_value = "square,half,circle,random-0.5,random-0.8,random-0.9"
    )]
    pub types: String,

    /// Seed of the random apertures.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// Mask PNG of the `mask` type (the wall's size, top row = largest y).
    #[arg(long, value_name = "FILE.png")]
    pub mask: Option<PathBuf>,

    /// Luminance threshold of --mask, in [0, 1].
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub threshold: f64,

    /// Depth of the letters target (m), > 0.
    #[arg(
        long,
        default_value_t = 1.0,
        value_name = "M",
        allow_negative_numbers = true
    )]
    pub depth: f64,

    #[command(flatten)]
    #[allow(missing_docs)]
    pub scene: LettersSceneArgs,

    /// Directory for the PNGs: `target.png`, and per aperture `aperture_<name>_T.png`,
    /// `aperture_<name>_input.png` (Re p_o) and `aperture_<name>_result.png` (|p_r|).
    #[arg(long, value_name = "DIR")]
    pub png_dir: Option<PathBuf>,

    /// EXR float32 with one layer `|p_r| <name>` per aperture, on the wall grid (row 0 = largest y).
    #[arg(long, value_name = "PATH")]
    pub exr: Option<PathBuf>,

    /// JSON report; `-` for stdout.
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// Print no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

// ---- The capture commands: simulate, reconstruct, info.

/// Unit of a time flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum UnitArg {
    /// Metres of optical path.
    M,
    /// Seconds (converted with c = 299 792 458 m/s).
    S,
}

impl UnitArg {
    pub(crate) fn name(self) -> &'static str {
        match self {
            UnitArg::M => "m",
            UnitArg::S => "s",
        }
    }

    pub(crate) fn metres(self, v: f64) -> f64 {
        TimeValue {
            value: v,
            unit: self.into(),
        }
        .metres()
    }
}

/// `nlos simulate --scene`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SceneArg {
    /// The built-in planar "NLOS" letters target (albedo 1 on the strokes) at `--depth`.
    Letters,
    /// The point scatterers of `--points`.
    Points,
}

/// `nlos simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Output capture: float32 NPY of shape (ny, nx, nt) plus its JSON sidecar (same path,
    /// extension .json) holding the geometry, both written atomically; or, for a .h5 / .hdf5
    /// path, a tal HDF5 file (needs the hdf5 feature).
    #[arg(short, long, value_name = "CAPTURE.npy")]
    pub output: PathBuf,

    /// Hidden scene [default: letters, or points when --points is given].
    #[arg(long, value_enum)]
    pub scene: Option<SceneArg>,

    /// Point scatterers `x,y,z[,albedo];…` (m; z > 0 in front of the wall; albedo ≥ 0,
    /// default 1).
    #[arg(long, value_name = "X,Y,Z[,A];...", allow_hyphen_values = true)]
    pub points: Option<String>,

    /// Depth of the letters plane (m, > 0).
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.5,
        allow_hyphen_values = true
    )]
    pub depth: f64,

    /// Text of the letters target (letters from N, L, O, S).
    #[arg(long, default_value = "NLOS")]
    pub text: String,

    /// Width of the letters box (m), centred on the axis.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.6,
        allow_hyphen_values = true
    )]
    pub letters_width: f64,

    /// Height of the letters box (m).
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.26,
        allow_hyphen_values = true
    )]
    pub letters_height: f64,

    /// Non-confocal acquisition with one laser spot at `x,y,z` (m, wall frame, z = 0 on the
    /// wall) [default: confocal].
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub laser: Option<String>,

    /// Side of the scanned square on the wall (m), from the first to the last sample (the
    /// spacing is size/(points − 1)), centred on 0.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 1.0,
        allow_hyphen_values = true
    )]
    pub wall_size: f64,

    /// Wall points per side (the scan is points × points).
    #[arg(long, value_name = "N", default_value_t = 64, value_parser = count())]
    pub wall_points: usize,

    /// Number of time bins.
    #[arg(long, value_name = "N", default_value_t = 1024, value_parser = count())]
    pub bins: usize,

    /// Time-bin width, in --unit.
    #[arg(
        long,
        value_name = "V",
        default_value_t = 0.005,
        allow_hyphen_values = true
    )]
    pub bin_width: f64,

    /// Centre of the first bin, in --unit.
    #[arg(
        long,
        value_name = "V",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub t0: f64,

    /// Unit of --bin-width, --t0 and --jitter: m (optical path) or s.
    #[arg(long, value_enum, default_value_t = UnitArg::M)]
    pub unit: UnitArg,

    /// Gaussian timing jitter σ of the detector, in --unit (0: none).
    #[arg(
        long,
        value_name = "V",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub jitter: f64,

    /// Poisson photon noise: expected signal photons of the whole capture [default:
    /// noiseless expected counts].
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub photons: Option<f64>,

    /// Expected ambient counts per time bin and wall point (with --photons).
    #[arg(
        long,
        value_name = "COUNTS",
        default_value_t = 0.0,
        allow_hyphen_values = true,
        requires = "photons"
    )]
    pub background: f64,

    /// Seed of the photon noise (the same seed gives the same capture on any thread count).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// No radiometric falloff (1/r⁴ confocal, 1/(r_l² r_s²) non-confocal).
    #[arg(long)]
    pub no_falloff: bool,

    /// Refuse to allocate more than this: bytes (suffixes K, M, G, KiB, MiB, GiB) or a
    /// percentage of the RAM [default: 75%].
    #[arg(long, value_name = "BYTES|P%")]
    pub max_memory: Option<String>,

    /// Worker threads [default: one per core].
    #[arg(long, value_name = "N", value_parser = count())]
    pub threads: Option<usize>,

    /// Write a JSON report of the run to PATH (atomically; `-` for stdout).
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// Print no summary or progress (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

/// `nlos reconstruct --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ReconMethodArg {
    /// fast for confocal captures, non-confocal for single-laser ones.
    Auto,
    /// Confocal: analytic transfer function at half speed, frequencies summed in the spectral
    /// domain, one inverse FFT per depth.
    Fast,
    /// Confocal: the fast path's kernel e^{jKr}/r (K = 2k) sampled, one FFT convolution per
    /// (frequency, depth) (the slow reference).
    Exact,
    /// One laser spot: per-voxel illumination phase with the one-way sensor kernel.
    NonConfocal,
}

/// `nlos reconstruct --pairs`: how a paired capture (a laser spot and a sensor point per
/// measurement) is reconstructed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PairsArg {
    /// laser-scans when every laser spot has a full sensor grid (exhaustive), else direct
    /// within its term limit, else midpoint; midpoint first where --tolerance allows its bound.
    Auto,
    /// One non-confocal reconstruction per laser spot, the complex fields summed.
    LaserScans,
    /// The phasor-field sum over every pair in f64 (exact; voxels x pairs x frequencies).
    Direct,
    /// Each pair as a confocal measurement at its midpoint (fast; its error bound is reported).
    Midpoint,
}

impl From<PairsArg> for nlos_core::transient::reconstruct::PairMethod {
    fn from(a: PairsArg) -> Self {
        use nlos_core::transient::reconstruct::PairMethod;
        match a {
            PairsArg::Auto => PairMethod::Auto,
            PairsArg::LaserScans => PairMethod::LaserScans,
            PairsArg::Direct => PairMethod::Direct,
            PairsArg::Midpoint => PairMethod::Midpoint,
        }
    }
}

/// `nlos reconstruct`.
#[derive(Debug, Args)]
pub struct ReconstructArgs {
    /// The capture: LCT / f-k MAT, NPY with its JSON sidecar, or HDF5 (with the hdf5 feature);
    /// recognised by content.
    #[arg(value_name = "FILE")]
    pub input: PathBuf,

    /// Central wavelength λ_c of the virtual phasor pulse (m, > 0; use at least 2–3 wall
    /// spacings).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub wavelength: f64,

    /// Carrier cycles within the pulse envelope's FWHM (> 0, typically 3–6).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 4.0,
        allow_hyphen_values = true
    )]
    pub cycles: f64,

    /// Depths of the volume (m): START:STOP:STEP, STOP included, e.g. 0.3:0.8:0.01.
    #[arg(long, value_name = "START:STOP:STEP", allow_hyphen_values = true)]
    pub depths: String,

    /// Reconstruction method.
    #[arg(long, value_enum, default_value_t = ReconMethodArg::Auto)]
    pub method: ReconMethodArg,

    /// A paired capture's path (tal exhaustive or paired HDF5, an NPY with "pairs", a MAT with
    /// --lasers); --method fast|exact then picks the midpoint path's confocal method.
    #[arg(long, value_enum, default_value_t = PairsArg::Auto)]
    pub pairs: PairsArg,

    /// Where to run: cpu, gpu (an error, exit 2, when no adapter is found or the method is not
    /// confocal-fast, the one the GPU runs), or auto (a hardware GPU when one is found and the
    /// method is confocal-fast, else the CPU; the report says which and why).
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,

    /// Output intensity volume |U|²: float64 NPY of shape (nz, ny, nx), row i at y_i.
    #[arg(short, long, value_name = "VOL.npy")]
    pub output: PathBuf,

    /// Also write the volume as EXR, one float32 layer per depth named `z=<depth>m`; layers are
    /// flipped vertically so that viewers show +y up.
    #[arg(long, value_name = "VOL.exr")]
    pub exr: Option<PathBuf>,

    /// Also write the maximum-intensity projection over depth as a PNG (+y up).
    #[arg(long, value_name = "MIP.png")]
    pub mip: Option<PathBuf>,

    /// Also write the complex field U as complex128 NPY of shape (nz, ny, nx).
    #[arg(long, value_name = "FIELD.npy")]
    pub complex: Option<PathBuf>,

    /// Write a JSON report of the run to PATH (atomically; `-` for stdout).
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// Zero the first N time bins before reconstructing (the direct bounce: 600 for LCT
    /// captures).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub trim_bins: usize,

    /// What the capture file holds: variable, geometry, bin width, orientation.
    #[command(flatten)]
    pub capture: CaptureFlags,

    /// Preprocessing of a raw capture, before --trim-bins.
    #[command(flatten)]
    pub steps: PreprocessFlags,

    /// Relative pulse-spectrum threshold for keeping a frequency bin, in (0, 1).
    #[arg(long, value_name = "T", default_value_t = DEFAULT_SPECTRUM_THRESHOLD,
          allow_hyphen_values = true)]
    pub threshold: f64,

    /// Worker threads [default: one per core].
    #[arg(long, value_name = "N", value_parser = count())]
    pub threads: Option<usize>,

    /// Refuse runs whose memory estimate exceeds this: bytes (suffixes K, M, G, KiB, MiB,
    /// GiB) or a percentage of the RAM [default: 75%].
    #[arg(long, value_name = "BYTES|P%")]
    pub max_memory: Option<String>,

    /// The predicted relative L2 error of the field (against the discrete phasor-field integral
    /// in f64) to aim for, from 1e-300 to 1: with --method auto on a confocal capture, the first
    /// of fast and exact predicted to meet it; any method predicted above it warns. Without it,
    /// --method decides and the prediction is only reported.
    #[arg(long, value_name = "REL", allow_hyphen_values = true)]
    pub tolerance: Option<f64>,

    /// Print the methods considered, with their predicted error and cost, and which was chosen
    /// and why (stderr).
    #[arg(long)]
    pub explain: bool,

    /// Print no warnings, progress or summary (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

/// What a capture file holds, said on the command line (`reconstruct`, `info`; issue 13).
#[derive(Debug, Clone, Args)]
pub struct CaptureFlags {
    /// The variable holding the counts, in a MAT file [default: the first of rect_data, meas,
    /// data, sig, sig_in, transient, counts, sub_Sig present, else the only 3-D variable].
    #[arg(long, value_name = "NAME")]
    pub var: Option<String>,

    /// A flattened scan (MAT): the variable of per-measurement wall positions, (P, 2) or
    /// (P, 3) in metres, for counts of shape (P, nt); grid points without a measurement are
    /// absent (zero counts), and the fill fraction is reported.
    #[arg(long, value_name = "NAME", conflicts_with = "indices")]
    pub positions: Option<String>,

    /// A flattened scan (MAT) addressed by an index list: the variable of 1-based linear
    /// indices (MATLAB order) into the --grid scan, for counts of shape (P, nt).
    #[arg(long, value_name = "NAME", requires = "grid")]
    pub indices: Option<String>,

    /// The N1xN2 scan --indices addresses (MATLAB's size of the full (N1, N2, nt) array).
    #[arg(long, value_name = "N1xN2", requires = "indices")]
    pub grid: Option<String>,

    /// A paired capture (MAT): the variable of per-measurement laser spots, (P, 2) or (P, 3) in
    /// metres, with --positions the sensor points and counts of shape (P, nt); reconstructed
    /// as --pairs says.
    #[arg(long, value_name = "NAME", requires = "positions")]
    pub lasers: Option<String>,

    /// The distance between the outermost scan points along each axis (m; LCT's 2 x width):
    /// used where the file has no size, and over the file's own (with a warning where it
    /// differs).
    #[arg(long, value_name = "M", allow_hyphen_values = true,
          conflicts_with_all = ["width", "spacing"])]
    pub wall_size: Option<f64>,

    /// Half of --wall-size (m): LCT's `width`.
    #[arg(
        long,
        value_name = "M",
        allow_hyphen_values = true,
        conflicts_with = "spacing"
    )]
    pub width: Option<f64>,

    /// The distance between neighbouring scan points (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub spacing: Option<f64>,

    /// Time-bin width, in --unit: used where the file has none (LCT MAT: otherwise the format
    /// default 4 ps, with a warning), and over the file's own (with a warning where it differs).
    #[arg(long, value_name = "V", allow_hyphen_values = true, requires = "unit")]
    pub bin_width: Option<f64>,

    /// Unit of --bin-width: s or m (optical path).
    #[arg(long, value_enum, requires = "bin_width")]
    pub unit: Option<UnitArg>,

    /// Swap the wall's x and y axes (applied first), e.g. to match the figures of the lab that
    /// released the data.
    #[arg(long)]
    pub transpose: bool,

    /// Reverse the wall's x axis (the scene is mirrored about the wall's centre line).
    #[arg(long)]
    pub flip_x: bool,

    /// Reverse the wall's y axis.
    #[arg(long)]
    pub flip_y: bool,
}

/// `--unsnake`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SnakeArg {
    /// The scan ran along x: every other row (1, 3, ...) was recorded right to left.
    X,
    /// The scan ran along y: every other column was recorded reversed.
    Y,
}

/// Preprocessing of a raw capture (`reconstruct`, `preprocess`; issue 13), applied in this
/// order after reading: --unsnake, --t0-from-peak, --time-window, --bin-time, --bin-space.
#[derive(Debug, Clone, Default, Args)]
pub struct PreprocessFlags {
    /// Undo a snake (zigzag) scan order along the axis the scan ran.
    #[arg(long, value_enum, value_name = "AXIS")]
    pub unsnake: Option<SnakeArg>,

    /// Wall points to treat as absent (bad or unscanned): an NPY file of shape (ny, nx) in the
    /// capture's orientation as read, or the name of a variable of the input MAT file (MATLAB
    /// size (N1, N2), mapped as the counts are); 0 = absent, anything else = measured. Absent
    /// points' counts become zero (they add nothing), and the fill fraction is reported.
    #[arg(long, value_name = "FILE.npy|VAR")]
    pub mask: Option<String>,

    /// Align each wall point's time zero on its first-bounce peak (the largest count of its
    /// histogram moves to bin 0: path 0 at the wall); then trim the direct bounce with
    /// --trim-bins.
    #[arg(long)]
    pub t0_from_peak: bool,

    /// Align each wall point's time zero on a calibration: an NPY file of shape (ny, nx) in
    /// the capture's orientation as read, or the name of a variable of the input MAT file
    /// (MATLAB size (N1, N2), mapped onto the wall as the counts are); values in --t0-unit.
    /// Each point's histogram moves that far earlier (whole bins, the rounding reported).
    #[arg(long, value_name = "FILE.npy|VAR", conflicts_with = "t0_from_peak")]
    pub t0_shifts: Option<String>,

    /// Unit of the --t0-shifts values [default: bins].
    #[arg(long, value_enum, value_name = "UNIT", requires = "t0_shifts")]
    pub t0_unit: Option<T0UnitArg>,

    /// Keep only the time bins START:END (0-based, END excluded), after the alignment.
    #[arg(long, value_name = "START:END")]
    pub time_window: Option<String>,

    /// Sum groups of K consecutive time bins.
    #[arg(long, value_name = "K", value_parser = count())]
    pub bin_time: Option<usize>,

    /// Sum K x K blocks of wall points.
    #[arg(long, value_name = "K", value_parser = count())]
    pub bin_space: Option<usize>,
}

impl PreprocessFlags {
    /// Whether any step is asked for.
    pub fn any(&self) -> bool {
        self.unsnake.is_some()
            || self.mask.is_some()
            || self.t0_from_peak
            || self.t0_shifts.is_some()
            || self.time_window.is_some()
            || self.bin_time.is_some()
            || self.bin_space.is_some()
    }
}

/// `--t0-unit`: the unit of a time-zero calibration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum T0UnitArg {
    /// Time bins of the capture as read.
    Bins,
    /// Seconds.
    S,
    /// Picoseconds.
    Ps,
    /// Metres of optical path.
    M,
}

/// `nlos preprocess`.
#[derive(Debug, Args)]
pub struct PreprocessArgs {
    /// The capture (MAT, NPY + JSON sidecar, HDF5 with the hdf5 feature).
    #[arg(value_name = "FILE")]
    pub input: PathBuf,

    /// The cleaned capture: float32 NPY (ny, nx, nt) with its JSON sidecar, or, for a .h5 /
    /// .hdf5 path, a tal HDF5 file (needs the hdf5 feature); written atomically.
    #[arg(short, long, value_name = "CAPTURE.npy")]
    pub output: PathBuf,

    /// What the capture file holds: variable, geometry, bin width, orientation.
    #[command(flatten)]
    pub capture: CaptureFlags,

    /// The steps.
    #[command(flatten)]
    pub steps: PreprocessFlags,

    /// Refuse runs whose memory estimate exceeds this: bytes (suffixes K, M, G, KiB, MiB,
    /// GiB) or a percentage of the RAM [default: 75%].
    #[arg(long, value_name = "BYTES|P%")]
    pub max_memory: Option<String>,

    /// Write a JSON report of the run to PATH (atomically; `-` for stdout).
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,

    /// Print no warnings or summary (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

/// `nlos info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The capture (MAT, NPY + JSON sidecar, HDF5 with the hdf5 feature).
    #[arg(value_name = "FILE", required_unless_present = "adapters")]
    pub input: Option<PathBuf>,

    /// List the GPU adapters wgpu finds (name, type, graphics API, driver): what
    /// `--backend gpu|auto` can use.
    #[arg(long)]
    pub adapters: bool,

    /// What the capture file holds: variable, geometry, bin width, orientation.
    #[command(flatten)]
    pub capture: CaptureFlags,

    /// With --counts: ignore the first N bins when locating the peak of the summed time
    /// response (and report the fraction of the counts in them).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub trim_bins: usize,

    /// Also read the counts (bounded by --max-memory) for the total, the peak of the summed
    /// time response and the fraction in the first --trim-bins bins; without it only the
    /// metadata is read (headers, sidecar, scalars and grids).
    #[arg(long)]
    pub counts: bool,

    /// Depths START:STOP:STEP (m) for the memory estimate [default: 64 depths].
    #[arg(long, value_name = "START:STOP:STEP", allow_hyphen_values = true)]
    pub depths: Option<String>,

    /// With --depths: also plan a reconstruction with this central wavelength (m) and report
    /// its method, kept frequencies and memory estimate.
    #[arg(
        long,
        value_name = "M",
        allow_hyphen_values = true,
        requires = "depths"
    )]
    pub wavelength: Option<f64>,

    /// Pulse cycles for --wavelength.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 4.0,
        allow_hyphen_values = true
    )]
    pub cycles: f64,

    /// Refuse to read captures needing more memory than this: bytes (suffixes K, M, G, KiB,
    /// MiB, GiB) or a percentage of the RAM [default: 75%].
    #[arg(long, value_name = "BYTES|P%")]
    pub max_memory: Option<String>,

    /// Write the summary as JSON to PATH instead of the text on stdout (`-` for stdout).
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,
}

// ---------------------------------------------------------------------------------------------
// Flag parsing shared by the commands (and the demo)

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
