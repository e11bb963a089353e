//! The predicted error of a reconstruction plan (issue 12): swept over wall sizes, spacings,
//! pulse wavelengths, depth ranges, output windows and acquisitions, each method's complex field
//! `U` against the discrete phasor-field integral summed directly in f64 (the kernel
//! `e^{j2πKr}/r` at every wall-to-voxel offset, written here independently of the library's
//! kernels and FFTs), must not exceed `plan.predicted_error_for(capture)` (the capture's own
//! phasor field) nor `plan.predicted_error()` (a white one).

use ndarray::Array3;
use nlos_core::transient::capture::{Acquisition, SimOptions, Transient};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    Depths, ReconMethod, ReconOptions, ReconstructionPlan, Weighting, phasor_weights, reconstruct,
};
use nlos_core::{Grid1, Grid2};
use nlos_tests::captures;
use num_complex::{Complex32, Complex64};

/// `e^{j2π·turns}` in f64, without the library's phase reduction.
fn cis(turns: f64) -> Complex64 {
    Complex64::from_polar(1.0, std::f64::consts::TAU * turns.fract())
}

/// The reference field `U_ref[z, y, x]`: per kept frequency the phasor field (from the plan's
/// temporal weights, summed in f64) times the point-sampled kernel times the cell area, the
/// non-confocal illumination phase per voxel, summed over frequencies; the input scale undone.
fn direct_field(t: &Transient, plan: &ReconstructionPlan) -> Array3<Complex64> {
    let w = phasor_weights(t, plan).unwrap();
    let data = t.data();
    let (ny, nx, nt) = data.dim();
    let wall = plan.wall_grid();
    let out = plan.output_grid();
    let (nyo, nxo) = out.shape();
    let freqs = &plan.band().freqs;
    let (scale, laser) = match t.acquisition() {
        Acquisition::Confocal => (2.0, None),
        Acquisition::NonConfocal { laser } => (1.0, Some(laser)),
    };
    let cell = wall.x.spacing() * wall.y.spacing();
    let gain = 2f64.powi(w.exponent);
    let phasor: Vec<Vec<Complex64>> = (0..freqs.len())
        .map(|q| {
            let wq = &w.values[q * nt..(q + 1) * nt];
            (0..ny * nx)
                .map(|s| {
                    let (i, j) = (s / nx, s % nx);
                    (0..nt)
                        .map(|n| {
                            let c = wq[n];
                            Complex64::new(f64::from(c.re), f64::from(c.im))
                                * f64::from(data[[i, j, n]])
                        })
                        .sum()
                })
                .collect()
        })
        .collect();
    let mut u = Array3::<Complex64>::zeros((plan.depths().len(), nyo, nxo));
    for (d, &z) in plan.depths().iter().enumerate() {
        for yo in 0..nyo {
            for xo in 0..nxo {
                let (vx, vy) = (out.x.coord(xo), out.y.coord(yo));
                let mut acc = Complex64::new(0.0, 0.0);
                for (q, &f) in freqs.iter().enumerate() {
                    let mut s = Complex64::new(0.0, 0.0);
                    for i in 0..ny {
                        for j in 0..nx {
                            let (dx, dy) = (vx - wall.x.coord(j), vy - wall.y.coord(i));
                            let r = (dx * dx + dy * dy + z * z).sqrt();
                            s += phasor[q][i * nx + j] * cis(scale * f * r) / r;
                        }
                    }
                    if let Some(l) = laser {
                        let dl =
                            ((vx - l[0]).powi(2) + (vy - l[1]).powi(2) + (z - l[2]).powi(2)).sqrt();
                        s *= cis(f * dl);
                    }
                    acc += s;
                }
                u[[d, yo, xo]] = acc * cell * gain;
            }
        }
    }
    u
}

fn rel_l2(a: &Array3<Complex32>, b: &Array3<Complex64>) -> f64 {
    let num: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (Complex64::new(f64::from(x.re), f64::from(x.im)) - y).norm_sqr())
        .sum();
    let den: f64 = b.iter().map(|y| y.norm_sqr()).sum();
    (num / den).sqrt()
}

/// One case of the sweep.
struct Case {
    n: usize,
    spacing: f64,
    lambda_over_spacing: f64,
    depths: (f64, f64, f64),
    points: Vec<(usize, usize, f64)>,
    acquisition: Acquisition,
    /// Output window `(n, first index on the wall grid)`, or the wall.
    window: Option<(usize, usize)>,
}

#[test]
fn every_method_is_within_its_predicted_error() {
    let non_confocal = Acquisition::NonConfocal {
        laser: [0.03, -0.02, 0.0],
    };
    let mut cases = Vec::new();
    for &(n, spacing) in &[(8usize, 0.02), (12, 0.01), (16, 0.02)] {
        for &lam in &[2.0, 3.0, 6.0] {
            for acquisition in [Acquisition::Confocal, non_confocal] {
                let l = n as f64 * spacing;
                cases.push(Case {
                    n,
                    spacing,
                    lambda_over_spacing: lam,
                    depths: (0.25 * l, 1.5 * l, 0.25 * l),
                    points: vec![(n / 2, n / 3, 0.6 * l), (n / 5, n - 2, 1.1 * l)],
                    acquisition,
                    window: None,
                });
            }
        }
    }
    // Near the wall (a tenth of the spacing to a few), and an output window off the centre.
    cases.push(Case {
        n: 12,
        spacing: 0.02,
        lambda_over_spacing: 3.0,
        depths: (0.002, 0.08, 0.026),
        points: vec![(6, 6, 0.04)],
        acquisition: Acquisition::Confocal,
        window: None,
    });
    cases.push(Case {
        n: 16,
        spacing: 0.02,
        lambda_over_spacing: 3.0,
        depths: (0.1, 0.4, 0.1),
        points: vec![(12, 11, 0.2)],
        acquisition: Acquisition::Confocal,
        window: Some((6, 9)),
    });
    let mut worst_ratio = 0.0f64;
    let mut least_spectral = f64::INFINITY;
    let mut checked = 0;
    for c in &cases {
        let wall = Grid2::square(c.n, c.spacing).unwrap();
        let l = c.n as f64 * c.spacing;
        let bin = c.spacing / 4.0;
        let nt = (((2.0 * c.depths.1 + 4.0 * l) / bin) as usize).next_power_of_two();
        let t = captures::point_capture(
            wall,
            &c.points,
            c.acquisition,
            &SimOptions::new(nt, bin),
            1.0,
        );
        let pulse = Pulse::new(c.lambda_over_spacing * c.spacing, 4.0).unwrap();
        let methods: &[ReconMethod] = match c.acquisition {
            Acquisition::Confocal => &[ReconMethod::ConfocalFast, ReconMethod::ConfocalExact],
            Acquisition::NonConfocal { .. } => &[ReconMethod::NonConfocal],
        };
        let output = c.window.map(|(m, first)| {
            let half = (m - 1) as f64 / 2.0 * c.spacing;
            let gx = Grid1::new(m, c.spacing, wall.x.coord(first) + half).unwrap();
            let gy = Grid1::new(m, c.spacing, wall.y.coord(first) + half).unwrap();
            Grid2::new(gx, gy)
        });
        for &m in methods {
            let opts = ReconOptions::default()
                .with_method(m)
                .with_keep_field(true)
                .with_output(output);
            let plan = ReconstructionPlan::new(
                &t,
                &pulse,
                Depths::new(c.depths.0, c.depths.1, c.depths.2),
                &opts,
            )
            .unwrap();
            let white = plan.predicted_error();
            let p = plan.predicted_error_for(&t).unwrap();
            let rec = reconstruct(&t, &plan, None).unwrap();
            let err = rel_l2(rec.field.as_ref().unwrap(), &direct_field(&t, &plan));
            let ratio = err / p.relative_l2;
            println!(
                "n {} Δ {} λ/Δ {} {}: error {err:.3e} predicted {:.3e} (white {:.3e}; \
                 discretisation {:.3e} at f {:.2}, z {:.3}; rounding {:.2e}) ratio {ratio:.3}",
                c.n,
                c.spacing,
                c.lambda_over_spacing,
                m.name(),
                p.relative_l2,
                white.relative_l2,
                p.discretisation,
                p.worst_frequency_cycles_per_m,
                p.worst_depth_m,
                p.rounding
            );
            assert!(p.relative_l2.is_finite() && p.relative_l2 > 0.0);
            assert!(err <= p.relative_l2, "measured {err:.3e} > predicted {p:?}");
            assert!(
                err <= white.relative_l2,
                "measured {err:.3e} > white {white:?}"
            );
            worst_ratio = worst_ratio.max(ratio);
            assert_eq!(p.weighting, Weighting::Capture);
            if m != ReconMethod::ConfocalExact {
                least_spectral = least_spectral.min(ratio);
            }
            checked += 1;
        }
    }
    println!(
        "{checked} plans, worst measured/predicted {worst_ratio:.3}; least for the spectral \
         paths {least_spectral:.3}"
    );
    // The capture-weighted prediction tracks the spectral paths' error (measured 0.16–0.32 of
    // it), rather than only bounding it.
    assert!(least_spectral >= 0.1, "{least_spectral}");
}
