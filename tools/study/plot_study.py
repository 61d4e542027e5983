#!/usr/bin/python3
"""Plot the CSV tables written by `brrdf-study` into PNG charts.

Usage: plot_study.py [--help] REPORT_DIR

Reads, from REPORT_DIR, whichever of these CSVs exist and writes the charts
next to them (dpi 120):

  residual_energy.csv  -> fig6_residual_energy.png   (paper Fig. 6)
  fig10.csv            -> fig10_psnr.png             (paper Fig. 10)
  speed_accuracy.csv   -> speed_accuracy.png         (+ speed_accuracy_<material>.png
                                                       when there are > 4 materials)
  stability.csv        -> stability.png
  model_order.csv      -> model_order.png

A CSV that is missing, empty or header-only is skipped with a printed note.
A malformed CSV (missing column, unparsable value) is reported with file,
line and column; the other charts are still written and the exit status is 1.
PSNR values may be `inf` (drawn at the 99 dB cap with an upward triangle) or
`nan` (point skipped).

Exit status: 0 all good (including skipped charts), 1 some CSV malformed or a
chart failed, 2 bad command line / REPORT_DIR not a directory.

Runs with /usr/bin/python3 (needs matplotlib and numpy; uses the Agg backend).
"""

import argparse
import csv
import math
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402

DPI = 120
PSNR_CAP = 99.0  # dB: where +inf PSNR is drawn
METHOD_ORDER = ["standard-pca", "saturated-pca", "ours"]
METHOD_LABEL = {
    "standard-pca": "standard PCA",
    "saturated-pca": "saturated PCA (paper)",
    "ours": "ours",
}
# (dark shade = highlight, light shade = rest)
METHOD_COLOURS = {
    "standard-pca": ("#1f4e99", "#8fb3e8"),
    "saturated-pca": ("#b35806", "#f6b26b"),
    "ours": ("#8b1a1a", "#e88a8a"),
}
PAPER_FIG10 = {  # method: (highlight dB, rest dB), Hullin et al. 2010 Fig. 10
    "standard-pca": (21.2, 29.0),
    "saturated-pca": (22.1, 45.1),
}


class StudyError(Exception):
    """A malformed CSV: the message names file, line and column."""


# --------------------------------------------------------------------------- CSV


def _parse_float(text):
    t = text.strip().lower()
    if t in ("inf", "+inf", "infinity", "+infinity"):
        return math.inf
    if t in ("-inf", "-infinity"):
        return -math.inf
    if t in ("nan", "-nan", "+nan", ""):
        return math.nan
    return float(t)  # raises ValueError


def _parse_int(text):
    v = float(text.strip())
    if not math.isfinite(v) or v != int(v):
        raise ValueError("not an integer")
    return int(v)


def _parse_bool(text):
    t = text.strip().lower()
    if t in ("1", "true", "yes"):
        return True
    if t in ("0", "false", "no"):
        return False
    raise ValueError("not 0/1")


def _parse_str(text):
    t = text.strip()
    if not t:
        raise ValueError("empty")
    return t


def _parse_label(text):
    """A value that is numeric or a label string: kept as the stripped string."""
    return _parse_str(text)


PARSERS = {
    "str": _parse_str,
    "float": _parse_float,
    "int": _parse_int,
    "bool": _parse_bool,
    "label": _parse_label,
}


def read_csv(report_dir, name, columns):
    """Read REPORT_DIR/name. columns: list of (column, type).

    Returns a list of dicts, or None (with a printed note) when the file is
    missing, empty or has a header only. Raises StudyError when malformed.
    Extra columns are ignored.
    """
    path = os.path.join(report_dir, name)
    if not os.path.isfile(path):
        print(f"note: {name} not found - chart skipped")
        return None
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        print(f"note: {name} is empty - chart skipped")
        return None
    header = [h.strip() for h in rows[0]]
    index = {}
    for col, _ in columns:
        if col not in header:
            raise StudyError(f"{path}: header lacks column '{col}' (header: {','.join(header)})")
        index[col] = header.index(col)
    if len(rows) == 1:
        print(f"note: {name} has a header but no data rows - chart skipped")
        return None
    out = []
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise StudyError(
                f"{path}: line {lineno}: {len(row)} fields, header has {len(header)}")
        rec = {}
        for col, typ in columns:
            cell = row[index[col]]
            try:
                rec[col] = PARSERS[typ](cell)
            except ValueError:
                raise StudyError(
                    f"{path}: line {lineno}: column '{col}': cannot read '{cell}' as {typ}"
                ) from None
        out.append(rec)
    return out


# --------------------------------------------------------------------------- helpers


def ordered(values, preferred=()):
    """Unique values: preferred ones first (in that order), the rest in first-seen order."""
    seen = []
    for v in values:
        if v not in seen:
            seen.append(v)
    return [p for p in preferred if p in seen] + [v for v in seen if v not in preferred]


def cap_psnr(v):
    """(value to draw, was_inf). nan stays nan."""
    if math.isinf(v):
        return (PSNR_CAP if v > 0 else 0.0), True
    return min(v, PSNR_CAP), False


def method_label(m):
    return METHOD_LABEL.get(m, m)


def method_colour(m, shade=0):
    if m in METHOD_COLOURS:
        return METHOD_COLOURS[m][shade]
    extra = plt.get_cmap("tab10")
    c = extra((hash(m) % 7) + 3)
    return c if shade == 0 else (*c[:3], 0.5)


def save(fig, report_dir, name):
    path = os.path.join(report_dir, name)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {path}")


def safe_name(s):
    return re.sub(r"[^A-Za-z0-9._-]+", "_", s)


# --------------------------------------------------------------------------- Fig. 6


def plot_residual_energy(report_dir):
    rows = read_csv(report_dir, "residual_energy.csv",
                    [("material", "str"), ("domain", "str"), ("n", "int"), ("residual", "float")])
    if rows is None:
        return
    n_max = 30
    materials = ordered(r["material"] for r in rows)
    domains = ordered((r["domain"] for r in rows), ["standard", "saturated"])
    styles = {"standard": "-", "saturated": "--"}
    cmap = plt.get_cmap("tab10")
    fig, ax = plt.subplots(figsize=(8.5, 5.0 + 0.15 * len(materials)))
    floor = 1e-12
    drawn = 0
    for mi, mat in enumerate(materials):
        for dom in domains:
            pts = sorted((r["n"], r["residual"]) for r in rows
                         if r["material"] == mat and r["domain"] == dom and r["n"] <= n_max
                         and math.isfinite(r["residual"]))
            if not pts:
                continue
            n = [p[0] for p in pts]
            res = [max(p[1], floor) for p in pts]
            ax.plot(n, res, linestyle=styles.get(dom, ":"), color=cmap(mi % 10),
                    marker="o", markersize=2.5, linewidth=1.6)
            drawn += 1
    if drawn == 0:
        plt.close(fig)
        print("note: residual_energy.csv has no finite rows with n <= 30 - chart skipped")
        return
    ax.axhline(1e-2, color="0.35", linewidth=0.9, linestyle=":")
    ax.axhline(1e-3, color="0.35", linewidth=0.9, linestyle=":")
    ax.text(n_max, 1e-2, " 1 %", va="center", ha="left", fontsize=8, color="0.3")
    ax.text(n_max, 1e-3, " 0.1 %", va="center", ha="left", fontsize=8, color="0.3")
    ax.set_yscale("log")
    ax.set_xlim(0, n_max)
    ax.set_xlabel("number of basis vectors n")
    ax.set_ylabel("residual energy fraction (log)")
    ax.set_title("Residual energy vs. number of PCA basis vectors (cf. paper Fig. 6)")
    ax.grid(True, which="major", alpha=0.3)
    handles = [Line2D([], [], color=cmap(i % 10), linewidth=2, label=m)
               for i, m in enumerate(materials)]
    handles += [Line2D([], [], color="k", linestyle=styles.get(d, ":"),
                       label=f"{d} domain") for d in domains]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.06, 1.0),
              fontsize=8, frameon=False)
    save(fig, report_dir, "fig6_residual_energy.png")


# --------------------------------------------------------------------------- Fig. 10


def plot_fig10(report_dir):
    rows = read_csv(report_dir, "fig10.csv",
                    [("material", "str"), ("method", "str"), ("k", "int"), ("n", "int"),
                     ("psnr_highlight_db", "float"), ("psnr_rest_db", "float"),
                     ("delta_e", "float"), ("residual", "float")])
    if rows is None:
        return
    materials = ordered(r["material"] for r in rows)
    # the published methods always get a slot so the reference group is complete
    methods = ordered([r["method"] for r in rows] + list(PAPER_FIG10), METHOD_ORDER)
    table = {}
    for r in rows:
        key = (r["material"], r["method"])
        if key in table:
            print(f"note: fig10.csv: several rows for {key[0]}/{key[1]} - using the first")
            continue
        table[key] = r

    groups = [(m, False) for m in materials] + [("paper Fig. 10", True)]
    bar_w = 0.8 / (2 * len(methods))
    fig, ax = plt.subplots(figsize=(max(7.0, 2.6 * len(groups) + 2.0), 5.2))
    top = 0.0
    for gi, (gname, is_paper) in enumerate(groups):
        for mi, meth in enumerate(methods):
            if is_paper:
                if meth not in PAPER_FIG10:
                    continue
                vals = PAPER_FIG10[meth]
                info = None
            else:
                r = table.get((gname, meth))
                if r is None:
                    continue
                vals = (r["psnr_highlight_db"], r["psnr_rest_db"])
                info = f"k={r['k']} n={r['n']}\nΔE={r['delta_e']:.2g}" \
                    if math.isfinite(r["delta_e"]) else f"k={r['k']} n={r['n']}"
            for qi, v in enumerate(vals):
                x = gi - 0.4 + (2 * mi + qi + 0.5) * bar_w
                if math.isnan(v):
                    ax.text(x, 0.5, "nan", rotation=90, ha="center", va="bottom", fontsize=7)
                    continue
                h, was_inf = cap_psnr(v)
                ax.bar(x, h, width=bar_w * 0.95, color=method_colour(meth, qi),
                       edgecolor="k" if is_paper else "none", linewidth=0.6,
                       hatch="//" if is_paper else None)
                ax.text(x, h + 0.5, f"inf (≥{PSNR_CAP:.0f})" if was_inf else f"{v:.1f}", ha="center",
                        va="bottom", fontsize=7, rotation=90)
                top = max(top, h)
            if info:
                x0 = gi - 0.4 + (2 * mi + 1) * bar_w
                ax.text(x0, -0.015, info, ha="center", va="top", fontsize=6.5,
                        color=method_colour(meth, 0),
                        transform=ax.get_xaxis_transform())
    ax.set_xticks(range(len(groups)))
    ax.set_xticklabels([g for g, _ in groups], fontsize=10)
    ax.tick_params(axis="x", length=0, pad=24)
    ax.set_ylim(0, top * 1.15 + 3)
    ax.set_ylabel("PSNR [dB] (higher is better)")
    ax.set_title("Reconstruction PSNR per material and method (cf. paper Fig. 10)")
    ax.grid(True, axis="y", alpha=0.3)
    handles = []
    for meth in methods:
        handles.append(Patch(color=method_colour(meth, 0), label=f"{method_label(meth)}: highlight"))
        handles.append(Patch(color=method_colour(meth, 1), label=f"{method_label(meth)}: rest"))
    handles.append(Patch(facecolor="white", edgecolor="k", hatch="//",
                         label="published values (Hullin et al. 2010)"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              frameon=False)
    save(fig, report_dir, "fig10_psnr.png")


# --------------------------------------------------------------------------- speed / accuracy

SA_METRICS = [
    ("psnr_rest_db", "rest PSNR [dB] (higher is better)", True),
    ("psnr_highlight_db", "highlight PSNR [dB] (higher is better)", True),
    ("delta_e", "mean CIEDE2000 ΔE (lower is better)", False),
]


def _k_of(label):
    m = re.search(r"k\s*=\s*(\d+)", label)
    return int(m.group(1)) if m else None


def pareto_front(points, maximise):
    """points: (hours, value). Returns the front, sorted by hours, as a list of points."""
    pts = sorted(p for p in points if math.isfinite(p[0]) and p[0] > 0 and not math.isnan(p[1]))
    front = []
    best = None
    for h, v in pts:
        if best is None or (v > best if maximise else v < best):
            front.append((h, v))
            best = v
    return front


def _sa_panel(ax, rows, metric, ylabel, maximise, title, show_legend_handles):
    """Draw one speed/accuracy panel; returns whether anything was drawn."""
    is_psnr = metric.startswith("psnr")

    def yval(v):
        if is_psnr:
            return cap_psnr(v)
        return v, False

    pts_all = []
    inf_pts = []
    for r in rows:
        if r["strategy"] == "oracle":
            continue
        y, was_inf = yval(r[metric])
        if math.isnan(y) or not (r["rig_hours"] > 0):
            continue
        pts_all.append((r["rig_hours"], y))
        if was_inf:
            inf_pts.append((r["rig_hours"], y))

    # oracle: vertical dotted line
    for r in rows:
        if r["strategy"] == "oracle" and r["rig_hours"] > 0:
            ax.axvline(r["rig_hours"], color="0.2", linestyle=":", linewidth=1.2)
            ax.annotate(f"oracle {r['rig_hours']:.3g} h", (r["rig_hours"], 1.0),
                        xycoords=("data", "axes fraction"), xytext=(2, -2),
                        textcoords="offset points", fontsize=7, rotation=90, va="top",
                        color="0.2")

    def sel(strategy):
        out = []
        for r in rows:
            if r["strategy"] != strategy:
                continue
            y, _ = yval(r[metric])
            if math.isnan(y) or not (r["rig_hours"] > 0):
                continue
            out.append((r, y))
        return out

    # full
    for r, y in sel("full"):
        ax.plot(r["rig_hours"], y, marker="s", color="#2c7fb8", markersize=8, linestyle="none")
    # random
    rnd = sel("random")
    if rnd:
        ax.plot([r["rig_hours"] for r, _ in rnd], [y for _, y in rnd], marker="x",
                color="0.55", linestyle="none", markersize=6)
    # paper: circles connected in k order
    pap = sel("paper")
    if pap:
        pap.sort(key=lambda t: (_k_of(t[0]["label"]) if _k_of(t[0]["label"]) is not None
                                else math.inf, t[0]["rig_hours"]))
        ax.plot([r["rig_hours"] for r, _ in pap], [y for _, y in pap], marker="o",
                color="#b35806", linestyle="-", linewidth=1.0, markersize=5)
        for r, y in pap:
            ax.annotate(r["label"], (r["rig_hours"], y), xytext=(3, 3),
                        textcoords="offset points", fontsize=6.5, color="#b35806")
    # paper-published: hollow black stars
    for r, y in sel("paper-published"):
        ax.plot(r["rig_hours"], y, marker="*", markerfacecolor="none", markeredgecolor="k",
                markersize=13, linestyle="none", markeredgewidth=1.1)
        ax.annotate(f"paper {r['label']}", (r["rig_hours"], y), xytext=(5, -9),
                    textcoords="offset points", fontsize=7)
    # ours: big red diamond
    for r, y in sel("ours"):
        ax.plot(r["rig_hours"], y, marker="D", color="red", markersize=10, linestyle="none",
                markeredgecolor="k", markeredgewidth=0.6, zorder=5)
        if r["label"]:
            ax.annotate(r["label"], (r["rig_hours"], y), xytext=(6, 4),
                        textcoords="offset points", fontsize=7, color="red")
    # non-ok status
    for r in rows:
        if r["strategy"] == "oracle" or r["status"].lower() in ("ok", "-", "stable"):
            continue
        y, _ = yval(r[metric])
        if math.isnan(y) or not (r["rig_hours"] > 0):
            continue
        ax.annotate(r["status"], (r["rig_hours"], y), xytext=(0, -11),
                    textcoords="offset points", fontsize=6, color="purple", ha="center")
    # inf markers
    for h, y in inf_pts:
        ax.plot(h, y, marker="^", color="k", markersize=4, linestyle="none")

    front = pareto_front(pts_all, maximise)
    if len(front) >= 1:
        fx = [p[0] for p in front]
        fy = [p[1] for p in front]
        ax.step(fx, fy, where="post", color="green", alpha=0.6, linewidth=2.0, zorder=1)

    ax.set_xscale("log")
    ax.set_xlabel("rig time [h] (log)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    if is_psnr and inf_pts:
        ax.axhline(PSNR_CAP, color="0.6", linewidth=0.6)
    return bool(pts_all)


def _sa_legend_handles():
    return [
        Line2D([], [], marker="s", color="#2c7fb8", linestyle="none", markersize=8,
               label="full (all pairs)"),
        Line2D([], [], marker="o", color="#b35806", linestyle="-", label="paper design, by k"),
        Line2D([], [], marker="D", color="red", markeredgecolor="k", linestyle="none",
               markersize=9, label="ours"),
        Line2D([], [], marker="x", color="0.55", linestyle="none", label="random subsets"),
        Line2D([], [], marker="*", markerfacecolor="none", markeredgecolor="k",
               linestyle="none", markersize=12,
               label="paper's published time\n(our accuracy for it)"),
        Line2D([], [], color="0.2", linestyle=":", label="oracle minimum time"),
        Line2D([], [], color="green", alpha=0.6, linewidth=2, label="Pareto front"),
        Line2D([], [], marker="^", color="k", linestyle="none", markersize=4,
               label=f"PSNR = inf (drawn at {PSNR_CAP:.0f} dB)"),
    ]


def plot_speed_accuracy(report_dir):
    rows = read_csv(report_dir, "speed_accuracy.csv",
                    [("material", "str"), ("strategy", "str"), ("label", "str"),
                     ("rig_hours", "float"), ("exposure_hours", "float"),
                     ("psnr_highlight_db", "float"), ("psnr_rest_db", "float"),
                     ("delta_e", "float"), ("residual", "float"), ("status", "str")])
    if rows is None:
        return
    materials = ordered(r["material"] for r in rows)
    by_mat = {m: [r for r in rows if r["material"] == m] for m in materials}

    def full_figure(mats, name):
        fig, axes = plt.subplots(len(mats), 3, figsize=(16, 4.3 * len(mats)), squeeze=False)
        for i, mat in enumerate(mats):
            for j, (metric, ylabel, maximise) in enumerate(SA_METRICS):
                _sa_panel(axes[i][j], by_mat[mat], metric, ylabel, maximise,
                          f"{mat}: {ylabel.split(' [')[0].split(' (')[0]}", False)
        fig.suptitle("Speed vs. accuracy: rig time against reconstruction quality",
                     fontsize=12)
        fig.legend(handles=_sa_legend_handles(), loc="upper center", ncol=4, fontsize=8,
                   bbox_to_anchor=(0.5, 0.0), frameon=False)
        fig.tight_layout(rect=(0, 0.0, 1, 0.97))
        save(fig, report_dir, name)

    if len(materials) <= 4:
        full_figure(materials, "speed_accuracy.png")
        return
    for mat in materials:
        full_figure([mat], f"speed_accuracy_{safe_name(mat)}.png")
    ncol = 3 if len(materials) > 4 else len(materials)
    nrow = math.ceil(len(materials) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.3 * ncol, 4.0 * nrow), squeeze=False)
    metric, ylabel, maximise = SA_METRICS[0]
    for i, mat in enumerate(materials):
        _sa_panel(axes[i // ncol][i % ncol], by_mat[mat], metric, ylabel, maximise, mat, False)
    for i in range(len(materials), nrow * ncol):
        axes[i // ncol][i % ncol].axis("off")
    fig.suptitle("Speed vs. accuracy (rest PSNR); per-material details in "
                 "speed_accuracy_<material>.png", fontsize=11)
    fig.legend(handles=_sa_legend_handles(), loc="upper center", ncol=4, fontsize=8,
               bbox_to_anchor=(0.5, 0.0), frameon=False)
    fig.tight_layout(rect=(0, 0.0, 1, 0.97))
    save(fig, report_dir, "speed_accuracy.png")


# --------------------------------------------------------------------------- stability


def _try_float(s):
    try:
        v = float(s)
        return v if math.isfinite(v) else None
    except ValueError:
        return None


def plot_stability(report_dir):
    rows = read_csv(report_dir, "stability.csv",
                    [("sweep", "str"), ("value", "label"), ("method", "str"),
                     ("psnr_highlight_db", "float"), ("psnr_rest_db", "float"),
                     ("delta_e", "float"), ("cond", "float"), ("flagged", "bool"),
                     ("recovered", "bool"), ("rig_hours", "float")])
    if rows is None:
        return
    sweeps = ordered(r["sweep"] for r in rows)
    ncol = min(3, len(sweeps))
    nrow = math.ceil(len(sweeps) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.2 * ncol, 4.2 * nrow), squeeze=False)
    any_inf = False
    for si, sweep in enumerate(sweeps):
        ax = axes[si // ncol][si % ncol]
        srows = [r for r in rows if r["sweep"] == sweep]
        labels = ordered(r["value"] for r in srows)
        nums = [_try_float(v) for v in labels]
        numeric = all(v is not None for v in nums)
        if numeric:
            xmap = dict(zip(labels, nums))
            pos = [v for v in nums if v > 0]
            logx = len(pos) == len(nums) and max(pos) / min(pos) > 10.0
        else:
            xmap = {lab: i for i, lab in enumerate(labels)}
            logx = False
        methods = ordered((r["method"] for r in srows), METHOD_ORDER)
        for meth in methods:
            mrows = sorted((r for r in srows if r["method"] == meth),
                           key=lambda r: xmap[r["value"]])
            col = method_colour(meth, 0)
            for metric, ls in (("psnr_rest_db", "-"), ("psnr_highlight_db", "--")):
                xs, ys = [], []
                for r in mrows:
                    y, was_inf = cap_psnr(r[metric])
                    if math.isnan(y):
                        continue
                    xs.append(xmap[r["value"]])
                    ys.append(y)
                    if was_inf:
                        any_inf = True
                        ax.plot(xmap[r["value"]], y, marker="^", color=col, markersize=5)
                ax.plot(xs, ys, linestyle=ls, color=col, marker="o" if ls == "-" else ".",
                        markersize=4, linewidth=1.5)
            if meth == "ours":
                for r in mrows:
                    y, _ = cap_psnr(r["psnr_rest_db"])
                    if math.isnan(y):
                        continue
                    x = xmap[r["value"]]
                    if r["recovered"]:
                        ax.plot(x, y, marker="o", markersize=12, markerfacecolor=col,
                                markeredgecolor="k", alpha=0.45, linestyle="none", zorder=4)
                    if r["flagged"]:
                        ax.plot(x, y, marker="o", markersize=13, markerfacecolor="none",
                                markeredgecolor="k", markeredgewidth=1.3, linestyle="none",
                                zorder=5)
        # condition number of the paper's design
        crows = sorted(((xmap[r["value"]], r["cond"]) for r in srows
                        if r["method"] == "saturated-pca" and math.isfinite(r["cond"])
                        and r["cond"] > 0), key=lambda t: t[0])
        if crows:
            ax2 = ax.twinx()
            ax2.plot([c[0] for c in crows], [c[1] for c in crows], color="0.5",
                     linewidth=0.8, marker="+", markersize=4)
            ax2.set_yscale("log")
            ax2.set_ylabel("cond (paper design, log)", color="0.45", fontsize=8)
            ax2.tick_params(axis="y", colors="0.45", labelsize=7)
        if logx:
            ax.set_xscale("log")
        if not numeric:
            ax.set_xticks(range(len(labels)))
            ax.set_xticklabels(labels, rotation=30 if max(len(s) for s in labels) > 6 else 0,
                               ha="right" if max(len(s) for s in labels) > 6 else "center",
                               fontsize=8)
            ax.set_xlim(-0.5, len(labels) - 0.5)
        ax.set_xlabel(sweep + (" (log)" if logx else ""))
        ax.set_ylabel("PSNR [dB]")
        ax.set_title(f"sweep: {sweep}", fontsize=10)
        ax.grid(True, alpha=0.25)
    for i in range(len(sweeps), nrow * ncol):
        axes[i // ncol][i % ncol].axis("off")
    all_methods = ordered((r["method"] for r in rows), METHOD_ORDER)
    handles = [Line2D([], [], color=method_colour(m, 0), linewidth=2, label=method_label(m))
               for m in all_methods]
    handles += [
        Line2D([], [], color="k", linestyle="-", label="rest PSNR"),
        Line2D([], [], color="k", linestyle="--", label="highlight PSNR"),
        Line2D([], [], marker="o", markersize=11, markerfacecolor="none",
               markeredgecolor="k", linestyle="none", label="ours: instability flagged"),
        Line2D([], [], marker="o", markersize=11, markerfacecolor=method_colour("ours", 0),
               alpha=0.45, markeredgecolor="k", linestyle="none",
               label="ours: measured more, recovered"),
        Line2D([], [], color="0.5", linewidth=0.8, marker="+",
               label="cond of paper design (right axis)"),
    ]
    if any_inf:
        handles.append(Line2D([], [], marker="^", color="k", linestyle="none",
                              label=f"PSNR = inf (drawn at {PSNR_CAP:.0f} dB)"))
    fig.suptitle("Stability sweeps: reconstruction PSNR under perturbations", fontsize=12)
    fig.legend(handles=handles, loc="upper center", ncol=5, fontsize=8,
               bbox_to_anchor=(0.5, 0.0), frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    save(fig, report_dir, "stability.png")


# --------------------------------------------------------------------------- model order


def plot_model_order(report_dir):
    rows = read_csv(report_dir, "model_order.csv",
                    [("material", "str"), ("heldout_deg", "float"), ("n", "int"),
                     ("k", "int"), ("psnr_highlight_db", "float"), ("psnr_rest_db", "float"),
                     ("residual", "float"), ("rig_hours_est", "float"),
                     ("meets_target", "bool"), ("chosen", "bool")])
    if rows is None:
        return
    materials = ordered(r["material"] for r in rows)
    # size cells so that annotations stay legible
    n_all = sorted({r["n"] for r in rows})
    k_all = sorted({r["k"] for r in rows})
    panel_w = min(10.0, max(5.0, 0.55 * len(k_all) + 2.5))
    panel_h = min(9.0, max(3.8, 0.42 * len(n_all) + 1.8))
    ncol = min(len(materials), 3 if panel_w <= 6.5 else 2)
    nrow = math.ceil(len(materials) / ncol)
    fig_w = panel_w * ncol
    fig_h = panel_h * nrow + 0.6
    fig, axes = plt.subplots(nrow, ncol, figsize=(fig_w, fig_h), squeeze=False)
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("0.85")
    for mi, mat in enumerate(materials):
        ax = axes[mi // ncol][mi % ncol]
        mrows = [r for r in rows if r["material"] == mat]
        ns = sorted({r["n"] for r in mrows})
        ks = sorted({r["k"] for r in mrows})
        grid = np.full((len(ns), len(ks)), np.nan)
        meets = np.zeros((len(ns), len(ks)), dtype=bool)
        have = np.zeros((len(ns), len(ks)), dtype=bool)
        hours = np.full((len(ns), len(ks)), np.nan)
        chosen = set()
        worst = {}
        meet_all = {}
        for r in mrows:
            key = (ns.index(r["n"]), ks.index(r["k"]))
            v, _ = cap_psnr(r["psnr_rest_db"])
            if not math.isnan(v):
                worst[key] = min(worst.get(key, math.inf), v)
            meet_all[key] = meet_all.get(key, True) and r["meets_target"]
            if math.isfinite(r["rig_hours_est"]):
                hours[key] = max(r["rig_hours_est"], 0 if math.isnan(hours[key]) else hours[key])
            if r["chosen"]:
                chosen.add(key)
        # rig hours normally depend on k only: then show them under the k ticks
        col_hours = []
        for j in range(len(ks)):
            col = hours[:, j][np.isfinite(hours[:, j])]
            col_hours.append(col[0] if col.size and np.allclose(col, col[0], rtol=1e-2)
                             else None)
        hours_per_k = all(h is not None for h in col_hours)
        for key, v in worst.items():
            grid[key] = v
        for key, m in meet_all.items():
            meets[key] = m
            have[key] = True
        im = ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, origin="lower", aspect="auto")
        cb = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
        cb.set_label("worst rest PSNR over held-out angles [dB]", fontsize=8)
        finite = grid[np.isfinite(grid)]
        mid = (finite.min() + finite.max()) / 2 if finite.size else 0
        for i in range(len(ns)):
            for j in range(len(ks)):
                if not have[i, j]:
                    continue
                v = grid[i, j]
                txt = "–" if math.isnan(v) else f"{v:.0f}"
                if not hours_per_k and math.isfinite(hours[i, j]):
                    txt += f"\n{hours[i, j]:.2g} h"
                ax.text(j, i, txt, ha="center", va="center", fontsize=6.5,
                        color="white" if (not math.isnan(v) and v < mid) else "black")
                if meets[i, j]:
                    ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False,
                                           hatch="///", edgecolor="white", linewidth=0,
                                           alpha=0.55))
                    ax.plot(j + 0.32, i + 0.3, marker="o", color="white", markersize=3.5,
                            markeredgecolor="k", markeredgewidth=0.5)
        for (i, j) in chosen:
            ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="red",
                                   linewidth=2.5))
        ax.set_xticks(range(len(ks)))
        if hours_per_k:
            ax.set_xticklabels([f"{k}\n{h:.2g} h" for k, h in zip(ks, col_hours)], fontsize=7)
            ax.set_xlabel("k (measured pairs) / estimated rig hours")
        else:
            ax.set_xticklabels([str(k) for k in ks], fontsize=8)
            ax.set_xlabel("k (measured pairs)")
        ax.set_yticks(range(len(ns)))
        ax.set_yticklabels([str(n) for n in ns], fontsize=8)
        ax.set_ylabel("n (basis vectors)")
        ax.set_title(f"{mat}", fontsize=10)
    for i in range(len(materials), nrow * ncol):
        axes[i // ncol][i % ncol].axis("off")
    handles = [
        Patch(facecolor="0.5", edgecolor="white", hatch="///",
              label="meets target at all held-out angles (hatched, dot)"),
        Patch(facecolor="none", edgecolor="red", linewidth=2, label="chosen (n, k)"),
        Patch(facecolor="0.85", label="no finite PSNR"),
    ]
    fig.suptitle("Model order: worst rest PSNR [dB] over held-out angles per (n, k)",
                 fontsize=11)
    fig.legend(handles=handles, loc="upper center", ncol=3, fontsize=8,
               bbox_to_anchor=(0.5, 0.0), frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    save(fig, report_dir, "model_order.png")


# --------------------------------------------------------------------------- main

CHARTS = [
    ("residual_energy.csv", plot_residual_energy),
    ("fig10.csv", plot_fig10),
    ("speed_accuracy.csv", plot_speed_accuracy),
    ("stability.csv", plot_stability),
    ("model_order.csv", plot_model_order),
]


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="plot_study.py",
        description=__doc__.split("\n\n", 1)[0] + "\n\n" + __doc__.split("\n\n", 2)[2],
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("report_dir", metavar="REPORT_DIR",
                        help="folder with the brrdf-study CSVs; PNGs are written here")
    args = parser.parse_args(argv)
    if not os.path.isdir(args.report_dir):
        print(f"error: REPORT_DIR '{args.report_dir}' is not a directory", file=sys.stderr)
        return 2
    failed = 0
    for csv_name, fn in CHARTS:
        try:
            fn(args.report_dir)
        except StudyError as e:
            print(f"error: {e}", file=sys.stderr)
            failed += 1
        except Exception as e:  # a chart bug must not hide the other charts
            print(f"error: while plotting {csv_name}: {type(e).__name__}: {e}", file=sys.stderr)
            failed += 1
        finally:
            plt.close("all")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
