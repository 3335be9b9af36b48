//! A small drawn set of the rig zoo (`examples/zoo`): belt rigs drawn at random from the
//! zoo's ranges (recordings of at most 8 s), identified with the diagnosis and held to
//! the zoo's targets one by one. The full zoo is the example; this guards its bounds.

#[path = "../examples/zoo/zoo.rs"]
mod zoo;

/// The drawn set: seed and indices (even indices are controls, odd ones carry an effect).
const SEED: u64 = 7;
const DRAWN: [usize; 4] = [0, 2, 4, 6];

#[test]
fn drawn_controls_meet_the_zoo_targets() {
    let dir = std::env::temp_dir().join(format!("frictionid-zoo-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (mut covered, mut given) = (0, 0);
    for k in DRAWN {
        let (d, o) = zoo::run_one(SEED, k, 8.0, &dir);
        let what = format!(
            "zoo seed {SEED} #{k} (m {:.2}, k1 {:.0}, v_b {:+.3})",
            d.model.rig.m, d.model.rig.k1, d.v_b
        );
        assert!(o.error.is_none(), "{what}: {:?}", o.error);
        assert_eq!(o.selected, None, "{what}: a false alarm");
        assert!(o.cost_ratio <= 1.05, "{what}: cost {:.4} times the truth's", o.cost_ratio);
        assert!(o.curve_error <= 0.02, "{what}: curve off by {:.2} %", 100.0 * o.curve_error);
        covered += o.covered;
        given += o.with_se;
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(given > 0);
    assert!(covered as f64 >= 0.9 * given as f64, "truth within 2 standard errors for {covered} of {given}");
}
