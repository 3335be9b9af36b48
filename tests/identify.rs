//! identify on recordings made by `simulate` from known models (fixtures/models): the
//! parameters come back, the refinement reaches the noise floor, and the exported model
//! behaves like the recording.

use frictionid::commands::{self, SimulateOptions};
use frictionid::identify::{fit::NAMES, Stage};
use frictionid::pipeline::belt::{identify, Identified, Options};
use std::path::{Path, PathBuf};

const TRUTH: [f64; 9] = [3.63, 0.86, 0.27, 1.42, 2.3929, 2.1271, 0.0342, 0.30529, 1.1];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn run(recs: &[PathBuf], stage: Stage) -> Identified {
    let opts = Options {
        recordings: recs.to_vec(),
        rig: root().join("fixtures/models/si_rig.toml"),
        stage,
        diagnose: false,
        budget: None,
    };
    identify(&opts, &mut |_| {}).unwrap()
}

/// What `simulate` needs to write a recording of fixtures/models/`model`.toml to `out`.
fn recording(model: &str, duration: f64, out: &Path) -> SimulateOptions {
    SimulateOptions {
        model: Some(root().join(format!("fixtures/models/{model}.toml"))),
        duration: Some(duration),
        no_plot: true,
        measured_only: true,
        out: Some(out.to_path_buf()),
        ..Default::default()
    }
}

fn noisy(dir: &str) -> PathBuf {
    root().join(format!("fixtures/models/si_{dir}_noisy.csv"))
}

fn rel(id: &Identified, name: &str) -> f64 {
    let i = NAMES.iter().position(|n| *n == name).unwrap();
    id.final_fit().params[i] / TRUTH[i] - 1.0
}

/// Derived quantities: the static value of T- and the slope of T+.
fn static_neg(p: &[f64; 9]) -> f64 {
    p[3] + p[4] + p[5]
}
fn slope_pos(p: &[f64; 9]) -> f64 {
    (p[0] - p[1]) / p[2]
}

fn check(id: &Identified, names: &[&str], tol: f64) {
    for n in names {
        let r = rel(id, n);
        assert!(r.abs() < tol, "{n} off by {:.3} % (tolerance {} %)", 100.0 * r, 100.0 * tol);
    }
}

#[test]
fn belt_forwards_recovers_t_minus_and_mu0() {
    let id = run(&[noisy("pos")], Stage::OutputError);
    let p = id.final_fit().params;
    assert!((static_neg(&p) / static_neg(&TRUTH) - 1.0).abs() < 0.01, "T-(0) {}", static_neg(&p));
    check(&id, &["Tinf_n", "mu0"], 0.01);
    check(&id, &["t1", "t2"], 0.05);
    assert!(id.warnings.iter().any(|w| w.starts_with("T+ is not identified")), "{:?}", id.warnings);
}

#[test]
fn belt_backwards_recovers_t_plus_and_mu0() {
    let id = run(&[noisy("neg")], Stage::OutputError);
    let p = id.final_fit().params;
    check(&id, &["Ts_p", "mu0"], 0.01);
    assert!((slope_pos(&p) / slope_pos(&TRUTH) - 1.0).abs() < 0.05, "slope {}", slope_pos(&p));
    assert!(id.warnings.iter().any(|w| w.starts_with("T- is not identified")), "{:?}", id.warnings);
}

/// Both directions fitted jointly: statics, Tinf_n and mu0 within 1 %,
/// t1, t2 and the slope within 5 %, the cost at the noise floor, and the short-horizon
/// error of x at least halved against the equation-error stage.
#[test]
fn joint_fit_reaches_the_noise_floor() {
    let recs = [noisy("pos"), noisy("neg")];
    let id = run(&recs, Stage::OutputError);
    let p = id.final_fit().params;
    check(&id, &["Ts_p", "Tinf_n", "mu0"], 0.01);
    check(&id, &["t1", "t2"], 0.05);
    assert!((static_neg(&p) / static_neg(&TRUTH) - 1.0).abs() < 0.01);
    assert!((slope_pos(&p) / slope_pos(&TRUTH) - 1.0).abs() < 0.05);
    let r = id.refined.as_ref().unwrap();
    assert!(r.cost_per_sample < 1.5 && r.cost_per_sample > 0.5, "cost per sample {}", r.cost_per_sample);
    assert!(r.cost_per_sample_before > 10.0 * r.cost_per_sample, "the refinement did not lower the cost");
    let ee = run(&recs, Stage::EquationError);
    let nrmse =
        |id: &Identified| id.validations.iter().map(|v| v.nrmse_x).sum::<f64>() / id.validations.len() as f64;
    assert!(nrmse(&ee) > 2.0 * nrmse(&id), "NRMSE x: equation error {}, refined {}", nrmse(&ee), nrmse(&id));
    // The standard errors cover the truth (a loose check here; the bench counts it).
    for i in 0..9 {
        let se = id.final_fit().stderr[i];
        assert!((p[i] - TRUTH[i]).abs() < 4.0 * se, "{}: {} vs {} (se {se:e})", NAMES[i], p[i], TRUTH[i]);
    }
}

/// Noise-free recordings: every parameter within 0.1 %.
#[test]
fn noise_free_recordings_give_the_parameters_to_a_thousandth() {
    let dir = std::env::temp_dir().join(format!("frictionid-nf-{}", std::process::id()));
    let mut recs = Vec::new();
    for d in ["pos", "neg"] {
        let out = dir.join(format!("si_{d}_noisy.csv"));
        commands::simulate(&recording(&format!("si_{d}"), 10.0, &out), |_, _| {}).unwrap();
        recs.push(out);
    }
    let id = run(&recs, Stage::OutputError);
    check(&id, &NAMES, 0.001);
}

/// A long recording (at least twice the cycles of refine's subset, so that the refinement
/// starts on a spread subset of them): the same parameters come back as from a short
/// one, and the refinement ends at the noise floor.
#[test]
fn a_long_recording_is_refined_to_the_noise_floor() {
    let dir = std::env::temp_dir().join(format!("frictionid-long-{}", std::process::id()));
    let out = dir.join("si_pos_noisy.csv");
    // The fixtures' sensor noise.
    let opts = SimulateOptions { noise_x: 1e-5, noise_phi: 1e-4, ..recording("si_pos", 50.0, &out) };
    commands::simulate(&opts, |_, _| {}).unwrap();
    let id = run(&[out], Stage::OutputError);
    let r = id.refined.as_ref().unwrap();
    assert!(r.segments >= 128, "{} segments: the subset is not exercised", r.segments);
    assert!(!id.warnings.iter().any(|w| w.contains("stopped at its cap")), "{:?}", id.warnings);
    assert!(r.cost_per_sample < 1.5 && r.cost_per_sample > 0.5, "cost per sample {}", r.cost_per_sample);
    check(&id, &["Tinf_n", "mu0"], 0.01);
    check(&id, &["t1", "t2"], 0.05);
}

/// The identified model, simulated again from the recording's state, has the
/// recording's cycles: stick fraction, period and amplitude within 5 %.
#[test]
fn the_exported_model_reproduces_the_cycle_statistics() {
    let id = run(&[noisy("pos"), noisy("neg")], Stage::OutputError);
    for v in &id.validations {
        let (m, s) = (&v.measured, &v.simulated);
        for (what, a, b) in [
            ("stick fraction", m.stick_fraction, s.stick_fraction),
            ("period", m.period, s.period),
            ("amplitude", m.amplitude, s.amplitude),
        ] {
            assert!((b / a - 1.0).abs() < 0.05, "{}: {what} measured {a}, simulated {b}", v.recording);
        }
    }
}
