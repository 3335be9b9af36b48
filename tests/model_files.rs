//! Broken model files, each refused with a message that names the line and the key.

use frictionid::io::model_file::read_model;
use std::path::Path;

/// (file in tests/bad_models, line named, words the message must contain)
const CASES: &[(&str, Option<usize>, &str)] = &[
    ("negative_mass.toml", Some(4), "`rig.m`: must be positive, got -0.6"),
    ("zero_k1.toml", Some(7), "`rig.k1`: must be positive: the block's spring"),
    ("zero_vmax_p.toml", Some(17), "`friction.t_plus.vmax_p`: must be positive"),
    ("negative_t1.toml", Some(23), "`friction.t_minus.t1`: must be positive"),
    ("zero_t2.toml", Some(24), "`friction.t_minus.t2`: must be positive"),
    ("typo_k_1.toml", Some(7), "unknown field `k_1`, expected one of"),
    ("unknown_kind.toml", Some(1), "unknown rig kind `drum`"),
    ("missing_kind.toml", None, "`kind`: missing"),
    ("missing_k3.toml", Some(3), "missing field `k3`"),
    ("string_for_number.toml", Some(5), "invalid type: string \"heavy\", expected f64"),
    ("nan_a1.toml", Some(21), "`friction.t_minus.A1`: must be a finite number, got NaN"),
    ("broken_number.toml", Some(15), "(the line reads `Ts_p = 3.63.1`)"),
    ("typo_table.toml", Some(14), "unknown field `t_plsu`"),
    ("dwell_zero_tau.toml", Some(28), "`effects.dwell_time.tau`: must be positive, got 0"),
    ("fade_d_too_big.toml", Some(27), "`effects.fade.d`: must be in [0, 1), got 1.5"),
    ("unknown_effect.toml", Some(26), "unknown field `squeal`"),
    ("stderr_unknown_param.toml", Some(28), "`stderr.k9`: not a parameter of this model"),
    ("negative_rate.toml", Some(28), "`simulation.rate`: must be positive, got -1000"),
    ("unclosed_table.toml", Some(3), "invalid table header"),
];

#[test]
fn broken_model_files_are_refused_with_line_and_key() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_models");
    let mut failures = Vec::new();
    for (file, line, words) in CASES {
        let path = dir.join(file);
        let err = match read_model(&path) {
            Ok(_) => {
                failures.push(format!("{file}: accepted"));
                continue;
            }
            Err(frictionid::Error::Input(e)) => e,
            Err(e) => panic!("{file}: not an input error: {e}"),
        };
        let text = err.to_string();
        if err.line != *line || !text.contains(words) || !text.contains(file) {
            failures.push(format!("{file}: got line {:?}: {text}", err.line));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(CASES.len() >= 10);
}
