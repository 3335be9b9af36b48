//! The belt rig as a sweep sees it: the model with its belt speed, run on from where
//! it stopped, q the block's position x.

use super::linear::{self, Layout, Steady};
use super::{record, Rig, Trace};
use crate::error::SimError;
use crate::model::{with_constant, BeltModel, Initial};
use crate::sim::belt::{self as bs, BeltSystem, Mode, Phase};
use crate::sim::Settings;

/// Samples per period of the rig's fastest mode: the Hermite extrema of the cycles are
/// then exact to a few 1e-8 of the amplitude (the interpolant errs by h^4 / 384 q'''').
const SAMPLES_PER_PERIOD: f64 = 100.0;

/// A belt rig at one operating point.
#[derive(Clone, Debug)]
pub struct BeltPoint {
    pub model: BeltModel,
    pub v_b: f64,
    /// The first point's start.
    pub initial: Initial,
    pub settings: Settings,
}

/// The state and mode a run ended in.
#[derive(Clone, Debug)]
pub struct BeltState {
    x: [f64; bs::DIM],
    mode: Option<Mode>,
}

impl BeltPoint {
    fn system(&self) -> BeltSystem {
        let mut sys = BeltSystem::new(self.model.clone(), self.v_b);
        sys.stuck_for = self.initial.stuck_for.max(0.0);
        sys
    }
}

impl Rig for BeltPoint {
    type State = BeltState;

    fn set(&mut self, name: &str, value: f64) -> Result<(), String> {
        match name {
            "v_b" => self.v_b = value,
            // The angle body's mass at the legs, M = J / r^2.
            "M" => self.model.rig.j = value * self.model.rig.r * self.model.rig.r,
            _ => self.model = with_constant(&self.model, name, value)?,
        }
        Ok(())
    }

    fn start(&self) -> BeltState {
        let i = &self.initial;
        let mut x = [0.0; bs::DIM];
        x[bs::X] = i.x;
        x[bs::V] = i.v;
        x[bs::Y] = i.phi * self.model.rig.r;
        x[bs::W] = i.w;
        x[bs::S] = i.s;
        BeltState { x, mode: None }
    }

    fn carry(&self, end: &BeltState) -> BeltState {
        let sys = self.system();
        let mut x = end.x;
        let vb = sys.belt(x[bs::T]).0;
        let mode = match end.mode {
            Some(m) if m.phase == Phase::Stick => {
                x[bs::V] = vb;
                Some(m)
            }
            Some(m) if m.phase.sign() * (x[bs::V] - vb) > 0.0 => Some(sys.slip_mode(m.phase, &x, m.since)),
            _ => None,
        };
        BeltState { x, mode }
    }

    fn run(&self, from: &BeltState, duration: f64) -> Result<(Trace, BeltState), SimError> {
        let dt = 1.0 / (SAMPLES_PER_PERIOD * self.model.rig.fastest_frequency());
        let section = |x: &[f64; bs::DIM]| (x[bs::X], x[bs::V]);
        let stuck = |m: &Mode| m.phase == Phase::Stick;
        let (trace, end) =
            record(&self.system(), (from.x, from.mode), duration, dt, &self.settings, section, stuck)?;
        Ok((trace, BeltState { x: end.x, mode: Some(end.mode) }))
    }

    fn time_scale(&self) -> f64 {
        let r = &self.model.rig;
        let slow = ((r.k1 / (r.m + r.big_m())).min(r.k3 / r.big_m())).sqrt();
        2.0 * std::f64::consts::PI / slow
    }

    fn q_scale(&self) -> f64 {
        let r = &self.model.rig;
        self.model.branch(1.0, 0.0).max(self.model.branch(-1.0, 0.0)) / r.k1
    }

    fn coordinate(&self) -> (&'static str, &'static str) {
        ("x", "m")
    }

    fn steady(&self) -> Result<Steady, String> {
        if self.v_b == 0.0 {
            return Err("at v_b = 0 there is no sliding".into());
        }
        // A rippling belt has no equilibrium: its nominal speed is linearized. Fade has
        // run its course in the long run: the distance slid is taken as 50 s0.
        let mut model = self.model.clone();
        let note = model
            .effects
            .belt_speed_ripple
            .take()
            .map(|_| "belt_speed_ripple left out: the belt at its nominal speed".to_string());
        let mut z = [0.0; bs::DIM];
        if let Some(f) = &model.effects.fade {
            z[bs::S] = 50.0 * f.s0;
        }
        let sys = BeltSystem::new(model.clone(), self.v_b);
        let phase = if self.v_b > 0.0 { Phase::SlipNeg } else { Phase::SlipPos };
        let memory = model.effects.frictional_memory.is_some();
        let u = self.v_b.abs();
        let (t, slope) = model.branch_slope(phase.sign(), u);
        let fade = sys.fade(z[bs::S]);
        z[bs::TM] = t * fade;
        let mode = sys.slip_mode(phase, &z, 0.0);
        let (unknowns, balance, flow): (&[usize], &[usize], &[usize]) = if memory {
            (&[bs::X, bs::Y, bs::TM], &[bs::V, bs::W, bs::TM], &[bs::X, bs::V, bs::Y, bs::W, bs::TM])
        } else {
            (&[bs::X, bs::Y], &[bs::V, bs::W], &[bs::X, bs::V, bs::Y, bs::W])
        };
        let (eq, j) = linear::linearize(&sys, &mode, z, &Layout { unknowns, balance, flow })?;
        let lifted = sys.slip_mode(phase, &eq, 0.0).lifted;
        let note = match (note, lifted) {
            (n, false) => n,
            (n, true) => Some(n.map_or(String::new(), |n| n + "; ") + "the contact has lifted off"),
        };
        Ok(Steady {
            state: vec![("x", eq[bs::X]), ("phi", eq[bs::Y] / model.rig.r)],
            slope: slope * fade,
            eigenvalues: linear::eigenvalues(j),
            note,
        })
    }
}
