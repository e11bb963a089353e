//! Typed errors of the numerics: every variant names the bad input and, where there is one, the
//! valid range.

use thiserror::Error;

/// Everything that can go wrong in `nlos-core` for reasons a user controls.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum NlosError {
    /// A physical or numerical parameter is outside its valid range.
    #[error("invalid {name} = {value}: valid range is {range}")]
    InvalidParameter {
        /// The parameter's name, with its unit (e.g. `"wavelength (m)"`).
        name: &'static str,
        /// The value given, formatted.
        value: String,
        /// The valid range in words (e.g. `"finite and > 0"`).
        range: &'static str,
    },
    /// An input array holds NaN or infinity.
    #[error("{what} holds a non-finite value ({value}) at index {index:?}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// The offending element, formatted.
        value: String,
        /// Its index (row-major, one entry per axis).
        index: Vec<usize>,
    },
    /// An input array has no elements.
    #[error("{what} is empty: at least one sample is needed along every axis")]
    Empty {
        /// Which input.
        what: &'static str,
    },
    /// Shapes that must agree do not.
    #[error("shape mismatch for {what}: expected {expected:?}, got {got:?}")]
    ShapeMismatch {
        /// Which input.
        what: &'static str,
        /// The expected shape.
        expected: Vec<usize>,
        /// The shape given.
        got: Vec<usize>,
    },
    /// A 1D call on a 2D plan or the reverse.
    #[error("{call} called on a {plan_dims}D plan")]
    DimensionMismatch {
        /// The function called (e.g. `"propagate_1d"`).
        call: &'static str,
        /// The plan's number of dimensions.
        plan_dims: usize,
    },
    /// A method or model that needs another kernel than the one given.
    #[error("{what} needs {needs}, not the {kernel} kernel")]
    KernelNotSupported {
        /// The method or model (e.g. `"method fresnel-tf"`).
        what: &'static str,
        /// What it needs, in words (e.g. `"the Fresnel kernel"`).
        needs: &'static str,
        /// The kernel given ([`KernelKind::name`](crate::KernelKind::name)).
        kernel: &'static str,
    },
    /// A reconstruction method or plan made for another acquisition than the capture's.
    #[error("{what} is for a {expected} capture, given a {got} capture")]
    AcquisitionMismatch {
        /// The method or plan (e.g. `"method confocal-exact"`).
        what: &'static str,
        /// The acquisition it is for
        /// ([`Acquisition::name`](crate::transient::capture::Acquisition::name)).
        expected: &'static str,
        /// The capture's acquisition.
        got: &'static str,
    },
    /// An option that the called function does not take, with what to use instead.
    #[error("{function} does not support {option}; {instead}")]
    OptionNotSupported {
        /// The function (e.g. `"wdf_from_spectrum"`).
        function: &'static str,
        /// The option, in words.
        option: &'static str,
        /// What to do instead.
        instead: &'static str,
    },
    /// The worker-thread count was set after the global thread pool had started (or from inside
    /// it).
    #[error(
        "cannot set the global thread pool to {threads} worker threads: it has already started \
         (set the threads before the first parallel call)"
    )]
    ThreadPoolStarted {
        /// The count asked for.
        threads: usize,
    },
    /// Sampling diagnostics found under-sampling and the caller asked for strict mode.
    #[error("under-sampled (strict mode): {0}")]
    UnderSampled(String),
    /// A result would leave the range of its number type (overflow to infinity, or underflow of
    /// every value to zero), with what would fit.
    #[error("{what}: {detail}")]
    OutOfRange {
        /// Which result.
        what: &'static str,
        /// The magnitude reached and the range that fits, in words.
        detail: String,
    },
    /// An internal invariant failed: a bug in nlos, not in the input. Please report it.
    #[error("internal error (a bug in nlos, please report it): {0}")]
    Internal(String),
    /// The estimated memory exceeds the allowed limit.
    #[error("{what} needs about {needed_bytes} bytes, above the limit of {limit_bytes} bytes")]
    TooLarge {
        /// What would be allocated.
        what: &'static str,
        /// Estimated size in bytes.
        needed_bytes: u64,
        /// The limit in bytes.
        limit_bytes: u64,
    },
}

/// Result alias of this crate.
pub type Result<T, E = NlosError> = std::result::Result<T, E>;

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive_finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(NlosError::InvalidParameter {
            name,
            value: format!("{value}"),
            range: "finite and > 0",
        })
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(NlosError::InvalidParameter {
            name,
            value: format!("{value}"),
            range: "finite",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_parameter_and_range() {
        let e = positive_finite("wavelength (m)", -1.0).unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains("wavelength (m)") && s.contains("> 0") && s.contains("-1"),
            "{s}"
        );
        assert!(positive_finite("z (m)", f64::NAN).is_err());
        assert!(positive_finite("z (m)", 0.0).is_err());
        assert_eq!(positive_finite("z (m)", 2.0), Ok(2.0));
        assert!(finite("centre (m)", f64::INFINITY).is_err());
    }
}
