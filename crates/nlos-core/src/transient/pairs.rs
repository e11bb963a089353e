//! Captures with a laser spot and a sensor point per measurement (docs/equations.md §5.6): a
//! laser and a detector that are not the same point, on arbitrary wall points: tal's exhaustive
//! (`T_Lx_Ly_Sx_Sy`, a grid of laser spots × a grid of sensor points) and paired (one laser spot
//! per sensor point) layouts, or any list of pairs.
//!
//! A [`PairedCapture`] holds the counts `g_i(t)` of shape `(P, nt)`: row `i` was measured with the
//! laser on `lasers[i]` and the sensor on `sensors[i]` (m, wall frame, the wall the plane z = 0),
//! on the time axis of [`Transient`] (optical path in metres, the wall-to-device flights removed):
//! a return from a hidden point `X` arrives at path `|X − l_i| + |X − s_i|`.
//!
//! Three ways to reconstruct it ([`crate::transient::reconstruct::reconstruct_pairs`]):
//! - **laser scans** ([`PairedCapture::laser_scans`]): when the sensor points of each laser spot
//!   fill one regular grid (exhaustive captures), each spot is a non-confocal capture, reconstructed
//!   with the non-confocal path (the laser-to-voxel leg as its exact phase), and the complex fields
//!   of all spots are summed;
//! - **direct**: the discrete phasor-field sum over every pair, `e^{j2πf(|v − l_i| + |v − s_i|)} /
//!   |v − s_i|` per kept frequency, in f64: exact for any layout, cost voxels × pairs × frequencies;
//! - **midpoint** ([`PairedCapture::midpoints`]): each pair replaced by a confocal measurement at
//!   its midpoint `m = (l + s)/2` (pairs sharing a midpoint summed), then the confocal paths. The
//!   error this makes is bounded by [`midpoint_error`].

use ndarray::{Array2, Array3, ArrayView2};

use crate::error::{NlosError, Result, finite, positive_finite};
use crate::propagation::grid::{Grid1, Grid2};
use crate::transient::capture::{Acquisition, Transient};

/// Relative tolerance (of a grid spacing) within which a point counts as on a grid node.
pub const GRID_NODE_TOL: f64 = 1e-3;

/// A capture of `P` measurements, each with its own laser spot and sensor point (module docs).
///
/// Invariants (checked by [`PairedCapture::new`]): `data` is `(P, nt)` with `P >= 1`, `nt >= 1`,
/// finite counts; `lasers` and `sensors` hold `P` finite points; `bin_m` finite and > 0, `t0_m`
/// finite.
#[derive(Debug, Clone, PartialEq)]
pub struct PairedCapture {
    data: Array2<f32>,
    lasers: Vec<[f64; 3]>,
    sensors: Vec<[f64; 3]>,
    t0_m: f64,
    bin_m: f64,
    cell_area_m2: f64,
}

impl PairedCapture {
    /// A capture from counts `data` `(P, nt)`, one laser spot and one sensor point per row (m),
    /// the first bin's optical path `t0_m` and the bin width `bin_m` (m of optical path).
    ///
    /// Each sensor point stands for a wall area [`PairedCapture::cell_area_m2`]: the cell of the
    /// regular grid the distinct sensor points span (holes allowed), else 1 m² (an arbitrary
    /// scale: intensities are unnormalised).
    pub fn new(
        data: Array2<f32>,
        lasers: Vec<[f64; 3]>,
        sensors: Vec<[f64; 3]>,
        t0_m: f64,
        bin_m: f64,
    ) -> Result<Self> {
        let t0_m = finite("time origin t0 (m of optical path)", t0_m)?;
        let bin_m = positive_finite("time bin width (m of optical path)", bin_m)?;
        let (p, nt) = data.dim();
        if p == 0 || nt == 0 {
            return Err(NlosError::Empty {
                what: "paired capture (measurements, time bins)",
            });
        }
        for (what, pts) in [("laser spots", &lasers), ("sensor points", &sensors)] {
            if pts.len() != p {
                return Err(NlosError::ShapeMismatch {
                    what: if what == "laser spots" {
                        "laser spots vs counts (P, nt)"
                    } else {
                        "sensor points vs counts (P, nt)"
                    },
                    expected: vec![p],
                    got: vec![pts.len()],
                });
            }
            for v in pts.iter().flatten() {
                finite("laser or sensor position (m)", *v)?;
            }
        }
        if let Some(v) = data.iter().find(|v| !v.is_finite()) {
            return Err(NlosError::InvalidParameter {
                name: "paired capture counts",
                value: format!("{v}"),
                range: "finite",
            });
        }
        let xy: Vec<[f64; 2]> = sensors.iter().map(|s| [s[0], s[1]]).collect();
        let cell_area_m2 = match PointGrid::of(&xy) {
            Ok(g) if sensors.iter().all(|s| s[2] == sensors[0][2]) => {
                g.grid.x.spacing() * g.grid.y.spacing()
            }
            _ => 1.0,
        };
        Ok(Self {
            data,
            lasers,
            sensors,
            t0_m,
            bin_m,
            cell_area_m2,
        })
    }

    /// The capture of non-confocal scans `scans`, one per laser spot (equal time axes), the
    /// pairs of scan `k` in the row-major order of its wall grid.
    pub fn from_laser_scans(scans: &[Transient]) -> Result<Self> {
        let Some(first) = scans.first() else {
            return Err(NlosError::Empty {
                what: "laser scans",
            });
        };
        let nt = first.nt();
        let p: usize = scans
            .iter()
            .map(|s| s.grid().shape().0 * s.grid().shape().1)
            .sum();
        let mut data = Array2::<f32>::zeros((p, nt));
        let (mut lasers, mut sensors) = (Vec::with_capacity(p), Vec::with_capacity(p));
        let mut row = 0;
        for s in scans {
            let Acquisition::NonConfocal { laser } = s.acquisition() else {
                return Err(NlosError::AcquisitionMismatch {
                    what: "a laser scan of a paired capture",
                    expected: "non-confocal",
                    got: "confocal",
                });
            };
            if s.nt() != nt || s.t0_m() != first.t0_m() || s.bin_m() != first.bin_m() {
                return Err(NlosError::InvalidParameter {
                    name: "laser scan time axis (nt, t0, bin)",
                    value: format!("({}, {}, {})", s.nt(), s.t0_m(), s.bin_m()),
                    range: "the first scan's time axis",
                });
            }
            let (ny, nx) = s.grid().shape();
            for i in 0..ny {
                for j in 0..nx {
                    data.row_mut(row)
                        .assign(&s.data().slice(ndarray::s![i, j, ..]));
                    lasers.push(laser);
                    sensors.push([s.grid().x.coord(j), s.grid().y.coord(i), 0.0]);
                    row += 1;
                }
            }
        }
        Self::new(data, lasers, sensors, first.t0_m(), first.bin_m())
    }

    /// The counts `(P, nt)`.
    pub fn data(&self) -> ArrayView2<'_, f32> {
        self.data.view()
    }

    /// Laser spot of each measurement (m).
    pub fn lasers(&self) -> &[[f64; 3]] {
        &self.lasers
    }

    /// Sensor point of each measurement (m).
    pub fn sensors(&self) -> &[[f64; 3]] {
        &self.sensors
    }

    /// Number of measurements `P`.
    pub fn len(&self) -> usize {
        self.lasers.len()
    }

    /// Never true (construction refuses an empty capture).
    pub fn is_empty(&self) -> bool {
        self.lasers.is_empty()
    }

    /// Number of time bins.
    pub fn nt(&self) -> usize {
        self.data.dim().1
    }

    /// Optical path of the first bin's centre (m).
    pub fn t0_m(&self) -> f64 {
        self.t0_m
    }

    /// Bin width (m of optical path).
    pub fn bin_m(&self) -> f64 {
        self.bin_m
    }

    /// Wall area each sensor point stands for (m²; see [`PairedCapture::new`]).
    pub fn cell_area_m2(&self) -> f64 {
        self.cell_area_m2
    }

    /// Distinct laser spots (exactly equal coordinates), in order of first appearance.
    pub fn distinct_lasers(&self) -> Vec<[f64; 3]> {
        self.laser_groups().into_iter().map(|(l, _)| l).collect()
    }

    /// The rows of each distinct laser spot, in order of first appearance (one pass, hashed
    /// on the coordinates' bits).
    fn laser_groups(&self) -> Vec<([f64; 3], Vec<usize>)> {
        let mut index: std::collections::HashMap<[u64; 3], usize> = Default::default();
        let mut groups: Vec<([f64; 3], Vec<usize>)> = Vec::new();
        for (i, l) in self.lasers.iter().enumerate() {
            // +0.0 and -0.0 are the same spot.
            let key = l.map(|v| (v + 0.0).to_bits());
            let k = *index.entry(key).or_insert_with(|| {
                groups.push((*l, Vec::new()));
                groups.len() - 1
            });
            groups[k].1.push(i);
        }
        groups
    }

    /// Whether every laser spot is its sensor point (within 1e-9 m).
    pub fn is_confocal(&self) -> bool {
        self.lasers
            .iter()
            .zip(&self.sensors)
            .all(|(l, s)| dist(*l, *s) <= 1e-9)
    }

    /// Largest half-separation `|l − s|/2` of a pair (m).
    pub fn max_half_separation_m(&self) -> f64 {
        self.lasers
            .iter()
            .zip(&self.sensors)
            .map(|(l, s)| 0.5 * dist(*l, *s))
            .fold(0.0, f64::max)
    }

    /// The capture as one non-confocal [`Transient`] per laser spot, when the sensor points of
    /// each spot fill a regular grid on the wall (every node measured once, z = 0); `None`
    /// otherwise (e.g. a paired scan, whose spots have one sensor point each, is better summed
    /// directly). The scans keep the order of [`PairedCapture::distinct_lasers`].
    pub fn laser_scans(&self) -> Option<Vec<Transient>> {
        let mut scans = Vec::new();
        for (laser, rows, g) in self.laser_scan_grids()? {
            let (ny, nx) = g.grid.shape();
            let mut data = Array3::<f32>::zeros((ny, nx, self.nt()));
            for (k, &i) in rows.iter().enumerate() {
                let (iy, ix) = g.nodes[k];
                data.slice_mut(ndarray::s![iy, ix, ..])
                    .assign(&self.data.row(i));
            }
            let acq = Acquisition::NonConfocal { laser };
            scans.push(Transient::new(data, g.grid, self.t0_m, self.bin_m, acq).ok()?);
        }
        Some(scans)
    }

    /// Whether [`PairedCapture::laser_scans`] would give scans (without copying the counts).
    pub fn has_laser_scans(&self) -> bool {
        self.laser_scan_grids().is_some()
    }

    /// Each laser spot with its rows and their full sensor grid, or `None`.
    fn laser_scan_grids(&self) -> Option<Vec<LaserScanGrid>> {
        let mut out = Vec::new();
        for (laser, rows) in self.laser_groups() {
            if rows.len() < 2 || rows.iter().any(|&i| self.sensors[i][2] != 0.0) {
                return None;
            }
            let xy: Vec<[f64; 2]> = rows
                .iter()
                .map(|&i| [self.sensors[i][0], self.sensors[i][1]])
                .collect();
            let g = PointGrid::of(&xy).ok()?;
            let (ny, nx) = g.grid.shape();
            if g.repeated > 0 || ny * nx != rows.len() {
                return None;
            }
            out.push((laser, rows, g));
        }
        Some(out)
    }

    /// The regular grid of the pair midpoints (see [`PairedCapture::midpoints`]), without
    /// copying the counts: what the midpoint path needs, checked.
    pub fn midpoint_grid(&self) -> Result<PointGrid> {
        if let Some(p) = self
            .lasers
            .iter()
            .chain(&self.sensors)
            .find(|p| p[2] != 0.0)
        {
            return Err(NlosError::InvalidParameter {
                name: "laser spot or sensor point z (m) for the midpoint approximation",
                value: format!("{}", p[2]),
                range: "0 (on the wall plane)",
            });
        }
        let mids: Vec<[f64; 2]> = self
            .lasers
            .iter()
            .zip(&self.sensors)
            .map(|(l, s)| [0.5 * (l[0] + s[0]), 0.5 * (l[1] + s[1])])
            .collect();
        let g = PointGrid::of(&mids).map_err(|detail| NlosError::InvalidParameter {
            name: "pair midpoints (m) for the midpoint approximation",
            value: detail,
            range: "points on a regular grid (within 1e-3 spacings of its nodes)",
        })?;
        let (ny, nx) = g.grid.shape();
        if (ny * nx) as u64 > 64 * self.len() as u64 {
            return Err(NlosError::InvalidParameter {
                name: "pair midpoints (m) for the midpoint approximation",
                value: format!("a {nx} x {ny} grid for {} pairs", self.len()),
                range: "a regular grid scan (fill at least 1/64)",
            });
        }
        Ok(g)
    }

    /// The midpoint approximation (module docs): a confocal [`Transient`] on the regular grid the
    /// midpoints `(l_i + s_i)/2` span, pairs sharing a node summed, nodes no pair reaches zero.
    /// Every laser spot and sensor point must be on the wall (z = 0) and the midpoints on a
    /// regular grid. The counts keep their time axis: the path `|X − l| + |X − s|` is read as the
    /// confocal `2|X − m|` (the error [`midpoint_error`] bounds).
    pub fn midpoints(&self) -> Result<MidpointCapture> {
        let g = self.midpoint_grid()?;
        let (ny, nx) = g.grid.shape();
        let mut data = Array3::<f32>::zeros((ny, nx, self.nt()));
        let mut hit = vec![false; ny * nx];
        for (i, &(iy, ix)) in g.nodes.iter().enumerate() {
            let mut dst = data.slice_mut(ndarray::s![iy, ix, ..]);
            dst += &self.data.row(i);
            hit[iy * nx + ix] = true;
        }
        let filled = hit.iter().filter(|&&h| h).count();
        let cell = g.grid.x.spacing() * g.grid.y.spacing();
        let transient = Transient::new(data, g.grid, self.t0_m, self.bin_m, Acquisition::Confocal)?;
        Ok(MidpointCapture {
            transient,
            fill: filled as f64 / (ny * nx) as f64,
            merged: self.len() - filled,
            max_half_separation_m: self.max_half_separation_m(),
            area_ratio: self.cell_area_m2 / cell,
        })
    }
}

/// A laser spot, its rows, and the full sensor grid they fill.
type LaserScanGrid = ([f64; 3], Vec<usize>, PointGrid);

/// What [`PairedCapture::midpoints`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct MidpointCapture {
    /// The confocal capture at the midpoints.
    pub transient: Transient,
    /// Share of the midpoint grid's nodes that some pair reaches.
    pub fill: f64,
    /// Pairs summed into a node another pair reached first.
    pub merged: usize,
    /// Largest half-separation `|l − s|/2` (m).
    pub max_half_separation_m: f64,
    /// The pairs' cell area over the midpoint grid's: a confocal reconstruction of
    /// [`MidpointCapture::transient`] times this is in the units of the direct sum.
    pub area_ratio: f64,
}

/// The error bound of the midpoint approximation (see [`midpoint_error`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MidpointError {
    /// Largest path error `δ = |v − l| + |v − s| − 2|v − m|` over the pairs and voxels (m).
    pub path_m: f64,
    /// Bound of a term's phase error `|e^{j2πfδ} − 1|`, at the highest kept frequency.
    pub phase: f64,
    /// Bound of a term's amplitude error `|1/|v − s| − 1/|v − m||·|v − m|`.
    pub amplitude: f64,
    /// Bound of a term's relative error: each term of the midpoint sum is within this of its
    /// exact value relative to its magnitude, so the field is within this times the sum of
    /// the magnitudes of its terms (the value of a perfect focus).
    pub total: f64,
}

/// Bound of the midpoint approximation's error for pairs of half-separation at most `h` (m),
/// voxels at depth `>= z_min` (m, > 0) and frequencies up to `f_max` (cycles/m of path).
///
/// With `r = |v − m| >= z_min` and `a = l − m = m − s` (`|a| = h`), `|v − m − a| + |v − m + a|`
/// lies in `[2r, 2√(r² + h²)]` (the sum of distances to two points is at least twice the
/// distance to their midpoint; concavity of the square root gives the upper end), so the path
/// error `δ ∈ [0, δ_max]`, `δ_max = 2(√(z_min² + h²) − z_min)` (decreasing in r), the phase error
/// `|e^{j2πfδ} − 1| <= 2 sin(min(πf_max δ_max, π/2))`, and `| |v − s| − r | <= h`, so the
/// amplitude error relative to `1/r` is at most `h/(z_min − h)` (needs `z_min > h`; else the
/// bound is 1 + 1, no better than the terms themselves). A term's total relative error is at
/// most `phase·z_min/(z_min − h) + amplitude`.
pub fn midpoint_error(h: f64, z_min: f64, f_max: f64) -> Result<MidpointError> {
    let h = finite("pair half-separation (m)", h)?.abs();
    let z_min = positive_finite("shallowest depth (m)", z_min)?;
    let f_max = positive_finite("highest kept frequency (cycles/m)", f_max)?;
    let path_m = 2.0 * (z_min.hypot(h) - z_min);
    let phase = 2.0
        * (std::f64::consts::PI * f_max * path_m)
            .min(std::f64::consts::FRAC_PI_2)
            .sin();
    let (amplitude, total) = if z_min > h {
        let a = h / (z_min - h);
        (a, phase * z_min / (z_min - h) + a)
    } else {
        (1.0, 2.0)
    };
    Ok(MidpointError {
        path_m,
        phase,
        amplitude,
        total: total.min(2.0),
    })
}

/// Points `(x, y)` placed on the regular grid they span.
#[derive(Debug, Clone, PartialEq)]
pub struct PointGrid {
    /// The grid (the smallest gap between distinct coordinates on each axis; a single value
    /// takes the other axis' spacing, or 1 m when both are single).
    pub grid: Grid2,
    /// `(iy, ix)` of each point.
    pub nodes: Vec<(usize, usize)>,
    /// Points on a node an earlier point took.
    pub repeated: usize,
}

impl PointGrid {
    /// The grid of `points` (non-empty, finite); an error names a point off the grid.
    pub fn of(points: &[[f64; 2]]) -> std::result::Result<Self, String> {
        if points.is_empty() {
            return Err("no points".into());
        }
        let xs: Vec<f64> = points.iter().map(|p| p[0]).collect();
        let ys: Vec<f64> = points.iter().map(|p| p[1]).collect();
        let ax = regular_axis(&xs, None)?;
        let ay = regular_axis(&ys, ax.2.gt(&1).then_some(ax.1))?;
        let ax = if ax.2 == 1 && ay.2 > 1 {
            (ax.0, ay.1, 1)
        } else {
            ax
        };
        let axis = |(lo, d, n): (f64, f64, usize)| {
            Grid1::new(n, d, lo + 0.5 * (n - 1) as f64 * d).map_err(|e| e.to_string())
        };
        let grid = Grid2::new(axis(ax)?, axis(ay)?);
        let mut seen = vec![false; ax.2 * ay.2];
        let mut repeated = 0;
        let nodes = points
            .iter()
            .map(|p| {
                let ix = (((p[0] - ax.0) / ax.1).round() as usize).min(ax.2 - 1);
                let iy = (((p[1] - ay.0) / ay.1).round() as usize).min(ay.2 - 1);
                if std::mem::replace(&mut seen[iy * ax.2 + ix], true) {
                    repeated += 1;
                }
                (iy, ix)
            })
            .collect();
        Ok(Self {
            grid,
            nodes,
            repeated,
        })
    }
}

/// One axis of the regular grid that coordinates `values` (m, non-empty, finite) lie on, as
/// `(first, spacing, n)`: the spacing is the extent over the node count implied by the smallest
/// gap between distinct values (`other`, e.g. the other axis' spacing, for a single value; else
/// 1 m). Every value must lie within [`GRID_NODE_TOL`] spacings of a node.
pub fn regular_axis(
    values: &[f64],
    other: Option<f64>,
) -> std::result::Result<(f64, f64, usize), String> {
    let mut v: Vec<f64> = values.to_vec();
    if v.is_empty() {
        return Err("no coordinates".into());
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(format!("the coordinate {x} is not finite"));
    }
    v.sort_by(f64::total_cmp);
    let (lo, hi) = (v[0], v[v.len() - 1]);
    let tol = 1e-9 * lo.abs().max(hi.abs()).max(1e-3);
    let gap = v
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|&d| d > tol)
        .fold(f64::INFINITY, f64::min);
    if !gap.is_finite() {
        return Ok((lo, other.unwrap_or(1.0), 1));
    }
    let n = ((hi - lo) / gap).round() as usize + 1;
    // The spacing over the whole extent: closer to the scan's than the smallest gap.
    let gap = (hi - lo) / (n - 1) as f64;
    if let Some(x) = v.iter().find(|&&x| {
        let k = ((x - lo) / gap).round();
        (x - lo - k * gap).abs() > GRID_NODE_TOL * gap
    }) {
        return Err(format!(
            "the coordinate {x} m is not on a regular grid of spacing {gap} m from {lo} m"
        ));
    }
    Ok((lo, gap, n))
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn midpoint_bound_holds_on_sampled_geometry() {
        // Sweep separations, depths and lateral offsets: δ stays in [0, δ_max].
        for &h in &[0.0, 0.01, 0.1, 0.3] {
            for &z in &[0.4, 1.0, 3.0] {
                let e = midpoint_error(h, z, 20.0).unwrap();
                for k in 0..40 {
                    let ang = k as f64 * 0.37;
                    let a = [h * ang.cos(), h * ang.sin(), 0.0];
                    for &(vx, vy) in &[(0.0, 0.0), (0.5, -0.2), (2.0, 1.0)] {
                        let v = [vx, vy, z];
                        let l = a;
                        let s = [-a[0], -a[1], 0.0];
                        let d = dist(v, l) + dist(v, s) - 2.0 * dist(v, [0.0; 3]);
                        assert!(
                            d >= -1e-12 && d <= e.path_m + 1e-12,
                            "{h} {z} {d} {}",
                            e.path_m
                        );
                    }
                }
            }
        }
        assert!(midpoint_error(0.5, 0.4, 1.0).unwrap().total == 2.0);
        assert!(midpoint_error(0.1, -1.0, 1.0).is_err());
    }

    #[test]
    fn point_grid_places_and_refuses() {
        let pts = [
            [0.0, 0.0],
            [0.02, 0.0],
            [0.06, 0.01],
            [0.0, 0.01],
            [0.02, 0.0],
        ];
        let g = PointGrid::of(&pts).unwrap();
        assert_eq!(g.grid.shape(), (2, 4));
        assert_eq!(g.nodes[2], (1, 3));
        assert_eq!(g.repeated, 1);
        assert!(PointGrid::of(&[[0.0, 0.0], [0.02, 0.0], [0.03, 0.0]]).is_ok());
        let e = PointGrid::of(&[[0.0, 0.0], [0.02, 0.0], [0.035, 0.0]]).unwrap_err();
        assert!(e.contains("not on a regular grid"), "{e}");
    }
}
