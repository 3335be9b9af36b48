//! The report of an identify run on the driven-mass rig: `model.toml` (augmented when
//! the diagnosis found an effect), `model_base.toml`, `summary.json` of the same shape as
//! the belt rig's, `report.md`, and per recording the force, friction-curve and
//! closed-loop figures.

use super::identify::Written;
use super::{draw_panels, Panel, Series, FITTED, LIFTED, MEASURED, SIMULATED};
use crate::diagnose::Z_SCREEN;
use crate::error::Result;
use crate::identify::driven::{self as idd, ForceFit, LoopScore, Part, Processed};
use crate::io::model_file::to_toml;
use crate::model::DrivenModel;
use crate::pipeline::driven::DrivenIdentified;
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn fit_json(f: &ForceFit, loops: &[LoopScore]) -> serde_json::Value {
    let by_name = |v: &[f64]| -> serde_json::Map<String, serde_json::Value> {
        f.names.iter().zip(v).filter(|(_, e)| e.is_finite()).map(|(n, e)| (n.clone(), json!(e))).collect()
    };
    let mut j = measures(f.relative_error_percent(), f.rms(), f.n, loops);
    j["params"] = json!(by_name(&f.theta));
    j["stderr"] = json!(by_name(&f.stderr_effective));
    j["stderr_independent_samples"] = json!(by_name(&f.stderr));
    j["aic"] = json!(f.aic());
    j
}

/// The error measures of a driven-mass model: the force (relative error, RMS over the
/// decimated samples in motion) and the closed loop.
pub(crate) fn measures(relative: f64, rms: f64, samples: usize, loops: &[LoopScore]) -> serde_json::Value {
    let mean = |g: &dyn Fn(&LoopScore) -> f64| {
        (!loops.is_empty()).then(|| loops.iter().map(g).sum::<f64>() / loops.len() as f64)
    };
    json!({
        "relative_force_error_percent": relative,
        "friction_rmse": rms,
        "samples": samples,
        "nrmse_x": mean(&|l| l.nrmse_q),
        "nrmse_v": mean(&|l| l.nrmse_qd),
        "closed_loop_fit_percent": mean(&|l| l.fit_percent),
        "closed_loop_force_error_percent": mean(&|l| l.force_error_percent),
        "closed_loop": loops.iter().map(|l| json!({
            "recording": l.name,
            "fit_percent": l.fit_percent,
            "relative_error_percent": l.relative_error_percent,
            "nrmse_q": l.nrmse_q,
            "nrmse_qd": l.nrmse_qd,
            "force_error_percent": l.force_error_percent,
        })).collect::<Vec<_>>(),
    })
}

/// What the terminal shows of a driven-mass identify: the exported model's parameters
/// and errors (the base model's beside them, where an effect was added), the effect found.
fn terminal(id: &DrivenIdentified) -> Vec<String> {
    let f = id.exported();
    let mut out = vec!["stage: least-squares".to_string()];
    // The base entries an added effect takes over are held, not fitted: not shown.
    let lib = crate::diagnose::driven::driven_library();
    let replaced: &[usize] = id
        .diagnosis
        .as_ref()
        .and_then(|d| d.selected.as_deref())
        .and_then(|name| lib.iter().find(|e| e.name() == name))
        .map_or(&[], |e| e.replaces());
    let mut rows: Vec<(&str, f64, f64)> = f
        .names
        .iter()
        .zip(&f.theta)
        .zip(&f.stderr_effective)
        .enumerate()
        .filter(|(i, ((_, v), _))| v.is_finite() && !replaced.contains(i))
        .map(|(_, ((n, v), s))| (n.as_str(), *v, *s))
        .collect();
    out.extend(super::identify::parameter_lines(&mut rows));
    let errors = |f: &ForceFit, loops: &[LoopScore]| {
        let mean = |g: fn(&LoopScore) -> f64| {
            if loops.is_empty() {
                f64::NAN
            } else {
                loops.iter().map(g).sum::<f64>() / loops.len() as f64
            }
        };
        format!(
            "relative force error {:.3} %; closed loop: position fit {:.4} %, force error {:.2} %",
            f.relative_error_percent(),
            mean(|l| l.fit_percent),
            mean(|l| l.force_error_percent)
        )
    };
    let base = errors(&id.base, &id.base_loops);
    match id.augmented() {
        Some(a) => out.push(format!("{} (the base model: {base})", errors(a, &id.augmented_loops))),
        None => out.push(base),
    }
    if let Some(d) = &id.diagnosis {
        out.push(format!("effect the model lacked: {}", d.selected.as_deref().unwrap_or("none")));
    }
    out
}

pub fn summary(id: &DrivenIdentified) -> serde_json::Value {
    let mut v = fields(id);
    super::summary::stamp(&mut v, "identify");
    v
}

/// The summary's fields, before [`super::summary::stamp`].
fn fields(id: &DrivenIdentified) -> serde_json::Value {
    let d = id.diagnosis.as_ref();
    json!({
        "kind": "driven_mass",
        "stage": "least-squares",
        "base": fit_json(&id.base, &id.base_loops),
        "augmented": id.augmented().map(|a| fit_json(a, &id.augmented_loops)),
        "effects": d.map(|d| &d.rounds[0].candidates),
        "selected_effect": d.and_then(|d| d.selected.clone()),
        "diagnosis": d.map(|d| &d.rounds),
        "recordings": id.signals.iter().map(|s| json!({
            "name": s.name,
            "file": s.file,
            "samples": s.q.len(),
            "dt": s.dt,
            "cutoff_hz": s.cutoff,
            "cutoff_from_noise_floor": s.cutoff_from_floor,
            "border_samples": s.border,
            "reversal_guard_samples": s.guard,
            "velocity_noise": s.sigma_qd,
            "decimate": s.decimate,
        })).collect::<Vec<_>>(),
        "warnings": id.warnings,
    })
}

/// Write the report into `folder` and put it in place.
pub fn write(mut folder: super::Folder, id: &DrivenIdentified) -> Result<Written> {
    let header = format!(
        "# Identified by frictionid from {} (inverse-dynamic least squares).\n",
        id.signals.iter().map(|s| s.file.as_str()).collect::<Vec<_>>().join(", ")
    );
    let first = &id.signals[0];
    folder.put(
        "model.toml",
        format!("{header}{}", to_toml(&idd::model_file(id.exported(), first))).as_bytes(),
    )?;
    if id.augmented().is_some() {
        let text = format!(
            "{header}# The base model, before the diagnosis added an effect.\n{}",
            to_toml(&idd::model_file(&id.base, first))
        );
        folder.put("model_base.toml", text.as_bytes())?;
    }
    let summary = summary(id);
    folder.put("summary.json", serde_json::to_string_pretty(&summary).expect("json").as_bytes())?;
    let out = folder.dir().to_path_buf();
    let effect = id.diagnosis.as_ref().and_then(|d| d.selected.clone()).unwrap_or_default();
    for (k, s) in id.signals.iter().enumerate() {
        let aug = id.augmented().map(|a| (&a.model, effect.as_str()));
        folder.add(force_figure(&out, s, &id.base.model, aug)?);
        folder.add(out.join(format!("residual_{}.png", s.name)));
        if let Some(l) = id.base_loops.get(k) {
            folder.add(loop_figure(&out, s, l, id.augmented_loops.get(k).map(|a| (a, effect.as_str())))?);
        }
    }
    folder.put_report(&markdown(id))?;
    Ok(Written { files: folder.commit()?, summary, lines: terminal(id), warnings: id.warnings.clone() })
}

/// A signal of one recording at the samples the fit uses.
fn decimated(s: &Processed, v: &[f64]) -> Vec<f64> {
    let (a, b) = s.range(Part::All);
    s.rows(Part::All, [&v[a..b]]).map(|[r]| r).unwrap_or_default()
}

/// Measured force against the models', the residual, and the friction curve: the force
/// left after inertia and offset against q' with each model's friction law (the
/// signature of what the base model lacks, before and after).
pub(crate) fn force_figure(
    out: &Path,
    s: &Processed,
    base_model: &DrivenModel,
    aug_model: Option<(&DrivenModel, &str)>,
) -> Result<PathBuf> {
    let aug_label = aug_model.map(|a| format!("with {}", a.1)).unwrap_or_default();
    let aug_law_label = aug_model.map(|a| format!("F_f with {}", a.1)).unwrap_or_default();
    let aug_model = aug_model.map(|a| a.0);
    let t: Vec<f64> = (0..s.q.len()).map(|i| s.time(i)).collect();
    let (t, qd, qdd, u) =
        (decimated(s, &t), decimated(s, &s.qd), decimated(s, &s.qdd), s.u_kept(Part::All).to_vec());
    let one = std::slice::from_ref(s);
    let model_force = |m: &DrivenModel| idd::forces(m, one, Part::All).map(|(_, p)| p).unwrap_or_default();
    let base = model_force(base_model);
    let aug = aug_model.map(model_force);
    let resid = |p: &[f64]| u.iter().zip(p).map(|(u, p)| u - p).collect::<Vec<f64>>();
    let r_base = resid(&base);
    let r_aug = aug.as_deref().map(resid);
    let friction = |m: &DrivenModel| -> Vec<f64> {
        qdd.iter().zip(&u).map(|(a, u)| u - m.rig.big_m * a - m.friction.offset).collect()
    };
    let f_meas = friction(aug_model.unwrap_or(base_model));
    let top = qd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let grid: Vec<f64> = (0..=400).map(|k| -top + 2.0 * top * k as f64 / 400.0).collect();
    let law = |m: &DrivenModel| grid.iter().map(|v| m.friction_force(*v)).collect::<Vec<f64>>();
    let base_law = law(base_model);
    let aug_law = aug_model.map(law);
    let mut force =
        vec![Series::line(&t, &u, MEASURED, "measured u"), Series::line(&t, &base, FITTED, "base model")];
    let mut res = vec![Series::line(&t, &r_base, FITTED, "base")];
    let mut curve = vec![
        Series::dots(&qd, &f_meas, LIFTED, "u - M q'' - offset"),
        Series::line(&grid, &base_law, FITTED, "base F_f"),
    ];
    if let (Some(a), Some(ra), Some(al)) = (&aug, &r_aug, &aug_law) {
        force.push(Series::line(&t, a, SIMULATED, &aug_label));
        res.push(Series::line(&t, ra, SIMULATED, &aug_label));
        curve.push(Series::line(&grid, al, SIMULATED, &aug_law_label));
    }
    let panels = vec![
        Panel {
            title: "drive force".into(),
            x_label: "t [s]",
            y_label: "u [N]",
            series: force,
            monotone_x: true,
        },
        Panel {
            title: "force residual".into(),
            x_label: "t [s]",
            y_label: "u - u_model [N]",
            series: res,
            monotone_x: true,
        },
        Panel {
            title: "friction curve".into(),
            x_label: "q' [m/s]",
            y_label: "F_f [N]",
            series: curve,
            monotone_x: false,
        },
    ];
    let path = out.join(format!("force_{}.png", s.name));
    draw_panels(&path, 3, 1, &format!("{}: measured and model force", s.name), &panels)?;
    let exported = r_aug.as_deref().unwrap_or(&r_base);
    let name = if aug_model.is_some() { aug_label.as_str() } else { "the model" };
    let corr = super::belt::Correlations::new(
        (exported, &qd),
        r_aug.as_ref().map(|_| (&r_base[..], &qd[..])),
        ("force residual", "q'", name),
        "lag [samples]",
    );
    let resid_path = out.join(format!("residual_{}.png", s.name));
    draw_panels(&resid_path, 1, 2, &format!("{}: residual analysis of the force", s.name), &corr.panels())?;
    Ok(path)
}

/// The closed loop (the recording's controller around each model) against the
/// measured position.
pub(crate) fn loop_figure(
    out: &Path,
    s: &Processed,
    base: &LoopScore,
    aug: Option<(&LoopScore, &str)>,
) -> Result<PathBuf> {
    let effect = aug.map_or("", |a| a.1);
    let aug = aug.map(|a| a.0);
    let t: Vec<f64> = (0..s.q.len()).map(|i| s.time(i)).collect();
    let err = |l: &LoopScore| s.q_raw.iter().zip(&l.q_sim).map(|(m, q)| q - m).collect::<Vec<f64>>();
    let (e_base, e_aug) = (err(base), aug.map(err));
    let label_b = format!("base model: fit {}", super::belt::fit_percent(base.fit_percent));
    let label_a = aug
        .map(|a| format!("with {effect}: fit {}", super::belt::fit_percent(a.fit_percent)))
        .unwrap_or_default();
    let label_ae = format!("with {effect}");
    let mut pos = vec![
        Series::line(&t, &s.q_raw, MEASURED, "measured"),
        Series::line(&t, &base.q_sim, FITTED, &label_b),
    ];
    let mut errs = vec![Series::line(&t, &e_base, FITTED, "base model")];
    if let (Some(a), Some(ea)) = (aug, &e_aug) {
        pos.push(Series::line(&t, &a.q_sim, SIMULATED, &label_a));
        errs.push(Series::line(&t, ea, SIMULATED, &label_ae));
    }
    let panels = vec![
        Panel { title: "position".into(), x_label: "t [s]", y_label: "q [m]", series: pos, monotone_x: true },
        Panel {
            title: "simulated minus measured".into(),
            x_label: "t [s]",
            y_label: "q error [m]",
            series: errs,
            monotone_x: true,
        },
    ];
    let path = out.join(format!("closed_loop_{}.png", s.name));
    draw_panels(&path, 2, 1, &format!("{}: closed loop on the recorded reference", s.name), &panels)?;
    Ok(path)
}

fn markdown(id: &DrivenIdentified) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# frictionid identify report (driven-mass rig)\n");
    for s in &id.signals {
        let _ = writeln!(
            md,
            "- `{}`: {} samples at {} Hz; low-pass at {} Hz{}; {} samples cut at each end; decimation by {}; {} samples left out on each side of a velocity reversal.",
            s.name,
            s.q.len(),
            (1.0 / s.dt).round(),
            s.cutoff,
            if s.cutoff_from_floor { " (from the noise floor)" } else { "" },
            s.border,
            s.decimate,
            s.guard
        );
    }
    let _ = writeln!(md, "\nExported model: `model.toml`; every number below is in `summary.json`.\n");
    let _ = writeln!(md, "## Parameters\n\nStandard errors with the effective sample count of the autocorrelated force residual (`summary.json` also holds the ones that count every sample, the benchmark's convention).\n\n| parameter | base | standard error | augmented | standard error |\n|---|---|---|---|---|");
    let aug = id.augmented();
    let names: Vec<&String> = aug.map_or(&id.base.names, |a| &a.names).iter().collect();
    for name in names {
        let get = |f: &ForceFit| {
            f.names
                .iter()
                .position(|n| n == name)
                .map(|k| (f.theta[k], f.stderr_effective[k]))
                .filter(|(_, e)| e.is_finite())
        };
        let cell = |v: Option<(f64, f64)>| {
            v.map_or("| – | – ".to_string(), |(v, e)| format!("| {v:.6} | {e:.3e} "))
        };
        let _ = writeln!(md, "| `{name}` {}{}|", cell(get(&id.base)), cell(aug.and_then(get)));
    }
    let _ = writeln!(md, "\n## Error before and after\n");
    let _ = writeln!(md, "| measure | base | augmented |\n|---|---|---|");
    let row = |md: &mut String, what: &str, b: String, a: Option<String>| {
        let _ = writeln!(md, "| {what} | {b} | {} |", a.unwrap_or_else(|| "–".into()));
    };
    row(
        &mut md,
        "relative force error %",
        format!("{:.3}", id.base.relative_error_percent()),
        aug.map(|a| format!("{:.3}", a.relative_error_percent())),
    );
    row(
        &mut md,
        "force residual RMS [N]",
        format!("{:.4}", id.base.rms()),
        aug.map(|a| format!("{:.4}", a.rms())),
    );
    row(&mut md, "AIC", format!("{:.1}", id.base.aic()), aug.map(|a| format!("{:.1}", a.aic())));
    for (k, b) in id.base_loops.iter().enumerate() {
        let a = id.augmented_loops.get(k);
        row(
            &mut md,
            &format!("closed-loop position fit % ({})", b.name),
            format!("{:.4}", b.fit_percent),
            a.map(|a| format!("{:.4}", a.fit_percent)),
        );
        row(
            &mut md,
            &format!("closed-loop position error % ({})", b.name),
            format!("{:.5}", b.relative_error_percent),
            a.map(|a| format!("{:.5}", a.relative_error_percent)),
        );
        row(
            &mut md,
            &format!("closed-loop force error % ({})", b.name),
            format!("{:.2}", b.force_error_percent),
            a.map(|a| format!("{:.2}", a.force_error_percent)),
        );
    }
    if let Some(d) = &id.diagnosis {
        let _ = writeln!(md, "\n## What the model lacked\n");
        let _ = writeln!(
            md,
            "Selected effect: **{}**. An effect is selected only when it lowers the BIC by more than {} and the held-out cost (last third of each recording, fitted on the first two) by more than three standard deviations of that cost under noise; sample counts are the effective ones of an autocorrelated residual.\n",
            d.selected.as_deref().unwrap_or("none"),
            crate::diagnose::BIC_MARGIN
        );
        for (r, round) in d.rounds.iter().enumerate() {
            let _ = writeln!(
                md,
                "Round {} (lag-one autocorrelation {:.3}: {:.0} effective of {} samples):\n\n| effect | signature z | delta BIC | delta AIC | held-out gain / margin | selected | signature |\n|---|---|---|---|---|---|---|",
                r + 1, round.rho, round.n_effective, round.n
            );
            for dc in &round.candidates {
                let c = &dc.scores;
                let opt = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.1}"));
                let ho = match (c.heldout_gain, c.heldout_margin) {
                    (Some(g), Some(m)) => format!("{g:.4} / {m:.4}"),
                    _ => "–".into(),
                };
                let _ = writeln!(
                    md,
                    "| {} | {:.2} | {} | {} | {} | {} | {} |",
                    c.name,
                    c.z,
                    opt(c.delta_bic),
                    opt(dc.delta_aic),
                    ho,
                    if c.selected { "yes" } else { "" },
                    c.detail.replace('|', "\\|")
                );
            }
            let _ = writeln!(md);
        }
        if let Some(last) = d.rounds.last().filter(|_| d.rounds.len() > 1) {
            let left: Vec<String> = last
                .candidates
                .iter()
                .filter(|c| c.scores.z > Z_SCREEN)
                .map(|c| format!("{} (signature z {:.1})", c.scores.name, c.scores.z))
                .collect();
            let _ = writeln!(
                md,
                "Left in the augmented model's residual: {}. One effect is added per run; a second one would need its own evidence from a fit on top of the first.\n",
                if left.is_empty() { "nothing above the screening threshold".to_string() } else { left.join(", ") }
            );
        }
    }
    let _ = writeln!(md, "## Figures\n");
    for s in &id.signals {
        let _ = writeln!(md, "![force](force_{}.png)\n", s.name);
        if !id.base_loops.is_empty() {
            let _ = writeln!(md, "![closed loop](closed_loop_{}.png)\n", s.name);
        }
    }
    for w in &id.warnings {
        let _ = writeln!(md, "- warning: {w}");
    }
    md
}
