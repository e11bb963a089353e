//! What a capture file holds, said on the command line (issue 13): the wall geometry
//! ([`Geometry`]), the orientation ([`Orientation`]), the metadata names recognised and the
//! inference of an ambiguous time unit ([`infer_time`]), and the scan for time- or size-like
//! scalars a reader left unused ([`unused_scalars`]).

use ndarray::{Array3, Axis};
use nlos_core::transient::capture::Acquisition;
use nlos_core::{Grid1, Grid2, NlosError};

/// The wall geometry given on the command line, for files that lack it or state it otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Geometry {
    /// `--wall-size`: the distance between the outermost scan points along each axis (m), the
    /// LCT code's `2·width`.
    WallSize(f64),
    /// `--width`: half of that (m), LCT's `width` (`linspace(-width, width, N)`).
    HalfWidth(f64),
    /// `--spacing`: the distance between neighbouring scan points (m).
    Spacing(f64),
}

impl Geometry {
    /// The spacing (m) of an axis of `n` points.
    pub fn spacing(self, n: usize) -> f64 {
        let gaps = n.saturating_sub(1).max(1) as f64;
        match self {
            Self::WallSize(s) => s / gaps,
            Self::HalfWidth(w) => 2.0 * w / gaps,
            Self::Spacing(d) => d,
        }
    }

    /// The flag, with its value, for messages.
    pub fn describe(self) -> String {
        match self {
            Self::WallSize(s) => format!("--wall-size {s} m"),
            Self::HalfWidth(w) => format!("--width {w} m"),
            Self::Spacing(d) => format!("--spacing {d} m"),
        }
    }

    /// The value, checked finite and > 0 (the range in the message).
    pub fn checked(self) -> Result<Self, String> {
        let v = match self {
            Self::WallSize(v) | Self::HalfWidth(v) | Self::Spacing(v) => v,
        };
        if v.is_finite() && v > 0.0 {
            Ok(self)
        } else {
            Err(format!("{}: must be finite and > 0 (m)", self.describe()))
        }
    }

    /// The centred `ny × nx` wall (m) of this geometry.
    pub fn wall(self, ny: usize, nx: usize) -> Result<Grid2, NlosError> {
        Ok(Grid2::new(
            Grid1::centered(nx, self.spacing(nx))?,
            Grid1::centered(ny, self.spacing(ny))?,
        ))
    }
}

/// `--transpose`, `--flip-x`, `--flip-y`, applied in that order to the capture as its reader
/// maps it (see each format's orientation in [`crate::io::capture`]): the transpose swaps the
/// wall's x and y (data, spacings, centre, laser); a flip reverses the counts along that axis
/// of the wall, which keeps its coordinates — the scene is mirrored about the wall's centre line
/// (and so is a laser spot).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Orientation {
    /// Swap x and y.
    pub transpose: bool,
    /// Reverse x.
    pub flip_x: bool,
    /// Reverse y.
    pub flip_y: bool,
}

impl Orientation {
    /// Whether anything is to be done.
    pub fn is_identity(self) -> bool {
        !(self.transpose || self.flip_x || self.flip_y)
    }

    /// What was done, for the notes.
    pub fn describe(self) -> String {
        let mut steps = Vec::new();
        if self.transpose {
            steps.push("x and y swapped (--transpose)");
        }
        if self.flip_x {
            steps.push("x reversed (--flip-x)");
        }
        if self.flip_y {
            steps.push("y reversed (--flip-y)");
        }
        steps.join(", then ")
    }

    /// The wall and acquisition after the transform (shape `(ny, nx)` of `wall` before it).
    pub fn wall(self, wall: Grid2, acquisition: Acquisition) -> (Grid2, Acquisition) {
        let (mut w, mut acq) = (wall, acquisition);
        if self.transpose {
            w = Grid2::new(w.y, w.x);
            if let Acquisition::NonConfocal { laser } = &mut acq {
                laser.swap(0, 1);
            }
        }
        if let Acquisition::NonConfocal { laser } = &mut acq {
            if self.flip_x {
                laser[0] = 2.0 * w.x.center() - laser[0];
            }
            if self.flip_y {
                laser[1] = 2.0 * w.y.center() - laser[1];
            }
        }
        (w, acq)
    }

    /// The counts `(ny, nx, nt)` after the transform.
    pub fn data<T: Clone>(self, data: Array3<T>) -> Array3<T> {
        let mut d = data;
        if self.transpose {
            d = d.permuted_axes([1, 0, 2]).as_standard_layout().into_owned();
        }
        if self.flip_x {
            d.invert_axis(Axis(1));
        }
        if self.flip_y {
            d.invert_axis(Axis(0));
        }
        d.as_standard_layout().into_owned()
    }

    /// The `[ny, nx, nt]` shape after the transform.
    pub fn shape(self, shape: [usize; 3]) -> [usize; 3] {
        if self.transpose {
            [shape[1], shape[0], shape[2]]
        } else {
            shape
        }
    }
}

/// The variable names read as a bin width (seconds unless said), in order of preference:
/// `bin_resolution` (LCT), `deltat` / `deltaT` (f-k), `timeRes` / `time_res` / `bin_width` (unit
/// inferred: [`infer_time`]), `bin_m` (metres of optical path).
pub const TIME_NAMES: [&str; 7] = [
    "bin_resolution",
    "deltat",
    "deltaT",
    "timeRes",
    "time_res",
    "bin_width",
    "bin_m",
];

/// The names whose unit differs between releases (seconds in some, picoseconds in others).
pub const AMBIGUOUS_TIME_NAMES: [&str; 3] = ["timeRes", "time_res", "bin_width"];

/// The unit of a bin width stored under an ambiguous name: seconds for 0.1 ps .. 10 ns
/// (`1e-13 ..= 1e-8`), picoseconds for 0.1 .. 1e5 (0.1 ps .. 100 ns); `None` outside both
/// (the caller asks for `--bin-width`). Returns the value in seconds and what was assumed.
pub fn infer_time(name: &str, value: f64) -> Option<(f64, String)> {
    if (1e-13..=1e-8).contains(&value) {
        Some((
            value,
            format!(
                "'{name}' = {value} read as seconds (a SPAD bin of {} ps)",
                value * 1e12
            ),
        ))
    } else if (0.1..=1e5).contains(&value) {
        Some((
            value * 1e-12,
            format!("'{name}' = {value} read as picoseconds (releases differ: some store seconds)"),
        ))
    } else {
        None
    }
}

/// The variable names read as the wall geometry: `width` (half side, LCT), `wall_size` /
/// `wallSize` (full side).
pub const HALF_WIDTH_NAMES: [&str; 1] = ["width"];
/// See [`HALF_WIDTH_NAMES`].
pub const WALL_SIZE_NAMES: [&str; 2] = ["wall_size", "wallSize"];

/// Fragments that make a variable's name look like a time or a size (lowercase).
const TIME_OR_SIZE_LIKE: [&str; 16] = [
    "time", "res", "delta", "bin", "dt", "t0", "tstart", "offset", "width", "size", "spacing",
    "pitch", "fov", "dist", "pos", "scale",
];

/// The small variables (at most 3 values: scalars and positions) whose names look like a time or
/// a size but that the reader did not use (`used`), as warnings naming them and their values.
pub fn unused_scalars<'a>(
    vars: impl IntoIterator<Item = (&'a str, &'a [f64])>,
    used: &[&str],
) -> Vec<String> {
    vars.into_iter()
        .filter(|(name, values)| {
            let lower = name.to_lowercase();
            !values.is_empty()
                && values.len() <= 3
                && !used.contains(name)
                && TIME_OR_SIZE_LIKE.iter().any(|f| lower.contains(f))
        })
        .map(|(name, values)| {
            format!(
                "the file has '{name}' = {values:?}, which looks like a time or a size but was \
                 not used: if it is the bin width or the wall's size, pass it (--bin-width with \
                 --unit, --wall-size / --width / --spacing)"
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array3;

    #[test]
    fn geometry_spacings() {
        assert_eq!(Geometry::WallSize(1.0).spacing(11), 0.1);
        assert_eq!(Geometry::HalfWidth(0.5).spacing(11), 0.1);
        assert_eq!(Geometry::Spacing(0.1).spacing(11), 0.1);
        assert!(Geometry::Spacing(0.0).checked().is_err());
        assert!(Geometry::WallSize(f64::NAN).checked().is_err());
    }

    #[test]
    fn orientation_moves_counts_and_laser() {
        let d = Array3::from_shape_fn((2, 3, 1), |(i, j, _)| (10 * i + j) as f32);
        let o = Orientation {
            transpose: true,
            flip_x: true,
            flip_y: false,
        };
        let t = o.data(d.clone());
        assert_eq!(t.dim(), (3, 2, 1));
        // Transposed: t0[j, i] = d[i, j]; then x reversed: t[j, 1 - i].
        for i in 0..2 {
            for j in 0..3 {
                assert_eq!(t[[j, 1 - i, 0]], d[[i, j, 0]]);
            }
        }
        let wall = Grid2::new(
            Grid1::new(3, 0.1, 1.0).unwrap(),
            Grid1::new(2, 0.2, -1.0).unwrap(),
        );
        let (w, acq) = o.wall(
            wall,
            Acquisition::NonConfocal {
                laser: [1.05, -1.1, 0.0],
            },
        );
        assert_eq!((w.x.len(), w.y.len()), (2, 3));
        assert_eq!(w.x.spacing(), 0.2);
        let Acquisition::NonConfocal { laser } = acq else {
            panic!()
        };
        // Swapped to (-1.1, 1.05), then x mirrored about the new x centre -1.0.
        assert!((laser[0] - -0.9).abs() < 1e-12 && (laser[1] - 1.05).abs() < 1e-12);
        assert_eq!(o.shape([2, 3, 1]), [3, 2, 1]);
    }

    #[test]
    fn time_units_inferred() {
        assert_eq!(infer_time("timeRes", 32e-12).unwrap().0, 32e-12);
        assert!((infer_time("timeRes", 32.0).unwrap().0 - 32e-12).abs() < 1e-24);
        assert!(infer_time("timeRes", 1e-3).is_none());
    }

    #[test]
    fn unused_scalars_named() {
        let w = unused_scalars(
            [
                ("timeRes", &[32.0][..]),
                ("width", &[0.5][..]),
                ("camera_pos", &[0.0, 0.0, 1.0][..]),
                ("answer", &[42.0][..]),
                ("big_pos", &[1.0, 2.0, 3.0, 4.0][..]),
            ],
            &["width"],
        );
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].contains("timeRes") && w[1].contains("camera_pos"));
    }
}
