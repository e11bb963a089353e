//! `nlos paper all --out DIR`: every figure, then `index.md`, `index.html` and `index.json`
//! pairing each quantitative claim of the paper with the number this tool measured (read back
//! from the figures' JSON), the reference it is compared with, and a verdict — the claims that
//! fail included, with why.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use nlos_cli::io::npy;
use nlos_core::analysis::paper::{Fig2Spec, Fig3Spec, Fig4Spec, Fig5Spec, Fig6Spec, SamplingSpec};
use serde::Serialize;
use serde_json::Value;

use crate::report::write_json;
use crate::term;

/// A claim's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum Verdict {
    /// The measured numbers support the claim.
    Pass,
    /// They contradict it (in part or whole); the note says where and why.
    Fail,
}

/// One row of the index.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Claim {
    pub figure: &'static str,
    /// The paper's statement (quoted or closely paraphrased, with its place).
    pub claim: &'static str,
    /// What was measured, with its numbers.
    pub measured: String,
    /// What it is compared with.
    pub reference: String,
    pub verdict: Verdict,
    /// Where it fails and why, or a caveat.
    pub note: String,
}

/// `index.json`.
#[derive(Debug, Serialize)]
struct Index {
    command: &'static str,
    version: &'static str,
    claims: Vec<Claim>,
    passed: usize,
    failed: usize,
    figures_time_s: f64,
}

/// The value at `path` (`a.b[2].c`) of a figure's JSON, as a number.
fn num(v: &Value, path: &str) -> Result<f64> {
    let mut cur = v;
    for part in path.split('.') {
        let (key, idx) = match part.split_once('[') {
            Some((k, rest)) => (k, Some(rest.trim_end_matches(']').parse::<usize>()?)),
            None => (part, None),
        };
        cur = &cur[key];
        if let Some(i) = idx {
            cur = &cur[i];
        }
    }
    cur.as_f64()
        .ok_or_else(|| anyhow!("the figure JSON has no number at '{path}' ({cur})"))
}

fn list<'a>(v: &'a Value, key: &str) -> Result<&'a Vec<Value>> {
    v[key]
        .as_array()
        .ok_or_else(|| anyhow!("the figure JSON has no list '{key}'"))
}

fn verdict(ok: bool) -> Verdict {
    if ok { Verdict::Pass } else { Verdict::Fail }
}

/// A figure's JSON as this run wrote it (staged until the run commits its outputs).
fn read(dir: &Path, name: &str) -> Result<Value> {
    let p = dir.join(name);
    let text = std::fs::read_to_string(nlos_cli::io::atomic::current_path(&p))
        .with_context(|| format!("cannot read {}", p.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not JSON", p.display()))
}

/// The claims, from the figures' JSON in `dir`.
pub(crate) fn claims(dir: &Path) -> Result<Vec<Claim>> {
    let mut out = Vec::new();
    let f2 = read(dir, "fig2.json")?;
    let (fe, fp) = (
        num(&f2, "fresnel_intensity_rel_error_vs_spatial")?,
        num(&f2, "fresnel_output_predicted_error")?,
    );
    out.push(Claim {
        figure: "fig2",
        claim: "Fresnel diffraction in the WDF domain is a shear mapping (Eq. 9, Fig. 2 second row)",
        measured: format!("intensity after the shear vs the space-domain Fresnel propagation: {fe:.2e}"),
        reference: format!("the shear's predicted error bound {fp:.2e}"),
        verdict: verdict(fe <= fp),
        note: String::new(),
    });
    let re = num(&f2, "rsd_intensity_rel_error_vs_spatial")?;
    out.push(Claim {
        figure: "fig2",
        claim: "RSD in the WDF domain is a convolution along x with the kernel's WDF, no geometric \
                map (Eq. 8, Fig. 2 first row)",
        measured: format!("intensity by Eq. 8 vs the space-domain RSD propagation: {re:.2e}"),
        reference: "1e-5 (no bound: the x-convolution loses digits to cancellation, 1.6e-7 to \
                    1.9e-6 measured on other inputs)"
            .into(),
        verdict: verdict(re <= 1e-5),
        note: String::new(),
    });
    let d = num(&f2, "rsd_vs_fresnel_intensity_rel_difference")?;
    out.push(Claim {
        figure: "fig2",
        claim: "the Fresnel approximation is not valid at NLOS distances (RSD and Fresnel outputs \
                differ, section 1)",
        measured: format!("RSD vs Fresnel output intensity at z = 0.5 m: {d:.3}"),
        reference: format!(
            "100 × the larger computation error ({:.1e})",
            100.0 * fe.max(re)
        ),
        verdict: verdict(d > 100.0 * fe.max(re)),
        note: String::new(),
    });

    let f3 = read(dir, "fig3.json")?;
    let lambda = num(&f3, "setup.wavelength_m")?;
    let boxes = list(&f3, "fig3b_positions")?;
    let b1 = num(&boxes[0], "covered_nu_x_half_width_cycles_per_m")?;
    out.push(Claim {
        figure: "fig3",
        claim: "the point at the centre of the aperture achieves almost the maximum bandwidth \
                (Fig. 3b, box 1)",
        measured: format!(
            "covered ν_x half width {b1:.2} cycles/m = {:.3} of 1/λ",
            b1 * lambda
        ),
        reference: format!(
            "1/λ = {:.2} cycles/m (propagating limit); ≥ 0.85 of it",
            1.0 / lambda
        ),
        verdict: verdict(b1 * lambda >= 0.85),
        note: "the rest is the wall's NA at z = 0.5 m (sin θ = 0.895)".into(),
    });
    let mut by_dist: Vec<(f64, f64, usize)> = boxes
        .iter()
        .enumerate()
        .map(|(k, b)| {
            Ok((
                num(b, "x_m")?.hypot(num(b, "y_m")?),
                num(b, "covered_equivalent_radius_cycles_per_m")?,
                k + 1,
            ))
        })
        .collect::<Result<_>>()?;
    by_dist.sort_by(|a, b| a.0.total_cmp(&b.0));
    let shrinks = by_dist.windows(2).all(|w| w[1].1 < w[0].1);
    out.push(Claim {
        figure: "fig3",
        claim: "the further from the centre of the aperture, the smaller region is covered in the \
                frequency domain (Fig. 3b)",
        measured: by_dist
            .iter()
            .map(|(r, e, k)| format!("box {k} (|x_t| {r:.2} m): {e:.2}"))
            .collect::<Vec<_>>()
            .join("; ")
            + " cycles/m (equivalent radius of the covered band)",
        reference: "strictly decreasing with the distance from the centre".into(),
        verdict: verdict(shrinks),
        note: "the plain 95 %-energy radius grows instead (the kernel's rim near |ν| = 1/λ); the \
               covered band divides the kernel's weight out"
            .into(),
    });
    let on_axis = list(&f3, "on_axis_bandwidth")?;
    let mut ratios = Vec::new();
    for o in on_axis {
        ratios.push((num(o, "z_m")?, num(o, "fwhm_x_over_diffraction")?));
    }
    let worst = ratios.iter().fold(0.0f64, |m, r| m.max((r.1 - 1.0).abs()));
    out.push(Claim {
        figure: "fig3",
        claim: "the lateral resolution is the diffraction limit of the exact RSD at the central \
                frequency (section 3.2, Fig. 3c)",
        measured: ratios
            .iter()
            .map(|(z, r)| format!("z {z} m: {r:.3}"))
            .collect::<Vec<_>>()
            .join("; ")
            + " (on-axis FWHM / diffraction limit)",
        reference: "0.886 λ/(2 NA), NA of the wall seen from the target; within 6 %".into(),
        verdict: verdict(worst <= 0.06),
        note: "the paraxial 0.886 λz/D is off by 2.2× at 0.5 m: it does not apply this close"
            .into(),
    });
    let map = list(&f3, "resolution_map")?;
    let z0 = num(&map[0], "z_m")?;
    let mut row: Vec<(f64, f64)> = Vec::new();
    for e in map {
        if num(e, "z_m")? == z0 && num(e, "y_m")?.abs() < 1e-9 && num(e, "x_m")? >= 0.0 {
            row.push((num(e, "x_m")?, num(e, "fwhm_x_m")?));
        }
    }
    row.sort_by(|a, b| a.0.total_cmp(&b.0));
    let grows = row.len() >= 2 && row.windows(2).all(|w| w[1].1 > w[0].1);
    out.push(Claim {
        figure: "fig3",
        claim: "the PSF varies with the lateral position: resolution is lost off the centre \
                (Fig. 3a; section 4.1, the missing cone)",
        measured: row
            .iter()
            .map(|(x, f)| format!("x_t {x:.1} m: {:.2} cm", 100.0 * f))
            .collect::<Vec<_>>()
            .join("; ")
            + &format!(" (FWHM_x at z = {z0} m, y_t = 0)"),
        reference: "FWHM strictly growing with |x_t|".into(),
        verdict: verdict(grows),
        note: String::new(),
    });
    let ch = list(&f3, "fig3c_checkerboards")?;
    let (c0, c1) = (
        num(&ch[0], "correlation")?,
        num(&ch[ch.len() - 1], "correlation")?,
    );
    out.push(Claim {
        figure: "fig3",
        claim: "a checkerboard is reconstructed at 0.5 m and 2 m, less sharply further away \
                (Fig. 3c)",
        measured: format!("correlation with the albedo {c0:.3} (0.5 m), {c1:.3} (2 m)"),
        reference: "both above 0.8, and lower at 2 m".into(),
        verdict: verdict(c0 > 0.8 && c1 > 0.8 && c1 < c0),
        note: String::new(),
    });

    let f4 = read(dir, "fig4.json")?;
    let mut held = Vec::new();
    let mut failed = Vec::new();
    let mut cells = Vec::new();
    for p in list(&f4, "per_depth")? {
        let z = num(p, "depth_m")?;
        let (c, n) = (
            num(p, "confocal_mean_abs_diff")?,
            num(p, "non_confocal_mean_abs_diff")?,
        );
        cells.push(format!("z {z} m: {c:.4} vs {n:.4}"));
        if c < n {
            held.push(z);
        } else {
            failed.push(z);
        }
    }
    out.push(Claim {
        figure: "fig4",
        claim: "the Fresnel approximation is better for confocal than for non-confocal acquisition \
                (section 3.3, Fig. 4; conclusion)",
        measured: cells.join("; ") + " (mean |W_RSD − W_Fresnel|, confocal vs non-confocal)",
        reference: "confocal smaller at every depth".into(),
        verdict: verdict(failed.is_empty()),
        note: if failed.is_empty() {
            String::new()
        } else {
            format!(
                "holds at {held:?} m, fails at {failed:?} m: there the 1.2 m target seen from the \
                 single central source spans only ±17°, so the non-confocal illumination is \
                 nearly paraxial, while the confocal one, radiated by the whole 2 m wall, keeps \
                 wider angles (an explanation, not a measurement)"
            )
        },
    });

    let f5 = read(dir, "fig5.json")?;
    let maps = list(&f5, "maps")?;
    let mut cells = Vec::new();
    let mut all_large = true;
    for m in maps {
        let r = num(m, "max_error_over_max_rsd")?;
        all_large &= r > 0.05;
        cells.push(format!("z {} m: {r:.3}", num(m, "z_m")?));
    }
    out.push(Claim {
        figure: "fig5",
        claim: "focusing with the Fresnel kernel is a lens with aberrations: the error E (Eq. 20) \
                is not small (section 3.4, Fig. 5)",
        measured: cells.join("; ") + " (max |E| / max |PSF_RSD| over the map)",
        reference: "above 5 % at every depth".into(),
        verdict: verdict(all_large),
        note: "Eq. 20's relative error is the same for confocal and non-confocal illumination \
               (u(x_t, y_t) is one complex factor of E and of the reference); the acquisition \
               difference is Fig. 4's"
            .into(),
    });

    let f6 = read(dir, "fig6.json")?;
    let ap = list(&f6, "apertures")?;
    let corr = |name: &str| -> Result<f64> {
        ap.iter()
            .find(|a| a["aperture"] == name)
            .ok_or_else(|| anyhow!("fig6.json has no aperture '{name}'"))
            .and_then(|a| num(a, "correlation"))
    };
    let (sq, ci, half) = (corr("square")?, corr("circle")?, corr("half-blocked")?);
    out.push(Claim {
        figure: "fig6",
        claim: "the square (Type 1) and circular (Type 2) scans reconstruct the letters; blocking \
                half the aperture shows spatially dependent loss (section 4.1)",
        measured: format!(
            "correlation with the letters: square {sq:.3}, circle {ci:.3}, half-blocked {half:.3}"
        ),
        reference: "square and circle above 0.9; half-blocked clearly below both".into(),
        verdict: verdict(sq > 0.9 && ci > 0.9 && half < ci.min(sq) - 0.1),
        note: String::new(),
    });
    let (r5, r8, r9) = (
        corr("random-p0.5")?,
        corr("random-p0.8")?,
        corr("random-p0.9")?,
    );
    out.push(Claim {
        figure: "fig6",
        claim: "a coded (random binary) aperture discarding 50, 80 or 90 % of the measurements \
                still reconstructs (Type 3, section 4.1)",
        measured: format!("correlation 50 %: {r5:.3}, 80 %: {r8:.3}, 90 %: {r9:.3}"),
        reference: "each above 0.5, decreasing with the share discarded".into(),
        verdict: verdict(r9 > 0.5 && r9 < r8 && r8 < r5),
        note: "a flat-phase letters target; a diffuse (random-phase) one is not in this run".into(),
    });

    out.push(capture_claim(&f6)?);

    let fs = read(dir, "sampling.json")?;
    let mut cells = Vec::new();
    let mut ok = true;
    for r in list(&fs, "results")? {
        let d = list(r, "depths")?;
        let last = &d[d.len() - 1];
        let non_inc = r["nu_max_non_increasing"].as_bool().unwrap_or(false);
        let saved = num(last, "samples_saved_fraction")?;
        ok &= non_inc && saved > 0.0;
        cells.push(format!(
            "{}: k_max non-increasing {non_inc}, {:.0} % of the λ/2 samples saved at {} m",
            r["illumination"].as_str().unwrap_or("?"),
            100.0 * saved,
            num(last, "depth_m")?
        ));
    }
    out.push(Claim {
        figure: "sampling",
        claim: "the λ/2 criterion is redundant for targets away from the wall: 2 k_max(Z) \
                suffices and k_max falls with depth (section 4.2, Eq. 21)",
        measured: cells.join("; "),
        reference: "k_max non-increasing over depth and samples saved at the deepest plane".into(),
        verdict: verdict(ok),
        note: "flat-phase target: a diffuse one would keep more high frequencies".into(),
    });
    Ok(out)
}

/// Markdown of the claims table.
fn markdown(claims: &[Claim], figures: &[(&str, Vec<String>)]) -> String {
    let mut s = String::from(
        "# The paper's claims, measured\n\nEach row: a quantitative claim of the paper, the number \
         `nlos paper` measured (from the figure's JSON in this directory), what it is compared \
         with, and the verdict.\n\n| figure | claim | measured | reference | verdict | note |\n\
         |---|---|---|---|---|---|\n",
    );
    let cell = |t: &str| t.replace('|', "\\|").replace('\n', " ");
    for c in claims {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | **{}** | {} |",
            c.figure,
            cell(c.claim),
            cell(&c.measured),
            cell(&c.reference),
            if c.verdict == Verdict::Pass {
                "pass"
            } else {
                "FAIL"
            },
            cell(&c.note)
        );
    }
    s.push_str("\n## Figures\n");
    for (fig, pngs) in figures {
        let _ = writeln!(s, "\n### {fig}\n");
        let (composite, panels) = split_composite(fig, pngs);
        if let Some(c) = composite {
            let _ = writeln!(s, "![{c}]({c})\n\n(vector: [{fig}.svg]({fig}.svg))\n");
        }
        if !panels.is_empty() {
            let _ = writeln!(s, "Single panels:\n");
        }
        for p in panels {
            let _ = writeln!(s, "![{p}]({p})");
        }
    }
    s
}

/// A figure's composite (`{fig}.png`) apart from its single panels.
fn split_composite<'a>(fig: &str, pngs: &'a [String]) -> (Option<&'a str>, Vec<&'a str>) {
    let name = format!("{fig}.png");
    let composite = pngs.iter().find(|p| **p == name).map(String::as_str);
    let panels = pngs
        .iter()
        .filter(|p| **p != name)
        .map(String::as_str)
        .collect();
    (composite, panels)
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The same as a self-contained HTML page that shows the figures.
fn html(claims: &[Claim], figures: &[(&str, Vec<String>)]) -> String {
    let mut s = String::from(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>nlos paper: claims \
         measured</title><style>body{font-family:sans-serif;margin:2em}table{border-collapse:\
         collapse}td,th{border:1px solid #999;padding:4px;vertical-align:top}.pass{color:#070}\
         .fail{color:#b00;font-weight:bold}img{max-width:32%;margin:2px}\
         img.composite{max-width:100%}</style></head><body>\n\
         <h1>The paper's claims, measured</h1>\n<table><tr><th>figure</th><th>claim</th>\
         <th>measured</th><th>reference</th><th>verdict</th><th>note</th></tr>\n",
    );
    for c in claims {
        let (class, word) = if c.verdict == Verdict::Pass {
            ("pass", "pass")
        } else {
            ("fail", "FAIL")
        };
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"{class}\">{word}</td>\
             <td>{}</td></tr>",
            c.figure,
            escape(c.claim),
            escape(&c.measured),
            escape(&c.reference),
            escape(&c.note)
        );
    }
    s.push_str("</table>\n");
    for (fig, pngs) in figures {
        let _ = writeln!(s, "<h2>{fig}</h2>");
        let (composite, panels) = split_composite(fig, pngs);
        if let Some(c) = composite {
            let _ = writeln!(
                s,
                "<p><img class=\"composite\" src=\"{0}\" alt=\"{0}\"><br><a href=\"{1}.svg\">\
                 {1}.svg</a></p>",
                escape(c),
                escape(fig)
            );
        }
        if !panels.is_empty() {
            s.push_str("<details><summary>single panels</summary>\n");
            for p in panels {
                let _ = writeln!(s, "<img src=\"{}\" alt=\"{}\">", escape(p), escape(p));
            }
            s.push_str("</details>\n");
        }
    }
    s.push_str("</body></html>\n");
    s
}

/// Fig. 6's Type 3 claim on the real capture (the same criterion as on the simulated target),
/// or a failing row saying why the capture was not run.
fn capture_claim(f6: &Value) -> Result<Claim> {
    let claim = "the coded (random binary) apertures still reconstruct a real capture (the \
                 shipped confocal diffuse S): Type 3, section 4.1";
    let reference = "each above 0.5, decreasing with the share discarded (the simulated \
                     target's criterion); against the whole wall's image at the S's depth";
    let c = &f6["capture"];
    if c.is_null() {
        return Ok(Claim {
            figure: "fig6",
            claim,
            measured: "not measured".into(),
            reference: reference.into(),
            verdict: Verdict::Fail,
            note: format!(
                "the capture was not run: {}",
                f6["capture_skipped"]
                    .as_str()
                    .unwrap_or("no reason recorded")
            ),
        });
    }
    let ap = list(c, "apertures")?;
    let get = |name: &str, key: &str| -> Result<f64> {
        ap.iter()
            .find(|a| a["aperture"] == name)
            .ok_or_else(|| anyhow!("fig6.json's capture has no aperture '{name}'"))
            .and_then(|a| num(a, key))
    };
    let shares = [
        ("random-p0.5", 50),
        ("random-p0.8", 80),
        ("random-p0.9", 90),
    ];
    let corr = shares
        .iter()
        .map(|&(n, _)| get(n, "correlation"))
        .collect::<Result<Vec<_>>>()?;
    let mip = shares
        .iter()
        .map(|&(n, _)| get(n, "mip_correlation"))
        .collect::<Result<Vec<_>>>()?;
    let z = num(c, "target_depth_m")?;
    let pass = corr.iter().all(|&v| v > 0.5) && corr[0] > corr[1] && corr[1] > corr[2];
    let low: Vec<String> = shares
        .iter()
        .zip(&corr)
        .filter(|(_, v)| **v <= 0.5)
        .map(|((_, p), v)| format!("{p} % discarded ({v:.3})"))
        .collect();
    Ok(Claim {
        figure: "fig6",
        claim,
        measured: format!(
            "correlation at z = {z:.2} m, 50 %: {:.3}, 80 %: {:.3}, 90 %: {:.3} (max over \
             depth: {:.3}, {:.3}, {:.3})",
            corr[0], corr[1], corr[2], mip[0], mip[1], mip[2]
        ),
        reference: reference.into(),
        verdict: verdict(pass),
        note: if low.is_empty() {
            String::new()
        } else {
            format!(
                "below 0.5 at {}: a photon-limited capture of 64 x 64 scan points keeps too \
                 few of them for the letter to stand above the photon noise and the artefacts \
                 of the missing samples (which spread over every depth, so the maximum over \
                 depth fares worse); the noise-free simulated target keeps more",
                low.join(", ")
            )
        },
    })
}

/// The PNGs this run wrote into `dir`, per figure (by name prefix), sorted.
fn pngs(dir: &Path) -> Result<Vec<(&'static str, Vec<String>)>> {
    let mut names: Vec<String> = nlos_cli::io::atomic::staged_targets()
        .into_iter()
        .filter(|p| p.parent() == Some(dir))
        .filter_map(|p| p.file_name()?.to_str().map(str::to_string))
        .filter(|n| n.ends_with(".png"))
        .collect();
    names.sort();
    Ok(["fig2", "fig3", "fig4", "fig5", "fig6", "sampling"]
        .into_iter()
        .map(|f| {
            let mine = names
                .iter()
                .filter(|n| {
                    n.starts_with(f) && !n[f.len()..].starts_with(|c: char| c.is_ascii_digit())
                })
                .cloned()
                .collect();
            (f, mine)
        })
        .collect())
}

/// Runs every figure into `dir`, then writes the index.
pub(super) fn all(dir: &Path, quiet: bool) -> Result<String> {
    let start = Instant::now();
    let w = super::paper_wall()?;
    super::fig2::fig2(dir, &Fig2Spec::paper(), quiet)?;
    for s in [
        super::fig3::fig3(dir, &w, &Fig3Spec::paper())?,
        super::fig4::fig4(dir, &w, &Fig4Spec::paper())?,
        super::fig5::fig5(dir, &w, &Fig5Spec::paper())?,
        super::fig6::fig6(
            dir,
            &w,
            &Fig6Spec::paper(),
            super::fig6::CaptureInput::shipped(),
        )?,
        super::sampling::sampling(dir, &w, &SamplingSpec::paper())?,
    ] {
        if !quiet {
            term::out(&s);
        }
    }
    let figures_time_s = start.elapsed().as_secs_f64();
    let claims = claims(dir)?;
    let figures = pngs(dir)?;
    let passed = claims.iter().filter(|c| c.verdict == Verdict::Pass).count();
    let failed = claims.len() - passed;
    for (name, text) in [
        ("index.md", markdown(&claims, &figures)),
        ("index.html", html(&claims, &figures)),
    ] {
        let p = dir.join(name);
        npy::write_atomic(&p, text.as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    write_json(
        &dir.join("index.json"),
        &Index {
            command: "paper all",
            version: env!("CARGO_PKG_VERSION"),
            claims,
            passed,
            failed,
            figures_time_s,
        },
    )?;
    Ok(format!(
        "paper all: {passed} claims pass, {failed} fail (index.md, index.html, index.json)"
    ))
}
