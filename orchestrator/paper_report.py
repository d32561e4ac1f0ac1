"""The text of ``results/paper/``: Table 3, the readings evidence, the tricycle comparison and
REPORT.md, from the job results of :mod:`orchestrator.paper`.

Every verdict and every comparative sentence is computed by a function here from the
numbers printed beside it (``*_verdict``, ``rank_readings``, ...; tests/test_paper_report.py
changes the numbers and sees the verdict change). Numbers in cm unless stated (the paper
prints no units; its 40 cm loss threshold suggests cm), YAR in rad/s.

The module is long because the report is: each claim of the paper has its computation and
its sentence side by side, which is what makes the verdicts checkable.
"""

import csv
import io
import json
import math

import numpy as np

from .files import atomic_dir
from .metrics import ERRORS as ERROR_COLUMN  # error definition -> recorded column
from .paper_jobs import (A_READINGS, CURVES, ERRORS, GAMMA_LIMIT, K_VALUES, LATER, OFF_PATH_START,
                         PID_GAIN_FACTORS, POOR_PID, START_UP, STARTS)

METRICS = ("MAE", "RMSE", "ME", "STD", "MAX", "YAR")
TABLE_METRICS = ("MAE", "RMSE", "STD", "MAX")
# The paper's Table 3 (section 6). Units are not printed; the 40 cm loss threshold suggests cm.
PAPER_TABLE3 = {  # [cm]
    "circle": {"lpc": {"MAE": 0.2, "RMSE": 0.279, "STD": 0.35, "MAX": 1.17},
               "pid": {"MAE": 0.57, "RMSE": 0.79, "STD": 1.02, "MAX": 2.45}},
    "ellipse": {"lpc": {"MAE": 0.4, "RMSE": 0.54, "STD": 0.62, "MAX": 2.22},
                "pid": {"MAE": 1.15, "RMSE": 1.56, "STD": 2.01, "MAX": 6.44}},
    "lemniscate": {"lpc": {"MAE": 0.04, "RMSE": 0.0542, "STD": 0.058, "MAX": 1.83},
                   "pid": {"MAE": 0.175, "RMSE": 0.24, "STD": 0.28, "MAX": 2.085}},
}
START_LETTERS = dict(zip(STARTS, "ABCD"))
SETTLE_TOL = 0.01  # [m] "within 1 cm" of the K-sensitivity claim
ELLIPSE_CLAIM = (65.0, 15.0)  # [%] the paper's ellipse MAE improvement, and the tolerance used


def cm(metrics, name):
    """Metric ``name`` of a metrics dict in the report's units (cm; YAR in rad/s)."""
    return metrics[name] if name == "YAR" else 100.0 * metrics[name]


def improvement(lpc, pid):
    """LPC's improvement over the PID [%]: (PID - LPC) / PID * 100."""
    return 100.0 * (pid - lpc) / pid if pid else float("nan")


def _verdict(ok):
    return "**confirmed**" if ok else "**not confirmed**"


def _yes(ok):
    return "yes" if ok else "no"


# ------------------------------------------------------------------------------ closeness

def closeness(table, curves=CURVES, controllers=("lpc", "pid")):
    """RMS over the Table 3 cells of log10(this / paper): 0 is the paper's numbers, 0.3 a
    typical factor of 2. ``table[curve][ctrl]`` is a metrics dict in cm, or None for a run
    that lost the track (then inf: such a reading cannot give the paper's table)."""
    logs = []
    for c in curves:
        for ctrl in controllers:
            m = table[c][ctrl]
            if m is None:
                return math.inf
            for k in TABLE_METRICS:
                if not m[k] > 0:
                    return math.inf
                logs.append(math.log10(m[k] / PAPER_TABLE3[c][ctrl][k]))
    return math.sqrt(sum(x * x for x in logs) / len(logs))


def _table_of(results, key_of, error, curves):
    """{curve: {ctrl: metrics in cm or None}} of the runs ``key_of(curve, ctrl)``."""
    out = {}
    for c in curves:
        out[c] = {}
        for ctrl in ("lpc", "pid"):
            r = results[key_of(c, ctrl)]
            out[c][ctrl] = ({k: cm(r["errors"][error], k) for k in METRICS}
                            if r["completed"] else None)
    return out


# ------------------------------------------------------------------------------- readings

def reading_cues(results, start, error, a, gains, curves):
    """The qualitative cues of the paper for one reading, each True/False:
    ``yaw_start`` the LPC's yaw-rate peak in the first second exceeds its peak after 5 s on
    every curve ("the yaw rate is larger at the starting"); ``lemniscate_smallest`` both
    controllers' MAE is smallest on the lemniscate; ``table2_keeps_track`` the PID with
    Table 2's gains completes every curve; ``lpc_better`` the LPC beats the PID on MAE,
    RMSE, STD and MAX on every curve."""
    key = lambda c, ctrl, g=gains: ("reading", start, error, a, c, ctrl, g)  # noqa: E731
    lpc = {c: results[key(c, "lpc")] for c in curves}
    pid = {c: results[key(c, "pid")] for c in curves}
    t2 = {c: results[key(c, "pid", "paper")] for c in curves}
    cues = {"yaw_start": all(r["yaw_start"] > r["yaw_later"] for r in lpc.values()),
            "table2_keeps_track": all(r["completed"] for r in t2.values())}
    if len(curves) == 3:
        cues["lemniscate_smallest"] = all(
            runs["lemniscate"]["completed"] and all(
                runs[c]["completed"] and runs["lemniscate"]["errors"][error]["MAE"]
                < runs[c]["errors"][error]["MAE"] for c in ("circle", "ellipse"))
            for runs in (lpc, pid))
    cues["lpc_better"] = all(
        lpc[c]["completed"] and (not pid[c]["completed"] or all(
            lpc[c]["errors"][error][k] < pid[c]["errors"][error][k] for k in TABLE_METRICS))
        for c in curves)
    return cues


def readings_rows(results, gains, curves):
    """One row per reading: closeness (all cells, LPC cells), cues, LPC MAX per curve, the
    LPC's peak commanded |w|."""
    rows = []
    for start in STARTS:
        for error in ERRORS:
            for a in A_READINGS:
                key = lambda c, ctrl: ("reading", start, error, a, c, ctrl, gains)  # noqa: E731,B023
                table = _table_of(results, key, error, curves)
                cues = reading_cues(results, start, error, a, gains, curves)
                row = {"start": start, "letter": START_LETTERS[start], "error": error, "a_m": a,
                       "closeness": closeness(table, curves),
                       "closeness_lpc": closeness(table, curves, ("lpc",)),
                       "cues": sum(cues.values()), "n_cues": len(cues), **cues,
                       "lpc_completed": all(table[c]["lpc"] is not None for c in curves),
                       "w_peak_rad_s": max(results[key(c, "lpc")]["w_peak"] for c in curves)}
                for c in curves:
                    m = table[c]["lpc"]
                    row[f"lpc_MAX_{c}_cm"] = m["MAX"] if m else float("nan")
                    row[f"pid_completed_{c}"] = results[key(c, "pid")]["completed"]
                rows.append(row)
    return rows


def rank_readings(rows):
    """The rows ranked by the closeness of the LPC's twelve Table-3 cells (the LPC involves no
    gain this project tunes for the comparison; the PID's cells, and the cues lpc_better and
    lemniscate_smallest, depend on the PID's gain bounds: claim 9), then by the cues, then by
    the closeness of all 24 cells."""
    return sorted(rows, key=lambda r: (r["closeness_lpc"], -r["cues"], r["closeness"]))


def default_verdict(rows, start, error, a):
    """A sentence: is the configured default the top-ranked reading?"""
    top = rank_readings(rows)[0]
    name = f"{START_LETTERS[start]} {start}, {error} error, a = {a:g} m"
    if (top["start"], top["error"], top["a_m"]) == (start, error, a):
        second = rank_readings(rows)[1]
        return (f"The default reading ({name}) is the top-ranked one: closeness "
                f"{top['closeness_lpc']:.3f} of the LPC cells (the next, {second['letter']} "
                f"{second['start']}/{second['error']}/a={second['a_m']:g}: "
                f"{second['closeness_lpc']:.3f}), {top['cues']} of {top['n_cues']} cues, "
                f"closeness {top['closeness']:.3f} of all cells.")
    return (f"The default reading ({name}) is **not** the top-ranked one: that is "
            f"{top['letter']} {top['start']}, {top['error']} error, a = {top['a_m']:g} m "
            f"({top['cues']} cues, closeness {top['closeness_lpc']:.3f} of the LPC cells).")


def _fmt(x, spec=".3g"):
    if isinstance(x, bool):
        return _yes(x)
    if isinstance(x, float) and math.isinf(x):
        return "inf (a run lost the track)"
    return format(x, spec)


def readings_markdown(rows, curves, default, gains_file):
    """readings.md: the readings ranked, with the cues; ``gains_file`` names the PID's gains
    (relative to the project)."""
    ranked = rank_readings(rows)
    cue_names = [k for k in ("yaw_start", "lemniscate_smallest", "table2_keeps_track",
                             "lpc_better") if k in rows[0]]
    head = ["rank", "start", "error", "a [m]", "closeness", "closeness (LPC)", "cues",
            *cue_names, *[f"LPC MAX {c} [cm]" for c in curves], "LPC peak |w| [rad/s]"]
    lines = ["# Readings of the paper: the evidence for the default", "",
             "Every reading of what the paper leaves open, run on all curves with the LPC, the "
             "PID with the run's gains and the PID with Table 2's gains (40 s, 1 ms, "
             "Gauss-Seidel). Start poses: A axle-zero (drive-unit axle on the first desired "
             "point, heading 0), B point-zero (the controlled point there, heading 0), C "
             "axle-tangent (axle there, heading along the tangent), D point-tangent (controlled "
             "point there, heading along the tangent). Errors: tracking = distance of the "
             "controlled point to the reference point hd(t); guidance = signed distance of the "
             "controlled point from the path (closest point). a = 0.08 m, or as printed, "
             "0.08 cm = 0.0008 m.", "",
             "**Closeness**: RMS over the 24 Table-3 cells (MAE, RMSE, STD, MAX; 3 curves; LPC "
             "and PID) of log10(this / paper): 0 would be the paper's numbers, 0.3 is a typical "
             "factor of 2; inf when a run lost the track. *Closeness (LPC)* uses the 12 LPC "
             "cells only (no PID gains involved). The PID rows use the gains of "
             f"{gains_file}.", "",
             "**Cues** (each computed): yaw_start: the LPC's yaw-rate peak in the first "
             f"{START_UP:g} s exceeds its peak after {LATER:g} s on every curve (\"the yaw rate "
             "is larger at the starting\"); lemniscate_smallest: both controllers' MAE smallest "
             "on the lemniscate; table2_keeps_track: the PID with Table 2's gains completes "
             "every curve (\"if the gains are set with the values of Table 2, the AGV does not "
             "lose the track\"); lpc_better: the LPC beats the PID on MAE, RMSE, STD and MAX on "
             "every curve.", "",
             "**Ranking**: by the closeness of the LPC cells, then by the cues, then by the "
             "closeness of all cells. The LPC cells come first because the LPC (26) involves no "
             "gain this project tunes for the comparison, while the PID's cells, and with them "
             "the cues lpc_better and lemniscate_smallest, move with the PID's gain bounds "
             "(REPORT.md, claim 9: the PID's MAE with its gains scaled by 2, 4 and 16).",
             "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i, r in enumerate(ranked, 1):
        cells = [str(i), f"{r['letter']} {r['start']}", r["error"], f"{r['a_m']:g}",
                 _fmt(r["closeness"]), _fmt(r["closeness_lpc"]), f"{r['cues']}/{r['n_cues']}",
                 *[_yes(r[k]) for k in cue_names],
                 *[_fmt(r[f"lpc_MAX_{c}_cm"]) for c in curves], f"{r['w_peak_rad_s']:.3g}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", default_verdict(rows, *default), ""]
    return "\n".join(lines)


# -------------------------------------------------------------------------------- Table 3

def table3_rows(results, curves, error):
    """Table 3 under the default reading for error definition ``error``."""
    rows = []
    for c in curves:
        lpc, pid = results[("main", c, "lpc")], results[("main", c, "pid")]
        row = {"trajectory": c, "error": error, "lpc_completed": lpc["completed"],
               "pid_completed": pid["completed"]}
        for m in METRICS:
            unit = "rad_s" if m == "YAR" else "cm"
            a, b = cm(lpc["errors"][error], m), cm(pid["errors"][error], m)
            row[f"{m}_lpc_{unit}"], row[f"{m}_pid_{unit}"] = a, b
            row[f"{m}_improvement_pct"] = improvement(a, b)
            if m in TABLE_METRICS:
                p = PAPER_TABLE3[c]
                row[f"{m}_lpc_paper_cm"], row[f"{m}_pid_paper_cm"] = p["lpc"][m], p["pid"][m]
                row[f"{m}_improvement_paper_pct"] = improvement(p["lpc"][m], p["pid"][m])
        rows.append(row)
    return rows


def cell_ratios(rows):
    """``[(ratio this/paper, curve, controller, metric)]`` over the Table-3 cells of ``rows``
    (:func:`table3_rows`), smallest ratio first."""
    out = []
    for row in rows:
        for ctrl in ("lpc", "pid"):
            for m in TABLE_METRICS:
                this, paper = row[f"{m}_{ctrl}_cm"], row[f"{m}_{ctrl}_paper_cm"]
                out.append((this / paper, row["trajectory"], ctrl, m))
    return sorted(out)


def disagreement_sentence(rows):
    """How far the absolute numbers are from the paper's Table 3, counted over its cells."""
    cells = cell_ratios(rows)
    near = sum(1 for r, *_ in cells if 0.5 <= r <= 2.0)
    below = sum(1 for r, *_ in cells if r < 1.0)
    def name(cell):
        return f"{cell[1]} {cell[2].upper()} {cell[3]}"
    return (f"Of the paper's {len(cells)} Table-3 cells, {near} are within a factor 2 of this "
            f"reproduction's and {below} are larger than this reproduction's; the ratio "
            f"this/paper runs from {cells[0][0]:.3g} ({name(cells[0])}) to {cells[-1][0]:.3g} "
            f"({name(cells[-1])}).")


def _val(row, m, ctrl):
    return row[f"{m}_{ctrl}_{'rad_s' if m == 'YAR' else 'cm'}"]


def table3_markdown(tables, curves):
    out = ["# Table 3: this reproduction next to the paper", "",
           "Under the default reading (README, \"Model choices\"). Errors in cm (the paper prints "
           "no units; its 40 cm loss threshold suggests cm), YAR in rad/s. The guidance error is "
           "signed, so its ME is the mean offset from the path and STD the spread about it; the "
           "tracking error is a distance, so its ME equals its MAE.", ""]
    for error, rows in tables.items():
        table = {r["trajectory"]: {ctrl: {m: _val(r, m, ctrl) for m in TABLE_METRICS}
                                   for ctrl in ("lpc", "pid")} for r in rows}
        out += [f"## {error.capitalize()} error", "",
                f"Closeness to the paper's table (RMS of log10 ratios, 24 cells): "
                f"{_fmt(closeness(table, curves) if len(curves) == 3 else math.nan)}.", "",
                "| Trajectory | Metric | LPC (this) | PID (this) | LPC better by | LPC (paper) | "
                "PID (paper) | paper: LPC better by |", "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            for m in METRICS:
                unit = "rad/s" if m == "YAR" else "cm"
                this = (f"{_val(r, m, 'lpc'):.4g} | {_val(r, m, 'pid'):.4g} | "
                        f"{r[f'{m}_improvement_pct']:.1f} %")
                paper = (f"{r[f'{m}_lpc_paper_cm']:g} | {r[f'{m}_pid_paper_cm']:g} | "
                         f"{r[f'{m}_improvement_paper_pct']:.1f} %" if m in TABLE_METRICS
                         else "— | — | —")
                out.append(f"| {r['trajectory']} | {m} [{unit}] | {this} | {paper} |")
        out.append("")
    return "\n".join(out)


def _csv(rows):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


# -------------------------------------------------------------------------- claim verdicts

def all_better_verdict(rows):
    """(ok, per-curve text): the LPC beats the PID on every Table-3 metric of every curve."""
    ok = all(r[f"{m}_improvement_pct"] > 0 for r in rows for m in TABLE_METRICS)
    parts = []
    for r in rows:
        worse = [m for m in TABLE_METRICS if not r[f"{m}_improvement_pct"] > 0]
        parts.append(f"{r['trajectory']}: " + ", ".join(
            f"{m} {_val(r, m, 'lpc'):.3g} vs {_val(r, m, 'pid'):.3g} ({r[f'{m}_improvement_pct']:+.0f} %)"
            for m in TABLE_METRICS) + (f" — not better on {', '.join(worse)}" if worse else "")
            + ("" if r["pid_completed"] else " (the PID lost the track)"))
    return ok, parts


def after_startup(results, curves, error, t0=LATER):
    """{curve: {ctrl: metrics in cm}} of the main runs over t > t0 only (the tracking after the
    start-up), from the recorded columns."""
    from .metrics import tracking_metrics
    col = ERROR_COLUMN[error]
    out = {}
    for c in curves:
        out[c] = {}
        for ctrl in ("lpc", "pid"):
            cols = results[("main", c, ctrl)]["columns"]
            late = cols["time"] > t0
            m = tracking_metrics(cols[col][late], cols["plant.phi_h_dot"][late])
            out[c][ctrl] = {k: cm(m, k) for k in METRICS}
    return out


def after_startup_verdict(table):
    """(wins, total, text): the (curve, metric) pairs where the LPC beats the PID after the
    start-up."""
    wins, parts = 0, []
    for c, t in table.items():
        better = [k for k in TABLE_METRICS if t["lpc"][k] < t["pid"][k]]
        wins += len(better)
        parts.append(f"{c}: " + ", ".join(f"{k} {t['lpc'][k]:.3g} vs {t['pid'][k]:.3g}"
                                           for k in TABLE_METRICS))
    return wins, len(TABLE_METRICS) * len(table), "; ".join(parts)


def smallest_verdict(rows, ctrl):
    """(ok, text): the lemniscate has the smallest MAE for controller ``ctrl``."""
    maes = {r["trajectory"]: r[f"MAE_{ctrl}_cm"] for r in rows}
    smallest = min(maes, key=maes.get)
    return smallest == "lemniscate", ", ".join(f"{c} {v:.3g}" for c, v in maes.items())


def ellipse_verdict(rows):
    """(ok, improvement %): the ellipse's MAE improvement within ELLIPSE_CLAIM of 65 %."""
    r = next(r for r in rows if r["trajectory"] == "ellipse")
    imp = r["MAE_improvement_pct"]
    return abs(imp - ELLIPSE_CLAIM[0]) <= ELLIPSE_CLAIM[1], imp


def settle_time(t, e, tol=SETTLE_TOL):
    """First time after which |e| stays below ``tol`` [m] (inf if never)."""
    above = np.flatnonzero(np.abs(e) >= tol)
    if above.size == 0:
        return 0.0
    if above[-1] == len(e) - 1:
        return math.inf
    return float(t[above[-1] + 1])


def k_verdict(settle, late):
    """(ok, text): larger K settles no slower and leaves no more error after 20 s (K in
    K_VALUES order: ``settle`` and ``late`` must both be non-increasing)."""
    ok = all(a >= b for a, b in zip(settle, settle[1:])) and \
        all(a >= b for a, b in zip(late, late[1:]))
    return ok, ("time to stay within 1 cm " + ", ".join(
        f"K={k}: {s:.2f} s" for k, s in zip(K_VALUES, settle)) + "; mean |e| after 20 s "
        + ", ".join(f"K={k}: {m:.3g}" for k, m in zip(K_VALUES, late)))


def lyapunov_stats(t, V, v_refd):
    """Where V(t) increases: fraction of steps, largest rise and when, and the fractions
    while v_refd accelerates / decelerates after the start-up."""
    dV = np.diff(V)
    up = dV > 0
    tt = t[1:]
    acc = np.diff(v_refd) > 0
    late = tt > LATER
    frac = lambda m: float(np.mean(up[m])) if np.any(m) else float("nan")  # noqa: E731
    return {"fraction_increasing": float(np.mean(up)) if up.size else 0.0,
            "fraction_increasing_late": frac(late),
            "up_when_accelerating": frac(late & acc), "up_when_decelerating": frac(late & ~acc),
            "largest_increase_m2": float(dV.max()) if dV.size else 0.0,
            "largest_increase_at_s": float(tt[int(np.argmax(dV))]) if dV.size else 0.0,
            "V_start_m2": float(V[0]), "V_end_m2": float(V[-1]),
            "V_max_late_m2": float(V[t > LATER].max()) if np.any(t > LATER) else float("nan")}


def lyapunov_verdict(stats):
    """The claim "V decreases" (34)-(36): **confirmed** if V never rises; **partly
    confirmed** if it rises on some steps but ends below its start and stays below its
    start after the start-up; else **not confirmed**."""
    if all(s["fraction_increasing"] == 0 for s in stats):
        return "**confirmed**: V never increases"
    if all(s["V_end_m2"] < s["V_start_m2"] and s["V_max_late_m2"] < s["V_start_m2"] for s in stats):
        return ("**partly confirmed**: V is not monotone, but on every curve it ends below its "
                f"start and stays below it after {LATER:g} s")
    return "**not confirmed**: on some curve V does not stay below its start"


def paper_table_consistency():
    """Rows of the paper's Table 3 where STD > RMSE, impossible for one signal under (46),
    (48) (RMSE^2 = ME^2 + STD^2, so STD <= RMSE)."""
    return [(c, ctrl) for c in CURVES for ctrl in ("lpc", "pid")
            if PAPER_TABLE3[c][ctrl]["STD"] > PAPER_TABLE3[c][ctrl]["RMSE"]]


def max_timing(results, curves, error):
    """(curve, MAX [cm], t of MAX [s], in the start-up?) of the default LPC runs."""
    out = []
    for c in curves:
        r = results[("main", c, "lpc")]
        t = r[f"t_max_{error}"]
        out.append((c, cm(r["errors"][error], "MAX"), t, t <= LATER))
    return out


def gain_scaling(results, curves, error):
    """{curve: [(factor, PID MAE [cm], finished)]} of the run's PID gains scaled (factor 1
    = the main run), and the LPC's MAE [cm]."""
    out = {}
    for c in curves:
        pid = results[("main", c, "pid")]
        rows = [(1.0, cm(pid["errors"][error], "MAE"), pid["completed"])]
        for f in PID_GAIN_FACTORS:
            r = results[("pidgain", c, f)]
            rows.append((f, cm(r["errors"][error], "MAE"), r["completed"]))
        out[c] = (rows, cm(results[("main", c, "lpc")]["errors"][error], "MAE"))
    return out


def gain_scaling_verdict(scaling):
    """``(sentences, summary)``: for each curve, up to which gain factor the finished PID's
    MAE falls, and at which factors it is below the LPC's; the summary counts the curves on
    which the LPC leads at the run's gains (factor 1) and on which a scaled PID beats it."""
    parts, lead, overtaken = [], 0, 0
    for c, (rows, lpc) in scaling.items():
        text = ", ".join(f"x{f:g}: {mae:.3g}" + ("" if ok else " (lost)") for f, mae, ok in rows)
        falls = rows[0][0]
        for (f0, m0, ok0), (f1, m1, ok1) in zip(rows, rows[1:]):
            if not (ok0 and ok1 and m1 < m0):
                break
            falls = f1
        rest = [(f, m, ok) for f, m, ok in rows if f > falls]
        trend = (f"the MAE falls with the gain up to x{falls:g}"
                 + (", then " + ", ".join(f"x{f:g} {'rises' if ok else 'loses the track'}"
                                          for f, m, ok in rest) if rest else ""))
        beats = [f for f, mae, ok in rows if ok and mae < lpc]
        lead += not (rows[0][2] and rows[0][1] < lpc)
        overtaken += bool(beats)
        parts.append(f"{c}: PID MAE {text} vs LPC {lpc:.3g} — {trend}; "
                     + (f"the PID beats the LPC at {', '.join(f'x{f:g}' for f in beats)}"
                        if beats else "the LPC stays better at every factor tried"))
    n = len(scaling)
    summary = (f"The LPC leads at the run's gains on {lead} of {n} curves; a PID with "
               f"scaled gains beats it on {overtaken} of {n}.")
    return parts, summary


def steer_rows(results, curves, error):
    """The steering comparison: one row per curve, form, limit and (31) reading."""
    rows = []
    for c in curves:
        for ctrl, form in (("lpc", None), ("lpc-tricycle", 1), ("lpc-tricycle", 2)):
            for limited in (False, True):
                r = results[("steer", c, ctrl, limited, form)]
                m = r["errors"][error]
                rows.append({"trajectory": c, "controller": ctrl, "speed_form": form or "",
                             "limit": f"+-{math.degrees(GAMMA_LIMIT):.0f} deg" if limited else "none",
                             "reason": r["reason"], "t_end_s": r["t_end"],
                             **{f"{k}_cm": cm(m, k) for k in TABLE_METRICS},
                             "gamma_max_deg": math.degrees(r["gamma_max"]),
                             "gamma_max_after_5s_deg": math.degrees(r["gamma_max_later"]),
                             "yaw_peak_rad_s": r["yaw_peak"]})
    return rows


def kept_under_limit(rows, ctrl, form=None):
    """Curves the controller keeps (finished) under the steering limit."""
    return [r["trajectory"] for r in rows if r["controller"] == ctrl and r["limit"] != "none"
            and (form is None or r["speed_form"] == form) and r["reason"] == "finished"]


def speed_form_verdict(rows):
    """(consistent better on n of N runs, N): MAE of speed_form 1 (consistent) below 2
    (printed) for the same curve and limit, over finished runs."""
    pairs = {}
    for r in rows:
        if r["controller"] == "lpc-tricycle":
            pairs.setdefault((r["trajectory"], r["limit"]), {})[r["speed_form"]] = r
    wins = sum(1 for p in pairs.values()
               if p[1]["reason"] == "finished" and (p[2]["reason"] != "finished"
                                                     or p[1]["MAE_cm"] < p[2]["MAE_cm"]))
    return wins, len(pairs)


def tightest_radius(results, curves):
    """{curve: smallest radius of curvature [m]} from the planner's kappa_d."""
    out = {}
    for c in curves:
        k = np.abs(results[("main", c, "lpc")]["columns"]["planner.kappa_d"])
        out[c] = 1.0 / float(k.max())
    return out


def at_bound(value, bounds, fraction=0.01):
    """True if ``value`` lies within ``fraction`` of the range from a bound ``(lo, hi)``."""
    lo, hi = bounds
    return min(value - lo, hi - value) <= fraction * (hi - lo)


# -------------------------------------------------------------------------------- REPORT.md

def report(results, curves, tables, readings, steer, g, wall, default):
    """REPORT.md; ``g`` is the run's gains file as :func:`orchestrator.gains.load_gains`
    read it."""
    from .results import versions
    error = default[1]
    rows = tables[error]
    L = ["# Reproduction report", "",
         "Generated by `python -m orchestrator paper` from runs of the FMUs through this "
         "project's master (Gauss-Seidel in Figure 2 order, 1 ms communication step, 40 s). "
         "Numbers in cm unless stated. Every verdict below is computed from the numbers beside "
         "it. Tables: [table3.md](table3.md) (both error definitions), [readings.md](readings.md) "
         "(the evidence for the reading), [tricycle.md](tricycle.md) (the steering limit); "
         "figures next to this file.", ""]
    # --- the reading
    L += ["## The reading of the paper used here", "",
          "The paper leaves open where the vehicle starts and what its \"guidance error\" is; "
          "it prints a = 0.08 cm. Each reading was run (readings.md) and ranked by how close the "
          "LPC's Table 3 comes to the paper's, then by the paper's qualitative cues:", ""]
    for i, r in enumerate(rank_readings(readings)[:4], 1):
        L.append(f"{i}. {r['letter']} {r['start']}, {r['error']} error, a = {r['a_m']:g} m: "
                 f"{r['cues']}/{r['n_cues']} cues, closeness {_fmt(r['closeness'])} "
                 f"(LPC cells {_fmt(r['closeness_lpc'])}).")
    L += ["", default_verdict(readings, *default)]
    d = next(r for r in readings if (r["start"], r["error"], r["a_m"]) == default)
    failed = [k for k in ("yaw_start", "lemniscate_smallest", "table2_keeps_track", "lpc_better")
              if k in d and not d[k]]
    if failed:
        holders = [f"{r['letter']} {r['start']}/{r['error']}/a={r['a_m']:g}"
                   for r in readings if all(r.get(k) for k in failed)]
        L.append(f"Under it, the cue(s) {', '.join(failed)} do not hold; they hold under: "
                 f"{', '.join(holders) or 'no reading'}.")
    a_small = [r for r in readings if r["a_m"] == A_READINGS[1]]
    L.append(f"The printed a = 0.08 cm = {A_READINGS[1]:g} m completes with the LPC everywhere "
             f"it was run ({sum(1 for r in a_small if r['lpc_completed'])} of "
             f"{len(a_small)} readings), with a peak commanded |w| of "
             f"{max(r['w_peak_rad_s'] for r in a_small):.3g} rad/s (against "
             f"{max(r['w_peak_rad_s'] for r in readings if r['a_m'] == A_READINGS[0]):.3g} rad/s "
             f"for a = {A_READINGS[0]:g} m); its best closeness is "
             f"{_fmt(min(r['closeness'] for r in a_small))}, against "
             f"{_fmt(min(r['closeness'] for r in readings if r['a_m'] == A_READINGS[0]))}.")
    L.append("")
    # --- claims
    L += ["## Claims of the paper, under this reading", ""]
    ok, parts = all_better_verdict(rows)
    L.append(f"1. *LPC better than PID on every metric and curve* ({error} error): {_verdict(ok)}.")
    L += [f"   - {p}." for p in parts]
    wins, total, text = after_startup_verdict(after_startup(results, curves, error))
    L.append(f"   After the start-up (t > {LATER:g} s) the LPC is better on {wins} of {total} "
             f"(curve, metric) pairs: {text}.")
    if len(curves) == 3:
        for ctrl, n in (("lpc", "2a"), ("pid", "2b")):
            ok, text = smallest_verdict(rows, ctrl)
            L.append(f"{n}. *Lemniscate has the smallest errors* ({ctrl.upper()}): "
                     f"{_verdict(ok)} — MAE {text}.")
    if "ellipse" in curves:
        ok, imp = ellipse_verdict(rows)
        r = next(r for r in rows if r["trajectory"] == "ellipse")
        L.append(f"3. *Ellipse: LPC improves MAE by about 65 %* (within ±{ELLIPSE_CLAIM[1]:g} "
                 f"points): {_verdict(ok)} — this reproduction {imp:.1f} %, the paper's own "
                 f"Table 3 {r['MAE_improvement_paper_pct']:.1f} %.")
    L.append("4. *Larger K converges faster with less stationary error* (Figures 16-18, off-path "
             "starts " + ", ".join(f"{c} {OFF_PATH_START[c]}" for c in curves) + f"; {error} "
             "error):")
    all_k = True
    for c in curves:
        settle, late = [], []
        for k in K_VALUES:
            col = results[("ksens", c, k)]["columns"]
            e = col[ERROR_COLUMN[error]]
            settle.append(settle_time(col["time"], e))
            late.append(100.0 * float(np.mean(np.abs(e[col["time"] > 20.0]))))
        ok, text = k_verdict(settle, late)
        all_k &= ok
        L.append(f"   - {c}: {text} → {_verdict(ok)}.")
    L.append(f"   Overall: {_verdict(all_k)}. The paper's own texts disagree on the speed: for "
             "the circle it writes that with K = 0.5 \"the response is even quicker\", for the "
             "ellipse \"the larger the gain of the LPC the slower it is to join the reference\", "
             "and it concludes that K > 1 gives the faster response.")
    stats = []
    L.append("5. *The Lyapunov function decreases* (34)-(36):")
    for c in curves:
        col = results[("main", c, "lpc")]["columns"]
        s = lyapunov_stats(col["time"], col["tracker.V"], col["planner.v_refd"])
        stats.append(s)
        L.append(f"   - {c}: V from {s['V_start_m2']:.3g} to {s['V_end_m2']:.3g} m² (at most "
                 f"{s['V_max_late_m2']:.3g} after {LATER:g} s); it rises on "
                 f"{100 * s['fraction_increasing']:.1f} % of the steps, at most by "
                 f"{s['largest_increase_m2']:.3g} m² (t = {s['largest_increase_at_s']:.3f} s); "
                 f"after {LATER:g} s on {100 * s['up_when_accelerating']:.0f} % of the steps "
                 f"where v_refd accelerates and {100 * s['up_when_decelerating']:.0f} % where "
                 "it decelerates.")
    L.append(f"   Verdict: {lyapunov_verdict(stats)}. The proof assumes the wheels follow u, w "
             "exactly (33); here the PI loops and the plant's inertia lag the commands and the "
             "tracker reads the pose one step late (12).")
    t2 = [results[("reading", *default, c, "pid", "paper")] for c in curves]
    L.append(f"6. *With the gains of Table 2 the PID does not lose the track*: "
             f"{_verdict(all(r['completed'] for r in t2))} — " + ", ".join(
                 f"{c} {r['reason']} at {r['t_end']:g} s" for c, r in zip(curves, t2))
             + " (this PID's structure (43) is a reading, so its gains need not transfer).")
    lpc = [results[("main", c, "lpc")] for c in curves]
    yaw_ok = all(r["yaw_start"] > r["yaw_later"] for r in lpc)
    L.append(f"7. *The yaw rate is larger at the start* (Figure 13): {_verdict(yaw_ok)} — peak "
             f"|yaw rate| in the first {START_UP:g} s vs after {LATER:g} s: " + ", ".join(
                 f"{c} {r['yaw_start']:.3g} vs {r['yaw_later']:.3g} rad/s" for c, r in zip(curves, lpc)) + ".")
    timing = max_timing(results, curves, error)
    L.append("8. *When the LPC's MAX occurs*: " + ", ".join(
        f"{c} {m:.3g} cm at t = {t:.3f} s ({'start-up' if s else 'during the tracking'})"
        for c, m, t, s in timing) + ("; the MAX is a start-up value on every curve"
                                     if all(s for *_, s in timing) else "") + ".")
    parts, summary = gain_scaling_verdict(gain_scaling(results, curves, error))
    L.append("9. *The LPC's lead over the PID depends on the PID's gains*: the PID gains "
             f"of {g['path']} (where they sit in their bounds: table below) scaled by "
             + ", ".join(f"{f:g}" for f in PID_GAIN_FACTORS) + ":")
    L += [f"   - {p}." for p in parts]
    L.append(f"   {summary}")
    bad = paper_table_consistency()
    L.append(f"10. *The paper's Table 3 is not one signal's statistics*: STD > RMSE in "
             f"{len(bad)} of 6 rows ({', '.join(f'{c} {k.upper()}' for c, k in bad)}), which "
             "(46) and (48) exclude (RMSE² = ME² + STD²).")
    L.append("")
    # --- poor PID
    L += ["## Poorly tuned PID (Figures 7-9)", "",
          f"PID with Kp = {POOR_PID['Kp']}, Ki = {POOR_PID['Ki']}, Kd = {POOR_PID['Kd']} "
          "(`scenarios/pid_poor_lemniscate.toml` for the lemniscate):"]
    for c in curves:
        p = results[("poor", c)]
        L.append(f"- {c}: {p['reason']} at t = {p['t_end']:g} s ({p['message'] or 'no message'}).")
    L.append("")
    # --- steering
    radius = tightest_radius(results, curves)
    tighter = [c for c, rr in radius.items() if rr < 1.0]
    L += ["## Steering limit and the tricycle form of the LPC", "",
          "A tricycle whose drive unit is L_b = 1.0 m ahead of the rear axle turns its drive "
          "unit on a steady radius of at least L_b/sin(gamma_max), 1.00 m for |gamma| <= 90°. "
          "Smallest radius of curvature: " + ", ".join(f"{c} {rr:.3g} m" for c, rr in radius.items())
          + f"; tighter than 1 m: {', '.join(tighter) or 'none'}. With the steering limit of "
          "Algorithm 1 (±90°, constraint (9)):", ""]
    for ctrl, form, name in (("lpc", None, "the differential form (26)"),
                             ("lpc-tricycle", 1, "the tricycle form (30)-(32)")):
        kept = kept_under_limit(steer, ctrl, form)
        L.append(f"- {name} keeps {', '.join(kept) or 'no curve'}"
                 + (f" and loses {', '.join(c for c in curves if c not in kept)}"
                    if len(kept) < len(curves) else "") + ".")
    wins, n = speed_form_verdict(steer)
    L.append(f"- (31) read consistently, u = sqrt(u1² + u2²), gives the smaller MAE in {wins} of "
             f"{n} runs against the printed sqrt((u1² + u2²)/2); the default is the consistent "
             f"form, {'as' if wins > n / 2 else 'although'} the numbers "
             f"{'support' if wins > n / 2 else 'do not support'}.")
    L += ["", "Table and figures: [tricycle.md](tricycle.md), steering_limit.png, "
          "fig10t-12t (tricycle form, Figures 10-12 style).", ""]
    # --- parameters
    p = results[("main", curves[0], "lpc")]["parameters"]
    pi = g["pi"] or {}
    pi_notes = []
    if isinstance(pi.get("bounds"), str):
        for item in pi["bounds"].split():
            name, _, rng = item.partition("=")
            lo, _, hi = rng.partition(":")
            if name in ("Kp", "Ki") and name in pi:
                where = "at a bound" if at_bound(pi[name], (float(lo), float(hi))) else "inside"
                pi_notes.append(f"{name} {pi[name]:.6g} {where} of its search range [{lo}, {hi}]")
    L += ["## Parameters the paper does not state, and the values used", "",
          "| parameter | value | note |", "|---|---|---|",
          f"| initial pose | {default[0]} ({START_LETTERS[default[0]]}) | readings.md |",
          f"| error definition | {error} | readings.md |",
          f"| air density rho_air | {p['plant']['rho_air']} kg/m³ | standard air |",
          f"| frontal area S_agv | {p['plant']['S_agv']} m² | drag ~0.06 N at 1 m/s, negligible |",
          f"| sign regularisation v_eps | {p['plant']['v_eps']} m/s | tanh(v/v_eps) on linear speeds |",
          f"| plant internal step dt_max | {p['plant']['dt_max']} s | RK4 |",
          f"| steering limits gamma_min, gamma_max | {p['plant']['gamma_min']}, {p['plant']['gamma_max']} rad | none by default; see above |",
          f"| speed-profile frequency omega_v | {p['planner']['omega_v']:.6g} rad/s | 2π/10 |",
          f"| LPC offset a | {p['tracker']['a']} m | readings.md |",
          f"| LPC gain K | {p['tracker']['K']} 1/s | paper prefers k > 1 |",
          f"| PI gains Kp, Ki | {p['pi_left']['Kp']:.6g}, {p['pi_left']['Ki']:.6g} | {g['path']}"
          + (f"; {'; '.join(pi_notes)}" if pi_notes else "") + " |",
          "| control period | 0.001 s | communication step of the master |",
          "| PID error and output | signed lateral error of the controlled point → w; u = v_refd | README |",
          ""]
    pid_g = {c: results[("main", c, "pid")]["parameters"]["tracker"] for c in curves}
    L += ["PID gains used: " + "; ".join(
        f"{c} Kp {q['Kp']:.4g}, Ki {q['Ki']:.4g}, Kd {q['Kd']:.4g}" for c, q in pid_g.items()) + ".", ""]
    L += ["## Where this reproduction disagrees with the paper", "",
          disagreement_sentence(rows) + " "
          "The absolute errors depend on "
          "parameters the paper does not state (PI gains, omega_v, the regularisation, the "
          "PID's structure), Table 3 has no units and is not one signal's statistics (claim "
          "10). The comparison is therefore made on the relations the paper claims, above.", ""]
    v = versions()
    L += ["## Provenance", "",
          f"Wall time {wall:.0f} s. Commit {v['git_commit']} (tree "
          f"{'dirty: uncommitted changes' if v['git_dirty'] else 'clean'}). Versions: "
          + ", ".join(f"{k} {val}" for k, val in v.items() if k not in ("git_commit", "git_dirty"))
          + f". Gains file {g['path']}.", ""]
    return "\n".join(L)


def tricycle_markdown(rows):
    head = ["curve", "controller", "(31)", "limit", "outcome", "t_end [s]", "MAE [cm]",
            "RMSE", "STD", "MAX", "max |gamma| [deg]", "after 5 s", "peak |yaw rate| [rad/s]"]
    lines = ["# The differential and the tricycle form of the LPC under the steering limit", "",
             "LPC (26) on the drive unit's controlled point, and the tricycle form (30)-(32) on "
             "the body's (a ahead of the rear axle) with its steering loop w = (u/L_b) sin gamma "
             "+ K_gamma (gamma_ref - gamma), K_gamma = 30 1/s (sources/agv_laws/tricycle.py); "
             "every run starts with its own controlled point on the first desired point, heading "
             "along the tangent (reading D: the tricycle form's point is on the body, 0.92 m "
             "behind the drive unit); "
             "(31) 1 = sqrt(u1² + u2²), 2 = as printed sqrt((u1² + u2²)/2). Errors: the default "
             "error definition, of each controller's own controlled point.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append("| " + " | ".join([
            r["trajectory"], r["controller"], str(r["speed_form"]), r["limit"], r["reason"],
            f"{r['t_end_s']:g}", *[f"{r[f'{k}_cm']:.3g}" for k in TABLE_METRICS],
            f"{r['gamma_max_deg']:.1f}", f"{r['gamma_max_after_5s_deg']:.1f}",
            f"{r['yaw_peak_rad_s']:.3g}"]) + " |")
    return "\n".join(lines) + "\n"


def write_paper(out, results, curves, gains, wall):
    """Write ``results/paper/`` (or ``out``) atomically; return the Table 3 rows of the
    default error definition."""
    from .defaults import DEFAULTS
    from .gains import load_gains
    from .paper_figures import write_figures
    default = (DEFAULTS["start"], DEFAULTS["error"], A_READINGS[0])
    tables = {e: table3_rows(results, curves, e) for e in (default[1],) + tuple(
        x for x in ERRORS if x != default[1])}
    readings = readings_rows(results, gains, curves)
    steer = steer_rows(results, curves, default[1])
    g = load_gains(gains)
    with atomic_dir(out) as tmp:
        (tmp / "table3.md").write_text(table3_markdown(tables, curves))
        (tmp / "table3.csv").write_text(_csv([r for rows in tables.values() for r in rows]))
        (tmp / "readings.md").write_text(readings_markdown(readings, curves, default, g["path"]))
        (tmp / "readings.csv").write_text(_csv(readings))
        (tmp / "tricycle.md").write_text(tricycle_markdown(steer))
        (tmp / "tricycle.csv").write_text(_csv(steer))
        write_figures(results, curves, default[1], tmp)
        (tmp / "REPORT.md").write_text(report(results, curves, tables, readings, steer, g, wall,
                                              default))
        summary = {"/".join(str(k) for k in key): {kk: r[kk] for kk in
                                                   ("errors", "completed", "reason", "t_end")}
                   for key, r in sorted(results.items(), key=lambda kv: str(kv[0]))}
        (tmp / "summary.json").write_text(json.dumps({"runs": summary}, indent=1,
                                                     sort_keys=True, default=str) + "\n")
    return tables[default[1]]


def write_partial(out, results, total, wall):
    """What an interrupted ``paper`` finished: the completed runs' metrics (``out`` is a
    separate ``.partial`` directory; the committed results stay)."""
    with atomic_dir(out) as tmp:
        summary = {"/".join(str(k) for k in key): {kk: r[kk] for kk in
                                                   ("errors", "completed", "reason", "t_end")}
                   for key, r in results.items()}
        (tmp / "summary.json").write_text(json.dumps({"finished_runs": len(results),
                                                      "of": total, "wall_s": wall,
                                                      "runs": summary}, indent=1,
                                                     sort_keys=True, default=str) + "\n")
        (tmp / "PARTIAL.md").write_text(
            f"# Interrupted paper run\n\n{len(results)} of {total} runs finished in "
            f"{wall:.0f} s; their metrics are in summary.json. Run `python -m orchestrator "
            "paper` again for the full results.\n")
