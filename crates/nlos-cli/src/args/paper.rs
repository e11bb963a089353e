//! `nlos paper FIGURE`: one subcommand per figure, each with the figure's own parameters and
//! the paper's values as defaults (taken from the core's `FigNSpec::paper()`, so `--help`
//! shows exactly what a run without flags uses).

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use nlos_core::analysis::paper::{
    self as core_paper, Fig2Spec, Fig3Spec, Fig4Spec, Fig5Spec, Fig6CaptureSpec, Fig6Spec,
    PaperSetup, SamplingSpec,
};

/// `nlos paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Which figure (each has its own parameters: `nlos paper fig3 --help`).
    #[command(subcommand)]
    pub figure: PaperCommand,
}

/// The figures `nlos paper` regenerates.
#[derive(Debug, Subcommand)]
pub enum PaperCommand {
    /// Fig. 2: RSD (Eq. 8) and Fresnel (Eq. 9) propagation in the WDF domain.
    Fig2(Fig2Args),
    /// Fig. 3: PSF, lateral resolution and focused-field spectra on the relay wall.
    Fig3(Fig3Args),
    /// Fig. 4: WDF error maps of RSD vs Fresnel, confocal and non-confocal.
    Fig4(Fig4Args),
    /// Fig. 5: Fresnel focusing error.
    Fig5(Fig5Args),
    /// Fig. 6: aperture coding of the letters target.
    Fig6(Fig6Args),
    /// Section 4.2: the spatial-sampling criterion over depth.
    Sampling(PaperSamplingArgs),
    /// Every figure with the paper's parameters, and index.md / index.html / index.json
    /// pairing each quantitative claim of the paper with the number measured, its reference
    /// and a verdict.
    All(PaperOut),
}

impl PaperCommand {
    /// The output options every figure has.
    pub fn out(&self) -> &PaperOut {
        match self {
            Self::Fig2(a) => &a.out,
            Self::Fig3(a) => &a.out,
            Self::Fig4(a) => &a.out,
            Self::Fig5(a) => &a.out,
            Self::Fig6(a) => &a.out,
            Self::Sampling(a) => &a.out,
            Self::All(o) => o,
        }
    }
}

/// Where a figure goes.
#[derive(Debug, Args)]
pub struct PaperOut {
    /// Output directory (created if missing; files in it are replaced atomically).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Print no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

/// The relay wall and wavelength of Figs. 3–6 and the sampling figure.
#[derive(Debug, Args)]
pub struct PaperWallArgs {
    /// Wall half side N (m): the wall is the square [−N, N]² (paper: 2 m × 2 m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = core_paper::HALF_SIDE_M)]
    pub wall_half_side: f64,

    /// Wall sample spacing Δ (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = core_paper::SPACING_M)]
    pub spacing: f64,

    /// Phasor-field wavelength λ (m); at least 2Δ.
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = core_paper::WAVELENGTH_M)]
    pub wavelength: f64,
}

/// Largest wall side in samples the figures accept (a 2001² wall is already minutes of PSFs).
pub const MAX_WALL_SAMPLES: usize = 2001;

impl PaperWallArgs {
    /// The setup these flags describe. Errors: the core's validation (positive, finite,
    /// λ ≥ 2Δ), or more than [`MAX_WALL_SAMPLES`] samples per side.
    pub fn setup(&self) -> Result<PaperSetup> {
        let w = PaperSetup::new(self.wall_half_side, self.spacing, self.wavelength)?;
        if w.samples() > MAX_WALL_SAMPLES {
            bail!(
                "--wall-half-side {} with --spacing {} gives {} samples per side; valid: at most \
                 {MAX_WALL_SAMPLES} (2N/Δ + 1)",
                self.wall_half_side,
                self.spacing,
                w.samples()
            );
        }
        Ok(w)
    }
}

/// A point `x,y` (m) on a plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct XyArg(pub f64, pub f64);

impl FromStr for XyArg {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let parse = |v: &str| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("'{s}': expected X,Y in metres, two finite numbers"))
        };
        match s.split_once(',') {
            Some((x, y)) => Ok(Self(parse(x)?, parse(y)?)),
            None => Err(format!("'{s}': expected X,Y in metres, e.g. 0.3,0")),
        }
    }
}

impl fmt::Display for XyArg {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{}", self.0, self.1)
    }
}

fn xy(v: &[(f64, f64)]) -> Vec<XyArg> {
    v.iter().map(|&(x, y)| XyArg(x, y)).collect()
}

fn pairs(v: &[XyArg]) -> Vec<(f64, f64)> {
    v.iter().map(|p| (p.0, p.1)).collect()
}

/// `nlos paper fig2`.
#[derive(Debug, Args)]
pub struct Fig2Args {
    #[command(flatten)]
    pub out: PaperOut,

    /// Wavelength λ (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig2Spec::paper().wavelength_m)]
    pub wavelength: f64,

    /// Sample spacing of the 1D field (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig2Spec::paper().spacing_m)]
    pub spacing: f64,

    /// Samples of the input field (the WDF is samples × 2·samples).
    #[arg(long, value_name = "N", default_value_t = Fig2Spec::paper().samples)]
    pub samples: usize,

    /// Width s of the Gaussian input exp(−x²/(2s²)) (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig2Spec::paper().gaussian_sigma_m)]
    pub sigma: f64,

    /// Propagation distance z (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig2Spec::paper().z_m)]
    pub z: f64,
}

/// Largest Fig. 2 input (its WDF is n × 2n f64 per panel).
pub const MAX_FIG2_SAMPLES: usize = 4096;

impl Fig2Args {
    /// The spec these flags describe, validated.
    pub fn spec(&self) -> Result<Fig2Spec> {
        positive("--wavelength", self.wavelength)?;
        positive("--spacing", self.spacing)?;
        positive("--sigma", self.sigma)?;
        positive("--z", self.z)?;
        if !(8..=MAX_FIG2_SAMPLES).contains(&self.samples) {
            bail!("--samples {}: valid 8..={MAX_FIG2_SAMPLES}", self.samples);
        }
        Ok(Fig2Spec {
            wavelength_m: self.wavelength,
            spacing_m: self.spacing,
            samples: self.samples,
            gaussian_sigma_m: self.sigma,
            z_m: self.z,
        })
    }
}

/// `nlos paper fig3`.
#[derive(Debug, Args)]
pub struct Fig3Args {
    #[command(flatten)]
    pub out: PaperOut,

    #[command(flatten)]
    pub wall: PaperWallArgs,

    /// Depth of Figs. 3a–b (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig3Spec::paper().z_m)]
    pub z: f64,

    /// Fig. 3a: target positions per axis (m; the targets are their grid, and may lie
    /// outside the wall).
    #[arg(long, value_name = "M,..", value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = Fig3Spec::paper().grid_positions_m)]
    pub targets: Vec<f64>,

    /// Fig. 3b: the targets whose spectra are shown, as X,Y (m; repeat the flag).
    #[arg(long = "box", value_name = "X,Y", allow_hyphen_values = true,
          default_values_t = xy(&Fig3Spec::paper().box_positions_m))]
    pub boxes: Vec<XyArg>,

    /// Depths of the on-axis profiles and of the resolution map (m).
    #[arg(long, value_name = "M,..", value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = Fig3Spec::paper().depths_m)]
    pub depths: Vec<f64>,

    /// The PSF profiles show |x| ≤ this (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig3Spec::paper().profile_half_m)]
    pub profile_half: f64,

    /// Side of the checkerboard squares (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig3Spec::paper().checker_square_m)]
    pub checker_square: f64,

    /// The checkerboard covers |x|, |y| < this (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig3Spec::paper().checker_half_m)]
    pub checker_half: f64,

    /// Depths the checkerboard is imaged at (m).
    #[arg(long, value_name = "M,..", value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = Fig3Spec::paper().checker_depths_m)]
    pub checker_depths: Vec<f64>,

    /// Resolution map: positions per axis (centred, --map-step apart).
    #[arg(long, value_name = "N", default_value_t = Fig3Spec::paper().map_n)]
    pub map_n: usize,

    /// Resolution map step (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig3Spec::paper().map_step_m)]
    pub map_step: f64,
}

/// Most resolution-map positions per axis.
pub const MAX_MAP_N: usize = 41;

impl Fig3Args {
    /// The spec these flags describe, validated.
    pub fn spec(&self) -> Result<Fig3Spec> {
        positive("--z", self.z)?;
        finite_list("--targets", &self.targets)?;
        if self.boxes.is_empty() {
            bail!("--box: valid one or more X,Y points");
        }
        positive_list("--depths", &self.depths)?;
        positive("--profile-half", self.profile_half)?;
        positive("--checker-square", self.checker_square)?;
        positive("--checker-half", self.checker_half)?;
        positive_list("--checker-depths", &self.checker_depths)?;
        positive("--map-step", self.map_step)?;
        if !(1..=MAX_MAP_N).contains(&self.map_n) {
            bail!("--map-n {}: valid 1..={MAX_MAP_N}", self.map_n);
        }
        Ok(Fig3Spec {
            z_m: self.z,
            grid_positions_m: self.targets.clone(),
            box_positions_m: pairs(&self.boxes),
            depths_m: self.depths.clone(),
            profile_half_m: self.profile_half,
            checker_square_m: self.checker_square,
            checker_half_m: self.checker_half,
            checker_depths_m: self.checker_depths.clone(),
            map_n: self.map_n,
            map_step_m: self.map_step,
        })
    }
}

/// `nlos paper fig4`.
#[derive(Debug, Args)]
pub struct Fig4Args {
    #[command(flatten)]
    pub out: PaperOut,

    #[command(flatten)]
    pub wall: PaperWallArgs,

    /// Target depths (m).
    #[arg(long, value_name = "M,..", value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = Fig4Spec::paper().depths_m)]
    pub depths: Vec<f64>,

    /// y (m) of the line the WDFs are taken along.
    #[arg(long, value_name = "M", allow_hyphen_values = true,
          default_value_t = Fig4Spec::paper().line_y_m)]
    pub line_y: f64,

    /// The non-confocal illumination point on the wall, X,Y (m).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true,
          default_value_t = XyArg(Fig4Spec::paper().illumination_point_m.0,
                                  Fig4Spec::paper().illumination_point_m.1))]
    pub illumination: XyArg,
}

impl Fig4Args {
    /// The spec these flags describe, validated.
    pub fn spec(&self) -> Result<Fig4Spec> {
        positive_list("--depths", &self.depths)?;
        finite("--line-y", self.line_y)?;
        Ok(Fig4Spec {
            depths_m: self.depths.clone(),
            line_y_m: self.line_y,
            illumination_point_m: (self.illumination.0, self.illumination.1),
        })
    }
}

/// `nlos paper fig5`.
#[derive(Debug, Args)]
pub struct Fig5Args {
    #[command(flatten)]
    pub out: PaperOut,

    #[command(flatten)]
    pub wall: PaperWallArgs,

    /// Map targets per axis (m; the targets are their grid).
    #[arg(long, value_name = "M,..", value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = Fig5Spec::paper().map_positions_m)]
    pub map_positions: Vec<f64>,

    /// Depths of the maps (m).
    #[arg(long, value_name = "M,..", value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = Fig5Spec::paper().map_depths_m)]
    pub map_depths: Vec<f64>,

    /// Targets of the peak-loss table, as X,Y (m; repeat the flag).
    #[arg(long = "table-target", value_name = "X,Y", allow_hyphen_values = true,
          default_values_t = xy(&Fig5Spec::paper().table_targets_m))]
    pub table_targets: Vec<XyArg>,

    /// Depths of the table (m).
    #[arg(long, value_name = "M,..", value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = Fig5Spec::paper().table_depths_m)]
    pub table_depths: Vec<f64>,
}

impl Fig5Args {
    /// The spec these flags describe, validated.
    pub fn spec(&self) -> Result<Fig5Spec> {
        finite_list("--map-positions", &self.map_positions)?;
        positive_list("--map-depths", &self.map_depths)?;
        if self.table_targets.is_empty() {
            bail!("--table-target: valid one or more X,Y points");
        }
        positive_list("--table-depths", &self.table_depths)?;
        Ok(Fig5Spec {
            map_positions_m: self.map_positions.clone(),
            map_depths_m: self.map_depths.clone(),
            table_targets_m: pairs(&self.table_targets),
            table_depths_m: self.table_depths.clone(),
        })
    }
}

/// `nlos paper fig6`.
#[derive(Debug, Args)]
pub struct Fig6Args {
    #[command(flatten)]
    pub out: PaperOut,

    #[command(flatten)]
    pub wall: PaperWallArgs,

    /// Depth of the letters (m; the paper does not give one).
    #[arg(long, value_name = "M", allow_hyphen_values = true, default_value_t = Fig6Spec::paper().z_m)]
    pub z: f64,

    /// Seed of the random apertures.
    #[arg(long, value_name = "N", default_value_t = Fig6Spec::paper().seed)]
    pub seed: u64,

    /// The real capture imaged through the same apertures (any format `reconstruct` reads),
    /// or `none` [default: the shipped data/lct_data_diffuse_s.mat where it is found].
    #[arg(long, value_name = "FILE|none")]
    pub capture: Option<String>,

    /// Time bins zeroed at the start of the capture (its direct bounce off the wall).
    #[arg(long, value_name = "N", default_value_t = SHIPPED_TRIM_BINS)]
    pub capture_trim_bins: usize,

    /// Phasor-field wavelength λ_c for the capture (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true,
          default_value_t = Fig6CaptureSpec::shipped_capture().wavelength_m)]
    pub capture_wavelength: f64,

    /// Pulse cycles for the capture.
    #[arg(long, value_name = "N", allow_hyphen_values = true,
          default_value_t = Fig6CaptureSpec::shipped_capture().cycles)]
    pub capture_cycles: f64,

    /// Depths reconstructed from the capture (m): START:STOP:STEP, STOP included.
    #[arg(
        long,
        value_name = "START:STOP:STEP",
        allow_hyphen_values = true,
        default_value = "0.3:0.8:0.01"
    )]
    pub capture_depths: String,
}

/// Bins of the shipped capture's direct bounce (data/README.md).
pub const SHIPPED_TRIM_BINS: usize = 600;

impl Fig6Args {
    /// The spec these flags describe, validated.
    pub fn spec(&self) -> Result<Fig6Spec> {
        positive("--z", self.z)?;
        Ok(Fig6Spec {
            z_m: self.z,
            seed: self.seed,
        })
    }

    /// The capture's reconstruction spec (the seed is the figure's).
    pub fn capture_spec(&self) -> Result<Fig6CaptureSpec> {
        positive("--capture-wavelength", self.capture_wavelength)?;
        positive("--capture-cycles", self.capture_cycles)?;
        let depths = crate::commands::transient::parse_depths(&self.capture_depths)
            .map_err(|e| anyhow::anyhow!("--capture-depths: {e}"))?;
        Ok(Fig6CaptureSpec {
            wavelength_m: self.capture_wavelength,
            cycles: self.capture_cycles,
            depths,
            seed: self.seed,
        })
    }
}

/// `nlos paper sampling`.
#[derive(Debug, Args)]
pub struct PaperSamplingArgs {
    #[command(flatten)]
    pub out: PaperOut,

    #[command(flatten)]
    pub wall: PaperWallArgs,

    /// Depths Z (m).
    #[arg(long, value_name = "M,..", value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = SamplingSpec::paper().depths_m)]
    pub depths: Vec<f64>,

    /// ε: the fraction of spectral energy allowed above ν_max, in (0, 1).
    #[arg(long, value_name = "FRACTION", allow_hyphen_values = true, default_value_t = SamplingSpec::paper().energy_epsilon)]
    pub epsilon: f64,
}

impl PaperSamplingArgs {
    /// The spec these flags describe, validated.
    pub fn spec(&self) -> Result<SamplingSpec> {
        positive_list("--depths", &self.depths)?;
        if !(self.epsilon > 0.0 && self.epsilon < 1.0) {
            bail!("--epsilon {}: valid in (0, 1)", self.epsilon);
        }
        Ok(SamplingSpec {
            depths_m: self.depths.clone(),
            energy_epsilon: self.epsilon,
        })
    }
}

fn finite(name: &str, v: f64) -> Result<()> {
    if !v.is_finite() {
        bail!("{name} {v}: valid a finite number (m)");
    }
    Ok(())
}

fn positive(name: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        bail!("{name} {v}: valid finite and > 0");
    }
    Ok(())
}

/// Most values in one list flag.
pub const MAX_LIST: usize = 64;

fn finite_list(name: &str, v: &[f64]) -> Result<()> {
    if v.is_empty() || v.len() > MAX_LIST {
        bail!("{name}: valid 1..={MAX_LIST} values, got {}", v.len());
    }
    v.iter().try_for_each(|&x| finite(name, x))
}

fn positive_list(name: &str, v: &[f64]) -> Result<()> {
    finite_list(name, v)?;
    v.iter().try_for_each(|&x| positive(name, x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(subcommand)]
        figure: PaperCommand,
    }

    fn parse(args: &[&str]) -> PaperCommand {
        let mut v = vec!["paper"];
        v.extend_from_slice(args);
        Cli::try_parse_from(v).expect("parses").figure
    }

    #[test]
    fn defaults_are_the_papers() {
        let paper_wall = PaperSetup::paper().unwrap();
        match parse(&["fig2", "--out", "d"]) {
            PaperCommand::Fig2(a) => assert_eq!(a.spec().unwrap(), Fig2Spec::paper()),
            other => panic!("{other:?}"),
        }
        match parse(&["fig3", "--out", "d"]) {
            PaperCommand::Fig3(a) => {
                assert_eq!(a.spec().unwrap(), Fig3Spec::paper());
                assert_eq!(a.wall.setup().unwrap(), paper_wall);
            }
            other => panic!("{other:?}"),
        }
        match parse(&["fig4", "--out", "d"]) {
            PaperCommand::Fig4(a) => assert_eq!(a.spec().unwrap(), Fig4Spec::paper()),
            other => panic!("{other:?}"),
        }
        match parse(&["fig5", "--out", "d"]) {
            PaperCommand::Fig5(a) => assert_eq!(a.spec().unwrap(), Fig5Spec::paper()),
            other => panic!("{other:?}"),
        }
        match parse(&["fig6", "--out", "d"]) {
            PaperCommand::Fig6(a) => {
                assert_eq!(a.spec().unwrap(), Fig6Spec::paper());
                assert_eq!(
                    a.capture_spec().unwrap(),
                    Fig6CaptureSpec::shipped_capture()
                );
            }
            other => panic!("{other:?}"),
        }
        match parse(&["sampling", "--out", "d"]) {
            PaperCommand::Sampling(a) => assert_eq!(a.spec().unwrap(), SamplingSpec::paper()),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn flags_reach_the_spec() {
        match parse(&[
            "fig3",
            "--out",
            "d",
            "--targets",
            "-1.2,0,1.2",
            "--box",
            "-1.2,0",
            "--box",
            "0,0.5",
            "--depths",
            "0.7",
            "--map-n",
            "3",
            "--wavelength",
            "0.08",
        ]) {
            PaperCommand::Fig3(a) => {
                let s = a.spec().unwrap();
                assert_eq!(s.grid_positions_m, vec![-1.2, 0.0, 1.2]);
                assert_eq!(s.box_positions_m, vec![(-1.2, 0.0), (0.0, 0.5)]);
                assert_eq!(s.depths_m, vec![0.7]);
                assert_eq!(s.map_n, 3);
                assert_eq!(a.wall.setup().unwrap().wavelength_m, 0.08);
            }
            other => panic!("{other:?}"),
        }
        match parse(&["fig4", "--out", "d", "--illumination", "-0.5,0.25"]) {
            PaperCommand::Fig4(a) => {
                assert_eq!(a.spec().unwrap().illumination_point_m, (-0.5, 0.25))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn bad_values_are_errors_with_the_valid_range() {
        let cases: [(&[&str], &str); 6] = [
            (&["fig3", "--out", "d", "--z", "-1"], "valid finite and > 0"),
            (&["fig3", "--out", "d", "--map-n", "0"], "valid 1..=41"),
            (
                &["fig5", "--out", "d", "--map-depths", "0,1"],
                "valid finite and > 0",
            ),
            (
                &["sampling", "--out", "d", "--epsilon", "1"],
                "valid in (0, 1)",
            ),
            (&["fig2", "--out", "d", "--samples", "4"], "valid 8..=4096"),
            (
                &["fig6", "--out", "d", "--z", "inf"],
                "valid finite and > 0",
            ),
        ];
        for (args, want) in cases {
            let e = match parse(args) {
                PaperCommand::Fig2(a) => a.spec().map(|_| ()),
                PaperCommand::Fig3(a) => a.spec().map(|_| ()),
                PaperCommand::Fig5(a) => a.spec().map(|_| ()),
                PaperCommand::Fig6(a) => a.spec().map(|_| ()),
                PaperCommand::Sampling(a) => a.spec().map(|_| ()),
                other => panic!("{other:?}"),
            }
            .expect_err("rejected");
            assert!(e.to_string().contains(want), "{args:?}: {e}");
        }
        let wall = PaperWallArgs {
            wall_half_side: 1.0,
            spacing: 0.03,
            wavelength: 0.04,
        };
        assert!(
            wall.setup()
                .unwrap_err()
                .to_string()
                .contains(">= 2·spacing")
        );
        let wall = PaperWallArgs {
            wall_half_side: 100.0,
            spacing: 0.01,
            wavelength: 0.04,
        };
        assert!(
            wall.setup()
                .unwrap_err()
                .to_string()
                .contains("at most 2001")
        );
        assert!("0.3".parse::<XyArg>().is_err());
        assert!("a,0".parse::<XyArg>().is_err());
        assert_eq!("-0.5, 2".parse::<XyArg>(), Ok(XyArg(-0.5, 2.0)));
    }
}
