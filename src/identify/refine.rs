//! Output-error refinement of the base model: the friction parameters fitted to the
//! measured x and phi through the simulator, with no derivative of the measurement in
//! the cost. Which parameters are free and within what ranges, which of several starts
//! the fit goes on from, and how a long recording is fitted on a subset first.

use super::belt_model;
use super::fit::{
    base_of, live_columns, uncertainty, widening, About, Fit, Params, Spread, Warning, A1, A2, MU0, NAMES,
    SPEEDS, TINF_N, TMIN_P, TS_P, VMAX_P,
};
use super::output_error::*;
use super::reconstruct::Signals;
use super::shooting::{segments, Segment};
use super::space::{Space, Transform};
use crate::error::Result;
use crate::model::{BeltModel, BeltRig};
use crate::sim::Settings;

/// What the refinement did.
#[derive(Clone, Debug)]
pub struct Refined {
    pub fit: Fit,
    pub segments: usize,
    /// Cost per scored sample (squared residual scaled by the sensor noise): near 1
    /// when the model explains the measurement down to its noise.
    pub cost_per_sample_before: f64,
    pub cost_per_sample: f64,
    pub samples: usize,
    /// The fit's segments and its end on them, for a fit that starts there.
    pub(crate) segs: Vec<Segment>,
    pub(crate) end: Evaluation,
    /// The starts it ranked (the start it refined from first): a refit of the model with
    /// an effect added ranks them again.
    pub(crate) starts: Vec<Params>,
    /// Whether the stick phases pinned the level of a branch too few cycles slip on
    /// (its shape is then the start's; otherwise the whole branch is a mirror).
    pub(crate) pinned: bool,
}

impl Refined {
    /// Cost per scored sample of any `model` on the refinement's own segments, each
    /// segment's state solved for it: the fitted model's is `cost_per_sample`, so another
    /// model (the truth that made a synthetic recording) is judged on the same footing.
    /// Each segment's state is solved from its own start and from the fit's solved state
    /// there, and the better taken: a local solve from one start alone can end on
    /// another cycle for a model that did not walk there with the fit.
    pub fn cost_of(&self, model: &BeltModel, settings: &Settings) -> f64 {
        let per = self.segment_costs(model, settings);
        per.iter().sum::<f64>() / (2.0 * self.samples.max(1) as f64)
    }

    /// Squared scaled residual of each segment under `model` (as [`Refined::cost_of`]).
    pub fn segment_costs(&self, model: &BeltModel, settings: &Settings) -> Vec<f64> {
        let own = evaluate_model(model, Vec::new(), &self.segs, settings, None);
        let from_fit = Rough { cost: f64::NAN, nuis: self.end.nuis.clone() };
        let warm = evaluate_model(model, Vec::new(), &self.segs, settings, Some(from_fit));
        own.segment_ssr().into_iter().zip(warm.segment_ssr()).map(|(a, b)| a.min(b)).collect()
    }
}

/// Which branches the output-error fit can use: those the equation-error fit
/// identified, and those that at least five cycles slip on (a reversal that the
/// guarded equation-error samples miss still shows in the motion).
pub(crate) fn branch_support(signals: &[Signals], identified: &[bool; 9]) -> [bool; 2] {
    let all = segments(signals);
    let count = |k: usize| all.iter().filter(|s| s.slips[k]).count();
    [identified[0] || count(0) >= 5, identified[3] || count(1) >= 5]
}

/// The free parameters of the output-error fit: every parameter of a branch the data
/// support, mu0, and with `levels` the level of a branch they do not (Ts_p of T+,
/// Tinf_n of T-): a branch too few cycles slip on still bounds every stick phase from
/// its side, and where the normal force is low at a stick (the angle body pulled back,
/// on a belt at v_b > 0 at the end of each backward slip) that bound decides whether the
/// block sticks or slips on; held at a mirror of the other branch it biases every
/// parameter the fit moves. (Only the refit from the held force frees it: where no stick
/// comes near it, its column is zero or, where a difference step just touches one,
/// noise that keeps a fit from converging.) The equation-error fit's flags do not hold a
/// parameter: one it drove to a dead end (two equal exponentials, a vmax_p below every
/// slip) is where the motion moves it. Only a vmax_p at or beyond the fastest slip with
/// v_rel > 0 stays held (every start has it below; the ranking's or the subset's fit may
/// move it there): beyond it only the slope of T+ is seen. `known` are the supported
/// branches ([`branch_support`]), `fastest` that slip.
pub(crate) fn free_parameters(known: [bool; 2], fastest: f64, start: &[f64], levels: bool) -> Vec<usize> {
    (0..9)
        .filter(|&i| match i {
            2 => known[0] && start[2] < fastest,
            0 => known[0] || levels,
            1 => known[0],
            3 => known[1] || levels,
            4..=7 => known[1],
            _ => true,
        })
        .collect()
}

/// With vmax_p held (`vmax_free` false) or at the fastest slip or beyond, Tmin_p is the
/// line's value there: the slope of T+ over the speeds reached is what the data
/// determine, and Tmin_p and vmax_p lose their standard errors, with a warning. Whether
/// it applied.
pub(crate) fn extrapolated_kink(
    vmax_free: bool,
    params: &[f64],
    fastest: f64,
    stderr: &mut [f64],
    warnings: &mut Vec<Warning>,
) -> bool {
    if vmax_free && params[VMAX_P] < 0.99 * fastest {
        return false;
    }
    for i in [TMIN_P, VMAX_P] {
        stderr[i] = f64::NAN;
    }
    warnings.push(Warning::new(
        About::Uncertainty,
        "Tmin_p and vmax_p have no standard error: with vmax_p at the fastest slip or beyond, Tmin_p is the line's value there, \
         and the slope of T+ over the speeds reached is what the data determine",
    ));
    true
}

/// T+ in `theta` carried on as the line it is below vmax_p through `fastest` (vmax_p
/// there, Tmin_p where the line is): the alternative to a kink inside the speeds
/// reached. `None` where the line would fall below zero before it.
pub(crate) fn carried_on(theta: &mut [f64], fastest: f64) -> Option<()> {
    let slope = (theta[TS_P] - theta[TMIN_P]) / theta[VMAX_P];
    let tmin = theta[TS_P] - slope * fastest;
    (tmin > 0.0 && slope.is_finite()).then(|| {
        theta[TMIN_P] = tmin;
        theta[VMAX_P] = fastest;
    })
}

/// The warning that Tmin_p and vmax_p have no standard error, where the output-error
/// `fit` on `segs` has T+ level off inside the speeds reached (vmax_p below `fastest`)
/// and the data do not tell that kink from the line carried on ([`carried_on`]): the
/// fit again from the line with vmax_p held there (`held`, the space of a theta with
/// vmax_p at the fastest slip), five iterations, a profile. The data tell the kink where
/// the line costs more than the fit by what moving vmax_p two of its standard errors
/// would: a gap (in the squared scaled residuals) above `4 chi2 widen^2`, `widen` the
/// cluster-robust standard error of vmax_p over the classical one. A standard error from
/// the Jacobian is a promise only where the cost is quadratic; where T+ may level off
/// anywhere from inside the speeds reached to beyond them, it is flat on one side.
/// `None` where they do tell it, or vmax_p is held or beyond.
pub(crate) fn untold_kink<'a>(
    fit: &OeFit,
    segs: &[Segment],
    held: &dyn Fn(Vec<f64>) -> Space<'a>,
    fastest: f64,
    settings: &Settings,
) -> Result<Option<Warning>> {
    let (theta, vmax) = (&fit.theta, fit.theta[VMAX_P]);
    let (Some(j), Some(k)) = (fit.jacobian.as_deref(), fit.free.iter().position(|&i| i == VMAX_P)) else {
        return Ok(None);
    };
    let live = live_columns(j);
    let Some(k) = live.iter().position(|&c| c == k).filter(|_| vmax < 0.99 * fastest) else {
        return Ok(None);
    };
    let residuals = fit.end.residuals.concat();
    let clusters = cycle_clusters(&fit.end.residuals);
    let spread = Spread { residuals: &residuals, clusters: &clusters, resolution: 0.0, strict: true };
    let Some((_, widen)) = widening(&j.select_columns(&live), fit.chi2, &spread) else {
        return Ok(None);
    };
    let mut line = theta.clone();
    if carried_on(&mut line, fastest).is_none() {
        return Ok(None);
    }
    let until = Until { iters: 5, ftol: 1e-4, stop: None, stderr: false };
    let gap = fit_output_error(segs, held(line), settings, &until, None)?.ssr - fit.ssr;
    let bound = 4.0 * fit.chi2 * widen[k].powi(2);
    // (A gap that is not a number tells nothing: no standard error then either.)
    Ok((!(gap > bound)).then(|| {
        Warning::new(
            About::Uncertainty,
            format!(
                "Tmin_p and vmax_p have no standard error: T+ levelling off at vmax_p = {vmax:.4} m/s, inside the speeds \
                 reached (to {fastest:.4} m/s), fits no better than its line carried on through them (by {gap:.1} in \
                 chi-square, {bound:.1} for two standard errors): the slope of T+ over the speeds reached is what the \
                 data determine"
            ),
        )
    }))
}

/// The fastest slip with v_rel > 0 among the equation-error fit's samples [m/s].
pub(crate) fn fastest_forward_slip(signals: &[Signals]) -> f64 {
    signals.iter().flat_map(|s| s.slip_samples().into_iter().map(move |i| s.v_rel[i])).fold(0.0, f64::max)
}

/// The segments of the recordings that a model with the supported branches can fit: a
/// segment that slips on a branch no data support cannot be fitted by any value of the
/// free parameters, so it is left out (and counted).
pub(crate) fn fittable_segments(signals: &[Signals], identified: &[bool; 9]) -> (Vec<Segment>, usize) {
    let known = branch_support(signals, identified);
    let fittable = |s: &Segment| (known[0] || !s.slips[0]) && (known[1] || !s.slips[1]);
    let all = segments(signals);
    let dropped = all.iter().filter(|s| !fittable(s)).count();
    (all.into_iter().filter(fittable).collect(), dropped)
}

/// Cycles a start is ranked on, about: spread over the recordings, enough that one
/// cycle's misfit does not decide, few enough that ranking costs a fraction of the fit.
pub(crate) const PROBE: usize = 16;

/// Starts that go on from the first round of short fits on the probe cycles.
pub(crate) const KEEP: usize = 3;

/// About `n` of the segments, spread evenly over them, and among them at least a
/// quarter of `n` (or all there are) of those that slip on each branch: a branch that
/// only a few cycles exercise (the overshoot of a reversal) is otherwise left out, and
/// its constants, free and uninformed there, go anywhere a fit on the few sends them.
pub(crate) fn spread(segs: &[Segment], n: usize) -> Vec<Segment> {
    let stride = (segs.len() / n.max(1)).max(1);
    let mut picked: Vec<bool> = (0..segs.len()).map(|i| i % stride == 0).collect();
    for branch in 0..2 {
        let on: Vec<usize> = (0..segs.len()).filter(|&i| segs[i].slips[branch]).collect();
        let want = (n / 4).max(1).min(on.len());
        let have = on.iter().filter(|&&i| picked[i]).count();
        if have < want {
            let step = (on.len() / want).max(1);
            for &i in on.iter().step_by(step).take(want - have) {
                picked[i] = true;
            }
        }
    }
    segs.iter().zip(&picked).filter(|(_, &p)| p).map(|(s, _)| s.clone()).collect()
}

/// Whether a cost per scored sample is at the noise floor: within five standard
/// deviations of a chi-square per sample over `samples` samples (two residuals each).
pub(crate) fn at_noise_floor(cost: f64, samples: usize) -> bool {
    cost <= 1.0 + 5.0 * (2.0 / samples as f64).sqrt()
}

/// The cost per sample (the residual's variance over the noise's) above which the exported
/// model is said not to explain the recording: at twice the noise variance half the
/// residual is the model's, far beyond what an error of a few percent in the noise level
/// read off the recording makes. Between the noise floor and this, a model may still
/// lack something small (the diagnosis weighs that); beyond it, something is certainly
/// missing or the fit did not reach its optimum (identify warns).
pub const MISFIT: f64 = 2.0;

/// The refinement's start: `start` (the equation-error fit, or the refit of a model with
/// an effect) and the `alternatives` are ranked by their rough output-error cost on a
/// spread subset of the cycles; unless the best is at the noise floor already, each is
/// fitted there for three iterations (in that order, until one reaches the noise floor),
/// the best [`KEEP`] of those ten more, and the lowest end is taken (the rough cost of a
/// start far from the data does not rank its valley; a few iterations do). A start whose velocity constants lie
/// outside the speeds reached has no gradient to come back with (a vmax_p below every
/// slip holds T+ flat), so a local fit from one start ends where that start put it.
pub(crate) fn choose_start<'a>(
    segs: &[Segment],
    start: &[f64],
    alternatives: &[Vec<f64>],
    build: &(dyn Fn(&[f64]) -> BeltModel + Sync),
    space: &dyn Fn(Vec<f64>) -> Space<'a>,
    settings: &Settings,
) -> Result<Vec<f64>> {
    if alternatives.is_empty() {
        return Ok(start.to_vec());
    }
    let probe = spread(segs, PROBE);
    let samples: usize = probe.iter().map(|s| s.x.len()).sum();
    let mut ranked: Vec<(f64, Vec<f64>)> = std::iter::once(start)
        .chain(alternatives.iter().map(Vec::as_slice))
        .map(|p| (rough(&build(p), &probe, settings).cost, p.to_vec()))
        .filter(|(c, _)| c.is_finite())
        .collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    match ranked.first() {
        None => return Ok(start.to_vec()),
        Some((c, p)) if at_noise_floor(*c, samples) => return Ok(p.clone()),
        _ => {}
    }
    // Successive halving: every start a few iterations, then the best KEEP further.
    let short = |p: Vec<f64>, iters: u64, settings: &Settings| {
        let until = Until { iters, ftol: 1e-4, stop: None, stderr: false };
        fit_output_error(&probe, space(p), settings, &until, None).map(|f| (f.ssr, f.theta))
    };
    // (In the order of their rough costs; one that reaches the noise floor ends the round.)
    // Every start of the round gets the same work, as successive halving gives its arms
    // (K. Jamieson and A. Talwalkar, AISTATS 2016): its short fit may spend up to twice
    // the simulation steps of the first one's. A start far off needs many times that (its
    // every nuisance solve creeps, its trial models are stiff); its fit is ranked where
    // that work left it (a simulation past it fails, and the fit with it).
    let mut round: Vec<(f64, Vec<f64>)> = Vec::new();
    let mut work: Option<u64> = None;
    for (_, p) in ranked {
        let (bounded, part) = settings.with_part(work.map_or(u64::MAX, |w| 2 * w));
        let fit = short(p, 3, &bounded)?;
        work.get_or_insert(part.spent().max(1));
        if at_noise_floor(fit.0 / (2.0 * samples as f64), samples) {
            return Ok(fit.1);
        }
        round.push(fit);
    }
    round.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(f64, Vec<f64>)> = None;
    for (_, p) in round.into_iter().take(KEEP) {
        let fit = short(p, 10, settings)?;
        if best.as_ref().is_none_or(|b| fit.0 < b.0) {
            best = Some(fit);
        }
    }
    Ok(best.map_or_else(|| start.to_vec(), |b| b.1))
}

/// The fit on all of `segs` from `theta0` (evaluated there already as `seed`, if given),
/// converged, with standard errors: [`fit_through_subset`] to the refinement's
/// convergence.
pub(crate) fn fit_from<'a>(
    segs: &[Segment],
    theta0: Vec<f64>,
    space: &dyn Fn(Vec<f64>) -> Space<'a>,
    settings: &Settings,
    seed: Option<Evaluation>,
) -> Result<OeFit> {
    fit_through_subset(segs, theta0, space, settings, &Until::converged(REFINE_ITERS), seed)
}

/// The fit on all of `segs` from `theta0` (evaluated there already as `seed`, if given)
/// until `until` ends it. A long recording (at least twice [`SUBSET`] cycles) is fitted
/// first on a subset of its cycles spread over it (every k-th, k = N / SUBSET: SUBSET to
/// 2 SUBSET - 1 of them), under the same `until`: from that optimum, a few of the full
/// fit's standard errors away, the fit on all cycles ends in a few iterations, where
/// from the start every iteration on all of them would travel the whole way.
pub(crate) fn fit_through_subset<'a>(
    segs: &[Segment],
    theta0: Vec<f64>,
    space: &dyn Fn(Vec<f64>) -> Space<'a>,
    settings: &Settings,
    until: &Until,
    seed: Option<Evaluation>,
) -> Result<OeFit> {
    let stride = segs.len() / SUBSET;
    let (theta0, seed) = if stride >= 2 {
        let subset = spread(segs, segs.len() / stride);
        let on_subset = Until { stderr: false, ..until.clone() };
        (fit_output_error(&subset, space(theta0), settings, &on_subset, None)?.theta, None)
    } else {
        (theta0, seed)
    };
    fit_output_error(segs, space(theta0), settings, until, seed)
}

/// The base model's parameter space with `free` parameters, each within `ranges`.
///
/// The velocity constants (vmax_p, t1, t2) stay between the stick threshold and
/// [`CEILING`] times the fastest slip. Below the threshold no slip sample sees the shape
/// they give their branch, and a branch that falls over 1e-13 m/s makes every simulation
/// stiff (seconds a cycle) for nothing; a free one starts at least at twice it. Far above
/// the fastest slip an exponential is a straight line over the speeds reached (its
/// constant and amplitude tell only their ratio, its offset joins Tinf_n's), so a
/// constant that runs away there is stopped at the ceiling instead of growing without
/// end. A held one is raised only as far as the slip samples cannot tell (vmax_p to the
/// threshold, an exponential's constant to a tenth of it, e^-10 at the threshold).
///
/// The friction levels (Ts_p, Tmin_p, Tinf_n, A1, A2) stay below [`LEVELS`] times the
/// largest spring force: a static limit above every force the springs apply never
/// lets go, and any larger value does the same, so a level the few slips on a branch
/// leave free stops there instead of running away.
pub(crate) fn base_space<'a>(
    base: &Params,
    mut free: Vec<usize>,
    ranges: Ranges,
    build: &'a (dyn Fn(&[f64]) -> BeltModel + Sync),
) -> Space<'a> {
    let Ranges { floor, ceiling, level } = ranges;
    let mut theta = base.to_vec();
    let mut transform = vec![Transform::Log; 9];
    for i in SPEEDS {
        transform[i] = Transform::Between(floor, ceiling.max(4.0 * floor));
        let held = if i == 2 { floor } else { 0.1 * floor };
        theta[i] = theta[i].max(if free.contains(&i) { 2.0 * floor } else { held });
    }
    if level.is_finite() && level > 0.0 {
        for i in [0, 1, 3, 4, 5] {
            transform[i] = Transform::Between(0.0, level);
            theta[i] = theta[i].min(0.5 * level);
        }
    }
    free.sort_unstable();
    Space { theta, free, transform, build }
}

/// How many times the fastest slip a velocity constant may reach ([`base_space`]): at a
/// hundred times the speeds reached an exponential departs from its line by 5e-5 of
/// its amplitude.
pub(crate) const CEILING: f64 = 100.0;

/// How many times the largest spring force a friction level may reach ([`base_space`]).
pub(crate) const LEVELS: f64 = 10.0;

/// Where the base parameters may go on a set of recordings ([`base_space`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ranges {
    /// The lowest stick threshold [m/s].
    pub floor: f64,
    /// [`CEILING`] times the fastest slip either way [m/s].
    pub ceiling: f64,
    /// [`LEVELS`] times the largest spring force [N].
    pub level: f64,
}

/// The [`Ranges`] of these recordings.
pub(crate) fn ranges(signals: &[Signals]) -> Ranges {
    let fastest = signals
        .iter()
        .flat_map(|s| s.slip_samples().into_iter().map(move |i| s.v_rel[i].abs()))
        .fold(0.0, f64::max);
    let force = signals.iter().map(Signals::force_scale).fold(0.0, f64::max);
    Ranges { floor: stick_threshold(signals), ceiling: CEILING * fastest, level: LEVELS * force }
}

/// The lowest of the recordings' stick thresholds [m/s].
pub(crate) fn stick_threshold(signals: &[Signals]) -> f64 {
    signals.iter().map(|s| s.info.stick_threshold).fold(f64::INFINITY, f64::min)
}

/// Refine the equation-error fit through the simulator.
pub fn refine(
    rig: &BeltRig,
    signals: &[Signals],
    start: &Fit,
    alternatives: &[Params],
    settings: &Settings,
) -> Result<Refined> {
    // What goes wrong here is the recordings' (exit 1, naming them), not the command's.
    let files = signals.iter().map(|s| s.file.as_str()).collect::<Vec<_>>().join(", ");
    let data_error = |message: String| {
        crate::Error::Input(crate::InputError { file: files.clone(), line: None, field: None, message })
    };
    let (segs, dropped) = fittable_segments(signals, &start.identified);
    if segs.is_empty() {
        return Err(data_error(
            "no cycle to refine on: every cycle slips on a branch that is not identified".into(),
        ));
    }
    let (known, fastest) = (branch_support(signals, &start.identified), fastest_forward_slip(signals));
    let build = |p: &[f64]| belt_model(rig, &base_of(p));
    let speeds = ranges(signals);
    // Each start frees what it can move (a vmax_p it has below the fastest slip).
    let space_with = |theta: Vec<f64>, levels: bool| {
        let free = free_parameters(known, fastest, &theta, levels);
        base_space(&base_of(&theta), free, speeds, &build)
    };
    let space = |theta: Vec<f64>| space_with(theta, false);
    let as_input = |e: crate::Error| match e {
        crate::Error::Fit(m) => data_error(m),
        e => e,
    };
    // A start's vmax_p at or beyond the fastest slip starts just below it, free: the
    // equation-error fit sees the forward slip only between guard bands, and T+ may well
    // level off within the speeds the motion reaches.
    let below = |p: &mut Params| {
        if known[0] && p[VMAX_P] >= fastest {
            p[VMAX_P] = 0.9 * fastest;
        }
    };
    let mut start = start.clone();
    below(&mut start.params);
    let mut alternatives = alternatives.to_vec();
    alternatives.iter_mut().for_each(below);
    let first = evaluate(&build, start.params.to_vec(), &segs, settings, None);
    let cost_before = first.cost_per_sample();
    let others: Vec<Vec<f64>> = alternatives.iter().map(|p| p.to_vec()).collect();
    let theta0 = choose_start(&segs, &start.params, &others, &build, &space, settings).map_err(as_input)?;
    let moved = theta0 != start.params.to_vec();
    let mut oe = fit_from(&segs, theta0, &space, settings, (!moved).then_some(first)).map_err(as_input)?;
    // A misfit may be the level of a branch too few cycles slip on: it starts at a mirror
    // of the other branch, and from far above every force it bounds it has no gradient
    // (no stick comes near it). It is tried again from just above the largest force the
    // stick phases held towards it, where a level too low lets the simulated block slip
    // the wrong way, and the lower end is kept.
    if oe.cost_per_sample > MISFIT && known != [true; 2] {
        let held: Vec<(f64, f64)> = signals.iter().flat_map(super::stick::held_forces).collect();
        let mut low = oe.theta.clone();
        let [pos, neg] = [1.0, -1.0].map(|sign| 1.1 * super::held_force(&held, low[MU0], sign));
        if !known[0] && pos > 0.0 {
            low[TS_P] = low[TS_P].min(pos);
        }
        if !known[1] && neg > 0.0 {
            let kinetic = neg - low[A1] - low[A2];
            low[TINF_N] = low[TINF_N].min(kinetic.max(1e-3 * neg));
        }
        // Both ends are fitted ten iterations on the probe cycles first, so that the
        // full refit runs only where the level's valley is lower (a misfit the level
        // does not explain, an effect the model lacks, costs two short fits).
        let probe = spread(&segs, PROBE);
        let short = |theta: Vec<f64>| {
            let until = Until { iters: 10, ftol: 1e-4, stop: None, stderr: false };
            fit_output_error(&probe, space_with(theta, true), settings, &until, None).map(|f| f.ssr)
        };
        if low != oe.theta
            && short(low.clone()).map_err(as_input)? < short(oe.theta.clone()).map_err(as_input)?
        {
            let retry = fit_from(&segs, low, &|t| space_with(t, true), settings, None).map_err(as_input)?;
            if retry.ssr < oe.ssr {
                oe = retry;
            }
        }
    }
    let free = oe.free.clone();
    let params = base_of(&oe.theta);
    let j = oe.jacobian.clone().expect("asked for");
    let (chi2, iterations, samples) = (oe.chi2, oe.iterations, oe.samples);
    let mut warnings: Vec<Warning> =
        start.warnings.iter().filter(|w| w.about != About::Uncertainty).cloned().collect();
    let residuals: Vec<f64> = oe.end.residuals.concat();
    let clusters = cycle_clusters(&oe.end.residuals);
    let spread = Spread {
        residuals: &residuals,
        clusters: &clusters,
        resolution: RESOLVED * settings.rtol,
        strict: true,
    };
    // The level of a branch too few cycles slip on ([`free_parameters`]) moved the fit
    // where its column is not zero: it bounds stick phases that come near it.
    let live: Vec<usize> = live_columns(&j).into_iter().map(|k| free[k]).collect();
    let level_of = |b: usize| [TS_P, TINF_N][b];
    let pinned: [bool; 2] = std::array::from_fn(|b| !known[b] && live.contains(&level_of(b)));
    let mut told = Vec::new();
    let (mut stderr, mut identified, mut cov) = uncertainty(&j, chi2, &spread, &free, &params, &mut told);
    // (One that did not move is the mirror of the other branch, as the start had it.)
    told.retain(|w| !(0..2).any(|b| !known[b] && w.about == About::Unidentified(level_of(b))));
    // (What the start said already is said once.)
    told.retain(|w| !warnings.contains(w));
    warnings.extend(told);
    // With vmax_p held at the fastest slip, Tmin_p is the line's value there: the slope
    // is what the data determine, not the model's constant.
    // So too where T+ levels off inside them, but no better than the line carried on.
    let flat = if identified[TMIN_P] && !oe.capped {
        untold_kink(&oe, &segs, &space, fastest, settings).map_err(as_input)?
    } else {
        None
    };
    if let Some(told) = flat {
        for i in [TMIN_P, VMAX_P] {
            stderr[i] = f64::NAN;
            identified[i] = false;
        }
        warnings.push(told);
    } else if identified[TMIN_P]
        && extrapolated_kink(free.contains(&VMAX_P), &params, fastest, &mut stderr, &mut warnings)
    {
        identified[TMIN_P] = false;
        identified[VMAX_P] = false;
    }
    // A branch the motion identified after all is no longer reported missing.
    let stale = |w: &Warning| match w.about {
        About::Unidentified(i) => identified[i] || (i == VMAX_P && free.contains(&VMAX_P)),
        _ => false,
    };
    warnings.retain(|w| !stale(w));
    // A branch too few cycles slip on has its level fitted with its shape held at the
    // other branch's: a value conditional on a guess, so it has no standard error.
    for (branch, shape) in [(0, "Tmin_p and vmax_p"), (1, "A1, A2, t1 and t2")] {
        let level = level_of(branch);
        if !known[branch] {
            identified[level] = false;
            stderr[level] = f64::NAN;
        }
        if pinned[branch] {
            warnings.retain(|w| w.about != About::Unidentified(level));
            warnings.push(Warning::new(
                About::Unidentified(level),
                format!(
                    "{} is not identified: too few cycles slip on it to tell its shape ({shape} are the other branch's); \
                     {}, which bounds every stick phase from its side, is fitted with that shape held and has no \
                     standard error",
                    ["T+", "T-"][branch],
                    NAMES[level]
                ),
            ));
        }
    }
    if dropped > 0 {
        warnings.push(Warning::new(
            About::Other,
            format!(
                "{dropped} cycle(s) left out of the output-error refinement: they reverse into a branch the data do not identify"
            ),
        ));
    }
    if oe.capped {
        // A standard error is a promise about the optimum; a fit that did not reach it
        // makes none.
        stderr = [f64::NAN; 9];
        cov = None;
        warnings.push(Warning::new(
            About::Capped,
            format!(
                "the output-error refinement stopped at its cap of {iterations} iterations before its convergence tests held: \
                 the parameters may still be off their optimum, and no standard errors are given"
            ),
        ));
    }
    let fit = Fit { params, stderr, identified, cov, warnings, chi2, iterations, n_obs: 2 * samples };
    Ok(Refined {
        fit,
        segments: segs.len(),
        cost_per_sample_before: cost_before,
        cost_per_sample: oe.cost_per_sample,
        samples,
        segs,
        // (Its Jacobian is in the refinement's coordinates, which no later fit shares.)
        end: oe.end.without_jacobian(),
        starts: std::iter::once(start.params).chain(alternatives).collect(),
        pinned: pinned.contains(&true),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A refit on more segments seeded with a fit's end on the first ones (its Jacobian
    /// there) differences only the new segments' rows at its start, and ends where the
    /// same refit seeded without those rows does.
    #[test]
    fn a_seeded_jacobian_prefix_gives_the_same_refit() {
        use crate::io::model_file::read_model;
        use crate::model::Model;
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let rig = crate::io::rig::read_rig(&root.join("fixtures/models/si_rig.toml")).unwrap();
        let rec = root.join("fixtures/models/si_pos_noisy.csv");
        let signals = crate::identify::load_signals(&[rec], &rig, &mut |_| {}).unwrap();
        let Model::Belt(m) = read_model(&root.join("fixtures/models/si_pos.toml")).unwrap().model else {
            panic!("a belt model")
        };
        let (tp, tm) = (&m.friction.t_plus, &m.friction.t_minus);
        let truth = [tp.ts_p, tp.tmin_p, tp.vmax_p, tm.tinf_n, tm.a1, tm.a2, tm.t1, tm.t2, m.friction.mu0];
        // (si_pos slips with v_rel < 0: T- and mu0 are what it holds.)
        let mut start = truth;
        start[3] *= 1.03;
        start[8] *= 0.98;
        let build = |p: &[f64]| crate::identify::belt_model(&rig.rig, &base_of(p));
        let space = |theta: Vec<f64>| Space {
            theta,
            free: vec![3, 4, 8],
            transform: vec![Transform::Log; 9],
            build: &build,
        };
        let settings = crate::identify::sim_settings();
        let (segs, _) = fittable_segments(&signals, &[true; 9]);
        let (first, rest) = segs.split_at(2 * segs.len() / 3);
        let a =
            fit_output_error(first, space(start.to_vec()), &settings, &Until::converged(20), None).unwrap();
        let rows = a.end.jacobian.as_ref().map_or(0, |sj| sj.j.nrows());
        assert_eq!(rows, 2 * first.iter().map(|s| s.x.len()).sum::<usize>());
        let at_rest = evaluate(&build, a.theta.clone(), rest, &settings, None);
        let seeded = a.end.clone().joined(at_rest.clone());
        let bare = a.end.clone().without_jacobian().joined(at_rest);
        let refit = |seed| {
            fit_output_error(&segs, space(a.theta.clone()), &settings, &Until::converged(20), seed).unwrap()
        };
        let (with, without) = (refit(seeded), refit(bare));
        assert!((a.theta[8] / truth[8] - 1.0).abs() < 0.01, "mu0 {}", a.theta[8]);
        assert_eq!((with.reused_rows, without.reused_rows), (rows, 0));
        assert_eq!(with.iterations, without.iterations);
        for (p, q) in with.theta.iter().zip(&without.theta) {
            assert!((p - q).abs() <= 1e-9 * q.abs(), "{p} vs {q}");
        }
        assert!((with.ssr / without.ssr - 1.0).abs() < 1e-9, "{} vs {}", with.ssr, without.ssr);
    }
}
