//! Host side of the Stockham FFT of `shaders/fft_stage.wgsl`: the radices of a length, the
//! twiddle tables (f64, rounded to f32) and the parameters of each stage.

use bytemuck::{Pod, Zeroable};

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

/// The stages of a 2D transform of `planes` stacked `py × px` planes (radices `rx`, `ry`;
/// twiddles of `px` then of `py` in one table): rows then columns forward, columns then rows
/// inverse.
pub(crate) fn stages_2d(
    (py, px): (usize, usize),
    (rx, ry): (&[u32], &[u32]),
    planes: usize,
    inverse: bool,
) -> Vec<StageParams> {
    let rows = stages(Lines::rows(py, px, planes, 0), rx, inverse);
    let cols = stages(Lines::columns(py, px, planes, px), ry, inverse);
    if inverse {
        cols.into_iter().chain(rows).collect()
    } else {
        rows.into_iter().chain(cols).collect()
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
