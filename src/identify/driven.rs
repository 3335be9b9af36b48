//! `identify` on the driven-mass rig (docs/MODEL.md, the driven-mass rig), `M q'' = u - F_f(q') - offset`.
//!
//! The inverse dynamic model is linear in M, Fc, Fv and the offset, so they are found
//! together by least squares on the measured force (IDIM-LS, as the EMPS benchmark's
//! reference does): the position is low-passed forward and backward, differentiated
//! twice, the ends where the filter settles are cut, and every regressor and the force
//! are decimated alike ("parallel decimation"), which keeps the fit inside the band the
//! model describes. Effects with parameters the force is not linear in (`stribeck`'s vs
//! and delta) are fitted by Levenberg-Marquardt on the same residual, started from the
//! linear solution. Validation: the measured force against the model's, and the closed
//! loop (the recording's controller, driven by its reference) against the measured
//! position.

use super::space::{Param, Transform};
use crate::error::{Error, InputError, Result};
use crate::io::driven::{DrivenRecording, DrivenRigFile};
use crate::model::{DrivenFriction, DrivenModel, DrivenRig};
use crate::signal::{central_difference, iir, savgol, spectrum};
use crate::sim::{self, driven::Loop, Settings};
use crate::solver::lm::LevenbergMarquardt;
use argmin::core::{Executor, Jacobian, Operator};
use nalgebra::{DMatrix, DVector};

/// Names of the base parameters, in the order of the parameter vector.
pub const BASE: [&str; 4] = ["M", "Fc", "Fv", "offset"];
pub const M: usize = 0;
pub const FC: usize = 1;
pub const FV: usize = 2;
pub const OFFSET: usize = 3;

/// One recording, filtered and differentiated.
#[derive(Clone, Debug)]
pub struct Processed {
    pub name: String,
    pub file: String,
    pub t0: f64,
    pub dt: f64,
    pub q_raw: Vec<f64>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub u: Vec<f64>,
    pub reference: Option<Vec<f64>>,
    /// The force added after the controller's saturation (the rig file's `added`).
    pub added: Option<Vec<f64>>,
    pub cutoff: f64,
    pub cutoff_from_floor: bool,
    /// Samples cut at each end before the fit: five periods of the cutoff, where the
    /// zero-phase filter and the differences have not settled.
    pub border: usize,
    pub decimate: usize,
    /// Samples kept clear on each side of a velocity reversal.
    pub guard: usize,
    /// Noise of the decimated velocity [m/s]: the position's noise floor carried through
    /// the filter, the derivative and the decimation.
    pub sigma_qd: f64,
    /// The decimated samples each `Part` keeps (see [`Processed::rows`]), and the
    /// measured force there: the data's alone, found once for every fit.
    keep: [Vec<bool>; 3],
    u_rows: [Vec<f64>; 3],
}

impl Processed {
    pub fn time(&self, i: usize) -> f64 {
        self.t0 + i as f64 * self.dt
    }
    /// The fitted range, and its first two thirds or last third.
    pub fn range(&self, part: Part) -> (usize, usize) {
        let (a, b) = (self.border, self.q.len() - self.border);
        let cut = a + 2 * (b - a) / 3;
        match part {
            Part::All => (a, b),
            Part::Train => (a, cut),
            Part::Test => (cut, b),
        }
    }
}

/// Which part of each recording a fit or score uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Part {
    All,
    Train,
    Test,
}

fn input_err(file: &str, message: String) -> Error {
    Error::Input(InputError { file: file.into(), line: None, field: None, message })
}

/// Filter and differentiate one recording as the rig file says.
pub fn process(rec: &DrivenRecording, rig: &DrivenRigFile) -> Result<Processed> {
    let fs = 1.0 / rec.dt;
    let floor = spectrum::noise_floor(&rec.q, fs);
    let (cutoff, from_floor) = match rig.filter.cutoff {
        Some(fc) if fc >= 0.5 * fs => {
            return Err(Error::Input(rig.error_at(
                "filter.cutoff",
                format!("{fc} Hz is not below the Nyquist frequency {} Hz of {}", fs / 2.0, rec.file),
            )))
        }
        Some(fc) => (fc, false),
        None => (floor.cutoff, true),
    };
    let err = |what: &str, e: String| input_err(&rec.file, format!("{what}: {e}"));
    let sos = rig.filter.sos(cutoff / (fs / 2.0)).map_err(|e| err("filter design", e))?;
    let border = (5.0 * fs / cutoff).ceil() as usize;
    let q = iir::sosfiltfilt(&sos, &rec.q, None).map_err(|e| err("filter", e))?;
    let differentiate = |q: &[f64]| -> Result<(Vec<f64>, Vec<f64>)> {
        match rig.derivative.method.as_str() {
            "central" => {
                let qd = central_difference(q, rec.dt);
                let qdd = central_difference(&qd, rec.dt);
                Ok((qd, qdd))
            }
            _ => {
                // The low-pass has taken the noise out; the stencil spans a quarter period
                // of the cutoff on each side, unless the rig file sets it.
                let p = rig.derivative.polyorder;
                let half = match rig.derivative.window {
                    Some(w) => (w * fs / 2.0).round() as usize,
                    None => (fs / (4.0 * cutoff)).ceil() as usize,
                }
                .max(p / 2 + 1);
                let d = |k| {
                    savgol::savgol_filter(q, 2 * half + 1, p, k, rec.dt).map_err(|e| err("derivative", e))
                };
                Ok((d(1)?, d(2)?))
            }
        }
    };
    let (qd, qdd) = differentiate(&q)?;
    let decimate = rig.least_squares.decimate;
    // The noise gain of the chain, measured on unit white noise through the same steps.
    let probe = crate::signal::noise::gaussian(4096.max(40 * decimate), 1);
    let filtered = iir::sosfiltfilt(&sos, &probe, None).map_err(|e| err("filter", e))?;
    let pv = iir::decimate(&differentiate(&filtered)?.0, decimate).map_err(|e| err("decimate", e))?;
    let core = &pv[pv.len() / 8..pv.len() - pv.len() / 8];
    let gain = (core.iter().map(|v| v * v).sum::<f64>() / core.len() as f64).sqrt();
    let sigma_qd = floor.sigma * gain;
    // By default, half the time resolution of the processing: `1 / (2 f)` with `f` the
    // lower of the low-pass cutoff and the decimation filter's edge.
    let f_res = if decimate > 1 { cutoff.min(0.8 * fs / (2.0 * decimate as f64)) } else { cutoff };
    let guard = (rig.least_squares.reversal_guard.unwrap_or(1.0 / (2.0 * f_res)) * fs).ceil() as usize;
    // Each third of the fitted range must outlast the decimation filter's padding.
    let needed = 2 * border + 3 * 30 * decimate;
    if rec.q.len() < needed {
        return Err(err(
            "recording",
            format!("{} samples are too few: cutting {border} at each end and decimating by {decimate} needs {needed}", rec.q.len()),
        ));
    }
    let mut p = Processed {
        name: rec.name.clone(),
        file: rec.file.clone(),
        t0: rec.t0,
        dt: rec.dt,
        q_raw: rec.q.clone(),
        q,
        qd,
        qdd,
        u: rec.u.clone(),
        reference: rec.reference.clone(),
        added: rec.added.clone(),
        cutoff,
        cutoff_from_floor: from_floor,
        border,
        decimate,
        guard,
        sigma_qd,
        keep: Default::default(),
        u_rows: Default::default(),
    };
    for part in [Part::All, Part::Train, Part::Test] {
        p.keep[part as usize] = p.keep_mask(part)?;
        let (a, b) = p.range(part);
        let [u] = p.rows(part, [&p.u[a..b]])?;
        p.u_rows[part as usize] = u;
    }
    Ok(p)
}

/// One effect of the driven-mass rig, on top of the base parameters [`BASE`].
pub trait DrivenEffect: Sync + Send {
    /// The name used in every file (docs/MODEL.md, the driven-mass rig).
    fn name(&self) -> &'static str;
    fn params(&self) -> &'static [Param];
    /// Base entries the effect takes over (held at their base values while it is fitted).
    fn replaces(&self) -> &'static [usize] {
        &[]
    }
    fn apply(&self, m: &mut DrivenModel, v: &[f64]);
    /// Regressor candidates of the signature at velocities `qd`: the effect's missing
    /// force should correlate with one of them. Each comes with the start it implies
    /// from the coefficient it gets.
    fn regressors(&self, base: &DrivenModel, qd: &[f64]) -> Vec<Vec<f64>>;
    fn start(&self, base: &DrivenModel, which: usize, coef: f64, qd: &[f64]) -> Vec<f64>;
    fn describe(&self, which: usize, qd: &[f64]) -> String;
}

/// The base model with the parameter vector `theta` (`BASE` order), then `effect`'s.
#[derive(Clone, Copy)]
pub struct Family<'a> {
    pub effect: Option<&'a dyn DrivenEffect>,
}

impl Family<'_> {
    pub fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = BASE.iter().map(|s| s.to_string()).collect();
        if let Some(e) = self.effect {
            v.extend(e.params().iter().map(|p| p.name.to_string()));
        }
        v
    }
    pub fn build(&self, theta: &[f64]) -> DrivenModel {
        let mut m = DrivenModel {
            rig: DrivenRig { big_m: theta[M] },
            friction: DrivenFriction { fc: theta[FC], fv: theta[FV], offset: theta[OFFSET] },
            effects: Default::default(),
        };
        if let Some(e) = self.effect {
            e.apply(&mut m, &theta[BASE.len()..]);
        }
        m
    }
    fn transforms(&self) -> Vec<Transform> {
        let mut t = vec![Transform::Identity; BASE.len()];
        if let Some(e) = self.effect {
            t.extend(e.params().iter().map(|p| p.transform));
        }
        t
    }
    /// The entries fitted: all but those the effect takes over.
    fn free(&self) -> Vec<usize> {
        let replaced = self.effect.map_or(&[][..], |e| e.replaces());
        (0..self.names().len()).filter(|i| !replaced.contains(i)).collect()
    }
}

/// The force the model needs to move the mass as measured: `M q'' + F_f(q') + offset`.
pub fn inverse_force(m: &DrivenModel, qd: f64, qdd: f64) -> f64 {
    m.rig.big_m * qdd + m.friction_force(qd) + m.friction.offset
}

/// The decimated measured force and the model's, over `part` of every recording.
pub fn forces(m: &DrivenModel, data: &[Processed], part: Part) -> Result<(Vec<f64>, Vec<f64>)> {
    let (mut y, mut p) = (Vec::new(), Vec::new());
    for s in data {
        let (a, b) = s.range(part);
        let pred: Vec<f64> = (a..b).map(|i| inverse_force(m, s.qd[i], s.qdd[i])).collect();
        let [pd] = s.rows(part, [&pred])?;
        y.extend_from_slice(s.u_kept(part));
        p.extend(pd);
    }
    Ok((y, p))
}

impl Processed {
    /// `columns` (over `part`) decimated, at the samples where the model's friction law
    /// can be compared with the force: the mass moves (the decimated |q'| exceeds three
    /// times its noise; below, it may be stuck and `sgn(q')` is the sign of noise), and
    /// no reversal of q' lies within `guard` (the filters spread the jump
    /// of `sgn(q')` over that time, so near a reversal neither the force nor the
    /// regressors are what the law says at the sample).
    pub fn rows<const K: usize>(&self, part: Part, columns: [&[f64]; K]) -> Result<[Vec<f64>; K]> {
        let keep = &self.keep[part as usize];
        let mut out: [Vec<f64>; K] = std::array::from_fn(|_| Vec::new());
        for (o, c) in out.iter_mut().zip(columns) {
            let d = iir::decimate(c, self.decimate).map_err(|e| input_err(&self.file, e))?;
            *o = d.into_iter().zip(keep).filter(|(_, m)| **m).map(|(v, _)| v).collect();
        }
        Ok(out)
    }

    /// The measured force on the samples [`Processed::rows`] keeps of `part`.
    pub fn u_kept(&self, part: Part) -> &[f64] {
        &self.u_rows[part as usize]
    }

    /// Which decimated samples of `part` [`Processed::rows`] keeps.
    fn keep_mask(&self, part: Part) -> Result<Vec<bool>> {
        let (a, b) = self.range(part);
        let qd = iir::decimate(&self.qd[a..b], self.decimate).map_err(|e| input_err(&self.file, e))?;
        let g = self.guard;
        let mut near = vec![false; b - a];
        for i in a + 1..b {
            if sign(self.qd[i]) != sign(self.qd[i - 1]) {
                let (lo, hi) = ((i - a).saturating_sub(g), (i - a + g).min(b - a));
                near[lo..hi].iter_mut().for_each(|v| *v = true);
            }
        }
        Ok(qd
            .iter()
            .enumerate()
            .map(|(k, v)| v.abs() > 3.0 * self.sigma_qd && !near[k * self.decimate])
            .collect())
    }
}

/// A least-squares fit of one family on the force.
#[derive(Clone, Debug)]
pub struct ForceFit {
    pub names: Vec<String>,
    pub theta: Vec<f64>,
    /// Standard errors (NaN for entries held fixed), counting every decimated sample as
    /// independent (the benchmark's and SciPy's convention).
    pub stderr: Vec<f64>,
    /// The same with the effective sample count of the autocorrelated residual,
    /// `n (1 - rho) / (1 + rho)`: the honest ones, written to the model file.
    pub stderr_effective: Vec<f64>,
    pub model: DrivenModel,
    /// Residual sum of squares and number of (decimated) samples.
    pub rss: f64,
    pub n: usize,
    /// Parameters fitted.
    pub k: usize,
    /// Sum of squares of the measured force.
    pub y_ss: f64,
}

/// `100 |u - u_model| / |u|` from the residual's and the measurement's sums of squares:
/// the EMPS benchmark's relative error.
pub(crate) fn relative_error_percent(rss: f64, y_ss: f64) -> f64 {
    100.0 * (rss / y_ss).sqrt()
}

impl ForceFit {
    /// The benchmark's relative error of this fit ([`relative_error_percent`]).
    pub fn relative_error_percent(&self) -> f64 {
        relative_error_percent(self.rss, self.y_ss)
    }
    pub fn rms(&self) -> f64 {
        (self.rss / self.n as f64).sqrt()
    }
    /// Akaike's criterion with the Gaussian likelihood, `n ln(RSS/n) + 2k`.
    pub fn aic(&self) -> f64 {
        self.n as f64 * (self.rss / self.n as f64).ln() + 2.0 * self.k as f64
    }
}

/// The residual vector of a family over the fitted entries `z` (transformed).
struct Residual<'a> {
    family: Family<'a>,
    data: &'a [Processed],
    part: Part,
    theta: Vec<f64>,
    free: Vec<usize>,
    transforms: Vec<Transform>,
}

impl Residual<'_> {
    fn theta_of(&self, z: &DVector<f64>) -> Vec<f64> {
        let mut th = self.theta.clone();
        for (k, &i) in self.free.iter().enumerate() {
            th[i] = self.transforms[i].value(z[k]);
        }
        th
    }
    fn eval(&self, theta: &[f64]) -> std::result::Result<DVector<f64>, argmin::core::Error> {
        let (y, p) = forces(&self.family.build(theta), self.data, self.part)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))?;
        Ok(DVector::from_iterator(y.len(), y.iter().zip(&p).map(|(y, p)| p - y)))
    }
    /// Forward differences in `z` with a step relative to each entry's scale.
    fn jacobian_at(
        &self,
        theta: &[f64],
        of_z: bool,
    ) -> std::result::Result<DMatrix<f64>, argmin::core::Error> {
        let r0 = self.eval(theta)?;
        let mut j = DMatrix::zeros(r0.len(), self.free.len());
        for (k, &i) in self.free.iter().enumerate() {
            let t = self.transforms[i];
            let mut th = theta.to_vec();
            let (z0, h) = if of_z {
                let z0 = t.z(theta[i]);
                (z0, 1e-6 * (1.0 + z0.abs()))
            } else {
                (theta[i], 1e-6 * (theta[i].abs() + 1e-3))
            };
            th[i] = if of_z { t.value(z0 + h) } else { z0 + h };
            let r = self.eval(&th)?;
            j.set_column(k, &((r - &r0) / h));
        }
        Ok(j)
    }
}

impl Operator for Residual<'_> {
    type Param = DVector<f64>;
    type Output = DVector<f64>;
    fn apply(&self, z: &DVector<f64>) -> std::result::Result<DVector<f64>, argmin::core::Error> {
        self.eval(&self.theta_of(z))
    }
}

impl Jacobian for Residual<'_> {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;
    fn jacobian(&self, z: &DVector<f64>) -> std::result::Result<DMatrix<f64>, argmin::core::Error> {
        self.jacobian_at(&self.theta_of(z), true)
    }
}

/// The linear least-squares solution of the base model (QR of the decimated regressors
/// `q''`, `sgn(q')`, `q'`, 1, in `BASE` order, against the decimated force).
pub fn linear_base(data: &[Processed], part: Part) -> Result<Vec<f64>> {
    let mut cols: [Vec<f64>; 5] = Default::default();
    for s in data {
        let (a, b) = s.range(part);
        let sgn: Vec<f64> = s.qd[a..b].iter().map(|v| sign(*v)).collect();
        let ones = vec![1.0; b - a];
        let rows = s.rows(part, [&s.qdd[a..b], &sgn, &s.qd[a..b], &ones, &s.u[a..b]])?;
        for (c, r) in cols.iter_mut().zip(rows) {
            c.extend(r);
        }
    }
    let n = cols[0].len();
    if n < 20 {
        return Err(input_err(
            &data[0].file,
            format!("only {n} samples in motion: too few to fit M, Fc, Fv and the offset"),
        ));
    }
    let x = DMatrix::from_fn(n, 4, |i, j| cols[j][i]);
    let y = DVector::from_column_slice(&cols[4]);
    let beta = x.svd(true, true).solve(&y, 1e-14).map_err(|e| input_err(&data[0].file, e.to_string()))?;
    Ok(beta.iter().copied().collect())
}

/// `sgn` with sgn(0) = 0, as the benchmark's `sign`.
pub fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Fit `family` on `part` from `start` (the full parameter vector; the base family is
/// linear and solved exactly, so only its length matters there).
pub fn fit_force(family: Family, data: &[Processed], part: Part, start: &[f64]) -> Result<ForceFit> {
    let free = family.free();
    let transforms = family.transforms();
    let res = Residual {
        family,
        data,
        part,
        theta: start.to_vec(),
        free: free.clone(),
        transforms: transforms.clone(),
    };
    let z0 = DVector::from_iterator(free.len(), free.iter().map(|&i| transforms[i].z(start[i])));
    // The base model is linear in its parameters: solved exactly, not iterated.
    let z0 = match family.effect {
        None => DVector::from_vec(linear_base(data, part)?),
        Some(_) => z0,
    };
    let fail = |e: String| {
        input_err(
            &data[0].file,
            format!("the least-squares fit of {} did not converge: {e}", family.names().join(", ")),
        )
    };
    let solver = LevenbergMarquardt::new();
    let theta = if family.effect.is_none() {
        res.theta_of(&z0)
    } else {
        let out = Executor::new(res, solver)
            .configure(|s| s.param(z0).max_iters(200))
            .run()
            .map_err(|e| fail(e.to_string()))?;
        let z = out.state.best_param.clone().ok_or_else(|| fail("no parameters".into()))?;
        out.problem.problem.as_ref().expect("the problem is kept").theta_of(&z)
    };
    let res = Residual { family, data, part, theta: theta.clone(), free: free.clone(), transforms };
    let (y, p) = forces(&family.build(&theta), data, part)?;
    let r = DVector::from_iterator(y.len(), y.iter().zip(&p).map(|(y, p)| p - y));
    let n = r.len();
    let rss = r.norm_squared();
    if !rss.is_finite() {
        return Err(fail("the residual is not finite".into()));
    }
    let j = res.jacobian_at(&theta, false).map_err(|e| fail(e.to_string()))?;
    let sigma2 = rss / (n - free.len()).max(1) as f64;
    let rv: Vec<f64> = r.iter().copied().collect();
    let inflate = (n as f64 / crate::stats::effective(n, crate::stats::lag_one(&rv))).sqrt();
    let mut stderr = vec![f64::NAN; theta.len()];
    if let Some(cov) = j.tr_mul(&j).try_inverse() {
        for (k, &i) in free.iter().enumerate() {
            stderr[i] = (sigma2 * cov[(k, k)]).sqrt();
        }
    }
    Ok(ForceFit {
        names: family.names(),
        theta: theta.clone(),
        stderr_effective: stderr.iter().map(|e| e * inflate).collect(),
        stderr,
        model: family.build(&theta),
        rss,
        n,
        k: free.len(),
        y_ss: y.iter().map(|v| v * v).sum(),
    })
}

/// The closed loop against the measured position.
#[derive(Clone, Debug)]
pub struct LoopScore {
    pub name: String,
    /// `100 (1 - |q - q_sim| / |q - mean q|)` over the fitted range.
    pub fit_percent: f64,
    /// `100 |q - q_sim| / |q|`, the benchmark's relative error.
    pub relative_error_percent: f64,
    /// NRMSE of q and of q' (against the filtered derivative), by the measured range.
    pub nrmse_q: f64,
    pub nrmse_qd: f64,
    /// `100 |u - u_sim| / |u|`: the drive the loop needed against the recorded one (the
    /// benchmark's force error; a stiff loop tracks its reference whatever the friction,
    /// so the force tells models apart where the position cannot).
    pub force_error_percent: f64,
    pub q_sim: Vec<f64>,
    pub u_sim: Vec<f64>,
}

/// Simulate the recording's controller around `model`, driven by the recorded
/// reference, from the measured start; `None` without a controller in the rig file.
pub fn closed_loop(
    model: &DrivenModel,
    s: &Processed,
    rig: &DrivenRigFile,
    settings: &Settings,
) -> Option<Result<LoopScore>> {
    let lp = Loop::of_rig(rig, s.reference.as_ref()?, s.added.as_deref(), s.t0, s.dt)?;
    let run = match sim::simulate_closed_loop(model, &lp, s.q_raw[0], 0.0, settings) {
        Ok(r) => r,
        Err(e) => return Some(Err(input_err(&s.file, format!("closed-loop simulation: {e}")))),
    };
    let (a, b) = s.range(Part::All);
    let q = &s.q_raw[a..b];
    let mean = q.iter().sum::<f64>() / q.len() as f64;
    let ss = |f: &dyn Fn(usize) -> f64| (a..b).map(f).map(|v| v * v).sum::<f64>().sqrt();
    let err = ss(&|i| s.q_raw[i] - run.q[i]);
    let range = |v: &[f64]| {
        v.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x)) - v.iter().fold(f64::INFINITY, |m, x| m.min(*x))
    };
    let rms = |e: f64| e / ((b - a) as f64).sqrt();
    Some(Ok(LoopScore {
        name: s.name.clone(),
        fit_percent: 100.0 * (1.0 - err / ss(&|i| s.q_raw[i] - mean)),
        relative_error_percent: 100.0 * err / ss(&|i| s.q_raw[i]),
        nrmse_q: rms(err) / range(q),
        nrmse_qd: rms(ss(&|i| s.qd[i] - run.qd[i])) / range(&s.qd[a..b]),
        force_error_percent: 100.0 * ss(&|i| s.u[i] - run.u[i]) / ss(&|i| s.u[i]),
        q_sim: run.q,
        u_sim: run.u,
    }))
}

/// A model file for `fit`, with its standard errors and the recording's duration and rate.
pub fn model_file(fit: &ForceFit, s: &Processed) -> crate::model::ModelFile {
    let stderr = fit
        .names
        .iter()
        .zip(&fit.stderr_effective)
        .filter(|(_, e)| e.is_finite())
        .map(|(n, e)| (n.clone(), *e))
        .collect();
    crate::model::ModelFile {
        model: crate::model::Model::DrivenMass(fit.model.clone()),
        stderr,
        simulation: crate::model::SimulationSpec {
            duration: Some(s.dt * (s.q.len() - 1) as f64),
            rate: Some(1.0 / s.dt),
            ..Default::default()
        },
    }
}
