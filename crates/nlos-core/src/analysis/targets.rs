//! Built-in planar targets: albedo images sampled on a grid, shared by the aperture-coding study
//! (paper section 4.1, Fig. 6) and the transient simulator.

use ndarray::Array2;

use crate::error::{NlosError, Result, positive_finite};
use crate::propagation::grid::Grid2;

/// Glyph cell of the built-in font: 5 columns by 7 rows, row 0 at the top.
const GLYPH_W: usize = 5;
const GLYPH_H: usize = 7;
/// Blank columns between letters (in glyph cells).
const GLYPH_GAP: usize = 1;
/// Sub-samples per grid cell and axis for the area coverage of the letter strokes.
const SUPERSAMPLE: usize = 4;

/// The letters N, L, O, S as 5×7 bitmaps (`#` = albedo 1).
const LETTERS: [(char, [&str; GLYPH_H]); 4] = [
    (
        'N',
        [
            "#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#", "#...#",
        ],
    ),
    (
        'L',
        [
            "#....", "#....", "#....", "#....", "#....", "#....", "#####",
        ],
    ),
    (
        'O',
        [
            ".###.", "#...#", "#...#", "#...#", "#...#", "#...#", ".###.",
        ],
    ),
    (
        'S',
        [
            ".####", "#....", "#....", ".###.", "....#", "....#", "####.",
        ],
    ),
];

/// A planar text target made of the letters N, L, O and S (any sequence of them, e.g.
/// `"NLOS"`), laid out left to right in a box of `width_m × height_m` centred on
/// `(center_x_m, center_y_m)` of the target plane. Albedo 1 on the strokes, 0 elsewhere.
/// +y is up: the top row of a glyph is at the largest y.
#[derive(Debug, Clone, PartialEq)]
pub struct LetterTarget {
    /// The text, letters from {N, L, O, S}.
    pub text: String,
    /// Width of the whole text box (m).
    pub width_m: f64,
    /// Height of the text box (m).
    pub height_m: f64,
    /// Centre of the box along x (m).
    pub center_x_m: f64,
    /// Centre of the box along y (m).
    pub center_y_m: f64,
}

impl LetterTarget {
    /// The "NLOS" target of the given box size, centred on the axis.
    pub fn nlos(width_m: f64, height_m: f64) -> Self {
        Self {
            text: "NLOS".into(),
            width_m,
            height_m,
            center_x_m: 0.0,
            center_y_m: 0.0,
        }
    }

    fn glyphs(&self) -> Result<Vec<&'static [&'static str; GLYPH_H]>> {
        if self.text.is_empty() {
            return Err(NlosError::Empty {
                what: "letter target text",
            });
        }
        self.text
            .chars()
            .map(|c| {
                LETTERS
                    .iter()
                    .find(|(l, _)| *l == c.to_ascii_uppercase())
                    .map(|(_, g)| g)
                    .ok_or_else(|| NlosError::InvalidParameter {
                        name: "letter target text",
                        value: format!("{:?}", self.text),
                        range: "letters from N, L, O, S",
                    })
            })
            .collect()
    }

    /// Whether the point `(x, y)` (m) lies on a stroke.
    fn inside(&self, glyphs: &[&[&str; GLYPH_H]], x: f64, y: f64) -> bool {
        let cols = glyphs.len() * (GLYPH_W + GLYPH_GAP) - GLYPH_GAP;
        let u = (x - (self.center_x_m - self.width_m / 2.0)) / self.width_m * cols as f64;
        let v = ((self.center_y_m + self.height_m / 2.0) - y) / self.height_m * GLYPH_H as f64;
        if !(0.0..cols as f64).contains(&u) || !(0.0..GLYPH_H as f64).contains(&v) {
            return false;
        }
        let (cu, rv) = (u as usize, v as usize);
        let (letter, col) = (cu / (GLYPH_W + GLYPH_GAP), cu % (GLYPH_W + GLYPH_GAP));
        col < GLYPH_W && glyphs[letter][rv].as_bytes()[col] == b'#'
    }

    /// The albedo image on `grid` (shape `(ny, nx)`, values in [0, 1]): the fraction of each
    /// grid cell covered by strokes, from `4×4` sub-samples per cell.
    pub fn albedo(&self, grid: &Grid2) -> Result<Array2<f64>> {
        positive_finite("letter target width (m)", self.width_m)?;
        positive_finite("letter target height (m)", self.height_m)?;
        crate::error::finite("letter target centre x (m)", self.center_x_m)?;
        crate::error::finite("letter target centre y (m)", self.center_y_m)?;
        let glyphs = self.glyphs()?;
        let (ny, nx) = grid.shape();
        let (dx, dy) = (grid.x.spacing(), grid.y.spacing());
        let s = SUPERSAMPLE as f64;
        Ok(Array2::from_shape_fn((ny, nx), |(i, j)| {
            let (xc, yc) = (grid.x.coord(j), grid.y.coord(i));
            let mut hits = 0usize;
            for a in 0..SUPERSAMPLE {
                for b in 0..SUPERSAMPLE {
                    let x = xc + ((b as f64 + 0.5) / s - 0.5) * dx;
                    let y = yc + ((a as f64 + 0.5) / s - 0.5) * dy;
                    hits += usize::from(self.inside(&glyphs, x, y));
                }
            }
            hits as f64 / (s * s)
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagation::grid::Grid1;

    #[test]
    fn nlos_letters_cover_the_expected_fraction() {
        // The stroke cells of the bitmaps over the cells of the whole box (4 glyphs of 5×7 plus 3
        // gap columns): a grid that resolves the cells well must reproduce that fraction.
        let g = Grid2::new(
            Grid1::centered(460, 0.5 / 230.0).unwrap(),
            Grid1::centered(140, 0.5 / 230.0).unwrap(),
        );
        let t = LetterTarget::nlos(1.0, 0.3);
        let a = t.albedo(&g).unwrap();
        let box_cells = (1.0 / g.x.spacing()) * (0.3 / g.y.spacing());
        let frac = a.sum() / box_cells;
        let strokes: usize = LETTERS
            .iter()
            .map(|(_, g)| g.iter().map(|r| r.matches('#').count()).sum::<usize>())
            .sum();
        let expected = strokes as f64 / ((4 * GLYPH_W + 3 * GLYPH_GAP) * GLYPH_H) as f64;
        assert!(
            (frac - expected).abs() < 0.01,
            "covered fraction {frac} vs {expected}"
        );
        assert!(a.iter().all(|&v| (0.0..=1.0).contains(&v)));
    }

    #[test]
    fn bad_text_and_sizes_are_errors() {
        let g = Grid2::square(8, 0.1).unwrap();
        let mut t = LetterTarget::nlos(1.0, 0.3);
        t.text = "NLOX".into();
        assert!(matches!(
            t.albedo(&g),
            Err(NlosError::InvalidParameter { .. })
        ));
        let t = LetterTarget::nlos(-1.0, 0.3);
        assert!(t.albedo(&g).is_err());
        let mut t = LetterTarget::nlos(1.0, 0.3);
        t.text.clear();
        assert!(matches!(t.albedo(&g), Err(NlosError::Empty { .. })));
    }
}
