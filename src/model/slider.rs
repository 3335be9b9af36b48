//! The spring-block slider (docs/MODEL.md, the spring-block slider): a slider of mass m
//! pulled through a spring k whose far end moves at the drive speed V over a fixed
//! track, normal force N. In slip `m x'' = k (V t - x) - sgn(v) N mu_k(|v|)`; in stick
//! the slider holds while `|k (V t - x)| <= N mu_s` and breaks away when the spring
//! force reaches it. Friction is written as a coefficient (force over N), as the spring
//! force of the recordings is.

use serde::{Deserialize, Serialize};

/// Standard gravity [m/s^2]: the normal force is the weight `m G` unless a rig says N.
pub const G: f64 = 9.81;

/// The rig's constants.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SliderRig {
    /// Slider mass [kg].
    pub m: f64,
    /// Spring stiffness [N/m].
    pub k: f64,
    /// Drive speed [m/s]: the spring's far end moves at V (the sign is the direction).
    #[serde(rename = "V")]
    pub v_drive: f64,
    /// Normal force [N]; absent: the slider's weight m g.
    #[serde(rename = "N", default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<f64>,
}

impl SliderRig {
    /// The normal force N [N].
    pub fn n(&self) -> f64 {
        self.normal.unwrap_or(self.m * G)
    }
    /// Angular frequency of the slider on its spring, sqrt(k/m) [rad/s].
    pub fn omega(&self) -> f64 {
        (self.k / self.m).sqrt()
    }
    /// Period of the slider on its spring [s]: a slip lasts about half of it.
    pub fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.omega()
    }
    /// The rate at which the spring force over N grows while the slider sticks, k V / N [1/s].
    pub fn loading_rate(&self) -> f64 {
        self.k * self.v_drive / self.n()
    }
    /// The spring's extension per unit of the force coefficient, N / k [m].
    pub fn compliance(&self) -> f64 {
        self.n() / self.k
    }
}

/// The kinetic law `mu_k(|v|)` over the speeds reached; each form is chosen by the data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum KineticLaw {
    /// `mu_k - gamma |v|`: linear weakening, the case with a closed-form cycle.
    Linear { mu_k: f64, gamma: f64 },
    /// `mu_c + dmu exp(-|v| / v_s)`: a Stribeck form, weakening from `mu_c + dmu` at rest
    /// to `mu_c` over the speed `v_s`.
    Stribeck { mu_c: f64, dmu: f64, v_s: f64 },
    /// `mu_r - b ln(1 + |v| / v_c)`: a rate law, weakening by `b` per e-fold of speed
    /// above `v_c` (the steady state of rate-and-state friction, regular at rest).
    Rate { mu_r: f64, b: f64, v_c: f64 },
}

impl KineticLaw {
    /// The law named `name` with the parameters `p` (in [`KineticLaw::params`] order).
    pub fn from_params(name: &str, p: &[f64]) -> Option<KineticLaw> {
        Some(match (name, p) {
            ("linear", [mu_k, gamma]) => KineticLaw::Linear { mu_k: *mu_k, gamma: *gamma },
            ("stribeck", [mu_c, dmu, v_s]) => KineticLaw::Stribeck { mu_c: *mu_c, dmu: *dmu, v_s: *v_s },
            ("rate", [mu_r, b, v_c]) => KineticLaw::Rate { mu_r: *mu_r, b: *b, v_c: *v_c },
            _ => return None,
        })
    }
    pub fn name(&self) -> &'static str {
        match self {
            KineticLaw::Linear { .. } => "linear",
            KineticLaw::Stribeck { .. } => "stribeck",
            KineticLaw::Rate { .. } => "rate",
        }
    }
    /// Parameter names, as in model files.
    pub fn names(&self) -> &'static [&'static str] {
        match self {
            KineticLaw::Linear { .. } => &["mu_k", "gamma"],
            KineticLaw::Stribeck { .. } => &["mu_c", "dmu", "v_s"],
            KineticLaw::Rate { .. } => &["mu_r", "b", "v_c"],
        }
    }
    pub fn params(&self) -> Vec<f64> {
        match *self {
            KineticLaw::Linear { mu_k, gamma } => vec![mu_k, gamma],
            KineticLaw::Stribeck { mu_c, dmu, v_s } => vec![mu_c, dmu, v_s],
            KineticLaw::Rate { mu_r, b, v_c } => vec![mu_r, b, v_c],
        }
    }
    /// `mu_k` at the speed `u = |v|`.
    pub fn eval(&self, u: f64) -> f64 {
        match *self {
            KineticLaw::Linear { mu_k, gamma } => mu_k - gamma * u,
            KineticLaw::Stribeck { mu_c, dmu, v_s } => mu_c + dmu * (-u / v_s).exp(),
            KineticLaw::Rate { mu_r, b, v_c } => mu_r - b * (u / v_c).ln_1p(),
        }
    }
    /// `d mu_k / du` at the speed `u`: negative where the law weakens.
    pub fn slope(&self, u: f64) -> f64 {
        match *self {
            KineticLaw::Linear { gamma, .. } => -gamma,
            KineticLaw::Stribeck { dmu, v_s, .. } => -dmu / v_s * (-u / v_s).exp(),
            KineticLaw::Rate { b, v_c, .. } => -b / (v_c + u),
        }
    }
    /// The same law moved by `d` at every speed (a slip over a patch of track whose
    /// kinetic friction differs by `d`).
    pub fn shifted(&self, d: f64) -> KineticLaw {
        let mut p = self.params();
        p[0] += d;
        KineticLaw::from_params(self.name(), &p).expect("the same form")
    }
    /// Each parameter's unit.
    pub fn units(&self) -> &'static [&'static str] {
        match self {
            KineticLaw::Linear { .. } => &["1", "s/m"],
            KineticLaw::Stribeck { .. } => &["1", "1", "m/s"],
            KineticLaw::Rate { .. } => &["1", "1", "m/s"],
        }
    }
    /// The law as an equation with its numbers.
    pub fn equation(&self) -> String {
        // "a - b x" with the sign of b folded in, so a strengthening law reads "+".
        let term =
            |b: f64, what: String| format!("{} {:.5} {what}", if b >= 0.0 { "-" } else { "+" }, b.abs());
        match *self {
            KineticLaw::Linear { mu_k, gamma } => {
                format!("mu_k(v) = {mu_k:.5} {}", term(gamma, "|v| [s/m]".into()))
            }
            KineticLaw::Stribeck { mu_c, dmu, v_s } => {
                format!("mu_k(v) = {mu_c:.5} {} ", term(-dmu, format!("exp(-|v| / {v_s:.4e} m/s)")))
                    .trim_end()
                    .to_string()
            }
            KineticLaw::Rate { mu_r, b, v_c } => {
                format!("mu_k(v) = {mu_r:.5} {}", term(b, format!("ln(1 + |v| / {v_c:.4e} m/s)")))
            }
        }
    }
}

/// The static friction: the breakaway level, how it scatters from one stick phase to
/// the next (a track that is not uniform), and its growth with the time of stick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticFriction {
    /// Mean breakaway coefficient (after a stick of no length where `aging` is on).
    pub mu_s: f64,
    /// Standard deviation of the breakaway coefficient between stick phases.
    #[serde(default)]
    pub spread: f64,
}

/// Aging: the static friction grows with the time of stick `t`,
/// `mu_s(t) = mu_s + beta ln(1 + t / tau)` (Dieterich's law; paper on paper ages).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aging {
    pub beta: f64,
    /// [s]
    pub tau: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SliderEffects {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aging: Option<Aging>,
}

/// A spring-block slider model: rig, kinetic law, static friction and effects.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SliderModel {
    pub rig: SliderRig,
    pub kinetic: KineticLaw,
    #[serde(rename = "static")]
    pub static_friction: StaticFriction,
    /// Standard deviation of the kinetic law's level from one slip to the next (the
    /// track's patches differ in kinetic friction too).
    #[serde(default, skip_serializing_if = "is_default")]
    pub kinetic_spread: f64,
    /// Correlation of a slip's kinetic offset with the breakaway's scatter before it
    /// (a patch of the track that holds harder also drags harder).
    #[serde(default, skip_serializing_if = "is_default")]
    pub kinetic_correlation: f64,
    #[serde(default, skip_serializing_if = "is_default")]
    pub effects: SliderEffects,
}

fn is_default<T: Default + PartialEq>(t: &T) -> bool {
    *t == T::default()
}

impl SliderModel {
    /// The breakaway coefficient of a stick phase whose drawn scatter is `z` (in
    /// standard deviations), after `t` of stick. Never below the kinetic law at rest: a
    /// slider cannot break away at a force that would not move it.
    pub fn breakaway(&self, z: f64, t: f64) -> f64 {
        let s = &self.static_friction;
        let aged = match &self.effects.aging {
            Some(a) => a.beta * (t / a.tau).ln_1p(),
            None => 0.0,
        };
        s.mu_s + s.spread * z + aged
    }
    /// `d mu_s / dt` after `t` of stick.
    pub fn breakaway_rate(&self, t: f64) -> f64 {
        match &self.effects.aging {
            Some(a) => a.beta / (a.tau + t),
            None => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_law_slope_is_the_derivative_of_its_value() {
        let laws = [
            KineticLaw::Linear { mu_k: 0.3, gamma: 2.0 },
            KineticLaw::Stribeck { mu_c: 0.25, dmu: 0.08, v_s: 2e-3 },
            KineticLaw::Rate { mu_r: 0.33, b: 0.01, v_c: 1e-4 },
        ];
        for law in laws {
            for u in [1e-5, 1e-3, 5e-3] {
                let h = 1e-4 * u;
                let fd = (law.eval(u + h) - law.eval(u - h)) / (2.0 * h);
                assert!((fd - law.slope(u)).abs() <= 1e-6 * law.slope(u).abs(), "{law:?} at {u}");
            }
            let back = KineticLaw::from_params(law.name(), &law.params()).unwrap();
            assert_eq!(back, law);
        }
    }
}
