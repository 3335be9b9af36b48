#!/usr/bin/env python3
"""SciPy reference fixtures for frictionid's signal-processing stage (src/signal/).

Writes small CSV files to fixtures/scipy/signal/, each with a `# ` comment header
(what it holds, numpy and scipy versions) and a header row:

* ellip_sos.csv        scipy.signal.ellip(N, rp, rs, Wn, output='sos') for N in 1..12,
                       Wn in {0.01, 0.05, 0.2, 0.5, 0.9} and three (rp, rs) pairs, one
                       row per section, in SciPy's section order.
* lowpass_sos.csv      scipy.signal.butter(N, Wn, output='sos') (kind 0, rp 0) and
                       scipy.signal.cheby1(N, rp, Wn, output='sos') (kind 1) for N in
                       1..12 and the ELLIP_WN cutoffs, one row per section.
* decimate.csv         scipy.signal.decimate(x, q) (the default: Chebyshev I of order 8,
                       zero phase) for q in DECIMATE_Q, column q{q}, padded with NaN.
* gradient.csv         numpy.gradient(x, DT) (central differences, one-sided at the ends),
                       and of that again: the EMPS benchmark's `diffcent` twice.
* signal_input.csv     the deterministic noisy test signal x (2000 samples, dt = 1 ms,
                       rounded to 1e-6 so that the CSV holds it exactly).
* sosfiltfilt_sos.csv  two elliptic designs (even and odd order) and their sosfilt_zi.
* sosfiltfilt.csv      sosfiltfilt(sos, x) with SciPy's defaults, one column per design.
* sosfiltfilt_padlen.csv  on the first 300 samples, design 0: sosfilt(sos, x) from rest
                       and sosfiltfilt with padlen 0 and 100.
* savgol_coeffs.csv    savgol_coeffs(window, polyorder, deriv, delta), SciPy's values and
                       the exact ones (rational arithmetic, Fraction), convolution order.
* savgol_filter.csv    savgol_filter(x[:300], window, polyorder, deriv, delta), default
                       mode 'interp'; column w{window}_p{polyorder}_d{deriv}_s{delta}.
* realdiff.csv         on the first 1000 samples, the "real differentiation" of
                       src/signal/realdiff.rs computed with
                       lfilter: odd extension, lfilter of s/(Ts+1) (Tustin) forwards from
                       lfilter_zi * first sample, lfilter of 1/(Ts+1) backwards likewise;
                       column dt{dt}_T{T}_pad{padlen}.

It also prints how far SciPy's Savitzky-Golay coefficients and outputs are from the exact
rational least-squares values, to show the fixtures' own accuracy.

Regenerate (from the repository root):

    python3 scripts/scipy_signal_fixtures.py

Versions are pinned in scripts/requirements.txt.
"""

import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import scipy
from scipy import signal
from scipy.signal._arraytools import odd_ext

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "fixtures" / "scipy" / "signal"

N_SIGNAL = 2000
DT = 1e-3
N_SHORT = 300
N_REALDIFF = 1000
ELLIP_ORDERS = range(1, 13)
ELLIP_WN = (0.01, 0.05, 0.2, 0.5, 0.9)
ELLIP_RIPPLE = ((0.1, 40.0), (1.0, 80.0), (3.0, 20.0))
CHEBY1_RIPPLE = (0.05, 0.5, 3.0)
DECIMATE_Q = (2, 5, 10)
FILTFILT_DESIGNS = ((4, 0.1, 60.0, 0.05), (7, 0.5, 80.0, 0.2))
SAVGOL_COEFFS = (
    (1, 0, 0, 1.0),
    (3, 1, 1, 1.0),
    (5, 2, 0, 1.0),
    (7, 3, 1, 1.0),
    (9, 8, 4, 1.0),
    (11, 4, 2, 0.5),
    (21, 5, 0, 1.0),
    (25, 0, 0, 1.0),
    (31, 6, 3, 0.1),
    (51, 8, 2, 1e-3),
    (101, 10, 1, 1.0),
)
SAVGOL_FILTERS = (
    (5, 2, 0),
    (11, 3, 0),
    (31, 4, 0),
    (21, 3, 1),
    (51, 6, 1),
    (15, 4, 2),
    (31, 5, 2),
)
REALDIFF = ((DT, 0.01, -1), (DT, 0.002, 40))


def num(v):
    """Integers as integers, floats as the shortest text that reads back as the same double."""
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return repr(float(v))


def write(name, what, header, rows):
    lines = [
        f"# {what}",
        f"# numpy {np.__version__}, scipy {scipy.__version__}; "
        "regenerate: python3 scripts/scipy_signal_fixtures.py",
        ",".join(header),
    ]
    lines += [",".join(num(v) for v in row) for row in rows]
    path = OUT / name
    path.write_text("\n".join(lines) + "\n")
    print(f"{path.relative_to(ROOT)}: {len(rows)} rows, {path.stat().st_size} bytes")


def test_signal():
    """Two tones and Gaussian noise from a fixed seed, rounded to 1e-6."""
    t = np.arange(N_SIGNAL) * DT
    rng = np.random.default_rng(20240611)
    x = np.sin(2 * np.pi * 3.0 * t) + 0.4 * np.sin(2 * np.pi * 17.0 * t + 0.3)
    x += 0.05 * rng.standard_normal(N_SIGNAL)
    return np.round(x, 6)


def exact_savgol_weights(window, polyorder, deriv, delta, pos):
    """Minimum-norm solution of A c = e_deriv deriv! / delta^deriv, A[k, j] = (j - pos)^k,
    in exact rational arithmetic ("dot" order: weight of sample j)."""
    if deriv > polyorder:
        return [Fraction(0)] * window
    t = [Fraction(j) - Fraction(pos) for j in range(window)]
    a = [[tj**k for tj in t] for k in range(polyorder + 1)]
    n = polyorder + 1
    gram = [[sum(a[i][j] * a[k][j] for j in range(window)) for k in range(n)] for i in range(n)]
    rhs = [Fraction(0)] * n
    rhs[deriv] = Fraction(math.factorial(deriv)) / Fraction(delta) ** deriv
    # Gauss-Jordan elimination on the (exact, nonsingular) Gram matrix.
    for col in range(n):
        piv = next(r for r in range(col, n) if gram[r][col] != 0)
        gram[col], gram[piv] = gram[piv], gram[col]
        rhs[col], rhs[piv] = rhs[piv], rhs[col]
        for r in range(n):
            if r != col and gram[r][col] != 0:
                f = gram[r][col] / gram[col][col]
                gram[r] = [x - f * y for x, y in zip(gram[r], gram[col])]
                rhs[r] -= f * rhs[col]
    v = [rhs[i] / gram[i][i] for i in range(n)]
    return [sum(v[k] * a[k][j] for k in range(n)) for j in range(window)]


def exact_savgol_filter(x, window, polyorder, deriv, delta):
    """savgol_filter(mode='interp') in exact arithmetic on the doubles of x."""
    xf = [Fraction(v) for v in x]
    half = window // 2
    n = len(x)

    def apply(w, start):
        return float(sum(wi * xi for wi, xi in zip(w, xf[start:start + window])))

    centre = exact_savgol_weights(window, polyorder, deriv, delta, half)
    y = [apply(exact_savgol_weights(window, polyorder, deriv, delta, i), 0) for i in range(half)]
    y += [apply(centre, s) for s in range(n - 2 * half)]
    y += [apply(exact_savgol_weights(window, polyorder, deriv, delta, i), n - window)
          for i in range(window - half, window)]
    return np.array(y)


def rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b))


def realdiff(x, dt, t_lag, padlen):
    """Forward lfilter of s/(Ts+1), backward lfilter of 1/(Ts+1), both Tustin, with
    filtfilt's odd extension and steady-state starts (see src/signal/realdiff.rs)."""
    c = 2.0 * t_lag / dt
    a = [1.0, (1.0 - c) / (1.0 + c)]
    b_diff = [2.0 / dt / (1.0 + c), -(2.0 / dt / (1.0 + c))]
    b_lag = [1.0 / (1.0 + c), 1.0 / (1.0 + c)]
    if padlen < 0:
        padlen = min(max(math.ceil(5.0 * t_lag / dt), 6), len(x) - 1)
    ext = odd_ext(x, padlen) if padlen > 0 else x
    y, _ = signal.lfilter(b_diff, a, ext, zi=signal.lfilter_zi(b_diff, a) * ext[0])
    y = y[::-1]
    y, _ = signal.lfilter(b_lag, a, y, zi=signal.lfilter_zi(b_lag, a) * y[0])
    y = y[::-1]
    return y[padlen:len(y) - padlen] if padlen > 0 else y


def main():
    OUT.mkdir(parents=True, exist_ok=True)

    rows = []
    for rp, rs in ELLIP_RIPPLE:
        for order in ELLIP_ORDERS:
            for wn in ELLIP_WN:
                sos = signal.ellip(order, rp, rs, wn, btype="low", analog=False, output="sos")
                rows += [[order, rp, rs, wn, i, *s] for i, s in enumerate(sos)]
    write("ellip_sos.csv", "scipy.signal.ellip(order, rp, rs, wn, output='sos'), one row per section",
          ["order", "rp", "rs", "wn", "section", "b0", "b1", "b2", "a0", "a1", "a2"], rows)

    rows = []
    for order in ELLIP_ORDERS:
        for wn in ELLIP_WN:
            sos = signal.butter(order, wn, output="sos")
            rows += [[0, order, 0.0, wn, i, *s] for i, s in enumerate(sos)]
            for rp in CHEBY1_RIPPLE:
                sos = signal.cheby1(order, rp, wn, output="sos")
                rows += [[1, order, rp, wn, i, *s] for i, s in enumerate(sos)]
    write("lowpass_sos.csv", "kind 0: scipy.signal.butter(order, wn, output='sos'); kind 1: "
          "scipy.signal.cheby1(order, rp, wn, output='sos'); one row per section",
          ["kind", "order", "rp", "wn", "section", "b0", "b1", "b2", "a0", "a1", "a2"], rows)

    x = test_signal()
    cols = []
    for q in DECIMATE_Q:
        y = signal.decimate(x, q)
        cols.append(np.concatenate([y, np.full(len(x) - len(y), np.nan)]))
    write("decimate.csv", "scipy.signal.decimate(x, q) of signal_input.csv, column q{q}, NaN past "
          "its end", [f"q{q}" for q in DECIMATE_Q], np.column_stack(cols))
    d1 = np.gradient(x, DT)
    write("gradient.csv", f"numpy.gradient(x, {DT}) and numpy.gradient of that again",
          ["d1", "d2"], np.column_stack([d1, np.gradient(d1, DT)]))
    write("signal_input.csv",
          f"test signal: sin(2 pi 3 t) + 0.4 sin(2 pi 17 t + 0.3) + 0.05 N(0,1), t = k * {DT}, "
          "rounded to 1e-6", ["x"], [[v] for v in x])

    designs = [signal.ellip(n, rp, rs, wn, output="sos") for n, rp, rs, wn in FILTFILT_DESIGNS]
    rows = []
    for d, sos in enumerate(designs):
        zi = signal.sosfilt_zi(sos)
        rows += [[d, *s, *z] for s, z in zip(sos, zi)]
    write("sosfiltfilt_sos.csv",
          "designs " + "; ".join(f"{d}: ellip{p}" for d, p in enumerate(FILTFILT_DESIGNS))
          + " (N, rp, rs, Wn) and scipy.signal.sosfilt_zi",
          ["design", "b0", "b1", "b2", "a0", "a1", "a2", "zi0", "zi1"], rows)

    cols = [signal.sosfiltfilt(sos, x) for sos in designs]
    write("sosfiltfilt.csv", "scipy.signal.sosfiltfilt(sos, x) (padtype 'odd', default padlen) "
          "of signal_input.csv, column y{design}", [f"y{d}" for d in range(len(designs))],
          np.column_stack(cols))

    xs = x[:N_SHORT]
    cols = [signal.sosfilt(designs[0], xs), signal.sosfiltfilt(designs[0], xs, padlen=0),
            signal.sosfiltfilt(designs[0], xs, padlen=100)]
    write("sosfiltfilt_padlen.csv", f"design 0 on x[:{N_SHORT}]: sosfilt from rest, "
          "sosfiltfilt with padlen 0 and 100", ["sosfilt", "padlen0", "padlen100"],
          np.column_stack(cols))

    rows = []
    for window, polyorder, deriv, delta in SAVGOL_COEFFS:
        ours = signal.savgol_coeffs(window, polyorder, deriv=deriv, delta=delta)
        exact = exact_savgol_weights(window, polyorder, deriv, delta, window // 2)[::-1]
        exact = np.array([float(v) for v in exact])
        print(f"  savgol_coeffs{(window, polyorder, deriv, delta)}: SciPy vs exact {rel(ours, exact):.1e}")
        rows += [[window, polyorder, deriv, delta, i, s, e] for i, (s, e) in enumerate(zip(ours, exact))]
    write("savgol_coeffs.csv", "scipy.signal.savgol_coeffs(window, polyorder, deriv, delta) "
          "and the exact rational values, convolution order",
          ["window", "polyorder", "deriv", "delta", "index", "scipy", "exact"], rows)

    cols, names = [], []
    for window, polyorder, deriv in SAVGOL_FILTERS:
        y = signal.savgol_filter(xs, window, polyorder, deriv=deriv, delta=DT)
        exact = exact_savgol_filter(xs, window, polyorder, deriv, DT)
        print(f"  savgol_filter{(window, polyorder, deriv)}: SciPy vs exact {rel(y, exact):.1e}")
        cols.append(y)
        names.append(f"w{window}_p{polyorder}_d{deriv}_s{DT}")
    write("savgol_filter.csv", f"scipy.signal.savgol_filter(x[:{N_SHORT}], window, polyorder, "
          "deriv, delta), mode 'interp'", names, np.column_stack(cols))

    cols = [realdiff(x[:N_REALDIFF], dt, t_lag, pad) for dt, t_lag, pad in REALDIFF]
    write("realdiff.csv", f"real differentiation of x[:{N_REALDIFF}] by scipy.signal.lfilter "
          "(forward s/(Ts+1), backward 1/(Ts+1), Tustin, odd extension, steady-state starts; "
          "pad -1 = default)", [f"dt{dt}_T{t}_pad{p}" for dt, t, p in REALDIFF],
          np.column_stack(cols))

    total = sum(p.stat().st_size for p in OUT.glob("*.csv"))
    print(f"total {total} bytes")


if __name__ == "__main__":
    main()
