//! A small drawn set of the rig zoo (`examples/zoo`): belt rigs drawn at random from the
//! zoo's ranges (recordings of at most 8 s), identified with the diagnosis and held to
//! the zoo's targets one by one, and recordings of the full zoo that need what a drawn
//! set of short ones does not show (a refit from the base's starts again, a lift-off, a
//! branch seen only at its stick limit, an effect whose signature is weak). The full
//! zoo is the example; this guards its bounds.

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

/// A recording with pivot friction on which the selected effect's first refit ends in
/// the valley the base model's absorbing of it led to (T+ bent to stand in for it, at 8
/// times the truth's cost): ranking the base's starts again with the effect in finds the
/// truth's valley (zoo seed 101 #143: m 2.15 kg, k1 237 N/m, v_b -0.273 m/s, 1.5 kHz, 37 s).
#[test]
fn a_refit_that_the_absorbed_effect_misled_finds_the_truth() {
    let o = effect_found(143, "pivot_friction");
    assert!(o.base_ratio > 100.0, "the base model alone: {:.1} times the truth's cost", o.base_ratio);
    assert!(!o.misfit, "the model with the effect explains the recording");
}

/// Two controls of the full zoo (seed 101) on a belt at v_b > 0, whose base fit went
/// astray before: #102 (m 1.47 kg, k1 2164 N/m, v_b +0.196 m/s, 337 Hz, 51 s), its block
/// off the belt for much of each slip, whose equation-error start needs the law's clamp at
/// lift-off; and #152 (m 0.18 kg, k1 1585 N/m, v_b +0.091 m/s, 3.8 kHz, 28 s), where T+,
/// which no cycle slips on, bounds the re-sticks, and its level, fitted from just above
/// the force the stick phases held, brings the rest to the truth.
#[test]
fn controls_with_a_lift_off_and_a_bounding_branch_refine_to_the_truth() {
    controls_refine_to_the_truth(&[102, 152], "belt");
}

/// Two controls of the full zoo (seed 101) whose stick phases are shorter than a
/// velocity window as quiet as a tenth of the belt speed: #24 (m 0.12 kg, k1 3755 N/m,
/// v_b -0.030 m/s, 3.9 kHz, 11 s), 25 samples stuck, and #74 (m 0.65 kg, k1 2457 N/m,
/// v_b -0.039 m/s, 595 Hz, 28 s), 12. Both levelled T+ off just below their fastest slip,
/// no better than its line, and said the kink to a fraction of a percent; the truth's
/// line goes on far beyond.
#[test]
fn controls_with_short_stick_phases_refine_to_the_truth() {
    controls_refine_to_the_truth(&[24, 74], "short");
}

/// Two controls of the full zoo (seed 101) whose velocity passes slowly through the
/// stick band outside any stick phase: #8 (m 0.20 kg, k1 243 N/m, v_b +0.242 m/s, 3.5
/// kHz, 35 s), a reversal at each re-stick where the unloaded block slips on forward,
/// and #88 (m 3.70 kg, k1 56 N/m, v_b -0.090 m/s, 4.7 kHz, 53 s), a breakaway that
/// leaves the belt at a few mm/s for tens of milliseconds. Read as stick phases, the
/// segments started in them made the true model cost 33 and 17 000 times the noise
/// floor; the fit then moved Ts_p by 62 standard errors on #8 and took dwell_time on
/// #88.
#[test]
fn controls_with_slow_passages_of_the_stick_band_refine_to_the_truth() {
    controls_refine_to_the_truth(&[8, 88], "passages");
}

/// A Stribeck curve at 0.76 times the sweep's size whose signature on T+ shows at z 2.4,
/// below what `validate` flags: a candidate all the same, fitted, and selected by the BIC
/// and held-out tests (zoo seed 101 #73: m 0.21 kg, k1 544 N/m, v_b -0.112 m/s, 1.1
/// kHz, 31 s).
#[test]
fn a_stribeck_curve_whose_signature_is_weak_is_found() {
    effect_found(73, "stribeck");
}

/// Recording `k` of zoo seed 101, which carries `effect`: identified with the diagnosis,
/// that effect selected, the truth's cost and curve reached, and the truth within 2 of
/// the standard errors given for 90 % of them.
fn effect_found(k: usize, effect: &str) -> zoo::Outcome {
    let dir = std::env::temp_dir().join(format!("frictionid-zoo-{effect}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (d, o) = zoo::run_one(101, k, 60.0, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(d.effect, Some(effect));
    assert!(o.error.is_none(), "{:?}", o.error);
    assert_eq!(o.selected.as_deref(), Some(effect));
    assert!(o.cost_ratio <= 1.05, "cost {:.4} times the truth's", o.cost_ratio);
    assert!(o.curve_error <= 0.02, "curve off by {:.2} %", 100.0 * o.curve_error);
    assert!(
        o.with_se > 0 && o.covered as f64 >= 0.9 * o.with_se as f64,
        "{} of {}: {:?}",
        o.covered,
        o.with_se,
        o.missed
    );
    o
}

/// Each control `ks` of zoo seed 101: identified with the diagnosis, nothing selected,
/// the truth's cost and curve reached, the truth within 2 of the standard errors given
/// for 90 % of them, and no misfit.
fn controls_refine_to_the_truth(ks: &[usize], tag: &str) {
    let dir = std::env::temp_dir().join(format!("frictionid-zoo-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for &k in ks {
        let (d, o) = zoo::run_one(101, k, 60.0, &dir);
        let what = format!("zoo seed 101 #{k}");
        assert_eq!(d.effect, None, "{what}: a control");
        assert!(o.error.is_none(), "{what}: {:?}", o.error);
        assert_eq!(o.selected, None, "{what}: a false alarm");
        assert!(o.cost_ratio <= 1.05, "{what}: cost {:.4} times the truth's", o.cost_ratio);
        assert!(o.curve_error <= 0.02, "{what}: curve off by {:.2} %", 100.0 * o.curve_error);
        assert!(
            o.covered as f64 >= 0.9 * o.with_se as f64,
            "{what}: {} of {}: {:?}",
            o.covered,
            o.with_se,
            o.missed
        );
        assert!(!o.misfit, "{what}: the base model explains the recording");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
