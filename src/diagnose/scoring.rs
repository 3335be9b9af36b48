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
/// independent of the base), its held-out residuals, whether an effect parameter ended
/// at the end of its range, and its fit's end on the training and held-out parts.
pub(super) struct Scored {
    pub criterion: f64,
    pub held: HeldOut,
    pub bounded: bool,
    pub train: Evaluation,
    pub test: Evaluation,
}

/// A model on the held-out part: the sum of its squared scaled residuals on each
/// held-out segment (a cycle), and the samples they score.
#[derive(Clone, Debug)]
pub(super) struct HeldOut {
    ssr: Vec<f64>,
    samples: usize,
}

/// One-sided tail of the held-out test: P(Z > 3), three standard deviations of a normal.
const HELD_TAIL: f64 = 1.349_898_031_630_093_3e-3;

impl HeldOut {
    pub fn of(e: &Evaluation) -> HeldOut {
        HeldOut { ssr: e.segment_ssr(), samples: e.samples }
    }
    /// Cost per scored sample.
    pub fn cost(&self) -> f64 {
        self.ssr.iter().sum::<f64>() / (2.0 * self.samples.max(1) as f64)
    }
    /// The relative gain of `other` over this model on the held-out part, and the margin
    /// it must clear: the smaller of two bounds on the gain a model that adds nothing
    /// makes, each at about three standard deviations.
    /// - Paired: the gain is the sum over the G held-out segments of `d_s`, this model's
    ///   squared residuals less the other's, and its bound `t se`, `se^2 = G/(G-1) sum
    ///   (d_s - mean d)^2` the spread of that sum (each segment, a cycle, one observation
    ///   of the difference: its noise is independent of the training fits, its initial
    ///   state its own), `t` Student's for G-1 degrees of freedom at [`HELD_TAIL`]
    ///   (Diebold and Mariano, J. Bus. Econ. Stat. 13 (1995) 253-263, with the segments
    ///   as blocks). The noise both models leave cancels.
    /// - Unpaired: three standard deviations of the held-out cost itself under the noise,
    ///   `3 sqrt(2 / n)` relative over its n residuals. With `d = 2 r delta - delta^2`
    ///   (delta the two predictions' difference) a model that adds nothing gains on
    ///   average `-sum delta^2` with a spread of `2 sqrt(sum delta^2)` (unit noise), so
    ///   this bound lies `sqrt(3 sqrt(2 n))` spreads or more above its mean: far out
    ///   whatever the segment count, where few segments leave the paired spread unknown.
    ///
    /// (`other` scored on other segments: no gain, an infinite margin.)
    pub fn gain(&self, other: &HeldOut) -> (f64, f64) {
        let g = self.ssr.len();
        let total: f64 = self.ssr.iter().sum();
        if other.ssr.len() != g || other.samples != self.samples || !(total > 0.0) {
            return (0.0, f64::INFINITY);
        }
        let d: Vec<f64> = self.ssr.iter().zip(&other.ssr).map(|(a, b)| a - b).collect();
        let unpaired = 3.0 * (2.0 / (2.0 * self.samples as f64)).sqrt();
        let sum: f64 = d.iter().sum();
        let gain = sum / total;
        if g < 2 {
            return (gain, unpaired);
        }
        let mean = sum / g as f64;
        let var = g as f64 / (g as f64 - 1.0) * d.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
        let t = crate::stats::student_isf(HELD_TAIL, g as f64 - 1.0);
        (gain, unpaired.min(t * var.sqrt() / total))
    }
    /// Whether `other` predicts the held-out part better than this model beyond its
    /// margin ([`HeldOut::gain`]).
    pub fn beaten_by(&self, other: &HeldOut) -> bool {
        let (gain, margin) = self.gain(other);
        gain > margin
    }
}

/// Whether a candidate beats a base of BIC `base_bic` and held-out residuals `held_b` on
/// both counts. (An effect whose fit ended at the end of a parameter's range, a time
/// constant at the sampling interval, was stopped by the range, not by the data: it
/// stands in for something else and is not selected.)
pub(super) fn passes(c: &Scored, base_bic: f64, held_b: &HeldOut) -> bool {
    !c.bounded && c.criterion - base_bic < -BIC_MARGIN && held_b.beaten_by(&c.held)
}

/// The segments the candidates are fitted on (those starting in the first two thirds of
/// each recording) and those they are scored on (the rest).
pub(super) fn split(signals: &[Signals], free: &[bool; 9]) -> (Vec<Segment>, Vec<Segment>) {
    let (segs, _) = refine::fittable_segments(signals, free);
    segs.into_iter().partition(|s| s.position < 2.0 / 3.0)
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

    /// The base model at `theta` on the held-out part.
    pub fn held_out(&self, theta: &[f64]) -> HeldOut {
        let model = belt_model(self.rig, &fit::base_of(theta));
        HeldOut::of(&oe::evaluate_model(&model, Vec::new(), &self.test, self.settings, None))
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
        // optimum would be scored, and refitted, from the wrong place, and (on a base at
        // the noise floor) only one at the noise floor ends the search.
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
            criterion: self.bic(c.ssr) + e.added() * self.n_train.ln(),
            held: HeldOut::of(&at_test),
            bounded: dead(&c.theta),
            train: c.end.clone(),
            test: at_test,
        };
        Ok((sc, c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A base's per-segment sums of squares at a cost of 1 per sample (two residuals a
    /// sample), and another model's on the same segments.
    fn pair(base: Vec<f64>, other: Vec<f64>) -> (HeldOut, HeldOut) {
        let samples = (base.iter().sum::<f64>() / 2.0).round() as usize;
        (HeldOut { ssr: base, samples }, HeldOut { ssr: other, samples })
    }

    /// A gain the same on every segment has no spread: it clears a zero margin; one
    /// that changes sign from segment to segment, summing to nothing, clears none.
    #[test]
    fn a_steady_gain_passes_and_a_wavering_one_does_not() {
        let ssr = vec![1000.0, 1200.0, 1100.0, 1300.0, 900.0];
        let (base, steady) = pair(ssr.clone(), ssr.iter().map(|s| s - 10.0).collect());
        let (gain, margin) = base.gain(&steady);
        assert!((gain - 50.0 / 5500.0).abs() < 1e-12 && margin.abs() < 1e-12);
        let (_, wavering) =
            pair(ssr.clone(), ssr.iter().zip([10.0, -10.0, 10.0, -10.0, 0.0]).map(|(s, d)| s + d).collect());
        let (gain, margin) = base.gain(&wavering);
        assert!(gain.abs() < 1e-12 && margin > 0.0);
        assert!(!base.beaten_by(&wavering));
    }

    /// The paired margin by hand: d = (1, 2, 3), mean 2, se^2 = 3/2 (1 + 0 + 1) = 3,
    /// t = 19.2067 (Student's, 2 degrees of freedom, at P(Z > 3); SciPy's t.isf), below
    /// the unpaired 3 sqrt(1 / 1503) = 0.077 relative.
    #[test]
    fn the_margin_is_t_times_the_paired_spread() {
        let (base, other) = pair(vec![1001.0, 1002.0, 1003.0], vec![1000.0; 3]);
        let (gain, margin) = base.gain(&other);
        assert!((gain - 6.0 / 3006.0).abs() < 1e-12);
        assert!((margin - 19.206744 * 3f64.sqrt() / 3006.0).abs() < 1e-9, "{margin}");
    }

    /// Two segments cannot tell the spread of a gain (the paired bound is 21 times the
    /// cost here): a gain of four fifths of the cost passes by the unpaired bound,
    /// 3 sqrt(1 / 5500) = 0.040.
    #[test]
    fn a_large_gain_on_few_segments_passes_by_the_unpaired_bound() {
        let (base, other) = pair(vec![5000.0, 6000.0], vec![1000.0, 1000.0]);
        let (gain, margin) = base.gain(&other);
        assert!((gain - 9000.0 / 11000.0).abs() < 1e-12);
        assert!((margin - 3.0 / 5500f64.sqrt()).abs() < 1e-9, "{margin}");
        assert!(base.beaten_by(&other));
    }

    /// Under the null (two models whose per-segment differences are noise about zero) the
    /// test passes in about [`HELD_TAIL`] of trials: 20 000 trials of 12 segments, each
    /// difference Gaussian, pass at 0.135 % (27 expected; within four binomial standard
    /// deviations, 5.2). A gain of six paired spreads on 400 segments passes nearly
    /// always (its threshold, 3.0 spreads, lies 3 below the mean gain).
    #[test]
    fn the_test_has_its_size_under_the_null() {
        let (trials, g) = (20_000usize, 12usize);
        let noise = crate::signal::noise::gaussian(trials * g, 7);
        let passed = (0..trials)
            .filter(|t| {
                let (base, other) = pair(vec![100.0; g], (0..g).map(|s| 100.0 - noise[t * g + s]).collect());
                base.beaten_by(&other)
            })
            .count();
        let expected = HELD_TAIL * trials as f64;
        assert!(
            (passed as f64 - expected).abs() < 4.0 * expected.sqrt(),
            "{passed} passed, {expected:.0} expected"
        );
        let g = 400;
        let noise = crate::signal::noise::gaussian(100 * g, 8);
        let shift = 6.0 / (g as f64).sqrt();
        let passed = (0..100)
            .filter(|t| {
                let (base, other) =
                    pair(vec![100.0; g], (0..g).map(|s| 100.0 - shift - noise[t * g + s]).collect());
                base.beaten_by(&other)
            })
            .count();
        assert!(passed >= 95, "{passed} of 100");
    }
}
