#!/usr/bin/env python3
"""Times y-tal's phasor-field solver (tal.reconstruct.pf.solve, single process, its default) on a
tal HDF5 capture written by `nlos simulate`, and compares its volume with nlos's.

usage: peer_ytal.py CAPTURE.hdf5 NLOS_VOLUME.npy START STOP STEP WAVELENGTH CYCLES [REPEATS [FIXTURE.npy]]
With FIXTURE.npy, also saves tal's intensity volume there as float32 (nz, ny, nx), nlos's order
(the committed fixture: tests/fixtures/peers/). Prints one JSON line: median time, the peak voxel of both volumes, and the Pearson correlation
of the two intensity volumes and of their maximum-intensity projections.

tal is run with CameraSystem.DIRECT_LIGHT, its "confocal camera at t = 0" (the round trip
propagated twice), the model nlos's confocal path implements; tal's default camera
(TRANSIENT_T0) propagates a confocal capture one way and focuses a scatterer at z at 2z.
"""
import json
import sys
import time

import numpy as np
import tal

path, ours_path = sys.argv[1], sys.argv[2]
start, stop, step, lam, cycles = map(float, sys.argv[3:8])
repeats = int(sys.argv[8]) if len(sys.argv) > 8 else 3
fixture = sys.argv[9] if len(sys.argv) > 9 else None

data = tal.io.read_capture(path)
depths = np.arange(start, stop + step / 2, step)
volume = tal.reconstruct.get_volume_project_rw(data, depths)
times = []
for _ in range(repeats):
    t = time.perf_counter()
    field = tal.reconstruct.pf.solve(data, lam, cycles, volume=volume,
                                     camera_system=tal.enums.CameraSystem.DIRECT_LIGHT)
    times.append(time.perf_counter() - t)
theirs = np.abs(np.asarray(field)) ** 2  # (sx, sy, nz): tal's sensor-grid order
ours = np.load(ours_path)  # (nz, ny, nx)
# tal's grid is (Sx, Sy) with x along axis 0; ours is (ny, nx) with x last.
theirs_zyx = np.transpose(theirs, (2, 1, 0))
if theirs_zyx.shape != ours.shape:
    raise SystemExit(f"shape mismatch: tal {theirs_zyx.shape} vs nlos {ours.shape}")
if fixture is not None:
    np.save(fixture, np.ascontiguousarray(theirs_zyx, dtype=np.float32))


def pearson(a, b):
    a, b = a.ravel() - a.mean(), b.ravel() - b.mean()
    return float(a @ b / np.sqrt((a @ a) * (b @ b)))


print(json.dumps({
    "peer": "y-tal tal.reconstruct.pf.solve, CameraSystem.DIRECT_LIGHT, single process",
    "median_s": float(np.median(times)),
    "times_s": times,
    "peak_tal_zyx": [int(i) for i in np.unravel_index(np.argmax(theirs_zyx), theirs_zyx.shape)],
    "peak_nlos_zyx": [int(i) for i in np.unravel_index(np.argmax(ours), ours.shape)],
    "volume_correlation": pearson(theirs_zyx, ours),
    "mip_correlation": pearson(theirs_zyx.max(axis=0), ours.max(axis=0)),
}))
