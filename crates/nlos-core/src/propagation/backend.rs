//! [`Propagate`]: what every propagation backend offers — the CPU [`Propagator`] and the GPU's
//! `nlos_gpu::GpuPropagator` — so that code can be written once for either.

use ndarray::{Array1, Array2, Array3, ArrayView1, ArrayView2, ArrayView3, ArrayViewMut2, Axis};
use num_complex::Complex;

use crate::error::NlosError;
use crate::math::precision::Real;
use crate::propagation::plan::Plan;
use crate::propagation::propagator::Propagator;

/// The checks every backend runs on a 1D field before propagating it with `plan`, with the
/// same errors on every backend: a 1D plan ([`NlosError::DimensionMismatch`]), the plan's
/// input length ([`NlosError::ShapeMismatch`]), finite values ([`NlosError::NonFinite`]).
pub fn check_input_1d<T: Real>(
    plan: &Plan,
    input: ArrayView1<'_, Complex<T>>,
) -> Result<(), NlosError> {
    check_plan_shape(plan, "propagate_1d", 1, input.shape())?;
    crate::math::finite::check_finite1("input field", input)
}

/// The plan's dimensions (`dims`, for `call`) and input shape against a field's `shape`.
fn check_plan_shape(
    plan: &Plan,
    call: &'static str,
    dims: usize,
    shape: &[usize],
) -> Result<(), NlosError> {
    if plan.dims() != dims {
        return Err(NlosError::DimensionMismatch {
            call,
            plan_dims: plan.dims(),
        });
    }
    let expected = plan.input_shape();
    if shape != expected.as_slice() {
        return Err(NlosError::ShapeMismatch {
            what: "input field",
            expected,
            got: shape.to_vec(),
        });
    }
    Ok(())
}

/// [`check_input_1d`] for a 2D field: a 2D plan, its input shape `(ny, nx)`, finite values.
pub fn check_input_2d<T: Real>(
    plan: &Plan,
    input: ArrayView2<'_, Complex<T>>,
) -> Result<(), NlosError> {
    check_plan_shape(plan, "propagate_2d", 2, input.shape())?;
    crate::math::finite::check_finite2("input field", input)
}

/// A backend that runs one [`Plan`] on any number of fields: plan in, field in, field out.
///
/// The plan decides method, padding, sampling and working precision; the element type `T` of
/// the fields is only their I/O type (see [`Propagator`]).
pub trait Propagate {
    /// The backend's error; it carries nlos-core's own.
    type Error: From<NlosError> + std::error::Error;

    /// The plan this backend runs.
    fn plan(&self) -> &Plan;

    /// Propagates a 1D field (length = the plan's input length); returns the output window.
    fn propagate_1d<T: Real>(
        &self,
        input: ArrayView1<Complex<T>>,
    ) -> Result<Array1<Complex<T>>, Self::Error>;

    /// Propagates a 2D field of the plan's input shape `(ny, nx)`; returns the output window.
    fn propagate_2d<T: Real>(
        &self,
        input: ArrayView2<Complex<T>>,
    ) -> Result<Array2<Complex<T>>, Self::Error>;

    /// [`Propagate::propagate_2d`] into a caller's array of the output shape (by default the
    /// result is computed, then copied in).
    ///
    /// Errors: those of `propagate_2d`, and [`NlosError::ShapeMismatch`] for an `out` of
    /// another shape (nothing is written then).
    fn propagate_2d_into<T: Real>(
        &self,
        input: ArrayView2<Complex<T>>,
        mut out: ArrayViewMut2<Complex<T>>,
    ) -> Result<(), Self::Error> {
        let expected = self.plan().output_shape();
        if out.shape() != expected.as_slice() {
            return Err(NlosError::ShapeMismatch {
                what: "output array",
                expected,
                got: out.shape().to_vec(),
            }
            .into());
        }
        out.assign(&self.propagate_2d(input)?);
        Ok(())
    }

    /// Propagates a batch of 2D fields stacked along axis 0, shape `(count, ny, nx)`; returns
    /// the outputs stacked the same way, `(count, noy, nox)`.
    ///
    /// Errors: those of `propagate_2d` (the first failing field stops the batch), and
    /// [`NlosError::DimensionMismatch`] for a 1D plan.
    fn propagate_many<T: Real>(
        &self,
        inputs: ArrayView3<Complex<T>>,
    ) -> Result<Array3<Complex<T>>, Self::Error> {
        let shape = self.plan().output_shape();
        let [noy, nox] = shape[..] else {
            return Err(NlosError::DimensionMismatch {
                call: "propagate_many",
                plan_dims: self.plan().dims(),
            }
            .into());
        };
        let mut out = Array3::zeros((inputs.len_of(Axis(0)), noy, nox));
        for (field, o) in inputs.outer_iter().zip(out.outer_iter_mut()) {
            self.propagate_2d_into(field, o)?;
        }
        Ok(out)
    }
}

impl Propagate for Propagator {
    type Error = NlosError;

    fn plan(&self) -> &Plan {
        Propagator::plan(self)
    }

    fn propagate_1d<T: Real>(
        &self,
        input: ArrayView1<Complex<T>>,
    ) -> Result<Array1<Complex<T>>, NlosError> {
        Propagator::propagate_1d(self, input)
    }

    fn propagate_2d<T: Real>(
        &self,
        input: ArrayView2<Complex<T>>,
    ) -> Result<Array2<Complex<T>>, NlosError> {
        Propagator::propagate_2d(self, input)
    }
}
