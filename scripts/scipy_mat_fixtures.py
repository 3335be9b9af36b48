#!/usr/bin/env python3
"""MATLAB .mat test fixtures written by SciPy, for frictionid's .mat reader.

Writes tests/mat/ (all from the first N_ROWS data rows of
fixtures/models/si_pos_noisy.csv, header `t,x,phi`, dt = 1 ms):

* si_pos.mat             level 5 (savemat format='5', no compression): t, x, phi as
                         N x 1 double column vectors.
* si_pos.csv             exactly those rows, header `t,x,phi`, each value written with
                         Python's repr (shortest string that parses back to the same
                         double, at most 17 significant digits).
* si_pos_compressed.mat  the same with do_compression=True (miCOMPRESSED elements, the
                         MATLAB v7 compressed level-5 format).
* si_pos_rows.mat        the same data as 1 x N row vectors, plus `note` (char array)
                         and `rate` (1 x 1 double, 1000.0).
* si_pos_single.mat      t as double, x and phi as float32 (N x 1).
* si_pos_single.csv      those values widened to double (exact), repr as above.
* v73.mat                an imitation of a MATLAB v7.3 (HDF5) file: 128-byte header
                         ("MATLAB 7.3 MAT-file ... HDF5 schema 1.00 ." padded with
                         spaces, version 0x0200, 'IM'), zeros up to offset 512, then an
                         HDF5 signature and the first bytes of a version-0 superblock.
                         Not a readable HDF5 file (h5py is not a dependency). A reader
                         must refuse it as "v7.3 (HDF5)".
* truncated.mat          si_pos.mat cut to its first 300 bytes.
* struct.mat             `data`: a 1 x 1 struct with fields t, x, phi (N x 1 double).
* README.md              what each file is.

The 116-byte header text of every savemat file holds a fixed "Created on" date
(FIXED_DATE; savemat would write time.asctime()), so that regenerating gives
byte-identical files.

Regenerate (from the repository root):

    python3 scripts/scipy_mat_fixtures.py

Versions are pinned in scripts/requirements.txt.
"""

from __future__ import annotations

import sys
from pathlib import Path
from unittest import mock

import numpy as np
import scipy
import scipy.io

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "fixtures" / "models" / "si_pos_noisy.csv"
OUT = ROOT / "tests" / "mat"
N_ROWS = 3000
NAMES = ("t", "x", "phi")
FIXED_DATE = "Thu Jan  1 00:00:00 2026"  # time.asctime() format
TRUNCATE_AT = 300


def read_source() -> dict[str, np.ndarray]:
    # np.loadtxt skips `#` comment lines (comments='#' is its default).
    with SRC.open() as f:
        header = f.readline().strip()
    if header != ",".join(NAMES):
        sys.exit(f"{SRC}: unexpected header {header!r}")
    data = np.loadtxt(SRC, delimiter=",", skiprows=1, comments="#", dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != 3 or data.shape[0] < N_ROWS:
        sys.exit(f"{SRC}: unexpected shape {data.shape}")
    data = data[:N_ROWS]
    return {name: np.ascontiguousarray(data[:, i]) for i, name in enumerate(NAMES)}


def savemat(path: Path, mdict: dict, **kw) -> None:
    # Explicit 2-D arrays everywhere, so oned_as never decides a shape.
    with mock.patch("time.asctime", return_value=FIXED_DATE):
        scipy.io.savemat(path, mdict, format="5", oned_as="column", **kw)


def write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    lines = [",".join(NAMES)]
    for row in zip(*(cols[n] for n in NAMES)):
        # repr of a Python float: shortest round-trip string (<= 17 significant digits).
        lines.append(",".join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n")


def read_csv(path: Path) -> dict[str, list[float]]:
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(NAMES), lines[0]
    rows = [[float(s) for s in line.split(",")] for line in lines[1:]]
    return {n: [r[i] for r in rows] for i, n in enumerate(NAMES)}


def v73_bytes() -> bytes:
    text = (
        "MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: "
        f"{FIXED_DATE} HDF5 schema 1.00 ."
    ).encode("ascii")
    assert len(text) <= 116
    hdr = text.ljust(116, b" ")
    hdr += b"\x00" * 8  # subsystem data offset
    hdr += (0x0200).to_bytes(2, "little") + b"IM"  # version, endian indicator
    assert len(hdr) == 128
    body = hdr.ljust(512, b"\x00")
    # HDF5 signature, then the start of a version-0 superblock: superblock, free-space,
    # root group symbol table and reserved versions, shared-header version, sizeof
    # offsets 8, sizeof lengths 8, reserved, group leaf/internal node K 4 and 16.
    body += b"\x89HDF\r\n\x1a\n"
    body += bytes([0, 0, 0, 0, 0, 8, 8, 0]) + (4).to_bytes(2, "little")
    body += (16).to_bytes(2, "little") + b"\x00" * 4
    return body


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    cols = read_source()
    col = {n: cols[n].reshape(-1, 1) for n in NAMES}
    row = {n: cols[n].reshape(1, -1) for n in NAMES}
    single = {
        "t": col["t"],
        "x": col["x"].astype(np.float32),
        "phi": col["phi"].astype(np.float32),
    }

    savemat(OUT / "si_pos.mat", col)
    write_csv(OUT / "si_pos.csv", cols)
    savemat(OUT / "si_pos_compressed.mat", col, do_compression=True)
    savemat(
        OUT / "si_pos_rows.mat",
        {
            **row,
            "note": np.array("si_pos_noisy.csv, first 3000 rows, dt = 1 ms"),
            "rate": np.array([[1000.0]]),
        },
    )
    savemat(OUT / "si_pos_single.mat", single)
    write_csv(
        OUT / "si_pos_single.csv",
        {n: single[n].astype(np.float64).ravel() for n in NAMES},
    )
    (OUT / "v73.mat").write_bytes(v73_bytes())
    (OUT / "truncated.mat").write_bytes((OUT / "si_pos.mat").read_bytes()[:TRUNCATE_AT])
    savemat(OUT / "struct.mat", {"data": {n: col[n] for n in NAMES}})
    write_readme()
    check()


def write_readme() -> None:
    (OUT / "README.md").write_text(
        f"""\
# .mat reader fixtures

Made by `python3 scripts/scipy_mat_fixtures.py` (scipy {scipy.__version__}, numpy {np.__version__}) from the first {N_ROWS} data rows of `fixtures/models/si_pos_noisy.csv`; `si_pos.csv` holds those rows exactly (repr, round-trip exact).
`si_pos.mat`: level 5, `t`, `x`, `phi` as {N_ROWS}x1 double; `si_pos_compressed.mat`: the same, zlib-compressed (v7); `si_pos_rows.mat`: 1x{N_ROWS} rows plus `note` (char) and `rate` (1x1, 1000.0).
`si_pos_single.mat`: `t` double, `x` and `phi` single; `si_pos_single.csv` holds them widened to double. `struct.mat`: `data`, a 1x1 struct with fields `t`, `x`, `phi` ({N_ROWS}x1 double).
`v73.mat`: imitation MATLAB v7.3 file (v7.3 header, HDF5 signature at offset 512; not real HDF5), to be refused as "v7.3 (HDF5)"; `truncated.mat`: `si_pos.mat` cut to {TRUNCATE_AT} bytes.
"""
    )


def same(a, b) -> bool:
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def check() -> None:
    ref = read_csv(OUT / "si_pos.csv")
    ref_single = read_csv(OUT / "si_pos_single.csv")
    cases = {
        "si_pos.mat": ((N_ROWS, 1), ref, "double"),
        "si_pos_compressed.mat": ((N_ROWS, 1), ref, "double"),
        "si_pos_rows.mat": ((1, N_ROWS), ref, "double"),
        "si_pos_single.mat": ((N_ROWS, 1), ref_single, None),
    }
    for name, (shape, want, _) in cases.items():
        m = scipy.io.loadmat(OUT / name)
        for n in NAMES:
            assert m[n].shape == shape, (name, n, m[n].shape)
            assert same(m[n], want[n]), (name, n)
    m = scipy.io.loadmat(OUT / "si_pos_single.mat")
    assert m["t"].dtype == np.float64 and m["x"].dtype == np.float32, m["x"].dtype
    assert m["phi"].dtype == np.float32
    m = scipy.io.loadmat(OUT / "si_pos_rows.mat")
    assert m["rate"].shape == (1, 1) and m["rate"][0, 0] == 1000.0
    assert str(m["note"][0]).startswith("si_pos_noisy.csv")
    m = scipy.io.loadmat(OUT / "struct.mat")
    d = m["data"]
    assert d.shape == (1, 1) and d.dtype.names == NAMES, (d.shape, d.dtype.names)
    for n in NAMES:
        assert d[0, 0][n].shape == (N_ROWS, 1) and same(d[0, 0][n], ref[n]), n
    # The source CSV rows themselves (text -> double) equal what the .mat holds.
    src = read_source()
    for n in NAMES:
        assert same(src[n], ref[n]), n

    print(f"scipy {scipy.__version__}, numpy {np.__version__}; {OUT.relative_to(ROOT)}/:")
    for p in sorted(OUT.iterdir()):
        line = f"  {p.name:24} {p.stat().st_size:7d} B"
        if p.suffix == ".mat":
            try:
                info = scipy.io.whosmat(p)
                line += "  " + "; ".join(f"{v} {s} {c}" for v, s, c in info)
            except Exception as e:  # v73.mat, truncated.mat
                line += f"  whosmat: {type(e).__name__}: {e}"
        print(line)
    print("all checks passed")


if __name__ == "__main__":
    main()
