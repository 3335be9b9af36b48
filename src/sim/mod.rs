//! The built-in non-smooth simulator: exact stick-slip switching (Hénon's method) on an
//! adaptive Dormand-Prince integrator, for both rig kinds.

pub mod belt;
pub mod dop853;
#[allow(clippy::excessive_precision, clippy::unreadable_literal, dead_code)]
mod dop853_coefficients;
pub mod dopri5;
pub mod driven;
pub mod hybrid;
pub mod rk;
pub mod slider;

pub use hybrid::{Budget, Settings, Stats};
pub use rk::Method;

use crate::error::SimError;
use crate::model::{BeltModel, DrivenModel, Initial};
use hybrid::{Grid, Observer};

/// A switching instant, the phases on either side (codes as in `mode`), the state
/// there (driven mass: `x` is q, `phi` and `w` are 0) and the friction force in the
/// phase that ends: at a breakaway, the static friction that was overcome.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Switch {
    pub t: f64,
    pub from: i8,
    pub to: i8,
    pub x: f64,
    pub phi: f64,
    pub w: f64,
    pub f: f64,
}

/// A belt-rig run sampled on a uniform grid. `mode` is sgn(v_rel) (0 in stick); `f` is
/// the friction force of the belt on the block; `energy`, `work_friction` and
/// `work_dissipated` give the energy balance `E - E(0) = W_f - W_d` at every sample.
#[derive(Clone, Debug, Default)]
pub struct BeltTrajectory {
    pub t: Vec<f64>,
    pub x: Vec<f64>,
    pub phi: Vec<f64>,
    pub v: Vec<f64>,
    pub w: Vec<f64>,
    pub f: Vec<f64>,
    pub mode: Vec<i8>,
    pub energy: Vec<f64>,
    pub work_friction: Vec<f64>,
    pub work_dissipated: Vec<f64>,
    pub switches: Vec<Switch>,
    pub stats: Stats,
}

/// What to run: belt velocity, time span, output rate and initial state.
#[derive(Clone, Debug)]
pub struct BeltRun {
    pub v_b: f64,
    pub t0: f64,
    pub duration: f64,
    /// Output samples per second; `None` records switchings only.
    pub rate: Option<f64>,
    pub initial: Initial,
}

struct BeltRecorder<'a, P: FnMut(f64)> {
    sys: &'a belt::BeltSystem,
    out: BeltTrajectory,
    progress: P,
}

impl<P: FnMut(f64)> Observer<{ belt::DIM }, belt::Mode> for BeltRecorder<'_, P> {
    fn sample(&mut self, x: &[f64; belt::DIM], mode: &belt::Mode) {
        let o = &mut self.out;
        o.t.push(x[belt::T]);
        o.x.push(x[belt::X]);
        o.phi.push(x[belt::Y] / self.sys.model.rig.r);
        o.v.push(x[belt::V]);
        o.w.push(x[belt::W]);
        o.f.push(self.sys.friction(mode, x));
        o.mode.push(mode.phase.code());
        o.energy.push(self.sys.energy(x));
        o.work_friction.push(x[belt::WF]);
        o.work_dissipated.push(x[belt::WD]);
    }
    fn switched(&mut self, x: &[f64; belt::DIM], from: &belt::Mode, to: &belt::Mode) {
        self.out.switches.push(Switch {
            t: x[belt::T],
            from: from.phase.code(),
            to: to.phase.code(),
            x: x[belt::X],
            phi: x[belt::Y] / self.sys.model.rig.r,
            w: x[belt::W],
            f: self.sys.friction(from, x),
        });
    }
    fn progress(&mut self, t: f64) {
        (self.progress)(t)
    }
}

/// The system, initial state and output grid of a belt-rig run.
fn belt_start(model: &BeltModel, run: &BeltRun) -> (belt::BeltSystem, [f64; belt::DIM], Option<Grid>) {
    let i = &run.initial;
    let mut sys = belt::BeltSystem::new(model.clone(), run.v_b);
    sys.stuck_for = i.stuck_for.max(0.0);
    let mut x0 = [0.0; belt::DIM];
    x0[belt::T] = run.t0;
    x0[belt::X] = i.x;
    x0[belt::V] = i.v;
    x0[belt::Y] = i.phi * model.rig.r;
    x0[belt::W] = i.w;
    x0[belt::S] = i.s;
    (sys, x0, run.rate.map(|r| Grid { t0: run.t0, dt: 1.0 / r }))
}

/// Simulate the belt rig; `progress` is called now and then with the current time.
pub fn simulate_belt(
    model: &BeltModel,
    run: &BeltRun,
    settings: &Settings,
    progress: impl FnMut(f64),
) -> Result<BeltTrajectory, SimError> {
    let (sys, x0, grid) = belt_start(model, run);
    let mut rec = BeltRecorder { sys: &sys, out: BeltTrajectory::default(), progress };
    let stats = hybrid::run(&sys, x0, run.t0 + run.duration, grid, settings, &mut rec)?;
    rec.out.stats = stats;
    Ok(rec.out)
}

/// The positions x and phi of a belt-rig run on its grid, and nothing else: what an
/// output-error fit compares with a recording, without the forces and energies of a
/// full [`BeltTrajectory`] at every sample (of which a fit's runs have some fifty a step).
pub fn belt_positions(
    model: &BeltModel,
    run: &BeltRun,
    settings: &Settings,
) -> Result<(Vec<f64>, Vec<f64>), SimError> {
    struct Positions {
        r: f64,
        x: Vec<f64>,
        phi: Vec<f64>,
    }
    impl Observer<{ belt::DIM }, belt::Mode> for Positions {
        fn sample(&mut self, x: &[f64; belt::DIM], _: &belt::Mode) {
            self.x.push(x[belt::X]);
            self.phi.push(x[belt::Y] / self.r);
        }
        fn sample_step(&mut self, s: &rk::Step<{ belt::DIM }>, theta: f64, _: f64, _: &belt::Mode) {
            self.x.push(s.dense_component(theta, belt::X));
            self.phi.push(s.dense_component(theta, belt::Y) / self.r);
        }
    }
    let (sys, x0, grid) = belt_start(model, run);
    let n = run.rate.map_or(0, |r| (run.duration * r) as usize + 2);
    let mut rec = Positions { r: model.rig.r, x: Vec::with_capacity(n), phi: Vec::with_capacity(n) };
    hybrid::run(&sys, x0, run.t0 + run.duration, grid, settings, &mut rec)?;
    Ok((rec.x, rec.phi))
}

/// A driven-mass run: position, velocity, drive force, friction force, phase.
#[derive(Clone, Debug, Default)]
pub struct DrivenTrajectory {
    pub t: Vec<f64>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub u: Vec<f64>,
    pub f: Vec<f64>,
    pub mode: Vec<i8>,
    pub switches: Vec<Switch>,
    pub stats: Stats,
}

struct DrivenRecorder<'a, P: FnMut(f64)> {
    sys: &'a driven::DrivenSystem,
    out: DrivenTrajectory,
    progress: P,
}

impl<P: FnMut(f64)> Observer<{ driven::DIM }, belt::Phase> for DrivenRecorder<'_, P> {
    fn sample(&mut self, x: &[f64; driven::DIM], phase: &belt::Phase) {
        let o = &mut self.out;
        o.t.push(x[driven::T]);
        o.q.push(x[driven::Q]);
        o.qd.push(x[driven::QD]);
        o.u.push(self.sys.drive.eval(x[driven::T]).0);
        o.f.push(self.sys.friction(*phase, x));
        o.mode.push(phase.code());
    }
    fn switched(&mut self, x: &[f64; driven::DIM], from: &belt::Phase, to: &belt::Phase) {
        self.out.switches.push(Switch {
            t: x[driven::T],
            from: from.code(),
            to: to.code(),
            x: x[driven::Q],
            phi: 0.0,
            w: 0.0,
            f: self.sys.friction(*from, x),
        });
    }
    fn progress(&mut self, t: f64) {
        (self.progress)(t)
    }
}

/// What to run on the driven mass: time span, output rate, initial position (at rest).
#[derive(Clone, Debug)]
pub struct DrivenRun {
    pub t0: f64,
    pub duration: f64,
    pub rate: Option<f64>,
    pub q0: f64,
}

/// Simulate the driven-mass rig from rest under `drive`.
pub fn simulate_driven(
    model: &DrivenModel,
    drive: driven::Drive,
    run: &DrivenRun,
    settings: &Settings,
    progress: impl FnMut(f64),
) -> Result<DrivenTrajectory, SimError> {
    let DrivenRun { t0, duration, rate, q0 } = *run;
    let sys = driven::DrivenSystem::new(model.clone(), drive);
    let mut x0 = [0.0; driven::DIM];
    x0[driven::T] = t0;
    x0[driven::Q] = q0;
    let grid = rate.map(|r| Grid { t0, dt: 1.0 / r });
    let mut rec = DrivenRecorder { sys: &sys, out: DrivenTrajectory::default(), progress };
    let stats = hybrid::run(&sys, x0, t0 + duration, grid, settings, &mut rec)?;
    rec.out.stats = stats;
    Ok(rec.out)
}

/// A closed-loop run sampled at the controller's instants.
#[derive(Clone, Debug, Default)]
pub struct LoopRun {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    /// The force the controller applied from each sample to the next.
    pub u: Vec<f64>,
    pub stats: Stats,
}

/// The last state an output grid reached.
struct Last<const N: usize>(Option<[f64; N]>);

impl<const N: usize, M> Observer<N, M> for Last<N> {
    fn sample(&mut self, x: &[f64; N], _mode: &M) {
        self.0 = Some(*x);
    }
}

/// Simulate the mass under the sampled controller `lp` over its whole reference, from
/// `q0` and `qd0`: each sample period is a run of its own under the force held, so
/// every stick and slip inside it is switched exactly.
pub fn simulate_closed_loop(
    model: &DrivenModel,
    lp: &driven::Loop,
    q0: f64,
    qd0: f64,
    settings: &Settings,
) -> Result<LoopRun, SimError> {
    let n = lp.reference.len();
    let mut out = LoopRun { q: Vec::with_capacity(n), qd: Vec::with_capacity(n), ..Default::default() };
    let mut x = [0.0; driven::DIM];
    x[driven::T] = lp.t0;
    (x[driven::Q], x[driven::QD]) = (q0, qd0);
    for k in 0..n {
        out.q.push(x[driven::Q]);
        out.qd.push(x[driven::QD]);
        let u = lp.force(k, &out.q);
        out.u.push(u);
        if k + 1 == n {
            break;
        }
        let sys = driven::DrivenSystem::new(model.clone(), driven::Drive::Constant(u));
        let t_end = lp.t0 + (k + 1) as f64 * lp.dt;
        let mut last = Last(None);
        let stats = hybrid::run(&sys, x, t_end, Some(Grid { t0: t_end, dt: lp.dt }), settings, &mut last)?;
        out.stats.add(&stats);
        x = last.0.ok_or_else(|| SimError {
            t: t_end,
            state: format!("q = {:.6e} m, q' = {:.6e} m/s", x[driven::Q], x[driven::QD]),
            message: "the run did not reach the next controller sample".into(),
        })?;
        x[driven::T] = t_end;
    }
    Ok(out)
}
