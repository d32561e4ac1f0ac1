"""The one table of defaults of a run's settings (:data:`OPTIONS`).

The configuration layer (:func:`orchestrator.config.make_system`) falls back to these
values when neither a keyword nor the scenario file gives a setting; the CLI's help texts
print them (:func:`help_text`); scenario files may hold exactly these keys plus the
trajectory and their three tables (:data:`SCENARIO_KEYS`).
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Option:
    """One run setting: its name, built-in default, allowed values and help text."""

    name: str
    default: object
    help: str
    choices: tuple = None


OPTIONS = (
    Option("controller", "lpc", "trajectory tracker: lpc (Lyapunov, differential form (26)), pid "
                                "(43), lpc-tricycle (Lyapunov, tricycle form (30)-(32)), "
                                "pure-pursuit (Coulter 1992), stanley (Thrun et al. 2006)",
           ("lpc", "pid", "lpc-tricycle", "pure-pursuit", "stanley")),
    Option("gains", "tuned", "PID tracker and PI gains: tuned (gains/tuned.toml), paper "
                             "(Table 2, gains/paper.toml) or a TOML file"),
    Option("stop", 40.0, "stop time [s]"),
    Option("step", 1e-3, "communication step [s]"),
    Option("coupling", "gs", "gs: Gauss-Seidel in Figure 2 order; jacobi: every block on the "
                             "outputs of the previous communication point", ("gs", "jacobi")),
    Option("e_max", 0.40, "track-loss threshold [m] on the error (section 5); inf = never stop"),
    Option("error", "guidance", "the error the track-loss test, fitness (44), the PID's input "
                                "and the headline metrics use: tracking (distance of the "
                                "controlled point to the reference point hd(t)) or guidance "
                                "(signed distance from the path)", ("tracking", "guidance")),
    Option("start", "axle-tangent", "the plant's initial pose, a reading of the paper (README, "
                                 "'Model choices'): axle-zero (A: drive-unit axle on the first "
                                 "desired point, heading 0), point-zero (B: the controlled point "
                                 "there, heading 0), axle-tangent (C: axle there, heading along "
                                 "the tangent), point-tangent (D: controlled point there, "
                                 "tangent); for lpc-tricycle the axle and point of the body",
           ("axle-zero", "point-zero", "axle-tangent", "point-tangent")),
    Option("fmus", "python", "the FMU set of the built-in system: python (the pythonfmu FMUs) "
                             "or native (their C twins, the same interfaces and numbers; built "
                             "when a C compiler exists)", ("python", "native")),
    Option("fmi", 2, "the FMI version of the built-in system's FMUs: 2 (fmus/) or 3 (their FMI "
                     "3.0 versions, fmus/fmi3/: the same blocks and numbers; python set only)",
           (2, 3)),
    Option("sensor", False, "put the pose sensor (PoseSensor.fmu: Gaussian noise, sample and "
                            "hold) between the plant and the blocks that read the pose; any "
                            "sensor.* parameter puts it in too"),
    Option("step_timeout", None, "stop with a fault when one FMU call takes longer than this "
                                 "wall time [s]; none = no limit"),
)
OPTION = {o.name: o for o in OPTIONS}
DEFAULTS = {o.name: o.default for o in OPTIONS}

# Keys a scenario file may hold: the run settings above, the trajectory, and three tables
# (``fmus`` is the FMU set as a string, or a table of component = FMU file).
SCENARIO_KEYS = ("trajectory",) + tuple(OPTION) + ("parameters", "replace", "every")


def help_text(name):
    """The CLI help of option ``name``, ending with its built-in default."""
    o = OPTION[name]
    default = o.default
    shown = "none" if default is None else (f"{default:g}" if isinstance(default, float) else default)
    return f"{o.help} (default {shown})"



# The two error definitions of the paper's readings (docs/model.md) and the column each is
# recorded in: "tracking" is the distance to the reference point hd(t), "guidance" the signed
# distance of the controlled point from the path (the planner's guidance sensor).
ERRORS = {"tracking": "tracker.e", "guidance": "planner.e_gui"}  # definition -> column
assert set(ERRORS) == set(OPTION["error"].choices)
# Every error definition a run records metrics of: the two above and the along-track error,
# the controlled point's signed lag behind hd(t) measured along the path (planner.e_along =
# s - s_gui), which separates a path follower's drift from its distance to the path; no
# track-loss test watches it (a path follower without along-track feedback drifts for ever)
# and, for a tracker that steers its axle (pure pursuit), the guidance error there (the
# second guidance sensor "steered" with a = 0; orchestrator.cosim.figure2.Tracker.steers_axle)
RECORDED_ERRORS = {**ERRORS, "along": "planner.e_along", "guidance-steered": "steered.e_gui"}
