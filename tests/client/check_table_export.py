#!/usr/bin/python3
"""Runs docs/render.md's numpy loader of the bispectral table export on brrdfctl's exports of two
materials' ground truth, and checks them against physics the materials state.

Usage: check_table_export.py DOCS.md BRRDFCTL WORKDIR
Spectralon: 170 pairs in the table's order, diagonal = rho/pi with rho in 0.95..1 where has_data,
off-diagonal exactly 0 (a non-fluorescent white, crosstalk-free truth); fluorescent-orange: its
440 -> 560 nm reradiation is above 0 somewhere.
"""
import os
import subprocess
import sys

import numpy as np

from docs_recipe import recipe

MARKER = "<!-- recipe: load_brrdf_table (tested by tests/client/check_table_export.py) -->"


def export(brrdfctl, material, path):
    subprocess.run([brrdfctl, "render", "--material", material, "--resolution", "8", "--export-table", path], check=True,
                   stdout=subprocess.DEVNULL)


def main(docs, brrdfctl, work):
    load, n_lines = recipe(docs, MARKER, "load_brrdf_table")
    os.makedirs(work, exist_ok=True)
    white, orange = os.path.join(work, "spectralon.brrdf"), os.path.join(work, "orange.brrdf")
    export(brrdfctl, "spectralon", white)
    export(brrdfctl, "fluorescent-orange", orange)
    failures = []
    h, f, has = load(white)
    pairs = h["pairs"]
    order = [(i, o) for i in range(380, 721, 20) for o in range(400, 721, 20) if o >= i]
    if [tuple(p) for p in pairs] != order:
        failures.append("the pairs are not the table's order")
    if f.shape != (170, 8, 8, 8) or has.shape != (8, 8, 8):
        failures.append(f"shapes {f.shape} {has.shape}")
    diagonal = [k for k, (i, o) in enumerate(pairs) if i == o]
    rho = np.pi * f[diagonal][:, has]
    off = np.delete(f, diagonal, axis=0)
    print(f"spectralon: has_data {has.mean():.2f} of the bins, rho {rho.min():.4f}..{rho.max():.4f}, max |off-diagonal| {np.abs(off).max():.1e}")
    if not (0.95 <= rho.min() and rho.max() <= 1.0):
        failures.append(f"spectralon rho {rho.min()}..{rho.max()} outside 0.95..1")
    if np.abs(off).max() != 0.0:
        failures.append("spectralon has off-diagonal values")
    h, f, has = load(orange)
    k = [tuple(p) for p in h["pairs"]].index((440, 560))
    print(f"fluorescent-orange: 440 -> 560 nm max {f[k][has].max():.4f} sr^-1 per band")
    if not f[k][has].max() > 0:
        failures.append("no reradiation in fluorescent-orange")
    for msg in failures:
        print("FAIL:", msg)
    print(f"loader: {n_lines} lines; {'ok' if not failures else 'FAILED'}")
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit("usage: check_table_export.py DOCS.md BRRDFCTL WORKDIR")
    sys.exit(main(*sys.argv[1:]))
