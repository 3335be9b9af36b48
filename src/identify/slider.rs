//! Identification on the spring-block slider: from one recording of the spring force,
//! the stick-slip events, their statistics, the breakaway levels (a distribution: the
//! track is not uniform) and the kinetic law over the speeds reached.
//!
//! The chain: spikes replaced (Hampel), the zero-phase low-pass, the Savitzky-Golay
//! derivatives, then the slider's speed `v = V - (N/k) f'` and its friction
//! coefficient `mu = f + (m/k) f''` (the spring force less the inertia). A slip is a run
//! where `v` stands clear of its noise; its breakaway is the force peak before it, its
//! arrest the trough after. The kinetic law is fitted event by event through the
//! simulator: each slip is run from its measured start to its arrest and compared with
//! the recorded force (output error, no second derivatives), with a Huber loss against
//! impulsive noise. Each measured breakaway starts its own slip, so the scatter of the
//! static friction does not enter the kinetic fit. Standard errors are cluster-robust
//! (one cluster a slip): the residuals within a slip are correlated, between slips not.

use crate::error::{Error, InputError, Result};
use crate::io::slider::{SliderRecording, SliderRigFile};
use crate::model::slider::{KineticLaw, SliderModel, SliderRig, StaticFriction};
use crate::signal::{iir, noise, savgol};
use crate::sim::slider::{simulate_slider, Levels, SliderRun};
use crate::sim::Settings;
use crate::stats::median;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// A recording through the chain, in the drive's direction (a negative drive speed is
/// mirrored so that slip is forward).
#[derive(Clone, Debug)]
pub struct Processed {
    pub name: String,
    pub file: String,
    pub t0: f64,
    pub dt: f64,
    /// The rig, with V positive.
    pub rig: SliderRig,
    /// +1, or -1 where the recording's drive was negative.
    pub direction: f64,
    /// The spring force over N, spikes replaced.
    pub clean: Vec<f64>,
    pub spikes: usize,
    /// Low-passed.
    pub f: Vec<f64>,
    /// The slider's speed [m/s].
    pub v: Vec<f64>,
    /// The friction coefficient the equation of motion gives.
    pub mu: Vec<f64>,
    /// Noise of the force about its low-pass (robust), and what is left of it in `f` and `v`.
    pub sigma_f: f64,
    pub sigma_ff: f64,
    pub sigma_v: f64,
    /// Speed above which the slider slips [m/s].
    pub threshold: f64,
    pub cutoff: f64,
}

impl Processed {
    pub fn time(&self, i: usize) -> f64 {
        self.t0 + i as f64 * self.dt
    }
    pub fn len(&self) -> usize {
        self.f.len()
    }
    pub fn is_empty(&self) -> bool {
        self.f.is_empty()
    }
}

fn input(file: &str, message: String) -> Error {
    Error::Input(InputError { file: file.into(), line: None, field: None, message })
}

/// Replace each sample further than `threshold` robust standard deviations from the
/// median of its neighbourhood by that median; the count replaced. The robust standard
/// deviation is the larger of the neighbourhood's and the whole signal's (from its
/// first differences), so that a quantized signal flat over a window is not "all spikes".
pub fn despike(x: &[f64], half: usize, threshold: f64) -> (Vec<f64>, usize) {
    let n = x.len();
    if half == 0 || n < 2 * half + 1 {
        return (x.to_vec(), 0);
    }
    let mut d: Vec<f64> = x.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    let global = 1.4826 * median(&mut d) / std::f64::consts::SQRT_2;
    let mut out = x.to_vec();
    let mut count = 0;
    let mut win = Vec::with_capacity(2 * half + 1);
    for i in 0..n {
        let (a, b) = (i.saturating_sub(half), (i + half + 1).min(n));
        win.clear();
        win.extend_from_slice(&x[a..b]);
        let med = median(&mut win);
        for w in win.iter_mut() {
            *w = (*w - med).abs();
        }
        let local = 1.4826 * median(&mut win);
        if (x[i] - med).abs() > threshold * local.max(global) {
            out[i] = med;
            count += 1;
        }
    }
    (out, count)
}

/// The `q`-quantile (0..1) of `v`.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(|a, b| a.total_cmp(b));
    let pos = q.clamp(0.0, 1.0) * (s.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos.fract());
    if i + 1 < s.len() {
        s[i] * (1.0 - frac) + s[i + 1] * frac
    } else {
        s[i]
    }
}

/// Filter and differentiate one recording.
pub fn process(rec: &SliderRecording, rig_file: &SliderRigFile) -> Result<Processed> {
    let fs = 1.0 / rec.dt;
    let direction = rec.rig.v_drive.signum();
    let mut rig = rec.rig.clone();
    rig.v_drive = rig.v_drive.abs();
    let f_dir: Vec<f64> = rec.f.iter().map(|v| direction * v).collect();
    let ds = &rig_file.despike;
    let (clean, spikes) = despike(&f_dir, ds.half_width, ds.threshold);
    let f_n = rig.omega() / (2.0 * std::f64::consts::PI);
    if f_n >= 0.25 * fs {
        return Err(Error::Input(rig_file.error_at(
            "rig",
            format!(
                "the slider on its spring oscillates at {f_n:.4} Hz, too fast for {} sampled at {fs} Hz: a slip \
                 would last under two samples",
                rec.file
            ),
        )));
    }
    // A slip lasts about half a period of the slider on its spring; its shape needs the
    // first harmonics of that frequency (ten of them keep the filter's rounding of the
    // breakaway's corner within a few percent of the slip), and more only pass noise.
    let cutoff = match rig_file.filter.cutoff {
        Some(fc) if fc >= 0.5 * fs => {
            return Err(Error::Input(rig_file.error_at(
                "filter.cutoff",
                format!("{fc} Hz is not below the Nyquist frequency {} Hz of {}", fs / 2.0, rec.file),
            )))
        }
        Some(fc) => fc,
        None => (10.0 * f_n).min(0.4 * fs),
    };
    let sos = rig_file
        .filter
        .sos(cutoff / (fs / 2.0))
        .map_err(|e| input(&rec.file, format!("filter design: {e}")))?;
    let p = rig_file.derivative.polyorder;
    let half = match rig_file.derivative.window {
        Some(w) => ((w * fs / 2.0).round() as usize).max(p / 2 + 1),
        None => ((0.5 * fs / cutoff).round() as usize).max(p / 2 + 2),
    };
    let window = 2 * half + 1;
    if clean.len() < 8 * window {
        return Err(input(
            &rec.file,
            format!("{} samples are too few for a derivative window of {window}", clean.len()),
        ));
    }
    let chain = |s: &[f64]| -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        let f = iir::sosfiltfilt(&sos, s, None).map_err(|e| input(&rec.file, format!("filter: {e}")))?;
        let d = |k| {
            savgol::savgol_filter(&f, window, p, k, rec.dt)
                .map_err(|e| input(&rec.file, format!("derivative: {e}")))
        };
        let (d1, d2) = (d(1)?, d(2)?);
        Ok((f, d1, d2))
    };
    let (f, d1, d2) = chain(&clean)?;
    let c = rig.compliance();
    let v: Vec<f64> = d1.iter().map(|d| rig.v_drive - c * d).collect();
    let mu: Vec<f64> = f.iter().zip(&d2).map(|(f, a)| f + rig.m / rig.k * a).collect();
    // The noise: the force about its low-pass, robustly (quantization and what spikes
    // the Hampel filter left), carried through the same chain as white noise.
    let mut abs: Vec<f64> = clean.iter().zip(&f).map(|(a, b)| (a - b).abs()).collect();
    let sigma_f = (1.4826 * median(&mut abs)).max(1e-12);
    let probe = noise::gaussian(4096.max(8 * window), 1);
    let (pf, pd1, _) = chain(&probe)?;
    let rms = |x: &[f64]| {
        let m = &x[x.len() / 8..x.len() * 7 / 8];
        (m.iter().map(|v| v * v).sum::<f64>() / m.len() as f64).sqrt()
    };
    let sigma_ff = sigma_f * rms(&pf);
    let sigma_v = sigma_f * c * rms(&pd1);
    Ok(Processed {
        name: rec.name.clone(),
        file: rec.file.clone(),
        t0: rec.t0,
        dt: rec.dt,
        rig,
        direction,
        clean,
        spikes,
        f,
        v,
        mu,
        sigma_f,
        sigma_ff,
        sigma_v,
        threshold: 4.0 * sigma_v,
        cutoff,
    })
}

/// One stick-slip event: the breakaway (the force's peak), the slip (the run of samples
/// above the speed threshold) and the arrest (the trough after it), as sample indices.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Event {
    pub breakaway: usize,
    pub slip_start: usize,
    pub slip_end: usize,
    pub arrest: usize,
    /// Spring force over N at the breakaway and at the arrest.
    pub f_b: f64,
    pub f_a: f64,
    /// Length of the stick phase before the breakaway [s]; none for the first event.
    pub stick: Option<f64>,
    /// Peak slip speed [m/s].
    pub v_peak: f64,
}

/// Find the stick-slip events. Runs of slip closer than a quarter period of the slider
/// on its spring are one slip; an event must drop the force by more than six times the
/// noise left in it.
pub fn events(p: &Processed) -> Vec<Event> {
    let n = p.len();
    let q = ((0.25 * p.rig.period() / p.dt).round() as usize).max(2);
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut i = 0;
    while i < n {
        if p.v[i] > p.threshold {
            let a = i;
            while i < n && p.v[i] > p.threshold {
                i += 1;
            }
            match runs.last_mut() {
                Some(last) if a - last.1 < q => last.1 = i - 1,
                _ => runs.push((a, i - 1)),
            }
        }
        i += 1;
    }
    let mut out: Vec<Event> = Vec::new();
    for (k, &(a, b)) in runs.iter().enumerate() {
        let prev_end = if k > 0 { runs[k - 1].1 } else { 0 };
        let next_start = runs.get(k + 1).map_or(n - 1, |r| r.0);
        let lo = prev_end.max(a.saturating_sub(2 * q));
        let breakaway = (lo..=a).max_by(|&x, &y| p.f[x].total_cmp(&p.f[y])).unwrap_or(a);
        let hi = next_start.min(b + q).min(n - 1);
        let arrest = (b..=hi).min_by(|&x, &y| p.f[x].total_cmp(&p.f[y])).unwrap_or(b);
        let (f_b, f_a) = (p.f[breakaway], p.f[arrest]);
        if a == 0 || b + 1 >= n || f_b - f_a <= 6.0 * p.sigma_ff {
            continue;
        }
        let v_peak = p.v[a..=b].iter().fold(0.0f64, |m, v| m.max(*v));
        let stick =
            out.last().map(|e: &Event| (breakaway as f64 - e.arrest as f64) * p.dt).filter(|s| *s > 0.0);
        out.push(Event { breakaway, slip_start: a, slip_end: b, arrest, f_b, f_a, stick, v_peak });
    }
    out
}

/// What kind of motion a recording shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Regime {
    /// Stick phases longer than the slips between them.
    StickSlip,
    /// The slider moves back and forth about the drive without stick phases of note.
    Oscillation,
    /// Neither: steady sliding, or motion lost in the noise.
    Steady,
}

impl Regime {
    /// Stick-slip where at least three cycles' median stick phase outlasts half a period
    /// of the slider on its spring; else oscillation where it moves; else steady.
    pub fn classify(cycles: usize, median_stick: f64, period: f64, moving: bool) -> Regime {
        if cycles >= 3 && median_stick >= 0.5 * period {
            Regime::StickSlip
        } else if moving {
            Regime::Oscillation
        } else {
            Regime::Steady
        }
    }
    pub fn words(&self) -> &'static str {
        match self {
            Regime::StickSlip => "stick-slip",
            Regime::Oscillation => "oscillation without stick",
            Regime::Steady => "steady sliding (or motion below the noise)",
        }
    }
}

/// Mean and standard deviation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Spread {
    pub mean: f64,
    pub sd: f64,
    pub n: usize,
}

impl Spread {
    pub fn of(v: &[f64]) -> Spread {
        let n = v.len();
        if n == 0 {
            return Spread { mean: f64::NAN, sd: f64::NAN, n };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            f64::NAN
        };
        Spread { mean, sd, n }
    }
}

/// The stick-slip statistics of a recording (or a simulation).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Statistics {
    pub regime: Regime,
    pub events: usize,
    /// Breakaway to breakaway [s].
    pub period: Spread,
    /// Force drop over N.
    pub drop: Spread,
    pub slip_duration: Spread,
    /// Fraction of the time stuck.
    pub stick_fraction: f64,
    /// The stick phases' loading rate of the force over N, measured against k V / N:
    /// 1 where the rig's constants and the recording agree and the slider does not creep.
    pub loading_ratio: f64,
}

pub fn statistics(p: &Processed, ev: &[Event]) -> Statistics {
    let dt = p.dt;
    let period: Vec<f64> = ev.windows(2).map(|w| (w[1].breakaway - w[0].breakaway) as f64 * dt).collect();
    let drop: Vec<f64> = ev.iter().map(|e| e.f_b - e.f_a).collect();
    let slip: Vec<f64> = ev.iter().map(|e| (e.arrest - e.breakaway) as f64 * dt).collect();
    let sticks: Vec<f64> = ev.iter().filter_map(|e| e.stick).collect();
    let stuck: f64 = sticks.iter().sum();
    let span = match (ev.first(), ev.last()) {
        (Some(a), Some(b)) if b.breakaway > a.breakaway => (b.breakaway - a.breakaway) as f64 * dt,
        _ => p.len() as f64 * dt,
    };
    // The loading slope over the middle half of each stick phase (clear of the filter's
    // rounding at both ends).
    let mut ratios = Vec::new();
    for w in ev.windows(2) {
        let (a, b) = (w[0].arrest, w[1].breakaway);
        if b > a + 16 {
            let (i0, i1) = (a + (b - a) / 4, b - (b - a) / 4);
            ratios.push(slope(&p.f[i0..=i1], dt) / p.rig.loading_rate());
        }
    }
    let stick_fraction = if span > 0.0 { (stuck / span).min(1.0) } else { 0.0 };
    let median_stick = quantile(&sticks, 0.5);
    let moving = ev.len() >= 3 || quantile(&p.v, 0.95) - quantile(&p.v, 0.05) > 10.0 * p.sigma_v;
    let regime = Regime::classify(ev.len(), median_stick, p.rig.period(), moving);
    Statistics {
        regime,
        events: ev.len(),
        period: Spread::of(&period),
        drop: Spread::of(&drop),
        slip_duration: Spread::of(&slip),
        stick_fraction,
        loading_ratio: quantile(&ratios, 0.5),
    }
}

/// Least-squares slope of `y` sampled every `dt`.
pub fn slope(y: &[f64], dt: f64) -> f64 {
    let n = y.len() as f64;
    let tm = (n - 1.0) / 2.0;
    let ym = y.iter().sum::<f64>() / n;
    let (mut num, mut den) = (0.0, 0.0);
    for (i, v) in y.iter().enumerate() {
        let d = i as f64 - tm;
        num += d * (v - ym);
        den += d * d;
    }
    num / den / dt
}

/// The breakaway levels of a recording: their distribution and the standard error of
/// their mean (with the events' lag-one correlation: a track's pattern makes
/// neighbouring breakaways alike, and fewer of them independent).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Breakaways {
    pub mu_s: Spread,
    pub se_mean: f64,
    pub quantiles: [f64; 5],
    pub lag_one: f64,
}

pub fn breakaways(ev: &[Event]) -> Breakaways {
    let fb: Vec<f64> = ev.iter().map(|e| e.f_b).collect();
    let s = Spread::of(&fb);
    let rho = if fb.len() > 3 { crate::stats::lag_one(&fb) } else { 0.0 };
    let n_eff = crate::stats::effective(fb.len(), rho.max(0.0)).max(1.0);
    Breakaways {
        mu_s: s,
        se_mean: s.sd / n_eff.sqrt(),
        quantiles: [0.05, 0.25, 0.5, 0.75, 0.95].map(|q| quantile(&fb, q)),
        lag_one: rho,
    }
}

/// One slip's window: from the slip's first sample to a quarter period after the arrest
/// (or to the next breakaway), and the state the simulation starts from.
#[derive(Clone, Debug)]
struct Window {
    start: usize,
    end: usize,
}

fn windows(p: &Processed, ev: &[Event]) -> Vec<Window> {
    let q = ((0.25 * p.rig.period() / p.dt).round() as usize).max(2);
    ev.iter()
        .enumerate()
        .map(|(k, e)| {
            let next = ev.get(k + 1).map_or(p.len() - 1, |n| n.breakaway.saturating_sub(1));
            Window {
                start: e.slip_start,
                end: (e.arrest + q).min(next).min(p.len() - 1).max(e.slip_start + 2),
            }
        })
        .collect()
}

/// The simulated force over N of one slip window under `law` (NaN where the run failed).
fn slip_run(p: &Processed, law: &KineticLaw, w: &Window, settings: &Settings) -> (Vec<f64>, Vec<f64>) {
    let model = SliderModel {
        rig: p.rig.clone(),
        kinetic: law.clone(),
        static_friction: StaticFriction { mu_s: p.f[w.start], spread: 0.0 },
        kinetic_spread: 0.0,
        kinetic_correlation: 0.0,
        effects: Default::default(),
    };
    let run = SliderRun {
        t0: p.time(w.start),
        duration: (w.end - w.start) as f64 * p.dt * (1.0 + 1e-12),
        rate: Some(1.0 / p.dt),
        f0: p.f[w.start],
        v0: p.v[w.start].max(1e-3 * p.threshold),
    };
    let len = w.end - w.start + 1;
    match simulate_slider(&model, Levels::Given(Vec::new()), &run, settings) {
        Ok(tr) if tr.f.len() >= len => (tr.f[..len].to_vec(), tr.v[..len].to_vec()),
        _ => (vec![f64::NAN; len], vec![f64::NAN; len]),
    }
}

/// A fitted kinetic law: the law, the covariance of its parameters (cluster-robust),
/// the fit's cost and evidence.
#[derive(Clone, Debug)]
pub struct LawFit {
    pub law: KineticLaw,
    pub cov: DMatrix<f64>,
    /// Weighted sum of squared residuals (Huber weights), samples and their effective count.
    pub cost: f64,
    pub n: usize,
    pub n_eff: f64,
    pub bic: f64,
    pub converged: bool,
    pub iterations: usize,
    /// RMS of the force residual in the slip windows, over N.
    pub rms: f64,
    /// Each slip's offset of the law's level (zero mean; NaN for a slip left out of the fit).
    pub offsets: Vec<f64>,
}

impl LawFit {
    /// Standard deviation of the slips' offsets: the kinetic friction's scatter.
    pub fn spread(&self) -> f64 {
        let d: Vec<f64> = self.offsets.iter().copied().filter(|d| d.is_finite()).collect();
        Spread::of(&d).sd
    }
    /// Correlation of the slips' offsets with the breakaways before them.
    pub fn correlation(&self, ev: &[Event]) -> f64 {
        let (fb, d): (Vec<f64>, Vec<f64>) =
            ev.iter().zip(&self.offsets).filter(|(_, d)| d.is_finite()).map(|(e, d)| (e.f_b, *d)).unzip();
        let (a, b) = (Spread::of(&fb), Spread::of(&d));
        let n = fb.len();
        if n < 3 || !(a.sd > 0.0 && b.sd > 0.0) {
            return 0.0;
        }
        let c: f64 = (0..n).map(|i| (fb[i] - a.mean) * (d[i] - b.mean)).sum::<f64>() / (n - 1) as f64;
        (c / (a.sd * b.sd)).clamp(-1.0, 1.0)
    }
    pub fn se(&self) -> Vec<f64> {
        (0..self.cov.nrows()).map(|i| self.cov[(i, i)].max(0.0).sqrt()).collect()
    }
}

/// The transformed parameters the fit moves: scales by their logarithm.
fn to_free(law: &KineticLaw) -> Vec<f64> {
    match *law {
        KineticLaw::Linear { mu_k, gamma } => vec![mu_k, gamma],
        KineticLaw::Stribeck { mu_c, dmu, v_s } => vec![mu_c, dmu, v_s.ln()],
        KineticLaw::Rate { mu_r, b, v_c } => vec![mu_r, b, v_c.ln()],
    }
}

fn from_free(name: &str, q: &[f64]) -> KineticLaw {
    let p: Vec<f64> = match name {
        "linear" => q.to_vec(),
        _ => vec![q[0], q[1], q[2].exp()],
    };
    KineticLaw::from_params(name, &p).expect("a known law")
}

/// d(parameter)/d(free parameter), to carry a covariance from the free parameters.
fn free_jacobian(law: &KineticLaw) -> Vec<f64> {
    let p = law.params();
    match law {
        KineticLaw::Linear { .. } => vec![1.0, 1.0],
        _ => vec![1.0, 1.0, p[2]],
    }
}

/// The equation-error start: the law that best fits the reconstructed friction
/// coefficient against the slip speed, its speed constant from a grid over the speeds
/// reached (the other two enter linearly: variable projection).
pub fn equation_error(p: &Processed, ev: &[Event], name: &str) -> Option<KineticLaw> {
    let guard = ((0.05 * p.rig.period() / p.dt).round() as usize).max(1);
    let mut v = Vec::new();
    let mut mu = Vec::new();
    for e in ev {
        if e.slip_end > e.slip_start + 2 * guard {
            for i in e.slip_start + guard..=e.slip_end - guard {
                if p.v[i].is_finite() && p.mu[i].is_finite() {
                    v.push(p.v[i]);
                    mu.push(p.mu[i]);
                }
            }
        }
    }
    if v.len() < 10 {
        return None;
    }
    let lo = quantile(&v, 0.05).max(1e-12);
    let hi = quantile(&v, 0.95).max(lo * 1.01);
    let fit2 = |basis: &dyn Fn(f64) -> f64| -> Option<(f64, f64, f64)> {
        let a = DMatrix::from_fn(v.len(), 2, |i, j| if j == 0 { 1.0 } else { basis(v[i]) });
        if a.iter().any(|x| !x.is_finite()) {
            return None;
        }
        let y = DVector::from_column_slice(&mu);
        let c = a.clone().svd(true, true).solve(&y, 1e-12).ok()?;
        let r = &y - &a * &c;
        Some((c[0], c[1], r.norm_squared()))
    };
    let grid = |from: f64, to: f64| (0..48).map(move |k| from * (to / from).powf(k as f64 / 47.0));
    let best =
        |make: &dyn Fn(f64, f64, f64) -> KineticLaw, basis: &dyn Fn(f64, f64) -> f64, from: f64, to: f64| {
            grid(from, to)
                .filter_map(|s| fit2(&|u| basis(u, s)).map(|(c0, c1, sse)| (make(c0, c1, s), sse)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|b| b.0)
        };
    match name {
        "linear" => fit2(&|u| u).map(|(c0, c1, _)| KineticLaw::Linear { mu_k: c0, gamma: -c1 }),
        "stribeck" => best(
            &|c0, c1, s| KineticLaw::Stribeck { mu_c: c0, dmu: c1, v_s: s },
            &|u, s| (-u / s).exp(),
            lo / 10.0,
            hi * 10.0,
        ),
        "rate" => best(
            &|c0, c1, s| KineticLaw::Rate { mu_r: c0, b: -c1, v_c: s },
            &|u, s| (u / s).ln_1p(),
            lo / 100.0,
            hi * 10.0,
        ),
        _ => None,
    }
}

/// The normal matrix of a fit with one offset a slip: the law's block `ll`, its coupling
/// `lk` to each offset, and the offsets' block, diagonal `dk` plus `c` everywhere (the
/// pin of their mean). Solved through the Schur complement of the offsets' block, whose
/// inverse is the diagonal's corrected by Sherman-Morrison: linear in the number of
/// slips instead of cubic.
struct Arrow {
    ll: DMatrix<f64>,
    lk: DMatrix<f64>,
    dk: Vec<f64>,
    c: f64,
}

impl Arrow {
    /// Marquardt's damping: `lambda` times the diagonal added to it.
    fn damped(&self, lambda: f64) -> Arrow {
        let mut a = Arrow { ll: self.ll.clone(), lk: self.lk.clone(), dk: self.dk.clone(), c: self.c };
        for i in 0..a.ll.nrows() {
            a.ll[(i, i)] += lambda * self.ll[(i, i)].max(1e-300);
        }
        for (d, d0) in a.dk.iter_mut().zip(&self.dk) {
            *d += lambda * (d0 + self.c).max(1e-300);
        }
        a
    }
    /// `B^-1 x` for the offsets' block B = diag(dk) + c 1 1'.
    fn offsets_solve(&self, x: &[f64]) -> Vec<f64> {
        let dx: Vec<f64> = x.iter().zip(&self.dk).map(|(x, d)| x / d).collect();
        let s1: f64 = self.dk.iter().map(|d| 1.0 / d).sum();
        let sx: f64 = dx.iter().sum();
        let k = self.c * sx / (1.0 + self.c * s1);
        dx.iter().zip(&self.dk).map(|(v, d)| v - k / d).collect()
    }
    fn solve(&self, g: &[f64]) -> Option<Vec<f64>> {
        let nl = self.ll.nrows();
        if self.dk.iter().any(|d| !(*d > 0.0)) {
            return None;
        }
        let (gl, gk) = g.split_at(nl);
        let bg = self.offsets_solve(gk);
        let mut s = self.ll.clone();
        let mut rhs = DVector::from_column_slice(gl);
        for c in 0..nl {
            let col: Vec<f64> = (0..self.dk.len()).map(|k| self.lk[(c, k)]).collect();
            let bc = self.offsets_solve(&col);
            for d in 0..nl {
                s[(d, c)] -= (0..self.dk.len()).map(|k| self.lk[(d, k)] * bc[k]).sum::<f64>();
            }
            rhs[c] -= (0..self.dk.len()).map(|k| self.lk[(c, k)] * bg[k]).sum::<f64>();
        }
        let hl = s.lu().solve(&rhs)?;
        let rk: Vec<f64> = (0..self.dk.len())
            .map(|k| gk[k] - (0..nl).map(|c| self.lk[(c, k)] * hl[c]).sum::<f64>())
            .collect();
        let hk = self.offsets_solve(&rk);
        Some(hl.iter().copied().chain(hk).collect())
    }
}

/// The output-error fit of one law form, from `start`: Levenberg-Marquardt on the slip
/// windows' force residuals, reweighted (Huber, c = 1.345 robust standard deviations)
/// a few times so that impulsive noise left by the spike filter does not pull the fit.
/// Each slip has its own offset of the law's level (the track's patches differ in
/// kinetic friction as in static): the law's shape is what all slips share. The offsets
/// are held to a zero mean by one more residual, so the law's level is their mean.
pub fn output_error(p: &Processed, ev: &[Event], start: &KineticLaw) -> Option<LawFit> {
    let name = start.name();
    let ws = windows(p, ev);
    let settings = Settings::new().with_rtol(1e-8).ok()?;
    let e = ws.len();
    let n: usize = ws.iter().map(|w| w.end - w.start + 1).sum();
    let meas: Vec<f64> = ws.iter().flat_map(|w| p.clean[w.start..=w.end].iter().copied()).collect();
    let owner: Vec<usize> =
        ws.iter().enumerate().flat_map(|(k, w)| std::iter::repeat_n(k, w.end - w.start + 1)).collect();
    let q0 = to_free(start);
    let nl = q0.len();
    let pin = (n as f64).sqrt() / e as f64;
    // Residuals of the slips (simulated less measured) and the offsets' mean, pinned.
    let residuals = |q: &[f64]| -> Vec<f64> {
        let law = from_free(name, &q[..nl]);
        let sims: Vec<Vec<f64>> = ws
            .par_iter()
            .enumerate()
            .map(|(k, w)| slip_run(p, &law.shifted(q[nl + k]), w, &settings).0)
            .collect();
        let mut r: Vec<f64> = sims.iter().flatten().zip(&meas).map(|(s, m)| s - m).collect();
        r.push(pin * q[nl..].iter().sum::<f64>());
        r
    };
    let mut q: Vec<f64> = q0.iter().copied().chain(std::iter::repeat_n(0.0, e)).collect();
    let np = q.len();
    // The Jacobian: a column for each law parameter; the offsets' columns all from one
    // run, since each offset moves only its own slip (so each row has one of them).
    // Held sparse: the law's columns row by row, and each row's own offset's entry.
    let jacobian = |q: &[f64], r0: &[f64]| -> (Vec<f64>, Vec<f64>) {
        let mut law = vec![0.0; n * nl];
        for c in 0..nl {
            let h = 1e-6 * q[c].abs().max(1e-3);
            let mut qq = q.to_vec();
            qq[c] += h;
            for (i, v) in residuals(&qq).iter().zip(r0).take(n).map(|(a, b)| (a - b) / h).enumerate() {
                law[i * nl + c] = v;
            }
        }
        let h = 1e-6;
        let mut qq = q.to_vec();
        for v in qq[nl..].iter_mut() {
            *v += h;
        }
        let own = residuals(&qq).iter().zip(r0).take(n).map(|(a, b)| (a - b) / h).collect();
        (law, own)
    };
    // J'WJ and J'Wr from the sparse Jacobian, the pin's row included: an arrow matrix
    // (the law's block, its coupling to each offset, a diagonal plus the pin's rank one).
    let normal = |jac: &(Vec<f64>, Vec<f64>), r: &[f64], w: &[f64]| -> (Arrow, Vec<f64>) {
        let (law, own) = jac;
        let mut a = Arrow {
            ll: DMatrix::zeros(nl, nl),
            lk: DMatrix::zeros(nl, e),
            dk: vec![0.0; e],
            c: w[n] * pin * pin,
        };
        let mut g = vec![0.0; np];
        for i in 0..n {
            let row = &law[i * nl..(i + 1) * nl];
            let k = owner[i];
            for c in 0..nl {
                for d in 0..nl {
                    a.ll[(c, d)] += w[i] * row[c] * row[d];
                }
                a.lk[(c, k)] += w[i] * row[c] * own[i];
                g[c] += w[i] * row[c] * r[i];
            }
            a.dk[k] += w[i] * own[i] * own[i];
            g[nl + k] += w[i] * own[i] * r[i];
        }
        for gj in g[nl..].iter_mut() {
            *gj += w[n] * pin * r[n];
        }
        (a, g)
    };
    let mut weights = vec![1.0; n + 1];
    let mut converged = false;
    let mut iterations = 0;
    let cost = |r: &[f64], w: &[f64]| r.iter().zip(w).map(|(r, w)| w * r * r).sum::<f64>();
    let mut r = residuals(&q);
    if r.iter().any(|v| !v.is_finite()) {
        return None;
    }
    for _round in 0..4 {
        let mut lambda = 1e-3;
        let mut c = cost(&r, &weights);
        let mut done = false;
        for _ in 0..2000 {
            iterations += 1;
            let (jtj, g) = normal(&jacobian(&q, &r), &r, &weights);
            let minus_g: Vec<f64> = g.iter().map(|v| -v).collect();
            // Converged when a step moves every parameter by less than a thousandth of
            // its standard error (the cost's flat directions included), not when the
            // cost merely stops falling fast.
            let var = c / (n as f64 - np as f64).max(1.0);
            let se: Vec<f64> = (0..np)
                .map(|j| {
                    let mut unit = vec![0.0; np];
                    unit[j] = 1.0;
                    match j < nl {
                        true => jtj.solve(&unit).map_or(f64::INFINITY, |x| (var * x[j]).max(0.0).sqrt()),
                        false => (var / jtj.dk[j - nl]).sqrt(),
                    }
                })
                .collect();
            let mut improved = false;
            for _ in 0..12 {
                let Some(h) = jtj.damped(lambda).solve(&minus_g) else { break };
                let trial: Vec<f64> = q.iter().zip(&h).map(|(a, b)| a + b).collect();
                let rt = residuals(&trial);
                let ct = cost(&rt, &weights);
                if ct.is_finite() && ct < c {
                    done = h.iter().zip(&se).all(|(h, se)| h.abs() < 1e-3 * se);
                    q = trial;
                    r = rt;
                    c = ct;
                    crate::solver::progress::record(crate::solver::progress::Step {
                        iteration: iterations as u64,
                        cost_per_sample: c / n.max(1) as f64,
                    });
                    lambda = (lambda / 3.0).max(1e-12);
                    improved = true;
                    break;
                }
                lambda *= 4.0;
            }
            if !improved || done {
                done = true;
                break;
            }
        }
        converged = done;
        // Huber weights from the residuals' robust scale (the pin keeps weight 1).
        let mut a: Vec<f64> = r[..n].iter().map(|v| v.abs()).collect();
        let s = (1.4826 * median(&mut a)).max(1e-15);
        let k = 1.345 * s;
        let mut new: Vec<f64> = r[..n].iter().map(|v| if v.abs() <= k { 1.0 } else { k / v.abs() }).collect();
        new.push(1.0);
        let change = new.iter().zip(&weights).map(|(a, b)| (a - b).abs()).fold(0.0f64, f64::max);
        weights = new;
        if change < 1e-3 {
            break;
        }
    }
    let law = from_free(name, &q[..nl]);
    let offsets = q[nl..].to_vec();
    let jac = jacobian(&q, &r);
    let c = cost(&r, &weights);
    // Cluster-robust covariance of the law's parameters: the law's rows of the bread
    // (J'WJ)^-1 applied to each slip's score.
    let (a, _) = normal(&jac, &r, &weights);
    let rows: Vec<Vec<f64>> = (0..nl)
        .map(|l| {
            let mut unit = vec![0.0; np];
            unit[l] = 1.0;
            a.solve(&unit)
        })
        .collect::<Option<_>>()?;
    let mut cov_free = DMatrix::<f64>::zeros(nl, nl);
    let mut off = 0;
    for (k, w) in ws.iter().enumerate() {
        let len = w.end - w.start + 1;
        let mut score = vec![0.0; nl + 1];
        for i in off..off + len {
            for (sc, j) in score.iter_mut().zip(&jac.0[i * nl..(i + 1) * nl]) {
                *sc += weights[i] * j * r[i];
            }
            score[nl] += weights[i] * jac.1[i] * r[i];
        }
        let u: Vec<f64> = rows
            .iter()
            .map(|b| (0..nl).map(|c| b[c] * score[c]).sum::<f64>() + b[nl + k] * score[nl])
            .collect();
        for x in 0..nl {
            for y in 0..nl {
                cov_free[(x, y)] += u[x] * u[y];
            }
        }
        off += len;
    }
    let clusters = e as f64;
    cov_free *= clusters / (clusters - nl as f64).max(1.0);
    let dj = free_jacobian(&law);
    let cov = DMatrix::from_fn(nl, nl, |a, b| cov_free[(a, b)] * dj[a] * dj[b]);
    let rho = crate::stats::lag_one(&r[..n]);
    let n_eff = crate::stats::effective(n, rho.max(0.0)).max(np as f64 + 1.0);
    let bic = n_eff * (c / n as f64).ln() + nl as f64 * n_eff.ln();
    let rms = (r[..n].iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    Some(LawFit { law, cov, cost: c, n, n_eff, bic, converged, iterations, rms, offsets })
}

/// Each law form fitted and the one the data choose by BIC, first; forms that could not
/// be fitted are left out. Each form starts from its equation-error fit and, the
/// curved forms, also from the straight line the linear fit found (their limit of a
/// large speed constant), so that a form is not judged by a poor local optimum.
pub fn fit_laws(p: &Processed, ev_all: &[Event]) -> Vec<LawFit> {
    // The law is what all slips share: a few hundred of them, spread evenly over the
    // recording, determine it as well as thousands would.
    let step = ev_all.len().div_ceil(MAX_FIT_SLIPS).max(1);
    let used: Vec<usize> = (0..ev_all.len()).step_by(step).collect();
    let ev_used: Vec<Event> = used.iter().map(|&k| ev_all[k].clone()).collect();
    let ev = &ev_used[..];
    let linear = equation_error(p, ev, "linear").and_then(|s| output_error(p, ev, &s));
    let (_, hi) = speeds_reached(p, ev);
    let mut fits: Vec<LawFit> = linear.iter().cloned().collect();
    for name in ["stribeck", "rate"] {
        let mut starts: Vec<KineticLaw> = equation_error(p, ev, name).into_iter().collect();
        if let Some(KineticLaw::Linear { mu_k, gamma }) = linear.as_ref().map(|l| l.law.clone()) {
            let s = 10.0 * hi.max(1e-12);
            starts.push(match name {
                "stribeck" => KineticLaw::Stribeck { mu_c: mu_k - gamma * s, dmu: gamma * s, v_s: s },
                _ => KineticLaw::Rate { mu_r: mu_k, b: gamma * s, v_c: s },
            });
        }
        let best =
            starts.iter().filter_map(|s| output_error(p, ev, s)).min_by(|a, b| a.cost.total_cmp(&b.cost));
        fits.extend(best);
    }
    // A fit worse than a constant force over the slips has failed; the forms are
    // compared on one count of independent samples.
    let meas: Vec<f64> =
        windows(p, ev).iter().flat_map(|w| p.clean[w.start..=w.end].iter().copied()).collect();
    let sd = Spread::of(&meas).sd;
    // A law that at some speed from rest to the fastest reached lies outside the forces
    // the recording reached is no friction law of it (the slider could not have broken
    // away, or would be pushed by its friction).
    let top = p.f.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let plausible =
        |law: &KineticLaw| (0..=20).map(|k| hi * k as f64 / 20.0).all(|u| (0.0..=top).contains(&law.eval(u)));
    fits.retain(|f| f.rms.is_finite() && f.rms < sd && plausible(&f.law));
    let n_eff = fits.iter().map(|f| f.n_eff).fold(f64::INFINITY, f64::min);
    for f in fits.iter_mut() {
        f.n_eff = n_eff;
        f.bic = n_eff * (f.cost / f.n as f64).ln() + f.law.params().len() as f64 * n_eff.ln();
    }
    fits.sort_by(|a, b| a.bic.total_cmp(&b.bic));
    for f in fits.iter_mut() {
        let mut all = vec![f64::NAN; ev_all.len()];
        for (k, d) in used.iter().zip(&f.offsets) {
            all[*k] = *d;
        }
        f.offsets = all;
    }
    fits
}

/// Slips a kinetic law is fitted on at most.
pub const MAX_FIT_SLIPS: usize = 300;

/// The simulated slips of a recording under `law`, each from its measured start:
/// (window start, simulated force, simulated speed) per event.
/// `offsets`: each slip's offset of the law's level (from its fit), or none.
pub fn replay(
    p: &Processed,
    ev: &[Event],
    law: &KineticLaw,
    offsets: Option<&[f64]>,
) -> Vec<(usize, Vec<f64>, Vec<f64>)> {
    let settings = Settings::new().with_rtol(1e-8).expect("a valid tolerance");
    windows(p, ev)
        .par_iter()
        .enumerate()
        .map(|(k, w)| {
            let d = offsets.and_then(|o| o.get(k)).copied().filter(|d| d.is_finite()).unwrap_or(0.0);
            let (f, v) = slip_run(p, &law.shifted(d), w, &settings);
            (w.start, f, v)
        })
        .collect()
}

/// The errors of a law on a recording's slips: NRMSE of the slider's position and speed
/// (the position from the force: `x = V t - (N/k) f`), and the RMS of the friction
/// coefficient about the law at the measured speeds, over the slips.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SlipErrors {
    pub nrmse_x: f64,
    pub nrmse_v: f64,
    pub friction_rmse: f64,
    /// Median of the simulated arrest's force less the measured, over N.
    pub arrest_bias: f64,
}

pub fn slip_errors(p: &Processed, ev: &[Event], law: &KineticLaw, offsets: Option<&[f64]>) -> SlipErrors {
    let runs = replay(p, ev, law, offsets);
    let c = p.rig.compliance();
    let (mut xm, mut xs, mut vm, mut vs, mut fr) = (vec![], vec![], vec![], vec![], vec![]);
    let mut arrests = Vec::new();
    for ((start, f, v), e) in runs.iter().zip(ev) {
        for (k, (fs, vsim)) in f.iter().zip(v).enumerate() {
            let i = start + k;
            let t = (i - start) as f64 * p.dt;
            xm.push(p.rig.v_drive * t - c * p.clean[i]);
            xs.push(p.rig.v_drive * t - c * fs);
            vm.push(p.v[i]);
            vs.push(*vsim);
        }
        let d = offsets.and_then(|o| o.get(arrests.len())).copied().filter(|d| d.is_finite()).unwrap_or(0.0);
        for i in e.slip_start..=e.slip_end {
            fr.push(p.mu[i] - law.eval(p.v[i].max(0.0)) - d);
        }
        if let Some(min) = f.iter().copied().filter(|x| x.is_finite()).reduce(f64::min) {
            arrests.push(min - e.f_a);
        }
    }
    let nrmse = |m: &[f64], s: &[f64]| {
        let mean = m.iter().sum::<f64>() / m.len() as f64;
        let var = m.iter().map(|v| (v - mean).powi(2)).sum::<f64>();
        (m.iter().zip(s).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / var).sqrt()
    };
    // Position is compared as the change within each slip, not across: subtract each
    // window's start.
    SlipErrors {
        nrmse_x: nrmse(&xm, &xs),
        nrmse_v: nrmse(&vm, &vs),
        friction_rmse: (fr.iter().map(|v| v * v).sum::<f64>() / fr.len().max(1) as f64).sqrt(),
        arrest_bias: quantile(&arrests, 0.5),
    }
}

/// The speeds the slips reached: 5 % and 95 % quantiles of the slip speed [m/s].
pub fn speeds_reached(p: &Processed, ev: &[Event]) -> (f64, f64) {
    let v: Vec<f64> = ev.iter().flat_map(|e| p.v[e.slip_start..=e.slip_end].iter().copied()).collect();
    (quantile(&v, 0.05).max(0.0), quantile(&v, 0.95))
}

/// The kinetic law's 95 % band over the speeds reached: at each of `n` speeds from `lo`
/// to `hi`, the law and 1.96 standard errors of it (delta method on the covariance).
pub fn band(fit: &LawFit, lo: f64, hi: f64, n: usize) -> Vec<(f64, f64, f64)> {
    let p0 = fit.law.params();
    let name = fit.law.name();
    (0..n)
        .map(|k| {
            let u = lo + (hi - lo) * k as f64 / (n - 1).max(1) as f64;
            let g: Vec<f64> = (0..p0.len())
                .map(|j| {
                    let h = 1e-7 * p0[j].abs().max(1e-9);
                    let mut pp = p0.clone();
                    pp[j] += h;
                    (KineticLaw::from_params(name, &pp).expect("law").eval(u) - fit.law.eval(u)) / h
                })
                .collect();
            let var: f64 = (0..g.len())
                .flat_map(|a| (0..g.len()).map(move |b| (a, b)))
                .map(|(a, b)| g[a] * fit.cov[(a, b)] * g[b])
                .sum();
            (u, fit.law.eval(u), 1.96 * var.max(0.0).sqrt())
        })
        .collect()
}

/// Processed recordings of the rig file, with a clear error when none can be read.
pub fn load(paths: &[std::path::PathBuf], rig: &SliderRigFile) -> Result<Vec<Processed>> {
    paths
        .iter()
        .map(|path| {
            let rec = crate::io::slider::load_slider_recording(path, rig)?;
            process(&rec, rig)
        })
        .collect()
}
