//! Sweep speed against the SciPy reference on the same grid, in one run.
//!
//! `cargo bench --bench sweep` maps the damped SI rig (fixtures/models/si_damped.toml)
//! over 60 belt speeds from 0.05 to 1.0 m/s and runs the committed SciPy script
//! (`scripts/scipy_reference.py sweep-bench`: each point from rest for 60 s, DOP853
//! with event restarts at rtol 1e-10, one after the other) on the same grid. The Rust
//! side is timed twice: as `frictionid sweep` runs (up and down the grid, each point
//! until its attractor shows, at most 60 s, on all cores), and on SciPy's own terms
//! (each point from rest for the full 60 s, one thread). The amplitudes of the
//! stick-slip points are compared between the like-for-like runs.

use frictionid::io::model_file::read_model;
use frictionid::model::Model;
use frictionid::sim::Settings;
use frictionid::sweep::{self, belt::BeltPoint, Axis, Rig, Settle};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

const POINTS: usize = 60;
const DURATION: f64 = 60.0;
const TAIL: f64 = 10.0;

/// SciPy's wall time and its per-point (v_b, amplitude, stick fraction).
/// (v_b, amplitude, stick fraction) of one point.
type PointStats = (f64, f64, f64);

fn scipy() -> Option<(f64, Vec<PointStats>)> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/scipy_reference.py");
    let args = ["sweep-bench", "--points", &POINTS.to_string(), "--duration", &DURATION.to_string()];
    let out = Command::new("python3").arg(&script).args(args).output().ok()?;
    if !out.status.success() {
        eprintln!(
            "SciPy baseline failed (pip install -r scripts/requirements.txt):\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(text.lines().find(|l| l.starts_with('{'))?).ok()?;
    let points = v["per_point"]
        .as_array()?
        .iter()
        .map(|p| {
            let f = |k: &str| p[k].as_f64().unwrap_or(f64::NAN);
            (f("v_b"), f("amplitude"), f("stick_fraction"))
        })
        .collect();
    Some((v["wall_s"].as_f64()?, points))
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mf = read_model(&root.join("fixtures/models/si_damped.toml")).unwrap();
    let Model::Belt(model) = mf.model else { unreachable!() };
    let rig = BeltPoint { model, v_b: 0.3, initial: Default::default(), settings: Settings::new() };
    let axes = [Axis::parse(&format!("v_b=0.05:1.0:{POINTS}")).unwrap()];

    let t = Instant::now();
    let map = sweep::sweep(&rig, &axes, &Settle { t_max: DURATION, tol: 1e-4 }, &|_, _| {}).unwrap();
    let wall_sweep = t.elapsed().as_secs_f64();

    // SciPy's terms: from rest, the full duration, amplitude over the last TAIL seconds
    // (x sampled as the sweep samples it, 100 times a period of the fastest mode).
    let t = Instant::now();
    let mut like: Vec<PointStats> = Vec::new();
    for &v_b in &axes[0].values {
        let mut point = rig.clone();
        point.set("v_b", v_b).unwrap();
        let (tr, _) = point.run(&point.start(), DURATION).unwrap();
        let from = DURATION - TAIL;
        let tail = tr.t.iter().zip(&tr.q).filter(|(t, _)| **t >= from).map(|(_, q)| *q);
        let (lo, hi) = tail.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| (a.min(q), b.max(q)));
        let stuck: f64 = tr.stuck.iter().map(|&(a, b)| (b.min(DURATION) - a.max(from)).max(0.0)).sum();
        like.push((v_b, 0.5 * (hi - lo), stuck / TAIL));
    }
    let wall_like = t.elapsed().as_secs_f64();

    println!("{POINTS}-point belt-speed sweep of fixtures/models/si_damped.toml, v_b 0.05-1.0 m/s, {DURATION} s a point");
    println!(
        "frictionid sweep (up and down, to each attractor, {} threads): {wall_sweep:.3} s",
        rayon::current_num_threads()
    );
    println!("frictionid, each point from rest for {DURATION} s, one thread: {wall_like:.3} s");
    match scipy() {
        Some((wall, points)) => {
            println!("SciPy, each point from rest for {DURATION} s: {wall:.1} s");
            println!(
                "ratio: {:.0}x (the sweep as it runs), {:.0}x (SciPy's terms)",
                wall / wall_sweep,
                wall / wall_like
            );
            // The simulators agree where both stick-slip (the amplitude of x over the tail).
            let worst = points
                .iter()
                .zip(&like)
                .filter(|(s, r)| s.2 > 0.0 && r.2 > 0.0)
                .map(|(s, r)| ((s.1 - r.1) / s.1).abs())
                .fold(0.0, f64::max);
            println!("stick-slip points: amplitudes within {worst:.1e} (relative; samples against SciPy's extrema)");
        }
        None => println!("SciPy baseline not run"),
    }
    let stick_slip = map
        .points
        .iter()
        .filter(|p| p.attractor.is_some_and(|a| a.regime == sweep::Regime::StickSlip))
        .count();
    println!(
        "the map: {stick_slip} of {} runs end in stick-slip; boundary {:?}",
        map.points.len(),
        map.boundaries.iter().map(|b| b.at).collect::<Vec<_>>()
    );
}
