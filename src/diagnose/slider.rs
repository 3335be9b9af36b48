//! What the slider's base model (a kinetic law and a scattered static friction) lacks,
//! read from the sequence of stick-slip events:
//!
//! - **aging**, the static friction growing with the time of stick,
//!   `mu_s(t) = mu_s + beta ln(1 + t / tau)`. Within one recording a long stick and a high
//!   breakaway go together whatever the surfaces do, since the force climbs at k V / N
//!   until it breaks away: a regression of breakaway on stick time finds "aging" on a
//!   track with none. The fit here is the likelihood of the breakaways given where
//!   each stick phase began (its arrest), with the stick time a function of the
//!   breakaway (`t = (f_b - f_a) / (k V / N)`) and the Jacobian of that map: it is zero
//!   in expectation on a track whose scatter is independent of the arrest level.
//! - **creep** before slip: the force's rise flattens before the breakaway, the slider
//!   taking up part of the drive. The late slope of each stick phase (clear of the
//!   low-pass's rounding of the peak) against its early slope.
//! - **a position-dependent static friction** (a track with a pattern): neighbouring
//!   breakaways alike, the lag-one correlation of what the static model leaves.
//!
//! An effect is found at p < 0.01; the one the simulator can add (aging) is added and
//! the breakaways' error given before and after.

use crate::identify::slider::{slope, Event, Processed};
use crate::stats;

/// Significance at which an effect counts as found.
pub const ALPHA: f64 = 0.01;

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct AgingFit {
    pub mu_s: f64,
    pub beta: f64,
    pub se_beta: f64,
    pub tau: f64,
    /// Likelihood-ratio statistic against no aging, its p-value (chi-square, 2 dof: beta
    /// and tau), with the breakaways' lag-one correlation discounted.
    pub lr: f64,
    pub p_value: f64,
    pub found: bool,
    /// RMS of the breakaways about the model without aging and with it, over N.
    pub rms_before: f64,
    pub rms_after: f64,
    pub n: usize,
}

/// The stick phases as (stick time from the force's rise, breakaway, arrest before,
/// the breakaway before).
fn sticks(ev: &[Event], rate: f64) -> Vec<(f64, f64, f64, f64)> {
    ev.windows(2)
        .filter_map(|w| {
            let (fa, fb) = (w[0].f_a, w[1].f_b);
            let t = (fb - fa) / rate;
            (t > 0.0).then_some((t, fb, fa, w[0].f_b))
        })
        .collect()
}

/// Log-likelihood of the breakaways under aging (beta, tau), profiled over the level and
/// the scatter; NaN where the map from breakaway to scatter is not one to one. Also
/// the level and the scatter's variance.
fn loglik(s: &[(f64, f64, f64, f64)], rate: f64, beta: f64, tau: f64) -> (f64, f64, f64) {
    let n = s.len() as f64;
    let y: Vec<f64> = s.iter().map(|(t, fb, ..)| fb - beta * (t / tau).ln_1p()).collect();
    let mu_s = y.iter().sum::<f64>() / n;
    let var = y.iter().map(|y| (y - mu_s).powi(2)).sum::<f64>() / n;
    let mut jac = 0.0;
    for (t, ..) in s {
        let j = 1.0 - beta / (rate * (tau + t));
        if j <= 0.0 {
            return (f64::NAN, mu_s, var);
        }
        jac += j.ln();
    }
    (-0.5 * n * var.max(1e-300).ln() - 0.5 * n + jac, mu_s, var)
}

pub fn aging(ev: &[Event], p: &Processed) -> Option<AgingFit> {
    let rate = p.rig.loading_rate();
    let s = sticks(ev, rate);
    if s.len() < 8 {
        return None;
    }
    let n = s.len();
    let t_max = s.iter().map(|x| x.0).fold(0.0f64, f64::max);
    let (l0, _, var0) = loglik(&s, rate, 0.0, 1.0);
    let var0 = var0.max(0.0);
    let mut best = (l0, 0.0, t_max, var0.sqrt());
    for kt in 0..25 {
        let tau = p.dt * (t_max / p.dt).max(1.0).powf(kt as f64 / 24.0);
        let bmax = s.iter().map(|(t, ..)| rate * (tau + t)).fold(f64::INFINITY, f64::min);
        let spread = s.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max)
            - s.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
        let (lo, hi) = (-spread.max(1e-9), 0.999 * bmax);
        let f = |b: f64| loglik(&s, rate, b, tau).0;
        // A grid over beta, then golden-section refinement about its best.
        let grid: Vec<f64> = (0..=200).map(|k| lo + (hi - lo) * k as f64 / 200.0).collect();
        let (mut a, mut c) = (lo, hi);
        if let Some(k) = (0..grid.len())
            .filter(|&k| f(grid[k]).is_finite())
            .max_by(|&x, &y| f(grid[x]).total_cmp(&f(grid[y])))
        {
            a = grid[k.saturating_sub(1)];
            c = grid[(k + 1).min(grid.len() - 1)];
        }
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..60 {
            let (x1, x2) = (c - g * (c - a), a + g * (c - a));
            if f(x1) >= f(x2) || f(x2).is_nan() {
                c = x2;
            } else {
                a = x1;
            }
        }
        let b = 0.5 * (a + c);
        let l = f(b);
        if l.is_finite() && l > best.0 {
            best = (l, b, tau, 0.0);
        }
    }
    let (l1, beta, tau, _) = best;
    let (_, mu_s, var1) = loglik(&s, rate, beta, tau);
    let h = 1e-4 * beta.abs().max(1e-6);
    let curv = (loglik(&s, rate, beta + h, tau).0 - 2.0 * l1 + loglik(&s, rate, beta - h, tau).0) / (h * h);
    let se_beta = if curv < 0.0 { (-1.0 / curv).sqrt() } else { f64::INFINITY };
    let resid: Vec<f64> = s.iter().map(|(t, fb, ..)| fb - mu_s - beta * (t / tau).ln_1p()).collect();
    let rho = stats::lag_one(&resid).max(0.0);
    let lr = (2.0 * (l1 - l0)).max(0.0) * (1.0 - rho) / (1.0 + rho);
    let p_value = stats::chi2_sf(lr, 2.0);
    Some(AgingFit {
        mu_s,
        beta,
        se_beta,
        tau,
        lr,
        p_value,
        found: p_value < ALPHA && beta > 0.0,
        rms_before: var0.sqrt(),
        rms_after: var1.sqrt(),
        n,
    })
}

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CreepTest {
    /// Mean fraction of the drive speed the slider takes up late in stick, and its
    /// standard error over the stick phases.
    pub fraction: f64,
    pub se: f64,
    pub z: f64,
    pub found: bool,
    pub n: usize,
}

pub fn creep(ev: &[Event], p: &Processed) -> Option<CreepTest> {
    // The low-pass rounds the peak over about one period of its cutoff: stay two clear.
    let guard = (2.0 / (p.cutoff * p.dt)).ceil() as usize;
    let mut c = Vec::new();
    for w in ev.windows(2) {
        let (a, b) = (w[0].arrest, w[1].breakaway);
        let len = b.saturating_sub(a);
        if len < 8 * guard.max(4) {
            continue;
        }
        let early = slope(&p.f[a + len / 8..=a + len / 2], p.dt);
        let late = slope(&p.f[b - guard - len / 4..=b - guard], p.dt);
        if early > 0.0 {
            c.push(1.0 - late / early);
        }
    }
    if c.len() < 5 {
        return None;
    }
    let n = c.len();
    let mean = c.iter().sum::<f64>() / n as f64;
    let sd = (c.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let se = sd / (n as f64).sqrt();
    let z = mean / se;
    Some(CreepTest { fraction: mean, se, z, found: stats::normal_sf(z) < ALPHA, n })
}

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TrackTest {
    /// Lag-one correlation of the breakaways' residual, z = rho sqrt(n).
    pub lag_one: f64,
    pub z: f64,
    pub found: bool,
    pub n: usize,
}

/// Neighbouring breakaways alike beyond chance, after the static model (with aging
/// where it is found).
pub fn track(ev: &[Event], p: &Processed, aging: Option<&AgingFit>) -> Option<TrackTest> {
    let rate = p.rig.loading_rate();
    let s = sticks(ev, rate);
    if s.len() < 8 {
        return None;
    }
    let r: Vec<f64> = match aging.filter(|a| a.found) {
        Some(a) => s.iter().map(|(t, fb, ..)| fb - a.mu_s - a.beta * (t / a.tau).ln_1p()).collect(),
        None => s.iter().map(|x| x.1).collect(),
    };
    let n = r.len();
    let rho = stats::lag_one(&r);
    let z = rho * (n as f64).sqrt();
    Some(TrackTest { lag_one: rho, z, found: 2.0 * stats::normal_sf(z.abs()) < ALPHA, n })
}
