#!/usr/bin/python3
"""report_figures.py — the figures of a `brrdfctl report` folder, drawn with matplotlib.

    /usr/bin/python3 report_figures.py FOLDER [FIGURES.json]

brrdfctl report computes every number (client/src/report.cpp) and writes FOLDER/figures.json;
this script only draws it (or the named file in FOLDER: a comparison sheet's chart, brrdfctl
render --sheet): for each figure NAME it writes NAME.png (150 dpi, for the page) and
NAME.pdf and NAME.svg (vector, for a paper), with axes, ticks, labels, units and colour bars.
It never computes a result, so what the page shows is what report.json states.

figures.json: {"figures": [FIGURE, ...]}; every FIGURE has "name", "kind", "title" and
"panels" (a list), and a kind of its own (docs/report.md lists them):
  matrix   reradiation matrices: "ex_nm", "em_nm" (cell centres), per panel "values"
           [row][col] (null: no data, "nan" rows never), "exists" [row][col] (0: no such pair),
           "outlined" [[row, col], ...]; figure "scale": "log" (vmax, decades), "linear" (vmin,
           vmax) or "diverging" (amplitude); "units"
  slice    θh × θd panels: "theta_h_edges_deg", "theta_d_edges_deg", per panel "values"
           [iθh][iθd] (null: empty) or "states" (0 empty, 1 measured, 2 filled, 3 reconstructed);
           "vmax", "decades", "units"
  lines    per panel "xlabel", "ylabel", "log_y", "series": [{"label", "x", "y", "style"}]
  bars     per panel "ylabel", "categories", "groups": [{"label", "values"}] (null: none)
  images   per panel "file" (a PNG in FOLDER) and "label"
  scatter  per panel "xlabel", "ylabel", "log_x", "log_y", "hline", "floor" (values below drawn
           at it, unlabelled), "series": [{"label", "x", "y", "names", "chosen"}]
"""
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import colors  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402
import numpy as np  # noqa: E402

FORMATS = ("png", "pdf", "svg")
STATE_COLOURS = ["#282828", "#f0c83c", "#466ebe", "#c850a0"]
STATE_NAMES = ["empty", "measured", "filled", "reconstructed"]
NO_DATA = "#9a9a9a"
NO_PAIR = "#1c1c1c"


def as_array(rows):
    """[[v or None]] → float array with NaN for None."""
    return np.array([[np.nan if v is None else float(v) for v in row] for row in rows], dtype=float)


def edges(centres):
    """Cell edges around sorted centres (half-way between neighbours)."""
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 5.0, c[0] + 5.0])
    mid = (c[1:] + c[:-1]) / 2.0
    return np.concatenate(([c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]))


def grid(n_panels, width_each=4.6, height=4.2, extra_width=0.0):
    fig, axes = plt.subplots(1, n_panels, figsize=(width_each * n_panels + extra_width, height), squeeze=False,
                             constrained_layout=True)
    return fig, list(axes[0])


def draw_matrix(spec):
    ex, em = spec["ex_nm"], spec["em_nm"]
    xe, ye = edges(em), edges(ex)
    fig, axes = grid(len(spec["panels"]), extra_width=1.0)
    scale = spec.get("scale")
    diverging = scale in ("diverging", "linear")  # values drawn as they are (no log floor)
    if scale == "diverging":
        amp = float(spec["amplitude"]) or 1.0
        norm = colors.Normalize(vmin=-amp, vmax=amp)
        cmap = plt.get_cmap("RdBu_r")
    elif scale == "linear":
        norm = colors.Normalize(vmin=float(spec["vmin"]), vmax=float(spec["vmax"]))
        cmap = plt.get_cmap("viridis")
    else:
        vmax = float(spec["vmax"]) or 1.0
        norm = colors.LogNorm(vmin=vmax * 10.0 ** (-float(spec["decades"])), vmax=vmax)
        cmap = plt.get_cmap("viridis")
    mesh = None
    for ax, panel in zip(axes, spec["panels"]):
        values = as_array(panel["values"])
        exists = np.asarray(panel["exists"], dtype=bool)
        ax.set_facecolor(NO_PAIR)
        shown = values.copy()
        if not diverging:
            shown = np.where(shown > 0, np.maximum(shown, norm.vmin), norm.vmin)
            shown[np.isnan(values)] = np.nan
        masked = np.ma.masked_invalid(np.where(exists, shown, np.nan))
        mesh = ax.pcolormesh(xe, ye, masked, cmap=cmap, norm=norm, shading="flat")
        for r in range(values.shape[0]):
            for c in range(values.shape[1]):
                if exists[r, c] and np.isnan(values[r, c]):
                    ax.add_patch(Rectangle((xe[c], ye[r]), xe[c + 1] - xe[c], ye[r + 1] - ye[r],
                                           facecolor=NO_DATA, edgecolor="#555555", hatch="xx", linewidth=0.3))
        for r, c in panel.get("outlined", []):
            ax.add_patch(Rectangle((xe[c], ye[r]), xe[c + 1] - xe[c], ye[r + 1] - ye[r],
                                   fill=False, edgecolor="black", linewidth=1.6))
        lo, hi = min(xe[0], ye[0]), max(xe[-1], ye[-1])
        ax.plot([lo, hi], [lo, hi], color="white", linewidth=0.6, linestyle=":")
        ax.set_xlim(xe[0], xe[-1])
        ax.set_ylim(ye[-1], ye[0])
        ax.set_xlabel("emission λo (nm)")
        ax.set_ylabel("excitation λi (nm)")
        ax.set_title(panel["label"], fontsize=10)
        ax.set_aspect("equal")
    bar = fig.colorbar(mesh, ax=axes, shrink=0.85)
    bar.set_label(spec["units"])
    handles = [Patch(facecolor=NO_DATA, edgecolor="#555555", hatch="xx", label="pair without data here"),
               Patch(facecolor=NO_PAIR, label="no such pair")]
    if any(p.get("outlined") for p in spec["panels"]):
        handles.append(Patch(fill=False, edgecolor="black", label="selected pair"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, -0.06))
    return fig


def draw_slice(spec):
    he, de = spec["theta_h_edges_deg"], spec["theta_d_edges_deg"]
    fig, axes = grid(len(spec["panels"]), width_each=4.0, height=4.0, extra_width=1.0)
    vmax = float(spec["vmax"]) or 1.0
    norm = colors.LogNorm(vmin=vmax * 10.0 ** (-float(spec["decades"])), vmax=vmax)
    mesh = None
    for ax, panel in zip(axes, spec["panels"]):
        ax.set_facecolor(NO_DATA)
        if "states" in panel:
            states = np.asarray(panel["states"], dtype=int)
            cmap = colors.ListedColormap(STATE_COLOURS)
            ax.pcolormesh(de, he, states, cmap=cmap, norm=colors.BoundaryNorm([-0.5, 0.5, 1.5, 2.5, 3.5], 4),
                          shading="flat")
            ax.legend(handles=[Patch(facecolor=STATE_COLOURS[k], label=STATE_NAMES[k]) for k in range(4)],
                      loc="upper right", fontsize=7, framealpha=0.85)
        else:
            values = as_array(panel["values"])
            shown = np.where(values > 0, np.maximum(values, norm.vmin), norm.vmin)
            shown[np.isnan(values)] = np.nan
            mesh = ax.pcolormesh(de, he, np.ma.masked_invalid(shown), cmap="viridis", norm=norm, shading="flat")
        ax.set_xlim(de[0], de[-1])
        ax.set_ylim(he[-1], he[0])
        ax.set_xlabel("θd (°)")
        ax.set_ylabel("θh (°)")
        ax.set_title(panel["label"], fontsize=10)
    if mesh is not None:
        bar = fig.colorbar(mesh, ax=axes, shrink=0.85)
        bar.set_label(spec["units"])
    return fig


def draw_lines(spec):
    fig, axes = grid(len(spec["panels"]), width_each=5.2, height=3.8)
    for ax, panel in zip(axes, spec["panels"]):
        drawn = 0
        for k, series in enumerate(panel["series"]):
            x = np.asarray(series["x"], dtype=float)
            y = np.asarray([np.nan if v is None else v for v in series["y"]], dtype=float)
            if panel.get("log_y"):
                y = np.where(y > 0, y, np.nan)
            if not np.isfinite(y).any():
                continue
            style = series.get("style", "-o")
            colour = series.get("colour", "C%d" % (k % 10))
            ax.plot(x, y, style, color=colour, label=series["label"], markersize=3.5, linewidth=1.2)
            drawn += 1
        if panel.get("log_y") and drawn:
            ax.set_yscale("log")
        ax.set_xlabel(panel["xlabel"])
        ax.set_ylabel(panel["ylabel"])
        ax.set_title(panel.get("label", ""), fontsize=10)
        ax.grid(True, alpha=0.3)
        if drawn:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, panel.get("empty", "no data"), ha="center", va="center", transform=ax.transAxes)
    return fig


def draw_bars(spec):
    fig, axes = grid(len(spec["panels"]), width_each=6.0, height=3.8)
    for ax, panel in zip(axes, spec["panels"]):
        cats = panel["categories"]
        groups = panel["groups"]
        width = 0.8 / max(1, len(groups))
        for g, group in enumerate(groups):
            xs = np.arange(len(cats)) + (g - (len(groups) - 1) / 2.0) * width
            vals = [np.nan if v is None else float(v) for v in group["values"]]
            bars = ax.bar(xs, [0 if math.isnan(v) else v for v in vals], width, label=group["label"],
                          color=group.get("colour", "C%d" % g))
            for b, v in zip(bars, vals):
                ax.annotate("—" if math.isnan(v) else "%.3g" % v, (b.get_x() + b.get_width() / 2, b.get_height()),
                            ha="center", va="bottom", fontsize=7)
        ax.set_xticks(np.arange(len(cats)))
        ax.set_xticklabels(cats, fontsize=8)
        ax.set_ylabel(panel["ylabel"])
        ax.set_title(panel.get("label", ""), fontsize=10)
        ax.grid(True, axis="y", alpha=0.3)
        if len(groups) > 1:
            top = max([v for g in groups for v in g["values"] if v is not None] + [0.0]) or 1.0
            ax.set_ylim(top=top * 1.25)  # room above the bars for the legend and the values
            ax.legend(fontsize=7, loc="upper right")
    return fig


def draw_images(spec, folder):
    panels = spec["panels"]
    fig, axes = grid(len(panels), width_each=2.6, height=2.9)
    for ax, panel in zip(axes, panels):
        ax.imshow(plt.imread(os.path.join(folder, panel["file"])), interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(panel["label"], fontsize=9)
    return fig


def draw_scatter(spec):
    fig, axes = grid(len(spec["panels"]), width_each=6.4, height=4.2)
    markers = "osD^v<>"
    for ax, panel in zip(axes, spec["panels"]):
        for k, series in enumerate(panel["series"]):
            x = np.asarray(series["x"], dtype=float)
            y = np.asarray(series["y"], dtype=float)
            if panel.get("floor") is not None:
                y = np.maximum(y, float(panel["floor"]))
            colour = "C%d" % (k % 10)
            ax.plot(x, y, markers[k % len(markers)], color=colour, label=series["label"], markersize=5,
                    linestyle="none")
            chosen = series.get("chosen")
            if chosen is not None and 0 <= chosen < len(x):
                ax.plot([x[chosen]], [y[chosen]], "o", markersize=13, markerfacecolor="none", color=colour)
            floor = panel.get("floor")
            for j, (xi, yi, name) in enumerate(zip(x, y, series.get("names", []))):
                # Points at the floor pile up: name only those above it, and the choice.
                if floor is None or yi > 1.5 * floor or j == chosen:
                    ax.annotate(name, (xi, yi), fontsize=6, xytext=(3, 2), textcoords="offset points", color=colour)
        if panel.get("hline") is not None:
            ax.axhline(panel["hline"], color="black", linestyle="--", linewidth=0.8)
        if panel.get("log_x"):
            ax.set_xscale("log")
        if panel.get("log_y"):
            ax.set_yscale("log")
        ax.set_xlabel(panel["xlabel"])
        ax.set_ylabel(panel["ylabel"])
        ax.set_title(panel.get("label", ""), fontsize=10)
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(fontsize=7)
    return fig


def draw(spec, folder):
    kind = spec["kind"]
    if kind == "matrix":
        fig = draw_matrix(spec)
    elif kind == "slice":
        fig = draw_slice(spec)
    elif kind == "lines":
        fig = draw_lines(spec)
    elif kind == "bars":
        fig = draw_bars(spec)
    elif kind == "images":
        fig = draw_images(spec, folder)
    elif kind == "scatter":
        fig = draw_scatter(spec)
    else:
        raise ValueError("figure %s: unknown kind %r" % (spec.get("name"), kind))
    fig.suptitle(spec["title"], fontsize=11)
    written = []
    for fmt in FORMATS:
        path = os.path.join(folder, "%s.%s" % (spec["name"], fmt))
        # No creation date in the files: the same data draws the same bytes (figures kept in git).
        metadata = {"svg": {"Date": None}, "pdf": {"CreationDate": None, "ModDate": None}}.get(fmt)
        fig.savefig(path, dpi=150, bbox_inches="tight", metadata=metadata)
        written.append(path)
    plt.close(fig)
    return written


def main(argv):
    if len(argv) not in (2, 3):
        sys.stderr.write("usage: report_figures.py FOLDER [FIGURES.json] (a brrdfctl report folder with figures.json)\n")
        return 2
    folder = argv[1]
    source = os.path.join(folder, argv[2] if len(argv) == 3 else "figures.json")
    try:
        with open(source, encoding="utf-8") as f:
            figures = json.load(f)["figures"]
    except (OSError, ValueError, KeyError) as e:
        sys.stderr.write("report_figures: cannot read %s: %s\n" % (source, e))
        return 1
    # SVG text as text (searchable, editable in a paper's figure), PDF fonts embedded as Type 42.
    plt.rcParams.update({"svg.fonttype": "none", "pdf.fonttype": 42, "font.size": 9, "svg.hashsalt": "brrdf"})
    for spec in figures:
        try:
            for path in draw(spec, folder):
                print(path)
        except Exception as e:  # name the figure: the page says which one is missing and why
            sys.stderr.write("report_figures: figure %s: %s: %s\n" % (spec.get("name"), type(e).__name__, e))
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
