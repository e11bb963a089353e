//! Runs one reconstruction of the `reconstruct` benchmark's scene many times and prints the
//! median stage timings, for profilers (`perf record target/release/examples/recon_loop 64
//! confocal 30`); the benchmarks are in `benches/reconstruct.rs`.
use nlos_benches::letters::{capture, pulse};
use nlos_benches::median;
use nlos_core::transient::capture::Acquisition;
use nlos_core::transient::reconstruct::{Depths, ReconOptions, ReconstructionPlan, reconstruct};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(64);
    let mode = args.next().unwrap_or_else(|| "confocal".into());
    let reps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(20);
    let acq = if mode == "nonconfocal" {
        Acquisition::NonConfocal {
            laser: [0.1, 0.0, 0.0],
        }
    } else {
        Acquisition::Confocal
    };
    let (nt, depths) = if n >= 256 {
        (2048, Depths::new(0.40, 0.40 + 127.0 * 0.005, 0.005))
    } else {
        (1024, Depths::new(0.40, 0.80, 0.01))
    };
    let t = capture(n, nt, acq);
    let p = pulse();
    let plan = ReconstructionPlan::new(&t, &p, depths, &ReconOptions::default()).unwrap();
    let mut stages: [Vec<f64>; 4] = Default::default();
    for _ in 0..reps {
        let r = reconstruct(&t, &plan, None).unwrap();
        let tm = r.timings;
        for (s, v) in stages
            .iter_mut()
            .zip([tm.phasor_s, tm.spectra_s, tm.depths_s, tm.total_s])
        {
            s.push(v * 1e3);
        }
    }
    let [ph, sp, de, to] = stages.map(median);
    println!(
        "{n}² {mode} ×{reps}: medians (ms) phasor {ph:.1} spectra {sp:.1} depths {de:.1} total {to:.1}"
    );
}
