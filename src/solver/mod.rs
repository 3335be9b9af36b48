//! Nonlinear least squares shared by every fitting stage, and what they report while
//! they run.

pub mod lm;
pub mod progress;
