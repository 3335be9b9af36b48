//! The spring-block slider: the simulator against the closed-form stick-slip cycle, and
//! identification on synthetic recordings with a known law, the real data's
//! quantization and spikes.

use frictionid::model::slider::{Aging, KineticLaw, SliderEffects, SliderModel, SliderRig, StaticFriction};
use frictionid::sim::slider::{simulate_slider, Levels, SliderRun};
use frictionid::sim::Settings;

mod slider_cycle;

fn rig(k: f64, v: f64) -> SliderRig {
    SliderRig { m: 0.0307, k, v_drive: v, normal: None }
}

#[test]
fn the_stick_slip_cycle_matches_its_closed_form() {
    for (k, v, gamma) in [(168.0, 1.1e-3, 3.0), (2254.0, 4.2e-5, 0.5), (500.0, 1e-2, 1.0)] {
        let r = rig(k, v);
        let (mu_k, mu_s) = (0.30, 0.36);
        let model = SliderModel {
            rig: r.clone(),
            kinetic: KineticLaw::Linear { mu_k, gamma },
            static_friction: StaticFriction { mu_s, spread: 0.0 },
            kinetic_spread: 0.0,
            kinetic_correlation: 0.0,
            effects: SliderEffects::default(),
        };
        let slider_cycle::Cycle { t_slip, f_arrest, t_stick, .. } =
            slider_cycle::closed_form(&r, mu_k, gamma, mu_s);
        let period = t_slip + t_stick;
        let run = SliderRun {
            t0: 0.0,
            duration: 6.0 * period + mu_s / r.loading_rate(),
            rate: None,
            f0: 0.0,
            v0: 0.0,
        };
        let tr = simulate_slider(&model, Levels::Drawn { seed: 1 }, &run, &Settings::new()).unwrap();
        let breaks: Vec<_> = tr.switches.iter().filter(|s| s.from == 0).collect();
        let arrests: Vec<_> = tr.switches.iter().filter(|s| s.to == 0).collect();
        assert!(breaks.len() >= 5, "{} breakaways", breaks.len());
        for w in breaks.windows(2) {
            let p = w[1].t - w[0].t;
            assert!((p - period).abs() <= 1e-9 * period, "k {k}: period {p} against {period}");
        }
        for (b, a) in breaks.iter().zip(&arrests) {
            assert!(
                (a.t - b.t - t_slip).abs() <= 1e-9 * t_slip,
                "k {k}: slip {} against {t_slip}",
                a.t - b.t
            );
            assert!((a.f - f_arrest).abs() <= 1e-9, "k {k}: arrest {} against {f_arrest}", a.f);
            assert!((b.f - mu_s).abs() <= 1e-12, "k {k}: breakaway {}", b.f);
        }
    }
}

/// The standard deviations of the real recordings (k168): quantization 5.93e-4 of the
/// force over N, sensor noise, and one sample in 120 a spike of 0.03 to 0.12.
pub fn synthetic(model: &SliderModel, duration: f64, seed: u64) -> Vec<(f64, f64)> {
    let rate = 2000.0;
    let run = SliderRun { t0: 0.0, duration, rate: Some(rate), f0: 0.0, v0: 0.0 };
    let tr = simulate_slider(model, Levels::Drawn { seed }, &run, &Settings::new()).unwrap();
    let noise = frictionid::signal::noise::gaussian(tr.t.len(), seed + 100);
    let u = frictionid::signal::noise::gaussian(tr.t.len(), seed + 200);
    let q = 5.93e-4;
    tr.t.iter()
        .zip(&tr.f)
        .enumerate()
        .map(|(i, (t, f))| {
            let mut y = f + 3e-4 * noise[i];
            // A spike where the uniform-ish draw falls in its top 1/120.
            let p = 0.5 * (1.0 + libm_erf(u[i] / std::f64::consts::SQRT_2));
            if p > 1.0 - 1.0 / 120.0 {
                y += (0.03 + 0.09 * (p - (1.0 - 1.0 / 120.0)) * 120.0) * if i % 2 == 0 { 1.0 } else { -1.0 };
            }
            (*t, (y / q).round() * q)
        })
        .collect()
}

fn libm_erf(x: f64) -> f64 {
    1.0 - frictionid::stats::erfc(x)
}

pub fn write_csv(path: &std::path::Path, rows: &[(f64, f64)]) {
    let mut s = String::from("t,F_norm\n");
    for (t, f) in rows {
        s.push_str(&format!("{t:.6},{f:.8}\n"));
    }
    std::fs::write(path, s).unwrap();
}

fn rig_file(dir: &std::path::Path, k: f64, v: f64) -> std::path::PathBuf {
    let p = dir.join("rig.toml");
    std::fs::write(
        &p,
        format!("kind = \"spring_slider\"\n[rig]\nm = 0.0307\nk = {k}\nV = {v:e}\n[channels]\nforce = {{ column = \"F_norm\" }}\n"),
    )
    .unwrap();
    p
}

fn truth(k: f64, v: f64, aging: Option<Aging>) -> SliderModel {
    SliderModel {
        rig: rig(k, v),
        kinetic: KineticLaw::Stribeck { mu_c: 0.28, dmu: 0.05, v_s: 3e-3 },
        static_friction: StaticFriction { mu_s: 0.36, spread: 0.015 },
        kinetic_spread: 0.0,
        kinetic_correlation: 0.0,
        effects: SliderEffects { aging },
    }
}

fn identify(
    model: &SliderModel,
    seed: u64,
    duration: f64,
    name: &str,
) -> frictionid::pipeline::slider::SliderIdentified {
    let dir = std::env::temp_dir().join(format!("frictionid-slider-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("run.csv");
    write_csv(&csv, &synthetic(model, duration, seed));
    let rig_path = rig_file(&dir, model.rig.k, model.rig.v_drive);
    let rig = match frictionid::io::rig::read_any_rig(&rig_path).unwrap() {
        frictionid::io::rig::AnyRig::SpringSlider(r) => r,
        _ => unreachable!(),
    };
    let id = frictionid::pipeline::slider::identify_slider(&[csv], &rig, true, &mut |_| {}).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    id
}

#[test]
fn a_known_law_is_recovered_from_a_noisy_quantized_recording_with_spikes() {
    let model = truth(168.0, 1.1e-3, None);
    let id = identify(&model, 3, 14.0, "law");
    let fit = id.laws.first().expect("a law");
    let (lo, hi) = id.speeds;
    let worst = (0..=20)
        .map(|k| lo + (hi - lo) * k as f64 / 20.0)
        .map(|u| (fit.law.eval(u) - model.kinetic.eval(u)).abs() / model.kinetic.eval(u))
        .fold(0.0f64, f64::max);
    for f in &id.laws {
        eprintln!("{:?} bic {:.1} rms {:.3e}", f.law, f.bic, f.rms);
    }
    // The chosen law within 3 % of the truth over the speeds reached, and the truth
    // within twice the 95 % band's half-width everywhere (one draw cannot measure a
    // band's coverage; it can catch one too narrow by far).
    let outside = id.band.iter().filter(|(u, m, h)| (model.kinetic.eval(*u) - m).abs() > *h).count();
    eprintln!(
        "speeds {lo:.2e}..{hi:.2e}, worst {worst:.4}, {outside} of {} band points miss the truth",
        id.band.len()
    );
    assert!(worst < 0.03, "the law is off by {:.2} % over the speeds reached", 100.0 * worst);
    let far = id.band.iter().filter(|(u, m, h)| (model.kinetic.eval(*u) - m).abs() > 2.0 * h).count();
    assert!(
        far == 0,
        "{far} of {} band points are over twice their half-width from the truth",
        id.band.len()
    );
}

/// A track whose patches differ (static and kinetic friction together) makes the stick
/// times vary from one phase to the next: what shows aging within one run.
fn patchy(aging: Option<Aging>) -> SliderModel {
    let mut m = truth(168.0, 1.1e-3, aging);
    m.kinetic = KineticLaw::Stribeck { mu_c: 0.32, dmu: 0.02, v_s: 3e-3 };
    m.static_friction.spread = 0.02;
    m.kinetic_spread = 0.015;
    m.kinetic_correlation = 0.7;
    m
}

/// Within one run, aging shows only through the stick times' variation (here a third
/// of their mean): the estimate must cover the truth with its standard error, and a
/// run without aging must not be said to age. (Across runs of other drive speeds the
/// stick times differ by decades: `validate` compares the breakaways there.)
#[test]
fn aging_within_a_run_is_estimated_within_its_error_and_not_claimed_without_it() {
    let aged = patchy(Some(Aging { beta: 0.02, tau: 0.01 }));
    let id = identify(&aged, 5, 120.0, "aged");
    let a = id.aging.as_ref().expect("an aging test");
    eprintln!("aged: {a:?}");
    assert!(a.se_beta.is_finite() && a.se_beta < 0.1, "no usable standard error: {a:?}");
    assert!((a.beta - 0.02).abs() < 3.0 * a.se_beta, "beta {} ± {} against 0.02", a.beta, a.se_beta);
    for seed in [6, 7] {
        let id = identify(&patchy(None), seed, 60.0, "control");
        let a = id.aging.as_ref().expect("an aging test");
        eprintln!("control: {a:?}");
        assert!(!a.found && id.selected().is_none(), "a false aging: {a:?}");
        assert!(a.beta.abs() < 3.0 * a.se_beta, "beta {} ± {} against 0", a.beta, a.se_beta);
    }
}

#[test]
fn the_scatter_of_the_kinetic_friction_between_slips_is_recovered() {
    let mut model = truth(168.0, 1.1e-3, None);
    model.kinetic_spread = 0.006;
    let id = identify(&model, 9, 30.0, "kinetic");
    let fit = id.laws.first().expect("a law");
    eprintln!("spread {} from {} slips", fit.spread(), fit.offsets.len());
    assert!((fit.spread() - 0.006).abs() < 0.3 * 0.006, "kinetic spread {} against 0.006", fit.spread());
    let (lo, hi) = id.speeds;
    let mid = 0.5 * (lo + hi);
    let err = (fit.law.eval(mid) - model.kinetic.eval(mid)).abs() / model.kinetic.eval(mid);
    assert!(err < 0.02, "the law is off by {:.2} % at {mid:.2e} m/s", 100.0 * err);
}

/// The real recording's first 4 s (fixtures/slider): identify runs end to end, finds
/// the stick-slip, and the force climbs in stick at the rate the source's constants
/// give (k V / N = 168 x 1.1e-3 / (0.0307 x 9.81) = 0.614 /s; the slider creeping
/// before slip can only lower it); its model then predicts the run's statistics.
#[test]
fn the_real_excerpt_runs_end_to_end_at_the_loading_rate_of_its_rig() {
    let dir = std::env::temp_dir().join(format!("frictionid-slider-real-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let bin = env!("CARGO_BIN_EXE_frictionid");
    let out = dir.join("id");
    let st = std::process::Command::new(bin)
        .args([
            "-q",
            "identify",
            "fixtures/slider/k168_v1100.csv",
            "--rig",
            "fixtures/slider/paper.toml",
            "-o",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let st = &s["statistics"];
    assert_eq!(st["regime"], "stick_slip");
    let events = st["events"].as_u64().unwrap();
    assert!((20..=60).contains(&events), "{events} events in 4 s");
    let ratio = st["loading_ratio"].as_f64().unwrap();
    assert!((0.8..=1.25).contains(&ratio), "the force climbs at {ratio} times k V / N");
    let law = &s["kinetic"][0];
    assert!(law["converged"].as_bool().unwrap(), "{law}");
    let mu_s = s["static_friction"]["mu_s"]["mean"].as_f64().unwrap();
    assert!((0.3..0.42).contains(&mu_s), "breakaway {mu_s}");
    let val = dir.join("val");
    let st = std::process::Command::new(bin)
        .args(["-q", "validate"])
        .arg(out.join("model.toml"))
        .args(["fixtures/slider/k168_v1100.csv", "--rig", "fixtures/slider/paper.toml", "-o"])
        .arg(&val)
        .status()
        .unwrap();
    assert!(st.success());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(val.join("summary.json")).unwrap()).unwrap();
    let run = &v["runs"][0];
    let (pm, mm) = (
        run["predicted"]["period"]["mean"].as_f64().unwrap(),
        run["measured"]["period"]["mean"].as_f64().unwrap(),
    );
    eprintln!("period predicted {pm}, measured {mm}");
    assert!(pm.is_finite() && pm > 0.0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// What the spike rejection does: the same synthetic run identified with the Hampel
/// filter and without it (the Huber loss alone against the spikes).
#[test]
fn a_run_with_spikes_with_and_without_their_rejection() {
    let model = truth(168.0, 1.1e-3, None);
    let dir = std::env::temp_dir().join(format!("frictionid-slider-spikes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("run.csv");
    write_csv(&csv, &synthetic(&model, 14.0, 3));
    // The breakaways the simulation drew (the same seed as the recording's).
    let run = SliderRun { t0: 0.0, duration: 14.0, rate: None, f0: 0.0, v0: 0.0 };
    let tr = simulate_slider(&model, Levels::Drawn { seed: 3 }, &run, &Settings::new()).unwrap();
    let drawn: Vec<f64> = tr.switches.iter().filter(|s| s.from == 0).skip(1).map(|s| s.f).collect();
    let truth_mean = drawn.iter().sum::<f64>() / drawn.len() as f64;
    let mut errors = Vec::new();
    for despike in ["", "[despike]\nhalf_width = 0\n"] {
        let rig_path = rig_file(&dir, 168.0, 1.1e-3);
        let text = std::fs::read_to_string(&rig_path).unwrap() + despike;
        std::fs::write(&rig_path, text).unwrap();
        let rig = match frictionid::io::rig::read_any_rig(&rig_path).unwrap() {
            frictionid::io::rig::AnyRig::SpringSlider(r) => r,
            _ => unreachable!(),
        };
        let id = frictionid::pipeline::slider::identify_slider(
            std::slice::from_ref(&csv),
            &rig,
            false,
            &mut |_| {},
        )
        .unwrap();
        let (lo, hi) = id.speeds;
        let worst = id.laws.first().map_or(f64::INFINITY, |fit| {
            (0..=20)
                .map(|k| lo + (hi - lo) * k as f64 / 20.0)
                .map(|u| (fit.law.eval(u) - model.kinetic.eval(u)).abs() / model.kinetic.eval(u))
                .fold(0.0f64, f64::max)
        });
        let mu_s = id.breakaways.mu_s.mean;
        eprintln!(
            "{despike:?}: {} spikes replaced, law off by {:.3} %, mean breakaway {mu_s:.4} (drawn {truth_mean:.4})",
            id.p.spikes,
            100.0 * worst
        );
        errors.push((worst, (mu_s - truth_mean).abs()));
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(errors[0].0 < 0.03, "with spike rejection the law is off by {:.2} %", 100.0 * errors[0].0);
    assert!(errors[0].1 < 0.003, "with spike rejection the breakaways are off by {:.4}", errors[0].1);
    assert!(errors[0].0 <= errors[1].0, "spike rejection made the law worse: {errors:?}");
}
