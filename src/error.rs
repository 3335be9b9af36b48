//! Errors that reach the user: each names where the problem is (file, line, field) or,
//! for a simulation, the time and the state at which it stopped.

use std::fmt;
use std::path::PathBuf;

/// A problem in a file the user gave us.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    pub file: String,
    pub line: Option<usize>,
    pub field: Option<String>,
    pub message: String,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(l) = self.line {
            write!(f, ": line {l}")?;
        }
        if let Some(k) = &self.field {
            write!(f, ": `{k}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

/// A simulation that could not go on.
#[derive(Debug, Clone, PartialEq)]
pub struct SimError {
    pub t: f64,
    pub message: String,
    pub state: String,
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "simulation stopped at t = {:.9} s: {} (state: {})", self.t, self.message, self.state)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{0}")]
    Input(InputError),
    #[error("{0}")]
    Sim(SimError),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Usage(String),
    /// A fit whose solver failed (a trial model the simulator could not run at all, a
    /// Jacobian not a number): the data and the model, not the command line.
    #[error("{0}")]
    Fit(String),
}

impl From<InputError> for Error {
    fn from(e: InputError) -> Self {
        Error::Input(e)
    }
}

impl From<SimError> for Error {
    fn from(e: SimError) -> Self {
        Error::Sim(e)
    }
}

pub type Result<T> = std::result::Result<T, Error>;
