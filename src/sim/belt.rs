//! The 2-DOF belt rig of docs/MODEL.md (the belt rig) as a hybrid system, with every effect of docs/MODEL.md.
//!
//! State (component: meaning): 0 t, 1 x, 2 v, 3 y, 4 w, 5 s (sliding distance, for
//! `fade`), 6 T~ (the lagged friction of `frictional_memory`), 7 W_f (work done by
//! friction on the block), 8 W_d (work dissipated by the dampers and the pivot). The
//! last two integrate power so that the energy balance can be checked exactly:
//! `E(t) - E(0) = W_f - W_d` with `E` the mechanical energy.
//!
//! Within a slip mode the friction sign is the mode's, not `sgn(v_rel)`: the right-hand
//! side is then smooth up to and across the switching surface, which the dense output,
//! the root search and Hénon's step all need.

use super::hybrid::HybridSystem;
use crate::model::BeltModel;

pub const T: usize = 0;
pub const X: usize = 1;
pub const V: usize = 2;
pub const Y: usize = 3;
pub const W: usize = 4;
pub const S: usize = 5;
pub const TM: usize = 6;
pub const WF: usize = 7;
pub const WD: usize = 8;
pub const DIM: usize = 9;

/// Stick, or slip in the direction of `v_rel`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    Stick,
    /// `v_rel > 0`, branch T+.
    SlipPos,
    /// `v_rel < 0`, branch T-.
    SlipNeg,
}

impl Phase {
    /// The output code: sgn(v_rel), 0 in stick.
    pub fn code(self) -> i8 {
        match self {
            Phase::Stick => 0,
            Phase::SlipPos => 1,
            Phase::SlipNeg => -1,
        }
    }
    pub fn sign(self) -> f64 {
        self.code() as f64
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mode {
    pub phase: Phase,
    /// When the current stick phase began (for `dwell_time`).
    pub since: f64,
    /// In slip: the friction magnitude is clamped at 0 (the contact has lifted off).
    pub lifted: bool,
    /// In slip on the linear T+: beyond vmax_p, where the branch is held at Tmin_p.
    pub past_vmax: bool,
    /// A stick phase entered by settling an accumulation of switchings.
    pub settled: bool,
}

/// Switchings at one instant after which `classify_at_rest` settles on stick.
const SETTLE: u32 = 3;

/// The stick-phase quantities at one state: required force, limits, and their rates.
#[derive(Clone, Copy, Debug)]
pub struct StickLimits {
    pub f_req: f64,
    pub lo: f64,
    pub hi: f64,
    pub f_req_rate: f64,
    pub lo_rate: f64,
    pub hi_rate: f64,
}

pub struct BeltSystem {
    pub model: BeltModel,
    pub v_b: f64,
    /// Force scale: the larger static value.
    f_scale: f64,
    /// The static values T+(0) and T-(0) at preload, computed once.
    static_pos: f64,
    static_neg: f64,
    /// How long the block has been stuck when a run starts stuck [s].
    pub stuck_for: f64,
    /// The ripple's phase at the last time it was computed in full.
    ripple: RipplePhase,
}

/// The sine and cosine of a rippling belt's phase `omega t + psi`, from those at an
/// anchor time `t_a` by the angle-addition formulas and short Taylor series of the
/// offset `omega (t - t_a)`, while that stays within [`RipplePhase::REACH`]; beyond, the
/// anchor moves to `t`. A simulation asks at the stages and the event tests of each
/// step, all within a step of one another, and a sine and cosine each time were 15 %
/// of the ripple fixture's identify run (8 % now). The result is as accurate as the direct one (the offset's
/// rounding is that of a number below REACH, not of the whole phase). (A `Cell`: a
/// `BeltSystem` serves one run, on one thread.)
#[derive(Clone, Debug)]
struct RipplePhase(std::cell::Cell<Anchor>);

/// The anchor time, the sine and cosine there, and the omega and psi they are of.
type Anchor = (f64, f64, f64, f64, f64);

impl RipplePhase {
    /// The largest offset [rad] taken from the anchor: the series below (to x^13 and
    /// x^14) then err by below 1e-21.
    const REACH: f64 = 0.25;

    fn new() -> Self {
        RipplePhase(std::cell::Cell::new((f64::NAN, 0.0, 0.0, f64::NAN, f64::NAN)))
    }

    fn sin_cos(&self, omega: f64, psi: f64, t: f64) -> (f64, f64) {
        let (ta, sa, ca, om, ps) = self.0.get();
        let x = omega * (t - ta);
        if x.abs() <= Self::REACH && om == omega && ps == psi {
            let (sx, cx) = small_sin_cos(x);
            (sa * cx + ca * sx, ca * cx - sa * sx)
        } else {
            let (s, c) = (omega * t + psi).sin_cos();
            self.0.set((t, s, c, omega, psi));
            (s, c)
        }
    }
}

/// sin x and cos x for |x| <= [`RipplePhase::REACH`] by their Taylor series in x^2,
/// evaluated by Estrin's scheme: pairs of terms at once, so that the multiplications
/// do not wait on one another as Horner's chain does (which made this as slow as the
/// library's sine and cosine).
fn small_sin_cos(x: f64) -> (f64, f64) {
    // (-1)^k / (2k + 1)! and (-1)^k / (2k)!.
    const S: [f64; 7] =
        [1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0, -1.0 / 39916800.0, 1.0 / 6227020800.0];
    const C: [f64; 8] = [
        1.0,
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40320.0,
        -1.0 / 3628800.0,
        1.0 / 479001600.0,
        -1.0 / 87178291200.0,
    ];
    let y = x * x;
    let y2 = y * y;
    let y4 = y2 * y2;
    let s = (S[0] + S[1] * y) + y2 * (S[2] + S[3] * y) + y4 * ((S[4] + S[5] * y) + y2 * S[6]);
    let c = (C[0] + C[1] * y) + y2 * (C[2] + C[3] * y) + y4 * ((C[4] + C[5] * y) + y2 * (C[6] + C[7] * y));
    (x * s, c)
}

impl BeltSystem {
    pub fn new(model: BeltModel, v_b: f64) -> Self {
        let (static_pos, static_neg) = (model.branch(1.0, 0.0), model.branch(-1.0, 0.0));
        // Without friction at all, forces scale with the spring at the belt's travel
        // over one time unit, so that tolerances never vanish.
        let r = &model.rig;
        let spring = r.k1 * v_b.abs() * (r.m / r.k1).sqrt();
        let f_scale = static_pos.max(static_neg).max(if spring > 0.0 { spring } else { 1.0 } * 1e-6);
        BeltSystem { model, v_b, f_scale, static_pos, static_neg, stuck_for: 0.0, ripple: RipplePhase::new() }
    }

    /// Belt velocity and its first two derivatives at `t`.
    pub fn belt(&self, t: f64) -> (f64, f64, f64) {
        match &self.model.effects.belt_speed_ripple {
            None => (self.v_b, 0.0, 0.0),
            Some(r) => r.belt(self.v_b, self.ripple.sin_cos(r.omega(), r.psi, t)),
        }
    }

    /// The `fade` factor after sliding `s`.
    pub fn fade(&self, s: f64) -> f64 {
        match &self.model.effects.fade {
            Some(f) => 1.0 - f.d * (1.0 - (-s / f.s0).exp()),
            None => 1.0,
        }
    }

    /// `dwell_time` factor and its rate after `ts` in stick.
    pub fn dwell(&self, ts: f64) -> (f64, f64) {
        match &self.model.effects.dwell_time {
            Some(d) => {
                let e = (-ts.max(0.0) / d.tau).exp();
                (1.0 + d.g * (1.0 - e), d.g * e / d.tau)
            }
            None => (1.0, 0.0),
        }
    }

    fn pivot(&self, w: f64) -> f64 {
        match &self.model.effects.pivot_friction {
            Some(p) => p.force(w),
            None => 0.0,
        }
    }

    /// The static magnitude of branch `sign` at preload, with fade and dwell.
    fn static_value(&self, sign: f64, x: &[f64; DIM], since: f64) -> f64 {
        self.static_of(sign) * self.fade(x[S]) * self.dwell(x[T] - since).0
    }

    fn static_of(&self, sign: f64) -> f64 {
        if sign > 0.0 {
            self.static_pos
        } else {
            self.static_neg
        }
    }

    /// The spring and damper force on the block, `k1 x + k2 (x - y) + c1 (v - w)`.
    fn spring_force(&self, x: f64, v: f64, y: f64, w: f64) -> f64 {
        let r = &self.model.rig;
        r.k1 * x + r.k2 * (x - y) + r.c1 * (v - w)
    }

    /// The friction force F of the belt on the block in `mode`.
    pub fn friction(&self, mode: &Mode, x: &[f64; DIM]) -> f64 {
        self.friction_on(mode, x, self.belt(x[T]))
    }

    /// [`Self::friction`] with the belt's speed and acceleration at hand (a rippling
    /// belt's take a sine and a cosine).
    fn friction_on(&self, mode: &Mode, x: &[f64; DIM], (vb, vbd, _): (f64, f64, f64)) -> f64 {
        match mode.phase {
            Phase::Stick => self.f_req(x, vb, vbd),
            p if mode.lifted => {
                let _ = p;
                0.0
            }
            p => -p.sign() * self.contact(mode, x, vb),
        }
    }

    /// Whether the slip uses the linear branch T+, which has a kink at vmax_p.
    fn linear_branch(&self, phase: Phase) -> bool {
        phase == Phase::SlipPos && self.model.effects.stribeck.is_none()
    }

    /// The branch magnitude on the piece the mode is on (smooth across its kinks'
    /// surfaces) and its slope in u.
    fn branch_piece(&self, mode: &Mode, u: f64) -> (f64, f64) {
        let sign = mode.phase.sign();
        if self.linear_branch(mode.phase) {
            let tp = &self.model.friction.t_plus;
            return if mode.past_vmax { (tp.tmin_p, 0.0) } else { tp.line(u) };
        }
        // Beyond u = 0 (the far side of the switching surface, reached only inside a
        // step) T- continues analytically, which keeps the steps that straddle the
        // surface as accurate as any; where exp(-u/t1) would grow past e^30 (a tiny t1
        // in a trial fit), and for Stribeck, the branch continues as its tangent.
        if sign < 0.0 {
            let tm = &self.model.friction.t_minus;
            if u >= 0.0 || -u / tm.t1.min(tm.t2) < 30.0 {
                return tm.value_slope(u);
            }
        }
        let uc = u.max(0.0);
        let (t, slope) = self.model.branch_slope(sign, uc);
        (if u < 0.0 { t + slope * u } else { t }, slope)
    }

    /// `T + mu0 dN` in slip on a belt at speed `vb`, unclamped: the friction magnitude
    /// while in contact.
    fn contact(&self, mode: &Mode, x: &[f64; DIM], vb: f64) -> f64 {
        let r = &self.model.rig;
        let dn = r.dn(x[Y], x[W]);
        let t = match &self.model.effects.frictional_memory {
            Some(_) => x[TM],
            None => self.branch_piece(mode, mode.phase.sign() * (x[V] - vb)).0 * self.fade(x[S]),
        };
        t + self.model.friction.mu0 * dn
    }

    /// Rate of `contact` along the flow.
    fn contact_rate(&self, mode: &Mode, x: &[f64; DIM], dx: &[f64; DIM]) -> f64 {
        let (vb, vbd, _) = self.belt(x[T]);
        let r = &self.model.rig;
        let sign = mode.phase.sign();
        let dn_rate = r.dn(x[W], dx[W]);
        let t_rate = match &self.model.effects.frictional_memory {
            Some(_) => dx[TM],
            None => {
                let u = sign * (x[V] - vb);
                let (t, slope) = self.branch_piece(mode, u);
                let fade_rate = match &self.model.effects.fade {
                    Some(f) => -f.d * (-x[S] / f.s0).exp() / f.s0 * dx[S],
                    None => 0.0,
                };
                slope * sign * (dx[V] - vbd) * self.fade(x[S]) + t * fade_rate
            }
        };
        t_rate + self.model.friction.mu0 * dn_rate
    }

    /// F_req, the friction force that holds the block on a belt at speed `vb` and
    /// acceleration `vbd`.
    fn f_req(&self, x: &[f64; DIM], vb: f64, vbd: f64) -> f64 {
        self.model.rig.m * vbd + self.spring_force(x[X], vb, x[Y], x[W])
    }

    /// F_req, the stick interval [lo, hi] (clamped at lift-off), and their rates.
    pub fn stick_limits(&self, mode: &Mode, x: &[f64; DIM]) -> StickLimits {
        let r = &self.model.rig;
        let (vb, vbd, vbdd) = self.belt(x[T]);
        let big_m = r.big_m();
        let w_rate = (r.k2 * (x[X] - x[Y]) + r.c1 * (vb - x[W]) - r.k3 * x[Y] - r.c2 * x[W]
            + self.pivot(x[W]))
            / big_m;
        let f_req = self.f_req(x, vb, vbd);
        let f_req_rate = r.m * vbdd + r.k1 * vb + r.k2 * (vb - x[W]) + r.c1 * (vbd - w_rate);
        let mu0 = self.model.friction.mu0;
        let dn = r.dn(x[Y], x[W]);
        let dn_rate = r.dn(x[W], w_rate);
        let fade = self.fade(x[S]);
        let (dw, dw_rate) = self.dwell(x[T] - mode.since);
        let limit = |sign: f64| {
            let t0 = self.static_of(sign) * fade;
            let raw = t0 * dw + mu0 * dn;
            if raw > 0.0 {
                (raw, t0 * dw_rate + mu0 * dn_rate)
            } else {
                (0.0, 0.0)
            }
        };
        let (hi, hi_rate) = limit(-1.0);
        let (lo, lo_rate) = limit(1.0);
        StickLimits { f_req, lo: -lo, hi, f_req_rate, lo_rate: -lo_rate, hi_rate }
    }

    /// The phase at a state with `v_rel = 0`: stick if F_req lies inside the stick
    /// interval, else slip towards the limit it exceeds. On a limit (within round-off)
    /// the rates decide, so the phase chosen is not left at the same instant. After
    /// repeated switchings at one instant (`chatter`), the interval is taken as closed
    /// with a wider tolerance and stick wins: the physical outcome of an accumulation of
    /// switchings is sticking.
    pub fn classify_at_rest(&self, x: &[f64; DIM], since: f64, chatter: u32) -> Phase {
        let l = self.stick_limits(
            &Mode { phase: Phase::Stick, since, lifted: false, past_vmax: false, settled: false },
            x,
        );
        let settle = chatter >= SETTLE;
        let eps = if settle { 1e-9 } else { 1e-13 } * self.f_scale;
        if l.f_req > l.hi + eps {
            Phase::SlipNeg
        } else if l.f_req < l.lo - eps {
            Phase::SlipPos
        } else if !settle && l.f_req >= l.hi - eps && l.f_req_rate > l.hi_rate {
            Phase::SlipNeg
        } else if !settle && l.f_req <= l.lo + eps && l.f_req_rate < l.lo_rate {
            Phase::SlipPos
        } else {
            Phase::Stick
        }
    }

    /// Mechanical energy `E = m v^2/2 + M w^2/2 + k1 x^2/2 + k2 (x-y)^2/2 + k3 y^2/2`.
    pub fn energy(&self, x: &[f64; DIM]) -> f64 {
        let r = &self.model.rig;
        0.5 * (r.m * x[V] * x[V]
            + r.big_m() * x[W] * x[W]
            + r.k1 * x[X] * x[X]
            + r.k2 * (x[X] - x[Y]) * (x[X] - x[Y])
            + r.k3 * x[Y] * x[Y])
    }

    fn enter(&self, phase: Phase, x: &mut [f64; DIM], since: f64) -> Mode {
        if phase == Phase::Stick {
            x[V] = self.belt(x[T]).0;
            return Mode { phase, since: x[T], lifted: false, past_vmax: false, settled: false };
        }
        if self.model.effects.frictional_memory.is_some() {
            // T~ starts at the static value it broke away from.
            x[TM] = self.static_value(phase.sign(), x, since);
        }
        self.slip_mode(phase, x, since)
    }

    /// The slip mode `phase` at `x` with the flags the state implies (lift-off, past
    /// vmax_p), the state left as it is: a run continued on a changed rig keeps its
    /// lagged friction.
    pub fn slip_mode(&self, phase: Phase, x: &[f64; DIM], since: f64) -> Mode {
        let mut mode = Mode { phase, since, lifted: false, past_vmax: false, settled: false };
        let vb = self.belt(x[T]).0;
        let u = phase.sign() * (x[V] - vb);
        mode.past_vmax = self.linear_branch(phase) && u > self.model.friction.t_plus.vmax_p;
        mode.lifted = self.contact(&mode, x, vb) <= 0.0;
        mode
    }
}

impl HybridSystem<DIM> for BeltSystem {
    type Mode = Mode;

    fn rhs(&self, mode: &Mode, x: &[f64; DIM], dx: &mut [f64; DIM]) {
        let r = &self.model.rig;
        let belt = self.belt(x[T]);
        let (vb, vbd, _) = belt;
        let v = if mode.phase == Phase::Stick { vb } else { x[V] };
        let f = self.friction_on(mode, x, belt);
        let pivot = self.pivot(x[W]);
        dx[T] = 1.0;
        dx[X] = v;
        dx[V] =
            if mode.phase == Phase::Stick { vbd } else { (f - self.spring_force(x[X], v, x[Y], x[W])) / r.m };
        dx[Y] = x[W];
        dx[W] = (r.k2 * (x[X] - x[Y]) + r.c1 * (v - x[W]) - r.k3 * x[Y] - r.c2 * x[W] + pivot) / r.big_m();
        let u = mode.phase.sign() * (v - vb);
        dx[S] = if mode.phase == Phase::Stick { 0.0 } else { u };
        dx[TM] = match (&self.model.effects.frictional_memory, mode.phase) {
            (Some(m), Phase::SlipPos | Phase::SlipNeg) => {
                (self.branch_piece(mode, u).0 * self.fade(x[S]) - x[TM]) / m.tau
            }
            _ => 0.0,
        };
        dx[WF] = v * f;
        dx[WD] = r.c1 * (v - x[W]) * (v - x[W]) + r.c2 * x[W] * x[W] - pivot * x[W];
    }

    /// Stick: 0 the upper limit, 1 the lower. Slip: 0 `v_rel = 0`, then the
    /// breakpoints 1 lift-off / re-contact and 2 (linear T+ only) `u = vmax_p`.
    fn n_events(&self, mode: &Mode) -> usize {
        match mode.phase {
            Phase::Stick => 2,
            p if self.linear_branch(p) => 3,
            _ => 2,
        }
    }

    fn is_breakpoint(&self, mode: &Mode, k: usize) -> bool {
        mode.phase != Phase::Stick && k >= 1
    }

    fn event(&self, mode: &Mode, k: usize, x: &[f64; DIM]) -> f64 {
        match mode.phase {
            Phase::Stick => {
                let l = self.stick_limits(mode, x);
                if k == 0 {
                    l.hi - l.f_req
                } else {
                    l.f_req - l.lo
                }
            }
            p => {
                let vb = self.belt(x[T]).0;
                let u = p.sign() * (x[V] - vb);
                match k {
                    0 => u,
                    1 => flip(mode.lifted, self.contact(mode, x, vb)),
                    _ => flip(mode.past_vmax, self.model.friction.t_plus.vmax_p - u),
                }
            }
        }
    }

    fn event_rate(&self, mode: &Mode, k: usize, x: &[f64; DIM], dx: &[f64; DIM]) -> f64 {
        match mode.phase {
            Phase::Stick => {
                let l = self.stick_limits(mode, x);
                if k == 0 {
                    l.hi_rate - l.f_req_rate
                } else {
                    l.f_req_rate - l.lo_rate
                }
            }
            p => {
                let u_rate = p.sign() * (dx[V] - self.belt(x[T]).1);
                match k {
                    0 => u_rate,
                    1 => flip(mode.lifted, self.contact_rate(mode, x, dx)),
                    _ => flip(mode.past_vmax, -u_rate),
                }
            }
        }
    }

    fn event_tol(&self, mode: &Mode, k: usize) -> f64 {
        match (mode.phase, k) {
            (Phase::Stick, _) if mode.settled => 1e-9 * self.f_scale,
            (Phase::Stick, _) | (_, 1) => 1e-12 * self.f_scale,
            _ => 1e-12 * self.scales()[V],
        }
    }

    fn switch(&self, mode: &Mode, k: usize, x: &mut [f64; DIM], chatter: u32) -> Mode {
        match (mode.phase, k) {
            (Phase::Stick, _) | (_, 0) => {}
            (_, 1) => return Mode { lifted: !mode.lifted, ..*mode },
            _ => return Mode { past_vmax: !mode.past_vmax, ..*mode },
        }
        let phase = match mode.phase {
            Phase::Stick if k == 0 => Phase::SlipNeg,
            Phase::Stick => Phase::SlipPos,
            _ => {
                x[V] = self.belt(x[T]).0;
                self.classify_at_rest(x, x[T], chatter)
            }
        };
        // A slip that starts from stick broke away after `mode.since`; one that starts
        // from a reversal has been stuck for no time at all.
        let since = if mode.phase == Phase::Stick { mode.since } else { x[T] };
        x[V] = self.belt(x[T]).0;
        let mut new = self.enter(phase, x, since);
        // A stick chosen by settling (see `classify_at_rest`) may sit just outside its
        // limits by the settling tolerance; its switching functions use that tolerance.
        new.settled = phase == Phase::Stick && chatter >= SETTLE;
        new
    }

    fn initial_mode(&self, x: &mut [f64; DIM]) -> Mode {
        let v_rel = x[V] - self.belt(x[T]).0;
        let phase = if v_rel > 0.0 {
            Phase::SlipPos
        } else if v_rel < 0.0 {
            Phase::SlipNeg
        } else {
            self.classify_at_rest(x, x[T] - self.stuck_for, 0)
        };
        let mut mode = self.enter(phase, x, x[T]);
        if phase == Phase::Stick {
            mode.since = x[T] - self.stuck_for;
        }
        mode
    }

    fn scales(&self) -> [f64; DIM] {
        let r = &self.model.rig;
        let omega = ((r.k1 + r.k2) / r.m).sqrt();
        let len = self.f_scale / r.k1;
        let vel = (len * omega).max(self.v_b.abs());
        // The distance slid feeds back only through fade: without it, its error is of no
        // consequence and must not choose the steps (else the distance a run starts from
        // would change a fade-free trajectory at the integrator's tolerance).
        let slid = if self.model.effects.fade.is_some() { len } else { f64::INFINITY };
        [1.0 / omega, len, vel, len, vel, slid, self.f_scale, f64::INFINITY, f64::INFINITY]
    }

    fn describe(&self, mode: &Mode, x: &[f64; DIM]) -> String {
        format!(
            "{:?}, x = {:.6e} m, v = {:.6e} m/s, phi = {:.6e} rad, w = {:.6e} m/s, v_b = {:.6e} m/s",
            mode.phase,
            x[X],
            x[V],
            x[Y] / self.model.rig.r,
            x[W],
            self.belt(x[T]).0
        )
    }
}

/// A breakpoint function oriented to be positive on the current piece.
fn flip(on_far_side: bool, g: f64) -> f64 {
    if on_far_side {
        -g
    } else {
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::BeltSpeedRipple;

    /// The series agree with the library's sine and cosine to two units in the last
    /// place over the whole reach.
    #[test]
    fn the_short_series_are_the_sine_and_cosine() {
        for i in -1000..=1000 {
            let x = RipplePhase::REACH * i as f64 / 1000.0;
            let (s, c) = small_sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!((s - s0).abs() <= 2.0 * f64::EPSILON * s0.abs(), "sin {x}: {s} vs {s0}");
            assert!((c - c0).abs() <= 2.0 * f64::EPSILON * c0.abs(), "cos {x}: {c} vs {c0}");
        }
    }

    /// A rippling belt's speed and its derivatives from the anchored phase agree with
    /// the direct formula along a run's pattern of times: small steps forward, a step
    /// back (a refused step), a jump (a new segment), over some 265 s of a 7.3 Hz
    /// ripple; and a ripple changed after the run began is followed.
    #[test]
    fn the_anchored_ripple_is_the_direct_one() {
        let unit = crate::model::paper::Scales { omega: 1.0, k2: 1.0, length: 1.0, r: 1.0 };
        let (mut model, _) = crate::model::paper::fig10().to_si(&unit).unwrap();
        model.effects.belt_speed_ripple = Some(BeltSpeedRipple { eps: 0.05, f: 7.3, psi: 0.4 });
        let sys = BeltSystem::new(model.clone(), 0.13);
        let mut t = 0.0;
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            t += match i % 7 {
                3 => -4e-4,
                6 if i % 700 == 6 => 0.37,
                _ => 1e-3,
            };
            let (a, b) = (sys.belt(t), model.belt(0.13, t));
            let om = 2.0 * std::f64::consts::PI * 7.3;
            let scale = [0.13, 0.13 * 0.05 * om, 0.13 * 0.05 * om * om];
            for k in 0..3 {
                let d = [a.0 - b.0, a.1 - b.1, a.2 - b.2][k];
                worst = worst.max(d.abs() / scale[k]);
            }
        }
        // The direct phase itself rounds at a unit in the last place of omega t (1.8e-12
        // rad by the end, at 1.2e4 rad): the two agree to a few of those.
        let ulp = f64::EPSILON * 2.0 * std::f64::consts::PI * 7.3 * t;
        assert!(worst < 4.0 * ulp, "worst relative difference {worst:e}, ulp {ulp:e}");
        let mut sys = sys;
        sys.model.effects.belt_speed_ripple = Some(BeltSpeedRipple { eps: 0.05, f: 2.0, psi: 0.4 });
        let mut other = model;
        other.effects.belt_speed_ripple = sys.model.effects.belt_speed_ripple.clone();
        let (a, b) = (sys.belt(t + 1e-3).0, other.belt(0.13, t + 1e-3).0);
        assert!((a - b).abs() < 1e-12, "after the change: {a} vs {b}");
    }
}
