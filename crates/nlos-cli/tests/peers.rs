//! The README's comparisons with Python peers that CI cannot run (diffractio, y-tal), checked
//! against each peer's own output for one case, committed as a fixture in
//! `tests/fixtures/peers/` (how each was made: its README). Each test recomputes the README's
//! figures from the fixture and nlos's output on the same problem.

mod common;

use std::fs;
use std::path::PathBuf;

use common::{TempDir, assert_ok, nlos, s};
use ndarray::{ArrayD, Axis, Ix3};
use nlos_cli::io::npy::{NpyDtype, parse_array, read_complex};
use nlos_core::closed_forms::CspBeam;
use nlos_core::metrics::{max_abs, pearson, rel_l2_where};
use nlos_core::propagation::propagate_2d;
use nlos_core::{Direction, Grid2, Kernel, KernelKind, PropagationMethod, PropagationOptions};

/// The diffractio problem (scripts/peer_diffractio.py, README "Accuracy and speed"): a CSP beam,
/// λ = 0.6328 µm, z_R = 20 µm, Δ = 0.3 µm, n × n, propagated 40 µm.
const BEAM: CspBeam = CspBeam {
    wavelength_m: 0.6328e-6,
    rayleigh_range_m: 20e-6,
};
const DIFFRACTIO_N: usize = 256;
const DIFFRACTIO_DX: f64 = 0.3e-6;
const DIFFRACTIO_Z: f64 = 40e-6;
/// The error region: `|U_ref| ≥ 1e-3 max |U_ref|` (as the peer script and `nlos demo`).
const REGION: f64 = 1e-3;
/// The README's figures at n = 256, printed to two digits: diffractio 4.4e-14, nlos f64 3.1e-14.
const README_DIFFRACTIO_REL_L2: f64 = 4.4e-14;
/// Half a unit of the last printed digit.
const README_DIGIT: f64 = 0.05e-14;
/// nlos's own error: measured 3.1e-14 (round-off of the FFT convolution), bound 3×.
const NLOS_REL_L2_MAX: f64 = 1e-13;

/// The y-tal problem (scripts/compare_ytal.sh): `nlos simulate` of the letters at 0.6 m on a
/// 1 m wall of 64 × 64 points, 1024 bins of 5 mm; reconstruct at λ_c = 6 cm, 4 cycles, 41 depths
/// 0.40–0.80 m.
const YTAL_SIMULATE: [&str; 13] = [
    "--scene",
    "letters",
    "--depth",
    "0.6",
    "--wall-size",
    "1",
    "--wall-points",
    "64",
    "--bins",
    "1024",
    "--bin-width",
    "0.005",
    "--quiet",
];
const YTAL_RECONSTRUCT: [&str; 7] = [
    "--wavelength",
    "0.06",
    "--cycles",
    "4",
    "--depths",
    "0.40:0.80:0.01",
    "--quiet",
];
/// The README's figures: correlation of the maximum-intensity projections 0.995 and of the
/// volumes 0.84 (measured 0.99479 and 0.83773 when the fixture was made), peak depth 0.60 m
/// (y-tal, plane 20) and 0.59 m (nlos, plane 19), the same peak pixel.
const README_MIP_CORRELATION: (f64, f64) = (0.995, 0.0005);
const README_VOLUME_CORRELATION: (f64, f64) = (0.84, 0.005);
const YTAL_PEAK_PLANE: usize = 20;
const NLOS_PEAK_PLANE: usize = 19;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/peers")
        .join(name)
}

#[test]
fn diffractio_rs_fixture_reproduces_the_readme_errors() {
    let (peer, dtype) = read_complex(&fixture("diffractio_rs_csp_n256.npy")).unwrap();
    assert_eq!(dtype, NpyDtype::Complex128);
    assert_eq!(peer.shape(), [DIFFRACTIO_N, DIFFRACTIO_N]);
    let g = Grid2::square(DIFFRACTIO_N, DIFFRACTIO_DX).unwrap();
    let reference = BEAM.sample(&g, DIFFRACTIO_Z);
    let floor = REGION * max_abs(reference.iter());
    let peer_err = rel_l2_where(peer.iter(), reference.iter(), |a| a >= floor);

    // nlos on the same input: the RS-I kernel (diffractio's), the FFT convolution, f64.
    let kernel = Kernel::new(
        KernelKind::Rs1,
        BEAM.wavelength_m,
        DIFFRACTIO_Z,
        Direction::Forward,
    )
    .unwrap();
    let opts = PropagationOptions::default().with_method(PropagationMethod::Fft);
    let (ours, _) = propagate_2d(BEAM.sample(&g, 0.0).view(), g, g, kernel, opts).unwrap();
    let ours_err = rel_l2_where(ours.iter(), reference.iter(), |a| a >= floor);
    // A diagnostic only (bounded by the sum of the two errors).
    let between = rel_l2_where(ours.iter(), peer.iter(), |a| a >= floor);
    eprintln!(
        "n = {DIFFRACTIO_N}: rel L2 vs the closed form: diffractio {peer_err:.3e}, nlos \
         {ours_err:.3e}; nlos vs diffractio {between:.3e}"
    );
    assert!(
        (peer_err - README_DIFFRACTIO_REL_L2).abs() <= README_DIGIT,
        "{peer_err:e}"
    );
    assert!(ours_err <= NLOS_REL_L2_MAX, "{ours_err:e}");
    assert!(ours_err < peer_err, "{ours_err:e} vs {peer_err:e}");
}

/// An `(nz, ny, nx)` intensity volume from an NPY file (f32 or f64).
fn volume(path: &std::path::Path) -> ndarray::Array3<f32> {
    let bytes = fs::read(path).unwrap();
    let (a, _): (ArrayD<f32>, _) =
        parse_array(&bytes, &path.display().to_string(), u64::MAX).unwrap();
    a.into_dimensionality::<Ix3>().unwrap()
}

fn argmax(v: &ndarray::Array3<f32>) -> (usize, usize, usize) {
    let (mut best, mut at) = (f32::NEG_INFINITY, (0, 0, 0));
    for (i, &x) in v.indexed_iter() {
        if x > best {
            (best, at) = (x, i);
        }
    }
    at
}

fn mip(v: &ndarray::Array3<f32>) -> ndarray::Array2<f32> {
    v.fold_axis(Axis(0), f32::NEG_INFINITY, |a, &b| a.max(b))
}

#[test]
#[cfg_attr(
    not(feature = "hdf5"),
    ignore = "needs the hdf5 feature: the y-tal fixture was computed from nlos's tal HDF5 capture"
)]
fn ytal_pf_fixture_reproduces_the_readme_comparison() {
    let t = TempDir::new("ytal");
    let (cap, out) = (t.path("capture.hdf5"), t.path("nlos.npy"));
    let mut sim = vec!["simulate", "--output", s(&cap)];
    sim.extend(YTAL_SIMULATE);
    assert_ok(&nlos(&sim));
    let mut rec = vec!["reconstruct", s(&cap), "--output", s(&out)];
    rec.extend(YTAL_RECONSTRUCT);
    assert_ok(&nlos(&rec));

    let theirs = volume(&fixture("ytal_pf_letters_64.npy"));
    let ours = volume(&out);
    assert_eq!(theirs.dim(), (41, 64, 64));
    assert_eq!(ours.dim(), theirs.dim());
    let (pt, pn) = (argmax(&theirs), argmax(&ours));
    let mip_corr = pearson(mip(&theirs).iter(), mip(&ours).iter());
    let vol_corr = pearson(theirs.iter(), ours.iter());
    eprintln!(
        "y-tal vs nlos: peaks (z, y, x) {pt:?} / {pn:?}; correlation of the MIPs {mip_corr:.5}, \
         of the volumes {vol_corr:.5}"
    );
    assert_eq!((pt.1, pt.2), (pn.1, pn.2), "the same peak pixel");
    assert_eq!((pt.0, pn.0), (YTAL_PEAK_PLANE, NLOS_PEAK_PLANE));
    let (want, digit) = README_MIP_CORRELATION;
    assert!((mip_corr - want).abs() <= digit, "{mip_corr}");
    let (want, digit) = README_VOLUME_CORRELATION;
    assert!((vol_corr - want).abs() <= digit, "{vol_corr}");
}
