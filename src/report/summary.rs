//! What every summary.json shares: its schema's name and version, and the units of the
//! quantities it holds.

use std::collections::BTreeMap;

/// The schema of identify's and validate's summary.json: a reader checks this before it
/// reads a field (a new version renames or removes one; adding fields keeps it).
pub const SCHEMA: &str = "frictionid.summary/1";

/// The error measures' units, as summary.json names them.
const MEASURES: &[(&str, &str)] = &[
    ("nrmse_x", "1"),
    ("nrmse_v", "1"),
    ("long_nrmse_x", "1"),
    ("long_nrmse_v", "1"),
    ("fit_x", "%"),
    ("fit_v", "%"),
    ("friction_rmse", "N"),
    ("breakaway_rmse", "N"),
    ("cost_per_sample", "1 (squared residual over the sensor noise's variance)"),
    ("v_b", "m/s"),
    ("period", "s"),
    ("amplitude", "m"),
    ("stick_fraction", "1"),
];

/// The unit of every parameter named in `params` (an effect's as `effect.name`) and of
/// every error measure.
pub fn units(params: impl IntoIterator<Item = String>) -> BTreeMap<String, &'static str> {
    let mut u: BTreeMap<String, &'static str> = MEASURES.iter().map(|(k, v)| (k.to_string(), *v)).collect();
    for p in params {
        let tail = p.rsplit('.').next().unwrap_or(&p).to_string();
        u.insert(p, crate::model::unit(&tail));
    }
    u
}

/// Put the schema, the command and the units of every parameter the models in `summary`
/// name (under `base` and `augmented`, `params`) into a summary built as JSON.
pub fn stamp(summary: &mut serde_json::Value, command: &str) {
    let mut names = Vec::new();
    for model in ["base", "augmented"] {
        if let Some(p) = summary[model]["params"].as_object() {
            names.extend(p.keys().cloned());
        }
    }
    if let Some(o) = summary.as_object_mut() {
        o.insert("schema".into(), SCHEMA.into());
        o.insert("command".into(), command.into());
        o.insert("units".into(), serde_json::to_value(units(names)).expect("units serialise"));
    }
}
