//! `nlos psf`, `nlos fresnel-error`, `nlos sampling`, `nlos aperture`: the paper's NLOS analysis
//! (sections 3-4) on a user's own setup.
//!
//! Every command validates all of its flags first (ranges in the messages, nothing computed or
//! written on bad input), then computes with `nlos-core` ([`nlos_core::analysis::psf`],
//! [`nlos_core::analysis::focus_error`], [`nlos_core::analysis::sampling`], [`nlos_core::analysis::aperture`]), then writes its
//! outputs atomically: PNG figures (x across, +y up, units on the axes, colour bar), EXR float32
//! data (row 0 = largest y, so that image viewers also show +y up) and a JSON report whose keys
//! carry their units.
//!
//! The wall is the square `[−N, N]²` sampled every `Δ` (`⌊2N/Δ⌋ + 1` samples per side, centred on
//! the origin); the aperture T(x, y) (paper Eq. 15 and section 4.1) is placed on it.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use ndarray::{Array2, ArrayView2, Axis};
use nlos_core::analysis::aperture::{Aperture, Wall, image_quality, open_extent, open_fraction};
use nlos_core::analysis::focus_error::{FocusErrorCase, focus_error};
use nlos_core::analysis::illumination::{ForwardModel, Illumination, TargetScene};
use nlos_core::analysis::psf::{
    BAND_ENERGY_FRACTION, BAND_POWER_FRACTION, Bandwidth, FRAUNHOFER_FWHM_FACTOR, PointTarget,
    PsfSetup, ResolutionMapSpec, bandwidth, numerical_aperture_frequency, psf, resolution,
    resolution_map,
};
use nlos_core::analysis::sampling::{SamplingStudy, sampling_criterion};
use nlos_core::analysis::targets::LetterTarget;
use nlos_core::{Complex64, Grid1, Grid2, NlosError};
use serde::Serialize;

use crate::figures::{self, MapStyle};
use crate::report::{check_output, finite, write_json};
use crate::term;

/// The paper's wall half side N (m): a 2 m × 2 m wall (also the `--half-side` default).
pub const PAPER_HALF_SIDE_M: f64 = 1.0;
/// The paper's wall spacing Δ (m) (also the `--spacing` default).
pub const PAPER_SPACING_M: f64 = 0.01;
/// The paper's central wavelength λ_c (m) (also the `--wavelength` default).
pub const PAPER_WAVELENGTH_M: f64 = 0.04;
/// Largest number of wall samples per side (a 4001² wall already takes ~1 GiB of FFT buffers).
pub const MAX_WALL_SAMPLES: usize = 4001;
/// Rounding slack when counting the wall samples `2N/Δ + 1` (so that `N = 1, Δ = 0.01` gives 201).
const COUNT_SLACK: f64 = 1e-9;
/// Decades below the maximum that the log-scaled PSF and spectrum PNGs show.
pub const PSF_PNG_DECADES: f64 = 4.0;
/// Decades of the spectrum PNGs.
pub const SPECTRUM_PNG_DECADES: f64 = 6.0;
/// The spectrum PNGs show `|ν| ≤ SPECTRUM_PNG_NU_FACTOR / λ` (the propagating band and a margin).
pub const SPECTRUM_PNG_NU_FACTOR: f64 = 1.25;
/// The Fraunhofer estimate `0.886 λz/D` assumes paraxial focusing: it is reported as applicable
/// when `z ≥ FRAUNHOFER_MIN_Z_OVER_D · D` (then NA ≤ 0.1).
pub const FRAUNHOFER_MIN_Z_OVER_D: f64 = 5.0;
/// Default letter-box width of the built-in "NLOS" target, as a fraction of the wall side.
pub const LETTERS_WIDTH_FRACTION: f64 = 0.6;
/// Height / width of the "NLOS" box that keeps the 5×7 glyph cells square (23 columns, 7 rows).
pub const LETTERS_ASPECT: f64 = 7.0 / 23.0;

// ---------------------------------------------------------------------------------------------
// Shared flags.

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

// ---------------------------------------------------------------------------------------------
// Parsing and validation helpers (shared with `paper_nlos`).

fn invalid(name: &'static str, value: impl std::fmt::Display, range: &'static str) -> NlosError {
    NlosError::InvalidParameter {
        name,
        value: value.to_string(),
        range,
    }
}

fn positive(name: &'static str, v: f64) -> std::result::Result<f64, NlosError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(name, v, "finite and > 0"))
    }
}

/// Most values a comma-separated list flag takes.
const MAX_LIST: usize = 256;

/// Comma-separated numbers (m): `"0.3,-0.2,1.5"`.
pub(crate) fn parse_list(flag: &str, text: &str) -> Result<Vec<f64>> {
    let items: Vec<&str> = text.split(',').map(str::trim).collect();
    if items.iter().all(|s| s.is_empty()) {
        bail!("invalid {flag} {text:?}: expected comma-separated numbers, e.g. 0.5,1,2");
    }
    if items.len() > MAX_LIST {
        bail!(
            "invalid {flag}: {} values given; valid range is 1 ..= {MAX_LIST} values",
            items.len()
        );
    }
    items
        .iter()
        .map(|s| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .with_context(|| {
                    format!(
                        "invalid {flag} {text:?}: {s:?} is not a finite number (expected \
                         comma-separated numbers)"
                    )
                })
        })
        .collect()
}

/// Exactly `n` comma-separated numbers.
fn parse_tuple<const N: usize>(flag: &str, text: &str, what: &str) -> Result<[f64; N]> {
    let v = parse_list(flag, text).with_context(|| format!("{flag} is {what}"))?;
    <[f64; N]>::try_from(v.as_slice()).map_err(|_| {
        anyhow::anyhow!(
            "invalid {flag} {text:?}: expected {what} ({N} comma-separated numbers), got {}",
            v.len()
        )
    })
}

/// The validated wall grid and wavelength of [`WallArgs`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct WallSpec {
    pub half_side_m: f64,
    pub spacing_m: f64,
    pub wavelength_m: f64,
    pub grid: Grid2,
}

impl WallSpec {
    /// Validates `N`, `Δ`, `λ` (λ ≥ 2Δ, paper Eq. 14) and builds the centred wall grid.
    pub(crate) fn new(half_side_m: f64, spacing_m: f64, wavelength_m: f64) -> Result<Self> {
        let n_half =
            positive("wall half side N (m)", half_side_m).context("invalid --half-side")?;
        let d = positive("wall spacing Δ (m)", spacing_m).context("invalid --spacing")?;
        let lambda = positive("wavelength λ (m)", wavelength_m).context("invalid --wavelength")?;
        if lambda < 2.0 * d {
            return Err(invalid(
                "wavelength λ (m)",
                lambda,
                ">= 2·spacing: the wall samples must carry the phasor field (paper Eq. 14)",
            ))
            .with_context(|| format!("invalid --wavelength (spacing {d} m)"));
        }
        let cells = 2.0 * n_half / d;
        if cells + 1.0 > MAX_WALL_SAMPLES as f64 {
            return Err(invalid(
                "wall samples per side 2N/Δ + 1",
                format!("{:.0}", cells + 1.0),
                "<= 4001 (raise --spacing or lower --half-side)",
            ))
            .context("invalid --half-side / --spacing");
        }
        let n = (cells + COUNT_SLACK).floor() as usize + 1;
        let g = Grid1::centered(n, d)?;
        Ok(Self {
            half_side_m: n_half,
            spacing_m: d,
            wavelength_m: lambda,
            grid: Grid2::new(g, g),
        })
    }

    pub(crate) fn from_args(a: &WallArgs) -> Result<Self> {
        Self::new(a.half_side, a.spacing, a.wavelength)
    }

    pub(crate) fn samples(&self) -> usize {
        self.grid.x.len()
    }
}

/// The validated aperture of [`ApertureSelect`], sampled once on the wall.
#[derive(Debug, Clone)]
pub(crate) struct ApertureSpec {
    pub aperture: Aperture,
    pub mask_file: Option<String>,
}

impl ApertureSpec {
    pub(crate) fn from_args(a: &ApertureSelect, wall: &WallSpec) -> Result<Self> {
        let (aperture, flag, mask_file) = if let Some(path) = &a.mask {
            let values = load_mask(path, &wall.grid)?;
            (
                Aperture::Mask {
                    values,
                    threshold: threshold(a.threshold)?,
                },
                "invalid --mask",
                Some(path.display().to_string()),
            )
        } else {
            let n = wall.half_side_m;
            let ap = match a.aperture {
                ApertureArg::Square => Aperture::Square { half_side_m: n },
                ApertureArg::Circle => Aperture::Circle { radius_m: n },
                ApertureArg::Half => Aperture::HalfBlockedSquare { half_side_m: n },
                ApertureArg::Random => Aperture::Random {
                    discard_fraction: a.discard,
                    seed: a.seed,
                },
            };
            let flag = if a.aperture == ApertureArg::Random {
                "invalid --discard"
            } else {
                "invalid --aperture"
            };
            (ap, flag, None)
        };
        aperture.sample(&wall.grid).context(flag)?;
        Ok(Self {
            aperture,
            mask_file,
        })
    }
}

fn threshold(t: f64) -> Result<f64> {
    if t.is_finite() && (0.0..=1.0).contains(&t) {
        Ok(t)
    } else {
        Err(invalid("mask luminance threshold", t, "in [0, 1]")).context("invalid --threshold")
    }
}

/// Luminance in [0, 1] of a PNG, as an array on `grid` (the image's top row at the largest y).
pub(crate) fn load_mask(path: &Path, grid: &Grid2) -> Result<Array2<f64>> {
    nlos_cli::atomic::note_input("the --mask image", path);
    let ctx = || format!("invalid --mask {}", path.display());
    // Not a FIFO or device: opening one would block or never end.
    nlos_cli::capture_io::regular_file_len(path)
        .context("cannot open the file")
        .with_context(ctx)?;
    let file = std::fs::File::open(path)
        .context("cannot open the file")
        .with_context(ctx)?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder
        .read_info()
        .context("not a readable PNG")
        .with_context(ctx)?;
    // The size check comes before the pixel buffer is allocated (a header may claim any size).
    let (w, h) = (reader.info().width as usize, reader.info().height as usize);
    let (ny, nx) = grid.shape();
    if (w, h) != (nx, ny) {
        bail!(
            "invalid --mask {}: the image is {w}x{h} pixels, and the wall has {nx}x{ny} samples \
             (width x height; 2·--half-side/--spacing + 1 per side)",
            path.display()
        );
    }
    let size = reader
        .output_buffer_size()
        .context("PNG too large")
        .with_context(ctx)?;
    let mut buf = vec![0u8; size];
    let info = reader
        .next_frame(&mut buf)
        .context("cannot decode the PNG")
        .with_context(ctx)?;
    let (w, h) = (info.width as usize, info.height as usize);
    let (ny, nx) = grid.shape();
    if (w, h) != (nx, ny) {
        bail!(
            "invalid --mask {}: the image is {w}x{h} pixels, and the wall has {nx}x{ny} samples \
             (width x height; 2·--half-side/--spacing + 1 per side)",
            path.display()
        );
    }
    let channels = info.color_type.samples();
    let stride = info.line_size;
    Ok(Array2::from_shape_fn((ny, nx), |(i, j)| {
        // Wall row i is at y_i ascending; image row 0 is the top (largest y).
        let p = &buf[(ny - 1 - i) * stride + j * channels..];
        let v = match channels {
            1 | 2 => f64::from(p[0]),
            _ => 0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2]),
        };
        v / 255.0
    }))
}

/// A point target `x,y,z` (m), checked to be in front of the wall (z > 0).
pub(crate) fn parse_target(text: &str) -> Result<PointTarget> {
    let [x, y, z] = parse_tuple::<3>("--target", text, "the target position x,y,z in metres")?;
    positive("target depth z (m)", z).context("invalid --target")?;
    Ok(PointTarget {
        x_m: x,
        y_m: y,
        z_m: z,
    })
}

fn check_in_window(flag: &str, what: &str, v: f64, axis: &Grid1) -> Result<()> {
    let (lo, hi) = (axis.coord(0), axis.coord(axis.len() - 1));
    let slack = 1e-9 * axis.spacing();
    if v < lo - slack || v > hi + slack {
        bail!(
            "invalid {flag}: {what} = {v} m is outside the output window; valid range is \
             [{lo}, {hi}] m (the wall's extent; --window-n centres a window on the target)"
        );
    }
    Ok(())
}

/// `[y]` flipped so that row 0 is the largest y (the EXR / image convention), as f32.
pub(crate) fn exr_rows(a: ArrayView2<f64>) -> Array2<f32> {
    let mut f = a.mapv(|v| v as f32);
    f.invert_axis(Axis(0));
    f
}

/// Writes EXR layers (shape `(ny, nx)` each, +y up) to `path`.
pub(crate) fn write_exr(path: &Path, layers: &[(String, Array2<f64>)]) -> Result<()> {
    let data: Vec<(String, Array2<f32>)> = layers
        .iter()
        .map(|(n, a)| (n.clone(), exr_rows(a.view())))
        .collect();
    let Some((_, first)) = data.first() else {
        bail!("no EXR layer to write");
    };
    let (h, w) = first.dim();
    let views: Vec<(String, ArrayView2<f32>)> =
        data.iter().map(|(n, a)| (n.clone(), a.view())).collect();
    nlos_cli::exr_out::write_exr_layers(path, w, h, &views)
        .with_context(|| format!("cannot write the EXR file {}", path.display()))
}

/// The part of a spectrum with `|ν_x|, |ν_y| ≤ nu_max`, with its first ν and spacing per axis.
pub(crate) struct SpectrumView {
    pub power: Array2<f64>,
    pub nu_x: (f64, f64),
    pub nu_y: (f64, f64),
}

pub(crate) fn crop_spectrum(b: &Bandwidth, nu_max: f64) -> SpectrumView {
    let (py, px) = b.power.dim();
    let keep = |n: usize, nu0: f64, d: f64| -> (usize, usize) {
        let idx: Vec<usize> = (0..n)
            .filter(|&k| (nu0 + k as f64 * d).abs() <= nu_max)
            .collect();
        match (idx.first(), idx.last()) {
            (Some(&a), Some(&z)) => (a, z + 1),
            _ => (0, n),
        }
    };
    let (j0, j1) = keep(px, b.nu_x0_cycles_per_m, b.dnu_x_cycles_per_m);
    let (i0, i1) = keep(py, b.nu_y0_cycles_per_m, b.dnu_y_cycles_per_m);
    let power = b.power.slice(ndarray::s![i0..i1, j0..j1]).to_owned();
    let m = power.iter().fold(0.0f64, |m, &v| m.max(v));
    SpectrumView {
        power: if m > 0.0 { power / m } else { power },
        nu_x: (
            b.nu_x0_cycles_per_m + j0 as f64 * b.dnu_x_cycles_per_m,
            b.dnu_x_cycles_per_m,
        ),
        nu_y: (
            b.nu_y0_cycles_per_m + i0 as f64 * b.dnu_y_cycles_per_m,
            b.dnu_y_cycles_per_m,
        ),
    }
}

/// Writes a focused field's power spectrum (normalised, log) cropped to the propagating band.
pub(crate) fn spectrum_png(path: &Path, b: &Bandwidth, wavelength: f64, title: &str) -> Result<()> {
    // The spectrum's axes start at −Nyquist.
    let nyq = b.nu_x0_cycles_per_m.abs().min(b.nu_y0_cycles_per_m.abs());
    let v = crop_spectrum(b, (SPECTRUM_PNG_NU_FACTOR / wavelength).min(nyq));
    figures::spectrum_map(
        path,
        v.power.view(),
        v.nu_x,
        v.nu_y,
        title,
        "|F|^2 (normalised)",
        MapStyle::IntensityLog(SPECTRUM_PNG_DECADES),
    )
}

/// `a / max(a)` (unchanged if the maximum is not positive).
pub(crate) fn normalised(a: &Array2<f64>) -> Array2<f64> {
    let m = a.iter().fold(0.0f64, |m, &v| m.max(v));
    if m > 0.0 { a / m } else { a.clone() }
}

/// The Fraunhofer estimate and whether it applies.
#[derive(Debug, Serialize)]
pub(crate) struct Fraunhofer {
    /// `0.886 λ z / D_x` (m), D the open aperture's bounding box along x.
    pub fraunhofer_fwhm_x_m: f64,
    /// `0.886 λ z / D_y` (m).
    pub fraunhofer_fwhm_y_m: f64,
    pub fwhm_x_over_fraunhofer: Option<f64>,
    pub fwhm_y_over_fraunhofer: Option<f64>,
    /// `z ≥ 5·max(D_x, D_y)`: paraxial focusing, where the sinc² far-field estimate holds.
    pub fraunhofer_applies: bool,
}

pub(crate) fn fraunhofer(
    lambda: f64,
    z: f64,
    d: (f64, f64),
    fwhm: (Option<f64>, Option<f64>),
) -> Fraunhofer {
    // docs/closed_forms.md §2: FWHM of sinc²(D x/(λz)).
    let fx = FRAUNHOFER_FWHM_FACTOR * lambda * z / d.0;
    let fy = FRAUNHOFER_FWHM_FACTOR * lambda * z / d.1;
    Fraunhofer {
        fraunhofer_fwhm_x_m: fx,
        fraunhofer_fwhm_y_m: fy,
        fwhm_x_over_fraunhofer: fwhm.0.and_then(|f| finite(f / fx)),
        fwhm_y_over_fraunhofer: fwhm.1.and_then(|f| finite(f / fy)),
        fraunhofer_applies: z >= FRAUNHOFER_MIN_Z_OVER_D * d.0.max(d.1),
    }
}

/// The wall in a JSON report.
#[derive(Debug, Serialize)]
pub(crate) struct WallReport {
    pub half_side_m: f64,
    pub spacing_m: f64,
    pub samples_x: usize,
    pub samples_y: usize,
    pub x0_m: f64,
    pub y0_m: f64,
    pub aperture: String,
    pub aperture_open_fraction: f64,
    /// Bounding box of the open samples (m): the `D` of the Fraunhofer estimate.
    pub aperture_width_x_m: f64,
    pub aperture_width_y_m: f64,
    pub mask_file: Option<String>,
}

pub(crate) fn wall_report(
    w: &WallSpec,
    ap: &Aperture,
    mask_file: Option<String>,
) -> Result<WallReport> {
    let t = ap.sample(&w.grid)?;
    let (dx, dy) = open_extent(&w.grid, t.view());
    let name = match ap {
        Aperture::Random { seed, .. } => format!("{} (seed {seed})", ap.name()),
        _ => ap.name(),
    };
    Ok(WallReport {
        half_side_m: w.half_side_m,
        spacing_m: w.spacing_m,
        samples_x: w.grid.x.len(),
        samples_y: w.grid.y.len(),
        x0_m: w.grid.x.coord(0),
        y0_m: w.grid.y.coord(0),
        aperture: name,
        aperture_open_fraction: open_fraction(t.view()),
        aperture_width_x_m: dx,
        aperture_width_y_m: dy,
        mask_file,
    })
}

/// An output grid in a JSON report.
#[derive(Debug, Serialize)]
pub(crate) struct GridReport {
    pub x0_m: f64,
    pub y0_m: f64,
    pub dx_m: f64,
    pub dy_m: f64,
    pub nx: usize,
    pub ny: usize,
}

impl From<&Grid2> for GridReport {
    fn from(g: &Grid2) -> Self {
        Self {
            x0_m: g.x.coord(0),
            y0_m: g.y.coord(0),
            dx_m: g.x.spacing(),
            dy_m: g.y.spacing(),
            nx: g.x.len(),
            ny: g.y.len(),
        }
    }
}

/// The illumination of `--illumination` / `--source`.
pub(crate) fn illumination(kind: IlluminationArg, source: &str) -> Result<Illumination> {
    let [x, y] = parse_tuple::<2>("--source", source, "the illumination point x,y in metres")?;
    Ok(match kind {
        IlluminationArg::Confocal => Illumination::confocal(),
        IlluminationArg::NonConfocal => Illumination::NonConfocal { x_m: x, y_m: y },
        IlluminationArg::Uniform => Illumination::Uniform,
    })
}

/// The built-in "NLOS" letters of `width_m` (height from [`LETTERS_ASPECT`]), on the axis.
pub(crate) fn letters(width_m: Option<f64>, wall: &WallSpec) -> Result<LetterTarget> {
    let w = match width_m {
        Some(w) => positive("letters width (m)", w).context("invalid --letters-width")?,
        None => LETTERS_WIDTH_FRACTION * 2.0 * wall.half_side_m,
    };
    Ok(LetterTarget::nlos(w, w * LETTERS_ASPECT))
}

// ---------------------------------------------------------------------------------------------
// nlos psf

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

    /// Print no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Bandwidth figures in a JSON report.
#[derive(Debug, Serialize)]
pub(crate) struct BandReport {
    /// Radius (cycles/m) of the disc about ν = 0 holding 95 % of the focused field's spectral
    /// energy: the "radial 95 %" figure.
    pub bandwidth_radius_cycles_per_m: Option<f64>,
    pub bandwidth_radius_definition: String,
    /// ν_x band on the ν_y = 0 line where the power is >= 10 % of that line's maximum.
    pub nu_x_band_low_cycles_per_m: Option<f64>,
    pub nu_x_band_high_cycles_per_m: Option<f64>,
    /// Half the width of that band: for an on-axis target comparable with NA/λ.
    pub nu_x_half_width_cycles_per_m: Option<f64>,
    pub nu_x_band_definition: String,
    /// `sin(atan(N / z)) / λ`: the largest |ν| an on-axis point's wavefront carries on the wall.
    pub na_over_lambda_cycles_per_m: Option<f64>,
}

pub(crate) fn band_report(b: &Bandwidth, half_side: f64, z: f64, lambda: f64) -> BandReport {
    BandReport {
        bandwidth_radius_cycles_per_m: finite(b.radial_radius_cycles_per_m),
        bandwidth_radius_definition: format!(
            "radial: radius of the disc about nu = 0 holding {:.0} % of the spectral energy of \
             the focused complex field",
            BAND_ENERGY_FRACTION * 100.0
        ),
        nu_x_band_low_cycles_per_m: finite(b.nu_x_band_cycles_per_m.0),
        nu_x_band_high_cycles_per_m: finite(b.nu_x_band_cycles_per_m.1),
        nu_x_half_width_cycles_per_m: finite(b.nu_x_half_width_cycles_per_m),
        nu_x_band_definition: format!(
            "on the nu_y = 0 line, the outermost nu_x where the power is >= {:.0} % of that \
             line's maximum",
            BAND_POWER_FRACTION * 100.0
        ),
        na_over_lambda_cycles_per_m: numerical_aperture_frequency(half_side, z, lambda)
            .ok()
            .and_then(finite),
    }
}

#[derive(Debug, Serialize)]
struct PsfReport {
    command: &'static str,
    version: &'static str,
    wavelength_m: f64,
    wall: WallReport,
    target_x_m: f64,
    target_y_m: f64,
    target_z_m: f64,
    window: GridReport,
    fwhm_x_m: Option<f64>,
    fwhm_y_m: Option<f64>,
    peak_x_m: f64,
    peak_y_m: f64,
    /// Peak of |field|^2; the field Δ² Σ T h h* is dimensionless (h = e^{jkr}/r in 1/m).
    peak_intensity: f64,
    #[serde(flatten)]
    fraunhofer: Fraunhofer,
    #[serde(flatten)]
    band: BandReport,
    /// The PSF, spectrum and reporting (no file I/O), s.
    wall_time_s: f64,
    files: Vec<String>,
}

#[derive(Debug, Serialize)]
struct MapEntry {
    x_m: f64,
    y_m: f64,
    z_m: f64,
    fwhm_x_m: Option<f64>,
    fwhm_y_m: Option<f64>,
    peak_x_m: f64,
    peak_y_m: f64,
    #[serde(flatten)]
    fraunhofer: Fraunhofer,
}

#[derive(Debug, Serialize)]
struct MapReport {
    command: &'static str,
    version: &'static str,
    mode: &'static str,
    wavelength_m: f64,
    wall: WallReport,
    window: GridReport,
    xs_m: Vec<f64>,
    ys_m: Vec<f64>,
    depths_m: Vec<f64>,
    /// Entries in the order depth, then y, then x (x fastest).
    entries: Vec<MapEntry>,
    wall_time_s: f64,
    files: Vec<String>,
}

fn psf_outputs(args: &PsfArgs) -> Result<Vec<String>> {
    let mut files = Vec::new();
    for (flag, p) in [
        ("--json", &args.json),
        ("--png", &args.png),
        ("--spectrum-png", &args.spectrum_png),
        ("--exr", &args.exr),
    ] {
        if let Some(p) = p {
            check_output(flag, p)?;
            if flag != "--json" {
                files.push(p.display().to_string());
            }
        }
    }
    Ok(files)
}

/// Runs `nlos psf`.
pub fn run_psf(args: &PsfArgs) -> Result<()> {
    let wall = WallSpec::from_args(&args.wall)?;
    let ap = ApertureSpec::from_args(&args.aperture, &wall)?;
    let files = psf_outputs(args)?;
    if args.map {
        return run_psf_map(args, &wall, &ap, files);
    }
    let text = args.target.as_deref().context("--target is required")?;
    let target = parse_target(text)?;
    let window = match args.window_n {
        None => wall.grid,
        Some(n) => {
            if !(1..=MAX_WALL_SAMPLES).contains(&n) {
                return Err(invalid("output window samples", n, "1..=4001"))
                    .context("invalid --window-n");
            }
            let d = wall.spacing_m;
            Grid2::new(Grid1::new(n, d, target.x_m)?, Grid1::new(n, d, target.y_m)?)
        }
    };
    check_in_window("--target", "x_t", target.x_m, &window.x)?;
    check_in_window("--target", "y_t", target.y_m, &window.y)?;

    let start = Instant::now();
    let setup = PsfSetup {
        wall: Wall::new(wall.grid, ap.aperture.clone()),
        wavelength_m: wall.wavelength_m,
        window: Some(window),
    };
    let p = psf(&setup, target)?;
    let r = resolution(&p)?;
    let b = bandwidth(&p)?;
    let wall_rep = wall_report(&wall, &ap.aperture, ap.mask_file.clone())?;
    let d = (wall_rep.aperture_width_x_m, wall_rep.aperture_width_y_m);
    let report = PsfReport {
        command: "psf",
        version: env!("CARGO_PKG_VERSION"),
        wavelength_m: wall.wavelength_m,
        target_x_m: target.x_m,
        target_y_m: target.y_m,
        target_z_m: target.z_m,
        window: GridReport::from(&window),
        fwhm_x_m: r.fwhm_x_m.and_then(finite),
        fwhm_y_m: r.fwhm_y_m.and_then(finite),
        peak_x_m: r.peak.x_m,
        peak_y_m: r.peak.y_m,
        peak_intensity: r.peak.value,
        fraunhofer: fraunhofer(wall.wavelength_m, target.z_m, d, (r.fwhm_x_m, r.fwhm_y_m)),
        band: band_report(&b, wall.half_side_m, target.z_m, wall.wavelength_m),
        wall: wall_rep,
        wall_time_s: start.elapsed().as_secs_f64(),
        files,
    };

    let sub = format!(
        "target ({}, {}, {}) m, lambda = {} m",
        target.x_m, target.y_m, target.z_m, wall.wavelength_m
    );
    if let Some(path) = &args.png {
        figures::plane_map(
            path,
            normalised(&p.intensity).view(),
            &window,
            &format!("PSF, paper Eq. 16 ({sub})"),
            "PSF (normalised, log)",
            MapStyle::IntensityLog(PSF_PNG_DECADES),
        )?;
    }
    if let Some(path) = &args.spectrum_png {
        spectrum_png(
            path,
            &b,
            wall.wavelength_m,
            &format!("Spectrum of the focused field ({sub})"),
        )?;
    }
    if let Some(path) = &args.exr {
        write_exr(
            path,
            &[
                ("psf".into(), p.intensity.clone()),
                ("field_re".into(), p.field.mapv(|c| c.re)),
                ("field_im".into(), p.field.mapv(|c| c.im)),
            ],
        )?;
    }
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let f = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{:.4}", v * 100.0));
        term::out(&format!(
            "psf {sub}: FWHM x {} cm, y {} cm (Fraunhofer 0.886 lambda z/D {:.4} cm, ratio x {}); \
             peak ({:.4}, {:.4}) m; bandwidth: radial 95 % {:.2} cycles/m, nu_x 10 % half \
             width {:.2} cycles/m; {:.3} s",
            f(report.fwhm_x_m),
            f(report.fwhm_y_m),
            report.fraunhofer.fraunhofer_fwhm_x_m * 100.0,
            report
                .fraunhofer
                .fwhm_x_over_fraunhofer
                .map_or("n/a".into(), |v| format!("{v:.4}")),
            report.peak_x_m,
            report.peak_y_m,
            b.radial_radius_cycles_per_m,
            b.nu_x_half_width_cycles_per_m,
            report.wall_time_s
        ));
    }
    Ok(())
}

fn run_psf_map(
    args: &PsfArgs,
    wall: &WallSpec,
    ap: &ApertureSpec,
    files: Vec<String>,
) -> Result<()> {
    if args.spectrum_png.is_some() {
        bail!("--spectrum-png applies to a single PSF, not to --map");
    }
    let list = |flag: &str, v: &Option<String>| -> Result<Vec<f64>> {
        parse_list(flag, v.as_deref().unwrap_or_default())
    };
    let xs = list("--xs", &args.xs)?;
    let ys = list("--ys", &args.ys)?;
    let depths = list("--depths", &args.depths)?;
    for &x in &xs {
        check_in_window("--xs", "x_t", x, &wall.grid.x)?;
    }
    for &y in &ys {
        check_in_window("--ys", "y_t", y, &wall.grid.y)?;
    }
    for &z in &depths {
        positive("resolution map depth z (m)", z).context("invalid --depths")?;
    }
    let start = Instant::now();
    let setup = PsfSetup {
        wall: Wall::new(wall.grid, ap.aperture.clone()),
        wavelength_m: wall.wavelength_m,
        window: None,
    };
    let spec = ResolutionMapSpec {
        xs_m: xs.clone(),
        ys_m: ys.clone(),
        depths_m: depths.clone(),
    };
    let map = resolution_map(&setup, &spec)?;
    let d = map.aperture_width_m;
    let entries: Vec<MapEntry> = map
        .samples
        .iter()
        .map(|s| MapEntry {
            x_m: s.target.x_m,
            y_m: s.target.y_m,
            z_m: s.target.z_m,
            fwhm_x_m: s.resolution.fwhm_x_m.and_then(finite),
            fwhm_y_m: s.resolution.fwhm_y_m.and_then(finite),
            peak_x_m: s.resolution.peak.x_m,
            peak_y_m: s.resolution.peak.y_m,
            fraunhofer: fraunhofer(
                wall.wavelength_m,
                s.target.z_m,
                d,
                (s.resolution.fwhm_x_m, s.resolution.fwhm_y_m),
            ),
        })
        .collect();
    let report = MapReport {
        command: "psf",
        version: env!("CARGO_PKG_VERSION"),
        mode: "map",
        wavelength_m: wall.wavelength_m,
        wall: wall_report(wall, &ap.aperture, ap.mask_file.clone())?,
        window: GridReport::from(&wall.grid),
        xs_m: xs.clone(),
        ys_m: ys.clone(),
        depths_m: depths.clone(),
        entries,
        wall_time_s: start.elapsed().as_secs_f64(),
        files,
    };
    let (nx, ny) = (xs.len(), ys.len());
    if let Some(path) = &args.png {
        // The row of targets nearest y = 0, one curve per depth.
        let iy = (0..ny)
            .min_by(|&a, &b| ys[a].abs().total_cmp(&ys[b].abs()))
            .unwrap_or(0);
        let curves: Vec<(String, Vec<f64>)> = depths
            .iter()
            .enumerate()
            .map(|(k, z)| {
                let v = (0..nx)
                    .map(|ix| {
                        map.get(k, iy, ix)
                            .and_then(|s| s.ratio_x())
                            .unwrap_or(f64::NAN)
                    })
                    .collect();
                (format!("z = {z} m"), v)
            })
            .collect();
        let series: Vec<(&str, &[f64], &[f64])> = curves
            .iter()
            .map(|(n, v)| (n.as_str(), xs.as_slice(), v.as_slice()))
            .collect();
        figures::line_plot(
            path,
            &format!(
                "Lateral resolution FWHM_x / (0.886 lambda z / D) at y_t = {} m",
                ys[iy]
            ),
            "target x_t (m)",
            "FWHM_x / Fraunhofer estimate",
            &series,
        )?;
    }
    if let Some(path) = &args.exr {
        let mut layers = Vec::new();
        for (k, z) in depths.iter().enumerate() {
            for (axis, pick) in [("x", 0), ("y", 1)] {
                let a = Array2::from_shape_fn((ny, nx), |(iy, ix)| {
                    map.get(k, iy, ix)
                        .and_then(|s| {
                            if pick == 0 {
                                s.resolution.fwhm_x_m
                            } else {
                                s.resolution.fwhm_y_m
                            }
                        })
                        .unwrap_or(f64::NAN)
                });
                layers.push((format!("fwhm_{axis} z={z:.3}m"), a));
            }
        }
        write_exr(path, &layers)?;
    }
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let ratios: Vec<f64> = map.samples.iter().filter_map(|s| s.ratio_x()).collect();
        let (lo, hi) = ratios
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        term::out(&format!(
            "psf --map: {} x {} x {} targets, FWHM_x / Fraunhofer in [{lo:.3}, {hi:.3}]; {:.3} s",
            nx,
            ny,
            depths.len(),
            report.wall_time_s
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// nlos fresnel-error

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

/// One illumination's Fresnel focusing error in a JSON report.
#[derive(Debug, Serialize)]
pub(crate) struct FocusReport {
    pub illumination: &'static str,
    pub source_x_m: Option<f64>,
    pub source_y_m: Option<f64>,
    /// |u(x_t, y_t)| of paper Eq. 18 (RSD), in the units of h = e^{jkr}/r (1/m for
    /// non-confocal, dimensionless Δ² Σ T h for confocal).
    pub illumination_abs_at_target: f64,
    pub illumination_phase_at_target_rad: f64,
    pub error_peak_abs: f64,
    pub rsd_peak_abs: f64,
    pub error_peak_x_m: f64,
    pub error_peak_y_m: f64,
    pub rsd_peak_x_m: f64,
    pub rsd_peak_y_m: f64,
    pub peak_shift_x_m: f64,
    pub peak_shift_y_m: f64,
    pub peak_shift_m: f64,
    /// `1 − max|E|² / max|E_RSD|²`.
    pub peak_loss: f64,
    /// `‖E − E_RSD‖ / ‖E_RSD‖`.
    pub rel_l2_vs_rsd: f64,
}

pub(crate) fn focus_report(
    fe: &nlos_core::analysis::focus_error::FocusError,
    ill: &Illumination,
) -> FocusReport {
    let (sx, sy) = match ill {
        Illumination::NonConfocal { x_m, y_m } => (Some(*x_m), Some(*y_m)),
        _ => (None, None),
    };
    FocusReport {
        illumination: ill.name(),
        source_x_m: sx,
        source_y_m: sy,
        illumination_abs_at_target: fe.illumination_at_target.norm(),
        illumination_phase_at_target_rad: fe.illumination_at_target.arg(),
        error_peak_abs: fe.error_peak.value.sqrt(),
        rsd_peak_abs: fe.rsd_peak.value.sqrt(),
        error_peak_x_m: fe.error_peak.x_m,
        error_peak_y_m: fe.error_peak.y_m,
        rsd_peak_x_m: fe.rsd_peak.x_m,
        rsd_peak_y_m: fe.rsd_peak.y_m,
        peak_shift_x_m: fe.peak_shift_m.0,
        peak_shift_y_m: fe.peak_shift_m.1,
        peak_shift_m: fe.peak_shift_m.0.hypot(fe.peak_shift_m.1),
        peak_loss: fe.peak_loss,
        rel_l2_vs_rsd: fe.rel_l2_vs_rsd,
    }
}

/// The note on what differs between the illuminations, for the JSON reports.
pub(crate) const FOCUS_NOTE: &str = "u(x_t, y_t) enters E and the RSD reference as the same \
    complex factor (paper Eq. 20), so peak shift, peak loss and rel_l2_vs_rsd are the same for \
    confocal and non-confocal illumination; only |E| scales with |u|. The confocal vs \
    non-confocal difference of the captured field (paper Fig. 4) is in `nlos paper fig4`.";

#[derive(Debug, Serialize)]
struct FresnelReport {
    command: &'static str,
    version: &'static str,
    wavelength_m: f64,
    wall: WallReport,
    target_x_m: f64,
    target_y_m: f64,
    target_z_m: f64,
    focus_depth_m: f64,
    window: GridReport,
    /// The Fresnel kernel α(z) e^{jkρ²/(2z)}, α = e^{jkz}/z (see `nlos_core::analysis::illumination`).
    fresnel_kernel: &'static str,
    confocal: FocusReport,
    non_confocal: FocusReport,
    drawn_illumination: &'static str,
    note: &'static str,
    wall_time_s: f64,
    files: Vec<String>,
}

/// Runs `nlos fresnel-error`.
pub fn run_fresnel_error(args: &FresnelErrorArgs) -> Result<()> {
    let wall = WallSpec::from_args(&args.wall)?;
    let ap = ApertureSpec::from_args(&args.aperture, &wall)?;
    let target = parse_target(&args.target)?;
    if args.illumination == IlluminationArg::Uniform {
        bail!("invalid --illumination: fresnel-error compares confocal and non-confocal");
    }
    let zf = match args.focus_depth {
        Some(z) => positive("focus depth z (m)", z).context("invalid --focus-depth")?,
        None => target.z_m,
    };
    let [sx, sy] = parse_tuple::<2>(
        "--source",
        &args.source,
        "the illumination point x,y in metres",
    )?;
    let window = match args.window_n {
        None => wall.grid,
        Some(n) => {
            if !(1..=MAX_WALL_SAMPLES).contains(&n) {
                return Err(invalid("output window samples", n, "1..=4001"))
                    .context("invalid --window-n");
            }
            let d = wall.spacing_m;
            Grid2::new(Grid1::new(n, d, target.x_m)?, Grid1::new(n, d, target.y_m)?)
        }
    };
    check_in_window("--target", "x_t", target.x_m, &window.x)?;
    check_in_window("--target", "y_t", target.y_m, &window.y)?;
    let mut files = Vec::new();
    for (flag, p) in [
        ("--json", &args.json),
        ("--png", &args.png),
        ("--exr", &args.exr),
    ] {
        if let Some(p) = p {
            check_output(flag, p)?;
            if flag != "--json" {
                files.push(p.display().to_string());
            }
        }
    }

    let start = Instant::now();
    let setup = PsfSetup {
        wall: Wall::new(wall.grid, ap.aperture.clone()),
        wavelength_m: wall.wavelength_m,
        window: Some(window),
    };
    let con = Illumination::confocal();
    let ncon = Illumination::NonConfocal { x_m: sx, y_m: sy };
    let run = |ill: &Illumination| {
        focus_error(
            &setup,
            &FocusErrorCase {
                target,
                focus_depth_m: Some(zf),
                illumination: ill.clone(),
            },
        )
    };
    let fe_con = run(&con)?;
    let fe_ncon = run(&ncon)?;
    let report = FresnelReport {
        command: "fresnel-error",
        version: env!("CARGO_PKG_VERSION"),
        wavelength_m: wall.wavelength_m,
        wall: wall_report(&wall, &ap.aperture, ap.mask_file.clone())?,
        target_x_m: target.x_m,
        target_y_m: target.y_m,
        target_z_m: target.z_m,
        focus_depth_m: zf,
        window: GridReport::from(&window),
        fresnel_kernel: "alpha(z) exp(j k rho^2 / (2 z)), alpha(z) = exp(j k z) / z",
        confocal: focus_report(&fe_con, &con),
        non_confocal: focus_report(&fe_ncon, &ncon),
        drawn_illumination: match args.illumination {
            IlluminationArg::NonConfocal => "non-confocal",
            _ => "confocal",
        },
        note: FOCUS_NOTE,
        wall_time_s: start.elapsed().as_secs_f64(),
        files,
    };
    let drawn = if args.illumination == IlluminationArg::NonConfocal {
        &fe_ncon
    } else {
        &fe_con
    };
    let abs_e = drawn.error_field.mapv(Complex64::norm);
    if let Some(path) = &args.png {
        figures::plane_map(
            path,
            abs_e.view(),
            &window,
            &format!(
                "Fresnel focusing error |E|, paper Eq. 20 ({}; target ({}, {}, {}) m, focus z = \
                 {zf} m)",
                report.drawn_illumination, target.x_m, target.y_m, target.z_m
            ),
            "|E| (units of u * h * h)",
            MapStyle::Intensity,
        )?;
    }
    if let Some(path) = &args.exr {
        write_exr(
            path,
            &[
                ("abs_E".into(), abs_e.clone()),
                ("abs_rsd".into(), drawn.rsd_field.mapv(Complex64::norm)),
            ],
        )?;
    }
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let c = &report.confocal;
        let n = &report.non_confocal;
        term::out(&format!(
            "fresnel-error target ({}, {}, {}) m, focus {zf} m: peak shift {:.3e} m, peak loss \
             {:.4}, rel L2 vs RSD {:.4} (both illuminations); |E| peak confocal {:.4e}, \
             non-confocal {:.4e}; {:.3} s",
            target.x_m,
            target.y_m,
            target.z_m,
            c.peak_shift_m,
            c.peak_loss,
            c.rel_l2_vs_rsd,
            c.error_peak_abs,
            n.error_peak_abs,
            report.wall_time_s
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// nlos sampling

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

    /// Illumination u of paper Eq. 21.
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

/// One depth of the sampling criterion in a JSON report.
#[derive(Debug, Serialize)]
pub(crate) struct SamplingEntry {
    pub depth_m: f64,
    pub nu_max_cycles_per_m: f64,
    pub recommended_spacing_m: f64,
    pub samples_recommended: u64,
    pub samples_half_wavelength: u64,
    /// `1 − samples_recommended / samples_half_wavelength` (negative: more than λ/2 asks).
    pub samples_saved_fraction: f64,
}

/// Runs the sampling study on `wall` (validated: spacing ≤ λ/4) and returns the entries.
pub(crate) fn sampling_entries(
    wall: &WallSpec,
    depths: &[f64],
    epsilon: f64,
    ill: &Illumination,
    target: &LetterTarget,
) -> Result<Vec<SamplingEntry>> {
    let albedo = target.albedo(&wall.grid)?;
    let study = SamplingStudy {
        wall: Wall::full_square(wall.samples(), wall.spacing_m)?,
        wavelength_m: wall.wavelength_m,
        depths_m: depths.to_vec(),
        albedo,
        illumination: ill.clone(),
        energy_epsilon: epsilon,
    };
    Ok(sampling_criterion(&study)?
        .into_iter()
        .map(|p| SamplingEntry {
            depth_m: p.depth_m,
            nu_max_cycles_per_m: p.nu_max_cycles_per_m,
            recommended_spacing_m: p.recommended_spacing_m,
            samples_recommended: p.samples_recommended,
            samples_half_wavelength: p.samples_half_wavelength,
            samples_saved_fraction: p.saved_fraction,
        })
        .collect())
}

/// Checks the simulation grid of the sampling study: `Δ ≤ λ/4` carries the whole propagating
/// band `|ν| ≤ 1/λ` below Nyquist, so ν_max is not capped by the grid.
pub(crate) fn check_sampling_grid(wall: &WallSpec) -> Result<()> {
    if wall.spacing_m > 0.25 * wall.wavelength_m * (1.0 + 1e-9) {
        return Err(invalid(
            "simulation spacing Δ (m)",
            wall.spacing_m,
            "<= λ/4, so that the grid carries the whole propagating band |nu| <= 1/λ",
        ))
        .with_context(|| format!("invalid --spacing (wavelength {} m)", wall.wavelength_m));
    }
    Ok(())
}

#[derive(Debug, Serialize)]
struct SamplingReport {
    command: &'static str,
    version: &'static str,
    wavelength_m: f64,
    half_wavelength_spacing_m: f64,
    simulation_spacing_m: f64,
    wall_half_side_m: f64,
    wall_samples_per_side: usize,
    energy_epsilon: f64,
    illumination: &'static str,
    target: String,
    target_width_m: f64,
    target_height_m: f64,
    definition: &'static str,
    depths: Vec<SamplingEntry>,
    wall_time_s: f64,
}

/// What ν_max is, for the JSON reports.
pub(crate) const SAMPLING_DEFINITION: &str = "nu_max = radius of the disc about nu = 0 holding \
    (1 - epsilon) of the 2D spectral energy of the captured field p_o = T ((u f) * h_Z) (paper \
    Eq. 21); recommended spacing 1/(2 nu_max); samples are the cells of the wall's extent";

/// Runs `nlos sampling`.
pub fn run_sampling(args: &SamplingArgs) -> Result<()> {
    let wall = WallSpec::from_args(&args.wall)?;
    check_sampling_grid(&wall)?;
    let depths = parse_list("--depths", &args.depths)?;
    for &z in &depths {
        positive("sampling depth Z (m)", z).context("invalid --depths")?;
    }
    let eps = args.epsilon;
    if !(eps.is_finite() && eps > 0.0 && eps < 1.0) {
        return Err(invalid("spectral energy fraction ε", eps, "in (0, 1)"))
            .context("invalid --epsilon");
    }
    let ill = illumination(args.illumination, &args.source)?;
    let target = letters(args.letters_width, &wall)?;
    for (flag, p) in [("--json", &args.json), ("--png", &args.png)] {
        if let Some(p) = p {
            check_output(flag, p)?;
        }
    }
    let start = Instant::now();
    let entries = sampling_entries(&wall, &depths, eps, &ill, &target)?;
    let report = SamplingReport {
        command: "sampling",
        version: env!("CARGO_PKG_VERSION"),
        wavelength_m: wall.wavelength_m,
        half_wavelength_spacing_m: 0.5 * wall.wavelength_m,
        simulation_spacing_m: wall.spacing_m,
        wall_half_side_m: wall.half_side_m,
        wall_samples_per_side: wall.samples(),
        energy_epsilon: eps,
        illumination: ill.name(),
        target: target.text.clone(),
        target_width_m: target.width_m,
        target_height_m: target.height_m,
        definition: SAMPLING_DEFINITION,
        depths: entries,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    if let Some(path) = &args.png {
        sampling_plot(path, &report.depths, wall.wavelength_m, eps, ill.name())?;
    }
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let parts: Vec<String> = report
            .depths
            .iter()
            .map(|e| {
                format!(
                    "Z {} m: nu_max {:.2} cycles/m, spacing {:.4} m, saved {:.1} %",
                    e.depth_m,
                    e.nu_max_cycles_per_m,
                    e.recommended_spacing_m,
                    e.samples_saved_fraction * 100.0
                )
            })
            .collect();
        term::out(&format!(
            "sampling (epsilon {eps}, {}): {}; {:.3} s",
            ill.name(),
            parts.join("; "),
            report.wall_time_s
        ));
    }
    Ok(())
}

/// The recommended spacing against depth, with the λ/2 rule.
pub(crate) fn sampling_plot(
    path: &Path,
    entries: &[SamplingEntry],
    lambda: f64,
    eps: f64,
    ill: &str,
) -> Result<()> {
    let z: Vec<f64> = entries.iter().map(|e| e.depth_m).collect();
    let rec: Vec<f64> = entries.iter().map(|e| e.recommended_spacing_m).collect();
    let half = vec![0.5 * lambda; z.len()];
    figures::line_plot(
        path,
        &format!("Sampling criterion, paper Eq. 21 (epsilon = {eps}, {ill})"),
        "target depth Z (m)",
        "wall spacing (m)",
        &[
            ("recommended 1/(2 nu_max)", &z, &rec),
            ("lambda/2 rule", &z, &half),
        ],
    )
}

// ---------------------------------------------------------------------------------------------
// nlos aperture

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

    /// Illumination u of the target.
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

/// One aperture's reconstruction.
#[derive(Debug)]
pub(crate) struct CodingRun {
    pub name: String,
    pub transmission: Array2<f64>,
    pub captured: Array2<Complex64>,
    pub reconstruction: Array2<Complex64>,
    pub open_fraction: f64,
    pub correlation: f64,
    pub nrmse: f64,
}

/// Reconstructs the letters target through each aperture (paper section 4.1, Fig. 6):
/// `p_o = T ((u f) ⊛ h_z)`, `p_r = p_o ⊛ h*_z`, quality of `|p_r|` against the albedo.
pub(crate) fn coding_runs(
    grid: &Grid2,
    apertures: &[Aperture],
    lambda: f64,
    z: f64,
    ill: &Illumination,
    albedo: ArrayView2<f64>,
) -> Result<Vec<CodingRun>> {
    apertures
        .iter()
        .map(|a| {
            let model =
                ForwardModel::new(&TargetScene::rsd(Wall::new(*grid, a.clone()), lambda, z))?;
            let cap = model.simulate(ill, albedo)?;
            let p_r = model.reconstruct(cap.captured.view())?;
            let (correlation, nrmse) = image_quality(p_r.mapv(|v| v.norm()).view(), albedo)?;
            Ok(CodingRun {
                name: a.name(),
                open_fraction: open_fraction(model.transmission().view()),
                transmission: model.transmission().clone(),
                captured: cap.captured,
                reconstruction: p_r,
                correlation,
                nrmse,
            })
        })
        .collect()
}

/// One aperture in a JSON report.
#[derive(Debug, Serialize)]
pub(crate) struct CodingEntry {
    pub aperture: String,
    pub open_fraction: f64,
    /// Pearson correlation of |p_r| with the albedo (1 = perfect, up to scale).
    pub correlation: f64,
    /// `‖s |p_r| − f‖ / ‖f‖` after the least-squares scale s (0 = perfect).
    pub nrmse: f64,
    pub files: Vec<String>,
}

/// Writes the three panels of one aperture (T, Re p_o, |p_r|) into `dir` as `{prefix}_<name>_*`.
pub(crate) fn coding_pngs(
    dir: &Path,
    prefix: &str,
    r: &CodingRun,
    grid: &Grid2,
    sub: &str,
) -> Result<Vec<String>> {
    let stem = format!("{prefix}_{}", r.name);
    let names = [
        format!("{stem}_T.png"),
        format!("{stem}_input.png"),
        format!("{stem}_result.png"),
    ];
    figures::plane_map(
        &dir.join(&names[0]),
        r.transmission.view(),
        grid,
        &format!(
            "Aperture T(x, y): {} (open {:.1} %)",
            r.name,
            r.open_fraction * 100.0
        ),
        "T",
        MapStyle::Intensity,
    )?;
    let re = r.captured.mapv(|c| c.re);
    let m = re.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    figures::plane_map(
        &dir.join(&names[1]),
        (if m > 0.0 { re / m } else { re }).view(),
        grid,
        &format!(
            "Captured phasor field Re p_o on the wall: {} ({sub})",
            r.name
        ),
        "Re p_o (normalised)",
        MapStyle::Signed,
    )?;
    figures::plane_map(
        &dir.join(&names[2]),
        normalised(&r.reconstruction.mapv(|c| c.norm())).view(),
        grid,
        &format!(
            "Reconstruction |p_r|: {} (corr {:.3}, nrmse {:.3})",
            r.name, r.correlation, r.nrmse
        ),
        "|p_r| (normalised)",
        MapStyle::Intensity,
    )?;
    Ok(names.to_vec())
}

/// Parses `--types`.
fn parse_types(text: &str, seed: u64, mask: Option<&Aperture>, n: f64) -> Result<Vec<Aperture>> {
    let mut out = Vec::new();
    for item in text.split(',').map(str::trim) {
        let ap = match item {
            "square" => Aperture::Square { half_side_m: n },
            "half" => Aperture::HalfBlockedSquare { half_side_m: n },
            "circle" => Aperture::Circle { radius_m: n },
            "mask" => mask
                .cloned()
                .context("invalid --types: the `mask` type needs --mask FILE.png")?,
            r if r.starts_with("random-") => {
                let p: f64 = r["random-".len()..]
                    .parse()
                    .ok()
                    .filter(|p: &f64| p.is_finite())
                    .with_context(|| {
                        format!("invalid --types: {r:?} needs a discard fraction, e.g. random-0.8")
                    })?;
                Aperture::Random {
                    discard_fraction: p,
                    seed,
                }
            }
            other => bail!(
                "invalid --types: unknown aperture {other:?}; valid: square, half, circle, \
                 random-P (P in [0, 1)), mask"
            ),
        };
        out.push(ap);
    }
    Ok(out)
}

#[derive(Debug, Serialize)]
struct ApertureReport {
    command: &'static str,
    version: &'static str,
    wavelength_m: f64,
    depth_m: f64,
    wall_half_side_m: f64,
    wall_spacing_m: f64,
    wall_samples_per_side: usize,
    illumination: &'static str,
    target: String,
    target_width_m: f64,
    target_height_m: f64,
    target_png: Option<String>,
    apertures: Vec<CodingEntry>,
    wall_time_s: f64,
}

/// Runs `nlos aperture`.
pub fn run_aperture(args: &ApertureArgs) -> Result<()> {
    let wall = WallSpec::from_args(&args.wall)?;
    let z = positive("target depth z (m)", args.depth).context("invalid --depth")?;
    let mask = match &args.mask {
        Some(p) => Some(Aperture::Mask {
            values: load_mask(p, &wall.grid)?,
            threshold: threshold(args.threshold)?,
        }),
        None => None,
    };
    let apertures = parse_types(&args.types, args.seed, mask.as_ref(), wall.half_side_m)?;
    for a in &apertures {
        a.sample(&wall.grid)
            .with_context(|| format!("invalid --types ({})", a.name()))?;
    }
    let ill = illumination(args.illumination, &args.source)?;
    let target = letters(args.letters_width, &wall)?;
    if let Some(d) = &args.png_dir
        && !d.is_dir()
    {
        bail!(
            "invalid --png-dir {}: not an existing directory",
            d.display()
        );
    }
    for (flag, p) in [("--json", &args.json), ("--exr", &args.exr)] {
        if let Some(p) = p {
            check_output(flag, p)?;
        }
    }
    let start = Instant::now();
    let albedo = target.albedo(&wall.grid)?;
    let runs = coding_runs(
        &wall.grid,
        &apertures,
        wall.wavelength_m,
        z,
        &ill,
        albedo.view(),
    )?;
    let wall_time_s = start.elapsed().as_secs_f64();
    let sub = format!(
        "lambda_c = {} m, z = {z} m, {}",
        wall.wavelength_m,
        ill.name()
    );
    let mut entries = Vec::new();
    let mut target_png = None;
    if let Some(dir) = &args.png_dir {
        figures::plane_map(
            &dir.join("target.png"),
            albedo.view(),
            &wall.grid,
            &format!("Letters target albedo f at z = {z} m"),
            "albedo",
            MapStyle::Intensity,
        )?;
        target_png = Some("target.png".to_string());
    }
    for r in &runs {
        let files = match &args.png_dir {
            Some(dir) => coding_pngs(dir, "aperture", r, &wall.grid, &sub)?,
            None => Vec::new(),
        };
        entries.push(CodingEntry {
            aperture: r.name.clone(),
            open_fraction: r.open_fraction,
            correlation: r.correlation,
            nrmse: r.nrmse,
            files,
        });
    }
    if let Some(path) = &args.exr {
        let layers: Vec<(String, Array2<f64>)> = runs
            .iter()
            .map(|r| {
                (
                    format!("|p_r| {}", r.name),
                    r.reconstruction.mapv(|c| c.norm()),
                )
            })
            .collect();
        write_exr(path, &layers)?;
    }
    let report = ApertureReport {
        command: "aperture",
        version: env!("CARGO_PKG_VERSION"),
        wavelength_m: wall.wavelength_m,
        depth_m: z,
        wall_half_side_m: wall.half_side_m,
        wall_spacing_m: wall.spacing_m,
        wall_samples_per_side: wall.samples(),
        illumination: ill.name(),
        target: target.text.clone(),
        target_width_m: target.width_m,
        target_height_m: target.height_m,
        target_png,
        apertures: entries,
        wall_time_s,
    };
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let parts: Vec<String> = report
            .apertures
            .iter()
            .map(|e| {
                format!(
                    "{} (open {:.2}) corr {:.3} nrmse {:.3}",
                    e.aperture, e.open_fraction, e.correlation, e.nrmse
                )
            })
            .collect();
        term::out(&format!(
            "aperture ({sub}): {}; {:.3} s",
            parts.join("; "),
            wall_time_s
        ));
    }
    Ok(())
}
