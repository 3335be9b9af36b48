//! Rig files and recordings of the driven-mass rig (docs/MODEL.md, the driven-mass rig): position and drive
//! force channels (a voltage with its gain is a channel with a scale), the controller
//! that made the recording (for the closed-loop simulation), and the processing: the
//! same sampling, filter and derivative settings as the belt rig, with the Butterworth
//! filter and central differences of the EMPS benchmark available beside the defaults.

use super::rig::{
    check_names, check_processing, load_channels, stem, Channel, DerivativeSpec, FilterSpec, Sampling,
};
use super::tomlfile::{self, Checks, ANY, POSITIVE};
use crate::error::{InputError, Result};
use serde::Deserialize;
use std::path::Path;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivenChannels {
    #[serde(default = "default_t")]
    pub t: Channel,
    /// Position [m].
    pub q: Channel,
    /// Drive force [N].
    pub u: Channel,
    /// The controller's reference position [m], for the closed-loop simulation.
    pub reference: Option<Channel>,
    /// A recorded force [N] added to the controller's output after its saturation, which
    /// the controller does not make (the EMPS benchmark's force pulses): the closed loop
    /// adds it too. `u` is the total force the mass felt.
    pub added: Option<Channel>,
}

fn default_t() -> Channel {
    Channel { column: "t".into(), scale: 1.0, offset: 0.0 }
}

/// The position loop that drove the recording, `c = sat(kv (kp (q_ref - q) - q'), limit)`
/// sampled at the recording's rate, with the drive force `u` its output through the
/// drive channel's scale and offset, and `q'` the position averaged over two samples and
/// differenced over one (the EMPS benchmark's controller).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Controller {
    /// Position gain [1/s].
    pub kp: f64,
    /// Velocity gain [output unit per m/s].
    pub kv: f64,
    /// Saturation of the output, in the drive column's unit.
    pub limit: f64,
}

/// The inverse-dynamic least squares.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeastSquares {
    /// Decimation factor: every regressor and the force are low-passed and downsampled
    /// alike (IDIM-LS "parallel decimation"), which keeps the fit to the band where the
    /// model holds. 1: none.
    #[serde(default = "one")]
    pub decimate: usize,
    /// Time [s] kept clear on each side of a velocity reversal; absent: half the time
    /// resolution of the filters (see `Processed::guard`). 0 keeps every sample, as the
    /// EMPS benchmark's reference identification does.
    pub reversal_guard: Option<f64>,
}

fn one() -> usize {
    1
}

impl Default for LeastSquares {
    fn default() -> Self {
        LeastSquares { decimate: 1, reversal_guard: None }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DrivenRigText {
    #[serde(rename = "kind")]
    _kind: String,
    channels: DrivenChannels,
    controller: Option<Controller>,
    #[serde(default)]
    sampling: Sampling,
    #[serde(default)]
    filter: FilterSpec,
    #[serde(default)]
    derivative: DerivativeSpec,
    #[serde(default)]
    least_squares: LeastSquares,
}

/// A checked rig file of the driven-mass rig.
#[derive(Clone, Debug)]
pub struct DrivenRigFile {
    pub file: String,
    pub channels: DrivenChannels,
    pub controller: Option<Controller>,
    pub sampling: Sampling,
    pub filter: FilterSpec,
    pub derivative: DerivativeSpec,
    pub least_squares: LeastSquares,
    text: String,
}

impl DrivenRigFile {
    /// An error about the value at the dotted key `path` of this rig file.
    pub fn error_at(&self, path: &str, message: String) -> InputError {
        tomlfile::at_key(&self.text, &self.file, path, message)
    }
}

pub fn parse_driven_rig(text: &str, file: &str) -> std::result::Result<DrivenRigFile, InputError> {
    let f: DrivenRigText = tomlfile::parse(text, file)?;
    let mut c = Checks::default();
    let ch = &f.channels;
    let named = [
        ("t", Some(&ch.t)),
        ("q", Some(&ch.q)),
        ("u", Some(&ch.u)),
        ("reference", ch.reference.as_ref()),
        ("added", ch.added.as_ref()),
    ];
    for (name, chan) in named {
        if let Some(chan) = chan {
            c.add(&format!("channels.{name}.scale"), chan.scale, (|v| v != 0.0, "must not be zero"));
            c.add(&format!("channels.{name}.offset"), chan.offset, ANY);
        }
    }
    if let Some(k) = &f.controller {
        c.add("controller.kp", k.kp, POSITIVE);
        c.add("controller.kv", k.kv, POSITIVE);
        c.add("controller.limit", k.limit, POSITIVE);
    }
    check_processing(&mut c, &f.sampling, &f.filter, &f.derivative);
    c.add(
        "least_squares.decimate",
        f.least_squares.decimate as f64,
        (|v| (1.0..=100.0).contains(&v), "must be from 1 to 100"),
    );
    if let Some(g) = f.least_squares.reversal_guard {
        c.add("least_squares.reversal_guard", g, super::tomlfile::NON_NEGATIVE);
    }
    if let Some(v) = c.first_violation() {
        return Err(tomlfile::at_key(text, file, &v.path, v.message));
    }
    check_names(text, file, &f.filter, &f.derivative, &["savgol", "central"])?;
    if f.controller.is_some() && ch.reference.is_none() {
        let msg =
            "a controller needs the reference it follows: add `reference = { column = \"...\" }`".into();
        return Err(tomlfile::at_key(text, file, "controller", msg));
    }
    Ok(DrivenRigFile {
        file: file.into(),
        channels: f.channels,
        controller: f.controller,
        sampling: f.sampling,
        filter: f.filter,
        derivative: f.derivative,
        least_squares: f.least_squares,
        text: text.into(),
    })
}

/// A loaded recording of the driven-mass rig, uniformly sampled, in SI units.
#[derive(Clone, Debug)]
pub struct DrivenRecording {
    pub name: String,
    pub file: String,
    pub t0: f64,
    pub dt: f64,
    pub q: Vec<f64>,
    pub u: Vec<f64>,
    pub reference: Option<Vec<f64>>,
    /// The force added after the controller's saturation [N] (the `added` channel).
    pub added: Option<Vec<f64>>,
}

pub fn load_driven_recording(path: &Path, rig: &DrivenRigFile) -> Result<DrivenRecording> {
    let ch = &rig.channels;
    let mut wanted = vec![&ch.q, &ch.u];
    wanted.extend(ch.reference.as_ref());
    wanted.extend(ch.added.as_ref());
    let (file, t0, dt, mut cols) = load_channels(path, &ch.t, &wanted, &rig.sampling)?;
    let added = if ch.added.is_some() { cols.pop() } else { None };
    let reference = if ch.reference.is_some() { cols.pop() } else { None };
    let u = cols.pop().expect("two channels");
    let q = cols.pop().expect("two channels");
    Ok(DrivenRecording { name: stem(path), file, t0, dt, q, u, reference, added })
}
