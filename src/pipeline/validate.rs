//! `validate`: score an exported model on recordings it was not fitted to. No fitting:
//! the same loading, filtering, reconstruction and simulation as `identify`, the same
//! error measures, and the diagnosis's residual tests (whiteness, and each effect's
//! signature), so that a user sees whether the model still holds and, if not, which
//! effect the new data points to.

use crate::diagnose::driven::{driven_library, DrivenCandidate};
use crate::diagnose::residuals::Residuals;
use crate::diagnose::{effects::library, Candidate, Z_SCREEN};
use crate::error::{Error, Result};
use crate::identify::driven::{self as idd, LoopScore, Part, Processed};
use crate::identify::reconstruct::Signals;
use crate::identify::validate::{validate, Validation};
use crate::io::rig::{AnyRig, RigFile};
use crate::model::{BeltModel, DrivenModel, Model, ModelFile};
use crate::stats::ljung_box;
use std::path::{Path, PathBuf};

/// Lags of the Ljung-Box test on a residual.
const LAGS: usize = 10;

/// Whiteness of a residual already thinned to samples the filters leave independent
/// (the slip residual every derivative window, the decimated force).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Whiteness {
    pub samples: usize,
    pub lags: usize,
    pub q: f64,
    pub p: f64,
}

fn whiteness(r: &[f64]) -> Whiteness {
    let (q, p) = ljung_box(r, LAGS);
    Whiteness { samples: r.len(), lags: LAGS, q, p }
}

/// The effect whose signature stands highest above the screening threshold, if any.
fn flagged<'a>(c: impl Iterator<Item = &'a Candidate>) -> Option<String> {
    c.filter(|c| c.z > Z_SCREEN).max_by(|a, b| a.z.total_cmp(&b.z)).map(|c| c.name.clone())
}

/// A belt model scored on belt-rig recordings.
pub struct BeltScore {
    pub model: BeltModel,
    pub signals: Vec<Signals>,
    pub validations: Vec<Validation>,
    pub residuals: Residuals,
    pub candidates: Vec<Candidate>,
    pub flagged: Option<String>,
    pub whiteness: Whiteness,
}

/// A driven-mass model scored on driven-mass recordings.
pub struct DrivenScore {
    pub model: DrivenModel,
    pub signals: Vec<Processed>,
    /// Relative force error %, force residual RMS, samples.
    pub relative_error_percent: f64,
    pub rms: f64,
    pub samples: usize,
    pub loops: Vec<LoopScore>,
    pub candidates: Vec<DrivenCandidate>,
    pub flagged: Option<String>,
    pub whiteness: Whiteness,
}

pub enum Scored {
    Belt(Box<BeltScore>),
    DrivenMass(Box<DrivenScore>),
}

fn refuse(message: String) -> Error {
    Error::Usage(message)
}

/// The rig constants of `model` that differ from the rig file's, as `key: a against b`.
fn differing(model: &BeltModel, rig: &RigFile) -> Vec<String> {
    let (Ok(toml::Value::Table(m)), Ok(toml::Value::Table(r))) =
        (toml::Value::try_from(&model.rig), toml::Value::try_from(&rig.rig))
    else {
        return vec!["the rig constants could not be compared".into()];
    };
    let num = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    m.iter()
        .filter_map(|(k, a)| {
            let (a, b) = (num(a)?, r.get(k).and_then(num)?);
            let same = (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
            (!same).then(|| format!("{k}: {a} against {b}"))
        })
        .collect()
}

/// Score `mf` (read from `model_path`) on `recordings` of the rig in `rig_path`.
pub fn score(
    mf: &ModelFile,
    model_path: &Path,
    recordings: &[PathBuf],
    rig_path: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<Scored> {
    let rig = crate::io::rig::read_any_rig(rig_path)?;
    let settings = crate::identify::sim_settings();
    match (&mf.model, rig) {
        (Model::Belt(model), AnyRig::Belt(rig)) => {
            let diff = differing(model, &rig);
            if !diff.is_empty() {
                return Err(refuse(format!(
                    "the model file {} and the rig file {} describe different rigs ({}): score a model on recordings of its own rig",
                    model_path.display(),
                    rig_path.display(),
                    diff.join(", ")
                )));
            }
            let signals = crate::identify::load_signals(recordings, &rig, progress)?;
            progress("simulating against the recordings");
            let validations = signals.iter().map(|s| validate(model, s, &settings)).collect();
            progress("residual tests");
            let (sigs, residuals) = crate::diagnose::screen(model, &signals, None);
            let lib = library();
            let candidates: Vec<Candidate> =
                sigs.into_iter().map(|(i, s)| Candidate::screened(lib[i].name(), s.z, s.detail)).collect();
            let slip: Vec<f64> = residuals.slip.iter().map(|s| s.resid).collect();
            Ok(Scored::Belt(Box::new(BeltScore {
                model: model.clone(),
                validations,
                flagged: flagged(candidates.iter()),
                candidates,
                whiteness: whiteness(&slip),
                residuals,
                signals,
            })))
        }
        (Model::DrivenMass(model), AnyRig::DrivenMass(rig)) => {
            let mut signals = Vec::new();
            for path in recordings {
                progress(&format!("loading {}", path.display()));
                let rec = crate::io::driven::load_driven_recording(path, &rig)?;
                signals.push(idd::process(&rec, &rig)?);
            }
            let (y, p) = idd::forces(model, &signals, Part::All)?;
            let e: Vec<f64> = y.iter().zip(&p).map(|(y, p)| y - p).collect();
            let rss: f64 = e.iter().map(|v| v * v).sum();
            let yss: f64 = y.iter().map(|v| v * v).sum();
            progress("closed-loop simulation");
            let loops = signals
                .iter()
                .filter_map(|s| idd::closed_loop(model, s, &rig, &settings))
                .collect::<Result<Vec<_>>>()?;
            let (candidates, _, _, _) =
                crate::diagnose::driven::screen(model, &signals, &driven_library(), None)?;
            Ok(Scored::DrivenMass(Box::new(DrivenScore {
                model: model.clone(),
                relative_error_percent: idd::relative_error_percent(rss, yss),
                rms: (rss / e.len().max(1) as f64).sqrt(),
                samples: e.len(),
                loops,
                flagged: flagged(candidates.iter().map(|c| &c.scores)),
                candidates,
                whiteness: whiteness(&e),
                signals,
            })))
        }
        (m, r) => {
            let rig_kind = r.kind();
            Err(refuse(format!(
                "the model file {} is of kind `{}` but the rig file {} is of kind `{rig_kind}`: a model is scored on recordings of its own rig kind",
                model_path.display(),
                m.kind(),
                rig_path.display()
            )))
        }
    }
}
