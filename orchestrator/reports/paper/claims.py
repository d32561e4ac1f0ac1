"""The paper's claims as rules: each ``*_verdict`` decides one claim of REPORT.md from the
numbers it is given, against a named threshold defined here, and returns data only (the
verdict and the numbers it compared, as named records); no sentence is built here
(:mod:`orchestrator.reports.paper.report` renders them; tests/reports/test_paper_report.py changes
the numbers and sees the verdict change).

Numbers in cm unless stated (the paper prints no units; its 40 cm loss threshold suggests
cm), YAR in rad/s.
"""

import math

import numpy as np

from orchestrator.defaults import ERRORS as ERROR_COLUMN  # error definition -> recorded column
from orchestrator.reports.paper.jobs import CURVES, GAMMA_LIMIT, K_VALUES, LATER, PID_GAIN_FACTORS, STARTS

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
# [s] claim 4's stationary error is the mean |e| after this time (the K-sensitivity runs
# start off the path; by 20 s every K has joined it)
STATIONARY_AFTER = 20.0

def cm(metrics, name):
    """Metric ``name`` of a metrics dict in the report's units (cm; YAR in rad/s)."""
    return metrics[name] if name == "YAR" else 100.0 * metrics[name]


def improvement(lpc, pid):
    """LPC's improvement over the PID [%]: (PID - LPC) / PID * 100."""
    return 100.0 * (pid - lpc) / pid if pid else float("nan")


def verdict_word(ok):
    """The word REPORT.md prints for a claim decided ``ok``."""
    return "**confirmed**" if ok else "**not confirmed**"


def yes_no(ok):
    """A table cell for a Boolean."""
    return "yes" if ok else "no"


# ------------------------------------------------------------------------------ closeness

def cell(row, m, ctrl):
    """Metric ``m`` of controller ``ctrl`` in a Table 3 row (cm; YAR in rad/s)."""
    return row[f"{m}_{ctrl}_{'rad_s' if m == 'YAR' else 'cm'}"]


def fmt_number(x, spec=".3g"):
    """A number as the reports print it (Booleans as yes/no, inf as a lost track)."""
    if isinstance(x, bool):
        return yes_no(x)
    if isinstance(x, float) and math.isinf(x):
        return "inf (a run lost the track)"
    return format(x, spec)


def all_better_verdict(rows):
    """``(ok, curves)``: the LPC beats the PID (improvement > 0 %) on every Table-3 metric of
    every curve; ``curves``: one record per curve, ``{"curve", "metrics": {metric: {"lpc",
    "pid", "improvement_pct"}}, "not_better": [metric, ...], "pid_completed"}``."""
    ok = all(r[f"{m}_improvement_pct"] > 0 for r in rows for m in TABLE_METRICS)
    curves = []
    for r in rows:
        curves.append({"curve": r["trajectory"], "pid_completed": r["pid_completed"],
                       "metrics": {m: {"lpc": cell(r, m, "lpc"), "pid": cell(r, m, "pid"),
                                       "improvement_pct": r[f"{m}_improvement_pct"]}
                                   for m in TABLE_METRICS},
                       "not_better": [m for m in TABLE_METRICS
                                      if not r[f"{m}_improvement_pct"] > 0]})
    return ok, curves


def after_startup(results, curves, error, t0=LATER):
    """{curve: {ctrl: metrics in cm}} of the main runs over t > t0 only (the tracking after the
    start-up), from the recorded columns."""
    from orchestrator.outputs.metrics import tracking_metrics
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
    """``(wins, total, compared)``: the (curve, metric) pairs where the LPC's value is below
    the PID's after the start-up; ``compared``: ``{curve: {metric: {"lpc", "pid",
    "lpc_better"}}}`` of the Table-3 metrics."""
    compared = {c: {k: {"lpc": t["lpc"][k], "pid": t["pid"][k],
                        "lpc_better": t["lpc"][k] < t["pid"][k]} for k in TABLE_METRICS}
                for c, t in table.items()}
    wins = sum(v["lpc_better"] for t in compared.values() for v in t.values())
    return wins, len(TABLE_METRICS) * len(table), compared


def smallest_verdict(rows, ctrl):
    """``(ok, maes)``: the lemniscate has the smallest MAE for controller ``ctrl``;
    ``maes``: ``{curve: MAE [cm]}`` in the rows' order."""
    maes = {r["trajectory"]: r[f"MAE_{ctrl}_cm"] for r in rows}
    smallest = min(maes, key=maes.get)
    return smallest == "lemniscate", maes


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
    """``(ok, per_k)``: larger K settles no slower and leaves no more error after
    STATIONARY_AFTER (K in K_VALUES order: ``settle`` and ``late`` must both be
    non-increasing); ``per_k``: ``[{"K", "settle_s", "late_cm"}]``."""
    ok = all(a >= b for a, b in zip(settle, settle[1:])) and \
        all(a >= b for a, b in zip(late, late[1:]))
    return ok, [{"K": k, "settle_s": s, "late_cm": m} for k, s, m in zip(K_VALUES, settle, late)]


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


LYAPUNOV_GRADES = ("confirmed", "partly confirmed", "not confirmed")


def lyapunov_verdict(stats):
    """The claim "V decreases" (34)-(36), graded (one of LYAPUNOV_GRADES): ``confirmed`` if V
    never rises; ``partly confirmed`` if it rises on some steps but ends below its start and
    stays below its start after LATER; else ``not confirmed``."""
    if all(s["fraction_increasing"] == 0 for s in stats):
        return "confirmed"
    if all(s["V_end_m2"] < s["V_start_m2"] and s["V_max_late_m2"] < s["V_start_m2"] for s in stats):
        return "partly confirmed"
    return "not confirmed"


def paper_table_consistency():
    """Rows of the paper's Table 3 where STD > RMSE, impossible for one signal under (46),
    (48) (RMSE^2 = ME^2 + STD^2, so STD <= RMSE): ``[{"curve", "controller", "STD",
    "RMSE"}]``."""
    return [{"curve": c, "controller": ctrl, "STD": PAPER_TABLE3[c][ctrl]["STD"],
             "RMSE": PAPER_TABLE3[c][ctrl]["RMSE"]} for c in CURVES for ctrl in ("lpc", "pid")
            if PAPER_TABLE3[c][ctrl]["STD"] > PAPER_TABLE3[c][ctrl]["RMSE"]]


def max_timing(results, curves, error):
    """``[{"curve", "MAX_cm", "t_s", "start_up"}]`` of the default LPC runs: the MAX, when it
    occurs, and whether that is in the start-up (t <= LATER)."""
    out = []
    for c in curves:
        r = results[("main", c, "lpc")]
        t = r[f"t_max_{error}"]
        out.append({"curve": c, "MAX_cm": cm(r["errors"][error], "MAX"), "t_s": t,
                    "start_up": t <= LATER})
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
    """``(curves, summary)``: for each curve a record ``{"curve", "lpc_MAE_cm", "factors":
    [{"factor", "MAE_cm", "finished"}], "falls_up_to"`` (the factor up to which the finished
    PID's MAE falls), ``"after": [{"factor", "finished"}]`` (the factors beyond it: the MAE
    rises, or the track is lost), ``"beats_at"`` (the factors where the finished PID's MAE
    is below the LPC's)``}``; ``summary``: ``{"curves", "lpc_leads", "pid_beats"}``, the
    curves on which the LPC leads at the run's gains (factor 1) and on which a scaled PID
    beats it."""
    curves, lead, overtaken = [], 0, 0
    for c, (rows, lpc) in scaling.items():
        falls = rows[0][0]
        for (f0, m0, ok0), (f1, m1, ok1) in zip(rows, rows[1:]):
            if not (ok0 and ok1 and m1 < m0):
                break
            falls = f1
        beats = [f for f, mae, ok in rows if ok and mae < lpc]
        lead += not (rows[0][2] and rows[0][1] < lpc)
        overtaken += bool(beats)
        curves.append({"curve": c, "lpc_MAE_cm": lpc, "falls_up_to": falls, "beats_at": beats,
                       "factors": [{"factor": f, "MAE_cm": mae, "finished": ok}
                                   for f, mae, ok in rows],
                       "after": [{"factor": f, "finished": ok} for f, m, ok in rows if f > falls]})
    return curves, {"curves": len(scaling), "lpc_leads": lead, "pid_beats": overtaken}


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


def turning_radius(L_b, gamma_limit=GAMMA_LIMIT):
    """[m] the smallest steady turning radius of the drive unit L_b [m] ahead of the rear
    axle with |gamma| <= ``gamma_limit``: L_b / sin(gamma_limit) (a curve tighter than this
    cannot be kept under the limit)."""
    return L_b / math.sin(gamma_limit)


def at_bound(value, bounds, fraction=0.01):
    """True if ``value`` lies within ``fraction`` of the range from a bound ``(lo, hi)``."""
    lo, hi = bounds
    return min(value - lo, hi - value) <= fraction * (hi - lo)


# -------------------------------------------------------------------------------- REPORT.md
