//! The non-smooth engine: adaptive Dormand-Prince within a mode, switching functions
//! watched on the dense output, and the switching point reached by Hénon's method.
//!
//! **Hénon's method** (M. Hénon, "On the numerical computation of Poincaré maps",
//! Physica D 5 (1982) 412-414): once a step has bracketed a root of a switching function
//! `g`, the last step is taken with `g` itself as the independent variable,
//! `dX/dg = f(X) / (dg/dt)`, from `g(X_a)` to exactly 0. The step lands on the surface
//! with the integrator's own local error instead of an interpolation or an iteration
//! error. Time is component 0 of the state, so it is integrated like any other
//! coordinate in the swapped system.
//!
//! **Switching policy** (what keeps grazing and repeated switching from stalling):
//! 1. A switching function is positive inside its mode. A step triggers it when a sample
//!    of `g` on the dense output goes from `> 0` to `<= 0`, or from "zero within
//!    `event_tol`" at the start of the step to clearly negative (a mode entered on its own
//!    boundary that then leaves it; if `g` rises at the start, it went inside first and
//!    the crossing is the one after its peak). A tangential touch that never goes
//!    negative does not trigger, so a grazing contact does not switch.
//! 2. The new mode is chosen by the system from the value *and rate* of its constraint
//!    functions (`HybridSystem::switch`), so it is consistent to first order and is not
//!    left again at the same instant.
//! 3. Consecutive switchings closer together than `instant` are counted (`chatter`) and
//!    the count is handed to the system, which then decides with a closed tolerance
//!    interval (see `belt::BeltSystem::classify_at_rest`). Past `max_chatter` the run
//!    stops with an error naming the time and the state instead of looping.
//! 4. Work is bounded: at most `max_steps` steps in all and a step never shorter than
//!    `h_min`; either limit stops the run with the time and the state. A [`Budget`]
//!    shared by the settings of many runs bounds their steps together.

use super::rk::{Method, Step};
use crate::error::SimError;

/// A piecewise-smooth system as a set of modes, each with a smooth right-hand side and
/// switching functions.
pub trait HybridSystem<const N: usize> {
    type Mode: Copy + PartialEq + std::fmt::Debug;
    /// Right-hand side in `mode`; component 0 is time, so `dx[0] = 1`.
    fn rhs(&self, mode: &Self::Mode, x: &[f64; N], dx: &mut [f64; N]);
    fn n_events(&self, mode: &Self::Mode) -> usize;
    /// Switching function `k` of `mode`: positive while the mode holds.
    fn event(&self, mode: &Self::Mode, k: usize, x: &[f64; N]) -> f64;
    /// Its time derivative along the mode's flow, `dx` being `rhs` at `x`.
    fn event_rate(&self, mode: &Self::Mode, k: usize, x: &[f64; N], dx: &[f64; N]) -> f64;
    /// `|g|` below which switching function `k` counts as zero.
    fn event_tol(&self, mode: &Self::Mode, k: usize) -> f64;
    /// The mode after switching function `k` reached zero at `x`; may project `x` onto
    /// the surface (for example `v = v_b` on entering stick). `chatter` counts the
    /// switchings that came just before at the same instant.
    fn switch(&self, mode: &Self::Mode, k: usize, x: &mut [f64; N], chatter: u32) -> Self::Mode;
    /// The longest step the system's own time scales allow (a periodic drive's).
    fn h_max(&self) -> f64 {
        f64::INFINITY
    }
    /// The next time after `t` at which the right-hand side has a kink in time (the
    /// samples of a recorded drive); steps end there instead of straddling it.
    fn next_break(&self, _t: f64) -> f64 {
        f64::INFINITY
    }
    /// Whether event `k` is only a kink of the right-hand side (a breakpoint: the step
    /// lands on it so that no step straddles it), not a change of phase.
    fn is_breakpoint(&self, _mode: &Self::Mode, _k: usize) -> bool {
        false
    }
    fn initial_mode(&self, x: &mut [f64; N]) -> Self::Mode;
    /// Characteristic magnitude of each component; absolute tolerances are `rtol * scale`.
    fn scales(&self) -> [f64; N];
    /// The state in words, for error messages.
    fn describe(&self, mode: &Self::Mode, x: &[f64; N]) -> String;
}

/// Integrator settings; build with `Settings::new` and the checked `with_*` methods.
#[derive(Clone, Debug)]
pub struct Settings {
    pub(crate) rtol: f64,
    pub(crate) h_fixed: Option<f64>,
    pub(crate) h_max: f64,
    pub(crate) max_steps: u64,
    pub(crate) max_chatter: u32,
    pub(crate) method: Method,
    pub(crate) budget: Option<std::sync::Arc<Budget>>,
}

/// Integration steps shared by every run whose settings hold it (the clones of one
/// `Settings`): a job of many simulations (a fit, a diagnosis) stops when they are
/// spent instead of running on without end.
#[derive(Debug)]
pub struct Budget {
    steps: u64,
    spent: std::sync::atomic::AtomicU64,
    /// The budget this one is a part of: its runs spend that too.
    parent: Option<std::sync::Arc<Budget>>,
}

impl Budget {
    pub fn new(steps: u64) -> std::sync::Arc<Budget> {
        Budget::within(None, steps)
    }
    /// `steps` of `parent` (if any): runs under it spend both, and stop when either is spent.
    pub fn within(parent: Option<&std::sync::Arc<Budget>>, steps: u64) -> std::sync::Arc<Budget> {
        std::sync::Arc::new(Budget {
            steps,
            spent: std::sync::atomic::AtomicU64::new(0),
            parent: parent.cloned(),
        })
    }
    /// The steps it allows.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The steps taken so far by all runs that share it.
    pub fn spent(&self) -> u64 {
        self.spent.load(std::sync::atomic::Ordering::Relaxed)
    }
    pub fn exhausted(&self) -> bool {
        self.spent() >= self.steps || self.parent.as_ref().is_some_and(|p| p.exhausted())
    }
    /// What a run stopped by this budget says.
    fn spent_message(&self) -> String {
        format!("the job's budget of {} steps is spent", self.steps)
    }
    /// Record `n` steps; whether the budget (or its parent) is spent.
    fn spend(&self, n: u64) -> bool {
        let parent = self.parent.as_ref().is_some_and(|p| p.spend(n));
        self.spent.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n >= self.steps || parent
    }
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            rtol: 1e-10,
            h_fixed: None,
            h_max: f64::INFINITY,
            max_steps: 200_000_000,
            max_chatter: 12,
            method: Method::Dop853,
            budget: None,
        }
    }
}

impl Settings {
    pub fn new() -> Self {
        Self::default()
    }
    /// Relative tolerance of the local error, in [1e-15, 1e-2].
    pub fn with_rtol(mut self, rtol: f64) -> Result<Self, String> {
        if !(1e-15..=1e-2).contains(&rtol) {
            return Err(format!("rtol must be in [1e-15, 1e-2], got {rtol}"));
        }
        self.rtol = rtol;
        Ok(self)
    }
    /// The Runge-Kutta pair (default DOP853).
    pub fn with_method(mut self, method: Method) -> Self {
        self.method = method;
        self
    }
    /// Fixed step size (no error control), for convergence studies.
    pub fn with_fixed_step(mut self, h: f64) -> Result<Self, String> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(format!("fixed step must be positive and finite, got {h}"));
        }
        self.h_fixed = Some(h);
        Ok(self)
    }
    /// Upper bound of the step size (a recorded drive signal needs it at its sampling).
    pub fn with_max_step(mut self, h: f64) -> Result<Self, String> {
        if !(h > 0.0) {
            return Err(format!("maximum step must be positive, got {h}"));
        }
        self.h_max = h;
        Ok(self)
    }
    pub fn with_max_steps(mut self, n: u64) -> Result<Self, String> {
        if n == 0 {
            return Err("max_steps must be at least 1".into());
        }
        self.max_steps = n;
        Ok(self)
    }
    /// Share `budget` among every run with these settings (and their clones).
    pub fn with_budget(mut self, budget: std::sync::Arc<Budget>) -> Self {
        self.budget = Some(budget);
        self
    }
    /// These settings with `steps` of their budget (of none, if they have none) set apart
    /// for the runs of the clones returned, and that part.
    pub fn with_part(&self, steps: u64) -> (Self, std::sync::Arc<Budget>) {
        let part = Budget::within(self.budget.as_ref(), steps);
        (self.clone().with_budget(part.clone()), part)
    }
}

/// What a run cost.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Stats {
    pub steps: u64,
    pub rejected: u64,
    pub switchings: u64,
    /// Kinks of the right-hand side landed on (lift-off, the end of a linear branch).
    pub breakpoints: u64,
    pub henon_steps: u64,
    /// Switchings located by the dense output because Hénon's step could not be taken
    /// (the switching function was not monotone over the step, or its rate vanished).
    pub henon_fallbacks: u64,
    /// Switchings at the same instant as the one before (see the policy above).
    pub chatter: u64,
}

impl Stats {
    /// Add the counts of another run.
    pub fn add(&mut self, o: &Stats) {
        self.steps += o.steps;
        self.rejected += o.rejected;
        self.switchings += o.switchings;
        self.breakpoints += o.breakpoints;
        self.henon_steps += o.henon_steps;
        self.henon_fallbacks += o.henon_fallbacks;
        self.chatter += o.chatter;
    }
}

/// What the engine reports while it runs.
pub trait Observer<const N: usize, M> {
    /// The state at an output time.
    fn sample(&mut self, x: &[f64; N], mode: &M);
    /// The output time `t` at `theta` of step `s`: the state there to [`Self::sample`]
    /// (an observer of a few components can take only those).
    fn sample_step(&mut self, s: &Step<N>, theta: f64, t: f64, mode: &M) {
        let mut x = s.dense(theta);
        x[0] = t;
        self.sample(&x, mode);
    }
    /// A switching at `x` (on the surface, before the new mode projects the state)
    /// from `from` to `to`.
    fn switched(&mut self, _x: &[f64; N], _from: &M, _to: &M) {}
    /// Called every few hundred steps with the current time.
    fn progress(&mut self, _t: f64) {}
}

/// Output times `t0 + k dt`, k = 0, 1, ...
#[derive(Clone, Copy, Debug)]
pub struct Grid {
    pub t0: f64,
    pub dt: f64,
}

struct Emitter {
    grid: Option<Grid>,
    next: u64,
}

impl Emitter {
    fn next_time(&self) -> f64 {
        match self.grid {
            Some(g) => g.t0 + self.next as f64 * g.dt,
            None => f64::INFINITY,
        }
    }
    /// Emit every grid time in (or at the start of) the step up to `t_upto` from its
    /// dense output.
    fn emit<const N: usize, M, O: Observer<N, M>>(
        &mut self,
        s: &Step<N>,
        t_upto: f64,
        mode: &M,
        obs: &mut O,
    ) {
        let t0 = s.y0[0];
        loop {
            let t = self.next_time();
            // Written so that a time that is not a number ends the loop too.
            if !(t
                <= t_upto * (1.0 + 4.0 * f64::EPSILON)
                    + 4.0 * f64::EPSILON * f64::MIN_POSITIVE.max(t_upto.abs()))
            {
                break;
            }
            let theta = if s.h != 0.0 { ((t - t0) / s.h).clamp(0.0, 1.0) } else { 0.0 };
            obs.sample_step(s, theta, t, mode);
            self.next += 1;
        }
    }
}

/// Run `sys` from `x0` to time `t_end`, sampling on `grid`.
pub fn run<const N: usize, S: HybridSystem<N>, O: Observer<N, S::Mode>>(
    sys: &S,
    x0: [f64; N],
    t_end: f64,
    grid: Option<Grid>,
    settings: &Settings,
    obs: &mut O,
) -> Result<Stats, SimError> {
    resume(sys, x0, None, t_end, grid, settings, obs).map(|end| end.stats)
}

/// Where a run ended: the state and mode at its end time, to go on from exactly there.
#[derive(Clone, Debug)]
pub struct End<const N: usize, M> {
    pub x: [f64; N],
    pub mode: M,
    pub stats: Stats,
}

/// [`run`] from `x0` in `mode` (the mode a run [`End`]ed in, so that a mode's memory,
/// such as when a stick phase began, carries over), or in the system's initial mode
/// when `None`; returns the end.
pub fn resume<const N: usize, S: HybridSystem<N>, O: Observer<N, S::Mode>>(
    sys: &S,
    x0: [f64; N],
    mode: Option<S::Mode>,
    t_end: f64,
    grid: Option<Grid>,
    settings: &Settings,
    obs: &mut O,
) -> Result<End<N, S::Mode>, SimError> {
    let mut x = x0;
    let mut mode = match mode {
        Some(m) => m,
        None => sys.initial_mode(&mut x),
    };
    // A spent budget stops every run started after it, the short ones too (the check in
    // the loop comes every BUDGET_BATCH steps).
    if let Some(b) = settings.budget.as_ref().filter(|b| b.exhausted()) {
        return Err(stop(sys, &mode, &x, &b.spent_message()));
    }
    let scales = sys.scales();
    let rtol = settings.rtol;
    let mut atol = [0.0; N];
    for i in 0..N {
        atol[i] = rtol * scales[i];
    }
    let t_scale = scales[0];
    let h_min = 1e-14 * t_scale.max(t_end.abs());
    let instant = 1e-12 * t_scale.max(t_end.abs());
    let mut stats = Stats::default();
    let mut emitter = Emitter { grid, next: 0 };
    let mut f0 = [0.0; N];
    sys.rhs(&mode, &x, &mut f0);
    // A new mode starts with a short step, so that a phase shorter than the steps of
    // the mode before (a slip of a fraction of a millisecond) is resolved, not stepped
    // over.
    let h_start = (0.01 * rtol.powf(0.2) * t_scale).min(settings.h_max);
    let mut h = settings.h_fixed.unwrap_or(h_start);
    let mut chatter = 0u32;
    let mut last_switch = f64::NEG_INFINITY;

    // The initial sample, if the grid starts here.
    if emitter.next_time() <= x[0] {
        let s = Step::<N>::constant(x);
        emitter.emit(&s, x[0], &mode, obs);
    }

    while x[0] < t_end {
        let t = x[0];
        let remaining = t_end - t;
        h = h.min(settings.h_max).min(sys.h_max());
        if h > remaining || h * 1.01 >= remaining {
            h = remaining;
        }
        let t_break = sys.next_break(t);
        let to_break = t_break < t + h;
        if to_break {
            h = t_break - t;
        }
        if settings.h_fixed.is_none() && h < h_min && h < remaining {
            return Err(stop(sys, &mode, &x, "the step size collapsed below 1e-14 of the time scale"));
        }
        stats.steps += 1;
        if stats.steps > settings.max_steps {
            return Err(stop(sys, &mode, &x, &format!("more than {} steps", settings.max_steps)));
        }
        if stats.steps % BUDGET_BATCH == 0 {
            obs.progress(t);
            if let Some(b) = &settings.budget {
                if b.spend(BUDGET_BATCH) {
                    return Err(stop(sys, &mode, &x, &b.spent_message()));
                }
            }
        }
        let mut f = |y: &[f64; N], d: &mut [f64; N]| sys.rhs(&mode, y, d);
        let s = settings.method.step(&mut f, &x, &f0, h, rtol, &atol);
        if settings.h_fixed.is_none() && !(s.err <= 1.0) {
            stats.rejected += 1;
            h *= if s.err.is_nan() { 0.2 } else { settings.method.step_factor(s.err).min(1.0) };
            continue;
        }
        match first_crossing(sys, &mode, &s) {
            Some((k, theta)) => {
                let mut xe = land(sys, &mode, k, &s, theta, settings, &atol, &mut stats);
                if xe.iter().any(|v| !v.is_finite()) {
                    return Err(stop(
                        sys,
                        &mode,
                        &s.y0,
                        "the switching state is not finite: the model cannot be integrated here",
                    ));
                }
                emitter.emit(&s, xe[0], &mode, obs);
                chatter = if xe[0] - last_switch <= instant { chatter + 1 } else { 0 };
                if chatter > 0 {
                    stats.chatter += 1;
                }
                if chatter > settings.max_chatter {
                    return Err(stop(
                        sys,
                        &mode,
                        &xe,
                        &format!(
                            "{} switchings at one instant: the switching accumulates (Zeno point)",
                            chatter
                        ),
                    ));
                }
                let breakpoint = sys.is_breakpoint(&mode, k);
                let on_surface = xe;
                let new_mode = sys.switch(&mode, k, &mut xe, chatter);
                if breakpoint {
                    stats.breakpoints += 1;
                } else {
                    obs.switched(&on_surface, &mode, &new_mode);
                    stats.switchings += 1;
                    if settings.h_fixed.is_none() {
                        h = h.min(h_start);
                    }
                }
                last_switch = xe[0];
                mode = new_mode;
                x = xe;
                sys.rhs(&mode, &x, &mut f0);
            }
            None => {
                emitter.emit(&s, s.y0[0] + h, &mode, obs);
                x = s.y1;
                x[0] = if h == remaining {
                    t_end
                } else if to_break {
                    t_break
                } else {
                    t + h
                };
                f0 = s.f1;
                if settings.h_fixed.is_none() {
                    h *= settings.method.step_factor(s.err);
                }
            }
        }
    }
    if let Some(b) = &settings.budget {
        b.spend(stats.steps % BUDGET_BATCH);
    }
    Ok(End { x, mode, stats })
}

/// Steps between two reports to the observer and the shared budget.
const BUDGET_BATCH: u64 = 512;

fn stop<const N: usize, S: HybridSystem<N>>(sys: &S, mode: &S::Mode, x: &[f64; N], why: &str) -> SimError {
    SimError { t: x[0], message: why.to_string(), state: sys.describe(mode, x) }
}

/// Samples per step at which a switching function is searched once the step is known
/// to hold a crossing, so that the first of several crossings is the one located.
const SAMPLES: usize = 4;

/// The earliest switching function that leaves its mode within the step, and the
/// fraction of the step at which it reaches zero.
///
/// Cheap on the many steps without a switching: the values at both ends decide a sign
/// change, and the rates at both ends (from the FSAL derivatives) reveal an interior
/// minimum, the only way `g` can dip below zero and come back within a step whose ends
/// are both inside. Only then is the dense output searched.
fn first_crossing<const N: usize, S: HybridSystem<N>>(
    sys: &S,
    mode: &S::Mode,
    s: &Step<N>,
) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for k in 0..sys.n_events(mode) {
        let tol = sys.event_tol(mode, k);
        let g_at = |theta: f64| {
            let mut y = if theta == 0.0 {
                s.y0
            } else if theta == 1.0 {
                s.y1
            } else {
                s.dense(theta)
            };
            y[0] = s.y0[0] + theta * s.h;
            sys.event(mode, k, &y)
        };
        let (g0, g1) = (g_at(0.0), g_at(1.0));
        if g0 < -tol {
            // Clearly on the wrong side at the start: the switching is here.
            return Some((k, 0.0));
        }
        let found = if (g0 > 0.0 && g1 <= 0.0) || (g0.abs() <= tol && g1 < -tol) {
            first_root(&g_at, tol, sys.event_rate(mode, k, &s.y0, &s.f0) > 0.0)
        } else if sys.event_rate(mode, k, &s.y0, &s.f0) < 0.0 && sys.event_rate(mode, k, &s.y1, &s.f1) > 0.0 {
            let (tm, gm) = minimise(&g_at, 0.0, 1.0);
            (gm < -tol).then(|| if g0 > 0.0 { illinois(&g_at, 0.0, g0, tm, gm) } else { 0.0 })
        } else {
            None
        };
        if let Some(theta) = found {
            if best.is_none_or(|(_, bt)| theta < bt) {
                best = Some((k, theta));
            }
        }
    }
    best
}

/// The first crossing of a step known to hold one, searched on samples of the dense
/// output and, between them, around sampled minima.
///
/// `rising`: `g` grows at the start. A step that starts on the surface and ends on the
/// wrong side then went inside first (an excursion shorter than a quarter of the step,
/// as after a kink's breakpoint, whose steps are not shortened): the crossing is the
/// one after the excursion's peak, not the start.
fn first_root(g_at: &impl Fn(f64) -> f64, tol: f64, rising: bool) -> Option<f64> {
    let g: Vec<f64> = (0..=SAMPLES).map(|j| g_at(j as f64 / SAMPLES as f64)).collect();
    let theta_of = |j: usize| j as f64 / SAMPLES as f64;
    // Still on the surface the step started on (|g| within tolerance so far)?
    let mut on_surface = g[0].abs() <= tol;
    for j in 1..=SAMPLES {
        let (ta, ga, gb) = (theta_of(j - 1), g[j - 1], g[j]);
        if ga > 0.0 && gb <= 0.0 {
            return Some(illinois(g_at, ta, ga, theta_of(j), gb));
        }
        if on_surface && gb < -tol {
            if rising {
                let (tm, neg_peak) = minimise(&|th: f64| -g_at(th), ta, theta_of(j));
                if -neg_peak > tol {
                    return Some(illinois(g_at, tm, -neg_peak, theta_of(j), gb));
                }
            }
            // Left the surface to the wrong side: the switching is where it left.
            return Some(ta);
        }
        on_surface &= gb.abs() <= tol;
        if j < SAMPLES && ga > gb && g[j + 1] > gb {
            let (tm, gm) = minimise(g_at, ta, theta_of(j + 1));
            if gm < -tol {
                return Some(if ga > 0.0 { illinois(g_at, ta, ga, tm, gm) } else { ta });
            }
        }
    }
    None
}

/// Golden-section search for the minimum of `g` on [a, b]: (argmin, min).
fn minimise(g: &impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut gc, mut gd) = (g(c), g(d));
    for _ in 0..60 {
        if gc < gd {
            b = d;
            d = c;
            gd = gc;
            c = b - r * (b - a);
            gc = g(c);
        } else {
            a = c;
            c = d;
            gc = gd;
            d = a + r * (b - a);
            gd = g(d);
        }
    }
    if gc < gd {
        (c, gc)
    } else {
        (d, gd)
    }
}

/// Illinois variant of regula falsi on a bracket with `ga > 0 >= gb`; returns the left
/// end of the final bracket's root estimate.
fn illinois(g: &impl Fn(f64) -> f64, mut a: f64, mut ga: f64, mut b: f64, mut gb: f64) -> f64 {
    let mut side = 0i8;
    for _ in 0..200 {
        if (b - a).abs() <= 4.0 * f64::EPSILON {
            break;
        }
        let c = (a * gb - b * ga) / (gb - ga);
        let c = if c.is_finite() && c > a && c < b { c } else { 0.5 * (a + b) };
        let gc = g(c);
        if gc > 0.0 {
            a = c;
            ga = gc;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            gb = gc;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        }
    }
    if gb == 0.0 {
        b
    } else {
        a + (b - a) * ga / (ga - gb).max(f64::MIN_POSITIVE)
    }
}

/// The state on the switching surface of event `k`, reached by Hénon's step.
#[allow(clippy::too_many_arguments)]
fn land<const N: usize, S: HybridSystem<N>>(
    sys: &S,
    mode: &S::Mode,
    k: usize,
    s: &Step<N>,
    theta: f64,
    settings: &Settings,
    atol: &[f64; N],
    stats: &mut Stats,
) -> [f64; N] {
    let dense_at = |th: f64| {
        let mut y = s.dense(th);
        y[0] = s.y0[0] + th * s.h;
        y
    };
    let tol = sys.event_tol(mode, k);
    // Hénon's step needs g strictly decreasing from the start point to the root.
    let monotone = |from: f64| {
        (0..=4).all(|j| {
            let th = from + (theta - from) * j as f64 / 4.0;
            let y = dense_at(th);
            let mut d = [0.0; N];
            sys.rhs(mode, &y, &mut d);
            sys.event_rate(mode, k, &y, &d) < 0.0
        })
    };
    if theta > 0.0 && sys.event(mode, k, &s.y0) > tol && monotone(0.0) {
        if let Some(x) = henon(sys, mode, k, s.y0, settings, atol) {
            stats.henon_steps += 1;
            if x[0] >= s.y0[0] && x[0] <= s.y0[0] + s.h * (1.0 + 1e-9) {
                return x;
            }
        }
    }
    stats.henon_fallbacks += 1;
    dense_at(theta)
}

/// Integrate `dX/dg = f(X) / (dg/dt)` from `g(x)` to 0.
fn henon<const N: usize, S: HybridSystem<N>>(
    sys: &S,
    mode: &S::Mode,
    k: usize,
    x: [f64; N],
    settings: &Settings,
    atol: &[f64; N],
) -> Option<[f64; N]> {
    let (rtol, fixed) = (settings.rtol, settings.h_fixed.is_some());
    let mut f = |y: &[f64; N], d: &mut [f64; N]| {
        let mut dx = [0.0; N];
        sys.rhs(mode, y, &mut dx);
        let rate = sys.event_rate(mode, k, y, &dx);
        for i in 0..N {
            d[i] = if rate < 0.0 { dx[i] / rate } else { f64::NAN };
        }
    };
    let mut z = x;
    let mut g = sys.event(mode, k, &z);
    let mut fz = [0.0; N];
    f(&z, &mut fz);
    let mut hs = -g;
    for _ in 0..64 {
        let remaining = -g;
        if hs.abs() >= remaining.abs() {
            hs = remaining;
        }
        let st = settings.method.step(&mut f, &z, &fz, hs, rtol, atol);
        if fixed || st.err <= 1.0 {
            z = st.y1;
            if hs == remaining {
                return z[0].is_finite().then_some(z);
            }
            g += hs;
            fz = st.f1;
            hs *= settings.method.step_factor(st.err);
        } else {
            hs *= if st.err.is_nan() { 0.2 } else { settings.method.step_factor(st.err).min(1.0) };
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x moves up in one mode and down in the other, and each mode ends where x crosses
    /// 0: from x = 0 every mode is left at once, the switchings pile up at one instant.
    struct Zeno;

    impl HybridSystem<2> for Zeno {
        type Mode = bool;
        fn rhs(&self, up: &bool, _: &[f64; 2], dx: &mut [f64; 2]) {
            *dx = [1.0, if *up { 1.0 } else { -1.0 }];
        }
        fn n_events(&self, _: &bool) -> usize {
            1
        }
        fn event(&self, up: &bool, _: usize, x: &[f64; 2]) -> f64 {
            if *up {
                -x[1]
            } else {
                x[1]
            }
        }
        fn event_rate(&self, up: &bool, _: usize, _: &[f64; 2], _: &[f64; 2]) -> f64 {
            let _ = up;
            -1.0
        }
        fn event_tol(&self, _: &bool, _: usize) -> f64 {
            1e-12
        }
        fn switch(&self, up: &bool, _: usize, _: &mut [f64; 2], _: u32) -> bool {
            !*up
        }
        fn initial_mode(&self, _: &mut [f64; 2]) -> bool {
            true
        }
        fn scales(&self) -> [f64; 2] {
            [1.0, 1.0]
        }
        fn describe(&self, up: &bool, x: &[f64; 2]) -> String {
            format!("up {up}, x = {:e}", x[1])
        }
    }

    struct Nothing;
    impl Observer<2, bool> for Nothing {
        fn sample(&mut self, _: &[f64; 2], _: &bool) {}
    }

    /// An accumulation of switchings stops the run with the time, the count and the
    /// state instead of looping.
    #[test]
    fn a_zeno_point_stops_the_run_with_its_state() {
        let e = run(&Zeno, [0.0, -1e-3], 1.0, None, &Settings::new(), &mut Nothing).unwrap_err();
        assert!(e.message.contains("Zeno point"), "{e}");
        assert!((e.t - 1e-3).abs() < 1e-9, "{e}");
        assert!(e.state.contains("x = "), "{e}");
    }

    /// A breakpoint's surface y = 0 reached at t = 1 by y = 0.0025 - (t - 1.05)^2, which
    /// crosses back at t = 1.1, landed a rounding error short: the step after the
    /// breakpoint is as long as the steps before (the right-hand side is linear in t, so
    /// they grow long), longer than the excursion. The way back is found at t = 1.1; taken
    /// as a leave at t = 1, the piece toggled at that instant until the run stopped as a
    /// Zeno point (as a fitted belt model did at its vmax_p kink).
    #[test]
    fn an_excursion_shorter_than_the_step_after_a_breakpoint_is_kept() {
        struct Hump(std::cell::RefCell<Vec<f64>>);
        impl HybridSystem<2> for Hump {
            type Mode = bool;
            fn rhs(&self, _: &bool, x: &[f64; 2], dx: &mut [f64; 2]) {
                *dx = [1.0, -2.0 * (x[0] - 1.05)];
            }
            fn n_events(&self, _: &bool) -> usize {
                1
            }
            fn is_breakpoint(&self, _: &bool, _: usize) -> bool {
                true
            }
            /// Positive while the mode holds: `above` while y > 0.
            fn event(&self, above: &bool, _: usize, x: &[f64; 2]) -> f64 {
                if *above {
                    x[1]
                } else {
                    -x[1]
                }
            }
            fn event_rate(&self, above: &bool, _: usize, _: &[f64; 2], dx: &[f64; 2]) -> f64 {
                if *above {
                    dx[1]
                } else {
                    -dx[1]
                }
            }
            fn event_tol(&self, _: &bool, _: usize) -> f64 {
                1e-12
            }
            fn switch(&self, above: &bool, _: usize, x: &mut [f64; 2], _: u32) -> bool {
                self.0.borrow_mut().push(x[0]);
                // Landed a rounding error short of the surface, as a real landing can.
                x[1] = if *above { 1e-16 } else { -1e-16 };
                !*above
            }
            fn initial_mode(&self, _: &mut [f64; 2]) -> bool {
                false
            }
            fn scales(&self) -> [f64; 2] {
                [1.0, 1.0]
            }
            fn describe(&self, above: &bool, x: &[f64; 2]) -> String {
                format!("above {above}, y = {:e}", x[1])
            }
        }
        let sys = Hump(std::cell::RefCell::new(Vec::new()));
        let stats =
            run(&sys, [0.0, 0.0025 - 1.05 * 1.05], 2.0, None, &Settings::new(), &mut Nothing).unwrap();
        let at = sys.0.borrow().clone();
        assert_eq!(at.len(), 2, "breakpoints at {at:?}");
        assert!((at[0] - 1.0).abs() < 1e-9 && (at[1] - 1.1).abs() < 1e-9, "breakpoints at {at:?}");
        assert_eq!(stats.chatter, 0);
    }

    /// Clones of one `Settings` share its budget: the second run stops when the two
    /// together have taken the steps it allows, and says so; a part of it stops its own
    /// runs and charges the whole.
    #[test]
    fn a_budget_is_shared_by_the_runs_of_its_settings() {
        struct Drift;
        impl HybridSystem<2> for Drift {
            type Mode = ();
            fn rhs(&self, _: &(), x: &[f64; 2], dx: &mut [f64; 2]) {
                *dx = [1.0, (40.0 * x[0]).cos()];
            }
            fn n_events(&self, _: &()) -> usize {
                0
            }
            fn event(&self, _: &(), _: usize, _: &[f64; 2]) -> f64 {
                1.0
            }
            fn event_rate(&self, _: &(), _: usize, _: &[f64; 2], _: &[f64; 2]) -> f64 {
                0.0
            }
            fn event_tol(&self, _: &(), _: usize) -> f64 {
                0.0
            }
            fn switch(&self, _: &(), _: usize, _: &mut [f64; 2], _: u32) {}
            fn initial_mode(&self, _: &mut [f64; 2]) {}
            fn scales(&self) -> [f64; 2] {
                [1.0, 1.0]
            }
            fn describe(&self, _: &(), x: &[f64; 2]) -> String {
                format!("x = {:e}", x[1])
            }
        }
        struct Unit;
        impl Observer<2, ()> for Unit {
            fn sample(&mut self, _: &[f64; 2], _: &()) {}
        }
        let alone = run(&Drift, [0.0, 0.0], 20.0, None, &Settings::new(), &mut Unit).unwrap().steps;
        let budget = Budget::new(alone + alone / 2);
        let settings = Settings::new().with_budget(budget.clone());
        assert_eq!(run(&Drift, [0.0, 0.0], 20.0, None, &settings.clone(), &mut Unit).unwrap().steps, alone);
        assert_eq!(budget.spent(), alone);
        let e = run(&Drift, [0.0, 0.0], 20.0, None, &settings, &mut Unit).unwrap_err();
        assert!(e.message.contains(&format!("budget of {} steps", alone + alone / 2)), "{e}");
        assert!(budget.exhausted() && e.t < 20.0);
        // Once it is spent, a run started after it stops at once, however short.
        assert_eq!(run(&Drift, [0.0, 0.0], 20.0, None, &settings, &mut Unit).unwrap_err().t, 0.0);
        // A part of a budget stops its runs at its own steps and charges them to the whole.
        let whole = Budget::new(10 * alone);
        let (part_settings, part) = Settings::new().with_budget(whole.clone()).with_part(alone / 2);
        let e = run(&Drift, [0.0, 0.0], 20.0, None, &part_settings, &mut Unit).unwrap_err();
        assert!(e.t > 0.0 && e.t < 20.0 && part.exhausted() && !whole.exhausted(), "{e}");
        assert_eq!(whole.spent(), part.spent());
        assert_eq!(run(&Drift, [0.0, 0.0], 20.0, None, &part_settings, &mut Unit).unwrap_err().t, 0.0);
    }
}
