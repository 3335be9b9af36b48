//! The driven-mass rig of docs/MODEL.md (the driven-mass rig), `M q'' = u(t) - F_f(q') - offset`, as a hybrid
//! system driven by a force signal.
//!
//! State: 0 t, 1 q, 2 q', 3 W_f (work done by friction). The mass sticks while the net
//! drive `u - offset` lies within the static friction levels; its phases mirror the
//! belt rig's with the guide at rest (`v_rel = q'`).

use super::belt::Phase;
use super::hybrid::HybridSystem;
use crate::model::{DrivenModel, SineDrive};

pub const T: usize = 0;
pub const Q: usize = 1;
pub const QD: usize = 2;
pub const WF: usize = 3;
pub const DIM: usize = 4;

/// A drive force as a function of time.
#[derive(Clone, Debug)]
pub enum Drive {
    Sine(SineDrive),
    /// A force held constant (one sample period of a digital controller).
    Constant(f64),
    /// Samples `u[k]` at `t0 + k dt`, linearly interpolated, held beyond the ends.
    Samples {
        t0: f64,
        dt: f64,
        u: Vec<f64>,
    },
}

impl Drive {
    /// u(t) and du/dt.
    pub fn eval(&self, t: f64) -> (f64, f64) {
        match self {
            Drive::Sine(s) => {
                let om = 2.0 * std::f64::consts::PI * s.frequency;
                let (sn, cs) = (om * t).sin_cos();
                (s.bias + s.amplitude * sn, s.amplitude * om * cs)
            }
            Drive::Constant(u) => (*u, 0.0),
            Drive::Samples { t0, dt, u } => {
                let p = (t - t0) / dt;
                if u.len() < 2 || p <= 0.0 {
                    return (u.first().copied().unwrap_or(0.0), 0.0);
                }
                let k = (p.floor() as usize).min(u.len() - 2);
                if p >= (u.len() - 1) as f64 {
                    return (u[u.len() - 1], 0.0);
                }
                let a = p - k as f64;
                (u[k] + a * (u[k + 1] - u[k]), (u[k + 1] - u[k]) / dt)
            }
        }
    }
}

/// A sampled position loop around the mass (the EMPS benchmark's controller): at each
/// sample `k`, `c = sat(kv (kp (reference[k] - q[k]) - q'[k]), limit)` with `q'` the
/// difference over one sample of the position averaged over two, and the force
/// `u = gain c + bias + added[k]` held until the next sample: `added` a recorded force
/// the controller does not make, applied after its saturation.
#[derive(Clone, Debug)]
pub struct Loop<'a> {
    pub kp: f64,
    pub kv: f64,
    pub limit: f64,
    pub gain: f64,
    pub bias: f64,
    pub reference: &'a [f64],
    pub added: Option<&'a [f64]>,
    pub t0: f64,
    pub dt: f64,
}

impl<'a> Loop<'a> {
    /// The loop of a driven-mass rig file's `[controller]` (its output through the drive
    /// channel's scale and offset) on `reference`, with `added` applied after the
    /// saturation, sampled from `t0` every `dt`; `None` without a controller.
    pub fn of_rig(
        rig: &crate::io::driven::DrivenRigFile,
        reference: &'a [f64],
        added: Option<&'a [f64]>,
        t0: f64,
        dt: f64,
    ) -> Option<Loop<'a>> {
        let c = rig.controller.as_ref()?;
        let u = &rig.channels.u;
        Some(Loop {
            kp: c.kp,
            kv: c.kv,
            limit: c.limit,
            gain: u.scale,
            bias: u.offset,
            reference,
            added,
            t0,
            dt,
        })
    }

    /// The force at sample `k` from the positions sampled so far (`q[..=k]`; before the
    /// first sample the position is taken as constant).
    pub fn force(&self, k: usize, q: &[f64]) -> f64 {
        let at = |i: isize| q[i.max(0) as usize];
        let k = k as isize;
        let avg = |i: isize| 0.5 * (at(i) + at(i - 1));
        let qd = (avg(k) - avg(k - 1)) / self.dt;
        let c = self.kv * (self.kp * (self.reference[k as usize] - at(k)) - qd);
        let added = self.added.and_then(|a| a.get(k as usize)).copied().unwrap_or(0.0);
        self.gain * c.clamp(-self.limit, self.limit) + self.bias + added
    }
}

pub struct DrivenSystem {
    pub model: DrivenModel,
    pub drive: Drive,
    f_scale: f64,
}

impl DrivenSystem {
    pub fn new(model: DrivenModel, drive: Drive) -> Self {
        // Forces scale with the static friction or, without friction, with the drive.
        let drive_scale = match &drive {
            Drive::Sine(s) => s.amplitude.abs() + s.bias.abs(),
            Drive::Constant(u) => u.abs(),
            Drive::Samples { u, .. } => u.iter().fold(0.0f64, |a, b| a.max(b.abs())),
        };
        let f_scale = model
            .friction_terms(1.0, 0.0)
            .0
            .max(model.friction_terms(-1.0, 0.0).0)
            .max(drive_scale)
            .max(f64::MIN_POSITIVE);
        DrivenSystem { model, drive, f_scale }
    }

    /// Friction force on the mass (opposing motion) in `phase`; in stick, the force
    /// that holds it.
    pub fn friction(&self, phase: Phase, x: &[f64; DIM]) -> f64 {
        match phase {
            Phase::Stick => self.drive.eval(x[T]).0 - self.model.friction.offset,
            p => {
                let sign = p.code() as f64;
                let (fc, fv) = self.model.friction_terms(sign, sign * x[QD]);
                sign * fc + fv * x[QD]
            }
        }
    }

    fn static_levels(&self) -> (f64, f64) {
        (self.model.friction_terms(1.0, 0.0).0, self.model.friction_terms(-1.0, 0.0).0)
    }

    /// As `BeltSystem::classify_at_rest`: value first, then rate on a limit, and after
    /// repeated switchings at one instant a closed interval where stick wins.
    fn classify(&self, x: &[f64; DIM], chatter: u32) -> Phase {
        let (u, du) = self.drive.eval(x[T]);
        let net = u - self.model.friction.offset;
        let (sp, sn) = self.static_levels();
        let settle = chatter >= 3;
        let eps = if settle { 1e-9 } else { 1e-13 } * self.f_scale;
        if net > sp + eps || (!settle && net >= sp - eps && du > 0.0) {
            Phase::SlipPos
        } else if net < -sn - eps || (!settle && net <= -sn + eps && du < 0.0) {
            Phase::SlipNeg
        } else {
            Phase::Stick
        }
    }
}

impl HybridSystem<DIM> for DrivenSystem {
    type Mode = Phase;

    fn rhs(&self, phase: &Phase, x: &[f64; DIM], dx: &mut [f64; DIM]) {
        let (u, _) = self.drive.eval(x[T]);
        let f = self.friction(*phase, x);
        dx[T] = 1.0;
        if *phase == Phase::Stick {
            dx[Q] = 0.0;
            dx[QD] = 0.0;
            dx[WF] = 0.0;
        } else {
            dx[Q] = x[QD];
            dx[QD] = (u - f - self.model.friction.offset) / self.model.rig.big_m;
            dx[WF] = -f * x[QD];
        }
    }

    /// A recorded drive is linear between samples: steps end on them.
    fn next_break(&self, t: f64) -> f64 {
        match &self.drive {
            Drive::Sine(_) | Drive::Constant(_) => f64::INFINITY,
            Drive::Samples { t0, dt, .. } => {
                let k = ((t - t0) / dt).floor() + 1.0;
                let tb = t0 + k * dt;
                if tb <= t + 1e-9 * dt {
                    tb + dt
                } else {
                    tb
                }
            }
        }
    }

    /// A sine drive's steps span at most an eighth of its period: the drive's rate then
    /// changes sign at most once within a step, so a stick limit that the drive touches
    /// only briefly shows as an interior minimum and cannot be stepped over.
    fn h_max(&self) -> f64 {
        match &self.drive {
            Drive::Sine(s) if s.frequency > 0.0 && s.amplitude != 0.0 => 0.125 / s.frequency,
            _ => f64::INFINITY,
        }
    }

    fn n_events(&self, phase: &Phase) -> usize {
        if *phase == Phase::Stick {
            2
        } else {
            1
        }
    }

    fn event(&self, phase: &Phase, k: usize, x: &[f64; DIM]) -> f64 {
        match phase {
            Phase::Stick => {
                let net = self.drive.eval(x[T]).0 - self.model.friction.offset;
                let (sp, sn) = self.static_levels();
                if k == 0 {
                    sp - net
                } else {
                    net + sn
                }
            }
            p => p.code() as f64 * x[QD],
        }
    }

    fn event_rate(&self, phase: &Phase, k: usize, x: &[f64; DIM], dx: &[f64; DIM]) -> f64 {
        match phase {
            Phase::Stick => {
                let du = self.drive.eval(x[T]).1;
                if k == 0 {
                    -du
                } else {
                    du
                }
            }
            p => p.code() as f64 * dx[QD],
        }
    }

    fn event_tol(&self, phase: &Phase, _k: usize) -> f64 {
        match phase {
            Phase::Stick => 1e-12 * self.f_scale,
            _ => 1e-12 * self.scales()[QD],
        }
    }

    fn switch(&self, phase: &Phase, k: usize, x: &mut [f64; DIM], chatter: u32) -> Phase {
        match phase {
            Phase::Stick if k == 0 => Phase::SlipPos,
            Phase::Stick => Phase::SlipNeg,
            _ => {
                x[QD] = 0.0;
                self.classify(x, chatter)
            }
        }
    }

    fn initial_mode(&self, x: &mut [f64; DIM]) -> Phase {
        if x[QD] > 0.0 {
            Phase::SlipPos
        } else if x[QD] < 0.0 {
            Phase::SlipNeg
        } else {
            self.classify(x, 0)
        }
    }

    fn scales(&self) -> [f64; DIM] {
        let m = &self.model;
        // Time scale: the viscous time M / Fv, or 1 s without viscous friction.
        let tau = if m.friction.fv > 0.0 { m.rig.big_m / m.friction.fv } else { 1.0 };
        let vel = self.f_scale / m.friction.fv.max(m.rig.big_m / tau);
        [tau, vel * tau, vel, self.f_scale * vel * tau]
    }

    fn describe(&self, phase: &Phase, x: &[f64; DIM]) -> String {
        format!(
            "{:?}, q = {:.6e} m, q' = {:.6e} m/s, u = {:.6e} N",
            phase,
            x[Q],
            x[QD],
            self.drive.eval(x[T]).0
        )
    }
}
