//! How a round scores its candidates: each effect fitted on top of the base model by
//! output error on the first two thirds of every recording, from the best of its starts,
//! and held against the base on the BIC and on the cost of the last third.

use super::effects::{Effect, Signature};
use super::{law, space, space_at, Family, BIC_MARGIN};
use crate::error::Result;
use crate::identify::fit::{self, Params};
use crate::identify::output_error::{self as oe, Evaluation, OeFit, Rough, ThetaStop, Until};
use crate::identify::reconstruct::Signals;
use crate::identify::refine::{self, Ranges};
use crate::identify::shooting::Segment;
use crate::identify::{all_observations, belt_model};
use crate::model::BeltRig;
use crate::sim::Settings;

/// A fitted candidate's scores: its BIC (up to a constant common to all fits, and
/// independent of the base), its held-out cost, whether an effect parameter ended at the
/// end of its range, and its fit's end on the training and held-out parts.
pub(super) struct Scored {
    pub criterion: f64,
    pub held: f64,
    pub bounded: bool,
    pub train: Evaluation,
    pub test: Evaluation,
}

/// Whether a candidate beats a base of BIC `base_bic` and held-out cost `held_b` on both
/// counts. (An effect whose fit ended at the end of a parameter's range, a time constant
/// at the sampling interval, was stopped by the range, not by the data: it stands in for
/// something else and is not selected.)
pub(super) fn passes(c: &Scored, base_bic: f64, held_b: f64, margin: f64) -> bool {
    !c.bounded
        && c.criterion - base_bic < -BIC_MARGIN
        && (held_b - c.held) / held_b.max(f64::MIN_POSITIVE) > margin
}

/// The segments the candidates are fitted on (those starting in the first two thirds of
/// each recording) and those they are scored on (the rest).
pub(super) fn split(signals: &[Signals], free: &[bool; 9]) -> (Vec<Segment>, Vec<Segment>) {
    let (segs, _) = refine::fittable_segments(signals, free);
    segs.into_iter().partition(|s| s.position < 2.0 / 3.0)
}

/// The parameters an effect adds to the base model (less those it replaces).
pub(super) fn added(e: &dyn Effect) -> f64 {
    e.params().len() as f64 - e.replaces().len() as f64
}

/// Everything a round's candidate fits share: the training and held-out segments, the
/// signatures read on both bases, and the tolerances the scores need.
pub(super) struct Scoring<'a> {
    pub rig: &'a BeltRig,
    pub signals: &'a [Signals],
    pub free: &'a [bool; 9],
    pub unrefined: &'a Params,
    pub settings: &'a Settings,
    pub lib: &'a [Box<dyn Effect>],
    /// The signatures on the base and on the equation-error fit, by library index.
    pub sigs: &'a [(usize, Signature)],
    pub sigs_u: &'a [(usize, Signature)],
    pub dt: f64,
    pub speeds: Ranges,
    pub train: Vec<Segment>,
    pub test: Vec<Segment>,
    pub n_train: f64,
    pub test_samples: usize,
    /// The held-out gain a candidate needs: three standard deviations of the held-out
    /// cost under the noise alone.
    pub margin: f64,
    score_ftol: f64,
    data_start: Params,
}

impl<'a> Scoring<'a> {
    /// The scoring of candidates on `signals` against `base`; `None` where the
    /// recordings have no segments to train or to hold out.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        rig: &'a BeltRig,
        signals: &'a [Signals],
        free: &'a [bool; 9],
        base: &Params,
        unrefined: &'a Params,
        settings: &'a Settings,
        lib: &'a [Box<dyn Effect>],
        sigs: &'a [(usize, Signature)],
        sigs_u: &'a [(usize, Signature)],
    ) -> Option<Scoring<'a>> {
        let (train, test) = split(signals, free);
        if train.is_empty() || test.is_empty() {
            return None;
        }
        // The scoring fits (of the base and the candidates on the training part) need
        // their BIC to a tenth of its margin, no more: a step gaining less than that,
        // N ln(c / c') < 0.1 margin = 1, ends them. A BIC difference below 2 is "not
        // worth more than a bare mention" (Kass and Raftery 1995), and the margin itself
        // is 10. (The selected effect's refit on all data is resolved as identify's is.)
        let n_train = 2.0 * train.iter().map(|s| s.x.len()).sum::<usize>() as f64;
        let test_samples: usize = test.iter().map(|s| s.x.len()).sum();
        Some(Scoring {
            rig,
            signals,
            free,
            unrefined,
            settings,
            lib,
            sigs,
            sigs_u,
            dt: signals[0].dt,
            speeds: refine::ranges(signals),
            margin: 3.0 * (2.0f64 / (2.0 * test_samples as f64)).sqrt(),
            score_ftol: 0.1 * BIC_MARGIN / n_train,
            data_start: fit::start(&all_observations(signals, rig), base),
            train,
            test,
            n_train,
            test_samples,
        })
    }

    fn until(&self, iters: u64, stop: Option<ThetaStop>) -> Until {
        Until { iters, ftol: self.score_ftol, stop, stderr: false }
    }

    /// The base alone fitted on the training part from `p` (evaluated there already,
    /// `seed`).
    pub fn fit_base(&self, p: &Params, seed: Option<Evaluation>) -> Result<OeFit> {
        let none = Family { rig: self.rig, effect: None };
        let build = |t: &[f64]| none.build(t);
        oe::fit_output_error(
            &self.train,
            space(None, self.dt, self.speeds, p, self.free, &[], &build),
            self.settings,
            &self.until(10, None),
            seed,
        )
    }

    /// The base model's cost at `theta` on the held-out part.
    pub fn held_out(&self, theta: &[f64]) -> f64 {
        oe::segments_cost(&belt_model(self.rig, &fit::base_of(theta)), &self.test, self.settings)
    }

    /// BIC of a Gaussian likelihood with the variance fitted too, N ln(ssr / N), less a
    /// constant: to first order, at a cost of 1 per sample, the chi-square difference;
    /// independent of the noise scale the recording's estimate gives; and off the floor
    /// the misfit the base leaves counts as noise, so that a gain a base far from its
    /// data would make with any extra freedom is not taken for an effect.
    pub fn bic(&self, ssr: f64) -> f64 {
        self.n_train * ssr.max(f64::MIN_POSITIVE).ln()
    }

    /// Whether candidate `k`'s signature is read on the equation-error base: where it is
    /// measured only there, or stronger there.
    pub fn on_unrefined(&self, k: usize) -> bool {
        let (zu, zr) = (&self.sigs_u[k].1, &self.sigs[k].1);
        if zu.measured != zr.measured {
            zu.measured
        } else {
            zu.z > zr.z
        }
    }

    /// The data's own start for a law fit: the base's parameters where the candidates
    /// move them, the equation-error start elsewhere.
    pub fn law_base(&self, base: &[f64]) -> Params {
        let mut law_base = fit::base_of(base);
        for i in (0..fit::N_BASE).filter(|&i| self.free[i]) {
            law_base[i] = self.data_start[i];
        }
        law_base
    }

    /// The equation-error fit of base and effect `k` together from `base`, the
    /// signature's start read on the base it is stronger on.
    pub fn law_fit(&self, k: usize, base: &Params) -> law::Law {
        let e = self.lib[self.sigs[k].0].as_ref();
        let fam = Family { rig: self.rig, effect: Some(e) };
        let build = |t: &[f64]| fam.build(t);
        let sig = if self.on_unrefined(k) { &self.sigs_u[k].1 } else { &self.sigs[k].1 };
        law::fit_law(
            &space(Some(e), self.dt, self.speeds, base, self.free, &sig.start, &build),
            self.signals,
            100,
        )
    }

    /// Candidate `k` fitted on the training part on top of the base fit `b` and scored:
    /// from the best of its starts on both bases and its law fit (`law`, if made from
    /// the same base already), tried again from the other base where it stalls above
    /// the base's own cost, and fitted on where it leads. Returns its scores and its fit.
    pub fn candidate(&self, k: usize, b: &OeFit, law: Option<(law::Law, Params)>) -> Result<(Scored, OeFit)> {
        let (dt, speeds, free, settings, train, test) =
            (self.dt, self.speeds, self.free, self.settings, &self.train, &self.test);
        let sig = &self.sigs[k].1;
        let e = self.lib[self.sigs[k].0].as_ref();
        let fam = Family { rig: self.rig, effect: Some(e) };
        let build = |t: &[f64]| fam.build(t);
        // Starts: the effect's starts on both bases (the refinement may have absorbed
        // the effect into the branches, a static value raised by a spike at zero speed,
        // where the equation-error fit had not), each read from that base's residuals,
        // and the equation-error fit of base and effect together from the data's own
        // start. The start the training data like best, then the fit from there. `on` is
        // the base the signature is stronger on, `other` the other (a signature measured
        // on one base only is read there): a fit that stalls is tried again from the
        // best start of the base it did not start on.
        let ((on, sig), (other, sig_other)) = if self.on_unrefined(k) {
            ((&self.unrefined[..], &self.sigs_u[k].1), (&b.theta[..fit::N_BASE], sig))
        } else {
            ((&b.theta[..fit::N_BASE], sig), (&self.unrefined[..], &self.sigs_u[k].1))
        };
        // The effect's starts on a base, each evaluated on the training part where the
        // fit starts (its velocity constants lifted by `space`). (Ranked by a rough
        // cost, see `Rough`; the start taken is then evaluated in full, from there.)
        let score = |theta: Vec<f64>| {
            let theta = space_at(Some(e), dt, speeds, free, &theta, &build).theta;
            (oe::rough(&build(&theta), train, settings), theta)
        };
        let evaluated = |(r, theta): (Rough, Vec<f64>)| oe::evaluate(&build, theta, train, settings, Some(r));
        let on_base = |p: &[f64], sig: &Signature| -> Vec<(Rough, Vec<f64>)> {
            e.starts(sig).into_iter().map(|st| score(p.iter().cloned().chain(st).collect())).collect()
        };
        let at = self.law_base(&b.theta);
        let law_start = match law {
            Some((l, base)) if base == at => l.theta,
            _ => self.law_fit(k, &at).theta,
        };
        // An effect parameter at the end of its range.
        let transforms = e.transforms(dt);
        let dead: ThetaStop = std::sync::Arc::new(move |theta: &[f64]| {
            transforms.iter().enumerate().any(|(j, t)| t.at_bound(theta[fit::N_BASE + j]))
        });
        // A start with a free parameter at the end of its range (an amplitude the
        // equation-error fit drove to zero) has no derivative there and cannot leave it:
        // it is taken only where no other start is left.
        let live = |theta: &[f64]| {
            // (The velocity constants are lifted off zero by `space`.)
            (0..fit::N_BASE).all(|i| !free[i] || fit::SPEEDS.contains(&i) || theta[i] > 1e-30) && !dead(theta)
        };
        let best_live = |mut starts: Vec<(Rough, Vec<f64>)>| {
            if starts.iter().any(|s| live(&s.1)) {
                starts.retain(|s| live(&s.1));
            }
            starts.into_iter().min_by(|a, b| a.0.cost.total_cmp(&b.0.cost)).map(evaluated)
        };
        // The starts on both bases: where the signature is weaker the base may already
        // sit next to the effect's optimum (or, for an effect the data do not hold, next
        // to the base's own, which the fit then finds at once).
        let starts_on = on_base(on, sig);
        let starts_other = on_base(other, sig_other);
        let mut starts: Vec<_> = starts_on.iter().chain(&starts_other).cloned().collect();
        starts.push(score(law_start));
        let first = best_live(starts).expect("the law start at least");
        let first_on_other = starts_other.iter().any(|s| s.1 == first.theta);
        // A fit that drives an effect parameter to the end of its range is ended there:
        // such a candidate is not selected (`passes`), and a parameter out there has no
        // gradient to come back with (e^-15 of its slope).
        // (A long recording's fits go through a subset of its cycles first.)
        let space_of = |theta: Vec<f64>| space_at(Some(e), dt, speeds, free, &theta, &build);
        let fit_from = |start: Evaluation, iters: u64| {
            let theta = start.theta.clone();
            let until = self.until(iters, Some(dead.clone()));
            refine::fit_through_subset(train, theta, &space_of, settings, &until, Some(start))
        };
        let mut c = fit_from(first, 15)?;
        // The model on the held-out part, and its cost there.
        let on_test = |c: &OeFit| oe::evaluate(&build, c.theta.clone(), test, settings, None);
        let mut at_test = on_test(&c);
        // A fit that ends above the base's own cost on training has stalled in a valley:
        // it is tried again from the best start on the base it did not start on (with the
        // starts read from that base's residuals), and the better stands. (Not one that
        // ended at the end of a parameter's range: the data drove the effect out of the
        // model.)
        if c.cost_per_sample > b.cost_per_sample && !dead(&c.theta) {
            let retry = if first_on_other { starts_on } else { starts_other };
            if let Some(start) = best_live(retry) {
                let again = fit_from(start, 15)?;
                if again.ssr < c.ssr {
                    c = again;
                    at_test = on_test(&c);
                }
            }
        }
        // A candidate that explains more than half of the base model's cost above the
        // noise floor leads, and unless it already predicts the held-out part to the
        // noise it is fitted on until it stops improving: a leader left short of its
        // optimum would be scored, and refitted, from the wrong place, and only one at
        // the noise floor ends the search.
        if !refine::at_noise_floor(c.cost_per_sample, c.samples)
            && !refine::at_noise_floor(at_test.cost_per_sample(), self.test_samples)
            && c.cost_per_sample - 1.0 < 0.5 * (b.cost_per_sample - 1.0)
        {
            let more = fit_from(c.end.clone(), 40)?;
            if more.ssr < c.ssr {
                c = more;
                at_test = on_test(&c);
            }
        }
        let sc = Scored {
            criterion: self.bic(c.ssr) + added(e) * self.n_train.ln(),
            held: at_test.cost_per_sample(),
            bounded: dead(&c.theta),
            train: c.end.clone(),
            test: at_test,
        };
        Ok((sc, c))
    }
}
