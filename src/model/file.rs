//! Model files (TOML): reading with every error placed at its line and key, range
//! checks on every constant, and writing back what `identify` exports.

use super::*;
use crate::error::InputError;
use std::path::Path;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BeltFile {
    kind: String,
    rig: BeltRig,
    friction: BeltFriction,
    #[serde(default, skip_serializing_if = "is_default")]
    effects: Effects,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    stderr: BTreeMap<String, f64>,
    #[serde(default, skip_serializing_if = "is_default")]
    simulation: SimulationSpec,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DrivenFile {
    kind: String,
    rig: DrivenRig,
    friction: DrivenFriction,
    #[serde(default, skip_serializing_if = "is_default")]
    effects: DrivenEffects,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    stderr: BTreeMap<String, f64>,
    #[serde(default, skip_serializing_if = "is_default")]
    simulation: SimulationSpec,
}

fn is_default<T: Default + PartialEq>(t: &T) -> bool {
    *t == T::default()
}

/// Read and check a model file.
pub fn read_model(path: &Path) -> Result<ModelFile, crate::Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| crate::Error::Io { path: path.to_path_buf(), source })?;
    Ok(parse_model(&text, &path.display().to_string())?)
}

/// Parse and check the text of a model file; `file` names it in errors.
pub fn parse_model(text: &str, file: &str) -> Result<ModelFile, InputError> {
    let err = |line: Option<usize>, field: Option<&str>, message: String| InputError {
        file: file.to_string(),
        line,
        field: field.map(str::to_string),
        message,
    };
    let table: toml::Table = toml::from_str(text).map_err(|e| de_error(text, file, &e))?;
    let kind = match table.get("kind") {
        Some(toml::Value::String(s)) => s.clone(),
        Some(_) => return Err(err(line_of(text, &["kind"]), Some("kind"), "must be a string".into())),
        None => {
            return Err(err(
                None,
                Some("kind"),
                "missing: say `kind = \"belt\"` or `kind = \"driven_mass\"`".into(),
            ))
        }
    };
    let mf = match kind.as_str() {
        "belt" => {
            let f: BeltFile = toml::from_str(text).map_err(|e| de_error(text, file, &e))?;
            ModelFile {
                model: Model::Belt(BeltModel { rig: f.rig, friction: f.friction, effects: f.effects }),
                stderr: f.stderr,
                simulation: f.simulation,
            }
        }
        "driven_mass" => {
            let f: DrivenFile = toml::from_str(text).map_err(|e| de_error(text, file, &e))?;
            ModelFile {
                model: Model::DrivenMass(DrivenModel {
                    rig: f.rig,
                    friction: f.friction,
                    effects: f.effects,
                }),
                stderr: f.stderr,
                simulation: f.simulation,
            }
        }
        other => {
            return Err(err(
                line_of(text, &["kind"]),
                Some("kind"),
                format!("unknown rig kind `{other}`: expected `belt` or `driven_mass`"),
            ))
        }
    };
    if let Some(v) = first_violation(&mf) {
        let path: Vec<&str> = v.path.split('.').collect();
        return Err(err(line_of(text, &path), Some(&v.path), v.message));
    }
    Ok(mf)
}

/// Render a model file as TOML (what `identify` writes).
pub fn to_toml(mf: &ModelFile) -> String {
    let body = match &mf.model {
        Model::Belt(m) => toml::to_string(&BeltFile {
            kind: "belt".into(),
            rig: m.rig.clone(),
            friction: m.friction.clone(),
            effects: m.effects.clone(),
            stderr: mf.stderr.clone(),
            simulation: mf.simulation.clone(),
        }),
        Model::DrivenMass(m) => toml::to_string(&DrivenFile {
            kind: "driven_mass".into(),
            rig: m.rig.clone(),
            friction: m.friction.clone(),
            effects: m.effects.clone(),
            stderr: mf.stderr.clone(),
            simulation: mf.simulation.clone(),
        }),
    };
    body.expect("a model of finite numbers always serialises")
}

fn de_error(text: &str, file: &str, e: &toml::de::Error) -> InputError {
    let line = e.span().map(|s| line_number(text, s.start));
    let mut message = e.message().trim().replace('\n', "; ");
    let field =
        message.split('`').nth(1).filter(|_| message.starts_with("unknown field")).map(str::to_string);
    // A syntax error's own words rarely say which setting it is in: quote the line.
    if let Some(l) = line.and_then(|l| text.lines().nth(l - 1)) {
        if !message.starts_with("unknown field") && !l.trim().is_empty() {
            message = format!("{message} (the line reads `{}`)", l.trim());
        }
    }
    InputError { file: file.to_string(), line, field, message }
}

fn line_number(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// The line of the value at a dotted key path, for messages about values that parsed.
fn line_of(text: &str, path: &[&str]) -> Option<usize> {
    let doc = toml_edit::ImDocument::parse(text).ok()?;
    let mut item = doc.as_item();
    for k in path {
        item = item.get(k)?;
    }
    item.span().map(|s| line_number(text, s.start))
}

struct Violation {
    path: String,
    message: String,
}

/// A constraint on one value: a predicate and what the value must be.
type Rule = (fn(f64) -> bool, &'static str);
const POSITIVE: Rule = (|v| v > 0.0, "must be positive");
const NON_NEGATIVE: Rule = (|v| v >= 0.0, "must be zero or positive");
const ANY: Rule = (|_| true, "");
const FRACTION: Rule = (|v| (0.0..1.0).contains(&v), "must be in [0, 1)");

/// The first value out of its range, walking the file in a fixed order.
fn first_violation(mf: &ModelFile) -> Option<Violation> {
    let mut checks: Vec<(String, f64, Rule)> = Vec::new();
    let mut add = |path: &str, v: f64, r: Rule| checks.push((path.to_string(), v, r));
    match &mf.model {
        Model::Belt(m) => {
            let r = &m.rig;
            add("rig.m", r.m, POSITIVE);
            add("rig.J", r.j, POSITIVE);
            add("rig.r", r.r, POSITIVE);
            add(
                "rig.k1",
                r.k1,
                (|v| v > 0.0, "must be positive: the block's spring to the base sets the rig's time scale"),
            );
            add("rig.k2", r.k2, NON_NEGATIVE);
            add("rig.k3", r.k3, NON_NEGATIVE);
            add("rig.c1", r.c1, NON_NEGATIVE);
            add("rig.c2", r.c2, NON_NEGATIVE);
            let f = &m.friction;
            add("friction.mu0", f.mu0, NON_NEGATIVE);
            add("friction.t_plus.Ts_p", f.t_plus.ts_p, NON_NEGATIVE);
            add("friction.t_plus.Tmin_p", f.t_plus.tmin_p, NON_NEGATIVE);
            add(
                "friction.t_plus.vmax_p",
                f.t_plus.vmax_p,
                (|v| v > 0.0, "must be positive: the speed at which T+ reaches Tmin_p"),
            );
            add("friction.t_minus.Tinf_n", f.t_minus.tinf_n, NON_NEGATIVE);
            add("friction.t_minus.A1", f.t_minus.a1, NON_NEGATIVE);
            add("friction.t_minus.A2", f.t_minus.a2, NON_NEGATIVE);
            add(
                "friction.t_minus.t1",
                f.t_minus.t1,
                (|v| v > 0.0, "must be positive: a velocity constant of T-"),
            );
            add(
                "friction.t_minus.t2",
                f.t_minus.t2,
                (|v| v > 0.0, "must be positive: a velocity constant of T-"),
            );
            let e = &m.effects;
            if let Some(s) = &e.stribeck {
                add("effects.stribeck.Tc", s.tc, NON_NEGATIVE);
                add("effects.stribeck.Ts", s.ts, NON_NEGATIVE);
                add("effects.stribeck.vs", s.vs, POSITIVE);
                add("effects.stribeck.delta", s.delta, POSITIVE);
            }
            if let Some(d) = &e.dwell_time {
                add("effects.dwell_time.g", d.g, NON_NEGATIVE);
                add("effects.dwell_time.tau", d.tau, POSITIVE);
            }
            if let Some(d) = &e.frictional_memory {
                add("effects.frictional_memory.tau", d.tau, POSITIVE);
            }
            if let Some(d) = &e.fade {
                add("effects.fade.d", d.d, FRACTION);
                add("effects.fade.s0", d.s0, POSITIVE);
            }
            if let Some(d) = &e.belt_speed_ripple {
                add("effects.belt_speed_ripple.eps", d.eps, FRACTION);
                add("effects.belt_speed_ripple.f", d.f, POSITIVE);
                add("effects.belt_speed_ripple.psi", d.psi, ANY);
            }
            if let Some(d) = &e.pivot_friction {
                add("effects.pivot_friction.Fp", d.fp, NON_NEGATIVE);
            }
        }
        Model::DrivenMass(m) => {
            add("rig.M", m.rig.big_m, POSITIVE);
            add("friction.Fc", m.friction.fc, NON_NEGATIVE);
            add("friction.Fv", m.friction.fv, NON_NEGATIVE);
            add("friction.offset", m.friction.offset, ANY);
            if let Some(a) = &m.effects.asymmetry {
                add("effects.asymmetry.Fc_p", a.fc_p, NON_NEGATIVE);
                add("effects.asymmetry.Fc_n", a.fc_n, NON_NEGATIVE);
                add("effects.asymmetry.Fv_p", a.fv_p, NON_NEGATIVE);
                add("effects.asymmetry.Fv_n", a.fv_n, NON_NEGATIVE);
            }
            if let Some(s) = &m.effects.stribeck {
                add("effects.stribeck.Fs", s.fs, NON_NEGATIVE);
                add("effects.stribeck.vs", s.vs, POSITIVE);
                add("effects.stribeck.delta", s.delta, POSITIVE);
            }
        }
    }
    let s = &mf.simulation;
    if let Some(v) = s.v_b {
        add("simulation.v_b", v, ANY);
    }
    if let Some(v) = s.duration {
        add("simulation.duration", v, POSITIVE);
    }
    if let Some(v) = s.rate {
        add("simulation.rate", v, POSITIVE);
    }
    if let Some(i) = &s.initial {
        for (k, v) in [("x", i.x), ("v", i.v), ("phi", i.phi), ("w", i.w)] {
            add(&format!("simulation.initial.{k}"), v, ANY);
        }
    }
    if let Some(d) = &s.drive {
        add("simulation.drive.amplitude", d.amplitude, ANY);
        add("simulation.drive.frequency", d.frequency, POSITIVE);
        add("simulation.drive.bias", d.bias, ANY);
    }
    let names = parameter_names(&mf.model);
    for (k, v) in &mf.stderr {
        if !names.iter().any(|n| n == k) {
            return Some(Violation {
                path: format!("stderr.{k}"),
                message: format!("not a parameter of this model (its parameters: {})", names.join(", ")),
            });
        }
        add(&format!("stderr.{k}"), *v, NON_NEGATIVE);
    }
    checks.into_iter().find_map(|(path, v, (ok, what))| {
        if !v.is_finite() {
            Some(Violation { path, message: format!("must be a finite number, got {v}") })
        } else if !ok(v) {
            Some(Violation { path, message: format!("{what}, got {v}") })
        } else {
            None
        }
    })
}

/// The names of a model's numeric parameters (the leaves of its file), so that a
/// standard error names something that exists.
pub fn parameter_names(model: &Model) -> Vec<String> {
    let value = match model {
        Model::Belt(m) => toml::Value::try_from(m),
        Model::DrivenMass(m) => toml::Value::try_from(m),
    }
    .expect("a model serialises");
    let mut out = Vec::new();
    fn walk(v: &toml::Value, out: &mut Vec<String>) {
        if let toml::Value::Table(t) = v {
            for (k, v) in t {
                match v {
                    toml::Value::Float(_) | toml::Value::Integer(_) => out.push(k.clone()),
                    _ => walk(v, out),
                }
            }
        }
    }
    walk(&value, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_models_round_trip() {
        for name in ["paper", "si_pos", "si_neg"] {
            let path = format!("{}/fixtures/models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
            let mf = read_model(Path::new(&path)).unwrap();
            let again = parse_model(&to_toml(&mf), "again").unwrap();
            assert_eq!(mf, again, "{name}");
        }
    }

    #[test]
    fn unknown_key_names_key_and_line() {
        let text = "kind = \"belt\"\n[rig]\nm = 1\nJ = 1\nr = 1\nk_1 = 3\nk1 = 1\nk2 = 1\nk3 = 1\n";
        let e = parse_model(text, "rig.toml").unwrap_err();
        assert_eq!(e.line, Some(6), "{e}");
        assert_eq!(e.field.as_deref(), Some("k_1"), "{e}");
    }
}
