//! `nlos sampling`: the spatial-sampling criterion of the relay wall (paper section 4.3,
//! [`nlos_core::analysis::sampling`]).

use std::time::Instant;

use anyhow::{Context, Result};
use serde::Serialize;

use crate::args::SamplingArgs;
use crate::commands::wall::{
    SAMPLING_DEFINITION, SamplingEntry, check_sampling_grid, illumination, invalid, letters,
    parse_list, positive, sampling_entries, sampling_plot, wall_from_args,
};
use crate::report::{check_outputs, write_json};
use crate::term;

#[derive(Debug, Serialize)]
struct SamplingReport {
    command: &'static str,
    version: &'static str,
    wavelength_m: f64,
    half_wavelength_spacing_m: f64,
    simulation_spacing_m: f64,
    wall_half_side_m: f64,
    wall_samples_per_side: usize,
    energy_epsilon: f64,
    illumination: &'static str,
    target: String,
    target_width_m: f64,
    target_height_m: f64,
    /// `flat`, or `diffuse (...)` with its seed (`--diffuse`).
    target_surface: String,
    definition: &'static str,
    depths: Vec<SamplingEntry>,
    wall_time_s: f64,
}

/// Runs `nlos sampling`.
pub fn run_sampling(args: &SamplingArgs) -> Result<()> {
    let wall = wall_from_args(&args.wall)?;
    check_sampling_grid(&wall)?;
    let depths = parse_list("--depths", &args.depths)?;
    for &z in &depths {
        positive("sampling depth Z (m)", z).context("invalid --depths")?;
    }
    let eps = args.epsilon;
    if !(eps.is_finite() && eps > 0.0 && eps < 1.0) {
        return Err(invalid("spectral energy fraction ε", eps, "in (0, 1)"))
            .context("invalid --epsilon");
    }
    let ill = illumination(args.scene.illumination, &args.scene.source)?;
    let target = letters(args.scene.letters_width, &wall)?;
    check_outputs(&[
        ("--json", args.json.as_deref()),
        ("--png", args.png.as_deref()),
    ])?;
    let start = Instant::now();
    let surface = args.scene.surface();
    let entries = sampling_entries(&wall, &depths, eps, &ill, &target, surface)?;
    let report = SamplingReport {
        command: "sampling",
        version: env!("CARGO_PKG_VERSION"),
        wavelength_m: wall.wavelength_m,
        half_wavelength_spacing_m: 0.5 * wall.wavelength_m,
        simulation_spacing_m: wall.spacing_m,
        wall_half_side_m: wall.half_side_m,
        wall_samples_per_side: wall.samples(),
        energy_epsilon: eps,
        illumination: ill.name(),
        target: target.text.clone(),
        target_width_m: target.width_m,
        target_height_m: target.height_m,
        target_surface: surface.describe(),
        definition: SAMPLING_DEFINITION,
        depths: entries,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    if let Some(path) = &args.png {
        sampling_plot(path, &report.depths, wall.wavelength_m, eps, ill.name())?;
    }
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if !args.quiet {
        let parts: Vec<String> = report
            .depths
            .iter()
            .map(|e| {
                format!(
                    "Z {} m: nu_max {:.2} cycles/m, spacing {:.4} m, saved {:.1} %",
                    e.depth_m,
                    e.nu_max_cycles_per_m,
                    e.recommended_spacing_m,
                    e.samples_saved_fraction * 100.0
                )
            })
            .collect();
        term::out(&format!(
            "sampling (epsilon {eps}, {}): {}; {:.3} s",
            ill.name(),
            parts.join("; "),
            report.wall_time_s
        ));
    }
    Ok(())
}
