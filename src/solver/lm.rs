//! Levenberg-Marquardt as an argmin [`Solver`].
//!
//! argmin 0.11 has Gauss-Newton but not Levenberg-Marquardt (an open request there), and
//! Gauss-Newton diverges from the rough starts that friction fits get. This is the
//! damped Gauss-Newton step of K. Madsen, H. B. Nielsen and O. Tingleff, *Methods for
//! Non-Linear Least Squares Problems* (2nd ed., 2004), Algorithm 3.16: the step solves
//! `(J'J + lambda diag(J'J)) h = -J'r` (Marquardt's scaling, so the damping is invariant
//! to the parameters' units), and lambda follows the gain ratio with Nielsen's update.
//!
//! Any problem implementing argmin's `Operator` (residuals) and `Jacobian` runs on it:
//!
//! ```
//! use argmin::core::{Executor, Jacobian, Operator, Error};
//! use frictionid::solver::lm::LevenbergMarquardt;
//! use nalgebra::{DMatrix, DVector};
//!
//! /// Fit y = a exp(-b t) to three points.
//! struct Decay;
//! impl Operator for Decay {
//!     type Param = DVector<f64>;
//!     type Output = DVector<f64>;
//!     fn apply(&self, p: &DVector<f64>) -> Result<DVector<f64>, Error> {
//!         Ok(DVector::from_iterator(3, (0..3).map(|i| p[0] * (-p[1] * i as f64).exp() - 2.0 * (-0.5 * i as f64).exp())))
//!     }
//! }
//! impl Jacobian for Decay {
//!     type Param = DVector<f64>;
//!     type Jacobian = DMatrix<f64>;
//!     fn jacobian(&self, p: &DVector<f64>) -> Result<DMatrix<f64>, Error> {
//!         Ok(DMatrix::from_fn(3, 2, |i, j| {
//!             let e = (-p[1] * i as f64).exp();
//!             if j == 0 { e } else { -p[0] * i as f64 * e }
//!         }))
//!     }
//! }
//! let res = Executor::new(Decay, LevenbergMarquardt::new())
//!     .configure(|s| s.param(DVector::from_vec(vec![1.0, 2.0])).max_iters(100))
//!     .run()
//!     .unwrap();
//! let p = res.state.best_param.unwrap();
//! assert!((p[0] - 2.0).abs() < 1e-10 && (p[1] - 0.5).abs() < 1e-10);
//! ```

use argmin::core::{
    Error, IterState, Jacobian, Operator, Problem, Solver, State, TerminationReason, TerminationStatus, KV,
};
use nalgebra::{DMatrix, DVector};

type St = IterState<DVector<f64>, (), DMatrix<f64>, (), DVector<f64>, f64>;

/// The solver's settings and its damping state.
#[derive(Clone, Debug)]
pub struct LevenbergMarquardt {
    /// Stop when the relative decrease of the cost falls below this.
    ftol: f64,
    /// Stop when the step is this small relative to the parameters.
    xtol: f64,
    /// Stop when the largest gradient component (scaled) falls below this.
    gtol: f64,
    /// Stop when a step decreases the cost, or the linear model predicts it would, by no
    /// more than this (absolute, in the cost's own units).
    atol: f64,
    lambda: f64,
    nu: f64,
    converged: Option<&'static str>,
    /// The caller's test of an accepted point: true ends the fit there.
    stop: Option<Stop>,
    /// Whether each accepted step goes to [`super::progress`] (the fits a user waits for).
    reporting: bool,
}

/// A test of the parameters after each accepted step, ending the fit when it holds (a
/// fit gone where its result is of no use).
#[derive(Clone)]
pub struct Stop(pub std::sync::Arc<StopTest>);

/// The test a [`Stop`] holds.
pub type StopTest = dyn Fn(&DVector<f64>) -> bool + Send + Sync;

impl std::fmt::Debug for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Stop(..)")
    }
}

impl Default for LevenbergMarquardt {
    fn default() -> Self {
        Self::new()
    }
}

impl LevenbergMarquardt {
    pub fn new() -> Self {
        LevenbergMarquardt {
            ftol: 1e-12,
            xtol: 1e-12,
            gtol: 1e-12,
            atol: 0.0,
            lambda: 1e-3,
            nu: 2.0,
            converged: None,
            stop: None,
            reporting: false,
        }
    }
    /// Report each accepted step to [`super::progress`].
    pub fn reporting(mut self) -> Self {
        self.reporting = true;
        self
    }
    /// Relative cost decrease below which the fit has converged, in (0, 1).
    pub fn with_ftol(mut self, ftol: f64) -> Result<Self, Error> {
        if !(ftol > 0.0 && ftol < 1.0) {
            return Err(Error::msg(format!("Levenberg-Marquardt: ftol must be in (0, 1), got {ftol}")));
        }
        self.ftol = ftol;
        Ok(self)
    }
    /// Relative step size below which the fit has converged, in (0, 1).
    pub fn with_xtol(mut self, xtol: f64) -> Result<Self, Error> {
        if !(xtol > 0.0 && xtol < 1.0) {
            return Err(Error::msg(format!("Levenberg-Marquardt: xtol must be in (0, 1), got {xtol}")));
        }
        self.xtol = xtol;
        Ok(self)
    }
    /// Cost decrease below which the fit has converged, absolute, non-negative: for a
    /// cost that is half a chi-square, a resolution in the statistic itself, where a
    /// relative one would ask more of a large cost than its noise can tell.
    pub fn with_atol(mut self, atol: f64) -> Result<Self, Error> {
        if !(atol >= 0.0 && atol.is_finite()) {
            return Err(Error::msg(format!("Levenberg-Marquardt: atol must be non-negative, got {atol}")));
        }
        self.atol = atol;
        Ok(self)
    }
    /// End the fit at the first accepted point where `stop` holds.
    pub fn with_stop(mut self, stop: Stop) -> Self {
        self.stop = Some(stop);
        self
    }
    /// Initial damping, relative to the diagonal of J'J (Marquardt's scaling), positive.
    pub fn with_lambda(mut self, lambda: f64) -> Result<Self, Error> {
        if !(lambda > 0.0 && lambda.is_finite()) {
            return Err(Error::msg(format!("Levenberg-Marquardt: lambda must be positive, got {lambda}")));
        }
        self.lambda = lambda;
        Ok(self)
    }
}

/// How far above the absolute tolerance the Newton decrement may be for a step of small
/// gain to end the fit (a step that gains little where the decrement is larger than
/// this is a step the damping cut short).
const DECREMENT_SLACK: f64 = 100.0;

/// `g' (J'J)^-1 g / 2`, with a ridge of [`DECREMENT_RIDGE`] on the diagonal: a direction
/// whose curvature is below that share of the diagonal's is one where a Jacobian of
/// finite differences (relative error about the square root of the simulator's
/// tolerance, squared in J'J) tells nothing, and its noise would otherwise count as a
/// gain still to make.
fn newton_decrement(jtj: &DMatrix<f64>, g: &DVector<f64>, diag: &DVector<f64>) -> f64 {
    let mut a = jtj.clone();
    for i in 0..a.nrows() {
        a[(i, i)] += DECREMENT_RIDGE * diag[i];
    }
    a.cholesky().map_or(f64::INFINITY, |c| 0.5 * g.dot(&c.solve(g)))
}

/// The gain ratio above which an accepted step is extended ([`LevenbergMarquardt`]).
const EXTEND: f64 = 1.25;

/// The longest an extended step may grow, in multiples of the step solved.
const MAX_EXTENSION: f64 = 8.0;

/// The ridge of [`newton_decrement`], relative to the diagonal of J'J.
const DECREMENT_RIDGE: f64 = 1e-4;

fn half_sq(r: &DVector<f64>) -> f64 {
    0.5 * r.norm_squared()
}

impl<O> Solver<O, St> for LevenbergMarquardt
where
    O: Operator<Param = DVector<f64>, Output = DVector<f64>>
        + Jacobian<Param = DVector<f64>, Jacobian = DMatrix<f64>>,
{
    fn name(&self) -> &str {
        "Levenberg-Marquardt"
    }

    fn init(&mut self, problem: &mut Problem<O>, mut state: St) -> Result<(St, Option<KV>), Error> {
        let p = state
            .take_param()
            .ok_or_else(|| Error::msg("Levenberg-Marquardt needs an initial parameter vector"))?;
        let r = problem.apply(&p)?;
        let cost = half_sq(&r);
        if !cost.is_finite() {
            return Err(Error::msg(
                "Levenberg-Marquardt: the residuals at the initial parameters are not finite",
            ));
        }
        Ok((state.param(p).residuals(r).cost(cost), None))
    }

    fn next_iter(&mut self, problem: &mut Problem<O>, state: St) -> Result<(St, Option<KV>), Error> {
        let p = state.get_param().ok_or_else(|| Error::msg("Levenberg-Marquardt: no parameters"))?.clone();
        let r = state.get_residuals().ok_or_else(|| Error::msg("Levenberg-Marquardt: no residuals"))?.clone();
        let cost = state.get_cost();
        let j = problem.jacobian(&p)?;
        let jtj = j.tr_mul(&j);
        let g = j.tr_mul(&r);
        let diag: DVector<f64> = jtj.diagonal().map(|d| d.max(1e-300));
        // Scaled gradient test: J'r small against the curvature of each parameter.
        let gscaled = g.iter().zip(diag.iter()).map(|(gi, di)| gi.abs() / di.sqrt()).fold(0.0, f64::max);
        if gscaled <= self.gtol * (2.0 * cost).sqrt().max(f64::MIN_POSITIVE) {
            self.converged = Some("gradient");
            return Ok((state, None));
        }
        // The Newton decrement: what the undamped Gauss-Newton step would gain on the
        // local quadratic model. Below the absolute tolerance nothing is left to gain.
        let decrement = newton_decrement(&jtj, &g, &diag);
        if self.atol > 0.0 && decrement <= self.atol {
            self.converged = Some("decrement");
            return Ok((state, None));
        }
        for trial in 0..40 {
            let mut a = jtj.clone();
            for i in 0..a.nrows() {
                a[(i, i)] += self.lambda * diag[i];
            }
            let Some(chol) = a.cholesky() else {
                self.lambda *= self.nu;
                self.nu *= 2.0;
                continue;
            };
            let h = chol.solve(&(-&g));
            if h.norm() <= self.xtol * (p.norm() + self.xtol) {
                self.converged = Some("step");
                return Ok((state, None));
            }
            // Predicted decrease of the linear model: h'(lambda D h - g) / 2. A step that
            // cannot gain what the fit resolves is not worth a trial (and a damping that
            // grows after refusals shrinks it, which bounds this loop).
            let predicted = 0.5 * h.dot(&(h.component_mul(&diag) * self.lambda - &g));
            if self.atol > 0.0 && predicted <= self.atol {
                // On the first trial the fit has converged; after refusals the damping
                // has shrunk the step to nothing: no step decreases the cost.
                self.converged = Some(if trial == 0 { "predicted" } else { "no decrease" });
                return Ok((state, None));
            }
            let mut p_new = &p + &h;
            let mut r_new = problem.apply(&p_new)?;
            let mut cost_new = half_sq(&r_new);
            let rho = if predicted > 0.0 { (cost - cost_new) / predicted } else { -1.0 };
            if cost_new.is_finite() && rho > 0.0 {
                // A step that gained more than its model predicted is short of where the
                // cost turns up (a valley that curves away from the linearization), and
                // is doubled while that keeps lowering the cost.
                let mut scale = 2.0;
                while rho > EXTEND && scale <= MAX_EXTENSION {
                    let p_try = &p + &h * scale;
                    let r_try = problem.apply(&p_try)?;
                    let c = half_sq(&r_try);
                    if !(c < cost_new) {
                        break;
                    }
                    (p_new, r_new, cost_new) = (p_try, r_try, c);
                    scale *= 2.0;
                }
                self.lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                self.nu = 2.0;
                // A step that gained little ends the fit only where the quadratic model
                // says little is left: a step cut short by the damping after refused
                // steps gains little far from the minimum too.
                let small = (cost - cost_new) <= self.ftol * cost || cost - cost_new <= self.atol;
                if small && (self.atol == 0.0 || decrement <= DECREMENT_SLACK * self.atol) {
                    self.converged = Some("cost");
                }
                if self.stop.as_ref().is_some_and(|s| (s.0)(&p_new)) {
                    self.converged = Some("stopped");
                }
                if self.reporting {
                    super::progress::record(super::progress::Step {
                        iteration: state.get_iter() + 1,
                        cost_per_sample: 2.0 * cost_new / r_new.len().max(1) as f64,
                    });
                }
                return Ok((state.param(p_new).residuals(r_new).cost(cost_new), None));
            }
            self.lambda *= self.nu;
            self.nu *= 2.0;
        }
        self.converged = Some("no decrease");
        Ok((state, None))
    }

    fn terminate(&mut self, _state: &St) -> TerminationStatus {
        match self.converged {
            Some("no decrease") => TerminationStatus::Terminated(TerminationReason::SolverExit(
                "no step decreases the cost (a local minimum or a noisy cost)".into(),
            )),
            Some("stopped") => TerminationStatus::Terminated(TerminationReason::SolverExit(
                "stopped by the caller's test".into(),
            )),
            Some(_) => TerminationStatus::Terminated(TerminationReason::SolverConverged),
            None => TerminationStatus::NotTerminated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use argmin::core::Executor;

    /// The Rosenbrock function as residuals (10 (y - x^2), 1 - x): minimum (1, 1); plain
    /// Gauss-Newton with unit steps wanders from (-1.2, 1).
    struct Rosenbrock;
    impl Operator for Rosenbrock {
        type Param = DVector<f64>;
        type Output = DVector<f64>;
        fn apply(&self, p: &DVector<f64>) -> Result<DVector<f64>, Error> {
            Ok(DVector::from_vec(vec![10.0 * (p[1] - p[0] * p[0]), 1.0 - p[0]]))
        }
    }
    impl Jacobian for Rosenbrock {
        type Param = DVector<f64>;
        type Jacobian = DMatrix<f64>;
        fn jacobian(&self, p: &DVector<f64>) -> Result<DMatrix<f64>, Error> {
            Ok(DMatrix::from_row_slice(2, 2, &[-20.0 * p[0], 10.0, -1.0, 0.0]))
        }
    }

    #[test]
    fn finds_the_rosenbrock_minimum() {
        let res = Executor::new(Rosenbrock, LevenbergMarquardt::new())
            .configure(|s| s.param(DVector::from_vec(vec![-1.2, 1.0])).max_iters(200))
            .run()
            .unwrap();
        let p = res.state.best_param.unwrap();
        assert!((p[0] - 1.0).abs() < 1e-9 && (p[1] - 1.0).abs() < 1e-9, "{p}");
    }

    /// An absolute tolerance stops the fit once a step gains less than it: sooner than
    /// the strict default, and still at the minimum to within what it resolves.
    #[test]
    fn an_absolute_tolerance_stops_at_its_resolution() {
        let run = |lm: LevenbergMarquardt| {
            Executor::new(Rosenbrock, lm)
                .configure(|s| s.param(DVector::from_vec(vec![-1.2, 1.0])).max_iters(200))
                .run()
                .unwrap()
        };
        let strict = run(LevenbergMarquardt::new());
        let loose = run(LevenbergMarquardt::new().with_atol(1e-6).unwrap());
        assert!(
            loose.state.get_iter() < strict.state.get_iter(),
            "{} {}",
            loose.state.get_iter(),
            strict.state.get_iter()
        );
        // Near the minimum the cost falls quadratically: what is left is below the last gain.
        assert!(loose.state.get_best_cost() < 1e-6, "{}", loose.state.get_best_cost());
        assert!(LevenbergMarquardt::new().with_atol(-1.0).is_err());
    }

    /// A reporting fit leaves its accepted steps for the progress line. (The sink is the
    /// process's, and other tests' fits write to it too: only that a step is there is
    /// asserted.)
    #[test]
    fn a_reporting_fit_leaves_its_steps() {
        Executor::new(Rosenbrock, LevenbergMarquardt::new().reporting())
            .configure(|s| s.param(DVector::from_vec(vec![-1.2, 1.0])).max_iters(200))
            .run()
            .unwrap();
        let last = super::super::progress::last().expect("a step recorded");
        assert!(last.iteration >= 1 && last.cost_per_sample.is_finite(), "{last:?}");
    }

    /// A stop test ends the fit at the first accepted point where it holds.
    #[test]
    fn a_stop_test_ends_the_fit_where_it_holds() {
        let stop = Stop(std::sync::Arc::new(|p: &DVector<f64>| p[0] > 0.0));
        let res = Executor::new(Rosenbrock, LevenbergMarquardt::new().with_stop(stop))
            .configure(|s| s.param(DVector::from_vec(vec![-1.2, 1.0])).max_iters(200))
            .run()
            .unwrap();
        let p = res.state.best_param.clone().unwrap();
        let free = Executor::new(Rosenbrock, LevenbergMarquardt::new())
            .configure(|s| s.param(DVector::from_vec(vec![-1.2, 1.0])).max_iters(200))
            .run()
            .unwrap();
        assert!(p[0] > 0.0 && (p[0] - 1.0).abs() > 1e-3, "{p}");
        assert!(res.state.get_iter() < free.state.get_iter());
        assert!(matches!(
            res.state.termination_status,
            TerminationStatus::Terminated(TerminationReason::SolverExit(_))
        ));
    }

    #[test]
    fn settings_are_checked() {
        assert!(LevenbergMarquardt::new().with_ftol(0.0).is_err());
        assert!(LevenbergMarquardt::new().with_lambda(-1.0).is_err());
    }
}
