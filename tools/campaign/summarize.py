#!/usr/bin/python3
"""summarize.py — the last step of deploy/run-campaign.sh: summary.json, index.md, the headline.

Reads what the script left in DIR (captures/<key>.{estimate,run,session}.json, <key>.ndjson,
<key>.sim-before.txt / .sim-after.txt, scores.json from brrdf-campaign, reports/<key>.json,
failures.txt) and writes DIR/summary.json and DIR/index.md (definitions: docs/campaign.md).
"""
import argparse
import json
import math
import os
import sys

KEYS = ["full", "paper", "paper_metered", "ours"]
TITLES = {
    "full": "FULL (every pair at every angle)",
    "paper": "PCA_STEERED k = 5 (the paper)",
    "paper_metered": "PCA_STEERED_METERED k = 5",
    "ours": "OURS",
}


def load(path, default=None):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return default


def sim_status(path):
    """The control socket's status line as a dict of numbers (None if absent)."""
    try:
        line = open(path).read().strip()
    except OSError:
        return None
    if not line.startswith("ok "):
        return None
    out = {}
    for word in line[3:].split():
        if "=" in word:
            k, v = word.split("=", 1)
            try:
                out[k] = float(v) if k != "alarm" else v
            except ValueError:
                out[k] = v
    return out


def num(x):
    """Protobuf JSON prints 64-bit integers as strings."""
    if x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return int(v) if v.is_integer() else v


def finite(x):
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def eta_check(ndjson_path, final_rig_s):
    """The ETA the daemon gave (rig time spent + eta_s) when 10/25/50/75 % of the final rig time
    was spent, against the final rig time."""
    if not finite(final_rig_s) or final_rig_s <= 0:
        return []
    marks = [0.10, 0.25, 0.50, 0.75]
    out = []
    try:
        lines = open(ndjson_path).read().splitlines()
    except OSError:
        return []
    for line in lines:
        if not line.startswith('{"progress"'):
            continue
        p = json.loads(line)["progress"]
        spent, eta = num(p.get("rig_time_spent_s")), num(p.get("eta_s"))
        if spent is None or eta is None:
            continue
        while marks and spent >= marks[0] * final_rig_s:
            predicted = spent + eta
            out.append({"at_fraction": marks[0], "predicted_total_rig_time_s": round(predicted, 3),
                        "predicted_over_actual": round(predicted / final_rig_s, 4)})
            marks.pop(0)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", required=True)
    ap.add_argument("--material", required=True)
    ap.add_argument("--label", required=True)
    ap.add_argument("--resolution", required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--rss-kb", type=float, default=0)
    ap.add_argument("--quick", type=int, default=0)
    ap.add_argument("--camera-address", default="")
    ap.add_argument("--netns", default="0")
    ap.add_argument("--plan", default="")
    ap.add_argument("--commit", default="unknown")
    ap.add_argument("--modified", default="")
    a = ap.parse_args()
    d = a.dir
    cap = os.path.join(d, "captures")
    scores = (load(os.path.join(d, "scores.json"), {}) or {}).get("sessions", {})
    try:
        failures = [l for l in open(os.path.join(d, "failures.txt")).read().splitlines() if l.strip()]
    except OSError:
        failures = []

    strategies = {}
    total_wall = total_render = total_wait = 0.0
    total_frames_rendered = 0
    for key in KEYS:
        est = load(os.path.join(cap, key + ".estimate.json"))
        run = load(os.path.join(cap, key + ".run.json"))
        if run is None:
            if key == "full" and est is not None:
                e = est["estimate"]
                strategies[key] = {
                    "estimated": True,
                    "rig_time_s": num(e["rig_time_s"]), "estimated_rig_time_s": num(e["rig_time_s"]),
                    "frames": num(e["frames"]), "bytes": num(e["bytes"]), "steps": num(e["steps"]),
                    "wall_s": None, "rest_psnr_db": None, "highlight_psnr_db": None,
                    "delta_e00": None, "rel_rmse": None, "decisions": [],
                    "estimated_frames": num(e["frames"]), "estimated_bytes": num(e["bytes"]),
                    "note": "not captured: the plan's estimate (run with --measure-full to measure it)",
                }
            continue
        session = load(os.path.join(cap, key + ".session.json"), {}) or {}
        sc_all = scores.get(key, {})
        sc = dict(sc_all.get("sampled_truth", {}))      # the primary figures (docs/campaign.md)
        centre = sc_all.get("bin_centre_truth", {})     # as `brrdfctl report` compares
        for k in ("frames", "bytes", "steps", "file_rig_time_s"):
            if k in sc_all:
                sc[k] = sc_all[k]
        before = sim_status(os.path.join(cap, key + ".sim-before.txt")) or {}
        after = sim_status(os.path.join(cap, key + ".sim-after.txt")) or {}

        def delta(field):
            if field in before and field in after:
                return after[field] - before[field]
            return None

        wall = run["wall_s"]
        render = delta("render_wall_s")
        wait = delta("delivery_wait_wall_s")
        progress = session.get("progress", {})
        rig = num(progress.get("rig_time_spent_s"))
        estimate = session.get("estimate") or (est or {}).get("estimate", {})
        entry = {
            "estimated": False,
            "state": session.get("state", "unknown"),
            "state_reason": session.get("state_reason", ""),
            "session_id": run.get("session_id", ""),
            "exit_code": run["exit_code"],
            "rig_time_s": rig,
            "estimated_rig_time_s": num(estimate.get("rig_time_s")),
            "frames": sc.get("frames"),
            "bytes": sc.get("bytes"),
            "steps": sc.get("steps", num(progress.get("steps_done"))),
            "wall_s": round(wall, 3),
            "rest_psnr_db": sc.get("rest_psnr_db"),
            "highlight_psnr_db": sc.get("highlight_psnr_db"),
            "delta_e00": sc.get("delta_e00"),
            "rel_rmse": sc.get("rel_rmse"),
            "decisions": list(session.get("decisions", [])),
            # Beyond the brief's fields: cross-checks and the scoring's extent.
            "estimated_frames": num(estimate.get("frames")),
            "estimated_bytes": num(estimate.get("bytes")),
            "estimated_steps": num(estimate.get("steps")),
            "file_rig_time_s": sc.get("file_rig_time_s"),
            "sim_rig_time_s": delta("rig_time_s"),
            "sim_frames_sent": delta("frames_sent"),
            "sim_render_wall_s": render,
            "sim_delivery_wait_wall_s": wait,
            "engine_overhead_fraction": (wall - render - (wait or 0)) / wall
            if render is not None and wall > 0 else None,
            "rel_rmse_measured": sc.get("rel_rmse_measured"),
            # "none": the calibrated table scored as it stands (sr^-1); "exact_response": an
            # uncalibrated one divided by the simulated rig's exact response.
            "accuracy_scale": sc_all.get("accuracy_scale"),
            "calibration": sc_all.get("calibration"),
            "scoring": {k: sc.get(k) for k in (
                "pairs_scaled", "bins_scored", "bins_all_pairs", "entry_coverage", "missing_truth_energy",
                "highlight_values", "rest_values", "measured_entries", "reconstructed_entries")},
            "bin_centre_truth": {k: centre.get(k) for k in (
                "rest_psnr_db", "highlight_psnr_db", "delta_e00", "rel_rmse", "rel_rmse_measured")},
            "eta_check": eta_check(os.path.join(cap, key + ".ndjson"), rig),
            "notices": [n.get("message", "") for n in session.get("notices", [])],
            "report": os.path.join("reports", key, "index.html")
            if os.path.exists(os.path.join(d, "reports", key, "index.html")) else None,
        }
        if entry["rig_time_s"] and entry["estimated_rig_time_s"]:
            entry["rig_time_over_estimate"] = round(entry["rig_time_s"] / entry["estimated_rig_time_s"], 4)
        strategies[key] = entry
        total_wall += wall
        if render is not None:
            total_render += render
            total_wait += wait or 0
            total_frames_rendered += int(delta("frames_rendered") or 0)

    overhead = (total_wall - total_render - total_wait) / total_wall if total_wall > 0 else None
    full, ours, paper = strategies.get("full"), strategies.get("ours"), strategies.get("paper")

    def hours(s):
        return f"{s / 3600:.2f} h" if finite(s) else "—"

    def db(x):
        return f"{x:.2f}" if finite(x) else "—"

    def rel(x):
        return f"{x:.4f}" if finite(x) else "—"

    headline = []
    if full and ours and finite(full.get("rig_time_s")) and finite(ours.get("rig_time_s")):
        r = ours["rig_time_s"] / full["rig_time_s"]
        headline.append(
            f"FULL {hours(full['rig_time_s'])} of rig time ({'estimate' if full['estimated'] else 'measured'}) "
            f"against OURS {hours(ours['rig_time_s'])} measured: OURS takes {r:.3f} of FULL's rig time "
            f"({1 / r:.1f}× less)")
    if ours and paper:
        headline.append(
            f"OURS rest / highlight PSNR {db(ours.get('rest_psnr_db'))} / {db(ours.get('highlight_psnr_db'))} dB, "
            f"ΔE00 {db(ours.get('delta_e00'))}, rel. RMSE {rel(ours.get('rel_rmse'))} — the paper's (PCA_STEERED k = 5) "
            f"{db(paper.get('rest_psnr_db'))} / {db(paper.get('highlight_psnr_db'))} dB, ΔE00 "
            f"{db(paper.get('delta_e00'))}, rel. RMSE {rel(paper.get('rel_rmse'))}, in "
            f"{hours(paper.get('rig_time_s'))} of rig time")

    scales = {s.get("accuracy_scale") for s in strategies.values() if not s.get("estimated")}
    calibration = load(os.path.join(d, "captures", "calibration.session.json"), {}) or {}
    summary = {
        "material": a.material,
        # How every accuracy figure was scaled: "none" when each captured table was calibrated
        # (the campaign calibrates on the Spectralon first) and scored as it stands.
        "accuracy_scale": scales.pop() if len(scales) == 1 else ("mixed" if scales else None),
        "calibration": {"session_id": calibration.get("id"), "state": calibration.get("state"),
                        "decisions": [x for x in calibration.get("decisions", []) if x.startswith("calibration")]}
        if calibration else None,
        "label": a.label,
        "resolution": a.resolution,
        "seed": a.seed,
        "quick": bool(a.quick),
        "plan": a.plan,
        "source": {"commit": a.commit, "modified_tracked_files": a.modified.split()},
        "camera_address": a.camera_address,
        "private_network_namespace": a.netns not in ("", "0"),
        "peak_daemon_rss_mb": round(a.rss_kb / 1024.0, 1) if a.rss_kb else None,
        "engine_overhead_fraction": round(overhead, 4) if overhead is not None else None,
        "engine_overhead": {
            "capture_wall_s": round(total_wall, 3),
            "sim_render_wall_s": round(total_render, 3),
            "sim_delivery_wait_wall_s": round(total_wait, 3),
            "sim_frames_rendered": total_frames_rendered,
            "definition": "(capture wall − simulator render wall − simulator delivery wait) / capture wall, "
                          "summed over the captured strategies (docs/campaign.md)",
        },
        "strategies": strategies,
        "headline": headline,
        "failures": failures,
    }
    with open(os.path.join(d, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2, ensure_ascii=False)
        f.write("\n")

    # index.md and the table on stdout.
    def cell(v, fmt="{:.2f}"):
        if v is None:
            return "—"
        if isinstance(v, float) and not math.isfinite(v):
            return "—"
        return fmt.format(v) if isinstance(v, (int, float)) else str(v)

    rows = []
    header = ["strategy", "rig time", "estimated", "frames", "file MB", "wall s", "rest PSNR dB",
              "highlight PSNR dB", "ΔE00", "rel. RMSE (reconstructed)", "bin-centre truth: rest / hl dB, ΔE00"]
    for key in KEYS:
        s = strategies.get(key)
        if not s:
            continue
        rows.append([
            key + (" (estimate)" if s.get("estimated") else ""),
            hours(s.get("rig_time_s")),
            hours(s.get("estimated_rig_time_s")),
            cell(s.get("frames"), "{:.0f}"),
            cell(s["bytes"] / 1e6 if s.get("bytes") else None, "{:.0f}"),
            cell(s.get("wall_s"), "{:.1f}"),
            cell(s.get("rest_psnr_db")),
            cell(s.get("highlight_psnr_db")),
            cell(s.get("delta_e00"), "{:.3f}"),
            cell(s.get("rel_rmse"), "{:.4f}"),
            (lambda c: f"{cell(c.get('rest_psnr_db'))} / {cell(c.get('highlight_psnr_db'))}, "
                       f"{cell(c.get('delta_e00'), '{:.2f}')}" if c else "—")(s.get("bin_centre_truth")),
        ])
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    table_txt = "\n".join("  ".join(str(r[i]).ljust(widths[i]) for i in range(len(header)))
                          for r in [header] + rows)
    md = [f"# Campaign: {a.label} ({a.material})", "",
          f"{a.plan}; camera {a.resolution} px; seed {a.seed}; brrdf-sim with the stepped clock, brrdfd, "
          "brrdfctl (deploy/run-campaign.sh; definitions in docs/campaign.md). Built from commit "
          f"{a.commit[:12]}" + (f" with modified files: {a.modified.strip()}" if a.modified.strip() else "") + ".", "",
          "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        md.append("| " + " | ".join(str(x) for x in r) + " |")
    md += ["", f"Peak daemon RSS (VmHWM): {cell(summary['peak_daemon_rss_mb'], '{:.1f}')} MB. "
           f"Engine overhead: {cell(overhead, '{:.3f}')} of {total_wall:.1f} s of capture wall time "
           f"({total_render:.1f} s rendering in the simulator).", ""]
    for h in headline:
        md.append(f"**{h}.**")
        md.append("")
    for key in KEYS:
        s = strategies.get(key)
        if s and s.get("report"):
            md.append(f"* {TITLES[key]}: [report]({s['report']}), {len(s.get('decisions', []))} decisions")
    if failures:
        md += ["", "## Problems", ""] + [f"* {x}" for x in failures]
    for key in ["paper", "paper_metered", "ours"]:
        s = strategies.get(key)
        if s and s.get("decisions"):
            md += ["", f"## Decisions: {TITLES[key]}", ""] + [f"1. {x}" for x in s["decisions"]]
    with open(os.path.join(d, "index.md"), "w") as f:
        f.write("\n".join(md) + "\n")

    print()
    print(table_txt)
    print()
    print(f"peak daemon RSS {cell(summary['peak_daemon_rss_mb'], '{:.1f}')} MB; engine overhead "
          f"{cell(overhead, '{:.3f}')} of {total_wall:.1f} s capture wall ({total_render:.1f} s rendering)")
    for h in headline:
        print("HEADLINE: " + h)
    print(f"summary: {os.path.join(d, 'summary.json')}; index: {os.path.join(d, 'index.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
