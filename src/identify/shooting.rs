//! Multiple shooting over cycles: each segment starts inside a stick phase (the block
//! moving with the belt), so the simulator itself predicts the breakaway from the static
//! limits, the slip that follows, and the re-stick. Each segment has its own initial
//! x, y and w (nuisance parameters: taken from filtered signals they are off by enough
//! to dominate the cost), solved here for given friction parameters.

use super::reconstruct::Signals;
use super::stick::{restick, stuck_state};
use crate::model::{BeltModel, Initial};
use crate::sim::{self, BeltRun, Settings};
use crate::solver::lm::LevenbergMarquardt;
use argmin::core::{Error as ArgminError, Executor, Jacobian, Operator, State};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// One shooting segment: from inside a stick phase to just after the next re-stick.
#[derive(Clone, Debug)]
pub(crate) struct Segment {
    /// Which recording (its index) and the sample it starts at.
    pub(crate) id: (usize, usize),
    /// Where the segment starts, as a fraction of its recording (for held-out splits).
    pub(crate) position: f64,
    pub(crate) t0: f64,
    pub(crate) dt: f64,
    pub(crate) v_b: f64,
    pub(crate) x: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) sx: f64,
    pub(crate) sy: f64,
    /// Initial x, y, w taken from the filtered signals.
    pub(crate) start: [f64; 3],
    /// Distance slid before the segment and time already stuck at its start.
    pub(crate) slid: f64,
    pub(crate) stuck_for: f64,
    /// Scales of x, y, w for the finite differences.
    pub(crate) scale: [f64; 3],
    /// Whether the segment slips with v_rel > 0 and with v_rel < 0 (a reversal makes
    /// one segment exercise both branches).
    pub(crate) slips: [bool; 2],
}

impl Segment {
    /// Samples `a..=b` of recording number `recording`; the initial state is taken at `a`.
    pub(crate) fn new(s: &Signals, recording: usize, a: usize, b: usize) -> Segment {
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
pub(crate) fn residuals(model: &BeltModel, seg: &Segment, nuis: &[f64; 3], settings: &Settings) -> Vec<f64> {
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
pub(crate) fn fd_step(settings: &Settings) -> f64 {
    settings.rtol.sqrt()
}

/// The step of the nuisance's differences, relative to the signals' scale. The initial
/// state moves the breakaway that follows it, and the residuals are smooth in it only
/// on a scale well below [`fd_step`]: with that step the nuisance fit from a third of
/// the dwell gain (the test in diagnose) ends in another valley.
pub(crate) const NUISANCE_STEP: f64 = 1e-6;

/// One segment's nuisance problem for given friction parameters.
pub(crate) struct Nuisance<'a> {
    pub(crate) model: &'a BeltModel,
    pub(crate) seg: &'a Segment,
    pub(crate) settings: &'a Settings,
    /// The last point evaluated and its residuals: Levenberg-Marquardt asks for the
    /// Jacobian at the point it last accepted, which is the last it evaluated.
    pub(crate) last: std::cell::RefCell<Option<([f64; 3], Vec<f64>)>>,
}

impl Nuisance<'_> {
    pub(crate) fn new<'a>(model: &'a BeltModel, seg: &'a Segment, settings: &'a Settings) -> Nuisance<'a> {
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
    pub(crate) fn jac(&self, n: &[f64; 3], at: &[f64]) -> DMatrix<f64> {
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
pub(crate) const OUTER_ATOL: f64 = 5e-3;

/// One segment's nuisance optimum from `from`, its sum of squared residuals, and its
/// residuals when the solve's last simulation was at the optimum (as it is unless the
/// last trial step was refused).
pub(crate) fn solve_nuisance(
    model: &BeltModel,
    seg: &Segment,
    from: [f64; 3],
    settings: &Settings,
) -> Solved {
    solve_nuisance_within(model, seg, from, settings, 30)
}

/// [`solve_nuisance`] in at most `iters` iterations.
pub(crate) fn solve_nuisance_within(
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
pub(crate) type Solved = ([f64; 3], f64, Option<Vec<f64>>);

/// The nuisance optimum from the latest one, `last`; when that leaves the segment off
/// its noise floor (a cost per sample above 4, twice the noise in rms) and the segment's
/// own start is already better than it, the optimum from there. A trial model far from
/// the data can move a segment's state onto another cycle (a breakaway one period
/// later), and a local solve from there stays on it after the parameters have come
/// back. (One simulation decides, so that a segment no start fits costs no second solve.)
pub(crate) fn nuisance_from(model: &BeltModel, seg: &Segment, last: [f64; 3], settings: &Settings) -> Solved {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Forward differences of (sin x, x^3) at the simulator's step against the analytic
    /// derivatives: the error is of the order of the step.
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
