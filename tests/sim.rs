//! The simulator against independent truths: a closed-form stick-slip cycle, the
//! energy balance, convergence at the method's order, and grazing contacts.

use frictionid::io::model_file::read_model;
use frictionid::model::*;
use frictionid::sim::{self, BeltRun, Settings};
use std::path::Path;

fn fixture(name: &str) -> ModelFile {
    read_model(&Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models").join(name)).unwrap()
}

fn belt(mf: &ModelFile) -> BeltModel {
    match &mf.model {
        Model::Belt(m) => m.clone(),
        _ => panic!("not a belt model"),
    }
}

/// The block alone (k2 = 0, c1 = 0: the angle body stays at rest) on the linear branch
/// with the belt at v_b < 0. Every breakaway starts from the same state (x = -Ts_p/k1,
/// v = v_b), so the cycle is periodic from the first one, and in slip
/// `m z'' - c z' + k1 z = 0` with `z = x + (Ts_p + c v_b)/k1`, `c = (Ts_p - Tmin_p)/vmax_p`.
struct BlockAlone {
    m: f64,
    k1: f64,
    ts_p: f64,
    c: f64,
    v_b: f64,
}

impl BlockAlone {
    fn model(&self) -> BeltModel {
        BeltModel {
            rig: BeltRig { m: self.m, j: 1.0, r: 1.0, k1: self.k1, k2: 0.0, k3: 0.0, c1: 0.0, c2: 0.0 },
            friction: BeltFriction {
                mu0: 1.0,
                t_plus: TPlus { ts_p: self.ts_p, tmin_p: self.ts_p - self.c * 1.0, vmax_p: 1.0 },
                t_minus: TMinus { tinf_n: 1.0, a1: 1.0, a2: 1.0, t1: 0.1, t2: 1.0 },
            },
            effects: Effects::default(),
        }
    }

    /// Slip velocity and displacement change `tau` after breakaway.
    fn slip(&self, tau: f64) -> (f64, f64) {
        let sigma = self.c / (2.0 * self.m);
        let wd = (self.k1 / self.m - sigma * sigma).sqrt();
        let z0 = self.c * self.v_b / self.k1;
        let (a, b) = (z0, (self.v_b - sigma * z0) / wd);
        let e = (sigma * tau).exp();
        let (s, co) = (wd * tau).sin_cos();
        let z = e * (a * co + b * s);
        let v = e * ((sigma * a + wd * b) * co + (sigma * b - wd * a) * s);
        (v, z - z0)
    }

    /// Duration of a slip phase: the first root of v(tau) = v_b after tau = 0, by a scan
    /// and bisection to round-off.
    fn slip_duration(&self) -> f64 {
        let g = |t: f64| self.slip(t).0 - self.v_b;
        let dt = 1e-3 / (self.k1 / self.m).sqrt();
        let mut a = dt;
        assert!(g(a) > 0.0);
        while g(a + dt) > 0.0 {
            a += dt;
        }
        let mut b = a + dt;
        for _ in 0..200 {
            let c = 0.5 * (a + b);
            if g(c) > 0.0 {
                a = c;
            } else {
                b = c;
            }
        }
        0.5 * (a + b)
    }

    /// The first `n` switching times from rest in stick at x = 0.
    fn switching_times(&self, n: usize) -> Vec<f64> {
        let x_b = -self.ts_p / self.k1;
        let tau = self.slip_duration();
        let x_end = x_b + self.slip(tau).1;
        let stick = (x_b - x_end) / self.v_b;
        let mut out = vec![x_b / self.v_b];
        while out.len() < n {
            let last = *out.last().unwrap();
            out.push(last + if out.len() % 2 == 1 { tau } else { stick });
        }
        out
    }
}

const ANALYTIC: BlockAlone = BlockAlone { m: 1.0, k1: 100.0, ts_p: 2.0, c: 1.0, v_b: -0.1 };

fn run_block(settings: &Settings, duration: f64) -> sim::BeltTrajectory {
    let run = BeltRun {
        v_b: ANALYTIC.v_b,
        t0: 0.0,
        duration,
        rate: Some(1000.0),
        initial: Initial { x: 0.0, v: ANALYTIC.v_b, ..Default::default() },
    };
    sim::simulate_belt(&ANALYTIC.model(), &run, settings, |_| {}).unwrap()
}

#[test]
fn block_alone_switching_times_match_the_closed_form() {
    let exact = ANALYTIC.switching_times(40);
    let tr = run_block(&Settings::new().with_rtol(1e-12).unwrap(), exact[39] + 0.01);
    // The slip speed stays below vmax_p, so the branch is linear throughout.
    let umax = tr.v.iter().map(|v| v - ANALYTIC.v_b).fold(0.0, f64::max);
    assert!(umax < 1.0, "u reached {umax}");
    assert!(tr.switches.len() >= 40, "{} switchings", tr.switches.len());
    let mut worst: f64 = 0.0;
    for (k, (s, t)) in tr.switches.iter().zip(&exact).enumerate() {
        let expect = if k % 2 == 0 { (0, 1) } else { (1, 0) };
        assert_eq!((s.from, s.to), expect, "switching {k}");
        worst = worst.max((s.t - t).abs());
    }
    assert!(worst < 1e-9, "worst switching-time error {worst:e} s");
    // Lift-off never happens here, and the angle body stays at rest.
    assert!(tr.phi.iter().all(|&p| p == 0.0));
}

/// Fixed steps: the error of the 20th switching time falls as h^p for each method. The
/// last step before a switching has a length that varies with h, so the error is not
/// monotone step by step; the order is the least-squares slope over three octaves.
#[test]
fn switching_time_error_falls_at_the_methods_order() {
    let exact = ANALYTIC.switching_times(20)[19];
    for (method, h0) in [(sim::Method::Dopri5, 0.02), (sim::Method::Dop853, 0.1)] {
        let hs: Vec<f64> = (0..10).map(|i| h0 * 0.5f64.powf(i as f64 / 3.0)).collect();
        let pts: Vec<(f64, f64)> = hs
            .iter()
            .map(|&h| {
                let s = Settings::new().with_method(method).with_fixed_step(h).unwrap();
                let tr = run_block(&s, exact + 0.01);
                (h.ln(), (tr.switches[19].t - exact).abs().ln())
            })
            .collect();
        let n = pts.len() as f64;
        let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
        let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        let p = method.order() as f64;
        eprintln!("{method:?}: observed order {slope:.2} over h in [{:.4}, {h0}]", hs[9]);
        assert!((p - 0.7..p + 1.0).contains(&slope), "{method:?}: observed order {slope}");
    }
    // Adaptive: the error follows the tolerance (about proportionally, never flat).
    let tol_err = |rtol: f64| {
        let tr = run_block(&Settings::new().with_rtol(rtol).unwrap(), exact + 0.01);
        (tr.switches[19].t - exact).abs()
    };
    let (e6, e9) = (tol_err(1e-6), tol_err(1e-9));
    assert!(e6 / e9 > 30.0 && e9 < 1e-8, "tolerance 1e-6 -> {e6:e}, 1e-9 -> {e9:e}");
}

/// Change of mechanical energy = work of friction - work dissipated in the dampers, at
/// every sample, on the full SI rig with dampers, both belt directions.
#[test]
fn energy_balance_over_hundreds_of_switchings() {
    for name in ["si_pos.toml", "si_neg.toml"] {
        let mf = fixture(name);
        let mut m = belt(&mf);
        m.rig.c1 = 0.2;
        m.rig.c2 = 0.1;
        let run = BeltRun {
            v_b: mf.simulation.v_b.unwrap(),
            t0: 0.0,
            duration: 40.0,
            rate: Some(200.0),
            initial: Initial::default(),
        };
        let tr = sim::simulate_belt(&m, &run, &Settings::new().with_rtol(1e-12).unwrap(), |_| {}).unwrap();
        assert!(tr.switches.len() > 200, "{name}: {} switchings", tr.switches.len());
        let scale = tr.energy.iter().chain(&tr.work_dissipated).fold(0.0f64, |a, b| a.max(b.abs()));
        let worst = (0..tr.t.len())
            .map(|i| (tr.energy[i] - tr.energy[0] - (tr.work_friction[i] - tr.work_dissipated[i])).abs())
            .fold(0.0, f64::max);
        assert!(worst / scale < 1e-8, "{name}: energy balance off by {:e} relative", worst / scale);
        assert!(tr.work_dissipated.last().unwrap() > &0.0);
    }
}

/// A grazing contact: a sine drive whose peak equals the static friction exactly keeps
/// the mass stuck (the limit is touched tangentially, so it must not switch), and one
/// a hair above makes it slip briefly; neither may stall.
#[test]
fn grazing_contact_neither_switches_nor_stalls() {
    let model = DrivenModel {
        rig: DrivenRig { big_m: 2.0 },
        friction: DrivenFriction { fc: 10.0, fv: 5.0, offset: 0.0 },
        effects: DrivenEffects::default(),
    };
    let s = Settings::new().with_rtol(1e-10).unwrap();
    let run = |amplitude: f64| {
        let drive = sim::driven::Drive::Sine(SineDrive { amplitude, frequency: 1.0, bias: 0.0 });
        let span = sim::DrivenRun { t0: 0.0, duration: 3.0, rate: Some(100.0), q0: 0.0 };
        sim::simulate_driven(&model, drive, &span, &s, |_| {}).unwrap()
    };
    let tr = run(10.0);
    assert!(tr.q.iter().all(|&q| q == 0.0), "the mass moved under a tangential touch");
    assert!(tr.stats.steps < 2000, "{} steps", tr.stats.steps);
    let tr = run(10.0 * (1.0 + 1e-6));
    assert!(tr.switches.len() >= 2 && tr.switches.len() <= 12, "{:?}", tr.switches);
    assert!(tr.stats.steps < 5000, "{} steps", tr.stats.steps);
}

/// Lift-off: an angle body that unloads the contact drives the friction magnitude to
/// zero; that is a regime, and the energy balance still holds through it.
#[test]
fn lift_off_is_a_regime() {
    let mf = fixture("si_pos.toml");
    let mut m = belt(&mf);
    m.friction.mu0 = 3.0;
    let run = BeltRun { v_b: 0.13, t0: 0.0, duration: 10.0, rate: Some(1000.0), initial: Initial::default() };
    let tr = sim::simulate_belt(&m, &run, &Settings::new().with_rtol(1e-11).unwrap(), |_| {}).unwrap();
    let lifted = tr.f.iter().zip(&tr.mode).filter(|(f, m)| **m != 0 && **f == 0.0).count();
    assert!(lifted > 10, "no lift-off samples ({lifted})");
    let n = tr.t.len() - 1;
    let scale = tr.energy.iter().fold(0.0f64, |a, b| a.max(*b));
    let res = (tr.energy[n] - tr.energy[0] - (tr.work_friction[n] - tr.work_dissipated[n])).abs();
    assert!(res / scale < 1e-8, "energy off by {:e}", res / scale);
}

/// Switching times from the independent SciPy solution (`scripts/scipy_reference.py
/// fixtures`: DOP853 at rtol 1e-13 with event restarts, kinks and lift-off included).
fn scipy_switchings(name: &str) -> Vec<(f64, i8, i8)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/scipy/switching_{name}.csv"));
    let t = frictionid::io::read_table(&path).unwrap();
    let col = |c: &str| t.column(c).unwrap().to_vec();
    let (tt, from, to) = (col("t"), col("from"), col("to"));
    (0..tt.len()).map(|i| (tt[i], from[i] as i8, to[i] as i8)).collect()
}

/// Worst switching-time difference over the first `n` switchings, after checking that
/// the sequence of phases is the same for the first `phases` of them.
fn compare_with_scipy(name: &str, n: usize, phases: usize, rtol: f64) -> f64 {
    let mf = fixture(&format!("{name}.toml"));
    let reference = scipy_switchings(name);
    let duration = 1.5 * reference[phases - 1].0;
    let run = BeltRun {
        v_b: mf.simulation.v_b.unwrap(),
        t0: 0.0,
        duration,
        rate: None,
        initial: Initial::default(),
    };
    let tr = sim::simulate_belt(&belt(&mf), &run, &Settings::new().with_rtol(rtol).unwrap(), |_| {}).unwrap();
    assert!(tr.switches.len() >= phases, "{name}: {} switchings", tr.switches.len());
    for (k, (s, r)) in tr.switches.iter().zip(&reference).take(phases).enumerate() {
        assert_eq!((s.from, s.to), (r.1, r.2), "{name}: switching {k} at t = {}", s.t);
    }
    tr.switches.iter().zip(&reference).take(n).map(|(s, r)| (s.t - r.0).abs()).fold(0.0, f64::max)
}

#[test]
fn si_rig_matches_scipy_both_belt_directions() {
    for name in ["si_pos", "si_neg"] {
        let worst = compare_with_scipy(name, 50, 50, 1e-13);
        eprintln!("{name}: worst switching-time difference over 50 switchings {worst:e} s");
        assert!(worst < 1e-9, "{name}: {worst:e} s");
    }
}

/// The paper preset is sensitive: SciPy's own solutions at rtol 1e-13 and 3e-14 part
/// after switching 21 (errors grow 2-3 times a cycle, see the fixture's header), so the
/// times are compared over the first 20 and the phase sequence over 50. At rtol 1e-15
/// the difference (4e-9 at switching 20) is the reference's own error.
#[test]
fn paper_preset_matches_scipy() {
    let worst = compare_with_scipy("paper", 20, 50, 1e-15);
    eprintln!("paper: worst switching-time difference over 20 switchings {worst:e}");
    assert!(worst < 1e-8, "{worst:e}");
}
