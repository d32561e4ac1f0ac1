"""The FMI 3.0 versions of the native twins, fmus/fmi3/<Name>C.fmu (issue #32).

The same model file and runtime core as the FMI 2.0 twins on the FMI 3.0 entry points
(sources/c/agv_fmi3.c, orchestrator/building/build_c3.py): fmpy's validation finds no
problem; every variable is the FMI 2.0 twin's declaration (and the Python FMU's FMI 3.0
one); a run on them writes the FMI 2.0 runs' timeseries.csv byte for byte (C kernel and
Python loop); the FMU state restores bitwise from the handle and from the data-only bytes,
which are the FMI 2.0 twin's plus time; a tampered state, a fixed parameter after
initialisation and whatever the model description does not declare are refused with
fmi3Error and a line; fmi3Reset starts over; fmi3DoStep never claims an event, a
termination or an early return.
"""

import ctypes
import random
import struct
import xml.etree.ElementTree as ET
import zipfile
from contextlib import contextmanager
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from orchestrator import simulate
from orchestrator.building import build_c, build_c3
from orchestrator.cosim.fmi import FmuFile, extraction_for

NAMES = sorted(build_c3.available())
H = 1e-3  # [s] communication step
STOP = 2.0  # [s] of the runs compared with the Python set: 2000 steps through every block
TAG = b"agv-cosim FMU state 1\n"  # the runtime's state header (sources/c/agv_fmu.c)
FMI3_ERROR = 3


@pytest.fixture(scope="module")
def fmi3_dir(fmu_dir):
    """fmus/fmi3/ of the session's FMU directory with the native FMI 3.0 twins up to date."""
    assert not build_c3.stale(fmu_dir / "fmi3", fmu_dir)
    return fmu_dir / "fmi3"


def _root(path):
    return ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))


@pytest.mark.parametrize("name", NAMES)
def test_native_fmi3_fmu_validates_without_problems(fmi3_dir, name):
    assert validate_fmu(str(fmi3_dir / name)) == []
    md = read_model_description(str(fmi3_dir / name))
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == name[:-4]
    assert [c.modelIdentifier for c in md.buildConfigurations] == [name[:-4]]  # buildDescription.xml


def _declarations(root):
    """name -> (type, value reference, causality, variability, initial, description, start,
    unit, display unit, min, max, bounds) of an FMI 2.0 or 3.0 model description; FMI 2.0
    types in FMI 3.0's names."""
    if root.get("fmiVersion") == "2.0":
        out = {}
        for sv in root.iter("ScalarVariable"):
            t = next(iter(sv))
            out[sv.get("name")] = ({"Real": "Float64", "Integer": "Int32"}[t.tag], *(sv.get(k) for k in (
                "valueReference", "causality", "variability", "initial", "description")), *(t.get(k) for k in (
                    "start", "unit", "displayUnit", "min", "max")),
                [b.attrib for b in sv.iterfind("Annotations/Tool[@name='agv-cosim']/Bounds")])
        return out
    return {v.get("name"): (v.tag, *(v.get(k) for k in (
        "valueReference", "causality", "variability", "initial", "description", "start", "unit", "displayUnit",
        "min", "max")), [b.attrib for b in v.iterfind("Annotations/Annotation[@type='agv-cosim']/Bounds")])
        for v in root.find("ModelVariables")}


@pytest.mark.parametrize("name", NAMES)
def test_native_fmi3_description_is_the_fmi2_twins(fmu_dir, fmi3_dir, name):
    """Each variable as the FMI 2.0 twin declares it (Float64 for Real, Int32 for Integer, the
    same value reference, causality, variability, initial, description, start, unit, display
    unit, min/max and bounds), plus time; the same units, experiment, output dependencies and
    capability flags; the Python FMU's FMI 3.0 variables, its Model Exchange derivatives and
    event indicators included (the plant's: tests/fmi3/test_fmi3_me_native.py); fmu_vars.h in the FMU
    checks this description's instantiation token."""
    root2, root3 = _root(fmu_dir / name), _root(fmi3_dir / name)
    want, got = _declarations(root2), _declarations(root3)
    time = got.pop("time")
    assert time[:4] == ("Float64", str(len(want)), "independent", "continuous")
    me = {k for k in got if k.startswith("der(") or k.startswith("z_gamma_")}  # Model Exchange's
    assert len(me) == (10 if name == "AgvPlantC.fmu" else 0)  # 8 derivatives, 2 event indicators
    assert {k: v for k, v in got.items() if k not in me} == want
    python3 = _declarations(_root(fmi3_dir / build_c.PYTHON_TWINS[name]))
    assert python3 == _declarations(root3)  # the Python FMU's
    units = lambda root: {u.get("name"): ET.tostring(u) for u in root.iter("Unit")}  # noqa: E731
    assert units(root3) == {**units(root2), **units(root3)} and set(units(root3)) - set(units(root2)) <= {"s"}
    assert root3.find("DefaultExperiment").attrib == root2.find("DefaultExperiment").attrib
    cs2, cs3 = root2.find("CoSimulation").attrib, root3.find("CoSimulation").attrib
    for k2, k3 in (("canGetAndSetFMUstate", "canGetAndSetFMUState"), ("canSerializeFMUstate", "canSerializeFMUState"),
                   ("canHandleVariableCommunicationStepSize",) * 2, ("needsExecutionTool",) * 2,
                   ("canBeInstantiatedOnlyOncePerProcess",) * 2):
        assert cs3[k3] == cs2[k2], k3
    for k in ("canReturnEarlyAfterIntermediateUpdate", "providesIntermediateUpdate", "hasEventMode"):
        assert cs3[k] == "false", k
    outputs = [(u.get("valueReference"), u.get("dependencies")) for u in root3.find("ModelStructure").iter("Output")]
    assert outputs == [(want[n][1], "") for n in want if want[n][2] == "output"]
    assert root3.get("description") == root2.get("description")
    assert root3.find("Annotations") is None  # no Python host
    header = zipfile.ZipFile(fmi3_dir / name).read("sources/fmu_vars.h").decode()
    assert f'#define AGV_GUID "{root3.get("instantiationToken")}"' in header
    assert f"#define AGV_VR_TIME {len(want)}" in header and "#define AGV_FMI_VERSION 3" in header


def test_native_fmi3_run_writes_the_fmi2_timeseries_byte_for_byte(fmi3_dir, tmp_path):
    """The whole 40 s lemniscate on the native FMI 3.0 set is the native FMI 2.0 run's bytes, in
    the C kernel; 2 s of it are the Python FMUs' bytes too, and the Python loop's."""
    def csv(run, tag):
        assert run.completed
        return (run.save(tmp_path / tag, plot=False) / "timeseries.csv").read_bytes()
    three = simulate("lemniscate", fmus="native", fmi=3, loop="c")
    assert three.system.label == "lemniscate-lpc-native-fmi3" and three.result.loop == "c"
    assert all(Path(p).parent.name == "fmi3" and p.endswith("C.fmu") for p, _ in three.result.fmus.values())
    assert csv(three, "n3") == csv(simulate("lemniscate", fmus="native", loop="c"), "n2")
    python2 = csv(simulate("lemniscate", stop=STOP), "p2")
    assert csv(simulate("lemniscate", fmus="native", fmi=3, stop=STOP, loop="python"), "n3py") == python2
    assert csv(simulate("lemniscate", fmus="native", fmi=3, stop=STOP, loop="c"), "n3c") == python2


@contextmanager
def _fmu3(path, log=None, instance="t"):
    """An instantiated FMU3Slave of ``path`` whose log lines go to the list ``log``."""
    md = read_model_description(str(path))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extraction_for(FmuFile(str(path))).dir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
    sink = log if log is not None else []

    def keep(env, status, category, message):
        sink.append((status, message.decode()))
    fmu.instantiate(logMessage=keep)
    try:
        yield fmu, {v.name: v for v in md.modelVariables}
    finally:
        fmu.fmi3FreeInstance(fmu.component)  # not freeInstance: the library stays loaded (extraction_for)


def _initialised(fmu):
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()


def _run(fmu, vin, vout, t0, n, seed, fmi=3):
    """``n`` steps from ``t0`` with seeded random inputs; the outputs' bits of each step."""
    rng = random.Random(seed)
    out = []
    for k in range(n):
        values = [rng.uniform(-1.0, 1.0) for _ in vin]
        if vin and fmi == 3:
            fmu.setFloat64(vin, values)
        elif vin:
            fmu.setReal(vin, values)
        if fmi == 3:
            assert fmu.doStep(t0 + k * H, H) == (False, False, False, t0 + k * H + H)  # no event, end, early
        else:
            fmu.doStep(t0 + k * H, H)
        values = fmu.getFloat64(vout) if fmi == 3 else fmu.getReal(vout)
        out.append(struct.pack(f"<{len(vout)}d", *values))
    return out


def _io(variables):
    pick = lambda c: [v.valueReference for v in variables.values() if v.causality == c]  # noqa: E731
    return pick("input"), pick("output")


@pytest.mark.parametrize("name", NAMES)
def test_native_fmi3_state_round_trip_is_bitwise(fmi3_dir, name):
    """Saved at 0.15 s: restored from the handle (twice) and from the serialised bytes into a
    fresh instance, 200 steps of the same random inputs give the same bits; time is part of
    the state."""
    with _fmu3(fmi3_dir / name) as (a, variables):
        vin, vout = _io(variables)
        t = variables["time"].valueReference
        _initialised(a)
        _run(a, vin, vout, 0.0, 150, seed=1)
        saved = a.getFloat64([t])
        assert saved == [0.0 + 149 * H + H]  # the end of the last step
        state = a.getFMUState()
        data = a.serializeFMUState(state)
        assert data.startswith(TAG + read_model_description(str(fmi3_dir / name)).guid.encode())
        first = _run(a, vin, vout, 0.15, 200, seed=2)
        assert a.getFloat64([t]) == [0.15 + 199 * H + H]
        for _ in range(2):
            a.setFMUState(state)
            assert a.getFloat64([t]) == saved
            assert _run(a, vin, vout, 0.15, 200, seed=2) == first
        a.freeFMUState(state)
        with _fmu3(fmi3_dir / name, instance="b") as (b, _):
            restored = b.deserializeFMUState(data)
            b.setFMUState(restored)
            b.freeFMUState(restored)
            assert _run(b, vin, vout, 0.15, 200, seed=2) == first


def _snapshot(data, n):
    """The fields of the runtime's serialised state with ``n`` variables (agv_snapshot,
    sources/c/agv_fmu.c: r[n], i[n], start time, phase, model size, model)."""
    s = data[len(TAG) + 36 + 8:]  # the tag, the GUID or token, the size
    align = lambda k: -(-k // 8) * 8  # noqa: E731
    o = align(12 * n)
    o2 = align(o + 12)
    return s[:8 * n], s[8 * n:12 * n], s[o:o + 12], s[o2:]


@pytest.mark.parametrize("name", NAMES)
def test_native_fmi3_state_bytes_are_the_fmi2_twins_plus_time(fmu_dir, fmi3_dir, name):
    """The same model code in both versions: after the same 120 steps, the FMI 3.0 twin's
    serialised state holds the FMI 2.0 twin's values, start time, phase and model bytes
    bitwise, and time (the end of the last step), and the Model Exchange derivatives' values
    (the plant's, never read here: 0); only data, no addresses."""
    md2 = read_model_description(str(fmu_dir / name))
    n3 = len(read_model_description(str(fmi3_dir / name)).modelVariables)
    with _fmu3(fmi3_dir / name) as (three, variables):
        vin, vout = _io(variables)
        _initialised(three)
        _run(three, vin, vout, 0.0, 120, seed=3)
        state = three.getFMUState()
        data3 = three.serializeFMUState(state)
        three.freeFMUState(state)
    two = FMU2Slave(guid=md2.guid, unzipDirectory=extraction_for(FmuFile(str(fmu_dir / name))).dir,
                    modelIdentifier=md2.coSimulation.modelIdentifier, instanceName="two")
    two.instantiate()
    try:
        two.setupExperiment(startTime=0.0)
        two.enterInitializationMode()
        two.exitInitializationMode()
        _run(two, vin, vout, 0.0, 120, seed=3, fmi=2)
        state = two.getFMUstate()
        data2 = two.serializeFMUstate(state)
        two.freeFMUstate(state)
    finally:
        two.terminate()
        two.fmi2FreeInstance(two.component)
    n = len(md2.modelVariables)
    r2, i2, rest2, model2 = _snapshot(data2, n)
    r3, i3, rest3, model3 = _snapshot(data3, n3)
    assert (r3[:8 * n], i3[:4 * n], rest3, model3) == (r2, i2, rest2, model2)
    assert r3[8 * n:8 * n + 8] == struct.pack("d", 119 * H + H) and i3[4 * n:] == bytes(4 * (n3 - n))
    assert r3[8 * n + 8:] == bytes(8 * (n3 - n - 1))


def _status_of(call):
    with pytest.raises(FMICallException) as e:
        call()
    return e.value.status


@pytest.mark.parametrize("field, value, why", [
    ("phase", 99, "the state's phase is 99"), ("time", float("nan"), "the state's time is not finite")])
def test_native_fmi3_tampered_state_is_refused(fmi3_dir, field, value, why):
    """The bytes come from outside: a phase out of range or a time that is not finite is
    fmi3Error naming the field, and the instance keeps its own state."""
    name = "PiSpeedControllerC.fmu"
    log = []
    with _fmu3(fmi3_dir / name, log) as (fmu, variables):
        _initialised(fmu)
        state = fmu.getFMUState()
        data = bytearray(fmu.serializeFMUState(state))
        fmu.freeFMUState(state)
        n = len(variables)
        head = len(TAG) + 36 + 8
        if field == "phase":
            o = head + (-(-12 * n // 8) * 8) + 8
            data[o:o + 4] = struct.pack("i", value)
        else:
            o = head + 8 * variables["time"].valueReference
            data[o:o + 8] = struct.pack("d", value)
        assert _status_of(lambda: fmu.deserializeFMUState(bytes(data))) == FMI3_ERROR
        assert any(s == FMI3_ERROR and "fmi3DeserializeFMUState: refused, " + why in m for s, m in log), log
        assert fmu.doStep(0.0, H)[3] == H  # runs on


@pytest.mark.parametrize("name, parameter, value", [
    ("AgvPlantC.fmu", "m", 100.0), ("PiSpeedControllerC.fmu", "Kp", 1.0), ("TrajectoryPlannerC.fmu", "curve", 1)])
def test_native_fmi3_fixed_parameter_refused_with_fmi3error(fmi3_dir, name, parameter, value):
    """Settable until initialisation ends; after it fmi3Error with a line naming the
    parameter, and the instance runs on with its value."""
    log = []
    with _fmu3(fmi3_dir / name, log) as (fmu, variables):
        v = variables[parameter]
        get, set_ = (fmu.getInt32, fmu.setInt32) if v.type == "Int32" else (fmu.getFloat64, fmu.setFloat64)
        fmu.enterInitializationMode(startTime=0.0)
        before = get([v.valueReference])
        set_([v.valueReference], before)
        fmu.exitInitializationMode()
        assert _status_of(lambda: set_([v.valueReference], [value])) == FMI3_ERROR
        assert any(f"{parameter} is a fixed parameter, settable only before initialization ends" in m
                   for _, m in log), log
        assert get([v.valueReference]) == before
        assert fmu.doStep(0.0, H)[:3] == (False, False, False)


def test_native_fmi3_refuses_what_it_does_not_declare(fmi3_dir):
    """time is read-only; a value count other than the reference count, a type without
    variables, event mode, derivatives and model exchange are fmi3Error with a line; a call
    for no values of such a type is fmi3OK; a wrong instantiation token gives no instance."""
    path = fmi3_dir / "PiSpeedControllerC.fmu"
    log = []
    with _fmu3(path, log) as (fmu, variables):
        t, kp = variables["time"].valueReference, variables["Kp"].valueReference
        c = fmu.component
        one = (ctypes.c_double * 2)(1.0, 2.0)
        vr = (ctypes.c_uint32 * 1)(kp)
        refused = {
            "fmi3SetFloat64: time is the independent variable": lambda: fmu.setFloat64([t], [1.0]),
            "fmi3GetFloat64: 2 values for 1 value references": lambda: fmu.fmi3GetFloat64(c, vr, 1, one, 2),
            "fmi3GetBoolean: this FMU has no variables of that type": lambda: fmu.getBoolean([kp]),
            "fmi3EnterEventMode is not supported": lambda: fmu.enterEventMode(),
            "fmi3GetDirectionalDerivative is not supported":
                lambda: fmu.getDirectionalDerivative([0], [kp], [1.0]),
            "fmi3DoStep before initialization ended": lambda: fmu.doStep(0.0, H),
        }
        for text, call in refused.items():
            assert _status_of(call) == FMI3_ERROR, text
            assert any(s == FMI3_ERROR and text in m for s, m in log), (text, log)
        assert fmu.getBoolean([]) == [] and fmu.getFloat64([t]) == [0.0]
    seen = []
    f = FMU3Slave(guid="not-the-token", unzipDirectory=extraction_for(FmuFile(str(path))).dir,
                  modelIdentifier="PiSpeedControllerC")
    keep = fmi3LogMessageCallback(lambda env, status, category, message: seen.append(message.decode()))
    assert f.fmi3InstantiateCoSimulation(b"x", b"not-the-token", b"", False, False, False, False, None, 0, None,
                                         keep, fmi3IntermediateUpdateCallback()) is None
    assert f.fmi3InstantiateModelExchange(b"x", read_model_description(str(path)).guid.encode(), b"", False,
                                          False, None, keep) is None
    assert seen[0].startswith("instantiation token does not match") and seen[1] == "only co-simulation is supported"


def test_native_fmi3_reset_starts_over(fmi3_dir):
    """After fmi3Reset the instance is at its start values (time too) and a new run gives
    the first run's bits."""
    with _fmu3(fmi3_dir / "AgvPlantC.fmu") as (fmu, variables):
        vin, vout = _io(variables)
        start = fmu.getFloat64(vout)
        _initialised(fmu)
        first = _run(fmu, vin, vout, 0.0, 100, seed=4)
        fmu.reset()
        assert fmu.getFloat64(vout) == start and fmu.getFloat64([variables["time"].valueReference]) == [0.0]
        _initialised(fmu)
        assert _run(fmu, vin, vout, 0.0, 100, seed=4) == first


def _native_test(name):
    """The module ``name`` of tests/native/ (the FMI 2.0 twins' ELF and PE readers), imported
    with that folder on sys.path, as pytest imports it (module names are unique in tests/)."""
    import importlib
    import sys
    folder = str(Path(__file__).resolve().parents[1] / "native")
    if folder not in sys.path:
        sys.path.insert(0, folder)
    return importlib.import_module(name)


def _fmi3_functions():
    """Every function fmi3Functions.h declares (common, model exchange, co-simulation,
    scheduled execution): a host may look up any of them."""
    import re
    text = (build_c.fmi_headers() / "fmi3Functions.h").read_text()
    names = set(re.findall(r"FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", text))
    assert len(names) == 75
    return names


@pytest.mark.parametrize("name", NAMES)
def test_native_fmi3_binaries_export_every_fmi3_function_and_nothing_else(fmi3_dir, name):
    """x86_64-linux: stripped, only the fmi3 functions (all of them), glibc <= 2.17, libc and
    libm only (as the FMI 2.0 twins, tests/native/test_binaries.py); x86_64-windows (built when
    MinGW-w64 is installed): the same exports, system DLLs only."""
    import io

    from elftools.elf.elffile import ELFFile
    binaries = _native_test("test_binaries")
    with zipfile.ZipFile(fmi3_dir / name) as z:
        elf = ELFFile(io.BytesIO(z.read(f"binaries/x86_64-linux/{name[:-4]}.so")))
        dll = f"binaries/x86_64-windows/{name[:-4]}.dll"
        pe = z.read(dll) if dll in z.namelist() else None
    assert elf.get_section_by_name(".symtab") is None
    defined = {s.name for s in elf.get_section_by_name(".dynsym").iter_symbols()
               if s["st_shndx"] != "SHN_UNDEF" and s.name and s["st_info"]["bind"] in ("STB_GLOBAL", "STB_WEAK")}
    assert defined == _fmi3_functions()
    assert binaries.highest_glibc(elf) <= binaries.GLIBC_FLOOR
    assert set(binaries.needed_versions(elf)) <= {"libc.so.6", "libm.so.6"}
    if pe is None:
        assert build_c.mingw() is None  # built without MinGW-w64: linux only, as the FMI 2.0 twin
        return
    exports, imports = _native_test("test_win64").pe_tables(pe)
    assert exports == _fmi3_functions() and {i.lower() for i in imports} <= {"kernel32.dll", "msvcrt.dll"}
