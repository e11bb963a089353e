//! What a second backend (the GPU) uploads to run the fast confocal path —
//! `ReconstructionPlan::spectral_tables` and `phasor_weights` — evaluated here on the host in
//! f64 by an independent code path (a direct temporal sum, naive 2D DFTs, the tables' fixed-point
//! phases) reproduces the CPU reconstruction (its FFTs, stepped phases and f64 re-seeds): so a
//! backend that evaluates the same tables differs from the CPU only by its own round-off.

use ndarray::Array3;
use nlos_core::metrics::rel_l2;
use nlos_core::transient::capture::{Acquisition, SimOptions, Transient};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    CpuReconstructor, Depths, ReconMethod, ReconOptions, Reconstruct, Reconstruction,
    ReconstructionPlan, Timings, finish, phasor_weights,
};
use nlos_core::{Complex32, Complex64, Grid2, NlosError};
use nlos_tests::captures::{argmax3, field_rel_l2, point_capture};

/// The f64 emulation against the CPU's f32 volume: the CPU's round-off (f32 FFTs, phases
/// stepped in f32 between f64 re-seeds), measured 2.5e-7 (intensity) and 1.5e-7 (field) on
/// this scene.
const EMULATION_REL_L2: f64 = 1e-5;

fn capture(n: usize, points: &[(usize, usize, f64)], scale: f32) -> Transient {
    let g = Grid2::square(n, 0.02).unwrap();
    let opts = SimOptions::new(512, 0.005);
    point_capture(g, points, Acquisition::Confocal, &opts, scale)
}

/// Naive DFT along one axis of a row-major `rows × cols` array, `sign` −1 forward.
fn dft_axis(a: &mut [Complex64], rows: usize, cols: usize, along_rows: bool, sign: f64) {
    let (n, lines) = if along_rows {
        (cols, rows)
    } else {
        (rows, cols)
    };
    let at = |line: usize, k: usize| {
        if along_rows {
            line * cols + k
        } else {
            k * cols + line
        }
    };
    let mut tmp = vec![Complex64::new(0.0, 0.0); n];
    for line in 0..lines {
        for (k, o) in tmp.iter_mut().enumerate() {
            *o = (0..n)
                .map(|m| {
                    let ang = sign * std::f64::consts::TAU * ((k * m) % n) as f64 / n as f64;
                    a[at(line, m)] * Complex64::from_polar(1.0, ang)
                })
                .sum();
        }
        for (k, v) in tmp.iter().enumerate() {
            a[at(line, k)] = *v;
        }
    }
}

/// The GPU's algorithm in f64 on the host, from the uploaded tables only.
fn emulate(t: &Transient, plan: &ReconstructionPlan) -> Reconstruction {
    let w = phasor_weights(t, plan).unwrap();
    let tab = plan.spectral_tables().unwrap();
    let (npy, npx) = tab.padded;
    let np = npy * npx;
    let (ny, nx) = t.grid().shape();
    let (nz, nyo, nxo) = plan.output_shape();
    let nt = t.nt();
    let c64 = |c: Complex32| Complex64::new(f64::from(c.re), f64::from(c.im));
    let mut seeds = vec![Complex64::new(0.0, 0.0); tab.frequencies * np];
    for q in 0..tab.frequencies {
        let plane = &mut seeds[q * np..(q + 1) * np];
        for iy in 0..ny {
            for ix in 0..nx {
                plane[iy * npx + ix] = (0..nt)
                    .map(|n| f64::from(t.data()[[iy, ix, n]]) * c64(w.values[q * nt + n]))
                    .sum();
            }
        }
        dft_axis(plane, npy, npx, true, -1.0);
        dft_axis(plane, npy, npx, false, -1.0);
        for (i, s) in plane.iter_mut().enumerate() {
            *s *= c64(tab.transfer[q * np + i]);
        }
    }
    let mut field = Array3::<Complex32>::zeros((nz, nyo, nxo));
    for d in 0..nz {
        let mut acc = vec![Complex64::new(0.0, 0.0); np];
        for (e, s) in seeds.iter().enumerate() {
            if (d as u32) < tab.count[e] {
                let u = tab.phase0[e].wrapping_add((d as u32).wrapping_mul(tab.phase_step[e]));
                let turns = f64::from(u as i32) / 4_294_967_296.0
                    + d as f64 * f64::from(tab.step_residual[e]);
                acc[e % np] += s * Complex64::from_polar(1.0, std::f64::consts::TAU * turns);
            }
        }
        dft_axis(&mut acc, npy, npx, false, 1.0);
        dft_axis(&mut acc, npy, npx, true, 1.0);
        for i in 0..nyo {
            for j in 0..nxo {
                let v = acc[i * npx + j] / np as f64;
                field[[d, i, j]] = Complex32::new(v.re as f32, v.im as f32);
            }
        }
    }
    finish(plan, &w, field, Timings::default()).unwrap()
}

fn plan_for(t: &Transient, keep_field: bool) -> ReconstructionPlan {
    let opts = ReconOptions::default()
        .with_method(ReconMethod::ConfocalFast)
        .with_keep_field(keep_field);
    let pulse = Pulse::new(0.06, 4.0).unwrap();
    ReconstructionPlan::new(t, &pulse, Depths::new(0.3, 0.7, 0.02), &opts).unwrap()
}

#[test]
fn the_uploaded_tables_reproduce_the_cpu_volume() {
    // Counts far above 1 exercise the power-of-two input scale the weights carry.
    let t = capture(16, &[(5, 9, 0.45), (11, 4, 0.55)], 3.0e6);
    let plan = plan_for(&t, true);
    let cpu = CpuReconstructor::new(plan.clone());
    let reference = cpu.reconstruct(&t, None).unwrap();
    let emulated = emulate(&t, &plan);
    let as_f64 = |v: &Array3<f32>| v.mapv(f64::from);
    let err = rel_l2(
        as_f64(&emulated.intensity).view(),
        as_f64(&reference.intensity).view(),
    );
    let field_err = field_rel_l2(
        emulated.field.as_ref().unwrap(),
        reference.field.as_ref().unwrap(),
    );
    println!(
        "tables emulated in f64 vs the CPU path: intensity rel L2 {err:.3e}, field {field_err:.3e} \
         (bound {EMULATION_REL_L2:e}); padded {:?}, {} frequencies, {} depths",
        plan.padded(),
        plan.band().len(),
        plan.depths().len()
    );
    assert!(err < EMULATION_REL_L2, "{err}");
    assert!(field_err < EMULATION_REL_L2, "{field_err}");
    assert_eq!(argmax3(&emulated.intensity), argmax3(&reference.intensity));
}

#[test]
fn tables_and_weights_refuse_what_they_cannot_run() {
    let t = capture(8, &[(3, 4, 0.5)], 1.0);
    let opts = ReconOptions::default().with_method(ReconMethod::ConfocalExact);
    let pulse = Pulse::new(0.06, 4.0).unwrap();
    let exact = ReconstructionPlan::new(&t, &pulse, Depths::new(0.3, 0.7, 0.02), &opts).unwrap();
    assert!(matches!(
        exact.spectral_tables(),
        Err(NlosError::OptionNotSupported { .. })
    ));
    // Weights for a capture other than the plan's.
    let other = capture(9, &[(3, 4, 0.5)], 1.0);
    let plan = plan_for(&t, false);
    assert!(matches!(
        phasor_weights(&other, &plan),
        Err(NlosError::ShapeMismatch { .. })
    ));
    // A field of another shape.
    let w = phasor_weights(&t, &plan).unwrap();
    let wrong = Array3::<Complex32>::zeros((1, 2, 3));
    assert!(matches!(
        finish(&plan, &w, wrong, Timings::default()),
        Err(NlosError::ShapeMismatch { .. })
    ));
}
