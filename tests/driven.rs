//! The driven-mass rig (docs/MODEL.md, the driven-mass rig): identify on the real EMPS recording
//! (fixtures/emps/, the benchmark's estimation data) against the published values and
//! against SciPy, and on closed-loop recordings simulated from known models (the EMPS
//! controller driven by the EMPS reference), where each effect must be found and the
//! control must say none.

use frictionid::io::driven::parse_driven_rig;
use frictionid::io::rig::{read_any_rig, AnyRig};
use frictionid::model::{Asymmetry, DrivenFriction, DrivenModel, DrivenRig, DrivenStribeck};
use frictionid::pipeline::driven::{identify_driven, DrivenIdentified};
use frictionid::sim::{self, driven::Loop};
use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn emps_rig() -> frictionid::io::driven::DrivenRigFile {
    match read_any_rig(&root().join("fixtures/emps/emps_rig.toml")).unwrap() {
        AnyRig::DrivenMass(r) => r,
        _ => panic!("the EMPS rig is a driven mass"),
    }
}

fn run(recs: &[PathBuf]) -> DrivenIdentified {
    identify_driven(recs, &emps_rig(), true, &mut |_| {}).unwrap()
}

/// With frictionid's default reversal guard instead of the benchmark's every sample.
fn run_guarded(recs: &[PathBuf]) -> DrivenIdentified {
    let mut rig = emps_rig();
    rig.least_squares.reversal_guard = None;
    identify_driven(recs, &rig, true, &mut |_| {}).unwrap()
}

fn param(f: &frictionid::identify::driven::ForceFit, name: &str) -> f64 {
    f.theta[f.names.iter().position(|n| n == name).unwrap()]
}

/// The published IDIM-LS values (the data's README): within 1 %; and SciPy's IDIM-LS
/// with the same processing (scripts/scipy_emps_reference.py): within 1e-9.
#[test]
fn emps_base_model_matches_the_published_values_and_scipy() {
    let id = run(&[root().join("fixtures/emps/emps_estimation.csv")]);
    let published = [("M", 95.1089), ("Fv", 203.5034), ("Fc", 20.3935), ("offset", -3.1648)];
    for (name, want) in published {
        let got = param(&id.base, name);
        assert!((got / want - 1.0).abs() < 0.01, "{name}: {got} against the published {want}");
    }
    let text = std::fs::read_to_string(root().join("fixtures/scipy/emps_idim_ls.csv")).unwrap();
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (want, want_se): (f64, f64) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        if f[0] == "relative_error_percent" {
            let got = id.base.relative_error_percent();
            assert!((got / want - 1.0).abs() < 1e-9, "relative error {got} against SciPy's {want}");
            continue;
        }
        let k = id.base.names.iter().position(|n| n == f[0]).unwrap();
        let (got, se) = (id.base.theta[k], id.base.stderr[k]);
        assert!((got / want - 1.0).abs() < 1e-9, "{}: {got} against SciPy's {want}", f[0]);
        assert!((se / want_se - 1.0).abs() < 1e-6, "{} stderr: {se} against SciPy's {want_se}", f[0]);
    }
}

/// On the real recording the diagnosis names `asymmetry` (the viscous friction differs
/// by direction), and every error measure falls: relative force error, AIC, and the
/// closed loop's force error; the closed loop holds the position either way.
#[test]
fn emps_diagnosis_finds_asymmetry_and_lowers_every_error() {
    let id = run(&[root().join("fixtures/emps/emps_estimation.csv")]);
    let d = id.diagnosis.as_ref().unwrap();
    assert_eq!(d.selected.as_deref(), Some("asymmetry"), "{:#?}", d.rounds);
    let a = id.augmented().unwrap();
    let (fv_p, fv_n) = (param(a, "Fv_p"), param(a, "Fv_n"));
    let se = a.stderr[a.names.iter().position(|n| n == "Fv_p").unwrap()];
    assert!((fv_n - fv_p) > 10.0 * se, "Fv_p {fv_p}, Fv_n {fv_n}, se {se}");
    let (b_rel, a_rel) = (id.base.relative_error_percent(), a.relative_error_percent());
    assert!(a_rel < 0.9 * b_rel, "relative force error {b_rel} % before, {a_rel} % after");
    assert!(a.aic() < id.base.aic() - 10.0, "AIC {} before, {} after", id.base.aic(), a.aic());
    let (bl, al) = (&id.base_loops[0], &id.augmented_loops[0]);
    assert!(al.force_error_percent < bl.force_error_percent, "{bl:?} {al:?}");
    assert!(bl.fit_percent > 99.9 && al.fit_percent > 99.9, "{} {}", bl.fit_percent, al.fit_percent);
    // The same conclusion with the samples near reversals left out.
    let g = run_guarded(&[root().join("fixtures/emps/emps_estimation.csv")]);
    assert_eq!(g.diagnosis.as_ref().unwrap().selected.as_deref(), Some("asymmetry"));
}

/// A closed-loop recording of `model` under the EMPS controller and reference, written
/// as CSV with the EMPS columns: the position read by an encoder of the EMPS's
/// resolution (5e-8 m, the step of its recorded `qm`), the reference and the voltage;
/// with `added` (a force applied after the controller's saturation), also a `pulse`
/// column of it.
fn synthetic_with(model: &DrivenModel, name: &str, added: Option<&dyn Fn(usize) -> Vec<f64>>) -> PathBuf {
    let rig = emps_rig();
    let table = frictionid::io::read_table(&root().join("fixtures/emps/emps_estimation.csv")).unwrap();
    let qg = table.column("qg").unwrap();
    let added = added.map(|f| f(qg.len()));
    let gain = rig.channels.u.scale;
    let lp = Loop::of_rig(&rig, qg, added.as_deref(), 0.0, 1e-3).unwrap();
    let run = sim::simulate_closed_loop(model, &lp, 0.0, 0.0, &frictionid::identify::sim_settings()).unwrap();
    let step = 5e-8;
    let mut csv = String::from(if added.is_some() { "t,qm,qg,vir,pulse\n" } else { "t,qm,qg,vir\n" });
    for (i, g) in qg.iter().enumerate() {
        let extra = added.as_ref().map_or(String::new(), |a| format!(",{}", a[i]));
        csv.push_str(&format!(
            "{},{},{},{}{extra}\n",
            i as f64 * 1e-3,
            (run.q[i] / step).round() * step,
            g,
            run.u[i] / gain
        ));
    }
    let dir = std::env::temp_dir().join(format!("frictionid_driven_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.csv"));
    std::fs::write(&path, csv).unwrap();
    path
}

fn synthetic(model: &DrivenModel, name: &str) -> PathBuf {
    synthetic_with(model, name, None)
}

/// Force pulses the controller does not make, added after its saturation (the EMPS
/// benchmark's pulses data): 40 N for 50 ms every 2 s, alternating in sign [N].
fn pulses(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let t = i as f64 * 1e-3;
            let k = (t / 2.0).floor();
            if t - 2.0 * k < 0.05 && k >= 1.0 {
                if k as i64 % 2 == 0 {
                    40.0
                } else {
                    -40.0
                }
            } else {
                0.0
            }
        })
        .collect()
}

/// A recording with the pulses added to the loop: the rig file's `added` channel puts
/// them into the closed-loop validation, which then tracks the recording to its encoder
/// step; without the channel the same loop misses each pulse's kick. The identified
/// friction is the same either way (the force fit reads the total force).
#[test]
fn an_added_input_enters_the_closed_loop() {
    let rig = emps_rig();
    let rec = synthetic_with(&base_truth(), "pulses", Some(&pulses));
    let text = std::fs::read_to_string(root().join("fixtures/emps/emps_rig.toml")).unwrap();
    let with = text.replace("[channels]\n", "[channels]\nadded = { column = \"pulse\" }\n");
    let with = parse_driven_rig(&with, "with_added.toml").unwrap();
    let (a, b) = (
        identify_driven(std::slice::from_ref(&rec), &with, false, &mut |_| {}).unwrap(),
        identify_driven(std::slice::from_ref(&rec), &rig, false, &mut |_| {}).unwrap(),
    );
    let (la, lb) = (&a.base_loops[0], &b.base_loops[0]);
    eprintln!(
        "closed loop with the added channel: fit {:.5} %, position error {:.4} %; without: fit {:.5} %, position error {:.4} %",
        la.fit_percent, la.relative_error_percent, lb.fit_percent, lb.relative_error_percent
    );
    assert!(la.relative_error_percent < 0.2 * lb.relative_error_percent, "with {la:?}\nwithout {lb:?}");
    assert!(
        100.0 - la.fit_percent < 0.2 * (100.0 - lb.fit_percent),
        "with {} %, without {} %",
        la.fit_percent,
        lb.fit_percent
    );
    for k in 0..a.base.theta.len() {
        assert_eq!(a.base.theta[k], b.base.theta[k], "{}", a.base.names[k]);
    }
    // A misspelt column in the channel is refused by name.
    let bad = text.replace("[channels]\n", "[channels]\nadded = { column = \"pulses\" }\n");
    let bad = parse_driven_rig(&bad, "bad.toml").unwrap();
    let Err(e) = identify_driven(std::slice::from_ref(&rec), &bad, false, &mut |_| {}) else {
        panic!("accepted")
    };
    assert!(e.to_string().contains("pulses"), "{e}");
}

fn base_truth() -> DrivenModel {
    DrivenModel {
        rig: DrivenRig { big_m: 95.1089 },
        friction: DrivenFriction { fc: 20.3935, fv: 203.5034, offset: -3.1648 },
        effects: Default::default(),
    }
}

#[test]
fn synthetic_control_recovers_the_base_and_selects_none() {
    let id = run_guarded(&[synthetic(&base_truth(), "control")]);
    for (name, want) in [("M", 95.1089), ("Fc", 20.3935), ("Fv", 203.5034), ("offset", -3.1648)] {
        let got = param(&id.base, name);
        assert!((got / want - 1.0).abs() < 0.01, "{name}: {got} against {want}");
    }
    let d = id.diagnosis.as_ref().unwrap();
    assert_eq!(d.selected, None, "{:#?}", d.rounds);
}

#[test]
fn synthetic_asymmetry_is_found() {
    let mut m = base_truth();
    m.effects.asymmetry = Some(Asymmetry { fc_p: 22.0, fc_n: 18.0, fv_p: 170.0, fv_n: 240.0 });
    let id = run_guarded(&[synthetic(&m, "asymmetry")]);
    let d = id.diagnosis.as_ref().unwrap();
    assert_eq!(d.selected.as_deref(), Some("asymmetry"), "{:#?}", d.rounds);
    let a = id.augmented().unwrap();
    // The offset is held at its base value: in motion only Fc_p + offset and
    // Fc_n - offset are seen.
    let off = param(a, "offset");
    for (name, got, want) in [
        ("Fc_p + offset", param(a, "Fc_p") + off, 22.0 - 3.1648),
        ("Fc_n - offset", param(a, "Fc_n") - off, 18.0 + 3.1648),
        ("Fv_p", param(a, "Fv_p"), 170.0),
        ("Fv_n", param(a, "Fv_n"), 240.0),
    ] {
        assert!((got / want - 1.0).abs() < 0.1, "{name}: {got} against {want}");
    }
    assert!(a.relative_error_percent() < id.base.relative_error_percent());
}

/// A Stribeck drop the processing resolves (vs = 0.03 m/s, three times the velocity
/// the EMPS motion reaches within the reversal guard's 12.5 ms): selected, the error
/// falls, Fs and vs within 15 %. Measured: Fs 31.5 (-10 %), vs 0.0337 (+12 %), delta
/// 1.28 (+28 %, not asserted), Fc +5 %: the equation error near rest is not free of
/// the filters' bias, which output error would remove.
#[test]
fn synthetic_stribeck_is_found() {
    let mut m = base_truth();
    m.effects.stribeck = Some(DrivenStribeck { fs: 35.0, vs: 0.03, delta: 1.0 });
    let id = run_guarded(&[synthetic(&m, "stribeck")]);
    let d = id.diagnosis.as_ref().unwrap();
    assert_eq!(d.selected.as_deref(), Some("stribeck"), "{:#?}", d.rounds);
    let a = id.augmented().unwrap();
    for (name, want) in [("Fs", 35.0), ("vs", 0.03), ("Fc", 20.3935)] {
        let got = param(a, name);
        assert!((got / want - 1.0).abs() < 0.15, "{name}: {got} against {want}; {:?}", a.theta);
    }
    assert!(a.relative_error_percent() < 0.8 * id.base.relative_error_percent());
}

/// Broken driven-mass rig files: each error names the file, the line and the key.
#[test]
fn broken_driven_rig_files_name_line_and_key() {
    let good = std::fs::read_to_string(root().join("fixtures/emps/emps_rig.toml")).unwrap();
    assert!(parse_driven_rig(&good, "emps_rig.toml").is_ok());
    let cases = [
        ("kp = 160.18", "kp = -1", "controller.kp", "must be positive"),
        (
            "design = \"butterworth\"",
            "design = \"buterworth\"",
            "filter.design",
            "unknown design `buterworth`",
        ),
        ("method = \"central\"", "method = \"real\"", "derivative.method", "unknown method `real`"),
        ("decimate = 10", "decimate = 0", "least_squares.decimate", "must be from 1 to 100"),
        ("reference = { column = \"qg\" }", "", "controller", "needs the reference"),
        ("limit = 10.0", "limt = 10.0", "limt", "unknown field"),
    ];
    for (from, to, key, msg) in cases {
        let text = good.replacen(from, to, 1);
        let e = parse_driven_rig(&text, "emps_rig.toml").unwrap_err();
        let s = e.to_string();
        assert!(s.contains("emps_rig.toml") && s.contains(key) && s.contains(msg), "{from} -> {to}: {s}");
        if to.is_empty() {
            continue;
        }
        let line = text.lines().position(|l| l.contains(to)).unwrap() + 1;
        assert!(s.contains(&format!("line {line}")), "{from} -> {to}: {s}");
    }
}
