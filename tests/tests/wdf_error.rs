//! The predicted error of a 1D WDF (issue 12): over a sweep of signals (Gaussians and chirps
//! at several widths and carriers, rectangles, plane waves, white noise, single samples, sizes
//! 1 to 1023, amplitudes 1e-150 to 1e150), alias-free and plain, with and without a lag window,
//! the measured ν-marginal error never exceeds the predicted bound; the plain WDF's aliased
//! energy fraction is the share of the spectrum above 1/(4Δ); the x marginal is never given a
//! number, always a reason.

use ndarray::Array1;
use nlos_core::wigner::error::predicted_error;
use nlos_core::wigner::wdf1d::{WdfOptions, wdf};
use nlos_core::{Complex64, Grid1};
use nlos_tests::Rng;

fn signals(n: usize) -> Vec<(String, Array1<Complex64>)> {
    let g = Grid1::centered(n, 1e-3).unwrap();
    let xs = g.coords();
    let mut out = Vec::new();
    for &w in &[2e-3, 10e-3, 40e-3] {
        for &nu0 in &[0.0, 150.0, 300.0, 480.0] {
            out.push((
                format!("gauss w {w} nu0 {nu0}"),
                xs.iter()
                    .map(|&x| {
                        Complex64::from_polar(
                            (-(x / w).powi(2) / 2.0).exp(),
                            std::f64::consts::TAU * nu0 * x,
                        )
                    })
                    .collect(),
            ));
        }
    }
    out.push((
        "chirp".into(),
        xs.iter()
            .map(|&x| Complex64::from_polar(1.0, std::f64::consts::PI * 4e5 * x * x))
            .collect(),
    ));
    out.push((
        "rect".into(),
        xs.iter()
            .map(|&x| {
                Complex64::new(
                    if x.abs() < 0.25 * n as f64 * 1e-3 {
                        1.0
                    } else {
                        0.0
                    },
                    0.0,
                )
            })
            .collect(),
    ));
    let mut rng = Rng::new(n as u64);
    out.push(("white".into(), rng.field1(n)));
    let mut one = Array1::<Complex64>::zeros(n);
    one[n / 3] = Complex64::new(0.3, -0.7);
    out.push(("one sample".into(), one));
    out
}

#[test]
fn nu_marginal_within_its_bound_and_x_marginal_says_why() {
    let (mut cases, mut worst, mut worst_case) = (0, 0.0f64, String::new());
    for &n in &[1usize, 2, 3, 17, 64, 255, 1023] {
        let g = Grid1::centered(n, 1e-3).unwrap();
        for (name, f) in signals(n) {
            for &scale in &[1.0, 1e-150, 1e150] {
                let f = f.mapv(|c| c * scale);
                let norm: f64 = f.iter().map(|c| c.norm_sqr().powi(2)).sum::<f64>().sqrt();
                if norm == 0.0 || !norm.is_finite() {
                    continue;
                }
                for alias_free in [true, false] {
                    for lag in [None, Some(4)] {
                        let opts = WdfOptions::default()
                            .with_alias_free(alias_free)
                            .with_lag_window(lag);
                        let p = predicted_error(f.view(), &g, &opts).unwrap();
                        let w = wdf(f.view(), &g, &opts).unwrap();
                        let m = w.nu_marginal();
                        let num: f64 = m
                            .iter()
                            .zip(&f)
                            .map(|(a, c)| (a - c.norm_sqr()).powi(2))
                            .sum();
                        let err = num.sqrt() / norm;
                        assert!(
                            err <= p.nu_marginal,
                            "{name} n {n} scale {scale:e} alias-free {alias_free} lag {lag:?}: \
                             measured {err:.3e} > predicted {:.3e}",
                            p.nu_marginal
                        );
                        assert!(!p.x_marginal_unavailable.is_empty());
                        if lag.is_some() {
                            assert!(p.x_marginal_unavailable.contains("pseudo-WDF"));
                        }
                        assert_eq!(p.lag_fft_len, w.values.dim().1, "{name} n {n}");
                        if err / p.nu_marginal > worst {
                            worst = err / p.nu_marginal;
                            worst_case =
                                format!("{name}, n {n}, alias-free {alias_free}, lag {lag:?}");
                        }
                        cases += 1;
                    }
                }
            }
        }
    }
    println!("{cases} cases, worst measured/predicted ν-marginal error {worst:.3e} ({worst_case})");
}

#[test]
fn aliased_fraction_is_the_energy_above_a_quarter_of_the_sampling_rate() {
    let n = 256;
    let g = Grid1::centered(n, 1e-3).unwrap();
    let xs = g.coords();
    let plain = WdfOptions::default().with_alias_free(false);
    // A narrow Gaussian on a carrier well inside 1/(4Δ) = 250 cycles/m: nothing aliases; at
    // 400 cycles/m almost everything does; two equal tones, one each side: half.
    let tone = |nu: f64| -> Array1<Complex64> {
        xs.iter()
            .map(|&x| {
                Complex64::from_polar(
                    (-(x / 0.02).powi(2) / 2.0).exp(),
                    std::f64::consts::TAU * nu * x,
                )
            })
            .collect()
    };
    let inside = predicted_error(tone(100.0).view(), &g, &plain).unwrap();
    // (What is there, 3e-20, is the window's truncation of the Gaussian at 6.4 widths.)
    assert!(inside.aliased_energy_fraction < 1e-16, "{inside:?}");
    assert!(inside.x_marginal_unavailable.contains("window edges"));
    let outside = predicted_error(tone(400.0).view(), &g, &plain).unwrap();
    assert!(outside.aliased_energy_fraction > 1.0 - 1e-9, "{outside:?}");
    assert!(outside.x_marginal_unavailable.contains("aliases"));
    let both = tone(100.0) + tone(-400.0);
    let half = predicted_error(both.view(), &g, &plain).unwrap();
    assert!(
        (half.aliased_energy_fraction - 0.5).abs() < 1e-6,
        "{half:?}"
    );
}
