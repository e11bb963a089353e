//! Host side of the Stockham FFT of `shaders/fft_stage.wgsl`: the radices of a length, the
//! twiddle tables (f64, rounded to f32) and the parameters of each stage.

use bytemuck::{Pod, Zeroable};

use crate::passes::{
    UniformBlocks, entry, pipeline, storage_entry, uniform_entry, workgroup_grid, workgroups,
};

/// Radices the shader runs, in the order the stages use them (4 first: fewer passes).
pub(crate) const RADICES: [u32; 4] = [4, 2, 3, 5];

/// The stage radices of a length `n ≥ 1` (empty for 1), or `None` when `n` has a prime factor
/// other than 2, 3 and 5 (the CPU planner's `fast_len` sizes never do).
pub(crate) fn factorize(n: usize) -> Option<Vec<u32>> {
    let mut m = n;
    let mut out = Vec::new();
    for r in RADICES {
        while m.is_multiple_of(r as usize) {
            out.push(r);
            m /= r as usize;
        }
    }
    (m == 1).then_some(out)
}

/// The radices `(x, y)` of a padded grid `(py, px)`, or [`GpuError::Unsupported`] when a
/// length has a prime factor other than 2, 3 and 5.
pub(crate) fn radices_2d((py, px): (usize, usize)) -> crate::error::Result<(Vec<u32>, Vec<u32>)> {
    match (factorize(px), factorize(py)) {
        (Some(x), Some(y)) => Ok((x, y)),
        _ => Err(crate::error::GpuError::Unsupported {
            what: "padded lengths with prime factors other than 2, 3 and 5",
            hint: "use the CPU backend",
        }),
    }
}

/// `exp(−2πi t/n)` for `t < n`, evaluated in f64 and rounded to f32 (re, im).
pub(crate) fn twiddle_table(n: usize) -> Vec<[f32; 2]> {
    (0..n)
        .map(|t| {
            // The angle reduced to (−π, π] before the trig, so that large t lose nothing.
            let t = t as f64;
            let n = n as f64;
            let frac = if 2.0 * t > n { t - n } else { t } / n;
            let (s, c) = (-std::f64::consts::TAU * frac).sin_cos();
            [c as f32, s as f32]
        })
        .collect()
}

/// The uniform block of one FFT stage (the shader's `Stage`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub(crate) struct StageParams {
    pub n: u32,
    pub radix: u32,
    pub ns: u32,
    pub lines: u32,
    pub line_stride: u32,
    pub elem_stride: u32,
    pub twiddle_offset: u32,
    pub inverse: u32,
    pub group_lines: u32,
    pub group_stride: u32,
    pub pad: [u32; 2],
}

/// Where the lines of one batched transform lie in a buffer: line `l` starts at
/// `(l / group_lines)·group_stride + (l mod group_lines)·line_stride` (groups: the planes of a
/// stack; one group for a single plane).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lines {
    pub n: usize,
    pub count: usize,
    pub line_stride: usize,
    pub elem_stride: usize,
    pub twiddle_offset: usize,
    pub group_lines: usize,
    pub group_stride: usize,
}

impl Lines {
    /// The rows (length `px`) of `planes` stacked `py × px` planes, twiddles at `twiddle_offset`.
    pub(crate) fn rows(py: usize, px: usize, planes: usize, twiddle_offset: usize) -> Self {
        // Consecutive rows of consecutive planes: one group.
        Self {
            n: px,
            count: planes * py,
            line_stride: px,
            elem_stride: 1,
            twiddle_offset,
            group_lines: (planes * py).max(1),
            group_stride: 0,
        }
    }

    /// The columns (length `py`) of `planes` stacked `py × px` planes.
    pub(crate) fn columns(py: usize, px: usize, planes: usize, twiddle_offset: usize) -> Self {
        Self {
            n: py,
            count: planes * px,
            line_stride: 1,
            elem_stride: px,
            twiddle_offset,
            group_lines: px.max(1),
            group_stride: py * px,
        }
    }
}

/// The stages of the transform of `lines` (each of length `lines.n`, radices `radices`).
pub(crate) fn stages(lines: Lines, radices: &[u32], inverse: bool) -> Vec<StageParams> {
    let mut ns = 1u32;
    radices
        .iter()
        .map(|&radix| {
            let s = StageParams {
                n: lines.n as u32,
                radix,
                ns,
                lines: lines.count as u32,
                line_stride: lines.line_stride as u32,
                elem_stride: lines.elem_stride as u32,
                twiddle_offset: lines.twiddle_offset as u32,
                inverse: u32::from(inverse),
                group_lines: lines.group_lines as u32,
                group_stride: lines.group_stride as u32,
                pad: [0; 2],
            };
            ns *= radix;
            s
        })
        .collect()
}

/// Longest line `shaders/fft_line.wgsl` transforms in workgroup memory (its `MAX_N`: 2048
/// complex f32 = 16 KiB, the WebGPU default workgroup storage).
pub(crate) const MAX_LINE: usize = 2048;

/// Most stages `shaders/fft_line.wgsl` takes (its `radices: array<vec4<u32>, 3>`).
const MAX_LINE_STAGES: usize = 12;

/// The uniform block of `shaders/fft_line.wgsl` (its `Line`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub(crate) struct LineParams {
    pub n: u32,
    pub lines: u32,
    pub line_stride: u32,
    pub elem_stride: u32,
    pub group_lines: u32,
    pub group_stride: u32,
    pub twiddle_offset: u32,
    pub inverse: u32,
    pub stages: u32,
    pub pad: [u32; 3],
    pub radices: [u32; MAX_LINE_STAGES],
}

/// One dispatch of a transform: a global-memory stage (out of place: the data moves to the other
/// work buffer) or a whole line per workgroup in workgroup memory (in place).
#[derive(Debug, Clone, Copy)]
pub(crate) enum FftPass {
    Stage(StageParams),
    Line(LineParams),
}

impl FftPass {
    /// The uniform block's bytes.
    pub(crate) fn bytes(&self) -> &[u8] {
        match self {
            Self::Stage(s) => bytemuck::bytes_of(s),
            Self::Line(l) => bytemuck::bytes_of(l),
        }
    }
}

/// The passes of the transform of `lines` (radices `radices`): one workgroup-memory pass when a
/// line fits (`max_line`, at most [`MAX_LINE`]), else one global-memory pass per stage; none
/// for length 1.
pub(crate) fn passes(
    lines: Lines,
    radices: &[u32],
    inverse: bool,
    max_line: usize,
) -> Vec<FftPass> {
    if radices.is_empty() {
        return Vec::new();
    }
    if lines.n <= max_line.min(MAX_LINE) && radices.len() <= MAX_LINE_STAGES {
        let mut r = [0u32; MAX_LINE_STAGES];
        r[..radices.len()].copy_from_slice(radices);
        return vec![FftPass::Line(LineParams {
            n: lines.n as u32,
            lines: lines.count as u32,
            line_stride: lines.line_stride as u32,
            elem_stride: lines.elem_stride as u32,
            group_lines: lines.group_lines as u32,
            group_stride: lines.group_stride as u32,
            twiddle_offset: lines.twiddle_offset as u32,
            inverse: u32::from(inverse),
            stages: radices.len() as u32,
            pad: [0; 3],
            radices: r,
        })];
    }
    stages(lines, radices, inverse)
        .into_iter()
        .map(FftPass::Stage)
        .collect()
}

/// The passes of a 2D transform of `planes` stacked `py × px` planes (radices `rx`, `ry`;
/// twiddles of `px` then of `py` in one table): rows then columns forward, columns then rows
/// inverse; lines up to `max_line` in workgroup memory.
pub(crate) fn passes_2d(
    (py, px): (usize, usize),
    (rx, ry): (&[u32], &[u32]),
    planes: usize,
    inverse: bool,
    max_line: usize,
) -> Vec<FftPass> {
    let rows = passes(Lines::rows(py, px, planes, 0), rx, inverse, max_line);
    let cols = passes(Lines::columns(py, px, planes, px), ry, inverse, max_line);
    if inverse {
        cols.into_iter().chain(rows).collect()
    } else {
        rows.into_iter().chain(cols).collect()
    }
}

/// The compute pipelines of the two FFT shaders and their bind group layouts.
pub(crate) struct FftPipelines {
    stage_layout: wgpu::BindGroupLayout,
    line_layout: wgpu::BindGroupLayout,
    pub(crate) stage: wgpu::ComputePipeline,
    pub(crate) line: wgpu::ComputePipeline,
}

impl FftPipelines {
    pub(crate) fn new(dev: &wgpu::Device) -> Self {
        let layout = |entries: &[wgpu::BindGroupLayoutEntry]| {
            dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("fft"),
                entries,
            })
        };
        let stage_layout = layout(&[
            storage_entry(0, true),
            storage_entry(1, false),
            storage_entry(2, true),
            uniform_entry(3),
        ]);
        let line_layout = layout(&[
            storage_entry(0, false),
            storage_entry(1, true),
            uniform_entry(2),
        ]);
        let module = |label: &str, src: &str| {
            dev.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            })
        };
        let stage_module = module("fft_stage.wgsl", crate::shaders::FFT_STAGE);
        let line_module = module("fft_line.wgsl", crate::shaders::FFT_LINE);
        Self {
            stage: pipeline(dev, &stage_layout, &stage_module, "main"),
            line: pipeline(dev, &line_layout, &line_module, "main"),
            stage_layout,
            line_layout,
        }
    }
}

/// One recorded FFT dispatch: which pipeline, its bind group (an index into the caller's list)
/// and its workgroups.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FftDispatch {
    pub line: bool,
    pub bind_group: usize,
    pub groups: (u32, u32),
}

/// Bind groups and dispatches of `passes` on the ping-pong buffers `work`, starting in
/// `work[start]`, with the uniform blocks `first_block..` of `u`; the bind groups are appended
/// to `bind_groups`. Returns the dispatches and the index of the buffer that holds the result.
#[allow(clippy::too_many_arguments)]
pub(crate) fn record_passes(
    dev: &wgpu::Device,
    p: &FftPipelines,
    work: &[wgpu::Buffer; 2],
    twiddles: &wgpu::Buffer,
    u: &UniformBlocks,
    first_block: usize,
    passes: &[FftPass],
    start: usize,
    max_dim: u32,
    bind_groups: &mut Vec<wgpu::BindGroup>,
) -> (Vec<FftDispatch>, usize) {
    let mut current = start;
    let mut out = Vec::with_capacity(passes.len());
    for (k, pass) in passes.iter().enumerate() {
        let block = u.at(first_block + k);
        let (line, bg, groups) = match pass {
            FftPass::Stage(s) => {
                let bg = dev.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("fft stage"),
                    layout: &p.stage_layout,
                    entries: &[
                        entry(0, work[current].as_entire_binding()),
                        entry(1, work[1 - current].as_entire_binding()),
                        entry(2, twiddles.as_entire_binding()),
                        entry(3, block),
                    ],
                });
                current = 1 - current;
                let threads = s.lines as usize * (s.n / s.radix) as usize;
                (false, bg, workgroups(threads, max_dim))
            }
            FftPass::Line(l) => {
                let bg = dev.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("fft line"),
                    layout: &p.line_layout,
                    entries: &[
                        entry(0, work[current].as_entire_binding()),
                        entry(1, twiddles.as_entire_binding()),
                        entry(2, block),
                    ],
                });
                (true, bg, workgroup_grid(l.lines as usize, max_dim))
            }
        };
        bind_groups.push(bg);
        out.push(FftDispatch {
            line,
            bind_group: bind_groups.len() - 1,
            groups,
        });
    }
    (out, current)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factorisations() {
        assert_eq!(factorize(1), Some(vec![]));
        assert_eq!(factorize(2), Some(vec![2]));
        assert_eq!(factorize(8), Some(vec![4, 2]));
        assert_eq!(factorize(60), Some(vec![4, 3, 5]));
        assert_eq!(factorize(2048), Some(vec![4, 4, 4, 4, 4, 2]));
        assert_eq!(factorize(7), None);
        assert_eq!(factorize(2 * 3 * 5 * 7), None);
        for n in 1..2000usize {
            if let Some(r) = factorize(n) {
                assert_eq!(r.iter().map(|&r| r as usize).product::<usize>(), n);
            }
        }
    }

    /// The shader's algorithm run on the host in f64 (same indexing, same twiddle indices)
    /// against a naive DFT: checks the stage parameters and the index arithmetic the shader
    /// uses, for every radix mix up to 300.
    #[test]
    fn stockham_indexing_matches_a_naive_dft() {
        use num_complex::Complex64;
        for n in 1..=300usize {
            let Some(radices) = factorize(n) else {
                continue;
            };
            let table: Vec<Complex64> = (0..n)
                .map(|t| Complex64::from_polar(1.0, -std::f64::consts::TAU * t as f64 / n as f64))
                .collect();
            let x: Vec<Complex64> = (0..n)
                .map(|i| Complex64::new((i as f64 * 0.37).sin(), (i as f64 * 1.3).cos()))
                .collect();
            let lines = Lines::rows(1, n, 1, 0);
            let mut src = x.clone();
            for s in stages(lines, &radices, false) {
                let (r, ns) = (s.radix as usize, s.ns as usize);
                let per = n / r;
                let step = n / (ns * r);
                let mut dst = vec![Complex64::new(0.0, 0.0); n];
                for j in 0..per {
                    let k = j % ns;
                    let v: Vec<Complex64> = (0..r)
                        .map(|q| src[j + q * per] * table[k * q * step])
                        .collect();
                    let out0 = (j / ns) * ns * r + k;
                    for p in 0..r {
                        let o: Complex64 = (0..r).map(|q| v[q] * table[((p * q) % r) * per]).sum();
                        dst[out0 + p * ns] = o;
                    }
                }
                src = dst;
            }
            for (f, got) in src.iter().enumerate() {
                let want: Complex64 = x
                    .iter()
                    .enumerate()
                    .map(|(i, v)| v * table[(i * f) % n])
                    .sum();
                assert!((got - want).norm() <= 1e-12 * n as f64, "n {n} bin {f}");
            }
        }
    }

    #[test]
    fn twiddles_are_accurate_f32() {
        for n in [3usize, 1000, 4096] {
            for (t, w) in twiddle_table(n).iter().enumerate() {
                let a = -std::f64::consts::TAU * t as f64 / n as f64;
                assert!((f64::from(w[0]) - a.cos()).abs() <= 6e-8);
                assert!((f64::from(w[1]) - a.sin()).abs() <= 6e-8);
            }
        }
    }
}
