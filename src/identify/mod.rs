//! `identify`: from recorded block and angle signals to an identified friction model.
//!
//! The stages follow the data: load (`io::rig`), filter and differentiate and
//! reconstruct the friction force ([`reconstruct`]), fit the branches by equation error
//! ([`fit`]), refine them through the simulator by output error ([`refine`]), and
//! validate the result by simulation ([`validate`]).

pub mod driven;
pub mod fit;
pub mod lm;
pub mod reconstruct;
pub mod refine;
pub mod score;
pub mod stick;
pub mod validate;

use crate::error::{Error, InputError, Result};
use crate::io::rig::{self, RigFile};
use crate::model::{BeltFriction, BeltModel, Effects, Model, ModelFile, SimulationSpec, TMinus, TPlus};
use crate::sim::Settings;
use fit::{Fit, Obs, NAMES};
use reconstruct::Signals;
use std::collections::BTreeMap;
use std::path::PathBuf;
use validate::Validation;

/// Which stage produces the exported numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// The fit to the reconstructed friction force only.
    EquationError,
    /// That fit refined through the simulator against the measured x and phi.
    OutputError,
}

#[derive(Clone, Debug)]
pub struct Options {
    pub recordings: Vec<PathBuf>,
    pub rig: PathBuf,
    pub stage: Stage,
    /// Trace the residual to a missing effect ; on by default on the command line.
    pub diagnose: bool,
    /// The work budget in simulations of every recording ([`PASSES`] if `None`).
    pub budget: Option<f64>,
}

/// Everything an identify run found.
pub struct Identified {
    pub rig: RigFile,
    pub signals: Vec<Signals>,
    pub equation_error: Fit,
    pub refined: Option<refine::Refined>,
    /// The base model (from the last stage run).
    pub base_model: ModelFile,
    pub validations: Vec<Validation>,
    /// What the diagnosis found, and the augmented model's validation.
    pub diagnosis: Option<crate::diagnose::Diagnosis>,
    pub augmented_model: Option<ModelFile>,
    pub augmented_validations: Vec<Validation>,
    pub warnings: Vec<String>,
    /// What the simulations cost against their budget.
    pub work: Work,
}

/// The integration steps one identify took, and its budget, both also in passes
/// (simulations of every recording at [`PASS_STEPS`] steps a period of the fastest mode).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Work {
    pub steps: u64,
    pub passes: f64,
    pub budget_passes: f64,
}

impl Identified {
    /// The model a run exports: the augmented one when the diagnosis added an effect.
    pub fn exported(&self) -> &ModelFile {
        self.augmented_model.as_ref().unwrap_or(&self.base_model)
    }

    /// The final parameter values and their standard errors.
    pub fn final_fit(&self) -> &Fit {
        self.refined.as_ref().map_or(&self.equation_error, |r| &r.fit)
    }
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
            mu0: p[8],
            t_plus: TPlus { ts_p: p[0], tmin_p: p[1], vmax_p: p[2] },
            t_minus: TMinus { tinf_n: p[3], a1: p[4], a2: p[5], t1: p[6], t2: p[7] },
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
pub fn branches_identified(identified: &[bool; 9]) -> [bool; 2] {
    [identified[..3].iter().any(|&b| b), identified[3..8].iter().any(|&b| b)]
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
    let mu0 = fit.params[8];
    // The largest force held in stick towards v_rel < 0 (upper limit, T-) and > 0 (T+).
    let held = |sign: f64| held_forces.iter().map(|&(f, dn)| -sign * f - mu0 * dn).fold(0.0f64, f64::max);
    let [pos, neg] = branches_identified(&fit.identified);
    let p = &mut fit.params;
    if !pos && neg {
        p[0] = (p[3] + p[4] + p[5]).max(1.1 * held(1.0));
        p[1] = p[3];
        p[2] = 3.0 * p[7];
    } else if !neg && pos {
        let drop = (p[0] - p[1]).max(0.0);
        p[3] = p[1];
        p[4] = 0.5 * drop;
        p[5] = 0.5 * drop;
        p[6] = p[2] / 10.0;
        p[7] = p[2];
        let need = 1.1 * held(-1.0) - (p[3] + p[4] + p[5]);
        if need > 0.0 {
            p[4] += 0.5 * need;
            p[5] += 0.5 * need;
        }
    }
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

/// Simulations of every recording that one identify may spend, at [`PASS_STEPS`] steps
/// a period of the rig's fastest mode: a fit and diagnosis take a few hundred (their
/// iterations and candidates are capped); a rig whose every simulation is far longer
/// than that estimate would otherwise run for hours.
pub const PASSES: f64 = 4000.0;
/// Steps a period of the fastest mode that one pass is counted at: some three times
/// what a simulation of stick-slip takes.
const PASS_STEPS: f64 = 300.0;

/// The integration steps all simulations of one identify on `signals` share.
fn budget(
    signals: &[Signals],
    rig: &crate::model::BeltRig,
    passes: f64,
) -> std::sync::Arc<crate::sim::Budget> {
    let pass: f64 = signals
        .iter()
        .map(|s| 2_000.0 + PASS_STEPS * (s.t[s.t.len() - 1] - s.t[0]) * rig.fastest_frequency())
        .sum();
    crate::sim::Budget::new((passes * pass).min(u64::MAX as f64) as u64)
}

/// An error naming the recordings and the stage where the budget ran out: past it the
/// simulations failed and whatever the stage returned is not a result.
fn within_budget(budget: &crate::sim::Budget, passes: f64, stage: &str, signals: &[Signals]) -> Result<()> {
    if !budget.exhausted() {
        return Ok(());
    }
    Err(Error::Input(InputError {
        file: signals.iter().map(|s| s.file.as_str()).collect::<Vec<_>>().join(", "),
        line: None,
        field: None,
        message: format!(
            "identify stopped in {stage}: its simulations spent their budget of {} integration steps \
             ({passes} simulations of every recording at {PASS_STEPS} steps a period of the rig's fastest mode, \
             `--budget`); no model is written (check the rig's constants against the recording)",
            budget.steps()
        ),
    }))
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
                    sig.info.stick_threshold,
                    sig.info.window,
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

/// How far beyond a recording's own scales a fitted value may lie before it is refused
/// as absurd: a friction level a thousand times the largest spring force the rig held,
/// a velocity constant a thousand times the fastest slip, a mu0 whose dN term would be.
const ABSURD: f64 = 1e3;

/// Every base parameter finite, positive and within [`ABSURD`] times the recordings'
/// physical scales; otherwise an error naming the parameter, its value and the scale
/// (a fit that ran away must not be written as a model).
fn within_scales(p: &fit::Params, signals: &[Signals], rig: &crate::model::BeltRig) -> Result<()> {
    let force = signals.iter().map(Signals::force_scale).fold(0.0, f64::max);
    let speed = signals.iter().flat_map(|s| s.v_rel.iter().map(|v| v.abs())).fold(0.0, f64::max);
    let dn = signals.iter().map(|s| rig.k3 * s.y_scale + rig.c2 * s.v_b.abs()).fold(0.0, f64::max);
    for (i, name) in NAMES.iter().enumerate() {
        let (scale, unit) = match i {
            2 | 6 | 7 => (speed, "m/s, the fastest slip"),
            8 => (force / dn.max(f64::MIN_POSITIVE), ", the largest spring force over the largest dN"),
            _ => (force, "N, the largest spring force"),
        };
        if !(p[i].is_finite() && p[i] >= 0.0 && p[i] <= ABSURD * scale.max(f64::MIN_POSITIVE)) {
            let files = signals.iter().map(|s| s.file.as_str()).collect::<Vec<_>>().join(", ");
            return Err(Error::Input(InputError {
                file: files,
                line: None,
                field: Some(name.to_string()),
                message: format!(
                    "the fit ran away: {name} = {:e}, beyond {ABSURD:e} times the recording's scale ({scale:.4e} {unit}); \
                     no model is written (check the rig's constants and the belt velocity)",
                    p[i]
                ),
            }));
        }
    }
    Ok(())
}

/// A friction level that a start holds at almost nothing (below a thousandth of its
/// branch's static value, as a fit drives it against its bound) is raised to a tenth of
/// that value: fitted as a logarithm, a level near zero has no gradient to come back
/// with, and the motion may well need it.
fn lift_levels(p: &mut fit::Params) {
    let statics = [p[0], p[3] + p[4] + p[5]];
    for (i, branch) in [(0, 0), (1, 0), (3, 1), (4, 1), (5, 1)] {
        if p[i] < 1e-3 * statics[branch] {
            p[i] = 0.1 * statics[branch];
        }
    }
}

/// Starts from the equation-error grid besides its best fit that the refinement ranks.
const STARTS: usize = 8;

/// Run identify on recordings of one rig.
pub fn identify(opts: &Options, progress: &mut dyn FnMut(&str)) -> Result<Identified> {
    identify_with(opts, rig::read_rig(&opts.rig)?, progress)
}

/// [`identify`] with the rig file read already (from `opts.rig`): each input is read once.
pub fn identify_with(opts: &Options, rig: RigFile, progress: &mut dyn FnMut(&str)) -> Result<Identified> {
    let inputs: Vec<&std::path::Path> = opts.recordings.iter().map(|p| p.as_path()).collect();
    let mut warnings = rig.unused_entries(&inputs);
    let signals = load_signals(&opts.recordings, &rig, progress)?;
    progress("fitting the branches (equation error)");
    let obs = all_observations(&signals, &rig.rig);
    // The forces held in stick (F_req, dN), for a branch mirrored from the other.
    let held: Vec<(f64, f64)> = signals.iter().flat_map(stick::held_forces).collect();
    // A fit the data cannot support is the recordings' problem: name them.
    let files = signals.iter().map(|s| s.file.as_str()).collect::<Vec<_>>().join(", ");
    let mut equation_error = fit::fit(&obs, &[1.0; 9])
        .map_err(|e| Error::Input(InputError { file: files, line: None, field: None, message: e }))?;
    mirror_missing(&mut equation_error, &held);
    let passes = opts.budget.unwrap_or(PASSES);
    let budget = budget(&signals, &rig.rig, passes);
    let settings = sim_settings().with_budget(budget.clone());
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
            for i in if 10 * np <= nn { 0..3 } else { 3..8 } {
                mirrored.identified[i] = false;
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
        p[6] = p[6].max(u5);
        p[7] = p[7].max(2.0 * p[6]);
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
    if own != start.params && own[0] >= own[1] {
        alternatives.insert(0, own);
    }
    let refined = match opts.stage {
        Stage::EquationError => None,
        Stage::OutputError => {
            progress("refining through the simulator (output error)");
            let r = refine::refine(&rig.rig, &signals, &start, &alternatives, &settings);
            within_budget(&budget, passes, "the output-error refinement", &signals)?;
            let mut r = r?;
            mirror_missing(&mut r.fit, &held);
            Some(r)
        }
    };
    let last = refined.as_ref().map_or(&equation_error, |r| &r.fit);
    within_scales(&last.params, &signals, &rig.rig)?;
    warnings.extend(last.warnings.iter().cloned());
    let model = belt_model(&rig.rig, &last.params);
    progress("validating by simulation");
    let mut validations = Vec::new();
    for s in &signals {
        validations.push(validate::validate(&model, s, &settings));
    }
    within_budget(&budget, passes, "the validation", &signals)?;
    for v in &validations {
        if v.horizons == 0 {
            let file =
                signals.iter().find(|s| s.name == v.recording).map_or(String::new(), |s| s.file.clone());
            return Err(Error::Input(InputError {
                file,
                line: None,
                field: None,
                message: format!(
                    "the identified model cannot be simulated on this recording: all {} validation run(s) failed; \
                     no model is written (check the rig's constants)",
                    v.failed
                ),
            }));
        }
        if v.failed > 0 {
            warnings.push(format!(
                "{}: the simulator could not finish {} validation run(s) with this model",
                v.recording, v.failed
            ));
        }
    }
    let stderr = NAMES
        .iter()
        .zip(last.stderr.iter())
        .filter(|(_, s)| s.is_finite())
        .map(|(n, s)| (n.to_string(), *s))
        .collect();
    let first = &signals[0];
    let model = ModelFile {
        model: Model::Belt(model),
        stderr,
        simulation: SimulationSpec {
            v_b: Some(first.v_b),
            duration: Some(first.t[first.t.len() - 1] - first.t[0]),
            rate: Some(1.0 / first.dt),
            initial: None,
            drive: None,
        },
    };
    let (mut diagnosis, mut augmented_model, mut augmented_validations) = (None, None, Vec::new());
    if opts.diagnose && opts.stage == Stage::OutputError {
        progress("diagnosing the residual");
        let d = crate::diagnose::diagnose(
            &rig.rig,
            &signals,
            &last.params,
            &start.params,
            &last.identified,
            refined.as_ref(),
            &settings,
        );
        within_budget(&budget, passes, "the diagnosis", &signals)?;
        let mut d = d?;
        if let Some(a) = d.augmented.as_mut() {
            if a.fit.capped {
                // No promise about an optimum the refit did not reach.
                a.fit.stderr.iter_mut().for_each(|s| *s = f64::NAN);
                warnings.push(format!(
                    "the refit of the model with {} stopped at its cap of {} iterations before its convergence tests held: \
                     its parameters may still be off their optimum, and no standard errors are given",
                    a.effect, a.fit.iterations
                ));
            }
        }
        if let Some(a) = &d.augmented {
            for s in &signals {
                augmented_validations.push(validate::validate(&a.model, s, &settings));
            }
            let mut mf = model.clone();
            mf.model = Model::Belt(a.model.clone());
            let names = NAMES.iter().map(|n| n.to_string()).chain(
                crate::diagnose::effects::library()
                    .into_iter()
                    .find(|e| e.name() == a.effect)
                    .map(|e| e.params().iter().map(|p| p.name.to_string()).collect::<Vec<_>>())
                    .unwrap_or_default(),
            );
            // Effect parameters share names across effects (tau), so the file keys
            // only the base parameters' standard errors.
            mf.stderr = names
                .zip(&a.fit.stderr)
                .take(9)
                .filter(|(_, s)| s.is_finite())
                .map(|(n, s)| (n, *s))
                .collect();
            within_scales(&a.base, &signals, &rig.rig)?;
            augmented_model = Some(mf);
        }
        diagnosis = Some(d);
    }
    within_budget(&budget, passes, "the validation of the augmented model", &signals)?;
    let work = Work {
        steps: budget.spent(),
        passes: passes * budget.spent() as f64 / budget.steps().max(1) as f64,
        budget_passes: passes,
    };
    Ok(Identified {
        rig,
        signals,
        equation_error,
        refined,
        base_model: model,
        validations,
        diagnosis,
        augmented_model,
        augmented_validations,
        warnings,
        work,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fitted value beyond the recording's scales is an error naming the parameter;
    /// the true model's values pass.
    #[test]
    fn a_runaway_value_is_refused_by_name() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let rig = rig::read_rig(&root.join("fixtures/models/si_rig.toml")).unwrap();
        let signals =
            load_signals(&[root.join("fixtures/models/si_pos_noisy.csv")], &rig, &mut |_| {}).unwrap();
        let truth = [3.63, 0.86, 0.27, 1.42, 2.3929, 2.1271, 0.0342, 0.30529, 1.1];
        assert!(within_scales(&truth, &signals, &rig.rig).is_ok());
        for (i, bad) in [(1, 2.5e291), (7, f64::INFINITY), (2, f64::NAN), (4, -1.0)] {
            let mut p = truth;
            p[i] = bad;
            let Err(Error::Input(e)) = within_scales(&p, &signals, &rig.rig) else { panic!("{bad} passed") };
            assert_eq!(e.field.as_deref(), Some(NAMES[i]), "{}", e.message);
        }
    }
}
