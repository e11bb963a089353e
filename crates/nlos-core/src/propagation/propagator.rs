//! The [`Propagator`]: built once from a [`Plan`] (kernel table or kernel spectrum and FFT
//! plans), then applied to any number of fields; and the one-call [`propagate_1d`] /
//! [`propagate_2d`].

use std::fmt;

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};
use num_complex::{Complex, Complex64};

use crate::error::{NlosError, Result};
use crate::math::finite::{check_finite1, check_finite2};
use crate::math::precision::Real;
use crate::propagation::convolution::{Spectral, kernel_table};
use crate::propagation::direct::direct;
use crate::propagation::grid::{Grid1, Grid2};
use crate::propagation::kernel::Kernel;
use crate::propagation::plan::{Plan, PropagationMethod, PropagationOptions};

enum Engine<T: Real> {
    Direct(Array2<Complex64>),
    Spectral(Box<Spectral<T>>),
}

/// A propagator built from a [`Plan`]: kernel spectrum and FFT plans computed once, then applied to
/// any number of fields. `T` is the working precision (`f64` or `f32`); it must match the plan's.
pub struct Propagator<T: Real> {
    plan: Plan,
    engine: Engine<T>,
}

impl<T: Real> fmt::Debug for Propagator<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Propagator")
            .field("plan", &self.plan)
            .finish_non_exhaustive()
    }
}

impl<T: Real> Propagator<T> {
    /// Builds the propagator. Fails if `T` differs from the plan's precision.
    pub fn new(plan: &Plan) -> Result<Self> {
        if T::PRECISION != plan.precision {
            return Err(NlosError::PrecisionMismatch {
                plan: plan.precision,
                propagator: T::PRECISION,
            });
        }
        let engine = match plan.method {
            PropagationMethod::Direct => Engine::Direct(kernel_table(plan)),
            PropagationMethod::Fft | PropagationMethod::Asm | PropagationMethod::FresnelTf => {
                Engine::Spectral(Box::new(Spectral::new(plan)))
            }
            PropagationMethod::Auto => unreachable!("plans resolve auto"),
        };
        Ok(Self {
            plan: plan.clone(),
            engine,
        })
    }

    /// The plan this propagator runs.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Propagates a 1D field (length = the plan's input length); returns the output window.
    pub fn propagate_1d(&self, input: ArrayView1<Complex<T>>) -> Result<Array1<Complex<T>>> {
        if self.plan.dims() != 1 {
            return Err(NlosError::DimensionMismatch {
                call: "propagate_1d",
                plan_dims: self.plan.dims(),
            });
        }
        let n = self.plan.axes[0].input.len();
        if input.len() != n {
            return Err(NlosError::ShapeMismatch {
                what: "input field",
                expected: vec![n],
                got: vec![input.len()],
            });
        }
        check_finite1("input field", input)?;
        // A leading axis of length 1 (any stride): a 1 × n 2D problem.
        let out = self.run(input.insert_axis(Axis(0)))?;
        let m = out.len();
        out.into_shape_with_order(m)
            .map_err(|e| NlosError::Internal(format!("reshape: {e}")))
    }

    /// Propagates a 2D field of shape `(ny, nx)` = the plan's input; returns the output window.
    pub fn propagate_2d(&self, input: ArrayView2<Complex<T>>) -> Result<Array2<Complex<T>>> {
        if self.plan.dims() != 2 {
            return Err(NlosError::DimensionMismatch {
                call: "propagate_2d",
                plan_dims: self.plan.dims(),
            });
        }
        let shape = self.plan.input_shape();
        if input.shape() != shape.as_slice() {
            return Err(NlosError::ShapeMismatch {
                what: "input field",
                expected: shape,
                got: input.shape().to_vec(),
            });
        }
        check_finite2("input field", input)?;
        self.run(input)
    }

    /// Propagates as a 2D problem of shape `(ny, nx)` (`ny = 1` for 1D plans).
    fn run(&self, input: ArrayView2<Complex<T>>) -> Result<Array2<Complex<T>>> {
        let out_shape = self.plan.output_shape();
        let (noy, nox) = if out_shape.len() == 1 {
            (1, out_shape[0])
        } else {
            (out_shape[0], out_shape[1])
        };
        match &self.engine {
            Engine::Direct(table) => Ok(direct(table, input, noy, nox)),
            Engine::Spectral(s) => Ok(s.run(input, noy, nox)),
        }
    }
}

/// Convenience: plans and runs a 1D propagation in one call.
pub fn propagate_1d<T: Real>(
    input: ArrayView1<Complex<T>>,
    input_grid: Grid1,
    output_grid: Grid1,
    kernel: Kernel,
    options: PropagationOptions,
) -> Result<(Array1<Complex<T>>, Plan)> {
    let options = PropagationOptions {
        precision: T::PRECISION,
        ..options
    };
    let plan = Plan::new_1d(input_grid, output_grid, kernel, options)?;
    let out = Propagator::<T>::new(&plan)?.propagate_1d(input)?;
    Ok((out, plan))
}

/// Convenience: plans and runs a 2D propagation in one call.
pub fn propagate_2d<T: Real>(
    input: ArrayView2<Complex<T>>,
    input_grid: Grid2,
    output_grid: Grid2,
    kernel: Kernel,
    options: PropagationOptions,
) -> Result<(Array2<Complex<T>>, Plan)> {
    let options = PropagationOptions {
        precision: T::PRECISION,
        ..options
    };
    let plan = Plan::new_2d(input_grid, output_grid, kernel, options)?;
    let out = Propagator::<T>::new(&plan)?.propagate_2d(input)?;
    Ok((out, plan))
}
