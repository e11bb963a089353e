#!/usr/bin/env python3
"""Peer measurement: diffractio ``Scalar_field_XY.RS`` (Shen & Wang FFT convolution with the
exact RS-I kernel, diffractio's default) on a closed-form test problem.

Run with the peers venv (see /work/shared/peers/README.md), never as a project dependency:

    /tmp/peers/bin/python scripts/peer_diffractio.py [N ...]        # default 128 256 512 1024

Test problem (shared with the Rust side; keep the numbers):
  * wavelength 0.6328e-6 m, spacing 0.3e-6 m (< lambda/2), N x N grid,
    x_j = (j - (N-1)/2) * dx (same for y).
  * complex-source-point (CSP) beam, an exact outgoing Helmholtz solution in z > 0:
        U(rho, z) = exp(jkR_c)/R_c,  R_c = sqrt(rho^2 + q^2),  q = z - j z_R,  z_R = 20e-6 m,
    evaluated as U = exp(jkz) exp(jk rho^2/(R_c + q)) / R_c, which is exp(jkR_c)/R_c times the
    constant exp(-k z_R) (~1e-86; the same constant on input and reference, so it cancels).
    Branch: principal sqrt for z > 0 (there Re R_c > 0, Im R_c < 0). At z = 0 the disc rho < z_R
    lies ON the principal branch cut (rho^2 + q^2 is negative real there); the principal value
    +j sqrt(z_R^2 - rho^2) is the wrong sheet (|U| ~ 1e-168, and 0/0 on axis). The field that
    RS-I continues into z > 0 is the limit z -> 0+, i.e. R_c = -j sqrt(z_R^2 - rho^2) (R_c = q on
    axis). We therefore take the sheet with Im R_c <= 0, which is the principal value for z > 0
    and that limit at z = 0.
  * input U(., z=0), propagate by d = 40e-6 m, reference U(., z=d) on the same grid.
  * errors: relative L2 over the region |U_ref| >= 1e-3 max|U_ref| and over the full grid;
    max |arg(U_rs / U_ref)| over the region. No factor is fitted or removed: diffractio's kernel
    (1/2pi) exp(jkR) z/R^2 (1/R - jk) is the RS-I kernel -2 dG/dz, G = exp(jkR)/(4 pi R), with
    the exp(+jkR) (exp(-j omega t)) convention, and it returns the output on the input's x, y.
    The least-squares ratio <U_ref, U_rs>/<U_ref, U_ref> is printed as a diagnostic only.
  * timing: one warm-up, then median and min over R calls (R = 5 for N <= 512, else 3) of the RS
    call only (time.perf_counter).

Extra settings (same line format, "setting" key): the same beam at spacings diffractio flags as
under-sampled (its quality factor < 1, "Needs denser sampling"), and one off-axis beam at the
first N that checks the output-grid orientation (a centred beam cannot detect a flip or shift).

Output: one JSON object per line on stdout; a branch / closed-form self-check goes to stderr.
"""
import argparse
import json
import sys
import time

import numpy as np
from diffractio.scalar_fields_XY import Scalar_field_XY

LAMBDA = 0.6328e-6   # m
DX = 0.3e-6          # m
Z_R = 20e-6          # m
D = 40e-6            # m
K = 2.0 * np.pi / LAMBDA
REGION_THRESHOLD = 1e-3


def csp_beam(X, Y, z, x0=0.0, y0=0.0):
    """exp(-k z_R) * exp(jkR_c)/R_c, stable form, sheet Im R_c <= 0 (z -> 0+ limit at z = 0)."""
    rho2 = (X - x0) ** 2 + (Y - y0) ** 2
    q = z - 1j * Z_R
    rc = np.sqrt(rho2 + q * q)
    rc = np.where(rc.imag > 0.0, -rc, rc)
    return np.exp(1j * K * z) * np.exp(1j * K * rho2 / (rc + q)) / rc


def self_check():
    """Stable form vs direct exp(jkR_c)/R_c * exp(-k z_R); branch continuity at z = 0."""
    rho = np.array([0.0, 1e-7, 1e-6, 2e-6, 5e-6, 10e-6, 19.9e-6, 20.1e-6, 50e-6])
    out = {}
    for z in (0.0, 1e-12, D):
        q = z - 1j * Z_R
        rc = np.sqrt(rho ** 2 + q * q)
        rc = np.where(rc.imag > 0.0, -rc, rc)
        stable = csp_beam(rho, 0.0 * rho, z)
        direct = np.exp(1j * K * rc) / rc * np.exp(-K * Z_R)
        out[f"z={z:g}"] = float(np.max(np.abs(stable - direct) / np.abs(stable)))
    # continuity of the chosen sheet: z = 0 vs z = 1e-12 m inside the beam (rho <= 10 um); a
    # continuous sheet changes by ~k*dz ~ 1e-5, the other sheet would differ by ~e^(2 k z_R)
    r = rho[rho <= 10e-6]
    u0 = csp_beam(r, 0.0 * r, 0.0)
    u1 = csp_beam(r, 0.0 * r, 1e-12)
    out["max_rel_diff_z0_vs_z1e-12_rho<=10um"] = float(np.max(np.abs(u0 - u1) / np.abs(u0)))
    # what the naive principal branch gives on axis at z = 0 (wrong sheet: 0/0)
    q0 = -1j * Z_R
    rc_naive = np.sqrt(0.0 + q0 * q0 + 0j)
    out["naive_principal_Rc_on_axis_z0"] = str(rc_naive)
    print("self-check (max rel diff stable vs direct form):", json.dumps(out), file=sys.stderr)


def measure(n, dx, d, setting, x0=0.0, y0=0.0, reps=None, fixture=None):
    x = np.linspace(-(n - 1) / 2 * dx, (n - 1) / 2 * dx, n)
    field = Scalar_field_XY(x, x, LAMBDA)
    field.u = csp_beam(field.X, field.Y, 0.0, x0, y0)   # u[iy, ix] (meshgrid(x, y))
    if reps is None:
        reps = 5 if n <= 512 else 3

    out = field.RS(z=d, verbose=False)                    # warm-up
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        out = field.RS(z=d, verbose=False)
        times.append(time.perf_counter() - t0)
    # diffractio stores the quality factor on the *source* field; the returned field's .quality is 0
    quality = float(np.min(field.quality))
    assert np.array_equal(out.x, x) and np.array_equal(out.y, x), "output grid differs from input"

    ref = csp_beam(out.X, out.Y, d, x0, y0)
    u = out.u
    amax = np.abs(ref).max()
    mask = np.abs(ref) >= REGION_THRESHOLD * amax
    diff = u - ref
    rel_region = np.linalg.norm(diff[mask]) / np.linalg.norm(ref[mask])
    rel_full = np.linalg.norm(diff) / np.linalg.norm(ref)
    phase = np.max(np.abs(np.angle(u[mask] / ref[mask])))
    ratio = np.vdot(ref[mask], u[mask]) / np.vdot(ref[mask], ref[mask])
    rec = {
        "peer": "diffractio.RS",
        "n": int(n),
        "median_s": float(np.median(times)),
        "min_s": float(np.min(times)),
        "reps": int(reps),
        "rel_l2_error": float(rel_region),
        "max_abs_phase_error_rad": float(phase),
        "setting": setting,
        "rel_l2_error_full_grid": float(rel_full),
        "dx_m": dx,
        "z_m": d,
        "region_points": int(mask.sum()),
        "diffractio_quality": quality,
        "diag_ls_ratio_abs": float(abs(ratio)),
        "diag_ls_ratio_arg_rad": float(np.angle(ratio)),
    }
    if x0 or y0:
        rec["beam_centre_m"] = [x0, y0]
    if fixture is not None:
        # The peer's output as a test fixture: complex128 u[iy, ix] on the input grid.
        np.save(fixture, np.ascontiguousarray(u, dtype=np.complex128))
        rec["fixture"] = fixture
    print(json.dumps(rec), flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("n", nargs="*", type=int, default=[128, 256, 512, 1024])
    ap.add_argument("--undersampled-dx", nargs="*", type=float, default=[0.6e-6, 1.0e-6],
                    help="extra spacings (m) that diffractio flags as under-sampled; none to skip")
    ap.add_argument("--no-grid-check", action="store_true")
    ap.add_argument("--fixture", metavar="FILE.npy",
                    help="only the main setting at the first n; save diffractio's output field "
                         "there (the committed fixture: tests/fixtures/peers/)")
    args = ap.parse_args()
    if args.fixture:
        measure(args.n[0], DX, D, "main", fixture=args.fixture)
        return

    t_start = time.perf_counter()
    self_check()
    for n in args.n:
        measure(n, DX, D, "main")
    for dxu in args.undersampled_dx:
        for n in args.n:
            measure(n, dxu, D, f"undersampled_dx={dxu:g}")
    if not args.no_grid_check and args.n:
        measure(args.n[0], DX, D, "grid_check_offaxis", x0=3.0e-6, y0=-1.5e-6)
    print(f"total wall time {time.perf_counter() - t_start:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
