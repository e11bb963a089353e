//! [`GpuReconstructor`]: the fast confocal phasor-field reconstruction
//! ([`ReconMethod::ConfocalFast`]) on the GPU, from the tables nlos-core builds for it
//! ([`ReconstructionPlan::spectral_tables`], [`phasor_weights`]; f64 on the host, rounded once).
//!
//! Per call: the capture is uploaded once, in chunks of wall points that fit the device's
//! largest storage binding, and each chunk's temporal sums at the kept bins are formed as it
//! arrives (`shaders/reconstruct.wgsl` `phasor`). The kept bins are split into groups whose
//! spectra and tables fit one binding each: per group, the phasor planes are placed into the
//! zero-padded grid (`place`), transformed as one stack of 2D FFTs and multiplied by the transfer
//! function (`seed`). Then, per chunk of depths, the spectral sums of every depth of the chunk
//! (`accumulate`, one pass per group, the later groups adding to the earlier), one inverse 2D
//! FFT per depth (again one stack) and the output window (`crop`), read back before the next
//! chunk. Intensity, scaling and checks are nlos-core's [`finish`], the same as the CPU path's.

use std::sync::Mutex;
use std::time::Instant;

use ndarray::{Array3, s};
use nlos_core::Complex32;
use nlos_core::transient::capture::Transient;
use nlos_core::transient::reconstruct::{
    Progress, ReconMethod, Reconstruct, Reconstruction, ReconstructionPlan, SpectralTables,
    Timings, finish, phasor_weights,
};
use wgpu::util::DeviceExt;

use crate::context::Gpu;
use crate::error::{GpuError, Result};
use crate::fft::{FftPass, FftPipelines, passes_2d, radices_2d, record_passes, twiddle_table};
use crate::passes::{
    UniformBlocks, entry, pipeline, read_back, storage_entry, uniform_entry, wait, workgroups,
};

/// Most bytes one stack of depth planes may take (per work buffer): larger chunks of depths
/// gain little once the GPU is full.
const DEPTH_CHUNK_BYTES: u64 = 256 << 20;

/// The uniform block of `shaders/reconstruct.wgsl` (its `Recon`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct ReconParams {
    nt: u32,
    nf: u32,
    nx: u32,
    ny: u32,
    npx: u32,
    np: u32,
    point0: u32,
    points: u32,
    d0: u32,
    slots: u32,
    nyo: u32,
    nxo: u32,
    scale: f32,
    pad: [u32; 3],
}

/// The uniform block of one group of kept frequencies (the shader's `Group`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GroupParams {
    nf: u32,
    q0: u32,
    add: u32,
    pad: u32,
}

/// Sizes of a run and how it is split to fit the device.
#[derive(Debug, Clone, Copy)]
struct Dims {
    nt: usize,
    nf: usize,
    wall: (usize, usize),
    padded: (usize, usize),
    out: (usize, usize, usize),
    /// Depth planes per chunk.
    slots: usize,
    /// Wall points per capture chunk.
    points: usize,
    /// Kept frequencies per group (the spectra and tables of one group fit one binding).
    group: usize,
}

impl Dims {
    fn np(&self) -> usize {
        self.padded.0 * self.padded.1
    }

    fn plane_out(&self) -> usize {
        self.out.1 * self.out.2
    }

    /// Checks the sizes against the device's largest binding `limit` and splits the work into
    /// chunks of at most `chunk_limit` bytes (or one element).
    fn new(
        plan: &ReconstructionPlan,
        tables: &SpectralTables,
        limit: u64,
        chunk_limit: u64,
    ) -> Result<Self> {
        let nt = plan.time_bins();
        let nf = tables.frequencies;
        let padded = tables.padded;
        let np = (padded.0 * padded.1) as u64;
        let out = plan.output_shape();
        let too_large = |what: &'static str, needed_bytes: u64| GpuError::TooLarge {
            what,
            needed_bytes,
            limit_bytes: limit,
        };
        let (ny, nx) = plan.wall_grid().shape();
        let phasor_bytes = (nf * ny * nx) as u64 * 8;
        if phasor_bytes > limit {
            return Err(too_large(
                "the phasor field of the kept frequencies (frequencies x wall points x 8 bytes)",
                phasor_bytes,
            ));
        }
        if nt as u64 * 4 > limit {
            return Err(too_large("one time series of the capture", nt as u64 * 4));
        }
        let plane_bytes = np * 8;
        let out_plane = (out.1 * out.2) as u64 * 8;
        let chunk_limit = chunk_limit.min(limit);
        let slots = (chunk_limit.min(DEPTH_CHUNK_BYTES) / plane_bytes.max(out_plane).max(1))
            .clamp(1, out.0 as u64) as usize;
        if plane_bytes > limit {
            return Err(too_large("one padded depth plane", plane_bytes));
        }
        let points = ((chunk_limit / (nt as u64 * 4)) as usize).clamp(1, ny * nx);
        let group = ((chunk_limit / plane_bytes) as usize).clamp(1, nf.max(1));
        Ok(Self {
            nt,
            nf,
            wall: (ny, nx),
            padded,
            out,
            slots,
            points,
            group,
        })
    }

    /// The groups of kept frequencies: `(first, count)`.
    fn groups(&self) -> Vec<(usize, usize)> {
        (0..self.nf)
            .step_by(self.group)
            .map(|q0| (q0, self.group.min(self.nf - q0)))
            .collect()
    }

    fn params(&self) -> ReconParams {
        let (py, px) = self.padded;
        ReconParams {
            nt: self.nt as u32,
            nf: self.nf as u32,
            nx: self.wall.1 as u32,
            ny: self.wall.0 as u32,
            npx: px as u32,
            np: (py * px) as u32,
            point0: 0,
            points: 0,
            d0: 0,
            slots: self.slots as u32,
            nyo: self.out.1 as u32,
            nxo: self.out.2 as u32,
            scale: 1.0 / (py * px) as f32,
            pad: [0; 3],
        }
    }
}

/// The device buffers of one reconstructor.
struct Buffers {
    capture: wgpu::Buffer,
    weights: wgpu::Buffer,
    /// The phasor field of every kept frequency on the wall (unpadded).
    phasor: wgpu::Buffer,
    /// Ping-pong buffers of the FFT stages, each a stack of `max(group, slots)` padded planes.
    work: [wgpu::Buffer; 2],
    out: wgpu::Buffer,
    readback: wgpu::Buffer,
    twiddles: wgpu::Buffer,
    /// Per group of frequencies: the seeds, then transfer, count, phase0, phase_step,
    /// step_residual.
    groups: Vec<[wgpu::Buffer; 6]>,
}

impl Buffers {
    fn new(dev: &wgpu::Device, d: &Dims, t: &SpectralTables) -> Self {
        let storage = |label: &str, bytes: usize, extra: wgpu::BufferUsages| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(8) as u64,
                usage: wgpu::BufferUsages::STORAGE | extra,
                mapped_at_creation: false,
            })
        };
        let init = |label: &str, contents: &[u8]| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        let np = d.np();
        let stack = d.group.max(d.slots) * np * 8;
        let out_bytes = d.slots * d.plane_out() * 8;
        let (py, px) = d.padded;
        let mut twiddles = twiddle_table(px);
        twiddles.extend(twiddle_table(py));
        let copy_dst = wgpu::BufferUsages::COPY_DST;
        let groups = d
            .groups()
            .into_iter()
            .map(|(q0, n)| {
                let r = q0 * np..(q0 + n) * np;
                let transfer: Vec<[f32; 2]> =
                    t.transfer[r.clone()].iter().map(|c| [c.re, c.im]).collect();
                [
                    storage("seeds", n * np * 8, wgpu::BufferUsages::empty()),
                    init("transfer", bytemuck::cast_slice(&transfer)),
                    init("count", bytemuck::cast_slice(&t.count[r.clone()])),
                    init("phase0", bytemuck::cast_slice(&t.phase0[r.clone()])),
                    init("phase step", bytemuck::cast_slice(&t.phase_step[r.clone()])),
                    init("step residual", bytemuck::cast_slice(&t.step_residual[r])),
                ]
            })
            .collect();
        Self {
            capture: storage("capture chunk", d.points * d.nt * 4, copy_dst),
            weights: storage("phasor weights", d.nf * d.nt * 8, copy_dst),
            phasor: storage(
                "phasor field",
                d.nf * d.wall.0 * d.wall.1 * 8,
                wgpu::BufferUsages::empty(),
            ),
            work: [
                storage("work a", stack, wgpu::BufferUsages::empty()),
                storage("work b", stack, wgpu::BufferUsages::empty()),
            ],
            out: storage("depth planes", out_bytes, wgpu::BufferUsages::COPY_SRC),
            readback: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: out_bytes.max(8) as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            twiddles: init("twiddles", bytemuck::cast_slice(&twiddles)),
            groups,
        }
    }
}

/// One compute dispatch.
#[derive(Debug, Clone, Copy)]
struct Dispatch {
    pipeline: usize,
    bind_group: usize,
    groups: (u32, u32),
}

/// The pipelines (phasor, place, seed, accumulate, crop, FFT stage, FFT line; indexed by the
/// constants below) and the three sequences of dispatches: a capture chunk's temporal sums; per
/// group of frequencies the placement, forward FFTs and seeds; a depth chunk.
struct Schedule {
    pipelines: Vec<wgpu::ComputePipeline>,
    bind_groups: Vec<wgpu::BindGroup>,
    phasor: Vec<Dispatch>,
    spectra: Vec<Dispatch>,
    depths: Vec<Dispatch>,
}

const PHASOR: usize = 0;
const PLACE: usize = 1;
const SEED: usize = 2;
const ACCUMULATE: usize = 3;
const CROP: usize = 4;
const STAGE: usize = 5;
const LINE: usize = 6;

fn whole(buf: &wgpu::Buffer) -> wgpu::BindingResource<'_> {
    buf.as_entire_binding()
}

/// The uniform blocks: the run's (0), one per group of frequencies (`1 ..= groups`), then the
/// FFT passes' (forward, inverse).
fn uniform_blocks(gpu: &Gpu, d: &Dims, stages: &Stages) -> UniformBlocks {
    let params = d.params();
    let groups: Vec<GroupParams> = d
        .groups()
        .into_iter()
        .enumerate()
        .map(|(g, (q0, n))| GroupParams {
            nf: n as u32,
            q0: q0 as u32,
            add: u32::from(g > 0),
            pad: 0,
        })
        .collect();
    let blocks: Vec<&[u8]> = std::iter::once(bytemuck::bytes_of(&params))
        .chain(groups.iter().map(bytemuck::bytes_of))
        .chain(stages.forward.iter().map(FftPass::bytes))
        .chain(stages.inverse.iter().map(FftPass::bytes))
        .collect();
    UniformBlocks::new(gpu, &blocks)
}

/// The bind group layouts and pipelines of `shaders/reconstruct.wgsl` (indexed by `PHASOR` …
/// `CROP`) and of the FFT.
struct Kernels {
    layouts: Vec<wgpu::BindGroupLayout>,
    pipelines: Vec<wgpu::ComputePipeline>,
    fft: FftPipelines,
}

impl Kernels {
    fn new(dev: &wgpu::Device) -> Self {
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("reconstruct.wgsl"),
            source: wgpu::ShaderSource::Wgsl(crate::shaders::RECONSTRUCT.into()),
        });
        let layout = |entries: &[wgpu::BindGroupLayoutEntry]| {
            dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: None,
                entries,
            })
        };
        let st = |i: u32| storage_entry(i, true);
        let rw = |i: u32| storage_entry(i, false);
        let (un, gr) = (uniform_entry(0), uniform_entry(15));
        let layouts = vec![
            layout(&[un, st(1), st(2), rw(3)]),
            layout(&[un, gr, st(16), rw(3)]),
            layout(&[un, gr, st(4), st(5), rw(6)]),
            layout(&[un, gr, st(7), st(8), st(9), st(10), st(11), rw(12)]),
            layout(&[un, st(13), rw(14)]),
        ];
        let pipelines = ["phasor", "place", "seed", "accumulate", "crop"]
            .iter()
            .zip(&layouts)
            .map(|(name, l)| pipeline(dev, l, &module, name))
            .collect();
        Self {
            layouts,
            pipelines,
            fft: FftPipelines::new(dev),
        }
    }
}

/// Bind groups being built, and the dispatches that use them.
struct Recorder<'a> {
    dev: &'a wgpu::Device,
    kernels: &'a Kernels,
    max_dim: u32,
    bind_groups: Vec<wgpu::BindGroup>,
}

impl Recorder<'_> {
    /// A dispatch of `kernel` over `threads` threads with a new bind group of `entries`.
    fn dispatch(
        &mut self,
        kernel: usize,
        entries: &[wgpu::BindGroupEntry<'_>],
        threads: usize,
    ) -> Dispatch {
        self.bind_groups
            .push(self.dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &self.kernels.layouts[kernel],
                entries,
            }));
        Dispatch {
            pipeline: kernel,
            bind_group: self.bind_groups.len() - 1,
            groups: workgroups(threads, self.max_dim),
        }
    }

    /// The FFT passes `list` on the work buffers (from `work[0]`) with uniform blocks
    /// `first..`; and the index of the work buffer holding the result.
    fn fft(
        &mut self,
        b: &Buffers,
        u: &UniformBlocks,
        list: &[FftPass],
        first: usize,
    ) -> (Vec<Dispatch>, usize) {
        let (d, end) = record_passes(
            self.dev,
            &self.kernels.fft,
            &b.work,
            &b.twiddles,
            u,
            first,
            list,
            0,
            self.max_dim,
            &mut self.bind_groups,
        );
        let list = d
            .into_iter()
            .map(|d| Dispatch {
                pipeline: if d.line { LINE } else { STAGE },
                bind_group: d.bind_group,
                groups: d.groups,
            })
            .collect();
        (list, end)
    }
}

impl Schedule {
    fn new(gpu: &Gpu, d: &Dims, b: &Buffers, u: &UniformBlocks, stages: &Stages) -> Self {
        let dev = &gpu.inner.device;
        let kernels = Kernels::new(dev);
        let mut r = Recorder {
            dev,
            kernels: &kernels,
            max_dim: gpu.inner.limits.max_compute_workgroups_per_dimension,
            bind_groups: Vec::new(),
        };
        let groups = d.groups();
        let first_fft = 1 + groups.len();
        let phasor = r.dispatch(
            PHASOR,
            &[
                entry(0, u.at(0)),
                entry(1, whole(&b.capture)),
                entry(2, whole(&b.weights)),
                entry(3, whole(&b.phasor)),
            ],
            d.points * d.nf,
        );
        let (forward, fwd_end) = r.fft(b, u, &stages.forward, first_fft);
        let (inverse, inv_end) = r.fft(b, u, &stages.inverse, first_fft + stages.forward.len());
        let np = d.np();
        let mut spectra = Vec::new();
        let mut depths = Vec::new();
        for (g, (&(_, n), bufs)) in groups.iter().zip(&b.groups).enumerate() {
            let [seeds, transfer, count, phase0, phase_step, residual] = bufs;
            let grp = || u.at(1 + g);
            spectra.push(r.dispatch(
                PLACE,
                &[
                    entry(0, u.at(0)),
                    entry(15, grp()),
                    entry(16, whole(&b.phasor)),
                    entry(3, whole(&b.work[0])),
                ],
                n * np,
            ));
            spectra.extend(forward.iter().copied());
            spectra.push(r.dispatch(
                SEED,
                &[
                    entry(0, u.at(0)),
                    entry(15, grp()),
                    entry(4, whole(&b.work[fwd_end])),
                    entry(5, whole(transfer)),
                    entry(6, whole(seeds)),
                ],
                n * np,
            ));
            depths.push(r.dispatch(
                ACCUMULATE,
                &[
                    entry(0, u.at(0)),
                    entry(15, grp()),
                    entry(7, whole(seeds)),
                    entry(8, whole(count)),
                    entry(9, whole(phase0)),
                    entry(10, whole(phase_step)),
                    entry(11, whole(residual)),
                    entry(12, whole(&b.work[0])),
                ],
                d.slots * np,
            ));
        }
        depths.extend(inverse);
        depths.push(r.dispatch(
            CROP,
            &[
                entry(0, u.at(0)),
                entry(13, whole(&b.work[inv_end])),
                entry(14, whole(&b.out)),
            ],
            d.slots * d.plane_out(),
        ));
        let bind_groups = r.bind_groups;
        let Kernels {
            mut pipelines, fft, ..
        } = kernels;
        pipelines.push(fft.stage);
        pipelines.push(fft.line);
        Self {
            pipelines,
            bind_groups,
            phasor: vec![phasor],
            spectra,
            depths,
        }
    }

    /// Records `list` in one compute pass of `enc`.
    fn record(&self, enc: &mut wgpu::CommandEncoder, list: &[Dispatch]) {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: None,
            timestamp_writes: None,
        });
        for p in list {
            pass.set_pipeline(&self.pipelines[p.pipeline]);
            pass.set_bind_group(0, &self.bind_groups[p.bind_group], &[]);
            pass.dispatch_workgroups(p.groups.0, p.groups.1, 1);
        }
    }
}

/// The FFT passes: forward over the stack of kept frequencies, inverse over a depth chunk.
struct Stages {
    forward: Vec<FftPass>,
    inverse: Vec<FftPass>,
}

impl Stages {
    fn new(d: &Dims, max_line: usize) -> Result<Self> {
        let (rx, ry) = radices_2d(d.padded)?;
        let r = (rx.as_slice(), ry.as_slice());
        Ok(Self {
            forward: passes_2d(d.padded, r, d.nf, false, max_line),
            inverse: passes_2d(d.padded, r, d.slots, true, max_line),
        })
    }
}

/// The fast confocal reconstruction of a [`ReconstructionPlan`] on the GPU, in complex f32.
/// Tables, buffers, pipelines and bind groups are created once here and reused by every call.
///
/// The plan decides what is computed: the GPU evaluates exactly the tables the CPU plan builds,
/// so both backends differ only by round-off (docs/accuracy.md §4).
pub struct GpuReconstructor {
    gpu: Gpu,
    plan: ReconstructionPlan,
    dims: Dims,
    buffers: Buffers,
    uniforms: UniformBlocks,
    schedule: Schedule,
    /// One call at a time uses the buffers.
    lock: Mutex<()>,
}

impl std::fmt::Debug for GpuReconstructor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuReconstructor")
            .field("adapter", self.gpu.adapter())
            .field("dims", &self.dims)
            .finish_non_exhaustive()
    }
}

impl GpuReconstructor {
    /// Uploads the plan's tables and prepares every pass.
    ///
    /// Errors: [`GpuError::Unsupported`] for a method other than confocal-fast (the exact and
    /// non-confocal paths run on the CPU), [`GpuError::TooLarge`] when the phasor field of the
    /// kept frequencies on the wall, one padded plane or one time series exceeds the device's
    /// largest storage binding.
    pub fn new(gpu: &Gpu, plan: &ReconstructionPlan) -> Result<Self> {
        Self::with_chunk_limit(gpu, plan, u64::MAX)
    }

    /// [`GpuReconstructor::new`] with the capture and the depths split into chunks of at most
    /// `chunk_bytes` (when that is below the device's largest storage binding; one time series
    /// or one depth plane at least): more, smaller uploads and submissions, for tests of the
    /// chunking and for sharing the device.
    pub fn with_chunk_limit(
        gpu: &Gpu,
        plan: &ReconstructionPlan,
        chunk_bytes: u64,
    ) -> Result<Self> {
        Self::build(gpu, plan, chunk_bytes, gpu.fft_line_limit())
    }

    /// [`GpuReconstructor::new`] with FFT lines up to `max_line` in workgroup memory and longer
    /// ones by global-memory stages, instead of the adapter's choice
    /// ([`Gpu::fft_line_limit`]): for the tests of both paths on any adapter.
    #[doc(hidden)]
    pub fn with_max_line(gpu: &Gpu, plan: &ReconstructionPlan, max_line: usize) -> Result<Self> {
        Self::build(gpu, plan, u64::MAX, max_line)
    }

    fn build(
        gpu: &Gpu,
        plan: &ReconstructionPlan,
        chunk_bytes: u64,
        max_line: usize,
    ) -> Result<Self> {
        if plan.method() != ReconMethod::ConfocalFast {
            return Err(GpuError::Unsupported {
                what: "reconstruction methods other than confocal-fast",
                hint: "the exact and non-confocal methods run on the CPU backend",
            });
        }
        let tables = plan.spectral_tables()?;
        let dims = Dims::new(plan, &tables, gpu.max_binding_bytes(), chunk_bytes)?;
        let stages = Stages::new(&dims, max_line)?;
        let dev = &gpu.inner.device;
        let buffers = Buffers::new(dev, &dims, &tables);
        let uniforms = uniform_blocks(gpu, &dims, &stages);
        let schedule = Schedule::new(gpu, &dims, &buffers, &uniforms, &stages);
        Ok(Self {
            gpu: gpu.clone(),
            plan: plan.clone(),
            dims,
            buffers,
            uniforms,
            schedule,
            lock: Mutex::new(()),
        })
    }

    /// The plan this reconstructor runs.
    pub fn plan(&self) -> &ReconstructionPlan {
        &self.plan
    }

    /// The adapter it runs on.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// Depth planes computed per submission (as many as fit the device's largest binding, up
    /// to 256 MiB of padded planes).
    pub fn depth_chunk(&self) -> usize {
        self.dims.slots
    }

    /// Wall points uploaded per chunk of the capture.
    pub fn capture_chunk(&self) -> usize {
        self.dims.points
    }

    /// Kept frequencies per group (each group's spectra and tables fit one storage binding).
    pub fn frequency_group(&self) -> usize {
        self.dims.group
    }

    /// Reconstructs `transient` (the capture the plan was made for); `progress` is told of
    /// each finished depth.
    pub fn reconstruct(
        &self,
        transient: &Transient,
        progress: Option<Progress<'_>>,
    ) -> Result<Reconstruction> {
        let t_all = Instant::now();
        let weights = phasor_weights(transient, &self.plan)?;
        let _guard = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        let t = Instant::now();
        self.phasor_field(transient, &weights.values)?;
        let phasor_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let mut enc = self.encoder();
        self.schedule.record(&mut enc, &self.schedule.spectra);
        self.gpu.inner.queue.submit([enc.finish()]);
        wait(&self.gpu)?;
        let spectra_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let field = self.depths(progress)?;
        let depths_s = t.elapsed().as_secs_f64();
        let timings = Timings {
            phasor_s,
            spectra_s,
            depths_s,
            total_s: t_all.elapsed().as_secs_f64(),
        };
        Ok(finish(&self.plan, &weights, field, timings)?)
    }

    fn encoder(&self) -> wgpu::CommandEncoder {
        self.gpu
            .inner
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None })
    }

    /// Uploads the weights and the capture chunk by chunk, each chunk's temporal sums into the
    /// phasor field (every point is written once).
    fn phasor_field(&self, transient: &Transient, weights: &[Complex32]) -> Result<()> {
        let queue = &self.gpu.inner.queue;
        let d = &self.dims;
        let w: Vec<[f32; 2]> = weights.iter().map(|c| [c.re, c.im]).collect();
        queue.write_buffer(&self.buffers.weights, 0, bytemuck::cast_slice(&w));
        let data = transient.data();
        let flat = data
            .as_slice()
            .map(std::borrow::Cow::Borrowed)
            .unwrap_or_else(|| std::borrow::Cow::Owned(data.iter().copied().collect::<Vec<f32>>()));
        let mut params = d.params();
        for (c, chunk) in flat.chunks(d.points * d.nt).enumerate() {
            queue.write_buffer(&self.buffers.capture, 0, bytemuck::cast_slice(chunk));
            params.point0 = (c * d.points) as u32;
            params.points = (chunk.len() / d.nt) as u32;
            self.uniforms
                .write(&self.gpu, 0, bytemuck::bytes_of(&params));
            let mut enc = self.encoder();
            self.schedule.record(&mut enc, &self.schedule.phasor);
            queue.submit([enc.finish()]);
        }
        wait(&self.gpu)
    }

    /// The depth loop, one chunk of depths per submission, each read back into the volume.
    fn depths(&self, progress: Option<Progress<'_>>) -> Result<Array3<Complex32>> {
        let d = &self.dims;
        let (nz, nyo, nxo) = d.out;
        let mut field = Array3::<Complex32>::zeros((nz, nyo, nxo));
        let mut params = d.params();
        for d0 in (0..nz).step_by(d.slots) {
            let valid = d.slots.min(nz - d0);
            params.d0 = d0 as u32;
            params.slots = valid as u32;
            self.uniforms
                .write(&self.gpu, 0, bytemuck::bytes_of(&params));
            let mut enc = self.encoder();
            self.schedule.record(&mut enc, &self.schedule.depths);
            let bytes = (valid * d.plane_out() * 8) as u64;
            enc.copy_buffer_to_buffer(&self.buffers.out, 0, &self.buffers.readback, 0, bytes);
            self.gpu.inner.queue.submit([enc.finish()]);
            let planes: Vec<[f32; 2]> = read_back(&self.gpu, &self.buffers.readback, bytes)?;
            let mut dst = field.slice_mut(s![d0..d0 + valid, .., ..]);
            for (v, p) in dst.iter_mut().zip(&planes) {
                *v = Complex32::new(p[0], p[1]);
            }
            if let Some(p) = progress {
                for k in 1..=valid {
                    p(d0 + k, nz);
                }
            }
        }
        Ok(field)
    }
}

impl Reconstruct for GpuReconstructor {
    type Error = GpuError;

    fn plan(&self) -> &ReconstructionPlan {
        GpuReconstructor::plan(self)
    }

    fn reconstruct(
        &self,
        transient: &Transient,
        progress: Option<Progress<'_>>,
    ) -> Result<Reconstruction> {
        GpuReconstructor::reconstruct(self, transient, progress)
    }
}
