"""``python -m orchestrator studies --study realism``: the comparison under a real AGV's
sensing and actuation (``scenarios/realistic.toml``: pose noise and sampling, wheel-torque,
steering-rate and steering-angle limits; docs/model.md, "A realistic configuration").

Over several noise seeds, on the three curves (every run from the scenario, with
``sensor.seed`` set per run; the metrics are the true guidance error, ``planner.e_gui``):

- ``compare``: the LPC with the paper's K, and every controller with its gains re-tuned by
  the GA under the same noise and limits with the nominal tuning's budget (fitness (44),
  on a tuning seed none of the study's seeds uses; ``RETUNED``): the LPC (``lpc-tuned``),
  its tricycle form, the PID, pure pursuit and Stanley; the same controllers without noise
  or limits (``nominal``, with the gains of gains/tuned.toml) for the ranking flips;
- ``K``: the LPC's K in :data:`K_VALUES`, realistic and nominal (does the best K move?);
- ``pid_scale``: the re-tuned PID at 1, 2, 4 x its gains (does claim 9 survive?);
- ``K_gamma``: the tricycle form's steering-loop gain under the rate limit;
- ``ablation``: both LPC forms with each part of the scenario alone (pose sensor, torque
  limit, steering rate, steering stop, wheel speed), none and all: which part costs what.

Each run is one evaluator task (:mod:`orchestrator.tuning.evaluators`: in this process or
on Dask, as ``tune``). :func:`run_realism` computes the rows;
:mod:`orchestrator.reports.realism_report` writes ``results/realism/`` with verdicts
computed from the numbers.
"""

import math
import sys
import time
from pathlib import Path

import numpy as np

from orchestrator.cosim.system import TRAJECTORIES, check_trajectories
from orchestrator.errors import ConfigError
from orchestrator.paths import RESULTS_DIR, ROOT
from orchestrator.reports.realism_report import STUDY_PARTS, write_outputs
from orchestrator.tuning.ga import DEFAULTS as GA_DEFAULTS

REALISM_DIR = RESULTS_DIR / "realism"
SCENARIO = ROOT / "scenarios" / "realistic.toml"
CONTROLLERS = ("lpc", "lpc-tuned", "lpc-tricycle", "pid", "pure-pursuit", "stanley")  # compare
KIND_OF = {"lpc-tuned": "lpc"}  # the controller (and tuning kind) of a compare row
# the tuning kinds re-tuned under the scenario (the compare rows other than the paper's LPC)
RETUNED = ("lpc", "lpc-tricycle", "pid", "pure-pursuit", "stanley")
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
    "wheel speed": {"plant.v_wheel_max": _FREE},
}
# the ablation: each part of the scenario alone, none and all (the overrides of each)
ABLATION = {"none": {k: v for off in _OFF.values() for k, v in off.items()},
            **{part: {k: v for other, off in _OFF.items() if other != part for k, v in off.items()}
               for part in _OFF},
            "all": {}}
ABLATION_CONTROLLERS = ("lpc", "lpc-tricycle")
DEFAULT_SEEDS = 20  # enough for the spreads and paired tests quoted (issue #29)
FIRST_SEED = 101  # the study's seeds are FIRST_SEED, FIRST_SEED + 1, ...
TUNE_SEED = 1  # the noise seed the gains are re-tuned on (not one of the study's)
# the nominal tuning's budget (gains/tuned.toml: the GA's defaults, the paper's population)
TUNE_GA = {k: GA_DEFAULTS[k] for k in ("population", "generations", "seed")}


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
    rate = steering_rate(r)
    rate = float(np.max(rate)) if len(rate) else 0.0
    torque = max(float(np.max(np.abs(r.column(f"{s}.M")))) for s in ("pi_left", "pi_right")) \
        if len(t) else 0.0
    return {"metrics": result_metrics(r, "guidance"), "late": late_metrics(r, "guidance"),
            "reason": r.reason, "t_end": r.t_end, "gamma_rate_max": rate, "torque_max": torque,
            "tight_share": tight_share(r.column("planner.kappa_d"), r.parameters["plant"]),
            **actuator_figures(r)}


BIND_TOL = 1e-6  # relative: a quantity this close to its limit is at the limit


def steering_rate(r):
    """|dgamma/dt| [rad/s] of a run on each communication step, the step's finite difference
    (one value a step, ``len(time) - 1`` of them): the one definition the peak steering rate
    and the share of steps at the rate limit both use."""
    return np.abs(np.diff(r.column("plant.gamma")) / np.diff(r.column("time")))


def actuator_figures(r):
    """Peak wheel speed [m/s] and yaw rate [rad/s] of a run, and the share of its steps on
    which each limit binds: the wheel torque (|M| at M_max), the steering rate (|dgamma/dt|
    at gamma_rate_max, :func:`steering_rate`, over the steps), the steering stop (gamma at a stop)
    and the wheel speed (at v_wheel_max); None for a limit the run does not have."""
    if not len(r.column("time")):
        return {"wheel_speed_max": 0.0, "yaw_rate_max": 0.0, "bind": {}}
    plant = r.parameters["plant"]
    wheels = np.maximum(np.abs(r.column("plant.v_L")), np.abs(r.column("plant.v_R")))
    gamma = r.column("plant.gamma")
    free = sys.float_info.max

    def share(x, limit):
        return None if not limit < free else float(np.mean(x >= limit * (1.0 - BIND_TOL)))

    torque = np.maximum(np.abs(r.column("pi_left.M")), np.abs(r.column("pi_right.M")))
    rate = steering_rate(r)
    stop = min(abs(plant["gamma_min"]), abs(plant["gamma_max"]))
    return {"wheel_speed_max": float(np.max(wheels)),
            "yaw_rate_max": float(np.max(np.abs(r.column("plant.phi_h_dot")))),
            "bind": {"torque": share(torque, r.parameters["pi_left"]["M_max"]),
                     "steering rate": share(rate, plant["gamma_rate_max"]),
                     "steering stop": share(np.abs(gamma), stop),
                     "wheel speed": share(wheels, plant.get("v_wheel_max", free))}}


def tight_share(kappa, plant):
    """The share of the run's steps on which the desired path is tighter than the drive unit
    can follow for long under the steering stop. The drive unit's path has the curvature
    (dphi_b/dt + dgamma/dt) / V_h = sin(gamma) / L_b + (dgamma/dt) / V_h ((7), (9)): beyond
    sin(min(|gamma_lim|, pi/2)) / L_b it needs gamma to keep turning one way, which the stop
    ends (docs/model.md, "Steering limit"); so a path of larger curvature |kappa_d| over a
    long stretch (the circle: every step) cannot be followed by a point of the drive unit.
    0 without a stop (the largest double or inf: gamma may wind up for ever)."""
    lim = min(abs(plant["gamma_min"]), abs(plant["gamma_max"]))
    if len(kappa) == 0 or lim >= sys.float_info.max:
        return 0.0
    k_max = math.sin(min(lim, math.pi / 2)) / plant["L_b"]  # [1/m]
    return float(np.mean(np.abs(kappa) > k_max))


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
                     "tight_share": out["tight_share"], "wheel_speed_max": out["wheel_speed_max"],
                     "yaw_rate_max": out["yaw_rate_max"],
                     **{f"bind.{k}": v for k, v in out["bind"].items()}, **(tag or {})})
    return rows


def retune(kind, curve, ctx, out_dir):
    """A controller's gains re-tuned by the GA (fitness (44), the nominal budget
    ``TUNE_GA``) under the realistic scenario with the tuning seed; ``{gain: value, ...,
    "fitness": ...}``."""
    from orchestrator.tuning.tune import tune
    r = tune(kind, curve, out=out_dir / f"tune-{kind}-{curve}", gains_out=None, force=True,
             workers=ctx["workers"], scheduler=ctx["scheduler"], security=ctx["security"],
             progress=False, log=lambda m: None, scenario=SCENARIO, fmus=ctx["fmus"],
             parameters={"sensor.seed": TUNE_SEED}, **ctx["tune_ga"])
    return {**{k: float(v) for k, v in r["best"].items()}, "fitness": float(r["fitness"])}


def _gains(values):
    return {f"tracker.{k}": v for k, v in values.items() if k != "fitness"}


def nominal_gains(controller, curve):
    """The nominal row's tracker gains: gains/tuned.toml's table of the Lyapunov trackers,
    which a run does not take by itself (the paper's LPC keeps K = 1.5); {} for the others
    (the run takes theirs from the gains file)."""
    from orchestrator.reports.trackers import tuned_gains
    from orchestrator.tuning.gains import PAPER_GAINS_FIRST
    kind = KIND_OF.get(controller, controller)
    if controller == "lpc" or kind not in PAPER_GAINS_FIRST:
        return {}
    return {f"tracker.{g}": v for g, (v, _) in tuned_gains("tuned", kind, curve).items()}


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
        retuned[c] = {}
        for kind in RETUNED:
            retuned[c][kind] = retune(kind, c, ctx, scratch)
            ctx["progress"](ctx["tune_ga"]["population"] * (ctx["tune_ga"]["generations"] + 1))
        for ctrl in CONTROLLERS:
            kind, tag = KIND_OF.get(ctrl, ctrl), {"controller": ctrl}
            extra = _gains(retuned[c][kind]) if ctrl != "lpc" else {}
            rows["compare"] += _runs(c, kind, True, [{**extra, **p} for p in seed_points], ctx, tag)
            rows["compare"] += _runs(c, kind, False, [nominal_gains(ctrl, c)], ctx, tag)  # one run
        for realistic in (True, False):
            points = [{"tracker.K": k, **p} for k in K_VALUES
                      for p in (seed_points if realistic else [{}])]
            rows["K"] += _runs(c, "lpc", realistic, points, ctx)
        for s in PID_SCALES:
            scaled = {f"tracker.{k}": s * retuned[c]["pid"][k] for k in PID_GAINS}
            rows["pid_scale"] += _runs(c, "pid", True, [{**scaled, **p} for p in seed_points],
                                       ctx, {"scale": s})
        points = [{"tracker.K_gamma": k, **p} for k in K_GAMMA_VALUES for p in seed_points]
        rows["K_gamma"] += _runs(c, "lpc-tricycle", True, points, ctx)
        for ctrl in ABLATION_CONTROLLERS:
            for part, over in ABLATION.items():
                rows["ablation"] += _runs(c, ctrl, True, [{**over, **p} for p in seed_points],
                                          ctx, {"part": part})
    return rows, retuned


def total_runs(curves, seeds, tune_ga=TUNE_GA):
    """The progress bar's total: runs plus the GA's evaluations."""
    n, s = len(curves), len(seeds)
    per_curve = (len(CONTROLLERS) * (s + 1) + len(K_VALUES) * (s + 1) + len(PID_SCALES) * s
                 + len(K_GAMMA_VALUES) * s
                 + len(RETUNED) * tune_ga["population"] * (tune_ga["generations"] + 1)
                 + len(ABLATION_CONTROLLERS) * len(ABLATION) * s)
    return n * per_curve


def run_realism(curves=tuple(TRAJECTORIES), seeds=DEFAULT_SEEDS, workers=None, scheduler=None,
                security=None, out=None, *, progress=True, fmus="native", tune_ga=None):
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
    tune_ga : dict, optional
        ``population``, ``generations`` and ``seed`` of the re-tuning (default ``TUNE_GA``,
        the nominal tuning's budget; a smaller one only for a quick look: REALISM.md says
        which was used).

    Returns
    -------
    dict
        What ``realism.json`` records: settings, re-tuned gains, wall time, versions.
    """
    import sys

    from tqdm import tqdm

    from orchestrator.building import build as fmu_build
    from orchestrator.files import check_output_dir
    from orchestrator.reports.studies_partial import keeping_finished, partial_dir
    from orchestrator.outputs.results import versions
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
    tune_ga = dict(TUNE_GA if tune_ga is None else tune_ga)
    total = total_runs(curves, seed_list, tune_ga)
    bar = tqdm(total=total, desc="realism", unit="run", file=sys.stderr, disable=not progress)
    ctx = {"fmus": fmus, "workers": workers, "scheduler": scheduler, "security": security,
           "progress": bar.update, "client": None, "tune_ga": tune_ga}
    rows, retuned = {}, {}  # filled in place: an interruption keeps what finished
    with keeping_finished(out, partial, rows, total,
                          realism_command(curves, seeds, fmus, out)) as keeper:
        _run(curves, seed_list, ctx, rows, retuned, bar)
        meta = _meta(curves, seed_list, fmus, retuned, t0, tune_ga)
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


def _run(curves, seeds, ctx, rows, retuned, bar):
    """The study's runs on one cluster (or in this process), the bar closed at the end."""
    from orchestrator.files import private_temporary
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


def _meta(curves, seed_list, fmus, retuned, t0, tune_ga):
    """What realism.json records."""
    from orchestrator.outputs.results import versions
    from orchestrator.scenario import load_scenario
    table = load_scenario(SCENARIO)["parameters"]
    limits = {"gamma_rate_max": table["plant"]["gamma_rate_max"], "M_max": table["pi_left"]["M_max"],
              "gamma_max": table["plant"]["gamma_max"], **{k: table["sensor"][k] for k in
                                                           ("sigma_xy", "sigma_phi", "T_s")}}
    meta = {"curves": list(curves), "seeds": seed_list, "limits": limits, "tune_seed": TUNE_SEED,
            "tune_ga": tune_ga, "fmus": fmus, "scenario": "scenarios/realistic.toml",
            "retuned": retuned, "K_values": list(K_VALUES), "pid_scales": list(PID_SCALES),
            "K_gamma_values": list(K_GAMMA_VALUES), "wall_s": time.perf_counter() - t0,
            "versions": versions()}
    return meta
