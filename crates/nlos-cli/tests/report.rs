//! `nlos report --quick` (issue 12): every case and plan is there, each measured error is
//! within its prediction (or listed as an exception), the Pareto front is consistent, and the
//! figures and the Markdown table are written.

mod common;

use common::{TempDir, assert_ok, json, nlos, s};
use serde_json::Value;

#[test]
fn quick_report_measures_every_plan_within_its_prediction() {
    let t = TempDir::new("report");
    let o = nlos(&["report", "--quick", "--quiet", "--out", s(&t.0)]);
    assert_ok(&o);
    let v: Value = json(&t.path("report.json"));
    assert_eq!(v["command"], "report");
    assert_eq!(v["quick"], true);
    let cases = v["cases"].as_array().unwrap();
    let names: Vec<&str> = cases.iter().map(|c| c["name"].as_str().unwrap()).collect();
    for want in [
        "near-field-0.01",
        "near-field-0.1",
        "near-field-3",
        "near-field-10",
        "nlos-z0.5",
        "nlos-z2",
        "far-field",
        "under-sampled",
        "off-axis-window",
        "large-phase",
        "wdf-propagation",
        "confocal-reconstruction",
    ] {
        assert!(names.contains(&want), "missing case {want}: {names:?}");
    }
    let mut listed = 0;
    for c in cases {
        let name = c["name"].as_str().unwrap();
        let entries = c["entries"].as_array().unwrap();
        let methods: Vec<&str> = entries
            .iter()
            .map(|e| e["method"].as_str().unwrap())
            .collect();
        if name == "confocal-reconstruction" {
            // fast, exact and the planner's choice, in f32, against the direct f64 sum.
            assert_eq!(
                methods,
                ["confocal-fast", "confocal-exact", "auto"],
                "{name}"
            );
            assert_eq!(c["field_model"], "capture");
        } else if name == "wdf-propagation" {
            // The shear of the input's WDF, and the spatial propagators followed by the WDF.
            assert_eq!(
                methods,
                ["wdf-shear", "fresnel-tf", "fresnel-tf", "auto"],
                "{name}"
            );
            // The shear's aliasing is measurable here (core sweep: within 2-6x of its bound),
            // and the spatial route in f64 is at rounding.
            let shear = entries[0]["error"].as_f64().unwrap();
            assert!(shear > 1e-4, "{name}: shear error {shear}");
            let spatial = entries[1]["error"].as_f64().unwrap();
            assert!(spatial < 1e-10, "{name}: spatial error {spatial}");
        } else {
            assert!(entries.len() >= 7, "{name}: {} plans", entries.len());
        }
        // Every plan ran, was timed, and has a prediction that holds (the quick cases are
        // chosen where every plan can be predicted).
        for e in entries {
            let err = e["error"].as_f64().unwrap_or_else(|| panic!("{name}: {e}"));
            let p = e["predicted_error"]
                .as_f64()
                .unwrap_or_else(|| panic!("{name}: {e}"));
            assert!(e["wall_time_s"].as_f64().unwrap() > 0.0);
            assert_eq!(
                e["within_prediction"].as_bool(),
                Some(err <= p),
                "{name}: {e}"
            );
            if err > p {
                listed += 1;
            }
        }
        // The planner's own choice meets the default tolerance wherever a plan does.
        let auto = entries.iter().find(|e| e["method"] == "auto").unwrap();
        let best = entries
            .iter()
            .filter_map(|e| e["predicted_error"].as_f64())
            .fold(f64::INFINITY, f64::min);
        if best <= 1e-3 {
            assert!(
                auto["predicted_error"].as_f64().unwrap() <= 1e-3,
                "{name}: {auto}"
            );
            assert!(auto["error"].as_f64().unwrap() <= 1e-3, "{name}: {auto}");
        }
        // The Pareto front: no entry on it is beaten in both time and error.
        let pts: Vec<(f64, f64, bool)> = entries
            .iter()
            .map(|e| {
                (
                    e["wall_time_s"].as_f64().unwrap(),
                    e["error"].as_f64().unwrap().max(1e-17),
                    e["pareto"].as_bool().unwrap(),
                )
            })
            .collect();
        assert!(pts.iter().any(|p| p.2), "{name}: empty front");
        for &(t1, e1, on) in &pts {
            let beaten = pts
                .iter()
                .any(|&(t2, e2, _)| t2 <= t1 && e2 <= e1 && (t2 < t1 || e2 < e1));
            assert_eq!(on, !beaten, "{name}: ({t1}, {e1})");
        }
        let png = std::fs::read(t.path(c["figure"].as_str().unwrap())).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}: figure");
    }
    let exceptions = v["exceptions"].as_array().unwrap();
    assert_eq!(exceptions.len(), listed, "{exceptions:?}");
    assert!(exceptions.is_empty(), "{exceptions:?}");
    let md = std::fs::read_to_string(t.path("report.md")).unwrap();
    assert!(md.contains("| plan | error | predicted | time (ms) | within |"));
    assert!(md.contains("None: every measured error is within its prediction."));
}
