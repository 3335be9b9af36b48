//! The long-time behaviour of one operating point, judged from the run itself: the
//! run goes on chunk by chunk until its cycles repeat (a periodic attractor), its
//! oscillation decays towards steady sliding, or the time allowed is spent.
//!
//! A cycle runs from one maximum of the section coordinate q to the next (the block's
//! position x on the belt rig: in every periodic motion v has zero mean, so it crosses
//! zero downward once a cycle, at the maximum). A maximum is located on the cubic
//! Hermite interpolant of (q, q') between samples, exact to O(dt^4).

use super::{Rig, Trace};
use crate::error::SimError;

/// The long-time behaviour of an operating point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Regime {
    /// The oscillation decays: the system settles on steady sliding.
    SteadySliding,
    /// A periodic motion with stick phases.
    StickSlip,
    /// A periodic motion that never sticks.
    Oscillation,
    /// Not periodic and not decaying within the time allowed (quasi-periodic, chaotic,
    /// or a transient longer than the run).
    Other,
}

impl Regime {
    pub fn name(self) -> &'static str {
        match self {
            Regime::SteadySliding => "steady_sliding",
            Regime::StickSlip => "stick_slip",
            Regime::Oscillation => "oscillation",
            Regime::Other => "other",
        }
    }
}

/// The attractor reached: its regime and, over its last cycles, the half range of q
/// (`amplitude`), the mean cycle length, the cycles per period (`multiplicity`, 1 for
/// a simple cycle), the fraction of time stuck, and the time simulated to get there.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Attractor {
    pub regime: Regime,
    pub amplitude: f64,
    pub period: f64,
    pub multiplicity: usize,
    pub stick_fraction: f64,
    pub settled_after: f64,
    /// Steady sliding: the amplitude's ratio from one cycle to the next as it decayed.
    pub decay: Option<f64>,
}

/// One cycle: from a maximum of q to the next.
#[derive(Clone, Copy, Debug)]
struct Cycle {
    start: f64,
    length: f64,
    q_max: f64,
    q_min: f64,
    stuck: f64,
}

impl Cycle {
    fn amplitude(&self) -> f64 {
        0.5 * (self.q_max - self.q_min)
    }
}

/// How a point is settled.
#[derive(Clone, Copy, Debug)]
pub struct Settle {
    /// The longest run a point may take [s].
    pub t_max: f64,
    /// Relative agreement of a cycle with the one a period before, and of a decay's
    /// limit with zero, that counts as settled.
    pub tol: f64,
}

/// Most cycles kept for the tests of repetition and decay.
const KEEP: usize = 64;
/// Longest period (in cycles) looked for.
const MAX_MULTIPLICITY: usize = 4;
/// Consecutive amplitude ratios that a decay must show.
const DECAY_CYCLES: usize = 6;

/// Run `rig` from `start` until its long-time behaviour shows; the attractor and the
/// state it ended in (where the next point of a continuation starts).
pub fn settle<R: Rig>(rig: &R, start: &R::State, how: &Settle) -> Result<(Attractor, R::State), SimError> {
    let scale = rig.q_scale();
    let mut chunk = 40.0 * rig.time_scale();
    let mut state = start.clone();
    let mut cycles: Vec<Cycle> = Vec::new();
    // The last maximum (time, q) and the running minimum since, carried across chunks.
    let mut open: Option<(f64, f64)> = None;
    let mut q_min = f64::INFINITY;
    let mut stuck_intervals: Vec<(f64, f64)> = Vec::new();
    let mut elapsed = 0.0;
    let mut last: Option<Trace> = None;
    while elapsed < how.t_max {
        let len = chunk.min(how.t_max - elapsed);
        let (trace, end) = rig.run(&state, len)?;
        state = end;
        elapsed += len;
        stuck_intervals.extend(trace.stuck.iter().copied());
        let found = cycles_of(&trace, &mut open, &mut q_min, &stuck_intervals);
        let n_new = found.len();
        cycles.extend(found);
        if cycles.len() > KEEP {
            cycles.drain(..cycles.len() - KEEP);
        }
        // Stick intervals are needed back to the oldest cycle kept, or the open one.
        let oldest = cycles.first().map(|c| c.start).or(open.map(|o| o.0)).unwrap_or(f64::NEG_INFINITY);
        stuck_intervals.retain(|&(_, b)| b >= oldest);
        if let Some(mut a) = periodic(&cycles, how.tol, elapsed) {
            let t_now = trace.t.last().copied().unwrap_or(f64::NAN);
            let span = &cycles[cycles.len() - a.multiplicity..];
            if let Some((period, fraction)) = exact_stick(&stuck_intervals, span, t_now) {
                a.period = period;
                a.stick_fraction = fraction;
            }
            return Ok((a, state));
        }
        if let Some(a) = decayed(&cycles, &trace, scale, how.tol, elapsed) {
            return Ok((a, state));
        }
        // Long stick phases or slow cycles: longer chunks, so that each holds several.
        if n_new < 8 {
            chunk *= 2.0;
        }
        last = Some(trace);
    }
    let trace = last.unwrap_or_default();
    Ok((unsettled(&cycles, &trace, elapsed), state))
}

/// The cycles completed in `trace`: maxima where q' falls through zero, minima kept
/// in between, stick time from the stick intervals.
fn cycles_of(
    trace: &Trace,
    open: &mut Option<(f64, f64)>,
    q_min: &mut f64,
    stuck: &[(f64, f64)],
) -> Vec<Cycle> {
    let mut out = Vec::new();
    for i in 0..trace.t.len().saturating_sub(1) {
        let (t0, t1) = (trace.t[i], trace.t[i + 1]);
        let (q0, q1, d0, d1) = (trace.q[i], trace.q[i + 1], trace.q_rate[i], trace.q_rate[i + 1]);
        if d0 < 0.0 && d1 >= 0.0 {
            *q_min = q_min.min(hermite_extremum(t0, t1, q0, q1, d0, d1).1);
        }
        *q_min = q_min.min(q0);
        if d0 > 0.0 && d1 <= 0.0 {
            let (t, q) = hermite_extremum(t0, t1, q0, q1, d0, d1);
            if let Some((ts, qs)) = *open {
                out.push(Cycle {
                    start: ts,
                    length: t - ts,
                    q_max: qs,
                    q_min: q_min.min(q),
                    stuck: overlap(stuck, ts, t),
                });
            }
            *open = Some((t, q));
            *q_min = q;
        }
    }
    out
}

/// A stick-slip attractor's mean cycle length and stick fraction from its breakaways
/// (the ends of its stick phases, landed on exactly), not from the interpolated maxima:
/// over the breakaways of its last period `span` of cycles.
fn exact_stick(intervals: &[(f64, f64)], span: &[Cycle], t_now: f64) -> Option<(f64, f64)> {
    // Stick phases split at the ends of chunks are joined again.
    let mut merged: Vec<(f64, f64)> = Vec::new();
    for &(a, b) in intervals {
        match merged.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => merged.push((a, b)),
        }
    }
    if merged.last().is_some_and(|l| l.1 >= t_now) {
        merged.pop();
    }
    let (from, to) = (span.first()?.start, span.last().map(|c| c.start + c.length)?);
    let m = merged.iter().filter(|i| i.1 > from && i.1 <= to).count();
    if m == 0 || merged.len() < m + 1 {
        return None;
    }
    let n = merged.len();
    let total = merged[n - 1].1 - merged[n - 1 - m].1;
    let stuck: f64 = merged[n - m..].iter().map(|i| i.1 - i.0).sum();
    (total > 0.0).then(|| (total / span.len() as f64, stuck / total))
}

/// Stick time within [a, b].
fn overlap(intervals: &[(f64, f64)], a: f64, b: f64) -> f64 {
    intervals.iter().map(|&(s, e)| (e.min(b) - s.max(a)).max(0.0)).sum()
}

/// The extremum of the cubic Hermite interpolant through (t0, q0, d0), (t1, q1, d1)
/// where its derivative changes sign: its time and value.
fn hermite_extremum(t0: f64, t1: f64, q0: f64, q1: f64, d0: f64, d1: f64) -> (f64, f64) {
    let h = t1 - t0;
    // q(s) = h00 q0 + h10 h d0 + h01 q1 + h11 h d1, s in [0, 1]; q'(s) h = a s^2 + b s + c.
    let (m0, m1) = (h * d0, h * d1);
    let a = 6.0 * q0 + 3.0 * m0 - 6.0 * q1 + 3.0 * m1;
    let b = -6.0 * q0 - 4.0 * m0 + 6.0 * q1 - 2.0 * m1;
    let c = m0;
    let deriv = |s: f64| (a * s + b) * s + c;
    // Bisection on the sign change of the derivative: robust where the quadratic's
    // roots are close.
    let (mut lo, mut hi) = (0.0, 1.0);
    let f_lo = deriv(lo);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if (deriv(mid) > 0.0) == (f_lo > 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let s = 0.5 * (lo + hi);
    let (s2, s3) = (s * s, s * s * s);
    let q = (2.0 * s3 - 3.0 * s2 + 1.0) * q0
        + (s3 - 2.0 * s2 + s) * m0
        + (-2.0 * s3 + 3.0 * s2) * q1
        + (s3 - s2) * m1;
    (t0 + s * h, q)
}

/// A periodic attractor: for the smallest multiplicity p, each of the last 2p cycles
/// agrees with the one p before in its maximum, minimum and length.
fn periodic(cycles: &[Cycle], tol: f64, elapsed: f64) -> Option<Attractor> {
    for p in 1..=MAX_MULTIPLICITY {
        let n = cycles.len();
        if n < 3 * p {
            continue;
        }
        let last = &cycles[n - 2 * p..];
        let a = last.iter().map(Cycle::amplitude).fold(0.0, f64::max);
        if !(a > 0.0) {
            continue;
        }
        let repeats = (n - 2 * p..n).all(|i| {
            let (c, o) = (&cycles[i], &cycles[i - p]);
            (c.q_max - o.q_max).abs() <= tol * a
                && (c.q_min - o.q_min).abs() <= tol * a
                && (c.length - o.length).abs() <= tol * c.length
        });
        if repeats {
            return Some(summary(&cycles[n - p..], elapsed, p, None));
        }
    }
    None
}

/// Steady sliding: no stick in the last cycles and an amplitude that falls by a steady
/// ratio whose limit (Aitken's extrapolation) is zero; or no cycle at all and q' still
/// within `tol` of zero (an overdamped approach).
fn decayed(cycles: &[Cycle], trace: &Trace, scale: f64, tol: f64, elapsed: f64) -> Option<Attractor> {
    let n = cycles.len();
    let no_stick = |c: &[Cycle]| c.iter().all(|c| c.stuck == 0.0);
    if n > DECAY_CYCLES && no_stick(&cycles[n - DECAY_CYCLES - 1..]) {
        let a: Vec<f64> = cycles[n - DECAY_CYCLES - 1..].iter().map(Cycle::amplitude).collect();
        let ratios: Vec<f64> = a.windows(2).map(|w| w[1] / w[0]).collect();
        let falling = ratios.iter().all(|&r| r < 1.0 - tol);
        let (a2, a1, a0) = (a[a.len() - 3], a[a.len() - 2], a[a.len() - 1]);
        let den = a0 - 2.0 * a1 + a2;
        let limit = if den != 0.0 { a0 - (a0 - a1).powi(2) / den } else { a0 };
        let tiny = a0 <= tol * scale;
        if falling && (limit.abs() <= tol.sqrt() * a0 || tiny) {
            let mut at = summary(&cycles[n - 1..], elapsed, 1, Some(ratios[ratios.len() - 1]));
            at.regime = Regime::SteadySliding;
            at.amplitude = 0.0;
            return Some(at);
        }
    }
    let stuck_now = trace.stuck.iter().any(|&(a, b)| b > a);
    let half = trace.t.len() / 2;
    let rate = trace.q_rate[half..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let no_cycle_lately = cycles.last().is_none_or(|c| c.start + c.length < trace.t[half]);
    if !stuck_now && no_cycle_lately && trace.t.len() > 4 && rate <= tol * rig_rate_scale(trace, scale) {
        return Some(Attractor {
            regime: Regime::SteadySliding,
            amplitude: 0.0,
            period: f64::NAN,
            multiplicity: 1,
            stick_fraction: 0.0,
            settled_after: elapsed,
            decay: None,
        });
    }
    None
}

/// A rate scale for q': the scale of q over the trace's length.
fn rig_rate_scale(trace: &Trace, scale: f64) -> f64 {
    let span = trace.t.last().unwrap_or(&1.0) - trace.t.first().unwrap_or(&0.0);
    scale / span.max(f64::MIN_POSITIVE)
}

/// The statistics over `cycles` (one period of the attractor).
fn summary(cycles: &[Cycle], elapsed: f64, p: usize, decay: Option<f64>) -> Attractor {
    let q_max = cycles.iter().map(|c| c.q_max).fold(f64::NEG_INFINITY, f64::max);
    let q_min = cycles.iter().map(|c| c.q_min).fold(f64::INFINITY, f64::min);
    let length: f64 = cycles.iter().map(|c| c.length).sum();
    let stuck: f64 = cycles.iter().map(|c| c.stuck).sum();
    Attractor {
        regime: if stuck > 0.0 { Regime::StickSlip } else { Regime::Oscillation },
        amplitude: 0.5 * (q_max - q_min),
        period: length / cycles.len() as f64,
        multiplicity: p,
        stick_fraction: stuck / length,
        settled_after: elapsed,
        decay,
    }
}

/// Not settled: the statistics of the cycles kept (or of the last chunk without any).
fn unsettled(cycles: &[Cycle], trace: &Trace, elapsed: f64) -> Attractor {
    let mut a = if cycles.is_empty() {
        let q_max = trace.q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let q_min = trace.q.iter().copied().fold(f64::INFINITY, f64::min);
        Attractor {
            regime: Regime::Other,
            amplitude: 0.5 * (q_max - q_min),
            period: f64::NAN,
            multiplicity: 0,
            stick_fraction: f64::NAN,
            settled_after: elapsed,
            decay: None,
        }
    } else {
        summary(&cycles[cycles.len().saturating_sub(16)..], elapsed, 0, None)
    };
    a.regime = Regime::Other;
    a.multiplicity = 0;
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hermite_extremum_of_a_sine_converges_at_third_and_fourth_order() {
        // q = sin t, its maximum at pi/2 three tenths into the sample interval.
        let err = |per_period: f64| {
            let h = 2.0 * std::f64::consts::PI / per_period;
            let t0 = std::f64::consts::FRAC_PI_2 - 0.3 * h;
            let (t, q) = hermite_extremum(t0, t0 + h, t0.sin(), (t0 + h).sin(), t0.cos(), (t0 + h).cos());
            ((t - std::f64::consts::FRAC_PI_2).abs(), (q - 1.0).abs())
        };
        let ((t20, q20), (t40, q40), (t100, q100)) = (err(20.0), err(40.0), err(100.0));
        assert!(t20 / t40 > 7.0 && q20 / q40 > 14.0, "orders: t {} q {}", t20 / t40, q20 / q40);
        assert!(t100 < 3e-6 && q100 < 5e-8, "at 100 a period: t {t100:e}, q {q100:e}");
    }
}
