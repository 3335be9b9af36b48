//! Detection run: how often the diagnosis names the right effect against the
//! effect's size, at the fixtures' noise, and how often it names one on recordings
//! without any (the false-alarm rate).
//!
//! ```sh
//! cargo build --release --example detection
//! RAYON_NUM_THREADS=1 nice -n 10 target/release/examples/detection --reps 10 --budget-min 42 --out reports/detection.md
//! ```
//!
//! Each recording is made as `fixtures/make.sh` makes the effect fixtures (the model of
//! `fixtures/models/effect_NAME.toml`, 10 s at 1 kHz, Gaussian noise of 1e-5 m on x and
//! 1e-4 rad on phi, only t, x, phi written, the effect declared nowhere), with the
//! effect's size scaled and the noise seed varied (realisation r has seed 1000 + r; the
//! fixtures use 1 and 2). Then `identify` with the diagnosis, as the command runs it.
//!
//! The size of an effect is one number of its fixture scaled by the factor (1 = the
//! fixture's): `stribeck` the drop Ts - Tc of the curved T+ (Ts held, so the static
//! friction and the stick-slip stay); `dwell_time` g; `frictional_memory` tau;
//! `fade` d; `belt_speed_ripple` eps; `pivot_friction` Fp. Controls are the SI rig
//! without any effect (`si_pos.toml` and `si_neg.toml` in turn).
//!
//! `--keep DIR` copies the recording and rig file of every miss into DIR (named by
//! effect, size and seed), and `--only EFFECT:SIZE:SEED` (EFFECT `control` for the
//! controls) runs that one case (its files into DIR when `--keep` is given too) and
//! prints what was selected: a miss can be looked at alone.
//!
//! Cells are run realisation by realisation (every cell gets its first realisation
//! before any gets its second), so a run stopped by its time budget leaves every cell
//! with about the same count. A cell stops once it can no longer reach 9 of `reps`
//! (and the smaller sizes of that effect are then not run: a smaller effect is taken to
//! be found no more often); the table says so.

#[path = "common/args.rs"]
mod args;
use args::arg;
use frictionid::identify::Stage;
use frictionid::io::model_file::read_model;
use frictionid::model::{BeltModel, Initial, Model};
use frictionid::pipeline::belt::{identify, Options};
use frictionid::signal::noise;
use frictionid::sim::{simulate_belt, BeltRun, Settings};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One cell of the detection run: an effect (or none) at one size.
struct Cell {
    effect: Option<&'static str>,
    size: f64,
    found: usize,
    runs: usize,
    /// Names selected on the misses (what the diagnosis said instead).
    said: Vec<String>,
    seconds: f64,
    stopped: bool,
}

const EFFECTS: [&str; 6] =
    ["stribeck", "dwell_time", "frictional_memory", "fade", "belt_speed_ripple", "pivot_friction"];

/// The fixture's model of `effect` with its size scaled by `k` (see the module doc).
fn scaled(root: &Path, effect: &str, k: f64) -> BeltModel {
    let mf = read_model(&root.join(format!("fixtures/models/effect_{effect}.toml"))).expect("fixture model");
    let Model::Belt(mut m) = mf.model else { panic!("effect fixtures are belt models") };
    let e = &mut m.effects;
    match effect {
        "stribeck" => {
            let s = e.stribeck.as_mut().expect("stribeck fixture");
            s.tc = s.ts - k * (s.ts - s.tc);
        }
        "dwell_time" => e.dwell_time.as_mut().expect("fixture").g *= k,
        "frictional_memory" => e.frictional_memory.as_mut().expect("fixture").tau *= k,
        "fade" => e.fade.as_mut().expect("fixture").d *= k,
        "belt_speed_ripple" => e.belt_speed_ripple.as_mut().expect("fixture").eps *= k,
        "pivot_friction" => e.pivot_friction.as_mut().expect("fixture").fp *= k,
        other => panic!("unknown effect {other}"),
    }
    m
}

/// The control of realisation `seed`: the SI rig without any effect, `si_pos` and
/// `si_neg` in turn.
fn control(root: &Path, seed: u64) -> (BeltModel, f64) {
    let file =
        if seed.is_multiple_of(2) { "fixtures/models/si_pos.toml" } else { "fixtures/models/si_neg.toml" };
    let Model::Belt(m) = read_model(&root.join(file)).expect("control model").model else { panic!("belt") };
    (m, v_b_of(root, file))
}

fn v_b_of(root: &Path, file: &str) -> f64 {
    read_model(&root.join(file)).expect("model").simulation.v_b.expect("v_b in the fixture")
}

/// Simulate `model`, write the noisy recording and a rig file for it; returns both paths.
fn record(model: &BeltModel, v_b: f64, seed: u64, dir: &Path, rig_text: &str) -> (PathBuf, PathBuf) {
    let run = BeltRun { v_b, t0: 0.0, duration: 10.0, rate: Some(1000.0), initial: Initial::default() };
    let tr = simulate_belt(model, &run, &Settings::new(), |_| {}).expect("the fixture models simulate");
    let n = tr.t.len();
    let (nx, np) = (noise::gaussian(n, 2 * seed + 1), noise::gaussian(n, 2 * seed + 2));
    let mut csv = String::from("t,x,phi\n");
    for i in 0..n {
        writeln!(csv, "{},{:.10e},{:.10e}", tr.t[i], tr.x[i] + 1e-5 * nx[i], tr.phi[i] + 1e-4 * np[i])
            .unwrap();
    }
    let rec = dir.join("rec.csv");
    std::fs::write(&rec, csv).expect("write the recording");
    let rig = dir.join("rig.toml");
    std::fs::write(&rig, format!("{rig_text}\n[belt]\nv_b = {v_b}\n")).expect("write the rig file");
    (rec, rig)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps: usize = arg(&args, "--reps", 10);
    let budget = arg(&args, "--budget-min", 42.0) * 60.0;
    let out: String = arg(&args, "--out", String::new());
    let sizes: Vec<f64> = arg(&args, "--sizes", "1,0.5,0.25".to_string())
        .split(',')
        .map(|s| s.parse().expect("sizes are numbers"))
        .collect();
    let keep: String = arg(&args, "--keep", String::new());
    let only: String = arg(&args, "--only", String::new());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // The SI rig's constants, without its per-recording entries.
    let rig_text: String = std::fs::read_to_string(root.join("fixtures/models/si_rig.toml"))
        .expect("si_rig.toml")
        .split("[recordings.")
        .next()
        .expect("text")
        .to_string();
    let dir = std::env::temp_dir().join(format!("frictionid-detection-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let kept = |effect: Option<&str>, size: f64, seed: u64, rec: &Path, rig: &Path| {
        if keep.is_empty() {
            return;
        }
        let stem = format!("{}_x{size}_seed{seed}", effect.unwrap_or("control"));
        std::fs::create_dir_all(&keep).expect("the --keep folder");
        std::fs::copy(rec, Path::new(&keep).join(format!("{stem}.csv"))).expect("copy the recording");
        std::fs::copy(rig, Path::new(&keep).join(format!("{stem}.toml"))).expect("copy the rig file");
    };
    if !only.is_empty() {
        let parts: Vec<&str> = only.split(':').collect();
        let [effect, size, seed] = parts[..] else { panic!("--only EFFECT:SIZE:SEED") };
        let (size, seed): (f64, u64) = (size.parse().expect("a size"), seed.parse().expect("a seed"));
        let (model, v_b) = if effect == "control" {
            control(root, seed)
        } else {
            (scaled(root, effect, size), v_b_of(root, &format!("fixtures/models/effect_{effect}.toml")))
        };
        let (rec, rig) = record(&model, v_b, seed, &dir, &rig_text);
        kept(Some(effect).filter(|e| *e != "control"), size, seed, &rec, &rig);
        let opts =
            Options { recordings: vec![rec], rig, stage: Stage::OutputError, diagnose: true, budget: None };
        let selected = identify(&opts, &mut |_| {}).map(|id| id.diagnosis.and_then(|d| d.selected));
        println!("{effect} x{size} seed {seed}: selected {selected:?}");
        let _ = std::fs::remove_dir_all(&dir);
        return;
    }
    let need = (9 * reps).div_ceil(10);
    let mut cells: Vec<Cell> = std::iter::once((None, 0.0))
        .chain(EFFECTS.iter().flat_map(|e| sizes.iter().map(move |&k| (Some(*e), k))))
        .map(|(effect, size)| Cell {
            effect,
            size,
            found: 0,
            runs: 0,
            said: vec![],
            seconds: 0.0,
            stopped: false,
        })
        .collect();
    let started = Instant::now();
    let mut out_of_time = false;
    'reps: for r in 0..reps {
        for c in 0..cells.len() {
            if cells[c].stopped {
                continue;
            }
            if started.elapsed().as_secs_f64() > budget {
                out_of_time = true;
                break 'reps;
            }
            let seed = 1000 + r as u64;
            let (model, v_b) = match cells[c].effect {
                None => control(root, seed),
                Some(e) => (
                    scaled(root, e, cells[c].size),
                    v_b_of(root, &format!("fixtures/models/effect_{e}.toml")),
                ),
            };
            let t = Instant::now();
            let (rec, rig) = record(&model, v_b, seed, &dir, &rig_text);
            let opts = Options {
                recordings: vec![rec],
                rig,
                stage: Stage::OutputError,
                diagnose: true,
                budget: None,
            };
            let selected = match identify(&opts, &mut |_| {}) {
                Ok(id) => id.diagnosis.and_then(|d| d.selected),
                Err(e) => Some(format!("error: {e}")),
            };
            let cell = &mut cells[c];
            cell.seconds += t.elapsed().as_secs_f64();
            cell.runs += 1;
            if selected.as_deref() == cell.effect {
                cell.found += 1;
            } else {
                kept(cell.effect, cell.size, seed, &opts.recordings[0], &opts.rig);
                cell.said.push(selected.unwrap_or_else(|| "none".into()));
            }
            eprintln!(
                "[{:6.0} s] {} x{} seed {seed}: {}/{} ({:.1} s)",
                started.elapsed().as_secs_f64(),
                cell.effect.unwrap_or("control"),
                cell.size,
                cell.found,
                cell.runs,
                t.elapsed().as_secs_f64()
            );
            // Misses beyond reps - need: 9 of reps is out of reach.
            if cell.effect.is_some() && cell.runs - cell.found > reps - need {
                cell.stopped = true;
                let (e, k) = (cell.effect, cell.size);
                for other in cells.iter_mut().filter(|o| o.effect == e && o.size < k) {
                    other.stopped = true;
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let elapsed = started.elapsed().as_secs_f64();
    let table = table(&cells, &sizes, reps, need, elapsed, out_of_time);
    print!("{table}");
    if !out.is_empty() {
        std::fs::write(&out, &table).expect("write the table");
    }
}

/// The markdown table: per effect, found / run at each size and the smallest size found
/// at least `need` times of `reps`; the controls' false alarms.
fn table(cells: &[Cell], sizes: &[f64], reps: usize, need: usize, elapsed: f64, out_of_time: bool) -> String {
    let mut t = String::new();
    let head: Vec<String> = sizes.iter().map(|k| format!("{k}x")).collect();
    writeln!(t, "| effect (size: the fixture's value times) | {} | smallest size found {need} of {reps} | mean run [s] |", head.join(" | ")).unwrap();
    writeln!(t, "|---|{}---|---|", "---|".repeat(sizes.len())).unwrap();
    for e in EFFECTS {
        let row: Vec<&Cell> = cells.iter().filter(|c| c.effect == Some(e)).collect();
        let entries: Vec<String> = row
            .iter()
            .map(|c| match c.runs {
                0 => "not run".to_string(),
                n => {
                    let misses =
                        if c.said.is_empty() { String::new() } else { format!(" ({})", summarise(&c.said)) };
                    format!("{}/{n}{misses}", c.found)
                }
            })
            .collect();
        let smallest =
            row.iter().filter(|c| c.runs == reps && c.found >= need).map(|c| c.size).fold(f64::NAN, f64::min);
        let runs: usize = row.iter().map(|c| c.runs).sum();
        let secs: f64 = row.iter().map(|c| c.seconds).sum();
        writeln!(
            t,
            "| `{e}` | {} | {} | {:.1} |",
            entries.join(" | "),
            if smallest.is_nan() { "none of those run".into() } else { format!("{smallest}x") },
            secs / runs.max(1) as f64
        )
        .unwrap();
    }
    let ctrl = cells.iter().find(|c| c.effect.is_none()).expect("controls");
    let alarms = ctrl.runs - ctrl.found;
    writeln!(
        t,
        "\nControls (no effect, `si_pos` and `si_neg` in turn): {alarms} false alarm(s) in {} ({}), mean run {:.1} s.",
        ctrl.runs,
        if ctrl.said.is_empty() { "none selected every time".to_string() } else { summarise(&ctrl.said) },
        ctrl.seconds / ctrl.runs.max(1) as f64
    )
    .unwrap();
    writeln!(
        t,
        "Total {:.1} min of wall time{}.",
        elapsed / 60.0,
        if out_of_time { "; stopped by the time budget before every realisation ran" } else { "" }
    )
    .unwrap();
    t
}

/// "fade x2, none x1": what the diagnosis said on the misses.
fn summarise(said: &[String]) -> String {
    let mut names: Vec<&String> = said.iter().collect();
    names.sort();
    names.dedup();
    names
        .iter()
        .map(|n| format!("{n} x{}", said.iter().filter(|s| s == n).count()))
        .collect::<Vec<_>>()
        .join(", ")
}
