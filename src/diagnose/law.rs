//! The equation-error fit of a model family: its friction law, evaluated on the
//! measured states as [`residuals`] does (so with any effect in it, fade and dwell
//! from the measured history, frictional memory integrated along the measured slip),
//! fitted to the reconstructed friction in slip and at breakaway. No simulation
//! enters, so it is cheap.
//!
//! Why the diagnosis needs it: fitted without the effect, the base branches absorb it
//! (a velocity constant or an amplitude driven to its bound), and from there the joint
//! output-error fit of base and effect does not find its way back. Fitted with the
//! effect, the law gives both the base and the effect a start from the data.

use super::residuals::friction_residuals;
use crate::identify::reconstruct::Signals;
use crate::identify::shooting::forward;
use crate::identify::space::Space;
use crate::solver::lm::LevenbergMarquardt;
use argmin::core::{Error as ArgminError, Executor, Jacobian, Operator, State};
use nalgebra::{DMatrix, DVector};

/// The friction residuals of the model at transformed free parameters `z`.
struct LawProblem<'a> {
    space: &'a Space<'a>,
    signals: &'a [Signals],
}

impl LawProblem<'_> {
    fn eval(&self, z: &DVector<f64>) -> Vec<f64> {
        let r = friction_residuals(&(self.space.build)(&self.space.params(z)), self.signals);
        r.slip.iter().map(|s| s.resid).chain(r.breakaways.iter().map(|b| b.resid)).collect()
    }
}

impl Operator for LawProblem<'_> {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, z: &DVector<f64>) -> Result<DVector<f64>, ArgminError> {
        Ok(DVector::from_vec(self.eval(z)))
    }
}

impl Jacobian for LawProblem<'_> {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, z: &DVector<f64>) -> Result<DMatrix<f64>, ArgminError> {
        let k = z.len();
        // The law is evaluated to rounding (no integrator): forward differences with a
        // step near the square root of the machine epsilon.
        Ok(forward(
            k,
            |c, h| {
                let mut zz = z.clone();
                zz[c] += h;
                self.eval(&zz)
            },
            &vec![1e-7; k],
            &self.eval(z),
        ))
    }
}

/// An equation-error fit: the full parameter vector, its cost (half the sum of squared
/// friction residuals [N^2]) and the number of residuals.
pub struct Law {
    pub theta: Vec<f64>,
    pub cost: f64,
    pub residuals: usize,
}

/// The free parameters of `space` fitted by equation error (the start itself and an
/// infinite cost if the fit fails).
pub fn fit_law(space: &Space, signals: &[Signals], max_iters: u64) -> Law {
    let z0 = space.z0();
    let problem = LawProblem { space, signals };
    // A start for the output-error fit needs no more than six digits of the law's cost.
    let solver = LevenbergMarquardt::new().with_ftol(1e-6).expect("valid");
    let run = Executor::new(problem, solver).configure(|s| s.param(z0.clone()).max_iters(max_iters)).run();
    // (The residuals' count from the fit's own, which every evaluation has alike.)
    let fitted = run.ok().and_then(|res| {
        let residuals = res.state.get_residuals()?.len();
        let z = res.state.get_best_param()?;
        Some(Law { theta: space.params(z), cost: res.state.get_best_cost(), residuals })
    });
    fitted.unwrap_or_else(|| Law { theta: space.theta.clone(), cost: f64::INFINITY, residuals: 0 })
}
