//! Tests of the PNG figures (`nlos_cli::plot`) and EXR outputs (`nlos_cli::io::exr`).

mod common;

use std::f64::consts::PI;

use ndarray::Array2;
use nlos_cli::plot::*;
use nlos_core::math::rng::SplitMix64;

use common::TempDir;

/// Two Gaussians of width `sigma` at ±`a`: two auto terms and an oscillating cross term, the
/// classic signed Wigner map. Shape (n_nu, n_x), nu ascending with the row index.
fn wdf_like(nx: usize, nnu: usize) -> (Array2<f64>, Axis, Axis) {
    let (sigma, a) = (0.05, 0.15);
    let xs = Axis::from_centers("x (m)", -0.4, 0.4, nx);
    let nus = Axis::from_centers("ν (cycles/m)", -15.0, 15.0, nnu);
    let g = |x: f64, nu: f64| (-(x / sigma).powi(2) - (2.0 * PI * sigma * nu).powi(2)).exp();
    let w = Array2::from_shape_fn((nnu, nx), |(r, c)| {
        let x = -0.4 + 0.8 * c as f64 / (nx - 1) as f64;
        let nu = -15.0 + 30.0 * r as f64 / (nnu - 1) as f64;
        g(x - a, nu) + g(x + a, nu) + 2.0 * g(x, nu) * (4.0 * PI * a * nu).cos()
    });
    (w, xs, nus)
}

/// Every kind of figure written to a file (under a scratch directory) decodes as an 8-bit RGB
/// PNG with the drawn content: more than a handful of colours, and the log-scale profile plot
/// differs from the linear one.
#[test]
fn rendered_files_are_rgb8_pngs_with_content() {
    let tmp = TempDir::new("samples");
    let dir = tmp.0.as_path();
    let (w, xs, nus) = wdf_like(256, 201);
    let fig: Figure = Heatmap::new(w.view())
        .title("WDF of two Gaussians, z=0.500m")
        .x_axis(xs)
        .y_axis(nus)
        .origin(Origin::Lower)
        .colormap(Colormap::CoolWarm)
        .colorbar_label("W (a.u.)")
        .into();
    render_png(&fig, dir.join("wdf.png")).unwrap();

    let n = 64;
    let psf = Array2::from_shape_fn((n, n), |(r, c)| {
        let (x, y) = (c as f64 - 31.5, r as f64 - 31.5);
        let rho = (x * x + y * y).sqrt() * 0.4 + 1e-9;
        (rho.sin() / rho).powi(2) * 1e-6
    });
    let fig: Figure = Heatmap::new(psf.view())
        .title("PSF intensity (log)")
        .x_axis(Axis::from_centers("x (mm)", -31.5, 31.5, n))
        .y_axis(Axis::from_centers("y (mm)", -31.5, 31.5, n))
        .origin(Origin::Lower)
        .scale(Scale::Log { decades: 4.0 })
        .colorbar_label("I (W/m^2)")
        .into();
    render_png(&fig, dir.join("psf_log.png")).unwrap();

    let mut holes = Array2::from_shape_fn((30, 40), |(r, c)| {
        1e-12 * (r as f64 * 0.2).sin() * (c as f64 * 0.15).cos()
    });
    holes[[5, 7]] = f64::NAN;
    holes[[20, 30]] = f64::INFINITY;
    let fig: Figure = Heatmap::new(holes.view())
        .title("Tiny values, large ticks, two non-finite cells")
        .x_axis(Axis::new("x (m)", -2e-6, 2e-6))
        .y_axis(Axis::new("t (s)", 5e4, 0.0))
        .colormap(Colormap::CoolWarm)
        .colorbar_label("E (V/m)")
        .into();
    render_png(&fig, dir.join("units_nan.png")).unwrap();

    let small = Array2::from_shape_fn((3, 5), |(r, c)| (r * 5 + c) as f64);
    let fig: Figure = Heatmap::new(small.view())
        .title("A 3x5 array with index axes and a long title that must still be readable in full")
        .colormap(Colormap::Gray)
        .colorbar_label("value")
        .into();
    render_png(&fig, dir.join("small_index.png")).unwrap();

    let x: Vec<f64> = (0..400).map(|i| -0.02 + 0.04 * i as f64 / 399.0).collect();
    let sinc2 = |x: f64, w: f64| {
        let u = PI * x / w;
        if u == 0.0 { 1.0 } else { (u.sin() / u).powi(2) }
    };
    let plot = LinePlot::new("PSF profiles at lambda = 4 cm")
        .x_label("x (m)")
        .y_label("intensity (a.u.)")
        .series(Series::new(
            "z = 0.5 m",
            x.clone(),
            x.iter().map(|&v| sinc2(v, 0.004)).collect::<Vec<_>>(),
        ))
        .series(Series::new(
            "z = 1.0 m",
            x.clone(),
            x.iter().map(|&v| 0.8 * sinc2(v, 0.008)).collect::<Vec<_>>(),
        ))
        .series(Series::new(
            "samples",
            (0..9)
                .map(|i| -0.016 + 0.004 * i as f64)
                .collect::<Vec<_>>(),
            (0..9).map(|i| 0.1 * i as f64).collect::<Vec<_>>(),
        ));
    render_png(&Figure::from(plot.clone()), dir.join("profiles.png")).unwrap();
    render_png(&Figure::from(plot.log_y(4.0)), dir.join("profiles_log.png")).unwrap();

    let mut decoded = Vec::new();
    for name in [
        "wdf.png",
        "psf_log.png",
        "units_nan.png",
        "small_index.png",
        "profiles.png",
        "profiles_log.png",
    ] {
        let png = Png::decode(&std::fs::read(dir.join(name)).unwrap());
        assert_eq!(png.color, png::ColorType::Rgb, "{name}");
        assert_eq!(png.depth, png::BitDepth::Eight, "{name}");
        assert_eq!(png.rgb.len(), 3 * png.width * png.height, "{name}");
        assert!(
            png.width >= 200 && png.height >= 150,
            "{name}: {}x{}",
            png.width,
            png.height
        );
        let colours: std::collections::HashSet<&[u8]> = png.rgb.chunks_exact(3).collect();
        // Background, text, axes and at least a few data colours.
        assert!(colours.len() >= 8, "{name}: {} colours", colours.len());
        decoded.push(png.rgb);
    }
    assert_ne!(
        decoded[4], decoded[5],
        "the log-scale plot equals the linear one"
    );
}

// ---------------------------------------------------------------------------------------------
// Helpers.

/// A decoded PNG: colour type, bit depth, size and RGB bytes.
struct Png {
    color: png::ColorType,
    depth: png::BitDepth,
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Png {
    fn decode(bytes: &[u8]) -> Png {
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().expect("PNG header");
        let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
        let info = reader.next_frame(&mut buf).expect("PNG frame");
        buf.truncate(info.buffer_size());
        Png {
            color: info.color_type,
            depth: info.bit_depth,
            width: info.width as usize,
            height: info.height as usize,
            rgb: buf,
        }
    }

    fn at(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Non-white pixels in a rectangle.
    fn ink(&self, r: Rect) -> usize {
        let mut n = 0;
        for y in r.y..(r.y + r.height).min(self.height) {
            for x in r.x..(r.x + r.width).min(self.width) {
                if self.at(x, y) != [255, 255, 255] {
                    n += 1;
                }
            }
        }
        n
    }
}

fn render(fig: impl Into<Figure<'static>>) -> (Png, FigureLayout) {
    let fig = fig.into();
    let layout = fig.layout().expect("layout");
    (Png::decode(&to_png_bytes(&fig).expect("render")), layout)
}

fn render_view(fig: &Figure<'_>) -> (Png, FigureLayout) {
    let layout = fig.layout().expect("layout");
    (Png::decode(&to_png_bytes(fig).expect("render")), layout)
}

/// Relative luminance (linear-light Y of sRGB, Rec. 709 weights).
fn luminance(c: [u8; 3]) -> f64 {
    let lin = c.map(|v| {
        let v = v as f64 / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    });
    0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
}

/// CIE L* from relative luminance.
fn lightness(c: [u8; 3]) -> f64 {
    let y = luminance(c);
    if y > (6.0f64 / 29.0).powi(3) {
        116.0 * y.cbrt() - 16.0
    } else {
        y * (29.0f64 / 3.0).powi(3)
    }
}

/// Screen pixel (centre of) data cell (r, c) of an `ny x nx` heatmap, per the documented mapping.
fn cell_pixel(
    l: &FigureLayout,
    ny: usize,
    nx: usize,
    r: usize,
    c: usize,
    lower: bool,
) -> (usize, usize) {
    let p = l.plot;
    let x = p.x + ((c as f64 + 0.5) * p.width as f64 / nx as f64) as usize;
    let rr = if lower { ny - 1 - r } else { r };
    let y = p.y + ((rr as f64 + 0.5) * p.height as f64 / ny as f64) as usize;
    (x, y)
}

// ---------------------------------------------------------------------------------------------
// Heatmaps.

#[test]
fn png_is_rgb8_and_sizes_follow_the_rules() {
    let mut rng = SplitMix64::new(0x5eed_0001);
    for (ny, nx) in [(3, 5), (37, 53), (700, 900), (1500, 1200), (2, 1000)] {
        let a = Array2::from_shape_fn((ny, nx), |_| rng.unit());
        let (png, l) = render_view(&Heatmap::new(a.view()).title("random").into());
        println!(
            "data {ny}x{nx} -> plot {}x{} px, canvas {}x{} px",
            l.plot.height, l.plot.width, png.height, png.width
        );
        assert_eq!(png.color, png::ColorType::Rgb);
        assert_eq!(png.depth, png::BitDepth::Eight);
        assert_eq!((png.width, png.height), (l.width, l.height));
        assert_eq!(png.rgb.len(), 3 * png.width * png.height);
        let long = l.plot.width.max(l.plot.height);
        assert!(long <= MAX_PLOT_SIDE, "plot side {long} > {MAX_PLOT_SIDE}");
        assert!(
            long >= UPSCALE_TARGET / 2,
            "plot side {long} too small to read"
        );
        assert!(l.plot.width.min(l.plot.height) >= MIN_PLOT_SIDE);
        if nx.max(ny) <= UPSCALE_TARGET {
            // Integer nearest-neighbour factor: every data cell gets the same number of pixels.
            assert_eq!(l.plot.width % nx, 0);
            assert_eq!(l.plot.height % ny, 0);
        }
    }
}

#[test]
fn viridis_colorbar_luminance_is_monotonic() {
    // Viridis' float table is strictly monotonic in luminance; rounding it to 8 bits makes two
    // neighbouring entries dip by up to 3e-4. Half the luminance step of one 8-bit green level
    // at mid-grey is about 1.3e-3, so a rise above 1e-3 would be a real defect.
    const QUANT_TOL: f64 = 1e-3;
    let a = Array2::from_shape_fn((40, 60), |(r, c)| (r * c) as f64);
    let (png, l) = render(
        Heatmap::new(a.view())
            .colorbar_label("I (a.u.)")
            .into_static(),
    );
    let bar = l.colorbar.expect("heatmaps have a colour bar");
    let x = bar.x + bar.width / 2;
    let lum: Vec<f64> = (0..bar.height)
        .map(|r| luminance(png.at(x, bar.y + r)))
        .collect();
    // Top is the maximum: luminance must not increase going down.
    let worst = lum
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::NEG_INFINITY, f64::max);
    println!(
        "colour bar {} rows: luminance top {:.4}, bottom {:.4}, largest downward rise {worst:.2e}",
        bar.height,
        lum[0],
        lum[lum.len() - 1]
    );
    assert!(
        worst <= QUANT_TOL,
        "luminance rises by {worst} going down the bar"
    );
    // Rows a few table entries apart are strictly ordered.
    let stride = 3 * bar.height / 256 + 1;
    for r in 0..bar.height - stride {
        assert!(lum[r] > lum[r + stride], "rows {r} and {}", r + stride);
    }
    assert!(
        lum[0] - lum[lum.len() - 1] > 0.5,
        "bar should span dark to light"
    );
    // The bar shows the documented t of each row.
    for r in [0, bar.height / 3, bar.height - 1] {
        let t = 1.0 - (r as f64 + 0.5) / bar.height as f64;
        assert_eq!(
            png.at(x, bar.y + r),
            Colormap::Viridis.rgb(t),
            "bar row {r}"
        );
    }
}

/// Lets `render` take heatmaps over locally owned arrays by leaking them (tests only).
trait IntoStatic {
    fn into_static(self) -> Figure<'static>;
}

impl IntoStatic for Heatmap<'_> {
    fn into_static(self) -> Figure<'static> {
        let owned: &'static Array2<f64> = Box::leak(Box::new(self.data.to_owned()));
        Figure::Heatmap(Heatmap {
            data: owned.view(),
            ..self
        })
    }
}

#[test]
fn ramp_pixel_has_the_colormap_colour() {
    let (ny, nx) = (20, 50);
    let ramp = Array2::from_shape_fn((ny, nx), |(_, c)| c as f64);
    for cmap in [Colormap::Viridis, Colormap::Gray] {
        let fig: Figure = Heatmap::new(ramp.view()).colormap(cmap).into();
        let (png, l) = render_view(&fig);
        for (r, c) in [(7, 31), (0, 0), (ny - 1, nx - 1), (10, 12)] {
            let (x, y) = cell_pixel(&l, ny, nx, r, c, false);
            // Auto range is [0, nx - 1].
            let want = cmap.rgb(c as f64 / (nx - 1) as f64);
            println!(
                "{cmap:?} cell ({r}, {c}) at pixel ({x}, {y}): {:?}, want {want:?}",
                png.at(x, y)
            );
            assert_eq!(png.at(x, y), want);
        }
    }
    // A fixed range: values outside clamp to the end colours.
    let fig: Figure = Heatmap::new(ramp.view())
        .range(ColorRange::Fixed {
            min: 10.0,
            max: 20.0,
        })
        .into();
    let (png, l) = render_view(&fig);
    for (c, t) in [(15, 0.5), (5, 0.0), (40, 1.0)] {
        let (x, y) = cell_pixel(&l, ny, nx, 3, c, false);
        assert_eq!(png.at(x, y), Colormap::Viridis.rgb(t), "column {c}");
    }
}

#[test]
fn orientation_follows_origin() {
    let (ny, nx) = (30, 40);
    let mut a = Array2::<f64>::zeros((ny, nx));
    // Bright top-right corner in data: row 0, last column.
    a[[0, nx - 1]] = 1.0;
    let white = Colormap::Gray.rgb(1.0);
    let black = Colormap::Gray.rgb(0.0);
    for origin in [Origin::Upper, Origin::Lower] {
        let fig: Figure = Heatmap::new(a.view())
            .colormap(Colormap::Gray)
            .origin(origin)
            .into();
        let (png, l) = render_view(&fig);
        let p = l.plot;
        let (right, top, bottom) = (p.x + p.width - 2, p.y + 1, p.y + p.height - 2);
        let (at_top, at_bottom) = (png.at(right, top), png.at(right, bottom));
        println!("{origin:?}: top-right {at_top:?}, bottom-right {at_bottom:?}");
        match origin {
            Origin::Upper => assert_eq!((at_top, at_bottom), (white, black)),
            Origin::Lower => assert_eq!((at_top, at_bottom), (black, white)),
        }
        // Columns never flip: the left side stays dark.
        assert_eq!(png.at(p.x + 1, top), black);
        assert_eq!(png.at(p.x + 1, bottom), black);
    }
}

#[test]
fn text_is_drawn_and_title_changes_pixels() {
    let a = Array2::from_shape_fn((16, 16), |(r, c)| (r + c) as f64);
    let fig = |title: &str| -> Figure<'_> {
        Heatmap::new(a.view())
            .title(title.to_string())
            .x_axis(Axis::new("x (m)", -0.5, 0.5))
            .y_axis(Axis::new("nu (cycles/m)", -20.0, 20.0))
            .colorbar_label("W (a.u.)")
            .into()
    };
    let (with_a, l) = render_view(&fig("Title A"));
    let (with_b, lb) = render_view(&fig("Title B"));
    let (empty, _) = render_view(&fig(""));
    assert_eq!(l, lb, "same-length titles give the same layout");
    let title_ink = with_a.ink(l.title);
    let left_margin = Rect {
        x: 0,
        y: l.plot.y,
        width: l.plot.x - 1,
        height: l.plot.height,
    };
    let below = Rect {
        x: l.plot.x,
        y: l.plot.y + l.plot.height + 1,
        width: l.plot.width,
        height: l.height - l.plot.y - l.plot.height - 1,
    };
    let bar = l.colorbar.unwrap();
    let right_of_bar = Rect {
        x: bar.x + bar.width + 1,
        y: bar.y,
        width: l.width - bar.x - bar.width - 1,
        height: bar.height,
    };
    println!(
        "ink pixels: title {title_ink}, y ticks+label {}, x ticks+label {}, colour bar ticks+label {}, empty-title band {}",
        with_a.ink(left_margin),
        with_a.ink(below),
        with_a.ink(right_of_bar),
        empty.ink(l.title)
    );
    assert!(title_ink > 50, "title glyphs should be drawn");
    assert!(
        with_a.ink(left_margin) > 100,
        "y tick labels and the y label"
    );
    assert!(with_a.ink(below) > 100, "x tick labels and the x label");
    assert!(with_a.ink(right_of_bar) > 100, "colour bar ticks and label");
    assert_eq!(empty.ink(l.title), 0, "no title, no ink in its band");
    // Changing one title letter changes pixels there and nowhere else.
    let mut changed = 0;
    for y in 0..with_a.height {
        for x in 0..with_a.width {
            if with_a.at(x, y) != with_b.at(x, y) {
                changed += 1;
                assert!(
                    y >= l.title.y && y < l.title.y + l.title.height,
                    "pixel ({x}, {y}) outside the title band changed"
                );
            }
        }
    }
    println!("title 'A' -> 'B' changed {changed} pixels");
    assert!(changed > 0);
    // Greek letters are written as words: same pixels as the spelled-out label.
    let greek: Figure = Heatmap::new(a.view())
        .y_axis(Axis::new("ν (cycles/m)", -20.0, 20.0))
        .into();
    let word: Figure = Heatmap::new(a.view())
        .y_axis(Axis::new("nu (cycles/m)", -20.0, 20.0))
        .into();
    assert_eq!(to_png_bytes(&greek).unwrap(), to_png_bytes(&word).unwrap());
}

#[test]
fn constant_image_renders() {
    for (v, cmap, scale) in [
        (3.5, Colormap::Viridis, Scale::Linear),
        (0.0, Colormap::Viridis, Scale::Linear),
        (0.0, Colormap::CoolWarm, Scale::Linear),
        (-2.0, Colormap::CoolWarm, Scale::Linear),
        (1e-9, Colormap::Gray, Scale::Log { decades: 3.0 }),
    ] {
        let a = Array2::from_elem((10, 12), v);
        let fig: Figure = Heatmap::new(a.view()).colormap(cmap).scale(scale).into();
        let (png, l) = render_view(&fig);
        let p = l.plot;
        let first = png.at(p.x, p.y);
        let uniform =
            (p.y..p.y + p.height).all(|y| (p.x..p.x + p.width).all(|x| png.at(x, y) == first));
        println!("constant {v} on {cmap:?} {scale:?}: colour {first:?}");
        assert!(uniform, "a constant image is one colour");
        match (cmap.is_diverging(), scale) {
            // Linear sequential: the value sits mid-range.
            (false, Scale::Linear) => assert_eq!(first, cmap.rgb(0.5)),
            // Diverging: limits ±|v| (or ±1 for 0).
            (true, _) if v == 0.0 => assert_eq!(first, cmap.center_rgb()),
            (true, _) => assert_eq!(first, cmap.rgb(if v > 0.0 { 1.0 } else { 0.0 })),
            // Log: the maximum is the top colour.
            (false, Scale::Log { .. }) => assert_eq!(first, cmap.rgb(1.0)),
        }
    }
}

#[test]
fn all_nonfinite_is_an_error_and_leaves_files_alone() {
    let dir = TempDir::new("nan");
    let nan = Array2::from_elem((8, 8), f64::NAN);
    let mut mixed = Array2::from_elem((8, 8), f64::INFINITY);
    mixed[[0, 0]] = f64::NAN;
    for a in [&nan, &mixed] {
        let fig: Figure = Heatmap::new(a.view()).title("bad").into();
        let fresh = dir.0.join("fresh.png");
        let err = render_png(&fig, &fresh).unwrap_err();
        println!("{err}");
        assert!(
            matches!(err, RenderError::NoFiniteData { count: 64, .. }),
            "{err:?}"
        );
        assert!(err.to_string().contains("non-finite"));
        assert!(!fresh.exists(), "nothing is created on error");
        let existing = dir.0.join("existing.png");
        std::fs::write(&existing, b"keep me").unwrap();
        assert!(render_png(&fig, &existing).is_err());
        assert_eq!(std::fs::read(&existing).unwrap(), b"keep me");
    }
    assert_eq!(
        std::fs::read_dir(&dir.0).unwrap().count(),
        1,
        "no temp files left behind"
    );
}

#[test]
fn nonfinite_pixels_get_the_nan_colour() {
    let (ny, nx) = (12, 16);
    let mut a = Array2::from_shape_fn((ny, nx), |(r, c)| (r * nx + c) as f64);
    a[[3, 5]] = f64::NAN;
    a[[8, 9]] = f64::NEG_INFINITY;
    for cmap in [Colormap::Viridis, Colormap::CoolWarm, Colormap::Gray] {
        let fig: Figure = Heatmap::new(a.view()).colormap(cmap).into();
        let (png, l) = render_view(&fig);
        let nan = cmap.nan_rgb();
        for (r, c) in [(3, 5), (8, 9)] {
            let (x, y) = cell_pixel(&l, ny, nx, r, c, false);
            assert_eq!(png.at(x, y), nan, "{cmap:?} cell ({r}, {c})");
        }
        let (x, y) = cell_pixel(&l, ny, nx, 4, 5, false);
        assert_ne!(png.at(x, y), nan);
        // The NaN colour does not occur in the map itself.
        assert!(
            (0..=1000).all(|k| cmap.rgb(k as f64 / 1000.0) != nan),
            "{cmap:?}"
        );
    }
}

#[test]
fn downscaling_averages_boxes() {
    // A 1-pixel checkerboard at twice the maximum size: every 2x2 box averages to 0.5, which
    // nearest-neighbour sampling would never produce.
    let n = 2 * MAX_PLOT_SIDE;
    let a = Array2::from_shape_fn((n, n), |(r, c)| ((r + c) % 2) as f64);
    let fig: Figure = Heatmap::new(a.view()).colormap(Colormap::Gray).into();
    let (png, l) = render_view(&fig);
    assert_eq!(
        (l.plot.width, l.plot.height),
        (MAX_PLOT_SIDE, MAX_PLOT_SIDE)
    );
    let want = Colormap::Gray.rgb(0.5);
    let p = l.plot;
    let off = (p.y..p.y + p.height)
        .flat_map(|y| (p.x..p.x + p.width).map(move |x| (x, y)))
        .filter(|&(x, y)| png.at(x, y) != want)
        .count();
    println!(
        "{n}x{n} checkerboard -> {}x{} plot, {off} pixels differ from mid-grey",
        p.width, p.height
    );
    assert_eq!(off, 0);
    // A single NaN sample marks its box, never averaged away.
    let mut b = Array2::<f64>::ones((n, n));
    b[[n / 2, n / 2]] = f64::NAN;
    let fig: Figure = Heatmap::new(b.view()).colormap(Colormap::Gray).into();
    let (png, l) = render_view(&fig);
    let p = l.plot;
    let marked = (p.y..p.y + p.height)
        .flat_map(|y| (p.x..p.x + p.width).map(move |x| (x, y)))
        .filter(|&(x, y)| png.at(x, y) == Colormap::Gray.nan_rgb())
        .count();
    assert_eq!(marked, 1);
}

#[test]
fn diverging_map_is_centred_and_symmetric() {
    // Tolerance on the L* of mirrored colours: Moreland's end points match in lightness to
    // about 1 L* unit, plus 8-bit quantisation (~0.5 L*).
    const LSTAR_TOL: f64 = 2.0;
    // The centre is neutral grey up to 8-bit rounding.
    const CENTRE_CHROMA_TOL: u8 = 2;
    let cmap = Colormap::CoolWarm;
    let centre = cmap.center_rgb();
    let spread = centre.iter().max().unwrap() - centre.iter().min().unwrap();
    println!(
        "cool-warm centre {centre:?} (L* {:.1}), ends {:?} / {:?}",
        lightness(centre),
        cmap.rgb(0.0),
        cmap.rgb(1.0)
    );
    assert!(spread <= CENTRE_CHROMA_TOL, "centre {centre:?} is not grey");
    let mut worst: f64 = 0.0;
    for k in 0..=256 {
        let d = k as f64 / 512.0;
        let (lo, hi) = (cmap.rgb(0.5 - d), cmap.rgb(0.5 + d));
        worst = worst.max((lightness(lo) - lightness(hi)).abs());
        if k > 0 {
            assert!(
                lo[2] > lo[0] && hi[0] > hi[2],
                "blue below, red above the centre at d = {d}"
            );
        }
    }
    println!("largest L* mismatch of mirrored colours: {worst:.2}");
    assert!(worst <= LSTAR_TOL);

    // Skewed data: limits are ±max|v|, so 0 still gets the centre colour.
    let nx = 41;
    let a = Array2::from_shape_fn((9, nx), |(_, c)| -1.0 + 4.0 * c as f64 / (nx - 1) as f64);
    let zero_col = 10; // -1 + 4 * 10 / 40 = 0
    assert_eq!(a[[0, zero_col]], 0.0);
    let fig: Figure = Heatmap::new(a.view()).colormap(cmap).into();
    let (png, l) = render_view(&fig);
    let (x, y) = cell_pixel(&l, 9, nx, 4, zero_col, false);
    assert_eq!(png.at(x, y), centre);
    let (x, y) = cell_pixel(&l, 9, nx, 4, nx - 1, false);
    assert_eq!(
        png.at(x, y),
        cmap.rgb(1.0),
        "the maximum |v| is the end colour"
    );
    // v = -1 maps to t = (−1 + 3) / 6 = 1/3.
    let (x, y) = cell_pixel(&l, 9, nx, 4, 0, false);
    assert_eq!(png.at(x, y), cmap.rgb(1.0 / 3.0));
}

#[test]
fn heatmap_errors_are_clear() {
    let empty = Array2::<f64>::zeros((0, 5));
    let ok = Array2::from_shape_fn((4, 4), |(r, c)| (r + c) as f64);
    let neg = Array2::from_elem((4, 4), -1.0);
    let cases: Vec<(Figure, &str)> = vec![
        (Heatmap::new(empty.view()).into(), "empty"),
        (
            Heatmap::new(ok.view())
                .x_axis(Axis::new("x (m)", 1.0, 1.0))
                .into(),
            "must be finite and differ",
        ),
        (
            Heatmap::new(ok.view())
                .y_axis(Axis::new("y (m)", 0.0, f64::NAN))
                .into(),
            "must be finite and differ",
        ),
        (
            Heatmap::new(ok.view())
                .range(ColorRange::Fixed { min: 2.0, max: 1.0 })
                .into(),
            "min < max",
        ),
        (
            Heatmap::new(ok.view())
                .scale(Scale::Log { decades: 3.0 })
                .range(ColorRange::Fixed { min: 0.0, max: 1.0 })
                .into(),
            "0 < min",
        ),
        (
            Heatmap::new(ok.view())
                .scale(Scale::Log { decades: 0.0 })
                .into(),
            "decades",
        ),
        (
            Heatmap::new(ok.view())
                .scale(Scale::Log { decades: 3.0 })
                .colormap(Colormap::CoolWarm)
                .into(),
            "diverging",
        ),
        (
            Heatmap::new(neg.view())
                .scale(Scale::Log { decades: 3.0 })
                .into(),
            "> 0",
        ),
    ];
    for (fig, needle) in cases {
        let err = to_png_bytes(&fig).unwrap_err();
        println!("{err}");
        assert!(
            err.to_string().contains(needle),
            "`{err}` should mention `{needle}`"
        );
        assert!(fig.layout().is_err());
    }
}

#[test]
fn log_scale_floor_and_descending_axes() {
    // Values 10^-6 .. 1 with a 3-decade floor: everything below 1e-3 is the bottom colour.
    let nx = 7;
    let a = Array2::from_shape_fn((3, nx), |(_, c)| 10f64.powi(c as i32 - 6));
    let fig: Figure = Heatmap::new(a.view())
        .scale(Scale::Log { decades: 3.0 })
        .into();
    let (png, l) = render_view(&fig);
    for c in 0..nx {
        let (x, y) = cell_pixel(&l, 3, nx, 1, c, false);
        let t = ((c as f64 - 6.0 + 3.0) / 3.0).max(0.0);
        assert_eq!(
            png.at(x, y),
            Colormap::Viridis.rgb(t),
            "column {c}: 1e{}",
            c as i32 - 6
        );
    }
    // A descending axis renders too (start > stop).
    let fig: Figure = Heatmap::new(a.view())
        .y_axis(Axis::new("y (m)", 1.0, -1.0))
        .into();
    assert!(to_png_bytes(&fig).is_ok());
}

// ---------------------------------------------------------------------------------------------
// Line plots.

fn has_colour(png: &Png, r: Rect, c: [u8; 3]) -> usize {
    (r.y..r.y + r.height)
        .flat_map(|y| (r.x..r.x + r.width).map(move |x| (x, y)))
        .filter(|&(x, y)| png.at(x, y) == c)
        .count()
}

#[test]
fn line_plot_draws_series_and_legend() {
    let x: Vec<f64> = (0..200).map(|i| i as f64 * 0.01).collect();
    let y1: Vec<f64> = x.iter().map(|&v| (2.0 * PI * v).sin()).collect();
    let y2: Vec<f64> = x.iter().map(|&v| 0.5 * (2.0 * PI * v).cos()).collect();
    let plot = LinePlot::new("profiles")
        .x_label("x (m)")
        .y_label("I (a.u.)")
        .series(Series::new("sin", x.clone(), y1))
        .series(Series::new("cos", x.clone(), y2));
    let (png, l) = render(plot);
    assert_eq!(png.color, png::ColorType::Rgb);
    assert_eq!((png.width, png.height), (l.width, l.height));
    assert_eq!(
        (l.plot.width, l.plot.height),
        (LINE_PLOT_WIDTH, LINE_PLOT_HEIGHT)
    );
    let legend = l.legend.expect("line plots have a legend");
    // Okabe-Ito blue and vermillion, the first two series colours, at full coverage.
    let (blue, red) = ([0, 114, 178], [213, 94, 0]);
    let (nb, nr) = (
        has_colour(&png, l.plot, blue),
        has_colour(&png, l.plot, red),
    );
    println!(
        "series pixels: blue {nb}, vermillion {nr}; legend {legend:?}; legend ink {}",
        png.ink(legend)
    );
    assert!(nb > 300 && nr > 300, "both curves drawn");
    assert!(has_colour(&png, legend, blue) > 0 && has_colour(&png, legend, red) > 0);
    assert!(png.ink(legend) > 200, "legend names drawn");
    // sin(2 pi x) peaks at x = 0.25: the blue curve reaches its top there, near the plot top.
    let col = l.plot.x + (0.25 / 1.99 * l.plot.width as f64) as usize;
    let top_blue = (l.plot.y..l.plot.y + l.plot.height)
        .find(|&y| png.at(col, y) == blue)
        .unwrap();
    let frac = (top_blue - l.plot.y) as f64 / l.plot.height as f64;
    println!(
        "sin peak drawn at {:.3} of the plot height from the top",
        frac
    );
    // The 5 % y margin puts the maximum at 0.05 / 1.1 of the height.
    assert!((frac - 0.05 / 1.1).abs() < 0.01);
}

#[test]
fn line_plot_log_y_and_breaks() {
    let x: Vec<f64> = (0..100).map(|i| i as f64).collect();
    let mut y: Vec<f64> = x.iter().map(|&v| (-v / 10.0).exp()).collect();
    y[50] = f64::NAN; // breaks the line
    y[60] = 0.0; // clipped to the floor on a log axis
    let plot = LinePlot::new("decay")
        .x_label("t (s)")
        .y_label("I")
        .series(Series::new("exp", x, y))
        .log_y(3.0);
    let (png, l) = render(plot);
    let blue = [0, 114, 178];
    assert!(has_colour(&png, l.plot, blue) > 100);
    // Tick labels on a log axis and the x label: ink left of and below the plot.
    assert!(
        png.ink(Rect {
            x: 0,
            y: l.plot.y,
            width: l.plot.x - 1,
            height: l.plot.height
        }) > 100
    );
}

#[test]
fn line_plot_errors_are_clear() {
    let cases: Vec<(LinePlot, &str)> = vec![
        (LinePlot::new("none"), "no series"),
        (
            LinePlot::new("p").series(Series::new("empty", vec![], vec![])),
            "no points",
        ),
        (
            LinePlot::new("p").series(Series::new("short", vec![1.0, 2.0], vec![1.0])),
            "must match",
        ),
        (
            LinePlot::new("p").series(Series::new("nan", vec![1.0, 2.0], vec![f64::NAN, f64::NAN])),
            "non-finite",
        ),
        (
            LinePlot::new("p")
                .series(Series::new("neg", vec![1.0, 2.0], vec![-1.0, 0.0]))
                .log_y(3.0),
            "> 0",
        ),
        (
            LinePlot::new("p")
                .series(Series::new("s", vec![1.0, 2.0], vec![1.0, 2.0]))
                .x_range(3.0, 3.0),
            "min < max",
        ),
    ];
    for (plot, needle) in cases {
        let err = to_png_bytes(&plot.into()).unwrap_err();
        println!("{err}");
        assert!(
            err.to_string().contains(needle),
            "`{err}` should mention `{needle}`"
        );
    }
    // Many series: the legend stays bounded.
    let many = (0..30).fold(LinePlot::new("many"), |p, k| {
        p.series(Series::new(
            format!("s{k}"),
            vec![0.0, 1.0],
            vec![k as f64, k as f64 + 1.0],
        ))
    });
    let (png, l) = render(many);
    let legend = l.legend.unwrap();
    println!(
        "30 series: legend {}x{} px, canvas {}x{}",
        legend.width, legend.height, png.width, png.height
    );
    assert!(legend.height < 30 * 22, "legend is capped");
    assert!(png.ink(legend) > 0);
    // A single point and a constant series still render.
    for s in [
        Series::new("one", vec![1.0], vec![2.0]),
        Series::new("flat", vec![0.0, 1.0, 2.0], vec![5.0; 3]),
    ] {
        assert!(to_png_bytes(&LinePlot::new("p").series(s).into()).is_ok());
    }
}

// ---------------------------------------------------------------------------------------------
// EXR.

mod exr {
    use super::*;
    use nlos_cli::io::exr::*;

    fn bits(a: &Array2<f32>) -> Vec<u32> {
        a.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn layers_round_trip_bit_for_bit_with_names() {
        let dir = TempDir::new("exr");
        let mut rng = SplitMix64::new(0x5eed_0e72);
        let (w, h) = (37, 23);
        let mut layers: Vec<(String, Array2<f32>)> = (0..4)
            .map(|k| {
                let name = format!("z={:.3}m", 0.5 + 0.25 * k as f64);
                let a = Array2::from_shape_fn((h, w), |_| ((rng.unit() - 0.5) * 1e3) as f32);
                (name, a)
            })
            .collect();
        // NaN and infinities are refused (a result holding them is never written), and
        // nothing is left behind.
        for bad in [
            f32::from_bits(0x7fc0_1234),
            f32::INFINITY,
            f32::NEG_INFINITY,
        ] {
            let mut l = layers.clone();
            l[2].1[[1, 2]] = bad;
            let views: Vec<(String, _)> = l.iter().map(|(n, a)| (n.clone(), a.view())).collect();
            let p = dir.0.join("bad.exr");
            let e = write_exr_layers(&p, w, h, &views).unwrap_err().to_string();
            assert!(e.contains("non-finite") && e.contains("z=1.000m"), "{e}");
            assert!(!p.exists());
        }
        // Finite specials survive bit for bit: -0, subnormals, the largest f32.
        let specials = [-0.0, f32::MIN_POSITIVE / 8.0, f32::MAX, -f32::MAX];
        for (i, &v) in specials.iter().enumerate() {
            layers[1].1[[0, i]] = v;
        }
        let views: Vec<(String, _)> = layers.iter().map(|(n, a)| (n.clone(), a.view())).collect();
        let path = dir.0.join("volume.exr");
        write_exr_layers(&path, w, h, &views).unwrap();
        let back = read_exr_layers(&path).unwrap();
        println!(
            "wrote {} layers of {w}x{h}: {} bytes",
            layers.len(),
            std::fs::metadata(&path).unwrap().len()
        );
        assert_eq!(back.len(), layers.len());
        for ((name, a), (bname, b)) in layers.iter().zip(&back) {
            assert_eq!(name, bname, "layer names and order are kept");
            assert_eq!(b.dim(), (h, w));
            assert_eq!(bits(a), bits(b), "layer {name} differs");
        }

        let img = Array2::from_shape_fn((5, 9), |(r, c)| (r * 9 + c) as f32 - 20.5);
        let single = dir.0.join("single.exr");
        write_exr_image(&single, img.view()).unwrap();
        let back = read_exr_layers(&single).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].0, "");
        assert_eq!(bits(&back[0].1), bits(&img));
    }

    #[test]
    fn bad_exr_inputs_are_errors() {
        let dir = TempDir::new("exr-bad");
        let a = Array2::<f32>::zeros((4, 6));
        let b = Array2::<f32>::zeros((6, 4));
        let existing = dir.0.join("existing.exr");
        std::fs::write(&existing, b"keep me").unwrap();
        type Layers<'a> = Vec<(String, ndarray::ArrayView2<'a, f32>)>;
        let cases: Vec<(usize, usize, Layers, &str)> = vec![
            (6, 4, vec![], "at least one layer"),
            (
                6,
                4,
                vec![("a".into(), a.view()), ("b".into(), b.view())],
                "shape",
            ),
            (
                6,
                4,
                vec![("a".into(), a.view()), ("a".into(), a.view())],
                "unique",
            ),
            (6, 4, vec![("".into(), a.view())], "empty"),
            (6, 4, vec![("z=1µm€".into(), a.view())], "Latin-1"),
            (0, 4, vec![("a".into(), a.view())], "invalid"),
        ];
        for (w, h, layers, needle) in cases {
            let err = write_exr_layers(&existing, w, h, &layers).unwrap_err();
            println!("{err}");
            assert!(
                err.to_string().contains(needle),
                "`{err}` should mention `{needle}`"
            );
            assert_eq!(std::fs::read(&existing).unwrap(), b"keep me");
        }
        assert!(write_exr_image(dir.0.join("e.exr"), Array2::<f32>::zeros((0, 3)).view()).is_err());
        let err = read_exr_layers(&existing).unwrap_err();
        println!("{err}");
        assert!(matches!(err, ExrError::Decode { .. }), "{err:?}");
        let err = read_exr_layers(dir.0.join("missing.exr")).unwrap_err();
        assert!(matches!(err, ExrError::Io { .. }), "{err:?}");
    }
}
