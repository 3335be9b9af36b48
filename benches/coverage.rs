//! Do the standard errors cover the truth? `cargo bench --bench coverage`.
//!
//! 20 noisy realisations of each belt direction (the fixtures' noise: 10 um on x,
//! 1e-4 rad on phi, 1 kHz, 10 s; seeds 101 to 120), each identified alone; for every
//! parameter the branch identifies, count the realisations whose estimate lies within two
//! standard errors of the truth (about 19 of 20 expected if the errors are right).

use frictionid::commands::{self, SimulateOptions};
use frictionid::identify::{fit::NAMES, Stage};
use frictionid::pipeline::belt::{identify, Options};
use std::path::Path;

const TRUTH: [f64; 9] = [3.63, 0.86, 0.27, 1.42, 2.3929, 2.1271, 0.0342, 0.30529, 1.1];

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("frictionid-coverage-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for d in ["pos", "neg"] {
        let mut inside = [0usize; 9];
        let mut counted = [0usize; 9];
        for seed in 101..=120u64 {
            let rec = dir.join(format!("si_{d}_noisy.csv"));
            let opts = SimulateOptions {
                model: Some(root.join(format!("fixtures/models/si_{d}.toml"))),
                duration: Some(10.0),
                noise_x: 1e-5,
                noise_phi: 1e-4,
                seed,
                measured_only: true,
                no_plot: true,
                out: Some(rec.clone()),
                ..Default::default()
            };
            commands::simulate(&opts, |_, _| {}).unwrap();
            let o = Options {
                recordings: vec![rec],
                rig: root.join("fixtures/models/si_rig.toml"),
                stage: Stage::OutputError,
                diagnose: false,
                budget: None,
            };
            let id = identify(&o, &mut |_| {}).unwrap();
            let f = id.final_fit();
            for i in 0..9 {
                if f.identified[i] && f.stderr[i].is_finite() {
                    counted[i] += 1;
                    if (f.params[i] - TRUTH[i]).abs() <= 2.0 * f.stderr[i] {
                        inside[i] += 1;
                    }
                }
            }
        }
        println!("belt {d}: truth within two standard errors, of 20 realisations");
        for i in 0..9 {
            if counted[i] > 0 {
                println!("  {:>7}: {:>2} of {}", NAMES[i], inside[i], counted[i]);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
