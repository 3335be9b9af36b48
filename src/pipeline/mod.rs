//! The orchestration above the stages: each command's run from files to typed results,
//! per rig kind. Stages (`io`, `signal`, `identify`, `diagnose`) never import it;
//! `report` renders what it returns.

pub mod belt;
pub mod driven;
pub mod slider;
pub mod validate;
