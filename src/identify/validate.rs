//! Validation by simulation: the model run against the measurement.
//!
//! Stick-slip in this rig is irregular, so one long simulated trajectory drifts away
//! from the measured one whatever the model. Two measures are reported: the long
//! overlay, and a short-horizon error that restarts the simulation from the measured
//! state at the start of each stick phase and scores the next cycle only.
//!
//! `nrmse = ||y - y_sim|| / ||y - mean(y)||` and `fit = 100 (1 - nrmse)` % (MATLAB's
//! `compare`), over all samples scored: x against the measured (unfiltered) x, v against
//! the filtered derivative (no velocity is measured).

use super::reconstruct::Signals;
use crate::model::{BeltModel, Initial};
use crate::sim::{self, BeltRun, BeltTrajectory, Settings};

/// Cycle statistics of a run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Cycles {
    /// Fraction of the time stuck.
    pub stick_fraction: f64,
    /// Mean time from one stick start to the next [s].
    pub period: f64,
    /// Mean peak-to-peak block displacement per cycle [m].
    pub amplitude: f64,
    pub count: usize,
}

/// Cycle statistics from stick phases (sample ranges) of a displacement record.
pub fn cycles(x: &[f64], sticks: &[(usize, usize)], dt: f64) -> Cycles {
    let stick_fraction = stick_fraction(sticks, x.len());
    let starts: Vec<usize> = sticks.iter().map(|s| s.0).collect();
    let count = starts.len().saturating_sub(1);
    if count == 0 {
        return Cycles { stick_fraction, ..Default::default() };
    }
    let period = (starts[count] - starts[0]) as f64 * dt / count as f64;
    let amplitude = starts
        .windows(2)
        .map(|w| {
            let seg = &x[w[0]..w[1]];
            seg.iter().cloned().fold(f64::MIN, f64::max) - seg.iter().cloned().fold(f64::MAX, f64::min)
        })
        .sum::<f64>()
        / count as f64;
    Cycles { stick_fraction, period, amplitude, count }
}

/// Stick phases of a simulated run (its mode column).
pub fn sim_sticks(mode: &[i8]) -> Vec<(usize, usize)> {
    super::reconstruct::runs(mode.len(), 1, |i| mode[i] == 0)
}

/// Fraction of `n` samples inside the stick phases `sticks`.
pub fn stick_fraction(sticks: &[(usize, usize)], n: usize) -> f64 {
    sticks.iter().map(|(s, e)| e - s).sum::<usize>() as f64 / n.max(1) as f64
}

/// Accumulates `||y - y_sim||^2` and the spread of y for an NRMSE over many pieces.
#[derive(Clone, Debug, Default)]
pub struct Score {
    err2: f64,
    sum: f64,
    sum2: f64,
    n: usize,
}

impl Score {
    pub fn add(&mut self, y: f64, y_sim: f64) {
        self.err2 += (y - y_sim) * (y - y_sim);
        self.sum += y;
        self.sum2 += y * y;
        self.n += 1;
    }
    /// NaN with nothing scored: a validation whose runs all failed says nothing.
    pub fn nrmse(&self) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        let n = self.n as f64;
        let spread = self.sum2 - self.sum * self.sum / n;
        (self.err2 / spread.max(f64::MIN_POSITIVE)).sqrt()
    }
    pub fn fit_percent(&self) -> f64 {
        100.0 * (1.0 - self.nrmse())
    }
}

/// The validation of one model on one recording.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Validation {
    pub recording: String,
    pub nrmse_x: f64,
    pub nrmse_v: f64,
    pub fit_x: f64,
    pub fit_v: f64,
    /// The same over the long run from the first measured state.
    pub long_nrmse_x: f64,
    pub long_nrmse_v: f64,
    pub measured: Cycles,
    pub simulated: Cycles,
    /// Cycles scored by the short-horizon error, and runs the simulator could not finish
    /// (the model cannot run from that state: a finding, not a crash).
    pub horizons: usize,
    pub failed: usize,
    /// Why the first run that failed stopped (the time and the state there).
    pub failure: Option<String>,
    #[serde(skip)]
    pub long: BeltTrajectory,
    /// The short-horizon predictions, as (first sample, x, v) per cycle.
    #[serde(skip)]
    pub short: Vec<(usize, Vec<f64>, Vec<f64>)>,
}

/// Steps a period of the rig's fastest mode a validation run may take: the model the fit
/// ended at is run once, so ten times what a trial model of the fit is allowed.
const VALIDATION_STEPS: f64 = 30_000.0;

/// Simulate `model` against the recording `sig`.
pub fn validate(model: &BeltModel, sig: &Signals, settings: &Settings) -> Validation {
    let n = sig.t.len();
    let rate = 1.0 / sig.dt;
    let r = model.rig.r;
    // Every run starts at a stick start, from the state that the first half of that
    // stick phase implies (the block moves with the belt there, so x and y pin x, y and
    // w): a prediction from data before most of what it scores.
    let state_at = |(s0, e0): (usize, usize)| {
        crate::identify::shooting::estimate_state(model, sig, s0, s0 + (e0 - s0) / 2, settings)
    };
    let first = sig.sticks[0];
    let [x0, y0, w0] = state_at(first);
    let start = first.0;
    // Stuck: moving with the belt (a rippling one included).
    let belt = |i: usize| model.belt(sig.v_b, sig.t[i]).0;
    let initial = Initial { x: x0, v: belt(start), phi: y0 / r, w: w0, s: sig.s_dist[start], stuck_for: 0.0 };
    let run = BeltRun {
        v_b: sig.v_b,
        t0: sig.t[start],
        duration: sig.t[n - 1] - sig.t[start],
        rate: Some(rate),
        initial,
    };
    let mut failed = 0;
    let mut failure: Option<String> = None;
    let long = sim::simulate_belt(
        model,
        &run,
        &super::bounded(settings, &model.rig, run.duration, VALIDATION_STEPS),
        |_| {},
    )
    .unwrap_or_else(|e| {
        failed += 1;
        failure = Some(format!("the long run: {e}"));
        BeltTrajectory::default()
    });
    let (mut lx, mut lv) = (Score::default(), Score::default());
    for (k, i) in (start..n).enumerate().take(long.x.len()) {
        lx.add(sig.x_meas[i], long.x[k]);
        lv.add(sig.v[i], long.v[k]);
    }
    // Short horizons: from each stick start, through the cycle that follows.
    let (mut sx, mut sv) = (Score::default(), Score::default());
    let mut short = Vec::new();
    for w in sig.sticks.windows(2) {
        let (s0, s1) = (w[0].0, w[1].0);
        let [x0, y0, w0] = state_at(w[0]);
        let init = Initial { x: x0, v: belt(s0), phi: y0 / r, w: w0, s: sig.s_dist[s0], stuck_for: 0.0 };
        let run = BeltRun {
            v_b: sig.v_b,
            t0: sig.t[s0],
            duration: (s1 - s0) as f64 * sig.dt,
            rate: Some(rate),
            initial: init,
        };
        let tr = match sim::simulate_belt(
            model,
            &run,
            &super::bounded(settings, &model.rig, run.duration, VALIDATION_STEPS),
            |_| {},
        ) {
            Ok(tr) => tr,
            Err(e) => {
                failed += 1;
                failure.get_or_insert_with(|| format!("the cycle from t = {:.4} s: {e}", sig.t[s0]));
                continue;
            }
        };
        for (k, i) in (s0..s1).enumerate().take(tr.x.len()) {
            sx.add(sig.x_meas[i], tr.x[k]);
            sv.add(sig.v[i], tr.v[k]);
        }
        short.push((s0, tr.x, tr.v));
    }
    let measured = cycles(&sig.x[start..], &shift(&sig.sticks, start), sig.dt);
    let simulated = cycles(&long.x, &sim_sticks(&long.mode), sig.dt);
    Validation {
        recording: sig.name.clone(),
        nrmse_x: sx.nrmse(),
        nrmse_v: sv.nrmse(),
        fit_x: sx.fit_percent(),
        fit_v: sv.fit_percent(),
        long_nrmse_x: lx.nrmse(),
        long_nrmse_v: lv.nrmse(),
        measured,
        simulated,
        horizons: short.len(),
        failed,
        failure,
        long,
        short,
    }
}

fn shift(sticks: &[(usize, usize)], start: usize) -> Vec<(usize, usize)> {
    sticks.iter().filter(|s| s.0 >= start).map(|&(s, e)| (s - start, e - start)).collect()
}
