"""The native (C) FMUs, block by block: each has its Python twin's interface, refuses the
same bad parameters with the same one-line message and fmi2Error, and computes the same
doubles step by step (tolerance 0: the C code performs the same IEEE double operations in
the same order, compiled without FMA contraction, and calls the same libm)."""

import inspect
import math
import random
import re
import xml.etree.ElementTree as ET
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from agv_laws import params as agv_params
from agv_laws.plant import PlantParams
from orchestrator.building import build_c
from orchestrator.cosim.fmi import FmuFile, Slave, extraction_for
from orchestrator.errors import FmuCallError

PAIRS = sorted(build_c.built_twins().items())


@pytest.fixture(scope="module")
def native_dir(fmu_dir):
    missing = [n for n in build_c.available() if not (fmu_dir / n).is_file()]
    if missing:
        build_c.compiler()  # BuildError names the missing tool; else the build failed
        pytest.fail(f"native FMUs not built: {missing}")
    return fmu_dir


@pytest.mark.parametrize("python, native", PAIRS)
def test_native_fmu_validates_and_needs_no_python(native_dir, python, native):
    path = native_dir / native
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.coSimulation.modelIdentifier == native[:-4]
    assert not md.coSimulation.needsExecutionTool
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        so = z.read(f"binaries/linux64/{native[:-4]}.so")
    assert not any(n.startswith("resources/") for n in names)  # no Python script or package
    assert b"libpython" not in so and b"Py_Initialize" not in so


def _interface(path):
    md = read_model_description(str(path))
    variables = [(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial,
                  None if v.start is None else str(v.start), v.unit, v.description)
                 for v in md.modelVariables]
    units = [(u.name, str(u.baseUnit)) for u in md.unitDefinitions]
    structure = ([(u.variable.name, [d.name for d in u.dependencies or []]) for u in md.outputs],
                 [u.variable.name for u in md.initialUnknowns])
    experiment = (md.defaultExperiment.startTime, md.defaultExperiment.stopTime,
                  md.defaultExperiment.stepSize)
    return variables, units, structure, experiment


@pytest.mark.parametrize("python, native", PAIRS)
def test_native_interface_is_the_python_twins(native_dir, python, native):
    """Names, value references, types, causality, variability, initial, start values, units,
    descriptions, unit definitions, model structure and default experiment: identical, so
    either FMU replaces the other in any importer or SSD without remapping."""
    assert _interface(native_dir / native) == _interface(native_dir / python)
    md_c = read_model_description(str(native_dir / native))
    md_py = read_model_description(str(native_dir / python))
    assert md_c.guid != md_py.guid and md_c.modelName == native[:-4]


def test_an_interface_change_reaches_the_native_twin(native_dir, tmp_path):
    """The native model description and C header are generated from the Python twin's model
    description: a new variable there (here: appended to the plant) appears in both, with
    its value reference, and changes the GUID and the build hash."""
    from orchestrator.building import model_description
    twin = native_dir / "AgvPlant.fmu"
    with zipfile.ZipFile(twin) as z:
        xml = z.read("modelDescription.xml")
    root = ET.fromstring(xml)
    mv = root.find("ModelVariables")
    n = len(mv)
    sv = ET.SubElement(mv, "ScalarVariable", name="mu", valueReference=str(n),
                       description="tyre friction coefficient [1]", causality="parameter",
                       variability="fixed")
    ET.SubElement(sv, "Real", start="0.8", unit="1")
    changed = ET.tostring(root)
    before = model_description.native_description(xml, "AgvPlantC", ["AgvPlantC.c"])
    after = model_description.native_description(changed, "AgvPlantC", ["AgvPlantC.c"])
    header = model_description.c_header(after, "AgvPlant.fmu")
    assert f"VR_mu = {n}," in header and '{"mu", AGV_REAL, AGV_PARAMETER, 0.8}' in header
    assert ET.fromstring(before).get("guid") != ET.fromstring(after).get("guid")
    assert model_description.interface_key(xml) != model_description.interface_key(changed)
    # the same interface gives the same GUID (name-based), whatever pythonfmu's own GUID
    again = xml.replace(root.get("guid").encode(), b"00000000-0000-1000-8000-000000000000")
    assert model_description.native_description(again, "AgvPlantC", ["AgvPlantC.c"]) == before


def test_the_build_hash_follows_the_twins_interface(native_dir, tmp_path):
    """A native FMU is stale when its Python twin's interface changes (a rebuilt twin with
    the same interface, i.e. only a new pythonfmu GUID and date, leaves it fresh)."""
    cc = build_c.compiler()
    before = build_c.source_hash("AgvPlantC.fmu", cc, native_dir)
    with zipfile.ZipFile(native_dir / "AgvPlant.fmu") as z:
        xml = z.read("modelDescription.xml").decode()

    def twin(text):
        d = tmp_path / str(len(list(tmp_path.iterdir())))
        d.mkdir()
        with zipfile.ZipFile(d / "AgvPlant.fmu", "w") as z:
            z.writestr("modelDescription.xml", text)
        return build_c.source_hash("AgvPlantC.fmu", cc, d)
    rebuilt = re.sub(r'guid="[^"]*"', 'guid="00000000-0000-1000-8000-000000000001"', xml, count=1)
    assert twin(rebuilt) == before
    assert twin(xml.replace('name="hitch"', 'name="hitch_error"')) != before


# Every parameter default of the FMUs, written against agv_laws.params (the one table of the
# paper's numbers): the model descriptions publish them as start values, and the native
# binaries start from them (their start values are compiled from the generated header).
DEFAULTS = {
    "TrajectoryPlannerC.fmu": {"curve": 3, "a_cir": agv_params.A_CIR, "a_eli": agv_params.A_ELI,
                               "b_eli": agv_params.B_ELI,
                               "a_lem": agv_params.A_LEM, "V_amp": agv_params.V_AMP, "omega_v": agv_params.OMEGA_V},
    "LpcTrackerC.fmu": {"K": agv_params.LPC_K, "a": agv_params.LPC_A},
    "PidTrackerC.fmu": {"Kp": agv_params.PID_KP, "Ki": agv_params.PID_KI, "Kd": agv_params.PID_KD,
                        "a": agv_params.LPC_A},
    "InverseKinematicsC.fmu": {"L_h": agv_params.L_H},
    "PiSpeedControllerC.fmu": {"Kp": agv_params.PI_KP, "Ki": agv_params.PI_KI, "M_max": agv_params.PI_M_MAX},
    "AgvPlantC.fmu": {**{n: getattr(PlantParams(), n) for n in PlantParams.__dataclass_fields__},
                      "R_b": agv_params.R_B, "x0": 0.0, "y0": 0.0, "phi0": 0.0, "dt_max": agv_params.DT_MAX},
}
DEFAULTS["TrajectoryPlannerC.fmu"]["a"] = agv_params.LPC_A
DEFAULTS["TrajectoryPlannerC.fmu"]["L_ahead"] = agv_params.L_AHEAD
DEFAULTS["PurePursuitTrackerC.fmu"] = {"L_ahead": agv_params.L_AHEAD, "a": agv_params.LPC_A}
DEFAULTS["StanleyTrackerC.fmu"] = {"k": agv_params.STANLEY_K, "k_soft": agv_params.STANLEY_K_SOFT,
                                   "delta_max": agv_params.STANLEY_DELTA_MAX, "a": agv_params.LPC_A}
DEFAULTS["PidTrackerC.fmu"]["error_signal"] = 1
DEFAULTS["LpcTricycleTrackerC.fmu"] = {
    "K": agv_params.LPC_K, "a": agv_params.LPC_A, "L_b": agv_params.L_B, "gamma_min": agv_params.GAMMA_MIN,
    "gamma_max": agv_params.GAMMA_MAX, "K_gamma": agv_params.TRI_K_GAMMA, "speed_form": agv_params.TRI_SPEED_FORM}
DEFAULTS["PoseSensorC.fmu"] = {"sigma_xy": agv_params.SENSOR_SIGMA_XY, "sigma_phi": agv_params.SENSOR_SIGMA_PHI,
                               "T_s": agv_params.SENSOR_T_S, "seed": agv_params.SENSOR_SEED,
                               "sigma_gm_xy": agv_params.SENSOR_SIGMA_GM_XY, "tau_xy": agv_params.SENSOR_TAU_XY,
                               "sigma_gm_phi": agv_params.SENSOR_SIGMA_GM_PHI,
                               "tau_phi": agv_params.SENSOR_TAU_PHI}


def _slave(path, name="t"):
    f = FmuFile(path)
    return f, Slave(name, f, extraction_for(f))


@pytest.mark.parametrize("native", sorted(DEFAULTS))
def test_native_defaults_are_agv_laws_params(native_dir, native):
    f, s = _slave(native_dir / native)
    try:
        params = [v for v in f.md.modelVariables if v.causality == "parameter"]
        assert {v.name for v in params} == set(DEFAULTS[native])
        for v in params:
            assert float(v.start) == DEFAULTS[native][v.name], v.name
        # the binary holds the same start values for every variable, before initialisation
        # (outputs with initial="calculated" have none: they are computed at initialisation)
        reals = [v for v in f.md.modelVariables if v.type == "Real" and v.start is not None]
        values = s.fmu.getReal([v.valueReference for v in reals])
        assert values == [float(v.start) for v in reals]
        ints = [v for v in f.md.modelVariables if v.type == "Integer"]
        if ints:
            assert s.fmu.getInteger([v.valueReference for v in ints]) == [int(v.start) for v in ints]
    finally:
        s.free()


# the constants each C twin copies from its Python twin: (C file, #define, the Python value)
def _copied_constants():
    from agv_laws import curves, noise, sensor, tricycle
    from agv_laws import plant as agv_plant_laws
    sig = inspect.signature(curves.ArcLengthCurve.__init__).parameters
    return [("AgvPlantC.c", "G", agv_params.G),
            ("TrajectoryPlannerC.c", "PI", math.pi),
            ("TrajectoryPlannerC.c", "TWO_PI", curves.TWO_PI),
            ("TrajectoryPlannerC.c", "SEGMENTS", sig["segments"].default),
            ("TrajectoryPlannerC.c", "NODES", sig["nodes"].default),
            *[("TrajectoryPlannerC.c", n, getattr(curves, n)) for n in
              ("FOOT_TOL", "FOOT_MAX_STEP", "FOOT_MAX_ITER", "GLOBAL_SAMPLES", "TIE", "TIE_TAU")],
            ("LpcTricycleTrackerC.c", "TWO_PI", tricycle.TWO_PI),
            ("StanleyTrackerC.c", "TWO_PI", 2.0 * math.pi),  # agv_laws.geometric.stanley
            *[("PoseSensorC.c", n, getattr(noise, n)) for n in ("TWO_M53", "LN2", "SQRT_HALF", "DRAWS_PER_SAMPLE")],
            ("PoseSensorC.c", "PERIOD_TOL", sensor.PERIOD_TOL),
            ("AgvPlantC.c", "STOP_TOL", agv_plant_laws.STOP_TOL)]


def _c_defines(source):
    """The numeric ``#define NAME expression`` lines of a C twin, evaluated in order (an
    expression may use earlier ones, e.g. TWO_PI = 2.0 * PI)."""
    values = {}
    for m in re.finditer(r"^#define (\w+) ([^\\\n]+?)\s*(?:/\*.*)?$",
                         (build_c.C_SOURCES / source).read_text(), re.M):
        try:
            values[m.group(1)] = eval(m.group(2), {"__builtins__": {}}, dict(values))
        except (NameError, SyntaxError, TypeError):
            pass  # not a number (a macro with arguments, a type, ...)
    return values


@pytest.mark.parametrize("source,name,value", _copied_constants())
def test_c_constants_are_the_python_twins(source, name, value):
    """Each constant a C twin copies by hand (gravity, the planner's segments, nodes and
    search tolerances, 2 pi) evaluates to the Python twin's value, exactly: a changed
    tolerance on one side only would split the twins' runs."""
    defines = _c_defines(source)
    assert name in defines, f"no numeric #define {name} in {source}"
    assert defines[name] == value, (source, name, defines[name])


# ---- bad parameters: the same one-line message as the Python FMU, and fmi2Error ----------

BAD = [
    ("TrajectoryPlanner.fmu", {"curve": 4}),
    ("TrajectoryPlanner.fmu", {"a_eli": 0.0}),
    ("TrajectoryPlanner.fmu", {"omega_v": -math.inf}),
    ("TrajectoryPlanner.fmu", {"V_amp": -1e-7}),
    ("LpcTracker.fmu", {"a": 0.0}),
    ("LpcTracker.fmu", {"K": math.nan}),
    ("PidTracker.fmu", {"Kd": math.inf}),
    ("PidTracker.fmu", {"a": -0.08}),
    ("InverseKinematics.fmu", {"L_h": -0.3}),
    ("PiSpeedController.fmu", {"Ki": math.nan}),
    ("PiSpeedController.fmu", {"M_max": 0.0}),
    ("AgvPlant.fmu", {"m": -1.0}),
    ("AgvPlant.fmu", {"I_h": math.inf}),
    ("AgvPlant.fmu", {"F_vw": -5e-4}),
    ("AgvPlant.fmu", {"gamma_min": 0.5, "gamma_max": 0.25}),
    ("AgvPlant.fmu", {"x0": math.nan}),
    ("AgvPlant.fmu", {"dt_max": 0.0}),
    ("AgvPlant.fmu", {"gamma_rate_max": -1.0}),
    ("AgvPlant.fmu", {"gamma_rate_max": math.nan}),
    ("AgvPlant.fmu", {"v_wheel_max": -1.0}),
    ("AgvPlant.fmu", {"v_wheel_max": math.nan}),
]
BAD += [("TrajectoryPlanner.fmu", {"a": -0.01})]
BAD += [("PidTracker.fmu", {"error_signal": 3})]
BAD += [("LpcTricycleTracker.fmu", {"a": 0.0}), ("LpcTricycleTracker.fmu", {"K_gamma": math.nan}),
        ("LpcTricycleTracker.fmu", {"gamma_min": 0.2, "gamma_max": -0.2}),
        ("LpcTricycleTracker.fmu", {"speed_form": 0})]
BAD += [("PurePursuitTracker.fmu", {"L_ahead": 0.0}), ("PurePursuitTracker.fmu", {"a": math.nan}),
        ("StanleyTracker.fmu", {"k_soft": 0.0}), ("StanleyTracker.fmu", {"delta_max": 1.6}),
        ("StanleyTracker.fmu", {"a": 0.0}), ("TrajectoryPlanner.fmu", {"L_ahead": -0.1})]
BAD += [("PoseSensor.fmu", {"sigma_xy": -0.001}), ("PoseSensor.fmu", {"sigma_phi": math.inf}),
        ("PoseSensor.fmu", {"T_s": math.nan}), ("PoseSensor.fmu", {"seed": -1}),
        ("PoseSensor.fmu", {"sigma_gm_xy": -0.001}), ("PoseSensor.fmu", {"tau_xy": 0.0}),
        ("PoseSensor.fmu", {"tau_phi": math.inf}), ("PoseSensor.fmu", {"sigma_gm_phi": math.nan})]


def _init_error(path, parameters):
    """(status, log line) of fmi2ExitInitializationMode with ``parameters`` set."""
    f, s = _slave(path)
    try:
        s.call("setupExperiment", None, 0.0, 1.0)
        for name, value in parameters.items():
            var = f.variables[name]
            if var.type == "Integer":
                s.call("setInteger", [var.valueReference], [int(value)])
            else:
                s.call("setReal", [var.valueReference], [float(value)])
        s.call("enterInitializationMode")
        with pytest.raises(FmuCallError) as info:
            s.call("exitInitializationMode")
        return info.value.status, info.value.log
    finally:
        s.free()


@pytest.mark.parametrize("python, parameters", BAD)
def test_native_refuses_bad_parameters_like_the_python_twin(native_dir, python, parameters):
    py_status, py_msg = _init_error(native_dir / python, parameters)
    c_status, c_msg = _init_error(native_dir / build_c.NATIVE_TWINS[python], parameters)
    assert py_msg and "\n" not in c_msg
    assert c_msg == py_msg  # e.g. "m must be finite and > 0 kg, got -1.0": same text, same repr of the value
    assert c_status == "fmi2Error"  # pythonfmu reports its exception as fmi2Fatal
    assert py_status in ("fmi2Error", "fmi2Fatal")


def test_native_state_machine_refuses_what_fmi_forbids(native_dir):
    f, s = _slave(native_dir / "LpcTrackerC.fmu")
    vr = {v.name: v.valueReference for v in f.md.modelVariables}
    try:
        with pytest.raises(FmuCallError, match="fmi2DoStep before initialization ended"):
            s.call("doStep", 0.0, 1e-3)
        s.call("setupExperiment", None, 0.0, 1.0)
        s.call("enterInitializationMode")
        s.call("exitInitializationMode")
        s.initialized = True
        with pytest.raises(FmuCallError, match="K is a fixed parameter, settable only before"):
            s.call("setReal", [vr["K"]], [2.0])
        with pytest.raises(FmuCallError, match="no Real variable with value reference 99"):
            s.call("getReal", [99])
        with pytest.raises(FmuCallError, match="no Integer variable with value reference 0"):
            s.call("getInteger", [vr["K"]])
        s.call("setReal", [vr["x_d"]], [1.0])  # inputs: at any time
        s.call("doStep", 0.0, 1e-3)
        s.failed = False
    finally:
        s.free()


# ---- step by step: the same doubles as the Python twin ------------------------------------

def _pair(native_dir, python, parameters, start=0.0):
    out = []
    for name in (python, build_c.NATIVE_TWINS[python]):
        f, s = _slave(native_dir / name)
        s.call("setupExperiment", None, start, 1e3)
        for k, v in parameters.items():
            var = f.variables[k]
            if var.type == "Integer":
                s.call("setInteger", [var.valueReference], [int(v)])
            else:
                s.call("setReal", [var.valueReference], [float(v)])
        s.call("enterInitializationMode")
        s.call("exitInitializationMode")
        s.initialized = True
        out.append((f, s))
    return out


def _compare(native_dir, python, parameters, inputs, steps, rng, start=0.0, hs=(1e-3,)):
    """Step the twins with the same random inputs (``inputs``: name -> (low, high)) and step
    sizes; every output must be the same double after initialisation and after each step."""
    (f, py), (_, c) = _pair(native_dir, python, parameters, start)
    try:
        ins = [f.variables[n].valueReference for n in inputs]
        outs = [v.valueReference for v in f.md.modelVariables if v.causality == "output"]
        names = [v.name for v in f.md.modelVariables if v.causality == "output"]
        first_py, first_c = py.call("getReal", outs), c.call("getReal", outs)
        assert first_c == first_py, "initial outputs differ"
        t = start
        for k in range(steps):
            u = [rng.uniform(*inputs[n]) for n in inputs]
            h = rng.choice(hs)
            for s in (py, c):
                if ins:
                    s.call("setReal", ins, u)
                s.call("doStep", t, h)
            a, b = py.call("getReal", outs), c.call("getReal", outs)
            if a != b:
                bad = [(n, x, y) for n, x, y in zip(names, a, b) if x != y]
                pytest.fail(f"step {k} (t = {t}, h = {h}): {bad[:3]}")
            t = t + h
        return a
    finally:
        py.free()
        c.free()


TRACKER_INPUTS = {"x_d": (-3, 3), "y_d": (-3, 3), "phi_d": (-7, 7), "dx_d": (-1, 1),
                  "dy_d": (-1, 1), "v_refd": (0, 1), "x_h": (-3, 3), "y_h": (-3, 3),
                  "phi_h": (-7, 7)}


TRACKERS = [("LpcTracker.fmu", {}), ("LpcTracker.fmu", {"K": 0.3, "a": 0.5}), ("PidTracker.fmu", {}),
            ("PidTracker.fmu", {"Kp": -3.0, "Ki": 40.0, "Kd": 0.01, "a": 0.0})]
TRACKERS += [("PidTracker.fmu", {"error_signal": 2, "Kd": 0.4})]
TRACKERS += [("LpcTricycleTracker.fmu", {}),
             ("LpcTricycleTracker.fmu", {"speed_form": 2, "gamma_min": -0.6, "gamma_max": 0.5,
                                         "K_gamma": 12.0, "L_b": 0.8})]
TRACKERS += [("PurePursuitTracker.fmu", {}), ("PurePursuitTracker.fmu", {"a": 0.3}),
             ("StanleyTracker.fmu", {}),
             ("StanleyTracker.fmu", {"k": 9.0, "k_soft": 0.02, "delta_max": 0.4, "a": 0.5})]
TRICYCLE_INPUTS = {"x_d": (-3, 3), "y_d": (-3, 3), "phi_d": (-7, 7), "dx_d": (-1, 1),
                   "dy_d": (-1, 1), "v_refd": (0, 1), "x_b": (-3, 3), "y_b": (-3, 3),
                   "phi_b": (-7, 7), "gamma": (-1.5, 1.5)}


@pytest.mark.parametrize("python, parameters", TRACKERS)
def test_trackers_compute_the_same_doubles(native_dir, python, parameters):
    rng = random.Random(len(repr(parameters)))
    inputs = dict(TRICYCLE_INPUTS if python == "LpcTricycleTracker.fmu" else TRACKER_INPUTS)
    if python in ("PidTracker.fmu", "StanleyTracker.fmu"):
        inputs["e_gui"] = (-0.3, 0.3)
    if python == "StanleyTracker.fmu":  # path tangents all round: delta clipped both ways
        inputs["phi_gui"] = (-3.2, 3.2)
    if python == "PurePursuitTracker.fmu":  # goal points all round the drive unit
        inputs["x_la"], inputs["y_la"] = (-3, 3), (-3, 3)
    _compare(native_dir, python, parameters, inputs, 4000, rng, hs=(1e-3, 2e-3, 7e-4))


def test_tricycle_twins_hold_the_steering_angle_at_rest(native_dir):
    """(32) at rest: with the body's point on the desired point and no desired velocity,
    u1 = u2 = 0 exactly (no direction), and both twins hold the present gamma (random inputs
    never hit this branch)."""
    a = 0.08  # the FMU's default offset
    inputs = {"x_d": 0.0 + a * math.cos(0.0), "y_d": 0.0, "phi_d": 0.0, "dx_d": 0.0,
              "dy_d": 0.0, "v_refd": 0.0, "x_b": 0.0, "y_b": 0.0, "phi_b": 0.0, "gamma": 0.3}
    (f, py), (_, c) = _pair(native_dir, "LpcTricycleTracker.fmu", {"a": a})
    try:
        ins = [f.variables[n].valueReference for n in inputs]
        outs = [f.variables[n].valueReference for n in ("u1", "u2", "gamma_ref")]
        got = []
        for s in (py, c):
            s.call("setReal", ins, list(inputs.values()))
            s.call("doStep", 0.0, 1e-3)
            got.append(s.call("getReal", outs))
        assert got[0] == got[1] == [0.0, 0.0, 0.3]
    finally:
        py.free()
        c.free()


@pytest.mark.parametrize("parameters, hs", [
    ({"sigma_xy": 0.002, "sigma_phi": 0.01, "seed": 7}, (1e-3,)),
    ({"sigma_xy": 0.05, "sigma_phi": 0.0, "T_s": 0.003, "seed": 2147483647}, (1e-3,)),
    ({"sigma_xy": 0.0, "sigma_phi": 0.2, "T_s": 0.01, "seed": 0}, (2e-3,)),
    ({}, (1e-3, 7e-4)),  # no noise: the pose itself, every step of any size
    # the Gauss-Markov errors, alone, with the white noise, per channel, every step of any size
    ({"sigma_gm_xy": 0.003, "tau_xy": 0.05, "sigma_gm_phi": 0.002, "tau_phi": 0.2, "seed": 5}, (1e-3,)),
    ({"sigma_xy": 0.002, "sigma_phi": 0.0035, "T_s": 0.02, "sigma_gm_xy": 0.003, "tau_xy": 2.0,
      "sigma_gm_phi": 0.003, "tau_phi": 5.0, "seed": 1}, (1e-3,)),
    ({"sigma_gm_phi": 0.01, "tau_phi": 0.004, "seed": 2147483647}, (1e-3, 7e-4)),
])
def test_pose_sensor_computes_the_same_doubles(native_dir, parameters, hs):
    """The noise stream (SplitMix64, the polar method, the written-out ln) and the sample and
    hold give the same doubles in C: 3000 steps, a new sample every T_s / h of them."""
    _compare(native_dir, "PoseSensor.fmu", parameters, {"x": (-3, 3), "y": (-3, 3), "phi": (-7, 7)},
             3000, random.Random(len(repr(parameters))), hs=hs)


def test_pose_sensor_refuses_a_period_that_is_no_multiple_of_the_step_like_the_python_twin(native_dir):
    messages = []
    for name in ("PoseSensor.fmu", "PoseSensorC.fmu"):
        f, s = _slave(native_dir / name)
        try:
            s.call("setupExperiment", None, 0.0, 1.0)
            s.call("setReal", [f.variables["T_s"].valueReference], [0.0025])
            s.call("enterInitializationMode")
            s.call("exitInitializationMode")
            with pytest.raises(FmuCallError) as info:
                s.call("doStep", 0.0, 1e-3)
            messages.append(info.value.log)
        finally:
            s.free()
    assert messages[0] and messages[1] == messages[0]
    assert "T_s = 0.0025 s must be a whole multiple (>= 1) of the communication step 0.001 s" in messages[0]


def test_inverse_kinematics_computes_the_same_doubles(native_dir):
    _compare(native_dir, "InverseKinematics.fmu", {"L_h": 0.47}, {"u": (-2, 2), "w": (-9, 9)},
             3000, random.Random(5))


@pytest.mark.parametrize("parameters", [
    {},
    {"gamma_min": -0.35, "gamma_max": 0.3, "dt_max": 3e-4, "phi0": 2.0, "x0": 1.0},
    {"rho_air": 0.0, "F_sh": 0.0, "v_eps": 0.05, "m": 40.0},
    # one-sided limits: either side alone switches the clamp on (these torques turn gamma
    # positive, up to 36 rad unlimited: a lower limit of 1 rad binds from the first step)
    {"gamma_min": 1.0},
    {"gamma_max": 0.2},
    # the steering-rate limit, alone and with the angle limit (these torques turn gamma
    # at up to ~30 rad/s: 2 rad/s binds at once; 0 freezes the steering)
    {"gamma_rate_max": 2.0},
    {"gamma_rate_max": 0.0},
    {"gamma_rate_max": 5.0, "gamma_min": -0.35, "gamma_max": 0.3, "dt_max": 3e-4},
    # the wheel-speed limit alone and with the others (these torques drive the wheels past
    # 1 m/s within the run: 0.4 binds early, 0 holds the vehicle)
    {"v_wheel_max": 0.4},
    {"v_wheel_max": 0.0},
    {"v_wheel_max": 0.6, "gamma_rate_max": 1.5, "gamma_min": -0.35, "gamma_max": 0.3},
])
def test_plant_computes_the_same_doubles(native_dir, parameters):
    """Random torques, step sizes that need 1 to 7 RK4 sub-steps, the steering limit hit:
    the whole state and every output signal, bitwise."""
    rng = random.Random(len(parameters))
    last = _compare(native_dir, "AgvPlant.fmu", parameters, {"M_L": (-6, 9), "M_R": (-6, 9)},
                    3000, rng, hs=(1e-3, 2e-3, 5e-4, 2.1e-3))
    assert any(x != 0.0 for x in last)  # it moved


@pytest.mark.parametrize("parameters, start", [
    ({"curve": 1}, 0.0),
    ({"curve": 2, "a_eli": 2.1, "b_eli": 0.4, "V_amp": 1.7}, 0.0),
    ({"curve": 3}, 0.0),
    ({"curve": 3, "a_lem": 0.9, "omega_v": 1.9, "V_amp": 2.5}, 3.25),
])
def test_planner_computes_the_same_doubles(native_dir, parameters, start):
    """The arc-length tables and polynomials built at initialisation, the unwrapped heading,
    a start time other than 0, several laps (about 100 s) and uneven step sizes."""
    _compare(native_dir, "TrajectoryPlanner.fmu", parameters, {}, 6000, random.Random(7),
             start=start, hs=(1e-3, 0.037, 0.011))


@pytest.mark.parametrize("curve, parameters", [(1, {}), (2, {"a": 0.3}), (3, {}), (3, {"a": 0.0})])
def test_planner_guidance_computes_the_same_doubles(native_dir, curve, parameters):
    """e_gui and s_gui of a pose that follows the desired point with a wobble (through the
    lemniscate's self-crossing), is held for a few steps now and then (the reuse of the
    closest point), and jumps to a random point every 700 steps (a global search), with
    uneven steps: every output of both planners after every step, bitwise."""
    (f, py), (_, c) = _pair(native_dir, "TrajectoryPlanner.fmu", {"curve": curve, **parameters})
    rng = random.Random(curve)
    try:
        vr = f.variables
        outs = [v.valueReference for v in f.md.modelVariables if v.causality == "output"]
        pose = [vr[n].valueReference for n in ("x_h", "y_h", "phi_h")]
        first = py.call("getReal", outs)
        assert c.call("getReal", outs) == first
        x_d, y_d, phi_d = first[0], first[1], first[2]
        t, held = 0.0, 0
        for k in range(5000):
            if k % 700 == 699:
                p = [rng.uniform(-3, 3), rng.uniform(-2, 2), rng.uniform(-4, 4)]
            elif held:
                held -= 1
            else:
                held = 3 if rng.random() < 0.02 else 0
                p = [x_d + 0.06 * math.sin(3 * t), y_d - 0.05 * math.cos(2 * t),
                     phi_d + 0.2 * math.sin(t)]
            h = rng.choice((1e-3, 1e-3, 4e-3))
            for s in (py, c):
                s.call("setReal", pose, p)
                s.call("doStep", t, h)
            a, b = py.call("getReal", outs), c.call("getReal", outs)
            assert a == b, f"step {k}: {[(n, x, y) for n, x, y in zip(f.names('output'), a, b) if x != y]}"
            x_d, y_d, phi_d = a[0], a[1], a[2]
            t += h
        assert abs(a[f.names("output").index("e_gui")]) < 0.2  # it followed the path
    finally:
        py.free()
        c.free()


def test_plant_refuses_a_step_of_too_many_substeps_like_the_python_twin(native_dir):
    """A communication step that needs more than 10^6 RK4 sub-steps (here 0.5 s at dt_max =
    3e-7 s: 1.67e6) is refused in fmi2DoStep by both plants with the same message; the
    native one with fmi2Error."""
    logs = []
    for name in ("AgvPlant.fmu", "AgvPlantC.fmu"):
        f, s = _slave(native_dir / name)
        try:
            s.call("setupExperiment", None, 0.0, 1.0)
            s.call("setReal", [f.variables["dt_max"].valueReference], [3e-7])
            s.call("enterInitializationMode")
            s.call("exitInitializationMode")
            s.initialized = True
            s.call("doStep", 0.0, 1e-3)  # 1e4 sub-steps: fine
            with pytest.raises(FmuCallError) as info:
                s.call("doStep", 1e-3, 0.5)
            logs.append((info.value.status, info.value.log))
        finally:
            s.free()
    (py_status, py_msg), (c_status, c_msg) = logs
    assert c_msg == py_msg and "needs 1.67e+06 RK4 sub-steps" in c_msg, (py_msg, c_msg)
    assert c_status == "fmi2Error"


@pytest.mark.parametrize("curve, pose", [(3, (0.0, 0.0)), (3, (1.1, 0.0)), (2, (0.5, 0.0)),
                                         (1, (0.0, 0.0)), (1, (0.3, 0.0))])
def test_planner_guidance_ties_are_broken_like_the_python_twin(native_dir, curve, pose):
    """Global searches at points equidistant from two or more parts of the curve (on the
    axis of symmetry; the lemniscate's self-crossing; the circle's centre, equidistant from
    all of it), from a start time where the desired point's parameter (the preference) is
    not symmetric: the same closest point, so the same e_gui and s_gui."""
    (f, py), (_, c) = _pair(native_dir, "TrajectoryPlanner.fmu", {"curve": curve, "a": 0.0},
                            start=3.3)
    try:
        outs = [v.valueReference for v in f.md.modelVariables if v.causality == "output"]
        refs = [f.variables[n].valueReference for n in ("x_h", "y_h", "phi_h")]
        t = 3.3
        for k in range(20):
            for s in (py, c):
                s.call("setReal", refs, [pose[0], pose[1], 0.0])
                s.call("doStep", t, 1e-3)
            a, b = py.call("getReal", outs), c.call("getReal", outs)
            assert a == b, f"step {k}"
            t += 1e-3
    finally:
        py.free()
        c.free()
