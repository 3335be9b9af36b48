//! Recordings in MATLAB's .mat format, on files SciPy writes
//! (`scripts/scipy_mat_fixtures.py` → `tests/mat/`): the same numbers as the CSV they
//! came from, the same identification, and a clear refusal of what is not read.

use frictionid::io::read_table;
use std::path::{Path, PathBuf};
use std::process::Command;

fn mat(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/mat").join(name)
}

#[test]
fn every_layout_scipy_writes_reads_as_its_csv() {
    for (file, csv) in [
        ("si_pos.mat", "si_pos.csv"),
        ("si_pos_compressed.mat", "si_pos.csv"),
        ("si_pos_rows.mat", "si_pos.csv"),
        ("si_pos_single.mat", "si_pos_single.csv"),
    ] {
        let m = read_table(&mat(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let c = read_table(&mat(csv)).unwrap();
        for name in ["t", "x", "phi"] {
            let (a, b) = (m.column(name).unwrap(), c.column(name).unwrap());
            assert_eq!(a.len(), 3000, "{file} {name}");
            assert!(a == b, "{file}: column {name} differs from {csv}");
        }
        // The text and the scalar of the row layout are not columns.
        assert_eq!(m.header.len(), 3, "{file}: {:?}", m.header);
    }
}

#[test]
fn what_is_not_read_is_refused_with_its_reason() {
    for (file, says) in [
        ("v73.mat", "v7.3 file (HDF5)"),
        ("struct.mat", "no numeric vector"),
        ("truncated.mat", "not a readable MATLAB level-5 file"),
    ] {
        let e = read_table(&mat(file)).expect_err(file).to_string();
        assert!(e.contains(says) && e.contains(file), "{file}: {e}");
    }
}

/// identify reads the .mat recording as it reads the CSV: the same model to the digit.
#[test]
fn a_mat_recording_identifies_as_its_csv() {
    let dir = std::env::temp_dir().join(format!("frictionid-mat-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let rig =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models/si_rig.toml"))
            .unwrap()
            .replace(
                "[recordings.\"si_pos_noisy.csv\"]",
                "[recordings.\"si_pos.mat\"]\nv_b = 0.13\n\n[recordings.\"si_pos.csv\"]",
            );
    std::fs::write(dir.join("rig.toml"), rig).unwrap();
    let model = |rec: &str, out: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_frictionid"))
            .args(["identify", "--method", "equation-error", "--no-diagnose", "-q", "--rig"])
            .arg(dir.join("rig.toml"))
            .arg(mat(rec))
            .arg("-o")
            .arg(dir.join(out))
            .output()
            .unwrap();
        assert!(o.status.success(), "{rec}: {}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(dir.join(out).join("model.toml")).unwrap();
        // The header names the recording; the rest is the model.
        text.lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>().join("\n")
    };
    let (from_mat, from_csv) = (model("si_pos.mat", "mat"), model("si_pos.csv", "csv"));
    assert!(from_mat.contains("Tinf_n"), "{from_mat}");
    assert_eq!(from_mat, from_csv);
}
