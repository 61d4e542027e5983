#!/usr/bin/python3
"""evaluate_summary.py against hand-made evaluation.csv files: its intervals and paired
ratios by hand, and each structural check failing on the run that breaks it."""

import csv
import math
import os
import subprocess
import sys
import tempfile
import unittest

SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools", "study", "evaluate_summary.py")
HEADER = ("task,set,material,kind,seed,strategy,label,pairs,rank,rig_hours,truth_rest_db,truth_highlight_db,"
          "truth_srgb_rest_db,truth_srgb_highlight_db,measured_srgb_rest_db,measured_srgb_highlight_db,delta_e,residual,"
          "status,flagged,target_rest_db,target_highlight_db,wall_s").split(",")
STRATEGIES = ["full", "paper-saturated", "paper-standard", "ours", "paper-saturated-at-ours-k",
              "paper-standard-at-ours-k", "ours-model-fixed-bracket", "paper-metered"]
HOURS = {"full": 54.0, "paper-saturated": 6.85, "paper-standard": 6.85, "ours": 0.5, "paper-saturated-at-ours-k": 8.0,
         "paper-standard-at-ours-k": 8.0, "ours-model-fixed-bracket": 8.0, "paper-metered": 0.4}


def row(task, set_, material, seed, strategy, rest=60.0, highlight=50.0, hours=None, status="stable"):
    nan = "nan"
    full = strategy == "full"
    return {"task": task, "set": set_, "material": material, "kind": "library", "seed": seed, "strategy": strategy,
            "label": "x", "pairs": 5, "rank": 5, "rig_hours": HOURS[strategy] if hours is None else hours,
            "truth_rest_db": rest, "truth_highlight_db": highlight, "truth_srgb_rest_db": rest,
            "truth_srgb_highlight_db": highlight, "measured_srgb_rest_db": nan if full else rest,
            "measured_srgb_highlight_db": nan if full else highlight, "delta_e": 0.1, "residual": 1e-5,
            "status": status, "flagged": 0, "target_rest_db": 70 if strategy == "ours" else nan,
            "target_highlight_db": 65 if strategy == "ours" else nan, "wall_s": 1.0}


def task_rows(task, set_, material, seed, **over):
    """Every strategy's row of one task; over[strategy] = dict of field overrides (None drops the row)."""
    out = []
    for s in STRATEGIES:
        o = over.get(s, {})
        if o is None:
            continue
        out.append(row(task, set_, material, seed, s, **o))
    return out


class EvaluateSummary(unittest.TestCase):
    def run_script(self, rows, *args, directory=None):
        d = directory or tempfile.mkdtemp(prefix="evaluate-summary-")
        with open(os.path.join(d, "evaluation.csv"), "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=HEADER)
            w.writeheader()
            for r in rows:
                w.writerow(r)
        p = subprocess.run([sys.executable, SCRIPT, "--no-plots", *args, d], capture_output=True, text=True)
        return p, d

    def good_rows(self):
        rows, t = [], 0
        # Two evaluation materials, two seeds; ours' rest PSNR vs the paper's differs by +1/+3 on
        # material a and −2/0 on material b; ours' rig time 0.5 h and 0.25 h on b.
        for m, seed, ours_rest, ours_h in (("a", 1, 61.0, 0.5), ("a", 2, 63.0, 0.5), ("b", 1, 58.0, 0.25), ("b", 2, 60.0, 0.25)):
            rows += task_rows(t, "evaluation", m, seed, ours={"rest": ours_rest, "hours": ours_h, "status": "targets unverified"})
            t += 1
        rows += task_rows(t, "tuning", "c", 1, ours={"status": "below its targets"}) + \
            task_rows(t + 1, "tuning", "c", 2, ours={"status": "below its targets"})
        return rows

    def test_good_run_passes_its_checks_and_its_figures_are_the_hand_computed_ones(self):
        p, d = self.run_script(self.good_rows(), "--check")
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("structural checks passed", p.stdout)
        with open(os.path.join(d, "evaluation_paired.csv")) as f:
            paired = {(r["set"], r["versus"]): r for r in csv.DictReader(f)}
        r = paired[("evaluation", "paper-saturated")]
        # Per material the mean difference over seeds: a +2, b −1; over materials mean 0.5,
        # half-width t(1) · sd / √2 = 12.706 · 2.1213 / 1.4142.
        self.assertAlmostEqual(float(r["rest_db_diff_mean"]), 0.5, places=3)
        self.assertAlmostEqual(float(r["rest_db_diff_ci95"]), 12.706 * math.sqrt(4.5) / math.sqrt(2), places=2)
        # Rig time 6.85 / 0.5 on a, 6.85 / 0.25 on b: the geometric mean 6.85 / √0.125.
        self.assertAlmostEqual(float(r["time_ratio_geomean"]), 6.85 / math.sqrt(0.125), places=2)
        with open(os.path.join(d, "evaluation_summary.csv")) as f:
            summary = {(r["set"], r["strategy"]): r for r in csv.DictReader(f)}
        self.assertAlmostEqual(float(summary[("evaluation", "ours")]["measured_srgb_rest_db_mean"]), 60.5, places=3)
        self.assertEqual(summary[("tuning", "ours")]["materials"], "1")
        # Ours asked 70 / 65 dB of itself and got 58–63 / 50, and said so in every run.
        self.assertIn('missed in 4 of 4 runs; 0 of those reported "stable"', p.stdout)

    def test_ours_journal_on_its_targets_is_counted_against_the_truth(self):
        rows = self.good_rows()
        for r in rows:  # seed 2 of material a meets 70 / 65 dB on the truth
            if r["strategy"] == "ours" and r["material"] == "a" and r["seed"] == 2:
                r["truth_rest_db"], r["truth_highlight_db"] = 71.0, 66.0
        d = tempfile.mkdtemp(prefix="evaluate-summary-")
        with open(os.path.join(d, "evaluation_decisions.txt"), "w") as f:
            f.write("== evaluation a seed 1\nours: model order from held-out basis angle(s) 70°: n = 4, k = 6 (…, lowered from 70 / 65 dB …)\n")
            f.write("== evaluation a seed 2\nours: model order from held-out basis angle(s) 70°: n = 4, k = 6 (worst …)\n")
            f.write("== evaluation b seed 1\nours: model order from held-out basis angle(s) 70°: n = 4, k = 6 (…; NO model meets both targets …)\n")
        p, _ = self.run_script(rows, "--check", directory=d)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("| a model met the targets on the held-out angle | 1 | 1 |", p.stdout)
        self.assertIn("| the held-out measurement could not show the targets (lowered to what it could) | 1 | 0 |", p.stdout)
        self.assertIn("| no model met even the lowered targets (best compromise) | 1 | 0 |", p.stdout)

    def test_ours_short_of_its_targets_while_stable_fails_the_check(self):
        rows = self.good_rows()
        for r in rows:
            if r["strategy"] == "ours" and r["material"] == "b" and r["seed"] == 1:
                r["status"] = "stable"
        p, _ = self.run_script(rows, "--check")
        self.assertEqual(p.returncode, 3)
        self.assertIn('b seed 1 ours: 58.0 / 50.0 dB on the truth, below its targets 70 / 65 dB, with status "stable"', p.stderr)
        # Meeting them, "stable" is what it should say.
        for r in rows:
            if r["strategy"] == "ours" and r["material"] == "b" and r["seed"] == 1:
                r["truth_rest_db"], r["truth_highlight_db"] = 70.5, 65.5
        p, _ = self.run_script(rows, "--check")
        self.assertEqual(p.returncode, 0, p.stderr)

    def test_a_material_in_both_sets_fails_the_check(self):
        rows = self.good_rows() + task_rows(99, "tuning", "a", 1)
        p, _ = self.run_script(rows, "--check")
        self.assertEqual(p.returncode, 3)
        self.assertIn("share ['a']", p.stderr)

    def test_a_missing_strategy_fails_the_check(self):
        rows = [r for r in self.good_rows() if not (r["material"] == "b" and r["seed"] == 2 and r["strategy"] == "paper-metered")]
        p, _ = self.run_script(rows, "--check")
        self.assertEqual(p.returncode, 3)
        self.assertIn("b seed 2: no row for ['paper-metered']", p.stderr)

    def test_a_failed_ours_excuses_only_the_rows_that_need_its_order(self):
        rows = [r for r in self.good_rows() if not (r["material"] == "a" and r["seed"] == 1)]
        rows += task_rows(50, "evaluation", "a", 1, ours={"status": "failed: the engine stopped", "rest": float("nan")},
                          **{"paper-saturated-at-ours-k": None, "paper-standard-at-ours-k": None, "ours-model-fixed-bracket": None})
        p, d = self.run_script(rows, "--check")
        self.assertEqual(p.returncode, 0, p.stderr)
        with open(os.path.join(d, "evaluation.md")) as f:
            self.assertIn("a seed 1 ours: failed: the engine stopped", f.read())

    def test_one_seed_fails_the_check(self):
        rows = [r for r in self.good_rows() if r["seed"] == 1]
        p, _ = self.run_script(rows, "--check")
        self.assertEqual(p.returncode, 3)
        self.assertIn("fewer than two noise seeds", p.stderr)

    def test_a_fixed_bracket_analysis_dearer_than_full_fails_the_check(self):
        rows = self.good_rows()
        for r in rows:
            if r["strategy"] == "paper-standard" and r["material"] == "a" and r["seed"] == 2:
                r["rig_hours"] = 60.0
        p, _ = self.run_script(rows, "--check")
        self.assertEqual(p.returncode, 3)
        self.assertIn("a seed 2 paper-standard: rig time 60.00 h not below FULL's", p.stderr)


if __name__ == "__main__":
    unittest.main()
