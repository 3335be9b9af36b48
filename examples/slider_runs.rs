//! The real spring-slider recordings end to end: `identify` on each run, then each
//! identified model carried to every other run of the same surfaces with `validate`
//! (the rig from the rig file, the friction from the model), and the table of what was
//! identified and what each model predicts elsewhere.
//!
//! `cargo run --release --example slider_runs -- --data ../shared/data/stickslip --out reports/slider`

use frictionid::commands::{identify, validate, IdentifyOptions, MethodArg, ValidateOptions};
use std::fmt::Write as _;
use std::path::PathBuf;

const RUNS: [&str; 6] = ["k168_v42", "k168_v1100", "k168_v4300", "k2254_v42", "k2254_v1100", "k2254_v4300"];

fn arg(name: &str, default: &str) -> String {
    let a: Vec<String> = std::env::args().collect();
    a.iter().position(|x| x == name).and_then(|i| a.get(i + 1).cloned()).unwrap_or_else(|| default.into())
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn main() {
    let data = PathBuf::from(arg("--data", "../shared/data/stickslip"));
    let out = PathBuf::from(arg("--out", "reports/slider"));
    let rig = PathBuf::from("fixtures/slider/paper.toml");
    let mut table = String::from(
        "| run | regime | events | period [s] | drop | stick fraction | breakaway mu_s (mean ± se, sd) | kinetic law | aging | creep | track correlation | time [s] |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut models = Vec::new();
    for run in RUNS {
        let t = std::time::Instant::now();
        let dir = out.join(run);
        let opts = IdentifyOptions {
            recordings: vec![data.join(format!("{run}.csv"))],
            rig: rig.clone(),
            out: dir.clone(),
            method: MethodArg::OutputError,
            no_diagnose: false,
            budget: frictionid::pipeline::belt::PASSES,
        };
        let w = match identify(&opts, &mut |_| {}) {
            Ok(w) => w,
            Err(e) => {
                let _ = writeln!(table, "| {run} | error: {e} |||||||||||");
                continue;
            }
        };
        let s = &w.summary;
        let st = &s["statistics"];
        let sf = &s["static_friction"];
        let law = s["kinetic"]
            .get(0)
            .map_or("not determined".to_string(), |l| l["equation"].as_str().unwrap_or("").to_string());
        let effect = |name: &str| {
            s["effects"].as_array().and_then(|a| a.iter().find(|e| e["name"] == name)).map_or(
                "not tested".to_string(),
                |e| {
                    let found = if e["found"].as_bool() == Some(true) { "found" } else { "rejected" };
                    match name {
                        "aging" => {
                            format!("{found} (beta {:.4} ± {:.4})", num(&e["beta"]), num(&e["se_beta"]))
                        }
                        "creep" => {
                            format!("{found} ({:.3} ± {:.3} of V)", num(&e["fraction"]), num(&e["se"]))
                        }
                        _ => format!("{found} ({:.2})", num(&e["lag_one"])),
                    }
                },
            )
        };
        let _ = writeln!(
            table,
            "| {run} | {} | {} | {:.4} ± {:.4} | {:.4} ± {:.4} | {:.3} | {:.4} ± {:.4}, {:.4} | {law} | {} | {} | {} | {:.1} |",
            st["regime"].as_str().unwrap_or("").replace('_', "-"),
            st["events"],
            num(&st["period"]["mean"]),
            num(&st["period"]["sd"]),
            num(&st["drop"]["mean"]),
            num(&st["drop"]["sd"]),
            num(&st["stick_fraction"]),
            num(&sf["mu_s"]["mean"]),
            num(&sf["se_mean"]),
            num(&sf["mu_s"]["sd"]),
            effect("aging"),
            effect("creep"),
            effect("position_dependent_static_friction"),
            t.elapsed().as_secs_f64()
        );
        if dir.join("model.toml").exists() {
            models.push(run);
        }
        eprintln!("{run}: {:.1} s", t.elapsed().as_secs_f64());
    }
    let mut cross = String::from(
        "| model from | run | measured regime | predicted regime | measured period [s] | predicted | measured drop | predicted | measured mu_s | model's mu_s |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for from in &models {
        let model = out.join(from).join("model.toml");
        let others: Vec<PathBuf> =
            RUNS.iter().filter(|r| r != &from).map(|r| data.join(format!("{r}.csv"))).collect();
        let opts = ValidateOptions {
            model: model.clone(),
            recordings: others,
            rig: rig.clone(),
            out: out.join(format!("{from}_elsewhere")),
        };
        let mu_model = std::fs::read_to_string(&model)
            .ok()
            .and_then(|t| frictionid::io::model_file::parse_model(&t, "model").ok())
            .and_then(|m| match m.model {
                frictionid::model::Model::SpringSlider(m) => Some(m.static_friction.mu_s),
                _ => None,
            })
            .unwrap_or(f64::NAN);
        match validate(&opts, &mut |_| {}) {
            Ok(w) => {
                for r in w.summary["runs"].as_array().into_iter().flatten() {
                    let name = std::path::Path::new(r["recording"].as_str().unwrap_or(""))
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    let (m, p) = (&r["measured"], &r["predicted"]);
                    let _ = writeln!(
                        cross,
                        "| {from} | {name} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |",
                        m["regime"].as_str().unwrap_or("").replace('_', "-"),
                        p["regime"].as_str().unwrap_or("").replace('_', "-"),
                        num(&m["period"]["mean"]),
                        num(&p["period"]["mean"]),
                        num(&m["drop"]["mean"]),
                        num(&p["drop"]["mean"]),
                        num(&r["measured_static_friction"]["mu_s"]["mean"]),
                        mu_model
                    );
                }
            }
            Err(e) => {
                let _ = writeln!(cross, "| {from} | error: {e} |||||||||");
            }
        }
    }
    let text = format!(
        "# The real spring-slider runs\n\n`cargo run --release --example slider_runs -- --data ../shared/data/stickslip --out reports/slider`\n\n\
         ## Identified on each run\n\n{table}\n## Each model on the other runs\n\n{cross}"
    );
    std::fs::write(out.join("README.md"), text).expect("write the table");
    print!("{}", std::fs::read_to_string(out.join("README.md")).unwrap_or_default());
}
