//! The report of a `validate` run: `summary.json` of the same shape as identify's (the
//! model's errors under `base`, `augmented` null, the residual tests under `effects`
//! with the effect the new data points to as `flagged_effect`), `report.md` and the same
//! figures. Nothing is fitted, so no model file is written.

use super::identify::Written;
use super::Folder;
use crate::error::Result;
use crate::model::Model;
use crate::pipeline::validate::{BeltScore, DrivenScore, Scored, Whiteness};
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;

fn params_json(m: &Model) -> serde_json::Value {
    let v = match m {
        Model::Belt(m) => toml::Value::try_from(m),
        Model::DrivenMass(m) => toml::Value::try_from(m),
        Model::SpringSlider(m) => toml::Value::try_from(m),
    };
    v.ok().and_then(|v| serde_json::to_value(v).ok()).unwrap_or(serde_json::Value::Null)
}

/// What the terminal shows of a validate run: the model's errors and the effect the
/// recordings point to.
fn terminal(sc: &Scored) -> Vec<String> {
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    let (x, v, rmse, flagged) = match sc {
        Scored::Belt(b) => (
            mean(&b.validations.iter().map(|v| v.nrmse_x).collect::<Vec<_>>()),
            mean(&b.validations.iter().map(|v| v.nrmse_v).collect::<Vec<_>>()),
            b.residuals.friction_rmse,
            &b.flagged,
        ),
        Scored::DrivenMass(d) => (
            mean(&d.loops.iter().map(|l| l.nrmse_q).collect::<Vec<_>>()),
            mean(&d.loops.iter().map(|l| l.nrmse_qd).collect::<Vec<_>>()),
            d.rms,
            &d.flagged,
        ),
    };
    vec![
        format!("NRMSE x {x:.4}, v {v:.4}; friction RMSE {rmse:.4} N"),
        format!("effect the recordings point to: {}", flagged.as_deref().unwrap_or("none")),
    ]
}

pub fn summary(sc: &Scored, model_path: &Path) -> serde_json::Value {
    let mut v = fields(sc, model_path);
    super::summary::stamp(&mut v, "validate");
    v
}

/// The summary's fields, before [`super::summary::stamp`].
fn fields(sc: &Scored, model_path: &Path) -> serde_json::Value {
    let (kind, mut base, effects, flagged, white, recordings) = match sc {
        Scored::Belt(b) => (
            "belt",
            super::identify::measures_from(&b.residuals, &b.validations).to_json(),
            json!(b.candidates),
            b.flagged.clone(),
            &b.whiteness,
            b.signals
                .iter()
                .map(|s| json!({"name": s.name, "file": s.file, "samples": s.t.len()}))
                .collect::<Vec<_>>(),
        ),
        Scored::DrivenMass(d) => (
            "driven_mass",
            super::driven::measures(d.relative_error_percent, d.rms, d.samples, &d.loops),
            json!(d.candidates),
            d.flagged.clone(),
            &d.whiteness,
            d.signals
                .iter()
                .map(|s| json!({"name": s.name, "file": s.file, "samples": s.q.len()}))
                .collect::<Vec<_>>(),
        ),
    };
    base["params"] = params_json(&model_of(sc));
    json!({
        "command": "validate",
        "kind": kind,
        "model": model_path.display().to_string(),
        "base": base,
        "augmented": null,
        "effects": effects,
        "selected_effect": null,
        "flagged_effect": flagged,
        "residual_tests": {"whiteness": white, "signature_threshold_z": crate::diagnose::Z_SCREEN},
        "recordings": recordings,
    })
}

/// The model scored, named by its file.
fn model_label(path: &Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
}

fn model_of(sc: &Scored) -> Model {
    match sc {
        Scored::Belt(b) => Model::Belt(b.model.clone()),
        Scored::DrivenMass(d) => Model::DrivenMass(d.model.clone()),
    }
}

/// Write the report into `folder` and put it in place.
pub fn write(mut folder: Folder, sc: &Scored, model_path: &Path) -> Result<Written> {
    let summary = summary(sc, model_path);
    folder.put("summary.json", serde_json::to_string_pretty(&summary).expect("json").as_bytes())?;
    let out = folder.dir().to_path_buf();
    let mut figures = Vec::new();
    match sc {
        Scored::Belt(b) => {
            let label = model_label(model_path);
            let at = |_: &[f64]| b.model.clone();
            let fitted =
                super::belt::Fitted { model: &b.model, label: &label, theta: &[], cov: None, model_at: &at };
            figures.push(super::belt::friction_curve(&out, &b.signals, &fitted)?);
            figures.push(super::belt::residual_panels(&out, &b.signals, (&b.model, &label), None)?);
            for (s, v) in b.signals.iter().zip(&b.validations) {
                figures.push(super::belt::time_figure(&out, s, v, &label)?);
                figures.push(super::belt::phase_figure(&out, s, v, &label)?);
            }
        }
        Scored::DrivenMass(d) => {
            for (k, s) in d.signals.iter().enumerate() {
                figures.push(super::driven::force_figure(&out, s, &d.model, None)?);
                figures.push(out.join(format!("residual_{}.png", s.name)));
                if let Some(l) = d.loops.get(k) {
                    figures.push(super::driven::loop_figure(&out, s, l, None)?);
                }
            }
        }
    }
    let mut md = markdown(sc, model_path, &summary);
    md.push_str("## Figures\n\n");
    for f in &figures {
        if let Some(name) = f.file_name() {
            md.push_str(&format!("![{0}]({0})\n\n", name.to_string_lossy()));
        }
    }
    for f in figures {
        folder.add(f);
    }
    folder.put_report(&md)?;
    Ok(Written { files: folder.commit()?, summary, lines: terminal(sc), warnings: Vec::new() })
}

fn whiteness_line(md: &mut String, w: &Whiteness) {
    let _ = writeln!(
        md,
        "Whiteness of the residual (Ljung-Box over {} lags on {} thinned samples): Q = {:.1}, p = {:.3e}{}.\n",
        w.lags,
        w.samples,
        w.q,
        w.p,
        if w.p < 1e-3 { ": not white, structure is left" } else { "" }
    );
}

fn markdown(sc: &Scored, model_path: &Path, summary: &serde_json::Value) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# frictionid validate report\n");
    let _ = writeln!(
        md,
        "Model `{}`, scored without fitting; every number is in `summary.json`.\n",
        model_path.display()
    );
    match sc {
        Scored::Belt(b) => belt_md(&mut md, b),
        Scored::DrivenMass(d) => driven_md(&mut md, d),
    }
    let _ = writeln!(md, "## Residual tests\n");
    let flagged = summary["flagged_effect"].as_str();
    let _ = writeln!(
        md,
        "The effect the recordings point to: **{}** (the strongest signature above z = {}).\n",
        flagged.unwrap_or("none"),
        crate::diagnose::Z_SCREEN
    );
    let _ = writeln!(md, "| effect | signature z | signature |\n|---|---|---|");
    for c in summary["effects"].as_array().into_iter().flatten() {
        let _ = writeln!(
            md,
            "| {} | {:.2} | {} |",
            c["name"].as_str().unwrap_or(""),
            c["z"].as_f64().unwrap_or(f64::NAN),
            c["detail"].as_str().unwrap_or("").replace('|', "\\|")
        );
    }
    let w = match sc {
        Scored::Belt(b) => &b.whiteness,
        Scored::DrivenMass(d) => &d.whiteness,
    };
    let _ = writeln!(md);
    whiteness_line(&mut md, w);
    md
}

fn belt_md(md: &mut String, b: &BeltScore) {
    let _ = writeln!(md, "## Errors\n");
    let _ = writeln!(
        md,
        "Friction RMSE {:.4} N, breakaway-force RMSE {:.4} N (the model's law on the measured states).\n",
        b.residuals.friction_rmse, b.residuals.breakaway_rmse
    );
    let _ = writeln!(md, "| recording | NRMSE x | NRMSE v | fit x % | fit v % | long NRMSE x | stick fraction meas / sim | period meas / sim [s] |\n|---|---|---|---|---|---|---|---|");
    for v in &b.validations {
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} | {:.1} | {:.1} | {:.3} | {:.3} / {:.3} | {:.4} / {:.4} |",
            v.recording,
            v.nrmse_x,
            v.nrmse_v,
            v.fit_x,
            v.fit_v,
            v.long_nrmse_x,
            v.measured.stick_fraction,
            v.simulated.stick_fraction,
            v.measured.period,
            v.simulated.period
        );
    }
    let _ = writeln!(md);
}

fn driven_md(md: &mut String, d: &DrivenScore) {
    let _ = writeln!(md, "## Errors\n");
    let _ = writeln!(
        md,
        "Relative force error {:.3} %, force residual RMS {:.4} N over {} decimated samples in motion.\n",
        d.relative_error_percent, d.rms, d.samples
    );
    for l in &d.loops {
        let _ = writeln!(
            md,
            "- closed loop on `{}`: position fit {:.4} %, position error {:.5} %, force error {:.2} %",
            l.name, l.fit_percent, l.relative_error_percent, l.force_error_percent
        );
    }
    let _ = writeln!(md);
}
