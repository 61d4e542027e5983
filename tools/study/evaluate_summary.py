#!/usr/bin/python3
"""Summarise `brrdf-study --evaluate`: intervals, paired comparisons, targets, charts.

Usage: evaluate_summary.py [--help] [--no-plots] [--check] REPORT_DIR

Reads REPORT_DIR/evaluation.csv (one row per material x noise seed x strategy)
and writes next to it:

  evaluation_summary.csv   per set x strategy: mean and 95 % interval over the
                           set's materials of each material's mean over seeds
  evaluation_paired.csv    per set x strategy: ours minus it, paired on
                           (material, seed), and its rig time over ours'
  evaluation_materials.csv per material x strategy: mean and 95 % interval over
                           the noise seeds
  evaluation.md            the tables above as markdown, and the targets
  evaluation_speed_accuracy.png, evaluation_paired.png (unless --no-plots)

Intervals are Student-t 95 % intervals. Over a set the sampling unit is the
material (a seed's noise is averaged out first), so the interval says how
the figure would move on other materials like these; per material the unit
is the noise seed. Rig-time ratios are geometric means (intervals on the
logarithm).

--check asserts the run's structural claims and exits 3 naming the first that
fails: the tuning and evaluation sets are disjoint; every material x seed has
a row for every strategy (a failed strategy is a row with status "failed: ...");
every figure is finite where the strategy ran; each material has at least two
seeds; the fixed-bracket analyses (paper-*, ours-model-fixed-bracket) cost
the fixed plan's rig time, below the full plan's; OURS met its own targets on
the truth or its status says it could not ("targets unverified", "below its
targets": never "stable" below them).

Exit status: 0 good, 1 unreadable CSV, 2 bad command line, 3 a check failed.
Runs with /usr/bin/python3 (numpy; matplotlib for the charts, Agg backend).
"""

import argparse
import csv
import math
import os
import sys
from collections import defaultdict

import numpy as np

T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
       2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
       2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042]

STRATEGIES = [
    "full", "paper-saturated", "paper-standard", "ours", "paper-saturated-at-ours-k",
    "paper-standard-at-ours-k", "ours-model-fixed-bracket", "paper-metered",
]
LABEL = {
    "full": "FULL (every pair, paper bracket)",
    "paper-saturated": "paper: saturated PCA, k = 5",
    "paper-standard": "paper's plan, standard PCA, k = 5",
    "ours": "OURS (engine)",
    "paper-saturated-at-ours-k": "paper saturated at ours' k",
    "paper-standard-at-ours-k": "paper standard at ours' k",
    "ours-model-fixed-bracket": "ours' model, paper bracket",
    "paper-metered": "PCA_STEERED_METERED k = 5 (engine)",
}
# The rows that take the pair count OURS chose: absent when OURS failed.
NEED_OURS_ORDER = {"paper-saturated-at-ours-k", "paper-standard-at-ours-k", "ours-model-fixed-bracket"}
FIXED_BRACKET = {"paper-saturated", "paper-standard", "paper-saturated-at-ours-k",
                 "paper-standard-at-ours-k", "ours-model-fixed-bracket"}
METRICS = [  # column, short name
    ("rig_hours", "rig h"),
    ("measured_srgb_rest_db", "rest dB (display, vs measured)"),
    ("measured_srgb_highlight_db", "highlight dB (display, vs measured)"),
    ("measured_bin_rest_db", "rest dB (table bins, vs measured)"),
    ("measured_bin_highlight_db", "highlight dB (table bins, vs measured)"),
    ("truth_rest_db", "rest dB (linear, vs truth)"),
    ("truth_highlight_db", "highlight dB (linear, vs truth)"),
    ("delta_e", "ΔE00 vs truth"),
]
# The targets (the issue's): ours >= 25x less rig time than FULL, >= 4x less than
# the paper's k = 5, at rest and highlight PSNR >= the paper's (mean and lower
# 95 % bound, against the measured reference).
PAPER = "paper-saturated"


# The statuses by which OURS says it could not promise its targets (its WARNING notices).
OURS_SHORT = ("targets unverified", "below its targets")


class CheckFailed(Exception):
    pass


def t95(dof):
    if dof < 1:
        return float("nan")
    return T95[dof - 1] if dof <= 30 else 1.960


def interval(values):
    """(mean, half-width of the 95 % t-interval, n) of the finite values."""
    v = np.array([x for x in values if math.isfinite(x)], dtype=float)
    if v.size == 0:
        return float("nan"), float("nan"), 0
    if v.size == 1:
        return float(v[0]), float("nan"), 1
    return float(v.mean()), t95(v.size - 1) * float(v.std(ddof=1)) / math.sqrt(v.size), int(v.size)


def fnum(text):
    try:
        return float(text)
    except ValueError:
        return float("nan")


def read(report_dir):
    path = os.path.join(report_dir, "evaluation.csv")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no rows")
    # A run made before a score existed lacks its column: its figures read "–".
    absent = {col for col, _ in METRICS if col not in rows[0]}
    for r in rows:
        r["absent"] = absent
        for col, _ in METRICS:
            r[col] = fnum(r.get(col, "nan"))
        for col in ("target_rest_db", "target_highlight_db", "truth_srgb_rest_db", "truth_srgb_highlight_db"):
            r[col] = fnum(r[col])
        r["seed"] = int(r["seed"])
        r["pairs"] = int(r["pairs"])
    return rows


def fmt(mean, half, decimals=1):
    if not math.isfinite(mean):
        return "–"
    if not math.isfinite(half):
        return f"{mean:.{decimals}f}"
    return f"{mean:.{decimals}f} ± {half:.{decimals}f}"


def per_material(rows):
    """{(set, material, strategy): [rows over seeds]}"""
    out = defaultdict(list)
    for r in rows:
        out[(r["set"], r["material"], r["strategy"])].append(r)
    return out


def check(rows):
    sets = defaultdict(set)
    for r in rows:
        sets[r["set"]].add(r["material"])
    both = sets["tuning"] & sets["evaluation"]
    if both:
        raise CheckFailed(f"the tuning and evaluation sets share {sorted(both)}")
    tasks = defaultdict(dict)
    for r in rows:
        tasks[(r["material"], r["seed"])][r["strategy"]] = r
    for (material, seed), by in tasks.items():
        ours_failed = by.get("ours", {}).get("status", "").startswith("failed")
        missing = [s for s in STRATEGIES if s not in by and not (ours_failed and s in NEED_OURS_ORDER)]
        if missing:
            raise CheckFailed(f"{material} seed {seed}: no row for {missing}")
        for s, r in by.items():
            if r["status"].startswith("failed"):
                continue
            needed = ["rig_hours", "truth_rest_db", "truth_highlight_db", "delta_e"]
            if s != "full":
                needed += [c for c in ("measured_srgb_rest_db", "measured_srgb_highlight_db", "measured_bin_rest_db",
                                       "measured_bin_highlight_db") if c not in r["absent"]]
            # A PSNR of +inf is an exact match (a fixed-bracket analysis passes the pairs it
            # measured through, and shares FULL's data: its binned highlight can equal it).
            bad = [c for c in needed if not (math.isfinite(r[c]) or (c.endswith("_db") and r[c] == math.inf))]
            if bad or r["rig_hours"] <= 0:
                raise CheckFailed(f"{material} seed {seed} {s}: not finite or not positive: {bad or ['rig_hours']}")
            if s in FIXED_BRACKET and not r["rig_hours"] < by["full"]["rig_hours"]:
                raise CheckFailed(f"{material} seed {seed} {s}: rig time {r['rig_hours']:.2f} h not below FULL's")
            if s == "ours" and (r["truth_rest_db"] < r["target_rest_db"] or r["truth_highlight_db"] < r["target_highlight_db"]) \
                    and r["status"] not in OURS_SHORT:
                raise CheckFailed(f"{material} seed {seed} ours: {r['truth_rest_db']:.1f} / {r['truth_highlight_db']:.1f} dB on the "
                                  f"truth, below its targets {r['target_rest_db']:.0f} / {r['target_highlight_db']:.0f} dB, "
                                  f"with status \"{r['status']}\" (it must say it fell short)")
    seeds = defaultdict(set)
    for (material, seed) in tasks:
        seeds[material].add(seed)
    few = [m for m, s in seeds.items() if len(s) < 2]
    if few:
        raise CheckFailed(f"fewer than two noise seeds for {few}: no interval")


def summarise(rows, report_dir):
    pm = per_material(rows)
    sets = [s for s in ("tuning", "evaluation") if any(r["set"] == s for r in rows)]
    materials = {s: sorted({r["material"] for r in rows if r["set"] == s}) for s in sets}
    seeds = sorted({r["seed"] for r in rows})

    # Per material x strategy over seeds.
    with open(os.path.join(report_dir, "evaluation_materials.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["set", "material", "strategy", "seeds", "failed"] + [f"{c}_{p}" for c, _ in METRICS for p in ("mean", "ci95")])
        for s in sets:
            for m in materials[s]:
                for st in STRATEGIES:
                    rs = pm.get((s, m, st), [])
                    if not rs:
                        continue
                    ok = [r for r in rs if not r["status"].startswith("failed")]
                    cells = []
                    for c, _ in METRICS:
                        mean, half, _ = interval([r[c] for r in ok])
                        cells += [f"{mean:.6g}", f"{half:.6g}"]
                    w.writerow([s, m, st, len(rs), len(rs) - len(ok)] + cells)

    def material_means(s, st, col):
        out = {}
        for m in materials[s]:
            rs = [r for r in pm.get((s, m, st), []) if not r["status"].startswith("failed")]
            v = [r[col] for r in rs if math.isfinite(r[col])]
            if v:
                out[m] = float(np.mean(v))
        return out

    summary = {}
    with open(os.path.join(report_dir, "evaluation_summary.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["set", "strategy", "materials"] + [f"{c}_{p}" for c, _ in METRICS for p in ("mean", "ci95")])
        for s in sets:
            for st in STRATEGIES:
                cells, n = [], 0
                for c, _ in METRICS:
                    mean, half, n_ = interval(list(material_means(s, st, c).values()))
                    n = max(n, n_)
                    summary[(s, st, c)] = (mean, half)
                    cells += [f"{mean:.6g}", f"{half:.6g}"]
                w.writerow([s, st, n] + cells)

    # Paired: ours minus each strategy on the same (material, seed); rig time it / ours.
    index = {(r["material"], r["seed"], r["strategy"]): r for r in rows if not r["status"].startswith("failed")}
    paired = {}
    with open(os.path.join(report_dir, "evaluation_paired.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["set", "versus", "materials", "time_ratio_geomean", "time_ratio_lo95", "time_ratio_hi95",
                    "rest_db_diff_mean", "rest_db_diff_ci95", "highlight_db_diff_mean", "highlight_db_diff_ci95",
                    "truth_rest_db_diff_mean", "truth_rest_db_diff_ci95", "truth_highlight_db_diff_mean",
                    "truth_highlight_db_diff_ci95", "ours_better_rest_and_highlight_runs", "runs"])
        for s in sets:
            for st in STRATEGIES:
                if st == "ours":
                    continue
                per = defaultdict(lambda: defaultdict(list))
                better = runs = 0
                for m in materials[s]:
                    for seed in seeds:
                        o, x = index.get((m, seed, "ours")), index.get((m, seed, st))
                        if not o or not x:
                            continue
                        per[m]["ratio"].append(math.log(x["rig_hours"] / o["rig_hours"]))
                        if st != "full":
                            dr = o["measured_srgb_rest_db"] - x["measured_srgb_rest_db"]
                            dh = o["measured_srgb_highlight_db"] - x["measured_srgb_highlight_db"]
                            per[m]["rest"].append(dr)
                            per[m]["hl"].append(dh)
                            runs += 1
                            better += 1 if (dr >= 0 and dh >= 0) else 0
                        per[m]["trest"].append(o["truth_rest_db"] - x["truth_rest_db"])
                        per[m]["thl"].append(o["truth_highlight_db"] - x["truth_highlight_db"])
                if not per:
                    continue
                lr, lh, n = interval([float(np.mean(v["ratio"])) for v in per.values()])
                res = {k: interval([float(np.mean(v[k])) for v in per.values() if v[k]]) for k in ("rest", "hl", "trest", "thl")}
                ratio = (math.exp(lr), math.exp(lr - lh) if math.isfinite(lh) else float("nan"),
                         math.exp(lr + lh) if math.isfinite(lh) else float("nan"))
                paired[(s, st)] = (ratio, res, better, runs)
                w.writerow([s, st, n, f"{ratio[0]:.4g}", f"{ratio[1]:.4g}", f"{ratio[2]:.4g}"] +
                           [f"{res[k][i]:.4g}" for k in ("rest", "hl", "trest", "thl") for i in (0, 1)] + [better, runs])

    # Ours against its own targets (held-out PSNR it asked of itself), on the truth.
    own = defaultdict(lambda: [0, 0, 0])  # set: [runs, missed, missed but reported stable]
    for r in rows:
        if r["strategy"] != "ours" or r["status"].startswith("failed"):
            continue
        o = own[r["set"]]
        o[0] += 1
        if r["truth_rest_db"] < r["target_rest_db"] or r["truth_highlight_db"] < r["target_highlight_db"]:
            o[1] += 1
            if r["status"] == "stable":
                o[2] += 1
    failed = [r for r in rows if r["status"].startswith("failed")]
    # What OURS' own journal said of its targets (its model-order decision), against the truth.
    evidence = read_evidence(report_dir)
    said = defaultdict(lambda: defaultdict(lambda: [0, 0]))  # set: evidence: [runs, truth met both]
    for r in rows:
        if r["strategy"] != "ours" or r["status"].startswith("failed"):
            continue
        e = evidence.get((r["set"], r["material"], r["seed"]))
        if e is None:
            continue
        cell = said[r["set"]][e]
        cell[0] += 1
        cell[1] += 1 if (r["truth_rest_db"] >= r["target_rest_db"] and r["truth_highlight_db"] >= r["target_highlight_db"]) else 0
    return sets, materials, seeds, summary, paired, own, failed, said


EVIDENCE = {  # what the model-order decision says → what it means for the targets
    "verified": "a model met the targets on the held-out angle",
    "unverified": "the held-out measurement could not show the targets (lowered to what it could)",
    "unmet": "no model met even the lowered targets (best compromise)",
    "none": "no held-out angle (default order)",
}


def read_evidence(report_dir):
    """{(set, material, seed): evidence} from evaluation_decisions.txt (absent: {})."""
    path = os.path.join(report_dir, "evaluation_decisions.txt")
    out, key = {}, None
    if not os.path.exists(path):
        return out
    with open(path) as f:
        for line in f:
            if line.startswith("== "):
                parts = line[3:].split()
                key = (parts[0], parts[1], int(parts[3])) if len(parts) >= 4 and parts[2] == "seed" else None
            elif key and line.startswith("ours: model order"):
                out[key] = "unmet" if "NO model meets" in line else ("unverified" if "lowered from" in line else "verified")
            elif key and line.startswith("ours: no held-out evidence"):
                out[key] = "none"
    return out


def verdict(mean, lower, target):
    if not math.isfinite(lower):
        return ("mean met" if mean >= target else "NOT met") + " (one material: no interval)"
    return "met" if lower >= target else ("mean met, lower bound not" if mean >= target else "NOT met")


def write_markdown(report_dir, sets, materials, seeds, summary, paired, own, failed, said):
    L = []
    L.append("# The evaluation (generated by `brrdf-study --evaluate`; see docs/study.md)\n")
    for s in sets:
        L.append(f"* **{s} set** ({len(materials[s])} materials): " + ", ".join(materials[s]))
    L.append(f"* noise seeds: {', '.join(map(str, seeds))}; figures: mean ± 95 % t-interval over the set's materials "
             "(each material's mean over the seeds first)\n")
    for s in sets:
        L.append(f"## {s} set: every strategy\n")
        L.append("| strategy | " + " | ".join(name for _, name in METRICS) + " |")
        L.append("|---" * (len(METRICS) + 1) + "|")
        for st in STRATEGIES:
            cells = []
            for c, _ in METRICS:
                mean, half = summary.get((s, st, c), (float("nan"), float("nan")))
                cells.append(fmt(mean, half, 3 if c == "delta_e" else (2 if c == "rig_hours" else 1)))
            L.append(f"| {LABEL[st]} | " + " | ".join(cells) + " |")
        L.append("")
        L.append(f"## {s} set: OURS paired with each (same material and seed)\n")
        L.append("| versus | its rig time / ours' (geo. mean, 95 %) | Δ rest dB display | Δ highlight dB display | "
                 "Δ rest dB truth | Δ highlight dB truth | runs ours ≥ on both |")
        L.append("|---|---|---|---|---|---|---|")
        for st in STRATEGIES:
            if (s, st) not in paired:
                continue
            (g, lo, hi), res, better, runs = paired[(s, st)]
            L.append(f"| {LABEL[st]} | {g:.1f}× ({lo:.1f}–{hi:.1f}) | {fmt(*res['rest'][:2])} | {fmt(*res['hl'][:2])} | "
                     f"{fmt(*res['trest'][:2])} | {fmt(*res['thl'][:2])} | {better} of {runs} |")
        L.append("")
        runs, missed, silent = own[s]
        L.append(f"OURS against its own targets (on the truth): missed in {missed} of {runs} runs; "
                 f"{silent} of those reported \"stable\".\n")
        if said.get(s):
            L.append("| OURS' journal on its targets | runs | the truth met both |")
            L.append("|---|---|---|")
            for e, text in EVIDENCE.items():
                if e in said[s]:
                    n, met = said[s][e]
                    L.append(f"| {text} | {n} | {met} |")
            L.append("")
    if "evaluation" in sets:
        L.append("## Targets on the evaluation set\n")
        t = []
        if ("evaluation", "full") in paired:
            g, lo, _ = paired[("evaluation", "full")][0]
            t.append(f"* ≥ 25× less rig time than FULL: {g:.1f}× (lower 95 % {lo:.1f}×) — {verdict(g, lo, 25)}")
        if ("evaluation", PAPER) in paired:
            (g, lo, _), res, _, _ = paired[("evaluation", PAPER)]
            t.append(f"* ≥ 4× less rig time than the paper's k = 5: {g:.1f}× (lower 95 % {lo:.1f}×) — {verdict(g, lo, 4)}")
            for key, name in (("rest", "rest"), ("hl", "highlight")):
                m, h, _ = res[key]
                t.append(f"* {name} PSNR ≥ the paper's (display, vs the measured reference): ours − paper {fmt(m, h)} dB — "
                         f"{verdict(m, m - h, 0)}")
        L += t
        L.append("")
    if failed:
        L.append(f"## Failed strategies ({len(failed)})\n")
        for r in failed:
            L.append(f"* {r['material']} seed {r['seed']} {r['strategy']}: {r['status']}")
    with open(os.path.join(report_dir, "evaluation.md"), "w") as f:
        f.write("\n".join(L) + "\n")
    return "\n".join(L)


def plot(report_dir, rows, sets, summary, paired, materials):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = dict(zip(STRATEGIES, ["#444444", "#b35806", "#1f4e99", "#8b1a1a", "#f6b26b", "#8fb3e8", "#e88a8a", "#2ca25f"]))
    fig, axes = plt.subplots(len(sets), 2, figsize=(12, 4.6 * len(sets)), squeeze=False)
    for i, s in enumerate(sets):
        for j, (col, name) in enumerate((("measured_srgb_rest_db", "rest"), ("measured_srgb_highlight_db", "highlight"))):
            ax = axes[i][j]
            for st in STRATEGIES:
                if st == "full":
                    continue
                x, xh = summary.get((s, st, "rig_hours"), (float("nan"),) * 2)
                y, yh = summary.get((s, st, col), (float("nan"),) * 2)
                if not (math.isfinite(x) and math.isfinite(y)):
                    continue
                ax.errorbar([x], [y], xerr=[[xh if math.isfinite(xh) else 0]], yerr=[[yh if math.isfinite(yh) else 0]],
                            fmt="o", capsize=4, color=colours[st], label=LABEL[st])
            x, _ = summary.get((s, "full", "rig_hours"), (float("nan"),) * 2)
            if math.isfinite(x):
                ax.axvline(x, color="#444444", ls=":", lw=1)
                ax.text(x, ax.get_ylim()[0], " FULL", color="#444444", va="bottom")
            ax.set_xscale("log")
            ax.set_xlabel("rig time, h (mean ± 95 % over materials)")
            ax.set_ylabel(f"{name} PSNR, dB (display sRGB vs measured FULL)")
            ax.set_title(f"{s} set ({len(materials[s])} materials): {name}")
            ax.grid(alpha=0.3)
            if i == 0 and j == 0:
                ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(os.path.join(report_dir, "evaluation_speed_accuracy.png"), dpi=120)
    plt.close(fig)

    # Paired differences per evaluation material: ours − paper (saturated, k = 5), mean ± 95 % over seeds.
    s = "evaluation" if "evaluation" in sets else sets[0]
    mats = materials[s]
    idx = {(r["material"], r["seed"], r["strategy"]): r for r in rows if not r["status"].startswith("failed")}
    fig, ax = plt.subplots(figsize=(max(8, 0.45 * len(mats) + 3), 4.8))
    for off, (col, name, c) in enumerate((("measured_srgb_rest_db", "rest", "#e88a8a"), ("measured_srgb_highlight_db", "highlight", "#8b1a1a"))):
        means, halves = [], []
        for m in mats:
            d = [idx[(m, sd, "ours")][col] - idx[(m, sd, PAPER)][col]
                 for sd in {r["seed"] for r in rows} if (m, sd, "ours") in idx and (m, sd, PAPER) in idx]
            mean, half, _ = interval(d)
            means.append(mean)
            halves.append(half if math.isfinite(half) else 0)
        xs = np.arange(len(mats)) + (off - 0.5) * 0.3
        ax.errorbar(xs, means, yerr=halves, fmt="o", capsize=3, color=c, label=f"{name}: OURS − paper k = 5")
    ax.axhline(0, color="black", lw=0.8)
    ax.set_xticks(np.arange(len(mats)))
    ax.set_xticklabels(mats, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("PSNR difference, dB (display vs measured; ± 95 % over seeds)")
    ax.set_title(f"{s} set: OURS against the paper's plan, per material")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(report_dir, "evaluation_paired.png"), dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report_dir")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args(argv)
    if not os.path.isdir(a.report_dir):
        print(f"evaluate_summary.py: {a.report_dir} is not a directory", file=sys.stderr)
        return 2
    try:
        rows = read(a.report_dir)
    except (OSError, ValueError, KeyError) as e:
        print(f"evaluate_summary.py: {e}", file=sys.stderr)
        return 1
    if a.check:
        try:
            check(rows)
        except CheckFailed as e:
            print(f"evaluate_summary.py: check failed: {e}", file=sys.stderr)
            return 3
        print("evaluate_summary.py: structural checks passed")
    sets, materials, seeds, summary, paired, own, failed, said = summarise(rows, a.report_dir)
    print(write_markdown(a.report_dir, sets, materials, seeds, summary, paired, own, failed, said))
    if not a.no_plots:
        plot(a.report_dir, rows, sets, summary, paired, materials)
    return 0


if __name__ == "__main__":
    sys.exit(main())
