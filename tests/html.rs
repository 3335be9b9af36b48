//! `report.html` in a real headless browser (Chromium, which `.ci/run` installs): the
//! page loads, every inlined figure decodes, and a screenshot of it is taken.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn chromium() -> Command {
    let mut c = Command::new(std::env::var("FRICTIONID_CHROMIUM").unwrap_or_else(|_| "chromium".into()));
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        "--virtual-time-budget=5000",
    ]);
    c
}

/// The page's DOM after load, and a screenshot's size in bytes.
fn open(page: &Path, shot: &Path) -> (String, u64) {
    let url = format!("file://{}", page.display());
    let dom =
        chromium().arg("--dump-dom").arg(&url).output().expect("chromium runs (apt-get install chromium)");
    assert!(dom.status.success(), "{}", String::from_utf8_lossy(&dom.stderr));
    let s = chromium()
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--window-size=1200,2400")
        .arg(&url)
        .output()
        .unwrap();
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    (String::from_utf8_lossy(&dom.stdout).into_owned(), std::fs::metadata(shot).map(|m| m.len()).unwrap_or(0))
}

fn run(args: &[&str], out: &Path) {
    let o = Command::new(env!("CARGO_BIN_EXE_frictionid"))
        .args(args)
        .arg("-q")
        .arg("-o")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn report_pages_load_with_every_figure_in_a_real_browser() {
    let d: PathBuf = std::env::temp_dir().join(format!("frictionid-html-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let f = root().join("fixtures/models");
    let s = |p: &Path| p.display().to_string();
    run(&["sweep", &s(&f.join("si_damped.toml")), "--vary", "v_b=0.4:0.8:4"], &d.join("sweep"));
    run(
        &[
            "identify",
            &s(&f.join("si_pos_noisy.csv")),
            "--rig",
            &s(&f.join("si_rig.toml")),
            "--method",
            "equation-error",
            "--no-diagnose",
        ],
        &d.join("identify"),
    );
    for (name, least) in [("sweep", 1), ("identify", 5)] {
        let page = d.join(name).join("report.html");
        let html = std::fs::read_to_string(&page).unwrap();
        let md = std::fs::read_to_string(d.join(name).join("report.md")).unwrap();
        let figures = md.lines().filter(|l| l.starts_with("![")).count();
        assert!(figures >= least, "{name}: {figures} figures in report.md");
        assert_eq!(html.matches("<img ").count(), figures, "{name}: figures inlined");
        assert!(!html.contains("src=\"") || html.matches("src=\"data:image/png;base64,").count() == figures);
        let (dom, shot) = open(&page, &d.join(format!("{name}.png")));
        assert!(dom.contains("data-broken-images=\"0\""), "{name}: a figure did not decode");
        assert!(dom.contains("<h1>"), "{name}: no heading in the loaded page");
        println!("{name}: {figures} figures decoded, screenshot {shot} bytes");
        assert!(shot > 20_000, "{name}: screenshot of {shot} bytes");
    }
}
