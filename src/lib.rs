//! frictionid: identify friction models from stick-slip recordings of brake-like rigs,
//! simulate them exactly, and show where model and measurement disagree.
//!
//! The modules follow the data: [`model`] holds the friction models of docs/MODEL.md,
//! [`signal`] filters and differentiates, [`io`] reads and writes their files, [`sim`]
//! runs them, [`sweep`] maps where they stick-slip, [`solver`] and [`stats`] serve the
//! fits and tests, [`identify`] fits them, [`diagnose`] traces what they miss,
//! [`pipeline`] runs each command's stages in that order per rig kind, [`report`] draws
//! what it returns, and [`commands`] wires these into what the command line offers. No
//! module imports one later in that order.

// `!(x > 0.0)` is how a range check also refuses NaN; keep it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod commands;
pub mod diagnose;
pub mod error;
pub mod identify;
pub mod io;
pub mod model;
pub mod pipeline;
pub mod report;
pub mod signal;
pub mod sim;
pub mod solver;
pub mod stats;
pub mod sweep;

pub use error::{Error, InputError, Result, SimError};
