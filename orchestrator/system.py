"""The co-simulated system as data: components, parameters, connections, steps.

Declared once here (the paper's Figure 2) and used by the master, the CLI and
every export. A user changes it with ``--set comp.var=value``, ``--replace
comp=path.fmu`` or a TOML scenario file; every name is checked against the
FMUs' model descriptions before anything is simulated.
"""

import copy
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ConfigError, FmuFileError
from .fmi import FmuFile

ROOT = Path(__file__).resolve().parent.parent
FMU_DIR = ROOT / "fmus"
RESULTS_DIR = ROOT / "results"

TRAJECTORIES = {"circle": 1, "ellipse": 2, "lemniscate": 3}  # planner.curve
CONTROLLERS = {"lpc": "LpcTracker.fmu", "pid": "PidTracker.fmu"}
COUPLINGS = ("gs", "jacobi")
E_MAX = 0.40  # [m] tracking error at which the track is lost (section 5)

TRACKER_INPUTS = ("x_d", "y_d", "phi_d", "dx_d", "dy_d", "v_refd")
FIGURE2_CONNECTIONS = (
    *[(f"planner.{v}", f"tracker.{v}") for v in TRACKER_INPUTS],
    ("plant.x_h", "tracker.x_h"),
    ("plant.y_h", "tracker.y_h"),
    ("plant.phi_h", "tracker.phi_h"),
    ("tracker.u", "ik.u"),
    ("tracker.w", "ik.w"),
    ("ik.v_L_ref", "pi_left.v_ref"),
    ("ik.v_R_ref", "pi_right.v_ref"),
    ("plant.v_L", "pi_left.v"),
    ("plant.v_R", "pi_right.v"),
    ("pi_left.M", "plant.M_L"),
    ("pi_right.M", "plant.M_R"),
)
# Initial pose of the plant = the planner's point at t0, unless the user sets it.
START_BINDINGS = (("planner.x_d", "plant.x0"), ("planner.y_d", "plant.y0"))


@dataclass
class Component:
    name: str
    fmu: str  # path of the FMU file
    parameters: dict = field(default_factory=dict)  # name -> value set before initialisation
    every: int = 1  # steps of this component, in base communication steps


@dataclass(frozen=True)
class Connection:
    src: str
    src_var: str
    dst: str
    dst_var: str

    def __str__(self):
        return f"{self.src}.{self.src_var} -> {self.dst}.{self.dst_var}"


@dataclass
class System:
    components: dict  # name -> Component, in declaration order
    connections: list
    start_bindings: list = field(default_factory=list)  # Connection evaluated once at t0
    loop_breakers: tuple = ("plant",)
    step: float = 1e-3  # [s] base communication step
    stop: float = 40.0  # [s] stop time
    coupling: str = "gs"  # "gs" Gauss-Seidel in dependency order, or "jacobi"
    monitor: tuple = ("tracker", "e", E_MAX)  # stop with track_lost when exceeded
    step_timeout: float = None  # [s] wall-time limit of one FMU call; None = no limit
    label: str = "custom"

    def copy(self):
        return copy.deepcopy(self)


def split_name(text, what="variable"):
    """'comp.var' -> ('comp', 'var'), or ConfigError."""
    comp, dot, var = text.partition(".")
    if not dot or not comp or not var:
        raise ConfigError(f"{what} must be written component.variable, got {text!r}")
    return comp, var


def _conn(pair):
    (src, sv), (dst, dv) = split_name(pair[0]), split_name(pair[1])
    return Connection(src, sv, dst, dv)


def figure2_system(trajectory, controller="lpc", fmu_dir=FMU_DIR):
    """The paper's Figure 2 for ``trajectory`` and ``controller``."""
    if trajectory not in TRAJECTORIES:
        raise ConfigError(f"unknown trajectory {trajectory!r}; allowed: {', '.join(TRAJECTORIES)}")
    if controller not in CONTROLLERS:
        raise ConfigError(f"unknown controller {controller!r}; allowed: {', '.join(CONTROLLERS)}")
    d = Path(fmu_dir)
    comps = [
        Component("planner", str(d / "TrajectoryPlanner.fmu"), {"curve": TRAJECTORIES[trajectory]}),
        Component("tracker", str(d / CONTROLLERS[controller])),
        Component("ik", str(d / "InverseKinematics.fmu")),
        Component("pi_left", str(d / "PiSpeedController.fmu")),
        Component("pi_right", str(d / "PiSpeedController.fmu")),
        Component("plant", str(d / "AgvPlant.fmu")),
    ]
    return System(
        components={c.name: c for c in comps},
        connections=[_conn(p) for p in FIGURE2_CONNECTIONS],
        start_bindings=[_conn(p) for p in START_BINDINGS],
        label=f"{trajectory}-{controller}",
    )


def positive_finite(name, value):
    """``value`` as a float, or ConfigError unless it is finite and > 0."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number > 0, got {value!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise ConfigError(f"{name} must be finite and > 0, got {value!r}")
    return x


def parse_value(text):
    """A --set value: a number (int, float, inf, nan are parsed; checks come later)."""
    t = text.strip()
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        raise ConfigError(f"value must be a number, got {text!r}") from None


def apply_set(system, assignment):
    """Apply one ``comp.var=value`` assignment."""
    name, eq, value = assignment.partition("=")
    if not eq:
        raise ConfigError(f"--set expects component.variable=value, got {assignment!r}")
    comp, var = split_name(name.strip(), "--set name")
    _component(system, comp).parameters[var] = parse_value(value)


def apply_replace(system, assignment):
    """Apply one ``comp=path.fmu`` replacement."""
    comp, eq, path = assignment.partition("=")
    if not eq or not path.strip():
        raise ConfigError(f"--replace expects component=path.fmu, got {assignment!r}")
    _component(system, comp.strip()).fmu = os.path.abspath(path.strip())


def _component(system, name):
    if name not in system.components:
        raise ConfigError(f"unknown component {name!r}; components: {', '.join(system.components)}")
    return system.components[name]


SCENARIO_KEYS = ("trajectory", "controller", "stop", "step", "coupling", "parameters", "fmus", "every",
                 "step_timeout")


def read_toml(path, what, hint=""):
    """Parse the TOML file ``path``; ConfigError naming ``what`` it is if that fails."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{what} not found: {path}{hint}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{what} {path} is not valid TOML: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror}") from None


def check_trajectories(names):
    """The trajectory names, or ConfigError naming the first unknown one."""
    for c in names:
        if c not in TRAJECTORIES:
            raise ConfigError(f"unknown trajectory {c!r}; allowed: {', '.join(TRAJECTORIES)}")
    return tuple(names)


def load_scenario(path):
    """Read a TOML scenario file into a dict with only known keys."""
    data = read_toml(path, "scenario file")
    unknown = sorted(set(data) - set(SCENARIO_KEYS))
    if unknown:
        raise ConfigError(f"scenario file {path}: unknown key {unknown[0]!r}; "
                          f"allowed: {', '.join(SCENARIO_KEYS)}")
    for key in ("parameters", "fmus", "every"):
        if key in data and not isinstance(data[key], dict):
            raise ConfigError(f"scenario file {path}: [{key}] must be a table")
    for key in ("trajectory", "controller", "coupling"):
        if key in data and not isinstance(data[key], str):
            raise ConfigError(f"scenario file {path}: {key} must be a string")
    return data


def apply_scenario(system, data, base_dir="."):
    """Apply the ``parameters``/``fmus``/``every``/``step``/``stop``/``coupling`` of a scenario."""
    for comp, table in data.get("parameters", {}).items():
        if not isinstance(table, dict):
            raise ConfigError(f"[parameters.{comp}] must be a table of variable = number")
        target = _component(system, comp)
        for var, value in table.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{comp}.{var} must be a number, got {value!r}")
            target.parameters[var] = value
    for comp, path in data.get("fmus", {}).items():
        if not isinstance(path, str):
            raise ConfigError(f"[fmus] {comp} must be a path string, got {path!r}")
        _component(system, comp).fmu = os.path.join(base_dir, path)
    for comp, every in data.get("every", {}).items():
        _component(system, comp).every = every
    if "step" in data:
        system.step = data["step"]
    if "stop" in data:
        system.stop = data["stop"]
    if "coupling" in data:
        system.coupling = data["coupling"]
    if "step_timeout" in data:
        system.step_timeout = data["step_timeout"]


def check_value(comp, var, variable, value):
    """Check a parameter value against the variable's type; return the value to set."""
    where = f"{comp}.{var}"
    if isinstance(value, bool):
        raise ConfigError(f"{where} must be a number, got {value!r}")
    if variable.type == "Integer":
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"{where} is an Integer, got {value!r}")
        return int(value)
    if variable.type != "Real":
        raise ConfigError(f"{where} has type {variable.type}; only Real and Integer can be set")
    x = float(value)
    if math.isnan(x):
        raise ConfigError(f"{where} must be a finite number, got nan")
    if math.isinf(x):
        start = float(variable.start) if variable.start is not None else 0.0
        if not (math.isinf(start) and start == x):
            raise ConfigError(f"{where} must be finite, got {value!r}"
                              " (inf is allowed only where the default is inf, meaning no limit)")
        return x
    if abs(x) > 1e15:
        raise ConfigError(f"{where} = {value!r} is out of range (|value| <= 1e15)")
    return x


def topological_order(system):
    """Component order for Gauss-Seidel: each block after the blocks it reads from,
    except that the outputs of loop breakers count as values of the previous step."""
    names = list(system.components)
    deps = {n: set() for n in names}
    for c in system.connections:
        if c.src not in system.loop_breakers and c.src != c.dst:
            deps[c.dst].add(c.src)
    order = []
    while len(order) < len(names):
        ready = [n for n in names if n not in order and deps[n] <= set(order)]
        if not ready:
            rest = [n for n in names if n not in order]
            raise ConfigError(f"algebraic loop among {', '.join(rest)}: declare a loop breaker")
        order.append(ready[0])
    return order


def validate(system):
    """Check everything against the FMU files before any instance exists.

    Returns ``{component: FmuFile}``. Raises ConfigError (or FmuFileError).
    """
    system.step = positive_finite("step", system.step)
    system.stop = positive_finite("stop time", system.stop)
    n = round(system.stop / system.step)
    if abs(n * system.step - system.stop) > 1e-9 * system.stop:
        raise ConfigError(f"stop time {system.stop} s is not a whole number of steps of {system.step} s")
    if n > 10**9:
        raise ConfigError(f"{n} steps is too many (at most 1e9)")
    if system.step_timeout is not None:
        system.step_timeout = positive_finite("step timeout", system.step_timeout)
    if system.coupling not in COUPLINGS:
        raise ConfigError(f"unknown coupling {system.coupling!r}; allowed: {', '.join(COUPLINGS)}")
    files, cache = {}, {}
    for comp in system.components.values():
        path = os.path.abspath(comp.fmu)
        if path not in cache:
            try:
                cache[path] = FmuFile(path)
            except FmuFileError as exc:
                raise FmuFileError(f"component {comp.name}: {exc}") from None
        files[comp.name] = cache[path]
        if isinstance(comp.every, bool) or not isinstance(comp.every, int) or comp.every < 1:
            raise ConfigError(f"{comp.name}: every must be an integer >= 1 base steps, got {comp.every!r}")
        for var, value in comp.parameters.items():
            v = files[comp.name].variable(var, "parameter", comp.name)
            comp.parameters[var] = check_value(comp.name, var, v, value)
    seen = {}
    for c in list(system.connections) + list(system.start_bindings):
        for name in (c.src, c.dst):
            if name not in system.components:
                raise ConfigError(f"connection {c}: unknown component {name!r}")
    for c in system.connections:
        s = files[c.src].variable(c.src_var, "output", c.src)
        d = files[c.dst].variable(c.dst_var, "input", c.dst)
        if s.type != d.type or s.type != "Real":
            raise ConfigError(f"connection {c}: types {s.type} -> {d.type}; only Real -> Real is supported")
        if (c.dst, c.dst_var) in seen:
            raise ConfigError(f"{c.dst}.{c.dst_var} is connected twice ({seen[(c.dst, c.dst_var)]} and {c})")
        seen[(c.dst, c.dst_var)] = c
    order = topological_order(system)
    for b in system.start_bindings:
        files[b.src].variable(b.src_var, "output", b.src)
        files[b.dst].variable(b.dst_var, "parameter", b.dst)
        if order.index(b.src) > order.index(b.dst):
            raise ConfigError(f"start binding {b}: {b.src} must come before {b.dst}")
    comp, var, _ = system.monitor
    if comp in files:
        files[comp].variable(var, "output", comp)
    return files
