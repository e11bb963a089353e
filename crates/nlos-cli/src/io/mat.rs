//! MATLAB MAT v5 reader (numeric arrays, zlib-compressed elements).
//!
//! Reads Level 5 MAT-files (what MATLAB writes with `save -v6` / `-v7`, and `scipy.io.savemat`):
//! the 128-byte header (text, subsystem offset, version, endian indicator `IM` / `MI`), then data
//! elements, each an 8-byte tag (type, byte count) or a small element (byte count and type packed
//! in 4 bytes, data in the next 4), padded to 8 bytes. `miCOMPRESSED` elements are zlib streams
//! holding one element each.
//!
//! Every `miMATRIX` of a numeric class (double, single, int8 … uint64, logical) becomes a
//! [`MatVariable`] whose data ([`MatValues`]) is an array in MATLAB's logical index order: the
//! shape is the one MATLAB reports (`size(a)`, at least 2 axes) and element `[i, j, k]` is
//! MATLAB's `a(i+1, j+1, k+1)` (the column-major disk order is kept as the array's memory
//! layout, so no copy is made). The stored element type may be narrower than the class (MATLAB
//! stores doubles as `uint8`, `int16`, … when that is lossless): uint16 is kept as it is (photon
//! counts: a quarter of the memory of f64), int8, uint8, int16 and single become f32 (exact),
//! every other stored miType f64. int64 / uint64 values above 2^53 lose precision in f64.
//!
//! Not read: complex arrays (an error naming the variable: the NLOS captures are real counts),
//! sparse arrays, and cell / struct / object / char / function-handle variables, which are
//! skipped and listed in [`MatFile::skipped`] (an error only when asked for by name with
//! [`MatFile::get`]).
//!
//! MAT v7.3 files are HDF5 containers: they are detected (header text `MATLAB 7.3` or the HDF5
//! signature at byte 512) and refused with a message saying how to proceed.
//!
//! Malformed input never panics: every length is checked against the bytes present, element
//! counts against the declared dimensions, and a compressed element is inflated at most to the
//! size its inner tag declares (and at most [`MAX_INFLATE_RATIO`] times its compressed size).
//!
//! Format reference: MathWorks, "MAT-File Format" (matfile_format.pdf), chapter 1.

use std::borrow::Cow;
use std::fs;
use std::io::Read;
use std::path::Path;

use ndarray::{ArrayD, IxDyn, ShapeBuilder};
use rayon::prelude::*;

/// The HDF5 file signature (at byte 0 of an HDF5 file, at byte 512 of a MAT v7.3 file).
pub const HDF5_SIGNATURE: &[u8; 8] = b"\x89HDF\r\n\x1a\n";
/// zlib cannot compress better than about 1032:1, so a stream inflating to more is corrupt.
pub const MAX_INFLATE_RATIO: usize = 1032;
/// Most dimensions a variable may have (MATLAB has no limit, NLOS data has 2 to 7).
const MAX_DIMS: usize = 32;
/// Deepest `miCOMPRESSED` / `miMATRIX` nesting followed.
const MAX_NESTING: usize = 4;

// miTypes (MAT-File Format, table 1-1).
const MI_INT8: u32 = 1;
const MI_UINT8: u32 = 2;
const MI_INT16: u32 = 3;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_SINGLE: u32 = 7;
const MI_DOUBLE: u32 = 9;
const MI_INT64: u32 = 12;
const MI_UINT64: u32 = 13;
const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;

/// Everything that can go wrong reading a MAT file. Messages start with the file name.
#[derive(Debug, thiserror::Error)]
pub enum MatError {
    /// The file could not be read.
    #[error("{name}: cannot read: {source}")]
    Io {
        /// The file name used in messages.
        name: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not a well-formed MAT v5 file.
    #[error("{name}: malformed MAT v5 file: {detail}")]
    Malformed {
        /// The file name used in messages.
        name: String,
        /// What is wrong, with the byte offset where it helps.
        detail: String,
    },
    /// A MAT v7.3 (HDF5-based) file.
    #[error(
        "{name}: this is a MAT v7.3 file, which is an HDF5 container, not MAT v5; re-save it \
         in MATLAB with `save(name, vars..., '-v7')` (or read it with h5py and write NPY + JSON \
         sidecar)"
    )]
    V73 {
        /// The file name used in messages.
        name: String,
    },
    /// Something valid but outside what this reader handles (complex, sparse, …).
    #[error("{name}: unsupported MAT content: {detail}")]
    Unsupported {
        /// The file name used in messages.
        name: String,
        /// What is not supported.
        detail: String,
    },
    /// Reading would need more memory than the caller allows.
    #[error(
        "{name}: {what} needs about {needed_bytes} bytes to read, above the limit of \
         {limit_bytes} bytes"
    )]
    TooLarge {
        /// The file name used in messages.
        name: String,
        /// What would be allocated.
        what: String,
        /// Estimated bytes.
        needed_bytes: u64,
        /// The limit in bytes.
        limit_bytes: u64,
    },
    /// A variable asked for by name is absent or not numeric.
    #[error("{name}: variable '{var}' {detail}")]
    Variable {
        /// The file name used in messages.
        name: String,
        /// The variable name.
        var: String,
        /// Why it cannot be returned.
        detail: String,
    },
}

/// The MATLAB class of a numeric variable (`class(a)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatClass {
    /// `double`.
    Double,
    /// `single`.
    Single,
    /// `int8`.
    Int8,
    /// `uint8`.
    Uint8,
    /// `int16`.
    Int16,
    /// `uint16`.
    Uint16,
    /// `int32`.
    Int32,
    /// `uint32`.
    Uint32,
    /// `int64`.
    Int64,
    /// `uint64`.
    Uint64,
    /// `logical` (stored as uint8).
    Logical,
}

impl MatClass {
    /// MATLAB's name of the class.
    pub fn name(self) -> &'static str {
        match self {
            MatClass::Double => "double",
            MatClass::Single => "single",
            MatClass::Int8 => "int8",
            MatClass::Uint8 => "uint8",
            MatClass::Int16 => "int16",
            MatClass::Uint16 => "uint16",
            MatClass::Int32 => "int32",
            MatClass::Uint32 => "uint32",
            MatClass::Int64 => "int64",
            MatClass::Uint64 => "uint64",
            MatClass::Logical => "logical",
        }
    }
}

/// One numeric variable.
#[derive(Debug, Clone, PartialEq)]
pub struct MatVariable {
    /// The variable name.
    pub name: String,
    /// Its MATLAB class.
    pub class: MatClass,
    /// The values, in MATLAB's logical index order (see the module docs).
    pub data: MatValues,
}

/// A variable's values: uint16 as stored, f32 where the stored type converts exactly (int8,
/// uint8, int16, single), else f64. Either way [`MatValues::to_f64`] gives the values as f64.
#[derive(Debug, Clone, PartialEq)]
pub enum MatValues {
    /// Stored as uint16 (also for a variable of class double that MATLAB stored so).
    U16(ArrayD<u16>),
    /// Stored as single, int8, uint8 or int16.
    F32(ArrayD<f32>),
    /// Any other stored type.
    F64(ArrayD<f64>),
}

impl MatValues {
    /// The shape (MATLAB's `size(a)`).
    pub fn shape(&self) -> &[usize] {
        match self {
            MatValues::U16(a) => a.shape(),
            MatValues::F32(a) => a.shape(),
            MatValues::F64(a) => a.shape(),
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.shape().iter().product()
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes the values take (2, 4 or 8 per value).
    pub fn held_bytes(&self) -> u64 {
        let width = match self {
            MatValues::U16(_) => 2,
            MatValues::F32(_) => 4,
            MatValues::F64(_) => 8,
        };
        (self.len() as u64).saturating_mul(width)
    }

    /// The values as f64, in the same layout: borrowed when they are f64, else converted
    /// (exactly) into a new array.
    pub fn to_f64(&self) -> Cow<'_, ArrayD<f64>> {
        match self {
            MatValues::U16(a) => Cow::Owned(a.mapv(f64::from)),
            MatValues::F32(a) => Cow::Owned(a.mapv(f64::from)),
            MatValues::F64(a) => Cow::Borrowed(a),
        }
    }
}

/// The numeric variables of a MAT v5 file, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct MatFile {
    /// The descriptive header text (trailing spaces removed).
    pub header_text: String,
    /// The numeric variables read.
    pub variables: Vec<MatVariable>,
    /// Variables skipped, with the reason (e.g. `("s", "struct")`).
    pub skipped: Vec<(String, String)>,
}

impl MatFile {
    /// The numeric variable `var`, or an error saying it is missing (listing what the file
    /// holds) or why it was skipped. `name` is the file name used in messages.
    pub fn get(&self, var: &str, name: &str) -> Result<&MatVariable, MatError> {
        if let Some(v) = self.variables.iter().find(|v| v.name == var) {
            return Ok(v);
        }
        let present = self.variables.iter().map(|v| v.name.as_str());
        Err(not_read(var, name, present, &self.skipped))
    }

    /// The numeric variable `var` if present.
    pub fn find(&self, var: &str) -> Option<&MatVariable> {
        self.variables.iter().find(|v| v.name == var)
    }
}

/// The error for a variable `var` of file `name` that was not read: skipped (with why), or
/// missing among the numeric variables `present`.
fn not_read<'a>(
    var: &str,
    name: &str,
    present: impl Iterator<Item = &'a str>,
    skipped: &[(String, String)],
) -> MatError {
    let detail = if let Some((_, why)) = skipped.iter().find(|(n, _)| n == var) {
        format!("is a {why}, only numeric arrays are read")
    } else {
        let names: Vec<&str> = present.collect();
        format!(
            "is missing; numeric variables present: [{}]",
            names.join(", ")
        )
    };
    MatError::Variable {
        name: name.to_string(),
        var: var.to_string(),
        detail,
    }
}

/// True when `bytes` start like a MAT v5 / v7.3 file (header text `MATLAB 5.0 MAT-file` or
/// `MATLAB 7.3 MAT-file`).
pub fn looks_like_mat(bytes: &[u8]) -> bool {
    bytes.starts_with(b"MATLAB 5.0 MAT-file") || bytes.starts_with(b"MATLAB 7.3 MAT-file")
}

/// Reads every numeric variable of the MAT v5 file at `path`.
pub fn read_mat(path: &Path) -> Result<MatFile, MatError> {
    read_mat_limited(path, u64::MAX)
}

/// [`read_mat`] refusing ([`MatError::TooLarge`]) before allocating any decompressed element or
/// decoded (f64) variable larger than `max_bytes`.
pub fn read_mat_limited(path: &Path, max_bytes: u64) -> Result<MatFile, MatError> {
    let name = path.display().to_string();
    let io = |source| MatError::Io {
        name: name.clone(),
        source,
    };
    // Not a FIFO or device (reading one would block or never end), and the file's bytes
    // themselves count against the limit.
    let len = crate::io::capture::regular_file_len(path).map_err(io)?;
    if len > max_bytes {
        return Err(MatError::TooLarge {
            name: name.clone(),
            what: "the file's bytes".into(),
            needed_bytes: len,
            limit_bytes: max_bytes,
        });
    }
    let bytes = fs::read(path).map_err(io)?;
    parse_limited(&bytes, &name, max_bytes, bytes.len() as u64)
}

/// Same as [`read_mat`], from the bytes of a file; `name` is used in messages.
pub fn parse_mat(bytes: &[u8], name: &str) -> Result<MatFile, MatError> {
    parse_mat_limited(bytes, name, u64::MAX)
}

/// Same as [`read_mat_limited`], from the bytes of a file.
pub fn parse_mat_limited(bytes: &[u8], name: &str, max_bytes: u64) -> Result<MatFile, MatError> {
    parse_limited(bytes, name, max_bytes, 0)
}

/// [`parse_mat_limited`] with `held` bytes (the file's, when read from disk) already counted
/// against `max_bytes`.
fn parse_limited(bytes: &[u8], name: &str, max_bytes: u64, held: u64) -> Result<MatFile, MatError> {
    let malformed = |detail: String| MatError::Malformed {
        name: name.to_string(),
        detail,
    };
    let is_v73_text = bytes.starts_with(b"MATLAB 7.3");
    let hdf5_at_512 = bytes.get(512..520) == Some(&HDF5_SIGNATURE[..]);
    if is_v73_text || (hdf5_at_512 && bytes.starts_with(b"MATLAB")) {
        return Err(MatError::V73 {
            name: name.to_string(),
        });
    }
    if bytes.len() < 128 {
        return Err(malformed(format!(
            "{} bytes, shorter than the 128-byte header",
            bytes.len()
        )));
    }
    let little = match &bytes[126..128] {
        b"IM" => true,
        b"MI" => false,
        other => {
            return Err(malformed(format!(
                "bad endian indicator {other:?} at byte 126 (expected \"IM\" or \"MI\")"
            )));
        }
    };
    let rd = Reader { little };
    let version = rd.u16(&bytes[124..126]);
    if version != 0x0100 {
        return Err(malformed(format!(
            "header version 0x{version:04x}, expected 0x0100"
        )));
    }
    let header_text = String::from_utf8_lossy(&bytes[..116])
        .trim_end_matches([' ', '\0'])
        .to_string();

    let mut out = MatFile {
        header_text,
        variables: Vec::new(),
        skipped: Vec::new(),
    };
    let ctx = Ctx {
        name,
        rd,
        max_bytes,
        used: std::cell::Cell::new(held),
    };
    ctx.elements(&bytes[128..], 128, &mut out, 0)?;
    Ok(out)
}

/// Endian-aware integer / float decoding.
#[derive(Clone, Copy)]
struct Reader {
    little: bool,
}

impl Reader {
    fn u16(self, b: &[u8]) -> u16 {
        let a = [b[0], b[1]];
        if self.little {
            u16::from_le_bytes(a)
        } else {
            u16::from_be_bytes(a)
        }
    }

    fn u32(self, b: &[u8]) -> u32 {
        let a = [b[0], b[1], b[2], b[3]];
        if self.little {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        }
    }

    fn bytes8(self, b: &[u8]) -> [u8; 8] {
        let mut a = [0u8; 8];
        a.copy_from_slice(&b[..8]);
        if !self.little {
            a.reverse();
        }
        a
    }
}

/// One data element: its type, its payload and the offset just past it (padding included).
struct Element<'a> {
    mi_type: u32,
    data: &'a [u8],
    next: usize,
}

/// A `miMATRIX` payload's array header, of a variable of a class that is read.
struct ArrayHead {
    var: String,
    class: MatClass,
    /// As MATLAB reports them (`size(a)`).
    dims: Vec<usize>,
    /// Number of values (product of `dims`, checked).
    count: usize,
    /// Offset in the payload of the data element (the real part).
    data_at: usize,
}

/// The class of array-flags class code `code`, or what a variable of a class not read is.
fn class_of(code: u32, logical: bool) -> Result<MatClass, &'static str> {
    Ok(match code {
        6 => MatClass::Double,
        7 => MatClass::Single,
        8 => MatClass::Int8,
        9 if logical => MatClass::Logical,
        9 => MatClass::Uint8,
        10 => MatClass::Int16,
        11 => MatClass::Uint16,
        12 => MatClass::Int32,
        13 => MatClass::Uint32,
        14 => MatClass::Int64,
        15 => MatClass::Uint64,
        1 => return Err("cell array"),
        2 => return Err("struct"),
        3 => return Err("object"),
        4 => return Err("char array"),
        5 => return Err("sparse array"),
        16 => return Err("function handle"),
        _ => return Err("variable of unknown class"),
    })
}

/// The parsing context: file name for messages and byte order.
struct Ctx<'n> {
    name: &'n str,
    rd: Reader,
    /// Most bytes the file, the decompressed elements and the decoded variables may take
    /// together.
    max_bytes: u64,
    /// Bytes held now (file bytes, live decompressed elements, decoded variables).
    used: std::cell::Cell<u64>,
}

impl Ctx<'_> {
    /// Counts `needed_bytes` more as held, refusing when the total would exceed the limit.
    fn check_alloc(&self, what: String, needed_bytes: u64) -> Result<(), MatError> {
        let total = self.used.get().saturating_add(needed_bytes);
        if total > self.max_bytes {
            return Err(MatError::TooLarge {
                name: self.name.to_string(),
                what: format!(
                    "{what} ({needed_bytes} bytes, on top of {} bytes already held)",
                    self.used.get()
                ),
                needed_bytes: total,
                limit_bytes: self.max_bytes,
            });
        }
        self.used.set(total);
        Ok(())
    }

    /// Counts `bytes` as released.
    fn release(&self, bytes: u64) {
        self.used.set(self.used.get().saturating_sub(bytes));
    }

    fn malformed(&self, detail: String) -> MatError {
        MatError::Malformed {
            name: self.name.to_string(),
            detail,
        }
    }

    /// The element starting at `pos` of `buf`; `base` is `buf`'s offset in the file (for
    /// messages).
    fn element<'a>(&self, buf: &'a [u8], pos: usize, base: usize) -> Result<Element<'a>, MatError> {
        let at = base + pos;
        let tag = buf
            .get(pos..pos + 8)
            .filter(|_| pos.checked_add(8).is_some())
            .ok_or_else(|| {
                self.malformed(format!(
                    "truncated element tag at byte {at} ({} bytes left)",
                    buf.len().saturating_sub(pos)
                ))
            })?;
        let word = self.rd.u32(&tag[..4]);
        if word >> 16 != 0 {
            // Small data element: byte count in the upper half, data in the tag's last 4 bytes.
            let n = (word >> 16) as usize;
            if n > 4 {
                return Err(self.malformed(format!(
                    "small element at byte {at} claims {n} bytes (at most 4)"
                )));
            }
            return Ok(Element {
                mi_type: word & 0xffff,
                data: &tag[4..4 + n],
                next: pos + 8,
            });
        }
        let n = self.rd.u32(&tag[4..8]) as usize;
        let start = pos + 8;
        let left = buf.len() - start;
        if n > left {
            return Err(self.malformed(format!(
                "element at byte {at} (type {word}) declares {n} bytes but only {left} remain \
                 (truncated file?)"
            )));
        }
        let end = start + n;
        // Compressed elements are not padded; all others are padded to 8 bytes.
        let next = if word == MI_COMPRESSED {
            end
        } else {
            end.div_ceil(8).saturating_mul(8).min(buf.len())
        };
        Ok(Element {
            mi_type: word,
            data: &buf[start..end],
            next,
        })
    }

    /// Reads the top-level elements of `buf`.
    fn elements(
        &self,
        buf: &[u8],
        base: usize,
        out: &mut MatFile,
        depth: usize,
    ) -> Result<(), MatError> {
        let mut pos = 0;
        while pos < buf.len() {
            // Trailing zero padding after the last element is harmless.
            if buf[pos..].iter().all(|&b| b == 0) && buf.len() - pos < 8 {
                break;
            }
            let el = self.element(buf, pos, base)?;
            match el.mi_type {
                MI_COMPRESSED => {
                    if depth >= MAX_NESTING {
                        return Err(self.malformed("compressed elements nested too deep".into()));
                    }
                    let inflated = self.inflate(el.data, base + pos)?;
                    let held = inflated.len() as u64;
                    let r = self.elements(&inflated, 0, out, depth + 1);
                    drop(inflated);
                    self.release(held);
                    r?;
                }
                MI_MATRIX => self.matrix(el.data, base + pos + 8, out)?,
                // Other top-level element types carry no variables (MATLAB never writes them).
                _ => {}
            }
            pos = el.next;
        }
        Ok(())
    }

    /// Inflates a zlib stream, bounded by the inner tag's declared size.
    fn inflate(&self, data: &[u8], at: usize) -> Result<Vec<u8>, MatError> {
        let bad = |e: std::io::Error| {
            self.malformed(format!(
                "corrupt zlib stream in compressed element at byte {at}: {e}"
            ))
        };
        let ratio_cap = data
            .len()
            .saturating_mul(MAX_INFLATE_RATIO)
            .saturating_add(64);
        let mut dec = flate2::read::ZlibDecoder::new(data);
        let mut tag = [0u8; 8];
        dec.read_exact(&mut tag).map_err(bad)?;
        let word = self.rd.u32(&tag[..4]);
        let declared = if word >> 16 != 0 {
            0
        } else {
            self.rd.u32(&tag[4..8]) as usize
        };
        let want = declared.saturating_add(8);
        if want > ratio_cap {
            return Err(self.malformed(format!(
                "compressed element at byte {at} declares {declared} bytes, more than \
                 {MAX_INFLATE_RATIO}x its {} compressed bytes",
                data.len()
            )));
        }
        self.check_alloc(format!("the compressed element at byte {at}"), want as u64)?;
        // Inflate in bounded chunks into a buffer grown step by step (a stream that ends early
        // never gets the declared size allocated), never past the declared (and counted) size.
        let fail = |e: std::collections::TryReserveError| {
            self.release(want as u64);
            MatError::TooLarge {
                name: self.name.to_string(),
                what: format!("the compressed element at byte {at} ({e})"),
                needed_bytes: want as u64,
                limit_bytes: self.max_bytes,
            }
        };
        let mut out: Vec<u8> = Vec::new();
        out.try_reserve_exact(want.min(1 << 20)).map_err(fail)?;
        out.extend_from_slice(&tag);
        let mut chunk = vec![0u8; 1 << 16];
        while out.len() < want {
            let n = (want - out.len()).min(chunk.len());
            let got = match dec.read(&mut chunk[..n]) {
                Ok(g) => g,
                Err(e) => {
                    self.release(want as u64);
                    return Err(bad(e));
                }
            };
            if got == 0 {
                break;
            }
            if out.len() + got > out.capacity() {
                let grow = out.capacity().max(1 << 20).min(want - out.len());
                out.try_reserve_exact(grow.max(got)).map_err(fail)?;
            }
            out.extend_from_slice(&chunk[..got]);
        }
        if out.len() < want {
            self.release(want as u64);
            return Err(self.malformed(format!(
                "compressed element at byte {at} inflates to {} bytes, its tag declares {want}",
                out.len()
            )));
        }
        Ok(out)
    }

    /// Decodes one `miMATRIX` payload.
    fn matrix(&self, buf: &[u8], base: usize, out: &mut MatFile) -> Result<(), MatError> {
        if buf.is_empty() {
            return Ok(()); // empty matrix placeholder
        }
        let Some(head) = self.array_head(buf, base, &|e| e, &mut out.skipped)? else {
            return Ok(());
        };
        let ArrayHead {
            var,
            class,
            dims,
            count,
            data_at,
        } = head;
        // Counted at 8 bytes a value until the stored type is known; a variable held as
        // uint16 or f32 gives the difference back.
        let f64_bytes = (count as u64).saturating_mul(8);
        self.check_alloc(
            format!("variable '{var}' ({dims:?} values as f64)"),
            f64_bytes,
        )?;
        let real = self.element(buf, data_at, base)?;
        let shape = IxDyn(&dims).f();
        let bad_shape = |e: ndarray::ShapeError| self.malformed(format!("variable '{var}': {e}"));
        // Every stored uint16 is held as it is; int8, uint8, int16 and single exactly as f32.
        let data = match real.mi_type {
            MI_UINT16 => {
                // Read directly: through `decode`'s f64 it took the real capture's read from
                // 73.6-80.0 to 78.0-85.1 ms (3 runs of 7, interleaved). In parallel chunks, so
                // that the new array's pages are also first touched on every thread.
                self.value_size(real.mi_type, real.data.len(), count, &var)?;
                let mut values = vec![0u16; count];
                let pairs = real.data[..2 * count].par_chunks(2 << 16);
                let little = self.rd.little;
                values
                    .par_chunks_mut(1 << 16)
                    .zip(pairs)
                    .for_each(|(dst, src)| {
                        let bytes = dst.iter_mut().zip(src.chunks_exact(2));
                        if little {
                            bytes.for_each(|(v, b)| *v = u16::from_le_bytes([b[0], b[1]]));
                        } else {
                            bytes.for_each(|(v, b)| *v = u16::from_be_bytes([b[0], b[1]]));
                        }
                    });
                self.release(f64_bytes / 4 * 3);
                MatValues::U16(ArrayD::from_shape_vec(shape, values).map_err(bad_shape)?)
            }
            MI_INT8 | MI_UINT8 | MI_INT16 | MI_SINGLE => {
                let values = self.decode(real.mi_type, real.data, count, &var, |v| v as f32)?;
                self.release(f64_bytes / 2);
                MatValues::F32(ArrayD::from_shape_vec(shape, values).map_err(bad_shape)?)
            }
            _ => {
                let values = self.decode(real.mi_type, real.data, count, &var, |v| v)?;
                MatValues::F64(ArrayD::from_shape_vec(shape, values).map_err(bad_shape)?)
            }
        };
        out.variables.push(MatVariable {
            name: var,
            class,
            data,
        });
        Ok(())
    }

    /// The array header at the start of a `miMATRIX` payload `buf` (at byte `base` of the
    /// file): array flags, dimensions and name, checked. `None` for a variable of a class that
    /// is not read, recorded in `skipped` with what it is. `element_error` rewrites the errors
    /// of the element reads (the header scan's, for a payload it holds only the start of).
    fn array_head(
        &self,
        buf: &[u8],
        base: usize,
        element_error: &dyn Fn(MatError) -> MatError,
        skipped: &mut Vec<(String, String)>,
    ) -> Result<Option<ArrayHead>, MatError> {
        let flags = self.element(buf, 0, base).map_err(element_error)?;
        let (class_code, complex, logical) = self.array_flags(&flags, base)?;
        let dims_el = self.element(buf, flags.next, base).map_err(element_error)?;
        let dims = self.dimensions(&dims_el, base, base + flags.next)?;
        let name_el = self
            .element(buf, dims_el.next, base)
            .map_err(element_error)?;
        if name_el.mi_type != MI_INT8 && name_el.mi_type != MI_UINT8 {
            return Err(self.malformed(format!(
                "array name at byte {}: expected miINT8, got type {}",
                base + dims_el.next,
                name_el.mi_type
            )));
        }
        let var = String::from_utf8_lossy(name_el.data).into_owned();
        let class = match class_of(class_code, logical) {
            Ok(class) => class,
            Err(what) => {
                skipped.push((var, what.to_string()));
                return Ok(None);
            }
        };
        if complex {
            return Err(MatError::Unsupported {
                name: self.name.to_string(),
                detail: format!(
                    "variable '{var}' is complex; only real arrays are read (NLOS captures are \
                     real photon counts)"
                ),
            });
        }
        let count = dims
            .iter()
            .try_fold(1usize, |acc, &d| acc.checked_mul(d))
            .ok_or_else(|| {
                self.malformed(format!("variable '{var}': dimensions {dims:?} overflow"))
            })?;
        Ok(Some(ArrayHead {
            var,
            class,
            dims,
            count,
            data_at: name_el.next,
        }))
    }

    /// The array flags element of the matrix at byte `base`: class code, complex, logical.
    fn array_flags(&self, flags: &Element, base: usize) -> Result<(u32, bool, bool), MatError> {
        if flags.mi_type != MI_UINT32 || flags.data.len() < 8 {
            return Err(self.malformed(format!(
                "array flags at byte {base}: expected 8 bytes of miUINT32, got type {} with {} \
                 bytes",
                flags.mi_type,
                flags.data.len()
            )));
        }
        let f = self.rd.u32(&flags.data[..4]);
        Ok((f & 0xff, f & 0x800 != 0, f & 0x200 != 0))
    }

    /// The dimensions element (at byte `at`) of the matrix at byte `base`.
    fn dimensions(&self, el: &Element, base: usize, at: usize) -> Result<Vec<usize>, MatError> {
        if el.mi_type != MI_INT32 || !el.data.len().is_multiple_of(4) {
            return Err(self.malformed(format!(
                "dimensions of a matrix at byte {at}: expected miINT32, got type {} with {} bytes",
                el.mi_type,
                el.data.len()
            )));
        }
        let ndims = el.data.len() / 4;
        if !(2..=MAX_DIMS).contains(&ndims) {
            return Err(self.malformed(format!(
                "matrix at byte {base} has {ndims} dimensions (expected 2 to {MAX_DIMS})"
            )));
        }
        let mut dims = Vec::with_capacity(ndims);
        for c in el.data.chunks_exact(4) {
            let d = self.rd.u32(c) as i32;
            if d < 0 {
                return Err(self.malformed(format!("negative dimension {d} at byte {base}")));
            }
            dims.push(d as usize);
        }
        Ok(dims)
    }

    /// The size of one value of miType `ty`, checked against the `held` bytes of the data
    /// element that must store `count` of them.
    fn value_size(&self, ty: u32, held: usize, count: usize, var: &str) -> Result<usize, MatError> {
        let size = match ty {
            MI_INT8 | MI_UINT8 => 1,
            MI_INT16 | MI_UINT16 => 2,
            MI_INT32 | MI_UINT32 | MI_SINGLE => 4,
            MI_DOUBLE | MI_INT64 | MI_UINT64 => 8,
            other => {
                return Err(self.malformed(format!(
                    "variable '{var}': data stored with miType {other}, not a numeric type"
                )));
            }
        };
        let need = count.checked_mul(size);
        if need != Some(held) {
            return Err(self.malformed(format!(
                "variable '{var}': {count} elements of {size} bytes need {} bytes, the data \
                 element holds {held}",
                need.map_or("too many".to_string(), |n| n.to_string()),
            )));
        }
        Ok(size)
    }

    /// Converts `count` stored values of miType `ty` to f64 and then by `to` (the identity, or
    /// to the f32 that holds a stored int8, uint8, int16 or single exactly), checking the byte
    /// count first so the allocation is bounded by the bytes present.
    fn decode<D>(
        &self,
        ty: u32,
        data: &[u8],
        count: usize,
        var: &str,
        to: impl Fn(f64) -> D,
    ) -> Result<Vec<D>, MatError> {
        self.value_size(ty, data.len(), count, var)?;
        let rd = self.rd;
        let v: Vec<D> = match ty {
            MI_INT8 => data.iter().map(|&b| to(b as i8 as f64)).collect(),
            MI_UINT8 => data.iter().map(|&b| to(b as f64)).collect(),
            MI_INT16 => data
                .chunks_exact(2)
                .map(|c| to(rd.u16(c) as i16 as f64))
                .collect(),
            MI_UINT16 => data.chunks_exact(2).map(|c| to(rd.u16(c) as f64)).collect(),
            MI_INT32 => data
                .chunks_exact(4)
                .map(|c| to(rd.u32(c) as i32 as f64))
                .collect(),
            MI_UINT32 => data.chunks_exact(4).map(|c| to(rd.u32(c) as f64)).collect(),
            MI_SINGLE => data
                .chunks_exact(4)
                .map(|c| to(f32::from_bits(rd.u32(c)) as f64))
                .collect(),
            MI_DOUBLE => data
                .chunks_exact(8)
                .map(|c| to(f64::from_le_bytes(rd.bytes8(c))))
                .collect(),
            MI_INT64 => data
                .chunks_exact(8)
                .map(|c| to(i64::from_le_bytes(rd.bytes8(c)) as f64))
                .collect(),
            _ => data
                .chunks_exact(8)
                .map(|c| to(u64::from_le_bytes(rd.bytes8(c)) as f64))
                .collect(),
        };
        Ok(v)
    }
}

// ---------------------------------------------------------------------------------------------
// Array headers only

/// Most bytes of a variable's `miMATRIX` payload the header scan reads (inflated, for a
/// compressed element): the array flags, dimensions and name come first and take a few hundred
/// bytes; the values of small variables ([`SMALL_VALUES`]) follow them.
pub const HEADER_READ_BYTES: usize = 64 << 10;
/// Variables of at most this many values have their values read by the header scan (scalars
/// such as `width` or `bin_resolution`).
pub const SMALL_VALUES: usize = 64;

/// One numeric variable as described by its array header, its data not read (except the
/// values of small variables).
#[derive(Debug, Clone, PartialEq)]
pub struct MatArrayHeader {
    /// The variable name.
    pub name: String,
    /// Its MATLAB class.
    pub class: MatClass,
    /// Its dimensions as MATLAB reports them (`size(a)`).
    pub dims: Vec<usize>,
    /// The values (MATLAB's column-major order, as f64) of a variable of at most
    /// [`SMALL_VALUES`] values, `None` for larger ones.
    pub values: Option<Vec<f64>>,
}

impl MatArrayHeader {
    /// Number of values (product of the dimensions; the scan refuses an overflow).
    pub fn count(&self) -> usize {
        self.dims.iter().product()
    }
}

/// The array headers of a MAT v5 file's numeric variables, read without their data.
#[derive(Debug, Clone, PartialEq)]
pub struct MatHeaders {
    /// The descriptive header text (trailing spaces removed).
    pub header_text: String,
    /// The numeric variables, in file order.
    pub arrays: Vec<MatArrayHeader>,
    /// Variables skipped, with the reason (as [`MatFile::skipped`]).
    pub skipped: Vec<(String, String)>,
    /// Largest declared inflated size of a compressed element (bytes; 0 without any): what the
    /// full reader holds besides the decoded variables while it reads that element.
    pub largest_inflated: u64,
    /// Length of the file (bytes).
    pub file_bytes: u64,
}

impl MatHeaders {
    /// The numeric variable `var`, or an error as [`MatFile::get`].
    pub fn get(&self, var: &str, name: &str) -> Result<&MatArrayHeader, MatError> {
        if let Some(v) = self.find(var) {
            return Ok(v);
        }
        let present = self.arrays.iter().map(|v| v.name.as_str());
        Err(not_read(var, name, present, &self.skipped))
    }

    /// The numeric variable `var` if present.
    pub fn find(&self, var: &str) -> Option<&MatArrayHeader> {
        self.arrays.iter().find(|v| v.name == var)
    }

    /// Bytes the decoded variables take as f64 (saturating).
    pub fn decoded_bytes(&self) -> u64 {
        self.arrays
            .iter()
            .map(|v| (v.count() as u64).saturating_mul(8))
            .fold(0, u64::saturating_add)
    }
}

impl MatFile {
    /// The array headers of the variables read (what [`read_mat_headers`] returns for the same
    /// file, less `largest_inflated`, which is 0 here, and `file_bytes`, given).
    pub fn headers(&self, file_bytes: u64) -> MatHeaders {
        MatHeaders {
            header_text: self.header_text.clone(),
            arrays: self
                .variables
                .iter()
                .map(|v| MatArrayHeader {
                    name: v.name.clone(),
                    class: v.class,
                    dims: v.data.shape().to_vec(),
                    values: (v.data.len() <= SMALL_VALUES)
                        .then(|| v.data.to_f64().t().iter().copied().collect()),
                })
                .collect(),
            skipped: self.skipped.clone(),
            largest_inflated: 0,
            file_bytes,
        }
    }
}

/// Reads the array headers (class, dimensions, name) of every variable of the MAT v5 file at
/// `path` without reading the variables' data: uncompressed elements are skipped by seeking,
/// a compressed element is inflated only as far as its array header (at most
/// [`HEADER_READ_BYTES`]). The values of variables of at most [`SMALL_VALUES`] values are read.
/// Memory stays at a few hundred KiB per variable whatever the file declares.
pub fn read_mat_headers(path: &Path) -> Result<MatHeaders, MatError> {
    let name = path.display().to_string();
    let io = |source| MatError::Io {
        name: name.clone(),
        source,
    };
    let len = crate::io::capture::regular_file_len(path).map_err(io)?;
    let f = fs::File::open(path).map_err(io)?;
    scan_headers(std::io::BufReader::new(f), len, &name)
}

/// Same as [`read_mat_headers`], from the bytes of a file; `name` is used in messages.
pub fn parse_mat_headers(bytes: &[u8], name: &str) -> Result<MatHeaders, MatError> {
    scan_headers(std::io::Cursor::new(bytes), bytes.len() as u64, name)
}

fn scan_headers<R: Read + std::io::Seek>(
    mut r: R,
    len: u64,
    name: &str,
) -> Result<MatHeaders, MatError> {
    use std::io::SeekFrom;
    let io = |source| MatError::Io {
        name: name.to_string(),
        source,
    };
    // The 128-byte header, and bytes 512..520 for the v7.3 signature.
    let mut head = Vec::with_capacity(520);
    (&mut r).take(520).read_to_end(&mut head).map_err(io)?;
    let is_v73_text = head.starts_with(b"MATLAB 7.3");
    let hdf5_at_512 = head.get(512..520) == Some(&HDF5_SIGNATURE[..]);
    if is_v73_text || (hdf5_at_512 && head.starts_with(b"MATLAB")) {
        return Err(MatError::V73 {
            name: name.to_string(),
        });
    }
    // The header checks of the full parser, on the first 128 bytes only.
    let first = &head[..head.len().min(128)];
    let probe = parse_limited(first, name, 0, 0);
    let header_text = match probe {
        Ok(m) => m.header_text,
        Err(e) => return Err(e),
    };
    let little = &head[126..128] == b"IM";
    let ctx = Ctx {
        name,
        rd: Reader { little },
        max_bytes: u64::MAX,
        used: std::cell::Cell::new(0),
    };
    let mut out = MatHeaders {
        header_text,
        arrays: Vec::new(),
        skipped: Vec::new(),
        largest_inflated: 0,
        file_bytes: len,
    };
    let mut pos: u64 = 128;
    while pos < len {
        r.seek(SeekFrom::Start(pos)).map_err(io)?;
        let mut tag = [0u8; 8];
        let got = read_up_to(&mut r, &mut tag).map_err(io)?;
        if got < 8 {
            // Trailing zero padding after the last element is harmless.
            if tag[..got].iter().all(|&b| b == 0) {
                break;
            }
            return Err(ctx.malformed(format!(
                "truncated element tag at byte {pos} ({got} bytes left)"
            )));
        }
        let word = ctx.rd.u32(&tag[..4]);
        if word >> 16 != 0 {
            // A small element at top level carries no variable.
            pos += 8;
            continue;
        }
        let n = u64::from(ctx.rd.u32(&tag[4..8]));
        let left = len - pos - 8;
        if n > left {
            return Err(ctx.malformed(format!(
                "element at byte {pos} (type {word}) declares {n} bytes but only {left} remain \
                 (truncated file?)"
            )));
        }
        let start = pos + 8;
        match word {
            MI_COMPRESSED => {
                let (inner, declared) = ctx.inflate_head((&mut r).take(n), n, pos)?;
                out.largest_inflated = out.largest_inflated.max(declared.saturating_add(8));
                let inner_word = ctx.rd.u32(&inner[..4]);
                match inner_word {
                    MI_MATRIX => {
                        ctx.matrix_header(&inner[8..], declared as usize, pos as usize, &mut out)?
                    }
                    MI_COMPRESSED => {
                        return Err(MatError::Unsupported {
                            name: name.to_string(),
                            detail: format!(
                                "the compressed element at byte {pos} holds another compressed \
                                 element, which the array-header scan does not follow"
                            ),
                        });
                    }
                    _ => {}
                }
                pos = start + n;
            }
            MI_MATRIX => {
                let want = (n as usize).min(HEADER_READ_BYTES);
                let mut buf = vec![0u8; want];
                r.read_exact(&mut buf).map_err(io)?;
                ctx.matrix_header(&buf, n as usize, start as usize, &mut out)?;
                pos = (start + n).div_ceil(8).saturating_mul(8).min(len);
            }
            _ => pos = (start + n).div_ceil(8).saturating_mul(8).min(len),
        }
    }
    Ok(out)
}

/// Reads until `buf` is full or the input ends; returns the bytes read.
fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

impl Ctx<'_> {
    /// Inflates the start of a compressed element of `compressed` bytes read from `src`: its
    /// inner tag and at most [`HEADER_READ_BYTES`] of the payload. Returns the inflated bytes
    /// (tag included) and the payload size the inner tag declares.
    fn inflate_head(
        &self,
        src: impl Read,
        compressed: u64,
        at: u64,
    ) -> Result<(Vec<u8>, u64), MatError> {
        let bad = |e: std::io::Error| {
            self.malformed(format!(
                "corrupt zlib stream in compressed element at byte {at}: {e}"
            ))
        };
        let mut dec = flate2::read::ZlibDecoder::new(std::io::BufReader::with_capacity(8192, src));
        let mut tag = [0u8; 8];
        dec.read_exact(&mut tag).map_err(bad)?;
        let word = self.rd.u32(&tag[..4]);
        let declared = if word >> 16 != 0 {
            0
        } else {
            u64::from(self.rd.u32(&tag[4..8]))
        };
        let ratio_cap = compressed
            .saturating_mul(MAX_INFLATE_RATIO as u64)
            .saturating_add(64);
        if declared.saturating_add(8) > ratio_cap {
            return Err(self.malformed(format!(
                "compressed element at byte {at} declares {declared} bytes, more than \
                 {MAX_INFLATE_RATIO}x its {compressed} compressed bytes"
            )));
        }
        let want = (declared as usize).min(HEADER_READ_BYTES);
        let mut out = vec![0u8; 8 + want];
        out[..8].copy_from_slice(&tag);
        let got = read_up_to(&mut dec, &mut out[8..]).map_err(bad)?;
        if got < want {
            return Err(self.malformed(format!(
                "compressed element at byte {at} inflates to {} bytes, its tag declares {}",
                got + 8,
                declared + 8
            )));
        }
        Ok((out, declared))
    }

    /// Reads the array header of a `miMATRIX` payload of `total` bytes of which `buf` holds the
    /// first ones (all of them, or at least [`HEADER_READ_BYTES`]).
    fn matrix_header(
        &self,
        buf: &[u8],
        total: usize,
        base: usize,
        out: &mut MatHeaders,
    ) -> Result<(), MatError> {
        if total == 0 {
            return Ok(()); // empty matrix placeholder
        }
        let cut = buf.len() < total;
        let long = |e: MatError| {
            if cut {
                self.malformed(format!(
                    "the array header of the matrix at byte {base} is longer than the \
                     {HEADER_READ_BYTES} bytes read for it"
                ))
            } else {
                e
            }
        };
        let Some(ArrayHead {
            var,
            class,
            dims,
            count,
            data_at: at,
        }) = self.array_head(buf, base, &long, &mut out.skipped)?
        else {
            return Ok(());
        };
        // The data element's tag: its type and byte count must match the dimensions.
        let (ty, n, data_at) = self.data_tag(buf, at, base, total, &long)?;
        self.value_size(ty, n, count, &var)?;
        let values = if count <= SMALL_VALUES {
            let data = buf.get(data_at..data_at + n).ok_or_else(|| {
                long(self.malformed(format!("variable '{var}': values past the header")))
            })?;
            Some(self.decode(ty, data, count, &var, |v| v)?)
        } else {
            None
        };
        out.arrays.push(MatArrayHeader {
            name: var,
            class,
            dims,
            values,
        });
        Ok(())
    }

    /// The tag of the data element at offset `at` of a `miMATRIX` payload of `total` bytes
    /// (`buf` its first ones, `long` as in [`Ctx::matrix_header`]): its miType, byte count and
    /// the offset of its data, which must lie within the payload.
    fn data_tag(
        &self,
        buf: &[u8],
        at: usize,
        base: usize,
        total: usize,
        long: &dyn Fn(MatError) -> MatError,
    ) -> Result<(u32, usize, usize), MatError> {
        let tag = buf.get(at..at + 8).ok_or_else(|| {
            long(self.malformed(format!(
                "truncated element tag at byte {} ({} bytes left)",
                base + at,
                total.saturating_sub(at)
            )))
        })?;
        let word = self.rd.u32(&tag[..4]);
        let (ty, n, data_at) = if word >> 16 != 0 {
            let n = (word >> 16) as usize;
            if n > 4 {
                return Err(self.malformed(format!(
                    "small element at byte {} claims {n} bytes (at most 4)",
                    base + at
                )));
            }
            ((word & 0xffff), n, at + 4)
        } else {
            (word, self.rd.u32(&tag[4..8]) as usize, at + 8)
        };
        if data_at + n > total {
            return Err(self.malformed(format!(
                "element at byte {} (type {ty}) declares {n} bytes but only {} remain \
                 (truncated file?)",
                base + at,
                total.saturating_sub(data_at)
            )));
        }
        Ok((ty, n, data_at))
    }
}
