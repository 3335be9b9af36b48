//! The spring-block slider as a hybrid system (stick, slip forward, slip backward) on
//! the engine of [`super::hybrid`]: a breakaway where the spring force reaches the
//! static friction, an arrest where the slip speed reaches zero, both landed on exactly
//! by Hénon's method.
//!
//! State `[t, x, v]`: time, the slider's position and speed, with x measured so that the
//! spring force is `k (V t - x)`. The breakaway level of each stick phase is
//! [`Levels`]: drawn from the model's scatter (a track that is not uniform, the same
//! draws on every machine), or given (the measured breakaways of a recording replayed),
//! or none after the first arrest (one slip simulated from a measured start).

use super::hybrid::HybridSystem;
use crate::model::slider::SliderModel;

pub const DIM: usize = 3;
const T: usize = 0;
const X: usize = 1;
const V: usize = 2;

/// The phase, with the count of stick phases before it (which breakaway level holds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Stuck since the time `since`, the `n`-th stick phase of the run.
    Stick { n: u32, since: f64 },
    /// Slipping in the direction `sign` (+1 or -1); `n` stick phases came before.
    Slip { sign: i8, n: u32 },
}

impl Phase {
    /// -1, 0 or +1: the direction of slip, 0 in stick.
    pub fn code(&self) -> i8 {
        match self {
            Phase::Stick { .. } => 0,
            Phase::Slip { sign, .. } => *sign,
        }
    }
}

/// Where each stick phase breaks away.
#[derive(Clone, Debug)]
pub enum Levels {
    /// The model's `mu_s` and `spread`, each phase's scatter a standard normal draw from
    /// this seed.
    Drawn { seed: u64 },
    /// The `n`-th phase breaks away at the `n`-th coefficient (as a recording did); past
    /// the last, it stays stuck.
    Given(Vec<f64>),
}

/// Separates the kinetic draws from the static ones of the same seed.
const KINETIC_STREAM: u64 = 0x005E_ED0F_4B1E;

pub struct SliderSystem {
    pub model: SliderModel,
    pub levels: Levels,
    n_force: f64,
}

impl SliderSystem {
    pub fn new(model: SliderModel, levels: Levels) -> Self {
        let n_force = model.rig.n();
        SliderSystem { model, levels, n_force }
    }

    /// The breakaway coefficient of stick phase `n` after `t` of stick, or none (stays stuck).
    pub fn level(&self, n: u32, t: f64) -> Option<f64> {
        let mu = match &self.levels {
            Levels::Drawn { seed } => self.model.breakaway(standard_normal(*seed, n), t),
            Levels::Given(l) => *l.get(n as usize)?,
        };
        Some(mu.max(self.model.kinetic.eval(0.0) + self.offset(n)))
    }

    /// The kinetic law's offset in the slip that follows stick phase `n`.
    pub fn offset(&self, n: u32) -> f64 {
        match &self.levels {
            Levels::Drawn { seed } if self.model.kinetic_spread > 0.0 => {
                let rho = self.model.kinetic_correlation.clamp(-1.0, 1.0);
                let z = rho * standard_normal(*seed, n)
                    + (1.0 - rho * rho).sqrt() * standard_normal(seed ^ KINETIC_STREAM, n);
                self.model.kinetic_spread * z
            }
            _ => 0.0,
        }
    }

    /// The spring force over N at `x`.
    pub fn spring(&self, x: &[f64; DIM]) -> f64 {
        self.model.rig.k * (self.model.rig.v_drive * x[T] - x[X]) / self.n_force
    }

    /// The phase at rest at `x` (`v = 0`): stick while the spring force is within the
    /// breakaway level `level`, else slip towards the spring. A slip ends on the arrest
    /// surface; after repeated switching at one instant stick wins (`chatter`).
    fn at_rest(&self, x: &[f64; DIM], n: u32, level: Option<f64>, chatter: u32) -> Phase {
        let s = self.spring(x);
        let held = match level {
            None => true,
            Some(mu) => s.abs() <= mu * (1.0 + 1e-12) || chatter >= 3,
        };
        if held {
            Phase::Stick { n, since: x[T] }
        } else {
            Phase::Slip { sign: if s > 0.0 { 1 } else { -1 }, n }
        }
    }

    fn accel(&self, sign: i8, n: u32, x: &[f64; DIM]) -> f64 {
        let s = sign as f64;
        let mu = self.model.kinetic.eval(s * x[V]) + self.offset(n);
        self.n_force * (self.spring(x) - s * mu) / self.model.rig.m
    }
}

/// A standard normal number for stick phase `n` from `seed` (splitmix64 and Box-Muller):
/// the same on every machine, without a table.
pub fn standard_normal(seed: u64, n: u32) -> f64 {
    let mut z = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (n as u64).wrapping_add(1).wrapping_mul(0xD1B5_4A32_D192_ED03);
    let mut next = || {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut y = z;
        y = (y ^ (y >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        y = (y ^ (y >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        y ^= y >> 31;
        ((y >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let (u1, u2) = (next(), next());
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

impl HybridSystem<DIM> for SliderSystem {
    type Mode = Phase;

    fn rhs(&self, phase: &Phase, x: &[f64; DIM], dx: &mut [f64; DIM]) {
        dx[T] = 1.0;
        match phase {
            Phase::Stick { .. } => {
                dx[X] = 0.0;
                dx[V] = 0.0;
            }
            Phase::Slip { sign, n } => {
                dx[X] = x[V];
                dx[V] = self.accel(*sign, *n, x);
            }
        }
    }

    fn n_events(&self, phase: &Phase) -> usize {
        match phase {
            Phase::Stick { n, .. } if self.level(*n, 0.0).is_none() => 0,
            Phase::Stick { .. } => 2,
            Phase::Slip { .. } => 1,
        }
    }

    /// Stick: the breakaway level less the spring force, forward (0) and backward (1).
    /// Slip: the speed in the direction of slip.
    fn event(&self, phase: &Phase, k: usize, x: &[f64; DIM]) -> f64 {
        match phase {
            Phase::Stick { n, since } => {
                let mu = self.level(*n, x[T] - since).unwrap_or(f64::INFINITY);
                let s = self.spring(x);
                if k == 0 {
                    mu - s
                } else {
                    mu + s
                }
            }
            Phase::Slip { sign, .. } => *sign as f64 * x[V],
        }
    }

    fn event_rate(&self, phase: &Phase, k: usize, x: &[f64; DIM], dx: &[f64; DIM]) -> f64 {
        match phase {
            Phase::Stick { since, .. } => {
                let ds = self.model.rig.loading_rate();
                let dmu = self.model.breakaway_rate(x[T] - since);
                if k == 0 {
                    dmu - ds
                } else {
                    dmu + ds
                }
            }
            Phase::Slip { sign, .. } => *sign as f64 * dx[V],
        }
    }

    fn event_tol(&self, phase: &Phase, _k: usize) -> f64 {
        let s = self.scales();
        match phase {
            Phase::Stick { .. } => 1e-12 * self.model.static_friction.mu_s.abs().max(1e-3),
            Phase::Slip { .. } => 1e-12 * s[V],
        }
    }

    fn switch(&self, phase: &Phase, _k: usize, x: &mut [f64; DIM], chatter: u32) -> Phase {
        match *phase {
            Phase::Stick { n, .. } => {
                let s = self.spring(x);
                Phase::Slip { sign: if s > 0.0 { 1 } else { -1 }, n }
            }
            Phase::Slip { n, .. } => {
                x[V] = 0.0;
                self.at_rest(x, n + 1, self.level(n + 1, 0.0), chatter)
            }
        }
    }

    fn initial_mode(&self, x: &mut [f64; DIM]) -> Phase {
        if x[V] != 0.0 {
            Phase::Slip { sign: if x[V] > 0.0 { 1 } else { -1 }, n: 0 }
        } else {
            self.at_rest(x, 0, self.level(0, 0.0), 0)
        }
    }

    fn scales(&self) -> [f64; DIM] {
        let r = &self.model.rig;
        let mu = self.model.static_friction.mu_s.abs().max(1e-3);
        let x = mu * r.compliance();
        [r.period(), x, x * r.omega()]
    }

    fn describe(&self, phase: &Phase, x: &[f64; DIM]) -> String {
        format!(
            "{} at t = {:.9e} s, x = {:.6e} m, v = {:.6e} m/s, spring force / N = {:.6}",
            match phase {
                Phase::Stick { .. } => "stick",
                Phase::Slip { .. } => "slip",
            },
            x[T],
            x[X],
            x[V],
            self.spring(x)
        )
    }
}

/// A slider run sampled on a uniform grid: the spring force over N (what a recording
/// measures), position, speed and phase code; `switches` holds every breakaway and
/// arrest with the spring force over N there (`f`; `x` the position).
#[derive(Clone, Debug, Default)]
pub struct SliderTrajectory {
    pub t: Vec<f64>,
    pub f: Vec<f64>,
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    pub phase: Vec<i8>,
    pub switches: Vec<super::Switch>,
    pub stats: super::Stats,
}

/// What to run: time span, output rate, and the start (spring force over N and speed).
#[derive(Clone, Debug)]
pub struct SliderRun {
    pub t0: f64,
    pub duration: f64,
    /// Output samples per second; `None` records switchings only.
    pub rate: Option<f64>,
    pub f0: f64,
    pub v0: f64,
}

struct Recorder<'a> {
    sys: &'a SliderSystem,
    out: SliderTrajectory,
}

impl super::hybrid::Observer<DIM, Phase> for Recorder<'_> {
    fn sample(&mut self, x: &[f64; DIM], phase: &Phase) {
        let o = &mut self.out;
        o.t.push(x[T]);
        o.f.push(self.sys.spring(x));
        o.x.push(x[X]);
        o.v.push(x[V]);
        o.phase.push(phase.code());
    }
    fn switched(&mut self, x: &[f64; DIM], from: &Phase, to: &Phase) {
        self.out.switches.push(super::Switch {
            t: x[T],
            from: from.code(),
            to: to.code(),
            x: x[X],
            phi: 0.0,
            w: 0.0,
            f: self.sys.spring(x),
        });
    }
}

/// Simulate the slider with the breakaway levels `levels`.
pub fn simulate_slider(
    model: &SliderModel,
    levels: Levels,
    run: &SliderRun,
    settings: &super::Settings,
) -> Result<SliderTrajectory, crate::error::SimError> {
    let sys = SliderSystem::new(model.clone(), levels);
    let r = &model.rig;
    let x0 = [run.t0, r.v_drive * run.t0 - run.f0 * r.compliance(), run.v0];
    let grid = run.rate.map(|rate| super::hybrid::Grid { t0: run.t0, dt: 1.0 / rate });
    let mut rec = Recorder { sys: &sys, out: SliderTrajectory::default() };
    let stats = super::hybrid::run(&sys, x0, run.t0 + run.duration, grid, settings, &mut rec)?;
    rec.out.stats = stats;
    Ok(rec.out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_normal_draws_have_unit_variance() {
        let z: Vec<f64> = (0..20_000).map(|n| standard_normal(7, n)).collect();
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        let var = z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / z.len() as f64;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.04, "mean {mean}, var {var}");
        assert_ne!(standard_normal(7, 1), standard_normal(8, 1));
    }
}
