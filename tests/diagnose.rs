//! Closing the loop on recordings made by `simulate` with an effect switched on and
//! declared nowhere (fixtures/models/effect_*.toml made them; the recordings hold t, x,
//! phi only): the diagnosis names the effect, recovers it, and lowers the error; on a
//! recording without any effect it says none.

use frictionid::identify::Stage;
use frictionid::pipeline::belt::{identify, Identified, Options};
use std::path::Path;

fn run(rec: &str) -> Identified {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let opts = Options {
        recordings: vec![root.join("fixtures/models").join(rec)],
        rig: root.join("fixtures/models/si_rig.toml"),
        stage: Stage::OutputError,
        diagnose: true,
        budget: None,
    };
    identify(&opts, &mut |_| {}).unwrap()
}

/// The effect selected, its fitted values against the truth (within 10 %), and the
/// short-horizon error and the output-error cost lower after than before.
fn check(rec: &str, effect: &str, truth: &[(&str, f64)]) {
    let id = run(rec);
    let d = id.diagnosis.as_ref().unwrap();
    assert_eq!(d.selected.as_deref(), Some(effect), "{:#?}", d.rounds[0].candidates);
    let cand = d.rounds[0].candidates.iter().find(|c| c.name == effect).unwrap();
    let a = d.augmented.as_ref().unwrap();
    let lib = frictionid::diagnose::effects::library();
    let e = lib.iter().find(|e| e.name() == effect).unwrap();
    for (name, want) in truth {
        let k = e.params().iter().position(|p| p.name == *name).unwrap();
        let got = a.fit.theta[9 + k];
        assert!(
            (got / want - 1.0).abs() < 0.1,
            "{effect}.{name}: {got} against {want} (fit on part: {:?})",
            cand.values
        );
        // The exported model file carries the effect's standard error too.
        let se = a.fit.stderr[9 + k];
        let exported = id.augmented_model.as_ref().unwrap();
        assert_eq!(exported.stderr.get(*name).copied(), se.is_finite().then_some(se), "{effect}.{name}");
    }
    // ... and reads back as a model file.
    let text = frictionid::io::model_file::to_toml(id.exported());
    let again =
        frictionid::io::model_file::parse_model(&text, "model.toml").expect("the exported model reads back");
    assert_eq!(&again, id.exported());
    let mean = |v: &[frictionid::identify::validate::Validation]| {
        v.iter().map(|v| v.nrmse_x).sum::<f64>() / v.len() as f64
    };
    let (before, after) = (mean(&id.validations), mean(&id.augmented_validations));
    assert!(after < before, "NRMSE x {before} before, {after} after");
    // The output-error cost, what the fits minimise; the friction residual is read off
    // the reconstructed force, whose filters smear a dwell drop, so the true model need
    // not lower it.
    let (cb, ca) = (id.refined.as_ref().unwrap().cost_per_sample, a.fit.cost_per_sample);
    assert!(ca < cb, "output-error cost per sample {cb} before, {ca} after");
}

#[test]
fn control_without_an_effect_selects_none() {
    let id = run("si_pos_noisy.csv");
    let d = id.diagnosis.as_ref().unwrap();
    assert_eq!(d.selected, None, "{:#?}", d.rounds[0].candidates);
    assert!(id.augmented_model.is_none());
}

#[test]
fn stribeck_is_found() {
    check(
        "effect_stribeck_noisy.csv",
        "stribeck",
        &[("Tc", 0.86), ("Ts", 3.63), ("vs", 0.08), ("delta", 1.5)],
    );
}

#[test]
fn belt_speed_ripple_is_found() {
    check("effect_belt_speed_ripple_noisy.csv", "belt_speed_ripple", &[("eps", 0.05), ("f", 3.0)]);
}

/// On a reverse belt the stuck block moves with the ripple the other way: its phase is
/// recovered too.
#[test]
fn belt_speed_ripple_is_found_on_a_reverse_belt() {
    check(
        "effect_belt_speed_ripple_neg_noisy.csv",
        "belt_speed_ripple",
        &[("eps", 0.05), ("f", 3.0), ("psi", 1.0)],
    );
}

#[test]
fn pivot_friction_is_found() {
    check("effect_pivot_friction_noisy.csv", "pivot_friction", &[("Fp", 0.1)]);
}

#[test]
fn frictional_memory_is_found() {
    check("effect_frictional_memory_noisy.csv", "frictional_memory", &[("tau", 0.005)]);
}

#[test]
fn fade_is_found() {
    check("effect_fade_noisy.csv", "fade", &[("d", 0.2), ("s0", 0.3)]);
}

#[test]
fn dwell_time_is_found() {
    check("effect_dwell_time_noisy.csv", "dwell_time", &[("g", 0.3), ("tau", 0.05)]);
}
