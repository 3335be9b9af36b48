//! Rig files and recordings (the formats of README.md).
//!
//! A rig file describes one rig once for all its recordings: its kind, the constants
//! that are known, how the CSV columns map to signals (scale and offset, volts to metres
//! or radians), the belt velocity of each recording, and the signal-processing settings
//! (all optional: cutoff from the recording's noise floor, derivative window from the
//! cutoff).

use super::tomlfile::{self, check_belt_rig, Checks, ANY, POSITIVE};
use super::Table;
use crate::error::{Error, InputError, Result};
use crate::model::BeltRig;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// One signal: `value = scale * column + offset`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Channel {
    pub column: String,
    #[serde(default = "one")]
    pub scale: f64,
    #[serde(default)]
    pub offset: f64,
}

fn one() -> f64 {
    1.0
}

fn channel(name: &str) -> Channel {
    Channel { column: name.into(), scale: 1.0, offset: 0.0 }
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Channels {
    #[serde(default = "default_t")]
    pub t: Channel,
    #[serde(default = "default_x")]
    pub x: Channel,
    #[serde(default = "default_phi")]
    pub phi: Channel,
}

fn default_t() -> Channel {
    channel("t")
}
fn default_x() -> Channel {
    channel("x")
}
fn default_phi() -> Channel {
    channel("phi")
}

impl Default for Channels {
    fn default() -> Self {
        Channels { t: default_t(), x: default_x(), phi: default_phi() }
    }
}

/// Per-recording settings, keyed by the recording's file name.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingSpec {
    /// Belt velocity [m/s] during this recording.
    pub v_b: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sampling {
    /// Largest allowed deviation of a time step from the mean step, relative.
    #[serde(default = "default_jitter")]
    pub jitter: f64,
    /// Resample a non-uniform recording onto a uniform grid (linear) instead of refusing it.
    #[serde(default)]
    pub resample: bool,
}

fn default_jitter() -> f64 {
    0.01
}

impl Default for Sampling {
    fn default() -> Self {
        Sampling { jitter: default_jitter(), resample: false }
    }
}

/// The zero-phase low-pass: elliptic (the paper's filter) or Butterworth (the EMPS
/// benchmark's).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterSpec {
    /// `elliptic` or `butterworth`.
    #[serde(default = "default_design")]
    pub design: String,
    /// Cutoff [Hz]; absent: from the noise floor of each recording's spectrum.
    pub cutoff: Option<f64>,
    #[serde(default = "default_order")]
    pub order: usize,
    /// Passband ripple [dB].
    #[serde(default = "default_rp")]
    pub rp: f64,
    /// Stopband attenuation [dB].
    #[serde(default = "default_rs")]
    pub rs: f64,
}

fn default_design() -> String {
    "elliptic".into()
}
fn default_order() -> usize {
    4
}
fn default_rp() -> f64 {
    0.1
}
fn default_rs() -> f64 {
    60.0
}

impl Default for FilterSpec {
    fn default() -> Self {
        FilterSpec {
            design: default_design(),
            cutoff: None,
            order: default_order(),
            rp: default_rp(),
            rs: default_rs(),
        }
    }
}

impl FilterSpec {
    /// The sections of this low-pass with cutoff `wn` (a fraction of Nyquist); rp and rs
    /// apply to the elliptic design only (a Butterworth filter has neither). Scaled to
    /// pass DC unchanged: an even-order elliptic design (SciPy's, and the paper's) passes
    /// it at the bottom of its ripple, 10^(-rp/20), which forward and back would take
    /// 2.3 % off every level with rp = 0.1 dB (positions, forces, what they reconstruct).
    pub fn sos(&self, wn: f64) -> std::result::Result<Vec<[f64; 6]>, String> {
        let mut sos = match self.design.as_str() {
            "butterworth" => crate::signal::design::butter_sos(self.order, wn),
            _ => crate::signal::design::ellip_sos(self.order, self.rp, self.rs, wn),
        }?;
        let dc: f64 = sos.iter().map(|s| (s[0] + s[1] + s[2]) / (s[3] + s[4] + s[5])).product();
        if dc.is_finite() && dc > 0.0 {
            for b in &mut sos[0][..3] {
                *b /= dc;
            }
        }
        Ok(sos)
    }
}

/// How derivatives are taken.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DerivativeSpec {
    /// `savgol` (Savitzky-Golay), `real` (the paper's differentiator with a lag) or, on
    /// the driven-mass rig, `central` (central differences, as the EMPS benchmark does).
    #[serde(default = "default_method")]
    pub method: String,
    /// Savitzky-Golay window [s]; absent: matched to the cutoff.
    pub window: Option<f64>,
    #[serde(default = "default_polyorder")]
    pub polyorder: usize,
}

fn default_method() -> String {
    "savgol".into()
}
fn default_polyorder() -> usize {
    4
}

impl Default for DerivativeSpec {
    fn default() -> Self {
        DerivativeSpec { method: default_method(), window: None, polyorder: default_polyorder() }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Belt {
    /// Belt velocity [m/s] of every recording without its own.
    pub v_b: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFileText {
    #[serde(rename = "kind")]
    _kind: String,
    rig: BeltRig,
    #[serde(default)]
    channels: Channels,
    #[serde(default)]
    belt: Belt,
    #[serde(default)]
    recordings: BTreeMap<String, RecordingSpec>,
    #[serde(default)]
    sampling: Sampling,
    #[serde(default)]
    filter: FilterSpec,
    #[serde(default)]
    derivative: DerivativeSpec,
}

/// A checked rig file.
#[derive(Clone, Debug)]
pub struct RigFile {
    pub file: String,
    pub rig: BeltRig,
    pub channels: Channels,
    pub belt: Belt,
    pub recordings: BTreeMap<String, RecordingSpec>,
    pub sampling: Sampling,
    pub filter: FilterSpec,
    pub derivative: DerivativeSpec,
    text: String,
}

/// A rig file of either kind.
#[derive(Clone, Debug)]
pub enum AnyRig {
    Belt(RigFile),
    DrivenMass(super::driven::DrivenRigFile),
    SpringSlider(super::slider::SliderRigFile),
}

impl AnyRig {
    pub fn kind(&self) -> &'static str {
        match self {
            AnyRig::Belt(_) => "belt",
            AnyRig::DrivenMass(_) => "driven_mass",
            AnyRig::SpringSlider(_) => "spring_slider",
        }
    }
}

/// The rig kinds a rig file may declare.
const KINDS: &str = "`belt`, `driven_mass` or `spring_slider`";

pub fn read_any_rig(path: &Path) -> Result<AnyRig> {
    let text =
        std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let file = path.display().to_string();
    Ok(match kind(&text, &file)?.as_str() {
        "driven_mass" => AnyRig::DrivenMass(super::driven::parse_driven_rig(&text, &file)?),
        "spring_slider" => AnyRig::SpringSlider(super::slider::parse_slider_rig(&text, &file)?),
        _ => AnyRig::Belt(parse_rig(&text, &file)?),
    })
}

pub fn read_rig(path: &Path) -> Result<RigFile> {
    match read_any_rig(path)? {
        AnyRig::Belt(r) => Ok(r),
        AnyRig::DrivenMass(r) => {
            Err(Error::Input(r.error_at("kind", "a belt rig is needed here, this is `driven_mass`".into())))
        }
        AnyRig::SpringSlider(r) => {
            Err(Error::Input(r.error_at("kind", "a belt rig is needed here, this is `spring_slider`".into())))
        }
    }
}

/// The declared kind of a rig file, one of [`KINDS`].
fn kind(text: &str, file: &str) -> std::result::Result<String, InputError> {
    let table: toml::Table = tomlfile::parse(text, file)?;
    match table.get("kind").and_then(|k| k.as_str()) {
        Some(k @ ("belt" | "driven_mass" | "spring_slider")) => Ok(k.to_string()),
        Some(other) => Err(tomlfile::at_key(
            text,
            file,
            "kind",
            format!("rig kind `{other}` is not known: expected {KINDS}"),
        )),
        None => Err(InputError {
            file: file.into(),
            line: None,
            field: Some("kind".into()),
            message: format!("missing: say `kind = ...`, one of {KINDS}"),
        }),
    }
}

pub fn parse_rig(text: &str, file: &str) -> std::result::Result<RigFile, InputError> {
    if kind(text, file)? != "belt" {
        return Err(tomlfile::at_key(text, file, "kind", "a belt rig is needed here".into()));
    }
    let f: RigFileText = tomlfile::parse(text, file).map_err(|mut e| {
        if e.message.starts_with("missing field") {
            e.message.push_str(
                " (a rig file gives every constant of the rig: frictionid identifies the friction, not the rig)",
            );
        }
        e
    })?;
    let mut c = Checks::default();
    check_belt_rig(&mut c, &f.rig);
    for (name, ch) in [("t", &f.channels.t), ("x", &f.channels.x), ("phi", &f.channels.phi)] {
        c.add(&format!("channels.{name}.scale"), ch.scale, (|v| v != 0.0, "must not be zero"));
        c.add(&format!("channels.{name}.offset"), ch.offset, ANY);
    }
    if let Some(v) = f.belt.v_b {
        c.add("belt.v_b", v, (|v| v != 0.0, "must not be zero: a belt at rest drives no stick-slip"));
    }
    for (k, r) in &f.recordings {
        if let Some(v) = r.v_b {
            c.add(
                &format!("recordings.{k}.v_b"),
                v,
                (|v| v != 0.0, "must not be zero: a belt at rest drives no stick-slip"),
            );
        }
    }
    check_processing(&mut c, &f.sampling, &f.filter, &f.derivative);
    if let Some(v) = c.first_violation() {
        return Err(tomlfile::at_key(text, file, &v.path, v.message));
    }
    check_names(text, file, &f.filter, &f.derivative, &["savgol", "real"])?;
    Ok(RigFile {
        file: file.into(),
        rig: f.rig,
        channels: f.channels,
        belt: f.belt,
        recordings: f.recordings,
        sampling: f.sampling,
        filter: f.filter,
        derivative: f.derivative,
        text: text.into(),
    })
}

/// Range checks on the sampling, filter and derivative settings of either rig kind.
pub(super) fn check_processing(c: &mut Checks, s: &Sampling, f: &FilterSpec, d: &DerivativeSpec) {
    c.add("sampling.jitter", s.jitter, (|v| v > 0.0 && v < 0.5, "must be in (0, 0.5)"));
    if let Some(fc) = f.cutoff {
        c.add("filter.cutoff", fc, POSITIVE);
    }
    c.add("filter.order", f.order as f64, (|v| (1.0..=12.0).contains(&v), "must be from 1 to 12"));
    c.add("filter.rp", f.rp, POSITIVE);
    c.add("filter.rs", f.rs, POSITIVE);
    if let Some(w) = d.window {
        c.add("derivative.window", w, POSITIVE);
    }
    c.add("derivative.polyorder", d.polyorder as f64, (|v| (2.0..=8.0).contains(&v), "must be from 2 to 8"));
    c.add("filter.rs", f.rs - f.rp, (|v| v > 0.0, "must exceed the passband ripple rp"));
}

/// The filter design and derivative method must be ones this rig kind has.
pub(super) fn check_names(
    text: &str,
    file: &str,
    f: &FilterSpec,
    d: &DerivativeSpec,
    methods: &[&str],
) -> std::result::Result<(), InputError> {
    let one_of = |v: &[&str]| v.iter().map(|m| format!("`{m}`")).collect::<Vec<_>>().join(" or ");
    if !["elliptic", "butterworth"].contains(&f.design.as_str()) {
        let msg = format!("unknown design `{}`: expected `elliptic` or `butterworth`", f.design);
        return Err(tomlfile::at_key(text, file, "filter.design", msg));
    }
    if !methods.contains(&d.method.as_str()) {
        let msg = format!("unknown method `{}` for this rig kind: expected {}", d.method, one_of(methods));
        return Err(tomlfile::at_key(text, file, "derivative.method", msg));
    }
    Ok(())
}

/// A loaded recording of the belt rig, uniformly sampled, in SI units.
#[derive(Clone, Debug)]
pub struct Recording {
    /// File stem, used in reports.
    pub name: String,
    pub file: String,
    pub t0: f64,
    pub dt: f64,
    pub x: Vec<f64>,
    pub phi: Vec<f64>,
    pub v_b: f64,
}

impl Recording {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn time(&self, i: usize) -> f64 {
        self.t0 + i as f64 * self.dt
    }
}

impl RigFile {
    /// An error about the value at the dotted key `path` of this rig file.
    pub fn error_at(&self, path: &str, message: String) -> InputError {
        tomlfile::at_key(&self.text, &self.file, path, message)
    }

    /// The belt velocity of the recording at `path`: its own entry, else `[belt]`.
    fn v_b(&self, path: &Path) -> std::result::Result<f64, InputError> {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        self.recordings.get(&name).and_then(|r| r.v_b).or(self.belt.v_b).ok_or_else(|| InputError {
            file: self.file.clone(),
            line: None,
            field: Some(format!("recordings.\"{name}\".v_b")),
            message: format!(
                "no belt velocity for {}: add `[recordings.\"{name}\"]` with `v_b = ...`, or `v_b` under `[belt]`",
                path.display()
            ),
        })
    }

    /// Warn about recording entries that name no given file (a typo loses a belt speed),
    /// only when a given recording has no entry of its own: a rig file may list many
    /// recordings, but an entry that names none while a recording goes without is
    /// likely a typo that cost it its belt speed.
    pub fn unused_entries(&self, inputs: &[&Path]) -> Vec<String> {
        let names: Vec<String> =
            inputs.iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect();
        if names.iter().all(|n| self.recordings.contains_key(n)) {
            return Vec::new();
        }
        self.recordings
            .keys()
            .filter(|k| !names.contains(k))
            .map(|k| {
                let line = tomlfile::line_of(&self.text, &["recordings", k]);
                format!(
                    "{}: line {}: `recordings.{k}` names no recording given",
                    self.file,
                    line.unwrap_or(0)
                )
            })
            .collect()
    }
}

/// Load a recording with the rig file's channel mapping and sampling rules.
pub fn load_recording(path: &Path, rig: &RigFile) -> Result<Recording> {
    let v_b = rig.v_b(path)?;
    let ch = &rig.channels;
    let (file, t0, dt, mut cols) = load_channels(path, &ch.t, &[&ch.x, &ch.phi], &rig.sampling)?;
    let phi = cols.pop().expect("two channels");
    let x = cols.pop().expect("two channels");
    Ok(Recording { name: stem(path), file, t0, dt, x, phi, v_b })
}

/// A recording's name in reports: its file stem.
pub(super) fn stem(path: &Path) -> String {
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "recording".into())
}

/// Read `channels` (scaled and offset) on a uniform time grid from `t`: the file name,
/// the grid's start and step, and one column per channel.
pub(super) fn load_channels(
    path: &Path,
    t: &Channel,
    channels: &[&Channel],
    sampling: &Sampling,
) -> Result<(String, f64, f64, Vec<Vec<f64>>)> {
    let table = super::read_table(path)?;
    let col = |c: &Channel| -> std::result::Result<Vec<f64>, InputError> {
        Ok(table.column(&c.column)?.iter().map(|v| c.scale * v + c.offset).collect())
    };
    let times = col(t)?;
    let mut cols = channels.iter().map(|c| col(c)).collect::<std::result::Result<Vec<_>, _>>()?;
    let (t0, dt, resampled) = check_time(&table, &t.column, &times, sampling)?;
    if let Some(times) = resampled {
        for c in &mut cols {
            *c = resample(&times, c, t0, dt);
        }
    }
    Ok((table.file.clone(), t0, dt, cols))
}

/// Time must increase strictly and be uniform within the jitter allowed; returns the
/// grid and, when resampling was asked for and needed, the original times.
fn check_time(
    table: &Table,
    column: &str,
    t: &[f64],
    s: &Sampling,
) -> std::result::Result<(f64, f64, Option<Vec<f64>>), InputError> {
    let err = |i: usize, message: String| InputError {
        file: table.file.clone(),
        line: Some(table.lines[i]),
        field: Some(column.to_string()),
        message,
    };
    if t.len() < 3 {
        return Err(err(t.len() - 1, format!("only {} samples: a recording needs many", t.len())));
    }
    for i in 1..t.len() {
        if !(t[i] > t[i - 1]) {
            return Err(err(i, format!("time does not increase: {} after {}", t[i], t[i - 1])));
        }
    }
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    let worst =
        (1..t.len())
            .map(|i| ((t[i] - t[i - 1] - dt).abs(), i))
            .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
    if worst.0 > s.jitter * dt {
        if !s.resample {
            return Err(err(
                worst.1,
                format!(
                    "sampling is not uniform: a step of {} s where the mean is {dt} s (more than {} % off); \
                     set `resample = true` under [sampling] to resample linearly",
                    t[worst.1] - t[worst.1 - 1],
                    100.0 * s.jitter
                ),
            ));
        }
        return Ok((t[0], dt, Some(t.to_vec())));
    }
    Ok((t[0], dt, None))
}

/// Linear interpolation of `(t, y)` onto `t0 + k dt`.
fn resample(t: &[f64], y: &[f64], t0: f64, dt: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(t.len());
    let mut j = 0;
    for k in 0..t.len() {
        let tk = t0 + k as f64 * dt;
        while j + 2 < t.len() && t[j + 1] < tk {
            j += 1;
        }
        let a = ((tk - t[j]) / (t[j + 1] - t[j])).clamp(0.0, 1.0);
        out.push(y[j] + a * (y[j + 1] - y[j]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SciPy's even-order elliptic design passes a constant at 0.9886 (0.1 dB down);
    /// forward and back, 0.977. The rig's filter passes it whole.
    #[test]
    fn the_low_pass_passes_a_level_unchanged() {
        for design in ["elliptic", "butterworth"] {
            let spec = FilterSpec { design: design.into(), ..FilterSpec::default() };
            let sos = spec.sos(0.05).unwrap();
            let x = vec![0.35; 4000];
            let y = crate::signal::iir::sosfiltfilt(&sos, &x, None).unwrap();
            let worst = y.iter().map(|v| (v - 0.35).abs()).fold(0.0f64, f64::max);
            assert!(worst < 1e-12, "{design}: a level of 0.35 comes out off by {worst:e}");
        }
        let raw = crate::signal::design::ellip_sos(4, 0.1, 60.0, 0.05).unwrap();
        let dc: f64 = raw.iter().map(|s| (s[0] + s[1] + s[2]) / (s[3] + s[4] + s[5])).product();
        assert!((dc - 10f64.powf(-0.1 / 20.0)).abs() < 1e-9, "SciPy's design passes DC at {dc}");
    }

    const RIG: &str =
        "kind = \"belt\"\n[rig]\nm = 1\nJ = 1\nr = 1\nk1 = 1\nk2 = 1\nk3 = 1\n[belt]\nv_b = 0.1\n\
                       [recordings.\"a.csv\"]\nv_b = 0.2\n[recordings.\"b.csv\"]\nv_b = -0.2\n";

    #[test]
    fn unused_entries_are_said_only_when_a_recording_goes_without() {
        let rig = parse_rig(RIG, "rig.toml").unwrap();
        assert!(rig.unused_entries(&[Path::new("a.csv")]).is_empty());
        let w = rig.unused_entries(&[Path::new("a_typo.csv")]);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[0].contains("line 11") && w[0].contains("`recordings.a.csv` names no recording given"),
            "{w:?}"
        );
        assert_eq!(rig.v_b(Path::new("dir/b.csv")).unwrap(), -0.2);
        assert_eq!(rig.v_b(Path::new("c.csv")).unwrap(), 0.1);
    }
}
