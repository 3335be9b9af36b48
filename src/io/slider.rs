//! Rig files and recordings of the spring-block slider (docs/MODEL.md, the spring-block
//! slider). One rig file holds the slider (m, N) and what changes between its runs (the
//! spring k and the drive speed V) for all of them, or per recording in
//! `[recordings.<file stem>]`. The measured channel is the spring force, as a
//! coefficient (over N, `normalised = true`, the default) or in newtons, or the
//! slider's position.

use super::rig::{
    check_names, check_processing, load_channels, stem, Channel, DerivativeSpec, FilterSpec, Sampling,
};
use super::tomlfile::{self, Checks, ANY, POSITIVE};
use crate::error::{InputError, Result};
use crate::model::slider::SliderRig;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SliderChannels {
    #[serde(default = "default_t")]
    pub t: Channel,
    /// The spring force: over N where `normalised`, else [N].
    pub force: Option<Channel>,
    #[serde(default = "yes")]
    pub normalised: bool,
    /// Or the slider's position [m], zero where the spring is relaxed at t = 0.
    pub position: Option<Channel>,
}

fn default_t() -> Channel {
    Channel { column: "t".into(), scale: 1.0, offset: 0.0 }
}
fn yes() -> bool {
    true
}

/// The constants that may differ between runs of one slider.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConstants {
    pub k: Option<f64>,
    #[serde(rename = "V")]
    pub v_drive: Option<f64>,
    #[serde(rename = "N")]
    pub normal: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigConstants {
    m: f64,
    k: Option<f64>,
    #[serde(rename = "V")]
    v_drive: Option<f64>,
    #[serde(rename = "N")]
    normal: Option<f64>,
}

/// Spike rejection (a Hampel filter): a sample further than `threshold` robust standard
/// deviations from the median of the `2 half_width + 1` samples around it is replaced
/// by that median. A step (a slip) moves the median with it and stays.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Despike {
    #[serde(default = "default_half_width")]
    pub half_width: usize,
    #[serde(default = "default_threshold")]
    pub threshold: f64,
}

fn default_half_width() -> usize {
    3
}
fn default_threshold() -> f64 {
    5.0
}

impl Default for Despike {
    fn default() -> Self {
        Despike { half_width: default_half_width(), threshold: default_threshold() }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SliderRigText {
    #[serde(rename = "kind")]
    _kind: String,
    rig: RigConstants,
    channels: SliderChannels,
    #[serde(default)]
    recordings: BTreeMap<String, RunConstants>,
    #[serde(default)]
    sampling: Sampling,
    #[serde(default)]
    filter: FilterSpec,
    #[serde(default)]
    derivative: DerivativeSpec,
    #[serde(default)]
    despike: Despike,
}

/// A checked rig file of the spring-block slider.
#[derive(Clone, Debug)]
pub struct SliderRigFile {
    pub file: String,
    pub m: f64,
    pub constants: RunConstants,
    pub channels: SliderChannels,
    pub recordings: BTreeMap<String, RunConstants>,
    pub sampling: Sampling,
    pub filter: FilterSpec,
    pub derivative: DerivativeSpec,
    pub despike: Despike,
    text: String,
}

impl SliderRigFile {
    pub fn error_at(&self, path: &str, message: String) -> InputError {
        tomlfile::at_key(&self.text, &self.file, path, message)
    }

    /// The rig of the recording named `name` (its file stem): its own entry's constants
    /// over the rig's.
    pub fn rig_for(&self, name: &str) -> std::result::Result<SliderRig, InputError> {
        let own = self.recordings.get(name).cloned().unwrap_or_default();
        let pick = |key: &str, a: Option<f64>, b: Option<f64>| -> std::result::Result<f64, InputError> {
            a.or(b).ok_or_else(|| {
                self.error_at(
                    "rig",
                    format!(
                        "`{key}` of recording `{name}` is not given: set it in [rig] or [recordings.{name}]"
                    ),
                )
            })
        };
        Ok(SliderRig {
            m: self.m,
            k: pick("k", own.k, self.constants.k)?,
            v_drive: pick("V", own.v_drive, self.constants.v_drive)?,
            normal: own.normal.or(self.constants.normal),
        })
    }
}

pub fn parse_slider_rig(text: &str, file: &str) -> std::result::Result<SliderRigFile, InputError> {
    let f: SliderRigText = tomlfile::parse(text, file)?;
    let mut c = Checks::default();
    c.add("rig.m", f.rig.m, POSITIVE);
    let own = RunConstants { k: f.rig.k, v_drive: f.rig.v_drive, normal: f.rig.normal };
    let mut constants = vec![("rig".to_string(), &own)];
    constants.extend(f.recordings.iter().map(|(k, v)| (format!("recordings.{k}"), v)));
    for (at, r) in constants {
        if let Some(k) = r.k {
            c.add(&format!("{at}.k"), k, POSITIVE);
        }
        if let Some(v) = r.v_drive {
            c.add(
                &format!("{at}.V"),
                v,
                (|v| v != 0.0 && v.is_finite(), "must not be zero: a slider needs a drive"),
            );
        }
        if let Some(n) = r.normal {
            c.add(&format!("{at}.N"), n, POSITIVE);
        }
    }
    let ch = &f.channels;
    for (name, chan) in [("t", Some(&ch.t)), ("force", ch.force.as_ref()), ("position", ch.position.as_ref())]
    {
        if let Some(chan) = chan {
            c.add(&format!("channels.{name}.scale"), chan.scale, (|v| v != 0.0, "must not be zero"));
            c.add(&format!("channels.{name}.offset"), chan.offset, ANY);
        }
    }
    check_processing(&mut c, &f.sampling, &f.filter, &f.derivative);
    c.add(
        "despike.half_width",
        f.despike.half_width as f64,
        (|v| (0.0..=50.0).contains(&v), "must be from 0 (off) to 50"),
    );
    c.add(
        "despike.threshold",
        f.despike.threshold,
        (|v| v >= 2.0, "must be 2 or more (robust standard deviations)"),
    );
    if let Some(v) = c.first_violation() {
        return Err(tomlfile::at_key(text, file, &v.path, v.message));
    }
    check_names(text, file, &f.filter, &f.derivative, &["savgol"])?;
    if ch.force.is_some() == ch.position.is_some() {
        let msg =
            "give one measured channel: `force = { column = \"...\" }` or `position = { column = \"...\" }`";
        return Err(tomlfile::at_key(text, file, "channels", msg.into()));
    }
    Ok(SliderRigFile {
        file: file.into(),
        m: f.rig.m,
        constants: own.clone(),
        channels: f.channels,
        recordings: f.recordings,
        sampling: f.sampling,
        filter: f.filter,
        derivative: f.derivative,
        despike: f.despike,
        text: text.into(),
    })
}

/// A loaded slider recording: the spring force over N on a uniform grid, and its rig.
#[derive(Clone, Debug)]
pub struct SliderRecording {
    pub name: String,
    pub file: String,
    pub t0: f64,
    pub dt: f64,
    pub f: Vec<f64>,
    pub rig: SliderRig,
}

impl SliderRecording {
    pub fn time(&self, i: usize) -> f64 {
        self.t0 + i as f64 * self.dt
    }
    pub fn duration(&self) -> f64 {
        self.dt * (self.f.len().max(1) - 1) as f64
    }
}

pub fn load_slider_recording(path: &Path, rig_file: &SliderRigFile) -> Result<SliderRecording> {
    let name = stem(path);
    let rig = rig_file.rig_for(&name)?;
    let ch = &rig_file.channels;
    let measured = ch.force.as_ref().or(ch.position.as_ref()).expect("checked: one channel");
    let (file, t0, dt, mut cols) = load_channels(path, &ch.t, &[measured], &rig_file.sampling)?;
    let raw = cols.pop().expect("one channel");
    let f = if ch.position.is_some() {
        let n = rig.compliance();
        raw.iter().enumerate().map(|(i, x)| (rig.v_drive * i as f64 * dt - x) / n).collect()
    } else if ch.normalised {
        raw
    } else {
        raw.iter().map(|v| v / rig.n()).collect()
    };
    Ok(SliderRecording { name, file, t0, dt, f, rig })
}
