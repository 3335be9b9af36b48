//! `frictionid identify` as a user runs it: a table of broken inputs, each refused with a
//! message naming the file, the line and the field, a non-zero exit and no report; the
//! other CSV dialects read the same; and the report a good run writes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_inputs")
}

fn identify(rec: &str, rig: &str, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_frictionid"))
        .arg("identify")
        .arg(dir().join(rec))
        .arg("--rig")
        .arg(dir().join(rig))
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("frictionid-id-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// (recording, rig file, words the message must hold). Regenerate the files with
/// `python3 tests/bad_inputs/make.py`.
const BROKEN: &[(&str, &str, &str)] = &[
    ("missing_column.csv", "rig.toml", "missing_column.csv: line 1: `phi`: no such column (the header has: t, x)"),
    ("not_a_number.csv", "rig.toml", "not_a_number.csv: line 5: `x`: `abc` is not a number"),
    ("nan_value.csv", "rig.toml", "nan_value.csv: line 8: `x`: `NaN` is not a finite number"),
    ("inf_value.csv", "rig.toml", "inf_value.csv: line 9: `phi`: `inf` is not a finite number"),
    ("time_decreasing.csv", "rig.toml", "time_decreasing.csv: line 13: `t`: time does not increase"),
    ("nonuniform.csv", "rig.toml", "nonuniform.csv: line 22: `t`: sampling is not uniform"),
    ("ragged_row.csv", "rig.toml", "ragged_row.csv: line 6: 4 fields where the header has 3"),
    ("empty.csv", "rig.toml", "empty.csv: no header line"),
    ("header_only.csv", "rig.toml", "header_only.csv: line 1: no data rows after the header"),
    ("only_comments.csv", "rig.toml", "only_comments.csv: no header line"),
    ("duplicate_column.csv", "rig.toml", "duplicate_column.csv: line 1: `x`: the column name appears twice"),
    ("not_utf8.csv", "rig.toml", "not_utf8.csv: not UTF-8 text"),
    ("no_stick.csv", "rig.toml", "no_stick.csv: no stick phase: the block never moves with the belt"),
    ("too_short.csv", "rig.toml", "too_short.csv: only 2 stick phase(s): too short for a stick-slip cycle"),
    ("good.csv", "rig_typo.toml", "rig_typo.toml: line 9: `k_1`: unknown field `k_1`"),
    ("good.csv", "rig_missing_k3.toml", "rig_missing_k3.toml: line 5: missing field `k3`"),
    ("good.csv", "rig_zero_vb.toml", "rig_zero_vb.toml: line 16: `belt.v_b`: must not be zero"),
    ("good.csv", "rig_no_vb.toml", "rig_no_vb.toml: `recordings.\"good.csv\".v_b`: no belt velocity for"),
    ("good.csv", "rig_bad_method.toml", "rig_bad_method.toml: line 19: `derivative.method`: unknown method `spline`"),
    ("good.csv", "rig_cutoff_above_nyquist.toml", "rig_cutoff_above_nyquist.toml: line 19: `filter.cutoff`: 800 Hz is not below the Nyquist frequency 500 Hz"),
    ("good.csv", "rig_wrong_kind.toml", "rig_wrong_kind.toml: line 3: `kind`: rig kind `drum` is not known: expected `belt`, `driven_mass` or `spring_slider`"),
    ("good.csv", "rig_zero_scale.toml", "rig_zero_scale.toml: line 19: `channels.x.scale`: must not be zero"),
    ("absent.csv", "rig.toml", "absent.csv: No such file"),
];

#[test]
fn broken_inputs_are_refused_with_file_line_and_field() {
    assert!(BROKEN.len() >= 15);
    let mut failures = Vec::new();
    for (rec, rig, words) in BROKEN {
        let out = scratch(rec);
        let o = identify(rec, rig, &out, &["--method", "equation-error"]);
        let err = String::from_utf8_lossy(&o.stderr);
        if o.status.code() != Some(1) || !err.contains(words) {
            failures.push(format!("{rec} with {rig}: exit {:?}: {err}", o.status.code()));
        }
        if out.exists() {
            failures.push(format!("{rec} with {rig}: a report folder was left behind"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Semicolons with decimal commas and comment lines, or tabs with a BOM and CRLF: the
/// same numbers, the same fit.
#[test]
fn csv_dialects_read_the_same() {
    let summary = |rec: &str| {
        let out = scratch(&format!("dialect-{rec}"));
        let o = identify(rec, "rig.toml", &out, &["--method", "equation-error"]);
        assert!(o.status.success(), "{rec}: {}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        s["base"]["params"].clone()
    };
    let good = summary("good.csv");
    assert_eq!(summary("semicolon_decimal_comma.csv"), good);
    assert_eq!(summary("tab_bom_crlf.csv"), good);
}

/// A good run writes the whole report, with the fields README.md names for it, and a model
/// file that `simulate` reads unchanged.
#[test]
fn a_report_has_every_part_and_its_model_simulates() {
    let out = scratch("report");
    let o = identify("good.csv", "rig.toml", &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "model.toml",
        "summary.json",
        "report.md",
        "friction.png",
        "residual.png",
        "good_time.png",
        "good_phase.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in ["params", "nrmse_x", "nrmse_v", "friction_rmse"] {
        assert!(!s["base"][key].is_null() && !s["augmented"][key].is_null(), "{key}");
    }
    assert!(s["effects"].is_array() && s["selected_effect"].is_null());
    assert_eq!(s["stage"], "output-error");
    // Only the forward belt was recorded: T+ is said to be unidentified.
    assert!(s["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.as_str().unwrap().starts_with("T+ is not identified")));
    let sim = Command::new(env!("CARGO_BIN_EXE_frictionid"))
        .arg("simulate")
        .arg(out.join("model.toml"))
        .args(["--duration", "2", "--no-plot"])
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    // A report folder that is an input is refused, and the input is left as it was.
    let before = std::fs::read(dir().join("good.csv")).unwrap();
    let o = identify("good.csv", "rig.toml", &dir().join("good.csv"), &["--method", "equation-error"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(dir().join("good.csv")).unwrap(), before);
}

/// identify on the pivot-friction fixture (the SI rig), with `extra` arguments.
fn identify_pivot_fixture(out: &Path, extra: &[&str]) -> Output {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models");
    Command::new(env!("CARGO_BIN_EXE_frictionid"))
        .arg("identify")
        .arg(models.join("effect_pivot_friction_noisy.csv"))
        .arg("--rig")
        .arg(models.join("si_rig.toml"))
        .args(extra)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap()
}

/// Where the diagnosis adds an effect, everything the run shows is the exported model:
/// the terminal's parameters and errors, report.md's table (units, standard errors,
/// 95 % intervals, the base model beside it) and model.toml's standard errors all hold
/// the effect's parameter.
#[test]
fn a_run_that_adds_an_effect_shows_the_model_it_exports() {
    let out = scratch("exported");
    let o = identify_pivot_fixture(&out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("effect the model lacked: pivot_friction"), "{stdout}");
    let fp: f64 = stdout
        .lines()
        .find_map(|l| l.trim().strip_prefix("Fp = "))
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no Fp line: {stdout}"));
    assert!((fp / 0.1 - 1.0).abs() < 0.05, "Fp {fp}");
    assert!(stdout.contains("(the base model: short-horizon NRMSE"), "{stdout}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("| parameter | unit | value | standard error | 95 % interval | base model |"),
        "{md}"
    );
    let row = md.lines().find(|l| l.starts_with("| `Fp` | N | ")).unwrap_or_else(|| panic!("{md}"));
    let (lo, hi) = row.split('|').nth(5).and_then(|c| c.trim().split_once(" to ")).expect("an interval");
    let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
    assert!(lo < fp && fp < hi && hi - lo < 0.01 * fp, "{row}");
    let model = std::fs::read_to_string(out.join("model.toml")).unwrap();
    let stderr_table =
        model.split("[stderr]").nth(1).and_then(|t| t.split("\n[").next()).expect("a [stderr] table");
    assert!(stderr_table.lines().any(|l| l.starts_with("Fp = ")), "{model}");
    // The validation table scores the exported model: its short-horizon NRMSE x is the
    // augmented one of summary.json, an order of magnitude below the base model's.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let (aug, base) =
        (summary["augmented"]["nrmse_x"].as_f64().unwrap(), summary["base"]["nrmse_x"].as_f64().unwrap());
    assert!(aug < 0.1 * base, "augmented {aug}, base {base}");
    let table_row = md
        .lines()
        .skip_while(|l| !l.starts_with("## Validation by simulation"))
        .find(|l| l.starts_with("| effect_pivot_friction_noisy |"))
        .unwrap_or_else(|| panic!("{md}"));
    let nrmse: f64 = table_row.split('|').nth(2).unwrap().trim().parse().unwrap();
    assert!((nrmse - aug).abs() < 1e-4, "{table_row} against {aug}");
    // What the data cannot tell is about the exported model: the base fit's doubts
    // about t1 and t2, which the augmented fit resolves, are not repeated.
    let cannot = md.split("## What the data cannot tell").nth(1).unwrap_or("");
    let cannot = cannot.split("\n## ").next().unwrap_or("");
    assert!(!cannot.contains("t1 and t2 are not separated"), "{cannot}");
    // The exported law as equations, the effect's value with it.
    assert!(md.contains("    T-(u) = ") && md.contains("    T+(u) = "), "{md}");
    let law = md
        .lines()
        .find(|l| l.trim_start().starts_with("with `pivot_friction`: Fp = "))
        .expect("the effect's line");
    let fp_law: f64 = law.rsplit("= ").next().unwrap().trim().parse().unwrap();
    assert!((fp_law - fp).abs() < 1e-5, "{law} against {fp}");
    for name in ["friction.png", "residual.png", "effect_pivot_friction_noisy_effect.png"] {
        assert!(md.contains(&format!("]({name})")) && out.join(name).exists(), "{name}");
    }
    // With the effect added the model explains the recording: no misfit is told.
    assert!(!md.contains("does not explain the recording"), "{md}");
}

/// A model that leaves far more than the noise says so, with the cost it leaves: the
/// base model alone (no diagnosis) on a recording with pivot friction in it, whose true
/// model scores at the noise floor.
#[test]
fn a_model_that_misfits_says_it_does_not_explain_the_recording() {
    let out = scratch("misfit");
    let o = identify_pivot_fixture(&out, &["--no-diagnose", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let cost = s["refinement"]["cost_per_sample"].as_f64().unwrap();
    assert!(cost > 10.0, "the base model alone leaves {cost} per sample");
    let told = s["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|w| w.as_str())
        .find(|w| w.starts_with("the exported model does not explain the recording"))
        .unwrap_or_else(|| panic!("no misfit warning: {}", s["warnings"]));
    assert!(
        told.contains(&format!("{cost:.1} times")) && told.contains("the diagnosis did not run"),
        "{told}"
    );
}
