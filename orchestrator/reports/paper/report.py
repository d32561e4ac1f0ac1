"""The text of ``results/paper/``: Table 3, the tricycle comparison and REPORT.md, from the
job results of :mod:`orchestrator.reports.paper.run`.

Every verdict and every comparative sentence is computed from the numbers printed beside
it, by the rules of :mod:`orchestrator.reports.paper.claims`; the readings evidence is
:mod:`orchestrator.reports.paper.readings`.
"""

import csv
import io
import json
import math

from orchestrator.files import atomic_dir
from orchestrator.outputs.results import jsonable
from orchestrator.reports.paper.claims import (METRICS, PAPER_TABLE3, TABLE_METRICS, cell, cm, fmt_number,
                                               improvement, steer_rows, verdict_word)
from orchestrator.reports.paper.jobs import A_READINGS, ERRORS, OFF_PATH_START, PID_GAIN_FACTORS
from orchestrator.reports.paper.sections import (Paper, parameters_section, poor_pid_section, reading_section,
                                                 steering_section)
from orchestrator.reports.paper.verdicts import claims
from orchestrator.reports.paper.readings import closeness, readings_markdown, readings_rows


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


def table3_markdown(tables, curves):
    out = ["# Table 3: this reproduction next to the paper", "",
           "Under the default reading (README, \"Model choices\"). Errors in cm (the paper prints "
           "no units; its 40 cm loss threshold suggests cm), YAR in rad/s. The guidance error is "
           "signed, so its ME is the mean offset from the path and STD the spread about it; the "
           "tracking error is a distance, so its ME equals its MAE.", ""]
    for error, rows in tables.items():
        table = {r["trajectory"]: {ctrl: {m: cell(r, m, ctrl) for m in TABLE_METRICS}
                                   for ctrl in ("lpc", "pid")} for r in rows}
        out += [f"## {error.capitalize()} error", "",
                f"Closeness to the paper's table (RMS of log10 ratios, 24 cells): "
                f"{fmt_number(closeness(table, curves) if len(curves) == 3 else math.nan)}.", "",
                "| Trajectory | Metric | LPC (this) | PID (this) | LPC better by | LPC (paper) | "
                "PID (paper) | paper: LPC better by |", "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            for m in METRICS:
                unit = "rad/s" if m == "YAR" else "cm"
                this = (f"{cell(r, m, 'lpc'):.4g} | {cell(r, m, 'pid'):.4g} | "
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

def claims_json(claim_list):
    """``claims.json``: every :class:`Claim` record of REPORT.md (key, verdict, rule,
    comparison, thresholds, numbers), strict JSON with sorted keys, in REPORT.md's order."""
    from dataclasses import asdict
    return json.dumps(jsonable({"claims": [asdict(c) for c in claim_list]}), indent=1,
                      sort_keys=True, allow_nan=False) + "\n"


def claims_markdown(claim_list, curves, g):
    """The numbered claims of REPORT.md, rendered from their :class:`Claim` records (the
    numbers, verdicts and thresholds of :func:`orchestrator.reports.paper.verdicts.claims`)."""
    L = []
    for c in claim_list:
        L += _RENDER[c.key](c, c.numbers, c.thresholds, curves, g)
    return L


def _claim_1(c, n, th, curves, g):
    parts = [f"{r['curve']}: " + ", ".join(
        f"{m} {v['lpc']:.3g} vs {v['pid']:.3g} ({v['improvement_pct']:+.0f} %)"
        for m, v in r["metrics"].items())
        + (f" — not better on {', '.join(r['not_better'])}" if r["not_better"] else "")
        + ("" if r["pid_completed"] else " (the PID lost the track)") for r in n["curves"]]
    late = n["late"]
    late_text = "; ".join(f"{k}: " + ", ".join(f"{m} {v['lpc']:.3g} vs {v['pid']:.3g}"
                                                for m, v in t.items())
                          for k, t in late["metrics"].items())
    return ([f"1. *LPC better than PID on every metric and curve* ({n['error']} error): "
             f"{verdict_word(c.verdict)}."] + [f"   - {p}." for p in parts]
            + [f"   After the start-up (t > {th['LATER']:g} s) the LPC is better on "
               f"{late['wins']} of {late['pairs']} (curve, metric) pairs: {late_text}."])


def _claim_2(c, n, th, curves, g):
    maes = ", ".join(f"{k} {v:.3g}" for k, v in n["MAE_cm"].items())
    return [f"{c.key}. *Lemniscate has the smallest errors* ({n['controller'].upper()}): "
            f"{verdict_word(c.verdict)} — MAE {maes}."]


def _claim_3(c, n, th, curves, g):
    target, tol = th["ELLIPSE_CLAIM"]
    return [f"3. *Ellipse: LPC improves MAE by about {target:g} %* (within ±{tol:g} "
            f"points): {verdict_word(c.verdict)} — this reproduction {n['improvement_pct']:.1f} %, "
            f"the paper's own Table 3 {n['paper_improvement_pct']:.1f} %."]


def _k_text(ks, th):
    return (f"time to stay within {100 * th['SETTLE_TOL']:g} cm "
            + ", ".join(f"K={r['K']}: {r['settle_s']:.2f} s" for r in ks)
            + f"; mean |e| after {th['STATIONARY_AFTER']:g} s "
            + ", ".join(f"K={r['K']}: {r['late_cm']:.3g}" for r in ks))


def _claim_4(c, n, th, curves, g):
    return (["4. *Larger K converges faster with less stationary error* (Figures 16-18, off-path "
             "starts " + ", ".join(f"{k} {OFF_PATH_START[k]}" for k in curves)
             + f"; {n['error']} error):"]
            + [f"   - {k}: {_k_text(v['K'], th)} → {verdict_word(v['verdict'])}."
               for k, v in n["curves"].items()]
            + [f"   Overall: {verdict_word(c.verdict)}. The paper's own texts disagree on the "
               "speed: for the circle it writes that with K = 0.5 \"the response is even "
               "quicker\", for the ellipse \"the larger the gain of the LPC the slower it is to "
               "join the reference\", and it concludes that K > 1 gives the faster response."])


_LYAPUNOV_TEXT = {  # claim 5's grade -> what it means
    "confirmed": "V never increases",
    "partly confirmed": "V is not monotone, but on every curve it ends below its start and "
                        "stays below it after {LATER:g} s",
    "not confirmed": "on some curve V does not stay below its start"}


def _claim_5(c, n, th, curves, g):
    later = th["LATER"]
    L = ["5. *The Lyapunov function decreases* (34)-(36):"]
    for k, s in n["stats"].items():
        L.append(f"   - {k}: V from {s['V_start_m2']:.3g} to {s['V_end_m2']:.3g} m² (at most "
                 f"{s['V_max_late_m2']:.3g} after {later:g} s); it rises on "
                 f"{100 * s['fraction_increasing']:.1f} % of the steps, at most by "
                 f"{s['largest_increase_m2']:.3g} m² (t = {s['largest_increase_at_s']:.3f} s); "
                 f"after {later:g} s on {100 * s['up_when_accelerating']:.0f} % of the steps "
                 f"where v_refd accelerates and {100 * s['up_when_decelerating']:.0f} % where "
                 "it decelerates.")
    L.append(f"   Verdict: **{c.verdict}**: {_LYAPUNOV_TEXT[c.verdict].format(**th)}. The proof "
             "assumes the wheels follow u, w exactly (33); here the PI loops and the plant's "
             "inertia lag the commands and the tracker reads the pose one step late (12).")
    return L


def _claim_6(c, n, th, curves, g):
    return [f"6. *With the gains of Table 2 the PID does not lose the track*: "
            f"{verdict_word(c.verdict)} — " + ", ".join(
                f"{k} {r['reason']} at {r['t_end']:g} s" for k, r in n["runs"].items())
            + " (this PID's structure (43) is a reading, so its gains need not transfer)."]


def _claim_7(c, n, th, curves, g):
    return [f"7. *The yaw rate is larger at the start* (Figure 13): {verdict_word(c.verdict)} — "
            f"peak |yaw rate| in the first {th['START_UP']:g} s vs after {th['LATER']:g} s: "
            + ", ".join(f"{k} {y['start']:.3g} vs {y['later']:.3g} rad/s"
                        for k, y in n["yaw_rad_s"].items())
            + "."]


def _claim_8(c, n, th, curves, g):
    return ["8. *When the LPC's MAX occurs*: " + ", ".join(
        f"{r['curve']} {r['MAX_cm']:.3g} cm at t = {r['t_s']:.3f} s "
        f"({'start-up' if r['start_up'] else 'during the tracking'})"
        for r in n["timing"]) + ("; the MAX is a start-up value on every curve"
                                 if n["all_start_up"] else "") + "."]


def _gain_text(r):
    factors = ", ".join(f"x{f['factor']:g}: {f['MAE_cm']:.3g}" + ("" if f["finished"] else " (lost)")
                        for f in r["factors"])
    trend = (f"the MAE falls with the gain up to x{r['falls_up_to']:g}"
             + (", then " + ", ".join(f"x{f['factor']:g} "
                                      f"{'rises' if f['finished'] else 'loses the track'}"
                                      for f in r["after"]) if r["after"] else ""))
    return (f"{r['curve']}: PID MAE {factors} vs LPC {r['lpc_MAE_cm']:.3g} — {trend}; "
            + (f"the PID beats the LPC at {', '.join(f'x{f:g}' for f in r['beats_at'])}"
               if r["beats_at"] else "the LPC stays better at every factor tried"))


def _claim_9(c, n, th, curves, g):
    s = n["summary"]
    return (["9. *The LPC's lead over the PID depends on the PID's gains*: the PID gains "
             f"of {g['path']} (where they sit in their bounds: table below) scaled by "
             + ", ".join(f"{f:g}" for f in PID_GAIN_FACTORS) + ":"]
            + [f"   - {_gain_text(r)}." for r in n["curves"]]
            + [f"   The LPC leads at the run's gains on {s['lpc_leads']} of {s['curves']} "
               f"curves; a PID with scaled gains beats it on {s['pid_beats']} of {s['curves']}."])


def _claim_10(c, n, th, curves, g):
    bad = ", ".join(f"{r['curve']} {r['controller'].upper()}" for r in n["std_above_rmse"])
    return [f"10. *The paper's Table 3 is not one signal's statistics*: STD > RMSE in "
            f"{len(n['std_above_rmse'])} of {n['paper_rows']} rows ({bad}), "
            "which (46) and (48) exclude (RMSE² = ME² + STD²)."]


_RENDER = {"1": _claim_1, "2a": _claim_2, "2b": _claim_2, "3": _claim_3, "4": _claim_4,
           "5": _claim_5, "6": _claim_6, "7": _claim_7, "8": _claim_8, "9": _claim_9,
           "10": _claim_10}


def report(paper, claim_list=None):
    """REPORT.md of ``paper`` (a :class:`Paper`); ``claim_list``: the :class:`Claim` records
    to render (computed when None)."""
    from orchestrator.outputs.results import versions
    results, curves, g, default = paper.results, paper.curves, paper.g, paper.default
    error = default[1]
    rows = paper.tables[error]
    L = ["# Reproduction report", "",
         "Generated by `python -m orchestrator paper` from runs of the FMUs through this "
         "project's master (Gauss-Seidel in Figure 2 order, 1 ms communication step, 40 s). "
         "Numbers in cm unless stated. Every verdict below is computed from the numbers beside "
         "it. Tables: [table3.md](table3.md) (both error definitions), [readings.md](readings.md) "
         "(the evidence for the reading), [tricycle.md](tricycle.md) (the steering limit); "
         "figures next to this file. Table 3 with four controllers (the LPC and the PID beside "
         "pure pursuit and Stanley): [../trackers/TRACKERS.md](../trackers/TRACKERS.md) "
         "(`python -m orchestrator trackers`).", ""]
    L += reading_section(paper.readings, default)
    L += ["## Claims of the paper, under this reading", ""]
    if claim_list is None:
        claim_list = claims(results, curves, rows, error, default)
    L += claims_markdown(claim_list, curves, g)
    L.append("")
    L += poor_pid_section(results, curves)
    L += steering_section(results, curves, paper.steer)
    L += parameters_section(paper, rows, versions())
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
    from orchestrator.defaults import DEFAULTS
    from orchestrator.reports.paper.figures import write_figures
    from orchestrator.tuning.gains import load_gains
    default = (DEFAULTS["start"], DEFAULTS["error"], A_READINGS[0])
    tables = {e: table3_rows(results, curves, e) for e in (default[1],) + tuple(
        x for x in ERRORS if x != default[1])}
    readings = readings_rows(results, gains, curves)
    steer = steer_rows(results, curves, default[1])
    g = load_gains(gains)
    with atomic_dir(out, "paper") as tmp:
        (tmp / "table3.md").write_text(table3_markdown(tables, curves))
        (tmp / "table3.csv").write_text(_csv([r for rows in tables.values() for r in rows]))
        from orchestrator.reports.paper.gains import k_section, kgamma_markdown
        (tmp / "readings.md").write_text(readings_markdown(readings, curves, default, g["path"])
                                         + k_section(results, gains, curves, default))
        (tmp / "readings.csv").write_text(_csv(readings))
        (tmp / "tricycle.md").write_text(tricycle_markdown(steer)
                                         + kgamma_markdown(results, curves, default[1]))
        (tmp / "tricycle.csv").write_text(_csv(steer))
        write_figures(results, curves, default[1], tmp)
        from orchestrator.reports.paper.animations import write_animations
        write_animations(results, curves, tmp)
        claim_list = claims(results, curves, tables[default[1]], default[1], default)
        paper = Paper(results=results, curves=curves, tables=tables, readings=readings, steer=steer,
                      g=g, wall=wall, default=default)
        (tmp / "REPORT.md").write_text(report(paper, claim_list))
        (tmp / "claims.json").write_text(claims_json(claim_list))
        summary = {"/".join(str(k) for k in key): {kk: r[kk] for kk in
                                                   ("errors", "completed", "reason", "t_end")}
                   for key, r in sorted(results.items(), key=lambda kv: str(kv[0]))}
        (tmp / "summary.json").write_text(json.dumps(jsonable({"runs": summary}), indent=1,
                                                     sort_keys=True, default=str,
                                                     allow_nan=False) + "\n")
    return tables[default[1]]


def write_partial(out, results, total, wall):
    """What an interrupted ``paper`` finished: the completed runs' metrics (``out`` is a
    separate ``.partial`` directory; the committed results stay)."""
    with atomic_dir(out, "paper-partial") as tmp:
        summary = {"/".join(str(k) for k in key): {kk: r[kk] for kk in
                                                   ("errors", "completed", "reason", "t_end")}
                   for key, r in results.items()}
        (tmp / "summary.json").write_text(json.dumps(jsonable({"finished_runs": len(results),
                                                               "of": total, "wall_s": wall,
                                                               "runs": summary}), indent=1,
                                                     sort_keys=True, default=str,
                                                     allow_nan=False) + "\n")
        (tmp / "PARTIAL.md").write_text(
            f"# Interrupted paper run\n\n{len(results)} of {total} runs finished in "
            f"{wall:.0f} s; their metrics are in summary.json. Run `python -m orchestrator "
            "paper` again for the full results.\n")
