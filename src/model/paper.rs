//! The paper's dimensionless form and its Fig. 10 preset (docs/MODEL.md, the belt rig).
//!
//! Time `tau = omega t` with `omega^2 = k1 / m`, lengths in `L`, forces in `k2 L`, so
//! masses are in `k2 / omega^2`, velocities in `L omega` and dampers in `k2 / omega`. In
//! those units the paper's parameters are `alpha1 = m`, `alpha2 = M`, `beta1 = k1 + 1`,
//! `beta2 = mu0 k3`, `beta3 = k3 + 1`, `eta1 = c1`, `eta2 = mu0 c2`,
//! `eta12 = c1 + c2`. The paper prints its Eq. (1) with sign and coefficient errors
//! (beta1, beta2 and eta2 appear nowhere in it); this is the reading that makes the
//! stiffness matrix symmetric and that the paper's own numbers confirm
//! (beta1 - alpha1 = 1.00 and beta2 / mu0 = beta3 - 1 = 1.47).

use super::*;

/// The paper's parameters; friction values in units of `k2 L`, velocities in `L omega`.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperParams {
    pub alpha1: f64,
    pub alpha2: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub beta3: f64,
    pub eta1: f64,
    pub eta2: f64,
    pub eta12: f64,
    pub mu0: f64,
    pub v_b: f64,
    pub t_plus: TPlus,
    pub t_minus: TMinus,
}

/// The units that connect the two forms.
#[derive(Clone, Debug, PartialEq)]
pub struct Scales {
    /// `sqrt(k1 / m)` [1/s].
    pub omega: f64,
    /// [N/m]
    pub k2: f64,
    /// Length unit L [m].
    pub length: f64,
    /// Arm of the angle body [m] (the paper works in y, not phi).
    pub r: f64,
}

impl PaperParams {
    /// The dimensionless form of an SI model at belt velocity `v_b`, with length unit
    /// `length`. Needs `k2 > 0`, since forces are measured in `k2 L`.
    pub fn from_si(m: &BeltModel, v_b: f64, length: f64) -> Result<(PaperParams, Scales), String> {
        let r = &m.rig;
        if !(r.k2 > 0.0) {
            return Err("the paper's form measures forces in k2 L and needs k2 > 0".into());
        }
        let omega = (r.k1 / r.m).sqrt();
        let (f, v) = (r.k2 * length, length * omega);
        let mass = r.k2 / (omega * omega);
        let damp = r.k2 / omega;
        let fr = &m.friction;
        let p = PaperParams {
            alpha1: r.m / mass,
            alpha2: r.big_m() / mass,
            beta1: r.k1 / r.k2 + 1.0,
            beta2: fr.mu0 * r.k3 / r.k2,
            beta3: r.k3 / r.k2 + 1.0,
            eta1: r.c1 / damp,
            eta2: fr.mu0 * r.c2 / damp,
            eta12: (r.c1 + r.c2) / damp,
            mu0: fr.mu0,
            v_b: v_b / v,
            t_plus: TPlus {
                ts_p: fr.t_plus.ts_p / f,
                tmin_p: fr.t_plus.tmin_p / f,
                vmax_p: fr.t_plus.vmax_p / v,
            },
            t_minus: TMinus {
                tinf_n: fr.t_minus.tinf_n / f,
                a1: fr.t_minus.a1 / f,
                a2: fr.t_minus.a2 / f,
                t1: fr.t_minus.t1 / v,
                t2: fr.t_minus.t2 / v,
            },
        };
        Ok((p, Scales { omega, k2: r.k2, length, r: r.r }))
    }

    /// Back to SI with the given units: returns the model and the belt velocity.
    /// `beta2` is implied by `mu0` and `beta3`, `eta2` by `mu0`, `eta1` and `eta12`;
    /// `beta2` is checked (the paper rounds it), neither is used.
    pub fn to_si(&self, s: &Scales) -> Result<(BeltModel, f64), String> {
        let implied_beta2 = self.mu0 * (self.beta3 - 1.0);
        if (self.beta2 - implied_beta2).abs() > 0.01 * implied_beta2.abs().max(1e-12) {
            return Err(format!("beta2 = {} disagrees with mu0 (beta3 - 1) = {implied_beta2}", self.beta2));
        }
        let mass = s.k2 / (s.omega * s.omega);
        let damp = s.k2 / s.omega;
        let (f, v) = (s.k2 * s.length, s.length * s.omega);
        let m = self.alpha1 * mass;
        let big_m = self.alpha2 * mass;
        let model = BeltModel {
            rig: BeltRig {
                m,
                j: big_m * s.r * s.r,
                r: s.r,
                k1: (self.beta1 - 1.0) * s.k2,
                k2: s.k2,
                k3: (self.beta3 - 1.0) * s.k2,
                c1: self.eta1 * damp,
                c2: (self.eta12 - self.eta1) * damp,
            },
            friction: BeltFriction {
                mu0: self.mu0,
                t_plus: TPlus {
                    ts_p: self.t_plus.ts_p * f,
                    tmin_p: self.t_plus.tmin_p * f,
                    vmax_p: self.t_plus.vmax_p * v,
                },
                t_minus: TMinus {
                    tinf_n: self.t_minus.tinf_n * f,
                    a1: self.t_minus.a1 * f,
                    a2: self.t_minus.a2 * f,
                    t1: self.t_minus.t1 * v,
                    t2: self.t_minus.t2 * v,
                },
            },
            effects: Effects::default(),
        };
        Ok((model, self.v_b * v))
    }
}

/// The paper's Fig. 10 parameters, with T- read as a static value 5.94 decaying to
/// 1.42 (A1 : A2 = 3.23453 : 2.87362 of 4.52).
pub fn fig10() -> PaperParams {
    PaperParams {
        alpha1: 1.87,
        alpha2: 0.72,
        beta1: 2.87,
        beta2: 1.62,
        beta3: 2.47,
        eta1: 0.0,
        eta2: 0.0,
        eta12: 0.0,
        mu0: 1.1,
        v_b: 0.06,
        t_plus: TPlus { ts_p: 3.63, tmin_p: 0.86, vmax_p: 0.27 },
        t_minus: TMinus { tinf_n: 1.42, a1: 2.3929, a2: 2.1271, t1: 0.0342, t2: 0.30529 },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_numbers_confirm_the_reading() {
        let p = fig10();
        assert!((p.beta1 - p.alpha1 - 1.0).abs() < 1e-12);
        assert!((p.beta2 / p.mu0 - (p.beta3 - 1.0)).abs() < 0.005);
        let t0 = p.t_minus.eval(0.0);
        assert!((t0 - 5.94).abs() < 1e-12, "T-(0) = {t0}");
    }
}
