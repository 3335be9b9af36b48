#!/usr/bin/env python3
"""Independent SciPy reference for frictionid's 2-DOF belt-rig simulator.

This script is the oracle for the Rust simulator's switching-time tests and the
baseline for its benchmark. It shares no code with the crate: it re-implements
the non-smooth stick-slip model of /work/shared/docs/model.md section 1 from the
equations alone, with ``scipy.integrate.solve_ivp`` (DOP853) and terminal
events, restarting the integration in the new mode at every event.

Model (states x, v, y = r*phi, w = y'; M = J / r^2; belt speed v_b constant):

    m v' = -k1 x - k2 (x - y) - c1 (v - w) + F
    M w' =  k2 (x - y) + c1 (v - w) - k3 y - c2 w
    dN   =  k3 y + c2 w
    T_+(u) = Ts_p - min(u, vmax_p) (Ts_p - Tmin_p) / vmax_p
    T_-(u) = Tinf_n + A1 exp(-u/t1) + A2 exp(-u/t2),      u = |v - v_b|
    slip:  F = -sgn(v_rel) max(0, T_s(u) + mu0 dN)
    stick: v = v_b, F_req = k1 x + k2 (x - y) + c1 (v_b - w),
           holds while lo <= F_req <= hi,
           hi = max(0, T_-(0) + mu0 dN), lo = -max(0, T_+(0) + mu0 dN)

Mode codes: 0 stick, +1 slip with v_rel > 0, -1 slip with v_rel < 0.
Run from rest (x = v = y = w = 0) at t = 0, i.e. in slip mode sgn(-v_b).

Numerical choices (each explained where it is made):

* Kinks. Besides the mode changes, the integration is also stopped and
  restarted at the two kinks of the slip right-hand side: u = vmax_p on the T_+
  branch, and lift-off / re-contact (T_s(u) + mu0 dN = 0, where max(0, .)
  clamps the friction to zero). These restarts are NOT switchings and are not
  written to the fixtures. Inside a segment the right-hand side is the smooth
  continuation of the active piece, so no DOP853 step straddles a kink. The
  stick right-hand side has no friction in it and needs no kink handling.
* Starting on a surface. A segment that starts on an event's zero set (every
  slip phase starts at v_rel = 0) uses g / (t - t0) instead of g, see
  off_surface().
* Missed double crossings. solve_ivp only compares the signs of g at step
  ends, so a g that dips through zero and back within one step is missed. With
  c1 = c2 = 0 the angle body rings undamped through each stick phase and the
  stick margin hi - F_req is a ramp plus an oscillation: the paper preset hits
  exactly this (a -1e-3 dip near t = 369 that rtol 1e-12 stepped over). Each
  event therefore has a non-terminal companion event on dg/dt = 0 (the local
  extremum of g toward zero); if g has crossed at such an extremum, the
  crossing is located on the dense output of that step and ends the segment.

Regenerate the fixtures (from the repository root):

    python3 scripts/scipy_reference.py fixtures

writes fixtures/scipy/switching_{paper,si_pos,si_neg}.csv (first 60
switchings at rtol 1e-13, atol 1e-15) and prints the self-consistency against
rtol 1e-11 and 1e-12. Benchmark baseline:

    python3 scripts/scipy_reference.py bench [--rtol R] [--atol A]

prints one JSON line per case (si_pos 600 s sampled at 1 kHz; paper preset
t in [0, 5000] sampled at 10 Hz). Versions are pinned in scripts/requirements.txt.
"""

import argparse
import json
import math
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "fixtures" / "models"
OUT = ROOT / "fixtures" / "scipy"
NAMES = ("paper", "si_pos", "si_neg")

STICK, SLIP_POS, SLIP_NEG = 0, 1, -1
METHOD = "DOP853"
EPS = np.finfo(float).eps


class Rig:
    """Parameters of one model file, flattened to plain floats for speed."""

    def __init__(self, path):
        with open(path, "rb") as fh:
            d = tomllib.load(fh)
        rig, fr, sim = d["rig"], d["friction"], d["simulation"]
        tp, tm = fr["t_plus"], fr["t_minus"]
        self.name = Path(path).stem
        self.m = float(rig["m"])
        self.M = float(rig["J"]) / float(rig["r"]) ** 2
        self.k1, self.k2, self.k3 = float(rig["k1"]), float(rig["k2"]), float(rig["k3"])
        self.c1, self.c2 = float(rig["c1"]), float(rig["c2"])
        self.mu0 = float(fr["mu0"])
        self.Ts_p, self.Tmin_p, self.vmax_p = float(tp["Ts_p"]), float(tp["Tmin_p"]), float(tp["vmax_p"])
        self.slope_p = (self.Ts_p - self.Tmin_p) / self.vmax_p
        self.Tinf_n, self.A1, self.A2 = float(tm["Tinf_n"]), float(tm["A1"]), float(tm["A2"])
        self.t1, self.t2 = float(tm["t1"]), float(tm["t2"])
        self.v_b = float(sim["v_b"])
        self.duration = float(sim["duration"])
        self.rate = float(sim["rate"])
        if self.v_b == 0.0:
            raise ValueError(f"{path}: v_b = 0 has no initial slip mode")

    # True (non-smooth) branch forms, used to classify and to pick sub-states.
    def t_plus(self, u):
        return self.Ts_p - min(u, self.vmax_p) * self.slope_p

    def t_minus(self, u):
        return self.Tinf_n + self.A1 * math.exp(-u / self.t1) + self.A2 * math.exp(-u / self.t2)

    def dN(self, z):
        return self.k3 * z[2] + self.c2 * z[3]

    def f_req(self, z):
        # Force the belt must exert to hold v = v_b (v_b' = 0 here).
        x, _, y, w = z
        return self.k1 * x + self.k2 * (x - y) + self.c1 * (self.v_b - w)

    def limits(self, z):
        dn = self.mu0 * self.dN(z)
        hi = max(0.0, self.t_minus(0.0) + dn)
        lo = -max(0.0, self.t_plus(0.0) + dn)
        return lo, hi


def branch_fns(rig, s, fast):
    """Smooth continuation (T, dT/du) of the branch magnitude in slip mode s.

    The argument is the signed u = s * v_rel, not |v_rel|: near the v_rel = 0
    event DOP853 evaluates stages a little past the crossing, and |.| (or the
    min() of T_+) would put a kink inside that step and spoil the dense output
    used to locate the event. Continuing the active piece smoothly keeps the
    step's error estimate honest; the event then ends the segment.
    """
    if s > 0:
        if fast:
            Tmin = rig.Tmin_p
            return (lambda u: Tmin), (lambda u: 0.0)
        Ts, sl = rig.Ts_p, rig.slope_p
        return (lambda u: Ts - u * sl), (lambda u: -sl)
    Ti, A1, A2, t1, t2 = rig.Tinf_n, rig.A1, rig.A2, rig.t1, rig.t2
    exp = math.exp
    return ((lambda u: Ti + A1 * exp(-u / t1) + A2 * exp(-u / t2)),
            (lambda u: -A1 / t1 * exp(-u / t1) - A2 / t2 * exp(-u / t2)))


def true_branch_fns(rig, s):
    """(T, dT/du) of the true branch, used while lifted (F = 0, T only decides re-contact)."""
    if s > 0:
        vmax, sl = rig.vmax_p, rig.slope_p
        return rig.t_plus, (lambda u: -sl if u < vmax else 0.0)
    return branch_fns(rig, -1, False)


def off_surface(g, t0, z0, side):
    """Event g for a segment that starts on g's own zero set.

    solve_ivp brackets a root with brentq on [t_old, t]; with g(t0) = 0 brentq
    returns t0 itself, so a trajectory that leaves the surface and comes back
    within the first step (the SI rigs do it: a 3 ms slip +1 right after a
    reversal) would be reported as a zero-length segment at t0, forever.
    Dividing by (t - t0) removes the known root at t0 without moving any other
    root (the sign is unchanged for t > t0); at t0 itself the limit g'(t0) has
    the sign of the side the segment moves into, which is all
    find_active_events and brentq need. g(t0) is subtracted so the ~1e-16
    residue of a located kink cannot dominate near t0.
    """
    g0 = g(t0, z0)

    def h(t, z):
        if t == t0:
            return float(side)
        return (g(t, z) - g0) / (t - t0)

    return h


class Event:
    """A terminal event g with direction d, plus its extremum companion.

    The companion watches dg/dt for the local extremum of g that points toward
    zero (a minimum while looking for a downward crossing, a maximum while
    looking for an upward one): direction -d. It is non-terminal, so it costs
    nothing unless g has actually dipped through zero inside one step.
    """

    def __init__(self, kind, g, dg, d, t0, z0, start_on=None, dstart_on=None):
        self.kind, self.g_raw, self.d = kind, g, d
        self.g = off_surface(g, t0, z0, start_on) if start_on is not None else g
        self.g.terminal, self.g.direction = True, d
        self.dg = off_surface(dg, t0, z0, dstart_on) if dstart_on is not None else dg
        self.dg.terminal, self.dg.direction = False, -d


def stick_segment(rig, t0, z0):
    """RHS and events of the stick mode: v pinned to v_b, friction absent."""
    vb, M, k1, k2, k3, c1, c2, mu0 = rig.v_b, rig.M, rig.k1, rig.k2, rig.k3, rig.c1, rig.c2, rig.mu0
    T_m0, T_p0 = rig.t_minus(0.0), rig.t_plus(0.0)

    def wdot(z):
        x, _, y, w = z
        return (k2 * (x - y) + c1 * (vb - w) - k3 * y - c2 * w) / M

    def rhs(t, z):
        return np.array([vb, 0.0, z[3], wdot(z)])

    def f_req(z):
        x, _, y, w = z
        return k1 * x + k2 * (x - y) + c1 * (vb - w)

    def f_req_dot(z):
        return (k1 + k2) * vb - k2 * z[3] - c1 * wdot(z)

    # Downward crossings only: a stick phase entered with F_req on a limit
    # (grazing) must not end on the starting zero unless F_req actually leaves.
    def g_hi(t, z):
        return max(0.0, T_m0 + mu0 * (k3 * z[2] + c2 * z[3])) - f_req(z)

    def dg_hi(t, z):
        on = T_m0 + mu0 * (k3 * z[2] + c2 * z[3]) > 0.0
        return (mu0 * (k3 * z[3] + c2 * wdot(z)) if on else 0.0) - f_req_dot(z)

    def g_lo(t, z):
        return f_req(z) + max(0.0, T_p0 + mu0 * (k3 * z[2] + c2 * z[3]))

    def dg_lo(t, z):
        on = T_p0 + mu0 * (k3 * z[2] + c2 * z[3]) > 0.0
        return f_req_dot(z) + (mu0 * (k3 * z[3] + c2 * wdot(z)) if on else 0.0)

    return rhs, [Event("hi", g_hi, dg_hi, -1, t0, z0), Event("lo", g_lo, dg_lo, -1, t0, z0)]


def slip_segment(rig, s, lifted, fast, t0, z0, on_surface=(), from_stick=False):
    """RHS and events of slip mode s with contact sub-state (lifted, fast).

    on_surface names the events whose zero set the segment starts on
    ("vrel0" after a mode change, "lift"/"vmax" after that kink). from_stick:
    the acceleration also starts at zero (F_req sat on a limit), so the
    v_rel-extremum companion starts on its surface too.
    """
    m, M, vb = rig.m, rig.M, rig.v_b
    k1, k2, k3, c1, c2, mu0 = rig.k1, rig.k2, rig.k3, rig.c1, rig.c2, rig.mu0
    T, dT = true_branch_fns(rig, s) if lifted else branch_fns(rig, s, fast)

    if lifted:
        def rhs(t, z):
            x, v, y, w = z
            sp = k2 * (x - y) + c1 * (v - w)
            return np.array([v, (-k1 * x - sp) / m, w, (sp - k3 * y - c2 * w) / M])
    else:
        def rhs(t, z):
            x, v, y, w = z
            sp = k2 * (x - y) + c1 * (v - w)
            dn = k3 * y + c2 * w
            F = -s * (T(s * (v - vb)) + mu0 * dn)
            return np.array([v, (-k1 * x - sp + F) / m, w, (sp - dn) / M])

    def acc(t, z):
        return rhs(t, z)[1]

    # v_rel = 0 reached from the mode's own side: direction -s, so the
    # starting zero of a slip phase is not an event.
    def g_vrel(t, z):
        return z[1] - vb

    events = [Event("vrel0", g_vrel, acc, -s, t0, z0,
                    start_on=s if "vrel0" in on_surface else None,
                    dstart_on=s if from_stick else None)]

    # Lift-off (contact: look downward) / re-contact (lifted: look upward).
    def g_lift(t, z):
        return T(s * (z[1] - vb)) + mu0 * (k3 * z[2] + c2 * z[3])

    def dg_lift(t, z):
        f = rhs(t, z)
        return dT(s * (z[1] - vb)) * s * f[1] + mu0 * (k3 * z[3] + c2 * f[3])

    d = +1 if lifted else -1
    events.append(Event("lift", g_lift, dg_lift, d, t0, z0,
                        start_on=-d if "lift" in on_surface else None))

    # Kink of T_+ at u = vmax_p; only matters while the friction acts.
    if s > 0 and not lifted:
        vmax = rig.vmax_p

        def g_vmax(t, z):
            return (z[1] - vb) - vmax

        d = -1 if fast else +1
        events.append(Event("vmax", g_vmax, acc, d, t0, z0,
                            start_on=-d if "vmax" in on_surface else None))
    return rhs, events


def sub_state(rig, s, z, forced=None):
    """Contact sub-state (lifted, fast) of slip mode s at state z.

    After a kink event the state sits on the kink and its sign is ambiguous,
    so the caller forces the post-crossing side instead.
    """
    u = s * (z[1] - rig.v_b)
    fast = s > 0 and u > rig.vmax_p
    T = rig.t_plus(u) if s > 0 else rig.t_minus(u)
    lifted = T + rig.mu0 * rig.dN(z) < 0.0
    if forced:
        lifted = forced.get("lifted", lifted)
        fast = forced.get("fast", fast)
    return lifted, fast


def segment_stop(sol, events, t0, stats):
    """(t_stop, event or None) of one solve_ivp segment.

    The terminal event solve_ivp found, unless a companion extremum shows that
    some g crossed zero and came back inside a step before it; that missed
    crossing is then located on the dense output of the step holding the
    extremum (where g still had its old sign at the step start).
    """
    n = len(events)
    if sol.status == 1:
        i = next(i for i in range(n) if sol.t_events[i].size)
        t_stop, ev = float(sol.t_events[i][0]), events[i]
    else:
        t_stop, ev = float(sol.t[-1]), None
    ts = sol.sol.ts
    for j, e in enumerate(events):
        for tx in sol.t_events[n + j]:
            if not (t0 < tx < t_stop):
                continue
            if e.d * e.g_raw(tx, sol.sol(tx)) <= 0.0:
                continue  # the extremum did not reach the other side
            k = max(0, min(len(ts) - 2, int(np.searchsorted(ts, tx, side="right")) - 1))
            a = float(ts[k])
            ga = e.g(a, sol.sol(a))
            if e.d * ga > 0.0:
                stats["unbracketed_dips"] += 1
                continue
            tr = brentq(lambda t: e.g(t, sol.sol(t)), a, tx, xtol=4 * EPS, rtol=4 * EPS)
            if tr < t_stop:
                t_stop, ev = tr, e
                stats["missed_crossings_recovered"] += 1
            break
    return t_stop, ev


def simulate(rig, t_end, rtol, atol, max_switchings=None, sample_rate=None):
    """Event-driven integration from rest at t = 0.

    Returns a dict with the switchings [(t, from, to)], the accepted-step
    count (sum over segments of len(sol.t) - 1: accepted DOP853 steps, the step
    truncated at each terminal event included), nfev, kink and diagnostic
    counters and, if sample_rate is given, samples (t, x, v, y, w) of the
    dense output at k / sample_rate for every k with k / sample_rate <= t_end.
    """
    t = 0.0
    z = np.zeros(4)
    mode = SLIP_POS if -rig.v_b > 0 else SLIP_NEG
    lifted, fast = sub_state(rig, mode, z)
    switchings = []
    stats = dict(segments=0, steps=0, nfev=0, reversals=0, liftoff=0, recontact=0,
                 slip_starts_lifted=int(lifted), vmax_crossings=0,
                 missed_crossings_recovered=0, unbracketed_dips=0, zero_length_segments=0,
                 min_stick_margin=math.inf, min_stick=math.inf, min_slip=math.inf)
    mode_since = 0.0

    dense = sample_rate is not None
    if dense:
        n = int(math.floor(t_end * sample_rate + 1e-9)) + 1
        grid = np.arange(n) / sample_rate
        samples = np.empty((n, 5))
        samples[:, 0] = grid
        next_k = 0

    same_t = 0
    on_surface, from_stick = (), False  # the run starts off every surface (v_rel = -v_b)
    while t < t_end and (max_switchings is None or len(switchings) < max_switchings):
        if mode == STICK:
            rhs, events = stick_segment(rig, t, z)
        else:
            rhs, events = slip_segment(rig, mode, lifted, fast, t, z, on_surface, from_stick)
        # Dense output always: the bench samples it, and segment_stop needs it
        # to locate a crossing missed inside a step.
        sol = solve_ivp(rhs, (t, t_end), z, method=METHOD, rtol=rtol, atol=atol,
                        events=[e.g for e in events] + [e.dg for e in events],
                        dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"{rig.name}: solve_ivp failed at t={t}: {sol.message}")
        stats["segments"] += 1
        stats["steps"] += len(sol.t) - 1
        stats["nfev"] += sol.nfev
        t_stop, ev = segment_stop(sol, events, t, stats)

        if dense:
            # Samples in (previous stop, this stop]; a grid point at an event
            # belongs to the segment that ends there.
            k_hi = int(np.searchsorted(grid, t_stop, side="right"))
            if k_hi > next_k:
                samples[next_k:k_hi, 1:] = sol.sol(grid[next_k:k_hi]).T
                next_k = k_hi

        if ev is None:
            break
        ze = np.array(sol.sol(t_stop), dtype=float)
        if t_stop == t:
            stats["zero_length_segments"] += 1
            same_t += 1
            if same_t > 20:
                raise RuntimeError(f"{rig.name}: event loop stuck at t={t}")
        else:
            same_t = 0

        new_mode, forced = mode, None
        if ev.kind == "vrel0":
            ze[1] = rig.v_b  # on the switching surface exactly
            f, (lo, hi) = rig.f_req(ze), rig.limits(ze)
            if lo <= f <= hi:
                new_mode = STICK
                stats["min_stick_margin"] = min(stats["min_stick_margin"], hi - f, f - lo)
            elif f > hi:
                new_mode = SLIP_NEG
            else:
                new_mode = SLIP_POS
            if new_mode == -mode:
                stats["reversals"] += 1
        elif ev.kind == "hi":
            new_mode = SLIP_NEG
        elif ev.kind == "lo":
            new_mode = SLIP_POS
        elif ev.kind == "lift":
            stats["recontact" if lifted else "liftoff"] += 1
            forced = {"lifted": not lifted}
            if lifted:  # re-contact: 'fast' was not tracked while lifted
                forced["fast"] = mode > 0 and mode * (ze[1] - rig.v_b) > rig.vmax_p
        elif ev.kind == "vmax":
            stats["vmax_crossings"] += 1
            forced = {"fast": not fast}

        on_surface = (ev.kind,) if ev.kind in ("lift", "vmax") else ()
        from_stick = False
        changed = new_mode != mode
        if changed:
            on_surface, from_stick = ("vrel0",), mode == STICK
            switchings.append((t_stop, mode, new_mode))
            key = "min_stick" if mode == STICK else "min_slip"
            stats[key] = min(stats[key], t_stop - mode_since)
            mode_since = t_stop
            forced = None
        mode = new_mode
        if mode != STICK:
            lifted, fast = sub_state(rig, mode, ze, forced)
            if changed:
                stats["slip_starts_lifted"] += int(lifted)
        t, z = t_stop, ze

    out = dict(switchings=switchings, stats=stats, t_final=t)
    if dense:
        out["samples"] = samples[:next_k]
    return out


def agreement(a, b, tol):
    """Number of leading switchings whose modes match and times agree to tol."""
    n = 0
    for (ta, fa, oa), (tb, fb, ob) in zip(a, b):
        if fa != fb or oa != ob or abs(ta - tb) > tol:
            break
        n += 1
    return n


def max_dt(a, b, n):
    k = min(n, len(a), len(b))
    modes_ok = all(a[i][1:] == b[i][1:] for i in range(k))
    return max(abs(a[i][0] - b[i][0]) for i in range(k)), k, modes_ok


def versions():
    return f"scipy {scipy.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}"


def fmt_stats(st):
    return ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in st.items())


def cmd_fixtures(args):
    rtol, atol = 1e-13, 1e-15
    # Other runs scale atol with rtol (same atol/rtol ratio). 1e-11 is the
    # requested coarse check; 1e-12 and 3e-14 (near the 100*eps floor below
    # which scipy raises rtol itself) bracket the fixture's own accuracy.
    checks = [(1e-11, 1e-13), (1e-12, 1e-14), (3e-14, 3e-16)]
    n_fix, n_cmp = 60, 50
    OUT.mkdir(parents=True, exist_ok=True)
    for name in NAMES:
        rig = Rig(MODELS / f"{name}.toml")
        # Cap at 100x the model's duration: only the first 60 switchings matter.
        t_cap = 100.0 * rig.duration
        ref = simulate(rig, t_cap, rtol, atol, max_switchings=n_fix)
        sw = ref["switchings"]
        print(f"== {name}: {len(sw)} switchings up to t = {sw[-1][0]:.6g}")
        print("   stats:", fmt_stats(ref["stats"]))
        consistency = []
        trusted = len(sw)
        for r2, a2 in checks:
            other = simulate(rig, t_cap, r2, a2, max_switchings=n_fix)["switchings"]
            d, k, modes_ok = max_dt(sw, other, n_cmp)
            n8 = agreement(sw, other, 1e-8)
            msg = (f"rtol {r2:g} atol {a2:g} vs rtol {rtol:g}: max |dt| over first {k} = {d:.3e}"
                   f"{'' if modes_ok else ' (mode sequences differ)'}; agree to 1e-8 for the first {n8}")
            if d > 1e-7:
                msg += " -- WARNING: exceeds 1e-7"
            print("   " + msg)
            consistency.append(msg)
            if r2 <= 1e-12:
                trusted = min(trusted, n8)
        if trusted < len(sw):
            note = (f"only the first {trusted} switching times are reproducible to 1e-8: later ones "
                    "depend on 1e-13-level integration error (near-grazing stick exits)")
            print("   NOTE: " + note)
            consistency.append(note)
        path = OUT / f"switching_{name}.csv"
        with open(path, "w") as fh:
            fh.write(f"# Independent SciPy reference: first {len(sw)} mode switchings of "
                     f"fixtures/models/{name}.toml from rest at t = 0\n")
            fh.write("# generated by: python3 scripts/scipy_reference.py fixtures\n")
            fh.write(f"# {versions()}\n")
            fh.write(f"# method {METHOD} (scipy.integrate.solve_ivp), rtol {rtol:g}, atol {atol:g} "
                     "(all four states), terminal events, restart at each event\n")
            fh.write("# also restarted (not listed) at the kinks u = vmax_p of T_+ and at lift-off/re-contact;\n")
            fh.write("# crossings missed inside a step are recovered from dg/dt = 0 companion events\n")
            fh.write("# modes: 0 stick, 1 slip v_rel > 0, -1 slip v_rel < 0; t in the model's time unit\n")
            fh.write(f"# events: {fmt_stats({k: ref['stats'][k] for k in ('reversals', 'liftoff', 'recontact', 'slip_starts_lifted', 'vmax_crossings', 'missed_crossings_recovered')})}\n")
            for msg in consistency:
                fh.write(f"# self-consistency: {msg}\n")
            fh.write("k,t,from,to\n")
            for i, (ts, fm, to) in enumerate(sw, 1):
                fh.write(f"{i},{ts:.17g},{fm},{to}\n")
        print(f"   wrote {path.relative_to(ROOT)}")


def cmd_bench(args):
    # si_pos at its own rate (1 kHz) for 600 s; paper at its rate (10 Hz) to 5000.
    for name, t_end in (("si_pos", 600.0), ("paper", 5000.0)):
        rig = Rig(MODELS / f"{name}.toml")
        t0 = time.perf_counter()
        res = simulate(rig, t_end, args.rtol, args.atol, sample_rate=rig.rate)
        wall = time.perf_counter() - t0
        st = res["stats"]
        print(json.dumps({
            "case": name, "t_end": t_end, "rate_hz": rig.rate,
            "samples": int(res["samples"].shape[0]),
            "wall_s": round(wall, 4),
            "steps": st["steps"],
            "steps_def": "accepted DOP853 steps = sum over segments of len(sol.t) - 1",
            "nfev": st["nfev"], "segments": st["segments"],
            "switchings": len(res["switchings"]),
            "rtol": args.rtol, "atol": args.atol,
            "first_switch_times": [s[0] for s in res["switchings"][:50]],
            "scipy": scipy.__version__,
        }), flush=True)
        print(f"# {name}: {fmt_stats(st)}", file=sys.stderr)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("fixtures", help="write fixtures/scipy/switching_*.csv")
    b = sub.add_parser("bench", help="time si_pos (600 s, 1 kHz) and paper (to 5000, 10 Hz)")
    b.add_argument("--rtol", type=float, default=1e-10)
    b.add_argument("--atol", type=float, default=None, help="default: rtol * 1e-2")
    args = p.parse_args(argv)
    if args.cmd == "fixtures":
        cmd_fixtures(args)
    else:
        if args.atol is None:
            args.atol = args.rtol * 1e-2
        cmd_bench(args)


if __name__ == "__main__":
    main()
