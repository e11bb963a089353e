// A whole mixed-radix Stockham FFT of one line per workgroup, through workgroup memory, in place:
// the line (n <= 2048 complex f32 = 16 KiB, the WebGPU default workgroup storage) is loaded once,
// every radix stage runs in workgroup memory (the same stages, indexing and twiddles as
// fft_stage.wgsl), and the result is stored once over the input. Used where a line fits; longer
// lines take one global-memory pass per stage (fft_stage.wgsl).
//
// Line l starts at (l / group_lines) * group_stride + (l % group_lines) * line_stride and its
// element i is at + i * elem_stride (rows, columns, stacks of planes). Stage s has radix
// radices[s / 4][s % 4]; twiddles[twiddle_offset + t] = exp(-2 pi i t / n) (f64 on the host,
// rounded to f32), conjugated for the inverse. The inverse is not normalised.

struct Line {
    n: u32,
    lines: u32,
    line_stride: u32,
    elem_stride: u32,
    group_lines: u32,
    group_stride: u32,
    twiddle_offset: u32,
    inverse: u32,
    stages: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
    radices: array<vec4<u32>, 3>,
};

@group(0) @binding(0) var<storage, read_write> data: array<vec2<f32>>;
@group(0) @binding(1) var<storage, read> twiddles: array<vec2<f32>>;
@group(0) @binding(2) var<uniform> line: Line;

const WORKGROUP: u32 = 256u;
const MAX_N: u32 = 2048u;
const MAX_RADIX: u32 = 5u;
// Outputs one thread holds between a stage's reads and its writes: at most
// ceil((MAX_N / R) / WORKGROUP) butterflies of R values, R in {2, 3, 4, 5}: 4 x 2, 2 x 4, 3 x 3, 2 x 5.
const HELD: u32 = 10u;

var<workgroup> buf: array<vec2<f32>, MAX_N>;

fn cmul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

fn twiddle(t: u32) -> vec2<f32> {
    let w = twiddles[line.twiddle_offset + t];
    if (line.inverse == 1u) {
        return vec2<f32>(w.x, -w.y);
    }
    return w;
}

fn rot(a: vec2<f32>) -> vec2<f32> {
    if (line.inverse == 1u) {
        return vec2<f32>(-a.y, a.x);
    }
    return vec2<f32>(a.y, -a.x);
}

@compute @workgroup_size(256)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,
        @builtin(local_invocation_index) tid: u32) {
    // Uniform per workgroup: every thread of a workgroup takes the same branches below, so the
    // barriers are reached by all of them.
    let l = wid.x + wid.y * groups.x;
    if (l >= line.lines) {
        return;
    }
    let n = line.n;
    let base = (l / line.group_lines) * line.group_stride + (l % line.group_lines) * line.line_stride;
    let es = line.elem_stride;
    for (var i = tid; i < n; i += WORKGROUP) {
        buf[i] = data[base + i * es];
    }
    workgroupBarrier();
    var ns = 1u;
    for (var s = 0u; s < line.stages; s++) {
        let r = line.radices[s / 4u][s % 4u];
        let per_line = n / r;
        let step = n / (ns * r);
        var held: array<vec2<f32>, HELD>;
        var h = 0u;
        for (var j = tid; j < per_line; j += WORKGROUP) {
            let k = j % ns;
            var v: array<vec2<f32>, MAX_RADIX>;
            for (var q = 0u; q < r; q++) {
                let x = buf[j + q * per_line];
                v[q] = select(cmul(x, twiddle(k * q * step)), x, q == 0u);
            }
            if (r == 2u) {
                held[h] = v[0] + v[1];
                held[h + 1u] = v[0] - v[1];
            } else if (r == 4u) {
                let a = v[0] + v[2];
                let b = v[0] - v[2];
                let c = v[1] + v[3];
                let d = rot(v[1] - v[3]);
                held[h] = a + c;
                held[h + 1u] = b + d;
                held[h + 2u] = a - c;
                held[h + 3u] = b - d;
            } else {
                for (var p = 0u; p < r; p++) {
                    var acc = v[0];
                    for (var q = 1u; q < r; q++) {
                        acc += cmul(v[q], twiddle(((p * q) % r) * per_line));
                    }
                    held[h + p] = acc;
                }
            }
            h += r;
        }
        workgroupBarrier();
        h = 0u;
        for (var j = tid; j < per_line; j += WORKGROUP) {
            let k = j % ns;
            let out0 = (j / ns) * ns * r + k;
            for (var q = 0u; q < r; q++) {
                buf[out0 + q * ns] = held[h + q];
            }
            h += r;
        }
        workgroupBarrier();
        ns *= r;
    }
    for (var i = tid; i < n; i += WORKGROUP) {
        data[base + i * es] = buf[i];
    }
}
