//! What a lab can throw at the command line: a run killed mid-way leaves the
//! previous report as it was and no half file; an output never overwrites an input.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("frictionid-hard-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_frictionid"))
}

fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect()
}

fn identify_cmd(rec: &str, out: &Path) -> Command {
    let mut c = bin();
    c.arg("identify")
        .arg(root().join("fixtures/models").join(rec))
        .arg("--rig")
        .arg(root().join("fixtures/models/si_rig.toml"))
        .arg("--out")
        .arg(out);
    c
}

/// A report folder, then a second (long) run into it killed at several moments: every
/// file of the first report is still there, byte for byte, and nothing else is.
#[test]
fn a_killed_run_leaves_the_previous_report_intact() {
    let d = scratch("killed");
    let out = d.join("report");
    let o = identify_cmd("si_pos_noisy.csv", &out).arg("--no-diagnose").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = snapshot(&out);
    assert!(before.contains_key("model.toml") && before.contains_key("summary.json"));
    for ms in [300, 1200, 2500] {
        let mut child = identify_cmd("effect_fade_noisy.csv", &out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(ms));
        let finished = child.try_wait().unwrap().is_some();
        child.kill().unwrap();
        child.wait().unwrap();
        assert!(!finished, "the run finished within {ms} ms: the test needs a longer one");
        let after = snapshot(&out);
        assert_eq!(
            after.keys().collect::<Vec<_>>(),
            before.keys().collect::<Vec<_>>(),
            "files after a kill at {ms} ms"
        );
        assert!(after == before, "a file of the previous report changed after a kill at {ms} ms");
    }
}

/// `--out` naming an input (the recording, the rig file, the model file): refused with
/// exit 2, the input unchanged, for identify and validate.
#[test]
fn an_output_never_overwrites_an_input() {
    let d = scratch("inputs");
    let rec = d.join("si_pos_noisy.csv");
    std::fs::copy(root().join("fixtures/models/si_pos_noisy.csv"), &rec).unwrap();
    let rig = d.join("si_rig.toml");
    std::fs::copy(root().join("fixtures/models/si_rig.toml"), &rig).unwrap();
    let model = d.join("model.toml");
    std::fs::copy(root().join("fixtures/models/si_pos.toml"), &model).unwrap();
    let before = snapshot(&d);
    for out in [&rec, &rig] {
        let o =
            bin().arg("identify").arg(&rec).arg("--rig").arg(&rig).arg("--out").arg(out).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).contains("refusing to overwrite the input"));
    }
    // A report folder whose summary.json would be the model file itself.
    let sneaky = d.join("sneaky");
    std::fs::create_dir_all(&sneaky).unwrap();
    std::os::unix::fs::symlink(&model, sneaky.join("summary.json")).unwrap();
    let o = bin()
        .arg("validate")
        .arg(&model)
        .arg(&rec)
        .arg("--rig")
        .arg(&rig)
        .arg("--out")
        .arg(&sneaky)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(snapshot(&d) == before, "an input changed");
}
