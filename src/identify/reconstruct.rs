//! From a recording to the friction force: filter, differentiate, reconstruct
//! `F = m x'' + k1 x + k2 (x - y) + c1 (v - w)` (the block equation, docs/MODEL.md (the belt rig)), and
//! segment stick from slip.

use crate::error::{Error, InputError, Result};
use crate::io::rig::{Recording, RigFile};
use crate::signal::{iir, realdiff, savgol, spectrum};

/// A recording after filtering and differentiation, with its friction force.
#[derive(Clone, Debug)]
pub struct Signals {
    pub name: String,
    pub file: String,
    pub dt: f64,
    pub t: Vec<f64>,
    pub v_b: f64,
    /// The rig's constants the force was reconstructed with (its arm `r` gives
    /// y = r phi; the springs and masses give the stuck block's motion).
    pub rig: crate::model::BeltRig,
    /// Measured (unfiltered) block displacement and angle-body leg displacement.
    pub x_meas: Vec<f64>,
    pub y_meas: Vec<f64>,
    /// Filtered signals and their derivatives.
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    pub y: Vec<f64>,
    pub w: Vec<f64>,
    /// Reconstructed friction force and relative velocity.
    pub f: Vec<f64>,
    pub v_rel: Vec<f64>,
    /// Relative velocity from the short segmentation derivative of the raw displacement:
    /// what tells stick, slip and its direction apart (the low-passed velocity rings
    /// at every re-stick).
    pub v_seg_rel: Vec<f64>,
    /// Stick phases as sample ranges [start, end).
    pub sticks: Vec<(usize, usize)>,
    /// Distance slid since the start of the recording [m], and the stick phase (its
    /// first sample; the first part's where noise splits one) each stuck sample belongs
    /// to: the history `fade` and `dwell_time` depend on.
    pub s_dist: Vec<f64>,
    pub stuck_from: Vec<Option<usize>>,
    /// Every breakaway located on the raw displacements ([`super::stick`]).
    pub breakaways: Vec<super::stick::Breakaway>,
    /// Largest |x| and |y| of the filtered signals: the scales of their errors.
    pub x_scale: f64,
    pub y_scale: f64,
    /// The processing that produced them and the noise it leaves.
    pub info: Processing,
}

/// What the signal processing chose and measured, for the report.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Processing {
    /// The low-pass design (`elliptic` or `butterworth`).
    pub filter: String,
    pub cutoff_hz: f64,
    pub cutoff_from_noise_floor: bool,
    pub window: usize,
    pub method: String,
    /// Sensor noise read from the spectrum's floor.
    pub sigma_x: f64,
    pub sigma_y: f64,
    /// Noise left in the velocity and in the force after the chain.
    pub sigma_v: f64,
    pub sigma_f: f64,
    /// |v_rel| below which the block counts as stuck, on a velocity of its own, at most a
    /// tenth of the belt speed: what tells a slip sample from a stuck one downstream.
    pub stick_threshold: f64,
    /// The segmentation velocity's own: the stick threshold, or where the stick phases
    /// are too short for a window that quiet, 4 of its noise's standard deviations.
    pub segmentation_threshold: f64,
    pub segmentation_window: usize,
    /// Samples at each end of a slip phase that the equation-error fit leaves out.
    pub guard: usize,
}

fn sig_err(rec: &Recording, what: &str, e: String) -> Error {
    Error::Input(InputError {
        file: rec.file.clone(),
        line: None,
        field: None,
        message: format!("{what}: {e}"),
    })
}

/// Filter, differentiate and reconstruct one recording.
pub fn reconstruct(rec: &Recording, rig: &RigFile) -> Result<Signals> {
    let fs = 1.0 / rec.dt;
    let r = &rig.rig;
    let y_meas: Vec<f64> = rec.phi.iter().map(|p| r.r * p).collect();
    let nf_x = spectrum::noise_floor(&rec.x, fs);
    let nf_y = spectrum::noise_floor(&y_meas, fs);
    let (cutoff, from_floor) = match rig.filter.cutoff {
        Some(fc) => {
            if fc >= 0.5 * fs {
                return Err(Error::Input(rig.error_at(
                    "filter.cutoff",
                    format!("{fc} Hz is not below the Nyquist frequency {} Hz of {}", fs / 2.0, rec.file),
                )));
            }
            (fc, false)
        }
        None => (nf_x.cutoff.max(nf_y.cutoff), true),
    };
    let sos = rig.filter.sos(cutoff / (fs / 2.0)).map_err(|e| sig_err(rec, "filter design", e))?;
    let p = rig.derivative.polyorder;
    let seg = segment(&rec.x, nf_x.sigma, rec.dt, rec.v_b).map_err(|e| sig_err(rec, "derivative", e))?;
    let seg_window = seg.window;
    // The low-pass has already taken the noise out: the Savitzky-Golay stencil only
    // differentiates, so it is short (the segmentation window, at least p + 3).
    let half = match rig.derivative.window {
        Some(w) => ((w * fs / 2.0).round() as usize).max(p / 2 + 1),
        None => seg_window.max(p + 3) / 2,
    };
    let window = 2 * half + 1;
    if rec.len() < 4 * window {
        return Err(sig_err(
            rec,
            "recording",
            format!("{} samples are too few for a derivative window of {window}", rec.len()),
        ));
    }
    let method = rig.derivative.method.clone();
    // The chain: zero-phase elliptic low-pass, then the derivative.
    let chain = |s: &[f64]| -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        let f = iir::sosfiltfilt(&sos, s, None).map_err(|e| sig_err(rec, "filter", e))?;
        let (d1, d2) = if method == "real" {
            let lag = 1.0 / (2.0 * std::f64::consts::PI * cutoff);
            let d1 = realdiff::real_derivative(&f, rec.dt, lag).map_err(|e| sig_err(rec, "derivative", e))?;
            let d2 =
                realdiff::real_derivative(&d1, rec.dt, lag).map_err(|e| sig_err(rec, "derivative", e))?;
            (d1, d2)
        } else {
            let d = |k| {
                savgol::savgol_filter(&f, window, p, k, rec.dt).map_err(|e| sig_err(rec, "derivative", e))
            };
            (d(1)?, d(2)?)
        };
        Ok((f, d1, d2))
    };
    let (x, v, a) = chain(&rec.x)?;
    let (y, w, _) = chain(&y_meas)?;
    let x_scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let y_scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // Noise gains of the chain, measured on unit white noise through the same steps.
    let probe = crate::signal::noise::gaussian(4096.max(8 * window), 1);
    let (_, pv, pa) = chain(&probe)?;
    let gain = |s: &[f64]| {
        let core = &s[window..s.len() - window];
        (core.iter().map(|v| v * v).sum::<f64>() / core.len() as f64).sqrt()
    };
    let (gv, ga) = (gain(&pv), gain(&pa));
    let sigma_v = nf_x.sigma * gv;
    let sigma_f = r.m * nf_x.sigma * ga;
    let n = rec.len();
    let t: Vec<f64> = (0..n).map(|i| rec.time(i)).collect();
    let f: Vec<f64> =
        (0..n).map(|i| r.m * a[i] + r.k1 * x[i] + r.k2 * (x[i] - y[i]) + r.c1 * (v[i] - w[i])).collect();
    let v_rel: Vec<f64> = v.iter().map(|v| v - rec.v_b).collect();
    let Segmentation {
        v_rel: seg_rel,
        threshold: stick_threshold,
        detect: segmentation_threshold,
        sticks,
        ..
    } = seg;
    let stuck_from = stuck_since(&sticks, &seg_rel, segmentation_threshold);
    // The displacement against the belt, constant in stick.
    let q: Vec<f64> = rec.x.iter().zip(&t).map(|(x, t)| x - rec.v_b * t).collect();
    let s_dist = sliding_distance(&q, &v_rel, &sticks, &stuck_from, stick_threshold, rec.dt);
    // The low-pass spreads a transition over about a quarter period of its cutoff.
    let guard = half + (fs / (4.0 * cutoff)).ceil() as usize;
    let mut sig = Signals {
        name: rec.name.clone(),
        file: rec.file.clone(),
        dt: rec.dt,
        t,
        v_b: rec.v_b,
        rig: r.clone(),
        x_meas: rec.x.clone(),
        y_meas,
        x,
        v,
        a,
        y,
        w,
        f,
        v_rel,
        v_seg_rel: seg_rel,
        s_dist,
        stuck_from,
        breakaways: Vec::new(),
        x_scale,
        y_scale,
        sticks,
        info: Processing {
            filter: rig.filter.design.clone(),
            cutoff_hz: cutoff,
            cutoff_from_noise_floor: from_floor,
            window,
            method: rig.derivative.method.clone(),
            sigma_x: nf_x.sigma,
            sigma_y: nf_y.sigma,
            sigma_v,
            sigma_f,
            stick_threshold,
            segmentation_threshold,
            segmentation_window: seg_window,
            guard,
        },
    };
    sig.breakaways = super::stick::breakaways(&sig);
    Ok(sig)
}

/// The shortest odd window (at least 5, at most 201) whose quadratic Savitzky-Golay
/// derivative of white noise `sigma` has 4 sigma below `share` of the belt speed: the
/// derivative's noise is `sigma sqrt(12 / (W (W^2 - 1))) / dt`.
pub fn segmentation_window(sigma: f64, dt: f64, v_b: f64, share: f64) -> usize {
    let mut w = 5usize;
    while w < 201 {
        let wf = w as f64;
        if 4.0 * sigma * (12.0 / (wf * (wf * wf - 1.0))).sqrt() / dt <= share * v_b.abs() {
            break;
        }
        w += 2;
    }
    w
}

/// Stick told from slip, and the velocity, window and threshold it was told on.
struct Segmentation {
    window: usize,
    v_rel: Vec<f64>,
    /// The stick threshold ([`stick_threshold`]).
    threshold: f64,
    /// The threshold the phases were cut at: the stick threshold, or 4 sigma of the
    /// window's noise where that is larger (windows for more than a tenth of the belt
    /// speed).
    detect: f64,
    sticks: Vec<(usize, usize)>,
}

/// Stick and slip told apart on a velocity of their own: a short quadratic
/// Savitzky-Golay derivative of the raw displacement `x` (the smoother signals of the
/// chain would blur the ends of every stick phase over their long window). A stick phase
/// shows only if it outlasts the window, and a window short enough for the shortest
/// phases is noisy, so the window is the data's: a short window (its noise, 4 sigma, a
/// tenth of the belt speed) measures the phases' typical (median) length, and the least
/// noisy window (4 sigma at 2, 4, 7 or 10 % of the belt speed) at most half that long
/// tells them apart, so that every phase keeps an interior clear of its smeared ends.
/// Where none is (at high rates and noise a stick phase can be shorter than the window
/// of a tenth), the phases are measured again on a window for 30 % of the belt speed and
/// the least noisy at most half their length cuts them, windows for 20 and 30 % among
/// them: the block's speed crosses that band in slip and stays in it stuck, and 4 sigma
/// of the window's noise keeps a stuck sample inside it.
fn segment(x: &[f64], sigma: f64, dt: f64, v_b: f64) -> std::result::Result<Segmentation, String> {
    let at = |window: usize| -> std::result::Result<Segmentation, String> {
        let window = window.min(x.len().max(5) | 1);
        let v = savgol::savgol_filter(x, window, 2, 1, dt)?;
        let w3 = window as f64;
        let sigma_seg = sigma * (12.0 / (w3 * (w3 * w3 - 1.0))).sqrt() / dt;
        let v_rel: Vec<f64> = v.iter().map(|v| v - v_b).collect();
        let threshold = stick_threshold(&v_rel, sigma_seg, v_b);
        let detect = threshold.max(4.0 * sigma_seg);
        let sticks = stick_phases(&v_rel, detect, window);
        Ok(Segmentation { window, v_rel, threshold, detect, sticks })
    };
    let windows: Vec<usize> = [0.02, 0.04, 0.07, 0.1, 0.2, 0.3]
        .iter()
        .map(|&share| segmentation_window(sigma, dt, v_b, share))
        .collect();
    let typical = |s: &Segmentation| {
        let mut lengths: Vec<usize> = s.sticks.iter().map(|(a, b)| b - a).collect();
        lengths.sort_unstable();
        lengths.get(lengths.len() / 2).copied()
    };
    // The least noisy of `windows` at most half a typical phase `n` long.
    let within = |n: usize, windows: &[usize]| windows.iter().copied().find(|&w| 2 * w <= n);
    // The segmentation on window `w`: `measured` itself where it is that window.
    let on = |measured: Segmentation, w: usize| if w == measured.window { Ok(measured) } else { at(w) };
    let tenth = at(windows[3])?;
    let tenth_typical = typical(&tenth);
    if let Some(w) = tenth_typical.and_then(|n| within(n, &windows[..4])) {
        return on(tenth, w);
    }
    let shortest = at(windows[5])?;
    match typical(&shortest) {
        Some(n) => {
            let w = within(n, &windows).unwrap_or(shortest.window);
            on(shortest, w)
        }
        // Phases only the window of a tenth sees (too short for any window to give
        // them an interior) are cut there, as before any were found on a shorter one.
        None if tenth_typical.is_some() => Ok(tenth),
        // No phase at all: told on the least noisy window, for its error message.
        None => at(windows[0]),
    }
}

/// |v_rel| below which the block counts as stuck: four standard deviations of the
/// velocity in stick. That is the noise of the derivative, unless the stick cluster is
/// wider (a belt whose speed varies moves the stuck block with it): its spread is read
/// robustly (median absolute deviation) from the samples within twelve noise standard
/// deviations of zero, where stick dominates. Never below a thousandth of the belt speed,
/// and never above a tenth: a block off the belt speed by more is not stuck.
fn stick_threshold(v_rel: &[f64], sigma: f64, v_b: f64) -> f64 {
    let window = (12.0 * sigma).max(1e-3 * v_b.abs());
    let mut near: Vec<f64> = v_rel.iter().filter(|v| v.abs() < window).copied().collect();
    let spread = if near.len() > 20 {
        near.sort_by(f64::total_cmp);
        let med = near[near.len() / 2];
        let mut dev: Vec<f64> = near.iter().map(|v| (v - med).abs()).collect();
        dev.sort_by(f64::total_cmp);
        1.4826 * dev[dev.len() / 2]
    } else {
        0.0
    };
    (4.0 * sigma.max(spread)).max(1e-3 * v_b.abs()).min(0.1 * v_b.abs())
}

/// Runs of `|v_rel| < threshold` at least `min_len` long that the block spends stuck
/// ([`passage`]): shorter runs are passages through zero (a reversal) or noise, not
/// sticking.
pub fn stick_phases(v_rel: &[f64], threshold: f64, min_len: usize) -> Vec<(usize, usize)> {
    let all = runs(v_rel.len(), min_len, |i| v_rel[i].abs() < threshold);
    all.into_iter().filter(|&run| !passage(v_rel, threshold, run)).collect()
}

/// The outer edge of the stick band's shell, in stick thresholds: a slip that goes beyond
/// it separates two stick phases; one that stays within it is noise ([`stuck_since`]),
/// or, around a run, the part of a passage outside the band ([`passage`]).
const SHELL: f64 = 2.0;

/// The stick phase (its first sample) each sample of `sticks` is stuck in, `None` in
/// slip. A stick phase that noise splits in two (no |v_rel| beyond the [`SHELL`]
/// between the parts) is stuck since its first part: `dwell_time` reads the time stuck
/// from there.
fn stuck_since(sticks: &[(usize, usize)], v_rel: &[f64], threshold: f64) -> Vec<Option<usize>> {
    let mut out = vec![None; v_rel.len()];
    let mut since = 0;
    for (k, &(a, b)) in sticks.iter().enumerate() {
        let split = k > 0 && v_rel[sticks[k - 1].1..a].iter().all(|v| v.abs() < SHELL * threshold);
        if !split {
            since = a;
        }
        for slot in &mut out[a..b] {
            *slot = Some(since);
        }
    }
    out
}

/// Whether the run `[a, b)` of `|v_rel| < threshold` is a slow passage of the band, not
/// a stick phase: a reversal whose relative velocity crosses zero at a modest
/// acceleration, or a slip that hovers about the threshold (a breakaway whose friction
/// hardly drops leaves the belt speed that slowly), each outlasting the window. Crossing
/// the band at constant relative acceleration takes as long as crossing the two shells
/// beside it, `threshold < |v_rel| < SHELL threshold`; a stuck block adds its stuck time
/// to the band alone. So a run counts as stuck only where it is more than twice as long
/// as the shells on its two sides: the samples in the shell from it to the nearest
/// |v_rel| beyond it (none at a recording's end), those of another run in between
/// left out (a stick phase that noise splits in two is one stick). A segment started in
/// such a passage as if stuck cannot follow the block: its breakaway is already past, or
/// never comes.
fn passage(v_rel: &[f64], threshold: f64, (a, b): (usize, usize)) -> bool {
    let shell = |side: &mut dyn Iterator<Item = usize>| {
        side.map(|i| v_rel[i].abs())
            .take_while(|&v| v < SHELL * threshold)
            .filter(|&v| v >= threshold)
            .count()
    };
    let (before, after) = (shell(&mut (0..a).rev()), shell(&mut (b..v_rel.len())));
    b - a <= 2 * (before + after)
}

/// The runs of consecutive samples of `0..n` where `inside` holds, at least `min_len`
/// long, as `[start, end)`: the one rule that cuts stick phases, from a recording's
/// velocity ([`stick_phases`]) or a simulation's mode.
pub fn runs(n: usize, min_len: usize, inside: impl Fn(usize) -> bool) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        if inside(i) {
            let s = i;
            while i < n && inside(i) {
                i += 1;
            }
            if i - s >= min_len {
                out.push((s, i));
            }
        } else {
            i += 1;
        }
    }
    out
}

impl Signals {
    /// The largest force the springs and damper can put on the block over this
    /// recording [N]: the scale a friction level is judged against.
    pub fn force_scale(&self) -> f64 {
        let r = &self.rig;
        r.k1 * self.x_scale + r.k2 * (self.x_scale + self.y_scale) + r.c1 * self.v_b.abs()
    }

    /// Slip samples away from the stick phases by the guard band, with the sign of
    /// their slip: what the equation-error fit uses.
    pub fn slip_samples(&self) -> Vec<usize> {
        let g = self.info.guard;
        let n = self.f.len();
        let mut near_stick = vec![false; n];
        for &(s, e) in &self.sticks {
            for flag in near_stick.iter_mut().take((e + g).min(n)).skip(s.saturating_sub(g)) {
                *flag = true;
            }
        }
        let edge = self.info.window;
        (edge..n.saturating_sub(edge))
            .filter(|&i| !near_stick[i] && self.v_rel[i].abs() >= self.info.stick_threshold)
            .collect()
    }

    /// The last sample of each stick phase that a slip follows, with the direction of
    /// that slip: where the equation-error fit reads a static value from the low-passed
    /// force (the diagnosis reads breakaways from the positions, `breakaways`).
    pub fn stick_ends(&self) -> Vec<(usize, f64)> {
        let n = self.f.len();
        self.sticks
            .iter()
            .filter(|&&(s, e)| s > 0 && e + 1 < n)
            .map(|&(_, e)| (e - 1, self.v_rel[(e + self.info.window / 2).min(n - 1)].signum()))
            .collect()
    }

    /// Whether samples `a..=b` slip with v_rel > 0 and with v_rel < 0 for at least a
    /// segmentation window each (shorter excursions are noise or ringing).
    pub fn slip_directions(&self, a: usize, b: usize) -> [bool; 2] {
        let min_run = self.info.segmentation_window;
        [1.0, -1.0].map(|sign| {
            let mut run = 0;
            self.v_seg_rel[a..=b].iter().any(|v| {
                run = if sign * v > self.info.segmentation_threshold { run + 1 } else { 0 };
                run >= min_run
            })
        })
    }

    /// Normal-force change `dN = k3 y + c2 w` at sample i.
    pub fn dn(&self, rig: &crate::model::BeltRig, i: usize) -> f64 {
        rig.dn(self.y[i], self.w[i])
    }
}

/// Distance slid from the start of the recording at each sample [m]. Each sample's
/// increment is |v_rel| dt in slip and 0 in stick; but the filtered velocity is smeared
/// over the ends of a slip phase that stick detection counts as stuck, so a phase's sum
/// falls short (by 1 % on the fixtures, enough for `fade`'s s0 to come out 1 % low).
/// Between two stick phases that slip one way (no sample beyond the stick threshold
/// the other way), the distance is exact from the positions instead: the displacement
/// against the belt, `q = x - v_b t`, is constant in stick, and the phase slid the change
/// of its stick means (taken over the middle halves, away from the detected ends). The
/// phase's increments are scaled to that total. (Under belt_speed_ripple the stuck
/// block's `x - v_b t` oscillates, and a mean over part of a period is off by up to
/// `v_b eps / w`: then these distances are only as good as that.)
fn sliding_distance(
    q: &[f64],
    v_rel: &[f64],
    sticks: &[(usize, usize)],
    stuck_from: &[Option<usize>],
    threshold: f64,
    dt: f64,
) -> Vec<f64> {
    let n = q.len();
    let mut inc = vec![0.0; n];
    for i in 1..n {
        if stuck_from[i].is_none() {
            inc[i] = 0.5 * (v_rel[i].abs() + v_rel[i - 1].abs()) * dt;
        }
    }
    let mean_q = |(a, b): (usize, usize)| {
        let (lo, hi) = (a + (b - a) / 4, b - (b - a) / 4);
        let m = (hi - lo).max(1);
        q[lo..hi.max(lo + 1)].iter().sum::<f64>() / m as f64
    };
    // The slip the recording may open with counts from its first sample, as from a
    // stick phase of one sample (where the filtered velocity is least sure: at the
    // zero-phase filter's edge).
    let opening = sticks.first().filter(|s| s.0 > 1).map(|_| (0, 1));
    let phases: Vec<(usize, usize)> = opening.into_iter().chain(sticks.iter().copied()).collect();
    for w in phases.windows(2) {
        let (end, next) = (w[0].1, w[1].0);
        if next <= end {
            continue;
        }
        let pos = v_rel[end..next].iter().any(|&v| v > threshold);
        let neg = v_rel[end..next].iter().any(|&v| v < -threshold);
        let sum: f64 = inc[end..=next].iter().sum();
        if pos == neg || !(sum > 0.0) {
            continue;
        }
        let exact = (mean_q(w[1]) - mean_q(w[0])).abs();
        inc[end..=next].iter_mut().for_each(|d| *d *= exact / sum);
    }
    let mut s = vec![0.0; n];
    for i in 1..n {
        s[i] = s[i - 1] + inc[i];
    }
    s
}

#[cfg(test)]
mod tests {
    use super::stick_phases;

    /// v_rel sampled at 1 kHz: a slip at constant relative acceleration `a` [m/s^2] from
    /// `from` [m/s] for `n` samples.
    fn ramp(from: f64, a: f64, n: usize) -> Vec<f64> {
        (0..n).map(|i| from + a * i as f64 * 1e-3).collect()
    }

    /// Band 0.01 m/s, window 5: a stick phase of 40 samples between a decelerating and an
    /// accelerating slip is kept; a reversal through the band at 2 m/s^2 (10 samples in
    /// it, as long as the shells beside it) and a slip hovering at 0.0085-0.0105 m/s for 50
    /// samples are not, though both outlast the window.
    #[test]
    fn passages_of_the_band_are_not_stick_phases() {
        let threshold = 0.01;
        let mut stick = ramp(-0.2, 5.0, 40);
        stick.extend(vec![0.0; 40]);
        stick.extend(ramp(0.0, -5.0, 40));
        let found = stick_phases(&stick, threshold, 5);
        assert_eq!(found.len(), 1);
        let (a, b) = found[0];
        assert!(a >= 38 && b <= 82 && b - a >= 40, "{found:?}");

        let reversal = ramp(-0.1, 2.0, 100);
        let inside = reversal.iter().filter(|v| v.abs() < threshold).count();
        assert!(inside >= 9, "{inside} samples in the band");
        assert_eq!(stick_phases(&reversal, threshold, 5), vec![]);

        let mut hover = ramp(0.1, -10.0, 9);
        hover.extend((0..50).map(|i| 0.0095 + 0.001 * (i as f64 * 0.7).sin()));
        hover.extend(ramp(0.012, 0.1, 200));
        assert!(runs_below(&hover, threshold) >= 1);
        assert_eq!(stick_phases(&hover, threshold, 5), vec![]);
    }

    /// A stick phase split by a noise spike (1.5 times the band for three samples) is
    /// stuck since its first part; one after a slip beyond twice the band, since its own.
    #[test]
    fn a_stick_phase_split_by_noise_dates_from_its_first_part() {
        let mut v = vec![0.0; 60];
        v[20..23].fill(0.015);
        v[40..45].fill(-0.05);
        let sticks = stick_phases(&v, 0.01, 5);
        assert_eq!(sticks, vec![(0, 20), (23, 40), (45, 60)]);
        let since = super::stuck_since(&sticks, &v, 0.01);
        assert_eq!((since[10], since[21], since[30], since[50]), (Some(0), None, Some(0), Some(45)));
    }

    /// The runs the band alone finds, before the passage test.
    fn runs_below(v: &[f64], threshold: f64) -> usize {
        super::runs(v.len(), 5, |i| v[i].abs() < threshold).len()
    }
}
