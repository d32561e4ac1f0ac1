"""The paper's Figure 2 as data: the blocks, their connections, the trackers and how each
is wired (:func:`figure2_system`), on the system model of :mod:`orchestrator.cosim.system`.

Declared once here and used by the configuration layer (:mod:`orchestrator.config`), the
master and every export. The trackers (``CONTROLLERS``) differ only in their FMU, the pose
they control, the parameters they take from the plant (``links``), where their controlled
point lies for the start pose, and whether they steer their axle (pure pursuit: a second
guidance sensor takes the error there).
"""

import os
from dataclasses import dataclass

from orchestrator.cosim.system import (E_MAX, FMU_SETS, POSE_SENSOR, START_POSES, TRAJECTORIES,
                                       Component, StartPose, System, _conn)
from orchestrator.defaults import ERRORS, OPTION
from orchestrator.errors import ConfigError
from orchestrator.paths import FMU_DIR

SENSOR_INPUTS = ("x_h", "y_h", "phi_h")  # the planner's guidance sensor reads this pose
FEEDERS = ("planner", "plant")  # Figure 2: what unconnected inputs read by name (see wire)
FIGURE2_CONNECTIONS = (  # the tracker's inputs are wired by name (FEEDERS, wire)
    ("tracker.u", "ik.u"),
    ("tracker.w", "ik.w"),
    ("ik.v_L_ref", "pi_left.v_ref"),
    ("ik.v_R_ref", "pi_right.v_ref"),
    ("plant.v_L", "pi_left.v"),
    ("plant.v_R", "pi_right.v"),
    ("pi_left.M", "plant.M_L"),
    ("pi_right.M", "plant.M_R"),
)


@dataclass(frozen=True)
class Tracker:
    """A trajectory tracker of Figure 2 and how it is wired.

    Its inputs are wired by name (:func:`wire`). ``pose``: the plant outputs (x, y,
    heading) of the body that carries the tracker's controlled point, connected to the
    planner's guidance sensor (``SENSOR_INPUTS``); ``links``: (source, target) parameters
    the tracker takes from the plant unless set (when both have them); ``offset_terms``:
    the controlled point's offset ahead of the drive-unit axle for the start pose
    (:class:`StartPose`), ``axle_terms`` that of the axle of the pose the tracker controls
    (none: the drive unit's own); ``steers_axle``: the tracker steers its pose's axle, not
    the controlled point, so a second guidance sensor (component ``steered``, ``a = 0``)
    takes the guidance error there too (the error definition ``guidance-steered``)."""

    fmu: str
    pose: tuple = ("x_h", "y_h", "phi_h")
    links: tuple = ()
    offset_terms: tuple = (("tracker.a", 1.0),)
    axle_terms: tuple = ()
    steers_axle: bool = False


TRICYCLE_LINKS = (("plant.L_b", "tracker.L_b"), ("plant.gamma_min", "tracker.gamma_min"),
                  ("plant.gamma_max", "tracker.gamma_max"))
CONTROLLERS = {
    "lpc": Tracker("LpcTracker.fmu"),  # (22)-(26) on the drive unit's controlled point
    "pid": Tracker("PidTracker.fmu"),  # (43)
    # (27)-(32) on the body's controlled point a ahead of the rear axle, which lies
    # L_b - a behind the drive-unit axle when the body is aligned (gamma = 0)
    "lpc-tricycle": Tracker("LpcTricycleTracker.fmu", pose=("x_b", "y_b", "phi_b"),
                            links=TRICYCLE_LINKS,
                            offset_terms=(("tracker.a", 1.0), ("plant.L_b", -1.0)),
                            axle_terms=(("plant.L_b", -1.0),)),  # the body's rear axle
    # the standard geometric trackers (sources/agv_laws/geometric.py): pure pursuit steers
    # the drive unit towards the planner's look-ahead point x_la, y_la; Stanley steers the
    # controlled point with e_gui and phi_gui (both wired by name)
    "pure-pursuit": Tracker("PurePursuitTracker.fmu", steers_axle=True),
    "stanley": Tracker("StanleyTracker.fmu"),
}
# parameters every Figure 2 system links (when both ends have them, orchestrator.cosim.wiring):
# the planner's sensor offset is the tracker's a, its look-ahead distance the tracker's
FIGURE2_LINKS = (("tracker.a", "planner.a"), ("tracker.L_ahead", "planner.L_ahead"))
# With a pose sensor, the tracker reads the measured pose and a second planner instance,
# "guidance", the vehicle's own guidance sensor on that pose (e_gui, phi_gui, the look-ahead
# point: fed by name before the planner's); the planner keeps reading the true pose, so its
# e_gui, the headline guidance error, stays the true one. "guidance" takes every path
# parameter of the planner and the tracker's offsets.
PATH_PARAMETERS = ("curve", "a_cir", "a_eli", "b_eli", "a_lem", "V_amp", "omega_v")
GUIDANCE_LINKS = tuple((f"planner.{p}", f"guidance.{p}") for p in PATH_PARAMETERS) + (
    ("tracker.a", "guidance.a"), ("tracker.L_ahead", "guidance.L_ahead"))
# A tracker that steers its axle (Tracker.steers_axle) has a second guidance sensor,
# "steered", on the true pose with a = 0: its e_gui is the guidance error at the axle
STEERED_LINKS = tuple((f"planner.{p}", f"steered.{p}") for p in PATH_PARAMETERS)
ERROR_COLUMNS = {name: tuple(col.split(".")) for name, col in ERRORS.items()}  # (comp, var)
assert set(ERROR_COLUMNS) == set(OPTION["error"].choices)
ERROR_SIGNAL = {"tracking": 1, "guidance": 2}  # the PID's error_signal for each error
DEFAULT_START = OPTION["start"].default
DEFAULT_ERROR = OPTION["error"].default


def figure2_system(trajectory, controller="lpc", fmu_dir=FMU_DIR, start=DEFAULT_START,
                   error=DEFAULT_ERROR, fmus=OPTION["fmus"].default, *, sensor=False):
    """The paper's Figure 2 for ``trajectory`` and ``controller``, the plant starting as
    the reading ``start`` (a key of ``START_POSES``) says, the track-loss test on the
    error definition ``error`` (``tracking`` or ``guidance``).

    ``sensor``: a pose sensor (component ``sensor``, PoseSensor.fmu) measures the pose the
    tracker controls (``Tracker.pose``) and feeds the tracker's inputs of that pose and a
    guidance sensor on it (component ``guidance``, see ``GUIDANCE_LINKS``), whose outputs
    the tracker reads by name; the tracker's other plant inputs (``gamma``) stay exact and
    the planner's ``e_gui`` stays the true guidance error. Under Gauss-Seidel both step
    first, so with no noise and ``T_s = 0`` the run is bitwise the one without them; under
    Jacobi the measured pose is one step later."""
    if trajectory not in TRAJECTORIES:
        raise ConfigError(f"unknown trajectory {trajectory!r}; allowed: {', '.join(TRAJECTORIES)}")
    if controller not in CONTROLLERS:
        raise ConfigError(f"unknown controller {controller!r}; allowed: {', '.join(CONTROLLERS)}")
    if start not in START_POSES:
        raise ConfigError(f"unknown start {start!r}; allowed: {', '.join(START_POSES)}")
    if error not in ERROR_COLUMNS:
        raise ConfigError(f"unknown error {error!r}; allowed: {', '.join(ERROR_COLUMNS)}")
    if fmus not in FMU_SETS:
        raise ConfigError(f"unknown fmus {fmus!r}; allowed: {', '.join(FMU_SETS)}")
    tr = CONTROLLERS[controller]
    name = lambda f: FMU_SETS[fmus].get(f, f)  # noqa: E731
    d = os.fspath(fmu_dir)
    comps = [
        Component("planner", os.path.join(d, name("TrajectoryPlanner.fmu")),
                  {"curve": TRAJECTORIES[trajectory]}),
        Component("tracker", os.path.join(d, name(tr.fmu)),
                  readings={"error_signal": ERROR_SIGNAL[error]}),  # if the tracker has one
        Component("ik", os.path.join(d, name("InverseKinematics.fmu"))),
        Component("pi_left", os.path.join(d, name("PiSpeedController.fmu"))),
        Component("pi_right", os.path.join(d, name("PiSpeedController.fmu"))),
        Component("plant", os.path.join(d, name("AgvPlant.fmu"))),
    ]
    pairs = list(FIGURE2_CONNECTIONS)  # the tracker's inputs: by name (wire)
    pairs += [(f"plant.{v}", f"planner.{s}") for v, s in zip(tr.pose, SENSOR_INPUTS)]
    links, optional, feeders = FIGURE2_LINKS + tr.links, [], FEEDERS
    if sensor:  # the sensor and the guidance it feeds come first (Gauss-Seidel: no delay)
        comps[:0] = [Component("sensor", os.path.join(d, name("PoseSensor.fmu"))),
                     Component("guidance", os.path.join(d, name("TrajectoryPlanner.fmu")),
                               {"curve": TRAJECTORIES[trajectory]})]
        measured = POSE_SENSOR["outputs"]
        pairs += [(f"plant.{v}", f"sensor.{i}") for v, i in zip(tr.pose, POSE_SENSOR["inputs"])]
        pairs += [(f"sensor.{m}", f"guidance.{s}") for m, s in zip(measured, SENSOR_INPUTS)]
        optional = [_conn((f"sensor.{m}", f"tracker.{v}")) for m, v in zip(measured, tr.pose)]
        links += GUIDANCE_LINKS
        feeders = ("guidance",) + FEEDERS
    if tr.steers_axle:  # a measurement only: nothing reads it
        comps.append(Component("steered", os.path.join(d, name("TrajectoryPlanner.fmu")),
                               {"curve": TRAJECTORIES[trajectory], "a": 0.0}))
        pairs += [(f"plant.{v}", f"steered.{s}") for v, s in zip(tr.pose, SENSOR_INPUTS)]
        links += STEERED_LINKS
    sp = START_POSES[start]
    return System(
        optional=optional,
        components={c.name: c for c in comps},
        connections=[_conn(p) for p in pairs],
        start_pose=StartPose(sp.heading, sp.point, offset_terms=tr.offset_terms,
                             axle_terms=tr.axle_terms),
        links=[_conn(p) for p in links],
        monitor=(*ERROR_COLUMNS[error], E_MAX),
        label=f"{trajectory}-{controller}" + ("-sensor" if sensor else "")
        + ("" if fmus == "python" else f"-{fmus}"),
        feeders=feeders,
        fixed={f"{c.name}.curve": trajectory for c in comps if "curve" in c.parameters},
    )
