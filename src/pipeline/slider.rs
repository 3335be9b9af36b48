//! `identify` and `validate` on the spring-block slider: one recording through the
//! chain, its events and statistics, the kinetic law chosen among the forms by the
//! data, the static friction's distribution, the diagnosis of what the base model lacks
//! (aging added where found), and the stick-slip statistics the model predicts.
//! `validate` carries a law identified on one run to another run of the same surfaces:
//! the rig from the recording's rig file, the friction from the model file.

use crate::diagnose::slider::{aging, creep, track, AgingFit, CreepTest, TrackTest};
use crate::error::{Error, Result};
use crate::identify::slider::{
    band, breakaways, events, fit_laws, load, slip_errors, speeds_reached, statistics, Breakaways, Event,
    LawFit, Processed, Regime, SlipErrors, Spread, Statistics,
};
use crate::io::slider::SliderRigFile;
use crate::model::slider::{Aging, SliderModel, StaticFriction};
use crate::sim::slider::{simulate_slider, Levels, SliderRun};
use crate::sim::Settings;
use std::path::PathBuf;

/// Independent runs of the model whose statistics are pooled into a prediction.
pub const PREDICTION_SEEDS: u64 = 4;

/// The stick-slip statistics a model predicts for a recording: its duration simulated
/// from the recording's first state, the breakaways drawn from the model's scatter.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Predicted {
    pub regime: Regime,
    pub events: usize,
    pub period: Spread,
    pub drop: Spread,
    pub stick_fraction: f64,
}

pub fn predict(model: &SliderModel, p: &Processed) -> Result<Predicted> {
    let duration = p.len() as f64 * p.dt;
    // Steps bounded: a stick-slip cycle takes some hundred, so two thousand a period of
    // the slider on its spring stops a run that chatters instead of hanging on it.
    let steps = (2000.0 * duration / p.rig.period()).max(1e5) as u64;
    let settings =
        Settings::new().with_rtol(1e-8).and_then(|s| s.with_max_steps(steps)).map_err(Error::Usage)?;
    let (mut periods, mut drops, mut stuck, mut span, mut sticks) = (vec![], vec![], 0.0, 0.0, vec![]);
    let mut n_events = 0;
    for seed in 1..=PREDICTION_SEEDS {
        let run = SliderRun { t0: 0.0, duration, rate: None, f0: p.f[0], v0: 0.0 };
        let tr = simulate_slider(model, Levels::Drawn { seed }, &run, &settings)
            .map_err(|e| Error::Fit(format!("{}: the model's simulation stopped: {e}", p.file)))?;
        let breaks: Vec<_> = tr.switches.iter().filter(|s| s.from == 0 && s.to != 0).collect();
        let arrests: Vec<_> = tr.switches.iter().filter(|s| s.from != 0 && s.to == 0).collect();
        // Statistics over the cycles after the first (the start is the recording's, not
        // the attractor's).
        for w in breaks.windows(2).skip(1) {
            periods.push(w[1].t - w[0].t);
        }
        for b in breaks.iter().skip(1) {
            if let Some(a) = arrests.iter().find(|a| a.t > b.t) {
                drops.push(b.f - a.f);
            }
            if let Some(a) = arrests.iter().rev().find(|a| a.t < b.t) {
                sticks.push(b.t - a.t);
                stuck += b.t - a.t;
            }
        }
        if breaks.len() > 2 {
            span += breaks[breaks.len() - 1].t - breaks[1].t;
        }
        n_events += breaks.len();
    }
    let median_stick = crate::identify::slider::quantile(&sticks, 0.5);
    let regime = Regime::classify(periods.len(), median_stick, p.rig.period(), n_events > 0);
    Ok(Predicted {
        regime,
        events: n_events / PREDICTION_SEEDS as usize,
        period: Spread::of(&periods),
        drop: Spread::of(&drops),
        stick_fraction: if span > 0.0 { (stuck / span).min(1.0) } else { 0.0 },
    })
}

/// Everything `identify` found on a slider recording.
#[derive(Debug)]
pub struct SliderIdentified {
    pub p: Processed,
    pub events: Vec<Event>,
    pub stats: Statistics,
    pub breakaways: Breakaways,
    /// Each law form fitted, the chosen one first (empty where no slip could be fitted).
    pub laws: Vec<LawFit>,
    /// The chosen law's 95 % band over the speeds reached: (speed, mu_k, half-width).
    pub band: Vec<(f64, f64, f64)>,
    pub speeds: (f64, f64),
    pub errors: Option<SlipErrors>,
    pub aging: Option<AgingFit>,
    pub creep: Option<CreepTest>,
    pub track: Option<TrackTest>,
    /// The model without and with the effect the diagnosis added.
    pub base: Option<SliderModel>,
    pub augmented: Option<SliderModel>,
    pub predicted_base: Option<Predicted>,
    pub predicted_augmented: Option<Predicted>,
    pub warnings: Vec<String>,
}

impl SliderIdentified {
    /// The model `model.toml` exports.
    pub fn exported(&self) -> Option<&SliderModel> {
        self.augmented.as_ref().or(self.base.as_ref())
    }
    /// The effect the diagnosis added, if any.
    pub fn selected(&self) -> Option<&'static str> {
        self.augmented.as_ref().map(|_| "aging")
    }
}

/// A law's relative standard errors above this leave its constant undetermined: its
/// 95 % interval spans a factor of e either side.
pub const UNDETERMINED: f64 = 0.5;

pub fn identify_slider(
    recordings: &[PathBuf],
    rig: &SliderRigFile,
    diagnose: bool,
    progress: &mut dyn FnMut(&str),
) -> Result<SliderIdentified> {
    if recordings.len() != 1 {
        return Err(Error::Usage(format!(
            "a spring-slider identify takes one recording ({} given): its static friction and events belong to \
             that run; carry the law to the others with `validate`",
            recordings.len()
        )));
    }
    progress("filtering");
    let p = load(recordings, rig)?.remove(0);
    let mut warnings = Vec::new();
    let ev = events(&p);
    let stats = statistics(&p, &ev);
    let br = breakaways(&ev);
    if p.spikes > 0 {
        warnings.push(format!(
            "{}: {} samples ({:.3} %) were spikes and were replaced by their neighbourhood's median",
            p.file,
            p.spikes,
            100.0 * p.spikes as f64 / p.len() as f64
        ));
    }
    if (stats.loading_ratio - 1.0).abs() > 0.2 && stats.loading_ratio.is_finite() {
        warnings.push(format!(
            "{}: the force rises in stick at {:.3} times k V / N: check k, V and N in the rig file (or the slider \
             creeps through the whole stick)",
            p.file, stats.loading_ratio
        ));
    }
    progress("fitting the kinetic law");
    let laws = if ev.len() >= 3 { fit_laws(&p, &ev) } else { Vec::new() };
    if laws.is_empty() {
        let why = if ev.len() < 3 {
            format!("{} stick-slip event(s) resolved above the noise", ev.len())
        } else {
            format!(
                "no form of the kinetic law fits its {} slips (each fit does worse than a constant force, or leaves the \
                 forces the recording reached)",
                ev.len()
            )
        };
        warnings.push(format!(
            "{}: {why} (regime: {}): the kinetic law is not determined by this recording and no model is exported",
            p.file,
            stats.regime.words()
        ));
    }
    let speeds = speeds_reached(&p, &ev);
    let (band, errors, base) = match laws.first() {
        Some(fit) => {
            if !fit.converged {
                warnings.push(format!(
                    "{}: the {} law's fit stopped before it converged",
                    p.file,
                    fit.law.name()
                ));
            }
            for ((name, v), se) in fit.law.names().iter().zip(fit.law.params()).zip(fit.se()) {
                if !(se < UNDETERMINED * v.abs()) {
                    warnings.push(format!(
                        "{}: {name} = {v:.4e} is not determined by the data (standard error {se:.2e}); its 95 % band \
                         over the speeds reached is in the report",
                        p.file
                    ));
                }
            }
            let model = SliderModel {
                rig: p.rig.clone(),
                kinetic: fit.law.clone(),
                static_friction: StaticFriction { mu_s: br.mu_s.mean, spread: br.mu_s.sd },
                kinetic_spread: fit.spread(),
                kinetic_correlation: fit.correlation(&ev),
                effects: Default::default(),
            };
            let errors = slip_errors(&p, &ev, &fit.law, Some(&fit.offsets));
            (band(fit, speeds.0, speeds.1, 41), Some(errors), Some(model))
        }
        None => (Vec::new(), None, None),
    };
    progress("diagnosing");
    let (ag, cr, tr) = if diagnose {
        let ag = aging(&ev, &p);
        let tr = track(&ev, &p, ag.as_ref());
        (ag, creep(&ev, &p), tr)
    } else {
        (None, None, None)
    };
    let augmented = match (&base, &ag) {
        (Some(b), Some(a)) if a.found => {
            let mut m = b.clone();
            m.static_friction = StaticFriction { mu_s: a.mu_s, spread: a.rms_after };
            m.effects.aging = Some(Aging { beta: a.beta, tau: a.tau });
            Some(m)
        }
        _ => None,
    };
    progress("predicting the statistics");
    let mut prediction = |m: &SliderModel| match predict(m, &p) {
        Ok(pr) => Some(pr),
        Err(e) => {
            warnings.push(format!("no prediction of the statistics: {e}"));
            None
        }
    };
    let predicted_base = base.as_ref().and_then(&mut prediction);
    let predicted_augmented = augmented.as_ref().and_then(&mut prediction);
    Ok(SliderIdentified {
        p,
        events: ev,
        stats,
        breakaways: br,
        laws,
        band,
        speeds,
        errors,
        aging: ag,
        creep: cr,
        track: tr,
        base,
        augmented,
        predicted_base,
        predicted_augmented,
        warnings,
    })
}

/// A model carried to another run: the recording's measured statistics against the
/// model's prediction, and the law's errors on the recording's own slips.
#[derive(Debug)]
pub struct SliderValidated {
    pub p: Processed,
    pub model: SliderModel,
    pub stats: Statistics,
    pub breakaways: Breakaways,
    pub predicted: Predicted,
    pub errors: Option<SlipErrors>,
}

pub fn validate_slider(
    model: &SliderModel,
    recordings: &[PathBuf],
    rig: &SliderRigFile,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<SliderValidated>> {
    progress("filtering");
    let processed = load(recordings, rig)?;
    processed
        .into_iter()
        .map(|p| {
            progress(&format!("predicting {}", p.name));
            let mut m = model.clone();
            m.rig = p.rig.clone();
            let ev = events(&p);
            let stats = statistics(&p, &ev);
            let errors = (ev.len() >= 3).then(|| slip_errors(&p, &ev, &m.kinetic, None));
            let predicted = predict(&m, &p)?;
            Ok(SliderValidated { breakaways: breakaways(&ev), p, model: m, stats, predicted, errors })
        })
        .collect()
}
