"""``python -m orchestrator studies --study realism``: the comparison under a real AGV's
sensing and actuation (``scenarios/realistic.toml``: pose noise and sampling, wheel-torque,
steering-rate and steering-angle limits; docs/model.md, "A realistic configuration").

Over several noise seeds, on the three curves (every run from the scenario, with
``sensor.seed`` set per run; the metrics are the true guidance error, ``planner.e_gui``):

- ``compare``: the LPC (differential and tricycle), the PID re-tuned by the GA under the
  same noise and limits (fitness (44), on a tuning seed none of the study's seeds uses),
  pure pursuit and Stanley; the same controllers without noise or limits (``nominal``)
  for the ranking flips;
- ``K``: the LPC's K in :data:`K_VALUES`, realistic and nominal (does the best K move?);
- ``pid_scale``: the re-tuned PID at 1, 2, 4 x its gains (does claim 9 survive?);
- ``K_gamma``: the tricycle form's steering-loop gain under the rate limit;
- ``ablation``: both LPC forms with each part of the scenario alone (pose sensor, torque
  limit, steering rate, steering stop), none and all: which part costs what.

Each run is one evaluator task (:mod:`orchestrator.tuning.evaluators`: in this process or
on Dask, as ``tune``). :func:`run_realism` computes the rows;
:mod:`orchestrator.reports.realism_report` writes ``results/realism/`` with verdicts
computed from the numbers.
"""

import sys
import time
from pathlib import Path

import numpy as np

from orchestrator.cosim.system import TRAJECTORIES, check_trajectories
from orchestrator.errors import ConfigError
from orchestrator.paths import RESULTS_DIR, ROOT

REALISM_DIR = RESULTS_DIR / "realism"
SCENARIO = ROOT / "scenarios" / "realistic.toml"
CONTROLLERS = ("lpc", "lpc-tricycle", "pid", "pure-pursuit", "stanley")
K_VALUES = (0.5, 1.0, 1.5, 3.0, 6.0, 12.0)  # [1/s] the LPC gain K (the paper gives none)
PID_SCALES = (1.0, 2.0, 4.0)  # claim 9: a PID with larger gains beats the LPC
K_GAMMA_VALUES = (3.0, 10.0, 30.0, 100.0)  # [1/s] the tricycle form's steering-loop gain
PID_GAINS = ("Kp", "Ki", "Kd")
_FREE = sys.float_info.max  # no limit (the FMUs' own default: the largest double)
_OFF = {  # what turns each part of the scenario off
    "pose sensor": {"sensor.sigma_xy": 0.0, "sensor.sigma_phi": 0.0, "sensor.T_s": 0.0},
    "torque limit": {"pi_left.M_max": _FREE, "pi_right.M_max": _FREE},
    "steering rate": {"plant.gamma_rate_max": _FREE},
    "steering stop": {"plant.gamma_min": -_FREE, "plant.gamma_max": _FREE},
}
# the ablation: each part of the scenario alone, none and all (the overrides of each)
ABLATION = {"none": {k: v for off in _OFF.values() for k, v in off.items()},
            **{part: {k: v for other, off in _OFF.items() if other != part for k, v in off.items()}
               for part in _OFF},
            "all": {}}
ABLATION_CONTROLLERS = ("lpc", "lpc-tricycle")
STUDY_PARTS = ("compare", "K", "pid_scale", "K_gamma", "ablation")  # the study's row tables
DEFAULT_SEEDS = 5
FIRST_SEED = 101  # the study's seeds are FIRST_SEED, FIRST_SEED + 1, ...
TUNE_SEED = 1  # the noise seed the PID is re-tuned on (not one of the study's)
TUNE_GA = {"population": 16, "generations": 8, "seed": 7}  # small: minutes on the native set


def task(system, overrides):
    """One run (an evaluator task): ``system`` with the parameters ``overrides``
    (``{"comp.var": value}``); returns its metrics, outcome and actuator peaks."""
    from orchestrator.cosim.master import simulate
    from orchestrator.outputs.metrics import late_metrics, result_metrics
    for name, value in overrides.items():
        comp, _, var = name.partition(".")
        system.components[comp].parameters[var] = value
    r = simulate(system, warm=True)
    if r.reason == "interrupted":
        raise KeyboardInterrupt
    t = r.column("time")
    gamma = r.column("plant.gamma")
    rate = float(np.max(np.abs(np.diff(gamma)) / np.diff(t))) if len(t) > 1 else 0.0
    torque = max(float(np.max(np.abs(r.column(f"{s}.M")))) for s in ("pi_left", "pi_right")) \
        if len(t) else 0.0
    return {"metrics": result_metrics(r, "guidance"), "late": late_metrics(r, "guidance"),
            "reason": r.reason, "t_end": r.t_end, "gamma_rate_max": rate, "torque_max": torque}


def _system(curve, controller, realistic, fmus):
    """The realistic scenario's system, or the nominal one (no noise, no limits, never stops)."""
    from orchestrator.config import make_system
    scenario = SCENARIO if realistic else None
    return make_system(curve, controller=controller, scenario=scenario, fmus=fmus,
                       e_max=np.inf if not realistic else None)


def _runs(curve, controller, realistic, points, ctx, tag=None):
    """Rows of ``points`` (``[{"comp.var": value}, ...]``) of one system, each tagged with
    what it is (and with ``tag``, a dict of further columns)."""
    from orchestrator.tuning.evaluators import evaluator
    system = _system(curve, controller, realistic, ctx["fmus"])
    ev = evaluator(system, task, ctx["workers"], ctx["scheduler"], security=ctx["security"],
                   client=ctx["client"])
    try:
        outs = ev(points)
    finally:
        ev.close()
    ctx["progress"](len(points))
    rows = []
    for point, out in zip(points, outs):
        m, late = out["metrics"], out["late"]
        rows.append({"trajectory": curve, "controller": controller, "realistic": realistic,
                     **point, "reason": out["reason"], "t_end": out["t_end"],
                     "MAE_cm": 100 * m.get("MAE", np.nan), "MAX_cm": 100 * m.get("MAX", np.nan),
                     "late_MAE_cm": 100 * late.get("MAE", np.nan), "YAR": m.get("YAR", np.nan),
                     "gamma_rate_max": out["gamma_rate_max"], "torque_max": out["torque_max"],
                     **(tag or {})})
    return rows


def retune_pid(curve, ctx, out_dir):
    """The PID's gains re-tuned by the GA (fitness (44)) under the realistic scenario with
    the tuning seed; ``{"Kp": ..., "Ki": ..., "Kd": ..., "fitness": ...}``."""
    from orchestrator.tuning.tune import tune
    r = tune("pid", curve, out=out_dir / f"tune-pid-{curve}", gains_out=None, force=True,
             workers=ctx["workers"], scheduler=ctx["scheduler"], security=ctx["security"],
             progress=False, log=lambda m: None, scenario=SCENARIO, fmus=ctx["fmus"],
             parameters={"sensor.seed": TUNE_SEED}, **TUNE_GA)
    return {**{k: float(r["best"][k]) for k in PID_GAINS}, "fitness": float(r["fitness"])}


def realism_study(curves, seeds, ctx, scratch, rows=None, retuned=None):
    """``(rows, retuned)``: ``{"compare": [...], "K": [...], "pid_scale": [...], "K_gamma":
    [...], "ablation": [...]}`` and the re-tuned PID gains per curve, both filled in place (an
    interruption keeps what finished)."""
    seed_points = [{"sensor.seed": s} for s in seeds]
    rows = {} if rows is None else rows
    for part in STUDY_PARTS:
        rows.setdefault(part, [])
    retuned = {} if retuned is None else retuned
    for c in curves:
        retuned[c] = retune_pid(c, ctx, scratch)
        ctx["progress"](TUNE_GA["population"] * (TUNE_GA["generations"] + 1))
        pid = {f"tracker.{k}": retuned[c][k] for k in PID_GAINS}
        for ctrl in CONTROLLERS:
            extra = pid if ctrl == "pid" else {}
            rows["compare"] += _runs(c, ctrl, True, [{**extra, **p} for p in seed_points], ctx)
            rows["compare"] += _runs(c, ctrl, False, [{}], ctx)  # deterministic: one run
        for realistic in (True, False):
            points = [{"tracker.K": k, **p} for k in K_VALUES
                      for p in (seed_points if realistic else [{}])]
            rows["K"] += _runs(c, "lpc", realistic, points, ctx)
        for s in PID_SCALES:
            scaled = {f"tracker.{k}": s * retuned[c][k] for k in PID_GAINS}
            rows["pid_scale"] += _runs(c, "pid", True, [{**scaled, **p} for p in seed_points],
                                       ctx, {"scale": s})
        points = [{"tracker.K_gamma": k, **p} for k in K_GAMMA_VALUES for p in seed_points]
        rows["K_gamma"] += _runs(c, "lpc-tricycle", True, points, ctx)
        for ctrl in ABLATION_CONTROLLERS:
            for part, over in ABLATION.items():
                rows["ablation"] += _runs(c, ctrl, True, [{**over, **p} for p in seed_points],
                                          ctx, {"part": part})
    return rows, retuned


def total_runs(curves, seeds):
    """The progress bar's total: runs plus the GA's evaluations."""
    n, s = len(curves), len(seeds)
    per_curve = (len(CONTROLLERS) * (s + 1) + len(K_VALUES) * (s + 1) + len(PID_SCALES) * s
                 + len(K_GAMMA_VALUES) * s + TUNE_GA["population"] * (TUNE_GA["generations"] + 1)
                 + len(ABLATION_CONTROLLERS) * len(ABLATION) * s)
    return n * per_curve


def run_realism(curves=tuple(TRAJECTORIES), seeds=DEFAULT_SEEDS, workers=None, scheduler=None,
                security=None, out=None, progress=True, fmus="native"):
    """Run the realism study and write ``out`` (default ``results/realism``); return the
    meta dict.

    Parameters
    ----------
    curves : sequence of str
        Trajectories (default all three).
    seeds : int
        Noise seeds per configuration (``FIRST_SEED``, ``FIRST_SEED + 1``, ...).
    workers : int, optional
        Local Dask workers (default one per core; 0 = in this process).
    scheduler : str, optional
        ``tcp://`` or ``tls://`` address of an existing Dask scheduler.
    security : distributed.Security, optional
        Dask's TLS settings for a ``tls://`` scheduler.
    out : path, optional
        Output directory (new, empty or an earlier result; default ``results/realism``).
    progress : bool
        Show a progress bar on stderr.
    fmus : str
        The FMU set (default ``native``: minutes; ``python`` gives the same numbers, slower).

    Returns
    -------
    dict
        What ``realism.json`` records: settings, re-tuned gains, wall time, versions.
    """
    import sys

    from tqdm import tqdm

    from orchestrator.building import build as fmu_build
    from orchestrator.files import check_output_dir, private_temporary
    from orchestrator.reports.studies_partial import keeping_finished, partial_dir
    from orchestrator.outputs.results import versions
    from orchestrator.reports.realism_report import write_outputs
    from orchestrator.tuning.evaluators import check_scheduler
    versions()  # the commit and the tree's state as the study starts
    curves = check_trajectories(curves)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 2:
        raise ConfigError(f"seeds must be an integer >= 2 (a spread needs two), got {seeds!r}")
    check_scheduler(scheduler, security=security)
    out = check_output_dir(out if out is not None else REALISM_DIR, kind="realism")
    partial = partial_dir(out)  # where an interruption keeps the finished runs
    fmu_build.ensure_built()
    seed_list = list(range(FIRST_SEED, FIRST_SEED + seeds))
    t0 = time.perf_counter()
    total = total_runs(curves, seed_list)
    bar = tqdm(total=total, desc="realism", unit="run", file=sys.stderr, disable=not progress)
    ctx = {"fmus": fmus, "workers": workers, "scheduler": scheduler, "security": security,
           "progress": bar.update, "client": None}
    rows, retuned = {}, {}  # filled in place: an interruption keeps what finished
    with keeping_finished(out, partial, rows, total,
                          realism_command(curves, seeds, fmus, out)) as keeper:
        _run(curves, seed_list, ctx, rows, retuned, bar, private_temporary)
        meta = _meta(curves, seed_list, fmus, retuned, t0)
        keeper.write(write_outputs, out, rows, meta)
    return meta


def realism_command(curves, seeds, fmus, out):
    """The command line that runs this realism study again (what PARTIAL.md advises)."""
    from orchestrator.reports.studies_partial import rerun_command
    args = ["--study", "realism"]
    if list(curves) != list(TRAJECTORIES):
        args += [w for c in curves for w in ("--only", c)]
    if seeds != DEFAULT_SEEDS:
        args += ["--seeds", str(seeds)]
    if fmus != "native":
        args += ["--fmus", fmus]
    return rerun_command(args, out, REALISM_DIR)


def _run(curves, seeds, ctx, rows, retuned, bar, private_temporary):
    """The study's runs on one cluster (or in this process), the bar closed at the end."""
    cluster = None
    try:
        if ctx["workers"] != 0 or ctx["scheduler"]:  # one cluster for every run (not the GA's)
            from orchestrator.tuning.evaluators import dask_client
            ctx["client"], cluster = dask_client(ctx["workers"], ctx["scheduler"],
                                                 security=ctx["security"])
        with private_temporary("realism") as scratch:  # the GA's outputs, not kept
            realism_study(curves, seeds, ctx, Path(scratch), rows, retuned)
    finally:
        bar.close()
        if ctx["client"] is not None:
            ctx["client"].close()
        if cluster is not None:
            cluster.close()


def _meta(curves, seed_list, fmus, retuned, t0):
    """What realism.json records."""
    from orchestrator.outputs.results import versions
    from orchestrator.scenario import load_scenario
    table = load_scenario(SCENARIO)["parameters"]
    limits = {"gamma_rate_max": table["plant"]["gamma_rate_max"], "M_max": table["pi_left"]["M_max"],
              "gamma_max": table["plant"]["gamma_max"], **{k: table["sensor"][k] for k in
                                                           ("sigma_xy", "sigma_phi", "T_s")}}
    meta = {"curves": list(curves), "seeds": seed_list, "limits": limits, "tune_seed": TUNE_SEED,
            "tune_ga": TUNE_GA, "fmus": fmus, "scenario": "scenarios/realistic.toml",
            "pid_retuned": retuned, "K_values": list(K_VALUES), "pid_scales": list(PID_SCALES),
            "K_gamma_values": list(K_GAMMA_VALUES), "wall_s": time.perf_counter() - t0,
            "versions": versions()}
    return meta
