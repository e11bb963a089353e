//! Errors of the GPU backend.

use std::fmt;

use nlos_core::NlosError;

/// What can go wrong on the GPU path.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum GpuError {
    /// No adapter: no GPU, or no Vulkan/Metal/DX12 driver (on Linux without a GPU, install
    /// Mesa's lavapipe: `apt-get install mesa-vulkan-drivers libvulkan1`).
    NoAdapter {
        /// wgpu's reason.
        detail: String,
    },
    /// The adapter refused to open a device.
    Device {
        /// wgpu's reason.
        detail: String,
    },
    /// A plan the GPU backend does not run.
    Unsupported {
        /// What is not supported.
        what: &'static str,
        /// What to do instead.
        hint: &'static str,
    },
    /// A buffer larger than the device allows.
    TooLarge {
        /// Which buffer.
        what: &'static str,
        /// Its size (bytes).
        needed_bytes: u64,
        /// The device's largest storage binding (bytes).
        limit_bytes: u64,
    },
    /// The device was lost or a submission failed while waiting for a result.
    Execution {
        /// wgpu's reason.
        detail: String,
    },
    /// An error of nlos-core (a bad input, or a plan check).
    Core(NlosError),
}

impl fmt::Display for GpuError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoAdapter { detail } => write!(
                f,
                "no GPU adapter found ({detail}); without a GPU on Linux, Mesa's lavapipe \
                 provides one (apt-get install mesa-vulkan-drivers libvulkan1)"
            ),
            Self::Device { detail } => write!(f, "the GPU adapter refused a device: {detail}"),
            Self::Unsupported { what, hint } => {
                write!(f, "the GPU backend does not run {what}: {hint}")
            }
            Self::TooLarge {
                what,
                needed_bytes,
                limit_bytes,
            } => write!(
                f,
                "{what} needs a GPU buffer of {needed_bytes} bytes, above the device's largest \
                 storage binding of {limit_bytes} bytes; use the CPU backend or a smaller grid"
            ),
            Self::Execution { detail } => write!(f, "GPU execution failed: {detail}"),
            Self::Core(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for GpuError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Core(e) => Some(e),
            _ => None,
        }
    }
}

impl From<NlosError> for GpuError {
    fn from(e: NlosError) -> Self {
        Self::Core(e)
    }
}

/// Result of the GPU backend.
pub type Result<T> = std::result::Result<T, GpuError>;
