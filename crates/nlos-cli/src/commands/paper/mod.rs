//! `nlos paper FIGURE --out DIR`: the paper's figures as PNGs, EXR data and the JSON of the
//! numbers behind them, one module per figure.
//!
//! All NLOS figures (3–6, sampling) use the paper's setup: the 2 m × 2 m relay wall (N = 1 m,
//! Eq. 15) sampled every 1 cm (201 × 201 samples, the paper's Δ), λ = 4 cm, depths 0.5–2 m. The
//! numerics, the parameters the paper gives and those it does not (target positions, the
//! letters' size, ε, seeds) are in `nlos_core::analysis::paper`, whose functions return every
//! number and array a figure shows; these modules render and write them.

mod all;
mod fig2;
mod fig3;
mod fig4;
mod fig5;
mod fig6;
mod panels;
mod sampling;

use std::fs;
use std::time::Instant;

use anyhow::{Context, Result};
use ndarray::s;
use nlos_core::analysis::paper::PaperSetup;
use nlos_core::wigner::wdf1d::Wdf;
use serde::Serialize;

use crate::args::{PaperArgs, PaperCommand};
use crate::term;

/// The wall of `nlos paper all`: [`PaperSetup::paper`].
pub(crate) fn paper_wall() -> Result<PaperSetup> {
    PaperSetup::paper().context("the paper's setup")
}

/// Regenerates the figure `args` names, with its parameters, into its `--out` directory.
pub fn run(args: &PaperArgs) -> Result<()> {
    let out = args.figure.out();
    let dir = out.out.as_path();
    fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    let start = Instant::now();
    let summary = match &args.figure {
        PaperCommand::Fig2(a) => {
            fig2::fig2(dir, &a.spec()?, out.quiet)?;
            return Ok(());
        }
        PaperCommand::Fig3(a) => fig3::fig3(dir, &a.wall.setup()?, &a.spec()?)?,
        PaperCommand::Fig4(a) => fig4::fig4(dir, &a.wall.setup()?, &a.spec()?)?,
        PaperCommand::Fig5(a) => fig5::fig5(dir, &a.wall.setup()?, &a.spec()?)?,
        PaperCommand::Fig6(a) => fig6::fig6(
            dir,
            &a.wall.setup()?,
            &a.spec()?,
            fig6::CaptureInput::from_args(a)?,
        )?,
        PaperCommand::Sampling(a) => sampling::sampling(dir, &a.wall.setup()?, &a.spec()?)?,
        PaperCommand::All(_) => all::all(dir, out.quiet)?,
    };
    if !out.quiet {
        term::out(&format!(
            "{summary}; -> {}; {:.2} s",
            dir.display(),
            start.elapsed().as_secs_f64()
        ));
    }
    Ok(())
}

/// The first keys of every figure's JSON (flattened into it).
#[derive(Debug, Serialize)]
pub(crate) struct FigureHead {
    figure: &'static str,
    version: &'static str,
    description: &'static str,
    /// Whether the wall and the figure's parameters are the paper's (the description's
    /// numbers assume they are).
    paper_parameters: bool,
    setup: Setup,
}

impl FigureHead {
    fn new(
        figure: &'static str,
        description: &'static str,
        w: &PaperSetup,
        spec_is_papers: bool,
    ) -> Self {
        Self {
            figure,
            version: env!("CARGO_PKG_VERSION"),
            description,
            paper_parameters: spec_is_papers && PaperSetup::paper().is_ok_and(|p| p == *w),
            setup: setup(w),
        }
    }
}

/// The setup in every figure's JSON.
#[derive(Debug, Serialize)]
pub(crate) struct Setup {
    wall_half_side_m: f64,
    wall_spacing_m: f64,
    wall_samples_per_side: usize,
    wavelength_m: f64,
}

pub(crate) fn setup(w: &PaperSetup) -> Setup {
    Setup {
        wall_half_side_m: w.half_side_m,
        wall_spacing_m: w.spacing_m,
        wall_samples_per_side: w.samples(),
        wavelength_m: w.wavelength_m,
    }
}

/// Crops a WDF to `|ν| ≤ nu_max` for display.
pub(crate) fn crop_nu(w: &Wdf, nu_max: f64) -> Wdf {
    let nnu = w.values.dim().1;
    let cols: Vec<usize> = (0..nnu).filter(|&q| w.nu(q).abs() <= nu_max).collect();
    let (Some(&q0), Some(&q1)) = (cols.first(), cols.last()) else {
        return w.clone();
    };
    Wdf {
        values: w.values.slice(s![.., q0..=q1]).to_owned(),
        x0_m: w.x0_m,
        dx_m: w.dx_m,
        nu0_cycles_per_m: w.nu(q0),
        dnu_cycles_per_m: w.dnu_cycles_per_m,
    }
}
