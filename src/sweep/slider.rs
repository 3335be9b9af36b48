//! The spring-block slider as a sweep sees it: q is the spring force over N, the
//! quantity its recordings hold. The map is of the mean track: the scatter of the
//! breakaway and kinetic levels from one stick phase to the next is left out, so that
//! an attractor can repeat.

use super::linear::{self, Layout, Steady};
use super::{record, Rig, Trace};
use crate::error::SimError;
use crate::model::slider::SliderModel;
use crate::model::with_constant;
use crate::sim::slider::{Levels, Phase, SliderSystem, DIM};
use crate::sim::Settings;

/// Samples per period of the slider on its spring.
const SAMPLES_PER_PERIOD: f64 = 100.0;

/// A slider at one operating point.
#[derive(Clone, Debug)]
pub struct SliderPoint {
    model: SliderModel,
    pub settings: Settings,
}

/// Where a run ended: its state, the spring force over N there, and its phase.
#[derive(Clone, Debug)]
pub struct SliderState {
    x: [f64; DIM],
    force: f64,
    phase: Option<Phase>,
}

impl SliderPoint {
    /// The model's mean track (scatter left out).
    pub fn new(model: &SliderModel, settings: Settings) -> Self {
        let mut model = model.clone();
        model.static_friction.spread = 0.0;
        model.kinetic_spread = 0.0;
        SliderPoint { model, settings }
    }
    fn system(&self) -> SliderSystem {
        SliderSystem::new(self.model.clone(), Levels::Drawn { seed: 0 })
    }
}

impl Rig for SliderPoint {
    type State = SliderState;

    fn set(&mut self, name: &str, value: f64) -> Result<(), String> {
        match name {
            "N" => self.model.rig.normal = Some(value),
            _ => self.model = with_constant(&self.model, name, value)?,
        }
        Ok(())
    }

    /// At rest with the spring relaxed.
    fn start(&self) -> SliderState {
        SliderState { x: [0.0; DIM], force: 0.0, phase: None }
    }

    /// The same spring force and speed on this point's rig.
    fn carry(&self, end: &SliderState) -> SliderState {
        let r = &self.model.rig;
        let mut x = end.x;
        x[1] = r.v_drive * x[0] - end.force * r.compliance();
        SliderState { x, force: end.force, phase: end.phase }
    }

    fn run(&self, from: &SliderState, duration: f64) -> Result<(Trace, SliderState), SimError> {
        let sys = self.system();
        let r = &self.model.rig;
        let dt = r.period() / SAMPLES_PER_PERIOD;
        let section = |x: &[f64; DIM]| (sys.spring(x), (r.v_drive - x[2]) / r.compliance());
        let stuck = |p: &Phase| matches!(p, Phase::Stick { .. });
        let (trace, end) = record(&sys, (from.x, from.phase), duration, dt, &self.settings, section, stuck)?;
        let force = sys.spring(&end.x);
        Ok((trace, SliderState { x: end.x, force, phase: Some(end.mode) }))
    }

    fn time_scale(&self) -> f64 {
        self.model.rig.period()
    }

    fn q_scale(&self) -> f64 {
        self.model.static_friction.mu_s.abs().max(1e-3)
    }

    fn coordinate(&self) -> (&'static str, &'static str) {
        ("spring force / N", "1")
    }

    /// Sliding at the drive speed: the spring force balances the kinetic law at V.
    fn steady(&self) -> Result<Steady, String> {
        let r = &self.model.rig;
        let v = r.v_drive;
        if v == 0.0 {
            return Err("at V = 0 there is no sliding".into());
        }
        let sys = self.system();
        let mu = self.model.kinetic.eval(v.abs());
        let z = [0.0, -v.signum() * mu * r.compliance(), v];
        let phase = Phase::Slip { sign: if v > 0.0 { 1 } else { -1 }, n: 0 };
        let layout = Layout { unknowns: &[1], balance: &[2], flow: &[1, 2] };
        let (eq, j) = linear::linearize(&sys, &phase, z, &layout)?;
        Ok(Steady {
            state: vec![("spring force / N", sys.spring(&eq))],
            slope: self.model.kinetic.slope(v.abs()),
            eigenvalues: linear::eigenvalues(j),
            note: None,
        })
    }
}
