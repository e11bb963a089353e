//! Time-resolved captures g(s, t): geometry, validation, binning, and an analytic simulator
//! (docs/equations.md §5.1).
//!
//! A [`Transient`] holds photon counts `g(s, t)` of shape `(ny, nx, nt)`: element `[i, j, b]` is
//! the count at wall point `(x_j, y_i, 0)` (the wall is the plane z = 0, the hidden scene at
//! z > 0) in time bin `b`. Time is stored as optical path length in metres: bin `b` is centred on
//! `t0_m + b·bin_m`, with the wall-to-device flight times already removed. Seconds convert with
//! [`C_M_PER_S`].

use ndarray::{Array3, ArrayView3, Axis};

use crate::error::{NlosError, Result, finite, positive_finite};
use crate::math::rng::SplitMix64;
use crate::propagation::grid::{Grid1, Grid2};

/// Speed of light in vacuum (m/s).
pub const C_M_PER_S: f64 = 299_792_458.0;

/// How the capture was illuminated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Acquisition {
    /// Laser spot and sensor point coincide at every wall point: path `2|X − s|`.
    Confocal,
    /// One fixed laser spot `laser = [x, y, z]` (m, normally on the wall, z = 0) and the sensor
    /// scanning the wall points: path `|X − l| + |X − s|`.
    NonConfocal {
        /// Laser spot position (m).
        laser: [f64; 3],
    },
}

impl Acquisition {
    /// A short name (`confocal`, `non-confocal`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Confocal => "confocal",
            Self::NonConfocal { .. } => "non-confocal",
        }
    }
}

/// A time-resolved capture `g(s, t)` on a wall grid (see the module docs for the layout).
///
/// Invariants (checked by every constructor): `data` has shape `(ny, nx, nt)` matching `grid`,
/// `nt >= 1`, every count is finite (any sign: background-subtracted data may be negative),
/// `bin_m` is finite and > 0, `t0_m` finite, a non-confocal laser position finite.
#[derive(Debug, Clone, PartialEq)]
pub struct Transient {
    data: Array3<f32>,
    grid: Grid2,
    t0_m: f64,
    bin_m: f64,
    acquisition: Acquisition,
}

impl Transient {
    /// A capture from counts `data` of shape `(ny, nx, nt)` on the wall `grid`, the first bin's
    /// optical path `t0_m` (m) and the bin width `bin_m` (m of optical path, > 0).
    pub fn new(
        data: Array3<f32>,
        grid: Grid2,
        t0_m: f64,
        bin_m: f64,
        acquisition: Acquisition,
    ) -> Result<Self> {
        let t0_m = finite("time origin t0 (m of optical path)", t0_m)?;
        let bin_m = positive_finite("time bin width (m of optical path)", bin_m)?;
        let (ny, nx) = grid.shape();
        let sh = data.shape();
        if sh[0] != ny || sh[1] != nx {
            return Err(NlosError::ShapeMismatch {
                what: "transient data (ny, nx, nt) vs wall grid (ny, nx)",
                expected: vec![ny, nx, sh[2]],
                got: sh.to_vec(),
            });
        }
        if sh[2] == 0 {
            return Err(NlosError::Empty {
                what: "transient time axis",
            });
        }
        if let Acquisition::NonConfocal { laser } = acquisition {
            for v in laser {
                finite("laser position (m)", v)?;
            }
        }
        check_finite3("transient data", data.view())?;
        Ok(Self {
            data,
            grid,
            t0_m,
            bin_m,
            acquisition,
        })
    }

    /// Like [`Transient::new`] with the time axis in seconds (`t0_s`, `bin_s`), converted to
    /// optical path with `c =` [`C_M_PER_S`].
    pub fn from_seconds(
        data: Array3<f32>,
        grid: Grid2,
        t0_s: f64,
        bin_s: f64,
        acquisition: Acquisition,
    ) -> Result<Self> {
        let t0_s = finite("time origin t0 (s)", t0_s)?;
        let bin_s = positive_finite("time bin width (s)", bin_s)?;
        Self::new(data, grid, t0_s * C_M_PER_S, bin_s * C_M_PER_S, acquisition)
    }

    /// The counts, shape `(ny, nx, nt)`.
    pub fn data(&self) -> ArrayView3<'_, f32> {
        self.data.view()
    }

    /// Takes the counts out.
    pub fn into_data(self) -> Array3<f32> {
        self.data
    }

    /// The wall sampling grid (plane z = 0).
    pub fn grid(&self) -> &Grid2 {
        &self.grid
    }

    /// Optical path of the first bin's centre (m).
    pub fn t0_m(&self) -> f64 {
        self.t0_m
    }

    /// Bin width in optical path (m).
    pub fn bin_m(&self) -> f64 {
        self.bin_m
    }

    /// Time of the first bin (s).
    pub fn t0_s(&self) -> f64 {
        self.t0_m / C_M_PER_S
    }

    /// Bin width (s).
    pub fn bin_s(&self) -> f64 {
        self.bin_m / C_M_PER_S
    }

    /// Number of time bins.
    pub fn nt(&self) -> usize {
        self.data.shape()[2]
    }

    /// Optical path of bin `b`'s centre (m).
    pub fn path_m(&self, b: usize) -> f64 {
        self.t0_m + b as f64 * self.bin_m
    }

    /// The acquisition geometry.
    pub fn acquisition(&self) -> Acquisition {
        self.acquisition
    }

    /// The wall grid, time axis and acquisition (what a plan needs).
    pub fn shape(&self) -> CaptureShape {
        CaptureShape {
            grid: self.grid,
            nt: self.nt(),
            t0_m: self.t0_m,
            bin_m: self.bin_m,
            acquisition: self.acquisition,
        }
    }

    /// Bytes held by the counts.
    pub fn memory_bytes(&self) -> u64 {
        (self.data.len() * std::mem::size_of::<f32>()) as u64
    }

    /// Total counts (summed in f64).
    pub fn total(&self) -> f64 {
        self.data.iter().map(|&v| f64::from(v)).sum()
    }

    /// Sums groups of `factor` consecutive time bins (`factor >= 1`). The new bin width is
    /// `factor·bin_m` and its first centre the mean of the first group's centres. A remainder of
    /// `nt mod factor` trailing bins that do not fill a group is dropped (reported counts of the
    /// returned capture are therefore the sum over the kept bins only).
    pub fn bin_time(&self, factor: usize) -> Result<Self> {
        let nt = self.nt();
        if factor == 0 || factor > nt {
            return Err(NlosError::InvalidParameter {
                name: "temporal binning factor",
                value: format!("{factor}"),
                range: ">= 1 and <= number of time bins",
            });
        }
        let nt2 = nt / factor;
        let (ny, nx) = self.grid.shape();
        let mut out = Array3::<f32>::zeros((ny, nx, nt2));
        for ((i, j, b), o) in out.indexed_iter_mut() {
            let mut s = 0.0f64;
            for k in 0..factor {
                s += f64::from(self.data[[i, j, b * factor + k]]);
            }
            *o = s as f32;
        }
        let t0 = self.t0_m + 0.5 * (factor as f64 - 1.0) * self.bin_m;
        Self::new(
            out,
            self.grid,
            t0,
            self.bin_m * factor as f64,
            self.acquisition,
        )
    }

    /// Sums `factor × factor` blocks of wall points (`factor >= 1`). The new spacing is
    /// `factor·Δ`, each new point sits at the centre of its block. Trailing rows / columns that do
    /// not fill a block (`n mod factor`) are dropped, so the new grid's centre shifts by half the
    /// dropped extent.
    pub fn bin_space(&self, factor: usize) -> Result<Self> {
        let (ny, nx) = self.grid.shape();
        if factor == 0 || factor > ny || factor > nx {
            return Err(NlosError::InvalidParameter {
                name: "spatial binning factor",
                value: format!("{factor}"),
                range: ">= 1 and <= the smaller wall-grid dimension",
            });
        }
        let (ny2, nx2, nt) = (ny / factor, nx / factor, self.nt());
        let mut out = Array3::<f32>::zeros((ny2, nx2, nt));
        out.axis_iter_mut(Axis(0))
            .enumerate()
            .for_each(|(i2, mut plane)| {
                let mut acc = vec![0.0f64; nt];
                for j2 in 0..nx2 {
                    acc.iter_mut().for_each(|a| *a = 0.0);
                    for a in 0..factor {
                        for b in 0..factor {
                            let src =
                                self.data
                                    .slice(ndarray::s![i2 * factor + a, j2 * factor + b, ..]);
                            for (ac, &v) in acc.iter_mut().zip(src.iter()) {
                                *ac += f64::from(v);
                            }
                        }
                    }
                    for (o, &a) in plane.slice_mut(ndarray::s![j2, ..]).iter_mut().zip(&acc) {
                        *o = a as f32;
                    }
                }
            });
        let axis = |g: &Grid1, n2: usize| {
            let first = 0.5 * (g.coord(0) + g.coord(factor - 1));
            let last = 0.5 * (g.coord((n2 - 1) * factor) + g.coord(n2 * factor - 1));
            Grid1::new(n2, g.spacing() * factor as f64, 0.5 * (first + last))
        };
        let grid = Grid2::new(axis(&self.grid.x, nx2)?, axis(&self.grid.y, ny2)?);
        Self::new(out, grid, self.t0_m, self.bin_m, self.acquisition)
    }
}

/// Checks that every element of a 3D f32 array is finite.
pub fn check_finite3(what: &'static str, a: ArrayView3<'_, f32>) -> Result<()> {
    if a.as_slice_memory_order()
        .is_some_and(crate::math::finite::all_finite_f32)
    {
        return Ok(());
    }
    if let Some(((i, j, k), v)) = a.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(NlosError::NonFinite {
            what,
            value: format!("{v}"),
            index: vec![i, j, k],
        });
    }
    Ok(())
}

/// A point scatterer of the hidden scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scatterer {
    /// Position `[x, y, z]` (m), z > 0 in front of the wall.
    pub position: [f64; 3],
    /// Albedo × area (m², or any consistent unit: the simulator's counts scale with it).
    pub albedo: f64,
}

/// A planar albedo image parallel to the wall at depth `z_m`: every pixel of `grid` (whose
/// coordinates are x, y on that plane) is a scatterer of `albedo × pixel area`.
#[derive(Debug, Clone, PartialEq)]
pub struct AlbedoPlane {
    /// Albedo image, shape `(ny, nx)` of `grid`, finite and ≥ 0.
    pub albedo: ndarray::Array2<f64>,
    /// The pixel grid on the plane (m).
    pub grid: Grid2,
    /// Depth of the plane (m, > 0).
    pub z_m: f64,
}

/// A hidden scene: point scatterers and planar albedo images.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimScene {
    /// Point scatterers.
    pub points: Vec<Scatterer>,
    /// Planar albedo images.
    pub planes: Vec<AlbedoPlane>,
}

impl SimScene {
    /// All scatterers: the points plus one per non-zero pixel of every plane.
    pub fn scatterers(&self) -> Result<Vec<Scatterer>> {
        let mut out = Vec::with_capacity(self.points.len());
        for s in &self.points {
            for v in s.position {
                finite("scatterer position (m)", v)?;
            }
            if !(s.albedo.is_finite() && s.albedo >= 0.0) {
                return Err(NlosError::InvalidParameter {
                    name: "scatterer albedo",
                    value: format!("{}", s.albedo),
                    range: "finite and >= 0",
                });
            }
            out.push(*s);
        }
        for p in &self.planes {
            positive_finite("albedo plane depth (m)", p.z_m)?;
            let (ny, nx) = p.grid.shape();
            if p.albedo.dim() != (ny, nx) {
                return Err(NlosError::ShapeMismatch {
                    what: "albedo image vs its grid",
                    expected: vec![ny, nx],
                    got: p.albedo.shape().to_vec(),
                });
            }
            let area = p.grid.x.spacing() * p.grid.y.spacing();
            for ((i, j), &a) in p.albedo.indexed_iter() {
                if !(a.is_finite() && a >= 0.0) {
                    return Err(NlosError::NonFinite {
                        what: "albedo image (finite, >= 0)",
                        value: format!("{a}"),
                        index: vec![i, j],
                    });
                }
                if a > 0.0 {
                    out.push(Scatterer {
                        position: [p.grid.x.coord(j), p.grid.y.coord(i), p.z_m],
                        albedo: a * area,
                    });
                }
            }
        }
        if out.is_empty() {
            return Err(NlosError::Empty {
                what: "scene (no scatterer with albedo > 0)",
            });
        }
        Ok(out)
    }
}

/// Timing jitter of the detector, as a Gaussian standard deviation with explicit units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Jitter {
    /// No jitter.
    #[default]
    None,
    /// Standard deviation in metres of optical path.
    PathM(f64),
    /// Standard deviation in seconds (converted with [`C_M_PER_S`]).
    Seconds(f64),
}

impl Jitter {
    /// Standard deviation in metres of optical path (0 for none).
    pub fn sigma_m(&self) -> Result<f64> {
        let check = |name, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(v)
            } else {
                Err(NlosError::InvalidParameter {
                    name,
                    value: format!("{v}"),
                    range: "finite and >= 0",
                })
            }
        };
        match *self {
            Self::None => Ok(0.0),
            Self::PathM(s) => check("timing jitter σ (m of optical path)", s),
            Self::Seconds(s) => Ok(check("timing jitter σ (s)", s)? * C_M_PER_S),
        }
    }
}

/// Poisson photon noise: the noiseless response is scaled so that its total is `photons`
/// expected signal photons over the whole capture, `background_per_bin` expected ambient counts
/// are added to every bin of every wall point, and each bin is drawn from a Poisson law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhotonNoise {
    /// Expected signal photons of the whole capture (> 0).
    pub photons: f64,
    /// Expected ambient counts per time bin and wall point (≥ 0).
    pub background_per_bin: f64,
    /// Seed of the generator: the same seed gives the same capture on any thread count.
    pub seed: u64,
}

/// What a reconstruction plan needs to know of a capture before its counts are read (e.g. from a
/// file's metadata): the wall grid, the time axis and the acquisition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaptureShape {
    /// Wall grid (m).
    pub grid: Grid2,
    /// Number of time bins.
    pub nt: usize,
    /// Optical path of the first bin's centre (m).
    pub t0_m: f64,
    /// Bin width (m of optical path).
    pub bin_m: f64,
    /// Acquisition geometry.
    pub acquisition: Acquisition,
}

/// Options of [`simulate`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct SimOptions {
    /// Optical path of the first bin's centre (m).
    pub t0_m: f64,
    /// Bin width (m of optical path, > 0).
    pub bin_m: f64,
    /// Number of bins (≥ 1).
    pub nt: usize,
    /// Apply the radiometric falloff (`1/|X−s|⁴` confocal, `1/(|X−l|²|X−s|²)` non-confocal).
    pub falloff: bool,
    /// Detector timing jitter.
    pub jitter: Jitter,
    /// Photon noise, or `None` for the expected (noiseless) counts.
    pub noise: Option<PhotonNoise>,
}

impl SimOptions {
    /// Noiseless, no jitter, with falloff, on `nt` bins of `bin_m` starting at 0.
    pub fn new(nt: usize, bin_m: f64) -> Self {
        Self {
            t0_m: 0.0,
            bin_m,
            nt,
            falloff: true,
            jitter: Jitter::None,
            noise: None,
        }
    }

    /// Sets [`SimOptions::t0_m`].
    #[must_use]
    pub fn with_t0_m(mut self, t0_m: f64) -> Self {
        self.t0_m = t0_m;
        self
    }

    /// Sets [`SimOptions::bin_m`].
    #[must_use]
    pub fn with_bin_m(mut self, bin_m: f64) -> Self {
        self.bin_m = bin_m;
        self
    }

    /// Sets [`SimOptions::nt`].
    #[must_use]
    pub fn with_nt(mut self, nt: usize) -> Self {
        self.nt = nt;
        self
    }

    /// Sets [`SimOptions::falloff`].
    #[must_use]
    pub fn with_falloff(mut self, falloff: bool) -> Self {
        self.falloff = falloff;
        self
    }

    /// Sets [`SimOptions::jitter`].
    #[must_use]
    pub fn with_jitter(mut self, jitter: Jitter) -> Self {
        self.jitter = jitter;
        self
    }

    /// Sets [`SimOptions::noise`].
    #[must_use]
    pub fn with_noise(mut self, noise: Option<PhotonNoise>) -> Self {
        self.noise = noise;
        self
    }
}

/// Largest capture [`simulate`] allocates (bytes): 16 GiB.
pub const MAX_SIM_BYTES: u64 = 1 << 34;

/// Jitter kernels are truncated at this many standard deviations (tail mass 6e-5).
const JITTER_SIGMAS: f64 = 4.0;

/// Analytic transient of `scene` seen from the wall points of `grid` (docs/equations.md §5.1):
/// each scatterer X adds `albedo × falloff` at path `2|X − s|` (confocal) or
/// `|X − l| + |X − s|` (non-confocal), split between the two nearest bin centres by linear
/// interpolation (so the count-weighted mean path is exact to round-off, the sub-bin accuracy).
/// Jitter convolves every histogram with a sampled, unit-sum Gaussian; noise then draws Poisson
/// counts. Parallel over wall points; the result does not depend on the thread count.
pub fn simulate(
    scene: &SimScene,
    grid: &Grid2,
    acquisition: Acquisition,
    options: &SimOptions,
) -> Result<Transient> {
    use rayon::prelude::*;
    let checked = check_sim_options(grid, acquisition, options)?;
    let (t0, bin, nt) = (checked.t0_m, checked.bin_m, options.nt);
    let scat = scene.scatterers()?;
    let jitter = jitter_kernel(checked.jitter_sigma_m, bin);
    let (ny, nx) = grid.shape();
    // Histograms accumulate in f64 per thread and are stored once as f32 (no f64 copy of the
    // whole capture); the per-point sums give the photon-budget scale.
    let mut data = vec![0.0f32; ny * nx * nt];
    let sums: Vec<f64> = data
        .par_chunks_mut(nt)
        .enumerate()
        .map_init(
            || (vec![0.0f64; nt], vec![0.0f64; nt]),
            |(tmp, hist), (p, out)| {
                let s = [grid.x.coord(p % nx), grid.y.coord(p / nx), 0.0];
                let target: &mut [f64] = if jitter.is_empty() { hist } else { tmp };
                bin_arrivals(target, &scat, s, acquisition, options.falloff, t0, bin);
                if !jitter.is_empty() {
                    convolve_jitter(tmp, &jitter, hist);
                }
                for (o, &h) in out.iter_mut().zip(hist.iter()) {
                    *o = h as f32;
                }
                hist.iter().sum::<f64>()
            },
        )
        .collect();
    if let Some(noise) = options.noise {
        add_photon_noise(&mut data, &sums, nt, noise);
    }
    let data = Array3::from_shape_vec((ny, nx, nt), data)
        .map_err(|e| NlosError::Internal(format!("simulated array shape ({e})")))?;
    Transient::new(data, *grid, t0, bin, acquisition)
}

/// The validated time axis and jitter of [`simulate`]'s options.
struct CheckedSim {
    t0_m: f64,
    bin_m: f64,
    jitter_sigma_m: f64,
}

/// Checks `options` (time axis, size, jitter, noise) and the laser position before anything is
/// allocated.
fn check_sim_options(
    grid: &Grid2,
    acquisition: Acquisition,
    options: &SimOptions,
) -> Result<CheckedSim> {
    let t0 = finite("time origin t0 (m of optical path)", options.t0_m)?;
    let bin = positive_finite("time bin width (m of optical path)", options.bin_m)?;
    let nt = options.nt;
    if nt == 0 {
        return Err(NlosError::Empty {
            what: "simulated time axis (nt = 0)",
        });
    }
    let (ny, nx) = grid.shape();
    let bytes = (ny as u64) * (nx as u64) * (nt as u64) * 4;
    if bytes > MAX_SIM_BYTES {
        return Err(NlosError::TooLarge {
            what: "simulated transient",
            needed_bytes: bytes,
            limit_bytes: MAX_SIM_BYTES,
        });
    }
    let sigma_j = options.jitter.sigma_m()?;
    // σ beyond the time window only smears the counts over it; the sampled kernel
    // (8σ/bin + 1 values) would not fit in memory for absurd values.
    if sigma_j > nt as f64 * bin {
        return Err(NlosError::InvalidParameter {
            name: "timing jitter σ (m of optical path)",
            value: format!("{sigma_j}"),
            range: "at most the time window nt × bin",
        });
    }
    if let Some(n) = options.noise {
        positive_finite("photon budget (expected signal photons)", n.photons)?;
        if !(n.background_per_bin.is_finite() && n.background_per_bin >= 0.0) {
            return Err(NlosError::InvalidParameter {
                name: "ambient background (counts per bin and wall point)",
                value: format!("{}", n.background_per_bin),
                range: "finite and >= 0",
            });
        }
    }
    if let Acquisition::NonConfocal { laser } = acquisition {
        for v in laser {
            finite("laser position (m)", v)?;
        }
    }
    Ok(CheckedSim {
        t0_m: t0,
        bin_m: bin,
        jitter_sigma_m: sigma_j,
    })
}

/// The unit-sum Gaussian jitter kernel of standard deviation `sigma` on the bin grid, truncated
/// at [`JITTER_SIGMAS`]; empty for no jitter.
fn jitter_kernel(sigma: f64, bin: f64) -> Vec<f64> {
    if sigma <= 0.0 {
        return Vec::new();
    }
    let half = ((JITTER_SIGMAS * sigma / bin).ceil() as usize).max(1);
    let w: Vec<f64> = (0..=2 * half)
        .map(|m| {
            let d = (m as f64 - half as f64) * bin;
            (-0.5 * (d / sigma).powi(2)).exp()
        })
        .collect();
    let s: f64 = w.iter().sum();
    w.into_iter().map(|v| v / s).collect()
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Overwrites `hist` with the arrivals of every scatterer at the wall point `s`: each adds its
/// albedo (times the falloff) at its path length, split linearly between the two nearest bins;
/// paths outside the window and non-finite weights are skipped.
fn bin_arrivals(
    hist: &mut [f64],
    scatterers: &[Scatterer],
    s: [f64; 3],
    acquisition: Acquisition,
    falloff: bool,
    t0: f64,
    bin: f64,
) {
    let nt = hist.len();
    hist.iter_mut().for_each(|v| *v = 0.0);
    for sc in scatterers {
        let rs = distance(sc.position, s);
        let (path, fall) = match acquisition {
            Acquisition::Confocal => (2.0 * rs, 1.0 / rs.powi(4)),
            Acquisition::NonConfocal { laser } => {
                let rl = distance(sc.position, laser);
                (rl + rs, 1.0 / (rl * rl * rs * rs))
            }
        };
        let w = sc.albedo * if falloff { fall } else { 1.0 };
        if !w.is_finite() {
            continue;
        }
        let u = (path - t0) / bin;
        if u < 0.0 || u >= nt as f64 {
            continue;
        }
        let b = u.floor();
        let fr = u - b;
        let b = b as usize;
        hist[b] += w * (1.0 - fr);
        if b + 1 < nt {
            hist[b + 1] += w * fr;
        }
    }
}

/// `out = input ⊛ kernel` (centred kernel of odd length), cropped to the window.
fn convolve_jitter(input: &[f64], kernel: &[f64], out: &mut [f64]) {
    let (nt, half) = (out.len(), kernel.len() / 2);
    out.iter_mut().for_each(|v| *v = 0.0);
    for (b, &v) in input.iter().enumerate() {
        if v == 0.0 {
            continue;
        }
        for (m, &w) in kernel.iter().enumerate() {
            let t = b + m;
            if t >= half && t - half < nt {
                out[t - half] += v * w;
            }
        }
    }
}

/// Scales the expected counts to the photon budget, adds the ambient background and draws
/// Poisson counts, one seeded generator per wall point (the same on any thread count).
fn add_photon_noise(data: &mut [f32], sums: &[f64], nt: usize, noise: PhotonNoise) {
    use rayon::prelude::*;
    let total: f64 = sums.iter().sum();
    let scale = if total > 0.0 {
        noise.photons / total
    } else {
        0.0
    };
    data.par_chunks_mut(nt).enumerate().for_each(|(p, d)| {
        let mut rng = SplitMix64::new(noise.seed ^ (p as u64).wrapping_mul(0xA24B_AED4_963E_E407));
        for v in d.iter_mut() {
            *v = rng.poisson(f64::from(*v) * scale + noise.background_per_bin) as f32;
        }
    });
}
