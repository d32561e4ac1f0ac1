"""REPORT.md's claims of the paper as data: for each claim the numbers, the verdict, the
rule that decided it and the named thresholds that rule used (:class:`Claim`), computed by
:func:`claims` from the paper jobs' results with the rules of
:mod:`orchestrator.reports.paper.claims`. :mod:`orchestrator.reports.paper.report` renders
them; nothing there decides or compares.
"""

from dataclasses import dataclass, field

import numpy as np

from orchestrator.defaults import ERRORS as ERROR_COLUMN  # error definition -> recorded column
from orchestrator.reports.paper.claims import (ELLIPSE_CLAIM, PAPER_TABLE3, SETTLE_TOL,
                                               STATIONARY_AFTER,
                                               after_startup,
                                               after_startup_verdict, all_better_verdict,
                                               ellipse_verdict, gain_scaling, gain_scaling_verdict,
                                               k_verdict, lyapunov_stats, lyapunov_verdict,
                                               max_timing, paper_table_consistency, settle_time,
                                               smallest_verdict)
from orchestrator.reports.paper.jobs import K_VALUES, LATER, START_UP


@dataclass
class Claim:
    """One claim of the paper as REPORT.md judges it (and ``claims.json`` records it).

    ``key`` names it (``"1"``, ``"2a"``, ...); ``verdict`` is True/False, a grade of
    :data:`orchestrator.reports.paper.claims.LYAPUNOV_GRADES` (claim 5), or None for a
    finding without a verdict (claims 8, 9 and 10); ``rule`` says in words how the verdict
    follows from ``numbers``, ``comparison`` as a formula over the names of ``numbers`` and
    ``thresholds`` (the named constants the rule used, ``{name: value}``). ``numbers`` holds
    named records only (no sentence): the renderer of
    :mod:`orchestrator.reports.paper.report` makes the text.
    """

    key: str
    verdict: object
    rule: str
    comparison: str = ""
    thresholds: dict = field(default_factory=dict)
    numbers: dict = field(default_factory=dict)


def k_sensitivity(results, curves, error, after=STATIONARY_AFTER):
    """{curve: (settle times [s], mean |e| after ``after`` [cm])} of the K-sensitivity runs,
    in ``K_VALUES`` order."""
    out = {}
    for c in curves:
        settle, late = [], []
        for k in K_VALUES:
            col = results[("ksens", c, k)]["columns"]
            e = col[ERROR_COLUMN[error]]
            settle.append(settle_time(col["time"], e))
            late.append(100.0 * float(np.mean(np.abs(e[col["time"] > after]))))
        out[c] = (settle, late)
    return out


def claims(results, curves, rows, error, default):
    """The :class:`Claim` list of REPORT.md, in its order, for the Table-3 ``rows`` of the
    error definition ``error`` and the ``default`` reading."""
    out = []
    ok, per_curve = all_better_verdict(rows)
    wins, total, compared = after_startup_verdict(after_startup(results, curves, error))
    out.append(Claim("1", ok, "the LPC's improvement over the PID is > 0 % on every Table-3 "
                     "metric of every curve",
                     "all(curves[*].metrics[*].improvement_pct > 0); after the start-up: "
                     "late.wins = count(late.metrics[*][*].lpc < .pid)", {"LATER": LATER},
                     {"error": error, "curves": per_curve,
                      "late": {"wins": wins, "pairs": total, "metrics": compared}}))
    if len(curves) == 3:
        for ctrl, key in (("lpc", "2a"), ("pid", "2b")):
            ok, maes = smallest_verdict(rows, ctrl)
            out.append(Claim(key, ok, "the lemniscate has the smallest MAE of the three curves",
                             "argmin(MAE_cm) == 'lemniscate'",
                             numbers={"controller": ctrl, "MAE_cm": maes}))
    if "ellipse" in curves:
        ok, imp = ellipse_verdict(rows)
        r = next(r for r in rows if r["trajectory"] == "ellipse")
        out.append(Claim("3", ok, "|improvement - 65 %| <= the tolerance",
                         "abs(improvement_pct - ELLIPSE_CLAIM[0]) <= ELLIPSE_CLAIM[1]",
                         {"ELLIPSE_CLAIM": ELLIPSE_CLAIM},
                         {"improvement_pct": imp,
                          "paper_improvement_pct": r["MAE_improvement_paper_pct"]}))
    per_k = {}
    for c, (settle, late) in k_sensitivity(results, curves, error).items():
        ok, ks = k_verdict(settle, late)
        per_k[c] = {"verdict": ok, "K": ks}
    out.append(Claim("4", all(v["verdict"] for v in per_k.values()),
                     "with K increasing, the time to stay within SETTLE_TOL and the mean |e| "
                     "after STATIONARY_AFTER are both non-increasing, on every curve",
                     "all(curves[c].verdict), curves[c].verdict = settle_s and late_cm "
                     "non-increasing in K", {"SETTLE_TOL": SETTLE_TOL,
                                             "STATIONARY_AFTER": STATIONARY_AFTER},
                     {"error": error, "curves": per_k}))
    stats = {}
    for c in curves:
        col = results[("main", c, "lpc")]["columns"]
        stats[c] = lyapunov_stats(col["time"], col["tracker.V"], col["planner.v_refd"])
    out.append(Claim("5", lyapunov_verdict(list(stats.values())),
                     "confirmed if V never rises; partly if it ends and stays below its start "
                     "after LATER; else not",
                     "all(fraction_increasing == 0) -> confirmed; all(V_end_m2 < V_start_m2 and "
                     "V_max_late_m2 < V_start_m2) -> partly confirmed; else not confirmed",
                     {"LATER": LATER}, {"stats": stats}))
    t2 = {c: results[("reading", *default, c, "pid", "paper")] for c in curves}
    out.append(Claim("6", all(r["completed"] for r in t2.values()),
                     "the PID with Table 2's gains completes every curve",
                     "all(runs[*].completed)",
                     numbers={"runs": {c: {"reason": r["reason"], "t_end": r["t_end"],
                                           "completed": r["completed"]} for c, r in t2.items()}}))
    yaw = {c: {"start": results[("main", c, "lpc")]["yaw_start"],
               "later": results[("main", c, "lpc")]["yaw_later"]} for c in curves}
    out.append(Claim("7", all(y["start"] > y["later"] for y in yaw.values()),
                     "the LPC's peak |yaw rate| in the first START_UP exceeds its peak after LATER "
                     "on every curve", "all(yaw[*].start > yaw[*].later)",
                     {"START_UP": START_UP, "LATER": LATER}, {"yaw_rad_s": yaw}))
    timing = max_timing(results, curves, error)
    out.append(Claim("8", None, "a MAX at t <= LATER is a start-up value",
                     "timing[*].start_up = timing[*].t_s <= LATER", {"LATER": LATER},
                     {"timing": timing, "all_start_up": all(t["start_up"] for t in timing)}))
    per_gain, summary = gain_scaling_verdict(gain_scaling(results, curves, error))
    out.append(Claim("9", None, "where the scaled PID's MAE falls and where it is below the "
                     "LPC's", "falls_up_to = the last factor of a run of finished, falling "
                     "MAE_cm; beats_at = factors with finished and MAE_cm < lpc_MAE_cm",
                     numbers={"curves": per_gain, "summary": summary}))
    out.append(Claim("10", None, "STD <= RMSE for one signal, by (46) and (48)",
                     "rows of the paper's Table 3 with STD > RMSE",
                     numbers={"std_above_rmse": paper_table_consistency(),
                              "paper_rows": sum(len(v) for v in PAPER_TABLE3.values())}))
    return out
