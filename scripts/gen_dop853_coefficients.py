#!/usr/bin/env python3
"""Write src/sim/dop853_coefficients.rs from SciPy's DOP853 tables.

The coefficients are Hairer's (E. Hairer, S. P. Norsett, G. Wanner, Solving
Ordinary Differential Equations I, 2nd ed., DOP853); SciPy ships them as decimal
literals in scipy/integrate/_ivp/dop853_coefficients.py. This copies the literals
as text (not through floats), so the Rust constants round exactly as SciPy's do.

    python3 scripts/gen_dop853_coefficients.py
"""
import os
import re

import scipy

src = open(os.path.join(os.path.dirname(scipy.__file__), "integrate/_ivp/dop853_coefficients.py")).read()


def lit(s):
    s = s.strip()
    return s + ".0" if "e" not in s and "." not in s else s


C = [c.strip() for c in re.search(r"C = np.array\(\[(.*?)\]\)", src, re.S).group(1).replace("\n", "").split(",") if c.strip()]
A = {(int(m[1]), int(m[2])): m[3] for m in re.finditer(r"A\[(\d+), (\d+)\] = (\S+)", src)}
E3 = {int(m[1]): m[2] for m in re.finditer(r"E3\[(\d+)\] -= (\S+)", src)}
E5 = {int(m[1]): m[2] for m in re.finditer(r"E5\[(\d+)\] = (\S+)", src)}
D = {(int(m[1]), int(m[2])): m[3] for m in re.finditer(r"D\[(\d+), (\d+)\] = (\S+)", src)}

out = [
    "// Generated from SciPy %s scipy/integrate/_ivp/dop853_coefficients.py (the\n"
    "// coefficients of Hairer's DOP853) by scripts/gen_dop853_coefficients.py.\n"
    "// Do not edit by hand.\n" % scipy.__version__,
    "pub const C: [f64; 16] = [%s];\n" % ", ".join(lit(c) for c in C),
    "pub const A: [[f64; 16]; 16] = [\n%s\n];\n"
    % "\n".join("    [%s]," % ", ".join(lit(A.get((i, j), "0.0")) for j in range(16)) for i in range(16)),
    "/// Subtracted from the weights B to give the 3rd-order error estimator.\n"
    "pub const E3_SUB: [(usize, f64); %d] = [%s];\n"
    % (len(E3), ", ".join("(%d, %s)" % (k, lit(v)) for k, v in sorted(E3.items()))),
    "pub const E5: [f64; 13] = [%s];\n" % ", ".join(lit(E5.get(j, "0.0")) for j in range(13)),
    "pub const D: [[f64; 16]; 4] = [\n%s\n];\n"
    % "\n".join("    [%s]," % ", ".join(lit(D.get((i, j), "0.0")) for j in range(16)) for i in range(4)),
]
path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src", "sim", "dop853_coefficients.rs")
open(path, "w").write("\n".join(out))
