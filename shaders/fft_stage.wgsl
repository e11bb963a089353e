// One stage of a mixed-radix Stockham FFT (Govindaraju et al. 2008, "High performance discrete
// Fourier transforms on graphics processors"), out of place, over a batch of lines.
//
// A line of `n` complex f32 values (vec2: re, im) starts at
// `(line / group_lines) * group_stride + (line % group_lines) * line_stride` and its element i is
// at `+ i * elem_stride`, so the same shader transforms rows (elem_stride 1) and columns
// (elem_stride = row length), of one plane or of a stack of planes (group_stride = plane size). The stage with radix R follows stages whose radices multiply to
// `ns`; thread j < n / R of a line reads the R values j + q n/R, applies the twiddles
// w^(k q) with k = j mod ns and w = exp(-2 pi i / (ns R)), takes their R-point DFT and writes
// them to (j / ns) ns R + k + q ns. After the last stage the line is in natural order.
//
// Twiddles are never evaluated here: `twiddles` holds exp(-2 pi i t / n), t < n, computed in f64
// on the host and rounded to f32 (WGSL f32 sin/cos are accurate only on [-pi, pi]); the inverse
// transform conjugates them. The inverse is not normalised.

struct Stage {
    n: u32,
    radix: u32,
    ns: u32,
    lines: u32,
    line_stride: u32,
    elem_stride: u32,
    twiddle_offset: u32,
    inverse: u32,
    group_lines: u32,
    group_stride: u32,
    pad0: u32,
    pad1: u32,
};

@group(0) @binding(0) var<storage, read> src: array<vec2<f32>>;
@group(0) @binding(1) var<storage, read_write> dst: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> twiddles: array<vec2<f32>>;
@group(0) @binding(3) var<uniform> stage: Stage;

const WORKGROUP: u32 = 64u;
const MAX_RADIX: u32 = 8u;

fn cmul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

// exp(-+2 pi i t / n), t < n.
fn twiddle(t: u32) -> vec2<f32> {
    let w = twiddles[stage.twiddle_offset + t];
    if (stage.inverse == 1u) {
        return vec2<f32>(w.x, -w.y);
    }
    return w;
}

// Multiplication by -i (forward) or +i (inverse).
fn rot(a: vec2<f32>) -> vec2<f32> {
    if (stage.inverse == 1u) {
        return vec2<f32>(-a.y, a.x);
    }
    return vec2<f32>(a.y, -a.x);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let n = stage.n;
    let r = stage.radix;
    let ns = stage.ns;
    let per_line = n / r;
    let id = gid.x + gid.y * groups.x * WORKGROUP;
    if (id >= per_line * stage.lines) {
        return;
    }
    let line = id / per_line;
    let j = id % per_line;
    let base = (line / stage.group_lines) * stage.group_stride
        + (line % stage.group_lines) * stage.line_stride;
    let es = stage.elem_stride;
    let k = j % ns;
    // w^(k q) = exp(-2 pi i k q / (ns R)) = twiddles[k q n / (ns R)].
    let step = n / (ns * r);
    var v: array<vec2<f32>, MAX_RADIX>;
    for (var q = 0u; q < r; q++) {
        let x = src[base + (j + q * per_line) * es];
        v[q] = select(cmul(x, twiddle(k * q * step)), x, q == 0u);
    }
    var o: array<vec2<f32>, MAX_RADIX>;
    if (r == 2u) {
        o[0] = v[0] + v[1];
        o[1] = v[0] - v[1];
    } else if (r == 4u) {
        let a = v[0] + v[2];
        let b = v[0] - v[2];
        let c = v[1] + v[3];
        let d = rot(v[1] - v[3]);
        o[0] = a + c;
        o[1] = b + d;
        o[2] = a - c;
        o[3] = b - d;
    } else {
        // A direct R-point DFT (R = 3, 5): exp(-2 pi i p q / R) = twiddles[(p q mod R) n / R].
        let m = n / r;
        for (var p = 0u; p < r; p++) {
            var acc = v[0];
            for (var q = 1u; q < r; q++) {
                acc += cmul(v[q], twiddle(((p * q) % r) * m));
            }
            o[p] = acc;
        }
    }
    let out0 = (j / ns) * ns * r + k;
    for (var q = 0u; q < r; q++) {
        dst[base + (out0 + q * ns) * es] = o[q];
    }
}
