"""``results/realism/``: REALISM.md, realism.csv, realism.png and realism.json from the rows
of :mod:`orchestrator.reports.realism`.

Every verdict is computed by a function below from the cells it prints beside it (a cell:
a configuration's runs over the seeds: mean, sample standard deviation (ddof = 1), the 95 %
confidence interval of the mean (Student's t), its modes, and each seed's value);
tests/reports/test_realism.py feeds them altered numbers. Only configurations that finished on every
seed are ranked: a mean over runs that lost the track is no tracking error. "A beats B" is
decided seed by seed: the seeds on which both finished are paired, A is better on those
where its MAE is lower, and a two-sided exact sign test (ties dropped) gives the p-value;
a lead is called significant at p < ``ALPHA``.
"""

import csv
import json
import math

import numpy as np
from scipy import stats

from orchestrator.files import atomic_dir
from orchestrator.outputs.results import jsonable

STUDY_PARTS = ("compare", "K", "pid_scale", "K_gamma", "ablation")  # the study's row tables
RATE_TOL = 1e-9  # relative: the recorded steering rate against its limit (rounding only)
ALPHA = 0.05  # significance level of the paired sign test
MODE_SHARE = 0.8  # two modes when the best two-group split explains more of the variance
MODE_MIN = 2  # runs each mode holds at least


def modes(values):
    """``[(share, mean), (share, mean)]`` when the runs fall into two modes, else ``[]``.

    Criterion: the best split of the sorted values into a lower and an upper group (the one
    of largest between-group variance, Otsu's rule) explains more than ``MODE_SHARE`` of
    their variance, each group holding at least ``MODE_MIN`` runs. For a normal sample the
    best split explains about 2/pi = 64 %, for a uniform one 75 %."""
    v = np.sort(np.asarray(values, dtype=float))
    n = len(v)
    total = float(np.var(v)) if n else 0.0
    if n < 2 * MODE_MIN or not total > 0.0:
        return []
    best, at = 0.0, None
    for i in range(MODE_MIN, n - MODE_MIN + 1):
        lo, hi = v[:i], v[i:]
        between = (i / n) * ((n - i) / n) * (hi.mean() - lo.mean()) ** 2
        if between > best:
            best, at = between, i
    if at is None or best / total <= MODE_SHARE:
        return []
    return [(at / n, float(v[:at].mean())), ((n - at) / n, float(v[at:].mean()))]


def cell(rows):
    """One configuration's summary over its seeds, of the guidance MAE [cm] of the finished
    runs: ``n``, ``finished``, ``mean``, ``std`` (sample, ddof = 1; 0 for one run), ``ci95``
    (the 95 % confidence interval of the mean, Student's t; None below two runs), ``modes``
    (:func:`modes`), ``worst``, ``lost_at`` and ``by_seed`` (``{sensor.seed: MAE}``)."""
    done = [r for r in rows if r["reason"] == "finished"]
    values = [r["MAE_cm"] for r in done]
    k = len(values)
    mean = float(np.mean(values)) if k else math.nan
    std = float(np.std(values, ddof=1)) if k > 1 else (0.0 if k else math.nan)
    half = float(stats.t.ppf(0.975, k - 1)) * std / math.sqrt(k) if k > 1 else None
    return {"n": len(rows), "finished": k, "mean": mean, "std": std,
            "ci95": (mean - half, mean + half) if half is not None else None,
            "modes": modes(values), "worst": float(np.max(values)) if k else math.nan,
            "lost_at": min((r["t_end"] for r in rows if r["reason"] != "finished"), default=None),
            "by_seed": {r.get("sensor.seed"): r["MAE_cm"] for r in done}}


def paired(a, b):
    """``(wins, pairs, p)``: the seeds both cells finished on, those where ``a`` has the lower
    MAE, and the two-sided exact sign test's p-value (ties dropped; None without a pair)."""
    common = [s for s in a.get("by_seed", {}) if s in b.get("by_seed", {})]
    wins = sum(a["by_seed"][s] < b["by_seed"][s] for s in common)
    losses = sum(a["by_seed"][s] > b["by_seed"][s] for s in common)
    p = float(stats.binomtest(wins, wins + losses, 0.5).pvalue) if wins + losses else None
    return wins, len(common), p


def _paired_text(a, b):
    wins, pairs, p = paired(a, b)
    if p is None:
        return f"better on {wins} of {pairs} paired seeds (no test: no seed differs)"
    verdict = "significant" if p < ALPHA else "not significant"
    return f"better on {wins} of {pairs} paired seeds (sign test p = {p:.2g}: {verdict} at {ALPHA:g})"


def cells_by(rows, key):
    """``{key value: cell}`` of rows grouped by ``key`` (in first-seen order)."""
    groups = {}
    for r in rows:
        groups.setdefault(r[key], []).append(r)
    return {k: cell(v) for k, v in groups.items()}


def ranked(cells):
    """The names of the cells that finished every seed, best (lowest mean) first."""
    return sorted((k for k, c in cells.items() if c["finished"] == c["n"]),
                  key=lambda k: cells[k]["mean"])


def _show(name, c):
    return f"{name} ({c['mean']:.3g} ± {c['std']:.2g} cm)"


def leader_verdict(cells):
    """Who leads, by how much and whether the gap exceeds the two spreads together; who lost
    the track on some seed."""
    order = ranked(cells)
    lost = [k for k, c in cells.items() if c["finished"] < c["n"]]
    tail = (f"; lost the track on {sum(cells[k]['n'] - cells[k]['finished'] for k in lost)} "
            f"run(s): {', '.join(lost)}") if lost else ""
    if not order:
        return "no controller finished every seed" + tail
    if len(order) == 1:
        return f"only {_show(order[0], cells[order[0]])} finished every seed" + tail
    a, b = cells[order[0]], cells[order[1]]
    gap = b["mean"] - a["mean"]
    lead = f"{order[0]} ({a['mean']:.3g} cm) leads {order[1]} ({b['mean']:.3g} cm) by " \
           f"{100 * gap / b['mean']:.0f} %"
    if a["n"] == 1 and b["n"] == 1:
        return lead + " (one deterministic run each)" + tail
    return lead + ", " + _paired_text(a, b) + tail


def flip_verdict(realistic, nominal):
    """The pairs of controllers whose order by mean MAE differs between the nominal and the
    realistic cells (among those that finished every seed in both)."""
    both = [k for k in ranked(nominal) if k in ranked(realistic)]
    rn, rr = {k: i for i, k in enumerate(ranked(nominal))}, {k: i for i, k in enumerate(ranked(realistic))}
    flips = [(a, b) for i, a in enumerate(both) for b in both[i + 1:]
             if (rn[a] < rn[b]) != (rr[a] < rr[b])]
    dropped = [k for k in ranked(nominal) if k not in rr]
    text = ("the order flips for " + "; ".join(
        f"{a} and {b} (now {a if rr[a] < rr[b] else b} first)" for a, b in flips)
        if flips else (f"the order of the {len(both)} controllers that finished both is unchanged"
                       if len(both) > 1 else f"{len(both) or 'no'} controller finished both: no order to compare"))
    if dropped:
        text += f"; no longer finishing every seed: {', '.join(dropped)}"
    return text


def best_value_verdict(realistic, nominal, what):
    """Where the best value of a swept gain lies, nominal and realistic, and whether it moves."""
    rn, rr = ranked(nominal), ranked(realistic)
    if not rr:
        return f"no {what} finished every seed under the realistic scenario"
    if not rn:
        return f"the best {what} is {rr[0]:g} under the realistic scenario (none finished nominal)"
    edge = (" (the edge of the values tried: the best may lie beyond)"
            if rr[0] in (min(realistic), max(realistic)) else "")
    if rn[0] == rr[0]:
        return f"the best {what} stays at {rr[0]:g} (MAE {realistic[rr[0]]['mean']:.3g} cm){edge}"
    return (f"the best {what} moves from {rn[0]:g} (nominal, {nominal[rn[0]]['mean']:.3g} cm) to "
            f"{rr[0]:g} ({realistic[rr[0]]['mean']:.3g} cm){edge}")


def claim9_verdict(scales, lpc):
    """Claim 9 (a PID with larger gains beats the LPC) under the realistic scenario: the
    scales > 1 whose cell beats the LPC's mean while finishing every seed."""
    if lpc["finished"] < lpc["n"]:
        better = [s for s in ranked(scales) if s > 1.0]
        return ("the LPC lost the track; " + (f"the PID x{better[0]:g} finished every seed"
                                               if better else "no scaled PID finished every seed"))
    beat = [s for s in ranked(scales) if s > 1.0 and scales[s]["mean"] < lpc["mean"]]
    if beat:
        return (f"survives: the PID x{beat[0]:g} ({scales[beat[0]]['mean']:.3g} cm) beats the "
                f"LPC ({lpc['mean']:.3g} cm), {_paired_text(scales[beat[0]], lpc)}")
    return f"does not survive: no PID x2 or x4 that finished beats the LPC ({lpc['mean']:.3g} cm)"


def ablation_verdict(parts):
    """The part of the scenario that costs the most alone: the largest rise of the mean MAE
    over ``none`` (a part that loses the track counts as the largest)."""
    base = parts["none"]
    if base["finished"] < base["n"]:
        return "the track is lost even with every part off"
    alone = [k for k in parts if k not in ("none", "all")]
    lost = [k for k in alone if parts[k]["finished"] < parts[k]["n"]]
    if lost:
        return f"alone, {' and '.join(lost)} loses the track; " + (
            "the others cost " + ", ".join(f"{k} x{parts[k]['mean'] / base['mean']:.3g}"
                                           for k in alone if k not in lost) if len(lost) < len(alone) else "")
    worst = max(alone, key=lambda k: parts[k]["mean"])
    return (f"{worst} costs the most: MAE {base['mean']:.3g} -> {parts[worst]['mean']:.3g} cm "
            f"(x{parts[worst]['mean'] / base['mean']:.3g}); " +
            ", ".join(f"{k} x{parts[k]['mean'] / base['mean']:.3g}" for k in alone if k != worst))


def rate_verdict(rows, limit):
    """Whether every realistic run kept the steering rate within ``limit`` [rad/s]."""
    worst = max(r["gamma_rate_max"] for r in rows)
    ok = worst <= limit * (1 + RATE_TOL)
    return (f"the largest steering rate of the {len(rows)} realistic runs is {worst:.4g} rad/s, "
            f"{'within' if ok else 'beyond'} the limit of {limit:g} rad/s"), ok


BODY_POINT = ("lpc-tricycle",)  # controllers whose controlled point is on the body
FEASIBILITY = ("a point of the drive unit cannot follow for long a path tighter than "
               "sin(min(|gamma_lim|, 90°)) / L_b (`orchestrator.reports.realism.tight_share`); a "
               "row is infeasible when its path is that tight on every step, and the tricycle "
               "form's controlled point, on the body, is not bound by it.")


def feasibility(controller, rows):
    """The feasibility cell of ``controller`` among ``rows`` (its realistic runs)."""
    if controller in BODY_POINT:
        return "body point: not bound"
    shares = [r.get("tight_share", 0.0) for r in rows if r["controller"] == controller]
    share = min(shares) if shares else 0.0
    if share >= 1.0:
        return "**infeasible**: tighter on 100 % of the steps"
    return f"feasible: tighter on {100 * share:.0f} % of the steps" if share else "feasible"


def _table(head, lines):
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + \
        ["| " + " | ".join(str(x) for x in line) + " |" for line in lines]


def _cell_text(c):
    if c["finished"] < c["n"]:
        return f"lost on {c['n'] - c['finished']}/{c['n']} (first at {c['lost_at']:.3g} s)"
    if c["n"] == 1:
        return f"{c['mean']:.3g}"
    spread = c["std"] if c["std"] > 1e-12 * abs(c["mean"]) else 0.0  # equal runs: rounding only
    lo, hi = c["ci95"]
    text = f"{c['mean']:.3g} ± {spread:.2g} (95 % CI {lo:.3g} to {hi:.3g})"
    if c.get("modes"):
        text += "; two modes: " + ", ".join(f"{100 * share:.0f} % at {m:.3g}" for share, m in c["modes"])
    return text


def _split(rows, curve, realistic, **match):
    return [r for r in rows if r["trajectory"] == curve and r["realistic"] == realistic
            and all(r.get(k) == v for k, v in match.items())]


def _with(rows, part):
    """The realistic runs in which ``part`` of the scenario is in force (the ablation's runs
    of that part alone and of all parts, and every other realistic run)."""
    return [r for k in STUDY_PARTS for r in rows.get(k, ()) if r["realistic"]
            and (k != "ablation" or r["part"] in (part, "all"))]


def sections(rows, meta, limit):
    """The Markdown lines of REALISM.md (tables and computed verdicts)."""
    md = []
    for curve in meta["curves"]:
        comp = _split(rows["compare"], curve, True)
        real, nom = cells_by(comp, "controller"), cells_by(_split(rows["compare"], curve, False), "controller")
        k_real = cells_by(_split(rows["K"], curve, True), "tracker.K")
        k_nom = cells_by(_split(rows["K"], curve, False), "tracker.K")
        scales = cells_by(_split(rows["pid_scale"], curve, True), "scale")
        kg = cells_by(_split(rows["K_gamma"], curve, True), "tracker.K_gamma")
        md += [f"## {curve}", "", "Guidance MAE [cm], mean ± sample standard deviation over the "
               "seeds with the 95 % confidence interval of the mean (realistic); one deterministic "
               "run (nominal: no noise, no limits, the gains of gains/tuned.toml). Every row but "
               "the paper's LPC (K = 1.5) has its gains re-tuned under the scenario by the GA "
               "with the nominal tuning's budget. "
               "Under the stop: " + FEASIBILITY, ""]
        md += _table(["controller", "realistic", "nominal", "path under the steering stop"],
                     [(k, _cell_text(real[k]), _cell_text(nom[k]), feasibility(k, comp))
                      for k in real])
        md += ["", f"- Leader (realistic): {leader_verdict(real)}.",
               f"- Leader (nominal): {leader_verdict(nom)}.",
               f"- Ranking: {flip_verdict(real, nom)}.", ""]
        md += _table(["K [1/s]", "realistic", "nominal"],
                     [(f"{k:g}", _cell_text(k_real[k]), _cell_text(k_nom[k])) for k in k_real])
        md += ["", f"- LPC gain: {best_value_verdict(k_real, k_nom, 'K')}.", ""]
        md += _table(["PID gains", "realistic"], [(f"x{s:g}", _cell_text(c)) for s, c in scales.items()])
        md += ["", f"- Claim 9 (realistic): {claim9_verdict(scales, real['lpc'])}.", ""]
        md += _table(["K_gamma [1/s]", "realistic"], [(f"{k:g}", _cell_text(c)) for k, c in kg.items()])
        best = ranked(kg)
        md += ["", "- Tricycle steering loop under the rate limit: " +
               (f"the best K_gamma is {best[0]:g} ({kg[best[0]]['mean']:.3g} cm)" if best
                else "no K_gamma finished every seed") + ".", ""]
        abl = {ctrl: cells_by(_split(rows["ablation"], curve, True, controller=ctrl), "part")
               for ctrl in dict.fromkeys(r["controller"] for r in rows["ablation"])}
        if abl:
            parts = list(next(iter(abl.values())))
            md += _table(["part of the scenario", *abl], [(p, *(_cell_text(abl[k][p]) for k in abl))
                                                          for p in parts])
            md += [""] + [f"- {k}: {ablation_verdict(v)}." for k, v in abl.items()] + [""]
    text, _ = rate_verdict(_with(rows, "steering rate"), limit)
    torque = _with(rows, "torque limit")
    md += ["## Actuators", "", f"- Steering rate: {text}.",
           f"- Wheel torque: the largest |M| of the {len(torque)} realistic runs with the torque "
           f"limit is {max(r['torque_max'] for r in torque):.4g} N m (limit "
           f"{meta['limits']['M_max']:g} N m).", ""]
    md += actuator_table(rows["compare"], meta["curves"])
    return md


BINDS = ("torque", "steering rate", "steering stop", "wheel speed")


def actuator_table(rows, curves):
    """Peak wheel speed and yaw rate of the realistic compare runs, and how often each
    limit binds (mean share of the steps over the seeds; "-" where the run has no such
    limit), per curve and controller."""
    md = ["Realistic runs: peak wheel speed [m/s] and yaw rate |phi_h_dot| [rad/s] (the "
          "largest over the seeds) and the share of the steps on which each limit binds "
          "(mean over the seeds).", "",
          "| curve | controller | peak wheel speed | peak yaw rate | "
          + " | ".join(f"{b} binds" for b in BINDS) + " |",
          "|---|---|---:|---:|" + "---:|" * len(BINDS)]
    for curve in curves:
        real = [r for r in rows if r["trajectory"] == curve and r["realistic"]]
        for ctrl in dict.fromkeys(r["controller"] for r in real):
            runs = [r for r in real if r["controller"] == ctrl]
            cells = []
            for b in BINDS:
                v = [r.get(f"bind.{b}") for r in runs if r.get(f"bind.{b}") is not None]
                cells.append(f"{100 * float(np.mean(v)):.3g} %" if v else "-")  # 100 %, 0.013 %
            md.append(f"| {curve} | {ctrl} | {max(r['wheel_speed_max'] for r in runs):.3g} | "
                      f"{max(r['yaw_rate_max'] for r in runs):.3g} | " + " | ".join(cells) + " |")
    return md + [""]


def write_outputs(out, rows, meta):
    """Write ``out`` atomically: REALISM.md, realism.csv, realism.png, realism.json."""
    from matplotlib.figure import Figure
    limit = meta["limits"]["gamma_rate_max"]
    with atomic_dir(out, "realism") as tmp:
        md = ["# The comparison under a real AGV's sensing and actuation", "",
              "Generated by `python -m orchestrator studies --study realism` from "
              f"`{meta['scenario']}` ({json.dumps(meta['limits'], sort_keys=True)}); seeds "
              f"{meta['seeds'][0]}-{meta['seeds'][-1]}; every tuned controller re-tuned by the GA on "
              f"noise seed {meta['tune_seed']} ({json.dumps(meta['tune_ga'], sort_keys=True)}, the "
              "nominal tuning's budget). Errors are "
              "the true guidance error (planner.e_gui on the true pose); every verdict is computed "
              "from the numbers beside it.", ""]
        md += sections(rows, meta, limit)
        md += [f"Wall time {meta['wall_s']:.0f} s. Commit {meta['versions']['git_commit']} "
               f"(tree {'dirty' if meta['versions']['git_dirty'] else 'clean'}).", ""]
        (tmp / "REALISM.md").write_text("\n".join(md))
        flat = [{"study": k, **r} for k in STUDY_PARTS for r in rows.get(k, ())]
        first = ("study", "trajectory", "controller", "realistic")
        fields = sorted({f for r in flat for f in r}, key=lambda f: (f not in first, f))
        with open(tmp / "realism.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            w.writeheader()
            w.writerows(flat)
        _figure(tmp / "realism.png", rows["compare"], meta["curves"], Figure)
        (tmp / "realism.json").write_text(json.dumps(jsonable(meta), indent=1, sort_keys=True,
                                                     allow_nan=False) + "\n")


def _figure(path, rows, curves, Figure):
    fig = Figure(figsize=(9, 3.2 * len(curves)))
    for i, curve in enumerate(curves):
        ax = fig.add_subplot(len(curves), 1, i + 1)
        real = cells_by(_split(rows, curve, True), "controller")
        names = list(real)
        done = [real[k]["finished"] == real[k]["n"] for k in names]
        means = [real[k]["mean"] if ok else 0.0 for k, ok in zip(names, done)]
        spreads = [real[k]["std"] if ok else 0.0 for k, ok in zip(names, done)]
        ax.bar(range(len(names)), means, yerr=spreads, capsize=4)
        for j, ok in enumerate(done):
            if not ok:
                ax.text(j, 0.0, "track lost", ha="center", va="bottom", color="tab:red")
        ax.set_xticks(range(len(names)), names)
        ax.set_ylabel("guidance MAE [cm]")
        ax.set_title(f"{curve}: realistic scenario, mean ± spread over the seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
