//! Output-error refinement: the friction parameters fitted to the measured x and phi
//! through the simulator, with no derivative of the measurement in the cost.
//!
//! Multiple shooting over cycles: each segment starts inside a stick phase (the block
//! moving with the belt), so the simulator itself predicts the breakaway from the static
//! limits, the slip that follows, and the re-stick. Each segment has its own initial
//! x, y and w (nuisance parameters: taken from filtered signals they are off by enough
//! to dominate the cost); the friction parameters are shared.
//!
//! The Jacobian is block-sparse (each segment's residuals depend on the shared
//! parameters and on its own three), which variable projection exploits: for given
//! shared parameters every segment's nuisance is solved on its own (in parallel), and
//! the outer Levenberg-Marquardt step uses Kaufman's reduced Jacobian
//! `(I - J_n J_n^+) J_theta` per segment (L. Kaufman, BIT 15 (1975) 49-57; G. Golub and
//! V. Pereyra, Inverse Problems 19 (2003) R1-R26). Sensitivities are forward differences
//! of the simulator; since it locates every switching exactly, the switching times move
//! with the parameters and the differences carry that.

use super::belt_model;
use super::fit::{covariance, uncertainty, Fit, Params, Spread};
use super::lm::{LevenbergMarquardt, Stop};
use super::reconstruct::Signals;
use super::stick::{restick, stuck_state};
use crate::error::Result;
use crate::model::{BeltModel, BeltRig, Initial};
use crate::sim::{self, BeltRun, Settings};
use argmin::core::{Error as ArgminError, Executor, Jacobian, Operator, State};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

/// One shooting segment: from inside a stick phase to just after the next re-stick.
#[derive(Clone, Debug)]
pub(crate) struct Segment {
    /// Which recording (its index) and the sample it starts at.
    id: (usize, usize),
    /// Where the segment starts, as a fraction of its recording (for held-out splits).
    pub(crate) position: f64,
    t0: f64,
    dt: f64,
    v_b: f64,
    pub(crate) x: Vec<f64>,
    y: Vec<f64>,
    sx: f64,
    sy: f64,
    /// Initial x, y, w taken from the filtered signals.
    start: [f64; 3],
    /// Distance slid before the segment and time already stuck at its start.
    slid: f64,
    stuck_for: f64,
    /// Scales of x, y, w for the finite differences.
    scale: [f64; 3],
    /// Whether the segment slips with v_rel > 0 and with v_rel < 0 (a reversal makes
    /// one segment exercise both branches).
    pub(crate) slips: [bool; 2],
}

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
        let ssr = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
        own.residuals.iter().zip(&warm.residuals).map(|(a, b)| ssr(a).min(ssr(b))).collect()
    }
}

impl Segment {
    /// Samples `a..=b` of recording number `recording`; the initial state is taken at `a`.
    fn new(s: &Signals, recording: usize, a: usize, b: usize) -> Segment {
        let (xscale, yscale) = (s.x_scale, s.y_scale);
        let start = stuck_state(s, a, b);
        // Time stuck at `a`: from the re-stick the stuck motion dates, else from the
        // segmentation's stick start.
        let stuck_for = match (start, s.stuck_from[a]) {
            (Some(st), Some(from)) => {
                restick(s, from, a, st[0]).map_or((a - from) as f64 * s.dt, |t| s.t[a] - t)
            }
            (None, Some(from)) => (a - from) as f64 * s.dt,
            (_, None) => 0.0,
        };
        // The noise read from the spectrum, never below a round-off floor.
        let sx = s.info.sigma_x.max(1e-9 * xscale).max(f64::MIN_POSITIVE);
        let sy = s.info.sigma_y.max(1e-9 * yscale).max(f64::MIN_POSITIVE);
        Segment {
            id: (recording, a),
            position: a as f64 / s.t.len() as f64,
            t0: s.t[a],
            dt: s.dt,
            v_b: s.v_b,
            x: s.x_meas[a..=b].to_vec(),
            y: s.y_meas[a..=b].to_vec(),
            sx,
            sy,
            start: start.unwrap_or([s.x[a], s.y[a], s.w[a]]),
            slid: s.s_dist[a],
            stuck_for,
            scale: [xscale.max(sx), yscale.max(sy), (yscale / s.dt).max(s.v_b.abs())],
            slips: s.slip_directions(a, b),
        }
    }
}

pub(crate) fn segments(signals: &[Signals]) -> Vec<Segment> {
    let mut out = Vec::new();
    for (k, s) in signals.iter().enumerate() {
        let n = s.t.len();
        for w in s.sticks.windows(2) {
            let ((s0, e0), (s1, e1)) = (w[0], w[1]);
            // From the second half of one stick phase to a quarter into the next.
            let a = s0 + (e0 - s0) / 2;
            let b = (s1 + (e1 - s1) / 4).min(n - 1);
            if b > a + 4 {
                out.push(Segment::new(s, k, a, b));
            }
        }
    }
    out
}

/// The state (x, y, w) at sample `a` of a stuck block that best explains the measured
/// x and y over samples `a..=b` under `model`: the initial state of a prediction,
/// estimated from data before the part it predicts.
pub fn estimate_state(model: &BeltModel, sig: &Signals, a: usize, b: usize, settings: &Settings) -> [f64; 3] {
    let seg = Segment::new(sig, 0, a, b.max(a + 4).min(sig.t.len() - 1));
    solve_nuisance(model, &seg, seg.start, settings).0
}

/// Residuals of one segment, scaled by the sensor noise; a simulation that fails gives
/// large residuals, so that a step into a model that cannot run is refused.
fn residuals(model: &BeltModel, seg: &Segment, nuis: &[f64; 3], settings: &Settings) -> Vec<f64> {
    let r = model.rig.r;
    let run = BeltRun {
        v_b: seg.v_b,
        t0: seg.t0,
        duration: (seg.x.len() - 1) as f64 * seg.dt,
        rate: Some(1.0 / seg.dt),
        initial: Initial {
            x: nuis[0],
            // Stuck: moving with the belt (a rippling one included).
            v: model.belt(seg.v_b, seg.t0).0,
            phi: nuis[1] / r,
            w: nuis[2],
            s: seg.slid,
            stuck_for: seg.stuck_for,
        },
    };
    let n = seg.x.len();
    // A trial model of the fit: refused at 30 times the usual work.
    let bounded = super::bounded(settings, &model.rig, run.duration, 3_000.0);
    match sim::belt_positions(model, &run, &bounded) {
        Ok((x, phi)) if x.len() >= n => {
            let mut out = Vec::with_capacity(2 * n);
            for i in 0..n {
                out.push((seg.x[i] - x[i]) / seg.sx);
                out.push((seg.y[i] - r * phi[i]) / seg.sy);
            }
            out
        }
        _ => {
            vec![1e6; 2 * n]
        }
    }
}

/// Forward differences of the residuals against each of `k` coordinates, from the
/// residuals `at` the point itself: half the simulations of central differences. The
/// caller gives the steps ([`fd_step`] for the friction parameters).
pub(crate) fn forward(
    k: usize,
    eval: impl Fn(usize, f64) -> Vec<f64> + Sync,
    steps: &[f64],
    at: &[f64],
) -> DMatrix<f64> {
    // The columns at once: each is a simulation, or a pass over a whole recording.
    let up: Vec<Vec<f64>> = (0..k).into_par_iter().map(|c| eval(c, steps[c])).collect();
    DMatrix::from_fn(at.len(), k, |r, c| (up[c][r] - at[r]) / steps[c])
}

/// The step of the forward differences, relative to a coordinate's scale: the square
/// root of the simulator's relative tolerance, which balances the truncation error
/// (growing with the step) against the integration error divided by the step
/// (W. H. Press et al., Numerical Recipes, 3rd ed., 2007, §5.7).
fn fd_step(settings: &Settings) -> f64 {
    settings.rtol.sqrt()
}

/// The step of the nuisance's differences, relative to the signals' scale. The initial
/// state moves the breakaway that follows it, and the residuals are smooth in it only
/// on a scale well below [`fd_step`]: with that step the nuisance fit from a third of
/// the dwell gain (the test in diagnose) ends in another valley.
const NUISANCE_STEP: f64 = 1e-6;

/// One segment's nuisance problem for given friction parameters.
struct Nuisance<'a> {
    model: &'a BeltModel,
    seg: &'a Segment,
    settings: &'a Settings,
    /// The last point evaluated and its residuals: Levenberg-Marquardt asks for the
    /// Jacobian at the point it last accepted, which is the last it evaluated.
    last: std::cell::RefCell<Option<([f64; 3], Vec<f64>)>>,
}

impl Nuisance<'_> {
    fn new<'a>(model: &'a BeltModel, seg: &'a Segment, settings: &'a Settings) -> Nuisance<'a> {
        Nuisance { model, seg, settings, last: std::cell::RefCell::new(None) }
    }
    fn at(&self, p: &DVector<f64>) -> [f64; 3] {
        [p[0], p[1], p[2]]
    }
    fn residuals(&self, n: &[f64; 3]) -> Vec<f64> {
        if let Some((_, r)) = self.last.borrow().as_ref().filter(|(at, _)| at == n) {
            return r.clone();
        }
        let r = residuals(self.model, self.seg, n, self.settings);
        *self.last.borrow_mut() = Some((*n, r.clone()));
        r
    }
    /// The Jacobian at `n`, whose residuals are `at`.
    fn jac(&self, n: &[f64; 3], at: &[f64]) -> DMatrix<f64> {
        let steps: Vec<f64> = self.seg.scale.iter().map(|s| NUISANCE_STEP * s).collect();
        let (model, seg, settings) = (self.model, self.seg, self.settings);
        forward(
            3,
            |c, h| {
                let mut m = *n;
                m[c] += h;
                residuals(model, seg, &m, settings)
            },
            &steps,
            at,
        )
    }
}

impl Operator for Nuisance<'_> {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, p: &DVector<f64>) -> std::result::Result<DVector<f64>, ArgminError> {
        Ok(DVector::from_vec(self.residuals(&self.at(p))))
    }
}

impl Jacobian for Nuisance<'_> {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, p: &DVector<f64>) -> std::result::Result<DMatrix<f64>, ArgminError> {
        let n = self.at(p);
        Ok(self.jac(&n, &self.residuals(&n)))
    }
}

/// The output-error fits' resolution in their cost (half the noise-scaled chi-square):
/// a step that gains less than a hundredth of a unit of chi-square moves the parameters
/// by about a tenth of their standard error, and the fit has converged.
const OUTER_ATOL: f64 = 5e-3;

/// One segment's nuisance optimum from `from`, its sum of squared residuals, and its
/// residuals when the solve's last simulation was at the optimum (as it is unless the
/// last trial step was refused).
fn solve_nuisance(model: &BeltModel, seg: &Segment, from: [f64; 3], settings: &Settings) -> Solved {
    solve_nuisance_within(model, seg, from, settings, 30)
}

/// [`solve_nuisance`] in at most `iters` iterations.
fn solve_nuisance_within(
    model: &BeltModel,
    seg: &Segment,
    from: [f64; 3],
    settings: &Settings,
    iters: u64,
) -> Solved {
    let problem = Nuisance::new(model, seg, settings);
    let p0 = DVector::from_vec(from.to_vec());
    // Resolved to a thousandth of the outer fit's resolution, so that the error summed
    // over up to a thousand segments stays below it.
    let solver = LevenbergMarquardt::new()
        .with_ftol(1e-10)
        .and_then(|s| s.with_atol(1e-3 * OUTER_ATOL))
        .expect("valid");
    match Executor::new(problem, solver).configure(|s| s.param(p0).max_iters(iters)).run() {
        Ok(res) => match res.state.get_best_param() {
            Some(p) => {
                let n = [p[0], p[1], p[2]];
                let last = res.problem.problem.and_then(|pr| pr.last.into_inner());
                let r = last.filter(|(at, _)| *at == n).map(|(_, r)| r);
                (n, 2.0 * res.state.get_best_cost(), r)
            }
            None => (from, f64::INFINITY, None),
        },
        Err(_) => (from, f64::INFINITY, None),
    }
}

/// A segment's solved state, its sum of squares, and its residuals if at hand.
type Solved = ([f64; 3], f64, Option<Vec<f64>>);

/// The nuisance optimum from the latest one, `last`; when that leaves the segment off
/// its noise floor (a cost per sample above 4, twice the noise in rms) and the segment's
/// own start is already better than it, the optimum from there. A trial model far from
/// the data can move a segment's state onto another cycle (a breakaway one period
/// later), and a local solve from there stays on it after the parameters have come
/// back. (One simulation decides, so that a segment no start fits costs no second solve.)
fn nuisance_from(model: &BeltModel, seg: &Segment, last: [f64; 3], settings: &Settings) -> Solved {
    let solved = solve_nuisance(model, seg, last, settings);
    let ssr = solved.1;
    if last == seg.start || ssr <= 4.0 * 2.0 * seg.x.len() as f64 {
        return solved;
    }
    let at_start: f64 = residuals(model, seg, &seg.start, settings).iter().map(|r| r * r).sum();
    if at_start >= ssr {
        return solved;
    }
    let fresh = solve_nuisance(model, seg, seg.start, settings);
    if fresh.1 < ssr {
        fresh
    } else {
        solved
    }
}

/// How a parameter is fitted: positive ones as their logarithm, fractions in (0, 1) as
/// their logit, phases as they are. Each then ranges over the whole real line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transform {
    Log,
    Logit,
    Identity,
    /// Between two bounds (a logit scaled onto (lo, hi)): a constant that the sampling
    /// cannot resolve below `lo`, or that would make the model stiff beyond `hi`.
    Between(f64, f64),
    /// Above a bound (the logarithm of the excess): a constant the data cannot resolve
    /// below it.
    Above(f64),
}

impl Transform {
    pub fn z(self, v: f64) -> f64 {
        match self {
            Transform::Log => v.max(1e-300).ln(),
            Transform::Logit => Transform::Between(0.0, 1.0).z(v),
            Transform::Identity => v,
            Transform::Between(lo, hi) => {
                let f = ((v - lo) / (hi - lo)).clamp(1e-12, 1.0 - 1e-12);
                (f / (1.0 - f)).ln()
            }
            Transform::Above(lo) => (v - lo).max(1e-300).ln(),
        }
    }
    pub fn value(self, z: f64) -> f64 {
        match self {
            Transform::Log => z.exp(),
            Transform::Logit => Transform::Between(0.0, 1.0).value(z),
            Transform::Identity => z,
            Transform::Between(lo, hi) => lo + (hi - lo) / (1.0 + (-z).exp()),
            Transform::Above(lo) => lo + z.exp(),
        }
    }
    /// Whether `v` is at an end of its range: further out in the fitted coordinate than
    /// a fraction 3e-7 of the range from an end (|z| > 15), where the fit was stopped by
    /// the range, not by the data.
    pub fn at_bound(self, v: f64) -> bool {
        match self {
            Transform::Logit | Transform::Between(..) => self.z(v).abs() > 15.0,
            Transform::Log | Transform::Identity | Transform::Above(_) => false,
        }
    }

    /// d value / d z, to carry standard errors back.
    pub fn slope(self, v: f64) -> f64 {
        match self {
            Transform::Log => v,
            Transform::Logit => Transform::Between(0.0, 1.0).slope(v),
            Transform::Identity => 1.0,
            Transform::Between(lo, hi) => (v - lo) * (hi - v) / (hi - lo),
            Transform::Above(lo) => v - lo,
        }
    }
}

/// A model family over a parameter vector: which entries are free, how each is fitted,
/// and how a vector becomes a model.
pub struct Space<'a> {
    pub theta: Vec<f64>,
    pub free: Vec<usize>,
    pub transform: Vec<Transform>,
    pub build: &'a (dyn Fn(&[f64]) -> BeltModel + Sync),
}

impl Space<'_> {
    pub(crate) fn params(&self, z: &DVector<f64>) -> Vec<f64> {
        placed(&self.theta, &self.free, &self.transform, z)
    }
    pub(crate) fn z0(&self) -> DVector<f64> {
        DVector::from_iterator(self.free.len(), self.free.iter().map(|&i| self.transform[i].z(self.theta[i])))
    }
}

/// `theta` with its `free` entries set from the fitted coordinates `z`.
fn placed(theta: &[f64], free: &[usize], transform: &[Transform], z: &DVector<f64>) -> Vec<f64> {
    let mut p = theta.to_vec();
    for (k, &i) in free.iter().enumerate() {
        p[i] = transform[i].value(z[k]);
    }
    p
}

/// The outer problem over the free parameters of a [`Space`].
struct Outer<'a> {
    space: Space<'a>,
    segs: &'a [Segment],
    settings: Settings,
    /// The latest nuisance optimum of each segment, to start the next solve from.
    nuis: Mutex<Vec<[f64; 3]>>,
    /// The last point evaluated: the Jacobian that Levenberg-Marquardt asks for next is
    /// at the point it last accepted, which is the last it evaluated (no second solve,
    /// and residuals and Jacobian agree), and the fit's final evaluation is often there.
    last: Mutex<Vec<Evaluated>>,
    /// The last Jacobian and its point: a fit that ends on a step too small to take
    /// ends where it last asked for one, and the uncertainty needs it there again.
    last_jacobian: Mutex<Option<JacobianAt>>,
    /// The Jacobian of the first segments at the start, from the seed: the first
    /// Jacobian there computes only the other segments' rows.
    prefix: Option<JacobianAt>,
    /// How many rows the seed's Jacobian gave.
    reused: std::sync::atomic::AtomicUsize,
}

/// A Jacobian and the point it is at.
type JacobianAt = (DVector<f64>, Arc<DMatrix<f64>>);

/// Each segment's initial (x, y, w).
type Nuisances = Vec<[f64; 3]>;

/// The outer problem at one point: each segment's nuisance optimum and residuals there.
#[derive(Clone)]
struct Evaluated {
    z: DVector<f64>,
    nuis: Nuisances,
    residuals: Vec<Vec<f64>>,
}

/// A model on segments at parameters `theta`: each segment's nuisance optimum and
/// residuals there. A fit started from it does not solve it again.
#[derive(Clone, Debug)]
pub(crate) struct Evaluation {
    pub theta: Vec<f64>,
    nuis: Nuisances,
    residuals: Vec<Vec<f64>>,
    samples: usize,
    /// The Jacobian of the first segments' residuals here, when the fit that ended here
    /// had one here: a fit of the same coordinates started from here on more segments (a
    /// refit on all data) computes only the other rows.
    jacobian: Option<SeedJacobian>,
}

/// A Jacobian and the coordinates it is in: the free parameters and their transforms.
#[derive(Clone, Debug)]
struct SeedJacobian {
    j: Arc<DMatrix<f64>>,
    free: Vec<usize>,
    transform: Vec<Transform>,
}

impl Evaluation {
    /// The evaluation on the segments of both, when both are of the same parameters.
    pub(crate) fn joined(mut self, other: Evaluation) -> Option<Evaluation> {
        if self.theta != other.theta {
            return None;
        }
        self.nuis.extend(other.nuis);
        self.residuals.extend(other.residuals);
        self.samples += other.samples;
        Some(self)
    }
    /// The evaluation on `to`, segments of `from` (those it is of): the same model on
    /// fewer segments, if all of them are there.
    pub(crate) fn on(&self, from: &[Segment], to: &[Segment]) -> Option<Evaluation> {
        let at = |s: &Segment| from.iter().position(|f| f.id == s.id && f.x.len() == s.x.len());
        let idx: Vec<usize> = to.iter().map(at).collect::<Option<_>>()?;
        (self.nuis.len() == from.len()).then(|| Evaluation {
            theta: self.theta.clone(),
            nuis: idx.iter().map(|&i| self.nuis[i]).collect(),
            residuals: idx.iter().map(|&i| self.residuals[i].clone()).collect(),
            samples: to.iter().map(|s| s.x.len()).sum(),
            jacobian: None,
        })
    }
    /// Without its Jacobian (kept only where a refit may start here).
    pub(crate) fn without_jacobian(self) -> Evaluation {
        Evaluation { jacobian: None, ..self }
    }
    /// Cost per scored sample.
    pub(crate) fn cost_per_sample(&self) -> f64 {
        let ssr: f64 = self.residuals.iter().flatten().map(|r| r * r).sum();
        ssr / (2.0 * self.samples.max(1) as f64)
    }
}

/// Every segment's nuisance solved for `model` from `starts`, and its residuals there.
fn solve_all(
    model: &BeltModel,
    segs: &[Segment],
    starts: &[[f64; 3]],
    settings: &Settings,
) -> (Nuisances, Vec<Vec<f64>>) {
    segs.par_iter()
        .zip(starts.par_iter())
        .map(|(s, n)| {
            // The residuals at the optimum: the solve's own when it ended there.
            let (opt, _, r) = nuisance_from(model, s, *n, settings);
            (opt, r.unwrap_or_else(|| residuals(model, s, &opt, settings)))
        })
        .unzip()
}

/// The model `build(theta)` on the segments, each segment's state solved from its own
/// start, or on from its state in `from`.
pub(crate) fn evaluate(
    build: &(dyn Fn(&[f64]) -> BeltModel + Sync),
    theta: Vec<f64>,
    segs: &[Segment],
    settings: &Settings,
    from: Option<Rough>,
) -> Evaluation {
    evaluate_model(&build(&theta), theta, segs, settings, from)
}

/// [`evaluate`] of `model`, whose parameters are `theta`.
fn evaluate_model(
    model: &BeltModel,
    theta: Vec<f64>,
    segs: &[Segment],
    settings: &Settings,
    from: Option<Rough>,
) -> Evaluation {
    let starts: Nuisances = match from {
        Some(r) if r.nuis.len() == segs.len() => r.nuis,
        _ => segs.iter().map(|s| s.start).collect(),
    };
    let (nuis, residuals) = solve_all(model, segs, &starts, settings);
    Evaluation { theta, nuis, residuals, samples: segs.iter().map(|s| s.x.len()).sum(), jacobian: None }
}

impl Outer<'_> {
    /// The last Jacobian, if it was at `z` (any point: `None`).
    fn cached_jacobian(&self, z: Option<&DVector<f64>>) -> Option<Arc<DMatrix<f64>>> {
        let last = self.last_jacobian.lock().ok()?;
        last.as_ref().filter(|(at, _)| z.is_none_or(|z| at == z)).map(|(_, j)| j.clone())
    }

    fn model(&self, z: &DVector<f64>) -> BeltModel {
        (self.space.build)(&self.space.params(z))
    }

    /// Every segment's nuisance solved at `z` and its residuals there (the last point's
    /// from the cache).
    fn evaluate(&self, z: &DVector<f64>) -> Evaluated {
        if let Some(e) = self.last.lock().ok().and_then(|l| l.iter().find(|e| &e.z == z).cloned()) {
            return e;
        }
        let starts = self.nuis.lock().map(|v| v.clone()).unwrap_or_default();
        let (nuis, residuals) = solve_all(&self.model(z), self.segs, &starts, &self.settings);
        let e = Evaluated { z: z.clone(), nuis, residuals };
        if let Ok(mut last) = self.last.lock() {
            // (The two latest: a step extended past the point accepted tries one beyond.)
            last.truncate(1);
            last.insert(0, e.clone());
        }
        e
    }
}

impl Operator for Outer<'_> {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, z: &DVector<f64>) -> std::result::Result<DVector<f64>, ArgminError> {
        Ok(DVector::from_vec(self.evaluate(z).residuals.concat()))
    }
}

impl Jacobian for Outer<'_> {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, z: &DVector<f64>) -> std::result::Result<DMatrix<f64>, ArgminError> {
        let Evaluated { nuis: opt, residuals: at, .. } = self.evaluate(z);
        let model = self.model(z);
        if let Ok(mut c) = self.nuis.lock() {
            *c = opt.clone();
        }
        let k = self.space.free.len();
        // The rows the seed brought, where they are of this point: the segments they
        // cover are not differenced again.
        let known = self.prefix.as_ref().filter(|(at, _)| at == z).map(|(_, j)| j);
        let mut skip = 0;
        if let Some(j) = known {
            let mut rows = 0;
            while skip < at.len() && rows < j.nrows() {
                rows += at[skip].len();
                skip += 1;
            }
            if rows != j.nrows() {
                skip = 0;
            }
        }
        let known = known.filter(|_| skip > 0);
        if let Some(j) = known {
            self.reused.fetch_add(j.nrows(), std::sync::atomic::Ordering::Relaxed);
        }
        let blocks: Vec<DMatrix<f64>> = self.segs[skip..]
            .par_iter()
            .zip(opt[skip..].par_iter())
            .zip(at[skip..].par_iter())
            .map(|((seg, n), at)| {
                let jt = forward(
                    k,
                    |c, h| {
                        let mut zz = z.clone();
                        zz[c] += h;
                        residuals(&self.model(&zz), seg, n, &self.settings)
                    },
                    &vec![fd_step(&self.settings); k],
                    at,
                );
                let jn = Nuisance::new(&model, seg, &self.settings).jac(n, at);
                // Kaufman: remove what the segment's own initial state can absorb.
                match (jn.tr_mul(&jn)).try_inverse() {
                    Some(inv) => &jt - &jn * (inv * jn.tr_mul(&jt)),
                    None => jt,
                }
            })
            .collect();
        let mut r0 = known.map_or(0, |j| j.nrows());
        let rows: usize = r0 + blocks.iter().map(|b| b.nrows()).sum::<usize>();
        let mut j = DMatrix::zeros(rows, k);
        if let Some(p) = known {
            j.view_mut((0, 0), (r0, k)).copy_from(p);
        }
        for b in blocks {
            j.view_mut((r0, 0), (b.nrows(), k)).copy_from(&b);
            r0 += b.nrows();
        }
        if let Ok(mut last) = self.last_jacobian.lock() {
            *last = Some((z.clone(), Arc::new(j.clone())));
        }
        Ok(j)
    }
}

/// An output-error fit over a [`Space`].
#[derive(Clone, Debug)]
pub struct OeFit {
    pub theta: Vec<f64>,
    /// Standard errors of the free entries (NaN elsewhere).
    pub stderr: Vec<f64>,
    /// Sum of squared noise-scaled residuals, and per scored sample.
    pub ssr: f64,
    pub cost_per_sample: f64,
    pub chi2: f64,
    pub samples: usize,
    pub iterations: u64,
    /// Whether the fit stopped at its iteration cap, before its convergence tests held.
    pub capped: bool,
    /// The Jacobian in the transformed free parameters, for the uncertainty (when asked
    /// for, or at hand).
    pub jacobian: Option<Arc<DMatrix<f64>>>,
    /// The fit's end evaluated, to go on from.
    pub(crate) end: Evaluation,
    /// Jacobian rows taken from the seed rather than differenced.
    pub reused_rows: usize,
}

/// A test of the full parameter vector after each accepted step of a fit: true ends it.
pub(crate) type ThetaStop = std::sync::Arc<dyn Fn(&[f64]) -> bool + Send + Sync>;

/// Cycles of a long recording that its refinement is first fitted on, about (see
/// [`refine`]).
const SUBSET: usize = 64;

/// Iterations the refinement may take.
const REFINE_ITERS: u64 = 60;

/// The relative cost decrease that ends a fit whose result is the model itself (with
/// [`OUTER_ATOL`]): far below what the noise resolves.
pub(crate) const FTOL: f64 = 1e-8;

/// When an output-error fit ends, and what it returns.
#[derive(Clone)]
pub(crate) struct Until {
    pub iters: u64,
    /// The relative cost decrease of a step that ends the fit (as does [`OUTER_ATOL`]).
    pub ftol: f64,
    /// A test of the parameters after each accepted step: true ends the fit there.
    pub stop: Option<ThetaStop>,
    /// Whether the standard errors are wanted at the end exactly: they take a Jacobian
    /// there, unless the fit ended where it had one (else they come from the last one).
    pub stderr: bool,
}

impl Until {
    /// Converged to the model's resolution ([`FTOL`]), with standard errors.
    pub(crate) fn converged(iters: u64) -> Until {
        Until { iters, ftol: FTOL, stop: None, stderr: true }
    }
}

/// Fit the free parameters of `space` to the segments by output error, from `seed` (the
/// start, evaluated already) when given, until `until` ends it.
pub(crate) fn fit_output_error(
    segs: &[Segment],
    space: Space,
    settings: &Settings,
    until: &Until,
    seed: Option<Evaluation>,
) -> Result<OeFit> {
    let samples: usize = segs.iter().map(|s| s.x.len()).sum();
    let z0 = space.z0();
    let (nuis, last, prefix) = match seed {
        Some(e) if e.nuis.len() == segs.len() => {
            // It is the fit's first evaluation where it is at the fit's start (to the
            // rounding of the coordinates' round trip); its states start the solves even
            // where `space` moved the start.
            let p0 = space.params(&z0);
            let same = e.theta.len() == p0.len()
                && e.theta.iter().zip(&p0).all(|(a, b)| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()))
                && e.residuals.iter().zip(segs).all(|(r, s)| r.len() == 2 * s.x.len());
            // Its Jacobian rows where they are in this fit's coordinates.
            let rows: usize = e.residuals.iter().map(Vec::len).sum();
            let prefix = e
                .jacobian
                .filter(|sj| same && sj.free == space.free && sj.transform == space.transform)
                .map(|sj| sj.j)
                .filter(|j| j.nrows() <= rows && j.ncols() == space.free.len());
            let at = same.then(|| Evaluated { z: z0.clone(), nuis: e.nuis.clone(), residuals: e.residuals });
            (e.nuis, at, prefix.map(|j| (z0.clone(), j)))
        }
        _ => (segs.iter().map(|s| s.start).collect(), None, None),
    };
    let outer = Outer {
        space,
        segs,
        settings: settings.clone(),
        nuis: Mutex::new(nuis),
        last: Mutex::new(last.into_iter().collect()),
        last_jacobian: Mutex::new(None),
        prefix,
        reused: std::sync::atomic::AtomicUsize::new(0),
    };
    let mut solver =
        LevenbergMarquardt::new().with_ftol(until.ftol).and_then(|s| s.with_atol(OUTER_ATOL)).expect("valid");
    if let Some(stop) = until.stop.clone() {
        let (theta, free, transform) =
            (outer.space.theta.clone(), outer.space.free.clone(), outer.space.transform.clone());
        solver = solver.with_stop(Stop(std::sync::Arc::new(move |z: &DVector<f64>| {
            stop(&placed(&theta, &free, &transform, z))
        })));
    }
    let res = Executor::new(outer, solver)
        .configure(|s| s.param(z0.clone()).max_iters(until.iters))
        .run()
        .map_err(|e| crate::Error::Usage(format!("the output-error fit failed: {e}")))?;
    let iterations = res.state.get_iter();
    let capped = res.state.termination_status
        == argmin::core::TerminationStatus::Terminated(argmin::core::TerminationReason::MaxItersReached);
    let z = res.state.get_best_param().cloned().unwrap_or(z0);
    let outer = res.problem.problem.expect("the problem comes back");
    let at = outer.evaluate(&z);
    let r = DVector::from_vec(at.residuals.concat());
    // The standard errors from the Jacobian at the end; a fit that does not ask for them
    // exactly takes the last one at hand (one step before the end, a step that gained
    // less than the fit resolves).
    let mut at_end = outer.cached_jacobian(Some(&z));
    if at_end.is_none() && until.stderr {
        at_end = Some(Arc::new(outer.jacobian(&z).map_err(|e| crate::Error::Usage(e.to_string()))?));
    }
    let jacobian = at_end.clone().or_else(|| outer.cached_jacobian(None));
    let theta = outer.space.params(&z);
    let n_par = outer.space.free.len() + 3 * segs.len();
    let ssr = r.norm_squared();
    let chi2 = ssr / (r.len() as f64 - n_par as f64).max(1.0);
    let mut stderr = vec![f64::NAN; theta.len()];
    let clusters = cycle_clusters(&at.residuals);
    let spread = Spread {
        residuals: r.as_slice(),
        clusters: &clusters,
        resolution: RESOLVED * settings.rtol,
        strict: true,
    };
    if let Some(cov) = jacobian.as_ref().and_then(|j| covariance(j, chi2, &spread)) {
        for (k, &i) in outer.space.free.iter().enumerate() {
            let se_z = cov[(k, k)].sqrt();
            // Below the simulator's resolution a standard error is not a determination.
            if se_z >= spread.resolution {
                stderr[i] = outer.space.transform[i].slope(theta[i]) * se_z;
            }
        }
    }
    let end = Evaluation {
        theta: theta.clone(),
        nuis: at.nuis,
        residuals: at.residuals,
        samples,
        jacobian: at_end.map(|j| SeedJacobian {
            j,
            free: outer.space.free.clone(),
            transform: outer.space.transform.clone(),
        }),
    };
    Ok(OeFit {
        theta,
        stderr,
        end,
        ssr,
        cost_per_sample: ssr / (2.0 * samples as f64),
        chi2,
        samples,
        iterations,
        capped,
        jacobian,
        reused_rows: outer.reused.load(std::sync::atomic::Ordering::Relaxed),
    })
}

/// The smallest relative standard error an output-error fit can give, in units of the
/// simulator's relative tolerance: the simulated positions are no better than that, so a
/// smaller one comes from a derivative across a kink or a switching (a vmax_p at the
/// fastest slip), not from the data.
const RESOLVED: f64 = 10.0;

/// The cycle of each residual, for the cluster-robust covariance: a cycle's residuals
/// share its misfit.
fn cycle_clusters(residuals: &[Vec<f64>]) -> Vec<usize> {
    residuals.iter().enumerate().flat_map(|(c, r)| std::iter::repeat_n(c, r.len())).collect()
}

/// A model on segments with each segment's state from one iteration of its solve from
/// its own start: a third of a full solve's simulations, enough to rank starts whose
/// costs differ by more than the solve's last iterations would change them, and a start
/// for those iterations ([`evaluate`]).
#[derive(Clone)]
pub(crate) struct Rough {
    /// Cost per scored sample.
    pub cost: f64,
    nuis: Nuisances,
}

/// [`Rough`] for `model` on the segments.
pub(crate) fn rough(model: &BeltModel, segs: &[Segment], settings: &Settings) -> Rough {
    let samples: usize = segs.iter().map(|s| s.x.len()).sum();
    let solved: Vec<Solved> =
        segs.par_iter().map(|s| solve_nuisance_within(model, s, s.start, settings, 1)).collect();
    let total: f64 = solved.iter().map(|s| s.1).sum();
    Rough { cost: total / (2.0 * samples.max(1) as f64), nuis: solved.into_iter().map(|s| s.0).collect() }
}

/// Cost per scored sample of a model on segments, each segment's initial state solved.
pub(crate) fn segments_cost(model: &BeltModel, segs: &[Segment], settings: &Settings) -> f64 {
    evaluate_model(model, Vec::new(), segs, settings, None).cost_per_sample()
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
/// support, and mu0. The equation-error fit's flags do not hold a parameter: one it
/// drove to a dead end (two equal exponentials, a vmax_p below every slip) is where the
/// motion moves it. Only a vmax_p at or beyond the fastest slip with v_rel > 0 stays
/// held (`start` has it there): beyond it only the slope of T+ is seen. `known` are the
/// supported branches ([`branch_support`]), `fastest` that slip.
pub(crate) fn free_parameters(known: [bool; 2], fastest: f64, start: &[f64]) -> Vec<usize> {
    (0..9)
        .filter(|&i| match i {
            2 => known[0] && start[2] < fastest,
            0..=1 => known[0],
            3..=7 => known[1],
            _ => true,
        })
        .collect()
}

/// The fastest slip with v_rel > 0 among the equation-error fit's samples [m/s].
fn fastest_forward_slip(signals: &[Signals]) -> f64 {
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
const PROBE: usize = 16;

/// Starts that go on from the first round of short fits on the probe cycles.
const KEEP: usize = 3;

/// About `n` of the segments, spread evenly over them, and among them at least a
/// quarter of `n` (or all there are) of those that slip on each branch: a branch that
/// only a few cycles exercise (the overshoot of a reversal) is otherwise left out, and
/// its constants, free and uninformed there, go anywhere a fit on the few sends them.
fn spread(segs: &[Segment], n: usize) -> Vec<Segment> {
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

/// The refinement's start: `start` (the equation-error fit) and the `alternatives` are
/// ranked by their rough output-error cost on a spread subset of the cycles; unless the
/// best is at the noise floor already, each is fitted there for three iterations (in
/// that order, until one reaches the noise floor), the best [`KEEP`] of those ten
/// more, and the lowest end is taken (the rough cost of a
/// start far from the data does not rank its valley; a few iterations do). A start whose velocity constants lie
/// outside the speeds reached has no gradient to come back with (a vmax_p below every
/// slip holds T+ flat), so a local fit from one start ends where that start put it.
fn choose_start<'a>(
    segs: &[Segment],
    start: &Params,
    alternatives: &[Params],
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
        .chain(alternatives)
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
    let short = |p: Vec<f64>, iters: u64| {
        let until = Until { iters, ftol: 1e-4, stop: None, stderr: false };
        fit_output_error(&probe, space(p), settings, &until, None).map(|f| (f.ssr, f.theta))
    };
    // (In the order of their rough costs; one that reaches the noise floor ends the round.)
    let mut round: Vec<(f64, Vec<f64>)> = Vec::new();
    for (_, p) in ranked {
        let fit = short(p, 3)?;
        if at_noise_floor(fit.0 / (2.0 * samples as f64), samples) {
            return Ok(fit.1);
        }
        round.push(fit);
    }
    round.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(f64, Vec<f64>)> = None;
    for (_, p) in round.into_iter().take(KEEP) {
        let fit = short(p, 10)?;
        if best.as_ref().is_none_or(|b| fit.0 < b.0) {
            best = Some(fit);
        }
    }
    Ok(best.map_or_else(|| start.to_vec(), |b| b.1))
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
    for i in [2, 6, 7] {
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
const CEILING: f64 = 100.0;

/// How many times the largest spring force a friction level may reach ([`base_space`]).
const LEVELS: f64 = 10.0;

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
    let build = |p: &[f64]| belt_model(rig, p.try_into().expect("nine parameters"));
    let speeds = ranges(signals);
    // Each start frees what it can move (a vmax_p it has below the fastest slip).
    let space = |theta: Vec<f64>| {
        let free = free_parameters(known, fastest, &theta);
        base_space(theta[..].try_into().expect("nine parameters"), free, speeds, &build)
    };
    let as_input = |e: crate::Error| match e {
        crate::Error::Usage(m) => data_error(m),
        e => e,
    };
    // A vmax_p the equation-error fit held at the fastest slip starts just below it, free:
    // that fit sees the forward slip only between guard bands, and T+ may well level off
    // within the speeds the motion reaches.
    let mut start = start.clone();
    if known[0] && start.params[2] >= fastest {
        start.params[2] = 0.9 * fastest;
    }
    let first = evaluate(&build, start.params.to_vec(), &segs, settings, None);
    let cost_before = first.cost_per_sample();
    let theta0 =
        choose_start(&segs, &start.params, alternatives, &build, &space, settings).map_err(as_input)?;
    let moved = theta0 != start.params.to_vec();
    // A long recording (at least twice SUBSET cycles) is refined first on a subset of its
    // cycles spread over it (every k-th, k = N / SUBSET: SUBSET to 2 SUBSET - 1 of them):
    // from that optimum, a few of the full fit's standard errors away, the fit on all
    // cycles ends in a few iterations, where from the equation-error start every
    // iteration on all of them would travel the whole way.
    let stride = segs.len() / SUBSET;
    let (theta0, seed) = if stride >= 2 {
        let subset = spread(&segs, segs.len() / stride);
        let until = Until { stderr: false, ..Until::converged(REFINE_ITERS) };
        let sub = fit_output_error(&subset, space(theta0), settings, &until, None).map_err(as_input)?;
        (sub.theta, None)
    } else {
        (theta0, (!moved).then_some(first))
    };
    let free = free_parameters(known, fastest, &theta0);
    let oe = fit_output_error(&segs, space(theta0), settings, &Until::converged(REFINE_ITERS), seed)
        .map_err(as_input)?;
    let params: Params = oe.theta.clone().try_into().expect("nine parameters");
    let j = oe.jacobian.clone().expect("asked for");
    let (chi2, iterations, samples) = (oe.chi2, oe.iterations, oe.samples);
    let mut warnings: Vec<String> = start
        .warnings
        .iter()
        .filter(|w| !w.contains("poorly identified") && !w.contains("not separated"))
        .cloned()
        .collect();
    let residuals: Vec<f64> = oe.end.residuals.concat();
    let clusters = cycle_clusters(&oe.end.residuals);
    let spread = Spread {
        residuals: &residuals,
        clusters: &clusters,
        resolution: RESOLVED * settings.rtol,
        strict: true,
    };
    let (mut stderr, mut identified) = uncertainty(&j, chi2, &spread, &free, &params, &mut warnings);
    // With vmax_p held at the fastest slip, Tmin_p is the line's value there: the slope
    // is what the data determine, not the model's constant.
    if (!free.contains(&2) || params[2] >= 0.99 * fastest) && identified[1] {
        for i in [1, 2] {
            stderr[i] = f64::NAN;
            identified[i] = false;
        }
        warnings.push(
            "Tmin_p and vmax_p have no standard error: with vmax_p at the fastest slip or beyond, Tmin_p is the line's value there, \
             and the slope of T+ over the speeds reached is what the data determine"
                .into(),
        );
    }
    // A branch the motion identified after all is no longer reported missing.
    let stale = |w: &String| {
        (identified[0] && w.starts_with("T+ is not identified"))
            || (identified[3] && w.starts_with("T- is not identified"))
            || (free.contains(&2) && w.starts_with("vmax_p is not identified"))
            || super::fit::NAMES
                .iter()
                .enumerate()
                .any(|(i, n)| identified[i] && w.starts_with(&format!("{n} is not identified")))
    };
    warnings.retain(|w| !stale(w));
    if dropped > 0 {
        warnings.push(format!(
            "{dropped} cycle(s) left out of the output-error refinement: they reverse into a branch the data do not identify"
        ));
    }
    if oe.capped {
        // A standard error is a promise about the optimum; a fit that did not reach it
        // makes none.
        stderr = [f64::NAN; 9];
        warnings.push(format!(
            "the output-error refinement stopped at its cap of {iterations} iterations before its convergence tests held: \
             the parameters may still be off their optimum, and no standard errors are given"
        ));
    }
    let fit =
        Fit { params, stderr, identified, warnings, rmse: start.rmse, chi2, iterations, n_obs: 2 * samples };
    Ok(Refined {
        fit,
        segments: segs.len(),
        cost_per_sample_before: cost_before,
        cost_per_sample: oe.cost_per_sample,
        samples,
        segs,
        // (Its Jacobian is in the refinement's coordinates, which no later fit shares.)
        end: oe.end.without_jacobian(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Forward differences of (sin x, x^3) at the simulator's step against the analytic
    /// derivatives: the error is of the order of the step.
    /// A refit on more segments seeded with a fit's end on the first ones (its Jacobian
    /// there) differences only the new segments' rows at its start, and ends where the
    /// same refit seeded without those rows does.
    #[test]
    fn a_seeded_jacobian_prefix_gives_the_same_refit() {
        use crate::model::{read_model, Model};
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
        let build = |p: &[f64]| crate::identify::belt_model(&rig.rig, p.try_into().expect("nine"));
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

    #[test]
    fn forward_differences_match_the_derivative() {
        let h = fd_step(&crate::identify::sim_settings());
        let x = [0.7, 1.3];
        let f = |x: &[f64; 2]| vec![x[0].sin() * x[1], x[1].powi(3)];
        let j = forward(
            2,
            |c, d| {
                let mut y = x;
                y[c] += d;
                f(&y)
            },
            &[h, h],
            &f(&x),
        );
        let exact = [[x[0].cos() * x[1], x[0].sin()], [0.0, 3.0 * x[1] * x[1]]];
        for r in 0..2 {
            for c in 0..2 {
                assert!(
                    (j[(r, c)] - exact[r][c]).abs() < 10.0 * h,
                    "{r} {c}: {} vs {}",
                    j[(r, c)],
                    exact[r][c]
                );
            }
        }
    }
}
