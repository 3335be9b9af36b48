#!/usr/bin/env python3
"""Write the broken (and the oddly formatted but valid) inputs of tests/cli_identify.rs.

    python3 tests/bad_inputs/make.py

Each file is small and has one fault; the test table names the message it must give.
The recordings are cut from fixtures/models/si_pos_noisy.csv so that everything except
the fault is a real stick-slip recording.
"""
import math
import os

here = os.path.dirname(os.path.abspath(__file__))
src = os.path.join(here, "..", "..", "fixtures", "models", "si_pos_noisy.csv")
rows = [l.strip() for l in open(src) if l.strip() and not l.startswith("#")]
header, data = rows[0], rows[1:]


def put(name, text, mode="w"):
    with open(os.path.join(here, name), mode) as f:
        f.write(text)


def rec(lines):
    return header + "\n" + "\n".join(lines) + "\n"


good = data[:2000]
put("good.csv", rec(good))
# Valid in other dialects: semicolons with decimal commas, tabs, a BOM, CRLF, comments.
put("semicolon_decimal_comma.csv", "# exported by a lab logger\n" + "t;x;phi\n" + "\n".join(l.replace(",", ";").replace(".", ",") for l in good) + "\n")
put("tab_bom_crlf.csv", "\ufeff" + "t\tx\tphi\r\n" + "\r\n".join(l.replace(",", "\t") for l in good) + "\r\n")
# Faults in the CSV.
put("missing_column.csv", "t,x\n" + "\n".join(",".join(l.split(",")[:2]) for l in good[:50]) + "\n")
bad = list(good[:50]); bad[3] = bad[3].split(",")[0] + ",abc," + bad[3].split(",")[2]
put("not_a_number.csv", rec(bad))
bad = list(good[:50]); bad[6] = bad[6].split(",")[0] + ",NaN," + bad[6].split(",")[2]
put("nan_value.csv", rec(bad))
bad = list(good[:50]); bad[7] = bad[7].split(",")[0] + "," + bad[7].split(",")[1] + ",inf"
put("inf_value.csv", rec(bad))
bad = list(good[:50]); bad[10], bad[11] = bad[11], bad[10]
put("time_decreasing.csv", rec(bad))
bad = [l for i, l in enumerate(good[:60]) if i != 20]
put("nonuniform.csv", rec(bad))
bad = list(good[:50]); bad[4] = bad[4] + ",7"
put("ragged_row.csv", rec(bad))
put("empty.csv", "")
put("header_only.csv", header + "\n")
put("only_comments.csv", "# nothing recorded\n# at all\n")
put("duplicate_column.csv", "t,x,x\n" + "\n".join(good[:20]) + "\n")
put("not_utf8.csv", b"t,x,phi\n0,\xff\xfe,0\n", "wb")
# A recording with no stick phase: the block oscillates at up to 0.05 m/s and never
# reaches the belt speed of 0.13 m/s.
put("no_stick.csv", "t,x,phi\n" + "\n".join(f"{k / 1000},{0.0016 * math.sin(2 * math.pi * 5 * k / 1000)},{0.01 * math.sin(2 * math.pi * 3 * k / 1000)}" for k in range(3000)) + "\n")
# Too short for a stick-slip cycle: the first 0.45 s (two stick phases).
put("too_short.csv", rec(data[:450]))
# Rig files: the SI rig with one fault each.
rig_src = open(os.path.join(here, "..", "..", "fixtures", "models", "si_rig.toml")).read()
base = rig_src[: rig_src.index("[recordings.")].rstrip() + "\n"
put("rig.toml", base + "\n[belt]\nv_b = 0.13\n")
put("rig_typo.toml", (base + "\n[belt]\nv_b = 0.13\n").replace("k1 = 300.0", "k_1 = 300.0"))
put("rig_missing_k3.toml", "\n".join(l for l in (base + "\n[belt]\nv_b = 0.13\n").split("\n") if not l.startswith("k3 =")))
put("rig_zero_vb.toml", base + "\n[belt]\nv_b = 0.0\n")
put("rig_no_vb.toml", base)
put("rig_bad_method.toml", base + "\n[belt]\nv_b = 0.13\n\n[derivative]\nmethod = \"spline\"\n")
put("rig_cutoff_above_nyquist.toml", base + "\n[belt]\nv_b = 0.13\n\n[filter]\ncutoff = 800.0\n")
put("rig_wrong_kind.toml", (base + "\n[belt]\nv_b = 0.13\n").replace('kind = "belt"', 'kind = "drum"'))
put("rig_zero_scale.toml", base + "\n[belt]\nv_b = 0.13\n\n[channels]\nx = { column = \"x\", scale = 0.0 }\n")
