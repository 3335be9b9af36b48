//! The command line as a user runs it: outputs, exit codes, and refusals.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_frictionid"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("frictionid-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn rows(csv: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(csv)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn simulate_preset_writes_csv_and_figure() {
    let d = scratch("preset");
    let out = d.join("run.csv");
    let o = bin()
        .args(["simulate", "--preset", "paper", "--duration", "200", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = rows(&out);
    assert_eq!(r[0], ["t", "x", "phi", "v", "w", "F", "mode"]);
    assert_eq!(r.len(), 1 + 2001, "200 s at the preset's 10 Hz, both ends included");
    assert_eq!(r[2001][0].parse::<f64>().unwrap(), 200.0);
    let png = std::fs::read(d.join("run.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("switchings"), "{stdout}");
}

#[test]
fn simulate_model_file_flags_override_the_file() {
    let d = scratch("flags");
    let out = d.join("si.csv");
    let model = root().join("fixtures/models/si_neg.toml");
    let o = bin()
        .arg("simulate")
        .arg(&model)
        .args(["--duration", "2", "--rate", "500", "--no-plot", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = rows(&out);
    assert_eq!(r.len(), 1 + 1001);
    let modes: Vec<i32> = r[1..].iter().map(|row| row[6].parse().unwrap()).collect();
    assert!(modes.iter().all(|m| [0, 1].contains(m)), "belt at -0.13 m/s slips forwards only");
    assert!(modes.contains(&0) && modes.contains(&1));
    assert!(!d.join("si.png").exists());
}

#[test]
fn driven_mass_runs_from_its_sine_or_a_drive_file() {
    let d = scratch("driven");
    let model = root().join("fixtures/models/driven_sine.toml");
    let out = d.join("dm.csv");
    let o = bin().arg("simulate").arg(&model).args(["--no-plot", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = rows(&out);
    assert_eq!(r[0], ["t", "q", "qd", "u", "F", "mode"]);
    let modes: Vec<i32> = r[1..].iter().map(|row| row[5].parse().unwrap()).collect();
    assert!(modes.contains(&0) && modes.contains(&1) && modes.contains(&-1));
    // The same drive from a file gives the same motion (to the interpolation's error).
    let drive = d.join("u.csv");
    let mut text = String::from("t,u\n");
    for k in 0..=10_000 {
        let t = k as f64 * 1e-3;
        text.push_str(&format!("{t},{}\n", 60.0 * (std::f64::consts::PI * t).sin()));
    }
    std::fs::write(&drive, text).unwrap();
    let out2 = d.join("dm2.csv");
    let o = bin()
        .arg("simulate")
        .arg(&model)
        .arg("--drive")
        .arg(&drive)
        .args(["--no-plot", "--out"])
        .arg(&out2)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (rows(&out), rows(&out2));
    let q = |r: &Vec<Vec<String>>, i: usize| r[i][1].parse::<f64>().unwrap();
    let qmax = (1..a.len()).map(|i| q(&a, i).abs()).fold(0.0, f64::max);
    let worst = (1..a.len()).map(|i| (q(&a, i) - q(&b, i)).abs()).fold(0.0, f64::max);
    assert!(qmax > 1e-3 && worst < 1e-3 * qmax, "worst {worst}, max {qmax}");
}

#[test]
fn a_broken_model_file_fails_with_its_line_and_writes_nothing() {
    let d = scratch("broken");
    let out = d.join("run.csv");
    let o = bin()
        .arg("simulate")
        .arg(root().join("tests/bad_models/negative_mass.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("negative_mass.toml: line 4: `rig.m`: must be positive"), "{err}");
    assert!(std::fs::read_dir(&d).unwrap().next().is_none(), "a file was left behind");
}

#[test]
fn an_output_never_overwrites_the_input() {
    let d = scratch("overwrite");
    let model = d.join("m.toml");
    std::fs::copy(root().join("fixtures/models/si_pos.toml"), &model).unwrap();
    let before = std::fs::read(&model).unwrap();
    let o = bin().arg("simulate").arg(&model).arg("--out").arg(&model).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("refusing to overwrite the input"));
    assert_eq!(std::fs::read(&model).unwrap(), before);
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        vec!["simulate"],
        vec!["simulate", "--preset", "nope"],
        vec!["simulate", "--preset", "paper", "--rate", "-5"],
        vec!["simulate", "--preset", "paper", "--rtol", "0.5"],
    ] {
        let o = bin().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

/// `--json` prints the result as JSON on stdout (simulate: its statistics; identify: its
/// summary.json), the warnings go to stderr, and `-q` prints nothing at all.
#[test]
fn json_quiet_and_warnings_go_where_a_script_expects() {
    let d = scratch("json");
    let o = bin()
        .args(["simulate", "--preset", "paper", "--duration", "50", "--no-plot", "--json", "--out"])
        .arg(d.join("run.csv"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).expect("simulate --json is JSON");
    assert_eq!(s["samples"].as_u64(), Some(501), "{s}");
    assert!(s["stats"]["switchings"].as_u64().unwrap() > 0, "{s}");
    let models = root().join("fixtures/models");
    let identify = |out: &str, flags: &[&str]| {
        bin()
            .arg("identify")
            .arg(models.join("si_pos_noisy.csv"))
            .arg("--rig")
            .arg(models.join("si_rig.toml"))
            .args(["--no-diagnose", "--out"])
            .arg(d.join(out))
            .args(flags)
            .output()
            .unwrap()
    };
    // One belt direction: T+ is not identified, a warning.
    let o = identify("a", &["--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).expect("identify --json is JSON");
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("a/summary.json")).unwrap()).unwrap();
    assert_eq!(s, written, "stdout is the summary.json written");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("warning: T+ is not identified"), "{stderr}");
    let o = identify("b", &["-q"]);
    assert!(o.status.success());
    assert!(o.stdout.is_empty() && o.stderr.is_empty(), "{:?} {:?}", o.stdout, o.stderr);
    assert!(d.join("b/model.toml").is_file());
}

/// `-o` is `--out`; `-v` prints each stage with its time; `--help` shows examples; `-q`
/// and `-v` together are a usage error.
#[test]
fn short_flags_verbose_stages_and_help_examples() {
    let d = scratch("verbose");
    let models = root().join("fixtures/models");
    let o = bin()
        .arg("identify")
        .arg(models.join("si_pos_noisy.csv"))
        .arg("--rig")
        .arg(models.join("si_rig.toml"))
        .args(["--no-diagnose", "-v", "-o"])
        .arg(d.join("r"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    let timed: Vec<&str> = stderr.lines().filter(|l| l.starts_with('[') && l.contains(" s] ")).collect();
    assert!(timed.iter().any(|l| l.ends_with("fitting the branches (equation error)")), "{stderr}");
    assert!(timed.len() >= 4, "{stderr}");
    assert!(d.join("r/model.toml").is_file());
    for cmd in ["identify", "simulate", "validate"] {
        let o = bin().args([cmd, "--help"]).output().unwrap();
        let help = String::from_utf8_lossy(&o.stdout);
        assert!(help.contains(&format!("frictionid {cmd} ")) && help.contains("Example"), "{help}");
    }
    let o = bin().args(["simulate", "--preset", "paper", "-q", "-v"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn sweep_maps_a_model_and_refuses_what_it_cannot_map() {
    let d = scratch("sweep");
    let out = d.join("map");
    let model = root().join("fixtures/models/si_damped.toml");
    let o =
        bin().arg("sweep").arg(&model).args(["--vary", "v_b=0.4:0.8:5", "-o"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("steady sliding turns stable above v_b = 0.5634"), "{stdout}");
    let r = rows(&out.join("sweep.csv"));
    assert_eq!(r.len(), 1 + 2 * 5, "5 points up and down");
    assert_eq!(&r[0][..3], ["v_b", "direction", "regime"]);
    assert!(
        r[1..].iter().any(|row| row[2] == "stick_slip")
            && r[1..].iter().any(|row| row[2] == "steady_sliding")
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["boundaries"].as_array().unwrap().len(), 1);
    assert_eq!(&std::fs::read(out.join("bifurcation.png")).unwrap()[1..4], b"PNG");
    // Two constants make a regime map.
    let o = bin()
        .arg("sweep")
        .arg(&model)
        .args(["--vary", "v_b=0.4:0.8:3", "--vary", "c2=5:15:2", "--duration", "10", "-o"])
        .arg(d.join("map2"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(d.join("map2/map.png").exists());
    // Refusals: a constant the model lacks, an ambiguous or malformed grid, a driven mass.
    let refused = |args: &[&str], model: &Path, code: i32, says: &str| {
        let o = bin().arg("sweep").arg(model).args(args).arg("-o").arg(d.join("no")).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!d.join("no").exists(), "nothing written");
    };
    refused(&["--vary", "k9=1:2:3"], &model, 1, "no constant `k9`");
    refused(&["--vary", "g=1:2:3"], &model, 1, "no constant `g`");
    refused(&["--vary", "v_b=0.1:0.2"], &model, 2, "NAME=LO:HI:N");
    refused(&["--vary", "v_b=0.1:0.2:3", "--vary", "v_b=0.1:0.2:3"], &model, 1, "varied twice");
    let effect = root().join("fixtures/models/effect_dwell_time.toml");
    let ok = bin()
        .arg("sweep")
        .arg(&effect)
        .args(["--vary", "dwell_time.tau=0.02:0.08:2", "--duration", "5", "-o"])
        .arg(d.join("tau"))
        .output()
        .unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    refused(&["--vary", "v_b=0.1:0.2:3"], &root().join("fixtures/models/driven_sine.toml"), 2, "driven-mass");
}

#[test]
fn completions_name_every_command() {
    for shell in ["bash", "zsh", "fish"] {
        let o = bin().args(["completions", shell]).output().unwrap();
        assert!(o.status.success(), "{shell}: {}", String::from_utf8_lossy(&o.stderr));
        let script = String::from_utf8_lossy(&o.stdout);
        for word in ["frictionid", "identify", "simulate", "validate", "sweep", "vary"] {
            assert!(script.contains(word), "{shell}: no `{word}` in the script");
        }
    }
    let o = bin().args(["completions", "tcsh"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}
