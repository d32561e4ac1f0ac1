"""The one registry of a run's settings (:data:`OPTIONS`): one row declares one setting.

A row (:class:`Option`) gives a setting's name (the keyword of
:func:`orchestrator.config.make_system` and the key of a scenario file), its built-in
default, help text, allowed values (``choices``) or bound, the kind of value it takes
(:data:`NAME`, :data:`PATH`, :data:`NUMBER`, :data:`INTEGER`, :data:`FLAG`), its unit,
its command-line flag and metavar, and whether an SSD system takes it. Everything else is
generated from the rows:

- the keywords :func:`~orchestrator.config.make_system` accepts, their type checks
  (:mod:`orchestrator.keywords`) and the value checks of the resolved settings
  (:func:`check_setting`, before anything is instantiated);
- the keys and value types of scenario files (:data:`SCENARIO_KEYS`,
  :mod:`orchestrator.scenario`);
- the command-line options of every command that configures a run
  (:func:`orchestrator.commands.options.add_system_options`) and their help
  (:func:`help_text`);
- the option table of docs/running.md (:func:`markdown_table`; a test compares them).

Adding a setting is one row here (plus its test and where the system uses it).
"""

import math
from dataclasses import dataclass
from numbers import Integral, Real
from os import PathLike
from typing import Callable

from orchestrator.errors import ConfigError


def is_number(value):
    """True for an int or float (numpy's included), False for a bool, a string, ..."""
    return isinstance(value, Real) and not isinstance(value, bool)


@dataclass(frozen=True)
class Kind:
    """The kind of value a setting takes: how a keyword, a scenario value and a
    command-line argument of it are checked (the phrases end ``... must be <phrase>``)."""

    name: str
    accepts: Callable  # accepts(value): a keyword's value has the right type
    phrase: str  # what a keyword must be: "a number (int or float)"
    toml: str  # what a scenario value must be: "a number"


NAME = Kind("name", lambda v: isinstance(v, str), "a string (a name)", "a string")
PATH = Kind("path", lambda v: isinstance(v, (str, PathLike)), "a path (str or os.PathLike)",
            "a string")
NUMBER = Kind("number", is_number, "a number (int or float)", "a number")
INTEGER = Kind("integer", lambda v: isinstance(v, Integral) and not isinstance(v, bool),
               "an integer", "an integer")
FLAG = Kind("flag", lambda v: isinstance(v, bool), "True or False", "true or false")


@dataclass(frozen=True)
class Positive:
    """The bound ``value > 0``: finite unless ``infinite`` says what ``inf`` means;
    ``what`` names the setting in the message (default: its name)."""

    what: str = None
    infinite: str = None  # e.g. "inf = never stop": inf is allowed

    def describe(self):
        """The bound as the docs' table states it."""
        return "> 0 or inf" if self.infinite else "finite, > 0"

    def check(self, name, value, unit=""):
        """``value`` as a float, or ConfigError with a one-line message."""
        what, u = self.what or name, f" [{unit}]" if unit else ""
        if self.infinite:
            if not is_number(value):
                try:
                    value = float(value)
                except (TypeError, ValueError):
                    raise ConfigError(f"{what} must be a number > 0{u} or inf, "
                                      f"got {value!r}") from None
            if math.isnan(value) or value <= 0.0:
                raise ConfigError(f"{what} must be > 0{u} ({self.infinite}), got {value!r}")
            return float(value)
        if not is_number(value):
            raise ConfigError(f"{what} must be a number > 0, got {value!r}")
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f"{what} must be finite and > 0, got {value!r}")
        return float(value)


@dataclass(frozen=True)
class Option:
    """One run setting, declared once.

    ``name`` is the keyword and the scenario key; ``flag`` the command-line option
    (default ``--name`` with ``-`` for ``_``); a ``default`` of None means "none" (no limit)
    and is then allowed as a value; ``ssd`` marks the settings an SSD system takes too.
    """

    name: str
    default: object
    help: str
    choices: tuple = None
    kind: Kind = NAME
    unit: str = ""
    bound: Positive = None
    metavar: str = None
    ssd: bool = False
    flag: str = None

    @property
    def option(self):
        """The command-line flag, e.g. ``--e-max``."""
        return self.flag or "--" + self.name.replace("_", "-")


_CONTROLLERS = ("lpc", "pid", "lpc-tricycle", "pure-pursuit", "stanley")
_STARTS = ("axle-zero", "point-zero", "axle-tangent", "point-tangent")

OPTIONS = (
    Option("controller", "lpc", "trajectory tracker: lpc (Lyapunov, differential form (26)), pid "
                                "(43), lpc-tricycle (Lyapunov, tricycle form (30)-(32)), "
                                "pure-pursuit (Coulter 1992), stanley (Thrun et al. 2006)",
           _CONTROLLERS),
    Option("gains", "tuned", "PID tracker and PI gains: tuned (gains/tuned.toml), paper "
                             "(Table 2, gains/paper.toml) or a TOML file",
           kind=PATH, metavar="paper|tuned|FILE"),
    Option("stop", 40.0, "stop time", kind=NUMBER, unit="s", bound=Positive("stop time"),
           metavar="T", ssd=True),
    Option("step", 1e-3, "communication step", kind=NUMBER, unit="s", bound=Positive(),
           metavar="H", ssd=True),
    Option("coupling", "gs", "gs: Gauss-Seidel in Figure 2 order; jacobi: every block on the "
                             "outputs of the previous communication point", ("gs", "jacobi"),
           ssd=True),
    Option("e_max", 0.40, "track-loss threshold on the error (section 5); inf = never stop",
           kind=NUMBER, unit="m", bound=Positive(infinite="inf = never stop"), metavar="METRES",
           ssd=True),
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
           _STARTS),
    Option("fmus", "python", "the FMU set of the built-in system: python (the pythonfmu FMUs) "
                             "or native (their C twins, the same interfaces and numbers; built "
                             "when a C compiler exists)", ("python", "native")),
    Option("fmi", 2, "the FMI version of the built-in system's FMUs: 2 (fmus/) or 3 (their FMI "
                     "3.0 versions, fmus/fmi3/: the same blocks and numbers, both sets)",
           (2, 3), kind=INTEGER, metavar="2|3"),
    Option("plant", "cs", "how the plant is integrated: cs (co-simulation: its own RK4) or me "
                          "(Model Exchange: the FMI 3.0 plant's equations, integrated by fmpy's "
                          "CVODE between communication points; fmi 3 or an FMI 3.0 plant FMU)",
           ("cs", "me")),
    Option("sensor", False, "put the pose sensor (PoseSensor.fmu: Gaussian noise, sample and "
                            "hold) between the plant and the blocks that read the pose; any "
                            "sensor.* parameter puts it in too", kind=FLAG),
    Option("step_timeout", None, "stop with a fault when one FMU call takes longer than this "
                                 "many seconds of wall time; none = no limit", kind=NUMBER, unit="s",
           bound=Positive("step timeout"), metavar="SECONDS", ssd=True),
)
OPTION = {o.name: o for o in OPTIONS}
DEFAULTS = {o.name: o.default for o in OPTIONS}

# Keys a scenario file may hold: the run settings above, the trajectory, and three tables
# (``fmus`` is the FMU set as a string, or a table of component = FMU file).
SCENARIO_KEYS = ("trajectory",) + tuple(OPTION) + ("parameters", "replace", "every")


def shown(value):
    """A default or choice as the help and the docs print it (``none``, ``0.001``)."""
    if value is None:
        return "none"
    return f"{value:g}" if isinstance(value, float) else str(value)


def help_text(name):
    """The CLI help of option ``name``: its help and built-in default (with its unit)."""
    o = OPTION[name]
    unit = f" {o.unit}" if o.unit and o.default is not None else ""
    return f"{o.help} (default {shown(o.default)}{unit})"


def check_setting(name, value):
    """The resolved value of setting ``name`` (a keyword's, the scenario's or the default),
    or ConfigError unless it is one of its choices and within its bound; a number within a
    bound is returned as a float."""
    o = OPTION[name]
    if value is None and o.default is None:
        return None
    if o.choices and value not in o.choices:
        raise ConfigError(f"unknown {name} {value!r}; allowed: {', '.join(map(str, o.choices))}")
    if o.bound is not None:
        return o.bound.check(name, value, o.unit)
    return value


def markdown_table():
    """The option table of docs/running.md, generated from :data:`OPTIONS`."""
    rows = ["| option | keyword, scenario key | type | allowed | unit | default | `--system` | meaning |",
            "|---|---|---|---|---|---|---|---|"]
    for o in OPTIONS:
        value = o.metavar or (o.kind.name.upper() if o.kind is not FLAG else "")
        flag = f"`{o.option} {value}`".replace(" `", "`").replace("|", "\\|")
        allowed = (", ".join(f"`{c}`" for c in o.choices) if o.choices else
                   o.bound.describe() if o.bound else "-") + (" or none" if o.default is None else "")
        rows.append(f"| {flag} | `{o.name}` | {o.kind.name} | {allowed} | {o.unit or '-'} | "
                    f"`{shown(o.default)}` | {'yes' if o.ssd else '-'} | {o.help} |")
    return "\n".join(rows) + "\n"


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
