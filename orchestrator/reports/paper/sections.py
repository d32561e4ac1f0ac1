"""The sections of REPORT.md (:func:`orchestrator.reports.paper.report.report` puts them
together): the reading used, the poorly tuned PID, the steering limit and the parameters the
paper does not state, with where this reproduction disagrees and the provenance. Every
sentence is computed from the numbers (:mod:`orchestrator.reports.paper.claims`).
"""

import math
import sys
from dataclasses import dataclass

from orchestrator.reports.paper.claims import (START_LETTERS, TABLE_METRICS, at_bound, fmt_number,
                                               kept_under_limit, speed_form_verdict, tightest_radius,
                                               turning_radius)
from orchestrator.reports.paper.jobs import A_READINGS, GAMMA_LIMIT, POOR_PID
from orchestrator.reports.paper.readings import default_verdict, rank_readings


def _limit(x):
    """A limit as the FMUs apply it: the largest double (their "no limit" default) as inf."""
    return str(math.copysign(math.inf, x) if abs(x) >= sys.float_info.max else x)


def cell_ratios(rows):
    """``[(ratio this/paper, curve, controller, metric)]`` over the Table-3 cells of ``rows``
    (:func:`orchestrator.reports.paper.report.table3_rows`), smallest ratio first."""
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


def reading_section(readings, default):
    """REPORT.md: the reading of the paper used here, from the ranked readings."""
    L = []
    L += ["## The reading of the paper used here", "",
          "The paper leaves open where the vehicle starts and what its \"guidance error\" is; "
          "it prints a = 0.08 cm. Each reading was run (readings.md) and ranked by how close the "
          "LPC's Table 3 comes to the paper's, then by the paper's qualitative cues:", ""]
    for i, r in enumerate(rank_readings(readings)[:4], 1):
        L.append(f"{i}. {r['letter']} {r['start']}, {r['error']} error, a = {r['a_m']:g} m: "
                 f"{r['cues']}/{r['n_cues']} cues, closeness {fmt_number(r['closeness'])} "
                 f"(LPC cells {fmt_number(r['closeness_lpc'])}).")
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
             f"{fmt_number(min(r['closeness'] for r in a_small))}, against "
             f"{fmt_number(min(r['closeness'] for r in readings if r['a_m'] == A_READINGS[0]))}.")
    L.append("")
    return L


def poor_pid_section(results, curves):
    """REPORT.md: the poorly tuned PID (Figures 7-9)."""
    L = []
    L += ["## Poorly tuned PID (Figures 7-9)", "",
          f"PID with Kp = {POOR_PID['Kp']}, Ki = {POOR_PID['Ki']}, Kd = {POOR_PID['Kd']} "
          "(`scenarios/pid_poor_lemniscate.toml` for the lemniscate):"]
    for c in curves:
        p = results[("poor", c)]
        L.append(f"- {c}: {p['reason']} at t = {p['t_end']:g} s ({p['message'] or 'no message'}).")
    L.append("")
    return L


def steering_section(results, curves, steer):
    """REPORT.md: the steering limit and the tricycle form."""
    L = []
    radius = tightest_radius(results, curves)
    L_b = results[("main", curves[0], "lpc")]["parameters"]["plant"]["L_b"]
    r_min, limit_deg = turning_radius(L_b), math.degrees(GAMMA_LIMIT)
    tighter = [c for c, rr in radius.items() if rr < r_min]
    L += ["## Steering limit and the tricycle form of the LPC", "",
          f"A tricycle whose drive unit is L_b = {L_b:.1f} m ahead of the rear axle turns its "
          f"drive unit on a steady radius of at least L_b/sin(gamma_max), {r_min:.2f} m for "
          f"|gamma| <= {limit_deg:.0f}°. Smallest radius of curvature: "
          + ", ".join(f"{c} {rr:.3g} m" for c, rr in radius.items())
          + f"; tighter than {r_min:g} m: {', '.join(tighter) or 'none'}. With the steering "
          f"limit of Algorithm 1 (±{limit_deg:.0f}°, constraint (9)):", ""]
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
    from orchestrator.defaults import DEFAULTS
    from orchestrator.reports.paper.gains import kgamma_table, kgamma_verdict
    L.append("- The tricycle form's MAE against its unpublished steering-loop gain K_gamma "
             f"(tricycle.md): {kgamma_verdict(kgamma_table(results, curves, DEFAULTS['error']))}.")
    L += ["", "Table and figures: [tricycle.md](tricycle.md), steering_limit.png, "
          "fig10t-12t (tricycle form, Figures 10-12 style).", ""]
    return L


def parameters_section(paper, rows, v):
    """REPORT.md: the parameters the paper does not state, where this reproduction
    disagrees, and the provenance (``v``: the versions)."""
    results, curves, g, wall, default = paper.results, paper.curves, paper.g, paper.wall, paper.default
    L = []
    error = default[1]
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
          f"| steering limits gamma_min, gamma_max | {_limit(p['plant']['gamma_min'])}, "
          f"{_limit(p['plant']['gamma_max'])} rad | none by default; see above |",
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
    from orchestrator.reports.paper.animations import animations_markdown
    L += animations_markdown(curves)
    L += ["## Provenance", "",
          f"Wall time {wall:.0f} s. Commit {v['git_commit']} (tree "
          f"{'dirty: uncommitted changes' if v['git_dirty'] else 'clean'}). Versions: "
          + ", ".join(f"{k} {val}" for k, val in v.items() if k not in ("git_commit", "git_dirty"))
          + f". Gains file {g['path']}.", ""]
    return L


@dataclass
class Paper:
    """What REPORT.md is written from: the job ``results`` of ``curves``, Table 3 of each
    error definition (``tables``), the ``readings`` and ``steer`` rows, the run's gains file
    ``g`` as :func:`orchestrator.tuning.gains.load_gains` read it, the ``wall`` time and the
    ``default`` reading (start, error definition, A reading)."""
    results: dict
    curves: list
    tables: dict
    readings: list
    steer: list
    g: dict
    wall: float
    default: tuple
