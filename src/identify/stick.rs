//! The stuck block's motion, read from the raw displacements: in stick the model says
//! something exact (v = v_b, and the angle body a linear oscillator driven by it), so
//! the state, the re-stick and the breakaway can be located in time and the force held
//! at breakaway computed from positions alone. The low-passed force cannot give that
//! where the friction drops at breakaway (by the whole dwell gain, with `dwell_time`):
//! the zero-phase filter spreads the drop over its window, and the filtered force at the
//! detected stick end falls short of the static limit (measured: by 0.8 N rms on the
//! dwell fixture's rig, against 0.16 N from the positions). Where friction is continuous
//! at breakaway, the departure from the stuck motion starts as a cubic lost in the noise
//! for milliseconds and the positions place it late, by a near-constant 0.4 N (see the
//! test); the equation-error fit keeps the low-passed force for its static values.

use super::reconstruct::Signals;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

/// A stick phase's motion: the state (x, y, w) at time `t0`, propagated exactly.
#[derive(Clone, Copy, Debug)]
pub struct StuckMotion {
    t0: f64,
    state: Vector4<f64>,
    a: Matrix4<f64>,
}

impl StuckMotion {
    /// (x, y, w) at time `t` of a block that stays stuck.
    pub fn at(&self, t: f64) -> [f64; 3] {
        let s = (self.a * (t - self.t0)).exp() * self.state;
        [s[2], s[0], s[1]]
    }
}

/// The stuck motion of stick phase `phase` of `s` that best explains the measured x and
/// y of samples `lo..=hi` (both inside the phase, its smeared ends left out), by linear
/// least squares weighted by the sensor noise; `None` with fewer than ten samples.
///
/// In stick `v = v_b`, so x is a line of known slope, and the angle body is a linear
/// oscillator driven by it (docs/MODEL.md, the belt rig, the angle-body equation with `v = v_b`). With the
/// state (y, w, x, 1) the stuck motion is `exp(A t)` times its initial value, so every
/// measured x and y is linear in (x, y, w) at `lo`.
fn fit_motion(s: &Signals, lo: usize, hi: usize) -> Option<StuckMotion> {
    if hi < lo + 10 {
        return None;
    }
    let rig = &s.rig;
    let big_m = rig.big_m();
    let (sx, sy) = (s.info.sigma_x.max(f64::MIN_POSITIVE), s.info.sigma_y.max(f64::MIN_POSITIVE));
    // d/dt (y, w, x, 1) = A (y, w, x, 1) while stuck.
    #[rustfmt::skip]
    let a_mat = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        -(rig.k2 + rig.k3) / big_m, -(rig.c1 + rig.c2) / big_m, rig.k2 / big_m, rig.c1 * s.v_b / big_m,
        0.0, 0.0, 0.0, s.v_b,
        0.0, 0.0, 0.0, 0.0,
    );
    let step = (a_mat * s.dt).exp();
    let (mut normal, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
    let mut add = |row: Vector3<f64>, value: f64, sigma: f64| {
        normal += row * row.transpose() / (sigma * sigma);
        rhs += row * value / (sigma * sigma);
    };
    let mut phi = Matrix4::identity();
    for i in lo..=hi {
        add(Vector3::new(phi[(2, 2)], phi[(2, 0)], phi[(2, 1)]), s.x_meas[i] - phi[(2, 3)], sx);
        add(Vector3::new(phi[(0, 2)], phi[(0, 0)], phi[(0, 1)]), s.y_meas[i] - phi[(0, 3)], sy);
        phi = step * phi;
    }
    let sol = normal.try_inverse()? * rhs;
    let state = Vector4::new(sol[1], sol[2], sol[0], 1.0);
    state.iter().all(|v| v.is_finite()).then_some(StuckMotion { t0: s.t[lo], state, a: a_mat })
}

/// The stick phase of `s` holding sample `a`, and the samples of it a fit may use: its
/// detected ends are smeared over the segmentation window.
fn trimmed(s: &Signals, a: usize) -> Option<(usize, usize, usize)> {
    let &(p, e) = s.sticks.iter().find(|&&(p, q)| p <= a && a < q)?;
    let trim = s.info.segmentation_window / 2 + 1;
    Some((p, (p + trim).min(a), e.saturating_sub(trim)))
}

/// The state (x, y, w) at sample `a` of a block stuck to the belt, from the measured x
/// and y of `a`'s stick phase up to sample `b`; `None` when `a` is not in a stick phase
/// or it has too few samples. The zero-phase low-pass rings near every breakaway and
/// re-stick (by tenths of a millimetre in a stick phase a cycle of the angle body long),
/// and a start read from it can lie on the wrong side of a breakaway the angle body's
/// swing only just reaches: the simulated block then stays stuck, and no local step of
/// the initial state finds the breakaway again. This estimate is at the noise.
pub(crate) fn stuck_state(s: &Signals, a: usize, b: usize) -> Option<[f64; 3]> {
    let (_, lo, end) = trimmed(s, a)?;
    Some(fit_motion(s, lo, b.min(end))?.at(s.t[a]))
}

/// The force held in stick, F_req of docs/MODEL.md (the belt rig), and dN, over every stick phase of `s`
/// (at 32 points of each, its smeared ends left out), from the stuck motion fitted to the
/// raw positions: the low-passed force rings at every re-stick and breakaway, and a
/// bound on a static limit read from its extremes is off by that ringing.
pub(crate) fn held_forces(s: &Signals) -> Vec<(f64, f64)> {
    let rig = &s.rig;
    s.sticks
        .iter()
        .filter_map(|&(p, e)| {
            let (_, lo, hi) = trimmed(s, p + (e - p) / 2)?;
            let motion = fit_motion(s, lo, hi)?;
            Some((0..=32).map(move |k| {
                let [x, y, w] = motion.at(s.t[lo] + (s.t[hi] - s.t[lo]) * k as f64 / 32.0);
                (rig.k1 * x + rig.k2 * (x - y) + rig.c1 * (s.v_b - w), rig.dn(y, w))
            }))
        })
        .flatten()
        .collect()
}

/// The change point `tc` in `d` (samples (t, d), zero on one side of it) that fits best:
/// on the other side, `after` it or before it, d is `alpha (t - tc)^2 + beta (t - tc)^3`
/// (a velocity that is continuous with a jump in its derivative), least squares in alpha
/// and beta for each `tc` on a grid a tenth of a sample apart over `[lo, hi]`. `None`
/// when the best is at an edge of the search.
fn change_point(d: &[(f64, f64)], lo: f64, hi: f64, dt: f64, after: bool) -> Option<f64> {
    // d is in time order; the stuck side only adds its squares, the same for every tc.
    let total: f64 = d.iter().map(|p| p.1 * p.1).sum();
    let ssr = |tc: f64| {
        let split = d.partition_point(|p| p.0 <= tc);
        let side = if after { &d[split..] } else { &d[..split] };
        let (mut m, mut r) = ([[0.0; 2]; 2], [0.0; 2]);
        for &(t, di) in side {
            let q = [(t - tc).powi(2), (t - tc).abs().powi(3)];
            for j in 0..2 {
                r[j] += q[j] * di;
                for k in 0..2 {
                    m[j][k] += q[j] * q[k];
                }
            }
        }
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        if det <= 0.0 {
            return total;
        }
        let c = [(m[1][1] * r[0] - m[0][1] * r[1]) / det, (m[0][0] * r[1] - m[1][0] * r[0]) / det];
        total - c[0] * r[0] - c[1] * r[1]
    };
    let steps = (10.0 * (hi - lo) / dt).round() as usize;
    let (k, _) =
        (0..=steps).map(|k| (k, ssr(lo + k as f64 * dt / 10.0))).min_by(|p, q| p.1.total_cmp(&q.1))?;
    (k > 0 && k < steps).then(|| lo + k as f64 * dt / 10.0)
}

/// When the block re-stuck before sample `a` (stuck since about sample `from`, where
/// the segmentation put it), given its displacement `x_a` at `a` in stick.
///
/// While stuck, x follows the line `x_a + v_b (t - t_a)` back to the re-stick; before it
/// the block slipped and joined the belt speed with a finite relative acceleration, so
/// the measured x leaves the line as a [`change_point`] over a segmentation window
/// either side of `from`. The segmentation's own stick start lags it by a few
/// milliseconds (its derivative window smears the approach), which `dwell_time` would
/// turn into a bias of its time constant. `None` when the recording starts stuck or the
/// best change point is at the edge of the search.
pub(crate) fn restick(s: &Signals, from: usize, a: usize, x_a: f64) -> Option<f64> {
    let w = s.info.segmentation_window;
    if from < w + 4 || a <= from {
        return None;
    }
    let (lo, hi) = (from - w, (from + w).min(a));
    let d: Vec<(f64, f64)> =
        (lo.saturating_sub(w)..=a).map(|i| (s.t[i], s.x_meas[i] - x_a - s.v_b * (s.t[i] - s.t[a]))).collect();
    change_point(&d, s.t[lo], s.t[hi], s.dt, false)
}

/// A breakaway located on the measured displacements.
#[derive(Clone, Copy, Debug)]
pub struct Breakaway {
    /// The last sample of the stick phase as the segmentation found it.
    pub sample: usize,
    /// Breakaway time [s], and how long the block had been stuck then (from the
    /// re-stick) [s].
    pub t: f64,
    pub stuck_for: f64,
    /// The force that held the block at breakaway (`F_req` of docs/MODEL.md (the belt rig), at the
    /// stuck motion's state) and the normal-force change then [N].
    pub f_req: f64,
    pub dn: f64,
    /// Direction of the slip that follows: sgn(v_rel).
    pub sign: f64,
}

/// Every breakaway of `s` whose stick phase starts and ends inside the recording: the
/// stuck motion fitted on the phase, the breakaway the [`change_point`] where the
/// measured x leaves its line (over a segmentation window either side of the detected
/// end), the force held then from the stuck state, with `v_b' = 0` (the belt speed the
/// recording declares is constant).
pub fn breakaways(s: &Signals) -> Vec<Breakaway> {
    let n = s.t.len();
    let w = s.info.segmentation_window;
    let rig = &s.rig;
    s.sticks
        .iter()
        .filter(|&&(p, e)| p > 0 && e + w < n)
        .filter_map(|&(p, e)| {
            let (_, lo, hi) = trimmed(s, p + (e - p) / 2)?;
            let motion = fit_motion(s, lo, hi)?;
            let x_lo = motion.at(s.t[lo])[0];
            let (a, b) = (e.saturating_sub(w).max(lo), e - 1 + w);
            let d: Vec<(f64, f64)> = (lo..=(b + w).min(n - 1))
                .map(|i| (s.t[i], s.x_meas[i] - x_lo - s.v_b * (s.t[i] - s.t[lo])))
                .collect();
            // Where the search finds no change point inside its window (the departure
            // lost in the noise), the segmentation's stick end stands.
            let t = change_point(&d, s.t[a], s.t[b], s.dt, true).unwrap_or(s.t[e - 1]);
            let [x, y, wv] = motion.at(t);
            let sign = s.v_rel[(e + s.info.window / 2).min(n - 1)].signum();
            let stuck_since = restick(s, p, lo, x_lo).unwrap_or(s.t[p]);
            Some(Breakaway {
                sample: e - 1,
                t,
                stuck_for: t - stuck_since,
                f_req: rig.k1 * x + rig.k2 * (x - y) + rig.c1 * (s.v_b - wv),
                dn: rig.dn(y, wv),
                sign,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::model_file::read_model;
    use crate::io::rig::{parse_rig, Recording};
    use crate::model::{BeltModel, DwellTime, Initial, Model};
    use crate::sim::{simulate_belt, BeltRun, Settings};

    /// A recording of `model` with the fixtures' sensor noise, the simulator's switches.
    fn record(model: &BeltModel, noise: f64) -> (Signals, Vec<crate::sim::Switch>) {
        let run = BeltRun {
            v_b: 0.13,
            t0: 0.0,
            duration: 6.0,
            rate: Some(1000.0),
            initial: Initial { x: 0.0, v: 0.13, phi: 0.0, w: 0.0, s: 0.0, stuck_for: 0.0 },
        };
        let tr = simulate_belt(model, &run, &Settings::new().with_rtol(1e-11).unwrap(), |_| {}).unwrap();
        let (nx, np) =
            (crate::signal::noise::gaussian(tr.x.len(), 7), crate::signal::noise::gaussian(tr.x.len(), 8));
        let rec = Recording {
            name: "sim".into(),
            file: "sim.csv".into(),
            t0: 0.0,
            dt: 1e-3,
            x: tr.x.iter().zip(&nx).map(|(x, e)| x + noise * 1e-5 * e).collect(),
            phi: tr.phi.iter().zip(&np).map(|(p, e)| p + noise * 1e-4 * e).collect(),
            v_b: 0.13,
        };
        let rig =
            parse_rig(&std::fs::read_to_string(fixture("si_rig.toml")).unwrap(), "si_rig.toml").unwrap();
        (super::super::reconstruct::reconstruct(&rec, &rig).unwrap(), tr.switches)
    }

    fn fixture(name: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/models").join(name)
    }

    fn model(dwell: bool) -> BeltModel {
        let Model::Belt(mut m) = read_model(&fixture("si_pos.toml")).unwrap().model else {
            panic!("a belt model")
        };
        if dwell {
            m.effects.dwell_time = Some(DwellTime { g: 0.3, tau: 0.05 });
        }
        m
    }

    /// Errors of the located breakaways against the simulator's own switches out of
    /// stick: worst time, worst stick time, worst and rms force, and the rms error of
    /// the low-passed force at the detected stick end (what the positions replace).
    fn errors(dwell: bool, noise: f64) -> [f64; 5] {
        let m = model(dwell);
        let (sig, switches) = record(&m, noise);
        let found = breakaways(&sig);
        assert!(found.len() + 3 >= sig.sticks.len(), "{} of {} phases", found.len(), sig.sticks.len());
        let (mut t, mut ts, mut f) = (0.0f64, 0.0f64, 0.0f64);
        let (mut f2, mut filtered2) = (0.0, 0.0);
        for b in &found {
            let k = switches.iter().position(|s| s.from == 0 && (s.t - b.t).abs() < 0.02).expect("a switch");
            // The run starts stuck: the first stick phase dates from t = 0.
            let restick = switches[..k].iter().rev().find(|s| s.to == 0).map_or(0.0, |s| s.t);
            t = t.max((b.t - switches[k].t).abs());
            ts = ts.max((b.stuck_for - (switches[k].t - restick)).abs());
            f = f.max((b.f_req - switches[k].f).abs());
            f2 += (b.f_req - switches[k].f).powi(2);
            filtered2 += (sig.f[b.sample] - switches[k].f).powi(2);
        }
        let n = found.len() as f64;
        [t, ts, f, (f2 / n).sqrt(), (filtered2 / n).sqrt()]
    }

    /// Noise-free, a breakaway after which the friction drops (dwell) is located to a
    /// tenth of a millisecond, one after which it only bends to a millisecond. At the
    /// fixtures' sensor noise (10 um, 1e-4 rad) a drop is located to 2.5 ms, with a
    /// quarter of the low-passed force's error; without one the departure starts as a
    /// cubic, lost in the noise for milliseconds, and the estimate is late by 4 to 5 ms
    /// (twice the low-passed force's error, a near-constant bias that the dwell
    /// signature's intercept takes up). The stick time inherits the re-stick's error:
    /// the block joins the belt smoothly.
    #[test]
    fn breakaways_match_the_simulator() {
        // Measured: rms force errors 0.003, 0.045, 0.159 and 0.466 N against the
        // low-passed force's 0.096, 0.052, 0.658 and 0.235 N.
        let cases = [
            (true, 0.0, [2e-4, 4e-3, 0.02], 0.1),
            (false, 0.0, [1e-3, 4e-3, 0.1], 1.0),
            (true, 1.0, [3e-3, 0.02, 0.35], 0.3),
            (false, 1.0, [7e-3, 0.01, 0.7], 2.5),
        ];
        for (dwell, noise, tol, ratio) in cases {
            let [t, ts, f, rms, filtered] = errors(dwell, noise);
            let what = format!("dwell {dwell}, noise {noise}: t {t:.2e} s, ts {ts:.2e} s, F {f:.3} N (rms {rms:.3}, low-passed {filtered:.3})");
            assert!(t < tol[0] && ts < tol[1] && f < tol[2], "{what}");
            assert!(rms < ratio * filtered, "{what}");
        }
    }
}
