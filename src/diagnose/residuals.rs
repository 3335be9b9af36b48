//! The residuals of a model, each where the model says something exact:
//! friction in slip, breakaway forces, the angle-body equation, and the block's motion
//! in stick against the belt.
//!
//! A model's friction law is evaluated on the *measured* states (relative velocity,
//! normal force, stick durations, sliding distance, the lagged friction of
//! `frictional_memory` integrated along the measured slip), so that any model with any
//! effect has residuals of the same kind, and no simulation enters them.

use crate::identify::reconstruct::Signals;
use crate::model::BeltModel;
use crate::signal::savgol;
use crate::sim::belt::BeltSystem;

/// A slip sample: the friction residual and what the effects' signatures regress on.
#[derive(Clone, Copy, Debug)]
pub struct SlipSample {
    pub t: f64,
    pub u: f64,
    pub sign: f64,
    pub resid: f64,
    /// The model's branch magnitude at u (with fade) and its slope in u.
    pub branch: f64,
    pub slope: f64,
    /// Block acceleration (filtered).
    pub a: f64,
    /// Sliding distance since the start of the recording [m].
    pub s: f64,
}

/// A breakaway (located on the positions, `identify::stick::Breakaway`) against the
/// model's static limit.
#[derive(Clone, Copy, Debug)]
pub struct BreakawayResidual {
    pub t: f64,
    /// How long the block had been stuck, from its re-stick [s].
    pub ts: f64,
    pub sign: f64,
    pub resid: f64,
    /// The same from the low-passed force at the detected stick end. Biased low by the
    /// filter's smear of a friction drop, and so by more the larger the drop: a poor
    /// measure of the force, a sensitive one of a static value above the kinetic one.
    pub resid_lowpassed: f64,
    /// The static magnitude the model predicts (before `mu0 dN`).
    pub static_value: f64,
}

/// Residuals of one model on all recordings.
#[derive(Clone, Debug, Default)]
pub struct Residuals {
    pub slip: Vec<SlipSample>,
    pub breakaways: Vec<BreakawayResidual>,
    /// (w, angle-body equation residual [N]) samples.
    pub angle: Vec<(f64, f64)>,
    /// Stick-phase displacement against the model's belt in the belt's direction (times
    /// sgn v_b, so that a ripple of the belt speed has one phase on either belt), per
    /// phase with its mean removed: (t, residual [m], phase number).
    pub stick: Vec<(f64, f64, usize)>,
    /// Belt speed of the stick samples, their mean magnitude [m/s]: the scale a ripple's
    /// displacement has (`v_b eps / w`).
    pub belt_speed: f64,
    /// Sensor noise of x, for tests that know it.
    pub sigma_x: f64,
    /// Length of all recordings [s] and their sampling interval.
    pub duration: f64,
    pub dt: f64,
    /// Friction RMSE over the slip samples and RMSE of the breakaway forces [N].
    pub friction_rmse: f64,
    pub breakaway_rmse: f64,
}

/// Residuals of `model` on the recordings.
pub fn residuals(model: &BeltModel, signals: &[Signals]) -> Residuals {
    compute(model, signals, true)
}

/// Only the friction residuals (slip and breakaways), for a fit of the friction law that
/// evaluates them many times and reads no others (the angle body's second derivative is
/// the costly part of the rest). Without frictional memory, whose lag integrates along
/// every sample, the law is evaluated only at the slip samples kept (and the friction
/// RMSE is over those; nothing reads it here).
pub fn friction_residuals(model: &BeltModel, signals: &[Signals]) -> Residuals {
    compute(model, signals, false)
}

fn compute(model: &BeltModel, signals: &[Signals], motion: bool) -> Residuals {
    let mut out = Residuals::default();
    let rig = &model.rig;
    let mu0 = model.friction.mu0;
    let e = &model.effects;
    let (mut f2, mut nf, mut b2, mut nb) = (0.0, 0usize, 0.0, 0usize);
    let mut phase_id = 0;
    let mut belt_sum = 0.0;
    for sig in signals {
        // The simulator's own definitions of the belt speed, fade and dwell factors.
        let sys = BeltSystem::new(model.clone(), sig.v_b);
        let belt = |t: f64| sys.belt(t).0;
        let fade = |s: f64| sys.fade(s);
        let dwell = |ts: f64| sys.dwell(ts).0;
        let n = sig.t.len();
        let dt = sig.dt;
        out.dt = dt;
        out.sigma_x = sig.info.sigma_x;
        let t_off = out.duration;
        out.duration += sig.t[n - 1] - sig.t[0];
        let stuck = |i: usize| sig.stuck_from[i].is_some();
        // The relative velocity's sign and size and the normal force's part from the
        // angle body at sample i, and the law's force for a branch magnitude there.
        let slip_at = |i: usize| {
            let v_rel = sig.v[i] - belt(sig.t[i]);
            (v_rel.signum(), v_rel.abs(), rig.dn(sig.y[i], sig.w[i]))
        };
        let force = |sign: f64, magnitude: f64, dn: f64| -sign * (magnitude + mu0 * dn).max(0.0);
        // Walk the recording once: lagged friction and the law, at the distance slid
        // that the reconstruction measured (the one the fits' segments start from).
        // (Only where the lag needs every sample or every slip sample is scored.)
        let walk = motion || e.frictional_memory.is_some();
        let mut memory = 0.0;
        let mut last_stick: Option<(usize, usize)> = None;
        let mut law = vec![f64::NAN; if walk { n } else { 0 }];
        for i in (0..n).filter(|_| walk) {
            let s_dist = sig.s_dist[i];
            let (sign, u, dn) = slip_at(i);
            if let Some(from) = sig.stuck_from[i] {
                last_stick = Some((from, i + 1));
            } else {
                if i > 0 && stuck(i - 1) {
                    // Breaking away: the lagged friction starts at the static value.
                    let ts = last_stick.map_or(0.0, |(a, b)| (b - a) as f64 * dt);
                    memory = model.branch(sign, 0.0) * fade(s_dist) * dwell(ts);
                }
                let target = model.branch(sign, u) * fade(s_dist);
                let tl = match &e.frictional_memory {
                    Some(m) => {
                        memory += (1.0 - (-dt / m.tau).exp()) * (target - memory);
                        memory
                    }
                    None => target,
                };
                law[i] = force(sign, tl, dn);
            }
        }
        let law_at = |i: usize| {
            if walk {
                law[i]
            } else {
                let (sign, u, dn) = slip_at(i);
                force(sign, model.branch(sign, u) * fade(sig.s_dist[i]), dn)
            }
        };
        let sdist = &sig.s_dist;
        let stride = (sig.info.window + sig.info.guard).max(1);
        for (k, i) in sig.slip_samples().into_iter().enumerate() {
            if !walk && k % stride != 0 {
                continue;
            }
            let r = sig.f[i] - law_at(i);
            if r.is_finite() {
                f2 += r * r;
                nf += 1;
            }
            if k % stride != 0 || !r.is_finite() {
                continue;
            }
            let vb = belt(sig.t[i]);
            let v_rel = sig.v[i] - vb;
            let (sign, u) = (v_rel.signum(), v_rel.abs());
            let (branch, slope) = model.branch_slope(sign, u);
            out.slip.push(SlipSample {
                t: t_off + sig.t[i],
                u,
                sign,
                resid: r,
                branch: branch * fade(sdist[i]),
                slope: slope * fade(sdist[i]),
                a: sig.a[i],
                s: sdist[i],
            });
        }
        // Breakaways: the force held when the stuck motion ended against the model's
        // static limit then (both from the raw displacements, see identify::stick).
        for b in &sig.breakaways {
            let i = b.sample;
            let stat = model.branch(b.sign, 0.0) * fade(sdist[i]) * dwell(b.stuck_for);
            let r = b.f_req - (-b.sign * (stat + mu0 * b.dn).max(0.0));
            let dn = rig.dn(sig.y[i], sig.w[i]);
            let resid_lowpassed = sig.f[i] - (-b.sign * (stat + mu0 * dn).max(0.0));
            b2 += r * r;
            nb += 1;
            out.breakaways.push(BreakawayResidual {
                t: t_off + b.t,
                ts: b.stuck_for,
                sign: b.sign,
                resid: r,
                resid_lowpassed,
                static_value: stat,
            });
        }
        if !motion {
            continue;
        }
        for (idx, &(s, e2)) in sig.sticks.iter().enumerate() {
            if s == 0 || e2 + 1 >= n {
                continue;
            }
            // The stick phase against the model's belt, away from its smeared ends.
            let trim = sig.info.segmentation_window / 2 + 1;
            if e2 > s + 2 * trim + 4 {
                let mut xb = 0.0;
                let pts: Vec<(f64, f64)> = (s + trim..e2 - trim)
                    .map(|j| {
                        if j > s + trim {
                            xb += 0.5 * (belt(sig.t[j]) + belt(sig.t[j - 1])) * dt;
                        }
                        (sig.t[j], sig.v_b.signum() * (sig.x_meas[j] - xb))
                    })
                    .collect();
                let mean = pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64;
                belt_sum += sig.v_b.abs() * pts.len() as f64;
                out.stick.extend(pts.into_iter().map(|(t, d)| (t_off + t, d - mean, phase_id + idx)));
            }
        }
        phase_id += sig.sticks.len();
        // The angle body: M y'' against the springs, dampers and the model's pivot.
        if let Ok(ydd) = savgol::savgol_filter(&sig.y, sig.info.window, 4.min(sig.info.window - 2), 2, dt) {
            let big_m = rig.big_m();
            for i in (sig.info.window..n.saturating_sub(sig.info.window)).step_by(stride) {
                let v = if stuck(i) { belt(sig.t[i]) } else { sig.v[i] };
                let pivot = e.pivot_friction.as_ref().map_or(0.0, |p| p.force(sig.w[i]));
                let rhs = rig.k2 * (sig.x[i] - sig.y[i]) + rig.c1 * (v - sig.w[i])
                    - rig.k3 * sig.y[i]
                    - rig.c2 * sig.w[i]
                    + pivot;
                out.angle.push((sig.w[i], big_m * ydd[i] - rhs));
            }
        }
    }
    out.belt_speed = belt_sum / out.stick.len().max(1) as f64;
    out.friction_rmse = (f2 / nf.max(1) as f64).sqrt();
    out.breakaway_rmse = (b2 / nb.max(1) as f64).sqrt();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::model_file::read_model;
    use crate::model::Model;
    use std::path::Path;

    /// The law fit's residuals (the law evaluated at the kept slip samples alone, where no
    /// lag needs the walk over every sample) are the screen's, sample for sample: with
    /// each effect but the lag (which walks in both) on. (A rippling belt's phase comes
    /// from anchors the two paths set at different samples: equal to rounding.)
    #[test]
    fn the_law_fits_residuals_are_the_screens() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let rig = crate::io::rig::read_rig(&root.join("fixtures/models/si_rig.toml")).unwrap();
        for name in ["stribeck", "dwell_time", "fade", "belt_speed_ripple", "pivot_friction"] {
            let rec = root.join(format!("fixtures/models/effect_{name}_noisy.csv"));
            let signals = crate::identify::load_signals(&[rec], &rig, &mut |_| {}).unwrap();
            let file = root.join(format!("fixtures/models/effect_{name}.toml"));
            let Model::Belt(model) = read_model(&file).unwrap().model else { panic!("a belt model") };
            let (full, law) = (residuals(&model, &signals), friction_residuals(&model, &signals));
            assert!(full.slip.len() > 100 && full.breakaways.len() > 10, "{name}");
            assert_eq!(full.slip.len(), law.slip.len(), "{name}");
            for (a, b) in full.slip.iter().zip(&law.slip) {
                let close = (a.resid - b.resid).abs() <= 1e-12 * a.resid.abs().max(1.0);
                assert!(a.t == b.t && close, "{name} at {}: {} vs {}", a.t, a.resid, b.resid);
            }
            let resid = |r: &Residuals| r.breakaways.iter().map(|b| b.resid).collect::<Vec<_>>();
            assert_eq!(resid(&full), resid(&law), "{name}");
        }
    }
}
