//! Reading and writing NumPy `.npy` files.
//!
//! One header parser, [`parse_header`], serves every NPY read in this crate: the complex reader
//! [`read_complex`] / [`parse_complex`] and the capture reader (`io::capture`, f32 output), both
//! through the typed decoder [`decode_array`]. It accepts format versions 1.0, 2.0 and 3.0 and
//! parses the header as the Python dict literal NumPy writes, with a small recursive-descent
//! parser rather than by pattern matching: single- or double-quoted keys and strings, keys in
//! any order, arbitrary whitespace, optional trailing comma, shapes `()`, `(n,)`, `(n, m)`.
//! What `numpy.load` refuses is refused too (`'fortran_order': 1`, a shape that is a list or has
//! non-integers, keys other than the three), and so is what it would let through by accident of
//! using `ast.literal_eval`: duplicate keys and anything but whitespace after the closing `}`.
//!
//! ## Why not `ndarray-npy`
//! The design prefers the `ndarray-npy` crate for the file format. Its release for ndarray 0.17
//! (0.11.0, source read when this was decided) would lose guarantees this reader gives, so the
//! format layer stays here:
//! - it allocates from what the file declares before checking it: the header buffer
//!   (`src/npy/header.rs:458`, `vec![0; header_len]`, up to 4 GiB declared by a v2/v3 file of a
//!   few bytes) and the data (`src/npy/elements/num.rs:84`, `vec![zero; len]` from the shape),
//!   and `read_npy` takes only an `io::Read`, so the shape cannot be checked against the file's
//!   length or `--max-memory` first (our robustness and fuzz tests require both);
//! - it refuses headers `numpy.load` reads: type strings other than exactly `'<f8'` / `'>f8'`
//!   (`'=f8'`, `'|f8'`, no marker, `'d'`, `'float64'`), an element type other than the output's,
//!   headers not ending in `'\n'` and non-ASCII v1/v2 headers (NumPy reads them as latin-1);
//! - it accepts duplicate keys (last wins), which this reader refuses;
//! - its zero-copy `view_npy` refuses big-endian and misaligned data.
//!
//! ## Element types
//! `descr` may be a NumPy type string (`'<f4'`, `'>c16'`, `'|u1'`), with byte order `<`
//! (little), `>` (big), `=` (native), `|` (not applicable; NumPy treats it as native) or none
//! (native, as `numpy.dtype('f4')` does; some non-NumPy writers omit it). **Native means the
//! byte order of the machine running the reader**, little endian on x86-64 and aarch64, which is
//! also what such a file's writer most likely was. The single-character codes and names NumPy's
//! `dtype()` accepts for the same types (`'f'`, `'d'`, `'F'`, `'D'`, `'B'`, `'b'`, `'h'`,
//! `'H'`, `'i'`, `'I'`, `'float32'`, `'uint16'`, ...) are accepted as well. Which element types a
//! reader takes depends on its output: complex64/128 and float32/64 for [`read_complex`], real
//! ones (float32/64, (u)int8/16/32) for captures.
//!
//! Fortran-ordered files are honoured: the result is the same logical array in C order.
//!
//! ## Data length
//! Exactly `product(shape) * itemsize` bytes must follow the header. Fewer is an error
//! (truncated), and so is more: `numpy.load` reads `count` elements and silently ignores extra
//! bytes, but extra bytes mean the header does not describe the file (a shape edited by hand, a
//! second array appended, a writer bug), and reading on would be a silent wrong answer.
//!
//! The reader never panics and never allocates based on the declared shape before checking it
//! against the number of data bytes actually present and the caller's memory limit.
//!
//! The writers produce what `numpy.save` produces for a C-contiguous array
//! (version 1.0 header, same padding), and replace the target atomically.
//!
//! Format reference:
//! <https://numpy.org/doc/stable/reference/generated/numpy.lib.format.html>

use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use ndarray::{ArrayD, ArrayViewD, Dimension, IxDyn, ShapeBuilder};
use num_complex::Complex64;

/// The six magic bytes every NPY file starts with.
const MAGIC: &[u8; 6] = b"\x93NUMPY";
/// NumPy aligns the start of the data to this many bytes.
const ARRAY_ALIGN: usize = 64;
/// NumPy leaves room for the growth axis to reach this many digits.
const GROWTH_AXIS_MAX_DIGITS: usize = 21;
/// Deepest container nesting the header parser accepts.
const MAX_NESTING: usize = 32;
/// Longest value representation quoted in an error message.
const MAX_REPR_CHARS: usize = 120;
/// An example of a header we accept, as quoted in error messages.
const EXAMPLE_HEADER: &str = "{'descr': '<c16', 'fortran_order': False, 'shape': (2, 3)}";

/// Everything that can go wrong reading or writing an NPY file.
///
/// Each message starts with the file name and says what is wrong and, where
/// it helps, what is accepted.
#[derive(Debug, thiserror::Error)]
pub enum NpyError {
    /// The file could not be read, written or renamed.
    #[error("{}: {op}: {source}", path.display())]
    Io {
        /// The file we were working on.
        path: PathBuf,
        /// What we were doing, e.g. "cannot read".
        op: &'static str,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// An array to be written holds NaN or infinity: refused, nothing is written.
    #[error(
        "{}: refusing to write a result with a non-finite value ({value}) at index {index:?}; \
         nothing was written",
        path.display()
    )]
    NonFinite {
        /// The target file.
        path: PathBuf,
        /// The first bad element, formatted.
        value: String,
        /// Its index.
        index: Vec<usize>,
    },
    /// The file does not start with `\x93NUMPY`.
    #[error("{name}: not an NPY file (bad magic)")]
    BadMagic {
        /// The file name used in messages.
        name: String,
    },
    /// The format version is not 1.0, 2.0 or 3.0.
    #[error("{name}: unsupported NPY format version {major}.{minor}; accepted: 1.0, 2.0, 3.0")]
    UnsupportedVersion {
        /// The file name used in messages.
        name: String,
        /// Major version byte.
        major: u8,
        /// Minor version byte.
        minor: u8,
    },
    /// The file ends before the header does.
    #[error("{name}: truncated header: {detail}")]
    TruncatedHeader {
        /// The file name used in messages.
        name: String,
        /// What exactly is missing.
        detail: String,
    },
    /// The header is not a well-formed Python dict literal of the expected kind.
    #[error("{name}: malformed header: {detail}; expected a Python dict literal like {example}",
        example = EXAMPLE_HEADER)]
    MalformedHeader {
        /// The file name used in messages.
        name: String,
        /// What is wrong with it.
        detail: String,
    },
    /// One of the three required header keys is absent.
    #[error(
        "{name}: header is missing key '{key}'; required keys: 'descr', 'fortran_order', 'shape'"
    )]
    MissingKey {
        /// The file name used in messages.
        name: String,
        /// The missing key.
        key: &'static str,
    },
    /// The header has a key other than the three NumPy writes.
    #[error(
        "{name}: header has unexpected key {key}; accepted keys: 'descr', 'fortran_order', 'shape'"
    )]
    UnexpectedKey {
        /// The file name used in messages.
        name: String,
        /// The key, as Python would print it.
        key: String,
    },
    /// The element type is not one this reader takes.
    #[error("{name}: unsupported dtype {descr}; accepted: {accepted}")]
    UnsupportedDtype {
        /// The file name used in messages.
        name: String,
        /// The `descr` value, as Python would print it.
        descr: String,
        /// The element types the reader takes, e.g. `float32 ('<f4'), float64 ('<f8') (little
        /// or big endian)`.
        accepted: String,
    },
    /// The decoded array would exceed the caller's memory limit.
    #[error(
        "{name}: the array of {elements} elements needs {needed_bytes} bytes as {what}, above \
         the limit of {limit_bytes} bytes"
    )]
    TooLarge {
        /// The file name used in messages.
        name: String,
        /// Number of elements the shape declares.
        elements: usize,
        /// The element type of the decoded array, e.g. `float32`.
        what: &'static str,
        /// Bytes the decoded array needs.
        needed_bytes: u64,
        /// The limit in bytes.
        limit_bytes: u64,
    },
    /// The shape is not a tuple of non-negative integers of a representable size.
    #[error(
        "{name}: invalid shape {shape}: {detail}; accepted: a tuple of non-negative integers \
             whose product fits in memory, e.g. (2, 3)"
    )]
    InvalidShape {
        /// The file name used in messages.
        name: String,
        /// The `shape` value, as Python would print it.
        shape: String,
        /// What is wrong with it.
        detail: String,
    },
    /// Fewer data bytes follow the header than the shape needs.
    #[error(
        "{name}: truncated: header says {elements} elements of {item_size} bytes but {available} \
             bytes of data follow"
    )]
    Truncated {
        /// The file name used in messages.
        name: String,
        /// Number of elements the shape declares.
        elements: usize,
        /// Bytes per element.
        item_size: usize,
        /// Bytes present after the header.
        available: usize,
    },
    /// More data bytes follow the header than the shape needs.
    #[error(
        "{name}: trailing data: header says {elements} elements of {item_size} bytes \
             ({expected} bytes) but {available} bytes of data follow; extra bytes after the array \
             are not accepted"
    )]
    TrailingData {
        /// The file name used in messages.
        name: String,
        /// Number of elements the shape declares.
        elements: usize,
        /// Bytes per element.
        item_size: usize,
        /// Bytes the shape needs.
        expected: usize,
        /// Bytes present after the header.
        available: usize,
    },
}

/// The element types the header parser knows (each reader takes a subset, see
/// [`NpyElement::ACCEPTED`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NpyDtype {
    /// Two float32 per element (`'c8'`).
    Complex64,
    /// Two float64 per element (`'c16'`).
    Complex128,
    /// One float32 per element (`'f4'`).
    Float32,
    /// One float64 per element (`'f8'`).
    Float64,
    /// `'u1'`.
    UInt8,
    /// `'i1'`.
    Int8,
    /// `'u2'`.
    UInt16,
    /// `'i2'`.
    Int16,
    /// `'u4'`.
    UInt32,
    /// `'i4'`.
    Int32,
}

impl NpyDtype {
    /// Bytes per element.
    pub fn item_size(self) -> usize {
        match self {
            NpyDtype::Complex128 => 16,
            NpyDtype::Complex64 | NpyDtype::Float64 => 8,
            NpyDtype::Float32 | NpyDtype::UInt32 | NpyDtype::Int32 => 4,
            NpyDtype::UInt16 | NpyDtype::Int16 => 2,
            NpyDtype::UInt8 | NpyDtype::Int8 => 1,
        }
    }

    /// The little-endian type string NumPy writes, e.g. `'<f4'` or `'|u1'`.
    pub fn descr(self) -> &'static str {
        match self {
            NpyDtype::Complex64 => "<c8",
            NpyDtype::Complex128 => "<c16",
            NpyDtype::Float32 => "<f4",
            NpyDtype::Float64 => "<f8",
            NpyDtype::UInt8 => "|u1",
            NpyDtype::Int8 => "|i1",
            NpyDtype::UInt16 => "<u2",
            NpyDtype::Int16 => "<i2",
            NpyDtype::UInt32 => "<u4",
            NpyDtype::Int32 => "<i4",
        }
    }

    /// Whether elements are complex (two components).
    pub fn is_complex(self) -> bool {
        matches!(self, NpyDtype::Complex64 | NpyDtype::Complex128)
    }

    /// Maps a type string without byte order (`'f4'`, `'f'`, `'float32'`) to a dtype.
    fn from_code(code: &str) -> Option<NpyDtype> {
        Some(match code {
            "c8" | "F" | "complex64" => NpyDtype::Complex64,
            "c16" | "D" | "complex128" | "complex" => NpyDtype::Complex128,
            "f4" | "f" | "float32" => NpyDtype::Float32,
            "f8" | "d" | "float64" | "float" => NpyDtype::Float64,
            "u1" | "B" | "uint8" => NpyDtype::UInt8,
            "i1" | "b" | "int8" => NpyDtype::Int8,
            "u2" | "H" | "uint16" => NpyDtype::UInt16,
            "i2" | "h" | "int16" => NpyDtype::Int16,
            "u4" | "I" | "uint32" => NpyDtype::UInt32,
            "i4" | "i" | "int32" => NpyDtype::Int32,
            _ => return None,
        })
    }
}

impl fmt::Display for NpyDtype {
    /// The NumPy name: `complex64`, `float32`, `uint16`, ...
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            NpyDtype::Complex64 => "complex64",
            NpyDtype::Complex128 => "complex128",
            NpyDtype::Float32 => "float32",
            NpyDtype::Float64 => "float64",
            NpyDtype::UInt8 => "uint8",
            NpyDtype::Int8 => "int8",
            NpyDtype::UInt16 => "uint16",
            NpyDtype::Int16 => "int16",
            NpyDtype::UInt32 => "uint32",
            NpyDtype::Int32 => "int32",
        })
    }
}

/// The accepted list quoted in [`NpyError::UnsupportedDtype`], e.g. `float32 ('<f4'), float64
/// ('<f8') (little or big endian)`.
fn accepted_list(accepted: &[NpyDtype]) -> String {
    let items: Vec<String> = accepted
        .iter()
        .map(|d| format!("{d} ('{}')", d.descr()))
        .collect();
    format!("{} (little or big endian)", items.join(", "))
}

/// An element type a decoded array can have: the output of a typed NPY reader.
pub trait NpyElement: Sized + Clone {
    /// The file element types this output takes.
    const ACCEPTED: &'static [NpyDtype];
    /// The output type's name in messages, e.g. `float32`.
    const NAME: &'static str;
    /// The output element from a file element's real and imaginary parts (0 for real files).
    fn from_parts(re: f64, im: f64) -> Self;
}

impl NpyElement for Complex64 {
    const ACCEPTED: &'static [NpyDtype] = &[
        NpyDtype::Complex64,
        NpyDtype::Complex128,
        NpyDtype::Float32,
        NpyDtype::Float64,
    ];
    const NAME: &'static str = "complex128";
    fn from_parts(re: f64, im: f64) -> Self {
        Complex64::new(re, im)
    }
}

/// Real element types become f32: exact for float32 and the 8- and 16-bit integers; float64
/// and 32-bit integers above 2^24 round to the nearest float32 (relative error below 6e-8), the
/// precision every capture is processed in.
impl NpyElement for f32 {
    const ACCEPTED: &'static [NpyDtype] = &[
        NpyDtype::Float32,
        NpyDtype::Float64,
        NpyDtype::UInt8,
        NpyDtype::Int8,
        NpyDtype::UInt16,
        NpyDtype::Int16,
        NpyDtype::UInt32,
        NpyDtype::Int32,
    ];
    const NAME: &'static str = "float32";
    fn from_parts(re: f64, _im: f64) -> Self {
        re as f32
    }
}

/// What an NPY header says, checked for consistency but not yet against the data length.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NpyHeader {
    /// Format version `(major, minor)`: (1, 0), (2, 0) or (3, 0).
    pub version: (u8, u8),
    /// The element type.
    pub dtype: NpyDtype,
    /// Byte order of the data (`=`, `|` and no marker resolve to the reader's native order).
    pub little_endian: bool,
    /// Whether the data is stored in Fortran (column-major) order.
    pub fortran_order: bool,
    /// The array shape.
    pub shape: Vec<usize>,
    /// Product of `shape` (0 if any axis is 0), at most `isize::MAX`.
    pub elements: usize,
    /// Offset of the first data byte in the file.
    pub data_offset: usize,
    /// The shape as written, for messages.
    pub shape_repr: String,
}

/// Reads an NPY array as complex128, real dtypes become real parts. Returns the dtype it had.
/// Shape is preserved in C order (a fortran_order file is converted to the same logical array
/// in standard C layout).
pub fn read_complex(path: &Path) -> Result<(ArrayD<Complex64>, NpyDtype), NpyError> {
    // A FIFO or device would block or never end: refuse it before opening.
    crate::io::capture::regular_file_len(path).map_err(|source| NpyError::Io {
        path: path.to_path_buf(),
        op: "cannot read",
        source,
    })?;
    let bytes = fs::read(path).map_err(|source| NpyError::Io {
        path: path.to_path_buf(),
        op: "cannot read",
        source,
    })?;
    parse_complex(&bytes, &path.display().to_string())
}

/// Same as [`read_complex`], from the bytes of a file (for tests and fuzzing); `name` is used
/// in messages.
pub fn parse_complex(bytes: &[u8], name: &str) -> Result<(ArrayD<Complex64>, NpyDtype), NpyError> {
    let header = parse_header(bytes, name, Complex64::ACCEPTED)?;
    let array = decode_array::<Complex64>(bytes, &header, name, u64::MAX)?;
    Ok((array, header.dtype))
}

/// Parses an NPY file's header and data as `T` (e.g. `f32` for captures) in one go, refusing an
/// array above `max_bytes` (as `T`) before allocating it.
pub fn parse_array<T: NpyElement>(
    bytes: &[u8],
    name: &str,
    max_bytes: u64,
) -> Result<(ArrayD<T>, NpyHeader), NpyError> {
    let header = parse_header(bytes, name, T::ACCEPTED)?;
    let array = decode_array::<T>(bytes, &header, name, max_bytes)?;
    Ok((array, header))
}

/// Decodes the data of a file whose header is `header` (from [`parse_header`] on the same
/// `bytes`) as a C-ordered array of `T`.
///
/// Checks first that exactly the bytes the shape needs follow the header (fewer: truncated;
/// more: trailing data, see the module docs) and that the decoded array fits in `max_bytes`;
/// only then allocates. A Fortran-ordered file becomes the same logical array in C order.
pub fn decode_array<T: NpyElement>(
    bytes: &[u8],
    header: &NpyHeader,
    name: &str,
    max_bytes: u64,
) -> Result<ArrayD<T>, NpyError> {
    if !T::ACCEPTED.contains(&header.dtype) {
        return Err(NpyError::UnsupportedDtype {
            name: name.to_string(),
            descr: format!("'{}'", header.dtype.descr()),
            accepted: accepted_list(T::ACCEPTED),
        });
    }
    let data = bytes.get(header.data_offset..).unwrap_or_default();
    let item_size = header.dtype.item_size();
    let expected = header
        .elements
        .checked_mul(item_size)
        .filter(|&n| n <= isize::MAX as usize)
        .ok_or_else(|| NpyError::InvalidShape {
            name: name.to_string(),
            shape: header.shape_repr.clone(),
            detail: format!(
                "{} elements of {item_size} bytes overflow the address space",
                header.elements
            ),
        })?;
    if data.len() < expected {
        return Err(NpyError::Truncated {
            name: name.to_string(),
            elements: header.elements,
            item_size,
            available: data.len(),
        });
    }
    if data.len() > expected {
        return Err(NpyError::TrailingData {
            name: name.to_string(),
            elements: header.elements,
            item_size,
            expected,
            available: data.len(),
        });
    }
    let needed_bytes = (header.elements as u64).saturating_mul(size_of::<T>() as u64);
    if needed_bytes > max_bytes {
        return Err(NpyError::TooLarge {
            name: name.to_string(),
            elements: header.elements,
            what: T::NAME,
            needed_bytes,
            limit_bytes: max_bytes,
        });
    }

    // From here on the allocation is bounded by the data actually present and the limit.
    let values = decode::<T>(data, header.dtype, header.little_endian);
    let shape = IxDyn(&header.shape);
    let shape_error = |e: ndarray::ShapeError| NpyError::InvalidShape {
        name: name.to_string(),
        shape: header.shape_repr.clone(),
        detail: e.to_string(),
    };
    if header.fortran_order {
        Ok(ArrayD::from_shape_vec(shape.f(), values)
            .map_err(shape_error)?
            .as_standard_layout()
            .into_owned())
    } else {
        ArrayD::from_shape_vec(shape, values).map_err(shape_error)
    }
}

/// The first element of `a` that `finite` rejects, as [`NpyError::NonFinite`].
fn refuse_non_finite<T: fmt::Display>(
    path: &Path,
    a: &ArrayViewD<'_, T>,
    finite: impl Fn(&T) -> bool,
) -> Result<(), NpyError> {
    // A plain scan first (the indexed walk of a dynamic-rank array is several times slower);
    // the index is looked for only when there is something to report.
    let all_finite = match a.as_slice_memory_order() {
        Some(s) => s.iter().all(&finite),
        None => a.iter().all(&finite),
    };
    if all_finite {
        return Ok(());
    }
    match a.indexed_iter().find(|(_, v)| !finite(v)) {
        Some((i, v)) => Err(NpyError::NonFinite {
            path: path.to_path_buf(),
            value: v.to_string(),
            index: i.slice().to_vec(),
        }),
        None => Ok(()),
    }
}

/// Writes complex128 (`'<c16'`, C order) atomically: writes to a temporary file in the same
/// directory, fsyncs it, renames it over the target; on error the target is untouched and the
/// temporary file removed.
pub fn write_complex128(path: &Path, a: &ArrayViewD<'_, Complex64>) -> Result<(), NpyError> {
    refuse_non_finite(path, a, |v| v.re.is_finite() && v.im.is_finite())?;
    write_atomic(path, &to_bytes_complex128(a)).map_err(|source| NpyError::Io {
        path: path.to_path_buf(),
        op: "cannot write",
        source,
    })
}

/// Writes float64 (`'<f8'`, C order) atomically, with the same rules as [`write_complex128`].
pub fn write_f64(path: &Path, a: &ArrayViewD<'_, f64>) -> Result<(), NpyError> {
    refuse_non_finite(path, a, |v| v.is_finite())?;
    write_atomic(path, &to_bytes_f64(a)).map_err(|source| NpyError::Io {
        path: path.to_path_buf(),
        op: "cannot write",
        source,
    })
}

/// Serialises to NPY bytes as complex128 (`'<c16'`, C order), exactly as `numpy.save` does:
/// version 1.0 header padded with spaces and a final `'\n'` so the data starts at a multiple of
/// 64 bytes. (Like NumPy, falls back to version 2.0 if the header exceeds 65535 bytes, which
/// takes a rank in the tens of thousands.)
pub fn to_bytes_complex128(a: &ArrayViewD<'_, Complex64>) -> Vec<u8> {
    let mut out = header_bytes("<c16", a.shape());
    let start = out.len();
    out.resize(start + a.len().saturating_mul(16), 0);
    // C order whatever the view's strides: the logical iteration order.
    for (b, z) in out[start..].chunks_exact_mut(16).zip(a.iter()) {
        b[..8].copy_from_slice(&z.re.to_le_bytes());
        b[8..].copy_from_slice(&z.im.to_le_bytes());
    }
    out
}

/// Serialises to NPY bytes as float64 (`'<f8'`, C order), with the same header rules as
/// [`to_bytes_complex128`].
pub fn to_bytes_f64(a: &ArrayViewD<'_, f64>) -> Vec<u8> {
    let mut out = header_bytes("<f8", a.shape());
    out.reserve(a.len().saturating_mul(8));
    for x in a.iter() {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

/// Serialises to NPY bytes as float32 (`'<f4'`, C order), with the same header rules as
/// [`to_bytes_complex128`].
pub fn to_bytes_f32(a: &ArrayViewD<'_, f32>) -> Vec<u8> {
    let mut out = header_bytes("<f4", a.shape());
    out.reserve(a.len().saturating_mul(4));
    for x in a.iter() {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

/// Replaces the file at `path` with `bytes` atomically: [`crate::io::atomic::write_atomic`] (a
/// temporary file beside it, fsynced and renamed; character devices and FIFOs written in place;
/// staged until the commit when a [`crate::io::atomic::Transaction`] is open).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    crate::io::atomic::write_atomic(path, bytes)
}

// ---------------------------------------------------------------------------------------------
// Header writing

/// The full NPY preamble and header for a C-ordered array, exactly as NumPy pads it.
fn header_bytes(descr: &str, shape: &[usize]) -> Vec<u8> {
    let shape_repr = match shape {
        [] => "()".to_string(),
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", dims.join(", "))
        }
    };
    let mut dict =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_repr}, }}");
    // Room for the first axis to grow in place, as numpy >= 1.22 leaves.
    if let Some(first) = shape.first() {
        let digits = first.to_string().len();
        dict.extend(std::iter::repeat_n(
            ' ',
            GROWTH_AXIS_MAX_DIGITS.saturating_sub(digits),
        ));
    }

    let hlen = dict.len() + 1; // + '\n'
    let (version, len_bytes) = {
        let pad = ARRAY_ALIGN - (MAGIC.len() + 2 + 2 + hlen) % ARRAY_ALIGN;
        match u16::try_from(hlen + pad) {
            Ok(n) => (1u8, n.to_le_bytes().to_vec()),
            Err(_) => {
                let pad = ARRAY_ALIGN - (MAGIC.len() + 2 + 4 + hlen) % ARRAY_ALIGN;
                // A header over 4 GiB would need a rank of hundreds of millions, which no
                // ndarray can have; saturate rather than panic.
                let n = u32::try_from(hlen + pad).unwrap_or(u32::MAX);
                (2u8, n.to_le_bytes().to_vec())
            }
        }
    };
    let prefix = MAGIC.len() + 2 + len_bytes.len();
    let pad = ARRAY_ALIGN - (prefix + hlen) % ARRAY_ALIGN;

    let mut out = Vec::with_capacity(prefix + hlen + pad);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[version, 0]);
    out.extend_from_slice(&len_bytes);
    out.extend_from_slice(dict.as_bytes());
    out.extend(std::iter::repeat_n(b' ', pad));
    out.push(b'\n');
    out
}

// ---------------------------------------------------------------------------------------------
// Header reading

/// Parses and validates the preamble and header dict of an NPY file; `name` is used in
/// messages. A `descr` that is no simple type in `accepted` is an
/// [`NpyError::UnsupportedDtype`] listing `accepted` (pass [`NpyElement::ACCEPTED`] of the
/// output type). Nothing is allocated from the declared shape.
pub fn parse_header(
    bytes: &[u8],
    name: &str,
    accepted: &[NpyDtype],
) -> Result<NpyHeader, NpyError> {
    let Preamble {
        version,
        header,
        data_offset,
    } = preamble(bytes, name)?;
    let text = header_text(header, version, name)?;
    let [descr, fortran, shape] = header_fields(&text, name)?;
    let (dtype, little_endian) = header_dtype(&descr, accepted, name)?;
    let Value::Bool(fortran_order) = fortran else {
        return Err(NpyError::MalformedHeader {
            name: name.to_string(),
            detail: format!(
                "'fortran_order' must be True or False, got {}",
                short_repr(&fortran)
            ),
        });
    };
    let shape_repr = short_repr(&shape);
    let (shape, elements) = header_shape(&shape, &shape_repr, name)?;
    Ok(NpyHeader {
        version,
        data_offset,
        dtype,
        little_endian,
        fortran_order,
        shape,
        shape_repr,
        elements,
    })
}

/// What the preamble of an NPY file (magic, version, header length) says.
struct Preamble<'b> {
    /// `(major, minor)`.
    version: (u8, u8),
    /// The header's bytes.
    header: &'b [u8],
    /// Offset of the data, just past the header.
    data_offset: usize,
}

/// Checks the magic, version and header length of an NPY file.
fn preamble<'b>(bytes: &'b [u8], name: &str) -> Result<Preamble<'b>, NpyError> {
    let truncated = |detail: String| NpyError::TruncatedHeader {
        name: name.to_string(),
        detail,
    };
    if !bytes.starts_with(MAGIC) {
        return Err(NpyError::BadMagic {
            name: name.to_string(),
        });
    }
    let (Some(&major), Some(&minor)) = (bytes.get(6), bytes.get(7)) else {
        return Err(truncated(format!(
            "file ends after {} bytes, inside the version field",
            bytes.len()
        )));
    };
    let len_size = match (major, minor) {
        (1, 0) => 2,
        (2, 0) | (3, 0) => 4,
        _ => {
            return Err(NpyError::UnsupportedVersion {
                name: name.to_string(),
                major,
                minor,
            });
        }
    };
    let Some(len_field) = bytes.get(8..8 + len_size) else {
        return Err(truncated(format!(
            "file ends after {} bytes, inside the {len_size}-byte header length field",
            bytes.len()
        )));
    };
    let header_len = match *len_field {
        [a, b] => usize::from(u16::from_le_bytes([a, b])),
        [a, b, c, d] => u32::from_le_bytes([a, b, c, d]) as usize,
        _ => 0, // unreachable: the slice has len_size bytes
    };
    let header_start = 8 + len_size;
    let available = bytes.len() - header_start;
    let Some(raw) = bytes.get(header_start..header_start.saturating_add(header_len)) else {
        return Err(truncated(format!(
            "header length field says {header_len} bytes but only {available} bytes follow it"
        )));
    };
    Ok(Preamble {
        version: (major, minor),
        header: raw,
        data_offset: header_start + header_len,
    })
}

/// The header's text: versions 1.0 and 2.0 are latin-1, 3.0 is UTF-8.
fn header_text(raw: &[u8], (major, _): (u8, u8), name: &str) -> Result<String, NpyError> {
    if major != 3 {
        return Ok(raw.iter().map(|&b| char::from(b)).collect());
    }
    match std::str::from_utf8(raw) {
        Ok(s) => Ok(s.to_string()),
        Err(e) => Err(NpyError::MalformedHeader {
            name: name.to_string(),
            detail: format!("version 3.0 header is not valid UTF-8 ({e})"),
        }),
    }
}

/// The values of `descr`, `fortran_order` and `shape` of the header dict `text`: each key
/// once, no other key.
fn header_fields(text: &str, name: &str) -> Result<[Value; 3], NpyError> {
    let malformed = |detail: String| NpyError::MalformedHeader {
        name: name.to_string(),
        detail,
    };
    let value = parse_literal(text).map_err(|e| malformed(e.to_string()))?;
    let Value::Dict(entries) = value else {
        return Err(malformed(format!(
            "header is not a dictionary: {}",
            short_repr(&value)
        )));
    };
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    for (key, val) in entries {
        let slot = match &key {
            Value::Str(k) if k == "descr" => &mut descr,
            Value::Str(k) if k == "fortran_order" => &mut fortran,
            Value::Str(k) if k == "shape" => &mut shape,
            _ => {
                return Err(NpyError::UnexpectedKey {
                    name: name.to_string(),
                    key: short_repr(&key),
                });
            }
        };
        if slot.is_some() {
            return Err(malformed(format!("duplicate key {}", short_repr(&key))));
        }
        *slot = Some(val);
    }
    let missing = |key| NpyError::MissingKey {
        name: name.to_string(),
        key,
    };
    Ok([
        descr.ok_or_else(|| missing("descr"))?,
        fortran.ok_or_else(|| missing("fortran_order"))?,
        shape.ok_or_else(|| missing("shape"))?,
    ])
}

/// The dtype and "is little endian" of `descr`, which must be a simple type in `accepted`.
fn header_dtype(
    descr: &Value,
    accepted: &[NpyDtype],
    name: &str,
) -> Result<(NpyDtype, bool), NpyError> {
    parse_descr(descr)
        .filter(|(d, _)| accepted.contains(d))
        .ok_or_else(|| {
            let mut d = short_repr(descr);
            if matches!(descr, Value::List(_)) {
                d.push_str(" (structured)");
            }
            NpyError::UnsupportedDtype {
                name: name.to_string(),
                descr: d,
                accepted: accepted_list(accepted),
            }
        })
}

/// The dimensions of the header's `shape` (written `shape_repr`) and their product (0 with an
/// empty axis): a tuple of non-negative integers whose non-zero product fits in `isize`, as
/// ndarray requires.
fn header_shape(
    shape: &Value,
    shape_repr: &str,
    name: &str,
) -> Result<(Vec<usize>, usize), NpyError> {
    let bad_shape = |detail: String| NpyError::InvalidShape {
        name: name.to_string(),
        shape: shape_repr.to_string(),
        detail,
    };
    let Value::Tuple(dims) = shape else {
        return Err(bad_shape("not a tuple".to_string()));
    };
    let mut shape_vec = Vec::with_capacity(dims.len());
    for dim in dims {
        let Value::Int(text) = dim else {
            return Err(bad_shape(format!(
                "entry {} is not an integer",
                short_repr(dim)
            )));
        };
        if text.starts_with('-') && text.bytes().any(|b| b.is_ascii_digit() && b != b'0') {
            return Err(bad_shape(format!("negative dimension {text}")));
        }
        let n = text
            .trim_start_matches(['+', '-'])
            .parse::<usize>()
            .ok()
            .filter(|&n| n <= isize::MAX as usize)
            .ok_or_else(|| bad_shape(format!("dimension {text} is too large")))?;
        shape_vec.push(n);
    }
    let mut nonzero_product: usize = 1;
    for &n in shape_vec.iter().filter(|&&n| n != 0) {
        nonzero_product = nonzero_product
            .checked_mul(n)
            .filter(|&p| p <= isize::MAX as usize)
            .ok_or_else(|| bad_shape("the element count overflows".to_string()))?;
    }
    let elements = if shape_vec.contains(&0) {
        0
    } else {
        nonzero_product
    };
    Ok((shape_vec, elements))
}

/// Maps a `descr` value to a dtype and "is little endian"; `None` if unknown.
///
/// Byte order `<` little, `>` big; `=`, `|` and none mean native (this machine's order), as in
/// `numpy.dtype`. Names like `'float32'` take no byte-order marker (NumPy refuses
/// `'<float32'`).
fn parse_descr(descr: &Value) -> Option<(NpyDtype, bool)> {
    let Value::Str(s) = descr else { return None };
    let native_little = cfg!(target_endian = "little");
    let (little, code) = match s.chars().next()? {
        '<' => (true, &s[1..]),
        '>' => (false, &s[1..]),
        '=' | '|' => (native_little, &s[1..]),
        _ => return NpyDtype::from_code(s).map(|d| (d, native_little)),
    };
    // After a marker only type strings and one-character codes, not names.
    if code.len() > 3 {
        return None;
    }
    NpyDtype::from_code(code).map(|d| (d, little))
}

/// Splits `data` into `N`-byte items and maps each (the length is a multiple of `N`).
fn map_items<const N: usize, T>(data: &[u8], f: impl Fn([u8; N]) -> T) -> Vec<T> {
    let (items, _) = data.as_chunks::<N>();
    items.iter().map(|&b| f(b)).collect()
}

/// Decodes `data` (whose length is a multiple of the item size) as `T`.
fn decode<T: NpyElement>(data: &[u8], dtype: NpyDtype, little: bool) -> Vec<T> {
    macro_rules! real {
        ($t:ty, $n:literal) => {
            map_items::<$n, T>(data, |b| {
                let x = if little {
                    <$t>::from_le_bytes(b)
                } else {
                    <$t>::from_be_bytes(b)
                };
                T::from_parts(f64::from(x), 0.0)
            })
        };
    }
    macro_rules! complex {
        ($t:ty, $n:literal) => {{
            let (halves, _) = data.as_chunks::<$n>();
            let (items, _) = halves.as_chunks::<2>();
            let of = |b: [u8; $n]| {
                f64::from(if little {
                    <$t>::from_le_bytes(b)
                } else {
                    <$t>::from_be_bytes(b)
                })
            };
            items
                .iter()
                .map(|&[re, im]| T::from_parts(of(re), of(im)))
                .collect()
        }};
    }
    match dtype {
        NpyDtype::Float64 => real!(f64, 8),
        NpyDtype::Float32 => real!(f32, 4),
        NpyDtype::UInt8 => real!(u8, 1),
        NpyDtype::Int8 => real!(i8, 1),
        NpyDtype::UInt16 => real!(u16, 2),
        NpyDtype::Int16 => real!(i16, 2),
        NpyDtype::UInt32 => real!(u32, 4),
        NpyDtype::Int32 => real!(i32, 4),
        NpyDtype::Complex128 => complex!(f64, 8),
        NpyDtype::Complex64 => complex!(f32, 4),
    }
}

// ---------------------------------------------------------------------------------------------
// A parser for the subset of Python literals NPY headers use

/// A Python literal value.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    Str(String),
    Bool(bool),
    None,
    /// Decimal digits with an optional leading '-', kept as text so that huge values can be
    /// reported as written.
    Int(String),
    Tuple(Vec<Value>),
    List(Vec<Value>),
    Dict(Vec<(Value, Value)>),
}

impl fmt::Display for Value {
    /// Python `repr` style.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn seq(f: &mut fmt::Formatter<'_>, items: &[Value]) -> fmt::Result {
            for (i, v) in items.iter().enumerate() {
                if i > 0 {
                    f.write_str(", ")?;
                }
                write!(f, "{v}")?;
            }
            Ok(())
        }
        match self {
            Value::Str(s) => {
                f.write_str("'")?;
                for c in s.chars() {
                    match c {
                        '\'' => f.write_str("\\'")?,
                        '\\' => f.write_str("\\\\")?,
                        '\n' => f.write_str("\\n")?,
                        '\r' => f.write_str("\\r")?,
                        '\t' => f.write_str("\\t")?,
                        c if c.is_control() => write!(f, "\\x{:02x}", u32::from(c))?,
                        c => write!(f, "{c}")?,
                    }
                }
                f.write_str("'")
            }
            Value::Bool(true) => f.write_str("True"),
            Value::Bool(false) => f.write_str("False"),
            Value::None => f.write_str("None"),
            Value::Int(s) => f.write_str(s),
            Value::Tuple(items) => {
                f.write_str("(")?;
                seq(f, items)?;
                f.write_str(if items.len() == 1 { ",)" } else { ")" })
            }
            Value::List(items) => {
                f.write_str("[")?;
                seq(f, items)?;
                f.write_str("]")
            }
            Value::Dict(entries) => {
                f.write_str("{")?;
                for (i, (k, v)) in entries.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{k}: {v}")?;
                }
                f.write_str("}")
            }
        }
    }
}

/// The repr of `v`, cut short for messages.
fn short_repr(v: &Value) -> String {
    let s = v.to_string();
    match s.char_indices().nth(MAX_REPR_CHARS) {
        Some((cut, _)) => format!("{}...", &s[..cut]),
        None => s,
    }
}

/// Why a header's text is not one Python literal of the accepted kinds: the `detail` of an
/// [`NpyError::MalformedHeader`]. Positions count characters from the start of the header text.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
enum LiteralError {
    /// Something follows the (complete) literal.
    #[error("unexpected {} after the dictionary at character {at}", describe(*.found))]
    Trailing { found: char, at: usize },
    /// The text ends inside the literal.
    #[error("header ends where {wanted} was expected")]
    Ended { wanted: &'static str },
    /// A character that cannot stand where it does.
    #[error("expected {wanted} but found {} at character {at}", describe(*.found))]
    Unexpected {
        wanted: &'static str,
        found: char,
        at: usize,
    },
    /// Deeper than [`MAX_NESTING`].
    #[error("values nested more than {MAX_NESTING} deep")]
    TooDeep,
    /// A bare name other than `True`, `False` and `None`.
    #[error("unexpected name '{word}' at character {at}")]
    Name { word: String, at: usize },
    /// A string literal without its closing quote on the same line.
    #[error("unterminated string starting at character {at}")]
    UnterminatedString { at: usize },
    /// A number literal other than a decimal integer (float, hex, underscores...).
    #[error("unsupported number literal at character {at}; only decimal integers are accepted")]
    Number { at: usize },
}

/// Parses `text` as a single Python literal surrounded by optional whitespace.
fn parse_literal(text: &str) -> Result<Value, LiteralError> {
    let chars: Vec<char> = text.chars().collect();
    let mut p = Parser { s: &chars, pos: 0 };
    let v = p.value(0)?;
    p.skip_ws();
    if let Some(found) = p.peek() {
        return Err(LiteralError::Trailing { found, at: p.pos });
    }
    Ok(v)
}

/// How a character is named in parse errors.
fn describe(c: char) -> String {
    if c.is_control() {
        format!("character {:?}", c)
    } else {
        format!("character '{c}'")
    }
}

/// Recursive-descent parser state.
struct Parser<'a> {
    s: &'a [char],
    pos: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<char> {
        self.s.get(self.pos).copied()
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.peek()?;
        self.pos += 1;
        Some(c)
    }

    fn skip_ws(&mut self) {
        while matches!(self.peek(), Some(' ' | '\t' | '\n' | '\r' | '\x0c')) {
            self.pos += 1;
        }
    }

    fn unexpected(&self, wanted: &'static str) -> LiteralError {
        match self.peek() {
            None => LiteralError::Ended { wanted },
            Some(found) => LiteralError::Unexpected {
                wanted,
                found,
                at: self.pos,
            },
        }
    }

    fn value(&mut self, depth: usize) -> Result<Value, LiteralError> {
        if depth > MAX_NESTING {
            return Err(LiteralError::TooDeep);
        }
        self.skip_ws();
        match self.peek() {
            Some(q @ ('\'' | '"')) => self.string(q),
            Some('(') => {
                let (items, trailing_comma) = self.sequence(')', "',' or ')'", depth)?;
                // `(x)` is just a parenthesised `x`; `(x,)` and `()` are tuples.
                if items.len() == 1 && !trailing_comma {
                    Ok(items.into_iter().next().unwrap_or(Value::None))
                } else {
                    Ok(Value::Tuple(items))
                }
            }
            Some('[') => Ok(Value::List(self.sequence(']', "',' or ']'", depth)?.0)),
            Some('{') => self.dict(depth),
            Some(c) if c == '-' || c == '+' || c.is_ascii_digit() => self.int(),
            Some(c) if c.is_alphabetic() || c == '_' => {
                let start = self.pos;
                while matches!(self.peek(), Some(c) if c.is_alphanumeric() || c == '_') {
                    self.pos += 1;
                }
                let word: String = self.s[start..self.pos].iter().collect();
                match word.as_str() {
                    "True" => Ok(Value::Bool(true)),
                    "False" => Ok(Value::Bool(false)),
                    "None" => Ok(Value::None),
                    _ => Err(LiteralError::Name { word, at: start }),
                }
            }
            _ => Err(self.unexpected("a value")),
        }
    }

    /// Parses `open item, item, ... close` (the opening bracket is at `pos`); returns the items
    /// and whether a comma followed the last one. `after_item` names what may follow an item
    /// (`',' or 'close'`), for the error.
    fn sequence(
        &mut self,
        close: char,
        after_item: &'static str,
        depth: usize,
    ) -> Result<(Vec<Value>, bool), LiteralError> {
        self.pos += 1;
        let mut items = Vec::new();
        let mut trailing_comma = false;
        loop {
            self.skip_ws();
            if self.peek() == Some(close) {
                self.pos += 1;
                return Ok((items, trailing_comma));
            }
            items.push(self.value(depth + 1)?);
            self.skip_ws();
            match self.peek() {
                Some(',') => {
                    self.pos += 1;
                    trailing_comma = true;
                }
                Some(c) if c == close => {
                    self.pos += 1;
                    return Ok((items, false));
                }
                _ => return Err(self.unexpected(after_item)),
            }
        }
    }

    fn dict(&mut self, depth: usize) -> Result<Value, LiteralError> {
        self.pos += 1;
        let mut entries = Vec::new();
        loop {
            self.skip_ws();
            if self.peek() == Some('}') {
                self.pos += 1;
                return Ok(Value::Dict(entries));
            }
            let key = self.value(depth + 1)?;
            self.skip_ws();
            if self.peek() != Some(':') {
                return Err(self.unexpected("':'"));
            }
            self.pos += 1;
            let val = self.value(depth + 1)?;
            entries.push((key, val));
            self.skip_ws();
            match self.peek() {
                Some(',') => self.pos += 1,
                Some('}') => {
                    self.pos += 1;
                    return Ok(Value::Dict(entries));
                }
                _ => return Err(self.unexpected("',' or '}'")),
            }
        }
    }

    fn string(&mut self, quote: char) -> Result<Value, LiteralError> {
        let start = self.pos;
        self.pos += 1;
        let mut s = String::new();
        loop {
            match self.bump() {
                None | Some('\n') => {
                    return Err(LiteralError::UnterminatedString { at: start });
                }
                Some('\\') => match self.bump() {
                    None => {
                        return Err(LiteralError::UnterminatedString { at: start });
                    }
                    Some('n') => s.push('\n'),
                    Some('t') => s.push('\t'),
                    Some('r') => s.push('\r'),
                    Some('0') => s.push('\0'),
                    Some(c @ ('\\' | '\'' | '"')) => s.push(c),
                    Some('\n') => {}
                    Some(c) => {
                        s.push('\\');
                        s.push(c);
                    }
                },
                Some(c) if c == quote => return Ok(Value::Str(s)),
                Some(c) => s.push(c),
            }
        }
    }

    fn int(&mut self) -> Result<Value, LiteralError> {
        let start = self.pos;
        let mut negative = false;
        while let Some(c @ ('-' | '+')) = self.peek() {
            negative ^= c == '-';
            self.pos += 1;
            self.skip_ws();
        }
        let digits_start = self.pos;
        while matches!(self.peek(), Some(c) if c.is_ascii_digit()) {
            self.pos += 1;
        }
        if self.pos == digits_start {
            return Err(self.unexpected("digits"));
        }
        let digits: String = self.s[digits_start..self.pos].iter().collect();
        // Python 2 wrote long integers as `3L`.
        if matches!(self.peek(), Some('L' | 'l')) {
            self.pos += 1;
        }
        if matches!(self.peek(), Some(c) if c.is_alphanumeric() || c == '.' || c == '_') {
            return Err(LiteralError::Number { at: start });
        }
        Ok(Value::Int(if negative {
            format!("-{digits}")
        } else {
            digits
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array, ArrayD, IxDyn};

    // Fixtures written by numpy 2.4.6 with `np.save` (generated once, pasted here).

    /// np.save of np.array([[1+2j, -0.5+0j, 3.25-1j], [0, 1e-300j, -7+8j]]) ('<c16', (2, 3)).
    const FIXTURE_C16_2X3: &[u8] = b"\
        \x93NUMPY\x01\x00v\x00{'descr': '<c16', 'fortran_order': False, 'shape': (2, 3), }                                                         \n\
        \x00\x00\x00\x00\x00\x00\xf0?\x00\x00\x00\x00\x00\x00\x00@\x00\x00\x00\x00\x00\
        \x00\xe0\xbf\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\n@\x00\x00\
        \x00\x00\x00\x00\xf0\xbf\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\
        \x00\x00\x00\x00\x00\x00\x00\x00\x00\x00Y\xf3\xf8\xc2\x1fn\xa5\x01\x00\x00\x00\
        \x00\x00\x00\x1c\xc0\x00\x00\x00\x00\x00\x00 @";
    /// np.save of np.array([0.0, 1.5, -2.0, 1e10]) ('<f8', (4,)).
    const FIXTURE_F64_4: &[u8] = b"\
        \x93NUMPY\x01\x00v\x00{'descr': '<f8', 'fortran_order': False, 'shape': (4,), }                                                            \n\
        \x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\xf8?\x00\x00\x00\x00\
        \x00\x00\x00\xc0\x00\x00\x00 _\xa0\x02B";
    /// np.save of np.asfortranarray(np.arange(6, dtype='>f4').reshape(2, 3)).
    const FIXTURE_F4_BE_FORTRAN_2X3: &[u8] = b"\
        \x93NUMPY\x01\x00v\x00{'descr': '>f4', 'fortran_order': True, 'shape': (2, 3), }                                                           \n\
        \x00\x00\x00\x00@@\x00\x00?\x80\x00\x00@\x80\x00\x00@\x00\x00\x00@\xa0\x00\x00";
    /// np.save of np.array(1.5-2j, dtype='<c8') (rank 0).
    const FIXTURE_C8_SCALAR: &[u8] = b"\
        \x93NUMPY\x01\x00v\x00{'descr': '<c8', 'fortran_order': False, 'shape': (), }                                                              \n\
        \x00\x00\xc0?\x00\x00\x00\xc0";

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    /// Builds an NPY file by hand: the given version and header text, padded like NumPy.
    fn npy(major: u8, header: &str, data: &[u8]) -> Vec<u8> {
        let len_size = if major == 1 { 2 } else { 4 };
        let mut h = header.as_bytes().to_vec();
        while !(8 + len_size + h.len() + 1).is_multiple_of(64) {
            h.push(b' ');
        }
        h.push(b'\n');
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&[major, 0]);
        if major == 1 {
            out.extend_from_slice(&(h.len() as u16).to_le_bytes());
        } else {
            out.extend_from_slice(&(h.len() as u32).to_le_bytes());
        }
        out.extend_from_slice(&h);
        out.extend_from_slice(data);
        out
    }

    fn header(descr: &str, fortran: bool, shape: &[usize]) -> String {
        let dims: Vec<String> = shape.iter().map(|d| format!("{d},")).collect();
        let f = if fortran { "True" } else { "False" };
        format!(
            "{{'descr': '{descr}', 'fortran_order': {f}, 'shape': ({}), }}",
            dims.join(" ")
        )
    }

    /// Encodes values in the given dtype and byte order (real dtypes take the real parts).
    fn encode(values: &[Complex64], dtype: NpyDtype, little: bool) -> Vec<u8> {
        let mut out = Vec::new();
        for z in values {
            for (i, x) in [z.re, z.im].into_iter().enumerate() {
                let is_complex = matches!(dtype, NpyDtype::Complex64 | NpyDtype::Complex128);
                if i == 1 && !is_complex {
                    continue;
                }
                match (dtype, little) {
                    (NpyDtype::Complex128 | NpyDtype::Float64, true) => {
                        out.extend_from_slice(&x.to_le_bytes())
                    }
                    (NpyDtype::Complex128 | NpyDtype::Float64, false) => {
                        out.extend_from_slice(&x.to_be_bytes())
                    }
                    (_, true) => out.extend_from_slice(&(x as f32).to_le_bytes()),
                    (_, false) => out.extend_from_slice(&(x as f32).to_be_bytes()),
                }
            }
        }
        out
    }

    /// Values exactly representable in f32.
    fn sample(n: usize) -> Vec<Complex64> {
        (0..n)
            .map(|i| c(i as f64 * 0.5 - 3.0, 100.0 - i as f64 * 0.25))
            .collect()
    }

    fn err(bytes: &[u8]) -> String {
        match parse_complex(bytes, "x.npy") {
            Ok((a, _)) => panic!("expected an error, got an array of shape {:?}", a.shape()),
            Err(e) => e.to_string(),
        }
    }

    fn assert_err(bytes: &[u8], needles: &[&str]) {
        let msg = err(bytes);
        assert!(
            msg.starts_with("x.npy: "),
            "message does not name the file: {msg}"
        );
        for n in needles {
            assert!(msg.contains(n), "message {msg:?} does not contain {n:?}");
        }
    }

    const SHAPES: [&[usize]; 4] = [&[], &[3], &[2, 3], &[2, 3, 4]];

    #[test]
    fn npy_round_trip_complex128_rank_0_to_3() {
        for shape in SHAPES {
            let n = shape.iter().product();
            let a = ArrayD::from_shape_vec(IxDyn(shape), sample(n)).unwrap();
            let bytes = to_bytes_complex128(&a.view());
            let (b, dtype) = parse_complex(&bytes, "t.npy").unwrap();
            assert_eq!(dtype, NpyDtype::Complex128);
            assert_eq!(a, b, "shape {shape:?}");
        }
    }

    #[test]
    fn npy_round_trip_f64_rank_0_to_3() {
        for shape in SHAPES {
            let n = shape.iter().product();
            let vals: Vec<f64> = (0..n).map(|i| i as f64 * 1.25 - 7.0).collect();
            let a = ArrayD::from_shape_vec(IxDyn(shape), vals).unwrap();
            let bytes = to_bytes_f64(&a.view());
            let (b, dtype) = parse_complex(&bytes, "t.npy").unwrap();
            assert_eq!(dtype, NpyDtype::Float64);
            assert_eq!(a.map(|&x| c(x, 0.0)), b, "shape {shape:?}");
        }
    }

    #[test]
    fn npy_every_dtype_both_byte_orders_rank_0_to_3() {
        let dtypes = [
            (NpyDtype::Complex64, "c8"),
            (NpyDtype::Complex128, "c16"),
            (NpyDtype::Float32, "f4"),
            (NpyDtype::Float64, "f8"),
        ];
        for (dtype, code) in dtypes {
            for (little, order) in [(true, '<'), (false, '>')] {
                for shape in SHAPES {
                    let n = shape.iter().product();
                    let vals = sample(n);
                    let h = header(&format!("{order}{code}"), false, shape);
                    let bytes = npy(1, &h, &encode(&vals, dtype, little));
                    let (a, got) = parse_complex(&bytes, "t.npy").unwrap();
                    assert_eq!(got, dtype);
                    assert_eq!(a.shape(), shape);
                    let is_complex = matches!(dtype, NpyDtype::Complex64 | NpyDtype::Complex128);
                    let want: Vec<Complex64> = vals
                        .iter()
                        .map(|z| if is_complex { *z } else { c(z.re, 0.0) })
                        .collect();
                    assert_eq!(a.iter().copied().collect::<Vec<_>>(), want, "{h}");
                }
            }
        }
    }

    #[test]
    fn npy_native_and_not_applicable_byte_order_markers() {
        let vals = sample(2);
        let native = cfg!(target_endian = "little");
        for descr in ["=f8", "|f8", "f8"] {
            let h = header(descr, false, &[2]);
            let (a, _) =
                parse_complex(&npy(1, &h, &encode(&vals, NpyDtype::Float64, native)), "t").unwrap();
            assert_eq!(a[[1]], c(vals[1].re, 0.0), "{descr}");
        }
    }

    #[test]
    fn npy_fortran_order_maps_elements() {
        // Fortran order: element (i, j, k) of shape (2, 3, 4) is at i + 2*j + 6*k.
        let data: Vec<Complex64> = (0..24).map(|i| c(i as f64, -(i as f64))).collect();
        let h = header("<c16", true, &[2, 3, 4]);
        let (a, _) =
            parse_complex(&npy(1, &h, &encode(&data, NpyDtype::Complex128, true)), "t").unwrap();
        assert_eq!(a.shape(), &[2, 3, 4]);
        assert!(a.is_standard_layout());
        for i in 0..2 {
            for j in 0..3 {
                for k in 0..4 {
                    assert_eq!(a[[i, j, k]], data[i + 2 * j + 6 * k]);
                }
            }
        }
        // Rank 2, real, big endian.
        let h = header(">f8", true, &[2, 3]);
        let vals = sample(6);
        let (a, _) =
            parse_complex(&npy(1, &h, &encode(&vals, NpyDtype::Float64, false)), "t").unwrap();
        assert!(a.is_standard_layout());
        assert_eq!(a[[1, 0]].re, vals[1].re);
        assert_eq!(a[[0, 1]].re, vals[2].re);
        assert_eq!(a[[1, 2]].re, vals[5].re);
    }

    #[test]
    fn npy_version_2_and_3_headers() {
        let vals = sample(6);
        let data = encode(&vals, NpyDtype::Complex128, true);
        let h = header("<c16", false, &[2, 3]);
        let (a, _) = parse_complex(&npy(2, &h, &data), "t").unwrap();
        assert_eq!(a.shape(), &[2, 3]);
        assert_eq!(a[[1, 2]], vals[5]);
        let (a, _) = parse_complex(&npy(3, &h, &data), "t").unwrap();
        assert_eq!(a[[1, 2]], vals[5]);
    }

    #[test]
    fn npy_header_literal_variants() {
        let data = encode(&sample(6), NpyDtype::Float64, true);
        for h in [
            "{'shape': (2, 3), 'fortran_order': False, 'descr': '<f8'}",
            "{ 'fortran_order' : False ,\n 'shape':(2,3,),'descr':\"<f8\" , }",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (2L, 3L), }",
            "  {'descr': '<f8','fortran_order':False,'shape':( 2 , 3 )}\t\r\n",
            "{'descr': '<f8', 'fortran_order': False, 'shape': ((2), +3), }",
        ] {
            let (a, _) =
                parse_complex(&npy(1, h, &data), "t").unwrap_or_else(|e| panic!("{h}: {e}"));
            assert_eq!(a.shape(), &[2, 3], "{h}");
        }
        // Latin-1 in a v1 header string and UTF-8 in a v3 header are decoded (and rejected as
        // dtypes, not as encoding errors).
        let mut latin1 = npy(
            1,
            "{'descr': '<f\u{e9}', 'fortran_order': False, 'shape': ()}",
            &[],
        );
        let pos = latin1.windows(2).position(|w| w == [0xc3, 0xa9]).unwrap();
        latin1.splice(pos..pos + 3, [0xe9, b'\'', b' ']);
        assert_err(&latin1, &["unsupported dtype '<f\u{e9}'"]);
        let utf8 = npy(
            3,
            "{'descr': '<f\u{e9}', 'fortran_order': False, 'shape': ()}",
            &[],
        );
        assert_err(&utf8, &["unsupported dtype '<f\u{e9}'"]);
    }

    #[test]
    fn npy_zero_size_arrays_parse() {
        for shape in [&[0usize][..], &[3, 0], &[0, 4, 5]] {
            let h = header("<c16", false, shape);
            let (a, _) = parse_complex(&npy(1, &h, &[]), "t").unwrap();
            assert_eq!(a.shape(), shape);
            assert_eq!(a.len(), 0);
        }
        // A huge axis next to a zero one is fine: no data is needed.
        let big = 1usize << 62;
        let h = header("<f8", false, &[0, big]);
        let (a, _) = parse_complex(&npy(1, &h, &[]), "t").unwrap();
        assert_eq!(a.shape(), &[0, big]);
        // Zero-size arrays also round trip through the writer.
        let a = ArrayD::<f64>::zeros(IxDyn(&[2, 0]));
        let (b, _) = parse_complex(&to_bytes_f64(&a.view()), "t").unwrap();
        assert_eq!(b.shape(), &[2, 0]);
    }

    #[test]
    fn npy_fixtures_from_numpy() {
        // Byte-exact: our writer produces exactly what np.save wrote.
        let a = Array::from_shape_vec(
            (2, 3),
            vec![
                c(1.0, 2.0),
                c(-0.5, 0.0),
                c(3.25, -1.0),
                c(0.0, 0.0),
                c(0.0, 1e-300),
                c(-7.0, 8.0),
            ],
        )
        .unwrap()
        .into_dyn();
        assert_eq!(FIXTURE_C16_2X3.len(), 128 + 6 * 16);
        assert_eq!(to_bytes_complex128(&a.view()), FIXTURE_C16_2X3);
        let (b, dtype) = parse_complex(FIXTURE_C16_2X3, "fixture").unwrap();
        assert_eq!((b, dtype), (a, NpyDtype::Complex128));

        let f = Array::from_vec(vec![0.0, 1.5, -2.0, 1e10]).into_dyn();
        assert_eq!(to_bytes_f64(&f.view()), FIXTURE_F64_4);
        let (b, dtype) = parse_complex(FIXTURE_F64_4, "fixture").unwrap();
        assert_eq!(dtype, NpyDtype::Float64);
        assert_eq!(b, f.map(|&x| c(x, 0.0)));

        // numpy's own Fortran-order, big-endian output: logical arange(6).reshape(2, 3).
        let (b, dtype) = parse_complex(FIXTURE_F4_BE_FORTRAN_2X3, "fixture").unwrap();
        assert_eq!(dtype, NpyDtype::Float32);
        let want = Array::from_shape_fn((2, 3), |(i, j)| c((3 * i + j) as f64, 0.0)).into_dyn();
        assert_eq!(b, want);
        assert!(b.is_standard_layout());

        let (b, dtype) = parse_complex(FIXTURE_C8_SCALAR, "fixture").unwrap();
        assert_eq!(dtype, NpyDtype::Complex64);
        assert_eq!(b.shape(), &[] as &[usize]);
        assert_eq!(b[[]], c(1.5, -2.0));
    }

    #[test]
    fn npy_writer_header_layout() {
        for shape in SHAPES {
            let a = ArrayD::<f64>::zeros(IxDyn(shape));
            let bytes = to_bytes_f64(&a.view());
            assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
            let hlen = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
            assert_eq!((10 + hlen) % 64, 0);
            assert_eq!(bytes[10 + hlen - 1], b'\n');
            assert_eq!(bytes.len(), 10 + hlen + 8 * a.len());
        }
        // A non-contiguous view is written in logical C order.
        let a = Array::from_shape_fn((3, 2), |(i, j)| c(i as f64, j as f64)).into_dyn();
        let t = a.t();
        let (b, _) = parse_complex(&to_bytes_complex128(&t), "t").unwrap();
        assert_eq!(b, t.to_owned());
    }

    #[test]
    fn npy_writer_falls_back_to_version_2_for_huge_headers() {
        let shape = vec![1usize; 25_000];
        let a = ArrayD::from_elem(IxDyn(&shape), c(4.0, 5.0));
        let bytes = to_bytes_complex128(&a.view());
        assert_eq!(&bytes[..8], b"\x93NUMPY\x02\x00");
        let hlen = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize;
        assert_eq!((12 + hlen) % 64, 0);
        let (b, _) = parse_complex(&bytes, "t").unwrap();
        assert_eq!(b.shape(), &shape[..]);
        assert_eq!(b.iter().next(), Some(&c(4.0, 5.0)));
    }

    #[test]
    fn npy_rejects_bad_magic() {
        for bytes in [
            &b""[..],
            b"\x93NUM",
            b"\x93NUMPX\x01\x00",
            b"PK\x03\x04 not npy at all",
        ] {
            assert_err(bytes, &["not an NPY file (bad magic)"]);
        }
    }

    #[test]
    fn npy_rejects_unknown_version() {
        let mut bytes = npy(1, &header("<f8", false, &[]), &[0; 8]);
        for (major, minor) in [(4, 0), (0, 0), (1, 1), (255, 255)] {
            bytes[6] = major;
            bytes[7] = minor;
            assert_err(
                &bytes,
                &[
                    &format!("unsupported NPY format version {major}.{minor}"),
                    "accepted: 1.0, 2.0, 3.0",
                ],
            );
        }
    }

    #[test]
    fn npy_rejects_truncated_header() {
        assert_err(b"\x93NUMPY\x01", &["truncated header", "version field"]);
        assert_err(
            b"\x93NUMPY\x01\x00\x10",
            &["truncated header", "2-byte header length field"],
        );
        assert_err(
            b"\x93NUMPY\x02\x00\x10\x00",
            &["truncated header", "4-byte header length field"],
        );
        // Header length beyond the end of the file.
        let mut bytes = npy(1, &header("<f8", false, &[]), &[]);
        bytes[8..10].copy_from_slice(&1000u16.to_le_bytes());
        assert_err(
            &bytes,
            &[
                "truncated header",
                "says 1000 bytes but only 118 bytes follow",
            ],
        );
        let mut bytes = npy(2, &header("<f8", false, &[]), &[]);
        bytes[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
        assert_err(&bytes, &["truncated header", "4294967295 bytes"]);
    }

    #[test]
    fn npy_rejects_malformed_dict() {
        let cases = [
            ("[1, 2]", "header is not a dictionary: [1, 2]"),
            ("'descr'", "header is not a dictionary"),
            ("", "header ends where a value was expected"),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': ()",
                "header ends where",
            ),
            (
                "{'descr': '<f8' 'fortran_order': False}",
                "expected ',' or '}'",
            ),
            ("{'descr' '<f8'}", "expected ':'"),
            (
                "{'descr': '<f8, 'fortran_order': False, 'shape': ()}",
                "expected ',' or '}'",
            ),
            ("{'descr': '<f8}", "unterminated string"),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': ()} x",
                "after the dictionary",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (3.0,)}",
                "unsupported number",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (0x3,)}",
                "unsupported number",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': (,)}",
                "expected a value",
            ),
            (
                "{'descr': '<f8', 'fortran_order': false, 'shape': ()}",
                "unexpected name 'false'",
            ),
            (
                "{'descr': '<f8', 'fortran_order': 0, 'shape': ()}",
                "must be True or False, got 0",
            ),
            (
                "{'descr': '<f8', 'descr': '<f8', 'fortran_order': False, 'shape': ()}",
                "duplicate key 'descr'",
            ),
            (
                "{'descr': '<f8', 'fortran_order': False, 'shape': ()}\0",
                "after the dictionary",
            ),
        ];
        for (h, needle) in cases {
            assert_err(
                &npy(1, h, &[0; 8]),
                &["malformed header", needle, "expected a Python dict literal"],
            );
        }
        // Invalid UTF-8 in a version 3.0 header.
        let mut bytes = npy(
            3,
            "{'descr': '<f8', 'fortran_order': False, 'shape': ()}",
            &[0; 8],
        );
        bytes[14] = 0xff;
        assert_err(&bytes, &["malformed header", "not valid UTF-8"]);
        // Deep nesting is an error, not a stack overflow.
        let deep = format!(
            "{{'descr': {}1{}}}",
            "[".repeat(100_000),
            "]".repeat(100_000)
        );
        assert_err(
            &npy(2, &deep, &[]),
            &["malformed header", "nested more than"],
        );
    }

    /// Every [`LiteralError`] in full, as the parser's messages read when they were strings.
    #[test]
    fn literal_error_messages() {
        let deep = "[".repeat(40);
        let cases = [
            (
                "{} x",
                "unexpected character 'x' after the dictionary at character 3",
            ),
            (
                "{}\u{1}",
                "unexpected character '\\u{1}' after the dictionary at character 2",
            ),
            ("", "header ends where a value was expected"),
            (
                "{'a' 1}",
                "expected ':' but found character '1' at character 5",
            ),
            (
                "(1 2)",
                "expected ',' or ')' but found character '2' at character 3",
            ),
            (
                "[1 2]",
                "expected ',' or ']' but found character '2' at character 3",
            ),
            (
                "{'a': 1 2}",
                "expected ',' or '}' but found character '2' at character 8",
            ),
            (
                "{'a': -}",
                "expected digits but found character '}' at character 7",
            ),
            (&deep, "values nested more than 32 deep"),
            ("{'a': nope}", "unexpected name 'nope' at character 6"),
            ("{'a': 'b", "unterminated string starting at character 6"),
            ("{'a': 'b\\", "unterminated string starting at character 6"),
            (
                "{'a': 1.5}",
                "unsupported number literal at character 6; only decimal integers are accepted",
            ),
        ];
        for (text, message) in cases {
            assert_eq!(
                parse_literal(text).unwrap_err().to_string(),
                message,
                "{text:?}"
            );
        }
    }

    #[test]
    fn npy_rejects_missing_and_unexpected_keys() {
        let data = [0u8; 8];
        for (h, key) in [
            ("{'fortran_order': False, 'shape': ()}", "descr"),
            ("{'descr': '<f8', 'shape': ()}", "fortran_order"),
            ("{'descr': '<f8', 'fortran_order': False}", "shape"),
            ("{}", "descr"),
        ] {
            assert_err(
                &npy(1, h, &data),
                &[
                    &format!("missing key '{key}'"),
                    "required keys: 'descr', 'fortran_order', 'shape'",
                ],
            );
        }
        let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (), 'extra': 1}";
        assert_err(
            &npy(1, h, &data),
            &["unexpected key 'extra'", "accepted keys"],
        );
        let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (), 3: 1}";
        assert_err(&npy(1, h, &data), &["unexpected key 3"]);
    }

    #[test]
    fn npy_rejects_unsupported_dtypes() {
        let accepted = "accepted: complex64 ('<c8'), complex128 ('<c16'), float32 ('<f4'), \
                        float64 ('<f8') (little or big endian)";
        for descr in [
            "'<i8'", "'|b1'", "'|O'", "'<U3'", "'|S3'", "'<f2'", "'<c32'", "'<i4'", "'|u1'",
            "'<M8[s]'",
        ] {
            let h = format!("{{'descr': {descr}, 'fortran_order': False, 'shape': ()}}");
            assert_err(
                &npy(1, &h, &[0; 8]),
                &[&format!("unsupported dtype {descr}; "), accepted],
            );
        }
        let msg = err(&npy(
            1,
            "{'descr': '<i8', 'fortran_order': False, 'shape': (3,)}",
            &[0; 24],
        ));
        assert_eq!(msg, format!("x.npy: unsupported dtype '<i8'; {accepted}"));
        let h = "{'descr': [('a', '<f8'), ('b', '<i4')], 'fortran_order': False, 'shape': ()}";
        assert_err(
            &npy(1, h, &[0; 12]),
            &["unsupported dtype [('a', '<f8'), ('b', '<i4')] (structured)"],
        );
        let h = "{'descr': None, 'fortran_order': False, 'shape': ()}";
        assert_err(&npy(1, h, &[]), &["unsupported dtype None"]);
    }

    #[test]
    fn npy_rejects_bad_shapes() {
        let cases = [
            ("(-1,)", "negative dimension -1"),
            ("(2, -3)", "negative dimension -3"),
            ("[2, 3]", "not a tuple"),
            ("3", "not a tuple"),
            ("(2, '3')", "entry '3' is not an integer"),
            ("(True,)", "entry True is not an integer"),
            ("(1099511627776, 1099511627776)", "element count overflows"),
            (
                "(4294967296, 4294967296, 4294967296, 0)",
                "element count overflows",
            ),
            (
                "(99999999999999999999999999,)",
                "dimension 99999999999999999999999999 is too large",
            ),
            ("(9223372036854775808,)", "too large"),
        ];
        for (shape, needle) in cases {
            let h = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}}}");
            assert_err(
                &npy(1, &h, &[0; 8]),
                &["invalid shape", needle, "non-negative integers"],
            );
        }
        // Fits in isize as a count, but not in bytes.
        let h = "{'descr': '<c16', 'fortran_order': False, 'shape': (4611686018427387904,)}";
        assert_err(
            &npy(1, h, &[0; 16]),
            &["invalid shape", "overflow the address space"],
        );
        // `-0` is zero, not negative.
        let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (-0,)}";
        assert_eq!(parse_complex(&npy(1, h, &[]), "t").unwrap().0.len(), 0);
    }

    #[test]
    fn npy_rejects_truncated_and_trailing_data() {
        let h = header("<c16", false, &[1024]);
        let msg = err(&npy(1, &h, &[0; 100]));
        assert_eq!(
            msg,
            "x.npy: truncated: header says 1024 elements of 16 bytes but 100 bytes of data follow"
        );
        // A huge declared shape with little data is rejected without allocating for the shape.
        let h = header("<f4", false, &[1 << 40, 1 << 20]);
        assert_err(
            &npy(1, &h, &[0; 64]),
            &["truncated: header says 1152921504606846976 elements"],
        );
        let h = header("<f8", false, &[2]);
        assert_err(
            &npy(1, &h, &[0; 17]),
            &[
                "trailing data",
                "2 elements of 8 bytes (16 bytes) but 17 bytes of data follow",
                "not accepted",
            ],
        );
        let h = header("<f8", false, &[0]);
        assert_err(&npy(1, &h, &[0; 1]), &["trailing data", "0 elements"]);
    }

    #[test]
    fn npy_never_panics_on_corrupted_input() {
        let a = Array::from_shape_fn((2, 3), |(i, j)| c(i as f64, j as f64)).into_dyn();
        let good = to_bytes_complex128(&a.view());
        // Every prefix.
        for n in 0..good.len() {
            assert!(parse_complex(&good[..n], "t").is_err());
        }
        // Deterministic random byte flips in the preamble and header.
        let mut rng = nlos_core::math::rng::SplitMix64::new(0x9e37_79b9_7f4a_7c15);
        let mut next = || rng.next_u64();
        for _ in 0..20_000 {
            let mut bytes = good.clone();
            for _ in 0..(next() % 4 + 1) {
                let pos = (next() % 128) as usize;
                bytes[pos] = next() as u8;
            }
            let _ = parse_complex(&bytes, "t");
        }
        // Random garbage after a valid preamble.
        for len in 0..300 {
            let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
            bytes.extend((0..len).map(|_| next() as u8));
            let _ = parse_complex(&bytes, "t");
        }
    }

    /// A scratch directory, uniquely named and removed on drop, also when a test panics.
    struct TempDir(tempfile::TempDir);

    impl TempDir {
        fn new(tag: &str) -> TempDir {
            let dir = tempfile::Builder::new()
                .prefix(&format!("nlos-npy-{tag}-"))
                .tempdir()
                .unwrap();
            TempDir(dir)
        }

        fn path(&self) -> &Path {
            self.0.path()
        }

        fn entries(&self) -> Vec<String> {
            let mut v: Vec<String> = fs::read_dir(self.path())
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        }
    }

    #[test]
    fn npy_write_and_read_files() {
        let dir = TempDir::new("rw");
        let a =
            Array::from_shape_fn((2, 2, 3), |(i, j, k)| c(i as f64, (j * 3 + k) as f64)).into_dyn();
        let p = dir.path().join("a.npy");
        write_complex128(&p, &a.view()).unwrap();
        assert_eq!(read_complex(&p).unwrap(), (a.clone(), NpyDtype::Complex128));
        // Overwrites atomically and leaves no temporary files behind.
        let f = Array::from_vec(vec![1.0, 2.0]).into_dyn();
        write_f64(&p, &f.view()).unwrap();
        assert_eq!(read_complex(&p).unwrap().0, f.map(|&x| c(x, 0.0)));
        assert_eq!(dir.entries(), vec!["a.npy".to_string()]);
    }

    #[test]
    fn npy_write_errors_leave_target_untouched() {
        let dir = TempDir::new("err");
        let a = ArrayD::<f64>::zeros(IxDyn(&[2]));
        // Missing directory: an I/O error naming the path.
        let p = dir.path().join("missing").join("a.npy");
        let msg = write_f64(&p, &a.view()).unwrap_err().to_string();
        assert!(
            msg.contains(&p.display().to_string()) && msg.contains("cannot write"),
            "{msg}"
        );
        // Target is a non-empty directory: the rename fails, the directory survives, and the
        // temporary file is cleaned up.
        let target = dir.path().join("out.npy");
        fs::create_dir(&target).unwrap();
        fs::write(target.join("keep"), b"x").unwrap();
        assert!(write_f64(&target, &a.view()).is_err());
        assert!(target.join("keep").is_file());
        assert_eq!(dir.entries(), vec!["out.npy".to_string()]);
        // No file name at all.
        assert!(write_atomic(Path::new("/"), b"x").is_err());
    }

    /// Views that are not in C order (transposed, strided) are written in logical C order, and
    /// a non-finite element is refused with its logical index, whichever the memory order.
    #[test]
    fn npy_writes_views_in_c_order_and_names_the_bad_index() {
        let dir = TempDir::new("views");
        let a = Array::from_shape_fn((3, 4), |(i, j)| c(i as f64, j as f64 + 0.5));
        let p = dir.path().join("t.npy");
        for v in [a.t().into_dyn(), a.slice(ndarray::s![.., ..;2]).into_dyn()] {
            write_complex128(&p, &v).unwrap();
            assert_eq!(read_complex(&p).unwrap().0, v.to_owned());
        }
        for (i, j) in [(0, 0), (1, 3), (2, 1)] {
            let mut b = a.clone();
            b[[i, j]] = c(f64::NAN, 0.0);
            for (v, index) in [
                (b.view().into_dyn(), vec![i, j]),
                (b.t().into_dyn(), vec![j, i]),
            ] {
                let e = write_complex128(&p, &v).unwrap_err();
                match e {
                    NpyError::NonFinite { index: got, .. } => assert_eq!(got, index),
                    other => panic!("{other}"),
                }
            }
            let mut f = a.map(|z| z.re);
            f[[i, j]] = f64::INFINITY;
            let e = write_f64(&p, &f.t().into_dyn()).unwrap_err();
            assert!(matches!(e, NpyError::NonFinite { ref index, .. } if *index == vec![j, i]));
        }
    }

    #[test]
    fn npy_write_atomic_replaces_content() {
        let dir = TempDir::new("atomic");
        let p = dir.path().join("r.json");
        write_atomic(&p, b"first, longer content").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second");
        assert_eq!(dir.entries(), vec!["r.json".to_string()]);
    }

    #[test]
    fn npy_read_errors_name_the_path() {
        let dir = TempDir::new("read");
        let p = dir.path().join("nope.npy");
        let msg = read_complex(&p).unwrap_err().to_string();
        assert!(
            msg.starts_with(&format!("{}: cannot read: ", p.display())),
            "{msg}"
        );
        let q = dir.path().join("bad.npy");
        fs::write(&q, b"hello").unwrap();
        let msg = read_complex(&q).unwrap_err().to_string();
        assert_eq!(msg, format!("{}: not an NPY file (bad magic)", q.display()));
    }
}
