//! The output-error fit: the shared friction parameters fitted by Levenberg-Marquardt
//! over all shooting segments, each segment's nuisance state solved for every trial.
//!
//! The Jacobian is block-sparse (each segment's residuals depend on the shared
//! parameters and on its own three), which variable projection exploits: for given
//! shared parameters every segment's nuisance is solved on its own (in parallel), and
//! the outer Levenberg-Marquardt step uses Kaufman's reduced Jacobian
//! `(I - J_n J_n^+) J_theta` per segment (L. Kaufman, BIT 15 (1975) 49-57; G. Golub and
//! V. Pereyra, Inverse Problems 19 (2003) R1-R26). Sensitivities are forward differences
//! of the simulator; since it locates every switching exactly, the switching times move
//! with the parameters and the differences carry that.

use super::fit::{covariance, Spread};
use super::shooting::*;
use super::space::{placed, Space, Transform};
use crate::error::Result;
use crate::model::BeltModel;
use crate::sim::Settings;
use crate::solver::lm::{LevenbergMarquardt, Stop};
use argmin::core::{Error as ArgminError, Executor, Jacobian, Operator, State};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

/// The outer problem over the free parameters of a [`Space`].
pub(crate) struct Outer<'a> {
    pub(crate) space: Space<'a>,
    pub(crate) segs: &'a [Segment],
    pub(crate) settings: Settings,
    /// The latest nuisance optimum of each segment, to start the next solve from.
    pub(crate) nuis: Mutex<Vec<[f64; 3]>>,
    /// The last point evaluated: the Jacobian that Levenberg-Marquardt asks for next is
    /// at the point it last accepted, which is the last it evaluated (no second solve,
    /// and residuals and Jacobian agree), and the fit's final evaluation is often there.
    pub(crate) last: Mutex<Vec<Evaluated>>,
    /// The last Jacobian and its point: a fit that ends on a step too small to take
    /// ends where it last asked for one, and the uncertainty needs it there again.
    pub(crate) last_jacobian: Mutex<Option<JacobianAt>>,
    /// The Jacobian of the first segments at the start, from the seed: the first
    /// Jacobian there computes only the other segments' rows.
    pub(crate) prefix: Option<JacobianAt>,
    /// How many rows the seed's Jacobian gave.
    pub(crate) reused: std::sync::atomic::AtomicUsize,
}

/// A Jacobian and the point it is at.
pub(crate) type JacobianAt = (DVector<f64>, Arc<DMatrix<f64>>);

/// Each segment's initial (x, y, w).
pub(crate) type Nuisances = Vec<[f64; 3]>;

/// The outer problem at one point: each segment's nuisance optimum and residuals there.
#[derive(Clone)]
pub(crate) struct Evaluated {
    pub(crate) z: DVector<f64>,
    pub(crate) nuis: Nuisances,
    pub(crate) residuals: Vec<Vec<f64>>,
}

/// A model on segments at parameters `theta`: each segment's nuisance optimum and
/// residuals there. A fit started from it does not solve it again.
#[derive(Clone, Debug)]
pub(crate) struct Evaluation {
    pub theta: Vec<f64>,
    pub(crate) nuis: Nuisances,
    pub(crate) residuals: Vec<Vec<f64>>,
    pub(crate) samples: usize,
    /// The Jacobian of the first segments' residuals here, when the fit that ended here
    /// had one here: a fit of the same coordinates started from here on more segments (a
    /// refit on all data) computes only the other rows.
    pub(crate) jacobian: Option<SeedJacobian>,
}

/// A Jacobian and the coordinates it is in: the free parameters and their transforms.
#[derive(Clone, Debug)]
pub(crate) struct SeedJacobian {
    pub(crate) j: Arc<DMatrix<f64>>,
    pub(crate) free: Vec<usize>,
    pub(crate) transform: Vec<Transform>,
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
    /// The sum of the squared residuals on each segment.
    pub(crate) fn segment_ssr(&self) -> Vec<f64> {
        self.residuals.iter().map(|r| r.iter().map(|v| v * v).sum()).collect()
    }
    /// Cost per scored sample.
    pub(crate) fn cost_per_sample(&self) -> f64 {
        self.segment_ssr().iter().sum::<f64>() / (2.0 * self.samples.max(1) as f64)
    }
}

/// Every segment's nuisance solved for `model` from `starts`, and its residuals there.
pub(crate) fn solve_all(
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
pub(crate) fn evaluate_model(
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
    /// The entries of `theta` the fit moved.
    pub free: Vec<usize>,
    /// The covariance of `theta` (NaN in the rows and columns of entries that were not
    /// free): the curve's band and the correlations come from it.
    pub cov: Option<DMatrix<f64>>,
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
/// [`super::refine::fit_from`]).
pub(crate) const SUBSET: usize = 64;

/// Iterations the refinement may take.
pub(crate) const REFINE_ITERS: u64 = 60;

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
    let mut solver = LevenbergMarquardt::new()
        .reporting()
        .with_ftol(until.ftol)
        .and_then(|s| s.with_atol(OUTER_ATOL))
        .expect("valid");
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
        .map_err(|e| crate::Error::Fit(format!("the output-error fit failed: {e}")))?;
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
        at_end = Some(Arc::new(
            outer.jacobian(&z).map_err(|e| crate::Error::Fit(format!("the output-error fit failed: {e}")))?,
        ));
    }
    let jacobian = at_end.clone().or_else(|| outer.cached_jacobian(None));
    let theta = outer.space.params(&z);
    let n_par = outer.space.free.len() + 3 * segs.len();
    let ssr = r.norm_squared();
    let chi2 = ssr / (r.len() as f64 - n_par as f64).max(1.0);
    let mut stderr = vec![f64::NAN; theta.len()];
    let mut cov_theta = None;
    let clusters = cycle_clusters(&at.residuals);
    let spread = Spread {
        residuals: r.as_slice(),
        clusters: &clusters,
        resolution: RESOLVED * settings.rtol,
        strict: true,
    };
    if let Some(cov) = jacobian.as_ref().and_then(|j| covariance(j, chi2, &spread)) {
        let free = &outer.space.free;
        for (k, &i) in free.iter().enumerate() {
            let se_z = cov[(k, k)].sqrt();
            // Below the simulator's resolution a standard error is not a determination.
            if se_z >= spread.resolution {
                stderr[i] = outer.space.transform[i].slope(theta[i]) * se_z;
            }
        }
        let slope = |i: usize| outer.space.transform[i].slope(theta[i]);
        let mut c = DMatrix::from_element(theta.len(), theta.len(), f64::NAN);
        for (a, &i) in free.iter().enumerate() {
            for (b, &j) in free.iter().enumerate() {
                c[(i, j)] = slope(i) * slope(j) * cov[(a, b)];
            }
        }
        cov_theta = Some(c);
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
        cov: cov_theta,
        free: outer.space.free.clone(),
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
pub(crate) const RESOLVED: f64 = 10.0;

/// The cycle of each residual, for the cluster-robust covariance: a cycle's residuals
/// share its misfit.
pub(crate) fn cycle_clusters(residuals: &[Vec<f64>]) -> Vec<usize> {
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
    pub(crate) nuis: Nuisances,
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
#[cfg(test)]
pub(crate) fn segments_cost(model: &BeltModel, segs: &[Segment], settings: &Settings) -> f64 {
    evaluate_model(model, Vec::new(), segs, settings, None).cost_per_sample()
}
