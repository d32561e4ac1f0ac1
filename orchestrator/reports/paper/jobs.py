"""The runs of the paper's reproduction (``python -m orchestrator paper``, see
:mod:`orchestrator.reports.paper.run`): their declaration (:func:`jobs`) and the task that runs one
(:func:`run_job`, on a worker). The runs:

- ``main``: LPC and PID on each curve under the default reading (Table 3, Figures 10-15);
- ``reading``: every reading of the initial pose (``start``), the error definition
  (``error``) and the printed displacement (``a`` = 0.08 m or 0.0008 m), LPC, PID with
  the committed gains and PID with Table 2's, on each curve: the evidence for the default;
- ``ksens``: the LPC with K = 0.5, 1, 1.5 from the paper's off-path starts (Figures 16-18);
- ``poor``: a poorly tuned PID (Figures 7-9);
- ``steer``: the differential and the tricycle form of the LPC with and without the
  +-90 degree steering limit, the tricycle form with both readings of (31).
"""

import math
from dataclasses import dataclass, field

import numpy as np

from orchestrator.cosim.system import TRAJECTORIES
from orchestrator.defaults import ERRORS as ERROR_COLUMN  # error definition -> recorded column
from orchestrator.defaults import OPTION
from orchestrator.outputs.metrics import STARTUP as LATER  # [s] the end of the start-up

CURVES = tuple(TRAJECTORIES)
STARTS = OPTION["start"].choices
ERRORS = OPTION["error"].choices
A_READINGS = (0.08, 0.0008)  # [m] the displacement a read as 0.08 m, or as printed, 0.08 cm
OFF_PATH_START = {"circle": (0.3, 0.0), "ellipse": (0.7, 0.0), "lemniscate": (1.2, 0.0)}  # [m]
K_VALUES = (0.5, 1.0, 1.5)  # [1/s] Figures 16-18
# [1/s] the LPC's K under every reading (the paper gives no K for Table 3; the default is
# the FMU's, params.LPC_K = 1.5, whose runs are the readings' own): how much the chosen
# reading depends on it (readings.md)
READING_K = (0.5, 1.0, 3.0)
KGAMMA_VALUES = (3.0, 10.0, 100.0, 1000.0)  # [1/s] the tricycle form's K_gamma beside its 30
PID_GAIN_FACTORS = (2.0, 4.0, 16.0)  # the committed PID gains times these
POOR_PID = {"Kp": 4.0, "Ki": 0.0, "Kd": 0.0}  # Figures 7-9: proportional only, far too low
GAMMA_LIMIT = math.pi / 2  # [rad] the steering limit tried (9)
# The steering comparison starts each form with its own controlled point on the first desired
# point, heading along the tangent (D), so both begin on the path (the tricycle form's point
# is on the body, L_b - a behind the drive unit; its C start puts the body's rear axle there).
STEER_START = "point-tangent"
FIGURE_COLUMNS = ("planner.x_d", "planner.y_d", "planner.kappa_d", "plant.x_h", "plant.y_h",
                  "plant.phi_h", "plant.x_b", "plant.y_b", "plant.phi_b", "tracker.e",
                  "tracker.e_x", "tracker.e_y", "planner.e_gui", "tracker.V", "plant.phi_h_dot",
                  "plant.a_lat", "plant.V_h",
                  "planner.v_refd", "tracker.u", "tracker.w", "plant.gamma")
START_UP = 1.0  # [s] the start-up window of the yaw-rate cue


@dataclass
class Job:
    """One run of the paper: a key, the keywords of :func:`orchestrator.simulate`, and
    whether its figure columns are kept."""

    key: tuple
    options: dict
    columns: bool = False
    notes: dict = field(default_factory=dict)


def jobs(curves, gains):
    """Every run of the paper for ``curves`` with gains file ``gains``."""
    out = []
    for c in curves:
        for ctrl in ("lpc", "pid"):
            out.append(Job(("main", c, ctrl), {"controller": ctrl}, columns=True))
        for start in STARTS:
            for error in ERRORS:
                for a in A_READINGS:
                    params = {} if a == A_READINGS[0] else {"tracker.a": a}
                    for ctrl, g in (("lpc", gains), ("pid", gains), ("pid", "paper")):
                        out.append(Job(("reading", start, error, a, c, ctrl, g),
                                       {"controller": ctrl, "start": start, "error": error,
                                        "gains": g, "parameters": params}))
                    for k in READING_K:
                        out.append(Job(("readingK", start, error, a, c, k),
                                       {"controller": "lpc", "start": start, "error": error,
                                        "parameters": {**params, "tracker.K": k}}))
        x0, y0 = OFF_PATH_START[c]
        for k in K_VALUES:
            out.append(Job(("ksens", c, k), {"parameters": {"tracker.K": k, "plant.x0": x0,
                                                            "plant.y0": y0},
                                             "e_max": math.inf}, columns=True))
        for factor in PID_GAIN_FACTORS:  # the committed PID gains scaled: is the LPC still better?
            out.append(Job(("pidgain", c, factor), {"controller": "pid", "pid_scale": factor}))
        for kg in KGAMMA_VALUES:  # the tricycle form under the limit, as its "steer" job
            out.append(Job(("kgamma", c, kg), {"controller": "lpc-tricycle", "start": STEER_START,
                                               "parameters": {"tracker.K_gamma": kg,
                                                              "plant.gamma_max": GAMMA_LIMIT,
                                                              "plant.gamma_min": -GAMMA_LIMIT}}))
        out.append(Job(("poor", c), {"controller": "pid", "parameters": {
            f"tracker.{n}": v for n, v in POOR_PID.items()}}, columns=True))
        for ctrl in ("lpc", "lpc-tricycle"):
            for limit in (None, GAMMA_LIMIT):
                for form in ((1, 2) if ctrl == "lpc-tricycle" else (None,)):
                    params = {} if limit is None else {"plant.gamma_max": limit,
                                                       "plant.gamma_min": -limit}
                    if form is not None:
                        params["tracker.speed_form"] = form
                    out.append(Job(("steer", c, ctrl, limit is not None, form),
                                   {"controller": ctrl, "parameters": params,
                                    "start": STEER_START}, columns=form != 2))
    for j in out:
        j.options.setdefault("gains", gains)
        j.options["trajectory"] = j.key[4] if j.key[0] in ("reading", "readingK") else j.key[1]
    return out


def _peak(values, mask):
    return float(np.max(np.abs(values[mask]))) if np.any(mask) else float("nan")


def run_job(job):
    """Run one job (a worker task); return its outcome, metrics of both error definitions
    and the scalars the report needs (and its figure columns if asked)."""
    from orchestrator.api import simulate
    options = dict(job.options)
    scale = options.pop("pid_scale", None)
    if scale is not None:  # the committed gains of the curve (as make_system resolves them), scaled
        from orchestrator.config import make_system
        g = make_system(options["trajectory"], controller="pid",
                        gains=options["gains"]).components["tracker"].parameters
        options["parameters"] = {f"tracker.{k}": scale * g[k] for k in ("Kp", "Ki", "Kd")}
    run = simulate(build=False, **options)
    if run.reason == "interrupted":
        raise KeyboardInterrupt
    t = run["time"]
    yaw = run["plant.phi_h_dot"]
    out = {"key": job.key, "errors": run.errors, "completed": run.completed,
           "reason": run.reason, "message": run.message, "t_end": run.t_end,
           "parameters": run.parameters, "wall": run.result.wall_loop,
           "yaw_start": _peak(yaw, t <= START_UP), "yaw_later": _peak(yaw, t > LATER),
           "yaw_peak": _peak(yaw, t > 0), "w_peak": _peak(run["tracker.w"], t > 0),
           "gamma_max": _peak(run["plant.gamma"], t > 0),
           "gamma_max_later": _peak(run["plant.gamma"], t > LATER)}
    for name, col in ERROR_COLUMN.items():
        e = np.abs(run[col])
        out[f"t_max_{name}"] = float(t[int(np.argmax(e))]) if len(e) else float("nan")
    if job.columns:
        out["columns"] = {c: run[c].copy() for c in ("time",) + FIGURE_COLUMNS if c in run}
    return out
