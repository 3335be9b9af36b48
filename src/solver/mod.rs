//! Nonlinear least squares shared by every fitting stage.

pub mod lm;
