#![allow(dead_code)]
//! The closed-form stick-slip cycle of the spring-block slider with a linear weakening
//! law `mu_k - gamma v` (shared by the simulator's and the sweep's tests).
//!
//! In slip the extension `e = V t - x` obeys `m e'' - N gamma e' + k e = N (mu_k - gamma V)`,
//! an oscillator with negative damping about `e* = N (mu_k - gamma V) / k`; from the
//! breakaway (`e = N mu_s / k`, `e' = V`) the slip ends when `x' = 0`, that is `e' = V`
//! again; then the force climbs back at k V / N. Within the slip the force peaks and
//! bottoms where `e' = 0` (the slider moving at the drive's speed).

use frictionid::model::slider::SliderRig;

/// The cycle: slip and stick times, the force over N at arrest, and its largest and
/// smallest values over the cycle.
pub struct Cycle {
    pub t_slip: f64,
    pub t_stick: f64,
    pub f_arrest: f64,
    pub f_max: f64,
    pub f_min: f64,
}

/// The first root of `g` after `from`: bracketed on steps of `h`, then bisected.
fn first_root(g: impl Fn(f64) -> f64, from: f64, h: f64) -> f64 {
    let mut t0 = from;
    while g(t0) * g(t0 + h) > 0.0 {
        t0 += h;
    }
    let (mut lo, mut hi) = (t0, t0 + h);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(lo) * g(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

pub fn closed_form(r: &SliderRig, mu_k: f64, gamma: f64, mu_s: f64) -> Cycle {
    let n = r.n();
    let alpha = n * gamma / (2.0 * r.m);
    let wd = (r.k / r.m - alpha * alpha).sqrt();
    let e_star = n * (mu_k - gamma * r.v_drive) / r.k;
    let a = n * mu_s / r.k - e_star;
    let b = (r.v_drive - alpha * a) / wd;
    let de = |t: f64| {
        let (s, c) = (wd * t).sin_cos();
        (alpha * t).exp() * ((alpha * a + wd * b) * c + (alpha * b - wd * a) * s)
    };
    let e = |t: f64| {
        let (s, c) = (wd * t).sin_cos();
        (alpha * t).exp() * (a * c + b * s) + e_star
    };
    let h = 1e-4 / wd;
    let t_slip = first_root(|t| de(t) - r.v_drive, h, h);
    let t_peak = first_root(de, 0.0, h);
    let t_trough = first_root(de, t_peak + h, h);
    let f = |t: f64| r.k * e(t) / n;
    let f_arrest = f(t_slip);
    Cycle {
        t_slip,
        t_stick: (mu_s - f_arrest) / r.loading_rate(),
        f_arrest,
        f_max: f(t_peak),
        f_min: f(t_trough).min(f_arrest),
    }
}
