//! `identify` on the belt rig: load -> signal -> identify -> validate -> diagnose, with
//! one work budget for every simulation of the run, and every number checked against
//! the recording's scales before it can be written.

use crate::error::{Error, InputError, Result};
use crate::identify::fit::{self, Fit, NAMES};
use crate::identify::reconstruct::Signals;
use crate::identify::validate::{self, Validation};
use crate::identify::{self, belt_model, load_signals, refine, sim_settings, BaseFit, Stage};
use crate::io::rig::RigFile;
use crate::model::{Model, ModelFile, SimulationSpec};
use std::path::PathBuf;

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

    /// The exported model's output-error cost per scored sample (1 is the noise floor):
    /// the augmented refit's where an effect was added, else the refinement's; `None`
    /// without a refinement.
    pub fn exported_cost(&self) -> Option<f64> {
        let augmented = self.diagnosis.as_ref().and_then(|d| d.augmented.as_ref());
        augmented.map(|a| a.fit.cost_per_sample).or(self.refined.as_ref().map(|r| r.cost_per_sample))
    }

    /// The exported model's cost where it exceeds [`MISFIT`] (the residual variance over
    /// the noise's): then it does not explain the recording, whatever the diagnosis
    /// selected.
    pub fn misfit(&self) -> Option<f64> {
        self.exported_cost().filter(|&c| c > MISFIT)
    }
}

pub use crate::identify::refine::MISFIT;

/// Simulations of every recording that one identify may spend, at [`PASS_STEPS`] steps
/// a period of the rig's fastest mode. On rigs drawn at random a fit with its diagnosis
/// takes a median of about 60 and, where a selected effect's refit above the noise floor
/// ranks the base's starts again, thousands (their iterations and candidates are capped);
/// a rig whose every simulation is far longer than that estimate would otherwise run
/// for hours.
pub const PASSES: f64 = 10_000.0;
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

/// The recordings' files, for an error about all of them.
fn files(signals: &[Signals]) -> String {
    signals.iter().map(|s| s.file.as_str()).collect::<Vec<_>>().join(", ")
}

/// An error naming the recordings and the stage where the budget ran out: past it the
/// simulations failed and whatever the stage returned is not a result.
fn within_budget(budget: &crate::sim::Budget, passes: f64, stage: &str, signals: &[Signals]) -> Result<()> {
    if !budget.exhausted() {
        return Ok(());
    }
    Err(Error::Input(InputError {
        file: files(signals),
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
    let dn = signals.iter().map(|s| rig.dn(s.y_scale, s.v_b.abs())).fold(0.0, f64::max);
    for (i, name) in NAMES.iter().enumerate() {
        let (scale, unit) = match i {
            _ if fit::SPEEDS.contains(&i) => (speed, "m/s, the fastest slip"),
            fit::MU0 => (force / dn.max(f64::MIN_POSITIVE), ", the largest spring force over the largest dN"),
            _ => (force, "N, the largest spring force"),
        };
        if !(p[i].is_finite() && p[i] >= 0.0 && p[i] <= ABSURD * scale.max(f64::MIN_POSITIVE)) {
            return Err(Error::Input(InputError {
                file: files(signals),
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

/// Run identify on recordings of one belt rig: load, fit the base model, validate it by
/// simulation, diagnose its residual, and gather what a report shows.
pub fn identify(opts: &Options, progress: &mut dyn FnMut(&str)) -> Result<Identified> {
    identify_with(opts, crate::io::rig::read_rig(&opts.rig)?, progress)
}

/// What one base fit exports: its model file, validated on every recording, the
/// warnings of the fit and of the validations, and what its uncertainty tells.
struct Exported {
    model: ModelFile,
    validations: Vec<Validation>,
    warnings: Vec<String>,
    uncertainty: Vec<String>,
}

fn exported_base(
    rig: &RigFile,
    signals: &[Signals],
    last: &Fit,
    settings: &crate::sim::Settings,
    budget: &crate::sim::Budget,
    passes: f64,
    progress: &mut dyn FnMut(&str),
) -> Result<Exported> {
    let mut warnings = Vec::new();
    within_scales(&last.params, signals, &rig.rig)?;
    // What the data cannot tell of the exported model's constants: the base model's
    // until an effect is added, then the augmented fit's own.
    let uncertain = |w: &&crate::identify::fit::Warning| w.about == crate::identify::fit::About::Uncertainty;
    warnings.extend(last.warnings.iter().filter(|w| !uncertain(w)).map(|w| w.text.clone()));
    let uncertainty: Vec<String> = last.warnings.iter().filter(uncertain).map(|w| w.text.clone()).collect();
    let model = belt_model(&rig.rig, &last.params);
    progress("validating by simulation");
    let mut validations = Vec::new();
    for s in signals {
        validations.push(validate::validate(&model, s, settings));
    }
    within_budget(budget, passes, "the validation", signals)?;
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
                "{}: the simulator could not finish {} validation run(s) with this model (first: {})",
                v.recording,
                v.failed,
                v.failure.as_deref().unwrap_or("no reason given")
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
    Ok(Exported { model, validations, warnings, uncertainty })
}

/// [`identify`] with the rig file read already (from `opts.rig`): each input is read once.
pub fn identify_with(opts: &Options, rig: RigFile, progress: &mut dyn FnMut(&str)) -> Result<Identified> {
    let inputs: Vec<&std::path::Path> = opts.recordings.iter().map(|p| p.as_path()).collect();
    let mut warnings = rig.unused_entries(&inputs);
    let signals = load_signals(&opts.recordings, &rig, progress)?;
    let passes = opts.budget.unwrap_or(PASSES);
    let budget = budget(&signals, &rig.rig, passes);
    let settings = sim_settings().with_budget(budget.clone());
    let base = identify::fit_base(&rig.rig, &signals, opts.stage, &settings, progress);
    within_budget(&budget, passes, "the base model's fit", &signals)?;
    let BaseFit { equation_error, start, mut refined } = base?;
    let exported = |refined: &Option<refine::Refined>, progress: &mut dyn FnMut(&str)| {
        let last = refined.as_ref().map_or(&equation_error, |r| &r.fit);
        exported_base(&rig, &signals, last, &settings, &budget, passes, progress)
    };
    let Exported { mut model, mut validations, warnings: mut base_warnings, mut uncertainty } =
        exported(&refined, progress)?;
    let rig_warnings = warnings.len();
    let (mut diagnosis, mut augmented_model, mut augmented_validations) = (None, None, Vec::new());
    if opts.diagnose && opts.stage == Stage::OutputError {
        let diagnosed = |refined: &Option<refine::Refined>, progress: &mut dyn FnMut(&str)| {
            progress("diagnosing the residual");
            let last = refined.as_ref().map_or(&equation_error, |r| &r.fit);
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
            d.map_err(|e| match e {
                Error::Fit(message) => Error::Input(InputError {
                    file: files(&signals),
                    line: None,
                    field: None,
                    message: format!("the diagnosis could not fit a candidate: {message}"),
                }),
                e => e,
            })
        };
        let mut d = diagnosed(&refined, progress)?;
        // A better valley of the base model itself, found by the candidates' fits: the
        // base is refined again from there and diagnosed anew (once).
        let again = match (d.rebased.take(), &refined) {
            (Some(from), Some(previous)) => {
                progress("refining the base again, from where the diagnosis found it lower");
                identify::refine_from(&rig.rig, &signals, &start, &from, previous, &settings)
            }
            _ => Ok(None),
        };
        within_budget(&budget, passes, "the base model's second refinement", &signals)?;
        if let Some(r) = again? {
            refined = Some(r);
            Exported { model, validations, warnings: base_warnings, uncertainty } =
                exported(&refined, progress)?;
            d = diagnosed(&refined, progress)?;
        }
        if let Some(a) = d.augmented.as_mut() {
            let mut judged = Vec::new();
            if a.fit.capped {
                // No promise about an optimum the refit did not reach.
                a.fit.stderr.iter_mut().for_each(|s| *s = f64::NAN);
                a.fit.cov = None;
                warnings.push(format!(
                    "the refit of the model with {} stopped at its cap of {} iterations before its convergence tests held: \
                     its parameters may still be off their optimum, and no standard errors are given",
                    a.effect, a.fit.iterations
                ));
            } else if let Some(cov) = &a.fit.cov {
                let names = a.names();
                crate::identify::fit::judge(cov, &a.fit.theta, &names, &mut a.fit.stderr, true, &mut judged);
                use crate::identify::fit::{TMIN_P, VMAX_P};
                if a.fit.stderr[TMIN_P].is_finite() {
                    if let Some(told) = a.untold_kink.clone() {
                        a.fit.stderr[TMIN_P] = f64::NAN;
                        a.fit.stderr[VMAX_P] = f64::NAN;
                        judged.push(told);
                    } else {
                        let fastest = crate::identify::refine::fastest_forward_slip(&signals);
                        crate::identify::refine::extrapolated_kink(
                            a.fit.free.contains(&VMAX_P),
                            &a.fit.theta,
                            fastest,
                            &mut a.fit.stderr,
                            &mut judged,
                        );
                    }
                }
            }
            uncertainty = judged.into_iter().map(|w| w.text).collect();
        }
        if let Some(a) = &d.augmented {
            for s in &signals {
                augmented_validations.push(validate::validate(&a.model, s, &settings));
            }
            let mut mf = model.clone();
            mf.model = Model::Belt(a.model.clone());
            // (The model holds one effect: its parameters' names are its own.)
            mf.stderr = a
                .names()
                .into_iter()
                .zip(&a.fit.stderr)
                .filter(|(_, s)| s.is_finite())
                .map(|(n, s)| (n, *s))
                .collect();
            within_scales(&a.base, &signals, &rig.rig)?;
            augmented_model = Some(mf);
        }
        diagnosis = Some(d);
    }
    within_budget(&budget, passes, "the validation of the augmented model", &signals)?;
    warnings.splice(rig_warnings..rig_warnings, base_warnings);
    warnings.extend(uncertainty);
    let work = Work {
        steps: budget.spent(),
        passes: passes * budget.spent() as f64 / budget.steps().max(1) as f64,
        budget_passes: passes,
    };
    let mut id = Identified {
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
    };
    if let Some(cost) = id.misfit() {
        let (found, lacks) = match id.diagnosis.as_ref().map(|d| d.selected.as_deref()) {
            Some(Some(e)) => (format!(", even with `{e}` added"), "a second effect"),
            Some(None) => (
                ", and none of the effects fitted explained the rest".into(),
                "an effect outside the library",
            ),
            None => (", and the diagnosis did not run".into(), "an effect (run the diagnosis)"),
        };
        id.warnings.push(format!(
            "the exported model does not explain the recording: its simulation leaves a residual variance {cost:.1} \
             times the sensor noise's (cost per sample; 1 is the noise floor){found}. It lacks {lacks}, or its fit \
             ended off the optimum; read its constants and standard errors as those of a model that misfits"
        ));
    }
    Ok(id)
}

/// The longest run of a point of identify's stability map [s].
const MAP_DURATION: f64 = 30.0;

/// The exported model's stability map over belt speeds around the recordings': for each
/// belt direction recorded, from a quarter to two and a half times the fastest recorded
/// |v_b|, 24 points, each run at most [`MAP_DURATION`].
pub fn stability(id: &Identified) -> Vec<crate::sweep::Map> {
    use crate::sweep::{self, belt::BeltPoint, Axis, Settle};
    let Model::Belt(model) = &id.exported().model else { return Vec::new() };
    let fastest =
        |sign: f64| id.signals.iter().map(|s| s.v_b * sign).filter(|v| *v > 0.0).fold(0.0, f64::max);
    [1.0, -1.0]
        .into_iter()
        .filter(|&sign| fastest(sign) > 0.0)
        .filter_map(|sign| {
            let v = fastest(sign) * sign;
            let axis = Axis {
                name: "v_b".into(),
                values: (0..24).map(|i| v * (0.25 + 2.25 * i as f64 / 23.0)).collect(),
            };
            // A fitted model gone stiff is cut short, not integrated slowly.
            let settings = identify::bounded(&sim_settings(), &model.rig, MAP_DURATION, 3000.0);
            let rig = BeltPoint { model: model.clone(), v_b: v, initial: Default::default(), settings };
            sweep::sweep(&rig, &[axis], &Settle { t_max: MAP_DURATION, tol: 1e-4 }, &|_, _| {}).ok()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fitted value beyond the recording's scales is an error naming the parameter;
    /// the true model's values pass.
    #[test]
    fn a_runaway_value_is_refused_by_name() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let rig = crate::io::rig::read_rig(&root.join("fixtures/models/si_rig.toml")).unwrap();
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
