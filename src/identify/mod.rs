//! `identify`: from recorded block and angle signals to an identified friction model.
//!
//! The stages follow the data: load (`io::rig`), filter and differentiate and
//! reconstruct the friction force ([`reconstruct`]), fit the branches by equation error
//! ([`fit`]), refine them through the simulator by output error ([`refine`]), and
//! validate the result by simulation ([`validate`]).

pub mod driven;
pub mod fit;
pub mod output_error;
pub mod reconstruct;
pub mod refine;
pub mod shooting;
pub mod slider;
pub mod space;
pub mod stick;
pub mod validate;

use crate::error::{Error, InputError, Result};
use crate::io::rig::{self, RigFile};
use crate::model::{BeltFriction, BeltModel, Effects, TMinus, TPlus};
use crate::sim::Settings;
use fit::{Fit, Obs, A1, A2, MU0, NAMES, T1, T2, TINF_N, TMIN_P, TS_P, VMAX_P};
use reconstruct::Signals;
use std::collections::BTreeMap;

/// Which stage produces the exported numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// The fit to the reconstructed friction force only.
    EquationError,
    /// That fit refined through the simulator against the measured x and phi.
    OutputError,
}

/// Parameters as a named map, for files and reports.
pub fn named(p: &fit::Params) -> BTreeMap<String, f64> {
    NAMES.iter().zip(p).map(|(n, v)| (n.to_string(), *v)).collect()
}

/// The belt model that a parameter vector describes on `rig`.
pub fn belt_model(rig: &crate::model::BeltRig, p: &fit::Params) -> BeltModel {
    BeltModel {
        rig: rig.clone(),
        friction: BeltFriction {
            mu0: p[MU0],
            t_plus: TPlus { ts_p: p[TS_P], tmin_p: p[TMIN_P], vmax_p: p[VMAX_P] },
            t_minus: TMinus { tinf_n: p[TINF_N], a1: p[A1], a2: p[A2], t1: p[T1], t2: p[T2] },
        },
        effects: Effects::default(),
    }
}

/// Friction observations from a recording: its slip samples and its breakaways.
pub fn observations(sig: &Signals, rig: &crate::model::BeltRig, offset: usize) -> Vec<Obs> {
    // The force noise after the chain weights every sample; a noise-free recording
    // still leaves round-off, so the weight is bounded.
    let fscale = sig.f.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let weight = 1.0 / sig.info.sigma_f.max(1e-9 * fscale).max(f64::MIN_POSITIVE);
    // The slip phase of a sample: how many stick phases began before it.
    let phase = |i: usize| offset + sig.sticks.partition_point(|&(s, _)| s <= i);
    let mut obs: Vec<Obs> = sig
        .slip_samples()
        .into_iter()
        .map(|i| Obs {
            u: sig.v_rel[i].abs(),
            sign: sig.v_rel[i].signum(),
            dn: sig.dn(rig, i),
            f: sig.f[i],
            weight,
            phase: phase(i),
        })
        .collect();
    obs.extend(sig.stick_ends().into_iter().map(|(i, sign)| Obs {
        u: 0.0,
        sign,
        dn: sig.dn(rig, i),
        f: sig.f[i],
        weight,
        phase: phase(i),
    }));
    obs
}

/// Whether the fit told T+ and T- at all: a branch is identified when any of its
/// parameters is (one driven to its bound does not make the branch unseen).
pub fn branches_identified(identified: &[bool; fit::N_BASE]) -> [bool; 2] {
    [fit::POS.iter().any(|&i| identified[i]), fit::NEG.iter().any(|&i| identified[i])]
}

/// Friction observations of all recordings, slip phases counted across them.
pub fn all_observations(signals: &[Signals], rig: &crate::model::BeltRig) -> Vec<Obs> {
    let mut offset = 0;
    let mut obs = Vec::new();
    for s in signals {
        obs.extend(observations(s, rig, offset));
        offset += s.sticks.len() + 1;
    }
    obs
}

/// A branch the data never exercise mirrors the other one (flagged as not identified):
/// static to static, kinetic to kinetic. Its static value still bounds every stick
/// phase from the other side, so it is raised, if needed, to 10 % above the largest
/// force the recordings held in stick against it (`held_forces`, as (F_req, dN) from
/// [`stick::held_forces`]): the data say it is at least that.
fn mirror_missing(fit: &mut Fit, held_forces: &[(f64, f64)]) {
    let mu0 = fit.params[MU0];
    let held = |sign: f64| held_force(held_forces, mu0, sign);
    let [pos, neg] = branches_identified(&fit.identified);
    let p = &mut fit.params;
    if !pos && neg {
        p[TS_P] = (p[TINF_N] + p[A1] + p[A2]).max(1.1 * held(1.0));
        p[TMIN_P] = p[TINF_N];
        p[VMAX_P] = 3.0 * p[T2];
    } else if !neg && pos {
        let drop = (p[TS_P] - p[TMIN_P]).max(0.0);
        p[TINF_N] = p[TMIN_P];
        p[A1] = 0.5 * drop;
        p[A2] = 0.5 * drop;
        p[T1] = p[VMAX_P] / 10.0;
        p[T2] = p[VMAX_P];
        let need = 1.1 * held(-1.0) - (p[TINF_N] + p[A1] + p[A2]);
        if need > 0.0 {
            p[A1] += 0.5 * need;
            p[A2] += 0.5 * need;
        }
    }
}

/// The largest force the stick phases held towards branch `sign` (+1: T+, the lower
/// limit; -1: T-, the upper), at `mu0`, from the (F_req, dN) of
/// [`stick::held_forces`]: that branch's static value is at least this (0 where no stick
/// pushes towards it).
pub(crate) fn held_force(held_forces: &[(f64, f64)], mu0: f64, sign: f64) -> f64 {
    held_forces.iter().map(|&(f, dn)| -sign * f - mu0 * dn).fold(0.0f64, f64::max)
}

/// The settings the validation and refinement simulate with: tight enough that the
/// simulator's error is far below any sensor's.
pub fn sim_settings() -> Settings {
    Settings::new().with_rtol(1e-9).expect("a valid tolerance")
}

/// `settings` with the work of one simulation of `duration` seconds on `rig` bounded to
/// `per_period` steps a period of the rig's fastest mode (plus 2000). A period takes some
/// hundred steps; a model that needs many more (a branch gone stiff, whose every step
/// also searches many switching candidates) is refused rather than integrated slowly.
pub(crate) fn bounded(
    settings: &Settings,
    rig: &crate::model::BeltRig,
    duration: f64,
    per_period: f64,
) -> Settings {
    let steps = 2_000.0 + per_period * duration.max(0.0) * rig.fastest_frequency();
    let steps = (steps.min(1e12) as u64).min(settings.max_steps).max(1);
    settings.clone().with_max_steps(steps).expect("at least one step")
}

/// Load and reconstruct belt-rig recordings; each must hold stick-slip cycles.
pub fn load_signals(
    paths: &[std::path::PathBuf],
    rig: &rig::RigFile,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Signals>> {
    let mut signals = Vec::new();
    for path in paths {
        progress(&format!("loading {}", path.display()));
        let rec = rig::load_recording(path, rig)?;
        resolvable(rig, &rec)?;
        let sig = reconstruct::reconstruct(&rec, rig)?;
        if sig.sticks.is_empty() {
            return Err(Error::Input(InputError {
                file: rec.file.clone(),
                line: None,
                field: None,
                message: format!(
                    "no stick phase: the block never moves with the belt (|v_rel| < {:.3e} m/s) for {} samples; \
                     check the belt velocity ({} m/s) and the channel scales{}",
                    sig.info.segmentation_threshold,
                    sig.info.segmentation_window,
                    rec.v_b,
                    outlier(&rec.x).map_or(String::new(), |(i, k)| format!(
                        "; x at t = {} s (sample {}) stands {k:.0} times the noise off its neighbours: \
                         an outlier there swings the filtered signals",
                        rec.time(i),
                        i + 1
                    ))
                ),
            }));
        }
        if sig.sticks.len() < 3 {
            return Err(Error::Input(InputError {
                file: rec.file.clone(),
                line: None,
                field: None,
                message: format!(
                    "only {} stick phase(s): too short for a stick-slip cycle to be identified",
                    sig.sticks.len()
                ),
            }));
        }
        signals.push(sig);
    }
    Ok(signals)
}

/// The sample of `x` farthest off the line through its two neighbours, with how many
/// times the typical such distance (the median's, as a Gaussian's standard deviation)
/// it lies off, when that is over a thousand: a spike no sensor noise makes.
fn outlier(x: &[f64]) -> Option<(usize, f64)> {
    let d: Vec<f64> = x.windows(3).map(|w| (w[1] - 0.5 * (w[0] + w[2])).abs()).collect();
    let mut sorted = d.clone();
    sorted.sort_by(f64::total_cmp);
    let typical = 1.4826 * *sorted.get(sorted.len() / 2)?;
    let (k, &worst) = d.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    let ratio = worst / typical.max(f64::MIN_POSITIVE);
    (ratio > 1e3).then_some((k + 1, ratio))
}

/// Samples a period of the rig's fastest mode needs at least for a recording to show it.
const SAMPLES_PER_PERIOD: f64 = 4.0;

/// A rig whose time scales the recording cannot show is refused before any fit: its
/// fastest mode's period below [`SAMPLES_PER_PERIOD`] samples (a stiff spring or a light
/// body typed wrong: each simulation would take billions of steps), or its slowest body's
/// longer than the recording.
fn resolvable(rig: &RigFile, rec: &crate::io::rig::Recording) -> Result<()> {
    let r = &rig.rig;
    let rate = 1.0 / rec.dt;
    let duration = rec.dt * rec.len().saturating_sub(1) as f64;
    let fastest = r.fastest_frequency();
    let block = ((r.k1 + r.k2) / r.m).sqrt() / std::f64::consts::TAU;
    let angle = ((r.k2 + r.k3) / r.big_m()).sqrt() / std::f64::consts::TAU;
    let slowest = block.min(angle);
    let problem = if !(fastest.is_finite() && fastest * SAMPLES_PER_PERIOD <= rate) {
        format!(
            "the rig's fastest mode, {fastest:.4e} Hz, is beyond what sampling at {rate} Hz resolves \
             (at least {SAMPLES_PER_PERIOD} samples a period)"
        )
    } else if !(slowest * duration >= 1.0) {
        format!("the rig's slowest body, at {slowest:.4e} Hz, completes no period in the recording's {duration} s")
    } else {
        return Ok(());
    };
    Err(Error::Input(InputError {
        file: rig.file.clone(),
        line: None,
        field: None,
        message: format!(
            "{problem}: check k1, k2, k3, m and J (block {block:.4e} Hz, angle body {angle:.4e} Hz, on their own springs) \
             for {}",
            rec.file
        ),
    }))
}

/// A friction level that a start holds at almost nothing (below a thousandth of its
/// branch's static value, as a fit drives it against its bound) is raised to a tenth of
/// that value: fitted as a logarithm, a level near zero has no gradient to come back
/// with, and the motion may well need it.
fn lift_levels(p: &mut fit::Params) {
    let statics = [p[TS_P], p[TINF_N] + p[A1] + p[A2]];
    for (i, branch) in [(TS_P, 0), (TMIN_P, 0), (TINF_N, 1), (A1, 1), (A2, 1)] {
        if p[i] < 1e-3 * statics[branch] {
            p[i] = 0.1 * statics[branch];
        }
    }
}

/// Starts from the equation-error grid besides its best fit that the refinement ranks.
const STARTS: usize = 8;

/// `p` with each branch's static value moved to the median of the values the located
/// breakaways onto it imply (`-sgn F_req - mu0 dN` at `p`'s mu0), where at least three
/// are located: the simulator breaks away where the static limit is crossed, so a
/// static value a tenth off puts every slip of a segment late or early and the start in
/// another valley, and the equation-error fit cannot see it (its guarded samples leave
/// the slip near stick out). T+ moves Ts_p; T- scales A1 and A2 together (the fast end
/// of the branch), keeping its kinetic level Tinf_n. `None` where nothing moves.
fn anchored(p: &fit::Params, breakaways: &[stick::Breakaway]) -> Option<fit::Params> {
    let mut q = *p;
    for sign in [1.0, -1.0] {
        let mut s: Vec<f64> =
            breakaways.iter().filter(|b| b.sign == sign).map(|b| -sign * b.f_req - p[MU0] * b.dn).collect();
        if s.len() < 3 {
            continue;
        }
        s.sort_by(f64::total_cmp);
        let target = s[s.len() / 2];
        if sign > 0.0 && target > p[TMIN_P] {
            q[TS_P] = target;
        } else if sign < 0.0 && target > p[TINF_N] && p[A1] + p[A2] > 0.0 {
            let scale = (target - p[TINF_N]) / (p[A1] + p[A2]);
            q[A1] *= scale;
            q[A2] *= scale;
        }
    }
    (q != *p).then_some(q)
}

/// What the base model's fit found.
pub struct BaseFit {
    pub equation_error: Fit,
    /// Where the refinement started.
    pub start: Fit,
    pub refined: Option<refine::Refined>,
}

/// The base model's fit to `signals`: the equation-error fit of both branches and mu0
/// and, at [`Stage::OutputError`], its refinement through the simulator from the best of
/// several starts. A refinement that failed is returned as its error.
pub fn fit_base(
    rig: &crate::model::BeltRig,
    signals: &[Signals],
    stage: Stage,
    settings: &Settings,
    progress: &mut dyn FnMut(&str),
) -> Result<BaseFit> {
    progress("fitting the branches (equation error)");
    let obs = all_observations(signals, rig);
    // The forces held in stick (F_req, dN), for a branch mirrored from the other.
    let held: Vec<(f64, f64)> = signals.iter().flat_map(stick::held_forces).collect();
    // A fit the data cannot support is the recordings' problem: name them.
    let files = signals.iter().map(|s| s.file.as_str()).collect::<Vec<_>>().join(", ");
    let mut equation_error = fit::fit(&obs, &[1.0; 9])
        .map_err(|e| Error::Input(InputError { file: files, line: None, field: None, message: e }))?;
    mirror_missing(&mut equation_error, &held);
    // The refinement starts from the equation-error values, except that a velocity
    // constant below the slowest slip the guarded samples saw is not something those
    // samples could tell: it starts at that speed, where the motion can move it.
    // A branch seen in a tenth of the other's samples or fewer (reversals only) gives
    // the refinement a poor start: it starts from the mirror of the other instead.
    let count = |s: f64| obs.iter().filter(|o| o.sign == s && o.u > 0.0).count();
    let (np, nn) = (count(1.0), count(-1.0));
    let mut slow: Vec<f64> = obs.iter().filter(|o| o.sign < 0.0 && o.u > 0.0).map(|o| o.u).collect();
    slow.sort_by(f64::total_cmp);
    let u5 = slow.get(slow.len() / 20).copied();
    let prepared = |params: fit::Params| {
        let mut f = Fit { params, ..equation_error.clone() };
        mirror_missing(&mut f, &held);
        if branches_identified(&f.identified) == [true; 2] && (10 * np <= nn || 10 * nn <= np) {
            let mut mirrored = f.clone();
            for i in if 10 * np <= nn { &fit::POS[..] } else { &fit::NEG[..] } {
                mirrored.identified[*i] = false;
            }
            mirror_missing(&mut mirrored, &held);
            f.params = mirrored.params;
        }
        lift_levels(&mut f.params);
        f
    };
    let mut start = prepared(equation_error.params);
    if let Some(u5) = u5 {
        let p = &mut start.params;
        p[T1] = p[T1].max(u5);
        p[T2] = p[T2].max(2.0 * p[T1]);
    }
    // Other starts from the equation-error grid, for the refinement to rank by its own
    // cost; these keep their constants below the slowest guarded slip (the motion sees
    // the slip near stick that the guarded samples leave out).
    let mut alternatives: Vec<fit::Params> =
        fit::starts(&obs, &[1.0; 9], STARTS).into_iter().map(|p| prepared(p).params).collect();
    // A branch seen in few samples is still seen: its own fit is a start too, where it
    // has the shape of a branch that lets stick-slip happen (T+ static at or above its
    // kinetic end; one rising from a static value near zero is the few samples' noise).
    let mut own = equation_error.params;
    lift_levels(&mut own);
    if own != start.params && own[TS_P] >= own[TMIN_P] {
        alternatives.insert(0, own);
    }
    // Each start also anchored to the breakaways, the equation-error start's first.
    let located: Vec<stick::Breakaway> = signals.iter().flat_map(|s| s.breakaways.iter().copied()).collect();
    let anchors: Vec<fit::Params> =
        std::iter::once(&start.params).chain(&alternatives).filter_map(|p| anchored(p, &located)).collect();
    alternatives.extend(anchors);
    let refined = match stage {
        Stage::EquationError => None,
        Stage::OutputError => {
            progress("refining through the simulator (output error)");
            let mut r = refine::refine(rig, signals, &start, &alternatives, settings)?;
            mirror_unpinned(&mut r, &held);
            Some(r)
        }
    };
    Ok(BaseFit { equation_error, start, refined })
}

/// A branch the refinement could not fit mirrors the refined other one, unless the stick
/// phases pinned its level: then the exported model is the one whose cost the refinement
/// measured, the start's shape kept.
fn mirror_unpinned(r: &mut refine::Refined, held: &[(f64, f64)]) {
    if !r.pinned {
        mirror_missing(&mut r.fit, held);
    }
}

/// The base refined again from `from`, a valley the diagnosis's fits found (the start's
/// identified branches and warnings kept), and its ranked starts with `from` first;
/// `None` where it does not end below the refinement `previous`.
pub fn refine_from(
    rig: &crate::model::BeltRig,
    signals: &[Signals],
    start: &Fit,
    from: &fit::Params,
    previous: &refine::Refined,
    settings: &Settings,
) -> Result<Option<refine::Refined>> {
    let held: Vec<(f64, f64)> = signals.iter().flat_map(stick::held_forces).collect();
    let mut r = refine::refine(rig, signals, &Fit { params: *from, ..start.clone() }, &[], settings)?;
    mirror_unpinned(&mut r, &held);
    if !(r.cost_per_sample < previous.cost_per_sample) {
        return Ok(None);
    }
    r.cost_per_sample_before = previous.cost_per_sample_before;
    r.starts.extend(previous.starts.iter().copied());
    Ok(Some(r))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Breakaways made from a law's static values (with a spread of dN and one outlier)
    /// move a start's static values onto the law's, its kinetic levels kept; with fewer
    /// than three on a branch that branch stays.
    #[test]
    fn anchoring_moves_each_static_value_onto_the_breakaways() {
        let (ts_p, static_n, mu0) = (3.63, 5.94, 1.1);
        let at = |sign: f64, dn: f64, stat: f64| stick::Breakaway {
            sample: 0,
            t: 0.0,
            stuck_for: 0.0,
            // -sgn F_req - mu0 dN = static.
            f_req: -sign * (stat + mu0 * dn),
            dn,
            sign,
        };
        let mut b: Vec<stick::Breakaway> =
            [0.1, -0.2, 0.3, 0.05].iter().map(|&dn| at(-1.0, dn, static_n)).collect();
        b.push(at(-1.0, 0.0, 50.0));
        b.extend([0.2, -0.1].iter().map(|&dn| at(1.0, dn, ts_p)));
        let start = [3.0, 0.86, 0.27, 1.42, 2.0, 1.5, 0.0342, 0.30529, mu0];
        let q = anchored(&start, &b).expect("T- moves");
        assert!((q[TINF_N] + q[A1] + q[A2] - static_n).abs() < 1e-12, "{q:?}");
        assert!((q[A1] / q[A2] - 2.0 / 1.5).abs() < 1e-12 && q[TINF_N] == 1.42);
        assert_eq!(q[TS_P], 3.0, "two breakaways onto T+ do not move it");
        b.push(at(1.0, 0.4, ts_p));
        let q = anchored(&start, &b).unwrap();
        assert!((q[TS_P] - ts_p).abs() < 1e-12 && q[TMIN_P] == 0.86);
    }
}
