//! Each effect of docs/MODEL.md (effects) switched on in the simulator, checked against its own
//! definition from the simulated output alone (not from the simulator's internals),
//! and the energy balance checked through it.

use frictionid::io::model_file::read_model;
use frictionid::model::*;
use frictionid::sim::{self, BeltRun, BeltTrajectory, Settings};
use std::path::Path;

fn si(name: &str) -> (BeltModel, f64) {
    let mf = read_model(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/models/{name}.toml")))
        .unwrap();
    let Model::Belt(m) = mf.model else { panic!() };
    (m, mf.simulation.v_b.unwrap())
}

const RATE: f64 = 2000.0;

fn run(m: &BeltModel, v_b: f64, duration: f64) -> BeltTrajectory {
    let r = BeltRun { v_b, t0: 0.0, duration, rate: Some(RATE), initial: Initial::default() };
    let tr = sim::simulate_belt(m, &r, &Settings::new().with_rtol(1e-12).unwrap(), |_| {}).unwrap();
    // Whatever the effect, mechanical energy changes by the work of friction less what
    // the dampers and the pivot dissipate.
    let n = tr.t.len() - 1;
    let scale = tr.energy.iter().fold(0.0f64, |a, b| a.max(*b));
    let res = (tr.energy[n] - tr.energy[0] - (tr.work_friction[n] - tr.work_dissipated[n])).abs();
    assert!(res / scale < 1e-8, "energy balance off by {:e} relative", res / scale);
    assert!(tr.switches.len() > 20, "only {} switchings", tr.switches.len());
    tr
}

/// `mu0 dN` at sample i.
fn mu0_dn(m: &BeltModel, tr: &BeltTrajectory, i: usize) -> f64 {
    m.friction.mu0 * (m.rig.k3 * m.rig.r * tr.phi[i] + m.rig.c2 * tr.w[i])
}

/// Slip samples in phase `code` whose neighbours are in the same phase and in contact.
fn slip_interior(tr: &BeltTrajectory, code: i8) -> Vec<usize> {
    (1..tr.t.len() - 1).filter(|&i| (i - 1..=i + 1).all(|j| tr.mode[j] == code && tr.f[j] != 0.0)).collect()
}

#[test]
fn stribeck_replaces_the_linear_branch() {
    let (mut m, v_b) = si("si_neg");
    let s = Stribeck { tc: 0.9, ts: 3.63, vs: 0.05, delta: 1.6 };
    m.effects.stribeck = Some(s.clone());
    let tr = run(&m, v_b, 6.0);
    let idx = slip_interior(&tr, 1);
    assert!(idx.len() > 500);
    let worst = idx
        .iter()
        .map(|&i| {
            let u = tr.v[i] - v_b;
            let expect = s.tc + (s.ts - s.tc) * (-(u / s.vs).powf(s.delta)).exp() + mu0_dn(&m, &tr, i);
            (-tr.f[i] - expect).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst:e}");
}

#[test]
fn dwell_time_raises_the_breakaway_force_with_stick_length() {
    let (mut m, v_b) = si("si_pos");
    let (g, tau) = (0.3, 0.05);
    m.effects.dwell_time = Some(DwellTime { g, tau });
    let tr = run(&m, v_b, 6.0);
    let tm0 = m.friction.t_minus.eval(0.0);
    let mut checked = 0;
    for w in tr.switches.windows(2) {
        let (enter, leave) = (w[0], w[1]);
        if enter.to == 0 && leave.from == 0 && leave.to == -1 {
            let ts = leave.t - enter.t;
            let dn = m.rig.k3 * m.rig.r * leave.phi + m.rig.c2 * leave.w;
            let expect = tm0 * (1.0 + g * (1.0 - (-ts / tau).exp())) + m.friction.mu0 * dn;
            assert!((leave.f - expect).abs() < 1e-9 * expect, "t = {}: {} vs {expect}", leave.t, leave.f);
            checked += 1;
        }
    }
    assert!(checked > 10, "{checked} breakaways");
}

#[test]
fn frictional_memory_lags_the_branch() {
    let (mut m, v_b) = si("si_pos");
    let tau = 0.01;
    m.effects.frictional_memory = Some(FrictionalMemory { tau });
    let tr = run(&m, v_b, 6.0);
    let dt = 1.0 / RATE;
    // T~ = F - mu0 dN in slip backwards; tau dT~/dt = T-(u) - T~, by central differences.
    let tt = |i: usize| tr.f[i] - mu0_dn(&m, &tr, i);
    let idx = slip_interior(&tr, -1);
    assert!(idx.len() > 300);
    let worst = idx
        .iter()
        .map(|&i| {
            let lhs = tau * (tt(i + 1) - tt(i - 1)) / (2.0 * dt);
            let rhs = m.friction.t_minus.eval(v_b - tr.v[i]) - tt(i);
            (lhs - rhs).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 0.02, "{worst}");
    // And it starts at the static value it broke away from.
    for s in tr.switches.iter().filter(|s| s.from == 0 && s.to == -1) {
        let i = ((s.t * RATE).ceil() as usize).min(tr.t.len() - 1);
        if tr.mode[i] == -1 {
            assert!((tt(i) - m.friction.t_minus.eval(0.0)).abs() < 0.05, "at {}: {}", tr.t[i], tt(i));
        }
    }
}

#[test]
fn fade_lowers_friction_with_sliding_distance() {
    let (mut m, v_b) = si("si_pos");
    let (d, s0) = (0.25, 0.3);
    m.effects.fade = Some(Fade { d, s0 });
    let tr = run(&m, v_b, 8.0);
    // Sliding distance by the trapezoid rule on the output.
    let mut s = vec![0.0; tr.t.len()];
    for i in 1..tr.t.len() {
        s[i] = s[i - 1] + 0.5 * ((tr.v[i] - v_b).abs() + (tr.v[i - 1] - v_b).abs()) / RATE;
    }
    assert!(s[s.len() - 1] > 2.0 * s0, "slid only {}", s[s.len() - 1]);
    let idx = slip_interior(&tr, -1);
    let worst = idx
        .iter()
        .map(|&i| {
            let fade = 1.0 - d * (1.0 - (-s[i] / s0).exp());
            let expect = m.friction.t_minus.eval(v_b - tr.v[i]) * fade + mu0_dn(&m, &tr, i);
            (tr.f[i] - expect).abs() / expect
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "{worst:e}");
}

#[test]
fn belt_speed_ripple_moves_the_stuck_block() {
    let (mut m, v_b) = si("si_pos");
    let r = BeltSpeedRipple { eps: 0.2, f: 7.0, psi: 0.4 };
    m.effects.belt_speed_ripple = Some(r.clone());
    let tr = run(&m, v_b, 4.0);
    let stick: Vec<usize> = (0..tr.t.len()).filter(|&i| tr.mode[i] == 0).collect();
    assert!(stick.len() > 1000);
    let worst = stick
        .iter()
        .map(|&i| {
            let vb = v_b * (1.0 + r.eps * (2.0 * std::f64::consts::PI * r.f * tr.t[i] + r.psi).sin());
            (tr.v[i] - vb).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-10, "{worst:e}");
}

#[test]
fn pivot_friction_enters_the_angle_body_equation() {
    let (mut m, v_b) = si("si_pos");
    let fp = 0.3;
    m.effects.pivot_friction = Some(PivotFriction { fp });
    let tr = run(&m, v_b, 4.0);
    let dt = 1.0 / RATE;
    let rig = &m.rig;
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for i in 1..tr.t.len() - 1 {
        // Away from w = 0, where tanh(w / 1e-3) turns within a sample.
        if tr.w[i].abs() < 0.02 || tr.w[i - 1].abs() < 0.02 || tr.w[i + 1].abs() < 0.02 {
            continue;
        }
        if tr.mode[i - 1] != tr.mode[i] || tr.mode[i + 1] != tr.mode[i] {
            continue;
        }
        let y = rig.r * tr.phi[i];
        let lhs = rig.big_m() * (tr.w[i + 1] - tr.w[i - 1]) / (2.0 * dt);
        let rhs = rig.k2 * (tr.x[i] - y) + rig.c1 * (tr.v[i] - tr.w[i])
            - rig.k3 * y
            - rig.c2 * tr.w[i]
            - fp * (tr.w[i] / 1e-3).tanh();
        worst = worst.max((lhs - rhs).abs());
        checked += 1;
    }
    assert!(checked > 1000);
    assert!(worst < 0.02 * fp, "{worst}");
    assert!(tr.work_dissipated.last().unwrap() > &0.0, "the pivot dissipates");
}
