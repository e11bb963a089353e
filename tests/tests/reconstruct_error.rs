//! The predicted error of a reconstruction plan (issue 12): swept over wall sizes, spacings,
//! pulse wavelengths, depth ranges, output windows and acquisitions, each method's complex field
//! `U` against the discrete phasor-field integral summed directly in f64 (`direct_field`: the
//! kernel `e^{j2πKr}/r` at every wall-to-voxel offset, no FFT, transfer function or kernel
//! table; the exact path, which shares none of its code, agrees with it to 0.9–1.9e-7), must
//! not exceed `plan.predicted_error_for(capture)` (the capture's own
//! phasor field) nor `plan.predicted_error()` (a white one).

use nlos_core::metrics::rel_l2;
use nlos_core::transient::capture::{Acquisition, SimOptions};
use nlos_core::transient::phasor::Pulse;
use nlos_core::transient::reconstruct::{
    Depths, ReconMethod, ReconOptions, ReconstructionPlan, Weighting, direct_field, reconstruct,
};
use nlos_core::{Grid1, Grid2};
use nlos_tests::captures;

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
            let err = rel_l2(
                rec.field.as_ref().unwrap(),
                &direct_field(&t, &plan).unwrap(),
            );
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

/// The capture's spectra are sampled once and serve every plan with the same band and padding
/// (fast and exact give what `predicted_error_for` gives), and are refused for a plan padded
/// otherwise (another output window).
#[test]
fn capture_spectra_are_shared_only_where_they_fit() {
    let wall = Grid2::square(12, 0.02).unwrap();
    let t = captures::point_capture(
        wall,
        &[(6, 4, 0.2)],
        Acquisition::Confocal,
        &SimOptions::new(512, 0.005),
        1.0,
    );
    let pulse = Pulse::new(0.06, 4.0).unwrap();
    let depths = Depths::new(0.1, 0.3, 0.05);
    let plan = |m: ReconMethod, output: Option<Grid2>| {
        let opts = ReconOptions::default().with_method(m).with_output(output);
        ReconstructionPlan::new(&t, &pulse, depths, &opts).unwrap()
    };
    let fast = plan(ReconMethod::ConfocalFast, None);
    let exact = plan(ReconMethod::ConfocalExact, None);
    let spectra = fast.capture_spectra(&t).unwrap();
    assert_eq!(
        exact.predicted_error_with(&spectra).unwrap(),
        exact.predicted_error_for(&t).unwrap()
    );
    assert_eq!(
        fast.predicted_error_with(&spectra).unwrap(),
        fast.predicted_error_for(&t).unwrap()
    );
    let g = Grid1::new(4, 0.02, 0.0).unwrap();
    let windowed = plan(ReconMethod::ConfocalFast, Some(Grid2::new(g, g)));
    assert_ne!(windowed.padded(), fast.padded());
    let e = windowed.predicted_error_with(&spectra).unwrap_err();
    assert!(
        e.to_string().contains("another kept band or padding"),
        "{e}"
    );
}
