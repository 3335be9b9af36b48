//! frictionid: identify friction models from stick-slip recordings of brake-like rigs,
//! simulate them exactly, and show where model and measurement disagree.
//!
//! The modules follow the data: [`io`] reads and writes files, [`model`] holds the
//! friction models of MODEL.md, [`sim`] runs them, [`report`] draws them, and
//! [`commands`] wires these into what the command line offers.

// `!(x > 0.0)` is how a range check also refuses NaN; keep it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod commands;
pub mod diagnose;
pub mod error;
pub mod identify;
pub mod io;
pub mod model;
pub mod report;
pub mod signal;
pub mod sim;

pub use error::{Error, InputError, Result, SimError};
