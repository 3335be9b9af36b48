//! `validate`: an exported model scored on recordings it was not fitted to. On a new
//! realisation of the same model the errors are those of identify's own validation
//! within noise; on recordings with an effect the model lacks, the residual tests flag
//! that effect; a model of another rig, kind or constants is refused naming both files.

use frictionid::commands::{self, IdentifyOptions, MethodArg, SimulateOptions, ValidateOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("frictionid_validate_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn identify(rec: &Path, rig: &Path, name: &str) -> (PathBuf, Value) {
    let out = tmp(name);
    let opts = IdentifyOptions {
        recordings: vec![rec.to_path_buf()],
        rig: rig.to_path_buf(),
        out: out.clone(),
        method: MethodArg::OutputError,
        no_diagnose: true,
        budget: frictionid::pipeline::belt::PASSES,
    };
    let w = commands::identify(&opts, &mut |_| {}).unwrap();
    (out.join("model.toml"), w.summary)
}

fn validate(model: &Path, rec: &Path, rig: &Path, name: &str) -> frictionid::Result<Value> {
    let opts = ValidateOptions {
        model: model.into(),
        recordings: vec![rec.into()],
        rig: rig.into(),
        out: tmp(name),
    };
    commands::validate(&opts, &mut |_| {}).map(|w| w.summary)
}

fn si_rig() -> PathBuf {
    root().join("fixtures/models/si_rig.toml")
}

fn f(v: &Value, path: &[&str]) -> f64 {
    path.iter().fold(v, |v, k| &v[k]).as_f64().unwrap_or_else(|| panic!("{path:?} in {v}"))
}

/// A new realisation (another noise seed) of the model that made `si_pos_noisy.csv`: the
/// exported model scores as identify's validation scored it, and nothing is flagged.
#[test]
fn a_new_recording_of_the_same_model_scores_as_identify_did() {
    let (model, id) = identify(&root().join("fixtures/models/si_pos_noisy.csv"), &si_rig(), "fit");
    // The rig file gives the belt speed by file name: the new recording keeps the name.
    let rec = tmp("rec").join("si_pos_noisy.csv");
    let sim = SimulateOptions {
        model: Some(root().join("fixtures/models/si_pos.toml")),
        duration: Some(10.0),
        rate: Some(1000.0),
        noise_x: 1e-5,
        noise_phi: 1e-4,
        seed: 7,
        no_plot: true,
        measured_only: true,
        out: Some(rec.clone()),
        ..Default::default()
    };
    commands::simulate(&sim, |_, _| {}).unwrap();
    let s = validate(&model, &rec, &si_rig(), "new").unwrap();
    for key in ["nrmse_x", "nrmse_v", "friction_rmse", "breakaway_rmse"] {
        let (a, b) = (f(&s, &["base", key]), f(&id, &["base", key]));
        assert!(a / b > 0.5 && a / b < 2.0, "{key}: {a} on the new recording, {b} in identify");
    }
    assert_eq!(s["flagged_effect"], Value::Null, "{}", s["effects"]);
    assert_eq!(s["selected_effect"], Value::Null);
}

/// Recordings with an effect the model lacks: the residual tests flag that effect, the
/// signature the diagnosis screens on.
#[test]
fn an_undeclared_effect_is_flagged() {
    let (model, _) = identify(&root().join("fixtures/models/si_pos_noisy.csv"), &si_rig(), "fit2");
    for effect in ["pivot_friction", "stribeck"] {
        let rec = root().join(format!("fixtures/models/effect_{effect}_noisy.csv"));
        let s = validate(&model, &rec, &si_rig(), effect).unwrap();
        assert_eq!(s["flagged_effect"].as_str(), Some(effect), "{}", s["effects"]);
    }
}

/// The EMPS base model scored on its own recording gives identify's force error to the
/// last digits, and flags asymmetry, the effect identify's diagnosis selects.
#[test]
fn the_emps_base_model_flags_asymmetry() {
    let rig = root().join("fixtures/emps/emps_rig.toml");
    let rec = root().join("fixtures/emps/emps_estimation.csv");
    let out = tmp("emps");
    let opts = IdentifyOptions {
        recordings: vec![rec.clone()],
        rig: rig.clone(),
        out: out.clone(),
        method: MethodArg::OutputError,
        no_diagnose: false,
        budget: frictionid::pipeline::belt::PASSES,
    };
    let id = commands::identify(&opts, &mut |_| {}).unwrap().summary;
    let s = validate(&out.join("model_base.toml"), &rec, &rig, "emps_v").unwrap();
    let (a, b) =
        (f(&s, &["base", "relative_force_error_percent"]), f(&id, &["base", "relative_force_error_percent"]));
    assert!((a / b - 1.0).abs() < 1e-9, "{a} against {b}");
    assert_eq!(s["flagged_effect"].as_str(), Some("asymmetry"), "{}", s["effects"]);
    let fit = f(&s, &["base", "closed_loop_fit_percent"]);
    assert!((fit - f(&id, &["base", "closed_loop_fit_percent"])).abs() < 1e-9);
}

/// Another rig kind, or other rig constants: refused, naming both files.
#[test]
fn a_model_of_another_rig_is_refused_naming_both() {
    let model = root().join("fixtures/models/si_pos.toml");
    let rec = root().join("fixtures/models/si_pos_noisy.csv");
    let emps = root().join("fixtures/emps/emps_rig.toml");
    let e = validate(&model, &rec, &emps, "kind").unwrap_err().to_string();
    assert!(e.contains("si_pos.toml") && e.contains("emps_rig.toml") && e.contains("`belt`"), "{e}");
    let text = std::fs::read_to_string(si_rig()).unwrap();
    let k1 = text.lines().find(|l| l.trim_start().starts_with("k1")).unwrap().to_string();
    let other = tmp("rig").with_extension("toml");
    std::fs::write(&other, text.replacen(&k1, "k1 = 1234.5", 1)).unwrap();
    let e = validate(&model, &rec, &other, "consts").unwrap_err().to_string();
    assert!(e.contains("si_pos.toml") && e.contains(other.to_str().unwrap()) && e.contains("k1"), "{e}");
}
