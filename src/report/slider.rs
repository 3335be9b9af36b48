//! Reports of the spring-block slider: `model.toml` (where a law was fitted),
//! `summary.json`, `report.md` and the figures (the recording with its slips simulated
//! from their measured starts, a zoom of a few cycles, the friction characteristic with
//! the law's band over the speeds reached, the breakaways against the stick time).

use super::identify::Written;
use super::{draw_panels, Folder, Panel, Series, FITTED, LIFTED, MEASURED, SIMULATED};
use crate::error::Result;
use crate::identify::slider::{replay, Event, LawFit, Processed, Regime, Spread, Statistics};
use crate::io::model_file::to_toml;
use crate::model::slider::SliderModel;
use crate::model::{Model, ModelFile, SimulationSpec};
use crate::pipeline::slider::{Predicted, SliderIdentified, SliderValidated, UNDETERMINED};
use crate::sim::slider::SliderTrajectory;
use serde_json::json;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The figure of a simulated slider run: force and speed against time.
pub fn run_figure(path: &Path, tr: &SliderTrajectory) -> Result<()> {
    let panels = vec![
        super::panel("spring force", "t [s]", "F / N", Series::line(&tr.t, &tr.f, SIMULATED, "F / N"), true),
        super::panel("slider speed", "t [s]", "v [m/s]", Series::line(&tr.t, &tr.v, SIMULATED, "v"), true),
    ];
    draw_panels(path, 2, 1, "spring-slider run", &panels)
}

/// The exported model's file: the law's and the static friction's standard errors.
fn model_file(id: &SliderIdentified, m: &SliderModel) -> ModelFile {
    let mut stderr = BTreeMap::new();
    if let Some(fit) = id.laws.first() {
        for (name, se) in fit.law.names().iter().zip(fit.se()) {
            if se.is_finite() {
                stderr.insert(name.to_string(), se);
            }
        }
    }
    // The recording's drive direction, which the processing had turned forward.
    let mut m = m.clone();
    m.rig.v_drive *= id.p.direction;
    match &id.aging {
        Some(a) if m.effects.aging.is_some() => {
            stderr.insert("beta".into(), a.se_beta);
        }
        _ => {
            stderr.insert("mu_s".into(), id.breakaways.se_mean);
        }
    }
    stderr.retain(|_, v| v.is_finite());
    ModelFile {
        model: Model::SpringSlider(m),
        stderr,
        simulation: SimulationSpec {
            duration: Some(id.p.len() as f64 * id.p.dt),
            rate: Some(1.0 / id.p.dt),
            ..Default::default()
        },
    }
}

fn law_json(fit: &LawFit) -> serde_json::Value {
    let params: serde_json::Map<String, serde_json::Value> = fit
        .law
        .names()
        .iter()
        .zip(fit.law.params())
        .zip(fit.se())
        .map(|((n, v), se)| {
            let determined = se < UNDETERMINED * v.abs();
            (n.to_string(), json!({"value": v, "se": if se.is_finite() { json!(se) } else { json!(null) }, "determined": determined}))
        })
        .collect();
    json!({
        "law": fit.law.name(),
        "equation": fit.law.equation(),
        "params": params,
        "bic": fit.bic,
        "rms": fit.rms,
        "samples": fit.n,
        "effective_samples": fit.n_eff,
        "converged": fit.converged,
        "iterations": fit.iterations,
    })
}

fn predicted_json(p: &Predicted) -> serde_json::Value {
    json!(p)
}

pub fn summary(id: &SliderIdentified) -> serde_json::Value {
    let mut v = fields(id);
    super::summary::stamp(&mut v, "identify");
    v
}

/// The summary's fields, before [`super::summary::stamp`].
fn fields(id: &SliderIdentified) -> serde_json::Value {
    let p = &id.p;
    let model_json = |m: &SliderModel, e: Option<f64>| {
        let errors = id.errors;
        json!({
            "params": toml::Value::try_from(m).ok().and_then(|v| serde_json::to_value(v).ok()),
            "nrmse_x": errors.map(|e| e.nrmse_x),
            "nrmse_v": errors.map(|e| e.nrmse_v),
            "friction_rmse": errors.map(|e| e.friction_rmse),
            "breakaway_rmse": e,
        })
    };
    let mut effects = Vec::new();
    if let Some(a) = &id.aging {
        effects.push(
            json!({"name": "aging", "score": a.lr, "p_value": a.p_value, "selected": id.augmented.is_some(),
            "found": a.found, "beta": a.beta, "se_beta": a.se_beta, "tau": a.tau,
            "breakaway_rmse_before": a.rms_before, "breakaway_rmse_after": a.rms_after}),
        );
    }
    if let Some(c) = &id.creep {
        effects.push(json!({"name": "creep", "score": c.z, "selected": false, "found": c.found,
            "fraction": c.fraction, "se": c.se, "modelled": false}));
    }
    if let Some(t) = &id.track {
        effects.push(json!({"name": "position_dependent_static_friction", "score": t.z, "selected": false,
            "found": t.found, "lag_one": t.lag_one, "modelled": false}));
    }
    json!({
        "kind": "spring_slider",
        "recording": p.file,
        "rig": {"m": p.rig.m, "k": p.rig.k, "V": p.rig.v_drive * p.direction, "N": p.rig.n()},
        "processing": {"cutoff_hz": p.cutoff, "spikes_replaced": p.spikes, "sigma_f": p.sigma_f,
            "sigma_v": p.sigma_v, "slip_threshold": p.threshold},
        "statistics": id.stats,
        "static_friction": id.breakaways,
        "kinetic": id.laws.iter().map(law_json).collect::<Vec<_>>(),
        "speeds_reached": [id.speeds.0, id.speeds.1],
        "band": id.band.iter().map(|(u, m, h)| json!([u, m, h])).collect::<Vec<_>>(),
        "base": id.base.as_ref().map(|m| model_json(m, id.aging.as_ref().map(|a| a.rms_before).or(Some(id.breakaways.mu_s.sd)))),
        "augmented": id.augmented.as_ref().map(|m| model_json(m, id.aging.as_ref().map(|a| a.rms_after))),
        "predicted": {"base": id.predicted_base.as_ref().map(predicted_json),
                      "augmented": id.predicted_augmented.as_ref().map(predicted_json)},
        "effects": effects,
        "selected_effect": id.selected(),
        "warnings": id.warnings,
    })
}

/// Measured force with the slips the law simulates from their measured starts (NaN
/// between them, so each is its own line).
fn overlay(p: &Processed, ev: &[Event], fit: Option<&LawFit>) -> (Vec<f64>, Vec<f64>) {
    let mut t = Vec::new();
    let mut f = Vec::new();
    if let Some(fit) = fit {
        for (start, fs, _) in replay(p, ev, &fit.law, Some(&fit.offsets)) {
            for (k, v) in fs.iter().enumerate() {
                t.push(p.time(start + k));
                f.push(*v);
            }
            t.push(f64::NAN);
            f.push(f64::NAN);
        }
    }
    (t, f)
}

fn figures(out: &Path, id: &SliderIdentified) -> Result<Vec<PathBuf>> {
    let p = &id.p;
    let t: Vec<f64> = (0..p.len()).map(|i| p.time(i)).collect();
    let (ts, fs) = overlay(p, &id.events, id.laws.first());
    // A zoom of about five cycles from the middle of the recording.
    let (z0, z1) = match id.events.len() {
        n if n >= 6 => {
            let a = &id.events[n / 2 - 3];
            let b = &id.events[n / 2 + 2];
            (a.breakaway.saturating_sub(10), (b.arrest + 10).min(p.len() - 1))
        }
        _ => (0, p.len() - 1),
    };
    let (zt0, zt1) = (p.time(z0), p.time(z1));
    let keep: Vec<usize> =
        (0..ts.len()).filter(|&i| (ts[i] >= zt0 && ts[i] <= zt1) || ts[i].is_nan()).collect();
    let zts: Vec<f64> = keep.iter().map(|&i| ts[i]).collect();
    let zfs: Vec<f64> = keep.iter().map(|&i| fs[i]).collect();
    let law_label = id
        .laws
        .first()
        .map_or("no law".to_string(), |f| format!("{} law, slips from their starts", f.law.name()));
    let mut slip_v = Vec::new();
    let mut slip_mu = Vec::new();
    for e in &id.events {
        slip_v.extend_from_slice(&p.v[e.slip_start..=e.slip_end]);
        slip_mu.extend_from_slice(&p.mu[e.slip_start..=e.slip_end]);
    }
    let bu: Vec<f64> = id.band.iter().map(|b| b.0).collect();
    let bm: Vec<f64> = id.band.iter().map(|b| b.1).collect();
    let bl: Vec<f64> = id.band.iter().map(|b| b.1 - b.2).collect();
    let bh: Vec<f64> = id.band.iter().map(|b| b.1 + b.2).collect();
    let mut curve = vec![Series::dots(&slip_v, &slip_mu, LIFTED, "f + (m/k) f'' in slip")];
    if !bu.is_empty() {
        curve.push(Series::line(&bu, &bm, FITTED, "mu_k(v)"));
        curve.push(Series::line(&bu, &bl, SIMULATED, "95 % band"));
        curve.push(Series::line(&bu, &bh, SIMULATED, ""));
    }
    let panels = vec![
        Panel {
            title: format!("{}: measured and simulated slips", p.name),
            x_label: "t [s]",
            y_label: "F / N",
            series: vec![
                Series::line(&t, &p.clean, MEASURED, "measured"),
                Series::line(&ts, &fs, SIMULATED, &law_label),
            ],
            monotone_x: true,
        },
        Panel {
            title: format!("zoom: {zt0:.3} to {zt1:.3} s"),
            x_label: "t [s]",
            y_label: "F / N",
            series: vec![
                Series::line(&t[z0..=z1], &p.clean[z0..=z1], MEASURED, "measured"),
                Series::line(&zts, &zfs, SIMULATED, "simulated"),
            ],
            monotone_x: true,
        },
        Panel {
            title: "friction characteristic over the speeds reached".into(),
            x_label: "v [m/s]",
            y_label: "mu",
            series: curve,
            monotone_x: false,
        },
    ];
    let overlay_path = out.join("overlay.png");
    draw_panels(&overlay_path, 3, 1, &format!("spring slider: {}", p.file), &panels)?;
    let mut files = vec![overlay_path];
    let rate = p.rig.loading_rate();
    let pts: Vec<(f64, f64)> = id
        .events
        .windows(2)
        .map(|w| ((w[1].f_b - w[0].f_a) / rate, w[1].f_b))
        .filter(|x| x.0 > 0.0)
        .collect();
    if pts.len() >= 3 {
        let st: Vec<f64> = pts.iter().map(|x| x.0).collect();
        let fb: Vec<f64> = pts.iter().map(|x| x.1).collect();
        let t_max = st.iter().copied().fold(0.0f64, f64::max);
        let grid: Vec<f64> = (0..=100).map(|k| t_max * k as f64 / 100.0).collect();
        let mut series = vec![Series::dots(&st, &fb, MEASURED, "breakaway")];
        let aged: Vec<f64>;
        if let Some(a) = id.aging.as_ref().filter(|a| a.found) {
            aged = grid.iter().map(|t| a.mu_s + a.beta * (t / a.tau).ln_1p()).collect();
            series.push(Series::line(&grid, &aged, SIMULATED, "aging law"));
        }
        let panel = Panel {
            title: "breakaway against the stick time before it".into(),
            x_label: "stick time (f_b - f_a) / (k V / N) [s]",
            y_label: "f_b",
            series,
            monotone_x: false,
        };
        let path = out.join("breakaways.png");
        draw_panels(&path, 1, 1, &format!("static friction: {}", p.name), &[panel])?;
        files.push(path);
    }
    Ok(files)
}

/// One row of the statistics table: measured or predicted.
fn row(s: &mut String, label: &str, regime: Regime, events: usize, period: Spread, drop: Spread, stick: f64) {
    let _ = writeln!(
        s,
        "| {label} | {} | {events} | {:.4} ± {:.4} | {:.4} ± {:.4} | {stick:.3} |",
        regime.words(),
        period.mean,
        period.sd,
        drop.mean,
        drop.sd,
    );
}

fn stats_rows(s: &mut String, label: &str, st: &Statistics) {
    row(s, label, st.regime, st.events, st.period, st.drop, st.stick_fraction);
}

fn predicted_row(s: &mut String, label: &str, p: &Predicted) {
    row(s, label, p.regime, p.events, p.period, p.drop, p.stick_fraction);
}

const STATS_HEAD: &str =
    "| | regime | events | period [s] | drop (F/N) | stick fraction |\n|---|---|---|---|---|---|";

fn markdown(id: &SliderIdentified) -> String {
    let p = &id.p;
    let mut s = String::new();
    let _ = writeln!(s, "# Spring slider: {}\n", p.file);
    let _ = writeln!(
        s,
        "Rig: m = {} kg, k = {} N/m, V = {:e} m/s, N = {:.5} N (slider on its spring at {:.3} Hz; loading rate k V / N = {:.5} /s).\n",
        p.rig.m,
        p.rig.k,
        p.rig.v_drive * p.direction,
        p.rig.n(),
        p.rig.omega() / (2.0 * std::f64::consts::PI),
        p.rig.loading_rate()
    );
    let _ = writeln!(
        s,
        "Processing: {} spikes replaced (Hampel filter); zero-phase elliptic low-pass at {:.1} Hz; force noise {:.2e} (over N), \
         speed noise {:.2e} m/s; slip where the speed exceeds {:.2e} m/s.\n",
        p.spikes, p.cutoff, p.sigma_f, p.sigma_v, p.threshold
    );
    let _ = writeln!(s, "## Stick-slip statistics\n\n{STATS_HEAD}");
    stats_rows(&mut s, "measured", &id.stats);
    if let Some(pb) = &id.predicted_base {
        predicted_row(&mut s, "base model", pb);
    }
    if let Some(pa) = &id.predicted_augmented {
        predicted_row(&mut s, "with aging", pa);
    }
    let _ = writeln!(
        s,
        "\nThe loading rate in stick is {:.3} times k V / N. Model rows: the recording's duration simulated {} times \
         from its first state, each stick phase's breakaway drawn from the static friction's distribution.\n",
        id.stats.loading_ratio,
        crate::pipeline::slider::PREDICTION_SEEDS
    );
    let b = &id.breakaways;
    let _ = writeln!(
        s,
        "## Static friction (breakaways)\n\n{} breakaways: mean {:.5} ± {:.5} (standard error, lag-one correlation {:.2}), \
         standard deviation {:.5}; quantiles 5/25/50/75/95 %: {}.\n",
        b.mu_s.n,
        b.mu_s.mean,
        b.se_mean,
        b.lag_one,
        b.mu_s.sd,
        b.quantiles.iter().map(|q| format!("{q:.4}")).collect::<Vec<_>>().join(", ")
    );
    let _ = writeln!(s, "## Kinetic law\n");
    match id.laws.first() {
        Some(fit) => {
            let _ = writeln!(
                s,
                "Chosen by BIC among the forms fitted: **{}**, over the slip speeds {:.3e} to {:.3e} m/s (5-95 %).\n",
                fit.law.equation(),
                id.speeds.0,
                id.speeds.1
            );
            let _ = writeln!(
                s,
                "| parameter | value | standard error | 95 % interval | unit |\n|---|---|---|---|---|"
            );
            for (((n, v), se), u) in
                fit.law.names().iter().zip(fit.law.params()).zip(fit.se()).zip(fit.law.units())
            {
                if se < UNDETERMINED * v.abs() {
                    let _ = writeln!(
                        s,
                        "| {n} | {v:.6} | {se:.2e} | {:.6} to {:.6} | {u} |",
                        v - 1.96 * se,
                        v + 1.96 * se
                    );
                } else {
                    let _ = writeln!(s, "| {n} | {v:.6} | not determined | (see the band) | {u} |");
                }
            }
            if let (Some(first), Some(last)) = (id.band.first(), id.band.last()) {
                let mid = &id.band[id.band.len() / 2];
                let _ = writeln!(
                    s,
                    "\nThe law over the speeds reached, with its 95 % band: mu_k({:.2e}) = {:.5} ± {:.5}, mu_k({:.2e}) = {:.5} ± {:.5}, \
                     mu_k({:.2e}) = {:.5} ± {:.5}.\n",
                    first.0, first.1, first.2, mid.0, mid.1, mid.2, last.0, last.1, last.2
                );
            }
            let _ = writeln!(s, "| form | BIC | RMS of the slip force | converged |\n|---|---|---|---|");
            for f in &id.laws {
                let _ = writeln!(s, "| {} | {:.1} | {:.3e} | {} |", f.law.name(), f.bic, f.rms, f.converged);
            }
            if let Some(e) = &id.errors {
                let _ = writeln!(
                    s,
                    "\nSlips simulated from their measured starts: NRMSE of the position {:.4}, of the speed {:.4}; friction \
                     coefficient RMS about the law {:.4}; arrest level off by {:+.4} (median, over N).\n",
                    e.nrmse_x, e.nrmse_v, e.friction_rmse, e.arrest_bias
                );
            }
        }
        None => {
            let _ = writeln!(
                s,
                "Not determined by this recording: too few stick-slip events resolved above the noise.\n"
            );
        }
    }
    let _ = writeln!(s, "## Diagnosis\n\n| effect | result | evidence |\n|---|---|---|");
    match &id.aging {
        Some(a) => {
            let _ = writeln!(
                s,
                "| aging | {} | beta = {:.5} ± {:.5}, tau = {:.3e} s; LR {:.2}, p = {:.2e}; breakaway RMS {:.5} before, {:.5} after |",
                if a.found {
                    "found, added"
                } else if a.beta <= 0.0 && a.p_value < crate::diagnose::slider::ALPHA {
                    "rejected: the breakaways fall with the stick time, against aging (their scatter is not independent of where the stick began: see the track's correlation)"
                } else {
                    "rejected"
                },
                a.beta,
                a.se_beta,
                a.tau,
                a.lr,
                a.p_value,
                a.rms_before,
                a.rms_after
            );
        }
        None => {
            let _ = writeln!(s, "| aging | not tested | fewer than 8 stick phases |");
        }
    }
    match &id.creep {
        Some(c) => {
            let _ = writeln!(
                s,
                "| creep before slip | {} | the slider takes up {:.3} ± {:.3} of the drive late in stick (z = {:.2}, {} stick phases; not in the simulator) |",
                if c.found { "found" } else { "rejected" },
                c.fraction,
                c.se,
                c.z,
                c.n
            );
        }
        None => {
            let _ = writeln!(s, "| creep before slip | not tested | too few long stick phases |");
        }
    }
    if let Some(t) = &id.track {
        let _ = writeln!(
            s,
            "| position-dependent static friction | {} | lag-one correlation of the breakaways {:.3} (z = {:.2}; not in the simulator) |",
            if t.found { "found" } else { "rejected" },
            t.lag_one,
            t.z
        );
    }
    let _ = writeln!(s, "\nSelected effect: {}.\n", id.selected().unwrap_or("none"));
    if !id.warnings.is_empty() {
        let _ = writeln!(s, "## Warnings\n");
        for w in &id.warnings {
            let _ = writeln!(s, "- {w}");
        }
        s.push('\n');
    }
    let _ = writeln!(s, "![overlay](overlay.png)\n\n![breakaways](breakaways.png)");
    s
}

fn terminal(id: &SliderIdentified) -> Vec<String> {
    let st = &id.stats;
    let mut l = vec![
        format!(
            "{}: {}, {} events, period {:.4} s, drop {:.4}, stick fraction {:.3}",
            id.p.name,
            st.regime.words(),
            st.events,
            st.period.mean,
            st.drop.mean,
            st.stick_fraction
        ),
        format!(
            "  static friction: mean {:.5} ± {:.5}, spread {:.5}",
            id.breakaways.mu_s.mean, id.breakaways.se_mean, id.breakaways.mu_s.sd
        ),
    ];
    match id.laws.first() {
        Some(f) => l.push(format!("  kinetic law: {}", f.law.equation())),
        None => l.push("  kinetic law: not determined by this recording".into()),
    }
    l.push(format!("  selected effect: {}", id.selected().unwrap_or("none")));
    l
}

pub fn write(mut folder: Folder, id: &SliderIdentified) -> Result<Written> {
    if let Some(m) = id.exported() {
        let header = format!("# Identified by frictionid from {} (spring slider).\n", id.p.file);
        folder.put("model.toml", format!("{header}{}", to_toml(&model_file(id, m))).as_bytes())?;
        if id.augmented.is_some() {
            if let Some(b) = &id.base {
                let text = format!(
                    "{header}# The base model, before the diagnosis added aging.\n{}",
                    to_toml(&model_file(id, b))
                );
                folder.put("model_base.toml", text.as_bytes())?;
            }
        }
    }
    let summary = summary(id);
    folder.put("summary.json", serde_json::to_string_pretty(&summary).expect("json").as_bytes())?;
    let out = folder.dir().to_path_buf();
    for f in figures(&out, id)? {
        folder.add(f);
    }
    folder.put_report(&markdown(id))?;
    Ok(Written { files: folder.commit()?, summary, lines: terminal(id), warnings: id.warnings.clone() })
}

/// The report of a model carried to other runs: each run's measured statistics beside
/// the model's prediction, and the law's errors on the run's own slips.
pub fn write_validation(mut folder: Folder, runs: &[SliderValidated], model_path: &Path) -> Result<Written> {
    let model_name = model_path.display().to_string();
    let mut s = format!("# Spring slider: {model_name} on other runs\n\n");
    let _ = writeln!(s, "| run | | regime | events | period [s] | drop (F/N) | stick fraction |\n|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    for r in runs {
        let mut m = String::new();
        stats_rows(&mut m, "measured", &r.stats);
        predicted_row(&mut m, "predicted", &r.predicted);
        for line in m.lines() {
            let _ = writeln!(s, "| {} {}", r.p.name, line);
        }
        lines.push(format!(
            "{}: measured {} period {:.4} s drop {:.4}; predicted {} period {:.4} s drop {:.4}",
            r.p.name,
            r.stats.regime.words(),
            r.stats.period.mean,
            r.stats.drop.mean,
            r.predicted.regime.words(),
            r.predicted.period.mean,
            r.predicted.drop.mean
        ));
        rows.push(json!({
            "recording": r.p.file,
            "rig": {"m": r.p.rig.m, "k": r.p.rig.k, "V": r.p.rig.v_drive * r.p.direction},
            "measured": r.stats,
            "measured_static_friction": r.breakaways,
            "predicted": r.predicted,
            "slip_errors": r.errors,
        }));
    }
    s.push_str("\nPredicted: the model's kinetic law and static friction on each run's rig (k and V from the rig file), the run's duration simulated from its first state.\n");
    for r in runs {
        if let Some(e) = &r.errors {
            let _ = writeln!(
                s,
                "\n{}: slips simulated from their measured starts: NRMSE of the position {:.4}, of the speed {:.4}; arrest level off by {:+.4}.",
                r.p.name, e.nrmse_x, e.nrmse_v, e.arrest_bias
            );
        }
    }
    let summary = json!({"kind": "spring_slider", "model": model_name, "runs": rows});
    folder.put("summary.json", serde_json::to_string_pretty(&summary).expect("json").as_bytes())?;
    folder.put_report(&s)?;
    Ok(Written { files: folder.commit()?, summary, lines, warnings: Vec::new() })
}
