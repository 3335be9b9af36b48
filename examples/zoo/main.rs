//! The rig zoo: identify on belt rigs drawn at random, scored against the truth that made
//! each recording.
//!
//! ```sh
//! cargo run --release --example zoo -- --n 200 --seed 1 --out reports/zoo.md
//! ```
//!
//! Each recording is drawn from the ranges below, simulated with the model of docs/MODEL.md,
//! given Gaussian sensor noise on x and phi and written as `t,x,phi` with a rig file that
//! holds the rig's constants and the belt speed (nothing of the friction or the effect).
//! A draw whose motion does not stick-slip to its end (at least five stick phases, stick
//! and slip both in its last quarter) is drawn again. Then `identify` with the diagnosis,
//! as the command runs it.
//!
//! Ranges (log-uniform where marked *): m* 0.1-5 kg; k1* 50-5000 N/m; k2/k1 0.3-1.5;
//! k3/k2 0.3-2; M/m 0.1-1 (M = J/r^2, r = 0.05 m); damping ratios of both bodies 0-5 %
//! (c1 = 2 zeta1 sqrt(k2 m), c2 = 2 zeta2 sqrt(k3 M)); mu0 0.2-1.5; |v_b|* 0.03-0.3 m/s,
//! either sign; the branches of docs/MODEL.md (the belt rig) with every force level scaled by one factor*
//! 0.5-2 and then each by 0.75-1.33*, every velocity constant by 0.5-2* (t1 < t2 kept);
//! rate* 0.3-5 kHz; noise* 0.3-3 times the fixtures' (1e-5 m, 1e-4 rad); 5-60 s; start
//! at rest or stuck at belt speed. Every second recording is a control (no effect); the
//! others carry one effect of docs/MODEL.md (effects) in turn, at 0.5-2* times the detection run's size
//! (`examples/detection.rs`: stribeck the drop Ts - Tc of a curved T+ (belt at v_b < 0),
//! dwell_time g 0.3, frictional_memory tau 5 ms, fade d 0.2, belt_speed_ripple eps 0.05,
//! pivot_friction Fp 0.1 N times the force scale), its other constants drawn too.
//!
//! Per recording: the exported model's output-error cost on the refinement's segments
//! against the true model's on the same segments; the exercised branch's curve error
//! over the speeds the truth reached in contact (1st to 99th percentile); how
//! many of the parameters given a standard error hold the truth within 2 of them; the
//! selected effect, and whether the data tell the drawn effect from the base model at
//! all (the truth's chi-square below the refined base's by more than the diagnosis's
//! BIC margin and the effect's penalty). `--only K` runs recording K alone and prints its details, `--keep
//! DIR` writes each recording, its rig file and its true model there.

mod zoo;

#[path = "../common/args.rs"]
mod args;
use args::arg;
use frictionid::io::model_file::to_toml;
use frictionid::model::{Model, ModelFile, SimulationSpec};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;
use zoo::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = arg(&args, "--n", 20);
    let seed: u64 = arg(&args, "--seed", 1);
    let out: String = arg(&args, "--out", String::new());
    let only: i64 = arg(&args, "--only", -1);
    let keep: String = arg(&args, "--keep", String::new());
    // Recordings at most this long [s] (the zoo's ranges go to 60; its test draws 8).
    let longest: f64 = arg(&args, "--longest", 60.0);
    let dir = std::env::temp_dir().join(format!("frictionid-zoo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let started = Instant::now();
    let indices: Vec<usize> = if only >= 0 { vec![only as usize] } else { (0..n).collect() };
    let mut rows = Vec::new();
    for k in indices {
        let (d, tr) = draw(seed, k, longest);
        let (rec, rig) = record(&d, &tr, seed * 10_000 + k as u64, &dir);
        if !keep.is_empty() {
            let kd = Path::new(&keep);
            std::fs::create_dir_all(kd).expect("the --keep folder");
            std::fs::copy(&rec, kd.join(format!("zoo{k}.csv"))).expect("copy");
            std::fs::write(
                kd.join(format!("zoo{k}_rig.toml")),
                rig_toml(&d).replace("[belt]", &format!("[recordings.\"zoo{k}.csv\"]")),
            )
            .expect("rig");
            let mf = ModelFile {
                model: Model::Belt(d.model.clone()),
                stderr: Default::default(),
                simulation: SimulationSpec {
                    v_b: Some(d.v_b),
                    duration: Some(d.duration),
                    rate: Some(d.rate),
                    initial: Some(run_of(&d).initial),
                    drive: None,
                },
            };
            std::fs::write(kd.join(format!("zoo{k}_truth.toml")), to_toml(&mf)).expect("truth");
        }
        let o = identify_scored(&d, &tr, rec, rig, only >= 0);
        let line = row(k, &d, &o);
        eprintln!("[{:6.0} s] {line}", started.elapsed().as_secs_f64());
        rows.push((k, d, o));
    }
    let _ = std::fs::remove_dir_all(&dir);
    let report = report(&rows, seed, started.elapsed().as_secs_f64());
    print!("{report}");
    if !out.is_empty() {
        std::fs::write(&out, &report).expect("write the report");
    }
}

fn row(k: usize, d: &Draw, o: &Outcome) -> String {
    let r = &d.model.rig;
    let effect = d.effect.map_or("-".to_string(), |e| format!("{e} x{:.2}", d.size));
    let result = match &o.error {
        Some(e) => {
            format!("error: {} | | | | | |", e.chars().take(120).collect::<String>().replace('|', "/"))
        }
        None => format!(
            "{} | {:.3} | {:.3} | {:.2} | {}/{} | {} | {}{}",
            o.selected.as_deref().unwrap_or("none"),
            o.base_ratio,
            o.cost_ratio,
            100.0 * o.curve_error,
            o.covered,
            o.with_se,
            o.without_se,
            o.missed.join(", "),
            if o.capped { " (capped)" } else { "" }
        ),
    };
    format!(
        "| {k} | {:.2} | {:.0} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.2} | {:+.3} | {:.0} | {:.1} | {:.0} | {} | {effect} | {result} | {:.1} |",
        r.m,
        r.k1,
        r.k2 / r.k1,
        r.k3 / r.k2,
        r.big_m() / r.m,
        r.c1,
        r.c2,
        d.model.friction.mu0,
        d.v_b,
        d.rate,
        d.noise,
        d.duration,
        if d.stuck_start { "stuck" } else { "rest" },
        o.seconds
    )
}

fn report(indexed: &[(usize, Draw, Outcome)], seed: u64, seconds: f64) -> String {
    let rows: Vec<(Draw, Outcome)> = indexed.iter().map(|(_, d, o)| (d.clone(), o.clone())).collect();
    let mut t = String::new();
    let n = rows.len();
    let controls: Vec<&(Draw, Outcome)> = rows.iter().filter(|(d, _)| d.effect.is_none()).collect();
    let ok = |o: &Outcome| o.error.is_none();
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    let cost_ok = rows.iter().filter(|(_, o)| ok(o) && o.cost_ratio <= 1.05).count();
    let curve_ok = rows.iter().filter(|(_, o)| ok(o) && o.curve_error <= 0.02).count();
    let (cov, with): (usize, usize) =
        rows.iter().fold((0, 0), |a, (_, o)| (a.0 + o.covered, a.1 + o.with_se));
    let alarms = controls.iter().filter(|(_, o)| !ok(o) || o.selected.is_some()).count();
    let errors = rows.iter().filter(|(_, o)| !ok(o)).count();
    writeln!(t, "# Rig zoo: {n} recordings, seed {seed}\n").unwrap();
    writeln!(t, "`cargo run --release --example zoo -- --n {n} --seed {seed} --out reports/zoo.md`; the ranges are in `examples/zoo/zoo.rs`. {:.1} min of wall time on this machine.\n", seconds / 60.0).unwrap();
    writeln!(t, "| target | measured | met |").unwrap();
    writeln!(t, "|---|---|---|").unwrap();
    let mut target = |name: &str, value: f64, goal: f64, above: bool, detail: String| {
        let met = if above { value >= goal } else { value <= goal };
        writeln!(t, "| {name} | {value:.1} % ({detail}) | {} |", if met { "yes" } else { "no" }).unwrap();
    };
    target(
        "exported model's cost within 1.05 times the truth's (>= 97 %)",
        pct(cost_ok, n),
        97.0,
        true,
        format!("{cost_ok} of {n}"),
    );
    target(
        "exercised branch within 2 % over the speeds reached (>= 95 %)",
        pct(curve_ok, n),
        95.0,
        true,
        format!("{curve_ok} of {n}"),
    );
    target(
        "truth within 2 standard errors (>= 90 % of the parameters given one)",
        pct(cov, with),
        90.0,
        true,
        format!("{cov} of {with}"),
    );
    target(
        "false alarms on controls (<= 2 %)",
        pct(alarms, controls.len()),
        2.0,
        false,
        format!("{alarms} of {}", controls.len()),
    );
    for e in EFFECTS {
        let of: Vec<&(Draw, Outcome)> = rows.iter().filter(|(d, _)| d.effect == Some(e)).collect();
        let found = of.iter().filter(|(_, o)| o.selected.as_deref() == Some(e)).count();
        let at1: Vec<&&(Draw, Outcome)> = of.iter().filter(|(d, _)| (0.7..1.4).contains(&d.size)).collect();
        let found1 = at1.iter().filter(|(_, o)| o.selected.as_deref() == Some(e)).count();
        let told: Vec<&&(Draw, Outcome)> = of.iter().filter(|(_, o)| o.told).collect();
        let found_told = told.iter().filter(|(_, o)| o.selected.as_deref() == Some(e)).count();
        target(
            &format!("`{e}` found (>= 90 %)"),
            pct(found, of.len()),
            90.0,
            true,
            format!(
                "{found} of {} at 0.5-2x; {found1} of {} at 0.7-1.4x; {found_told} of the {} whose data tell it",
                of.len(),
                at1.len(),
                told.len()
            ),
        );
    }
    let sorted = |f: fn(&Outcome) -> f64| {
        let mut s: Vec<f64> = rows.iter().filter(|(_, o)| o.error.is_none()).map(|(_, o)| f(o)).collect();
        s.sort_by(f64::total_cmp);
        s
    };
    let (seconds, passes) = (sorted(|o| o.seconds), sorted(|o| o.passes));
    let median = |s: &[f64]| s.get(s.len() / 2).copied().unwrap_or(f64::NAN);
    writeln!(
        t,
        "\nErrors (no model): {errors} of {n}. Median run {:.1} s. Work in simulations of the recording (identify's budget is {}): median {:.0}, largest {:.0}.\n",
        median(&seconds),
        frictionid::pipeline::belt::PASSES,
        median(&passes),
        passes.last().copied().unwrap_or(f64::NAN)
    )
    .unwrap();
    // Whether the tool says so where its model is off: the misfit warning (the exported
    // model's cost above the misfit threshold) against the exported cost's ratio to the truth's.
    let off: Vec<&Outcome> = rows.iter().map(|(_, o)| o).filter(|o| ok(o) && o.cost_ratio > 1.05).collect();
    let told = |s: &[&Outcome]| s.iter().filter(|o| o.misfit).count();
    let on: Vec<&Outcome> = rows.iter().map(|(_, o)| o).filter(|o| ok(o) && o.cost_ratio <= 1.05).collect();
    writeln!(
        t,
        "The misfit warning (the exported model's cost per sample above {}): on {} of the {} fits whose cost is beyond 1.05 times the truth's, and on {} of the {} within it (where the truth itself leaves that much).\n",
        frictionid::pipeline::belt::MISFIT,
        told(&off),
        off.len(),
        told(&on),
        on.len()
    )
    .unwrap();
    writeln!(t, "| # | m [kg] | k1 [N/m] | k2/k1 | k3/k2 | M/m | c1 [N s/m] | c2 [N s/m] | mu0 | v_b [m/s] | rate [Hz] | noise [x] | T [s] | start | effect | selected | base cost / truth | exported cost / truth | curve error [%] | within 2 se | exercised without se | outside 2 se (value / truth) | time [s] |").unwrap();
    writeln!(t, "|{}", "---|".repeat(23)).unwrap();
    for (k, d, o) in indexed {
        let line = row(*k, d, o);
        writeln!(t, "{line}").unwrap();
    }
    t
}
