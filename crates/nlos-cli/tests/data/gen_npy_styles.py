"""Writes the NPY style fixtures in npy_styles/ and their expected values, manifest.json.

Run from this directory with numpy installed (`python3 gen_npy_styles.py`); the tests in
crates/nlos-cli/tests/npy_formats.rs read the files and the manifest and need no numpy.

Most files are written by numpy itself (`numpy.lib.format.write_array`, which `numpy.save`
calls), in every style numpy produces: format versions 1.0, 2.0 and 3.0, every element type the
readers take in both byte orders (numpy normalises '=f4' and 'f4' to '<f4' on a little-endian
machine), C and Fortran order (numpy writes fortran_order True for an array that is Fortran-
but not C-contiguous), ranks 0 to 3. A few are hand-crafted headers that other writers produce
and numpy reads: no byte-order mark, '|' on a multi-byte type, double quotes, extra spaces, no
trailing comma, keys in another order, type names. Each hand-crafted file is checked to load
with numpy here, so the fixture set is exactly "what numpy reads".

manifest.json lists, per file: the dtype numpy reports (name and type string), shape, fortran_order as written, and the
values in C order (complex as [re, im]), all exactly representable in the file's type.
"""

import io
import json
import os

import numpy as np
from numpy.lib import format as npf

assert np.little_endian, "the hand-crafted 'native order' fixtures assume a little-endian host"

OUT = "npy_styles"
os.makedirs(OUT, exist_ok=True)
for f in os.listdir(OUT):
    os.remove(os.path.join(OUT, f))

manifest = []


def values_for(dtype, n):
    """n values exactly representable in dtype, varied in sign and magnitude."""
    dt = np.dtype(dtype)
    i = np.arange(n, dtype=np.float64)
    if dt.kind == "u":
        v = (i * 37 + 3) % (255 if dt.itemsize == 1 else 60000)
    elif dt.kind == "i":
        v = ((i * 37 + 3) % 200) - 100
        if dt.itemsize >= 2:
            v = v * 300
    elif dt.kind == "f":
        v = i * 0.75 - 5.0 + (1e-3 if dt.itemsize == 8 else 2.0**-10)
    else:  # complex
        return (i * 0.5 - 3.0) + 1j * (10.0 - i * 0.25)
    return v


def record(fname, arr, written_by, expect_fortran):
    data = open(os.path.join(OUT, fname), "rb").read()
    back = np.load(io.BytesIO(data))
    assert back.dtype == arr.dtype and back.shape == arr.shape, fname
    assert np.array_equal(back, arr), fname
    flat = np.ascontiguousarray(back).reshape(-1)
    if back.dtype.kind == "c":
        vals = [[float(z.real), float(z.imag)] for z in flat]
    else:
        vals = [float(x) for x in flat]
    manifest.append(
        {
            "file": fname,
            "dtype": back.dtype.name,
            "descr": back.dtype.str,
            "shape": list(back.shape),
            "fortran_order": expect_fortran,
            "version": list(data[6:8]),
            "written_by": written_by,
            "values": vals,
        }
    )


def numpy_file(fname, dtype, shape, fortran=False, version=None):
    n = int(np.prod(shape))
    a = np.array(values_for(dtype, n)).astype(dtype).reshape(shape)
    if fortran:
        a = np.asfortranarray(a)
    with open(os.path.join(OUT, fname), "wb") as fp:
        npf.write_array(fp, a, version=version)
    hdr = open(os.path.join(OUT, fname), "rb").read(128)
    is_f = b"'fortran_order': True" in hdr
    assert is_f == (fortran and len(shape) > 1), fname
    record(fname, a, "numpy", is_f)


DTYPES = ["<f4", ">f4", "=f4", "<f8", ">f8", "<c8", ">c8", "<c16", ">c16",
          "|u1", "|i1", "<u2", ">u2", "<i2", ">i2", "<u4", ">u4", "<i4", ">i4"]


def tag(dt):
    return {"<": "le", ">": "be", "=": "native", "|": "na"}[dt[0]] + "_" + dt[1:]


for dt in DTYPES:
    numpy_file(f"{tag(dt)}_c_2x3x4.npy", dt, (2, 3, 4))
    numpy_file(f"{tag(dt)}_f_2x3x4.npy", dt, (2, 3, 4), fortran=True)
for dt in ["<f8", ">c16", "<f4", "<u2"]:
    numpy_file(f"{tag(dt)}_scalar.npy", dt, ())
    numpy_file(f"{tag(dt)}_1d_5.npy", dt, (5,))
    numpy_file(f"{tag(dt)}_2d_f_3x2.npy", dt, (3, 2), fortran=True)
for version in [(1, 0), (2, 0), (3, 0)]:
    v = f"v{version[0]}"
    numpy_file(f"{v}_le_f4_c_2x2x3.npy", "<f4", (2, 2, 3), version=version)
    numpy_file(f"{v}_be_c16_f_2x3.npy", ">c16", (2, 3), fortran=True, version=version)
numpy_file("le_f8_zero_size_0x3.npy", "<f8", (0, 3))


def hand(fname, header, dtype, shape, fortran=False, version=1, encoding="latin1"):
    """A file with a hand-written header, padded as numpy pads it, checked to load in numpy."""
    n = int(np.prod(shape))
    a = np.array(values_for(dtype, n)).astype(dtype).reshape(shape)
    raw = (np.asfortranarray(a) if fortran else a).tobytes(order="F" if fortran else "C")
    h = header.encode(encoding)
    lenfield = 2 if version == 1 else 4
    pad = 64 - ((8 + lenfield + len(h) + 1) % 64)
    h = h + b" " * pad + b"\n"
    pre = b"\x93NUMPY" + bytes([version, 0]) + len(h).to_bytes(lenfield, "little")
    with open(os.path.join(OUT, fname), "wb") as fp:
        fp.write(pre + h + raw)
    record(fname, a, "hand", fortran)


hand("hand_no_byte_order_f4.npy",
     "{'descr': 'f4', 'fortran_order': False, 'shape': (2, 3, 4), }", "<f4", (2, 3, 4))
hand("hand_no_byte_order_c16.npy",
     "{'descr': 'c16', 'fortran_order': False, 'shape': (3,), }", "<c16", (3,))
hand("hand_na_byte_order_f8.npy",
     "{'descr': '|f8', 'fortran_order': False, 'shape': (2, 3, 4), }", "<f8", (2, 3, 4))
hand("hand_native_eq_u2.npy",
     "{'descr': '=u2', 'fortran_order': True, 'shape': (2, 3, 4), }", "<u2", (2, 3, 4),
     fortran=True)
hand("hand_double_quotes.npy",
     '{"descr": "<f4", "fortran_order": False, "shape": (2, 3, 4)}', "<f4", (2, 3, 4))
hand("hand_extra_spaces.npy",
     "{ 'descr' :  '>f8' ,\t'fortran_order' :True , 'shape' : ( 2 , 3 , 4 , ) , }",
     ">f8", (2, 3, 4), fortran=True)
hand("hand_keys_reordered_no_comma.npy",
     "{'shape': (2, 3, 4), 'fortran_order': False, 'descr': '<i4'}", "<i4", (2, 3, 4))
hand("hand_compact.npy",
     "{'descr':'<c8','fortran_order':False,'shape':(2,3)}", "<c8", (2, 3))
hand("hand_type_name_float32.npy",
     "{'descr': 'float32', 'fortran_order': False, 'shape': (2, 3, 4), }", "<f4", (2, 3, 4))
hand("hand_type_char_d.npy",
     "{'descr': 'd', 'fortran_order': False, 'shape': (4,), }", "<f8", (4,))
hand("hand_type_char_B.npy",
     "{'descr': 'B', 'fortran_order': False, 'shape': (2, 3, 4), }", "|u1", (2, 3, 4))
hand("hand_v2_double_quotes_fortran.npy",
     '{"descr": ">u2", "fortran_order": True, "shape": (2, 3, 4), }', ">u2", (2, 3, 4),
     fortran=True, version=2)
hand("hand_v3_utf8.npy",
     "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3, 4), }", "<f8", (2, 3, 4),
     version=3, encoding="utf8")

with open("npy_styles_manifest.json", "w") as fp:
    json.dump({"numpy_version": np.__version__, "files": manifest}, fp, indent=0)
    fp.write("\n")
print(len(manifest), "files,", sum(os.path.getsize(os.path.join(OUT, f)) for f in os.listdir(OUT)),
      "bytes")
