#!/usr/bin/env python3
"""SciPy reference for frictionid's driven-mass least squares (src/identify/driven.rs).

The EMPS benchmark's IDIM-LS on fixtures/emps/emps_estimation.csv, computed with SciPy
and NumPy the way fixtures/emps/emps_rig.toml asks frictionid to: the position through
scipy.signal.butter(4, 100 Hz, output='sos') and sosfiltfilt, numpy.gradient twice, 50
samples (five periods of the cutoff) cut at each end, every regressor and the force
through scipy.signal.decimate(., 10), every sample kept (the rig file's
reversal_guard = 0), and numpy.linalg.lstsq. Writes
fixtures/scipy/emps_idim_ls.csv: parameter, value, standard error (std of the error
times sqrt(diag((X'X)^-1)), with n - p degrees of freedom), and the relative error in %.

    python3 scripts/scipy_emps_reference.py
"""

from pathlib import Path

import numpy as np
import scipy
from scipy import signal

ROOT = Path(__file__).resolve().parent.parent
GTAU = 35.15065188248547


def main():
    data = np.genfromtxt(ROOT / "fixtures/emps/emps_estimation.csv", delimiter=",", names=True)
    t, qm, vir = data["t"], data["qm"], data["vir"]
    dt = (t[-1] - t[0]) / (len(t) - 1)
    fs = 1.0 / dt
    sos = signal.butter(4, 100.0 / (fs / 2.0), output="sos")
    q = signal.sosfiltfilt(sos, qm)
    qd = np.gradient(q, dt)
    qdd = np.gradient(qd, dt)
    border = int(np.ceil(5.0 * fs / 100.0))
    cut = slice(border, len(q) - border)
    u = GTAU * vir
    cols = [qdd[cut], np.sign(qd[cut]), qd[cut], np.ones(len(q[cut]))]
    x = np.column_stack([signal.decimate(c, 10) for c in cols])
    y = signal.decimate(u[cut], 10)
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    e = y - x @ beta
    n, p = x.shape
    se = np.sqrt(e @ e / (n - p) * np.diag(np.linalg.inv(x.T @ x)))
    rel = 100.0 * np.linalg.norm(e) / np.linalg.norm(y)
    out = ROOT / "fixtures/scipy/emps_idim_ls.csv"
    lines = [
        f"# IDIM-LS of fixtures/emps/emps_estimation.csv with SciPy (see scripts/scipy_emps_reference.py); "
        f"numpy {np.__version__}, scipy {scipy.__version__}; {n} decimated samples; "
        f"relative error {float(rel)!r} %",
        "param,value,stderr",
    ]
    lines += [f"{name},{float(b)!r},{float(s)!r}" for name, b, s in zip(["M", "Fc", "Fv", "offset"], beta, se)]
    lines.append(f"relative_error_percent,{float(rel)!r},0.0")
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
