//! The effect library: each effect of docs/MODEL.md (effects) is one value that knows its name, its
//! parameters (how each is fitted, and a start read from the residuals), how it enters
//! the model (and so the simulator), and the residual signature it predicts. A new
//! effect is a new value in [`library`]; the diagnosis knows none of them by name.

use super::residuals::Residuals;
use crate::identify::space::{Param, Transform};
use crate::model::*;
use crate::stats::{normal_isf, regression_z, t_as_z};
use rayon::prelude::*;

const fn pos(name: &'static str) -> Param {
    Param { name, transform: Transform::Log }
}

/// What the residuals say about an effect: how strongly its signature shows (a
/// z-score: large means the base model misses it) and where its parameters start.
#[derive(Clone, Debug)]
pub struct Signature {
    pub z: f64,
    pub detail: String,
    pub start: Vec<f64>,
    /// Whether the residuals held what the test needs (else z is 0 and says nothing).
    pub measured: bool,
}

impl Signature {
    fn none(why: &str, start: Vec<f64>) -> Signature {
        Signature { z: 0.0, detail: why.into(), start, measured: false }
    }
}

pub trait Effect: Sync + Send {
    /// The name used in every file (docs/MODEL.md, effects).
    fn name(&self) -> &'static str;
    fn params(&self) -> &'static [Param];
    /// Base parameters the effect takes over (held fixed while it is fitted).
    fn replaces(&self) -> &'static [usize] {
        &[]
    }
    /// The parameters the effect adds to the base model (less those it replaces).
    fn added(&self) -> f64 {
        self.params().len() as f64 - self.replaces().len() as f64
    }
    /// Switch the effect on in `model` with values `v` (in the order of `params`).
    fn apply(&self, model: &mut BeltModel, v: &[f64]);
    /// The residual signature this effect predicts, tested on the base model's residuals.
    fn signature(&self, model: &BeltModel, r: &Residuals) -> Signature;
    /// How each parameter is fitted on recordings sampled every `dt`: by default as
    /// `params` says; time constants are bounded below by the sampling, which cannot
    /// resolve them shorter (and a shorter one makes the model stiff).
    fn transforms(&self, _dt: f64) -> Vec<Transform> {
        self.params().iter().map(|p| p.transform).collect()
    }
    /// Starts to try for the fit: the signature's, and for a time or length constant
    /// that the residual only roughly pins, the same a decade apart around it.
    fn starts(&self, sig: &Signature) -> Vec<Vec<f64>> {
        vec![sig.start.clone()]
    }
}

/// `sig.start` with entry `k` scaled by 1/3 and 3 beside it.
fn spread(sig: &Signature, k: usize) -> Vec<Vec<f64>> {
    [1.0, 1.0 / 3.0, 3.0]
        .iter()
        .map(|f| {
            let mut v = sig.start.clone();
            v[k] *= f;
            v
        })
        .collect()
}

/// Every effect the diagnosis can trace.
pub fn library() -> Vec<Box<dyn Effect>> {
    vec![
        Box::new(StribeckEffect),
        Box::new(DwellEffect),
        Box::new(MemoryEffect),
        Box::new(FadeEffect),
        Box::new(RippleEffect),
        Box::new(PivotEffect),
    ]
}

/// `stribeck`: the linear branch curved. Signature: curvature of the slip residual
/// against u on T+ (the u^2 term, beside the line, of the residual's regression).
struct StribeckEffect;
impl Effect for StribeckEffect {
    fn name(&self) -> &'static str {
        "stribeck"
    }
    fn params(&self) -> &'static [Param] {
        const P: [Param; 4] = [pos("Tc"), pos("Ts"), pos("vs"), pos("delta")];
        &P
    }
    fn replaces(&self) -> &'static [usize] {
        &[0, 1, 2]
    }
    fn apply(&self, m: &mut BeltModel, v: &[f64]) {
        m.effects.stribeck = Some(Stribeck { tc: v[0], ts: v[1], vs: v[2], delta: v[3] });
    }
    fn transforms(&self, _dt: f64) -> Vec<Transform> {
        // Below delta = 1/2 the curve's slope at u = 0 is too steep to integrate well.
        vec![Transform::Log, Transform::Log, Transform::Log, Transform::Between(0.5, 20.0)]
    }
    fn signature(&self, m: &BeltModel, r: &Residuals) -> Signature {
        let tp = &m.friction.t_plus;
        let start = vec![tp.tmin_p, tp.ts_p, tp.vmax_p / 3.0, 1.5];
        let s: Vec<_> = r.slip.iter().filter(|s| s.sign > 0.0).collect();
        if s.len() < 30 {
            return Signature::none("T+ is not exercised", start);
        }
        let y: Vec<f64> = s.iter().map(|s| s.resid).collect();
        let u: Vec<f64> = s.iter().map(|s| s.u).collect();
        let u2: Vec<f64> = u.iter().map(|u| u * u).collect();
        match regression_z(&y, &[u, u2], 1) {
            Some((b, _, z)) => Signature {
                z: z.abs(),
                detail: format!("curvature of the T+ residual: {b:.3e} N s^2/m^2 (z = {z:.1})"),
                start,
                measured: true,
            },
            None => Signature::none("too few T+ samples", start),
        }
    }
}

/// `dwell_time`: static friction growing with the stick time. Signature: breakaway
/// residual rising with the length of the stick phase before it.
struct DwellEffect;
impl Effect for DwellEffect {
    fn name(&self) -> &'static str {
        "dwell_time"
    }
    fn params(&self) -> &'static [Param] {
        const P: [Param; 2] = [pos("g"), pos("tau")];
        &P
    }
    fn apply(&self, m: &mut BeltModel, v: &[f64]) {
        m.effects.dwell_time = Some(DwellTime { g: v[0], tau: v[1] });
    }
    fn transforms(&self, dt: f64) -> Vec<Transform> {
        vec![Transform::Log, Transform::Between(dt, 1e5 * dt)]
    }
    fn starts(&self, sig: &Signature) -> Vec<Vec<f64>> {
        spread(sig, 1)
    }
    fn signature(&self, _m: &BeltModel, r: &Residuals) -> Signature {
        let b = &r.breakaways;
        let tau0 = crate::stats::median(&mut b.iter().map(|b| b.ts).collect::<Vec<_>>());
        let start = vec![0.1, tau0.max(r.dt)];
        // The force the breakaway overcame beyond the model's static limit, in the
        // direction it slipped: from the positions for the gain's start, from the
        // low-passed force (whose smear grows with the drop) for the test.
        let y: Vec<f64> = b.iter().map(|b| -b.sign * b.resid).collect();
        let y_lp: Vec<f64> = b.iter().map(|b| -b.sign * b.resid_lowpassed).collect();
        let x: Vec<f64> = b.iter().map(|b| b.ts.ln()).collect();
        // (A recording of a few cycles has a few breakaways: their t is read as the z of
        // its tail, n - 2 degrees of freedom.)
        match regression_z(&y_lp, &[x], 0) {
            Some((c, _, t)) => {
                let z = t_as_z(t, b.len() as f64 - 2.0);
                // The gain start: the mean excess over the static value, as the factor
                // at the median stick time; else (a base whose static values absorbed the
                // gain) the slope, y ~ T0 g ln ts near the middle.
                let t0 = crate::stats::median(&mut b.iter().map(|b| b.static_value).collect::<Vec<_>>());
                let excess = y.iter().sum::<f64>() / y.len() as f64 / t0.max(1e-12);
                let g = if excess > 0.0 { excess / (1.0 - (-1.0f64).exp()) } else { c / t0.max(1e-12) };
                Signature {
                    z,
                    detail: format!("breakaway force against ln(stick time): {c:.3e} N (z = {z:.1})"),
                    start: vec![g.clamp(0.01, 2.0), tau0],
                    measured: true,
                }
            }
            // (The regression needs three degrees of freedom beyond its two coefficients.)
            None if b.len() < 5 => Signature::none("too few breakaways", start),
            None => Signature::none("breakaways do not vary", start),
        }
    }
}

/// `frictional_memory`: friction lagging the branch. Signature: slip residual in phase
/// with `T'(u) a` (the lag `tau dT/dt`), a hysteresis against the sign of acceleration.
struct MemoryEffect;
impl Effect for MemoryEffect {
    fn name(&self) -> &'static str {
        "frictional_memory"
    }
    fn params(&self) -> &'static [Param] {
        const P: [Param; 1] = [pos("tau")];
        &P
    }
    fn apply(&self, m: &mut BeltModel, v: &[f64]) {
        m.effects.frictional_memory = Some(FrictionalMemory { tau: v[0] });
    }
    fn transforms(&self, dt: f64) -> Vec<Transform> {
        vec![Transform::Between(dt, 1e4 * dt)]
    }
    fn starts(&self, sig: &Signature) -> Vec<Vec<f64>> {
        spread(sig, 0)
    }
    fn signature(&self, _m: &BeltModel, r: &Residuals) -> Signature {
        let y: Vec<f64> = r.slip.iter().map(|s| s.resid).collect();
        let x: Vec<f64> = r.slip.iter().map(|s| s.slope * s.a).collect();
        match regression_z(&y, &[x], 0) {
            Some((tau, _, z)) => Signature {
                z,
                detail: format!("slip residual against T'(u) a: lag {tau:.3e} s (z = {z:.1})"),
                start: vec![tau.abs().clamp(10.0 * r.dt, 1.0)],
                measured: true,
            },
            None => Signature::none("too few slip samples", vec![10.0 * r.dt]),
        }
    }
}

/// `fade`: friction falling with sliding distance. Signature: slip residual following
/// `-sgn(v_rel) T(u) s`, a trend with the distance slid.
struct FadeEffect;
impl Effect for FadeEffect {
    fn name(&self) -> &'static str {
        "fade"
    }
    fn params(&self) -> &'static [Param] {
        const P: [Param; 2] = [Param { name: "d", transform: Transform::Logit }, pos("s0")];
        &P
    }
    fn apply(&self, m: &mut BeltModel, v: &[f64]) {
        m.effects.fade = Some(Fade { d: v[0], s0: v[1] });
    }
    fn starts(&self, sig: &Signature) -> Vec<Vec<f64>> {
        spread(sig, 1)
    }
    fn signature(&self, _m: &BeltModel, r: &Residuals) -> Signature {
        let smax = r.slip.iter().map(|s| s.s).fold(0.0, f64::max).max(1e-9);
        let y: Vec<f64> = r.slip.iter().map(|s| s.resid).collect();
        // F = -sgn T fade: the scale of T is the base fit's; what is left is the trend.
        let scale: Vec<f64> = r.slip.iter().map(|s| -s.sign * s.branch).collect();
        let trend: Vec<f64> = r.slip.iter().map(|s| -s.sign * s.branch * s.s / smax).collect();
        // The start: the decay length whose saturating trend, T(u) (1 - exp(-s/s0)), the
        // residual follows best, on a grid from the distance slid down to a hundredth of
        // it (a fade that levels off early shows in the linear trend only as its start),
        // and d = -c of that regression.
        let saturating = |s0: f64| -> Vec<f64> {
            r.slip.iter().map(|s| -s.sign * s.branch * (1.0 - (-s.s / s0).exp())).collect()
        };
        let start = [1.0, 0.3, 0.1, 0.03, 0.01]
            .iter()
            .filter_map(|f| {
                let s0 = f * smax;
                regression_z(&y, &[scale.clone(), saturating(s0)], 1).map(|(c, _, z)| (z, c, s0))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or(vec![0.1, smax], |(_, c, s0)| vec![(-c).clamp(0.02, 0.9), s0]);
        match regression_z(&y, &[scale, trend], 1) {
            // fade ~ 1 - d s / s0 for s << s0: the linear trend tests for it.
            Some((c, _, z)) => Signature {
                z: -z,
                detail: format!(
                    "slip residual against T(u) s: {:.3} of the friction over the recording (z = {:.1})",
                    -c, -z
                ),
                start,
                measured: true,
            },
            None => Signature::none("too few slip samples", start),
        }
    }
}

/// `belt_speed_ripple`: a belt speed that oscillates. Signature: a spectral line in the
/// stick-phase displacement against the belt (where the block moves with the belt):
/// the largest least-squares sinusoid over a frequency grid, its power against the
/// sensor noise (chi-square with two degrees of freedom), corrected for the number of
/// frequencies searched.
struct RippleEffect;
impl Effect for RippleEffect {
    fn name(&self) -> &'static str {
        "belt_speed_ripple"
    }
    fn params(&self) -> &'static [Param] {
        const P: [Param; 3] = [
            Param { name: "eps", transform: Transform::Logit },
            pos("f"),
            Param { name: "psi", transform: Transform::Identity },
        ];
        &P
    }
    fn apply(&self, m: &mut BeltModel, v: &[f64]) {
        m.effects.belt_speed_ripple = Some(BeltSpeedRipple { eps: v[0], f: v[1], psi: v[2] });
    }
    fn transforms(&self, dt: f64) -> Vec<Transform> {
        // A ripple faster than a quarter of the sampling rate is not seen, only aliased.
        vec![Transform::Logit, Transform::Between(0.0, 0.25 / dt), Transform::Identity]
    }
    fn signature(&self, _m: &BeltModel, r: &Residuals) -> Signature {
        let pts = &r.stick;
        let default = vec![0.01, 1.0, 0.0];
        if pts.len() < 50 || !(r.sigma_x > 0.0) || r.duration <= 0.0 || !(r.belt_speed > 0.0) {
            return Signature::none("too little stick", default);
        }
        let Some(Line { power, f, a, b, m }) = strongest_line(pts, r) else {
            return Signature::none(
                "a recording too short for a line below a tenth of the sampling rate",
                default,
            );
        };
        // P(max of m chi2_2 > power) = 1 - (1 - exp(-power/2))^m.
        let p_one = (-power / 2.0).exp();
        let p = if p_one * m as f64 > 1e-6 { 1.0 - (1.0 - p_one).powf(m as f64) } else { p_one * m as f64 };
        let z = normal_isf(p.max(1e-300));
        // x = x0 - (v_b eps / w) cos(w t + psi) in stick: amplitude A = v_b eps / w.
        let amp = (a * a + b * b).sqrt();
        let w = 2.0 * std::f64::consts::PI * f;
        // a sin + b cos = -A cos(w t + psi) => psi = atan2(a, -b).
        let psi = a.atan2(-b);
        // (A start for a fraction: below 1.)
        let eps = (amp * w / r.belt_speed).min(0.5);
        Signature {
            z,
            detail: format!(
                "spectral line in the stick-phase displacement at {f:.3} Hz, amplitude {amp:.3e} m, eps {eps:.3} (z = {z:.1})"
            ),
            start: vec![eps, f, psi],
            measured: true,
        }
    }
}

/// The strongest least-squares sinusoid in the stick residual, over `m` frequencies.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Line {
    power: f64,
    f: f64,
    a: f64,
    b: f64,
    m: usize,
}

/// [`Line`] of a stick residual, each residual's computed once: every model without a
/// ripple has the same one (the belt is the nominal one), and a round screens two such
/// bases, the second round a third. The last few are kept.
fn strongest_line(pts: &[(f64, f64, usize)], r: &Residuals) -> Option<Line> {
    type Key = (Vec<(f64, f64, usize)>, [f64; 3]);
    static MEMO: std::sync::Mutex<Vec<(Key, Option<Line>)>> = std::sync::Mutex::new(Vec::new());
    let scalars = [r.sigma_x, r.duration, r.dt];
    if let Ok(memo) = MEMO.lock() {
        if let Some((_, line)) = memo.iter().find(|(k, _)| k.1 == scalars && k.0 == pts) {
            return *line;
        }
    }
    let line = periodogram_peak(pts, r);
    if let Ok(mut memo) = MEMO.lock() {
        if memo.len() >= 4 {
            memo.remove(0);
        }
        memo.push(((pts.to_vec(), scalars), line));
    }
    line
}

/// The periodogram's peak, see [`RippleEffect`].
fn periodogram_peak(pts: &[(f64, f64, usize)], r: &Residuals) -> Option<Line> {
    let nphase = pts.iter().map(|p| p.2).max().unwrap_or(0) + 1;
    let f_lo = 2.0 / r.duration;
    let f_hi = (0.1 / r.dt).min(50.0);
    let df = 0.25 / r.duration;
    // One pass per frequency: each point's sine and cosine rotated on from the last
    // frequency (an angle addition, exact to rounding over the grid), the phase
    // means removed through the per-phase sums, e.g. sum (s - mean_p s)^2 =
    // sum s^2 - sum_p S_p^2 / n_p.
    let mut count = vec![0.0; nphase];
    let mut dsum = vec![0.0; nphase];
    for &(_, d, p) in pts {
        count[p] += 1.0;
        dsum[p] += d;
    }
    let dw = 2.0 * std::f64::consts::PI * df;
    if !(f_hi >= f_lo) {
        return None;
    }
    // The grid f_lo + k df up to f_hi, f_hi itself included when the grid lands on it.
    let m = ((f_hi - f_lo) / df + 1e-9).floor() as usize + 1;
    // The grid in a fixed number of blocks (the same result on any number of
    // threads), each block's rotation started afresh from its first frequency.
    const BLOCKS: usize = 16;
    let per = m.div_ceil(BLOCKS);
    let line = |k0: usize| {
        let f0 = f_lo + k0 as f64 * df;
        let mut rot: Vec<(f64, f64, f64, f64)> = pts
            .iter()
            .map(|&(t, _, _)| {
                let (s, c) = (2.0 * std::f64::consts::PI * f0 * t).sin_cos();
                let (sr, cr) = (dw * t).sin_cos();
                (s, c, sr, cr)
            })
            .collect();
        let mut sums = vec![(0.0, 0.0); nphase];
        let mut best = (0.0, f_lo, 0.0, 0.0);
        for k in k0..(k0 + per).min(m) {
            let f = f_lo + k as f64 * df;
            sums.iter_mut().for_each(|v| *v = (0.0, 0.0));
            let (mut ss, mut cc, mut sc, mut sy, mut cy) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (&(_, d, p), &(s, c, _, _)) in pts.iter().zip(&rot) {
                sums[p].0 += s;
                sums[p].1 += c;
                ss += s * s;
                cc += c * c;
                sc += s * c;
                sy += s * d;
                cy += c * d;
            }
            for (p, &(sp, cp)) in sums.iter().enumerate() {
                if count[p] > 0.0 {
                    ss -= sp * sp / count[p];
                    cc -= cp * cp / count[p];
                    sc -= sp * cp / count[p];
                    sy -= sp * dsum[p] / count[p];
                    cy -= cp * dsum[p] / count[p];
                }
            }
            let det = ss * cc - sc * sc;
            if det > 0.0 {
                let a = (cc * sy - sc * cy) / det;
                let b = (ss * cy - sc * sy) / det;
                let power = (a * sy + b * cy) / (r.sigma_x * r.sigma_x);
                if power > best.0 {
                    best = (power, f, a, b);
                }
            }
            for v in rot.iter_mut() {
                let (s, c, sr, cr) = *v;
                *v = (s * cr + c * sr, c * cr - s * sr, sr, cr);
            }
        }
        best
    };
    let blocks: Vec<_> = (0..m).step_by(per.max(1)).collect::<Vec<_>>().into_par_iter().map(line).collect();
    // The strongest line, the lowest frequency of equals.
    let (power, f, a, b) =
        blocks.into_iter().fold((0.0, f_lo, 0.0, 0.0), |b, c| if c.0 > b.0 { c } else { b });
    Some(Line { power, f, a, b, m })
}

/// `pivot_friction`: dry friction at the angle body's pivot. Signature: the angle-body
/// equation's residual following `-sgn(w)`.
struct PivotEffect;
impl Effect for PivotEffect {
    fn name(&self) -> &'static str {
        "pivot_friction"
    }
    fn params(&self) -> &'static [Param] {
        const P: [Param; 1] = [pos("Fp")];
        &P
    }
    fn apply(&self, m: &mut BeltModel, v: &[f64]) {
        m.effects.pivot_friction = Some(PivotFriction { fp: v[0] });
    }
    fn signature(&self, _m: &BeltModel, r: &Residuals) -> Signature {
        let y: Vec<f64> = r.angle.iter().map(|a| a.1).collect();
        let x: Vec<f64> = r.angle.iter().map(|a| PivotFriction::sign(a.0)).collect();
        match regression_z(&y, &[x], 0) {
            Some((fp, _, z)) => Signature {
                z,
                detail: format!("angle-body residual against -sgn(w): {fp:.3e} N (z = {z:.1})"),
                start: vec![fp.abs().max(1e-6)],
                measured: true,
            },
            None => Signature::none("too few samples", vec![1e-3]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::residuals::{Residuals, SlipSample};

    /// The SI rig's model (fixtures/models/si_pos.toml): a signature reads its branches.
    fn si_pos() -> BeltModel {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let crate::model::Model::Belt(model) =
            crate::io::model_file::read_model(&root.join("fixtures/models/si_pos.toml")).unwrap().model
        else {
            panic!("a belt model")
        };
        model
    }

    /// A ripple injected into stick-phase displacements (40 phases of 0.3 s over 20 s,
    /// each with its own offset, noise at half the line's amplitude) is found at its
    /// frequency, amplitude and phase.
    #[test]
    fn the_periodogram_finds_an_injected_line() {
        let (amp, f, psi, sigma) = (2e-5, 3.1, 0.7, 1e-5);
        let w = 2.0 * std::f64::consts::PI * f;
        let v_b = 0.2;
        let mut r =
            Residuals { dt: 1e-3, duration: 20.0, sigma_x: sigma, belt_speed: v_b, ..Default::default() };
        // A deterministic stand-in for noise: a sum of incommensurate sines, rms sigma.
        let noise = |t: f64| sigma * ((1234.5 * t).sin() + (987.6 * t + 1.0).sin());
        for p in 0..40 {
            let t0 = 0.5 * p as f64;
            let pts: Vec<(f64, f64)> = (0..300)
                .map(|i| t0 + i as f64 * 1e-3)
                .map(|t| (t, -amp * (w * t + psi).cos() + 0.3 + noise(t)))
                .collect();
            let mean = pts.iter().map(|q| q.1).sum::<f64>() / pts.len() as f64;
            r.stick.extend(pts.into_iter().map(|(t, d)| (t, d - mean, p)));
        }
        let model = si_pos();
        let sig = RippleEffect.signature(&model, &r);
        let (eps, f_found, psi_found) = (sig.start[0], sig.start[1], sig.start[2]);
        assert!(sig.z > 10.0, "z {}", sig.z);
        assert!((f_found - f).abs() <= 0.25 / 20.0, "f {f_found}");
        // The displacement's amplitude is v_b eps / w.
        assert!((eps * v_b / w / amp - 1.0).abs() < 0.05, "eps {eps}, truth {}", amp * w / v_b);
        let dpsi = (psi_found - psi).rem_euclid(2.0 * std::f64::consts::PI);
        assert!(dpsi.min(2.0 * std::f64::consts::PI - dpsi) < 0.1, "psi {psi_found}");
    }

    /// A fade that levels off within a hundredth of the distance slid (d 0.3, s0 0.1 m
    /// over 10 m), left in the slip residual of a base whose level took up its long-run
    /// factor: the start is its decay length and depth, where the linear trend's would
    /// put s0 at the whole distance.
    #[test]
    fn a_fade_that_levels_off_early_starts_at_its_decay_length() {
        let (d, s0, level) = (0.3, 0.1, 2.0);
        let slip: Vec<SlipSample> = (0..4000)
            .map(|i| {
                let s = 10.0 * i as f64 / 3999.0;
                let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                // The measured force is the true one; the base's is the long-run level.
                let truth = level * (1.0 - d * (1.0 - (-s / s0).exp()));
                let noise = 0.01 * (7.3 * i as f64).sin();
                let resid = sign * (truth - level * (1.0 - d)) + noise;
                SlipSample { t: i as f64, u: 0.1, sign, resid: -resid, branch: level, slope: 0.0, a: 0.0, s }
            })
            .collect();
        let r = Residuals { slip, dt: 1e-3, duration: 4.0, ..Default::default() };
        let model = si_pos();
        let sig = FadeEffect.signature(&model, &r);
        assert!(sig.z > 3.0, "z {}", sig.z);
        assert!((sig.start[1] - s0).abs() < 1e-9, "s0 {}", sig.start[1]);
        assert!((sig.start[0] - d).abs() < 0.01 * d, "d {}", sig.start[0]);
    }
}
