//! The effects of the driven-mass rig (docs/MODEL.md, the driven-mass rig: `asymmetry` and `stribeck`) and the
//! diagnosis on its force residual, by the belt rig's rules: a signature screened on the
//! base model's residual ([`Z_SCREEN`]), a fit on the first two thirds of every
//! recording, selection only when both the BIC ([`BIC_MARGIN`]) and the held-out cost
//! (three standard deviations of that cost under the noise alone: the belt rig's
//! unpaired bound, since one continuous recording has no segments to pair) say better,
//! a refit on everything, and a second screening of what is left.
//!
//! A measured force residual is not white (the rig has dynamics no rigid-body model
//! holds), and counting each decimated sample as independent evidence would make any
//! effect look significant. Every count of samples here is the effective one,
//! `n (1 - rho) / (1 + rho)` with `rho` the residual's lag-one autocorrelation (an AR(1)
//! residual carries that much independent information).

use super::{Candidate, BIC_MARGIN, Z_SCREEN};
use crate::error::Result;
use crate::identify::driven::{self as idd, DrivenEffect, Family, ForceFit, Part, Processed};
use crate::identify::space::Param;
use crate::identify::space::Transform;
use crate::model::{Asymmetry, DrivenModel, DrivenStribeck};
use crate::stats::{effective, lag_one, regression_z};

/// Coulomb and viscous friction by direction. The offset is held: in motion it adds to
/// `Fc_p` and subtracts from `Fc_n`, so only their sum is new information, and their
/// difference (with the offset) is the same stick band as the base model's.
pub struct AsymmetryEffect;

impl DrivenEffect for AsymmetryEffect {
    fn name(&self) -> &'static str {
        "asymmetry"
    }
    fn params(&self) -> &'static [Param] {
        const P: [Param; 4] = [
            Param { name: "Fc_p", transform: Transform::Identity },
            Param { name: "Fc_n", transform: Transform::Identity },
            Param { name: "Fv_p", transform: Transform::Identity },
            Param { name: "Fv_n", transform: Transform::Identity },
        ];
        &P
    }
    fn replaces(&self) -> &'static [usize] {
        &[idd::FC, idd::FV, idd::OFFSET]
    }
    fn apply(&self, m: &mut DrivenModel, v: &[f64]) {
        m.effects.asymmetry = Some(Asymmetry { fc_p: v[0], fc_n: v[1], fv_p: v[2], fv_n: v[3] });
    }
    /// A viscous or Coulomb difference between the directions shows as a residual
    /// following `|q'|` or `sgn(q')^+` (the part of sgn the offset cannot absorb).
    fn regressors(&self, _base: &DrivenModel, qd: &[f64]) -> Vec<Vec<f64>> {
        vec![qd.iter().map(|v| v.abs()).collect()]
    }
    fn start(&self, base: &DrivenModel, _which: usize, coef: f64, _qd: &[f64]) -> Vec<f64> {
        let f = &base.friction;
        vec![f.fc, f.fc, f.fv + coef, f.fv - coef]
    }
    fn describe(&self, _which: usize, _qd: &[f64]) -> String {
        "force residual against |q'| (viscous friction differs by direction)".into()
    }
}

/// The Coulomb level falls from Fs at rest to Fc over the Stribeck velocity.
pub struct StribeckDrivenEffect;

/// Trial Stribeck velocities of the signature, as fractions of the largest speed.
const VS_TRIALS: [f64; 4] = [0.01, 0.03, 0.1, 0.3];

fn top_speed(qd: &[f64]) -> f64 {
    qd.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(f64::MIN_POSITIVE)
}

impl DrivenEffect for StribeckDrivenEffect {
    fn name(&self) -> &'static str {
        "stribeck"
    }
    fn params(&self) -> &'static [Param] {
        const P: [Param; 3] = [
            Param { name: "Fs", transform: Transform::Identity },
            Param { name: "vs", transform: Transform::Log },
            Param { name: "delta", transform: Transform::Between(0.25, 4.0) },
        ];
        &P
    }
    fn apply(&self, m: &mut DrivenModel, v: &[f64]) {
        m.effects.stribeck = Some(DrivenStribeck { fs: v[0], vs: v[1], delta: v[2] });
    }
    /// A residual following `sgn(q') exp(-|q'| / vs)` for a trial vs.
    fn regressors(&self, _base: &DrivenModel, qd: &[f64]) -> Vec<Vec<f64>> {
        let top = top_speed(qd);
        VS_TRIALS
            .iter()
            .map(|f| qd.iter().map(|v| idd::sign(*v) * (-v.abs() / (f * top)).exp()).collect())
            .collect()
    }
    fn start(&self, base: &DrivenModel, which: usize, coef: f64, qd: &[f64]) -> Vec<f64> {
        vec![base.friction.fc + coef, VS_TRIALS[which] * top_speed(qd), 1.0]
    }
    fn describe(&self, which: usize, qd: &[f64]) -> String {
        format!(
            "force residual against sgn(q') exp(-|q'|/vs), vs = {:.3e} m/s (excess friction near rest)",
            VS_TRIALS[which] * top_speed(qd)
        )
    }
}

/// Every effect of the driven-mass rig.
pub fn driven_library() -> Vec<Box<dyn DrivenEffect>> {
    vec![Box::new(AsymmetryEffect), Box::new(StribeckDrivenEffect)]
}

/// One candidate's scores: the belt rig's, and the AIC beside the BIC.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DrivenCandidate {
    #[serde(flatten)]
    pub scores: Candidate,
    pub delta_aic: Option<f64>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct DrivenRound {
    pub candidates: Vec<DrivenCandidate>,
    pub selected: Option<String>,
    /// Lag-one autocorrelation of the force residual and the effective sample count.
    pub rho: f64,
    pub n: usize,
    pub n_effective: f64,
    pub relative_error_percent: f64,
}

#[derive(Clone, Debug)]
pub struct DrivenDiagnosis {
    pub rounds: Vec<DrivenRound>,
    pub selected: Option<String>,
    pub augmented: Option<ForceFit>,
}

/// The decimated velocities over `part` of every recording, for the regressors.
fn velocities(data: &[Processed], part: Part) -> Result<Vec<f64>> {
    let mut v = Vec::new();
    for s in data {
        let (a, b) = s.range(part);
        let [qd] = s.rows(part, [&s.qd[a..b]])?;
        v.extend(qd);
    }
    Ok(v)
}

/// Each effect's candidate entry and fit start, the residual's lag-one autocorrelation
/// and its sample count.
pub type Screened = (Vec<DrivenCandidate>, Vec<Vec<f64>>, f64, usize);

/// Screen `model`'s residual for every effect not already in it.
pub fn screen(
    model: &DrivenModel,
    data: &[Processed],
    lib: &[Box<dyn DrivenEffect>],
    skip: Option<&str>,
) -> Result<Screened> {
    let (y, p) = idd::forces(model, data, Part::All)?;
    let e: Vec<f64> = y.iter().zip(&p).map(|(y, p)| y - p).collect();
    let rho = lag_one(&e);
    let shrink = (effective(e.len(), rho) / e.len() as f64).sqrt();
    let qd = velocities(data, Part::All)?;
    let mut out = Vec::new();
    let mut starts = Vec::new();
    for eff in lib.iter().filter(|e| Some(e.name()) != skip) {
        let mut best = (0.0, 0usize, 0.0);
        for (k, reg) in eff.regressors(model, &qd).iter().enumerate() {
            if let Some((coef, _, z)) = regression_z(&e, std::slice::from_ref(reg), 0) {
                if (z * shrink).abs() > best.0 {
                    best = ((z * shrink).abs(), k, coef);
                }
            }
        }
        starts.push(eff.start(model, best.1, best.2, &qd));
        out.push(DrivenCandidate {
            scores: Candidate::screened(eff.name(), best.0, eff.describe(best.1, &qd)),
            delta_aic: None,
        });
    }
    Ok((out, starts, rho, e.len()))
}

/// Held-out residual sum of squares of a fit on `Part::Train`.
fn heldout(fit: &ForceFit, data: &[Processed]) -> Result<(f64, usize)> {
    let (y, p) = idd::forces(&fit.model, data, Part::Test)?;
    Ok((y.iter().zip(&p).map(|(y, p)| (y - p).powi(2)).sum(), y.len()))
}

/// Diagnose the base fit `base` (on all data): each effect screened, fitted and scored;
/// the winner refitted on everything; a second screening on its residual.
pub fn diagnose_driven(base: &ForceFit, data: &[Processed]) -> Result<DrivenDiagnosis> {
    let lib = driven_library();
    let (mut cands, starts, rho, n) = screen(&base.model, data, &lib, None)?;
    let base_family = Family { effect: None };
    let base_train = idd::fit_force(base_family, data, Part::Train, &base.theta)?;
    let (base_ho, n_ho) = heldout(&base_train, data)?;
    let ne_train = effective(base_train.n, rho);
    let margin = 3.0 * (2.0 / effective(n_ho, rho)).sqrt();
    let mut best: Option<(usize, f64, ForceFit)> = None;
    for (k, dc) in cands.iter_mut().enumerate() {
        let c = &mut dc.scores;
        if c.z < Z_SCREEN {
            continue;
        }
        let eff = lib[k].as_ref();
        let fam = Family { effect: Some(eff) };
        let mut start = base.theta.clone();
        start.extend(&starts[k]);
        let Ok(fit) = idd::fit_force(fam, data, Part::Train, &start) else {
            c.detail.push_str("; the fit did not converge");
            continue;
        };
        let (ho, _) = heldout(&fit, data)?;
        let dk = fit.k as f64 - base_train.k as f64;
        let ratio = (fit.rss / base_train.rss).ln();
        let d_bic = ne_train * ratio + dk * ne_train.ln();
        let gain = 1.0 - ho / base_ho;
        c.fitted = true;
        c.values = fit
            .names
            .iter()
            .zip(&fit.theta)
            .zip(&fit.stderr)
            .skip(idd::BASE.len())
            .map(|((n, v), s)| (n.clone(), *v, *s))
            .collect();
        c.delta_bic = Some(d_bic);
        dc.delta_aic = Some(ne_train * ratio + 2.0 * dk);
        c.heldout_gain = Some(gain);
        c.heldout_margin = Some(margin);
        c.score = -d_bic;
        if d_bic < -BIC_MARGIN && gain > margin && best.as_ref().is_none_or(|b| d_bic < b.1) {
            best = Some((k, d_bic, fit));
        }
    }
    let mut rounds = vec![DrivenRound {
        candidates: cands,
        selected: None,
        rho,
        n,
        n_effective: effective(n, rho),
        relative_error_percent: base.relative_error_percent(),
    }];
    let Some((k, _, train_fit)) = best else {
        return Ok(DrivenDiagnosis { rounds, selected: None, augmented: None });
    };
    let eff = lib[k].as_ref();
    rounds[0].candidates[k].scores.selected = true;
    rounds[0].selected = Some(eff.name().into());
    let augmented = idd::fit_force(Family { effect: Some(eff) }, data, Part::All, &train_fit.theta)?;
    let (left, _, rho2, n2) = screen(&augmented.model, data, &lib, Some(eff.name()))?;
    rounds.push(DrivenRound {
        candidates: left,
        selected: None,
        rho: rho2,
        n: n2,
        n_effective: effective(n2, rho2),
        relative_error_percent: augmented.relative_error_percent(),
    });
    Ok(DrivenDiagnosis { rounds, selected: Some(eff.name().into()), augmented: Some(augmented) })
}
