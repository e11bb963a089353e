//! The GPU: one wgpu adapter, its device and queue, found once and shared.

use std::fmt;
use std::sync::Arc;

use crate::error::{GpuError, Result};

/// What `nlos info` and the JSON reports say of an adapter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    /// The adapter's name (e.g. `llvmpipe (LLVM 15.0.6, 256 bits)` for lavapipe).
    pub name: String,
    /// Its kind: `discrete`, `integrated`, `virtual`, `cpu` (a software rasteriser such as
    /// lavapipe) or `other`.
    pub device_type: &'static str,
    /// The graphics API wgpu drives it through (`vulkan`, `metal`, `dx12`).
    pub backend: &'static str,
    /// The driver's name and version info, as the driver reports them.
    pub driver: String,
}

impl AdapterSummary {
    fn new(info: &wgpu::AdapterInfo) -> Self {
        Self {
            name: info.name.clone(),
            device_type: match info.device_type {
                wgpu::DeviceType::DiscreteGpu => "discrete",
                wgpu::DeviceType::IntegratedGpu => "integrated",
                wgpu::DeviceType::VirtualGpu => "virtual",
                wgpu::DeviceType::Cpu => "cpu",
                wgpu::DeviceType::Other => "other",
            },
            backend: match info.backend {
                wgpu::Backend::Vulkan => "vulkan",
                wgpu::Backend::Metal => "metal",
                wgpu::Backend::Dx12 => "dx12",
                wgpu::Backend::Gl => "gl",
                wgpu::Backend::BrowserWebGpu => "webgpu",
                _ => "other",
            },
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
        }
    }
}

impl fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}, {}, driver {})",
            self.name, self.device_type, self.backend, self.driver
        )
    }
}

fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::PRIMARY;
    wgpu::Instance::new(desc)
}

/// Every adapter wgpu finds on the native backends (Vulkan, Metal, DX12), for `nlos info`.
pub fn adapters() -> Vec<AdapterSummary> {
    let instance = instance();
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::PRIMARY))
        .iter()
        .map(|a| AdapterSummary::new(&a.get_info()))
        .collect()
}

/// The adapter [`Gpu::new`] would open (no device is requested).
fn preferred_adapter() -> Result<wgpu::Adapter> {
    let instance = instance();
    pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
        apply_limit_buckets: false,
    }))
    .map_err(|e| GpuError::NoAdapter {
        detail: e.to_string(),
    })
}

/// What [`Gpu::new`] would open, without opening it (no device, no memory on it): for choosing
/// a backend before paying for one. [`GpuError::NoAdapter`] when there is none.
pub fn preferred_adapter_summary() -> Result<AdapterSummary> {
    preferred_adapter().map(|a| AdapterSummary::new(&a.get_info()))
}

pub(crate) struct Inner {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    pub(crate) summary: AdapterSummary,
    pub(crate) limits: wgpu::Limits,
}

/// An adapter's device and queue, requested with the adapter's own limits (so that storage
/// bindings can be as large as it allows: 128 MiB on lavapipe). Cheap to clone.
#[derive(Clone)]
pub struct Gpu {
    pub(crate) inner: Arc<Inner>,
}

impl fmt::Debug for Gpu {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Gpu")
            .field("adapter", &self.inner.summary)
            .finish_non_exhaustive()
    }
}

impl Gpu {
    /// The high-performance adapter (a discrete GPU when there is one), or
    /// [`GpuError::NoAdapter`].
    pub fn new() -> Result<Self> {
        let adapter = preferred_adapter()?;
        let limits = adapter.limits();
        // Timestamp queries where the adapter has them (GPU-side timings of the benchmarks).
        let features = adapter.features() & wgpu::Features::TIMESTAMP_QUERY;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("nlos"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::Device {
            detail: e.to_string(),
        })?;
        Ok(Self {
            inner: Arc::new(Inner {
                device,
                queue,
                summary: AdapterSummary::new(&adapter.get_info()),
                limits,
            }),
        })
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.inner.summary
    }

    /// Whether the device records timestamp queries (`wgpu::Features::TIMESTAMP_QUERY`), so that
    /// [`GpuPropagator::execute_resident_timed`](crate::GpuPropagator::execute_resident_timed)
    /// can time the passes on the device.
    pub fn has_timestamps(&self) -> bool {
        self.inner
            .device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    /// Longest FFT line transformed in workgroup memory (`shaders/fft_line.wgsl`, one
    /// workgroup per line); longer lines take one global-memory pass per stage
    /// (`shaders/fft_stage.wgsl`). 2048 on hardware adapters; 0 (stages only) on software ones:
    /// on lavapipe the workgroup-memory transform measured 4-8x slower than the stages (criterion
    /// `rsd_plane/gpu/256`: 736 ms against 96 ms), its barriers being emulated on the CPU.
    pub fn fft_line_limit(&self) -> usize {
        if self.inner.summary.device_type == "cpu" {
            0
        } else {
            crate::fft::MAX_LINE
        }
    }

    /// Largest storage buffer binding of the device (bytes).
    pub fn max_binding_bytes(&self) -> u64 {
        self.inner
            .limits
            .max_storage_buffer_binding_size
            .min(self.inner.limits.max_buffer_size)
    }
}
