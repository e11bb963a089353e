//! Bad input gets a typed error naming the parameter and its valid range, never a panic.

use approx::assert_abs_diff_eq;
use ndarray::{Array1, Array2};
use nlos_core::propagation::{Plan, PropagationMethod, PropagationOptions, Propagator};
use nlos_core::{Direction, Grid1, Grid2, Kernel, KernelKind, NlosError};
use num_complex::Complex64;

fn kernel() -> Kernel {
    Kernel::new(KernelKind::Rsd, 1.0, 10.0, Direction::Forward).unwrap()
}

#[test]
fn physical_parameters_are_validated_with_their_range() {
    for (wl, z) in [
        (0.0, 1.0),
        (-1.0, 1.0),
        (f64::NAN, 1.0),
        (1.0, 0.0),
        (1.0, -2.0),
        (1.0, f64::INFINITY),
    ] {
        let e = Kernel::new(KernelKind::Rsd, wl, z, Direction::Forward).unwrap_err();
        let s = e.to_string();
        assert!(matches!(e, NlosError::InvalidParameter { .. }), "{s}");
        assert!(s.contains("finite and > 0"), "{s}");
        assert!(
            s.contains(if wl.is_finite() && wl > 0.0 {
                "z (m)"
            } else {
                "wavelength (m)"
            }),
            "{s}"
        );
    }
    for dx in [0.0, -1.0, f64::NAN] {
        let s = Grid1::centered(4, dx).unwrap_err().to_string();
        assert!(s.contains("spacing (m)") && s.contains("> 0"), "{s}");
    }
    let s = Grid1::centered(0, 1.0).unwrap_err().to_string();
    assert!(s.contains(">= 1"), "{s}");
}

#[test]
fn non_finite_fields_are_rejected_with_their_index() {
    let g = Grid1::centered(8, 0.5).unwrap();
    let prop =
        Propagator::new(&Plan::new_1d(g, g, kernel(), PropagationOptions::default()).unwrap())
            .unwrap();
    let mut f = Array1::from_elem(8, Complex64::new(1.0, 0.0));
    f[5] = Complex64::new(f64::NAN, 0.0);
    let s = prop.propagate_1d(f.view()).unwrap_err().to_string();
    assert!(s.contains("non-finite") && s.contains("[5]"), "{s}");
    f[5] = Complex64::new(0.0, f64::INFINITY);
    assert!(prop.propagate_1d(f.view()).is_err());

    let g2 = Grid2::square(4, 0.5).unwrap();
    for method in [
        PropagationMethod::Direct,
        PropagationMethod::Fft,
        PropagationMethod::Asm,
    ] {
        let opts = PropagationOptions::default().with_method(method);
        let prop = Propagator::new(&Plan::new_2d(g2, g2, kernel(), opts).unwrap()).unwrap();
        let mut f = Array2::from_elem((4, 4), Complex64::new(1.0, 0.0));
        f[[2, 3]] = Complex64::new(f64::NEG_INFINITY, 0.0);
        let s = prop.propagate_2d(f.view()).unwrap_err().to_string();
        assert!(s.contains("[2, 3]"), "{s}");
    }
}

#[test]
fn shapes_and_spacings_must_match() {
    let g = Grid1::centered(8, 0.5).unwrap();
    let prop =
        Propagator::new(&Plan::new_1d(g, g, kernel(), PropagationOptions::default()).unwrap())
            .unwrap();
    let s = prop
        .propagate_1d(Array1::<Complex64>::zeros(7).view())
        .unwrap_err()
        .to_string();
    assert!(s.contains("expected [8]") && s.contains("[7]"), "{s}");
    let other = Grid1::centered(8, 0.25).unwrap();
    let s = Plan::new_1d(g, other, kernel(), PropagationOptions::default())
        .unwrap_err()
        .to_string();
    assert!(s.contains("output spacing"), "{s}");
    let g2 = Grid2::square(3, 0.5).unwrap();
    let s = prop
        .propagate_2d(Array2::<Complex64>::zeros((3, 3)).view())
        .unwrap_err()
        .to_string();
    assert!(s.contains("1D plan"), "{s}");
    let prop2 =
        Propagator::new(&Plan::new_2d(g2, g2, kernel(), PropagationOptions::default()).unwrap())
            .unwrap();
    assert!(
        prop2
            .propagate_2d(Array2::<Complex64>::zeros((3, 4)).view())
            .is_err()
    );
    let e = prop2
        .propagate_1d(Array1::<Complex64>::zeros(3).view())
        .unwrap_err();
    assert_eq!(
        e,
        NlosError::DimensionMismatch {
            call: "propagate_1d",
            plan_dims: 2
        }
    );
    assert!(e.to_string().contains("2D plan"), "{e}");
}

/// A strided (non-contiguous) 1D view propagates like the same samples copied.
#[test]
fn strided_1d_input_propagates_like_a_copy() {
    let g = Grid1::centered(5, 0.5).unwrap();
    let prop =
        Propagator::new(&Plan::new_1d(g, g, kernel(), PropagationOptions::default()).unwrap())
            .unwrap();
    let long = Array1::from_shape_fn(10, |i| Complex64::new(i as f64, 1.0 - i as f64));
    let strided = long.slice(ndarray::s![..;2]);
    let copied = strided.to_owned();
    assert_eq!(
        prop.propagate_1d(strided).unwrap(),
        prop.propagate_1d(copied.view()).unwrap()
    );
    let reversed = long.slice(ndarray::s![..;-2]);
    assert_eq!(
        prop.propagate_1d(reversed).unwrap(),
        prop.propagate_1d(reversed.to_owned().view()).unwrap()
    );
}

#[test]
fn fresnel_tf_requires_the_fresnel_kernel() {
    let g = Grid1::centered(8, 0.5).unwrap();
    let opts = PropagationOptions::default().with_method(PropagationMethod::FresnelTf);
    let s = Plan::new_1d(g, g, kernel(), opts).unwrap_err().to_string();
    assert!(
        s.contains("fresnel-tf") && s.contains("Fresnel kernel"),
        "{s}"
    );
}

#[test]
fn strict_mode_refuses_under_sampled_kernels() {
    // Δ = 2λ: the RSD kernel aliases beyond |x| = z tan(asin(1/4)).
    let g = Grid1::centered(256, 2.0).unwrap();
    let opts = PropagationOptions::default().with_method(PropagationMethod::Fft);
    let plan = Plan::new_1d(g, g, kernel(), opts).unwrap();
    let d = plan.diagnostics();
    assert!(d.aliased_fraction > 0.5, "{plan}");
    let alias = d.axes[0].alias_offset_m.unwrap();
    assert_abs_diff_eq!(alias, 10.0 * (0.25f64).asin().tan(), epsilon = 1e-12);
    assert!(d.warnings.iter().any(|w| w.is_under_sampling()));
    let strict = opts.with_strict(true);
    let s = Plan::new_1d(g, g, kernel(), strict)
        .unwrap_err()
        .to_string();
    assert!(s.contains("under-sampled") && s.contains("Nyquist"), "{s}");
    // Well sampled: no warning, strict passes.
    let fine = Grid1::centered(64, 0.5).unwrap();
    let plan = Plan::new_1d(fine, fine, kernel(), strict).unwrap();
    assert!(plan.diagnostics().warnings.is_empty() && plan.diagnostics().aliased_fraction == 0.0);
}

#[test]
fn absurd_windows_and_scales_are_refused_not_computed() {
    let g = Grid1::centered(64, 0.5).unwrap();
    // An output window 1e12 samples away with the angular spectrum: refused before padding.
    let far = g.window(8, 0.5e12).unwrap();
    let opts = PropagationOptions::default().with_method(PropagationMethod::Asm);
    let s = Plan::new_1d(g, far, kernel(), opts)
        .unwrap_err()
        .to_string();
    assert!(s.contains("output window offset"), "{s}");
    // The FFT path handles any offset with its N_in + N_out − 1 kernel samples.
    let fft = PropagationOptions::default().with_method(PropagationMethod::Fft);
    assert!(Plan::new_1d(g, far, kernel(), fft).is_ok());
    // Lengths whose squares leave f64's range.
    let tiny = Grid1::centered(8, 1e-200).unwrap();
    let k = Kernel::new(KernelKind::Rsd, 1e-200, 1e-200, Direction::Forward).unwrap();
    let s = Plan::new_1d(tiny, tiny, k, fft).unwrap_err().to_string();
    assert!(s.contains("1e-60 to 1e60"), "{s}");
    // A memory limit is honoured with the estimate in the message.
    let g2 = Grid2::square(512, 0.5).unwrap();
    let limited = fft.with_max_memory_bytes(Some(1 << 20));
    let e = Plan::new_2d(g2, g2, kernel(), limited).unwrap_err();
    assert!(matches!(e, NlosError::TooLarge { .. }), "{e}");
    assert!(e.to_string().contains("1048576"), "{e}");
}
