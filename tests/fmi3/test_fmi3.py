"""The FMI 3.0 versions of the Python FMUs and the master's FMI 3.0 runs (issue #32).

Built from the same scripts as the FMI 2.0 FMUs (orchestrator/building/fmi3.py): fmpy's
validation finds no problem, every variable carries the FMI 2.0 declaration, a run on the
FMI 3.0 set writes the FMI 2.0 run's timeseries.csv byte for byte (also with an FMI 2.0 FMU
among them; in the C kernel and the Python loop), fixed parameters are refused with fmi3Error
after initialisation, and the FMU state restores bitwise from the handle and from the
data-only bytes (also in the warm pool).
"""

import random
import struct
import xml.etree.ElementTree as ET
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from orchestrator import simulate
from orchestrator.building import build_c, build_c3, fmi3
from orchestrator.cosim.fmi import FmuFile, Slave, extraction_for
from orchestrator.cosim.fmu_store import PYTHON_FMUS
from orchestrator.errors import BuildError, ConfigError

PYTHON = sorted(PYTHON_FMUS)
NATIVE = sorted(build_c.available())  # their C twins: FMI 3.0 entry points on the same runtime
NAMES = PYTHON + NATIVE
H = 1e-3  # [s] communication step
STOP = 2.0  # [s] of the compared runs: 2000 steps through every block of Figure 2


@pytest.fixture(scope="module")
def fmi3_dir(fmu_dir):
    """fmus/fmi3/ of the session's FMU directory, built and up to date (ensure_built): the
    Python FMUs and, with a C compiler (the test machines'), the native twins."""
    assert not fmi3.stale(fmu_dir / "fmi3", fmu_dir) and not build_c3.stale(fmu_dir / "fmi3", fmu_dir)
    assert all((fmu_dir / "fmi3" / n).is_file() for n in NAMES)
    return fmu_dir / "fmi3"


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_fmu_validates_without_problems(fmi3_dir, name):
    assert validate_fmu(str(fmi3_dir / name)) == []
    md = read_model_description(str(fmi3_dir / name))
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == name[:-4]


def _fmi2_rows(path):
    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    rows = {}
    for sv in root.iter("ScalarVariable"):
        typed = next(iter(sv))
        rows[sv.get("name")] = ({"Real": "Float64", "Integer": "Int32"}[typed.tag],
                                *(sv.get(k) for k in ("valueReference", "causality", "variability",
                                                      "initial", "description")),
                                *(typed.get(k) for k in ("start", "unit", "displayUnit", "min", "max")))
    return root, rows


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_variables_are_the_fmi2_declarations(fmu_dir, fmi3_dir, name):
    """Same names, value references, causality, variability, initial, description, start,
    unit, display unit and range, Float64 for Real and Int32 for Integer; the same output
    dependencies and capability flags; plus the independent variable time."""
    root2, want = _fmi2_rows(fmu_dir / name)
    root3 = ET.fromstring(zipfile.ZipFile(fmi3_dir / name).read("modelDescription.xml"))
    got = {v.get("name"): (v.tag, *(v.get(k) for k in (
        "valueReference", "causality", "variability", "initial", "description", "start", "unit",
        "displayUnit", "min", "max"))) for v in root3.find("ModelVariables")}
    assert got.pop("time")[:3] == ("Float64", str(len(want)), "independent")
    indicators = {e.get("valueReference") for e in root3.find("ModelStructure").iter("EventIndicator")}
    # Model Exchange's derivatives and event indicators (tests/fmi3/test_fmi3_me*.py)
    me = [n for n, row in got.items() if n.startswith("der(") or row[1] in indicators]
    assert bool(me) == (name in ("AgvPlant.fmu", "AgvPlantC.fmu")) and all(got.pop(n)[2] == "local" for n in me)
    assert got == want
    cs2, cs3 = root2.find("CoSimulation").attrib, root3.find("CoSimulation").attrib
    for k2, k3 in (("canGetAndSetFMUstate", "canGetAndSetFMUState"),
                   ("canSerializeFMUstate", "canSerializeFMUState"),
                   ("canHandleVariableCommunicationStepSize",) * 2, ("needsExecutionTool",) * 2):
        assert cs3[k3] == cs2[k2], k3
    assert cs3["canReturnEarlyAfterIntermediateUpdate"] == "false"
    bounds = lambda root, path: {v.get("name"): [b.attrib for b in v.iterfind(path)]  # noqa: E731
                                 for v in root.find("ModelVariables")}
    b3 = bounds(root3, "Annotations/Annotation[@type='agv-cosim']/Bounds")
    assert all(b3.pop(n) == [] for n in ["time", *me])
    assert b3 == bounds(root2, "Annotations/Tool[@name='agv-cosim']/Bounds")
    assert name != "PiSpeedController.fmu" or b3["M_max"]  # the rows' bounds (M_max > 0)
    outputs = [(u.get("valueReference"), u.get("dependencies"))
               for u in root3.find("ModelStructure").iter("Output")]
    assert outputs == [(want[n][1], "") for n in want if want[n][2] == "output"]


def test_fmi3_script_needs_the_two_pythonfmu_lines():
    text = "from pythonfmu import Fmi2Slave\n\n\nclass A(Fmi2Slave):\n    pass\n"
    assert fmi3.fmi3_script(text, "a.py") == \
        "from pythonfmu3 import Fmi3Slave\n\n\nclass A(Fmi3Slave):\n    pass\n"
    with pytest.raises(BuildError, match="exactly one line"):
        fmi3.fmi3_script(text.replace("(Fmi2Slave)", "(Base)"), "a.py")


def _csv(run, tmp_path, name):
    return (run.save(tmp_path / name, plot=False) / "timeseries.csv").read_bytes()


# every tracker, and the pose sensor in the loop: each of the 10 blocks of each set runs
CLOSED_LOOPS = [(c, False) for c in ("lpc", "pid", "lpc-tricycle", "pure-pursuit", "stanley")] + \
    [("lpc", True)]


@pytest.mark.parametrize("fmus", ["python", "native"])
@pytest.mark.parametrize("controller, sensor", CLOSED_LOOPS)
def test_fmi3_run_writes_the_fmi2_timeseries_byte_for_byte(fmi3_dir, tmp_path, controller, sensor,
                                                           fmus):
    two = simulate("lemniscate", controller=controller, stop=STOP, fmus=fmus, sensor=sensor)
    three = simulate("lemniscate", controller=controller, stop=STOP, fmi=3, fmus=fmus,
                     sensor=sensor)
    assert two.completed and len(two.result.data) == round(STOP / two.system.step)
    assert three.completed
    assert all(p.endswith(f"fmi3/{p.rsplit('/', 1)[-1]}") for p, _ in three.result.fmus.values())
    assert three.system.label == two.system.label + "-fmi3"
    assert _csv(three, tmp_path, "3") == _csv(two, tmp_path, "2")


def test_mixed_fmi2_and_fmi3_runs_give_the_same_bytes(fmu_dir, fmi3_dir, tmp_path):
    """An FMI 2.0 PI controller among FMI 3.0 blocks, and an FMI 3.0 one among FMI 2.0 blocks."""
    pure = _csv(simulate("circle", stop=STOP), tmp_path, "pure")
    a = simulate("circle", stop=STOP, fmi=3, replace={"pi_left": str(fmu_dir / "PiSpeedController.fmu")})
    b = simulate("circle", stop=STOP, replace={"pi_right": str(fmi3_dir / "PiSpeedController.fmu")})
    assert _csv(a, tmp_path, "a") == pure and _csv(b, tmp_path, "b") == pure


def test_c_kernel_and_python_loop_give_the_same_fmi3_bytes(fmi3_dir, tmp_path):
    """The C kernel calls the FMI 3.0 functions with their own signatures (agv_kernel.c,
    fmi = 3): the same bytes as the Python loop and as the FMI 2.0 run."""
    two = _csv(simulate("ellipse", stop=STOP, loop="c"), tmp_path, "2")
    c = simulate("ellipse", stop=STOP, fmi=3, loop="c")
    py = simulate("ellipse", stop=STOP, fmi=3, loop="python")
    assert (c.result.loop, py.result.loop) == ("c", "python")
    assert _csv(c, tmp_path, "c") == _csv(py, tmp_path, "py") == two


@pytest.mark.parametrize("options, message", [
    ({"fmi": 4}, "unknown fmi 4; allowed: 2, 3"),
    ({"fmi": "3"}, "fmi must be an integer"),
    ({"fmi": True}, "fmi must be an integer"),
])
def test_bad_fmi_setting_is_one_config_error(options, message):
    with pytest.raises(ConfigError, match=message):
        simulate("circle", stop=0.01, build=False, **options)


def _slave(path, instance):
    f = FmuFile(str(path))
    return Slave(instance, f, extraction_for(f))


def _run(s, vin, vout, t0, n, seed):
    rng = random.Random(seed)
    out = []
    for k in range(n):
        if vin:
            s.call("setReal", vin, [rng.uniform(-1.0, 1.0) for _ in vin])
        assert s.call("doStep", t0 + k * H, H)[1:3] == (False, False)  # terminate, early return
        out.append(struct.pack(f"<{len(vout)}d", *s.call("getReal", vout)))  # bitwise
    return out


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_state_round_trip_is_bitwise(fmi3_dir, name):
    """Save at 0.15 s, run 200 steps of seeded random inputs; restored from the handle (twice)
    and from the serialised bytes (data only: the JSON format of agv_laws.fmi_state) into a
    fresh instance, the same inputs give the same bits."""
    md = read_model_description(str(fmi3_dir / name))
    vin = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    vout = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    a, b = _slave(fmi3_dir / name, "a"), None
    try:
        a.call("setupExperiment", None, 0.0, None)
        a.call("enterInitializationMode")
        a.call("exitInitializationMode")
        a.initialized = True
        _run(a, vin, vout, 0.0, 150, seed=1)
        state = a.fmu.getFMUState()
        data = a.fmu.serializeFMUState(state)
        assert name in NATIVE or data.startswith(b"agv-cosim FMU state 2 (JSON)\n"
                                                 + name[:-4].encode() + b"\n")
        first = _run(a, vin, vout, 0.15, 200, seed=2)
        for _ in range(2):
            a.fmu.setFMUState(state)
            assert _run(a, vin, vout, 0.15, 200, seed=2) == first
        a.fmu.freeFMUState(state)
        b = _slave(fmi3_dir / name, "b")
        restored = b.fmu.deserializeFMUState(data)
        b.fmu.setFMUState(restored)
        b.fmu.freeFMUState(restored)
        b.initialized = True
        assert _run(b, vin, vout, 0.15, 200, seed=2) == first
    finally:
        a.free()
        if b is not None:
            b.free()


@pytest.mark.parametrize("name, parameter, value", [
    ("AgvPlant.fmu", "m", 100.0), ("PiSpeedController.fmu", "Kp", 1.0),
    ("TrajectoryPlanner.fmu", "curve", 1), ("AgvPlantC.fmu", "m", 100.0),
    ("TrajectoryPlannerC.fmu", "curve", 1)])
def test_fmi3_fixed_parameter_refused_with_fmi3error_after_initialisation(fmi3_dir, name,
                                                                            parameter, value):
    """Before initialisation ends the write is taken; after it, fmi3Error (not fmi3Fatal: the
    guard of orchestrator/building/fmi3.py; the native twins' runtime) with a log line naming
    the fmi3 function and the parameter, and the instance runs on with its value."""
    from orchestrator.errors import FmuCallError
    s = _slave(fmi3_dir / name, "fixed")
    v = s.file.variables[parameter]
    setter, getter = ("setInteger", "getInteger") if v.type == "Integer" else ("setReal", "getReal")
    try:
        s.call("setupExperiment", None, 0.0, None)
        s.call("enterInitializationMode")
        before = s.call(getter, [v.valueReference])
        s.call(setter, [v.valueReference], before)  # settable during initialisation
        s.call("exitInitializationMode")
        s.initialized = True
        with pytest.raises(FmuCallError) as e:
            s.call(setter, [v.valueReference], [value])
        assert e.value.status == "fmi3Error" and not s.fatal
        assert s.log_text().startswith(f"fmi3Set{'Int32' if v.type == 'Integer' else 'Float64'}: ")
        assert f"{parameter} is a fixed parameter" in s.log_text()
        s.failed = False  # the guard refused the call; the instance is fine
        assert s.call(getter, [v.valueReference]) == before
        assert s.call("doStep", 0.0, H)[1:3] == (False, False)
    finally:
        s.free()


def test_fmi3_warm_runs_and_scenario_give_the_cold_bytes(fmi3_dir, tmp_path):
    """``fmi = 3`` in a scenario file is --fmi 3; warm runs (tune, studies: the pool saves and
    restores the FMI 3.0 states) give the cold run's numbers bitwise."""
    import numpy as np

    from orchestrator.config import make_system
    from orchestrator.cosim.master import simulate as master
    scenario = tmp_path / "three.toml"
    scenario.write_text('trajectory = "circle"\nfmi = 3\nstop = 0.5\n')
    cold = simulate(scenario=str(scenario))
    assert cold.system.label == "three-fmi3"
    from orchestrator.cosim import warm
    runs = [master(make_system(scenario=str(scenario)), warm=True) for _ in range(2)]
    for r in runs:
        assert r.completed and np.array_equal(r.data, cold.result.data)
    pooled = warm.pool()._entries  # every component's initialised FMI 3.0 state was saved
    assert set(pooled) == set(cold.result.order) and all(e.state for e in pooled.values())


def test_fmi3_set_is_built_for_a_run_and_checked_before_loading(fmi3_dir, tmp_path):
    """A run on the FMI 3.0 set builds it when stale (uses_project_fmus), and a file there that
    is not the one the build wrote is refused before anything loads it."""
    import shutil

    from orchestrator.config import make_system
    from orchestrator.cosim import fmu_store
    from orchestrator.errors import FmuFileError
    assert fmu_store.uses_project_fmus(make_system("circle", fmi=3))
    d = tmp_path / "fmus"
    shutil.copytree(fmi3_dir.parent, d, ignore=shutil.ignore_patterns(".lock"))
    fmu_store.check_installed(d / "fmi3" / "AgvPlant.fmu", d)  # intact: passes
    data = (d / "fmi3" / "AgvPlant.fmu").read_bytes()
    (d / "fmi3" / "AgvPlant.fmu").write_bytes(data[: len(data) // 2])
    assert fmi3.stale(d / "fmi3", d) == ["AgvPlant.fmu"]
    with pytest.raises(FmuFileError, match="fmi3/AgvPlant.fmu is not the file the build wrote"):
        fmu_store.check_installed(d / "fmi3" / "AgvPlant.fmu", d)
