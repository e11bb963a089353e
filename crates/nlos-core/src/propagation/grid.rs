//! Sampling grids (docs/conventions.md §3): `x_j = c + (j − (n−1)/2)·Δ`, centred on `c`.

use crate::error::{NlosError, Result, finite, positive_finite};

/// A uniform 1D sampling grid: `n` samples, spacing `spacing` (m), centred on `center` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid1 {
    n: usize,
    spacing: f64,
    center: f64,
}

impl Grid1 {
    /// A grid of `n >= 1` samples at spacing `spacing` (m, finite, > 0) centred on `center` (m).
    pub fn new(n: usize, spacing: f64, center: f64) -> Result<Self> {
        if n == 0 {
            return Err(NlosError::InvalidParameter {
                name: "grid size n",
                value: "0".into(),
                range: ">= 1",
            });
        }
        Ok(Self {
            n,
            spacing: positive_finite("spacing (m)", spacing)?,
            center: finite("grid centre (m)", center)?,
        })
    }

    /// A grid centred on 0.
    pub fn centered(n: usize, spacing: f64) -> Result<Self> {
        Self::new(n, spacing, 0.0)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: a grid has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Sample spacing Δ (m).
    pub fn spacing(&self) -> f64 {
        self.spacing
    }

    /// Grid centre c (m).
    pub fn center(&self) -> f64 {
        self.center
    }

    /// Position of sample `j` (m).
    pub fn coord(&self, j: usize) -> f64 {
        self.center + (j as f64 - (self.n as f64 - 1.0) / 2.0) * self.spacing
    }

    /// Position of the first sample (m).
    pub fn start(&self) -> f64 {
        self.coord(0)
    }

    /// Extent `n·Δ` (m), the width covered by the sample cells.
    pub fn extent(&self) -> f64 {
        self.n as f64 * self.spacing
    }

    /// All positions (m).
    pub fn coords(&self) -> Vec<f64> {
        (0..self.n).map(|j| self.coord(j)).collect()
    }

    /// A grid of the same spacing with `n` samples centred on `center`.
    pub fn window(&self, n: usize, center: f64) -> Result<Self> {
        Self::new(n, self.spacing, center)
    }
}

/// A uniform 2D grid, stored row-major with shape `(ny, nx)`: element `[i, j]` is at `(x_j, y_i)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid2 {
    /// The x axis (last, fastest array axis).
    pub x: Grid1,
    /// The y axis (first array axis).
    pub y: Grid1,
}

impl Grid2 {
    /// A grid from its two axes.
    pub fn new(x: Grid1, y: Grid1) -> Self {
        Self { x, y }
    }

    /// A square grid `n × n` of spacing `spacing` (m) centred on the origin.
    pub fn square(n: usize, spacing: f64) -> Result<Self> {
        let g = Grid1::centered(n, spacing)?;
        Ok(Self { x: g, y: g })
    }

    /// Array shape `(ny, nx)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.y.len(), self.x.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centred_coordinates() {
        let g = Grid1::centered(4, 0.5).unwrap();
        assert_eq!(g.coords(), vec![-0.75, -0.25, 0.25, 0.75]);
        let g = Grid1::new(3, 1.0, 10.0).unwrap();
        assert_eq!(g.coords(), vec![9.0, 10.0, 11.0]);
        assert_eq!(g.extent(), 3.0);
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(Grid1::centered(0, 1.0).is_err());
        assert!(Grid1::centered(3, 0.0).is_err());
        assert!(Grid1::centered(3, -1.0).is_err());
        assert!(Grid1::centered(3, f64::NAN).is_err());
        assert!(Grid1::new(3, 1.0, f64::INFINITY).is_err());
    }
}
