//! [`GpuPropagator`]: the padded FFT convolution of a spectral [`Plan`] on the GPU, with the
//! kernel spectrum the CPU plan builds (`nlos_core::propagation::kernel_spectrum`, f64 rounded
//! to f32).

use std::sync::Mutex;

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};
use nlos_core::math::scale;
use nlos_core::propagation::{
    Plan, PropagationMethod, check_input_1d, check_input_2d, kernel_spectrum,
};
use nlos_core::{Complex32, Complex64, NlosError, Precision, Real};
use num_complex::Complex;
use wgpu::util::DeviceExt;

use crate::context::Gpu;
use crate::error::{GpuError, Result};
use crate::fft::{FftPass, FftPipelines, passes_2d, radices_2d, record_passes, twiddle_table};
use crate::passes::{
    UniformBlocks, entry, pipeline, read_back, storage_entry, uniform_entry, wait, workgroups,
};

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
    Stage,
    Line,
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
    fft: FftPipelines,
    pad: wgpu::ComputePipeline,
    multiply: wgpu::ComputePipeline,
    crop: wgpu::ComputePipeline,
}

impl Pipelines {
    fn get(&self, kind: Kind) -> &wgpu::ComputePipeline {
        match kind {
            Kind::Stage => &self.fft.stage,
            Kind::Line => &self.fft.line,
            Kind::Pad => &self.pad,
            Kind::Multiply => &self.multiply,
            Kind::Crop => &self.crop,
        }
    }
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

/// What the GPU passes need to know of a plan: shapes, padding, the window's start, radices.
struct Geometry {
    input: (usize, usize),
    output: (usize, usize),
    padded: (usize, usize),
    start: (usize, usize),
    radices_x: Vec<u32>,
    radices_y: Vec<u32>,
}

impl Geometry {
    /// Checks that the GPU runs `plan` (f32, a spectral method, within the binding limit, radices
    /// 2, 3, 5) and lays it out.
    fn new(gpu: &Gpu, plan: &Plan, padded: (usize, usize), start: (usize, usize)) -> Result<Self> {
        let (py, px) = padded;
        let work_bytes = (py * px * 8) as u64;
        if work_bytes > gpu.max_binding_bytes() {
            return Err(GpuError::TooLarge {
                what: "the padded FFT grid",
                needed_bytes: work_bytes,
                limit_bytes: gpu.max_binding_bytes(),
            });
        }
        let (radices_x, radices_y) = radices_2d(padded)?;
        Ok(Self {
            input: shape2(&plan.input_shape()),
            output: shape2(&plan.output_shape()),
            padded,
            start,
            radices_x,
            radices_y,
        })
    }

    /// The FFT passes: rows then columns forward; columns then rows inverse.
    fn passes(&self, max_line: usize) -> (Vec<FftPass>, Vec<FftPass>) {
        let r = (self.radices_x.as_slice(), self.radices_y.as_slice());
        (
            passes_2d(self.padded, r, 1, false, max_line),
            passes_2d(self.padded, r, 1, true, max_line),
        )
    }

    fn conv_params(&self) -> ConvParams {
        let ((niy, nix), (noy, nox)) = (self.input, self.output);
        let ((py, px), (sy, sx)) = (self.padded, self.start);
        ConvParams {
            niy: niy as u32,
            nix: nix as u32,
            py: py as u32,
            px: px as u32,
            noy: noy as u32,
            nox: nox as u32,
            sy: sy as u32,
            sx: sx as u32,
        }
    }
}

/// The buffers of one propagator.
struct Buffers {
    input: wgpu::Buffer,
    output: wgpu::Buffer,
    /// The ping-pong work buffers of the FFT stages.
    work: [wgpu::Buffer; 2],
    readback: wgpu::Buffer,
    spectrum: wgpu::Buffer,
    twiddles: wgpu::Buffer,
}

impl Buffers {
    fn new(dev: &wgpu::Device, g: &Geometry, spectrum: &[Complex64]) -> Self {
        let storage = |label: &str, bytes: usize, extra: wgpu::BufferUsages| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(8) as u64,
                usage: wgpu::BufferUsages::STORAGE | extra,
                mapped_at_creation: false,
            })
        };
        let ((niy, nix), (noy, nox), (py, px)) = (g.input, g.output, g.padded);
        let mut twiddles = twiddle_table(px);
        twiddles.extend(twiddle_table(py));
        Self {
            input: storage("input", niy * nix * 8, wgpu::BufferUsages::COPY_DST),
            output: storage("output", noy * nox * 8, wgpu::BufferUsages::COPY_SRC),
            work: [
                storage("work a", py * px * 8, wgpu::BufferUsages::empty()),
                storage("work b", py * px * 8, wgpu::BufferUsages::empty()),
            ],
            readback: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: (noy * nox * 8).max(8) as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            spectrum: dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("kernel spectrum"),
                contents: bytemuck::cast_slice(&to_f32_pairs(spectrum)),
                usage: wgpu::BufferUsages::STORAGE,
            }),
            twiddles: dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("twiddles"),
                contents: bytemuck::cast_slice(&twiddles),
                usage: wgpu::BufferUsages::STORAGE,
            }),
        }
    }
}

/// The bind group layouts of the two shaders.
struct Layouts {
    conv: wgpu::BindGroupLayout,
}

impl Layouts {
    fn new(dev: &wgpu::Device) -> Self {
        Self {
            conv: dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("convolve"),
                entries: &[
                    storage_entry(0, true),
                    storage_entry(1, false),
                    storage_entry(2, true),
                    storage_entry(3, false),
                    uniform_entry(4),
                ],
            }),
        }
    }

    fn pipelines(&self, dev: &wgpu::Device) -> Pipelines {
        let module = |label: &str, src: &str| {
            dev.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            })
        };
        let conv = module("convolve.wgsl", crate::shaders::CONVOLVE);
        Pipelines {
            fft: FftPipelines::new(dev),
            pad: pipeline(dev, &self.conv, &conv, "pad"),
            multiply: pipeline(dev, &self.conv, &conv, "multiply"),
            crop: pipeline(dev, &self.conv, &conv, "crop"),
        }
    }
}

/// The bind groups and the dispatch sequence: pad into work buffer a; the FFT passes (a
/// global-memory stage moves the data to the other buffer, a workgroup-memory line pass works in
/// place); the multiply and the crop on the buffer the passes left.
fn schedule(
    gpu: &Gpu,
    g: &Geometry,
    b: &Buffers,
    u: &UniformBlocks,
    layouts: &Layouts,
    pipelines: &Pipelines,
    max_line: usize,
) -> (Vec<wgpu::BindGroup>, Vec<Pass>) {
    let dev = &gpu.inner.device;
    let max_dim = gpu.inner.limits.max_compute_workgroups_per_dimension;
    let (forward, inverse) = g.passes(max_line);
    let ((py, px), (noy, nox)) = (g.padded, g.output);
    let mut groups: Vec<wgpu::BindGroup> = b
        .work
        .iter()
        .map(|w| {
            dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("convolve"),
                layout: &layouts.conv,
                entries: &[
                    entry(0, b.input.as_entire_binding()),
                    entry(1, w.as_entire_binding()),
                    entry(2, b.spectrum.as_entire_binding()),
                    entry(3, b.output.as_entire_binding()),
                    entry(4, u.at(0)),
                ],
            })
        })
        .collect();
    let mut passes = vec![Pass {
        kind: Kind::Pad,
        bind_group: 0,
        groups: workgroups(py * px, max_dim),
    }];
    let fft = |list: &[FftPass], first: usize, start: usize, groups: &mut Vec<_>| {
        let (d, end) = record_passes(
            dev,
            &pipelines.fft,
            &b.work,
            &b.twiddles,
            u,
            first,
            list,
            start,
            max_dim,
            groups,
        );
        let passes = d.into_iter().map(|d| Pass {
            kind: if d.line { Kind::Line } else { Kind::Stage },
            bind_group: d.bind_group,
            groups: d.groups,
        });
        (passes.collect::<Vec<_>>(), end)
    };
    let (f, after_forward) = fft(&forward, 1, 0, &mut groups);
    passes.extend(f);
    passes.push(Pass {
        kind: Kind::Multiply,
        bind_group: after_forward,
        groups: workgroups(py * px, max_dim),
    });
    let (i, after_inverse) = fft(&inverse, 1 + forward.len(), after_forward, &mut groups);
    passes.extend(i);
    passes.push(Pass {
        kind: Kind::Crop,
        bind_group: after_inverse,
        groups: workgroups(noy * nox, max_dim),
    });
    (groups, passes)
}

impl GpuPropagator {
    /// Uploads the plan's kernel spectrum and twiddles and prepares every pass.
    ///
    /// Errors: [`GpuError::Unsupported`] for a plan of precision f64 or of the direct method,
    /// [`GpuError::TooLarge`] when the padded grid exceeds the device's largest storage binding.
    pub fn new(gpu: &Gpu, plan: &Plan) -> Result<Self> {
        Self::with_max_line(gpu, plan, gpu.fft_line_limit())
    }

    /// [`GpuPropagator::new`] with FFT lines up to `max_line` (at most 2048) transformed in
    /// workgroup memory and longer ones by one global-memory pass per stage, instead of the
    /// adapter's choice ([`Gpu::fft_line_limit`]): for the tests of both paths on any adapter.
    #[doc(hidden)]
    pub fn with_max_line(gpu: &Gpu, plan: &Plan, max_line: usize) -> Result<Self> {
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
        let geometry = Geometry::new(gpu, plan, spectrum.padded, spectrum.start)?;
        let dev = &gpu.inner.device;
        let buffers = Buffers::new(dev, &geometry, &spectrum.values);
        let (forward, inverse) = geometry.passes(max_line);
        let conv = geometry.conv_params();
        let blocks: Vec<&[u8]> = std::iter::once(bytemuck::bytes_of(&conv))
            .chain(forward.iter().chain(&inverse).map(FftPass::bytes))
            .collect();
        let uniforms = UniformBlocks::new(gpu, &blocks);
        let layouts = Layouts::new(dev);
        let pipelines = layouts.pipelines(dev);
        let (bind_groups, passes) = schedule(
            gpu, &geometry, &buffers, &uniforms, &layouts, &pipelines, max_line,
        );
        let Buffers {
            input,
            output,
            readback,
            ..
        } = buffers;
        Ok(Self {
            gpu: gpu.clone(),
            plan: plan.clone(),
            output_shape: geometry.output,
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
    /// The CPU propagator's checks and errors ([`check_input_1d`]).
    pub fn propagate_1d<T: Real>(
        &self,
        input: ArrayView1<Complex<T>>,
    ) -> Result<Array1<Complex<T>>> {
        check_input_1d(&self.plan, input)?;
        let out = self.run(input.insert_axis(Axis(0)))?;
        let m = out.len();
        out.into_shape_with_order(m)
            .map_err(|e| NlosError::Internal(format!("reshape: {e}")).into())
    }

    /// Propagates a 2D field of shape `(ny, nx)` = the plan's input; returns the output window.
    /// The CPU propagator's checks and errors ([`check_input_2d`]).
    pub fn propagate_2d<T: Real>(
        &self,
        input: ArrayView2<Complex<T>>,
    ) -> Result<Array2<Complex<T>>> {
        check_input_2d(&self.plan, input)?;
        self.run(input)
    }

    /// Narrows a checked field to f32 with the CPU's power-of-two scaling (a field far from
    /// magnitude 1 is scaled by 2^−exp into the f32 range, exactly), runs every pass, and
    /// widens the result by 2^exp.
    fn run<T: Real>(&self, input: ArrayView2<Complex<T>>) -> Result<Array2<Complex<T>>> {
        let exp = scale::f32_exponent(input);
        let narrow = scale::narrow_checked(input, exp)?;
        let data: Vec<[f32; 2]> = narrow.iter().map(|c| [c.re, c.im]).collect();
        let _guard = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        let out = self.execute(&data)?;
        let (noy, nox) = self.output_shape;
        let values: Vec<Complex32> = out.iter().map(|v| Complex32::new(v[0], v[1])).collect();
        let out = Array2::from_shape_vec((noy, nox), values)
            .map_err(|e| NlosError::Internal(format!("GPU output shape: {e}")))?;
        Ok(scale::from_f32_scaled(out, exp)?)
    }

    /// A command encoder with every pass of the propagation recorded, with timestamps written
    /// at its start and end when `timestamps` is given.
    fn encode_passes(&self, timestamps: Option<&wgpu::QuerySet>) -> wgpu::CommandEncoder {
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
                timestamp_writes: timestamps.map(|q| wgpu::ComputePassTimestampWrites {
                    query_set: q,
                    beginning_of_pass_write_index: Some(0),
                    end_of_pass_write_index: Some(1),
                }),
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
        self.gpu
            .inner
            .queue
            .submit([self.encode_passes(None).finish()]);
        wait(&self.gpu)
    }

    /// [`GpuPropagator::execute_resident`] timed on the device by timestamp queries written
    /// at the start and the end of its compute pass: the time the device spent on the
    /// propagation, without the submission and the wait. `None` when the device has no
    /// timestamp queries ([`Gpu::has_timestamps`]).
    pub fn execute_resident_timed(&self) -> Result<Option<std::time::Duration>> {
        if !self.gpu.has_timestamps() {
            self.execute_resident()?;
            return Ok(None);
        }
        let dev = &self.gpu.inner.device;
        let queries = dev.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("propagation timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let resolve = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamps"),
            size: 16,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let staging = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamps readback"),
            size: 16,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let _guard = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        let mut enc = self.encode_passes(Some(&queries));
        enc.resolve_query_set(&queries, 0..2, &resolve, 0);
        enc.copy_buffer_to_buffer(&resolve, 0, &staging, 0, 16);
        self.gpu.inner.queue.submit([enc.finish()]);
        let ticks: Vec<u64> = read_back(&self.gpu, &staging, 16)?;
        let period_ns = f64::from(self.gpu.inner.queue.get_timestamp_period());
        let ns = ticks[1].saturating_sub(ticks[0]) as f64 * period_ns;
        Ok(Some(std::time::Duration::from_secs_f64(ns * 1e-9)))
    }

    /// Uploads `data`, runs every pass and reads the output back.
    fn execute(&self, data: &[[f32; 2]]) -> Result<Vec<[f32; 2]>> {
        let inner = &self.gpu.inner;
        let queue = &inner.queue;
        if !data.is_empty() {
            queue.write_buffer(&self.input, 0, bytemuck::cast_slice(data));
        }
        let mut enc = self.encode_passes(None);
        let (noy, nox) = self.output_shape;
        let bytes = (noy * nox * 8) as u64;
        if bytes > 0 {
            enc.copy_buffer_to_buffer(&self.output, 0, &self.readback, 0, bytes);
        }
        queue.submit([enc.finish()]);
        read_back(&self.gpu, &self.readback, bytes)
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
