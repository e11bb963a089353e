//! `nlos fresnel-error`: the Fresnel focusing error against the RSD reference (paper section 3.3,
//! [`nlos_core::analysis::focus_error`]).

use std::time::Instant;

use anyhow::{Context, Result, bail};
use nlos_core::Complex64;
use nlos_core::analysis::aperture::Wall;
use nlos_core::analysis::focus_error::{FocusErrorCase, focus_error};
use nlos_core::analysis::illumination::Illumination;
use nlos_core::analysis::psf::PsfSetup;
use serde::Serialize;

use crate::args::{FresnelErrorArgs, IlluminationArg};
use crate::commands::wall::{
    ApertureSpec, FOCUS_NOTE, FocusReport, GridReport, WallReport, focus_report, parse_target,
    parse_tuple, positive, target_window, wall_from_args, wall_report, write_exr,
};
use crate::figures::{self, MapStyle};
use crate::report::{check_outputs, write_json};
use crate::term;

#[derive(Debug, Serialize)]
struct FresnelReport {
    command: &'static str,
    version: &'static str,
    wavelength_m: f64,
    wall: WallReport,
    target_x_m: f64,
    target_y_m: f64,
    target_z_m: f64,
    focus_depth_m: f64,
    window: GridReport,
    /// The Fresnel kernel α(z) e^{jkρ²/(2z)}, α = e^{jkz}/z (see `nlos_core::analysis::illumination`).
    fresnel_kernel: &'static str,
    confocal: FocusReport,
    non_confocal: FocusReport,
    drawn_illumination: &'static str,
    note: &'static str,
    wall_time_s: f64,
    files: Vec<String>,
}

/// Runs `nlos fresnel-error`.
pub fn run_fresnel_error(args: &FresnelErrorArgs) -> Result<()> {
    let wall = wall_from_args(&args.wall)?;
    let ap = ApertureSpec::from_args(&args.aperture, &wall)?;
    let target = parse_target(&args.target)?;
    if args.illumination == IlluminationArg::Uniform {
        bail!("invalid --illumination: fresnel-error compares confocal and non-confocal");
    }
    let zf = match args.focus_depth {
        Some(z) => positive("focus depth z (m)", z).context("invalid --focus-depth")?,
        None => target.z_m,
    };
    let [sx, sy] = parse_tuple::<2>(
        "--source",
        &args.source,
        "the illumination point x,y in metres",
    )?;
    let window = target_window(&wall, args.window_n, &target)?;
    let files = check_outputs(&[
        ("--json", args.json.as_deref()),
        ("--png", args.png.as_deref()),
        ("--exr", args.exr.as_deref()),
    ])?;

    let start = Instant::now();
    let setup = PsfSetup {
        wall: Wall::new(wall.grid, ap.aperture.clone()),
        wavelength_m: wall.wavelength_m,
        window: Some(window),
    };
    let con = Illumination::confocal();
    let ncon = Illumination::NonConfocal { x_m: sx, y_m: sy };
    let run = |ill: &Illumination| {
        focus_error(
            &setup,
            &FocusErrorCase {
                target,
                focus_depth_m: Some(zf),
                illumination: ill.clone(),
            },
        )
    };
    let fe_con = run(&con)?;
    let fe_ncon = run(&ncon)?;
    let report = FresnelReport {
        command: "fresnel-error",
        version: env!("CARGO_PKG_VERSION"),
        wavelength_m: wall.wavelength_m,
        wall: wall_report(&wall, &ap.aperture, ap.mask_file.clone())?,
        target_x_m: target.x_m,
        target_y_m: target.y_m,
        target_z_m: target.z_m,
        focus_depth_m: zf,
        window: GridReport::from(&window),
        fresnel_kernel: "alpha(z) exp(j k rho^2 / (2 z)), alpha(z) = exp(j k z) / z",
        confocal: focus_report(&fe_con, &con),
        non_confocal: focus_report(&fe_ncon, &ncon),
        drawn_illumination: match args.illumination {
            IlluminationArg::NonConfocal => "non-confocal",
            _ => "confocal",
        },
        note: FOCUS_NOTE,
        wall_time_s: start.elapsed().as_secs_f64(),
        files,
    };
    let drawn = if args.illumination == IlluminationArg::NonConfocal {
        &fe_ncon
    } else {
        &fe_con
    };
    let abs_e = drawn.error_field.mapv(Complex64::norm);
    if let Some(path) = &args.png {
        figures::plane_map(
            path,
            abs_e.view(),
            &window,
            &format!(
                "Fresnel focusing error |E|, paper Eq. 20 ({}; target ({}, {}, {}) m, focus z = \
                 {zf} m)",
                report.drawn_illumination, target.x_m, target.y_m, target.z_m
            ),
            "|E| (units of u * h * h)",
            MapStyle::Intensity,
        )?;
    }
    if let Some(path) = &args.exr {
        write_exr(
            path,
            &[
                ("abs_E".into(), abs_e.clone()),
                ("abs_rsd".into(), drawn.rsd_field.mapv(Complex64::norm)),
            ],
        )?;
    }
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let c = &report.confocal;
        let n = &report.non_confocal;
        term::out(&format!(
            "fresnel-error target ({}, {}, {}) m, focus {zf} m: peak shift {:.3e} m, peak loss \
             {:.4}, rel L2 vs RSD {:.4} (both illuminations); |E| peak confocal {:.4e}, \
             non-confocal {:.4e}; {:.3} s",
            target.x_m,
            target.y_m,
            target.z_m,
            c.peak_shift_m,
            c.peak_loss,
            c.rel_l2_vs_rsd,
            c.error_peak_abs,
            n.error_peak_abs,
            report.wall_time_s
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// nlos sampling
