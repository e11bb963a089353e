//! [`GpuPropagator`]: the padded FFT convolution of a spectral [`Plan`] on the GPU, with the
//! kernel spectrum the CPU plan builds (`nlos_core::propagation::kernel_spectrum`, f64 rounded
//! to f32).

use std::sync::Mutex;

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};
use nlos_core::propagation::{Plan, PropagationMethod, kernel_spectrum};
use nlos_core::{Complex64, NlosError, Precision, Real};
use num_complex::Complex;
use wgpu::util::DeviceExt;

use crate::context::Gpu;
use crate::error::{GpuError, Result};
use crate::fft::{Lines, StageParams, factorize, stages, twiddle_table};

/// Threads per workgroup of every shader (their `@workgroup_size`).
const WORKGROUP: u32 = 64;

/// The uniform block of `shaders/convolve.wgsl` (its `Conv`).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ConvParams {
    niy: u32,
    nix: u32,
    py: u32,
    px: u32,
    noy: u32,
    nox: u32,
    sy: u32,
    sx: u32,
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Fft,
    Pad,
    Multiply,
    Crop,
}

/// One compute dispatch of a propagation.
#[derive(Debug)]
struct Pass {
    kind: Kind,
    bind_group: usize,
    groups: (u32, u32),
}

struct Pipelines {
    fft: wgpu::ComputePipeline,
    pad: wgpu::ComputePipeline,
    multiply: wgpu::ComputePipeline,
    crop: wgpu::ComputePipeline,
}

impl Pipelines {
    fn get(&self, kind: Kind) -> &wgpu::ComputePipeline {
        match kind {
            Kind::Fft => &self.fft,
            Kind::Pad => &self.pad,
            Kind::Multiply => &self.multiply,
            Kind::Crop => &self.crop,
        }
    }
}

/// Workgroups `(x, y)` covering `threads` threads, within the per-dimension limit.
fn workgroups(threads: usize, max_per_dim: u32) -> (u32, u32) {
    let groups = threads.div_ceil(WORKGROUP as usize).max(1);
    let x = groups.min(max_per_dim as usize);
    (x as u32, groups.div_ceil(x) as u32)
}

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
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

fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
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

fn pipeline(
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

/// The RSD (or RS-I, Fresnel) propagation of a spectral [`Plan`] on the GPU: pad, 2D FFT,
/// kernel spectrum, inverse 2D FFT and crop, all in complex f32. Buffers, pipelines and bind
/// groups are created once here and reused by every call.
///
/// The plan decides precision: the GPU computes in f32, so it runs only plans of
/// [`Precision::F32`] (the spectrum is still evaluated in f64 and rounded once).
pub struct GpuPropagator {
    gpu: Gpu,
    plan: Plan,
    input_shape: (usize, usize),
    output_shape: (usize, usize),
    input: wgpu::Buffer,
    output: wgpu::Buffer,
    readback: wgpu::Buffer,
    pipelines: Pipelines,
    bind_groups: Vec<wgpu::BindGroup>,
    passes: Vec<Pass>,
    /// One call at a time uses the buffers.
    lock: Mutex<()>,
}

impl std::fmt::Debug for GpuPropagator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuPropagator")
            .field("adapter", self.gpu.adapter())
            .field("plan", &self.plan)
            .field("passes", &self.passes.len())
            .finish_non_exhaustive()
    }
}

/// `(rows, cols)` of a plan's input or output shape (1D: one row).
fn shape2(shape: &[usize]) -> (usize, usize) {
    match shape {
        [n] => (1, *n),
        [ny, nx] => (*ny, *nx),
        _ => (0, 0),
    }
}

fn to_f32_pairs(v: &[Complex64]) -> Vec<[f32; 2]> {
    v.iter().map(|c| [c.re as f32, c.im as f32]).collect()
}

impl GpuPropagator {
    /// Uploads the plan's kernel spectrum and twiddles and prepares every pass.
    ///
    /// Errors: [`GpuError::Unsupported`] for a plan of precision f64 or of the direct method,
    /// [`GpuError::TooLarge`] when the padded grid exceeds the device's largest storage binding.
    pub fn new(gpu: &Gpu, plan: &Plan) -> Result<Self> {
        if plan.precision() != Precision::F32 {
            return Err(GpuError::Unsupported {
                what: "plans of precision f64",
                hint: "the GPU computes in f32: plan with Precision::F32 (--precision f32), or \
                       use the CPU backend",
            });
        }
        if !matches!(
            plan.method(),
            PropagationMethod::Fft | PropagationMethod::Asm | PropagationMethod::FresnelTf
        ) {
            return Err(GpuError::Unsupported {
                what: "the direct method",
                hint: "plan with the fft, asm or fresnel-tf method, or use the CPU backend",
            });
        }
        let spectrum = kernel_spectrum(plan)?;
        let (py, px) = spectrum.padded;
        let (sy, sx) = spectrum.start;
        let input_shape = shape2(&plan.input_shape());
        let output_shape = shape2(&plan.output_shape());
        let work_bytes = (py * px * 8) as u64;
        if work_bytes > gpu.max_binding_bytes() {
            return Err(GpuError::TooLarge {
                what: "the padded FFT grid",
                needed_bytes: work_bytes,
                limit_bytes: gpu.max_binding_bytes(),
            });
        }
        let (Some(rx), Some(ry)) = (factorize(px), factorize(py)) else {
            return Err(GpuError::Unsupported {
                what: "padded lengths with prime factors other than 2, 3 and 5",
                hint: "use the CPU backend",
            });
        };
        let dev = &gpu.inner.device;
        let max_dim = gpu.inner.limits.max_compute_workgroups_per_dimension;

        // Buffers.
        let storage = |label: &str, bytes: usize, extra: wgpu::BufferUsages| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(8) as u64,
                usage: wgpu::BufferUsages::STORAGE | extra,
                mapped_at_creation: false,
            })
        };
        let (niy, nix) = input_shape;
        let (noy, nox) = output_shape;
        let input = storage("input", niy * nix * 8, wgpu::BufferUsages::COPY_DST);
        let output = storage("output", noy * nox * 8, wgpu::BufferUsages::COPY_SRC);
        let work = [
            storage("work a", py * px * 8, wgpu::BufferUsages::empty()),
            storage("work b", py * px * 8, wgpu::BufferUsages::empty()),
        ];
        let readback = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: (noy * nox * 8).max(8) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let spectrum_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("kernel spectrum"),
            contents: bytemuck::cast_slice(&to_f32_pairs(&spectrum.values)),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let mut twiddles = twiddle_table(px);
        twiddles.extend(twiddle_table(py));
        let twiddle_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("twiddles"),
            contents: bytemuck::cast_slice(&twiddles),
            usage: wgpu::BufferUsages::STORAGE,
        });

        // The stage sequence: rows forward, columns forward, (multiply), columns inverse, rows
        // inverse; each stage reads one work buffer and writes the other.
        let rows = Lines {
            n: px,
            count: py,
            line_stride: px,
            elem_stride: 1,
            twiddle_offset: 0,
        };
        let cols = Lines {
            n: py,
            count: px,
            line_stride: 1,
            elem_stride: px,
            twiddle_offset: px,
        };
        let forward: Vec<StageParams> = stages(rows, &rx, false)
            .into_iter()
            .chain(stages(cols, &ry, false))
            .collect();
        let inverse: Vec<StageParams> = stages(cols, &ry, true)
            .into_iter()
            .chain(stages(rows, &rx, true))
            .collect();

        // Uniform blocks at the device's offset alignment: the convolution block, then one
        // block per stage.
        let align = gpu.inner.limits.min_uniform_buffer_offset_alignment as usize;
        let block = 32usize.div_ceil(align) * align;
        let n_stages = forward.len() + inverse.len();
        let mut uniforms = vec![0u8; block * (1 + n_stages)];
        let conv = ConvParams {
            niy: niy as u32,
            nix: nix as u32,
            py: py as u32,
            px: px as u32,
            noy: noy as u32,
            nox: nox as u32,
            sy: sy as u32,
            sx: sx as u32,
        };
        uniforms[..32].copy_from_slice(bytemuck::bytes_of(&conv));
        for (i, s) in forward.iter().chain(&inverse).enumerate() {
            let o = block * (1 + i);
            uniforms[o..o + 32].copy_from_slice(bytemuck::bytes_of(s));
        }
        let uniform_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("uniforms"),
            contents: &uniforms,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let uniform_at = |i: usize| {
            wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &uniform_buf,
                offset: (block * i) as u64,
                size: std::num::NonZeroU64::new(32),
            })
        };

        // Layouts and pipelines.
        let fft_layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("fft stage"),
            entries: &[
                storage_entry(0, true),
                storage_entry(1, false),
                storage_entry(2, true),
                uniform_entry(3),
            ],
        });
        let conv_layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("convolve"),
            entries: &[
                storage_entry(0, true),
                storage_entry(1, false),
                storage_entry(2, true),
                storage_entry(3, false),
                uniform_entry(4),
            ],
        });
        let fft_module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("fft_stage.wgsl"),
            source: wgpu::ShaderSource::Wgsl(crate::shaders::FFT_STAGE.into()),
        });
        let conv_module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("convolve.wgsl"),
            source: wgpu::ShaderSource::Wgsl(crate::shaders::CONVOLVE.into()),
        });
        let pipelines = Pipelines {
            fft: pipeline(dev, &fft_layout, &fft_module, "main"),
            pad: pipeline(dev, &conv_layout, &conv_module, "pad"),
            multiply: pipeline(dev, &conv_layout, &conv_module, "multiply"),
            crop: pipeline(dev, &conv_layout, &conv_module, "crop"),
        };

        // Bind groups: the convolution pieces on work buffer a or b, and each stage from the
        // buffer it reads to the other.
        let mut bind_groups = Vec::new();
        for w in &work {
            bind_groups.push(dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("convolve"),
                layout: &conv_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: input.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: w.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: spectrum_buf.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: output.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 4,
                        resource: uniform_at(0),
                    },
                ],
            }));
        }
        let mut passes = vec![Pass {
            kind: Kind::Pad,
            bind_group: 0,
            groups: workgroups(py * px, max_dim),
        }];
        let mut current = 0usize;
        let mut stage_pass = |i: usize, s: &StageParams, current: &mut usize| {
            let (from, to) = (*current, 1 - *current);
            bind_groups.push(dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("fft stage"),
                layout: &fft_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: work[from].as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: work[to].as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: twiddle_buf.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: uniform_at(1 + i),
                    },
                ],
            }));
            *current = to;
            Pass {
                kind: Kind::Fft,
                bind_group: bind_groups.len() - 1,
                groups: workgroups(s.lines as usize * (s.n / s.radix) as usize, max_dim),
            }
        };
        for (i, s) in forward.iter().enumerate() {
            passes.push(stage_pass(i, s, &mut current));
        }
        passes.push(Pass {
            kind: Kind::Multiply,
            bind_group: current,
            groups: workgroups(py * px, max_dim),
        });
        for (i, s) in inverse.iter().enumerate() {
            passes.push(stage_pass(forward.len() + i, s, &mut current));
        }
        passes.push(Pass {
            kind: Kind::Crop,
            bind_group: current,
            groups: workgroups(noy * nox, max_dim),
        });
        Ok(Self {
            gpu: gpu.clone(),
            plan: plan.clone(),
            input_shape,
            output_shape,
            input,
            output,
            readback,
            pipelines,
            bind_groups,
            passes,
            lock: Mutex::new(()),
        })
    }

    /// The plan this propagator runs.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The adapter it runs on.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// Propagates a 1D field (length = the plan's input length); returns the output window.
    pub fn propagate_1d<T: Real>(
        &self,
        input: ArrayView1<Complex<T>>,
    ) -> Result<Array1<Complex<T>>> {
        if self.plan.dims() != 1 {
            return Err(NlosError::DimensionMismatch {
                call: "propagate_1d",
                plan_dims: self.plan.dims(),
            }
            .into());
        }
        let out = self.propagate_2d_unchecked(input.insert_axis(Axis(0)))?;
        let m = out.len();
        out.into_shape_with_order(m)
            .map_err(|e| NlosError::Internal(format!("reshape: {e}")).into())
    }

    /// Propagates a 2D field of shape `(ny, nx)` = the plan's input; returns the output window.
    pub fn propagate_2d<T: Real>(
        &self,
        input: ArrayView2<Complex<T>>,
    ) -> Result<Array2<Complex<T>>> {
        if self.plan.dims() != 2 {
            return Err(NlosError::DimensionMismatch {
                call: "propagate_2d",
                plan_dims: self.plan.dims(),
            }
            .into());
        }
        self.propagate_2d_unchecked(input)
    }

    fn propagate_2d_unchecked<T: Real>(
        &self,
        input: ArrayView2<Complex<T>>,
    ) -> Result<Array2<Complex<T>>> {
        if input.dim() != self.input_shape {
            return Err(NlosError::ShapeMismatch {
                what: "input field",
                expected: self.plan.input_shape(),
                got: input.shape().to_vec(),
            }
            .into());
        }
        let mut data = Vec::with_capacity(input.len());
        for c in input.iter() {
            let c = T::to_c64(*c);
            let v = [c.re as f32, c.im as f32];
            if !(v[0].is_finite() && v[1].is_finite()) {
                return Err(NlosError::InvalidParameter {
                    name: "input field sample (GPU, f32)",
                    value: format!("{c}"),
                    range: "finite and within the f32 range (|re|, |im| < 3.4e38)",
                }
                .into());
            }
            data.push(v);
        }
        let _guard = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        let out = self.execute(&data)?;
        let (noy, nox) = self.output_shape;
        let values: Vec<Complex<T>> = out
            .iter()
            .map(|v| T::from_c64(Complex64::new(f64::from(v[0]), f64::from(v[1]))))
            .collect();
        Array2::from_shape_vec((noy, nox), values)
            .map_err(|e| NlosError::Internal(format!("GPU output shape: {e}")).into())
    }

    /// A command encoder with every pass of the propagation recorded.
    fn encode_passes(&self) -> wgpu::CommandEncoder {
        let mut enc =
            self.gpu
                .inner
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("propagate"),
                });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("propagate"),
                timestamp_writes: None,
            });
            for p in &self.passes {
                pass.set_pipeline(self.pipelines.get(p.kind));
                pass.set_bind_group(0, &self.bind_groups[p.bind_group], &[]);
                pass.dispatch_workgroups(p.groups.0, p.groups.1, 1);
            }
        }
        enc
    }

    /// Runs the propagation again on the field last uploaded (zeros before the first call),
    /// leaving the result on the GPU, and waits for it: no transfer either way. What a pipeline
    /// that keeps its fields on the GPU pays per field (the benchmarks' "execute-only" case).
    pub fn execute_resident(&self) -> Result<()> {
        let _guard = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        let inner = &self.gpu.inner;
        inner.queue.submit([self.encode_passes().finish()]);
        inner
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| GpuError::Execution {
                detail: e.to_string(),
            })
    }

    /// Uploads `data`, runs every pass and reads the output back.
    fn execute(&self, data: &[[f32; 2]]) -> Result<Vec<[f32; 2]>> {
        let inner = &self.gpu.inner;
        let (dev, queue) = (&inner.device, &inner.queue);
        if !data.is_empty() {
            queue.write_buffer(&self.input, 0, bytemuck::cast_slice(data));
        }
        let mut enc = self.encode_passes();
        let (noy, nox) = self.output_shape;
        let bytes = (noy * nox * 8) as u64;
        if bytes > 0 {
            enc.copy_buffer_to_buffer(&self.output, 0, &self.readback, 0, bytes);
        }
        queue.submit([enc.finish()]);
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let slice = self.readback.slice(..bytes);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        dev.poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Execution {
                detail: e.to_string(),
            })?;
        rx.recv()
            .map_err(|e| GpuError::Execution {
                detail: e.to_string(),
            })?
            .map_err(|e| GpuError::Execution {
                detail: e.to_string(),
            })?;
        let out = {
            let view = slice.get_mapped_range().map_err(|e| GpuError::Execution {
                detail: e.to_string(),
            })?;
            bytemuck::cast_slice::<u8, [f32; 2]>(&view).to_vec()
        };
        self.readback.unmap();
        Ok(out)
    }
}

impl nlos_core::Propagate for GpuPropagator {
    type Error = GpuError;

    fn plan(&self) -> &Plan {
        GpuPropagator::plan(self)
    }

    fn propagate_1d<T: Real>(&self, input: ArrayView1<Complex<T>>) -> Result<Array1<Complex<T>>> {
        GpuPropagator::propagate_1d(self, input)
    }

    fn propagate_2d<T: Real>(&self, input: ArrayView2<Complex<T>>) -> Result<Array2<Complex<T>>> {
        GpuPropagator::propagate_2d(self, input)
    }
}
