//! Model files (TOML): reading with every error placed at its line and key, range
//! checks on every constant, and writing back what `identify` exports.

use super::tomlfile::{self, check_belt_rig, Checks, Violation, ANY, FRACTION, NON_NEGATIVE, POSITIVE};
use crate::error::InputError;
use crate::model::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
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

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SliderFile {
    kind: String,
    #[serde(default, skip_serializing_if = "is_default")]
    kinetic_spread: f64,
    #[serde(default, skip_serializing_if = "is_default")]
    kinetic_correlation: f64,
    rig: crate::model::slider::SliderRig,
    kinetic: crate::model::slider::KineticLaw,
    #[serde(rename = "static")]
    static_friction: crate::model::slider::StaticFriction,
    #[serde(default, skip_serializing_if = "is_default")]
    effects: crate::model::slider::SliderEffects,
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
        None => return Err(err(None, Some("kind"), format!("missing: say `kind = ...`, one of {KINDS}"))),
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
        "spring_slider" => {
            let f: SliderFile = tomlfile::parse(text, file)?;
            ModelFile {
                model: Model::SpringSlider(crate::model::slider::SliderModel {
                    rig: f.rig,
                    kinetic: f.kinetic,
                    static_friction: f.static_friction,
                    kinetic_spread: f.kinetic_spread,
                    kinetic_correlation: f.kinetic_correlation,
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
                format!("unknown rig kind `{other}`: expected {KINDS}"),
            ))
        }
    };
    if let Some(v) = first_violation(&mf) {
        let path: Vec<&str> = v.path.split('.').collect();
        return Err(err(tomlfile::line_of(text, &path), Some(&v.path), v.message));
    }
    Ok(mf)
}

/// The kinds a model file may declare.
const KINDS: &str = "`belt`, `driven_mass` or `spring_slider`";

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
        Model::SpringSlider(m) => toml::to_string(&SliderFile {
            kind: "spring_slider".into(),
            kinetic_spread: m.kinetic_spread,
            kinetic_correlation: m.kinetic_correlation,
            rig: m.rig.clone(),
            kinetic: m.kinetic.clone(),
            static_friction: m.static_friction.clone(),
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
        Model::SpringSlider(m) => check_slider(&mut checks, m),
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

/// Ranges of a slider model: a law that weakens (or not) but stays a friction law.
pub(crate) fn check_slider(checks: &mut Checks, m: &crate::model::slider::SliderModel) {
    use crate::model::slider::KineticLaw;
    checks.add("rig.m", m.rig.m, POSITIVE);
    checks.add("rig.k", m.rig.k, POSITIVE);
    checks.add("rig.V", m.rig.v_drive, ANY);
    if let Some(n) = m.rig.normal {
        checks.add("rig.N", n, POSITIVE);
    }
    match m.kinetic {
        KineticLaw::Linear { mu_k, gamma } => {
            checks.add("kinetic.mu_k", mu_k, NON_NEGATIVE);
            checks.add("kinetic.gamma", gamma, ANY);
        }
        KineticLaw::Stribeck { mu_c, dmu, v_s } => {
            checks.add("kinetic.mu_c", mu_c, NON_NEGATIVE);
            checks.add("kinetic.dmu", dmu, ANY);
            checks.add("kinetic.v_s", v_s, POSITIVE);
        }
        KineticLaw::Rate { mu_r, b, v_c } => {
            checks.add("kinetic.mu_r", mu_r, NON_NEGATIVE);
            checks.add("kinetic.b", b, ANY);
            checks.add("kinetic.v_c", v_c, POSITIVE);
        }
    }
    checks.add("static.mu_s", m.static_friction.mu_s, NON_NEGATIVE);
    checks.add("static.spread", m.static_friction.spread, NON_NEGATIVE);
    checks.add("kinetic_spread", m.kinetic_spread, NON_NEGATIVE);
    checks.add(
        "kinetic_correlation",
        m.kinetic_correlation,
        (|v| (-1.0..=1.0).contains(&v), "must be in [-1, 1]"),
    );
    if let Some(a) = &m.effects.aging {
        checks.add("effects.aging.beta", a.beta, ANY);
        checks.add("effects.aging.tau", a.tau, POSITIVE);
    }
}

/// The names of a model's numeric parameters (the leaves of its file), so that a
/// standard error names something that exists.
pub fn parameter_names(model: &Model) -> Vec<String> {
    let value = match model {
        Model::Belt(m) => toml::Value::try_from(m),
        Model::DrivenMass(m) => toml::Value::try_from(m),
        Model::SpringSlider(m) => toml::Value::try_from(m),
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

/// The built-in presets, by name. `paper` is Fig. 10 in unit scales (omega = 1, k2 = 1,
/// L = 1, r = 1), from rest over t in [0, 5000]; the shipped
/// `fixtures/models/paper.toml` is its one source, and `paper::fig10().to_si` must agree
/// with it (tested).
pub fn preset(name: &str) -> Option<ModelFile> {
    match name {
        "paper" => Some(
            parse_model(include_str!("../../fixtures/models/paper.toml"), "preset paper")
                .expect("the shipped preset parses"),
        ),
        _ => None,
    }
}

/// Names accepted by [`preset`].
pub const PRESETS: &[&str] = &["paper"];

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

    /// The paper's form converts the SI rig both ways, and its Fig. 10 in unit scales is
    /// the shipped preset file.
    #[test]
    fn si_round_trip_and_preset_file_agree() {
        let path = format!("{}/fixtures/models/si_pos.toml", env!("CARGO_MANIFEST_DIR"));
        let mf = read_model(std::path::Path::new(&path)).unwrap();
        let Model::Belt(m) = &mf.model else { panic!() };
        let (p, s) = crate::model::paper::PaperParams::from_si(m, 0.13, 0.01).unwrap();
        // The SI rig has the paper's ratios.
        assert!((p.alpha1 - 1.87).abs() < 1e-12 && (p.alpha2 - 0.72).abs() < 1e-12);
        assert!((p.beta3 - 2.47).abs() < 1e-12 && (p.beta1 - 2.87).abs() < 1e-12);
        let (back, vb) = p.to_si(&s).unwrap();
        assert!((vb - 0.13).abs() < 1e-15);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-13 * a.abs().max(b.abs()).max(1e-300);
        assert!(close(back.rig.m, m.rig.m) && close(back.rig.j, m.rig.j) && close(back.rig.k3, m.rig.k3));
        assert!(close(back.friction.t_minus.t1, m.friction.t_minus.t1));
        let unit = crate::model::paper::Scales { omega: 1.0, k2: 1.0, length: 1.0, r: 1.0 };
        let (fig, vb) = crate::model::paper::fig10().to_si(&unit).unwrap();
        let Model::Belt(pre) = preset("paper").unwrap().model else { panic!() };
        assert_eq!(preset("paper").unwrap().simulation.v_b, Some(vb));
        for (a, b) in [
            (fig.rig.m, pre.rig.m),
            (fig.rig.j, pre.rig.j),
            (fig.rig.k1, pre.rig.k1),
            (fig.rig.k3, pre.rig.k3),
        ] {
            assert!(close(a, b), "{a} vs {b}");
        }
        assert_eq!(fig.friction, pre.friction);
    }
}
