// The fast confocal phasor-field reconstruction around the FFTs (crates/nlos-gpu/src/reconstruct.rs),
// on complex f32 values (vec2: re, im). The tables are nlos-core's (ReconstructionPlan::spectral_tables,
// phasor_weights), evaluated in f64 on the host and rounded once; nothing here evaluates a large phase.
//   phasor:     phasor[q, p] = sum_n capture[p, n] w[q, n] for the wall points p of one chunk of the
//               capture (a direct temporal sum at the kept bins), every kept frequency q;
//   place:      planes[ql, iy, ix] = phasor[q0 + ql, iy, ix] for the frequencies q0 .. q0 + nf of one
//               group, in the top-left of zeroed padded planes (npy x npx);
//   seed:       seeds = spectra (the planes' 2D FFTs) * transfer, for one group;
//   accumulate: acc[slot, i] (+)= sum_q [d < count] seeds[q, i] exp(j 2 pi phi_q,i(d)) over one group's
//               frequencies (the first group writes, the others add), d = d0 + slot, with
//               phi = (phase0 + d phase_step mod 2^32) 2^-32 + d step_residual turns: the integer part
//               wraps exactly in u32 and is read as a signed fraction in [-1/2, 1/2), so the f32
//               sin/cos only ever see angles in [-pi, pi] (plus d * 2^-33 turns at most);
//   crop:       out[slot, r, c] = acc_transformed[slot, r, c] / (npy npx), the output window at the top left.
// Each entry point is one thread per element of what it writes.

struct Recon {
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
    pad0: u32,
    pad1: u32,
    pad2: u32,
};

// One group of kept frequencies: its count, its first frequency, and whether its depth sums add to
// those of the groups before it.
struct Group {
    nf: u32,
    q0: u32,
    add: u32,
    pad: u32,
};

@group(0) @binding(0) var<uniform> rp: Recon;
@group(0) @binding(1) var<storage, read> capture: array<f32>;
@group(0) @binding(2) var<storage, read> weights: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read_write> planes: array<vec2<f32>>;
@group(0) @binding(4) var<storage, read> spectra: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read> transfer: array<vec2<f32>>;
@group(0) @binding(6) var<storage, read_write> seeds: array<vec2<f32>>;
@group(0) @binding(7) var<storage, read> seeds_in: array<vec2<f32>>;
@group(0) @binding(8) var<storage, read> count: array<u32>;
@group(0) @binding(9) var<storage, read> phase0: array<u32>;
@group(0) @binding(10) var<storage, read> phase_step: array<u32>;
@group(0) @binding(11) var<storage, read> step_residual: array<f32>;
@group(0) @binding(12) var<storage, read_write> acc: array<vec2<f32>>;
@group(0) @binding(13) var<storage, read> transformed: array<vec2<f32>>;
@group(0) @binding(14) var<storage, read_write> out: array<vec2<f32>>;
@group(0) @binding(15) var<uniform> grp: Group;
@group(0) @binding(16) var<storage, read> phasor_in: array<vec2<f32>>;

const WORKGROUP: u32 = 64u;
const TAU: f32 = 6.283185307179586;
const TWO_POW_M32: f32 = 2.3283064365386963e-10;

fn index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * WORKGROUP;
}

fn cmul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

@compute @workgroup_size(64)
fn phasor(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = index(gid, groups);
    if (id >= rp.points * rp.nf) {
        return;
    }
    let q = id / rp.points;
    let p = id % rp.points;
    let g = rp.point0 + p;
    var s = vec2<f32>(0.0, 0.0);
    let src = p * rp.nt;
    let wq = q * rp.nt;
    for (var n = 0u; n < rp.nt; n++) {
        s += capture[src + n] * weights[wq + n];
    }
    planes[q * rp.nx * rp.ny + g] = s;
}

@compute @workgroup_size(64)
fn place(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = index(gid, groups);
    if (id >= grp.nf * rp.np) {
        return;
    }
    let ql = id / rp.np;
    let i = id % rp.np;
    let iy = i / rp.npx;
    let ix = i % rp.npx;
    var v = vec2<f32>(0.0, 0.0);
    if (iy < rp.ny && ix < rp.nx) {
        v = phasor_in[(grp.q0 + ql) * rp.nx * rp.ny + iy * rp.nx + ix];
    }
    planes[id] = v;
}

@compute @workgroup_size(64)
fn seed(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = index(gid, groups);
    if (id >= grp.nf * rp.np) {
        return;
    }
    seeds[id] = cmul(spectra[id], transfer[id]);
}

@compute @workgroup_size(64)
fn accumulate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = index(gid, groups);
    if (id >= rp.slots * rp.np) {
        return;
    }
    let slot = id / rp.np;
    let i = id % rp.np;
    let d = rp.d0 + slot;
    var s = vec2<f32>(0.0, 0.0);
    if (grp.add == 1u) {
        s = acc[id];
    }
    for (var q = 0u; q < grp.nf; q++) {
        let e = q * rp.np + i;
        if (d < count[e]) {
            let u = phase0[e] + d * phase_step[e];
            let turns = f32(bitcast<i32>(u)) * TWO_POW_M32 + f32(d) * step_residual[e];
            let a = TAU * turns;
            s += cmul(seeds_in[e], vec2<f32>(cos(a), sin(a)));
        }
    }
    acc[id] = s;
}

@compute @workgroup_size(64)
fn crop(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let id = index(gid, groups);
    let plane = rp.nyo * rp.nxo;
    if (id >= rp.slots * plane) {
        return;
    }
    let slot = id / plane;
    let r = (id % plane) / rp.nxo;
    let c = id % rp.nxo;
    out[id] = transformed[slot * rp.np + r * rp.npx + c] * rp.scale;
}
