//! The diagnosis's cost against identify without it, on the same recording, in one run:
//! `cargo bench --bench diagnose`.
//!
//! Each recording of fixtures/models (the control and one per effect) is identified
//! twice, with `--no-diagnose` and with the diagnosis, in turn FRICTIONID_BENCH_REPS times
//! (default 1), the shortest of each kept; FRICTIONID_BENCH_ONLY (comma-separated parts of
//! the names) picks recordings. Prints a markdown table: the two times, their ratio
//! (the target is at most 3), and what the diagnosis selected.

use frictionid::identify::Stage;
use frictionid::pipeline::belt::{identify, Options};
use std::path::Path;
use std::time::Instant;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let reps: usize = std::env::var("FRICTIONID_BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(1);
    let fixtures = [
        "si_pos_noisy.csv",
        "effect_stribeck_noisy.csv",
        "effect_dwell_time_noisy.csv",
        "effect_frictional_memory_noisy.csv",
        "effect_fade_noisy.csv",
        "effect_belt_speed_ripple_noisy.csv",
        "effect_pivot_friction_noisy.csv",
    ];
    println!("| recording | identify [s] | with diagnosis [s] | ratio | selected |");
    println!("|---|---|---|---|---|");
    let mut worst: f64 = 0.0;
    // FRICTIONID_BENCH_ONLY=stribeck,ripple: only the recordings whose names contain one of these.
    let only: Vec<String> = std::env::var("FRICTIONID_BENCH_ONLY")
        .map(|v| v.split(',').filter(|o| !o.is_empty()).map(str::to_string).collect())
        .unwrap_or_default();
    for f in fixtures.into_iter().filter(|f| only.is_empty() || only.iter().any(|o| f.contains(o.as_str()))) {
        let run = |diagnose: bool| {
            let opts = Options {
                recordings: vec![root.join("fixtures/models").join(f)],
                rig: root.join("fixtures/models/si_rig.toml"),
                stage: Stage::OutputError,
                diagnose,
                budget: None,
            };
            let t = Instant::now();
            let id = identify(&opts, &mut |_| {}).expect("identify runs on the fixtures");
            (t.elapsed().as_secs_f64(), id.diagnosis.and_then(|d| d.selected))
        };
        // The two runs alternate, so that a machine whose speed drifts (a shared host's
        // does, by a third over minutes) slows both alike.
        let (mut plain, mut full, mut selected) = (f64::INFINITY, f64::INFINITY, None);
        for _ in 0..reps {
            plain = plain.min(run(false).0);
            let (t, s) = run(true);
            full = full.min(t);
            selected = s;
        }
        worst = worst.max(full / plain);
        println!(
            "| `{}` | {plain:.2} | {full:.2} | {:.2} | {} |",
            f.trim_end_matches("_noisy.csv"),
            full / plain,
            selected.as_deref().unwrap_or("none")
        );
    }
    println!("\nWorst ratio {worst:.2} ({reps} run(s) each, shortest kept).");
}
