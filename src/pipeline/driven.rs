//! `identify` on the driven-mass rig: load -> process -> least squares -> diagnose ->
//! closed-loop validation.

use crate::error::Result;
use crate::identify::driven::{
    closed_loop, fit_force, process, Family, ForceFit, LoopScore, Part, Processed, BASE,
};
use crate::io::driven::DrivenRigFile;
use crate::model::DrivenModel;

/// Everything `identify` found on driven-mass recordings.
#[derive(Clone, Debug)]
pub struct DrivenIdentified {
    pub signals: Vec<Processed>,
    pub base: ForceFit,
    pub diagnosis: Option<crate::diagnose::driven::DrivenDiagnosis>,
    pub base_loops: Vec<LoopScore>,
    pub augmented_loops: Vec<LoopScore>,
    pub warnings: Vec<String>,
}

impl DrivenIdentified {
    pub fn augmented(&self) -> Option<&ForceFit> {
        self.diagnosis.as_ref().and_then(|d| d.augmented.as_ref())
    }
    /// The fit exported as the model file: the augmented one when an effect was found.
    pub fn exported(&self) -> &ForceFit {
        self.augmented().unwrap_or(&self.base)
    }
}

/// Load, process, fit, diagnose and validate driven-mass recordings.
pub fn identify_driven(
    recordings: &[std::path::PathBuf],
    rig: &DrivenRigFile,
    diagnose: bool,
    progress: &mut dyn FnMut(&str),
) -> Result<DrivenIdentified> {
    let mut signals = Vec::new();
    for path in recordings {
        progress(&format!("loading {}", path.display()));
        let rec = crate::io::driven::load_driven_recording(path, rig)?;
        signals.push(process(&rec, rig)?);
    }
    let mut warnings = Vec::new();
    for s in &signals {
        let moving = s.qd.iter().filter(|v| v.abs() > 0.0).count();
        let pos = s.qd.iter().filter(|v| **v > 0.0).count();
        if pos == 0 || pos == moving {
            warnings.push(format!(
                "{}: the mass moves in one direction only; Fc and the offset cannot be told apart",
                s.file
            ));
        }
    }
    progress("least squares on the inverse dynamic model");
    // The base is solved exactly inside fit_force; its start is only the vector's shape.
    let base = fit_force(Family { effect: None }, &signals, Part::All, &[0.0; BASE.len()])?;
    let diagnosis = if diagnose {
        progress("diagnosis");
        Some(crate::diagnose::driven::diagnose_driven(&base, &signals)?)
    } else {
        None
    };
    let settings = crate::identify::sim_settings();
    let loops = |m: &DrivenModel| -> Result<Vec<LoopScore>> {
        signals.iter().filter_map(|s| closed_loop(m, s, rig, &settings)).collect()
    };
    progress("closed-loop validation");
    let base_loops = loops(&base.model)?;
    let augmented_loops = match diagnosis.as_ref().and_then(|d| d.augmented.as_ref()) {
        Some(a) => loops(&a.model)?,
        None => Vec::new(),
    };
    if rig.controller.is_none() {
        warnings.push(format!(
            "{}: no [controller]: the closed-loop validation is skipped (only the force is compared)",
            rig.file
        ));
    }
    Ok(DrivenIdentified { signals, base, diagnosis, base_loops, augmented_loops, warnings })
}
