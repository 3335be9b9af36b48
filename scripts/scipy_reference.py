#!/usr/bin/env python3
"""Independent SciPy reference for frictionid's 2-DOF belt-rig simulator.

This script is the oracle for the Rust simulator's switching-time tests and the
baseline for its benchmark. It shares no code with the crate: it re-implements
the non-smooth stick-slip model of /work/shared/docs/MODEL.md section 1 from the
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
t in [0, 5000] sampled at 10 Hz).

Belt-speed sweep of fixtures/models/si_damped.toml (c2 = 10 N s/m; steady
sliding linearly stable above v_b ~ 0.56 m/s), the oracle for the Rust sweep's
limit-cycle statistics. Each point overrides the file's v_b and runs from rest;
the tail window's statistics come from the segments' dense output
(tail_stats(): x extrema at the zeros of v, located by brentq, window ends
included; period = mean spacing of the x maxima; stick time; switchings of the
whole run, kink restarts excluded; cycle_stick_fraction = stick time between
the first and the last x maximum / the time between them; breakaway_period =
mean spacing of the tail's stick-to-slip switching times):

    python3 scripts/scipy_reference.py sweep-fixture

writes fixtures/scipy/sweep_si_damped.csv (v_b in 0.1..0.9 step 0.2, 30 s, tail
[20, 30], rtol 1e-13, atol 1e-15) and prints each point's agreement with rtol
1e-10 (written to the header too), so a test knows how many digits to demand.
It also writes fixtures/scipy/sweep_si_damped_linear.csv, the analytic linear
stability of steady sliding (linear_point(): v = w = 0 on the T_- branch,
u = v_b; equilibrium by numpy.linalg.solve, 4x4 Jacobian with the analytic
slope dT_-/du, numpy.linalg.eigvals) for v_b in 0.05..1.0 step 0.05, the
growth = 0 threshold by brentq (header line "# threshold v_b = ... frequency =
..."), and the cross-check of the damped period 1/frequency against the sweep's
period at v_b 0.7 and 0.9.

    python3 scripts/scipy_reference.py sweep-bench [--points 60] [--lo 0.05]
        [--hi 1.0] [--duration 60] [--tail 10] [--rtol 1e-10] [--atol rtol*1e-2]

runs the points of numpy.linspace(lo, hi, points) one after the other and
prints one JSON line (total and per-point wall time, per-point statistics;
period null where NaN), the baseline the Rust sweep benchmark compares with.
Where sliding is stable the tail's oscillation is whatever is left of the
decay: once it is down to the integration error (above v_b ~ 0.75 at 60 s) its
period and n_max are noise. Versions are pinned in scripts/requirements.txt.
"""

import argparse
import copy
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
        self.r = float(rig["r"])
        self.M = float(rig["J"]) / self.r ** 2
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


def simulate(rig, t_end, rtol, atol, max_switchings=None, sample_rate=None, on_segment=None):
    """Event-driven integration from rest at t = 0.

    Returns a dict with the switchings [(t, from, to)], the accepted-step
    count (sum over segments of len(sol.t) - 1: accepted DOP853 steps, the step
    truncated at each terminal event included), nfev, kink and diagnostic
    counters and, if sample_rate is given, samples (t, x, v, y, w) of the
    dense output at k / sample_rate for every k with k / sample_rate <= t_end.
    on_segment, if given, is called as on_segment(t0, t_stop, mode, dense) after
    every segment (dense: its OdeSolution, valid on [t0, t_stop]; the sweeps
    read the tail statistics from it).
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
        if on_segment is not None:
            on_segment(t, t_stop, mode, sol.sol)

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


SWEEP_MODEL = "si_damped"
SWEEP_FIXTURE_VB = (0.1, 0.3, 0.5, 0.7, 0.9)
SWEEP_COLUMNS = ("v_b", "x_end", "v_end", "phi_end", "w_end", "x_max", "x_min", "amplitude",
                 "period", "n_max", "stick_fraction", "switchings", "cycle_stick_fraction",
                 "breakaway_period")
LINEAR_FIXTURE_VB = tuple(k / 20 for k in range(1, 21))  # 0.05, 0.1, ..., 1.0 (nearest doubles)
LINEAR_COLUMNS = ("v_b", "x_eq", "phi_eq", "slope", "growth", "frequency")
LINEAR_CHECK_VB = (0.7, 0.9)  # sweep points where sliding is stable: the tail is the decaying mode


def tail_stats(segs, ta, tb, sub=16, switchings=()):
    """Statistics of x over the tail window [ta, tb] from the segments' dense output.

    segs: (t0, t_stop, mode, dense) in time order, covering [ta, tb]. The
    local extrema of x are the zeros of v: maxima where v goes from > 0 to
    <= 0, minima the other way. Every accepted step is sampled at `sub`
    points (v is a degree-7 polynomial there, so a sign change missed between
    samples would be a max/min pair closer than step/sub), each sign change is
    refined with brentq on the dense output, and x is read there. The window
    ends count as candidates for x_max / x_min. Stick time is the overlap of
    the stick segments with the window (stick_fraction: over the whole
    window, partial cycles at both ends included).

    cycle_stick_fraction: the stick segments' overlap with [first, last] x
    maximum in the window (the maxima whose spacing is `period`), divided by
    last - first: whole cycles only (NaN with fewer than 2 maxima).
    breakaway_period: mean spacing of the stick-to-slip switching times
    (simulate()'s (t, STICK, slip) entries of `switchings`) with ta <= t <= tb
    (NaN with fewer than 2).
    """
    tt, xx, vv, seg = [], [], [], []
    stick = 0.0
    frac = np.arange(sub) / sub
    for i, (t0, t1, mode, dense) in enumerate(segs):
        a, b = max(t0, ta), min(t1, tb)
        if not b > a:
            continue
        if mode == STICK:
            stick += b - a
        knots = np.asarray(dense.ts)
        edges = np.concatenate(([a], knots[(knots > a) & (knots < b)], [b]))
        grid = np.append((edges[:-1, None] + np.diff(edges)[:, None] * frac).ravel(), b)
        z = dense(grid)
        tt.append(grid)
        xx.append(z[0])
        vv.append(z[1])
        seg.append(np.full(grid.size, i))
    tt, xx, vv, seg = (np.concatenate(a) for a in (tt, xx, vv, seg))
    pos = vv > 0.0
    maxima, minima = [], []
    for j in np.nonzero(pos[:-1] != pos[1:])[0]:
        if seg[j] == seg[j + 1]:
            dense = segs[seg[j]][3]
            tr = brentq(lambda t: dense(t)[1], tt[j], tt[j + 1], xtol=4 * EPS, rtol=4 * EPS)
            xr = float(dense(tr)[0])
        else:  # v = 0 right on a segment boundary (not met in practice)
            tr, xr = tt[j + 1], xx[j + 1]
        (maxima if pos[j] else minima).append((float(tr), xr))
    x_max = max([xx[0], xx[-1]] + [x for _, x in maxima])
    x_min = min([xx[0], xx[-1]] + [x for _, x in minima])
    tmax = [t for t, _ in maxima]
    period = (tmax[-1] - tmax[0]) / (len(tmax) - 1) if len(tmax) >= 2 else math.nan
    if len(tmax) >= 2:
        c0, c1 = tmax[0], tmax[-1]
        cyc_stick = sum(max(0.0, min(t1, c1) - max(t0, c0))
                        for t0, t1, mode, _ in segs if mode == STICK)
        cycle_stick_fraction = cyc_stick / (c1 - c0)
    else:
        cycle_stick_fraction = math.nan
    tbrk = [t for t, fr, to in switchings if fr == STICK and to != STICK and ta <= t <= tb]
    breakaway_period = (tbrk[-1] - tbrk[0]) / (len(tbrk) - 1) if len(tbrk) >= 2 else math.nan
    return dict(x_max=float(x_max), x_min=float(x_min), amplitude=float(x_max - x_min) / 2,
                period=float(period), n_max=len(tmax), n_min=len(minima),
                stick_fraction=stick / (tb - ta),
                cycle_stick_fraction=float(cycle_stick_fraction),
                breakaway_period=float(breakaway_period), n_breakaway=len(tbrk))


def sweep_point(base, v_b, duration, tail, rtol, atol):
    """One sweep point: the model at belt speed v_b from rest to `duration`, tail statistics."""
    if v_b == 0.0:
        raise ValueError("v_b = 0 has no initial slip mode")
    rig = copy.copy(base)
    rig.v_b = float(v_b)
    ta = duration - tail
    segs = []

    def keep(t0, t1, mode, dense):
        if t1 >= ta:
            segs.append((t0, t1, mode, dense))

    res = simulate(rig, duration, rtol, atol, on_segment=keep)
    t0, t1, _, dense = segs[-1]
    x, v, y, w = (float(c) for c in dense(min(duration, t1)))
    row = dict(v_b=rig.v_b, x_end=x, v_end=v, phi_end=y / rig.r, w_end=w)
    row.update(tail_stats(segs, ta, duration, switchings=res["switchings"]))
    row["switchings"] = len(res["switchings"])
    row["stats"] = res["stats"]
    return row


def cmp_abs(a, b):
    """|a - b| for the self-consistency notes; NaN pairs reported like digits()."""
    if math.isnan(a) or math.isnan(b):
        return "both NaN" if math.isnan(a) and math.isnan(b) else "NaN vs number"
    return f"|d| {abs(a - b):.1e}"


def digits_note(a, b):
    """digits(a, b) with its unit, for the self-consistency notes."""
    d = digits(a, b)
    return d if "NaN" in d else f"{d} digits"


def digits(a, b):
    """Agreeing significant digits of a and b (-log10 of the relative difference)."""
    if math.isnan(a) or math.isnan(b):
        return "both NaN" if math.isnan(a) and math.isnan(b) else "NaN vs number"
    d = abs(a - b) / max(abs(a), abs(b), 1e-300)
    return f"{-math.log10(d):.1f}" if d > 0 else "all"


def linear_point(rig, v_b):
    """Linear stability of steady sliding at belt speed v_b > 0 (T_- branch).

    Steady sliding: v = w = 0, so v_rel = -v_b < 0, mode -1 and
    F = +(T_-(u) + mu0 (k3 y + c2 w)) with u = v_b - v. The equilibrium
    (v' = w' = 0 at v = w = 0) is linear in (x, y):

        (k1 + k2) x - (k2 + mu0 k3) y = T_-(v_b)
        -k2 x + (k2 + k3) y           = 0

    Jacobian in (x, v, y, w), with dF/dv = T_-'(u) du/dv = -T_-'(v_b) (> 0 on
    the falling branch: negative damping), dF/dy = mu0 k3, dF/dw = mu0 c2.
    growth = max real part of its eigenvalues, frequency = |imag| / (2 pi) of
    that eigenvalue (0 if it is real).
    """
    if not v_b > 0.0:
        raise ValueError("linear_point: steady sliding on T_- needs v_b > 0")
    r = rig
    e1, e2 = math.exp(-v_b / r.t1), math.exp(-v_b / r.t2)
    T = r.Tinf_n + r.A1 * e1 + r.A2 * e2
    slope = -r.A1 / r.t1 * e1 - r.A2 / r.t2 * e2  # dT_-/du at u = v_b
    A = np.array([[r.k1 + r.k2, -(r.k2 + r.mu0 * r.k3)],
                  [-r.k2, r.k2 + r.k3]])
    x_eq, y_eq = np.linalg.solve(A, np.array([T, 0.0]))
    m, M = r.m, r.M
    dF_dv = -slope
    jac = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-(r.k1 + r.k2) / m, (-r.c1 + dF_dv) / m, (r.k2 + r.mu0 * r.k3) / m, (r.c1 + r.mu0 * r.c2) / m],
        [0.0, 0.0, 0.0, 1.0],
        [r.k2 / M, r.c1 / M, -(r.k2 + r.k3) / M, -(r.c1 + r.c2) / M],
    ])
    ev = np.linalg.eigvals(jac)
    i = int(np.argmax(ev.real))
    return dict(v_b=float(v_b), x_eq=float(x_eq), phi_eq=float(y_eq) / r.r, y_eq=float(y_eq),
                slope=float(slope), growth=float(ev[i].real),
                frequency=abs(float(ev[i].imag)) / (2.0 * math.pi),
                normal=float(T + r.mu0 * r.k3 * y_eq), jac=jac, eigvals=ev)


def jacobian_fd_check(base, v_b, h=1e-6):
    """Max |J_fd - J| / max |J| of central differences of the slip RHS (mode -1) at the equilibrium.

    Uses this script's own slip RHS, not the Rust code: it checks the
    hand-derived Jacobian (signs included) against the simulated equations.
    """
    lp = linear_point(base, v_b)
    rig = copy.copy(base)
    rig.v_b = float(v_b)
    z0 = np.array([lp["x_eq"], 0.0, lp["y_eq"], 0.0])
    rhs, _ = slip_segment(rig, SLIP_NEG, False, False, 0.0, z0)
    resid = float(np.max(np.abs(rhs(0.0, z0))))
    jfd = np.column_stack([(rhs(0.0, z0 + h * e) - rhs(0.0, z0 - h * e)) / (2 * h) for e in np.eye(4)])
    return float(np.max(np.abs(jfd - lp["jac"])) / np.max(np.abs(lp["jac"]))), resid


def write_linear_fixture(base, sweep_rows):
    """fixtures/scipy/sweep_<model>_linear.csv: analytic linear stability of steady sliding.

    sweep_rows: the nonlinear sweep's rows, for the damped-period cross-check.
    """
    lo, hi = LINEAR_FIXTURE_VB[0], LINEAR_FIXTURE_VB[-1]
    rows = [linear_point(base, vb) for vb in LINEAR_FIXTURE_VB]
    g = [row["growth"] for row in rows]
    changes = sum(1 for a, b in zip(g, g[1:]) if (a > 0) != (b > 0))
    if changes != 1 or not (g[0] > 0 > g[-1]):
        raise RuntimeError(f"growth must change sign exactly once on the grid (+ to -), got {changes}")
    vb_c = brentq(lambda vb: linear_point(base, vb)["growth"], lo, hi, xtol=1e-14)
    th = linear_point(base, vb_c)
    print(f"== linear: threshold v_b = {vb_c:.15g} m/s (growth {th['growth']:.3e} 1/s), "
          f"frequency = {th['frequency']:.15g} Hz")
    for row in rows:
        print(f"   v_b {row['v_b']:.2f}: x_eq {row['x_eq']:.10g} m, phi_eq {row['phi_eq']:.10g} rad, "
              f"slope {row['slope']:.10g} N s/m, growth {row['growth']:.10g} 1/s, "
              f"frequency {row['frequency']:.10g} Hz")
    n_min = min(row["normal"] for row in rows + [th])
    if not n_min > 0.0:
        raise RuntimeError(f"steady sliding lifts off (T_- + mu0 dN = {n_min:g} N): the linearisation does not apply")
    fd = [(vb, *jacobian_fd_check(base, vb)) for vb in (lo, vb_c, hi)]
    fd_msg = ", ".join(f"v_b {vb:.3g}: {d:.1e} (|rhs(eq)| {res:.1e})" for vb, d, res in fd)
    print(f"   Jacobian vs central differences (h 1e-6) of the slip RHS: {fd_msg}")
    checks = []
    by_vb = {row["v_b"]: row for row in sweep_rows}
    for vb in LINEAR_CHECK_VB:
        nl = by_vb[vb]["period"]
        lin = 1.0 / linear_point(base, vb)["frequency"]
        msg = (f"v_b {vb:g}: linear damped period 1/frequency = {lin:.10g} s, sweep_{SWEEP_MODEL}.csv "
               f"period = {nl:.10g} s, relative difference (period - 1/frequency)/(1/frequency) = "
               f"{(nl - lin) / lin:.2e}")
        print("   cross-check: " + msg)
        checks.append(msg)
    path = OUT / f"sweep_{SWEEP_MODEL}_linear.csv"
    with open(path, "w") as fh:
        fh.write(f"# Independent analytic reference: linear stability of steady sliding of "
                 f"fixtures/models/{SWEEP_MODEL}.toml (its v_b overridden), v_b in {lo:g}..{hi:g} step 0.05\n")
        fh.write("# generated by: python3 scripts/scipy_reference.py sweep-fixture\n")
        fh.write(f"# {versions()}\n")
        fh.write("# steady sliding: v = w = 0, v_rel = -v_b < 0, F = +(T_-(u) + mu0 (k3 y + c2 w)), u = v_b - v; "
                 "equilibrium (x_eq, y_eq) from (k1 + k2) x - (k2 + mu0 k3) y = T_-(v_b), "
                 "-k2 x + (k2 + k3) y = 0 (numpy.linalg.solve); phi_eq = y_eq / r [rad]\n")
        fh.write("# slope = dT_-/du at u = v_b [N s/m] (analytic); Jacobian in (x, v, y, w) with dF/dv = -slope, "
                 "dF/dy = mu0 k3, dF/dw = mu0 c2; eigenvalues by numpy.linalg.eigvals\n")
        fh.write("# growth = max real part of the eigenvalues [1/s]; frequency = |imag| / (2 pi) of that "
                 "eigenvalue [Hz]; threshold: growth = 0 by scipy.optimize.brentq on "
                 f"[{lo:g}, {hi:g}], xtol 1e-14; threshold v_b in m/s, frequency in Hz\n")
        fh.write(f"# threshold v_b = {vb_c:.15g} frequency = {th['frequency']:.15g}\n")
        fh.write(f"# contact: min over the rows and the threshold of T_-(v_b) + mu0 k3 y_eq = {n_min:.6g} N (> 0)\n")
        fh.write(f"# Jacobian vs central differences (h 1e-6) of scripts/scipy_reference.py's slip RHS, "
                 f"max |d| / max |J|: {fd_msg}\n")
        for msg in checks:
            fh.write(f"# cross-check: {msg}\n")
        fh.write(",".join(LINEAR_COLUMNS) + "\n")
        for row in rows:
            fh.write(",".join(fmt_csv(row[c]) for c in LINEAR_COLUMNS) + "\n")
    print(f"wrote {path.relative_to(ROOT)}")


def cmd_sweep_fixture(args):
    rtol, atol = 1e-13, 1e-15  # the switching fixtures' tolerances
    r2, a2 = 1e-10, 1e-12      # self-consistency run (atol/rtol ratio kept)
    duration, tail = 30.0, 10.0
    base = Rig(MODELS / f"{SWEEP_MODEL}.toml")
    rows, notes = [], []
    for vb in SWEEP_FIXTURE_VB:
        row = sweep_point(base, vb, duration, tail, rtol, atol)
        chk = sweep_point(base, vb, duration, tail, r2, a2)
        st = row["stats"]
        msg = (f"v_b {vb:g}: rtol {r2:g} vs {rtol:g}: amplitude {digits(row['amplitude'], chk['amplitude'])}"
               f" digits (|d| {abs(row['amplitude'] - chk['amplitude']):.1e} m),"
               f" period {digits(row['period'], chk['period'])} digits,"
               f" x_end {digits(row['x_end'], chk['x_end'])} digits;"
               f" n_max {row['n_max']}/{chk['n_max']}, switchings {row['switchings']}/{chk['switchings']},"
               f" stick_fraction |d| {abs(row['stick_fraction'] - chk['stick_fraction']):.1e},"
               f" cycle_stick_fraction {cmp_abs(row['cycle_stick_fraction'], chk['cycle_stick_fraction'])},"
               f" breakaway_period {digits_note(row['breakaway_period'], chk['breakaway_period'])}"
               f" (n_breakaway {row['n_breakaway']}/{chk['n_breakaway']})")
        print(f"== v_b {vb:g}: amplitude {row['amplitude']:.10g} m, period {row['period']:.10g} s, "
              f"n_max {row['n_max']}, stick_fraction {row['stick_fraction']:.6g}, "
              f"switchings {row['switchings']}, cycle_stick_fraction {row['cycle_stick_fraction']:.10g}, "
              f"breakaway_period {row['breakaway_period']:.10g} s (n_breakaway {row['n_breakaway']})")
        print("   stats:", fmt_stats(st))
        print("   self-consistency:", msg)
        notes.append(msg)
        ev = {k: st[k] for k in ("liftoff", "recontact", "slip_starts_lifted", "vmax_crossings",
                                 "missed_crossings_recovered", "zero_length_segments")}
        notes.append(f"v_b {vb:g}: events {fmt_stats(ev)}, shortest stick {st['min_stick']:.3g} s, "
                     f"shortest slip {st['min_slip']:.3g} s")
        rows.append(row)
    path = OUT / f"sweep_{SWEEP_MODEL}.csv"
    with open(path, "w") as fh:
        fh.write(f"# Independent SciPy reference: belt-speed sweep of fixtures/models/{SWEEP_MODEL}.toml "
                 f"(its v_b overridden), each point from rest (x = v = y = w = 0) at t = 0 to t = {duration:g} s\n")
        fh.write("# generated by: python3 scripts/scipy_reference.py sweep-fixture\n")
        fh.write(f"# {versions()}\n")
        fh.write(f"# method {METHOD} (scipy.integrate.solve_ivp), rtol {rtol:g}, atol {atol:g} "
                 "(all four states), terminal events, restart at each event and kink\n")
        fh.write(f"# *_end at t = {duration:g} s; phi = y / r [rad], w = y' [m/s]; tail window t in "
                 f"[{duration - tail:g}, {duration:g}] s for the rest\n")
        fh.write("# x_max/x_min: extremes of x over the tail (local maxima where v crosses 0 from > 0 to <= 0, "
                 "minima upward, located on the dense output; window ends included); amplitude = (x_max - x_min)/2\n")
        fh.write("# period: mean spacing of the tail's x maxima (NaN if fewer than 2), n_max their count; "
                 f"stick_fraction: stick time in the tail / {tail:g} s; switchings: stick<->slip and slip "
                 "reversals over the whole run (kink restarts not counted)\n")
        fh.write("# cycle_stick_fraction: stick time between the tail's first and last x maximum (those of period) "
                 "/ the time between them, whole cycles only (NaN if fewer than 2 maxima); breakaway_period: "
                 "mean spacing of the stick-to-slip switching times in the tail (NaN if fewer than 2)\n")
        for msg in notes:
            fh.write(f"# {msg}\n")
        fh.write(",".join(SWEEP_COLUMNS) + "\n")
        for row in rows:
            fh.write(",".join(fmt_csv(row[c]) for c in SWEEP_COLUMNS) + "\n")
    print(f"wrote {path.relative_to(ROOT)}")
    write_linear_fixture(base, rows)


def fmt_csv(v):
    if isinstance(v, int):
        return str(v)
    return "NaN" if math.isnan(v) else f"{v:.17g}"


def cmd_sweep_bench(args):
    base = Rig(MODELS / f"{SWEEP_MODEL}.toml")
    grid = np.linspace(args.lo, args.hi, args.points)
    per_point = []
    t_all = time.perf_counter()
    for vb in grid:
        t0 = time.perf_counter()
        row = sweep_point(base, float(vb), args.duration, args.tail, args.rtol, args.atol)
        wall = time.perf_counter() - t0
        per_point.append({
            "v_b": row["v_b"], "amplitude": row["amplitude"],
            # JSON has no NaN: a period with fewer than 2 maxima is null.
            "period": None if math.isnan(row["period"]) else row["period"],
            "stick_fraction": row["stick_fraction"], "switchings": row["switchings"],
            "n_max": row["n_max"], "steps": row["stats"]["steps"], "wall_s": round(wall, 4),
        })
        print(f"# v_b {vb:.6g}: wall {wall:.3f} s, steps {row['stats']['steps']}, "
              f"segments {row['stats']['segments']}, switchings {row['switchings']}, "
              f"amplitude {row['amplitude']:.6g}", file=sys.stderr, flush=True)
    wall = time.perf_counter() - t_all
    print(json.dumps({
        "case": "sweep", "model": SWEEP_MODEL, "points": args.points, "lo": args.lo, "hi": args.hi,
        "duration": args.duration, "tail": args.tail, "rtol": args.rtol, "atol": args.atol,
        "wall_s": round(wall, 4), "per_point": per_point, "versions": versions(),
    }), flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("fixtures", help="write fixtures/scipy/switching_*.csv")
    b = sub.add_parser("bench", help="time si_pos (600 s, 1 kHz) and paper (to 5000, 10 Hz)")
    b.add_argument("--rtol", type=float, default=1e-10)
    b.add_argument("--atol", type=float, default=None, help="default: rtol * 1e-2")
    sub.add_parser("sweep-fixture", help=f"write fixtures/scipy/sweep_{SWEEP_MODEL}.csv and sweep_{SWEEP_MODEL}_linear.csv")
    w = sub.add_parser("sweep-bench", help=f"time a belt-speed sweep of {SWEEP_MODEL} (one JSON line)")
    w.add_argument("--points", type=int, default=60)
    w.add_argument("--lo", type=float, default=0.05)
    w.add_argument("--hi", type=float, default=1.0)
    w.add_argument("--duration", type=float, default=60.0)
    w.add_argument("--tail", type=float, default=10.0)
    w.add_argument("--rtol", type=float, default=1e-10)
    w.add_argument("--atol", type=float, default=None, help="default: rtol * 1e-2")
    args = p.parse_args(argv)
    if getattr(args, "atol", 0.0) is None:
        args.atol = args.rtol * 1e-2
    if args.cmd == "fixtures":
        cmd_fixtures(args)
    elif args.cmd == "bench":
        cmd_bench(args)
    elif args.cmd == "sweep-fixture":
        cmd_sweep_fixture(args)
    else:
        cmd_sweep_bench(args)


if __name__ == "__main__":
    main()
