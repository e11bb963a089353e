//! Plumbing every GPU computation shares: workgroup counts, bind-group layout entries,
//! pipelines, uniform blocks at the device's alignment, and waiting for and reading back results.

use crate::context::Gpu;
use crate::error::{GpuError, Result};

/// Threads per workgroup of every shader (their `@workgroup_size`).
pub(crate) const WORKGROUP: u32 = 64;

/// Workgroups `(x, y)` covering `threads` threads, within the per-dimension limit.
pub(crate) fn workgroups(threads: usize, max_per_dim: u32) -> (u32, u32) {
    workgroup_grid(threads.div_ceil(WORKGROUP as usize), max_per_dim)
}

/// Workgroups `(x, y)` for `count` workgroups, within the per-dimension limit.
pub(crate) fn workgroup_grid(count: usize, max_per_dim: u32) -> (u32, u32) {
    let count = count.max(1);
    let x = count.min(max_per_dim as usize);
    (x as u32, count.div_ceil(x) as u32)
}

pub(crate) fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

pub(crate) fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

pub(crate) fn pipeline(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    module: &wgpu::ShaderModule,
    entry: &str,
) -> wgpu::ComputePipeline {
    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(entry),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: Some(&pl),
        module,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions::default(),
        cache: None,
    })
}

/// Uniform blocks in one buffer, each at the device's offset alignment.
pub(crate) struct UniformBlocks {
    buffer: wgpu::Buffer,
    block: usize,
    sizes: Vec<usize>,
}

impl UniformBlocks {
    /// One block per item of `blocks` (their bytes), writable later with [`UniformBlocks::write`].
    pub(crate) fn new(gpu: &Gpu, blocks: &[&[u8]]) -> Self {
        let align = gpu.inner.limits.min_uniform_buffer_offset_alignment as usize;
        let largest = blocks.iter().map(|b| b.len()).max().unwrap_or(16).max(16);
        let block = largest.div_ceil(align) * align;
        let mut bytes = vec![0u8; block * blocks.len().max(1)];
        for (i, b) in blocks.iter().enumerate() {
            bytes[block * i..block * i + b.len()].copy_from_slice(b);
        }
        let buffer = wgpu::util::DeviceExt::create_buffer_init(
            &gpu.inner.device,
            &wgpu::util::BufferInitDescriptor {
                label: Some("uniforms"),
                contents: &bytes,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            },
        );
        Self {
            buffer,
            block,
            sizes: blocks.iter().map(|b| b.len()).collect(),
        }
    }

    /// Block `i`.
    pub(crate) fn at(&self, i: usize) -> wgpu::BindingResource<'_> {
        wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: &self.buffer,
            offset: (self.block * i) as u64,
            size: std::num::NonZeroU64::new(self.sizes[i] as u64),
        })
    }

    /// Rewrites block `i` (ordered before the next submission).
    pub(crate) fn write(&self, gpu: &Gpu, i: usize, bytes: &[u8]) {
        gpu.inner
            .queue
            .write_buffer(&self.buffer, (self.block * i) as u64, bytes);
    }
}

pub(crate) fn entry(binding: u32, resource: wgpu::BindingResource<'_>) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource }
}

fn execution(e: impl std::fmt::Display) -> GpuError {
    GpuError::Execution {
        detail: e.to_string(),
    }
}

/// Waits until the device is idle.
pub(crate) fn wait(gpu: &Gpu) -> Result<()> {
    gpu.inner
        .device
        .poll(wgpu::PollType::wait_indefinitely())
        .map(|_| ())
        .map_err(execution)
}

/// Maps the first `bytes` of `staging` (a `MAP_READ` buffer whose copy was submitted), waits,
/// and returns them as `T`s.
pub(crate) fn read_back<T: bytemuck::Pod>(
    gpu: &Gpu,
    staging: &wgpu::Buffer,
    bytes: u64,
) -> Result<Vec<T>> {
    if bytes == 0 {
        return Ok(Vec::new());
    }
    let slice = staging.slice(..bytes);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    wait(gpu)?;
    rx.recv().map_err(execution)?.map_err(execution)?;
    let out = {
        let view = slice.get_mapped_range().map_err(execution)?;
        bytemuck::cast_slice::<u8, T>(&view).to_vec()
    };
    staging.unmap();
    Ok(out)
}
