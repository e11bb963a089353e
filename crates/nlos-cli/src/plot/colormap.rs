//! Colour maps: viridis, Moreland's cool-warm (built in Msh space) and grey.

use std::sync::OnceLock;

/// A colour map from a normalised value `t` in [0, 1] to 8-bit sRGB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Colormap {
    /// Matplotlib's viridis (256 entries): perceptually uniform, lightness rising from dark
    /// blue-purple to yellow; for non-negative data such as intensities.
    #[default]
    Viridis,
    /// Moreland's cool-warm diverging map (blue - light grey - red), built by interpolation in
    /// his CIELAB-based Msh space so both halves have matching lightness; for signed data such
    /// as WDFs. Heatmaps centre it on 0 with symmetric limits.
    CoolWarm,
    /// Linear grey, black to white.
    Gray,
}

impl Colormap {
    /// Whether this is a diverging map (limits forced symmetric about 0).
    pub fn is_diverging(self) -> bool {
        matches!(self, Colormap::CoolWarm)
    }

    /// The colour at `t` (clamped to [0, 1]; NaN gives [`Colormap::nan_rgb`]).
    ///
    /// Viridis and grey index 256 entries (`round(255 t)`); cool-warm indexes 513 entries
    /// (`round(512 t)`), so `t = 0.5` hits its exact centre colour.
    pub fn rgb(self, t: f64) -> [u8; 3] {
        if t.is_nan() {
            return self.nan_rgb();
        }
        let t = t.clamp(0.0, 1.0);
        match self {
            Colormap::Viridis => VIRIDIS[(t * 255.0).round() as usize],
            Colormap::Gray => {
                let g = (t * 255.0).round() as u8;
                [g, g, g]
            }
            Colormap::CoolWarm => {
                let table = coolwarm_table();
                table[(t * (COOLWARM_N - 1) as f64).round() as usize]
            }
        }
    }

    /// The colour of non-finite pixels: one that does not occur in the map.
    pub fn nan_rgb(self) -> [u8; 3] {
        match self {
            Colormap::Viridis => [255, 0, 255],
            Colormap::CoolWarm => [0, 200, 0],
            Colormap::Gray => [255, 0, 0],
        }
    }

    /// The colour value 0 gets on a diverging map, and the middle of the others: `rgb(0.5)`.
    pub fn center_rgb(self) -> [u8; 3] {
        self.rgb(0.5)
    }
}

/// Entries of the cool-warm table: odd, so `t = 0.5` has an entry of its own.
const COOLWARM_N: usize = 513;

/// Moreland's cool-warm map, sampled once: "Diverging Color Maps for Scientific
/// Visualization" (K. Moreland, ISVC 2009), interpolating between sRGB (59, 76, 192) and
/// (180, 4, 38) in his Msh space through an unsaturated midpoint of magnitude 88.
fn coolwarm_table() -> &'static [[u8; 3]; COOLWARM_N] {
    static TABLE: OnceLock<[[u8; 3]; COOLWARM_N]> = OnceLock::new();
    TABLE.get_or_init(|| {
        let cool = lab_to_msh(srgb_to_lab([59, 76, 192]));
        let warm = lab_to_msh(srgb_to_lab([180, 4, 38]));
        std::array::from_fn(|i| {
            let t = i as f64 / (COOLWARM_N - 1) as f64;
            lab_to_srgb(msh_to_lab(msh_interpolate(cool, warm, t)))
        })
    })
}

/// CIE D65 reference white (XYZ, Y = 1).
const WHITE_D65: [f64; 3] = [0.95047, 1.0, 1.08883];

fn srgb_to_lab(c: [u8; 3]) -> [f64; 3] {
    let lin = c.map(|v| {
        let v = v as f64 / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    });
    let x = 0.4124564 * lin[0] + 0.3575761 * lin[1] + 0.1804375 * lin[2];
    let y = 0.2126729 * lin[0] + 0.7151522 * lin[1] + 0.0721750 * lin[2];
    let z = 0.0193339 * lin[0] + 0.1191920 * lin[1] + 0.9503041 * lin[2];
    let f = |t: f64| {
        if t > (6.0f64 / 29.0).powi(3) {
            t.cbrt()
        } else {
            t / (3.0 * (6.0f64 / 29.0).powi(2)) + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (
        f(x / WHITE_D65[0]),
        f(y / WHITE_D65[1]),
        f(z / WHITE_D65[2]),
    );
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

fn lab_to_srgb(lab: [f64; 3]) -> [u8; 3] {
    let fy = (lab[0] + 16.0) / 116.0;
    let fx = fy + lab[1] / 500.0;
    let fz = fy - lab[2] / 200.0;
    let finv = |t: f64| {
        if t > 6.0 / 29.0 {
            t * t * t
        } else {
            3.0 * (6.0f64 / 29.0).powi(2) * (t - 4.0 / 29.0)
        }
    };
    let (x, y, z) = (
        WHITE_D65[0] * finv(fx),
        WHITE_D65[1] * finv(fy),
        WHITE_D65[2] * finv(fz),
    );
    let lin = [
        3.2404542 * x - 1.5371385 * y - 0.4985314 * z,
        -0.9692660 * x + 1.8760108 * y + 0.0415560 * z,
        0.0556434 * x - 0.2040259 * y + 1.0572252 * z,
    ];
    lin.map(|v| {
        let v = v.clamp(0.0, 1.0);
        let s = if v <= 0.0031308 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    })
}

fn lab_to_msh(lab: [f64; 3]) -> [f64; 3] {
    let m = (lab[0] * lab[0] + lab[1] * lab[1] + lab[2] * lab[2]).sqrt();
    [m, (lab[0] / m).acos(), lab[2].atan2(lab[1])]
}

fn msh_to_lab(msh: [f64; 3]) -> [f64; 3] {
    let [m, s, h] = msh;
    [m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin()]
}

/// Moreland's hue spin for an unsaturated end, so the hue does not jump at the white point.
fn adjust_hue(msh: [f64; 3], m_unsat: f64) -> f64 {
    let [m, s, h] = msh;
    if m >= m_unsat {
        return h;
    }
    let spin = s * (m_unsat * m_unsat - m * m).sqrt() / (m * s.sin());
    if h > -std::f64::consts::FRAC_PI_3 {
        h + spin
    } else {
        h - spin
    }
}

fn msh_interpolate(c1: [f64; 3], c2: [f64; 3], t: f64) -> [f64; 3] {
    let (mut a, mut b, mut t) = (c1, c2, t);
    if a[1] > 0.05 && b[1] > 0.05 && (a[2] - b[2]).abs() > std::f64::consts::FRAC_PI_3 {
        // Distinct saturated ends: pass through a neutral midpoint.
        let mid = a[0].max(b[0]).max(88.0);
        if t < 0.5 {
            b = [mid, 0.0, 0.0];
            t *= 2.0;
        } else {
            a = [mid, 0.0, 0.0];
            t = 2.0 * t - 1.0;
        }
    }
    if a[1] < 0.05 && b[1] > 0.05 {
        a[2] = adjust_hue(b, a[0]);
    } else if b[1] < 0.05 && a[1] > 0.05 {
        b[2] = adjust_hue(a, b[0]);
    }
    [0, 1, 2].map(|k| (1.0 - t) * a[k] + t * b[k])
}

/// Matplotlib's viridis (van der Walt & Smith, CC0), its 256 entries rounded to 8-bit sRGB.
#[rustfmt::skip]
const VIRIDIS: [[u8; 3]; 256] = [
    [68, 1, 84], [68, 2, 86], [69, 4, 87], [69, 5, 89], [70, 7, 90], [70, 8, 92],
    [70, 10, 93], [70, 11, 94], [71, 13, 96], [71, 14, 97], [71, 16, 99], [71, 17, 100],
    [71, 19, 101], [72, 20, 103], [72, 22, 104], [72, 23, 105], [72, 24, 106], [72, 26, 108],
    [72, 27, 109], [72, 28, 110], [72, 29, 111], [72, 31, 112], [72, 32, 113], [72, 33, 115],
    [72, 35, 116], [72, 36, 117], [72, 37, 118], [72, 38, 119], [72, 40, 120], [72, 41, 121],
    [71, 42, 122], [71, 44, 122], [71, 45, 123], [71, 46, 124], [71, 47, 125], [70, 48, 126],
    [70, 50, 126], [70, 51, 127], [70, 52, 128], [69, 53, 129], [69, 55, 129], [69, 56, 130],
    [68, 57, 131], [68, 58, 131], [68, 59, 132], [67, 61, 132], [67, 62, 133], [66, 63, 133],
    [66, 64, 134], [66, 65, 134], [65, 66, 135], [65, 68, 135], [64, 69, 136], [64, 70, 136],
    [63, 71, 136], [63, 72, 137], [62, 73, 137], [62, 74, 137], [62, 76, 138], [61, 77, 138],
    [61, 78, 138], [60, 79, 138], [60, 80, 139], [59, 81, 139], [59, 82, 139], [58, 83, 139],
    [58, 84, 140], [57, 85, 140], [57, 86, 140], [56, 88, 140], [56, 89, 140], [55, 90, 140],
    [55, 91, 141], [54, 92, 141], [54, 93, 141], [53, 94, 141], [53, 95, 141], [52, 96, 141],
    [52, 97, 141], [51, 98, 141], [51, 99, 141], [50, 100, 142], [50, 101, 142], [49, 102, 142],
    [49, 103, 142], [49, 104, 142], [48, 105, 142], [48, 106, 142], [47, 107, 142], [47, 108, 142],
    [46, 109, 142], [46, 110, 142], [46, 111, 142], [45, 112, 142], [45, 113, 142], [44, 113, 142],
    [44, 114, 142], [44, 115, 142], [43, 116, 142], [43, 117, 142], [42, 118, 142], [42, 119, 142],
    [42, 120, 142], [41, 121, 142], [41, 122, 142], [41, 123, 142], [40, 124, 142], [40, 125, 142],
    [39, 126, 142], [39, 127, 142], [39, 128, 142], [38, 129, 142], [38, 130, 142], [38, 130, 142],
    [37, 131, 142], [37, 132, 142], [37, 133, 142], [36, 134, 142], [36, 135, 142], [35, 136, 142],
    [35, 137, 142], [35, 138, 141], [34, 139, 141], [34, 140, 141], [34, 141, 141], [33, 142, 141],
    [33, 143, 141], [33, 144, 141], [33, 145, 140], [32, 146, 140], [32, 146, 140], [32, 147, 140],
    [31, 148, 140], [31, 149, 139], [31, 150, 139], [31, 151, 139], [31, 152, 139], [31, 153, 138],
    [31, 154, 138], [30, 155, 138], [30, 156, 137], [30, 157, 137], [31, 158, 137], [31, 159, 136],
    [31, 160, 136], [31, 161, 136], [31, 161, 135], [31, 162, 135], [32, 163, 134], [32, 164, 134],
    [33, 165, 133], [33, 166, 133], [34, 167, 133], [34, 168, 132], [35, 169, 131], [36, 170, 131],
    [37, 171, 130], [37, 172, 130], [38, 173, 129], [39, 173, 129], [40, 174, 128], [41, 175, 127],
    [42, 176, 127], [44, 177, 126], [45, 178, 125], [46, 179, 124], [47, 180, 124], [49, 181, 123],
    [50, 182, 122], [52, 182, 121], [53, 183, 121], [55, 184, 120], [56, 185, 119], [58, 186, 118],
    [59, 187, 117], [61, 188, 116], [63, 188, 115], [64, 189, 114], [66, 190, 113], [68, 191, 112],
    [70, 192, 111], [72, 193, 110], [74, 193, 109], [76, 194, 108], [78, 195, 107], [80, 196, 106],
    [82, 197, 105], [84, 197, 104], [86, 198, 103], [88, 199, 101], [90, 200, 100], [92, 200, 99],
    [94, 201, 98], [96, 202, 96], [99, 203, 95], [101, 203, 94], [103, 204, 92], [105, 205, 91],
    [108, 205, 90], [110, 206, 88], [112, 207, 87], [115, 208, 86], [117, 208, 84], [119, 209, 83],
    [122, 209, 81], [124, 210, 80], [127, 211, 78], [129, 211, 77], [132, 212, 75], [134, 213, 73],
    [137, 213, 72], [139, 214, 70], [142, 214, 69], [144, 215, 67], [147, 215, 65], [149, 216, 64],
    [152, 216, 62], [155, 217, 60], [157, 217, 59], [160, 218, 57], [162, 218, 55], [165, 219, 54],
    [168, 219, 52], [170, 220, 50], [173, 220, 48], [176, 221, 47], [178, 221, 45], [181, 222, 43],
    [184, 222, 41], [186, 222, 40], [189, 223, 38], [192, 223, 37], [194, 223, 35], [197, 224, 33],
    [200, 224, 32], [202, 225, 31], [205, 225, 29], [208, 225, 28], [210, 226, 27], [213, 226, 26],
    [216, 226, 25], [218, 227, 25], [221, 227, 24], [223, 227, 24], [226, 228, 24], [229, 228, 25],
    [231, 228, 25], [234, 229, 26], [236, 229, 27], [239, 229, 28], [241, 229, 29], [244, 230, 30],
    [246, 230, 32], [248, 230, 33], [251, 231, 35], [253, 231, 37],
];
