#!/usr/bin/python3
"""Runs docs/file-format.md's numpy recipe (the excitation × emission matrix at one direction
pair) on a session file whose table is a material's exact truth at every bin centre
(brrdf_write_truth_session), and scores it against that truth.

Usage: check_numpy_recipe.py DOCS.md SESSION.h5 TRUTH.json
Checks, per direction pair of TRUTH.json: the recipe's matrix equals the truth at the centre of
the bin brrdf::core puts the pair in (float32 precision), so it finds the same bin and puts
every pair in its (λi, λo) cell; unmeasurable cells (λo < λi) are NaN; and it prints how far the
bin-centre value is from the truth at the exact directions (the table's binning error).
"""
import json
import sys

import numpy as np

from docs_recipe import recipe

MARKER = "<!-- recipe: matrix_at (tested by tests/client/check_numpy_recipe.py) -->"


def main(docs_path, session, truth_path):
    matrix_at, n_lines = recipe(docs_path, MARKER, "matrix_at")
    truth = json.load(open(truth_path))
    failures = 0
    for c in truth["cases"]:
        ex, em, M = matrix_at(session, c["theta_i"], c["theta_o"], c["phi_d"])
        # The pair order of the file: λi outer, λo inner, λo ≥ λi (brrdf::PairSet).
        cells = [(i, o) for i in range(ex.size) for o in range(em.size) if em[o] >= ex[i]]
        if len(cells) != truth["pairs"]:
            print(f"FAIL: {len(cells)} measurable cells, the file has {truth['pairs']} pairs")
            return 1
        got = np.array([M[i, o] for i, o in cells])
        centre, exact = np.array(c["bin_centre"]), np.array(c["exact"])
        unmeasurable = [(i, o) for i in range(ex.size) for o in range(em.size) if em[o] < ex[i]]
        ok_nan = all(np.isnan(M[i, o]) for i, o in unmeasurable)
        measured = centre > 0
        rel = np.abs(got[measured] - centre[measured]) / centre[measured]
        worst = float(rel.max()) if rel.size else 0.0
        binning = np.sqrt(np.mean((centre - exact) ** 2)) / np.sqrt(np.mean(exact ** 2))
        ok = ok_nan and worst < 1e-6 and np.all(got[~measured] == 0)
        failures += 0 if ok else 1
        print(f"{'ok  ' if ok else 'FAIL'} theta_i {c['theta_i']:5.1f} theta_o {c['theta_o']:5.1f} phi_d {c['phi_d']:6.1f}: "
              f"bin {c['bin']}, recipe vs bin-centre truth worst rel {worst:.1e} over {int(measured.sum())} pairs, "
              f"NaN where lambda_o < lambda_i {ok_nan}; bin centre vs exact directions rel RMS {binning:.3f}")
    print(f"recipe: {n_lines} lines; {len(truth['cases']) - failures}/{len(truth['cases'])} direction pairs match")
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit("usage: check_numpy_recipe.py DOCS.md SESSION.h5 TRUTH.json")
    sys.exit(main(*sys.argv[1:]))
