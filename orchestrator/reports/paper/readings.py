"""The readings evidence of ``results/paper/readings.md``: which reading of the paper's
open points (start pose, error definition, sensor offset) comes closest to its Table 3,
ranked by rules computed from the numbers (:func:`rank_readings`, :func:`default_verdict`).
"""

import math

from orchestrator.reports.paper.claims import (METRICS, PAPER_TABLE3, START_LETTERS, TABLE_METRICS, fmt_number,
                                               yes_no, cm)
from orchestrator.reports.paper.jobs import A_READINGS, CURVES, ERRORS, LATER, START_UP, STARTS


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
    return math.sqrt(math.fsum(x * x for x in logs) / len(logs))  # fsum: the same on every CPython


def _table_of(results, key_of, error, curves, controllers=("lpc", "pid")):
    """{curve: {ctrl: metrics in cm or None}} of the runs ``key_of(curve, ctrl)``."""
    out = {}
    for c in curves:
        out[c] = {}
        for ctrl in controllers:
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
                key = lambda c, ctrl: ("reading", start, error, a, c, ctrl, gains)  # noqa: E731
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
                 fmt_number(r["closeness"]), fmt_number(r["closeness_lpc"]), f"{r['cues']}/{r['n_cues']}",
                 *[yes_no(r[k]) for k in cue_names],
                 *[fmt_number(r[f"lpc_MAX_{c}_cm"]) for c in curves], f"{r['w_peak_rad_s']:.3g}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", default_verdict(rows, *default), ""]
    return "\n".join(lines)


# -------------------------------------------------------------------------------- Table 3
