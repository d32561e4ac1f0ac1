"""Table 3 with every controller: the paper's LPC (its K and a tuned K) and PID beside the
standard geometric path trackers, pure pursuit (Coulter 1992) and Stanley (Thrun et al. 2006;
Hoffmann et al. 2007), and the user's own trackers.

``python -m orchestrator trackers`` runs them on all three curves under the default reading
(start C, guidance error, 40 s, Gauss-Seidel, 1 ms) with the gains of the gains file
(``tuned``: each tuned row's gains found by the same GA with the same budget on fitness (44)
per curve) and writes ``results/trackers/``: ``TRACKERS.md`` (the tables of four error
definitions, whole run and after the start-up, in cm like the paper's Table 3, and verdicts
computed from them), ``trackers.csv`` and ``trackers_paths.png``. The comparison is fair by
construction: the same GA budget for every tuned gain, gains on a bound marked, the guidance
error also taken at the point each controller steers (``STEERED``), and no tracking-error
verdict for a controller without along-track feedback (``ALONG_FEEDBACK``).

A tracker of the user's own joins with ``add={label: FMU path}`` (``--add LABEL=PATH.fmu``):
it replaces the tracker of the LPC's Figure 2 system (wired by name) and gets a row on every
curve; ``tune={label: {parameter: (low, high)}}`` first tunes its parameters per curve by
:func:`orchestrator.tuning.tune.tune` with the same fitness (44) and GA budget
(:data:`orchestrator.tuning.ga.DEFAULTS`) as the built-in rows. ``scenario`` (a TOML file)
applies to every run; with ``seeds``, every row is run once per seed (``sensor.seed``) and
its metrics are the means over the seeds (``completed`` only if every seed's run completed).
"""

import csv
import io
import math
import time
from pathlib import Path

from orchestrator.api import simulate
from orchestrator.cosim.system import TRAJECTORIES, check_trajectories
from orchestrator.errors import ConfigError
from orchestrator.files import atomic_dir, check_output_dir, private_temporary
from orchestrator.outputs.results import versions
from orchestrator.paths import RESULTS_DIR
from orchestrator.tuning.gains import TRACKER_GAINS, load_gains
from orchestrator.tuning.tune import TRACKER, tune as ga_tune

CONTROLLERS = ("lpc", "lpc-tuned", "pid", "pure-pursuit", "stanley")  # the built-in rows
NAMES = {"lpc": "LPC (26), paper K", "lpc-tuned": "LPC (26), tuned", "pid": "PID (43)",
         "pure-pursuit": "pure pursuit", "stanley": "Stanley"}
METRICS = ("MAE", "RMSE", "ME", "STD", "MAX")  # [m], printed in cm; YAR [rad/s]
COMPARED = ("MAE", "RMSE", "MAX")  # the metrics the verdicts compare (lower is better)
TRACKERS_DIR = RESULTS_DIR / "trackers"
GAINS = {"pid": ("Kp", "Ki", "Kd"), "pure-pursuit": ("L_ahead",), "stanley": ("k", "k_soft"),
         "lpc": ("K",), "lpc-tuned": ("K",)}
# the controller of each built-in row, and whether it has along-track feedback (a speed
# command that closes the lag behind hd(t)): the path followers set u = v_refd, so their
# tracking error is along-track drift, and no tracking-error verdict is drawn for them
CONTROLLER_OF = {"lpc-tuned": "lpc"}
ALONG_FEEDBACK = {"lpc": True, "lpc-tuned": True, "pid": False, "pure-pursuit": False,
                  "stanley": False}
# the point each controller steers, where its guidance error is also taken: pure pursuit
# steers the drive-unit axle towards the look-ahead point, the others the controlled point a
STEERED = {"pure-pursuit": "axle"}
BOUND_SHARE = 0.01  # a tuned gain within 1 % of its bounds' width from a bound is marked
DEFINITIONS = ("guidance", "guidance-steered", "tracking", "along")
WHAT = {"guidance": "guidance error at the controlled point a (distance from the path)",
        "guidance-steered": "guidance error at the point each controller steers",
        "tracking": "tracking error (distance to hd(t))",
        "along": "along-track error (lag behind hd(t) along the path)"}


def tuned_gains(gains, controller, curve):
    """``{gain: (value, (low, high))}`` of the gains file's ``[controller.curve]`` table
    (its bounds as recorded there), or {} without one."""
    table = load_gains(gains).get(controller, {}).get(curve)
    if not table:
        return {}
    bounds = dict(item.split("=", 1) for item in str(table.get("bounds", "")).split())
    out = {}
    for g in TRACKER_GAINS[controller]:
        lo, _, hi = bounds.get(g, "nan:nan").partition(":")
        out[g] = (float(table[g]), (float(lo), float(hi)))
    return out


def at_bound(value, bounds):
    """True when ``value`` lies within ``BOUND_SHARE`` of the bounds' width from one."""
    lo, hi = bounds
    width = hi - lo
    return width == width and (value - lo <= BOUND_SHARE * width or hi - value <= BOUND_SHARE * width)


def _entries(curve, gains, add, tuned_yours=None):
    """``(row key, simulate keywords, tuned gains)`` of every row on ``curve``
    (``tuned_yours``: ``{label: {gain: (value, bounds)}}`` of the user's tuned trackers)."""
    out = []
    for key in CONTROLLERS:
        ctl = CONTROLLER_OF.get(key, key)
        tuned = tuned_gains(gains, ctl, curve) if key != "lpc" else {}
        kw = {"controller": ctl, "gains": gains}
        if key == "lpc-tuned":
            if not tuned:
                continue  # no [lpc.<curve>] table: no tuned row
            kw["parameters"] = {f"tracker.{g}": v for g, (v, _) in tuned.items()}
        out.append((key, kw, tuned))
    for label, path in (add or {}).items():
        kw = {"controller": "lpc", "replace": {"tracker": str(path)}, "gains": gains}
        tuned = (tuned_yours or {}).get(label, {})
        if tuned:
            kw["parameters"] = {f"tracker.{g}": v for g, (v, _) in tuned.items()}
        out.append((label, kw, tuned))
    return out


def _check(add, tune, seeds):
    """ConfigError on a bad ``add``, ``tune`` or ``seeds`` (before anything runs)."""
    for label, path in (add or {}).items():
        if not label or label in CONTROLLERS or label == "ref":
            raise ConfigError(f"--add {label}={path}: the label must be new (not one of "
                              f"{', '.join(CONTROLLERS)})")
        if Path(path).suffix != ".fmu" or not Path(path).is_file():
            raise ConfigError(f"--add {label}={path}: no such FMU file (expected PATH.fmu)")
    for label, bounds in (tune or {}).items():
        if label not in (add or {}):
            raise ConfigError(f"--tune {label}: no tracker added under that label (--add "
                              f"{label}=PATH.fmu); added: {', '.join(add or {}) or 'none'}")
        if not bounds:
            raise ConfigError(f"--tune {label}: give LABEL.param=LOW:HIGH for each parameter")
    if seeds is not None:
        seeds = list(seeds)
        if not seeds or any(isinstance(k, bool) or not isinstance(k, int) or k < 0 for k in seeds):
            raise ConfigError(f"seeds must be a non-empty list of integers >= 0, got {seeds!r}")
    return seeds


def _tune_yours(curves, add, tune, *, fmus, gains, scenario, workers, log):
    """``{curve: {label: {gain: (value, bounds)}}}``: the user's trackers tuned per curve by
    fitness (44) with the GA's default budget (the built-in rows' budget)."""
    out = {c: {} for c in curves}
    for label, bounds in (tune or {}).items():
        for curve in curves:
            with private_temporary("trackers-tune") as tmp:
                r = ga_tune(TRACKER, curve, out=f"{tmp}/tune", bounds=bounds, workers=workers,
                            progress=False, log=log, fmus=fmus, gains=gains,
                            scenario=scenario, replace={"tracker": str(add[label])})
            out[curve][label] = {g: (v, tuple(bounds[g])) for g, v in r["best"].items()}
            log(f"{curve:>10} {label:>14}: tuned " + ", ".join(f"{g} {v:.4g}" for g, v in r["best"].items()))
    return out


def _run(curve, kw, fmus, scenario, seeds):
    """The runs of one row: one, or one per seed (``sensor.seed``)."""
    if scenario is not None:
        kw = dict(kw, scenario=scenario)
    if seeds is None:
        return [simulate(curve, fmus=fmus, **kw)]
    return [simulate(curve, fmus=fmus, **dict(kw, parameters={**kw.get("parameters", {}),
                                                               "sensor.seed": seed}))
            for seed in seeds]


def _mean(dicts):
    """The mean over runs of ``{definition: {metric: value}}``."""
    return {d: {k: math.fsum(x[d][k] for x in dicts) / len(dicts) for k in dicts[0][d]}
            for d in dicts[0]}


def run_trackers(curves=tuple(TRAJECTORIES), out=None, fmus="native", gains="tuned",
                 log=print, add=None, *, tune=None, scenario=None, seeds=None, workers=None):
    """Run every controller on every curve, write ``out`` (default ``results/trackers``);
    return the rows (one per curve and controller).

    ``add``: ``{label: FMU path}``, trackers of the user's own that replace the tracker of
    the LPC's Figure 2 system (wired by name); ``tune``: ``{label: {parameter: (low,
    high)}}``, the added trackers' parameters to tune per curve first (fitness (44), the GA
    budget of the built-in rows, on ``workers`` as :func:`orchestrator.tuning.tune.tune`);
    ``scenario``: a scenario file for every run; ``seeds``: run each row once per
    ``sensor.seed`` and report the means of its metrics over the seeds."""
    curves = tuple(curves)
    check_trajectories(curves)
    seeds = _check(add, tune, seeds)
    out = TRACKERS_DIR if out is None else out
    check_output_dir(out)
    t0 = time.perf_counter()
    tuned_yours = _tune_yours(curves, add, tune, fmus=fmus, gains=gains, scenario=scenario,
                              workers=workers, log=log)
    rows, paths = [], {}
    for curve in curves:
        for key, kw, tuned in _entries(curve, gains, add, tuned_yours[curve]):
            runs = _run(curve, kw, fmus, scenario, seeds)
            run = runs[0]
            # a user's row: its tuned gains, else every parameter its tracker reports
            names = GAINS.get(key, tuple(tuned) or tuple(run.parameters["tracker"]))
            failed = [r for r in runs if not r.completed]
            row = {"trajectory": curve, "controller": key, "completed": not failed,
                   "reason": (failed or runs)[0].reason, "t_end": min(r.t_end for r in runs),
                   "gains": {k: run.parameters["tracker"][k] for k in names},
                   "at_bound": sorted(g for g, (v, b) in tuned.items() if at_bound(v, b)),
                   "steered": STEERED.get(key, "point a"),
                   "along_feedback": ALONG_FEEDBACK.get(key)}
            if seeds is not None:
                row["seeds"] = len(runs)
            errors = _mean([r.errors for r in runs])
            late = _mean([r.errors_late for r in runs])
            steered = "guidance-steered" if "guidance-steered" in errors else "guidance"
            errors["guidance-steered"], late["guidance-steered"] = errors[steered], late[steered]
            for definition in DEFINITIONS:
                row.update({f"{definition}.{k}": errors[definition][k] for k in METRICS + ("YAR",)})
                row.update({f"{definition}.late.{k}": late[definition][k] for k in METRICS})
            rows.append(row)
            paths[(curve, key)] = (run["plant.x_h"][::20], run["plant.y_h"][::20])
            paths[(curve, "ref")] = (run["planner.x_d"][::20], run["planner.y_d"][::20])
            log(f"{curve:>10} {key:>14}: {run.reason}, guidance MAE "
                f"{row['guidance.MAE'] * 100:.4g} cm")
    wall = time.perf_counter() - t0
    with atomic_dir(out) as tmp:
        (tmp / "trackers.csv").write_text(_csv(rows))
        (tmp / "TRACKERS.md").write_text(markdown(rows, curves, gains, fmus, wall, versions(),
                                                  scenario=scenario, seeds=seeds))
        _plot(paths, curves, tmp / "trackers_paths.png", list(dict.fromkeys(r["controller"] for r in rows)))
    return rows


def _csv(rows):
    f = io.StringIO()
    keys = [k for k in rows[0] if k != "gains"] + ["gains"]
    w = csv.writer(f, lineterminator="\n")
    w.writerow(keys)
    for r in rows:
        w.writerow([f"{r[k]:.10g}" if isinstance(r[k], float) else
                    " ".join(f"{n}={v:.6g}" for n, v in r[k].items()) if k == "gains" else
                    " ".join(r[k]) if isinstance(r[k], list) else r[k]
                    for k in keys])
    return f.getvalue()


def better_pairs(rows, a, b, definition, curves, late=False):
    """``(wins, total)``: the (curve, metric) pairs of ``COMPARED`` where controller ``a``
    has the strictly lower value than ``b`` in ``definition`` (after the start-up with
    ``late``; a run that did not complete loses every pair)."""
    by = {(r["trajectory"], r["controller"]): r for r in rows}
    prefix = f"{definition}.late" if late else definition
    wins = total = 0
    for c in curves:
        ra, rb = by[(c, a)], by[(c, b)]
        for m in COMPARED:
            total += 1
            if ra["completed"] and (not rb["completed"]
                                    or ra[f"{prefix}.{m}"] < rb[f"{prefix}.{m}"]):
                wins += 1
    return wins, total


def best_of(rows, curve, definition, metric, among=None):
    """The controller with the lowest ``metric`` on ``curve`` among those that completed
    (and are in ``among``, if given)."""
    done = [r for r in rows if r["trajectory"] == curve and r["completed"]
            and (among is None or r["controller"] in among)]
    return min(done, key=lambda r: r[f"{definition}.{metric}"])["controller"] if done else None


def _name(key):
    return NAMES.get(key, f"{key} (yours)")


def _gains_text(r):
    return ", ".join(f"{k} {v:.4g}" + (" †" if k in r["at_bound"] else "") for k, v in r["gains"].items())


def markdown(rows, curves, gains, fmus, wall, versions, *, scenario=None, seeds=None):
    """TRACKERS.md: Table 3 with every controller and its computed verdicts."""
    keys = list(dict.fromkeys(r["controller"] for r in rows))
    L = ["# Table 3 with every controller", "",
         "Generated by `python -m orchestrator trackers`: the paper's LPC (with the paper's "
         "K = 1.5 and with K tuned) and PID beside two standard geometric path trackers, pure "
         "pursuit (R. C. Coulter, CMU-RI-TR-92-01, 1992) and Stanley (S. Thrun et al., J. Field "
         "Robotics 23(9), 2006, with the softening speed of G. M. Hoffmann et al., ACC 2007), as "
         "written in `sources/agv_laws/geometric.py`, and any tracker added with `--add`. "
         "Default reading (start C), 40 s, Gauss-Seidel, 1 ms, gains file "
         f"`{gains}`: every tuned row's gains were found per curve by the same GA with the same "
         "budget (population 50, 10 generations, seed 1) on fitness (44); † marks a gain within "
         f"{100 * BOUND_SHARE:g} % of its bounds' width from a bound. The {fmus} FMU set (bitwise "
         "the other set's runs). Numbers in cm, YAR in rad/s; \"late\" is after the start-up "
         "(t > 5 s). Every verdict is computed from the numbers in the tables. Companion of "
         "[../paper/REPORT.md](../paper/REPORT.md) and [../paper/table3.md](../paper/table3.md)."
         + (f" Every run under the scenario `{scenario}`." if scenario else "")
         + (f" Each row is the mean over {len(seeds)} runs, sensor.seed "
            f"{', '.join(str(k) for k in seeds)}." if seeds else ""), ""]
    by = {(r["trajectory"], r["controller"]): r for r in rows}
    for definition in DEFINITIONS:
        L += [f"## {WHAT[definition][0].upper() + WHAT[definition][1:]}", ""]
        if definition == "guidance-steered":
            L += ["Pure pursuit steers its drive-unit axle (towards the look-ahead point), so "
                  "its error is taken there; every other controller steers the point a ahead "
                  "of the axle, as in the table above.", ""]
        L += ["| curve | controller | point | " + " | ".join(METRICS) + " | late MAE | late MAX "
              "| YAR | outcome | gains |",
              "|---|---|---|" + "---:|" * (len(METRICS) + 3) + "---|---|"]
        for c in curves:
            for key in keys:
                r = by[(c, key)]
                cells = [f"{r[f'{definition}.{m}'] * 100:.4g}" for m in METRICS]
                cells += [f"{r[f'{definition}.late.{m}'] * 100:.4g}" for m in ("MAE", "MAX")]
                cells.append(f"{r[f'{definition}.YAR']:.4g}")
                point = r["steered"] if definition == "guidance-steered" else "point a"
                outcome = "finished" if r["completed"] else f"{r['reason']} at {r['t_end']:g} s"
                L.append(f"| {c} | {_name(key)} | {point} | " + " | ".join(cells)
                         + f" | {outcome} | {_gains_text(r)} |")
        L.append("")
    L += ["## Verdicts", ""]
    lpc = "lpc-tuned" if "lpc-tuned" in keys else "lpc"
    others = [k for k in keys if k not in ("lpc", "lpc-tuned")]
    for definition in ("guidance", "guidance-steered"):
        for late in (False, True):
            for other in others:
                wins, total = better_pairs(rows, lpc, other, definition, curves, late)
                verdict = "yes" if wins == total else "no"
                L.append(f"- {_name(lpc)} better than {_name(other)} on every curve in MAE, "
                         f"RMSE and MAX of the {WHAT[definition]}" + (" after the start-up" if late else "")
                         + f": **{verdict}** ({wins} of {total} pairs)")
    with_feedback = [k for k in keys if ALONG_FEEDBACK.get(k, True)]
    without = [k for k in keys if not ALONG_FEEDBACK.get(k, True)]
    for other in (k for k in with_feedback if k != lpc):
        wins, total = better_pairs(rows, lpc, other, "tracking", curves)
        L.append(f"- {_name(lpc)} better than {_name(other)} on every curve in MAE, RMSE and "
                 f"MAX of the tracking error: **{'yes' if wins == total else 'no'}** ({wins} of {total} pairs)")
    if without:
        L.append("- tracking error: no verdict for " + ", ".join(_name(k) for k in without)
                 + ": they set the speed u = v_refd without along-track feedback, so their "
                 "tracking error is the along-track drift of the along-track table, not a "
                 "tracking result")
    for definition in ("guidance", "guidance-steered"):
        best = {c: best_of(rows, c, definition, "MAE") for c in curves}
        L.append(f"- lowest MAE of the {WHAT[definition]}: " + ", ".join(
            f"{c} {_name(b) if b else 'none completed'}" for c, b in best.items()))
    marked = [f"{_name(r['controller'])} {g} on the {r['trajectory']}" for r in rows for g in r["at_bound"]]
    L.append("- tuned gains at a bound: " + ("; ".join(marked) + " (their GA may have done better "
             "with wider bounds: the verdicts against them are provisional)" if marked
             else "none (every tuned gain ends inside its bounds)"))
    done = sum(r["completed"] for r in rows)
    L.append(f"- every controller finishes every curve: **{'yes' if done == len(rows) else 'no'}** "
             f"({done} of {len(rows)} runs)")
    L += ["", f"Wall time {wall:.1f} s; versions: "
          + ", ".join(f"{k} {v}" for k, v in sorted(versions.items())), ""]
    return "\n".join(L)


def _plot(paths, curves, path, keys):
    import matplotlib  # matplotlib only for the plot (start-up time of every command)
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(curves), figsize=(5.0 * len(curves), 4.2), squeeze=False)
    for ax, c in zip(axes[0], curves):
        x, y = paths[(c, "ref")]
        ax.plot(x, y, color="0.6", lw=3, label="reference hd(t)")
        for key in keys:
            if (c, key) not in paths:
                continue
            x, y = paths[(c, key)]
            ax.plot(x, y, lw=1, label=_name(key))
        ax.set_title(f"{c}: drive-unit path")
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)
