//! The plans' predicted errors against measured ones (issue 12): white and sharp-edged inputs
//! against the direct sum of cell integrals (the `cells` reference), smooth fields against a
//! point sum on a finer grid (the `samples` reference), f32 rounding, and the planner's choices
//! on the cases that used to give a wrong answer without a warning.

use ndarray::{Array1, Array2};
use nlos_core::metrics::rel_l2;
use nlos_core::propagation::{
    ErrorReference, FieldSpectrum, Plan, PropagationMethod, PropagationOptions, Propagator,
    Sampling, Warning,
};
use nlos_core::{Direction, Grid1, Grid2, Kernel, KernelKind, Precision};
use nlos_tests::Rng;
use num_complex::Complex64;

/// Predictions up to this are ones the planner may accept; below it every measured error must be
/// within the prediction. Above it a prediction means "wrong by order one" (module docs of
/// `propagation::error`): measured up to 4.2× a prediction of 47 for a slit under a Fresnel
/// kernel at 4× Nyquist (15 of the 3,240 1D cases exceed a prediction above it).
const ACCEPTABLE: f64 = 0.1;

fn transfer(kind: KernelKind) -> PropagationMethod {
    if kind == KernelKind::Fresnel {
        PropagationMethod::FresnelTf
    } else {
        PropagationMethod::Asm
    }
}

fn white1(n: usize, seed: u64) -> Array1<Complex64> {
    let mut r = Rng::new(seed);
    Array1::from_shape_fn(n, |_| {
        Complex64::from_polar(1.0, r.uniform() * std::f64::consts::TAU)
    })
}

fn slit1(n: usize) -> Array1<Complex64> {
    let c = (n as f64 - 1.0) / 2.0;
    Array1::from_shape_fn(n, |j| {
        Complex64::new(
            f64::from(u8::from((j as f64 - c).abs() <= n as f64 / 4.0)),
            0.0,
        )
    })
}

fn white2(ny: usize, nx: usize, seed: u64) -> Array2<Complex64> {
    let mut r = Rng::new(seed);
    Array2::from_shape_fn((ny, nx), |_| {
        Complex64::from_polar(1.0, r.uniform() * std::f64::consts::TAU)
    })
}

fn square2(ny: usize, nx: usize) -> Array2<Complex64> {
    let (cy, cx) = ((ny as f64 - 1.0) / 2.0, (nx as f64 - 1.0) / 2.0);
    Array2::from_shape_fn((ny, nx), |(i, j)| {
        let inside =
            (i as f64 - cy).abs() <= ny as f64 / 4.0 && (j as f64 - cx).abs() <= nx as f64 / 4.0;
        Complex64::new(f64::from(u8::from(inside)), 0.0)
    })
}

fn run1(
    g: Grid1,
    k: Kernel,
    o: PropagationOptions,
    f: &Array1<Complex64>,
) -> (Plan, Array1<Complex64>) {
    let p = Plan::new_1d(g, g, k, o).unwrap();
    let y = Propagator::new(&p).unwrap().propagate_1d(f.view()).unwrap();
    (p, y)
}

fn run2(
    g: Grid2,
    k: Kernel,
    o: PropagationOptions,
    f: &Array2<Complex64>,
) -> (Plan, Array2<Complex64>) {
    let p = Plan::new_2d(g, g, k, o).unwrap();
    let y = Propagator::new(&p).unwrap().propagate_2d(f.view()).unwrap();
    (p, y)
}

fn cells() -> PropagationOptions {
    PropagationOptions::default().with_reference(ErrorReference::Cells)
}

/// The methods compared: every sampling rule and precision of the FFT path, the transfer
/// function, and the planner's own choice.
fn variants(kind: KernelKind) -> Vec<(PropagationMethod, Sampling, Precision)> {
    use PropagationMethod as M;
    vec![
        (M::Fft, Sampling::Point, Precision::F64),
        (M::Fft, Sampling::Cell, Precision::F64),
        (M::Fft, Sampling::Cell, Precision::F32),
        (transfer(kind), Sampling::Point, Precision::F64),
        (M::Auto, Sampling::Auto, Precision::F64),
    ]
}

/// Tallies of one sweep: cases, exceptions among acceptable predictions, exceptions above.
#[derive(Default)]
struct Tally {
    cases: usize,
    worst_acceptable: f64,
    above: Vec<String>,
    failures: Vec<String>,
}

impl Tally {
    fn add(&mut self, what: String, measured: f64, plan: &Plan) {
        self.cases += 1;
        if std::env::var_os("NLOS_PRINT_CASES").is_some() {
            println!(
                "{what}: measured {measured:.3e} predicted {}",
                plan.predicted_error()
            );
        }
        let p = plan
            .predicted_error()
            .relative_l2
            .unwrap_or_else(|| panic!("{what}: no prediction: {}", plan.predicted_error()));
        if p <= ACCEPTABLE {
            self.worst_acceptable = self.worst_acceptable.max(measured / p);
            if measured > p {
                self.failures.push(format!(
                    "{what}: measured {measured:.3e} > predicted {p:.3e}"
                ));
            }
        } else if measured > p {
            self.above.push(format!(
                "{what}: measured {measured:.3e} > predicted {p:.3e}"
            ));
        }
    }

    fn check(&self, name: &str) {
        println!(
            "{name}: {} cases; worst measured/predicted where predicted <= {ACCEPTABLE}: {:.3}; {} above it exceed their prediction",
            self.cases,
            self.worst_acceptable,
            self.above.len()
        );
        for a in &self.above {
            println!("  above: {a}");
        }
        assert!(
            self.failures.is_empty(),
            "{name}:\n{}",
            self.failures.join("\n")
        );
    }
}

#[test]
fn cells_reference_1d_sweep_stays_within_prediction() {
    let d = 1.0;
    let mut t = Tally::default();
    for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
        for lam in [0.5, 2.0, 8.0] {
            for zr in [0.01, 0.3, 1.0, 3.1, 10.0, 100.0] {
                for n in [1usize, 2, 3, 17, 64, 200] {
                    let g = Grid1::centered(n, d).unwrap();
                    let k = Kernel::new(kind, lam, zr * d, Direction::Forward).unwrap();
                    for (name, f) in [("white", white1(n, 7 + n as u64)), ("slit", slit1(n))] {
                        let reference = cells()
                            .with_method(PropagationMethod::Direct)
                            .with_sampling(Sampling::Cell);
                        let (_, want) = run1(g, k, reference, &f);
                        for (m, s, prec) in variants(kind) {
                            let o = cells().with_method(m).with_sampling(s).with_precision(prec);
                            let (p, y) = run1(g, k, o, &f);
                            let e = rel_l2(y.as_slice().unwrap(), want.as_slice().unwrap());
                            t.add(
                                format!(
                                    "{kind:?} lambda={lam} z={zr} n={n} {name} {}-{}-{}",
                                    p.method().name(),
                                    p.sampling().name(),
                                    prec.name()
                                ),
                                e,
                                &p,
                            );
                        }
                    }
                }
            }
        }
    }
    t.check("1D, cells reference");
}

#[test]
fn cells_reference_2d_sweep_stays_within_prediction() {
    let d = 1.0;
    let mut t = Tally::default();
    for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
        for lam in [0.5, 2.0, 8.0] {
            for zr in [0.3, 3.1, 30.0] {
                for (ny, nx) in [(1usize, 1usize), (1, 16), (3, 5), (12, 12), (20, 24)] {
                    let g = Grid2::new(
                        Grid1::centered(nx, d).unwrap(),
                        Grid1::centered(ny, 1.25 * d).unwrap(),
                    );
                    let k = Kernel::new(kind, lam, zr * d, Direction::Forward).unwrap();
                    for (name, f) in [("white", white2(ny, nx, 11)), ("square", square2(ny, nx))] {
                        let reference = cells()
                            .with_method(PropagationMethod::Direct)
                            .with_sampling(Sampling::Cell);
                        let (_, want) = run2(g, k, reference, &f);
                        for (m, s, prec) in variants(kind) {
                            let o = cells().with_method(m).with_sampling(s).with_precision(prec);
                            let (p, y) = run2(g, k, o, &f);
                            let e = rel_l2(y.as_slice().unwrap(), want.as_slice().unwrap());
                            t.add(
                                format!(
                                    "{kind:?} lambda={lam} z={zr} {ny}x{nx} {name} {}-{}-{}",
                                    p.method().name(),
                                    p.sampling().name(),
                                    prec.name()
                                ),
                                e,
                                &p,
                            );
                        }
                    }
                }
            }
        }
    }
    t.check("2D, cells reference");
}

/// A Gaussian of 1/e half width `w` on `n` samples of spacing `d`, refined `r` times (every
/// `r`-th sample on the coarse grid).
fn gaussian1(n: usize, d: f64, w: f64, r: usize) -> (Grid1, Array1<Complex64>) {
    let nf = r * (n - 1) + 1;
    let g = Grid1::centered(nf, d / r as f64).unwrap();
    let xs = g.coords();
    // A tilt of a tenth of Nyquist: complex, not symmetric.
    let f = Array1::from_shape_fn(nf, |j| {
        Complex64::from_polar(
            (-(xs[j] / w).powi(2)).exp(),
            0.1 * std::f64::consts::PI * xs[j] / d,
        )
    });
    (g, f)
}

/// `∫ e^{−x²/w² + jax} h(x_n − x) dx` for the 1D Fresnel kernel
/// `h(u) = e^{jkz} e^{jπu²/(λz)} / √(jλz)`: `√(π/A) e^{B²/(4A) + C}` with `A = 1/w² − jπ/(λz)`,
/// `B = j(a − 2πx_n/(λz))`, `C = jπx_n²/(λz)`.
fn fresnel_gaussian(xn: f64, w: f64, a: f64, lam: f64, z: f64) -> Complex64 {
    use std::f64::consts::PI;
    let j = Complex64::new(0.0, 1.0);
    let big_a = Complex64::new(1.0 / (w * w), -PI / (lam * z));
    let b = j * (a - 2.0 * PI * xn / (lam * z));
    let c = j * (PI * xn * xn / (lam * z));
    let carrier = Complex64::from_polar(1.0, 2.0 * PI * z / lam);
    let amp = Complex64::from_polar(1.0, -PI / 4.0) / (lam * z).sqrt();
    carrier * amp * (PI / big_a).sqrt() * (b * b / (4.0 * big_a) + c).exp()
}

#[test]
fn samples_reference_smooth_fields_stay_within_prediction() {
    let d = 1.0;
    let n = 65;
    let mut t = Tally::default();
    for kind in [KernelKind::Rsd, KernelKind::Rs1, KernelKind::Fresnel] {
        for lam in [2.0, 8.0] {
            for zr in [0.5, 1.0, 3.0, 10.0, 40.0] {
                let k = Kernel::new(kind, lam, zr * d, Direction::Forward).unwrap();
                let (g, f) = gaussian1(n, d, 5.0 * d, 1);
                let spectrum = FieldSpectrum::of_1d(f.view());
                assert_eq!(
                    spectrum.reference(1e-5),
                    ErrorReference::Samples,
                    "{spectrum:?}"
                );
                // The independent reference: the Fresnel integral of the Gaussian in closed form;
                // for RSD and RS-I the point sum on an 8x finer grid (whose kernel samples do
                // not alias, unlike the Fresnel chirp's).
                let want: Vec<Complex64> = if kind == KernelKind::Fresnel {
                    g.coords()
                        .iter()
                        .map(|&x| {
                            fresnel_gaussian(
                                x,
                                5.0 * d,
                                0.1 * std::f64::consts::PI / d,
                                lam,
                                zr * d,
                            )
                        })
                        .collect()
                } else {
                    let (gf, ff) = gaussian1(n, d, 5.0 * d, 8);
                    let fine = PropagationOptions::default()
                        .with_method(PropagationMethod::Direct)
                        .with_sampling(Sampling::Point);
                    let (_, yf) = run1(gf, k, fine, &ff);
                    yf.iter().step_by(8).copied().collect()
                };
                let base = PropagationOptions::default().with_field(Some(spectrum));
                for (m, s) in [
                    (PropagationMethod::Fft, Sampling::Point),
                    (PropagationMethod::Fft, Sampling::Cell),
                    (PropagationMethod::Auto, Sampling::Auto),
                ] {
                    let (p, y) = run1(g, k, base.with_method(m).with_sampling(s), &f);
                    if p.predicted_error().relative_l2.is_none() {
                        continue;
                    }
                    let e = rel_l2(y.as_slice().unwrap(), &want[..]);
                    t.add(
                        format!(
                            "{kind:?} lambda={lam} z={zr} gaussian {}-{}",
                            p.method().name(),
                            p.sampling().name()
                        ),
                        e,
                        &p,
                    );
                }
            }
        }
    }
    t.check("1D smooth, samples reference");
}

#[test]
fn field_spectrum_tells_smooth_fields_from_edges() {
    let (_, smooth) = gaussian1(64, 1.0, 6.0, 1);
    let s = FieldSpectrum::of_1d(smooth.view());
    assert_eq!(s.reference(1e-3), ErrorReference::Samples, "{s:?}");
    let e = FieldSpectrum::of_1d(slit1(64).view());
    assert_eq!(e.reference(1e-3), ErrorReference::Cells, "{e:?}");
    let w = FieldSpectrum::of_2d(white2(16, 16, 3).view());
    assert!(w.tail_fraction > 0.5, "{w:?}");
    assert_eq!(w.reference(1e-3), ErrorReference::Cells);
}

/// The first silent case: `fft` just above the fixed near-field switch (z = 3.1Δ,
/// Δ = λ/2, a sharp-edged aperture) was 4.6 % (rs1) and 10 % (rsd) off with no warning. With the
/// cells reference the planner now picks cell integrals there, and point samples carry a
/// prediction above the tolerance and a warning.
#[test]
fn sharp_aperture_just_above_three_spacings_plans_cells() {
    let d = 0.5;
    for kind in [KernelKind::Rsd, KernelKind::Rs1] {
        let g = Grid2::new(
            Grid1::centered(24, d).unwrap(),
            Grid1::centered(24, d).unwrap(),
        );
        let f = square2(24, 24);
        let k = Kernel::new(kind, 1.0, 3.1 * d, Direction::Forward).unwrap();
        let reference = cells()
            .with_method(PropagationMethod::Direct)
            .with_sampling(Sampling::Cell);
        let (_, want) = run2(g, k, reference, &f);
        let (auto, y) = run2(g, k, cells(), &f);
        assert_eq!(auto.sampling(), Sampling::Cell, "{auto}");
        let e = rel_l2(y.as_slice().unwrap(), want.as_slice().unwrap());
        assert!(e < 1e-12, "{kind:?}: auto {e:e}");
        let (point, y) = run2(
            g,
            k,
            cells()
                .with_method(PropagationMethod::Fft)
                .with_sampling(Sampling::Point),
            &f,
        );
        let e = rel_l2(y.as_slice().unwrap(), want.as_slice().unwrap());
        let pred = point.predicted_error().relative_l2.unwrap();
        assert!(
            e > 1e-3 && e <= pred,
            "{kind:?}: point {e:e} predicted {pred:e}"
        );
        assert!(
            point
                .diagnostics()
                .warnings
                .iter()
                .any(|w| matches!(w, Warning::PredictedError { .. })),
            "{point}"
        );
    }
}

/// The issue's `asm` cases: an output window much larger than the input in the far field, and
/// axes of 1–3 samples, were 24–46 % and 0.4–5.7× off. The transfer-function method is now
/// predicted and warned about there, and `auto` with the cells reference does not pick it.
#[test]
fn transfer_function_outside_its_domain_is_predicted_and_avoided() {
    // Far field, output 8x the input.
    let gi = Grid1::centered(32, 1.0).unwrap();
    let go = Grid1::centered(256, 1.0).unwrap();
    let f = slit1(32);
    let k = Kernel::new(KernelKind::Rsd, 1.0, 2000.0, Direction::Forward).unwrap();
    let reference = Plan::new_1d(
        gi,
        go,
        k,
        cells()
            .with_method(PropagationMethod::Direct)
            .with_sampling(Sampling::Cell),
    )
    .unwrap();
    let want = Propagator::new(&reference)
        .unwrap()
        .propagate_1d(f.view())
        .unwrap();
    let asm = Plan::new_1d(gi, go, k, cells().with_method(PropagationMethod::Asm)).unwrap();
    let y = Propagator::new(&asm)
        .unwrap()
        .propagate_1d(f.view())
        .unwrap();
    let e = rel_l2(y.as_slice().unwrap(), want.as_slice().unwrap());
    let pred = asm.predicted_error().relative_l2.unwrap();
    println!("far field asm: measured {e:.3e}, predicted {pred:.3e}");
    assert!(
        pred > 1e-2 && e <= pred,
        "measured {e:e} predicted {pred:e}"
    );
    assert!(
        asm.diagnostics()
            .warnings
            .iter()
            .any(|w| matches!(w, Warning::PredictedError { .. }))
    );
    let auto = Plan::new_1d(gi, go, k, cells()).unwrap();
    assert_ne!(auto.method(), PropagationMethod::Asm, "{auto}");
    let y = Propagator::new(&auto)
        .unwrap()
        .propagate_1d(f.view())
        .unwrap();
    assert!(rel_l2(y.as_slice().unwrap(), want.as_slice().unwrap()) < 1e-12);
    // Axes of 1, 2 and 3 samples.
    for ny in [1usize, 2, 3] {
        let g = Grid2::new(
            Grid1::centered(32, 1.0).unwrap(),
            Grid1::centered(ny, 1.0).unwrap(),
        );
        let f = white2(ny, 32, 5);
        let k = Kernel::new(KernelKind::Rsd, 8.0, 100.0, Direction::Forward).unwrap();
        let reference = cells()
            .with_method(PropagationMethod::Direct)
            .with_sampling(Sampling::Cell);
        let (_, want) = run2(g, k, reference, &f);
        let (asm, y) = run2(g, k, cells().with_method(PropagationMethod::Asm), &f);
        let e = rel_l2(y.as_slice().unwrap(), want.as_slice().unwrap());
        let pred = asm.predicted_error().relative_l2.unwrap();
        println!("{ny} x 32 asm: measured {e:.3e}, predicted {pred:.3e}");
        assert!(
            e > 0.1 && e <= pred,
            "{ny} rows: measured {e:e} predicted {pred:e}"
        );
        let (auto, _) = run2(g, k, cells(), &f);
        assert_ne!(auto.method(), PropagationMethod::Asm, "{auto}");
    }
}

#[test]
fn strict_refuses_a_plan_predicted_above_the_tolerance() {
    let g = Grid1::centered(64, 0.5).unwrap();
    let k = Kernel::new(KernelKind::Rsd, 1.0, 1.55, Direction::Forward).unwrap();
    let o = cells()
        .with_method(PropagationMethod::Fft)
        .with_sampling(Sampling::Point);
    let predicted = Plan::new_1d(g, g, k, o)
        .unwrap()
        .predicted_error()
        .relative_l2
        .unwrap();
    assert!(predicted > 1e-3 && predicted < 1.0, "{predicted:e}");
    let e = Plan::new_1d(g, g, k, o.with_strict(true))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("predicted relative error") && e.contains("tolerance"),
        "{e}"
    );
    // A tolerance above the prediction accepts it.
    let loose = o.with_strict(true).with_tolerance(Some(1.01 * predicted));
    assert!(Plan::new_1d(g, g, k, loose).is_ok());
    let bad = Plan::new_1d(g, g, k, o.with_tolerance(Some(-1.0)))
        .unwrap_err()
        .to_string();
    assert!(
        bad.contains("tolerance") && bad.contains("1e-300 to 1"),
        "{bad}"
    );
}

/// Degenerate inputs: a zero field (an empty aperture), one open sample, sizes 1 and 2, under
/// every method and both references: a finite output and a finite prediction (or a stated reason
/// for none), never a panic; NaN and infinity are refused by the propagator with an error, and
/// their spectrum summary does not panic either.
#[test]
fn degenerate_fields_give_finite_outputs_and_predictions() {
    use PropagationMethod as M;
    let k = Kernel::new(KernelKind::Rsd, 1.0, 3.0, Direction::Forward).unwrap();
    for n in [1usize, 2, 7] {
        let g = Grid1::centered(n, 0.5).unwrap();
        let zero = Array1::<Complex64>::zeros(n);
        let mut one = zero.clone();
        one[n / 2] = Complex64::new(1.0, 0.0);
        for f in [&zero, &one] {
            let spectrum = FieldSpectrum::of_1d(f.view());
            for reference in [ErrorReference::Cells, ErrorReference::Samples] {
                for (m, s) in [
                    (M::Fft, Sampling::Point),
                    (M::Fft, Sampling::Cell),
                    (M::Asm, Sampling::Point),
                    (M::Direct, Sampling::Point),
                    (M::Auto, Sampling::Auto),
                ] {
                    let o = PropagationOptions::default()
                        .with_method(m)
                        .with_sampling(s)
                        .with_reference(reference)
                        .with_field(Some(spectrum));
                    let (p, y) = run1(g, k, o, f);
                    assert!(
                        y.iter().all(|v| v.re.is_finite() && v.im.is_finite()),
                        "n = {n} {m:?}"
                    );
                    let pe = p.predicted_error();
                    assert!(
                        pe.relative_l2.is_some_and(f64::is_finite) || pe.unavailable.is_some(),
                        "n = {n} {m:?}: {pe:?}"
                    );
                }
            }
        }
        let mut bad = one.clone();
        bad[0] = Complex64::new(f64::NAN, 0.0);
        let _ = FieldSpectrum::of_1d(bad.view());
        let p = Plan::new_1d(g, g, k, PropagationOptions::default()).unwrap();
        assert!(
            Propagator::new(&p)
                .unwrap()
                .propagate_1d(bad.view())
                .is_err()
        );
        bad[0] = Complex64::new(f64::INFINITY, 0.0);
        assert!(
            Propagator::new(&p)
                .unwrap()
                .propagate_1d(bad.view())
                .is_err()
        );
    }
}
