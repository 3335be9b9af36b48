//! `identify`: from recorded block and angle signals to an identified friction model.

pub mod fit;
pub mod lm;
