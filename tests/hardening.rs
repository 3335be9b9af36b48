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

/// A report folder, then a second run into it killed at moments spread over its whole
/// length, the final writes included: after each kill the folder is the first report
/// byte for byte, or (a kill just after the swap) a whole second report, and nothing
/// is left beside it.
#[test]
fn a_killed_run_leaves_the_previous_report_intact() {
    let d = scratch("killed");
    let out = d.join("report");
    let o = identify_cmd("si_pos_noisy.csv", &out).arg("--no-diagnose").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = snapshot(&out);
    assert!(before.contains_key("model.toml") && before.contains_key("summary.json"));
    // The second run's length, and the files a whole second report has.
    let whole = d.join("whole");
    let t = std::time::Instant::now();
    let o = identify_cmd("effect_fade_noisy.csv", &whole).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let length = t.elapsed();
    let second: Vec<String> = snapshot(&whole).into_keys().collect();
    std::fs::remove_dir_all(&whole).unwrap();
    let (mut intact, mut replaced) = (0, 0);
    // (The length was measured once, beside other tests: the early kills fall inside the
    // run however much faster the later runs go.)
    for share in [0.05, 0.1, 0.2, 0.4, 0.7, 0.9, 0.95, 0.98, 0.99, 1.0, 1.02] {
        let mut child = identify_cmd("effect_fade_noisy.csv", &out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(length.mul_f64(share));
        child.kill().unwrap();
        child.wait().unwrap();
        let after = snapshot(&out);
        if after == before {
            intact += 1;
        } else {
            assert_eq!(
                after.keys().cloned().collect::<Vec<_>>(),
                second,
                "a part-replaced report after a kill at {share} of the run"
            );
            replaced += 1;
            // The next kills are judged against the second report.
            std::fs::remove_dir_all(&out).unwrap();
            let o = identify_cmd("si_pos_noisy.csv", &out).arg("--no-diagnose").output().unwrap();
            assert!(o.status.success());
            assert!(snapshot(&out) == before, "the first report is not reproducible");
        }
        // Beside the report at most the killed run's staging folder.
        let staging = format!(".report.{}.tmp", child.id());
        for name in names(&d) {
            assert!(
                name == "report" || name == staging,
                "{name} beside the report after a kill at {share} of the run"
            );
        }
    }
    // The next run into the folder removes what the killed ones left.
    let o = identify_cmd("si_pos_noisy.csv", &out)
        .args(["--no-diagnose", "--method", "equation-error"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let beside: Vec<String> = names(&d);
    assert_eq!(beside, vec!["report".to_string()], "left beside the report");
    assert!(intact >= 3, "only {intact} kills fell inside the run ({replaced} after it)");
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

/// The names of the entries of folder `d`.
fn names(d: &Path) -> Vec<String> {
    std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect()
}

fn stderr_of(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The error of an identify of `rec` on the SI rig that must fail with exit 1.
fn refused(rec: &Path, out: &Path) -> String {
    let o = bin()
        .arg("identify")
        .arg(rec)
        .arg("--rig")
        .arg(fixture("si_rig.toml"))
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr_of(&o));
    stderr_of(&o)
}

fn fixture(name: &str) -> PathBuf {
    root().join("fixtures/models").join(name)
}

/// The fixture `name` with `from` replaced by `to`, written as `dir/as_name`.
fn fixture_with(name: &str, from: &str, to: &str, dir: &Path, as_name: &str) -> PathBuf {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    assert!(text.contains(from), "{name} has no `{from}`");
    let path = dir.join(as_name);
    std::fs::write(&path, text.replace(from, to)).unwrap();
    path
}

/// `simulate --out` or `--plot` naming a FIFO or a symbolic link: refused up front with
/// exit 2, the node left as it was (a rename over it would replace it with a file).
#[test]
fn an_output_that_is_not_a_regular_file_is_refused() {
    let d = scratch("nodes");
    let fifo = d.join("fifo");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let target = d.join("target.csv");
    std::fs::write(&target, "kept").unwrap();
    let link = d.join("link.csv");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    for (flag, path) in [("--out", &fifo), ("--plot", &fifo), ("--out", &link)] {
        let o = bin()
            .args(["simulate", "--preset", "paper", "--duration", "1", flag])
            .arg(path)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{flag} {}: {}", path.display(), stderr_of(&o));
        assert!(stderr_of(&o).contains("refusing to write"), "{}", stderr_of(&o));
    }
    let meta = std::fs::symlink_metadata(&fifo).unwrap();
    assert!(std::os::unix::fs::FileTypeExt::is_fifo(&meta.file_type()), "the FIFO was replaced");
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(), "the link was replaced");
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "kept");
}

/// A run into an earlier report replaces it whole: a figure the new run does not write
/// is gone, and no staging folder is left beside it; a staging folder a killed run left
/// (a process id no longer alive) is removed by the next run.
#[test]
fn a_report_replaces_the_previous_one_whole() {
    let d = scratch("whole");
    let out = d.join("report");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("model.toml"), "old").unwrap();
    std::fs::write(out.join("old_time.png"), "old").unwrap();
    let stale = d.join(".report.4194303.tmp");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("model.toml"), "half").unwrap();
    let o = identify_cmd("si_pos_noisy.csv", &out)
        .args(["--no-diagnose", "--method", "equation-error"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr_of(&o));
    let after = snapshot(&out);
    assert!(!after.contains_key("old_time.png"), "a file of the previous report is left: {:?}", after.keys());
    assert!(after["model.toml"] != b"old", "model.toml was not replaced");
    let beside: Vec<String> = names(&d);
    assert_eq!(beside, vec!["report".to_string()], "left beside the report");
}

/// A run that fails (a broken recording) leaves the previous report byte for byte and
/// nothing beside it; an unwritable `--out` fails before any work.
#[test]
fn a_failed_run_leaves_the_previous_report_and_no_stray_file() {
    let d = scratch("failed");
    let out = d.join("report");
    let o = identify_cmd("si_pos_noisy.csv", &out)
        .args(["--no-diagnose", "--method", "equation-error"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr_of(&o));
    let before = snapshot(&out);
    let broken = d.join("si_pos_noisy.csv");
    std::fs::write(&broken, "t,x,phi\n0,0,0\n0.001,zz,0\n").unwrap();
    let o = bin()
        .arg("identify")
        .arg(&broken)
        .arg("--rig")
        .arg(fixture("si_rig.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr_of(&o));
    assert!(snapshot(&out) == before, "the previous report changed");
    let beside: Vec<String> = names(&d);
    assert_eq!(beside.len(), 2, "left beside the report: {beside:?}");
    // A folder that cannot be written: refused at once, not after the fit.
    let locked = d.join("locked");
    std::fs::create_dir_all(&locked).unwrap();
    let mut perm = std::fs::metadata(&locked).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o500);
    std::fs::set_permissions(&locked, perm).unwrap();
    let t = std::time::Instant::now();
    let o = identify_cmd("si_pos_noisy.csv", &locked.join("report")).output().unwrap();
    // (As root the folder is writable after all, and the run succeeds.)
    if !o.status.success() {
        assert_eq!(o.status.code(), Some(1), "{}", stderr_of(&o));
        assert!(
            t.elapsed() < Duration::from_secs(2),
            "the unwritable --out was found after {:?}",
            t.elapsed()
        );
    }
}

/// An `--out` that holds something a report does not write (the current folder with the
/// recordings in it) is refused: a report replaces its folder whole.
#[test]
fn an_out_folder_holding_other_files_is_refused() {
    let d = scratch("holding");
    let rec = d.join("a.csv");
    std::fs::copy(fixture("si_pos_noisy.csv"), &rec).unwrap();
    std::fs::write(d.join("a_time.png"), "a figure of the user's").unwrap();
    let rig = d.join("rig.toml");
    std::fs::write(
        &rig,
        std::fs::read_to_string(fixture("si_rig.toml")).unwrap() + "\n[recordings.\"a.csv\"]\nv_b = 0.13\n",
    )
    .unwrap();
    let before = snapshot(&d);
    let o = bin()
        .arg("identify")
        .arg(&rec)
        .arg("--rig")
        .arg(&rig)
        .arg("--out")
        .arg(".")
        .current_dir(&d)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr_of(&o));
    assert!(snapshot(&d) == before, "a file of the folder changed");
}

/// The same recording twice (the same path, a `./` alias, a symbolic link) or two
/// recordings whose figures would share a name: refused with exit 2.
#[test]
fn a_recording_given_twice_is_refused() {
    let d = scratch("twice");
    let rec = d.join("si_pos_noisy.csv");
    std::fs::copy(fixture("si_pos_noisy.csv"), &rec).unwrap();
    std::os::unix::fs::symlink(&rec, d.join("link.csv")).unwrap();
    std::fs::copy(fixture("si_pos_noisy.csv"), d.join("si_pos_noisy.tsv")).unwrap();
    for second in ["si_pos_noisy.csv", "./si_pos_noisy.csv", "link.csv", "si_pos_noisy.tsv"] {
        let o = bin()
            .args(["identify", "si_pos_noisy.csv", second, "--rig"])
            .arg(fixture("si_rig.toml"))
            .args(["--out", "report"])
            .current_dir(&d)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{second}: {}", stderr_of(&o));
        assert!(
            stderr_of(&o).contains("same file") || stderr_of(&o).contains("share the name"),
            "{}",
            stderr_of(&o)
        );
    }
}

/// A rig whose fastest mode the sampling cannot resolve (k1 = 1e12, m = 1e-12) is
/// refused at once, with the frequencies, naming the rig file.
#[test]
fn a_rig_faster_than_its_sampling_is_refused_up_front() {
    let d = scratch("stiff");
    for (from, to) in [("k1 = 300.0", "k1 = 1e12"), ("m = 0.6", "m = 1e-12")] {
        let rig = fixture_with("si_rig.toml", from, to, &d, "rig.toml");
        let t = std::time::Instant::now();
        let o = bin()
            .arg("identify")
            .arg(fixture("si_pos_noisy.csv"))
            .arg("--rig")
            .arg(&rig)
            .arg("--out")
            .arg(d.join("report"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{to}: {}", stderr_of(&o));
        let e = stderr_of(&o);
        assert!(e.contains("rig.toml") && e.contains("fastest mode"), "{e}");
        assert!(t.elapsed() < Duration::from_secs(5), "{to}: refused after {:?}", t.elapsed());
        assert!(!d.join("report").exists());
    }
}

/// `simulate` asking for more memory than the address-space limit leaves: refused up
/// front with the sizes, not aborted by a failed allocation.
#[test]
fn a_simulation_beyond_the_address_space_limit_is_refused() {
    use std::os::unix::process::CommandExt;
    let mut c = bin();
    c.args(["simulate", "--preset", "paper", "--duration", "2e4", "--rate", "1000", "--no-plot", "--out"])
        .arg(scratch("limit").join("run.csv"));
    // SAFETY: setrlimit only, between fork and exec.
    unsafe {
        c.pre_exec(|| {
            let lim = libc::rlimit { rlim_cur: 1 << 30, rlim_max: 1 << 30 };
            libc::setrlimit(libc::RLIMIT_AS, &lim);
            Ok(())
        });
    }
    let o = c.output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr_of(&o));
    assert!(stderr_of(&o).contains("GB"), "{}", stderr_of(&o));
}

/// A rig file that is a FIFO is read once (a second open would wait for a writer that
/// has gone): identify finishes.
#[test]
fn a_rig_file_that_is_a_fifo_is_read_once() {
    let d = scratch("fifo_rig");
    let fifo = d.join("rig.toml");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let text = std::fs::read(fixture("si_rig.toml")).unwrap();
    let writer_path = fifo.clone();
    let writer = std::thread::spawn(move || std::fs::write(writer_path, text).unwrap());
    let mut child = bin()
        .arg("identify")
        .arg(fixture("si_pos_noisy.csv"))
        .arg("--rig")
        .arg(&fifo)
        .args(["--method", "equation-error", "--no-diagnose", "--out"])
        .arg(d.join("report"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            // Unblock the writer if the rig was never opened.
            let _ = std::fs::File::open(&fifo);
            panic!("identify with a FIFO rig file did not finish in 60 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let status = child.wait().unwrap();
    writer.join().unwrap();
    assert!(status.success(), "identify with a FIFO rig failed");
    assert!(d.join("report/model.toml").exists());
}

/// A 10 MB field is named in an error by its start and its length, not quoted whole.
#[test]
fn an_error_quotes_a_huge_field_in_short() {
    let d = scratch("huge");
    let rec = d.join("si_pos_noisy.csv");
    let mut text = std::fs::read_to_string(fixture("si_pos_noisy.csv")).unwrap();
    text.push_str(&format!("10.001,{},0\n", "9".repeat(10_000_000) + "x"));
    std::fs::write(&rec, text).unwrap();
    let e = refused(&rec, &d.join("report"));
    assert!(
        e.len() < 2000 && e.contains("10000001 bytes") && e.contains("line 10003"),
        "{}",
        &e[..e.len().min(300)]
    );
}

/// A rig with a damper of 1e300 N s/m: every validation run fails, so no model is
/// written and the error says why (never a summary with a fit of 100 %).
#[test]
fn a_model_that_cannot_run_is_not_reported_as_a_perfect_fit() {
    let d = scratch("damper");
    let rig = fixture_with("si_rig.toml", "c1 = 0.0", "c1 = 1e300", &d, "rig.toml");
    let o = bin()
        .arg("identify")
        .arg(fixture("si_pos_noisy.csv"))
        .arg("--rig")
        .arg(&rig)
        .args(["--no-diagnose", "--out"])
        .arg(d.join("report"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr_of(&o));
    assert!(stderr_of(&o).contains("validation run(s) failed"), "{}", stderr_of(&o));
    assert!(!d.join("report").exists());
}

/// One outlier sample in 10 001 rows hides every stick phase: the error names its time
/// and sample.
#[test]
fn an_outlier_that_hides_the_stick_phases_is_named() {
    let d = scratch("outlier");
    let text = std::fs::read_to_string(fixture("si_pos_noisy.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut fields: Vec<String> = lines[5001].split(',').map(str::to_string).collect();
    fields[1] = "1.0".into();
    lines[5001] = fields.join(",");
    let rec = d.join("si_pos_noisy.csv");
    std::fs::write(&rec, lines.join("\n") + "\n").unwrap();
    let e = refused(&rec, &d.join("r"));
    assert!(e.contains("t = 5 s (sample 5001)") && e.contains("outlier"), "{e}");
}

/// A run whose simulations spend the work budget stops with an error naming the
/// recording, the stage and the budget, and writes no report.
#[test]
fn a_run_past_its_work_budget_stops_with_an_error() {
    let d = scratch("budget");
    let out = d.join("report");
    let o = identify_cmd("effect_fade_noisy.csv", &out).args(["--budget", "20"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr_of(&o));
    let e = stderr_of(&o);
    assert!(e.contains("effect_fade_noisy.csv") && e.contains("budget of") && e.contains("--budget"), "{e}");
    assert!(e.contains("identify stopped in the"), "{e}");
    assert!(!out.exists() && names(&d).is_empty(), "{:?}", names(&d));
    let o = identify_cmd("effect_fade_noisy.csv", &out).arg("--budget=-1").output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr_of(&o));
    assert!(stderr_of(&o).contains("expected a positive number"), "{}", stderr_of(&o));
}

/// A simulation that stops (here a spring of 1e300 N/m: the step size collapses) names
/// the model file, the time and the state, exits 1 and writes nothing.
#[test]
fn a_simulation_that_stops_names_the_model_file() {
    let d = scratch("stops");
    let model = fixture_with("si_pos.toml", "k1 = 300.0", "k1 = 1e300", &d, "stiff.toml");
    let o = bin()
        .arg("simulate")
        .arg(&model)
        .arg("--out")
        .arg(d.join("run.csv"))
        .arg("--no-plot")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr_of(&o));
    let e = stderr_of(&o);
    assert!(e.contains("stiff.toml: simulation stopped at t = ") && e.contains("(state: "), "{e}");
    assert_eq!(names(&d), vec!["stiff.toml".to_string()]);
}
