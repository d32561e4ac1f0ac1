"""The paper's results against the gains it does not publish: the LPC's K under every reading
(readings.md) and the tricycle form's steering-loop gain K_gamma (tricycle.md, REPORT.md).

Each verdict is computed from the numbers it prints (tests/reports/test_readings_across_gains.py
feeds altered ones).
"""

import math

from orchestrator.reports.paper.claims import START_LETTERS, fmt_number
from orchestrator.reports.paper.jobs import A_READINGS, ERRORS, KGAMMA_VALUES, READING_K, STARTS
from orchestrator.reports.paper.readings import _table_of, closeness

DEFAULT_K = 1.5  # [1/s] the LPC's K of the readings' own runs (the FMU default, params.LPC_K)
DEFAULT_K_GAMMA = 30.0  # [1/s] the tricycle form's K_gamma of tricycle.md (params.TRI_K_GAMMA)
SENSITIVE = 2.0  # a largest/smallest MAE ratio over the gains tried above this: "depends"


def k_dependence(results, gains, curves):
    """``{K: {(start, error, a): closeness of the LPC cells}}`` for K in :data:`READING_K` and
    the readings' own K (the runs of the readings evidence)."""
    out = {}
    for k in sorted((DEFAULT_K, *READING_K)):
        out[k] = {}
        for start in STARTS:
            for error in ERRORS:
                for a in A_READINGS:
                    if k == DEFAULT_K:
                        key = lambda c, ctrl: ("reading", start, error, a, c, ctrl, gains)  # noqa: E731
                    else:
                        key = lambda c, ctrl: ("readingK", start, error, a, c, k)  # noqa: E731
                    table = _table_of(results, key, error, curves, ("lpc",))
                    out[k][(start, error, a)] = closeness(table, curves, ("lpc",))
    return out


def k_verdict(dependence, default):
    """At which K the default reading is the closest of all readings (by its LPC cells), and
    which reading is at the others, with the numbers."""
    name = lambda r: f"{START_LETTERS[r[0]]}/{r[1]}/a={r[2]:g}"  # noqa: E731
    best = {k: min(row, key=row.get) for k, row in dependence.items()}
    ours = [k for k in dependence if best[k] == default]
    others = [k for k in dependence if best[k] != default]
    text = (f"The default reading ({name(default)}) is the closest at K = "
            f"{', '.join(f'{k:g}' for k in ours)}" if ours else
            f"The default reading ({name(default)}) is the closest at no K tried")
    if others:
        text += "; at " + "; ".join(
            f"K = {k:g} {name(best[k])} is closer ({dependence[k][best[k]]:.3f} against "
            f"{dependence[k][default]:.3f})" for k in others)
    spread = [dependence[k][default] for k in dependence]
    return (text + f". Its own closeness ranges {min(spread):.3f}-{max(spread):.3f} over K = "
            f"{', '.join(f'{k:g}' for k in dependence)}: the choice of the reading "
            f"{'depends' if others else 'does not depend'} on the unpublished K.")


def _k_section(dependence, default, n_curves):
    head = ["K [1/s]", "closest reading", "its closeness (LPC)", "default's closeness (LPC)",
            "default's rank"]
    lines = ["## The reading against the LPC's gain K", "",
             "The paper gives no K for Table 3; the readings above use the FMU's K = "
             f"{DEFAULT_K:g}. The same readings with the LPC at other K (closeness of the "
             f"{4 * n_curves} LPC cells; the PID's cells do not depend on K):", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, row in dependence.items():
        order = sorted(row, key=row.get)
        best = order[0]
        lines.append(f"| {k:g} | {START_LETTERS[best[0]]} {best[0]}/{best[1]}/a={best[2]:g} | "
                     f"{fmt_number(row[best])} | {fmt_number(row[default])} | "
                     f"{order.index(default) + 1} of {len(order)} |")
    return lines + ["", k_verdict(dependence, default), ""]


def kgamma_table(results, curves, error):
    """``{curve: {K_gamma: MAE [cm] or None (track lost)}}`` of the tricycle form under the
    steering limit (the default K_gamma's run is tricycle.md's own)."""
    out = {}
    for c in curves:
        out[c] = {}
        for kg in sorted((DEFAULT_K_GAMMA, *KGAMMA_VALUES)):
            key = (("steer", c, "lpc-tricycle", True, 1) if kg == DEFAULT_K_GAMMA
                   else ("kgamma", c, kg))
            r = results[key]
            out[c][kg] = 100 * r["errors"][error]["MAE"] if r["completed"] else None
    return out


def kgamma_verdict(table):
    """Per curve: how far the MAE moves over the K_gamma tried (largest/smallest), and whether
    that is more than :data:`SENSITIVE`."""
    parts = []
    for c, row in table.items():
        done = {k: v for k, v in row.items() if v is not None}
        lost = [k for k, v in row.items() if v is None]
        if not done:
            parts.append(f"{c}: lost at every K_gamma")
            continue
        lo, hi = min(done, key=done.get), max(done, key=done.get)
        ratio = done[hi] / done[lo] if done[lo] > 0 else math.inf
        parts.append(f"{c}: {fmt_number(done[lo])} cm at K_gamma = {lo:g} to "
                     f"{fmt_number(done[hi])} cm at {hi:g} (x{ratio:.3g}, "
                     f"{'depends' if ratio > SENSITIVE or lost else 'hardly depends'})"
                     + (f", lost at K_gamma = {', '.join(f'{k:g}' for k in lost)}" if lost else ""))
    return "; ".join(parts)


def kgamma_markdown(results, curves, error):
    """tricycle.md's section on K_gamma."""
    table = kgamma_table(results, curves, error)
    gains = list(next(iter(table.values())))
    lines = ["", "## The tricycle form against its steering-loop gain K_gamma", "",
             f"K_gamma is not in the paper; the table above uses {DEFAULT_K_GAMMA:g} 1/s. The "
             "tricycle form (31 = 1) under the ±90° limit, the same start, MAE [cm] of the "
             "default error (— = track lost):", "",
             "| curve | " + " | ".join(f"K_gamma = {k:g}" for k in gains) + " |",
             "|---|" + "---|" * len(gains)]
    for c, row in table.items():
        lines.append(f"| {c} | " + " | ".join("—" if v is None else fmt_number(v)
                                              for v in row.values()) + " |")
    return "\n".join(lines + ["", f"The MAE against K_gamma: {kgamma_verdict(table)}.", ""])


def k_section(results, gains, curves, default):
    """readings.md's section on K (text to append)."""
    return "\n" + "\n".join(_k_section(k_dependence(results, gains, curves), default, len(curves)))
