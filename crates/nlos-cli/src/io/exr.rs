//! EXR float32 outputs (one layer per depth or image).
//!
//! [`write_exr_layers`] writes a multi-part OpenEXR file with one single-channel (`Y`) float32
//! layer per entry, each part carrying its layer name (e.g. `z=0.500m` for one depth of a
//! reconstructed volume); [`write_exr_image`] writes one unnamed single-part image. Samples are
//! ZIP-compressed (lossless: every `f32`, NaN payloads included, comes back bit for bit).
//!
//! Orientation: array row 0 is the first EXR scan line, which viewers show at the TOP; x is the
//! last array axis. An array of shape `(ny, nx)` becomes an image `nx` pixels wide and `ny` high.
//!
//! Files are replaced atomically through [`crate::io::npy::write_atomic`] (temp file in the same
//! directory, then rename): a failed write leaves an existing target untouched. The whole file is
//! encoded in memory first, so writing needs about three times the raw sample bytes
//! (`4 · width · height · layers`); that raw size is capped at [`MAX_EXR_SAMPLE_BYTES`].
//!
//! [`read_exr_layers`] reads such files back (and any other flat, non-deep EXR), mainly so that
//! round trips can be checked.

use std::collections::HashSet;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use exr::image::write::layers::WritableLayers;
use exr::prelude::{
    AnyChannel, AnyChannels, Encoding, FlatSamples, Image, ImageAttributes, IntegerBounds, Layer,
    LayerAttributes, ReadChannels, ReadLayers, SmallVec, Text, WritableImage,
};
use ndarray::{Array2, ArrayView2};

/// The largest total float32 sample size (bytes, summed over layers) [`write_exr_layers`]
/// accepts: 2 GiB. The in-memory encoding needs about three times as much.
pub const MAX_EXR_SAMPLE_BYTES: usize = 2 << 30;

/// The largest width or height (pixels): EXR stores data windows as `i32`.
pub const MAX_EXR_SIDE: usize = i32::MAX as usize;

/// The channel every layer is written with: luminance, so viewers show it as grey.
pub const EXR_CHANNEL: &str = "Y";

/// Everything that can go wrong writing or reading an EXR file. Each message starts with the file.
#[derive(Debug, thiserror::Error)]
pub enum ExrError {
    /// No layers were given.
    #[error("{}: an EXR file needs at least one layer, got none", path.display())]
    NoLayers {
        /// The target file.
        path: PathBuf,
    },
    /// A layer holds NaN or infinity: refused, nothing is written.
    #[error(
        "{}: refusing to write layer `{name}` with a non-finite value ({value}) at (row, column) \
         {index:?}; nothing was written",
        path.display()
    )]
    NonFinite {
        /// The target file.
        path: PathBuf,
        /// The offending layer.
        name: String,
        /// The first bad value, formatted.
        value: String,
        /// Its (row, column).
        index: (usize, usize),
    },
    /// Width or height is zero or too large.
    #[error(
        "{}: image size {width}x{height} (width x height, pixels) is invalid: both must be in 1..={}",
        path.display(), MAX_EXR_SIDE
    )]
    InvalidSize {
        /// The target file.
        path: PathBuf,
        /// Requested width (pixels).
        width: usize,
        /// Requested height (pixels).
        height: usize,
    },
    /// A layer's array does not have shape `(height, width)`.
    #[error(
        "{}: layer `{name}` has shape {got:?} (ny, nx) but the image is {expected:?} (height, width)",
        path.display()
    )]
    ShapeMismatch {
        /// The target file.
        path: PathBuf,
        /// The offending layer.
        name: String,
        /// `(height, width)` of the image.
        expected: (usize, usize),
        /// Shape of the layer's array.
        got: (usize, usize),
    },
    /// A layer name is empty, repeated, too long or not representable in EXR text.
    #[error("{}: layer name {name:?} is invalid: {reason}", path.display())]
    BadLayerName {
        /// The target file.
        path: PathBuf,
        /// The offending name.
        name: String,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// The samples would exceed [`MAX_EXR_SAMPLE_BYTES`].
    #[error(
        "{}: {needed_bytes} bytes of float32 samples exceed the limit of {limit_bytes} bytes; \
         write fewer or smaller layers",
        path.display()
    )]
    TooLarge {
        /// The target file.
        path: PathBuf,
        /// Raw sample bytes requested.
        needed_bytes: usize,
        /// [`MAX_EXR_SAMPLE_BYTES`].
        limit_bytes: usize,
    },
    /// The exr crate failed to encode the image.
    #[error("{}: cannot encode EXR: {source}", path.display())]
    Encode {
        /// The target file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: exr::error::Error,
    },
    /// The file is not a readable flat EXR.
    #[error("{}: cannot read EXR: {source}", path.display())]
    Decode {
        /// The file read.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: exr::error::Error,
    },
    /// The file is a valid EXR but holds something the reader does not support.
    #[error("{}: unsupported EXR content: {detail}", path.display())]
    Unsupported {
        /// The file read.
        path: PathBuf,
        /// What is unsupported.
        detail: String,
    },
    /// Writing or renaming the file failed.
    #[error("{}: cannot write EXR: {source}", path.display())]
    Io {
        /// The target file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// Writes one float32 single-channel layer per entry of `layers` to a multi-part EXR file.
///
/// `width` and `height` are in pixels; every array must have shape `(height, width)` (x on the
/// last axis, row 0 at the top). Layer names (e.g. `z=0.500m`) must be non-empty, unique, at most
/// 255 bytes and made of Latin-1 characters other than NUL; they are kept in the parts' `name`
/// attributes. The file is replaced atomically; on any error the target is left untouched.
pub fn write_exr_layers(
    path: impl AsRef<Path>,
    width: usize,
    height: usize,
    layers: &[(String, ArrayView2<'_, f32>)],
) -> Result<(), ExrError> {
    let path = path.as_ref();
    check_size(path, width, height)?;
    if layers.is_empty() {
        return Err(ExrError::NoLayers { path: path.into() });
    }
    let needed_bytes = layers
        .len()
        .checked_mul(width)
        .and_then(|n| n.checked_mul(height))
        .and_then(|n| n.checked_mul(std::mem::size_of::<f32>()))
        .unwrap_or(usize::MAX);
    if needed_bytes > MAX_EXR_SAMPLE_BYTES {
        return Err(ExrError::TooLarge {
            path: path.into(),
            needed_bytes,
            limit_bytes: MAX_EXR_SAMPLE_BYTES,
        });
    }

    for (name, layer) in layers {
        if let Some((index, v)) = layer.indexed_iter().find(|(_, v)| !v.is_finite()) {
            return Err(ExrError::NonFinite {
                path: path.into(),
                name: name.clone(),
                value: v.to_string(),
                index,
            });
        }
    }
    let mut seen = HashSet::new();
    let mut parts = Vec::with_capacity(layers.len());
    for (name, data) in layers {
        let bad = |reason| ExrError::BadLayerName {
            path: path.into(),
            name: name.clone(),
            reason,
        };
        if name.is_empty() {
            return Err(bad("layer names must not be empty"));
        }
        if name.len() > 255 {
            return Err(bad("layer names must be at most 255 bytes"));
        }
        if name.contains('\0') {
            return Err(bad("layer names must not contain NUL"));
        }
        let text = Text::new_or_none(name)
            .ok_or_else(|| bad("EXR text holds Latin-1 characters only (U+0001..=U+00FF)"))?;
        if !seen.insert(name.as_str()) {
            return Err(bad("layer names must be unique"));
        }
        if data.dim() != (height, width) {
            return Err(ExrError::ShapeMismatch {
                path: path.into(),
                name: name.clone(),
                expected: (height, width),
                got: data.dim(),
            });
        }
        parts.push(Layer::new(
            (width, height),
            LayerAttributes::named(text),
            Encoding::SMALL_LOSSLESS,
            single_channel(data),
        ));
    }

    let image = Image::from_layers(
        ImageAttributes::new(IntegerBounds::from_dimensions((width, height))),
        parts,
    );
    encode_atomic(path, &image)
}

/// Writes one float32 single-channel (`Y`) image of shape `(height, width)` as a single-part
/// EXR file without a layer name (row 0 at the top), replacing the target atomically.
pub fn write_exr_image(path: impl AsRef<Path>, data: ArrayView2<'_, f32>) -> Result<(), ExrError> {
    let path = path.as_ref();
    let (height, width) = data.dim();
    check_size(path, width, height)?;
    let needed_bytes = width * height * std::mem::size_of::<f32>();
    if needed_bytes > MAX_EXR_SAMPLE_BYTES {
        return Err(ExrError::TooLarge {
            path: path.into(),
            needed_bytes,
            limit_bytes: MAX_EXR_SAMPLE_BYTES,
        });
    }
    let image = Image::from_encoded_channels(
        (width, height),
        Encoding::SMALL_LOSSLESS,
        single_channel(&data),
    );
    encode_atomic(path, &image)
}

/// Encodes `image` in memory and writes it to `path` atomically.
fn encode_atomic<'img, L: WritableLayers<'img>>(
    path: &Path,
    image: &'img Image<L>,
) -> Result<(), ExrError> {
    let mut bytes = Cursor::new(Vec::new());
    image
        .write()
        .non_parallel()
        .to_buffered(&mut bytes)
        .map_err(|source| ExrError::Encode {
            path: path.into(),
            source,
        })?;
    crate::io::npy::write_atomic(path, bytes.get_ref()).map_err(|source| ExrError::Io {
        path: path.into(),
        source,
    })
}

/// Reads every layer and channel of a flat EXR file as float32 arrays of shape
/// `(height, width)` (row 0 = first scan line = top).
///
/// Each entry is named by its layer name (empty for an unnamed single-part image); a layer with
/// several channels yields one entry per channel, named `layer.channel` (or `channel` when the
/// layer is unnamed). Half-float and u32 samples are converted to f32; f32 samples are returned
/// bit for bit. Only the full-resolution level is read.
pub fn read_exr_layers(path: impl AsRef<Path>) -> Result<Vec<(String, Array2<f32>)>, ExrError> {
    let path = path.as_ref();
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .non_parallel()
        .from_file(path)
        .map_err(|source| match source {
            exr::error::Error::Io(e) => ExrError::Io {
                path: path.into(),
                source: e,
            },
            source => ExrError::Decode {
                path: path.into(),
                source,
            },
        })?;

    let mut out = Vec::new();
    for layer in &image.layer_data {
        let layer_name = layer
            .attributes
            .layer_name
            .as_ref()
            .map(|t| t.to_string())
            .unwrap_or_default();
        let (width, height) = (layer.size.width(), layer.size.height());
        let channels = &layer.channel_data.list;
        for channel in channels {
            if channel.sampling.0 != 1 || channel.sampling.1 != 1 {
                return Err(ExrError::Unsupported {
                    path: path.into(),
                    detail: format!(
                        "channel `{}` of layer `{layer_name}` is subsampled {:?}",
                        channel.name, channel.sampling
                    ),
                });
            }
            let values: Vec<f32> = match &channel.sample_data {
                FlatSamples::F32(v) => v.clone(),
                other => other.values_as_f32().collect(),
            };
            let name = if channels.len() == 1 {
                layer_name.clone()
            } else if layer_name.is_empty() {
                channel.name.to_string()
            } else {
                format!("{layer_name}.{}", channel.name)
            };
            let array = Array2::from_shape_vec((height, width), values).map_err(|e| {
                ExrError::Unsupported {
                    path: path.into(),
                    detail: format!("channel `{name}` does not fill {width}x{height}: {e}"),
                }
            })?;
            out.push((name, array));
        }
    }
    Ok(out)
}

fn check_size(path: &Path, width: usize, height: usize) -> Result<(), ExrError> {
    if width == 0 || height == 0 || width > MAX_EXR_SIDE || height > MAX_EXR_SIDE {
        return Err(ExrError::InvalidSize {
            path: path.into(),
            width,
            height,
        });
    }
    Ok(())
}

/// One `Y` channel holding `data` in row-major (scan line) order, as EXR stores it.
fn single_channel(data: &ArrayView2<'_, f32>) -> AnyChannels<FlatSamples> {
    let samples: Vec<f32> = data.iter().copied().collect();
    let channel = AnyChannel::new(EXR_CHANNEL, FlatSamples::F32(samples));
    AnyChannels::sort(SmallVec::from_vec(vec![channel]))
}
