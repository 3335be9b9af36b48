//! The equation-error fit: the branches T+ and T- and mu0 from the reconstructed
//! friction force, jointly over all recordings of one rig.
//!
//! In slip, `F = -s max(0, T_s(u) + mu0 dN)` with `s = sgn(v_rel)`, `u = |v_rel|`
//! (docs/MODEL.md, the belt rig); a breakaway is the same law at `u = 0`. Every parameter is positive and
//! is fitted as its logarithm, so it stays positive by construction. The start comes from
//! variable projection: for fixed t1, t2 and vmax_p the law is linear in the rest, so a
//! grid over those three and a linear least-squares solve at each point gives a start
//! from which Levenberg-Marquardt converges without a guess from the user.

use crate::model::{TMinus, TPlus};
use crate::solver::lm::LevenbergMarquardt;
use argmin::core::{Error as ArgminError, Executor, Jacobian, Operator, State};
use nalgebra::{DMatrix, DVector};

/// The names of the base model's friction parameters, in the order of [`Params`].
pub const NAMES: [&str; N_BASE] = ["Ts_p", "Tmin_p", "vmax_p", "Tinf_n", "A1", "A2", "t1", "t2", "mu0"];
/// How many base parameters there are; an effect's parameters follow them in a vector.
pub const N_BASE: usize = 9;
pub const TS_P: usize = 0;
pub const TMIN_P: usize = 1;
pub const VMAX_P: usize = 2;
pub const TINF_N: usize = 3;
pub const A1: usize = 4;
pub const A2: usize = 5;
pub const T1: usize = 6;
pub const T2: usize = 7;
pub const MU0: usize = 8;
/// The parameters of T+ and of T-.
pub const POS: [usize; 3] = [TS_P, TMIN_P, VMAX_P];
pub const NEG: [usize; 5] = [TINF_N, A1, A2, T1, T2];
/// The velocity constants [m/s]; the others are forces, and mu0.
pub const SPEEDS: [usize; 3] = [VMAX_P, T1, T2];

pub type Params = [f64; N_BASE];

/// What a warning of a fit is about, so that a later fit can retract it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum About {
    /// A parameter the data do not identify (a branch by its first parameter: `TS_P`
    /// for T+, `TINF_N` for T-): retracted by a fit that identifies it.
    Unidentified(usize),
    /// This fit's own uncertainties: a fit that computes its own replaces them.
    Uncertainty,
    /// A fit that stopped at its iteration cap.
    Capped,
    Other,
}

/// A fit's warning: what the data cannot tell, in words, and what it is about.
#[derive(Clone, Debug, PartialEq)]
pub struct Warning {
    pub about: About,
    pub text: String,
}

impl Warning {
    pub fn new(about: About, text: impl Into<String>) -> Warning {
        Warning { about, text: text.into() }
    }
}

/// The base parameters at the head of `theta` (a vector whose effect parameters, if
/// any, follow them).
pub fn base_of(theta: &[f64]) -> Params {
    theta[..N_BASE].try_into().expect("a vector that starts with the base parameters")
}

/// The effect's parameters after the base ones in `theta`.
pub fn effect_of(theta: &[f64]) -> &[f64] {
    &theta[N_BASE..]
}

/// One observation of the friction law.
#[derive(Clone, Copy, Debug)]
pub struct Obs {
    /// Slip speed |v_rel| (0 for a breakaway).
    pub u: f64,
    /// Slip direction: +1 (v_rel > 0, T+) or -1 (T-).
    pub sign: f64,
    pub dn: f64,
    /// Reconstructed friction force.
    pub f: f64,
    /// 1 / standard deviation of `f`.
    pub weight: f64,
    /// Which slip phase (or breakaway) it belongs to, counted over all recordings.
    pub phase: usize,
}

/// Friction magnitude `T_s(u) + mu0 dN` (unclamped) and its derivatives in the
/// parameters.
fn law(p: &Params, o: &Obs) -> (f64, [f64; 9]) {
    let mut d = [0.0; 9];
    let t = if o.sign > 0.0 {
        let (t, g) = TPlus { ts_p: p[TS_P], tmin_p: p[TMIN_P], vmax_p: p[VMAX_P] }.gradient(o.u);
        d[TS_P..=VMAX_P].copy_from_slice(&g);
        t
    } else {
        let (t, g) = TMinus { tinf_n: p[TINF_N], a1: p[A1], a2: p[A2], t1: p[T1], t2: p[T2] }.gradient(o.u);
        d[TINF_N..=T2].copy_from_slice(&g);
        t
    };
    d[MU0] = o.dn;
    (t + p[MU0] * o.dn, d)
}

/// The model's friction force for an observation, `-s max(0, T + mu0 dN)`.
pub fn predict(p: &Params, o: &Obs) -> f64 {
    -o.sign * law(p, o).0.max(0.0)
}

/// The least-squares problem in the logarithms of the free parameters.
struct Problem<'a> {
    obs: &'a [Obs],
    free: Vec<usize>,
    fixed: Params,
}

impl Problem<'_> {
    fn params(&self, z: &DVector<f64>) -> Params {
        let mut p = self.fixed;
        for (k, &i) in self.free.iter().enumerate() {
            p[i] = z[k].exp();
        }
        p
    }
}

impl Operator for Problem<'_> {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, z: &DVector<f64>) -> Result<DVector<f64>, ArgminError> {
        let p = self.params(z);
        Ok(DVector::from_iterator(self.obs.len(), self.obs.iter().map(|o| o.weight * (o.f - predict(&p, o)))))
    }
}

impl Jacobian for Problem<'_> {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, z: &DVector<f64>) -> Result<DMatrix<f64>, ArgminError> {
        let p = self.params(z);
        let mut j = DMatrix::zeros(self.obs.len(), self.free.len());
        for (r, o) in self.obs.iter().enumerate() {
            let (t, d) = law(&p, o);
            if t <= 0.0 {
                continue; // lifted off: the clamped law does not move
            }
            for (k, &i) in self.free.iter().enumerate() {
                // r = w (f + s T): dr/dz_i = w s dT/dp_i p_i.
                j[(r, k)] = o.weight * o.sign * d[i] * p[i];
            }
        }
        Ok(j)
    }
}

/// The fitted parameters, their standard errors, and what could not be told.
#[derive(Clone, Debug)]
pub struct Fit {
    pub params: Params,
    /// Standard errors (NaN for a parameter that was not identified).
    pub stderr: Params,
    pub identified: [bool; 9],
    /// The covariance of `params` as the Jacobian gives it, also where a parameter has no
    /// standard error of its own (NaN where it was not free): the curve's band over the
    /// speeds reached is determined where single constants are not. `None` where none
    /// was computed or the fit did not converge.
    pub cov: Option<DMatrix<f64>>,
    pub warnings: Vec<Warning>,
    /// The reduced chi-square.
    pub chi2: f64,
    pub iterations: u64,
    pub n_obs: usize,
}

/// Fit the branches to `obs`. `prior` holds the values used for a branch the data
/// never exercise (they are then reported as not identified).
/// Slip samples with v_rel > 0 and < 0, and whether each branch is exercised: it needs
/// several times more slip samples than it has parameters, from more than a handful of
/// slip phases (a few reversals do not make a branch).
fn exercised(obs: &[Obs]) -> (usize, usize, bool, bool) {
    let n_pos = obs.iter().filter(|o| o.sign > 0.0 && o.u > 0.0).count();
    let n_neg = obs.iter().filter(|o| o.sign < 0.0 && o.u > 0.0).count();
    let phases = |s: f64| {
        let mut p: Vec<usize> = obs.iter().filter(|o| o.sign == s && o.u > 0.0).map(|o| o.phase).collect();
        p.sort_unstable();
        p.dedup();
        p.len()
    };
    (n_pos, n_neg, n_pos >= 10 * POS.len() && phases(1.0) >= 5, n_neg >= 10 * NEG.len() && phases(-1.0) >= 5)
}

/// The variable-projection start of [`fit`] on its own: where the fit begins from the
/// data alone, before Levenberg-Marquardt moves it (and, on data with an effect the law
/// lacks, before it drives a constant to a bound to absorb that effect).
pub fn start(obs: &[Obs], prior: &Params) -> Params {
    let (_, _, pos, neg) = exercised(obs);
    initial(obs, prior, pos, neg)
}

pub fn fit(obs: &[Obs], prior: &Params) -> Result<Fit, String> {
    let (n_pos, n_neg, pos, neg) = exercised(obs);
    let mut warnings = Vec::new();
    if !pos && !neg {
        return Err(format!(
            "too few slip samples to fit a branch ({n_pos} with v_rel > 0, {n_neg} with v_rel < 0): \
             the recordings show no clear stick-slip"
        ));
    }
    if !pos {
        warnings.push(Warning::new(About::Unidentified(TS_P), format!(
            "T+ is not identified: {n_pos} samples slip with v_rel > 0 (a recording with the belt at v_b < 0 exercises it); \
             its values are the start values"
        )));
    }
    if !neg {
        warnings.push(Warning::new(About::Unidentified(TINF_N), format!(
            "T- is not identified: {n_neg} samples slip with v_rel < 0 (a recording with the belt at v_b > 0 exercises it); \
             its values are the start values"
        )));
    }
    let mut start = initial(obs, prior, pos, neg);
    let mut free: Vec<usize> = Vec::new();
    if pos {
        free.extend(POS);
    }
    if neg {
        free.extend(NEG);
    }
    free.push(MU0);
    // Beyond the fastest slip seen, vmax_p and Tmin_p cannot both be told: then only
    // the slope is seen, and vmax_p is held at the fastest slip.
    let umax_pos = obs.iter().filter(|o| o.sign > 0.0).map(|o| o.u).fold(0.0, f64::max);
    if pos && start[VMAX_P] >= umax_pos {
        start[VMAX_P] = umax_pos;
        free.retain(|&i| i != VMAX_P);
        warnings.push(Warning::new(About::Unidentified(VMAX_P), format!(
            "vmax_p is not identified: the slip never reached the end of the linear branch (fastest {umax_pos:.4} m/s); \
             it is held there and Tmin_p extrapolates the line"
        )));
    }
    let problem = Problem { obs, free: free.clone(), fixed: start };
    let z0 = DVector::from_iterator(free.len(), free.iter().map(|&i| start[i].max(1e-12).ln()));
    let res = Executor::new(problem, LevenbergMarquardt::new().reporting())
        .configure(|s| s.param(z0).max_iters(500))
        .run()
        .map_err(|e| format!("the fit failed: {e}"))?;
    let iterations = res.state.get_iter();
    let z = res.state.get_best_param().cloned().ok_or("the fit returned no parameters")?;
    let problem = Problem { obs, free: free.clone(), fixed: start };
    let params = problem.params(&z);
    let r = problem.apply(&z).map_err(|e| e.to_string())?;
    let j = problem.jacobian(&z).map_err(|e| e.to_string())?;
    let dof = (obs.len() as f64 - free.len() as f64).max(1.0);
    let chi2 = r.norm_squared() / dof;
    // The filters correlate the force over a slip phase: phases are the clusters.
    let clusters: Vec<usize> = obs.iter().map(|o| o.phase).collect();
    let spread = Spread { residuals: r.as_slice(), clusters: &clusters, resolution: 0.0, strict: false };
    let (stderr, identified, cov) = uncertainty(&j, chi2, &spread, &free, &params, &mut warnings);
    Ok(Fit { params, stderr, identified, cov, warnings, chi2, iterations, n_obs: obs.len() })
}

/// What the residuals of a fit say about its spread beyond the Jacobian: the residuals
/// themselves, the cluster of each (a slip phase, a cycle), and the smallest relative
/// standard error the model's evaluation resolves (a few times the simulator's tolerance;
/// 0 for a closed form).
/// `strict` for the numbers a user reads: a constant the data do not tell apart from
/// another (t1 and t2 acting as one) then loses its standard error instead of keeping
/// it with a warning (a start for a later fit keeps it, so that fit still frees it).
pub struct Spread<'a> {
    pub residuals: &'a [f64],
    pub clusters: &'a [usize],
    pub resolution: f64,
    pub strict: bool,
}

/// The covariance of a least-squares fit in its fitted coordinates, from the Jacobian `j`
/// of its scaled residuals: the classical `chi2 (J'J)^-1`, widened parameter by parameter
/// to the cluster-robust sandwich `(J'J)^-1 (G/(G-1) sum_c g_c g_c') (J'J)^-1`, `g_c`
/// the score `J_c' r_c` of cluster c, where that is wider (D C D with D the widening, so
/// the correlations stay the classical ones). The classical form takes the residuals as
/// independent; within a cycle they are not where the model misses something (or the
/// filters smear the force), and the sandwich counts each cluster as one observation
/// of the score (Liang and Zeger, Biometrika 73 (1986) 13-22; Cameron and Miller,
/// J. Human Resources 50 (2015) 317-372). `None` when J'J is singular.
pub fn covariance(j: &DMatrix<f64>, chi2: f64, spread: &Spread) -> Option<DMatrix<f64>> {
    let (inv, widen) = widening(j, chi2, spread)?;
    let mut cov = &inv * chi2;
    let k = j.ncols();
    for a in 0..k {
        for b in 0..k {
            cov[(a, b)] *= widen[a] * widen[b];
        }
    }
    Some(cov)
}

/// `(J'J)^-1` and the factor that widens each parameter's classical standard error
/// (`chi2 (J'J)^-1`) to the cluster-robust one of [`covariance`] (1 where that is
/// narrower, or with fewer than two clusters).
pub(crate) fn widening(j: &DMatrix<f64>, chi2: f64, spread: &Spread) -> Option<(DMatrix<f64>, Vec<f64>)> {
    let inv = j.tr_mul(j).try_inverse()?;
    let k = j.ncols();
    let mut scores: std::collections::BTreeMap<usize, DVector<f64>> = std::collections::BTreeMap::new();
    if spread.residuals.len() == j.nrows() && spread.clusters.len() == j.nrows() {
        for (row, (&r, &c)) in spread.residuals.iter().zip(spread.clusters).enumerate() {
            let g = scores.entry(c).or_insert_with(|| DVector::zeros(k));
            for col in 0..k {
                g[col] += j[(row, col)] * r;
            }
        }
    }
    let groups = scores.len();
    if groups < 2 {
        return Some((inv, vec![1.0; k]));
    }
    let mut b = DMatrix::zeros(k, k);
    for g in scores.values() {
        b += g * g.transpose();
    }
    let robust = &inv * (b * (groups as f64 / (groups as f64 - 1.0))) * &inv;
    let widen = (0..k)
        .map(|i| (robust[(i, i)] / (chi2 * inv[(i, i)])).max(1.0).sqrt())
        .map(|w| if w.is_finite() { w } else { 1.0 })
        .collect();
    Some((inv, widen))
}

/// Standard errors from the Jacobian `j` of the scaled residuals in the logarithms of
/// the `free` parameters ([`covariance`]), and warnings for what the data cannot tell:
/// a large relative error, a relative error below what the simulation resolves (a
/// derivative across a kink or a switching, not a determination), or t1 and t2 that the
/// data do not separate.
/// The columns of a Jacobian that move the fit: those not zero against the largest
/// (a parameter driven to its bound, or one no residual depends on, leaves zeros).
pub(crate) fn live_columns(j: &DMatrix<f64>) -> Vec<usize> {
    let norms: Vec<f64> = (0..j.ncols()).map(|k| j.column(k).norm()).collect();
    let top = norms.iter().cloned().fold(0.0, f64::max);
    (0..j.ncols()).filter(|&k| norms[k] > 1e-12 * top).collect()
}

pub fn uncertainty(
    j: &DMatrix<f64>,
    chi2: f64,
    spread: &Spread,
    free: &[usize],
    params: &Params,
    warnings: &mut Vec<Warning>,
) -> (Params, [bool; 9], Option<DMatrix<f64>>) {
    let mut stderr = [f64::NAN; 9];
    let mut identified = [false; 9];
    // A parameter the fit drove to its bound (a logarithm run off towards minus
    // infinity) leaves a column of zeros: it is not identified, and the others are
    // judged without it rather than all declared singular with it.
    let live = live_columns(j);
    for k in (0..j.ncols()).filter(|k| !live.contains(k)) {
        warnings.push(Warning::new(
            About::Unidentified(free[k]),
            format!("{} is not identified: the fit drove it to its bound", NAMES[free[k]]),
        ));
    }
    let free: Vec<usize> = live.iter().map(|&k| free[k]).collect();
    let j = j.select_columns(&live);
    let Some(cov) = covariance(&j, chi2, spread) else {
        warnings.push(Warning::new(
            About::Other,
            "the Jacobian is singular: no standard errors (parameters not identifiable)",
        ));
        return (stderr, identified, None);
    };
    let mut real = DMatrix::from_element(9, 9, f64::NAN);
    for (a, &i) in free.iter().enumerate() {
        for (b, &k) in free.iter().enumerate() {
            real[(i, k)] = params[i] * params[k] * cov[(a, b)];
        }
    }
    for (k, &i) in free.iter().enumerate() {
        let se_z = cov[(k, k)].sqrt();
        identified[i] = se_z.is_finite();
        if se_z < spread.resolution {
            warnings.push(Warning::new(About::Other, format!(
                "{} has no standard error: the one computed ({:.1e} of its value) is below what the simulation resolves ({:.1e})",
                NAMES[i], se_z, spread.resolution
            )));
            continue;
        }
        stderr[i] = params[i] * se_z;
    }
    let names: Vec<String> = NAMES.iter().map(|n| n.to_string()).collect();
    let nulled = judge(&real, &params[..], &names, &mut stderr, spread.strict, warnings);
    for i in nulled {
        identified[i] = false;
    }
    (stderr, identified, Some(real))
}

/// What a user must be told of a fit's covariance `cov` of `params` (named `names`, the
/// base's nine first): each relative standard error above a half; a branch with two
/// constants correlated beyond [`TIED`]; and t1 and t2 that the data do not separate
/// (their logarithms' difference within two of its standard errors, or correlated
/// beyond [`TIED`]). With `strict` the branch's constants (for t1 and t2, the double
/// exponential's four) then lose their standard errors in `stderr`; returned: the
/// entries the data do not identify (t1 and t2 acting as one).
pub fn judge(
    cov: &DMatrix<f64>,
    params: &[f64],
    names: &[String],
    stderr: &mut [f64],
    strict: bool,
    warnings: &mut Vec<Warning>,
) -> Vec<usize> {
    for (i, name) in names.iter().enumerate() {
        let rel = stderr[i] / params[i].abs();
        if rel > 0.5 {
            warnings.push(Warning::new(
                About::Uncertainty,
                format!("{name} is poorly identified: standard error {:.0} % of its value", 100.0 * rel),
            ));
        }
    }
    // (Returned: the entries the data do not identify, t1 and t2 acting as one; a tied
    // branch loses its standard errors but stays free in later fits.)
    let mut tied_block = Vec::new();
    // A branch whose constants the data tie together as tightly as two exponentials
    // that act as one (below) is determined as a curve, not constant by constant.
    for (branch, block) in [("T+", &POS[..]), ("T-", &NEG[..])] {
        let r = |i: usize, k: usize| cov[(i, k)] / (cov[(i, i)] * cov[(k, k)]).sqrt();
        let tied = block
            .iter()
            .flat_map(|&i| block.iter().filter(move |&&k| k > i).map(move |&k| (i, k)))
            .filter(|&(i, k)| stderr[i].is_finite() && stderr[k].is_finite())
            .map(|(i, k)| (i, k, r(i, k)))
            .filter(|c| c.2.abs() > TIED)
            .max_by(|a, b| a.2.abs().total_cmp(&b.2.abs()));
        if let (Some((i, k, c)), true) = (tied, strict) {
            warnings.push(Warning::new(About::Uncertainty, format!(
                "{branch}'s constants are not determined one by one: {} and {} correlate at {c:.4} (beyond {TIED}); \
                 {} have no standard error, the curve over the speeds reached (its band in friction.png) is what the data determine",
                names[i], names[k], block.iter().map(|&b| names[b].as_str()).collect::<Vec<_>>().join(", ")
            )));
            for &b in block {
                stderr[b] = f64::NAN;
                tied_block.push(b);
            }
        }
    }
    // Variances and covariance of ln t1 and ln t2.
    let v = |i: usize, k: usize| cov[(i, k)] / (params[i] * params[k]);
    let (c11, c22, c12) = (v(T1, T1), v(T2, T2), v(T1, T2));
    if !(c11.is_finite() && c22.is_finite() && c12.is_finite()) || tied_block.contains(&T1) {
        return Vec::new();
    }
    let corr = c12 / (c11 * c22).sqrt();
    let sep = (params[T1].ln() - params[T2].ln()).abs();
    let se = (c11 + c22 - 2.0 * c12).max(0.0).sqrt();
    if !(sep < 2.0 * se || corr.abs() > TIED) {
        return Vec::new();
    }
    warnings.push(Warning::new(About::Uncertainty, format!(
        "t1 and t2 are not separated by the data (ln t2/t1 = {sep:.3} against a standard error of {se:.3}, \
         correlation {corr:.3}): the two exponentials act as one{}",
        if strict { "; A1, A2, t1 and t2 have no standard error, the curve over the speeds reached is what the data determine" } else { "" }
    )));
    if !strict {
        return Vec::new();
    }
    for i in [A1, A2, T1, T2] {
        stderr[i] = f64::NAN;
    }
    vec![A1, A2, T1, T2]
}

/// The correlation beyond which two constants are taken as tied: the data determine a
/// combination of them, not each (t1 and t2 acting as one; T-'s level and a slow
/// exponential whose speed lies beyond the speeds reached).
pub const TIED: f64 = 0.995;

/// A start from variable projection over (t1, t2, vmax_p), on at most a few thousand
/// observations: the grid point whose linear solve fits best.
fn initial(obs: &[Obs], prior: &Params, pos: bool, neg: bool) -> Params {
    grid(obs, prior, pos, neg).into_iter().min_by(|a, b| a.0.total_cmp(&b.0)).map_or(*prior, |c| c.1)
}

/// Up to `n` starts from the variable-projection grid, the best first, each with velocity
/// constants of the exercised branches at least a factor two from every start before it.
/// The equation-error cost ranks the grid, but the reconstructed force it is computed on
/// is biased where the filters smear fast transitions or the block lifts off, so its best
/// point can lie in another valley of the output error than the truth: a refinement
/// ranks these starts by its own cost instead of trusting one.
pub fn starts(obs: &[Obs], prior: &Params, n: usize) -> Vec<Params> {
    let (_, _, pos, neg) = exercised(obs);
    let mut all = grid(obs, prior, pos, neg);
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    let constants: Vec<usize> =
        [(pos, VMAX_P), (neg, T1), (neg, T2)].iter().filter(|c| c.0).map(|c| c.1).collect();
    let mut out: Vec<Params> = Vec::new();
    for (_, p) in all {
        let apart = |q: &Params| constants.iter().any(|&i| (p[i] / q[i]).ln().abs() > std::f64::consts::LN_2);
        if out.len() < n && out.iter().all(apart) {
            out.push(p);
        }
    }
    out
}

/// The least-squares solution of `m c = rhs` under the clamp of the law (a row whose
/// predicted magnitude `m c` is not positive has lifted off: it predicts no friction,
/// whatever `c`), and its squared residual with the clamp. The rows it is solved on are
/// found by iteration from those whose force stands clear of zero (|rhs| > 3, the rows
/// being weighted by the force noise): a plain solve on every row pulls `T + mu0 dN` to
/// zero over a lift-off, biasing mu0 and the levels far from the truth where the block
/// spends much of its slip off the belt.
fn clamped_solve(m: &DMatrix<f64>, rhs: &DVector<f64>) -> Option<(DVector<f64>, f64)> {
    let mut active: Vec<usize> = (0..rhs.len()).filter(|&r| rhs[r].abs() > 3.0).collect();
    if active.len() < m.ncols() {
        active = (0..rhs.len()).collect();
    }
    let mut best: Option<(DVector<f64>, f64)> = None;
    for _ in 0..8 {
        let sol = m.select_rows(&active).svd(true, true).solve(&rhs.select_rows(&active), 1e-12).ok()?;
        let g = m * &sol;
        let res: f64 = (0..rhs.len()).map(|r| (g[r].max(0.0) - rhs[r]).powi(2)).sum();
        if best.as_ref().is_none_or(|b| res < b.1) {
            best = Some((sol, res));
        }
        let next: Vec<usize> = (0..rhs.len()).filter(|&r| g[r] > 0.0).collect();
        if next == active || next.len() < m.ncols() {
            break;
        }
        active = next;
    }
    best
}

/// Every point of the variable-projection grid over (t1, t2, vmax_p) with its linear
/// solve's squared residual (with the clamp at lift-off).
fn grid(obs: &[Obs], prior: &Params, pos: bool, neg: bool) -> Vec<(f64, Params)> {
    let stride = (obs.len() / 3000).max(1);
    let sub: Vec<&Obs> = obs.iter().step_by(stride).collect();
    let umax = |s: f64| sub.iter().filter(|o| o.sign == s).map(|o| o.u).fold(0.0, f64::max).max(1e-9);
    let (up, un) = (umax(1.0), umax(-1.0));
    let logspace = |a: f64, b: f64, n: usize| -> Vec<f64> {
        (0..n).map(|k| a * (b / a).powf(k as f64 / (n - 1).max(1) as f64)).collect()
    };
    let t_grid = if neg { logspace(un / 300.0, 3.0 * un, 16) } else { vec![prior[T1]] };
    let v_grid = if pos { logspace(up / 20.0, 1.5 * up, 10) } else { vec![prior[VMAX_P]] };
    let mut out = Vec::new();
    for (a, &t1) in t_grid.iter().enumerate() {
        for &t2 in t_grid.iter().skip(a + 1).chain(if neg { None } else { Some(&prior[T2]) }) {
            for &vmax in &v_grid {
                // Unknowns: Ts_p, slope*vmax (= Ts_p - Tmin_p), Tinf_n, A1, A2, mu0.
                let mut m = DMatrix::zeros(sub.len(), 6);
                let mut rhs = DVector::zeros(sub.len());
                for (r, o) in sub.iter().enumerate() {
                    // f = -s (T + mu0 dN)  =>  -s f = T + mu0 dN, linear in the unknowns.
                    rhs[r] = -o.sign * o.f * o.weight;
                    if o.sign > 0.0 {
                        m[(r, 0)] = o.weight;
                        m[(r, 1)] = -o.weight * o.u.min(vmax) / vmax;
                    } else {
                        m[(r, 2)] = o.weight;
                        m[(r, 3)] = o.weight * (-o.u / t1).exp();
                        m[(r, 4)] = o.weight * (-o.u / t2).exp();
                    }
                    m[(r, 5)] = o.weight * o.dn;
                }
                let keep: Vec<usize> = (0..6)
                    .filter(|&c| {
                        if c < 2 {
                            pos
                        } else if c < 5 {
                            neg
                        } else {
                            true
                        }
                    })
                    .collect();
                let mk = m.select_columns(&keep);
                let Some((sol, res)) = clamped_solve(&mk, &rhs) else { continue };
                if res.is_finite() {
                    let mut c = [0.0; 6];
                    for (k, &col) in keep.iter().enumerate() {
                        c[col] = sol[k];
                    }
                    let mut p = *prior;
                    if pos {
                        p[TS_P] = c[0].abs().max(1e-6);
                        p[TMIN_P] = (c[0] - c[1]).abs().max(1e-6);
                        p[VMAX_P] = vmax;
                    }
                    if neg {
                        p[TINF_N] = c[2].abs().max(1e-6);
                        p[A1] = c[3].abs().max(1e-6);
                        p[A2] = c[4].abs().max(1e-6);
                        p[T1] = t1;
                        p[T2] = t2;
                    }
                    p[MU0] = c[5].abs().max(1e-6);
                    out.push((res, p));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRUTH: Params = [3.63, 0.86, 0.27, 1.42, 2.3929, 2.1271, 0.0342, 0.30529, 1.1];

    /// Observations of the law itself, both branches, with a normal force that varies
    /// independently of the speed: the fit must return the truth to round-off.
    #[test]
    fn recovers_the_law_from_exact_observations() {
        let mut obs = Vec::new();
        for k in 0..2000 {
            let u = 0.5 * (k as f64 / 2000.0).powi(2);
            let dn = 0.8 * (0.37 * k as f64).sin();
            for sign in [1.0, -1.0] {
                let mut o = Obs { u, sign, dn, f: 0.0, weight: 1.0, phase: k / 20 };
                o.f = predict(&TRUTH, &o);
                obs.push(o);
            }
        }
        let prior = [1.0; 9];
        let fit = fit(&obs, &prior).unwrap();
        for i in 0..9 {
            let rel = (fit.params[i] - TRUTH[i]).abs() / TRUTH[i];
            assert!(rel < 1e-8, "{}: {} vs {}", NAMES[i], fit.params[i], TRUTH[i]);
        }
        assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
    }

    /// Observations of a block that lifts off for a fifth of its slip (mu0 dN below -T,
    /// friction zero there): the fit must still return the truth to round-off, and the
    /// grid's start must already be near it; a plain linear solve over every sample
    /// pulls T + mu0 dN to zero over the lift-off and starts far from the truth.
    #[test]
    fn recovers_the_law_through_a_lift_off() {
        let mut obs = Vec::new();
        for sign in [1.0, -1.0] {
            for k in 0..3000 {
                let u = 0.5 * (k as f64 / 3000.0).powi(2);
                let dn = 2.0 + 6.0 * (0.37 * k as f64).sin();
                let mut o = Obs { u, sign, dn, f: 0.0, weight: 1.0, phase: k / 20 };
                o.f = predict(&TRUTH, &o);
                obs.push(o);
            }
        }
        let lifted = obs.iter().filter(|o| o.f == 0.0).count();
        assert!(lifted > obs.len() / 6 && lifted < obs.len() / 3, "{lifted} of {} lifted off", obs.len());
        let start = start(&obs, &[1.0; 9]);
        assert!((start[MU0] - TRUTH[MU0]).abs() < 0.02 * TRUTH[MU0], "start {start:?}");
        let fit = fit(&obs, &[1.0; 9]).unwrap();
        for i in 0..9 {
            let rel = (fit.params[i] - TRUTH[i]).abs() / TRUTH[i];
            assert!(rel < 1e-8, "{}: {} vs {}", NAMES[i], fit.params[i], TRUTH[i]);
        }
    }

    #[test]
    fn one_branch_only_is_said() {
        let obs: Vec<Obs> = (0..500)
            .map(|k| {
                let mut o = Obs {
                    u: k as f64 / 1000.0,
                    sign: -1.0,
                    dn: (k as f64).cos(),
                    f: 0.0,
                    weight: 1.0,
                    phase: k / 20,
                };
                o.f = predict(&TRUTH, &o);
                o
            })
            .collect();
        let fit = fit(&obs, &TRUTH).unwrap();
        assert!(
            fit.warnings
                .iter()
                .any(|w| w.about == About::Unidentified(TS_P) && w.text.starts_with("T+ is not identified")),
            "{:?}",
            fit.warnings
        );
        assert!(!fit.identified[TS_P] && fit.identified[TINF_N]);
    }
}
