//! The [`Propagator`]: built once from a [`Plan`] (kernel table or kernel spectrum and FFT
//! plans), then applied to any number of fields; and the one-call [`propagate_1d`] /
//! [`propagate_2d`].

use std::fmt;

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};
use num_complex::{Complex, Complex64};

use crate::error::{NlosError, Result};
use crate::math::precision::{Precision, Real};
use crate::math::scale;
use crate::propagation::backend::{check_input_1d, check_input_2d};
use crate::propagation::convolution::{Spectral, kernel_table};
use crate::propagation::direct::direct;
use crate::propagation::grid::{Grid1, Grid2};
use crate::propagation::kernel::Kernel;
use crate::propagation::plan::{Plan, PropagationMethod, PropagationOptions};

enum Engine<W: Real> {
    Direct(Array2<Complex64>),
    Spectral(Box<Spectral<W>>),
}

impl<W: Real> Engine<W> {
    fn new(plan: &Plan) -> Result<Self> {
        Ok(match plan.method {
            PropagationMethod::Direct => Self::Direct(kernel_table(plan)),
            PropagationMethod::Fft | PropagationMethod::Asm | PropagationMethod::FresnelTf => {
                Self::Spectral(Box::new(Spectral::new(plan)))
            }
            PropagationMethod::Auto => {
                return Err(NlosError::Internal(
                    "a plan with an unresolved method (auto)".to_string(),
                ));
            }
        })
    }

    /// Propagates `input` in the working precision `W`, as a 2D problem with output `(noy, nox)`.
    fn run(&self, input: ArrayView2<Complex<W>>, noy: usize, nox: usize) -> Array2<Complex<W>> {
        match self {
            Self::Direct(table) => direct(table, input, noy, nox),
            Self::Spectral(s) => s.run(input, noy, nox),
        }
    }
}

/// The engine of the plan's working precision.
enum Engines {
    F64(Engine<f64>),
    F32(Engine<f32>),
}

/// `Complex<A>` → `Complex<B>`: exact when widening, rounding to nearest when narrowing.
#[inline]
fn convert<A: Real, B: Real>(c: Complex<A>) -> Complex<B> {
    B::from_c64(A::to_c64(c))
}

fn not_the_same_type() -> NlosError {
    NlosError::Internal("precision dispatch: the data type is not the working type".to_string())
}

/// A propagator built from a [`Plan`]: kernel spectrum and FFT plans computed once, then applied to
/// any number of fields.
///
/// The plan alone decides the working precision ([`Plan::precision`]). The element type of the
/// fields passed to [`Propagator::propagate_1d`] / [`Propagator::propagate_2d`] is only their I/O
/// type: data of the plan's precision runs without a copy; other data is converted to the working
/// precision on the way in and back on the way out (so f64 data on an f32 plan computes in f32,
/// and f32 data on an f64 plan computes in f64 and rounds the result to f32). An f32 plan first
/// scales a field whose largest component is more than 2³² away from 1 by a power of two into
/// the f32 range, and the result back in f64 ([`crate::math::scale`]): amplitudes of 1e-300 or
/// 1e300 neither underflow to zeros nor overflow.
pub struct Propagator {
    plan: Plan,
    engines: Engines,
}

impl fmt::Debug for Propagator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Propagator")
            .field("plan", &self.plan)
            .finish_non_exhaustive()
    }
}

impl Propagator {
    /// Builds the propagator in the plan's precision.
    pub fn new(plan: &Plan) -> Result<Self> {
        let engines = match plan.precision {
            Precision::F64 => Engines::F64(Engine::new(plan)?),
            Precision::F32 => Engines::F32(Engine::new(plan)?),
        };
        Ok(Self {
            plan: plan.clone(),
            engines,
        })
    }

    /// The plan this propagator runs.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Propagates a 1D field (length = the plan's input length); returns the output window, in
    /// the input's element type (computed in the plan's precision, see [`Propagator`]).
    pub fn propagate_1d<T: Real>(
        &self,
        input: ArrayView1<Complex<T>>,
    ) -> Result<Array1<Complex<T>>> {
        check_input_1d(&self.plan, input)?;
        // A leading axis of length 1 (any stride): a 1 × n 2D problem.
        let out = self.run(input.insert_axis(Axis(0)))?;
        let m = out.len();
        out.into_shape_with_order(m)
            .map_err(|e| NlosError::Internal(format!("reshape: {e}")))
    }

    /// Propagates a 2D field of shape `(ny, nx)` = the plan's input; returns the output window, in
    /// the input's element type (computed in the plan's precision, see [`Propagator`]).
    pub fn propagate_2d<T: Real>(
        &self,
        input: ArrayView2<Complex<T>>,
    ) -> Result<Array2<Complex<T>>> {
        check_input_2d(&self.plan, input)?;
        self.run(input)
    }

    /// Propagates as a 2D problem of shape `(ny, nx)` (`ny = 1` for 1D plans) in the plan's
    /// precision: without a copy when `T` is that precision, else through converted copies.
    fn run<T: Real>(&self, input: ArrayView2<Complex<T>>) -> Result<Array2<Complex<T>>> {
        let out_shape = self.plan.output_shape();
        let (noy, nox) = if out_shape.len() == 1 {
            (1, out_shape[0])
        } else {
            (out_shape[0], out_shape[1])
        };
        match &self.engines {
            Engines::F64(e) => match T::view2_as_f64(input) {
                Some(v) => T::array2_from_f64(e.run(v, noy, nox)).ok_or_else(not_the_same_type),
                None => {
                    let wide = input.mapv(convert::<T, f64>);
                    Ok(e.run(wide.view(), noy, nox).mapv(convert::<f64, T>))
                }
            },
            Engines::F32(e) => {
                // Fields far from magnitude 1 are scaled by 2^−exp into the f32 range first
                // (exact), and the result by 2^exp in f64 (math::scale).
                let exp = scale::f32_exponent(input);
                match T::view2_as_f32(input) {
                    Some(v) if exp == 0 => {
                        T::array2_from_f32(e.run(v, noy, nox)).ok_or_else(not_the_same_type)
                    }
                    _ => {
                        let narrow = scale::narrow_checked(input, exp)?;
                        scale::from_f32_scaled(e.run(narrow.view(), noy, nox), exp)
                    }
                }
            }
        }
    }
}

/// Convenience: plans and runs a 1D propagation in one call. The working precision is
/// `options.precision` (default f64), not `T`: `T` is only the element type of the input and
/// output (see [`Propagator`]).
pub fn propagate_1d<T: Real>(
    input: ArrayView1<Complex<T>>,
    input_grid: Grid1,
    output_grid: Grid1,
    kernel: Kernel,
    options: PropagationOptions,
) -> Result<(Array1<Complex<T>>, Plan)> {
    let plan = Plan::new_1d(input_grid, output_grid, kernel, options)?;
    let out = Propagator::new(&plan)?.propagate_1d(input)?;
    Ok((out, plan))
}

/// Convenience: plans and runs a 2D propagation in one call. The working precision is
/// `options.precision` (default f64), not `T`: `T` is only the element type of the input and
/// output (see [`Propagator`]).
pub fn propagate_2d<T: Real>(
    input: ArrayView2<Complex<T>>,
    input_grid: Grid2,
    output_grid: Grid2,
    kernel: Kernel,
    options: PropagationOptions,
) -> Result<(Array2<Complex<T>>, Plan)> {
    let plan = Plan::new_2d(input_grid, output_grid, kernel, options)?;
    let out = Propagator::new(&plan)?.propagate_2d(input)?;
    Ok((out, plan))
}
