//! Closing the loop: find the residual structure the identified model leaves, trace it to
//! an effect of docs/MODEL.md (effects), add that effect, and say "none" when there is none.
//!
//! 1. **Screening.** The base model's residuals ([`residuals`]) are tested for each
//!    effect's signature ([`effects`]): a z-score from a regression on thinned samples
//!    (one every derivative window plus guard band, so that neighbouring samples, which
//!    the filters correlate, do not count twice). An effect whose z exceeds
//!    [`Z_CANDIDATE`] becomes a candidate (the tests that follow select). A base model
//!    off its noise floor makes every signature that could be measured a candidate,
//!    the strongest on either the refined base or the equation-error one first (each
//!    may have absorbed the effect in its own way); those within a factor two of the
//!    strongest, which such z-scores do not rank, in the order of their law fits' BIC
//!    ([`law`]: base and effect fitted together by equation error, on the same
//!    friction residuals for all).
//! 2. **Scoring.** Each candidate is fitted on top of the base model by output error
//!    (its parameters and the base's, jointly) on the first two thirds of every
//!    recording, and scored on the held-out last third. It is selected only if it beats
//!    the base model, refitted on the same part, on both counts: BIC lower by more than
//!    [`BIC_MARGIN`] (Kass and Raftery's "very strong" evidence; the Gaussian likelihood
//!    with its variance fitted, so that a base off its noise floor counts its misfit as
//!    noise), and a held-out cost lower by more than about three standard deviations
//!    of what a model that adds nothing gains there: the smaller of the paired bound
//!    (segment against segment, the noise common to both models cancelling) and the
//!    unpaired one (`3 sqrt(2 / N)` relative, N the held-out residuals), see
//!    `scoring::HeldOut::gain`. Else: none. A candidate that passes is also held against its own base parameters
//!    without the effect: where the base alone does better there than the base fit did,
//!    the base is refitted from there and every candidate scored against it. Where the
//!    base is at the noise floor, the first candidate that passes there ends the search;
//!    off it every candidate is fitted.
//! 3. **Refit and second round.** The selected effect is refitted on all data; the
//!    augmented model's residuals are screened again to say whether anything is left.

pub mod driven;
pub mod effects;
pub mod law;
pub mod residuals;
mod scoring;
pub mod slider;

use crate::error::Result;
use crate::identify::fit::{self, Params};
use crate::identify::output_error::OeFit;
use crate::identify::refine;
use crate::identify::space::Space;
use crate::identify::{belt_model, reconstruct::Signals};
use crate::model::{BeltModel, BeltRig};
use crate::sim::Settings;
use effects::{library, Effect};
use rayon::prelude::*;
use scoring::{passes, split, Scored};

/// z-score above which a signature is said to show (one-sided p 1.3e-3): what
/// `validate` flags and a report lists as left.
pub const Z_SCREEN: f64 = 3.0;
/// z-score above which a signature makes its effect a candidate (one-sided p 0.067).
/// Lower than [`Z_SCREEN`]: a candidate is only fitted, and is selected only by the BIC
/// and held-out tests, which hold false alarms to their own levels. The z-scores, on
/// residuals thinned to one sample per derivative window, are far weaker tests than the
/// fits (a Stribeck curve at half the sweep's size shows at z 1.9 on T+ and clears both
/// tests by far): the screen only spares the fits of signatures that do not show.
pub const Z_CANDIDATE: f64 = 1.5;
/// BIC decrease an effect must bring.
pub const BIC_MARGIN: f64 = 10.0;
/// Candidates fitted per round, strongest signatures first, when the base model is at
/// its noise floor (otherwise every signature measured is fitted, see [`round`]).
const MAX_FITTED: usize = 2;

/// One candidate's scores.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Candidate {
    pub name: String,
    /// Strength of the signature in the residuals.
    pub z: f64,
    pub detail: String,
    pub fitted: bool,
    /// Fitted values of the effect's parameters with standard errors (name, value, se;
    /// the se from the training fit's last Jacobian, at its end or one step before it).
    pub values: Vec<(String, f64, f64)>,
    /// BIC of the augmented fit minus the base fit (negative: better), against the final
    /// base of the round (refitted from a candidate's own base where that did better).
    pub delta_bic: Option<f64>,
    /// Relative decrease of the held-out cost, and the margin it had to clear (both
    /// relative to the base's held-out cost).
    pub heldout_gain: Option<f64>,
    pub heldout_margin: Option<f64>,
    pub selected: bool,
    /// The score the ranking uses: -delta BIC when fitted, else 0.
    pub score: f64,
}

impl Candidate {
    /// A candidate screened but not fitted.
    pub fn screened(name: &str, z: f64, detail: String) -> Candidate {
        Candidate {
            name: name.into(),
            z,
            detail,
            fitted: false,
            values: Vec::new(),
            delta_bic: None,
            heldout_gain: None,
            heldout_margin: None,
            selected: false,
            score: 0.0,
        }
    }
}

/// One round of the diagnosis.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Round {
    pub candidates: Vec<Candidate>,
    pub selected: Option<String>,
    /// Friction and breakaway residual RMSE of the model this round examined [N].
    pub friction_rmse: f64,
    pub breakaway_rmse: f64,
}

/// The augmented model.
#[derive(Clone, Debug)]
pub struct Augmented {
    pub effect: String,
    pub model: BeltModel,
    pub fit: OeFit,
    /// Base parameters after the joint refit.
    pub base: Params,
    /// Why Tmin_p and vmax_p have no standard error, where the refit has T+ level off
    /// inside the speeds reached no better than its line ([`refine::untold_kink`]).
    pub untold_kink: Option<fit::Warning>,
}

impl Augmented {
    /// The library's value of the effect added.
    fn effect_value(&self) -> Box<dyn Effect> {
        library().into_iter().find(|e| e.name() == self.effect).expect("a library effect")
    }
    /// The names of `fit.theta`'s entries: the base parameters, then the effect's.
    pub fn names(&self) -> Vec<String> {
        let e = self.effect_value();
        fit::NAMES
            .iter()
            .map(|n| n.to_string())
            .chain(e.params().iter().map(|p| p.name.to_string()))
            .collect()
    }
    /// The augmented model at `theta` (in the order of [`Augmented::names`]).
    pub fn model_at(&self, rig: &BeltRig, theta: &[f64]) -> BeltModel {
        Family { rig, effect: Some(self.effect_value().as_ref()) }.build(theta)
    }
    /// The base entries the effect takes over (held at their base values, unused by the
    /// model's law).
    pub fn replaced(&self) -> &'static [usize] {
        self.effect_value().replaces()
    }
}

#[derive(Clone, Debug)]
pub struct Diagnosis {
    pub rounds: Vec<Round>,
    pub selected: Option<String>,
    pub augmented: Option<Augmented>,
    /// The base parameters the candidates' fits led to, where the base model alone fits
    /// the training part better than from the refinement's end by more than
    /// [`BIC_MARGIN`] (the refinement ended in another valley); `None` otherwise.
    pub rebased: Option<Params>,
}

/// The parameter space of `base` with `effect` (if any) on top.
struct Family<'a> {
    rig: &'a BeltRig,
    effect: Option<&'a dyn Effect>,
}

impl Family<'_> {
    fn build(&self, theta: &[f64]) -> BeltModel {
        let mut m = belt_model(self.rig, &fit::base_of(theta));
        if let Some(e) = self.effect {
            e.apply(&mut m, fit::effect_of(theta));
        }
        m
    }
}

/// The candidate fits' parameter space: the base's ([`refine::base_space`]) less what
/// the effect replaces, with the effect's parameters on top.
fn space<'a>(
    effect: Option<&dyn Effect>,
    dt: f64,
    speeds: refine::Ranges,
    base: &Params,
    identified: &[bool; 9],
    start: &[f64],
    build: &'a (dyn Fn(&[f64]) -> BeltModel + Sync),
) -> Space<'a> {
    let replaced: &[usize] = effect.map_or(&[], |e| e.replaces());
    let free: Vec<usize> = (0..9).filter(|&i| identified[i] && !replaced.contains(&i)).collect();
    let mut space = refine::base_space(base, free, speeds, build);
    space.theta.extend_from_slice(start);
    if let Some(e) = effect {
        for (k, t) in e.transforms(dt).into_iter().enumerate() {
            space.transform.push(t);
            space.free.push(fit::N_BASE + k);
        }
    }
    space
}

/// [`space`] at a full `theta`: its base part the base, its effect part the start.
fn space_at<'a>(
    effect: Option<&dyn Effect>,
    dt: f64,
    speeds: refine::Ranges,
    identified: &[bool; 9],
    theta: &[f64],
    build: &'a (dyn Fn(&[f64]) -> BeltModel + Sync),
) -> Space<'a> {
    space(effect, dt, speeds, &fit::base_of(theta), identified, fit::effect_of(theta), build)
}

/// Screen a model's residuals for every effect not already in it.
pub fn screen(
    model: &BeltModel,
    signals: &[Signals],
    skip: Option<&str>,
) -> (Vec<(usize, effects::Signature)>, residuals::Residuals) {
    let res = residuals::residuals(model, signals);
    let lib = library();
    let sigs = lib
        .par_iter()
        .enumerate()
        .filter(|(_, e)| Some(e.name()) != skip)
        .map(|(i, e)| (i, e.signature(model, &res)))
        .collect();
    (sigs, res)
}

/// The effect a round selects (its index in the library), its fit's end on the training
/// part and that model on the held-out part.
type Chosen =
    Option<(usize, crate::identify::output_error::Evaluation, crate::identify::output_error::Evaluation)>;

/// What a round found: its summary, the candidate it selected (its fit's end on both
/// parts) and a better base ([`Diagnosis::rebased`]).
type Found = (Round, Chosen, Option<Params>);

/// One round: screen, fit the strongest candidates, select by BIC and held-out error.
#[allow(clippy::too_many_arguments)]
fn round(
    rig: &BeltRig,
    signals: &[Signals],
    base_effect: Option<(&dyn Effect, &[f64])>,
    base: &Params,
    unrefined: &Params,
    free: &[bool; 9],
    refined: Option<&refine::Refined>,
    settings: &Settings,
) -> Result<Found> {
    let lib = library();
    let mut model = belt_model(rig, base);
    if let Some((e, v)) = base_effect {
        e.apply(&mut model, v);
    }
    let (sigs, res) = screen(&model, signals, base_effect.map(|(e, _)| e.name()));
    let mut candidates: Vec<Candidate> =
        sigs.iter().map(|(i, s)| Candidate::screened(lib[*i].name(), s.z, s.detail.clone())).collect();
    // Candidates: signatures above the screen, or, when the base model does not reach
    // the noise floor, every signature measured, whatever its z.
    let misfit = refined.is_some_and(|r| !refine::at_noise_floor(r.cost_per_sample, r.samples));
    // The same signatures on the refinement's start, the equation-error fit: a base
    // that may have absorbed an effect differently (or not at all).
    // (Only where candidates are fitted: the second round fits none.)
    let (sigs_u, _) = match base_effect {
        None => screen(&belt_model(rig, unrefined), signals, None),
        Some(_) => (sigs.clone(), res.clone()),
    };
    // A base model off its noise floor has a residual dominated by what it lacks, and
    // the z-scores on it (which take the residual for white noise) neither rank nor
    // screen the signatures (a lag of the wrong sign, where the base absorbed it): then
    // every effect whose signature could be measured on either base is a candidate,
    // strongest first, each fitted, and the BIC selects among those that pass.
    let strength = |k: usize| if misfit { sigs[k].1.z.max(sigs_u[k].1.z) } else { sigs[k].1.z };
    let present = |k: usize| {
        if misfit {
            sigs[k].1.measured || sigs_u[k].1.measured
        } else {
            strength(k) > Z_CANDIDATE
        }
    };
    let mut order: Vec<usize> = (0..sigs.len()).filter(|&k| present(k)).collect();
    order.sort_by(|&a, &b| strength(b).total_cmp(&strength(a)));
    if !misfit {
        order.truncate(MAX_FITTED);
    }
    // Each fitted candidate's scores, held against the final base below.
    let mut scored: Vec<Option<Scored>> = (0..sigs.len()).map(|_| None).collect();
    let mut base_scores = None;
    let mut rebased = None;
    if !order.is_empty() && base_effect.is_none() {
        let Some(sc) =
            scoring::Scoring::new(rig, signals, free, base, unrefined, settings, &lib, &sigs, &sigs_u)
        else {
            return Ok((
                Round {
                    candidates,
                    selected: None,
                    friction_rmse: res.friction_rmse,
                    breakaway_rmse: res.breakaway_rmse,
                },
                None,
                None,
            ));
        };
        // (From the refinement's end, where it is at `base`, on the training part.)
        let mut b = sc.fit_base(base, refined.and_then(|r| r.end.on(&r.segs, &sc.train)))?;
        let from_refinement = sc.bic(b.ssr);
        let mut held_b = sc.held_out(&b.theta);
        // Off the noise floor the z-scores do not rank signatures within a factor two
        // of the strongest (as at the floor, where a leader stands only with twice the
        // next one's): those are fitted in the order of their law fits' BIC, all on the
        // same friction residuals, n ln(ssr / n) + p ln n with p the parameters the
        // effect adds. (Their law fits start their output-error fits. An effect outside
        // the friction law, pivot friction on the angle body, gains nothing there and
        // comes last of them. The order matters where a passing candidate's base, found
        // on the way, becomes the base the later ones are scored against.)
        let mut laws: Vec<Option<(law::Law, Params)>> = (0..sigs.len()).map(|_| None).collect();
        if misfit && !order.is_empty() && strength(order[0]) > 0.0 {
            let lead = strength(order[0]);
            let close = order.iter().take_while(|&&k| strength(k) >= 0.5 * lead).count();
            if close > 1 {
                let at = sc.law_base(&b.theta);
                for &k in &order[..close] {
                    laws[k] = Some((sc.law_fit(k, &at), at));
                }
                let criterion = |k: usize| {
                    let p = lib[sigs[k].0].added();
                    laws[k].as_ref().map_or(f64::INFINITY, |(l, _)| {
                        let n = l.residuals.max(1) as f64;
                        n * (2.0 * l.cost / n).max(f64::MIN_POSITIVE).ln() + p * n.ln()
                    })
                };
                order[..close].sort_by(|&a, &c| criterion(a).total_cmp(&criterion(c)));
            }
        }
        for (rank, &k) in order.iter().enumerate() {
            // A leader that passed with a signature at least twice the next one's
            // stands (when the z-scores rank at all): the weaker ones are not fitted.
            let led = scored.iter().flatten().any(|c| passes(c, sc.bic(b.ssr), &held_b));
            if !misfit && rank > 0 && led && sigs[order[0]].1.z >= 2.0 * sigs[k].1.z {
                break;
            }
            let e = lib[sigs[k].0].as_ref();
            let (mut cs, c) = sc.candidate(k, &b, laws[k].take())?;
            // Only one that passes can be selected and refitted from its end (against a
            // base refitted below, passing only gets harder): the others' Jacobians go.
            if !passes(&cs, sc.bic(b.ssr), &held_b) {
                cs.train = cs.train.without_jacobian();
            }
            // A candidate that passes is checked against the base it may have found: its
            // base parameters without the effect. A joint fit can leave the base's valley
            // for a better one that the base alone reaches too (a tiny pivot friction
            // riding on a T- moved elsewhere); then the base is refitted from there, and
            // every candidate is scored against the better base (against the lower of
            // the two bases' held-out costs, both fits of the same model).
            if passes(&cs, sc.bic(b.ssr), &held_b) {
                let null = fit::base_of(&c.theta);
                let none = Family { rig, effect: None };
                let at_null = crate::identify::output_error::evaluate(
                    &|t: &[f64]| none.build(t),
                    null.to_vec(),
                    &sc.train,
                    settings,
                    None,
                );
                if 2.0 * c.samples as f64 * at_null.cost_per_sample() < b.ssr {
                    let b2 = sc.fit_base(&null, Some(at_null))?;
                    if b2.ssr < b.ssr {
                        b = b2;
                        let again = sc.held_out(&b.theta);
                        if again.cost() < held_b.cost() {
                            held_b = again;
                        }
                    }
                }
            }
            let cand = &mut candidates[k];
            cand.fitted = true;
            cand.values = e
                .params()
                .iter()
                .enumerate()
                .map(|(j, p)| (p.name.to_string(), c.theta[fit::N_BASE + j], c.stderr[fit::N_BASE + j]))
                .collect();
            // An effect that explains the recording, or predicts its held-out part, down
            // to the noise leaves no other one anything to explain: the rest are not
            // fitted. (Only where the z-scores rank, at the noise floor. Off it they do
            // not, and the floor, read off the recording's own noise level, is a few
            // percent wide: a stribeck fitted first on a frictional_memory's recording
            // reaches it at 1.17 times the truth's cost, which the memory fit after it
            // reaches. There every measured candidate is fitted and the BIC selects.)
            let ends = !misfit
                && passes(&cs, sc.bic(b.ssr), &held_b)
                && (refine::at_noise_floor(c.cost_per_sample, c.samples)
                    || refine::at_noise_floor(cs.held.cost(), sc.test_samples));
            scored[k] = Some(cs);
            if ends {
                break;
            }
        }
        base_scores = Some((sc.bic(b.ssr), held_b));
        if sc.bic(b.ssr) < from_refinement - BIC_MARGIN {
            rebased = Some(fit::base_of(&b.theta));
        }
    }
    // Every fitted candidate scored against the final base; the lowest BIC of those
    // that pass is selected.
    let mut best: Option<usize> = None;
    if let Some((b_bic, held_b)) = base_scores {
        for (k, (cand, sc)) in candidates.iter_mut().zip(&scored).enumerate() {
            let Some(sc) = sc else { continue };
            cand.delta_bic = Some(sc.criterion - b_bic);
            let (gain, margin) = held_b.gain(&sc.held);
            cand.heldout_gain = Some(gain);
            // (No margin where the segments do not pair: none is told.)
            cand.heldout_margin = margin.is_finite().then_some(margin);
            cand.score = b_bic - sc.criterion;
            let lower = |l: usize| scored[l].as_ref().is_some_and(|l| sc.criterion < l.criterion);
            if passes(sc, b_bic, &held_b) && best.is_none_or(lower) {
                best = Some(k);
            }
        }
    }
    let selected = best.map(|k| candidates[k].name.clone());
    if let Some(k) = best {
        candidates[k].selected = true;
    }
    let chosen = best.and_then(|k| scored[k].take().map(|sc| (sigs[k].0, sc.train, sc.test)));
    Ok((
        Round { candidates, selected, friction_rmse: res.friction_rmse, breakaway_rmse: res.breakaway_rmse },
        chosen,
        rebased,
    ))
}

/// Diagnose an identified base model; `refined`: its refinement, when it was refined
/// (its cost per sample says whether it is at its noise floor, and its end starts the
/// base's fit on the training part).
pub fn diagnose(
    rig: &BeltRig,
    signals: &[Signals],
    base: &Params,
    unrefined: &Params,
    identified: &[bool; 9],
    refined: Option<&refine::Refined>,
    settings: &Settings,
) -> Result<Diagnosis> {
    let lib = library();
    // The base parameters the candidate fits move: those identified, and every one of a
    // branch the cycles exercise, mu0 included. At a base optimum that has absorbed an
    // effect (a constant at its bound) few are "identified", yet the augmented model
    // must be free to move them all back. Except a velocity constant (vmax_p, t1, t2)
    // below the stick threshold: it shapes its branch only within the speeds that count
    // as stuck, no slip sample can move it, and it is held (raised only as far as the
    // slip samples cannot tell, see `space`).
    let [pos, neg] = refine::branch_support(signals, identified);
    let speeds = refine::ranges(signals);
    let free: &[bool; 9] = &std::array::from_fn(|i| {
        let exercised = i == 8 || (i < 3 && pos) || ((3..8).contains(&i) && neg);
        let unresolved = fit::SPEEDS.contains(&i) && base[i] < speeds.floor;
        identified[i] || (exercised && !unresolved)
    });
    let (first, chosen, rebased) = round(rig, signals, None, base, unrefined, free, refined, settings)?;
    let mut rounds = vec![first];
    let Some((li, at_train, at_test)) = chosen else {
        return Ok(Diagnosis { rounds, selected: None, augmented: None, rebased });
    };
    let e = lib[li].as_ref();
    let fam = Family { rig, effect: Some(e) };
    let build = |t: &[f64]| fam.build(t);
    // All data, the training part first: the round evaluated the start on both parts.
    let (mut segs, test) = split(signals, free);
    segs.extend(test);
    use crate::identify::output_error::{Until, REFINE_ITERS};
    let space_of = |theta: Vec<f64>| space_at(Some(e), signals[0].dt, speeds, free, &theta, &build);
    // Converged as the refinement is: a refit left at a cap has no standard errors, and
    // its cost is not the model's.
    let mut aug = refine::fit_through_subset(
        &segs,
        at_train.theta.clone(),
        &space_of,
        settings,
        &Until::converged(REFINE_ITERS),
        at_train.joined(at_test),
    )?;
    // A refit above the noise floor may sit in a valley the base model's absorbing of the
    // effect led the candidate's fit into (a T+ bent to stand in for pivot friction, a
    // T- whose slow exponential went to its ceiling to stand in for fade): the starts the
    // refinement ranked, each with the effect at the refit's values, are ranked again as
    // the refinement ranks them, and the refit goes on from the best, kept where it ends
    // lower. (The rough cost does not rank their valleys, so every start gets its short
    // fit, each within the work of the first's.)
    if let Some(r) = refined.filter(|_| !refine::at_noise_floor(aug.cost_per_sample, aug.samples)) {
        let with_effect =
            |p: &Params| p.iter().chain(fit::effect_of(&aug.theta)).copied().collect::<Vec<f64>>();
        let starts: Vec<Vec<f64>> = r.starts.iter().map(with_effect).collect();
        let theta0 = refine::choose_start(&segs, &aug.theta, &starts, &build, &space_of, settings)?;
        if theta0 != aug.theta {
            let again = refine::fit_from(&segs, theta0, &space_of, settings, None)?;
            if again.ssr < aug.ssr {
                aug = again;
            }
        }
    }
    let held = {
        let mut held = *free;
        held[fit::VMAX_P] = false;
        held
    };
    let held_space = |theta: Vec<f64>| space_at(Some(e), signals[0].dt, speeds, &held, &theta, &build);
    let fastest = refine::fastest_forward_slip(signals);
    let untold_kink =
        if aug.capped { None } else { refine::untold_kink(&aug, &segs, &held_space, fastest, settings)? };
    let model = build(&aug.theta);
    let aug_base = fit::base_of(&aug.theta);
    // The second round: what the augmented model still leaves.
    let (second, _, _) = round(
        rig,
        signals,
        Some((e, fit::effect_of(&aug.theta))),
        &aug_base,
        unrefined,
        free,
        None,
        settings,
    )?;
    rounds.push(second);
    Ok(Diagnosis {
        rounds,
        selected: Some(e.name().into()),
        augmented: Some(Augmented { effect: e.name().into(), model, fit: aug, base: aug_base, untold_kink }),
        rebased,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::space::Transform;
    use crate::io::model_file::read_model;
    use crate::model::Model;
    use std::path::Path;

    /// A time constant at the sampling interval, or a fraction at 0, is at the end of
    /// its range; the fixtures' values are not.
    #[test]
    fn parameters_at_the_end_of_their_range_are_told() {
        let tau = Transform::Between(1e-3, 10.0);
        assert!(tau.at_bound(1e-3) && tau.at_bound(1.000002e-3) && tau.at_bound(10.0));
        assert!(!tau.at_bound(5e-3) && !tau.at_bound(0.05));
        assert!(Transform::Logit.at_bound(1e-9) && !Transform::Logit.at_bound(0.2));
        assert!(!Transform::Log.at_bound(1e-12));
    }

    /// The model that made each effect fixture, scored by output error on the fixture's
    /// segments, is at the noise floor: the segments' initial conditions (the belt
    /// speed a stuck block moves with, the distance slid before) are those the model
    /// ran from. Before the belt speed came from the model, the ripple's truth scored
    /// 1.77 per sample; before the distance slid came from the stick positions, fade's
    /// scored 1.10.
    #[test]
    fn the_true_models_score_at_the_noise_floor() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let rig = crate::io::rig::read_rig(&root.join("fixtures/models/si_rig.toml")).unwrap();
        let settings = crate::identify::sim_settings();
        for e in library() {
            let rec = root.join(format!("fixtures/models/effect_{}_noisy.csv", e.name()));
            let signals = crate::identify::load_signals(&[rec], &rig, &mut |_| {}).unwrap();
            let file = root.join(format!("fixtures/models/effect_{}.toml", e.name()));
            let Model::Belt(truth) = read_model(&file).unwrap().model else { panic!("a belt model") };
            let (segs, _) = refine::fittable_segments(&signals, &[true; 9]);
            let samples = segs.iter().map(|s| s.x.len()).sum();
            let cost = crate::identify::output_error::segments_cost(&truth, &segs, &settings);
            assert!(refine::at_noise_floor(cost, samples), "{}: {cost} per sample", e.name());
        }
    }

    /// From the true base with the dwell gain at half the truth, the output-error fit of
    /// base and dwell_time reaches the noise floor and the true gain and time constant.
    /// Before each segment's state was also re-solved from its own start, the trial
    /// models on the way had moved some segments onto another cycle, and the fit ended
    /// at the true values with a cost of 1270 per sample. (From a third of the gain, at
    /// 5800 per sample, the first step sends tau to the sampling interval, where the
    /// dwell factor is a constant; whether the fit climbs back out depends on rounding:
    /// a 1 % change of the distance slid before each segment, which only moves the
    /// integrator's error weights in this model, decides it.)
    #[test]
    fn dwell_fit_from_near_the_truth_reaches_the_noise_floor() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let rig = crate::io::rig::read_rig(&root.join("fixtures/models/si_rig.toml")).unwrap();
        let rec = root.join("fixtures/models/effect_dwell_time_noisy.csv");
        let signals = crate::identify::load_signals(&[rec], &rig, &mut |_| {}).unwrap();
        let Model::Belt(truth) =
            read_model(&root.join("fixtures/models/effect_dwell_time.toml")).unwrap().model
        else {
            panic!("a belt model")
        };
        let (f, p, n) = (&truth.friction, &truth.friction.t_plus, &truth.friction.t_minus);
        let base: Params = [p.ts_p, p.tmin_p, p.vmax_p, n.tinf_n, n.a1, n.a2, n.t1, n.t2, f.mu0];
        let lib = library();
        let e = lib.iter().find(|e| e.name() == "dwell_time").unwrap().as_ref();
        let fam = Family { rig: &rig.rig, effect: Some(e) };
        let build = |t: &[f64]| fam.build(t);
        let free = [false, false, false, true, true, true, true, true, true];
        let (segs, _) = refine::fittable_segments(&signals, &free);
        let settings = crate::identify::sim_settings();
        let fit_within = |iters: u64| {
            crate::identify::output_error::fit_output_error(
                &segs,
                space(Some(e), signals[0].dt, refine::ranges(&signals), &base, &free, &[0.15, 0.05], &build),
                &settings,
                &crate::identify::output_error::Until::converged(iters),
                None,
            )
            .unwrap()
        };
        let fit = fit_within(60);
        assert!(refine::at_noise_floor(fit.cost_per_sample, fit.samples), "cost {}", fit.cost_per_sample);
        assert!(!fit.capped, "{} iterations", fit.iterations);
        // One iteration is not enough from there: the fit says it stopped at its cap.
        let short = fit_within(1);
        assert!(short.capped && short.iterations == 1);
        let (g, tau) = (fit.theta[9], fit.theta[10]);
        assert!((g / 0.3 - 1.0).abs() < 0.05 && (tau / 0.05 - 1.0).abs() < 0.05, "g {g}, tau {tau}");
    }
}
