//! What the fits are doing, for a front end's progress line: the last step a
//! Levenberg-Marquardt fit accepted, anywhere in the process (the candidate fits of a
//! diagnosis run side by side; the line shows whichever stepped last). Only for display:
//! nothing computed reads it.

use std::sync::Mutex;

/// An accepted step: the fit's iteration and its cost, the mean squared scaled residual
/// (1 at the noise floor where the residuals are scaled by the noise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub iteration: u64,
    pub cost_per_sample: f64,
}

static LAST: Mutex<Option<Step>> = Mutex::new(None);

pub fn record(step: Step) {
    if let Ok(mut last) = LAST.lock() {
        *last = Some(step);
    }
}

/// The last step recorded since the last [`clear`].
pub fn last() -> Option<Step> {
    LAST.lock().ok().and_then(|l| *l)
}

/// Forget the last step (a new stage begins).
pub fn clear() {
    if let Ok(mut last) = LAST.lock() {
        *last = None;
    }
}
