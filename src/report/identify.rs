//! The report of an identify run: the exported model, `summary.json` (the formats of README.md),
//! `report.md` and its figures, all written atomically into one folder.

use crate::error::Result;
use crate::identify::fit::{Fit, NAMES, N_BASE};
use crate::identify::{belt_model, named};
use crate::io::model_file::to_toml;
use crate::pipeline::belt::Identified;
use serde_json::json;
use std::collections::BTreeMap;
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

/// Pairs of the exported model's parameters correlated beyond this (in magnitude) are
/// named beside the table: their errors are not independent, and one interval read
/// alone overstates what is unknown.
const STRONG: f64 = 0.9;

/// The exported model's strongly correlated pairs (both with a standard error), as
/// (name, name, correlation), strongest first.
fn correlated(id: &Identified) -> Vec<(String, String, f64)> {
    let (names, stderr, cov): (Vec<String>, Vec<f64>, Option<&nalgebra::DMatrix<f64>>) =
        match id.diagnosis.as_ref().and_then(|d| d.augmented.as_ref()) {
            Some(a) => (a.names(), a.fit.stderr.clone(), a.fit.cov.as_ref()),
            None => {
                let f = id.final_fit();
                (NAMES.iter().map(|n| n.to_string()).collect(), f.stderr.to_vec(), f.cov.as_ref())
            }
        };
    let Some(cov) = cov else { return Vec::new() };
    let mut out = Vec::new();
    for i in 0..names.len() {
        for j in i + 1..names.len() {
            if !(stderr[i].is_finite() && stderr[j].is_finite()) {
                continue;
            }
            let r = cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt();
            if r.abs() >= STRONG {
                out.push((names[i].clone(), names[j].clone(), r));
            }
        }
    }
    out.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));
    out
}

/// The exported law as equations with its numbers (u = |v_rel| [m/s], forces [N]), and
/// each effect with its values (their forms are docs/MODEL.md's).
fn law_lines(m: &crate::model::BeltModel) -> Vec<String> {
    let (p, n) = (&m.friction.t_plus, &m.friction.t_minus);
    let t_plus = match &m.effects.stribeck {
        Some(s) => format!(
            "T+(u) = {:.6} + ({:.6} - {:.6}) exp(-(u / {:.6})^{:.4})",
            s.tc, s.ts, s.tc, s.vs, s.delta
        ),
        None => format!(
            "T+(u) = {:.6} - ({:.6} - {:.6}) u / {:.6} for u < {:.6}, {:.6} beyond",
            p.ts_p, p.ts_p, p.tmin_p, p.vmax_p, p.vmax_p, p.tmin_p
        ),
    };
    let mut out = vec![
        t_plus,
        format!(
            "T-(u) = {:.6} + {:.6} exp(-u / {:.6}) + {:.6} exp(-u / {:.6})",
            n.tinf_n, n.a1, n.t1, n.a2, n.t2
        ),
        format!(
            "F = -sgn(v_rel) (T(|v_rel|) + {:.6} dN), T = T+ for v_rel > 0 and T- for v_rel < 0",
            m.friction.mu0
        ),
    ];
    if let Ok(toml::Value::Table(effects)) = toml::Value::try_from(&m.effects) {
        for (name, values) in effects.iter().filter(|(k, _)| k.as_str() != "stribeck") {
            let values = values.as_table().map_or(String::new(), |t| {
                t.iter()
                    .map(|(k, v)| {
                        format!("{k} = {}", v.as_float().map_or(v.to_string(), |f| format!("{f:.6}")))
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            });
            out.push(format!("with `{name}`: {values}"));
        }
    }
    out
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
        let selected = match (d.selected.as_deref(), id.misfit()) {
            (Some(e), _) => e.to_string(),
            (None, None) => "none".into(),
            // Off the noise floor "none" would claim the model is complete.
            (None, Some(cost)) => {
                format!("none found (the model leaves {cost:.1} times the noise variance; see the warning)")
            }
        };
        out.push(format!("effect the model lacked: {selected}"));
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

/// Standard errors as summary.json holds them: null where none is given.
fn given(s: f64) -> Option<f64> {
    s.is_finite().then_some(s)
}

/// One model in summary.json: its error measures, parameters and standard errors.
#[derive(serde::Serialize)]
struct ModelEntry<'a> {
    #[serde(flatten)]
    measures: &'a Measures,
    params: BTreeMap<String, f64>,
    stderr: BTreeMap<String, Option<f64>>,
    /// Whether the data identify each base parameter (the base model only).
    #[serde(skip_serializing_if = "Option::is_none")]
    identified: Option<BTreeMap<String, bool>>,
    /// The effect added (the augmented model only).
    #[serde(skip_serializing_if = "Option::is_none")]
    effect: Option<String>,
}

fn base_entry<'a>(fit: &Fit, m: &'a Measures) -> ModelEntry<'a> {
    ModelEntry {
        measures: m,
        params: named(&fit.params),
        stderr: NAMES.iter().zip(fit.stderr).map(|(k, s)| (k.to_string(), given(s))).collect(),
        identified: Some(NAMES.iter().zip(fit.identified).map(|(k, i)| (k.to_string(), i)).collect()),
        effect: None,
    }
}

/// The augmented model: base and effect parameters (the effect's as `effect.name`), and
/// the same measures.
fn augmented_entry<'a>(a: &crate::diagnose::Augmented, m: &'a Measures) -> ModelEntry<'a> {
    let mut params = named(&a.base);
    let mut stderr: BTreeMap<String, Option<f64>> =
        NAMES.iter().zip(&a.fit.stderr).map(|(k, s)| (k.to_string(), given(*s))).collect();
    for (k, name) in a.names().iter().enumerate().skip(N_BASE) {
        let key = format!("{}.{name}", a.effect);
        params.insert(key.clone(), a.fit.theta[k]);
        stderr.insert(key, given(a.fit.stderr[k]));
    }
    ModelEntry { measures: m, params, stderr, identified: None, effect: Some(a.effect.clone()) }
}

#[derive(serde::Serialize)]
struct DiagnosisEntry<'a> {
    ran: bool,
    rounds: &'a [crate::diagnose::Round],
    /// Signatures still above the screen on the augmented model's residual.
    left_after: Option<Vec<String>>,
}

#[derive(serde::Serialize)]
struct EquationErrorEntry {
    params: BTreeMap<String, f64>,
    friction_rmse: f64,
    chi2: f64,
    iterations: u64,
}

#[derive(serde::Serialize)]
struct RefinementEntry {
    segments: usize,
    samples: usize,
    cost_per_sample_before: f64,
    cost_per_sample: f64,
    iterations: u64,
}

#[derive(serde::Serialize)]
struct RecordingEntry<'a> {
    name: &'a str,
    file: &'a str,
    v_b: f64,
    samples: usize,
    stick_phases: usize,
    processing: &'a crate::identify::reconstruct::Processing,
    validation: &'a crate::identify::validate::Validation,
}

#[derive(serde::Serialize)]
struct Correlated {
    a: String,
    b: String,
    r: f64,
}

/// summary.json of a belt-rig identify ([`super::summary::SCHEMA`]): the fields of the
/// file contract (`base`, `augmented`, `effects`, `selected_effect`; docs/MODEL.md) and
/// what the run measured on the way, with the unit of every quantity in `units`.
#[derive(serde::Serialize)]
struct BeltSummary<'a> {
    schema: &'static str,
    command: &'static str,
    kind: &'static str,
    stage: &'static str,
    units: BTreeMap<String, &'static str>,
    base: ModelEntry<'a>,
    /// The base model's again where no effect was selected (the file contract).
    augmented: ModelEntry<'a>,
    effects: &'a [crate::diagnose::Candidate],
    selected_effect: Option<String>,
    diagnosis: Option<DiagnosisEntry<'a>>,
    equation_error: EquationErrorEntry,
    refinement: Option<RefinementEntry>,
    recordings: Vec<RecordingEntry<'a>>,
    warnings: &'a [String],
    work: &'a crate::pipeline::belt::Work,
    stability: &'a [crate::sweep::Map],
    correlated: Vec<Correlated>,
}

/// The summary of `id`; `base` and `augmented` the measures of the base and the
/// augmented model, `maps` the exported model's stability maps.
fn summary(
    id: &Identified,
    base: &Measures,
    augmented: Option<&Measures>,
    maps: &[crate::sweep::Map],
) -> serde_json::Value {
    let diag = id.diagnosis.as_ref();
    let aug_entry =
        diag.and_then(|d| d.augmented.as_ref()).zip(augmented).map(|(a, m)| augmented_entry(a, m));
    let recordings = id
        .signals
        .iter()
        .zip(&id.validations)
        .map(|(s, v)| RecordingEntry {
            name: &s.name,
            file: &s.file,
            v_b: s.v_b,
            samples: s.t.len(),
            stick_phases: s.sticks.len(),
            processing: &s.info,
            validation: v,
        })
        .collect();
    let augmented = aug_entry.unwrap_or_else(|| base_entry(id.final_fit(), base));
    let names = augmented.params.keys().cloned().collect::<Vec<_>>();
    let s = BeltSummary {
        schema: super::summary::SCHEMA,
        command: "identify",
        kind: "belt",
        stage: if id.refined.is_some() { "output-error" } else { "equation-error" },
        units: super::summary::units(names),
        base: base_entry(id.final_fit(), base),
        augmented,
        effects: diag.map_or(&[][..], |d| &d.rounds[0].candidates),
        selected_effect: diag.and_then(|d| d.selected.clone()),
        diagnosis: diag.map(|d| DiagnosisEntry {
            ran: true,
            rounds: &d.rounds,
            left_after: d.rounds.get(1).map(|r| {
                r.candidates
                    .iter()
                    .filter(|c| c.z > crate::diagnose::Z_SCREEN)
                    .map(|c| c.name.clone())
                    .collect()
            }),
        }),
        equation_error: EquationErrorEntry {
            params: named(&id.equation_error.params),
            friction_rmse: crate::diagnose::residuals::residuals(
                &belt_model(&id.rig.rig, &id.equation_error.params),
                &id.signals,
            )
            .friction_rmse,
            chi2: id.equation_error.chi2,
            iterations: id.equation_error.iterations,
        },
        refinement: id.refined.as_ref().map(|r| RefinementEntry {
            segments: r.segments,
            samples: r.samples,
            cost_per_sample_before: r.cost_per_sample_before,
            cost_per_sample: r.cost_per_sample,
            iterations: r.fit.iterations,
        }),
        recordings,
        warnings: &id.warnings,
        work: &id.work,
        stability: maps,
        correlated: correlated(id).into_iter().map(|(a, b, r)| Correlated { a, b, r }).collect(),
    };
    serde_json::to_value(&s).expect("the summary serialises")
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
    let summary = summary(id, &base, augmented.as_ref(), maps);
    folder.put("summary.json", serde_json::to_string_pretty(&summary).expect("json").as_bytes())?;
    let out = folder.dir().to_path_buf();
    for f in figures(&out, id)? {
        folder.add(f);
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
    let _ = writeln!(md, "\nThe exported law (u = |v_rel| in m/s, forces in N):\n");
    let exported = match &id.exported().model {
        crate::model::Model::Belt(m) => law_lines(m),
        _ => Vec::new(),
    };
    for l in exported {
        let _ = writeln!(md, "    {l}");
    }
    let pairs = correlated(id);
    if !pairs.is_empty() {
        let _ = writeln!(
            md,
            "\nStrongly correlated (|r| >= {STRONG}): {}. Their intervals are not independent: the curve over the speeds reached (the band in `friction.png`) is better determined than each constant alone.",
            pairs.iter().map(|(a, b, r)| format!("`{a}` and `{b}` {r:+.3}")).collect::<Vec<_>>().join(", ")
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
    let _ = writeln!(md, "{}Short horizon: the simulation restarts from the measured state at each stick start and scores the next cycle. Long: one run from the first sample.\n",
        augmented.map_or(String::new(), |a| format!("The exported model, with `{}` (the base model's errors are under What the model lacked). ", a.effect)));
    let _ = writeln!(md, "| recording | NRMSE x | NRMSE v | fit x % | fit v % | long NRMSE x | stick fraction meas / sim | period meas / sim [s] | amplitude meas / sim [m] |\n|---|---|---|---|---|---|---|---|---|");
    let validations = if augmented.is_some() { &id.augmented_validations } else { &id.validations };
    for v in validations {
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
        summary[if augmented.is_some() { "augmented" } else { "base" }]["friction_rmse"]
            .as_f64()
            .unwrap_or(f64::NAN)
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
                let misfit = id.misfit().map_or(String::new(), |c| {
                    format!(
                        " The model still leaves {c:.1} times the noise variance (1 is the noise floor): it does not explain the recording, and none of the effects fitted does."
                    )
                });
                let _ = writeln!(
                    md,
                    "None: no effect's signature and fit beat the base model on both BIC and held-out error.{misfit}"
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
                c.heldout_gain.map_or("".into(), |g| match c.heldout_margin {
                    Some(m) => format!("{g:.3} ({m:.3})"),
                    None => format!("{g:.3} (no margin)"),
                }),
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
    let _ = writeln!(md, "![friction characteristic](friction.png)\n\n![residual analysis](residual.png)\n");
    for s in &id.signals {
        if let Some(a) = augmented {
            let _ = writeln!(md, "![{0} before and after {1}]({0}_effect.png)\n", s.name, a.effect);
        }
        let _ = writeln!(
            md,
            "![{0} time histories]({0}_time.png)\n\n![{0} phase planes]({0}_phase.png)\n",
            s.name
        );
    }
    md
}

/// The figures of the exported model (the base model beside it where an effect was
/// added): friction characteristic, residual analysis, time histories and phase planes
/// of each recording, and the effect's before and after.
fn figures(out: &Path, id: &Identified) -> Result<Vec<PathBuf>> {
    use super::belt;
    let rig = &id.rig.rig;
    let fit = id.final_fit();
    let base = belt_model(rig, &fit.params);
    let augmented = id.diagnosis.as_ref().and_then(|d| d.augmented.as_ref());
    let base_at = |th: &[f64]| belt_model(rig, &crate::identify::fit::base_of(th));
    let aug_at = |th: &[f64]| augmented.map_or_else(|| base_at(th), |a| a.model_at(rig, th));
    let label = augmented.map_or("the model".to_string(), |a| format!("the model with {}", a.effect));
    let fitted = match augmented {
        Some(a) => belt::Fitted {
            model: &a.model,
            label: &label,
            theta: &a.fit.theta,
            cov: a.fit.cov.as_ref(),
            model_at: &aug_at,
        },
        None => belt::Fitted {
            model: &base,
            label: &label,
            theta: &fit.params,
            cov: fit.cov.as_ref(),
            model_at: &base_at,
        },
    };
    let mut files = vec![
        belt::friction_curve(out, &id.signals, &fitted)?,
        belt::residual_panels(out, &id.signals, (fitted.model, &label), augmented.map(|_| &base))?,
    ];
    let validations = if augmented.is_some() { &id.augmented_validations } else { &id.validations };
    for (k, (s, v)) in id.signals.iter().zip(validations).enumerate() {
        files.push(belt::time_figure(out, s, v, &label)?);
        files.push(belt::phase_figure(out, s, v, &label)?);
        if let (Some(a), Some(b)) = (augmented, id.validations.get(k)) {
            files.push(belt::effect_figure(out, s, b, v, &a.effect)?);
        }
    }
    Ok(files)
}
