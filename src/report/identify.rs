//! The report of an identify run: the exported model, `summary.json` (the formats of README.md),
//! `report.md` and its figures, all written atomically into one folder.

use super::{draw_panels, Panel, Series, FITTED, LIFTED, MEASURED, SIMULATED};
use crate::error::Result;
use crate::identify::fit::{Fit, NAMES, N_BASE};
use crate::identify::{belt_model, named};
use crate::io::model_file::to_toml;
use crate::pipeline::belt::Identified;
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What was written, and what the terminal shows of it.
#[derive(Debug)]
pub struct Written {
    pub files: Vec<PathBuf>,
    pub summary: serde_json::Value,
    /// The run's result in a few lines (parameters, errors, the effect).
    pub lines: Vec<String>,
    /// What the data cannot tell, and what went wrong on the way.
    pub warnings: Vec<String>,
}

/// One line a parameter, in the order of their names: the value and its standard
/// error, or "not identified" where none is given.
pub(crate) fn parameter_lines(rows: &mut [(&str, f64, f64)]) -> Vec<String> {
    rows.sort_by(|a, b| a.0.cmp(b.0));
    rows.iter()
        .map(|(k, v, s)| {
            let se = if s.is_finite() { format!("± {s:.3e}") } else { "not identified".to_string() };
            format!("  {k:>7} = {v:.6} {se}")
        })
        .collect()
}

/// The exported model's parameters as (name, value, standard error): the base's and,
/// where the diagnosis added an effect, the effect's after them.
fn exported_rows(id: &Identified) -> Vec<(String, f64, f64)> {
    match id.diagnosis.as_ref().and_then(|d| d.augmented.as_ref()) {
        Some(a) => {
            // (The base entries the effect takes over, T+ under stribeck, are not in
            // the exported model's law.)
            let replaced = a.replaced();
            a.names()
                .into_iter()
                .zip(&a.fit.theta)
                .zip(&a.fit.stderr)
                .enumerate()
                .filter(|(i, _)| !replaced.contains(i))
                .map(|(_, ((n, v), s))| (n, *v, *s))
                .collect()
        }
        None => {
            let fit = id.final_fit();
            NAMES.iter().enumerate().map(|(i, n)| (n.to_string(), fit.params[i], fit.stderr[i])).collect()
        }
    }
}

/// What the terminal shows of a belt-rig identify: the exported model's parameters
/// (the effect's too, where one was added), its errors (`augmented`, the base model's
/// `base` beside them) and the effect found.
fn terminal(id: &Identified, base: &Measures, augmented: Option<&Measures>) -> Vec<String> {
    let mut out =
        vec![format!("stage: {}", if id.refined.is_some() { "output-error" } else { "equation-error" })];
    let exported = exported_rows(id);
    let mut rows: Vec<(&str, f64, f64)> = exported.iter().map(|(n, v, s)| (n.as_str(), *v, *s)).collect();
    out.extend(parameter_lines(&mut rows));
    let errors = |m: &Measures| {
        format!(
            "short-horizon NRMSE x {:.4}, v {:.4}; friction RMSE {:.4} N",
            m.nrmse_x, m.nrmse_v, m.friction_rmse
        )
    };
    match augmented {
        Some(a) => out.push(format!("{} (the base model: {})", errors(a), errors(base))),
        None => out.push(errors(base)),
    }
    if let Some(d) = &id.diagnosis {
        out.push(format!("effect the model lacked: {}", d.selected.as_deref().unwrap_or("none")));
    }
    out
}

/// The error measures of one model: short-horizon and long NRMSE and fit, friction and
/// breakaway RMSE (its friction law on the measured states), cycle statistics.
#[derive(serde::Serialize)]
pub(crate) struct Measures {
    nrmse_x: f64,
    nrmse_v: f64,
    fit_x: f64,
    fit_v: f64,
    long_nrmse_x: f64,
    long_nrmse_v: f64,
    friction_rmse: f64,
    breakaway_rmse: f64,
    cycles: Vec<serde_json::Value>,
}

/// [`Measures`] of `model` on `signals`, from its validations `vals`.
fn measures(
    signals: &[crate::identify::reconstruct::Signals],
    model: &crate::model::BeltModel,
    vals: &[crate::identify::validate::Validation],
) -> Measures {
    measures_from(&crate::diagnose::residuals::residuals(model, signals), vals)
}

/// [`Measures`] of a model from its residuals `r` and validations `vals`.
pub(crate) fn measures_from(
    r: &crate::diagnose::residuals::Residuals,
    vals: &[crate::identify::validate::Validation],
) -> Measures {
    let n = vals.len().max(1) as f64;
    let mean = |f: fn(&crate::identify::validate::Validation) -> f64| vals.iter().map(f).sum::<f64>() / n;
    Measures {
        nrmse_x: mean(|v| v.nrmse_x),
        nrmse_v: mean(|v| v.nrmse_v),
        fit_x: mean(|v| v.fit_x),
        fit_v: mean(|v| v.fit_v),
        long_nrmse_x: mean(|v| v.long_nrmse_x),
        long_nrmse_v: mean(|v| v.long_nrmse_v),
        friction_rmse: r.friction_rmse,
        breakaway_rmse: r.breakaway_rmse,
        cycles: vals
            .iter()
            .map(|v| json!({"recording": v.recording, "measured": v.measured, "simulated": v.simulated}))
            .collect(),
    }
}

impl Measures {
    pub(crate) fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("measures serialise")
    }
}

fn model_json(fit: &Fit, m: &Measures) -> serde_json::Value {
    let stderr: serde_json::Map<String, serde_json::Value> = NAMES
        .iter()
        .zip(fit.stderr)
        .map(|(k, s)| (k.to_string(), if s.is_finite() { json!(s) } else { json!(null) }))
        .collect();
    let mut j = m.to_json();
    j["params"] = json!(named(&fit.params));
    j["stderr"] = json!(stderr);
    j["identified"] = json!(NAMES
        .iter()
        .zip(fit.identified)
        .map(|(k, i)| (k.to_string(), json!(i)))
        .collect::<serde_json::Map<_, _>>());
    j
}

/// The augmented model: base and effect parameters, and the same measures.
fn augmented_json(a: &crate::diagnose::Augmented, m: &Measures) -> serde_json::Value {
    let mut params = named(&a.base);
    let mut stderr: serde_json::Map<String, serde_json::Value> = NAMES
        .iter()
        .zip(&a.fit.stderr)
        .map(|(k, s)| (k.to_string(), if s.is_finite() { json!(s) } else { json!(null) }))
        .collect();
    for (k, name) in a.names().iter().enumerate().skip(N_BASE) {
        let key = format!("{}.{name}", a.effect);
        params.insert(key.clone(), a.fit.theta[k]);
        let s = a.fit.stderr[k];
        stderr.insert(key, if s.is_finite() { json!(s) } else { json!(null) });
    }
    let mut j = m.to_json();
    j["params"] = json!(params);
    j["stderr"] = json!(stderr);
    j["effect"] = json!(a.effect);
    j
}

/// The summary: the fields README.md's formats name, and what the run measured on the way.
/// `base` and `augmented`: the measures of the base and the augmented model.
fn summary(id: &Identified, base: &Measures, augmented: Option<&Measures>) -> serde_json::Value {
    let base = model_json(id.final_fit(), base);
    let diag = id.diagnosis.as_ref();
    let augmented = diag
        .and_then(|d| d.augmented.as_ref())
        .zip(augmented)
        .map(|(a, m)| augmented_json(a, m))
        .unwrap_or_else(|| base.clone());
    let effects: Vec<serde_json::Value> = diag
        .map(|d| d.rounds[0].candidates.iter().map(|c| serde_json::to_value(c).expect("json")).collect())
        .unwrap_or_default();
    let recordings: Vec<serde_json::Value> = id
        .signals
        .iter()
        .zip(&id.validations)
        .map(|(s, v)| {
            json!({
                "name": s.name, "file": s.file, "v_b": s.v_b, "samples": s.t.len(),
                "stick_phases": s.sticks.len(), "processing": s.info, "validation": v,
            })
        })
        .collect();
    json!({
        "stage": if id.refined.is_some() { "output-error" } else { "equation-error" },
        "base": base,
        "augmented": augmented,
        "effects": effects,
        "selected_effect": diag.and_then(|d| d.selected.clone()),
        "diagnosis": diag.map(|d| json!({
            "ran": true,
            "rounds": d.rounds,
            "left_after": d.rounds.get(1).map(|r| r.candidates.iter().filter(|c| c.z > crate::diagnose::Z_SCREEN).map(|c| c.name.clone()).collect::<Vec<_>>()),
        })),
        "equation_error": {
            "params": named(&id.equation_error.params),
            "friction_rmse": crate::diagnose::residuals::residuals(&belt_model(&id.rig.rig, &id.equation_error.params), &id.signals).friction_rmse,
            "chi2": id.equation_error.chi2,
            "iterations": id.equation_error.iterations,
        },
        "refinement": id.refined.as_ref().map(|r| json!({
            "segments": r.segments,
            "samples": r.samples,
            "cost_per_sample_before": r.cost_per_sample_before,
            "cost_per_sample": r.cost_per_sample,
            "iterations": r.fit.iterations,
        })),
        "recordings": recordings,
        "warnings": id.warnings,
        "work": id.work,
    })
}

/// Write the report into `folder` and put it in place.
/// `maps`: the exported model's stability maps over belt speeds (one a belt direction).
pub fn write(mut folder: super::Folder, id: &Identified, maps: &[crate::sweep::Map]) -> Result<Written> {
    let header = format!(
        "# Identified by frictionid from {} ({} stage).\n",
        id.signals.iter().map(|s| s.file.as_str()).collect::<Vec<_>>().join(", "),
        if id.refined.is_some() { "output-error" } else { "equation-error" }
    );
    folder.put("model.toml", format!("{header}{}", to_toml(id.exported())).as_bytes())?;
    if id.augmented_model.is_some() {
        folder.put(
            "model_base.toml",
            format!(
                "{header}# The base model, before the diagnosis added an effect.\n{}",
                to_toml(&id.base_model)
            )
            .as_bytes(),
        )?;
    }
    // Each model's measures once, for the summary and the terminal.
    let base = measures(&id.signals, &belt_model(&id.rig.rig, &id.final_fit().params), &id.validations);
    let augmented = id
        .diagnosis
        .as_ref()
        .and_then(|d| d.augmented.as_ref())
        .map(|a| measures(&id.signals, &a.model, &id.augmented_validations));
    let mut summary = summary(id, &base, augmented.as_ref());
    summary["stability"] = json!(maps);
    folder.put("summary.json", serde_json::to_string_pretty(&summary).expect("json").as_bytes())?;
    let out = folder.dir().to_path_buf();
    folder.add(friction_figure(&out, id)?);
    folder.add(residual_figure(&out, id)?);
    for (s, v) in id.signals.iter().zip(&id.validations) {
        folder.add(time_figure(&out, s, v)?);
        folder.add(phase_figure(&out, s, v)?);
    }
    let md = markdown(id, &summary);
    let mut lines = terminal(id, &base, augmented.as_ref());
    // The maps' section goes before the figures.
    let at = md.find("\n## Figures\n").unwrap_or(md.len());
    let (mut md, figures) = (md[..at].to_string(), md[at..].to_string());
    if !maps.is_empty() {
        let _ = writeln!(
            md,
            "\n## Stability over belt speeds\n\nThe exported model over belt speeds from a quarter to two and a half times the recorded one, each point run to its attractor up and down the grid (`frictionid sweep`; the points are in `summary.json`, `stability`).\n"
        );
    }
    for map in maps {
        let name = if map.axes[0].values[0] > 0.0 { "stability_pos.png" } else { "stability_neg.png" };
        let path = out.join(name);
        super::sweep::draw_map(&path, map, "the exported model")?;
        folder.add(path);
        for l in super::sweep::lines(map) {
            let _ = writeln!(md, "- {}", l.trim());
            if l.starts_with("steady sliding") {
                lines.push(l);
            }
        }
        let _ = writeln!(md, "\n![stability map]({name})");
    }
    md.push_str(&figures);
    folder.put_report(&md)?;
    Ok(Written { files: folder.commit()?, summary, lines, warnings: id.warnings.clone() })
}

fn markdown(id: &Identified, summary: &serde_json::Value) -> String {
    let fit = id.final_fit();
    let ee = &id.equation_error;
    let mut md = String::new();
    let _ = writeln!(md, "# frictionid identify report\n");
    let _ = writeln!(
        md,
        "Recordings: {}.  ",
        id.signals
            .iter()
            .map(|s| format!("`{}` (v_b = {} m/s, {} samples)", s.name, s.v_b, s.t.len()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        md,
        "Rig file: `{}`. Exported model: `model.toml`; every number below is in `summary.json`.\n",
        id.rig.file
    );
    let augmented = id.diagnosis.as_ref().and_then(|d| d.augmented.as_ref());
    let _ = writeln!(md, "## Parameters\n");
    match augmented {
        Some(a) => {
            let _ = writeln!(md, "The exported model (`model.toml`) has the effect `{}`; the base model without it (`model_base.toml`) is beside it.\n", a.effect);
            let _ = writeln!(md, "| parameter | unit | value | standard error | 95 % interval | base model | equation-error stage |\n|---|---|---|---|---|---|---|");
        }
        None => {
            let _ = writeln!(md, "| parameter | unit | value | standard error | 95 % interval | equation-error stage |\n|---|---|---|---|---|---|");
        }
    }
    for (name, v, s) in exported_rows(id) {
        let i = NAMES.iter().position(|n| *n == name).unwrap_or(usize::MAX);
        let (se, interval) = if s.is_finite() {
            (format!("{s:.3e}"), format!("{:.6} to {:.6}", v - 1.96 * s, v + 1.96 * s))
        } else {
            ("not identified".to_string(), String::new())
        };
        let base = if augmented.is_some() {
            format!(" {} |", if i < NAMES.len() { format!("{:.6}", fit.params[i]) } else { String::new() })
        } else {
            String::new()
        };
        let ee = if i < NAMES.len() { format!("{:.6}", ee.params[i]) } else { String::new() };
        let _ = writeln!(
            md,
            "| `{name}` | {} | {v:.6} | {se} | {interval} |{base} {ee} |",
            crate::model::unit(&name)
        );
    }
    if let Some(r) = &id.refined {
        let _ = writeln!(
            md,
            "\nOutput-error refinement over {} segments ({} samples): cost per sample (scaled by the sensor noise) {:.3} before, {:.3} after; 1 is the noise floor.",
            r.segments, r.samples, r.cost_per_sample_before, r.cost_per_sample
        );
    }
    let _ = writeln!(md, "\n## Validation by simulation\n");
    let _ = writeln!(md, "Short horizon: the simulation restarts from the measured state at each stick start and scores the next cycle. Long: one run from the first sample.\n");
    let _ = writeln!(md, "| recording | NRMSE x | NRMSE v | fit x % | fit v % | long NRMSE x | stick fraction meas / sim | period meas / sim [s] | amplitude meas / sim [m] |\n|---|---|---|---|---|---|---|---|---|");
    for v in &id.validations {
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} | {:.1} | {:.1} | {:.3} | {:.3} / {:.3} | {:.4} / {:.4} | {:.4e} / {:.4e} |",
            v.recording, v.nrmse_x, v.nrmse_v, v.fit_x, v.fit_v, v.long_nrmse_x,
            v.measured.stick_fraction, v.simulated.stick_fraction, v.measured.period, v.simulated.period,
            v.measured.amplitude, v.simulated.amplitude
        );
    }
    let _ = writeln!(
        md,
        "\nFriction RMSE (reconstructed against fitted, slip samples and breakaways): {:.4} N.\n",
        summary["base"]["friction_rmse"].as_f64().unwrap_or(f64::NAN)
    );
    let _ = writeln!(md, "## Signal processing\n");
    for s in &id.signals {
        let p = &s.info;
        let _ = writeln!(
            md,
            "- `{}`: {} low-pass at {:.1} Hz ({}), {} derivative over {} samples; noise read from the spectrum: x {:.2e} m, y {:.2e} m; force noise after the chain {:.3e} N; stuck when |v_rel| < {:.2e} m/s; {} stick phases.",
            s.name, p.filter, p.cutoff_hz, if p.cutoff_from_noise_floor { "from the noise floor" } else { "given" }, p.method, p.window,
            p.sigma_x, p.sigma_y, p.sigma_f, p.stick_threshold, s.sticks.len()
        );
    }
    if let Some(d) = &id.diagnosis {
        let _ = writeln!(md, "\n## What the model lacked\n");
        match &d.selected {
            Some(e) => {
                let _ = writeln!(md, "Selected: **`{e}`**. Before (base) and after (with `{e}`):\n");
                let (b, a) = (&summary["base"], &summary["augmented"]);
                let _ = writeln!(md, "| measure | before | after |\n|---|---|---|");
                for (k, label) in [
                    ("friction_rmse", "friction RMSE [N]"),
                    ("breakaway_rmse", "breakaway-force RMSE [N]"),
                    ("nrmse_x", "short-horizon NRMSE x"),
                    ("nrmse_v", "short-horizon NRMSE v"),
                ] {
                    let _ = writeln!(
                        md,
                        "| {label} | {:.4} | {:.4} |",
                        b[k].as_f64().unwrap_or(f64::NAN),
                        a[k].as_f64().unwrap_or(f64::NAN)
                    );
                }
            }
            None => {
                let _ = writeln!(
                    md,
                    "None: no effect's signature and fit beat the base model on both BIC and held-out error."
                );
            }
        }
        let _ = writeln!(md, "\n| effect | signature z | fitted | delta BIC | held-out gain (margin) | selected | what the residual shows |\n|---|---|---|---|---|---|---|");
        for c in &d.rounds[0].candidates {
            let _ = writeln!(
                md,
                "| `{}` | {:.1} | {} | {} | {} | {} | {} |",
                c.name,
                c.z,
                if c.fitted { "yes" } else { "no" },
                c.delta_bic.map_or("".into(), |v| format!("{v:.0}")),
                c.heldout_gain.map_or("".into(), |g| format!(
                    "{:.3} ({:.3})",
                    g,
                    c.heldout_margin.unwrap_or(0.0)
                )),
                if c.selected { "**yes**" } else { "" },
                c.detail
            );
        }
        if let Some(r) = d.rounds.get(1) {
            let left: Vec<&str> = r
                .candidates
                .iter()
                .filter(|c| c.z > crate::diagnose::Z_SCREEN)
                .map(|c| c.name.as_str())
                .collect();
            let _ = writeln!(
                md,
                "\nSecond round, on the augmented model's residual: {}.",
                if left.is_empty() {
                    "nothing left above the screen".to_string()
                } else {
                    format!("signatures left: {}", left.join(", "))
                }
            );
        }
    }
    if !id.warnings.is_empty() {
        let _ = writeln!(md, "\n## What the data cannot tell\n");
        for w in &id.warnings {
            let _ = writeln!(md, "- {w}");
        }
    }
    let _ = writeln!(md, "\n## Figures\n");
    let _ = writeln!(md, "![friction characteristic](friction.png)\n\n![friction residual](residual.png)\n");
    for s in &id.signals {
        let _ = writeln!(
            md,
            "![{0} time histories]({0}_time.png)\n\n![{0} phase planes]({0}_phase.png)\n",
            s.name
        );
    }
    md
}

/// The friction characteristic at preload (the paper's Fig. 7): the reconstructed
/// `T = -F - sgn(v_rel) mu0 dN` against v_rel, with the fitted branches.
fn friction_figure(out: &Path, id: &Identified) -> Result<PathBuf> {
    friction_curve(out, &id.signals, &crate::identify::belt_model(&id.rig.rig, &id.final_fit().params))
}

/// The reconstructed friction against v_rel with the model's branches.
pub(crate) fn friction_curve(
    out: &Path,
    signals: &[crate::identify::reconstruct::Signals],
    model: &crate::model::BeltModel,
) -> Result<PathBuf> {
    let mu0 = model.friction.mu0;
    // Samples whose friction is within its noise of zero have lifted off: there the
    // clamp, not the branch, sets the force, so they are drawn apart.
    let (mut vr, mut tt, mut vl, mut tl) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for s in signals {
        for i in s.slip_samples() {
            let t = -s.f[i] - s.v_rel[i].signum() * mu0 * s.dn(&model.rig, i);
            if s.f[i].abs() < 3.0 * s.info.sigma_f {
                vl.push(s.v_rel[i]);
                tl.push(t);
            } else {
                vr.push(s.v_rel[i]);
                tt.push(t);
            }
        }
    }
    let umax = vr.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let grid: Vec<f64> = (0..=400).map(|k| -umax + 2.0 * umax * k as f64 / 400.0).collect();
    let curve: Vec<f64> =
        grid.iter().map(|&v| if v >= 0.0 { model.branch(1.0, v) } else { -model.branch(-1.0, -v) }).collect();
    let panels = vec![Panel {
        title: "friction characteristic at preload".into(),
        x_label: "v_rel [m/s]",
        y_label: "T = -F - sgn(v_rel) mu0 dN [N]",
        series: vec![
            Series::dots(&vr, &tt, MEASURED, "reconstructed"),
            Series::dots(&vl, &tl, LIFTED, "lifted off (|F| within 3 sigma of 0)"),
            Series::line(&grid, &curve, FITTED, "fitted T+ / T-"),
        ],
        monotone_x: false,
    }];
    let path = out.join("friction.png");
    draw_panels(&path, 1, 1, "friction characteristic", &panels)?;
    Ok(path)
}

/// The friction residual (reconstructed minus the model's law on the measured states)
/// against time and against v_rel, for the base model and, if the diagnosis added an
/// effect, the augmented one: the winning signature before and after.
fn residual_figure(out: &Path, id: &Identified) -> Result<PathBuf> {
    let base = crate::identify::belt_model(&id.rig.rig, &id.final_fit().params);
    let aug = id.diagnosis.as_ref().and_then(|d| d.augmented.as_ref()).map(|a| &a.model);
    residual_panels(out, &id.signals, &base, aug)
}

/// The friction residual of `base` (and of `aug`, if given) against time and v_rel.
pub(crate) fn residual_panels(
    out: &Path,
    signals: &[crate::identify::reconstruct::Signals],
    base: &crate::model::BeltModel,
    aug: Option<&crate::model::BeltModel>,
) -> Result<PathBuf> {
    let series = |m: &crate::model::BeltModel| {
        let r = crate::diagnose::residuals::residuals(m, signals);
        let t: Vec<f64> = r.slip.iter().map(|s| s.t).collect();
        let v: Vec<f64> = r.slip.iter().map(|s| s.sign * s.u).collect();
        let e: Vec<f64> = r.slip.iter().map(|s| s.resid).collect();
        (t, v, e)
    };
    let (tb, vb, eb) = series(base);
    let aug = aug.map(series);
    let mut over_t = vec![Series::dots(&tb, &eb, MEASURED, "base model")];
    let mut over_v = vec![Series::dots(&vb, &eb, MEASURED, "base model")];
    if let Some((ta, va, ea)) = &aug {
        over_t.push(Series::dots(ta, ea, SIMULATED, "with the effect found"));
        over_v.push(Series::dots(va, ea, SIMULATED, "with the effect found"));
    }
    let panels = vec![
        Panel {
            title: "friction residual in slip (recordings end to end)".into(),
            x_label: "t [s]",
            y_label: "F - F_model [N]",
            series: over_t,
            monotone_x: false,
        },
        Panel {
            title: "against relative velocity".into(),
            x_label: "v_rel [m/s]",
            y_label: "F - F_model [N]",
            series: over_v,
            monotone_x: false,
        },
    ];
    let path = out.join("residual.png");
    draw_panels(&path, 1, 2, "friction residual", &panels)?;
    Ok(path)
}

/// Measured against simulated time histories (the paper's Fig. 10): the long overlay
/// and the short-horizon restarts.
pub(crate) fn time_figure(
    out: &Path,
    s: &crate::identify::reconstruct::Signals,
    v: &crate::identify::validate::Validation,
) -> Result<PathBuf> {
    let (mut st, mut sx, mut sv) = (Vec::new(), Vec::new(), Vec::new());
    for (i0, x, vel) in &v.short {
        for k in 0..x.len() {
            st.push(s.t[i0 + k]);
            sx.push(x[k]);
            sv.push(vel[k]);
        }
        // A gap between cycles keeps the line from joining them.
        st.push(f64::NAN);
        sx.push(f64::NAN);
        sv.push(f64::NAN);
    }
    let y_sim = scaled(&v.long.phi, s);
    let panels = vec![
        Panel {
            title: "block displacement, short horizon".into(),
            x_label: "t [s]",
            y_label: "x [m]",
            series: vec![
                Series::line(&s.t, &s.x_meas, MEASURED, "measured"),
                Series::line(&st, &sx, SIMULATED, "simulated from each stick start"),
            ],
            monotone_x: true,
        },
        Panel {
            title: "block velocity, short horizon".into(),
            x_label: "t [s]",
            y_label: "v [m/s]",
            series: vec![
                Series::line(&s.t, &s.v, MEASURED, "measured (filtered)"),
                Series::line(&st, &sv, SIMULATED, "simulated"),
            ],
            monotone_x: true,
        },
        Panel {
            title: "block displacement, one long run".into(),
            x_label: "t [s]",
            y_label: "x [m]",
            series: vec![
                Series::line(&s.t, &s.x_meas, MEASURED, "measured"),
                Series::line(&v.long.t, &v.long.x, SIMULATED, "simulated"),
            ],
            monotone_x: true,
        },
        Panel {
            title: "angle-body leg displacement, one long run".into(),
            x_label: "t [s]",
            y_label: "y = r phi [m]",
            series: vec![
                Series::line(&s.t, &s.y_meas, MEASURED, "measured"),
                Series::line(&v.long.t, &y_sim, SIMULATED, "simulated"),
            ],
            monotone_x: true,
        },
    ];
    let path = out.join(format!("{}_time.png", s.name));
    draw_panels(&path, 2, 2, &format!("{}: measured against simulated", s.name), &panels)?;
    Ok(path)
}

/// Simulated phi in the leg displacement y = r phi of the measurement.
fn scaled(phi: &[f64], s: &crate::identify::reconstruct::Signals) -> Vec<f64> {
    phi.iter().map(|p| p * s.rig.r).collect()
}

/// Phase planes (the paper's Fig. 9), measured against the long simulation.
pub(crate) fn phase_figure(
    out: &Path,
    s: &crate::identify::reconstruct::Signals,
    v: &crate::identify::validate::Validation,
) -> Result<PathBuf> {
    let y_sim = scaled(&v.long.phi, s);
    let panels = vec![
        Panel {
            title: "block".into(),
            x_label: "x [m]",
            y_label: "v [m/s]",
            series: vec![
                Series::line(&s.x, &s.v, MEASURED, "measured (filtered)"),
                Series::line(&v.long.x, &v.long.v, SIMULATED, "simulated"),
            ],
            monotone_x: false,
        },
        Panel {
            title: "angle body".into(),
            x_label: "y [m]",
            y_label: "w [m/s]",
            series: vec![
                Series::line(&s.y, &s.w, MEASURED, "measured (filtered)"),
                Series::line(&y_sim, &v.long.w, SIMULATED, "simulated"),
            ],
            monotone_x: false,
        },
    ];
    let path = out.join(format!("{}_phase.png", s.name));
    draw_panels(&path, 1, 2, &format!("{}: phase planes", s.name), &panels)?;
    Ok(path)
}
