//! Simulator speed against SciPy at equal switching-time accuracy, in one run.
//!
//! `cargo bench --bench simulate` runs the SI rig (fixtures/models/si_pos.toml) for
//! 600 s with output at 1 kHz and the paper preset over t in [0, 5000], at several
//! tolerances, and the committed SciPy script (`scripts/scipy_reference.py bench`) on
//! the same work. Accuracy is the worst error of the first switching times against the
//! SciPy fixture at rtol 1e-13 (50 for the SI rig; 15 for the paper preset, whose
//! later switchings no solver reproduces, see fixtures/scipy/switching_paper.csv). The
//! ratio compares SciPy with the fastest Rust run (either pair, any tolerance tried)
//! that is at least as accurate.
//! Set FRICTIONID_BENCH_SCIPY_RTOL to change SciPy's tolerance (default 1e-10).

use frictionid::io::model_file::read_model;
use frictionid::model::Model;
use frictionid::sim::{simulate_belt, BeltRun, Method, Settings};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

struct Case {
    name: &'static str,
    file: &'static str,
    duration: f64,
    rate: f64,
    compared: usize,
}

const CASES: [Case; 2] = [
    Case { name: "si_pos", file: "si_pos", duration: 600.0, rate: 1000.0, compared: 50 },
    Case { name: "paper", file: "paper", duration: 5000.0, rate: 10.0, compared: 15 },
];

fn reference(file: &str) -> Vec<f64> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/scipy/switching_{file}.csv"));
    frictionid::io::read_table(&p).unwrap().column("t").unwrap().to_vec()
}

fn worst(times: &[f64], reference: &[f64], n: usize) -> f64 {
    if times.len() < n {
        return f64::INFINITY;
    }
    times.iter().zip(reference).take(n).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
}

struct Measured {
    method: &'static str,
    rtol: f64,
    wall: f64,
    steps: u64,
    switchings: u64,
    error: f64,
}

fn rust_runs(case: &Case) -> Vec<Measured> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mf = read_model(&root.join(format!("fixtures/models/{}.toml", case.file))).unwrap();
    let Model::Belt(m) = &mf.model else { unreachable!() };
    let run = BeltRun {
        v_b: mf.simulation.v_b.unwrap(),
        t0: 0.0,
        duration: case.duration,
        rate: Some(case.rate),
        initial: Default::default(),
    };
    let reference = reference(case.file);
    let mut runs = Vec::new();
    for (method, name) in [(Method::Dop853, "rust853"), (Method::Dopri5, "rust5")] {
        for rtol in [1e-9, 1e-10, 3e-11, 1e-11, 3e-12, 1e-12, 5e-13, 2e-13, 1e-13] {
            let s = Settings::new().with_method(method).with_rtol(rtol).unwrap();
            // Best of three: the machine has two cores and other work on them.
            let mut best = f64::INFINITY;
            let mut last = None;
            for _ in 0..3 {
                let t0 = Instant::now();
                let tr = simulate_belt(m, &run, &s, |_| {}).unwrap();
                best = best.min(t0.elapsed().as_secs_f64());
                last = Some(tr);
            }
            let tr = last.unwrap();
            let times: Vec<f64> = tr.switches.iter().map(|s| s.t).collect();
            runs.push(Measured {
                method: name,
                rtol,
                wall: best,
                steps: tr.stats.steps,
                switchings: tr.stats.switchings,
                error: worst(&times, &reference, case.compared),
            });
        }
    }
    runs
}

fn scipy_runs(rtol: f64) -> Option<Vec<(String, Measured)>> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/scipy_reference.py");
    let out =
        Command::new("python3").arg(&script).args(["bench", "--rtol", &rtol.to_string()]).output().ok()?;
    if !out.status.success() {
        eprintln!(
            "SciPy baseline failed (pip install -r scripts/requirements.txt):\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        return None;
    }
    let mut res = Vec::new();
    for line in String::from_utf8_lossy(&out.stdout).lines().filter(|l| l.starts_with('{')) {
        let v: serde_json::Value = serde_json::from_str(line).ok()?;
        let name = v["case"].as_str()?.to_string();
        let case = CASES.iter().find(|c| c.name == name)?;
        let times: Vec<f64> = v["first_switch_times"].as_array()?.iter().filter_map(|x| x.as_f64()).collect();
        res.push((
            name,
            Measured {
                method: "scipy",
                rtol,
                wall: v["wall_s"].as_f64()?,
                steps: v["steps"].as_u64()?,
                switchings: v["switchings"].as_u64()?,
                error: worst(&times, &reference(case.file), case.compared),
            },
        ));
    }
    Some(res)
}

fn main() {
    let scipy_rtol: f64 =
        std::env::var("FRICTIONID_BENCH_SCIPY_RTOL").ok().and_then(|s| s.parse().ok()).unwrap_or(1e-10);
    let scipy = scipy_runs(scipy_rtol);
    for case in &CASES {
        println!(
            "\n{}: {} s of simulated time, output at {} Hz; error = worst of the first {} switching times",
            case.name, case.duration, case.rate, case.compared
        );
        println!(
            "{:>8} {:>8} {:>10} {:>10} {:>11} {:>12}",
            "solver", "rtol", "wall [s]", "steps", "switchings", "error"
        );
        let rust = rust_runs(case);
        for m in &rust {
            println!(
                "{:>8} {:>8.0e} {:>10.4} {:>10} {:>11} {:>12.2e}",
                m.method, m.rtol, m.wall, m.steps, m.switchings, m.error
            );
        }
        let Some(sp) = scipy.as_ref().and_then(|s| s.iter().find(|(n, _)| n == case.name)) else {
            println!("(SciPy baseline not available)");
            continue;
        };
        let sp = &sp.1;
        println!(
            "{:>8} {:>8.0e} {:>10.4} {:>10} {:>11} {:>12.2e}",
            "scipy", sp.rtol, sp.wall, sp.steps, sp.switchings, sp.error
        );
        // The fastest Rust run that is at least as accurate as SciPy.
        let best = rust.iter().filter(|m| m.error <= sp.error).min_by(|a, b| a.wall.total_cmp(&b.wall));
        match best {
            Some(m) => println!(
                "ratio: SciPy {:.3} s / frictionid {:.4} s ({} at rtol {:.0e}, error {:.1e} <= {:.1e}) = {:.0}x faster",
                sp.wall,
                m.wall,
                m.method,
                m.rtol,
                m.error,
                sp.error,
                sp.wall / m.wall
            ),
            None => println!("no Rust tolerance tried reached SciPy's error {:.1e}", sp.error),
        }
    }
}
