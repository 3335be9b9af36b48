//! The belt rig's figures, for identify and validate: the friction characteristic with
//! its band, the residual analysis, and measured against simulated trajectories.

use super::{draw_panels, draw_rows, Panel, Series, CONTEXT, FITTED, LIFTED, MEASURED, SIMULATED};
use crate::error::Result;
use crate::identify::reconstruct::Signals;
use crate::identify::validate::Validation;
use crate::model::BeltModel;
use nalgebra::DMatrix;
use plotters::style::RGBColor;
use std::path::{Path, PathBuf};

/// The base model's colour where it is drawn beside the exported one.
const BASE: RGBColor = RGBColor(120, 120, 120);
/// Breakaway forces.
const BREAKAWAY: RGBColor = RGBColor(20, 140, 60);

/// A fitted model as the figures show it: the model, and where its fit gave one, the
/// covariance of its parameters `theta` with the model at any parameter vector (the
/// curve's band comes from these).
pub struct Fitted<'a> {
    pub model: &'a BeltModel,
    pub label: &'a str,
    pub theta: &'a [f64],
    pub cov: Option<&'a DMatrix<f64>>,
    pub model_at: &'a dyn Fn(&[f64]) -> BeltModel,
}

/// A fit % to as many decimals as tell it from 100 (99.9980, not 100.0).
pub fn fit_percent(f: f64) -> String {
    let miss = (100.0 - f).abs();
    let d = if miss > 0.0 { (1.0 - miss.log10().floor()).clamp(1.0, 6.0) as usize } else { 4 };
    format!("{f:.d$} %")
}

/// The friction characteristic at preload (the paper's Fig. 7): the reconstructed
/// `T = -F - sgn(v_rel) mu0 dN` against v_rel and the breakaway forces, with the model's
/// branches: solid with their 95 % band over the speeds a branch was exercised at,
/// dashed where it extrapolates or was not exercised at all.
pub fn friction_curve(out: &Path, signals: &[Signals], fitted: &Fitted) -> Result<PathBuf> {
    let model = fitted.model;
    let mu0 = model.friction.mu0;
    // Samples whose friction is within its noise of zero have lifted off: there the
    // clamp, not the branch, sets the force, so they are drawn apart.
    let (mut vr, mut tt, mut vl, mut tl, mut bx, mut by) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for s in signals {
        for i in s.slip_samples() {
            let t = -s.f[i] - s.v_rel[i].signum() * mu0 * s.dn(&model.rig, i);
            if s.f[i].abs() < 3.0 * s.info.sigma_f {
                vl.push(s.v_rel[i]);
                tl.push(t);
            } else {
                vr.push(s.v_rel[i]);
                tt.push(t);
            }
        }
        for b in &s.breakaways {
            bx.push(0.0);
            by.push(-b.f_req - b.sign * mu0 * b.dn);
        }
    }
    let reached = |sign: f64| {
        let u: Vec<f64> = vr.iter().filter(|v| v.signum() == sign).map(|v| v.abs()).collect();
        // A branch is exercised by more than a handful of slip samples.
        (u.len() >= 20)
            .then(|| (u.iter().cloned().fold(f64::INFINITY, f64::min), u.iter().cloned().fold(0.0, f64::max)))
    };
    let umax = vr.iter().chain(&vl).fold(0.0f64, |a, b| a.max(b.abs())).max(1e-6);
    let value = |m: &BeltModel, sign: f64, u: f64| sign * m.branch(sign, u);
    let mut curves: Vec<Curve> = Vec::new();
    for sign in [1.0, -1.0] {
        let name = if sign > 0.0 { "T+" } else { "T-" };
        let grid =
            |a: f64, b: f64| -> Vec<f64> { (0..=200).map(|k| a + (b - a) * k as f64 / 200.0).collect() };
        match reached(sign) {
            // With a covariance, a branch none of whose constants it covers kept its start
            // values (the fit did not determine it): its band is zero wide.
            Some((lo, hi))
                if !(fitted.cov.is_some()
                    && band(fitted, sign, &[lo, hi]).0 == band(fitted, sign, &[lo, hi]).1) =>
            {
                let u = grid(lo, hi);
                let (l, h) = band(fitted, sign, &u);
                let y: Vec<f64> = u.iter().map(|&u| value(model, sign, u)).collect();
                let label = format!("{name} of {}", fitted.label);
                curves.push((u.iter().map(|u| sign * u).collect(), y, l, h, label, true));
                for (a, b) in [(0.0, lo), (hi, umax)] {
                    if b > a {
                        let u = grid(a, b);
                        let y = u.iter().map(|&u| value(model, sign, u)).collect();
                        curves.push((
                            u.iter().map(|u| sign * u).collect(),
                            y,
                            vec![],
                            vec![],
                            String::new(),
                            false,
                        ));
                    }
                }
            }
            _ => {
                let u = grid(0.0, umax);
                let y = u.iter().map(|&u| value(model, sign, u)).collect();
                let label = format!("{name} not identified (start values)");
                curves.push((u.iter().map(|u| sign * u).collect(), y, vec![], vec![], label, false));
            }
        }
    }
    let mut series = vec![
        Series::dots(&vl, &tl, CONTEXT, "lifted off (|F| within 3 sigma of 0)"),
        Series::dots(&vr, &tt, MEASURED, "reconstructed"),
    ];
    if !bx.is_empty() {
        series.push(Series::marks(&bx, &by, BREAKAWAY, "breakaway forces"));
    }
    let (mut extrapolated, mut banded) = (false, false);
    for (x, y, l, h, label, fitted_part) in &curves {
        if *fitted_part {
            if l.iter().all(|v| v.is_finite()) && !l.is_empty() {
                series.push(Series::band(x, l, h, FITTED, if banded { "" } else { "95 % band" }));
                banded = true;
            }
            series.push(Series::line(x, y, FITTED, label));
        } else if label.is_empty() {
            // Beyond the speeds reached: one key entry for every extrapolated piece.
            let key = if extrapolated { "" } else { "extrapolated" };
            extrapolated = true;
            series.push(Series::dashed(x, y, FITTED, key));
        } else {
            series.push(Series::dashed(x, y, LIFTED, label));
        }
    }
    let panels = vec![Panel {
        title: String::new(),
        x_label: "v_rel [m/s]",
        y_label: "T = -F - sgn(v_rel) mu0 dN [N]",
        series,
        monotone_x: false,
    }];
    let path = out.join("friction.png");
    draw_rows(&path, (900, 1), &[560], "friction characteristic at preload", &panels)?;
    Ok(path)
}

/// A piece of a branch: v_rel, T, the band's lower and upper values (empty without
/// one), its key label, and whether it is fitted (solid) or extrapolated (dashed).
type Curve = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, String, bool);

/// The 95 % band of the branch `sign` over speeds `u` by the delta method: the gradient
/// of the branch in the fitted parameters (central differences) against their
/// covariance. NaN everywhere without a covariance.
fn band(f: &Fitted, sign: f64, u: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let nan = (vec![f64::NAN; u.len()], vec![f64::NAN; u.len()]);
    let Some(cov) = f.cov else { return nan };
    let live: Vec<usize> =
        (0..f.theta.len()).filter(|&i| cov[(i, i)].is_finite() && cov[(i, i)] > 0.0).collect();
    if live.is_empty() {
        return nan;
    }
    let mut grads = vec![vec![0.0; live.len()]; u.len()];
    for (a, &i) in live.iter().enumerate() {
        let h = 1e-3 * cov[(i, i)].sqrt().min(f.theta[i].abs().max(1e-12));
        let at = |d: f64| {
            let mut th = f.theta.to_vec();
            th[i] += d;
            (f.model_at)(&th)
        };
        let (up, down) = (at(h), at(-h));
        for (k, &uk) in u.iter().enumerate() {
            grads[k][a] = sign * (up.branch(sign, uk) - down.branch(sign, uk)) / (2.0 * h);
        }
    }
    let mut lo = Vec::with_capacity(u.len());
    let mut hi = Vec::with_capacity(u.len());
    for (k, &uk) in u.iter().enumerate() {
        let g = &grads[k];
        let mut var = 0.0;
        for (a, &i) in live.iter().enumerate() {
            for (b, &j) in live.iter().enumerate() {
                var += g[a] * cov[(i, j)] * g[b];
            }
        }
        let y = sign * f.model.branch(sign, uk);
        let half = if var.is_nan() { f64::NAN } else { 1.96 * var.max(0.0).sqrt() };
        lo.push(y - half);
        hi.push(y + half);
    }
    (lo, hi)
}

/// Lags of the correlation panels, in thinned samples.
const LAGS: isize = 25;

/// Stems of a correlation at `lags` (one vertical line each, broken between them).
fn stems(lags: &[f64], r: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (&l, &v) in lags.iter().zip(r) {
        x.extend([l, l, f64::NAN]);
        y.extend([0.0, v, f64::NAN]);
    }
    (x, y)
}

/// A residual's correlation series: the autocorrelation at lags 0..LAGS, or the
/// cross-correlation with an input at -LAGS..LAGS.
fn correlations(r: &[f64], input: Option<&[f64]>) -> (Vec<f64>, Vec<f64>) {
    let lags: Vec<isize> = match input {
        Some(_) => (-LAGS..=LAGS).collect(),
        None => (0..=LAGS).collect(),
    };
    let values = lags.iter().map(|&k| crate::stats::xcorr(r, input.unwrap_or(r), k)).collect();
    (lags.iter().map(|&k| k as f64).collect(), values)
}

/// The two correlation panels of one residual: its autocorrelation and its
/// cross-correlation with the input of its law, each with the 99 % band of a white
/// residual, 2.58 / sqrt(N), and the base model's beside it where given.
pub struct Correlations {
    series: [(Vec<f64>, Vec<f64>); 2],
    base: Option<[(Vec<f64>, Vec<f64>); 2]>,
    band: [(Vec<f64>, Vec<f64>, Vec<f64>); 2],
    titles: [String; 2],
    label: String,
    lag: String,
}

impl Correlations {
    /// The residual `r` of the model named `label` (`what` it is) and the input `input`
    /// (named `input_name`); `base` the base model's residual and input; lags in `lag`.
    pub fn new(
        (r, input): (&[f64], &[f64]),
        base: Option<(&[f64], &[f64])>,
        names: (&str, &str, &str),
        lag: &str,
    ) -> Correlations {
        let (what, input_name, label) = names;
        let both = |r: &[f64], input: &[f64]| [correlations(r, None), correlations(r, Some(input))];
        let own = both(r, input);
        let c = 2.576 / (r.len().max(1) as f64).sqrt();
        let band = |l: &[f64]| (vec![l[0], l[l.len() - 1]], vec![-c, -c], vec![c, c]);
        Correlations {
            band: [band(&own[0].0), band(&own[1].0)],
            series: [stems(&own[0].0, &own[0].1), stems(&own[1].0, &own[1].1)],
            base: base.map(|(r, i)| both(r, i)),
            titles: [
                format!("autocorrelation of the {what}"),
                format!("cross-correlation: {what} and {input_name}"),
            ],
            label: label.to_string(),
            lag: lag.to_string(),
        }
    }

    pub fn panels(&self) -> Vec<Panel<'_>> {
        (0..2)
            .map(|k| {
                let b = &self.band[k];
                let mut series =
                    vec![Series::band(&b.0, &b.1, &b.2, LIFTED, "99 % band of a white residual")];
                if let Some(base) = &self.base {
                    series.push(Series::dashed(&base[k].0, &base[k].1, BASE, "base model"));
                }
                series.push(Series::line(&self.series[k].0, &self.series[k].1, SIMULATED, &self.label));
                Panel {
                    title: self.titles[k].clone(),
                    x_label: &self.lag,
                    y_label: "correlation",
                    series,
                    monotone_x: false,
                }
            })
            .collect()
    }
}

/// One model's residual series for the figure: friction residual against time, v_rel
/// and the law's input (v_rel itself), the angle body's against its velocity w.
struct Resid {
    t: Vec<f64>,
    v_rel: Vec<f64>,
    friction: Vec<f64>,
    w: Vec<f64>,
    angle: Vec<f64>,
}

fn resid(m: &BeltModel, signals: &[Signals]) -> Resid {
    let r = crate::diagnose::residuals::residuals(m, signals);
    Resid {
        t: r.slip.iter().map(|s| s.t).collect(),
        v_rel: r.slip.iter().map(|s| s.sign * s.u).collect(),
        friction: r.slip.iter().map(|s| s.resid).collect(),
        w: r.angle.iter().map(|a| a.0).collect(),
        angle: r.angle.iter().map(|a| a.1).collect(),
    }
}

/// Residual analysis as MATLAB's `resid` draws it, for `exported` (and `base` beside it
/// where an effect was added): the friction residual against time and v_rel, the
/// autocorrelation of the friction and the angle-body residuals with their 99 % band,
/// and their cross-correlations with the inputs of their laws (v_rel, w). The samples
/// are thinned to the filters' correlation length, as the whiteness test takes them,
/// so that the band (2.58 / sqrt(N)) holds for a white residual.
pub fn residual_panels(
    out: &Path,
    signals: &[Signals],
    exported: (&BeltModel, &str),
    base: Option<&BeltModel>,
) -> Result<PathBuf> {
    let e = resid(exported.0, signals);
    let b = base.map(|m| resid(m, signals));
    let stride = signals.first().map_or(1, |s| (s.info.window + s.info.guard).max(1));
    let dt = signals.first().map_or(1.0, |s| s.dt);
    let lag = format!("lag [thinned samples of {:.1} ms]", 1e3 * stride as f64 * dt);
    let label = format!("{} (thinned: every {stride}th sample)", exported.1);
    let friction = Correlations::new(
        (&e.friction, &e.v_rel),
        b.as_ref().map(|b| (&b.friction[..], &b.v_rel[..])),
        ("friction residual", "v_rel", exported.1),
        &lag,
    );
    let angle = Correlations::new(
        (&e.angle, &e.w),
        b.as_ref().map(|b| (&b.angle[..], &b.w[..])),
        ("angle-body residual", "w", exported.1),
        &lag,
    );
    let mut over_t = vec![Series::dots(&e.t, &e.friction, SIMULATED, &label)];
    let mut over_v = vec![Series::dots(&e.v_rel, &e.friction, SIMULATED, exported.1)];
    if let Some(b) = &b {
        over_t.insert(0, Series::dots(&b.t, &b.friction, BASE, "base model"));
        over_v.insert(0, Series::dots(&b.v_rel, &b.friction, BASE, "base model"));
    }
    let mut panels = vec![
        Panel {
            title: "friction residual in slip (recordings end to end)".into(),
            x_label: "t [s]",
            y_label: "F - F_model [N]",
            series: over_t,
            monotone_x: false,
        },
        Panel {
            title: "friction residual against relative velocity".into(),
            x_label: "v_rel [m/s]",
            y_label: "F - F_model [N]",
            series: over_v,
            monotone_x: false,
        },
    ];
    panels.extend(friction.panels());
    panels.extend(angle.panels());
    let path = out.join("residual.png");
    draw_rows(&path, (1120, 2), &[340, 300, 300], "residual analysis", &panels)?;
    Ok(path)
}

/// The sample of `s` at time `t`.
fn sample_at(s: &Signals, t: f64) -> usize {
    (((t - s.t[0]) / s.dt).round().max(0.0) as usize).min(s.t.len().saturating_sub(1))
}

/// The short-horizon predictions of `v` as one series on the recording's samples (NaN
/// between cycles), x and v.
fn short_series(s: &Signals, v: &Validation) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![f64::NAN; s.t.len()];
    let mut vel = vec![f64::NAN; s.t.len()];
    for (i0, xs, vs) in &v.short {
        let n = xs.len().min(vs.len()).min(s.t.len().saturating_sub(*i0));
        x[*i0..i0 + n].copy_from_slice(&xs[..n]);
        vel[*i0..i0 + n].copy_from_slice(&vs[..n]);
    }
    (x, vel)
}

/// The long run of `v` on the recording's samples (NaN before its start and after its
/// end): x and y = r phi.
fn long_series(s: &Signals, v: &Validation) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![f64::NAN; s.t.len()];
    let mut y = vec![f64::NAN; s.t.len()];
    if let Some(&t0) = v.long.t.first() {
        let i0 = sample_at(s, t0);
        for k in 0..v.long.x.len().min(s.t.len().saturating_sub(i0)) {
            x[i0 + k] = v.long.x[k];
            y[i0 + k] = v.long.phi[k] * s.rig.r;
        }
    }
    (x, y)
}

fn minus(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(a, b)| a - b).collect()
}

/// About three cycles in the middle of the recording: from a stick start to the third
/// after it (the whole recording if it has fewer).
fn zoom(s: &Signals) -> std::ops::Range<usize> {
    let starts: Vec<usize> = s.sticks.iter().map(|p| p.0).collect();
    if starts.len() < 5 {
        return 0..s.t.len();
    }
    let k = (starts.len() - 4) / 2;
    starts[k]..starts[k + 3]
}

/// A panel over time [s].
fn timed<'a>(title: &str, y_label: &'a str, series: Vec<Series<'a>>) -> Panel<'a> {
    Panel { title: title.into(), x_label: "t [s]", y_label, series, monotone_x: true }
}

/// Measured against simulated time histories (the paper's Fig. 10) for `v`, the
/// validation of the model named `label`: the block's displacement predicted from each
/// stick start over the whole recording and over a zoom of three cycles, then one long
/// run from the first sample for the block and the angle body; each with its error
/// trace under it and its fit % in the key.
pub fn time_figure(out: &Path, s: &Signals, v: &Validation, label: &str) -> Result<PathBuf> {
    let (sx, _) = short_series(s, v);
    let (lx, ly) = long_series(s, v);
    let z = zoom(s);
    let short_label = format!("{label} from each stick start: fit {}", fit_percent(v.fit_x));
    let long_label = format!("{label}, one run: fit {}", fit_percent(100.0 * (1.0 - v.long_nrmse_x)));
    let ex = minus(&s.x_meas, &sx);
    let elx = minus(&s.x_meas, &lx);
    let ely = minus(&s.y_meas, &ly);
    let zt = &s.t[z.clone()];
    let panels = vec![
        timed(
            "block displacement, short horizon",
            "x [m]",
            vec![
                Series::line(&s.t, &s.x_meas, MEASURED, "measured"),
                Series::line(&s.t, &sx, SIMULATED, &short_label),
            ],
        ),
        timed(
            "three cycles",
            "x [m]",
            vec![
                Series::line(zt, &s.x_meas[z.clone()], MEASURED, "measured"),
                Series::line(zt, &sx[z.clone()], SIMULATED, "from each stick start"),
                Series::dashed(zt, &lx[z.clone()], FITTED, "one run"),
            ],
        ),
        timed("error, short horizon", "x - x_sim [m]", vec![Series::line(&s.t, &ex, SIMULATED, "")]),
        timed(
            "error over the three cycles",
            "x - x_sim [m]",
            vec![
                Series::line(zt, &ex[z.clone()], SIMULATED, "from each stick start"),
                Series::dashed(zt, &elx[z.clone()], FITTED, "one run"),
            ],
        ),
        timed(
            "block displacement, one long run",
            "x [m]",
            vec![
                Series::line(&s.t, &s.x_meas, MEASURED, "measured"),
                Series::line(&s.t, &lx, SIMULATED, &long_label),
            ],
        ),
        timed(
            "angle-body leg displacement, one long run",
            "y = r phi [m]",
            vec![
                Series::line(&s.t, &s.y_meas, MEASURED, "measured"),
                Series::line(&s.t, &ly, SIMULATED, label),
            ],
        ),
        timed("error, long run", "x - x_sim [m]", vec![Series::line(&s.t, &elx, SIMULATED, "")]),
        timed("error, long run", "y - y_sim [m]", vec![Series::line(&s.t, &ely, SIMULATED, "")]),
    ];
    let path = out.join(format!("{}_time.png", s.name));
    draw_rows(
        &path,
        (1120, 2),
        &[330, 200, 330, 200],
        &format!("{}: measured against {label}", s.name),
        &panels,
    )?;
    Ok(path)
}

/// Before and after the effect found, on one recording: three cycles predicted from
/// each stick start and the long run, measured against the base model and the exported
/// one, with both error traces.
pub fn effect_figure(
    out: &Path,
    s: &Signals,
    base: &Validation,
    exported: &Validation,
    effect: &str,
) -> Result<PathBuf> {
    let (bx, _) = short_series(s, base);
    let (ax, _) = short_series(s, exported);
    let (blx, _) = long_series(s, base);
    let (alx, _) = long_series(s, exported);
    let z = zoom(s);
    let zt = &s.t[z.clone()];
    let lb = format!("base model: fit {}", fit_percent(base.fit_x));
    let la = format!("with {effect}: fit {}", fit_percent(exported.fit_x));
    let llb = format!("base model: fit {}", fit_percent(100.0 * (1.0 - base.long_nrmse_x)));
    let lla = format!("with {effect}: fit {}", fit_percent(100.0 * (1.0 - exported.long_nrmse_x)));
    let (eb, ea) = (minus(&s.x_meas, &bx), minus(&s.x_meas, &ax));
    let (elb, ela) = (minus(&s.x_meas, &blx), minus(&s.x_meas, &alx));
    let panels = vec![
        timed(
            "three cycles, from each stick start",
            "x [m]",
            vec![
                Series::line(zt, &s.x_meas[z.clone()], MEASURED, "measured"),
                Series::line(zt, &bx[z.clone()], BASE, &lb),
                Series::line(zt, &ax[z.clone()], SIMULATED, &la),
            ],
        ),
        timed(
            "one long run",
            "x [m]",
            vec![
                Series::line(&s.t, &s.x_meas, MEASURED, "measured"),
                Series::line(&s.t, &blx, BASE, &llb),
                Series::line(&s.t, &alx, SIMULATED, &lla),
            ],
        ),
        timed(
            "error over the three cycles",
            "x - x_sim [m]",
            vec![
                Series::line(zt, &eb[z.clone()], BASE, "base model"),
                Series::line(zt, &ea[z.clone()], SIMULATED, effect),
            ],
        ),
        timed(
            "error, long run",
            "x - x_sim [m]",
            vec![Series::line(&s.t, &elb, BASE, "base model"), Series::line(&s.t, &ela, SIMULATED, effect)],
        ),
    ];
    let path = out.join(format!("{}_effect.png", s.name));
    draw_rows(&path, (1120, 2), &[360, 240], &format!("{}: before and after {effect}", s.name), &panels)?;
    Ok(path)
}

/// Phase planes (the paper's Fig. 9), measured against the long simulation of the
/// model named `label`.
pub fn phase_figure(out: &Path, s: &Signals, v: &Validation, label: &str) -> Result<PathBuf> {
    let y_sim: Vec<f64> = v.long.phi.iter().map(|p| p * s.rig.r).collect();
    let panels = vec![
        Panel {
            title: "block".into(),
            x_label: "x [m]",
            y_label: "v [m/s]",
            series: vec![
                Series::line(&s.x, &s.v, MEASURED, "measured (filtered)"),
                Series::line(&v.long.x, &v.long.v, SIMULATED, label),
            ],
            monotone_x: false,
        },
        Panel {
            title: "angle body".into(),
            x_label: "y [m]",
            y_label: "w [m/s]",
            series: vec![
                Series::line(&s.y, &s.w, MEASURED, "measured (filtered)"),
                Series::line(&y_sim, &v.long.w, SIMULATED, label),
            ],
            monotone_x: false,
        },
    ];
    let path = out.join(format!("{}_phase.png", s.name));
    draw_panels(&path, 1, 2, &format!("{}: phase planes", s.name), &panels)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::{belt_model, fit::base_of};

    /// The delta-method band against the variance of the branch in closed form:
    /// `var T-(u) = s_T^2 + e^(-2u/t1) s_A1^2 + 2 e^(-u/t1) c` for Tinf_n and A1, and
    /// `(1 - u/vmax)^2 s_Ts^2` for T+ below vmax_p.
    #[test]
    fn the_band_is_the_branch_variance_in_closed_form() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models/si_pos.toml");
        let mf = crate::io::model_file::read_model(&path).unwrap();
        let crate::model::Model::Belt(m) = mf.model else { panic!("a belt model") };
        let (p, n) = (&m.friction.t_plus, &m.friction.t_minus);
        let theta = [p.ts_p, p.tmin_p, p.vmax_p, n.tinf_n, n.a1, n.a2, n.t1, n.t2, m.friction.mu0];
        let mut cov = DMatrix::from_element(9, 9, f64::NAN);
        let (st, sa, c, sp) = (1e-2, 2e-2, -1.5e-4, 3e-2);
        cov[(3, 3)] = st * st;
        cov[(4, 4)] = sa * sa;
        cov[(3, 4)] = c;
        cov[(4, 3)] = c;
        cov[(0, 0)] = sp * sp;
        for i in 0..9 {
            for j in 0..9 {
                if cov[(i, j)].is_nan() && cov[(i, i)].is_finite() && cov[(j, j)].is_finite() {
                    cov[(i, j)] = 0.0;
                }
            }
        }
        let at = |th: &[f64]| belt_model(&m.rig, &base_of(th));
        let f = Fitted { model: &m, label: "m", theta: &theta, cov: Some(&cov), model_at: &at };
        let u = [0.0, 0.01, 0.05, 0.2, 0.5];
        let (lo, hi) = band(&f, -1.0, &u);
        for (k, &u) in u.iter().enumerate() {
            let e = (-u / n.t1).exp();
            let var = st * st + e * e * sa * sa + 2.0 * e * c;
            let half = 0.5 * (hi[k] - lo[k]);
            assert!((half / (1.96 * var.sqrt()) - 1.0).abs() < 1e-6, "T- at {u}: {half}");
            assert!((0.5 * (hi[k] + lo[k]) + m.branch(-1.0, u)).abs() < 1e-12);
        }
        let u = [0.0, 0.1, 0.2];
        let (lo, hi) = band(&f, 1.0, &u);
        for (k, &u) in u.iter().enumerate() {
            let half = 0.5 * (hi[k] - lo[k]);
            let want = 1.96 * sp * (1.0 - u / p.vmax_p);
            assert!((half / want - 1.0).abs() < 1e-6, "T+ at {u}: {half} against {want}");
        }
        // No covariance, no band.
        let f = Fitted { cov: None, ..f };
        assert!(band(&f, 1.0, &u).0.iter().all(|v| v.is_nan()));
    }

    #[test]
    fn fit_percent_tells_a_near_perfect_fit_from_100() {
        assert_eq!(fit_percent(99.998), "99.9980 %");
        assert_eq!(fit_percent(99.9985), "99.9985 %");
        assert_eq!(fit_percent(96.94), "96.9 %");
        assert_eq!(fit_percent(7.6), "7.6 %");
    }
}
