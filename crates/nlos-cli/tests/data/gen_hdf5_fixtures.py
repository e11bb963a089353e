# Generates the small HDF5 fixtures of crates/nlos-cli/tests/hdf5_io.rs with h5py, in the
# layouts tal (tal/io/capture_data.py write_hdf5, tal/enums.py) and the Zaragoza NLOS dataset
# write. Run from this folder: python3 gen_hdf5_fixtures.py (numpy, h5py, pyyaml).
#
# Every capture holds the same wall signal: at wall point (x_ix, y_iy) (x, y ascending) and bin
# b < NB the count is val = 100*iy + 10*ix + b + 0.5, and 0 for b >= NB, so the test recomputes
# every value. Wall: NX x NY = 4 x 3 points, spacing 0.2 m, centred on 0 (tal's
# linspace(-p, p, 2n+1)[1::2]).
import numpy as np, h5py, yaml

NX, NY, NB = 4, 3, 8
X = np.linspace(-0.4, 0.4, 2 * NX + 1)[1::2]
Y = np.linspace(-0.3, 0.3, 2 * NY + 1)[1::2]


def val(iy, ix, b):
    return 100.0 * iy + 10.0 * ix + b + 0.5 if b < NB else 0.0


def enum_ds(f, name, members, value):
    dt = h5py.enum_dtype(members, basetype='i')
    ds = f.create_dataset(name, (1,), dtype=dt)
    ds[0] = value


HF_NEW = {'UNKNOWN': 0, 'T_Sx_Sy': 1, 'T_Lx_Ly_Sx_Sy': 2, 'T_Si': 3, 'T_Li_Si': 4}
GF_NEW = {'UNKNOWN': 0, 'N_3': 1, 'X_Y_3': 2}
HF_OLD = {'T_Sx_Sy': 0, 'T_Lx_Ly_Sx_Sy': 1}  # tal/io/enums.py of early tal
GF_OLD = {'N_3': 0, 'X_Y_3': 1}


def grid_xy3():
    """(Sx, Sy, 3) float32 as current tal: g[ix, iy] = (x_ix, y_iy, 0)."""
    g = np.zeros((NX, NY, 3), np.float32)
    g[..., 0] = X[:, None]
    g[..., 1] = Y[None, :]
    return g


def h_tsxsy(nt, shift=None):
    """H (T, Sx, Sy); shift[ix, iy] moves each response later by that many bins."""
    h = np.zeros((nt, NX, NY), np.float32)
    for ix in range(NX):
        for iy in range(NY):
            k = 0 if shift is None else shift[ix, iy]
            for b in range(NB):
                h[b + k, ix, iy] = val(iy, ix, b)
    return h


def bounce_shift(origin, bin_m):
    """round(d / bin) with d = |origin - s| twice (confocal, laser and sensor at origin)."""
    k = np.zeros((NX, NY), int)
    for ix in range(NX):
        for iy in range(NY):
            d = 2 * np.linalg.norm(np.array([X[ix], Y[iy], 0.0]) - origin)
            q = d / bin_m
            assert abs(q - np.floor(q) - 0.5) > 0.02, 'rounding too close to a half bin'
            k[ix, iy] = int(np.round(q))
    return k


def tal_common(f, g, delta_t, t_start, bounces):
    f['sensor_grid_xyz'] = g
    f['sensor_grid_normals'] = np.tile(np.float32([0, 0, 1]), g.shape[:2] + (1,))
    f['sensor_xyz'] = np.float32([-0.5, 0.0, 0.25])
    f['laser_xyz'] = np.float32([-0.5, 0.0, 0.25])
    f['delta_t'] = delta_t
    f['t_start'] = t_start if t_start is not None else h5py.Empty(float)
    f['t_accounts_first_and_last_bounces'] = np.bool_(bounces)
    f['scene_info'] = yaml.dump({'config': {'name': 'fixture'}, 'args': {}})


# 1. Current tal, confocal.
with h5py.File('tal_confocal.hdf5', 'w') as f:
    g = grid_xy3()
    f['H'] = h_tsxsy(NB)
    enum_ds(f, 'H_format', HF_NEW, 1)
    tal_common(f, g, 0.003, 0.1, False)
    f['laser_grid_xyz'] = g
    f['laser_grid_normals'] = f['sensor_grid_normals'][()]
    enum_ds(f, 'sensor_grid_format', GF_NEW, 2)
    enum_ds(f, 'laser_grid_format', GF_NEW, 2)

# 2. Old tal numbering, single laser, grid (Sy, Sx, 3) with axis 0 = y *descending*, t_start
#    empty (None in tal).
with h5py.File('tal_single_old.hdf5', 'w') as f:
    g = np.zeros((NY, NX, 3), np.float32)
    h = np.zeros((NB, NY, NX), np.float32)
    for a in range(NY):
        for bx in range(NX):
            g[a, bx] = (X[bx], Y[NY - 1 - a], 0.0)
            for b in range(NB):
                h[b, a, bx] = val(NY - 1 - a, bx, b)
    f['H'] = h
    enum_ds(f, 'H_format', HF_OLD, 0)
    tal_common(f, g, 0.003, None, False)
    f['laser_grid_xyz'] = np.float32([[[0.1, -0.05, 0.0]]])
    f['laser_grid_normals'] = np.float32([[[0, 0, 1]]])
    enum_ds(f, 'sensor_grid_format', GF_OLD, 1)
    enum_ds(f, 'laser_grid_format', GF_OLD, 1)

# 3. Current tal, confocal, times include the first and last bounces.
ORIGIN = np.array([0.2, -0.1, -0.3])
BIN3, NT3 = 0.05, 40
with h5py.File('tal_bounces.hdf5', 'w') as f:
    g = grid_xy3()
    k = bounce_shift(ORIGIN, BIN3)
    assert k.max() + NB <= NT3
    f['H'] = h_tsxsy(NT3, k)
    enum_ds(f, 'H_format', HF_NEW, 1)
    tal_common(f, g, BIN3, 0.0, True)
    f['sensor_xyz'][...] = ORIGIN.astype(np.float32)
    f['laser_xyz'][...] = ORIGIN.astype(np.float32)
    f['laser_grid_xyz'] = g
    enum_ds(f, 'sensor_grid_format', GF_NEW, 2)
    enum_ds(f, 'laser_grid_format', GF_NEW, 2)

# 4.-6. Zaragoza: data (colors, t, bounces, sy, sx) with weights summing to 1 over
#       (colour, bounce), cameraGridPositions (3, sy, sx); 5. the same reversed; 6. 7-D single
#       laser. Times include the first and last bounces (devices at ORIGIN).
W = np.array([[0.125, 0.25], [0.125, 0.5]], np.float32)  # (colour, bounce), sum 1, exact
BINZ, NTZ, T0Z = 0.05, 40, 0.25


def zaragoza(name, reversed_, single):
    k = bounce_shift(ORIGIN, BINZ) if not single else None
    data = np.zeros((2, NTZ, 2, NY, NX), np.float32)
    pos = np.zeros((3, NY, NX), np.float32)
    laser = np.array([0.1, -0.07, 0.0])
    for iy in range(NY):
        for ix in range(NX):
            pos[:, iy, ix] = (X[ix], Y[iy], 0.0)
            s = np.array([X[ix], Y[iy], 0.0])
            if single:
                d = np.linalg.norm(ORIGIN - laser) + np.linalg.norm(ORIGIN - s)
                q = d / BINZ
                assert abs(q - np.floor(q) - 0.5) > 0.02
                kk = int(np.round(q))
            else:
                kk = k[ix, iy]
            for b in range(NB):
                data[:, b + kk, :, iy, ix] = W * val(iy, ix, b)
    if single:
        data = data[..., None, None]
    with h5py.File(name, 'w') as f:
        f['data'] = data.T if reversed_ else data
        f['cameraGridPositions'] = pos.T if reversed_ else pos
        f['cameraGridNormals'] = np.tile(np.float32([0, 0, 1])[:, None, None], (1, NY, NX))
        f['cameraGridPoints'] = np.float64([NX, NY])
        f['cameraGridSize'] = np.float64([0.8, 0.6])
        f['cameraPosition'] = ORIGIN.reshape(3, 1)
        f['laserPosition'] = ORIGIN.reshape(3, 1)
        if single:
            f['laserGridPositions'] = laser.reshape(3, 1, 1).astype(np.float32)
        else:
            f['laserGridPositions'] = pos.T if reversed_ else pos
        f['deltaT'] = BINZ
        f['t0'] = T0Z
        f['t'] = NTZ
        f['isConfocal'] = 0 if single else 1
        f['hiddenVolumePosition'] = np.float64([[0.0], [0.0], [0.5]])
        f['hiddenVolumeSize'] = 0.3


zaragoza('zaragoza_confocal.hdf5', False, False)
zaragoza('zaragoza_reversed.hdf5', True, False)
zaragoza('zaragoza_single.hdf5', False, True)

# 7. tal exhaustive capture (2 x 2 laser points): refused.
with h5py.File('tal_exhaustive.hdf5', 'w') as f:
    g = grid_xy3()
    f['H'] = np.zeros((NB, 2, 2, NX, NY), np.float32)
    enum_ds(f, 'H_format', HF_NEW, 2)
    tal_common(f, g, 0.003, 0.0, False)
    f['laser_grid_xyz'] = g[:2, :2]
    enum_ds(f, 'sensor_grid_format', GF_NEW, 2)
    enum_ds(f, 'laser_grid_format', GF_NEW, 2)

# 8. An H_format enum member unknown to tal: refused, naming the member.
with h5py.File('tal_unknown_enum.hdf5', 'w') as f:
    g = grid_xy3()
    f['H'] = h_tsxsy(NB)
    enum_ds(f, 'H_format', {'UNKNOWN': 0, 'T_Sx_Sy': 1, 'T_Sx_Sy_Sz': 5}, 5)
    tal_common(f, g, 0.003, 0.0, False)
    f['laser_grid_xyz'] = g
