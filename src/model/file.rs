//! Model files (TOML): reading with every error placed at its line and key, range
//! checks on every constant, and writing back what `identify` exports.

use super::*;
use crate::error::InputError;
use crate::io::tomlfile::{self, check_belt_rig, Checks, Violation, ANY, FRACTION, NON_NEGATIVE, POSITIVE};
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
    let table: toml::Table = tomlfile::parse(text, file)?;
    let kind = match table.get("kind") {
        Some(toml::Value::String(s)) => s.clone(),
        Some(_) => {
            return Err(err(tomlfile::line_of(text, &["kind"]), Some("kind"), "must be a string".into()))
        }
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
            let f: BeltFile = tomlfile::parse(text, file)?;
            ModelFile {
                model: Model::Belt(BeltModel { rig: f.rig, friction: f.friction, effects: f.effects }),
                stderr: f.stderr,
                simulation: f.simulation,
            }
        }
        "driven_mass" => {
            let f: DrivenFile = tomlfile::parse(text, file)?;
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
                tomlfile::line_of(text, &["kind"]),
                Some("kind"),
                format!("unknown rig kind `{other}`: expected `belt` or `driven_mass`"),
            ))
        }
    };
    if let Some(v) = first_violation(&mf) {
        let path: Vec<&str> = v.path.split('.').collect();
        return Err(err(tomlfile::line_of(text, &path), Some(&v.path), v.message));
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

/// The first value out of its range, walking the file in a fixed order.
fn first_violation(mf: &ModelFile) -> Option<Violation> {
    let mut checks = Checks::default();
    match &mf.model {
        Model::Belt(m) => {
            check_belt_rig(&mut checks, &m.rig);
            let f = &m.friction;
            checks.add("friction.mu0", f.mu0, NON_NEGATIVE);
            checks.add("friction.t_plus.Ts_p", f.t_plus.ts_p, NON_NEGATIVE);
            checks.add("friction.t_plus.Tmin_p", f.t_plus.tmin_p, NON_NEGATIVE);
            checks.add(
                "friction.t_plus.vmax_p",
                f.t_plus.vmax_p,
                (|v| v > 0.0, "must be positive: the speed at which T+ reaches Tmin_p"),
            );
            checks.add("friction.t_minus.Tinf_n", f.t_minus.tinf_n, NON_NEGATIVE);
            checks.add("friction.t_minus.A1", f.t_minus.a1, NON_NEGATIVE);
            checks.add("friction.t_minus.A2", f.t_minus.a2, NON_NEGATIVE);
            checks.add(
                "friction.t_minus.t1",
                f.t_minus.t1,
                (|v| v > 0.0, "must be positive: a velocity constant of T-"),
            );
            checks.add(
                "friction.t_minus.t2",
                f.t_minus.t2,
                (|v| v > 0.0, "must be positive: a velocity constant of T-"),
            );
            let e = &m.effects;
            if let Some(s) = &e.stribeck {
                checks.add("effects.stribeck.Tc", s.tc, NON_NEGATIVE);
                checks.add("effects.stribeck.Ts", s.ts, NON_NEGATIVE);
                checks.add("effects.stribeck.vs", s.vs, POSITIVE);
                checks.add("effects.stribeck.delta", s.delta, POSITIVE);
            }
            if let Some(d) = &e.dwell_time {
                checks.add("effects.dwell_time.g", d.g, NON_NEGATIVE);
                checks.add("effects.dwell_time.tau", d.tau, POSITIVE);
            }
            if let Some(d) = &e.frictional_memory {
                checks.add("effects.frictional_memory.tau", d.tau, POSITIVE);
            }
            if let Some(d) = &e.fade {
                checks.add("effects.fade.d", d.d, FRACTION);
                checks.add("effects.fade.s0", d.s0, POSITIVE);
            }
            if let Some(d) = &e.belt_speed_ripple {
                checks.add("effects.belt_speed_ripple.eps", d.eps, FRACTION);
                checks.add("effects.belt_speed_ripple.f", d.f, POSITIVE);
                checks.add("effects.belt_speed_ripple.psi", d.psi, ANY);
            }
            if let Some(d) = &e.pivot_friction {
                checks.add("effects.pivot_friction.Fp", d.fp, NON_NEGATIVE);
            }
        }
        Model::DrivenMass(m) => {
            checks.add("rig.M", m.rig.big_m, POSITIVE);
            checks.add("friction.Fc", m.friction.fc, NON_NEGATIVE);
            checks.add("friction.Fv", m.friction.fv, NON_NEGATIVE);
            checks.add("friction.offset", m.friction.offset, ANY);
            if let Some(a) = &m.effects.asymmetry {
                checks.add("effects.asymmetry.Fc_p", a.fc_p, NON_NEGATIVE);
                checks.add("effects.asymmetry.Fc_n", a.fc_n, NON_NEGATIVE);
                checks.add("effects.asymmetry.Fv_p", a.fv_p, NON_NEGATIVE);
                checks.add("effects.asymmetry.Fv_n", a.fv_n, NON_NEGATIVE);
            }
            if let Some(s) = &m.effects.stribeck {
                checks.add("effects.stribeck.Fs", s.fs, NON_NEGATIVE);
                checks.add("effects.stribeck.vs", s.vs, POSITIVE);
                checks.add("effects.stribeck.delta", s.delta, POSITIVE);
            }
        }
    }
    let s = &mf.simulation;
    if let Some(v) = s.v_b {
        checks.add("simulation.v_b", v, ANY);
    }
    if let Some(v) = s.duration {
        checks.add("simulation.duration", v, POSITIVE);
    }
    if let Some(v) = s.rate {
        checks.add("simulation.rate", v, POSITIVE);
    }
    if let Some(i) = &s.initial {
        for (k, v) in
            [("x", i.x), ("v", i.v), ("phi", i.phi), ("w", i.w), ("s", i.s), ("stuck_for", i.stuck_for)]
        {
            checks.add(&format!("simulation.initial.{k}"), v, ANY);
        }
    }
    if let Some(d) = &s.drive {
        checks.add("simulation.drive.amplitude", d.amplitude, ANY);
        checks.add("simulation.drive.frequency", d.frequency, POSITIVE);
        checks.add("simulation.drive.bias", d.bias, ANY);
    }
    let names = parameter_names(&mf.model);
    for (k, v) in &mf.stderr {
        if !names.iter().any(|n| n == k) {
            return Some(Violation {
                path: format!("stderr.{k}"),
                message: format!("not a parameter of this model (its parameters: {})", names.join(", ")),
            });
        }
        checks.add(&format!("stderr.{k}"), *v, NON_NEGATIVE);
    }
    checks.first_violation()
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
