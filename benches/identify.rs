//! identify's cost against parsing the same CSV, at 10^4, 10^5 and 10^6 samples, in one
//! run: `cargo bench --bench identify`.
//!
//! The recordings are the SI rig (fixtures/models/si_pos.toml) with the fixtures' sensor
//! noise, written to a temporary folder. Each size is timed three ways: parsing the CSV
//! only, identify stopped after the equation-error stage (with validation by
//! simulation), and the full identify with the output-error refinement. Set
//! FRICTIONID_BENCH_SIZES (comma-separated sample counts) to change the sizes.

use frictionid::commands::{self, SimulateOptions};
use frictionid::identify::Stage;
use frictionid::pipeline::belt::{identify, Options};
use std::path::Path;
use std::time::Instant;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sizes: Vec<usize> = std::env::var("FRICTIONID_BENCH_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|v| v.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![10_000, 100_000, 1_000_000]);
    let dir = std::env::temp_dir().join(format!("frictionid-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rig = dir.join("rig.toml");
    let rig_text = std::fs::read_to_string(root.join("fixtures/models/si_rig.toml")).unwrap();
    std::fs::write(
        &rig,
        format!("{}\n[belt]\nv_b = 0.13\n", &rig_text[..rig_text.find("[recordings.").unwrap()]),
    )
    .unwrap();
    println!(
        "{:>9} {:>10} {:>12} {:>8} {:>12} {:>8} {:>9} {:>7}",
        "samples", "parse [s]", "eq-err [s]", "ratio", "full [s]", "ratio", "segments", "iters"
    );
    for &n in &sizes {
        let rec = dir.join(format!("rec_{n}.csv"));
        let opts = SimulateOptions {
            model: Some(root.join("fixtures/models/si_pos.toml")),
            duration: Some((n - 1) as f64 / 1000.0),
            rate: Some(1000.0),
            noise_x: 1e-5,
            noise_phi: 1e-4,
            measured_only: true,
            no_plot: true,
            out: Some(rec.clone()),
            ..Default::default()
        };
        commands::simulate(&opts, |_, _| {}).unwrap();
        let t = Instant::now();
        let table = frictionid::io::read_table(&rec).unwrap();
        let parse = t.elapsed().as_secs_f64();
        assert_eq!(table.lines.len(), n);
        let run = |stage| {
            let t = Instant::now();
            let id = identify(
                &Options {
                    recordings: vec![rec.clone()],
                    rig: rig.clone(),
                    stage,
                    diagnose: false,
                    budget: None,
                },
                &mut |_| {},
            )
            .unwrap();
            (t.elapsed().as_secs_f64(), id)
        };
        let (ee, _) = run(Stage::EquationError);
        let (full, id) = run(Stage::OutputError);
        let r = id.refined.as_ref().unwrap();
        println!(
            "{n:>9} {parse:>10.3} {ee:>12.3} {:>8.1} {full:>12.3} {:>8.1} {:>9} {:>7}",
            ee / parse,
            full / parse,
            r.segments,
            r.fit.iterations
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
