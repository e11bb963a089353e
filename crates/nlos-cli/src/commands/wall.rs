//! The relay wall, its aperture and illumination as the analysis commands (`psf`,
//! `fresnel-error`, `sampling`, `aperture`) and `paper` set them up, and the pieces of their
//! reports and figures they share.
//!
//! The wall is the square `[−N, N]²` sampled every `Δ` (`⌊2N/Δ⌋ + 1` samples per side, centred on
//! the origin); the aperture T(x, y) (paper Eq. 15 and section 4.1) is placed on it.
//!
//! The numbers are `nlos-core`'s (`analysis::psf::{fraunhofer, BandFigures}`,
//! `FocusError::summary`, `SamplingStudy::for_target`, `aperture_coding_surface`); this module
//! validates the flags and maps those results into the JSON reports and figures.

use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::report::finite;
use image::{DynamicImage, ImageDecoder, ImageError, ImageFormat, ImageReader, Limits};
use ndarray::{Array2, ArrayView2, Axis};
use nlos_core::analysis::aperture::{
    Aperture, CodingResult, aperture_coding_surface, open_extent, open_fraction,
};
use nlos_core::analysis::focus_error::{FocusError, FocusSummary};
use nlos_core::analysis::illumination::Illumination;
use nlos_core::analysis::paper;
use nlos_core::analysis::psf::{
    BAND_ENERGY_FRACTION, BAND_POWER_FRACTION, BandFigures, Bandwidth, COVERED_POWER_FRACTION,
    CoveredBand, EffectiveNa, PointTarget,
};
use nlos_core::analysis::sampling::{SamplingPoint, SamplingStudy, sampling_criterion};
use nlos_core::analysis::targets::LetterTarget;
use nlos_core::{Grid1, Grid2, NlosError};
use serde::Serialize;

use crate::args::{ApertureArg, ApertureSelect, IlluminationArg, WallArgs};
use crate::figures::{self, MapStyle};

/// The paper's wall half side N (m): a 2 m × 2 m wall (also the `--half-side` default).
pub const PAPER_HALF_SIDE_M: f64 = paper::HALF_SIDE_M;

/// The paper's wall spacing Δ (m) (also the `--spacing` default).
pub const PAPER_SPACING_M: f64 = paper::SPACING_M;

/// The paper's central wavelength λ_c (m) (also the `--wavelength` default).
pub const PAPER_WAVELENGTH_M: f64 = paper::WAVELENGTH_M;

/// Largest number of wall samples per side (a 4001² wall already takes ~1 GiB of FFT buffers).
pub const MAX_WALL_SAMPLES: usize = 4001;

/// Decades below the maximum that the log-scaled PSF and spectrum PNGs show.
pub const PSF_PNG_DECADES: f64 = 4.0;

/// Decades of the spectrum PNGs.
pub const SPECTRUM_PNG_DECADES: f64 = 6.0;

/// The spectrum PNGs show `|ν| ≤ SPECTRUM_PNG_NU_FACTOR / λ` (the propagating band and a margin).
pub const SPECTRUM_PNG_NU_FACTOR: f64 = 1.25;

/// Default letter-box width of the built-in "NLOS" target, as a fraction of the wall side.
pub const LETTERS_WIDTH_FRACTION: f64 = paper::LETTERS_WIDTH_FRACTION;

/// Height / width of the "NLOS" box that keeps the 5×7 glyph cells square (23 columns, 7 rows).
pub const LETTERS_ASPECT: f64 = paper::LETTERS_ASPECT;

// ---------------------------------------------------------------------------------------------
// Shared flags.

pub(crate) fn invalid(
    name: &'static str,
    value: impl std::fmt::Display,
    range: &'static str,
) -> NlosError {
    NlosError::InvalidParameter {
        name,
        value: value.to_string(),
        range,
    }
}

pub(crate) fn positive(name: &'static str, v: f64) -> std::result::Result<f64, NlosError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(name, v, "finite and > 0"))
    }
}

/// Most values a comma-separated list flag takes.
pub(crate) const MAX_LIST: usize = 256;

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
pub(crate) fn parse_tuple<const N: usize>(flag: &str, text: &str, what: &str) -> Result<[f64; N]> {
    let v = parse_list(flag, text).with_context(|| format!("{flag} is {what}"))?;
    <[f64; N]>::try_from(v.as_slice()).map_err(|_| {
        anyhow::anyhow!(
            "invalid {flag} {text:?}: expected {what} ({N} comma-separated numbers), got {}",
            v.len()
        )
    })
}

/// The validated wall grid and wavelength of [`WallArgs`]: nlos-core's [`paper::PaperSetup`],
/// the wall the paper figures use.
pub(crate) type WallSpec = paper::PaperSetup;

/// Validates `--half-side` N, `--spacing` Δ and `--wavelength` λ (λ ≥ 2Δ, paper Eq. 14; at most
/// [`MAX_WALL_SAMPLES`] per side) with messages that name the flags, then builds the centred
/// wall grid ([`paper::PaperSetup::new`]).
pub(crate) fn wall_from_args(a: &WallArgs) -> Result<WallSpec> {
    let (half_side_m, spacing_m, wavelength_m) = (a.half_side, a.spacing, a.wavelength);
    let n_half = positive("wall half side N (m)", half_side_m).context("invalid --half-side")?;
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
    Ok(paper::PaperSetup::new(n_half, d, lambda)?)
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

pub(crate) fn threshold(t: f64) -> Result<f64> {
    if t.is_finite() && (0.0..=1.0).contains(&t) {
        Ok(t)
    } else {
        Err(invalid("mask luminance threshold", t, "in [0, 1]")).context("invalid --threshold")
    }
}

/// Luminance in [0, 1] of a PNG, as an array on `grid` (the image's top row at the largest y).
pub(crate) fn load_mask(path: &Path, grid: &Grid2) -> Result<Array2<f64>> {
    nlos_cli::io::atomic::note_input("the --mask image", path);
    let ctx = || format!("invalid --mask {}", path.display());
    // Not a FIFO or device: opening one would block or never end.
    nlos_cli::io::capture::regular_file_len(path)
        .context("cannot open the file")
        .with_context(ctx)?;
    let file = std::fs::File::open(path)
        .context("cannot open the file")
        .with_context(ctx)?;
    let (ny, nx) = grid.shape();
    let mut reader = ImageReader::with_format(std::io::BufReader::new(file), ImageFormat::Png);
    // The decoder allocates at most one wall-sized 16-bit RGBA image and its own row and chunk
    // buffers; anything a header claims beyond that is refused.
    let mut limits = Limits::default();
    limits.max_alloc = Some((nx as u64 * ny as u64).saturating_mul(8) + (1 << 20));
    reader.limits(limits);
    let decoder = reader
        .into_decoder()
        .context("not a readable PNG")
        .with_context(ctx)?;
    // The size check comes before the pixel buffer is allocated (a header may claim any size).
    let (w, h) = decoder.dimensions();
    if (w as usize, h as usize) != (nx, ny) {
        bail!(
            "invalid --mask {}: the image is {w}x{h} pixels, and the wall has {nx}x{ny} samples \
             (width x height; 2·--half-side/--spacing + 1 per side)",
            path.display()
        );
    }
    let image = DynamicImage::from_decoder(decoder)
        .map_err(|e| {
            let what = match e {
                ImageError::Limits(_) => "PNG too large",
                _ => "cannot decode the PNG",
            };
            anyhow::Error::new(e).context(what)
        })
        .with_context(ctx)?;
    let colour = image.color().has_color();
    // 8-bit samples become v·257, so the high byte is the 8-bit value again; of 16-bit samples
    // the high byte is kept (as PNG's 16-to-8-bit strip does).
    let rgb = image.into_rgb16();
    Ok(Array2::from_shape_fn((ny, nx), |(i, j)| {
        // Wall row i is at y_i ascending; image row 0 is the top (largest y).
        let [r, g, b] = rgb
            .get_pixel(j as u32, (ny - 1 - i) as u32)
            .0
            .map(|c| f64::from(c >> 8));
        let v = if colour {
            0.2126 * r + 0.7152 * g + 0.0722 * b
        } else {
            r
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

/// The output window of `--window-n` (the wall's grid without it), centred on the target,
/// which must lie inside it.
pub(crate) fn target_window(
    wall: &WallSpec,
    window_n: Option<usize>,
    target: &PointTarget,
) -> Result<Grid2> {
    let window = match window_n {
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
    Ok(window)
}

pub(crate) fn check_in_window(flag: &str, what: &str, v: f64, axis: &Grid1) -> Result<()> {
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
    nlos_cli::io::exr::write_exr_layers(path, w, h, &views)
        .with_context(|| format!("cannot write the EXR file {}", path.display()))
}

/// Writes a focused field's power spectrum (normalised, log) cropped to the propagating band.
pub(crate) fn spectrum_png(path: &Path, b: &Bandwidth, wavelength: f64, title: &str) -> Result<()> {
    let v = spectrum_view(b, wavelength);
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

/// The part of a spectrum the figures show: `|ν| ≤ SPECTRUM_PNG_NU_FACTOR / λ`, within Nyquist.
pub(crate) fn spectrum_view(
    b: &Bandwidth,
    wavelength: f64,
) -> nlos_core::analysis::psf::SpectrumCrop {
    // The spectrum's axes start at −Nyquist.
    let nyq = b.nu_x0_cycles_per_m.abs().min(b.nu_y0_cycles_per_m.abs());
    b.crop((SPECTRUM_PNG_NU_FACTOR / wavelength).min(nyq))
}

/// `a / max(a)` (unchanged if the maximum is not positive).
pub(crate) use nlos_core::analysis::psf::normalised_to_max as normalised;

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

impl From<nlos_core::analysis::psf::Fraunhofer> for Fraunhofer {
    fn from(f: nlos_core::analysis::psf::Fraunhofer) -> Self {
        Self {
            fraunhofer_fwhm_x_m: f.fwhm_x_m,
            fraunhofer_fwhm_y_m: f.fwhm_y_m,
            fwhm_x_over_fraunhofer: f.ratio_x,
            fwhm_y_over_fraunhofer: f.ratio_y,
            fraunhofer_applies: f.applies,
        }
    }
}

/// [`nlos_core::analysis::psf::fraunhofer`] in a report.
pub(crate) fn fraunhofer(
    lambda: f64,
    z: f64,
    d: (f64, f64),
    fwhm: (Option<f64>, Option<f64>),
) -> Fraunhofer {
    nlos_core::analysis::psf::fraunhofer(lambda, z, d, fwhm).into()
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

impl From<BandFigures> for BandReport {
    fn from(b: BandFigures) -> Self {
        Self {
            bandwidth_radius_cycles_per_m: b.radial_radius_cycles_per_m,
            bandwidth_radius_definition: format!(
                "radial: radius of the disc about nu = 0 holding {:.0} % of the spectral energy \
                 of the focused complex field",
                BAND_ENERGY_FRACTION * 100.0
            ),
            nu_x_band_low_cycles_per_m: b.nu_x_band_low_cycles_per_m,
            nu_x_band_high_cycles_per_m: b.nu_x_band_high_cycles_per_m,
            nu_x_half_width_cycles_per_m: b.nu_x_half_width_cycles_per_m,
            nu_x_band_definition: format!(
                "on the nu_y = 0 line, the outermost nu_x where the power is >= {:.0} % of that \
                 line's maximum",
                BAND_POWER_FRACTION * 100.0
            ),
            na_over_lambda_cycles_per_m: b.na_over_lambda_cycles_per_m,
        }
    }
}

/// The honest resolution measures of a PSF in a report (issue 14): the band its focused field
/// covers with the kernel's weight divided out, the target's effective numerical aperture, and
/// the FWHM against the diffraction limit `0.886 λ/(2 NA)`.
#[derive(Debug, Serialize)]
pub(crate) struct DiffractionReport {
    pub covered_nu_x_band_cycles_per_m: [Option<f64>; 2],
    pub covered_nu_x_half_width_cycles_per_m: Option<f64>,
    pub covered_nu_y_half_width_cycles_per_m: Option<f64>,
    pub covered_equivalent_radius_cycles_per_m: Option<f64>,
    pub covered_definition: String,
    pub effective_na_x: f64,
    pub effective_na_y: f64,
    pub effective_na_x_over_lambda_cycles_per_m: f64,
    /// `covered ν_x half width / (NA_x/λ)`: 1 where the measure tracks the visible aperture.
    pub covered_over_effective_na_lambda: Option<f64>,
    pub effective_na_definition: &'static str,
    pub diffraction_fwhm_x_m: f64,
    pub diffraction_fwhm_y_m: f64,
    pub fwhm_x_over_diffraction: Option<f64>,
    pub fwhm_y_over_diffraction: Option<f64>,
}

impl DiffractionReport {
    /// The report of `c` and `na` at wavelength `lambda` for a PSF of FWHMs `fwhm` (m).
    pub fn new(
        c: &CoveredBand,
        na: &EffectiveNa,
        lambda: f64,
        fwhm: (Option<f64>, Option<f64>),
    ) -> Self {
        let (dx, dy) = (na.fwhm_x_m(lambda), na.fwhm_y_m(lambda));
        let na_nu = na.na_x / lambda;
        Self {
            covered_nu_x_band_cycles_per_m: [
                finite(c.nu_x_band_cycles_per_m.0),
                finite(c.nu_x_band_cycles_per_m.1),
            ],
            covered_nu_x_half_width_cycles_per_m: finite(c.nu_x_half_width_cycles_per_m),
            covered_nu_y_half_width_cycles_per_m: finite(c.nu_y_half_width_cycles_per_m),
            covered_equivalent_radius_cycles_per_m: finite(c.equivalent_radius_cycles_per_m),
            covered_definition: format!(
                "the spectrum of the focused field times cos^4(theta) (the kernel's 1/q^2 weights \
                 divided out), where it is >= {:.0} % of its in-band median; half widths along \
                 the lines through its centroid, equivalent radius sqrt(area/pi)",
                COVERED_POWER_FRACTION * 100.0
            ),
            effective_na_x: na.na_x,
            effective_na_y: na.na_y,
            effective_na_x_over_lambda_cycles_per_m: na_nu,
            covered_over_effective_na_lambda: finite(c.nu_x_half_width_cycles_per_m / na_nu),
            effective_na_definition: "half the spread of the direction sines from the target to \
                                      the open aperture's two edges, per axis",
            diffraction_fwhm_x_m: dx,
            diffraction_fwhm_y_m: dy,
            fwhm_x_over_diffraction: fwhm.0.and_then(|f| finite(f / dx)),
            fwhm_y_over_diffraction: fwhm.1.and_then(|f| finite(f / dy)),
        }
    }
}

/// [`BandFigures`] of `b` in a report.
pub(crate) fn band_report(b: &Bandwidth, half_side: f64, z: f64, lambda: f64) -> BandReport {
    BandFigures::new(b, half_side, z, lambda).into()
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
    /// The predicted relative L2 error of E and of the RSD reference as computed (the two
    /// focusing propagations' predictions, summed): how far the figures above can be off.
    pub predicted_error: Option<f64>,
}

impl From<FocusSummary> for FocusReport {
    fn from(f: FocusSummary) -> Self {
        Self {
            illumination: f.illumination,
            source_x_m: f.source_m.map(|s| s.0),
            source_y_m: f.source_m.map(|s| s.1),
            illumination_abs_at_target: f.illumination_abs_at_target,
            illumination_phase_at_target_rad: f.illumination_phase_at_target_rad,
            error_peak_abs: f.error_peak_abs,
            rsd_peak_abs: f.rsd_peak_abs,
            error_peak_x_m: f.error_peak_m.0,
            error_peak_y_m: f.error_peak_m.1,
            rsd_peak_x_m: f.rsd_peak_m.0,
            rsd_peak_y_m: f.rsd_peak_m.1,
            peak_shift_x_m: f.peak_shift_m.0,
            peak_shift_y_m: f.peak_shift_m.1,
            peak_shift_m: f.peak_shift_abs_m,
            peak_loss: f.peak_loss,
            rel_l2_vs_rsd: f.rel_l2_vs_rsd,
            predicted_error: f.predicted_error.and_then(crate::report::finite),
        }
    }
}

/// [`FocusError::summary`] in a report.
pub(crate) fn focus_report(fe: &FocusError, ill: &Illumination) -> FocusReport {
    fe.summary(ill).into()
}

/// The note on what differs between the illuminations, for the JSON reports.
pub(crate) const FOCUS_NOTE: &str = "u(x_t, y_t) enters E and the RSD reference as the same \
    complex factor (paper Eq. 20), so peak shift, peak loss and rel_l2_vs_rsd are the same for \
    confocal and non-confocal illumination; only |E| scales with |u|. The confocal vs \
    non-confocal difference of the captured field (paper Fig. 4) is in `nlos paper fig4`.";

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
    /// The predicted relative L2 error of the simulated capture whose spectrum sets ν_max.
    pub predicted_error: Option<f64>,
}

impl From<SamplingPoint> for SamplingEntry {
    fn from(p: SamplingPoint) -> Self {
        Self {
            depth_m: p.depth_m,
            nu_max_cycles_per_m: p.nu_max_cycles_per_m,
            recommended_spacing_m: p.recommended_spacing_m,
            samples_recommended: p.samples_recommended,
            samples_half_wavelength: p.samples_half_wavelength,
            samples_saved_fraction: p.saved_fraction,
            predicted_error: p.predicted_error.and_then(crate::report::finite),
        }
    }
}

/// Runs the sampling study on `wall` (validated: spacing ≤ λ/4) and returns the entries.
pub(crate) fn sampling_entries(
    wall: &WallSpec,
    depths: &[f64],
    epsilon: f64,
    ill: &Illumination,
    target: &LetterTarget,
    surface: nlos_core::analysis::illumination::Surface,
) -> Result<Vec<SamplingEntry>> {
    let study =
        SamplingStudy::for_target(&wall.grid, wall.wavelength_m, depths, epsilon, ill, target)?
            .with_surface(surface);
    Ok(sampling_criterion(&study)?
        .into_iter()
        .map(SamplingEntry::from)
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

/// What ν_max is, for the JSON reports.
pub(crate) const SAMPLING_DEFINITION: &str = "nu_max = radius of the disc about nu = 0 holding \
    (1 - epsilon) of the 2D spectral energy of the captured field p_o = T ((u f) * h_Z) (paper \
    Eq. 21); recommended spacing 1/(2 nu_max); samples are the cells of the wall's extent";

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

/// Reconstructs the letters target through each aperture (paper section 4.1, Fig. 6):
/// [`aperture_coding_surface`].
pub(crate) fn coding_runs(
    grid: &Grid2,
    apertures: &[Aperture],
    lambda: f64,
    z: f64,
    ill: &Illumination,
    albedo: ArrayView2<f64>,
    surface: nlos_core::analysis::illumination::Surface,
) -> Result<Vec<CodingResult>> {
    Ok(aperture_coding_surface(
        grid, apertures, lambda, z, ill, albedo, surface,
    )?)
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
    /// The predicted relative L2 error of p_r as computed (capture and reconstruction).
    pub predicted_error: Option<f64>,
    pub files: Vec<String>,
}

/// Writes the three panels of one aperture (T, Re p_o, |p_r|) into `dir` as `{prefix}_<name>_*`.
pub(crate) fn coding_pngs(
    dir: &Path,
    prefix: &str,
    r: &CodingResult,
    grid: &Grid2,
    sub: &str,
) -> Result<Vec<String>> {
    let stem = format!("{prefix}_{}", r.aperture);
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
            r.aperture,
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
            r.aperture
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
            r.aperture, r.correlation, r.nrmse
        ),
        "|p_r| (normalised)",
        MapStyle::Intensity,
    )?;
    Ok(names.to_vec())
}
