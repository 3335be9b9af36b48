//! The friction models of docs/MODEL.md as types, in SI units.
//!
//! A [`ModelFile`] is what `identify` exports and `simulate` reads: the rig, its
//! friction law, the effects of docs/MODEL.md (effects) that are switched on, and optionally the
//! settings of a simulation run. Field names are docs/MODEL.md's (`Ts_p`, `Tinf_n`, `mu0`).

pub mod paper;
pub mod slider;

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The unit of a friction or effect parameter, by its name in docs/MODEL.md ("1" for
/// a dimensionless one, "" for a name that is none of them).
pub fn unit(name: &str) -> &'static str {
    match name {
        "Ts_p" | "Tmin_p" | "Tinf_n" | "A1" | "A2" | "Tc" | "Ts" | "Fp" | "Fc" | "Fc_p" | "Fc_n" | "Fs"
        | "offset" => "N",
        "vmax_p" | "t1" | "t2" | "vs" | "v_s" | "v_c" => "m/s",
        "Fv" | "Fv_p" | "Fv_n" => "N s/m",
        "mu0" | "delta" | "g" | "d" | "eps" | "mu_s" | "spread" | "mu_k" | "mu_c" | "dmu" | "mu_r" | "b"
        | "beta" => "1",
        "gamma" => "s/m",
        "tau" => "s",
        "s0" => "m",
        "f" => "Hz",
        "psi" => "rad",
        "M" => "kg",
        _ => "",
    }
}

/// The constants of the 2-DOF belt rig (docs/MODEL.md, the belt rig).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltRig {
    /// Block mass [kg].
    pub m: f64,
    /// Angle-body moment of inertia about its pivot [kg m^2].
    #[serde(rename = "J")]
    pub j: f64,
    /// Arm of the angle body's legs [m]: `y = r phi`.
    pub r: f64,
    /// Spring from the block to the base [N/m].
    pub k1: f64,
    /// Spring between block and angle body [N/m].
    pub k2: f64,
    /// Spring pressing the block on the belt through the angle body [N/m].
    pub k3: f64,
    /// Damper between block and angle body [N s/m].
    #[serde(default)]
    pub c1: f64,
    /// Damper of the angle body [N s/m].
    #[serde(default)]
    pub c2: f64,
}

impl BeltRig {
    /// The normal-force change `dN = k3 y + c2 w` at the angle body's displacement `y`
    /// and velocity `w` (at the legs).
    pub fn dn(&self, y: f64, w: f64) -> f64 {
        self.k3 * y + self.c2 * w
    }

    /// The angle body's equivalent mass at the legs, `M = J / r^2`.
    pub fn big_m(&self) -> f64 {
        self.j / (self.r * self.r)
    }

    /// The faster of the two bodies' natural frequencies, each on its own springs [Hz]:
    /// the time scale a simulation of this rig has to resolve.
    pub fn fastest_frequency(&self) -> f64 {
        let block = (self.k1 + self.k2) / self.m;
        let angle = (self.k2 + self.k3) / self.big_m();
        block.max(angle).sqrt() / (2.0 * std::f64::consts::PI)
    }
}

/// The linear branch `T_+(u) = Ts_p - min(u, vmax_p) (Ts_p - Tmin_p) / vmax_p`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TPlus {
    #[serde(rename = "Ts_p")]
    pub ts_p: f64,
    #[serde(rename = "Tmin_p")]
    pub tmin_p: f64,
    pub vmax_p: f64,
}

impl TPlus {
    /// Branch magnitude at slip speed `u`.
    pub fn eval(&self, u: f64) -> f64 {
        self.value_slope(u).0
    }
    /// The magnitude at `u` and its slope in `u`: the line below `vmax_p` (extended for
    /// `u < 0`), `Tmin_p` from there on.
    pub fn value_slope(&self, u: f64) -> (f64, f64) {
        if u < self.vmax_p {
            self.line(u)
        } else {
            (self.tmin_p, 0.0)
        }
    }
    /// The line below `vmax_p` at any `u`, and its slope: the piece a simulation stays on
    /// up to the kink, so that its right-hand side is smooth across the switching surface.
    pub fn line(&self, u: f64) -> (f64, f64) {
        let slope = (self.ts_p - self.tmin_p) / self.vmax_p;
        (self.ts_p - slope * u, -slope)
    }
    /// The magnitude at `u >= 0` and its derivatives in (`Ts_p`, `Tmin_p`, `vmax_p`).
    pub fn gradient(&self, u: f64) -> (f64, [f64; 3]) {
        let (ts, tmin, vmax) = (self.ts_p, self.tmin_p, self.vmax_p);
        if u < vmax {
            (ts - u * (ts - tmin) / vmax, [1.0 - u / vmax, u / vmax, u * (ts - tmin) / (vmax * vmax)])
        } else {
            (tmin, [0.0, 1.0, 0.0])
        }
    }
}

/// The double-exponential branch `T_-(u) = Tinf_n + A1 exp(-u/t1) + A2 exp(-u/t2)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TMinus {
    #[serde(rename = "Tinf_n")]
    pub tinf_n: f64,
    #[serde(rename = "A1")]
    pub a1: f64,
    #[serde(rename = "A2")]
    pub a2: f64,
    pub t1: f64,
    pub t2: f64,
}

impl TMinus {
    pub fn eval(&self, u: f64) -> f64 {
        self.value_slope(u).0
    }
    /// The magnitude at `u` and its slope in `u` (analytic for any `u`).
    pub fn value_slope(&self, u: f64) -> (f64, f64) {
        let (e1, e2) = ((-u / self.t1).exp(), (-u / self.t2).exp());
        (self.tinf_n + self.a1 * e1 + self.a2 * e2, -self.a1 / self.t1 * e1 - self.a2 / self.t2 * e2)
    }
    /// The magnitude at `u` and its derivatives in (`Tinf_n`, `A1`, `A2`, `t1`, `t2`).
    pub fn gradient(&self, u: f64) -> (f64, [f64; 5]) {
        let (e1, e2) = ((-u / self.t1).exp(), (-u / self.t2).exp());
        let d = [1.0, e1, e2, self.a1 * e1 * u / (self.t1 * self.t1), self.a2 * e2 * u / (self.t2 * self.t2)];
        (self.tinf_n + self.a1 * e1 + self.a2 * e2, d)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltFriction {
    /// Nominal friction coefficient: the normal-force change `dN` adds `mu0 dN`.
    pub mu0: f64,
    pub t_plus: TPlus,
    pub t_minus: TMinus,
}

/// `stribeck`: the linear branch T+ replaced by `Tc + (Ts - Tc) exp(-(u/vs)^delta)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stribeck {
    #[serde(rename = "Tc")]
    pub tc: f64,
    #[serde(rename = "Ts")]
    pub ts: f64,
    pub vs: f64,
    pub delta: f64,
}

impl Stribeck {
    pub fn eval(&self, u: f64) -> f64 {
        self.tc + (self.ts - self.tc) * (-(u.abs() / self.vs).powf(self.delta)).exp()
    }
    /// The value at `u >= 0` and the slope there, one power and one exponential for
    /// both (the simulator asks for them at every stage of every step). The slope at
    /// `u = 0`, infinite for `delta < 1`, is taken at `1e-9 vs`.
    pub fn eval_slope(&self, u: f64) -> (f64, f64) {
        let ue = u.max(1e-9 * self.vs);
        let q = (ue / self.vs).powf(self.delta);
        let e = (-q).exp();
        let t = if u == ue { self.tc + (self.ts - self.tc) * e } else { self.eval(u) };
        (t, -(self.ts - self.tc) * e * self.delta * q / ue)
    }
}

/// `dwell_time`: static friction times `1 + g (1 - exp(-t_s / tau))`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DwellTime {
    pub g: f64,
    pub tau: f64,
}

/// `frictional_memory`: `tau dT~/dt = T_s(u) - T~` during slip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionalMemory {
    pub tau: f64,
}

/// `fade`: friction times `1 - d (1 - exp(-s / s0))`, s the sliding distance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fade {
    pub d: f64,
    pub s0: f64,
}

/// `belt_speed_ripple`: `v_b(t) = v_b (1 + eps sin(2 pi f t + psi))`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltSpeedRipple {
    pub eps: f64,
    pub f: f64,
    #[serde(default)]
    pub psi: f64,
}

/// `pivot_friction`: `-Fp tanh(w / 1e-3)` in the angle-body equation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PivotFriction {
    #[serde(rename = "Fp")]
    pub fp: f64,
}

impl PivotFriction {
    /// Width of the smoothed sign [m/s].
    pub const WIDTH: f64 = 1e-3;
    /// The smoothed `-sgn(w)` the pivot's friction follows.
    pub fn sign(w: f64) -> f64 {
        -(w / Self::WIDTH).tanh()
    }
    /// The pivot's force on the angle body at its velocity `w`.
    pub fn force(&self, w: f64) -> f64 {
        self.fp * Self::sign(w)
    }
}

/// The effects of docs/MODEL.md (effects) that are switched on (absent = off).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Effects {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stribeck: Option<Stribeck>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dwell_time: Option<DwellTime>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frictional_memory: Option<FrictionalMemory>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fade: Option<Fade>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub belt_speed_ripple: Option<BeltSpeedRipple>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pivot_friction: Option<PivotFriction>,
}

/// The belt rig's friction model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltModel {
    pub rig: BeltRig,
    pub friction: BeltFriction,
    #[serde(default)]
    pub effects: Effects,
}

impl BeltModel {
    /// Branch magnitude for slip direction `sign` (+1: `v_rel > 0`, T+; -1: T-) at
    /// slip speed `u`, with the `stribeck` effect in place of the linear branch.
    pub fn branch(&self, sign: f64, u: f64) -> f64 {
        self.branch_slope(sign, u).0
    }
    /// [`BeltModel::branch`] and its slope in `u`.
    pub fn branch_slope(&self, sign: f64, u: f64) -> (f64, f64) {
        if sign > 0.0 {
            match &self.effects.stribeck {
                Some(s) => s.eval_slope(u),
                None => self.friction.t_plus.value_slope(u),
            }
        } else {
            self.friction.t_minus.value_slope(u)
        }
    }

    /// Belt velocity at `t` for a nominal belt speed `v_b`, with its first two time
    /// derivatives (`belt_speed_ripple` in place).
    pub fn belt(&self, v_b: f64, t: f64) -> (f64, f64, f64) {
        match &self.effects.belt_speed_ripple {
            None => (v_b, 0.0, 0.0),
            Some(r) => r.belt(v_b, (r.omega() * t + r.psi).sin_cos()),
        }
    }
}

impl BeltSpeedRipple {
    /// Angular frequency [rad/s].
    pub fn omega(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.f
    }

    /// Belt velocity and its first two time derivatives for a nominal belt speed `v_b`,
    /// from the sine and cosine of the ripple's phase.
    pub fn belt(&self, v_b: f64, (s, c): (f64, f64)) -> (f64, f64, f64) {
        let om = self.omega();
        (v_b * (1.0 + self.eps * s), v_b * self.eps * om * c, -v_b * self.eps * om * om * s)
    }
}

/// The driven-mass rig (docs/MODEL.md, the driven-mass rig): `M q'' = u - F_f(q') - offset`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivenRig {
    /// Moving mass [kg].
    #[serde(rename = "M")]
    pub big_m: f64,
}

/// `F_f = Fc sgn(q') + Fv q'`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivenFriction {
    #[serde(rename = "Fc")]
    pub fc: f64,
    #[serde(rename = "Fv")]
    pub fv: f64,
    #[serde(default)]
    pub offset: f64,
}

/// `asymmetry`: Coulomb and viscous friction by direction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Asymmetry {
    #[serde(rename = "Fc_p")]
    pub fc_p: f64,
    #[serde(rename = "Fc_n")]
    pub fc_n: f64,
    #[serde(rename = "Fv_p")]
    pub fv_p: f64,
    #[serde(rename = "Fv_n")]
    pub fv_n: f64,
}

/// `stribeck` on the driven mass: Coulomb level `Fc + (Fs - Fc) exp(-(|q'|/vs)^delta)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivenStribeck {
    #[serde(rename = "Fs")]
    pub fs: f64,
    pub vs: f64,
    pub delta: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivenEffects {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub asymmetry: Option<Asymmetry>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stribeck: Option<DrivenStribeck>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivenModel {
    pub rig: DrivenRig,
    pub friction: DrivenFriction,
    #[serde(default)]
    pub effects: DrivenEffects,
}

impl DrivenModel {
    /// Coulomb level and viscous coefficient for motion direction `sign` at speed `u`.
    pub fn friction_terms(&self, sign: f64, u: f64) -> (f64, f64) {
        let (fc, fv) = match &self.effects.asymmetry {
            Some(a) if sign > 0.0 => (a.fc_p, a.fv_p),
            Some(a) => (a.fc_n, a.fv_n),
            None => (self.friction.fc, self.friction.fv),
        };
        match &self.effects.stribeck {
            Some(s) => (fc + (s.fs - fc) * (-(u.abs() / s.vs).powf(s.delta)).exp(), fv),
            None => (fc, fv),
        }
    }
}

impl DrivenModel {
    /// The friction force in motion at velocity `v`, `sgn(v) Fc(|v|) + Fv v` (0 at v = 0).
    pub fn friction_force(&self, v: f64) -> f64 {
        if v == 0.0 {
            return 0.0;
        }
        let sign = v.signum();
        let (fc, fv) = self.friction_terms(sign, v.abs());
        sign * fc + fv * v
    }
}

/// The drive of a driven-mass simulation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineDrive {
    /// Amplitude [N].
    pub amplitude: f64,
    /// Frequency [Hz].
    pub frequency: f64,
    /// Constant part [N].
    #[serde(default)]
    pub bias: f64,
}

/// Initial state of a simulation; absent values are 0 (at rest, springs relaxed).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    #[serde(default)]
    pub x: f64,
    #[serde(default)]
    pub v: f64,
    #[serde(default)]
    pub phi: f64,
    #[serde(default)]
    pub w: f64,
    /// Distance slid before the start [m] (what `fade` has consumed).
    #[serde(default)]
    pub s: f64,
    /// How long a block that starts stuck has been stuck [s] (for `dwell_time`).
    #[serde(default)]
    pub stuck_for: f64,
}

/// Settings of a simulation run kept with a model (`simulate` flags override them).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Belt velocity [m/s] (belt rig).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_b: Option<f64>,
    /// Length of the run [s].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    /// Output samples per second [Hz].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<Initial>,
    /// Drive force of a driven-mass run (when no drive signal is given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive: Option<SineDrive>,
}

/// A model of either rig kind.
#[derive(Clone, Debug, PartialEq)]
pub enum Model {
    Belt(BeltModel),
    DrivenMass(DrivenModel),
    SpringSlider(slider::SliderModel),
}

impl Model {
    pub fn kind(&self) -> &'static str {
        match self {
            Model::Belt(_) => "belt",
            Model::DrivenMass(_) => "driven_mass",
            Model::SpringSlider(_) => "spring_slider",
        }
    }
}

/// The contents of a model file.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelFile {
    pub model: Model,
    /// Standard errors of identified parameters, by parameter name.
    pub stderr: BTreeMap<String, f64>,
    pub simulation: SimulationSpec,
}

/// `model` with its constant `name` set to `value`: a name as in model files (`k1`,
/// `mu0`, `Ts_p`, `tau`), or a dotted tail of its path (`dwell_time.tau`) where the
/// name alone occurs twice. Only the constants the model has are found (an effect that
/// is off has none).
pub fn with_constant<T: Serialize + serde::de::DeserializeOwned>(
    model: &T,
    name: &str,
    value: f64,
) -> Result<T, String> {
    fn leaves(v: &serde_json::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, c) in m {
                    path.push(k.clone());
                    leaves(c, path, out);
                    path.pop();
                }
            }
            serde_json::Value::Number(_) => out.push(path.clone()),
            _ => {}
        }
    }
    if !value.is_finite() {
        return Err(format!("{name} = {value} is not a number"));
    }
    let mut tree = serde_json::to_value(model).map_err(|e| e.to_string())?;
    let mut all = Vec::new();
    leaves(&tree, &mut Vec::new(), &mut all);
    let want: Vec<String> = name.split('.').map(str::to_string).collect();
    let found: Vec<&Vec<String>> = all.iter().filter(|p| p.ends_with(&want)).collect();
    let path = match found.as_slice() {
        [one] => (*one).clone(),
        [] => {
            let names: Vec<String> = all.iter().map(|p| p.last().cloned().unwrap_or_default()).collect();
            return Err(format!("the model has no constant `{name}` (it has: {})", names.join(", ")));
        }
        many => {
            let names: Vec<String> = many.iter().map(|p| p.join(".")).collect();
            return Err(format!("`{name}` is ambiguous: say which ({})", names.join(", ")));
        }
    };
    let mut at = &mut tree;
    for k in &path {
        at = at.get_mut(k).expect("a path just found");
    }
    *at = serde_json::json!(value);
    serde_json::from_value(tree).map_err(|e| format!("{name} = {value}: {e}"))
}
