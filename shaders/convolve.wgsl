// The pieces of the padded FFT convolution around the FFTs (crates/nlos-gpu/src/propagator.rs),
// on complex f32 values (vec2: re, im), row-major arrays:
//   pad:      work (py x px) = the input (niy x nix) in its top-left corner, zero elsewhere;
//   multiply: work *= spectrum (the kernel spectrum the CPU plan builds, f64 rounded to f32,
//             already scaled by 1 / (py px));
//   crop:     output (noy x nox) = work[(sy + r) mod py, (sx + c) mod px].
// Each entry point is one thread per element of what it writes.

struct Conv {
    niy: u32,
    nix: u32,
    py: u32,
    px: u32,
    noy: u32,
    nox: u32,
    sy: u32,
    sx: u32,
};

@group(0) @binding(0) var<storage, read> input: array<vec2<f32>>;
@group(0) @binding(1) var<storage, read_write> work: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> spectrum: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read_write> output: array<vec2<f32>>;
@group(0) @binding(4) var<uniform> conv: Conv;

const WORKGROUP: u32 = 64u;

fn index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * WORKGROUP;
}

fn cmul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

@compute @workgroup_size(64)
fn pad(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = index(gid, groups);
    if (id >= conv.py * conv.px) {
        return;
    }
    let iy = id / conv.px;
    let jx = id % conv.px;
    var v = vec2<f32>(0.0, 0.0);
    if (iy < conv.niy && jx < conv.nix) {
        v = input[iy * conv.nix + jx];
    }
    work[id] = v;
}

@compute @workgroup_size(64)
fn multiply(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = index(gid, groups);
    if (id >= conv.py * conv.px) {
        return;
    }
    work[id] = cmul(work[id], spectrum[id]);
}

@compute @workgroup_size(64)
fn crop(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = index(gid, groups);
    if (id >= conv.noy * conv.nox) {
        return;
    }
    let r = id / conv.nox;
    let c = id % conv.nox;
    output[id] = work[((conv.sy + r) % conv.py) * conv.px + (conv.sx + c) % conv.px];
}
