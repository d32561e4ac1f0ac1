"""The co-simulated system as data: components, parameters, connections, steps.

The model of a system (:class:`System`, :class:`Component`) and its checks; the paper's
Figure 2 is declared on it in :mod:`orchestrator.cosim.figure2`. Used by the master, the
configuration layer (:mod:`orchestrator.config`) and every export. Every name is
checked against the FMUs' model descriptions (:func:`validate`) before anything is
instantiated.

Besides the connections that carry signals every step, a system declares what happens
once, before the first step:

- ``start_pose`` (:class:`StartPose`): how the plant's initial pose follows from the
  planner's first point, one of the readings in ``START_POSES`` (docs/choices.md);
- ``links``: parameters that take another component's parameter value unless set
  explicitly (the planner's sensor offset ``a`` is the tracker's ``a``), applied only when
  both components have the parameter.

Wiring by name: every input of every component must be fed. An input that no declared
connection feeds reads the output of the same name of the first of ``System.feeders``
that has one (the Figure 2 system: the planner, then the plant), so a replaced tracker
gets any of the planner's outputs and the plant's poses by naming them; an input set as a
parameter (``--set comp.input=VALUE``) is held at that value instead of connected; any
other input is a ConfigError naming it and the outputs it could have read
(:func:`wire`). :func:`wiring` lists the result.
"""

import copy
import math
import os
from dataclasses import dataclass, field

from orchestrator.cosim.binaries import check_module_clashes
from orchestrator.cosim.fmi import FmuFile
from orchestrator.cosim.fmu_store import check_installed
from orchestrator.cosim.values import INT_RANGE, TRAJECTORIES, check_value  # noqa: F401  (API)
from orchestrator.cosim.wiring import Connection, applied_links, wire
from orchestrator.defaults import OPTION, check_setting
from orchestrator.errors import ConfigError, FmuFileError

# Each Python FMU's native (C) twin: same interface, same numbers (orchestrator.building.build_c)
NATIVE_TWINS = {
    "TrajectoryPlanner.fmu": "TrajectoryPlannerC.fmu",
    "LpcTracker.fmu": "LpcTrackerC.fmu",
    "PidTracker.fmu": "PidTrackerC.fmu",
    "InverseKinematics.fmu": "InverseKinematicsC.fmu",
    "PiSpeedController.fmu": "PiSpeedControllerC.fmu",
    "AgvPlant.fmu": "AgvPlantC.fmu",
    "LpcTricycleTracker.fmu": "LpcTricycleTrackerC.fmu",
    "PurePursuitTracker.fmu": "PurePursuitTrackerC.fmu",
    "StanleyTracker.fmu": "StanleyTrackerC.fmu",
    "PoseSensor.fmu": "PoseSensorC.fmu",
}
FMU_SETS = {"python": {}, "native": NATIVE_TWINS}  # file name -> the set's file name
COUPLINGS = OPTION["coupling"].choices
E_MAX = OPTION["e_max"].default  # [m] error at which the track is lost (section 5)

# the pose sensor (PoseSensor.fmu, component "sensor"), when a system has one: what it reads
# and what it outputs, in the order x, y, heading
POSE_SENSOR = {"inputs": ("x", "y", "phi"), "outputs": ("x_m", "y_m", "phi_m")}
SENSOR_PERIOD_TOL = 1e-9  # [-] relative: T_s = N h to this (agv_laws.sensor.PERIOD_TOL)


@dataclass(frozen=True)
class StartPose:
    """How the plant's initial pose follows from the planner's first point at t0.

    ``heading``: ``zero`` (phi0 = 0) or ``tangent`` (phi0 = the curve's tangent angle
    phi_d(0)). ``point``: ``axle`` (the axle centre of the pose the tracker controls on the
    first point: the drive unit's, or for the tricycle form the body's rear axle) or
    ``controlled`` (the controlled point on it). The point lies ``offset`` ahead of the
    drive-unit axle (x0, y0) along phi0, so (x0, y0) = (x_d, y_d) - offset (cos phi0, sin
    phi0); ``offset`` is the sum of the parameter values ``coef * comp.var`` of
    ``offset_terms`` (controlled) or ``axle_terms`` (axle; none: 0). Each of the plant's
    ``x0, y0, phi0`` set explicitly keeps its value."""

    heading: str
    point: str
    source: tuple = ("planner.x_d", "planner.y_d", "planner.phi_d")  # outputs at t0
    target: tuple = ("plant.x0", "plant.y0", "plant.phi0")  # parameters
    offset_terms: tuple = (("tracker.a", 1.0),)
    axle_terms: tuple = ()

    @property
    def terms(self):
        """The terms of the offset of the point placed on the first point."""
        return self.offset_terms if self.point == "controlled" else self.axle_terms

    def pose(self, x_d, y_d, phi_d, offset):
        """(x0, y0, phi0) [m, m, rad] for the first point (x_d, y_d, phi_d)."""
        phi0 = phi_d if self.heading == "tangent" else 0.0
        if not offset:  # the drive-unit axle itself: exactly the first point
            return x_d, y_d, phi0
        return x_d - offset * math.cos(phi0), y_d - offset * math.sin(phi0), phi0


# The readings of the initial pose (docs/choices.md; the evidence in results/paper).
START_POSES = {
    "axle-zero": StartPose("zero", "axle"),  # (A) drive-unit axle on the first point, heading 0
    "point-zero": StartPose("zero", "controlled"),  # (B) controlled point on it, heading 0
    "axle-tangent": StartPose("tangent", "axle"),  # (C) axle on it, heading along the tangent
    "point-tangent": StartPose("tangent", "controlled"),  # (D) controlled point on it, tangent
}
assert set(START_POSES) == set(OPTION["start"].choices)


@dataclass
class Component:
    name: str
    fmu: str  # path of the FMU file
    parameters: dict = field(default_factory=dict)  # name -> value set before initialisation
    every: int = 1  # steps of this component, in base communication steps
    readings: dict = field(default_factory=dict)  # parameters a reading implies, unless set
    interface: str = "cs"  # "me": an FMI 3.0 Model Exchange instance (orchestrator.cosim.model_exchange)


@dataclass
class System:
    components: dict  # name -> Component, in declaration order
    connections: list
    start_pose: StartPose = None  # None: the plant starts where its parameters say
    links: list = field(default_factory=list)  # Connection parameter -> parameter, at t0
    loop_breakers: tuple = ("plant",)
    step: float = OPTION["step"].default  # [s] base communication step
    stop: float = OPTION["stop"].default  # [s] stop time
    coupling: str = OPTION["coupling"].default  # "gs" Gauss-Seidel (dependency order), "jacobi"
    monitor: tuple = ("tracker", "e", E_MAX)  # stop with track_lost when |value| exceeds
    step_timeout: float = None  # [s] wall-time limit of one FMU call; None = no limit
    label: str = "custom"
    settings: dict = field(default_factory=dict)  # what the configuration layer resolved
    feeders: tuple = ()  # components whose outputs feed unconnected inputs of the same name
    optional: list = field(default_factory=list)  # connections applied if the target has the input
    fixed: dict = field(default_factory=dict)  # curve parameter -> its trajectory (check_fixed)

    def copy(self):
        return copy.deepcopy(self)


def split_name(text, what="variable"):
    """'comp.var' -> ('comp', 'var'), or ConfigError."""
    comp, dot, var = str(text).partition(".")
    if not dot or not comp or not var:
        raise ConfigError(f"{what} must be written component.variable, got {text!r}")
    return comp, var


def _conn(pair):
    (src, sv), (dst, dv) = split_name(pair[0]), split_name(pair[1])
    return Connection(src, sv, dst, dv)


def component(system, name):
    """The component ``name`` of ``system``, or ConfigError listing the components."""
    if name not in system.components:
        raise ConfigError(f"unknown component {name!r}; components: {', '.join(system.components)}")
    return system.components[name]


def check_trajectories(names):
    """The trajectory names, or ConfigError naming the first unknown one."""
    for c in names:
        if c not in TRAJECTORIES:
            raise ConfigError(f"unknown trajectory {c!r}; allowed: {', '.join(TRAJECTORIES)}")
    return tuple(names)


def topological_order(system):
    """Component order for Gauss-Seidel: each block after the blocks it reads from, except
    that the outputs of loop breakers count as values of the previous step."""
    names = list(system.components)
    deps = {n: set() for n in names}
    for c in system.connections:
        if c.src not in system.loop_breakers:
            deps[c.dst].add(c.src)
    for n in (n for n in names if n in deps[n]):  # a block that feeds itself: a loop of one
        raise ConfigError(f"algebraic loop: {n} feeds its own input; declare {n} a loop breaker")
    order = []
    while len(order) < len(names):
        ready = [n for n in names if n not in order and deps[n] <= set(order)]
        if not ready:
            rest = [n for n in names if n not in order]
            raise ConfigError(f"algebraic loop among {', '.join(rest)}: declare a loop breaker")
        order.append(ready[0])
    return order


def parameter_value(system, files, name):
    """The value parameter ``comp.var`` will have at initialisation: the one set on the
    component, else its FMU's start value (ConfigError if it has no such parameter)."""
    comp, var = split_name(name, "parameter name")
    c = component(system, comp)
    if var in c.parameters:
        return c.parameters[var]
    v = files[comp].variable(var, "parameter", comp)
    if v.start is None:
        raise ConfigError(f"{name} has no start value in {os.path.basename(c.fmu)}; set it")
    return int(v.start) if v.type == "Integer" else float(v.start)


def _term(system, files, name):
    """A start-offset term's parameter, or, when its FMU has none (a tracker without
    ``a``), the other end of the link that names it (the planner keeps its own ``a``)."""
    comp, var = split_name(name, "parameter name")
    v = files[comp].variables.get(var) if comp in files else None
    if v is None or v.causality != "parameter":
        for k in system.links:
            if (k.dst, k.dst_var) == (comp, var):
                return f"{k.src}.{k.src_var}"
            if (k.src, k.src_var) == (comp, var):
                return f"{k.dst}.{k.dst_var}"
    return name


def start_offset(system, files):
    """The offset [m] ahead of the drive-unit axle of the point ``start_pose`` places on the
    first point (:attr:`StartPose.terms`; 0.0 for the drive-unit axle)."""
    offset = 0.0
    for name, coef in system.start_pose.terms:  # left to right (sum() compensates from 3.12)
        offset += coef * float(parameter_value(system, files, _term(system, files, name)))
    return offset


def start_values(system, files, first):
    """The plant's initial pose as ``{component: {parameter: value}}`` for the start pose of
    ``system``, given ``first(name)``: the value of output ``comp.var`` at t0. Parameters
    set explicitly on the component are left out (they keep their values)."""
    sp = system.start_pose
    if sp is None:
        return {}
    offset = start_offset(system, files)
    pose = sp.pose(*(float(first(name)) for name in sp.source), offset)
    out = {}
    for name, value in zip(sp.target, pose):
        comp, var = split_name(name)
        if var not in system.components[comp].parameters:
            out.setdefault(comp, {})[var] = value
    return out


def _check_steps(system):
    # the same checks as make_system's, from the settings' rows (a System may come from an SSD
    # or be built by hand)
    system.step = check_setting("step", system.step)
    system.stop = check_setting("stop", system.stop)
    ratio = system.stop / system.step
    if not ratio < 10**9 + 1:  # also an overflow to inf (stop 1e308, step 1e-3)
        raise ConfigError(f"stop time {system.stop:g} s in steps of {system.step:g} s is "
                          f"{ratio:.3g} steps: too many (at most 1e9)")
    n = round(ratio)
    if abs(n * system.step - system.stop) > 1e-9 * system.stop:
        raise ConfigError(f"stop time {system.stop:g} s is not a whole number of steps of "
                          f"{system.step:g} s")
    if n > 10**9:
        raise ConfigError(f"{n} steps is too many (at most 1e9)")
    for comp in system.components.values():
        if isinstance(comp.every, bool) or not isinstance(comp.every, int) or comp.every < 1:
            raise ConfigError(f"{comp.name}: every must be an integer >= 1 base steps, "
                              f"got {comp.every!r}")
        if n % comp.every:
            raise ConfigError(f"{comp.name}: every {comp.every} base steps "
                              f"({comp.every * system.step:g} s) does not divide the run of {n} "
                              f"steps ({system.stop:g} s)")
    if system.step_timeout is not None:
        system.step_timeout = check_setting("step_timeout", system.step_timeout)
    check_setting("coupling", system.coupling)


def _check_connections(system, files):
    seen = {}
    for c in system.connections:
        s = files[c.src].variable(c.src_var, "output", c.src)
        d = files[c.dst].variable(c.dst_var, "input", c.dst)
        if s.type != d.type or s.type != "Real":
            raise ConfigError(f"connection {c}: types {s.type} -> {d.type}; only Real -> Real is supported")
        if (c.dst, c.dst_var) in seen:
            raise ConfigError(f"{c.dst}.{c.dst_var} is connected twice ({seen[(c.dst, c.dst_var)]} and {c})")
        seen[(c.dst, c.dst_var)] = c


_READ = {}  # (path, size, mtime) -> FmuFile: a sweep validates the same files per point


def _fmu_file(path):
    """``FmuFile(path)``, read once per version of the file in this process."""
    if not os.path.isfile(path):
        return FmuFile(path)  # FmuFileError: not found
    st = os.stat(path)
    key = (path, st.st_size, st.st_mtime_ns)
    if key not in _READ:
        if len(_READ) > 256:
            _READ.clear()
        _READ[key] = FmuFile(path)
    return _READ[key]


def _check_sensor_period(system, files):
    """The pose sensor's ``T_s`` is a whole multiple of its step (the FMU learns its step
    only at the first fmi2DoStep, so it could refuse only then: checked here, before the
    run, with the sensor law's tolerance)."""
    comp = system.components.get("sensor")
    v = files["sensor"].variables.get("T_s") if comp is not None else None
    if v is None or v.causality != "parameter":
        return
    T_s, h = float(parameter_value(system, files, "sensor.T_s")), system.step * comp.every
    n = round(T_s / h)
    if T_s != 0.0 and (n < 1 or abs(n * h - T_s) > SENSOR_PERIOD_TOL * T_s):
        raise ConfigError(f"sensor.T_s = {T_s!r} s must be a whole multiple (>= 1) of the "
                          f"sensor's communication step {h!r} s (or 0: every step)")


def validate(system):
    """Check everything against the FMU files before any instance exists, and resolve the
    parameter links into the components' parameters.

    Returns ``{component: FmuFile}``. Raises ConfigError (or FmuFileError).
    """
    _check_steps(system)
    files, cache = {}, {}
    for comp in system.components.values():
        path = os.path.abspath(comp.fmu)
        if path not in cache:
            try:
                check_installed(path)
                cache[path] = _fmu_file(path)
            except FmuFileError as exc:
                hint = ""
                if not os.path.exists(path) and os.path.basename(path) in NATIVE_TWINS.values():
                    hint = (" (the native FMUs are built by `python -m orchestrator build` when "
                            "a C compiler is installed)")
                raise FmuFileError(f"component {comp.name}: {exc}{hint}") from None
        files[comp.name] = cache[path]
        for var, value in comp.parameters.items():  # parameters, and inputs held constant
            v = files[comp.name].variables.get(var)
            if v is None or v.causality != "input":
                v = files[comp.name].variable(var, "parameter", comp.name)
            comp.parameters[var] = check_value(comp.name, var, v, value)
    check_module_clashes(files)
    for c in list(system.connections) + list(system.links):
        for name in (c.src, c.dst):
            if name not in system.components:
                raise ConfigError(f"connection {c}: unknown component {name!r}")
    _check_connections(system, files)  # the declared ones first: their errors name them
    wire(system, files)  # by name; held inputs; ConfigError for an input nothing feeds
    _check_connections(system, files)
    for comp in system.components.values():  # what a reading implies, unless set
        for var, value in comp.readings.items():
            v = files[comp.name].variables.get(var)  # an FMU without it is not the reading's
            if var not in comp.parameters and v is not None and v.causality == "parameter":
                comp.parameters[var] = check_value(comp.name, var, v, value)
    for link in applied_links(system, files):  # only where both ends have the parameter
        dst = system.components[link.dst]
        v = files[link.dst].variable(link.dst_var, "parameter", link.dst)
        if link.dst_var not in dst.parameters:
            value = parameter_value(system, files, f"{link.src}.{link.src_var}")
            dst.parameters[link.dst_var] = check_value(link.dst, link.dst_var, v, value)
    _check_sensor_period(system, files)
    order = topological_order(system)
    if system.start_pose is not None:
        sp = system.start_pose
        for name in sp.source:
            comp, var = split_name(name)
            files[component(system, comp).name].variable(var, "output", comp)
        for name in sp.target:
            comp, var = split_name(name)
            files[component(system, comp).name].variable(var, "parameter", comp)
        src, dst = split_name(sp.source[0])[0], split_name(sp.target[0])[0]
        if order.index(src) > order.index(dst):
            raise ConfigError(f"start pose: {src} must come before {dst}")
        start_offset(system, files)
    comp, var, _ = system.monitor
    if comp in files:
        files[comp].variable(var, "output", comp)
    return files
