//! # nlos-gpu
//!
//! Placeholder for the GPU backend of nlos. **Nothing is implemented yet**: this crate has no
//! wgpu dependency and no shaders (`shaders/` at the workspace root holds only its README),
//! `nlos-core` has no backend trait for it to implement yet, and the `nlos` tool does not depend
//! on it: every computation runs on the CPU.
//!
//! Today [`availability`] always returns `Err` with the reason [`UNAVAILABLE`], so that a caller
//! asking for the GPU gets an error, never a silent CPU fallback.
//!
//! Planned (the GPU issue): `nlos-core`'s RSD convolution (the FFT path) and the reconstruction
//! built on it as WGSL compute shaders on wgpu, each tested against the CPU path with a stated
//! metric, in CI under Mesa's lavapipe. The precision rule of `docs/accuracy.md` §4 applies:
//! WGSL f32 `sin`/`cos` are accurate only on [−π, π], so phases are evaluated in f64 and
//! reduced first.

#![deny(missing_docs)]

/// Why the GPU backend cannot be used in this build.
pub const UNAVAILABLE: &str = "the GPU backend is not implemented yet in this version of nlos";

/// Reports whether a GPU backend is available: always `Err` with the reason in this version.
pub fn availability() -> Result<(), &'static str> {
    Err(UNAVAILABLE)
}

#[cfg(test)]
mod tests {
    #[test]
    fn reports_unavailable() {
        assert_eq!(super::availability(), Err(super::UNAVAILABLE));
    }
}
