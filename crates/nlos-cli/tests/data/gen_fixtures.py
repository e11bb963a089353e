# Generates the small MAT fixtures of crates/nlos-cli/tests/capture_io.rs (scipy.io.savemat).
import numpy as np, scipy.io as sio
# Element (i,j,k) = 100*i + 10*j + k + 0.5 (0-based) so the test recomputes every value.
def f(shape):
    idx = np.indices(shape)
    w = [100, 10, 1][:len(shape)]
    return sum(wi * ii for wi, ii in zip(w, idx)) + 0.5
vars_ = {
    'a': f((2, 3)),                                  # double 2-D
    'cube': f((3, 4, 5)).astype(np.uint16) ,           # uint16 3-D (the +0.5 truncates)
    'sgl': f((4, 2)).astype(np.float32),             # single
    'vec': np.arange(-3, 4, dtype=np.int8).reshape(1, 7),  # int8 row vector
    'st': {'x': 1.0},                                # struct: skipped
    'txt': 'hello',                                  # char: skipped
}
for comp in (False, True):
    sio.savemat('mat_%s.mat' % ('zlib' if comp else 'plain'), vars_, do_compression=comp)
# A tiny LCT-style capture: rect_data (x, y, t) = (4, 3, 16) uint16, width, bin_resolution.
rd = np.zeros((4, 3, 16), dtype=np.uint16)
for x in range(4):
    for y in range(3):
        rd[x, y, 5 + x + y] = 10 * (x + 1) + y
sio.savemat('lct_small.mat', {'rect_data': rd, 'width': 0.3, 'bin_resolution': 8e-12}, do_compression=True)
sio.savemat('lct_nowidth.mat', {'rect_data': rd}, do_compression=True)
sio.savemat('lct_2d.mat', {'rect_data': rd[:, :, 0].astype(np.float64), 'width': 0.3})
nan = rd.astype(np.float64); nan[1, 2, 3] = np.nan
sio.savemat('lct_nan.mat', {'rect_data': nan, 'width': 0.3})
# uint16 big-endian Fortran-order NPY capture (ny, nx, nt) = (2, 3, 4): value 100*iy + 10*ix + b.
u = f((2, 3, 4)).astype('>u2')
np.save('u16_capture.npy', np.asfortranarray(u))
