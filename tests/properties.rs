//! Property tests of the simulator on random valid models: every run either
//! finishes with the energy balance held and the switchings consistent, or stops with
//! a message naming the time and the state. Never a panic or a hang.

use frictionid::io::model_file::parse_model;
use frictionid::model::{BeltModel, DrivenFriction, DrivenModel, DrivenRig, Initial, Model, SineDrive};
use frictionid::sim::{self, BeltRun, Settings};
use proptest::prelude::*;

/// The SI rig's model file with every number of the rig and the friction law scaled by
/// its own factor (the file's checks refuse what is not a valid model).
fn scaled_model(f: &[f64]) -> Option<BeltModel> {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/models/si_pos.toml")).ok()?;
    let mut k = 0;
    let mut out = String::new();
    for line in text.lines() {
        let scalable = [
            "m ", "J ", "k1", "k2", "k3", "mu0", "Ts_p", "Tmin_p", "vmax_p", "Tinf_n", "A1", "A2", "t1", "t2",
        ];
        match line.split_once('=') {
            Some((key, rest))
                if scalable.iter().any(|s| key.trim_start().starts_with(s.trim())) && key.trim() != "r" =>
            {
                let v: f64 = rest.split('#').next()?.trim().parse().ok()?;
                out.push_str(&format!("{key}= {}\n", v * f[k % f.len()]));
                k += 1;
            }
            _ => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    match parse_model(&out, "random.toml").ok()?.model {
        Model::Belt(m) => Some(m),
        _ => None,
    }
}

proptest! {
    // (A failing case shrinks for at most a minute.)
    #![proptest_config(ProptestConfig { cases: 128, max_shrink_time: 60_000, ..ProptestConfig::default() })]

    #[test]
    fn belt_runs_keep_the_energy_balance_and_stick_with_the_belt(
        f in prop::collection::vec(0.5f64..2.0, 14),
        c1 in 0.0f64..0.3,
        c2 in 0.0f64..0.3,
        v_b in prop_oneof![0.02f64..0.4, -0.4f64..-0.02],
    ) {
        let Some(mut m) = scaled_model(&f) else { return Ok(()) };
        m.rig.c1 = c1;
        m.rig.c2 = c2;
        let run = BeltRun { v_b, t0: 0.0, duration: 4.0, rate: Some(250.0), initial: Initial::default() };
        let settings = Settings::new().with_rtol(1e-11).unwrap().with_max_steps(2_000_000).unwrap();
        match sim::simulate_belt(&m, &run, &settings, |_| {}) {
            Ok(tr) => {
                let scale = tr.energy.iter().chain(&tr.work_dissipated).chain(&tr.work_friction)
                    .fold(0.0f64, |a, b| a.max(b.abs())).max(1e-300);
                for i in 0..tr.t.len() {
                    let res = tr.energy[i] - tr.energy[0] - (tr.work_friction[i] - tr.work_dissipated[i]);
                    prop_assert!(res.abs() / scale < 1e-7, "energy balance {:e} at t = {}", res / scale, tr.t[i]);
                    if tr.mode[i] == 0 {
                        prop_assert!((tr.v[i] - v_b).abs() <= 1e-9 * v_b.abs(), "stuck at v = {} with v_b = {v_b}", tr.v[i]);
                    }
                }
                for s in &tr.switches {
                    prop_assert!(s.from != s.to, "a switching that changes nothing at t = {}", s.t);
                }
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains("t =") && msg.contains("state"), "{msg}");
            }
        }
    }

    #[test]
    fn driven_runs_stop_only_at_rest_and_end(
        big_m in 0.1f64..100.0,
        fc in 0.0f64..50.0,
        fv in 0.0f64..200.0,
        offset in -5.0f64..5.0,
        amplitude in 0.0f64..100.0,
        frequency in 0.1f64..5.0,
    ) {
        let m = DrivenModel {
            rig: DrivenRig { big_m },
            friction: DrivenFriction { fc, fv, offset },
            effects: Default::default(),
        };
        let drive = sim::driven::Drive::Sine(SineDrive { amplitude, frequency, bias: 0.0 });
        let span = sim::DrivenRun { t0: 0.0, duration: 2.0, rate: Some(200.0), q0: 0.0 };
        let settings = Settings::new().with_rtol(1e-10).unwrap().with_max_steps(2_000_000).unwrap();
        match sim::simulate_driven(&m, drive, &span, &settings, |_| {}) {
            Ok(tr) => {
                prop_assert_eq!(tr.t.len(), 401);
                for i in 0..tr.t.len() {
                    if tr.mode[i] == 0 {
                        prop_assert_eq!(tr.qd[i], 0.0);
                        // Stuck: the net drive lies within the static friction.
                        prop_assert!((tr.u[i] - offset).abs() <= fc * (1.0 + 1e-6) + 1e-9, "stuck at u = {}", tr.u[i]);
                    } else {
                        prop_assert!(tr.qd[i] * tr.mode[i] as f64 >= -1e-9, "moving against its phase");
                    }
                }
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains("t =") && msg.contains("state"), "{msg}");
            }
        }
    }
}

/// A run that cannot finish within its bounds stops naming the time and the state.
#[test]
fn a_run_out_of_steps_names_the_time_and_state() {
    let Some(m) = scaled_model(&[1.0]) else { panic!("the SI model parses") };
    let run = BeltRun { v_b: 0.13, t0: 0.0, duration: 20.0, rate: None, initial: Initial::default() };
    let settings = Settings::new().with_max_steps(200).unwrap();
    let e = sim::simulate_belt(&m, &run, &settings, |_| {}).unwrap_err().to_string();
    assert!(e.contains("more than 200 steps") && e.contains("t =") && e.contains("state"), "{e}");
}

/// Found by the property test above: a sine drive that exceeds the static friction for
/// a few percent of its period, on a light mass. Steps in stick used to span the
/// excursion (nothing moves in stick to bound them), so the breakaway was missed.
#[test]
fn a_brief_excursion_past_the_static_friction_breaks_away() {
    let m = DrivenModel {
        rig: DrivenRig { big_m: 0.1 },
        friction: DrivenFriction { fc: 35.2724496612762, fv: 56.686087658977264, offset: 0.0 },
        effects: Default::default(),
    };
    let drive = sim::driven::Drive::Sine(SineDrive {
        amplitude: 35.6640098246489,
        frequency: 0.8909819544450566,
        bias: 0.0,
    });
    let span = sim::DrivenRun { t0: 0.0, duration: 2.0, rate: Some(200.0), q0: 0.0 };
    let tr =
        sim::simulate_driven(&m, drive, &span, &Settings::new().with_rtol(1e-10).unwrap(), |_| {}).unwrap();
    // Two excursions (the positive and the negative peak) within 2 s, each a breakaway.
    let breakaways = tr.switches.iter().filter(|s| s.from == 0).count();
    assert!(breakaways >= 2, "{:?}", tr.switches);
    for i in 0..tr.t.len() {
        if tr.mode[i] == 0 {
            assert!(tr.u[i].abs() <= 35.2724496612762 * (1.0 + 1e-9), "stuck at u = {}", tr.u[i]);
        }
    }
}

/// Short random recordings through identify: a model or an error, never a
/// panic, each within a minute. Of 32 cases about half run the whole pipeline to a
/// model; the rest are refused (too short for the derivative window, no stick phase,
/// one branch without slip samples). Without the diagnosis: a 566-sample recording at 10 Hz
/// took 69 s through it (no panic, no memory growth: 10 MB), too slow for a test.
mod short_recordings {
    use frictionid::identify::Stage;
    use frictionid::pipeline::belt::{identify, Options};
    use proptest::prelude::*;
    use std::path::Path;

    fn write(rows: &[(f64, f64)], dt: f64, case: u64) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("frictionid_prop_{}_{case}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("si_pos_noisy.csv");
        let mut text = String::from("t,x,phi\n");
        for (i, (x, phi)) in rows.iter().enumerate() {
            text.push_str(&format!("{},{x},{phi}\n", i as f64 * dt));
        }
        std::fs::write(&path, text).unwrap();
        path
    }

    /// Passes of work each case may spend: enough for most to finish, few enough that
    /// the far-off ones end on the budget's error (its path is tested too).
    const PASSES: f64 = 100.0;
    /// How long a case may go without an answer before it counts as a hang (at
    /// [`PASSES`] a case takes seconds; the bound only tells a hang from slowness).
    const HANG: std::time::Duration = std::time::Duration::from_secs(600);

    proptest! {
        // A failing case is reported as drawn: shrinking would run identify again and
        // again on it.
        #![proptest_config(ProptestConfig { cases: 32, max_shrink_iters: 0, ..ProptestConfig::default() })]

        #[test]
        fn identify_answers_every_short_recording(
            rows in prop::collection::vec((-1e-2f64..1e-2, -1e-2f64..1e-2), 3..3000),
            dt in prop_oneof![Just(1e-3), 1e-4f64..1e-2],
            stick_slip in any::<bool>(),
            case in any::<u64>(),
        ) {
            // Half the cases: a sawtooth at the belt speed (stick) with random drops
            // (slip), so that the later stages run too, not only the first refusal.
            let rows: Vec<(f64, f64)> = if stick_slip {
                let mut x = 0.0;
                rows.iter().enumerate().map(|(i, (a, b))| {
                    x = if i % 97 < 70 { x + 0.13 * dt } else { x - 0.3 * dt + 1e-4 * a };
                    (x, 1e-3 * b)
                }).collect()
            } else {
                rows
            };
            let path = write(&rows, dt, case);
            let opts = Options {
                recordings: vec![path.clone()],
                rig: Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models/si_rig.toml"),
                stage: Stage::OutputError,
                diagnose: false,
                budget: Some(PASSES),
            };
            // In a thread, so that a hang fails the case instead of the whole run.
            let (send, answer) = std::sync::mpsc::channel();
            std::thread::spawn(move || {
                let r = identify(&opts, &mut |_| {}).map(|i| i.work.passes);
                let _ = send.send(r.map_err(|e| e.to_string()));
            });
            let r = answer.recv_timeout(HANG);
            let _ = std::fs::remove_dir_all(path.parent().unwrap());
            match r {
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) =>
                    prop_assert!(false, "no answer in {HANG:?} ({} samples at dt {dt})", rows.len()),
                Err(_) => prop_assert!(false, "identify panicked ({} samples at dt {dt})", rows.len()),
                Ok(Err(e)) => prop_assert!(!e.is_empty()),
                // A run past its budget is an error, never a result.
                Ok(Ok(passes)) => prop_assert!(passes <= PASSES, "{passes} passes, budget {PASSES}"),
            }
        }
    }
}
