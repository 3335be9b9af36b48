//! The rig zoo's draws and scores, shared by the zoo example and its test (see main.rs).
#![allow(dead_code)]

use frictionid::identify::Stage;
use frictionid::model::{
    BeltFriction, BeltModel, BeltRig, BeltSpeedRipple, DwellTime, Effects, Fade, FrictionalMemory, Initial,
    Model, PivotFriction, Stribeck, TMinus, TPlus,
};
use frictionid::pipeline::belt::{identify, Identified, Options};
use frictionid::signal::noise;
use frictionid::sim::{simulate_belt, BeltRun, Settings};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// SplitMix64: a small, fixed generator, so that a seed names the same zoo on any machine.
pub struct Rng(u64);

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

pub const EFFECTS: [&str; 6] =
    ["stribeck", "dwell_time", "frictional_memory", "fade", "belt_speed_ripple", "pivot_friction"];

/// One drawn recording: the true model and how it was run and measured.
#[derive(Clone)]
pub struct Draw {
    pub model: BeltModel,
    pub v_b: f64,
    pub rate: f64,
    pub duration: f64,
    pub noise: f64,
    pub stuck_start: bool,
    pub effect: Option<&'static str>,
    pub size: f64,
    /// Redraws before this one stick-slipped to its end.
    pub redraws: usize,
}

fn draw_once(rng: &mut Rng, effect: Option<&'static str>, longest: f64) -> Draw {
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
    let duration = rng.uniform(5.0, longest.max(5.0));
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

pub fn run_of(d: &Draw) -> BeltRun {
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

/// The `k`-th recording of the zoo of `seed`, at most `longest` seconds long (60 in the
/// zoo): drawn again until it stick-slips.
pub fn draw(seed: u64, k: usize, longest: f64) -> (Draw, frictionid::sim::BeltTrajectory) {
    let mut rng = Rng(seed.wrapping_mul(1_000_003).wrapping_add(k as u64));
    let effect = if k.is_multiple_of(2) { None } else { Some(EFFECTS[(k / 2) % EFFECTS.len()]) };
    let settings = Settings::new().with_rtol(1e-10).expect("a valid tolerance");
    for redraws in 0.. {
        let mut d = draw_once(&mut rng, effect, longest);
        d.redraws = redraws;
        if let Ok(tr) = simulate_belt(&d.model, &run_of(&d), &settings, |_| {}) {
            if stick_slips(&tr.mode) {
                return (d, tr);
            }
        }
    }
    unreachable!()
}

pub fn rig_toml(d: &Draw) -> String {
    let r = &d.model.rig;
    format!(
        "kind = \"belt\"\n[rig]\nm = {}\nJ = {}\nr = {}\nk1 = {}\nk2 = {}\nk3 = {}\nc1 = {}\nc2 = {}\n[belt]\nv_b = {}\n",
        r.m, r.j, r.r, r.k1, r.k2, r.k3, r.c1, r.c2, d.v_b
    )
}

/// Write the noisy recording and its rig file into `dir`.
pub fn record(d: &Draw, tr: &frictionid::sim::BeltTrajectory, seed: u64, dir: &Path) -> (PathBuf, PathBuf) {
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
pub fn truth(d: &Draw, effect: Option<&str>) -> Vec<f64> {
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
#[derive(Clone, Default)]
pub struct Outcome {
    pub error: Option<String>,
    pub selected: Option<String>,
    /// Exported model's cost over the truth's, and the base refinement's over the truth's.
    pub cost_ratio: f64,
    pub base_ratio: f64,
    pub curve_error: f64,
    pub covered: usize,
    pub with_se: usize,
    /// Parameters of the exercised branch and mu0 given no standard error.
    pub without_se: usize,
    pub missed: Vec<String>,
    /// Whether the data tell the drawn effect from the base model: the truth's
    /// chi-square below the refined base's by more than the diagnosis's BIC margin and
    /// the effect's parameters' penalty (ln n each) on all data. (Where they do not, the
    /// BIC rule is not expected to select it: the truth itself would not pass.)
    pub told: bool,
    pub capped: bool,
    /// Whether identify warned that its model does not explain the recording.
    pub misfit: bool,
    pub seconds: f64,
    /// Simulations of the recording identify's work came to (its budget's unit).
    pub passes: f64,
}

/// The largest relative error of the exported model's branch `sign` against the truth's
/// over the 1st to 99th percentile of the truth's slip speeds on that branch in contact
/// (a block lifted off the belt feels no branch).
pub fn curve_error(
    truth: &BeltModel,
    fitted: &BeltModel,
    tr: &frictionid::sim::BeltTrajectory,
    v_b: f64,
    sign: f64,
) -> f64 {
    let mut u: Vec<f64> =
        tr.v.iter()
            .zip(&tr.mode)
            .zip(&tr.f)
            .filter(|((_, &m), &f)| m as f64 == sign && f != 0.0)
            .map(|((v, _), _)| (v - v_b).abs())
            .collect();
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

pub fn score(d: &Draw, tr: &frictionid::sim::BeltTrajectory, id: &Identified) -> Outcome {
    let mut o = Outcome::default();
    let settings = frictionid::identify::sim_settings();
    let exported = match &id.exported().model {
        Model::Belt(m) => m.clone(),
        _ => unreachable!("a belt rig"),
    };
    o.selected = id.diagnosis.as_ref().and_then(|g| g.selected.clone());
    o.passes = id.work.passes;
    o.misfit = id.misfit().is_some();
    if let Some(r) = &id.refined {
        let true_cost = r.cost_of(&d.model, &settings);
        let base = frictionid::identify::belt_model(&d.model.rig, &r.fit.params);
        let base_cost = r.cost_of(&base, &settings);
        o.base_ratio = base_cost / true_cost;
        let n = 2.0 * r.samples as f64;
        let added = frictionid::diagnose::effects::library()
            .into_iter()
            .find(|e| Some(e.name()) == d.effect)
            .map_or(0.0, |e| e.added());
        o.told = n * (base_cost - true_cost) > frictionid::diagnose::BIC_MARGIN + added * n.ln();
        o.cost_ratio = r.cost_of(&exported, &settings) / true_cost;
        if std::env::var_os("ZOO_COSTS").is_some() {
            let fitted = r.cost_of(&exported, &settings);
            eprintln!(
                "cost per sample: exported {fitted:.6}, truth {true_cost:.6}; chi-square gap {:.2} over {} samples",
                2.0 * r.samples as f64 * (fitted - true_cost),
                r.samples
            );
        }
        o.capped = r.fit.warnings.iter().any(|w| w.about == frictionid::identify::fit::About::Capped);
    }
    let sign = if d.v_b > 0.0 { -1.0 } else { 1.0 };
    o.curve_error = curve_error(&d.model, &exported, tr, d.v_b, sign);
    // The values and standard errors exported: the augmented fit's where an effect was added.
    let (values, se): (Vec<f64>, Vec<f64>) = match id.diagnosis.as_ref().and_then(|g| g.augmented.as_ref()) {
        Some(a) => (a.fit.theta.clone(), a.fit.stderr.clone()),
        None => (id.final_fit().params.to_vec(), id.final_fit().stderr.to_vec()),
    };
    let (mut values, mut se) = (values, se);
    // The two exponentials of T- are the same law with their labels swapped.
    if values[6] > values[7] {
        values.swap(4, 5);
        values.swap(6, 7);
        se.swap(4, 5);
        se.swap(6, 7);
    }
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

/// Draw recording `k` of the zoo of `seed`, write it into `dir`, identify it with the
/// diagnosis and score the result.
pub fn run_one(seed: u64, k: usize, longest: f64, dir: &Path) -> (Draw, Outcome) {
    let (d, tr) = draw(seed, k, longest);
    let (rec, rig) = record(&d, &tr, seed * 10_000 + k as u64, dir);
    let o = identify_scored(&d, &tr, rec, rig, false);
    (d, o)
}

/// Identify recording `rec` of draw `d` (its true run `tr`) with the diagnosis and score
/// the result; `show` prints the fit's warnings and values against the truth.
pub fn identify_scored(
    d: &Draw,
    tr: &frictionid::sim::BeltTrajectory,
    rec: PathBuf,
    rig: PathBuf,
    show: bool,
) -> Outcome {
    let t = Instant::now();
    let opts =
        Options { recordings: vec![rec], rig, stage: Stage::OutputError, diagnose: true, budget: None };
    // (Shown: each stage's time.)
    let mut stage = (String::new(), Instant::now());
    let mut on_stage = |name: &str| {
        if show && !stage.0.is_empty() {
            eprintln!("{:7.2} s {}", stage.1.elapsed().as_secs_f64(), stage.0);
        }
        stage = (name.to_string(), Instant::now());
    };
    let result = identify(&opts, &mut on_stage);
    on_stage("");
    let mut o = match result {
        Ok(id) => {
            if show {
                for (i, round) in id.diagnosis.iter().flat_map(|d| &d.rounds).enumerate() {
                    for c in &round.candidates {
                        eprintln!(
                            "round {i}: {:18} z {:8.2} fitted {:5} delta BIC {:10.1}  {}",
                            c.name,
                            c.z,
                            c.fitted,
                            c.delta_bic.unwrap_or(f64::NAN),
                            c.detail
                        );
                    }
                }
                for w in &id.warnings {
                    eprintln!("warning: {w}");
                }
                if let Some(r) = &id.refined {
                    eprintln!(
                        "refinement: {} segments, cost per sample {:.4} -> {:.4} in {} iterations",
                        r.segments, r.cost_per_sample_before, r.cost_per_sample, r.fit.iterations
                    );
                    let settings = frictionid::identify::sim_settings();
                    let fitted = frictionid::identify::belt_model(&d.model.rig, &r.fit.params);
                    // The segments where the fit and the truth differ most.
                    let a = r.segment_costs(&fitted, &settings);
                    let b = r.segment_costs(&d.model, &settings);
                    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                        if *x > 3.0 * y || *y > 3.0 * x {
                            eprintln!("segment {k}: squared residual fitted {x:.1}, truth {y:.1}");
                        }
                    }
                }
                let f = id.final_fit();
                for (i, nm) in
                    ["Ts_p", "Tmin_p", "vmax_p", "Tinf_n", "A1", "A2", "t1", "t2", "mu0"].iter().enumerate()
                {
                    eprintln!(
                        "{nm:8} {:12.6} ± {:10.3e}  truth {:12.6}  equation error {:12.6}",
                        f.params[i],
                        f.stderr[i],
                        truth(d, None)[i],
                        id.equation_error.params[i]
                    );
                }
            }
            score(d, tr, &id)
        }
        Err(e) => Outcome { error: Some(e.to_string()), ..Outcome::default() },
    };
    o.seconds = t.elapsed().as_secs_f64();
    o
}
