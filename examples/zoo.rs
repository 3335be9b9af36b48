//! The rig zoo: identify on belt rigs drawn at random, scored against the truth that made
//! each recording.
//!
//! ```sh
//! cargo run --release --example zoo -- --n 200 --seed 1 --out reports/zoo.md
//! ```
//!
//! Each recording is drawn from the ranges below, simulated with the model of MODEL.md,
//! given Gaussian sensor noise on x and phi and written as `t,x,phi` with a rig file that
//! holds the rig's constants and the belt speed (nothing of the friction or the effect).
//! A draw whose motion does not stick-slip to its end (at least five stick phases, stick
//! and slip both in its last quarter) is drawn again. Then `identify` with the diagnosis,
//! as the command runs it.
//!
//! Ranges (log-uniform where marked *): m* 0.1-5 kg; k1* 50-5000 N/m; k2/k1 0.3-1.5;
//! k3/k2 0.3-2; M/m 0.1-1 (M = J/r^2, r = 0.05 m); damping ratios of both bodies 0-5 %
//! (c1 = 2 zeta1 sqrt(k2 m), c2 = 2 zeta2 sqrt(k3 M)); mu0 0.2-1.5; |v_b|* 0.03-0.3 m/s,
//! either sign; the branches of MODEL.md §1 with every force level scaled by one factor*
//! 0.5-2 and then each by 0.75-1.33*, every velocity constant by 0.5-2* (t1 < t2 kept);
//! rate* 0.3-5 kHz; noise* 0.3-3 times the fixtures' (1e-5 m, 1e-4 rad); 5-60 s; start
//! at rest or stuck at belt speed. Every second recording is a control (no effect); the
//! others carry one effect of MODEL.md §2 in turn, at 0.5-2* times the sweep's size
//! (`examples/sweep.rs`: stribeck the drop Ts - Tc of a curved T+ (belt at v_b < 0),
//! dwell_time g 0.3, frictional_memory tau 5 ms, fade d 0.2, belt_speed_ripple eps 0.05,
//! pivot_friction Fp 0.1 N times the force scale), its other constants drawn too.
//!
//! Per recording: the exported model's output-error cost on the refinement's segments
//! against the true model's on the same segments; the exercised branch's curve error
//! over the speeds the truth reached (1st to 99th percentile of its slip speeds); how
//! many of the parameters given a standard error hold the truth within 2 of them; the
//! selected effect. `--only K` runs recording K alone and prints its details, `--keep
//! DIR` writes each recording, its rig file and its true model there.

use frictionid::identify::{identify, Identified, Options, Stage};
use frictionid::model::{
    to_toml, BeltFriction, BeltModel, BeltRig, BeltSpeedRipple, DwellTime, Effects, Fade, FrictionalMemory,
    Initial, Model, ModelFile, PivotFriction, SimulationSpec, Stribeck, TMinus, TPlus,
};
use frictionid::signal::noise;
use frictionid::sim::{simulate_belt, BeltRun, Settings};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// SplitMix64: a small, fixed generator, so that a seed names the same zoo on any machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn log_uniform(&mut self, a: f64, b: f64) -> f64 {
        (a.ln() + (b.ln() - a.ln()) * self.next()).exp()
    }
}

const EFFECTS: [&str; 6] =
    ["stribeck", "dwell_time", "frictional_memory", "fade", "belt_speed_ripple", "pivot_friction"];

/// One drawn recording: the true model and how it was run and measured.
#[derive(Clone)]
struct Draw {
    model: BeltModel,
    v_b: f64,
    rate: f64,
    duration: f64,
    noise: f64,
    stuck_start: bool,
    effect: Option<&'static str>,
    size: f64,
    /// Redraws before this one stick-slipped to its end.
    redraws: usize,
}

fn draw_once(rng: &mut Rng, effect: Option<&'static str>) -> Draw {
    let m = rng.log_uniform(0.1, 5.0);
    let k1 = rng.log_uniform(50.0, 5000.0);
    let k2 = k1 * rng.uniform(0.3, 1.5);
    let k3 = k2 * rng.uniform(0.3, 2.0);
    let big_m = m * rng.uniform(0.1, 1.0);
    let r = 0.05;
    let (z1, z2) = (rng.uniform(0.0, 0.05), rng.uniform(0.0, 0.05));
    let rig = BeltRig {
        m,
        j: big_m * r * r,
        r,
        k1,
        k2,
        k3,
        c1: 2.0 * z1 * (k2 * m).sqrt(),
        c2: 2.0 * z2 * (k3 * big_m).sqrt(),
    };
    let force = rng.log_uniform(0.5, 2.0);
    let mut level = |v: f64| v * force * rng.log_uniform(0.75, 1.33);
    let (ts_p, tmin_p, tinf_n, a1, a2) =
        (level(3.63), level(0.86), level(1.42), level(2.3929), level(2.1271));
    let mut speed = |v: f64| v * rng.log_uniform(0.5, 2.0);
    let (vmax_p, mut t1, mut t2) = (speed(0.27), speed(0.0342), speed(0.30529));
    if t1 > t2 {
        std::mem::swap(&mut t1, &mut t2);
    }
    let friction = BeltFriction {
        mu0: rng.uniform(0.2, 1.5),
        t_plus: TPlus { ts_p: ts_p.max(1.2 * tmin_p), tmin_p, vmax_p },
        t_minus: TMinus { tinf_n, a1, a2, t1, t2 },
    };
    let speed_b = rng.log_uniform(0.03, 0.3);
    let sign = if rng.next() < 0.5 { 1.0 } else { -1.0 };
    let rate = rng.log_uniform(300.0, 5000.0);
    let noise = rng.log_uniform(0.3, 3.0);
    let duration = rng.uniform(5.0, 60.0);
    let stuck_start = rng.next() < 0.5;
    let size = rng.log_uniform(0.5, 2.0);
    let mut model = BeltModel { rig, friction, effects: Effects::default() };
    // Stribeck curves T+, which only a belt at v_b < 0 exercises.
    let v_b = if effect == Some("stribeck") { -speed_b } else { sign * speed_b };
    let e = &mut model.effects;
    match effect {
        None => {}
        Some("stribeck") => {
            let tp = &model.friction.t_plus;
            let ts = tp.ts_p;
            let tc = (ts - size * (ts - tp.tmin_p)).max(0.15 * ts);
            e.stribeck = Some(Stribeck {
                tc,
                ts,
                vs: 0.3 * tp.vmax_p * rng.log_uniform(0.5, 2.0),
                delta: rng.uniform(1.0, 2.0),
            });
        }
        Some("dwell_time") => {
            e.dwell_time = Some(DwellTime { g: 0.3 * size, tau: 0.05 * rng.log_uniform(0.5, 2.0) })
        }
        Some("frictional_memory") => e.frictional_memory = Some(FrictionalMemory { tau: 0.005 * size }),
        Some("fade") => e.fade = Some(Fade { d: (0.2 * size).min(0.6), s0: 0.3 * rng.log_uniform(0.5, 2.0) }),
        Some("belt_speed_ripple") => {
            e.belt_speed_ripple = Some(BeltSpeedRipple {
                eps: 0.05 * size,
                f: rng.uniform(1.0, 8.0),
                psi: rng.uniform(0.0, std::f64::consts::TAU),
            })
        }
        Some("pivot_friction") => e.pivot_friction = Some(PivotFriction { fp: 0.1 * size * force }),
        Some(other) => panic!("unknown effect {other}"),
    }
    Draw { model, v_b, rate, duration, noise, stuck_start, effect, size, redraws: 0 }
}

fn run_of(d: &Draw) -> BeltRun {
    let initial = if d.stuck_start { Initial { v: d.v_b, ..Initial::default() } } else { Initial::default() };
    BeltRun { v_b: d.v_b, t0: 0.0, duration: d.duration, rate: Some(d.rate), initial }
}

/// Whether a run stick-slips to its end: five stick phases at least, and both stick and
/// slip in its last quarter.
fn stick_slips(mode: &[i8]) -> bool {
    let phases = mode.windows(2).filter(|w| w[0] != 0 && w[1] == 0).count();
    let tail = &mode[3 * mode.len() / 4..];
    phases >= 5 && tail.contains(&0) && tail.iter().any(|&m| m != 0)
}

/// The `k`-th recording of the zoo of `seed`: drawn again until it stick-slips.
fn draw(seed: u64, k: usize) -> (Draw, frictionid::sim::BeltTrajectory) {
    let mut rng = Rng(seed.wrapping_mul(1_000_003).wrapping_add(k as u64));
    let effect = if k % 2 == 0 { None } else { Some(EFFECTS[(k / 2) % EFFECTS.len()]) };
    let settings = Settings::new().with_rtol(1e-10).expect("a valid tolerance");
    for redraws in 0.. {
        let mut d = draw_once(&mut rng, effect);
        d.redraws = redraws;
        if let Ok(tr) = simulate_belt(&d.model, &run_of(&d), &settings, |_| {}) {
            if stick_slips(&tr.mode) {
                return (d, tr);
            }
        }
    }
    unreachable!()
}

fn rig_toml(d: &Draw) -> String {
    let r = &d.model.rig;
    format!(
        "kind = \"belt\"\n[rig]\nm = {}\nJ = {}\nr = {}\nk1 = {}\nk2 = {}\nk3 = {}\nc1 = {}\nc2 = {}\n[belt]\nv_b = {}\n",
        r.m, r.j, r.r, r.k1, r.k2, r.k3, r.c1, r.c2, d.v_b
    )
}

/// Write the noisy recording and its rig file into `dir`.
fn record(d: &Draw, tr: &frictionid::sim::BeltTrajectory, seed: u64, dir: &Path) -> (PathBuf, PathBuf) {
    let n = tr.t.len();
    let (nx, np) = (noise::gaussian(n, 2 * seed + 1), noise::gaussian(n, 2 * seed + 2));
    let mut csv = String::with_capacity(40 * n);
    csv.push_str("t,x,phi\n");
    for i in 0..n {
        writeln!(
            csv,
            "{},{:.10e},{:.10e}",
            tr.t[i],
            tr.x[i] + d.noise * 1e-5 * nx[i],
            tr.phi[i] + d.noise * 1e-4 * np[i]
        )
        .expect("a string");
    }
    let rec = dir.join("rec.csv");
    std::fs::write(&rec, csv).expect("write the recording");
    let rig = dir.join("rig.toml");
    std::fs::write(&rig, rig_toml(d)).expect("write the rig file");
    (rec, rig)
}

/// The true parameters in the order identify reports them: the nine base parameters, then
/// those of `effect` (when it is the true one).
fn truth(d: &Draw, effect: Option<&str>) -> Vec<f64> {
    let f = &d.model.friction;
    let (tp, tm) = (&f.t_plus, &f.t_minus);
    let mut v = vec![tp.ts_p, tp.tmin_p, tp.vmax_p, tm.tinf_n, tm.a1, tm.a2, tm.t1, tm.t2, f.mu0];
    let e = &d.model.effects;
    match effect {
        Some("stribeck") => e.stribeck.iter().for_each(|s| v.extend([s.tc, s.ts, s.vs, s.delta])),
        Some("dwell_time") => e.dwell_time.iter().for_each(|s| v.extend([s.g, s.tau])),
        Some("frictional_memory") => e.frictional_memory.iter().for_each(|s| v.push(s.tau)),
        Some("fade") => e.fade.iter().for_each(|s| v.extend([s.d, s.s0])),
        Some("belt_speed_ripple") => e.belt_speed_ripple.iter().for_each(|s| v.extend([s.eps, s.f, s.psi])),
        Some("pivot_friction") => e.pivot_friction.iter().for_each(|s| v.push(s.fp)),
        _ => {}
    }
    v
}

/// What one recording came to.
#[derive(Default)]
struct Outcome {
    error: Option<String>,
    selected: Option<String>,
    /// Exported model's cost over the truth's, and the base refinement's over the truth's.
    cost_ratio: f64,
    base_ratio: f64,
    curve_error: f64,
    covered: usize,
    with_se: usize,
    /// Parameters of the exercised branch and mu0 given no standard error.
    without_se: usize,
    missed: Vec<String>,
    capped: bool,
    seconds: f64,
}

/// The largest relative error of the exported model's branch `sign` against the truth's
/// over the 1st to 99th percentile of the truth's slip speeds on that branch.
fn curve_error(
    truth: &BeltModel,
    fitted: &BeltModel,
    tr: &frictionid::sim::BeltTrajectory,
    v_b: f64,
    sign: f64,
) -> f64 {
    let mut u: Vec<f64> =
        tr.v.iter().zip(&tr.mode).filter(|(_, &m)| m as f64 == sign).map(|(v, _)| (v - v_b).abs()).collect();
    if u.len() < 10 {
        return f64::NAN;
    }
    u.sort_by(f64::total_cmp);
    let (lo, hi) = (u[u.len() / 100], u[99 * u.len() / 100]);
    (0..=200)
        .map(|k| lo + (hi - lo) * k as f64 / 200.0)
        .map(|u| (fitted.branch(sign, u) - truth.branch(sign, u)).abs() / truth.branch(sign, u).abs())
        .fold(0.0, f64::max)
}

fn score(d: &Draw, tr: &frictionid::sim::BeltTrajectory, id: &Identified) -> Outcome {
    let mut o = Outcome::default();
    let settings = frictionid::identify::sim_settings();
    let exported = match &id.exported().model {
        Model::Belt(m) => m.clone(),
        Model::DrivenMass(_) => unreachable!("a belt rig"),
    };
    o.selected = id.diagnosis.as_ref().and_then(|g| g.selected.clone());
    if let Some(r) = &id.refined {
        let true_cost = r.cost_of(&d.model, &settings);
        o.base_ratio = r.cost_per_sample / true_cost;
        o.cost_ratio = r.cost_of(&exported, &settings) / true_cost;
        o.capped = r.fit.warnings.iter().any(|w| w.contains("cap"));
    }
    let sign = if d.v_b > 0.0 { -1.0 } else { 1.0 };
    o.curve_error = curve_error(&d.model, &exported, tr, d.v_b, sign);
    // The values and standard errors exported: the augmented fit's where an effect was added.
    let (values, se): (Vec<f64>, Vec<f64>) = match id.diagnosis.as_ref().and_then(|g| g.augmented.as_ref()) {
        Some(a) => (a.fit.theta.clone(), a.fit.stderr.clone()),
        None => (id.final_fit().params.to_vec(), id.final_fit().stderr.to_vec()),
    };
    let right = o.selected.as_deref() == d.effect;
    let t = truth(d, if right { d.effect } else { None });
    let names: Vec<String> = ["Ts_p", "Tmin_p", "vmax_p", "Tinf_n", "A1", "A2", "t1", "t2", "mu0"]
        .iter()
        .map(|s| s.to_string())
        .chain(
            frictionid::diagnose::effects::library()
                .into_iter()
                .find(|e| Some(e.name()) == o.selected.as_deref())
                .map(|e| e.params().iter().map(|p| p.name.to_string()).collect::<Vec<_>>())
                .unwrap_or_default(),
        )
        .collect();
    let exercised: Vec<usize> = if sign > 0.0 { vec![0, 1, 2, 8] } else { vec![3, 4, 5, 6, 7, 8] };
    for (i, (&v, &s)) in values.iter().zip(&se).enumerate().take(t.len()) {
        // A curved T+ has no linear constants to recover.
        if d.effect == Some("stribeck") && i < 3 {
            continue;
        }
        if !s.is_finite() {
            if exercised.contains(&i) {
                o.without_se += 1;
            }
            continue;
        }
        o.with_se += 1;
        let mut err = v - t[i];
        if names.get(i).map(String::as_str) == Some("psi") {
            err = (err + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        }
        if err.abs() <= 2.0 * s {
            o.covered += 1;
        } else {
            o.missed.push(format!("{} {:.4} ({:.1} se)", names[i], v / t[i], err / s));
        }
    }
    o
}

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().unwrap_or_else(|_| panic!("bad value for {name}")))
        .unwrap_or(default)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = arg(&args, "--n", 20);
    let seed: u64 = arg(&args, "--seed", 1);
    let out: String = arg(&args, "--out", String::new());
    let only: i64 = arg(&args, "--only", -1);
    let keep: String = arg(&args, "--keep", String::new());
    let dir = std::env::temp_dir().join(format!("frictionid-zoo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let started = Instant::now();
    let indices: Vec<usize> = if only >= 0 { vec![only as usize] } else { (0..n).collect() };
    let mut rows = Vec::new();
    for k in indices {
        let (d, tr) = draw(seed, k);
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
        let t = Instant::now();
        let opts = Options { recordings: vec![rec], rig, stage: Stage::OutputError, diagnose: true };
        let mut o = match identify(&opts, &mut |_| {}) {
            Ok(id) => {
                if only >= 0 {
                    for w in &id.warnings {
                        eprintln!("warning: {w}");
                    }
                    let f = id.final_fit();
                    for (i, nm) in ["Ts_p", "Tmin_p", "vmax_p", "Tinf_n", "A1", "A2", "t1", "t2", "mu0"]
                        .iter()
                        .enumerate()
                    {
                        eprintln!(
                            "{nm:8} {:12.6} ± {:10.3e}  truth {:12.6}",
                            f.params[i],
                            f.stderr[i],
                            truth(&d, None)[i]
                        );
                    }
                }
                score(&d, &tr, &id)
            }
            Err(e) => Outcome { error: Some(e.to_string()), ..Outcome::default() },
        };
        o.seconds = t.elapsed().as_secs_f64();
        let line = row(k, &d, &o);
        eprintln!("[{:6.0} s] {line}", started.elapsed().as_secs_f64());
        rows.push((d, o));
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

fn report(rows: &[(Draw, Outcome)], seed: u64, seconds: f64) -> String {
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
    writeln!(t, "`cargo run --release --example zoo -- --n {n} --seed {seed} --out reports/zoo.md`; the ranges are in `examples/zoo.rs`. {:.1} min of wall time on this machine.\n", seconds / 60.0).unwrap();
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
        target(
            &format!("`{e}` found (>= 90 %)"),
            pct(found, of.len()),
            90.0,
            true,
            format!("{found} of {} at 0.5-2x; {found1} of {} at 0.7-1.4x", of.len(), at1.len()),
        );
    }
    writeln!(t, "\nErrors (no model): {errors} of {n}. Median run {:.1} s.\n", {
        let mut s: Vec<f64> = rows.iter().map(|(_, o)| o.seconds).collect();
        s.sort_by(f64::total_cmp);
        s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
    })
    .unwrap();
    writeln!(t, "| # | m [kg] | k1 [N/m] | k2/k1 | k3/k2 | M/m | c1 [N s/m] | c2 [N s/m] | mu0 | v_b [m/s] | rate [Hz] | noise [x] | T [s] | start | effect | selected | base cost / truth | exported cost / truth | curve error [%] | within 2 se | exercised without se | outside 2 se (value / truth) | time [s] |").unwrap();
    writeln!(t, "|{}", "---|".repeat(23)).unwrap();
    for (k, (d, o)) in rows.iter().enumerate() {
        let line = row(k, d, o);
        writeln!(t, "{line}").unwrap();
    }
    t
}
