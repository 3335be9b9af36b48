//! Stability maps against independent truths: the slider's closed-form eigenvalues,
//! stability boundary and stick-slip cycle, and the SciPy reference of the damped belt
//! rig (`scripts/scipy_reference.py sweep-fixture`).

use frictionid::io::model_file::read_model;
use frictionid::model::slider::{KineticLaw, SliderEffects, SliderModel, SliderRig, StaticFriction};
use frictionid::model::Model;
use frictionid::sim::Settings;
use frictionid::sweep::{self, attractor, belt::BeltPoint, slider::SliderPoint, Axis, Regime, Rig, Settle};
use std::path::Path;

mod slider_cycle;

fn slider(gamma: f64) -> SliderModel {
    SliderModel {
        rig: SliderRig { m: 0.0307, k: 168.0, v_drive: 1.1e-3, normal: None },
        kinetic: KineticLaw::Linear { mu_k: 0.30, gamma },
        static_friction: StaticFriction { mu_s: 0.36, spread: 0.0 },
        kinetic_spread: 0.0,
        kinetic_correlation: 0.0,
        effects: SliderEffects::default(),
    }
}

const HOW: Settle = Settle { t_max: 60.0, tol: 1e-4 };

#[test]
fn the_sliders_steady_sliding_has_its_closed_form_eigenvalues_and_boundary() {
    for gamma in [-2.0, -0.3, 0.4, 3.0] {
        let m = slider(gamma);
        let s = SliderPoint::new(&m, Settings::new()).steady().unwrap();
        // m dv' = -k dx + N gamma dv: the pair N gamma / 2m ± i sqrt(k/m - (N gamma / 2m)^2).
        let n = m.rig.n();
        let re = n * gamma / (2.0 * m.rig.m);
        let im = (m.rig.k / m.rig.m - re * re).sqrt();
        let e = &s.eigenvalues;
        println!("gamma {gamma}: eigenvalues {e:?}, closed form {re} ± {im} i");
        assert!((e[0].0 - re).abs() <= 1e-6 * im && (e[0].1.abs() - im).abs() <= 1e-6 * im, "{e:?}");
        assert!((s.slope + gamma).abs() < 1e-15);
        assert_eq!(s.stable(), gamma < 0.0);
        assert!(!s.marginal());
        assert!((s.state[0].1 - (0.30 - gamma * 1.1e-3)).abs() < 1e-12, "equilibrium {:?}", s.state);
    }
    // A flat law leaves the undamped slider marginal: neither stable nor unstable.
    let flat = SliderPoint::new(&slider(0.0), Settings::new()).steady().unwrap();
    assert!(flat.marginal() && !flat.stable(), "growth {} at gamma = 0", flat.growth());
    assert!(!SliderPoint::new(&slider(-0.3), Settings::new()).steady().unwrap().marginal());
    // The sweep's boundary: where the friction slope changes sign, gamma = 0.
    let axes = [Axis::parse("gamma=-0.55:0.45:5").unwrap()];
    let map =
        sweep::sweep(&SliderPoint::new(&slider(0.0), Settings::new()), &axes, &HOW, &|_, _| {}).unwrap();
    assert_eq!(map.boundaries.len(), 1, "{:?}", map.boundaries);
    let b = &map.boundaries[0];
    println!("boundary at gamma = {:.3e} (closed form 0), stable above: {}", b.at, b.stable_above);
    assert!(b.at.abs() < 1e-9 && !b.stable_above);
    let f = (168.0_f64 / 0.0307).sqrt() / (2.0 * std::f64::consts::PI);
    assert!((b.frequency - f).abs() < 1e-6 * f, "frequency {} against {f}", b.frequency);
}

#[test]
fn the_sliders_attractor_is_the_closed_form_cycle() {
    for gamma in [0.5, 3.0] {
        let m = slider(gamma);
        let rig = SliderPoint::new(&m, Settings::new());
        let (a, _) = attractor::settle(&rig, &rig.start(), &HOW).unwrap();
        let c = slider_cycle::closed_form(&m.rig, 0.30, gamma, 0.36);
        let period = c.t_slip + c.t_stick;
        let amplitude = 0.5 * (c.f_max - c.f_min);
        println!(
            "gamma {gamma}: {:?} amplitude {:.9} (closed form {amplitude:.9}), period {:.9} s ({period:.9}), stick \
             fraction {:.9} ({:.9}), settled after {:.2} s",
            a.regime,
            a.amplitude,
            a.period,
            a.stick_fraction,
            c.t_stick / period,
            a.settled_after
        );
        assert_eq!(a.regime, Regime::StickSlip);
        assert_eq!(a.multiplicity, 1);
        assert!((a.amplitude - amplitude).abs() <= 1e-6 * amplitude);
        assert!((a.period - period).abs() <= 1e-9 * period);
        assert!((a.stick_fraction - c.t_stick / period).abs() <= 1e-9);
    }
}

/// The SciPy reference's rows: column name to value.
fn scipy_rows(file: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scipy").join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines.next().unwrap().split(',').map(|s| s.trim().to_string()).collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN)).collect())
        .collect();
    (header, rows)
}

fn damped() -> BeltPoint {
    let mf =
        read_model(&Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models/si_damped.toml")).unwrap();
    let Model::Belt(model) = mf.model else { panic!("a belt model") };
    BeltPoint { model, v_b: 0.3, initial: Default::default(), settings: Settings::new() }
}

#[test]
fn the_belt_rigs_attractors_are_scipys() {
    let (h, rows) = scipy_rows("sweep_si_damped.csv");
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    for row in rows {
        let mut rig = damped();
        rig.set("v_b", row[col("v_b")]).unwrap();
        let (a, _) = attractor::settle(&rig, &rig.start(), &HOW).unwrap();
        let (amp, period, stick) = (row[col("amplitude")], row[col("period")], row[col("stick_fraction")]);
        println!(
            "v_b {}: {:?} amplitude {:.10} (SciPy over 20-30 s {amp:.10}), period {:.10} ({period:.10}), stick \
             fraction {:.6} ({stick:.6}), settled after {:.1} s",
            rig.v_b, a.regime, a.amplitude, a.period, a.stick_fraction, a.settled_after
        );
        if stick > 0.0 {
            assert_eq!(a.regime, Regime::StickSlip);
            assert!((a.amplitude - amp).abs() <= 1e-6 * amp);
            assert!((a.period - period).abs() <= 1e-6 * period);
            assert!((a.stick_fraction - row[col("cycle_stick_fraction")]).abs() <= 1e-7);
            assert!((a.period - row[col("breakaway_period")]).abs() <= 1e-9 * period);
        } else {
            // SciPy's oscillation decays (1.8e-5 m left at 0.7 m/s after 30 s).
            assert_eq!(a.regime, Regime::SteadySliding);
            assert!((a.period - period).abs() <= 1e-4 * period, "decaying period {}", a.period);
        }
    }
}

#[test]
fn the_belt_rigs_linear_stability_is_the_analytic_jacobians() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scipy/sweep_si_damped_linear.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let threshold: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("# threshold v_b = "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .expect("a threshold line");
    let (h, rows) = scipy_rows("sweep_si_damped_linear.csv");
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let mut rig = damped();
    for row in &rows {
        rig.set("v_b", row[col("v_b")]).unwrap();
        let s = rig.steady().unwrap();
        let (g, f) = (row[col("growth")], row[col("frequency")]);
        assert!(
            (s.growth() - g).abs() <= 1e-6 * g.abs().max(1.0),
            "v_b {}: growth {} against {g}",
            rig.v_b,
            s.growth()
        );
        assert!(
            (s.frequency() - f).abs() <= 1e-7 * f,
            "v_b {}: frequency {} against {f}",
            rig.v_b,
            s.frequency()
        );
        assert!((s.state[0].1 - row[col("x_eq")]).abs() <= 1e-10 * row[col("x_eq")].abs());
        assert!((s.slope - row[col("slope")]).abs() <= 1e-12 * row[col("slope")].abs());
    }
    let axes = [Axis::parse("v_b=0.3:0.9:4").unwrap()];
    let how = Settle { t_max: 5.0, tol: 1e-4 };
    let map = sweep::sweep(&rig, &axes, &how, &|_, _| {}).unwrap();
    assert_eq!(map.boundaries.len(), 1);
    println!(
        "boundary at v_b = {:.12} m/s (numpy's analytic Jacobian: {threshold:.12})",
        map.boundaries[0].at
    );
    assert!((map.boundaries[0].at - threshold).abs() <= 1e-7 * threshold);
    assert!(map.boundaries[0].stable_above);
}
